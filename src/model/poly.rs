//! Polynomial roots, and the poles and zeros of linear models.
//!
//! Roots are the eigenvalues of the companion matrix, computed by faer's
//! real Schur-based eigenvalue solver after diagonal balancing (Parlett and
//! Reinsch, powers of two, so the similarity is exact), the same route as
//! NumPy's `roots` and MATLAB's `roots`. Roots known exactly are never sent to
//! the solver: trailing zero coefficients give roots at 0 exactly, and
//! [`discrete_poles`] divides out exact factors (z − 1), so integrators (even
//! double ones, whose computed roots would otherwise scatter by √ε ≈ 1e-8)
//! land exactly on the unit circle.
//!
//! Conventions: a discrete model is written in the backward shift q⁻¹,
//! D(q⁻¹) = d0 + d1 q⁻¹ + … + dn q⁻ⁿ; its poles are the roots of
//! zⁿ D(z⁻¹) = d0 zⁿ + d1 zⁿ⁻¹ + … + dn. A continuous polynomial is written in
//! descending powers of s. A discrete model is stable when every pole has
//! modulus < 1, a continuous one when every pole has negative real part; the
//! tolerances [`UNIT_CIRCLE_TOL`] and [`IMAG_AXIS_TOL`] decide "on the
//! boundary" (integrators, undamped oscillators).
//!
//! ```
//! use forensics::model::poly;
//! // z² + 1: the pair ±i.
//! let r = poly::roots(&[1.0, 0.0, 1.0]).unwrap();
//! assert_eq!(r.len(), 2);
//! assert!(r.iter().all(|z| z.re.abs() < 1e-12 && (z.im.abs() - 1.0).abs() < 1e-12));
//! ```

use faer::Mat;

pub use faer::c64;

/// A discrete pole with | |p| − 1 | ≤ this is on the unit circle (an integrator
/// or undamped oscillator); above 1 + this it is unstable.
pub const UNIT_CIRCLE_TOL: f64 = 1e-9;

/// A continuous pole with |Re p| ≤ this is on the imaginary axis (an
/// integrator or undamped oscillator); above it, unstable.
pub const IMAG_AXIS_TOL: f64 = 1e-12;

/// Why roots or eigenvalues could not be computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RootsError {
    /// A coefficient or matrix entry is NaN or infinite.
    #[error("coefficient {index} is not finite")]
    NotFinite {
        /// Position of the first non-finite value (row-major for matrices).
        index: usize,
    },
    /// The eigenvalue iteration did not converge.
    #[error("the eigenvalue iteration did not converge")]
    NoConvergence,
}

/// Where poles lie relative to the stability boundary.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stability {
    /// All poles strictly inside (discrete) or strictly left (continuous).
    Stable,
    /// None outside, at least one on the boundary (integrator, undamped mode).
    Marginal,
    /// At least one pole outside the boundary.
    Unstable,
}

/// Roots of c0 xⁿ + c1 xⁿ⁻¹ + … + cn (coefficients in descending powers).
///
/// Leading zeros are stripped (they lower the degree); trailing zeros give
/// roots at exactly 0. Degree 1 is solved directly, higher degrees as the
/// eigenvalues of the balanced companion matrix. The roots are sorted by
/// descending modulus (ties: descending real, then imaginary part), so
/// `roots(c)[0]` is the dominant root. Complex roots of real coefficients come
/// in conjugate pairs. A constant or all-zero polynomial has no roots (empty).
///
/// # Errors
/// [`RootsError::NotFinite`] for a NaN or infinite coefficient,
/// [`RootsError::NoConvergence`] if the eigenvalue solver fails.
pub fn roots(coeffs: &[f64]) -> Result<Vec<c64>, RootsError> {
    if let Some(index) = coeffs.iter().position(|c| !c.is_finite()) {
        return Err(RootsError::NotFinite { index });
    }
    let Some(lead) = coeffs.iter().position(|&c| c != 0.0) else {
        return Ok(Vec::new());
    };
    let c = &coeffs[lead..];
    let zeros_at_origin = c.iter().rev().take_while(|&&x| x == 0.0).count();
    let c = &c[..c.len() - zeros_at_origin];
    let mut out = vec![c64::new(0.0, 0.0); zeros_at_origin];
    match c.len() {
        0 | 1 => {}
        2 => out.push(c64::new(-c[1] / c[0], 0.0)),
        len => {
            let n = len - 1;
            // Companion matrix of the monic x^n + a1 x^{n-1} + … + an:
            // first row −a, ones on the subdiagonal.
            let mut m = Mat::<f64>::from_fn(n, n, |i, j| {
                if i == 0 {
                    -c[j + 1] / c[0]
                } else if i == j + 1 {
                    1.0
                } else {
                    0.0
                }
            });
            balance(&mut m);
            out.extend(m.eigenvalues().map_err(|_| RootsError::NoConvergence)?);
        }
    }
    sort_by_modulus(&mut out);
    Ok(out)
}

/// Poles of a discrete model with denominator D(q⁻¹) = d0 + d1 q⁻¹ + … + dn q⁻ⁿ
/// (the plant file's `den`, normally d0 = 1): the roots of
/// zⁿ + (d1/d0) zⁿ⁻¹ + … + dn/d0.
///
/// Exact factors (1 − q⁻¹), i.e. D(1) = 0 to within 1e-12 of Σ|dᵢ|, are divided
/// out first and returned as poles at exactly z = 1, so integrators (level
/// loops, integrating disturbances, integral action) are found on the unit
/// circle even when repeated. Trailing zeros (dn = 0) are poles at z = 0.
/// Sorted as [`roots`].
///
/// # Errors
/// As [`roots`].
pub fn discrete_poles(den: &[f64]) -> Result<Vec<c64>, RootsError> {
    if let Some(index) = den.iter().position(|c| !c.is_finite()) {
        return Err(RootsError::NotFinite { index });
    }
    let Some(lead) = den.iter().position(|&c| c != 0.0) else {
        return Ok(Vec::new());
    };
    let mut p: Vec<f64> = den[lead..].to_vec();
    let mut out = Vec::new();
    while p.len() > 1 {
        let sum: f64 = p.iter().sum();
        let scale: f64 = p.iter().map(|x| x.abs()).sum();
        if sum.abs() > 1e-12 * scale {
            break;
        }
        // Synthetic division by (z − 1); the remainder D(1) ≈ 0 is dropped.
        let mut q = Vec::with_capacity(p.len() - 1);
        let mut acc = 0.0;
        for &x in &p[..p.len() - 1] {
            acc += x;
            q.push(acc);
        }
        p = q;
        out.push(c64::new(1.0, 0.0));
    }
    out.extend(roots(&p)?);
    sort_by_modulus(&mut out);
    Ok(out)
}

/// Zeros of a discrete numerator B(q⁻¹) = b0 + b1 q⁻¹ + … + bk q⁻ᵏ: the roots
/// of b0 zᵏ + … + bk. Leading zeros (b0 = 0, a delay) are stripped, so a delay
/// gives no finite zero. Sorted as [`roots`].
///
/// # Errors
/// As [`roots`].
pub fn discrete_zeros(num: &[f64]) -> Result<Vec<c64>, RootsError> {
    roots(num)
}

/// Eigenvalues of a square matrix given as rows (row-major), after diagonal
/// balancing. Sorted as [`roots`].
///
/// # Errors
/// [`RootsError::NotFinite`] (index row-major) or
/// [`RootsError::NoConvergence`].
///
/// # Panics
/// If `rows` is not square (every row must have `rows.len()` entries).
#[track_caller]
pub fn eigenvalues(rows: &[Vec<f64>]) -> Result<Vec<c64>, RootsError> {
    let n = rows.len();
    assert!(rows.iter().all(|r| r.len() == n), "eigenvalues: matrix is not square");
    if let Some(index) = rows.iter().flatten().position(|x| !x.is_finite()) {
        return Err(RootsError::NotFinite { index });
    }
    let mut out = match n {
        0 => Vec::new(),
        1 => vec![c64::new(rows[0][0], 0.0)],
        _ => {
            let mut m = Mat::<f64>::from_fn(n, n, |i, j| rows[i][j]);
            balance(&mut m);
            m.eigenvalues().map_err(|_| RootsError::NoConvergence)?
        }
    };
    sort_by_modulus(&mut out);
    Ok(out)
}

/// Poles of the discrete state-space model x⁺ = A x + B u: the eigenvalues
/// of A.
///
/// # Errors
/// As [`eigenvalues`].
///
/// # Panics
/// If `a` is not square.
#[track_caller]
pub fn state_space_poles(a: &[Vec<f64>]) -> Result<Vec<c64>, RootsError> {
    eigenvalues(a)
}

/// Largest modulus of `z` (0 for none).
pub fn max_modulus(z: &[c64]) -> f64 {
    z.iter().map(|p| p.norm()).fold(0.0, f64::max)
}

/// Largest real part of `z` (−∞ for none).
pub fn max_real(z: &[c64]) -> f64 {
    z.iter().map(|p| p.re).fold(f64::NEG_INFINITY, f64::max)
}

/// Stability of a discrete model from its poles: unstable if any
/// |p| > 1 + [`UNIT_CIRCLE_TOL`], marginal if any is within the tolerance of
/// the unit circle.
pub fn discrete_stability(poles: &[c64]) -> Stability {
    let m = max_modulus(poles);
    if m > 1.0 + UNIT_CIRCLE_TOL {
        Stability::Unstable
    } else if m >= 1.0 - UNIT_CIRCLE_TOL {
        Stability::Marginal
    } else {
        Stability::Stable
    }
}

/// Stability of a continuous model from its poles: unstable if any
/// Re p > [`IMAG_AXIS_TOL`], marginal if any |Re p| ≤ the tolerance.
pub fn continuous_stability(poles: &[c64]) -> Stability {
    let m = max_real(poles);
    if m > IMAG_AXIS_TOL {
        Stability::Unstable
    } else if m >= -IMAG_AXIS_TOL {
        Stability::Marginal
    } else {
        Stability::Stable
    }
}

fn sort_by_modulus(z: &mut [c64]) {
    z.sort_by(|a, b| b.norm().total_cmp(&a.norm()).then(b.re.total_cmp(&a.re)).then(b.im.total_cmp(&a.im)));
}

/// Diagonal similarity D⁻¹ M D with D a power of two per index, making row
/// and column norms comparable (Parlett & Reinsch 1969, as LAPACK `gebal`
/// without permutation). Exact in floating point; improves eigenvalue accuracy
/// for badly scaled coefficients (e.g. time constants in seconds).
fn balance(m: &mut Mat<f64>) {
    const RADIX: f64 = 2.0;
    let n = m.nrows();
    for _sweep in 0..100 {
        let mut done = true;
        for i in 0..n {
            let (mut c, mut r) = (0.0, 0.0);
            for j in 0..n {
                if j != i {
                    c += m[(j, i)].abs();
                    r += m[(i, j)].abs();
                }
            }
            if c == 0.0 || r == 0.0 {
                continue;
            }
            let s = c + r;
            let mut f = 1.0;
            let mut g = r / RADIX;
            while c < g {
                f *= RADIX;
                c *= RADIX * RADIX;
            }
            g = r * RADIX;
            while c > g {
                f /= RADIX;
                c /= RADIX * RADIX;
            }
            if (c + r) / f < 0.95 * s {
                done = false;
                for j in 0..n {
                    m[(i, j)] /= f;
                    m[(j, i)] *= f;
                }
            }
        }
        if done {
            break;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: c64, b: c64, tol: f64) -> bool {
        (a - b).norm() <= tol
    }

    /// Each expected root matched by a distinct computed root.
    fn assert_roots(got: &[c64], want: &[c64], tol: f64) {
        assert_eq!(got.len(), want.len(), "got {got:?}, want {want:?}");
        let mut used = vec![false; got.len()];
        for w in want {
            let k = (0..got.len()).find(|&k| !used[k] && close(got[k], *w, tol));
            let k = k.unwrap_or_else(|| panic!("root {w} not in {got:?}"));
            used[k] = true;
        }
    }

    fn re(x: f64) -> c64 {
        c64::new(x, 0.0)
    }

    #[test]
    fn real_pair() {
        // (z − 0.5)(z + 0.25) = z² − 0.25 z − 0.125
        let r = roots(&[1.0, -0.25, -0.125]).unwrap();
        assert_roots(&r, &[re(0.5), re(-0.25)], 1e-12);
        assert_eq!(r[0], re(0.5), "sorted by modulus");
    }

    #[test]
    fn complex_pair() {
        let r = roots(&[1.0, 0.0, 1.0]).unwrap();
        assert_roots(&r, &[c64::new(0.0, 1.0), c64::new(0.0, -1.0)], 1e-12);
        assert_eq!(r[0].im, -r[1].im, "conjugate pair");
    }

    #[test]
    fn degree_zero_and_one() {
        assert!(roots(&[3.0]).unwrap().is_empty());
        assert!(roots(&[]).unwrap().is_empty());
        assert!(roots(&[0.0, 0.0]).unwrap().is_empty());
        assert_eq!(roots(&[2.0, -1.0]).unwrap(), vec![re(0.5)]);
    }

    #[test]
    fn leading_and_trailing_zeros() {
        // 0·z³ + z² − 1, then ·z²: roots ±1 and a double 0.
        let r = roots(&[0.0, 0.0, 1.0, 0.0, -1.0, 0.0, 0.0]).unwrap();
        assert_roots(&r, &[re(1.0), re(-1.0), re(0.0), re(0.0)], 1e-12);
        assert_eq!(r[2], re(0.0), "trailing zeros are exact");
    }

    #[test]
    fn cubic_and_badly_scaled() {
        // (s + 1)(s + 2)(s + 3) = s³ + 6s² + 11s + 6
        assert_roots(&roots(&[1.0, 6.0, 11.0, 6.0]).unwrap(), &[re(-1.0), re(-2.0), re(-3.0)], 1e-10);
        // (3600 s + 1)(60 s + 1): time constants in seconds.
        let r = roots(&[216_000.0, 3660.0, 1.0]).unwrap();
        assert_roots(&r, &[re(-1.0 / 60.0), re(-1.0 / 3600.0)], 1e-14);
    }

    #[test]
    fn not_finite() {
        assert_eq!(roots(&[1.0, f64::NAN]), Err(RootsError::NotFinite { index: 1 }));
        assert_eq!(eigenvalues(&[vec![f64::INFINITY]]), Err(RootsError::NotFinite { index: 0 }));
    }

    #[test]
    fn discrete_poles_and_integrators() {
        // 1 − 1.5 q⁻¹ + 0.5 q⁻² = (1 − q⁻¹)(1 − 0.5 q⁻¹)
        let p = discrete_poles(&[1.0, -1.5, 0.5]).unwrap();
        assert_eq!(p[0], re(1.0), "integrator exactly on the unit circle");
        assert!(close(p[1], re(0.5), 1e-12));
        // Double integrator (1 − q⁻¹)² stays exactly on the circle.
        assert_eq!(discrete_poles(&[1.0, -2.0, 1.0]).unwrap(), vec![re(1.0), re(1.0)]);
        assert_eq!(discrete_stability(&discrete_poles(&[1.0, -2.0, 1.0]).unwrap()), Stability::Marginal);
        // Unnormalised den: 2 − q⁻¹ has its pole at 0.5.
        assert!(close(discrete_poles(&[2.0, -1.0]).unwrap()[0], re(0.5), 1e-15));
        // 1 − 1.25 q⁻¹: unstable.
        let p = discrete_poles(&[1.0, -1.25]).unwrap();
        assert_eq!(discrete_stability(&p), Stability::Unstable);
        assert!((max_modulus(&p) - 1.25).abs() < 1e-15);
        // Resonant pair 1 − 1.2 q⁻¹ + 0.72 q⁻², |p| = √0.72.
        let p = discrete_poles(&[1.0, -1.2, 0.72]).unwrap();
        assert!((max_modulus(&p) - 0.72f64.sqrt()).abs() < 1e-12);
        assert_eq!(discrete_stability(&p), Stability::Stable);
    }

    #[test]
    fn discrete_zeros_strip_delay() {
        // q⁻¹ (1 + 0.5 q⁻¹): the delay gives no finite zero.
        assert_eq!(discrete_zeros(&[0.0, 1.0, 0.5]).unwrap(), vec![re(-0.5)]);
    }

    #[test]
    fn state_space() {
        let a = vec![vec![0.5, 1.0], vec![0.0, -0.8]];
        assert_roots(&state_space_poles(&a).unwrap(), &[re(0.5), re(-0.8)], 1e-12);
        // Rotation by 90° scaled by 0.9: ±0.9i.
        let a = vec![vec![0.0, -0.9], vec![0.9, 0.0]];
        assert_roots(&state_space_poles(&a).unwrap(), &[c64::new(0.0, 0.9), c64::new(0.0, -0.9)], 1e-12);
        assert_eq!(state_space_poles(&[vec![1.0]]).unwrap(), vec![re(1.0)]);
    }

    #[test]
    #[should_panic(expected = "not square")]
    fn eigenvalues_not_square() {
        let _ = eigenvalues(&[vec![1.0, 2.0]]);
    }

    #[test]
    fn continuous_classes() {
        assert_eq!(continuous_stability(&roots(&[1.0, 1.0, 0.0]).unwrap()), Stability::Marginal);
        assert_eq!(continuous_stability(&roots(&[1.0, -0.5]).unwrap()), Stability::Unstable);
        assert_eq!(continuous_stability(&roots(&[1.0, 3.0, 2.0]).unwrap()), Stability::Stable);
        assert_eq!(continuous_stability(&roots(&[1.0, 0.0, 4.0]).unwrap()), Stability::Marginal);
    }

    #[test]
    fn random_like_polynomial_round_trip() {
        // Roots 0.9e^{±0.3i}, −0.7, 0.2: expand and recover.
        let z = [c64::from_polar(0.9, 0.3), c64::from_polar(0.9, -0.3), re(-0.7), re(0.2)];
        let mut p = vec![c64::new(1.0, 0.0)];
        for r in z {
            let mut q = vec![c64::new(0.0, 0.0); p.len() + 1];
            for (k, &c) in p.iter().enumerate() {
                q[k] += c;
                q[k + 1] -= c * r;
            }
            p = q;
        }
        let coeffs: Vec<f64> = p.iter().map(|c| c.re).collect();
        let tol = 1e-12 * (coeffs.len() as f64).sqrt();
        assert_roots(&roots(&coeffs).unwrap(), &z, tol);
    }
}
