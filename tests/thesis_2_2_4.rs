//! Thesis §2.2.4 and §2.3.1: the twelve-series simulation example (Figure 2.4,
//! Table 2.1), regenerated from the equations of the text with fixed seeds,
//! and the cross-check against R astsa's `specenv` golden outputs.
//!
//! The example (n = 512, t = 1 … 512, ω₁ = 0.1, ω₂ = 0.3 cycles/sample):
//! x1–x4 oscillate at ω₁ (amplitudes 0.8, 0.6, 0.4, 0.2), x5–x8 at ω₂ (0.9,
//! 0.7, 0.5, 0.3), x9 and x10 at both, x11 and x12 are MA(1) noise only;
//! x1–x4, x9, x11 carry ε(t) + 0.5ε(t−1), the others ε(t) − 0.5ε(t−1).
//! Smoothing {1, 2, 3, 2, 1}/9 (r = 2). The envelope of Figure 2.4 uses
//! Eq. 2.9; the categorisation (Table 2.1) uses Eq. 2.11 and χ²₂(0.001) = 13.82.
//!
//! Readings (errata): the text writes one ε(t) in all twelve equations. Read
//! literally, the series span six directions and V_X is singular, so Eq. 2.9
//! cannot be evaluated; the main tests use an independent ε_i(t) per series,
//! the reading that makes Eq. 2.9 usable and x11, x12 oscillation-free noise.
//! The common-noise reading is tested too: Eq. 2.9 refuses with
//! `Error::Singular`, Eq. 2.11 still answers.

use std::collections::BTreeSet;
use std::f64::consts::PI;
use std::path::PathBuf;

use forensics::Error;
use forensics::diag::oscillation::{
    Convention, EnvelopeOptions, Form, NuReading, OscillationFindings, OscillationOptions, Solver, run, spectral_envelope,
};
use forensics::dsp::{Detrend, Kernel};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N: usize = 512;
const W1: f64 = 0.1;
const W2: f64 = 0.3;
/// Table 2.1 as printed: (series, statistic at 0.1, statistic at 0.3).
const TABLE_2_1: [(usize, f64, f64); 12] = [
    (1, 144.0, 5.0),
    (2, 187.0, 5.0),
    (3, 71.0, 5.0),
    (4, 16.0, 5.0),
    (5, 0.0, 1289.0),
    (6, 0.0, 3920.0),
    (7, 0.0, 1008.0),
    (8, 0.0, 214.0),
    (9, 66.0, 130.0),
    (10, 1392.0, 263.0),
    (11, 0.0, 5.0),
    (12, 0.0, 6.0),
];
/// The thesis's sets (1-based series numbers).
const AT_W1: [usize; 6] = [1, 2, 3, 4, 9, 10];
const AT_W2: [usize; 6] = [5, 6, 7, 8, 9, 10];

/// The twelve series of §2.2.4. `common`: one ε(t) for all (the literal
/// text); otherwise an independent ε_i(t) per series.
fn sim12(seed: u64, common: bool) -> Vec<Vec<f64>> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut draw = || -> Vec<f64> { (0..=N).map(|_| rng.sample::<f64, _>(rand_distr::StandardNormal)).collect() };
    let shared = draw();
    let eps: Vec<Vec<f64>> = (0..12).map(|_| if common { shared.clone() } else { draw() }).collect();
    let c = |a: f64, w: f64, lag: f64, t: usize| a * (2.0 * PI * w * (t as f64 - lag)).cos();
    // Series i (0-based): sign of 0.5ε(t−1), and its cosine terms (amplitude, frequency, lag).
    let spec: [(f64, &[(f64, f64, f64)]); 12] = [
        (0.5, &[(0.8, W1, 0.0)]),
        (0.5, &[(0.6, W1, 5.0)]),
        (0.5, &[(0.4, W1, 15.0)]),
        (0.5, &[(0.2, W1, 2.0)]),
        (-0.5, &[(0.9, W2, 0.0)]),
        (-0.5, &[(0.7, W2, 7.0)]),
        (-0.5, &[(0.5, W2, 10.0)]),
        (-0.5, &[(0.3, W2, 20.0)]),
        (0.5, &[(0.4, W1, 6.0), (0.5, W2, 8.0)]),
        (-0.5, &[(0.8, W1, 16.0), (0.6, W2, 4.0)]),
        (0.5, &[]),
        (-0.5, &[]),
    ];
    spec.iter()
        .zip(&eps)
        .map(|((ma, cos), e)| {
            (1..=N)
                .map(|t| e[t] + ma * e[t - 1] + cos.iter().map(|&(a, w, lag)| c(a, w, lag, t)).sum::<f64>())
                .collect()
        })
        .collect()
}

/// §2.2.4's settings: r = 2 triangular weights; envelope by Eq. 2.9 (Figure 2.4).
fn thesis_options(form: Form) -> OscillationOptions {
    let mut o = OscillationOptions::default();
    o.envelope.kernel = Kernel::triangular(2);
    o.envelope.form = form;
    o
}

fn k1() -> usize {
    (W1 * N as f64).round() as usize // 51
}
fn k2() -> usize {
    (W2 * N as f64).round() as usize // 154
}

/// 1-based series flagged at Fourier index k.
fn flagged(f: &OscillationFindings, k: usize) -> BTreeSet<usize> {
    f.peaks.iter().find(|p| p.peak.index == k).map(|p| p.oscillating.iter().map(|j| j + 1).collect()).unwrap_or_default()
}

fn statistics(f: &OscillationFindings, k: usize) -> Vec<f64> {
    f.peaks.iter().find(|p| p.peak.index == k).map(|p| p.tags.iter().map(|t| t.statistic).collect()).unwrap_or_default()
}

const SEEDS: u64 = 50;

#[test]
fn envelope_peaks_at_51_and_154_only() {
    // Figure 2.4: "two significant peaks at 51/512 ≈ 0.1 and 154/512 ≈ 0.3 …
    // no misleading peaks at other frequencies." Both forms, every seed.
    for form in [Form::Full, Form::Diagonal] {
        for seed in 0..SEEDS {
            let f = run(&sim12(seed, false), 1.0, &thesis_options(form)).unwrap();
            let mut idx: Vec<usize> = f.peaks.iter().map(|p| p.peak.index).collect();
            idx.sort();
            assert_eq!(idx, vec![k1(), k2()], "{form:?}, seed {seed}: {:?}", f.peaks);
            assert!(f.peaks.iter().all(|p| p.peak.ratio > 10.0), "{form:?}, seed {seed}");
        }
    }
    let f = run(&sim12(0, false), 1.0, &thesis_options(Form::Full)).unwrap();
    let p = &f.peaks.iter().find(|p| p.peak.index == k1()).unwrap().peak;
    assert!((p.cycles_per_sample - 51.0 / 512.0).abs() < 1e-15);
    assert!((p.period_samples - 512.0 / 51.0).abs() < 1e-12);
}

#[test]
fn categorisation_matches_table_2_1() {
    // Series 1–3, 9, 10 at 0.1 and 5–10 at 0.3, every seed; x11, x12 never;
    // series 4 (amplitude 0.2) is borderline: counted, not required.
    let mut series4 = 0;
    let mut false_flags = 0;
    let mut exact = 0;
    for seed in 0..SEEDS {
        let f = run(&sim12(seed, false), 1.0, &thesis_options(Form::Full)).unwrap();
        let a = flagged(&f, k1());
        let b = flagged(&f, k2());
        for s in [1, 2, 3, 9, 10] {
            assert!(a.contains(&s), "seed {seed}: series {s} not flagged at 0.1 ({a:?})");
        }
        for s in AT_W2 {
            assert!(b.contains(&s), "seed {seed}: series {s} not flagged at 0.3 ({b:?})");
        }
        for s in [11, 12] {
            assert!(!a.contains(&s) && !b.contains(&s), "seed {seed}: noise series {s} flagged ({a:?}, {b:?})");
        }
        series4 += a.contains(&4) as usize;
        false_flags += a.iter().filter(|s| !AT_W1.contains(s)).count() + b.iter().filter(|s| !AT_W2.contains(s)).count();
        exact += (a == AT_W1.into_iter().collect() && b == AT_W2.into_iter().collect()) as usize;
        let multi: Vec<usize> = f.multi_frequency.iter().map(|m| m.tag + 1).collect();
        assert!(multi.starts_with(&[9, 10]) || multi == [9, 10] || multi.contains(&9) && multi.contains(&10), "seed {seed}: {multi:?}");
    }
    println!(
        "over {SEEDS} seeds: series 4 flagged at 0.1 in {series4}; wrongly flagged (series, frequency) pairs {false_flags}; \
         exact Table 2.1 sets in {exact}"
    );
    // Expectation (stated, measured): series 4 is flagged in most seeds but not all.
    assert!(series4 >= SEEDS as usize / 2, "series 4 flagged in only {series4} of {SEEDS}");
    assert!(false_flags <= SEEDS as usize / 10, "{false_flags} wrong flags in {SEEDS} seeds");
}

#[test]
fn statistics_are_of_the_order_of_table_2_1() {
    // The Stoffer reading of ν_n (V_β ∝ Σh²) gives statistics of the printed
    // order; the literal reading (V_β ∝ 1/Σh²) is (Σh²)² ≈ 18 times smaller.
    let mut sum_log = [[0.0f64; 2]; 12];
    let mut lit_log = [[0.0f64; 2]; 12];
    for seed in 0..SEEDS {
        let x = sim12(seed, false);
        let f = run(&x, 1.0, &thesis_options(Form::Full)).unwrap();
        let mut o = thesis_options(Form::Full);
        o.categorise.nu = NuReading::Literal;
        let g = run(&x, 1.0, &o).unwrap();
        for (col, k) in [k1(), k2()].into_iter().enumerate() {
            for (j, (s, l)) in statistics(&f, k).iter().zip(statistics(&g, k)).enumerate() {
                sum_log[j][col] += s.max(1e-3).ln();
                lit_log[j][col] += l.max(1e-3).ln();
                let ratio = s / l;
                if *s > 0.0 {
                    assert!((ratio - (81.0f64 / 19.0).powi(2)).abs() < 1e-6 * ratio, "{ratio}");
                }
            }
        }
    }
    println!("series | Table 2.1 at 0.1 | ours (geometric mean, Stoffer; literal) | Table 2.1 at 0.3 | ours");
    let mut big_ratio_log = Vec::new();
    for (j, &(s, t1, t2)) in TABLE_2_1.iter().enumerate() {
        let g = |v: f64| (v / SEEDS as f64).exp();
        let (o1, o2) = (g(sum_log[j][0]), g(sum_log[j][1]));
        let (l1, l2) = (g(lit_log[j][0]), g(lit_log[j][1]));
        println!("{s:>6} | {t1:>8.0} | {o1:>9.1} ; {l1:>7.2} | {t2:>8.0} | {o2:>9.1} ; {l2:>7.2}");
        for (t, o) in [(t1, o1), (t2, o2)] {
            if t >= 50.0 {
                big_ratio_log.push((o / t).ln());
            }
        }
    }
    // For the entries the thesis calls significant and large (≥ 50), ours are of the same order.
    let mean = big_ratio_log.iter().sum::<f64>() / big_ratio_log.len() as f64;
    println!("geometric mean of ours/Table 2.1 over the {} large entries: {:.2}", big_ratio_log.len(), mean.exp());
    assert!(mean.exp() > 1.0 / 3.0 && mean.exp() < 3.0, "{}", mean.exp());
}

#[test]
fn common_noise_reading_full_form_is_singular_normalised_form_answers() {
    let x = sim12(7, true);
    // Eq. 2.9 needs V_X^{-1/2}: rank 6 of 12, a precise refusal.
    match run(&x, 1.0, &thesis_options(Form::Full)) {
        Err(Error::Singular { what, condition }) => {
            assert!(condition > 1e12, "condition {condition:e}");
            assert!(what.contains("V_X") && what.contains("2.11"), "{what}");
            println!("common noise, eq. 2.9: {}", Error::Singular { what, condition });
        }
        other => panic!("expected Error::Singular, got {other:?}"),
    }
    // Eq. 2.11 answers: the same two peaks, finite statistics.
    let f = run(&x, 1.0, &thesis_options(Form::Diagonal)).unwrap();
    let mut idx: Vec<usize> = f.peaks.iter().map(|p| p.peak.index).collect();
    idx.sort();
    assert_eq!(idx, vec![k1(), k2()]);
    assert!(f.peaks.iter().all(|p| p.tags.iter().all(|t| t.statistic.is_finite())));
    println!("common noise, eq. 2.11: at 0.1 {:?}, at 0.3 {:?}", flagged(&f, k1()), flagged(&f, k2()));
}

#[test]
fn low_rank_equals_dense_on_the_example() {
    let x = sim12(3, false);
    for form in [Form::Diagonal, Form::Full] {
        let o = |solver| EnvelopeOptions::default().with_form(form).with_solver(solver).with_kernel(Kernel::triangular(2));
        let a = spectral_envelope(&x, &o(Solver::LowRank)).unwrap();
        let b = spectral_envelope(&x, &o(Solver::Dense)).unwrap();
        let lmax = a.lambda().iter().cloned().fold(0.0, f64::max);
        let mut worst = 0.0f64;
        for k in 1..=a.n_freqs() {
            worst = worst.max((a.lambda_at(k) - b.lambda_at(k)).abs() / lmax);
            let dot: f64 = a.beta_at(k).iter().zip(b.beta_at(k)).map(|(p, q)| p.conj() * q).sum::<faer::c64>().norm();
            let na: f64 = a.beta_at(k).iter().map(|v| v.norm_sqr()).sum();
            assert!((dot - na).abs() < 1e-9 * na, "{form:?} β at {k}");
            if let (Some(p), Some(q)) = (a.raw_statistic_at(k), b.raw_statistic_at(k)) {
                for (s, t) in p.iter().zip(q) {
                    assert!((s - t).abs() < 1e-7 * (1.0 + s.abs()), "{form:?} statistic at {k}: {s} vs {t}");
                }
            }
        }
        println!("{form:?}: max |λ_lowrank − λ_dense| / max λ = {worst:.1e}");
        assert!(worst < 1e-13);
    }
}

// ---- R astsa `specenv` golden outputs -------------------------------------

fn golden_dir() -> Option<PathBuf> {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    [root.join("tests/data/astsa-specenv"), root.join("../shared/reference/astsa-specenv")].into_iter().find(|p| p.join("README.md").exists())
}

/// Columns of a CSV with a header row.
fn read_csv(path: &std::path::Path) -> Vec<Vec<f64>> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    let ncol = lines.next().unwrap().split(',').count();
    let mut cols = vec![Vec::new(); ncol];
    for line in lines.filter(|l| !l.trim().is_empty()) {
        for (c, v) in cols.iter_mut().zip(line.split(',')) {
            c.push(v.trim().parse::<f64>().unwrap());
        }
    }
    cols
}

#[test]
fn matches_astsa_specenv_golden_files() {
    let Some(dir) = golden_dir() else {
        if std::env::var_os("FORENSICS_REQUIRE_GOLDEN").is_some() {
            panic!("astsa golden files not found (tests/data/astsa-specenv or ../shared/reference/astsa-specenv)");
        }
        eprintln!("SKIPPED: astsa golden files not found (tests/data/astsa-specenv or ../shared/reference/astsa-specenv)");
        return;
    };
    let settings: [(&str, &[usize]); 3] = [("spans3", &[3]), ("spans5_5", &[5, 5]), ("spansNULL", &[])];
    let mut checked = 0;
    for input in ["sim12indep", "random8x1024", "osc6x600", "osc6x601"] {
        let x = read_csv(&dir.join(format!("{input}.csv")));
        for (name, spans) in settings {
            let golden = read_csv(&dir.join(format!("{input}_{name}.csv")));
            let o = EnvelopeOptions::astsa(spans).unwrap();
            assert_eq!((o.form, o.detrend, o.convention), (Form::Full, Detrend::None, Convention::Astsa));
            let env = spectral_envelope(&x, &o).unwrap();
            assert_eq!(env.n_freqs(), golden[0].len(), "{input} {name}: number of frequencies");
            let (mut worst_l, mut worst_b) = (0.0f64, 0.0f64);
            for k in 1..=env.n_freqs() {
                let p = k - 1;
                assert!((env.frequency(k) - golden[0][p]).abs() < 1e-15, "{input} {name}: frequency {k}");
                let (l, g) = (env.lambda_at(k), golden[1][p]);
                worst_l = worst_l.max((l - g).abs() / g.abs());
                let b = env.beta_at(k);
                assert!(b.iter().all(|v| v.im.abs() < 1e-12), "{input} {name}: β at {k} is not real");
                let gb: Vec<f64> = golden[2..].iter().map(|c| c[p]).collect();
                let sign = if b.iter().zip(&gb).map(|(x, y)| x.re * y).sum::<f64>() < 0.0 { -1.0 } else { 1.0 };
                for (x, y) in b.iter().zip(&gb) {
                    worst_b = worst_b.max((sign * x.re - y).abs());
                }
            }
            println!("astsa {input:>12} {name:>9}: max rel Δλ = {worst_l:.1e}, max |Δβ| = {worst_b:.1e}");
            assert!(worst_l < 1e-10, "{input} {name}: envelope off by {worst_l:e}");
            assert!(worst_b < 1e-9, "{input} {name}: scalings off by {worst_b:e}");
            checked += 1;
        }
    }
    assert_eq!(checked, 12);
    // astsa stops on the common-noise data ("matrix is (near-)singular"); we refuse
    // eq. 2.9 with the condition number and answer with eq. 2.11.
    let x = read_csv(&dir.join("sim12.csv"));
    let o = EnvelopeOptions::astsa(&[5, 5]).unwrap();
    assert!(matches!(spectral_envelope(&x, &o), Err(Error::Singular { condition, .. }) if condition > 1e12));
    let d = spectral_envelope(&x, &o.with_form(Form::Diagonal)).unwrap();
    assert!(d.lambda().iter().all(|v| v.is_finite() && *v >= 0.0));
}

#[test]
#[ignore]
fn explore() {
    for common in [false, true] {
        let mut rate = [[0usize; 2]; 12];
        let mut logs = [[0.0f64; 2]; 12];
        let mut ratios = Vec::new();
        for seed in 0..SEEDS {
            let f = run(&sim12(seed, common), 1.0, &thesis_options(Form::Diagonal)).unwrap();
            ratios.push(f.peaks.iter().map(|p| (p.peak.index, p.peak.ratio as i64)).collect::<Vec<_>>());
            for (c, k) in [k1(), k2()].into_iter().enumerate() {
                for s in flagged(&f, k) {
                    rate[s - 1][c] += 1;
                }
                for (j, v) in statistics(&f, k).iter().enumerate() {
                    logs[j][c] += v.max(1e-3).ln();
                }
            }
        }
        println!("common = {common}: peaks {:?}", &ratios[..5]);
        for j in 0..12 {
            println!("{:>3}: flagged {:>2} {:>2}   gm stat {:>8.1} {:>8.1}", j + 1, rate[j][0], rate[j][1], (logs[j][0] / SEEDS as f64).exp(), (logs[j][1] / SEEDS as f64).exp());
        }
    }
}

#[test]
#[ignore]
fn explore_common() {
    for seed in 0..3 {
        let x = sim12(seed, true);
        let env = spectral_envelope(&x, &EnvelopeOptions::default().with_kernel(Kernel::triangular(2))).unwrap();
        let l = env.lambda();
        let med = { let mut v = l.to_vec(); v.sort_by(f64::total_cmp); v[v.len() / 2] };
        println!("seed {seed}: median {med:.2}, λ(51) {:.2}, λ(154) {:.2}, max {:.2}", l[50], l[153], l.iter().cloned().fold(0.0, f64::max));
        let mut top: Vec<(usize, f64)> = l.iter().enumerate().map(|(i, v)| (i + 1, *v)).collect();
        top.sort_by(|a, b| b.1.total_cmp(&a.1));
        println!("  top: {:?}", &top[..8].iter().map(|(k, v)| (*k, (*v * 10.0).round() / 10.0)).collect::<Vec<_>>());
    }
}

#[test]
#[ignore]
fn explore_null_distribution() {
    use forensics::diag::oscillation::{categorise, CategoriseOptions};
    for (m, kernel) in [(3, Kernel::daniell(20)), (3, Kernel::triangular(2)), (12, Kernel::triangular(2)), (12, Kernel::daniell(20)), (12, Kernel::triangular(6))] {
        let mut stats = Vec::new();
        for seed in 0..200u64 {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            let n = 2048;
            let x: Vec<Vec<f64>> = (0..m)
                .map(|j| (0..n).map(|t| rng.sample::<f64, _>(rand_distr::StandardNormal) + if j == 0 { (2.0 * PI * 0.125 * t as f64).cos() } else { 0.0 }).collect())
                .collect();
            let env = spectral_envelope(&x, &EnvelopeOptions::default().with_kernel(kernel.clone())).unwrap();
            let c = categorise(&env, &[256], &CategoriseOptions::default()).unwrap();
            stats.extend(c.frequencies[0].tags[1..].iter().map(|t| t.statistic));
        }
        let mean = stats.iter().sum::<f64>() / stats.len() as f64;
        let over = stats.iter().filter(|s| **s > 13.82).count() as f64 / stats.len() as f64;
        let over6 = stats.iter().filter(|s| **s > 5.99).count() as f64 / stats.len() as f64;
        println!("m {m} kernel len {}: null mean {mean:.2} (χ²₂: 2), P(>5.99) {over6:.3} (0.05), P(>13.82) {over:.4} (0.001)", kernel.len());
    }
}
