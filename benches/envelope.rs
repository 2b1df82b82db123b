//! Plant-wide oscillation detection (thesis ch. 2) at m tags × n samples:
//!
//! * `envelope MxN`: the spectral envelope (Eq. 2.11), the rank-(2r+1)
//!   route against the dense m × m Hermitian eigensolve;
//! * `detection MxN`: the whole detection step,
//!   [`forensics::diag::oscillation::run`] (envelope, peaks, χ²
//!   categorisation of §2.3, Eq. 2.13) with the thesis defaults
//!   ([`OscillationOptions::default`]: Eq. 2.11, triangular r = 1,
//!   α = 0.001), the step compared against the peers by
//!   `scripts/bench-peers.sh`.
//!
//! Sizes: `FORENSICS_BENCH_SIZES`, a comma-separated list of `MxN`
//! (default `48x8640,48x65536`: one day and ~7.6 days at 10 s), or a single
//! size from `FORENSICS_BENCH_TAGS` × `FORENSICS_BENCH_SAMPLES` when either
//! is set. The dense route takes ~1 s per call at 48 × 8 640 and grows as
//! m³·n, so it runs only for m ≤ 64 and n ≤ 16 384;
//! `FORENSICS_BENCH_DENSE=1` forces it (at 48 × 65 536, ~8 s a call),
//! `FORENSICS_BENCH_DENSE=0` skips it. `spectral_envelope` holds β̂ and the
//! statistics at every frequency (24 bytes per tag and frequency) and every
//! DFT, so `envelope MxN` is skipped above 2 GiB of those (1 000 × 2^20
//! would need 21 GB); `run` streams the tags (`docs/oscillation.md`) and
//! runs at every size. `detection MxN/run, 1 thread` is `run` in a one-thread
//! rayon pool (m·n ≤ 2^22), to show what the parallelism buys.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use forensics::diag::oscillation::{EnvelopeOptions, OscillationOptions, Solver, run, spectral_envelope};
use rand::{Rng, SeedableRng};

/// Sample period of the generated logs, seconds.
const PERIOD_S: f64 = 10.0;

fn env(name: &str) -> Option<usize> {
    std::env::var(name).ok().and_then(|v| v.trim().parse().ok())
}

fn sizes() -> Vec<(usize, usize)> {
    if env("FORENSICS_BENCH_TAGS").is_some() || env("FORENSICS_BENCH_SAMPLES").is_some() {
        return vec![(env("FORENSICS_BENCH_TAGS").unwrap_or(48), env("FORENSICS_BENCH_SAMPLES").unwrap_or(8_640))];
    }
    let spec = std::env::var("FORENSICS_BENCH_SIZES").unwrap_or_else(|_| "48x8640,48x65536".into());
    spec.split(',')
        .filter(|s| !s.trim().is_empty())
        .map(|s| {
            let (m, n) = s.trim().split_once(['x', 'X']).unwrap_or_else(|| panic!("FORENSICS_BENCH_SIZES: {s:?} is not MxN"));
            (
                m.parse().unwrap_or_else(|_| panic!("FORENSICS_BENCH_SIZES: bad m in {s:?}")),
                n.parse().unwrap_or_else(|_| panic!("FORENSICS_BENCH_SIZES: bad n in {s:?}")),
            )
        })
        .collect()
}

/// m tags of n samples: a 0.01 cycles/sample oscillation (phase j) in two
/// tags of three, unit white noise in all, seeded.
fn columns(m: usize, n: usize) -> Vec<Vec<f64>> {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    (0..m)
        .map(|j| {
            (0..n)
                .map(|t| {
                    (2.0 * std::f64::consts::PI * 0.01 * t as f64 + j as f64).sin() * (j % 3) as f64
                        + rng.sample::<f64, _>(rand_distr::StandardNormal)
                })
                .collect()
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let force_dense = std::env::var("FORENSICS_BENCH_DENSE").ok();
    for (m, n) in sizes() {
        let cols = columns(m, n);
        let dense = match force_dense.as_deref() {
            Some("1") => true,
            Some("0") => false,
            _ => m <= 64 && n <= 16_384,
        };
        let held = m * (n / 2) * 24 + m * (n / 2 + 1) * 16;
        if held <= 2 << 30 {
            let mut g = c.benchmark_group(format!("envelope {m}x{n}"));
            g.sample_size(10);
            let solvers: &[(&str, Solver)] =
                if dense { &[("low-rank", Solver::LowRank), ("dense", Solver::Dense)] } else { &[("low-rank", Solver::LowRank)] };
            for &(name, solver) in solvers {
                let opts = EnvelopeOptions::default().with_solver(solver);
                g.bench_function(name, |b| b.iter(|| black_box(spectral_envelope(&cols, &opts).unwrap())));
            }
            if !dense {
                eprintln!("envelope {m}x{n}/dense: skipped (m > 64 or n > 16 384; FORENSICS_BENCH_DENSE=1 forces it)");
            }
            g.finish();
        } else {
            eprintln!("envelope {m}x{n}: skipped (spectral_envelope would hold {:.1} GB of β̂, statistics and DFTs)", held as f64 / 1e9);
        }

        let mut g = c.benchmark_group(format!("detection {m}x{n}"));
        g.sample_size(10);
        let opts = OscillationOptions::default();
        // One call outside the timing: the generated oscillation must be found.
        let f = run(&cols, PERIOD_S, &opts).unwrap();
        assert!(f.peaks.iter().any(|p| (p.peak.index as f64 - 0.01 * n as f64).abs() <= 1.0), "no peak at 0.01 cycles/sample");
        g.bench_function("run", |b| b.iter(|| black_box(run(&cols, PERIOD_S, &opts).unwrap())));
        if m * n <= 1 << 22 {
            let one = rayon::ThreadPoolBuilder::new().num_threads(1).build().expect("a one-thread pool");
            g.bench_function("run, 1 thread", |b| b.iter(|| one.install(|| black_box(run(&cols, PERIOD_S, &opts).unwrap()))));
        }
        g.finish();
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
