//! What the report says: the audit's results arranged as a [`Doc`] — the
//! one-screen summary, then one section per topic of ch. 7 with its plot.
//! Values come from the [`AuditReport`] as they are; the frame is read only
//! to draw (status strips, trajectories, decimated per pixel column).

use std::collections::BTreeMap;

use super::ReportMeta;
use super::charts::{self, BarPanel, BarSeries, EventLane, LineSeries, StackRow, StatusLane, Trace, WIDE, XAxis};
use super::doc::{Block, Card, Doc, Figure, Panel, Rich, Section, Span, Table, Tone, b, badge, code, t};
use super::fmt::{self, NULL};
use super::series::{self, Bin};
use super::svg::{BAD, Dash, Key, LIMIT, LegendItem, PALETTE, WARN};
use crate::diag::mpc::{AppAudit, AuditReport, CvStats, Grade, ModelQuality, ModelVerdict, MvStats, Severity, Side, ViolationEpisode};
use crate::frame::TagFrame;
use crate::plant::{CostAction, Limit, MpcApp, Objective, Plant};

/// Pixel columns the full-width time plots decimate to.
const COLS: usize = 900;
/// Findings listed in the summary.
const SUMMARY_FINDINGS: usize = 7;
/// Episodes listed in the cause-and-effect table (the largest, when more).
const MAX_EPISODES: usize = 30;
/// Incidents whose account is spelled out.
const MAX_INCIDENTS: usize = 8;

/// Build the document.
pub(crate) fn build(frame: &TagFrame, plant: &Plant, report: &AuditReport, meta: &ReportMeta) -> Doc {
    let mut b = Builder { frame, plant, report, seq: 0, multi: report.apps.len() > 1 };
    let sections = vec![
        b.summary(),
        b.findings(),
        b.service(),
        b.mv_limits(),
        b.cv_limits(),
        b.model(),
        b.variance(),
        b.cause(),
        b.regulatory(),
        b.reident(),
        b.notes(meta),
    ];
    Doc { title: format!("MPC health audit — {}", meta.plant), meta: b.meta(meta), sections }
}

struct Builder<'a> {
    frame: &'a TagFrame,
    plant: &'a Plant,
    report: &'a AuditReport,
    seq: usize,
    multi: bool,
}

fn sev_tone(s: Severity) -> Tone {
    match s {
        Severity::Alarm => Tone::Alarm,
        Severity::Warning => Tone::Warning,
        Severity::Info => Tone::Info,
    }
}

fn sev_name(s: Severity) -> &'static str {
    match s {
        Severity::Alarm => "alarm",
        Severity::Warning => "warning",
        Severity::Info => "info",
    }
}

fn verdict_badge(v: Option<ModelVerdict>) -> Span {
    match v {
        Some(ModelVerdict::Good) => badge(Tone::Good, "good"),
        Some(ModelVerdict::BadModel) => badge(Tone::Alarm, "bad model"),
        Some(ModelVerdict::Disturbance) => badge(Tone::Warning, "disturbances"),
        Some(ModelVerdict::Marginal) => badge(Tone::Warning, "marginal"),
        None => t(NULL),
    }
}

fn grade_letter(g: Grade) -> &'static str {
    match g {
        Grade::A => "A",
        Grade::B => "B",
        Grade::C => "C",
        Grade::D => "D",
    }
}

fn grade_tone(g: Grade) -> Tone {
    match g {
        Grade::A | Grade::B => Tone::Good,
        Grade::C => Tone::Warning,
        Grade::D => Tone::Alarm,
    }
}

fn grade_color(g: Grade) -> &'static str {
    match g {
        Grade::A => "#2f9e6f",
        Grade::B => "#5e9e4a",
        Grade::C => WARN,
        Grade::D => BAD,
    }
}

fn cost_name(c: CostAction) -> &'static str {
    match c {
        CostAction::Maximize => "maximize ↑",
        CostAction::Minimize => "minimize ↓",
        CostAction::None => "no cost",
    }
}

fn objective_name(o: Objective) -> &'static str {
    match o {
        Objective::BetweenLimits => "between limits",
        Objective::HighLimit => "high limit",
        Objective::LowLimit => "low limit",
        Objective::Setpoint => "set point",
    }
}

fn opt_text(s: &Option<String>) -> Span {
    s.as_ref().map_or_else(|| t(NULL), |s| code(s.clone()))
}

fn cv_label(cv: &CvStats) -> String {
    match cv.rank {
        Some(r) => format!("{} (rank {r})", cv.name),
        None => cv.name.clone(),
    }
}

/// Worst first: mean violation over all MPC-on time, then peak, then the
/// share out of limits (the order of Table 7.9's reading in §7.4.2).
fn worst_order(cvs: &[CvStats]) -> Vec<&CvStats> {
    let key =
        |c: &CvStats| [c.average_violation_all_pct, c.peak_violation_pct, c.out_of_limits_pct].map(|v| v.unwrap_or(f64::NEG_INFINITY));
    let mut v: Vec<&CvStats> = cvs.iter().collect();
    v.sort_by(|a, b| key(b).partial_cmp(&key(a)).unwrap_or(std::cmp::Ordering::Equal));
    v
}

fn violated(c: &CvStats) -> bool {
    [c.peak_violation_pct, c.out_of_limits_pct, c.average_violation_all_pct].iter().any(|v| v.is_some_and(|v| v > 0.0))
}

/// The fits' value axis: 0–100 %, down to the lowest fit (at most −100 %).
fn fit_domain<'v>(values: impl Iterator<Item = &'v f64>) -> (f64, f64) {
    let lo = values.copied().fold(0.0f64, f64::min);
    if lo >= 0.0 { (0.0, 100.0) } else { (((lo / 25.0).floor() * 25.0).max(-100.0), 100.0) }
}

fn k_step(m: &ModelQuality, k: usize) -> Option<f64> {
    m.prediction_fit_pct.get(k.wrapping_sub(1)).copied()
}

impl<'a> Builder<'a> {
    fn id(&mut self, slug: &str) -> String {
        self.seq += 1;
        let mut s: String = slug.chars().map(|c| if c.is_ascii_alphanumeric() { c.to_ascii_lowercase() } else { '-' }).collect();
        while s.contains("--") {
            s = s.replace("--", "-");
        }
        format!("p{:03}-{}", self.seq, s.trim_matches('-'))
    }

    fn t_ns(&self, k: usize) -> i64 {
        self.frame.time_ns(k)
    }

    fn span_text(&self, a: usize, b: usize) -> String {
        format!("{} – {}", fmt::time(self.t_ns(a)), fmt::time(self.t_ns(b)))
    }

    fn plant_app(&self, name: &str) -> Option<&'a MpcApp> {
        self.plant.file.mpc.iter().find(|a| a.name == name)
    }

    fn app_heading(&self, blocks: &mut Vec<Block>, app: &AppAudit) {
        if self.multi {
            blocks.push(Block::Heading(format!("Application {}", app.app)));
        }
    }

    /// "KHU: " when there are several applications.
    fn app_prefix(&self, app: &str) -> Vec<Span> {
        if self.multi { vec![t(format!("{app}: "))] } else { vec![] }
    }

    fn meta(&self, meta: &ReportMeta) -> Vec<(String, Rich)> {
        let f = self.frame;
        let mut m = vec![
            ("Plant".into(), vec![t(meta.plant.clone())]),
            ("Log".into(), vec![code(meta.log.clone())]),
            (
                "Covers".into(),
                vec![t(format!(
                    "{} – {} UTC · {} · {} samples at {}",
                    fmt::time(f.start_ns),
                    fmt::time(f.time_ns(f.len)),
                    fmt::dur(f.len as f64 * f.period_secs()),
                    fmt::int(f.len),
                    fmt::dur(f.period_secs())
                ))],
            ),
        ];
        if let (Some(first), Some(last)) = (self.report.windows.first(), self.report.windows.last()) {
            m.push(("Trend windows".into(), vec![t(format!("{} ({} … {})", self.report.windows.len(), first.label, last.label))]));
        }
        m.push(("Produced by".into(), vec![t(format!("forensics {} · ", meta.forensics_version)), code(meta.command.clone())]));
        m
    }

    // ---------------------------------------------------------------- summary

    fn summary(&mut self) -> Section {
        let r = self.report;
        let mut blocks = Vec::new();
        let mut cards = Vec::new();
        let worst_finding = |topic: &[&str], app: Option<&str>| {
            r.findings
                .iter()
                .filter(|f| topic.contains(&f.topic.as_str()) && (app.is_none() || f.app.as_deref() == app))
                .map(|f| f.severity)
                .min()
        };
        for app in &r.apps {
            let tone = match worst_finding(&["service"], Some(&app.app)) {
                Some(Severity::Alarm) => Tone::Alarm,
                Some(Severity::Warning) => Tone::Warning,
                _ => Tone::Good,
            };
            cards.push(Card {
                label: format!("{} service factor", app.app),
                value: fmt::pct_plain(app.service_factor_pct),
                sub: vec![t(format!("longest on stretch {}", fmt::dur(app.longest_on_s)))],
                tone,
            });
        }
        let count = |s: Severity| r.findings.iter().filter(|f| f.severity == s).count();
        let (na, nw, ni) = (count(Severity::Alarm), count(Severity::Warning), count(Severity::Info));
        cards.push(Card {
            label: "Findings".into(),
            value: format!("{na} alarm{}", if na == 1 { "" } else { "s" }),
            sub: vec![t(format!("{nw} warning{} · {ni} note{}", if nw == 1 { "" } else { "s" }, if ni == 1 { "" } else { "s" }))],
            tone: if na > 0 {
                Tone::Alarm
            } else if nw > 0 {
                Tone::Warning
            } else {
                Tone::Good
            },
        });
        for app in &r.apps {
            let mut incidents: Vec<usize> = app.episodes.iter().map(|e| e.incident).collect();
            incidents.sort_unstable();
            incidents.dedup();
            let n_cv = app.cvs.iter().filter(|c| violated(c)).count();
            cards.push(Card {
                label: format!("{} violation incidents", app.app),
                value: incidents.len().to_string(),
                sub: vec![t(format!("{n_cv} of {} CVs out of limits with MPC on", app.cvs.len()))],
                tone: match worst_finding(&["violation", "cause"], Some(&app.app)) {
                    Some(Severity::Alarm) => Tone::Alarm,
                    Some(Severity::Warning) => Tone::Warning,
                    _ if incidents.is_empty() => Tone::Good,
                    _ => Tone::Neutral,
                },
            });
            // Bad over the whole log, or in the latest window (the trend's end is what matters now).
            let latest = app.windows.last();
            let bad = (0..app.cvs.len())
                .filter(|&i| {
                    app.cvs[i].model.model_verdict == Some(ModelVerdict::BadModel)
                        || latest.is_some_and(|w| w.cvs[i].model.model_verdict == Some(ModelVerdict::BadModel))
                })
                .count();
            let rated = app.cvs.iter().filter(|c| c.model.model_verdict.is_some()).count();
            cards.push(Card {
                label: format!("{} bad models", app.app),
                value: format!("{bad} of {rated}"),
                sub: vec![t("CVs whose model reads bad, whole log or latest window (§7.3.4)")],
                tone: if bad > 0 { Tone::Alarm } else { Tone::Good },
            });
        }
        blocks.push(Block::Cards(cards));

        // Key findings.
        let mut items: Vec<Rich> = Vec::new();
        for f in r.findings.iter().filter(|f| f.severity != Severity::Info).take(SUMMARY_FINDINGS) {
            let mut it = vec![badge(sev_tone(f.severity), sev_name(f.severity))];
            if let Some(a) = f.app.as_ref().filter(|_| self.multi) {
                it.push(t(format!("{a} ")));
            }
            it.push(t(" "));
            // Findings often name their subject first: bold it there
            // rather than repeat it.
            match f.text.strip_prefix(f.subject.as_str()) {
                Some(rest) if !f.subject.is_empty() => {
                    it.push(b(f.subject.clone()));
                    it.push(t(rest.to_string()));
                }
                _ => {
                    it.push(b(f.subject.clone()));
                    it.push(t(format!(" — {}", f.text)));
                }
            }
            items.push(it);
        }
        let shown = items.len();
        blocks.push(Block::Heading("Key findings".into()));
        if items.is_empty() {
            blocks.push(Block::Para(vec![t("No alarm and no warning.")]));
        } else {
            blocks.push(Block::List(items));
        }
        if r.findings.len() > shown {
            blocks.push(Block::Note(vec![
                t(format!("{} more in ", r.findings.len() - shown)),
                Span::Link("findings".into(), "all findings".into()),
                t("."),
            ]));
        }

        // Panels.
        let mut worst = Vec::new();
        let mut stuck = Vec::new();
        let mut bad = Vec::new();
        let mut causes = Vec::new();
        let mut changes = Vec::new();
        for app in &r.apps {
            for cv in worst_order(&app.cvs).into_iter().filter(|c| violated(c)).take(3) {
                let mut it = self.app_prefix(&app.app);
                it.extend([
                    b(cv_label(cv)),
                    t(format!(
                        ": peak {} of range, out of limits {} of MPC-on time",
                        fmt::pct(cv.peak_violation_pct),
                        fmt::pct(cv.out_of_limits_pct)
                    )),
                ]);
                worst.push(it);
            }
            for mv in app.mvs.iter().filter(|m| m.stuck_at_limit) {
                let (side, v) = match mv.cost_action {
                    CostAction::Maximize => ("high", mv.high_limit_activation_pct),
                    CostAction::Minimize => ("low", mv.low_limit_activation_pct),
                    CostAction::None => {
                        if mv.high_limit_activation_pct.unwrap_or(0.0) >= mv.low_limit_activation_pct.unwrap_or(0.0) {
                            ("high", mv.high_limit_activation_pct)
                        } else {
                            ("low", mv.low_limit_activation_pct)
                        }
                    }
                };
                let mut it = self.app_prefix(&app.app);
                it.extend([
                    b(mv.name.clone()),
                    t(format!(" ({}): at its {side} limit {} of MPC-on time", cost_name(mv.cost_action), fmt::pct(v))),
                ]);
                stuck.push(it);
            }
            let model_subjects: Vec<&str> = r
                .findings
                .iter()
                .filter(|f| f.topic == "model" && f.app.as_deref() == Some(app.app.as_str()) && f.severity != Severity::Info)
                .map(|f| f.subject.as_str())
                .collect();
            for (i, cv) in app.cvs.iter().enumerate().filter(|(i, c)| {
                c.model.model_verdict == Some(ModelVerdict::BadModel)
                    || app.windows.last().is_some_and(|w| w.cvs[*i].model.model_verdict == Some(ModelVerdict::BadModel))
                    || model_subjects.contains(&c.name.as_str())
            }) {
                // The latest window's fits when there is one: the state the plant is in now.
                let (label, q) = match app.windows.last() {
                    Some(w) => (format!(" in {}", w.label), &w.cvs[i].model),
                    None => (String::new(), &cv.model),
                };
                let mut it = self.app_prefix(&app.app);
                it.extend([
                    b(cv.name.clone()),
                    t(format!(
                        "{label}: model index {}, simulation fit {}, 1-step fit {} ",
                        fmt::pct(q.model_index_pct),
                        fmt::pct(q.simulation_fit_pct),
                        fmt::pct(k_step(q, 1))
                    )),
                    verdict_badge(q.model_verdict),
                ]);
                bad.push(it);
            }
            // Root causes: who starts the incidents.
            let mut incidents: BTreeMap<usize, Option<&ViolationEpisode>> = BTreeMap::new();
            for e in &app.episodes {
                let slot = incidents.entry(e.incident).or_default();
                if e.initiating && slot.is_none() {
                    *slot = Some(e);
                }
            }
            let mut starters: Vec<(&str, usize)> = Vec::new();
            for e in incidents.values().flatten() {
                match starters.iter_mut().find(|(n, _)| *n == e.cv) {
                    Some(s) => s.1 += 1,
                    None => starters.push((&e.cv, 1)),
                }
            }
            starters.sort_by_key(|s| std::cmp::Reverse(s.1));
            for (cv, n) in starters {
                let mut it = self.app_prefix(&app.app);
                it.extend([b(cv.to_string()), t(format!(" started {n} of {} violation incidents", incidents.len()))]);
                causes.push(it);
            }
            let mut sacrificed: Vec<&str> = app.episodes.iter().filter(|e| e.sacrificed).map(|e| e.cv.as_str()).collect();
            sacrificed.sort_unstable();
            sacrificed.dedup();
            if !sacrificed.is_empty() {
                let mut it = self.app_prefix(&app.app);
                it.extend([b(sacrificed.join(", ")), t(" given up by the MPC for higher-ranked CVs")]);
                causes.push(it);
            }
            for cv in &app.reident {
                for ch in cv.channels.iter().filter(|c| c.skipped.is_none() && (c.sign_change || c.gain_mismatch)) {
                    let what = if ch.sign_change { "gain sign changed" } else { "gain changed" };
                    let mut it = self.app_prefix(&app.app);
                    it.extend([
                        b(format!("{} ← {}", cv.cv, ch.input)),
                        t(format!(": {what}, {} now vs {} in the plant file ", fmt::num_plain(ch.gain), fmt::num(ch.old_gain))),
                        badge(grade_tone(ch.grade), format!("grade {}", grade_letter(ch.grade))),
                    ]);
                    changes.push(it);
                }
            }
        }
        for a in r.alike.iter().filter(|a| a.flagged) {
            causes.push(vec![
                b(a.worse.clone()),
                t(format!(
                    " controls worse than its twin {} (error std ×{})",
                    a.better,
                    a.error_std_ratio.map_or_else(|| NULL.to_string(), fmt::num_plain)
                )),
            ]);
        }
        blocks.push(Block::Panels(vec![
            Panel { title: "Worst CVs".into(), link: Some("cv-limits".into()), items: worst, empty: "No CV left its limits.".into() },
            Panel { title: "MVs stuck at limits".into(), link: Some("mv-limits".into()), items: stuck, empty: "None.".into() },
            Panel { title: "Bad models".into(), link: Some("model".into()), items: bad, empty: "None.".into() },
            Panel { title: "Root causes".into(), link: Some("cause".into()), items: causes, empty: "None found.".into() },
            Panel {
                title: "Model changes".into(),
                link: Some("reident".into()),
                items: changes,
                empty: "No sign change or gain mismatch.".into(),
            },
        ]));
        Section { id: "summary".into(), title: "Summary".into(), blocks }
    }

    fn findings(&mut self) -> Section {
        let r = self.report;
        let mut head = vec!["Severity", "Topic"];
        if self.multi {
            head.push("App");
        }
        head.extend(["Subject", "Finding"]);
        let mut tab = Table::new("All findings, most severe first", &head);
        for f in &r.findings {
            let mut row = vec![vec![badge(sev_tone(f.severity), sev_name(f.severity))], vec![t(f.topic.clone())]];
            if self.multi {
                row.push(vec![t(f.app.clone().unwrap_or_else(|| NULL.into()))]);
            }
            row.extend([vec![b(f.subject.clone())], vec![t(f.text.clone())]]);
            tab.row(row);
        }
        let blocks =
            if r.findings.is_empty() { vec![Block::Para(vec![t("The audit found nothing to report.")])] } else { vec![Block::Table(tab)] };
        Section { id: "findings".into(), title: "All findings".into(), blocks }
    }

    // ---------------------------------------------------------------- service

    fn service(&mut self) -> Section {
        let r = self.report;
        let f = self.frame;
        let mut blocks = vec![Block::Note(vec![t(
            "Service factor: the share of the log with the MPC on (status tag non-zero), over the whole log and over the \
             share with a valid status (§7.4). The longest on stretch is what the trajectories below show.",
        )])];
        let mut tab = Table::new(
            "Service factor per application",
            &[
                "App",
                "Status tag",
                "Service factor#",
                "Of valid status#",
                "Longest on#",
                "Longest on stretch",
                "On samples#",
                "Off samples#",
            ],
        );
        for app in &r.apps {
            tab.row(vec![
                vec![b(app.app.clone())],
                vec![code(app.status_tag.clone())],
                vec![t(fmt::pct_plain(app.service_factor_pct))],
                vec![t(fmt::pct_plain(app.service_factor_known_pct))],
                vec![t(fmt::dur(app.longest_on_s))],
                vec![t(app.longest_on.map_or_else(|| NULL.into(), |s| self.span_text(s.start_sample, s.end_sample)))],
                vec![t(fmt::int(app.on_samples))],
                vec![t(fmt::int(app.off_samples))],
            ]);
        }
        blocks.push(Block::Table(tab));
        let lanes: Vec<StatusLane> = r
            .apps
            .iter()
            .map(|app| StatusLane {
                label: app.app.clone(),
                runs: series::status_runs(f, &app.status_tag, 0, f.len, COLS),
                longest: app.longest_on.map(|s| (self.t_ns(s.start_sample) as f64, self.t_ns(s.end_sample) as f64)),
            })
            .collect();
        let windows: Vec<(f64, String)> = r.windows.iter().map(|w| (self.t_ns(w.start_sample) as f64, w.label.clone())).collect();
        let id = self.id("service-timeline");
        let plot = charts::timeline(
            &id,
            "MPC on/off over the log",
            &format!(
                "Status strip per application from {} to {}; green = on, grey = off; the bracket under each strip marks the longest on stretch; dashed lines are window boundaries.",
                fmt::time(f.start_ns),
                fmt::time(f.time_ns(f.len))
            ),
            f.start_ns as f64,
            f.time_ns(f.len) as f64,
            &lanes,
            &windows,
        );
        blocks.push(Block::Figure(Figure {
            plot,
            caption: vec![t("MPC status over the whole log; the bracket marks the longest on stretch.")],
        }));
        for app in &r.apps {
            if app.windows.is_empty() {
                continue;
            }
            self.app_heading(&mut blocks, app);
            let labels: Vec<String> = app.windows.iter().map(|w| w.label.clone()).collect();
            let values: Vec<Option<f64>> = app.windows.iter().map(|w| Some(w.service_factor_pct)).collect();
            let id = self.id(&format!("service-windows-{}", app.app));
            let plot = charts::vbars(
                &id,
                &format!("{} service factor per window", app.app),
                &format!("Bars: service factor of {} in each window; dashed line: the whole log.", app.app),
                &labels,
                &values,
                super::svg::ON,
                100.0,
                Some((app.service_factor_pct, "whole log")),
            );
            let fig = Block::Figure(Figure { plot, caption: vec![t(format!("{}: service factor per window.", app.app))] });
            let mut tab = Table::new(format!("{} per window", app.app), &["Window", "From", "To", "Service factor#", "Longest on#"]);
            for w in &app.windows {
                tab.row(vec![
                    vec![b(w.label.clone())],
                    vec![t(fmt::time(self.t_ns(w.start_sample)))],
                    vec![t(fmt::time(self.t_ns(w.end_sample)))],
                    vec![t(fmt::pct_plain(w.service_factor_pct))],
                    vec![t(fmt::dur(w.longest_on_s))],
                ]);
            }
            blocks.push(Block::Row(vec![fig, Block::Table(tab)]));
        }
        Section { id: "service".into(), title: "Service factor".into(), blocks }
    }

    // ---------------------------------------------------------------- MV limits

    #[allow(clippy::too_many_arguments)]
    fn limit_traces(
        &self,
        tag: &str,
        lp: Option<&str>,
        high: Option<&Limit>,
        low: Option<&Limit>,
        a: usize,
        e: usize,
        cols: usize,
    ) -> Vec<Trace> {
        let f = self.frame;
        let mut out = Vec::new();
        if let Some(bins) = series::minmax(f, tag, a, e, cols) {
            out.push(Trace { name: "measured".into(), color: PALETTE[0], width: 1.4, dash: Dash::Solid, bins });
        }
        if let Some(bins) = lp.and_then(|lp| series::minmax(f, lp, a, e, cols)) {
            out.push(Trace { name: "LP target".into(), color: PALETTE[3], width: 1.4, dash: Dash::Solid, bins });
        }
        for (name, lim, dash) in [("high limit", high, Dash::Solid), ("low limit", low, Dash::Dashed)] {
            let bins: Option<Vec<Bin>> = match lim {
                Some(Limit::Tag(tg)) => series::minmax(f, tg, a, e, cols),
                Some(Limit::Const(v)) => Some(series::constant(f, *v, a, e, cols)),
                None => None,
            };
            if let Some(bins) = bins {
                out.push(Trace { name: name.into(), color: LIMIT, width: 1.3, dash, bins });
            }
        }
        out
    }

    fn mv_limits(&mut self) -> Section {
        let r = self.report;
        let mut blocks = vec![Block::Note(vec![t(
            "Limit activation: the share of MPC-on time each MV's LP target sits at its high or low limit (Table 7.7). \
             An MV that is always at the limit its cost action pushes to has no freedom left for control (§7.4.1).",
        )])];
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            let rows: Vec<StackRow> = app
                .mvs
                .iter()
                .map(|m| StackRow {
                    label: m.name.clone(),
                    values: vec![m.low_limit_activation_pct, m.free_pct, m.high_limit_activation_pct],
                    note: format!("{}{}", cost_name(m.cost_action), if m.stuck_at_limit { " · stuck at limit" } else { "" }),
                    alert: m.stuck_at_limit,
                })
                .collect();
            let id = self.id(&format!("mv-activation-{}", app.app));
            let plot = charts::stacked_hbars(
                &id,
                &format!("{} MV limit activation", app.app),
                "Per MV, share of MPC-on time the LP target is at the low limit, free between the limits, and at the high limit; the cost action is written on the right.",
                &[("at low limit", PALETTE[0]), ("free", "#9ccfb4"), ("at high limit", PALETTE[1])],
                &rows,
            );
            blocks.push(Block::Figure(Figure {
                plot,
                caption: vec![t(format!("{}: where the MV LP targets sit while the MPC is on.", app.app))],
            }));
            blocks.push(Block::Table(mv_table(app)));
            if let Some(span) = app.longest_on {
                let papp = self.plant_app(&app.app);
                let mut figs = Vec::new();
                for mv in &app.mvs {
                    let pmv = papp.and_then(|p| p.mv.iter().find(|m| m.name == mv.name));
                    let traces = self.limit_traces(
                        &mv.tag,
                        mv.lp_tag.as_deref(),
                        pmv.and_then(|m| m.high.as_ref()),
                        pmv.and_then(|m| m.low.as_ref()),
                        span.start_sample,
                        span.end_sample,
                        420,
                    );
                    if traces.is_empty() {
                        continue;
                    }
                    let id = self.id(&format!("mv-trajectory-{}-{}", app.app, mv.name));
                    let plot = charts::trajectory(
                        &id,
                        &format!("{} {} over the longest MPC-on stretch", app.app, mv.name),
                        &format!(
                            "{} ({}) from {}: the value sent down, its LP target and its limits.",
                            mv.name,
                            mv.tag,
                            self.span_text(span.start_sample, span.end_sample)
                        ),
                        self.t_ns(span.start_sample) as f64,
                        self.t_ns(span.end_sample) as f64,
                        &traces,
                        2,
                        &[],
                        470.0,
                        210.0,
                    );
                    figs.push(Figure { plot, caption: vec![b(mv.name.clone()), t(" "), code(mv.tag.clone())] });
                }
                if !figs.is_empty() {
                    blocks.push(Block::Para(vec![t(format!(
                        "MV moves over the longest MPC-on stretch ({}; cf. Figure 7.8):",
                        self.span_text(span.start_sample, span.end_sample)
                    ))]));
                    blocks.push(Block::Grid(figs));
                }
            }
        }
        Section { id: "mv-limits".into(), title: "MV limit activation".into(), blocks }
    }

    // ---------------------------------------------------------------- CV limits

    fn cv_limits(&mut self) -> Section {
        let r = self.report;
        let mut blocks = vec![Block::Note(vec![t(
            "Limit activation of the CV LP targets (Table 7.8) and violations of the measured CVs with the MPC on, \
             in % of each CV's operating range (Table 7.9).",
        )])];
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            let labels: Vec<String> = app.cvs.iter().map(cv_label).collect();
            let panels = vec![
                BarPanel {
                    title: "Violation, % of operating range".into(),
                    unit: " %",
                    series: vec![
                        BarSeries {
                            name: "mean (violating samples)".into(),
                            color: PALETTE[1],
                            values: app.cvs.iter().map(|c| c.average_violation_pct).collect(),
                        },
                        BarSeries {
                            name: "peak".into(),
                            color: PALETTE[3],
                            values: app.cvs.iter().map(|c| c.peak_violation_pct).collect(),
                        },
                    ],
                    at_least: (0.0, 1.0),
                },
                BarPanel {
                    title: "Share of MPC-on time".into(),
                    unit: " %",
                    series: vec![
                        BarSeries {
                            name: "measurement out of limits".into(),
                            color: PALETTE[0],
                            values: app.cvs.iter().map(|c| c.out_of_limits_pct).collect(),
                        },
                        BarSeries {
                            name: "LP target beyond limits".into(),
                            color: PALETTE[4],
                            values: app.cvs.iter().map(|c| c.lp_out_of_limits_pct).collect(),
                        },
                    ],
                    at_least: (0.0, 1.0),
                },
            ];
            let id = self.id(&format!("cv-violations-{}", app.app));
            let plot = charts::hbars(
                &id,
                &format!("{} CV limit violations", app.app),
                "Per CV: mean and peak violation in % of the operating range (left); share of MPC-on time the measurement is out of limits and the LP target beyond them (right).",
                &labels,
                &panels,
                &[],
            );
            blocks.push(Block::Figure(Figure { plot, caption: vec![t(format!("{}: CV violations with the MPC on.", app.app))] }));
            blocks.push(Block::Table(cv_table(app)));
            // The worst CV's trajectory.
            let worst = worst_order(&app.cvs).into_iter().find(|c| violated(c));
            if let (Some(cv), Some(span)) = (worst, app.longest_on) {
                let pcv = self.plant_app(&app.app).and_then(|p| p.cv.iter().find(|c| c.name == cv.name));
                let traces = self.limit_traces(
                    &cv.tag,
                    cv.lp_tag.as_deref(),
                    pcv.and_then(|c| c.high.as_ref()),
                    pcv.and_then(|c| c.low.as_ref()),
                    span.start_sample,
                    span.end_sample,
                    COLS,
                );
                if !traces.is_empty() {
                    let shade: Vec<(f64, f64, String)> = app
                        .episodes
                        .iter()
                        .filter(|e| e.cv == cv.name && e.start_sample < span.end_sample && e.end_sample > span.start_sample)
                        .map(|e| {
                            (
                                self.t_ns(e.start_sample) as f64,
                                self.t_ns(e.end_sample) as f64,
                                format!(
                                    "{} {} limit, {}, peak {}",
                                    e.cv,
                                    side_name(e.side),
                                    fmt::dur(e.duration_s),
                                    fmt::pct_plain(e.peak_violation_pct)
                                ),
                            )
                        })
                        .collect();
                    let id = self.id(&format!("cv-trajectory-{}-{}", app.app, cv.name));
                    let plot = charts::trajectory(
                        &id,
                        &format!("{} {} over the longest MPC-on stretch", app.app, cv.name),
                        &format!(
                            "{} ({}) from {}: measurement, LP target and limits; shaded: violation episodes.",
                            cv.name,
                            cv.tag,
                            self.span_text(span.start_sample, span.end_sample)
                        ),
                        self.t_ns(span.start_sample) as f64,
                        self.t_ns(span.end_sample) as f64,
                        &traces,
                        2,
                        &shade,
                        WIDE,
                        300.0,
                    );
                    blocks.push(Block::Figure(Figure {
                        plot,
                        caption: vec![
                            b(cv.name.clone()),
                            t(" "),
                            code(cv.tag.clone()),
                            t(format!(
                                ", the CV with the largest violation, over the longest MPC-on stretch ({}, {}; cf. Figure 7.9).",
                                self.span_text(span.start_sample, span.end_sample),
                                fmt::dur(app.longest_on_s)
                            )),
                        ],
                    }));
                }
            }
        }
        Section { id: "cv-limits".into(), title: "CV limits and violations".into(), blocks }
    }

    // ---------------------------------------------------------------- model

    fn model(&mut self) -> Section {
        let r = self.report;
        let mut blocks = Vec::new();
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            let p = app.prediction_horizon;
            blocks.push(Block::Note(vec![t(format!(
                "Fits of the plant file's models over all samples of each span, MPC on and off (Eqs. 7.6–7.7): the simulation fit \
                 (ŷ = G u), the k-step-ahead prediction fits for k = 1 … p = {p} control intervals ({} samples each), and the \
                 model index, the mean of the k-step fits and the simulation fit averaged (Eq. 7.8). A model whose fits fall fast \
                 with k and whose simulation fit is low is a bad model (§7.3.4).",
                app.samples_per_interval
            ))]));
            // Trend small multiples.
            let mut cats: Vec<String> = Vec::new();
            let step = app.step_test.as_ref();
            if step.is_some() {
                cats.push("step test".into());
            }
            cats.extend(short_labels(app.windows.iter().map(|w| w.label.as_str())));
            let mut figs = Vec::new();
            if !app.windows.is_empty() || step.is_some() {
                for cv in &app.cvs {
                    let st = step.and_then(|s| s.cvs.iter().find(|c| c.name == cv.name)).map(|c| &c.model);
                    let per_window = |g: &dyn Fn(&ModelQuality) -> Option<f64>| -> Vec<Option<f64>> {
                        let mut v = Vec::new();
                        if step.is_some() {
                            v.push(st.and_then(g));
                        }
                        v.extend(app.windows.iter().map(|w| w.cvs.iter().find(|c| c.name == cv.name).and_then(|c| g(&c.model))));
                        v
                    };
                    let series = vec![
                        LineSeries {
                            name: "simulation".into(),
                            color: PALETTE[0],
                            dash: Dash::Solid,
                            values: per_window(&|m| m.simulation_fit_pct),
                        },
                        LineSeries { name: "1-step".into(), color: PALETTE[1], dash: Dash::Solid, values: per_window(&|m| k_step(m, 1)) },
                        LineSeries {
                            name: "index".into(),
                            color: PALETTE[2],
                            dash: Dash::Dashed,
                            values: per_window(&|m| m.model_index_pct),
                        },
                    ];
                    let dom = fit_domain(series.iter().flat_map(|s| s.values.iter().flatten()));
                    let id = self.id(&format!("model-trend-{}-{}", app.app, cv.name));
                    let plot = charts::lines(
                        &id,
                        &format!("{} {} model fits per window", app.app, cv.name),
                        &format!("{}: simulation fit, 1-step prediction fit and model index in % for {}.", cv.name, cats.join(", ")),
                        &XAxis::Categories(cats.clone()),
                        &series,
                        dom,
                        " %",
                        step.map(|_| 1),
                        true,
                        360.0,
                        200.0,
                    );
                    let mut caption = vec![b(cv.name.clone()), t(" "), verdict_badge(cv.model.model_verdict)];
                    if let Some(why) = &cv.model.fit_skipped {
                        caption.push(t(format!(" {why}")));
                    }
                    figs.push(Figure { plot, caption });
                }
            }
            if !figs.is_empty() {
                blocks.push(Block::Para(vec![t(if step.is_some() {
                    "Trend per CV: at the step test, then per window (verdict for the whole log):"
                } else {
                    "Trend per CV, per window (verdict for the whole log):"
                })]));
                blocks.push(Block::Grid(figs));
            }
            // k-step curves.
            let with_fits: Vec<&CvStats> = app.cvs.iter().filter(|c| !c.model.prediction_fit_pct.is_empty()).collect();
            if !with_fits.is_empty() {
                let n = with_fits.iter().map(|c| c.model.prediction_fit_pct.len()).max().unwrap_or(1);
                let series: Vec<LineSeries> = with_fits
                    .iter()
                    .enumerate()
                    .map(|(i, c)| LineSeries {
                        name: c.name.clone(),
                        color: PALETTE[i % PALETTE.len()],
                        dash: if i >= PALETTE.len() { Dash::Dashed } else { Dash::Solid },
                        values: c.model.prediction_fit_pct.iter().map(|v| Some(*v)).collect(),
                    })
                    .collect();
                let dom = fit_domain(series.iter().flat_map(|s| s.values.iter().flatten()));
                let id = self.id(&format!("model-kstep-{}", app.app));
                let plot = charts::lines(
                    &id,
                    &format!("{} k-step prediction fits, whole log", app.app),
                    &format!("k-step-ahead prediction fit in % against k = 1 … {n} control intervals, one line per CV."),
                    &XAxis::Steps(n, format!("k, control intervals ({} samples each)", app.samples_per_interval)),
                    &series,
                    dom,
                    " %",
                    None,
                    true,
                    WIDE,
                    280.0,
                );
                blocks.push(Block::Figure(Figure {
                    plot,
                    caption: vec![t(format!(
                        "{}: k-step prediction fit over the whole log (cf. Figures 7.4–7.7); a good model degrades slowly with k.",
                        app.app
                    ))],
                }));
            }
            blocks.push(Block::Table(model_table(app)));
            let skipped: Vec<Rich> = app
                .cvs
                .iter()
                .filter_map(|c| c.model.fit_skipped.as_ref().map(|why| vec![b(c.name.clone()), t(format!(": {why}"))]))
                .collect();
            if !skipped.is_empty() {
                blocks.push(Block::Para(vec![t("Fits not computed:")]));
                blocks.push(Block::List(skipped));
            }
        }
        Section { id: "model".into(), title: "Model quality".into(), blocks }
    }

    // ---------------------------------------------------------------- variance

    fn variance(&mut self) -> Section {
        let r = self.report;
        let mut blocks = vec![Block::Note(vec![t(
            "Variance reduction 100 (1 − σ²on / σ²off) per CV: from the variances of all MPC-on and all MPC-off samples, each \
             about its own mean (Table 7.15), and on equal footing from blocks of equal length, each about its own mean, so \
             neither the length of the periods nor operating-point moves between them decide. It needs MPC-off data.",
        )])];
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            let labels: Vec<String> = app.cvs.iter().map(|c| c.name.clone()).collect();
            let notes: Vec<String> =
                app.cvs.iter().map(|c| format!("on {} · off {} samples", fmt::int(c.on_samples), fmt::int(c.off_samples))).collect();
            let id = self.id(&format!("variance-{}", app.app));
            let plot = charts::hbars(
                &id,
                &format!("{} variance reduction with the MPC on", app.app),
                "Per CV, variance reduction in % (all samples and equal blocks); right: MPC-on and MPC-off samples used.",
                &labels,
                &[BarPanel {
                    title: "Variance reduction, %".into(),
                    unit: " %",
                    series: vec![
                        BarSeries {
                            name: "all samples (Table 7.15)".into(),
                            color: PALETTE[2],
                            values: app.cvs.iter().map(|c| c.variance_reduction_pct).collect(),
                        },
                        BarSeries {
                            name: "equal blocks".into(),
                            color: "#9ccfb4",
                            values: app.cvs.iter().map(|c| c.variance_reduction_blocked_pct).collect(),
                        },
                    ],
                    at_least: (0.0, 10.0),
                }],
                &notes,
            );
            blocks.push(Block::Figure(Figure { plot, caption: vec![t(format!("{}: variance with the MPC on against off.", app.app))] }));
            let mut tab = Table::new(
                format!("{} variance on vs off", app.app),
                &[
                    "CV",
                    "Tag",
                    "Mean on#",
                    "Mean off#",
                    "Var. on#",
                    "Var. off#",
                    "Reduction#",
                    "Block var. on#",
                    "Block var. off#",
                    "Reduction (blocks)#",
                    "On samples#",
                    "Off samples#",
                ],
            );
            for c in &app.cvs {
                tab.row(vec![
                    vec![b(c.name.clone())],
                    vec![code(c.tag.clone())],
                    vec![t(fmt::num(c.mean_on))],
                    vec![t(fmt::num(c.mean_off))],
                    vec![t(fmt::num(c.variance_on))],
                    vec![t(fmt::num(c.variance_off))],
                    vec![t(fmt::pct(c.variance_reduction_pct))],
                    vec![t(fmt::num(c.variance_on_blocked))],
                    vec![t(fmt::num(c.variance_off_blocked))],
                    vec![t(fmt::pct(c.variance_reduction_blocked_pct))],
                    vec![t(fmt::int(c.on_samples))],
                    vec![t(fmt::int(c.off_samples))],
                ]);
            }
            blocks.push(Block::Table(tab));
        }
        Section { id: "variance".into(), title: "Variance on vs off".into(), blocks }
    }

    // ---------------------------------------------------------------- cause

    fn cause(&mut self) -> Section {
        let r = self.report;
        let f = self.frame;
        let mut blocks = vec![Block::Note(vec![t(
            "CV limit-violation episodes with the MPC on, grouped into incidents (overlapping episodes). The first CV of an \
             incident to violate initiates it; a lower-ranked CV that violates after the MVs moved was given up by the MPC \
             for a more important one (§7.4.2). Movers are the LP targets and tags that moved around the incident's start.",
        )])];
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            let mut lanes: Vec<EventLane> = Vec::new();
            for cv in &app.cvs {
                let events: Vec<(f64, f64, &'static str, String)> = app
                    .episodes
                    .iter()
                    .filter(|e| e.cv == cv.name)
                    .map(|e| {
                        let col = if e.initiating {
                            "#b71c1c"
                        } else if e.sacrificed {
                            PALETTE[4]
                        } else {
                            WARN
                        };
                        (self.t_ns(e.start_sample) as f64, self.t_ns(e.end_sample) as f64, col, e.text.clone())
                    })
                    .collect();
                if !events.is_empty() {
                    lanes.push(EventLane { label: cv_label(cv), events });
                }
            }
            let on = series::status_runs(f, &app.status_tag, 0, f.len, COLS);
            let id = self.id(&format!("episodes-{}", app.app));
            let plot = charts::lanes(
                &id,
                &format!("{} violation episodes", app.app),
                "One lane per CV with episodes over the whole log: dark red = initiating an incident, purple = sacrificed, orange = following; green band: MPC on.",
                f.start_ns as f64,
                f.time_ns(f.len) as f64,
                &lanes,
                on.as_deref(),
                &[
                    LegendItem { label: "initiating", color: "#b71c1c", key: Key::Box },
                    LegendItem { label: "sacrificed", color: PALETTE[4], key: Key::Box },
                    LegendItem { label: "following", color: WARN, key: Key::Box },
                ],
            );
            blocks.push(Block::Figure(Figure {
                plot,
                caption: vec![t(format!("{}: when each CV left its limits with the MPC on.", app.app))],
            }));
            if app.episodes.is_empty() {
                continue;
            }
            // Incident accounts.
            let mut by_incident: BTreeMap<usize, Vec<&ViolationEpisode>> = BTreeMap::new();
            for e in &app.episodes {
                by_incident.entry(e.incident).or_default().push(e);
            }
            // The largest incidents (by peak violation) when there are many,
            // in time order.
            let peak = |eps: &Vec<&ViolationEpisode>| eps.iter().map(|e| e.peak_violation_pct).fold(f64::NEG_INFINITY, f64::max);
            let mut chosen: Vec<(&usize, &Vec<&ViolationEpisode>)> = by_incident.iter().collect();
            if chosen.len() > MAX_INCIDENTS {
                chosen.sort_by(|a, b| peak(b.1).total_cmp(&peak(a.1)));
                chosen.truncate(MAX_INCIDENTS);
                chosen.sort_by_key(|(n, _)| **n);
                blocks.push(Block::Para(vec![t(format!(
                    "The {MAX_INCIDENTS} largest of {} incidents (by peak violation):",
                    by_incident.len()
                ))]));
            }
            let mut items: Vec<Rich> = Vec::new();
            for (n, eps) in chosen {
                let mut eps = eps.clone();
                eps.sort_by_key(|e| (!e.initiating, e.start_sample));
                let start = eps.iter().map(|e| e.start_sample).min().unwrap_or(0);
                let mut it = vec![b(format!("Incident {n}")), t(format!(" ({}): ", fmt::time(self.t_ns(start))))];
                it.push(t(eps.iter().map(|e| e.text.as_str()).collect::<Vec<_>>().join(" ")));
                items.push(it);
            }
            blocks.push(Block::List(items));
            let mut tab = Table::new(
                format!("{} violation episodes", app.app),
                &["Incident#", "CV", "Rank#", "Side", "Start", "Duration#", "Peak#", "Role", "Moved first (lead)"],
            );
            // The largest episodes when there are many, in time order.
            let mut shown: Vec<&ViolationEpisode> = app.episodes.iter().collect();
            if shown.len() > MAX_EPISODES {
                shown.sort_by(|a, b| b.peak_violation_pct.total_cmp(&a.peak_violation_pct));
                shown.truncate(MAX_EPISODES);
                shown.sort_by_key(|e| (e.start_sample, e.incident));
            }
            for e in shown {
                let role = if e.initiating {
                    vec![badge(Tone::Alarm, "initiating")]
                } else if e.sacrificed {
                    vec![badge(Tone::Warning, "sacrificed"), t(format!(" for {}", e.follows.as_deref().unwrap_or(NULL)))]
                } else {
                    vec![t(format!("follows {}", e.follows.as_deref().unwrap_or(NULL)))]
                };
                let movers = if e.movers.is_empty() {
                    NULL.to_string()
                } else {
                    e.movers
                        .iter()
                        .map(|m| {
                            let arrow = match m.direction.as_str() {
                                "up" => "↑",
                                "down" => "↓",
                                _ => "",
                            };
                            let lead = if m.lead_s > 0.0 {
                                format!("{} before", fmt::dur(m.lead_s))
                            } else if m.lead_s < 0.0 {
                                format!("{} after", fmt::dur(-m.lead_s))
                            } else {
                                "at the start".into()
                            };
                            format!("{}{arrow} {lead}", m.name)
                        })
                        .collect::<Vec<_>>()
                        .join("; ")
                };
                tab.row(vec![
                    vec![t(e.incident.to_string())],
                    vec![b(e.cv.clone())],
                    vec![t(e.rank.map_or_else(|| NULL.into(), |r| r.to_string()))],
                    vec![t(side_name(e.side))],
                    vec![t(fmt::time(self.t_ns(e.start_sample)))],
                    vec![t(fmt::dur(e.duration_s))],
                    vec![t(fmt::pct_plain(e.peak_violation_pct))],
                    role,
                    vec![t(movers)],
                ]);
            }
            blocks.push(Block::Table(tab));
            if app.episodes.len() > MAX_EPISODES {
                blocks.push(Block::Note(vec![t(format!(
                    "The {MAX_EPISODES} largest of {} episodes (by peak violation), in time order; all are in the JSON report.",
                    app.episodes.len()
                ))]));
            }
        }
        Section { id: "cause".into(), title: "Cause and effect".into(), blocks }
    }

    // ---------------------------------------------------------------- regulatory

    fn regulatory(&mut self) -> Section {
        let r = self.report;
        let mut blocks = vec![Block::Note(vec![t(
            "The PID loops under the MPC (§7.4.2): control error e = sp − pv, its standard deviation in % of the pv range \
             (over all samples, and over stretches with no set-point move — the loop alone), IAE per hour, the regularity \
             of its oscillation (> 1: a regular oscillation), valve travel and modes.",
        )])];
        if r.loops.is_empty() {
            blocks.push(Block::Para(vec![t("The plant file describes no loops.")]));
            return Section { id: "regulatory".into(), title: "Regulatory layer".into(), blocks };
        }
        let labels: Vec<String> = r.loops.iter().map(|l| l.loop_name.clone()).collect();
        let notes: Vec<String> = r
            .loops
            .iter()
            .map(|l| {
                r.alike
                    .iter()
                    .find(|a| a.worse == l.loop_name && a.flagged)
                    .map(|a| format!("worse than {} (×{})", a.better, a.error_std_ratio.map_or_else(|| NULL.into(), fmt::num_plain)))
                    .unwrap_or_default()
            })
            .collect();
        let id = self.id("regulatory");
        let plot = charts::hbars(
            &id,
            "Control error of the regulatory loops",
            "Per loop, standard deviation of the control error in % of the pv range, over all samples and over stretches with no set-point move; right: alike loops flagged.",
            &labels,
            &[BarPanel {
                title: "Control-error std, % of pv range".into(),
                unit: " %",
                series: vec![
                    BarSeries { name: "all samples".into(), color: PALETTE[0], values: r.loops.iter().map(|l| l.error_std_pct).collect() },
                    BarSeries {
                        name: "no set-point move".into(),
                        color: PALETTE[5],
                        values: r.loops.iter().map(|l| l.quiet_error_std_pct).collect(),
                    },
                ],
                at_least: (0.0, 1.0),
            }],
            &notes,
        );
        blocks.push(Block::Figure(Figure { plot, caption: vec![t("Control error per loop (cf. Figure 7.10).")] }));
        let mut tab = Table::new(
            "Regulatory loop KPIs",
            &[
                "Loop",
                "Unit",
                "Under MPC",
                "Samples#",
                "Error std#",
                "Quiet error std#",
                "IAE/h#",
                "Osc. index#",
                "Osc. period#",
                "Valve travel/day#",
                "Manual#",
                "Auto#",
                "Cascade#",
            ],
        );
        for l in &r.loops {
            tab.row(vec![
                vec![b(l.loop_name.clone())],
                vec![t(l.unit.clone().unwrap_or_else(|| NULL.into()))],
                vec![t(l.under_mpc.clone().unwrap_or_else(|| NULL.into()))],
                vec![t(fmt::int(l.samples))],
                vec![t(fmt::pct(l.error_std_pct))],
                vec![t(fmt::pct(l.quiet_error_std_pct))],
                vec![t(fmt::num(l.iae_per_hour))],
                vec![t(fmt::num(l.oscillation_index))],
                vec![t(l.oscillation_period_s.map_or_else(|| NULL.into(), fmt::dur))],
                vec![t(fmt::pct(l.valve_travel_pct_per_day))],
                vec![t(fmt::pct(l.manual_pct))],
                vec![t(fmt::pct(l.auto_pct))],
                vec![t(fmt::pct(l.cascade_pct))],
            ]);
        }
        blocks.push(Block::Table(tab));
        if !r.alike.is_empty() {
            blocks.push(Block::Heading("Loops that should behave alike".into()));
            let mut tab =
                Table::new("Alike loops compared", &["Worse", "Better", "Error std ratio#", "Valve travel ratio#", "Flagged", "Reading"]);
            for a in &r.alike {
                tab.row(vec![
                    vec![b(a.worse.clone())],
                    vec![t(a.better.clone())],
                    vec![t(a.error_std_ratio.map_or_else(|| NULL.into(), |v| format!("×{}", fmt::num_plain(v))))],
                    vec![t(a.valve_travel_ratio.map_or_else(|| NULL.into(), |v| format!("×{}", fmt::num_plain(v))))],
                    vec![if a.flagged { badge(Tone::Alarm, "yes") } else { t("no") }],
                    vec![t(a.text.clone())],
                ]);
            }
            blocks.push(Block::Table(tab));
        }
        Section { id: "regulatory".into(), title: "Regulatory layer".into(), blocks }
    }

    // ---------------------------------------------------------------- reident

    fn reident(&mut self) -> Section {
        let r = self.report;
        let mut blocks = vec![Block::Note(vec![t(
            "Models re-identified from routine operating data (§7.7, high-order ARX reduced per channel), graded A (very good) \
             to D (poor) by the error bound relative to the model's size over the control band. Grade A and B channels are \
             drawn against the plant file's model; a sign change or a gain outside the tolerated ratio is flagged. C and D \
             channels are too uncertain to draw.",
        )])];
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            if app.reident.is_empty() {
                blocks.push(Block::Para(vec![t("Re-identification was not run.")]));
                continue;
            }
            let mut tab = Table::new(
                format!("{} re-identified channels", app.app),
                &["CV", "Input", "Grade", "Relative bound#", "Gain ± 3σ#", "Plant-file gain#", "Delay#", "Flags"],
            );
            for cv in &app.reident {
                let mut head = vec![b(cv.cv.clone()), t(" "), code(cv.tag.clone())];
                match &cv.skipped {
                    Some(why) => head.push(t(format!(": not identified — {why}"))),
                    None => head.push(t(format!(": {} samples, ARX order {}.", fmt::int(cv.samples), cv.arx_order))),
                }
                blocks.push(Block::Para(head));
                let mut figs = Vec::new();
                let mut weak: Vec<Rich> = Vec::new();
                for ch in &cv.channels {
                    let mut flags: Vec<Span> = Vec::new();
                    if ch.sign_change {
                        flags.push(badge(Tone::Alarm, "sign change"));
                    }
                    if ch.gain_mismatch {
                        if !flags.is_empty() {
                            flags.push(t(" "));
                        }
                        flags.push(badge(Tone::Warning, "gain mismatch"));
                    }
                    let gain_text = match ch.old_gain {
                        Some(g) => format!("gain {}, plant file {}", fmt::gain_pm(ch.gain, ch.gain_bound), fmt::num_plain(g)),
                        None => format!("gain {}, no model in the plant file", fmt::gain_pm(ch.gain, ch.gain_bound)),
                    };
                    if let Some(why) = &ch.skipped {
                        // No model: the numbers are placeholders.
                        tab.row(vec![
                            vec![b(cv.cv.clone())],
                            vec![t(ch.input.clone())],
                            vec![badge(grade_tone(ch.grade), grade_letter(ch.grade))],
                            vec![t(NULL)],
                            vec![t(NULL)],
                            vec![t(fmt::num(ch.old_gain))],
                            vec![t(NULL)],
                            vec![t(format!("not identified: {why}"))],
                        ]);
                        weak.push(vec![
                            b(ch.input.clone()),
                            t(" "),
                            code(ch.tag.clone()),
                            t(": "),
                            badge(grade_tone(ch.grade), format!("grade {}", grade_letter(ch.grade))),
                            t(format!(" not identified — {why}.")),
                        ]);
                        continue;
                    }
                    tab.row(vec![
                        vec![b(cv.cv.clone())],
                        vec![t(ch.input.clone())],
                        vec![badge(grade_tone(ch.grade), grade_letter(ch.grade))],
                        vec![t(fmt::num_plain(ch.relative_bound))],
                        vec![t(fmt::gain_pm(ch.gain, ch.gain_bound))],
                        vec![t(fmt::num(ch.old_gain))],
                        vec![t(ch.delay.to_string())],
                        if flags.is_empty() { vec![t(NULL)] } else { flags.clone() },
                    ]);
                    if matches!(ch.grade, Grade::A | Grade::B) {
                        let id = self.id(&format!("reident-{}-{}-{}", app.app, cv.cv, ch.input));
                        let plot = charts::step_overlay(
                            &id,
                            &format!("{} ← {} step response, grade {}", cv.cv, ch.input, grade_letter(ch.grade)),
                            &format!(
                                "Unit step response of {} to {}: re-identified (solid) and plant file (dashed); {gain_text}.",
                                cv.cv, ch.input
                            ),
                            cv.period_s,
                            &ch.step,
                            ch.old_step.as_deref(),
                            (grade_letter(ch.grade), grade_color(ch.grade)),
                        );
                        let mut caption = vec![
                            b(format!("{} ← {}", cv.cv, ch.input)),
                            t(" "),
                            badge(grade_tone(ch.grade), format!("grade {}", grade_letter(ch.grade))),
                        ];
                        if !flags.is_empty() {
                            caption.push(t(" "));
                            caption.extend(flags);
                        }
                        caption.push(t(format!(" {gain_text}")));
                        figs.push(Figure { plot, caption });
                    } else {
                        weak.push(vec![
                            b(ch.input.clone()),
                            t(" "),
                            code(ch.tag.clone()),
                            t(": "),
                            badge(grade_tone(ch.grade), format!("grade {}", grade_letter(ch.grade))),
                            t(format!(" {gain_text} — not drawn.")),
                        ]);
                    }
                }
                if !figs.is_empty() {
                    blocks.push(Block::Grid(figs));
                }
                if !weak.is_empty() {
                    blocks.push(Block::List(weak));
                }
            }
            if !tab.rows.is_empty() {
                blocks.push(Block::Table(tab));
            }
        }
        Section { id: "reident".into(), title: "Re-identification".into(), blocks }
    }

    // ---------------------------------------------------------------- notes

    fn notes(&mut self, meta: &ReportMeta) -> Section {
        let r = self.report;
        let mut blocks = Vec::new();
        if !r.skipped.is_empty() {
            blocks.push(Block::Heading("Not computed".into()));
            blocks.push(Block::List(r.skipped.iter().map(|s| vec![b(s.what.clone()), t(format!(": {}", s.reason))]).collect()));
        }
        if !r.windows.is_empty() {
            blocks.push(Block::Heading("Windows".into()));
            let mut tab = Table::new("Calendar windows of the trends", &["Window", "From", "To", "Samples#"]);
            for w in &r.windows {
                tab.row(vec![
                    vec![b(w.label.clone())],
                    vec![t(fmt::time(self.t_ns(w.start_sample)))],
                    vec![t(fmt::time(self.t_ns(w.end_sample)))],
                    vec![t(fmt::int(w.end_sample.saturating_sub(w.start_sample)))],
                ]);
            }
            blocks.push(Block::Table(tab));
        }
        blocks.push(Block::Heading("About this report".into()));
        blocks.push(Block::Para(vec![
            t(format!("Written by forensics {} from ", meta.forensics_version)),
            code(meta.command.clone()),
            t(format!(
                ". It implements the MPC audit of H. Jiang's thesis (2008), ch. 7. Times are UTC. Percentages of time are of \
                 MPC-on time unless said otherwise; \"{NULL}\" marks a value that could not be computed (no MPC-off data, no \
                 limit, no model). The numbers are those of the JSON report and findings.parquet; this page only draws them."
            )),
        ]));
        Section { id: "notes".into(), title: "Notes".into(), blocks }
    }
}

/// Window labels for a crowded axis: a year prefix common to all dropped
/// (`2024-W20` → `W20`, `2024-05-13` → `05-13`).
fn short_labels<'l>(labels: impl Iterator<Item = &'l str>) -> Vec<String> {
    let labels: Vec<&str> = labels.collect();
    let prefix = labels.first().and_then(|l| l.get(..5)).filter(|p| p.ends_with('-') && p[..4].chars().all(|c| c.is_ascii_digit()));
    match prefix {
        Some(p) if labels.iter().all(|l| l.starts_with(p) && l.len() > 5) => labels.iter().map(|l| l[5..].to_string()).collect(),
        _ => labels.iter().map(|l| l.to_string()).collect(),
    }
}

fn side_name(s: Side) -> &'static str {
    match s {
        Side::High => "high",
        Side::Low => "low",
    }
}

fn mv_table(app: &AppAudit) -> Table {
    let mut tab = Table::new(
        format!("{} MV limit activation (cf. Table 7.7)", app.app),
        &["MV", "Set-point tag", "LP target", "Cost action", "At high limit#", "At low limit#", "Free#", "Stuck", "MPC-on samples#"],
    );
    for m in &app.mvs {
        tab.row(mv_row(m));
    }
    tab
}

fn mv_row(m: &MvStats) -> Vec<Rich> {
    vec![
        vec![b(m.name.clone())],
        vec![code(m.tag.clone())],
        vec![opt_text(&m.lp_tag)],
        vec![t(cost_name(m.cost_action))],
        vec![t(fmt::pct(m.high_limit_activation_pct))],
        vec![t(fmt::pct(m.low_limit_activation_pct))],
        vec![t(fmt::pct(m.free_pct))],
        vec![if m.stuck_at_limit { badge(Tone::Alarm, "stuck") } else { t("no") }],
        vec![t(fmt::int(m.on_samples))],
    ]
}

fn cv_table(app: &AppAudit) -> Table {
    let mut tab = Table::new(
        format!("{} CV limits and violations (cf. Tables 7.8 and 7.9)", app.app),
        &[
            "CV",
            "Tag",
            "Rank#",
            "Objective",
            "LP at high#",
            "LP at low#",
            "LP beyond#",
            "Out of limits#",
            "Mean viol.#",
            "Mean viol., all on-time#",
            "Peak viol.#",
            "Range#",
        ],
    );
    for c in &app.cvs {
        tab.row(vec![
            vec![b(c.name.clone())],
            vec![code(c.tag.clone())],
            vec![t(c.rank.map_or_else(|| NULL.into(), |r| r.to_string()))],
            vec![t(objective_name(c.objective))],
            vec![t(fmt::pct(c.high_limit_activation_pct))],
            vec![t(fmt::pct(c.low_limit_activation_pct))],
            vec![t(fmt::pct(c.lp_out_of_limits_pct))],
            vec![t(fmt::pct(c.out_of_limits_pct))],
            vec![t(fmt::pct(c.average_violation_pct))],
            vec![t(fmt::pct(c.average_violation_all_pct))],
            vec![t(fmt::pct(c.peak_violation_pct))],
            vec![t(fmt::num(c.operating_range))],
        ]);
    }
    tab
}

fn model_table(app: &AppAudit) -> Table {
    let p = app.prediction_horizon;
    let step = app.step_test.as_ref();
    let p_head = format!("{p}-step fit#");
    let mut head = vec!["CV", "Simulation fit#", "1-step fit#", p_head.as_str(), "Model index#", "Verdict", "Noise model", "Fit samples#"];
    if step.is_some() {
        head.extend(["Step test: simulation#", "Step test: index#"]);
    }
    let mut tab = Table::new(format!("{} model quality, whole log (cf. Tables 7.4–7.6)", app.app), &head);
    for c in &app.cvs {
        let m = &c.model;
        let mut row = vec![
            vec![b(c.name.clone())],
            vec![t(fmt::pct(m.simulation_fit_pct))],
            vec![t(fmt::pct(k_step(m, 1)))],
            vec![t(fmt::pct(m.prediction_fit_pct.last().copied()))],
            vec![t(fmt::pct(m.model_index_pct))],
            vec![verdict_badge(m.model_verdict)],
            vec![t(m.noise_model.clone().unwrap_or_else(|| NULL.into()))],
            vec![t(fmt::int(m.fit_samples))],
        ];
        if let Some(s) = step {
            let sm = s.cvs.iter().find(|x| x.name == c.name).map(|x| &x.model);
            row.push(vec![t(fmt::pct(sm.and_then(|m| m.simulation_fit_pct)))]);
            row.push(vec![t(fmt::pct(sm.and_then(|m| m.model_index_pct)))]);
        }
        tab.row(row);
    }
    tab
}
