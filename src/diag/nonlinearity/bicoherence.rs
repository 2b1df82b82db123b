//! Squared bicoherence by segment averaging (Eq. 3.2) and the two indices
//! built on it, NGI and NLI (Choudhury, Shah & Thornhill 2004).
//!
//! # Estimator
//!
//! x is cut into K segments of L samples, consecutive segments sharing
//! `overlap` samples (trailing samples that do not fill a segment are
//! dropped). Each segment loses its mean, is multiplied by the window w and
//! transformed (rustfft, one plan for all segments): X_s(k), k = 0 … L − 1.
//! With E the average over the K segments,
//!
//!   bic²(f₁, f₂) = |E[X(f₁)X(f₂)X*(f₁ + f₂)]|² / (E[|X(f₁)X(f₂)|²] E[|X(f₁ + f₂)|²] + ε)   (Eq. 3.2)
//!
//! at f₁ = i/L, f₂ = j/L over the principal domain of the discrete
//! bispectrum, 0 < f₂ ≤ f₁, f₁ + f₂ ≤ ½ (1 ≤ j ≤ i, i + j ≤ ⌊L/2⌋). The
//! f₂ = 0 line is left out: after demeaning X(0) = 0 and bic² is 0/ε there.
//! By the Cauchy–Schwarz inequality bic² ∈ [0, 1].
//!
//! ε (Choudhury et al. 2004) keeps bins with next to no power from giving
//! bic² ≈ 1 (a ratio of two rounding errors): ε = `epsilon` × the largest
//! denominator over the domain, so it is scale-free. The default 1e-8 leaves
//! white noise (every denominator of the same order) untouched, halves bic²
//! where the power product is 10⁸ times below the strongest (≈ 27 dB per
//! factor) and sends rounding-level bins to 0. Larger values (1e-5) also
//! silence the noise floor of a strong low-frequency oscillation, which
//! biases the mean bic², hence the NGI, downwards.
//!
//! # Indices
//!
//! Under the Gaussian null, 2K·bic² is approximately χ²₂ (Hinich 1982), so
//! a bin is significant at level α when bic² > χ²₂(α)/(2K), and
//!
//!   NGI = mean of bic² over the principal domain − χ²_{2M}(α)/(2KM)
//!   NLI = |max bic² − (μ̃ + 2σ̃)|
//!
//! M the number of bins in the domain: under the null the sum of the M
//! values 2K·bic² is χ²_{2M} (bins taken as independent), so the second
//! term is the α-level critical value of the *mean* ([`NgiReference::DomainMean`],
//! the default). [`NgiReference::SingleBin`] subtracts a single bin's
//! critical value χ²₂(α)/(2K) ≈ 3/K instead; then NGI > 0 needs a mean
//! three times the Gaussian level, which even a noisy sawtooth (every
//! harmonic coupled) only just reaches with L = 128 and misses with L = 256.
//!
//! μ̃, σ̃ the robust mean and standard deviation of bic²: the mean and the
//! (population) standard deviation of the values between the 10 % and 90 %
//! quantiles (inclusive), so that the few coupled peaks do not inflate them.
//! K is the number of (overlapping) segments; with the Hann window and
//! 50 % overlap neighbouring segments are only weakly correlated.
//!
//! ```
//! use forensics::diag::nonlinearity::{BicoherenceOptions, bicoherence};
//! let x: Vec<f64> = (0..4096).map(|t| ((t * 7919) % 104729) as f64 / 104729.0 - 0.5).collect();
//! let b = bicoherence(&x, &BicoherenceOptions::default()).unwrap();
//! assert_eq!(b.segments, 63); // (4096 − 128)/64 + 1
//! assert!(b.values.iter().all(|v| (0.0..=1.0).contains(v)));
//! ```
//!
//! # References
//! M. A. A. S. Choudhury, S. L. Shah, N. F. Thornhill, "Diagnosis of poor
//! control-loop performance using higher-order statistics", Automatica 40
//! (2004) 1719–1728. M. J. Hinich, "Testing for Gaussianity and linearity of
//! a stationary time series", J. Time Series Analysis 3 (1982) 169–176.

use faer::c64;
use rustfft::FftPlanner;
use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::dsp::Window;
use crate::error::{Error, Result};

/// The critical value the NGI subtracts from the mean bic² (module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NgiReference {
    /// χ²_{2M}(α)/(2KM), M the number of bins: the α-level critical value of
    /// the *mean* of the M bins under the Gaussian null (Hinich's sum
    /// statistic, ≈ (1 + 1.645/√M)/K for α = 0.05).
    DomainMean,
    /// χ²₂(α)/(2K): a single bin's critical value (≈ 3/K for α = 0.05).
    /// The mean must then be three times its Gaussian level.
    SingleBin,
}

/// How the bicoherence is estimated (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct BicoherenceOptions {
    /// Segment length L in samples (≥ 8). Default: 128 (Choudhury et al. 2004).
    pub segment_len: usize,
    /// Samples shared by consecutive segments (< L). Default: 64 (50 %).
    pub overlap: usize,
    /// Window applied to each demeaned segment. Default: Hann.
    pub window: Window,
    /// ε relative to the largest denominator over the principal domain
    /// (≥ 0, < 1). Default: 1e-8.
    pub epsilon: f64,
    /// Fewest segments K accepted (≥ 2). Default: 16, i.e. 1 088 samples
    /// with the default L and overlap. Fewer make 1/K, the noise level of
    /// bic², comparable with the NGI/NLI thresholds' scale.
    pub min_segments: usize,
}

impl Default for BicoherenceOptions {
    fn default() -> Self {
        BicoherenceOptions { segment_len: 128, overlap: 64, window: Window::Hann, epsilon: 1e-8, min_segments: 16 }
    }
}

impl BicoherenceOptions {
    /// Check the options.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        if self.segment_len < 8 {
            return Err(Error::BadOption { option: "nonlinearity.bicoherence.segment_len", detail: format!("{} < 8", self.segment_len) });
        }
        if self.overlap >= self.segment_len {
            return Err(Error::BadOption {
                option: "nonlinearity.bicoherence.overlap",
                detail: format!("overlap {} must be below the segment length {}", self.overlap, self.segment_len),
            });
        }
        if !(self.epsilon.is_finite() && (0.0..1.0).contains(&self.epsilon)) {
            return Err(Error::BadOption {
                option: "nonlinearity.bicoherence.epsilon",
                detail: format!("{} is not in [0, 1)", self.epsilon),
            });
        }
        if self.min_segments < 2 {
            return Err(Error::BadOption { option: "nonlinearity.bicoherence.min_segments", detail: format!("{} < 2", self.min_segments) });
        }
        Ok(())
    }

    /// Number of full segments K in n samples.
    pub fn segments(&self, n: usize) -> usize {
        if n < self.segment_len { 0 } else { 1 + (n - self.segment_len) / (self.segment_len - self.overlap) }
    }

    /// Fewest samples that give [`BicoherenceOptions::min_segments`] segments.
    pub fn min_samples(&self) -> usize {
        self.segment_len + (self.min_segments - 1) * (self.segment_len - self.overlap)
    }
}

/// The squared bicoherence over the principal domain (Eq. 3.2), as an
/// image: row i is f₁ = i/L (i = 0 … ⌊L/2⌋), column j is f₂ = j/L
/// (j = 0 … ⌊L/4⌋). Entries outside the domain are 0; [`Bicoherence::get`]
/// tells them apart.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Bicoherence {
    /// Segment length L.
    pub segment_len: usize,
    /// Number of segments averaged, K.
    pub segments: usize,
    /// ε actually added to the denominators, in the units of the averaged
    /// E[|X(f₁)X(f₂)|²] E[|X(f₁ + f₂)|²].
    pub epsilon: f64,
    /// The f₁ axis, i/L cycles per sample, i = 0 … ⌊L/2⌋.
    pub f1: Vec<f64>,
    /// The f₂ axis, j/L cycles per sample, j = 0 … ⌊L/4⌋.
    pub f2: Vec<f64>,
    /// bic², row-major f1.len() × f2.len().
    pub values: Vec<f64>,
}

impl Bicoherence {
    /// Whether (i, j) is in the principal domain 1 ≤ j ≤ i, i + j ≤ ⌊L/2⌋.
    pub fn in_domain(&self, i: usize, j: usize) -> bool {
        j >= 1 && j <= i && i + j <= self.segment_len / 2
    }

    /// bic²(i/L, j/L), or `None` outside the principal domain.
    pub fn get(&self, i: usize, j: usize) -> Option<f64> {
        self.in_domain(i, j).then(|| self.values[i * self.f2.len() + j])
    }

    /// (i, j, bic²) for every bin of the principal domain, by rows.
    pub fn domain(&self) -> impl Iterator<Item = (usize, usize, f64)> + '_ {
        domain_bins(self.segment_len).map(move |(i, j)| (i, j, self.values[i * self.f2.len() + j]))
    }

    /// The largest bic² and its (i, j).
    pub fn max(&self) -> (usize, usize, f64) {
        self.domain().fold((0, 0, -1.0), |m, e| if e.2 > m.2 { e } else { m })
    }

    /// χ²₂(α)/(2K): the bic² a single bin exceeds with probability α under the Gaussian null.
    ///
    /// # Panics
    /// If α is not in (0, 1).
    #[track_caller]
    pub fn significance(&self, alpha: f64) -> f64 {
        self.critical_mean(alpha, 1)
    }

    /// χ²_{2M}(α)/(2KM): the mean of M independent bins' bic² exceeds it
    /// with probability α under the Gaussian null (M = 1: [`Bicoherence::significance`]).
    #[track_caller]
    fn critical_mean(&self, alpha: f64, m: usize) -> f64 {
        assert!(alpha > 0.0 && alpha < 1.0, "α must be in (0, 1)");
        let chi2 = ChiSquared::new(2.0 * m as f64).expect("positive degrees of freedom are valid");
        chi2.inverse_cdf(1.0 - alpha) / (2.0 * self.segments as f64 * m as f64)
    }

    /// Number of bins M in the principal domain.
    pub fn domain_len(&self) -> usize {
        domain_bins(self.segment_len).count()
    }

    /// Mean bic² over the principal domain.
    pub fn mean(&self) -> f64 {
        self.domain().map(|e| e.2).sum::<f64>() / self.domain_len() as f64
    }

    /// Non-Gaussianity index: mean bic² over the principal domain minus its
    /// critical value under the Gaussian null, as `reference` reads it.
    ///
    /// # Panics
    /// If α is not in (0, 1).
    #[track_caller]
    pub fn ngi(&self, alpha: f64, reference: NgiReference) -> f64 {
        let m = match reference {
            NgiReference::DomainMean => self.domain_len(),
            NgiReference::SingleBin => 1,
        };
        self.mean() - self.critical_mean(alpha, m)
    }

    /// Non-linearity index |max bic² − (μ̃ + 2σ̃)|, μ̃ and σ̃ the mean and
    /// standard deviation of the bic² values between the 10 % and 90 %
    /// quantiles (module docs).
    pub fn nli(&self) -> f64 {
        let mut v: Vec<f64> = self.domain().map(|e| e.2).collect();
        v.sort_by(f64::total_cmp);
        let (mean, sd) = trimmed_mean_sd(&v, 0.1);
        (v[v.len() - 1] - (mean + 2.0 * sd)).abs()
    }
}

/// Mean and population standard deviation of the sorted values between the
/// `q` and 1 − `q` quantiles (inclusive; quantiles by linear interpolation).
fn trimmed_mean_sd(sorted: &[f64], q: f64) -> (f64, f64) {
    let n = sorted.len();
    let quantile = |p: f64| {
        let h = p * (n - 1) as f64;
        let (lo, hi) = (h.floor() as usize, h.ceil() as usize);
        sorted[lo] + (h - lo as f64) * (sorted[hi] - sorted[lo])
    };
    let (lo, hi) = (quantile(q), quantile(1.0 - q));
    let (s, s2, m) = sorted.iter().filter(|&&v| v >= lo && v <= hi).fold((0.0, 0.0, 0usize), |(s, s2, m), &v| (s + v, s2 + v * v, m + 1));
    let mean = s / m as f64;
    (mean, (s2 / m as f64 - mean * mean).max(0.0).sqrt())
}

/// The principal-domain bins (i, j), by rows.
fn domain_bins(l: usize) -> impl Iterator<Item = (usize, usize)> {
    let h = l / 2;
    (1..=h).flat_map(move |i| (1..=i.min(h - i)).map(move |j| (i, j)))
}

/// Squared bicoherence of `x` over the principal domain (Eq. 3.2, module docs).
///
/// # Errors
/// [`Error::BadOption`] for invalid options or fewer samples than
/// [`BicoherenceOptions::min_samples`]; [`Error::NotNumeric`] for a
/// non-finite value; [`Error::EmptySelection`] for a series without
/// variation (every segment constant).
pub fn bicoherence(x: &[f64], o: &BicoherenceOptions) -> Result<Bicoherence> {
    o.validate()?;
    if let Some(row) = x.iter().position(|v| !v.is_finite()) {
        return Err(Error::NotNumeric { tag: "bicoherence input".into(), row, value: x[row].to_string() });
    }
    let k = o.segments(x.len());
    if k < o.min_segments {
        return Err(Error::BadOption {
            option: "nonlinearity.bicoherence.min_segments",
            detail: format!(
                "{} samples give {k} segments of {}, at least {} needed ({} samples)",
                x.len(),
                o.segment_len,
                o.min_segments,
                o.min_samples()
            ),
        });
    }
    let l = o.segment_len;
    let h = l / 2;
    let (n1, n2) = (h + 1, l / 4 + 1);
    let bins: Vec<(usize, usize)> = domain_bins(l).collect();
    let w = o.window.values(l);
    let fft = FftPlanner::<f64>::new().plan_fft_forward(l);
    let mut scratch = vec![c64::new(0.0, 0.0); fft.get_inplace_scratch_len()];
    let mut buf = vec![c64::new(0.0, 0.0); l];
    let mut bisp = vec![c64::new(0.0, 0.0); bins.len()];
    let mut p12 = vec![0.0; bins.len()];
    let mut p = vec![0.0; h + 1];
    let step = l - o.overlap;
    for s in 0..k {
        let seg = &x[s * step..s * step + l];
        let mean = seg.iter().sum::<f64>() / l as f64;
        for ((b, v), wt) in buf.iter_mut().zip(seg).zip(&w) {
            *b = c64::new((v - mean) * wt, 0.0);
        }
        fft.process_with_scratch(&mut buf, &mut scratch);
        for (q, &(i, j)) in bins.iter().enumerate() {
            let xy = buf[i] * buf[j];
            bisp[q] += xy * buf[i + j].conj();
            p12[q] += xy.norm_sqr();
        }
        for (pk, b) in p.iter_mut().zip(&buf) {
            *pk += b.norm_sqr();
        }
    }
    // Averages: the 1/K factors cancel in the ratio (K² over K²).
    let den_max = bins.iter().enumerate().map(|(q, &(i, j))| p12[q] * p[i + j]).fold(0.0, f64::max);
    if !(den_max > 0.0 && den_max.is_finite()) {
        return Err(Error::EmptySelection {
            what: format!("the bicoherence ({} samples, every segment constant)", x.len()),
            hint: "the series has no variation to analyse".into(),
        });
    }
    let eps = o.epsilon * den_max;
    // An ε of 0 would give 0/0 on bins with no power at all: treat them as 0.
    let floor = if eps > 0.0 { eps } else { den_max * f64::EPSILON };
    let mut values = vec![0.0; n1 * n2];
    for (q, &(i, j)) in bins.iter().enumerate() {
        let den = p12[q] * p[i + j] + eps;
        values[i * n2 + j] = if den >= floor { (bisp[q].norm_sqr() / den).clamp(0.0, 1.0) } else { 0.0 };
    }
    Ok(Bicoherence {
        segment_len: l,
        segments: k,
        epsilon: eps / (k as f64).powi(2),
        f1: (0..n1).map(|i| i as f64 / l as f64).collect(),
        f2: (0..n2).map(|j| j as f64 / l as f64).collect(),
        values,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::PI;

    use crate::testing::noise;

    #[test]
    fn domain_is_the_principal_triangle() {
        let bins: Vec<_> = domain_bins(16).collect();
        // i = 1 … 8, j ≤ min(i, 8 − i): 1+2+3+4+3+2+1+0 = 16 bins.
        assert_eq!(bins.len(), 16);
        assert!(bins.iter().all(|&(i, j)| j >= 1 && j <= i && i + j <= 8));
        assert!(bins.contains(&(4, 4)) && !bins.contains(&(8, 1)));
    }

    #[test]
    fn gaussian_noise_is_not_significant() {
        let o = BicoherenceOptions::default();
        for seed in 0..5 {
            let b = bicoherence(&noise(8640, seed), &o).unwrap();
            assert_eq!(b.segments, 134);
            let ngi = b.ngi(0.05, NgiReference::DomainMean);
            // Mean ≈ 1/K, critical mean ≈ (1 + 1.645/√1024)/K: NGI ≈ −0.05/K.
            assert!(ngi < 0.001, "seed {seed}: NGI {ngi}");
            assert!((b.mean() * b.segments as f64 - 1.0).abs() < 0.1, "seed {seed}: mean·K {}", b.mean() * b.segments as f64);
            let single = b.ngi(0.05, NgiReference::SingleBin);
            assert!(single < 0.0 && single > -0.03, "seed {seed}: NGI {single}");
            let share = b.domain().filter(|e| e.2 > b.significance(0.05)).count() as f64 / b.domain().count() as f64;
            assert!(share < 0.12, "seed {seed}: {share} of the bins significant at 5 %");
        }
    }

    #[test]
    fn quadratic_phase_coupling_peaks_at_the_pair() {
        // f₁ = 20/128, f₂ = 12/128 with random phases φ₁, φ₂ per segment-length
        // stretch and φ₃ = φ₁ + φ₂ at f₁ + f₂: coupled. Plus noise.
        let n = 8192;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(11);
        let (f1, f2) = (20.0 / 128.0, 12.0 / 128.0);
        let e = noise(n, 12);
        let mut x = vec![0.0; n];
        for (blk, c) in x.chunks_mut(64).enumerate() {
            let (p1, p2): (f64, f64) = (rng.random::<f64>() * 2.0 * PI, rng.random::<f64>() * 2.0 * PI);
            for (t, v) in c.iter_mut().enumerate() {
                let tt = (blk * 64 + t) as f64;
                *v = (2.0 * PI * f1 * tt + p1).cos() + (2.0 * PI * f2 * tt + p2).cos() + (2.0 * PI * (f1 + f2) * tt + p1 + p2).cos();
            }
        }
        let x: Vec<f64> = x.iter().zip(&e).map(|(a, b)| a + 0.3 * b).collect();
        let b = bicoherence(&x, &BicoherenceOptions::default()).unwrap();
        // The Hann window spreads each line over ±1 bin, and bins next to the
        // pair are as coherent: the maximum is at the pair or beside it.
        let (i, j, _) = b.max();
        assert!(i.abs_diff(20) <= 1 && j.abs_diff(12) <= 1, "max at ({i}, {j})");
        let v = b.get(20, 12).unwrap();
        assert!(v > 0.3, "bic² at the pair {v}");
        assert!(b.ngi(0.05, NgiReference::DomainMean) > 0.001, "NGI {}", b.ngi(0.05, NgiReference::DomainMean));
        assert!(b.nli() > 0.01, "NLI {}", b.nli());
        // Uncoupled: an independent phase at f₁ + f₂.
        let mut y = vec![0.0; n];
        for (blk, c) in y.chunks_mut(64).enumerate() {
            let p: [f64; 3] = std::array::from_fn(|_| rng.random::<f64>() * 2.0 * PI);
            for (t, v) in c.iter_mut().enumerate() {
                let tt = (blk * 64 + t) as f64;
                *v = (2.0 * PI * f1 * tt + p[0]).cos() + (2.0 * PI * f2 * tt + p[1]).cos() + (2.0 * PI * (f1 + f2) * tt + p[2]).cos();
            }
        }
        let y: Vec<f64> = y.iter().zip(&e).map(|(a, b)| a + 0.3 * b).collect();
        let b = bicoherence(&y, &BicoherenceOptions::default()).unwrap();
        assert!(b.get(20, 12).unwrap() < 0.2, "uncoupled bic² {}", b.get(20, 12).unwrap());
    }

    #[test]
    fn values_are_scale_free_and_bounded() {
        let x = noise(2000, 3);
        let o = BicoherenceOptions::default();
        let a = bicoherence(&x, &o).unwrap();
        let y: Vec<f64> = x.iter().map(|v| 1e6 * v + 42.0).collect();
        let b = bicoherence(&y, &o).unwrap();
        for (p, q) in a.values.iter().zip(&b.values) {
            assert!((p - q).abs() < 1e-9);
        }
        assert!(a.values.iter().all(|v| (0.0..=1.0).contains(v)));
        assert_eq!(a.get(0, 0), None);
        assert_eq!(a.f1.len(), 65);
        assert_eq!(a.f2.len(), 33);
    }

    #[test]
    fn errors() {
        let o = BicoherenceOptions::default();
        assert!(matches!(bicoherence(&noise(1000, 1), &o), Err(Error::BadOption { .. })));
        assert_eq!(o.min_samples(), 1088);
        assert!(bicoherence(&noise(1088, 1), &o).is_ok());
        let mut x = noise(2000, 1);
        x[5] = f64::NAN;
        assert!(matches!(bicoherence(&x, &o), Err(Error::NotNumeric { row: 5, .. })));
        assert!(matches!(bicoherence(&[3.0; 2000], &o), Err(Error::EmptySelection { .. })));
        let bad = BicoherenceOptions { overlap: 128, ..o.clone() };
        assert!(bad.validate().is_err());
        let bad = BicoherenceOptions { epsilon: f64::NAN, ..o };
        assert!(bad.validate().is_err());
    }
}
