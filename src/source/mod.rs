//! Reading and writing logs: MCAP ([`mcap`]), Parquet and CSV ([`table`]),
//! format detection. Readers return a [`RawLog`]; writers take one, so
//! `convert` is value-exact (no grid alignment in between).

pub mod historian;
pub mod mcap;
pub mod table;
pub mod workbook;

use std::path::Path;

use crate::error::{Error, Result, ResultExt};
use crate::frame::RawLog;

/// A log file format (with layout, for tables).
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Format {
    /// MCAP, one JSON channel per tag (`forensics.TagSample`).
    Mcap,
    /// Parquet, one `timestamp` column and one column per tag.
    ParquetWide,
    /// Parquet, columns `timestamp`, `tag`, `value`, `quality`.
    ParquetLong,
    /// CSV, wide layout.
    CsvWide,
    /// CSV, long layout.
    CsvLong,
}

impl Format {
    /// Guess the output format from a file name: `.mcap`, `.parquet`
    /// (long, the historian-export layout, when `long` is set, else wide),
    /// `.csv`.
    pub fn from_extension(path: &Path, long: bool) -> Option<Format> {
        let ext = path.extension()?.to_str()?.to_ascii_lowercase();
        Some(match (ext.as_str(), long) {
            ("mcap", _) => Format::Mcap,
            ("parquet" | "pq", false) => Format::ParquetWide,
            ("parquet" | "pq", true) => Format::ParquetLong,
            ("csv", false) => Format::CsvWide,
            ("csv", true) => Format::CsvLong,
            _ => return None,
        })
    }
}

/// The file kinds we can read, detected from content.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FileKind {
    /// MCAP (magic `\x89MCAP0\r\n`).
    Mcap,
    /// Parquet (magic `PAR1`).
    Parquet,
    /// CSV (text with a header line).
    Csv,
    /// A spreadsheet workbook (`.xlsx`, `.xlsm`, `.xlsb`, `.xls`, `.ods`).
    Workbook,
}

/// What to read from a log.
#[derive(Debug, Clone, Default)]
#[non_exhaustive]
pub struct ReadOptions {
    /// Tag selection: exact names or globs (`LC*.pv`). Empty = all tags.
    pub tags: Vec<String>,
    /// Only samples at or after this time (ns since the epoch).
    pub from_ns: Option<i64>,
    /// Only samples before this time (ns since the epoch).
    pub to_ns: Option<i64>,
    /// Keep going past damage in an MCAP file, using every intact message.
    pub salvage: bool,
    /// Reorder samples that go backwards in time (and keep the last of
    /// exact duplicates) instead of refusing the file.
    pub sort: bool,
    /// Tables: the time column's name (case-insensitive). Default: the
    /// first of [`historian::TIME_COLUMNS`] present.
    pub time_column: Option<String>,
    /// Tables: the time column's format, a strftime format or `unix-s`,
    /// `unix-ms`, `unix-us`, `unix-ns`, `excel`. Default: detected.
    pub time_format: Option<String>,
    /// The time zone of wall-clock times without an offset. Default: UTC.
    pub timezone: Option<chrono_tz::Tz>,
    /// CSV: the field delimiter. Default: detected among `,`, `;`, tab, `|`.
    pub delimiter: Option<u8>,
    /// CSV: whether numbers are written with a decimal comma. Default:
    /// detected.
    pub decimal_comma: Option<bool>,
    /// Workbooks: the sheet to read. Default: the first.
    pub sheet: Option<String>,
}

/// Detect the kind of file from its first bytes (and, for text, its name).
pub fn detect(path: &Path) -> Result<FileKind> {
    use std::io::Read;
    let mut f = std::fs::File::open(path).at_path(path)?;
    let mut magic = [0u8; 8];
    let n = f.read(&mut magic).at_path(path)?;
    let magic = &magic[..n];
    if magic.starts_with(b"\x89MCAP") {
        return Ok(FileKind::Mcap);
    }
    if magic.starts_with(b"PAR1") {
        return Ok(FileKind::Parquet);
    }
    let ext = |e: &str| path.extension().and_then(|x| x.to_str()).is_some_and(|x| x.eq_ignore_ascii_case(e));
    // UTF-8 text (Excel writes a byte-order mark and non-ASCII units such
    // as `°C`); the first bytes may end inside a character.
    let body = magic.strip_prefix(b"\xef\xbb\xbf").unwrap_or(magic);
    let text = match std::str::from_utf8(body) {
        Ok(t) => t.chars().all(|c| !c.is_control() || c.is_ascii_whitespace()),
        Err(e) => e.error_len().is_none() && body[..e.valid_up_to()].iter().all(|b| !b.is_ascii_control() || b.is_ascii_whitespace()),
    };
    if (ext("csv") || ext("txt")) && text {
        return Ok(FileKind::Csv);
    }
    // Zip (xlsx, xlsm, xlsb, ods) or OLE (xls) containers.
    let container = magic.starts_with(b"PK\x03\x04") || magic.starts_with(b"\xd0\xcf\x11\xe0");
    if container && ["xlsx", "xlsm", "xlsb", "xls", "ods"].iter().any(|e| ext(e)) {
        return Ok(FileKind::Workbook);
    }
    Err(Error::UnknownFormat { magic: magic.to_vec() }.at_path(path))
}

/// Read a log of any supported kind.
///
/// # Errors
/// Each bad-input class gives one [`Error`] wrapped with the path.
pub fn read(path: &Path, opts: &ReadOptions) -> Result<RawLog> {
    let log = match detect(path)? {
        FileKind::Mcap => mcap::read(path, opts),
        FileKind::Parquet => table::read_parquet(path, opts),
        FileKind::Csv => table::read_csv(path, opts),
        FileKind::Workbook => workbook::read(path, opts),
    }
    .at_path(path)?;
    Ok(log)
}

/// Write a log in `format`.
pub fn write(path: &Path, log: &RawLog, format: Format) -> Result<()> {
    match format {
        Format::Mcap => mcap::write(path, log, &mcap::WriteOptions::default()),
        Format::ParquetWide => table::write_parquet(path, log, table::Layout::Wide),
        Format::ParquetLong => table::write_parquet(path, log, table::Layout::Long),
        Format::CsvWide => table::write_csv(path, log, table::Layout::Wide),
        Format::CsvLong => table::write_csv(path, log, table::Layout::Long),
    }
    .at_path(path)
}

/// A compiled tag selection.
#[derive(Debug, Clone)]
pub struct TagFilter {
    set: Option<globset::GlobSet>,
    patterns: Vec<String>,
}

impl TagFilter {
    /// Compile patterns; an empty list selects everything.
    pub fn new(patterns: &[String]) -> Result<TagFilter> {
        if patterns.is_empty() {
            return Ok(TagFilter { set: None, patterns: Vec::new() });
        }
        let mut b = globset::GlobSetBuilder::new();
        for p in patterns {
            // Tags contain '/' and '.', which are plain characters here.
            let g = globset::GlobBuilder::new(p)
                .literal_separator(false)
                .build()
                .map_err(|e| Error::BadOption { option: "tags", detail: format!("bad pattern '{p}': {e}") })?;
            b.add(g);
        }
        let set = b.build().map_err(|e| Error::BadOption { option: "tags", detail: e.to_string() })?;
        Ok(TagFilter { set: Some(set), patterns: patterns.to_vec() })
    }

    /// Whether `tag` is selected.
    pub fn matches(&self, tag: &str) -> bool {
        self.set.as_ref().is_none_or(|s| s.is_match(tag))
    }

    /// Whether this filter selects everything.
    pub fn is_all(&self) -> bool {
        self.set.is_none()
    }

    /// Patterns that are exact names (no glob metacharacters).
    pub fn exact_names(&self) -> impl Iterator<Item = &str> {
        self.patterns.iter().map(String::as_str).filter(|p| !p.contains(['*', '?', '[', '{']))
    }

    /// Check a finished read: every exact name must be present, and the
    /// selection must not be empty.
    pub fn check(&self, log: &RawLog, all_tags: &[String]) -> Result<()> {
        for name in self.exact_names() {
            if !log.series.iter().any(|s| s.tag == name) {
                if all_tags.iter().any(|t| t == name) {
                    return Err(Error::EmptySelection {
                        what: format!("tag '{name}' within the time range"),
                        hint: "the tag has samples, but none between --from and --to".into(),
                    });
                }
                return Err(Error::UnknownTag { tag: name.to_string(), near: crate::frame::near_names(name, all_tags) });
            }
        }
        if log.series.is_empty() {
            return Err(Error::EmptySelection {
                what: if self.is_all() { "the file".into() } else { format!("--tags {}", self.patterns.join(",")) },
                hint: "`forensics info LOG` lists the tags".into(),
            });
        }
        Ok(())
    }
}
