//! `forensics segment LOG --plant P`.

use anyhow::Result;

use crate::cli::args::{Global, SegmentArgs};
use crate::cli::load::{load_frame, load_plant};
use crate::cli::output::{human_duration, print_json, segment_report};
use crate::frame::TagFrame;
use crate::segment::{SegmentOptions, parse_samples, periods};

/// Segment options from the CLI.
fn options(a: &SegmentArgs, frame: &TagFrame) -> Result<SegmentOptions> {
    let mut o = SegmentOptions::default();
    if let Some(f) = &a.flatline {
        o.flatline_min_samples = parse_samples("--flatline", f, frame.period_ns)?;
    }
    if let Some(f) = &a.min_gap {
        o.min_gap_samples = parse_samples("--min-gap", f, frame.period_ns)?;
    }
    Ok(o)
}

pub fn run(a: &SegmentArgs, g: &Global) -> Result<u8> {
    let frame = load_frame(&a.log.log, &a.log.read, g)?;
    let plant = load_plant(a.plant.as_deref(), &frame, g)?;
    let seg = periods(&frame, plant.as_ref(), &options(a, &frame)?).map_err(|e| match &a.plant {
        Some(p) => e.at_path(p),
        None => e,
    })?;
    let r = segment_report(&a.log.log.display().to_string(), &frame, &seg);
    if a.json {
        print_json(&r)?;
        return Ok(0);
    }
    use std::io::Write;
    let mut out = std::io::stdout().lock();
    writeln!(out, "{}: {} .. {} ({} s period)", r.file, r.start, r.end, r.period_s)?;
    for m in &r.mpc {
        writeln!(
            out,
            "MPC {}: service factor {:.2} % ({:.2} % of known time), longest on stretch {}{}",
            m.app,
            m.service_factor_pct,
            m.service_factor_known_pct,
            human_duration(m.longest_on_s),
            m.longest_on_start.as_deref().map(|s| format!(" from {s}")).unwrap_or_default()
        )?;
    }
    for p in &r.periods {
        let who = match (&p.app, &p.tag) {
            (Some(a), None) => a.clone(),
            (_, Some(t)) => t.clone(),
            (None, None) => String::new(),
        };
        writeln!(out, "{:<9} {:<24} {} .. {}  ({})", p.kind, who, p.start, p.end, human_duration(p.duration_s))?;
    }
    Ok(0)
}
