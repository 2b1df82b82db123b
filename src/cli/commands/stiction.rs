//! `forensics stiction LOG --plant P [--loop L] [--span A..B] [--json]`.

use std::io::Write;

use anyhow::Result;
use serde::Serialize;

use crate::cli::args::{Global, StictionArgs};
use crate::cli::load::{load_frame, load_plant};
use crate::cli::output::{clock, print_json, report_document, spinner};
use crate::diag::stiction::{LoopSeries, MethodVerdict, SharedCycle, StictionAssessment, StictionOptions, assess, shared_cycles};
use crate::error::Error;
use crate::frame::{TagFrame, human_duration};
use crate::segment::parse_span;

/// `stiction --json` (schemas/stiction.schema.json).
#[derive(Serialize)]
struct Document {
    first_sample: usize,
    loops: Vec<Entry>,
}

#[derive(Serialize)]
struct Entry {
    #[serde(rename = "loop")]
    name: String,
    assessment: Option<StictionAssessment>,
    reason: Option<String>,
    /// The cycle of a loop reading stiction likely that this loop's lead
    /// shares (docs/stiction.md, Limits).
    shared_cycle: Option<SharedCycle>,
}

pub fn run(a: &StictionArgs, g: &Global) -> Result<u8> {
    let full = load_frame(&a.log.log, &a.log.read, Some(&a.plant), g)?;
    let plant = load_plant(Some(&a.plant), &full, g)?.expect("--plant is required");
    let names: Vec<String> = plant.loop_names();
    if let Some(name) = a.loops.iter().find(|l| !names.contains(l)) {
        return Err(Error::BadOption {
            option: "loop",
            detail: format!("no loop '{name}' in the plant file; loops: {}", names.join(", ")),
        }
        .into());
    }
    let (frame, first) = match &a.span {
        Some(s) => {
            let r = parse_span("--span", s, &full)?;
            (full.slice(r.clone()), r.start)
        }
        None => (full, 0),
    };
    let chosen: Vec<_> =
        plant.file.loops.iter().filter(|l| if a.loops.is_empty() { l.op.is_some() } else { a.loops.contains(&l.name) }).collect();
    let sp = spinner(g, format!("stiction assessment of {} loops over {} samples", chosen.len(), frame.len));
    let o = StictionOptions::default();
    let mut loops: Vec<Entry> = chosen
        .iter()
        .map(|l| match LoopSeries::from_frame(&frame, &plant, l, 0..frame.len) {
            Ok(s) => Entry { name: l.name.clone(), assessment: Some(assess(&s.input(), &o)), reason: None, shared_cycle: None },
            Err(why) => Entry { name: l.name.clone(), assessment: None, reason: Some(why), shared_cycle: None },
        })
        .collect();
    // Leads that may be another loop's cycle passed on (across the loops).
    let shared = shared_cycles(&loops.iter().map(|e| (e.name.as_str(), e.assessment.as_ref())).collect::<Vec<_>>());
    for (e, c) in loops.iter_mut().zip(shared) {
        e.shared_cycle = c;
    }
    sp.finish_and_clear();
    let doc = Document { first_sample: first, loops };
    if a.json {
        print_json(&report_document("stiction", &a.log.log.display().to_string(), &frame, &doc)?)?;
    } else if !g.quiet {
        print_text(&a.log.log.display().to_string(), &frame, &doc)?;
    }
    Ok(0)
}

fn print_text(file: &str, frame: &TagFrame, d: &Document) -> Result<()> {
    let mut out = std::io::stdout().lock();
    writeln!(out, "{file}: {} samples at {} from {}", frame.len, human_duration(frame.period_secs()), clock(frame, 0))?;
    for e in &d.loops {
        let Some(a) = &e.assessment else {
            writeln!(out, "\n{}: not assessed: {}", e.name, e.reason.as_deref().unwrap_or(""))?;
            continue;
        };
        writeln!(out, "\n{}: {} (P = {:.2}, confidence {:.2})", e.name, a.verdict.words(), a.probability, a.confidence)?;
        for r in &a.reasoning {
            writeln!(out, "  {r}")?;
        }
        if let Some(c) = &e.shared_cycle {
            writeln!(out, "  {}", c.words())?;
        }
        for m in &a.methods {
            let v = match m.verdict {
                MethodVerdict::Stiction => "stiction",
                MethodVerdict::NoStiction => "no stiction",
                MethodVerdict::Inconclusive => "inconclusive",
                MethodVerdict::NotApplicable => "not applicable",
            };
            let stat = m.statistic.map_or_else(String::new, |x| format!(" {} = {x:.3}", m.statistic_name));
            writeln!(out, "  {:<20} {v:<14}{stat}: {}", m.method.label(), m.reason)?;
        }
    }
    Ok(())
}
