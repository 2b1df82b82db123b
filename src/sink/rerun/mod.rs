//! The Rerun sink: a [`TagFrame`], the plant's structure and the operating
//! [`Period`]s as a Rerun recording (an `.rrd` file, a spawned viewer or a
//! running one).
//!
//! Layout (all entity paths are built in [`paths`], nowhere else):
//!
//! | entity | what | archetype |
//! | --- | --- | --- |
//! | `plant/<unit>/<loop>/{pv,op,sp,mode}` | the loop's tags (`plant/<loop>/…` without a unit) | `Scalars` |
//! | `plant/<unit>/<loop>/{pv,op}_{high,low}` | the tag's range from `[tags]` (pv's hidden until clicked in the legend) | `Scalars` (2 rows) |
//! | `mpc/<app>/on` | the status tag (or, without one, 0/1 from the periods) | `Scalars`, stepped |
//! | `mpc/<app>/mv/<mv>/{sp,lp_target,high,low}` | MV value, LP target, limits | `Scalars` |
//! | `mpc/<app>/cv/<cv>/{pv,lp_target,high,low}` | CV value, LP target, limits | `Scalars` |
//! | `mpc/<app>/ff/<ff>/pv` | feed-forward tag | `Scalars` |
//! | `mpc/<app>/state` | `on` / `off` lanes from the periods | `StateChange` |
//! | `mpc/<app>/events` | the app's period boundaries | `TextLog` |
//! | `tags/<tag>` | every tag the plant does not place | `Scalars` |
//! | `events/periods` | every period boundary | `TextLog` |
//! | `events/quality/<tag>` | `gap` / `bad data` / `flatline` lanes (`all-tags` for the whole log) | `StateChange` |
//!
//! Diagnostics go under `diag/`, each with its own tab in the layout: the
//! oscillation findings (`diag/oscillation/…`, see `docs/rerun.md`),
//! [`validation`] (`diag/validation/…`, `diag/mismatch/…`) and [`audit`]
//! (`diag/mpc/…`, `diag/audit/…`), whose module docs list their entities.
//!
//! A tag with several roles (an MV's `sp` that is also a loop's `sp`) is
//! logged at each of its paths, so every view is complete on its own. Each
//! path part is one unescaped [`EntityPathPart`], so `/`, `.`, spaces and
//! unicode in tag, loop, unit or app names are escaped by Rerun itself
//! (`tags/\/plant\/LC2.pv`) and never split the hierarchy.
//!
//! Timelines: [`TIME_TIMELINE`] (`time`, the log's own timestamps
//! `start_ns + k·period_ns`) and [`SAMPLE_TIMELINE`] (`sample`, the grid
//! index `k`). Every temporal row carries both.
//!
//! Tags are sent columnar (`send_columns`), at most
//! [`RerunOptions::chunk_rows`] rows per chunk (default
//! [`DEFAULT_CHUNK_ROWS`]). Invalid samples are not logged; the first
//! invalid sample after a valid one gets an *empty* `Scalars` row, which the
//! time-series view draws as a break in the line (it does not bridge gaps).
//!
//! With [`RerunOptions::blueprint`] (default) a layout is sent too: state
//! lanes of the operating periods on top, one column per loop (pv/sp, op,
//! mode), one grid per MPC application (a plot per MV, CV, FF), the other
//! tags, and the events; every plot opens on the whole frame (see
//! [`RerunOptions::full_view_samples`]). User documentation:
//! `docs/rerun.md`.
//!
//! The sink formats and places; it computes nothing (see [`crate::sink`]).
//!
//! ```
//! # fn main() -> forensics::Result<()> {
//! use forensics::frame::{AlignOptions, TagFrame};
//! use forensics::sink::rerun::{RerunTarget, replay_to_rerun};
//! use forensics::source::{self, ReadOptions};
//! let log = source::read("sample-logs/mpc-unit.parquet".as_ref(), &ReadOptions::default())?;
//! let frame = TagFrame::align(&log, &AlignOptions::default())?;
//! let out = std::env::temp_dir().join("forensics-doctest.rrd");
//! let summary = replay_to_rerun(&frame, None, &[], &RerunTarget::Save(out.clone()), "plant")?;
//! assert_eq!(summary.entities.len(), frame.tags.len());
//! # std::fs::remove_file(out).ok();
//! # Ok(()) }
//! ```

use std::collections::{BTreeMap, BTreeSet};
use std::fmt;
use std::path::PathBuf;

use rerun::blueprint::components::{LinkAxis, PanelState, PlayState};
use rerun::blueprint::{
    Blueprint, BlueprintActivation, BlueprintPanel, ContainerLike, Grid, SelectionPanel, StateTimelineView, TextLogView, TimePanel,
    TimeSeriesView, Vertical,
};
use rerun::components::{AggregationPolicy, InterpolationMode, TextLogLevel};
use rerun::external::re_sdk_types::blueprint::archetypes::{PlotLegend, TextLogColumns, TimeAxis};
use rerun::external::re_sdk_types::blueprint::datatypes::{TextLogColumn, TextLogColumnKind, TimelineColumn};
use rerun::log::LogMsg;
use rerun::{
    EntityPath, EntityPathPart, RecordingStream, RecordingStreamBuilder, Scalars, SerializedComponentColumn, SeriesLines, StateChange,
    StateConfiguration, TextLog, TimeColumn,
};
use serde::Serialize;

use crate::error::{Error, Result};
use crate::frame::TagFrame;
use crate::plant::{Limit, Plant};
use crate::segment::{Period, PeriodKind};
use crate::sink::Sink;

pub mod audit;
mod oscillation;
pub mod validation;

/// Name of the timeline holding the log's own time (timestamps, ns).
pub const TIME_TIMELINE: &str = "time";
/// Name of the timeline holding the grid index `k` (sequence).
pub const SAMPLE_TIMELINE: &str = "sample";
/// Default rows per chunk: 4096, the Rerun chunk store's own compaction
/// ceiling (`ChunkStoreConfig::DEFAULT.chunk_max_rows`), so the viewer keeps
/// our chunks as they are instead of re-splitting or re-merging them. Chosen
/// by measurement (`benches/rerun.rs`, docs/rerun.md): longer chunks
/// make the file less than 1 % smaller and are split again by the viewer when
/// it loads them; 1024 rows per chunk write slower.
pub const DEFAULT_CHUNK_ROWS: usize = 4096;

/// Default [`RerunOptions::overview_above`]: frames longer than 100 000
/// samples (the default [`RerunOptions::full_view_samples`], beyond which
/// the tag plots open on a window) get an overview.
pub const DEFAULT_OVERVIEW_ABOVE: usize = 100_000;

/// Default [`RerunOptions::overview_buckets`]: 1024 buckets, two rows each
/// (the bucket's minimum and maximum), about one per pixel column of a plot.
pub const DEFAULT_OVERVIEW_BUCKETS: usize = 1024;

/// Inside a run of repeated values, one sample in this many (those with
/// `k % REPEAT_ANCHOR == 0`) is still logged, so that a plot showing only a
/// window of the log (which draws only the rows inside it) still draws the
/// flat line; see [`RerunOptions::keep_repeats`].
pub const REPEAT_ANCHOR: usize = 256;

/// Entity paths of the recording: the one place they are built.
///
/// Every argument is a raw (unescaped) name; each becomes one
/// [`EntityPathPart`], so reserved characters are escaped by Rerun and a `/`
/// in a name never creates a level. An empty name becomes `(empty)`.
pub mod paths {
    use rerun::{EntityPath, EntityPathPart};

    fn part(s: &str) -> EntityPathPart {
        if s.is_empty() { EntityPathPart::new("(empty)") } else { EntityPathPart::new(s) }
    }

    fn path(parts: &[&str]) -> EntityPath {
        EntityPath::new(parts.iter().map(|p| part(p)).collect())
    }

    /// `plant/<unit>/<loop>`, or `plant/<loop>` without a unit.
    pub fn loop_root(unit: Option<&str>, name: &str) -> EntityPath {
        match unit {
            Some(u) => path(&["plant", u, name]),
            None => path(&["plant", name]),
        }
    }

    /// `plant/<unit>/<loop>/<role>` (`pv`, `op`, `sp`, `mode`, `pv_high`, …).
    pub fn loop_var(unit: Option<&str>, name: &str, role: &str) -> EntityPath {
        loop_root(unit, name).join(&path(&[role]))
    }

    /// `mpc/<app>`.
    pub fn mpc_root(app: &str) -> EntityPath {
        path(&["mpc", app])
    }

    /// `mpc/<app>/on`: the status tag, or 0/1 from the periods.
    pub fn mpc_on(app: &str) -> EntityPath {
        path(&["mpc", app, "on"])
    }

    /// `mpc/<app>/state`: `on`/`off` state lanes.
    pub fn mpc_state(app: &str) -> EntityPath {
        path(&["mpc", app, "state"])
    }

    /// `mpc/<app>/events`: the app's period boundaries as text.
    pub fn mpc_events(app: &str) -> EntityPath {
        path(&["mpc", app, "events"])
    }

    /// `mpc/<app>/<kind>/<name>` with kind `mv`, `cv` or `ff`.
    pub fn mpc_var_root(app: &str, kind: &str, name: &str) -> EntityPath {
        path(&["mpc", app, kind, name])
    }

    /// `mpc/<app>/<kind>/<name>/<role>` (`sp`, `pv`, `lp_target`, `high`, `low`).
    pub fn mpc_var(app: &str, kind: &str, name: &str, role: &str) -> EntityPath {
        path(&["mpc", app, kind, name, role])
    }

    /// `tags`: root of the tags the plant does not place.
    pub fn tags_root() -> EntityPath {
        path(&["tags"])
    }

    /// `tags/<tag>`: one part, whatever the tag contains.
    pub fn tag(tag: &str) -> EntityPath {
        path(&["tags", tag])
    }

    /// `overview`: root of the downsampled series of long frames.
    pub fn overview_root() -> EntityPath {
        path(&["overview"])
    }

    /// `overview/<path>`: the min/max overview of the series at `of` (e.g.
    /// `overview/plant/<unit>/<loop>/pv` for `plant/<unit>/<loop>/pv`).
    pub fn overview(of: &EntityPath) -> EntityPath {
        overview_root().join(of)
    }

    /// `events/periods`: every period boundary as text.
    pub fn periods() -> EntityPath {
        path(&["events", "periods"])
    }

    /// `events/quality`: root of the data-quality state lanes.
    pub fn quality_root() -> EntityPath {
        path(&["events", "quality"])
    }

    /// `events/quality/<tag>` (or `events/quality/all-tags` for periods
    /// that concern the whole log).
    pub fn quality(tag: Option<&str>) -> EntityPath {
        path(&["events", "quality", tag.unwrap_or("all-tags")])
    }

    /// `diag/oscillation/envelope`: the spectral envelope of each window.
    pub fn osc_envelope() -> EntityPath {
        path(&["diag", "oscillation", "envelope"])
    }

    /// `diag/oscillation/diagnosis`: one text entry per oscillation.
    pub fn osc_diagnosis() -> EntityPath {
        path(&["diag", "oscillation", "diagnosis"])
    }

    /// `diag/oscillation/osc<rank>`: one oscillation's series.
    pub fn osc_root(rank: usize) -> EntityPath {
        path(&["diag", "oscillation", &format!("osc{rank}")])
    }

    /// `diag/oscillation/osc<rank>/statistic`.
    pub fn osc_statistic_root(rank: usize) -> EntityPath {
        osc_root(rank).join(&path(&["statistic"]))
    }

    /// `diag/oscillation/osc<rank>/statistic/<tag>`: Eq. 2.13 per window.
    pub fn osc_statistic(rank: usize, tag: &str) -> EntityPath {
        osc_root(rank).join(&path(&["statistic", tag]))
    }

    /// `diag/oscillation/osc<rank>/limit`: χ²₂(α).
    pub fn osc_limit(rank: usize) -> EntityPath {
        osc_root(rank).join(&path(&["limit"]))
    }

    /// `diag/oscillation/osc<rank>/oci`.
    pub fn osc_oci_root(rank: usize) -> EntityPath {
        osc_root(rank).join(&path(&["oci"]))
    }

    /// `diag/oscillation/osc<rank>/oci/<tag>`: Eq. 3.1 per window.
    pub fn osc_oci(rank: usize, tag: &str) -> EntityPath {
        osc_root(rank).join(&path(&["oci", tag]))
    }

    /// `diag/oscillation/osc<rank>/oci_limit`: OCI = 1.
    pub fn osc_oci_limit(rank: usize) -> EntityPath {
        osc_root(rank).join(&path(&["oci_limit"]))
    }

    /// `diag/oscillation/osc<rank>/summary`: the diagnosis as markdown.
    pub fn osc_summary(rank: usize) -> EntityPath {
        osc_root(rank).join(&path(&["summary"]))
    }

    /// `diag/oscillation/loops/<loop>/<what>` (`bicoherence`, `pv_op`).
    pub fn osc_loop(name: &str, what: &str) -> EntityPath {
        path(&["diag", "oscillation", "loops", name, what])
    }

    /// `diag/oscillation/digraph/<what>` (`adjacency`, `reachability`, `table`).
    pub fn osc_digraph(what: &str) -> EntityPath {
        path(&["diag", "oscillation", "digraph", what])
    }
}

/// Where a recording goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum RerunTarget {
    /// Write an `.rrd` file (`--rrd FILE`).
    Save(PathBuf),
    /// Spawn a viewer (the `rerun` executable on `PATH`, from
    /// `pip install rerun-sdk==0.36.3`) and stream to it; an already running
    /// viewer on the default port 9876 is reused.
    Spawn,
    /// Stream to a running viewer: `rerun+http://HOST:PORT/proxy`, or just
    /// `HOST:PORT`.
    Connect(String),
}

impl RerunTarget {
    /// The gRPC URL for [`RerunTarget::Connect`] (`HOST:PORT` completed to
    /// `rerun+http://HOST:PORT/proxy`); `None` for the other targets.
    pub fn connect_url(&self) -> Option<String> {
        match self {
            RerunTarget::Connect(addr) if addr.contains("://") => Some(addr.clone()),
            RerunTarget::Connect(addr) => Some(format!("rerun+http://{addr}/proxy")),
            _ => None,
        }
    }
}

impl fmt::Display for RerunTarget {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            RerunTarget::Save(p) => write!(f, "{}", p.display()),
            RerunTarget::Spawn => f.write_str("spawned viewer"),
            RerunTarget::Connect(_) => write!(f, "viewer at {}", self.connect_url().unwrap_or_default()),
        }
    }
}

/// How recordings are written.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub struct RerunOptions {
    /// Rows per `send_columns` chunk. Default [`DEFAULT_CHUNK_ROWS`] (4096).
    pub chunk_rows: usize,
    /// Recording id; recordings with the same application and recording id
    /// merge in the viewer. Default `None`: random.
    pub recording_id: Option<String>,
    /// Recording name shown in the viewer. Default `None`.
    pub recording_name: Option<String>,
    /// Send a default layout (one view pair per loop, one view per MV/CV,
    /// state lanes, events). Default `true`.
    pub blueprint: bool,
    /// Frames up to this many samples open with every plot showing the whole
    /// frame; longer ones open showing this many samples around the time
    /// cursor (drawing millions of points at once is slow). Default 100 000.
    pub full_view_samples: usize,
    /// Log every valid sample, also those inside a run of repeated values.
    /// Default `false`: a valid sample whose value equals (bit for bit) both
    /// its neighbours' is not sent, except one in [`REPEAT_ANCHOR`]; the line
    /// drawn (linear or stepped) and the value at every time are the same,
    /// and limits, modes, status tags and LP targets shrink to their changes.
    /// The summary counts them as [`EntitySummary::repeats`].
    pub keep_repeats: bool,
    /// Frames longer than this many samples get a min/max overview of every
    /// tag under `overview/…` and an **Overview** tab that shows the whole
    /// log at once (and opens first). Default [`DEFAULT_OVERVIEW_ABOVE`];
    /// `usize::MAX` never adds one.
    pub overview_above: usize,
    /// Buckets of the overview: each holds the minimum and maximum valid
    /// value of its samples, at their own samples. Default
    /// [`DEFAULT_OVERVIEW_BUCKETS`].
    pub overview_buckets: usize,
}

impl Default for RerunOptions {
    fn default() -> Self {
        RerunOptions {
            chunk_rows: DEFAULT_CHUNK_ROWS,
            recording_id: None,
            recording_name: None,
            blueprint: true,
            full_view_samples: 100_000,
            keep_repeats: false,
            overview_above: DEFAULT_OVERVIEW_ABOVE,
            overview_buckets: DEFAULT_OVERVIEW_BUCKETS,
        }
    }
}

impl RerunOptions {
    /// Set [`RerunOptions::chunk_rows`].
    pub fn with_chunk_rows(mut self, rows: usize) -> Self {
        self.chunk_rows = rows;
        self
    }
    /// Set [`RerunOptions::recording_id`].
    pub fn with_recording_id(mut self, id: impl Into<String>) -> Self {
        self.recording_id = Some(id.into());
        self
    }
    /// Set [`RerunOptions::recording_name`].
    pub fn with_recording_name(mut self, name: impl Into<String>) -> Self {
        self.recording_name = Some(name.into());
        self
    }
    /// Set [`RerunOptions::blueprint`].
    pub fn with_blueprint(mut self, on: bool) -> Self {
        self.blueprint = on;
        self
    }
    /// Set [`RerunOptions::full_view_samples`].
    pub fn with_full_view_samples(mut self, samples: usize) -> Self {
        self.full_view_samples = samples;
        self
    }
    /// Set [`RerunOptions::keep_repeats`].
    pub fn with_keep_repeats(mut self, on: bool) -> Self {
        self.keep_repeats = on;
        self
    }
    /// Set [`RerunOptions::overview_above`].
    pub fn with_overview_above(mut self, samples: usize) -> Self {
        self.overview_above = samples;
        self
    }
    /// Set [`RerunOptions::overview_buckets`].
    pub fn with_overview_buckets(mut self, buckets: usize) -> Self {
        self.overview_buckets = buckets;
        self
    }

    /// Check the options.
    ///
    /// # Errors
    /// [`Error::BadOption`] when `chunk_rows` or `overview_buckets` is 0.
    pub fn validate(&self) -> Result<()> {
        if self.chunk_rows == 0 {
            return Err(Error::BadOption { option: "chunk_rows", detail: "must be at least 1".into() });
        }
        if self.overview_buckets == 0 {
            return Err(Error::BadOption { option: "overview_buckets", detail: "must be at least 1".into() });
        }
        Ok(())
    }

    /// Whether a frame of `len` samples gets an overview.
    fn overview_for(&self, len: usize) -> bool {
        len > self.overview_above
    }
}

/// What an entity holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum EntityKind {
    /// `Scalars` rows (a tag, a limit, a state series).
    Scalars,
    /// `TextLog` rows.
    TextLog,
    /// `StateChange` rows.
    State,
    /// `BarChart` rows (a spectrum per window).
    BarChart,
    /// `Image` (a map or a matrix).
    Image,
    /// `Points2D` (values are points).
    Points,
    /// `LineStrips2D`.
    Lines,
    /// `TextDocument` (markdown).
    TextDocument,
}

/// One entity of a recording and what was sent to it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EntitySummary {
    /// Entity path as Rerun prints it (escaped, leading `/`).
    pub path: String,
    /// What it holds.
    pub kind: EntityKind,
    /// The tag it shows, if it shows one.
    pub tag: Option<String>,
    /// Rows holding a value (a scalar, a text, a state).
    pub values: usize,
    /// Empty rows marking a gap (line breaks, state resets).
    pub breaks: usize,
    /// Valid samples not sent because their value repeats both neighbours'
    /// (the line drawn is the same; see [`RerunOptions::keep_repeats`]).
    pub repeats: usize,
    /// Chunks sent.
    pub chunks: usize,
}

impl EntitySummary {
    /// All temporal rows: values plus breaks.
    pub fn rows(&self) -> usize {
        self.values + self.breaks
    }
}

/// What a recording holds, for the CLI to print (`Display`) or emit as JSON.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RecordingSummary {
    /// Application id (the plant name).
    pub app_id: String,
    /// Recording id.
    pub recording_id: String,
    /// Where it went (file path or viewer).
    pub target: String,
    /// Rows per chunk used.
    pub chunk_rows: usize,
    /// Entities in logging order.
    pub entities: Vec<EntitySummary>,
    /// Tags the plant refers to that the frame does not have (not logged).
    pub missing_tags: Vec<String>,
}

impl RecordingSummary {
    /// The entity at `path` (escaped form, as in [`EntitySummary::path`]).
    pub fn entity(&self, path: &str) -> Option<&EntitySummary> {
        self.entities.iter().find(|e| e.path == path)
    }
}

impl fmt::Display for RecordingSummary {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let rows: usize = self.entities.iter().map(EntitySummary::rows).sum();
        writeln!(
            f,
            "rerun: {} entities, {} rows -> {} (app '{}', recording {})",
            self.entities.len(),
            rows,
            self.target,
            self.app_id,
            self.recording_id
        )?;
        let width = self.entities.iter().map(|e| e.path.chars().count()).max().unwrap_or(0);
        for e in &self.entities {
            write!(f, "  {:<width$}  {:>9} rows", e.path, e.rows())?;
            if e.breaks > 0 || e.repeats > 0 {
                write!(f, " ({} values", e.values)?;
                if e.breaks > 0 {
                    write!(f, ", {} gaps", e.breaks)?;
                }
                if e.repeats > 0 {
                    write!(f, ", {} repeats not sent", e.repeats)?;
                }
                write!(f, ")")?;
            }
            if let Some(t) = &e.tag {
                write!(f, "  {t}")?;
            }
            writeln!(f)?;
        }
        if !self.missing_tags.is_empty() {
            writeln!(f, "  not in the log, not logged: {}", self.missing_tags.join(", "))?;
        }
        Ok(())
    }
}

fn rerun_err(e: impl fmt::Display) -> Error {
    // Rerun messages can span lines (spawn errors list PATH); keep ours to one.
    Error::Rerun(e.to_string().lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join("; "))
}

/// Open a recording stream for application `app_id` (the plant name) to
/// `target`, with `recording_id` (random when `None`).
///
/// Logging is enabled whatever the `RERUN` environment variable says: the
/// user asked for this recording explicitly.
///
/// # Errors
/// [`Error::Rerun`] when the file cannot be created (wrapped with its path),
/// the viewer cannot be spawned (`rerun` not on `PATH`), nothing listens at
/// the URL (checked with a 5 s TCP connect) or it is not a Rerun proxy URL.
pub fn open_stream(target: &RerunTarget, app_id: &str, recording_id: Option<&str>) -> Result<RecordingStream> {
    open_stream_with(target, app_id, &RerunOptions { recording_id: recording_id.map(str::to_string), ..Default::default() }, None)
}

/// Rerun's application id for `app_id`. Rerun takes ASCII letters and
/// digits, space and `_ - [ ] :`; any other character (a dot, `/`, non-ASCII)
/// becomes `-` and a 4-hex-digit hash of the original is appended
/// (`plant.v2` → `plant-v2` + hash), as are names over 180 bytes.
///
/// # Errors
/// [`Error::Rerun`] when `app_id` is empty.
pub fn application_id(app_id: &str) -> Result<rerun::ApplicationId> {
    rerun::ApplicationId::try_new(app_id).map_err(|_| Error::Rerun("the application id (plant name) must not be empty".into()))
}

fn open_stream_with(target: &RerunTarget, app_id: &str, opts: &RerunOptions, started_ns: Option<i64>) -> Result<RecordingStream> {
    let mut b = RecordingStreamBuilder::new(application_id(app_id)?).enabled(true);
    if let Some(id) = &opts.recording_id {
        // Setting an id turns the recording properties off; we want them.
        b = b.recording_id(id.as_str()).send_properties(true);
    }
    if let Some(name) = &opts.recording_name {
        b = b.recording_name(name.as_str());
    }
    if let Some(ns) = started_ns {
        b = b.recording_started(rerun::components::Timestamp::from(ns));
    }
    match target {
        RerunTarget::Save(path) => b.save(path).map_err(|e| rerun_err(e).at_path(path)),
        RerunTarget::Spawn => {
            // Wait until the viewer listens, so nothing queues up unsent.
            let spawn = rerun::SpawnOptions { wait_for_bind: true, ..Default::default() };
            let rec = b.spawn_opts(&spawn).map_err(|e| match e {
                rerun::RecordingStreamError::SpawnViewer(rerun::SpawnError::ExecutableNotFoundInPath { .. }) => Error::Rerun(
                    "no `rerun` viewer on PATH; hint: install it with `pip install rerun-sdk==0.36.3`, or write a file with --rrd".into(),
                ),
                e => rerun_err(e),
            })?;
            // A viewer that cannot open a window (no display) exits at once.
            listening(&format!("127.0.0.1:{}", spawn.port)).map_err(|why| {
                Error::Rerun(format!(
                    "the spawned viewer is not listening on port {} ({why}; no display?); hint: write a file with --rrd and open it with `rerun FILE` where there is one",
                    spawn.port
                ))
            })?;
            Ok(rec)
        }
        RerunTarget::Connect(_) => {
            let url = target.connect_url().unwrap_or_default();
            let host_port = url.split_once("://").map_or(url.as_str(), |(_, rest)| rest).split('/').next().unwrap_or_default();
            listening(host_port).map_err(|why| {
                Error::Rerun(format!(
                    "no Rerun viewer at {url} ({why}); hint: start one with `rerun`, spawn one with --rerun, or write a file with --rrd"
                ))
            })?;
            b.connect_grpc_opts(url).map_err(rerun_err)
        }
    }
}

/// Whether something accepts TCP connections at `host_port` (5 s timeout
/// per address), to fail fast: the gRPC sink would otherwise retry for ever
/// while the data queues up. The error is the reason, for the message.
fn listening(host_port: &str) -> std::result::Result<(), String> {
    use std::net::{TcpStream, ToSocketAddrs};
    let mut why = String::from("no address");
    for a in host_port.to_socket_addrs().map_err(|e| e.to_string())? {
        match TcpStream::connect_timeout(&a, std::time::Duration::from_secs(5)) {
            Ok(_) => return Ok(()),
            Err(e) => why = e.to_string(),
        }
    }
    Err(why)
}

/// Write `frame` (placed by `plant`) and `periods` to `target` under
/// application `app_id`, with default [`RerunOptions`].
///
/// # Errors
/// See [`open_stream`]; also any failure to write or flush.
pub fn replay_to_rerun(
    frame: &TagFrame,
    plant: Option<&Plant>,
    periods: &[Period],
    target: &RerunTarget,
    app_id: &str,
) -> Result<RecordingSummary> {
    replay_to_rerun_with(frame, plant, periods, target, app_id, &RerunOptions::default())
}

/// [`replay_to_rerun`] with explicit options.
///
/// # Errors
/// See [`replay_to_rerun`]; [`Error::BadOption`] for invalid options.
pub fn replay_to_rerun_with(
    frame: &TagFrame,
    plant: Option<&Plant>,
    periods: &[Period],
    target: &RerunTarget,
    app_id: &str,
    opts: &RerunOptions,
) -> Result<RecordingSummary> {
    let mut sink = RerunSink::open(target, app_id, opts, Some(frame.start_ns))?;
    sink.write_frame(frame, plant)?;
    sink.write_periods(frame, periods)?;
    sink.finish()
}

/// What [`RerunSink::send_blueprint`] adds to a view, beyond what the SDK's
/// blueprint builder can set.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ViewExtra {
    /// A time-series view: its time axis, and whether it shows a legend.
    Plot { legend: bool },
    /// A time-series view of the overview: the whole log, and whether it
    /// shows a legend.
    Overview { legend: bool },
    /// A text-log view: level and text columns (no entity path), with the
    /// time column or without it.
    Log { time: bool },
}

/// Line style of one series (static `SeriesLines`).
#[derive(Debug, Clone)]
struct Style {
    name: String,
    color: Option<[u8; 3]>,
    width: f32,
    step: bool,
    /// Drawn by default; hidden series stay in the legend, a click shows them.
    visible: bool,
}

/// The `SeriesLines` of [`RerunSink::line_style`], for callers that add to them.
fn lines(name: &str, color: [u8; 3], width: f32) -> SeriesLines {
    SeriesLines::new().with_names([name]).with_colors([color]).with_widths([width])
}

/// Colours (Tableau 10), fixed per role so every view reads the same way.
mod colour {
    pub const PV: [u8; 3] = [31, 119, 180];
    pub const SP: [u8; 3] = [44, 160, 44];
    pub const OP: [u8; 3] = [255, 127, 14];
    pub const MODE: [u8; 3] = [148, 103, 189];
    pub const TARGET: [u8; 3] = [127, 127, 127];
    pub const LIMIT: [u8; 3] = [214, 39, 40];
    pub const RANGE: [u8; 3] = [150, 150, 150];
    pub const ON: [u8; 3] = [23, 190, 207];
    pub const OFF: [u8; 3] = [110, 110, 110];
    pub const BAD: [u8; 3] = [214, 39, 40];
    pub const FLAT: [u8; 3] = [255, 127, 14];
}

fn role_style(role: &str, tag: &str) -> Style {
    let (color, width, step) = match role {
        // pv over a thinner sp, so a tight loop's pv stays visible.
        "pv" => (colour::PV, 2.0, false),
        "sp" => (colour::SP, 1.0, true),
        "op" => (colour::OP, 1.5, false),
        "mode" => (colour::MODE, 1.5, true),
        "lp_target" => (colour::TARGET, 1.0, true),
        "high" | "low" => (colour::LIMIT, 1.0, true),
        "on" => (colour::ON, 1.5, true),
        _ => (colour::PV, 1.5, false),
    };
    Style { name: format!("{role} · {tag}"), color: Some(color), width, step, visible: true }
}

fn const_style(name: String, color: [u8; 3]) -> Style {
    Style { name, color: Some(color), width: 1.0, step: true, visible: true }
}

enum Source {
    Tag(usize),
    Const(f64),
}

struct Series {
    path: EntityPath,
    tag: Option<String>,
    style: Style,
    source: Source,
}

/// One time-series view of the default layout.
struct ViewSpec {
    name: String,
    origin: EntityPath,
    /// Children of `origin` to show; empty = the whole subtree.
    children: Vec<String>,
    /// Height share within a loop's column.
    share: f32,
    /// Show the legend (off where the title says it all: op, mode).
    legend: bool,
}

/// A group of views: one loop (a column: pv/sp, op, mode) or one MPC app (a
/// grid of MV, CV and FF plots).
struct Group {
    mpc: bool,
    views: Vec<ViewSpec>,
}

/// Where every series goes, from the frame and the plant; pure placement.
struct Plan {
    series: Vec<Series>,
    groups: Vec<Group>,
    missing: Vec<String>,
    /// Apps whose `mpc/<app>/on` comes from the status tag.
    on_from_tag: BTreeSet<String>,
    other_tags: bool,
}

fn plan(frame: &TagFrame, plant: Option<&Plant>) -> Plan {
    let mut p = Plan { series: Vec::new(), groups: Vec::new(), missing: Vec::new(), on_from_tag: BTreeSet::new(), other_tags: false };
    let mut placed = vec![false; frame.tags.len()];
    let mut missing = BTreeSet::new();
    let mut add_tag = |p: &mut Plan, path: EntityPath, role: &str, tag: &str| -> bool {
        match frame.column(tag) {
            Some(j) => {
                placed[j] = true;
                p.series.push(Series { path, tag: Some(tag.to_string()), style: role_style(role, tag), source: Source::Tag(j) });
                true
            }
            None => {
                missing.insert(tag.to_string());
                false
            }
        }
    };
    if let Some(plant) = plant {
        let file = &plant.file;
        let range = |tag: &str| file.tags.get(tag).and_then(|m| m.range);
        for l in &file.loops {
            let unit = l.unit.as_deref();
            let mut pv_view = vec!["pv".to_string()];
            let mut op_view = Vec::new();
            add_tag(&mut p, paths::loop_var(unit, &l.name, "pv"), "pv", &l.pv);
            if let Some([lo, hi]) = range(&l.pv) {
                for (role, v) in [("pv_high", hi), ("pv_low", lo)] {
                    let name = format!("pv range {} = {v}", &role[3..]);
                    p.series.push(Series {
                        path: paths::loop_var(unit, &l.name, role),
                        tag: None,
                        // The instrument span would flatten a well-controlled
                        // pv: in the legend, hidden until clicked.
                        style: Style { visible: false, ..const_style(name, colour::RANGE) },
                        source: Source::Const(v),
                    });
                    pv_view.push(role.to_string());
                }
            }
            if let Some(sp) = &l.sp {
                add_tag(&mut p, paths::loop_var(unit, &l.name, "sp"), "sp", sp);
                pv_view.push("sp".into());
            }
            if let Some(op) = &l.op {
                add_tag(&mut p, paths::loop_var(unit, &l.name, "op"), "op", op);
                op_view.push("op".to_string());
                if let Some([lo, hi]) = range(op) {
                    for (role, v) in [("op_high", hi), ("op_low", lo)] {
                        let name = format!("op range {} = {v}", &role[3..]);
                        p.series.push(Series {
                            path: paths::loop_var(unit, &l.name, role),
                            tag: None,
                            style: const_style(name, colour::RANGE),
                            source: Source::Const(v),
                        });
                        op_view.push(role.to_string());
                    }
                }
            }
            let title = match unit {
                Some(u) => format!("{} ({u})", l.name),
                None => l.name.clone(),
            };
            let mut views = vec![ViewSpec {
                name: format!("{title} · pv, sp"),
                origin: paths::loop_root(unit, &l.name),
                children: pv_view,
                share: 3.0,
                legend: true,
            }];
            if !op_view.is_empty() {
                views.push(ViewSpec {
                    name: format!("{title} · op"),
                    origin: paths::loop_root(unit, &l.name),
                    children: op_view,
                    share: 2.0,
                    legend: false,
                });
            }
            if let Some(mode) = &l.mode {
                add_tag(&mut p, paths::loop_var(unit, &l.name, "mode"), "mode", mode);
                views.push(ViewSpec {
                    name: format!("{title} · mode"),
                    origin: paths::loop_root(unit, &l.name),
                    children: vec!["mode".into()],
                    share: 1.5,
                    legend: false,
                });
            }
            p.groups.push(Group { mpc: false, views });
        }
        for app in &file.mpc {
            let a = app.name.as_str();
            let mut views = Vec::new();
            if add_tag(&mut p, paths::mpc_on(a), "on", &app.status) {
                p.on_from_tag.insert(a.to_string());
            }
            let mut var = |p: &mut Plan,
                           kind: &str,
                           name: &str,
                           value: (&str, &str),
                           lp: Option<&String>,
                           high: Option<&Limit>,
                           low: Option<&Limit>| {
                add_tag(p, paths::mpc_var(a, kind, name, value.0), value.0, value.1);
                if let Some(t) = lp {
                    add_tag(p, paths::mpc_var(a, kind, name, "lp_target"), "lp_target", t);
                }
                for (role, lim) in [("high", high), ("low", low)] {
                    match lim {
                        Some(Limit::Tag(t)) => {
                            add_tag(p, paths::mpc_var(a, kind, name, role), role, t);
                        }
                        Some(Limit::Const(v)) => p.series.push(Series {
                            path: paths::mpc_var(a, kind, name, role),
                            tag: None,
                            style: const_style(format!("{role} = {v}"), colour::LIMIT),
                            source: Source::Const(*v),
                        }),
                        None => {}
                    }
                }
                views.push(ViewSpec {
                    name: format!("{a} · {} {name}", kind.to_uppercase()),
                    origin: paths::mpc_var_root(a, kind, name),
                    children: Vec::new(),
                    share: 1.0,
                    legend: true,
                });
            };
            for mv in &app.mv {
                var(&mut p, "mv", &mv.name, ("sp", &mv.sp), mv.lp_target.as_ref(), mv.high.as_ref(), mv.low.as_ref());
            }
            for cv in &app.cv {
                var(&mut p, "cv", &cv.name, ("pv", &cv.pv), cv.lp_target.as_ref(), cv.high.as_ref(), cv.low.as_ref());
            }
            for ff in &app.ff {
                var(&mut p, "ff", &ff.name, ("pv", &ff.tag), None, None, None);
            }
            views.insert(
                0,
                ViewSpec {
                    name: format!("MPC {a} · on"),
                    origin: paths::mpc_root(a),
                    children: vec!["on".into()],
                    share: 1.0,
                    legend: false,
                },
            );
            p.groups.push(Group { mpc: true, views });
        }
    }
    for (j, tag) in frame.tags.iter().enumerate() {
        if !placed[j] {
            p.other_tags = true;
            p.series.push(Series {
                path: paths::tag(tag),
                tag: Some(tag.clone()),
                style: Style { name: tag.clone(), color: None, width: 1.5, step: false, visible: true },
                source: Source::Tag(j),
            });
        }
    }
    p.missing = missing.into_iter().collect();
    p
}

/// Human duration: `45 s`, `7 min 30 s`, `2 h 13 min`, `3 d 4 h`.
pub fn format_duration(ns: i128) -> String {
    let s = (ns.max(0) as f64 / 1e9).round() as i64;
    if s < 60 {
        format!("{s} s")
    } else if s < 3600 {
        let (m, s) = (s / 60, s % 60);
        if s > 0 && m < 10 { format!("{m} min {s} s") } else { format!("{m} min") }
    } else if s < 86_400 {
        let m = (s + 30) / 60;
        let (h, m) = (m / 60, m % 60);
        if m > 0 { format!("{h} h {m} min") } else { format!("{h} h") }
    } else {
        let h = (s + 1800) / 3600;
        let (d, h) = (h / 24, h % 24);
        if h > 0 { format!("{d} d {h} h") } else { format!("{d} d") }
    }
}

/// The text and level of a period's boundary entry.
fn period_text(p: &Period, period_ns: i64) -> (String, &'static str) {
    let dur = format_duration((p.end.saturating_sub(p.start)) as i128 * period_ns as i128);
    let app = p.app.as_deref().unwrap_or("?");
    let what = p.tag.as_deref().unwrap_or("all tags");
    match p.kind {
        PeriodKind::MpcOn => (format!("MPC {app} on ({dur})"), TextLogLevel::INFO),
        PeriodKind::MpcOff => (format!("MPC {app} off ({dur})"), TextLogLevel::INFO),
        PeriodKind::Gap => (format!("gap in {what} ({dur})"), TextLogLevel::WARN),
        PeriodKind::BadData => (format!("bad data in {what} ({dur})"), TextLogLevel::WARN),
        PeriodKind::Flatline => (format!("{what} flat-lined ({dur})"), TextLogLevel::WARN),
    }
}

/// Rows of one entity being built: both timelines plus per-row batch length.
#[derive(Default)]
struct Rows {
    time_ns: Vec<i64>,
    sample: Vec<i64>,
}

impl Rows {
    fn push(&mut self, frame: &TagFrame, k: usize) {
        self.time_ns.push(frame.start_ns + k as i64 * frame.period_ns);
        self.sample.push(k as i64);
    }
    fn len(&self) -> usize {
        self.sample.len()
    }
    fn take_index(&mut self) -> [TimeColumn; 2] {
        [
            TimeColumn::new_timestamp_nanos_since_epoch(TIME_TIMELINE, std::mem::take(&mut self.time_ns)),
            TimeColumn::new_sequence(SAMPLE_TIMELINE, std::mem::take(&mut self.sample)),
        ]
    }
}

/// Writes frames and periods into one Rerun recording.
///
/// Call [`RerunSink::finish`] at the end: it sends the default layout,
/// flushes, and returns what was written. Dropping the sink without it still
/// closes the recording, but errors are then lost.
pub struct RerunSink {
    rec: RecordingStream,
    opts: RerunOptions,
    summary: RecordingSummary,
    groups: Vec<Group>,
    on_from_tag: BTreeSet<String>,
    other_tags: bool,
    state_paths: Vec<EntityPath>,
    /// Number of data-quality state lanes.
    quality_lanes: usize,
    period_events: bool,
    /// Longest frame written, and its period (for the plots' time axis).
    frame_len: usize,
    period_ns: i64,
    /// What the oscillation findings added to the layout.
    osc_layout: Option<oscillation::OscillationLayout>,
    /// What the validation findings added to the layout.
    val_layout: Option<validation::ValidationLayout>,
    /// What the audit added to the layout.
    audit_layout: Option<audit::AuditLayout>,
    /// Open on the diagnostics tabs rather than the tags.
    diag_focus: bool,
    /// An overview (`overview/…`) was logged: the layout gets its tab.
    overview: bool,
}

impl RerunSink {
    /// Open `target` for application `app_id`. `started_ns` (the frame's
    /// first time, usually) becomes the recording's start time.
    ///
    /// # Errors
    /// See [`open_stream`]; [`Error::BadOption`] for invalid options.
    pub fn open(target: &RerunTarget, app_id: &str, opts: &RerunOptions, started_ns: Option<i64>) -> Result<RerunSink> {
        opts.validate()?;
        let rec = open_stream_with(target, app_id, opts, started_ns)?;
        Ok(RerunSink::new(rec, app_id, opts, target.to_string()))
    }

    /// Wrap an already open stream (e.g. a memory sink in a test, or a
    /// stream shared with other writers).
    ///
    /// # Errors
    /// [`Error::BadOption`] for invalid options.
    pub fn from_stream(rec: RecordingStream, app_id: &str, opts: &RerunOptions) -> Result<RerunSink> {
        opts.validate()?;
        Ok(RerunSink::new(rec, app_id, opts, "stream".into()))
    }

    fn new(rec: RecordingStream, app_id: &str, opts: &RerunOptions, target: String) -> RerunSink {
        let info = rec.store_info();
        let app_id = info.as_ref().map_or_else(|| app_id.to_string(), |i| i.application_id().as_str().to_string());
        let recording_id =
            info.as_ref().map(|i| i.store_id.recording_id().as_str().to_string()).or_else(|| opts.recording_id.clone()).unwrap_or_default();
        RerunSink {
            rec,
            opts: opts.clone(),
            summary: RecordingSummary {
                app_id,
                recording_id,
                target,
                chunk_rows: opts.chunk_rows,
                entities: Vec::new(),
                missing_tags: Vec::new(),
            },
            groups: Vec::new(),
            on_from_tag: BTreeSet::new(),
            other_tags: false,
            state_paths: Vec::new(),
            quality_lanes: 0,
            period_events: false,
            frame_len: 0,
            period_ns: 1,
            osc_layout: None,
            val_layout: None,
            audit_layout: None,
            diag_focus: false,
            overview: false,
        }
    }

    /// Open the layout on the diagnostics tab instead of the tags (for
    /// single-diagnostic commands such as `oscillation --rrd`).
    pub fn focus_diagnostics(&mut self) {
        self.diag_focus = true;
    }

    /// The underlying stream, to log more (diagnostics) into the same
    /// recording.
    pub fn stream(&self) -> &RecordingStream {
        &self.rec
    }

    fn entry(&mut self, path: &EntityPath, kind: EntityKind, tag: Option<&str>) -> &mut EntitySummary {
        let p = path.to_string();
        let i = match self.summary.entities.iter().position(|e| e.path == p) {
            Some(i) => i,
            None => {
                self.summary.entities.push(EntitySummary {
                    path: p,
                    kind,
                    tag: tag.map(str::to_string),
                    values: 0,
                    breaks: 0,
                    repeats: 0,
                    chunks: 0,
                });
                self.summary.entities.len() - 1
            }
        };
        &mut self.summary.entities[i]
    }

    fn style(&self, path: &EntityPath, s: &Style) -> Result<()> {
        let mut lines = SeriesLines::new()
            .with_names([s.name.as_str()])
            .with_widths([s.width])
            // Min/max keeps spikes and oscillation peaks visible when zoomed out.
            .with_aggregation_policy(AggregationPolicy::MinMax);
        if let Some(c) = s.color {
            lines = lines.with_colors([c]);
        }
        if s.step {
            lines = lines.with_interpolation_mode(InterpolationMode::StepAfter);
        }
        if !s.visible {
            lines = lines.with_visible_series([false]);
        }
        self.rec.log_static(path.clone(), &lines).map_err(rerun_err)
    }

    fn send_scalars(&self, paths: &[EntityPath], rows: &mut Rows, values: &mut Vec<f64>, lengths: &mut Vec<usize>) -> Result<()> {
        let index = rows.take_index();
        let cols: Vec<SerializedComponentColumn> =
            Scalars::new(std::mem::take(values)).columns(std::mem::take(lengths)).map_err(rerun_err)?.collect();
        for path in paths {
            self.rec.send_columns(path.clone(), index.clone(), cols.clone()).map_err(rerun_err)?;
        }
        Ok(())
    }

    /// Column `j` of `frame` to every path in `paths`: valid samples as
    /// values (but not those inside a run of repeats, unless
    /// [`RerunOptions::keep_repeats`]), an empty row at the start of each
    /// invalid run.
    fn send_tag(&mut self, frame: &TagFrame, j: usize, paths: &[EntityPath], tag: &str) -> Result<()> {
        let (col, valid) = (&frame.columns[j], &frame.valid[j]);
        let n = frame.len.min(col.len()).min(valid.len());
        let ok = |k: usize| valid[k] && col[k].is_finite();
        let (mut rows, mut values, mut lengths) = (Rows::default(), Vec::new(), Vec::new());
        let (mut n_values, mut n_breaks, mut n_repeats, mut chunks) = (0, 0, 0, 0);
        let mut prev_ok = false;
        for k in 0..n {
            let x = col[k];
            let ok_k = ok(k);
            // Bit for bit, so that 0.0 and -0.0 (or two NaN payloads) stay apart.
            let repeat = !self.opts.keep_repeats
                && ok_k
                && prev_ok
                && k + 1 < n
                && k % REPEAT_ANCHOR != 0
                && ok(k + 1)
                && col[k - 1].to_bits() == x.to_bits()
                && col[k + 1].to_bits() == x.to_bits();
            if repeat {
                n_repeats += 1;
            } else if ok_k {
                rows.push(frame, k);
                values.push(x);
                lengths.push(1);
                n_values += 1;
            } else if prev_ok {
                rows.push(frame, k);
                lengths.push(0);
                n_breaks += 1;
            }
            prev_ok = ok_k;
            if rows.len() >= self.opts.chunk_rows {
                self.send_scalars(paths, &mut rows, &mut values, &mut lengths)?;
                chunks += 1;
            }
        }
        if rows.len() > 0 {
            self.send_scalars(paths, &mut rows, &mut values, &mut lengths)?;
            chunks += 1;
        }
        for path in paths {
            let e = self.entry(path, EntityKind::Scalars, Some(tag));
            e.values += n_values;
            e.breaks += n_breaks;
            e.repeats += n_repeats;
            e.chunks += chunks;
        }
        Ok(())
    }

    /// The min/max overview of column `j` to `overview/<path>` for every
    /// path in `paths`: the frame cut into [`RerunOptions::overview_buckets`]
    /// buckets of equal length; per bucket, its smallest and largest valid
    /// value at their own samples (one row when they are the same sample);
    /// a bucket without a valid sample breaks the line. Values stay exact;
    /// gaps shorter than a bucket are bridged.
    fn send_overview(&mut self, frame: &TagFrame, j: usize, paths: &[EntityPath], tag: &str) -> Result<()> {
        let (col, valid) = (&frame.columns[j], &frame.valid[j]);
        let n = frame.len.min(col.len()).min(valid.len());
        let width = n.div_ceil(self.opts.overview_buckets.max(1)).max(1);
        let (mut rows, mut values, mut lengths) = (Rows::default(), Vec::new(), Vec::new());
        let (mut n_values, mut n_breaks, mut chunks) = (0, 0, 0);
        let mut prev_ok = false;
        for start in (0..n).step_by(width) {
            let end = (start + width).min(n);
            let (mut lo, mut hi): (Option<usize>, Option<usize>) = (None, None);
            for k in start..end {
                let x = col[k];
                if !(valid[k] && x.is_finite()) {
                    continue;
                }
                if lo.is_none_or(|i| x < col[i]) {
                    lo = Some(k);
                }
                if hi.is_none_or(|i| x > col[i]) {
                    hi = Some(k);
                }
            }
            match (lo, hi) {
                (Some(a), Some(b)) => {
                    let (first, second) = (a.min(b), a.max(b));
                    for k in if first == second { vec![first] } else { vec![first, second] } {
                        rows.push(frame, k);
                        values.push(col[k]);
                        lengths.push(1);
                        n_values += 1;
                        if rows.len() >= self.opts.chunk_rows {
                            self.send_scalars_to_overview(paths, &mut rows, &mut values, &mut lengths)?;
                            chunks += 1;
                        }
                    }
                    prev_ok = true;
                }
                _ if prev_ok => {
                    rows.push(frame, start);
                    lengths.push(0);
                    n_breaks += 1;
                    prev_ok = false;
                }
                _ => {}
            }
            if rows.len() >= self.opts.chunk_rows {
                self.send_scalars_to_overview(paths, &mut rows, &mut values, &mut lengths)?;
                chunks += 1;
            }
        }
        if rows.len() > 0 {
            self.send_scalars_to_overview(paths, &mut rows, &mut values, &mut lengths)?;
            chunks += 1;
        }
        for path in paths {
            let e = self.entry(&paths::overview(path), EntityKind::Scalars, Some(tag));
            e.values += n_values;
            e.breaks += n_breaks;
            e.chunks += chunks;
        }
        Ok(())
    }

    fn send_scalars_to_overview(&self, of: &[EntityPath], rows: &mut Rows, values: &mut Vec<f64>, lengths: &mut Vec<usize>) -> Result<()> {
        let targets: Vec<EntityPath> = of.iter().map(paths::overview).collect();
        self.send_scalars(&targets, rows, values, lengths)
    }

    /// A constant as a horizontal line over the whole frame (two rows).
    fn send_const(&mut self, frame: &TagFrame, path: &EntityPath, v: f64) -> Result<()> {
        if frame.len == 0 {
            return Ok(());
        }
        let mut rows = Rows::default();
        let ks: Vec<usize> = if frame.len == 1 { vec![0] } else { vec![0, frame.len - 1] };
        for &k in &ks {
            rows.push(frame, k);
        }
        let mut values = vec![v; ks.len()];
        let mut lengths = vec![1; ks.len()];
        self.send_scalars(std::slice::from_ref(path), &mut rows, &mut values, &mut lengths)?;
        let e = self.entry(path, EntityKind::Scalars, None);
        e.values += ks.len();
        e.chunks += 1;
        Ok(())
    }

    /// Text entries at grid indices `ks`.
    fn send_text(&mut self, frame: &TagFrame, path: &EntityPath, entries: &[(usize, String, &'static str)]) -> Result<()> {
        for batch in entries.chunks(self.opts.chunk_rows) {
            let mut rows = Rows::default();
            for (k, _, _) in batch {
                rows.push(frame, *k);
            }
            let log = TextLog::update_fields()
                .with_many_text(batch.iter().map(|(_, t, _)| t.as_str()))
                .with_many_level(batch.iter().map(|(_, _, l)| *l));
            let cols = log.columns_of_unit_batches().map_err(rerun_err)?;
            self.rec.send_columns(path.clone(), rows.take_index(), cols).map_err(rerun_err)?;
            let e = self.entry(path, EntityKind::TextLog, None);
            e.values += batch.len();
            e.chunks += 1;
        }
        Ok(())
    }

    /// State changes `(k, state)`; an empty state is a reset (a gap in the
    /// lane).
    fn send_states(&mut self, frame: &TagFrame, path: &EntityPath, changes: &[(usize, &str)]) -> Result<()> {
        for batch in changes.chunks(self.opts.chunk_rows) {
            let mut rows = Rows::default();
            for (k, _) in batch {
                rows.push(frame, *k);
            }
            let cols = StateChange::new().with_state(batch.iter().map(|(_, s)| *s)).columns_of_unit_batches().map_err(rerun_err)?;
            self.rec.send_columns(path.clone(), rows.take_index(), cols).map_err(rerun_err)?;
            let resets = batch.iter().filter(|(_, s)| s.is_empty()).count();
            let e = self.entry(path, EntityKind::State, None);
            e.values += batch.len() - resets;
            e.breaks += resets;
            e.chunks += 1;
        }
        Ok(())
    }

    /// A series whose value `i` belongs to sample `sample(i)`; `None`s break
    /// the line.
    fn send_series(&mut self, frame: &TagFrame, path: &EntityPath, values: &[Option<f64>], sample: impl Fn(usize) -> usize) -> Result<()> {
        let (mut rows, mut vals, mut lengths) = (Rows::default(), Vec::new(), Vec::new());
        let (mut n, mut breaks, mut chunks, mut prev) = (0, 0, 0, false);
        for (i, v) in values.iter().enumerate() {
            let k = sample(i).min(frame.len.saturating_sub(1));
            match v.filter(|x| x.is_finite()) {
                Some(x) => {
                    rows.push(frame, k);
                    vals.push(x);
                    lengths.push(1);
                    n += 1;
                    prev = true;
                }
                None if prev => {
                    rows.push(frame, k);
                    lengths.push(0);
                    breaks += 1;
                    prev = false;
                }
                None => {}
            }
            if rows.len() >= self.opts.chunk_rows {
                self.send_scalars(std::slice::from_ref(path), &mut rows, &mut vals, &mut lengths)?;
                chunks += 1;
            }
        }
        if rows.len() > 0 {
            self.send_scalars(std::slice::from_ref(path), &mut rows, &mut vals, &mut lengths)?;
            chunks += 1;
        }
        let e = self.entry(path, EntityKind::Scalars, None);
        e.values += n;
        e.breaks += breaks;
        e.chunks += chunks;
        Ok(())
    }

    /// Static line style: legend name, colour, width.
    fn line_style(&self, path: &EntityPath, name: &str, color: [u8; 3], width: f32) -> Result<()> {
        self.rec.log_static(path.clone(), &lines(name, color, width)).map_err(rerun_err)
    }

    /// Set both timelines to grid index `k` for the next `log` calls.
    fn at_sample(&self, frame: &TagFrame, k: usize) {
        self.rec.set_time_sequence(SAMPLE_TIMELINE, k as i64);
        self.rec.set_timestamp_nanos_since_epoch(TIME_TIMELINE, frame.time_ns(k));
    }

    /// Send the default layout, flush, and report what was written.
    ///
    /// # Errors
    /// [`Error::Rerun`] when the file or connection fails to take the data.
    pub fn finish(mut self) -> Result<RecordingSummary> {
        if self.opts.blueprint {
            self.send_blueprint()?;
        }
        self.rec.flush_blocking().map_err(rerun_err)?;
        // Dropping the last handle closes the sink (writes the .rrd footer).
        Ok(std::mem::replace(
            &mut self.summary,
            RecordingSummary {
                app_id: String::new(),
                recording_id: String::new(),
                target: String::new(),
                chunk_rows: 0,
                entities: Vec::new(),
                missing_tags: Vec::new(),
            },
        ))
    }

    /// The default layout, sent as a blueprint that is made active.
    ///
    /// The SDK's `Blueprint` builder has no setter for a view's time axis, and
    /// the viewer's own default shows ±30 s around the time cursor, which
    /// hides almost all of a replay. So the blueprint is rendered into a
    /// memory stream, a `TimeAxis` (whole frame, or a window for long
    /// frames) is added for every time-series view (and a hidden
    /// `PlotLegend` where the title names the one series), `TextLogColumns`
    /// for the text-log views that ask for them ([`ViewExtra`]), and the
    /// lot goes to the recording stream as one blueprint.
    fn send_blueprint(&self) -> Result<()> {
        let (blueprint, plots) = self.blueprint();
        let app = self.rec.store_info().map(|i| i.application_id().clone()).unwrap_or_else(rerun::ApplicationId::unknown);
        let (mem, storage) = RecordingStreamBuilder::new(app)
            .blueprint()
            .recording_id(format!("{}-layout", self.summary.recording_id))
            .memory()
            .map_err(rerun_err)?;
        blueprint.send(&mem, BlueprintActivation { make_active: true, make_default: true }).map_err(rerun_err)?;
        // A global link would make the viewer ignore `view_range` and fall back
        // to its ±30 s window, so plots zoom independently.
        let axis = TimeAxis::new().with_link(LinkAxis::Independent).with_view_range(self.plot_range());
        let whole = TimeAxis::new().with_link(LinkAxis::Independent).with_view_range(rerun::datatypes::TimeRange::EVERYTHING);
        mem.set_time_sequence("blueprint", 0);
        let no_legend = PlotLegend::new().with_visible(false);
        for (view, extra) in &plots {
            match *extra {
                ViewExtra::Plot { legend } | ViewExtra::Overview { legend } => {
                    let axis = if matches!(extra, ViewExtra::Overview { .. }) { &whole } else { &axis };
                    mem.log(view.join(&EntityPath::from_single_string("TimeAxis")), axis).map_err(rerun_err)?;
                    if !legend {
                        mem.log(view.join(&EntityPath::from_single_string("PlotLegend")), &no_legend).map_err(rerun_err)?;
                    }
                }
                ViewExtra::Log { time } => {
                    // Level and text; the entity path column only narrows the text.
                    let column = |kind, visible: bool| TextLogColumn { kind, visible: visible.into() };
                    let columns = TextLogColumns::new()
                        .with_timeline_columns([TimelineColumn { timeline: TIME_TIMELINE.into(), visible: time.into() }])
                        .with_text_log_columns([
                            column(TextLogColumnKind::EntityPath, false),
                            column(TextLogColumnKind::LogLevel, true),
                            column(TextLogColumnKind::Body, true),
                        ]);
                    mem.log(view.join(&EntityPath::from_single_string("TextLogColumns")), &columns).map_err(rerun_err)?;
                }
            }
        }
        mem.flush_blocking().map_err(rerun_err)?;
        let msgs = storage.take();
        let Some(cmd) = msgs.iter().find_map(|m| match m {
            LogMsg::BlueprintActivationCommand(c) => Some(c.clone()),
            _ => None,
        }) else {
            return Err(Error::Rerun("the layout produced no blueprint".into()));
        };
        let own = mem.store_info().map(|i| i.store_id);
        let mut out = Vec::with_capacity(msgs.len());
        for mut m in msgs {
            match &m {
                LogMsg::BlueprintActivationCommand(_) => continue,
                LogMsg::SetStoreInfo(i) if Some(&i.info.store_id) == own.as_ref() => continue,
                _ => {}
            }
            m.set_store_id(cmd.blueprint_id.clone());
            out.push(m);
        }
        self.rec.send_blueprint(out, cmd);
        Ok(())
    }

    /// The time axis of every plot: the whole frame up to
    /// [`RerunOptions::full_view_samples`] samples, else that many samples
    /// around the time cursor.
    fn plot_range(&self) -> rerun::datatypes::TimeRange {
        if self.frame_len <= self.opts.full_view_samples {
            rerun::datatypes::TimeRange::EVERYTHING
        } else {
            let half = (self.opts.full_view_samples / 2) as i64;
            rerun::datatypes::TimeRange::from_cursor_plus_minus(half.saturating_mul(self.period_ns.max(1)))
        }
    }

    /// The layout, and the blueprint path of each view `send_blueprint`
    /// completes, with what it adds.
    /// The **Tags** tab (`overview == false`), or the **Overview** tab: the
    /// same plots showing the `overview/…` series over the whole log.
    fn tag_layout(&self, plots: &mut Vec<(EntityPath, ViewExtra)>, overview: bool) -> ContainerLike {
        let mut plot = |v: TimeSeriesView, legend: bool| -> ContainerLike {
            let c = ContainerLike::from(v);
            if let ContainerLike::View(v) = &c {
                plots.push((v.blueprint_path(), if overview { ViewExtra::Overview { legend } } else { ViewExtra::Plot { legend } }));
            }
            c
        };
        let at = |p: &EntityPath| if overview { paths::overview(p) } else { p.clone() };
        let mut rows: Vec<ContainerLike> = Vec::new();
        let mut shares: Vec<f32> = Vec::new();
        let lanes = self.state_paths.len() + self.quality_lanes;
        if lanes > 0 {
            let mut contents: Vec<String> = self.state_paths.iter().map(|p| format!("+ {p}")).collect();
            if self.quality_lanes > 0 {
                contents.push(format!("+ {}/**", paths::quality_root()));
            }
            rows.push(StateTimelineView::new("Operating periods").with_contents(contents).into());
            // Enough height for about five lanes; more scroll.
            shares.push(0.6 + 0.5 * lanes.min(5) as f32);
        }
        let mut loops: Vec<ContainerLike> = Vec::new();
        let mut apps: Vec<(ContainerLike, usize)> = Vec::new();
        for g in &self.groups {
            let specs: Vec<&ViewSpec> = g
                .views
                .iter()
                // The state lanes show on/off better than the status line.
                .filter(|v| v.children != ["on"] || self.state_paths.is_empty())
                .collect();
            let views: Vec<ContainerLike> = specs
                .iter()
                .map(|v| {
                    let contents: Vec<String> = if v.children.is_empty() {
                        vec!["$origin/**".to_string()]
                    } else {
                        v.children.iter().map(|c| format!("+ $origin/{}", EntityPathPart::new(c.as_str()).escaped_string())).collect()
                    };
                    plot(TimeSeriesView::new(v.name.clone()).with_origin(at(&v.origin)).with_contents(contents), v.legend)
                })
                .collect();
            if views.is_empty() {
                continue;
            }
            if g.mpc {
                // Two rows up to eight plots, then four columns.
                let columns = views.len().div_ceil(2).clamp(1, 4) as u32;
                let rows_n = views.len().div_ceil(columns as usize);
                apps.push((Grid::new(views).with_grid_columns(columns).into(), rows_n));
            } else if views.len() == 1 {
                loops.extend(views);
            } else {
                loops.push(Vertical::new(views).with_row_shares(specs.iter().map(|v| v.share).collect::<Vec<_>>()).into());
            }
        }
        if !loops.is_empty() {
            rows.push(Grid::new(loops).into());
            shares.push(5.0);
        }
        for (app, n) in apps {
            rows.push(app);
            shares.push(2.0 * n.min(3) as f32);
        }
        if self.other_tags {
            rows.push(plot(TimeSeriesView::new("Other tags").with_origin(at(&paths::tags_root())), true));
            shares.push(if shares.is_empty() { 6.0 } else { 2.0 });
        }
        if self.period_events {
            rows.push(TextLogView::new("Events").with_origin(paths::periods()).into());
            shares.push(2.0);
        }
        let name = if overview {
            format!("Overview (min/max per {} samples)", self.frame_len.div_ceil(self.opts.overview_buckets.max(1)))
        } else {
            "Tags".to_string()
        };
        Vertical::new(rows).with_row_shares(shares).with_name(name).into()
    }

    fn blueprint(&self) -> (Blueprint, Vec<(EntityPath, ViewExtra)>) {
        let mut plots = Vec::new();
        let mut replay = Vec::new();
        if self.overview {
            replay.push(self.tag_layout(&mut plots, true));
        }
        replay.push(self.tag_layout(&mut plots, false));
        let bp = Blueprint::new(self.with_diagnostics_tabs(replay, &mut plots))
            .with_time_panel(
                TimePanel::new().with_timeline(TIME_TIMELINE).with_play_state(PlayState::Paused).with_state(PanelState::Collapsed),
            )
            // Room for the plots; both panels open with one click.
            .with_blueprint_panel(BlueprintPanel::new().with_state(PanelState::Collapsed))
            .with_selection_panel(SelectionPanel::new().with_state(PanelState::Collapsed));
        (bp, plots)
    }
}

impl Sink for RerunSink {
    fn write_oscillation(&mut self, frame: &TagFrame, report: &crate::diag::plantwide::OscillationReport) -> Result<()> {
        self.write_oscillation_report(frame, report)
    }

    fn write_validation(&mut self, frame: &TagFrame, report: &crate::diag::validation::loops::ValidationReport) -> Result<()> {
        self.write_validation_report(frame, report)
    }

    fn write_mismatch(&mut self, frame: &TagFrame, report: &crate::diag::mismatch::app::AppMismatch) -> Result<()> {
        self.write_mismatch_report(frame, report)
    }

    fn write_audit(&mut self, frame: &TagFrame, report: &crate::diag::mpc::AuditReport) -> Result<()> {
        self.write_audit_report(frame, report)
    }

    fn write_frame(&mut self, frame: &TagFrame, plant: Option<&Plant>) -> Result<()> {
        let plan = plan(frame, plant);
        if frame.len > self.frame_len {
            self.frame_len = frame.len;
            self.period_ns = frame.period_ns;
        }
        // One pass per column, to every path that shows it.
        let mut by_column: BTreeMap<usize, Vec<usize>> = BTreeMap::new();
        for (i, s) in plan.series.iter().enumerate() {
            self.style(&s.path, &s.style)?;
            if let Source::Tag(j) = s.source {
                by_column.entry(j).or_default().push(i);
            }
        }
        let overview = self.opts.overview_for(frame.len);
        for (i, s) in plan.series.iter().enumerate() {
            let ov = paths::overview(&s.path);
            if overview {
                self.style(&ov, &s.style)?;
            }
            match s.source {
                Source::Tag(j) => {
                    // Send when meeting the column's first series.
                    if by_column.get(&j).and_then(|v| v.first()) == Some(&i) {
                        let paths: Vec<EntityPath> = by_column[&j].iter().map(|&i| plan.series[i].path.clone()).collect();
                        let tag = s.tag.as_deref().unwrap_or_default();
                        self.send_tag(frame, j, &paths, tag)?;
                        if overview {
                            self.send_overview(frame, j, &paths, tag)?;
                        }
                    }
                }
                Source::Const(v) => {
                    self.send_const(frame, &s.path, v)?;
                    if overview {
                        self.send_const(frame, &ov, v)?;
                    }
                }
            }
        }
        self.overview |= overview;
        // Keep the summary in plan order (send_tag registered all paths of a
        // column at once).
        // (overview entities after all the tags).
        let mut order: BTreeMap<String, usize> = BTreeMap::new();
        for p in plan.series.iter().map(|s| s.path.clone()).chain(plan.series.iter().map(|s| paths::overview(&s.path))) {
            let i = order.len();
            order.entry(p.to_string()).or_insert(i);
        }
        self.summary.entities.sort_by_key(|e| order.get(&e.path).copied().unwrap_or(usize::MAX));
        self.summary.missing_tags.extend(plan.missing);
        self.groups.extend(plan.groups);
        self.on_from_tag.extend(plan.on_from_tag);
        self.other_tags |= plan.other_tags;
        Ok(())
    }

    fn write_periods(&mut self, frame: &TagFrame, periods: &[Period]) -> Result<()> {
        if periods.is_empty() {
            return Ok(());
        }
        let mut sorted: Vec<&Period> = periods.iter().collect();
        sorted.sort_by_key(|p| (p.start, p.end));
        let last = frame.len.saturating_sub(1);
        let at = |k: usize| k.min(last);

        // Text entries: all at events/periods, app ones also at mpc/<app>/events.
        let mut all = Vec::new();
        let mut per_app: BTreeMap<&str, Vec<(usize, String, &'static str)>> = BTreeMap::new();
        for p in &sorted {
            let (text, level) = period_text(p, frame.period_ns);
            if let Some(a) = &p.app {
                per_app.entry(a.as_str()).or_default().push((at(p.start), text.clone(), level));
            }
            all.push((at(p.start), text, level));
        }
        self.send_text(frame, &paths::periods(), &all)?;
        self.period_events = true;
        for (a, entries) in &per_app {
            self.send_text(frame, &paths::mpc_events(a), entries)?;
        }

        // State lanes: mpc/<app>/state and events/quality/<tag>.
        let mut lanes: BTreeMap<EntityPath, Vec<(usize, usize, &'static str)>> = BTreeMap::new();
        for p in &sorted {
            let (path, state) = match (p.kind, &p.app) {
                (PeriodKind::MpcOn, Some(a)) => (paths::mpc_state(a), "on"),
                (PeriodKind::MpcOff, Some(a)) => (paths::mpc_state(a), "off"),
                (PeriodKind::MpcOn | PeriodKind::MpcOff, None) => continue,
                (PeriodKind::Gap, _) => (paths::quality(p.tag.as_deref()), "gap"),
                (PeriodKind::BadData, _) => (paths::quality(p.tag.as_deref()), "bad data"),
                (PeriodKind::Flatline, _) => (paths::quality(p.tag.as_deref()), "flatline"),
            };
            lanes.entry(path).or_default().push((p.start, p.end, state));
        }
        for (path, spans) in &lanes {
            let is_mpc = spans.iter().any(|s| s.2 == "on" || s.2 == "off");
            let config = if is_mpc {
                StateConfiguration::new().with_values(["on", "off"]).with_colors([colour::ON, colour::OFF])
            } else {
                self.quality_lanes += 1;
                StateConfiguration::new().with_values(["gap", "bad data", "flatline"]).with_colors([colour::OFF, colour::BAD, colour::FLAT])
            };
            self.rec.log_static(path.clone(), &config).map_err(rerun_err)?;
            let mut changes: Vec<(usize, &str)> = Vec::new();
            for (i, &(start, end, state)) in spans.iter().enumerate() {
                changes.push((start, state));
                let next_start = spans.get(i + 1).map(|s| s.0);
                if end < frame.len && next_start != Some(end) {
                    changes.push((end, ""));
                }
            }
            changes.sort_by_key(|c| c.0); // overlapping periods of one tag
            self.send_states(frame, path, &changes)?;
            if is_mpc && !self.state_paths.contains(path) {
                self.state_paths.push(path.clone());
            }
        }

        // mpc/<app>/on as a 0/1 step from the periods when no status tag was logged.
        let mut on_spans: BTreeMap<&str, Vec<(usize, usize, f64)>> = BTreeMap::new();
        for p in &sorted {
            let v = match p.kind {
                PeriodKind::MpcOn => 1.0,
                PeriodKind::MpcOff => 0.0,
                _ => continue,
            };
            if let Some(a) = p.app.as_deref().filter(|a| !self.on_from_tag.contains(*a)) {
                on_spans.entry(a).or_default().push((p.start, p.end, v));
            }
        }
        for (a, spans) in on_spans {
            let path = paths::mpc_on(a);
            self.style(
                &path,
                &Style { name: format!("MPC {a} on (from periods)"), color: Some(colour::ON), width: 1.5, step: true, visible: true },
            )?;
            let (mut rows, mut values, mut lengths) = (Rows::default(), Vec::new(), Vec::new());
            let mut n = (0, 0);
            for (i, &(start, end, v)) in spans.iter().enumerate() {
                if start >= frame.len || end <= start {
                    continue;
                }
                for k in [start, end.min(frame.len) - 1] {
                    if rows.sample.last() != Some(&(k as i64)) {
                        rows.push(frame, k);
                        values.push(v);
                        lengths.push(1);
                        n.0 += 1;
                    }
                }
                let next_start = spans.get(i + 1).map(|s| s.0);
                if end < frame.len && next_start != Some(end) {
                    rows.push(frame, end);
                    lengths.push(0);
                    n.1 += 1;
                }
            }
            let chunks = rows.len().div_ceil(self.opts.chunk_rows);
            // Few rows (two per period): one chunk unless chunk_rows is tiny.
            while rows.len() > 0 {
                let take = rows.len().min(self.opts.chunk_rows);
                let mut part = Rows { time_ns: rows.time_ns.drain(..take).collect(), sample: rows.sample.drain(..take).collect() };
                let mut part_len: Vec<usize> = lengths.drain(..take).collect();
                let nv = part_len.iter().sum::<usize>();
                let mut part_val: Vec<f64> = values.drain(..nv).collect();
                self.send_scalars(std::slice::from_ref(&path), &mut part, &mut part_val, &mut part_len)?;
            }
            let e = self.entry(&path, EntityKind::Scalars, None);
            e.values += n.0;
            e.breaks += n.1;
            e.chunks += chunks;
            if !self.groups.iter().any(|g| g.views.iter().any(|v| v.origin == paths::mpc_root(a))) {
                self.groups.push(Group {
                    mpc: true,
                    views: vec![ViewSpec {
                        name: format!("MPC {a} · on"),
                        origin: paths::mpc_root(a),
                        children: vec!["on".into()],
                        share: 1.0,
                        legend: false,
                    }],
                });
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_like_a_person_wrote_them() {
        let s = 1_000_000_000i128;
        assert_eq!(format_duration(45 * s), "45 s");
        assert_eq!(format_duration(450 * s), "7 min 30 s");
        assert_eq!(format_duration(25 * 60 * s), "25 min");
        assert_eq!(format_duration((2 * 3600 + 13 * 60) * s), "2 h 13 min");
        assert_eq!(format_duration(3 * 3600 * s), "3 h");
        assert_eq!(format_duration((3 * 86_400 + 4 * 3600) * s), "3 d 4 h");
    }

    #[test]
    fn paths_escape_reserved_characters_in_one_part() {
        let p = paths::tag("/plant/LC2.pv");
        assert_eq!(p.len(), 2);
        assert_eq!(p.to_string(), r"/tags/\/plant\/LC2.pv");
        let p = paths::tag("FIC 101 Δp");
        assert_eq!(p.to_string(), r"/tags/FIC\ 101\ Δp");
        assert_eq!(EntityPath::from(p.to_string()), p, "the printed path parses back");
        assert_eq!(paths::loop_var(Some("Unit 1"), "LC1", "pv").to_string(), r"/plant/Unit\ 1/LC1/pv");
        assert_eq!(paths::loop_var(None, "LC1", "pv").to_string(), "/plant/LC1/pv");
        assert_eq!(paths::mpc_var("KHU", "mv", "MV1", "high").to_string(), "/mpc/KHU/mv/MV1/high");
        assert_eq!(paths::tag("").to_string(), r"/tags/\(empty\)");
    }

    #[test]
    fn connect_urls_are_completed() {
        assert_eq!(RerunTarget::Connect("127.0.0.1:9876".into()).connect_url().unwrap(), "rerun+http://127.0.0.1:9876/proxy");
        assert_eq!(RerunTarget::Connect("rerun+http://h:1/proxy".into()).connect_url().unwrap(), "rerun+http://h:1/proxy");
    }
}
