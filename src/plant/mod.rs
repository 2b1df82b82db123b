//! The plant description: what the tags mean. Read from TOML (`plant.toml`,
//! schema `schemas/plant.schema.json`), validated on load.
//!
//! [`PlantFile`] is the file as written (serde); [`Plant::from_file`] checks it
//! (references, dimensions, stability) and gives the validated [`Plant`] that
//! the rest of the crate uses. Errors name the offending key
//! (`loops[2].pv`, `models.G11.den`).
//!
//! Contents (thesis sections in brackets): tags with units and ranges; loops
//! (pv, op, sp, mode); the control-loop digraph's direct-interaction edges
//! (§3.5); MPC applications with MVs, CVs and FFs (ch. 7); process and noise
//! models G(q), N(q) (chs 4–7); controllers C (ch. 6).

mod discretise;
mod models;
mod structure;
mod validate;

use std::collections::BTreeMap;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, ResultExt};
pub use crate::model::continuous::Hold;

pub use validate::PlantWarning;

/// The plant file as written. Every table is optional so a file can grow from
/// a list of loops to a full MPC description.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlantFile {
    /// Plant name, used as the Rerun application id and in reports.
    #[serde(default)]
    pub name: Option<String>,
    /// Nominal sample period of the log, seconds (informative; the log's
    /// own period wins when they differ, with a warning).
    #[serde(default)]
    pub period_s: Option<f64>,
    /// Tag metadata, keyed by tag name.
    #[serde(default)]
    pub tags: BTreeMap<String, TagMeta>,
    /// Control loops.
    #[serde(default)]
    pub loops: Vec<Loop>,
    /// Direct interactions between loops for the control-loop digraph
    /// (§3.5): the op of `from` acts on the pv of `to`.
    #[serde(default)]
    pub edges: Vec<Edge>,
    /// How the control-loop digraph is built from `loops`, `edges` and `mpc`.
    #[serde(default)]
    pub digraph: DigraphSpec,
    /// MPC applications.
    #[serde(default)]
    pub mpc: Vec<MpcApp>,
    /// Models G(q) / N(q), keyed by name.
    #[serde(default)]
    pub models: BTreeMap<String, Model>,
    /// Controllers C(q), keyed by name.
    #[serde(default)]
    pub controllers: BTreeMap<String, Controller>,
}

/// Metadata of one tag.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TagMeta {
    /// Engineering unit (`%`, `m3/h`, `degC`).
    #[serde(default)]
    pub unit: Option<String>,
    /// Operating range `[low, high]` in engineering units; used to normalise
    /// (violations in % of range, apparent stiction in % of op range).
    #[serde(default)]
    pub range: Option<[f64; 2]>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// Forward-fill this tag's missing grid points from its last sample at
    /// most this long ago (`5min`): for a tag the historian stores on
    /// change. Other tags keep their own rule (`--hold`).
    #[serde(default)]
    pub hold: Option<String>,
}

/// A control loop.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Loop {
    /// Loop name (`LC1`); unique.
    pub name: String,
    /// Plant unit or area, for grouping (`plant/<unit>/<loop>` in Rerun).
    #[serde(default)]
    pub unit: Option<String>,
    /// Process-variable tag.
    pub pv: String,
    /// Controller-output tag.
    #[serde(default)]
    pub op: Option<String>,
    /// Set-point tag.
    #[serde(default)]
    pub sp: Option<String>,
    /// Mode tag (see [`ModeCodes`]).
    #[serde(default)]
    pub mode: Option<String>,
    /// How the mode tag's values map to modes.
    #[serde(default)]
    pub mode_codes: ModeCodes,
    /// Name of the process model (op → pv) in `models`.
    #[serde(default)]
    pub model: Option<String>,
    /// Name of the noise model N(q) in `models`.
    #[serde(default)]
    pub noise_model: Option<String>,
    /// Name of the controller in `controllers`.
    #[serde(default)]
    pub controller: Option<String>,
    /// Loops that should behave alike (compared side by side, §7.4.2).
    #[serde(default)]
    pub alike: Vec<String>,
    /// What the loop controls; inferred from its name's ISA letters when absent.
    #[serde(default)]
    pub kind: Option<LoopKind>,
    /// Whether its process integrates (a level); inferred from the data when absent.
    #[serde(default)]
    pub integrating: Option<bool>,
}

/// What a loop controls (`kind` on `[[loops]]`): the stiction assessment
/// chooses its methods by it (a flow loop follows its valve within seconds,
/// a level integrates).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum LoopKind {
    /// Flow: pv follows the valve within seconds.
    Flow,
    /// Level: usually integrating.
    Level,
    /// Pressure.
    Pressure,
    /// Temperature: slow.
    Temperature,
    /// Composition, analyser.
    Composition,
    /// Anything else.
    Other,
}

/// Values of a loop's mode tag. Defaults: 0 manual, 1 auto, 2 cascade.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModeCodes {
    /// Value meaning manual.
    #[serde(default)]
    pub manual: f64,
    /// Value meaning automatic.
    #[serde(default = "one")]
    pub auto: f64,
    /// Value meaning cascade.
    #[serde(default = "two")]
    pub cascade: f64,
}

fn one() -> f64 {
    1.0
}
fn two() -> f64 {
    2.0
}

impl Default for ModeCodes {
    fn default() -> Self {
        ModeCodes { manual: 0.0, auto: 1.0, cascade: 2.0 }
    }
}

/// A direct interaction in the control-loop digraph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Edge {
    /// Loop whose op acts.
    pub from: String,
    /// Loop whose pv is affected.
    pub to: String,
}

/// `[digraph]`: how the control-loop digraph is built (§3.4–3.5).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DigraphSpec {
    /// The adjacency matrix's diagonal: `"ones"` (default: a loop's op acts
    /// on its own pv first, §3.5.2) or `"zeros"` (the plain digraph of §3.4,
    /// Figure 3.3: only explicit self-edges).
    pub diagonal: DiagonalSpec,
    /// Add the interactions an MPC application makes (default true): it
    /// moves every MV's set point from CVs that every MV's loop acts on, so
    /// each MV loop reaches every other MV loop of the application, and a
    /// loop whose pv is one of its CVs reaches them all.
    pub mpc_edges: bool,
}

impl Default for DigraphSpec {
    fn default() -> Self {
        DigraphSpec { diagonal: DiagonalSpec::Ones, mpc_edges: true }
    }
}

/// The diagonal of the adjacency matrix, as the plant file writes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DiagonalSpec {
    /// Ones on the diagonal (§3.5.2).
    Ones,
    /// Zeros, plus explicit self-edges (§3.4).
    Zeros,
}

/// A limit given either as a tag (varies over time) or a constant.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Limit {
    /// A constant in engineering units.
    Const(f64),
    /// A tag holding the limit.
    Tag(String),
}

impl Limit {
    /// The tag holding the limit, if it is one.
    pub fn tag(&self) -> Option<&str> {
        match self {
            Limit::Tag(t) => Some(t),
            Limit::Const(_) => None,
        }
    }
}

/// An MPC application (ch. 7).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MpcApp {
    /// Application name (`KHU`); unique.
    pub name: String,
    /// Tag that is non-zero while the MPC is on; empty when the file gives
    /// none (the parity-space test reads none; the audit and the MPC on/off
    /// periods need it).
    #[serde(default, skip_serializing_if = "String::is_empty")]
    pub status: String,
    /// Control interval, seconds.
    pub control_interval_s: f64,
    /// Prediction horizon, in control intervals (p of Eq. 7.7).
    pub prediction_horizon: usize,
    /// Manipulated variables.
    #[serde(default)]
    pub mv: Vec<Mv>,
    /// Controlled variables.
    #[serde(default)]
    pub cv: Vec<Cv>,
    /// Feed-forward (measured disturbance) variables.
    #[serde(default)]
    pub ff: Vec<Ff>,
    /// Model matrix entries: which model maps which MV/FF to which CV.
    #[serde(default)]
    pub models: Vec<ModelEntry>,
    /// A multivariable `state_space` model of the whole application (for
    /// the parity-space mismatch test, ch. 4): inputs are the MV set points
    /// then the FF tags, in the order given; outputs the CV tags, in order.
    #[serde(default)]
    pub state_space: Option<String>,
    /// The stretch the application's model is trusted on (its
    /// commissioning or training period, §4.2), FROM..TO as `--reference`
    /// (RFC 3339 times, durations from the log start, or sample indices):
    /// the default reference period of `mismatch` and `replay`
    /// (`--reference` overrides it). Without it: the first quarter of the log.
    #[serde(default)]
    pub reference: Option<String>,
}

/// MV cost action: the direction the LP pushes it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CostAction {
    /// Pushed up.
    Maximize,
    /// Pushed down.
    Minimize,
    /// No economic preference.
    #[default]
    None,
}

/// A manipulated variable.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Mv {
    /// MV name (`MV1`); unique within the app.
    pub name: String,
    /// Tag of the value sent down (the regulatory loop's set point).
    pub sp: String,
    /// Tag of the LP (steady-state) target.
    #[serde(default)]
    pub lp_target: Option<String>,
    /// High limit.
    #[serde(default)]
    pub high: Option<Limit>,
    /// Low limit.
    #[serde(default)]
    pub low: Option<Limit>,
    /// Cost action.
    #[serde(default)]
    pub cost_action: CostAction,
}

/// Control objective of a CV.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Objective {
    /// Keep within limits.
    #[default]
    BetweenLimits,
    /// Push to the high limit.
    HighLimit,
    /// Push to the low limit.
    LowLimit,
    /// Track the set point.
    Setpoint,
}

/// A controlled variable.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Cv {
    /// CV name (`CV1`); unique within the app.
    pub name: String,
    /// Measured value tag.
    pub pv: String,
    /// LP-target tag.
    #[serde(default)]
    pub lp_target: Option<String>,
    /// High limit.
    #[serde(default)]
    pub high: Option<Limit>,
    /// Low limit.
    #[serde(default)]
    pub low: Option<Limit>,
    /// Priority rank, 1 = most important.
    #[serde(default)]
    pub rank: Option<u32>,
    /// Control objective.
    #[serde(default)]
    pub objective: Objective,
    /// Disturbance model N(q) of this CV in `models`, for the k-step
    /// predictions of the audit (Eq. 7.6). Without one the audit assumes the
    /// constant output disturbance of DMC-type MPCs, N = 1/(1 − q⁻¹).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_model: Option<String>,
}

/// A feed-forward variable.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Ff {
    /// FF name; unique within the app.
    pub name: String,
    /// Measured tag.
    pub tag: String,
}

/// One entry of an MPC model matrix.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelEntry {
    /// CV name.
    pub cv: String,
    /// MV or FF name.
    pub input: String,
    /// Model name in `models`.
    pub model: String,
}

/// A linear model. Discrete models are in the backward-shift operator q⁻¹.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Model {
    /// G(q) = q^{-delay} (b0 + b1 q⁻¹ + …)/(1 + a1 q⁻¹ + …).
    DiscreteTf {
        /// Numerator coefficients b0, b1, … (in q⁻¹).
        num: Vec<f64>,
        /// Denominator coefficients, `den[0] ≠ 0` (normalised on load).
        den: Vec<f64>,
        /// Pure delay in samples.
        #[serde(default)]
        delay: usize,
        /// Sample period the coefficients are for, seconds (default: the log's).
        #[serde(default)]
        period_s: Option<f64>,
    },
    /// Continuous rational G(s) = e^{-dead_s·s} num(s)/den(s), coefficients in
    /// descending powers of s.
    ContinuousTf {
        /// Numerator, descending powers of s.
        num: Vec<f64>,
        /// Denominator, descending powers of s.
        den: Vec<f64>,
        /// Dead time, seconds.
        #[serde(default)]
        dead_s: f64,
        /// How the input is taken between samples when sampled at the log
        /// period (default `zoh`).
        #[serde(default, skip_serializing_if = "Hold::is_zoh")]
        hold: Hold,
    },
    /// First order plus dead time K e^{-θs}/(τs + 1).
    Fopdt {
        /// Steady-state gain K.
        gain: f64,
        /// Time constant τ, seconds (> 0).
        tau_s: f64,
        /// Dead time θ, seconds (≥ 0).
        #[serde(default)]
        dead_s: f64,
        /// How the input is taken between samples when sampled at the log
        /// period (default `zoh`).
        #[serde(default, skip_serializing_if = "Hold::is_zoh")]
        hold: Hold,
    },
    /// Second order plus dead time K e^{-θs}/((τ1 s + 1)(τ2 s + 1)).
    Sopdt {
        /// Steady-state gain K.
        gain: f64,
        /// First time constant, seconds (> 0).
        tau1_s: f64,
        /// Second time constant, seconds (> 0).
        tau2_s: f64,
        /// Dead time, seconds (≥ 0).
        #[serde(default)]
        dead_s: f64,
        /// How the input is taken between samples when sampled at the log
        /// period (default `zoh`).
        #[serde(default, skip_serializing_if = "Hold::is_zoh")]
        hold: Hold,
    },
    /// Discrete state space x⁺ = A x + B u, y = C x + D u.
    StateSpace {
        /// n×n, row-major rows.
        a: Vec<Vec<f64>>,
        /// n×m.
        b: Vec<Vec<f64>>,
        /// p×n.
        c: Vec<Vec<f64>>,
        /// p×m; zeros when omitted.
        #[serde(default)]
        d: Option<Vec<Vec<f64>>>,
        /// Sample period, seconds (default: the log's).
        #[serde(default)]
        period_s: Option<f64>,
    },
}

/// A feedback controller C from error to op.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum Controller {
    /// PID in ideal (ISA) form: Kc (1 + 1/(Ti s) + Td s), discretised at the
    /// log's period as the velocity-form algorithm (backward Euler integral,
    /// filtered derivative, [`crate::model::pid`]).
    Pid {
        /// Proportional gain Kc (sign = action: positive is reverse acting,
        /// i.e. op rises when pv falls below sp).
        kc: f64,
        /// Integral time, seconds; omitted or 0 = no integral action.
        #[serde(default)]
        ti_s: Option<f64>,
        /// Derivative time, seconds.
        #[serde(default)]
        td_s: f64,
    },
    /// Discrete transfer function from error to op, in q⁻¹.
    DiscreteTf {
        /// Numerator in q⁻¹.
        num: Vec<f64>,
        /// Denominator in q⁻¹.
        den: Vec<f64>,
    },
    /// Continuous C(s) = e^{-dead_s·s} num(s)/den(s), proper, coefficients
    /// in descending powers of s.
    ContinuousTf {
        /// Numerator, descending powers of s.
        num: Vec<f64>,
        /// Denominator, descending powers of s.
        den: Vec<f64>,
        /// Dead time, seconds.
        #[serde(default)]
        dead_s: f64,
        /// How the error is taken between samples when sampled at the log
        /// period (default `zoh`).
        #[serde(default, skip_serializing_if = "Hold::is_zoh")]
        hold: Hold,
    },
    /// Discrete state space x⁺ = A x + B e, op = C x + D e (one input, one
    /// output).
    StateSpace {
        /// n×n, row-major rows.
        a: Vec<Vec<f64>>,
        /// n×1.
        b: Vec<Vec<f64>>,
        /// 1×n.
        c: Vec<Vec<f64>>,
        /// 1×1; zero when omitted.
        #[serde(default)]
        d: Option<Vec<Vec<f64>>>,
        /// Sample period, seconds (default: the log's).
        #[serde(default)]
        period_s: Option<f64>,
    },
    /// Continuous state space ẋ = A x + B e, op = C x + D e (one input, one
    /// output).
    ContinuousStateSpace {
        /// n×n, row-major rows.
        a: Vec<Vec<f64>>,
        /// n×1.
        b: Vec<Vec<f64>>,
        /// 1×n.
        c: Vec<Vec<f64>>,
        /// 1×1; zero when omitted.
        #[serde(default)]
        d: Option<Vec<Vec<f64>>>,
        /// How the error is taken between samples when sampled at the log
        /// period (default `zoh`).
        #[serde(default, skip_serializing_if = "Hold::is_zoh")]
        hold: Hold,
    },
}

/// A validated plant description.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Plant {
    /// The file's content, after normalisation (`den[0] = 1`).
    pub file: PlantFile,
    /// Things that are legal but worth telling the user.
    pub warnings: Vec<PlantWarning>,
}

impl PlantFile {
    /// The `range` the file gives `tag` (`[tags.NAME]`), if any.
    pub fn tag_range(&self, tag: &str) -> Option<[f64; 2]> {
        self.tags.get(tag).and_then(|m| m.range)
    }

    /// The tags that are states, written when someone changes them: each
    /// loop's mode and set point, each MPC's status and limit tags. The grid
    /// holds them across their holes ([`crate::frame::AlignOptions::state_tags`]).
    pub fn state_tags(&self) -> Vec<String> {
        let loops = self.loops.iter().flat_map(|l| [l.mode.as_deref(), l.sp.as_deref()]).flatten();
        let limits = self.mpc.iter().flat_map(|m| {
            let mv = m.mv.iter().flat_map(|v| [v.high.as_ref(), v.low.as_ref()]);
            let cv = m.cv.iter().flat_map(|c| [c.high.as_ref(), c.low.as_ref()]);
            mv.chain(cv).flatten().filter_map(Limit::tag).chain(Some(m.status.as_str()).filter(|t| !t.is_empty()))
        });
        loops.chain(limits).map(str::to_string).collect()
    }
}

impl Plant {
    /// Read and validate a plant file.
    ///
    /// # Errors
    /// I/O, TOML syntax (with line and column), and every check of
    /// [`Plant::from_file`], each wrapped with the path.
    pub fn load(path: &Path) -> Result<Plant> {
        let text = std::fs::read_to_string(path).at_path(path)?;
        Plant::parse(&text).at_path(path)
    }

    /// Parse and validate TOML text.
    pub fn parse(text: &str) -> Result<Plant> {
        let file: PlantFile =
            toml::from_str(text).map_err(|e| Error::Plant { key: toml_location(text, &e), detail: e.message().to_string() })?;
        Plant::from_file(file)
    }

    /// Validate a parsed file.
    pub fn from_file(file: PlantFile) -> Result<Plant> {
        validate::validate(file)
    }

    /// Serialise back to TOML.
    pub fn to_toml(&self) -> String {
        toml::to_string_pretty(&self.file).expect("plant file serialises")
    }

    /// The loops' names in file order (the digraph's node order).
    pub fn loop_names(&self) -> Vec<String> {
        self.file.loops.iter().map(|l| l.name.clone()).collect()
    }

    /// Loop by name.
    pub fn find_loop(&self, name: &str) -> Option<&Loop> {
        self.file.loops.iter().find(|l| l.name == name)
    }

    /// Every tag the plant refers to (loops, MPC apps, limits given as tags),
    /// with the key that refers to it, in file order.
    pub fn referenced_tags(&self) -> Vec<(String, String)> {
        structure::referenced_tags(&self.file)
    }

    /// Check that every referenced tag is in `log_tags`.
    ///
    /// # Errors
    /// [`Error::Plant`] naming the first key whose tag is missing, with
    /// close names from the log.
    pub fn check_tags<S: AsRef<str>>(&self, log_tags: &[S]) -> Result<()> {
        structure::check_tags(&self.file, log_tags)
    }
}

fn toml_location(text: &str, e: &toml::de::Error) -> String {
    match e.span() {
        Some(span) => {
            let line = text[..span.start.min(text.len())].matches('\n').count() + 1;
            format!("line {line}")
        }
        None => "(file)".to_string(),
    }
}
