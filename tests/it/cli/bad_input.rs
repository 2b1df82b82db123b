//! One test per bad-input class: exit code 2, one line naming the file and
//! the tag/position, and what to do. Never a panic.

use crate::common::*;
use forensics::source::Format;

#[test]
fn missing_file() {
    assert_bad_input(bin().args(["info", "/nonexistent/run.mcap"]), &["/nonexistent/run.mcap", "No such file"]);
}

#[test]
fn not_a_log() {
    let d = tmp();
    let p = d.path().join("notes.bin");
    std::fs::write(&p, b"\x00\x01hello world").unwrap();
    assert_bad_input(bin().arg("info").arg(&p), &["notes.bin", "not an MCAP, Parquet or CSV"]);
}

#[test]
fn truncated_mcap_reports_messages_read_and_salvages() {
    let d = tmp();
    let p = write(d.path(), "run.mcap", &small_log(3000), Format::Mcap);
    let bytes = std::fs::read(&p).unwrap();
    let cut = d.path().join("cut.mcap");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).unwrap();
    let line = assert_bad_input(bin().arg("info").arg(&cut), &["cut.mcap", "truncated MCAP after", "--salvage"]);
    let n: u64 = line.split("after ").nth(1).unwrap().split(' ').next().unwrap().parse().unwrap();
    assert!(n > 0, "{line}");
    let out = bin().args(["info", "--json", "--salvage"]).arg(&cut).output().unwrap();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let j = json(&out);
    assert!(j["salvage"].as_str().unwrap().contains("damaged"), "{j}");
    let samples: u64 = j["tags"].as_array().unwrap().iter().map(|t| t["samples"].as_u64().unwrap()).sum();
    assert!(samples >= n.saturating_sub(1) && samples < 4 * 3000, "{samples} vs {n}");
}

#[test]
fn unknown_schema() {
    let d = tmp();
    let p = d.path().join("proto.mcap");
    let f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
    let mut w = mcap::Writer::new(f).unwrap();
    let s = w.add_schema("foxglove.CompressedImage", "protobuf", b"\x0a\x00").unwrap();
    let c = w.add_channel(s, "/camera", "protobuf", &Default::default()).unwrap();
    let h = mcap::records::MessageHeader { channel_id: c, sequence: 0, log_time: 1, publish_time: 1 };
    w.write_to_known_channel(&h, b"\x08\x01").unwrap();
    w.finish().unwrap();
    drop(w);
    assert_bad_input(bin().arg("info").arg(&p), &["proto.mcap", "/camera", "no message 'foxglove.CompressedImage'"]);
}

#[test]
fn non_numeric_value_in_mcap_and_csv() {
    let d = tmp();
    let p = d.path().join("text.mcap");
    let f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
    let mut w = mcap::Writer::new(f).unwrap();
    let s = w.add_schema("forensics.TagSample", "jsonschema", b"{}").unwrap();
    let c = w.add_channel(s, "FC1.pv", "json", &Default::default()).unwrap();
    for (i, body) in [r#"{"value":1.0}"#, r#"{"value":"abc"}"#].iter().enumerate() {
        let t = (T0 + i as i64 * SEC) as u64;
        let h = mcap::records::MessageHeader { channel_id: c, sequence: i as u32, log_time: t, publish_time: t };
        w.write_to_known_channel(&h, body.as_bytes()).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    assert_bad_input(bin().arg("info").arg(&p), &["text.mcap", "FC1.pv", "not numeric"]);

    let csv = d.path().join("wide.csv");
    std::fs::write(&csv, "timestamp,FC1.pv\n2024-01-01T00:00:00Z,1.5\n2024-01-01T00:00:01Z,oops\n").unwrap();
    assert_bad_input(bin().arg("info").arg(&csv), &["wide.csv", "FC1.pv", "line 3", "oops", "neither a number nor a historian status"]);
}

#[test]
fn duplicate_timestamps() {
    let d = tmp();
    let csv = d.path().join("dup.csv");
    std::fs::write(
        &csv,
        "timestamp,tag,value\n2024-01-01T00:00:00Z,A,1\n2024-01-01T00:00:01Z,A,2\n2024-01-01T00:00:01Z,A,3\n2024-01-01T00:00:02Z,A,4\n",
    )
    .unwrap();
    assert_bad_input(bin().arg("info").arg(&csv), &["dup.csv", "tag 'A'", "duplicate timestamp 2024-01-01T00:00:01Z", "sample 2"]);
    let out = bin().args(["info", "--json", "--sort"]).arg(&csv).output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(json(&out)["tags"][0]["samples"], 3);
}

#[test]
fn backwards_timestamps() {
    let d = tmp();
    let csv = d.path().join("back.csv");
    std::fs::write(&csv, "timestamp,A\n2024-01-01T00:00:00Z,1\n2024-01-01T00:00:02Z,2\n2024-01-01T00:00:01Z,3\n").unwrap();
    assert_bad_input(bin().arg("info").arg(&csv), &["back.csv", "tag 'A'", "backwards at sample 2", "--sort"]);
    let out = bin().args(["info", "--json", "--sort"]).arg(&csv).output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    assert_eq!(json(&out)["tags"][0]["valid"], 3);
}

#[test]
fn unknown_tag_and_empty_selection() {
    let d = tmp();
    let p = write(d.path(), "run.parquet", &small_log(100), Format::ParquetLong);
    assert_bad_input(
        bin().args(["info", "--tags", "LC1.pvv"]).arg(&p),
        &["run.parquet", "tag 'LC1.pvv' is not in the log", "did you mean 'LC1.pv'"],
    );
    assert_bad_input(bin().args(["info", "--tags", "ZZ*"]).arg(&p), &["run.parquet", "--tags ZZ*", "selects no data"]);
    let m = write(d.path(), "run.mcap", &small_log(100), Format::Mcap);
    assert_bad_input(bin().args(["info", "--tags", "LC1.pvv"]).arg(&m), &["run.mcap", "did you mean 'LC1.pv'"]);
    assert_bad_input(bin().args(["info", "--from", "2030-01-01T00:00:00Z"]).arg(&m), &["run.mcap", "selects no data"]);
}

#[test]
fn invalid_plant_file() {
    let d = tmp();
    let p = write(d.path(), "run.mcap", &small_log(100), Format::Mcap);
    let bad = d.path().join("bad.plant.toml");
    std::fs::write(&bad, "[[loops]]\nname = \"LC1\"\npv = \n").unwrap();
    assert_bad_input(bin().arg("segment").arg(&p).arg("--plant").arg(&bad), &["bad.plant.toml", "line 3"]);
    let missing = d.path().join("missing.plant.toml");
    std::fs::write(&missing, SMALL_PLANT.replace("\"LC1.op\"", "\"LC1.out\"")).unwrap();
    assert_bad_input(
        bin().arg("segment").arg(&p).arg("--plant").arg(&missing),
        &["missing.plant.toml", "loops[0].op", "'LC1.out' is not in the log", "did you mean 'LC1.op'"],
    );
}

#[test]
fn bad_options() {
    let d = tmp();
    let p = write(d.path(), "run.mcap", &small_log(10), Format::Mcap);
    assert_bad_input(bin().args(["info", "--from", "yesterday"]).arg(&p), &["--from", "RFC 3339"]);
    assert_bad_input(bin().args(["info", "--period", "fast"]).arg(&p), &["--period", "not a duration"]);
    let out = bin().args(["info", "--no-such-flag"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn wrong_table_layout() {
    let d = tmp();
    let csv = d.path().join("notime.csv");
    std::fs::write(&csv, "when,A\n1,2\n").unwrap();
    assert_bad_input(bin().arg("info").arg(&csv), &["notime.csv", "no 'timestamp' column", "'when'"]);
}

#[test]
fn wrong_message_schema() {
    let d = tmp();
    let p = d.path().join("noval.mcap");
    let f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
    let mut w = mcap::Writer::new(f).unwrap();
    let s = w.add_schema("forensics.TagSample", "jsonschema", b"{}").unwrap();
    let c = w.add_channel(s, "TC1.pv", "json", &Default::default()).unwrap();
    let t = T0 as u64;
    let h = mcap::records::MessageHeader { channel_id: c, sequence: 0, log_time: t, publish_time: t };
    w.write_to_known_channel(&h, br#"{"val": 3.0}"#).unwrap();
    w.finish().unwrap();
    drop(w);
    assert_bad_input(bin().arg("info").arg(&p), &["noval.mcap", "TC1.pv", "no \"value\" field", &format!("{T0} ns")]);
}

#[test]
fn nan_values_are_invalid_not_numbers() {
    // NaN in a float column is no measurement: it counts as invalid and
    // never reaches the output as a number.
    let d = tmp();
    let mut log = small_log(50);
    log.series[0].value[10] = f64::NAN;
    let p = write(d.path(), "holes.parquet", &log, Format::ParquetLong);
    let out = bin().args(["info", "--json"]).arg(&p).output().unwrap();
    assert_eq!(out.status.code(), Some(0));
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(!text.contains("NaN") && !text.contains("nan"), "{text}");
    let j = json(&out);
    let t = &j["tags"][0];
    assert_eq!(t["invalid"], 1, "{t}");
}

#[test]
fn broken_pipe_is_not_an_error() {
    use std::io::Read;
    let d = tmp();
    // A tag sampled every other second beside one sampled every second: 5 000
    // one-point gaps, far more text than a pipe buffer holds.
    let mut log = small_log(10_000);
    for s in &mut log.series {
        if s.tag == "LC1.op" {
            let keep: Vec<usize> = (0..s.len()).step_by(2).collect();
            s.t_ns = keep.iter().map(|&i| s.t_ns[i]).collect();
            s.value = keep.iter().map(|&i| s.value[i]).collect();
            s.quality = keep.iter().map(|&i| s.quality[i]).collect();
        }
    }
    let p = write(d.path(), "run.mcap", &log, Format::Mcap);
    // Close our end after the first bytes, like `forensics segment … | head -1`.
    let mut child = std::process::Command::new(assert_cmd::cargo::cargo_bin("forensics"))
        .args(["segment", "--plant"])
        .arg({
            let pl = d.path().join("p.toml");
            std::fs::write(&pl, SMALL_PLANT).unwrap();
            pl
        })
        .arg(&p)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    let mut first = [0u8; 8];
    child.stdout.as_mut().unwrap().read_exact(&mut first).unwrap();
    drop(child.stdout.take());
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
    assert!(out.status.code() == Some(0), "{:?} {err}", out.status.code());
}

/// One option name, one meaning: `convert --to` and `audit --period` are the
/// time bound and the grid period as in every other command; their old
/// meanings get an error naming the new spelling, not a silent other meaning.
#[test]
fn old_spellings_say_what_to_write() {
    let d = tmp();
    let p = write(d.path(), "run.mcap", &small_log(100), Format::Mcap);
    let out = d.path().join("out.bin");
    assert_bad_input(bin().arg("convert").arg(&p).arg(&out).args(["--to", "parquet-long"]), &["--to", "--format parquet-long"]);
    assert_bad_input(bin().arg("convert").arg(&p).arg(&out), &["out.bin", "--format"]);
    let rows = |bound: &[&str]| {
        let csv = d.path().join("out.csv");
        bin().arg("convert").arg(&p).arg(&csv).args(["--format", "csv-long"]).args(bound).assert().success();
        std::fs::read_to_string(&csv).unwrap().lines().count()
    };
    // Samples 0..50 of 100 (sample 50 is at the bound, which is exclusive).
    let (all, half) = (rows(&[]), rows(&["--to", "2024-03-04T05:06:57Z"]));
    assert!(half > 1 && half < all * 6 / 10 && half > all * 4 / 10, "{half} of {all} rows");
    assert_bad_input(bin().args(["audit", "--period", "week", "--plant", "p.toml"]).arg(&p), &["--period", "--calendar week"]);
    for old in [["convert", "--to-time"], ["audit", "--grid"]] {
        let o = bin().args(old).arg("1s").arg(&p).output().unwrap();
        assert_eq!(o.status.code(), Some(2), "{old:?} is gone");
    }
}

/// A bad value names what the user wrote: the flag when it came from one,
/// the options file's key (and the file) when it came from there.
#[test]
fn bad_values_name_the_flag_or_the_key() {
    let d = tmp();
    let p = write(d.path(), "run.mcap", &small_log(200), Format::Mcap);
    let opts = d.path().join("opts.toml");
    let flag = assert_bad_input(bin().args(["oscillation", "--max-fill", "2"]).arg(&p), &["--max-fill: 2 is not a fraction"]);
    assert!(!flag.contains("max_fill"), "{flag}");
    std::fs::write(&opts, "max_fill = 2.0\n").unwrap();
    let key = assert_bad_input(bin().arg("oscillation").arg(&p).arg("--options").arg(&opts), &["opts.toml: max_fill: 2 is not a fraction"]);
    assert!(!key.contains("--max-fill"), "{key}");
    std::fs::write(&opts, "[oscillation.categorise]\nalpha = 1.5\n").unwrap();
    assert_bad_input(bin().arg("oscillation").arg(&p).arg("--options").arg(&opts), &["opts.toml: oscillation.categorise.alpha: 1.5"]);
    assert_bad_input(bin().args(["oscillation", "--alpha", "1.5", "--options"]).arg(&opts).arg(&p), &["--alpha: 1.5"]);
    let plant = d.path().join("p.plant.toml");
    std::fs::write(&plant, "").unwrap();
    std::fs::write(&opts, "[divergence]\nlambda = 2.0\n").unwrap();
    assert_bad_input(
        bin().args(["validate", "all", "--plant"]).arg(&plant).arg("--options").arg(&opts).arg(&p),
        &["opts.toml: divergence.lambda: "],
    );
    assert_bad_input(bin().args(["validate", "all", "--lambda", "2", "--plant"]).arg(&plant).arg(&p), &["--lambda: "]);
    std::fs::write(&opts, "[robust]\ngamma = 1.0\n").unwrap();
    assert_bad_input(
        bin().args(["validate", "all", "--plant"]).arg(&plant).arg("--options").arg(&opts).arg(&p),
        &["opts.toml: robust.gamma: "],
    );
    assert_bad_input(bin().args(["validate", "all", "--gamma", "1", "--plant"]).arg(&plant).arg(&p), &["--gamma: "]);
    assert_bad_input(bin().args(["info", "--tags", "LC[1"]).arg(&p), &["--tags: bad pattern"]);
}
