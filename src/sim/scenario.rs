//! The scenario file (`sample-logs/NAME.scenario.toml`): what to simulate.
//!
//! A scenario names a seed, a start time, the log period and length, the
//! plant (regulatory loops with their process models and PID tuning,
//! extra measured signals, couplings between them), valve stiction,
//! disturbances, sensor decalibrations, MPC supervisors and data-quality
//! faults to inject into the log. All times inside the plant are seconds
//! from `start`. Layout:
//!
//! ```toml
//! name = "demo"
//! seed = 7
//! start = "2024-03-04T06:00:00Z"
//! period_s = 1.0          # log period
//! # sim_step_s = 1.0      # simulation step; period_s must be a multiple
//! samples = 3600
//! decimals = 4            # logged values are rounded (historian resolution)
//! jitter_ms = 20.0        # scan timestamps off the grid by up to ±20 ms
//!
//! [[loops]]
//! name = "FC1"
//! pv0 = 10.0              # initial (steady-state) pv = initial sp
//! op0 = 50.0              # initial op, %
//! model = { type = "fopdt", gain = 0.2, tau_s = 5.0, dead_s = 1.0 }
//! pid = { kc = 1.5, ti_s = 8.0 }
//! stiction = { s = 3.0, j = 1.0 }
//! disturbances = [{ kind = "white", sigma = 0.02 }]
//! sp_changes = [{ at_s = 600.0, value = 11.0 }]
//!
//! [[measurements]]        # measured signals without a controller
//! name = "TI20"
//! value0 = 60.0
//!
//! [[couplings]]           # from "<LOOP>.op" (valve) or "<NAME>.pv"
//! from = "FC1.pv"
//! to = "TI20"
//! model = { type = "fopdt", gain = -0.5, tau_s = 60.0 }
//! ```
//!
//! plus `[[mpc]]` (see [`MpcSpec`]), `[[decalibrations]]`
//! ([`Decalibration`]), `[[faults]]` ([`FaultSpec`]) and `[[systems]]`:
//! open-loop multivariable discrete state-space systems with random binary
//! inputs, measurement noise and changes of A, B, C (thesis §4.4, see
//! [`super::system`]).
//!
//! **Models.** Every `model` (of a loop, a coupling, a change) is a
//! `[models.NAME]` entry of the plant file ([`Model`], `docs/plant.md`):
//! `fopdt`, `sopdt`, `continuous_tf` (sampled by ZOH at the simulation
//! step, dead time rounded to whole steps), `discrete_tf` and a SISO
//! `state_space` (at the simulation step; a `discrete_tf`'s `delay` is 0
//! unless given, as in the plant file). The simulator also needs each to be
//! strictly causal at its step and free of poles on the unit circle (it
//! starts every model at rest).
//!
//! **Values.** Each output is `base + Σ couplings + Σ disturbances`, with
//! the base chosen so that the initial state is a steady state at the given
//! `pv0`/`value0`, `op0`. Couplings act on the *true* values; controllers,
//! MPCs and the log see the *measured* ones (after decalibration).
//! Data-quality faults change only the log (historian faults), not what the
//! controllers saw.

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::disturbance::{Decalibration, Disturbance};
use super::process;
use super::supervisor::Schedule;
use super::system::SystemSpec;
use crate::error::{Error, Result, ResultExt};
use crate::model::pid::{Mode, PidParams};
use crate::plant::{CostAction, Model, Objective};

/// A scenario (see the module docs for the file layout).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Scenario name; becomes the plant name.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Seed of every random sequence.
    pub seed: u64,
    /// Time of the first sample, RFC 3339.
    pub start: String,
    /// Log period, s.
    pub period_s: f64,
    /// Simulation step, s; `period_s` must be a whole multiple. Default:
    /// `period_s`.
    #[serde(default)]
    pub sim_step_s: Option<f64>,
    /// Number of logged samples per tag.
    pub samples: usize,
    /// Logged values are rounded to this many decimals. Default 4.
    #[serde(default = "default_decimals")]
    pub decimals: u32,
    /// Each scan's timestamp (shared by all tags) is moved off the grid by
    /// a uniform random whole number of milliseconds in ±`jitter_ms`.
    /// Default 0.
    #[serde(default)]
    pub jitter_ms: f64,
    /// Regulatory loops.
    #[serde(default)]
    pub loops: Vec<LoopSpec>,
    /// Measured signals without a controller (CVs, FFs, qualities).
    #[serde(default)]
    pub measurements: Vec<MeasurementSpec>,
    /// Interactions: an input drives an output through a model.
    #[serde(default)]
    pub couplings: Vec<CouplingSpec>,
    /// MPC-like supervisors.
    #[serde(default)]
    pub mpc: Vec<MpcSpec>,
    /// Sensor decalibrations.
    #[serde(default)]
    pub decalibrations: Vec<Decalibration>,
    /// Data-quality faults injected into the log.
    #[serde(default)]
    pub faults: Vec<FaultSpec>,
    /// Open-loop discrete state-space systems (thesis §4.4), stepped once
    /// per logged sample whatever `sim_step_s` (see [`super::system`]).
    #[serde(default)]
    pub systems: Vec<SystemSpec>,
}

fn default_decimals() -> u32 {
    4
}

/// A regulatory loop: its process (own op → pv), PID, valve and events.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopSpec {
    /// Loop name (`FC1`); tags are `<name>.pv`, `.op`, `.sp`, `.mode`.
    pub name: String,
    /// Plant unit or area (the plant file's `unit`).
    #[serde(default)]
    pub unit: Option<String>,
    /// Free text for the tag metadata.
    #[serde(default)]
    pub description: Option<String>,
    /// Engineering unit of pv and sp.
    #[serde(default)]
    pub pv_unit: Option<String>,
    /// Operating range of pv `[low, high]`.
    #[serde(default)]
    pub pv_range: Option<[f64; 2]>,
    /// Initial pv and sp (steady state).
    pub pv0: f64,
    /// Initial op, %.
    pub op0: f64,
    /// Process model from the valve position (%) to pv.
    pub model: Model,
    /// Controller.
    pub pid: PidParams,
    /// Valve stiction, if the valve sticks.
    #[serde(default)]
    pub stiction: Option<StictionSpec>,
    /// Disturbances on pv.
    #[serde(default)]
    pub disturbances: Vec<Disturbance>,
    /// Operator set-point changes (ignored while an MPC drives the loop).
    #[serde(default)]
    pub sp_changes: Vec<SpChange>,
    /// Operator mode changes.
    #[serde(default)]
    pub mode_changes: Vec<ModeChange>,
    /// Changes of the process itself (the plant drifting away from the
    /// model the controller was tuned on, thesis ch. 4–6).
    #[serde(default)]
    pub model_changes: Vec<ModelChange>,
    /// A random binary set-point excitation (the RBS of §5.6 and §6.4.1).
    #[serde(default)]
    pub sp_rbs: Option<SpRbs>,
    /// Loops of similar duty, for the plant file's `alike` (§7.4.2).
    #[serde(default)]
    pub alike: Vec<String>,
}

/// From `at_s` on, the loop's process is `model` instead of the one before.
/// Both run from the start on the same valve input; at the switch the output
/// follows the new one, offset so that both agree at the initial steady
/// state (a change of the dynamics, not a step in pv).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelChange {
    /// Time of the change, s from the start.
    pub at_s: f64,
    /// The process from then on.
    pub model: Model,
}

/// A random binary set point sp = base ± amplitude, where base is the set
/// point the operator last gave (pv0 at the start). At every `clock_s` the
/// sign flips with probability ½ (a random binary signal with clock `clock_s`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpRbs {
    /// Amplitude, pv units.
    pub amplitude: f64,
    /// Clock period, s (> 0).
    pub clock_s: f64,
    /// Start, s. Default 0.
    #[serde(default)]
    pub from_s: f64,
    /// End, s. Default: the end.
    #[serde(default)]
    pub to_s: Option<f64>,
}

/// Valve stiction parameters (Choudhury et al. 2005, see [`super::stiction`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StictionSpec {
    /// Deadband + stickband S, % of valve travel.
    pub s: f64,
    /// Slip jump J, % of valve travel.
    pub j: f64,
    /// Onset, s from the start. Default 0 (sticky from the start).
    #[serde(default)]
    pub from_s: f64,
}

/// A set-point change by the operator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpChange {
    /// Time, s from the start.
    pub at_s: f64,
    /// New set point.
    pub value: f64,
}

/// A mode change by the operator.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeChange {
    /// Time, s from the start.
    pub at_s: f64,
    /// `manual` or `auto` (cascade is set by MPCs).
    pub mode: Mode,
    /// Op set by the operator at the change (manual only). Default: hold.
    #[serde(default)]
    pub op: Option<f64>,
}

/// A measured signal without a controller.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MeasurementSpec {
    /// Name (`TI20`); the tag is `<name>.pv` unless `tag` is given.
    pub name: String,
    /// Tag name. Default `<name>.pv`.
    #[serde(default)]
    pub tag: Option<String>,
    /// Plant unit or area.
    #[serde(default)]
    pub unit: Option<String>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Engineering unit.
    #[serde(default)]
    pub eng_unit: Option<String>,
    /// Operating range.
    #[serde(default)]
    pub range: Option<[f64; 2]>,
    /// Initial (steady-state) value.
    pub value0: f64,
    /// Disturbances.
    #[serde(default)]
    pub disturbances: Vec<Disturbance>,
}

impl MeasurementSpec {
    /// The logged tag.
    pub fn tag(&self) -> String {
        self.tag.clone().unwrap_or_else(|| format!("{}.pv", self.name))
    }
}

/// An interaction: `from` drives `to` through `model` (a direct interaction
/// in the sense of §3.5.1 when both ends belong to loops).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CouplingSpec {
    /// `<LOOP>.op` (the loop's valve position, after stiction) or
    /// `<NAME>.pv` (the true value of a loop or measurement).
    pub from: String,
    /// Loop or measurement whose value is driven.
    pub to: String,
    /// The model.
    pub model: Model,
    /// Later models of this interaction (the plant drifting away from the
    /// MPC's model): from `at_s` on the output follows `model`, offset so
    /// both agree at the initial steady state.
    #[serde(default)]
    pub changes: Vec<ModelChange>,
}

/// An MPC-like supervisor (see [`super::supervisor`]). Tags:
/// `<name>.on`, `<name>.<MV>.lp|hi|lo`, `<name>.<CV>.lp|hi|lo`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcSpec {
    /// Application name.
    pub name: String,
    /// Control interval, s (a whole number of simulation steps).
    pub control_interval_s: f64,
    /// Prediction horizon, control intervals (for the plant file). Default 30.
    #[serde(default = "default_horizon")]
    pub prediction_horizon: usize,
    /// When it is on.
    pub schedule: Schedule,
    /// MVs.
    #[serde(default)]
    pub mv: Vec<MvSpec>,
    /// CVs.
    #[serde(default)]
    pub cv: Vec<CvSpec>,
    /// Measured disturbances.
    #[serde(default)]
    pub ff: Vec<FfSpec>,
}

fn default_horizon() -> usize {
    30
}

/// An MV: the set point of a regulatory loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MvSpec {
    /// MV name.
    pub name: String,
    /// The loop whose set point it writes.
    #[serde(rename = "loop")]
    pub loop_name: String,
    /// Low limit.
    pub lo: f64,
    /// High limit.
    pub hi: f64,
    /// Cost action. Default none.
    #[serde(default)]
    pub cost_action: CostAction,
    /// Largest move, units per minute.
    pub ramp_per_min: f64,
}

/// A CV: a loop's pv or a measurement.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CvSpec {
    /// CV name.
    pub name: String,
    /// Loop or measurement name.
    pub signal: String,
    /// Low limit.
    #[serde(default)]
    pub lo: Option<f64>,
    /// High limit.
    #[serde(default)]
    pub hi: Option<f64>,
    /// Rank, 1 = most important.
    #[serde(default)]
    pub rank: Option<u32>,
    /// Control objective (for the plant file).
    #[serde(default)]
    pub objective: Objective,
}

/// A measured disturbance (feed-forward) of an MPC.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FfSpec {
    /// FF name.
    pub name: String,
    /// Measurement (or loop) name.
    pub signal: String,
}

/// Kinds of data-quality fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum FaultKind {
    /// The tag has no samples in the span.
    Gap,
    /// Samples keep their values but have quality `bad`.
    Bad,
    /// Samples keep their values but have quality `uncertain`.
    Uncertain,
    /// The value freezes at its first value in the span, quality `good`.
    Flatline,
}

impl FaultKind {
    /// Lower-case name.
    pub fn label(self) -> &'static str {
        match self {
            FaultKind::Gap => "gap",
            FaultKind::Bad => "bad",
            FaultKind::Uncertain => "uncertain",
            FaultKind::Flatline => "flatline",
        }
    }
}

/// A data-quality fault on one tag over [from_s, from_s + duration_s).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// What happens.
    pub kind: FaultKind,
    /// The logged tag.
    pub tag: String,
    /// Start, s from the start.
    pub from_s: f64,
    /// Length, s.
    pub duration_s: f64,
}

impl Scenario {
    /// Read and check a scenario file.
    ///
    /// # Errors
    /// I/O, TOML syntax and every check of [`Scenario::parse`], wrapped
    /// with the path.
    pub fn load(path: &Path) -> Result<Scenario> {
        let text = std::fs::read_to_string(path).at_path(path)?;
        Scenario::parse(&text).at_path(path)
    }

    /// Parse and check TOML text.
    ///
    /// # Errors
    /// [`Error::BadOption`] (option `scenario`) naming the line of a syntax
    /// error or the key of a bad value (`loops[1].model.tau_s`).
    pub fn parse(text: &str) -> Result<Scenario> {
        let s: Scenario = toml::from_str(text).map_err(|e| {
            let at = e.span().map(|sp| text[..sp.start.min(text.len())].matches('\n').count() + 1);
            bad(at.map_or("(file)".to_string(), |l| format!("line {l}")), e.message())
        })?;
        s.check()?;
        Ok(s)
    }

    /// The simulation step, s.
    pub fn step_s(&self) -> f64 {
        self.sim_step_s.unwrap_or(self.period_s)
    }

    /// Simulation steps per logged sample.
    pub fn steps_per_sample(&self) -> usize {
        (self.period_s / self.step_s()).round() as usize
    }

    /// Simulated time span, s.
    pub fn horizon_s(&self) -> f64 {
        self.samples as f64 * self.period_s
    }

    /// Start time, ns since the epoch.
    pub fn start_ns(&self) -> i64 {
        crate::frame::parse_rfc3339(&self.start).expect("checked on load")
    }

    /// Loop index by name.
    pub fn loop_index(&self, name: &str) -> Option<usize> {
        self.loops.iter().position(|l| l.name == name)
    }

    /// Measurement index by name.
    pub fn measurement_index(&self, name: &str) -> Option<usize> {
        self.measurements.iter().position(|m| m.name == name)
    }

    /// Every logged tag, in the order the runner records them.
    pub fn tags(&self) -> Vec<String> {
        let mut out = Vec::new();
        for l in &self.loops {
            for t in ["pv", "op", "sp", "mode"] {
                out.push(format!("{}.{t}", l.name));
            }
        }
        out.extend(self.measurements.iter().map(MeasurementSpec::tag));
        for a in &self.mpc {
            out.push(format!("{}.on", a.name));
            for m in &a.mv {
                for t in ["lp", "hi", "lo"] {
                    out.push(format!("{}.{}.{t}", a.name, m.name));
                }
            }
            for c in &a.cv {
                out.push(format!("{}.{}.lp", a.name, c.name));
                if c.hi.is_some() {
                    out.push(format!("{}.{}.hi", a.name, c.name));
                }
                if c.lo.is_some() {
                    out.push(format!("{}.{}.lo", a.name, c.name));
                }
            }
        }
        for y in &self.systems {
            out.extend(y.tags());
        }
        out
    }

    /// Check everything a run relies on.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the offending key.
    pub fn check(&self) -> Result<()> {
        if self.name.trim().is_empty() {
            return Err(bad("name", "must not be empty"));
        }
        if crate::frame::parse_rfc3339(&self.start).is_none() {
            return Err(bad("start", format!("'{}' is not an RFC 3339 time (2024-03-04T06:00:00Z)", self.start)));
        }
        if !(self.period_s.is_finite() && self.period_s > 0.0) {
            return Err(bad("period_s", format!("must be > 0, got {}", self.period_s)));
        }
        let step = self.step_s();
        if !(step.is_finite() && step > 0.0) {
            return Err(bad("sim_step_s", format!("must be > 0, got {step}")));
        }
        let ratio = self.period_s / step;
        if (ratio - ratio.round()).abs() > 1e-9 * ratio.max(1.0) || ratio.round() < 1.0 {
            return Err(bad("sim_step_s", format!("period_s ({}) must be a whole multiple of it ({step})", self.period_s)));
        }
        if self.samples < 2 {
            return Err(bad("samples", format!("need at least 2, got {}", self.samples)));
        }
        if self.decimals > 12 {
            return Err(bad("decimals", format!("at most 12, got {}", self.decimals)));
        }
        if !(self.jitter_ms.is_finite() && self.jitter_ms >= 0.0 && self.jitter_ms * 1e-3 < self.period_s / 2.0) {
            return Err(bad("jitter_ms", format!("must be ≥ 0 and below half the period, got {}", self.jitter_ms)));
        }
        let horizon = self.horizon_s();
        // Names.
        let mut names: Vec<&str> = Vec::new();
        for (i, l) in self.loops.iter().enumerate() {
            let key = format!("loops[{i}]");
            check_name(&l.name, &format!("{key}.name"), &mut names)?;
            process::check(&l.model, &format!("{key}.model"), step).map_err(|(k, d)| bad(k, d))?;
            check_pid(&l.pid, &format!("{key}.pid"))?;
            if !l.pv0.is_finite() {
                return Err(bad(format!("{key}.pv0"), "must be finite"));
            }
            if !(l.op0.is_finite() && (l.pid.op_lo..=l.pid.op_hi).contains(&l.op0)) {
                return Err(bad(format!("{key}.op0"), format!("must be within the op limits, got {}", l.op0)));
            }
            if let Some(st) = &l.stiction {
                for (k, v) in [("s", st.s), ("j", st.j), ("from_s", st.from_s)] {
                    if !(v.is_finite() && v >= 0.0) {
                        return Err(bad(format!("{key}.stiction.{k}"), format!("must be ≥ 0, got {v}")));
                    }
                }
            }
            for (d, dist) in l.disturbances.iter().enumerate() {
                dist.check().map_err(|e| bad(format!("{key}.disturbances[{d}]"), e))?;
            }
            for (c, ch) in l.sp_changes.iter().enumerate() {
                check_time(ch.at_s, &format!("{key}.sp_changes[{c}].at_s"))?;
                if !ch.value.is_finite() {
                    return Err(bad(format!("{key}.sp_changes[{c}].value"), "must be finite"));
                }
            }
            for (c, ch) in l.model_changes.iter().enumerate() {
                check_time(ch.at_s, &format!("{key}.model_changes[{c}].at_s"))?;
                process::check(&ch.model, &format!("{key}.model_changes[{c}].model"), step).map_err(|(k, d)| bad(k, d))?;
            }
            if let Some(r) = &l.sp_rbs {
                if !(r.amplitude.is_finite() && r.amplitude >= 0.0) {
                    return Err(bad(format!("{key}.sp_rbs.amplitude"), format!("must be finite and ≥ 0, got {}", r.amplitude)));
                }
                if !(r.clock_s.is_finite() && r.clock_s > 0.0) {
                    return Err(bad(format!("{key}.sp_rbs.clock_s"), format!("must be > 0 s, got {}", r.clock_s)));
                }
                check_time(r.from_s, &format!("{key}.sp_rbs.from_s"))?;
            }
            for (c, ch) in l.mode_changes.iter().enumerate() {
                check_time(ch.at_s, &format!("{key}.mode_changes[{c}].at_s"))?;
                if ch.mode == Mode::Cascade {
                    return Err(bad(format!("{key}.mode_changes[{c}].mode"), "use manual or auto; cascade is set by an MPC"));
                }
            }
        }
        for (i, m) in self.measurements.iter().enumerate() {
            let key = format!("measurements[{i}]");
            check_name(&m.name, &format!("{key}.name"), &mut names)?;
            if !m.value0.is_finite() {
                return Err(bad(format!("{key}.value0"), "must be finite"));
            }
            for (d, dist) in m.disturbances.iter().enumerate() {
                dist.check().map_err(|e| bad(format!("{key}.disturbances[{d}]"), e))?;
            }
        }
        let signal = |name: &str| self.loop_index(name).is_some() || self.measurement_index(name).is_some();
        for (i, c) in self.couplings.iter().enumerate() {
            let key = format!("couplings[{i}]");
            match c.from.rsplit_once('.') {
                Some((n, "op")) if self.loop_index(n).is_some() => {}
                Some((n, "pv")) if signal(n) => {}
                _ => {
                    return Err(bad(
                        format!("{key}.from"),
                        format!("'{}' is neither '<LOOP>.op' nor '<LOOP or MEASUREMENT>.pv' of a known name", c.from),
                    ));
                }
            }
            if !signal(&c.to) {
                return Err(bad(format!("{key}.to"), format!("'{}' is not a loop or measurement", c.to)));
            }
            process::check(&c.model, &format!("{key}.model"), step).map_err(|(k, d)| bad(k, d))?;
            for (k, ch) in c.changes.iter().enumerate() {
                check_time(ch.at_s, &format!("{key}.changes[{k}].at_s"))?;
                process::check(&ch.model, &format!("{key}.changes[{k}].model"), step).map_err(|(k, d)| bad(k, d))?;
            }
            if self.couplings[..i].iter().any(|o| o.from == c.from && o.to == c.to) {
                return Err(bad(key, format!("a second coupling {} → {}; put both effects in one model", c.from, c.to)));
            }
        }
        for (a, app) in self.mpc.iter().enumerate() {
            let key = format!("mpc[{a}]");
            check_name(&app.name, &format!("{key}.name"), &mut names)?;
            let steps = app.control_interval_s / step;
            if !(steps.is_finite() && steps >= 1.0 - 1e-9 && (steps - steps.round()).abs() < 1e-9 * steps) {
                return Err(bad(
                    format!("{key}.control_interval_s"),
                    format!("must be a whole number (≥ 1) of simulation steps ({step} s), got {}", app.control_interval_s),
                ));
            }
            app.schedule.check().map_err(|e| bad(format!("{key}.schedule"), e))?;
            let mut sub: Vec<&str> = Vec::new();
            for (j, mv) in app.mv.iter().enumerate() {
                let k = format!("{key}.mv[{j}]");
                check_name(&mv.name, &format!("{k}.name"), &mut sub)?;
                if self.loop_index(&mv.loop_name).is_none() {
                    return Err(bad(format!("{k}.loop"), format!("'{}' is not a loop", mv.loop_name)));
                }
                if !(mv.lo.is_finite() && mv.hi.is_finite() && mv.lo <= mv.hi) {
                    return Err(bad(format!("{k}.lo"), format!("need lo ≤ hi, got {} and {}", mv.lo, mv.hi)));
                }
                if !(mv.ramp_per_min.is_finite() && mv.ramp_per_min > 0.0) {
                    return Err(bad(format!("{k}.ramp_per_min"), "must be > 0"));
                }
                let other = self.mpc.iter().enumerate().flat_map(|(b, o)| o.mv.iter().map(move |m| (b, m)));
                if other.filter(|(_, m)| m.loop_name == mv.loop_name).count() > 1 {
                    return Err(bad(format!("{k}.loop"), format!("loop '{}' is driven by two MVs", mv.loop_name)));
                }
            }
            for (j, cv) in app.cv.iter().enumerate() {
                let k = format!("{key}.cv[{j}]");
                check_name(&cv.name, &format!("{k}.name"), &mut sub)?;
                if !signal(&cv.signal) {
                    return Err(bad(format!("{k}.signal"), format!("'{}' is not a loop or measurement", cv.signal)));
                }
                if let (Some(lo), Some(hi)) = (cv.lo, cv.hi)
                    && (lo.is_nan() || hi.is_nan() || lo > hi)
                {
                    return Err(bad(format!("{k}.lo"), format!("need lo ≤ hi, got {lo} and {hi}")));
                }
            }
            for (j, ff) in app.ff.iter().enumerate() {
                let k = format!("{key}.ff[{j}]");
                check_name(&ff.name, &format!("{k}.name"), &mut sub)?;
                if !signal(&ff.signal) {
                    return Err(bad(format!("{k}.signal"), format!("'{}' is not a loop or measurement", ff.signal)));
                }
            }
        }
        for (i, y) in self.systems.iter().enumerate() {
            let key = format!("systems[{i}]");
            // One namespace with loops, measurements and MPCs: the system
            // becomes an MPC application of the plant file and owns `<name>.*`.
            check_name(&y.name, &format!("{key}.name"), &mut names)?;
            y.check(&key).map_err(|(k, d)| bad(k, d))?;
            if let Some([a, b]) = y.reference_s
                && !(a.is_finite() && b.is_finite() && 0.0 <= a && a < b && b <= horizon)
            {
                return Err(bad(
                    format!("{key}.reference_s"),
                    format!("must be [from, to) with 0 ≤ from < to ≤ {horizon} s, got [{a}, {b}]"),
                ));
            }
        }
        for (i, d) in self.decalibrations.iter().enumerate() {
            let key = format!("decalibrations[{i}]");
            if !signal(&d.signal) {
                return Err(bad(format!("{key}.signal"), format!("'{}' is not a loop or measurement", d.signal)));
            }
            check_time(d.at_s, &format!("{key}.at_s"))?;
            if !(d.bias.is_finite() && d.gain.is_finite()) {
                return Err(bad(format!("{key}.gain"), "bias and gain must be finite"));
            }
        }
        let tags = self.tags();
        for (i, f) in self.faults.iter().enumerate() {
            let key = format!("faults[{i}]");
            if !tags.contains(&f.tag) {
                let near = crate::frame::near_names(&f.tag, &tags);
                return Err(bad(format!("{key}.tag"), format!("'{}' is not a logged tag (near: {near:?})", f.tag)));
            }
            check_time(f.from_s, &format!("{key}.from_s"))?;
            if !(f.duration_s.is_finite() && f.duration_s > 0.0 && f.from_s + f.duration_s <= horizon) {
                return Err(bad(format!("{key}.duration_s"), format!("must be > 0 and end within the log ({horizon} s)")));
            }
        }
        Ok(())
    }
}

/// The error for a bad scenario value at `key`.
fn bad(key: impl Into<String>, detail: impl std::fmt::Display) -> Error {
    Error::BadOption { option: "scenario", detail: format!("{}: {detail}", key.into()) }
}

fn check_name<'a>(name: &'a str, key: &str, seen: &mut Vec<&'a str>) -> Result<()> {
    if name.is_empty() || name.contains(char::is_whitespace) || name.contains('.') {
        return Err(bad(key, format!("'{name}' must be non-empty, without spaces or dots")));
    }
    if seen.contains(&name) {
        return Err(bad(key, format!("'{name}' is used twice")));
    }
    seen.push(name);
    Ok(())
}

fn check_time(t: f64, key: &str) -> Result<()> {
    if t.is_finite() && t >= 0.0 { Ok(()) } else { Err(bad(key, format!("must be ≥ 0 s, got {t}"))) }
}

fn check_pid(p: &PidParams, key: &str) -> Result<()> {
    if !(p.kc.is_finite() && p.kc != 0.0) {
        return Err(bad(format!("{key}.kc"), format!("must be finite and non-zero, got {}", p.kc)));
    }
    if let Some(ti) = p.ti_s
        && !(ti.is_finite() && ti > 0.0)
    {
        return Err(bad(format!("{key}.ti_s"), format!("must be > 0, got {ti}")));
    }
    if !(p.td_s.is_finite() && p.td_s >= 0.0) {
        return Err(bad(format!("{key}.td_s"), format!("must be ≥ 0, got {}", p.td_s)));
    }
    if !(p.deriv_filter_n.is_finite() && p.deriv_filter_n > 0.0) {
        return Err(bad(format!("{key}.deriv_filter_n"), "must be > 0"));
    }
    if !(p.op_lo.is_finite() && p.op_hi.is_finite() && p.op_lo < p.op_hi) {
        return Err(bad(format!("{key}.op_lo"), format!("need op_lo < op_hi, got {} and {}", p.op_lo, p.op_hi)));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    const MINIMAL: &str = r#"
name = "t"
seed = 1
start = "2024-01-01T00:00:00Z"
period_s = 1.0
samples = 100
[[loops]]
name = "FC1"
pv0 = 10.0
op0 = 50.0
model = { type = "fopdt", gain = 0.2, tau_s = 5.0 }
pid = { kc = 1.0, ti_s = 5.0 }
"#;

    #[test]
    fn minimal_scenario_parses_with_defaults() {
        let s = Scenario::parse(MINIMAL).unwrap();
        assert_eq!(s.decimals, 4);
        assert_eq!(s.steps_per_sample(), 1);
        assert_eq!(s.loops[0].pid.op_hi, 100.0);
        assert_eq!(s.tags(), vec!["FC1.pv", "FC1.op", "FC1.sp", "FC1.mode"]);
    }

    #[test]
    fn errors_name_the_key() {
        let e = Scenario::parse(&MINIMAL.replace("tau_s = 5.0", "tau_s = -5.0")).unwrap_err().to_string();
        assert!(e.contains("loops[0].model") && e.contains("tau_s"), "{e}");
        let e = Scenario::parse(&format!(
            "{MINIMAL}\n[[couplings]]\nfrom = \"FC9.op\"\nto = \"FC1\"\nmodel = {{ type = \"fopdt\", gain = 1.0, tau_s = 1.0 }}\n"
        ))
        .unwrap_err()
        .to_string();
        assert!(e.contains("couplings[0].from"), "{e}");
        let e = Scenario::parse(&MINIMAL.replace("seed = 1", "seed = 1\nbogus = 2")).unwrap_err().to_string();
        assert!(e.contains("line") && e.contains("bogus"), "{e}");
        let e = Scenario::parse(&format!("{MINIMAL}\n[[faults]]\nkind = \"gap\"\ntag = \"FC1.pvv\"\nfrom_s = 1.0\nduration_s = 5.0\n"))
            .unwrap_err()
            .to_string();
        assert!(e.contains("faults[0].tag") && e.contains("FC1.pv"), "{e}");
        let e = Scenario::parse(&MINIMAL.replace("samples = 100", "samples = 100\nsim_step_s = 0.3")).unwrap_err().to_string();
        assert!(e.contains("sim_step_s"), "{e}");
    }

    #[test]
    fn models_the_simulator_cannot_run_are_refused() {
        let with = |model: &str| Scenario::parse(&MINIMAL.replace(r#"{ type = "fopdt", gain = 0.2, tau_s = 5.0 }"#, model)).map(|_| ());
        let e = with(r#"{ type = "discrete_tf", num = [1.0], den = [1.0, -1.0], delay = 1 }"#).unwrap_err().to_string();
        assert!(e.contains("loops[0].model") && e.contains("unit circle"), "{e}");
        let e = with(r#"{ type = "discrete_tf", num = [1.0], den = [1.0, -0.5] }"#).unwrap_err().to_string();
        assert!(e.contains("strictly causal"), "{e}");
        let e = with(r#"{ type = "discrete_tf", num = [1.0], den = [1.0, -1.5], delay = 1 }"#).unwrap_err().to_string();
        assert!(e.contains("unstable"), "{e}");
        let e = with(r#"{ type = "discrete_tf", num = [1.0], den = [1.0, -0.5], delay = 1, period_s = 2.0 }"#).unwrap_err().to_string();
        assert!(e.contains("loops[0].model.period_s"), "{e}");
        let e = with(r#"{ type = "fopdt", gain = 0.2, tau_s = 0.0 }"#).unwrap_err().to_string();
        assert!(e.contains("loops[0].model.tau_s"), "{e}");
        let e = with(r#"{ type = "continuous_tf", num = [1.0, 0.0], den = [1.0, 1.0] }"#).unwrap_err().to_string();
        assert!(e.contains("strictly causal"), "{e}");
        // The plant file's other model types run too: 0.2/(5s + 1) as a rational G(s), a discrete one-state system.
        with(r#"{ type = "continuous_tf", num = [0.2], den = [5.0, 1.0], dead_s = 1.0 }"#).unwrap();
        with(r#"{ type = "state_space", a = [[0.8]], b = [[1.0]], c = [[0.04]] }"#).unwrap();
    }
}

/// `[[systems]]` entries through the scenario's checks.
#[cfg(test)]
mod system_tests {
    use super::Scenario;

    const BASE: &str = r#"
name = "t"
seed = 1
start = "2024-01-01T00:00:00Z"
period_s = 1.0
samples = 100
[[systems]]
name = "S"
a = [[0.5, 0.1], [0.0, 0.3]]
b = [[1.0], [0.5]]
c = [[1.0, 0.0]]
inputs = [{ amplitude = 0.1, clock_s = 5.0 }]
noise_std = [0.01]
"#;

    fn err(text: &str) -> String {
        Scenario::parse(text).unwrap_err().to_string()
    }

    #[test]
    fn a_system_parses_and_logs_inputs_outputs_and_status() {
        let s = Scenario::parse(BASE).unwrap();
        assert_eq!(s.tags(), vec!["S.u1", "S.y1", "S.on"]);
    }

    #[test]
    fn bad_systems_are_refused_with_the_key() {
        let e = err(&BASE.replace("[[0.5, 0.1], [0.0, 0.3]]", "[[0.5, 0.1], [0.0, 1.3]]"));
        assert!(e.contains("systems[0].a") && e.contains("spectral radius"), "{e}");
        let e = err(&BASE.replace("b = [[1.0], [0.5]]", "b = [[1.0], [0.5, 1.0]]"));
        assert!(e.contains("systems[0].b") && e.contains("2×1"), "{e}");
        let e = err(&BASE.replace("c = [[1.0, 0.0]]", "c = [[1.0]]"));
        assert!(e.contains("systems[0].c") && e.contains("1×2"), "{e}");
        let e = err(&BASE.replace("clock_s = 5.0", "clock_s = 0.0"));
        assert!(e.contains("systems[0].inputs[0].clock_s"), "{e}");
        let e = err(&BASE.replace("inputs = [{ amplitude = 0.1, clock_s = 5.0 }]", "inputs = []"));
        assert!(e.contains("systems[0].inputs") && e.contains("1 inputs"), "{e}");
        let e = err(&BASE.replace("noise_std = [0.01]", "noise_std = [0.01, 0.02]"));
        assert!(e.contains("systems[0].noise_std"), "{e}");
        let e = err(&BASE.replace("noise_std = [0.01]", "noise_std = [-0.01]"));
        assert!(e.contains("systems[0].noise_std[0]"), "{e}");
        let e = err(&BASE.replace("a = [[0.5, 0.1]", "a = [[0.5, nan]"));
        assert!(e.contains("systems[0].a") && e.contains("not finite"), "{e}");
        let e = err(&format!("{BASE}changes = [{{ at_s = 10.0, a = [[1.0, 0.0], [0.0, 0.5]] }}]\n"));
        assert!(e.contains("systems[0].changes[0].a") && e.contains("spectral radius"), "{e}");
        let e = err(&format!("{BASE}changes = [{{ at_s = 10.0 }}]\n"));
        assert!(e.contains("systems[0].changes[0]") && e.contains("changes nothing"), "{e}");
        let e = err(&format!("{BASE}changes = [{{ at_s = -1.0, b = [[1.0], [1.0]] }}]\n"));
        assert!(e.contains("systems[0].changes[0].at_s"), "{e}");
        // Names share the namespace of loops, measurements and MPCs.
        let e = err(&format!("{BASE}[[measurements]]\nname = \"S\"\nvalue0 = 1.0\n"));
        assert!(e.contains("systems[0].name") && e.contains("used twice"), "{e}");
    }
}
