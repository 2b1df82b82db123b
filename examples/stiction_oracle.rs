//! The simulated stiction benchmark's ceiling: each sticky case and its free
//! twin (the same loop, seed, noise and confounders with a linear valve)
//! judged by the oracle of `forensics::sim::stiction_oracle`, which knows
//! everything the simulator drew but the valve. Its balanced accuracy, at the
//! Bayes threshold (log likelihood ratio 0) and at its best threshold, bounds
//! what any method reading the logged records could reach on these pairs.
//!
//! ```text
//! cargo run --release --example stiction_oracle [-- --cases 0..600] [--fit-valve] [--csv FILE]
//! ```
//!
//! Per case (with `--csv`): the ratio on the sticky record and on its twin,
//! reading every measurement the controller saw (`all`) or only the logged
//! snapshots (`logged`). With `--fit-valve` (about a minute), also the
//! oracle that knows the process but not the valve: the largest ratio over
//! a grid of S and J (`fitted`), a generalised likelihood ratio whose
//! threshold is no longer 0.

use std::io::Write;

use forensics::sim::stiction_bench::{Case, SIZE, Valve};
use forensics::sim::stiction_oracle::Twins;
use rayon::prelude::*;

struct Pair {
    case: Case,
    /// (sticky, twin) at every step, then at the logged snapshots only.
    all: (f64, f64),
    logged: (f64, f64),
    /// (sticky, twin), every step, the valve's S and J fitted on a grid
    /// (the process still known): the largest ratio over the grid.
    fitted: (f64, f64),
}

/// The grid of `--fit-valve`: S from 0.3 % to 12 % in steps of 1.08×, J/S
/// in thirds (the Hammerstein fit's coarse grid, over the benchmark's
/// range of S), Choudhury's valve starting at rest at op0 as the simulator's.
fn fitted_valve(twins: &Twins) -> (f64, f64) {
    let steps = ((12.0f64 / 0.3).ln() / 1.08f64.ln()).ceil() as i32;
    let mut best = (f64::NEG_INFINITY, f64::NEG_INFINITY);
    for k in 0..=steps {
        let s = 0.3 * 1.08f64.powi(k);
        for jr in [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0] {
            let (sticky, twin) = twins.ratios(Valve::Stiction { s, j: jr * s }, false);
            best = (best.0.max(sticky), best.1.max(twin));
        }
    }
    best
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut range = 0..SIZE;
    let mut csv = None;
    let mut fit_valve = false;
    let mut i = 1;
    while i < args.len() {
        match args[i].as_str() {
            "--cases" => {
                let (a, b) = args[i + 1].split_once("..").expect("--cases A..B");
                range = a.parse().unwrap()..b.parse().unwrap();
                i += 1;
            }
            "--fit-valve" => fit_valve = true,
            "--csv" => {
                csv = Some(args[i + 1].clone());
                i += 1;
            }
            other => panic!("unknown argument {other}"),
        }
        i += 1;
    }
    let pairs: Vec<Pair> = range
        .into_par_iter()
        .map(Case::generate)
        .filter(|c| c.sticky)
        .map(|case| {
            let twins = Twins::simulate(&case);
            let (all, logged) = (twins.ratios(case.valve, false), twins.ratios(case.valve, true));
            let fitted = if fit_valve { fitted_valve(&twins) } else { (f64::NAN, f64::NAN) };
            Pair { case, all, logged, fitted }
        })
        .collect();
    if let Some(path) = csv {
        let mut f = std::fs::File::create(&path).unwrap();
        writeln!(
            f,
            "id,confounder,kind,integrating,substeps,samples,s,j,all_sticky,all_twin,logged_sticky,logged_twin,fitted_sticky,fitted_twin"
        )
        .unwrap();
        for p in &pairs {
            let (s, j) = match p.case.valve {
                Valve::Stiction { s, j } => (s, j),
                Valve::He { fs, fd } => (fs + fd, fs - fd),
                _ => (0.0, 0.0),
            };
            let c = &p.case;
            writeln!(
                f,
                "{},{:?},{:?},{},{},{},{s:.3},{j:.3},{:.3},{:.3},{:.3},{:.3},{:.3},{:.3}",
                c.id,
                c.confounder,
                c.kind,
                c.integrating,
                c.substeps,
                c.samples,
                p.all.0,
                p.all.1,
                p.logged.0,
                p.logged.1,
                p.fitted.0,
                p.fitted.1
            )
            .unwrap();
        }
        eprintln!("wrote {path}");
    }
    let report = |label: &str, sel: &dyn Fn(&Pair) -> bool| {
        let part: Vec<&Pair> = pairs.iter().filter(|p| sel(p)).collect();
        if part.is_empty() {
            return;
        }
        println!("{label}: {} pairs", part.len());
        for (what, get) in [
            ("every step", (|p: &Pair| p.all) as fn(&Pair) -> (f64, f64)),
            ("logged only", |p: &Pair| p.logged),
            ("valve fitted", |p: &Pair| p.fitted),
        ] {
            if part.iter().any(|p| get(p).0.is_nan()) {
                continue;
            }
            let v: Vec<(f64, f64)> = part.iter().map(|p| get(p)).collect();
            let at = |th: f64| {
                let tp = v.iter().filter(|x| x.0 > th).count() as f64;
                let tn = v.iter().filter(|x| x.1 <= th).count() as f64;
                0.5 * (tp + tn) / v.len() as f64
            };
            let (best, th) =
                v.iter().flat_map(|x| [x.0, x.1]).map(|th| (at(th), th)).fold((at(0.0), 0.0), |a, b| if b.0 > a.0 { b } else { a });
            println!("  {what:<12} BA {:.3} at ln LR 0, best {best:.3} at {th:.1}", at(0.0));
        }
    };
    for (name, split) in [("calibration (even)", 0), ("held-out (odd)", 1)] {
        report(name, &|p| p.case.id % 2 == split);
    }
    report("all", &|_| true);
    for m in [1, 2, 5, 10, 12] {
        report(&format!("  {m} controller steps per sample"), &|p| p.case.substeps == m);
    }
    for (lo, hi) in [(200, 600), (600, 2500), (2500, usize::MAX)] {
        report(&format!("  {lo} to {hi} samples"), &|p| (lo..hi).contains(&p.case.samples));
    }
}
