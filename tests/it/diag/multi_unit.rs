//! A plant of the scale scenarios' shape, small enough for the suite
//! (`tests/data/multi-unit-3w.scenario.toml`, written by
//! `scripts/scale-scenario.py`): 8 units over three weeks at 1 min, two
//! MPCs, three sticky feed valves (FC021 under the first MPC, FC051 under
//! the second, FC081 under none). The oscillation command runs with its
//! default windows, as a user would; the verdicts are checked against the
//! simulator's truth.

use std::path::PathBuf;

use crate::common::{bin, json, tmp};
use serde_json::Value;

#[test]
fn default_windows_find_the_sticky_valves_and_name_no_wrong_root_cause() {
    let dir = tmp();
    let scenario = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data/multi-unit-3w.scenario.toml");
    let log = dir.path().join("mu.parquet");
    bin().args(["simulate"]).arg(&scenario).arg("-o").arg(&log).arg("-q").assert().success();
    let plant = dir.path().join("mu.plant.toml");
    let truth: Value = serde_json::from_str(&std::fs::read_to_string(dir.path().join("mu.truth.json")).unwrap()).unwrap();
    let sticky: Vec<&str> = truth["stiction"].as_array().unwrap().iter().map(|s| s["loop"].as_str().unwrap()).collect();
    assert_eq!(sticky, ["FC021", "FC051", "FC081"]);

    let out = bin().arg("oscillation").arg(&log).arg("--plant").arg(&plant).arg("--json").output().unwrap();
    assert!(matches!(out.status.code(), Some(0 | 1)), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json(&out);
    // Three weeks at 1 min: automatic windows of 4 096 samples every 2 048.
    assert_eq!(r["windowing"]["mode"], "auto");
    assert_eq!(r["windowing"]["length"], 4096);
    assert_eq!(r["windowing"]["windows"], 14);
    let fundamentals: Vec<&Value> = r["diagnosis"].as_array().unwrap().iter().filter(|d| d["harmonic_of"].is_null()).collect();
    let roots: Vec<&str> = fundamentals.iter().filter_map(|d| d["root_cause"].as_str()).collect();
    let headlines: Vec<&str> = fundamentals.iter().map(|d| d["headline"].as_str().unwrap()).collect();
    // No oscillation is pinned on a loop whose valve is fine.
    for rc in &roots {
        assert!(sticky.contains(rc), "root cause {rc} is not a sticky valve: {headlines:#?}");
    }
    // The regular limit cycle outside the MPCs, and the one under the first
    // MPC, each with its own root cause (two sources at similar periods).
    for want in ["FC081", "FC021"] {
        assert!(roots.contains(&want), "{want} not named: {headlines:#?}");
    }
    // One diagnosis per oscillation: no sticky valve is the root cause of
    // two oscillations that are not harmonics of each other.
    for s in &sticky {
        assert!(roots.iter().filter(|r| *r == s).count() <= 1, "{s} named twice: {headlines:#?}");
    }
}
