//! What a recording holds: per entity, its kind and the rows sent
//! ([`EntitySummary`]), for the CLI to print or emit as JSON
//! ([`RecordingSummary`]).

use std::fmt;

use serde::Serialize;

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
    /// (the line drawn is the same; see [`RerunOptions::keep_repeats`](super::RerunOptions::keep_repeats)).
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
