//! `forensics replay LOG [--plant P] (--rrd FILE | --rerun | --connect ADDR)`:
//! the tags, the operating periods and the diagnostics in one recording.

use anyhow::{Result, bail};
use serde::Serialize;

use crate::cli::args::{Global, ReplayArgs};
use crate::cli::load::{load_frame, load_plant, selection};
use crate::cli::output::{
    SegmentReport, analyse_plantwide, app_id, mismatch_document, note, print_json, segment_report, spinner, validation_document,
};
use crate::diag::plantwide::{OscillationReport, PlantwideOptions};
use crate::segment::{SegmentOptions, periods};
use crate::sink::Sink;
use crate::sink::rerun::{RecordingSummary, RerunSink, RerunTarget};

/// `replay --json` (schema: `schemas/replay.schema.json`).
#[derive(Debug, Serialize)]
pub struct ReplayReport {
    /// What went into the recording.
    pub recording: RecordingSummary,
    /// The operating periods logged as events.
    pub segments: SegmentReport,
    /// The oscillation analysis logged beside the tags (absent with
    /// `--no-diagnostics` or when it could not run; see `diagnostics_error`).
    pub oscillation: Option<OscillationReport>,
    /// Why a diagnostic could not run.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub diagnostics_error: Option<String>,
    /// Loop-model validation (ch. 5–6) of every loop with a model, as
    /// `validate all --json` prints it (absent without such loops).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub validation: Option<serde_json::Value>,
    /// Parity-space mismatch (ch. 4) of every MPC application with a
    /// `state_space` model, as `mismatch --json` prints it.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub mismatch: Vec<serde_json::Value>,
    /// Why validation or the mismatch test could not run, per item.
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub model_errors: Vec<String>,
}

pub fn run(a: &ReplayArgs, g: &Global) -> Result<u8> {
    let Some(target) = a.rerun.target() else {
        bail!("replay needs a destination: --rrd FILE, --rerun (spawn a viewer) or --connect ADDR")
    };
    let frame = load_frame(&a.log.log, &a.log.read, a.plant.as_deref(), g)?;
    let plant = load_plant(a.plant.as_deref(), &frame, g)?;
    let seg = periods(&frame, plant.as_ref(), &SegmentOptions::default()).map_err(|e| match &a.plant {
        Some(p) => e.at_path(p),
        None => e,
    })?;
    let mut diagnostics_error = None;
    let oscillation = if a.no_diagnostics {
        None
    } else {
        let sel = selection(&frame, plant.as_ref(), a.window.as_deref(), a.step.as_deref())?;
        match analyse_plantwide(&frame, plant.as_ref(), &sel, &PlantwideOptions::default(), g) {
            Ok(r) => Some(r),
            Err(e) => {
                note(g, &format!("warning: oscillation analysis skipped: {e}"));
                diagnostics_error = Some(e.to_string());
                None
            }
        }
    };
    // The recording is written as results come: tags and periods first, then
    // each diagnostic, the loops' validation in batches whose per-sample
    // series are dropped once drawn, so memory holds the frame and a batch,
    // not every loop's series (3 GB for 32 loops over a week at 1 s).
    let sp = spinner(g, format!("logging {} tags × {} samples to Rerun", frame.tags.len(), frame.len));
    let mut sink = RerunSink::open(&target, &app_id(plant.as_ref(), &a.log.log), &a.rerun.options(), Some(frame.start_ns))?;
    sink.write_frame(&frame, plant.as_ref())?;
    sink.write_periods(&frame, &seg.periods)?;
    if let Some(r) = &oscillation {
        sink.write_oscillation(&frame, r)?;
    }
    sp.finish_and_clear();
    // Model validation and mismatch wherever the plant file has the models.
    let mut model_errors = Vec::new();
    let mut validation = None;
    let mut mismatch = Vec::new();
    let reference = crate::cli::load::reference_flag(a.reference.as_deref(), &frame)?;
    if let (false, Some(p)) = (a.no_diagnostics, plant.as_ref()) {
        use crate::diag::validation::loops::{self as vloops, Method, ValidationOptions};
        let names = vloops::default_loops(p);
        if !names.is_empty() {
            let mut vo = ValidationOptions::default();
            vo.reference = reference.clone();
            // One loop per thread: a loop's series over a quarter are tens of MB.
            let batch = rayon::current_num_threads();
            let mut all: Option<vloops::ValidationReport> = None;
            for (b, chunk) in names.chunks(batch).enumerate() {
                let sp = spinner(g, format!("validating loop models ({} of {})", (b * batch + chunk.len()), names.len()));
                match vloops::analyse(&frame, p, chunk, &Method::ALL, &vo) {
                    Ok(mut r) => {
                        sink.write_validation(&frame, &r)?;
                        r.loops.iter_mut().for_each(vloops::LoopValidation::drop_series);
                        match &mut all {
                            Some(all) => all.loops.append(&mut r.loops),
                            None => all = Some(r),
                        }
                    }
                    Err(e) => {
                        // The loops already drawn stay in the JSON too.
                        note(g, &format!("warning: loop validation stopped: {e}"));
                        model_errors.push(format!("validation: {e}"));
                        break;
                    }
                }
                sp.finish_and_clear();
            }
            validation = all;
        }
        for app in p.file.mpc.iter().filter(|a| a.state_space.is_some()) {
            let mut mo = crate::diag::mismatch::app::AppOptions::default();
            let plant_path = a.plant.as_deref().expect("a plant was loaded from --plant");
            // The application's own reference period unless --reference
            // gives one; a bad one skips this test, as its other errors do.
            let analysed = crate::cli::load::app_reference(reference.clone(), app, &frame, plant_path).and_then(|r| {
                mo.reference = r;
                crate::diag::mismatch::app::analyse(&frame, p, app, &mo)
            });
            match analysed {
                Ok(r) => {
                    sink.write_mismatch(&frame, &r)?;
                    mismatch.push(r);
                }
                Err(e) => {
                    note(g, &format!("warning: mismatch test of {} skipped: {e}", app.name));
                    model_errors.push(format!("mismatch {}: {e}", app.name));
                }
            }
        }
    }
    let recording = sink.finish()?;
    let segments = segment_report(&a.log.log.display().to_string(), &frame, &seg);
    if a.json {
        let log = a.log.log.display().to_string();
        let validation = validation.as_ref().map(|r| validation_document(&log, &frame, r).map(without_series)).transpose()?;
        let mismatch = mismatch.iter().map(|r| mismatch_document(&log, &frame, r).map(without_series)).collect::<Result<Vec<_>>>()?;
        print_json(&ReplayReport { recording, segments, oscillation, diagnostics_error, validation, mismatch, model_errors })?;
    } else if !g.quiet {
        use std::io::Write;
        write!(std::io::stdout().lock(), "{recording}")?;
        note(g, &format!("{} operating periods logged as events", segments.periods.len()));
        if let Some(r) = &oscillation {
            // Harmonics are folded into their fundamental's line.
            let d: Vec<String> = r.diagnosis.iter().filter(|d| !d.is_harmonic()).map(|d| d.headline()).collect();
            note(
                g,
                &format!(
                    "{} oscillation(s) diagnosed (windows: {}){}",
                    d.len(),
                    r.windowing.reason,
                    if d.is_empty() { String::new() } else { format!(": {}", d.join("; ")) }
                ),
            );
        }
        if let Some(r) = &validation {
            let alarmed: Vec<&str> = r.loops.iter().filter(|l| l.alarmed()).map(|l| l.loop_name.as_str()).collect();
            note(
                g,
                &format!(
                    "{} loop model(s) validated; alarms on: {}",
                    r.loops.len(),
                    if alarmed.is_empty() { "none".into() } else { alarmed.join(", ") }
                ),
            );
            // A documented limit that bears on an alarm goes next to it.
            for l in r.loops.iter().filter(|l| l.alarmed()) {
                for c in &l.caveats {
                    note(g, &format!("  {}: {c}", l.loop_name));
                }
            }
        }
        for r in &mismatch {
            note(g, &format!("mismatch test of {}: {}", r.app, r.report.verdict_reason));
        }
        if let RerunTarget::Save(p) = &target {
            note(g, &format!("open it with: rerun {}", p.display()));
        }
    }
    Ok(0)
}

/// Empty every `series` of a `validate`/`mismatch` document (an array of
/// series becomes `[]`, one series keeps its name with `values: []`) and every
/// robust-stability window's `test_values` (its per-frequency curve). Those
/// are per-sample and per-frequency statistics, already in the recording;
/// kept, they made the JSON of a quarter of 80 loops 2 GB, then (series
/// gone) 0.5 GB (`validate --json` still prints them).
fn without_series(mut v: serde_json::Value) -> serde_json::Value {
    fn walk(v: &mut serde_json::Value) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m.iter_mut() {
                    if (k == "series" || k == "test_values") && x.is_array() {
                        *x = serde_json::Value::Array(Vec::new());
                    } else if let (true, Some(values)) = (k == "series", x.get_mut("values")) {
                        *values = serde_json::Value::Array(Vec::new());
                    } else {
                        walk(x);
                    }
                }
            }
            serde_json::Value::Array(a) => a.iter_mut().for_each(walk),
            _ => {}
        }
    }
    walk(&mut v);
    v
}
