//! Writing Rerun recordings at scale: a synthetic [`TagFrame`] of
//! `FORENSICS_RERUN_TAGS` × `FORENSICS_RERUN_SAMPLES` (default 50 × 100 000)
//! through [`replay_to_rerun_with`] to an `.rrd` file, once per chunk length
//! in `FORENSICS_RERUN_CHUNKS` (comma separated, default
//! `1024,4096,16384,65536`). Criterion measures the write (frame to closed
//! file); the file size, bytes per logged value and chunk count of each
//! chunk length go to stderr as `size chunk_rows=N: …`.
//!
//! Values: `FORENSICS_RERUN_VALUES=noise` (default; a sine plus full-precision
//! pseudo-random noise, like the simulator's logs: every mantissa bit
//! differs) or `rounded` (a sine rounded to 10⁻³, like many historians), or
//! `constant` (one value per tag: what the timelines and row ids cost
//! alone). One invalid sample every `FORENSICS_RERUN_GAP_EVERY` samples
//! (default 1000; 0 for none), so the recording has breaks too.
//!
//! `FORENSICS_RERUN_OVERVIEW=N` sets `RerunOptions::overview_above` (the
//! frame length above which min/max overview series are added; default the
//! sink's, 100 000: the default 50 × 100 000 has none).
//!
//! `FORENSICS_RERUN_KEEP_REPEATS=1` sends every valid sample (the sink's
//! behaviour before repeats were dropped; for before/after figures).
//!
//! `FORENSICS_RERUN_FULL_VIEW=N` sets `RerunOptions::full_view_samples` (plots
//! open on the whole frame up to N samples).
//!
//! `FORENSICS_RERUN_LOG=FILE` (with `FORENSICS_RERUN_PLANT=PLANT.toml`,
//! optional) writes a real log instead of the synthetic frame (read and
//! aligned once, not timed), e.g. a simulated `benches/data/scale-*.scenario.toml`.
//!
//! `FORENSICS_RERUN_KEEP=DIR` keeps the files (`DIR/chunk-N.rrd`) to open in
//! the viewer or feed to `rerun rrd stats`.
//!
//! `cargo bench --bench rerun`; figures in docs/benchmarks.md.

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use forensics::frame::{AlignOptions, TagFrame};
use forensics::plant::Plant;
use forensics::sink::rerun::{RecordingSummary, RerunOptions, RerunTarget, replay_to_rerun_with};

fn env(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

/// Uniform in [-0.5, 0.5) from a 64-bit mix of (j, k): reproducible, no state.
fn noise(j: usize, k: usize) -> f64 {
    let mut z = (j as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ (k as u64).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^= z >> 31;
    (z >> 11) as f64 / (1u64 << 53) as f64 - 0.5
}

fn frame(tags: usize, n: usize, values: &str, gap_every: usize) -> TagFrame {
    let value = |j: usize, k: usize| -> f64 {
        let s = (k as f64 * 0.001 * (j + 1) as f64).sin() * 10.0 + j as f64;
        match values {
            "rounded" => (s * 1e3).round() / 1e3,
            "constant" => j as f64,
            _ => s + 0.1 * noise(j, k),
        }
    };
    let valid = |k: usize| gap_every == 0 || k % gap_every != gap_every - 1;
    TagFrame {
        start_ns: 1_700_000_000_000_000_000,
        period_ns: 60_000_000_000,
        len: n,
        tags: (0..tags).map(|j| format!("TAG{j:04}.pv")).collect(),
        columns: (0..tags).map(|j| (0..n).map(|k| if valid(k) { value(j, k) } else { f64::NAN }).collect()).collect(),
        valid: (0..tags).map(|_| (0..n).map(valid).collect()).collect(),
        stats: vec![Default::default(); tags],
    }
}

fn opts(chunk_rows: usize) -> RerunOptions {
    let mut o = RerunOptions::default().with_chunk_rows(chunk_rows).with_recording_id("bench");
    if let Ok(v) = std::env::var("FORENSICS_RERUN_FULL_VIEW") {
        o = o.with_full_view_samples(v.parse().expect("FORENSICS_RERUN_FULL_VIEW is a number of samples"));
    }
    if let Ok(v) = std::env::var("FORENSICS_RERUN_OVERVIEW") {
        o = o.with_overview_above(v.parse().expect("FORENSICS_RERUN_OVERVIEW is a number of samples"));
    }
    if std::env::var("FORENSICS_RERUN_KEEP_REPEATS").is_ok_and(|v| !v.is_empty() && v != "0") {
        o = o.with_keep_repeats(true);
    }
    o
}

fn write(frame: &TagFrame, plant: Option<&Plant>, chunk_rows: usize, path: &Path) -> RecordingSummary {
    replay_to_rerun_with(frame, plant, &[], &RerunTarget::Save(path.to_path_buf()), "bench", &opts(chunk_rows)).expect("recording written")
}

fn bench(c: &mut Criterion) {
    let (tags, n) = (env("FORENSICS_RERUN_TAGS", 50), env("FORENSICS_RERUN_SAMPLES", 100_000));
    let values = std::env::var("FORENSICS_RERUN_VALUES").unwrap_or_else(|_| "noise".into());
    let gap_every = env("FORENSICS_RERUN_GAP_EVERY", 1000);
    let chunks: Vec<usize> = std::env::var("FORENSICS_RERUN_CHUNKS")
        .ok()
        .map(|v| v.split(',').filter_map(|x| x.trim().parse().ok()).collect())
        .unwrap_or_else(|| vec![1024, 4096, 16_384, 65_536]);
    let tmp = tempfile::tempdir().unwrap();
    let dir: PathBuf = std::env::var_os("FORENSICS_RERUN_KEEP").map(PathBuf::from).unwrap_or_else(|| tmp.path().to_path_buf());
    std::fs::create_dir_all(&dir).unwrap();
    let (frame, plant, name) = match std::env::var_os("FORENSICS_RERUN_LOG") {
        Some(log) => {
            let log = PathBuf::from(log);
            let raw = forensics::source::read(&log, &Default::default()).expect("log reads");
            let frame = TagFrame::align(&raw, &AlignOptions::default()).expect("log aligns");
            let plant = std::env::var_os("FORENSICS_RERUN_PLANT").map(|p| Plant::load(Path::new(&p)).expect("plant loads"));
            let name = format!("{} {}x{}", log.file_stem().unwrap_or_default().to_string_lossy(), frame.tags.len(), frame.len);
            (frame, plant, name)
        }
        None => (frame(tags, n, &values, gap_every), None, format!("{tags}x{n} {values}")),
    };
    let logged: usize = (0..frame.tags.len()).map(|j| frame.valid[j].iter().filter(|&&v| v).count()).sum();

    let mut g = c.benchmark_group(format!("rerun {name}"));
    g.throughput(Throughput::Elements(logged as u64));
    g.sample_size(10);
    for &rows in &chunks {
        let path = dir.join(format!("chunk-{rows}.rrd"));
        let t0 = std::time::Instant::now();
        let summary = write(&frame, plant.as_ref(), rows, &path);
        let secs = t0.elapsed().as_secs_f64();
        let bytes = std::fs::metadata(&path).unwrap().len();
        let written: usize = summary.entities.iter().map(|e| e.values).sum();
        let chunks: usize = summary.entities.iter().map(|e| e.chunks).sum();
        let repeats: usize = summary.entities.iter().map(|e| e.repeats).sum();
        eprintln!(
            "size chunk_rows={rows}: {bytes} bytes, {written} rows with a value, {repeats} repeats not sent, {logged} valid frame values, \
             {:.2} bytes/frame value, {:.2} bytes/row, {chunks} chunks, first write {secs:.2} s ({:.1} M frame values/s)",
            bytes as f64 / logged as f64,
            bytes as f64 / written.max(1) as f64,
            logged as f64 / secs / 1e6
        );
        g.bench_function(format!("chunk_rows={rows}"), |b| b.iter(|| black_box(write(&frame, plant.as_ref(), rows, &path))));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
