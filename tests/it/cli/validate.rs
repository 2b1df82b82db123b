//! `forensics validate` and `forensics mismatch` end to end on committed
//! sample logs: the real binary, JSON checked against the schemas by an
//! independent validator (PyPI `jsonschema`), findings against the
//! simulator's ground truth, the `.rrd` verified, exit codes, and every class
//! of bad input (one line, exit 2, what to do).

use std::path::PathBuf;

use crate::common::{assert_bad_input, bin, json, tmp, validate_schema};
use serde_json::Value;

fn sample(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sample-logs").join(name).display().to_string()
}

fn log() -> String {
    sample("loop-validation.mcap")
}

fn plant() -> String {
    sample("loop-validation.plant.toml")
}

/// The change happens at 10:00, sample 7200 of the log.
const CHANGE: u64 = 7200;

fn loop_of<'a>(doc: &'a Value, name: &str) -> &'a Value {
    doc["loops"].as_array().unwrap().iter().find(|l| l["loop"] == name).unwrap_or_else(|| panic!("no loop {name}"))
}

fn starts(alarms: &Value) -> Vec<u64> {
    alarms.as_array().unwrap().iter().map(|a| a["start_sample"].as_u64().unwrap()).collect()
}

/// No NaN or infinity can reach JSON (serde_json refuses them), so finite
/// means: every number parses as f64.
fn all_numbers_finite(v: &Value) -> bool {
    match v {
        Value::Number(n) => n.as_f64().is_some_and(f64::is_finite),
        Value::Array(a) => a.iter().all(all_numbers_finite),
        Value::Object(m) => m.values().all(all_numbers_finite),
        _ => true,
    }
}

#[test]
fn validate_all_finds_the_plant_change_of_tc1_and_matches_its_schema() {
    let dir = tmp();
    let rrd = dir.path().join("v.rrd");
    let out = bin()
        .args(["validate", "all", &log(), "--plant", &plant(), "--json", "--rrd"])
        .arg(&rrd)
        .args(["--fail-on", "alarm"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1), "alarms with --fail-on: {}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    validate_schema("validate.schema.json", &doc);
    assert!(all_numbers_finite(&doc));
    assert_eq!(doc["samples"], 14400);
    let tc1 = loop_of(&doc, "TC1");
    assert!(tc1["skipped"].as_array().unwrap().is_empty(), "{}", tc1["skipped"]);
    // Reference period: the first quarter, with its times.
    assert_eq!(tc1["reference"]["end_sample"], 3599);
    assert_eq!(tc1["reference"]["start"], "2024-06-10T08:00:00Z");
    // Robust stability: proposition 6.4.2 alarms only after the change.
    let p642 = tc1["robust"]["propositions"].as_array().unwrap().iter().find(|p| p["method"] == "proposition_6_4_2").unwrap();
    let s = starts(&p642["alarms"]);
    assert!(!s.is_empty() && s.iter().all(|&k| k > CHANGE), "{s:?}");
    // FM: RMQI against the reference period falls after the change, not before.
    let fm = &tc1["fm"];
    let s = starts(&fm["alarms"]);
    assert!(!s.is_empty() && s.iter().all(|&k| k > CHANGE), "{s:?}");
    assert!(fm["rmqi"].as_f64().unwrap() < 0.5, "{}", fm["rmqi"]);
    // Divergence: both algorithms alarm after the change and not before
    // (CUSUM targets from the σ stretch), verdict plant change.
    assert_eq!(tc1["divergence"]["verdict"], "plant_change");
    for alg in tc1["divergence"]["algorithms"].as_array().unwrap() {
        let s = starts(&alg["alarms"]);
        assert!(!s.is_empty() && s.iter().all(|&k| k >= CHANGE), "algorithm {}: {s:?}", alg["algorithm"]);
    }
    // The recording was written (tests/it/recording/frame.rs decodes recordings with
    // the crate's own decoder; here only that it exists and holds data).
    assert!(std::fs::metadata(&rrd).unwrap().len() > 10_000);
}

#[test]
fn a_loop_without_a_model_is_skipped_with_what_to_add() {
    let dir = tmp();
    let text = std::fs::read_to_string(plant()).unwrap().replacen("model = \"G_TC1\"\n", "", 1);
    let p = dir.path().join("p.toml");
    std::fs::write(&p, text).unwrap();
    // Asked for by name: the loop is reported as skipped, with the fix.
    let out = bin()
        .args(["validate", "robust", &log(), "--plant"])
        .arg(&p)
        .args(["--loop", "TC1", "--span", "0..3000", "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    validate_schema("validate.schema.json", &doc);
    let reason = loop_of(&doc, "TC1")["skipped"][0]["reason"].as_str().unwrap().to_string();
    assert!(reason.contains("no model for loop TC1") && reason.contains("plant file") && reason.contains("--identify"), "{reason}");
    // With --identify, Ĝ comes from op → pv over the reference period and
    // the test runs.
    let out = bin()
        .args(["validate", "robust", &log(), "--plant"])
        .arg(&p)
        .args(["--loop", "TC1", "--span", "0..3000", "--identify", "--json"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    validate_schema("validate.schema.json", &doc);
    let tc1 = loop_of(&doc, "TC1");
    assert_eq!(tc1["model_source"], "identified");
    assert!(tc1["skipped"].as_array().unwrap().is_empty(), "{}", tc1["skipped"]);
    assert!(tc1["robust"]["propositions"].as_array().unwrap().len() == 3);
}

#[test]
fn bad_validation_input_is_one_line_and_exit_2() {
    let base = || {
        let mut c = bin();
        c.args(["validate", "fm", &log(), "--plant", &plant()]);
        c
    };
    assert_bad_input(base().args(["--loop", "XX9"]), &["--loop", "XX9", "TC1"]);
    assert_bad_input(base().args(["--reference", "3h..1h"]), &["--reference", "selects no samples"]);
    assert_bad_input(base().args(["--reference", "banana"]), &["--reference", "FROM..TO"]);
    assert_bad_input(base().args(["--gamma", "1.5"]), &["γ", "0 < γ < 1"]);
    assert_bad_input(base().args(["--lambda", "0"]), &["lambda"]);
    // A plant whose loop names a tag the log does not have.
    let dir = tmp();
    let text = std::fs::read_to_string(plant())
        .unwrap()
        .replace("pv = \"TC1.pv\"", "pv = \"TC9.pv\"")
        .replace("[tags.\"TC1.pv\"]", "[tags.\"TC9.pv\"]");
    let p = dir.path().join("p.toml");
    std::fs::write(&p, text).unwrap();
    assert_bad_input(bin().args(["validate", "fm", &log(), "--plant"]).arg(&p), &["TC9.pv"]);
}

#[test]
fn mismatch_without_a_model_says_what_to_do_and_identifies_when_asked() {
    let (log, plant) = (sample("mpc-unit.parquet"), sample("mpc-unit.plant.toml"));
    assert_bad_input(bin().args(["mismatch", &log, "--plant", &plant]), &["no model for UNIT", "--identify", "state_space"]);
    assert_bad_input(bin().args(["mismatch", &log, "--plant", &plant, "--app", "NOPE"]), &["NOPE", "UNIT"]);
    let out = bin().args(["mismatch", &log, "--plant", &plant, "--identify", "--order", "4", "--json"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    validate_schema("mismatch.schema.json", &doc);
    assert!(all_numbers_finite(&doc));
    assert_eq!(doc["model"]["source"], "n4sid");
    assert_eq!(doc["model"]["order"], 4);
    assert_eq!(doc["inputs"].as_array().unwrap().len(), 4);
    assert_eq!(doc["outputs"].as_array().unwrap().len(), 4);
    let dofs: Vec<u64> = doc["indices"].as_array().unwrap().iter().map(|i| i["dof"].as_u64().unwrap()).collect();
    // m(s + 1) − n with m = 4 outputs, s = n = 4.
    assert_eq!(dofs[0], 16);
}

/// Empty every `series` and `test_values` the way `replay --json` does
/// (schemas/replay.schema.json).
fn without_series(v: &mut Value) {
    match v {
        Value::Object(m) => {
            for (k, x) in m.iter_mut() {
                if (k == "series" || k == "test_values") && x.is_array() {
                    *x = Value::Array(Vec::new());
                } else if k == "series" && x.get("values").is_some() {
                    x["values"] = Value::Array(Vec::new());
                } else {
                    without_series(x);
                }
            }
        }
        Value::Array(a) => a.iter_mut().for_each(without_series),
        _ => {}
    }
}

/// `replay` validates the loops in batches (two per thread), draws each batch
/// and drops its per-sample series: the five loops of the two-tank sample
/// come out as `validate all` finds them, every one drawn in the recording,
/// and the same for 1 and 2 threads (3 and 2 batches).
#[test]
fn replay_validates_every_loop_in_batches_as_validate_does() {
    let dir = tmp();
    let (log, plant) = (sample("plant-oscillation.mcap"), sample("plant-oscillation.plant.toml"));
    let out = bin().args(["validate", "all", &log, "--plant", &plant, "--json", "-q"]).output().unwrap();
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", String::from_utf8_lossy(&out.stderr));
    let mut want = json(&out);
    without_series(&mut want);
    let mut docs = Vec::new();
    for threads in ["1", "2"] {
        let rrd = dir.path().join("r.rrd");
        let out = bin()
            .args(["replay", &log, "--plant", &plant, "--json", "-q", "--rrd"])
            .arg(&rrd)
            .env("RAYON_NUM_THREADS", threads)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
        let mut doc = json(&out);
        validate_schema("replay.schema.json", &doc);
        let loops = doc["validation"]["loops"].as_array().unwrap();
        assert_eq!(loops.len(), 5, "every loop with a model");
        assert_eq!(doc["validation"], want, "replay's validation is validate's, series aside");
        let entities: Vec<&str> = doc["recording"]["entities"].as_array().unwrap().iter().map(|e| e["path"].as_str().unwrap()).collect();
        for l in loops {
            let name = l["loop"].as_str().unwrap();
            for what in ["fm/fm", "robust/proposition_6_4_1/worst"] {
                let path = format!("/diag/validation/{name}/{what}");
                assert!(entities.contains(&path.as_str()), "{path} not drawn");
            }
        }
        doc["recording"]["recording_id"] = Value::Null;
        docs.push(doc);
    }
    assert_eq!(docs[0], docs[1], "1 and 2 threads");
}

/// plant-oscillation: TC1's robust-stability alarms fall while MPC TK moves
/// its set point (no TC1 model changes in the truth): replay's summary
/// names the alarm and, beside it, the documented limit.
#[test]
fn replay_summary_puts_the_caveat_beside_the_alarm() {
    let dir = tmp();
    let out = bin()
        .args(["replay", &sample("plant-oscillation.mcap"), "--plant", &sample("plant-oscillation.plant.toml"), "--rrd"])
        .arg(dir.path().join("r.rrd"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let err = String::from_utf8_lossy(&out.stderr);
    let line = err.lines().position(|l| l.contains("alarms on: TC1")).unwrap_or_else(|| panic!("{err}"));
    let next = err.lines().nth(line + 1).unwrap_or_default();
    assert!(next.trim_start().starts_with("TC1:") && next.contains("may not mean a model change"), "{next}");
}
