//! `forensics audit LOG --plant P [--calendar week] [-o DIR] [--json]`, and
//! `forensics audit LOG… | --manifest FILE` for a fleet (`fleet.rs`).

use std::io::Write;
use std::path::Path;

use anyhow::Result;

use clap::ValueEnum;

use crate::cli::args::{AuditArgs, AuditFailOn, CalendarArg, Global};
use crate::cli::fleet;
use crate::cli::load::{self, load_frame, load_plant, selection};
use crate::cli::output::{analyse_plantwide, clock, note, print_json, report_document, spinner, write_json};
use crate::diag::mpc::{self, AuditOptions, AuditReport, ModelVerdict, Severity};
use crate::diag::plantwide::{OscillationReport, PlantwideOptions};
use crate::error::Error;
use crate::frame::{TagFrame, human_duration};
use crate::segment::{SegmentOptions, parse_span, periods};
use crate::sink::Sink;
use crate::sink::rerun::{RerunOptions, RerunSink, RerunTarget};

pub fn run(a: &AuditArgs, g: &Global) -> Result<u8> {
    // `--period` named the calendar window before it was the grid period as
    // in every other command: say so rather than "not a duration".
    if let Some(p) = &a.read.period
        && CalendarArg::from_str(p, true).is_ok()
    {
        return Err(Error::BadOption {
            option: "--period",
            detail: format!("'{p}' is a calendar window, not a grid period: write --calendar {p} (--period is the grid period, e.g. 1min)"),
        }
        .into());
    }
    if a.fleet.is_fleet(a.logs.len()) {
        return run_fleet(a, g);
    }
    let log_path = &a.logs[0];
    let plant_path = a.plant.as_deref().expect("clap requires --plant without --manifest");
    let x = compute(log_path, plant_path, a, g)?;
    if let Some(dir) = &a.out {
        write_dir(dir, plant_path, &x, g)?;
    }
    let target = a.rerun.target().or_else(|| a.out.as_ref().map(|d| RerunTarget::Save(d.join("audit.rrd"))));
    if let Some(target) = target {
        record_to(&target, &a.rerun.options(), &x, g)?;
    }
    if a.json {
        print_json(&x.doc)?;
    } else if !g.quiet {
        print_summary(&mut std::io::stdout().lock(), &x.log, &x.frame, &x.report)?;
    }
    Ok(fail_code(a.fail_on, &x.report))
}

/// One log audited: its frame, plant, report and JSON document, and the
/// plant-wide oscillation analysis in full (for the recording).
struct Audited {
    log: String,
    frame: TagFrame,
    plant: crate::plant::Plant,
    report: AuditReport,
    oscillation: Option<OscillationReport>,
    doc: serde_json::Value,
}

fn compute(log_path: &Path, plant_path: &Path, a: &AuditArgs, g: &Global) -> Result<Audited> {
    let full = load_frame(log_path, &a.read, Some(plant_path), g)?;
    let plant = load_plant(Some(plant_path), &full, g)?.expect("a plant path was given");
    if plant.file.mpc.is_empty() {
        return Err(Error::Plant {
            key: "mpc".into(),
            detail: "the plant file has no [[mpc]] application; the audit needs one (see docs/plant.md)".into(),
        }
        .at_path(plant_path)
        .into());
    }
    let frame = match &a.span {
        Some(s) => full.slice(parse_span("--span", s, &full)?),
        None => full,
    };
    let o = options(a, &frame, g)?;
    // Bad windows are a bad option before the long work starts.
    let sel = (!a.no_oscillation).then(|| selection(&frame, Some(&plant), a.window.as_deref(), a.step.as_deref())).transpose()?;
    let sp = spinner(g, format!("auditing {} MPC application(s) over {} samples", plant.file.mpc.len(), frame.len));
    let mut report = mpc::analyse(&frame, &plant, &o).map_err(|e| e.at_path(plant_path))?;
    sp.finish_and_clear();
    // The plant-wide oscillations over the windows `oscillation` and
    // `replay` choose: one log, one answer in the three commands.
    let oscillation = match sel {
        Some(sel) => match analyse_plantwide(&frame, Some(&plant), &sel, &PlantwideOptions::default(), g) {
            Ok(r) => {
                mpc::attach_oscillation(&mut report, Ok(&r));
                Some(r)
            }
            Err(e) => {
                note(g, &format!("warning: oscillation analysis skipped: {e}"));
                mpc::attach_oscillation(&mut report, Err(e.to_string()));
                None
            }
        },
        None => None,
    };
    let log = log_path.display().to_string();
    let doc = report_document("audit", &log, &frame, &report)?;
    Ok(Audited { log, frame, plant, report, oscillation, doc })
}

/// `-o DIR`: audit.json, report.html, report.md, findings.parquet.
fn write_dir(dir: &Path, plant_path: &Path, x: &Audited, g: &Global) -> Result<()> {
    write_json(dir, "audit.json", &x.doc)?;
    let meta = crate::sink::report::ReportMeta {
        log: x.log.clone(),
        plant: plant_path.display().to_string(),
        forensics_version: env!("CARGO_PKG_VERSION").to_string(),
        command: command_line(),
    };
    let sp = spinner(g, "writing the report".into());
    let mut report = crate::sink::report::ReportSink::new(dir, &x.plant, meta);
    let mut findings = crate::sink::findings::FindingsSink::default();
    for sink in [&mut report as &mut dyn Sink, &mut findings] {
        sink.write_audit(&x.frame, &x.report)?;
    }
    let rows = findings.write(&dir.join("findings.parquet"))?;
    sp.finish_and_clear();
    note(g, &format!("report: {} (and report.md, audit.json, findings.parquet with {rows} rows)", dir.join("report.html").display()));
    Ok(())
}

/// The command line for the report, without the options that only decide
/// how a fleet is scheduled (`--jobs`, `--memory-budget`): the report does
/// not depend on them.
fn command_line() -> String {
    let mut out = Vec::new();
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        if matches!(a.as_str(), "--jobs" | "-j" | "--memory-budget") {
            args.next();
        } else if !(a.starts_with("--jobs=")
            || a.starts_with("--memory-budget=")
            || (a.starts_with("-j") && a.len() > 2 && a[2..].bytes().all(|b| b.is_ascii_digit())))
        {
            out.push(a);
        }
    }
    out.join(" ")
}

fn record_to(target: &RerunTarget, opts: &RerunOptions, x: &Audited, g: &Global) -> Result<()> {
    let sp = spinner(g, "writing the recording".into());
    let r = record(target, opts, &x.plant, &x.frame, &x.report, x.oscillation.as_ref());
    sp.finish_and_clear();
    note(g, &r?);
    Ok(())
}

/// Several logs or a manifest: one audit per log (docs/fleet.md).
fn run_fleet(a: &AuditArgs, g: &Global) -> Result<u8> {
    fleet::refuse_recording(&a.rerun, "-o DIR writes DIR/<plant>/<log>/audit.rrd per log")?;
    let f =
        fleet::Fleet { command: "audit", args: &a.fleet, logs: &a.logs, plant: a.plant.as_deref(), out: a.out.as_deref(), json: a.json };
    fleet::run(&f, g, |e, q| {
        let plant_path = fleet::plant_path(e)?;
        let x = compute(&e.log, plant_path, a, q)?;
        let plant_name = e.plant_name(Some(&x.plant));
        if let Some(out) = &a.out {
            let dir = e.dir(out, plant_name.as_deref());
            write_dir(&dir, plant_path, &x, q)?;
            record_to(&RerunTarget::Save(dir.join("audit.rrd")), &a.rerun.options(), &x, q)?;
        }
        let mut summary = Vec::new();
        print_summary(&mut summary, &x.log, &x.frame, &x.report)?;
        Ok(fleet::Done {
            code: fail_code(a.fail_on, &x.report),
            plant_name,
            report: serde_json::value::to_raw_value(&x.doc)?,
            findings: Some(crate::sink::findings::audit_table(&x.frame, &x.report)?),
            summary,
        })
    })
}

/// The recording: the tags, the operating periods, the audit; returns the note for the user.
fn record(
    target: &RerunTarget,
    opts: &RerunOptions,
    plant: &crate::plant::Plant,
    frame: &TagFrame,
    report: &AuditReport,
    oscillation: Option<&OscillationReport>,
) -> Result<String> {
    let app_id = plant.file.name.clone().unwrap_or_else(|| "forensics".into());
    let seg = periods(frame, Some(plant), &SegmentOptions::default())?;
    let mut sink = RerunSink::open(target, &app_id, opts, Some(frame.start_ns))?;
    sink.write_frame(frame, Some(plant))?;
    sink.write_periods(frame, &seg.periods)?;
    sink.focus_diagnostics();
    sink.write_audit(frame, report)?;
    if let Some(o) = oscillation {
        sink.write_oscillation(frame, o)?;
    }
    let summary = sink.finish()?;
    Ok(format!("recording: {} entities written to {}", summary.entities.len(), summary.target))
}

/// The options: the TOML file, then the flags on top.
fn options(a: &AuditArgs, frame: &TagFrame, g: &Global) -> Result<AuditOptions> {
    load::options(
        a.options.as_deref(),
        "docs/audit.md",
        g,
        |o: &mut AuditOptions| {
            o.calendar = a.calendar.into();
            o.step_test = a.step_test.as_deref().map(|s| parse_span("--step-test", s, frame)).transpose()?;
            o.reident_span = a.reident_span.as_deref().map(|s| parse_span("--reident-span", s, frame)).transpose()?;
            if a.no_reident {
                o.reidentify = false;
            }
            Ok(())
        },
        AuditOptions::validate,
    )
}

fn fail_code(f: Option<AuditFailOn>, r: &AuditReport) -> u8 {
    let hit = match f {
        None => false,
        Some(AuditFailOn::Alarm) => r.findings.iter().any(|x| x.severity == Severity::Alarm),
        Some(AuditFailOn::Violation) => r.findings.iter().any(|x| x.topic == "violation"),
        Some(AuditFailOn::BadModel) => r.apps.iter().flat_map(|a| &a.cvs).any(|c| c.model.model_verdict == Some(ModelVerdict::BadModel)),
    };
    u8::from(hit)
}

fn pct(x: Option<f64>) -> String {
    x.map_or_else(|| "–".into(), |v| format!("{v:.1}"))
}

fn print_summary(out: &mut impl Write, file: &str, frame: &TagFrame, r: &AuditReport) -> Result<()> {
    writeln!(
        out,
        "{file}: {} samples at {} from {}, {} window(s)",
        frame.len,
        human_duration(frame.period_secs()),
        clock(frame, 0),
        r.windows.len()
    )?;
    for a in &r.apps {
        writeln!(out, "\n{}: service factor {:.1} %, longest on stretch {}", a.app, a.service_factor_pct, human_duration(a.longest_on_s))?;
        writeln!(out, "  {:<6} {:>8} {:>8} {:>8}  cost action", "MV", "high %", "low %", "free %")?;
        for m in &a.mvs {
            writeln!(
                out,
                "  {:<6} {:>8} {:>8} {:>8}  {:?}{}",
                m.name,
                pct(m.high_limit_activation_pct),
                pct(m.low_limit_activation_pct),
                pct(m.free_pct),
                m.cost_action,
                if m.stuck_at_limit { "  (stuck)" } else { "" }
            )?;
        }
        writeln!(
            out,
            "  {:<6} {:>7} {:>7} {:>7} {:>7} {:>8} {:>7} {:>7} {:>7}",
            "CV", "hi %", "lo %", "out %", "avg %", "peak %", "var ↓%", "sim %", "index"
        )?;
        for c in &a.cvs {
            writeln!(
                out,
                "  {:<6} {:>7} {:>7} {:>7} {:>7} {:>8} {:>7} {:>7} {:>7}",
                c.name,
                pct(c.high_limit_activation_pct),
                pct(c.low_limit_activation_pct),
                pct(c.out_of_limits_pct),
                pct(c.average_violation_pct),
                pct(c.peak_violation_pct),
                pct(c.variance_reduction_pct),
                pct(c.model.simulation_fit_pct),
                pct(c.model.model_index_pct)
            )?;
        }
        let incidents = a.episodes.iter().filter(|e| e.initiating).count();
        writeln!(out, "  {} violation episode(s) in {incidents} incident(s)", a.episodes.len())?;
    }
    if let Some(o) = &r.oscillation {
        let fundamentals: Vec<_> = o.diagnosis.iter().filter(|d| !d.is_harmonic()).collect();
        writeln!(out, "\nPlant-wide oscillations ({}):", o.windowing.reason)?;
        if fundamentals.is_empty() {
            writeln!(out, "  none found")?;
        }
        for d in fundamentals {
            writeln!(out, "  {}", d.headline)?;
        }
    }
    if !r.findings.is_empty() {
        writeln!(out, "\nFindings:")?;
        for f in &r.findings {
            let tag = match f.severity {
                Severity::Alarm => "ALARM",
                Severity::Warning => "warn ",
                Severity::Info => "info ",
            };
            writeln!(out, "  {tag} {}", f.text)?;
        }
    }
    for s in &r.skipped {
        writeln!(out, "  not computed: {}: {}", s.what, s.reason)?;
    }
    Ok(())
}
