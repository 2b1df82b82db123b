//! Historian exports through the binary: what `info` and `segment` show
//! of them, per-tag holds, and every refusal as one line with exit 2 that
//! names the file, the line or cell, and what to pass.

use crate::common::*;

fn file(d: &tempfile::TempDir, name: &str, text: &str) -> std::path::PathBuf {
    let p = d.path().join(name);
    std::fs::write(&p, text).unwrap();
    p
}

/// A PI-style export: FIC101 sampled every 10 s with one status text, TI102
/// stored on change (a sample when it moves, so short holes), LI200 with a
/// real 5-minute outage.
fn pi_export() -> String {
    let mut s = String::from("Timestamp,FIC101.PV [m3/h],TI102.PV (degC),LI200.PV [%]\n");
    for k in 0..360 {
        let (h, m, sec) = (8 + k * 10 / 3600, k * 10 / 60 % 60, k * 10 % 60);
        let fic = if k == 100 { "I/O Timeout".to_string() } else { format!("{:.2}", 12.0 + (k as f64 * 0.3).sin()) };
        let ti = if k % 4 == 0 { format!("{:.1}", 80.0 + (k / 4) as f64 * 0.1) } else { String::new() };
        let li = if (200..230).contains(&k) { String::new() } else { format!("{:.1}", 45.0 + (k as f64 * 0.1).cos()) };
        s.push_str(&format!("01-Mar-26 {h:02}:{m:02}:{sec:02},{fic},{ti},{li}\n"));
    }
    s
}

#[test]
fn info_shows_units_status_counts_and_the_time_column() {
    let d = tmp();
    let p = file(&d, "pi.csv", &pi_export());
    let out = bin().args(["info", "--json", "--timezone", "Europe/Berlin"]).arg(&p).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json(&out);
    validate_schema("info.schema.json", &j);
    assert_eq!(j["start"], "2026-03-01T07:00:00Z");
    assert_eq!(j["time"]["format"], "dd-Mon-yy HH:MM:SS (PI)");
    assert_eq!(j["time"]["timezone"], "Europe/Berlin");
    let fic = j["tags"].as_array().unwrap().iter().find(|t| t["tag"] == "FIC101.PV").unwrap();
    assert_eq!(fic["unit"], "m3/h");
    assert_eq!(fic["status"]["I/O Timeout"], 1);
    let text = bin().args(["info", "--timezone", "Europe/Berlin"]).arg(&p).output().unwrap();
    let text = String::from_utf8_lossy(&text.stdout);
    assert!(text.contains("2026-03-01T08:00:00+01:00"), "times in plant local time: {text}");
    assert!(text.contains("status: 1 I/O Timeout"), "{text}");
    // Without a zone the reader says what it assumed.
    let out = bin().arg("info").arg(&p).output().unwrap();
    assert!(String::from_utf8_lossy(&out.stderr).contains("read as UTC; pass --timezone"), "{}", String::from_utf8_lossy(&out.stderr));
}

#[test]
fn a_stored_on_change_tag_is_held_alone_or_summarised_when_asked() {
    let d = tmp();
    let p = file(&d, "pi.csv", &pi_export());
    // TI102 is held from its last sample; LI200's real outage is not.
    let out = bin().args(["segment", "--timezone", "Europe/Berlin"]).arg(&p).output().unwrap();
    let (text, err) = (String::from_utf8_lossy(&out.stdout), String::from_utf8_lossy(&out.stderr));
    assert!(text.lines().any(|l| l.starts_with("held") && l.contains("TI102.PV") && l.contains("270 grid points")), "{text}");
    assert!(text.contains("--hold TI102.PV=none leaves its holes"), "{text}");
    assert!(!text.lines().any(|l| l.starts_with("gap") && l.contains("TI102.PV")), "{text}");
    assert!(text.lines().any(|l| l.starts_with("gap") && l.contains("LI200.PV") && l.contains("5 min")), "{text}");
    assert!(err.contains("TI102.PV (270 grid points, holes usually up to 30 s") && err.contains("--hold TAG=none"), "{err}");
    let j = json(&bin().args(["segment", "--json"]).arg(&p).output().unwrap());
    validate_schema("segment.schema.json", &j);
    let held = j["held_tags"].as_array().unwrap();
    assert_eq!(held.len(), 1, "{j}");
    assert_eq!(
        (held[0]["tag"].as_str(), held[0]["state"].as_bool(), held[0]["usual_s"].as_f64()),
        (Some("TI102.PV"), Some(false), Some(30.0))
    );
    assert!(j["repeated_gaps"].as_array().unwrap().is_empty(), "{j}");

    // `--hold TI102.PV=none` leaves its holes: one summary line, not one per
    // gap, with the hold that would fill them.
    let out = bin().args(["segment", "--hold", "TI102.PV=none"]).arg(&p).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    let ti_lines = text.lines().filter(|l| l.contains("TI102.PV")).count();
    assert_eq!(ti_lines, 1, "one summary line, not one per gap: {text}");
    assert!(text.contains("90 gaps, typically 30 s") && text.contains("--hold TI102.PV=30s"), "{text}");
    let j = json(&bin().args(["segment", "--json", "--hold", "none"]).arg(&p).output().unwrap());
    validate_schema("segment.schema.json", &j);
    assert_eq!(j["repeated_gaps"][0]["suggested_hold"], "TI102.PV=30s");
    assert!(j["held_tags"].as_array().unwrap().is_empty(), "{j}");

    // `info` shows the file as it is; --hold TI102.PV=30s fills TI102 only:
    // LI200's outage stays.
    let j = json(&bin().args(["info", "--json"]).arg(&p).output().unwrap());
    let by = |j: &serde_json::Value, t: &str| j["tags"].as_array().unwrap().iter().find(|x| x["tag"] == t).unwrap().clone();
    assert_eq!(by(&j, "TI102.PV")["gaps"], 90);
    let j = json(&bin().args(["info", "--json", "--hold", "TI102.PV=30s"]).arg(&p).output().unwrap());
    assert_eq!(by(&j, "TI102.PV")["gaps"], 0);
    assert_eq!(by(&j, "LI200.PV")["longest_gap_s"], 300.0);
    // A plain --hold 5min fills every tag, erasing the outage.
    let j = json(&bin().args(["info", "--json", "--hold", "5min"]).arg(&p).output().unwrap());
    assert_eq!(by(&j, "LI200.PV")["gaps"], 0);
    // The plant file's hold, with the plain rule for the others.
    let plant = file(&d, "p.plant.toml", "[tags.\"TI102.PV\"]\nhold = \"30s\"\n");
    let out = bin().args(["segment", "--json", "--plant"]).arg(&plant).arg(&p).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json(&out);
    assert!(j["periods"].as_array().unwrap().iter().all(|x| x["tag"] != "TI102.PV"), "{j}");
    assert!(j["held_tags"].as_array().unwrap().is_empty(), "the user's rule, not the automatic one: {j}");
    let bad = file(&d, "bad.plant.toml", "[tags.\"TI102.PV\"]\nhold = \"soon\"\n");
    assert_bad_input(
        bin().arg("segment").arg("--plant").arg(&bad).arg(&p),
        &["bad.plant.toml", "tags.\"TI102.PV\".hold", "not a duration"],
    );
    assert_bad_input(bin().args(["segment", "--hold", "TI102.PV=never"]).arg(&p), &["--hold", "'never' is not a duration"]);
}

/// `oscillation` reads the tag stored on change as `segment` holds it, and
/// points at the hold when told to leave its holes.
#[test]
fn oscillation_reads_a_stored_on_change_tag_held() {
    let d = tmp();
    let p = file(&d, "pi.csv", &pi_export());
    let out = bin().args(["oscillation", "--json", "--tags", "TI102.PV,FIC101.PV"]).arg(&p).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let excluded = |j: &serde_json::Value| j["windows"][0]["excluded"].as_array().unwrap().iter().any(|x| x["tag"] == "TI102.PV");
    let j = json(&out);
    validate_schema("oscillation.schema.json", &j);
    assert!(!excluded(&j), "TI102 is analysed: {j}");
    let out = bin().args(["oscillation", "--hold", "none", "--tags", "TI102.PV,FIC101.PV"]).arg(&p).output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    let j = json(&bin().args(["oscillation", "--json", "--hold", "none", "--tags", "TI102.PV,FIC101.PV"]).arg(&p).output().unwrap());
    assert!(excluded(&j), "left with its holes, TI102 is too sparse: {j}");
    assert!(err.contains("'TI102.PV' looks stored on change") && err.contains("--hold TI102.PV=30s"), "{err}");
}

#[test]
fn refusals_name_the_file_the_place_and_what_to_pass() {
    let d = tmp();
    let p = file(&d, "status.csv", "Timestamp,FIC101.PV\n2026-03-01T08:00:00Z,1\n2026-03-01T08:00:01Z,Offline\n");
    assert_bad_input(bin().arg("info").arg(&p), &["status.csv", "tag 'FIC101.PV'", "line 3", "'Offline'", "docs/historian.md"]);
    let p = file(&d, "time.csv", "Timestamp,A\n2026-03-01 08:00:00,1\nlater,2\n");
    assert_bad_input(bin().arg("info").arg(&p), &["time.csv", "line 3", "'later'", "--time-format"]);
    let p = file(&d, "fmt.csv", "Timestamp,A\n1st of March,1\n");
    assert_bad_input(bin().arg("info").arg(&p), &["fmt.csv", "'1st of March'", "--time-format"]);
    let p = file(&d, "col.csv", "Timestmp,A\n2026-03-01T08:00:00Z,1\n");
    assert_bad_input(bin().arg("info").arg(&p), &["col.csv", "did you mean 'Timestmp'", "--time-column"]);
    assert_bad_input(
        bin().args(["info", "--time-column", "Tmestmp"]).arg(&p),
        &["col.csv", "no column 'Tmestmp'", "did you mean 'Timestmp'"],
    );
    assert_bad_input(bin().args(["info", "--timezone", "Europe/Berln"]).arg(&p), &["--timezone", "did you mean 'Europe/Berlin'"]);
    // A European file read with a forced ',' delimiter: the line, not polars.
    let p = file(&d, "de.csv", "Zeitstempel;A;B\n01.03.2026 08:00:00;1,5;2\n01.03.2026 08:00:01;1,5;2,25\n");
    assert_bad_input(
        bin().args(["info", "--delimiter", ","]).arg(&p),
        &["de.csv", "line 2 has 2 fields where the header has 1", "--delimiter"],
    );
    let out = bin().args(["info", "--json"]).arg(&p).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
}
