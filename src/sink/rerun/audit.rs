//! The MPC health audit (ch. 7) in the recording and its tab (entity paths
//! in [`super::paths::audit`], also reachable here as [`apaths`]):
//!
//! | entity | what | archetype |
//! | --- | --- | --- |
//! | `diag/mpc/<app>/service_factor` | service factor per calendar window, % | `Scalars` (held over each window) |
//! | `diag/mpc/<app>/cv/<cv>/fit/{simulation,prediction_1,prediction_p,model_index}` | simulation fit, 1-step and p-step prediction fits (Eqs. 7.6–7.7) and the model index (Eq. 7.8) per window, % | `Scalars` (held over each window) |
//! | `diag/mpc/<app>/cv/<cv>/{out_of_limits,average_violation}` | share of MPC-on time out of limits, mean violation (% of the operating range; Table 7.9) per window | `Scalars` (held over each window) |
//! | `diag/mpc/<app>/mv/<mv>/{high_limit_activation,low_limit_activation}` | share of MPC-on time the LP target sits at its high / low limit per window (Table 7.7), % | `Scalars` (held over each window) |
//! | `diag/mpc/<app>/episodes` | one entry per CV limit-violation episode at its first sample (WARN for the one that starts an incident, INFO for the others) and, for each incident, one DEBUG entry per mover at the sample it moved (§7.4.2 cause and effect) | `TextLog` |
//! | `diag/mpc/<app>/findings` | the application's findings, at sample 0 (ERROR alarm, WARN warning, INFO info), least severe first: the view opens at sample 0 and scrolls to the last entry there | `TextLog` |
//! | `diag/mpc/<app>/reident/<cv>/<input>/{new,old}` | step responses of the re-identified model and of the plant file's model (§7.7), over minutes after a unit step | `BarChart` (static) |
//! | `diag/mpc/<app>/summary` | whole-log tables: CVs (fits, verdict, limits, violations, variance), MVs (limit activation), re-identification (grades, gains) | `TextDocument` (static) |
//! | `diag/audit/findings` | findings of no application (regulatory layer), at sample 0 | `TextLog` |
//! | `diag/audit/summary` | the regulatory layer's KPIs, alike loops, the windows and what was not computed | `TextDocument` (static) |
//!
//! "Held over each window": a value is logged at the window's first sample
//! and again at its last one, so the line is flat over the window and steps
//! to the next; a window without a value, or a hole between windows, breaks
//! the line. Names and colours of a kind of series are the same for every CV
//! and MV (simulation blue, 1-step green, p-step orange, model index purple).
//!
//! Step responses are static bar charts rather than series on a `step`
//! timeline: a time-series view plots against the time panel's timeline, so
//! a `step` timeline would show nothing until the user switched to it, and
//! every other view would then go blank; a bar chart shows whatever the
//! timeline, one bar per log sample after the step (the old model's
//! translucent grey over the new one's blue).
//!
//! The MPC's own series (`mpc/<app>/{mv,cv}/<name>/…`: value, LP target,
//! limits) and the on/off lanes (`mpc/<app>/state`) come from
//! [`Sink::write_frame`](crate::sink::Sink::write_frame) and
//! [`Sink::write_periods`](crate::sink::Sink::write_periods); the Audit tab
//! shows them beside the fits. Values are the report's; nothing is computed
//! here.
//!
//! The Audit tab: *Findings* and *Limit violations: cause and effect* side by
//! side on top (level and text; no entity-path column), the *MPC on/off*
//! lanes, then a tab per application and subject: *model fits* (per CV its
//! value, LP target and limits over its fits), *limits* (service factor; per
//! MV its set point, LP target and limits over its limit activation; per CV
//! its violations), *re-identification* (a row of step responses per CV),
//! *summary*; and *Regulatory layer, windows*.

use std::fmt::Write as _;

use rerun::blueprint::{
    BarChartView, ContainerLike, Grid, Horizontal, StateTimelineView, Tabs, TextDocumentView, TextLogView, TimeSeriesView, Vertical,
};
use rerun::components::{AggregationPolicy, Color, TextLogLevel};
use rerun::{BarChart, EntityPath, TextDocument};

use super::layout::ViewExtra;
use super::paths::{self, CV, MV, audit as ap};
use super::stream::rerun_err;
use super::style::lines;
use super::{EntityKind, RerunSink};
use crate::diag::mpc::{AppAudit, AuditReport, CvStats, Finding, ModelVerdict, MvStats, Severity, Side};
use crate::error::Result;
use crate::frame::{TagFrame, rfc3339};
use crate::plant::{CostAction, Objective};

/// The audit's entity paths, as [`super::paths::audit`] builds them.
pub use super::paths::audit as apaths;

/// Colours of the audit's series, the same in every view.
mod colour {
    pub const SIMULATION: [u8; 3] = [31, 119, 180];
    pub const PREDICTION_1: [u8; 3] = [44, 160, 44];
    pub const PREDICTION_P: [u8; 3] = [255, 127, 14];
    pub const MODEL_INDEX: [u8; 3] = [148, 103, 189];
    pub const SERVICE: [u8; 3] = [23, 190, 207];
    pub const HIGH: [u8; 3] = [214, 39, 40];
    pub const LOW: [u8; 3] = [31, 119, 180];
    pub const OUT: [u8; 3] = [214, 39, 40];
    pub const AVERAGE: [u8; 3] = [255, 127, 14];
    pub const NEW: [u8; 3] = [31, 119, 180];
    pub const OLD: [u8; 4] = [170, 170, 170, 150];
}

/// What the Audit tab shows.
#[derive(Debug, Clone, Default)]
pub(super) struct AuditLayout {
    pub apps: Vec<AppLayout>,
    /// Every findings log written (per app, and `diag/audit/findings`).
    pub findings: Vec<EntityPath>,
    /// `diag/audit/summary` was written.
    pub summary: bool,
}

/// What the Audit tab shows of one application.
#[derive(Debug, Clone, Default)]
pub(super) struct AppLayout {
    pub app: String,
    /// CVs with per-window series: (name, tag, fits logged, violations logged).
    pub cvs: Vec<(String, String, bool, bool)>,
    /// MVs with activation series: (name, tag).
    pub mvs: Vec<(String, String)>,
    pub service: bool,
    pub episodes: bool,
    /// Per CV, the channels with a step response: (input, view title).
    pub reident: Vec<(String, Vec<(String, String)>)>,
}

/// Text-log entries as [`RerunSink::send_text`] takes them: (sample, text, level).
type Entries = Vec<(usize, String, &'static str)>;

/// Seconds as the sink writes durations (`20 min`, `2 h 13 min`).
fn duration(secs: f64) -> String {
    super::format_duration((secs * 1e9) as i128)
}

fn pct(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite()).map_or_else(|| "–".into(), |x| format!("{x:.1} %"))
}

/// Four significant digits (gains span decades), at most six decimals.
fn num(v: Option<f64>) -> String {
    v.filter(|x| x.is_finite()).map_or_else(
        || "–".into(),
        |x| {
            let digits = if x == 0.0 { 0 } else { (3 - x.abs().log10().floor() as i32).clamp(0, 6) as usize };
            format!("{x:.digits$}")
        },
    )
}

fn objective(o: Objective) -> &'static str {
    match o {
        Objective::BetweenLimits => "between limits",
        Objective::HighLimit => "high limit",
        Objective::LowLimit => "low limit",
        Objective::Setpoint => "set point",
    }
}

fn cost_action(c: CostAction) -> &'static str {
    match c {
        CostAction::Maximize => "maximize",
        CostAction::Minimize => "minimize",
        CostAction::None => "none",
    }
}

fn verdict(v: Option<ModelVerdict>) -> &'static str {
    match v {
        Some(ModelVerdict::Good) => "good",
        Some(ModelVerdict::BadModel) => "**bad model**",
        Some(ModelVerdict::Disturbance) => "disturbances",
        Some(ModelVerdict::Marginal) => "marginal",
        None => "–",
    }
}

fn level(s: Severity) -> &'static str {
    match s {
        Severity::Alarm => TextLogLevel::ERROR,
        Severity::Warning => TextLogLevel::WARN,
        Severity::Info => TextLogLevel::INFO,
    }
}

/// Markdown cells must not break the table.
fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}

fn finding_text(f: &Finding) -> String {
    format!("[{}] {}", f.topic, f.text)
}

impl RerunSink {
    /// `values[i]` held over `spans[i]` (first and last sample); `None`
    /// breaks the line, as does a hole between two windows.
    fn send_windows(&mut self, frame: &TagFrame, path: &EntityPath, spans: &[(usize, usize)], values: &[Option<f64>]) -> Result<()> {
        let (mut vals, mut ks) = (Vec::new(), Vec::new());
        for (i, (&(start, end), v)) in spans.iter().zip(values).enumerate() {
            if end <= start || start >= frame.len {
                continue;
            }
            let last = (end - 1).min(frame.len - 1);
            vals.push(*v);
            ks.push(start);
            if last > start {
                vals.push(*v);
                ks.push(last);
            }
            if end < frame.len && spans.get(i + 1).map(|s| s.0) != Some(end) {
                vals.push(None);
                ks.push(end);
            }
        }
        self.send_series(frame, path, &vals, |i| ks[i])
    }

    /// One per-window series with its style, unless it has no value at all.
    fn window_series(
        &mut self,
        frame: &TagFrame,
        path: EntityPath,
        spans: &[(usize, usize)],
        values: Vec<Option<f64>>,
        (name, color, width): (&str, [u8; 3], f32),
    ) -> Result<bool> {
        if frame.len == 0 || values.iter().all(|v| v.is_none_or(|x| !x.is_finite())) {
            return Ok(false);
        }
        // A handful of points: unaggregated, or where two windows meet within
        // a pixel the viewer draws min then max, a sawtooth when the value falls.
        let style = lines(name, color, width).with_aggregation_policy(AggregationPolicy::Off);
        self.rec.log_static(path.clone(), &style).map_err(rerun_err)?;
        self.send_windows(frame, &path, spans, &values)?;
        Ok(true)
    }

    fn text_doc(&mut self, path: EntityPath, md: String) -> Result<()> {
        self.rec.log_static(path.clone(), &TextDocument::from_markdown(md)).map_err(rerun_err)?;
        self.count(&path, EntityKind::TextDocument, 1);
        Ok(())
    }

    /// Draw an [`AuditReport`] (module docs list the paths).
    ///
    /// # Errors
    /// [`crate::Error::Rerun`] when the recording refuses the data.
    pub(super) fn log_audit(&mut self, frame: &TagFrame, report: &AuditReport) -> Result<()> {
        let mut layout = self.audit_layout.take().unwrap_or_default();
        let last = frame.len.saturating_sub(1);
        for a in &report.apps {
            let mut al = AppLayout { app: a.app.clone(), ..Default::default() };
            self.audit_windows(frame, a, &mut al)?;
            // Episodes, and the movers of each incident at the sample they moved.
            let mut entries: Entries = Vec::new();
            for e in &a.episodes {
                let side = match e.side {
                    Side::High => "above its high limit",
                    Side::Low => "below its low limit",
                };
                if e.initiating {
                    entries.push((e.start_sample.min(last), e.text.clone(), TextLogLevel::WARN));
                    for m in &e.movers {
                        let when = if m.lead_s > 0.0 {
                            format!("{} before {} left its limits", duration(m.lead_s), e.cv)
                        } else if m.lead_s < 0.0 {
                            format!("{} after {} left its limits", duration(-m.lead_s), e.cv)
                        } else {
                            format!("as {} left its limits", e.cv)
                        };
                        entries.push((
                            m.sample.min(last),
                            format!("incident {}: {} ({}) moved {} {when}", e.incident, m.name, m.tag, m.direction),
                            TextLogLevel::DEBUG,
                        ));
                    }
                } else {
                    let sacrificed = match (&e.follows, e.sacrificed) {
                        (Some(f), true) => format!(", sacrificed for {f}"),
                        (Some(f), false) => format!(", after {f}"),
                        _ => String::new(),
                    };
                    entries.push((
                        e.start_sample.min(last),
                        format!(
                            "{} ({}) {side} for {}, peak {:.1} % of range{sacrificed}; {}",
                            e.cv,
                            e.tag,
                            duration(e.duration_s),
                            e.peak_violation_pct,
                            e.text
                        ),
                        TextLogLevel::INFO,
                    ));
                }
            }
            if !entries.is_empty() {
                entries.sort_by_key(|e| e.0);
                self.send_text(frame, &ap::of_app(&a.app, &[ap::EPISODES]), &entries)?;
                al.episodes = true;
            }
            self.audit_reident(a, &mut al)?;
            self.text_doc(ap::of_app(&a.app, &[ap::SUMMARY]), app_summary(frame, a))?;
            layout.apps.retain(|x| x.app != a.app);
            layout.apps.push(al);
        }
        // Findings, all at sample 0, most severe last: the time cursor opens
        // at sample 0, and a text log scrolls to the last entry at the cursor.
        let mut by_path: Vec<(EntityPath, Entries)> = Vec::new();
        let mut findings: Vec<&Finding> = report.findings.iter().collect();
        findings.sort_by_key(|f| std::cmp::Reverse(f.severity));
        for f in findings {
            let path = f.app.as_deref().map_or_else(|| ap::audit(ap::FINDINGS), |a| ap::of_app(a, &[ap::FINDINGS]));
            let entry = (0, finding_text(f), level(f.severity));
            match by_path.iter_mut().find(|(p, _)| *p == path) {
                Some((_, v)) => v.push(entry),
                None => by_path.push((path, vec![entry])),
            }
        }
        for (path, entries) in &by_path {
            self.send_text(frame, path, entries)?;
            if !layout.findings.contains(path) {
                layout.findings.push(path.clone());
            }
        }
        if !report.loops.is_empty() || !report.alike.is_empty() || !report.skipped.is_empty() || !report.windows.is_empty() {
            self.text_doc(ap::audit(ap::SUMMARY), audit_summary(frame, report))?;
            layout.summary = true;
        }
        self.audit_layout = Some(layout);
        Ok(())
    }

    /// The per-window series of one application.
    fn audit_windows(&mut self, frame: &TagFrame, a: &AppAudit, al: &mut AppLayout) -> Result<()> {
        let app = a.app.as_str();
        let spans: Vec<(usize, usize)> = a.windows.iter().map(|w| (w.start_sample, w.end_sample)).collect();
        al.service = self.window_series(
            frame,
            ap::of_app(app, &[ap::SERVICE_FACTOR]),
            &spans,
            a.windows.iter().map(|w| Some(w.service_factor_pct)).collect(),
            ("service factor", colour::SERVICE, 2.0),
        )?;
        // Plant order (the whole-log lists), then any name only a window has.
        let mut cvs: Vec<(&str, &str)> = a.cvs.iter().map(|c| (c.name.as_str(), c.tag.as_str())).collect();
        let mut mvs: Vec<(&str, &str)> = a.mvs.iter().map(|m| (m.name.as_str(), m.tag.as_str())).collect();
        for w in &a.windows {
            for c in &w.cvs {
                if !cvs.iter().any(|x| x.0 == c.name) {
                    cvs.push((&c.name, &c.tag));
                }
            }
            for m in &w.mvs {
                if !mvs.iter().any(|x| x.0 == m.name) {
                    mvs.push((&m.name, &m.tag));
                }
            }
        }
        let p = a.prediction_horizon;
        let p_name = format!("{p}-step prediction fit");
        for (name, tag) in cvs {
            let per: Vec<Option<&CvStats>> = a.windows.iter().map(|w| w.cvs.iter().find(|c| c.name == name)).collect();
            let get = |f: &dyn Fn(&CvStats) -> Option<f64>| per.iter().map(|c| c.and_then(f)).collect::<Vec<_>>();
            let path = |parts: &[&str]| ap::var(app, CV, name, parts);
            let mut fits = false;
            fits |= self.window_series(
                frame,
                path(&[ap::FIT, ap::SIMULATION]),
                &spans,
                get(&|c| c.model.simulation_fit_pct),
                ("simulation fit", colour::SIMULATION, 1.5),
            )?;
            fits |= self.window_series(
                frame,
                path(&[ap::FIT, ap::PREDICTION_1]),
                &spans,
                get(&|c| c.model.prediction_fit_pct.first().copied()),
                ("1-step prediction fit", colour::PREDICTION_1, 1.5),
            )?;
            if p > 1 {
                fits |= self.window_series(
                    frame,
                    path(&[ap::FIT, ap::PREDICTION_P]),
                    &spans,
                    get(&|c| c.model.prediction_fit_pct.last().copied().filter(|_| c.model.prediction_fit_pct.len() > 1)),
                    (&p_name, colour::PREDICTION_P, 1.5),
                )?;
            }
            fits |= self.window_series(
                frame,
                path(&[ap::FIT, ap::MODEL_INDEX]),
                &spans,
                get(&|c| c.model.model_index_pct),
                ("model index", colour::MODEL_INDEX, 2.5),
            )?;
            let mut violations = self.window_series(
                frame,
                path(&[ap::OUT_OF_LIMITS]),
                &spans,
                get(&|c| c.out_of_limits_pct),
                ("out of limits, % of MPC-on time", colour::OUT, 1.5),
            )?;
            violations |= self.window_series(
                frame,
                path(&[ap::AVERAGE_VIOLATION]),
                &spans,
                get(&|c| c.average_violation_pct),
                ("average violation, % of range", colour::AVERAGE, 1.5),
            )?;
            if fits || violations {
                al.cvs.push((name.to_string(), tag.to_string(), fits, violations));
            }
        }
        for (name, tag) in mvs {
            let per: Vec<Option<&MvStats>> = a.windows.iter().map(|w| w.mvs.iter().find(|m| m.name == name)).collect();
            let high = per.iter().map(|m| m.and_then(|m| m.high_limit_activation_pct)).collect();
            let low = per.iter().map(|m| m.and_then(|m| m.low_limit_activation_pct)).collect();
            let mut any = self.window_series(
                frame,
                ap::var(app, MV, name, &[ap::HIGH_LIMIT_ACTIVATION]),
                &spans,
                high,
                ("at its high limit", colour::HIGH, 1.5),
            )?;
            any |= self.window_series(
                frame,
                ap::var(app, MV, name, &[ap::LOW_LIMIT_ACTIVATION]),
                &spans,
                low,
                ("at its low limit", colour::LOW, 1.5),
            )?;
            if any {
                al.mvs.push((name.to_string(), tag.to_string()));
            }
        }
        Ok(())
    }

    /// Step responses, old and new, per channel.
    fn audit_reident(&mut self, a: &AppAudit, al: &mut AppLayout) -> Result<()> {
        for cr in &a.reident {
            let minutes = cr.period_s / 60.0;
            let mut channels = Vec::new();
            for ch in &cr.channels {
                let mut shown = false;
                let mut bars = |this: &mut RerunSink, which: &str, step: &[f64], color: Color| -> Result<()> {
                    if step.is_empty() {
                        return Ok(());
                    }
                    let path = ap::reident(&a.app, &cr.cv, &ch.input, which);
                    let x: Vec<f64> = (0..step.len()).map(|k| k as f64 * minutes).collect();
                    let y: Vec<f64> = step.iter().map(|v| if v.is_finite() { *v } else { 0.0 }).collect();
                    let chart = BarChart::new(y.as_slice()).with_abscissa(x.as_slice()).with_widths([minutes as f32]).with_color(color);
                    this.rec.log_static(path.clone(), &chart).map_err(rerun_err)?;
                    this.count(&path, EntityKind::BarChart, step.len());
                    shown = true;
                    Ok(())
                };
                // The viewer draws them in path order (new, then old): old is
                // translucent so that the new bars show through.
                if let Some(old) = &ch.old_step {
                    let [r, g, b, alpha] = colour::OLD;
                    bars(self, ap::OLD, old, Color::from_unmultiplied_rgba(r, g, b, alpha))?;
                }
                if ch.skipped.is_none() {
                    bars(self, ap::NEW, &ch.step, Color::from(colour::NEW))?;
                }
                if shown {
                    let mut title = format!("{} ← {}: step response, grade {:?}", cr.cv, ch.input, ch.grade);
                    if ch.sign_change {
                        title.push_str(", GAIN SIGN CHANGED");
                    } else if ch.gain_mismatch {
                        title.push_str(", gain mismatch");
                    }
                    if ch.skipped.is_some() {
                        title.push_str(" (not identified; old model only)");
                    }
                    channels.push((ch.input.clone(), title));
                }
            }
            if !channels.is_empty() {
                al.reident.push((cr.cv.clone(), channels));
            }
        }
        Ok(())
    }

    /// The Audit tab: findings and episodes on top, the on/off lanes, then
    /// per application its fits (beside each CV's value, LP target and
    /// limits), its limits, its re-identification and its summary.
    pub(super) fn audit_views(&self, plots: &mut Vec<(EntityPath, ViewExtra)>) -> Option<ContainerLike> {
        let l = self.audit_layout.as_ref()?;
        let logged = |root: &EntityPath| {
            let prefix = format!("{root}/");
            self.summary.entities.iter().any(|e| e.path.starts_with(&prefix))
        };
        let (mut rows, mut shares): (Vec<ContainerLike>, Vec<f32>) = (Vec::new(), Vec::new());

        let mut logs: Vec<ContainerLike> = Vec::new();
        let mut log = |v: TextLogView, time: bool| {
            let c = ContainerLike::from(v);
            if let ContainerLike::View(v) = &c {
                plots.push((v.blueprint_path(), ViewExtra::Log { time }));
            }
            logs.push(c);
        };
        if !l.findings.is_empty() {
            // All at sample 0: no time column.
            log(TextLogView::new("Findings, most severe last").with_contents(l.findings.iter().map(paths::include)), false);
        }
        let episodes: Vec<String> =
            l.apps.iter().filter(|a| a.episodes).map(|a| paths::include(&ap::of_app(&a.app, &[ap::EPISODES]))).collect();
        if !episodes.is_empty() {
            log(TextLogView::new("Limit violations: cause and effect").with_contents(episodes), true);
        }
        let mut plot = |v: TimeSeriesView, legend: bool| -> ContainerLike {
            let c = ContainerLike::from(v);
            if let ContainerLike::View(v) = &c {
                plots.push((v.blueprint_path(), ViewExtra::Plot { legend }));
            }
            c
        };
        if !logs.is_empty() {
            rows.push(Horizontal::new(logs).into());
            shares.push(2.2);
        }

        // MPC on/off on top of the plots: the lanes, else the status line.
        let lanes: Vec<String> =
            l.apps.iter().map(|a| paths::mpc_state(&a.app)).filter(|p| self.state_paths.contains(p)).map(|p| paths::include(&p)).collect();
        if !lanes.is_empty() {
            let n = lanes.len();
            rows.push(StateTimelineView::new("MPC on/off").with_contents(lanes).into());
            shares.push(0.7 + 0.4 * n.min(4) as f32);
        } else {
            let on: Vec<String> = l
                .apps
                .iter()
                .map(|a| paths::mpc_on(&a.app))
                .filter(|p| self.summary.entity(&p.to_string()).is_some())
                .map(|p| paths::include(&p))
                .collect();
            if !on.is_empty() {
                rows.push(plot(TimeSeriesView::new("MPC on").with_contents(on), false));
                shares.push(0.8);
            }
        }

        let mut tabs: Vec<ContainerLike> = Vec::new();
        for a in &l.apps {
            let app = a.app.as_str();
            // Model fits: per CV its value, LP target and limits over its fits.
            let mut cols: Vec<ContainerLike> = Vec::new();
            for (cv, tag, fits, _) in a.cvs.iter().filter(|c| c.2) {
                let mut col = Vec::new();
                let root = paths::mpc_var_root(app, CV, cv);
                if logged(&root) {
                    col.push(plot(
                        TimeSeriesView::new(format!("{cv} ({tag}): value blue, LP target grey, limits red"))
                            .with_origin(root)
                            .with_contents([paths::ORIGIN_SUBTREE]),
                        false,
                    ));
                }
                if *fits {
                    col.push(plot(
                        TimeSeriesView::new(format!("{cv}: fits per window, %"))
                            .with_origin(ap::var(app, CV, cv, &[ap::FIT]))
                            .with_contents([paths::ORIGIN_SUBTREE]),
                        true,
                    ));
                }
                cols.push(if col.len() == 1 { col.remove(0) } else { Vertical::new(col).into() });
            }
            if !cols.is_empty() {
                let n = cols.len();
                tabs.push(Grid::new(cols).with_grid_columns(n.clamp(1, 4) as u32).with_name(format!("{app} · model fits")).into());
            }

            // Limits: service factor, MV limit activation, CV violations.
            let mut top: Vec<ContainerLike> = Vec::new();
            if a.service {
                top.push(plot(
                    TimeSeriesView::new(format!("{app}: service factor per window, %"))
                        .with_origin(ap::app_root(app))
                        .with_contents([paths::include_child(ap::SERVICE_FACTOR)]),
                    false,
                ));
            }
            for (mv, tag) in &a.mvs {
                let mut col = Vec::new();
                let root = paths::mpc_var_root(app, MV, mv);
                if logged(&root) {
                    col.push(plot(
                        TimeSeriesView::new(format!("{mv} ({tag}): set point green, LP target grey, limits red"))
                            .with_origin(root)
                            .with_contents([paths::ORIGIN_SUBTREE]),
                        false,
                    ));
                }
                col.push(plot(
                    TimeSeriesView::new(format!("{mv}: LP target at a limit, % of MPC-on time"))
                        .with_origin(ap::var(app, MV, mv, &[]))
                        .with_contents([ap::HIGH_LIMIT_ACTIVATION, ap::LOW_LIMIT_ACTIVATION].map(paths::include_child)),
                    true,
                ));
                top.push(if col.len() == 1 { col.remove(0) } else { Vertical::new(col).into() });
            }
            let violations: Vec<ContainerLike> = a
                .cvs
                .iter()
                .filter(|c| c.3)
                .map(|(cv, _, _, _)| {
                    plot(
                        TimeSeriesView::new(format!("{cv}: limit violations per window"))
                            .with_origin(ap::var(app, CV, cv, &[]))
                            .with_contents([ap::OUT_OF_LIMITS, ap::AVERAGE_VIOLATION].map(paths::include_child)),
                        true,
                    )
                })
                .collect();
            let mut parts: Vec<ContainerLike> = Vec::new();
            let mut part_shares = Vec::new();
            if !top.is_empty() {
                let n = top.len();
                parts.push(Grid::new(top).with_grid_columns(n.clamp(1, 4) as u32).into());
                part_shares.push(if a.mvs.is_empty() { 1.0 } else { 2.0 } * n.div_ceil(4) as f32);
            }
            if !violations.is_empty() {
                let n = violations.len();
                parts.push(Grid::new(violations).with_grid_columns(n.clamp(1, 4) as u32).into());
                part_shares.push(n.div_ceil(4) as f32);
            }
            if !parts.is_empty() {
                tabs.push(Vertical::new(parts).with_row_shares(part_shares).with_name(format!("{app} · limits")).into());
            }

            // Re-identification: one row per CV, one bar chart per input.
            if !a.reident.is_empty() {
                let cvs: Vec<ContainerLike> = a
                    .reident
                    .iter()
                    .map(|(cv, channels)| {
                        let views: Vec<ContainerLike> = channels
                            .iter()
                            .map(|(input, title)| {
                                BarChartView::new(title.clone())
                                    .with_origin(ap::of_app(app, &[ap::REIDENT, cv, input]))
                                    .with_contents([paths::ORIGIN_SUBTREE])
                                    .into()
                            })
                            .collect();
                        Horizontal::new(views).into()
                    })
                    .collect();
                tabs.push(Vertical::new(cvs).with_name(format!("{app} · re-identification (new blue, old grey; min)")).into());
            }
            tabs.push(TextDocumentView::new(format!("{app} · summary")).with_origin(ap::of_app(app, &[ap::SUMMARY])).into());
        }
        if l.summary {
            tabs.push(TextDocumentView::new("Regulatory layer, windows").with_origin(ap::audit(ap::SUMMARY)).into());
        }
        if !tabs.is_empty() {
            rows.push(Tabs::new(tabs).into());
            shares.push(8.0);
        }
        if rows.is_empty() {
            return None;
        }
        Some(Vertical::new(rows).with_row_shares(shares).with_name("Audit").into())
    }
}

/// The whole-log tables of one application (markdown).
fn app_summary(frame: &TagFrame, a: &AppAudit) -> String {
    let mut md = format!("## MPC {}\n\n", a.app);
    let _ = write!(
        md,
        "On {} of the log (service factor; {} of the time the status tag `{}` is valid), longest on stretch {}",
        pct(Some(a.service_factor_pct)),
        pct(Some(a.service_factor_known_pct)),
        a.status_tag,
        duration(a.longest_on_s)
    );
    if let Some(s) = a.longest_on {
        let _ = write!(md, " ({} – {})", rfc3339(frame.time_ns(s.start_sample)), rfc3339(frame.time_ns(s.end_sample)));
    }
    let _ = writeln!(md, ".\nPrediction horizon p = {} control intervals of {} sample(s).\n", a.prediction_horizon, a.samples_per_interval);
    if !a.cvs.is_empty() {
        md.push_str("### CVs, whole log\n\n| CV | tag | rank | objective | simulation fit | 1-step fit | p-step fit | model index | reading | LP at high / low limit | out of limits | average violation | peak violation | variance reduction |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n");
        for c in &a.cvs {
            let q = &c.model;
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} / {} | {} | {} | {} | {} |",
                cell(&c.name),
                cell(&c.tag),
                c.rank.map_or_else(|| "–".into(), |r| r.to_string()),
                objective(c.objective),
                pct(q.simulation_fit_pct),
                pct(q.prediction_fit_pct.first().copied()),
                pct(q.prediction_fit_pct.last().copied()),
                pct(q.model_index_pct),
                q.fit_skipped.as_deref().map_or_else(|| verdict(q.model_verdict).to_string(), |why| format!("not computed: {}", cell(why))),
                pct(c.high_limit_activation_pct),
                pct(c.low_limit_activation_pct),
                pct(c.out_of_limits_pct),
                pct(c.average_violation_pct),
                pct(c.peak_violation_pct),
                pct(c.variance_reduction_pct)
            );
        }
        md.push('\n');
    }
    if !a.mvs.is_empty() {
        md.push_str("### MVs, whole log\n\n| MV | tag | cost action | LP at high limit | LP at low limit | free | |\n|---|---|---|---|---|---|---|\n");
        for m in &a.mvs {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} | {} |",
                cell(&m.name),
                cell(&m.tag),
                cost_action(m.cost_action),
                pct(m.high_limit_activation_pct),
                pct(m.low_limit_activation_pct),
                pct(m.free_pct),
                if m.stuck_at_limit { "**stuck at its limit**" } else { "" }
            );
        }
        md.push('\n');
    }
    if let Some(st) = &a.step_test {
        let _ = writeln!(
            md,
            "### Step test ({} – {})\n\n| CV | simulation fit | 1-step fit | p-step fit | model index | reading |\n|---|---|---|---|---|---|",
            rfc3339(frame.time_ns(st.start_sample)),
            rfc3339(frame.time_ns(st.end_sample))
        );
        for c in &st.cvs {
            let q = &c.model;
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} |",
                cell(&c.name),
                pct(q.simulation_fit_pct),
                pct(q.prediction_fit_pct.first().copied()),
                pct(q.prediction_fit_pct.last().copied()),
                pct(q.model_index_pct),
                verdict(q.model_verdict)
            );
        }
        md.push('\n');
    }
    if !a.reident.is_empty() {
        md.push_str("### Re-identification from routine data (§7.7)\n\n| CV ← input | grade | new gain ± 3σ | old gain | |\n|---|---|---|---|---|\n");
        for cr in &a.reident {
            if let Some(why) = &cr.skipped {
                let _ = writeln!(md, "| {} | – | – | – | not identified: {} |", cell(&cr.cv), cell(why));
                continue;
            }
            for ch in &cr.channels {
                let note = match (&ch.skipped, ch.sign_change, ch.gain_mismatch) {
                    (Some(why), _, _) => format!("no model: {}", cell(why)),
                    (None, true, _) => "**gain sign changed**".into(),
                    (None, false, true) => "**gain mismatch**".into(),
                    _ => String::new(),
                };
                let new =
                    if ch.skipped.is_some() { "–".into() } else { format!("{} ± {}", num(Some(ch.gain)), num(Some(ch.gain_bound))) };
                let _ = writeln!(md, "| {} ← {} | {:?} | {new} | {} | {note} |", cell(&cr.cv), cell(&ch.input), ch.grade, num(ch.old_gain));
            }
        }
        md.push('\n');
    }
    if !a.windows.is_empty() {
        md.push_str("### Windows\n\n| window | from | service factor | longest on |\n|---|---|---|---|\n");
        for w in &a.windows {
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} |",
                cell(&w.label),
                rfc3339(frame.time_ns(w.start_sample)),
                pct(Some(w.service_factor_pct)),
                duration(w.longest_on_s)
            );
        }
    }
    md
}

/// The regulatory layer, alike loops and what was not computed (markdown).
fn audit_summary(frame: &TagFrame, r: &AuditReport) -> String {
    let mut md = String::new();
    if !r.loops.is_empty() {
        md.push_str("## Regulatory layer (§7.4.2)\n\n| loop | under MPC | error std, % of range | same, quiet stretches | IAE/h | oscillation index (period) | valve travel, %/day | manual | auto | cascade | valve stiction |\n|---|---|---|---|---|---|---|---|---|---|---|\n");
        for l in &r.loops {
            let name = match &l.unit {
                Some(u) => format!("{} ({})", l.loop_name, u),
                None => l.loop_name.clone(),
            };
            let osc = match (l.oscillation_index, l.oscillation_period_s) {
                (Some(ix), Some(p)) => format!("{ix:.2} ({})", duration(p)),
                (Some(ix), None) => format!("{ix:.2}"),
                _ => "–".into(),
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {osc} | {} | {} | {} | {} | {} |",
                cell(&name),
                l.under_mpc.as_deref().map_or_else(|| "–".into(), cell),
                pct(l.error_std_pct),
                pct(l.quiet_error_std_pct),
                num(l.iae_per_hour),
                pct(l.valve_travel_pct_per_day),
                pct(l.manual_pct),
                pct(l.auto_pct),
                pct(l.cascade_pct),
                l.stiction.map_or_else(
                    || "–".to_string(),
                    |v| match l.stiction_probability {
                        Some(p) => format!("{} (P {p:.2})", v.words()),
                        None => v.words().to_string(),
                    }
                )
            );
        }
        md.push('\n');
    }
    if !r.alike.is_empty() {
        md.push_str("### Loops marked alike\n\n");
        for c in &r.alike {
            let _ = writeln!(md, "- {}{}", if c.flagged { "**flagged**: " } else { "" }, c.text);
        }
        md.push('\n');
    }
    if !r.windows.is_empty() {
        md.push_str("## Windows\n\n| window | from | to |\n|---|---|---|\n");
        for w in &r.windows {
            let _ = writeln!(
                md,
                "| {} | {} | {} |",
                cell(&w.label),
                rfc3339(frame.time_ns(w.start_sample)),
                rfc3339(frame.time_ns(w.end_sample))
            );
        }
        md.push('\n');
    }
    if !r.skipped.is_empty() {
        md.push_str("## Not computed\n\n");
        for s in &r.skipped {
            let _ = writeln!(md, "- **{}**: {}", s.what, s.reason);
        }
    }
    md
}
