//! Zero-phase FFT-domain band-pass and the dominant oscillation frequency:
//! the pre-processing of the pv–op plot (Choudhury et al. 2006 keep only the
//! band around the oscillation frequency before fitting the ellipse).

use faer::c64;
use rustfft::FftPlanner;

use crate::dsp::{Detrend, WelchOptions, Window, detrend_in_place, next_fast_len, welch_auto};

/// `x` with everything outside [lo, hi] cycles/sample removed.
///
/// The series loses its least-squares line, is padded with zeros to a
/// 2·3·5-smooth length N, transformed, every bin k/N (and its mirror N − k)
/// outside [lo, hi] is set to 0, and the inverse transform is cut back to n
/// samples. The mask is real and symmetric, so the filter has zero phase:
/// the band keeps its timing, and the pv–op phase lag (what opens the
/// ellipse) is untouched. The ideal (brick-wall) mask rings near the ends;
/// callers drop about a period at each end.
pub(crate) fn band_pass(x: &[f64], lo: f64, hi: f64) -> Vec<f64> {
    let n = x.len();
    let nf = next_fast_len(n);
    let mut tmp = x.to_vec();
    detrend_in_place(&mut tmp, Detrend::Linear);
    let mut planner = FftPlanner::<f64>::new();
    let fwd = planner.plan_fft_forward(nf);
    let inv = planner.plan_fft_inverse(nf);
    let mut buf: Vec<c64> = tmp.iter().map(|&v| c64::new(v, 0.0)).chain(std::iter::repeat(c64::new(0.0, 0.0))).take(nf).collect();
    fwd.process(&mut buf);
    for (k, b) in buf.iter_mut().enumerate() {
        let f = k.min(nf - k) as f64 / nf as f64;
        if !(f >= lo && f <= hi) {
            *b = c64::new(0.0, 0.0);
        }
    }
    inv.process(&mut buf);
    buf[..n].iter().map(|b| b.re / nf as f64).collect()
}

/// The frequency (cycles/sample) of the largest Welch spectral peak of `x`
/// and the segment length used, or `None` when `x` is too short or flat.
///
/// Welch: Hann window, 50 % overlap, linear detrending per segment, L the
/// largest power of two ≤ n/4 (at least 4 segments), between 64 and 4 096.
/// Bins 0 and 1 (trends, a cycle per segment or fewer) are skipped; the
/// peak is refined by a parabola through the log-spectrum at the peak and
/// its two neighbours.
pub(crate) fn dominant_frequency(x: &[f64]) -> Option<f64> {
    let n = x.len();
    if n < 256 {
        return None;
    }
    let l = (1usize << (usize::BITS - 1 - (n / 4).leading_zeros())).clamp(64, 4096);
    // The peak's place does not depend on the scale: work at unit scale so
    // that 1e300 does not overflow the spectrum nor 1e-300 underflow it.
    let scale = x.iter().fold(0.0f64, |m, v| m.max(v.abs()));
    if !(scale > 0.0 && scale.is_finite()) {
        return None;
    }
    let unit: Vec<f64> = x.iter().map(|v| v / scale).collect();
    let s = welch_auto(&unit, &WelchOptions::new(l, l / 2, Window::Hann, Detrend::Linear)).ok()?;
    let p: Vec<f64> = s.values.iter().map(|v| v.re).collect();
    let (k, &pk) = p.iter().enumerate().skip(2).take(p.len().saturating_sub(3)).max_by(|a, b| a.1.total_cmp(b.1))?;
    if !(pk > 0.0 && pk.is_finite()) {
        return None;
    }
    // Neighbours floored above zero (ln 0 = −∞ would make the parabola NaN).
    let floor = (pk * 1e-300).max(f64::MIN_POSITIVE);
    let (a, b, c) = (p[k - 1].max(floor).ln(), pk.ln(), p[k + 1].max(floor).ln());
    let den = a - 2.0 * b + c;
    let delta = if den < 0.0 { (0.5 * (a - c) / den).clamp(-0.5, 0.5) } else { 0.0 };
    let delta = if delta.is_finite() { delta } else { 0.0 };
    Some((k as f64 + delta) / l as f64)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    #[test]
    fn keeps_the_band_and_its_phase() {
        let n = 5000;
        let x: Vec<f64> = (0..n)
            .map(|t| {
                let t = t as f64;
                (2.0 * PI * 0.01 * t + 0.3).sin() + 0.5 * (2.0 * PI * 0.2 * t).sin() + 0.001 * t
            })
            .collect();
        let y = band_pass(&x, 0.005, 0.015);
        for (t, v) in y.iter().enumerate().take(4500).skip(500) {
            let want = (2.0 * PI * 0.01 * t as f64 + 0.3).sin();
            assert!((v - want).abs() < 0.05, "t = {t}: {v} vs {want}");
        }
    }

    #[test]
    fn finds_the_oscillation() {
        let n = 8640;
        let x: Vec<f64> = (0..n).map(|t| (2.0 * PI * t as f64 / 385.0).sin() + 1e-3 * t as f64).collect();
        let f = dominant_frequency(&x).unwrap();
        assert!((f - 1.0 / 385.0).abs() < 0.1 / 385.0, "{f}");
        assert_eq!(dominant_frequency(&x[..100]), None);
    }
}
