//! `forensics replay LOG [--plant P] (--rrd FILE | --rerun | --connect ADDR)`.

use anyhow::{Result, bail};
use serde::Serialize;

use super::args::{Global, ReplayArgs};
use super::output::{load, note, print_json, spinner};
use super::segment::{SegmentReport, load_plant, report};
use crate::segment::{SegmentOptions, periods};
use crate::sink::rerun::{RecordingSummary, RerunTarget, replay_to_rerun};

/// `replay --json` (schema: `schemas/replay.schema.json`).
#[derive(Debug, Serialize)]
pub struct ReplayReport {
    /// What went into the recording.
    pub recording: RecordingSummary,
    /// The operating periods logged as events.
    pub segments: SegmentReport,
}

pub fn run(a: &ReplayArgs, g: &Global) -> Result<u8> {
    let target = match (&a.rrd, a.rerun, &a.connect) {
        (Some(p), _, _) => RerunTarget::Save(p.clone()),
        (None, true, _) => RerunTarget::Spawn,
        (None, false, Some(addr)) => RerunTarget::Connect(addr.clone()),
        (None, false, None) => bail!("replay needs a destination: --rrd FILE, --rerun (spawn a viewer) or --connect ADDR"),
    };
    let (_, frame) = load(&a.log, g)?;
    let plant = load_plant(a.plant.as_deref(), &frame, g)?;
    let seg = periods(&frame, plant.as_ref(), &SegmentOptions::default()).map_err(|e| match &a.plant {
        Some(p) => e.at_path(p),
        None => e,
    })?;
    let app_id = plant
        .as_ref()
        .and_then(|p| p.file.name.clone())
        .or_else(|| a.log.log.file_stem().map(|s| s.to_string_lossy().into_owned()))
        .unwrap_or_else(|| "forensics".into());
    let sp = spinner(g, format!("logging {} tags × {} samples to Rerun", frame.tags.len(), frame.len));
    let recording = replay_to_rerun(&frame, plant.as_ref(), &seg.periods, &target, &app_id)?;
    sp.finish_and_clear();
    let segments = report(&a.log.log.display().to_string(), &frame, &seg);
    if a.json {
        print_json(&ReplayReport { recording, segments })?;
    } else if !g.quiet {
        use std::io::Write;
        write!(std::io::stdout().lock(), "{recording}")?;
        note(g, &format!("{} operating periods logged as events", segments.periods.len()));
        if let RerunTarget::Save(p) = &target {
            note(g, &format!("open it with: rerun {}", p.display()));
        }
    }
    Ok(0)
}
