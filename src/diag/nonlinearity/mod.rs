//! Loop nonlinearity and valve stiction (thesis §3.2.1): the squared
//! bicoherence of the control error (Eq. 3.2), the NGI and NLI indices of
//! Choudhury, Shah & Thornhill (2004), and the pv–op ellipse whose width
//! along op is the apparent stiction (Choudhury et al. 2006).
//!
//! Per loop, [`diagnose_loop`] takes the control error e = sp − pv (−pv
//! without a set point), and
//!
//! 1. estimates bic²(f₁, f₂) over the principal domain ([`bicoherence`]);
//! 2. tests non-Gaussianity and nonlinearity: NGI > 0.001 and NLI > 0.01;
//! 3. band-passes pv and op around the oscillation frequency (given, or the
//!    dominant spectral peak of e), fits an ellipse to (op, pv)
//!    ([`fit_ellipse`]) and reads its width along op through the centre;
//! 4. concludes [`Verdict::Stiction`] (nonlinear and a well-fitted, open
//!    ellipse), [`Verdict::Nonlinear`] (nonlinear, no elliptical pattern or
//!    no op), [`Verdict::Linear`], or [`Verdict::NotComputable`].
//!
//! As §3.2.1 insists, the ellipse alone is no evidence: a tightly tuned or
//! dead-time loop also draws one, but passes the nonlinearity test as linear.
//! Every choice is in `docs/oscillation.md` ("Nonlinearity and stiction").
//!
//! ```
//! use forensics::diag::nonlinearity::{LoopInput, NonlinearityOptions, Verdict, diagnose_loop};
//! // A linear loop: Gaussian noise on pv (a fixed pseudo-random sequence).
//! let mut s = 7u64;
//! let pv: Vec<f64> = (0..4096)
//!     .map(|_| {
//!         let mut g = 0.0;
//!         for _ in 0..12 {
//!             s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
//!             g += (s >> 11) as f64 / (1u64 << 53) as f64;
//!         }
//!         g - 6.0
//!     })
//!     .collect();
//! let input = LoopInput { pv: &pv, op: None, sp: None, op_range: [0.0, 100.0], frequency: None };
//! let r = diagnose_loop(&input, &NonlinearityOptions::default());
//! assert_eq!(r.verdict, Verdict::Linear);
//! assert!(r.ngi.unwrap() < 0.001);
//! ```

pub(crate) mod bandpass;
mod bicoherence;
mod ellipse;

pub use bicoherence::{Bicoherence, BicoherenceOptions, NgiReference, bicoherence};
pub use ellipse::{Ellipse, FitQuality, fit_ellipse, fit_quality};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Options of [`diagnose_loop`]. Defaults: Choudhury et al. (2004, 2006).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct NonlinearityOptions {
    /// Bicoherence estimator (Eq. 3.2). Default: [`BicoherenceOptions::default`]
    /// (L = 128, 50 % overlap, Hann, ε = 1e-8 × max denominator, K ≥ 16).
    pub bicoherence: BicoherenceOptions,
    /// Significance level α of the critical value in the NGI. Default: 0.05
    /// (Choudhury et al. 2004).
    pub alpha: f64,
    /// Which critical value the NGI subtracts. Default:
    /// [`NgiReference::DomainMean`], χ²_{2M}(α)/(2KM).
    pub ngi_reference: NgiReference,
    /// Decimate e before the bicoherence so that the oscillation has about
    /// this many samples per cycle (≥ 4), keeping at least
    /// `bicoherence.min_samples()` samples; `None`: never decimate.
    /// Default: 16, i.e. the fundamental near bin L/16 = 8 of a 128-sample
    /// segment and its first 7 harmonics below Nyquist. A slow limit cycle
    /// (hundreds of samples per cycle) is otherwise below the first bin of
    /// a segment and its harmonics cannot couple visibly.
    pub samples_per_cycle: Option<f64>,
    /// The error is non-Gaussian when NGI exceeds this. Default: 0.001.
    pub ngi_threshold: f64,
    /// The error is nonlinear when NLI exceeds this (and NGI its own). Default: 0.01.
    pub nli_threshold: f64,
    /// Half-width of the pv–op band-pass relative to the oscillation
    /// frequency f: the band is [(1 − w) f, (1 + w) f]. In (0, 1). Default:
    /// 0.5, i.e. [f/2, 3f/2]: the fundamental, none of the harmonics.
    pub band_half_width: f64,
    /// A point is on the ellipse when its normalised radius is within
    /// ±`fit_band` of 1 ([`FitQuality::within_band`]). Default: 0.25.
    pub fit_band: f64,
    /// Smallest share of the band-passed pv–op points on the ellipse for an
    /// "elliptical pattern". Default: 0.6.
    pub min_fit_quality: f64,
    /// Smallest ratio of the ellipse's width along op (through its centre)
    /// to its full op extent for an "elliptical pattern" rather than a line
    /// (in phase or anti-phase pv and op). Default: 0.1.
    pub min_width_ratio: f64,
}

impl Default for NonlinearityOptions {
    fn default() -> Self {
        NonlinearityOptions {
            bicoherence: BicoherenceOptions::default(),
            alpha: 0.05,
            ngi_reference: NgiReference::DomainMean,
            samples_per_cycle: Some(16.0),
            ngi_threshold: 0.001,
            nli_threshold: 0.01,
            band_half_width: 0.5,
            fit_band: 0.25,
            min_fit_quality: 0.6,
            min_width_ratio: 0.1,
        }
    }
}

impl NonlinearityOptions {
    /// Check every field.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        self.bicoherence.validate()?;
        let open01 = |v: f64| v.is_finite() && v > 0.0 && v < 1.0;
        let bad = |option: &'static str, v: f64, want: &str| Err(Error::BadOption { option, detail: format!("{v} is not {want}") });
        if !open01(self.alpha) {
            return bad("nonlinearity.alpha", self.alpha, "in (0, 1)");
        }
        if let Some(c) = self.samples_per_cycle
            && !(c.is_finite() && c >= 4.0)
        {
            return bad("nonlinearity.samples_per_cycle", c, "a number ≥ 4");
        }
        if !self.ngi_threshold.is_finite() {
            return bad("nonlinearity.ngi_threshold", self.ngi_threshold, "a finite number");
        }
        if !(self.nli_threshold.is_finite() && self.nli_threshold >= 0.0) {
            return bad("nonlinearity.nli_threshold", self.nli_threshold, "a finite number ≥ 0");
        }
        if !open01(self.band_half_width) {
            return bad("nonlinearity.band_half_width", self.band_half_width, "in (0, 1)");
        }
        if !(self.fit_band.is_finite() && self.fit_band > 0.0) {
            return bad("nonlinearity.fit_band", self.fit_band, "a positive number");
        }
        if !(self.min_fit_quality.is_finite() && (0.0..=1.0).contains(&self.min_fit_quality)) {
            return bad("nonlinearity.min_fit_quality", self.min_fit_quality, "in [0, 1]");
        }
        if !(self.min_width_ratio.is_finite() && (0.0..=1.0).contains(&self.min_width_ratio)) {
            return bad("nonlinearity.min_width_ratio", self.min_width_ratio, "in [0, 1]");
        }
        Ok(())
    }
}

/// One loop's signals (one window, equally long, on one time grid).
#[derive(Debug, Clone, Copy)]
pub struct LoopInput<'a> {
    /// Process value.
    pub pv: &'a [f64],
    /// Controller output, if logged (needed for the pv–op ellipse).
    pub op: Option<&'a [f64]>,
    /// Set point, if logged; without it e = −pv.
    pub sp: Option<&'a [f64]>,
    /// The op range [lo, hi] the apparent stiction is a percentage of
    /// (the plant file's tag range; [0, 100] for op in %).
    pub op_range: [f64; 2],
    /// The oscillation frequency in cycles per sample, e.g. from
    /// [`crate::diag::oscillation`]; `None`: the dominant spectral peak of e.
    pub frequency: Option<f64>,
}

/// What the test concludes for a loop.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// Nonlinear, with an open, well-fitted pv–op ellipse: a sticky valve.
    Stiction,
    /// Nonlinear without an elliptical pv–op pattern (or without op).
    Nonlinear,
    /// No significant nonlinearity in the control error.
    Linear,
    /// The test could not be made; [`LoopNonlinearity::reason`] says why.
    NotComputable,
}

/// The findings for one loop. No field is ever NaN or infinite.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopNonlinearity {
    /// Non-Gaussianity index of e.
    pub ngi: Option<f64>,
    /// Non-linearity index of e.
    pub nli: Option<f64>,
    /// NGI > threshold and NLI > threshold.
    pub nonlinear: Option<bool>,
    /// Oscillation frequency used for the decimation and band-pass, cycles
    /// per sample (of the input).
    pub frequency: Option<f64>,
    /// Decimation factor q of e before the bicoherence (1: none); the map's
    /// frequencies are in cycles per decimated sample (divide by q).
    pub decimation: usize,
    /// The ellipse fitted to the band-passed (op, pv).
    pub ellipse: Option<Ellipse>,
    /// How well the band-passed points follow it.
    pub fit: Option<FitQuality>,
    /// Width of the ellipse along op through its centre, in % of the op range.
    pub apparent_stiction_pct: Option<f64>,
    /// The conclusion.
    pub verdict: Verdict,
    /// The conclusion in plain words, with the numbers.
    pub reason: String,
    /// The bic² map (for drawing), not serialised.
    #[serde(skip)]
    pub bicoherence: Option<Bicoherence>,
    /// The band-passed (op, pv) the ellipse was fitted to, not serialised.
    #[serde(skip)]
    pub filtered: Option<(Vec<f64>, Vec<f64>)>,
}

impl LoopNonlinearity {
    /// Nothing could be computed, for `reason`.
    pub fn not_computable(reason: String) -> LoopNonlinearity {
        LoopNonlinearity {
            ngi: None,
            nli: None,
            nonlinear: None,
            frequency: None,
            decimation: 1,
            ellipse: None,
            fit: None,
            apparent_stiction_pct: None,
            verdict: Verdict::NotComputable,
            reason,
            bicoherence: None,
            filtered: None,
        }
    }
}

/// The pv–op part: the band-passed series, the ellipse and its judgement.
struct PvOp {
    filtered: (Vec<f64>, Vec<f64>),
    ellipse: Ellipse,
    fit: FitQuality,
    width_pct: f64,
    elliptical: bool,
    words: String,
}

/// Test one loop for nonlinearity and stiction (module docs). Never fails:
/// what cannot be computed is [`Verdict::NotComputable`] with the reason,
/// or a `None` field.
pub fn diagnose_loop(input: &LoopInput, o: &NonlinearityOptions) -> LoopNonlinearity {
    if let Err(e) = o.validate() {
        return LoopNonlinearity::not_computable(format!("invalid options: {e}"));
    }
    let n = input.pv.len();
    for (name, s) in [("sp", input.sp), ("op", input.op)] {
        if let Some(s) = s
            && s.len() != n
        {
            return LoopNonlinearity::not_computable(format!("{name} has {} samples, pv has {n}", s.len()));
        }
    }
    if let Some(i) = input.pv.iter().position(|v| !v.is_finite()) {
        return LoopNonlinearity::not_computable(format!("pv is not finite at sample {i}: fill or cut the window first"));
    }
    if let Some(sp) = input.sp
        && let Some(i) = sp.iter().position(|v| !v.is_finite())
    {
        return LoopNonlinearity::not_computable(format!("sp is not finite at sample {i}: fill or cut the window first"));
    }
    let min = o.bicoherence.min_samples();
    if n < min {
        return LoopNonlinearity::not_computable(format!(
            "{n} samples are too few: the bicoherence needs at least {} segments of {} ({min} samples)",
            o.bicoherence.min_segments, o.bicoherence.segment_len
        ));
    }
    let e: Vec<f64> = match input.sp {
        Some(sp) => sp.iter().zip(input.pv).map(|(s, p)| s - p).collect(),
        None => input.pv.iter().map(|p| -p).collect(),
    };
    let mut notes = String::new();
    let frequency = match input.frequency {
        Some(f) if f.is_finite() && f > 0.0 && f < 0.5 => Some(f),
        Some(f) => {
            notes.push_str(&format!("; given frequency {f} is not in (0, 0.5) cycles/sample, pv–op not assessed"));
            None
        }
        None => {
            let f = bandpass::dominant_frequency(&e);
            if f.is_none() {
                notes.push_str("; no spectral peak in the control error, pv–op not assessed");
            }
            f
        }
    };
    let q = match (frequency, o.samples_per_cycle) {
        (Some(f), Some(c)) => ((1.0 / (f * c)).floor() as usize).clamp(1, (n / min).max(1)),
        _ => 1,
    };
    let ed: Vec<f64>;
    let e_bic = if q > 1 {
        // Zero-phase anti-alias low-pass at the new Nyquist frequency, then every q-th sample.
        ed = bandpass::band_pass(&e, 0.0, 0.5 / q as f64).into_iter().step_by(q).collect();
        &ed
    } else {
        &e
    };
    let bic = match bicoherence(e_bic, &o.bicoherence) {
        Ok(b) => b,
        Err(Error::EmptySelection { .. }) => return LoopNonlinearity::not_computable("the control error is constant".into()),
        Err(err) => return LoopNonlinearity::not_computable(format!("bicoherence: {err}")),
    };
    let (ngi, nli) = (bic.ngi(o.alpha, o.ngi_reference), bic.nli());
    let nonlinear = ngi > o.ngi_threshold && nli > o.nli_threshold;
    let cmp = |v: f64, t: f64| if v > t { '>' } else { '≤' };
    let mut reason = format!(
        "NGI {ngi:.4} {} {} and NLI {nli:.4} {} {}{}: {}",
        cmp(ngi, o.ngi_threshold),
        o.ngi_threshold,
        cmp(nli, o.nli_threshold),
        o.nli_threshold,
        if q > 1 { format!(" (e decimated by {q}, K = {})", bic.segments) } else { format!(" (K = {})", bic.segments) },
        if nonlinear { "nonlinear" } else { "linear" }
    );
    reason.push_str(&notes);
    let pvop = match (input.op, frequency) {
        (None, _) => {
            reason.push_str("; op not logged: stiction not assessed");
            None
        }
        (Some(_), None) => None,
        (Some(op), Some(f)) => match pv_op(input.pv, op, input.op_range, f, o) {
            Ok(p) => {
                reason.push_str("; ");
                reason.push_str(&p.words);
                Some(p)
            }
            Err(why) => {
                reason.push_str(&format!("; pv–op not assessed: {why}"));
                None
            }
        },
    };
    let verdict = match (&pvop, nonlinear) {
        (_, false) => Verdict::Linear,
        (Some(p), true) if p.elliptical => Verdict::Stiction,
        _ => Verdict::Nonlinear,
    };
    if nonlinear {
        reason.push_str(match verdict {
            Verdict::Stiction => ": stiction",
            _ if pvop.is_some() => ": nonlinearity other than stiction",
            _ => "",
        });
    }
    let (ellipse, fit, width, filtered) = match pvop {
        Some(p) => (Some(p.ellipse), Some(p.fit), Some(p.width_pct), Some(p.filtered)),
        None => (None, None, None, None),
    };
    LoopNonlinearity {
        ngi: Some(ngi),
        nli: Some(nli),
        nonlinear: Some(nonlinear),
        frequency,
        decimation: q,
        ellipse,
        fit,
        apparent_stiction_pct: width,
        verdict,
        reason,
        bicoherence: Some(bic),
        filtered,
    }
}

/// Band-pass pv and op around f, fit the ellipse, judge it.
fn pv_op(pv: &[f64], op: &[f64], op_range: [f64; 2], f: f64, o: &NonlinearityOptions) -> std::result::Result<PvOp, String> {
    if let Some(i) = op.iter().position(|v| !v.is_finite()) {
        return Err(format!("op is not finite at sample {i}"));
    }
    let span = op_range[1] - op_range[0];
    if !(span.is_finite() && span > 0.0) {
        return Err(format!("op range [{}, {}] is empty", op_range[0], op_range[1]));
    }
    let w = o.band_half_width;
    let (lo, hi) = ((1.0 - w) * f, (1.0 + w) * f);
    // Drop a period at each end (the ideal filter rings there).
    let trim = (1.0 / f).ceil() as usize;
    let n = pv.len();
    if n < 2 * trim + 6 * (trim.max(1)) {
        return Err(format!("{n} samples hold fewer than 8 periods of {:.0} samples", 1.0 / f));
    }
    let fop = bandpass::band_pass(op, lo, hi)[trim..n - trim].to_vec();
    let fpv = bandpass::band_pass(pv, lo, hi)[trim..n - trim].to_vec();
    let ellipse = fit_ellipse(&fop, &fpv).map_err(|e| e.to_string())?;
    let fit = fit_quality(&ellipse, &fop, &fpv, o.fit_band);
    let width = ellipse.width_x();
    let width_pct = 100.0 * width / span;
    let ratio = width / ellipse.extent_x();
    if !(width_pct.is_finite() && ratio.is_finite()) {
        return Err("the fitted ellipse is degenerate".into());
    }
    let elliptical = fit.within_band >= o.min_fit_quality && ratio >= o.min_width_ratio;
    let words = format!(
        "pv–op ellipse at {f:.4} cycles/sample {width_pct:.2} % of op range wide ({:.0} % of its op extent), {:.0} % of points within ±{:.0} %{}",
        100.0 * ratio,
        100.0 * fit.within_band,
        100.0 * o.fit_band,
        if elliptical { "" } else { ": no elliptical pattern" }
    );
    Ok(PvOp { filtered: (fop, fpv), ellipse, fit, width_pct, elliptical, words })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn options_round_trip_and_validate() {
        let text = "alpha = 0.01\n[bicoherence]\nsegment_len = 256\noverlap = 128\n";
        let o: NonlinearityOptions = toml::from_str(text).unwrap();
        assert_eq!(o.bicoherence.segment_len, 256);
        assert_eq!(o.bicoherence.window, crate::dsp::Window::Hann);
        assert_eq!(o.ngi_threshold, 0.001);
        let back: NonlinearityOptions = toml::from_str(&toml::to_string(&o).unwrap()).unwrap();
        assert_eq!(back, o);
        assert!(toml::from_str::<NonlinearityOptions>("alpah = 0.1").is_err());
        assert!(NonlinearityOptions { alpha: 0.0, ..NonlinearityOptions::default() }.validate().is_err());
        assert!(NonlinearityOptions { band_half_width: 1.0, ..NonlinearityOptions::default() }.validate().is_err());
        NonlinearityOptions::default().validate().unwrap();
    }

    #[test]
    fn not_computable_cases_say_why() {
        let o = NonlinearityOptions::default();
        let pv = vec![1.0; 2000];
        let base = LoopInput { pv: &pv, op: None, sp: None, op_range: [0.0, 100.0], frequency: None };
        let r = diagnose_loop(&base, &o);
        assert_eq!(r.verdict, Verdict::NotComputable);
        assert!(r.reason.contains("constant"), "{}", r.reason);
        let short = vec![0.5; 500];
        let r = diagnose_loop(&LoopInput { pv: &short, ..base }, &o);
        assert!(r.reason.contains("too few") && r.reason.contains("1088"), "{}", r.reason);
        let mut bad: Vec<f64> = (0..2000).map(|t| (t as f64 * 0.1).sin()).collect();
        bad[7] = f64::NAN;
        let r = diagnose_loop(&LoopInput { pv: &bad, ..base }, &o);
        assert!(r.reason.contains("sample 7"), "{}", r.reason);
        let sp = vec![1.0; 3];
        let r = diagnose_loop(&LoopInput { sp: Some(&sp), ..base }, &o);
        assert!(r.reason.contains("sp has 3 samples"), "{}", r.reason);
        let json = serde_json::to_value(&r).unwrap();
        assert_eq!(json["verdict"], "not_computable");
        assert!(json.get("bicoherence").is_none() && json.get("filtered").is_none());
    }

    #[test]
    fn sinusoidal_pv_op_is_an_ellipse_of_the_known_width() {
        // op = 50 + A cos ωt, pv = 10 + B cos(ωt − φ): width along op 2A|sin φ|.
        use std::f64::consts::PI;
        let (n, f, a, phi) = (6000, 1.0 / 200.0, 4.0, 0.7);
        let op: Vec<f64> = (0..n).map(|t| 50.0 + a * (2.0 * PI * f * t as f64).cos()).collect();
        let pv: Vec<f64> = (0..n).map(|t| 10.0 + 0.3 * (2.0 * PI * f * t as f64 - phi).cos() + 0.01 * (t as f64 * 1.3).sin()).collect();
        let r = diagnose_loop(
            &LoopInput { pv: &pv, op: Some(&op), sp: None, op_range: [0.0, 200.0], frequency: None },
            &NonlinearityOptions::default(),
        );
        let w = r.apparent_stiction_pct.unwrap();
        let want = 100.0 * 2.0 * a * phi.sin() / 200.0;
        assert!((w - want).abs() < 0.02 * want, "{w} vs {want}: {}", r.reason);
        assert!((r.frequency.unwrap() - f).abs() < 0.05 * f);
        assert!(r.fit.unwrap().within_band > 0.95);
        // A pure sinusoid is linear.
        assert_eq!(r.verdict, Verdict::Linear, "{}", r.reason);
    }
}
