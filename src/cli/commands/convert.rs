//! `forensics convert IN OUT`.

use anyhow::{Result, anyhow};
use serde::Serialize;

use clap::ValueEnum;

use crate::cli::args::{ConvertArgs, FormatArg, Global};
use crate::cli::load::parse_time;
use crate::cli::output::{note, print_json, spinner};
use crate::error::{Error, ResultExt};
use crate::frame::Quality;
use crate::source::mcap::{Encoding, WriteOptions};
use crate::source::{self, Format, ReadOptions};

#[derive(Serialize)]
struct ConvertReport {
    input: String,
    output: String,
    format: Format,
    /// MCAP message encoding (MCAP output only).
    #[serde(skip_serializing_if = "Option::is_none")]
    encoding: Option<Encoding>,
    /// Most samples per TagBlock message (`--encoding block` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    block_samples: Option<usize>,
    tags: usize,
    samples: usize,
    /// Samples of non-good quality that the wide layout wrote as null.
    nulled_by_wide_layout: usize,
}

pub fn run(a: &ConvertArgs, g: &Global) -> Result<u8> {
    let mut opts = ReadOptions::default();
    opts.tags = a.tags.clone();
    opts.from_ns = parse_time("--from", &a.from)?;
    opts.to_ns = parse_time("--to", &a.to).map_err(|e| match &a.to {
        // `--to` named the output format before it was the time bound as in
        // every other command: say so rather than "not a time".
        Some(t) if FormatArg::from_str(t, true).is_ok() => Error::BadOption {
            option: "--to",
            detail: format!("'{t}' is a format, not a time: --to is the end of the time range; write --format {t}"),
        },
        _ => e,
    })?;
    let format = match a.format {
        Some(f) => f.into(),
        None => Format::from_extension(&a.output, a.long).ok_or_else(|| {
            anyhow!(
                "{}: cannot tell the output format from the extension; use .mcap, .parquet or .csv, or pass --format",
                a.output.display()
            )
        })?,
    };
    let encoding = Encoding::from(a.encoding);
    let mut mcap_opts = WriteOptions::default();
    mcap_opts.encoding = encoding;
    if let Some(n) = a.block {
        if encoding != Encoding::Block {
            return Err(anyhow!("--block {n}: only with --encoding block"));
        }
        mcap_opts.block_samples = n as usize;
    }
    if format != Format::Mcap && encoding != Encoding::Sample {
        return Err(anyhow!("{}: --encoding block is only for MCAP output; use a .mcap name or --format mcap", a.output.display()));
    }
    opts.salvage = a.salvage;
    opts.sort = a.sort;
    crate::cli::load::table_options(&mut opts, &a.table)?;
    let sp = spinner(g, format!("reading {}", a.input.display()));
    let log = source::read(&a.input, &opts)?;
    if let Some(s) = &log.source.salvage {
        note(g, &format!("warning: {}: salvaged: {s}", a.input.display()));
    }
    for n in &log.source.notes {
        note(g, &format!("warning: {}: {n}", a.input.display()));
    }
    let nulled = if matches!(format, Format::ParquetWide | Format::CsvWide) {
        log.series.iter().map(|s| (0..s.len()).filter(|&i| s.value[i].is_finite() && s.quality[i] != Quality::Good).count()).sum()
    } else {
        0
    };
    if nulled > 0 {
        note(
            g,
            &format!("warning: the wide layout has no quality column: {nulled} non-good samples written as null; pass --long to keep them"),
        );
    }
    sp.set_message(format!("writing {}", a.output.display()));
    if format == Format::Mcap {
        source::mcap::write(&a.output, &log, &mcap_opts).at_path(&a.output)?;
    } else {
        source::write(&a.output, &log, format)?;
    }
    sp.finish_and_clear();
    let report = ConvertReport {
        input: a.input.display().to_string(),
        output: a.output.display().to_string(),
        format,
        encoding: (format == Format::Mcap).then_some(encoding),
        block_samples: (format == Format::Mcap && encoding == Encoding::Block).then_some(mcap_opts.block_samples),
        tags: log.series.len(),
        samples: log.series.iter().map(|s| s.len()).sum(),
        nulled_by_wide_layout: nulled,
    };
    if a.json {
        print_json(&report)?;
    } else {
        note(g, &format!("wrote {} ({} tags, {} samples)", report.output, report.tags, report.samples));
    }
    Ok(0)
}
