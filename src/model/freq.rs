//! Frequency grids, H∞ norms and magnitude curves, for any frequency
//! response given as a function ω ↦ G(ω) (a discrete [`Tf`] in rad/sample,
//! a continuous model in rad/s, a product of several).
//!
//! - Grids: [`linear_grid`] (0 … π rad/sample, both ends included) and
//!   [`log_grid`] (ω_min … π), or [`log_grid_between`] for any band (e.g.
//!   rad/s for a continuous model).
//! - [`peak`]: sup |G| on a grid (§6.2.4, ‖G‖∞ = sup_ω |G(jω)|), the grid
//!   maximum refined by a golden-section search on the bracket formed by its
//!   two neighbours (relative tolerance [`PEAK_TOL`] in ω, at most 200
//!   iterations). The refinement finds the local maximum inside that
//!   bracket; a grid that misses a peak narrower than its spacing misses it,
//!   so use enough points (a log grid for lightly damped low-frequency
//!   modes).
//! - [`hinf_norm`]: ‖G‖∞ of a discrete [`Tf`] on the union of a linear and a
//!   log grid, refined.
//! - [`phase_margin`]: gain crossovers of a loop L(ω) on a grid, refined by
//!   bisection, with the phase margin and the delay margin PM/ω_c (the dead
//!   time that brings the loop to the stability limit, §6.4.1 example 1).
//! - [`magnitudes`], [`trapezoid`]: |·| curves and their integrals.
//!
//! ```
//! use forensics::model::{freq, tf::Tf};
//! // 1/(1 − 0.9 q⁻¹) peaks at ω = 0 with 1/(1 − 0.9) = 10.
//! let g = Tf::new(vec![1.0], vec![1.0, -0.9], 0).unwrap();
//! let p = freq::hinf_norm(&g, 512);
//! assert!((p.value - 10.0).abs() < 1e-9 && p.omega.abs() < 1e-6);
//! ```

use std::f64::consts::PI;

use serde::Serialize;

use crate::model::poly::c64;
use crate::model::tf::Tf;

/// Relative tolerance of the golden-section refinement of a peak, in ω.
pub const PEAK_TOL: f64 = 1e-10;

/// n equally spaced frequencies 0, π/(n−1), …, π rad/sample (DC and Nyquist
/// included).
///
/// # Panics
/// If n < 2.
#[track_caller]
pub fn linear_grid(n: usize) -> Vec<f64> {
    assert!(n >= 2, "linear_grid needs at least 2 points");
    (0..n).map(|k| PI * k as f64 / (n - 1) as f64).collect()
}

/// n log-spaced frequencies from `omega_min` to π rad/sample.
///
/// # Panics
/// As [`log_grid_between`].
#[track_caller]
pub fn log_grid(omega_min: f64, n: usize) -> Vec<f64> {
    log_grid_between(omega_min, PI, n)
}

/// n log-spaced frequencies from `lo` to `hi` (both included), any unit.
///
/// # Panics
/// If n < 2 or not 0 < lo < hi.
#[track_caller]
pub fn log_grid_between(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    assert!(n >= 2 && lo > 0.0 && hi > lo && hi.is_finite(), "log grid needs n ≥ 2 and 0 < lo < hi (got {n}, {lo}, {hi})");
    let (a, b) = (lo.ln(), hi.ln());
    (0..n).map(|k| if k + 1 == n { hi } else { (a + (b - a) * k as f64 / (n - 1) as f64).exp() }).collect()
}

/// The largest |G| over a band and where it is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Peak {
    /// sup |G(ω)|.
    pub value: f64,
    /// The ω where it is reached (unit of the grid).
    pub omega: f64,
}

/// |G(ω)| at every grid point.
pub fn magnitudes(g: impl Fn(f64) -> c64, grid: &[f64]) -> Vec<f64> {
    grid.iter().map(|&w| g(w).norm()).collect()
}

/// sup_ω |G(ω)| over a sorted grid, refined by golden section between the
/// neighbours of the grid maximum (module docs). Non-finite magnitudes are
/// skipped (a pole on the grid); an empty grid or one with no finite value
/// gives `value = NaN` at ω = NaN, which callers must check.
pub fn peak(g: impl Fn(f64) -> c64, grid: &[f64]) -> Peak {
    let mag = |w: f64| g(w).norm();
    let mut best: Option<(usize, f64)> = None;
    for (i, &w) in grid.iter().enumerate() {
        let m = mag(w);
        if m.is_finite() && best.is_none_or(|(_, b)| m > b) {
            best = Some((i, m));
        }
    }
    let Some((i, m)) = best else { return Peak { value: f64::NAN, omega: f64::NAN } };
    if grid.len() < 2 {
        return Peak { value: m, omega: grid[i] };
    }
    let lo = grid[i.saturating_sub(1)];
    let hi = grid[(i + 1).min(grid.len() - 1)];
    let (w, v) = golden_max(&mag, lo, hi);
    if v.is_finite() && v > m { Peak { value: v, omega: w } } else { Peak { value: m, omega: grid[i] } }
}

/// Golden-section search for the maximum of f on [a, b].
fn golden_max(f: &impl Fn(f64) -> f64, mut a: f64, mut b: f64) -> (f64, f64) {
    let r = (5f64.sqrt() - 1.0) / 2.0;
    let mut c = b - r * (b - a);
    let mut d = a + r * (b - a);
    let (mut fc, mut fd) = (f(c), f(d));
    for _ in 0..200 {
        if (b - a).abs() <= PEAK_TOL * (1.0 + a.abs().max(b.abs())) {
            break;
        }
        if fc > fd {
            b = d;
            d = c;
            fd = fc;
            c = b - r * (b - a);
            fc = f(c);
        } else {
            a = c;
            c = d;
            fc = fd;
            d = a + r * (b - a);
            fd = f(d);
        }
    }
    // Compare the interior estimate with the bracket ends (a monotone |G|).
    let mid = 0.5 * (a + b);
    [(mid, f(mid)), (a, f(a)), (b, f(b))]
        .into_iter()
        .filter(|(_, v)| v.is_finite())
        .fold((mid, f64::NEG_INFINITY), |acc, x| if x.1 > acc.1 { x } else { acc })
}

/// ‖G‖∞ of a discrete transfer function: [`peak`] on the union of
/// `linear_grid(n)` and `log_grid(1e-4, n)`, ω in rad/sample.
///
/// # Panics
/// If n < 2.
#[track_caller]
pub fn hinf_norm(g: &Tf, n: usize) -> Peak {
    peak(|w| g.freq_response(w), &union_grid(n))
}

/// The sorted union of `linear_grid(n)` and `log_grid(1e-4, n)`.
///
/// # Panics
/// If n < 2.
#[track_caller]
pub fn union_grid(n: usize) -> Vec<f64> {
    let mut grid = linear_grid(n);
    grid.extend(log_grid(1e-4, n));
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    grid
}

/// A gain crossover of a loop L (|L(ω_c)| = 1) and its margins.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Crossover {
    /// ω_c (unit of the grid).
    pub omega: f64,
    /// Phase margin π + arg L(ω_c), wrapped to (−π, π], radians.
    pub phase_margin_rad: f64,
    /// Delay margin PM/ω_c: the extra dead time (1/unit of ω) that closes
    /// the margin; negative when the margin is.
    pub delay_margin: f64,
}

/// Every gain crossover of L on a sorted grid (sign changes of |L| − 1,
/// refined by 100 bisections), with phase and delay margins, in ascending ω.
pub fn phase_margin(l: impl Fn(f64) -> c64, grid: &[f64]) -> Vec<Crossover> {
    let h = |w: f64| l(w).norm() - 1.0;
    let mut out = Vec::new();
    for win in grid.windows(2) {
        let (mut a, mut b) = (win[0], win[1]);
        let (mut fa, fb) = (h(a), h(b));
        if !(fa.is_finite() && fb.is_finite())
            || fa.signum() == fb.signum()
            || fa == 0.0 && out.last().is_some_and(|c: &Crossover| c.omega == a)
        {
            continue;
        }
        for _ in 0..100 {
            let m = 0.5 * (a + b);
            let fm = h(m);
            if fm.signum() == fa.signum() {
                a = m;
                fa = fm;
            } else {
                b = m;
            }
        }
        let w = 0.5 * (a + b);
        let pm = wrap_pi(PI + l(w).arg());
        out.push(Crossover { omega: w, phase_margin_rad: pm, delay_margin: pm / w });
    }
    out
}

fn wrap_pi(x: f64) -> f64 {
    let y = (x + PI).rem_euclid(2.0 * PI) - PI;
    if y == -PI { PI } else { y }
}

/// Trapezoidal ∫ y dx over sorted abscissae x.
///
/// # Panics
/// If `x` and `y` differ in length.
#[track_caller]
pub fn trapezoid(x: &[f64], y: &[f64]) -> f64 {
    assert_eq!(x.len(), y.len(), "trapezoid: lengths differ");
    x.windows(2).zip(y.windows(2)).map(|(xw, yw)| 0.5 * (xw[1] - xw[0]) * (yw[0] + yw[1])).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grids_span_the_band() {
        let g = linear_grid(5);
        assert_eq!(g.len(), 5);
        assert_eq!((g[0], g[4]), (0.0, PI));
        let l = log_grid(1e-3, 4);
        assert!((l[0] - 1e-3).abs() < 1e-15 && l[3] == PI && (l[1] / l[0] - l[2] / l[1]).abs() < 1e-9);
    }

    #[test]
    fn resonance_peak_is_refined_between_grid_points() {
        // Lightly damped pair at r = 0.98, θ = 0.7: a peak a coarse grid misses by far.
        let (r, th) = (0.98f64, 0.7f64);
        let g = Tf::new(vec![1.0], vec![1.0, -2.0 * r * th.cos(), r * r], 0).unwrap();
        let fine = peak(|w| g.freq_response(w), &linear_grid(200_001));
        let coarse = peak(|w| g.freq_response(w), &linear_grid(101));
        assert!((coarse.value - fine.value).abs() < 1e-6 * fine.value, "{coarse:?} vs {fine:?}");
        assert!((coarse.omega - fine.omega).abs() < 1e-6);
    }

    #[test]
    fn phase_margin_of_an_integrator_loop() {
        // L = K/(jω) e^{−jωθ}: crossover ω = K, PM = π/2 − Kθ, delay margin PM/K.
        let (k, th) = (0.5, 1.0);
        let l = |w: f64| c64::new(0.0, -k / w) * c64::new(0.0, -w * th).exp();
        let c = phase_margin(l, &log_grid_between(1e-3, 10.0, 500));
        assert_eq!(c.len(), 1);
        assert!((c[0].omega - k).abs() < 1e-10);
        assert!((c[0].phase_margin_rad - (PI / 2.0 - k * th)).abs() < 1e-9);
        assert!((c[0].delay_margin - (PI / 2.0 - k * th) / k).abs() < 1e-8);
    }

    #[test]
    fn trapezoid_integrates_linear_exactly() {
        let x = linear_grid(11);
        let y: Vec<f64> = x.iter().map(|w| 2.0 * w + 1.0).collect();
        assert!((trapezoid(&x, &y) - (PI * PI + PI)).abs() < 1e-12);
    }
}
