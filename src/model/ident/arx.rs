//! MISO ARX identification by linear least squares (Ljung 1999, §4.2 and
//! §7.3):
//!
//! ```text
//! A(q) y(t) = Σᵢ q^{-nkᵢ} Bᵢ(q) uᵢ(t) + e(t)
//! A = 1 + a₁ q⁻¹ + … + a_na q^{-na},   Bᵢ = bᵢ₀ + bᵢ₁ q⁻¹ + … + bᵢ,nbᵢ₋₁ q^{-(nbᵢ−1)}
//! ```
//!
//! The predictor ŷ(t) = φ(t)ᵀθ is linear in
//! θ = [a₁ … a_na, b₁₀ … b₁,nb₁₋₁, …] with
//! φ(t) = [−y(t−1) … −y(t−na), u₁(t−nk₁) … u₁(t−nk₁−nb₁+1), …], so
//! θ̂ = argmin Σ_t (y(t) − φ(t)ᵀθ)² over the samples t = t₀ … N−1 whose
//! regressor is complete, t₀ = max(na, maxᵢ(nkᵢ + nbᵢ − 1)) (no
//! zero-padding of unknown past data). It is solved by Householder QR of Φ
//! with unit-norm columns ([`MAX_CONDITION`]), never through (ΦᵀΦ)⁻¹.
//!
//! With no input (`nb` empty) this is the AR fit A(q) y = e, e.g. of the
//! disturbance e = G_Δ a behind the FM index.
//!
//! ```
//! use forensics::model::ident::arx::{ArxOrders, fit_arx};
//! // AR(1): y(t) = 0.8 y(t−1) + e(t), e uniform from a congruential generator.
//! let mut s = 7u64;
//! let mut e = || {
//!     s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
//!     (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
//! };
//! let mut y = vec![0.0; 500];
//! for t in 1..500 {
//!     y[t] = 0.8 * y[t - 1] + e();
//! }
//! let m = fit_arx(&y, &[], &ArxOrders::ar(1)).unwrap();
//! assert!((m.a[1] + 0.8).abs() < 0.1);
//! assert_eq!(m.noise_tf().den(), &m.a[..]);
//! ```

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::check_signals;
use super::la::{self, MAX_CONDITION};
use crate::error::{Error, Result};
use crate::model::tf::Tf;

/// Orders of an ARX model: na, and per input nbᵢ (number of B coefficients;
/// 0 leaves the input out) and nkᵢ (delay in samples; 0 is a direct
/// feedthrough).
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct ArxOrders {
    /// Degree of A.
    pub na: usize,
    /// Number of coefficients of each Bᵢ.
    pub nb: Vec<usize>,
    /// Delay of each input, samples.
    pub nk: Vec<usize>,
}

impl ArxOrders {
    /// SISO orders (na, nb, nk).
    pub fn siso(na: usize, nb: usize, nk: usize) -> ArxOrders {
        ArxOrders { na, nb: vec![nb], nk: vec![nk] }
    }

    /// The AR(na) model A(q) y = e (no input).
    pub fn ar(na: usize) -> ArxOrders {
        ArxOrders { na, nb: Vec::new(), nk: Vec::new() }
    }

    /// Number of parameters, na + Σ nbᵢ.
    pub fn n_params(&self) -> usize {
        self.na + self.nb.iter().sum::<usize>()
    }

    /// First sample with a complete regressor: max(na, maxᵢ(nkᵢ + nbᵢ − 1)).
    pub fn start(&self) -> usize {
        self.nb.iter().zip(&self.nk).filter(|(nb, _)| **nb > 0).map(|(nb, nk)| nk + nb - 1).fold(self.na, usize::max)
    }

    /// Check the orders against the number of inputs.
    ///
    /// # Errors
    /// [`Error::BadOption`] if `nb` and `nk` do not both have one entry per
    /// input, or there is nothing to estimate (na = 0 and every nbᵢ = 0).
    pub fn validate(&self, n_inputs: usize) -> Result<()> {
        if self.nb.len() != n_inputs || self.nk.len() != n_inputs {
            return Err(Error::BadOption {
                option: "ident.orders",
                detail: format!("{n_inputs} inputs need {n_inputs} nb and nk, got {} and {}", self.nb.len(), self.nk.len()),
            });
        }
        if self.n_params() == 0 {
            return Err(Error::BadOption { option: "ident.orders", detail: "na = 0 and every nb = 0: nothing to estimate".into() });
        }
        Ok(())
    }
}

/// An identified ARX model. Every number is finite.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Arx {
    /// A = [1, a₁, …, a_na] (monic).
    pub a: Vec<f64>,
    /// Bᵢ = [bᵢ₀, …] per input (empty for nbᵢ = 0).
    pub b: Vec<Vec<f64>>,
    /// Delay of each input, samples.
    pub nk: Vec<usize>,
    /// Residual variance σ̂² = Σe²/(n_used − p), p = number of parameters.
    pub sigma2: f64,
    /// Loss V = Σe²/n_used, the mean squared one-step prediction error.
    pub loss: f64,
    /// Number of equations (samples t₀ … N−1).
    pub n_used: usize,
    /// Condition number of the regressor Φ with unit-norm columns (from
    /// the singular values of its R factor).
    pub condition: f64,
    /// Standard error of each parameter, √(σ̂² diag (ΦᵀΦ)⁻¹), in the order
    /// of [`Arx::theta`]. Asymptotically valid for white e (Ljung 1999, §9.2).
    pub std_errors: Vec<f64>,
}

impl Arx {
    /// θ = [a₁ … a_na, b₁₀ …, b₂₀ …], the order of [`Arx::std_errors`].
    pub fn theta(&self) -> Vec<f64> {
        self.a[1..].iter().chain(self.b.iter().flatten()).copied().collect()
    }

    /// Number of estimated parameters p.
    pub fn n_params(&self) -> usize {
        self.a.len() - 1 + self.b.iter().map(Vec::len).sum::<usize>()
    }

    /// The orders of this model.
    pub fn orders(&self) -> ArxOrders {
        ArxOrders { na: self.a.len() - 1, nb: self.b.iter().map(Vec::len).collect(), nk: self.nk.clone() }
    }

    /// Gᵢ(q) = q^{-nkᵢ} Bᵢ(q)/A(q).
    ///
    /// # Panics
    /// If `i` is not an input index.
    #[track_caller]
    pub fn input_tf(&self, i: usize) -> Tf {
        assert!(i < self.b.len(), "input_tf: input {i} of {}", self.b.len());
        Tf::new(self.b[i].clone(), self.a.clone(), self.nk[i]).expect("ARX coefficients are finite by construction")
    }

    /// H(q) = 1/A(q).
    pub fn noise_tf(&self) -> Tf {
        Tf::new(vec![1.0], self.a.clone(), 0).expect("ARX coefficients are finite by construction")
    }

    /// e(t) = A(q) y(t) − Σᵢ q^{-nkᵢ} Bᵢ(q) uᵢ(t) for t = t₀ … N−1 (the
    /// samples with a complete regressor), N − t₀ values.
    ///
    /// # Errors
    /// As [`fit_arx`] for the signals (lengths, non-finite values); an
    /// empty vector when N ≤ t₀.
    pub fn residuals(&self, y: &[f64], u: &[&[f64]]) -> Result<Vec<f64>> {
        let orders = self.orders();
        orders.validate(u.len())?;
        check_signals(y, u)?;
        let t0 = orders.start();
        Ok((t0..y.len())
            .map(|t| {
                let mut e = y[t];
                for (j, aj) in self.a.iter().enumerate().skip(1) {
                    e += aj * y[t - j];
                }
                for ((bi, nk), ui) in self.b.iter().zip(&self.nk).zip(u) {
                    for (k, bik) in bi.iter().enumerate() {
                        e -= bik * ui[t - nk - k];
                    }
                }
                e
            })
            .collect())
    }

    /// Akaike's information criterion n ln V + 2p (Akaike 1974), n = n_used.
    pub fn aic(&self) -> f64 {
        let n = self.n_used as f64;
        n * ln_loss(self.loss) + 2.0 * self.n_params() as f64
    }

    /// Schwarz's Bayesian information criterion n ln V + p ln n
    /// (Schwarz 1978), n = n_used.
    pub fn bic(&self) -> f64 {
        let n = self.n_used as f64;
        n * ln_loss(self.loss) + self.n_params() as f64 * n.ln()
    }
}

/// ln V, with V = 0 (an exact fit) read as the smallest positive double so
/// the criteria stay finite.
fn ln_loss(v: f64) -> f64 {
    v.max(f64::MIN_POSITIVE).ln()
}

/// Fit a MISO ARX model by least squares (module docs).
///
/// # Errors
/// - [`Error::BadOption`] for orders that do not match `u`, or fewer than
///   2p equations (N − t₀ < 2p, p = na + Σ nbᵢ: too few samples);
/// - [`Error::BadLayout`] for signals of unequal length, [`Error::NotNumeric`]
///   for a NaN or infinite sample;
/// - [`Error::Singular`] with the condition number when Φ is rank-deficient
///   or has condition number above [`MAX_CONDITION`]: the input is not
///   persistently exciting of the order asked (a constant input, a
///   repeated column), or the orders are too high.
pub fn fit_arx(y: &[f64], u: &[&[f64]], orders: &ArxOrders) -> Result<Arx> {
    orders.validate(u.len())?;
    check_signals(y, u)?;
    fit_arx_from(y, u, orders, orders.start())
}

/// [`fit_arx`] on the samples t₀ … N−1 for a given t₀ ≥ `orders.start()`,
/// so that fits of different orders use the same equations (order
/// selection). Signals and orders are already checked.
pub(crate) fn fit_arx_from(y: &[f64], u: &[&[f64]], orders: &ArxOrders, t0: usize) -> Result<Arx> {
    debug_assert!(t0 >= orders.start());
    let p = orders.n_params();
    let n_used = y.len().saturating_sub(t0);
    if n_used < 2 * p {
        return Err(Error::BadOption {
            option: "ident.orders",
            detail: format!(
                "{} samples leave {n_used} equations for {p} parameters (orders na = {}, nb = {:?}, nk = {:?}); need at least {}",
                y.len(),
                orders.na,
                orders.nb,
                orders.nk,
                2 * p
            ),
        });
    }
    let rows: Vec<usize> = (t0..y.len()).collect();
    Ok(solve_rows(y, u, orders, &rows)?.0)
}

/// An ARX fit with the full covariance of its parameters.
#[derive(Debug, Clone)]
pub struct ArxFit {
    /// The model.
    pub model: Arx,
    /// Cov θ̂ ≈ σ̂² (ΦᵀΦ)⁻¹, p × p in the order of [`Arx::theta`]
    /// (asymptotically valid for white e, also in closed loop; Ljung 1999,
    /// §9.2). Its diagonal is the square of [`Arx::std_errors`].
    pub covariance: Mat<f64>,
}

/// [`fit_arx`] on chosen equations only: θ̂ = argmin Σ_{t ∈ rows}
/// (y(t) − φ(t)ᵀθ)², with the full parameter covariance. For data with
/// gaps: pass the samples t whose whole lag window t − t₀ … t is valid, so
/// no equation reaches across a gap. `n_used` is `rows.len()`.
///
/// # Errors
/// As [`fit_arx`], with "too few equations" when `rows.len()` < 2p. The
/// signals must be finite everywhere (put any value, e.g. 0, outside the
/// lag windows of `rows`).
///
/// # Panics
/// If a row t is below `orders.start()` or not below N.
#[track_caller]
pub fn fit_arx_rows(y: &[f64], u: &[&[f64]], orders: &ArxOrders, rows: &[usize]) -> Result<ArxFit> {
    orders.validate(u.len())?;
    check_signals(y, u)?;
    let t0 = orders.start();
    assert!(rows.iter().all(|&t| t >= t0 && t < y.len()), "fit_arx_rows: rows must lie in {t0} … {}", y.len().saturating_sub(1));
    let p = orders.n_params();
    if rows.len() < 2 * p {
        return Err(Error::BadOption {
            option: "ident.orders",
            detail: format!(
                "{} usable equations for {p} parameters (orders na = {}, nb = {:?}, nk = {:?}); need at least {}",
                rows.len(),
                orders.na,
                orders.nb,
                orders.nk,
                2 * p
            ),
        });
    }
    let (model, sol) = solve_rows(y, u, orders, rows)?;
    let unit = sol.unit_covariance();
    let covariance = Mat::from_fn(p, p, |i, j| unit[(i, j)] * model.sigma2);
    if (0..p).any(|i| (0..p).any(|j| !covariance[(i, j)].is_finite())) {
        return Err(Error::Singular { what: "ARX parameter covariance (overflow)".into(), condition: sol.condition });
    }
    Ok(ArxFit { model, covariance })
}

/// The least-squares fit over the equations t ∈ `rows` (at least p of them,
/// each ≥ `orders.start()`), and its factorisation.
fn solve_rows(y: &[f64], u: &[&[f64]], orders: &ArxOrders, rows: &[usize]) -> Result<(Arx, la::Lstsq)> {
    let p = orders.n_params();
    let n_used = rows.len();
    let phi = Mat::from_fn(n_used, p, |r, c| regressor(y, u, orders, rows[r], c));
    let rhs = Mat::from_fn(n_used, 1, |r, _| y[rows[r]]);
    let sol = la::lstsq(phi.as_ref(), rhs.as_ref(), MAX_CONDITION, || {
        format!(
            "ARX regressor ({n_used} × {p}, na = {}, nb = {:?}, nk = {:?}; input not persistently exciting or orders too high)",
            orders.na, orders.nb, orders.nk
        )
    })?;
    let theta: Vec<f64> = (0..p).map(|i| sol.x[(i, 0)]).collect();
    let fitted = la::mul(phi.as_ref(), sol.x.as_ref());
    let sse: f64 = (0..n_used).map(|r| (rhs[(r, 0)] - fitted[(r, 0)]).powi(2)).sum();
    let sigma2 = sse / (n_used - p) as f64;
    let mut a = vec![1.0];
    a.extend_from_slice(&theta[..orders.na]);
    let mut b = Vec::with_capacity(orders.nb.len());
    let mut at = orders.na;
    for &nb in &orders.nb {
        b.push(theta[at..at + nb].to_vec());
        at += nb;
    }
    let std_errors = sol.unit_std.iter().map(|s| s * sigma2.sqrt()).collect();
    let model = Arx { a, b, nk: orders.nk.clone(), sigma2, loss: sse / n_used as f64, n_used, condition: sol.condition, std_errors };
    if model.theta().iter().chain(&model.std_errors).chain([&model.sigma2, &model.loss]).any(|v| !v.is_finite()) {
        // Only reachable through overflow of extreme data.
        return Err(Error::Singular { what: "ARX estimate (overflow)".into(), condition: sol.condition });
    }
    Ok((model, sol))
}

/// Entry `c` of φ(t).
fn regressor(y: &[f64], u: &[&[f64]], orders: &ArxOrders, t: usize, c: usize) -> f64 {
    if c < orders.na {
        return -y[t - 1 - c];
    }
    let mut c = c - orders.na;
    for (i, &nb) in orders.nb.iter().enumerate() {
        if c < nb {
            return u[i][t - orders.nk[i] - c];
        }
        c -= nb;
    }
    unreachable!("regressor column beyond the orders")
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::sim::signal::white;

    fn prbs(n: usize, seed: u64) -> Vec<f64> {
        crate::sim::signal::binary(n, 1.0, seed)
    }

    #[test]
    fn noise_free_siso_is_exact() {
        let u = prbs(300, 1);
        let g = Tf::new(vec![0.5, 0.25], vec![1.0, -1.2, 0.5], 2).unwrap();
        let y = g.filter(&u);
        let m = fit_arx(&y, &[&u], &ArxOrders::siso(2, 2, 2)).unwrap();
        for (got, want) in m.theta().iter().zip([-1.2, 0.5, 0.5, 0.25]) {
            assert!((got - want).abs() < 1e-10, "{:?}", m.theta());
        }
        assert!(m.sigma2 < 1e-20 && m.aic().is_finite() && m.bic().is_finite());
        assert_eq!(m.n_used, 300 - 3);
        assert_eq!(m.residuals(&y, &[&u]).unwrap().len(), m.n_used);
    }

    #[test]
    fn std_errors_cover_the_error() {
        // ARX(1,1,1) with white equation error: |θ̂ − θ| within 4 σ̂_θ.
        let (u, e) = (prbs(2000, 2), white(2000, 0.3, 3));
        let mut y = vec![0.0; 2000];
        for t in 1..2000 {
            y[t] = 0.7 * y[t - 1] + 1.5 * u[t - 1] + e[t];
        }
        let m = fit_arx(&y, &[&u], &ArxOrders::siso(1, 1, 1)).unwrap();
        let th = m.theta();
        assert!((th[0] + 0.7).abs() < 4.0 * m.std_errors[0], "{th:?} ± {:?}", m.std_errors);
        assert!((th[1] - 1.5).abs() < 4.0 * m.std_errors[1]);
        assert!((m.sigma2 / 0.09 - 1.0).abs() < 0.1);
    }

    #[test]
    fn miso_second_order_with_noise() {
        // A = 1 − 1.2q⁻¹ + 0.5q⁻², B₁ = q⁻¹(1 + 0.4q⁻¹), B₂ = q⁻²(−0.6 + 0.3q⁻¹), σ_e = 0.5.
        let n = 2000;
        let (u1, u2, e) = (prbs(n, 5), prbs(n, 6), white(n, 0.5, 7));
        let mut y = vec![0.0; n];
        for t in 3..n {
            y[t] = 1.2 * y[t - 1] - 0.5 * y[t - 2] + u1[t - 1] + 0.4 * u1[t - 2] - 0.6 * u2[t - 2] + 0.3 * u2[t - 3] + e[t];
        }
        let m = fit_arx(&y, &[&u1, &u2], &ArxOrders { na: 2, nb: vec![2, 2], nk: vec![1, 2] }).unwrap();
        let want = [-1.2, 0.5, 1.0, 0.4, -0.6, 0.3];
        for (k, (got, w)) in m.theta().iter().zip(want).enumerate() {
            assert!((got - w).abs() < 4.0 * m.std_errors[k] && (got - w).abs() < 0.03, "{:?}", m.theta());
        }
        assert!((m.sigma2 / 0.25 - 1.0).abs() < 0.1);
        let g = m.input_tf(1);
        assert_eq!(g.delay(), 2);
    }

    #[test]
    fn rows_fit_matches_the_full_fit_and_skips_gaps() {
        let (u, e) = (prbs(1500, 9), white(1500, 0.3, 10));
        let mut y = vec![0.0; 1500];
        for t in 1..1500 {
            y[t] = 0.7 * y[t - 1] + 1.5 * u[t - 1] + e[t];
        }
        let o = ArxOrders::siso(1, 1, 1);
        let full = fit_arx(&y, &[&u], &o).unwrap();
        let rows: Vec<usize> = (1..1500).collect();
        let f = fit_arx_rows(&y, &[&u], &o, &rows).unwrap();
        assert_eq!(f.model, full);
        for i in 0..2 {
            assert!((f.covariance[(i, i)].sqrt() - full.std_errors[i]).abs() < 1e-12 * full.std_errors[i]);
        }
        assert!((f.covariance[(0, 1)] - f.covariance[(1, 0)]).abs() < 1e-15);
        // Garbage in 600 … 650, left out with its lag window: same estimate within noise.
        let mut yg = y.clone();
        yg[600..650].iter_mut().for_each(|v| *v = 1e6);
        let rows: Vec<usize> = (1..1500).filter(|t| !(600..651).contains(t)).collect();
        let g = fit_arx_rows(&yg, &[&u], &o, &rows).unwrap();
        assert_eq!(g.model.n_used, rows.len());
        assert!((g.model.a[1] + 0.7).abs() < 4.0 * g.model.std_errors[0], "{:?}", g.model.a);
        assert!(matches!(fit_arx_rows(&y, &[&u], &o, &rows[..3]), Err(Error::BadOption { .. })));
    }

    #[test]
    fn ar2() {
        // y = e/(1 − 1.5q⁻¹ + 0.7q⁻²).
        let e = white(2000, 1.0, 8);
        let y = Tf::new(vec![1.0], vec![1.0, -1.5, 0.7], 0).unwrap().filter(&e);
        let m = fit_arx(&y, &[], &ArxOrders::ar(2)).unwrap();
        assert!((m.a[1] + 1.5).abs() < 0.03 && (m.a[2] - 0.7).abs() < 0.03, "{:?}", m.a);
        assert!((m.sigma2 - 1.0).abs() < 0.1);
    }

    #[test]
    fn refusals() {
        let u = prbs(100, 4);
        let y: Vec<f64> = u.iter().map(|v| 0.3 * v).collect();
        // Constant input, two B coefficients: identical columns.
        let c = vec![1.0; 100];
        let e = fit_arx(&y, &[&c], &ArxOrders::siso(1, 2, 1)).unwrap_err();
        assert!(matches!(e, Error::Singular { condition, .. } if condition > MAX_CONDITION), "{e}");
        assert!(e.to_string().contains("condition number"));
        let e = fit_arx(&y[..10], &[&u[..10]], &ArxOrders::siso(4, 4, 1)).unwrap_err();
        assert!(matches!(e, Error::BadOption { .. }), "{e}");
        let mut yn = y.clone();
        yn[17] = f64::NAN;
        assert!(matches!(fit_arx(&yn, &[&u], &ArxOrders::siso(1, 1, 1)), Err(Error::NotNumeric { row: 17, .. })));
        assert!(matches!(fit_arx(&y, &[&u], &ArxOrders::ar(2)), Err(Error::BadOption { .. })), "orders must match inputs");
        assert!(matches!(fit_arx(&y, &[], &ArxOrders::ar(0)), Err(Error::BadOption { .. })));
    }
}
