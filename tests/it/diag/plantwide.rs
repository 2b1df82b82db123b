//! Plant-wide oscillation diagnosis (§3.6) on closed-loop simulations the
//! analysis was not tuned on: the two-tank plant of the sample scenario with
//! the sticky valve moved to the tank-1 level loop (LC1), and the same plant
//! with no sticky valve but an aggressively tuned feed-flow loop (FC1). PC1
//! (an unrelated vessel) must stay out of both.
//!
//! What these simulations showed about the χ² categorisation (Eq. 2.13), and
//! why the product's default test kernel is not the thesis's: with the
//! triangular r = 1 kernel the test averages 3 periodogram ordinates and a
//! noise-only tag exceeds χ²₂(0.001) in ≈ 19 % of cases (docs/oscillation.md).
//! Here FC1.pv/op and PC1.pv/op are noise-only at the oscillation frequency,
//! with statistics of about 1–25 against 13.82 while the oscillating tags
//! have 10²–10⁴. One such false flag is enough to spoil the digraph step: a
//! flagged PC1 leaves no loop that reaches every oscillating loop; a flagged
//! FC1 leaves FC1 as the only candidate (LC1 cannot reach FC1). So
//! `PlantwideOptions::test_kernel` defaults to `TestKernel::Scaled` (Daniell,
//! m ≈ √n/15: 21 ordinates for 6 h at 1 s), which holds on every seed here;
//! [`thesis_test_kernel_rate`] measures the thesis kernel and checks that the
//! partial-cover fallback names LC1 when the false flag is PC1.

use std::path::Path;

use forensics::diag::nonlinearity::Verdict;
use forensics::diag::plantwide::{Diagnosis, OscillationReport, PlantwideOptions, Selection, TestKernel, analyse, default_columns};
use forensics::frame::{AlignOptions, TagFrame};
use forensics::plant::Plant;
use forensics::segment::Window;
use forensics::sim::{Scenario, SimOutput, run};

use crate::common::{bin, json, tmp};

/// 6 h at 1 s: the LC1 limit cycle (period ≈ 675 s) makes 32 cycles. At
/// 3 h (16 cycles, Fourier index 16, just beside the low-frequency ramp of
/// the TC1/LC1 random walks) the peak rule missed it for seed 1 (its rule 4
/// on the rough flanks); seeds 2–8 were found.
const STICKY_SAMPLES: usize = 21_600;
/// 3 h at 1 s: the aggressive FC1 cycle is ≈ 72 s, 150 cycles.
const AGGRESSIVE_SAMPLES: usize = 10_800;

/// FC1 as in the sample scenario but with a smooth valve.
const FC1_SMOOTH: &str = r#"model = { type = "fopdt", gain = 0.2, tau_s = 4.0, dead_s = 1.0 }
pid = { kc = 1.5, ti_s = 10.0 }
disturbances = [{ kind = "white", sigma = 0.015 }]"#;

/// LC1 with a sticky outlet valve, S = 4 %, J = 1 %.
///
/// Tried (seeds 1–6 or 1–8, 3 h unless said):
/// - the sample's LC1 tuning (kc = −2, Ti = 120 s) with S = 4 %: without a
///   set-point change nothing happens (the level sits at equilibrium, the
///   integral of the noise never travels S); with a 2 % step the cycle is
///   ≈ 880 s, 12 cycles in 3 h, and the envelope peak (k = 12) is rejected
///   beside the ramp. Ti = 60 s gives ≈ 650–700 s;
/// - S = 3 % (Ti = 40 or 60 s) or S = 5 %: the period wanders (the truth's
///   regularity 0.7–5.5, periods 580–2000 s) and the peak is usually lost;
/// - kc = −3 … −4 with Ti = 30 … 60 s: faster cycles (240–430 s) but so
///   regular and harmonic-rich that bic² is high everywhere, NLI ≈ 0 and
///   the loop is judged linear (NGI ≈ 0.83, NLI 0.000–0.02) in most seeds;
/// - pv noise σ = 0.05 (the sample's) makes op move ≈ 0.14 %/sample and the
///   slips random (regularity 2–40); σ = 0.02 gives 15–150 with the slow
///   load walk σ = 0.0002 (a faster walk wanders the period, see the sample
///   scenario).
///
/// What holds (6 h, test kernel Daniell m = 5 or 10): seeds 1–8 all found at 675–800 s,
/// LC1 stiction with apparent stiction 3.0–3.4 %, NGI 0.19–0.42, NLI
/// 0.09–0.30; oscillating loops LC1, LC2, TC1; digraph candidates LC1, FC1.
const LC1_STICKY: &str = r#"model = { type = "fopdt", gain = -1.0, tau_s = 120.0 }
pid = { kc = -2.0, ti_s = 60.0 }
stiction = { s = 4.0, j = 1.0 }
disturbances = [{ kind = "white", sigma = 0.02 }, { kind = "random_walk", sigma = 0.0002 }]
sp_changes = [{ at_s = 600.0, value = 52.0 }]"#;

/// FC1 tuned near its stability limit: dead time 20 s = τ, ultimate
/// (P-only) gain ≈ 11, here kc = 9 with Ti = 40 s. A lightly damped linear
/// loop excited by noise: a ≈ 72 s oscillation that reaches LC1 and, through
/// LC1's valve, LC2 and TC1. (kc = 7 was too damped: no peak in 2 of 3
/// seeds; kc = 8.5–10 all oscillate at 68–73 s.)
const FC1_AGGRESSIVE: &str = r#"model = { type = "fopdt", gain = 0.2, tau_s = 20.0, dead_s = 20.0 }
pid = { kc = 9.0, ti_s = 40.0 }
disturbances = [{ kind = "white", sigma = 0.015 }, { kind = "random_walk", sigma = 0.0002 }]"#;

/// LC1 as in the sample scenario.
const LC1_SMOOTH: &str = r#"model = { type = "fopdt", gain = -1.0, tau_s = 120.0 }
pid = { kc = -2.0, ti_s = 120.0 }
disturbances = [{ kind = "white", sigma = 0.05 }]"#;

/// The two-tank plant of sample-logs/plant-oscillation.scenario.toml
/// (without MPC and faults) with the given FC1 and LC1.
fn scenario(seed: u64, samples: usize, fc1: &str, lc1: &str) -> Scenario {
    let text = format!(
        r#"
name = "two-tank-variant"
seed = {seed}
start = "2024-05-06T00:00:00Z"
period_s = 1.0
samples = {samples}
decimals = 3

[[loops]]
name = "FC1"
unit = "tank1"
pv_range = [0.0, 20.0]
pv0 = 10.0
op0 = 50.0
{fc1}

[[loops]]
name = "LC1"
unit = "tank1"
pv_range = [0.0, 100.0]
pv0 = 50.0
op0 = 50.0
{lc1}

[[loops]]
name = "LC2"
unit = "tank2"
pv_range = [0.0, 100.0]
pv0 = 50.0
op0 = 50.0
model = {{ type = "fopdt", gain = -1.5, tau_s = 100.0 }}
pid = {{ kc = -1.5, ti_s = 120.0 }}
disturbances = [{{ kind = "white", sigma = 0.05 }}]

[[loops]]
name = "TC1"
unit = "tank2"
pv_range = [20.0, 90.0]
pv0 = 60.0
op0 = 45.0
model = {{ type = "fopdt", gain = 0.4, tau_s = 180.0, dead_s = 15.0 }}
pid = {{ kc = 2.5, ti_s = 150.0 }}
disturbances = [{{ kind = "white", sigma = 0.03 }}, {{ kind = "random_walk", sigma = 0.002 }}]

[[loops]]
name = "PC1"
unit = "storage"
pv_range = [0.0, 3.0]
pv0 = 1.2
op0 = 40.0
model = {{ type = "fopdt", gain = 0.01, tau_s = 20.0, dead_s = 2.0 }}
pid = {{ kc = 20.0, ti_s = 25.0 }}
disturbances = [{{ kind = "white", sigma = 0.002, den = [1.0, -0.8] }}, {{ kind = "random_walk", sigma = 0.0003 }}]

[[couplings]]
from = "FC1.pv"
to = "LC1"
model = {{ type = "fopdt", gain = 10.0, tau_s = 120.0 }}

[[couplings]]
from = "LC1.op"
to = "LC2"
model = {{ type = "fopdt", gain = 1.5, tau_s = 100.0 }}

[[couplings]]
from = "LC1.op"
to = "TC1"
model = {{ type = "fopdt", gain = -0.6, tau_s = 90.0, dead_s = 5.0 }}
"#
    );
    Scenario::parse(&text).unwrap()
}

fn sticky_lc1(seed: u64) -> SimOutput {
    run(&scenario(seed, STICKY_SAMPLES, FC1_SMOOTH, LC1_STICKY)).unwrap()
}

fn aggressive_fc1(seed: u64) -> SimOutput {
    run(&scenario(seed, AGGRESSIVE_SAMPLES, FC1_AGGRESSIVE, LC1_SMOOTH)).unwrap()
}

/// The whole log as one window, the default tags, as the CLI does.
fn report(out: &SimOutput, o: &PlantwideOptions) -> OscillationReport {
    let mut a = AlignOptions::default();
    a.period_ns = Some(1_000_000_000);
    let frame = TagFrame::align(&out.log, &a).unwrap();
    let plant = Plant::from_file(out.plant.clone()).unwrap();
    let sel = Selection {
        columns: default_columns(&frame, Some(&plant)),
        windows: vec![Window { start: 0, end: frame.len, label: "0".into() }],
        windowing: None,
    };
    analyse(&frame, Some(&plant), &sel, o, &mut |_| ()).unwrap()
}

fn summary(r: &OscillationReport) -> String {
    let mut s = String::new();
    for d in &r.diagnosis {
        let ranking: Vec<String> = d.ranking.iter().map(|l| format!("{}:{:?}", l.name, l.verdict)).collect();
        s += &format!(
            "#{} {:.0} s loops {:?} digraph {:?} ranking {:?} root {:?}\n",
            d.rank, d.period_s, d.oscillating_loops, d.digraph_candidates, ranking, d.root_cause
        );
    }
    for l in &r.loops {
        s += &format!(
            "  {} {:?} NGI {:?} NLI {:?} apparent stiction {:?} %\n",
            l.name, l.result.verdict, l.result.ngi, l.result.nli, l.result.apparent_stiction_pct
        );
    }
    s
}

fn has(xs: &[String], x: &str) -> bool {
    xs.iter().any(|y| y == x)
}

/// PC1 takes no part in the diagnosis of any oscillation (case 3).
fn assert_pc1_stays_out(r: &OscillationReport, what: &str) {
    for d in &r.diagnosis {
        assert!(!has(&d.oscillating_loops, "PC1"), "{what}: PC1 oscillating in #{}\n{}", d.rank, summary(r));
        assert!(!has(&d.digraph_candidates, "PC1"), "{what}: PC1 a candidate in #{}\n{}", d.rank, summary(r));
        assert!(d.ranking.iter().all(|l| l.name != "PC1"), "{what}: PC1 ranked in #{}\n{}", d.rank, summary(r));
    }
    assert!(!has(&r.root_cause_candidates, "PC1"), "{what}\n{}", summary(r));
    // Not asserted linear: its coloured noise and load walk can pass the
    // NGI limit (0.001) by a hair (sticky LC1 seed 2: NGI 0.0038, judged
    // nonlinear, no ellipse). It must never look like a sticky valve.
    let pc1 = r.loops.iter().find(|l| l.name == "PC1").unwrap();
    assert_ne!(pc1.result.verdict, Verdict::Stiction, "{what}: {}", pc1.result.reason);
}

/// Case 1: the strongest oscillation is LC1's limit cycle, with LC1 named.
fn check_sticky(r: &OscillationReport) -> Result<&Diagnosis, String> {
    let d = r.diagnosis.first().ok_or("no oscillation found")?;
    let ok = (600.0..=850.0).contains(&d.period_s)
        && ["LC1", "LC2", "TC1"].iter().all(|l| has(&d.oscillating_loops, l))
        && !has(&d.oscillating_loops, "PC1")
        && !has(&d.oscillating_loops, "FC1")
        && has(&d.digraph_candidates, "LC1")
        && d.root_cause.as_deref() == Some("LC1")
        && d.ranking[0].name == "LC1"
        && d.ranking[0].verdict == Verdict::Stiction;
    if ok { Ok(d) } else { Err(summary(r)) }
}

#[test]
fn sticky_level_valve_is_the_root_cause_on_three_seeds() {
    for seed in 1..=3 {
        let out = sticky_lc1(seed);
        assert_eq!(out.truth.stiction.len(), 1);
        assert_eq!(out.truth.stiction[0].loop_name, "LC1");
        assert_eq!(out.truth.stiction[0].reaches, ["LC2", "TC1"]);
        let r = report(&out, &PlantwideOptions::default());
        eprintln!("seed {seed}:\n{}", summary(&r));
        let d = check_sticky(&r).unwrap_or_else(|e| panic!("seed {seed}:\n{e}"));
        // LC1 and FC1 both reach LC1, LC2 and TC1 (§3.5.2); only LC1 sticks,
        // and FC1 does not oscillate: the digraph allows it, the data do not.
        assert_eq!(d.digraph_candidates, ["LC1"], "{:?}", d.digraph_candidates);
        assert_eq!(d.upstream_not_oscillating, ["FC1"], "{:?}", d.upstream_not_oscillating);
        assert_eq!(r.root_cause_candidates[0], "LC1");
        let lc1 = &d.ranking[0];
        assert!(lc1.digraph_candidate && lc1.oscillating);
        // Apparent stiction of the order of S = 4 % (measured 3.0–3.4 %).
        let s = lc1.apparent_stiction_pct.expect("measured");
        assert!((2.0..=6.0).contains(&s), "seed {seed}: apparent stiction {s} %");
        // FC1 is not reached: linear. LC2 and TC1 carry the non-sinusoidal
        // wave and may look nonlinear, even sticky (seed 3: LC2 "stiction",
        // its pv–op an ellipse from the phase lag): the digraph is what
        // keeps them from being named.
        assert_eq!(r.loops.iter().find(|x| x.name == "FC1").unwrap().result.verdict, Verdict::Linear, "seed {seed}");
        let conclusion = d.reasoning.last().unwrap();
        assert!(conclusion.starts_with("Conclusion: LC1 is the most likely root cause: a sticky valve"), "{conclusion}");
        for x in r.loops.iter().flat_map(|l| [l.result.ngi, l.result.nli, l.result.apparent_stiction_pct]).flatten() {
            assert!(x.is_finite());
        }
        assert_pc1_stays_out(&r, &format!("sticky LC1, seed {seed}"));
    }
}

/// The same three simulations with the thesis's own test kernel (r = 1):
/// measured 2 of 3 named LC1 through a full digraph cover, before the
/// partial-cover fallback (seed 3: PC1.pv flagged at 675 s with a statistic
/// just above 13.82 and OCI ≈ 0, so no loop reached every oscillating loop).
/// Over seeds 1–6 it was 4 of 6 (seed 4: FC1 flagged, FC1 the only
/// candidate, linear: no root cause named). The spectral part and LC1's
/// stiction verdict hold on every seed; what fails is always one spurious
/// loop that LC1 cannot reach. With the fallback, a spurious PC1 no longer
/// hides LC1: LC1 reaches all but PC1 and is named, PC1 listed unexplained.
#[test]
fn thesis_test_kernel_rate() {
    let mut o = PlantwideOptions::default();
    o.test_kernel = TestKernel::Thesis;
    let mut ok = 0;
    for seed in 1..=3 {
        let r = report(&sticky_lc1(seed), &o);
        match check_sticky(&r) {
            Ok(_) => ok += 1,
            Err(e) => {
                eprintln!("seed {seed} (thesis test kernel):\n{e}");
                let d = &r.diagnosis[0];
                assert!(["LC1", "LC2", "TC1"].iter().all(|l| has(&d.oscillating_loops, l)), "seed {seed}: {e}");
                let lc1 = r.loops.iter().find(|l| l.name == "LC1").unwrap();
                assert_eq!(lc1.result.verdict, Verdict::Stiction, "seed {seed}");
                if has(&d.oscillating_loops, "PC1") {
                    assert!(d.digraph_candidates.is_empty(), "seed {seed}: {e}");
                    assert_eq!(d.partial_candidates, ["FC1", "LC1"], "seed {seed}: {e}");
                    assert_eq!(d.unexplained_loops, ["PC1"], "seed {seed}: {e}");
                    assert_eq!(d.root_cause.as_deref(), Some("LC1"), "seed {seed}: the fallback names LC1\n{e}");
                    ok += 1;
                } else {
                    assert!(has(&d.oscillating_loops, "FC1"), "seed {seed}: {e}");
                }
            }
        }
    }
    assert_eq!(ok, 3, "thesis test kernel with the partial-cover fallback: {ok} of 3 seeds");
}

#[test]
fn aggressive_linear_loop_has_no_root_cause() {
    let out = aggressive_fc1(1);
    assert!(out.truth.stiction.is_empty());
    let r = report(&out, &PlantwideOptions::default());
    eprintln!("{}", summary(&r));
    let d = r.diagnosis.first().unwrap_or_else(|| panic!("no oscillation\n{}", summary(&r)));
    assert!((55.0..=90.0).contains(&d.period_s), "period {}", d.period_s);
    // Found in FC1 and carried downstream.
    assert!(has(&d.oscillating_loops, "FC1") && has(&d.oscillating_loops, "LC1"), "{}", summary(&r));
    assert!(d.oscillating_loops.len() >= 3, "{}", summary(&r));
    assert_eq!(d.digraph_candidates, ["FC1"], "{}", summary(&r));
    let fc1 = r.loops.iter().find(|l| l.name == "FC1").unwrap();
    assert_eq!(fc1.result.verdict, Verdict::Linear, "{}", fc1.result.reason);
    assert!(r.loops.iter().all(|l| l.result.verdict == Verdict::Linear), "{}", summary(&r));
    assert_eq!(d.root_cause, None);
    assert!(r.diagnosis.iter().all(|d| d.root_cause.is_none()));
    assert_eq!(d.ranking[0].name, "FC1");
    assert!(d.ranking[0].digraph_candidate);
    assert_eq!(r.root_cause_candidates, ["FC1"]);
    let conclusion = d.reasoning.last().unwrap();
    assert!(conclusion.contains("no loop shows the nonlinearity of a root cause"), "{conclusion}");
    assert!(conclusion.contains("most likely first: FC1."), "{conclusion}");
    assert!(conclusion.contains("Check their tuning"), "{conclusion}");
    assert!(d.reasoning.iter().any(|s| s.contains("only FC1 can reach every oscillating loop")), "{:?}", d.reasoning);
    assert_pc1_stays_out(&r, "aggressive FC1");
}

/// Write a simulation as MCAP with its plant file.
fn write_sim(dir: &Path, name: &str, out: &SimOutput) -> (std::path::PathBuf, std::path::PathBuf) {
    let log = dir.join(format!("{name}.mcap"));
    forensics::source::write(&log, &out.log, forensics::source::Format::Mcap).unwrap();
    let plant = dir.join(format!("{name}.plant.toml"));
    std::fs::write(&plant, Plant::from_file(out.plant.clone()).unwrap().to_toml()).unwrap();
    (log, plant)
}

/// Through the real binary, with its default options (the thesis's test
/// kernel): seed 1 is one of the seeds it gets right (see
/// [`default_kernel_success_rate`]).
#[test]
fn binary_names_the_sticky_level_valve() {
    let dir = tmp();
    let (log, plant) = write_sim(dir.path(), "sticky-lc1", &sticky_lc1(1));
    let out = bin().arg("oscillation").arg(&log).arg("--plant").arg(&plant).arg("--json").output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v = json(&out);
    assert_eq!(v["root_cause_candidates"][0], "LC1", "{:#}", v["diagnosis"][0]);
    assert_eq!(v["diagnosis"][0]["root_cause"], "LC1", "{:#}", v["diagnosis"][0]);
    let lc1 = v["loops"].as_array().unwrap().iter().find(|l| l["loop"] == "LC1").unwrap();
    assert_eq!(lc1["verdict"], "stiction");
    let osc: Vec<&str> = v["diagnosis"][0]["oscillating_loops"].as_array().unwrap().iter().map(|x| x.as_str().unwrap()).collect();
    assert!(!osc.contains(&"PC1") && osc.contains(&"LC2") && osc.contains(&"TC1"), "{osc:?}");

    let code = |log: &Path, plant: &Path| {
        bin()
            .arg("oscillation")
            .arg(log)
            .arg("--plant")
            .arg(plant)
            .args(["--fail-on", "stiction", "--quiet"])
            .output()
            .unwrap()
            .status
            .code()
    };
    assert_eq!(code(&log, &plant), Some(1), "sticky LC1: --fail-on stiction");
    let (log2, plant2) = write_sim(dir.path(), "aggressive-fc1", &aggressive_fc1(1));
    assert_eq!(code(&log2, &plant2), Some(0), "no sticky valve: --fail-on stiction");
}
