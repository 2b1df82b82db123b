//! `forensics mismatch LOG --plant P [--app A] [--reference A..B]
//! [--identify] [--json] [--rrd FILE]`.

use std::io::Write;

use anyhow::Result;

use crate::cli::args::{Global, MismatchArgs, MismatchFailOn};
use crate::cli::load::{self, load_frame, load_plant};
use crate::cli::output::{clock, mismatch_document, print_json, record_diagnostic, spinner};
use crate::diag::mismatch::app::{self, AppMismatch, AppOptions, ModelSource};
use crate::frame::{TagFrame, human_duration};
use crate::segment::{parse_instant, parse_span};

pub fn run(a: &MismatchArgs, g: &Global) -> Result<u8> {
    let full = load_frame(&a.log.log, &a.log.read, Some(&a.plant), g)?;
    let plant = load_plant(Some(&a.plant), &full, g)?.expect("--plant is required");
    let frame = match &a.span {
        Some(s) => full.slice(parse_span("--span", s, &full)?),
        None => full,
    };
    let application = app::find_app(&plant, a.app.as_deref()).map_err(|e| e.at_path(&a.plant))?;
    let o = load::options(
        a.options.as_deref(),
        "docs/mismatch.md",
        g,
        |o: &mut AppOptions| {
            o.reference = load::app_reference(load::reference_flag(a.reference.as_deref(), &frame)?, application, &frame, &a.plant)?;
            o.identify = a.identify;
            if a.order.is_some() {
                o.n4sid.order = a.order;
            }
            let m = &mut o.mismatch;
            if let Some(alpha) = a.alpha {
                m.alpha = alpha;
            }
            if let Some(k) = &a.kf {
                m.k_f = Some(parse_instant("--kf", k, &frame)?);
            }
            if a.parity_order.is_some() {
                m.order = a.parity_order;
            }
            if let Some(l) = a.ewma {
                m.ewma_lambda = l;
            }
            if let Some(r) = a.min_run {
                m.min_run = r;
            }
            if let Some(gap) = a.merge_gap {
                m.merge_gap = gap;
            }
            if let Some(f) = a.max_fill {
                o.max_fill = f;
            }
            Ok(())
        },
        |o| o.mismatch.validate(),
    )?;
    let sp = spinner(g, format!("parity-space test of {} over {} samples", application.name, frame.len));
    let report = app::analyse(&frame, &plant, application, &o).map_err(|e| e.at_path(&a.log.log))?;
    sp.finish_and_clear();
    record_diagnostic(&a.rerun, &plant, &frame, g, |sink| sink.write_mismatch(&frame, &report))?;
    if a.json {
        print_json(&mismatch_document(&a.log.log.display().to_string(), &frame, &report)?)?;
    } else if !g.quiet {
        print_report(&a.log.log.display().to_string(), &frame, &report)?;
    }
    let hit = a.fail_on == Some(MismatchFailOn::Mismatch) && !report.report.alarms.is_empty();
    Ok(u8::from(hit))
}

fn print_report(file: &str, frame: &TagFrame, r: &AppMismatch) -> Result<()> {
    let mut out = std::io::stdout().lock();
    let rep = &r.report;
    writeln!(
        out,
        "{file}: {} samples at {} from {}, application {}",
        frame.len,
        human_duration(frame.period_secs()),
        clock(frame, 0),
        r.app
    )?;
    writeln!(out, "  inputs        {}", r.inputs.join(" "))?;
    writeln!(out, "  outputs       {}", r.outputs.join(" "))?;
    match &r.model {
        ModelSource::PlantFile { name } => writeln!(out, "  model         {name} (plant file), s = {}", rep.s)?,
        ModelSource::N4sid { order, .. } => {
            writeln!(out, "  model         identified by N4SID on the reference period, order {order}, s = {}", rep.s)?
        }
    }
    writeln!(out, "  reference     {} – {}", clock(frame, rep.reference_start), clock(frame, rep.reference_end.saturating_sub(1)))?;
    for (tag, n) in &r.filled {
        writeln!(out, "  bridged       {n} invalid samples of {tag}")?;
    }
    for ix in &rep.indices {
        let name = ix.index.as_str();
        let limit = ix.limit.map_or_else(|| "-".into(), |l| format!("{l:.2}"));
        if let Some(why) = &ix.not_computable {
            writeln!(out, "  {name:<13} not computable: {why}")?;
            continue;
        }
        let alarms = if ix.alarms.is_empty() {
            "no alarm".to_string()
        } else {
            let a = &ix.alarms[0];
            format!(
                "{} alarm{}, first {} – {} ({})",
                ix.alarms.len(),
                if ix.alarms.len() == 1 { "" } else { "s" },
                clock(frame, a.start_sample),
                clock(frame, a.end_sample),
                human_duration(a.len() as f64 * frame.period_secs())
            )
        };
        writeln!(out, "  {name:<13} χ²_{}(α) = {limit}: {alarms}", ix.dof)?;
    }
    writeln!(out, "  verdict       {}", rep.verdict_reason)?;
    for e in &rep.episodes {
        writeln!(out, "    {} – {}: mismatch in {}", clock(frame, e.start_sample), clock(frame, e.end_sample), e.matrices.label())?;
    }
    Ok(())
}
