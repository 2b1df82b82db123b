//! Closed-loop estimates of the sensitivity S and the disturbance model N
//! from routine data (Remark 5.3.1). Under the loop u = C (r − y) with
//! y = G u + N a,
//!
//! ```text
//! y = (1 − S) r + S N a,     S = 1/(1 + G C)          (§5.3)
//! ```
//!
//! so S and N follow by two routes:
//!
//! 1. **Directly from {r, y}** ([`from_reference`]): identify
//!    y = T(q) r + H(q) a with T = 1 − S and H = S N (both monic-compatible:
//!    S and N are monic, so H is), then Ŝ = 1 − T̂ and N̂ = Ĥ/Ŝ. With T̂ =
//!    q^{-nk}B/F and Ĥ = C/D this is Ŝ = (F − q^{-nk}B)/F and
//!    N̂ = C F/(D (F − q^{-nk}B)), the reference being an external signal
//!    uncorrelated with a, so this is an open-loop problem (Huang & Shah
//!    1997's direct estimation of S).
//! 2. **From a known controller** ([`from_controller`]): identify Ĝ and Ĥ
//!    from {u, y} by the *direct* method (Ljung 1999, §13.4; consistent in
//!    closed loop when the noise model is flexible enough: a high-order ARX,
//!    or a Box–Jenkins model of the right orders), then Ŝ = 1/(1 + Ĝ C) and
//!    N̂ = Ĥ.
//!
//! Either way the model is an ARX of given orders ([`Fit::Arx`]: T̂ = B/A,
//! Ĥ = 1/A, hence N̂ = 1/(A − q^{-nk}B)), an ARX with orders chosen by
//! AIC/BIC ([`Fit::ArxSearch`]), or a prediction-error model of given
//! orders ([`Fit::Pem`], e.g. Box–Jenkins).
//!
//! **Which to use.** With integral action S(1) = 0, so in route 1
//! H = S N has a zero on the unit circle: 1/H is not summable and an ARX
//! (which models 1/H by the FIR A) converges slowly in its order; a
//! Box–Jenkins model of T and H is the right tool there (Huang & Shah 1997
//! use one). In route 2 H = N is normally invertible and an ARX of orders
//! chosen by AIC works well. For N̂ = Ĥ/Ŝ, note that at frequencies where
//! |S| is small N̂ is the ratio of two small estimates and poorly
//! determined. T and G must be strictly causal (nk ≥ 1): a loop without
//! delay is an algebraic loop, and in the direct method u(t) depends on
//! a(t) through the controller's feedthrough.
//!
//! ```
//! use forensics::model::ident::closed_loop::{Fit, from_reference};
//! use forensics::model::tf::Tf;
//! // Noise-free loop: y = T r with T = q⁻¹ 0.5/(1 − 0.5 q⁻¹), i.e. S = (1 − q⁻¹)/(1 − 0.5 q⁻¹).
//! let r: Vec<f64> = (0..300).map(|t| if (t * 7919) % 13 < 6 { 2.0 } else { -2.0 }).collect();
//! let y = Tf::new(vec![0.5], vec![1.0, -0.5], 1).unwrap().filter(&r);
//! let est = from_reference(&r, &y, &Fit::arx(1, 1, 1)).unwrap();
//! assert!(est.s.dc_gain().abs() < 1e-9);
//! ```
//!
//! # References
//! B. Huang, S. L. Shah, "Closed-loop identification: a two step approach",
//! *J. Process Control* 7 (1997) 425–438. L. Ljung, *System
//! Identification*, 2nd ed., 1999, ch. 13.

use serde::Serialize;

use super::arx::{ArxOrders, fit_arx};
use super::order::{Criterion, OrderGrid, select_arx};
use super::pem::{PemOptions, PemOrders, fit_pem};
use crate::error::{Error, Result};
use crate::model::tf::{Tf, polyadd};

/// How the SISO model of the output is identified.
#[derive(Debug, Clone, PartialEq)]
pub enum Fit {
    /// ARX of these orders.
    Arx(ArxOrders),
    /// ARX with orders chosen over the grid by the criterion ([`select_arx`]).
    ArxSearch(OrderGrid, Criterion),
    /// A prediction-error model of these orders (usually Box–Jenkins).
    Pem(PemOrders, PemOptions),
}

impl Fit {
    /// ARX(na, nb, nk).
    pub fn arx(na: usize, nb: usize, nk: usize) -> Fit {
        Fit::Arx(ArxOrders::siso(na, nb, nk))
    }

    /// ARX(n, n, nk) of a high order n: close to any T and H whose
    /// inverse noise model 1/H has a quickly decaying impulse response
    /// (bias like ρⁿ, ρ the largest zero modulus of H), at a variance that
    /// grows like n/N.
    pub fn high_order_arx(n: usize, nk: usize) -> Fit {
        Fit::arx(n, n, nk)
    }

    /// ARX with na, nb ∈ [1, n_max] and the given delay, chosen by AIC.
    pub fn arx_aic(n_max: usize, nk: usize) -> Fit {
        Fit::ArxSearch(OrderGrid::new([1, n_max], [1, n_max], [nk, nk]), Criterion::Aic)
    }

    /// Box–Jenkins y = q^{-nk}(B/F) x + (C/D) a with default options.
    pub fn bj(nb: usize, nc: usize, nd: usize, nf: usize, nk: usize) -> Fit {
        Fit::Pem(PemOrders::bj(nb, nc, nd, nf, nk), PemOptions::default())
    }

    /// The smallest delay the fit allows.
    fn delay(&self) -> Option<usize> {
        match self {
            Fit::Arx(o) => o.nk.first().copied(),
            Fit::ArxSearch(g, _) => Some(g.nk[0]),
            Fit::Pem(o, _) => o.nk.first().copied(),
        }
    }
}

/// Which route gave the estimate.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Route {
    /// T and H from {r, y}.
    Reference,
    /// G and H from {u, y} with a known controller.
    Controller,
}

/// Ŝ and N̂ with the model they came from.
#[derive(Debug, Clone, PartialEq)]
pub struct ClosedLoopEstimate {
    /// Ŝ (monic).
    pub s: Tf,
    /// N̂, the disturbance model (monic).
    pub n: Tf,
    /// The identified input model: T̂ (route 1) or Ĝ (route 2).
    pub input_model: Tf,
    /// The identified noise model: Ĥ = Ŝ N̂ (route 1) or N̂ (route 2).
    pub noise_model: Tf,
    /// Innovation variance σ̂_a².
    pub sigma2: f64,
    /// Loss V of the fit.
    pub loss: f64,
    /// The route.
    pub route: Route,
}

/// SISO fit of y on x: (input model, noise model, σ², V).
fn fit_siso(x: &[f64], y: &[f64], fit: &Fit) -> Result<(Tf, Tf, f64, f64)> {
    if fit.delay().is_none_or(|k| k == 0) {
        return Err(Error::BadOption {
            option: "ident.orders",
            detail: "closed-loop identification needs one input with a delay nk ≥ 1 (T and G are strictly causal)".into(),
        });
    }
    match fit {
        Fit::Arx(o) => {
            let m = fit_arx(y, &[x], o)?;
            Ok((m.input_tf(0), m.noise_tf(), m.sigma2, m.loss))
        }
        Fit::ArxSearch(grid, criterion) => {
            let m = select_arx(y, &[x], grid, *criterion)?.model;
            Ok((m.input_tf(0), m.noise_tf(), m.sigma2, m.loss))
        }
        Fit::Pem(o, opts) => {
            let m = fit_pem(y, &[x], o, opts)?;
            Ok((m.g[0].clone(), m.h.clone(), m.sigma2, m.loss))
        }
    }
}

/// Route 1: Ŝ = 1 − T̂ and N̂ = Ĥ/Ŝ from the reference r and output y.
///
/// # Errors
/// As [`fit_arx`] / [`select_arx`] / [`fit_pem`]; [`Error::BadOption`] for
/// nk = 0.
pub fn from_reference(r: &[f64], y: &[f64], fit: &Fit) -> Result<ClosedLoopEstimate> {
    let (t, h, sigma2, loss) = fit_siso(r, y, fit)?;
    // S = (F − q^{-d} B)/F; monic since d ≥ 1.
    let mut qb = vec![0.0; t.delay()];
    qb.extend(t.num().iter().map(|b| -b));
    let s_num = polyadd(t.den(), &qb);
    let s = Tf::new(s_num.clone(), t.den().to_vec(), 0)?;
    let n = h.series(&Tf::new(t.den().to_vec(), s_num, 0)?);
    Ok(ClosedLoopEstimate { s, n, input_model: t, noise_model: h, sigma2, loss, route: Route::Reference })
}

/// Route 2: Ĝ, Ĥ from the controller output u and y, then Ŝ = 1/(1 + Ĝ C)
/// and N̂ = Ĥ, with C the known controller (u = C (r − y)).
///
/// # Errors
/// As [`fit_arx`] / [`select_arx`] / [`fit_pem`]; [`Error::BadOption`] for
/// nk = 0.
pub fn from_controller(u: &[f64], y: &[f64], c: &Tf, fit: &Fit) -> Result<ClosedLoopEstimate> {
    let (g, h, sigma2, loss) = fit_siso(u, y, fit)?;
    let s = Tf::sensitivity(&g, c);
    Ok(ClosedLoopEstimate { s, n: h.clone(), input_model: g, noise_model: h, sigma2, loss, route: Route::Controller })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::poly::c64;

    #[test]
    fn s_and_n_algebra_from_an_exact_t_and_h() {
        // Exact T and H of the §5.6 loop, fed through the route-1 formulas.
        let g = Tf::new(vec![0.33], vec![1.0, -0.67], 4).unwrap();
        let c = Tf::new(vec![0.7, -0.47], vec![0.33, -0.10, 0.0, 0.0, -0.23], 0).unwrap();
        let n = Tf::new(vec![1.0, -0.4], vec![1.0, -0.17], 0).unwrap();
        let s = Tf::sensitivity(&g, &c);
        let t = Tf::complementary_sensitivity(&g, &c);
        let mut qb = vec![0.0; t.delay()];
        qb.extend(t.num().iter().map(|b| -b));
        let s_hat = Tf::new(polyadd(t.den(), &qb), t.den().to_vec(), 0).unwrap();
        let h = s.series(&n);
        let n_hat = h.series(&Tf::new(t.den().to_vec(), polyadd(t.den(), &qb), 0).unwrap());
        for w in [0.05, 0.5, 1.5, 3.0] {
            let close = |a: c64, b: c64| (a - b).norm() < 1e-9;
            assert!(close(s_hat.freq_response(w), s.freq_response(w)));
            assert!(close(n_hat.freq_response(w), n.freq_response(w)));
        }
    }

    #[test]
    fn needs_a_delay() {
        let x = vec![1.0; 50];
        assert!(matches!(from_reference(&x, &x, &Fit::arx(1, 1, 0)), Err(Error::BadOption { .. })));
    }
}
