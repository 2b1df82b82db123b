//! The plant file a simulation emits: the plant description an engineer
//! would write for the simulated unit, with the true models.
//!
//! - `loops`: one per regulatory loop, with `model = "G_<LOOP>"` (op → pv),
//!   `controller = "C_<LOOP>"` and, when the loop has white noise through
//!   N(q), `noise_model = "N_<LOOP>"`;
//! - `edges`: the direct interactions of the control-loop digraph (§3.5.1):
//!   A → B when A's valve reaches B's pv through the simulated couplings
//!   without passing through another controller's output;
//! - `mpc`: each supervisor with its MVs, CVs, FFs, limit and LP-target
//!   tags, and model entries for every MV/FF → CV pair it models;
//! - `models`: `discrete_tf` models. Continuous models are discretised by
//!   ZOH at the **log** period (dead time rounded to whole log samples,
//!   `period_s` set); discrete ones keep the simulation step as `period_s`.
//!   Couplings are `G_<FROM>_<op|pv>_<TO>`. An MPC model of a CV that is its
//!   MV loop's own pv is `G_<APP>_<CV>_<MV>`, a unit gain with one sample of
//!   delay (the loop is assumed to track its set point);
//! - `controllers`: `pid` with the simulated Kc, Ti, Td;
//! - each open-loop system ([`super::system`]) as an MPC application of its
//!   name with status `<name>.on`, MVs `u1…` (set point `<name>.u<i>`), CVs
//!   `y1…` (pv `<name>.y<i>`), no limits or LP targets, control interval =
//!   log period, horizon 1, and `state_space = "SS_<name>"`: the nominal
//!   A, B, C (before any change) at the log period, for the parity-space
//!   mismatch test (ch. 4).

use std::collections::{BTreeMap, BTreeSet, VecDeque};

use super::process;
use super::run::{Dst, MpcModel, Src, links, mpc_model};
use super::scenario::Scenario;
use crate::error::Result;
use crate::model::continuous::DeadTime;
use crate::plant::{Controller, Cv, Edge, Ff, Limit, Loop, ModeCodes, Model, ModelEntry, MpcApp, Mv, Plant, PlantFile, TagMeta};

/// Model name of a coupling.
pub(crate) fn coupling_model_name(from: &str, to: &str) -> String {
    format!("G_{}_{}", from.replace('.', "_"), to)
}

fn discrete(model: &Model, s: &Scenario) -> Result<Model> {
    let (g, period) = if model.is_continuous() {
        (model.discretise(s.period_s, DeadTime::WholeSteps)?, s.period_s)
    } else {
        (process::at_step(model, s.step_s()), s.step_s())
    };
    Ok(Model::DiscreteTf { num: g.num().to_vec(), den: g.den().to_vec(), delay: g.delay(), period_s: Some(period) })
}

/// The disturbance model N(q) of a CV at the log period, when its
/// disturbances are white noise and/or a random walk (the ones with an exact
/// ARIMA form): white alone gives N = 1, a walk alone 1/(1 − q⁻¹), both the
/// IMA(1,1) (1 − θ q⁻¹)/(1 − q⁻¹) with θ/(1 + θ²) = σ_w²/(m σ_r² + 2σ_w²)
/// (m simulation steps per sample). Anything else (coloured noise, sines,
/// steps): none, and the audit assumes its default.
fn cv_noise_model(ds: &[super::disturbance::Disturbance], s: &Scenario) -> Option<Model> {
    use super::disturbance::Disturbance;
    let (mut w2, mut r2) = (0.0, 0.0);
    for d in ds {
        match d {
            Disturbance::White { sigma, num: None, den: None, from_s, to_s: None } if *from_s == 0.0 => w2 += sigma * sigma,
            Disturbance::RandomWalk { sigma, from_s, to_s: None } if *from_s == 0.0 => r2 += sigma * sigma * s.steps_per_sample() as f64,
            _ => return None,
        }
    }
    let period_s = Some(s.period_s);
    let model = |num: Vec<f64>, den: Vec<f64>| Model::DiscreteTf { num, den, delay: 0, period_s };
    match (w2 > 0.0, r2 > 0.0) {
        (true, false) => Some(model(vec![1.0], vec![1.0])),
        (false, true) => Some(model(vec![1.0], vec![1.0, -1.0])),
        (true, true) => {
            let rho = w2 / (r2 + 2.0 * w2);
            let theta = (1.0 - (1.0 - 4.0 * rho * rho).sqrt()) / (2.0 * rho);
            Some(model(vec![1.0, -theta], vec![1.0, -1.0]))
        }
        (false, false) => None,
    }
}

/// Direct-interaction edges (§3.5.1) between loops, as (from, to) loop
/// indices, sorted.
pub(crate) fn edges(s: &Scenario) -> Vec<(usize, usize)> {
    let (nl, nm) = (s.loops.len(), s.measurements.len());
    // Nodes: valve i = i, loop output i = nl + i, measurement m = 2nl + m.
    let node_src = |x: Src| match x {
        Src::Valve(i) => i,
        Src::LoopPv(i) => nl + i,
        Src::Meas(m) => 2 * nl + m,
    };
    let node_dst = |x: Dst| match x {
        Dst::Loop(i) => nl + i,
        Dst::Meas(m) => 2 * nl + m,
    };
    let mut adj = vec![Vec::new(); 2 * nl + nm];
    for (src, dst, _) in links(s) {
        adj[node_src(src)].push(node_dst(dst));
    }
    let mut out = BTreeSet::new();
    for a in 0..nl {
        let mut seen = vec![false; adj.len()];
        let mut queue = VecDeque::from([a]);
        seen[a] = true;
        while let Some(n) = queue.pop_front() {
            for &m in &adj[n] {
                if !seen[m] {
                    seen[m] = true;
                    queue.push_back(m);
                }
            }
        }
        for b in (0..nl).filter(|&b| b != a && seen[nl + b]) {
            out.insert((a, b));
        }
    }
    out.into_iter().collect()
}

/// Loops reachable from loop `a` in the digraph of `edges` (transitive
/// closure, §3.4), excluding `a`.
pub(crate) fn reachable(edges: &[(usize, usize)], a: usize, n: usize) -> Vec<usize> {
    let mut seen = vec![false; n];
    let mut queue = VecDeque::from([a]);
    while let Some(x) = queue.pop_front() {
        for &(f, t) in edges {
            if f == x && !seen[t] {
                seen[t] = true;
                queue.push_back(t);
            }
        }
    }
    (0..n).filter(|&b| b != a && seen[b]).collect()
}

/// Build the plant file and check it with [`Plant::from_file`] and
/// [`Plant::check_tags`] against the logged tags.
///
/// # Errors
/// Whatever the plant validation reports (a simulator bug if it happens).
pub(crate) fn plant_file(s: &Scenario) -> Result<PlantFile> {
    let mut tags = BTreeMap::new();
    let mut models = BTreeMap::new();
    let mut controllers = BTreeMap::new();
    let meta = |unit: Option<&str>, range: Option<[f64; 2]>, d: String| TagMeta {
        unit: unit.map(str::to_string),
        range,
        description: Some(d),
        hold: None,
    };
    let mut loops = Vec::new();
    for l in &s.loops {
        let n = &l.name;
        let what = l.description.clone().unwrap_or_else(|| format!("loop {n}"));
        tags.insert(format!("{n}.pv"), meta(l.pv_unit.as_deref(), l.pv_range, format!("{what}: process value")));
        tags.insert(format!("{n}.sp"), meta(l.pv_unit.as_deref(), l.pv_range, format!("{what}: set point")));
        tags.insert(format!("{n}.op"), meta(Some("%"), Some([l.pid.op_lo, l.pid.op_hi]), format!("{what}: controller output")));
        tags.insert(format!("{n}.mode"), meta(None, None, format!("{what}: mode (0 manual, 1 auto, 2 cascade)")));
        models.insert(format!("G_{n}"), discrete(&l.model, s)?);
        controllers.insert(format!("C_{n}"), Controller::Pid { kc: l.pid.kc, ti_s: l.pid.ti_s, td_s: l.pid.td_s });
        let noise = l.disturbances.iter().find_map(|d| d.noise_model());
        if let Some((num, den)) = &noise {
            models.insert(format!("N_{n}"), Model::DiscreteTf { num: num.clone(), den: den.clone(), delay: 0, period_s: Some(s.step_s()) });
        }
        loops.push(Loop {
            name: n.clone(),
            unit: l.unit.clone(),
            pv: format!("{n}.pv"),
            op: Some(format!("{n}.op")),
            sp: Some(format!("{n}.sp")),
            mode: Some(format!("{n}.mode")),
            mode_codes: ModeCodes::default(),
            model: Some(format!("G_{n}")),
            noise_model: noise.map(|_| format!("N_{n}")),
            controller: Some(format!("C_{n}")),
            alike: l.alike.clone(),
            kind: None,
            integrating: None,
        });
    }
    for m in &s.measurements {
        let what = m.description.clone().unwrap_or_else(|| format!("measurement {}", m.name));
        tags.insert(m.tag(), meta(m.eng_unit.as_deref(), m.range, what));
    }
    for c in &s.couplings {
        models.insert(coupling_model_name(&c.from, &c.to), discrete(&c.model, s)?);
    }
    let unit_of = |signal: &str| -> (Option<String>, Option<[f64; 2]>) {
        if let Some(i) = s.loop_index(signal) {
            (s.loops[i].pv_unit.clone(), s.loops[i].pv_range)
        } else if let Some(i) = s.measurement_index(signal) {
            (s.measurements[i].eng_unit.clone(), s.measurements[i].range)
        } else {
            (None, None)
        }
    };
    let signal_tag = |signal: &str| -> String {
        match s.measurement_index(signal) {
            Some(i) => s.measurements[i].tag(),
            None => format!("{signal}.pv"),
        }
    };
    let mut mpc = Vec::new();
    for app in &s.mpc {
        let a = &app.name;
        tags.insert(format!("{a}.on"), meta(None, None, format!("MPC {a}: 1 while on")));
        let mut entries = Vec::new();
        let mut mv = Vec::new();
        for m in &app.mv {
            let (unit, range) = unit_of(&m.loop_name);
            for (t, d) in [("lp", "LP target"), ("hi", "high limit"), ("lo", "low limit")] {
                tags.insert(format!("{a}.{}.{t}", m.name), meta(unit.as_deref(), range, format!("MPC {a} MV {}: {d}", m.name)));
            }
            mv.push(Mv {
                name: m.name.clone(),
                sp: format!("{}.sp", m.loop_name),
                lp_target: Some(format!("{a}.{}.lp", m.name)),
                high: Some(Limit::Tag(format!("{a}.{}.hi", m.name))),
                low: Some(Limit::Tag(format!("{a}.{}.lo", m.name))),
                cost_action: m.cost_action,
            });
        }
        let mut cv = Vec::new();
        for c in &app.cv {
            let (unit, range) = unit_of(&c.signal);
            tags.insert(format!("{a}.{}.lp", c.name), meta(unit.as_deref(), range, format!("MPC {a} CV {}: LP target", c.name)));
            if c.hi.is_some() {
                tags.insert(format!("{a}.{}.hi", c.name), meta(unit.as_deref(), range, format!("MPC {a} CV {}: high limit", c.name)));
            }
            if c.lo.is_some() {
                tags.insert(format!("{a}.{}.lo", c.name), meta(unit.as_deref(), range, format!("MPC {a} CV {}: low limit", c.name)));
            }
            cv.push(Cv {
                name: c.name.clone(),
                pv: signal_tag(&c.signal),
                lp_target: Some(format!("{a}.{}.lp", c.name)),
                high: c.hi.map(|_| Limit::Tag(format!("{a}.{}.hi", c.name))),
                low: c.lo.map(|_| Limit::Tag(format!("{a}.{}.lo", c.name))),
                rank: c.rank,
                objective: c.objective,
                noise_model: s.measurement_index(&c.signal).and_then(|i| cv_noise_model(&s.measurements[i].disturbances, s)).map(|m| {
                    let name = format!("N_{a}_{}", c.name);
                    models.insert(name.clone(), m);
                    name
                }),
            });
            let inputs = app
                .mv
                .iter()
                .map(|m| (m.name.as_str(), m.loop_name.as_str(), true))
                .chain(app.ff.iter().map(|f| (f.name.as_str(), f.signal.as_str(), false)));
            for (input, from, is_mv) in inputs {
                let name = match mpc_model(s, from, &c.signal, is_mv) {
                    Some(MpcModel::Coupling(i, _)) => coupling_model_name(&s.couplings[i].from, &s.couplings[i].to),
                    Some(MpcModel::Unit) => {
                        let name = format!("G_{a}_{}_{input}", c.name);
                        models.insert(
                            name.clone(),
                            Model::DiscreteTf { num: vec![1.0], den: vec![1.0], delay: 1, period_s: Some(s.period_s) },
                        );
                        name
                    }
                    None => continue,
                };
                entries.push(ModelEntry { cv: c.name.clone(), input: input.to_string(), model: name });
            }
        }
        let ff = app.ff.iter().map(|f| Ff { name: f.name.clone(), tag: signal_tag(&f.signal) }).collect();
        mpc.push(MpcApp {
            name: a.clone(),
            status: format!("{a}.on"),
            control_interval_s: app.control_interval_s,
            prediction_horizon: app.prediction_horizon,
            mv,
            cv,
            ff,
            models: entries,
            state_space: None,
            reference: None,
        });
    }
    for y in &s.systems {
        let n = &y.name;
        let what = y.description.clone().unwrap_or_else(|| format!("system {n}"));
        let mv = (0..y.n_inputs())
            .map(|i| {
                let r = &y.inputs[i];
                let d = format!("{what}: input {} (random binary ±{}, clock {} s)", i + 1, r.amplitude, r.clock_s);
                tags.insert(y.input_tag(i), meta(None, None, d));
                Mv { name: format!("u{}", i + 1), sp: y.input_tag(i), ..Default::default() }
            })
            .collect();
        let cv = (0..y.n_outputs())
            .map(|i| {
                tags.insert(y.output_tag(i), meta(None, None, format!("{what}: output {}", i + 1)));
                Cv { name: format!("y{}", i + 1), pv: y.output_tag(i), ..Default::default() }
            })
            .collect();
        tags.insert(y.status_tag(), meta(None, None, format!("{what}: 1 (status of application {n})")));
        let model = format!("SS_{n}");
        models.insert(
            model.clone(),
            Model::StateSpace { a: y.a.clone(), b: y.b.clone(), c: y.c.clone(), d: None, period_s: Some(s.period_s) },
        );
        mpc.push(MpcApp {
            name: n.clone(),
            status: y.status_tag(),
            control_interval_s: s.period_s,
            prediction_horizon: 1,
            mv,
            cv,
            ff: Vec::new(),
            models: Vec::new(),
            state_space: Some(model),
            reference: y.reference_s.map(|[a, b]| {
                let at = |t: f64| crate::frame::rfc3339(s.start_ns() + (t * 1e9).round() as i64);
                format!("{}..{}", at(a), at(b))
            }),
        });
    }
    let edges = edges(s).into_iter().map(|(a, b)| Edge { from: s.loops[a].name.clone(), to: s.loops[b].name.clone() }).collect();
    let file = PlantFile {
        name: Some(s.name.clone()),
        period_s: Some(s.period_s),
        tags,
        loops,
        edges,
        digraph: Default::default(),
        mpc,
        models,
        controllers,
    };
    let plant = Plant::from_file(file)?;
    plant.check_tags(&s.tags())?;
    Ok(plant.file)
}
