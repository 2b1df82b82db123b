//! The MPC health audit report (ch. 7) for people: `report.html`, one
//! self-contained page a manager can read, and `report.md`, the same in
//! Markdown.
//!
//! Both open with a one-screen summary — service factor and longest on
//! stretch per application, the worst CVs, MVs stuck at limits, bad models,
//! root causes (initiating CVs of violation incidents, the worse loop of
//! alike pairs), re-identified model changes — then one section per topic,
//! each with its plot: service factor (§7.4), MV limit activation (Table
//! 7.7), CV limits and violations (Tables 7.8–7.9, Figure 7.9), model
//! quality (§7.2–7.3, Eq. 7.8), variance on vs off (Table 7.15), cause and
//! effect and the regulatory layer (§7.4.2), re-identification (§7.7).
//!
//! Like every sink it only formats: the numbers are the [`AuditReport`]'s.
//! The frame is read to draw — the status strip and the trajectories over
//! the longest on stretch, decimated to the min and max per pixel column so
//! that a 131 000-sample log still gives SVGs of a few kB.
//!
//! Files written into the directory:
//! - `report.html`: inline CSS and inline SVG; no script, font, image or
//!   network reference (a Content-Security-Policy forbids them to the browser
//!   as well). Valid HTML5, plots titled for screen readers, tables with
//!   headers.
//! - `report.md`: the same sections and tables; each plot is an image
//!   referring to the standalone SVG written in `report-plots/`.
//! - `report-plots/pNNN-<what>.svg`: every plot as a file (older `pNNN-*.svg`
//!   files there are removed so the folder matches the report).
//!
//! The output depends only on the inputs (no clock, no random order), so
//! two runs give the same bytes.
//!
//! ```no_run
//! # fn run(frame: &forensics::frame::TagFrame, plant: &forensics::plant::Plant,
//! #        report: &forensics::diag::mpc::AuditReport) -> forensics::Result<()> {
//! use forensics::sink::report::{ReportMeta, write_report};
//! let meta = ReportMeta {
//!     log: "khu-2024-05.mcap".into(),
//!     plant: "KHU hydrotreater".into(),
//!     forensics_version: env!("CARGO_PKG_VERSION").into(),
//!     command: "forensics audit khu-2024-05.mcap --plant khu.toml --report out/".into(),
//! };
//! let files = write_report(std::path::Path::new("out"), frame, plant, report, &meta)?;
//! # Ok(()) }
//! ```

mod charts;
mod doc;
mod fmt;
mod html;
mod markdown;
mod section;
mod series;
mod svg;

use std::path::{Path, PathBuf};

use crate::diag::mpc::AuditReport;
use crate::error::{Result, ResultExt};
use crate::frame::TagFrame;
use crate::plant::Plant;
use crate::sink::Sink;

/// Sub-folder of the report directory holding the standalone SVG plots.
pub const PLOT_DIR: &str = "report-plots";

/// What the report says about its own making (shown in its header and
/// notes). Nothing here is read from the clock: the same inputs give the
/// same report.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReportMeta {
    /// The log audited, as given on the command line.
    pub log: String,
    /// Plant name for the title (the plant file's `name`, or its file name).
    pub plant: String,
    /// Version of forensics that wrote the report.
    pub forensics_version: String,
    /// The command line that produced it.
    pub command: String,
}

/// Write `report.html`, `report.md` and the plots of `report` into `dir`
/// (created when missing); returns the files written, the HTML and the
/// Markdown first.
///
/// `frame` is the audited frame (the report's sample indices index it);
/// `plant` gives each MV's and CV's limits for the trajectories.
///
/// # Errors
/// I/O errors, wrapped with the path.
pub fn write_report(dir: &Path, frame: &TagFrame, plant: &Plant, report: &AuditReport, meta: &ReportMeta) -> Result<Vec<PathBuf>> {
    let doc = section::build(frame, plant, report, meta);
    std::fs::create_dir_all(dir).at_path(dir)?;
    let plots_dir = dir.join(PLOT_DIR);
    std::fs::create_dir_all(&plots_dir).at_path(&plots_dir)?;
    let mut written = Vec::new();
    let html_path = dir.join("report.html");
    std::fs::write(&html_path, html::render(&doc, &meta.forensics_version)).at_path(&html_path)?;
    written.push(html_path);
    let md_path = dir.join("report.md");
    std::fs::write(&md_path, markdown::render(&doc)).at_path(&md_path)?;
    written.push(md_path);
    let plots = doc.plots();
    let names: Vec<String> = plots.iter().map(|p| format!("{}.svg", p.id)).collect();
    // Drop plots of an earlier report that this one does not have.
    for entry in std::fs::read_dir(&plots_dir).at_path(&plots_dir)? {
        let entry = entry.at_path(&plots_dir)?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if is_plot_file(&name) && !names.contains(&name) {
            std::fs::remove_file(entry.path()).at_path(entry.path())?;
        }
    }
    for (p, name) in plots.iter().zip(&names) {
        let path = plots_dir.join(name);
        let text = format!("<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n{}\n", p.render(true));
        std::fs::write(&path, text).at_path(&path)?;
        written.push(path);
    }
    Ok(written)
}

/// The report as a [`Sink`]: [`Sink::write_audit`] writes `report.html`,
/// `report.md` and the plots into the directory ([`write_report`]); the
/// plant gives the MV and CV limits for the trajectories. The other results
/// are not in the report and are ignored. One audit per directory: a
/// second replaces the first.
///
/// ```no_run
/// # fn run(frame: &forensics::frame::TagFrame, plant: &forensics::plant::Plant,
/// #        report: &forensics::diag::mpc::AuditReport, meta: forensics::sink::report::ReportMeta) -> forensics::Result<()> {
/// use forensics::sink::Sink;
/// use forensics::sink::report::ReportSink;
/// let mut sink = ReportSink::new("out", plant, meta);
/// sink.write_audit(frame, report)?;
/// let files = sink.finish();
/// # Ok(()) }
/// ```
pub struct ReportSink<'a> {
    dir: PathBuf,
    plant: &'a Plant,
    meta: ReportMeta,
    written: Vec<PathBuf>,
}

impl<'a> ReportSink<'a> {
    /// A report into `dir` (created when missing) for `plant`.
    pub fn new(dir: impl Into<PathBuf>, plant: &'a Plant, meta: ReportMeta) -> ReportSink<'a> {
        ReportSink { dir: dir.into(), plant, meta, written: Vec::new() }
    }

    /// The files written, the HTML and the Markdown first (none before
    /// [`Sink::write_audit`]).
    pub fn finish(self) -> Vec<PathBuf> {
        self.written
    }
}

impl Sink for ReportSink<'_> {
    fn write_audit(&mut self, frame: &TagFrame, report: &AuditReport) -> Result<()> {
        self.written = write_report(&self.dir, frame, self.plant, report, &self.meta)?;
        Ok(())
    }
}

/// `pNNN-….svg`, the names this module gives its plots.
fn is_plot_file(name: &str) -> bool {
    let b = name.as_bytes();
    name.ends_with(".svg") && b.len() > 9 && b[0] == b'p' && b[1..4].iter().all(u8::is_ascii_digit) && b[4] == b'-'
}
