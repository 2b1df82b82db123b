//! Limits: odd tag names through every format via
//! `forensics convert`, magnitudes of 1e-300 and 1e300 through the
//! oscillation analysis, a log of 10 000 tags, and a log of 2 samples on
//! every command. Each gives a result or a clear refusal (exit 2, one line),
//! never a panic, a hang or a non-finite number.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use crate::common::*;
use forensics::frame::{Quality, RawLog, TagSeries};
use forensics::source::{self, Format, ReadOptions};
use serde_json::Value;

fn read(p: &Path) -> RawLog {
    source::read(p, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

/// Names tests/it/source/roundtrip.rs does not already try (it has spaces, unicode,
/// a slash and dots in one name): quotes, a leading dash, a comma, a
/// semicolon, a backslash, dots and slashes in odd places, CJK, an emoji.
const ODD: &[&str] = &[
    "plain.pv",
    "with space.pv",
    "-leading-dash",
    "--looks-like-an-option",
    "it's",
    "comma,separated",
    "semi;colon",
    "back\\slash",
    "/leading/slash/",
    "dots..and.",
    "温度/反应器 1",
    "emoji 🌡️",
    " padded ",
];

fn odd_log(n: usize) -> RawLog {
    let series = ODD
        .iter()
        .enumerate()
        .map(|(j, tag)| {
            let mut s = TagSeries::new(*tag);
            for k in 0..n as i64 {
                s.push(T0 + k * SEC, (j as f64 + 1.0) * 0.1 + (k as f64 * 0.37).sin(), Quality::Good);
            }
            s
        })
        .collect();
    let mut log = RawLog { series, ..Default::default() };
    log.normalise();
    log
}

fn same(a: &RawLog, b: &RawLog, what: &str) {
    assert_eq!(a.tags(), b.tags(), "{what}: tag names");
    for (x, y) in a.series.iter().zip(&b.series) {
        assert_eq!(x.t_ns, y.t_ns, "{what}: times of {:?}", x.tag);
        assert!(x.value.iter().zip(&y.value).all(|(u, v)| u.to_bits() == v.to_bits()), "{what}: values of {:?}", x.tag);
    }
}

#[test]
fn odd_tag_names_survive_every_format_through_convert() {
    let d = tmp();
    let orig = odd_log(50);
    let mut prev = write(d.path(), "0.mcap", &orig, Format::Mcap);
    same(&orig, &read(&prev), "mcap written by the library");
    // A chain through every format and layout, each step by the binary.
    let chain: &[(&str, bool)] = &[
        ("1.parquet", false),
        ("2.csv", false),
        ("3.mcap", false),
        ("4.parquet", true),
        ("5.csv", true),
        ("6.mcap", true),
        ("7.parquet", false),
    ];
    for (name, long) in chain {
        let out = d.path().join(name);
        let mut c = bin();
        c.arg("convert");
        if *long {
            c.arg("--long");
        }
        let o = c.arg(&prev).arg(&out).output().unwrap();
        assert_eq!(o.status.code(), Some(0), "{} -> {name}: {}", prev.display(), String::from_utf8_lossy(&o.stderr));
        same(&orig, &read(&out), name);
        prev = out;
    }
    // `info` lists them unchanged, and `--tags` selects a name with a
    // leading dash and one with a comma (escaped: the list is comma-separated).
    let out = bin().args(["info", "--json"]).arg(&prev).output().unwrap();
    let j = json(&out);
    let tags: Vec<&str> = j["tags"].as_array().unwrap().iter().map(|t| t["tag"].as_str().unwrap()).collect();
    assert_eq!(tags, orig.tags());
    let out = bin().args(["info", "--json", "--tags=-leading-dash"]).arg(&prev).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert_eq!(json(&out)["tags"][0]["tag"], "-leading-dash");
}

/// Known and not fixed here: a double quote in a tag name comes back
/// doubled from a wide CSV (the header is written CSV-escaped, `"a""b"`, and
/// read back without unescaping). MCAP, Parquet and long CSV keep it.
#[test]
fn double_quote_in_a_wide_csv_header() {
    let d = tmp();
    let mut s = TagSeries::new("quote\"inside");
    s.push(T0, 1.0, Quality::Good);
    s.push(T0 + SEC, 2.0, Quality::Good);
    let log = RawLog { series: vec![s], ..Default::default() };
    let p = write(d.path(), "q.csv", &log, Format::CsvWide);
    same(&log, &read(&p), "wide csv");
}

#[test]
fn double_quote_survives_mcap_parquet_and_long_csv() {
    let d = tmp();
    let mut s = TagSeries::new("quote\"inside");
    s.push(T0, 1.0, Quality::Good);
    s.push(T0 + SEC, 2.0, Quality::Good);
    let log = RawLog { series: vec![s], ..Default::default() };
    for (name, f) in
        [("q.mcap", Format::Mcap), ("q.parquet", Format::ParquetWide), ("ql.parquet", Format::ParquetLong), ("ql.csv", Format::CsvLong)]
    {
        let p = write(d.path(), name, &log, f);
        same(&log, &read(&p), name);
    }
}

fn oscillation_json(p: &Path, extra: &[&str]) -> Value {
    let out = bin().arg("oscillation").arg(p).arg("--json").args(extra).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    // serde_json writes NaN/inf as null: `nulls` below looks for those.
    json(&out)
}

/// Every `null` in the report is at a key the schema allows to be null;
/// numbers are where numbers are expected (serde_json writes NaN/inf as null).
fn nulls(v: &Value, path: &str, out: &mut Vec<String>) {
    match v {
        Value::Null => out.push(path.to_string()),
        Value::Array(a) => a.iter().enumerate().for_each(|(i, x)| nulls(x, &format!("{path}[{i}]"), out)),
        Value::Object(m) => m.iter().for_each(|(k, x)| nulls(x, &format!("{path}.{k}"), out)),
        _ => {}
    }
}

#[test]
fn extreme_magnitudes_give_finite_findings() {
    let d = tmp();
    let n = 1000;
    let mut r = 7u64;
    let mut noise = move || {
        r = r.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (r >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    };
    let osc = |k: usize| (std::f64::consts::TAU * k as f64 / 50.0).sin();
    let mut tags: Vec<TagSeries> = Vec::new();
    for (name, f) in [("huge", 1e300), ("tiny", 1e-300), ("unit", 1.0)] {
        let mut s = TagSeries::new(name);
        for k in 0..n {
            s.push(T0 + k as i64 * SEC, f * (osc(k) + 0.2 * noise()), Quality::Good);
        }
        tags.push(s);
    }
    // A huge offset with a small oscillation on it (cancellation), a
    // constant at 1e300, and noise at 1e-300.
    let (mut off, mut flat, mut fine) = (TagSeries::new("offset"), TagSeries::new("flat"), TagSeries::new("noise"));
    for k in 0..n {
        let t = T0 + k as i64 * SEC;
        off.push(t, 1e300 + 1e285 * osc(k), Quality::Good);
        flat.push(t, 1e300, Quality::Good);
        fine.push(t, 1e-300 * noise(), Quality::Good);
    }
    tags.extend([off, flat, fine]);
    let mut log = RawLog { series: tags, ..Default::default() };
    log.normalise();
    for (name, f) in [("x.mcap", Format::Mcap), ("x.parquet", Format::ParquetWide)] {
        let p = write(d.path(), name, &log, f);
        let r = oscillation_json(&p, &[]);
        let w = &r["windows"][0];
        assert!(w["not_computable"].is_null(), "{w}");
        let osc: Vec<&str> = w["peaks"][0]["oscillating"].as_array().unwrap().iter().map(|x| x.as_str().unwrap()).collect();
        for t in ["huge", "tiny", "unit"] {
            assert!(osc.contains(&t), "{name}: {t} not found oscillating at 1/50: {osc:?}");
        }
        assert!(w["constant"].as_array().unwrap().iter().any(|x| x == "flat"), "{w}");
        let mut ns = Vec::new();
        nulls(&r, "", &mut ns);
        // Allowed nulls: optional fields (OCI with < 2 tags, loop fields,
        // reachability without a plant, …), never a peak's numbers.
        for p in &ns {
            assert!(!p.contains(".peaks[") || p.ends_with(".oci"), "{name}: null at {p}");
            assert!(!p.contains(".spca.scores") && !p.contains(".explained_variance"), "{name}: null at {p}");
        }
    }
}

/// Exit 0, or exit 2 with one `error:` line; within `limit`.
fn result_or_refusal(args: &[&std::ffi::OsStr], limit: Duration) -> Option<Value> {
    let t = Instant::now();
    let out = bin().args(args).output().unwrap();
    let took = t.elapsed();
    assert!(took < limit, "{args:?} took {took:?}");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    match out.status.code() {
        Some(0) => Some(if args.iter().any(|a| *a == "--json") { json(&out) } else { Value::Null }),
        Some(2) => {
            let lines: Vec<&str> = err.lines().filter(|l| !l.trim().is_empty()).collect();
            assert_eq!(lines.len(), 1, "{err}");
            assert!(lines[0].starts_with("error: "), "{err}");
            None
        }
        c => panic!("{args:?}: exit {c:?}: {err}"),
    }
}

fn os(s: &str) -> &std::ffi::OsStr {
    std::ffi::OsStr::new(s)
}

#[test]
fn ten_thousand_tags() {
    let d = tmp();
    let (m, n) = (10_000, 64);
    let series = (0..m)
        .map(|j| {
            let mut s = TagSeries::new(format!("U{:02}/T{j:05}.pv", j % 37));
            for k in 0..n {
                let v = (0.3 * k as f64 + j as f64).sin() + 0.01 * ((j * 7 + k * 13) % 17) as f64;
                s.push(T0 + k as i64 * SEC, v, Quality::Good);
            }
            s
        })
        .collect();
    let mut log = RawLog { series, ..Default::default() };
    log.normalise();
    let p = write(d.path(), "wide.parquet", &log, Format::ParquetWide);
    let limit = Duration::from_secs(60);
    let info = result_or_refusal(&[os("info"), os("--json"), p.as_os_str()], limit).expect("info answers");
    assert_eq!(info["tags"].as_array().unwrap().len(), m);
    assert_eq!(info["grid_points"], n);
    let r = result_or_refusal(&[os("oscillation"), os("--json"), p.as_os_str()], limit);
    if let Some(r) = r {
        assert_eq!(r["tags"].as_array().unwrap().len(), m);
        let w = &r["windows"][0];
        assert!(w["not_computable"].is_string() || w["peaks"].is_array(), "{w}");
    }
}

fn two_sample_log() -> RawLog {
    let mut a = TagSeries::new("FC1.pv");
    let mut b = TagSeries::new("FC1.op");
    let mut on = TagSeries::new("APP.on");
    for k in 0..2 {
        a.push(T0 + k * SEC, 1.0 + k as f64, Quality::Good);
        b.push(T0 + k * SEC, 50.0, Quality::Good);
        on.push(T0 + k * SEC, 1.0, Quality::Good);
    }
    let mut log = RawLog { series: vec![a, b, on], ..Default::default() };
    log.normalise();
    log
}

const TWO_PLANT: &str = r#"
name = "two"
[[loops]]
name = "FC1"
pv = "FC1.pv"
op = "FC1.op"

[[mpc]]
name = "APP"
status = "APP.on"
control_interval_s = 1
prediction_horizon = 10
"#;

#[test]
fn two_samples_on_every_command() {
    let d = tmp();
    let plant: PathBuf = d.path().join("two.plant.toml");
    std::fs::write(&plant, TWO_PLANT).unwrap();
    let limit = Duration::from_secs(30);
    for (name, f) in [("two.mcap", Format::Mcap), ("two.parquet", Format::ParquetWide), ("two.csv", Format::CsvLong)] {
        let p = write(d.path(), name, &two_sample_log(), f);
        let (p, pl) = (p.as_os_str(), plant.as_os_str());
        let info = result_or_refusal(&[os("info"), os("--json"), p], limit).expect("info answers");
        assert_eq!(info["grid_points"], 2, "{name}");
        let seg = result_or_refusal(&[os("segment"), os("--json"), os("--plant"), pl, p], limit).expect("segment answers");
        assert_eq!(seg["mpc"][0]["service_factor_pct"], 100.0, "{name}: {seg}");
        let osc = result_or_refusal(&[os("oscillation"), os("--json"), os("--plant"), pl, p], limit).expect("oscillation answers");
        assert!(osc["windows"][0]["not_computable"].is_string(), "{name}: {osc}");
        assert_eq!(osc["loops"][0]["verdict"], "not_computable", "{name}");
        assert!(!osc["loops"][0]["reason"].as_str().unwrap().is_empty());
        let rrd = d.path().join(format!("{name}.rrd"));
        result_or_refusal(&[os("replay"), os("--plant"), pl, p, os("--rrd"), rrd.as_os_str()], limit);
        if let Ok(m) = std::fs::metadata(&rrd) {
            assert!(m.len() > 0);
        }
        // One sample: no period to infer, a clear refusal.
        let mut one = two_sample_log();
        for s in &mut one.series {
            s.t_ns.truncate(1);
            s.value.truncate(1);
            s.quality.truncate(1);
        }
        let p1 = write(d.path(), &format!("one-{name}"), &one, f);
        assert_bad_input(bin().arg("info").arg(&p1), &["one-", "no period can be inferred", "--period"]);
    }
}
