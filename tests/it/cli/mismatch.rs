//! `forensics mismatch` and `forensics replay` end to end on the committed
//! §4.4 sample (`sample-logs/parity-demo.*`): the real binary, JSON checked
//! against the schemas by an independent validator (PyPI `jsonschema`),
//! findings against the simulator's ground truth (A = 1.1·A₀ from sample
//! 500), exit codes, the `.rrd`, and bad input (one line, exit 2).

use std::path::PathBuf;

use crate::common::{assert_bad_input, bin, json, tmp, validate_schema};
use serde_json::Value;

fn sample(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sample-logs").join(name).display().to_string()
}

fn log() -> String {
    sample("parity-demo.mcap")
}

fn plant() -> String {
    sample("parity-demo.plant.toml")
}

/// The first sample with the changed A (ground truth `at_sample`); y(501) is
/// the first output it reaches.
const CHANGE: u64 = 500;

/// The thesis's setting: reference period before the change, η_AC from 600.
fn thesis_args() -> Vec<String> {
    ["mismatch", &log(), "--plant", &plant(), "--reference", "0..500", "--kf", "600"].map(String::from).to_vec()
}

fn index<'a>(doc: &'a Value, name: &str) -> &'a Value {
    doc["indices"].as_array().unwrap().iter().find(|i| i["index"] == name).unwrap_or_else(|| panic!("no index {name}"))
}

fn starts(alarms: &Value) -> Vec<u64> {
    alarms.as_array().unwrap().iter().map(|a| a["start_sample"].as_u64().unwrap()).collect()
}

#[test]
fn the_truth_of_the_sample_is_what_the_test_expects() {
    let truth: Value = serde_json::from_str(&std::fs::read_to_string(sample("parity-demo.truth.json")).unwrap()).unwrap();
    let sys = &truth["systems"][0];
    assert_eq!(sys["model"], "SS_SYS");
    assert_eq!(sys["changes"][0]["at_sample"], CHANGE);
    assert_eq!(sys["changes"][0]["matrices"], serde_json::json!(["A"]));
    // Noise-to-signal ratios close to the thesis's case 1 (11.19 %, 2.73 %).
    let nsr: Vec<f64> = sys["nsr_pct"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect();
    assert!((nsr[0] - 11.19).abs() < 0.3 && (nsr[1] - 2.73).abs() < 0.1, "{nsr:?}");
}

#[test]
fn mismatch_finds_the_change_of_a_after_sample_500() {
    let dir = tmp();
    let rrd = dir.path().join("m.rrd");
    let out = bin().args(thesis_args()).arg("--json").arg("--rrd").arg(&rrd).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    validate_schema("mismatch.schema.json", &doc);
    assert_eq!(doc["app"], "SYS");
    assert_eq!(doc["model"]["source"], "plant_file");
    assert_eq!(doc["model"]["name"], "SS_SYS");
    assert_eq!((doc["reference_start"].as_u64(), doc["reference_end"].as_u64(), doc["k_f"].as_u64()), (Some(0), Some(500), Some(600)));
    // m(s + 1) − rank Γ_s with m = 4 outputs, s = n = 2: 12 − 2.
    let abc = index(&doc, "eta_abc");
    assert_eq!(abc["dof"], 10);
    let s = starts(&abc["alarms"]);
    assert!(!s.is_empty() && s.iter().all(|&k| k > CHANGE), "η_ABC alarms start at {s:?}");
    assert!(s[0] <= CHANGE + 20, "η_ABC is late: first alarm at {}", s[0]);
    assert_eq!(starts(&doc["alarms"]), s, "the top-level alarms are η_ABC's");
    // η_AC (from k_f) alarms too, η_C does not: A (C is not changed).
    let ac = starts(&index(&doc, "eta_ac")["alarms"]);
    assert!(!ac.is_empty() && ac.iter().all(|&k| k >= 600), "η_AC alarms start at {ac:?}");
    assert!(index(&doc, "eta_c")["alarms"].as_array().unwrap().is_empty());
    assert_eq!(doc["verdict"], "A or AB", "{}", doc["verdict_reason"]);
    assert!(std::fs::metadata(&rrd).unwrap().len() > 10_000);
}

#[test]
fn fail_on_mismatch_exits_1() {
    let out = bin().args(thesis_args()).args(["--fail-on", "mismatch"]).output().unwrap();
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("SS_SYS (plant file)") && text.contains("\"A or AB\""), "{text}");
}

#[test]
fn replay_carries_the_mismatch_test() {
    let dir = tmp();
    let rrd = dir.path().join("r.rrd");
    let out = bin().args(["replay", &log(), "--plant", &plant(), "--reference", "0..500", "--json", "--rrd"]).arg(&rrd).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    validate_schema("replay.schema.json", &doc);
    let m = doc["mismatch"].as_array().expect("a mismatch entry");
    assert_eq!(m.len(), 1);
    assert_eq!((m[0]["app"].as_str(), m[0]["model"]["source"].as_str()), (Some("SYS"), Some("plant_file")));
    // With the reference period before the change, as `mismatch` itself.
    assert_eq!(m[0]["verdict"], "A or AB");
    // Per-sample series are in the recording, not the JSON.
    assert_eq!(m[0]["series"], serde_json::json!([]));
    assert!(m[0]["indices"].as_array().unwrap().iter().all(|i| i["series"]["values"] == serde_json::json!([])));
    assert!(m[0]["alarms"].as_array().unwrap().iter().all(|a| a["start_sample"].as_u64().unwrap() > 500));
    assert!(doc.get("model_errors").is_none(), "{}", doc["model_errors"]);
    assert!(std::fs::metadata(&rrd).unwrap().len() > 10_000);
}

#[test]
fn bad_mismatch_input_is_one_line_and_exit_2() {
    let base = || {
        let mut c = bin();
        c.args(["mismatch", &log(), "--plant", &plant()]);
        c
    };
    assert_bad_input(base().args(["--app", "NOPE"]), &["NOPE", "SYS"]);
    assert_bad_input(base().args(["--reference", "banana"]), &["--reference"]);
    assert_bad_input(base().args(["--alpha", "2"]), &["alpha"]);
}
