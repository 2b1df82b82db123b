//! The sinks through the [`Sink`] trait: the results of one log handed to
//! every sink in pipeline order, each keeping what it shows (the report,
//! which shows only the audit, writes nothing here). The findings
//! sink holds every report written to it as one table, in the order
//! written, the same rows as each report's own table.

use std::path::PathBuf;

use forensics::diag::plantwide::{self, PlantwideOptions, Selection};
use forensics::diag::validation::loops::{self, Method, ValidationOptions};
use forensics::frame::{AlignOptions, TagFrame};
use forensics::plant::Plant;
use forensics::segment::Window;
use forensics::sink::Sink;
use forensics::sink::findings::{FindingsSink, oscillation_table, validation_table};
use forensics::sink::report::{ReportMeta, ReportSink};
use forensics::sink::rerun::{RerunOptions, RerunSink, RerunTarget};
use forensics::source::{self, ReadOptions};
use polars::prelude::*;

fn sample(name: &str) -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sample-logs").join(name)
}

#[test]
fn every_sink_takes_the_results_through_the_trait() {
    let plant = Plant::load(&sample("loop-validation.plant.toml")).expect("plant");
    let log = source::read(&sample("loop-validation.mcap"), &ReadOptions::default()).expect("log");
    let frame = TagFrame::align(&log, &AlignOptions::default()).expect("frame");
    let sel = Selection {
        columns: plantwide::default_columns(&frame, Some(&plant)),
        windows: vec![Window { start: 0, end: frame.len, label: "0".into() }],
        windowing: None,
    };
    let oscillation = plantwide::analyse(&frame, Some(&plant), &sel, &PlantwideOptions::default(), &mut |_| {}).expect("oscillation");
    let names = loops::default_loops(&plant);
    assert!(names.len() >= 2, "the sample plant has loops to validate in two batches");
    let (first, rest) = names.split_at(1);
    let o = ValidationOptions::default();
    let v1 = loops::analyse(&frame, &plant, first, &Method::ALL, &o).expect("validation");
    let v2 = loops::analyse(&frame, &plant, rest, &Method::ALL, &o).expect("validation");

    let dir = tempfile::tempdir().unwrap();
    let mut findings = FindingsSink::default();
    let mut recording =
        RerunSink::open(&RerunTarget::Save(dir.path().join("x.rrd")), "sinks", &RerunOptions::default(), Some(frame.start_ns)).unwrap();
    let mut report = ReportSink::new(dir.path().join("report"), &plant, ReportMeta::default());
    for sink in [&mut findings as &mut dyn Sink, &mut recording, &mut report] {
        sink.write_frame(&frame, Some(&plant)).unwrap();
        sink.write_oscillation(&frame, &oscillation).unwrap();
        sink.write_validation(&frame, &v1).unwrap();
        sink.write_validation(&frame, &v2).unwrap();
    }

    // The report shows only the audit: nothing was written.
    assert!(report.finish().is_empty());
    assert!(!dir.path().join("report").exists());
    // The recording drew every loop of both batches.
    let summary = recording.finish().unwrap();
    for name in &names {
        let prefix = format!("/diag/validation/{name}/");
        assert!(summary.entities.iter().any(|e| e.path.starts_with(&prefix)), "{name} drawn");
    }
    // The findings: the reports' own tables, one after the other; the frame
    // adds no rows.
    let expected = oscillation_table(&frame, &oscillation)
        .unwrap()
        .vstack(&validation_table(&frame, &v1).unwrap())
        .unwrap()
        .vstack(&validation_table(&frame, &v2).unwrap())
        .unwrap();
    assert!(expected.height() > 0);
    assert_eq!(findings.len(), expected.height());
    let path = dir.path().join("findings.parquet");
    let table = findings.into_table().unwrap();
    assert!(table.equals_missing(&expected), "{table}\n{expected}");
    let mut again = FindingsSink::default();
    again.write_validation(&frame, &v1).unwrap();
    assert_eq!(again.write(&path).unwrap(), validation_table(&frame, &v1).unwrap().height());
    let back = ParquetReader::new(std::fs::File::open(&path).unwrap()).finish().unwrap();
    assert!(back.equals_missing(&validation_table(&frame, &v1).unwrap()));
}
