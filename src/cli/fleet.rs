//! Fleet runs: `audit`, `oscillation` and `validate` over many logs (several
//! LOG arguments or `--manifest FILE`), one job per log, in parallel within
//! a memory budget; per-log outputs under `DIR/<plant>/<log>/` and the
//! findings as hive-partitioned Parquet under `DIR/findings/` (see
//! docs/fleet.md and [`crate::sink::findings::write_hive`]).
//!
//! The rules, in one place:
//! - A run is a fleet when `--manifest` is given or more than one LOG; one
//!   LOG keeps the single-log behaviour byte for byte.
//! - Jobs start in manifest order. A job starts when fewer than `--jobs` run
//!   and the running jobs' estimated memory plus its own fits in
//!   `--memory-budget`; when nothing runs it starts whatever its estimate (a
//!   log bigger than the budget runs alone). Estimate = 64 MiB +
//!   64 B × samples, samples from the file's metadata ([`estimate_bytes`]).
//! - A failing log does not stop the others. Outputs (stdout, the errors on
//!   stderr, the JSON document) come in manifest order whatever `--jobs`.
//! - Exit code: 2 when any log was bad input, else 1 when any log hit
//!   `--fail-on`, else 0.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::sync::{Condvar, Mutex};

use anyhow::Result;
use serde::{Deserialize, Serialize};
use serde_json::value::RawValue;

use super::args::{FleetArgs, Global};
use super::output::{note, show_progress};
use crate::error::Error;

/// One log of a fleet, as listed.
#[derive(Debug, Clone)]
pub struct Entry {
    /// The log as written in the manifest or on the command line.
    pub shown: String,
    /// The log's path (relative paths resolved against the manifest's folder).
    pub log: PathBuf,
    /// Its plant file (the manifest's, else `--plant`).
    pub plant: Option<PathBuf>,
    /// Plant name for the partitions and output folders (default: the plant
    /// file's `name`, else its file stem).
    pub plant_name: Option<String>,
    /// Application label of rows that belong to no MPC application.
    pub app: Option<String>,
    /// The per-log folder name under `DIR/<plant>/`: the log's file stem,
    /// with a hash of the path when two logs of the list share a stem.
    pub stem: String,
    /// Stable identity of the log (hash of its path), in partition file names.
    pub id: String,
}

/// What one job produced.
pub struct Done {
    /// 0, or 1 when `--fail-on` was hit.
    pub code: u8,
    /// The plant name used in the partitions.
    pub plant_name: Option<String>,
    /// The single-log `--json` document.
    pub report: Box<RawValue>,
    /// The findings in the long layout of `sink::findings` (with `app`).
    pub findings: Option<polars::prelude::DataFrame>,
    /// The single-log text summary.
    pub summary: Vec<u8>,
}

/// One entry of the fleet document (`schemas/fleet.schema.json`).
#[derive(Serialize)]
struct LogEntry<'a> {
    log: &'a str,
    plant: Option<String>,
    plant_name: Option<&'a str>,
    app: Option<&'a str>,
    estimated_bytes: u64,
    exit_code: u8,
    error: Option<String>,
    output_dir: Option<String>,
    findings_rows: Option<usize>,
    findings_files: Vec<String>,
    report: Option<&'a RawValue>,
}

#[derive(Serialize)]
struct FleetDoc<'a> {
    command: &'a str,
    fleet: bool,
    exit_code: u8,
    summary: Summary,
    logs: Vec<LogEntry<'a>>,
}

#[derive(Serialize, Clone, Copy)]
struct Summary {
    logs: usize,
    ok: usize,
    fail_on: usize,
    failed: usize,
    findings_rows: usize,
}

/// The manifest as written (TOML).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestFile {
    #[serde(default)]
    log: Vec<ManifestEntry>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestEntry {
    path: String,
    plant: Option<String>,
    plant_name: Option<String>,
    app: Option<String>,
}

fn bad(option: &'static str, detail: String) -> Error {
    Error::BadOption { option, detail }
}

/// Read a manifest: TOML (`[[log]]` tables with `path`, `plant`,
/// `plant_name`, `app`) or, for a `.csv` name, CSV with a header naming
/// those columns.
fn read_manifest(path: &Path) -> Result<Vec<ManifestEntry>, Error> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Io(e).at_path(path))?;
    let is_csv = path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let entries = if is_csv {
        parse_csv(&text).map_err(|d| bad("--manifest", d).at_path(path))?
    } else {
        toml::from_str::<ManifestFile>(&text)
            .map_err(|e| {
                bad("--manifest", format!("{}; hint: see docs/fleet.md for the format", super::one_line(&e.to_string()))).at_path(path)
            })?
            .log
    };
    if entries.is_empty() {
        return Err(bad("--manifest", "lists no log; hint: add [[log]] tables with a path (docs/fleet.md)".into()).at_path(path));
    }
    Ok(entries)
}

/// Split one CSV line (RFC 4180 quoting, no line breaks inside quotes).
fn csv_fields(line: &str) -> Result<Vec<String>, String> {
    let mut out = Vec::new();
    let mut cur = String::new();
    let mut chars = line.chars().peekable();
    let mut quoted = false;
    let mut was_quoted = false;
    while let Some(c) = chars.next() {
        match (quoted, c) {
            (true, '"') if chars.peek() == Some(&'"') => {
                cur.push('"');
                chars.next();
            }
            (true, '"') => quoted = false,
            (true, c) => cur.push(c),
            (false, '"') if cur.trim().is_empty() => {
                cur.clear();
                quoted = true;
                was_quoted = true;
            }
            (false, ',') => {
                out.push(if was_quoted { std::mem::take(&mut cur) } else { std::mem::take(&mut cur).trim().to_string() });
                was_quoted = false;
            }
            (false, c) => cur.push(c),
        }
    }
    if quoted {
        return Err("unterminated quote".into());
    }
    out.push(if was_quoted { cur } else { cur.trim().to_string() });
    Ok(out)
}

fn parse_csv(text: &str) -> Result<Vec<ManifestEntry>, String> {
    let mut lines = text.lines().enumerate().filter(|(_, l)| !l.trim().is_empty() && !l.trim_start().starts_with('#'));
    let Some((_, header)) = lines.next() else { return Ok(Vec::new()) };
    let header = csv_fields(header.trim_start_matches('\u{feff}')).map_err(|e| format!("header: {e}"))?;
    let mut col = BTreeMap::new();
    for (i, h) in header.iter().enumerate() {
        let h = h.trim().to_ascii_lowercase();
        if !["path", "plant", "plant_name", "app"].contains(&h.as_str()) {
            return Err(format!("header: unknown column '{h}'; hint: the columns are path, plant, plant_name, app (docs/fleet.md)"));
        }
        col.insert(h, i);
    }
    if !col.contains_key("path") {
        return Err("header: no 'path' column; hint: the first line names the columns, e.g. path,plant,plant_name,app".into());
    }
    let mut out = Vec::new();
    for (n, line) in lines {
        let f = csv_fields(line).map_err(|e| format!("line {}: {e}", n + 1))?;
        if f.len() > header.len() {
            return Err(format!("line {}: {} fields but the header has {}", n + 1, f.len(), header.len()));
        }
        let get = |k: &str| col.get(k).and_then(|&i| f.get(i)).filter(|v| !v.is_empty()).cloned();
        let Some(path) = get("path") else { return Err(format!("line {}: empty path", n + 1)) };
        out.push(ManifestEntry { path, plant: get("plant"), plant_name: get("plant_name"), app: get("app") });
    }
    Ok(out)
}

/// FNV-1a, 64 bits: a stable short identity of a path (no new dependency).
fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// A file-system-safe folder name: letters, digits, `.`, `_`, `-` and
/// non-ASCII kept, everything else `_`; never empty, never `.`/`..`.
pub fn safe_name(s: &str) -> String {
    let mut out: String =
        s.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') || !c.is_ascii() { c } else { '_' }).collect();
    if out.is_empty() || out.chars().all(|c| c == '.') {
        out = format!("_{out}");
    }
    out
}

/// As listed: shown, path, plant, plant name, app.
type Listed = (String, PathBuf, Option<PathBuf>, Option<String>, Option<String>);

/// The entries of a fleet run: the manifest's (paths resolved against its
/// folder, `--plant` as the default plant) or the LOG arguments.
pub fn entries(f: &FleetArgs, logs: &[PathBuf], plant: Option<&Path>) -> Result<Vec<Entry>, Error> {
    let listed: Vec<Listed> = match &f.manifest {
        Some(m) => {
            let base = m.parent().map(Path::to_path_buf).unwrap_or_default();
            read_manifest(m)?
                .into_iter()
                .map(|e| {
                    let plant = e.plant.map(|p| base.join(p)).or_else(|| plant.map(Path::to_path_buf));
                    (e.path.clone(), base.join(&e.path), plant, e.plant_name, e.app)
                })
                .collect()
        }
        None => logs.iter().map(|l| (l.display().to_string(), l.clone(), plant.map(Path::to_path_buf), None, None)).collect(),
    };
    let mut seen = BTreeMap::new();
    for (i, (shown, log, ..)) in listed.iter().enumerate() {
        if let Some(j) = seen.insert(log.clone(), i) {
            let e = bad("--manifest", format!("'{shown}' is listed twice (entries {} and {}); hint: list each log once", j + 1, i + 1));
            return Err(match &f.manifest {
                Some(m) => e.at_path(m),
                None => Error::BadOption { option: "LOG", detail: format!("'{shown}' is given twice; hint: name each log once") },
            });
        }
    }
    let stem = |p: &Path| safe_name(&p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default());
    let mut stems: BTreeMap<String, usize> = BTreeMap::new();
    for (_, log, ..) in &listed {
        *stems.entry(stem(log)).or_default() += 1;
    }
    let mut out = Vec::new();
    for (shown, log, plant, plant_name, app) in listed {
        let key = std::fs::canonicalize(&log).unwrap_or_else(|_| log.clone()).display().to_string();
        let id = format!("{:016x}", fnv(&key));
        let s = stem(&log);
        let stem = if stems[&s] > 1 { format!("{s}-{}", &id[..8]) } else { s };
        out.push(Entry { shown, log, plant, plant_name, app, stem, id });
    }
    if let Some(sel) = &f.entry {
        let pick = match sel.parse::<usize>() {
            Ok(n) if (1..=out.len()).contains(&n) => Some(n - 1),
            Ok(n) => {
                return Err(bad("--entry", format!("{n} is not an entry of the manifest (1..{})", out.len())));
            }
            Err(_) => out.iter().position(|e| e.shown == *sel || e.log == Path::new(sel)),
        };
        let Some(k) = pick else {
            return Err(bad(
                "--entry",
                format!("'{sel}' is not a log of the manifest; hint: give its 1-based number or its path as written"),
            ));
        };
        let e = out.swap_remove(k);
        out = vec![e];
    }
    Ok(out)
}

/// Bytes a job on `path` is assumed to need: 64 MiB plus 64 bytes per
/// sample (the raw samples, the aligned frame and the diagnostics' copies:
/// the 13-week audit benchmark peaks at 66 B per tag-sample with its
/// recording), samples counted from metadata where the format has it:
/// Parquet rows × value columns (wide) or rows (long), MCAP the summary's
/// message count (per-sample channels) or a byte per sample for batched or
/// unsummarised files, CSV a sample per 8 bytes. An unreadable file
/// estimates as 0 (its job fails on its own).
pub fn estimate_bytes(path: &Path) -> u64 {
    const BASE: u64 = 64 << 20;
    const PER_SAMPLE: u64 = 64;
    BASE + PER_SAMPLE * samples_estimate(path).unwrap_or(0)
}

fn samples_estimate(path: &Path) -> Option<u64> {
    use crate::source::FileKind;
    let size = std::fs::metadata(path).ok()?.len();
    match crate::source::detect(path).ok()? {
        FileKind::Parquet => {
            use polars::prelude::*;
            let mut r = ParquetReader::new(std::fs::File::open(path).ok()?);
            let rows = r.num_rows().ok()? as u64;
            let schema = r.schema().ok()?;
            let names: Vec<String> = schema.iter_names().map(|n| n.to_string()).collect();
            let long = names.iter().any(|n| n == "tag") && names.iter().any(|n| n == "value");
            let values = names.iter().filter(|n| !matches!(n.as_str(), "timestamp" | "time" | "quality")).count() as u64;
            Some(if long { rows } else { rows * values.max(1) })
        }
        FileKind::Mcap => {
            let f = std::fs::File::open(path).ok()?;
            // SAFETY: read-only map of a file we only read; a concurrent
            // truncation would at worst fail the estimate.
            let map = unsafe { memmap2::Mmap::map(&f) }.ok()?;
            let summary = mcap::Summary::read(&map).ok().flatten();
            let batched = summary.as_ref().is_some_and(|s| s.schemas.values().any(|s| s.name == "forensics.TagBlock"));
            match summary.and_then(|s| s.stats) {
                Some(st) if !batched => Some(st.message_count.max(size / 64)),
                _ => Some(size),
            }
        }
        FileKind::Csv => Some(size / 8),
    }
}

/// The memory budget: `--memory-budget`, else half of `MemAvailable`
/// (Linux), else 4 GiB.
pub fn budget(f: &FleetArgs) -> Result<u64, Error> {
    match &f.memory_budget {
        Some(s) => parse_size(s),
        None => Ok(available_memory().map_or(4 << 30, |m| m / 2)),
    }
}

fn available_memory() -> Option<u64> {
    let text = std::fs::read_to_string("/proc/meminfo").ok()?;
    let line = text.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kib: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib * 1024)
}

/// `512MiB`, `8GiB`, `8G`, `1.5GB`, `1000000` (bytes). K/M/G/T are binary
/// (as `free -h`), KB/MB/GB/TB decimal.
pub fn parse_size(s: &str) -> Result<u64, Error> {
    let t = s.trim();
    let split = t.find(|c: char| !(c.is_ascii_digit() || c == '.')).unwrap_or(t.len());
    let (num, unit) = t.split_at(split);
    let unit = unit.trim().to_ascii_lowercase();
    let mult: f64 = match unit.as_str() {
        "" | "b" => 1.0,
        "k" | "kib" => 1024.0,
        "m" | "mib" => 1024.0 * 1024.0,
        "g" | "gib" => 1024.0 * 1024.0 * 1024.0,
        "t" | "tib" => 1024.0_f64.powi(4),
        "kb" => 1e3,
        "mb" => 1e6,
        "gb" => 1e9,
        "tb" => 1e12,
        _ => f64::NAN,
    };
    match num.parse::<f64>() {
        Ok(x) if mult.is_finite() && x > 0.0 && (x * mult).is_finite() => Ok((x * mult) as u64),
        _ => Err(bad("--memory-budget", format!("'{s}' is not a size; write e.g. 512MiB, 8GiB or 16G"))),
    }
}

/// `1.5 GiB`.
pub fn human_bytes(b: u64) -> String {
    let units = ["B", "KiB", "MiB", "GiB", "TiB"];
    let mut x = b as f64;
    let mut u = 0;
    while x >= 1024.0 && u + 1 < units.len() {
        x /= 1024.0;
        u += 1;
    }
    if u == 0 { format!("{b} B") } else { format!("{x:.1} {}", units[u]) }
}

/// The schedule: run `work(i)` for every `i` in `0..estimates.len()`, at
/// most `jobs` at once, starting them in order, each only when the running
/// ones' estimates plus its own fit in `budget` (or nothing runs). Returns
/// the results by index, and the largest number of jobs that ran at once.
pub fn schedule<T: Send>(estimates: &[u64], jobs: usize, budget: u64, work: impl Fn(usize) -> T + Sync) -> (Vec<T>, usize) {
    struct State {
        next: usize,
        running: usize,
        bytes: u64,
        peak: usize,
    }
    let n = estimates.len();
    let state = Mutex::new(State { next: 0, running: 0, bytes: 0, peak: 0 });
    let cv = Condvar::new();
    let results: Mutex<Vec<Option<T>>> = Mutex::new((0..n).map(|_| None).collect());
    std::thread::scope(|s| {
        for _ in 0..jobs.clamp(1, n.max(1)) {
            s.spawn(|| {
                loop {
                    let i = {
                        let mut st = state.lock().expect("scheduler lock");
                        loop {
                            if st.next >= n {
                                break None;
                            }
                            let e = estimates[st.next];
                            if st.running == 0 || st.bytes.saturating_add(e) <= budget {
                                let i = st.next;
                                st.next += 1;
                                st.running += 1;
                                st.bytes += e;
                                st.peak = st.peak.max(st.running);
                                break Some(i);
                            }
                            st = cv.wait(st).expect("scheduler lock");
                        }
                    };
                    let Some(i) = i else { return };
                    // A panicking job must not leave the others waiting.
                    let r = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| work(i)));
                    release_memory();
                    {
                        let mut st = state.lock().expect("scheduler lock");
                        st.running -= 1;
                        st.bytes -= estimates[i];
                    }
                    cv.notify_all();
                    match r {
                        Ok(v) => results.lock().expect("results lock")[i] = Some(v),
                        Err(p) => std::panic::resume_unwind(p),
                    }
                }
            });
        }
    });
    let peak = state.into_inner().expect("scheduler lock").peak;
    (results.into_inner().expect("results lock").into_iter().map(|r| r.expect("every job ran")).collect(), peak)
}

/// Give the memory a finished job freed back to the OS, so the next job's
/// estimate is measured against memory that is really free: glibc keeps
/// freed memory in per-thread arenas (a sequential fleet of four 230 MB
/// audits peaked at 358 MB without this, 326 MB with it; 221 MB with
/// `MALLOC_ARENA_MAX=1`, docs/fleet.md).
fn release_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    {
        unsafe extern "C" {
            fn malloc_trim(pad: usize) -> i32;
        }
        // SAFETY: malloc_trim only returns free pages to the OS; it is
        // thread-safe and has no preconditions.
        unsafe {
            malloc_trim(0);
        }
    }
}

/// What the command gives the fleet driver.
pub struct Fleet<'a> {
    /// `audit`, `oscillation`, `validate`.
    pub command: &'static str,
    /// The fleet options.
    pub args: &'a FleetArgs,
    /// The LOG arguments.
    pub logs: &'a [PathBuf],
    /// `--plant`.
    pub plant: Option<&'a Path>,
    /// `-o DIR`.
    pub out: Option<&'a Path>,
    /// `--json`.
    pub json: bool,
}

/// A fleet writes no single recording: `--rrd/--rerun/--connect` is refused
/// with `hint` (what to run instead).
pub fn refuse_recording(rerun: &super::args::RerunArgs, hint: &str) -> Result<(), Error> {
    match rerun.target() {
        Some(_) => Err(Error::BadOption {
            option: "--rrd/--rerun/--connect",
            detail: format!("one recording cannot hold several logs; hint: {hint}"),
        }),
        None => Ok(()),
    }
}

/// The entry's plant file, which `command` needs.
pub fn plant_path(e: &Entry) -> Result<&Path, Error> {
    e.plant.as_deref().ok_or_else(|| Error::BadOption {
        option: "--plant",
        detail: format!("{}: no plant file; hint: give the manifest entry a plant, or pass --plant", e.shown),
    })
}

/// The per-log folder of `e`: `DIR/<plant>/<log stem>/`.
pub fn log_dir(out: &Path, plant_name: Option<&str>, e: &Entry) -> PathBuf {
    out.join(plant_name.map_or_else(|| "no-plant".to_string(), safe_name)).join(&e.stem)
}

/// The plant name of a log: the manifest's, else the plant file's `name`,
/// else the plant file's stem.
pub fn plant_name(e: &Entry, plant: Option<&crate::plant::Plant>) -> Option<String> {
    e.plant_name
        .clone()
        .or_else(|| plant.and_then(|p| p.file.name.clone()))
        .or_else(|| e.plant.as_ref().and_then(|p| p.file_stem()).map(|s| s.to_string_lossy().trim_end_matches(".plant").to_string()))
}

struct Outcome {
    done: Result<Done, String>,
    rows: Option<usize>,
    files: Vec<PathBuf>,
}

/// Run a fleet: every entry through `job` (given the entry and a quiet
/// [`Global`]), the findings into the hive tree, then print everything in
/// order; returns the exit code.
pub fn run(f: &Fleet<'_>, g: &Global, job: impl Fn(&Entry, &Global) -> Result<Done> + Sync) -> Result<u8> {
    let list = entries(f.args, f.logs, f.plant)?;
    let budget = budget(f.args)?;
    let jobs = f.args.jobs.map_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()), |j| j as usize);
    let estimates: Vec<u64> = list.iter().map(|e| estimate_bytes(&e.log)).collect();
    note(
        g,
        &format!(
            "{}: {} log{}, up to {jobs} at once within {} (estimated {} in all)",
            f.command,
            list.len(),
            if list.len() == 1 { "" } else { "s" },
            human_bytes(budget),
            human_bytes(estimates.iter().sum())
        ),
    );
    for (e, &b) in list.iter().zip(&estimates) {
        if b > budget {
            note(g, &format!("warning: {}: estimated {} is over the memory budget; it runs alone", e.shown, human_bytes(b)));
        }
    }
    let pb = if show_progress(g) {
        let pb = indicatif::ProgressBar::new(list.len() as u64);
        pb.set_style(indicatif::ProgressStyle::with_template("{msg} {bar:30} {pos}/{len} logs [{elapsed}<{eta}]").expect("valid template"));
        pb.set_message(f.command);
        pb
    } else {
        indicatif::ProgressBar::hidden()
    };
    let quiet = Global { quiet: true };
    let (outcomes, peak) = schedule(&estimates, jobs, budget, |i| {
        let e = &list[i];
        let done = job(e, &quiet).map_err(|err| error_line(e, &err));
        let mut out = Outcome { done, rows: None, files: Vec::new() };
        if let (Ok(d), Some(dir)) = (&out.done, f.out)
            && let Some(df) = &d.findings
        {
            let part = crate::sink::findings::HivePart {
                command: f.command,
                log: &e.shown,
                plant: d.plant_name.as_deref(),
                default_app: e.app.as_deref(),
                file_stem: &format!("part-{}-{}-{}", f.command, e.stem, e.id),
            };
            match crate::sink::findings::write_hive(&dir.join("findings"), df, &part) {
                Ok(files) => {
                    out.rows = Some(df.height());
                    out.files = files;
                }
                Err(err) => out.done = Err(error_line(e, &anyhow::Error::from(err))),
            }
        }
        pb.inc(1);
        out
    });
    pb.finish_and_clear();
    let code_of = |o: &Outcome| match &o.done {
        Ok(d) => d.code,
        Err(_) => 2,
    };
    let exit = outcomes.iter().map(code_of).fold(0, |acc, c| if acc == 2 || c == 2 { 2 } else { acc.max(c) });
    // Errors first, in order, one line each.
    for o in &outcomes {
        if let Err(line) = &o.done {
            eprintln!("error: {line}");
        }
    }
    let summary = Summary {
        logs: outcomes.len(),
        ok: outcomes.iter().filter(|o| code_of(o) == 0).count(),
        fail_on: outcomes.iter().filter(|o| code_of(o) == 1).count(),
        failed: outcomes.iter().filter(|o| code_of(o) == 2).count(),
        findings_rows: outcomes.iter().filter_map(|o| o.rows).sum(),
    };
    let rel = |p: &Path| f.out.and_then(|d| p.strip_prefix(d).ok()).unwrap_or(p).display().to_string();
    if f.json {
        let logs = list
            .iter()
            .zip(&outcomes)
            .zip(&estimates)
            .map(|((e, o), &est)| {
                let d = o.done.as_ref().ok();
                let pn = d.and_then(|d| d.plant_name.as_deref()).or(e.plant_name.as_deref());
                LogEntry {
                    log: &e.shown,
                    plant: e.plant.as_ref().map(|p| p.display().to_string()),
                    plant_name: pn,
                    app: e.app.as_deref(),
                    estimated_bytes: est,
                    exit_code: code_of(o),
                    error: o.done.as_ref().err().cloned(),
                    output_dir: d.and(f.out).map(|dir| rel(&log_dir(dir, pn, e))),
                    findings_rows: o.rows,
                    findings_files: o.files.iter().map(|p| rel(p)).collect(),
                    report: d.map(|d| d.report.as_ref()),
                }
            })
            .collect();
        let doc = FleetDoc { command: f.command, fleet: true, exit_code: exit, summary, logs };
        super::output::print_json(&doc)?;
    } else if !g.quiet {
        let mut out = std::io::stdout().lock();
        let mut first = true;
        for o in &outcomes {
            if let Ok(d) = &o.done {
                if !first {
                    writeln!(out)?;
                }
                first = false;
                out.write_all(&d.summary)?;
            }
        }
        out.flush()?;
    }
    if let Some(dir) = f.out {
        let files: usize = outcomes.iter().map(|o| o.files.len()).sum();
        if files > 0 {
            note(
                g,
                &format!("findings: {} rows in {files} partition file(s) under {}", summary.findings_rows, dir.join("findings").display()),
            );
        }
    }
    note(
        g,
        &format!(
            "{}: {} of {} log(s) ok, {} with --fail-on findings, {} failed (at most {peak} at once)",
            f.command, summary.ok, summary.logs, summary.fail_on, summary.failed
        ),
    );
    Ok(exit)
}

/// One line naming the log (unless the message already does).
fn error_line(e: &Entry, err: &anyhow::Error) -> String {
    let msg = super::one_line(&format!("{err:#}"));
    if msg.contains(&e.shown) || msg.contains(&e.log.display().to_string()) { msg } else { format!("{}: {msg}", e.shown) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn csv_manifest() {
        let m = parse_csv("# fleet\npath, plant ,app\n\"a,b.parquet\",p.toml,\nc.mcap,,X\n").unwrap();
        assert_eq!(m.len(), 2);
        assert_eq!(m[0].path, "a,b.parquet");
        assert_eq!(m[0].plant.as_deref(), Some("p.toml"));
        assert_eq!(m[0].app, None);
        assert_eq!(m[1].app.as_deref(), Some("X"));
        assert!(parse_csv("log,plant\n").unwrap_err().contains("unknown column 'log'"));
    }

    #[test]
    fn sizes() {
        assert_eq!(parse_size("512MiB").unwrap(), 512 << 20);
        assert_eq!(parse_size("8G").unwrap(), 8 << 30);
        assert_eq!(parse_size("1.5GB").unwrap(), 1_500_000_000);
        assert!(parse_size("lots").is_err());
        assert!(parse_size("0").is_err());
    }

    #[test]
    fn schedule_keeps_order_and_budget() {
        let est = [10, 60, 50, 10, 100];
        let live = std::sync::atomic::AtomicU64::new(0);
        let (r, peak) = schedule(&est, 4, 100, |i| {
            let now = live.fetch_add(est[i], std::sync::atomic::Ordering::SeqCst) + est[i];
            assert!(now <= 100 || now == est[i], "over budget: {now}");
            std::thread::sleep(std::time::Duration::from_millis(20));
            live.fetch_sub(est[i], std::sync::atomic::Ordering::SeqCst);
            i * 2
        });
        assert_eq!(r, [0, 2, 4, 6, 8]);
        assert!((1..=4).contains(&peak));
    }

    #[test]
    fn names() {
        assert_eq!(safe_name("KHU/unit 2"), "KHU_unit_2");
        assert_eq!(safe_name(".."), "_..");
        assert_eq!(safe_name("température"), "température");
    }
}
