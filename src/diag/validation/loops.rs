//! The loop-validation procedure over a log: for each loop of the plant
//! file, take its set point r, controller output u and measurement y from
//! the frame, its model Ĝ, noise model N̂ and controller C from the plant
//! file, and run the chosen ch. 5–6 methods on them.
//!
//! Pure: frame and plant in, report out. What a loop lacks (a tag, a model,
//! a controller) becomes a `skipped` entry that says what to add, never a
//! guess.
//!
//! **Signals.** Every method works on deviations from a steady state
//! (the methods' inputs are "deviations from rest"). Here that is the mean
//! over the reference period (of y for both y and r, so that r − y is what
//! the controller saw; of u for u), which is also where M̂0 is fitted (ch. 5), Φ_d
//! is estimated (Remark 6.4.2) and the FM benchmark is taken (Eq. 6.41): the
//! one stretch the user vouches for. Invalid samples are bridged by straight
//! lines when they are at most `max_fill` of the log; a loop with more is
//! skipped with the share named (narrow the analysis with `--span`).

use std::ops::Range;

use serde::Serialize;

use super::divergence::{self, DivergenceOptions, DivergenceReport, Structure};
use super::fm::{self, FmInputs, FmOptions, FmReport};
use super::robust::{self, DisturbanceSpectrum, LoopSignals, RobustOptions, RobustReport};
use crate::diag::alarm::AlarmInterval;
use crate::error::{Error, Result};
use crate::frame::TagFrame;
use crate::model::continuous::DeadTime;
use crate::model::ident::order::{Criterion, OrderGrid, select_arx};
use crate::model::ident::pem::{PemOptions, PemOrders, fit_pem};
use crate::model::ident::recursive::Orders;
use crate::model::tf::Tf;
use crate::plant::{Loop, Plant};

/// Fewest set-point moves in the reference period for the two-model test.
pub const MIN_SP_MOVES: usize = 10;

/// The validation methods.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Two-model divergence with CUSUM (ch. 5).
    Divergence,
    /// Robust-stability propositions 6.4.1–6.4.3 (§6.4).
    Robust,
    /// FM and RMQI (§6.5).
    Fm,
}

impl Method {
    /// Every method, in report order.
    pub const ALL: [Method; 3] = [Method::Divergence, Method::Robust, Method::Fm];

    /// Stable lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Divergence => "divergence",
            Method::Robust => "robust",
            Method::Fm => "fm",
        }
    }
}

/// Options of the procedure: one block per method plus the periods.
#[derive(Debug, Clone, PartialEq, Default, serde::Deserialize, Serialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct ValidationOptions {
    /// Reference period (samples of the frame) the model is trusted on;
    /// `None`: the first quarter of the log.
    #[serde(skip)]
    pub reference: Option<Range<usize>>,
    /// Where σ of the CUSUM comes from (ch. 5); `None`: the fifth of the log
    /// after the reference period.
    #[serde(skip)]
    pub sigma_reference: Option<Range<usize>>,
    /// Largest share of invalid samples bridged by straight lines.
    /// Default: 0.05.
    pub max_fill: Option<f64>,
    /// Identify Ĝ from {u, y} over the reference period for loops whose
    /// plant entry has no model (ARX orders and delay by BIC, then a
    /// Box–Jenkins fit with those orders). Default: off.
    #[serde(skip)]
    pub identify: bool,
    /// Largest delay (samples) tried when identifying. Default: 30.
    pub identify_max_delay: Option<usize>,
    /// Two-model divergence (its reference periods are set from the above;
    /// `target_from_reference` defaults to true here).
    pub divergence: DivergenceOptions,
    /// Robust-stability propositions (Φ_d from the reference period unless
    /// set otherwise).
    pub robust: RobustOptions,
    /// FM and RMQI (benchmark: the reference period).
    pub fm: FmOptions,
}

impl ValidationOptions {
    fn max_fill(&self) -> f64 {
        self.max_fill.unwrap_or(0.05)
    }

    /// Check the method options and the share.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let m = self.max_fill();
        if !(0.0..=1.0).contains(&m) {
            return Err(Error::BadOption { option: "max_fill", detail: format!("{m} must be a share in [0, 1]") });
        }
        self.robust.validate()?;
        self.fm.validate()
    }
}

/// A loop that could not be validated by one method, and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Skipped {
    /// `divergence`, `robust`, `fm`, or `all`.
    pub method: &'static str,
    /// What is missing and what to do.
    pub reason: String,
}

/// Everything found for one loop.
#[derive(Debug, Clone, Serialize)]
pub struct LoopValidation {
    /// Loop name.
    #[serde(rename = "loop")]
    pub loop_name: String,
    /// Tags used: r, u, y.
    pub sp: Option<String>,
    /// Controller output tag.
    pub op: Option<String>,
    /// Measurement tag.
    pub pv: String,
    /// Plant-file names of Ĝ, N̂, C.
    pub model: Option<String>,
    /// Noise model name.
    pub noise_model: Option<String>,
    /// Controller name.
    pub controller: Option<String>,
    /// Ĝ at the log period, as used.
    pub model_tf: Option<String>,
    /// Where Ĝ came from: `plant_file`, `identified` (with `--identify`), or
    /// null without one.
    pub model_source: Option<&'static str>,
    /// Closed-loop poles' largest modulus of the nominal loop Ĝ with C
    /// (must be < 1: Theorem 6.1 assumes C stabilises Ĝ).
    pub nominal_spectral_radius: Option<f64>,
    /// The reference period.
    pub reference: AlarmInterval,
    /// Invalid samples bridged by straight lines, per tag.
    pub filled: Vec<Filled>,
    /// Two-model divergence (ch. 5).
    pub divergence: Option<DivergenceReport>,
    /// Robust-stability propositions (§6.4), one object per proposition.
    pub robust: Option<RobustReport>,
    /// FM and RMQI (§6.5).
    pub fm: Option<FmReport>,
    /// Methods not run, with the reason.
    pub skipped: Vec<Skipped>,
    /// Documented limits that apply to the results above, in words.
    pub caveats: Vec<String>,
}

impl LoopValidation {
    /// Drop the per-sample series (keeping every number, alarm and window):
    /// what a caller does once they are drawn, so a long log's loops do not
    /// all hold theirs (16 bytes a sample each) at once.
    pub fn drop_series(&mut self) {
        for a in self.divergence.iter_mut().flat_map(|d| d.algorithms.iter_mut()) {
            a.series = Vec::new();
        }
        for p in self.robust.iter_mut().flat_map(|r| r.propositions.iter_mut()) {
            p.series = Vec::new();
        }
        if let Some(f) = &mut self.fm {
            f.series = Vec::new();
        }
    }

    /// True when any method that ran raised an alarm.
    pub fn alarmed(&self) -> bool {
        self.divergence.as_ref().is_some_and(|d| d.algorithms.iter().any(|a| !a.alarms.is_empty()))
            || self.robust.as_ref().is_some_and(|r| r.propositions.iter().any(|p| !p.alarms.is_empty()))
            || self.fm.as_ref().is_some_and(|f| !f.alarms.is_empty())
    }
}

/// Bridged samples of one tag.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Filled {
    /// Tag.
    pub tag: String,
    /// Samples bridged.
    pub samples: usize,
}

/// The whole procedure's result.
#[derive(Debug, Clone, Serialize)]
pub struct ValidationReport {
    /// Methods asked for.
    pub methods: Vec<Method>,
    /// Log period, s.
    pub period_s: f64,
    /// Samples analysed.
    pub samples: usize,
    /// One entry per loop considered.
    pub loops: Vec<LoopValidation>,
}

/// Loops the procedure applies to by default: every loop with a model.
pub fn default_loops(plant: &Plant) -> Vec<String> {
    plant.file.loops.iter().filter(|l| l.model.is_some()).map(|l| l.name.clone()).collect()
}

/// Run `methods` on the named loops (when empty: all loops with a model, or
/// all loops with `identify`).
///
/// # Errors
/// [`Error::BadOption`] for an unknown loop name or bad options, and
/// [`Error::EmptySelection`] when no loop can be validated at all because
/// none has a model (the message says what to add). Per-loop problems are
/// `skipped` entries instead.
pub fn analyse(frame: &TagFrame, plant: &Plant, loops: &[String], methods: &[Method], o: &ValidationOptions) -> Result<ValidationReport> {
    o.validate()?;
    let names = match (loops.is_empty(), o.identify) {
        (false, _) => loops.to_vec(),
        // With --identify every loop qualifies: those without a model get one.
        (true, true) => plant.loop_names(),
        (true, false) => default_loops(plant),
    };
    if names.is_empty() {
        return Err(Error::EmptySelection {
            what: "loops with a model".into(),
            hint: "no loop of the plant file has a model: add `model = \"G_…\"` (and `controller`) to the loops to validate".into(),
        });
    }
    let lps = names
        .iter()
        .map(|name| {
            plant.find_loop(name).ok_or_else(|| Error::BadOption {
                option: "loop",
                detail: format!(
                    "no loop '{name}' in the plant file; loops: {}",
                    plant.file.loops.iter().map(|l| l.name.as_str()).collect::<Vec<_>>().join(", ")
                ),
            })
        })
        .collect::<Result<Vec<_>>>()?;
    // Loops in parallel: each depends on its own tags only, and results (and
    // the first error) are taken in plant order, whatever the thread count.
    use rayon::prelude::*;
    let results: Vec<Result<LoopValidation>> = lps.par_iter().map(|lp| validate_loop(frame, plant, lp, methods, o)).collect();
    let out = results.into_iter().collect::<Result<Vec<_>>>()?;
    Ok(ValidationReport { methods: methods.to_vec(), period_s: frame.period_secs(), samples: frame.len, loops: out })
}

/// The default reference period: the first quarter of the log.
pub fn default_reference(len: usize) -> Range<usize> {
    0..(len / 4).max(1)
}

fn validate_loop(frame: &TagFrame, plant: &Plant, lp: &Loop, methods: &[Method], o: &ValidationOptions) -> Result<LoopValidation> {
    let reference = o.reference.clone().unwrap_or_else(|| default_reference(frame.len));
    let mut v = LoopValidation {
        loop_name: lp.name.clone(),
        sp: lp.sp.clone(),
        op: lp.op.clone(),
        pv: lp.pv.clone(),
        model: lp.model.clone(),
        noise_model: lp.noise_model.clone(),
        controller: lp.controller.clone(),
        model_tf: None,
        model_source: None,
        nominal_spectral_radius: None,
        reference: AlarmInterval { start_sample: reference.start, end_sample: reference.end - 1 },
        filled: Vec::new(),
        divergence: None,
        robust: None,
        fm: None,
        skipped: Vec::new(),
        caveats: Vec::new(),
    };
    let period = frame.period_secs();
    let skip_all = |v: &mut LoopValidation, reason: String| {
        for m in methods {
            v.skipped.push(Skipped { method: m.name(), reason: reason.clone() });
        }
    };
    // Models from the plant file, at the log period. A model that cannot be
    // used (another period, an unusable coefficient) skips what needs it,
    // with the reason; the other loops and methods still run.
    let mut model_problem: Option<String> = None;
    let mut noise_problem: Option<String> = None;
    let g_hat = match &lp.model {
        Some(name) => match plant.file.models[name].discretise(period, DeadTime::Exact) {
            Ok(g) => Some(g),
            Err(e) => {
                model_problem = Some(plant_error(&lp.name, "model", name, e).to_string());
                None
            }
        },
        None => None,
    };
    let noise = match &lp.noise_model {
        Some(name) => match plant.file.models[name].discretise(period, DeadTime::Exact) {
            Ok(n) => Some(n),
            Err(e) => {
                noise_problem = Some(plant_error(&lp.name, "noise_model", name, e).to_string());
                None
            }
        },
        None => None,
    };
    let c = match &lp.controller {
        Some(name) => match plant.file.controllers[name].discretise(period) {
            Ok(c) => Some(c),
            Err(e) => {
                model_problem.get_or_insert(plant_error(&lp.name, "controller", name, e).to_string());
                None
            }
        },
        None => None,
    };
    if let Some(why) = model_problem {
        skip_all(&mut v, why);
        return Ok(v);
    }
    let mut g_hat = g_hat;
    v.model_source = g_hat.as_ref().map(|_| "plant_file");

    // Signals. The longest bridged stretch (samples, first sample, tag).
    let mut longest_gap: (usize, usize, String) = (0, 0, String::new());
    let mut column = |tag: &Option<String>| -> std::result::Result<Option<Vec<f64>>, String> {
        let Some(tag) = tag else { return Ok(None) };
        let j = frame.column(tag).ok_or_else(|| format!("tag {tag} is not in the log"))?;
        let (x, filled) =
            crate::frame::bridge_gaps(&frame.columns[j], &frame.valid[j]).ok_or_else(|| format!("{tag} has no valid sample"))?;
        let share = filled as f64 / frame.len.max(1) as f64;
        if share > o.max_fill() {
            return Err(format!(
                "{tag} has {:.1} % invalid samples (more than --max-fill {:.1} %); validate a stretch without the gaps (--span FROM..TO)",
                100.0 * share,
                100.0 * o.max_fill()
            ));
        }
        if filled > 0 {
            v.filled.push(Filled { tag: tag.clone(), samples: filled });
            let run = crate::frame::runs(&frame.valid[j], false).into_iter().map(|r| (r.len(), r.start)).max().unwrap_or((0, 0));
            if run.0 > longest_gap.0 {
                longest_gap = (run.0, run.1, tag.clone());
            }
        }
        Ok(Some(x))
    };
    let (y, r, u) = match (column(&Some(lp.pv.clone())), column(&lp.sp), column(&lp.op)) {
        (Ok(y), Ok(r), Ok(u)) => (y.expect("pv is always given"), r, u),
        (Err(e), ..) | (_, Err(e), _) | (.., Err(e)) => {
            skip_all(&mut v, e);
            return Ok(v);
        }
    };
    if reference.end > frame.len || reference.len() < 2 {
        skip_all(&mut v, format!("the reference period {reference:?} is not inside the {} samples analysed", frame.len));
        return Ok(v);
    }
    // One operating point for y and r (the mean of y over the reference
    // period): r − y must stay exactly what the controller saw, or its
    // integral action would turn the offset into a ramp.
    let mean = |x: &[f64]| x[reference.clone()].iter().sum::<f64>() / reference.len() as f64;
    let (y0, u0) = (mean(&y), u.as_deref().map(mean).unwrap_or(0.0));
    let y: Vec<f64> = y.iter().map(|v| v - y0).collect();
    let r = r.map(|r| r.iter().map(|v| v - y0).collect::<Vec<f64>>());
    let u = u.map(|u| u.iter().map(|v| v - u0).collect::<Vec<f64>>());

    if g_hat.is_none() && o.identify {
        match (u.as_deref(), identify(&y[reference.clone()], u.as_deref().map(|u| &u[reference.clone()]), o)) {
            (Some(_), Ok(g)) => {
                g_hat = Some(g);
                v.model_source = Some("identified");
            }
            (None, _) => v
                .skipped
                .push(Skipped { method: "identify", reason: format!("loop {} has no op tag: Ĝ is identified from op → pv", lp.name) }),
            (_, Err(e)) => v.skipped.push(Skipped { method: "identify", reason: format!("identification failed: {e}") }),
        }
    }
    v.model_tf = g_hat.as_ref().map(|g| g.to_string());
    // Theorem 6.1 and the IMC form assume C stabilises Ĝ.
    let mut unstable_nominal = None;
    if let (Some(g), Some(c)) = (&g_hat, &c) {
        match Tf::sensitivity(g, c).spectral_radius() {
            Ok(rho) => {
                v.nominal_spectral_radius = Some(rho);
                if rho >= 1.0 {
                    unstable_nominal = Some(format!(
                        "the nominal loop of loop {}'s model and controller is unstable (largest closed-loop pole modulus {rho:.4}): check the model's gain sign and units against the controller's action",
                        lp.name
                    ));
                }
            }
            Err(e) => unstable_nominal = Some(format!("closed-loop poles of loop {}: {e}", lp.name)),
        }
    }
    let no_model = |what: &str| {
        format!(
            "no model for loop {}: add `{what}` to loops.{} in the plant file (and the model under [models]), or pass --identify",
            lp.name, lp.name
        )
    };
    for &m in methods {
        let need = |cond: bool, reason: String, v: &mut LoopValidation| -> bool {
            if !cond {
                v.skipped.push(Skipped { method: m.name(), reason });
            }
            cond
        };
        match m {
            Method::Divergence => {
                let Some(r) = r.as_deref() else {
                    need(false, format!("loop {} has no set-point tag (sp): the test compares y with r", lp.name), &mut v);
                    continue;
                };
                // Ŝ is identified from {r, y}: without set-point moves in the
                // reference period it is not (persistent excitation, §5.6
                // uses a random binary r).
                let moves = r[reference.clone()].windows(2).filter(|w| w[1] != w[0]).count();
                if moves < MIN_SP_MOVES {
                    v.skipped.push(Skipped {
                        method: m.name(),
                        reason: format!(
                            "the set point {} moves {moves} times in the reference period (at least {MIN_SP_MOVES} needed): the two-model test identifies S from r → y and needs set-point excitation (a step test or a random binary signal, §5.6)",
                            lp.sp.as_deref().unwrap_or("?")
                        ),
                    });
                    continue;
                }
                // The recursive M̂1 adapts to whatever it is fed: a bridged
                // stretch longer than its memory would be fitted as if it
                // were data, and show as a change.
                let memory = (1.0 / (1.0 - o.divergence.lambda).max(1e-9)).ceil() as usize;
                if longest_gap.0 > memory {
                    v.skipped.push(Skipped {
                        method: m.name(),
                        reason: format!(
                            "{} has {} invalid samples in a row from sample {} (bridged by a straight line for the other tests); the recursive model (memory ~{memory} samples at λ = {}) would adapt to the bridge: validate the stretches around it with --span",
                            longest_gap.2,
                            longest_gap.0,
                            longest_gap.1,
                            o.divergence.lambda
                        ),
                    });
                    continue;
                }
                let mut d = o.divergence.clone();
                d.target_from_reference.get_or_insert(true);
                d.model_reference = reference.clone();
                d.sigma_reference = o.sigma_reference.clone().unwrap_or_else(|| {
                    let n = (frame.len / 5).max(2);
                    reference.end..(reference.end + n).min(frame.len)
                });
                let structure = d.structure.unwrap_or(if c.is_some() { Structure::KnownController } else { Structure::ClosedLoop });
                d.structure = Some(structure);
                if d.orders.is_none() {
                    let mut ord: Orders = structure.default_orders();
                    if let Some(g) = &g_hat {
                        ord.nk = g.delay().max(1);
                        if structure == Structure::KnownController {
                            // Ĝ's own structure: B/F of the plant model, first-order noise.
                            ord.nb = g.num().len();
                            ord.nf = g.den().len() - 1;
                        }
                    }
                    d.orders = Some(ord);
                }
                match divergence::run(r, &y, c.as_ref(), u.as_deref(), &d) {
                    Ok(rep) => v.divergence = Some(rep),
                    Err(e) => v.skipped.push(Skipped { method: m.name(), reason: e.to_string() }),
                }
            }
            Method::Robust => {
                if let Some(why) = &unstable_nominal {
                    need(false, why.clone(), &mut v);
                    continue;
                }
                if !need(g_hat.is_some(), no_model("model = \"G_…\""), &mut v)
                    || !need(
                        c.is_some(),
                        format!("no controller for loop {}: add `controller = \"C_…\"` to loops.{}", lp.name, lp.name),
                        &mut v,
                    )
                    || !need(
                        r.is_some() && u.is_some(),
                        format!("loop {} needs sp and op tags for the robust-stability test", lp.name),
                        &mut v,
                    )
                {
                    continue;
                }
                let mut ro = o.robust.clone();
                if ro.disturbance == DisturbanceSpectrum::FirstWindow {
                    ro.disturbance = DisturbanceSpectrum::Reference { start_sample: reference.start, end_sample: reference.end };
                }
                let s = LoopSignals { r: r.as_deref().expect("checked"), u: u.as_deref().expect("checked"), y: &y };
                match robust::run(&s, g_hat.as_ref().expect("checked"), c.as_ref().expect("checked"), &ro) {
                    Ok(rep) => {
                        v.caveats.extend(mpc_set_point_caveat(frame, plant, lp, &rep));
                        v.robust = Some(rep);
                    }
                    Err(e) => v.skipped.push(Skipped { method: m.name(), reason: e.to_string() }),
                }
            }
            Method::Fm => {
                if let Some(why) = &noise_problem {
                    need(false, why.clone(), &mut v);
                    continue;
                }
                if !need(g_hat.is_some(), no_model("model = \"G_…\""), &mut v)
                    || !need(u.is_some(), format!("loop {} needs an op tag: FM uses e = y − Ĝu", lp.name), &mut v)
                {
                    continue;
                }
                let (g, u) = (g_hat.as_ref().expect("checked"), u.as_deref().expect("checked"));
                let bench = FmInputs {
                    u: &u[reference.clone()],
                    y: &y[reference.clone()],
                    g_hat: g,
                    noise_model: noise.as_ref(),
                    benchmark_fm: None,
                    disturbance: None,
                    true_inv_g_delta: None,
                };
                let mut bo = o.fm.clone();
                bo.window_len = None;
                let benchmark = fm::run(&bench, &bo).map(|b| b.fm);
                let inputs = FmInputs { u, y: &y, benchmark_fm: benchmark.as_ref().ok().copied(), ..bench };
                match fm::run(&inputs, &o.fm) {
                    Ok(rep) => v.fm = Some(rep),
                    Err(e) => v.skipped.push(Skipped { method: m.name(), reason: e.to_string() }),
                }
            }
        }
    }
    Ok(v)
}

/// Propositions 6.4.2 and 6.4.3 divide cross spectra with r on the
/// assumption that r is independent of the disturbance (Remark 6.4.2). A set
/// point that an MPC application moves (the loop's sp is one of its MVs)
/// responds to the disturbances while the MPC is on, so robust-stability
/// alarms there may come from r, not from the model: said when most of a
/// proposition's alarm samples fall in MPC-on time.
fn mpc_set_point_caveat(frame: &TagFrame, plant: &Plant, lp: &Loop, rep: &RobustReport) -> Option<String> {
    let sp = lp.sp.as_deref()?;
    let app = plant.file.mpc.iter().find(|a| a.mv.iter().any(|m| m.sp == sp))?;
    let j = frame.column(&app.status)?;
    let on = |k: usize| frame.valid[j][k] && frame.columns[j][k] != 0.0;
    let hit: Vec<String> = rep
        .propositions
        .iter()
        .filter_map(|p| {
            let samples: Vec<usize> = p.alarms.iter().flat_map(|a| a.start_sample..=a.end_sample).filter(|&k| k < frame.len).collect();
            let share = samples.iter().filter(|&&k| on(k)).count() as f64 / samples.len().max(1) as f64;
            (!samples.is_empty() && share > 0.5).then(|| {
                format!(
                    "{} ({:.0} % of its alarm samples)",
                    p.method.replace("proposition_", "proposition ").replace('_', "."),
                    100.0 * share
                )
            })
        })
        .collect();
    (!hit.is_empty()).then(|| {
        format!(
            "{} alarms while MPC {} moves the set point {sp}: the propositions assume r independent of the disturbance, which a set point moved by an MPC in response to the disturbances is not, so these alarms may not mean a model change (a documented limit); validate an MPC-off stretch to tell",
            hit.join(", "),
            app.name
        )
    })
}

/// Ĝ from {u, y} of the reference period: ARX orders and delay by BIC over
/// na, nb ∈ [1, 3] and nk ∈ [1, max delay], then a Box–Jenkins fit
/// B/F (nb, nf = na, nk) with first-order noise, which is consistent in
/// closed loop when the noise model is flexible enough (the direct method).
fn identify(y: &[f64], u: Option<&[f64]>, o: &ValidationOptions) -> Result<Tf> {
    let u = u.ok_or_else(|| Error::BadOption { option: "identify", detail: "no op tag".into() })?;
    let max_nk = o.identify_max_delay.unwrap_or(30).max(1);
    let sel = select_arx(y, &[u], &OrderGrid::new([1, 3], [1, 3], [1, max_nk]), Criterion::Bic)?;
    let (na, nb, nk) = (sel.best.na, sel.best.nb[0], sel.best.nk[0]);
    let pem = fit_pem(y, &[u], &PemOrders::bj(nb, 1, 1, na, nk), &PemOptions::default())?;
    Ok(pem.g[0].clone())
}

fn plant_error(loop_name: &str, what: &str, name: &str, e: Error) -> Error {
    Error::Plant { key: format!("loops.{loop_name}.{what}"), detail: format!("{name}: {e}") }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_reference_is_the_first_quarter() {
        assert_eq!(default_reference(4000), 0..1000);
        assert_eq!(default_reference(2), 0..1);
    }
}
