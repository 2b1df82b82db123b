//! Model validation and mismatch (ch. 4–6) at `FORENSICS_BENCH_SAMPLES`
//! samples (default 100 000): the parity-space test with m = 8 outputs,
//! n = 6 states, 4 inputs (s = n); the two-model divergence test (both
//! algorithms, recursive M̂1 every sample); the robust-stability propositions
//! over sliding windows; FM with its AR order by BIC; and the per-sample cost
//! of recursive least squares with 4, 10 and 20 parameters.
//!
//! `cargo bench --bench validation`; figures in docs/benchmarks.md.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use faer::Mat;
use forensics::diag::mismatch::{self, MismatchInput, MismatchOptions};
use forensics::diag::validation::divergence::{self, DivergenceOptions};
use forensics::diag::validation::fm::{self, FmInputs, FmOptions};
use forensics::diag::validation::robust::{self, LoopSignals, RobustOptions};
use forensics::model::ident::recursive::{RecursiveOptions, Rls};
use forensics::model::tf::Tf;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

fn env(name: &str, default: usize) -> usize {
    std::env::var(name).ok().and_then(|v| v.parse().ok()).unwrap_or(default)
}

fn normal(rng: &mut ChaCha8Rng) -> f64 {
    rng.sample::<f64, _>(StandardNormal)
}

/// A random stable 6-state, 4-input, 8-output system and PRBS data.
fn parity_data(n: usize) -> (mismatch::Model, Mat<f64>, Mat<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(4);
    let (nx, nu, ny) = (6, 4, 8);
    // Block-diagonal A of damped rotations and decays: spectral radius 0.9.
    let mut a = Mat::<f64>::zeros(nx, nx);
    for k in 0..3 {
        let (r, w) = (0.9 - 0.1 * k as f64, 0.3 + 0.4 * k as f64);
        a[(2 * k, 2 * k)] = r * w.cos();
        a[(2 * k, 2 * k + 1)] = -r * w.sin();
        a[(2 * k + 1, 2 * k)] = r * w.sin();
        a[(2 * k + 1, 2 * k + 1)] = r * w.cos();
    }
    let b = Mat::<f64>::from_fn(nx, nu, |_, _| normal(&mut rng));
    let c = Mat::<f64>::from_fn(ny, nx, |_, _| normal(&mut rng));
    let mut u = Mat::<f64>::zeros(n, nu);
    let mut sign = [1.0; 4];
    for k in 0..n {
        for (i, s) in sign.iter_mut().enumerate() {
            if k % 5 == 0 && rng.random_bool(0.5) {
                *s = -*s;
            }
            u[(k, i)] = 0.1 * *s;
        }
    }
    let mut y = Mat::<f64>::zeros(n, ny);
    let mut x = vec![0.0; nx];
    for k in 0..n {
        for i in 0..ny {
            y[(k, i)] = (0..nx).map(|j| c[(i, j)] * x[j]).sum::<f64>() + 0.01 * normal(&mut rng);
        }
        x = (0..nx).map(|r| (0..nx).map(|j| a[(r, j)] * x[j]).sum::<f64>() + (0..nu).map(|j| b[(r, j)] * u[(k, j)]).sum::<f64>()).collect();
    }
    (mismatch::Model::new(a, b, c).unwrap(), u, y)
}

/// The §5.6 loop: y = q⁻⁴ 0.33/(1 − 0.67q⁻¹) u + (1 − 0.4q⁻¹)/(1 − 0.17q⁻¹) a,
/// C = (0.7 − 0.47q⁻¹)/(0.33 − 0.10q⁻¹ − 0.23q⁻⁴), r random binary ±2.
fn loop_data(n: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>, Tf, Tf) {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let g = Tf::new(vec![0.33], vec![1.0, -0.67], 4).unwrap();
    let c = Tf::new(vec![0.7, -0.47], vec![0.33, -0.10, 0.0, 0.0, -0.23], 0).unwrap();
    let nm = Tf::new(vec![1.0, -0.4], vec![1.0, -0.17], 0).unwrap();
    // y(k) from u(k − 1) on: the plant's delay less the sample the loop adds.
    let g_sim = Tf::new(vec![0.33], vec![1.0, -0.67], 3).unwrap();
    let (mut gs, mut cs, mut ns) = (g_sim.filter_state(), c.filter_state(), nm.filter_state());
    let (mut r, mut u, mut y) = (Vec::with_capacity(n), Vec::with_capacity(n), Vec::with_capacity(n));
    let mut sign = 2.0;
    let mut u_prev = 0.0;
    for _ in 0..n {
        if rng.random_bool(0.5) {
            sign = -sign;
        }
        let yk = gs.step(u_prev) + ns.step(normal(&mut rng));
        let uk = cs.step(sign - yk);
        r.push(sign);
        y.push(yk);
        u.push(uk);
        u_prev = uk;
    }
    (r, u, y, g, c)
}

fn bench(c: &mut Criterion) {
    let n = env("FORENSICS_BENCH_SAMPLES", 100_000);
    let mut grp = c.benchmark_group(format!("validation {n}"));
    grp.sample_size(10);

    let (model, u, y) = parity_data(n);
    let mut mo = MismatchOptions::default();
    mo.reference_end = n / 4;
    grp.bench_function("parity space m=8 n=6 l=4", |b| {
        b.iter(|| black_box(mismatch::run(&MismatchInput { model: &model, u: u.as_ref(), y: y.as_ref(), noise: None }, &mo).unwrap()))
    });

    let (r, uu, yy, g, ctl) = loop_data(n);
    let mut d = DivergenceOptions::default();
    d.model_reference = 0..n / 4;
    d.sigma_reference = n / 4..n / 4 + n / 5;
    grp.bench_function("divergence (algorithms 1 and 2)", |b| {
        b.iter(|| black_box(divergence::run(&r, &yy, Some(&ctl), None, &d).unwrap()))
    });

    let ro = RobustOptions::default();
    let s = LoopSignals { r: &r, u: &uu, y: &yy };
    grp.bench_function("robust propositions 6.4.1-6.4.3", |b| b.iter(|| black_box(robust::run(&s, &g, &ctl, &ro).unwrap())));

    let fo = FmOptions::default();
    let inputs = FmInputs { u: &uu, y: &yy, g_hat: &g, noise_model: None, benchmark_fm: None, disturbance: None, true_inv_g_delta: None };
    grp.bench_function("fm (AR order by BIC, windows)", |b| b.iter(|| black_box(fm::run(&inputs, &fo).unwrap())));
    grp.finish();

    // Recursive least squares: cost of one update.
    let mut grp = c.benchmark_group("rls update");
    let opts = RecursiveOptions::default();
    for p in [4usize, 10, 20] {
        let mut rng = ChaCha8Rng::seed_from_u64(p as u64);
        let phis: Vec<Vec<f64>> = (0..1024).map(|_| (0..p).map(|_| normal(&mut rng)).collect()).collect();
        let ys: Vec<f64> = phis.iter().map(|f| f.iter().sum::<f64>() + 0.1 * normal(&mut rng)).collect();
        let mut rls = Rls::new(p, &opts).unwrap();
        let mut k = 0;
        grp.bench_function(format!("{p} parameters"), |b| {
            b.iter(|| {
                k = (k + 1) % phis.len();
                black_box(rls.update(&phis[k], ys[k]))
            })
        });
    }
    grp.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
