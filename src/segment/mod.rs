//! Operating periods (MPC on/off, gaps, bad data, flat-lined sensors), the
//! service factor of each MPC application (§7.4), and windows over a frame.
//!
//! Rules (also in `docs/architecture.md`):
//! - an MPC application is *on* where its status tag is valid and non-zero,
//!   *off* where it is valid and zero; where the status tag is invalid the
//!   application's state is unknown and the stretch is reported as a `gap`
//!   of that tag;
//! - per tag, a run of grid points with no value is a `gap`, a run of points
//!   holding a value of non-good quality is `bad_data`;
//! - a measurement tag whose valid value stays exactly constant for at least
//!   [`SegmentOptions::flatline_min_samples`] points is `flatline` (a frozen
//!   sensor or a historian that stopped updating). Measurement tags are the
//!   plant's loop pvs, CV pvs and FF tags; without a plant, tags whose value
//!   changes from one point to the next at least half of the time;
//! - the service factor (§7.4) is the share of the whole log during which
//!   the MPC was on; the share of the time with known status is given too.

use std::ops::Range;

use serde::Serialize;

use crate::error::{Error, Result};
use crate::frame::{TagFrame, runs, stored_on_change};
use crate::plant::Plant;

/// What kind of operating period a stretch of the log is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum PeriodKind {
    /// The MPC application's status tag is on.
    MpcOn,
    /// The MPC application's status tag is off.
    MpcOff,
    /// No valid data for a tag.
    Gap,
    /// Data present but of bad quality.
    BadData,
    /// A sensor is flat-lined (constant for too long).
    Flatline,
}

impl PeriodKind {
    /// The JSON/CLI name (`mpc_on`).
    pub fn name(self) -> &'static str {
        match self {
            PeriodKind::MpcOn => "mpc_on",
            PeriodKind::MpcOff => "mpc_off",
            PeriodKind::Gap => "gap",
            PeriodKind::BadData => "bad_data",
            PeriodKind::Flatline => "flatline",
        }
    }
}

/// A stretch of the frame, `[start, end)` in grid indices.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Period {
    /// Kind of period.
    pub kind: PeriodKind,
    /// MPC application (for mpc_on/mpc_off, and a gap of its status tag).
    pub app: Option<String>,
    /// Tag concerned (gap/bad_data/flatline), `None` for MPC periods.
    pub tag: Option<String>,
    /// First grid index.
    pub start: usize,
    /// One past the last grid index.
    pub end: usize,
}

impl Period {
    /// Number of grid points.
    pub fn samples(&self) -> usize {
        self.end - self.start
    }
}

/// Options of [`periods`].
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct SegmentOptions {
    /// Shortest exactly-constant run of a measurement tag reported as
    /// `flatline`, in grid points. Default 60.
    pub flatline_min_samples: usize,
    /// Shortest gap or bad-data run reported, in grid points. Default 1
    /// (every missing point is accounted for).
    pub min_gap_samples: usize,
}

impl Default for SegmentOptions {
    fn default() -> Self {
        SegmentOptions { flatline_min_samples: 60, min_gap_samples: 1 }
    }
}

/// Service statistics of one MPC application (§7.4).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ServiceFactor {
    /// Application name.
    pub app: String,
    /// Status tag.
    pub status_tag: String,
    /// Share of the whole log with the MPC on, % (the thesis's service factor).
    pub service_factor_pct: f64,
    /// Share of the time with known status (valid status tag) with the MPC on, %.
    pub service_factor_known_pct: f64,
    /// Grid points on.
    pub on_samples: usize,
    /// Grid points off.
    pub off_samples: usize,
    /// Grid points with unknown status.
    pub unknown_samples: usize,
    /// Number of on stretches.
    pub on_stretches: usize,
    /// Longest on stretch, seconds.
    pub longest_on_s: f64,
    /// Longest on stretch, grid points.
    pub longest_on_samples: usize,
    /// Start index of the longest on stretch.
    pub longest_on_start: Option<usize>,
}

/// The operating periods of a frame.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Segmentation {
    /// All periods, sorted by start, then kind.
    pub periods: Vec<Period>,
    /// One entry per MPC application of the plant.
    pub mpc: Vec<ServiceFactor>,
    /// Tags with [`REPEATED_GAPS`] gaps or more, summarised.
    pub repeated_gaps: Vec<GapSummary>,
}

/// A tag with at least this many gaps has them summarised.
pub const REPEATED_GAPS: usize = 5;

/// The repeated gaps of one tag (runs of grid points without a sample).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct GapSummary {
    /// The tag.
    pub tag: String,
    /// Number of gaps.
    pub count: usize,
    /// Median gap length, grid points.
    pub typical_samples: usize,
    /// Longest gap, grid points.
    pub longest_samples: usize,
    /// Grid index where the first gap starts.
    pub first_start: usize,
    /// One past the last grid index of the last gap.
    pub last_end: usize,
    /// Whether the gaps look like a historian storing the tag on change
    /// (see [`crate::frame::stored_on_change`]), and the hold that would fill them.
    pub hold_samples: Option<usize>,
}

/// The gaps of column `j` summarised, when it has [`REPEATED_GAPS`] or more.
pub fn gap_summary(frame: &TagFrame, j: usize) -> Option<GapSummary> {
    let missing: Vec<bool> = (0..frame.len).map(|k| !frame.valid[j][k] && !frame.columns[j][k].is_finite()).collect();
    let gaps = runs(&missing, true);
    if gaps.len() < REPEATED_GAPS {
        return None;
    }
    let mut lens: Vec<usize> = gaps.iter().map(|r| r.len()).collect();
    lens.sort_unstable();
    Some(GapSummary {
        tag: frame.tags[j].clone(),
        count: gaps.len(),
        typical_samples: lens[lens.len() / 2],
        longest_samples: *lens.last().expect("at least REPEATED_GAPS gaps"),
        first_start: gaps[0].start,
        last_end: gaps[gaps.len() - 1].end,
        hold_samples: stored_on_change(&lens),
    })
}

/// Cut `frame` into operating periods.
///
/// # Errors
/// [`Error::Plant`] when an MPC status tag is not in the frame.
pub fn periods(frame: &TagFrame, plant: Option<&Plant>, opts: &SegmentOptions) -> Result<Segmentation> {
    let mut out = Segmentation::default();
    if let Some(plant) = plant {
        for (a, app) in plant.file.mpc.iter().enumerate().filter(|(_, app)| !app.status.is_empty()) {
            let j = frame.column(&app.status).ok_or_else(|| Error::Plant {
                key: format!("mpc[{a}].status"),
                detail: format!("status tag '{}' of MPC '{}' is not in the log (or not selected)", app.status, app.name),
            })?;
            let on: Vec<bool> = (0..frame.len).map(|k| frame.valid[j][k] && frame.columns[j][k] != 0.0).collect();
            let off: Vec<bool> = (0..frame.len).map(|k| frame.valid[j][k] && frame.columns[j][k] == 0.0).collect();
            let on_runs = runs(&on, true);
            for r in &on_runs {
                out.periods.push(Period { kind: PeriodKind::MpcOn, app: Some(app.name.clone()), tag: None, start: r.start, end: r.end });
            }
            for r in runs(&off, true) {
                out.periods.push(Period { kind: PeriodKind::MpcOff, app: Some(app.name.clone()), tag: None, start: r.start, end: r.end });
            }
            out.mpc.push(service_factor(&app.name, &app.status, &on, &off, frame.period_secs()));
        }
    }
    let measurement = measurement_tags(frame, plant);
    for (j, tag) in frame.tags.iter().enumerate() {
        let missing: Vec<bool> = (0..frame.len).map(|k| !frame.valid[j][k] && !frame.columns[j][k].is_finite()).collect();
        let bad: Vec<bool> = (0..frame.len).map(|k| !frame.valid[j][k] && frame.columns[j][k].is_finite()).collect();
        let app = plant.and_then(|p| p.file.mpc.iter().find(|a| a.status == *tag)).map(|a| a.name.clone());
        for (kind, mask) in [(PeriodKind::Gap, &missing), (PeriodKind::BadData, &bad)] {
            for r in runs(mask, true).into_iter().filter(|r| r.len() >= opts.min_gap_samples) {
                out.periods.push(Period { kind, app: app.clone(), tag: Some(tag.clone()), start: r.start, end: r.end });
            }
        }
        if measurement[j] {
            for r in flatlines(&frame.columns[j], &frame.valid[j], opts.flatline_min_samples) {
                out.periods.push(Period { kind: PeriodKind::Flatline, app: None, tag: Some(tag.clone()), start: r.start, end: r.end });
            }
        }
    }
    out.periods.sort_by(|a, b| (a.start, a.kind, &a.app, &a.tag).cmp(&(b.start, b.kind, &b.app, &b.tag)));
    out.repeated_gaps = (0..frame.tags.len()).filter_map(|j| gap_summary(frame, j)).collect();
    Ok(out)
}

/// The service statistics (§7.4) of one application from its on and off
/// masks (both false where the status is unknown); `period_s` the grid
/// period. Used for the whole log and for each calendar window.
pub fn service_factor(app: &str, status_tag: &str, on: &[bool], off: &[bool], period_s: f64) -> ServiceFactor {
    let on_runs = runs(on, true);
    let on_samples = on.iter().filter(|&&x| x).count();
    let off_samples = off.iter().filter(|&&x| x).count();
    let longest = on_runs.iter().max_by_key(|r| (r.len(), std::cmp::Reverse(r.start)));
    ServiceFactor {
        app: app.to_string(),
        status_tag: status_tag.to_string(),
        service_factor_pct: pct(on_samples, on.len()),
        service_factor_known_pct: pct(on_samples, on_samples + off_samples),
        on_samples,
        off_samples,
        unknown_samples: on.len() - on_samples - off_samples,
        on_stretches: on_runs.len(),
        longest_on_s: longest.map_or(0.0, |r| r.len() as f64 * period_s),
        longest_on_samples: longest.map_or(0, |r| r.len()),
        longest_on_start: longest.map(|r| r.start),
    }
}

fn pct(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { 100.0 * a as f64 / b as f64 }
}

fn measurement_tags(frame: &TagFrame, plant: Option<&Plant>) -> Vec<bool> {
    match plant {
        Some(p) => {
            let mut names: Vec<&str> = p.file.loops.iter().map(|l| l.pv.as_str()).collect();
            for app in &p.file.mpc {
                names.extend(app.cv.iter().map(|c| c.pv.as_str()));
                names.extend(app.ff.iter().map(|f| f.tag.as_str()));
            }
            frame.tags.iter().map(|t| names.contains(&t.as_str())).collect()
        }
        None => (0..frame.tags.len())
            .map(|j| {
                let c = &frame.columns[j];
                let v = &frame.valid[j];
                let (mut pairs, mut changes) = (0usize, 0usize);
                for k in 1..frame.len {
                    if v[k] && v[k - 1] {
                        pairs += 1;
                        changes += usize::from(c[k] != c[k - 1]);
                    }
                }
                pairs > 0 && 2 * changes >= pairs
            })
            .collect(),
    }
}

/// Runs of at least `min` valid points with exactly equal values.
fn flatlines(c: &[f64], v: &[bool], min: usize) -> Vec<Range<usize>> {
    let mut out = Vec::new();
    let mut start: Option<usize> = None;
    for k in 0..=c.len() {
        let continues = k < c.len() && v[k] && start.is_some_and(|s| c[k] == c[s]);
        if !continues {
            if let Some(s) = start
                && k - s >= min.max(2)
            {
                out.push(s..k);
            }
            start = (k < c.len() && v[k]).then_some(k);
        }
    }
    out
}

/// How to cut windows.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum WindowSpec {
    /// Fixed length and step, in grid points.
    Sliding {
        /// Window length, points.
        length: usize,
        /// Step between window starts, points.
        step: usize,
    },
    /// Calendar windows (UTC).
    Calendar(Calendar),
}

/// Calendar window size.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Calendar {
    /// UTC days.
    Day,
    /// ISO weeks (Monday 00:00 UTC).
    Week,
}

/// One window: `[start, end)` grid indices.
#[derive(Debug, Clone, PartialEq, Eq, Serialize)]
pub struct Window {
    /// First grid index.
    pub start: usize,
    /// One past the last.
    pub end: usize,
    /// Label: calendar windows carry `2024-W03` / `2024-01-17`; sliding
    /// windows their ordinal.
    pub label: String,
}

/// Cut windows over a frame. With `within`, only windows lying entirely in
/// periods of that kind (and app, when given) are returned: sliding windows
/// restart at each such period; calendar windows are clipped to them.
pub fn windows(frame: &TagFrame, spec: &WindowSpec, within: Option<(&[Period], PeriodKind, Option<&str>)>) -> Vec<Window> {
    let spans: Vec<Range<usize>> = match within {
        None => vec![0..frame.len],
        Some((periods, kind, app)) => {
            periods.iter().filter(|p| p.kind == kind && app.is_none_or(|a| p.app.as_deref() == Some(a))).map(|p| p.start..p.end).collect()
        }
    };
    let mut out = Vec::new();
    match spec {
        WindowSpec::Sliding { length, step } => {
            assert!(*length > 0 && *step > 0, "window length and step must be positive");
            for span in spans {
                let mut s = span.start;
                while s + length <= span.end {
                    out.push(Window { start: s, end: s + length, label: out.len().to_string() });
                    s += step;
                }
            }
        }
        WindowSpec::Calendar(cal) => {
            for span in spans {
                let mut s = span.start;
                while s < span.end {
                    let (label, next_ns) = calendar_bounds(frame.time_ns(s), *cal);
                    let e = (frame.index_of(next_ns).max(s + 1)).min(span.end);
                    // index_of rounds; make sure e is the first point at/after next_ns.
                    let e = if e < span.end && frame.time_ns(e) < next_ns { e + 1 } else { e };
                    out.push(Window { start: s, end: e.min(span.end), label });
                    s = e.min(span.end);
                }
            }
        }
    }
    out
}

/// How the windows of an analysis were chosen, for the report: the user
/// reads which windows the verdicts stand on.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Windowing {
    /// `auto` (chosen from the log), `whole` (the log as one window) or
    /// `given` (`--window`/`--step`).
    pub mode: WindowMode,
    /// Window length, samples.
    pub length: usize,
    /// Step between window starts, samples (the length for one window).
    pub step: usize,
    /// Window length, seconds.
    pub length_s: f64,
    /// Step, seconds.
    pub step_s: f64,
    /// Number of windows.
    pub windows: usize,
    /// Why these windows, in words.
    pub reason: String,
}

/// How windows were chosen ([`Windowing::mode`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum WindowMode {
    /// Chosen from the log's length and period ([`auto_windows`]).
    Auto,
    /// The whole log as one window.
    Whole,
    /// Given by the user.
    Given,
    /// No log was read (`oscillation --no-data`).
    NoData,
}

/// Shortest automatic window, samples: the peak rule needs a peak at
/// Fourier index k ≥ 7 with an octave of flank below it, so 4096 samples
/// find periods up to about 580 samples and resolve a limit cycle from
/// drifts a few times slower.
pub const AUTO_MIN_SAMPLES: usize = 4096;
/// Longest automatic window, samples: longer windows spread a wandering
/// limit cycle (period ±10 % with the load) over many Fourier bins and
/// cost memory per window for nothing.
pub const AUTO_MAX_SAMPLES: usize = 16_384;
/// The window the automatic rule aims for, seconds: a day (a shift
/// pattern, a diurnal cycle, a day of MPC schedule in each window).
pub const AUTO_TARGET_S: f64 = 86_400.0;

/// Windows chosen from the log: a day of samples clamped to
/// [`AUTO_MIN_SAMPLES`] … [`AUTO_MAX_SAMPLES`], each starting half a
/// window after the previous one, the last one ending at the log's end; the
/// whole log as one window when it is at most 1.5 such windows long (two
/// overlapping windows would see the same thing). At 1 s a day is clamped
/// to 16 384 samples (4.6 h); at 10 s it is 8 640; at 1 min it is raised to
/// 4 096 (2.8 days), so a quarter at 1 min is 63 windows.
pub fn auto_windows(frame: &TagFrame) -> (Vec<Window>, Windowing) {
    let period_s = frame.period_secs();
    let day = if period_s > 0.0 { (AUTO_TARGET_S / period_s).round() as usize } else { AUTO_MAX_SAMPLES };
    let length = day.clamp(AUTO_MIN_SAMPLES, AUTO_MAX_SAMPLES);
    if frame.len * 2 <= length * 3 {
        let mut w = whole_window(frame);
        w.1.mode = WindowMode::Auto;
        w.1.reason = format!(
            "the log ({}) is at most 1.5 automatic windows ({} samples) long: one window",
            crate::frame::human_duration(frame.len as f64 * period_s),
            length
        );
        return w;
    }
    let step = length / 2;
    let mut ws = windows(frame, &WindowSpec::Sliding { length, step }, None);
    // The tail the sliding windows leave out gets a window ending at the
    // log's end, so the last time an oscillation is seen is not cut short.
    if ws.last().is_some_and(|w| w.end < frame.len) {
        ws.push(Window { start: frame.len - length, end: frame.len, label: ws.len().to_string() });
    }
    let why = if day < AUTO_MIN_SAMPLES {
        format!("a day is {day} samples, raised to {AUTO_MIN_SAMPLES} so slow cycles have room")
    } else if day > AUTO_MAX_SAMPLES {
        format!("a day is {day} samples, cut to {AUTO_MAX_SAMPLES} so a wandering limit cycle keeps a sharp peak")
    } else {
        "about a day each".to_string()
    };
    let reason = format!("{} ({why}); --window whole analyses the log as one window", sliding_phrase(ws.len(), length, step, period_s));
    let windowing = Windowing::new(WindowMode::Auto, length, step, ws.len(), period_s, reason);
    (ws, windowing)
}

/// The whole frame as one window.
pub fn whole_window(frame: &TagFrame) -> (Vec<Window>, Windowing) {
    let mut reason = String::from("the whole log as one window");
    if frame.len > AUTO_MAX_SAMPLES + AUTO_MAX_SAMPLES / 2 {
        // The converse of the automatic windows' cap: said where it applies.
        reason.push_str(&format!(
            "; at {} samples a limit cycle whose period wanders, or that runs for only part of the log, spreads over many \
             frequency bins and may be missed (the automatic windows, at most {AUTO_MAX_SAMPLES} samples, keep its peak sharp)",
            frame.len
        ));
    }
    let windowing = Windowing::new(WindowMode::Whole, frame.len, frame.len, 1, frame.period_secs(), reason);
    (vec![Window { start: 0, end: frame.len, label: "0".into() }], windowing)
}

/// Sliding windows the user gave, described.
pub fn given_windows(frame: &TagFrame, length: usize, step: usize) -> (Vec<Window>, Windowing) {
    let period_s = frame.period_secs();
    let ws = windows(frame, &WindowSpec::Sliding { length, step }, None);
    let reason = format!("{} (--window, --step)", sliding_phrase(ws.len(), length, step, period_s));
    let windowing = Windowing::new(WindowMode::Given, length, step, ws.len(), period_s, reason);
    (ws, windowing)
}

impl Windowing {
    /// Lengths in samples, and in seconds at `period_s`.
    pub fn new(mode: WindowMode, length: usize, step: usize, windows: usize, period_s: f64, reason: String) -> Self {
        Windowing { mode, length, step, length_s: length as f64 * period_s, step_s: step as f64 * period_s, windows, reason }
    }
}

/// `63 windows of 2 d 20 h every 1 d 10 h`.
fn sliding_phrase(count: usize, length: usize, step: usize, period_s: f64) -> String {
    let d = |n: usize| crate::frame::human_duration(n as f64 * period_s);
    format!("{count} windows of {} every {}", d(length), d(step))
}

/// The label of the calendar window holding `t_ns` and the start of the next.
fn calendar_bounds(t_ns: i64, cal: Calendar) -> (String, i64) {
    use chrono::{Datelike, Duration, NaiveTime};
    let dt = chrono::DateTime::from_timestamp_nanos(t_ns);
    let day = dt.date_naive();
    match cal {
        Calendar::Day => {
            let next = (day + Duration::days(1)).and_time(NaiveTime::MIN).and_utc();
            (day.format("%Y-%m-%d").to_string(), next.timestamp_nanos_opt().unwrap_or(i64::MAX))
        }
        Calendar::Week => {
            let iso = day.iso_week();
            let monday = day - Duration::days(i64::from(day.weekday().num_days_from_monday()));
            let next = (monday + Duration::days(7)).and_time(NaiveTime::MIN).and_utc();
            (format!("{}-W{:02}", iso.year(), iso.week()), next.timestamp_nanos_opt().unwrap_or(i64::MAX))
        }
    }
}

/// Parse a duration: a number with a unit `ns`, `us`, `ms`, `s`, `min`, `h`,
/// `d`, `w` (`1s`, `2.5min`, `1h`). Returns nanoseconds.
///
/// # Errors
/// [`Error::BadOption`] naming `option`.
pub fn parse_duration_ns(option: &'static str, s: &str) -> Result<i64> {
    let t = s.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.' || c == 'e' || c == '-' || c == '+')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let bad = || Error::BadOption { option, detail: format!("'{s}' is not a duration; write e.g. 1s, 500ms, 10min, 1h, 7d") };
    let x: f64 = num.parse().map_err(|_| bad())?;
    let scale = match unit.trim() {
        "ns" => 1.0,
        "us" | "µs" => 1e3,
        "ms" => 1e6,
        "s" | "sec" => 1e9,
        "m" | "min" => 60e9,
        "h" => 3600e9,
        "d" => 86_400e9,
        "w" => 604_800e9,
        _ => return Err(bad()),
    };
    let ns = (x * scale).round();
    if !(ns.is_finite() && ns > 0.0 && ns < i64::MAX as f64) {
        return Err(Error::BadOption { option, detail: format!("'{s}' must be a positive duration") });
    }
    Ok(ns as i64)
}

/// Parse a window length: a duration (`1h`) or a count of samples (`1024`).
pub fn parse_samples(option: &'static str, s: &str, period_ns: i64) -> Result<usize> {
    if let Ok(n) = s.trim().parse::<usize>() {
        if n == 0 {
            return Err(Error::BadOption { option, detail: "must be at least 1 sample".into() });
        }
        return Ok(n);
    }
    let ns = parse_duration_ns(option, s)?;
    Ok(((ns as f64 / period_ns as f64).round() as usize).max(1))
}

/// Parse a stretch of a frame, `FROM..TO`, into a half-open sample range.
/// Each end is an RFC 3339 time (`2024-06-10T09:00:00Z`), a duration from the
/// frame's start (`90min`, `1h`) or a sample index (`1000`); an empty end is
/// the frame's start or end (`..1h`, `2h..`). The range is clipped to the
/// frame and must not be empty.
///
/// # Errors
/// [`Error::BadOption`] naming `option`, for syntax, an end before its start,
/// or a range outside the frame.
pub fn parse_span(option: &'static str, s: &str, frame: &TagFrame) -> Result<std::ops::Range<usize>> {
    let Some((a, b)) = s.split_once("..") else {
        return Err(Error::BadOption {
            option,
            detail: format!("'{s}' is not FROM..TO (times, durations from the start such as 1h, or sample indices)"),
        });
    };
    let start = if a.trim().is_empty() { 0 } else { parse_instant(option, a, frame)? };
    let end = if b.trim().is_empty() { frame.len } else { parse_instant(option, b, frame)? };
    if start >= end {
        return Err(Error::BadOption {
            option,
            detail: format!(
                "'{s}' selects no samples of the log ({} samples from {}); give FROM before TO inside the log",
                frame.len,
                crate::frame::rfc3339(frame.start_ns)
            ),
        });
    }
    Ok(start..end)
}

/// Parse one instant of a frame as a sample index: an RFC 3339 time, a
/// duration from the frame's start (`90min`) or a sample index (`1000`),
/// clipped to `0..=len`.
///
/// # Errors
/// [`Error::BadOption`] naming `option` when it is none of these.
pub fn parse_instant(option: &'static str, t: &str, frame: &TagFrame) -> Result<usize> {
    let t = t.trim();
    if let Ok(k) = t.parse::<usize>() {
        return Ok(k.min(frame.len));
    }
    if let Some(ns) = crate::frame::parse_rfc3339(t) {
        let k = (ns - frame.start_ns) as f64 / frame.period_ns as f64;
        return Ok(k.round().clamp(0.0, frame.len as f64) as usize);
    }
    let ns = parse_duration_ns(option, t)?;
    Ok(((ns as f64 / frame.period_ns as f64).round() as usize).min(frame.len))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frame::{AlignOptions, Quality, RawLog, TagSeries};

    fn frame(cols: &[(&str, Vec<f64>)]) -> TagFrame {
        let series = cols
            .iter()
            .map(|(n, v)| TagSeries {
                tag: n.to_string(),
                t_ns: (0..v.len() as i64).map(|k| k * 1_000_000_000).collect(),
                value: v.clone(),
                quality: vec![Quality::Good; v.len()],
                ..Default::default()
            })
            .collect();
        TagFrame::align(&RawLog { series, ..Default::default() }, &AlignOptions::default()).unwrap()
    }

    #[test]
    fn service_factor_and_longest_stretch() {
        let status = vec![0., 1., 1., 0., 1., 1., 1., f64::NAN, 0., 0.];
        let f = frame(&[("APP.on", status)]);
        let plant =
            Plant::parse("[[mpc]]\nname = \"APP\"\nstatus = \"APP.on\"\ncontrol_interval_s = 60\nprediction_horizon = 10\n").unwrap();
        let s = periods(&f, Some(&plant), &SegmentOptions::default()).unwrap();
        let sf = &s.mpc[0];
        assert_eq!((sf.on_samples, sf.off_samples, sf.unknown_samples), (5, 4, 1));
        assert!((sf.service_factor_pct - 50.0).abs() < 1e-12);
        assert!((sf.service_factor_known_pct - 500.0 / 9.0).abs() < 1e-12);
        assert_eq!((sf.longest_on_samples, sf.longest_on_start, sf.longest_on_s), (3, Some(4), 3.0));
        let kinds: Vec<_> = s.periods.iter().map(|p| (p.kind, p.start, p.end)).collect();
        assert!(kinds.contains(&(PeriodKind::Gap, 7, 8)));
        assert_eq!(kinds.iter().filter(|k| k.0 == PeriodKind::MpcOn).count(), 2);
    }

    #[test]
    fn flatline_needs_a_measurement_like_tag() {
        let mut v: Vec<f64> = (0..200).map(|k| (k as f64 * 0.37).sin()).collect();
        for x in &mut v[50..130] {
            *x = 0.25;
        }
        let f = frame(&[("noisy", v), ("setpoint", vec![1.0; 200])]);
        let s = periods(&f, None, &SegmentOptions::default()).unwrap();
        let fl: Vec<_> = s.periods.iter().filter(|p| p.kind == PeriodKind::Flatline).collect();
        assert_eq!(fl.len(), 1);
        assert_eq!((fl[0].tag.as_deref(), fl[0].start, fl[0].end), (Some("noisy"), 50, 130));
    }

    #[test]
    fn sliding_windows_stay_inside_periods() {
        let f = frame(&[("x", vec![0.0; 20])]);
        let p = vec![
            Period { kind: PeriodKind::MpcOn, app: Some("A".into()), tag: None, start: 2, end: 9 },
            Period { kind: PeriodKind::MpcOn, app: Some("A".into()), tag: None, start: 12, end: 15 },
        ];
        let w = windows(&f, &WindowSpec::Sliding { length: 3, step: 2 }, Some((&p, PeriodKind::MpcOn, Some("A"))));
        let r: Vec<_> = w.iter().map(|w| (w.start, w.end)).collect();
        assert_eq!(r, [(2, 5), (4, 7), (6, 9), (12, 15)]);
    }

    #[test]
    fn calendar_weeks_cut_at_monday() {
        // 2024-01-06 (Sat) 00:00 UTC, hourly for 4 days.
        let t0 = 1_704_499_200_000_000_000i64;
        let series = vec![TagSeries {
            tag: "x".into(),
            t_ns: (0..96).map(|k| t0 + k * 3_600_000_000_000).collect(),
            value: vec![0.0; 96],
            quality: vec![Quality::Good; 96],
            ..Default::default()
        }];
        let f = TagFrame::align(&RawLog { series, ..Default::default() }, &AlignOptions::default()).unwrap();
        let w = windows(&f, &WindowSpec::Calendar(Calendar::Week), None);
        assert_eq!(w.len(), 2);
        assert_eq!((w[0].start, w[0].end, w[0].label.as_str()), (0, 48, "2024-W01"));
        assert_eq!((w[1].start, w[1].end, w[1].label.as_str()), (48, 96, "2024-W02"));
        let d = windows(&f, &WindowSpec::Calendar(Calendar::Day), None);
        assert_eq!(d.len(), 4);
        assert!(d.iter().all(|w| w.end - w.start == 24));
    }

    #[test]
    fn durations_parse() {
        assert_eq!(parse_duration_ns("--period", "1s").unwrap(), 1_000_000_000);
        assert_eq!(parse_duration_ns("--period", "2.5min").unwrap(), 150_000_000_000);
        assert!(parse_duration_ns("--period", "abc").is_err());
        assert!(parse_duration_ns("--period", "-1s").is_err());
        assert_eq!(parse_samples("--window", "1024", 1).unwrap(), 1024);
        assert_eq!(parse_samples("--window", "1h", 60_000_000_000).unwrap(), 60);
    }
}
