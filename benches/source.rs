//! Reading logs: MCAP (per-sample JSON, zstd), MCAP TagBlock (batched
//! protobuf, zstd), Parquet and CSV (long and wide), against the mcap crate's bare
//! message iteration on the same bytes (our overhead on top of the crate) and
//! polars' own `scan_parquet(..).collect()` of the same Parquet files and
//! its CSV reader on the same CSV files (wide and long).
//! Size with `FORENSICS_BENCH_TAGS` × `FORENSICS_BENCH_SAMPLES` (default
//! 20 × 20 000); TagBlock lengths with `FORENSICS_BENCH_BLOCKS` (comma
//! separated, default the writer's default). `FORENSICS_BENCH_DIR` keeps the
//! files there and reuses them (`examples/bench_logs.rs gen` writes the same
//! ones, for the Python peers of `scripts/bench-read-peers.sh`). File sizes
//! go to stderr. Our MCAP reads decode chunks on the rayon pool: their names
//! say how many threads it had (`RAYON_NUM_THREADS`).

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use forensics::frame::{Quality, RawLog, TagSeries};
use forensics::source::mcap::{DEFAULT_BLOCK_SAMPLES, Encoding, WriteOptions};
use forensics::source::{self, Format, ReadOptions};

/// The binary's allocator (src/main.rs), so that the figures are the ones a
/// user gets; polars and the crate's bare iteration run under it too.
#[global_allocator]
static GLOBAL: mimalloc::MiMalloc = mimalloc::MiMalloc;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// The bench log (same as `examples/bench_logs.rs`): 1 s sampling, all
/// good, values `sin` rounded to 10⁻³.
fn log(tags: usize, n: usize) -> RawLog {
    let series = (0..tags)
        .map(|j| {
            let mut s = TagSeries::new(format!("TAG{j:04}.pv"));
            for k in 0..n {
                let x = (k as f64 * 0.01 * (j + 1) as f64).sin() * 10.0 + j as f64;
                s.push(1_700_000_000_000_000_000 + k as i64 * 1_000_000_000, (x * 1e3).round() / 1e3, Quality::Good);
            }
            s
        })
        .collect();
    RawLog { series, ..Default::default() }
}

/// Write `p` unless a previous run left it (bench directory only).
fn ensure(p: &Path, reuse: bool, raw: &mut Option<RawLog>, make: impl Fn() -> RawLog, write: impl Fn(&Path, &RawLog)) {
    if !(reuse && p.exists()) {
        let raw = raw.get_or_insert_with(make);
        let tmp = p.with_extension("partial");
        write(&tmp, raw);
        std::fs::rename(&tmp, p).unwrap();
    }
    eprintln!("size {}: {} bytes", p.file_name().unwrap().to_string_lossy(), std::fs::metadata(p).unwrap().len());
}

fn bench(c: &mut Criterion) {
    let (tags, n) = (env("FORENSICS_BENCH_TAGS", 20), env("FORENSICS_BENCH_SAMPLES", 20_000));
    let tmp = tempfile::tempdir().unwrap();
    let keep = std::env::var_os("FORENSICS_BENCH_DIR").map(PathBuf::from);
    let dir = keep.clone().unwrap_or_else(|| tmp.path().to_path_buf());
    std::fs::create_dir_all(&dir).unwrap();
    let file = |name: &str| dir.join(format!("{tags}x{n}-{name}"));
    let mut raw = None;
    let threads = rayon::current_num_threads();
    let mut g = c.benchmark_group(format!("read {tags}x{n}"));
    g.throughput(Throughput::Elements((tags * n) as u64));
    g.sample_size(10);
    let blocks: Vec<usize> = std::env::var("FORENSICS_BENCH_BLOCKS")
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![DEFAULT_BLOCK_SAMPLES]);
    let mut files = vec![
        ("mcap".to_string(), file("sample.mcap"), None),
        ("parquet-long".to_string(), file("long.parquet"), None),
        ("parquet-wide".to_string(), file("wide.parquet"), None),
        ("csv-long".to_string(), file("long.csv"), None),
        ("csv-wide".to_string(), file("wide.csv"), None),
    ];
    files.extend(blocks.iter().map(|&b| (format!("mcap-block-{b}"), file(&format!("block{b}.mcap")), Some(b))));
    for (name, p, block) in &files {
        let format = match name.as_str() {
            "parquet-long" => Format::ParquetLong,
            "parquet-wide" => Format::ParquetWide,
            "csv-long" => Format::CsvLong,
            "csv-wide" => Format::CsvWide,
            _ => Format::Mcap,
        };
        ensure(
            p,
            keep.is_some(),
            &mut raw,
            || log(tags, n),
            |p, raw| match block {
                None => source::write(p, raw, format).unwrap(),
                Some(b) => {
                    let mut o = WriteOptions::default();
                    o.encoding = Encoding::Block;
                    o.block_samples = *b;
                    source::mcap::write(p, raw, &o).unwrap();
                }
            },
        );
        let label = if format == Format::Mcap { format!("{name} ({threads} threads)") } else { name.clone() };
        g.bench_function(label, |b| b.iter(|| black_box(source::read(p, &ReadOptions::default()).unwrap())));
    }
    drop(raw);
    let bare = |g: &mut criterion::BenchmarkGroup<'_, _>, name: &str, bytes: Vec<u8>| {
        g.bench_function(name, |b| {
            b.iter(|| {
                let mut count = 0usize;
                for m in mcap::MessageStream::new(&bytes).unwrap() {
                    count += black_box(m.unwrap().data.len());
                }
                count
            })
        });
    };
    bare(&mut g, "mcap crate, bare iteration", std::fs::read(file("sample.mcap")).unwrap());
    if let Some(&block) = blocks.first() {
        bare(&mut g, "mcap crate, bare iteration, TagBlock", std::fs::read(file(&format!("block{block}.mcap"))).unwrap());
    }
    // polars reading the whole table on its own (its thread pool, all cores).
    for layout in ["long", "wide"] {
        let p = file(&format!("{layout}.parquet"));
        g.bench_function(format!("polars scan_parquet collect, {layout}"), |b| {
            use polars::prelude::*;
            b.iter(|| {
                let lf = LazyFrame::scan_parquet(PlRefPath::try_from_path(&p).unwrap(), ScanArgsParquet::default()).unwrap();
                black_box(lf.collect().unwrap())
            })
        });
    }
    // polars reading the CSV files into a DataFrame on its own (types
    // inferred, times left as text).
    for layout in ["long", "wide"] {
        let p = file(&format!("{layout}.csv"));
        g.bench_function(format!("polars read_csv, {layout}"), |b| {
            use polars::prelude::*;
            b.iter(|| {
                black_box(
                    CsvReadOptions::default()
                        .with_has_header(true)
                        .try_into_reader_with_file_path(Some(p.clone()))
                        .unwrap()
                        .finish()
                        .unwrap(),
                )
            })
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
