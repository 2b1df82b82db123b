//! What the report says: the audit's results arranged as a [`Doc`] — the
//! one-screen summary, then one section per topic of ch. 7 with its plot,
//! each in its own file. Values come from the [`AuditReport`] as they are;
//! the frame is read only to draw (status strips, trajectories, decimated
//! per pixel column).
//!
//! This module holds what the sections share: the [`Builder`] they are
//! methods of (plot ids, times, the plant's applications), the labels and
//! tones of the audit's enums, and the MV/CV limit trajectories.

mod cause;
mod cv_limits;
mod findings;
mod model;
mod mv_limits;
mod notes;
mod oscillation;
mod regulatory;
mod reident;
mod service;
mod summary;
mod variance;

use super::ReportMeta;
use super::charts::Trace;
use super::doc::{Block, Doc, Rich, Span, Tone, badge, code, t};
use super::fmt::{self, NULL};
use super::series::{self, Bin};
use super::svg::{Dash, LIMIT, PALETTE};
use crate::diag::mpc::{AppAudit, AuditReport, CvStats, Grade, ModelQuality, ModelVerdict, Severity, Side};
use crate::frame::TagFrame;
use crate::plant::{CostAction, Limit, MpcApp, Plant};

/// Pixel columns the full-width time plots decimate to.
const COLS: usize = 900;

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
        b.oscillation(),
        b.reident(),
        b.notes(meta),
    ];
    // The plant's own name when the file gives one, else its path.
    let plant_name = plant.file.name.clone().unwrap_or_else(|| meta.plant.clone());
    Doc { title: format!("MPC health audit — {plant_name}"), meta: b.meta(meta), sections }
}

/// The report being built: each section is one of its methods, in its own
/// file. `seq` numbers the plots in document order (their ids and file
/// names), so the order of the calls in [`build`] is the order of the ids.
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

fn cost_name(c: CostAction) -> &'static str {
    match c {
        CostAction::Maximize => "maximize ↑",
        CostAction::Minimize => "minimize ↓",
        CostAction::None => "no cost",
    }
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

    /// The trajectories of an MV or CV over samples `a..e` in `cols`
    /// columns: the measured tag, its LP target, its limits (tags or
    /// constants).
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
}

fn side_name(s: Side) -> &'static str {
    match s {
        Side::High => "high",
        Side::Low => "low",
    }
}
