//! `forensics stiction` on the committed sample logs: the real binary, its
//! JSON checked against `schemas/stiction.schema.json`, the verdicts
//! against the simulator's ground truth (`sample-logs/*.truth.json`).

use std::collections::BTreeMap;
use std::path::PathBuf;

use crate::common::{bin, json, validate_schema as validate};
use serde_json::Value;

fn sample(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sample-logs").join(name).display().to_string()
}

fn verdicts(log: &str, plant: &str, extra: &[&str]) -> BTreeMap<String, Value> {
    let out = bin().args(["stiction", &sample(log), "--plant", &sample(plant), "--json"]).args(extra).output().expect("runs");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json(&out);
    validate("stiction.schema.json", &r);
    r["loops"].as_array().unwrap().iter().map(|l| (l["loop"].as_str().unwrap().to_string(), l["assessment"].clone())).collect()
}

fn flagged(a: &Value) -> bool {
    matches!(a["verdict"].as_str(), Some("likely" | "possible"))
}

#[test]
fn plant_oscillation_fc1_is_sticky_and_lc2_pc1_are_not() {
    let v = verdicts("plant-oscillation.mcap", "plant-oscillation.plant.toml", &[]);
    let fc1 = &v["FC1"];
    assert!(flagged(fc1), "FC1 (S = 3 %, J = 1 %): {}", fc1["reasoning"]);
    let s = &fc1["s_pct"];
    assert!(s["low"].as_f64().unwrap() <= s["high"].as_f64().unwrap(), "{s}");
    for l in ["LC2", "PC1"] {
        assert!(!flagged(&v[l]), "{l} has a free valve: {}", v[l]["reasoning"]);
    }
    for (l, a) in &v {
        assert!(a["methods"].as_array().unwrap().iter().any(|m| m["verdict"] != "not_applicable"), "{l}: no method ran");
    }
}

/// TC1 is downstream of FC1 (FC1 → LC1 → TC1 in the truth) and reads a
/// one-method lead at FC1's period: the command says it may be FC1's
/// cycle passed on, and says nothing of the kind for FC1 itself.
#[test]
fn plant_oscillation_tc1_lead_is_tied_to_fc1s_cycle() {
    let out = bin()
        .args(["stiction", &sample("plant-oscillation.mcap"), "--plant", &sample("plant-oscillation.plant.toml"), "--json"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json(&out);
    validate("stiction.schema.json", &r);
    let entry = |name: &str| r["loops"].as_array().unwrap().iter().find(|l| l["loop"] == name).unwrap().clone();
    assert!(entry("FC1")["shared_cycle"].is_null(), "{}", entry("FC1")["shared_cycle"]);
    let tc1 = entry("TC1");
    // TC1's free valve reads a lead today (docs/stiction.md, Limits); should
    // it stop, this test's premise is gone and it must be rewritten.
    assert!(flagged(&tc1["assessment"]), "TC1 no longer reads a lead: {}", tc1["assessment"]["reasoning"]);
    assert_eq!(tc1["shared_cycle"]["with"], "FC1", "{}", tc1["shared_cycle"]);
    let text = bin()
        .args([
            "stiction",
            &sample("plant-oscillation.mcap"),
            "--plant",
            &sample("plant-oscillation.plant.toml"),
            "--loop",
            "FC1",
            "--loop",
            "TC1",
        ])
        .output()
        .expect("runs");
    let text = String::from_utf8_lossy(&text.stdout);
    assert_eq!(text.contains("FC1's cycle passed on"), !tc1["shared_cycle"].is_null(), "{text}");
}

#[test]
fn mpc_audit_lc202_is_sticky() {
    let v = verdicts("mpc-audit.parquet", "mpc-audit.plant.toml", &["--loop", "LC202"]);
    assert_eq!(v.len(), 1);
    assert!(flagged(&v["LC202"]), "LC202 (S = 4 %, J = 1.5 %): {}", v["LC202"]["reasoning"]);
}

#[test]
fn unknown_loop_is_refused_naming_the_option() {
    let out = bin()
        .args(["stiction", &sample("plant-oscillation.mcap"), "--plant", &sample("plant-oscillation.plant.toml"), "--loop", "XX9"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--loop") && err.contains("XX9"), "{err}");
}

/// One answer everywhere: the audit's regulatory layer reads each loop's
/// valve with the same assessment as `stiction` (LC202 sticks in the
/// truth), says it in its JSON (schema-checked), and raises a finding when
/// stiction is likely.
#[test]
fn audit_reads_the_valves_as_stiction_does() {
    let v = verdicts("mpc-audit.parquet", "mpc-audit.plant.toml", &[]);
    let out = bin()
        .args(["audit", &sample("mpc-audit.parquet"), "--plant", &sample("mpc-audit.plant.toml"), "--no-reident", "--json", "-q"])
        .output()
        .expect("runs");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json(&out);
    validate("audit.schema.json", &r);
    let loops = r["loops"].as_array().unwrap();
    for (name, a) in &v {
        let l = loops.iter().find(|l| l["loop_name"] == name.as_str()).unwrap_or_else(|| panic!("{name} not in the audit"));
        assert_eq!(l["stiction"], a["verdict"], "{name}: audit and stiction disagree");
    }
    let lc202 = loops.iter().find(|l| l["loop_name"] == "LC202").unwrap();
    assert!(matches!(lc202["stiction"].as_str(), Some("likely" | "possible")), "{lc202}");
    if lc202["stiction"] == "likely" {
        let findings = r["findings"].as_array().unwrap();
        assert!(findings.iter().any(|f| f["text"].as_str().is_some_and(|t| t.contains("LC202's valve probably sticks"))), "{findings:?}");
    }
}

/// Every sample log: a free valve (not in the truth's `stiction`) that the
/// assessment reads as possibly sticking is said, in its reasoning, to rest
/// on one method with no second confirming it; the truly sticky valves
/// (FC1, LC202) are flagged on two or more methods and carry no such words.
#[test]
fn a_possible_on_one_method_is_said_to_be_a_lead() {
    let mut leads = 0;
    for log in ["plant-oscillation.mcap", "mpc-audit.parquet", "loop-validation.mcap", "mpc-unit.parquet", "parity-demo.mcap"] {
        let stem = log.rsplit_once('.').unwrap().0;
        let truth: Value = serde_json::from_str(&std::fs::read_to_string(sample(&format!("{stem}.truth.json"))).unwrap()).unwrap();
        let sticky: Vec<&str> = truth["stiction"].as_array().unwrap().iter().map(|s| s["loop"].as_str().unwrap()).collect();
        for (name, a) in verdicts(log, &format!("{stem}.plant.toml"), &[]) {
            let reasoning = a["reasoning"].as_array().unwrap().iter().map(|r| r.as_str().unwrap()).collect::<Vec<_>>().join(" ");
            let lead = reasoning.contains("no second confirms it");
            assert_eq!(lead, !a["only_method"].is_null(), "{log} {name}: the words and the field differ: {}", a["only_method"]);
            if sticky.contains(&name.as_str()) {
                assert!(flagged(&a) && !lead, "{log} {name} sticks: {reasoning}");
            } else if flagged(&a) {
                assert_eq!(a["verdict"], "possible", "{log} {name} is free: {reasoning}");
                assert!(lead, "{log} {name} is free and flagged without the caveat: {reasoning}");
                leads += 1;
            }
        }
    }
    eprintln!("free valves read possible on one method: {leads}");
}

/// One valve, one answer, whatever op's units: the same simulated sticky
/// flow loop exported with op in % (no range given), as a fraction of
/// travel, in 4–20 mA (the op tag's unit says so), with the plant file's
/// range, and mean-centred. Each is read on its scale, says so, and gets
/// the same verdict; S in % of travel is the same on every % scale (before,
/// the fraction read as saturated throughout and the mA export as a band
/// below the 0.5 % floor).
#[test]
fn op_in_any_units_gets_one_answer() {
    use forensics::frame::{Quality, RawLog, TagSeries};
    use forensics::sim::stiction_bench::{Case, simulate};
    let r = simulate(&Case { samples: 2000, ..Case::example_sticky_flow(7) });
    let d = crate::common::tmp();
    let mean = r.op.iter().sum::<f64>() / r.op.len() as f64;
    let run = |name: &str, op: &dyn Fn(f64) -> f64, op_meta: &str| -> Value {
        let mut log = RawLog::default();
        for (tag, values) in [("L.pv", &r.pv), ("L.op", &r.op), ("L.sp", &r.sp)] {
            let mut s = TagSeries::new(tag);
            for (k, &v) in values.iter().enumerate() {
                s.push(crate::common::T0 + k as i64 * crate::common::SEC, if tag == "L.op" { op(v) } else { v }, Quality::Good);
            }
            log.series.push(s);
        }
        log.normalise();
        let file = crate::common::write(d.path(), &format!("{name}.parquet"), &log, forensics::source::Format::ParquetWide);
        let plant = d.path().join(format!("{name}.plant.toml"));
        let tags =
            if op_meta.is_empty() { String::new() } else { format!("[tags.\"L.op\"]\n{op_meta}\n[tags.\"L.pv\"]\n[tags.\"L.sp\"]\n") };
        std::fs::write(&plant, format!("name = \"units\"\n{tags}[[loops]]\nname = \"L\"\npv = \"L.pv\"\nop = \"L.op\"\nsp = \"L.sp\"\n"))
            .unwrap();
        let out =
            bin().args(["stiction", &file.display().to_string(), "--plant", &plant.display().to_string(), "--json"]).output().unwrap();
        assert_eq!(out.status.code(), Some(0), "{name}: {}", String::from_utf8_lossy(&out.stderr));
        let j = json(&out);
        validate("stiction.schema.json", &j);
        j["loops"][0]["assessment"].clone()
    };
    let pct = run("percent", &|v| v, "");
    assert!(flagged(&pct), "S = 3 %: {}", pct["reasoning"]);
    let s_pct = pct["s_pct"]["value"].as_f64().unwrap();
    for (name, op, meta, source) in [
        ("range", &(|v| v) as &dyn Fn(f64) -> f64, "range = [0.0, 100.0]", "plant_file"),
        ("fraction", &|v| v / 100.0, "", "fraction"),
        ("milliamps", &|v| 4.0 + 0.16 * v, "unit = \"mA\"", "unit"),
    ] {
        let a = run(name, op, meta);
        assert_eq!(a["op_scale"]["source"], source, "{name}");
        assert_eq!(a["verdict"], pct["verdict"], "{name}: {}", a["reasoning"]);
        assert_eq!(a["percent_of_travel"], true, "{name}");
        let s = a["s_pct"]["value"].as_f64().unwrap();
        assert!((s - s_pct).abs() <= 1e-6 * s_pct, "{name}: S {s} against {s_pct}");
    }
    assert_eq!(pct["op_scale"]["source"], "assumed");
    assert!(pct["reasoning"][0].as_str().unwrap().contains("op taken as % of travel 0–100"), "{}", pct["reasoning"][0]);
    let centred = run("centred", &|v| v - mean, "");
    assert_eq!(centred["op_scale"]["source"], "centred");
    assert_eq!(centred["percent_of_travel"], false);
    assert_eq!(centred["verdict"], pct["verdict"], "{}", centred["reasoning"]);
    assert!(centred["reasoning"][0].as_str().unwrap().contains("mean-centred"), "{}", centred["reasoning"][0]);
}

/// A historian that stores on change (exception reporting: a sample only
/// when the value moves by more than its deadband, the mode only when it
/// changes) leaves short holes on the grid. The loop's tags are held across
/// them as `--hold` would hold them, and the reasoning says so with the
/// flag; the sticky valve is still read (before, two thirds of the grid
/// were invalid and the mode unknown, so manual: cannot tell).
#[test]
fn a_record_stored_on_change_is_held_and_read() {
    use forensics::frame::{Quality, RawLog, TagSeries};
    use forensics::sim::stiction_bench::{Case, simulate};
    let r = simulate(&Case { samples: 2000, ..Case::example_sticky_flow(7) });
    let mut log = RawLog::default();
    let mode = vec![1.0; r.pv.len()];
    let mut kept = 0;
    for (tag, values) in [("L.pv", &r.pv), ("L.op", &r.op), ("L.sp", &r.sp), ("L.mode", &mode)] {
        let mut steps: Vec<f64> = values.windows(2).map(|w| (w[1] - w[0]).abs()).filter(|d| *d > 0.0).collect();
        steps.sort_by(f64::total_cmp);
        let deadband = steps.get(steps.len() / 2).copied().unwrap_or(0.0);
        let mut s = TagSeries::new(tag);
        let mut last = f64::NAN;
        for (k, &v) in values.iter().enumerate() {
            if !((v - last).abs() <= deadband) {
                s.push(crate::common::T0 + k as i64 * crate::common::SEC, v, Quality::Good);
                last = v;
            }
        }
        kept += s.len();
        log.series.push(s);
    }
    assert!(kept < 3 * r.pv.len(), "the export keeps {kept} of {} samples", 4 * r.pv.len());
    log.normalise();
    let d = crate::common::tmp();
    let file = crate::common::write(d.path(), "on-change.parquet", &log, forensics::source::Format::ParquetLong);
    let plant = d.path().join("on-change.plant.toml");
    std::fs::write(
        &plant,
        "name = \"on-change\"\n[[loops]]\nname = \"L\"\npv = \"L.pv\"\nop = \"L.op\"\nsp = \"L.sp\"\nmode = \"L.mode\"\n",
    )
    .unwrap();
    let out = bin().args(["stiction", &file.display().to_string(), "--plant", &plant.display().to_string(), "--json"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json(&out);
    validate("stiction.schema.json", &j);
    let a = &j["loops"][0]["assessment"];
    let held: Vec<&str> = a["held_tags"].as_array().unwrap().iter().map(|h| h["tag"].as_str().unwrap()).collect();
    for tag in ["L.pv", "L.op", "L.mode"] {
        assert!(held.contains(&tag), "{tag} not held: {held:?}");
    }
    assert!(a["held_tags"].as_array().unwrap().iter().any(|h| h["tag"] == "L.mode" && h["limit"].is_null()), "{}", a["held_tags"]);
    let first = a["reasoning"][0].as_str().unwrap();
    assert!(first.contains("--hold L.pv="), "{first}");
    let used = a["samples_used"].as_u64().unwrap() as f64 / a["samples"].as_u64().unwrap() as f64;
    assert!(used > 0.8, "{used}: {first}");
    assert!(flagged(a), "S = 3 %: {}", a["reasoning"]);
    // One log, one answer: `oscillation` analyses the same held values (its
    // spectral analysis used to leave pv and op out) and gives the loop the
    // same valve verdict.
    let out = bin().args(["oscillation", &file.display().to_string(), "--plant", &plant.display().to_string(), "--json"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let o = json(&out);
    validate("oscillation.schema.json", &o);
    let excluded: Vec<&str> = o["windows"][0]["excluded"].as_array().unwrap().iter().map(|e| e["tag"].as_str().unwrap()).collect();
    assert!(!excluded.contains(&"L.pv") && !excluded.contains(&"L.op"), "{excluded:?}");
    assert_eq!(o["loops"][0]["stiction"]["verdict"], a["verdict"], "{}", o["loops"][0]);
}
