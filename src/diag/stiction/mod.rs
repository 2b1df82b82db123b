//! Valve stiction and loop nonlinearity of one loop from historian data:
//! several methods from the stiction literature (Choudhury, Shah &
//! Thornhill 2008; Jelali & Huang 2010), each with its statistic, verdict
//! and the reason it could not run, and one combined verdict (likely,
//! possible, unlikely, cannot tell) with its probability, S and J where the
//! data allow, and the reasoning in words.
//!
//! For records of 200 samples and more, with or without a sustained
//! oscillation, with set-point moves, mode changes, op saturation and
//! quantised or compressed pv ([`assess`]):
//!
//! 1. [`prepare`]: only auto-mode, valid, unsaturated stretches whose pv is
//!    not held constant longer than its own repeat rate allows;
//! 2. the loop's kind (plant file, else the ISA letters of its name) and
//!    whether the process integrates (plant file, else the better of the two
//!    linear fits, said so);
//! 3. the methods: [`Method::Bicoherence`] (thesis §3.2.1 with null
//!    critical values for the record's K and M, [`hos`]),
//!    [`Method::Hammerstein`] ([`hammerstein`]), [`Method::StuckSegments`]
//!    for fast loops ([`stuck`]), and for regularly oscillating loops
//!    [`Method::HorchCcf`] (self-regulating), [`Method::HorchIntegrating`]
//!    and [`Method::CurveFit`] ([`shape`]);
//! 4. `combine`: graded votes, likelihood ratios calibrated on the
//!    simulated benchmark ([`crate::sim::stiction_bench`]).
//!
//! Every threshold and how it was calibrated: `docs/stiction.md`.
//!
//! ```
//! use forensics::diag::stiction::{StictionInput, StictionOptions, assess};
//! use forensics::sim::stiction_bench::{Case, simulate};
//! let case = Case::example_sticky_flow(1);
//! let data = simulate(&case);
//! let a = assess(&data.input(), &StictionOptions::default());
//! assert!(a.verdict.flags_stiction(), "{:?}", a.reasoning);
//! ```

mod arx;
mod combine;
pub mod hammerstein;
pub mod hos;
mod linear;
pub mod prepare;
mod series;
pub mod shape;
pub mod shared;
pub mod stuck;

pub use combine::{LIKELY, LN_LR, Level, Likelihood, Method, POSSIBLE, SHRINK, UNLIKELY};
pub use hammerstein::FittedSeries;
pub use prepare::{Excluded, Exclusion, OpScale, PvQuality, ScaleSource};
pub use series::{HeldTag, LoopSeries};
pub use shape::Oscillation;
pub use shared::{SharedCycle, shared_cycles};

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};
use linear::Family;

pub use crate::plant::LoopKind;

impl LoopKind {
    /// The kind an ISA-5.1 tag implies: the letters before the controller
    /// letter C of the first letter group (`FIC-101`, `2411FIC20102`, `LC2`,
    /// `PDIC`, `TC`, `AIC`), or `None` when the name has no such group.
    pub fn from_name(name: &str) -> Option<LoopKind> {
        let bytes: Vec<char> = name.chars().collect();
        let mut i = 0;
        while i < bytes.len() {
            if bytes[i].is_ascii_alphabetic() {
                let start = i;
                while i < bytes.len() && bytes[i].is_ascii_alphabetic() {
                    i += 1;
                }
                let group: String = bytes[start..i].iter().collect::<String>().to_ascii_uppercase();
                if group.len() >= 2 && group.ends_with('C') {
                    return Some(match group.as_bytes()[0] {
                        b'F' => LoopKind::Flow,
                        b'L' => LoopKind::Level,
                        b'P' => LoopKind::Pressure,
                        b'T' => LoopKind::Temperature,
                        b'A' | b'Q' => LoopKind::Composition,
                        _ => LoopKind::Other,
                    });
                }
            } else {
                i += 1;
            }
        }
        None
    }
}

/// Where a loop property came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Source {
    /// The plant file says so.
    PlantFile,
    /// The loop's name (ISA letters).
    Name,
    /// Inferred from the data.
    Data,
    /// Not known.
    Unknown,
}

/// One loop's record, on one time grid. Invalid samples are NaN.
#[derive(Debug, Clone, Copy)]
pub struct StictionInput<'a> {
    /// Loop name (its ISA letters give the kind when `kind` is `None`).
    pub name: &'a str,
    /// Process value.
    pub pv: &'a [f64],
    /// Controller output.
    pub op: &'a [f64],
    /// Set point, if logged.
    pub sp: Option<&'a [f64]>,
    /// Per sample: the controller is in auto or cascade (from the mode
    /// tag); `None` without a mode tag (every sample counts as auto).
    pub auto: Option<&'a [bool]>,
    /// op's range [lo, hi] (the plant file's tag range); `None`: from
    /// `op_unit`, else from the data (see [`OpScale`]).
    pub op_range: Option<[f64; 2]>,
    /// op's unit (the plant file's tag unit): `%` or `mA` give the range
    /// when `op_range` is `None`; another unit means op is not a valve's
    /// travel (S and J in op's units).
    pub op_unit: Option<&'a str>,
    /// The loop's tags held on the grid as stored on change (for the words
    /// and the report; the series already hold the filled values).
    pub held: &'a [HeldTag],
    /// Grid period, seconds (for the words only).
    pub period_s: f64,
    /// The plant file's `kind`.
    pub kind: Option<LoopKind>,
    /// The plant file's `integrating`.
    pub integrating: Option<bool>,
}

/// Options of [`assess`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct StictionOptions {
    /// Significance level of the bicoherence test's critical values. Default: 0.05.
    pub alpha: f64,
    /// Records longer than this are block-averaged for the Hammerstein fit
    /// (its cost grows with the samples). Default: 2 500.
    pub max_fit_samples: usize,
}

impl Default for StictionOptions {
    fn default() -> Self {
        StictionOptions { alpha: 0.05, max_fit_samples: 2500 }
    }
}

impl StictionOptions {
    /// Check the options.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        if !(self.alpha > 0.0 && self.alpha < 0.5) {
            return Err(Error::BadOption { option: "stiction.alpha", detail: format!("{} is not in (0, 0.5)", self.alpha) });
        }
        if self.max_fit_samples < 200 {
            return Err(Error::BadOption { option: "stiction.max_fit_samples", detail: format!("{} < 200", self.max_fit_samples) });
        }
        Ok(())
    }
}

/// A method's verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum MethodVerdict {
    /// Evidence of stiction.
    Stiction,
    /// Evidence against.
    NoStiction,
    /// Ran, cannot decide.
    Inconclusive,
    /// Its assumptions fail (the reason says which).
    NotApplicable,
}

impl MethodVerdict {
    /// Words for tables.
    pub fn words(self) -> &'static str {
        match self {
            MethodVerdict::Stiction => "stiction",
            MethodVerdict::NoStiction => "no stiction",
            MethodVerdict::Inconclusive => "inconclusive",
            MethodVerdict::NotApplicable => "not applicable",
        }
    }
}

/// One method's finding.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodReport {
    /// Which method.
    pub method: Method,
    /// Its verdict.
    pub verdict: MethodVerdict,
    /// Graded evidence (absent when not applicable).
    pub level: Option<Level>,
    /// The statistic the verdict reads, and its name.
    pub statistic: Option<f64>,
    /// Name of the statistic.
    pub statistic_name: &'static str,
    /// The statistic's thresholds: [no stiction at or below, stiction at or above].
    pub thresholds: Option<[f64; 2]>,
    /// P(its verdict is right) on the benchmark, from its likelihood ratio.
    pub confidence: Option<f64>,
    /// Weight (ln LR) it contributed to the combined verdict.
    pub weight: f64,
    /// Other numbers of the method, by name.
    pub values: std::collections::BTreeMap<String, f64>,
    /// In words, with the numbers.
    pub reason: String,
}

/// An estimate with its interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// Best value.
    pub value: f64,
    /// Lower bound (95 % profile likelihood).
    pub low: f64,
    /// Upper bound.
    pub high: f64,
}

/// A stretch of samples [start, end).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Stretch {
    /// First sample.
    pub start: usize,
    /// One past the last.
    pub end: usize,
}

/// The assessment of one loop (`stiction --json`, the loops of
/// `oscillation --json`; field names are stable). No number is NaN.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StictionAssessment {
    /// The combined verdict.
    pub verdict: Likelihood,
    /// P(stiction | the evidence), calibrated on the benchmark.
    pub probability: f64,
    /// P(the verdict's direction is right): `probability` for likely and
    /// possible, 1 − it for unlikely, the larger of the two for cannot tell.
    pub confidence: f64,
    /// S (deadband + stickband), % of valve travel (op units when op is
    /// not within its range), from the Hammerstein fit, when stiction is
    /// likely or possible.
    pub s_pct: Option<Estimate>,
    /// J (slip jump), same units.
    pub j_pct: Option<Estimate>,
    /// Whether S and J are in % of the op range (else op units).
    pub percent_of_travel: bool,
    /// The range S and J are a percentage of, and where it came from.
    pub op_scale: OpScale,
    /// The loop's tags held on the grid as stored on change.
    pub held_tags: Vec<HeldTag>,
    /// A nonlinearity other than stiction was found (bicoherence nonlinear,
    /// stiction unlikely or cannot tell).
    pub other_nonlinearity: bool,
    /// The loop kind used, and where it came from.
    pub kind: Option<LoopKind>,
    /// Source of `kind`.
    pub kind_source: Source,
    /// Whether the process integrates, and where that came from.
    pub integrating: bool,
    /// Source of `integrating`.
    pub integrating_source: Source,
    /// Samples in the record.
    pub samples: usize,
    /// Samples in the stretches used.
    pub samples_used: usize,
    /// The stretches the methods used.
    pub stretches: Vec<Stretch>,
    /// What was left out and why.
    pub excluded: Vec<Excluded>,
    /// pv's resolution and repeats.
    pub pv_quality: PvQuality,
    /// Samples where pv was a single-sample spike (out and back by more
    /// than 8 typical increments), replaced by its neighbours' mean before
    /// any method ran.
    pub pv_spikes: Vec<usize>,
    /// Share of samples with a set-point move.
    pub sp_move_share: f64,
    /// The regular oscillation of the longest stretch, if any (periods in
    /// samples of the record).
    pub oscillation: Option<Oscillation>,
    /// Every method, applicable or not.
    pub methods: Vec<MethodReport>,
    /// The one method a *possible* rests on when no second one reads
    /// stiction (the bicoherence only confirms, so it does not count): a
    /// lead to test, not a finding. `None` otherwise.
    pub only_method: Option<Method>,
    /// The reasoning, one sentence per step.
    pub reasoning: Vec<String>,
    /// The fitted stiction model's series (for drawing), not serialised.
    #[serde(skip)]
    pub series: Option<FittedSeries>,
    /// The bicoherence map of the HOS test (for drawing), not serialised.
    #[serde(skip)]
    pub bicoherence: Option<crate::diag::nonlinearity::Bicoherence>,
}

impl StictionAssessment {
    /// A method's report.
    pub fn method(&self, m: Method) -> Option<&MethodReport> {
        self.methods.iter().find(|r| r.method == m)
    }

    /// Methods that ran (not "not applicable").
    pub fn judged_by(&self) -> Vec<Method> {
        self.methods.iter().filter(|r| r.verdict != MethodVerdict::NotApplicable).map(|r| r.method).collect()
    }

    /// The verdict in words with its probability, and the one method it
    /// rests on when no second confirms it: `stiction possible (P = 0.66,
    /// on one method alone: Hammerstein fit)`.
    pub fn verdict_words(&self) -> String {
        let alone = self.only_method.map_or_else(String::new, |m| format!(", on one method alone: {}", m.label()));
        format!("{} (P = {:.2}{alone})", self.verdict.words(), self.probability)
    }
}

/// The one method a "possible" rests on, when no second one reads
/// stiction (the bicoherence only confirms, so it does not count).
fn single_method(verdict: Likelihood, methods: &[MethodReport]) -> Option<Method> {
    let yes: Vec<Method> =
        methods.iter().filter(|m| m.verdict == MethodVerdict::Stiction && m.method != Method::Bicoherence).map(|m| m.method).collect();
    (verdict == Likelihood::Possible && yes.len() == 1).then(|| yes[0])
}

/// Thresholds of each method's statistic: (strong no, no, yes, strong yes);
/// a statistic at or below "no" votes no, at or above "yes" votes yes.
/// Calibrated on the benchmark (docs/stiction.md).
pub(crate) mod thresholds {
    /// Hammerstein likelihood ratio: below NO (with a linear model that
    /// explains pv) no; above YES yes. YES was 20 until the coarse grid
    /// tried three first break-aways (the larger grid's maximum inflates
    /// LR; 22 to 24 were best then), 22 until valve models were compared
    /// at their own delay where op's short lags are its sensor path: on
    /// the calibration half 12, 14, 16, 19, 22 and 25 then give 0.850,
    /// 0.857, 0.857, 0.843, 0.827 and 0.817 (docs/stiction.md).
    pub const HAMMERSTEIN_LR: [f64; 4] = [1.0, 4.0, 16.0, 60.0];
    /// The linear model explains at least this share of pv's variance for a "no".
    pub const HAMMERSTEIN_R2_NO: f64 = 0.3;
    /// ... and this for a "strong no".
    pub const HAMMERSTEIN_R2_STRONG_NO: f64 = 0.7;
    /// J/S below this is a deadband (backlash), not stick-slip.
    pub const HAMMERSTEIN_DEADBAND_RATIO: f64 = 0.1;
    /// The smallest band (% of valve travel) read as stiction rather than a
    /// free valve's resolution: the benchmark's smallest stiction band
    /// (docs/stiction.md).
    pub const MIN_BAND_PCT: f64 = 0.5;
    /// S (% of travel) that the fit must be able to reach for its "yes" to
    /// count: a 95 % interval wholly below it is no stiction.
    pub const HAMMERSTEIN_S_MIN_PCT: f64 = MIN_BAND_PCT;
    /// Horch oddness |θ|/(π/2).
    pub const HORCH: [f64; 4] = [0.2, 0.35, 0.6, 0.8];
    /// Kurtosis of the second difference (integrating loops).
    pub const HORCH_INT: [f64; 4] = [1.8, 2.2, 4.0, 6.0];
    /// He et al.'s SI.
    pub const CURVE_FIT: [f64; 4] = [0.3, 0.4, 0.6, 0.75];
    /// Stuck segments: consistent events for yes / strong yes.
    pub const STUCK_EVENTS: [usize; 2] = [2, 4];
    /// ... with at least this share of consistent events.
    pub const STUCK_SHARE: f64 = 0.75;
    /// Time constant + delay (samples) up to which a self-regulating loop is fast.
    pub const FAST_SAMPLES: f64 = 4.0;
    /// Regular oscillation: regularity, samples per cycle, cycles.
    pub const OSC_REGULARITY: f64 = 1.0;
    pub const OSC_MIN_PERIOD: f64 = 8.0;
    pub const OSC_MIN_CYCLES: f64 = 4.0;
    /// Fewest samples a record needs.
    pub const MIN_SAMPLES: usize = 200;
}

/// Grade a statistic on [strong no, no, yes, strong yes].
fn grade(x: f64, t: [f64; 4]) -> Level {
    if x <= t[0] {
        Level::StrongNo
    } else if x <= t[1] {
        Level::No
    } else if x >= t[3] {
        Level::StrongYes
    } else if x >= t[2] {
        Level::Yes
    } else {
        Level::Inconclusive
    }
}

fn verdict_of(l: Level) -> MethodVerdict {
    match l {
        Level::StrongNo | Level::No => MethodVerdict::NoStiction,
        Level::Inconclusive => MethodVerdict::Inconclusive,
        Level::Yes | Level::StrongYes => MethodVerdict::Stiction,
    }
}

fn not_applicable(method: Method, statistic_name: &'static str, reason: String) -> MethodReport {
    MethodReport {
        method,
        verdict: MethodVerdict::NotApplicable,
        level: None,
        statistic: None,
        statistic_name,
        thresholds: None,
        confidence: None,
        weight: 0.0,
        values: Default::default(),
        reason,
    }
}

fn graded(
    method: Method,
    level: Level,
    statistic: f64,
    statistic_name: &'static str,
    thresholds: [f64; 2],
    values: Vec<(String, f64)>,
    reason: String,
) -> MethodReport {
    MethodReport {
        method,
        verdict: verdict_of(level),
        level: Some(level),
        statistic: Some(finite(statistic)),
        statistic_name,
        thresholds: Some(thresholds),
        confidence: None,
        weight: 0.0,
        values: values.into_iter().map(|(k, v)| (k, finite(v))).collect(),
        reason,
    }
}

fn finite(v: f64) -> f64 {
    if v.is_finite() {
        v
    } else if v > 0.0 {
        f64::MAX
    } else if v < 0.0 {
        f64::MIN
    } else {
        0.0
    }
}

/// Assess one loop (module docs). Never fails on data: what a method cannot
/// do is its "not applicable" with the reason.
///
/// # Panics
/// If op, sp or auto are not as long as pv (a caller bug).
#[track_caller]
pub fn assess(input: &StictionInput, o: &StictionOptions) -> StictionAssessment {
    let n = input.pv.len();
    assert_eq!(input.op.len(), n, "op and pv lengths differ");
    assert!(input.sp.is_none_or(|s| s.len() == n), "sp and pv lengths differ");
    assert!(input.auto.is_none_or(|s| s.len() == n), "auto and pv lengths differ");
    let o = if o.validate().is_ok() { o.clone() } else { StictionOptions::default() };
    let p = prepare::prepare(input.pv, input.op, input.sp, input.auto, input.op_range, input.op_unit);
    let used: usize = p.stretches.iter().map(|r| r.len()).sum();
    let mut reasoning = Vec::new();
    reasoning.push(words_stretches(n, used, &p, input.period_s, input.auto.is_some(), input.held));
    let (kind, kind_source) = match (input.kind, LoopKind::from_name(input.name)) {
        (Some(k), _) => (Some(k), Source::PlantFile),
        (None, Some(k)) => (Some(k), Source::Name),
        (None, None) => (None, Source::Unknown),
    };
    let mut methods: Vec<MethodReport> = Vec::new();
    let longest = p.stretches.iter().max_by_key(|r| r.len()).cloned();
    // The linear fits decide the family when the plant file does not.
    let u_centre = centre(&p.u, &p.stretches);
    let uc: Vec<f64> = p.u.iter().map(|v| v - u_centre + 50.0).collect();
    let travel = robust_travel(&uc, &p.stretches);
    let enough = used >= thresholds::MIN_SAMPLES.min(n.max(1)) && !p.stretches.is_empty();
    let pv_varies = p.stretches.iter().any(|r| {
        let s = &p.y[r.clone()];
        s.iter().any(|v| *v != s[0])
    });
    // Oscillation of the longest stretch (op, else e).
    let oscillation = longest.as_ref().and_then(|r| {
        let on = |x: &[f64]| shape::oscillation(x, thresholds::OSC_REGULARITY, thresholds::OSC_MIN_PERIOD, thresholds::OSC_MIN_CYCLES);
        let eo = if p.e[r.clone()].iter().all(|v| v.is_finite()) { on(&p.e[r.clone()]) } else { None };
        match (on(&p.u[r.clone()]), eo) {
            (Some(a), Some(b)) => Some(if a.regularity >= b.regularity { a } else { b }),
            (a, b) => a.or(b),
        }
    });
    let (integrating, integrating_source, fit) = if enough && pv_varies && travel > 0.0 {
        let s_max = (0.9 * travel).min(if p.percent() { 20.0 } else { f64::INFINITY });
        let s_min = (s_max / 200.0).max(0.02 * s_max.min(1.0));
        let fam_given = input.integrating.map(|i| if i { Family::Integrating } else { Family::SelfRegulating });
        let family = fam_given.unwrap_or_else(|| infer_family(&uc, &p, kind));
        let problem = hammerstein::Problem {
            u: &uc,
            y: &p.y,
            sp: input.sp,
            stretches: &p.stretches,
            family,
            s_max,
            s_min,
            max_samples: o.max_fit_samples,
            period: oscillation.map(|x| x.period),
        };
        let fit = hammerstein::fit(&problem);
        let source = if fam_given.is_some() { Source::PlantFile } else { Source::Data };
        (family == Family::Integrating, source, fit)
    } else {
        (
            input.integrating.unwrap_or(kind == Some(LoopKind::Level)),
            if input.integrating.is_some() { Source::PlantFile } else { Source::Unknown },
            None,
        )
    };
    reasoning.push(words_kind(kind, kind_source, integrating, integrating_source, fit.as_ref().map(|f| &f.0)));
    // 1. Bicoherence.
    let mut bic_map = None;
    methods.push(match &longest {
        None => not_applicable(Method::Bicoherence, "NGI*", "no usable stretch".into()),
        Some(r) => {
            let e = &p.e[r.clone()];
            if e.iter().any(|v| !v.is_finite()) {
                not_applicable(Method::Bicoherence, "NGI*", "the set point is missing in the longest stretch".into())
            } else {
                match hos::test(e, oscillation.map(|x| x.period), o.alpha) {
                    Err(why) => not_applicable(Method::Bicoherence, "NGI*", why),
                    Ok(t) => {
                        let level = if t.nonlinear {
                            if t.low_power { Level::Yes } else { Level::StrongYes }
                        } else if t.ngi <= 0.0 {
                            Level::No
                        } else {
                            Level::Inconclusive
                        };
                        let reason = format!(
                            "mean bic² {:.4} against its null critical value {:.4} (NGI* {:+.4}), NLI {:.3} against {:.3} (NLI* {:+.3}), spread {:.1} (nonlinear above {}), K = {} segments of {}{}{}: {}",
                            t.mean_bic2,
                            t.mean_critical,
                            t.ngi,
                            t.nli_raw,
                            t.nli_critical,
                            t.nli,
                            t.spread,
                            hos::SPREAD_CRIT,
                            t.segments,
                            t.segment_len,
                            if t.decimation > 1 { format!(" after decimation by {}", t.decimation) } else { String::new() },
                            if t.low_power { " (low power: fewer than 16 segments)" } else { "" },
                            if t.nonlinear { "the control error is nonlinear" } else if t.ngi <= 0.0 { "the control error is Gaussian (linear)" } else { "non-Gaussian but no nonlinear coupling" }
                        );
                        let values = vec![
                            ("segments".into(), t.segments as f64),
                            ("segment_len".into(), t.segment_len as f64),
                            ("mean_bic2".into(), t.mean_bic2),
                            ("mean_critical".into(), t.mean_critical),
                            ("nli".into(), t.nli_raw),
                            ("nli_critical".into(), t.nli_critical),
                            ("nli_margin".into(), t.nli),
                            ("spread".into(), t.spread),
                        ];
                        bic_map = t.map.clone();
                        graded(Method::Bicoherence, level, t.ngi, "NGI*", [0.0, 0.0], values, reason)
                    }
                }
            }
        }
    });
    // 2. Hammerstein.
    methods.push(match &fit {
        None => not_applicable(
            Method::Hammerstein,
            "LR",
            if !enough {
                format!("{used} usable samples are too few (at least {} needed)", thresholds::MIN_SAMPLES)
            } else if !pv_varies {
                "pv does not change in the usable stretches (a frozen transmitter or a valve that never moved)".into()
            } else {
                "op does not move".into()
            },
        ),
        Some((f, _)) => hammerstein_report(f, p.percent()),
    });
    // 3. Stuck segments (fast self-regulating loops).
    methods.push(stuck_report(&p, fit.as_ref().map(|f| &f.0), kind, integrating, travel, pv_varies, enough, flat_pv(input)));
    // 4–6. Shape methods on the longest stretch, when it oscillates.
    let delay = fit.as_ref().map_or(0.0, |f| f.0.linear.0.delay as f64 * f.0.decimation as f64);
    methods.extend(shape_reports(&p, longest.as_ref(), oscillation, integrating, delay));
    // Data-quality downgrade: with a coarse pv, flats and straight pieces may
    // be the historian's.
    if p.pv.coarse {
        for m in methods.iter_mut().filter(|m| matches!(m.method, Method::StuckSegments | Method::CurveFit | Method::HorchIntegrating)) {
            if m.level.is_some_and(|l| l >= Level::Yes) {
                m.level = Some(Level::Inconclusive);
                m.verdict = MethodVerdict::Inconclusive;
                m.reason.push_str(&format!(
                    "; counted as inconclusive: pv repeats in {:.0} % of samples (quantised or compressed), so flat or straight stretches may be the historian's",
                    100.0 * p.pv.repeat_share
                ));
            }
        }
    }
    let votes: Vec<(Method, Level)> = methods.iter().filter_map(|m| m.level.map(|l| (m.method, l))).collect();
    let c = combine::combine(&votes);
    for m in &mut methods {
        if let Some(&(_, w)) = c.weights.iter().find(|w| w.0 == m.method) {
            m.weight = w;
            m.confidence = m.level.map(|l| {
                let lr = LN_LR[m.method.index()][l.index()];
                if l == Level::Inconclusive { 0.5 } else { 1.0 / (1.0 + (-lr.abs()).exp()) }
            });
        }
    }
    let flagged = c.verdict.flags_stiction();
    let hos_nonlinear = methods.iter().any(|m| m.method == Method::Bicoherence && m.level.is_some_and(|l| l >= Level::Yes));
    let (s_pct, j_pct) = match (&fit, flagged) {
        (Some((f, _)), true) => (
            Some(Estimate { value: f.s, low: f.s_interval[0], high: f.s_interval[1] }),
            Some(Estimate { value: f.j, low: f.j_interval[0], high: f.j_interval[1] }),
        ),
        _ => (None, None),
    };
    let only_method = single_method(c.verdict, &methods);
    reasoning.push(words_verdict(&c, &methods, only_method, s_pct, j_pct, p.percent()));
    let confidence = match c.verdict {
        Likelihood::Likely | Likelihood::Possible => c.probability,
        Likelihood::Unlikely => 1.0 - c.probability,
        Likelihood::CannotTell => c.probability.max(1.0 - c.probability),
    };
    StictionAssessment {
        verdict: c.verdict,
        probability: c.probability,
        confidence,
        s_pct,
        j_pct,
        percent_of_travel: p.percent(),
        op_scale: p.scale,
        held_tags: input.held.to_vec(),
        other_nonlinearity: hos_nonlinear && !flagged,
        kind,
        kind_source,
        integrating,
        integrating_source,
        samples: n,
        samples_used: used,
        stretches: p.stretches.iter().map(|r| Stretch { start: r.start, end: r.end }).collect(),
        excluded: p.excluded.clone(),
        pv_quality: p.pv,
        pv_spikes: p.spikes.clone(),
        sp_move_share: p.sp_move_share,
        oscillation,
        only_method,
        methods,
        reasoning,
        series: fit.map(|f| {
            let mut s = f.1;
            for v in &mut s.valve {
                *v += u_centre - 50.0;
            }
            s
        }),
        bicoherence: bic_map,
    }
}

/// The median of u over the stretches (the stiction model runs on u shifted
/// to 50 so that its 0–100 % clamp never bites).
fn centre(u: &[f64], stretches: &[std::ops::Range<usize>]) -> f64 {
    let mut v: Vec<f64> = stretches.iter().flat_map(|r| u[r.clone()].iter().copied()).collect();
    if v.is_empty() {
        return 50.0;
    }
    let mid = v.len() / 2;
    v.select_nth_unstable_by(mid, f64::total_cmp);
    v[mid]
}

/// op's travel over the stretches: its 1–99 % quantile range.
fn robust_travel(u: &[f64], stretches: &[std::ops::Range<usize>]) -> f64 {
    let mut v: Vec<f64> = stretches.iter().flat_map(|r| u[r.clone()].iter().copied()).collect();
    if v.len() < 2 {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    q(0.99) - q(0.01)
}

/// Self-regulating or integrating, from the better linear fit. A
/// self-regulating model with a long time constant imitates an integrator
/// over a finite record, so the integrator wins ties when the
/// self-regulating fit needs a time constant of 40 samples or more; a level
/// loop is taken as integrating unless the data clearly say otherwise.
fn infer_family(u: &[f64], p: &prepare::Prepared, kind: Option<LoopKind>) -> Family {
    let stretches: Vec<_> = p.stretches.iter().filter(|r| r.len() >= 16).cloned().collect();
    if stretches.is_empty() {
        return Family::SelfRegulating;
    }
    let design = linear::Design::new(&p.y, &stretches);
    let shortest = stretches.iter().map(|r| r.len()).min().unwrap_or(0) as f64;
    let (sr_dyn, sr) = linear::best(&design, u, Family::SelfRegulating, shortest / 4.0, (shortest / 8.0) as usize);
    let int = linear::best(&design, u, Family::Integrating, shortest / 4.0, (shortest / 8.0) as usize).1.rss;
    let sr = sr.rss;
    let integrating =
        if kind == Some(LoopKind::Level) { !(sr < 0.8 * int) } else { int < 0.9 * sr || (int < 1.1 * sr && sr_dyn.tau >= 40.0) };
    if integrating { Family::Integrating } else { Family::SelfRegulating }
}

fn hammerstein_report(f: &hammerstein::Fit, percent: bool) -> MethodReport {
    use thresholds::*;
    let unit = if percent { "%" } else { " (op units)" };
    let jr = if f.s > 0.0 { f.j / f.s } else { 0.0 };
    let at_floor = f.s_interval[0] <= f.s_floor * 1.0001;
    let mut level = grade(f.lr, HAMMERSTEIN_LR);
    let mut note = String::new();
    if level <= Level::No {
        if f.r2_linear >= HAMMERSTEIN_R2_STRONG_NO && level == Level::StrongNo {
            // keep
        } else if f.r2_linear >= HAMMERSTEIN_R2_NO {
            level = Level::No;
        } else {
            level = Level::Inconclusive;
            note = format!("; op explains only {:.0} % of pv's variance, too little to rule stiction out", 100.0 * f.r2_linear);
        }
        // No valve of the grid beats op itself: said with the one reason a
        // sticky valve can look so (docs/stiction.md, Limits).
        if f.s == 0.0 && level != Level::Inconclusive {
            note = "; no valve model driven by the logged op predicts pv better than op itself (a controller that runs faster than the historian logs decides its valve's break-aways between the samples, where this fit cannot see them)".into();
        }
    }
    if level >= Level::Yes && at_floor {
        level = Level::Inconclusive;
        note = "; the S interval reaches the grid's smallest value".into();
    }
    // A significant but tiny band: the fit found structure, not a valve
    // that sticks by an amount that matters (the benchmark's free valves
    // read "possible" on it alone).
    if level >= Level::Yes && percent && f.s_interval[1] < HAMMERSTEIN_S_MIN_PCT {
        level = Level::Inconclusive;
        note = format!(
            "; counted as inconclusive: S is at most {:.2} % of travel (95 % interval), below the {HAMMERSTEIN_S_MIN_PCT} % from which a band is stiction rather than a free valve's resolution",
            f.s_interval[1]
        );
    }
    // J ≈ 0 is said, not held against the verdict: a valve logged at a
    // coarser period than its controller runs sticks at every unlogged
    // reversal, and a fitted backlash then imitates its stick-slip; on the
    // benchmark the demotion lost 79 sticky valves for 6 deadbands.
    if level >= Level::Yes && f.j_interval[1] < HAMMERSTEIN_DEADBAND_RATIO * f.s {
        note = format!(
            "; J ≈ 0 (J/S {jr:.2}): the fit reads a deadband (backlash) as well as stick-slip, and the data cannot tell them apart"
        );
    }
    let shared = match (f.state, f.setpoint) {
        (true, true) => "; both one-step models also had pv's smoothed state (a slow loop) and the set point's moves",
        (true, false) => "; both one-step models also had pv's smoothed state (a slow loop)",
        (false, true) => "; both one-step models also had the set point's moves",
        (false, false) => "",
    };
    let reason = format!(
        "a valve with S = {:.2}{unit} ({:.2}–{:.2}) and J = {:.2}{unit} ({:.2}–{:.2}) in series with a {} model (τ {:.1} samples, delay {}) leaves {:.0} % less residual than the best linear model (LR {:.1} over N_eff {:.0}; no below {}, stiction from {}); op explains {:.0} % of pv's variance linearly, {:.0} % with stiction{}{shared}{}",
        f.s,
        f.s_interval[0],
        f.s_interval[1],
        f.j,
        f.j_interval[0],
        f.j_interval[1],
        if f.dynamics.family == Family::Integrating { "integrating" } else { "self-regulating" },
        f.dynamics.tau * f.decimation as f64,
        f.dynamics.delay * f.decimation,
        100.0 * (1.0 - 1.0 / f.ratio),
        f.lr,
        f.n_eff,
        HAMMERSTEIN_LR[1],
        HAMMERSTEIN_LR[2],
        100.0 * f.r2_linear,
        100.0 * f.r2_stiction,
        if f.decimation > 1 { format!(" (fitted on block means of {})", f.decimation) } else { String::new() },
        note
    );
    let values = vec![
        ("s".into(), f.s),
        ("s_low".into(), f.s_interval[0]),
        ("s_high".into(), f.s_interval[1]),
        ("j".into(), f.j),
        ("j_low".into(), f.j_interval[0]),
        ("j_high".into(), f.j_interval[1]),
        ("rss_ratio".into(), f.ratio),
        ("n_eff".into(), f.n_eff),
        ("r2_linear".into(), f.r2_linear),
        ("r2_stiction".into(), f.r2_stiction),
        ("tau_samples".into(), f.dynamics.tau * f.decimation as f64),
        ("delay_samples".into(), (f.dynamics.delay * f.decimation) as f64),
        ("linear_tau_samples".into(), f.linear.0.tau * f.decimation as f64),
        ("linear_delay_samples".into(), (f.linear.0.delay * f.decimation) as f64),
        ("one_step_delay_samples".into(), (f.one_step_delay[1] * f.decimation) as f64),
        ("linear_one_step_delay_samples".into(), (f.one_step_delay[0] * f.decimation) as f64),
    ];
    graded(Method::Hammerstein, level, f.lr, "LR", [HAMMERSTEIN_LR[1], HAMMERSTEIN_LR[2]], values, reason)
}

/// op's travel (max − min over the valid auto samples) when pv holds one
/// value over all of them; `None` when pv changes or nothing is valid.
fn flat_pv(input: &StictionInput) -> Option<f64> {
    let ok = |k: usize| input.pv[k].is_finite() && input.op[k].is_finite() && input.auto.is_none_or(|a| a[k]);
    let first = (0..input.pv.len()).find(|&k| ok(k))?;
    let pv0 = input.pv[first];
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in (first..input.pv.len()).filter(|&k| ok(k)) {
        if input.pv[k] != pv0 {
            return None;
        }
        lo = lo.min(input.op[k]);
        hi = hi.max(input.op[k]);
    }
    Some(hi - lo)
}

/// The process gain's sign read off the controller: op's increments
/// regressed on the control error e and its increment, Δop(k) = a e(k) +
/// b Δe(k) + c (a PI law at the logged rate), and the sign of the summed t
/// statistics of a and b, when it is clear (|t| ≥ 3). A loop under control
/// acts against its error, so the controller's sign is the process gain's.
/// Unlike the output-error fit's gain, it cannot be turned round by the
/// controller's inverse (a linear filter of op that rebuilds pv through
/// the controller fits with either sign).
fn controller_sign(p: &prepare::Prepared) -> Option<f64> {
    use crate::model::ident::la::{MAX_CONDITION, lstsq, mul};
    let rows: Vec<usize> =
        p.stretches.iter().flat_map(|r| r.start + 1..r.end).filter(|&k| p.e[k].is_finite() && p.e[k - 1].is_finite()).collect();
    if rows.len() < 50 {
        return None;
    }
    let x = faer::Mat::<f64>::from_fn(rows.len(), 3, |i, j| {
        let k = rows[i];
        [p.e[k], p.e[k] - p.e[k - 1], 1.0][j]
    });
    let du = faer::Mat::<f64>::from_fn(rows.len(), 1, |i, _| p.u[rows[i]] - p.u[rows[i] - 1]);
    let fit = lstsq(x.as_ref(), du.as_ref(), MAX_CONDITION, String::new).ok()?;
    let fitted = mul(x.as_ref(), fit.x.as_ref());
    let rss: f64 = (0..rows.len()).map(|i| (du[(i, 0)] - fitted[(i, 0)]).powi(2)).sum();
    let sigma = (rss / (rows.len() - 3) as f64).sqrt();
    let t = |j: usize| fit.x[(j, 0)] / (sigma * fit.unit_std[j]).max(1e-300);
    let sum = t(0) + t(1);
    (sum.abs() >= 3.0).then_some(sum.signum())
}

fn stuck_report(
    p: &prepare::Prepared,
    fit: Option<&hammerstein::Fit>,
    kind: Option<LoopKind>,
    integrating: bool,
    travel: f64,
    pv_varies: bool,
    enough: bool,
    flat_travel: Option<f64>,
) -> MethodReport {
    use thresholds::*;
    let name = "consistent stick-slip events";
    // pv and op both valid, pv still while op travels: evidence in itself
    // (a valve stuck throughout, or a dead transmitter), even when a pv flat
    // over the whole record leaves no usable stretch (every run of it is
    // "held").
    let frozen = |travel: f64, where_: &str| {
        graded(
            Method::StuckSegments,
            Level::Inconclusive,
            0.0,
            name,
            [0.0, STUCK_EVENTS[0] as f64],
            vec![("op_travel".into(), travel)],
            format!(
                "pv never changes {where_} while op travels {travel:.2}: a valve stuck throughout or a frozen transmitter; the data cannot tell them apart"
            ),
        )
    };
    if !enough {
        return match flat_travel {
            Some(t) if t > 0.0 => frozen(t, "over the whole record"),
            _ => not_applicable(Method::StuckSegments, name, "too few usable samples".into()),
        };
    }
    if integrating {
        return not_applicable(Method::StuckSegments, name, "integrating process: pv keeps moving while the valve is stuck".into());
    }
    if !pv_varies {
        return frozen(travel, "in the usable stretches");
    }
    let (tau, delay, r2) =
        fit.map_or((f64::NAN, 0.0, 0.0), |f| (f.linear.0.tau * f.decimation as f64, (f.linear.0.delay * f.decimation) as f64, f.r2_linear));
    let fast_by_data = tau.is_finite() && tau + delay <= FAST_SAMPLES;
    let fast = match kind {
        Some(LoopKind::Flow) => !(r2 > 0.5 && tau + delay > 3.0 * FAST_SAMPLES),
        Some(LoopKind::Level) | Some(LoopKind::Temperature) | Some(LoopKind::Composition) => fast_by_data && r2 > 0.5,
        _ => fast_by_data,
    };
    if !fast {
        return not_applicable(
            Method::StuckSegments,
            name,
            format!("pv does not follow the valve within a few samples (fitted τ + delay ≈ {:.1} samples)", tau + delay),
        );
    }
    let gain_sign = controller_sign(p).unwrap_or_else(|| fit.map_or(1.0, |f| if f.linear.1.gain < 0.0 { -1.0 } else { 1.0 }));
    let w = if tau.is_finite() { (tau + delay).round().clamp(2.0, 10.0) as usize } else { 2 };
    let s = stuck::search(&p.y, &p.u, &p.sp_moves, &p.stretches, gain_sign, w, p.pv.resolution);
    let share = (s.consistent as f64 + 0.5) / ((s.consistent + s.inconsistent) as f64 + 1.0);
    let level = if s.consistent >= STUCK_EVENTS[1] && share >= STUCK_SHARE {
        Level::StrongYes
    } else if s.consistent >= STUCK_EVENTS[0] && share >= STUCK_SHARE {
        Level::Yes
    } else if s.consistent == 0 && s.inconsistent == 0 {
        Level::No
    } else if share < 0.5 {
        Level::StrongNo
    } else {
        Level::Inconclusive
    };
    let reason = format!(
        "{} stick-slip event{} with pv jumping the way op travelled, {} against it; {:.0} % of the samples stuck{}",
        s.consistent,
        if s.consistent == 1 { "" } else { "s" },
        s.inconsistent,
        100.0 * s.stuck_share,
        s.op_travel_pct.map(|t| format!("; op travelled up to {t:.2} while stuck")).unwrap_or_default()
    );
    let mut values = vec![("inconsistent".into(), s.inconsistent as f64), ("stuck_share".into(), s.stuck_share)];
    if let Some(t) = s.op_travel_pct {
        values.push(("op_travel".into(), t));
    }
    graded(Method::StuckSegments, level, s.consistent as f64, name, [0.0, STUCK_EVENTS[0] as f64], values, reason)
}

fn shape_reports(
    p: &prepare::Prepared,
    longest: Option<&std::ops::Range<usize>>,
    osc: Option<Oscillation>,
    integrating: bool,
    delay: f64,
) -> Vec<MethodReport> {
    use thresholds::*;
    let names = [(Method::HorchCcf, "|θ|/(π/2)"), (Method::HorchIntegrating, "kurtosis of Δ²pv"), (Method::CurveFit, "SI")];
    let (Some(r), Some(osc)) = (longest, osc) else {
        let why = if longest.is_none() {
            "no usable stretch".to_string()
        } else {
            "no regular oscillation in the longest stretch (regularity ≤ 1, or fewer than 4 cycles of 8 samples)".to_string()
        };
        return names.iter().map(|&(m, s)| not_applicable(m, s, why.clone())).collect();
    };
    let (u, y) = (&p.u[r.clone()], &p.y[r.clone()]);
    let mut out = Vec::new();
    let per = format!("oscillation of {:.1} samples, {:.1} cycles, regularity {:.1}", osc.period, osc.cycles, osc.regularity);
    out.push(if integrating {
        not_applicable(Method::HorchCcf, names[0].1, "integrating process (Horch's CCF test assumes a self-regulating one)".into())
    } else {
        match shape::horch(u, y, osc.period, delay) {
            Err(why) => not_applicable(Method::HorchCcf, names[0].1, why),
            Ok(h) => {
                let level = grade(h.oddness, HORCH);
                let reason = format!(
                    "{per}: the op–pv cross-correlation is {} (|θ|/(π/2) = {:.2}, r(0) = {:.2}; even at or below {}, odd from {})",
                    if h.oddness >= HORCH[2] {
                        "odd"
                    } else if h.oddness <= HORCH[1] {
                        "even"
                    } else {
                        "neither odd nor even"
                    },
                    h.oddness,
                    h.r0,
                    HORCH[1],
                    HORCH[2]
                );
                graded(
                    Method::HorchCcf,
                    level,
                    h.oddness,
                    names[0].1,
                    [HORCH[1], HORCH[2]],
                    vec![("r0".into(), h.r0), ("period".into(), osc.period)],
                    reason,
                )
            }
        }
    });
    out.push(if !integrating {
        not_applicable(Method::HorchIntegrating, names[1].1, "self-regulating process (the variant is for integrating ones)".into())
    } else {
        match shape::second_difference_kurtosis(y, osc.period) {
            Err(why) => not_applicable(Method::HorchIntegrating, names[1].1, why),
            Ok(k) => {
                let level = grade(k, HORCH_INT);
                let reason = format!(
                    "{per}: the second difference of pv has kurtosis {k:.2} ({}; two-humped at or below {}, peaked from {})",
                    if k >= HORCH_INT[2] {
                        "peaked: a triangular pv"
                    } else if k <= HORCH_INT[1] {
                        "two-humped: a sinusoidal pv"
                    } else {
                        "neither"
                    },
                    HORCH_INT[1],
                    HORCH_INT[2]
                );
                graded(
                    Method::HorchIntegrating,
                    level,
                    k,
                    names[1].1,
                    [HORCH_INT[1], HORCH_INT[2]],
                    vec![("period".into(), osc.period)],
                    reason,
                )
            }
        }
    });
    let (x, which) = if integrating { (y, "pv") } else { (u, "op") };
    out.push(match shape::curve_fit(x, osc.period) {
        Err(why) => not_applicable(Method::CurveFit, names[2].1, why),
        Ok(c) => {
            let level = grade(c.index, CURVE_FIT);
            let reason = format!("{per}: {which} fits a triangle {} a sinusoid over {} half-cycles (SI {:.2}; sinusoidal at or below {}, triangular from {})", if c.index >= 0.5 { "better than" } else { "worse than" }, c.half_cycles, c.index, CURVE_FIT[1], CURVE_FIT[2]);
            graded(Method::CurveFit, level, c.index, names[2].1, [CURVE_FIT[1], CURVE_FIT[2]], vec![("half_cycles".into(), c.half_cycles as f64), ("period".into(), osc.period)], reason)
        }
    });
    out
}

fn words_stretches(n: usize, used: usize, p: &prepare::Prepared, period_s: f64, has_mode: bool, held: &[HeldTag]) -> String {
    let mut s = format!("Used {used} of {n} samples in {} stretch{}", p.stretches.len(), if p.stretches.len() == 1 { "" } else { "es" });
    let list: Vec<String> = p.stretches.iter().take(6).map(|r| format!("{}–{}", r.start, r.end)).collect();
    if !list.is_empty() {
        s.push_str(&format!(" ({}{})", list.join(", "), if p.stretches.len() > 6 { ", …" } else { "" }));
    }
    let mut left = Vec::new();
    for (why, what) in [
        (Exclusion::Manual, "not in auto"),
        (Exclusion::Saturated, "op saturated"),
        (Exclusion::PvHeld, "pv held constant (frozen transmitter or compression)"),
        (Exclusion::Invalid, "invalid"),
        (Exclusion::Short, "in stretches too short"),
    ] {
        let k: usize = p.excluded.iter().filter(|e| e.reason == why).map(|e| e.end - e.start).sum();
        if k > 0 {
            left.push(format!("{k} {what}"));
        }
    }
    if !left.is_empty() {
        s.push_str(&format!("; left out: {}", left.join(", ")));
    }
    if !has_mode {
        s.push_str("; no mode tag, so every sample counts as auto");
    }
    if period_s > 0.0 {
        s.push_str(&format!(" (sampling {})", crate::frame::human_duration(period_s)));
    }
    for h in held {
        let how = match h.limit {
            Some(l) => format!(
                "held from its last sample across {} grid points, holes of up to {} while the historian stored other tags (--hold {}={} chooses instead)",
                h.filled,
                crate::frame::human_duration(l as f64 * period_s),
                h.tag,
                crate::frame::flag_duration(l as f64 * period_s)
            ),
            None => format!("held from each sample until the next, as a state is ({} grid points filled)", h.filled),
        };
        s.push_str(&format!("; {} has holes on the grid as a historian storing on change leaves: {how}", h.tag));
    }
    if let Some(w) = words_scale(&p.scale) {
        s.push_str("; ");
        s.push_str(&w);
    }
    if !p.spikes.is_empty() {
        let at: Vec<String> = p.spikes.iter().take(4).map(|k| k.to_string()).collect();
        s.push_str(&format!(
            "; pv spike{} at sample{} {}{} replaced by the neighbours' mean (a glitch, not the process)",
            if p.spikes.len() == 1 { "" } else { "s" },
            if p.spikes.len() == 1 { "" } else { "s" },
            at.join(", "),
            if p.spikes.len() > 4 { ", …" } else { "" }
        ));
    }
    // A pv that never changes is a dead tag, not a coarse one: say so, and
    // what to do.
    let mut valid = p.y.iter().filter(|v| v.is_finite());
    let first = valid.next().copied();
    if let Some(c) = first.filter(|&c| p.pv.coarse && valid.all(|&v| v == c)) {
        s.push_str(&format!(
            "; pv never changes (it reads {c:.4e} throughout): a dead or disconnected transmitter, or a tag the historian stopped storing, so no method can judge the valve (check the tag)"
        ));
    } else if p.pv.coarse {
        s.push_str(&format!("; pv repeats in {:.0} % of samples (quantised or compressed)", 100.0 * p.pv.repeat_share));
    }
    if p.sp_move_share > 0.3 {
        s.push_str("; the set point moves continuously (cascade)");
    } else if p.sp_move_share > 0.0 {
        s.push_str(&format!(
            "; {} set-point move{}",
            (p.sp_move_share * n as f64).round(),
            if (p.sp_move_share * n as f64).round() == 1.0 { "" } else { "s" }
        ));
    }
    s.push('.');
    s
}

/// What S and J are a percentage of, unless the plant file's range says it.
fn words_scale(scale: &prepare::OpScale) -> Option<String> {
    use prepare::ScaleSource as S;
    let range = scale.range.map(|[lo, hi]| format!("{lo}–{hi}")).unwrap_or_default();
    let give = "give the op tag's range in the plant file if that is wrong";
    let own = "give the op tag's range in the plant file for % of travel";
    Some(match (scale.source, scale.outside) {
        (S::PlantFile, false) => return None,
        (_, true) => format!("op leaves its range {range} in more than 2 % of samples, so S and J are in op's own units"),
        (S::Unit, false) => format!("op in % of {range} (from its unit; {give})"),
        (S::Fraction, false) => {
            format!("op lies within 0–1 throughout and the plant file gives no range or unit: read as a fraction of travel ({give})")
        }
        (S::Assumed, false) => format!("op taken as % of travel 0–100 (the plant file gives no range or unit; {give})"),
        (S::ForeignUnit, false) => "op's unit in the plant file is not a valve's %, so S and J are in op's own units".to_string(),
        (S::Centred, false) => format!(
            "op goes below 0 in more than a tenth of samples without being pinned there (not a valve's % of travel: a mean-centred or normalised export, or a split-range output), so S and J are in op's own units ({own})"
        ),
        (S::OpUnits, false) => {
            format!("op leaves 0–100 and the plant file gives no range or unit, so S and J are in op's own units ({own})")
        }
    })
}

fn words_kind(kind: Option<LoopKind>, ks: Source, integrating: bool, is: Source, fit: Option<&hammerstein::Fit>) -> String {
    let k = match (kind, ks) {
        (Some(k), Source::PlantFile) => format!(
            "Loop kind {} (plant file)",
            serde_json::to_value(k).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default()
        ),
        (Some(k), Source::Name) => format!(
            "Loop kind {} (from its name)",
            serde_json::to_value(k).ok().and_then(|v| v.as_str().map(String::from)).unwrap_or_default()
        ),
        _ => "Loop kind not given".to_string(),
    };
    let i = match is {
        Source::PlantFile => format!("{} (plant file)", if integrating { "integrating" } else { "self-regulating" }),
        Source::Data => format!(
            "{} (inferred from the data: the better linear fit{})",
            if integrating { "integrating" } else { "self-regulating" },
            fit.map(|f| format!(", τ {:.1} samples, delay {}", f.linear.0.tau * f.decimation as f64, f.linear.0.delay * f.decimation))
                .unwrap_or_default()
        ),
        _ => format!("{} (assumed)", if integrating { "integrating" } else { "self-regulating" }),
    };
    format!("{k}; process {i}.")
}

fn words_verdict(
    c: &combine::Combined,
    methods: &[MethodReport],
    only_method: Option<Method>,
    s: Option<Estimate>,
    j: Option<Estimate>,
    percent: bool,
) -> String {
    let by = |v: MethodVerdict| -> Vec<&str> { methods.iter().filter(|m| m.verdict == v).map(|m| m.method.label()).collect() };
    let join = |xs: &[&str]| match xs.len() {
        0 => "none".to_string(),
        1 => xs[0].to_string(),
        n => format!("{} and {}", xs[..n - 1].join(", "), xs[n - 1]),
    };
    let (yes, no, inc, na) =
        (by(MethodVerdict::Stiction), by(MethodVerdict::NoStiction), by(MethodVerdict::Inconclusive), by(MethodVerdict::NotApplicable));
    let mut w = format!("Verdict: {} (P = {:.2}).", c.verdict.words(), c.probability);
    if !yes.is_empty() {
        w.push_str(&format!(" For stiction: {}.", join(&yes)));
    }
    if !no.is_empty() {
        w.push_str(&format!(" Against: {}.", join(&no)));
    }
    if !inc.is_empty() {
        w.push_str(&format!(" Undecided: {}.", join(&inc)));
    }
    if !na.is_empty() {
        w.push_str(&format!(" Not applicable: {}.", join(&na)));
    }
    if let Some(m) = only_method {
        w.push_str(&format!(
            " Only one method ({}) reads stiction and no second confirms it: a lead to test (a valve travel test, or a bump in manual), not a finding.",
            m.label()
        ));
    }
    if let (Some(s), Some(j)) = (s, j) {
        let u = if percent { " % of travel" } else { " op units" };
        w.push_str(&format!(
            " Estimated S = {:.2} ({:.2}–{:.2}){u}, J = {:.2} ({:.2}–{:.2}){u}.",
            s.value, s.low, s.high, j.value, j.low, j.high
        ));
    }
    w
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A pv that never changes (a dead tag; two real records log 3.5e-44
    /// throughout): the reasoning says so and what to do, and no method
    /// reads stiction.
    #[test]
    fn a_dead_pv_tag_is_named() {
        let n = 751;
        let pv = vec![3.5032e-44; n];
        let op: Vec<f64> = (0..n).map(|k| 50.0 + 5.0 * ((k / 40) % 2) as f64).collect();
        let input = StictionInput {
            name: "L",
            pv: &pv,
            op: &op,
            sp: None,
            auto: None,
            op_range: None,
            op_unit: None,
            held: &[],
            period_s: 10.0,
            kind: None,
            integrating: None,
        };
        let a = assess(&input, &StictionOptions::default());
        let words = a.reasoning.join(" ");
        assert!(words.contains("pv never changes") && words.contains("check the tag"), "{words}");
        assert!(!a.verdict.flags_stiction(), "{:?}: {words}", a.verdict);
    }

    #[test]
    fn kind_from_isa_letters() {
        assert_eq!(LoopKind::from_name("FC1"), Some(LoopKind::Flow));
        assert_eq!(LoopKind::from_name("2411FIC20102"), Some(LoopKind::Flow));
        assert_eq!(LoopKind::from_name("LC202"), Some(LoopKind::Level));
        assert_eq!(LoopKind::from_name("2411PDIC10321"), Some(LoopKind::Pressure));
        assert_eq!(LoopKind::from_name("TIC-7"), Some(LoopKind::Temperature));
        assert_eq!(LoopKind::from_name("AIC90201"), Some(LoopKind::Composition));
        assert_eq!(LoopKind::from_name("XC1"), Some(LoopKind::Other));
        assert_eq!(LoopKind::from_name("L"), None);
        assert_eq!(LoopKind::from_name("pump"), None);
    }

    /// The process gain's sign comes from the controller, which the output-
    /// error fit's gain cannot be trusted for under feedback: on benchmark
    /// case 576 (a sticky pressure valve, gain +1.35, in a limit cycle) that
    /// fit's sign was the wrong way round, and every stick-slip event read
    /// as going against op. Case 361 is a sticky flow valve of gain −1.49.
    #[test]
    fn gain_sign_from_the_controller() {
        use crate::sim::stiction_bench::{Case, simulate};
        for id in [576, 361] {
            let case = Case::generate(id);
            let rec = simulate(&case);
            let input = rec.input();
            let p = prepare::prepare(input.pv, input.op, input.sp, input.auto, input.op_range, input.op_unit);
            assert_eq!(controller_sign(&p), Some(case.gain.signum()), "case {id}");
            let a = assess(&input, &StictionOptions::default());
            let stuck = a.method(Method::StuckSegments).and_then(|m| m.level);
            assert!(stuck.is_some_and(|l| l >= Level::Yes), "case {id}: {stuck:?}");
        }
    }

    /// Benchmark case 136: a sticky pressure valve (S 3.9 %, J 2.1 %) whose
    /// controller runs ten times per logged sample. Its break-aways fall
    /// between the samples, so no valve model driven by the logged op beats
    /// op (`scripts/stiction-true-valve.py`: Choudhury's model at the true S and
    /// J reaches LR −98, the true valve 323),
    /// and the reason says why a "no" can be such a valve; the stuck
    /// segments still read it.
    #[test]
    fn a_fit_without_gain_says_why() {
        use crate::sim::stiction_bench::{Case, Valve, simulate};
        let case = Case::generate(136);
        assert!(matches!(case.valve, Valve::Stiction { s, .. } if s > 3.0) && case.substeps == 10);
        let rec = simulate(&case);
        let a = assess(&rec.input(), &StictionOptions::default());
        let h = a.method(Method::Hammerstein).expect("the fit runs");
        assert_eq!(h.level, Some(Level::StrongNo), "{}", h.reason);
        assert!(h.reason.contains("between the samples"), "{}", h.reason);
        let stuck = a.method(Method::StuckSegments).and_then(|m| m.level);
        assert_eq!(stuck, Some(Level::StrongYes));
    }
}
