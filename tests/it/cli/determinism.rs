//! Determinism: the same input and options give
//! byte-identical JSON and Parquet, run after run and whatever the thread
//! count. Loops (validation, nonlinearity), oscillation windows and the
//! audit's re-identified CVs run in parallel with rayon, each collected in
//! plant or window order; running with RAYON_NUM_THREADS=1 and =2 checks it.

use std::path::PathBuf;

use crate::common::*;

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

fn sample() -> String {
    root().join("sample-logs/plant-oscillation.mcap").display().to_string()
}

fn plant() -> String {
    root().join("sample-logs/plant-oscillation.plant.toml").display().to_string()
}

/// stdout of `forensics args…` with RAYON_NUM_THREADS=threads (None: unset).
fn stdout(args: &[&str], threads: Option<&str>) -> Vec<u8> {
    let mut c = bin();
    c.args(args);
    match threads {
        Some(t) => c.env("RAYON_NUM_THREADS", t).env("POLARS_MAX_THREADS", t),
        None => c.env_remove("RAYON_NUM_THREADS").env_remove("POLARS_MAX_THREADS"),
    };
    let out = c.output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
    assert!(!out.stdout.is_empty() || args[0] == "convert");
    out.stdout
}

/// Runs with 1 thread, 2 threads, and the default, all byte-identical.
fn same_everywhere(args: &[&str]) -> Vec<u8> {
    let a = stdout(args, Some("1"));
    let b = stdout(args, Some("2"));
    let c = stdout(args, None);
    assert!(a == b, "{args:?}: output differs between 1 and 2 threads");
    assert!(a == c, "{args:?}: output differs between two runs");
    a
}

#[test]
fn oscillation_json_is_byte_identical() {
    let (s, p) = (sample(), plant());
    let out = same_everywhere(&["oscillation", &s, "--plant", &p, "--json"]);
    assert!(out.len() > 10_000);
}

#[test]
fn info_and_segment_json_are_byte_identical() {
    let (s, p) = (sample(), plant());
    same_everywhere(&["info", &s, "--json"]);
    same_everywhere(&["segment", &s, "--plant", &p, "--json"]);
}

#[test]
fn parquet_output_is_byte_identical() {
    // polars' Parquet writer embeds no time or random id: the files
    // themselves must match, wide and long.
    let d = tmp();
    let s = sample();
    for (i, long) in [false, true].into_iter().enumerate() {
        let mut files = Vec::new();
        for threads in [Some("1"), Some("2"), None] {
            let out = d.path().join(format!("out-{i}-{}.parquet", threads.unwrap_or("default")));
            let o = out.display().to_string();
            let mut args = vec!["convert", &s, &o];
            if long {
                args.insert(1, "--long");
            }
            stdout(&args, threads);
            files.push(std::fs::read(&out).unwrap());
        }
        assert!(files[0].len() > 1000);
        assert!(files[0] == files[1], "Parquet (long = {long}) differs between 1 and 2 threads");
        assert!(files[0] == files[2], "Parquet (long = {long}) differs between two runs");
    }
}

#[test]
fn validate_and_mismatch_json_are_byte_identical() {
    let s = |n: &str| root().join("sample-logs").join(n).display().to_string();
    let out = same_everywhere(&[
        "validate",
        "all",
        &s("loop-validation.mcap"),
        "--plant",
        &s("loop-validation.plant.toml"),
        "--span",
        "0..6000",
        "--json",
    ]);
    assert!(out.len() > 10_000);
    same_everywhere(&["mismatch", &s("parity-demo.mcap"), "--plant", &s("parity-demo.plant.toml"), "--reference", "0..500", "--json"]);
    same_everywhere(&["mismatch", &s("mpc-unit.parquet"), "--plant", &s("mpc-unit.plant.toml"), "--identify", "--order", "4", "--json"]);
}

#[test]
fn audit_json_and_report_are_byte_identical() {
    let s = |n: &str| root().join("sample-logs").join(n).display().to_string();
    let out = same_everywhere(&["audit", &s("mpc-audit.parquet"), "--plant", &s("mpc-audit.plant.toml"), "--step-test", "0..5d", "--json"]);
    assert!(out.len() > 100_000);
    // The report and the findings table too (no clock in them), across
    // thread counts; one output folder, since the report names its command.
    let dir = tempfile::tempdir().unwrap();
    let o = dir.path().join("audit");
    let mut runs: Vec<Vec<Vec<u8>>> = Vec::new();
    for t in ["1", "2"] {
        let mut c = bin();
        c.args(["audit", &s("mpc-audit.parquet"), "--plant", &s("mpc-audit.plant.toml"), "--no-reident", "-o", o.to_str().unwrap(), "-q"]);
        c.env("RAYON_NUM_THREADS", t).env("POLARS_MAX_THREADS", t);
        assert!(c.output().unwrap().status.success());
        runs.push(
            ["report.html", "report.md", "findings.parquet", "audit.json"].iter().map(|f| std::fs::read(o.join(f)).unwrap()).collect(),
        );
    }
    for (i, f) in ["report.html", "report.md", "findings.parquet", "audit.json"].iter().enumerate() {
        assert!(runs[0][i] == runs[1][i], "{f} differs between 1 and 2 threads");
    }
}
