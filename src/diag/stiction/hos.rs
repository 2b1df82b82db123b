//! The thesis's nonlinearity test (§3.2.1: squared bicoherence of the
//! control error, Eq. 3.2, and the NGI/NLI indices of Choudhury, Shah &
//! Thornhill 2004) made valid for short records: the segment length is
//! chosen from the record length, and the critical values come from the
//! null distribution for the actual number of segments K and bins M instead
//! of the fixed 0.001 / 0.01.
//!
//! # Null distribution
//!
//! Under a Gaussian null one bin's bic² is a squared cosine between a fixed
//! vector and a random direction in ℂ^K: Beta(1, K − 1), mean 1/K (the χ²₂/2K
//! of Hinich 1982 is its large-K limit). With a Hann window and 50 % overlap
//! the segments are slightly dependent and neighbouring bins correlated;
//! both are absorbed in two constants measured once on white noise and
//! AR(1) series (unit test `null_false_alarm_rate_is_alpha`): an effective
//! K_e = `KE_RATIO` · K and a variance inflation c_w = `C_W` of the domain
//! mean. With z = Φ⁻¹(1 − α):
//!
//!   μ_crit = (1/K_e)(1 + z √(c_w/M))                     (mean bic² over the domain)
//!   NLI_crit = 1 − (−ln(1 − α)/M)^{1/(K_e − 1)} − 1.964/K_e
//!
//! the second from the Beta tail of the largest of M bins minus the robust
//! μ̃ + 2σ̃ of an Exp(1/K_e) trimmed to its 10–90 % quantiles (research
//! notes §2.3). The test reports NGI* = μ̂ − μ_crit and NLI* = NLI −
//! NLI_crit.
//!
//! NLI measures how far the largest bin stands above the others, so a wave
//! whose harmonics are *all* coupled (a sawtooth, a stiction cycle with
//! many harmonics) raises the robust mean with it and reads small. Hinich's
//! linearity test looks instead at the spread of bic² over the domain: a
//! linear non-Gaussian process has a constant bicoherence, so its spread is
//! that of the estimation noise. The spread index is the interquartile range
//! of bic² in units of the null's, ln 3 / K_e; the error is *nonlinear* when
//! NGI* > 0 and (NLI* > 0 or spread > `SPREAD_CRIT`).
//!
//! # Segment length
//!
//! e is decimated (zero-phase low-pass, then every q-th sample) so that an
//! oscillation of P samples keeps about 8 to 16 samples per cycle; then L
//! is the largest of 128, 64, 32 giving K ≥ 16 segments (and L ≥ 2P); K
//! between 8 and 15 is computed and flagged as low power; fewer segments
//! and the test does not run.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, Normal};

use crate::diag::nonlinearity::{Bicoherence, BicoherenceOptions, bandpass, bicoherence};
use crate::dsp::Window;

/// K_e / K for a Hann window at 50 % overlap (measured: unit test).
pub(crate) const KE_RATIO: f64 = 0.97;
/// Variance inflation of the domain-mean bic² from correlated bins (measured).
pub(crate) const C_W: f64 = 2.3;
/// Spread (interquartile range of bic² over ln 3 / K_e) above which the
/// bicoherence is not constant: Hinich's linearity criterion (measured: the
/// null's 99.9 % quantile is below it, unit test).
pub(crate) const SPREAD_CRIT: f64 = 2.0;

/// The test's numbers.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HosTest {
    /// Segment length L after decimation.
    pub segment_len: usize,
    /// Segments K.
    pub segments: usize,
    /// Bins M of the principal domain.
    pub bins: usize,
    /// Decimation factor q of e.
    pub decimation: usize,
    /// Mean bic² over the domain.
    pub mean_bic2: f64,
    /// Its critical value μ_crit.
    pub mean_critical: f64,
    /// NGI* = mean − critical.
    pub ngi: f64,
    /// NLI = |max bic² − (μ̃ + 2σ̃)|.
    pub nli_raw: f64,
    /// NLI_crit.
    pub nli_critical: f64,
    /// NLI* = NLI − NLI_crit.
    pub nli: f64,
    /// Interquartile range of bic² in units of the null's (≈ 1 under the null).
    pub spread: f64,
    /// NGI* > 0 and (NLI* > 0 or spread > 2).
    pub nonlinear: bool,
    /// 8 ≤ K < 16: the test is weak.
    pub low_power: bool,
    /// The map (for drawing).
    #[serde(skip)]
    pub map: Option<Bicoherence>,
}

/// μ_crit and NLI_crit for K segments and M bins at level α.
pub(crate) fn critical_values(k: usize, m: usize, alpha: f64) -> (f64, f64) {
    let ke = KE_RATIO * k as f64;
    let z = Normal::new(0.0, 1.0).expect("standard normal").inverse_cdf(1.0 - alpha);
    let mean = (1.0 + z * (C_W / m as f64).sqrt()) / ke;
    let max = 1.0 - (-(1.0 - alpha).ln() / m as f64).powf(1.0 / (ke - 1.0));
    (mean, max - 1.964 / ke)
}

/// Run the test on the control error `e` (finite, one stretch) at level α.
/// `period`: a known oscillation period in samples. `Err` says why it
/// could not run.
pub(crate) fn test(e: &[f64], period: Option<f64>, alpha: f64) -> Result<HosTest, String> {
    let n = e.len();
    let q = match period {
        Some(p) if p > 16.0 => ((p / 8.0).floor() as usize).clamp(1, (n / 288).max(1)),
        _ => 1,
    };
    let ed: Vec<f64> = if q > 1 { bandpass::band_pass(e, 0.0, 0.5 / q as f64).into_iter().step_by(q).collect() } else { e.to_vec() };
    let nd = ed.len();
    let pd = period.map(|p| p / q as f64);
    let segs = |l: usize| if nd < l { 0 } else { 1 + (nd - l) / (l / 2) };
    let fits = |l: usize| pd.is_none_or(|p| l as f64 >= 2.0 * p);
    let pick = [128usize, 64, 32]
        .into_iter()
        .find(|&l| segs(l) >= 16 && fits(l))
        .or_else(|| [128usize, 64, 32].into_iter().find(|&l| segs(l) >= 16))
        .or_else(|| [64usize, 32].into_iter().find(|&l| segs(l) >= 8));
    let Some(l) = pick else {
        return Err(format!(
            "{nd} samples{} give fewer than 8 segments of 32",
            if q > 1 { format!(" (after decimation by {q})") } else { String::new() }
        ));
    };
    let o = BicoherenceOptions { segment_len: l, overlap: l / 2, window: Window::Hann, epsilon: 1e-8, min_segments: 8 };
    let map = bicoherence(&ed, &o).map_err(|err| match err {
        crate::error::Error::EmptySelection { .. } => "the control error is constant".to_string(),
        other => other.to_string(),
    })?;
    let k = map.segments;
    let m = map.domain_len();
    let (mean_critical, nli_critical) = critical_values(k, m, alpha);
    let mean = map.mean();
    let nli_raw = map.nli();
    let ngi = mean - mean_critical;
    let nli = nli_raw - nli_critical;
    let mut vals: Vec<f64> = map.domain().map(|e| e.2).collect();
    vals.sort_by(f64::total_cmp);
    let quantile = |p: f64| vals[((vals.len() - 1) as f64 * p).round() as usize];
    let spread = (quantile(0.75) - quantile(0.25)) * KE_RATIO * k as f64 / 3f64.ln();
    Ok(HosTest {
        segment_len: l,
        segments: k,
        bins: m,
        decimation: q,
        mean_bic2: mean,
        mean_critical,
        ngi,
        nli_raw,
        nli_critical,
        nli,
        spread,
        nonlinear: ngi > 0.0 && (nli > 0.0 || spread > SPREAD_CRIT),
        low_power: k < 16,
        map: Some(map),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The false-alarm rates of NGI* > 0 and NLI* > 0 on white noise and on
    /// AR(1) (a = 0.9) noise at the record lengths of interest stay near α:
    /// this is the measurement behind `KE_RATIO` and `C_W`.
    #[test]
    fn null_false_alarm_rate_is_alpha() {
        let alpha = 0.05;
        for &n in &[256usize, 750, 2048] {
            let (mut ngi, mut nli, mut both, mut reps, mut spread) = (0, 0, 0, 0, 0.0f64);
            for seed in 0..120u64 {
                let w = crate::testing::noise(n, 1000 + seed + n as u64 * 7);
                let x: Vec<f64> = if seed % 2 == 0 {
                    w
                } else {
                    let mut s = 0.0;
                    w.iter()
                        .map(|v| {
                            s = 0.9 * s + v;
                            s
                        })
                        .collect()
                };
                let t = test(&x, None, alpha).unwrap();
                reps += 1;
                ngi += usize::from(t.ngi > 0.0);
                nli += usize::from(t.nli > 0.0);
                both += usize::from(t.nonlinear);
                spread = spread.max(t.spread);
            }
            let (pn, pl, pb) = (ngi as f64 / reps as f64, nli as f64 / reps as f64, both as f64 / reps as f64);
            eprintln!("n = {n}: P(NGI*>0) {pn:.3}, P(NLI*>0) {pl:.3}, P(nonlinear) {pb:.3}, largest spread {spread:.2}");
            assert!(spread < SPREAD_CRIT, "n = {n}: spread {spread}");
            assert!(pn < 0.12 && pl < 0.12, "n = {n}: {pn} {pl}");
            assert!(pb < 0.05, "n = {n}: {pb}");
        }
    }

    #[test]
    fn quadratic_coupling_is_found_and_short_records_say_why() {
        // A noisy sawtooth: every harmonic phase-coupled to the fundamental.
        let n = 750;
        let w = crate::testing::noise(n, 5);
        let x: Vec<f64> = (0..n).map(|t| (t as f64 / 10.7).fract() - 0.5 + 0.05 * w[t]).collect();
        let t = test(&x, None, 0.05).unwrap();
        assert!(t.nonlinear, "NGI* {} NLI* {} spread {}", t.ngi, t.nli, t.spread);
        assert_eq!(t.segment_len, 64);
        assert!(test(&x[..120], None, 0.05).unwrap_err().contains("fewer than 8 segments"));
    }
}
