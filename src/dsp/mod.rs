//! Shared spectral math: FFT periodograms, smoothing kernels, cross-spectra,
//! segment-averaged spectra. Pure functions on slices, no I/O.
//!
//! * [`MultiDft`]: the DFTs of m equally long series (one rustfft plan),
//!   the periodogram matrix I(ω_k) = d d^*/n (Eq. 2.7) at the Fourier
//!   frequencies k/N, the kernel-smoothed P̂(ω_k) (Eq. 2.8) with periodic
//!   extension at the spectrum's ends, cross- and auto-spectra.
//! * [`Kernel`]: the thesis's triangular weights (Remark 2.2.1), Daniell,
//!   modified Daniell (R's `kernel("modified.daniell", m)`), convolutions,
//!   Σh².
//! * [`Detrend`]: what is removed before the DFT; always explicit.
//! * [`welch_auto`], [`welch_cross`]: segment-averaged spectra with a window.
//!
//! ```
//! use forensics::dsp::{Detrend, Kernel, MultiDft, Padding};
//! let n = 256;
//! let x: Vec<f64> = (0..n).map(|t| (2.0 * std::f64::consts::PI * 0.25 * t as f64).cos()).collect();
//! let y: Vec<f64> = (0..n).map(|t| (2.0 * std::f64::consts::PI * 0.25 * t as f64).sin()).collect();
//! let dft = MultiDft::new(&[x, y], Detrend::Mean, Padding::None).unwrap();
//! let p = dft.smoothed_periodogram(64, &Kernel::triangular(1)); // ω = 64/256
//! assert!((p[(0, 0)].re - 32.0).abs() < 1e-9);                 // h₀ · n/4 = ½ · 64: neighbours are empty
//! ```

mod detrend;
mod fourier;
mod kernel;
mod regularity;
mod welch;

pub use detrend::{Detrend, detrend, detrend_in_place};
pub use fourier::{MultiDft, Padding, fourier_frequencies, next_fast_len};
pub(crate) use fourier::{RealDft, check_columns, half_bin, smoothing_terms};
pub use kernel::{Kernel, KernelSpec};
pub use regularity::oscillation_period;
pub use welch::{WelchOptions, WelchSpectrum, Window, welch_auto, welch_cross};

/// A power of two that brings the largest magnitude of `x` into [0.5, 1)
/// (1 for an all-zero or non-finite column). Multiplying by it is exact, so
/// scale-free results (normalised series, their spectra) are unchanged,
/// while 1e300 no longer overflows a sum of squares nor 1e-300 underflows it.
pub fn unit_scale(x: &[f64]) -> f64 {
    let m = max_abs(x);
    if !(m > 0.0 && m.is_finite()) {
        return 1.0;
    }
    let e = (m.log2().floor() as i64 + 1).clamp(-1000, 1000);
    f64::from_bits(((1023 - e) as u64) << 52)
}

/// Σ f(x_i) with eight interleaved accumulators: the additions pipeline and
/// vectorise instead of each waiting on the last (a plain left-to-right sum
/// runs at one addition per 4 cycles). Rounding differs from that sum by a
/// few ulps of the total.
pub(crate) fn sum_by(x: &[f64], f: impl Fn(f64) -> f64) -> f64 {
    let mut acc = [0.0f64; 8];
    let chunks = x.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for (a, &v) in acc.iter_mut().zip(c) {
            *a += f(v);
        }
    }
    let mut s = ((acc[0] + acc[4]) + (acc[1] + acc[5])) + ((acc[2] + acc[6]) + (acc[3] + acc[7]));
    for &v in rest {
        s += f(v);
    }
    s
}

/// The smallest and largest value (lane-wise, so it vectorises; exact in any
/// order). NaN is skipped as by `f64::min`/`max`; (∞, −∞) for an empty slice.
pub(crate) fn min_max(x: &[f64]) -> (f64, f64) {
    let (mut lo, mut hi) = ([f64::INFINITY; 8], [f64::NEG_INFINITY; 8]);
    let chunks = x.chunks_exact(8);
    let rest = chunks.remainder();
    for c in chunks {
        for i in 0..8 {
            // Compare-and-select vectorises (f64::min's NaN rule does not);
            // a NaN compares false and is skipped all the same.
            if c[i] < lo[i] {
                lo[i] = c[i];
            }
            if c[i] > hi[i] {
                hi[i] = c[i];
            }
        }
    }
    let lo = rest.iter().fold(lo.iter().copied().fold(f64::INFINITY, f64::min), |a, &v| a.min(v));
    let hi = rest.iter().fold(hi.iter().copied().fold(f64::NEG_INFINITY, f64::max), |a, &v| a.max(v));
    (lo, hi)
}

/// max |x_i| (0 for an empty slice), NaN skipped.
fn max_abs(x: &[f64]) -> f64 {
    let (lo, hi) = min_max(x);
    if x.is_empty() { 0.0 } else { lo.abs().max(hi.abs()).max(0.0) }
}
