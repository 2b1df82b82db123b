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
//! path part is one unescaped `EntityPathPart`, so `/`, `.`, spaces and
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
//! One concept per file:
//!
//! | file | holds |
//! | --- | --- |
//! | [`paths`] | every entity path (and view query) of the recording |
//! | `options.rs` | [`RerunOptions`] and its defaults |
//! | `stream.rs` | [`RerunTarget`], [`open_stream`], [`application_id`] |
//! | `summary.rs` | [`RecordingSummary`], [`EntitySummary`], [`EntityKind`] |
//! | `sink.rs` | [`RerunSink`] and its [`Sink`] implementation |
//! | `columns.rs` | rows on both timelines and the calls that send them |
//! | `plan.rs` | where each tag of a frame goes (pure placement) |
//! | `style.rs` | colours and line styles per role |
//! | `frame.rs` | the tags, constants and the overview |
//! | `periods.rs` | period events, state lanes, [`format_duration`] |
//! | `oscillation.rs`, [`validation`], [`audit`] | each diagnostic's entities and its tab |
//! | `layout.rs` | the blueprint: the Tags and Overview tabs, the tabs around them |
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

mod columns;
mod frame;
mod layout;
mod options;
pub mod paths;
mod periods;
mod plan;
mod sink;
mod stream;
mod style;
mod summary;

pub mod audit;
mod oscillation;
pub mod validation;

pub use columns::{SAMPLE_TIMELINE, TIME_TIMELINE};
pub use options::{DEFAULT_CHUNK_ROWS, DEFAULT_OVERVIEW_ABOVE, DEFAULT_OVERVIEW_BUCKETS, REPEAT_ANCHOR, RerunOptions};
pub use periods::format_duration;
pub use sink::RerunSink;
pub use stream::{RerunTarget, application_id, open_stream};
pub use summary::{EntityKind, EntitySummary, RecordingSummary};

use crate::error::Result;
use crate::frame::TagFrame;
use crate::plant::Plant;
use crate::segment::Period;
use crate::sink::Sink;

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
/// See [`replay_to_rerun`]; [`crate::Error::BadOption`] for invalid options.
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
