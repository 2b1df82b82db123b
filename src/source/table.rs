//! Parquet and CSV logs, via polars.
//!
//! Two layouts, detected from the columns:
//! - **long** (the usual historian export): `timestamp`, `tag`, `value`
//!   and optionally `quality` (label or OPC code);
//! - **wide**: `timestamp` plus one numeric column per tag; a null cell is
//!   no sample of that tag at that time.
//!
//! `timestamp` is an Arrow timestamp of any unit (time zone ignored: the
//! physical value is UTC), int64 nanoseconds since the epoch, or (CSV) an
//! RFC 3339 string.

use std::collections::HashMap;
use std::path::Path;

use polars::prelude::*;

use crate::error::{Error, Result};
use crate::frame::{Quality, RawLog, SourceInfo, TagSeries, TimeInfo, rfc3339};
use crate::source::historian::{self, TimeReader};
use crate::source::{ReadOptions, TagFilter};

/// Table layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Layout {
    /// `timestamp` + one column per tag.
    Wide,
    /// `timestamp`, `tag`, `value`, `quality`.
    Long,
}

const ROW: &str = "__forensics_row";

/// Read a Parquet log; only the selected columns (wide) and the requested
/// time range are materialised.
pub fn read_parquet(path: &Path, opts: &ReadOptions) -> Result<RawLog> {
    no_panic("Parquet", || {
        check_parquet_ranges(path)?;
        let p = PlRefPath::try_from_path(path)?;
        let lf = LazyFrame::scan_parquet(p, ScanArgsParquet::default())?;
        read_lazy(lf, opts, "parquet", Rows::rows(0), false)
    })
}

thread_local! {
    static QUIET_PANICS: std::cell::Cell<bool> = const { std::cell::Cell::new(false) };
}

/// Run a polars read, turning a panic into an error. polars panics on some
/// malformed files, on this thread (its Parquet footer decoder `expect`s
/// well-formed thrift) or on its async worker threads, whose panics it
/// re-raises here (a page decoder's `assert_eq!`; both found by fuzzing,
/// `tests/it/source/fuzz_inputs.rs`). Their messages are kept off stderr (the
/// CLI prints the one error line): this thread's during the read, polars
/// workers' always (once a read has installed the hook); other panics are
/// reported as usual.
fn no_panic<T>(what: &str, f: impl FnOnce() -> Result<T>) -> Result<T> {
    static HOOK: std::sync::Once = std::sync::Once::new();
    HOOK.call_once(|| {
        let previous = std::panic::take_hook();
        std::panic::set_hook(Box::new(move |info| {
            let polars_worker = || {
                let t = std::thread::current();
                let name = t.name().unwrap_or("");
                ["async-executor", "tokio-rt-worker", "polars"].iter().any(|p| name.starts_with(p))
            };
            // A polars worker's panic is re-raised on the reading thread,
            // where `no_panic` turns it into an error; a worker can also
            // panic a moment after the read returned (found by fuzzing,
            // crash 8). Either way its text is not the user's to read.
            let quiet = QUIET_PANICS.with(std::cell::Cell::get) || polars_worker();
            if !quiet {
                previous(info);
            }
        }));
    });
    let was = QUIET_PANICS.with(|q| q.replace(true));
    let result = std::panic::catch_unwind(std::panic::AssertUnwindSafe(f));
    QUIET_PANICS.with(|q| q.set(was));
    result.unwrap_or_else(|panic| {
        let msg = panic
            .downcast_ref::<&str>()
            .map(|s| s.to_string())
            .or_else(|| panic.downcast_ref::<String>().cloned())
            .unwrap_or_else(|| "unknown panic".into());
        Err(Error::Polars(format!("corrupt {what} file: polars could not decode it ({msg})")))
    })
}

/// Refuse a Parquet footer whose thrift lists, maps or strings declare more
/// elements than there are bytes left. polars' footer decoder reserves the
/// declared count up front: 39 GB asked for by a damaged byte aborted the
/// process (found by fuzzing; `tests/it/source/fuzz_inputs.rs`). Every element
/// takes at least one byte in the compact protocol, so this never refuses a
/// well-formed footer.
fn check_parquet_footer(path: &Path) -> Result<()> {
    use std::io::{Read, Seek, SeekFrom};
    let bad = |detail: &str| Error::Polars(format!("corrupt Parquet: footer {detail}"));
    let mut f = std::fs::File::open(path)?;
    let len = f.metadata()?.len();
    if len < 12 {
        return Err(bad("missing (file shorter than 12 bytes)"));
    }
    let mut tail = [0u8; 8];
    f.seek(SeekFrom::End(-8))?;
    f.read_exact(&mut tail)?;
    let meta_len = u64::from(u32::from_le_bytes(tail[..4].try_into().expect("4 bytes")));
    if &tail[4..] != b"PAR1" || meta_len + 8 > len - 4 {
        return Err(bad(&format!("length {meta_len} does not fit a {len}-byte file")));
    }
    let mut meta = vec![0u8; meta_len as usize];
    f.seek(SeekFrom::End(-8 - meta_len as i64))?;
    f.read_exact(&mut meta)?;
    let mut pos = 0usize;
    thrift_skip(&meta, &mut pos, 12, 0).map_err(|at| bad(&format!("thrift is malformed at byte {at} of {meta_len}")))
}

/// Skip one compact-protocol thrift value of type `ty` at `buf[*pos..]`,
/// checking declared sizes against the bytes left; `Err(position)` if not.
fn thrift_skip(buf: &[u8], pos: &mut usize, ty: u8, depth: u32) -> std::result::Result<(), usize> {
    fn byte(buf: &[u8], pos: &mut usize) -> std::result::Result<u8, usize> {
        let b = *buf.get(*pos).ok_or(*pos)?;
        *pos += 1;
        Ok(b)
    }
    fn varint(buf: &[u8], pos: &mut usize) -> std::result::Result<u64, usize> {
        let mut v = 0u64;
        for shift in (0..70).step_by(7) {
            let b = byte(buf, pos)?;
            v |= u64::from(b & 0x7f) << shift.min(63);
            if b & 0x80 == 0 {
                return Ok(v);
            }
        }
        Err(*pos)
    }
    let left = |pos: usize| (buf.len() - pos) as u64;
    if depth > 64 {
        return Err(*pos);
    }
    match ty {
        1 | 2 => {}
        3 => {
            byte(buf, pos)?;
        }
        4..=6 => {
            varint(buf, pos)?;
        }
        7 => {
            if left(*pos) < 8 {
                return Err(*pos);
            }
            *pos += 8;
        }
        8 => {
            let n = varint(buf, pos)?;
            if n > left(*pos) {
                return Err(*pos);
            }
            *pos += n as usize;
        }
        9 | 10 => {
            let h = byte(buf, pos)?;
            let n = if h >> 4 == 15 { varint(buf, pos)? } else { u64::from(h >> 4) };
            if n > left(*pos) {
                return Err(*pos);
            }
            let elem = h & 0x0f;
            for _ in 0..n {
                if matches!(elem, 1 | 2) {
                    byte(buf, pos)?; // a bool element is one byte in a list
                } else {
                    thrift_skip(buf, pos, elem, depth + 1)?;
                }
            }
        }
        11 => {
            let n = varint(buf, pos)?;
            if n > left(*pos) {
                return Err(*pos);
            }
            if n > 0 {
                let kv = byte(buf, pos)?;
                for _ in 0..n {
                    thrift_skip(buf, pos, kv >> 4, depth + 1)?;
                    thrift_skip(buf, pos, kv & 0x0f, depth + 1)?;
                }
            }
        }
        12 => loop {
            let h = byte(buf, pos)?;
            if h == 0 {
                break;
            }
            if h >> 4 == 0 {
                varint(buf, pos)?; // long-form field id
            }
            thrift_skip(buf, pos, h & 0x0f, depth + 1)?;
        },
        _ => return Err(*pos),
    }
    Ok(())
}

/// Refuse a Parquet footer whose row groups or column chunks point past the
/// end of the file. polars' scan trusts these ranges: it slices the mapped
/// file with `get_unchecked`, undefined behaviour that aborts the process
/// where UB checks are on (found by fuzzing; `tests/it/source/fuzz_inputs.rs`).
fn check_parquet_ranges(path: &Path) -> Result<()> {
    check_parquet_footer(path)?;
    let len = std::fs::metadata(path)?.len();
    let mut reader = ParquetReader::new(std::fs::File::open(path)?);
    let md = reader.get_metadata()?;
    for (i, rg) in md.row_groups.iter().enumerate() {
        let ranges = std::iter::once(rg.full_byte_range()).chain(rg.parquet_columns().iter().map(|c| c.byte_range()));
        for r in ranges {
            if r.start > r.end || r.end > len {
                return Err(Error::Polars(format!(
                    "corrupt Parquet: row group {i} points at bytes {}..{} of a {len}-byte file",
                    r.start, r.end
                )));
            }
        }
    }
    Ok(())
}

/// Read a CSV log. Under `no_panic` like Parquet: no CSV input has made
/// polars panic in fuzzing so far, but its CSV reader shares the decoders
/// that did for Parquet, and a panic must never reach the user.
///
/// The delimiter and decimal comma are detected from the first lines
/// unless given ([`historian::sniff_csv`]). A value column polars cannot
/// read as numbers (a status text after its inference window) is read
/// again as text, where status texts become bad samples.
pub fn read_csv(path: &Path, opts: &ReadOptions) -> Result<RawLog> {
    no_panic("CSV", || read_csv_inner(path, opts))
}

fn read_csv_inner(path: &Path, opts: &ReadOptions) -> Result<RawLog> {
    let head = csv_head(path)?;
    let (delim, comma) = historian::sniff_csv(&head);
    let delim = opts.delimiter.unwrap_or(delim);
    let comma = opts.decimal_comma.unwrap_or(comma && delim != b',');
    if comma && delim == b',' {
        return Err(Error::BadTable {
            detail: "decimal commas in a file whose delimiter is ','".into(),
            hint: "pass --delimiter ';' (or the file's delimiter) with --decimal comma".into(),
        });
    }
    let names = historian::split_fields(&head, delim as char);
    // Value columns whose first lines are all numbers are read as floats
    // straight away: inferring the types of 10 000 rows of every column
    // costs a third of polars' read of a wide table.
    let floats = float_columns(&names, &head, delim, comma, opts.time_column.as_deref());
    let read = |how: CsvTypes| {
        let o = CsvReadOptions::default().with_has_header(true);
        let o = match how {
            CsvTypes::Floats => {
                let schema: Schema = floats.iter().map(|&i| Field::new(names[i].as_str().into(), DataType::Float64)).collect();
                o.with_infer_schema_length(Some(100)).with_schema_overwrite(Some(Arc::new(schema)))
            }
            CsvTypes::Inferred => o.with_infer_schema_length(Some(10_000)),
            CsvTypes::Text => o.with_infer_schema_length(Some(0)),
        };
        o.map_parse_options(|p| p.with_separator(delim).with_decimal_comma(comma))
            .try_into_reader_with_file_path(Some(path.to_path_buf()))?
            .finish()
    };
    // A status text further down refuses the floats: then inferred types
    // (the status columns text), then everything as text.
    let first = if floats.is_empty() { read(CsvTypes::Inferred) } else { read(CsvTypes::Floats).or_else(|_| read(CsvTypes::Inferred)) };
    let mut df = match first {
        Ok(df) => df,
        Err(first) => read(CsvTypes::Text).map_err(|_| csv_error(path, delim, comma, &first))?,
    };
    // polars keeps a quoted header's doubled quotes (`"a""b"` → `a""b`):
    // take the names from our own RFC 4180 parse of the header line.
    if names.len() == df.width() && names.iter().zip(df.get_column_names()).any(|(a, b)| a.as_str() != b.as_str()) {
        df.set_column_names(&names.iter().map(String::as_str).collect::<Vec<_>>())?;
    }
    // polars reads `NaN` and `inf` in a float column as numbers; in an
    // export they are not samples, and are refused as any unknown text is
    // (docs/historian.md, Values).
    for c in df.columns() {
        if let Ok(ca) = c.f64()
            && let Some(i) = ca.iter().position(|v| v.is_some_and(|x| !x.is_finite()))
        {
            return Err(Error::BadCell {
                tag: historian::split_unit(c.name()).0,
                at: format!("line {}", i + 2),
                value: ca.get(i).map_or_else(String::new, |x| x.to_string()),
            });
        }
    }
    read_lazy(df.lazy(), opts, "csv", Rows::lines(2), comma)
}

/// The first MiB of a CSV file as text, without a byte-order mark.
fn csv_head(path: &Path) -> Result<String> {
    use std::io::Read;
    let mut buf = Vec::new();
    std::fs::File::open(path)?.take(1 << 20).read_to_end(&mut buf)?;
    let text = String::from_utf8_lossy(&buf);
    Ok(text.strip_prefix('\u{feff}').unwrap_or(&text).to_string())
}

/// One line instead of polars' message: the first line whose field count
/// differs from the header's (the usual cause: a wrong delimiter), else
/// polars' own words.
fn csv_error(path: &Path, delim: u8, comma: bool, e: &PolarsError) -> Error {
    let shown = if delim == b'\t' { "\\t".to_string() } else { (delim as char).to_string() };
    let mut r = csv::ReaderBuilder::new().delimiter(delim).has_headers(false).flexible(true).from_path(path).ok();
    let mut width = None;
    let mut found = None;
    for rec in r.iter_mut().flat_map(|r| r.records()) {
        let Ok(rec) = rec else { break };
        let line = rec.position().map_or(0, |p| p.line());
        match width {
            None => width = Some(rec.len()),
            Some(w) if rec.len() != w && !(rec.len() == 1 && rec.get(0) == Some("")) => {
                found = Some((line, rec.len(), w));
                break;
            }
            _ => {}
        }
    }
    match found {
        Some((line, n, w)) => Error::BadTable {
            detail: format!("line {line} has {n} fields where the header has {w} (delimiter '{shown}')"),
            hint: "pass --delimiter with the file's delimiter (',', ';', '\\t', '|'), or repair that line".into(),
        },
        None => Error::BadTable {
            detail: format!(
                "not readable as CSV with delimiter '{shown}' and decimal {} ({})",
                if comma { "comma" } else { "point" },
                e.to_string().split(['\n', ';']).next().unwrap_or("").trim()
            ),
            hint: "pass --delimiter and --decimal for the file's separators".into(),
        },
    }
}

/// How the CSV reader is told the column types.
#[derive(Clone, Copy)]
enum CsvTypes {
    /// The value columns are floats, the others inferred.
    Floats,
    /// All inferred from the first 10 000 rows.
    Inferred,
    /// All text (parsed by us, cell by cell).
    Text,
}

/// The value columns (a long table's `value`, a wide table's every column
/// but the time) when every one of their cells in the head's complete
/// lines is a number or empty; none when a header is quoted (polars names
/// such columns its own way) or a line does not split as the header does.
fn float_columns(names: &[String], head: &str, delim: u8, comma: bool, time_column: Option<&str>) -> Vec<usize> {
    let Ok(ti) = historian::find_time_column(names, time_column) else { return Vec::new() };
    if head.lines().next().is_none_or(|h| h.contains('"')) {
        return Vec::new();
    }
    let cols: Vec<usize> = match long_columns(names) {
        Some((t, v, _)) if t != ti && v != ti => vec![v],
        _ => (0..names.len()).filter(|&i| i != ti).collect(),
    };
    // The head's last line may be cut short.
    let complete = head.rfind('\n').map_or("", |end| &head[..end]);
    for line in complete.lines().skip(1).filter(|l| !l.trim().is_empty()).take(1000) {
        let cells = historian::split_fields(line, delim as char);
        if cells.len() != names.len() || cols.iter().any(|&i| historian::cell(&cells[i], comma).is_err()) {
            return Vec::new();
        }
    }
    cols
}

/// The long layout's columns among the headers (case-insensitive): the
/// tag, the value and, if present, the quality.
fn long_columns(names: &[String]) -> Option<(usize, usize, Option<usize>)> {
    let find = |keys: &[&str]| names.iter().position(|n| keys.iter().any(|k| n.trim().eq_ignore_ascii_case(k)));
    let tag = find(&["tag", "tagname", "tag name", "name"])?;
    let value = find(&["value"])?;
    Some((tag, value, find(&["quality", "status"])))
}

/// Read a table (Parquet, CSV) whose rows `rows` counts for messages;
/// `comma`: text numbers have decimal commas.
/// A table already in memory (a workbook's sheet): the CSV path's reader,
/// with row numbers counted from `first_row`.
pub(crate) fn read_frame(df: DataFrame, opts: &ReadOptions, format: &str, first_row: usize) -> Result<RawLog> {
    no_panic(format, || read_lazy(df.lazy(), opts, format, Rows::rows(first_row), false))
}

fn read_lazy(mut lf: LazyFrame, opts: &ReadOptions, format: &str, rows: Rows, comma: bool) -> Result<RawLog> {
    let schema = lf.collect_schema()?;
    let names: Vec<String> = schema.iter_names().map(|n| n.to_string()).collect();
    let ti = historian::find_time_column(&names, opts.time_column.as_deref())?;
    let tcol = names[ti].clone();
    let tdtype = schema.get(&tcol).cloned().unwrap();
    let long = long_columns(&names).filter(|&(t, v, _)| t != ti && v != ti);
    let layout = if long.is_some() { Layout::Long } else { Layout::Wide };
    let filter = TagFilter::new(&opts.tags)?;
    let mut reader = TimeReader::new(&tcol, opts.time_format.as_deref(), opts.timezone)?;
    // Time range pushed into the scan (row groups outside it are skipped),
    // in the column's own unit. Only then are file row numbers (for
    // messages) not the row indices: a row index column costs a u32 and a
    // usize per row of a long table.
    let bound = time_bound_expr(&lf, &tcol, &tdtype, opts, &mut reader)?;
    let row = if bound.is_some() { vec![col(ROW)] } else { Vec::new() };
    if let Some(bound) = bound {
        lf = lf.with_row_index(ROW, None).filter(bound);
    }
    let all_tags: Vec<String>;
    let series = match long {
        None => {
            // Headers `TAG [unit]` name the tag TAG.
            let split: Vec<(String, Option<String>)> = names.iter().map(|n| historian::split_unit(n)).collect();
            let mut columns: Vec<(&String, &String, &Option<String>)> = Vec::new();
            for (i, (n, (tag, unit))) in names.iter().zip(&split).enumerate() {
                if i == ti {
                    continue;
                }
                if let Some((other, _, _)) = columns.iter().find(|(_, t, _)| *t == tag) {
                    return Err(Error::BadTable {
                        detail: format!("columns '{other}' and '{n}' both name the tag '{tag}'"),
                        hint: "rename one of the columns in the export".into(),
                    });
                }
                columns.push((n, tag, unit));
            }
            all_tags = columns.iter().map(|(_, t, _)| (*t).clone()).collect();
            let selected: Vec<_> = columns.into_iter().filter(|(_, t, _)| filter.matches(t)).collect();
            let mut cols = row.clone();
            cols.push(col(tcol.as_str()));
            cols.extend(selected.iter().map(|(n, _, _)| col(n.as_str())));
            let mut df = lf.select(cols).collect()?;
            let rows = rows.kept(&df)?;
            let t = timestamps(df.column(&tcol)?, &rows, &mut reader, None)?;
            let keep: Vec<bool> = t.iter().map(|&x| in_range(opts, x)).collect();
            let every = keep.iter().all(|&k| k);
            let t: Vec<i64> = t.into_iter().zip(&keep).filter(|(_, k)| **k).map(|(x, _)| x).collect();
            // Each column leaves the table before it is converted and is
            // dropped once it is, so the table and the log are not both
            // held whole; columns are converted in parallel.
            let columns: Vec<(Column, &String, &Option<String>)> =
                selected.into_iter().map(|(name, tag, unit)| Ok((df.drop_in_place(name)?, tag, unit))).collect::<Result<_>>()?;
            drop(df);
            let built: Vec<Result<TagSeries>> = {
                use rayon::prelude::*;
                columns
                    .into_par_iter()
                    .map(|(column, tag, unit)| {
                        let (mut values, mut status) = numeric(&column, tag, &rows, comma)?;
                        drop(column);
                        if !every {
                            let mut k = keep.iter();
                            values.retain(|_| *k.next().expect("one keep flag per row"));
                            let mut k = keep.iter();
                            status.retain(|_| *k.next().expect("one keep flag per row"));
                        }
                        // A null cell means "this tag has no sample at this row's
                        // time" (rows are the union of all tags' times), not a sample.
                        let mut s = TagSeries::new(tag.as_str());
                        s.unit.clone_from(unit);
                        if status.is_empty() && values.iter().all(|v| !v.is_nan()) {
                            s.t_ns = t.clone();
                            s.value = values;
                            s.quality = vec![Quality::Good; t.len()];
                        } else {
                            let n = values.iter().filter(|v| !v.is_nan()).count();
                            s.t_ns.reserve_exact(n);
                            s.value.reserve_exact(n);
                            s.quality.reserve_exact(n);
                            for (i, (&tv, v)) in t.iter().zip(values).enumerate() {
                                match status.get(i).copied().flatten() {
                                    Some(st) => s.push_status(tv, st),
                                    None if !v.is_nan() => s.push(tv, v, Quality::Good),
                                    None => {}
                                }
                            }
                        }
                        Ok(s)
                    })
                    .collect()
            };
            // The first error in column order, whatever the threads did.
            let out: Vec<TagSeries> = built.into_iter().collect::<Result<_>>()?;
            out
        }
        Some((tag_i, value_i, quality_i)) => {
            let (tag_c, value_c) = (names[tag_i].as_str(), names[value_i].as_str());
            let mut cols = row.clone();
            cols.extend([col(tcol.as_str()), col(tag_c).cast(DataType::String), col(value_c)]);
            if let Some(q) = quality_i {
                cols.push(col(names[q].as_str()));
            }
            let df = lf.select(cols).collect()?;
            let rows = rows.kept(&df)?;
            let tags = df.column(tag_c)?.str()?.clone();
            // Nanosecond times and float values without nulls are read in
            // place, chunk by chunk: a long table is tens of millions of rows.
            let (t_owned, v_owned, status);
            let t = match ns_parts(df.column(&tcol)?) {
                Some(t) => {
                    reader.arrow();
                    t
                }
                None => {
                    t_owned = timestamps(df.column(&tcol)?, &rows, &mut reader, Some(&tags))?;
                    Parts::one(&t_owned)
                }
            };
            let values = match f64_parts(df.column(value_c)?) {
                Some(v) => {
                    status = Vec::new();
                    v
                }
                None => {
                    (v_owned, status) = numeric(df.column(value_c)?, "value", &rows, comma)?;
                    Parts::one(&v_owned)
                }
            };
            let quality = match quality_i {
                Some(q) => qualities(df.column(names[q].as_str())?)?,
                None => vec![Quality::Good; t.len()],
            };
            // Rows come in runs of one tag (historian exports are sorted by
            // tag or by time): the tag's slot is looked up once per run, not
            // once per row with a String made for it, and each run is copied
            // into its tag's series whole.
            let mut slots: HashMap<&str, Option<usize>> = HashMap::new();
            let mut selected: Vec<&str> = Vec::new();
            let mut runs: Vec<Vec<(usize, usize)>> = Vec::new();
            if let Some(i) = (tags.null_count() > 0).then(|| tags.iter().position(|t| t.is_none())).flatten() {
                return Err(Error::BadTable {
                    detail: format!("{}: tag is null", rows.at(i)),
                    hint: "every row of a long table needs a tag name".into(),
                });
            }
            for (span, tag) in text_runs(&tags) {
                let slot = *slots.entry(tag).or_insert_with(|| {
                    filter.matches(tag).then(|| {
                        selected.push(tag);
                        runs.push(Vec::new());
                        selected.len() - 1
                    })
                });
                if let Some(j) = slot {
                    runs[j].push((span.start, span.end));
                }
            }
            // Rows outside a time range that the scan could not push down,
            // and status texts, go sample by sample; otherwise runs are
            // copied whole, one tag per thread.
            let by_sample = opts.from_ns.is_some() || opts.to_ns.is_some() || !status.is_empty();
            let mut by_tag: Vec<TagSeries> = {
                use rayon::prelude::*;
                selected
                    .par_iter()
                    .zip(runs.par_iter())
                    .map(|(&tag, runs)| {
                        let mut s = TagSeries::new(tag);
                        let n: usize = runs.iter().map(|(a, b)| b - a).sum();
                        s.t_ns.reserve_exact(n);
                        s.value.reserve_exact(n);
                        s.quality.reserve_exact(n);
                        for &(a, b) in runs {
                            if !by_sample {
                                t.extend(a, b, &mut s.t_ns);
                                values.extend(a, b, &mut s.value);
                                s.quality.extend_from_slice(&quality[a..b]);
                                continue;
                            }
                            for i in (a..b).filter(|&i| in_range(opts, t.get(i))) {
                                match status.get(i).copied().flatten() {
                                    Some(st) => s.push_status(t.get(i), st),
                                    None => s.push(t.get(i), values.get(i), quality[i]),
                                }
                            }
                        }
                        s
                    })
                    .collect()
            };
            all_tags = slots.keys().map(|k| k.to_string()).collect::<std::collections::BTreeSet<_>>().into_iter().collect();
            // A selected tag whose rows all lie outside the time range has no series.
            by_tag.retain(|s| !s.is_empty());
            by_tag.sort_by(|a, b| a.tag.cmp(&b.tag));
            by_tag
        }
    };
    let time = reader.finish();
    let mut log = RawLog {
        series,
        source: SourceInfo {
            format: format.into(),
            layout: if layout == Layout::Wide { "wide" } else { "long" }.into(),
            notes: time_notes(&time),
            time: Some(time),
            ..Default::default()
        },
    };
    {
        // One tag per thread; the first error in tag order.
        use rayon::prelude::*;
        let checked: Vec<Result<()>> = log.series.par_iter_mut().map(|s| s.check_order(opts.sort)).collect();
        checked.into_iter().collect::<Result<()>>()?;
    }
    filter.check(&log, &all_tags)?;
    log.normalise();
    Ok(log)
}

/// What the user should know about how the times were read.
fn time_notes(t: &TimeInfo) -> Vec<String> {
    let mut out = Vec::new();
    if t.naive && t.timezone.is_none() {
        out.push(format!(
            "times in '{}' have no UTC offset and were read as UTC; pass --timezone ZONE (e.g. Europe/Berlin) if they are plant local time",
            t.column
        ));
    }
    for s in &t.dst {
        let back = s.from_offset > s.to_offset;
        let mut line = format!("clocks go {} at {} ({} → {})", if back { "back" } else { "forward" }, s.at, s.from_offset, s.to_offset);
        if s.repeated > 0 {
            line.push_str(&format!(": {} samples of the repeated hour placed by file order", s.repeated));
        }
        if s.nonexistent > 0 {
            line.push_str(&format!(": {} samples at wall times that do not exist, read with offset {}", s.nonexistent, s.from_offset));
        }
        out.push(line);
    }
    out
}

/// The time range again, for timestamps the scan could not filter (text).
fn in_range(opts: &ReadOptions, t: i64) -> bool {
    opts.from_ns.is_none_or(|f| t >= f) && opts.to_ns.is_none_or(|e| t < e)
}

fn unit_ns(tu: TimeUnit) -> i64 {
    match tu {
        TimeUnit::Nanoseconds => 1,
        TimeUnit::Microseconds => 1_000,
        TimeUnit::Milliseconds => 1_000_000,
    }
}

/// The time range as a filter on the column, in its own unit: Arrow
/// timestamps, and integers once their unit is known from the first value.
fn time_bound_expr(lf: &LazyFrame, tcol: &str, dtype: &DataType, opts: &ReadOptions, reader: &mut TimeReader) -> Result<Option<Expr>> {
    if opts.from_ns.is_none() && opts.to_ns.is_none() {
        return Ok(None);
    }
    let f = match dtype {
        DataType::Datetime(tu, _) => unit_ns(*tu),
        DataType::Int64 => {
            let first = lf.clone().select([col(tcol)]).drop_nulls(None).first().collect()?;
            let Some(v) = first.column(tcol)?.i64()?.get(0) else { return Ok(None) };
            reader.detect_number(v as f64, true)?;
            match reader.unix_unit() {
                Some(f) => f,
                None => return Ok(None),
            }
        }
        _ => return Ok(None),
    };
    let to_unit = |ns: i64| lit(ns.div_euclid(f) + i64::from(ns.rem_euclid(f) != 0));
    let c = || col(tcol).cast(DataType::Int64);
    let from = opts.from_ns.map(|v| c().gt_eq(to_unit(v)));
    let to = opts.to_ns.map(|v| c().lt(to_unit(v)));
    Ok(match (from, to) {
        (Some(a), Some(b)) => Some(a.and(b)),
        (a, b) => a.or(b),
    })
}

/// File positions of the rows read, for messages: `line 302` of a CSV
/// file (header on line 1), `row 14` of a Parquet file.
struct Rows {
    /// A time range was pushed into the scan: the file rows of those kept.
    kept: Option<Vec<usize>>,
    /// The position of row 0.
    first: usize,
    word: &'static str,
}

impl Rows {
    /// CSV: line numbers, row 0 on line `first`.
    fn lines(first: usize) -> Rows {
        Rows { kept: None, first, word: "line" }
    }

    /// Parquet: row numbers, row 0 being `first`.
    fn rows(first: usize) -> Rows {
        Rows { kept: None, first, word: "row" }
    }

    fn at(&self, i: usize) -> String {
        let r = self.kept.as_ref().map_or(i, |k| k[i]);
        format!("{} {}", self.word, r + self.first)
    }

    /// The rows kept by a pushed-down time range, from the row index column.
    fn kept(self, df: &DataFrame) -> Result<Rows> {
        if df.column(ROW).is_err() {
            return Ok(self);
        }
        let c = df.column(ROW)?.cast(&DataType::UInt64)?;
        Ok(Rows { kept: Some(c.u64()?.into_no_null_iter().map(|r| r as usize).collect()), ..self })
    }
}

/// Timestamps of a column as ns since the epoch, read by `r` (formats, time
/// zone); `groups` (a long table's tags) restart the daylight-saving
/// ordering per tag.
fn timestamps(c: &Column, rows: &Rows, r: &mut TimeReader, groups: Option<&StringChunked>) -> Result<Vec<i64>> {
    let null = |i: usize| Error::BadTable {
        detail: format!("{}: timestamp is null", rows.at(i)),
        hint: "every sample needs a time; drop such rows from the export".into(),
    };
    let group = |r: &mut TimeReader, i: usize| {
        if let Some(g) = groups.and_then(|g| g.get(i)) {
            r.group(g);
        }
    };
    let s = c.as_materialized_series();
    match s.dtype() {
        DataType::Datetime(tu, _) => {
            r.arrow();
            let f = unit_ns(*tu);
            let overflow = |i: usize, v: i64| Error::BadTable {
                detail: format!("{}: timestamp {v} overflows 64-bit nanoseconds", rows.at(i)),
                hint: "times must lie between 1677 and 2262".into(),
            };
            let ca = s.datetime()?.physical();
            if ca.null_count() > 0 {
                return Err(null(ca.iter().position(|v| v.is_none()).unwrap_or(0)));
            }
            let mut out = Vec::with_capacity(s.len());
            for a in ca.downcast_iter() {
                if f == 1 {
                    out.extend_from_slice(a.values());
                } else {
                    for &v in a.values().iter() {
                        let i = out.len();
                        out.push(v.checked_mul(f).ok_or_else(|| overflow(i, v))?);
                    }
                }
            }
            Ok(out)
        }
        DataType::Int64 | DataType::Int32 | DataType::UInt32 | DataType::UInt64 => {
            let s = s.cast(&DataType::Int64)?;
            let ca = s.i64()?;
            if let Some(v) = ca.iter().flatten().next() {
                r.detect_number(v as f64, true)?;
            }
            ca.iter()
                .enumerate()
                .map(|(i, v)| {
                    group(r, i);
                    r.integer(v.ok_or_else(|| null(i))?, &|| rows.at(i))
                })
                .collect()
        }
        DataType::Float64 | DataType::Float32 => {
            let s = s.cast(&DataType::Float64)?;
            s.f64()?
                .iter()
                .enumerate()
                .map(|(i, v)| {
                    group(r, i);
                    r.number(v.ok_or_else(|| null(i))?, &|| rows.at(i))
                })
                .collect()
        }
        DataType::String => {
            let ca = s.str()?;
            r.detect_text(ca.iter().flatten())?;
            if r.offset_times()
                && ca.null_count() == 0
                && let Some(t) = parallel_offset_times(ca, r)
            {
                r.saw_offsets();
                return Ok(t);
            }
            ca.iter()
                .enumerate()
                .map(|(i, v)| {
                    group(r, i);
                    r.text(v.ok_or_else(|| null(i))?, || rows.at(i))
                })
                .collect()
        }
        other => Err(Error::BadTable {
            detail: format!("time column '{}' has type {other}", c.name()),
            hint: "use an Arrow timestamp, numbers (Unix time, Excel days) or text times; see docs/historian.md".into(),
        }),
    }
}

/// Runs of equal text in a column without nulls: (rows, text), in row
/// order. Equal views (the same inline text, or the same bytes of a
/// dictionary page) are compared as 16 bytes, not as text.
fn text_runs(ca: &StringChunked) -> Vec<(std::ops::Range<usize>, &str)> {
    let mut starts: Vec<(usize, &str)> = Vec::new();
    let mut at = 0;
    for arr in ca.downcast_iter() {
        let views = arr.views();
        for i in 0..views.len() {
            if i > 0 && views[i] == views[i - 1] {
                continue;
            }
            let text = arr.value(i);
            if starts.last().is_none_or(|&(_, last)| last != text) {
                starts.push((at + i, text));
            }
        }
        at += views.len();
    }
    let ends = starts.iter().skip(1).map(|r| r.0).chain(std::iter::once(at));
    starts.iter().zip(ends).map(|(&(start, text), end)| (start..end, text)).collect()
}

/// A column's values in place: its chunks' slices, in row order.
struct Parts<'a, T> {
    parts: Vec<&'a [T]>,
    /// Row after the last of each part.
    ends: Vec<usize>,
}

impl<'a, T: Copy> Parts<'a, T> {
    fn new(parts: Vec<&'a [T]>) -> Self {
        let ends = parts
            .iter()
            .scan(0, |end, p| {
                *end += p.len();
                Some(*end)
            })
            .collect();
        Parts { parts, ends }
    }

    fn one(s: &'a [T]) -> Self {
        Parts::new(vec![s])
    }

    fn len(&self) -> usize {
        self.ends.last().copied().unwrap_or(0)
    }

    /// Row `i`.
    fn get(&self, i: usize) -> T {
        let k = self.ends.partition_point(|&e| e <= i);
        let start = if k == 0 { 0 } else { self.ends[k - 1] };
        self.parts[k][i - start]
    }

    /// Rows `a..b` appended to `out`.
    fn extend(&self, a: usize, b: usize, out: &mut Vec<T>) {
        let mut k = self.ends.partition_point(|&e| e <= a);
        let mut at = a;
        while at < b {
            let start = if k == 0 { 0 } else { self.ends[k - 1] };
            let end = self.ends[k].min(b);
            out.extend_from_slice(&self.parts[k][at - start..end - start]);
            at = end;
            k += 1;
        }
    }
}

/// A column of nanosecond timestamps without nulls, in place.
fn ns_parts(c: &Column) -> Option<Parts<'_, i64>> {
    let s = c.as_materialized_series();
    match s.dtype() {
        DataType::Datetime(TimeUnit::Nanoseconds, _) => {
            let ca = s.datetime().ok()?.physical();
            (ca.null_count() == 0).then(|| Parts::new(ca.downcast_iter().map(|a| a.values().as_slice()).collect()))
        }
        _ => None,
    }
}

/// A float column without nulls, in place.
fn f64_parts(c: &Column) -> Option<Parts<'_, f64>> {
    let s = c.as_materialized_series();
    if *s.dtype() != DataType::Float64 {
        return None;
    }
    let ca = s.f64().ok()?;
    (ca.null_count() == 0).then(|| Parts::new(ca.downcast_iter().map(|a| a.values().as_slice()).collect()))
}

/// Text times with offsets read in parallel, blocks of rows per thread
/// (each time on its own: no time zone, no order). `None` when one does not
/// read: the serial reader then names its line.
fn parallel_offset_times(ca: &StringChunked, r: &TimeReader) -> Option<Vec<i64>> {
    use rayon::prelude::*;
    const BLOCK: usize = 1 << 16;
    let arrays: Vec<_> = ca.downcast_iter().collect();
    let mut out = vec![0i64; ca.len()];
    let mut jobs = Vec::new();
    let mut rest = out.as_mut_slice();
    for (k, a) in arrays.iter().enumerate() {
        let mut i = 0;
        while i < a.len() {
            let n = BLOCK.min(a.len() - i);
            let (block, tail) = rest.split_at_mut(n);
            jobs.push((k, i, block));
            rest = tail;
            i += n;
        }
    }
    let ok = jobs.into_par_iter().all(|(k, first, block)| {
        block.iter_mut().enumerate().all(|(j, t)| match r.offset_text(arrays[k].value(first + j)) {
            Some(v) => {
                *t = v;
                true
            }
            None => false,
        })
    });
    ok.then_some(out)
}

/// A value column as f64 (null → NaN), and the status text of each cell
/// that holds one (empty when none does). Text is parsed (with a decimal
/// comma when `comma`); text that is neither a number nor a status is an
/// error naming the tag and the row.
fn numeric(c: &Column, tag: &str, rows: &Rows, comma: bool) -> Result<(Vec<f64>, Vec<Option<&'static str>>)> {
    let s = c.as_materialized_series();
    let dt = s.dtype().clone();
    if dt.is_primitive_numeric() || dt == DataType::Boolean {
        let s = s.cast(&DataType::Float64)?;
        let ca = s.f64()?;
        if ca.null_count() > 0 {
            return Ok((ca.iter().map(|v| v.unwrap_or(f64::NAN)).collect(), Vec::new()));
        }
        // Without nulls, each chunk is one copy.
        let mut out = Vec::with_capacity(s.len());
        for a in ca.downcast_iter() {
            out.extend_from_slice(a.values());
        }
        return Ok((out, Vec::new()));
    }
    if dt == DataType::Null {
        return Ok((vec![f64::NAN; s.len()], Vec::new()));
    }
    if dt == DataType::String {
        let ca = s.str()?;
        let mut values = Vec::with_capacity(ca.len());
        let mut status: Vec<Option<&'static str>> = Vec::new();
        for (i, v) in ca.iter().enumerate() {
            match v.map(|v| historian::cell(v, comma)).unwrap_or(Ok(None)) {
                Ok(v) => values.push(v.unwrap_or(f64::NAN)),
                Err(Some(st)) => {
                    status.resize(i, None);
                    status.push(Some(st));
                    values.push(f64::NAN);
                }
                Err(None) => {
                    return Err(Error::BadCell {
                        tag: tag.to_string(),
                        at: rows.at(i),
                        value: v.unwrap_or("").trim().chars().take(40).collect(),
                    });
                }
            }
        }
        if !status.is_empty() {
            status.resize(values.len(), None);
        }
        return Ok((values, status));
    }
    Err(Error::BadTable {
        detail: format!("column '{tag}' has type {dt}, not a number"),
        hint: "tag columns must be numeric (int, float or bool)".into(),
    })
}

fn qualities(c: &Column) -> Result<Vec<Quality>> {
    let s = c.as_materialized_series();
    if s.dtype().is_integer() {
        let s = s.cast(&DataType::Int64)?;
        return Ok(s.i64()?.iter().map(|q| q.map_or(Quality::Good, Quality::from_opc)).collect());
    }
    let s = s.cast(&DataType::String)?;
    let ca = s.str()?;
    if ca.null_count() > 0 {
        return Ok(ca.iter().map(|q| q.map_or(Quality::Good, Quality::from_label)).collect());
    }
    // Labels repeat (mostly `good`): parsed once per run.
    let mut out = Vec::with_capacity(ca.len());
    for (rows, label) in text_runs(ca) {
        out.resize(out.len() + rows.len(), Quality::from_label(label));
    }
    Ok(out)
}

/// Build the DataFrame for `log` in `layout`. Wide tables have no quality:
/// samples of non-good quality are written as null there (use long to keep
/// them).
fn to_frame(log: &RawLog, layout: Layout, text_time: bool) -> Result<DataFrame> {
    let time_column = |t: Vec<i64>| -> Result<Column> {
        if text_time {
            let s: Vec<String> = t.iter().map(|&x| rfc3339(x)).collect();
            Ok(Column::new("timestamp".into(), s))
        } else {
            let s = Series::new("timestamp".into(), t).cast(&DataType::Datetime(TimeUnit::Nanoseconds, Some(TimeZone::UTC)))?;
            Ok(s.into_column())
        }
    };
    match layout {
        Layout::Long => {
            let n: usize = log.series.iter().map(TagSeries::len).sum();
            let (mut t, mut tag, mut v, mut q) =
                (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
            for s in &log.series {
                for i in 0..s.len() {
                    t.push(s.t_ns[i]);
                    tag.push(s.tag.as_str());
                    v.push(s.value[i].is_finite().then_some(s.value[i]));
                    q.push(s.quality[i].label());
                }
            }
            let cols =
                vec![time_column(t)?, Column::new("tag".into(), tag), Column::new("value".into(), v), Column::new("quality".into(), q)];
            Ok(DataFrame::new_infer_height(cols)?)
        }
        Layout::Wide => {
            let mut times: Vec<i64> = log.series.iter().flat_map(|s| s.t_ns.iter().copied()).collect();
            times.sort_unstable();
            times.dedup();
            let mut cols = Vec::with_capacity(log.series.len() + 1);
            for s in &log.series {
                let mut v: Vec<Option<f64>> = vec![None; times.len()];
                for i in 0..s.len() {
                    let k = times.binary_search(&s.t_ns[i]).expect("time is in the union");
                    v[k] = s.is_valid(i).then_some(s.value[i]);
                }
                cols.push(Column::new(s.tag.as_str().into(), v));
            }
            cols.insert(0, time_column(times)?);
            Ok(DataFrame::new_infer_height(cols)?)
        }
    }
}

/// Write a Parquet log (zstd-compressed).
pub fn write_parquet(path: &Path, log: &RawLog, layout: Layout) -> Result<()> {
    let mut df = to_frame(log, layout, false)?;
    let f = std::fs::File::create(path)?;
    ParquetWriter::new(f).with_compression(ParquetCompression::Zstd(None)).finish(&mut df)?;
    Ok(())
}

/// Write a CSV log; timestamps as RFC 3339 UTC text with as many fractional
/// digits as needed to be exact.
pub fn write_csv(path: &Path, log: &RawLog, layout: Layout) -> Result<()> {
    let mut df = to_frame(log, layout, true)?;
    let f = std::fs::File::create(path)?;
    CsvWriter::new(f).include_header(true).finish(&mut df)?;
    Ok(())
}
