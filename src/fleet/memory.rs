//! Memory: what a job on one log is expected to need ([`estimate_bytes`]),
//! what the jobs may use together ([`budget`]), and giving a finished job's
//! memory back to the OS.

use std::path::Path;

use crate::error::{Error, Result};

/// Bytes a job on `path` is assumed to need: 64 MiB plus 64 bytes per
/// sample (the raw samples, the aligned frame and the diagnostics' copies:
/// the 13-week audit benchmark peaks at 66 B per tag-sample with its
/// recording), samples counted from metadata where the format has it:
/// Parquet rows × value columns (wide) or rows (long), MCAP the summary's
/// message count (per-sample channels) or a byte per sample for batched or
/// unsummarised files, CSV a sample per 8 bytes, a workbook a sample per byte. An unreadable file
/// estimates as 64 MiB (its job fails on its own).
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
        // Zip-compressed cells: about a sample per byte once unpacked.
        FileKind::Workbook => Some(size),
    }
}

/// The memory budget: `memory_budget` parsed by [`parse_size`], else half
/// of [`available_memory`], else 4 GiB.
///
/// # Errors
/// [`Error::BadOption`] (`memory_budget`) for a size [`parse_size`] refuses.
pub fn budget(memory_budget: Option<&str>) -> Result<u64> {
    match memory_budget {
        Some(s) => parse_size(s),
        None => Ok(available_memory().map_or(4 << 30, |m| m / 2)),
    }
}

/// `MemAvailable` of `/proc/meminfo` in bytes (Linux; `None` elsewhere).
pub fn available_memory() -> Option<u64> {
    mem_available(&std::fs::read_to_string("/proc/meminfo").ok()?)
}

fn mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let mut words = line.split_whitespace().skip(1);
    let kib: u64 = words.next()?.parse().ok()?;
    // The kernel writes "kB" and means KiB.
    matches!(words.next(), Some("kB") | None).then_some(kib * 1024)
}

/// `512MiB`, `8GiB`, `8G`, `1.5GB`, `1000000` (bytes). K/M/G/T are binary
/// (as `free -h`), KB/MB/GB/TB decimal.
///
/// # Errors
/// [`Error::BadOption`] (`memory_budget`) for anything else, zero included.
pub fn parse_size(s: &str) -> Result<u64> {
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
        _ => Err(Error::BadOption { option: "memory_budget", detail: format!("'{s}' is not a size; write e.g. 512MiB, 8GiB or 16G") }),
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

/// Give the memory a finished job freed back to the OS, so the next job's
/// estimate is measured against memory that is really free: glibc keeps
/// freed memory in per-thread arenas (a sequential fleet of four 230 MB
/// audits peaked at 358 MB without this, 326 MB with it; 221 MB with
/// `MALLOC_ARENA_MAX=1`, docs/fleet.md).
pub(crate) fn release_freed() {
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes() {
        assert_eq!(parse_size("512MiB").unwrap(), 512 << 20);
        assert_eq!(parse_size("8G").unwrap(), 8 << 30);
        assert_eq!(parse_size(" 16 gib ").unwrap(), 16 << 30);
        assert_eq!(parse_size("1.5GB").unwrap(), 1_500_000_000);
        assert_eq!(parse_size("1000000").unwrap(), 1_000_000);
        assert!(parse_size("lots").is_err());
        assert!(parse_size("0").is_err());
        assert!(parse_size("8 PiB").is_err());
        assert!(matches!(parse_size("-1G"), Err(Error::BadOption { option: "memory_budget", .. })));
    }

    #[test]
    fn human() {
        assert_eq!(human_bytes(512), "512 B");
        assert_eq!(human_bytes(3 << 29), "1.5 GiB");
        assert_eq!(human_bytes(177 << 20), "177.0 MiB");
    }

    #[test]
    fn meminfo() {
        let text = "MemTotal:       16318480 kB\nMemFree:         1034740 kB\nMemAvailable:    8159240 kB\nBuffers:  1 kB\n";
        assert_eq!(mem_available(text), Some(8_159_240 * 1024));
        assert_eq!(mem_available("MemTotal: 1 kB\n"), None);
        assert_eq!(mem_available("MemAvailable: lots kB\n"), None);
        assert_eq!(budget(Some("1GiB")).unwrap(), 1 << 30);
        assert!(budget(None).unwrap() > 0);
    }

    #[test]
    fn estimates_from_metadata() {
        let d = tempfile::tempdir().unwrap();
        let missing = d.path().join("none.parquet");
        assert_eq!(estimate_bytes(&missing), 64 << 20, "an unreadable file costs the base only");
        let csv = d.path().join("x.csv");
        std::fs::write(&csv, vec![b'1'; 8000]).unwrap();
        assert_eq!(estimate_bytes(&csv), (64 << 20) + 64 * 1000);
    }
}
