//! `forensics segment LOG --plant P`.

use anyhow::Result;

use crate::cli::args::{Global, SegmentArgs};
use crate::cli::load::{load_frame, load_plant, timezone};
use crate::cli::output::{human_duration, print_json, segment_report, shown};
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
    let frame = load_frame(&a.log.log, &a.log.read, a.plant.as_deref(), g)?;
    let tz = timezone(&a.log.read.table)?;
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
    writeln!(out, "{}: {} .. {} ({} s period)", r.file, shown(&r.start, tz), shown(&r.end, tz), r.period_s)?;
    for m in &r.mpc {
        writeln!(
            out,
            "MPC {}: service factor {:.2} % ({:.2} % of known time), longest on stretch {}{}",
            m.app,
            m.service_factor_pct,
            m.service_factor_known_pct,
            human_duration(m.longest_on_s),
            m.longest_on_start.as_deref().map(|s| format!(" from {}", shown(s, tz))).unwrap_or_default()
        )?;
    }
    // A tag with many gaps gets one line for all of them.
    let summarised = |p: &crate::cli::output::PeriodOut| p.kind == "gap" && r.repeated_gaps.iter().any(|s| Some(&s.tag) == p.tag.as_ref());
    for p in r.periods.iter().filter(|p| !summarised(p)) {
        let who = match (&p.app, &p.tag) {
            (Some(a), None) => a.clone(),
            (_, Some(t)) => t.clone(),
            (None, None) => String::new(),
        };
        writeln!(out, "{:<9} {:<24} {} .. {}  ({})", p.kind, who, shown(&p.start, tz), shown(&p.end, tz), human_duration(p.duration_s))?;
    }
    for h in &r.held_tags {
        let what =
            if h.state { "a state".to_string() } else { format!("stored on change, holes usually up to {}", human_duration(h.usual_s)) };
        writeln!(
            out,
            "held      {:<24} {} grid points from the last sample ({what}; longest {}); --hold {}=none leaves its holes",
            h.tag,
            h.filled_samples,
            human_duration(h.longest_s),
            h.tag
        )?;
    }
    for s in &r.repeated_gaps {
        writeln!(
            out,
            "gaps      {:<24} {} gaps, typically {}, longest {}, {} .. {}{}",
            s.tag,
            s.count,
            human_duration(s.typical_s),
            human_duration(s.longest_s),
            shown(&s.first_start, tz),
            shown(&s.last_end, tz),
            s.suggested_hold
                .as_deref()
                .map(|h| format!("; looks stored on change: pass --hold {h} (or tags.\"{}\".hold in the plant file)", s.tag))
                .unwrap_or_default()
        )?;
    }
    Ok(0)
}
