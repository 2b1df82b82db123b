//! Plant-wide oscillation detection (thesis ch. 2): the spectral envelope
//! (§2.2, Eqs. 2.1–2.11), its peaks, and the χ² categorisation of the
//! oscillating tags (§2.3, Eqs. 2.12–2.13).
//!
//! The procedure of §2.4: normalise the tags, compute the spectral envelope
//! to find the oscillation frequencies, test at each which tags oscillate.
//! [`run`] does all three on one window; the pieces are
//! [`spectral_envelope`], [`find_peaks`] and [`categorise`]. The choices
//! (normalisation, kernel, ends, ν_n, singular covariance, peak rule) are in
//! `docs/oscillation.md`.
//!
//! ```
//! use forensics::diag::oscillation::{run, OscillationOptions};
//! use std::f64::consts::PI;
//! // Three tags share a 0.1 cycles/sample oscillation, one does not.
//! let n = 1024;
//! let mut s = 12345u64;
//! let mut noise = move || { s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407); (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5 };
//! let cols: Vec<Vec<f64>> = (0..4)
//!     .map(|j| (0..n).map(|t| if j < 3 { (2.0 * PI * 0.1 * t as f64 + j as f64).cos() } else { 0.0 } + noise()).collect())
//!     .collect();
//! let f = run(&cols, 1.0, &OscillationOptions::default()).unwrap();
//! assert_eq!(f.peaks.len(), 1);
//! assert_eq!(f.peaks[0].peak.index, 102); // 0.1 · 1024 ≈ 102
//! assert_eq!(f.peaks[0].oscillating, vec![0, 1, 2]);
//! ```

mod categorise;
mod envelope;
mod oci;
mod peaks;
mod spca;

pub use categorise::{Categorisation, CategoriseOptions, FrequencyCategory, MultiFrequencyTag, NuReading, TagStatistic, categorise};
pub use envelope::{Convention, EnvelopeOptions, Form, Solver, SpectralEnvelope, spectral_envelope};
pub use oci::{OciEntry, OciOptions, OciRanking, OciRule, oci, oci_at_peak};
pub use peaks::{Peak, PeakOptions, find_peaks, find_peaks_in};
pub use spca::{SpcaOptions, SpectralPca, spectral_pca};

use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::dsp::{check_columns, sum_by};
use crate::error::{Error, Result};

/// Options of [`run`]: one block per step of §2.4.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct OscillationOptions {
    /// The envelope used to find the oscillation frequencies (§2.2). Default:
    /// [`EnvelopeOptions::default`] (Eq. 2.11, triangular r = 1). With
    /// [`Form::Full`] the peaks come from Eq. 2.9 and the categorisation from
    /// a second, diagonal envelope with the same kernel and convention (§2.3
    /// uses Eq. 2.11 only), or with [`CategoriseOptions::kernel`] if set.
    pub envelope: EnvelopeOptions,
    /// Peak rule. Default: [`PeakOptions::default`].
    pub peaks: PeakOptions,
    /// χ² test (Eq. 2.13). Default: [`CategoriseOptions::default`] (α = 0.001).
    pub categorise: CategoriseOptions,
}

impl OscillationOptions {
    /// Check every block.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        self.envelope.validate()?;
        self.peaks.validate()?;
        self.categorise.validate()
    }
}

/// One oscillation of a window and the tags that carry it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OscillationPeak {
    /// Where it is and how strong.
    pub peak: Peak,
    /// The test of every analysed tag at the peak (tag = input column index).
    pub tags: Vec<TagStatistic>,
    /// Input columns found oscillating (statistic > χ²₂(α)), in column order.
    pub oscillating: Vec<usize>,
}

/// What [`run`] finds in one window.
#[derive(Debug, Clone)]
pub struct OscillationFindings {
    /// The envelope the peaks were read from (`options.envelope.form`), over
    /// the analysed (non-constant) columns: λ̂ at every Fourier index, β̂
    /// (and, diagonal form, the raw statistics) at the peaks only
    /// ([`SpectralEnvelope::beta_indices`]); [`spectral_envelope`] solves
    /// every index.
    pub envelope: SpectralEnvelope,
    /// Input column index of each envelope series.
    pub analysed: Vec<usize>,
    /// Input columns left out because they are constant in the window.
    pub constant: Vec<usize>,
    /// Sample period in seconds.
    pub period_s: f64,
    /// χ²₂(α).
    pub threshold: f64,
    /// The oscillations, by decreasing envelope value.
    pub peaks: Vec<OscillationPeak>,
    /// Input columns oscillating at two or more of the peaks, with the
    /// Fourier indices.
    pub multi_frequency: Vec<MultiFrequencyTag>,
}

/// Detect and categorise the oscillations of one window (§2.4): `columns`
/// are equally long tag series sampled every `period_s` seconds.
///
/// Constant columns (no spectrum) are left out and listed in
/// [`OscillationFindings::constant`]; the others are analysed.
///
/// # Errors
/// [`Error::EmptySelection`] for no columns or only constant ones;
/// [`Error::BadLayout`] for unequal lengths; [`Error::NotNumeric`] for a
/// non-finite value; [`Error::BadOption`] for invalid options, a
/// non-positive period, or too few samples for the kernel;
/// [`Error::Singular`] when [`Form::Full`] is asked for and the tags'
/// correlation matrix is too ill-conditioned (use [`Form::Diagonal`]).
pub fn run<C: AsRef<[f64]>>(columns: &[C], period_s: f64, options: &OscillationOptions) -> Result<OscillationFindings> {
    options.validate()?;
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(Error::BadOption { option: "period_s", detail: format!("sample period {period_s} s is not a positive number") });
    }
    let n = check_columns(columns, 2)?;
    let all: Vec<&[f64]> = columns.iter().map(AsRef::as_ref).collect();
    let flat: Vec<bool> = all.par_iter().map(|c| is_constant(c)).collect();
    let (analysed, constant): (Vec<usize>, Vec<usize>) = (0..columns.len()).partition(|&j| !flat[j]);
    if analysed.is_empty() {
        return Err(Error::EmptySelection {
            what: format!("the oscillation window ({n} samples, {} tags, all constant)", columns.len()),
            hint: "select tags that move in the window".into(),
        });
    }
    let cols: Vec<&[f64]> = analysed.iter().map(|&j| all[j]).collect();
    let cat_kernel = options.categorise.kernel.as_ref().unwrap_or(&options.envelope.kernel);
    // β̂ and the Eq. 2.12–2.13 statistics are needed at the peaks only: the
    // envelope solves them there, after λ̂ (which is what lets the diagonal
    // form stream, see `spectral_envelope_select`).
    let mut found = None;
    let half_width = options.envelope.kernel.half_width();
    let envelope = envelope::spectral_envelope_select(&cols, &options.envelope, |lambda, n_fft| {
        let peaks = find_peaks_in(lambda, n_fft, half_width, period_s, &options.peaks)?;
        let indices = peaks.iter().map(|p| p.index).collect();
        found = Some(peaks);
        Ok(indices)
    })?;
    let peaks = found.expect("the envelope calls select once");
    let indices: Vec<usize> = peaks.iter().map(|p| p.index).collect();
    let diag_env;
    let cat_env = if envelope.form() == Form::Diagonal && envelope.kernel() == cat_kernel {
        &envelope
    } else {
        let o = options.envelope.clone().with_form(Form::Diagonal).with_kernel(cat_kernel.clone());
        diag_env = envelope::spectral_envelope_at(&cols, &o, &indices)?;
        &diag_env
    };
    let cat = categorise(cat_env, &indices, &options.categorise)?;
    let to_input = |t: &TagStatistic| TagStatistic { tag: analysed[t.tag], ..t.clone() };
    let peaks = peaks
        .into_iter()
        .zip(cat.frequencies)
        .map(|(peak, f)| OscillationPeak {
            peak,
            tags: f.tags.iter().map(to_input).collect(),
            oscillating: f.oscillating.iter().map(|&j| analysed[j]).collect(),
        })
        .collect();
    let multi_frequency = cat.multi_frequency.into_iter().map(|m| MultiFrequencyTag { tag: analysed[m.tag], ..m }).collect();
    Ok(OscillationFindings { envelope, analysed, constant, period_s, threshold: cat.threshold, peaks, multi_frequency })
}

/// No variation beyond rounding: every value equal to 1e-12 of the largest
/// magnitude, or a variance below the envelope's own limit (1e-24 of the
/// mean square). A set point held at 1.2 has a computed variance of ~1e-26
/// from rounding alone; it must count as constant here, or the envelope
/// refuses the window.
fn is_constant(x: &[f64]) -> bool {
    let (lo, hi) = crate::dsp::min_max(x);
    if hi - lo <= 1e-12 * lo.abs().max(hi.abs()) {
        return true;
    }
    // At unit scale (exact), so 1e300 does not overflow nor 1e-300 underflow;
    // scaled on the fly, not copied.
    let s = crate::dsp::unit_scale(x);
    let n = x.len() as f64;
    let mean = sum_by(x, |v| v * s) / n;
    let ms = sum_by(x, |v| (v * s) * (v * s)) / n;
    let var = sum_by(x, |v| (v * s - mean).powi(2)) / n;
    !(var > 1e-24 * ms && var > 0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::PI;

    #[test]
    fn constant_columns_are_left_out() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let n = 2048;
        let mut cols: Vec<Vec<f64>> = (0..4)
            .map(|j| {
                (0..n)
                    .map(|t| {
                        rng.sample::<f64, _>(rand_distr::StandardNormal)
                            + if j != 1 { (2.0 * PI * 0.05 * t as f64 + j as f64).sin() } else { 0.0 }
                            + if j >= 2 { 0.8 * (2.0 * PI * 0.2 * t as f64).sin() } else { 0.0 }
                    })
                    .collect()
            })
            .collect();
        cols.insert(1, vec![7.5; n]);
        // The thesis's r = 1 kernel averages only 3 ordinates: its χ² test
        // flags noise-only series too often (docs/oscillation.md). Exact sets
        // with a wider kernel for the test.
        let mut o = OscillationOptions::default();
        o.categorise.kernel = Some(crate::dsp::Kernel::daniell(10));
        let f = run(&cols, 10.0, &o).unwrap();
        let thesis = run(&cols, 10.0, &OscillationOptions::default()).unwrap();
        for (p, q) in f.peaks.iter().zip(&thesis.peaks) {
            assert_eq!(p.peak, q.peak);
            assert!(p.oscillating.iter().all(|j| q.oscillating.contains(j)), "{:?} ⊄ {:?}", p.oscillating, q.oscillating);
        }
        assert_eq!(f.constant, vec![1]);
        assert_eq!(f.analysed, vec![0, 2, 3, 4]);
        let idx: Vec<usize> = f.peaks.iter().map(|p| p.peak.index).collect();
        assert_eq!(idx.len(), 2, "{idx:?}");
        assert!(idx.contains(&102) && idx.contains(&410), "{idx:?}");
        let at = |k| f.peaks.iter().find(|p| p.peak.index == k).unwrap();
        assert_eq!(at(102).oscillating, vec![0, 3, 4]);
        assert_eq!(at(410).oscillating, vec![3, 4]);
        assert_eq!(f.multi_frequency.iter().map(|m| m.tag).collect::<Vec<_>>(), vec![3, 4]);
        assert!((at(102).peak.period_s - 2048.0 / 102.0 * 10.0).abs() < 1e-9);
        // Full form for detection, diagonal for categorisation: same answer here.
        o.envelope.form = Form::Full;
        let g = run(&cols, 10.0, &o).unwrap();
        assert_eq!(
            g.peaks.iter().map(|p| p.oscillating.clone()).collect::<Vec<_>>(),
            f.peaks.iter().map(|p| p.oscillating.clone()).collect::<Vec<_>>()
        );
        assert!(run(&[vec![1.0; 64]], 1.0, &OscillationOptions::default()).is_err());
        assert!(run(&cols, -1.0, &OscillationOptions::default()).is_err());
    }

    #[test]
    fn options_round_trip_through_toml() {
        let text = "[envelope]\nform = \"full\"\nkernel = { triangular = 2 }\n[categorise]\nalpha = 0.01\nnu = \"literal\"\n";
        let o: OscillationOptions = toml::from_str(text).unwrap();
        assert_eq!(o.envelope.form, Form::Full);
        assert_eq!(o.envelope.kernel, crate::dsp::Kernel::triangular(2));
        assert_eq!(o.categorise.nu, NuReading::Literal);
        assert_eq!(o.peaks, PeakOptions::default());
        let back: OscillationOptions = toml::from_str(&toml::to_string(&o).unwrap()).unwrap();
        assert_eq!(back, o);
    }
}
