//! Oscillation frequencies: the significant peaks of the spectral envelope.
//!
//! Industrial envelopes carry a strong low-frequency ramp (diurnal effects,
//! §2.5.3); the thesis reads the oscillation peak *beside* it. The rule:
//! Fourier index k is a peak when
//!
//! 1. λ_k is the largest λ within ±g bins, g = r + 1 (r the kernel's
//!    half-width: a smoothed peak is 2r + 1 bins wide); ties go to the
//!    lowest index;
//! 2. it stands above **both** flanks: with the left flank
//!    L_k = [k − g − w, k − g − 1] and the right flank
//!    R_k = [k + g + 1, k + g + w], w = clamp(⌊k/2⌋, `min_flank_bins`,
//!    `max_flank_bins`) (about an octave each side), the baseline is
//!    b_k = max(median λ over L_k, median λ over R_k) and
//!    λ_k ≥ `min_ratio` · b_k. A ramp fails this (its left flank is
//!    higher); a peak beside the ramp passes (its left flank is the valley);
//! 3. L_k is clipped at k = 1 and must keep at least `min_flank_count`
//!    bins: a peak needs k ≥ g + `min_flank_count` + 1 (7 for r = 1, i.e.
//!    7 cycles in the window); below, a trend cannot be told from an oscillation. R_k reflects
//!    at Nyquist (λ(ω_{N−k}) = λ(ω_k));
//! 4. noisy envelopes need more: ln λ_k − ln b_k ≥ (√(2 ln N_b) +
//!    `log_z_margin`) · s, where s is a robust standard deviation of the
//!    log-envelope around the peak, 1.4826 · MAD of the differences
//!    ln λ_{j+2r+1} − ln λ_j over each flank, divided by √2 (differences at
//!    lag 2r + 1 are beyond the kernel's correlation and blind to a smooth
//!    trend such as the ramp), and √(2 ln N_b) is the typical largest of
//!    N_b = ⌊N/2⌋/(2r + 1) independent standard normal deviations, so the
//!    false-alarm rate per window does not grow with the window length.
//!    Envelopes of many independent tags are smooth (s small) and rule 2
//!    decides; the envelope of one tag, or of tags sharing one noise, is as
//!    rough as a single periodogram and rule 4 decides.
//!
//! 5. a local maximum that passes rules 1–3 but not 4 (a *rough*
//!    candidate) is still an oscillation when at least `rescue_min_tags`
//!    tags are individually significant there: each tag's Eq. 2.13
//!    statistic, on a wide Daniell kernel (`rescue_half_width`, so the χ²₂
//!    law holds), above χ²₂(α/M) with M the number of rough candidates of
//!    the window (Bonferroni, so the false-alarm rate per window stays α).
//!    Tags sharing one noise make the envelope as rough as one periodogram
//!    (rule 4 then asks for a contrast a real oscillation need not have),
//!    while their individual tests at the oscillation run into the hundreds.
//!    [`super::run`] applies this rule; [`find_peaks`] returns rules 1–4.
//!
//! Measured with the defaults (`calibrate` test, 40 windows each): no
//! spurious peak for 12 or 48 white tags, nor for 16 tags with an AR(1)
//! ramp and a diurnal drift; spurious peaks in 3 of 40 windows of a single
//! white series (n = 1024); a period-320 oscillation in 5 of 16 ramped tags (n = 8640,
//! amplitude 0.6 against unit noise) found in 36 of 40; the §2.2.4 example
//! with one common noise found 49 of 80 peaks.
//!
//! Peaks are reported by decreasing envelope value, at most `max_peaks`.

use serde::{Deserialize, Serialize};

use super::envelope::SpectralEnvelope;
use crate::error::{Error, Result};

/// Options of [`find_peaks`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct PeakOptions {
    /// Least ratio λ_k / b_k of a peak to its higher flank median. Default: 3.
    pub min_ratio: f64,
    /// Added to √(2 ln N_b) to give the least height of ln λ_k above ln b_k,
    /// in robust standard deviations of the log-envelope on the flanks
    /// (rule 4). Default: 0.25.
    pub log_z_margin: f64,
    /// Least flank width w in bins. Default: 8.
    pub min_flank_bins: usize,
    /// Largest flank width w in bins. Default: 256.
    pub max_flank_bins: usize,
    /// Least number of bins left in the (clipped) left flank. Default: 4.
    pub min_flank_count: usize,
    /// At most this many peaks, the highest envelope values. Default: 10.
    pub max_peaks: usize,
    /// Rule 5: least number of individually significant tags that make a
    /// rough candidate a peak; 0 turns the rule off. Default: 2.
    pub rescue_min_tags: usize,
    /// Rule 5: half-width m of the Daniell kernel (2m + 1 ordinates) of the
    /// per-tag tests at rough candidates, at most a sixteenth of the window.
    /// Default: 10 (21 ordinates: the χ²₂ law of Eq. 2.13 holds to within
    /// 10 % of its nominal tail, `docs/oscillation.md`).
    pub rescue_half_width: usize,
}

impl Default for PeakOptions {
    fn default() -> Self {
        PeakOptions {
            min_ratio: 3.0,
            log_z_margin: 0.25,
            min_flank_bins: 8,
            max_flank_bins: 256,
            min_flank_count: 4,
            max_peaks: 10,
            rescue_min_tags: 2,
            rescue_half_width: 10,
        }
    }
}

impl PeakOptions {
    /// Set [`min_ratio`](Self::min_ratio).
    pub fn with_min_ratio(mut self, v: f64) -> Self {
        self.min_ratio = v;
        self
    }
    /// Set [`log_z_margin`](Self::log_z_margin).
    pub fn with_log_z_margin(mut self, v: f64) -> Self {
        self.log_z_margin = v;
        self
    }
    /// Set [`max_peaks`](Self::max_peaks).
    pub fn with_max_peaks(mut self, v: usize) -> Self {
        self.max_peaks = v;
        self
    }

    /// Check the options.
    ///
    /// # Errors
    /// [`Error::BadOption`] for a ratio below 1, a negative or non-finite z,
    /// `min_flank_bins` > `max_flank_bins`, or `min_flank_count` = 0.
    pub fn validate(&self) -> Result<()> {
        let bad = |option, detail: String| Err(Error::BadOption { option, detail });
        if !(self.min_ratio.is_finite() && self.min_ratio >= 1.0) {
            return bad("oscillation.peaks.min_ratio", format!("{} is not a finite number ≥ 1", self.min_ratio));
        }
        if !self.log_z_margin.is_finite() {
            return bad("oscillation.peaks.log_z_margin", format!("{} is not a finite number", self.log_z_margin));
        }
        if self.min_flank_bins > self.max_flank_bins || self.min_flank_bins == 0 {
            return bad(
                "oscillation.peaks.min_flank_bins",
                format!("need 1 ≤ {} ≤ max_flank_bins = {}", self.min_flank_bins, self.max_flank_bins),
            );
        }
        if self.min_flank_count == 0 || self.min_flank_count > self.min_flank_bins {
            return bad("oscillation.peaks.min_flank_count", format!("need 1 ≤ {} ≤ min_flank_bins", self.min_flank_count));
        }
        if self.rescue_half_width == 0 {
            return bad("rescue_half_width", "must be at least 1".into());
        }
        Ok(())
    }
}

/// One oscillation frequency.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Peak {
    /// Fourier index k (ω_k = k/N).
    pub index: usize,
    /// k/N, cycles per sample.
    pub cycles_per_sample: f64,
    /// N/k, samples per cycle.
    pub period_samples: f64,
    /// N/k × the sample period, seconds per cycle.
    pub period_s: f64,
    /// λ̂(ω_k).
    pub envelope: f64,
    /// b_k, the higher flank median.
    pub baseline: f64,
    /// λ̂(ω_k)/b_k.
    pub ratio: f64,
    /// Found by rule 5 (the tags' own tests) although the envelope is too
    /// rough around it for rule 4.
    pub rescued: bool,
}

/// The oscillation peaks of an envelope (rule in the module docs).
///
/// # Errors
/// [`Error::BadOption`] for invalid options or a sample period that is not
/// a positive finite number.
pub fn find_peaks(env: &SpectralEnvelope, period_s: f64, opts: &PeakOptions) -> Result<Vec<Peak>> {
    find_peaks_in(env.lambda(), env.n_fft(), env.kernel().half_width(), period_s, opts)
}

/// [`find_peaks`] on a bare envelope: `lambda[k − 1]` = λ(k/N), k = 1 … ⌊N/2⌋,
/// `half_width` the kernel's r.
///
/// # Errors
/// As [`find_peaks`].
pub fn find_peaks_in(lambda: &[f64], n_fft: usize, half_width: usize, period_s: f64, opts: &PeakOptions) -> Result<Vec<Peak>> {
    Ok(scan_peaks_in(lambda, n_fft, half_width, period_s, opts)?.peaks)
}

/// The peaks of an envelope (rules 1–4) and its rough candidates.
#[derive(Debug, Clone, PartialEq)]
pub struct PeakScan {
    /// Peaks by rules 1–4, by decreasing envelope value, at most `max_peaks`.
    pub peaks: Vec<Peak>,
    /// Local maxima that pass rules 1–3 but not 4, by decreasing envelope
    /// value: the candidates of rule 5.
    pub rough: Vec<Peak>,
}

/// [`find_peaks_in`], with the rough candidates of rule 5 beside the peaks.
///
/// # Errors
/// As [`find_peaks`].
pub fn scan_peaks_in(lambda: &[f64], n_fft: usize, half_width: usize, period_s: f64, opts: &PeakOptions) -> Result<PeakScan> {
    opts.validate()?;
    if !(period_s.is_finite() && period_s > 0.0) {
        return Err(Error::BadOption { option: "period_s", detail: format!("sample period {period_s} s is not a positive number") });
    }
    let kmax = lambda.len();
    assert!(kmax <= n_fft / 2, "more envelope values than Fourier frequencies");
    // λ at any index ≥ 1, reflecting at Nyquist.
    let at = |k: usize| -> Option<f64> {
        if k >= 1 && k <= kmax {
            Some(lambda[k - 1])
        } else if k > kmax && k < n_fft {
            let kk = n_fft - k;
            (kk >= 1 && kk <= kmax).then(|| lambda[kk - 1])
        } else {
            None
        }
    };
    let g = half_width + 1;
    // The largest of N independent standard normal deviations is about √(2 ln N):
    // N = K/(2r + 1) roughly independent bins.
    let independent = (kmax as f64 / (2 * half_width + 1) as f64).max(std::f64::consts::E);
    let z = (2.0 * independent.ln()).sqrt() + opts.log_z_margin;
    let mut peaks = Vec::new();
    let mut rough = Vec::new();
    let mut left = Vec::new();
    let mut right = Vec::new();
    let mut scratch = Vec::new();
    for k in 1..=kmax {
        let lk = lambda[k - 1];
        if lk <= 0.0 {
            continue;
        }
        // 1. local maximum over ±g (ties to the lowest index).
        let local_max = (1..=g).all(|d| at(k + d).is_none_or(|v| v <= lk) && (d >= k || at(k - d).is_none_or(|v| v < lk)));
        if !local_max {
            continue;
        }
        // 2–3. flanks.
        let w = (k / 2).clamp(opts.min_flank_bins, opts.max_flank_bins);
        left.clear();
        right.clear();
        for d in g + 1..=g + w {
            if d < k {
                left.extend(at(k - d));
            }
            right.extend(at(k + d));
        }
        if left.len() < opts.min_flank_count || right.len() < opts.min_flank_count {
            continue;
        }
        // Most local maxima of a noisy envelope fail rule 2 on a count alone:
        // when more than half a flank has min_ratio · λ > λ_k, its median m
        // has min_ratio · m > λ_k (the product is monotone in λ), so the
        // exact test below would reject it too.
        let above = |side: &[f64]| side.iter().filter(|&&v| opts.min_ratio * v > lk).count() > side.len() / 2;
        if above(&left) || above(&right) {
            continue;
        }
        scratch.clear();
        scratch.extend_from_slice(&left);
        let ml = median(&mut scratch);
        scratch.clear();
        scratch.extend_from_slice(&right);
        let baseline = ml.max(median(&mut scratch));
        if baseline <= 0.0 || lk < opts.min_ratio * baseline {
            continue;
        }
        // 4. robust spread of the log-envelope on the flanks, from differences
        //    at lag 2r + 1 (beyond the kernel's correlation) so that a trend
        //    (the ramp) does not count as spread.
        let lag = 2 * half_width + 1;
        let mut diffs: Vec<f64> = Vec::with_capacity(2 * w);
        for side in [&left, &right] {
            // Flanks are stored nearest-first; consecutive entries are adjacent bins.
            for pair in side.windows(lag + 1) {
                if pair[0] > 0.0 && pair[lag] > 0.0 {
                    diffs.push((pair[lag] / pair[0]).ln());
                }
            }
        }
        let s = robust_sd(&mut diffs) / std::f64::consts::SQRT_2;
        let n = n_fft as f64;
        let peak = Peak {
            index: k,
            cycles_per_sample: k as f64 / n,
            period_samples: n / k as f64,
            period_s: n / k as f64 * period_s,
            envelope: lk,
            baseline,
            ratio: lk / baseline,
            rescued: false,
        };
        if (lk / baseline).ln() < z * s { rough.push(peak) } else { peaks.push(peak) }
    }
    let by_height = |a: &Peak, b: &Peak| b.envelope.total_cmp(&a.envelope).then(a.index.cmp(&b.index));
    peaks.sort_by(by_height);
    peaks.truncate(opts.max_peaks);
    rough.sort_by(by_height);
    Ok(PeakScan { peaks, rough })
}

/// 1.4826 × the median absolute deviation from the median (0 for fewer than 2 values).
fn robust_sd(v: &mut [f64]) -> f64 {
    if v.len() < 2 {
        return 0.0;
    }
    let med = median(v);
    let mut dev: Vec<f64> = v.iter().map(|x| (x - med).abs()).collect();
    1.4826 * median(&mut dev)
}

/// The median by selection (O(n); the same value as sorting).
pub(crate) fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    let n = v.len();
    let (lo, mid, _) = v.select_nth_unstable_by(n / 2, f64::total_cmp);
    let mid = *mid;
    if n % 2 == 1 { mid } else { 0.5 * (lo.iter().copied().max_by(f64::total_cmp).expect("n ≥ 2") + mid) }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::oscillation::{EnvelopeOptions, spectral_envelope};
    use rand::SeedableRng;
    use std::f64::consts::PI;

    use crate::testing::noise_from as noise;

    /// AR(1) with pole `a`: a low-frequency "ramp" in the spectrum.
    fn ar1(n: usize, a: f64, rng: &mut rand_chacha::ChaCha8Rng) -> Vec<f64> {
        let e = noise(n + 500, rng);
        let mut y = 0.0;
        let mut out = Vec::with_capacity(n + 500);
        for v in e {
            y = a * y + v;
            out.push(y);
        }
        out.split_off(500)
    }

    #[test]
    fn ramp_alone_gives_no_peak_and_peak_beside_ramp_is_found() {
        let n = 8640;
        let period = 320.0; // 27 cycles, as the Eastman case (§2.5.3)
        let mut false_alarms = 0;
        let mut found = 0;
        for seed in 0..8 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut cols = Vec::new();
            for j in 0..16 {
                let mut x = ar1(n, 0.995, &mut rng);
                let e = noise(n, &mut rng);
                // Slow drift (diurnal-like) plus white measurement noise.
                for t in 0..n {
                    x[t] = 0.1 * x[t] + 2.0 * (2.0 * PI * t as f64 / 4320.0 + j as f64).sin() + e[t];
                }
                cols.push(x);
            }
            let env = spectral_envelope(&cols, &EnvelopeOptions::default()).unwrap();
            let p = find_peaks(&env, 20.0, &PeakOptions::default()).unwrap();
            false_alarms += p.len();
            // Add the oscillation to 5 of the 16 tags.
            for (j, c) in cols.iter_mut().enumerate().take(5) {
                for (t, v) in c.iter_mut().enumerate() {
                    *v += 0.8 * (2.0 * PI * t as f64 / period + j as f64).cos();
                }
            }
            let env = spectral_envelope(&cols, &EnvelopeOptions::default()).unwrap();
            let p = find_peaks(&env, 20.0, &PeakOptions::default()).unwrap();
            assert!(p.len() <= 1, "seed {seed}: {p:?}");
            if let Some(pk) = p.first() {
                assert_eq!(pk.index, 27);
                assert!((pk.period_samples - 320.0).abs() < 1e-9 && (pk.period_s - 6400.0).abs() < 1e-6);
                found += 1;
            }
        }
        assert_eq!(false_alarms, 0);
        assert_eq!(found, 8);
    }

    /// False alarms and detections of the rule under a few null models, for
    /// a grid of thresholds. `cargo test --release --lib calibrate -- --ignored --nocapture`.
    #[test]
    #[ignore]
    fn calibrate() {
        let grid = [(3.0, 0.0), (3.0, 0.25), (3.0, 0.5), (3.0, 0.75), (3.0, 1.0), (2.5, 0.5)];
        let seeds = 40;
        for (name, m, n, ramp, amp) in [
            ("white m=1", 1, 1024, false, 0.0),
            ("white m=12", 12, 1024, false, 0.0),
            ("white m=48", 48, 8640, false, 0.0),
            ("ramp m=1", 1, 8640, true, 0.0),
            ("ramp m=16", 16, 8640, true, 0.0),
            ("ramp m=16 + osc 0.6 in 5", 16, 8640, true, 0.6),
            ("ramp m=16 + osc 0.4 in 5", 16, 8640, true, 0.4),
            ("ramp m=48 + osc 0.4 in 5", 48, 8640, true, 0.4),
        ] {
            let mut counts = vec![(0usize, 0usize); grid.len()];
            for seed in 0..seeds {
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1000 + seed);
                let cols: Vec<Vec<f64>> = (0..m)
                    .map(|j| {
                        let e = noise(n, &mut rng);
                        let a = if ramp { ar1(n, 0.995, &mut rng) } else { vec![0.0; n] };
                        (0..n)
                            .map(|t| {
                                let osc = if j < 5 { amp * (2.0 * PI * t as f64 / 320.0 + j as f64).cos() } else { 0.0 };
                                let drift = if ramp { 0.1 * a[t] + 2.0 * (2.0 * PI * t as f64 / 4320.0 + j as f64).sin() } else { 0.0 };
                                e[t] + osc + drift
                            })
                            .collect()
                    })
                    .collect();
                let env = spectral_envelope(&cols, &EnvelopeOptions::default()).unwrap();
                for (c, &(ratio, z)) in counts.iter_mut().zip(&grid) {
                    let o = PeakOptions { min_ratio: ratio, log_z_margin: z, ..PeakOptions::default() };
                    let p = find_peaks(&env, 1.0, &o).unwrap();
                    let hit = p.iter().filter(|p| p.index == n / 320 || p.index == n / 320 + 1).count();
                    c.0 += p.len() - hit;
                    c.1 += hit;
                }
            }
            let row: Vec<String> = grid.iter().zip(&counts).map(|(g, c)| format!("r{}z{}: fa {} hit {}", g.0, g.1, c.0, c.1)).collect();
            println!("{name:28} ({seeds} windows) {}", row.join(" | "));
        }
        // §2.2.4 with one common noise (r = 2): hits at 51 and 154.
        let mut counts = vec![(0usize, 0usize); grid.len()];
        for seed in 0..seeds {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(2000 + seed);
            let e = noise(513, &mut rng);
            let c = |a: f64, w: f64, l: f64, t: usize| a * (2.0 * PI * w * (t as f64 - l)).cos();
            type Terms<'a> = &'a [(f64, f64, f64)];
            let spec: [(f64, Terms); 12] = [
                (0.5, &[(0.8, 0.1, 0.0)]),
                (0.5, &[(0.6, 0.1, 5.0)]),
                (0.5, &[(0.4, 0.1, 15.0)]),
                (0.5, &[(0.2, 0.1, 2.0)]),
                (-0.5, &[(0.9, 0.3, 0.0)]),
                (-0.5, &[(0.7, 0.3, 7.0)]),
                (-0.5, &[(0.5, 0.3, 10.0)]),
                (-0.5, &[(0.3, 0.3, 20.0)]),
                (0.5, &[(0.4, 0.1, 6.0), (0.5, 0.3, 8.0)]),
                (-0.5, &[(0.8, 0.1, 16.0), (0.6, 0.3, 4.0)]),
                (0.5, &[]),
                (-0.5, &[]),
            ];
            let cols: Vec<Vec<f64>> = spec
                .iter()
                .map(|(ma, cs)| (1..=512).map(|t| e[t] + ma * e[t - 1] + cs.iter().map(|&(a, w, l)| c(a, w, l, t)).sum::<f64>()).collect())
                .collect();
            let env = spectral_envelope(&cols, &EnvelopeOptions::default().with_kernel(crate::dsp::Kernel::triangular(2))).unwrap();
            for (cnt, &(ratio, z)) in counts.iter_mut().zip(&grid) {
                let o = PeakOptions { min_ratio: ratio, log_z_margin: z, ..PeakOptions::default() };
                let p = find_peaks(&env, 1.0, &o).unwrap();
                let hit = p.iter().filter(|p| p.index == 51 || p.index == 154).count();
                cnt.0 += p.len() - hit;
                cnt.1 += hit;
            }
        }
        let row: Vec<String> = grid.iter().zip(&counts).map(|(g, c)| format!("r{}z{}: fa {} hit {}", g.0, g.1, c.0, c.1)).collect();
        println!("{:28} ({seeds} windows) {}", "sim12 common noise (of 80)", row.join(" | "));
    }

    #[test]
    fn white_noise_gives_few_peaks() {
        // Measured: 0 peaks in 50 windows of 12 white series; a single white
        // series (the roughest envelope) gives a spurious peak in 5 of 50 windows.
        let (mut single, mut twelve) = (0, 0);
        for seed in 0..50 {
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(100 + seed);
            for m in [1, 12] {
                let cols: Vec<Vec<f64>> = (0..m).map(|_| noise(1024, &mut rng)).collect();
                let env = spectral_envelope(&cols, &EnvelopeOptions::default()).unwrap();
                let p = find_peaks(&env, 1.0, &PeakOptions::default()).unwrap().len();
                if m == 1 { single += p } else { twelve += p }
            }
        }
        assert_eq!(twelve, 0);
        assert!(single <= 6, "{single} spurious peaks in 50 single-series windows");
    }

    #[test]
    fn rule_details() {
        // A flat envelope with one bump at k = 40 and a ramp at the start.
        let n_fft = 256;
        let mut l: Vec<f64> = (1..=128).map(|k| 1.0 + 50.0 / (k as f64).powi(2)).collect();
        l[39] = 10.0;
        l[38] = 5.0;
        l[40] = 5.0;
        let p = find_peaks_in(&l, n_fft, 1, 2.0, &PeakOptions::default()).unwrap();
        assert_eq!(p.len(), 1);
        assert_eq!(p[0].index, 40);
        assert!((p[0].cycles_per_sample - 40.0 / 256.0).abs() < 1e-15);
        assert!((p[0].period_s - 12.8).abs() < 1e-12);
        // The ramp's top at k = 1..6 is never a peak; a bump on the ramp's flank at k = 5 is excluded.
        l[4] = 1000.0;
        let p = find_peaks_in(&l, n_fft, 1, 2.0, &PeakOptions::default()).unwrap();
        assert!(p.iter().all(|p| p.index != 5));
        // Near Nyquist the right flank reflects.
        l[125] = 10.0;
        let p = find_peaks_in(&l, n_fft, 1, 2.0, &PeakOptions::default()).unwrap();
        assert!(p.iter().any(|p| p.index == 126));
        assert!(find_peaks_in(&l, n_fft, 1, 0.0, &PeakOptions::default()).is_err());
    }
}
