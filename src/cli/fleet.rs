//! Fleet runs of `audit`, `oscillation` and `validate`: the glue between
//! the command (one job per log) and [`crate::fleet`] (the list of logs,
//! the memory budget, the scheduler): progress, the hive-partitioned
//! findings under `DIR/findings/` ([`crate::sink::findings::write_hive`]),
//! the errors, summaries and JSON document in manifest order, and the exit
//! code. docs/fleet.md describes the whole.

use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::Result;
use serde::Serialize;
use serde_json::value::RawValue;

use super::args::{FleetArgs, Global, RerunArgs};
use super::output::{note, print_json, show_progress};
use crate::error::Error;
pub use crate::fleet::Entry;
use crate::fleet::{estimate_bytes, human_bytes, schedule};

/// What one job produced.
pub struct Done {
    /// 0, or 1 when `--fail-on` was hit.
    pub code: u8,
    /// The plant name used in the partitions.
    pub plant_name: Option<String>,
    /// The single-log `--json` document.
    pub report: Box<RawValue>,
    /// The findings in the long layout of `sink::findings` (with `app`).
    pub findings: Option<polars::prelude::DataFrame>,
    /// The single-log text summary.
    pub summary: Vec<u8>,
}

/// One entry of the fleet document (`schemas/fleet.schema.json`).
#[derive(Serialize)]
struct LogEntry<'a> {
    log: &'a str,
    plant: Option<String>,
    plant_name: Option<&'a str>,
    app: Option<&'a str>,
    estimated_bytes: u64,
    exit_code: u8,
    error: Option<String>,
    output_dir: Option<String>,
    findings_rows: Option<usize>,
    findings_files: Vec<String>,
    report: Option<&'a RawValue>,
}

#[derive(Serialize)]
struct FleetDoc<'a> {
    command: &'a str,
    fleet: bool,
    exit_code: u8,
    summary: Summary,
    logs: Vec<LogEntry<'a>>,
}

#[derive(Serialize, Clone, Copy)]
struct Summary {
    logs: usize,
    ok: usize,
    fail_on: usize,
    failed: usize,
    findings_rows: usize,
}

/// What the command gives the fleet driver.
pub struct Fleet<'a> {
    /// `audit`, `oscillation`, `validate`.
    pub command: &'static str,
    /// The fleet options.
    pub args: &'a FleetArgs,
    /// The LOG arguments.
    pub logs: &'a [PathBuf],
    /// `--plant`.
    pub plant: Option<&'a Path>,
    /// `-o DIR`.
    pub out: Option<&'a Path>,
    /// `--json`.
    pub json: bool,
}

/// A fleet writes no single recording: `--rrd/--rerun/--connect` is refused
/// with `hint` (what to run instead).
pub fn refuse_recording(rerun: &RerunArgs, hint: &str) -> Result<(), Error> {
    match rerun.target() {
        Some(_) => Err(Error::BadOption {
            option: "--rrd/--rerun/--connect",
            detail: format!("one recording cannot hold several logs; hint: {hint}"),
        }),
        None => Ok(()),
    }
}

/// The entry's plant file, which `command` needs.
pub fn plant_path(e: &Entry) -> Result<&Path, Error> {
    e.plant.as_deref().ok_or_else(|| Error::BadOption {
        option: "--plant",
        detail: format!("{}: no plant file; hint: give the manifest entry a plant, or pass --plant", e.shown),
    })
}

struct Outcome {
    done: Result<Done, String>,
    rows: Option<usize>,
    files: Vec<PathBuf>,
}

/// Run a fleet: every entry through `job` (given the entry and a quiet
/// [`Global`]), the findings into the hive tree, then print everything in
/// order; returns the exit code.
pub fn run(f: &Fleet<'_>, g: &Global, job: impl Fn(&Entry, &Global) -> Result<Done> + Sync) -> Result<u8> {
    let list = crate::fleet::entries(f.args.manifest.as_deref(), f.logs, f.plant, f.args.entry.as_deref())?;
    let budget = crate::fleet::budget(f.args.memory_budget.as_deref())?;
    let jobs = f.args.jobs.map_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()), |j| j as usize);
    let estimates: Vec<u64> = list.iter().map(|e| estimate_bytes(&e.log)).collect();
    note(
        g,
        &format!(
            "{}: {} log{}, up to {jobs} at once within {} (estimated {} in all)",
            f.command,
            list.len(),
            if list.len() == 1 { "" } else { "s" },
            human_bytes(budget),
            human_bytes(estimates.iter().sum())
        ),
    );
    for (e, &b) in list.iter().zip(&estimates) {
        if b > budget {
            note(g, &format!("warning: {}: estimated {} is over the memory budget; it runs alone", e.shown, human_bytes(b)));
        }
    }
    let pb = if show_progress(g) {
        let pb = indicatif::ProgressBar::new(list.len() as u64);
        pb.set_style(indicatif::ProgressStyle::with_template("{msg} {bar:30} {pos}/{len} logs [{elapsed}<{eta}]").expect("valid template"));
        pb.set_message(f.command);
        pb
    } else {
        indicatif::ProgressBar::hidden()
    };
    let quiet = Global { quiet: true, ..g.clone() };
    let (outcomes, peak) = schedule(&estimates, jobs, budget, |i| {
        let e = &list[i];
        let done = job(e, &quiet).map_err(|err| error_line(e, &super::keys::name_flag_in(err, g)));
        let mut out = Outcome { done, rows: None, files: Vec::new() };
        if let (Ok(d), Some(dir)) = (&out.done, f.out)
            && let Some(df) = &d.findings
        {
            let part = crate::sink::findings::HivePart {
                command: f.command,
                log: &e.shown,
                plant: d.plant_name.as_deref(),
                default_app: e.app.as_deref(),
                file_stem: &format!("part-{}-{}-{}", f.command, e.stem, e.id),
            };
            match crate::sink::findings::write_hive(&dir.join("findings"), df, &part) {
                Ok(files) => {
                    out.rows = Some(df.height());
                    out.files = files;
                }
                Err(err) => out.done = Err(error_line(e, &anyhow::Error::from(err))),
            }
        }
        pb.inc(1);
        out
    });
    pb.finish_and_clear();
    let code_of = |o: &Outcome| match &o.done {
        Ok(d) => d.code,
        Err(_) => 2,
    };
    let exit = crate::fleet::exit_code(outcomes.iter().map(code_of));
    // Errors first, in order, one line each.
    for o in &outcomes {
        if let Err(line) = &o.done {
            eprintln!("error: {line}");
        }
    }
    let summary = Summary {
        logs: outcomes.len(),
        ok: outcomes.iter().filter(|o| code_of(o) == 0).count(),
        fail_on: outcomes.iter().filter(|o| code_of(o) == 1).count(),
        failed: outcomes.iter().filter(|o| code_of(o) == 2).count(),
        findings_rows: outcomes.iter().filter_map(|o| o.rows).sum(),
    };
    let rel = |p: &Path| f.out.and_then(|d| p.strip_prefix(d).ok()).unwrap_or(p).display().to_string();
    if f.json {
        let logs = list
            .iter()
            .zip(&outcomes)
            .zip(&estimates)
            .map(|((e, o), &est)| {
                let d = o.done.as_ref().ok();
                let pn = d.and_then(|d| d.plant_name.as_deref()).or(e.plant_name.as_deref());
                LogEntry {
                    log: &e.shown,
                    plant: e.plant.as_ref().map(|p| p.display().to_string()),
                    plant_name: pn,
                    app: e.app.as_deref(),
                    estimated_bytes: est,
                    exit_code: code_of(o),
                    error: o.done.as_ref().err().cloned(),
                    output_dir: d.and(f.out).map(|dir| rel(&e.dir(dir, pn))),
                    findings_rows: o.rows,
                    findings_files: o.files.iter().map(|p| rel(p)).collect(),
                    report: d.map(|d| d.report.as_ref()),
                }
            })
            .collect();
        let doc = FleetDoc { command: f.command, fleet: true, exit_code: exit, summary, logs };
        print_json(&doc)?;
    } else if !g.quiet {
        let mut out = std::io::stdout().lock();
        let mut first = true;
        for o in &outcomes {
            if let Ok(d) = &o.done {
                if !first {
                    writeln!(out)?;
                }
                first = false;
                out.write_all(&d.summary)?;
            }
        }
        out.flush()?;
    }
    if let Some(dir) = f.out {
        let files: usize = outcomes.iter().map(|o| o.files.len()).sum();
        if files > 0 {
            note(
                g,
                &format!("findings: {} rows in {files} partition file(s) under {}", summary.findings_rows, dir.join("findings").display()),
            );
        }
    }
    note(
        g,
        &format!(
            "{}: {} of {} log(s) ok, {} with --fail-on findings, {} failed (at most {peak} at once)",
            f.command, summary.ok, summary.logs, summary.fail_on, summary.failed
        ),
    );
    Ok(exit)
}

/// One line naming the log (unless the message already does).
fn error_line(e: &Entry, err: &anyhow::Error) -> String {
    let msg = super::one_line(&format!("{err:#}"));
    if msg.contains(&e.shown) || msg.contains(&e.log.display().to_string()) { msg } else { format!("{}: {msg}", e.shown) }
}
