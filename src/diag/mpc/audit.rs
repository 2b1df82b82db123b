//! The whole audit over a frame: every statistic of ch. 7 for each MPC
//! application, for the whole log and per calendar window, the regulatory
//! layer, re-identification, and the summary findings. Pure: a frame and a
//! plant in, an [`AuditReport`] out.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::cause::{self, CauseCv, CauseOptions, TimeBase, Watched};
use super::fit::{self, CvModel, FitSpan, VerdictOptions};
use super::limits::{self, LimitOptions, LimitSeries, Signal, Variable};
use super::regulatory::{self, LoopSignals, RegulatoryOptions};
use super::reident::{self, ReidentInput, ReidentOptions};
use super::report::*;
use crate::error::{Error, Result};
use crate::frame::{TagFrame, bridge_gaps, human_duration};
use crate::model::continuous::DeadTime;
use crate::model::tf::Tf;
use crate::plant::{CostAction, Limit, MpcApp, Plant};
use crate::segment::{Calendar, WindowSpec, service_factor, windows};

/// Options of the audit. Defaults in the field docs; a TOML file with these
/// sections is `--options`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct AuditOptions {
    /// Calendar windows of the trends. Default ISO weeks.
    #[serde(skip)]
    pub calendar: Calendar,
    /// The commissioning / step-test period, for the initial model quality.
    #[serde(skip)]
    pub step_test: Option<Range<usize>>,
    /// The span re-identified; default: the last `reident_last_s` of the
    /// log, MPC on and off alike (routine data, §7.7: the KHU's last week).
    #[serde(skip)]
    pub reident_span: Option<Range<usize>>,
    /// Length of the default re-identification span, s. Default 604 800 (a week).
    pub reident_last_s: f64,
    /// Whether to re-identify at all. Default true.
    pub reidentify: bool,
    /// Limits, violations, variance.
    pub limits: LimitOptions,
    /// Cause and effect.
    pub cause: CauseOptions,
    /// Regulatory KPIs.
    pub regulatory: RegulatoryOptions,
    /// Reading of the fits.
    pub verdict: VerdictOptions,
    /// Re-identification.
    pub identification: ReidentOptions,
    /// Largest share of a span an MV/FF input may be missing (bridged by
    /// straight lines) for the fits to be computed. Default 0.1.
    pub max_fill: f64,
    /// A model index below this is a warning finding, %. Default 30.
    pub low_model_index_pct: f64,
    /// A service factor below this is a warning finding, %. Default 50.
    pub low_service_factor_pct: f64,
    /// A CV out of limits longer than this share of MPC-on time is a
    /// finding, %: an alarm when its average violation also exceeds
    /// `violation_alarm_pct`. Default 5.
    pub out_of_limits_pct: f64,
    /// Default 5 (% of the operating range).
    pub violation_alarm_pct: f64,
}

impl Default for AuditOptions {
    fn default() -> Self {
        AuditOptions {
            calendar: Calendar::Week,
            step_test: None,
            reident_span: None,
            reidentify: true,
            reident_last_s: 604_800.0,
            limits: LimitOptions::default(),
            cause: CauseOptions::default(),
            regulatory: RegulatoryOptions::default(),
            verdict: VerdictOptions::default(),
            identification: ReidentOptions::default(),
            max_fill: 0.1,
            low_model_index_pct: 30.0,
            low_service_factor_pct: 50.0,
            out_of_limits_pct: 5.0,
            violation_alarm_pct: 5.0,
        }
    }
}

impl AuditOptions {
    /// Check every value.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the field.
    pub fn validate(&self) -> Result<()> {
        self.limits.validate()?;
        self.cause.validate()?;
        self.regulatory.validate()?;
        self.identification.validate()?;
        if !(self.reident_last_s.is_finite() && self.reident_last_s > 0.0) {
            return Err(Error::BadOption {
                option: "reident_last_s",
                detail: format!("{} must be a positive number of seconds", self.reident_last_s),
            });
        }
        if !(0.0..=1.0).contains(&self.max_fill) {
            return Err(Error::BadOption { option: "max_fill", detail: format!("{} must be in [0, 1]", self.max_fill) });
        }
        Ok(())
    }
}

/// A signal of the frame by tag.
fn signal<'a>(frame: &'a TagFrame, tag: &str, key: &str) -> Result<Signal<'a>> {
    let j = frame.column(tag).ok_or_else(|| Error::Plant {
        key: key.to_string(),
        detail: format!("tag '{tag}' is not in the log (or not selected); check the name or the --tags selection"),
    })?;
    Ok(Signal { value: &frame.columns[j], valid: &frame.valid[j] })
}

fn limit<'a>(frame: &'a TagFrame, l: &Option<Limit>, key: &str) -> Result<LimitSeries<'a>> {
    Ok(match l {
        None => LimitSeries::None,
        Some(Limit::Const(c)) => LimitSeries::Const(*c),
        Some(Limit::Tag(t)) => LimitSeries::Tag(signal(frame, t, key)?),
    })
}

/// An application's signals, resolved once.
struct AppSignals<'a> {
    on: Vec<bool>,
    known: Vec<bool>,
    mvs: Vec<Variable<'a>>,
    cvs: Vec<Variable<'a>>,
    ffs: Vec<Signal<'a>>,
    ff_ranges: Vec<Option<f64>>,
}

fn resolve<'a>(frame: &'a TagFrame, plant: &Plant, a: usize, app: &MpcApp) -> Result<AppSignals<'a>> {
    if app.status.is_empty() {
        return Err(Error::Plant {
            key: format!("mpc[{a}]"),
            detail: format!(
                "the audit needs MPC {}'s status tag (non-zero while the MPC is on): add `status = \"…\"` to its [[mpc]] entry",
                app.name
            ),
        });
    }
    let status = signal(frame, &app.status, &format!("mpc[{a}].status"))?;
    let known: Vec<bool> = (0..frame.len).map(|t| status.at(t).is_some()).collect();
    let on: Vec<bool> = (0..frame.len).map(|t| status.at(t).is_some_and(|v| v != 0.0)).collect();
    let mut mvs = Vec::new();
    for (i, mv) in app.mv.iter().enumerate() {
        let key = format!("mpc[{a}].mv[{i}]");
        let value = signal(frame, &mv.sp, &format!("{key}.sp"))?;
        let lp = match &mv.lp_target {
            Some(t) => signal(frame, t, &format!("{key}.lp_target"))?,
            None => value,
        };
        mvs.push(Variable {
            value,
            lp: Some(lp),
            high: limit(frame, &mv.high, &format!("{key}.high"))?,
            low: limit(frame, &mv.low, &format!("{key}.low"))?,
            tag_range: plant.file.tag_range(&mv.sp),
        });
    }
    let mut cvs = Vec::new();
    for (i, cv) in app.cv.iter().enumerate() {
        let key = format!("mpc[{a}].cv[{i}]");
        cvs.push(Variable {
            value: signal(frame, &cv.pv, &format!("{key}.pv"))?,
            lp: cv.lp_target.as_deref().map(|t| signal(frame, t, &format!("{key}.lp_target"))).transpose()?,
            high: limit(frame, &cv.high, &format!("{key}.high"))?,
            low: limit(frame, &cv.low, &format!("{key}.low"))?,
            tag_range: plant.file.tag_range(&cv.pv),
        });
    }
    let ffs = app.ff.iter().enumerate().map(|(i, f)| signal(frame, &f.tag, &format!("mpc[{a}].ff[{i}].tag"))).collect::<Result<_>>()?;
    let ff_ranges = app.ff.iter().map(|f| plant.file.tag_range(&f.tag).map(|[l, h]| h - l).filter(|r| *r > 0.0)).collect();
    Ok(AppSignals { on, known, mvs, cvs, ffs, ff_ranges })
}

/// Inputs of the fits (MV set points then FFs), bridged over gaps, with the
/// validity of each sample.
struct Inputs {
    series: Vec<Vec<f64>>,
    valid: Vec<Vec<bool>>,
    names: Vec<String>,
    tags: Vec<String>,
}

fn inputs(app: &MpcApp, s: &AppSignals<'_>) -> Inputs {
    let sigs: Vec<Signal<'_>> = s.mvs.iter().map(|v| v.value).chain(s.ffs.iter().copied()).collect();
    let series = sigs
        .iter()
        .map(|g| {
            let valid: Vec<bool> = (0..g.value.len()).map(|t| g.at(t).is_some()).collect();
            bridge_gaps(g.value, &valid).map_or_else(|| vec![0.0; g.value.len()], |b| b.0)
        })
        .collect();
    let valid = sigs.iter().map(|g| (0..g.value.len()).map(|t| g.at(t).is_some()).collect()).collect();
    let names = app.mv.iter().map(|m| m.name.clone()).chain(app.ff.iter().map(|f| f.name.clone())).collect();
    let tags = app.mv.iter().map(|m| m.sp.clone()).chain(app.ff.iter().map(|f| f.tag.clone())).collect();
    Inputs { series, valid, names, tags }
}

/// The model of every CV at the frame's period; `Err` per CV with the reason.
fn models(plant: &Plant, app: &MpcApp, period_s: f64) -> Vec<std::result::Result<CvModel, String>> {
    let names: Vec<&str> = app.mv.iter().map(|m| m.name.as_str()).chain(app.ff.iter().map(|f| f.name.as_str())).collect();
    app.cv
        .iter()
        .map(|cv| {
            let mut inputs = vec![None; names.len()];
            for e in app.models.iter().filter(|e| e.cv == cv.name) {
                let j = names.iter().position(|n| *n == e.input).expect("validated plant");
                let g = plant.file.models[&e.model]
                    .discretise(period_s, DeadTime::Exact)
                    .map_err(|err| format!("model '{}': {err}", e.model))?;
                inputs[j] = Some(g);
            }
            if inputs.iter().all(Option::is_none) {
                return Err(format!("no model for {} in [[mpc.models]]; add its entries to assess the model", cv.name));
            }
            let noise = match &cv.noise_model {
                Some(m) => {
                    Some(plant.file.models[m].discretise(period_s, DeadTime::Exact).map_err(|err| format!("noise model '{m}': {err}"))?)
                }
                None => None,
            };
            Ok(CvModel { inputs, noise })
        })
        .collect()
}

/// The MPC's models of `app` at `b` log periods, for re-identification at the
/// control interval: each channel discretised at the interval from the plant
/// file, or, for a model that is discrete at the log period (the form
/// `simulate` writes), its held-input equivalent: the fine model's step
/// response sampled every `b` samples as a FIR, exact for moves at interval
/// boundaries, kept until it has settled to 1e-6 of its gain. A discrete model
/// that does not settle within 20 000 samples (integrating) has no
/// equivalent: `None`, so it is re-identified without a comparison.
fn models_at_interval(
    plant: &Plant,
    app: &MpcApp,
    fine: &[std::result::Result<CvModel, String>],
    period_s: f64,
    b: usize,
) -> Vec<Vec<Option<Tf>>> {
    let names: Vec<&str> = app.mv.iter().map(|m| m.name.as_str()).chain(app.ff.iter().map(|f| f.name.as_str())).collect();
    app.cv
        .iter()
        .zip(fine)
        .map(|(cv, fine)| {
            let mut inputs = vec![None; names.len()];
            let Ok(fine) = fine else { return inputs };
            for e in app.models.iter().filter(|e| e.cv == cv.name) {
                let j = names.iter().position(|n| *n == e.input).expect("validated plant");
                inputs[j] = plant.file.models[&e.model]
                    .discretise(period_s * b as f64, DeadTime::Exact)
                    .ok()
                    .or_else(|| fine.inputs[j].as_ref().and_then(|g| held(g, b)));
            }
            inputs
        })
        .collect()
}

/// `g` with its input held for `b` samples, seen every `b` samples (see
/// [`models_at_interval`]); `None` when its step response does not settle.
fn held(g: &Tf, b: usize) -> Option<Tf> {
    const CAP: usize = 20_000;
    let s = g.step(CAP);
    let fin = *s.last()?;
    let tol = 1e-6 * fin.abs().max(1e-300);
    let settle = s.iter().rposition(|v| (v - fin).abs() > tol).map_or(0, |k| k + 1);
    if settle >= CAP - b {
        return None;
    }
    let coarse: Vec<f64> = (0..=settle.div_ceil(b) + 1).map(|n| s[(n * b).min(CAP - 1)]).collect();
    let num: Vec<f64> = coarse.iter().enumerate().map(|(n, v)| v - if n == 0 { 0.0 } else { coarse[n - 1] }).collect();
    Tf::new(num, vec![1.0], 0).ok()
}

/// Samples for a step response of `g` to settle within 1 % (capped).
fn settling(g: &Tf, cap: usize) -> usize {
    let s = g.step(cap);
    let fin = *s.last().unwrap_or(&0.0);
    let tol = 0.01 * fin.abs().max(1e-300);
    s.iter().rposition(|v| (v - fin).abs() > tol).map_or(0, |k| k + 1)
}

/// The audit (module docs).
///
/// # Errors
/// [`Error::Plant`] when a tag the plant names is not in the frame;
/// [`Error::BadOption`] for invalid options.
pub fn analyse(frame: &TagFrame, plant: &Plant, o: &AuditOptions) -> Result<AuditReport> {
    o.validate()?;
    let mut report = AuditReport::default();
    let wins = windows(frame, &WindowSpec::Calendar(o.calendar), None);
    report.windows = wins.iter().map(|w| WindowInfo { label: w.label.clone(), start_sample: w.start, end_sample: w.end }).collect();
    let period_s = frame.period_secs();
    for (a, app) in plant.file.mpc.iter().enumerate() {
        let s = resolve(frame, plant, a, app)?;
        let ins = inputs(app, &s);
        let cv_models = models(plant, app, period_s);
        for (cv, m) in app.cv.iter().zip(&cv_models) {
            if let Err(reason) = m {
                report.skipped.push(Skipped { what: format!("{}/{} model fits", app.name, cv.name), reason: reason.clone() });
            }
        }
        let spi = ((app.control_interval_s / period_s).round() as usize).max(1);
        let settle = cv_models.iter().flatten().flat_map(|m| m.inputs.iter().flatten()).map(|g| settling(g, 20_000)).max().unwrap_or(0);
        let warmup = (app.prediction_horizon * spi).max(settle);
        let ctx = Ctx { frame, app, s: &s, ins: &ins, models: &cv_models, spi, warmup, o };
        let sf = service_factor(&app.name, &app.status, &s.on, &off_mask(&s), period_s);
        let (mvs, cvs) = ctx.scope(0..frame.len);
        let mut windows_out = Vec::new();
        for w in &wins {
            let on: Vec<bool> = s.on[w.start..w.end].to_vec();
            let off: Vec<bool> = off_mask(&s)[w.start..w.end].to_vec();
            let wsf = service_factor(&app.name, &app.status, &on, &off, period_s);
            let (mvs, cvs) = ctx.scope(w.start..w.end);
            windows_out.push(AppWindow {
                label: w.label.clone(),
                start_sample: w.start,
                end_sample: w.end,
                service_factor_pct: wsf.service_factor_pct,
                longest_on_s: wsf.longest_on_s,
                mvs,
                cvs,
            });
        }
        let step_test = o.step_test.clone().map(|r| StepTestQuality {
            start_sample: r.start,
            end_sample: r.end,
            cvs: app
                .cv
                .iter()
                .enumerate()
                .map(|(i, cv)| CvModelQuality { name: cv.name.clone(), tag: cv.pv.clone(), model: ctx.fits(i, r.clone()) })
                .collect(),
        });
        let episodes = ctx.episodes();
        let reident = if o.reidentify { ctx.reidentify(plant, &mut report.skipped) } else { Vec::new() };
        report.apps.push(AppAudit {
            app: app.name.clone(),
            status_tag: app.status.clone(),
            service_factor_pct: sf.service_factor_pct,
            service_factor_known_pct: sf.service_factor_known_pct,
            longest_on_s: sf.longest_on_s,
            longest_on: sf.longest_on_start.map(|st| SampleSpan { start_sample: st, end_sample: st + sf.longest_on_samples }),
            on_samples: sf.on_samples,
            off_samples: sf.off_samples,
            prediction_horizon: app.prediction_horizon,
            samples_per_interval: spi,
            mvs,
            cvs,
            windows: windows_out,
            step_test,
            episodes,
            reident,
        });
    }
    regulatory_layer(frame, plant, o, &mut report);
    report.findings = findings(o, &report);
    Ok(report)
}

fn off_mask(s: &AppSignals<'_>) -> Vec<bool> {
    s.known.iter().zip(&s.on).map(|(k, o)| *k && !o).collect()
}

struct Ctx<'a> {
    frame: &'a TagFrame,
    app: &'a MpcApp,
    s: &'a AppSignals<'a>,
    ins: &'a Inputs,
    models: &'a [std::result::Result<CvModel, String>],
    spi: usize,
    warmup: usize,
    o: &'a AuditOptions,
}

impl Ctx<'_> {
    /// MV and CV statistics over `span`.
    fn scope(&self, span: Range<usize>) -> (Vec<MvStats>, Vec<CvStats>) {
        let tol = self.o.limits.tolerance_pct;
        let mvs = self
            .app
            .mv
            .iter()
            .zip(&self.s.mvs)
            .map(|(mv, v)| {
                let act = limits::activation(v, &self.s.on, span.clone(), tol);
                let pushed = match mv.cost_action {
                    CostAction::Maximize => act.high_pct(),
                    CostAction::Minimize => act.low_pct(),
                    CostAction::None => None,
                };
                MvStats {
                    name: mv.name.clone(),
                    tag: mv.sp.clone(),
                    lp_tag: mv.lp_target.clone(),
                    cost_action: mv.cost_action,
                    on_samples: act.samples,
                    high_limit_activation_pct: act.high_pct(),
                    low_limit_activation_pct: act.low_pct(),
                    free_pct: act.free_pct(),
                    stuck_at_limit: pushed.is_some_and(|p| p >= self.o.limits.stuck_pct),
                }
            })
            .collect();
        let cvs = self
            .app
            .cv
            .iter()
            .zip(&self.s.cvs)
            .enumerate()
            .map(|(i, (cv, v))| {
                let act = limits::activation(v, &self.s.on, span.clone(), tol);
                let viol = limits::violations(v, &self.s.on, span.clone());
                let block = (self.o.limits.variance_block_s / self.frame.period_secs()).round() as usize;
                let var = limits::variance_on_off(v.value, &self.s.on, &self.s.known, span.clone(), block);
                CvStats {
                    name: cv.name.clone(),
                    tag: cv.pv.clone(),
                    lp_tag: cv.lp_target.clone(),
                    rank: cv.rank,
                    objective: cv.objective,
                    on_samples: viol.samples,
                    high_limit_activation_pct: act.high_pct(),
                    low_limit_activation_pct: act.low_pct(),
                    lp_out_of_limits_pct: act.beyond_pct(),
                    out_of_limits_pct: viol.out_pct(),
                    average_violation_pct: viol.average_pct(),
                    average_violation_all_pct: viol.average_all_pct(),
                    peak_violation_pct: viol.peak_pct(),
                    operating_range: viol.range,
                    variance_on: var.on,
                    variance_off: var.off,
                    variance_reduction_pct: var.reduction_pct(),
                    variance_reduction_blocked_pct: var.blocked_reduction_pct(),
                    variance_on_blocked: var.blocked_on,
                    variance_off_blocked: var.blocked_off,
                    mean_on: var.mean_on,
                    mean_off: var.mean_off,
                    off_samples: var.off_samples,
                    model: self.fits(i, span.clone()),
                }
            })
            .collect();
        (mvs, cvs)
    }

    /// The fits of CV `i` scored over `span`, simulated from up to `warmup`
    /// samples before it.
    fn fits(&self, i: usize, span: Range<usize>) -> ModelQuality {
        let model = match &self.models[i] {
            Ok(m) => m,
            Err(reason) => return ModelQuality { fit_skipped: Some(reason.clone()), ..ModelQuality::default() },
        };
        let sim_start = span.start.saturating_sub(self.warmup);
        let warm = if span.start >= self.warmup { span.start - sim_start } else { self.warmup };
        let r = sim_start..span.end;
        for (j, g) in model.inputs.iter().enumerate() {
            if g.is_none() {
                continue;
            }
            let missing = self.ins.valid[j][span.clone()].iter().filter(|v| !**v).count();
            if missing as f64 > self.o.max_fill * span.len() as f64 {
                return ModelQuality {
                    fit_skipped: Some(format!(
                        "input {} ({}) is missing for {missing} of {} samples (more than max_fill = {})",
                        self.ins.names[j],
                        self.ins.tags[j],
                        span.len(),
                        self.o.max_fill
                    )),
                    ..ModelQuality::default()
                };
            }
        }
        let y = &self.s.cvs[i].value;
        let yv: Vec<f64> = y.value[r.clone()].to_vec();
        let usable: Vec<bool> = r.clone().map(|t| y.at(t).is_some()).collect();
        let u: Vec<&[f64]> = self.ins.series.iter().map(|x| &x[r.clone()]).collect();
        let fs = FitSpan { horizon: self.app.prediction_horizon, samples_per_interval: self.spi, warmup: warm, usable: &usable };
        fit::quality(&yv, &u, model, &fs, &self.o.verdict)
            .unwrap_or_else(|e| ModelQuality { fit_skipped: Some(e.to_string()), ..ModelQuality::default() })
    }

    fn episodes(&self) -> Vec<ViolationEpisode> {
        let cvs: Vec<CauseCv<'_>> = self
            .app
            .cv
            .iter()
            .zip(&self.s.cvs)
            .map(|(c, v)| CauseCv { name: &c.name, tag: &c.pv, rank: c.rank, var: *v, lp_tag: c.lp_target.as_deref() })
            .collect();
        let mut watched: Vec<Watched<'_>> = self
            .app
            .mv
            .iter()
            .zip(&self.s.mvs)
            .map(|(m, v)| Watched {
                name: &m.name,
                kind: "mv",
                tag: m.lp_target.as_deref().unwrap_or(&m.sp),
                signal: v.lp.unwrap_or(v.value),
                range: (0..self.frame.len).find_map(|t| v.range_at(t)),
            })
            .collect();
        for ((f, s), range) in self.app.ff.iter().zip(&self.s.ffs).zip(&self.s.ff_ranges) {
            watched.push(Watched { name: &f.name, kind: "ff", tag: &f.tag, signal: *s, range: *range });
        }
        let time = TimeBase { start_ns: self.frame.start_ns, period_ns: self.frame.period_ns };
        cause::run(&cvs, &watched, &self.s.on, time, &self.o.cause)
    }

    /// Re-identification of every CV, the CVs in parallel (rayon; each CV's
    /// result depends on its own data only, and they are collected in plant
    /// order, so the output does not depend on the thread count).
    ///
    /// It runs at the application's control interval: a faster log is cut
    /// into blocks of [`Ctx::spi`] samples aligned to the span's start, and
    /// each signal is the mean of its block (a block with any unusable sample
    /// is unusable). The MPC's models are taken to the same interval
    /// ([`models_at_interval`]) for comparison. The MPC acts once per interval, its models and the
    /// identification's delay and order ranges are meant in intervals, and
    /// at 1 s an ARX with a 15-sample delay range cannot see a minute of dead
    /// time; block means rather than every `spi`-th sample keep the noise
    /// that point sampling would alias.
    fn reidentify(&self, plant: &Plant, skipped: &mut Vec<Skipped>) -> Vec<CvReident> {
        use rayon::prelude::*;
        let n = self.frame.len;
        let last = (self.o.reident_last_s / self.frame.period_secs()).round() as usize;
        let span = self.o.reident_span.clone().unwrap_or(n.saturating_sub(last)..n);
        let b = self.spi;
        let blocks = span.len() / b;
        let interval_s = self.frame.period_secs() * b as f64;
        let old_models: Vec<Vec<Option<Tf>>> = if b > 1 {
            models_at_interval(plant, self.app, self.models, self.frame.period_secs(), b)
        } else {
            self.models.iter().map(|m| m.as_ref().map_or_else(|_| vec![None; self.ins.series.len()], |m| m.inputs.clone())).collect()
        };
        // Block means of `x` over the span (b = 1: the span itself).
        let decimate = |x: &[f64]| -> Vec<f64> {
            let x = &x[span.start..span.start + blocks * b];
            if b == 1 { x.to_vec() } else { x.chunks_exact(b).map(|c| c.iter().sum::<f64>() / b as f64).collect() }
        };
        let inputs_valid: Vec<bool> = (span.start..span.start + blocks * b).map(|t| self.ins.valid.iter().all(|v| v[t])).collect();
        let ins: Vec<Vec<f64>> = self.ins.series.iter().map(|u| decimate(u)).collect();
        let results: Vec<Result<CvReident>> = self
            .app
            .cv
            .par_iter()
            .enumerate()
            .map(|(i, cv)| {
                let y = &self.s.cvs[i].value;
                let fine: Vec<bool> = (0..blocks * b).map(|k| y.at(span.start + k).is_some() && inputs_valid[k]).collect();
                let usable: Vec<bool> = fine.chunks_exact(b).map(|c| c.iter().all(|&v| v)).collect();
                let yv = decimate(y.value);
                let old = &old_models[i];
                let inputs: Vec<ReidentInput<'_>> = (0..ins.len())
                    .map(|j| ReidentInput { name: &self.ins.names[j], tag: &self.ins.tags[j], u: &ins[j], old: old[j].clone() })
                    .collect();
                reident::reidentify(&cv.name, &cv.pv, &yv, &inputs, &usable, interval_s, &self.o.identification)
            })
            .collect();
        let mut out = Vec::new();
        for (cv, r) in self.app.cv.iter().zip(results) {
            match r {
                Ok(r) => out.push(r),
                Err(e) => skipped.push(Skipped { what: format!("{}/{} re-identification", self.app.name, cv.name), reason: e.to_string() }),
            }
        }
        out
    }
}

fn regulatory_layer(frame: &TagFrame, plant: &Plant, o: &AuditOptions, report: &mut AuditReport) {
    let period_s = frame.period_secs();
    let sig = |t: &str| frame.column(t).map(|j| Signal { value: &frame.columns[j], valid: &frame.valid[j] });
    for l in &plant.file.loops {
        let Some(pv) = sig(&l.pv) else {
            report.skipped.push(Skipped { what: format!("loop {} KPIs", l.name), reason: format!("pv tag '{}' is not in the log", l.pv) });
            continue;
        };
        let under = plant.file.mpc.iter().find_map(|app| {
            app.mv.iter().find(|m| Some(&m.sp) == l.sp.as_ref()).map(|m| format!("{}/{}", app.name, m.name)).or_else(|| {
                app.cv.iter().find(|c| c.pv == l.pv || Some(&c.pv) == l.op.as_ref()).map(|c| format!("{}/{}", app.name, c.name))
            })
        });
        // The valve: the same assessment as `stiction` and `oscillation` give.
        let valve =
            l.op.as_ref()
                .and_then(|_| crate::diag::stiction::LoopSeries::from_frame(frame, plant, l, 0..frame.len).ok())
                .map(|series| crate::diag::stiction::assess(&series.input(), &crate::diag::stiction::StictionOptions::default()));
        // op's range: the plant file's, else the one the assessment read op
        // on (its unit's, or a fraction of travel), else 0–100.
        let op_range = crate::diag::stiction::OpScale::drawing_range(
            valve.as_ref().map(|a| &a.op_scale),
            l.op.as_deref().and_then(|t| plant.file.tag_range(t)),
        );
        let signals = LoopSignals {
            pv,
            sp: l.sp.as_deref().and_then(sig),
            op: l.op.as_deref().and_then(sig),
            mode: l.mode.as_deref().and_then(sig).map(|m| (m, [l.mode_codes.manual, l.mode_codes.auto, l.mode_codes.cascade])),
            pv_range: plant.file.tag_range(&l.pv).map(|[a, b]| b - a).filter(|r| *r > 0.0),
            op_range: op_range.map_or(100.0, |[a, b]| b - a).max(f64::MIN_POSITIVE),
        };
        let mut k = regulatory::kpis(&l.name, l.unit.as_deref(), under, &signals, 0..frame.len, period_s, &o.regulatory);
        if let Some(a) = valve {
            k.stiction = Some(a.verdict);
            k.stiction_probability = Some(a.probability);
            k.stiction_s_pct = a.s_pct.as_ref().map(|e| e.value).filter(|_| a.percent_of_travel);
            k.stiction_j_pct = a.j_pct.as_ref().map(|e| e.value).filter(|_| a.percent_of_travel);
            k.stiction_reason = a.reasoning.last().cloned();
        }
        report.loops.push(k);
    }
    let mut seen: Vec<(String, String)> = Vec::new();
    for l in &plant.file.loops {
        for other in &l.alike {
            let key = if l.name < *other { (l.name.clone(), other.clone()) } else { (other.clone(), l.name.clone()) };
            if seen.contains(&key) {
                continue;
            }
            seen.push(key);
            let (Some(a), Some(b)) =
                (report.loops.iter().find(|k| k.loop_name == l.name), report.loops.iter().find(|k| k.loop_name == *other))
            else {
                continue;
            };
            report.alike.push(regulatory::compare(a, b, &o.regulatory));
        }
    }
}

fn f1(x: f64) -> String {
    format!("{x:.1}")
}

/// The summary lines, most severe first.
fn findings(o: &AuditOptions, r: &AuditReport) -> Vec<Finding> {
    let mut out = Vec::new();
    let mut push = |severity, topic: &str, app: Option<&str>, subject: &str, text: String| {
        out.push(Finding { severity, topic: topic.into(), app: app.map(Into::into), subject: subject.into(), text });
    };
    for a in &r.apps {
        let app = Some(a.app.as_str());
        let sev = if a.service_factor_pct < o.low_service_factor_pct { Severity::Warning } else { Severity::Info };
        push(
            sev,
            "service",
            app,
            &a.app,
            format!("{} was on {} % of the time; longest stretch {}", a.app, f1(a.service_factor_pct), human_duration(a.longest_on_s)),
        );
        for mv in a.mvs.iter().filter(|m| m.stuck_at_limit) {
            let (side, p) = match mv.cost_action {
                CostAction::Maximize => ("high", mv.high_limit_activation_pct),
                _ => ("low", mv.low_limit_activation_pct),
            };
            push(
                Severity::Warning,
                "limits",
                app,
                &mv.name,
                format!(
                    "{} sits at its {side} limit {} % of MPC-on time (cost action {}): it moves the right way but has no room left for control",
                    mv.name,
                    f1(p.unwrap_or(0.0)),
                    if side == "high" { "maximize" } else { "minimize" }
                ),
            );
        }
        for (i, cv) in a.cvs.iter().enumerate() {
            // A CV without violation statistics (no limits, no MPC-on time)
            // still gets its variance and model findings.
            if let (Some(out_pct), Some(avg)) = (cv.out_of_limits_pct, cv.average_violation_pct)
                && out_pct > o.out_of_limits_pct
            {
                let sev = if avg > o.violation_alarm_pct { Severity::Alarm } else { Severity::Warning };
                push(
                    sev,
                    "violation",
                    app,
                    &cv.name,
                    format!(
                        "{} ({}) out of limits {} % of MPC-on time; average violation {} %, peak {} % of its operating range",
                        cv.name,
                        cv.tag,
                        f1(out_pct),
                        f1(avg),
                        f1(cv.peak_violation_pct.unwrap_or(0.0))
                    ),
                );
            }
            if let Some(vr) = cv.variance_reduction_pct
                && vr < 0.0
            {
                push(
                    Severity::Info,
                    "variance",
                    app,
                    &cv.name,
                    format!(
                        "{}'s variance is {} % higher with the MPC on (rank {}): variability moved there",
                        cv.name,
                        f1(-vr),
                        rank(cv.rank)
                    ),
                );
            }
            match cv.model.model_verdict {
                Some(ModelVerdict::BadModel) => push(
                    Severity::Alarm,
                    "model",
                    app,
                    &cv.name,
                    format!(
                        "{}'s model looks bad: simulation fit {} %, k-step fits fall from {} % to {} % (model index {} %)",
                        cv.name,
                        f1(cv.model.simulation_fit_pct.unwrap_or(0.0)),
                        f1(*cv.model.prediction_fit_pct.first().unwrap_or(&0.0)),
                        f1(*cv.model.prediction_fit_pct.last().unwrap_or(&0.0)),
                        f1(cv.model.model_index_pct.unwrap_or(0.0))
                    ),
                ),
                _ if cv.model.model_index_pct.is_some_and(|m| m < o.low_model_index_pct) => push(
                    Severity::Warning,
                    "model",
                    app,
                    &cv.name,
                    format!("{}'s model index is {} %", cv.name, f1(cv.model.model_index_pct.unwrap_or(0.0))),
                ),
                // With windows that read bad, the trend below says both in one finding.
                Some(ModelVerdict::Disturbance)
                    if !a.windows.iter().any(|w| w.cvs[i].model.model_verdict == Some(ModelVerdict::BadModel)) =>
                {
                    push(
                        Severity::Info,
                        "model",
                        app,
                        &cv.name,
                        format!(
                            "{}: low simulation fit ({} %) with good k-step fits: probably disturbances, not the model",
                            cv.name,
                            f1(cv.model.simulation_fit_pct.unwrap_or(0.0))
                        ),
                    )
                }
                _ => {}
            }
        }
        // The trend: windows where a CV's model reads bad (§7.3.2, Fig. 7.4),
        // and the fall of the model index from the step test or first window.
        for (i, cv) in a.cvs.iter().enumerate() {
            let bad: Vec<(&str, f64)> = a
                .windows
                .iter()
                .filter(|w| w.cvs[i].model.model_verdict == Some(ModelVerdict::BadModel))
                .map(|w| (w.label.as_str(), w.cvs[i].model.simulation_fit_pct.unwrap_or(0.0)))
                .collect();
            let last_bad = a.windows.last().is_some_and(|w| w.cvs[i].model.model_verdict == Some(ModelVerdict::BadModel));
            if !bad.is_empty() && cv.model.model_verdict != Some(ModelVerdict::BadModel) {
                let list: Vec<String> = bad.iter().map(|(l, f)| format!("{l} (simulation fit {} %)", f1(*f))).collect();
                let whole = match cv.model.model_verdict {
                    Some(ModelVerdict::Disturbance) => format!(
                        "; over the whole log its low simulation fit ({} %) with good k-step fits reads as disturbances, not the model",
                        f1(cv.model.simulation_fit_pct.unwrap_or(0.0))
                    ),
                    _ => String::new(),
                };
                push(
                    if last_bad { Severity::Alarm } else { Severity::Warning },
                    "model",
                    app,
                    &cv.name,
                    format!("{}'s model reads bad in {} of {} windows: {}{whole}", cv.name, bad.len(), a.windows.len(), list.join(", ")),
                );
            }
            let initial = a
                .step_test
                .as_ref()
                .map(|s| (&s.cvs[i].model, "the step test"))
                .or_else(|| a.windows.first().map(|w| (&w.cvs[i].model, "the first window")));
            let last = a.windows.last().map(|w| &w.cvs[i].model);
            if let (Some((q0, what)), Some(q1)) = (initial, last)
                && let (Some(m0), Some(m1)) = (q0.model_index_pct, q1.model_index_pct)
                && m0 - m1 > 30.0
            {
                // Less excitation lowers every fit with no model change (Eq. 7.7 divides by the CV's variance).
                let excitation = match (q0.simulated_std, q1.simulated_std) {
                    (Some(s0), Some(s1)) if s1 > 0.0 && s0 / s1 > 2.0 => Some(s0 / s1),
                    _ => None,
                };
                let why = match excitation {
                    Some(r) => {
                        format!("the inputs moved it {r:.1}× less by the model, so this may be less excitation rather than a changed plant")
                    }
                    None => "with comparable excitation: the plant has probably drifted from the model".into(),
                };
                push(
                    Severity::Warning,
                    "model",
                    app,
                    &cv.name,
                    format!("{}'s model index fell from {} % in {what} to {} % in the last window, {why}", cv.name, f1(m0), f1(m1)),
                );
            }
        }
        // Root causes: the CVs whose incidents weigh most (Σ peak × duration
        // over the incidents they initiate), with the heaviest incident's account.
        let incidents = a.episodes.iter().filter(|e| e.initiating).count();
        let mut initiators: Vec<(String, usize, usize, f64, &ViolationEpisode)> = Vec::new();
        for e in a.episodes.iter().filter(|e| e.initiating) {
            let w = e.peak_violation_pct * e.duration_s / 3600.0;
            match initiators.iter_mut().find(|x| x.0 == e.cv) {
                Some(x) => {
                    x.1 += 1;
                    x.3 += w;
                    if e.peak_violation_pct * e.duration_s > x.4.peak_violation_pct * x.4.duration_s {
                        x.4 = e;
                    }
                }
                None => initiators.push((e.cv.clone(), 1, 0, w, e)),
            }
        }
        for e in a.episodes.iter().filter(|e| e.sacrificed) {
            if let Some(x) = initiators.iter_mut().find(|x| Some(&x.0) == e.follows.as_ref()) {
                x.2 += 1;
            }
        }
        let total: f64 = initiators.iter().map(|x| x.3).sum();
        initiators.sort_by(|x, y| y.3.total_cmp(&x.3).then(x.0.cmp(&y.0)));
        for (cv, n, sac, w, worst) in initiators.iter().take(2) {
            push(
                if *w * 2.0 >= total { Severity::Warning } else { Severity::Info },
                "cause",
                app,
                cv,
                format!(
                    "{cv} violated first in {n} of {incidents} incidents ({:.0} % of all violation weight; {sac} lower-rank CV episodes were sacrificed after). Largest: {}",
                    100.0 * w / total.max(f64::MIN_POSITIVE),
                    worst.text
                ),
            );
        }
        for cr in &a.reident {
            for ch in &cr.channels {
                let (severity, what, todo) = match (ch.sign_change, ch.gain_mismatch) {
                    (true, _) => (Severity::Alarm, "the gain changed sign", ": re-identify"),
                    (false, true) => (Severity::Warning, "gain mismatch", ""),
                    (false, false) => continue,
                };
                push(
                    severity,
                    "reident",
                    app,
                    &format!("{}/{}", cr.cv, ch.input),
                    format!(
                        "{} ← {}: {what} ({:.4} in the MPC, {:.4} ± {:.4} from the data, grade {:?}){todo}",
                        cr.cv,
                        ch.input,
                        ch.old_gain.unwrap_or(0.0),
                        ch.gain,
                        ch.gain_bound,
                        ch.grade
                    ),
                );
            }
        }
    }
    for c in r.alike.iter().filter(|c| c.flagged) {
        push(Severity::Warning, "regulatory", None, &c.worse, c.text.clone());
    }
    for l in &r.loops {
        if let Some(m) = l.manual_pct
            && m > o.regulatory.manual_pct
        {
            push(Severity::Warning, "regulatory", None, &l.loop_name, format!("{} was in manual {} % of the time", l.loop_name, f1(m)));
        }
        if let (Some(crate::diag::stiction::Likelihood::Likely), Some(prob)) = (l.stiction, l.stiction_probability) {
            let sj = match (l.stiction_s_pct, l.stiction_j_pct) {
                (Some(s), Some(j)) => format!(", S ≈ {} % and J ≈ {} % of travel", f1(s), f1(j)),
                _ => String::new(),
            };
            push(
                Severity::Warning,
                "regulatory",
                None,
                &l.loop_name,
                format!("{}'s valve probably sticks (P = {prob:.2}{sj})", l.loop_name),
            );
        }
        if let (Some(ix), Some(p)) = (l.oscillation_index, l.oscillation_period_s)
            && ix > o.regulatory.oscillation_index
        {
            push(
                Severity::Warning,
                "regulatory",
                None,
                &l.loop_name,
                format!("{} oscillates regularly (index {:.2}, period {})", l.loop_name, ix, human_duration(p)),
            );
        }
    }
    out.sort_by_key(|f| f.severity);
    out
}

fn rank(r: Option<u32>) -> String {
    r.map_or_else(|| "none".into(), |r| r.to_string())
}
