//! What the commands read, as the user asked for it: the log (on its grid),
//! the plant file, the `--options` file with the flags on top, and the
//! windows of an analysis.

use std::path::Path;

use anyhow::{Context, Result};

use super::args::{DecimalArg, Global, LogArgs, ReadArgs, TableArgs};
use super::keys;
use super::output::{note, spinner};
use crate::diag::plantwide::{self, Selection};
use crate::error::Error;
use crate::frame::{AlignOptions, RawLog, SourceInfo, TagFrame, parse_rfc3339};
use crate::plant::Plant;
use crate::segment::{self, parse_duration_ns, parse_samples};
use crate::source::historian::parse_timezone;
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
    table_options(&mut o, &a.table)?;
    Ok(o)
}

/// The table options (time column, format, zone, delimiters).
pub fn table_options(o: &mut ReadOptions, t: &TableArgs) -> Result<(), Error> {
    o.time_column.clone_from(&t.time_column);
    o.time_format.clone_from(&t.time_format);
    o.sheet.clone_from(&t.sheet);
    o.timezone = t.timezone.as_deref().map(parse_timezone).transpose().map_err(|e| rename(e, "--timezone"))?;
    o.delimiter = t
        .delimiter
        .as_deref()
        .map(|d| match d {
            "tab" | "\\t" | "\t" => Ok(b'\t'),
            d if d.len() == 1 && d.is_ascii() => Ok(d.as_bytes()[0]),
            d => {
                Err(Error::BadOption { option: "--delimiter", detail: format!("'{d}' is not one character; write ',', ';', 'tab' or '|'") })
            }
        })
        .transpose()?;
    o.decimal_comma = t.decimal.map(|d| d == DecimalArg::Comma);
    Ok(())
}

/// The time zone of `--timezone`, for printing times (UTC without one).
pub fn timezone(t: &TableArgs) -> Result<Option<chrono_tz::Tz>, Error> {
    t.timezone.as_deref().map(parse_timezone).transpose().map_err(|e| rename(e, "--timezone"))
}

/// A library option error named by the flag that set it.
fn rename(e: Error, flag: &'static str) -> Error {
    match e {
        Error::BadOption { detail, .. } => Error::BadOption { option: flag, detail },
        e => e,
    }
}

/// `--hold` (`5min` for every tag, `TAG=5min` for one, `none` for no
/// fill) over the plant file's `tags."TAG".hold`. With `auto`, tags stored
/// on change are held unless a rule for every tag was given, and the plant
/// file's state tags ([`crate::plant::PlantFile::state_tags`]) as states.
fn holds(a: &ReadArgs, plant: Option<&Path>, auto: bool, align: &mut AlignOptions) -> Result<()> {
    let duration = |d: &str| if d.trim().eq_ignore_ascii_case("none") { Ok(0) } else { parse_duration_ns("--hold", d.trim()) };
    align.hold_stored_on_change = auto;
    if let Some(p) = plant {
        let file = Plant::load(p)?.file;
        for (tag, meta) in &file.tags {
            if let Some(h) = &meta.hold {
                align.hold_tags.push((tag.clone(), parse_duration_ns("hold", h).map_err(|e| e.at_path(p))?));
            }
        }
        if auto {
            align.state_tags = file.state_tags();
        }
    }
    for h in &a.hold {
        match h.rsplit_once('=') {
            Some((tag, d)) => {
                let ns = duration(d)?;
                align.hold_tags.retain(|(t, _)| t != tag.trim());
                align.hold_tags.insert(0, (tag.trim().to_string(), ns));
            }
            None => {
                align.hold_ns = duration(h)?;
                align.hold_stored_on_change = false;
            }
        }
    }
    Ok(())
}

/// Say which tags the grid held without a rule of the user's, and how to
/// choose instead.
fn auto_held(path: &Path, frame: &TagFrame, g: &Global) {
    let held: Vec<String> = (0..frame.tags.len())
        .filter_map(|j| {
            let h = frame.stats[j].auto_hold?;
            let secs = |n: usize| crate::frame::human_duration(n as f64 * frame.period_secs());
            Some(if h.state {
                format!("{} (a state, {} grid points)", frame.tags[j], h.filled)
            } else {
                format!("{} ({} grid points, holes usually up to {}, longest {})", frame.tags[j], h.filled, secs(h.usual), secs(h.longest))
            })
        })
        .collect();
    if held.is_empty() {
        return;
    }
    let shown = held.len().min(4);
    let more = if held.len() > shown { format!(" and {} more", held.len() - shown) } else { String::new() };
    note(
        g,
        &format!(
            "note: {}: held from the last sample across holes where the historian was up, as a tag stored on change is: {}{more}; --hold TAG=none leaves a tag's holes, --hold none every tag's (docs/historian.md)",
            path.display(),
            held[..shown].join(", ")
        ),
    );
}

/// Read the log and put it on a grid, showing a spinner meanwhile.
pub fn load(a: &LogArgs, g: &Global) -> Result<(RawLog, TagFrame)> {
    let (align, sp, log) = read_raw(&a.log, &a.read, None, false, g)?;
    let frame = TagFrame::align(&log, &align).map_err(|e| e.at_path(&a.log))?;
    sp.finish_and_clear();
    salvaged(&a.log, &log.source, g);
    Ok((log, frame))
}

/// The frame of the log at `path`: [`load`] for the commands that need no
/// raw samples. Each tag's samples are freed as its column is made, so the
/// peak is the log plus one column, not the log plus the frame (a week of
/// 200 tags at 1 s: 2.1 instead of 3.2 GB).
/// `plant` is the plant file, for its per-tag holds and its state tags.
/// Tags stored on change are held across their holes (said in a note);
/// [`load`], for `info`, shows the file as it is.
pub fn load_frame(path: &Path, a: &ReadArgs, plant: Option<&Path>, g: &Global) -> Result<TagFrame> {
    let (align, sp, log) = read_raw(path, a, plant, true, g)?;
    let (frame, source) = TagFrame::align_owned(log, &align).map_err(|e| e.at_path(path))?;
    sp.finish_and_clear();
    salvaged(path, &source, g);
    auto_held(path, &frame, g);
    Ok(frame)
}

fn read_raw(
    path: &Path,
    a: &ReadArgs,
    plant: Option<&Path>,
    auto: bool,
    g: &Global,
) -> Result<(AlignOptions, indicatif::ProgressBar, RawLog)> {
    let opts = read_options(a)?;
    let mut align = AlignOptions::default();
    align.period_ns = a.period.as_deref().map(|p| parse_duration_ns("--period", p)).transpose()?;
    holds(a, plant, auto, &mut align)?;
    let sp = spinner(g, format!("reading {}", path.display()));
    let log = source::read(path, &opts)?;
    for n in &log.source.notes {
        sp.suspend(|| note(g, &format!("warning: {}: {n}", path.display())));
    }
    sp.set_message("aligning to the time grid");
    Ok((align, sp, log))
}

fn salvaged(path: &Path, source: &SourceInfo, g: &Global) {
    if let Some(s) = &source.salvage {
        note(g, &format!("warning: {}: salvaged: {s}", path.display()));
    }
}

/// Load the plant, check its tags against the frame, print its warnings.
pub fn load_plant(path: Option<&Path>, frame: &TagFrame, g: &Global) -> Result<Option<Plant>> {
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

/// A command's options: the `--options` file (or the defaults), then the
/// flags on top (`flags`), then `check`. A bad value is named as the user
/// gave it: the flag when one was typed ([`keys::name_flag`]), else the
/// file's key with the file's path. `docs` names the page listing the keys.
pub fn options<T: serde::de::DeserializeOwned + Default>(
    file: Option<&Path>,
    docs: &str,
    g: &Global,
    flags: impl FnOnce(&mut T) -> Result<(), Error>,
    check: impl FnOnce(&T) -> Result<(), Error>,
) -> Result<T> {
    let mut o = match file {
        Some(p) => {
            let text = std::fs::read_to_string(p).map_err(|e| Error::Io(e).at_path(p))?;
            toml::from_str::<T>(&text)
                .map_err(|e| Error::BadOption { option: "--options", detail: e.to_string() }.at_path(p))
                .with_context(|| format!("see {docs} for the option names"))?
        }
        None => T::default(),
    };
    flags(&mut o)?;
    check(&o).map_err(|e| match (keys::name_flag(e, g), file) {
        (e @ Error::BadOption { option, .. }, Some(p)) if !option.starts_with('-') => e.at_path(p),
        (e, _) => e,
    })?;
    Ok(o)
}

/// The tags (default or `--tags`) and windows of a plant-wide analysis:
/// `--window` absent or `auto`, windows chosen from the log
/// ([`segment::auto_windows`]); `whole`, the log as one window; else a
/// length (samples or a duration) with `--step` (default half of it).
pub fn selection(frame: &TagFrame, plant: Option<&Plant>, window: Option<&str>, step: Option<&str>) -> Result<Selection, Error> {
    let keyword = window.map(|w| w.trim().to_ascii_lowercase());
    if let (Some(k @ ("auto" | "whole")), Some(_)) = (keyword.as_deref(), step) {
        return Err(Error::BadOption {
            option: "--step",
            detail: format!("--window {k} chooses its own step; give --window a length (4h, 8192) to set --step"),
        });
    }
    let (windows, windowing) = match keyword.as_deref() {
        None | Some("auto") => segment::auto_windows(frame),
        Some("whole" | "all") => segment::whole_window(frame),
        Some(_) => {
            let w = window.unwrap_or_default();
            let length = parse_samples("--window", w, frame.period_ns)?;
            let step = step.map(|s| parse_samples("--step", s, frame.period_ns)).transpose()?.unwrap_or((length / 2).max(1));
            let (ws, windowing) = segment::given_windows(frame, length, step);
            if ws.is_empty() {
                return Err(Error::BadOption {
                    option: "--window",
                    detail: format!(
                        "{length} samples is longer than the log ({} samples); use a shorter window or --window whole",
                        frame.len
                    ),
                });
            }
            (ws, windowing)
        }
    };
    Ok(Selection { columns: plantwide::default_columns(frame, plant), windows, windowing: Some(windowing) })
}

/// `--reference` as a span of the frame, if given.
pub fn reference_flag(flag: Option<&str>, frame: &TagFrame) -> Result<Option<std::ops::Range<usize>>, Error> {
    flag.map(|s| crate::segment::parse_span("--reference", s, frame)).transpose()
}

/// The reference period of an MPC application: `given` (the parsed
/// `--reference`) when set, else the plant file's `[[mpc]] reference` (an
/// error in it names the plant file and the key), else `None` (the
/// analysis's default).
pub fn app_reference(
    given: Option<std::ops::Range<usize>>,
    app: &crate::plant::MpcApp,
    frame: &TagFrame,
    plant_path: &Path,
) -> Result<Option<std::ops::Range<usize>>, Error> {
    if given.is_some() {
        return Ok(given);
    }
    let Some(s) = &app.reference else { return Ok(None) };
    crate::segment::parse_span("reference", s, frame).map(Some).map_err(|e| {
        Error::Plant {
            key: format!("mpc.{}.reference", app.name),
            detail: match e {
                Error::BadOption { detail, .. } => detail,
                e => e.to_string(),
            },
        }
        .at_path(plant_path)
    })
}
