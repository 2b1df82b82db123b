//! Command-line arguments. Defaults come from the library's option types.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

use crate::source::Format;

/// Offline forensics of process-control plants.
///
/// Point it at an archived historian log (MCAP, Parquet or CSV): it cuts the
/// log into operating periods (MPC on/off, gaps, bad data), runs the
/// diagnostics of Jiang (2008) over windows, and replays tags and results
/// into a Rerun recording you can scrub.
///
/// Exit codes: 0 ok, 1 findings above alarm thresholds (with --fail-on),
/// 2 bad input.
#[derive(Debug, Parser)]
#[command(name = "forensics", version, propagate_version = true, max_term_width = 100)]
#[command(after_help = "Examples:\n  \
    forensics info sample-logs/plant-oscillation.mcap\n  \
    forensics segment sample-logs/plant-oscillation.mcap --plant sample-logs/plant-oscillation.plant.toml\n  \
    forensics replay sample-logs/plant-oscillation.mcap --plant sample-logs/plant-oscillation.plant.toml --rrd out.rrd\n  \
    forensics convert run.parquet run.mcap")]
pub struct Cli {
    /// Options shared by every command.
    #[command(flatten)]
    pub global: Global,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Options shared by every command.
#[derive(Debug, Args)]
pub struct Global {
    /// No progress bars or notes on stderr (errors are still printed).
    #[arg(long, short, global = true)]
    pub quiet: bool,
}

/// The commands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Summarise a log: tags, samples, time span, period, gaps, invalid
    /// samples, and for MCAP the channels and encodings.
    Info(InfoArgs),
    /// Convert between MCAP, Parquet (wide or long) and CSV, value-exact.
    ///
    /// Samples are copied as they are (no alignment to a grid). The output
    /// format follows OUT's extension (.mcap, .parquet, .csv) unless --to is
    /// given; Parquet and CSV are wide unless --long.
    Convert(ConvertArgs),
    /// Cut a log into operating periods (MPC on/off, gaps, bad data,
    /// flat-lined sensors) and report each MPC's service factor (thesis §7.4).
    Segment(SegmentArgs),
    /// Replay a log into Rerun: raw tags on the plant's entity paths, both
    /// timelines (log time and sample index), operating periods as events.
    Replay(ReplayArgs),
    /// Run a closed-loop simulation scenario and write the log, its plant
    /// file and its ground truth.
    Simulate(SimulateArgs),
}

/// Which part of a log to read, and how to put it on a grid.
#[derive(Debug, Args, Clone)]
pub struct LogArgs {
    /// The log: .mcap, .parquet or .csv (format detected from content).
    pub log: PathBuf,
    /// Tags to read: exact names or globs, comma-separated or repeated
    /// (`--tags 'LC*.pv,FC1.op'`). Default: all.
    #[arg(long, value_delimiter = ',')]
    pub tags: Vec<String>,
    /// Read only samples at or after this time (RFC 3339, e.g. 2024-01-01T00:00:00Z).
    #[arg(long)]
    pub from: Option<String>,
    /// Read only samples before this time (RFC 3339).
    #[arg(long)]
    pub to: Option<String>,
    /// Grid period (1s, 500ms, 1min). Default: the median spacing of the samples.
    #[arg(long)]
    pub period: Option<String>,
    /// Forward-fill a missing grid point from the last sample at most this
    /// long ago (for historians that store on change). Default: never fill.
    #[arg(long)]
    pub hold: Option<String>,
    /// Use every intact message of a damaged MCAP file and report what was lost.
    #[arg(long)]
    pub salvage: bool,
    /// Reorder samples whose timestamps go backwards (and keep the last of
    /// exact duplicates) instead of refusing the file.
    #[arg(long)]
    pub sort: bool,
}

/// `info`.
#[derive(Debug, Args)]
pub struct InfoArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub log: LogArgs,
    /// Print one JSON document (schema: schemas/info.schema.json).
    #[arg(long)]
    pub json: bool,
}

/// `convert`.
#[derive(Debug, Args)]
pub struct ConvertArgs {
    /// Input log.
    pub input: PathBuf,
    /// Output file.
    pub output: PathBuf,
    /// Output format (default: from OUT's extension).
    #[arg(long, value_enum)]
    pub to: Option<Format>,
    /// Write Parquet/CSV in the long layout (timestamp, tag, value, quality).
    #[arg(long)]
    pub long: bool,
    /// Tags to copy (exact names or globs). Default: all.
    #[arg(long, value_delimiter = ',')]
    pub tags: Vec<String>,
    /// Copy only samples at or after this time (RFC 3339).
    #[arg(long)]
    pub from: Option<String>,
    /// Copy only samples before this time (RFC 3339).
    #[arg(long)]
    pub to_time: Option<String>,
    /// Use every intact message of a damaged MCAP input.
    #[arg(long)]
    pub salvage: bool,
    /// Reorder samples whose timestamps go backwards.
    #[arg(long)]
    pub sort: bool,
    /// Print a JSON summary of what was written.
    #[arg(long)]
    pub json: bool,
}

/// `segment`.
#[derive(Debug, Args)]
pub struct SegmentArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub log: LogArgs,
    /// Plant description (TOML) naming the MPC status tags and loops.
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// Shortest exactly-constant run of a measurement reported as flat-lined
    /// (samples or a duration such as 10min). Default: 60 samples.
    #[arg(long)]
    pub flatline: Option<String>,
    /// Shortest gap or bad-data run reported (samples or duration). Default: 1 sample.
    #[arg(long)]
    pub min_gap: Option<String>,
    /// Print one JSON document (schema: schemas/segment.schema.json).
    #[arg(long)]
    pub json: bool,
}

/// `replay`.
#[derive(Debug, Args)]
pub struct ReplayArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub log: LogArgs,
    /// Plant description (TOML): maps tags to loops and MPC apps.
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// Write the recording to this .rrd file.
    #[arg(long, conflicts_with_all = ["rerun", "connect"])]
    pub rrd: Option<PathBuf>,
    /// Stream to a Rerun viewer, spawning one if none runs (needs `rerun`
    /// on PATH: `pip install rerun-sdk==0.36.3`).
    #[arg(long, conflicts_with = "connect")]
    pub rerun: bool,
    /// Stream to a running viewer at this gRPC address
    /// (e.g. rerun+http://127.0.0.1:9876/proxy).
    #[arg(long)]
    pub connect: Option<String>,
    /// Print a JSON summary of the recording (schema: schemas/replay.schema.json).
    #[arg(long)]
    pub json: bool,
}

/// `simulate`.
#[derive(Debug, Args)]
pub struct SimulateArgs {
    /// Scenario file (TOML; see sample-logs/*.scenario.toml).
    pub scenario: PathBuf,
    /// Output log; its plant file and ground truth are written beside it
    /// (NAME.plant.toml, NAME.truth.json).
    #[arg(short, long)]
    pub output: PathBuf,
    /// Output format (default: from the extension).
    #[arg(long, value_enum)]
    pub format: Option<Format>,
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::CommandFactory;

    #[test]
    fn cli_is_consistent() {
        Cli::command().debug_assert();
    }

    #[test]
    fn replay_needs_one_target_kind() {
        let e = Cli::try_parse_from(["forensics", "replay", "x.mcap", "--rrd", "a.rrd", "--rerun"]).unwrap_err();
        assert_eq!(e.kind(), clap::error::ErrorKind::ArgumentConflict);
        let ok = Cli::try_parse_from(["forensics", "replay", "x.mcap", "--tags", "LC*.pv,FC1.op", "--rrd", "a.rrd"]).unwrap();
        match ok.command {
            Command::Replay(r) => assert_eq!(r.log.tags, ["LC*.pv", "FC1.op"]),
            _ => unreachable!(),
        }
    }
}
