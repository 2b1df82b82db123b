//! `forensics info LOG`.

use anyhow::Result;
use serde::Serialize;

use crate::cli::args::{Global, InfoArgs};
use crate::cli::load::load;
use crate::cli::output::{human_duration, print_json};
use std::collections::BTreeMap;

use crate::cli::load::timezone;
use crate::cli::output::shown;
use crate::frame::{ChannelInfo, LostSpan, TimeInfo, rfc3339};

/// `info --json` (schema: `schemas/info.schema.json`). Field names are stable.
#[derive(Debug, Serialize)]
pub struct InfoReport {
    /// The file.
    pub file: String,
    /// `mcap`, `parquet`, `csv`.
    pub format: String,
    /// Layout (`wide`, `long`, `tag_sample`, `json_fields`).
    pub layout: String,
    /// First grid point (RFC 3339).
    pub start: String,
    /// Last grid point (RFC 3339).
    pub end: String,
    /// Span, seconds.
    pub span_s: f64,
    /// Grid period, seconds.
    pub period_s: f64,
    /// Grid points.
    pub grid_points: usize,
    /// Per tag.
    pub tags: Vec<TagInfo>,
    /// MCAP channels.
    pub channels: Vec<ChannelInfo>,
    /// MCAP chunk compressions.
    pub compression: Vec<String>,
    /// Whether the MCAP index was used.
    pub indexed: bool,
    /// What a salvaged read lost, if anything.
    pub salvage: Option<String>,
    /// With `--salvage`: the damaged stretches skipped (time span, channels).
    pub lost: Vec<LostSpan>,
    /// Tables: how the time column was read (format, time zone,
    /// daylight-saving shifts).
    pub time: Option<TimeInfo>,
    /// What the reader assumed or adjusted (also printed as warnings).
    pub notes: Vec<String>,
}

/// One tag of [`InfoReport`].
#[derive(Debug, Serialize)]
pub struct TagInfo {
    /// Tag name.
    pub tag: String,
    /// Samples stored in the file (selection applied).
    pub samples: usize,
    /// Valid grid points (finite value, good quality).
    pub valid: usize,
    /// Invalid grid points (missing or not good quality).
    pub invalid: usize,
    /// Grid points with a value of non-good quality.
    pub bad_quality: usize,
    /// Runs of invalid grid points.
    pub gaps: usize,
    /// Longest run of invalid grid points, seconds.
    pub longest_gap_s: f64,
    /// Samples that snapped onto an already filled grid point.
    pub collisions: usize,
    /// First and last valid value's range [min, max], when any.
    pub range: Option<[f64; 2]>,
    /// Engineering unit from the file's header (`TAG [unit]`), if any.
    pub unit: Option<String>,
    /// Samples per historian status text (`I/O Timeout`) in value cells,
    /// read as bad samples.
    pub status: BTreeMap<String, usize>,
}

pub fn run(a: &InfoArgs, g: &Global) -> Result<u8> {
    let (log, frame) = load(&a.log, g)?;
    let tz = timezone(&a.log.read.table)?;
    let series = |j: usize| log.series.iter().find(|s| s.tag == frame.tags[j]);
    let tags = (0..frame.tags.len())
        .map(|j| {
            let gaps = frame.gaps(j);
            let valid = frame.valid_count(j);
            let bad_quality = (0..frame.len).filter(|&k| !frame.valid[j][k] && frame.columns[j][k].is_finite()).count();
            let vals = (0..frame.len).filter(|&k| frame.valid[j][k]).map(|k| frame.columns[j][k]);
            let range = vals.fold(None, |acc: Option<[f64; 2]>, v| Some(acc.map_or([v, v], |[lo, hi]| [lo.min(v), hi.max(v)])));
            TagInfo {
                tag: frame.tags[j].clone(),
                samples: frame.stats[j].raw_samples,
                valid,
                invalid: frame.len - valid,
                bad_quality,
                longest_gap_s: gaps.iter().map(|r| r.len()).max().unwrap_or(0) as f64 * frame.period_secs(),
                gaps: gaps.len(),
                collisions: frame.stats[j].collisions,
                range,
                unit: series(j).and_then(|s| s.unit.clone()),
                status: series(j).map(|s| s.status_counts().into_iter().map(|(t, n)| (t.to_string(), n)).collect()).unwrap_or_default(),
            }
        })
        .collect();
    let report = InfoReport {
        file: a.log.log.display().to_string(),
        format: log.source.format.clone(),
        layout: log.source.layout.clone(),
        start: rfc3339(frame.start_ns),
        end: rfc3339(frame.end_ns()),
        span_s: (frame.end_ns() - frame.start_ns) as f64 / 1e9,
        period_s: frame.period_secs(),
        grid_points: frame.len,
        tags,
        channels: log.source.channels.clone(),
        compression: log.source.compression.clone(),
        indexed: log.source.indexed,
        salvage: log.source.salvage.clone(),
        lost: log.source.lost.clone(),
        time: log.source.time.clone(),
        notes: log.source.notes.clone(),
    };
    if a.json {
        print_json(&report)?;
    } else {
        print_text(&report, tz)?;
    }
    Ok(0)
}

fn print_text(r: &InfoReport, tz: Option<chrono_tz::Tz>) -> std::io::Result<()> {
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{}  ({} {})", r.file, r.format, r.layout)?;
    writeln!(out, "  span    {} .. {}  ({})", shown(&r.start, tz), shown(&r.end, tz), human_duration(r.span_s))?;
    if let Some(t) = &r.time {
        let zone = match (&t.timezone, t.naive) {
            (Some(z), true) => format!(", wall-clock times in {z}"),
            (None, true) => ", wall-clock times read as UTC".into(),
            _ => String::new(),
        };
        writeln!(out, "  time    column '{}', {}{zone}", t.column, t.format)?;
        for d in &t.dst {
            writeln!(
                out,
                "  dst     {} {} → {}: {} repeated-hour samples placed by file order, {} at non-existent wall times",
                shown(&d.at, tz),
                d.from_offset,
                d.to_offset,
                d.repeated,
                d.nonexistent
            )?;
        }
    }
    writeln!(out, "  period  {} s, {} grid points, {} tags", r.period_s, r.grid_points, r.tags.len())?;
    if !r.compression.is_empty() {
        writeln!(
            out,
            "  mcap    {} channels, chunks {}, {}",
            r.channels.len(),
            r.compression.join("+"),
            if r.indexed { "indexed read" } else { "linear scan (no usable summary)" }
        )?;
        let w = r.channels.iter().map(|c| c.topic.chars().count()).max().unwrap_or(0);
        for c in &r.channels {
            let read = c.unsupported.as_ref().map_or_else(|| c.decoder.clone(), |why| format!("not read: {why}"));
            let schema = c.schema.as_deref().unwrap_or("-");
            writeln!(out, "  channel {:<w$}  {} {}  {} messages  {read}", c.topic, c.message_encoding, schema, c.messages)?;
        }
    }
    if let Some(s) = &r.salvage {
        writeln!(out, "  SALVAGED: {s}")?;
    }
    for l in &r.lost {
        writeln!(
            out,
            "  LOST    {} .. {}  {} channel(s){}: {}",
            l.from,
            l.to.as_deref().unwrap_or("(end of file missing)"),
            l.channels.len(),
            l.messages.map(|m| format!(", {m} messages")).unwrap_or_default(),
            l.cause
        )?;
    }
    let w = r.tags.iter().map(|t| t.tag.chars().count()).max().unwrap_or(3).max(3);
    let units = r.tags.iter().any(|t| t.unit.is_some());
    let uw = r.tags.iter().filter_map(|t| t.unit.as_ref()).map(|u| u.chars().count()).max().unwrap_or(0).max(4);
    let unit = |u: &str| if units { format!(" {u:<uw$}") } else { String::new() };
    writeln!(out, "  {:<w$}{}  {:>9} {:>9} {:>8} {:>6} {:>10}", "tag", unit("unit"), "samples", "valid", "bad", "gaps", "longest")?;
    for t in &r.tags {
        let status = t.status.iter().map(|(s, n)| format!("{n} {s}")).collect::<Vec<_>>().join(", ");
        writeln!(
            out,
            "  {:<w$}{}  {:>9} {:>9} {:>8} {:>6} {:>10}{}",
            t.tag,
            unit(t.unit.as_deref().unwrap_or("-")),
            t.samples,
            t.valid,
            t.bad_quality,
            t.gaps,
            if t.gaps == 0 { "-".to_string() } else { human_duration(t.longest_gap_s) },
            if status.is_empty() { String::new() } else { format!("  status: {status}") }
        )?;
    }
    Ok(())
}
