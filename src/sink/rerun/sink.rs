//! [`RerunSink`]: one recording, what was sent to it, and what its layout
//! will show; [`Sink`] routes each result to the file that draws it.

use std::collections::BTreeSet;

use rerun::{EntityPath, RecordingStream};

use super::plan::Group;
use super::stream::{RerunTarget, open_stream_with, rerun_err};
use super::{EntityKind, EntitySummary, RecordingSummary, RerunOptions, audit, oscillation, validation};
use crate::diag::mismatch::app::AppMismatch;
use crate::diag::mpc::AuditReport;
use crate::diag::plantwide::OscillationReport;
use crate::diag::validation::loops::ValidationReport;
use crate::error::Result;
use crate::frame::TagFrame;
use crate::plant::Plant;
use crate::segment::Period;
use crate::sink::Sink;

/// Writes frames, periods and diagnostics into one Rerun recording.
///
/// Call [`RerunSink::finish`] at the end: it sends the default layout,
/// flushes, and returns what was written. Dropping the sink without it still
/// closes the recording, but errors are then lost.
pub struct RerunSink {
    pub(super) rec: RecordingStream,
    pub(super) opts: RerunOptions,
    pub(super) summary: RecordingSummary,
    pub(super) groups: Vec<Group>,
    pub(super) on_from_tag: BTreeSet<String>,
    pub(super) other_tags: bool,
    pub(super) state_paths: Vec<EntityPath>,
    /// Number of data-quality state lanes.
    pub(super) quality_lanes: usize,
    pub(super) period_events: bool,
    /// Longest frame written, and its period (for the plots' time axis).
    pub(super) frame_len: usize,
    pub(super) period_ns: i64,
    /// What the oscillation findings added to the layout.
    pub(super) osc_layout: Option<oscillation::OscillationLayout>,
    /// What the validation findings added to the layout.
    pub(super) val_layout: Option<validation::ValidationLayout>,
    /// What the audit added to the layout.
    pub(super) audit_layout: Option<audit::AuditLayout>,
    /// Open on the diagnostics tabs rather than the tags.
    pub(super) diag_focus: bool,
    /// An overview (`overview/…`) was logged: the layout gets its tab.
    pub(super) overview: bool,
}

impl RerunSink {
    /// Open `target` for application `app_id`. `started_ns` (the frame's
    /// first time, usually) becomes the recording's start time.
    ///
    /// # Errors
    /// See [`super::open_stream`]; [`crate::Error::BadOption`] for invalid
    /// options.
    pub fn open(target: &RerunTarget, app_id: &str, opts: &RerunOptions, started_ns: Option<i64>) -> Result<RerunSink> {
        opts.validate()?;
        let rec = open_stream_with(target, app_id, opts, started_ns)?;
        Ok(RerunSink::new(rec, app_id, opts, target.to_string()))
    }

    /// Wrap an already open stream (e.g. a memory sink in a test, or a
    /// stream shared with other writers).
    ///
    /// # Errors
    /// [`crate::Error::BadOption`] for invalid options.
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

    /// The summary entry of `path`, added (with `kind` and `tag`) when new.
    pub(super) fn entry(&mut self, path: &EntityPath, kind: EntityKind, tag: Option<&str>) -> &mut EntitySummary {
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

    /// Send the default layout, flush, and report what was written.
    ///
    /// # Errors
    /// [`crate::Error::Rerun`] when the file or connection fails to take the
    /// data.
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
}

/// Each result goes to the file that draws it: `frame.rs`, `periods.rs`,
/// `oscillation.rs`, `validation.rs` (also the mismatch findings) and
/// `audit.rs`.
impl Sink for RerunSink {
    fn write_frame(&mut self, frame: &TagFrame, plant: Option<&Plant>) -> Result<()> {
        self.log_frame(frame, plant)
    }

    fn write_periods(&mut self, frame: &TagFrame, periods: &[Period]) -> Result<()> {
        self.log_periods(frame, periods)
    }

    fn write_oscillation(&mut self, frame: &TagFrame, report: &OscillationReport) -> Result<()> {
        self.log_oscillation(frame, report)
    }

    fn write_validation(&mut self, frame: &TagFrame, report: &ValidationReport) -> Result<()> {
        self.log_validation(frame, report)
    }

    fn write_mismatch(&mut self, frame: &TagFrame, report: &AppMismatch) -> Result<()> {
        self.log_mismatch(frame, report)
    }

    fn write_audit(&mut self, frame: &TagFrame, report: &AuditReport) -> Result<()> {
        self.log_audit(frame, report)
    }
}
