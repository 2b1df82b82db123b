//! What the MPC health audit finds (ch. 7), as plain serialisable values.
//! Sinks (JSON, Parquet findings, the HTML/Markdown report, Rerun) read these
//! and never compute. Field names are the stable `--json` contract
//! (`schemas/audit.schema.json`): add freely, never rename.
//!
//! Percentages are in %, durations in seconds, sample indices index the
//! audited frame (`start_sample` / `end_sample`, end exclusive). A statistic
//! that cannot be computed (no MPC-off data, no limit, no model) is `None`
//! (JSON `null`), never NaN.

use serde::Serialize;

use crate::plant::{CostAction, Objective};

/// The audit of a whole log.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct AuditReport {
    /// One entry per MPC application of the plant.
    pub apps: Vec<AppAudit>,
    /// The regulatory (PID) layer, §7.4.2: one entry per loop of the plant.
    pub loops: Vec<LoopKpis>,
    /// Loops the plant file marks as alike, compared (LIC17 vs LIC19, §7.4.2).
    pub alike: Vec<AlikeComparison>,
    /// The calendar windows the trends are computed over.
    pub windows: Vec<WindowInfo>,
    /// Everything the report should lead with, most severe first.
    pub findings: Vec<Finding>,
    /// Things that were not computed, with the reason and what to do.
    pub skipped: Vec<Skipped>,
    /// The plant-wide oscillations over the audited span (ch. 2–3), as
    /// `oscillation` finds them over the same windows ([`attach_oscillation`](super::attach_oscillation));
    /// absent when the analysis was not run (see `skipped`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub oscillation: Option<PlantOscillations>,
}

/// The plant-wide oscillation analysis in the audit: the diagnoses of
/// `oscillation --json` over the same windows, so that one log gives one
/// oscillation, one root cause and one set of sticky valves in both commands.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlantOscillations {
    /// How the analysis windows were chosen (not the calendar windows).
    pub windowing: crate::segment::Windowing,
    /// The analysis windows, in time order (`Diagnosis::seen_in` indexes them).
    pub windows: Vec<WindowInfo>,
    /// One per oscillation, strongest first; harmonics are marked
    /// (`harmonic_of`) and take their fundamental's root cause.
    pub diagnosis: Vec<crate::diag::plantwide::Diagnosis>,
}

/// One calendar window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowInfo {
    /// `2024-W20` (ISO week) or `2024-05-13` (day).
    pub label: String,
    /// First sample.
    pub start_sample: usize,
    /// One past the last.
    pub end_sample: usize,
}

/// The audit of one MPC application, for the whole log.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AppAudit {
    /// Application name.
    pub app: String,
    /// Status tag (non-zero = on).
    pub status_tag: String,
    /// Share of the whole log with the MPC on, % (§7.4).
    pub service_factor_pct: f64,
    /// Share of the time with a valid status tag with the MPC on, %.
    pub service_factor_known_pct: f64,
    /// Longest stretch with the MPC on, s.
    pub longest_on_s: f64,
    /// Where the longest on stretch starts and ends.
    pub longest_on: Option<SampleSpan>,
    /// Samples with the MPC on / off / unknown.
    pub on_samples: usize,
    /// Samples with the MPC off.
    pub off_samples: usize,
    /// Prediction horizon p (control intervals, Eq. 7.7).
    pub prediction_horizon: usize,
    /// Log samples per control interval (k steps of the fits are k·this samples).
    pub samples_per_interval: usize,
    /// Per MV, the whole log.
    pub mvs: Vec<MvStats>,
    /// Per CV, the whole log.
    pub cvs: Vec<CvStats>,
    /// The same statistics per calendar window (the trend).
    pub windows: Vec<AppWindow>,
    /// Model quality over the commissioning / step-test period
    /// (`--step-test`), per CV, when given.
    pub step_test: Option<StepTestQuality>,
    /// CV limit-violation episodes with MPC on, with cause and effect (§7.4.2).
    pub episodes: Vec<ViolationEpisode>,
    /// Re-identification from routine data (§7.7), per CV.
    pub reident: Vec<CvReident>,
}

/// `[start_sample, end_sample)`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct SampleSpan {
    /// First sample.
    pub start_sample: usize,
    /// One past the last.
    pub end_sample: usize,
}

/// One application over one calendar window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AppWindow {
    /// Window label (`2024-W20`).
    pub label: String,
    /// First sample.
    pub start_sample: usize,
    /// One past the last.
    pub end_sample: usize,
    /// Service factor within the window, %.
    pub service_factor_pct: f64,
    /// Longest on stretch within the window, s.
    pub longest_on_s: f64,
    /// Per MV.
    pub mvs: Vec<MvStats>,
    /// Per CV.
    pub cvs: Vec<CvStats>,
}

/// Operating statistics of one MV (§7.4.1, Tables 7.7 and 7.16).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MvStats {
    /// MV name (`MV1`).
    pub name: String,
    /// The tag the MPC writes (the regulatory loop's set point).
    pub tag: String,
    /// LP-target tag (the statistics use the set point without one).
    pub lp_tag: Option<String>,
    /// Cost action.
    pub cost_action: CostAction,
    /// Samples with the MPC on and valid data used.
    pub on_samples: usize,
    /// Share of MPC-on time the LP target is at (within the tolerance of)
    /// or above its high limit, %. `None` without a high limit.
    pub high_limit_activation_pct: Option<f64>,
    /// The same at the low limit.
    pub low_limit_activation_pct: Option<f64>,
    /// Share of MPC-on time the LP target sits at neither limit, %: the
    /// freedom left for control.
    pub free_pct: Option<f64>,
    /// The limit the cost action pushes towards is the one active most of
    /// the time (the MV moves the right way but is stuck there).
    pub stuck_at_limit: bool,
}

/// Operating statistics and model quality of one CV.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CvStats {
    /// CV name (`CV4`).
    pub name: String,
    /// Measured tag.
    pub tag: String,
    /// LP-target tag.
    pub lp_tag: Option<String>,
    /// Rank, 1 = most important.
    pub rank: Option<u32>,
    /// Control objective.
    pub objective: Objective,
    /// Samples with the MPC on and valid data used.
    pub on_samples: usize,
    /// Share of MPC-on time the LP target is at or above the high limit, %
    /// (Table 7.8).
    pub high_limit_activation_pct: Option<f64>,
    /// The same at the low limit.
    pub low_limit_activation_pct: Option<f64>,
    /// Share of MPC-on time the LP target lies beyond a limit by more than
    /// the tolerance (no feasible steady state; CV8 of §7.6.2), %.
    pub lp_out_of_limits_pct: Option<f64>,
    /// Share of MPC-on time the measurement is beyond a limit, %.
    pub out_of_limits_pct: Option<f64>,
    /// Mean violation over the violating MPC-on samples, % of the operating
    /// range (Table 7.9, first reading).
    pub average_violation_pct: Option<f64>,
    /// Mean violation over all MPC-on samples (0 where within limits), % of
    /// the operating range (Table 7.9, second reading).
    pub average_violation_all_pct: Option<f64>,
    /// Largest violation, % of the operating range (Table 7.9).
    pub peak_violation_pct: Option<f64>,
    /// The operating range the violations are divided by, engineering units
    /// (see `docs/audit.md`).
    pub operating_range: Option<f64>,
    /// Variance of the MPC-on samples about their mean (Table 7.15).
    pub variance_on: Option<f64>,
    /// Variance of the MPC-off samples about theirs.
    pub variance_off: Option<f64>,
    /// 100 (1 − variance_on / variance_off), % (Table 7.15).
    pub variance_reduction_pct: Option<f64>,
    /// The same on equal footing: pooled variances of equal-length blocks
    /// (`limits.variance_block_s`), each about its own mean, so neither the
    /// length of the periods nor operating-point moves between them decide.
    pub variance_reduction_blocked_pct: Option<f64>,
    /// Pooled within-block variance, MPC on.
    pub variance_on_blocked: Option<f64>,
    /// Pooled within-block variance, MPC off.
    pub variance_off_blocked: Option<f64>,
    /// Mean with the MPC on (the operating point the variance is about).
    pub mean_on: Option<f64>,
    /// Mean with the MPC off.
    pub mean_off: Option<f64>,
    /// Samples with MPC off used for the variance.
    pub off_samples: usize,
    /// Model quality (§7.2–7.3) over this span, all samples (on and off).
    #[serde(flatten)]
    pub model: ModelQuality,
}

/// Model fits of one CV over one span (Eqs. 7.6–7.8).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct ModelQuality {
    /// Simulation fit (Eq. 7.7 with ŷ = G u), %.
    pub simulation_fit_pct: Option<f64>,
    /// k-step-ahead prediction fits (Eq. 7.7 with Eq. 7.6), k = 1 … p, %.
    pub prediction_fit_pct: Vec<f64>,
    /// Model index (Eq. 7.8): (mean of the k-step fits + simulation fit)/2, %.
    pub model_index_pct: Option<f64>,
    /// The thesis's reading of the fits (§7.3.4 remarks).
    pub model_verdict: Option<ModelVerdict>,
    /// Which noise model the predictions use.
    pub noise_model: Option<String>,
    /// Standard deviation of the simulated output G u over the samples
    /// scored: how much the inputs moved the CV by the model. A fit falls
    /// when this falls, with no model change (less excitation).
    pub simulated_std: Option<f64>,
    /// Standard deviation of the measured CV over the same samples.
    pub measured_std: Option<f64>,
    /// Samples the fits are computed over.
    pub fit_samples: usize,
    /// Why the fits are missing, when they are.
    pub fit_skipped: Option<String>,
}

/// How the fits of a CV read (§7.3.4).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum ModelVerdict {
    /// Good k-step fits that degrade slowly and a fair simulation fit.
    Good,
    /// k-step fits fall fast with k and the simulation fit is low: a bad model.
    BadModel,
    /// Good k-step fits but a low simulation fit: probably disturbances.
    Disturbance,
    /// Neither: fits in between.
    Marginal,
}

/// Model quality per CV over the step-test period.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StepTestQuality {
    /// First sample.
    pub start_sample: usize,
    /// One past the last.
    pub end_sample: usize,
    /// One per CV, in plant order.
    pub cvs: Vec<CvModelQuality>,
}

/// A CV's model quality over a span.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CvModelQuality {
    /// CV name.
    pub name: String,
    /// Measured tag.
    pub tag: String,
    /// The fits.
    #[serde(flatten)]
    pub model: ModelQuality,
}

/// Which side of its limits a CV left.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// Above the high limit.
    High,
    /// Below the low limit.
    Low,
}

/// A CV limit-violation episode with the MPC on, and what moved around it
/// (§7.4.2 cause and effect).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ViolationEpisode {
    /// CV name.
    pub cv: String,
    /// Measured tag.
    pub tag: String,
    /// CV rank.
    pub rank: Option<u32>,
    /// Which limit.
    pub side: Side,
    /// First violating sample.
    pub start_sample: usize,
    /// One past the last violating sample.
    pub end_sample: usize,
    /// Duration, s.
    pub duration_s: f64,
    /// Largest violation in the episode, % of the operating range.
    pub peak_violation_pct: f64,
    /// The incident (group of overlapping episodes) this one belongs to.
    pub incident: usize,
    /// Whether this CV is the first of its incident to violate.
    pub initiating: bool,
    /// The initiating CV of the incident, when another.
    pub follows: Option<String>,
    /// Whether this CV is of lower rank than the initiating CV and violated
    /// after the MVs moved: given up by the MPC for a more important CV.
    pub sacrificed: bool,
    /// LP targets and tags that moved around the incident's start, in the
    /// order they moved.
    pub movers: Vec<Mover>,
    /// One-sentence account for the report.
    pub text: String,
}

/// A series that moved around a violation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Mover {
    /// What moved (`MV2`, `CV4`, `FF1`).
    pub name: String,
    /// `mv`, `cv` or `ff`.
    pub kind: String,
    /// The tag watched (LP target, set point or measurement).
    pub tag: String,
    /// Sample of the first significant move.
    pub sample: usize,
    /// Seconds before the incident's first violation (negative: after).
    pub lead_s: f64,
    /// `up` or `down`.
    pub direction: String,
}

/// Re-identification of one CV (§7.7).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CvReident {
    /// CV name.
    pub cv: String,
    /// Measured tag.
    pub tag: String,
    /// Samples used (of `period_s` each).
    pub samples: usize,
    /// Sampling period of the identification, s: the application's control
    /// interval when the log is faster (block means; see `docs/audit.md`),
    /// else the log period. Delays and step responses count these periods.
    pub period_s: f64,
    /// Order of the high-order ARX model.
    pub arx_order: usize,
    /// One per input (MVs then FFs) with a model in the plant file or an
    /// identified one.
    pub channels: Vec<ChannelReident>,
    /// Why nothing was identified, when so.
    pub skipped: Option<String>,
}

/// Zhu's quality grade.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
pub enum Grade {
    /// Very good.
    A,
    /// Good.
    B,
    /// Marginal.
    C,
    /// Poor, or no model exists.
    D,
}

/// One input → CV channel of a re-identification.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ChannelReident {
    /// Input name (`MV2`, `FF1`).
    pub input: String,
    /// Input tag.
    pub tag: String,
    /// Grade A–D.
    pub grade: Grade,
    /// Error bound relative to the model's magnitude over the band (the
    /// grading number; see `docs/audit.md`).
    pub relative_bound: f64,
    /// Steady-state gain of the new model.
    pub gain: f64,
    /// 3σ bound on that gain.
    pub gain_bound: f64,
    /// Steady-state gain of the plant file's model, when there is one.
    pub old_gain: Option<f64>,
    /// The new model as a discrete transfer function (num, den in q⁻¹, delay).
    pub num: Vec<f64>,
    /// Denominator.
    pub den: Vec<f64>,
    /// Delay, samples of [`CvReident::period_s`].
    pub delay: usize,
    /// Step response of the new model (one value per [`CvReident::period_s`]).
    pub step: Vec<f64>,
    /// Step response of the old model.
    pub old_step: Option<Vec<f64>>,
    /// Gain sign differs from the old model (grade A/B only).
    pub sign_change: bool,
    /// |new gain / old gain| outside [1/r, r] (grade A/B only).
    pub gain_mismatch: bool,
    /// Why this channel has no model (the input did not move over the
    /// usable samples, or no reduced model could be fitted), when so; the
    /// grade is then D and the numbers above are placeholders (gain 0,
    /// relative bound 1e12, zero step).
    pub skipped: Option<String>,
}

/// KPIs of one regulatory loop (§7.4.2).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopKpis {
    /// Loop name.
    pub loop_name: String,
    /// Plant unit.
    pub unit: Option<String>,
    /// The MPC application and MV writing its set point, if any.
    pub under_mpc: Option<String>,
    /// Samples used (valid pv and sp).
    pub samples: usize,
    /// Variance of the control error e = sp − pv.
    pub error_variance: Option<f64>,
    /// Standard deviation of e, % of the pv range (comparable across loops).
    pub error_std_pct: Option<f64>,
    /// Integral of |e| per hour, engineering units (IAE/h).
    pub iae_per_hour: Option<f64>,
    /// Regularity of the control error's oscillation (Thornhill et al.
    /// 2003; > 1 = a regular oscillation).
    pub oscillation_index: Option<f64>,
    /// Period of that oscillation, s.
    pub oscillation_period_s: Option<f64>,
    /// Total valve travel Σ|Δop| per day, % of the op range.
    pub valve_travel_pct_per_day: Option<f64>,
    /// Share of time in manual from the mode tag, %.
    pub manual_pct: Option<f64>,
    /// Share of time in auto.
    pub auto_pct: Option<f64>,
    /// Share of time in cascade.
    pub cascade_pct: Option<f64>,
    /// Error std over stretches with no set-point move (the loop alone,
    /// the argument of §7.4.2), % of the pv range.
    pub quiet_error_std_pct: Option<f64>,
    /// The valve-stiction assessment of the loop (docs/stiction.md):
    /// likely, possible, unlikely or cannot tell; `None` without an op tag.
    pub stiction: Option<crate::diag::stiction::Likelihood>,
    /// Its probability of stiction.
    pub stiction_probability: Option<f64>,
    /// Estimated S and J, % of valve travel, when stiction is flagged.
    pub stiction_s_pct: Option<f64>,
    /// See `stiction_s_pct`.
    pub stiction_j_pct: Option<f64>,
    /// The assessment's verdict in words (which methods agree, which could not run).
    pub stiction_reason: Option<String>,
}

/// Two loops the plant marks as alike, side by side.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlikeComparison {
    /// The loop with the larger normalised error.
    pub worse: String,
    /// The other.
    pub better: String,
    /// Ratio of their error standard deviations (% of range), ≥ 1.
    pub error_std_ratio: Option<f64>,
    /// Ratio of their valve travel.
    pub valve_travel_ratio: Option<f64>,
    /// Whether the ratio exceeds the alarm ratio.
    pub flagged: bool,
    /// One sentence for the report.
    pub text: String,
}

/// How serious a finding is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Severity {
    /// Above an alarm threshold (what `--fail-on alarm` looks at).
    Alarm,
    /// Worth a look.
    Warning,
    /// For the record.
    Info,
}

/// One line of the summary.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Finding {
    /// Severity.
    pub severity: Severity,
    /// `service`, `limits`, `violation`, `cause`, `model`, `variance`,
    /// `regulatory`, `reident`, `oscillation`.
    pub topic: String,
    /// Application.
    pub app: Option<String>,
    /// What it is about (`CV4`, `MV1`, `LIC19`).
    pub subject: String,
    /// The sentence.
    pub text: String,
}

/// Something not computed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Skipped {
    /// What (`UNIT/CV2 model fits`).
    pub what: String,
    /// Why, and what to do.
    pub reason: String,
}
