//! How recordings are written: [`RerunOptions`] and its documented defaults.

use crate::error::{Error, Result};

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
    /// The summary counts them as [`EntitySummary::repeats`](super::EntitySummary::repeats).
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
    pub(super) fn overview_for(&self, len: usize) -> bool {
        len > self.overview_above
    }
}
