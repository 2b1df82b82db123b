//! The read benchmarks' logs, and peak memory of reading + aligning one.
//!
//! ```sh
//! cargo run --release --example bench_logs -- gen DIR TAGS SAMPLES [FORMATS]
//! cargo run --release --example bench_logs -- read FILE [borrowed|owned]
//! ```
//!
//! `gen` writes `DIR/{TAGS}x{SAMPLES}-{sample.mcap,block4096.mcap,wide.parquet,long.parquet}`
//! (FORMATS: comma-separated `sample,block,wide,long`, default all), the same
//! files `benches/source.rs` makes with `FORENSICS_BENCH_DIR=DIR`: 1 s
//! sampling, all good, values `sin` rounded to 10⁻³. Existing files are kept.
//!
//! `read` reads FILE with `source::read`, aligns it with `TagFrame::align`
//! (`borrowed`: raw log and frame both alive, as `info` needs) or
//! `TagFrame::align_owned` (`owned`: each tag's raw samples freed as its
//! column is made, what the analysis commands do), and prints one JSON line with the times and the
//! process's peak resident memory (`VmHWM`, including the mapped file).

use std::path::{Path, PathBuf};
use std::time::Instant;

use forensics::frame::{AlignOptions, Quality, RawLog, TagFrame, TagSeries};
use forensics::source::mcap::{DEFAULT_BLOCK_SAMPLES, Encoding, WriteOptions};
use forensics::source::{self, Format, ReadOptions};

fn log(tags: usize, n: usize) -> RawLog {
    let series = (0..tags)
        .map(|j| {
            let mut s = TagSeries::new(format!("TAG{j:04}.pv"));
            s.t_ns.reserve_exact(n);
            s.value.reserve_exact(n);
            s.quality.reserve_exact(n);
            for k in 0..n {
                let x = (k as f64 * 0.01 * (j + 1) as f64).sin() * 10.0 + j as f64;
                s.push(1_700_000_000_000_000_000 + k as i64 * 1_000_000_000, (x * 1e3).round() / 1e3, Quality::Good);
            }
            s
        })
        .collect();
    RawLog { series, ..Default::default() }
}

fn peak_rss_kib() -> u64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status.lines().find_map(|l| l.strip_prefix("VmHWM:")).and_then(|v| v.trim().trim_end_matches("kB").trim().parse().ok()).unwrap_or(0)
}

fn generate(dir: &Path, tags: usize, n: usize, formats: &str) -> Result<(), Box<dyn std::error::Error>> {
    std::fs::create_dir_all(dir)?;
    let mut raw = None;
    for f in formats.split(',') {
        let name = match f {
            "sample" => "sample.mcap".to_string(),
            "block" => format!("block{DEFAULT_BLOCK_SAMPLES}.mcap"),
            "wide" => "wide.parquet".into(),
            "long" => "long.parquet".into(),
            other => return Err(format!("unknown format '{other}' (sample, block, wide, long)").into()),
        };
        let p: PathBuf = dir.join(format!("{tags}x{n}-{name}"));
        if !p.exists() {
            let raw = raw.get_or_insert_with(|| log(tags, n));
            let tmp = p.with_extension("partial");
            match f {
                "sample" => source::write(&tmp, raw, Format::Mcap)?,
                "block" => {
                    let mut o = WriteOptions::default();
                    o.encoding = Encoding::Block;
                    source::mcap::write(&tmp, raw, &o)?;
                }
                "wide" => source::write(&tmp, raw, Format::ParquetWide)?,
                _ => source::write(&tmp, raw, Format::ParquetLong)?,
            }
            std::fs::rename(&tmp, &p)?;
        }
        println!("{} {}", p.display(), std::fs::metadata(&p)?.len());
    }
    Ok(())
}

fn read(path: &Path, owned: bool) -> Result<(), Box<dyn std::error::Error>> {
    let t0 = Instant::now();
    let log = source::read(path, &ReadOptions::default())?;
    let read_s = t0.elapsed().as_secs_f64();
    let values: usize = log.series.iter().map(TagSeries::len).sum();
    let after_read = peak_rss_kib();
    let t1 = Instant::now();
    let frame =
        if owned { TagFrame::align_owned(log, &AlignOptions::default())?.0 } else { TagFrame::align(&log, &AlignOptions::default())? };
    let align_s = t1.elapsed().as_secs_f64();
    println!(
        "{{\"file\":{:?},\"align\":\"{}\",\"values\":{values},\"grid\":[{},{}],\"read_s\":{read_s:.3},\"align_s\":{align_s:.3},\"peak_rss_after_read_kib\":{after_read},\"peak_rss_kib\":{}}}",
        path.display().to_string(),
        if owned { "owned" } else { "borrowed" },
        frame.tags.len(),
        frame.len,
        peak_rss_kib()
    );
    Ok(())
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: bench_logs gen DIR TAGS SAMPLES [sample,block,wide,long] | bench_logs read FILE [borrowed|owned]";
    match args.iter().map(String::as_str).collect::<Vec<_>>().as_slice() {
        ["gen", dir, tags, n, rest @ ..] => {
            generate(Path::new(dir), tags.parse()?, n.parse()?, rest.first().copied().unwrap_or("sample,block,wide,long"))
        }
        ["read", file, rest @ ..] => read(Path::new(file), rest.first() == Some(&"owned")),
        _ => Err(usage.into()),
    }
}
