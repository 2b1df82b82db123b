//! `forensics simulate SCENARIO -o OUT`.

use anyhow::{Result, anyhow};

use crate::cli::args::{Global, SimulateArgs};
use crate::cli::output::{note, spinner};
use crate::error::ResultExt;
use crate::plant::Plant;
use crate::sim::{Scenario, run as simulate};
use crate::source::{self, Format};

pub fn run(a: &SimulateArgs, g: &Global) -> Result<u8> {
    let format = match a.format {
        Some(f) => f.into(),
        None => Format::from_extension(&a.output, false).ok_or_else(|| {
            anyhow!(
                "{}: cannot tell the output format from the extension; use .mcap, .parquet or .csv, or pass --format",
                a.output.display()
            )
        })?,
    };
    let scenario = Scenario::load(&a.scenario)?;
    let sp = spinner(g, format!("simulating {}", a.scenario.display()));
    let out = simulate(&scenario).map_err(|e| e.at_path(&a.scenario))?;
    sp.set_message(format!("writing {}", a.output.display()));
    source::write(&a.output, &out.log, format)?;
    // `run.v2.mcap` → `run.v2.plant.toml` (with_extension would eat `.v2`).
    let stem = a.output.with_extension("").into_os_string();
    let beside = |suffix: &str| {
        let mut p = stem.clone();
        p.push(suffix);
        std::path::PathBuf::from(p)
    };
    let plant_path = beside(".plant.toml");
    let plant = Plant::from_file(out.plant.clone()).map_err(|e| e.at_path(&plant_path))?;
    std::fs::write(&plant_path, plant.to_toml()).at_path(&plant_path)?;
    let truth_path = beside(".truth.json");
    std::fs::write(&truth_path, serde_json::to_string_pretty(&out.truth)? + "\n").at_path(&truth_path)?;
    sp.finish_and_clear();
    let samples: usize = out.log.series.iter().map(|s| s.len()).sum();
    note(
        g,
        &format!(
            "wrote {} ({} tags, {} samples), {}, {}",
            a.output.display(),
            out.log.series.len(),
            samples,
            plant_path.display(),
            truth_path.display()
        ),
    );
    Ok(0)
}
