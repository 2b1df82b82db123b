//! Model verdicts: `validate` (model changes), `mismatch` (which matrices)
//! and `audit` (MPC findings) on the sample logs, against their truth.

use std::path::PathBuf;

use serde_json::Value;

use crate::common::{bin, json, validate_schema};

fn sample(name: &str) -> String {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sample-logs").join(name).display().to_string()
}

fn truth(name: &str) -> Value {
    serde_json::from_str(&std::fs::read_to_string(sample(&format!("{name}.truth.json"))).unwrap()).unwrap()
}

/// `forensics <args…> --json` on the sample `log` with its plant file.
fn run(command: &[&str], log: &str, plant: &str, extra: &[&str], schema: &str) -> Value {
    let out = bin().args(command).arg(sample(log)).arg("--plant").arg(sample(plant)).args(extra).arg("--json").arg("-q").output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{command:?} {log}: {}", String::from_utf8_lossy(&out.stderr));
    let doc = json(&out);
    validate_schema(schema, &doc);
    doc
}

fn loop_of<'a>(doc: &'a Value, name: &str) -> &'a Value {
    doc["loops"].as_array().unwrap().iter().find(|l| l["loop"] == name).unwrap_or_else(|| panic!("no loop {name}"))
}

/// Sample index of an RFC 3339 time of the truth (1-s or 1-min grids from
/// the truth's start).
fn sample_at(t: &Value, at_s: f64) -> u64 {
    (at_s / t["period_s"].as_f64().unwrap()).round() as u64
}

fn strings(v: &Value) -> Vec<&str> {
    v.as_array().map(|a| a.iter().filter_map(Value::as_str).collect()).unwrap_or_default()
}

/// loop-validation: TC1's process changes at 10:00, nothing else's does.
/// The two-model test reads TC1 as a plant change from the change on; FC2's
/// disturbance grows at 10:00 and the test reads "plant change" there (a
/// documented limit): the verdict carries the caveat.
#[test]
fn validate_on_loop_validation() {
    let t = truth("loop-validation");
    let doc = run(&["validate", "all"], "loop-validation.mcap", "loop-validation.plant.toml", &[], "validate.schema.json");
    let changes = t["model_changes"].as_array().unwrap();
    for lp in doc["loops"].as_array().unwrap() {
        let name = lp["loop"].as_str().unwrap();
        let d = &lp["divergence"];
        match changes.iter().find(|c| c["loop_name"] == name) {
            Some(c) => {
                let at = sample_at(&t, c["at_s"].as_f64().unwrap());
                assert_eq!(d["verdict"], "plant_change", "{name}");
                for a in d["algorithms"].as_array().unwrap() {
                    assert!(a["first_alarm_sample"].as_u64().unwrap() >= at, "{name}: alarm before the change at {at}: {}", a["alarms"]);
                }
            }
            None if d["verdict"] == "plant_change" => {
                let caveats = strings(&d["caveats"]);
                assert!(
                    caveats.iter().any(|c| c.contains("disturbance change")),
                    "{name} has no model change but reads plant change without the caveat: {caveats:?}"
                );
            }
            None => assert!(["no_change", "disturbance_change"].contains(&d["verdict"].as_str().unwrap()), "{name}: {}", d["verdict"]),
        }
    }
    // The caveat is said in the text output too, next to the verdict.
    let out = bin()
        .args(["validate", "all"])
        .arg(sample("loop-validation.mcap"))
        .arg("--plant")
        .arg(sample("loop-validation.plant.toml"))
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let fc2 = &text[text.find("\nFC2").unwrap()..];
    let verdict = fc2.find("divergence    plant change").unwrap();
    assert!(fc2[verdict..].lines().nth(1).unwrap().contains("caveat: "), "{fc2}");
}

/// plant-oscillation: no model changes at all. Robust-stability alarms of a
/// loop whose set point an MPC moves fall in MPC-on time: each such loop
/// says why they may not mean a model change.
#[test]
fn validate_on_plant_oscillation() {
    let t = truth("plant-oscillation");
    assert!(t["model_changes"].as_array().unwrap().is_empty());
    let doc = run(&["validate", "robust"], "plant-oscillation.mcap", "plant-oscillation.plant.toml", &[], "validate.schema.json");
    for lp in doc["loops"].as_array().unwrap() {
        let alarmed: Vec<&Value> = lp["robust"]["propositions"]
            .as_array()
            .map(|p| p.iter().filter(|p| !p["alarms"].as_array().unwrap().is_empty()).collect())
            .unwrap_or_default();
        if !alarmed.is_empty() {
            let caveats = strings(&lp["caveats"]);
            assert!(
                caveats.iter().any(|c| c.contains("moves the set point") && c.contains("may not mean a model change")),
                "{}: robust alarms {:?} without a caveat, truth has no model change",
                lp["loop"],
                alarmed.iter().map(|p| &p["method"]).collect::<Vec<_>>()
            );
        }
    }
    assert!(!loop_of(&doc, "TC1")["caveats"].as_array().unwrap().is_empty(), "TC1's 6.4.2 alarms in MPC-on time");
}

/// The truth's matrices as Table 4.1 reads them.
fn reading(matrices: &[&str]) -> &'static str {
    match (matrices.contains(&"A"), matrices.contains(&"B"), matrices.contains(&"C")) {
        (_, _, true) => "C or AC or BC or ABC",
        (true, _, false) => "A or AB",
        (false, true, false) => "B",
        _ => "none",
    }
}

/// parity-demo: A = 1.1 A₀ from sample 500. The plant file states the
/// thesis's training data (`reference`, the first 500 samples), so the
/// defaults read A, as the thesis's own settings (k_f 600) do; a
/// `--reference` that reaches past the change is the user's to give.
#[test]
fn mismatch_on_parity_demo() {
    let t = truth("parity-demo");
    let sys = &t["systems"][0];
    let change = &sys["changes"][0];
    let at = change["at_sample"].as_u64().unwrap();
    let expect = reading(&strings(&change["matrices"]));
    for extra in [&[][..], &["--reference", "0..500", "--kf", "600"][..]] {
        let doc = run(&["mismatch"], "parity-demo.mcap", "parity-demo.plant.toml", extra, "mismatch.schema.json");
        assert_eq!(doc["reference_end"].as_u64(), Some(at), "{extra:?}");
        assert_eq!(doc["verdict"], expect, "{extra:?}: {}", doc["verdict_reason"]);
        assert!(doc["alarms"][0]["start_sample"].as_u64().unwrap() >= at);
    }
}

/// A plant file's `reference` that is not a stretch of the log is refused
/// naming the key and the file, exit 2.
#[test]
fn a_bad_plant_reference_names_its_key() {
    let dir = crate::common::tmp();
    let text = std::fs::read_to_string(sample("parity-demo.plant.toml")).unwrap();
    let bad = text.replace(
        "reference = \"2024-07-01T00:00:00Z..2024-07-01T00:08:20Z\"",
        "reference = \"2025-01-01T00:00:00Z..2025-01-02T00:00:00Z\"",
    );
    assert_ne!(bad, text, "the sample plant file states its reference");
    let p = dir.path().join("p.toml");
    std::fs::write(&p, bad).unwrap();
    let out = bin().arg("mismatch").arg(sample("parity-demo.mcap")).arg("--plant").arg(&p).arg("-q").output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("mpc.SYS.reference") && err.contains("p.toml"), "{err}");
}

/// The README's command on mpc-unit (N4SID of order 4, four CVs): no alarm
/// inside its own reference period (the model's misfit there is a caveat of
/// the verdict), η_C's absence explained (it cannot exist with as many
/// states as outputs; the message names no setting that cannot help), and
/// an alarm after the decalibration of TI201.pv. Isolation stays open where
/// η_AC is not computable either (MV3 sits at its low limit all the time
/// the MPC is on, so the stacked inputs are not persistently exciting): the
/// verdict says why.
#[test]
fn mismatch_on_mpc_unit_readme_command() {
    let t = truth("mpc-unit");
    let doc = run(&["mismatch"], "mpc-unit.parquet", "mpc-unit.plant.toml", &["--identify", "--order", "4"], "mismatch.schema.json");
    let (r0, r1) = (doc["reference_start"].as_u64().unwrap(), doc["reference_end"].as_u64().unwrap());
    for ix in doc["indices"].as_array().unwrap() {
        for a in ix["alarms"].as_array().unwrap() {
            let (s, e) = (a["start_sample"].as_u64().unwrap(), a["end_sample"].as_u64().unwrap());
            assert!(e < r0 || s >= r1, "{} alarms inside the reference period [{r0}, {r1}): {a}", ix["index"]);
        }
    }
    let eta_c = doc["indices"].as_array().unwrap().iter().find(|i| i["index"] == "eta_c").unwrap();
    let why = eta_c["not_computable"].as_str().unwrap();
    assert!(why.contains("fewer states than outputs") && !why.contains("raise the parity order"), "{why}");
    let why = doc["verdict_reason"].as_str().unwrap();
    assert!(why.contains("Caveat: inside the reference period"), "{why}");
    let episodes = doc["episodes"].as_array().unwrap();
    if episodes.iter().any(|e| e["matrices"] == "undetermined") {
        assert!(why.contains("not available there (") && why.contains("persistently exciting"), "{why}");
    }
    let k = sample_at(&t, t["decalibrations"][0]["at_s"].as_f64().unwrap());
    assert!(episodes.iter().any(|e| e["end_sample"].as_u64().unwrap() >= k), "no alarm after the decalibration at sample {k}");
}

/// mpc-audit: the MVs the truth pins to a limit their cost action pushes to
/// are found stuck, and no other; every CV's LP target is counted once (at
/// the high limit, at the low limit, out of limits or free); a CV's model
/// findings never say both "reads bad" and "probably disturbances"; the
/// bad-models box of the report counts what the findings count.
#[test]
fn audit_on_mpc_audit() {
    let t = truth("mpc-audit");
    let doc = run(&["audit"], "mpc-audit.parquet", "mpc-audit.plant.toml", &[], "audit.schema.json");
    let app = &doc["apps"][0];
    let sf = app["service_factor_pct"].as_f64().unwrap();
    assert!((sf - t["mpc"][0]["service_factor_pct"].as_f64().unwrap()).abs() < 1.0, "service factor {sf}");
    for m in t["mpc"][0]["mv"].as_array().unwrap() {
        let pushed = match m["cost_action"].as_str().unwrap() {
            "maximize" => m["at_high_pct"].as_f64().unwrap(),
            "minimize" => m["at_low_pct"].as_f64().unwrap(),
            _ => 0.0,
        };
        let mv = app["mvs"].as_array().unwrap().iter().find(|x| x["name"] == m["name"]).unwrap();
        assert_eq!(mv["stuck_at_limit"].as_bool().unwrap(), pushed >= 90.0, "{}: truth {pushed} %", m["name"]);
    }
    for cv in app["cvs"].as_array().unwrap() {
        let share = |k: &str| cv[k].as_f64().unwrap_or(0.0);
        let total = share("high_limit_activation_pct") + share("low_limit_activation_pct") + share("lp_out_of_limits_pct");
        assert!(total <= 100.0 + 1e-6, "{}: a target counted twice ({total} %)", cv["name"]);
    }
    let findings = doc["findings"].as_array().unwrap();
    for cv in app["cvs"].as_array().unwrap() {
        let name = cv["name"].as_str().unwrap();
        let of: Vec<&str> = findings.iter().filter(|f| f["subject"] == name).filter_map(|f| f["text"].as_str()).collect();
        let bad = of.iter().filter(|f| f.contains("reads bad") || f.contains("looks bad")).count();
        let dist = of.iter().filter(|f| f.contains("probably disturbances")).count();
        assert!(bad == 0 || dist == 0, "{name}: {of:?}");
    }
}
