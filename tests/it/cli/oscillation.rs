//! `forensics oscillation` end to end on the committed sample log: the real
//! binary, its JSON checked against `schemas/oscillation.schema.json` by an
//! independent validator (PyPI `jsonschema`), the diagnosis against the
//! simulator's ground truth, the `.rrd` read back with rerun's own decoder,
//! exit codes and every class of bad input.

use crate::common;

use std::collections::BTreeMap;
use std::io::BufReader;
use std::path::{Path, PathBuf};

use crate::common::{assert_bad_input, bin, json, tmp, validate_schema as validate};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
use rerun::{StoreKind, TextLog};
use serde_json::Value;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sample(name: &str) -> String {
    root().join("sample-logs").join(name).display().to_string()
}

fn log() -> String {
    sample("plant-oscillation.mcap")
}

fn plant() -> String {
    sample("plant-oscillation.plant.toml")
}

fn run_json(args: &[&str]) -> Value {
    let out = bin().args(args).arg("--json").output().expect("runs");
    assert!(matches!(out.status.code(), Some(0 | 1)), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    json(&out)
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array().unwrap_or_else(|| panic!("not an array: {v}")).iter().map(|s| s.as_str().unwrap().to_string()).collect()
}

fn truth_period_s() -> f64 {
    let t: Value = serde_json::from_str(&std::fs::read_to_string(sample("plant-oscillation.truth.json")).unwrap()).unwrap();
    t["stiction"][0]["period_s"].as_f64().expect("the sample's truth has the FC1 limit-cycle period")
}

#[test]
fn sample_log_names_the_sticky_feed_valve() {
    let r = run_json(&["oscillation", &log(), "--plant", &plant()]);
    validate("oscillation.schema.json", &r);
    assert_eq!(r["windows"].as_array().unwrap().len(), 1, "no --window: the whole log is one window");
    let w = &r["windows"][0];
    let filled: Vec<&str> = w["filled"].as_array().unwrap().iter().map(|f| f["tag"].as_str().unwrap()).collect();
    assert_eq!(filled, ["LC2.pv", "TC1.pv"], "the 10-min gap and the 15-min bad stretch are bridged and said so");
    let d = &r["diagnosis"][0];
    let period = d["period_s"].as_f64().unwrap();
    let truth = truth_period_s();
    assert!((period / truth - 1.0).abs() < 0.05, "period {period} s vs simulated limit cycle {truth} s");
    let loops = strings(&d["oscillating_loops"]);
    for l in ["FC1", "LC1", "LC2", "TC1"] {
        assert!(loops.contains(&l.to_string()), "{l} oscillates: {loops:?}");
    }
    assert!(!loops.contains(&"PC1".to_string()), "PC1 is on another vessel: {loops:?}");
    assert_eq!(strings(&d["digraph_candidates"]), ["FC1"]);
    assert_eq!(d["root_cause"], "FC1");
    assert_eq!(strings(&r["root_cause_candidates"])[0], "FC1");
    assert!(d["reasoning"].as_array().unwrap().last().unwrap().as_str().unwrap().contains("FC1 is the most likely root cause"));
    // Harmonics of the stick-slip wave are reported as such, not as sources.
    for h in r["diagnosis"].as_array().unwrap().iter().skip(1) {
        if let Some(of) = h["harmonic_of"].as_u64() {
            assert!(of < h["rank"].as_u64().unwrap());
        }
    }
    assert_eq!(r["diagnosis"][1]["harmonic_of"], 1, "the 2nd oscillation is the cycle's 2nd harmonic");
    // Per loop.
    let by_loop: BTreeMap<String, &Value> =
        r["loops"].as_array().unwrap().iter().map(|l| (l["loop"].as_str().unwrap().to_string(), l)).collect();
    let fc1 = by_loop["FC1"];
    assert_eq!(fc1["verdict"], "stiction");
    let s = fc1["apparent_stiction_pct"].as_f64().unwrap();
    assert!((1.5..=4.5).contains(&s), "apparent stiction {s} % for S = 3 %");
    assert_ne!(by_loop["PC1"]["verdict"], "stiction");
    // The digraph, as the plant file draws it (FC1 → LC1 → LC2, TC1).
    assert_eq!(strings(&r["reachability"]["nodes"]), ["FC1", "LC1", "LC2", "TC1", "PC1"]);
    assert_eq!(r["reachability"]["matrix"][0], serde_json::json!([1, 1, 1, 1, 0]));
    assert_eq!(r["adjacency"]["matrix"][4], serde_json::json!([0, 0, 0, 0, 1]));
    // OCI only for oscillating tags, with the threshold beside the statistics.
    assert!((r["threshold"].as_f64().unwrap() - 13.8155).abs() < 1e-3);
    for p in w["peaks"].as_array().unwrap() {
        for t in p["tags"].as_array().unwrap() {
            assert_eq!(t["significant"].as_bool().unwrap(), t["statistic"].as_f64().unwrap() > r["threshold"].as_f64().unwrap());
            assert_eq!(t["oci"].is_null(), !t["significant"].as_bool().unwrap() || p["oscillating"].as_array().unwrap().len() < 2);
        }
    }
    // The spectral PCA baseline, side by side: shares sum to 1, and the
    // sticky loop's pv and op have one spectral shape.
    let ev: f64 = w["spca"]["explained_variance"].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).sum();
    assert!((ev - 1.0).abs() < 1e-9, "{ev}");
    let clusters = w["spca"]["clusters"].as_array().unwrap();
    assert!(
        clusters.iter().any(|g| {
            let g = strings(g);
            g.contains(&"FC1.pv".into()) && g.contains(&"FC1.op".into())
        }),
        "{clusters:?}"
    );
    assert!(d["reasoning"].as_array().unwrap().iter().any(|s| s.as_str().unwrap().contains("spectral PCA baseline")));
    // The human report says the same.
    let out = bin().args(["oscillation", &log(), "--plant", &plant()]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success());
    assert!(text.contains("root cause   FC1") && text.contains("FC1 can reach every oscillating loop"), "{text}");
}

#[test]
fn windows_show_when_it_is_there_and_what_was_left_out() {
    let r = run_json(&["oscillation", &log(), "--plant", &plant(), "--window", "2h", "--step", "1h"]);
    validate("oscillation.schema.json", &r);
    let ws = r["windows"].as_array().unwrap();
    assert_eq!(ws.len(), 5);
    assert_eq!(ws[1]["start"], "2024-03-04T07:00:00Z");
    // 07:00–09:00 holds LC2.pv's 10-min gap: 8.3 % > 5 % may be bridged.
    let ex = ws[1]["excluded"].as_array().unwrap();
    assert!(ex.iter().any(|e| e["tag"] == "LC2.pv" && e["reason"].as_str().unwrap().contains("--max-fill")), "{ex:?}");
    let d = &r["diagnosis"][0];
    assert_eq!(d["windows"], 5, "the limit cycle runs the whole log");
    assert_eq!(d["first_seen"], "2024-03-04T06:00:00Z");
    assert_eq!(d["root_cause"], "FC1");
    // Every peak belongs to a diagnosis.
    let ranks = r["diagnosis"].as_array().unwrap().len() as u64;
    for w in ws {
        for p in w["peaks"].as_array().unwrap() {
            let o = p["oscillation"].as_u64().unwrap();
            assert!((1..=ranks).contains(&o));
        }
    }
    // A wider fill limit keeps LC2.pv in.
    let r = run_json(&["oscillation", &log(), "--plant", &plant(), "--window", "2h", "--step", "1h", "--max-fill", "0.1"]);
    assert!(r["windows"][1]["excluded"].as_array().unwrap().is_empty());
}

#[test]
fn no_data_needs_only_the_plant() {
    let r = run_json(&["oscillation", "--no-data", "--plant", &plant(), "--oscillating", "LC2,TC1"]);
    validate("oscillation.schema.json", &r);
    // The MPC TK moves both LC2's and TC1's set points: each reaches the
    // other through it ([digraph] mpc_edges), so they explain themselves
    // best; LC1 and FC1 reach both through the flowsheet (§3.5.2).
    assert_eq!(strings(&r["root_cause_candidates"]), ["LC2", "TC1", "LC1", "FC1"], "{}", r["implied_edges"]);
    let implied: Vec<(String, String)> = r["implied_edges"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| (e["from"].as_str().unwrap().to_string(), e["to"].as_str().unwrap().to_string()))
        .collect();
    assert_eq!(implied, [("TC1".to_string(), "LC2".to_string()), ("LC2".to_string(), "TC1".to_string())]);
    // Without the MPC's edges, the flowsheet alone: LC1 explains LC2 and TC1
    // with the least else disturbed.
    let dir = tmp();
    let text = std::fs::read_to_string(plant()).unwrap();
    let flowsheet = dir.path().join("flowsheet.plant.toml");
    assert!(text.contains("mpc_edges = true"));
    std::fs::write(&flowsheet, text.replacen("mpc_edges = true", "mpc_edges = false", 1)).unwrap();
    let r = run_json(&["oscillation", "--no-data", "--plant", flowsheet.to_str().unwrap(), "--oscillating", "LC2,TC1"]);
    assert_eq!(strings(&r["root_cause_candidates"]), ["LC1", "FC1"], "LC1 explains LC2 and TC1 with the least else disturbed");
    assert!(r["implied_edges"].as_array().unwrap().is_empty());
    assert!(r["windows"].as_array().unwrap().is_empty() && r["loops"].as_array().unwrap().is_empty());
    let r = run_json(&["oscillation", "--no-data", "--plant", &plant()]);
    assert!(strings(&r["root_cause_candidates"]).is_empty(), "PC1 is independent: no single loop reaches every loop");
    let out = bin().args(["oscillation", "--no-data", "--plant", &plant(), "--oscillating", "LC1,LC2"]).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("Loops that can reach LC1, LC2: LC1, FC1"), "{text}");
    assert!(text.contains("Reachability of the control-loop digraph"), "{text}");
}

#[test]
fn fail_on_sets_exit_code_one() {
    for (kind, code) in [("stiction", 1), ("root-cause", 1), ("oscillation", 1), ("nonlinear", 1)] {
        let out = bin().args(["oscillation", &log(), "--plant", &plant(), "--fail-on", kind, "-q"]).output().unwrap();
        assert_eq!(out.status.code(), Some(code), "--fail-on {kind}");
    }
    // White noise: nothing to find.
    let dir = tmp();
    let mut log = forensics::frame::RawLog::default();
    let mut s = 0x9e3779b97f4a7c15u64;
    for j in 0..6 {
        let mut t = forensics::frame::TagSeries::new(format!("T{j}.pv"));
        for k in 0..4096i64 {
            s ^= s << 13;
            s ^= s >> 7;
            s ^= s << 17;
            t.push(common::T0 + k * common::SEC, (s >> 11) as f64 / (1u64 << 53) as f64, forensics::frame::Quality::Good);
        }
        log.series.push(t);
    }
    log.normalise();
    let p = common::write(dir.path(), "noise.parquet", &log, forensics::source::Format::ParquetWide);
    let out = bin().args(["oscillation", p.to_str().unwrap(), "--fail-on", "oscillation", "--json"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json(&out);
    validate("oscillation.schema.json", &r);
    assert!(r["diagnosis"].as_array().unwrap().is_empty());
    assert!(r["loops"].as_array().unwrap().is_empty() && r["reachability"].is_null(), "no plant: no loops, no digraph");
}

#[test]
fn bad_input_is_one_clear_line_and_exit_two() {
    let dir = tmp();
    assert_bad_input(bin().args(["oscillation", "--no-data", "--plant", &plant(), "--oscillating", "LC3"]), &["LC3"]);
    assert_bad_input(bin().args(["oscillation", &log(), "--window", "10h"]), &["--window", "longer than the log"]);
    assert_bad_input(bin().args(["oscillation", &log(), "--max-fill", "2"]), &["--max-fill"]);
    assert_bad_input(bin().args(["oscillation", &log(), "--alpha", "1.5"]), &["alpha"]);
    let opts = dir.path().join("opts.toml");
    std::fs::write(&opts, "[oscillation.peaks]\nmin_ratio = 3\nbogus = 1\n").unwrap();
    assert_bad_input(bin().args(["oscillation", &log(), "--options", opts.to_str().unwrap()]), &["opts.toml", "bogus"]);
    assert_bad_input(bin().args(["oscillation", &log(), "--options", "/no/such/opts.toml"]), &["/no/such/opts.toml"]);
    assert_bad_input(bin().args(["oscillation", "/no/such/log.mcap"]), &["/no/such/log.mcap"]);
    // Usage errors are clap's (several lines), still exit 2.
    let out = bin().args(["oscillation", "--no-data"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let out = bin().args(["oscillation"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

/// Per entity path: (temporal rows, static rows, texts).
type Entities = BTreeMap<String, (usize, usize, Vec<String>)>;

/// The recording's entities, and how many blueprint messages it holds.
fn decode(path: &Path) -> (Entities, usize) {
    let text = TextLog::descriptor_text().component;
    let mut out = Entities::new();
    let mut blueprint = 0;
    for msg in DecoderApp::decode_lazy(BufReader::new(std::fs::File::open(path).unwrap())) {
        let msg = msg.expect("decodes");
        if msg.store_id().kind() != StoreKind::Recording {
            blueprint += 1;
            continue;
        }
        let LogMsg::ArrowMsg(_, arrow) = &msg else { continue };
        let chunk = Chunk::from_arrow_msg(arrow).expect("chunk");
        let e = out.entry(chunk.entity_path().to_string()).or_default();
        if chunk.is_static() {
            e.1 += chunk.num_rows();
        } else {
            let tl = chunk.timelines();
            assert!(tl.contains_key(&"time".into()) && tl.contains_key(&"sample".into()), "{}: both timelines", chunk.entity_path());
            e.0 += chunk.num_rows();
        }
        e.2.extend(chunk.iter_slices::<String>(text).flat_map(|s| s.into_iter().map(|s| s.to_string())));
    }
    (out, blueprint)
}

#[test]
fn recording_holds_the_findings() {
    let dir = tmp();
    let rrd = dir.path().join("osc.rrd");
    let out = bin().args(["oscillation", &log(), "--plant", &plant(), "--rrd", rrd.to_str().unwrap(), "-q"]).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let (e, blueprint) = decode(&rrd);
    assert!(blueprint > 0, "a layout is sent");
    let has = |p: &str| e.get(p).unwrap_or_else(|| panic!("{p} missing; have {:?}", e.keys().collect::<Vec<_>>()));
    assert_eq!(has("/diag/oscillation/envelope").0, 1, "one envelope per window");
    let diag = has("/diag/oscillation/diagnosis");
    assert!(diag.2.iter().any(|t| t.contains("root cause FC1")), "{:?}", diag.2);
    assert!(has("/diag/oscillation/osc1/statistic/FC1.op").0 >= 1);
    assert!(has("/diag/oscillation/osc1/limit").0 >= 1, "the χ² limit is drawn beside the statistics");
    assert!(has("/diag/oscillation/osc1/summary").1 >= 1);
    for l in ["FC1", "LC1", "LC2", "TC1", "PC1"] {
        assert!(has(&format!("/diag/oscillation/loops/{l}/bicoherence")).1 >= 1, "{l} bicoherence image");
        assert!(has(&format!("/diag/oscillation/loops/{l}/pv_op")).1 >= 1, "{l} pv–op scatter");
    }
    assert!(has("/diag/oscillation/loops/FC1/pv_op/ellipse").1 >= 1);
    // The stiction assessment: its table for every loop with an op, and
    // the fitted model drawn over the data where the Hammerstein fit ran.
    for l in ["FC1", "LC1", "LC2", "TC1", "PC1"] {
        let table = has(&format!("/diag/oscillation/loops/{l}/stiction"));
        assert!(table.1 >= 1, "{l} stiction table");
    }
    assert!(has("/diag/oscillation/loops/FC1/stiction_pv_op").1 >= 1, "FC1 pv–op data under the model");
    assert!(has("/diag/oscillation/loops/FC1/stiction_pv_op/model").1 >= 1, "FC1 fitted stiction model");
    for m in ["adjacency", "reachability", "table"] {
        assert!(has(&format!("/diag/oscillation/digraph/{m}")).1 >= 1, "{m}");
    }
    // The raw tags are there too, on the plant's paths.
    assert!(has("/plant/tank1/FC1/op").0 > 20_000);
}

#[test]
fn replay_carries_the_diagnosis_and_every_json_matches_its_schema() {
    let dir = tmp();
    let rrd = dir.path().join("replay.rrd");
    let r = run_json(&["replay", &log(), "--plant", &plant(), "--rrd", rrd.to_str().unwrap()]);
    validate("replay.schema.json", &r);
    assert_eq!(r["oscillation"]["diagnosis"][0]["root_cause"], "FC1");
    let (e, _) = decode(&rrd);
    assert!(e.contains_key("/diag/oscillation/envelope") && e.contains_key("/events/periods"));
    let r = run_json(&["replay", &log(), "--plant", &plant(), "--rrd", rrd.to_str().unwrap(), "--no-diagnostics"]);
    validate("replay.schema.json", &r);
    assert!(r["oscillation"].is_null());
    validate("info.schema.json", &run_json(&["info", &log()]));
    validate("segment.schema.json", &run_json(&["segment", &log(), "--plant", &plant()]));
}

#[test]
fn replay_every_sample_and_overview_flags_change_the_recording() {
    let dir = tmp();
    let entities = |r: &Value| r["recording"]["entities"].as_array().unwrap().clone();
    let total = |r: &Value, field: &str| entities(r).iter().map(|e| e[field].as_u64().unwrap()).sum::<u64>();
    let rrd = dir.path().join("default.rrd");
    let default = run_json(&["replay", &log(), "--plant", &plant(), "--no-diagnostics", "--rrd", rrd.to_str().unwrap()]);
    validate("replay.schema.json", &default);
    // The sample log's set points are flat: their repeats are left out.
    assert!(total(&default, "repeats") > 0, "{default}");
    assert!(!entities(&default).iter().any(|e| e["path"].as_str().unwrap().starts_with("/overview/")), "short log: no overview");
    let rrd = dir.path().join("every.rrd");
    let every = run_json(&[
        "replay",
        &log(),
        "--plant",
        &plant(),
        "--no-diagnostics",
        "--every-sample",
        "--overview-above",
        "0",
        "--rrd",
        rrd.to_str().unwrap(),
    ]);
    validate("replay.schema.json", &every);
    assert_eq!(total(&every, "repeats"), 0);
    let tags = |r: &Value| {
        entities(r)
            .iter()
            .filter(|e| !e["path"].as_str().unwrap().starts_with("/overview/"))
            .map(|e| e["values"].as_u64().unwrap())
            .sum::<u64>()
    };
    assert_eq!(tags(&every), tags(&default) + total(&default, "repeats"), "every sample sent: the repeats come back");
    let (e, _) = decode(&rrd);
    assert!(e.keys().any(|p| p.starts_with("/overview/plant/")), "overview asked for: {:?}", e.keys().collect::<Vec<_>>());
}

#[test]
fn awkward_logs_give_answers_or_reasons_never_nan() {
    let dir = tmp();
    // Jitter, a gap, bad quality, a NaN, a 1e-300 tag with an odd name, an MPC flag.
    let p = common::write(dir.path(), "small.mcap", &common::small_log(600), forensics::source::Format::Mcap);
    let plant = dir.path().join("small.plant.toml");
    std::fs::write(&plant, common::SMALL_PLANT).unwrap();
    let r = run_json(&["oscillation", p.to_str().unwrap(), "--plant", plant.to_str().unwrap()]);
    validate("oscillation.schema.json", &r);
    let w = &r["windows"][0];
    let filled: Vec<&str> = w["filled"].as_array().unwrap().iter().map(|f| f["tag"].as_str().unwrap()).collect();
    assert!(filled.contains(&"unit 2/température °C"), "the NaN is bridged and said so: {w}");
    assert!(!r["tags"].as_array().unwrap().iter().any(|t| t == "APP.on"), "the MPC status flag is not a process signal");
    assert_eq!(r["loops"][0]["loop"], "LC1");
    // The bicoherence's numbers, or its reason and the stiction assessment
    // deciding in its stead, or a plain "cannot judge".
    let l0 = &r["loops"][0];
    let by_assessment = l0["reason"].as_str().unwrap().contains("the stiction assessment") && l0["stiction"].is_object();
    assert!(l0["verdict"] == "not_computable" || l0["ngi"].is_number() || by_assessment, "{l0}");
    assert!(!r["loops"][0]["reason"].as_str().unwrap().is_empty());
    // Two samples: too few for any spectrum, said per window, exit 0.
    let mut two = common::small_log(2);
    two.series.retain(|s| s.tag == "LC1.op");
    let p = common::write(dir.path(), "two.parquet", &two, forensics::source::Format::ParquetWide);
    let out = bin().args(["oscillation", p.to_str().unwrap(), "--json"]).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let r = json(&out);
    validate("oscillation.schema.json", &r);
    assert!(r["windows"][0]["not_computable"].is_string(), "{r}");
}
