//! Oscillation verdicts: `oscillation` (default windows and the whole log),
//! `replay`, `audit` and `validate` on the sample logs, against their
//! truth, and against each other: one log, one answer (the same windows,
//! oscillations, root causes and loop verdicts, and the same sticky valves).

use std::path::PathBuf;

use serde_json::Value;

use crate::common::{bin, json, tmp, validate_schema};

fn sample(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sample-logs").join(name).display().to_string()
}

fn truth(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(sample(&format!("{name}.truth.json"))).unwrap()).unwrap()
}

/// `forensics COMMAND LOG --plant PLANT EXTRA --json -q` on a sample log:
/// exit 0 or 1, its JSON, checked against `schema` when given.
fn run(command: &str, log: &str, plant: &str, extra: &[&str], schema: Option<&str>) -> Value {
    let out = bin().arg(command).arg(sample(log)).arg("--plant").arg(sample(plant)).args(extra).args(["--json", "-q"]).output().unwrap();
    assert!(matches!(out.status.code(), Some(0 | 1)), "{command} {log}: {}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    if let Some(schema) = schema {
        validate_schema(schema, &doc);
    }
    doc
}

fn oscillation(log: &str, plant: &str) -> Value {
    run("oscillation", log, plant, &[], Some("oscillation.schema.json"))
}

fn replay(log: &str, plant: &str) -> Value {
    let dir = tmp();
    let rrd = dir.path().join("r.rrd");
    run("replay", log, plant, &["--rrd", rrd.to_str().unwrap()], None)
}

fn audit(log: &str, plant: &str) -> Value {
    run("audit", log, plant, &["--no-reident"], Some("audit.schema.json"))
}

/// `audit` says what `oscillation` says: the same windows and oscillations
/// (one finding per fundamental, naming its root cause), and the same valve
/// verdicts in its regulatory layer as the oscillation's loop table.
fn audit_agrees(osc: &Value, audit: &Value, log: &str) {
    let a = &audit["oscillation"];
    assert_eq!(osc["windowing"], a["windowing"], "{log}: audit windows differ");
    assert_eq!(headlines(osc), headlines(a), "{log}: audit oscillations differ");
    let found: Vec<&Value> = audit["findings"].as_array().unwrap().iter().filter(|f| f["topic"] == "oscillation").collect();
    let f = fundamentals(osc);
    assert_eq!(found.len(), f.len(), "{log}: one finding per oscillation: {found:#?}");
    for d in f {
        let rc = d["root_cause"].as_str();
        assert!(
            found
                .iter()
                .any(|x| x["text"].as_str().unwrap().contains(d["headline"].as_str().unwrap()) && rc.is_none_or(|rc| x["subject"] == rc)),
            "{log}: no finding for {}",
            d["headline"]
        );
    }
    let valves = |loops: &Value, name: &str, key: &dyn Fn(&Value) -> Value| -> Vec<(String, Value)> {
        let mut v: Vec<(String, Value)> = loops
            .as_array()
            .unwrap()
            .iter()
            .map(|l| (l[name].as_str().unwrap().to_string(), key(l)))
            .filter(|(_, v)| !v.is_null())
            .collect();
        v.sort_by(|a, b| a.0.cmp(&b.0));
        v
    };
    let from_osc = valves(&osc["loops"], "loop", &|l| l["stiction"]["verdict"].clone());
    let from_audit = valves(&audit["loops"], "loop_name", &|l| l["stiction"].clone());
    let has_loops = osc["loops"].as_array().is_some_and(|l| !l.is_empty());
    assert!(!has_loops || !from_osc.is_empty(), "{log}: no valve assessed");
    assert_eq!(from_osc, from_audit, "{log}: the valves read differently");
}

fn fundamentals(doc: &Value) -> Vec<&Value> {
    doc["diagnosis"].as_array().unwrap().iter().filter(|d| d["harmonic_of"].is_null()).collect()
}

fn headlines(doc: &Value) -> Vec<String> {
    doc["diagnosis"].as_array().unwrap().iter().map(|d| d["headline"].as_str().unwrap().to_string()).collect()
}

/// What `replay` and `oscillation` must agree on.
fn same_answer(a: &Value, b: &Value, log: &str) {
    assert_eq!(a["windowing"], b["windowing"], "{log}: windows differ");
    assert_eq!(headlines(a), headlines(b), "{log}: oscillations differ");
    let verdicts = |d: &Value| -> Vec<(String, String)> {
        d["loops"].as_array().unwrap().iter().map(|l| (l["loop"].as_str().unwrap().to_string(), l["verdict"].to_string())).collect()
    };
    assert_eq!(verdicts(a), verdicts(b), "{log}: loop verdicts differ");
}

/// plant-oscillation: FC1's valve sticks from the first sample (period
/// 368 s) and its cycle reaches LC1, LC2 and TC1; PC1 is on another vessel.
/// One oscillation, root cause FC1, its harmonics marked as such.
#[test]
fn plant_oscillation_one_oscillation_rooted_at_fc1() {
    let t = truth("plant-oscillation");
    let sticky = &t["stiction"][0];
    assert_eq!(sticky["loop"], "FC1");
    let doc = oscillation("plant-oscillation.mcap", "plant-oscillation.plant.toml");
    // A 6 h log at 1 s is one automatic window.
    assert_eq!(doc["windowing"]["mode"], "auto");
    assert_eq!(doc["windowing"]["windows"], 1);
    let f = fundamentals(&doc);
    assert_eq!(f.len(), 1, "{:#?}", headlines(&doc));
    let d = f[0];
    let period = d["period_s"].as_f64().unwrap();
    let truth_period = sticky["period_s"].as_f64().unwrap();
    assert!((period / truth_period - 1.0).abs() < 0.1, "period {period} vs {truth_period}");
    assert_eq!(d["root_cause"], "FC1");
    assert_eq!(d["confidence"], "high");
    let mut loops: Vec<&str> = d["oscillating_loops"].as_array().unwrap().iter().map(|l| l.as_str().unwrap()).collect();
    loops.sort_unstable();
    let mut reached: Vec<&str> = sticky["reaches"].as_array().unwrap().iter().map(|l| l.as_str().unwrap()).collect();
    reached.push("FC1");
    reached.sort_unstable();
    assert_eq!(loops, reached, "the oscillating loops are FC1 and the loops it reaches");
    // Every other oscillation is a harmonic of it, folded into its headline.
    let harmonics: Vec<&Value> = doc["diagnosis"].as_array().unwrap().iter().filter(|d| !d["harmonic_of"].is_null()).collect();
    assert!(!harmonics.is_empty());
    for h in &harmonics {
        assert_eq!(h["harmonic_of"], d["rank"]);
        assert_eq!(h["root_cause"], "FC1");
    }
    assert!(d["headline"].as_str().unwrap().contains("harmonics 2×"), "{}", d["headline"]);
    let r = replay("plant-oscillation.mcap", "plant-oscillation.plant.toml");
    same_answer(&doc, &r["oscillation"], "plant-oscillation");
    audit_agrees(&doc, &audit("plant-oscillation.mcap", "plant-oscillation.plant.toml"), "plant-oscillation");
}

/// mpc-audit: LC202's valve sticks from day 7 (period 22 min), on its own
/// (it reaches no other loop). The default windows find it, on LC202 only,
/// from day 7 on, and blame no other loop; `replay` says the same.
#[test]
fn mpc_audit_the_lc202_limit_cycle_and_no_other_loop_blamed() {
    let t = truth("mpc-audit");
    let sticky = &t["stiction"][0];
    assert_eq!(sticky["loop"], "LC202");
    let doc = oscillation("mpc-audit.parquet", "mpc-audit.plant.toml");
    assert_eq!(doc["windowing"]["mode"], "auto");
    assert!(doc["windowing"]["windows"].as_u64().unwrap() > 1, "four weeks at 1 min are several windows");
    let truth_period = sticky["period_s"].as_f64().unwrap();
    let f = fundamentals(&doc);
    let d = f
        .iter()
        .find(|d| (d["period_s"].as_f64().unwrap() / truth_period - 1.0).abs() < 0.15)
        .unwrap_or_else(|| panic!("no oscillation near {truth_period} s: {:#?}", headlines(&doc)));
    assert_eq!(d["oscillating_loops"], serde_json::json!(["LC202"]), "{:#?}", headlines(&doc));
    // Seen no earlier than one window before the valve starts sticking.
    let earliest = chrono_like(&t["start"]) + sticky["from_s"].as_f64().unwrap() - doc["windowing"]["length_s"].as_f64().unwrap();
    assert!(chrono_like(&d["first_seen"]) >= earliest, "first seen {} before the valve sticks", d["first_seen"]);
    for d in &f {
        if let Some(rc) = d["root_cause"].as_str() {
            assert_eq!(rc, "LC202", "{:#?}", headlines(&doc));
        }
    }
    // The oscillation is LC202's alone and its valve reads possibly sticky,
    // though the thesis test reads the loop linear: named, at low confidence,
    // and the conclusion says on what grounds.
    assert_eq!(d["root_cause"], "LC202", "{:#?}", headlines(&doc));
    assert_eq!(d["root_cause_confidence"], "low");
    let conclusion = d["reasoning"].as_array().unwrap().last().unwrap().as_str().unwrap();
    assert!(conclusion.contains("confined to LC202") && conclusion.contains("stiction"), "{conclusion}");
    // The whole log as one window (40 320 samples) spreads the wandering
    // cycle over many bins: the output says it may miss it.
    let whole = run("oscillation", "mpc-audit.parquet", "mpc-audit.plant.toml", &["--window", "whole"], Some("oscillation.schema.json"));
    let why = whole["windowing"]["reason"].as_str().unwrap();
    assert!(why.contains("may be missed"), "{why}");
    let r = replay("mpc-audit.parquet", "mpc-audit.plant.toml");
    same_answer(&doc, &r["oscillation"], "mpc-audit");
    audit_agrees(&doc, &audit("mpc-audit.parquet", "mpc-audit.plant.toml"), "mpc-audit");
}

/// loop-validation: TC1's process gain rises from 1.7 to 3.0 at 10:00 and
/// the loop oscillates on its own from then on. The oscillation is named
/// after TC1 at low confidence, the conclusion points at `validate` (which
/// reads the plant change), and no other loop is blamed.
#[test]
fn loop_validation_the_oscillation_of_tc1_after_its_plant_change() {
    let t = truth("loop-validation");
    assert_eq!(t["model_changes"][0]["loop_name"], "TC1");
    let doc = oscillation("loop-validation.mcap", "loop-validation.plant.toml");
    let f = fundamentals(&doc);
    assert_eq!(f.len(), 1, "{:#?}", headlines(&doc));
    let d = f[0];
    assert_eq!(d["oscillating_loops"], serde_json::json!(["TC1"]));
    assert_eq!(d["root_cause"], "TC1");
    assert_eq!(d["root_cause_confidence"], "low");
    let conclusion = d["reasoning"].as_array().unwrap().last().unwrap().as_str().unwrap();
    assert!(conclusion.contains("forensics validate") && conclusion.contains("tuning"), "{conclusion}");
    let at = chrono_like(&t["model_changes"][0]["at"]);
    assert!(
        chrono_like(&d["first_seen"]) >= at - doc["windowing"]["length_s"].as_f64().unwrap(),
        "seen before the change: {}",
        d["first_seen"]
    );
}

/// Seconds since the epoch of an RFC 3339 time.
fn chrono_like(v: &Value) -> f64 {
    let t = forensics::frame::parse_rfc3339(v.as_str().unwrap()).unwrap();
    t as f64 / 1e9
}

/// Every sample log through every analysis command that applies to it, the
/// same rules for all: no root cause the truth does not support (a sticky
/// valve, or the loop whose process changed), harmonics rooted with their
/// fundamental, every sticky valve named in the default windows; `replay`
/// and `audit` agreeing with `oscillation`; and no model-change alarm from
/// `validate` on a loop whose model did not change unless a documented
/// limit is said beside it.
fn every_command_on(stem: &str, ext: &str) {
    let (log, plant) = (format!("{stem}.{ext}"), format!("{stem}.plant.toml"));
    let t = truth(stem);
    let names = |key: &str, field: &str| -> Vec<String> {
        t[key].as_array().unwrap().iter().map(|x| x[field].as_str().unwrap().to_string()).collect()
    };
    let sticky = names("stiction", "loop");
    let changed = names("model_changes", "loop_name");
    let plant_text = std::fs::read_to_string(sample(&plant)).unwrap();
    let auto = oscillation(&log, &plant);
    let whole = run("oscillation", &log, &plant, &["--window", "whole"], Some("oscillation.schema.json"));
    for (mode, doc) in [("auto", &auto), ("whole", &whole)] {
        let ds = doc["diagnosis"].as_array().unwrap();
        for d in ds {
            if let Some(rc) = d["root_cause"].as_str() {
                assert!(
                    sticky.iter().chain(&changed).any(|l| l == rc),
                    "{log} ({mode}): root cause {rc} is neither sticky nor changed: {}",
                    d["headline"]
                );
            }
            if let Some(r) = d["harmonic_of"].as_u64() {
                let f = ds.iter().find(|x| x["rank"] == r).unwrap();
                assert_eq!(d["root_cause"], f["root_cause"], "{log} ({mode}): a harmonic rooted elsewhere");
            }
        }
    }
    for s in &sticky {
        assert!(fundamentals(&auto).iter().any(|d| d["root_cause"] == s.as_str()), "{log}: sticky {s} not named: {:#?}", headlines(&auto));
    }
    same_answer(&auto, &replay(&log, &plant)["oscillation"], &log);
    if plant_text.contains("[[mpc]]") {
        audit_agrees(&auto, &audit(&log, &plant), &log);
    }
    let out = bin().args(["validate", "all"]).arg(sample(&log)).arg("--plant").arg(sample(&plant)).args(["--json", "-q"]).output().unwrap();
    let no_models = out.status.code() == Some(2) && String::from_utf8_lossy(&out.stderr).contains("no loop of the plant file has a model");
    if !no_models {
        assert!(matches!(out.status.code(), Some(0 | 1)), "validate {log}: {}", String::from_utf8_lossy(&out.stderr));
        let v = json(&out);
        validate_schema("validate.schema.json", &v);
        for l in v["loops"].as_array().unwrap() {
            let name = l["loop"].as_str().unwrap();
            let robust =
                l["robust"]["propositions"].as_array().is_some_and(|ps| ps.iter().any(|p| !p["alarms"].as_array().unwrap().is_empty()));
            let plant_change = l["divergence"]["verdict"] == "plant_change";
            let said = !l["caveats"].as_array().unwrap().is_empty() || !l["divergence"]["caveats"].as_array().is_none_or(|c| c.is_empty());
            if (robust || plant_change) && !changed.iter().any(|c| c == name) {
                assert!(said, "{log}: {name} alarms a model change the truth does not have, without a caveat: {l:#}");
            }
        }
        for c in &changed {
            let l = v["loops"].as_array().unwrap().iter().find(|l| l["loop"] == c.as_str()).unwrap();
            assert_eq!(l["divergence"]["verdict"], "plant_change", "{log}: {c}'s process changed");
        }
    }
}

#[test]
fn every_command_on_plant_oscillation() {
    every_command_on("plant-oscillation", "mcap");
}

#[test]
fn every_command_on_mpc_audit() {
    every_command_on("mpc-audit", "parquet");
}

#[test]
fn every_command_on_loop_validation() {
    every_command_on("loop-validation", "mcap");
}

#[test]
fn every_command_on_mpc_unit() {
    every_command_on("mpc-unit", "parquet");
}

#[test]
fn every_command_on_parity_demo() {
    every_command_on("parity-demo", "mcap");
}
