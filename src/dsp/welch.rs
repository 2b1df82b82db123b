//! Segment-averaged (Welch) spectra: split a series into overlapping
//! segments, detrend and window each, average the periodograms.
//!
//! Normalisation: P̂_xy(ω_k) = (1/S) Σ_s X_s(k) conj(Y_s(k)) / Σ_t w_t², with
//! X_s the DFT of the windowed segment s, S the number of segments and w the
//! window. With the rectangular window this is the average of the
//! segments' periodograms in the convention of Eq. 2.7 (d d^*/L), so the two
//! estimators share a scale: for white noise of variance σ², both are ≈ σ².
//! Frequencies are k/L, k = 0 … ⌊L/2⌋ (DC included), L the segment length.
//!
//! ```
//! use forensics::dsp::{welch_auto, Detrend, Window, WelchOptions};
//! let x: Vec<f64> = (0..4096).map(|t| (2.0 * std::f64::consts::PI * 0.125 * t as f64).sin()).collect();
//! let opts = WelchOptions::new(256, 128, Window::Hann, Detrend::Mean);
//! let s = welch_auto(&x, &opts).unwrap();
//! let kmax = s.values.iter().enumerate().max_by(|a, b| a.1.re.total_cmp(&b.1.re)).unwrap().0;
//! assert_eq!(kmax, 32); // 0.125 · 256
//! ```

use std::f64::consts::PI;

use faer::c64;
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};

use super::detrend::{Detrend, detrend_in_place};
use super::fourier::check_columns;
use crate::error::{Error, Result};

/// Data window applied to each segment.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Window {
    /// w_t = 1.
    Rectangular,
    /// Periodic Hann, w_t = ½(1 − cos 2πt/L), t = 0 … L − 1.
    Hann,
}

impl Window {
    /// The L window values.
    pub fn values(self, len: usize) -> Vec<f64> {
        match self {
            Window::Rectangular => vec![1.0; len],
            Window::Hann => (0..len).map(|t| 0.5 * (1.0 - (2.0 * PI * t as f64 / len as f64).cos())).collect(),
        }
    }
}

/// How to cut and treat segments.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[non_exhaustive]
pub struct WelchOptions {
    /// Segment length L in samples. Default: 256.
    pub segment_len: usize,
    /// Samples shared by consecutive segments (< L). Default: 128 (50 %).
    pub overlap: usize,
    /// Window applied to each segment. Default: Hann.
    pub window: Window,
    /// What each segment loses before windowing. Default: mean.
    pub detrend: Detrend,
}

impl Default for WelchOptions {
    fn default() -> Self {
        WelchOptions { segment_len: 256, overlap: 128, window: Window::Hann, detrend: Detrend::Mean }
    }
}

impl WelchOptions {
    /// Options with every field given (the detrending is always explicit).
    pub fn new(segment_len: usize, overlap: usize, window: Window, detrend: Detrend) -> Self {
        WelchOptions { segment_len, overlap, window, detrend }
    }

    /// Check the options.
    ///
    /// # Errors
    /// [`Error::BadOption`] for L < 2 or overlap ≥ L.
    pub fn validate(&self) -> Result<()> {
        if self.segment_len < 2 {
            return Err(Error::BadOption { option: "segment_len", detail: format!("{} < 2", self.segment_len) });
        }
        if self.overlap >= self.segment_len {
            return Err(Error::BadOption {
                option: "overlap",
                detail: format!("overlap {} must be below the segment length {}", self.overlap, self.segment_len),
            });
        }
        Ok(())
    }

    /// Number of full segments in n samples (trailing samples that do not fill one are dropped).
    pub fn segments(&self, n: usize) -> usize {
        if n < self.segment_len { 0 } else { 1 + (n - self.segment_len) / (self.segment_len - self.overlap) }
    }
}

/// A segment-averaged (cross-)spectrum.
#[derive(Debug, Clone, PartialEq)]
pub struct WelchSpectrum {
    /// Segment length L.
    pub segment_len: usize,
    /// Number of segments averaged, S.
    pub segments: usize,
    /// Frequencies k/L, k = 0 … ⌊L/2⌋, cycles per sample.
    pub freqs: Vec<f64>,
    /// P̂_xy at each frequency (real for an auto-spectrum).
    pub values: Vec<c64>,
}

/// Welch auto-spectrum of `x`.
///
/// # Errors
/// As [`welch_cross`].
pub fn welch_auto(x: &[f64], opts: &WelchOptions) -> Result<WelchSpectrum> {
    welch_impl(x, None, opts)
}

/// Welch cross-spectrum P̂_xy of two equally long series.
///
/// # Errors
/// [`Error::BadOption`] for invalid options or a series shorter than one
/// segment, [`Error::BadLayout`] for unequal lengths, [`Error::NotNumeric`]
/// for a non-finite value.
pub fn welch_cross(x: &[f64], y: &[f64], opts: &WelchOptions) -> Result<WelchSpectrum> {
    welch_impl(x, Some(y), opts)
}

fn welch_impl(x: &[f64], y: Option<&[f64]>, opts: &WelchOptions) -> Result<WelchSpectrum> {
    opts.validate()?;
    let n = match y {
        Some(y) => check_columns(&[x, y], opts.segment_len)?,
        None => check_columns(&[x], opts.segment_len)?,
    };
    let l = opts.segment_len;
    let step = l - opts.overlap;
    let s = opts.segments(n);
    let w = opts.window.values(l);
    let w2: f64 = w.iter().map(|v| v * v).sum();
    let fft = FftPlanner::<f64>::new().plan_fft_forward(l);
    let mut scratch = vec![c64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut seg = vec![0.0; l];
    let mut bx = vec![c64::new(0.0, 0.0); l];
    let mut by = vec![c64::new(0.0, 0.0); l];
    let nf = l / 2 + 1;
    let mut acc = vec![c64::new(0.0, 0.0); nf];
    let mut load = |src: &[f64], start: usize, buf: &mut [c64], scratch: &mut [c64]| {
        seg.copy_from_slice(&src[start..start + l]);
        detrend_in_place(&mut seg, opts.detrend);
        for ((b, v), wt) in buf.iter_mut().zip(&seg).zip(&w) {
            *b = c64::new(v * wt, 0.0);
        }
        fft.process_with_scratch(buf, scratch);
    };
    for i in 0..s {
        let start = i * step;
        load(x, start, &mut bx, &mut scratch);
        match y {
            Some(y) => {
                load(y, start, &mut by, &mut scratch);
                for k in 0..nf {
                    acc[k] += bx[k] * by[k].conj();
                }
            }
            None => {
                for k in 0..nf {
                    acc[k] += c64::new(bx[k].norm_sqr(), 0.0);
                }
            }
        }
    }
    let scale = 1.0 / (s as f64 * w2);
    Ok(WelchSpectrum {
        segment_len: l,
        segments: s,
        freqs: (0..nf).map(|k| k as f64 / l as f64).collect(),
        values: acc.into_iter().map(|v| v * scale).collect(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::testing::noise;

    #[test]
    fn white_noise_level_is_variance() {
        let x: Vec<f64> = noise(65536, 7).iter().map(|v| 2.0 * v).collect();
        for window in [Window::Rectangular, Window::Hann] {
            let opts = WelchOptions { segment_len: 512, overlap: 256, window, detrend: Detrend::Mean };
            let s = welch_auto(&x, &opts).unwrap();
            assert_eq!(s.segments, 255);
            let mean: f64 = s.values[5..250].iter().map(|v| v.re).sum::<f64>() / 245.0;
            assert!((mean - 4.0).abs() < 0.1, "{window:?}: {mean}");
        }
    }

    #[test]
    fn cross_of_identical_is_auto() {
        let x = noise(2000, 8);
        let o = WelchOptions::default();
        let a = welch_auto(&x, &o).unwrap();
        let c = welch_cross(&x, &x, &o).unwrap();
        for (p, q) in a.values.iter().zip(&c.values) {
            assert!((p - q).norm() < 1e-12 * (1.0 + p.norm()));
        }
    }

    #[test]
    fn rejects_bad_options() {
        let x = noise(100, 9);
        let o = WelchOptions { segment_len: 128, ..WelchOptions::default() };
        assert!(welch_auto(&x, &o).is_err());
        let o = WelchOptions { segment_len: 64, overlap: 64, ..WelchOptions::default() };
        assert!(welch_auto(&x, &o).is_err());
    }
}
