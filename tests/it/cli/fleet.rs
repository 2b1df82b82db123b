//! Fleet runs (docs/fleet.md): `audit`, `oscillation` and `validate` over
//! several logs or a manifest, through the real binary on the committed
//! sample logs. The hive-partitioned findings are read back by polars (Rust,
//! `scan_parquet` with hive partitioning) and checked against each log's own
//! findings.parquet; a bad log fails alone (exit 2, named) while the others
//! complete; `--jobs 1` and `--jobs 2` give the same bytes; one job per
//! manifest entry (`--entry N`, as a batch system runs it) writes the same
//! partition files as the whole run.

use crate::common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use crate::common::{assert_bad_input, bin, json, tmp, validate_schema};
use polars::prelude::*;
use serde_json::Value;

fn sample(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sample-logs").join(name)
}

fn s(p: &Path) -> String {
    p.display().to_string()
}

/// Every file under `dir`, relative, sorted, with its bytes.
fn files(dir: &Path) -> BTreeMap<PathBuf, Vec<u8>> {
    fn walk(root: &Path, dir: &Path, out: &mut BTreeMap<PathBuf, Vec<u8>>) {
        for e in std::fs::read_dir(dir).unwrap().flatten() {
            let p = e.path();
            if p.is_dir() {
                walk(root, &p, out);
            } else {
                out.insert(p.strip_prefix(root).unwrap().to_path_buf(), std::fs::read(&p).unwrap());
            }
        }
    }
    let mut out = BTreeMap::new();
    walk(dir, dir, &mut out);
    out
}

/// The hive tree under `dir/findings`, read by polars with hive partitioning.
fn scan_hive(dir: &Path) -> DataFrame {
    let glob = format!("{}/findings/**/*.parquet", dir.display());
    let args = ScanArgsParquet { hive_options: HiveOptions::new_enabled(), ..Default::default() };
    LazyFrame::scan_parquet(PlRefPath::new(glob.as_str()), args).unwrap().collect().unwrap()
}

fn read_parquet(p: &Path) -> DataFrame {
    ParquetReader::new(std::fs::File::open(p).unwrap()).finish().unwrap()
}

fn strs(df: &DataFrame, col: &str) -> Vec<Option<String>> {
    {
        let ca = df.column(col).unwrap().str().unwrap();
        (0..ca.len()).map(|i| ca.get(i).map(str::to_string)).collect()
    }
}

fn iso_week(ns: i64) -> String {
    use chrono::Datelike;
    let w = chrono::DateTime::from_timestamp_nanos(ns).date_naive().iso_week();
    format!("{}-W{:02}", w.year(), w.week())
}

/// Rows per (plant, app, week) of log `log` in the hive table.
fn hive_groups(hive: &DataFrame, log: &str) -> BTreeMap<(Option<String>, Option<String>, String), usize> {
    let (logs, plants, apps, weeks) = (strs(hive, "log"), strs(hive, "plant"), strs(hive, "app"), strs(hive, "week"));
    let mut g = BTreeMap::new();
    for i in 0..hive.height() {
        if logs[i].as_deref() == Some(log) {
            *g.entry((plants[i].clone(), apps[i].clone(), weeks[i].clone().unwrap())).or_default() += 1;
        }
    }
    g
}

/// The same groups computed here from one log's own findings.parquet: app
/// the row's (else `default_app`), week the ISO week of window_start, or
/// `all` for the whole-log rows.
fn expected_groups(
    findings: &DataFrame,
    plant: Option<&str>,
    default_app: Option<&str>,
) -> BTreeMap<(Option<String>, Option<String>, String), usize> {
    let apps = strs(findings, "app");
    let windows = strs(findings, "window");
    let starts: Vec<i64> =
        findings.column("window_start").unwrap().as_materialized_series().to_physical_repr().i64().unwrap().into_no_null_iter().collect();
    let mut g = BTreeMap::new();
    for ((app, window), start) in apps.into_iter().zip(windows).zip(starts) {
        let app = app.or(default_app.map(str::to_string));
        let week = if window.as_deref() == Some("all") { "all".to_string() } else { iso_week(start) };
        *g.entry((plant.map(str::to_string), app, week)).or_default() += 1;
    }
    g
}

/// A manifest of the two audit sample logs and one bad log between them.
fn audit_manifest(dir: &Path) -> PathBuf {
    std::fs::write(dir.join("bad.parquet"), b"PAR1 this is not a log").unwrap();
    let m = dir.join("fleet.toml");
    std::fs::write(
        &m,
        format!(
            "[[log]]\npath = {:?}\nplant = {:?}\nplant_name = \"North 2/B\"\n\n\
             [[log]]\npath = \"bad.parquet\"\nplant = {:?}\n\n\
             [[log]]\npath = {:?}\nplant = {:?}\napp = \"regulatory\"\n",
            s(&sample("mpc-unit.parquet")),
            s(&sample("mpc-unit.plant.toml")),
            s(&sample("mpc-unit.plant.toml")),
            s(&sample("mpc-audit.parquet")),
            s(&sample("mpc-audit.plant.toml")),
        ),
    )
    .unwrap();
    m
}

#[test]
fn audit_fleet_writes_a_hive_tree_and_survives_a_bad_log() {
    let d = tmp();
    let m = audit_manifest(d.path());
    let out = d.path().join("out");
    let run = |jobs: &str| {
        bin()
            .current_dir(d.path())
            .args(["audit", "--manifest", "fleet.toml", "--no-reident", "-o", "out", "--json", "--jobs", jobs])
            .output()
            .unwrap()
    };
    let two = run("2");
    let two_files = files(&out);
    std::fs::remove_dir_all(&out).unwrap();
    let one = run("1");
    let one_files = files(&out);

    // The bad log: exit 2, one error line naming it; the others complete.
    let err = String::from_utf8_lossy(&one.stderr);
    assert_eq!(one.status.code(), Some(2), "{err}");
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error: ")).collect();
    assert_eq!(errors.len(), 1, "{err}");
    assert!(errors[0].starts_with("error: bad.parquet: "), "{err}");
    assert!(!err.contains("panicked"), "{err}");
    let doc = json(&one);
    validate_schema("fleet.schema.json", &doc);
    assert_eq!(doc["command"], "audit");
    assert_eq!(doc["exit_code"], 2);
    assert_eq!(doc["summary"]["logs"], 3);
    assert_eq!(doc["summary"]["failed"], 1);
    let logs = doc["logs"].as_array().unwrap();
    assert_eq!(logs.iter().map(|l| l["log"].as_str().unwrap()).collect::<Vec<_>>()[1], "bad.parquet");
    assert_eq!(logs[1]["exit_code"], 2);
    assert!(logs[1]["error"].as_str().unwrap().contains("bad.parquet"));
    assert_eq!(logs[1]["report"], Value::Null);

    // --jobs 1 and --jobs 2: the same document and the same files (the
    // recordings aside: Rerun stamps them with an id and the wall clock).
    assert_eq!(one.stdout, two.stdout, "the JSON document depends on --jobs");
    let strip = |f: &BTreeMap<PathBuf, Vec<u8>>| {
        f.iter().filter(|(p, _)| p.extension().is_none_or(|e| e != "rrd")).map(|(p, b)| (p.clone(), b.clone())).collect::<BTreeMap<_, _>>()
    };
    assert_eq!(one_files.keys().collect::<Vec<_>>(), two_files.keys().collect::<Vec<_>>());
    for (p, b) in strip(&one_files) {
        assert!(two_files[&p] == b, "{} differs between --jobs 1 and --jobs 2", p.display());
    }

    let hive = scan_hive(&out);
    for col in ["plant", "app", "week", "log", "command", "metric", "value"] {
        assert!(hive.column(col).is_ok(), "no column {col} in {:?}", hive.get_column_names());
    }
    let mut total = 0;
    for (i, plant, app) in [(0, "North 2/B", None), (2, "mpc-audit", Some("regulatory"))] {
        let l = &logs[i];
        assert_eq!(l["exit_code"], 0);
        assert_eq!(l["plant_name"], plant);
        assert_eq!(l["report"]["command"], "audit");
        let dir = out.join(l["output_dir"].as_str().unwrap());
        for f in ["report.html", "report.md", "findings.parquet", "audit.json", "audit.rrd"] {
            assert!(std::fs::metadata(dir.join(f)).is_ok_and(|m| m.len() > 0), "{} missing", dir.join(f).display());
        }
        // The partitions hold exactly this log's own findings.
        let own = read_parquet(&dir.join("findings.parquet"));
        let shown = l["log"].as_str().unwrap();
        let got = hive_groups(&hive, shown);
        assert_eq!(got, expected_groups(&own, Some(plant), app), "partitions of {shown}");
        let rows: usize = got.values().sum();
        assert_eq!(rows, own.height());
        assert_eq!(l["findings_rows"], rows);
        total += rows;
        // Partition columns are in the path, not in the files.
        for f in l["findings_files"].as_array().unwrap() {
            let body = read_parquet(&out.join(f.as_str().unwrap()));
            let names: Vec<String> = body.get_column_names().iter().map(|n| n.to_string()).collect();
            assert!(!names.iter().any(|n| ["plant", "app", "week"].contains(&n.as_str())), "{names:?}");
            assert_eq!(names[..2], ["log", "command"]);
        }
    }
    assert_eq!(hive.height(), total);
    assert_eq!(doc["summary"]["findings_rows"], total);
    // The plant name with a space and a slash is escaped in the path and read back as written.
    assert!(one_files.keys().any(|p| p.starts_with("findings/plant=North%202%2FB/app=UNIT")), "{:?}", one_files.keys());
    // mpc-audit's four weeks and its whole-log rows in their own partition,
    // its regulatory loops under the manifest's app.
    let weeks: std::collections::BTreeSet<String> =
        hive_groups(&hive, &s(&sample("mpc-audit.parquet"))).keys().map(|k| k.2.clone()).collect();
    assert_eq!(weeks.len(), 5, "{weeks:?}");
    assert!(weeks.contains("all") && weeks.iter().filter(|w| w.contains("-W")).count() == 4, "{weeks:?}");
    let _ = m;
}

#[test]
fn one_job_per_entry_writes_the_same_partitions_as_the_whole_run() {
    let d = tmp();
    let m = d.path().join("fleet.csv");
    std::fs::write(
        &m,
        format!(
            "# two plants\npath,plant,plant_name,app\n\"{}\",{},,units\n{},,,\n",
            s(&sample("plant-oscillation.mcap")),
            s(&sample("plant-oscillation.plant.toml")),
            s(&sample("loop-validation.mcap"))
        ),
    )
    .unwrap();
    let whole = d.path().join("whole");
    let o = bin().args(["oscillation", "--manifest", &s(&m), "-o", &s(&whole), "--json"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let doc = json(&o);
    validate_schema("fleet.schema.json", &doc);
    let logs = doc["logs"].as_array().unwrap();
    assert_eq!(logs.len(), 2);
    assert_eq!(logs[1]["plant_name"], Value::Null);
    let hive = scan_hive(&whole);
    for (i, plant, app) in [(0, Some("plant-oscillation"), Some("units")), (1, None, None)] {
        let l = &logs[i];
        let own = read_parquet(&whole.join(l["output_dir"].as_str().unwrap()).join("findings.parquet"));
        assert!(own.height() > 0);
        assert!(whole.join(l["output_dir"].as_str().unwrap()).join("oscillation.json").is_file());
        assert_eq!(hive_groups(&hive, l["log"].as_str().unwrap()), expected_groups(&own, plant, app));
    }
    // A log without a plant lands in the null partition (read back as null).
    assert!(files(&whole).keys().any(|p| p.starts_with("findings/plant=__HIVE_DEFAULT_PARTITION__/app=__HIVE_DEFAULT_PARTITION__")));

    // As a Slurm array or GNU parallel would: one process per entry, into
    // the same tree. Same partition files, byte for byte.
    let split = d.path().join("split");
    for n in ["2", "1"] {
        bin().args(["oscillation", "--manifest", &s(&m), "--entry", n, "-o", &s(&split), "-q"]).assert().success();
    }
    let (a, b) = (files(&whole.join("findings")), files(&split.join("findings")));
    assert_eq!(a, b, "per-entry jobs wrote other partition files");
    // Re-running an entry replaces its files instead of adding to them.
    bin().args(["oscillation", "--manifest", &s(&m), "--entry", "1", "-o", &s(&split), "-q"]).assert().success();
    assert_eq!(files(&split.join("findings")).len(), a.len());
    assert_eq!(scan_hive(&split).height(), hive.height());
}

#[test]
fn validate_fleet_names_the_missing_log_and_finishes_the_others() {
    let d = tmp();
    let missing = d.path().join("missing.mcap");
    let out = d.path().join("out");
    let o = bin()
        .args(["validate", "all", &s(&sample("loop-validation.mcap")), &s(&missing)])
        .args(["--plant", &s(&sample("loop-validation.plant.toml")), "-o", &s(&out), "--json"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(2), "{err}");
    let errors: Vec<&str> = err.lines().filter(|l| l.starts_with("error: ")).collect();
    assert_eq!(errors.len(), 1, "{err}");
    assert!(errors[0].contains("missing.mcap"), "{err}");
    let doc = json(&o);
    validate_schema("fleet.schema.json", &doc);
    assert_eq!(doc["logs"][0]["exit_code"], 0);
    assert_eq!(doc["logs"][0]["report"]["command"], "validate");
    assert_eq!(doc["logs"][1]["exit_code"], 2);
    let dir = out.join(doc["logs"][0]["output_dir"].as_str().unwrap());
    let own = read_parquet(&dir.join("findings.parquet"));
    assert!(own.height() > 0);
    assert!(dir.join("validate.json").is_file());
    let hive = scan_hive(&out);
    assert_eq!(hive.height(), own.height());
    assert_eq!(strs(&hive, "plant")[0].as_deref(), Some("loop-validation"));
}

#[test]
fn bad_manifests_are_one_line_naming_the_file() {
    let d = tmp();
    let m = d.path().join("fleet.toml");
    std::fs::write(&m, "[[log]]\npath = \"a.mcap\"\nplnat = \"p.toml\"\n").unwrap();
    assert_bad_input(bin().args(["audit", "--manifest", &s(&m)]), &["fleet.toml", "plnat"]);
    std::fs::write(&m, "[[log]]\npath = \"a.mcap\"\n[[log]]\npath = \"a.mcap\"\n").unwrap();
    assert_bad_input(bin().args(["oscillation", "--manifest", &s(&m)]), &["fleet.toml", "listed twice"]);
    std::fs::write(&m, "[[log]]\npath = \"a.mcap\"\n").unwrap();
    assert_bad_input(bin().args(["validate", "all", "--manifest", &s(&m), "--entry", "3"]), &["--entry", "1..1"]);
    let c = d.path().join("fleet.csv");
    std::fs::write(&c, "log,plant\na.mcap,p.toml\n").unwrap();
    assert_bad_input(bin().args(["audit", "--manifest", &s(&c)]), &["fleet.csv", "unknown column 'log'"]);
    assert_bad_input(
        bin().args(["audit", "a.mcap", "b.mcap", "--plant", "p.toml", "--memory-budget", "lots"]),
        &["--memory-budget", "lots"],
    );
    // A manifest entry without a plant file, for a command that needs one.
    std::fs::write(&m, format!("[[log]]\npath = {:?}\n", s(&sample("mpc-unit.parquet")))).unwrap();
    let o = bin().args(["audit", "--manifest", &s(&m), "-q"]).output().unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("no plant file"));
}

#[test]
fn one_log_keeps_the_single_log_outputs() {
    let d = tmp();
    let out = d.path().join("out");
    bin()
        .args(["audit", &s(&sample("mpc-unit.parquet")), "--plant", &s(&sample("mpc-unit.plant.toml")), "--no-reident", "-o", &s(&out)])
        .args(["--rrd", &s(&d.path().join("a.rrd")), "-q"])
        .assert()
        .success();
    assert!(out.join("findings.parquet").is_file());
    assert!(!out.join("findings").exists());
    let o = bin().args(["oscillation", &s(&sample("loop-validation.mcap")), "--json"]).output().unwrap();
    assert_eq!(o.status.code(), Some(0));
    assert!(json(&o).get("fleet").is_none());
}

/// pyarrow's hive dataset, DuckDB and Python polars read the same tree
/// (required under CI like the other interop peers).
#[test]
fn python_readers_see_the_partitions() {
    let d = tmp();
    let out = d.path().join("out");
    let (a, b) = (d.path().join("a.mcap"), d.path().join("b.mcap"));
    std::fs::copy(sample("loop-validation.mcap"), &a).unwrap();
    std::fs::copy(sample("loop-validation.mcap"), &b).unwrap();
    bin()
        .args(["validate", "all", &s(&a), &s(&b), "--plant", &s(&sample("loop-validation.plant.toml")), "-o", &s(&out), "-q"])
        .assert()
        .success();
    let rows = scan_hive(&out).height();
    assert!(rows > 0);
    // Every app here is null: pyarrow cannot infer a type from nulls only, so
    // the partition schema is given (as docs/fleet.md shows).
    let script = "import sys, pyarrow as pa, pyarrow.dataset as ds\n\
        part = ds.partitioning(pa.schema([('plant', pa.string()), ('app', pa.string()), ('week', pa.string())]), flavor='hive')\n\
        t = ds.dataset(sys.argv[1] + '/findings', format='parquet', partitioning=part).to_table()\n\
        print(t.num_rows, sorted(set(t.column('plant').to_pylist())))\n";
    if let Some(o) = common::python(&["pyarrow"], script, &[&s(&out)]) {
        assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), format!("{rows} ['loop-validation']"));
    }
    let script = "import sys, duckdb, polars as pl\n\
        g = sys.argv[1] + '/findings/**/*.parquet'\n\
        a = duckdb.execute(f\"select count(*), min(plant), count(distinct week) from read_parquet('{g}', hive_partitioning=true)\").fetchone()\n\
        b = pl.scan_parquet(g, hive_partitioning=True).select(pl.len(), pl.col('plant').min(), pl.col('week').n_unique()).collect().row(0)\n\
        print(tuple(a) == tuple(b), a[0], a[1])\n";
    if let Some(o) = common::python(&["duckdb", "polars"], script, &[&s(&out)]) {
        assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), format!("True {rows} loop-validation"));
    }
}

/// The README's fleet commands as written: the audit over a manifest, then
/// its DuckDB query (taken from README.md) with the PyPI `duckdb` package,
/// which must agree with the same mean computed here from the tree; a
/// pyarrow dataset filter on string columns (it has no kernel for Arrow
/// `string_view`, so the text columns must be plain strings); the whole-log
/// rows in their own `week=all` partition.
#[test]
fn readme_duckdb_query_and_pyarrow_filters_read_the_fleet() {
    let d = tmp();
    std::fs::write(
        d.path().join("fleet.toml"),
        format!("[[log]]\npath = {:?}\nplant = {:?}\n", s(&sample("mpc-unit.parquet")), s(&sample("mpc-unit.plant.toml"))),
    )
    .unwrap();
    bin()
        .current_dir(d.path())
        .args(["audit", "--manifest", "fleet.toml", "--jobs", "4", "-o", "fleet", "--no-reident", "-q"])
        .assert()
        .success();
    let readme = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("README.md")).unwrap();
    let line = readme.lines().find(|l| l.starts_with("duckdb -c \"")).expect("README shows a duckdb query");
    let query = line.trim_start_matches("duckdb -c \"").strip_suffix('"').unwrap().replace("\\\"", "\"");
    assert!(query.contains("'fleet/findings/**/*.parquet'"), "{query}");
    let query = query.replace("'fleet/", &format!("'{}/fleet/", d.path().display()));

    // The same numbers from the tree, by polars in Rust.
    let hive = scan_hive(&d.path().join("fleet"));
    let (metric, window, plant, week) = (strs(&hive, "metric"), strs(&hive, "window"), strs(&hive, "plant"), strs(&hive, "week"));
    let values = hive.column("value").unwrap().f64().unwrap().clone();
    let mut want: BTreeMap<(String, String), (f64, usize)> = BTreeMap::new();
    for i in 0..hive.height() {
        if metric[i].as_deref() == Some("service_factor_pct") && window[i].as_deref() != Some("all") {
            let e = want.entry((plant[i].clone().unwrap(), week[i].clone().unwrap())).or_default();
            e.0 += values.get(i).unwrap();
            e.1 += 1;
        }
    }
    assert!(!want.is_empty());
    for (w, k) in window.iter().zip(&week) {
        assert_eq!(w.as_deref() == Some("all"), k.as_deref() == Some("all"), "whole-log rows, and only they, in week=all");
    }

    let script = "import sys, duckdb\n\
        rows = duckdb.sql(sys.argv[1]).fetchall()\n\
        for r in sorted(rows): print(r[0], r[1], repr(r[2]))\n";
    if let Some(o) = common::python(&["duckdb"], script, &[&query]) {
        let got = String::from_utf8_lossy(&o.stdout).to_string();
        let lines: Vec<&str> = got.lines().collect();
        assert_eq!(lines.len(), want.len(), "{got}");
        for (line, ((p, w), (sum, n))) in lines.iter().zip(&want) {
            let parts: Vec<&str> = line.split(' ').collect();
            assert_eq!((parts[0], parts[1]), (p.as_str(), w.as_str()), "{got}");
            let mean: f64 = parts[2].parse().unwrap();
            assert!((mean - sum / *n as f64).abs() < 1e-9, "{line} vs {}", sum / *n as f64);
        }
    }

    // pyarrow: a dataset filter on string columns, typed as plain strings.
    let script = "import sys, pyarrow as pa, pyarrow.dataset as ds\n\
        part = ds.partitioning(pa.schema([('plant', pa.string()), ('app', pa.string()), ('week', pa.string())]), flavor='hive')\n\
        d = ds.dataset(sys.argv[1], format='parquet', partitioning=part)\n\
        types = sorted({str(f.type) for f in d.schema if f.name in ('log', 'command', 'window', 'kind', 'name', 'tag', 'metric', 'text')})\n\
        t = d.to_table(filter=(ds.field('metric') == 'service_factor_pct') & (ds.field('window') != 'all') & (ds.field('week') != 'all'))\n\
        w = d.to_table(filter=ds.field('week') == 'all')\n\
        print(types, t.num_rows, w.num_rows, sorted(set(w.column('window').to_pylist())))\n";
    let whole = window.iter().filter(|w| w.as_deref() == Some("all")).count();
    let n: usize = want.values().map(|v| v.1).sum();
    if let Some(o) = common::python(&["pyarrow"], script, &[&s(&d.path().join("fleet/findings"))]) {
        assert_eq!(String::from_utf8_lossy(&o.stdout).trim(), format!("['large_string'] {n} {whole} ['all']"));
    }
}

#[test]
fn exit_code_is_two_over_one_over_zero() {
    let osc = s(&sample("plant-oscillation.mcap"));
    let plant = s(&sample("plant-oscillation.plant.toml"));
    let d = tmp();
    let copy = d.path().join("copy.mcap");
    std::fs::copy(sample("plant-oscillation.mcap"), &copy).unwrap();
    let code = |extra: &[&str]| {
        let o = bin().args(["oscillation", &osc, &s(&copy), "--plant", &plant, "-q"]).args(extra).output().unwrap();
        (o.status.code(), String::from_utf8_lossy(&o.stderr).to_string())
    };
    assert_eq!(code(&[]).0, Some(0));
    assert_eq!(code(&["--fail-on", "oscillation"]).0, Some(1));
    let missing = s(&d.path().join("gone.mcap"));
    let (c, err) = code(&["--fail-on", "oscillation", &missing]);
    assert_eq!(c, Some(2));
    assert_eq!(err.lines().filter(|l| l.starts_with("error: ")).count(), 1, "{err}");
    assert!(err.contains("gone.mcap"), "{err}");
}
