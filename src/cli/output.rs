//! What the commands write: progress and notes on stderr, JSON documents
//! (with log times beside sample indices), the files of `-o DIR`, Rerun
//! recordings of one diagnostic.

use std::io::{IsTerminal, Write};
use std::path::Path;

use anyhow::Result;
use serde::Serialize;

use super::args::{Global, RerunArgs};
use crate::diag::mismatch::app::AppMismatch;
use crate::diag::plantwide::{self, OscillationReport, PlantwideOptions, Selection};
use crate::diag::validation::loops::ValidationReport;
use crate::error::Error;
pub use crate::frame::human_duration;
use crate::frame::{TagFrame, rfc3339};
use crate::plant::Plant;
use crate::segment::Segmentation;

/// Whether progress may be drawn: not quiet, and stdout and stderr are terminals.
pub fn show_progress(g: &Global) -> bool {
    !g.quiet && std::io::stdout().is_terminal() && std::io::stderr().is_terminal()
}

/// A spinner on stderr (hidden when progress is off).
pub fn spinner(g: &Global, msg: String) -> indicatif::ProgressBar {
    if !show_progress(g) {
        return indicatif::ProgressBar::hidden();
    }
    let pb = indicatif::ProgressBar::new_spinner();
    pb.set_style(indicatif::ProgressStyle::with_template("{spinner} {msg} [{elapsed}]").expect("valid template"));
    pb.enable_steady_tick(std::time::Duration::from_millis(120));
    pb.set_message(msg);
    pb
}

/// A note for the user on stderr, unless `--quiet`.
pub fn note(g: &Global, msg: &str) {
    if !g.quiet {
        eprintln!("{msg}");
    }
}

/// Print a JSON document on stdout.
pub fn print_json<T: serde::Serialize>(v: &T) -> Result<()> {
    let mut out = std::io::stdout().lock();
    serde_json::to_writer_pretty(&mut out, v)?;
    writeln!(out)?;
    Ok(())
}

/// Give every `{"start_sample", "end_sample"}` object of a JSON document the
/// log times of those samples as `"start"` and `"end"` (RFC 3339), so that
/// scripts and people need not convert sample indices.
pub fn annotate_times(v: &mut serde_json::Value, frame: &TagFrame) {
    use serde_json::Value;
    match v {
        Value::Object(m) => {
            if let (Some(a), Some(b)) = (m.get("start_sample").and_then(Value::as_u64), m.get("end_sample").and_then(Value::as_u64)) {
                m.entry("start").or_insert_with(|| Value::String(rfc3339(frame.time_ns(a as usize))));
                m.entry("end").or_insert_with(|| Value::String(rfc3339(frame.time_ns(b as usize))));
            }
            m.values_mut().for_each(|x| annotate_times(x, frame));
        }
        Value::Array(a) => a.iter_mut().for_each(|x| annotate_times(x, frame)),
        _ => {}
    }
}

/// A single-diagnostic recording: the tags of `frame`, then what `write`
/// adds, opened on the diagnostics tab; notes where it went. Nothing
/// without a destination in `rerun`.
pub fn record_diagnostic(
    rerun: &RerunArgs,
    plant: &Plant,
    frame: &TagFrame,
    g: &Global,
    write: impl FnOnce(&mut dyn crate::sink::Sink) -> Result<(), Error>,
) -> Result<()> {
    use crate::sink::Sink;
    let Some(target) = rerun.target() else { return Ok(()) };
    let app_id = plant.file.name.clone().unwrap_or_else(|| "forensics".into());
    let mut sink = crate::sink::rerun::RerunSink::open(&target, &app_id, &rerun.options(), Some(frame.start_ns))?;
    sink.write_frame(frame, Some(plant))?;
    sink.focus_diagnostics();
    write(&mut sink)?;
    let summary = sink.finish()?;
    note(g, &format!("recording: {} entities written to {}", summary.entities.len(), summary.target));
    Ok(())
}

/// A report as a JSON document for `command`: sample ranges annotated with
/// log times, plus the command, the log and the time of sample 0.
pub fn report_document<T: serde::Serialize>(command: &str, log: &str, frame: &TagFrame, r: &T) -> Result<serde_json::Value> {
    let mut v = serde_json::to_value(r)?;
    annotate_times(&mut v, frame);
    let m = v.as_object_mut().expect("a struct serialises to an object");
    m.insert("command".into(), command.into());
    m.insert("log".into(), log.into());
    m.insert("start".into(), rfc3339(frame.start_ns).into());
    m.entry("period_s").or_insert_with(|| frame.period_secs().into());
    Ok(v)
}

/// Sample `k`'s time as `2024-06-10 08:00:00` (for text reports).
pub fn clock(frame: &TagFrame, k: usize) -> String {
    rfc3339(frame.time_ns(k)).trim_end_matches('Z').replacen('T', " ", 1)
}

/// `validate --json` (and `replay --json`'s `validation`).
pub fn validation_document(log: &str, frame: &TagFrame, r: &ValidationReport) -> Result<serde_json::Value> {
    report_document("validate", log, frame, r)
}

/// `mismatch --json` (and each of `replay --json`'s `mismatch`).
pub fn mismatch_document(log: &str, frame: &TagFrame, r: &AppMismatch) -> Result<serde_json::Value> {
    report_document("mismatch", log, frame, r)
}

/// Write `doc` as pretty JSON to `dir/name` (creating `dir`); returns the path.
pub fn write_json<T: Serialize>(dir: &Path, name: &str, doc: &T) -> Result<std::path::PathBuf> {
    std::fs::create_dir_all(dir).map_err(|e| Error::Io(e).at_path(dir))?;
    let path = dir.join(name);
    let mut text = serde_json::to_string_pretty(doc)?;
    text.push('\n');
    std::fs::write(&path, text).map_err(|e| Error::Io(e).at_path(&path))?;
    Ok(path)
}

/// The recording's application id: the plant's name, else the log's stem.
pub fn app_id(plant: Option<&Plant>, log: &Path) -> String {
    plant
        .and_then(|p| p.file.name.clone())
        .or_else(|| log.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "forensics".into())
}

/// [`plantwide::analyse`] with a progress bar over the windows.
pub fn analyse_plantwide(
    frame: &TagFrame,
    plant: Option<&Plant>,
    sel: &Selection,
    o: &PlantwideOptions,
    g: &Global,
) -> Result<OscillationReport, Error> {
    let pb = if show_progress(g) && sel.windows.len() > 1 {
        let pb = indicatif::ProgressBar::new(sel.windows.len() as u64);
        pb.set_style(
            indicatif::ProgressStyle::with_template("{msg} {bar:30} {pos}/{len} windows [{elapsed}<{eta}]").expect("valid template"),
        );
        pb.set_message("oscillation analysis");
        pb
    } else {
        spinner(g, format!("oscillation analysis of {} tags × {} samples", sel.columns.len(), frame.len))
    };
    let r = plantwide::analyse(frame, plant, sel, o, &mut |_| pb.inc(1));
    pb.finish_and_clear();
    r
}

/// `segment --json` (schema: `schemas/segment.schema.json`; also
/// `replay --json`'s `segments`).
#[derive(Debug, Serialize)]
pub struct SegmentReport {
    /// The log.
    pub file: String,
    /// First grid point.
    pub start: String,
    /// Last grid point.
    pub end: String,
    /// Grid period, seconds.
    pub period_s: f64,
    /// Operating periods, by start.
    pub periods: Vec<PeriodOut>,
    /// Service factor per MPC app.
    pub mpc: Vec<MpcOut>,
    /// Tags with many gaps, summarised (their gaps are in `periods` too).
    pub repeated_gaps: Vec<GapsOut>,
    /// Tags the grid held across their holes without a rule of the user's
    /// (`frame::AutoHold`).
    pub held_tags: Vec<HeldOut>,
}

/// A tag held across its holes without a rule of the user's.
#[derive(Debug, Serialize)]
pub struct HeldOut {
    /// The tag.
    pub tag: String,
    /// A state (mode, set point, status, limit).
    pub state: bool,
    /// Grid points filled.
    pub filled_samples: usize,
    /// The usual hole, seconds (0 for a state whose holes do not look
    /// stored on change).
    pub usual_s: f64,
    /// The longest hole filled, seconds.
    pub longest_s: f64,
}

/// The repeated gaps of one tag.
#[derive(Debug, Serialize)]
pub struct GapsOut {
    /// The tag.
    pub tag: String,
    /// Number of gaps.
    pub count: usize,
    /// Median gap length, seconds.
    pub typical_s: f64,
    /// Longest gap, seconds.
    pub longest_s: f64,
    /// Start of the first gap (RFC 3339).
    pub first_start: String,
    /// End of the last gap (RFC 3339).
    pub last_end: String,
    /// Whether the tag looks stored on change (many short gaps).
    pub stored_on_change: bool,
    /// The `--hold TAG=D` that would fill nine in ten of its gaps, when it
    /// looks stored on change.
    pub suggested_hold: Option<String>,
}

/// `--hold TAG=D` for a tag with gaps of up to `samples` grid points.
pub fn hold_flag(tag: &str, samples: usize, period_ns: i64) -> String {
    let secs = (samples as i64 * period_ns).div_euclid(1_000_000_000);
    format!("{tag}={}", crate::frame::flag_duration(secs as f64))
}

/// An RFC 3339 UTC time of a report as printed: in `tz` when given.
pub fn shown(t: &str, tz: Option<chrono_tz::Tz>) -> String {
    match (tz, crate::frame::parse_rfc3339(t)) {
        (Some(z), Some(ns)) => crate::source::historian::local_rfc3339(ns, Some(z)),
        _ => t.to_string(),
    }
}

/// One period.
#[derive(Debug, Serialize)]
pub struct PeriodOut {
    /// `mpc_on`, `mpc_off`, `gap`, `bad_data`, `flatline`.
    pub kind: &'static str,
    /// MPC app, or null.
    pub app: Option<String>,
    /// Tag concerned, or null.
    pub tag: Option<String>,
    /// First grid point (RFC 3339).
    pub start: String,
    /// End: the time just after the last grid point (start + samples·period).
    pub end: String,
    /// Grid points.
    pub samples: usize,
    /// Duration, seconds.
    pub duration_s: f64,
    /// First grid index.
    pub start_index: usize,
}

/// Service factor of one MPC app (§7.4).
#[derive(Debug, Serialize)]
pub struct MpcOut {
    /// App name.
    pub app: String,
    /// Status tag.
    pub status_tag: String,
    /// % of the log with the MPC on.
    pub service_factor_pct: f64,
    /// % of the time with known status with the MPC on.
    pub service_factor_known_pct: f64,
    /// Longest on stretch, seconds.
    pub longest_on_s: f64,
    /// Its start (RFC 3339), if any.
    pub longest_on_start: Option<String>,
    /// Number of on stretches.
    pub on_stretches: usize,
    /// Seconds with unknown status.
    pub unknown_s: f64,
}

/// The operating periods of `frame` as [`SegmentReport`].
pub fn segment_report(file: &str, frame: &TagFrame, seg: &Segmentation) -> SegmentReport {
    let p = frame.period_secs();
    SegmentReport {
        file: file.to_string(),
        start: rfc3339(frame.start_ns),
        end: rfc3339(frame.end_ns()),
        period_s: p,
        periods: seg
            .periods
            .iter()
            .map(|x| PeriodOut {
                kind: x.kind.name(),
                app: x.app.clone(),
                tag: x.tag.clone(),
                start: rfc3339(frame.time_ns(x.start)),
                end: rfc3339(frame.time_ns(x.start) + x.samples() as i64 * frame.period_ns),
                samples: x.samples(),
                duration_s: x.samples() as f64 * p,
                start_index: x.start,
            })
            .collect(),
        mpc: seg
            .mpc
            .iter()
            .map(|m| MpcOut {
                app: m.app.clone(),
                status_tag: m.status_tag.clone(),
                service_factor_pct: m.service_factor_pct,
                service_factor_known_pct: m.service_factor_known_pct,
                longest_on_s: m.longest_on_s,
                longest_on_start: m.longest_on_start.map(|k| rfc3339(frame.time_ns(k))),
                on_stretches: m.on_stretches,
                unknown_s: m.unknown_samples as f64 * p,
            })
            .collect(),
        repeated_gaps: seg
            .repeated_gaps
            .iter()
            .map(|g| GapsOut {
                tag: g.tag.clone(),
                count: g.count,
                typical_s: g.typical_samples as f64 * p,
                longest_s: g.longest_samples as f64 * p,
                first_start: rfc3339(frame.time_ns(g.first_start)),
                last_end: rfc3339(frame.start_ns + g.last_end as i64 * frame.period_ns),
                stored_on_change: g.hold_samples.is_some(),
                suggested_hold: g.hold_samples.map(|h| hold_flag(&g.tag, h, frame.period_ns)),
            })
            .collect(),
        held_tags: frame
            .tags
            .iter()
            .zip(&frame.stats)
            .filter_map(|(tag, s)| {
                let h = s.auto_hold?;
                Some(HeldOut {
                    tag: tag.clone(),
                    state: h.state,
                    filled_samples: h.filled,
                    usual_s: h.usual as f64 * p,
                    longest_s: h.longest as f64 * p,
                })
            })
            .collect(),
    }
}
