//! Nonlinearity test (§3.2.1): the bicoherence (Eq. 3.2) of one control
//! error and the whole per-loop diagnosis (bicoherence, NGI/NLI, band-pass,
//! ellipse fit) at `FORENSICS_BENCH_SAMPLES` samples (default 8 640, one
//! day at 10 s).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use forensics::diag::nonlinearity::{BicoherenceOptions, LoopInput, NonlinearityOptions, bicoherence, diagnose_loop};
use rand::{Rng, SeedableRng};

fn env(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn bench(c: &mut Criterion) {
    let n = env("FORENSICS_BENCH_SAMPLES", 8_640);
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    // A clipped (nonlinear) oscillation in op and a lagged pv, plus noise.
    let w = 2.0 * std::f64::consts::PI / 320.0;
    let op: Vec<f64> = (0..n)
        .map(|t| 50.0 + (3.0 * (w * t as f64).sin()).clamp(-2.0, 2.0) + 0.1 * rng.sample::<f64, _>(rand_distr::StandardNormal))
        .collect();
    let pv: Vec<f64> =
        (0..n).map(|t| 10.0 + 0.2 * (w * t as f64 - 1.0).sin() + 0.02 * rng.sample::<f64, _>(rand_distr::StandardNormal)).collect();
    let sp = vec![10.0; n];
    let e: Vec<f64> = sp.iter().zip(&pv).map(|(s, p)| s - p).collect();
    let mut g = c.benchmark_group(format!("nonlinearity {n}"));
    g.sample_size(20);
    let bo = BicoherenceOptions::default();
    g.bench_function("bicoherence", |b| b.iter(|| black_box(bicoherence(&e, &bo).unwrap())));
    let o = NonlinearityOptions::default();
    let input = LoopInput { pv: &pv, op: Some(&op), sp: Some(&sp), op_range: [0.0, 100.0], frequency: None };
    g.bench_function("diagnose_loop", |b| b.iter(|| black_box(diagnose_loop(&input, &o))));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
