//! The simulated stiction benchmark, end to end: every case of
//! `forensics::sim::stiction_bench` assessed with default options, the
//! balanced accuracy of each method and of the combined verdict on the
//! calibration (even) and held-out (odd) halves, per confounder, and the
//! likelihood-ratio table the combination rule would take from the
//! calibration half. With `--twins`, each sticky case's free twin too (the
//! same loop, noise and confounders with a linear valve): a specificity
//! figure under exactly the sticky cases' conditions.
//!
//! ```text
//! cargo run --release --example stiction_bench [-- --cases 0..600] [--with-kind] [--twins] [--jsonl FILE]
//! ```

use std::io::Write;
use std::time::Instant;

use forensics::diag::stiction::{Level, Likelihood, Method, MethodVerdict, StictionOptions, assess};
use forensics::sim::stiction_bench::{Case, SIZE, simulate};
use rayon::prelude::*;

struct Row {
    case: Case,
    verdict: Likelihood,
    probability: f64,
    levels: Vec<Option<Level>>,
    millis: f64,
    json: String,
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let mut range = 0..SIZE;
    let mut with_kind = false;
    let mut jsonl = None;
    let mut twins = false;
    let mut i = 1;
    while i < args.len() {
        match args[i].as_str() {
            "--cases" => {
                let (a, b) = args[i + 1].split_once("..").expect("--cases A..B");
                range = a.parse().unwrap()..b.parse().unwrap();
                i += 1;
            }
            "--with-kind" => with_kind = true,
            "--twins" => twins = true,
            "--dump" => {
                // --dump A..B DIR: each case's record as DIR/caseN.csv and its parameters as DIR/caseN.json.
                let (a, b) = args[i + 1].split_once("..").expect("--dump A..B DIR");
                let dir = &args[i + 2];
                for id in a.parse::<usize>().unwrap()..b.parse().unwrap() {
                    let c = Case::generate(id);
                    let r = simulate(&c);
                    let mut f = std::fs::File::create(format!("{dir}/case{id}.csv")).unwrap();
                    writeln!(f, "pv,op,sp,mode,valve").unwrap();
                    for k in 0..r.pv.len() {
                        writeln!(f, "{},{},{},{},{}", r.pv[k], r.op[k], r.sp[k], r.mode.as_ref().map_or(1.0, |m| m[k]), r.valve[k])
                            .unwrap();
                    }
                    std::fs::write(format!("{dir}/case{id}.json"), serde_json::json!({"case": &c, "slips": r.slips}).to_string()).unwrap();
                }
                return;
            }
            "--jsonl" => {
                jsonl = Some(args[i + 1].clone());
                i += 1;
            }
            other => panic!("unknown argument {other}"),
        }
        i += 1;
    }
    let o = StictionOptions::default();
    let rows: Vec<Row> = range
        .into_par_iter()
        .map(|id| {
            let case = Case::generate(id);
            let rec = simulate(&case);
            let input = if with_kind { rec.input_with_kind() } else { rec.input() };
            let t = Instant::now();
            let a = assess(&input, &o);
            let millis = t.elapsed().as_secs_f64() * 1e3;
            let levels = Method::ALL.iter().map(|&m| a.method(m).and_then(|r| r.level)).collect();
            let json = serde_json::json!({ "case": &case, "assessment": &a, "millis": millis }).to_string();
            Row { case, verdict: a.verdict, probability: a.probability, levels, millis, json }
        })
        .collect();
    if let Some(path) = jsonl {
        let mut f = std::fs::File::create(&path).unwrap();
        for r in &rows {
            writeln!(f, "{}", r.json).unwrap();
        }
        eprintln!("wrote {path}");
    }
    // Each sticky case's free twin: whether it is flagged.
    let twin_flags: Vec<(usize, bool, bool)> = if twins {
        rows.par_iter()
            .filter(|r| r.case.sticky)
            .map(|r| {
                let free = r.case.free_twin();
                let rec = simulate(&free);
                let input = if with_kind { rec.input_with_kind() } else { rec.input() };
                (r.case.id, r.verdict.flags_stiction(), assess(&input, &o).verdict.flags_stiction())
            })
            .collect()
    } else {
        Vec::new()
    };
    for (name, split) in [("calibration (even)", 0), ("held-out (odd)", 1)] {
        let part: Vec<&Row> = rows.iter().filter(|r| r.case.id % 2 == split).collect();
        println!("== {name}: {} cases", part.len());
        let pairs: Vec<&(usize, bool, bool)> = twin_flags.iter().filter(|t| t.0 % 2 == split).collect();
        if !pairs.is_empty() {
            let n = pairs.len();
            let (s, f) = (pairs.iter().filter(|t| t.1).count(), pairs.iter().filter(|t| t.2).count());
            println!("  twins: BA {:.3} (sticky flagged {s}/{n}, their free twins flagged {f}/{n})", ba(s, n - s, n - f, f));
        }
        for (mi, m) in Method::ALL.iter().enumerate() {
            let (tp, fn_, tn, fp, na_s, na_h) = counts(&part, |r| r.levels[mi].map(|l| l >= Level::Yes));
            println!(
                "  {:<22} BA(applicable) {:.3}  BA(all, n/a = no) {:.3}  sticky yes {tp}/{} (n/a {na_s})  healthy yes {fp}/{} (n/a {na_h})",
                m.label(),
                ba(tp, fn_, tn, fp),
                ba(tp, fn_ + na_s, tn + na_h, fp),
                tp + fn_,
                tn + fp
            );
        }
        let (tp, fn_, tn, fp, _, _) = counts(&part, |r| Some(r.verdict.flags_stiction()));
        let cannot: usize = part.iter().filter(|r| r.verdict == Likelihood::CannotTell).count();
        println!(
            "  combined: BA {:.3} (sticky flagged {tp}/{}, healthy flagged {fp}/{}), cannot tell {cannot}",
            ba(tp, fn_, tn, fp),
            tp + fn_,
            tn + fp
        );
        let strict = {
            let st: Vec<&&Row> = part.iter().filter(|r| r.case.sticky).collect();
            let he: Vec<&&Row> = part.iter().filter(|r| !r.case.sticky).collect();
            let a = st.iter().filter(|r| r.verdict.flags_stiction()).count() as f64 / st.len().max(1) as f64;
            let b = he.iter().filter(|r| r.verdict == Likelihood::Unlikely).count() as f64 / he.len().max(1) as f64;
            (a + b) / 2.0
        };
        println!("  combined, cannot tell wrong for both classes: BA {strict:.3}");
        // Loops logged slower than they settle, against the rest.
        for (label, fast) in [("logged slower than it settles", true), ("the rest", false)] {
            let g: Vec<&Row> = part.iter().copied().filter(|r| r.case.fast == fast).collect();
            let (tp, fn_, tn, fp, _, _) = counts(&g, |r| Some(r.verdict.flags_stiction()));
            println!("  {label}: BA {:.3} (sticky flagged {tp}/{}, healthy flagged {fp}/{})", ba(tp, fn_, tn, fp), tp + fn_, tn + fp);
        }
        // Per confounder.
        let mut confs: Vec<_> = part.iter().map(|r| (r.case.confounder, r.case.sticky)).collect();
        confs.sort();
        confs.dedup();
        for (c, s) in confs {
            let g: Vec<&&Row> = part.iter().filter(|r| r.case.confounder == c && r.case.sticky == s).collect();
            let right = g.iter().filter(|r| r.verdict.flags_stiction() == s).count();
            let ct = g.iter().filter(|r| r.verdict == Likelihood::CannotTell).count();
            println!(
                "    {:<24} {:<8} right {right}/{} (cannot tell {ct})",
                format!("{c:?}"),
                if s { "sticky" } else { "healthy" },
                g.len()
            );
        }
    }
    // The likelihood-ratio table from the calibration half.
    let cal: Vec<&Row> = rows.iter().filter(|r| r.case.id % 2 == 0).collect();
    println!("== ln LR from the calibration half (levels strong no, no, inconclusive, yes, strong yes)");
    for (mi, m) in Method::ALL.iter().enumerate() {
        let mut st = [0.5f64; 5];
        let mut he = [0.5f64; 5];
        for r in &cal {
            if let Some(l) = r.levels[mi] {
                let idx = Level::ALL.iter().position(|x| *x == l).unwrap();
                if r.case.sticky { st[idx] += 1.0 } else { he[idx] += 1.0 }
            }
        }
        let (ns, nh): (f64, f64) = (st.iter().sum(), he.iter().sum());
        let lr: Vec<String> = (0..5).map(|i| format!("{:+.2}", (st[i] / ns).ln() - (he[i] / nh).ln())).collect();
        println!("  {:<22} [{}]  counts sticky {:?} healthy {:?}", m.label(), lr.join(", "), st.map(|v| v - 0.5), he.map(|v| v - 0.5));
    }
    let mut ms: Vec<(usize, f64)> = rows.iter().map(|r| (r.case.samples, r.millis)).collect();
    ms.sort_by(|a, b| a.0.cmp(&b.0));
    let big: Vec<f64> = ms.iter().filter(|m| m.0 >= 8000).map(|m| m.1).collect();
    println!(
        "time per loop: mean {:.1} ms; loops of 8 000 samples or more: mean {:.1} ms, max {:.1} ms",
        ms.iter().map(|m| m.1).sum::<f64>() / ms.len() as f64,
        big.iter().sum::<f64>() / big.len().max(1) as f64,
        big.iter().copied().fold(0.0, f64::max)
    );
    let _ = rows.iter().map(|r| r.probability).sum::<f64>();
    let _ = MethodVerdict::NotApplicable;
}

/// (true pos, false neg, true neg, false pos, n/a sticky, n/a healthy).
fn counts(rows: &[&Row], says: impl Fn(&Row) -> Option<bool>) -> (usize, usize, usize, usize, usize, usize) {
    let mut c = (0, 0, 0, 0, 0, 0);
    for r in rows {
        match (r.case.sticky, says(r)) {
            (true, Some(true)) => c.0 += 1,
            (true, Some(false)) => c.1 += 1,
            (false, Some(false)) => c.2 += 1,
            (false, Some(true)) => c.3 += 1,
            (true, None) => c.4 += 1,
            (false, None) => c.5 += 1,
        }
    }
    c
}

fn ba(tp: usize, fn_: usize, tn: usize, fp: usize) -> f64 {
    let tpr = tp as f64 / (tp + fn_).max(1) as f64;
    let tnr = tn as f64 / (tn + fp).max(1) as f64;
    (tpr + tnr) / 2.0
}
