//! Direct least-squares ellipse fit (Fitzgibbon, Pilu & Fisher 1999) in the
//! numerically stable form of Halíř & Flusser (1998), and the width of the
//! ellipse along the x axis: the apparent stiction of a pv–op plot
//! (Choudhury, Shah, Thornhill & Shook 2006).
//!
//! # Fit
//!
//! The conic A x² + B xy + C y² + D x + E y + F = 0 minimising the algebraic
//! distance Σ (a·d_t)², d_t = (x², xy, y², x, y, 1), subject to the ellipse
//! constraint 4AC − B² = 1. With D₁ = [x², xy, y²], D₂ = [x, y, 1] and the
//! scatter matrices S₁ = D₁ᵀD₁, S₂ = D₁ᵀD₂, S₃ = D₂ᵀD₂, the quadratic part
//! a₁ = (A, B, C) is the eigenvector of
//!
//!   M = C₁⁻¹ (S₁ − S₂ S₃⁻¹ S₂ᵀ),  C₁ = [[0, 0, 2], [0, −1, 0], [2, 0, 0]]
//!
//! with 4AC − B² > 0, and a₂ = (D, E, F) = −S₃⁻¹ S₂ᵀ a₁. S₃ is factorised
//! by faer's Cholesky, M's eigenvectors come from faer's real eigensolver,
//! the 2 × 2 quadratic form's from its self-adjoint one. The points are
//! centred and scaled to unit standard deviation per axis first, so op in
//! % and pv in engineering units condition S equally.
//!
//! # Geometry
//!
//! Centre c solves [[2A, B], [B, 2C]] c = −(D, E); F₀ = F + (D c_x + E c_y)/2
//! is the conic at c. With λ₁ ≤ λ₂ the eigenvalues of Q = [[A, B/2], [B/2, C]]
//! (signs chosen so that λ > 0, F₀ < 0), the semi-axes are a = √(−F₀/λ₁)
//! ≥ b = √(−F₀/λ₂) and α is the angle of λ₁'s eigenvector from the x axis.
//! The chord along x through the centre has Q(dx, 0) = A dx² = −F₀:
//!
//!   width_x = 2 √(−F₀/A) = 2ab / √(a² sin²α + b² cos²α)
//!
//! (the two are checked against each other in the tests).
//!
//! ```
//! use forensics::diag::nonlinearity::fit_ellipse;
//! let t: Vec<f64> = (0..100).map(|k| k as f64 * 0.0628).collect();
//! let x: Vec<f64> = t.iter().map(|t| 1.0 + 3.0 * t.cos()).collect();
//! let y: Vec<f64> = t.iter().map(|t| -2.0 + 1.0 * t.sin()).collect();
//! let e = fit_ellipse(&x, &y).unwrap();
//! assert!((e.semi_major - 3.0).abs() < 1e-6 && (e.semi_minor - 1.0).abs() < 1e-6);
//! assert!((e.width_x() - 6.0).abs() < 1e-6); // axis-aligned: the major axis
//! ```
//!
//! # References
//! A. Fitzgibbon, M. Pilu, R. B. Fisher, "Direct least square fitting of
//! ellipses", IEEE TPAMI 21 (1999) 476–480. R. Halíř, J. Flusser,
//! "Numerically stable direct least squares fitting of ellipses", WSCG
//! 1998. M. A. A. S. Choudhury, S. L. Shah, N. F. Thornhill, D. S. Shook,
//! "Automatic detection and quantification of stiction in control valves",
//! Control Engineering Practice 14 (2006) 1395–1412.

use std::f64::consts::PI;

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use serde::Serialize;

use crate::error::{Error, Result};

/// An ellipse: centre, semi-axes a ≥ b, angle α of the major axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Ellipse {
    /// Centre (x, y); for a pv–op plot x is op, y is pv.
    pub centre: [f64; 2],
    /// Semi-major axis a (x/y units along the axis; > 0).
    pub semi_major: f64,
    /// Semi-minor axis b (0 < b ≤ a).
    pub semi_minor: f64,
    /// Angle α of the major axis from the x axis, radians in (−π/2, π/2].
    pub angle: f64,
}

impl Ellipse {
    /// Width of the chord along x through the centre, 2ab / √(a² sin²α + b² cos²α).
    pub fn width_x(&self) -> f64 {
        let (a, b) = (self.semi_major, self.semi_minor);
        let (s, c) = self.angle.sin_cos();
        2.0 * a * b / (a * a * s * s + b * b * c * c).sqrt()
    }

    /// `n` points along the outline, the first repeated at the end (a
    /// closed line strip).
    pub fn outline(&self, n: usize) -> Vec<(f64, f64)> {
        let (s, c) = self.angle.sin_cos();
        (0..=n.max(3))
            .map(|k| {
                let t = 2.0 * std::f64::consts::PI * k as f64 / n.max(3) as f64;
                let (u, v) = (self.semi_major * t.cos(), self.semi_minor * t.sin());
                (self.centre[0] + c * u - s * v, self.centre[1] + s * u + c * v)
            })
            .collect()
    }

    /// Full extent of the ellipse along x, 2 √(a² cos²α + b² sin²α).
    pub fn extent_x(&self) -> f64 {
        let (a, b) = (self.semi_major, self.semi_minor);
        let (s, c) = self.angle.sin_cos();
        2.0 * (a * a * c * c + b * b * s * s).sqrt()
    }

    /// Full extent of the ellipse along y, 2 √(a² sin²α + b² cos²α).
    pub fn extent_y(&self) -> f64 {
        let (a, b) = (self.semi_major, self.semi_minor);
        let (s, c) = self.angle.sin_cos();
        2.0 * (a * a * s * s + b * b * c * c).sqrt()
    }

    /// Normalised radius r = √((u/a)² + (v/b)²) of a point, (u, v) its
    /// coordinates along the axes from the centre: 1 on the ellipse.
    pub fn radius(&self, x: f64, y: f64) -> f64 {
        let (s, c) = self.angle.sin_cos();
        let (dx, dy) = (x - self.centre[0], y - self.centre[1]);
        let (u, v) = (c * dx + s * dy, -s * dx + c * dy);
        ((u / self.semi_major).powi(2) + (v / self.semi_minor).powi(2)).sqrt()
    }
}

/// How well points follow an ellipse.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct FitQuality {
    /// Share of the points whose normalised radius r is within ±`band` of 1.
    pub within_band: f64,
    /// The band used (relative, e.g. 0.25 = ±25 % of the radius).
    pub band: f64,
    /// Root mean square of r − 1.
    pub rms_radius_error: f64,
}

/// Judge how well (x, y) follow `e` (see [`FitQuality`]).
///
/// # Panics
/// If the slices differ in length or are empty.
#[track_caller]
pub fn fit_quality(e: &Ellipse, x: &[f64], y: &[f64], band: f64) -> FitQuality {
    assert!(x.len() == y.len() && !x.is_empty(), "fit_quality: x and y must be equally long and non-empty");
    let (mut inside, mut ss) = (0usize, 0.0);
    for (&a, &b) in x.iter().zip(y) {
        let d = e.radius(a, b) - 1.0;
        inside += usize::from(d.abs() <= band);
        ss += d * d;
    }
    let n = x.len() as f64;
    FitQuality { within_band: inside as f64 / n, band, rms_radius_error: (ss / n).sqrt() }
}

fn singular(what: &str) -> Error {
    Error::Singular { what: format!("ellipse fit: {what}"), condition: f64::INFINITY }
}

/// Fit an ellipse to the points (x_t, y_t) by direct least squares (module docs).
///
/// # Errors
/// [`Error::BadLayout`] for unequal lengths; [`Error::EmptySelection`] for
/// fewer than 6 points; [`Error::NotNumeric`] for a non-finite value;
/// [`Error::Singular`] when the points do not determine an ellipse (on a
/// line, constant along an axis, or best fitted by a hyperbola/parabola).
pub fn fit_ellipse(x: &[f64], y: &[f64]) -> Result<Ellipse> {
    if x.len() != y.len() {
        return Err(Error::BadLayout {
            detail: format!("ellipse fit: {} x values, {} y values", x.len(), y.len()),
            hint: "pass op and pv of the same window",
        });
    }
    if x.len() < 6 {
        return Err(Error::EmptySelection {
            what: format!("the ellipse fit ({} points)", x.len()),
            hint: "at least 6 points are needed".into(),
        });
    }
    for (name, v) in [("x", x), ("y", y)] {
        if let Some(row) = v.iter().position(|v| !v.is_finite()) {
            return Err(Error::NotNumeric { tag: format!("ellipse fit {name}"), row, value: v[row].to_string() });
        }
    }
    let n = x.len() as f64;
    let stats = |v: &[f64]| {
        let m = v.iter().sum::<f64>() / n;
        (m, (v.iter().map(|a| (a - m).powi(2)).sum::<f64>() / n).sqrt())
    };
    let ((mx, sx), (my, sy)) = (stats(x), stats(y));
    if !(sx > 1e-12 * mx.abs().max(1e-300) && sy > 1e-12 * my.abs().max(1e-300)) {
        return Err(singular("the points are constant along an axis"));
    }
    // Scatter matrix of d = (x², xy, y², x, y, 1) in normalised coordinates.
    let mut s = Mat::<f64>::zeros(6, 6);
    for (&a, &b) in x.iter().zip(y) {
        let (u, v) = ((a - mx) / sx, (b - my) / sy);
        let d = [u * u, u * v, v * v, u, v, 1.0];
        for i in 0..6 {
            for j in i..6 {
                s[(i, j)] += d[i] * d[j];
            }
        }
    }
    for i in 0..6 {
        for j in 0..i {
            s[(i, j)] = s[(j, i)];
        }
    }
    let s1 = s.submatrix(0, 0, 3, 3).to_owned();
    let s2 = s.submatrix(0, 3, 3, 3).to_owned();
    let s3 = s.submatrix(3, 3, 3, 3).to_owned();
    let s3_llt = s3.llt(Side::Lower).map_err(|_| singular("the points are on a line (S₃ not positive definite)"))?;
    // T = −S₃⁻¹ S₂ᵀ, reduced scatter S₁ + S₂ T.
    let t = -s3_llt.solve(s2.transpose());
    let red = &s1 + &s2 * &t;
    // M = C₁⁻¹ · red, C₁⁻¹ = [[0, 0, ½], [0, −1, 0], [½, 0, 0]].
    let m = Mat::<f64>::from_fn(3, 3, |i, j| match i {
        0 => red[(2, j)] / 2.0,
        1 => -red[(1, j)],
        _ => red[(0, j)] / 2.0,
    });
    let eig = m.eigen().map_err(|_| singular("the 3 × 3 eigenproblem did not converge"))?;
    let (u, vals) = (eig.U(), eig.S().column_vector());
    let mut best: Option<(f64, [f64; 3])> = None;
    for k in 0..3 {
        let v = [u[(0, k)], u[(1, k)], u[(2, k)]];
        let norm2: f64 = v.iter().map(|c| c.norm_sqr()).sum();
        if v.iter().map(|c| c.im * c.im).sum::<f64>() > 1e-16 * norm2 {
            continue; // a complex pair: not the ellipse
        }
        let a = [v[0].re, v[1].re, v[2].re];
        let cond = (4.0 * a[0] * a[2] - a[1] * a[1]) / norm2;
        if cond > 1e-12 {
            let lam = vals[k].re.abs();
            if best.is_none_or(|(l, _)| lam < l) {
                best = Some((lam, a));
            }
        }
    }
    let (_, a1) = best.ok_or_else(|| singular("no eigenvector satisfies 4AC − B² > 0 (the points do not lie on an ellipse)"))?;
    let a1m = Mat::<f64>::from_fn(3, 1, |i, _| a1[i]);
    let a2m = &t * &a1m;
    let (ca, cb, cc, cd, ce, cf) = (a1[0], a1[1], a1[2], a2m[(0, 0)], a2m[(1, 0)], a2m[(2, 0)]);
    // Centre in normalised coordinates: [[2A, B], [B, 2C]] c = −(D, E).
    let det = 4.0 * ca * cc - cb * cb;
    let ux = (cb * ce - 2.0 * cc * cd) / det;
    let uy = (cb * cd - 2.0 * ca * ce) / det;
    let mut f0 = cf + (cd * ux + ce * uy) / 2.0;
    // Quadratic form in the original units: Q = S⁻¹ Q' S⁻¹, S = diag(sx, sy).
    let mut q = Mat::<f64>::from_fn(2, 2, |i, j| match (i, j) {
        (0, 0) => ca / (sx * sx),
        (1, 1) => cc / (sy * sy),
        _ => cb / (2.0 * sx * sy),
    });
    if f0 > 0.0 {
        f0 = -f0;
        q = -q;
    }
    let qe = q.self_adjoint_eigen(Side::Lower).map_err(|_| singular("the 2 × 2 eigenproblem did not converge"))?;
    let (l1, l2) = (qe.S().column_vector()[0], qe.S().column_vector()[1]);
    if !(l1 > 0.0 && l2 > 0.0 && f0 < 0.0) {
        return Err(singular("the fitted conic is not a real ellipse"));
    }
    let (semi_major, semi_minor) = ((-f0 / l1).sqrt(), (-f0 / l2).sqrt());
    let (vx, vy) = (qe.U()[(0, 0)], qe.U()[(1, 0)]);
    let mut angle = vy.atan2(vx);
    if angle <= -PI / 2.0 {
        angle += PI;
    } else if angle > PI / 2.0 {
        angle -= PI;
    }
    let e = Ellipse { centre: [mx + sx * ux, my + sy * uy], semi_major, semi_minor, angle };
    if !(e.centre.iter().all(|c| c.is_finite()) && semi_major.is_finite() && semi_minor > 0.0) {
        return Err(singular("the fitted ellipse is degenerate"));
    }
    Ok(e)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn points(e: &Ellipse, n: usize, noise: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let (s, c) = e.angle.sin_cos();
        (0..n)
            .map(|k| {
                let t = 2.0 * PI * k as f64 / n as f64 * 7.3; // several laps, uneven phase
                let (u, v) = (e.semi_major * t.cos(), e.semi_minor * t.sin());
                let nx: f64 = rng.sample(rand_distr::StandardNormal);
                let ny: f64 = rng.sample(rand_distr::StandardNormal);
                (e.centre[0] + c * u - s * v + noise * nx, e.centre[1] + s * u + c * v + noise * ny)
            })
            .unzip()
    }

    #[test]
    fn recovers_a_rotated_ellipse_from_noisy_points() {
        // op around 50 %, pv in small engineering units: very different scales.
        let truth = Ellipse { centre: [50.0, 10.0], semi_major: 4.0, semi_minor: 1.5, angle: 0.6 };
        for &(scale_y, noise) in &[(1.0, 0.05), (0.02, 0.0)] {
            let (x, y0) = points(&truth, 2000, noise, 1);
            let y: Vec<f64> = y0.iter().map(|v| 10.0 + (v - 10.0) * scale_y).collect();
            let e = fit_ellipse(&x, &y).unwrap();
            if scale_y == 1.0 {
                assert!((e.centre[0] - 50.0).abs() < 0.02 && (e.centre[1] - 10.0).abs() < 0.02, "{e:?}");
                assert!((e.semi_major - 4.0).abs() < 0.03 && (e.semi_minor - 1.5).abs() < 0.03, "{e:?}");
                assert!((e.angle - 0.6).abs() < 0.01, "{e:?}");
                // Width along x: from the formula and from the chord itself.
                let w = truth.width_x();
                let (s, c) = truth.angle.sin_cos();
                let a_coef = c * c / 16.0 + s * s / 2.25; // Q(1, 0) with −F₀ = 1
                assert!((w - 2.0 / a_coef.sqrt()).abs() < 1e-12);
                assert!((e.width_x() - w).abs() < 0.02 * w, "{} vs {w}", e.width_x());
                let q = fit_quality(&e, &x, &y, 0.1);
                assert!(q.within_band > 0.99 && q.rms_radius_error < 0.03, "{q:?}");
            } else {
                // Exact points, y squeezed 50×: the x-width is unchanged.
                assert!((e.width_x() - truth.width_x()).abs() < 1e-8, "{} vs {}", e.width_x(), truth.width_x());
                assert!((e.extent_x() - truth.extent_x()).abs() < 1e-8);
                assert!((e.centre[1] - 10.0).abs() < 1e-10);
            }
        }
    }

    #[test]
    fn width_through_the_centre() {
        // A point on the ellipse at y = y_c, x = x_c ± width/2.
        let e = Ellipse { centre: [1.0, 2.0], semi_major: 3.0, semi_minor: 1.0, angle: -1.0 };
        let w = e.width_x();
        assert!((e.radius(1.0 + w / 2.0, 2.0) - 1.0).abs() < 1e-12);
        assert!((e.radius(1.0 - w / 2.0, 2.0) - 1.0).abs() < 1e-12);
        assert!(w < e.extent_x());
    }

    #[test]
    fn degenerate_points_are_refused() {
        let x: Vec<f64> = (0..50).map(f64::from).collect();
        let line: Vec<f64> = x.iter().map(|v| 2.0 * v + 1.0).collect();
        assert!(matches!(fit_ellipse(&x, &line), Err(Error::Singular { .. })));
        assert!(matches!(fit_ellipse(&x, &[1.0; 50]), Err(Error::Singular { .. })));
        assert!(matches!(fit_ellipse(&x[..5], &line[..5]), Err(Error::EmptySelection { .. })));
        assert!(matches!(fit_ellipse(&x, &line[..3]), Err(Error::BadLayout { .. })));
    }
}
