//! Sinks: where the pipeline's results are written. Sinks never compute.
//!
//! A sink receives what the pipeline produced (the aligned [`TagFrame`], the
//! operating [`Period`]s, the diagnostics' reports) and writes it somewhere.
//! It formats, places and styles; it does not derive numbers. Every sink
//! implements [`Sink`], and the commands hand their results to sinks
//! through it:
//!
//! | sink | shows | destination |
//! | --- | --- | --- |
//! | [`rerun::RerunSink`] | everything | `.rrd` file, spawned or running viewer |
//! | [`report::ReportSink`] | the audit | `report.html`, `report.md`, `report-plots/` |
//! | [`findings::FindingsSink`] | the audit, the oscillation analysis, the loop validation | `findings.parquet` (long layout) |
//!
//! The `--json` documents are not a sink: each command's document is its
//! report serialised as is (with its own schema in `schemas/`), assembled
//! by the CLI.

pub mod findings;
pub mod report;
pub mod rerun;

use crate::diag::mismatch::app::AppMismatch;
use crate::diag::mpc::AuditReport;
use crate::diag::plantwide::OscillationReport;
use crate::diag::validation::loops::ValidationReport;
use crate::error::Result;
use crate::frame::TagFrame;
use crate::plant::Plant;
use crate::segment::Period;

/// Something the pipeline's results are written to.
///
/// Calls come in pipeline order: [`Sink::write_frame`] first, then
/// [`Sink::write_periods`], then the diagnostics (a diagnostic may come in
/// batches, e.g. the validation of a few loops at a time). A sink shows what
/// it can: every method defaults to ignoring its result, so a sink
/// implements the ones it shows (the report only the audit), as ripgrep's
/// `Sink` leaves `context` and `begin` to defaults. Each sink's own
/// `finish` (inherent, since what it returns differs per sink) flushes and
/// reports what was written.
pub trait Sink {
    /// Write the aligned tags; `plant` (when given) says where each tag goes
    /// and how it is drawn.
    ///
    /// # Errors
    /// Whatever the destination reports (file, connection).
    fn write_frame(&mut self, frame: &TagFrame, plant: Option<&Plant>) -> Result<()> {
        let _ = (frame, plant);
        Ok(())
    }

    /// Write operating periods; their `start`/`end` are grid indices into
    /// `frame`.
    ///
    /// # Errors
    /// Whatever the destination reports (file, connection).
    fn write_periods(&mut self, frame: &TagFrame, periods: &[Period]) -> Result<()> {
        let _ = (frame, periods);
        Ok(())
    }

    /// Write the oscillation findings of `frame` (their windows index it).
    ///
    /// # Errors
    /// Whatever the destination reports (file, connection).
    fn write_oscillation(&mut self, frame: &TagFrame, report: &OscillationReport) -> Result<()> {
        let _ = (frame, report);
        Ok(())
    }

    /// Write the loop-validation findings of `frame` (ch. 5–6; their sample
    /// indices index it).
    ///
    /// # Errors
    /// Whatever the destination reports (file, connection).
    fn write_validation(&mut self, frame: &TagFrame, report: &ValidationReport) -> Result<()> {
        let _ = (frame, report);
        Ok(())
    }

    /// Write the parity-space findings of one MPC application (ch. 4).
    ///
    /// # Errors
    /// Whatever the destination reports (file, connection).
    fn write_mismatch(&mut self, frame: &TagFrame, report: &AppMismatch) -> Result<()> {
        let _ = (frame, report);
        Ok(())
    }

    /// Write the MPC health audit of `frame` (ch. 7; its sample indices and
    /// windows index it).
    ///
    /// # Errors
    /// Whatever the destination reports (file, connection).
    fn write_audit(&mut self, frame: &TagFrame, report: &AuditReport) -> Result<()> {
        let _ = (frame, report);
        Ok(())
    }
}
