//! `forensics segment LOG --plant P`.

use anyhow::Result;
use serde::Serialize;

use super::args::{Global, SegmentArgs};
use super::output::{human_duration, load_frame, note, print_json};
use crate::frame::{TagFrame, rfc3339};
use crate::plant::Plant;
use crate::segment::{SegmentOptions, Segmentation, parse_samples, periods};

/// `segment --json` (schema: `schemas/segment.schema.json`).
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

/// Build the report (shared with `replay --json`).
pub fn report(file: &str, frame: &TagFrame, seg: &Segmentation) -> SegmentReport {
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
    }
}

/// Segment options from the CLI.
pub fn options(a: &SegmentArgs, frame: &TagFrame) -> Result<SegmentOptions> {
    let mut o = SegmentOptions::default();
    if let Some(f) = &a.flatline {
        o.flatline_min_samples = parse_samples("--flatline", f, frame.period_ns)?;
    }
    if let Some(f) = &a.min_gap {
        o.min_gap_samples = parse_samples("--min-gap", f, frame.period_ns)?;
    }
    Ok(o)
}

/// Load the plant, check its tags against the frame, print its warnings.
pub fn load_plant(path: Option<&std::path::Path>, frame: &TagFrame, g: &Global) -> Result<Option<Plant>> {
    let Some(path) = path else { return Ok(None) };
    let plant = Plant::load(path)?;
    plant.check_tags(&frame.tags).map_err(|e| e.at_path(path))?;
    for w in &plant.warnings {
        note(g, &format!("note: {}: {}: {}", path.display(), w.key, w.detail));
    }
    if let Some(p) = plant.file.period_s
        && (p - frame.period_secs()).abs() > 1e-9 * p.max(1.0)
    {
        note(g, &format!("warning: {}: period_s = {p} but the log's period is {} s; using the log's", path.display(), frame.period_secs()));
    }
    Ok(Some(plant))
}

pub fn run(a: &SegmentArgs, g: &Global) -> Result<u8> {
    let frame = load_frame(&a.log.log, &a.log.read, g)?;
    let plant = load_plant(a.plant.as_deref(), &frame, g)?;
    let seg = periods(&frame, plant.as_ref(), &options(a, &frame)?).map_err(|e| match &a.plant {
        Some(p) => e.at_path(p),
        None => e,
    })?;
    let r = report(&a.log.log.display().to_string(), &frame, &seg);
    if a.json {
        print_json(&r)?;
        return Ok(0);
    }
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{}: {} .. {} ({} s period)", r.file, r.start, r.end, r.period_s)?;
    for m in &r.mpc {
        writeln!(
            out,
            "MPC {}: service factor {:.2} % ({:.2} % of known time), longest on stretch {}{}",
            m.app,
            m.service_factor_pct,
            m.service_factor_known_pct,
            human_duration(m.longest_on_s),
            m.longest_on_start.as_deref().map(|s| format!(" from {s}")).unwrap_or_default()
        )?;
    }
    for p in &r.periods {
        let who = match (&p.app, &p.tag) {
            (Some(a), None) => a.clone(),
            (_, Some(t)) => t.clone(),
            (None, None) => String::new(),
        };
        writeln!(out, "{:<9} {:<24} {} .. {}  ({})", p.kind, who, p.start, p.end, human_duration(p.duration_s))?;
    }
    Ok(0)
}
