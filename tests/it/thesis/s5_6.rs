//! §5.6: two-model divergence on the simulated loop of Eqs. 5.44–5.45.
//!
//! y = q⁻⁴ Kp/(1 − 0.67q⁻¹) u + (1 − 0.4q⁻¹)/(1 − λq⁻¹) a,
//! C = (0.7 − 0.47q⁻¹)/(0.33 − 0.10q⁻¹ − 0.23q⁻⁴), Kp = 0.33, λ = 0.17,
//! 4000 samples, σ_a² = 1. r is random binary ±2 with a fresh fair coin
//! every sample (white; MATLAB `idinput` 'rbs' with band [0 1]). M̂0 on
//! samples 1–1000, σ on 1001–1900, CUSUM from 1901, changes at sample 3001
//! (index 3000): the parameter switches inside the difference equations, the
//! states carry over. All sample numbers below are 0-based indices (thesis
//! sample n = index n − 1).
//!
//! The case tests use the options' defaults with {r, y} only (the thesis's
//! route, `Structure::ClosedLoop`, BJ(nb 30, nd 10, nk 4): y = q⁻⁴B r + a/D)
//! and assert on every one of five seeds. The known-controller route
//! (Remark 5.3.1) has its own test. `cargo test --test it thesis::s5_6 --
//! --ignored --nocapture` prints the numbers in docs/validation.md.

use forensics::diag::validation::divergence::{AlgorithmVerdict, DivergenceOptions, DivergenceReport, Structure, Verdict, run};
use forensics::model::tf::Tf;
use forensics::sim::stiction::Stiction;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

const N: usize = 4000;
/// Index of thesis sample 3001.
const CHANGE: usize = 3000;
const SEEDS: [u64; 5] = [1, 2, 3, 4, 5];

/// Valve: controller output u ↦ 50 + u % of travel (1 unit of u = 1 %).
const VALVE_OFFSET: f64 = 50.0;
/// §5.6.2 stiction, % of travel: S = 15, J = 5. Without stiction the
/// controller moves |Δu| ≈ 6.9 per sample on average (rms u ≈ 5.2), so S is
/// about 2.2 typical moves and J about 0.7: the valve sticks on most
/// reversals and on every small move. (Weaker stiction is detected less
/// reliably: docs/validation.md.)
const STICTION: (f64, f64) = (15.0, 5.0);

#[derive(Debug, Clone, Copy)]
struct Case {
    kp_after: f64,
    lambda_after: f64,
    /// Stiction (S, J), active from CHANGE.
    stiction: Option<(f64, f64)>,
}

const NO_CHANGE: Case = Case { kp_after: 0.33, lambda_after: 0.17, stiction: None };
const KP_040: Case = Case { kp_after: 0.40, ..NO_CHANGE };
const KP_056: Case = Case { kp_after: 0.56, ..NO_CHANGE };
const LAMBDA_097: Case = Case { lambda_after: 0.97, ..NO_CHANGE };
const BOTH: Case = Case { kp_after: 0.56, lambda_after: 0.97, stiction: None };
const STICKY: Case = Case { stiction: Some(STICTION), ..NO_CHANGE };

fn controller() -> Tf {
    Tf::new(vec![0.7, -0.47], vec![0.33, -0.10, 0.0, 0.0, -0.23], 0).unwrap()
}

fn plant(kp: f64) -> Tf {
    Tf::new(vec![kp], vec![1.0, -0.67], 4).unwrap()
}

/// The closed loop of Eqs. 5.44–5.45 from rest; returns (r, y, u).
fn simulate(case: Case, seed: u64) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    simulate_after(case, seed, 0)
}

/// The same loop run `warm` samples before the log starts (the change at
/// `CHANGE` of the log), so the log starts in steady operation: the
/// controller's integral state, the plant and the noise filter are wherever
/// the loop left them, not at rest.
fn simulate_after(case: Case, seed: u64, warm: usize) -> (Vec<f64>, Vec<f64>, Vec<f64>) {
    let n = N + warm;
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let (mut r, mut y, mut u, mut m) = (vec![0.0; n], vec![0.0; n], vec![0.0; n], vec![0.0; n]);
    let (mut yp, mut nz, mut a_prev, mut e_prev) = (0.0, 0.0, 0.0, 0.0);
    let mut valve = case.stiction.map(|(s, j)| Stiction::inactive(s, j, VALVE_OFFSET));
    for t in 0..n {
        let (kp, lam) = if t >= CHANGE + warm { (case.kp_after, case.lambda_after) } else { (0.33, 0.17) };
        if t == CHANGE + warm
            && let Some(v) = valve.as_mut()
        {
            v.activate();
        }
        r[t] = if rng.random::<bool>() { 2.0 } else { -2.0 };
        let a: f64 = rng.sample(rand_distr::StandardNormal);
        // N = (1 − 0.4q⁻¹)/(1 − λq⁻¹).
        nz = lam * nz + a - 0.4 * a_prev;
        a_prev = a;
        // G = q⁻⁴ Kp/(1 − 0.67q⁻¹), driven by the valve position m.
        yp = 0.67 * yp + if t >= 4 { kp * m[t - 4] } else { 0.0 };
        y[t] = yp + nz;
        // C: 0.33 u(t) − 0.10 u(t−1) − 0.23 u(t−4) = 0.7 e(t) − 0.47 e(t−1).
        let e = r[t] - y[t];
        let u1 = if t >= 1 { u[t - 1] } else { 0.0 };
        let u4 = if t >= 4 { u[t - 4] } else { 0.0 };
        u[t] = (0.7 * e - 0.47 * e_prev + 0.10 * u1 + 0.23 * u4) / 0.33;
        e_prev = e;
        m[t] = match valve.as_mut() {
            Some(v) => v.step(u[t] + VALVE_OFFSET) - VALVE_OFFSET,
            None => u[t],
        };
    }
    (r.split_off(warm), y.split_off(warm), u.split_off(warm))
}

/// The default test: {r, y} only.
fn validate(case: Case, seed: u64) -> DivergenceReport {
    let (r, y, _) = simulate(case, seed);
    run(&r, &y, None, None, &DivergenceOptions::default()).unwrap()
}

fn summary(rep: &DivergenceReport) -> String {
    rep.algorithms
        .iter()
        .map(|a| {
            format!(
                "alg {}: {:?} {:?}",
                a.algorithm,
                a.verdict,
                a.alarms.iter().map(|x| (x.start_sample, x.end_sample)).collect::<Vec<_>>()
            )
        })
        .collect::<Vec<_>>()
        .join("; ")
}

/// Algorithm k alarms, and every alarm starts after the change and the first
/// within `delay` samples of it.
fn assert_alarms_after_change(rep: &DivergenceReport, k: u8, delay: usize, what: &str) {
    let a = rep.algorithm(k).unwrap();
    assert_eq!(a.verdict, AlgorithmVerdict::Alarm, "{what}: algorithm {k} should alarm ({})", summary(rep));
    assert!(a.alarms.iter().all(|x| x.start_sample >= CHANGE), "{what}: algorithm {k} alarms before the change ({})", summary(rep));
    let first = a.first_alarm_sample.unwrap();
    assert!(first < CHANGE + delay, "{what}: algorithm {k} first alarm at {first} ({})", summary(rep));
    assert!(a.share_above_limit(CHANGE + delay..N).unwrap() > 0.9, "{what}: algorithm {k} does not stay above H");
}

fn assert_no_alarm(rep: &DivergenceReport, k: u8, what: &str) {
    let a = rep.algorithm(k).unwrap();
    assert_eq!(a.verdict, AlgorithmVerdict::NoAlarm, "{what}: algorithm {k} should not alarm ({})", summary(rep));
}

#[test]
fn case_1_no_change_gives_no_persistent_alarm() {
    for seed in SEEDS {
        let rep = validate(NO_CHANGE, seed);
        let what = format!("case 1, seed {seed}");
        assert_no_alarm(&rep, 1, &what);
        assert_no_alarm(&rep, 2, &what);
        assert_eq!(rep.verdict, Verdict::NoChange, "{what}");
    }
}

#[test]
fn case_2_1_gain_040_is_not_control_relevant() {
    for seed in SEEDS {
        let rep = validate(KP_040, seed);
        let what = format!("case 2(1) Kp 0.40, seed {seed}");
        assert_no_alarm(&rep, 1, &what);
        assert_no_alarm(&rep, 2, &what);
        assert_eq!(rep.verdict, Verdict::NoChange, "{what}");
    }
}

#[test]
fn case_2_2_gain_056_alarms_both_after_the_change() {
    for seed in SEEDS {
        let rep = validate(KP_056, seed);
        let what = format!("case 2(2) Kp 0.56, seed {seed}");
        assert_alarms_after_change(&rep, 1, 100, &what);
        assert_alarms_after_change(&rep, 2, 100, &what);
        assert_eq!(rep.verdict, Verdict::PlantChange, "{what}");
    }
}

#[test]
fn case_3_disturbance_change_alarms_algorithm_1_only() {
    for seed in SEEDS {
        let rep = validate(LAMBDA_097, seed);
        let what = format!("case 3 λ 0.97, seed {seed}");
        assert_alarms_after_change(&rep, 1, 100, &what);
        assert_no_alarm(&rep, 2, &what);
        assert_eq!(rep.verdict, Verdict::DisturbanceChange, "{what}");
    }
}

#[test]
fn case_4_plant_and_disturbance_change_reads_as_plant_change() {
    for seed in SEEDS {
        let rep = validate(BOTH, seed);
        let what = format!("case 4, seed {seed}");
        assert_alarms_after_change(&rep, 1, 100, &what);
        assert_alarms_after_change(&rep, 2, 100, &what);
        assert_eq!(rep.verdict, Verdict::PlantChange, "{what}");
    }
}

#[test]
fn section_5_6_2_valve_stiction_alarms_both() {
    for seed in SEEDS {
        let rep = validate(STICKY, seed);
        let what = format!("§5.6.2 stiction, seed {seed}");
        assert_alarms_after_change(&rep, 1, 200, &what);
        // μ responds more slowly to stiction (M̂1 has to learn the new loop).
        assert_alarms_after_change(&rep, 2, 300, &what);
        assert_eq!(rep.verdict, Verdict::PlantChange, "{what}");
    }
}

/// Figure 5.8: |S(e^{jω})| of Kp = 0.40 stays close to that of 0.33; 0.56 is
/// far away, and its peak (the loop's robustness margin) much higher.
#[test]
fn figure_5_8_sensitivity_of_040_is_close_and_056_far() {
    let c = controller();
    let s = |kp: f64| Tf::sensitivity(&plant(kp), &c);
    let (s0, s40, s56) = (s(0.33), s(0.40), s(0.56));
    let grid: Vec<f64> = (1..=2000).map(|k| std::f64::consts::PI * k as f64 / 2000.0).collect();
    let mag = |t: &Tf| grid.iter().map(|&w| t.freq_response(w).norm()).collect::<Vec<f64>>();
    let (m0, m40, m56) = (mag(&s0), mag(&s40), mag(&s56));
    // Largest gap between the Bode magnitude curves, in dB.
    let db = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(x, y)| (20.0 * (x / y).log10()).abs()).fold(0.0, f64::max);
    let (gap40, gap56) = (db(&m40, &m0), db(&m56, &m0));
    assert!(gap40 < 2.5, "Kp 0.40: {gap40} dB");
    assert!(gap56 > 7.0, "Kp 0.56: {gap56} dB");
    // What the statistics see with white r: ∫|S1 − S0|² Φ_r dω/2π.
    let h2 = |t: &Tf| {
        let d: f64 = grid.iter().map(|&w| (t.freq_response(w) - s0.freq_response(w)).norm_sqr()).sum::<f64>() / grid.len() as f64;
        4.0 * d
    };
    let (d40, d56) = (h2(&s40), h2(&s56));
    assert!(d56 > 15.0 * d40, "{d40} vs {d56}");
    let peak = |m: &[f64]| m.iter().copied().fold(0.0, f64::max);
    assert!(peak(&m56) > 2.0 * peak(&m0) && peak(&m40) < 1.3 * peak(&m0), "{} {} {}", peak(&m0), peak(&m40), peak(&m56));
    // All three loops are stable and S(1) = 0 (integral action).
    for t in [&s0, &s40, &s56] {
        assert!(t.spectral_radius().unwrap() < 1.0);
        assert!(t.freq_response(1e-6).norm() < 1e-4);
    }
}

/// Remark 5.3.1, Ŝ = 1/(1 + ĜC) with Ĝ, N̂ as BJ(1, 1, 1, 1, nk 4) from
/// {u, y}: four parameters, so M̂1 is far less noisy than the 40-parameter
/// {r, y} model. Cases 1, 2(2) and 3 come out as in the thesis; the
/// Kp = 0.40 change is detected too (docs/validation.md), so it is not
/// asserted here.
#[test]
fn known_controller_route_agrees_on_cases_1_2_2_and_3() {
    let opts = DivergenceOptions::default().with_structure(Structure::KnownController);
    let c = controller();
    for seed in [1, 2, 3] {
        let check = |case: Case| {
            let (r, y, _) = simulate(case, seed);
            run(&r, &y, Some(&c), None, &opts).unwrap()
        };
        let rep = check(NO_CHANGE);
        assert_eq!(rep.verdict, Verdict::NoChange, "seed {seed}: {}", summary(&rep));
        let rep = check(KP_056);
        assert_eq!(rep.verdict, Verdict::PlantChange, "seed {seed}: {}", summary(&rep));
        assert!(rep.algorithms.iter().all(|a| a.alarms.iter().all(|x| x.start_sample >= CHANGE)));
        let rep = check(LAMBDA_097);
        assert_eq!(rep.verdict, Verdict::DisturbanceChange, "seed {seed}: {}", summary(&rep));
        assert_eq!(rep.structure, Structure::KnownController);
    }
}

#[test]
fn report_json_follows_the_contract() {
    let rep = validate(KP_056, 1);
    let v: serde_json::Value = serde_json::to_value(&rep).unwrap();
    assert_eq!(v["method"], "two_model_divergence");
    assert_eq!(v["verdict"], "plant_change");
    assert_eq!(v["structure"], "closed_loop");
    assert_eq!(v["lambda"], 0.97);
    assert_eq!(v["k_sigmas"], 0.5);
    assert_eq!(v["h_sigmas"], 5.0);
    assert_eq!(v["model_reference"]["start_sample"], 0);
    assert_eq!(v["model_reference"]["end_sample"], 999);
    assert_eq!(v["sigma_reference"]["end_sample"], 1899);
    assert_eq!(v["cusum_start_sample"], 1900);
    assert_eq!(v["orders"]["nb"], 30);
    for (i, name) in [(0, "eta"), (1, "mu")] {
        let a = &v["algorithms"][i];
        assert_eq!(a["algorithm"], i + 1);
        assert!(a["method"].is_string());
        assert!(a["limit"].as_f64().unwrap() > 0.0);
        assert!(a["alarms"][0]["start_sample"].as_u64().unwrap() >= CHANGE as u64);
        assert!(a["alarms"][0]["end_sample"].is_u64());
        assert_eq!(a["verdict"], "alarm");
        let names: Vec<&str> = a["series"].as_array().unwrap().iter().map(|s| s["name"].as_str().unwrap()).collect();
        assert_eq!(names, [name, "cusum", "limit"]);
        let values = a["series"][1]["values"].as_array().unwrap();
        assert_eq!(values.len(), N);
        assert!(values[1899].is_null() && values[1900].is_f64());
    }
    let text = serde_json::to_string(&rep).unwrap();
    assert!(!text.contains("NaN"));
}

/// The numbers of docs/validation.md: 20 seeds per case, both structures.
#[test]
#[ignore = "prints the measurements for docs/validation.md (about 10 minutes in debug)"]
fn measure() {
    let seeds: u64 = std::env::var("SEEDS").ok().and_then(|s| s.parse().ok()).unwrap_or(20);
    let cases = [
        ("1 no change", NO_CHANGE),
        ("2(1) Kp 0.40", KP_040),
        ("2(2) Kp 0.56", KP_056),
        ("3 λ 0.97", LAMBDA_097),
        ("4 Kp 0.56, λ 0.97", BOTH),
        ("5.6.2 stiction S=15 J=5", STICKY),
        ("5.6.2 stiction S=10 J=3", Case { stiction: Some((10.0, 3.0)), ..NO_CHANGE }),
        ("5.6.2 stiction S=4 J=1", Case { stiction: Some((4.0, 1.0)), ..NO_CHANGE }),
    ];
    let (_, _, u) = simulate(NO_CHANGE, 1);
    let du = u.windows(2).map(|w| (w[1] - w[0]).abs()).sum::<f64>() / (N - 1) as f64;
    let rms = (u.iter().map(|x| x * x).sum::<f64>() / N as f64).sqrt();
    println!("controller output: mean |Δu| {du:.2}, rms {rms:.2}");
    let c = controller();
    for (label, structure) in [("closed_loop", Structure::ClosedLoop), ("known_controller", Structure::KnownController)] {
        let opts = DivergenceOptions::default().with_structure(structure);
        println!("\n### {label}\n");
        println!(
            "| case | alg | seeds alarming | first alarm sample (median, min–max) | share of post-change samples with s_L > H (median, min–max) | longest run of s_L > H before / after the change (max over seeds) | verdicts |"
        );
        println!("|---|---|---|---|---|---|---|");
        for (name, case) in cases {
            let reps: Vec<DivergenceReport> = (1..=seeds)
                .map(|seed| {
                    let (r, y, _) = simulate(case, seed);
                    run(&r, &y, Some(&c), None, &opts).unwrap()
                })
                .collect();
            let mut verdicts: Vec<String> = Vec::new();
            for rep in &reps {
                let v = format!("{:?}", rep.verdict);
                if !verdicts.contains(&v) {
                    verdicts.push(v);
                }
            }
            let counts: Vec<String> =
                verdicts.iter().map(|v| format!("{v} {}", reps.iter().filter(|r| format!("{:?}", r.verdict) == *v).count())).collect();
            for k in [1u8, 2] {
                let alarming = reps.iter().filter(|r| r.algorithm(k).unwrap().verdict == AlgorithmVerdict::Alarm).count();
                let mut firsts: Vec<usize> = reps.iter().filter_map(|r| r.algorithm(k).unwrap().first_alarm_sample).collect();
                firsts.sort();
                let mut shares: Vec<f64> = reps.iter().map(|r| r.algorithm(k).unwrap().share_above_limit(CHANGE..N).unwrap()).collect();
                shares.sort_by(f64::total_cmp);
                let longest = |range: std::ops::Range<usize>| {
                    reps.iter()
                        .map(|r| {
                            let a = r.algorithm(k).unwrap();
                            let s = &a.series("cusum").unwrap().values;
                            let h = a.limit.unwrap();
                            let (mut best, mut cur) = (0, 0);
                            for v in &s[range.clone()] {
                                cur = if v.is_some_and(|v| v > h) { cur + 1 } else { 0 };
                                best = best.max(cur);
                            }
                            best
                        })
                        .max()
                        .unwrap()
                };
                let (pre, post) = (longest(0..CHANGE), longest(CHANGE..N));
                let first = if firsts.is_empty() {
                    "–".to_string()
                } else {
                    format!("{} ({}–{})", firsts[firsts.len() / 2], firsts[0], firsts[firsts.len() - 1])
                };
                println!(
                    "| {name} | {k} | {alarming}/{seeds} | {first} | {:.2} ({:.2}–{:.2}) | {pre} / {post} | {} |",
                    shares[shares.len() / 2],
                    shares[0],
                    shares[shares.len() - 1],
                    if k == 1 { counts.join(", ") } else { String::new() }
                );
            }
        }
    }
}

/// §5.6 as `forensics validate` meets it on a real log: the plant file gives
/// Ĝ and C, the log holds r, u and y around an operating point, and the log
/// starts in steady operation (the loop ran 1 500 samples before it), so the
/// controller's integral state is not zero at the first sample. The rebuilt
/// u = C(r − y) must start where the logged u is, or it sits a constant
/// offset away from it for ever. Known-controller route (what a plant file
/// with a controller gets): the thesis's conclusions for cases 1, 2(2), 3,
/// 4 and §5.6.2, and nothing before the change in case 2(1), which this
/// route detects in some seeds (docs/validation.md); the {r, y} route reads
/// case 2(1) as no change.
#[test]
fn all_six_cases_on_logs_that_start_in_steady_operation() {
    use crate::common::{SEC, T0};
    use forensics::diag::validation::loops::{Method, ValidationOptions, analyse};
    use forensics::frame::{AlignOptions, Quality, RawLog, TagFrame, TagSeries};
    use forensics::plant::Plant;
    let plant = Plant::parse(
        r#"
[[loops]]
name = "L"
pv = "L.pv"
op = "L.op"
sp = "L.sp"
model = "G"
controller = "C"

[models.G]
type = "discrete_tf"
num = [0.33]
den = [1.0, -0.67]
delay = 4

[controllers.C]
type = "discrete_tf"
num = [0.7, -0.47]
den = [0.33, -0.10, 0.0, 0.0, -0.23]
"#,
    )
    .unwrap();
    let check = |case: Case, seed: u64, structure: Option<Structure>| {
        let (r, y, u) = simulate_after(case, seed, 1500);
        let mut log = RawLog::default();
        for (tag, x, at) in [("L.sp", &r, 40.0), ("L.op", &u, VALVE_OFFSET), ("L.pv", &y, 40.0)] {
            let mut s = TagSeries::new(tag);
            for (k, v) in x.iter().enumerate() {
                s.push(T0 + k as i64 * SEC, at + v, Quality::Good);
            }
            log.series.push(s);
        }
        log.normalise();
        let frame = TagFrame::align(&log, &AlignOptions::default()).unwrap();
        let mut o = ValidationOptions::default();
        o.reference = Some(0..1000);
        o.sigma_reference = Some(1000..1900);
        o.divergence.structure = structure;
        let rep = analyse(&frame, &plant, &[], &[Method::Divergence], &o).unwrap();
        let lp = rep.loops.into_iter().next().unwrap();
        assert!(lp.skipped.is_empty(), "{:?}", lp.skipped);
        // The same deviations with u rebuilt from rest, as before the log's
        // u started the rebuild: what the test above guards against.
        let y0 = y[..1000].iter().sum::<f64>() / 1000.0;
        let (r, y): (Vec<f64>, Vec<f64>) = r.iter().zip(&y).map(|(r, y)| (r - y0, y - y0)).unzip();
        let mut d = DivergenceOptions::default().with_reference_periods(0..1000, 1000..1900);
        d.target_from_reference = Some(true);
        d.orders = lp.divergence.as_ref().map(|x| x.orders);
        let rest = structure.is_none().then(|| run(&r, &y, Some(&controller()), None, &d).unwrap().verdict);
        (lp.divergence.unwrap(), rest)
    };
    let mut from_rest_wrong = Vec::new();
    for seed in [1, 2, 3] {
        for (name, case, expect) in [
            ("1 no change", NO_CHANGE, Some(Verdict::NoChange)),
            ("2(1) Kp 0.40", KP_040, None),
            ("2(2) Kp 0.56", KP_056, Some(Verdict::PlantChange)),
            ("3 λ 0.97", LAMBDA_097, Some(Verdict::DisturbanceChange)),
            ("4 Kp 0.56, λ 0.97", BOTH, Some(Verdict::PlantChange)),
            ("5.6.2 stiction", STICKY, Some(Verdict::PlantChange)),
        ] {
            let (rep, rest) = check(case, seed, None);
            if let (Some(v), Some(r)) = (expect, rest)
                && r != v
            {
                from_rest_wrong.push(format!("{name} seed {seed}: {r:?}"));
            }
            let what = format!("steady start, case {name}, seed {seed}: {}", summary(&rep));
            assert_eq!(rep.structure, Structure::KnownController);
            if let Some(v) = expect {
                assert_eq!(rep.verdict, v, "{what}");
            }
            for a in &rep.algorithms {
                assert!(a.alarms.iter().all(|x| x.start_sample >= CHANGE), "{what}: alarm before the change");
            }
        }
        let (rep, _) = check(KP_040, seed, Some(Structure::ClosedLoop));
        assert_eq!(rep.verdict, Verdict::NoChange, "steady start, case 2(1), {{r, y}}, seed {seed}: {}", summary(&rep));
    }
    // Printed, not asserted: on these logs the rebuild from rest happens to
    // read the same (the BJ noise model absorbs the offset here).
    println!("u rebuilt from rest misreads: {from_rest_wrong:?}");
}
