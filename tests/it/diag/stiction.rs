//! The valve-stiction assessment: the simulated benchmark's floor, every
//! real labelled loop judged, and the sample logs' sticky valves.
//!
//! `cargo test --locked --test it diag::stiction -- --nocapture` prints
//! the figures of docs/stiction.md (the real loops' balanced accuracy is a
//! development figure: nothing is tuned to it).

use std::path::PathBuf;

use forensics::diag::stiction::{Likelihood, LoopSeries, Method, MethodVerdict, StictionAssessment, StictionOptions, assess};
use forensics::frame::{AlignOptions, TagFrame};
use forensics::plant::Plant;
use forensics::sim::stiction_bench::{Case, SIZE, simulate};
use forensics::sim::stiction_oracle::twin_ratios;
use forensics::source::{self, ReadOptions};
use rayon::prelude::*;

/// Every third case of the benchmark (200 of 600, both classes, every
/// confounder and record length): the full set is the example
/// `stiction_bench` (docs/stiction.md).
fn subset() -> Vec<usize> {
    (0..SIZE).step_by(3).collect()
}

fn balanced_accuracy(truth_says: &[(bool, bool)]) -> f64 {
    let rate = |class: bool| {
        let g: Vec<_> = truth_says.iter().filter(|t| t.0 == class).collect();
        g.iter().filter(|t| t.1 == class).count() as f64 / g.len().max(1) as f64
    };
    (rate(true) + rate(false)) / 2.0
}

#[test]
fn simulated_benchmark_combined_balanced_accuracy_floor() {
    let o = StictionOptions::default();
    let rows: Vec<(Case, StictionAssessment)> = subset()
        .into_par_iter()
        .map(|id| {
            let c = Case::generate(id);
            let r = simulate(&c);
            let a = assess(&r.input(), &o);
            (c, a)
        })
        .collect();
    let combined: Vec<(bool, bool)> = rows.iter().map(|(c, a)| (c.sticky, a.verdict.flags_stiction())).collect();
    let ba = balanced_accuracy(&combined);
    for m in Method::ALL {
        let votes: Vec<(bool, bool)> = rows
            .iter()
            .filter_map(|(c, a)| {
                a.method(m)
                    .filter(|r| matches!(r.verdict, MethodVerdict::Stiction | MethodVerdict::NoStiction))
                    .map(|r| (c.sticky, r.verdict == MethodVerdict::Stiction))
            })
            .collect();
        println!("{:<20} decided {:>3} of {}: balanced accuracy {:.3}", m.label(), votes.len(), rows.len(), balanced_accuracy(&votes));
    }
    let wrong: Vec<String> = rows
        .iter()
        .filter(|(c, a)| c.sticky != a.verdict.flags_stiction())
        .map(|(c, a)| format!("case {} ({:?}, sticky {}): {:?} P {:.2}", c.id, c.confounder, c.sticky, a.verdict, a.probability))
        .collect();
    println!("combined balanced accuracy {ba:.3} on {} cases; wrong:\n  {}", rows.len(), wrong.join("\n  "));
    // The target is 0.95; this floor guards the figure measured today (docs/stiction.md).
    assert!(ba >= 0.80, "combined balanced accuracy {ba:.3} < 0.80");
    for (_, a) in &rows {
        assert!(a.probability.is_finite() && (0.0..=1.0).contains(&a.probability));
        assert!(!a.reasoning.is_empty());
    }
}

/// The benchmark's ceiling (docs/stiction.md): the oracle that knows all
/// the simulator drew but the valve separates the sticky cases of the floor
/// test's subset from their free twins. Were it to fail, the benchmark
/// itself (not a method) would have lost the information the floor needs.
#[test]
fn simulated_benchmark_sticky_valves_are_separable_by_the_oracle() {
    let pairs: Vec<(usize, (f64, f64))> =
        subset().into_par_iter().map(Case::generate).filter(|c| c.sticky).map(|c| (c.id, twin_ratios(&c).all)).collect();
    assert!(pairs.len() >= 80, "{} pairs", pairs.len());
    let right = pairs.iter().map(|p| usize::from(p.1.0 > 0.0) + usize::from(p.1.1 <= 0.0)).sum::<usize>();
    let ba = right as f64 / (2 * pairs.len()) as f64;
    let wrong: Vec<String> =
        pairs.iter().filter(|p| p.1.0 <= 0.0 || p.1.1 > 0.0).map(|p| format!("case {}: {:.1} / {:.1}", p.0, p.1.0, p.1.1)).collect();
    println!("oracle balanced accuracy {ba:.3} on {} pairs; wrong: {wrong:?}", pairs.len());
    assert!(pairs.iter().all(|p| p.1.0.is_finite() && p.1.1.is_finite()));
    assert!(ba >= 0.98, "the oracle's balanced accuracy {ba:.3} < 0.98: {wrong:?}");
}

fn real_loops_dir() -> Option<PathBuf> {
    let dir = std::env::var_os("FORENSICS_REAL_LOOPS")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/real-loops"));
    dir.join("labels.json").exists().then_some(dir)
}

const REAL_PLANT: &str = "[[loops]]\nname = \"L\"\npv = \"L.pv\"\nop = \"L.op\"\nsp = \"L.sp\"\nmode = \"L.mode\"\n";

#[test]
fn every_real_loop_is_judged() {
    let Some(dir) = real_loops_dir() else {
        println!("note: the real loops are not here (set FORENSICS_REAL_LOOPS); skipped");
        return;
    };
    let labels: serde_json::Map<String, serde_json::Value> =
        serde_json::from_str(&std::fs::read_to_string(dir.join("labels.json")).unwrap()).unwrap();
    let plant = Plant::parse(REAL_PLANT).unwrap();
    let lp = plant.find_loop("L").unwrap();
    let labels: Vec<(&String, &serde_json::Value)> = labels.iter().collect();
    let rows: Vec<(String, bool, StictionAssessment)> = labels
        .par_iter()
        .map(|&(name, label)| {
            let path = dir.join(format!("{name}.parquet"));
            let mut ro = ReadOptions::default();
            ro.sort = true; // two records repeat timestamps
            let log = source::read(&path, &ro).unwrap_or_else(|e| panic!("{name}: {e}"));
            // Aligned as the commands align it: tags stored on change held.
            let mut align = AlignOptions::default();
            align.hold_stored_on_change = true;
            align.state_tags = plant.file.state_tags();
            let frame = TagFrame::align(&log, &align).unwrap_or_else(|e| panic!("{name}: {e}"));
            let s = LoopSeries::from_frame(&frame, &plant, lp, 0..frame.len).unwrap();
            let a = assess(&s.input(), &StictionOptions::default());
            (name.clone(), label == "stiction", a)
        })
        .collect();
    let mut unjudged = Vec::new();
    for (name, _, a) in &rows {
        let graded = a.methods.iter().filter(|m| m.verdict != MethodVerdict::NotApplicable).count();
        if graded == 0 {
            unjudged.push(format!("{name}: {:?}", a.reasoning));
        }
        assert!(a.probability.is_finite() && a.confidence.is_finite(), "{name}");
    }
    assert!(unjudged.is_empty(), "records no method could judge:\n{}", unjudged.join("\n"));
    let pairs: Vec<(bool, bool)> = rows.iter().map(|r| (r.1, r.2.verdict.flags_stiction())).collect();
    let cannot = rows.iter().filter(|r| r.2.verdict == Likelihood::CannotTell).count();
    println!(
        "real loops (development figure, not tuned to): balanced accuracy {:.3} over {} records, cannot tell {cannot}",
        balanced_accuracy(&pairs),
        rows.len()
    );
    for m in Method::ALL {
        let votes: Vec<(bool, bool)> = rows
            .iter()
            .filter_map(|(_, t, a)| {
                a.method(m)
                    .filter(|r| matches!(r.verdict, MethodVerdict::Stiction | MethodVerdict::NoStiction))
                    .map(|r| (*t, r.verdict == MethodVerdict::Stiction))
            })
            .collect();
        println!("  {:<20} decided {:>2}: balanced accuracy {:.3}", m.label(), votes.len(), balanced_accuracy(&votes));
    }
}

/// A free flow valve on a long record: the Hammerstein fit's LR is
/// significant on a 1 % residual gain, but the band it places is a free
/// valve's resolution (S at most 0.2 % of travel), so its "yes" does not
/// count and the valve is not flagged; the same loop with a valve sticking
/// by 3 % still is.
#[test]
fn a_significant_but_tiny_band_is_not_stiction() {
    let sticky = Case { samples: 10_000, ..Case::example_sticky_flow(7) };
    let free = sticky.free_twin();
    let o = StictionOptions::default();
    let a = assess(&simulate(&free).input(), &o);
    let h = a.method(Method::Hammerstein).expect("the fit ran");
    assert_eq!(h.verdict, MethodVerdict::Inconclusive, "{}", h.reason);
    assert!(h.reason.contains("counted as inconclusive: S is at most"), "{}", h.reason);
    assert!(h.statistic.is_some_and(|lr| lr >= 20.0), "the LR alone would say yes: {}", h.reason);
    assert!(!a.verdict.flags_stiction(), "{:?}: {}", a.verdict, a.reasoning.join(" "));
    let b = assess(&simulate(&sticky).input(), &o);
    assert!(b.verdict.flags_stiction(), "{:?}: {}", b.verdict, b.reasoning.join(" "));
}

/// Slow sticky loops whose dead time (7.3 and 15.3 samples) is longer than
/// op's sensor path (the controller runs ten and five times per logged
/// sample): the Hammerstein fit compares its valve at its own delay with
/// op from a few samples before it, finds the valve, and its S lies near
/// the simulator's (docs/stiction.md). The same loops with a free valve
/// are not flagged.
#[test]
fn slow_sticky_loops_are_read_at_the_valves_own_delay() {
    use forensics::sim::stiction_bench::Valve;
    let o = StictionOptions::default();
    for id in [264, 501] {
        let case = Case::generate(id);
        let Valve::Stiction { s, .. } = case.valve else { panic!("case {id} is a Choudhury valve") };
        let a = assess(&simulate(&case).input(), &o);
        let h = a.method(Method::Hammerstein).expect("the fit ran");
        assert_eq!(h.verdict, MethodVerdict::Stiction, "case {id}: {}", h.reason);
        assert!(a.verdict.flags_stiction(), "case {id}: {:?}: {}", a.verdict, a.reasoning.join(" "));
        let fitted = a.s_pct.expect("S estimated").value;
        assert!((fitted - s).abs() < 0.3 * s, "case {id}: S {fitted:.2} against {s:.2}");
        let free = case.free_twin();
        let b = assess(&simulate(&free).input(), &o);
        assert!(!b.verdict.flags_stiction(), "case {id}, free: {:?}: {}", b.verdict, b.reasoning.join(" "));
    }
}
