//! `forensics oscillation LOG [--plant P] [--window N --step M] [--json] [--rrd FILE]`
//! and `forensics oscillation --no-data --plant P [--oscillating L1,L2]`.

use std::io::Write;
use std::path::Path;

use anyhow::Result;

use crate::cli::args::{FailOn, Global, OscillationArgs};
use crate::cli::fleet;
use crate::cli::load::{self, load_frame, load_plant, selection};
use crate::cli::output::{analyse_plantwide, app_id, hold_flag, human_duration, note, print_json, write_json};
use crate::diag::nonlinearity::Verdict;
use crate::diag::plantwide::{self, OscillationReport, PlantwideOptions};
use crate::frame::TagFrame;
use crate::plant::Plant;
use crate::segment::gap_summary;
use crate::sink::Sink;
use crate::sink::rerun::RerunSink;

pub fn run(a: &OscillationArgs, g: &Global) -> Result<u8> {
    let opts = options(a, g)?;
    if a.no_data {
        let path = a.plant.as_deref().expect("clap requires --plant with --no-data");
        let plant = Plant::load(path)?;
        // There is no log here: an unknown name is a loop the plant file lacks.
        let names: Vec<String> = plant.file.loops.iter().map(|l| l.name.clone()).collect();
        if let Some(bad) = a.oscillating.iter().find(|o| !names.contains(o)) {
            let near = crate::frame::near_names(bad, &names);
            return Err(crate::error::Error::BadOption {
                option: "--oscillating",
                detail: format!(
                    "no loop '{bad}' in {}{}; loops: {}",
                    path.display(),
                    near.first().map(|n| format!(" (did you mean '{n}'?)")).unwrap_or_default(),
                    names.join(", ")
                ),
            }
            .into());
        }
        let report = plantwide::no_data(&plant, &a.oscillating).map_err(|e| e.at_path(path))?;
        if a.json {
            print_json(&report)?;
        } else {
            print_no_data(&report, &a.oscillating)?;
        }
        return Ok(fail_code(a.fail_on, &report));
    }
    if a.fleet.is_fleet(a.logs.len()) {
        return run_fleet(a, &opts, g);
    }
    let log = a.logs.first().expect("clap requires LOG without --no-data");
    let (frame, plant, report) = compute(log, a.plant.as_deref(), a, &opts, g)?;
    if let Some(target) = a.rerun.target() {
        let app_id = app_id(plant.as_ref(), log);
        let mut sink = RerunSink::open(&target, &app_id, &a.rerun.options(), Some(frame.start_ns))?;
        sink.write_frame(&frame, plant.as_ref())?;
        sink.focus_diagnostics();
        sink.write_oscillation(&frame, &report)?;
        let summary = sink.finish()?;
        note(g, &format!("recording: {} entities written to {}", summary.entities.len(), summary.target));
    }
    if let Some(dir) = &a.out {
        write_dir(dir, &frame, &report, g)?;
    }
    if a.json {
        print_json(&report)?;
    } else if !g.quiet {
        print_report(&mut std::io::stdout().lock(), &log.display().to_string(), &frame, &report)?;
    }
    Ok(fail_code(a.fail_on, &report))
}

fn compute(
    log: &Path,
    plant_path: Option<&Path>,
    a: &OscillationArgs,
    opts: &PlantwideOptions,
    g: &Global,
) -> Result<(TagFrame, Option<Plant>, OscillationReport)> {
    let frame = load_frame(log, &a.read, plant_path, g)?;
    let plant = load_plant(plant_path, &frame, g)?;
    let sel = selection(&frame, plant.as_ref(), a.window.as_deref(), a.step.as_deref())?;
    // A tag stored on change is better held than bridged: say which hold.
    for &j in &sel.columns {
        if let Some(s) = gap_summary(&frame, j)
            && let Some(h) = s.hold_samples
        {
            note(
                g,
                &format!(
                    "note: {}: tag '{}' looks stored on change ({} short gaps, typically {}): pass --hold {} rather than a larger --max-fill",
                    log.display(),
                    s.tag,
                    s.count,
                    human_duration(s.typical_samples as f64 * frame.period_secs()),
                    hold_flag(&s.tag, h, frame.period_ns)
                ),
            );
        }
    }
    let report = analyse_plantwide(&frame, plant.as_ref(), &sel, opts, g).map_err(|e| e.at_path(log))?;
    Ok((frame, plant, report))
}

/// `-o DIR`: oscillation.json (the --json document) and findings.parquet.
fn write_dir(dir: &Path, frame: &TagFrame, report: &OscillationReport, g: &Global) -> Result<()> {
    let path = write_json(dir, "oscillation.json", report)?;
    let mut findings = crate::sink::findings::FindingsSink::default();
    findings.write_oscillation(frame, report)?;
    let rows = findings.write(&dir.join("findings.parquet"))?;
    note(g, &format!("wrote {} and findings.parquet with {rows} rows", path.display()));
    Ok(())
}

/// Several logs or a manifest: one analysis per log (docs/fleet.md).
fn run_fleet(a: &OscillationArgs, opts: &PlantwideOptions, g: &Global) -> Result<u8> {
    fleet::refuse_recording(&a.rerun, "replay each log (forensics replay LOG --rrd FILE)")?;
    let f = fleet::Fleet {
        command: "oscillation",
        args: &a.fleet,
        logs: &a.logs,
        plant: a.plant.as_deref(),
        out: a.out.as_deref(),
        json: a.json,
    };
    fleet::run(&f, g, |e, q| {
        let (frame, plant, report) = compute(&e.log, e.plant.as_deref(), a, opts, q)?;
        let plant_name = e.plant_name(plant.as_ref());
        if let Some(out) = &a.out {
            write_dir(&e.dir(out, plant_name.as_deref()), &frame, &report, q)?;
        }
        let mut summary = Vec::new();
        print_report(&mut summary, &e.log.display().to_string(), &frame, &report)?;
        Ok(fleet::Done {
            code: fail_code(a.fail_on, &report),
            plant_name,
            report: serde_json::value::to_raw_value(&report)?,
            findings: Some(crate::sink::findings::oscillation_table(&frame, &report)?),
            summary,
        })
    })
}

/// The analysis options: the TOML file, then the flags on top.
fn options(a: &OscillationArgs, g: &Global) -> Result<PlantwideOptions> {
    load::options(
        a.options.as_deref(),
        "docs/oscillation.md",
        g,
        |o: &mut PlantwideOptions| {
            if let Some(alpha) = a.alpha {
                o.oscillation.categorise.alpha = alpha;
            }
            if let Some(f) = a.form {
                o.oscillation.envelope.form = f.into();
            }
            if let Some(c) = a.convention {
                o.oscillation.envelope.convention = c.into();
            }
            if let Some(m) = a.max_fill {
                o.max_fill = m;
            }
            Ok(())
        },
        PlantwideOptions::validate,
    )
}

fn fail_code(fail_on: Option<FailOn>, r: &OscillationReport) -> u8 {
    let hit = match fail_on {
        None => false,
        Some(FailOn::Oscillation) => r.windows.iter().any(|w| !w.peaks.is_empty()),
        Some(FailOn::Nonlinear) => r.loops.iter().any(|l| matches!(l.verdict(), Verdict::Stiction | Verdict::Nonlinear)),
        Some(FailOn::Stiction) => r.loops.iter().any(|l| l.verdict() == Verdict::Stiction),
        Some(FailOn::RootCause) => r.diagnosis.iter().any(|d| d.root_cause.is_some()),
    };
    u8::from(hit)
}

fn verdict_name(v: Verdict) -> &'static str {
    match v {
        Verdict::Stiction => "stiction",
        Verdict::Nonlinear => "nonlinear",
        Verdict::Linear => "linear",
        Verdict::NotComputable => "not computable",
    }
}

fn opt(v: Option<f64>, digits: usize) -> String {
    v.map_or_else(|| "-".into(), |x| format!("{x:.digits$}"))
}

fn print_report(out: &mut impl Write, file: &str, frame: &TagFrame, r: &OscillationReport) -> Result<()> {
    let samples = r.windows.first().map_or(0, |w| w.samples);
    writeln!(
        out,
        "{file}: {} window{} of {} samples at {}, {} tags, χ² limit {:.2}",
        r.windows.len(),
        if r.windows.len() == 1 { "" } else { "s" },
        samples,
        human_duration(frame.period_secs()),
        r.tags.len(),
        r.threshold
    )?;
    writeln!(out, "  windows: {}", r.windowing.reason)?;
    let excluded: Vec<String> = r.windows.iter().flat_map(|w| w.excluded.iter().map(|e| format!("{} ({})", e.tag, e.reason))).collect();
    if !excluded.is_empty() {
        writeln!(out, "  left out: {}", dedup(excluded).join("; "))?;
    }
    let filled: Vec<String> = r.windows.iter().flat_map(|w| w.filled.iter().map(|f| f.tag.clone())).collect();
    if !filled.is_empty() {
        writeln!(out, "  invalid samples bridged in: {}", dedup(filled).join(", "))?;
    }
    for w in r.windows.iter().filter(|w| w.not_computable.is_some()) {
        writeln!(out, "  window {} ({}): not computable: {}", w.label, w.start, w.not_computable.as_deref().unwrap_or_default())?;
    }
    if r.diagnosis.is_empty() {
        writeln!(out, "\nNo oscillation found.")?;
    } else {
        writeln!(out, "\nSummary")?;
        for d in r.diagnosis.iter().filter(|d| !d.is_harmonic()) {
            writeln!(out, "  {}. {}", d.rank, d.headline())?;
        }
    }
    for d in &r.diagnosis {
        if let (Some(of), Some(n)) = (d.harmonic_of, d.harmonic) {
            writeln!(
                out,
                "\nOscillation {}: period {}, the {n}× harmonic of oscillation {of} (same loops, same root cause)",
                d.rank,
                human_duration(d.period_s)
            )?;
            continue;
        }
        writeln!(
            out,
            "\nOscillation {}: period {} ({:.1} samples), {} tags, {} loops",
            d.rank,
            human_duration(d.period_s),
            d.period_samples,
            d.oscillating_tags.len(),
            d.oscillating_loops.len()
        )?;
        if r.windows.len() > 1 {
            writeln!(out, "  seen         {} of {} windows, {} .. {}", d.windows, r.windows.len(), d.first_seen, d.last_seen)?;
        }
        writeln!(out, "  tags         {}", d.oscillating_tags.join(" "))?;
        let oci: Vec<String> = d.oci_ranking.iter().filter(|o| o.candidate).map(|o| format!("{} {:.2}", o.tag, o.oci)).collect();
        if !oci.is_empty() {
            writeln!(out, "  OCI above 1  {}", oci.join(", "))?;
        }
        if !d.digraph_candidates.is_empty() {
            writeln!(out, "  digraph      {} can reach every oscillating loop", d.digraph_candidates.join(", "))?;
        }
        for (i, l) in d.ranking.iter().enumerate() {
            writeln!(
                out,
                "  {:<12} {:<8} {:<14} {:<10} max OCI {:>5}{}",
                if i == 0 { "ranking" } else { "" },
                l.name,
                verdict_name(l.verdict),
                if l.digraph_candidate { "candidate" } else { "" },
                opt(l.max_oci, 2),
                match (l.verdict, l.apparent_stiction_pct) {
                    (Verdict::Stiction, Some(s)) => format!("  apparent stiction {s:.1} %"),
                    _ => String::new(),
                }
            )?;
        }
        writeln!(out, "  confidence   {} (the oscillation)", d.confidence.name())?;
        match (&d.root_cause, d.root_cause_confidence) {
            (Some(rc), Some(c)) => writeln!(out, "  root cause   {rc} (confidence {})", c.name())?,
            (Some(rc), None) => writeln!(out, "  root cause   {rc}")?,
            (None, _) => writeln!(out, "  root cause   not determined")?,
        }
        for c in &d.caveats {
            writeln!(out, "  caveat       {c}")?;
        }
        writeln!(out, "  reasoning")?;
        for s in &d.reasoning {
            writeln!(out, "    - {s}")?;
        }
    }
    if !r.loops.is_empty() {
        writeln!(out, "\nLoops (bicoherence on sp − pv, pv–op ellipse, §3.2.1; valve: the stiction assessment, docs/stiction.md)")?;
        writeln!(out, "  {:<8} {:<14} {:>8} {:>8} {:>10}  valve", "loop", "verdict", "NGI", "NLI", "stiction %")?;
        for l in &r.loops {
            let valve = l.stiction.as_ref().map_or_else(
                || "-".to_string(),
                |a| {
                    let alone = if a.only_method.is_some() { ", one method" } else { "" };
                    format!("{} (P {:.2}{alone})", a.verdict.words(), a.probability)
                },
            );
            writeln!(
                out,
                "  {:<8} {:<14} {:>8} {:>8} {:>10}  {valve}",
                l.name,
                verdict_name(l.verdict()),
                opt(l.result.ngi, 4),
                opt(l.result.nli, 4),
                if l.verdict() == Verdict::Stiction { opt(l.result.apparent_stiction_pct, 1) } else { "-".into() }
            )?;
        }
    }
    Ok(())
}

fn dedup(mut v: Vec<String>) -> Vec<String> {
    let mut seen = std::collections::BTreeSet::new();
    v.retain(|x| seen.insert(x.clone()));
    v
}

fn print_no_data(r: &OscillationReport, oscillating: &[String]) -> Result<()> {
    let mut out = std::io::stdout().lock();
    let Some(reach) = &r.reachability else { return Ok(()) };
    writeln!(out, "Reachability of the control-loop digraph (Eq. 3.4; row reaches column)")?;
    let w = reach.nodes.iter().map(String::len).max().unwrap_or(4).max(4);
    write!(out, "  {:w$}", "")?;
    for n in &reach.nodes {
        write!(out, " {n:>w$}")?;
    }
    writeln!(out)?;
    for (n, row) in reach.nodes.iter().zip(&reach.matrix) {
        write!(out, "  {n:<w$}")?;
        for v in row {
            write!(out, " {v:>w$}")?;
        }
        writeln!(out)?;
    }
    let seen = if oscillating.is_empty() { "every loop".to_string() } else { oscillating.join(", ") };
    if r.root_cause_candidates.is_empty() {
        writeln!(out, "\nNo single loop can reach {seen}: the oscillation has several sources or enters from outside.")?;
    } else {
        writeln!(out, "\nLoops that can reach {seen}: {}", r.root_cause_candidates.join(", "))?;
    }
    Ok(())
}
