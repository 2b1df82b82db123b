//! Subspace identification of a MIMO discrete state-space model in
//! innovation-free form
//!
//! ```text
//! x(t+1) = A x(t) + B u(t) + w(t)
//! y(t)   = C x(t) + D u(t) + v(t),     E[w; v][w; v]ᵀ = [Q S; Sᵀ R]
//! ```
//!
//! by N4SID (Van Overschee & De Moor 1994; 1996, §4.3.2 "Algorithm 2", the
//! combined deterministic–stochastic algorithm with state sequences).
//! With i block rows, m inputs, l outputs and j = N − 2i + 1 columns:
//!
//! 1. block Hankel matrices of past and future, U_p = U_{0|i−1},
//!    U_f = U_{i|2i−1}, Y_p, Y_f likewise, W_p = [U_p; Y_p];
//! 2. the oblique projection O_i = Y_f /_{U_f} W_p = L_w W_p, where
//!    [L_w L_u] is the minimum-norm least-squares solution of
//!    Y_f ≈ L_w W_p + L_u U_f (SVD, faer; Y_p is rank-deficient for
//!    noise-free data, the projection is still unique); likewise O_{i−1} = Y_f⁻ /_{U_f⁻} W_p⁺ with the border
//!    block row moved from the future to the past;
//! 3. the SVD O_i = U Σ Vᵀ (faer; unit weights W₁ = W₂ = I): the order n is
//!    given or read at the largest gap σₖ/σₖ₊₁, Γ_i = U₁ Σ₁^{1/2}, the state
//!    sequence X̂_i = Σ₁^{1/2} V₁ᵀ and X̂_{i+1} = Γ_{i−1}^† O_{i−1}, with Γ_{i−1}
//!    the first l(i−1) rows of Γ_i;
//! 4. [X̂_{i+1}; Y_{i|i}] = [A B; C D] [X̂_i; U_{i|i}] + ρ by least squares,
//!    and [Q S; Sᵀ R] = ρ ρᵀ / j.
//!
//! The estimate is consistent for white inputs (PRBS) or as i → ∞; with
//! coloured inputs and small i it is biased (§4.3.2). The state basis is the
//! one the SVD gives: eigenvalues and frequency responses are invariant,
//! the matrices themselves are defined only up to a similarity T.
//!
//! ```
//! use forensics::model::ident::n4sid::{N4sidOptions, n4sid};
//! // x⁺ = 0.8 x + u, y = x, noise-free.
//! let u: Vec<f64> = (0..400).map(|t| if (t * 7919) % 13 < 6 { 1.0 } else { -1.0 }).collect();
//! let mut y = vec![0.0; 400];
//! for t in 1..400 {
//!     y[t] = 0.8 * y[t - 1] + u[t - 1];
//! }
//! let m = n4sid(&[&y], &[&u], &N4sidOptions::default().with_order(Some(1)).with_horizon(4)).unwrap();
//! assert!((m.a[(0, 0)] - 0.8).abs() < 1e-8);
//! ```
//!
//! # References
//! P. Van Overschee, B. De Moor, "N4SID: subspace algorithms for the
//! identification of combined deterministic–stochastic systems",
//! *Automatica* 30 (1994) 75–93; *Subspace Identification for Linear
//! Systems*, Kluwer, 1996.

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};

use super::check_finite;
use super::la::{self, MAX_CONDITION};
use crate::error::{Error, Result};
use crate::model::poly::{self, c64};

/// Options of [`n4sid`].
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct N4sidOptions {
    /// Number of block rows i of the past and the future Hankel matrices
    /// (≥ 2; the order must satisfy n ≤ l(i − 1)). Default: 10.
    pub horizon: usize,
    /// The order n; `None`: the largest gap σₖ/σₖ₊₁ of the singular values
    /// of O_i over k = 1 … `max_order`. Default: `None`.
    pub order: Option<usize>,
    /// Largest order the gap search considers (also capped at l(i − 1)).
    /// Default: 10.
    pub max_order: usize,
    /// Estimate the feedthrough D; `false` fixes D = 0 (strictly proper
    /// sampled plants). Default: `true`.
    pub feedthrough: bool,
}

impl Default for N4sidOptions {
    fn default() -> Self {
        N4sidOptions { horizon: 10, order: None, max_order: 10, feedthrough: true }
    }
}

impl N4sidOptions {
    /// With `horizon` block rows.
    pub fn with_horizon(mut self, horizon: usize) -> Self {
        self.horizon = horizon;
        self
    }

    /// With a given order (`None`: from the singular-value gap).
    pub fn with_order(mut self, order: Option<usize>) -> Self {
        self.order = order;
        self
    }

    /// With the largest order the gap search considers.
    pub fn with_max_order(mut self, max_order: usize) -> Self {
        self.max_order = max_order;
        self
    }

    /// Estimate D (`true`) or fix D = 0.
    pub fn with_feedthrough(mut self, feedthrough: bool) -> Self {
        self.feedthrough = feedthrough;
        self
    }
}

/// An identified state-space model (module docs). Every entry is finite.
#[derive(Debug, Clone, PartialEq)]
pub struct StateSpace {
    /// State matrix A, n × n.
    pub a: Mat<f64>,
    /// Input matrix B, n × m.
    pub b: Mat<f64>,
    /// Output matrix C, l × n.
    pub c: Mat<f64>,
    /// Feedthrough D, l × m (zero if not estimated).
    pub d: Mat<f64>,
    /// Process-noise covariance Q, n × n.
    pub q: Mat<f64>,
    /// Measurement-noise covariance R, l × l.
    pub r: Mat<f64>,
    /// Cross covariance S = E[w vᵀ], n × l.
    pub s: Mat<f64>,
    /// Singular values of the oblique projection O_i, descending (the
    /// order evidence).
    pub singular_values: Vec<f64>,
    /// Block rows i used.
    pub horizon: usize,
    /// The largest condition number of the input Hankel matrix
    /// U_{0|2i−1} (persistent excitation) and of the regressors of the
    /// state equations, all with unit-norm columns.
    pub condition: f64,
}

impl StateSpace {
    /// Model order n.
    pub fn order(&self) -> usize {
        self.a.nrows()
    }

    /// Eigenvalues of A (the poles), sorted by descending modulus.
    ///
    /// # Errors
    /// [`Error::Singular`] if the eigenvalue iteration fails.
    pub fn poles(&self) -> Result<Vec<c64>> {
        let n = self.order();
        let rows: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| self.a[(i, j)]).collect()).collect();
        poly::eigenvalues(&rows).map_err(|e| Error::Singular { what: format!("eigenvalues of A ({e})"), condition: f64::INFINITY })
    }

    /// G(e^{jω}) = C (e^{jω} I − A)⁻¹ B + D, l × m, ω in radians per sample.
    ///
    /// # Errors
    /// [`Error::Singular`] when e^{jω} is an eigenvalue of A.
    pub fn freq_response(&self, omega: f64) -> Result<Mat<c64>> {
        use faer::linalg::solvers::Solve;
        let n = self.order();
        let z = c64::new(omega.cos(), omega.sin());
        let zi_a = Mat::<c64>::from_fn(n, n, |i, j| if i == j { z } else { c64::new(0.0, 0.0) } - c64::new(self.a[(i, j)], 0.0));
        let bc = Mat::<c64>::from_fn(n, self.b.ncols(), |i, j| c64::new(self.b[(i, j)], 0.0));
        let x = zi_a.full_piv_lu().solve(&bc);
        let out = Mat::<c64>::from_fn(self.c.nrows(), self.b.ncols(), |i, j| {
            let mut acc = c64::new(self.d[(i, j)], 0.0);
            for k in 0..n {
                acc += c64::new(self.c[(i, k)], 0.0) * x[(k, j)];
            }
            acc
        });
        if out.col_iter().flat_map(|c| c.iter().copied().collect::<Vec<_>>()).any(|v| !(v.re.is_finite() && v.im.is_finite())) {
            return Err(Error::Singular { what: format!("e^{{jω}} I − A at ω = {omega}"), condition: f64::INFINITY });
        }
        Ok(out)
    }

    /// Simulate y = G u from x(0) = 0, noise-free; one column per output.
    ///
    /// # Panics
    /// If `u` does not have one equally long signal per input.
    #[track_caller]
    pub fn simulate(&self, u: &[&[f64]]) -> Vec<Vec<f64>> {
        let (n, m, l) = (self.order(), self.b.ncols(), self.c.nrows());
        assert!(u.len() == m, "simulate: {m} inputs, got {}", u.len());
        let len = u.first().map_or(0, |s| s.len());
        assert!(u.iter().all(|s| s.len() == len), "simulate: inputs of unequal length");
        let mut x = vec![0.0; n];
        let mut y = vec![vec![0.0; len]; l];
        for t in 0..len {
            for (i, yi) in y.iter_mut().enumerate() {
                yi[t] = (0..n).map(|k| self.c[(i, k)] * x[k]).sum::<f64>() + (0..m).map(|k| self.d[(i, k)] * u[k][t]).sum::<f64>();
            }
            x = (0..n)
                .map(|r| (0..n).map(|k| self.a[(r, k)] * x[k]).sum::<f64>() + (0..m).map(|k| self.b[(r, k)] * u[k][t]).sum::<f64>())
                .collect();
        }
        y
    }
}

/// Identify (A, B, C, D) and (Q, R, S) by N4SID (module docs).
///
/// # Errors
/// - [`Error::BadOption`] for no output, a horizon below 2, an order 0 or
///   above l(i − 1), or fewer than 2(m + l)i + 2i columns j;
/// - [`Error::BadLayout`] / [`Error::NotNumeric`] for unequal or non-finite
///   signals;
/// - [`Error::Singular`] with the condition number when the input Hankel
///   matrix U_{0|2i−1} is rank-deficient (inputs not persistently exciting
///   of order 2i), when the state regression is, or when an SVD fails.
pub fn n4sid(y: &[&[f64]], u: &[&[f64]], opts: &N4sidOptions) -> Result<StateSpace> {
    let (l, m) = (y.len(), u.len());
    let bad = |detail: String| Err(Error::BadOption { option: "n4sid", detail });
    if l == 0 {
        return bad("no output signal".into());
    }
    let len = y[0].len();
    for (name, sig) in
        y.iter().enumerate().map(|(k, s)| (format!("y[{k}]"), s)).chain(u.iter().enumerate().map(|(k, s)| (format!("u[{k}]"), s)))
    {
        if sig.len() != len {
            return Err(Error::BadLayout {
                detail: format!("signal {name} has {} samples, y[0] has {len}", sig.len()),
                hint: "pass input and output signals on the same time grid",
            });
        }
        check_finite(&name, sig)?;
    }
    let i = opts.horizon;
    if i < 2 {
        return bad(format!("horizon {i} is below 2"));
    }
    let n_max = l * (i - 1);
    if let Some(n) = opts.order
        && (n == 0 || n > n_max)
    {
        return bad(format!("order {n} is not in 1 … l(i − 1) = {n_max}"));
    }
    let j = (len + 1).saturating_sub(2 * i);
    let width = (m + l) * (i + 1) + m * i;
    if j < 2 * width {
        return bad(format!("{len} samples give {j} Hankel columns for {width} regressors (horizon {i}); need at least {}", 2 * width));
    }
    // Hankel rows as functions: block k, signal s, column c → sig[k + c].
    let hankel = |sig: &[&[f64]], from: usize, to: usize| -> Mat<f64> {
        let w = sig.len();
        Mat::from_fn(j, (to - from) * w, |c, r| sig[r % w][from + r / w + c])
    };
    // Transposed Hankel blocks (j × rows): least squares works on columns.
    let (up, uf) = (hankel(u, 0, i), hankel(u, i, 2 * i));
    let (yp, yf) = (hankel(y, 0, i), hankel(y, i, 2 * i));
    let (up1, uf1) = (hankel(u, 0, i + 1), hankel(u, i + 1, 2 * i));
    let (yp1, yf1) = (hankel(y, 0, i + 1), hankel(y, i + 1, 2 * i));
    // Persistent excitation of order 2i: U_{0|2i−1} must have full row rank.
    let mut condition = if m > 0 { la::condition(hankel(u, 0, 2 * i).as_ref()) } else { 1.0 };
    if condition.is_nan() || condition > MAX_CONDITION {
        return Err(Error::Singular {
            what: format!("input Hankel matrix U_(0|2i−1) ({j} × {}; inputs not persistently exciting of order 2i = {})", 2 * m * i, 2 * i),
            condition,
        });
    }
    // Y_p may be rank-deficient (noise-free outputs): a minimum-norm solution
    // still gives the unique projection L_w W_p.
    let oblique = |wp: [&Mat<f64>; 2], ufut: &Mat<f64>, yfut: &Mat<f64>| -> Result<Mat<f64>> {
        let (cw0, cw1, cu) = (wp[0].ncols(), wp[1].ncols(), ufut.ncols());
        let reg = concat(&[wp[0], wp[1], ufut]);
        let what = || format!("N4SID regressor [W_p; U_f] ({j} × {}; SVD did not converge)", cw0 + cw1 + cu);
        let (x, _) = la::lstsq_min_norm(reg.as_ref(), yfut.as_ref(), 1e-12, what)?;
        // O^T = W_p^T L_w^T: the W_p part of the fit.
        let lw = x.as_ref().subrows(0, cw0 + cw1);
        let wpt = concat(&[wp[0], wp[1]]);
        Ok(la::mul(wpt.as_ref(), lw))
    };
    let ot = oblique([&up, &yp], &uf, &yf)?; // j × li
    let ot1 = oblique([&up1, &yp1], &uf1, &yf1)?; // j × l(i−1)
    let svd_err = |_| Error::Singular { what: "oblique projection O_i (SVD did not converge)".into(), condition: f64::INFINITY };
    // Oᵢ = U Σ Vᵀ ⇔ Oᵢᵀ = V Σ Uᵀ: the left factor of Oᵢ is the right one here.
    let (v_sv, sv, u_sv) = la::thin_svd(ot.as_ref()).map_err(svd_err)?;
    let n = match opts.order {
        Some(n) => n,
        None => gap_order(&sv, opts.max_order.min(n_max)),
    };
    if n == 0 || sv[n - 1] <= 0.0 {
        return Err(Error::Singular { what: format!("oblique projection O_i (rank below the order {n})"), condition: f64::INFINITY });
    }
    let sqrt_s: Vec<f64> = sv[..n].iter().map(|s| s.sqrt()).collect();
    let gamma = Mat::from_fn(l * i, n, |r, c| u_sv[(r, c)] * sqrt_s[c]);
    // X̂ᵢᵀ = V₁ Σ₁^{1/2} (j × n).
    let xi = Mat::from_fn(j, n, |r, c| v_sv[(r, c)] * sqrt_s[c]);
    // X̂ᵢ₊₁ = Γᵢ₋₁^† Oᵢ₋₁, i.e. X̂ᵢ₊₁ᵀ solves Γᵢ₋₁ X = Oᵢ₋₁ column by column.
    let gamma1 = gamma.as_ref().subrows(0, l * (i - 1)).to_owned();
    let o1 = ot1.transpose().to_owned();
    let sol = la::lstsq(gamma1.as_ref(), o1.as_ref(), MAX_CONDITION, || format!("extended observability matrix Γ_(i−1) (order {n})"))?;
    condition = condition.max(sol.condition);
    let xi1 = sol.x.transpose().to_owned(); // j × n
    // [X̂ᵢ₊₁ᵀ Y_{i|i}ᵀ] = [X̂ᵢᵀ U_{i|i}ᵀ] [A B; C D]ᵀ.
    let u_ii = hankel(u, i, i + 1);
    let y_ii = hankel(y, i, i + 1);
    let reg_x = concat(&[&xi, &u_ii]);
    let what = || format!("N4SID state regression [X_i; U_i] ({j} × {})", n + m);
    let top = la::lstsq(reg_x.as_ref(), xi1.as_ref(), MAX_CONDITION, what)?;
    condition = condition.max(top.condition);
    let reg_y = if opts.feedthrough { reg_x.clone() } else { xi.clone() };
    let bottom = la::lstsq(reg_y.as_ref(), y_ii.as_ref(), MAX_CONDITION, what)?;
    condition = condition.max(bottom.condition);
    let a = top.x.as_ref().subrows(0, n).transpose().to_owned();
    let b = top.x.as_ref().subrows(n, m).transpose().to_owned();
    let c = bottom.x.as_ref().subrows(0, n).transpose().to_owned();
    let d = if opts.feedthrough { bottom.x.as_ref().subrows(n, m).transpose().to_owned() } else { Mat::zeros(l, m) };
    // Residuals ρ = [X̂ᵢ₊₁ᵀ − …, Y − …] (j × (n + l)) and their covariance.
    let rw = sub(xi1.as_ref(), la::mul(reg_x.as_ref(), top.x.as_ref()).as_ref());
    let rv = sub(y_ii.as_ref(), la::mul(reg_y.as_ref(), bottom.x.as_ref()).as_ref());
    let cov = |p: MatRef<'_, f64>, q: MatRef<'_, f64>| {
        let mut c = la::mul(p.transpose(), q);
        c.col_iter_mut().for_each(|col| col.iter_mut().for_each(|v| *v /= j as f64));
        c
    };
    let model = StateSpace {
        q: cov(rw.as_ref(), rw.as_ref()),
        r: cov(rv.as_ref(), rv.as_ref()),
        s: cov(rw.as_ref(), rv.as_ref()),
        a,
        b,
        c,
        d,
        singular_values: sv,
        horizon: i,
        condition,
    };
    let mats = [&model.a, &model.b, &model.c, &model.d, &model.q, &model.r, &model.s];
    if mats.iter().any(|x| x.col_iter().any(|c| c.iter().any(|v| !v.is_finite()))) {
        return Err(Error::Singular { what: "N4SID estimate (overflow)".into(), condition });
    }
    Ok(model)
}

/// The k in 1 … max_order with the largest σₖ/σₖ₊₁ (a zero σₖ₊₁ wins at
/// once; ties go to the smaller k).
fn gap_order(sv: &[f64], max_order: usize) -> usize {
    let top = max_order.min(sv.len().saturating_sub(1)).max(1);
    let mut best = (1, f64::NEG_INFINITY);
    for k in 1..=top {
        if k >= sv.len() {
            break;
        }
        let ratio = if sv[k] > 0.0 {
            sv[k - 1] / sv[k]
        } else if sv[k - 1] > 0.0 {
            f64::INFINITY
        } else {
            0.0
        };
        if ratio > best.1 {
            best = (k, ratio);
        }
        if ratio == f64::INFINITY {
            break;
        }
    }
    best.0
}

/// [A B …] side by side (equal row counts).
fn concat(parts: &[&Mat<f64>]) -> Mat<f64> {
    let rows = parts[0].nrows();
    let cols: usize = parts.iter().map(|p| p.ncols()).sum();
    let mut out = Mat::zeros(rows, cols);
    let mut at = 0;
    for p in parts {
        out.as_mut().submatrix_mut(0, at, rows, p.ncols()).copy_from(p.as_ref());
        at += p.ncols();
    }
    out
}

fn sub(a: MatRef<'_, f64>, b: MatRef<'_, f64>) -> Mat<f64> {
    Mat::from_fn(a.nrows(), a.ncols(), |r, c| a[(r, c)] - b[(r, c)])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gap_picks_the_drop() {
        assert_eq!(gap_order(&[10.0, 5.0, 0.01, 0.009, 0.008], 4), 2);
        assert_eq!(gap_order(&[1.0, 0.0, 0.0], 2), 1);
    }

    #[test]
    fn stochastic_model_without_inputs() {
        // y = e/(1 − 0.7 q⁻¹): x⁺ = 0.7 x + 0.7 e, y = x + e, a pole at 0.7.
        use rand::SeedableRng;
        use rand_distr::{Distribution, Normal};
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let d = Normal::new(0.0, 1.0).unwrap();
        let e: Vec<f64> = (0..3000).map(|_| d.sample(&mut rng)).collect();
        let mut y = vec![0.0; 3000];
        for t in 0..3000 {
            y[t] = e[t] + if t > 0 { 0.7 * y[t - 1] } else { 0.0 };
        }
        let m = n4sid(&[&y], &[], &N4sidOptions::default().with_order(Some(1))).unwrap();
        let p = m.poles().unwrap();
        assert!((p[0].re - 0.7).abs() < 0.03, "{p:?}");
        assert_eq!((m.b.ncols(), m.d.ncols()), (0, 0));
        // Output-noise variance R ≈ σ_e² = 1 (the innovation enters y directly).
        assert!((m.r[(0, 0)] - 1.0).abs() < 0.15, "{:?}", m.r);
    }

    #[test]
    fn refusals() {
        let u = vec![1.0; 200];
        let y: Vec<f64> = (0..200).map(|t| (t as f64 * 0.37).sin()).collect();
        // Constant input: U_p and U_f rows are identical.
        let e = n4sid(&[&y], &[&u], &N4sidOptions::default().with_horizon(4)).unwrap_err();
        assert!(matches!(e, Error::Singular { .. }), "{e}");
        assert!(matches!(n4sid(&[&y[..20]], &[&u[..20]], &N4sidOptions::default()), Err(Error::BadOption { .. })));
        let mut yn = y.clone();
        yn[3] = f64::INFINITY;
        assert!(matches!(n4sid(&[&yn], &[&u], &N4sidOptions::default()), Err(Error::NotNumeric { row: 3, .. })));
        let opts = N4sidOptions::default().with_horizon(3).with_order(Some(3));
        assert!(matches!(n4sid(&[&y], &[&u], &opts), Err(Error::BadOption { .. })), "n = 3 > l(i − 1) = 2");
    }
}
