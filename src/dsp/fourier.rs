//! DFTs of several equally long series, their periodogram matrix (Eq. 2.7)
//! and its kernel-smoothed estimate (Eq. 2.8), cross- and auto-spectra.
//!
//! # Conventions
//!
//! * DFT: d_j(k) = Σ_{t=0}^{N−1} x_j(t) e^{−2πi t k/N} (rustfft, unnormalised),
//!   N the FFT length (the sample count n, or n padded with zeros, see
//!   [`Padding`]).
//! * Periodogram matrix (Eq. 2.7): I(ω_k) = d(ω_k) d(ω_k)^* / n, n the number
//!   of *samples* (not the padded length), so entry (i, j) is
//!   d_i(k) conj(d_j(k)) / n. Parseval: Σ_{k=0}^{N−1} I_jj(ω_k) = Σ_t x_j(t)²,
//!   i.e. for demeaned data the bins average to the variance.
//! * Fourier frequencies ω_k = k/N cycles per sample, k = 1 … ⌊N/2⌋ (§2.2.3).
//! * Smoothing (Eq. 2.8) at the ends uses the periodogram's periodicity:
//!   I(ω_{k+j}) is read at bin (k + j) mod N, and I(ω_{N−k}) = conj I(ω_k)
//!   for real data, so k = 1 borrows bins 0 and N − 1, and k = N/2 borrows
//!   bins past Nyquist (mirror images). Bin 0 (DC) carries the mean, not the
//!   spectrum (after demeaning it is exactly 0), so it is replaced by
//!   ½(I(ω_1) + I(ω_{N−1})) = Re I(ω_1), as R astsa's `mvspec` does.
//!
//! ```
//! use forensics::dsp::{Detrend, Kernel, MultiDft, Padding};
//! let x: Vec<f64> = (0..64).map(|t| (2.0 * std::f64::consts::PI * 8.0 * t as f64 / 64.0).cos()).collect();
//! let dft = MultiDft::new(&[x], Detrend::Mean, Padding::None).unwrap();
//! let s = dft.auto_spectrum(0, &Kernel::identity());
//! // s[k − 1] is the spectrum at k/64; a cosine of amplitude 1 at bin 8 gives n/4 = 16.
//! assert!((s[7] - 16.0).abs() < 1e-9);
//! ```

use faer::{Mat, c64};
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};

use super::detrend::{Detrend, detrend_in_place};
use super::kernel::Kernel;
use crate::error::{Error, Result};

/// Zero padding before the FFT.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Padding {
    /// FFT length = number of samples; Fourier frequencies k/n as in the thesis.
    None,
    /// Pad with zeros to the next length whose only prime factors are 2, 3
    /// and 5 (R's `nextn`, as astsa's `mvspec` with `fast = TRUE`).
    Smooth235,
}

/// The smallest N ≥ n whose only prime factors are 2, 3 and 5 (R's `nextn`).
pub fn next_fast_len(n: usize) -> usize {
    let mut m = n.max(1);
    loop {
        let mut r = m;
        for p in [2, 3, 5] {
            while r.is_multiple_of(p) {
                r /= p;
            }
        }
        if r == 1 {
            return m;
        }
        m += 1;
    }
}

/// The Fourier frequencies k/N, k = 1 … ⌊N/2⌋, in cycles per sample (§2.2.3).
pub fn fourier_frequencies(n_fft: usize) -> Vec<f64> {
    (1..=n_fft / 2).map(|k| k as f64 / n_fft as f64).collect()
}

/// Check that `columns` are non-empty, equally long, at least `min_len` long and finite.
pub(crate) fn check_columns<C: AsRef<[f64]>>(columns: &[C], min_len: usize) -> Result<usize> {
    let Some(first) = columns.first() else {
        return Err(Error::EmptySelection { what: "the spectral analysis".into(), hint: "pass at least one series".into() });
    };
    let n = first.as_ref().len();
    for (j, c) in columns.iter().enumerate() {
        let c = c.as_ref();
        if c.len() != n {
            return Err(Error::BadLayout {
                detail: format!("column {j} has {} samples, column 0 has {n}", c.len()),
                hint: "spectral analysis needs equally long columns (one window of one TagFrame)",
            });
        }
        // x · 0 is 0 for finite x and NaN for ±∞ and NaN: one vectorised pass.
        if super::sum_by(c, |v| v * 0.0) != 0.0
            && let Some(row) = c.iter().position(|v| !v.is_finite())
        {
            return Err(Error::NotNumeric { tag: format!("column {j}"), row, value: c[row].to_string() });
        }
    }
    if n < min_len {
        return Err(Error::BadOption {
            option: "window",
            detail: format!("{n} samples are too few for spectral analysis (at least {min_len} needed)"),
        });
    }
    Ok(n)
}

/// The DFTs of m equally long real series, stored bin by bin (the m values of
/// bin k are contiguous), with the periodogram conventions of the module docs.
#[derive(Debug, Clone)]
pub struct MultiDft {
    n: usize,
    n_fft: usize,
    m: usize,
    /// bin-major: data[k * m + j] = d_j(k), k = 0 … n_fft − 1.
    data: Vec<c64>,
}

impl MultiDft {
    /// DFT every column after removing what `detrend` says, padded as `pad` says.
    /// One FFT plan and one buffer serve all columns.
    ///
    /// # Errors
    /// [`Error::EmptySelection`] for no columns, [`Error::BadLayout`] for
    /// unequal lengths, [`Error::NotNumeric`] for a NaN or infinite value,
    /// [`Error::BadOption`] for fewer than 2 samples.
    pub fn new<C: AsRef<[f64]>>(columns: &[C], detrend: Detrend, pad: Padding) -> Result<MultiDft> {
        let n = check_columns(columns, 2)?;
        let n_fft = match pad {
            Padding::None => n,
            Padding::Smooth235 => next_fast_len(n),
        };
        let m = columns.len();
        let fft = FftPlanner::<f64>::new().plan_fft_forward(n_fft);
        let mut scratch = vec![c64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
        let mut buf = vec![c64::new(0.0, 0.0); n_fft];
        let mut tmp = vec![0.0; n];
        let mut data = vec![c64::new(0.0, 0.0); n_fft * m];
        for (j, c) in columns.iter().enumerate() {
            tmp.copy_from_slice(c.as_ref());
            detrend_in_place(&mut tmp, detrend);
            for (b, v) in buf.iter_mut().zip(tmp.iter().copied().chain(std::iter::repeat(0.0))) {
                *b = c64::new(v, 0.0);
            }
            fft.process_with_scratch(&mut buf, &mut scratch);
            for (k, v) in buf.iter().enumerate() {
                data[k * m + j] = *v;
            }
        }
        Ok(MultiDft { n, n_fft, m, data })
    }

    /// Number of samples n (before padding).
    pub fn n_samples(&self) -> usize {
        self.n
    }

    /// FFT length N (n, or n padded).
    pub fn n_fft(&self) -> usize {
        self.n_fft
    }

    /// Number of series m.
    pub fn n_series(&self) -> usize {
        self.m
    }

    /// Number of Fourier frequencies ⌊N/2⌋ (k = 1 … ⌊N/2⌋).
    pub fn n_freqs(&self) -> usize {
        self.n_fft / 2
    }

    /// ω_k = k/N in cycles per sample.
    pub fn frequency(&self, k: usize) -> f64 {
        k as f64 / self.n_fft as f64
    }

    /// d_j(k) for every series j, at bin k (taken mod N, so any integer bin works).
    pub fn dft(&self, k: usize) -> &[c64] {
        let k = k % self.n_fft;
        &self.data[k * self.m..(k + 1) * self.m]
    }

    /// The raw periodogram matrix I(ω_k) = d d^*/n at bin k (Eq. 2.7).
    pub fn periodogram(&self, k: usize) -> Mat<c64> {
        let d = self.dft(k);
        let s = 1.0 / self.n as f64;
        Mat::from_fn(self.m, self.m, |i, j| d[i] * d[j].conj() * s)
    }

    /// The periodogram bins and weights that make P̂(ω_k) (Eq. 2.8) at
    /// Fourier index k, with the end rules of the module docs (periodic
    /// extension, DC replaced by the mean of bins 1 and N − 1). Repeated
    /// bins are merged; every bin is in 1 … N − 1 and every weight > 0:
    /// P̂(ω_k) = Σ w · I(bin).
    pub fn smoothing_terms(&self, k: usize, kernel: &Kernel) -> Vec<(usize, f64)> {
        smoothing_terms(k, self.n_fft, kernel)
    }

    /// The smoothed periodogram matrix P̂(ω_k) = Σ_{|j|≤r} h_j I(ω_{k+j}) (Eq. 2.8).
    pub fn smoothed_periodogram(&self, k: usize, kernel: &Kernel) -> Mat<c64> {
        let mut p = Mat::<c64>::zeros(self.m, self.m);
        let s = 1.0 / self.n as f64;
        for (b, w) in self.smoothing_terms(k, kernel) {
            let d = self.dft(b);
            for j in 0..self.m {
                let dj = d[j].conj() * (w * s);
                for i in 0..self.m {
                    p[(i, j)] += d[i] * dj;
                }
            }
        }
        p
    }

    /// The smoothed cross-spectrum P̂_ab(ω_k) = Σ h_j d_a d_b^*/n at every
    /// Fourier frequency k = 1 … ⌊N/2⌋ (element k − 1).
    pub fn cross_spectrum(&self, a: usize, b: usize, kernel: &Kernel) -> Vec<c64> {
        assert!(a < self.m && b < self.m, "series index out of range");
        let s = 1.0 / self.n as f64;
        (1..=self.n_freqs())
            .map(|k| {
                self.smoothing_terms(k, kernel)
                    .iter()
                    .map(|&(bin, w)| {
                        let d = self.dft(bin);
                        d[a] * d[b].conj() * (w * s)
                    })
                    .sum()
            })
            .collect()
    }

    /// The smoothed auto-spectrum P̂_aa(ω_k) at k = 1 … ⌊N/2⌋ (element k − 1).
    pub fn auto_spectrum(&self, a: usize, kernel: &Kernel) -> Vec<f64> {
        assert!(a < self.m, "series index out of range");
        let s = 1.0 / self.n as f64;
        (1..=self.n_freqs())
            .map(|k| self.smoothing_terms(k, kernel).iter().map(|&(bin, w)| self.dft(bin)[a].norm_sqr() * w * s).sum())
            .collect()
    }
}

/// The forward DFT of one real series of n samples zero-padded to N
/// (realfft): only bins 0 … ⌊N/2⌋ are computed, the others follow from
/// d(N − b) = conj d(b). One plan serves every series and thread; each
/// thread brings its own [`RealDftBuffers`].
pub(crate) struct RealDft {
    n: usize,
    plan: std::sync::Arc<dyn realfft::RealToComplex<f64>>,
}

/// Input and scratch space of one [`RealDft`] call, reused across series.
pub(crate) struct RealDftBuffers {
    input: Vec<f64>,
    scratch: Vec<c64>,
}

impl RealDft {
    pub(crate) fn new(n: usize, n_fft: usize) -> RealDft {
        assert!(n >= 1 && n <= n_fft, "{n} samples do not fit an FFT of length {n_fft}");
        RealDft { n, plan: realfft::RealFftPlanner::<f64>::new().plan_fft_forward(n_fft) }
    }

    /// Number of bins held, ⌊N/2⌋ + 1.
    pub(crate) fn half_len(&self) -> usize {
        self.plan.complex_len()
    }

    pub(crate) fn buffers(&self) -> RealDftBuffers {
        RealDftBuffers { input: self.plan.make_input_vec(), scratch: self.plan.make_scratch_vec() }
    }

    /// The series to transform: the first n values of the input buffer
    /// (the rest stays zero, the padding).
    pub(crate) fn input<'b>(&self, b: &'b mut RealDftBuffers) -> &'b mut [f64] {
        &mut b.input[..self.n]
    }

    /// d(0) … d(⌊N/2⌋) of what [`input`](Self::input) holds, into `out`.
    /// The padding is zeroed again (realfft uses the input as scratch).
    pub(crate) fn forward(&self, b: &mut RealDftBuffers, out: &mut [c64]) {
        self.plan.process_with_scratch(&mut b.input, out, &mut b.scratch).expect("buffers made by this plan have the right lengths");
        b.input[self.n..].fill(0.0);
    }
}

/// d(b) for any bin 1 ≤ b < N of a real series from its half spectrum
/// (`half[0 ..= N/2]`): d(N − b) = conj d(b).
#[inline]
pub(crate) fn half_bin(half: &[c64], n_fft: usize, b: usize) -> c64 {
    if b < half.len() { half[b] } else { half[n_fft - b].conj() }
}

/// See [`MultiDft::smoothing_terms`].
pub(crate) fn smoothing_terms(k: usize, n_fft: usize, kernel: &Kernel) -> Vec<(usize, f64)> {
    let r = kernel.half_width() as isize;
    let nn = n_fft as isize;
    let mut out: Vec<(usize, f64)> = Vec::with_capacity(kernel.len() + 1);
    let mut push = |bin: usize, w: f64| {
        if let Some(e) = out.iter_mut().find(|e| e.0 == bin) {
            e.1 += w;
        } else {
            out.push((bin, w));
        }
    };
    for j in -r..=r {
        let w = kernel.weight(j);
        if w == 0.0 {
            continue;
        }
        let b = (k as isize + j).rem_euclid(nn) as usize;
        if b == 0 {
            if n_fft < 2 {
                continue;
            }
            push(1, w / 2.0);
            push(n_fft - 1, w / 2.0);
        } else {
            push(b, w);
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::PI;

    use crate::testing::noise;

    #[test]
    fn sine_peaks_at_its_frequency() {
        let n = 500;
        let f = 0.1238; // 61.9 cycles in 500 samples
        let e = noise(n, 1);
        let x: Vec<f64> = (0..n).map(|t| (2.0 * PI * f * t as f64).sin() + 0.3 * e[t]).collect();
        let dft = MultiDft::new(&[x], Detrend::Mean, Padding::None).unwrap();
        for kernel in [Kernel::identity(), Kernel::triangular(2), Kernel::daniell(1)] {
            let s = dft.auto_spectrum(0, &kernel);
            let kmax = 1 + s.iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
            assert_eq!(kmax, (f * n as f64).round() as usize, "{kernel:?}");
        }
    }

    #[test]
    fn parseval() {
        let n = 301;
        let x = noise(n, 2);
        let y = noise(n, 3);
        let dft = MultiDft::new(&[x.clone(), y.clone()], Detrend::None, Padding::None).unwrap();
        let (mut sxx, mut sxy) = (0.0, c64::new(0.0, 0.0));
        for k in 0..dft.n_fft() {
            let i = dft.periodogram(k);
            sxx += i[(0, 0)].re;
            sxy += i[(0, 1)];
        }
        let ex: f64 = x.iter().map(|v| v * v).sum();
        let exy: f64 = x.iter().zip(&y).map(|(a, b)| a * b).sum();
        assert!((sxx - ex).abs() < 1e-9 * ex);
        assert!((sxy.re - exy).abs() < 1e-9 * ex && sxy.im.abs() < 1e-9 * ex);
        // One-sided: 2 Σ_{k=1}^{⌊n/2⌋} I(ω_k) = Σx² − n·mean² for odd n after demeaning.
        let dft = MultiDft::new(std::slice::from_ref(&x), Detrend::Mean, Padding::None).unwrap();
        let half: f64 = (1..=dft.n_freqs()).map(|k| dft.periodogram(k)[(0, 0)].re).sum::<f64>() * 2.0;
        let mean = x.iter().sum::<f64>() / n as f64;
        let var_n: f64 = x.iter().map(|v| (v - mean).powi(2)).sum();
        assert!((half - var_n).abs() < 1e-9 * var_n);
    }

    #[test]
    fn smoothing_ends_are_periodic() {
        let k = Kernel::triangular(2);
        // k = 1: bins −1 → N−1, 0 → ½(1 + N−1), 1, 2, 3.
        let t = smoothing_terms(1, 16, &k);
        let get = |b| t.iter().find(|e| e.0 == b).map(|e| e.1).unwrap_or(0.0);
        assert!((get(15) - (1.0 / 9.0 + 1.0 / 9.0)).abs() < 1e-15);
        assert!((get(1) - (3.0 / 9.0 + 1.0 / 9.0)).abs() < 1e-15);
        assert!((get(2) - 2.0 / 9.0).abs() < 1e-15 && (get(3) - 1.0 / 9.0).abs() < 1e-15);
        assert!((t.iter().map(|e| e.1).sum::<f64>() - 1.0).abs() < 1e-15);
        // Nyquist k = 8 of N = 16: bins 6, 7, 8, 9, 10 (9, 10 mirror 7, 6).
        let t = smoothing_terms(8, 16, &k);
        assert_eq!(t.iter().map(|e| e.0).collect::<Vec<_>>(), vec![6, 7, 8, 9, 10]);
        // At Nyquist the mirror bins equal their images: I(9) = I(7), I(10) = I(6).
        let x = noise(16, 4);
        let dft = MultiDft::new(&[x], Detrend::Mean, Padding::None).unwrap();
        let p = dft.smoothed_periodogram(8, &k);
        let i = |b: usize| dft.periodogram(b)[(0, 0)].re;
        let expect = (2.0 * i(6) + 4.0 * i(7) + 3.0 * i(8)) / 9.0;
        assert!((p[(0, 0)].re - expect).abs() < 1e-12);
    }

    #[test]
    fn cross_spectrum_of_delayed_copy() {
        // y(t) = x(t − 3): the cross-spectrum phase is 2π·3·ω.
        let n = 1024;
        let e = noise(n + 3, 5);
        let x: Vec<f64> = e[3..].to_vec();
        let y: Vec<f64> = e[..n].to_vec();
        let dft = MultiDft::new(&[x, y], Detrend::Mean, Padding::None).unwrap();
        let c = dft.cross_spectrum(0, 1, &Kernel::daniell(4));
        let k = 100;
        let phase = c[k - 1].arg();
        let expect = 2.0 * PI * 3.0 * k as f64 / n as f64;
        let diff = (phase - expect).rem_euclid(2.0 * PI);
        let diff = diff.min(2.0 * PI - diff);
        assert!(diff < 0.1, "phase {phase} vs {expect}");
    }

    #[test]
    fn padding_lengths() {
        assert_eq!(next_fast_len(600), 600);
        assert_eq!(next_fast_len(601), 625);
        assert_eq!(next_fast_len(512), 512);
        assert_eq!(next_fast_len(8640), 8640);
        assert_eq!(next_fast_len(7), 8);
        let x = noise(601, 6);
        let dft = MultiDft::new(&[x], Detrend::None, Padding::Smooth235).unwrap();
        assert_eq!((dft.n_samples(), dft.n_fft(), dft.n_freqs()), (601, 625, 312));
    }

    #[test]
    fn errors() {
        assert!(matches!(MultiDft::new::<Vec<f64>>(&[], Detrend::None, Padding::None), Err(Error::EmptySelection { .. })));
        assert!(matches!(MultiDft::new(&[vec![1.0, 2.0], vec![1.0]], Detrend::None, Padding::None), Err(Error::BadLayout { .. })));
        assert!(matches!(MultiDft::new(&[vec![1.0, f64::NAN, 3.0]], Detrend::None, Padding::None), Err(Error::NotNumeric { row: 1, .. })));
    }
}
