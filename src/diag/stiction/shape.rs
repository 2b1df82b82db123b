//! Shape and pattern methods for oscillating loops: oscillation detection
//! (regularity of the autocorrelation's zero crossings), Horch's
//! cross-correlation test for self-regulating loops, its variant for
//! integrating loops (the distribution of the second difference of pv), and
//! the curve fitting of He, Wang, Pottmann & Qin (2007).
//!
//! # References
//! N. F. Thornhill, B. Huang, H. Zhang, "Detection of multiple oscillations
//! in control loops", J. Process Control 13 (2003) 91–100. A. Horch, "A
//! simple method for detection of stiction in control valves", Control Eng.
//! Practice 7 (1999) 1221–1231. A. Horch, A. J. Isaksson, "Detection of
//! valve stiction in integrating processes", ECC 2001. Q. P. He, J. Wang,
//! M. Pottmann, S. J. Qin, "A curve fitting method for detecting valve
//! stiction in oscillating control loops", Ind. Eng. Chem. Res. 46 (2007)
//! 4549–4560.

use std::f64::consts::PI;

use serde::Serialize;

use crate::diag::nonlinearity::bandpass::band_pass;
use crate::dsp::{Detrend, detrend, oscillation_period};

/// A regular oscillation of a signal.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Oscillation {
    /// Period, samples.
    pub period: f64,
    /// Regularity r = T̄ / (3 σ_T) of the intervals between the
    /// autocorrelation's zero crossings (Thornhill et al. 2003): > 1 regular.
    pub regularity: f64,
    /// Cycles in the analysed stretch, N / period.
    pub cycles: f64,
}

/// Regular oscillation of `x` (linear trend removed), if any: regularity
/// above `min_regularity`, at least `min_period` samples per cycle and
/// `min_cycles` cycles.
pub(crate) fn oscillation(x: &[f64], min_regularity: f64, min_period: f64, min_cycles: f64) -> Option<Oscillation> {
    if x.len() < 32 {
        return None;
    }
    let d = detrend(x, Detrend::Linear);
    let (period, regularity) = oscillation_period(&d, 1.0)?;
    let cycles = x.len() as f64 / period;
    let regularity = regularity.min(1e6);
    (regularity > min_regularity && period >= min_period && cycles >= min_cycles).then_some(Oscillation { period, regularity, cycles })
}

/// Horch's test: the cross-correlation of op and pv over lags within a
/// period, and its phase.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct HorchCcf {
    /// r(0): ≈ 0 for an odd CCF, ≈ ±1 for an even one.
    pub r0: f64,
    /// |θ| / (π/2) ∈ [0, 1]: 1 odd (stiction), 0 even (no stiction).
    pub oddness: f64,
}

/// Horch's CCF test on one stretch. The CCF r(τ) = Σ ũ(t) ỹ(t + τ)/(N σ_u σ_y)
/// of the detrended, low-passed (below 3/P) op and pv is fitted by
/// A cos ωτ + B sin ωτ over |τ| ≤ P/2 (ω = 2π/P); its phase φ, less the
/// process delay ω d, is θ's distance from the nearest multiple of π. For a
/// sinusoidal CCF this is the zero-crossing reading
/// θ = (π/2)(τ_r + τ_l)/(τ_r − τ_l) of Horch (1999); the fit uses every lag
/// instead of two crossings, so noise moves it less.
pub(crate) fn horch(op: &[f64], pv: &[f64], period: f64, delay: f64) -> Result<HorchCcf, String> {
    let n = op.len();
    let half = (period / 2.0).round() as usize;
    if half < 3 || n < 4 * half {
        return Err(format!("{n} samples hold fewer than 2 periods of {period:.0}"));
    }
    let fc = (3.0 / period).min(0.5);
    let u = band_pass(op, 0.0, fc);
    let y = band_pass(pv, 0.0, fc);
    let su = (u.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    let sy = (y.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    if !(su > 0.0 && sy > 0.0) {
        return Err("op or pv does not vary".into());
    }
    let r = |tau: isize| -> f64 {
        let mut s = 0.0;
        for t in 0..n as isize {
            let k = t + tau;
            if k >= 0 && (k as usize) < n {
                s += u[t as usize] * y[k as usize];
            }
        }
        s / (n as f64 * su * sy)
    };
    let w = 2.0 * PI / period;
    let (mut cc, mut cs, mut ss, mut rc, mut rs) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let mut r0 = 0.0;
    for tau in -(half as isize)..=half as isize {
        let v = r(tau);
        if tau == 0 {
            r0 = v;
        }
        let (s, c) = (w * tau as f64).sin_cos();
        cc += c * c;
        cs += c * s;
        ss += s * s;
        rc += v * c;
        rs += v * s;
    }
    let det = cc * ss - cs * cs;
    if det.abs() < 1e-12 {
        return Err("the CCF fit is singular".into());
    }
    let a = (ss * rc - cs * rs) / det;
    let b = (cc * rs - cs * rc) / det;
    let phi = b.atan2(a) - w * delay;
    let d = phi.rem_euclid(PI);
    let theta = d.min(PI - d);
    Ok(HorchCcf { r0, oddness: (theta / (PI / 2.0)).clamp(0.0, 1.0) })
}

/// Horch & Isaksson's integrating-loop variant, read as the kurtosis of the
/// second difference of pv low-passed to 8 harmonics (≥ 5 samples per
/// cycle of the 8th kept): a triangular pv (a sticky valve on an
/// integrating process) has a second difference that is zero but for spikes
/// at the corners (peaked, kurtosis well above the Gaussian 3), a
/// sinusoidal pv one that is itself sinusoidal (two-humped, kurtosis 1.5).
pub(crate) fn second_difference_kurtosis(pv: &[f64], period: f64) -> Result<f64, String> {
    let n = pv.len();
    let trim = (period / 2.0).ceil() as usize;
    if n < 2 * trim + 3 * period as usize {
        return Err(format!("{n} samples hold fewer than 3 periods of {period:.0}"));
    }
    let fc = (8.0 / period).min(0.45);
    let y = band_pass(pv, 0.0, fc);
    let d2: Vec<f64> = y[trim..n - trim].windows(3).map(|w| w[2] - 2.0 * w[1] + w[0]).collect();
    let m = d2.iter().sum::<f64>() / d2.len() as f64;
    let m2 = d2.iter().map(|v| (v - m).powi(2)).sum::<f64>() / d2.len() as f64;
    let m4 = d2.iter().map(|v| (v - m).powi(4)).sum::<f64>() / d2.len() as f64;
    if !(m2 > 0.0) {
        return Err("pv's second difference is zero".into());
    }
    Ok(m4 / (m2 * m2))
}

/// He et al.'s curve fitting: sinusoid against triangle per half-cycle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CurveFit {
    /// SI = MSE_sin / (MSE_sin + MSE_tri) ∈ [0, 1]: above ½ triangular
    /// (stiction), below ½ sinusoidal.
    pub index: f64,
    /// Half-cycles fitted.
    pub half_cycles: usize,
}

/// He et al. (2007): `x` (op for self-regulating loops, pv for integrating
/// ones) detrended and low-passed below 5/P is split at its zero crossings
/// (with a hysteresis of a tenth of its standard deviation) into
/// half-cycles; each of at least 8 samples is fitted by a half sinusoid
/// (c + a sin ωt + b cos ωt, ω within ±20 % of π/length) and by a triangle
/// (two straight lines joined at an apex searched over the samples), both
/// by least squares; SI compares the summed squared residuals.
pub(crate) fn curve_fit(x: &[f64], period: f64) -> Result<CurveFit, String> {
    let n = x.len();
    let fc = (5.0 / period).min(0.5);
    let y = band_pass(x, 0.0, fc);
    let sd = (y.iter().map(|v| v * v).sum::<f64>() / n as f64).sqrt();
    if !(sd > 0.0) {
        return Err("the signal does not vary".into());
    }
    let h = 0.1 * sd;
    // Zero crossings with hysteresis: the state changes only beyond ±h; the
    // crossing is where y last changed sign before that.
    let mut crossings: Vec<usize> = Vec::new();
    let mut state = 0i8;
    for t in 0..n {
        let s = if y[t] > h {
            1
        } else if y[t] < -h {
            -1
        } else {
            0
        };
        if s != 0 && s != state {
            if state != 0 {
                let mut k = t;
                while k > 0 && (y[k - 1] < 0.0) == (s < 0) {
                    k -= 1;
                }
                crossings.push(k);
            }
            state = s;
        }
    }
    let (mut e_sin, mut e_tri, mut count) = (0.0, 0.0, 0usize);
    for w in crossings.windows(2) {
        let seg = &y[w[0]..w[1]];
        if seg.len() < 8 {
            continue;
        }
        e_sin += sine_rss(seg);
        e_tri += triangle_rss(seg);
        count += 1;
    }
    if count < 4 {
        return Err(format!("{count} half-cycles of 8 samples or more (4 needed)"));
    }
    let total = e_sin + e_tri;
    let index = if total > 0.0 { e_sin / total } else { 0.5 };
    Ok(CurveFit { index, half_cycles: count })
}

/// Least-squares fit of c + a sin ωt + b cos ωt over ω ∈ π/m · [0.8, 1.2].
fn sine_rss(y: &[f64]) -> f64 {
    let m = y.len() as f64;
    let mut best = f64::INFINITY;
    for f in [0.8, 0.9, 1.0, 1.1, 1.2] {
        let w = f * PI / m;
        let cols: Vec<[f64; 3]> = (0..y.len())
            .map(|t| {
                let (s, c) = (w * (t as f64 + 0.5)).sin_cos();
                [1.0, s, c]
            })
            .collect();
        best = best.min(lstsq3_rss(&cols, y));
    }
    best
}

/// Least-squares fit of c + s₁ min(t − t_a, 0) + s₂ max(t − t_a, 0) over apexes t_a.
fn triangle_rss(y: &[f64]) -> f64 {
    let m = y.len();
    let step = (m / 40).max(1);
    let mut best = f64::INFINITY;
    let mut apex = 1;
    while apex + 1 < m {
        let ta = apex as f64;
        let cols: Vec<[f64; 3]> = (0..m)
            .map(|t| {
                let d = t as f64 - ta;
                [1.0, d.min(0.0), d.max(0.0)]
            })
            .collect();
        best = best.min(lstsq3_rss(&cols, y));
        apex += step;
    }
    best
}

/// RSS of the least-squares fit of y on three columns (3 × 3 normal
/// equations by Cramer's rule: one small solve per candidate of the grids).
fn lstsq3_rss(cols: &[[f64; 3]], y: &[f64]) -> f64 {
    let mut g = [[0.0f64; 3]; 3];
    let mut b = [0.0f64; 3];
    let mut yy = 0.0;
    for (c, &v) in cols.iter().zip(y) {
        for i in 0..3 {
            for j in 0..3 {
                g[i][j] += c[i] * c[j];
            }
            b[i] += c[i] * v;
        }
        yy += v * v;
    }
    let det3 = |m: &[[f64; 3]; 3]| {
        m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1]) - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
            + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
    };
    let d = det3(&g);
    if !(d.abs() > 1e-12 * (g[0][0] * g[1][1] * g[2][2]).abs()) {
        return yy - b[0] * b[0] / g[0][0].max(1e-300);
    }
    let mut x = [0.0f64; 3];
    for (k, xk) in x.iter_mut().enumerate() {
        let mut mk = g;
        for i in 0..3 {
            mk[i][k] = b[i];
        }
        *xk = det3(&mk) / d;
    }
    (yy - (x[0] * b[0] + x[1] * b[1] + x[2] * b[2])).max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn triangle(n: usize, p: f64) -> Vec<f64> {
        (0..n)
            .map(|t| {
                let ph = (t as f64 / p).fract();
                if ph < 0.5 { 4.0 * ph - 1.0 } else { 3.0 - 4.0 * ph }
            })
            .collect()
    }

    #[test]
    fn sine_and_triangle_are_told_apart() {
        let (n, p) = (1200, 60.0);
        let noise = crate::testing::noise(n, 3);
        let sine: Vec<f64> = (0..n).map(|t| (2.0 * PI * t as f64 / p).sin() + 0.002 * noise[t]).collect();
        let tri: Vec<f64> = triangle(n, p).iter().zip(&noise).map(|(a, b)| a + 0.002 * b).collect();
        let os = oscillation(&sine, 1.0, 6.0, 3.0).unwrap();
        assert!((os.period - p).abs() < 2.0, "{os:?}");
        let cs = curve_fit(&sine, p).unwrap();
        let ct = curve_fit(&tri, p).unwrap();
        assert!(cs.index < 0.4 && ct.index > 0.6, "{cs:?} {ct:?}");
        let ks = second_difference_kurtosis(&sine, p).unwrap();
        let kt = second_difference_kurtosis(&tri, p).unwrap();
        assert!(ks < 2.2 && kt > 4.0, "{ks} {kt}");
        // Noise alone has no regular oscillation.
        assert!(oscillation(&noise, 1.0, 6.0, 3.0).is_none());
    }

    #[test]
    fn horch_reads_odd_and_even_ccfs() {
        let (n, p) = (1200, 50.0);
        let w = 2.0 * PI / p;
        let op: Vec<f64> = (0..n).map(|t| (w * t as f64).sin()).collect();
        let antiphase: Vec<f64> = (0..n).map(|t| -(w * t as f64).sin()).collect();
        let quarter: Vec<f64> = (0..n).map(|t| (w * t as f64 + PI / 2.0).sin()).collect();
        assert!(horch(&op, &antiphase, p, 0.0).unwrap().oddness < 0.05);
        let q = horch(&op, &quarter, p, 0.0).unwrap();
        assert!(q.oddness > 0.95 && q.r0.abs() < 0.1, "{q:?}");
        // A pure delay of a quarter period is removed before reading θ.
        let delayed: Vec<f64> = (0..n).map(|t| -(w * (t as f64 - p / 4.0)).sin()).collect();
        assert!(horch(&op, &delayed, p, p / 4.0).unwrap().oddness < 0.05);
    }
}
