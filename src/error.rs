//! One error type for the library. Every variant carries the *where* (file,
//! tag, sample position or log time) and the numbers, so the binary can print
//! a single line that tells the user what to fix. The binary maps any `Error`
//! to exit code 2.

use std::path::PathBuf;

/// Result alias used across the crate.
pub type Result<T, E = Error> = std::result::Result<T, E>;

/// Everything bad input (or an unusable numerical situation) can cause.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// Wraps another error with the file it came from.
    // Not a `#[source]`: the message already includes the cause, and
    // chain printers (anyhow's `{:#}`) would repeat it.
    #[error("{}: {err}", path.display())]
    WithPath {
        /// The file being read or written.
        path: PathBuf,
        /// What went wrong in it.
        err: Box<Error>,
    },
    /// Operating-system I/O failure.
    #[error(transparent)]
    Io(#[from] std::io::Error),
    /// The file is not in a format we read.
    #[error("not an MCAP, Parquet or CSV file (first bytes {magic:02x?}); hint: pass a .mcap, .parquet or .csv log")]
    UnknownFormat {
        /// The first bytes of the file.
        magic: Vec<u8>,
    },
    /// The MCAP file is damaged.
    #[error(
        "corrupt or truncated MCAP after {messages_read} messages ({detail}); hint: pass --salvage to use the {messages_read} messages read before the damage"
    )]
    CorruptMcap {
        /// Messages decoded before the damage.
        messages_read: u64,
        /// What the mcap crate reported.
        detail: String,
    },
    /// No channel of an MCAP file has a schema or encoding we decode.
    #[error(
        "no channel can be read (of {channels}); channel '{topic}': {why}; hint: forensics reads JSON channels (forensics.TagSample or any JSON object), protobuf channels with a FileDescriptorSet schema and ROS 2 channels (cdr with a ros2msg schema)"
    )]
    UnsupportedChannel {
        /// The first channel's topic.
        topic: String,
        /// Why it is not read.
        why: String,
        /// Channels in the file.
        channels: usize,
    },
    /// A message body could not be decoded.
    #[error("channel '{topic}', message at log time {log_time_ns} ns: {detail}")]
    BadMessage {
        /// The channel's topic.
        topic: String,
        /// Log time of the message.
        log_time_ns: u64,
        /// What was wrong.
        detail: String,
    },
    /// A table (Parquet/CSV) does not have the expected layout.
    #[error("{detail}; hint: {hint}")]
    BadLayout {
        /// What was found.
        detail: String,
        /// What the user can do.
        hint: &'static str,
    },
    /// A table whose layout, times or delimiters are not what the reader
    /// found or was told (the time column, its format, the delimiter).
    #[error("{detail}; hint: {hint}")]
    BadTable {
        /// What was found, with the row or line.
        detail: String,
        /// What to pass or change.
        hint: String,
    },
    /// A cell of a table holds text that is neither a number nor a
    /// historian status.
    #[error(
        "tag '{tag}', {at}: value '{value}' is neither a number nor a historian status; hint: empty the cell, or see docs/historian.md for the status texts read as bad samples"
    )]
    BadCell {
        /// The tag (column) name.
        tag: String,
        /// Where: `line 302` (CSV), `row 14` (Parquet).
        at: String,
        /// The offending text.
        value: String,
    },
    /// A value that must be numeric is not.
    #[error("tag '{tag}', row {row}: value '{value}' is not numeric")]
    NotNumeric {
        /// The tag (column) name.
        tag: String,
        /// Zero-based row in the file.
        row: usize,
        /// The offending text.
        value: String,
    },
    /// Two samples of one tag carry the same timestamp.
    #[error(
        "tag '{tag}': duplicate timestamp {time} (sample {index}); hint: de-duplicate the export, or pass --sort (orders the samples and keeps the last of exact duplicates)"
    )]
    DuplicateTimestamp {
        /// The tag.
        tag: String,
        /// RFC 3339 time.
        time: String,
        /// Position of the second sample in the tag's own order.
        index: usize,
    },
    /// A tag's timestamps go backwards in file order.
    #[error(
        "tag '{tag}': timestamp goes backwards at sample {index} ({time} after {previous}); hint: pass --sort to reorder samples by time"
    )]
    BackwardsTimestamp {
        /// The tag.
        tag: String,
        /// Position of the offending sample in the tag's own order.
        index: usize,
        /// Its time (RFC 3339).
        time: String,
        /// The time of the sample before it (RFC 3339).
        previous: String,
    },
    /// A requested tag is not in the log.
    #[error("tag '{tag}' is not in the log{}; hint: `forensics info LOG` lists the tags", suggestion(.near))]
    UnknownTag {
        /// The requested name.
        tag: String,
        /// Close names, if any.
        near: Vec<String>,
    },
    /// The selection matched nothing.
    #[error("{what} selects no data; hint: {hint}")]
    EmptySelection {
        /// What was selected ("--tags 'X*'", "time range ...").
        what: String,
        /// What the user can do.
        hint: String,
    },
    /// A bad option value.
    #[error("{option}: {detail}")]
    BadOption {
        /// The option's key in an `--options` file, dotted for nested
        /// sections (`max_fill`, `divergence.lambda`,
        /// `oscillation.categorise.alpha`); a setting no file holds is named
        /// by its parameter (`loop`, `app`, `tags`, `window`). Never a flag:
        /// the CLI names the flag when the value came from one
        /// (`cli::keys`).
        option: &'static str,
        /// What was wrong.
        detail: String,
    },
    /// The plant description is invalid.
    #[error("plant file, {key}: {detail}")]
    Plant {
        /// Dotted key of the offending entry (`loops.LC1.pv`).
        key: String,
        /// What is wrong and what to do.
        detail: String,
    },
    /// A matrix is singular or too ill-conditioned to use.
    #[error("{what} is singular (condition number {condition:.3e})")]
    Singular {
        /// Which matrix.
        what: String,
        /// Its estimated condition number.
        condition: f64,
    },
    /// A model is unstable where a stable one is required.
    #[error("model '{model}' is unstable (largest pole modulus {max_pole_modulus:.4})")]
    UnstableModel {
        /// Model name.
        model: String,
        /// Largest pole modulus.
        max_pole_modulus: f64,
    },
    /// Writing a Rerun recording failed.
    #[error("rerun: {0}")]
    Rerun(String),
    /// A polars operation failed (wrapped so the message stays one line).
    #[error("{0}")]
    Polars(String),
}

/// `" (did you mean 'A', 'B'?)"`, or `""` when nothing is near.
pub(crate) fn suggestion(near: &[String]) -> String {
    if near.is_empty() {
        String::new()
    } else {
        format!(" (did you mean {}?)", near.iter().map(|n| format!("'{n}'")).collect::<Vec<_>>().join(", "))
    }
}

impl Error {
    /// Attach the file this error concerns (idempotent: never wraps twice).
    pub fn at_path(self, path: impl Into<PathBuf>) -> Error {
        match self {
            e @ Error::WithPath { .. } => e,
            e => Error::WithPath { path: path.into(), err: Box::new(e) },
        }
    }

    /// The innermost error, without file context.
    pub fn kind(&self) -> &Error {
        match self {
            Error::WithPath { err, .. } => err.kind(),
            e => e,
        }
    }
}

/// Adds `.at_path(p)` to results.
pub trait ResultExt<T> {
    /// Attach the file this error concerns.
    fn at_path(self, path: impl Into<PathBuf>) -> Result<T>;
}

impl<T, E: Into<Error>> ResultExt<T> for std::result::Result<T, E> {
    fn at_path(self, path: impl Into<PathBuf>) -> Result<T> {
        self.map_err(|e| e.into().at_path(path))
    }
}

impl From<polars::error::PolarsError> for Error {
    fn from(e: polars::error::PolarsError) -> Self {
        // polars messages can span lines; keep ours to one.
        Error::Polars(e.to_string().lines().map(str::trim).collect::<Vec<_>>().join(" "))
    }
}
