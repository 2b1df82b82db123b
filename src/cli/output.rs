//! Shared CLI plumbing: reading a log as the user asked, progress on
//! stderr, printing JSON.

use std::io::{IsTerminal, Write};

use anyhow::Result;

use std::path::Path;

use super::args::{Global, LogArgs, ReadArgs};
use crate::error::Error;
pub use crate::frame::human_duration;
use crate::frame::{AlignOptions, RawLog, TagFrame, parse_rfc3339};
use crate::segment::parse_duration_ns;
use crate::source::{self, ReadOptions};

/// Parse `--from`/`--to`.
pub fn parse_time(option: &'static str, s: &Option<String>) -> Result<Option<i64>, Error> {
    s.as_deref()
        .map(|t| {
            parse_rfc3339(t).ok_or_else(|| Error::BadOption {
                option,
                detail: format!("'{t}' is not an RFC 3339 time; write e.g. 2024-01-01T00:00:00Z"),
            })
        })
        .transpose()
}

/// Read options from the log arguments.
pub fn read_options(a: &ReadArgs) -> Result<ReadOptions, Error> {
    let mut o = ReadOptions::default();
    o.tags = a.tags.clone();
    o.from_ns = parse_time("--from", &a.from)?;
    o.to_ns = parse_time("--to", &a.to)?;
    o.salvage = a.salvage;
    o.sort = a.sort;
    Ok(o)
}

/// Read the log and put it on a grid, showing a spinner meanwhile.
pub fn load(a: &LogArgs, g: &Global) -> Result<(RawLog, TagFrame)> {
    let (align, sp, log) = read_raw(&a.log, &a.read, g)?;
    let frame = TagFrame::align(&log, &align).map_err(|e| e.at_path(&a.log))?;
    sp.finish_and_clear();
    salvaged(&a.log, &log.source, g);
    Ok((log, frame))
}

/// The frame of the log at `path`: [`load`] for the commands that need no
/// raw samples. Each tag's samples are freed as its column is made, so the
/// peak is the log plus one column, not the log plus the frame (a week of
/// 200 tags at 1 s: 2.1 instead of 3.2 GB).
pub fn load_frame(path: &Path, a: &ReadArgs, g: &Global) -> Result<TagFrame> {
    let (align, sp, log) = read_raw(path, a, g)?;
    let (frame, source) = TagFrame::align_owned(log, &align).map_err(|e| e.at_path(path))?;
    sp.finish_and_clear();
    salvaged(path, &source, g);
    Ok(frame)
}

fn read_raw(path: &Path, a: &ReadArgs, g: &Global) -> Result<(AlignOptions, indicatif::ProgressBar, RawLog)> {
    let opts = read_options(a)?;
    let mut align = AlignOptions::default();
    align.period_ns = a.period.as_deref().map(|p| parse_duration_ns("--period", p)).transpose()?;
    align.hold_ns = a.hold.as_deref().map(|p| parse_duration_ns("--hold", p)).transpose()?.unwrap_or(0);
    let sp = spinner(g, format!("reading {}", path.display()));
    let log = source::read(path, &opts)?;
    sp.set_message("aligning to the time grid");
    Ok((align, sp, log))
}

fn salvaged(path: &Path, source: &crate::frame::SourceInfo, g: &Global) {
    if let Some(s) = &source.salvage {
        note(g, &format!("warning: {}: salvaged: {s}", path.display()));
    }
}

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
                m.entry("start").or_insert_with(|| Value::String(crate::frame::rfc3339(frame.time_ns(a as usize))));
                m.entry("end").or_insert_with(|| Value::String(crate::frame::rfc3339(frame.time_ns(b as usize))));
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
    rerun: &super::args::RerunArgs,
    plant: &crate::plant::Plant,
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
    m.insert("start".into(), crate::frame::rfc3339(frame.start_ns).into());
    m.entry("period_s").or_insert_with(|| frame.period_secs().into());
    Ok(v)
}

/// Sample `k`'s time as `2024-06-10 08:00:00` (for text reports).
pub fn clock(frame: &TagFrame, k: usize) -> String {
    crate::frame::rfc3339(frame.time_ns(k)).trim_end_matches('Z').replacen('T', " ", 1)
}
