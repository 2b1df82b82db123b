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
pub(crate) use peaks::median;
pub use peaks::{Peak, PeakOptions, PeakScan, find_peaks, find_peaks_in, scan_peaks_in};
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
        let scan = scan_peaks_in(lambda, n_fft, half_width, period_s, &options.peaks)?;
        let indices = scan.peaks.iter().map(|p| p.index).collect();
        found = Some(scan);
        Ok(indices)
    })?;
    let PeakScan { mut peaks, rough } = found.expect("the envelope calls select once");
    let rescued = rescue(&cols, envelope.n_fft(), &peaks, &rough, options)?;
    let any_rescued = !rescued.is_empty();
    if any_rescued {
        peaks.extend(rescued);
        peaks.sort_by(|a, b| b.envelope.total_cmp(&a.envelope).then(a.index.cmp(&b.index)));
        peaks.truncate(options.peaks.max_peaks);
    }
    let indices: Vec<usize> = peaks.iter().map(|p| p.index).collect();
    let diag_env;
    // The detection envelope holds β̂ at the rule 1–4 peaks only.
    let cat_env = if envelope.form() == Form::Diagonal && envelope.kernel() == cat_kernel && !any_rescued {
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

/// Rule 5 of the peak rule (`peaks` module docs): a rough candidate k is a
/// peak when at least `rescue_min_tags` tags have their own spectrum peak
/// there. Per tag j, S_j(k) is the periodogram averaged over the 2m + 1
/// bins around k (Daniell, m = `rescue_half_width`) and f_j its level on
/// the flanks (the higher of the median periodograms over bins
/// k − (m + 1 … m + w) and k + (m + 1 … m + w), w = max(2m + 1, 16),
/// divided by ln 2, the median of Exp(1); a sloping spectrum thus never
/// passes on its slope alone, and a candidate whose flanks would run past
/// bin 1 or Nyquist, where a spectrum rising to the edge is a local
/// maximum only by reflection, is not tested); with no
/// line at k, S_j(k)/f_j is Gamma(2m + 1, 1/(2m + 1)), tested at
/// 1 − α/(M·p) for M candidates and p tags (Bonferroni: at most α false
/// peaks per window). Each tag's own spectrum is what tells a line from a
/// noise shared by all tags: a shared noise is coherent across tags at
/// every frequency (their Eq. 2.13 statistics are huge everywhere), but in
/// any one tag it is just noise. Candidates are taken greedily by height;
/// one within 2m + 1 bins of a peak (or of a rescued candidate) is not
/// tested, since its average would carry that peak's power.
fn rescue(cols: &[&[f64]], n_fft: usize, peaks: &[Peak], rough: &[Peak], o: &OscillationOptions) -> Result<Vec<Peak>> {
    use crate::dsp::{RealDft, half_bin, smoothing_terms};
    use statrs::distribution::{ContinuousCDF, Gamma};
    let need = o.peaks.rescue_min_tags;
    let n = cols.first().map_or(0, |c| c.len());
    let m = o.peaks.rescue_half_width.min(n / 32);
    if need == 0 || cols.len() < need || m == 0 || rough.is_empty() {
        return Ok(Vec::new());
    }
    let reach = 2 * m + 1;
    let clear = |k: usize, of: &[Peak]| of.iter().all(|p| p.index.abs_diff(k) > reach);
    let flank = reach.max(16);
    let inside = |k: usize| k > m + flank && k + m + flank <= n_fft / 2;
    let tested: Vec<&Peak> = rough.iter().filter(|r| inside(r.index) && clear(r.index, peaks)).collect();
    if tested.is_empty() {
        return Ok(Vec::new());
    }
    let a = reach as f64;
    let tail = o.categorise.alpha / (tested.len() * cols.len()) as f64;
    let limit =
        Gamma::new(a, a).map_err(|e| Error::BadOption { option: "rescue_half_width", detail: e.to_string() })?.inverse_cdf(1.0 - tail);
    let kernel = crate::dsp::Kernel::daniell(m);
    let dft = RealDft::new(n, n_fft);
    // Per candidate, the number of tags with their own line there; tags in
    // parallel, each with its own buffers, summed in tag order.
    let per_tag = |c: &&[f64]| -> Vec<bool> {
        let mut buf = dft.buffers();
        let x = dft.input(&mut buf);
        x.copy_from_slice(c);
        crate::dsp::detrend_in_place(x, o.envelope.detrend);
        let mut half = vec![faer::c64::new(0.0, 0.0); dft.half_len()];
        dft.forward(&mut buf, &mut half);
        let power = |b: usize| half_bin(&half, n_fft, b).norm_sqr();
        let mut side = Vec::with_capacity(flank);
        let mut level = |bins: &mut dyn Iterator<Item = usize>| {
            side.clear();
            side.extend(bins.map(power));
            peaks::median(&mut side) / std::f64::consts::LN_2
        };
        tested
            .iter()
            .map(|p| {
                let k = p.index;
                let s: f64 = smoothing_terms(k, n_fft, &kernel).into_iter().map(|(b, w)| w * power(b)).sum();
                let f = level(&mut (m + 1..=m + flank).map(|d| k - d)).max(level(&mut (m + 1..=m + flank).map(|d| k + d)));
                f > 0.0 && s > limit * f
            })
            .collect()
    };
    use rayon::prelude::*;
    let lines: Vec<Vec<bool>> = cols.par_iter().map(per_tag).collect();
    let mut out: Vec<Peak> = Vec::new();
    for (i, p) in tested.iter().enumerate() {
        let count = lines.iter().filter(|l| l[i]).count();
        if count >= need && clear(p.index, &out) {
            out.push(Peak { rescued: true, ..(*p).clone() });
        }
    }
    Ok(out)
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

    /// Rule 5 adds no peak to noise: white tags, a single tag, and ramped
    /// drifting tags (the `peaks::tests::calibrate` cases), 40 windows each.
    #[test]
    fn rescue_adds_no_peak_to_noise() {
        for (m, n, ramp) in [(12, 1024, false), (48, 4096, false), (1, 1024, false), (16, 8640, true)] {
            let mut rescued = 0;
            for seed in 0..40 {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3000 + seed);
                let cols: Vec<Vec<f64>> = (0..m)
                    .map(|j| {
                        let e = crate::testing::noise_from(n, &mut rng);
                        let mut a = 0.0;
                        (0..n)
                            .map(|t| {
                                a = 0.995 * a + 0.1 * rng.sample::<f64, _>(rand_distr::StandardNormal);
                                let drift = if ramp { a + 2.0 * (2.0 * PI * t as f64 / 4320.0 + j as f64).sin() } else { 0.0 };
                                e[t] + drift
                            })
                            .collect()
                    })
                    .collect();
                let f = run(&cols, 1.0, &OscillationOptions::default()).unwrap();
                rescued += f.peaks.iter().filter(|p| p.peak.rescued).count();
            }
            assert_eq!(rescued, 0, "{m} tags × {n}: {rescued} rescued peaks in 40 noise windows");
        }
    }

    /// Rule 5 finds a line that several tags carry under one shared noise,
    /// where the envelope is as rough as one periodogram.
    #[test]
    fn rescue_finds_a_line_under_a_shared_noise() {
        let n = 1024;
        let mut hits = 0;
        for seed in 0..20 {
            let e = crate::testing::noise(n + 1, 40 + seed);
            let cols: Vec<Vec<f64>> = (0..8)
                .map(|j| {
                    let amp = if j < 4 { 0.5 } else { 0.0 };
                    (0..n).map(|t| e[t + 1] + 0.5 * e[t] + amp * (2.0 * PI * 0.2 * t as f64 + j as f64).cos()).collect()
                })
                .collect();
            let f = run(&cols, 1.0, &OscillationOptions::default()).unwrap();
            hits += f.peaks.iter().any(|p| p.peak.index.abs_diff(205) <= 1) as usize;
        }
        assert!(hits >= 18, "line found in {hits} of 20");
    }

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
