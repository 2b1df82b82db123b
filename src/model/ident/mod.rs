//! Batch system identification from logged data: the models that the
//! validation diagnostics of ch. 4–6 compare with, and the re-identification
//! of §7.7 (where the thesis uses Zhu's asymptotic method in a commercial
//! tool; we provide the standard prediction-error and subspace methods it
//! builds on).
//!
//! - [`arx`]: MISO ARX A(q) y = Σᵢ q^{-nkᵢ} Bᵢ(q) uᵢ + e by linear least
//!   squares (QR); with no input an AR fit.
//! - [`pem`]: prediction-error identification of ARMAX, output-error and
//!   Box–Jenkins models by Levenberg–Marquardt on the one-step prediction
//!   errors, initialised from a high-order ARX fit.
//! - [`recursive`]: recursive least squares and recursive pseudo-linear
//!   regression with forgetting (the on-line model of §5.6).
//! - [`order`]: ARX order selection by AIC or BIC over a grid.
//! - [`closed_loop`]: Ŝ and N̂ of y = (1 − S) r + S N a (Remark 5.3.1),
//!   from {r, y} directly, or from Ĝ and a known controller C.
//! - [`n4sid`]: subspace identification of a MIMO state-space model
//!   (A, B, C, D) with its noise covariances (N4SID).
//!
//! Conventions: polynomials are in q⁻¹ with the constant term first
//! (A = [1, a₁, …, a_na]); signals are equally long slices on one time grid,
//! with their operating point removed by the caller (no model here has a
//! constant term). Every fit refuses non-finite data
//! ([`Error::NotNumeric`]), too few samples for its orders
//! ([`Error::BadOption`]) and regressors that are not persistently exciting
//! ([`Error::Singular`] with the condition number); no returned model holds
//! a NaN.
//!
//! ```
//! use forensics::model::ident::arx::{ArxOrders, fit_arx};
//! // y(t) = 0.5 y(t−1) + u(t−1), noise-free: recovered exactly.
//! let u: Vec<f64> = (0..200).map(|t| if (t * 7919) % 13 < 6 { 1.0 } else { -1.0 }).collect();
//! let mut y = vec![0.0; 200];
//! for t in 1..200 {
//!     y[t] = 0.5 * y[t - 1] + u[t - 1];
//! }
//! let m = fit_arx(&y, &[&u], &ArxOrders { na: 1, nb: vec![1], nk: vec![1] }).unwrap();
//! assert!((m.a[1] + 0.5).abs() < 1e-10 && (m.b[0][0] - 1.0).abs() < 1e-10);
//! ```
//!
//! # References
//! L. Ljung, *System Identification: Theory for the User*, 2nd ed.,
//! Prentice Hall, 1999.

pub mod arx;
pub mod closed_loop;
pub(crate) mod la;
pub mod n4sid;
pub mod order;
pub mod pem;
pub mod recursive;

pub use la::MAX_CONDITION;

use crate::error::{Error, Result};
use crate::model::poly::{self, c64};

/// Check that every signal is finite and as long as `y`.
///
/// # Errors
/// [`Error::BadLayout`] for a length mismatch, [`Error::NotNumeric`] naming
/// the signal (`y`, `u[i]`) and sample of the first non-finite value.
pub(crate) fn check_signals(y: &[f64], u: &[&[f64]]) -> Result<()> {
    for (i, ui) in u.iter().enumerate() {
        if ui.len() != y.len() {
            return Err(Error::BadLayout {
                detail: format!("input u[{i}] has {} samples, output y has {}", ui.len(), y.len()),
                hint: "pass input and output signals on the same time grid",
            });
        }
    }
    check_finite("y", y)?;
    for (i, ui) in u.iter().enumerate() {
        check_finite(&format!("u[{i}]"), ui)?;
    }
    Ok(())
}

/// [`Error::NotNumeric`] at the first non-finite sample of `x`.
pub(crate) fn check_finite(name: &str, x: &[f64]) -> Result<()> {
    match x.iter().position(|v| !v.is_finite()) {
        Some(row) => Err(Error::NotNumeric { tag: format!("identification signal {name}"), row, value: x[row].to_string() }),
        None => Ok(()),
    }
}

/// y = (b/a) x from zero initial conditions, a monic (a[0] = 1), as
/// y(t) = Σ bᵢ x(t−i) − Σ_{j≥1} aⱼ y(t−j).
pub(crate) fn filter(b: &[f64], a: &[f64], x: &[f64]) -> Vec<f64> {
    debug_assert!(a.first() == Some(&1.0));
    let mut y = vec![0.0; x.len()];
    for t in 0..x.len() {
        let mut acc = 0.0;
        for (i, bi) in b.iter().enumerate().take(t + 1) {
            acc += bi * x[t - i];
        }
        for (j, aj) in a.iter().enumerate().skip(1).take(t) {
            acc -= aj * y[t - j];
        }
        y[t] = acc;
    }
    y
}

/// Roots inside the unit circle: every root z of the monic polynomial
/// 1 + c₁ q⁻¹ + … (in z: zⁿ + c₁ zⁿ⁻¹ + …) with |z| > `max_modulus` is
/// replaced by its reflection 1/z̄ (Ljung 1999, §10.2: the spectrum
/// |C(e^{jω})|² is unchanged up to a constant, and the predictor filters
/// 1/C, 1/F stay stable), then clamped to modulus `max_modulus`.
/// Returns the polynomial unchanged when it is stable already (or when its
/// roots cannot be computed, which cannot happen for finite input).
pub(crate) fn stabilise(c: &[f64], max_modulus: f64) -> Vec<f64> {
    if c.len() <= 1 {
        return c.to_vec();
    }
    let Ok(roots) = poly::roots(c) else {
        return c.to_vec();
    };
    if roots.iter().all(|z| z.norm() <= max_modulus) {
        return c.to_vec();
    }
    let moved: Vec<c64> = roots
        .iter()
        .map(|&z| {
            let z = if z.norm() > 1.0 { z.inv().conj() } else { z };
            if z.norm() > max_modulus { z * (max_modulus / z.norm()) } else { z }
        })
        .collect();
    // Π (1 − zₖ q⁻¹): real up to rounding, since roots come in conjugate pairs.
    let mut p = vec![c64::new(1.0, 0.0)];
    for z in moved {
        let mut q = vec![c64::new(0.0, 0.0); p.len() + 1];
        for (k, &v) in p.iter().enumerate() {
            q[k] += v;
            q[k + 1] -= v * z;
        }
        p = q;
    }
    p.iter().map(|v| v.re).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn filter_matches_the_difference_equation() {
        let y = filter(&[1.0, 0.5], &[1.0, -0.9], &[1.0, 0.0, 0.0, 0.0]);
        for (got, want) in y.iter().zip([1.0, 1.4, 1.26, 1.134]) {
            assert!((got - want).abs() < 1e-14, "{y:?}");
        }
    }

    #[test]
    fn stabilise_reflects_unstable_roots() {
        // (1 − 2 q⁻¹)(1 − 0.5 q⁻¹) → (1 − 0.5 q⁻¹)², stable one untouched.
        let c = stabilise(&[1.0, -2.5, 1.0], 0.999);
        assert!((c[1] + 1.0).abs() < 1e-12 && (c[2] - 0.25).abs() < 1e-12, "{c:?}");
        assert_eq!(stabilise(&[1.0, -0.5], 0.999), vec![1.0, -0.5]);
        // A unit root is pulled inside to the clamp.
        let c = stabilise(&[1.0, -1.0], 0.99);
        assert!((c[1] + 0.99).abs() < 1e-12);
    }

    #[test]
    fn refuses_bad_signals() {
        assert!(matches!(check_signals(&[1.0, 2.0], &[&[1.0]]), Err(Error::BadLayout { .. })));
        let e = check_signals(&[1.0, 2.0], &[&[1.0, f64::NAN]]).unwrap_err();
        assert!(matches!(&e, Error::NotNumeric { row: 1, tag, .. } if tag.contains("u[0]")), "{e}");
    }
}
