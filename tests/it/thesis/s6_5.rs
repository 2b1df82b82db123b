//! §6.5.4, Table 6.1: the FM index of modelling errors in a PI loop on a
//! FOPDT process, with RMQI (Eq. 6.41) and the variance bounds of Theorem
//! 6.2 beside the measured Var(e)/Var(d).
//!
//! Ĝ = 1.7021 e^{−7.81s}/(70s + 1), C = 2.78 + 0.03967/s, true
//! G = (K + ΔK) e^{−(d + Δd)s}/((τ + Δτ)s + 1) (ΔK additive, errata).
//! Set-up (our choices; the thesis gives none): regulatory, no set-point
//! change; white noise a ~ N(0, 1) enters at the output (N = 1), one value
//! per 1-s sample; sampling period T = 1 s; 40 000 samples; the loop is
//! continuous (a digital PI at 1 s makes the last row unstable: its
//! continuous phase margin is 1.7°), simulated with a 0.05-s step and
//! sampled; ŷ = Ĝu with the triangle-hold equivalent of Ĝ at 1 s; G_Δ by AR
//! with the order chosen by BIC among 1 … 24; FM integrated over
//! f ∈ [0, ½] cycles/sample. Numbers are in docs/validation.md.

use std::sync::OnceLock;

use crate::common::closed_loop::{ContinuousLoop, Run, gaussian};
use forensics::diag::validation::fm::{FmInputs, FmOptions, FmReport, FmVerdict, fm_index, run};
use forensics::model::continuous::{ContinuousTf, Hold};
use forensics::model::freq;
use forensics::model::poly::c64;
use forensics::model::tf::Tf;
use forensics::plant::Controller;

const N: usize = 40_000;
const K: f64 = 1.7021;
const DEAD: f64 = 7.81;
const TAU: f64 = 70.0;

/// Table 6.1: (ΔK, Δd, Δτ, the thesis's FM).
const ROWS: [(f64, f64, f64, f64); 5] =
    [(0.0, 0.0, 0.0, 0.00283), (0.0, 2.0, 0.0, 0.0253), (1.3, 0.0, 0.0, 0.0263), (1.3, 2.0, 0.0, 0.0439), (1.2, 2.0, -20.0, 0.0637)];

fn controller() -> ContinuousTf {
    ContinuousTf::new(vec![2.78, 0.03967], vec![1.0, 0.0], 0.0).unwrap()
}

fn g_hat() -> ContinuousTf {
    ContinuousTf::fopdt(K, TAU, DEAD).unwrap()
}

/// 1/G_Δ = 1 + QΔ_a of the continuous models at ω rad/s (= rad/sample at T = 1 s).
fn inv_g_delta(g: &ContinuousTf) -> impl Fn(f64) -> c64 {
    let (gh, c, g) = (g_hat(), controller(), g.clone());
    move |w: f64| {
        let w = w.max(1e-9);
        let one = c64::new(1.0, 0.0);
        let q = one / (one / c.freq_response(w) + gh.freq_response(w));
        one + q * (g.freq_response(w) - gh.freq_response(w))
    }
}

struct Row {
    report: FmReport,
    exact: f64,
}

fn simulate(g: &ContinuousTf, dead: impl Fn(usize) -> f64, gain: impl Fn(usize) -> f64, seed: u64, n: usize) -> Run {
    let lp = ContinuousLoop { rational: g.with_dead_time(0.0), controller: controller(), period_s: 1.0, substeps: 20 };
    lp.run(&vec![0.0; n], &gaussian(n, 1.0, seed), dead, gain)
}

fn row(i: usize) -> &'static Row {
    static CELLS: [OnceLock<Row>; 5] = [OnceLock::new(), OnceLock::new(), OnceLock::new(), OnceLock::new(), OnceLock::new()];
    CELLS[i].get_or_init(|| {
        let (dk, dd, dt, _) = ROWS[i];
        let g = ContinuousTf::fopdt(K + dk, TAU + dt, DEAD + dd).unwrap();
        let data = simulate(&g, |_| DEAD + dd, |_| 1.0, 654, N);
        let g_tri = g_hat().discretise(1.0, Hold::Triangle).unwrap();
        let n_model = Tf::gain(1.0);
        let truth = inv_g_delta(&g);
        let inputs = FmInputs {
            u: &data.u,
            y: &data.y,
            g_hat: &g_tri,
            noise_model: Some(&n_model),
            benchmark_fm: None,
            disturbance: Some(&data.d),
            true_inv_g_delta: Some(&truth),
        };
        // BIC over AR orders 1 … 24 (the default goes to 64; lowered to keep the debug-build test short).
        let opts = FmOptions::default().with_window(None, 1).with_max_ar_order(24);
        let report = run(&inputs, &opts).unwrap();
        Row { exact: fm_index(&truth, 4097), report }
    })
}

fn describe(i: usize) -> String {
    let (dk, dd, dt, thesis) = ROWS[i];
    let r = row(i);
    let v = &r.report.variance;
    format!(
        "ΔK = {dk}, Δd = {dd}, Δτ = {dt}: FM {:.4} (AR({}) by BIC), exact {:.4}, thesis {thesis}; Var(e)/Var(d) {:.4}, Eq. 6.17 bounds from the models [{:.4}, {:.4}], ‖QΔa‖∞ = {:.3}",
        r.report.fm,
        r.report.ar_order,
        r.exact,
        v.measured_ratio.unwrap(),
        v.from_models.unwrap().lower_6_17,
        v.from_models.unwrap().upper_6_17,
        v.from_models.unwrap().hinf_q_delta_a,
    )
}

#[test]
fn table_6_1_ordering() {
    let fm: Vec<f64> = (0..5).map(|i| row(i).report.fm).collect();
    for i in 0..5 {
        println!("{}", describe(i));
    }
    // "No modelling error" is at the estimation-noise floor, far below the rest.
    assert!(fm[0] < 0.006 && fm[0] < 0.25 * fm[1].min(fm[2]), "{fm:?}");
    // Δd = 2 and ΔK = 1.3 are nearly equal in the thesis (0.0253, 0.0263): only both above
    // "none" and below the combined error is asserted for them.
    assert!(fm[1].max(fm[2]) < fm[3] && fm[3] < fm[4], "{fm:?}");
    // The identified FM follows the exact one.
    for i in 1..5 {
        let r = row(i);
        assert!((r.report.fm - r.exact).abs() < 0.2 * r.exact + 0.003, "row {i}: {} vs exact {}", r.report.fm, r.exact);
    }
}

#[test]
fn table_6_1_exact_fm_is_the_thesis_value() {
    // The exact G_Δ with FM over f ∈ [0, ½] reproduces the printed values within 15 % (row 3: 10 %).
    for (i, &(dk, dd, dt, thesis)) in ROWS.iter().enumerate().skip(1) {
        let g = ContinuousTf::fopdt(K + dk, TAU + dt, DEAD + dd).unwrap();
        let exact = fm_index(inv_g_delta(&g), 4097);
        println!("row {i}: exact FM {exact:.4}, thesis {thesis}");
        assert!((exact - thesis).abs() < 0.15 * thesis, "row {i}: {exact} vs {thesis}");
    }
    // Why the loop is simulated as continuous: the last row's phase margin is
    // under 2°, and a digital PI at T = 1 s (backward Euler) with the ZOH plant
    // makes that loop unstable.
    let (dk, dd, dt, _) = ROWS[4];
    let g = ContinuousTf::fopdt(K + dk, TAU + dt, DEAD + dd).unwrap();
    let c = controller();
    let pm = freq::phase_margin(|w| g.freq_response(w) * c.freq_response(w), &freq::log_grid_between(1e-3, 3.0, 3000));
    let c_d = Controller::Pid { kc: 2.78, ti_s: Some(2.78 / 0.03967), td_s: 0.0 }.discretise(1.0).unwrap();
    let radius = Tf::sensitivity(&g.zoh(1.0).unwrap(), &c_d).spectral_radius().unwrap();
    println!(
        "last row: continuous phase margin {:.2}°, digital loop at 1 s: spectral radius {radius:.4}",
        pm[0].phase_margin_rad.to_degrees()
    );
    assert!(pm.len() == 1 && pm[0].phase_margin_rad > 0.0 && pm[0].phase_margin_rad.to_degrees() < 2.0);
    assert!(radius > 1.0);
}

#[test]
fn variance_ratio_lies_within_theorem_6_2_bounds() {
    for i in (0..5).rev() {
        let v = &row(i).report.variance;
        let ratio = v.measured_ratio.unwrap();
        let (m, id) = (v.from_models.unwrap(), v.from_identified.unwrap());
        println!(
            "row {i}: Var(e)/Var(d) = {ratio:.4}; models: h = {:.3}, 6.14 [{:.4}, {:?}], 6.17 [{:.4}, {:.4}]; identified: h = {:.3}, 6.17 [{:.4}, {:.4}]",
            m.hinf_q_delta_a, m.lower_6_14, m.upper_6_14, m.lower_6_17, m.upper_6_17, id.hinf_q_delta_a, id.lower_6_17, id.upper_6_17
        );
        if i == 0 {
            // No modelling error: the bounds collapse to 1; e ≈ d up to the hold approximation.
            assert!((ratio - 1.0).abs() < 0.01 && m.hinf_q_delta_a < 1e-9);
        } else {
            assert!(m.contains(ratio), "row {i}: {ratio} outside {m:?}");
        }
        assert!(id.contains(ratio), "row {i}: {ratio} outside the identified bounds {id:?}");
    }
}

#[test]
fn rmqi_against_a_benchmark() {
    // A benchmark against itself: 1.
    let b = row(1).report.fm;
    assert_eq!(b / row(1).report.fm, 1.0);
    // Benchmark = no modelling error: RMQI ≪ 1 for every error row.
    for i in 1..5 {
        let rmqi = row(0).report.fm / row(i).report.fm;
        println!("row {i}: RMQI against the no-error benchmark {rmqi:.3}");
        assert!(rmqi < 0.25);
    }
    // Benchmark = Δd = 2: the larger errors below 1.
    for i in 3..5 {
        assert!(row(1).report.fm / row(i).report.fm < 0.75);
    }
}

#[test]
fn rmqi_windows_alarm_after_a_process_change() {
    // 8 192-sample windows, AR(16): a benchmark record of the same length with no
    // error, then a record whose process changes at 20 000 s to ΔK = 1.3, Δd = 2.
    let opts = FmOptions::default().with_ar_order(Some(16)).with_window(Some(8192), 2048);
    let g_tri = g_hat().discretise(1.0, Hold::Triangle).unwrap();
    let n_model = Tf::gain(1.0);
    let bench = simulate(&g_hat(), |_| DEAD, |_| 1.0, 99, 8192);
    let bopts = opts.clone().with_window(None, 1);
    let inputs = FmInputs {
        u: &bench.u,
        y: &bench.y,
        g_hat: &g_tri,
        noise_model: Some(&n_model),
        benchmark_fm: None,
        disturbance: None,
        true_inv_g_delta: None,
    };
    let fm_b = run(&inputs, &bopts).unwrap().fm;
    // Same rational part up to the gain: (K + 1.3)/K at the plant input, the dead time 2 s longer.
    let change = 20_000;
    let data =
        simulate(&g_hat(), |k| if k >= change { DEAD + 2.0 } else { DEAD }, |k| if k >= change { (K + 1.3) / K } else { 1.0 }, 98, N);
    let inputs = FmInputs { u: &data.u, y: &data.y, benchmark_fm: Some(fm_b), ..inputs };
    let rep = run(&inputs, &opts).unwrap();
    for w in &rep.windows {
        println!("window {}–{}: FM {:.4}, RMQI {:.3}", w.start_sample, w.end_sample, w.fm.unwrap(), w.rmqi.unwrap());
    }
    println!(
        "benchmark FM {fm_b:.4}; alarms {:?}; record FM {:.4}, RMQI {:.3}, verdict {:?}",
        rep.alarms,
        rep.fm,
        rep.rmqi.unwrap(),
        rep.verdict
    );
    let before: Vec<f64> = rep.windows.iter().filter(|w| w.end_sample < change).map(|w| w.rmqi.unwrap()).collect();
    let after: Vec<f64> = rep.windows.iter().filter(|w| w.start_sample >= change).map(|w| w.rmqi.unwrap()).collect();
    assert!(before.iter().all(|&r| r > 0.6 && r < 1.7), "{before:?}");
    assert!(after.iter().all(|&r| r < 0.5), "{after:?}");
    assert!(!rep.alarms.is_empty() && rep.alarms.iter().all(|a| a.start_sample >= change), "{:?}", rep.alarms);
    assert_eq!(rep.verdict, FmVerdict::ModellingError);
    let json = serde_json::to_value(&rep).unwrap();
    for key in ["method", "fm", "rmqi", "limit", "alarms", "verdict", "series", "inv_g_delta", "frequencies"] {
        assert!(!json[key].is_null(), "{key}");
    }
    assert_eq!(json["inv_g_delta"].as_array().unwrap().len(), json["frequencies"].as_array().unwrap().len());
    assert_eq!(json["series"][1]["name"], "rmqi");
}
