//! `forensics validate divergence|robust|fm|all LOG --plant P [--loop L]
//! [--span A..B] [--reference A..B] [--json] [--rrd FILE]`.

use std::io::Write;
use std::path::Path;

use anyhow::Result;

use crate::cli::args::{Global, ValidateArgs, ValidateFailOn, ValidateMethod};
use crate::cli::fleet;
use crate::cli::load::{self, load_frame, load_plant};
use crate::cli::output::{clock, note, print_json, record_diagnostic, spinner, validation_document, write_json};
use crate::diag::validation::divergence;
use crate::diag::validation::loops::{self, LoopValidation, Method, ValidationOptions, ValidationReport};
use crate::frame::{TagFrame, human_duration};
use crate::plant::Plant;
use crate::segment::{parse_samples, parse_span};
use crate::sink::Sink;

pub fn run(a: &ValidateArgs, g: &Global) -> Result<u8> {
    if a.fleet.is_fleet(a.logs.len()) {
        return run_fleet(a, g);
    }
    let log = &a.logs[0];
    let plant_path = a.plant.as_deref().expect("clap requires --plant without --manifest");
    let (frame, plant, report) = compute(log, plant_path, a, g)?;
    record_diagnostic(&a.rerun, &plant, &frame, g, |sink| sink.write_validation(&frame, &report))?;
    let doc = validation_document(&log.display().to_string(), &frame, &report)?;
    if let Some(dir) = &a.out {
        write_dir(dir, &doc, &frame, &report, g)?;
    }
    if a.json {
        print_json(&doc)?;
    } else if !g.quiet {
        print_report(&mut std::io::stdout().lock(), &log.display().to_string(), &frame, &report)?;
    }
    Ok(fail_code(a.fail_on, &report))
}

fn compute(log: &Path, plant_path: &Path, a: &ValidateArgs, g: &Global) -> Result<(TagFrame, Plant, ValidationReport)> {
    let full = load_frame(log, &a.read, Some(plant_path), g)?;
    let plant = load_plant(Some(plant_path), &full, g)?.expect("a plant path was given");
    let frame = match &a.span {
        Some(s) => full.slice(parse_span("--span", s, &full)?),
        None => full,
    };
    let o = options(a, &frame, g)?;
    let methods = methods(a.method);
    let sp = spinner(g, format!("validating loop models over {} samples", frame.len));
    let report = loops::analyse(&frame, &plant, &a.loops, &methods, &o).map_err(|e| e.at_path(log))?;
    sp.finish_and_clear();
    Ok((frame, plant, report))
}

/// `-o DIR`: validate.json (the --json document) and findings.parquet.
fn write_dir(dir: &Path, doc: &serde_json::Value, frame: &TagFrame, report: &ValidationReport, g: &Global) -> Result<()> {
    let path = write_json(dir, "validate.json", doc)?;
    let mut findings = crate::sink::findings::FindingsSink::default();
    findings.write_validation(frame, report)?;
    let rows = findings.write(&dir.join("findings.parquet"))?;
    note(g, &format!("wrote {} and findings.parquet with {rows} rows", path.display()));
    Ok(())
}

/// Several logs or a manifest: one validation per log (docs/fleet.md).
fn run_fleet(a: &ValidateArgs, g: &Global) -> Result<u8> {
    fleet::refuse_recording(&a.rerun, "replay each log (forensics replay LOG --plant P --rrd FILE)")?;
    let f =
        fleet::Fleet { command: "validate", args: &a.fleet, logs: &a.logs, plant: a.plant.as_deref(), out: a.out.as_deref(), json: a.json };
    fleet::run(&f, g, |e, q| {
        let plant_path = fleet::plant_path(e)?;
        let (frame, plant, report) = compute(&e.log, plant_path, a, q)?;
        let plant_name = e.plant_name(Some(&plant));
        let doc = validation_document(&e.log.display().to_string(), &frame, &report)?;
        if let Some(out) = &a.out {
            write_dir(&e.dir(out, plant_name.as_deref()), &doc, &frame, &report, q)?;
        }
        let mut summary = Vec::new();
        print_report(&mut summary, &e.log.display().to_string(), &frame, &report)?;
        Ok(fleet::Done {
            code: fail_code(a.fail_on, &report),
            plant_name,
            report: serde_json::value::to_raw_value(&doc)?,
            findings: Some(crate::sink::findings::validation_table(&frame, &report)?),
            summary,
        })
    })
}

fn methods(m: ValidateMethod) -> Vec<Method> {
    match m {
        ValidateMethod::Divergence => vec![Method::Divergence],
        ValidateMethod::Robust => vec![Method::Robust],
        ValidateMethod::Fm => vec![Method::Fm],
        ValidateMethod::All => Method::ALL.to_vec(),
    }
}

/// The options: the TOML file, then the flags on top.
fn options(a: &ValidateArgs, frame: &TagFrame, g: &Global) -> Result<ValidationOptions> {
    load::options(
        a.options.as_deref(),
        "docs/validation.md",
        g,
        |o: &mut ValidationOptions| {
            o.reference = a.reference.as_deref().map(|s| parse_span("--reference", s, frame)).transpose()?;
            o.sigma_reference = a.sigma_reference.as_deref().map(|s| parse_span("--sigma-reference", s, frame)).transpose()?;
            if let Some(l) = a.lambda {
                o.divergence.lambda = l;
            }
            if let Some(gm) = a.gamma {
                o.robust.gamma = gm;
            }
            if let Some(w) = &a.window {
                o.robust.window_len = parse_samples("--window", w, frame.period_ns)?;
            }
            if let Some(s) = &a.step {
                o.robust.step = parse_samples("--step", s, frame.period_ns)?;
            }
            if let Some(m) = a.max_fill {
                o.max_fill = Some(m);
            }
            o.identify = a.identify;
            Ok(())
        },
        |o| {
            o.divergence.validate()?;
            o.validate()
        },
    )
}

fn fail_code(f: Option<ValidateFailOn>, r: &ValidationReport) -> u8 {
    let hit = match f {
        None => false,
        Some(ValidateFailOn::Alarm) => r.loops.iter().any(LoopValidation::alarmed),
        Some(ValidateFailOn::PlantChange) => {
            r.loops.iter().any(|l| l.divergence.as_ref().is_some_and(|d| d.verdict == divergence::Verdict::PlantChange))
        }
    };
    u8::from(hit)
}

fn alarms_text(frame: &TagFrame, a: &[crate::diag::alarm::AlarmInterval]) -> String {
    if a.is_empty() {
        return "no alarm".into();
    }
    let mut parts: Vec<String> = a
        .iter()
        .take(3)
        .map(|i| {
            format!(
                "{} – {} ({})",
                clock(frame, i.start_sample),
                clock(frame, i.end_sample),
                human_duration(i.len() as f64 * frame.period_secs())
            )
        })
        .collect();
    if a.len() > 3 {
        parts.push(format!("and {} more", a.len() - 3));
    }
    format!("alarm {}", parts.join(", "))
}

fn print_report(out: &mut impl Write, file: &str, frame: &TagFrame, r: &ValidationReport) -> Result<()> {
    writeln!(
        out,
        "{file}: {} samples at {} from {}, {} loop{}",
        frame.len,
        human_duration(frame.period_secs()),
        clock(frame, 0),
        r.loops.len(),
        if r.loops.len() == 1 { "" } else { "s" }
    )?;
    for l in &r.loops {
        writeln!(
            out,
            "\n{} ({} ← {}), model {}",
            l.loop_name,
            l.pv,
            l.op.as_deref().unwrap_or("-"),
            l.model_tf.as_deref().unwrap_or("none")
        )?;
        writeln!(out, "  reference     {} – {}", clock(frame, l.reference.start_sample), clock(frame, l.reference.end_sample))?;
        for f in &l.filled {
            writeln!(out, "  bridged       {} invalid samples of {}", f.samples, f.tag)?;
        }
        if let Some(d) = &l.divergence {
            writeln!(out, "  divergence    {}", verdict_text(d.verdict))?;
            for c in &d.caveats {
                writeln!(out, "    caveat: {c}")?;
            }
            for alg in &d.algorithms {
                writeln!(
                    out,
                    "    algorithm {} ({}): {}",
                    alg.algorithm,
                    if alg.algorithm == 1 { "η, Eq. 5.13" } else { "μ, Eq. 5.28" },
                    alarms_text(frame, &alg.alarms)
                )?;
            }
        }
        if let Some(rb) = &l.robust {
            for p in &rb.propositions {
                let worst = p.max_value.map_or_else(|| "-".into(), |v| format!("{v:.2}"));
                writeln!(
                    out,
                    "  {:<13} max test value {worst} (limit 1): {}",
                    p.method.replace("proposition_", "prop. ").replace('_', "."),
                    alarms_text(frame, &p.alarms)
                )?;
            }
        }
        if let Some(fm) = &l.fm {
            let rmqi = fm.rmqi.map_or_else(|| "-".into(), |v| format!("{v:.2}"));
            writeln!(
                out,
                "  FM            {:.4} (benchmark {}, RMQI {rmqi}): {}",
                fm.fm,
                fm.benchmark_fm.map_or_else(|| "-".into(), |v| format!("{v:.4}")),
                alarms_text(frame, &fm.alarms)
            )?;
        }
        for s in &l.skipped {
            writeln!(out, "  {:<13} not run: {}", s.method, s.reason)?;
        }
        for c in &l.caveats {
            writeln!(out, "  caveat        {c}")?;
        }
    }
    Ok(())
}

fn verdict_text(v: divergence::Verdict) -> String {
    serde_json::to_value(v).ok().and_then(|x| x.as_str().map(|s| s.replace('_', " "))).unwrap_or_default()
}
