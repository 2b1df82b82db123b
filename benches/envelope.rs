//! Spectral envelope (Eq. 2.11): the rank-(2r+1) route against the dense
//! m × m Hermitian eigensolve, at m × n = `FORENSICS_BENCH_TAGS` ×
//! `FORENSICS_BENCH_SAMPLES` (default 48 × 8 640, one day at 10 s).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use forensics::diag::oscillation::{EnvelopeOptions, Solver, spectral_envelope};
use rand::{Rng, SeedableRng};

fn env(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn bench(c: &mut Criterion) {
    let (m, n) = (env("FORENSICS_BENCH_TAGS", 48), env("FORENSICS_BENCH_SAMPLES", 8_640));
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let cols: Vec<Vec<f64>> = (0..m)
        .map(|j| {
            (0..n)
                .map(|t| {
                    (2.0 * std::f64::consts::PI * 0.01 * t as f64 + j as f64).sin() * (j % 3) as f64
                        + rng.sample::<f64, _>(rand_distr::StandardNormal)
                })
                .collect()
        })
        .collect();
    let mut g = c.benchmark_group(format!("envelope {m}x{n}"));
    g.sample_size(10);
    for (name, solver) in [("low-rank", Solver::LowRank), ("dense", Solver::Dense)] {
        let opts = EnvelopeOptions::default().with_solver(solver);
        g.bench_function(name, |b| b.iter(|| black_box(spectral_envelope(&cols, &opts).unwrap())));
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
