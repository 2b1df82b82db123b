//! Format round trips through the real writers, readers and binary:
//! value-exact, times exact, quality kept where the layout has it.

use crate::common::*;
use forensics::frame::{Quality, RawLog};
use forensics::source::{self, Format, ReadOptions};

fn read(p: &std::path::Path) -> RawLog {
    source::read(p, &ReadOptions::default()).unwrap_or_else(|e| panic!("{e}"))
}

#[test]
fn parquet_mcap_parquet_is_value_exact() {
    let d = tmp();
    let orig = small_log(500);
    let pq = write(d.path(), "a.parquet", &orig, Format::ParquetLong);
    let mc = d.path().join("b.mcap");
    let back = d.path().join("c.parquet");
    bin().arg("convert").arg(&pq).arg(&mc).assert().success();
    bin().args(["convert", "--long"]).arg(&mc).arg(&back).assert().success();
    assert_same_samples(&orig, &read(&pq), true);
    assert_same_samples(&orig, &read(&mc), true);
    assert_same_samples(&orig, &read(&back), true);
}

#[test]
fn every_format_round_trips() {
    let d = tmp();
    let orig = small_log(200);
    for (name, f, q) in [("l.parquet", Format::ParquetLong, true), ("l.csv", Format::CsvLong, true), ("m.mcap", Format::Mcap, true)] {
        let p = write(d.path(), name, &orig, f);
        assert_same_samples(&orig, &read(&p), q);
    }
    // Wide layouts have no quality: non-good samples come back as missing.
    let mut expect = orig.clone();
    for s in &mut expect.series {
        for i in 0..s.len() {
            if s.quality[i] != Quality::Good {
                s.value[i] = f64::NAN;
                s.quality[i] = Quality::Good;
            }
        }
    }
    for (name, f) in [("w.parquet", Format::ParquetWide), ("w.csv", Format::CsvWide)] {
        let p = write(d.path(), name, &orig, f);
        let back = read(&p);
        // A wide table has a row for every timestamp of any tag; compare
        // each tag on its own times.
        for (x, y) in expect.series.iter().zip(&back.series) {
            let ys: Vec<(i64, u64)> = (0..y.len()).filter(|&i| !y.value[i].is_nan()).map(|i| (y.t_ns[i], y.value[i].to_bits())).collect();
            let xs: Vec<(i64, u64)> = (0..x.len()).filter(|&i| !x.value[i].is_nan()).map(|i| (x.t_ns[i], x.value[i].to_bits())).collect();
            assert_eq!(xs, ys, "{name}: {}", x.tag);
        }
    }
}

#[test]
fn mcap_reads_selectively_through_the_index() {
    let d = tmp();
    let orig = small_log(20_000);
    let mut o = forensics::source::mcap::WriteOptions::default();
    o.chunk_size = 64 * 1024;
    let p = d.path().join("big.mcap");
    forensics::source::mcap::write(&p, &orig, &o).unwrap();
    let mut ro = ReadOptions::default();
    ro.tags = vec!["LC1.*".into()];
    ro.from_ns = Some(T0 + 1000 * SEC);
    ro.to_ns = Some(T0 + 2000 * SEC);
    let log = source::read(&p, &ro).unwrap();
    assert!(log.source.indexed);
    assert_eq!(log.tags(), ["LC1.op", "LC1.pv"]);
    let op = &log.series[0];
    assert_eq!(op.len(), 1000);
    assert_eq!(op.t_ns[0], T0 + 1000 * SEC);
    // Messages outside the range were skipped, whole chunks never touched.
    let seen: u64 = log.source.channels.iter().map(|c| c.messages).sum();
    assert!(seen < 4 * 20_000 / 4, "read {seen} messages of {}", 4 * 20_000);
}

#[test]
fn mcap_without_summary_and_with_lz4_is_read_linearly() {
    let d = tmp();
    let orig = small_log(300);
    let p = d.path().join("lz4.mcap");
    let mut o = forensics::source::mcap::WriteOptions::default();
    o.compression = Some(mcap::Compression::Lz4);
    forensics::source::mcap::write(&p, &orig, &o).unwrap();
    let log = read(&p);
    assert_eq!(log.source.compression, ["lz4"]);
    assert_same_samples(&orig, &log, true);
    // Strip the summary: keep the data section, drop footer and summary.
    let bytes = std::fs::read(&p).unwrap();
    let summary_start = mcap::read::footer(&bytes).unwrap().summary_start as usize;
    let cut = d.path().join("nosummary.mcap");
    std::fs::write(&cut, &bytes[..summary_start]).unwrap();
    let mut ro = ReadOptions::default();
    ro.salvage = true;
    let log = source::read(&cut, &ro).unwrap();
    assert!(!log.source.indexed);
    assert_same_samples(&orig, &log, true);
}

#[test]
fn json_field_channels_become_tags() {
    let d = tmp();
    let p = d.path().join("fox.mcap");
    let f = std::io::BufWriter::new(std::fs::File::create(&p).unwrap());
    let mut w = mcap::Writer::new(f).unwrap();
    let s = w.add_schema("plant.Loop", "jsonschema", b"{}").unwrap();
    let c = w.add_channel(s, "/plant/LC2", "json", &Default::default()).unwrap();
    for i in 0..10u32 {
        let t = (T0 + i as i64 * SEC) as u64;
        let h = mcap::records::MessageHeader { channel_id: c, sequence: i, log_time: t, publish_time: t };
        let body = format!(r#"{{"pv": {}, "op": {}, "name": "LC2", "alarm": false}}"#, i as f64 * 0.5, 10 - i);
        w.write_to_known_channel(&h, body.as_bytes()).unwrap();
    }
    w.finish().unwrap();
    drop(w);
    let log = read(&p);
    assert_eq!(log.tags(), ["/plant/LC2.alarm", "/plant/LC2.op", "/plant/LC2.pv"]);
    assert_eq!(log.series[2].value[3], 1.5);
    assert_eq!(log.source.layout, "json_fields");
}

#[test]
fn time_range_applies_to_every_format() {
    let d = tmp();
    let orig = small_log(100);
    let mut ro = ReadOptions::default();
    ro.from_ns = Some(T0 + 10 * SEC);
    ro.to_ns = Some(T0 + 20 * SEC);
    for (name, f) in [
        ("r.mcap", Format::Mcap),
        ("r.parquet", Format::ParquetLong),
        ("w.parquet", Format::ParquetWide),
        ("r.csv", Format::CsvLong),
        ("w.csv", Format::CsvWide),
    ] {
        let p = write(d.path(), name, &orig, f);
        let log = source::read(&p, &ro).unwrap();
        let op = log.series.iter().find(|s| s.tag == "LC1.op").unwrap();
        assert_eq!(op.len(), 10, "{name}");
        assert_eq!((op.t_ns[0], op.t_ns[9]), (T0 + 10 * SEC, T0 + 19 * SEC), "{name}");
    }
}

#[test]
fn long_parquet_in_time_order_and_many_row_groups_reads_as_in_tag_order() {
    // Historian exports come sorted by tag or by time; polars hands a file
    // of many row groups over in as many chunks. Rows in time order make
    // every row a new run of its tag, and runs and chunks cross.
    use polars::prelude::*;
    let d = tmp();
    let orig = small_log(120_000);
    let by_tag = write(d.path(), "by-tag.parquet", &orig, Format::ParquetLong);
    let by_time = d.path().join("by-time.parquet");
    let lf = LazyFrame::scan_parquet(PlRefPath::try_from_path(&by_tag).unwrap(), ScanArgsParquet::default()).unwrap();
    let mut df = lf.sort(["timestamp"], SortMultipleOptions::default().with_maintain_order(true)).collect().unwrap();
    let f = std::fs::File::create(&by_time).unwrap();
    ParquetWriter::new(f).with_row_group_size(Some(7_777)).finish(&mut df).unwrap();
    let a = read(&by_tag);
    let b = read(&by_time);
    assert_same_samples(&orig, &a, true);
    assert_same_samples(&orig, &b, true);
    // A time range through the scan, the same on both.
    let mut ro = ReadOptions::default();
    ro.from_ns = Some(T0 + 50_000 * SEC);
    ro.to_ns = Some(T0 + 60_000 * SEC);
    let (ra, rb) = (source::read(&by_tag, &ro).unwrap(), source::read(&by_time, &ro).unwrap());
    assert_eq!(ra, rb);
    let op = ra.series.iter().find(|s| s.tag == "LC1.op").unwrap();
    assert_eq!((op.len(), op.t_ns[0]), (10_000, T0 + 50_000 * SEC));
}
