//! Command-line arguments. Defaults come from the library's option types.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// A clap value enum mirroring a library enum variant for variant, so that
/// the library needs no clap: the variants' docs are the values' help.
macro_rules! value_enum {
    ($(#[$m:meta])* $name:ident => $lib:ty { $($(#[$vm:meta])* $v:ident),+ $(,)? }) => {
        $(#[$m])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
        pub enum $name {
            $($(#[$vm])* $v),+
        }

        impl From<$name> for $lib {
            fn from(v: $name) -> Self {
                match v {
                    $($name::$v => <$lib>::$v),+
                }
            }
        }
    };
}

value_enum! {
    /// `--format` of `convert` and `simulate`.
    FormatArg => crate::source::Format {
        /// MCAP, one JSON channel per tag (forensics.TagSample).
        Mcap,
        /// Parquet, one timestamp column and one column per tag.
        ParquetWide,
        /// Parquet, columns timestamp, tag, value, quality.
        ParquetLong,
        /// CSV, wide layout.
        CsvWide,
        /// CSV, long layout.
        CsvLong,
    }
}

value_enum! {
    /// `convert --encoding`.
    EncodingArg => crate::source::mcap::Encoding {
        /// One forensics.TagSample JSON message per sample.
        Sample,
        /// forensics.TagBlock protobuf messages of up to --block samples.
        Block,
    }
}

value_enum! {
    /// `oscillation --form`.
    FormArg => crate::diag::oscillation::Form {
        /// Eq. 2.11, normalised tags.
        Diagonal,
        /// Eq. 2.9, the full covariance.
        Full,
    }
}

value_enum! {
    /// `oscillation --convention`.
    ConventionArg => crate::diag::oscillation::Convention {
        /// The thesis.
        Thesis,
        /// R astsa's specenv.
        Astsa,
    }
}

value_enum! {
    /// `audit --calendar`.
    CalendarArg => crate::segment::Calendar {
        /// UTC days.
        Day,
        /// ISO weeks (Monday 00:00 UTC).
        Week,
    }
}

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
    forensics oscillation sample-logs/plant-oscillation.mcap --plant sample-logs/plant-oscillation.plant.toml\n  \
    forensics oscillation --no-data --plant sample-logs/plant-oscillation.plant.toml --oscillating LC1,LC2,TC1\n  \
    forensics validate all sample-logs/loop-validation.mcap --plant sample-logs/loop-validation.plant.toml\n  \
    forensics mismatch sample-logs/parity-demo.mcap --plant sample-logs/parity-demo.plant.toml --reference 0..500\n  \
    forensics audit sample-logs/mpc-unit.parquet --plant sample-logs/mpc-unit.plant.toml -o audit\n  \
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
#[derive(Debug, Args, Clone, Default)]
pub struct Global {
    /// No progress bars or notes on stderr (errors are still printed).
    #[arg(long, short, global = true)]
    pub quiet: bool,
    /// The flags typed on the command line (`cli::main` fills it from
    /// clap's matches), so that an error names the flag the user typed.
    #[arg(skip)]
    pub typed: Vec<String>,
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
    /// format follows OUT's extension (.mcap, .parquet, .csv) unless --format
    /// is given; Parquet and CSV are wide unless --long.
    Convert(ConvertArgs),
    /// Cut a log into operating periods (MPC on/off, gaps, bad data,
    /// flat-lined sensors) and report each MPC's service factor (thesis §7.4).
    Segment(SegmentArgs),
    /// Replay a log into Rerun: raw tags on the plant's entity paths, both
    /// timelines (log time and sample index), operating periods as events,
    /// and the diagnostics (oscillation analysis) beside them.
    Replay(ReplayArgs),
    /// Detect plant-wide oscillations and diagnose their root cause (thesis
    /// ch. 2–3): spectral envelope peaks, the χ² sets of oscillating tags,
    /// OCI ranking, spectral PCA, bicoherence and pv–op stiction test per
    /// loop, and the control-loop digraph.
    ///
    /// Prints the diagnosis in words; --json for the full findings, --rrd
    /// for a Rerun recording of them, -o DIR for oscillation.json and
    /// findings.parquet. Several logs or --manifest: one job per log
    /// (docs/fleet.md).
    #[command(after_help = "Examples:\n  \
        forensics oscillation sample-logs/plant-oscillation.mcap --plant sample-logs/plant-oscillation.plant.toml\n  \
        forensics oscillation run.mcap --plant plant.toml --window 2h --step 1h --json\n  \
        forensics oscillation --no-data --plant plant.toml --oscillating LC2,TC1\n  \
        forensics oscillation --manifest fleet.csv --jobs 2 -o fleet   (findings under fleet/findings/plant=/app=/week=/)")]
    Oscillation(OscillationArgs),
    /// Validate loop models against the data, closed loop (thesis ch. 5–6):
    /// two-model divergence with CUSUM (divergence), robust-stability
    /// propositions 6.4.1–6.4.3 (robust), the FM modelling-error index and
    /// RMQI (fm), or all three.
    ///
    /// Each loop needs its tags (pv, sp, op), its model and controller in
    /// the plant file. The reference period (--reference, default the first
    /// quarter of the log) is the stretch the model is trusted on: M̂0 is
    /// fitted there, Φ_d estimated there, the FM benchmark taken there.
    #[command(after_help = "Examples:\n  \
        forensics validate all sample-logs/loop-validation.mcap --plant sample-logs/loop-validation.plant.toml\n  \
        forensics validate divergence sample-logs/loop-validation.mcap --plant sample-logs/loop-validation.plant.toml --loop TC1 --reference 0..1h\n  \
        forensics validate robust run.mcap --plant p.toml --window 1024 --gamma 0.5 --json\n  \
        forensics validate all --manifest fleet.toml -o fleet --json > fleet.json   (one job per log; docs/fleet.md)")]
    Validate(ValidateArgs),
    /// Detect and isolate model-plant mismatch of an MPC application in the
    /// parity space (thesis ch. 4): η_ABC (mismatch in A, B or C), η_AC
    /// (A or C, with B's effect projected out) and η_C, against χ² limits,
    /// and the isolation logic of Table 4.1 over time.
    ///
    /// Inputs are the application's MV set points then its FF tags, outputs
    /// its CVs. The model is the application's `state_space` model in the
    /// plant file, or with --identify one identified by N4SID on the
    /// reference period (default: the application's `reference` in the plant
    /// file, else the first quarter of the log), which is also where the
    /// residual covariance is estimated.
    #[command(after_help = "Examples:\n  \
        forensics mismatch run.mcap --plant plant.toml --app UNIT\n  \
        forensics mismatch sample-logs/mpc-unit.parquet --plant sample-logs/mpc-unit.plant.toml --identify --reference 0..12h --json")]
    Mismatch(MismatchArgs),
    /// The MPC health audit (thesis ch. 7): service factor, limit activation
    /// of MVs and CVs, CV violations, variance with MPC on vs off, model
    /// quality (simulation and k-step prediction fits, model index) per
    /// calendar window, cause and effect of violations, the PID layer and
    /// its valves, re-identification from routine data, and the plant-wide
    /// oscillations with their root causes (as `oscillation` finds them).
    ///
    /// With -o DIR it writes DIR/report.html (self-contained, with plots),
    /// DIR/report.md, DIR/findings.parquet (one row per metric per
    /// CV/MV/loop/window), DIR/audit.json and DIR/audit.rrd. Without it, it
    /// prints the summary (or the JSON document with --json).
    #[command(after_help = "Examples:\n  \
        forensics audit sample-logs/mpc-unit.parquet --plant sample-logs/mpc-unit.plant.toml -o audit\n  \
        forensics audit q3.mcap --plant khu.toml --calendar week --step-test 2024-05-01T00:00:00Z..2024-05-10T00:00:00Z -o khu-q3\n  \
        forensics audit q3.parquet --plant nhu.toml --json --fail-on alarm > audit.json\n  \
        forensics audit logs/khu-*.parquet --plant khu.toml -o fleet      (one job per log, in parallel)\n  \
        forensics audit --manifest fleet.toml --jobs 4 --memory-budget 8GiB -o fleet\n  \
        forensics audit --manifest fleet.toml --entry $SLURM_ARRAY_TASK_ID -o /shared/fleet\n\n\
        A fleet (--manifest, or several logs) writes DIR/<plant>/<log>/ per log and the findings as\n\
        DIR/findings/plant=<p>/app=<a>/week=<YYYY-Www or all>/*.parquet for polars, DuckDB or Spark; a bad\n\
        log fails alone (exit 2 at the end). See docs/fleet.md.")]
    Audit(AuditArgs),
    /// Valve stiction of single loops, by several methods (bicoherence with
    /// null critical values for the record, a Hammerstein fit with S and J,
    /// stuck segments, Horch's cross-correlation and its integrating
    /// variant, curve fitting) and one combined verdict: likely, possible,
    /// unlikely or cannot tell, with the reasoning (docs/stiction.md).
    ///
    /// Only auto-mode, unsaturated stretches are used (the mode tag and the
    /// op tag's range from the plant file; without a range, op's unit, else
    /// the data: a fraction of travel, 0–100 %, or op's own units). Tags a
    /// historian stores on change are held across their holes (see --hold),
    /// and said so. `kind` and `integrating` of a
    /// loop come from the plant file, else from its name and the data. A
    /// loop whose stiction lead oscillates at the period of another loop
    /// reading "likely" is told it may be that loop's cycle passed on
    /// (`forensics oscillation` traces the source).
    #[command(after_help = "Examples:\n  \
        forensics stiction sample-logs/plant-oscillation.mcap --plant sample-logs/plant-oscillation.plant.toml\n  \
        forensics stiction sample-logs/mpc-audit.parquet --plant sample-logs/mpc-audit.plant.toml --loop LC202 --json")]
    Stiction(StictionArgs),
    /// Run a closed-loop simulation scenario and write the log, its plant
    /// file and its ground truth.
    Simulate(SimulateArgs),
}

/// `validate`.
#[derive(Debug, Args)]
pub struct ValidateArgs {
    /// Which test: divergence (ch. 5), robust (§6.4), fm (§6.5) or all.
    #[arg(value_enum)]
    pub method: ValidateMethod,
    /// The logs: .mcap, .parquet or .csv (format detected from content).
    /// Several logs (or --manifest) run as a fleet: see -o and docs/fleet.md.
    #[arg(value_name = "LOG", required_unless_present = "manifest", conflicts_with = "manifest")]
    pub logs: Vec<PathBuf>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub read: ReadArgs,
    /// Plant description (TOML) with the loops' tags, models, noise models
    /// and controllers (for a manifest: the default of entries without one).
    #[arg(long, required_unless_present = "manifest")]
    pub plant: Option<PathBuf>,
    /// Loops to validate (comma-separated or repeated). Default: every loop
    /// with a model.
    #[arg(long = "loop", value_delimiter = ',')]
    pub loops: Vec<String>,
    /// Analyse only this stretch, FROM..TO (RFC 3339 times, durations from
    /// the log start such as 2h, or sample indices; either end may be
    /// empty). Sample indices in the output count from its start.
    #[arg(long)]
    pub span: Option<String>,
    /// Reference period the model is trusted on, FROM..TO as --span
    /// (relative to it). Default: the first quarter.
    #[arg(long)]
    pub reference: Option<String>,
    /// Divergence: where σ of the statistics is estimated (the CUSUM starts
    /// after it). Default: the fifth of the log after the reference period.
    #[arg(long)]
    pub sigma_reference: Option<String>,
    /// Divergence: forgetting factor λ of the recursive model M̂1, in (0, 1].
    /// Default: 0.97 (§5.6).
    #[arg(long)]
    pub lambda: Option<f64>,
    /// Robust: γ of propositions 6.4.1 and 6.4.3, 0 < γ < 1. Default: 0.5.
    #[arg(long)]
    pub gamma: Option<f64>,
    /// Robust: window length (samples or a duration). Default: 1024 samples.
    #[arg(long)]
    pub window: Option<String>,
    /// Robust: step between windows (samples or a duration). Default: 256.
    #[arg(long)]
    pub step: Option<String>,
    /// Largest share of invalid samples per tag bridged by straight lines;
    /// a loop with more is skipped (say why). Default: 0.05.
    #[arg(long)]
    pub max_fill: Option<f64>,
    /// Identify Ĝ from op → pv over the reference period for loops without
    /// a model in the plant file (orders and delay by BIC, then Box–Jenkins).
    #[arg(long)]
    pub identify: bool,
    /// Every option from a TOML file (sections [divergence], [robust], [fm];
    /// see docs/validation.md). Flags override it.
    #[arg(long)]
    pub options: Option<PathBuf>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub rerun: RerunArgs,
    /// Exit with code 1 when any test raises an alarm.
    #[arg(long, value_enum)]
    pub fail_on: Option<ValidateFailOn>,
    /// Print one JSON document (schema: schemas/validate.schema.json; for a
    /// fleet schemas/fleet.schema.json, one entry per log).
    #[arg(long)]
    pub json: bool,
    /// Write validate.json and findings.parquet into this directory; for a
    /// fleet DIR/<plant>/<log>/validate.json and the findings as
    /// hive-partitioned Parquet under DIR/findings/ (docs/fleet.md).
    #[arg(long, short = 'o', value_name = "DIR")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub fleet: FleetArgs,
}

/// `audit`.
#[derive(Debug, Args)]
pub struct AuditArgs {
    /// The logs: .mcap, .parquet or .csv (format detected from content).
    /// Several logs (or --manifest) run as a fleet: see -o and docs/fleet.md.
    #[arg(value_name = "LOG", required_unless_present = "manifest", conflicts_with = "manifest")]
    pub logs: Vec<PathBuf>,
    /// Plant description (TOML) with the MPC applications: MVs, CVs, FFs,
    /// limits, ranks, cost actions and the model matrix (for a manifest: the
    /// default of entries without one).
    #[arg(long, required_unless_present = "manifest")]
    pub plant: Option<PathBuf>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub read: ReadArgs,
    /// Calendar windows of the trends (UTC days or ISO weeks).
    #[arg(long, value_enum, default_value = "week")]
    pub calendar: CalendarArg,
    /// Write the report, findings and recording into this directory
    /// (created if needed). For a fleet: DIR/<plant>/<log>/ per log and the
    /// findings as hive-partitioned Parquet under
    /// DIR/findings/plant=/app=/week=/ (docs/fleet.md).
    #[arg(long, short = 'o', value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Audit only this stretch, FROM..TO (RFC 3339 times, durations from the
    /// log start such as 2d, or sample indices).
    #[arg(long)]
    pub span: Option<String>,
    /// The commissioning / step-test period, FROM..TO as --span: its fits
    /// are the initial model quality the trend is compared with (§7.3.1).
    #[arg(long)]
    pub step_test: Option<String>,
    /// Re-identify from this stretch, FROM..TO as --span. Default: the last
    /// week of the log, MPC on and off alike (routine data, §7.7).
    #[arg(long)]
    pub reident_span: Option<String>,
    /// Skip re-identification (the slowest part).
    #[arg(long)]
    pub no_reident: bool,
    /// Plant-wide oscillation analysis window (as in `oscillation`, not the
    /// calendar windows of the trends): `auto` (default: about a day, 4 096
    /// to 16 384 samples, every half window; the whole log when it is at
    /// most 1.5 such windows), `whole` (the log as one window), or a length
    /// in samples or a duration such as 4h.
    #[arg(long)]
    pub window: Option<String>,
    /// Step between window starts (samples or duration) of a --window
    /// LENGTH. Default: half a window.
    #[arg(long, requires = "window")]
    pub step: Option<String>,
    /// Skip the plant-wide oscillation analysis (ch. 2–3).
    #[arg(long)]
    pub no_oscillation: bool,
    /// Every option from a TOML file (sections [limits], [cause],
    /// [regulatory], [verdict], [identification]; see docs/audit.md).
    #[arg(long)]
    pub options: Option<PathBuf>,
    /// Exit with code 1 when the audit finds this.
    #[arg(long, value_enum)]
    pub fail_on: Option<AuditFailOn>,
    /// Print one JSON document (schema: schemas/audit.schema.json; for a
    /// fleet schemas/fleet.schema.json, one entry per log).
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub rerun: RerunArgs,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub fleet: FleetArgs,
}

/// What makes `audit` exit with code 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum AuditFailOn {
    /// Any alarm-severity finding (bad model, large violations, gain sign change).
    Alarm,
    /// A CV out of limits beyond the threshold.
    Violation,
    /// A model judged bad (§7.3.4).
    BadModel,
}

/// `mismatch`.
#[derive(Debug, Args)]
pub struct MismatchArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub log: LogArgs,
    /// Plant description (TOML) with the MPC application.
    #[arg(long)]
    pub plant: PathBuf,
    /// The MPC application. Default: the only one.
    #[arg(long)]
    pub app: Option<String>,
    /// Analyse only this stretch, FROM..TO (RFC 3339 times, durations from
    /// the log start such as 2h, or sample indices). Sample indices in the
    /// output count from its start.
    #[arg(long)]
    pub span: Option<String>,
    /// Fault-free reference period, FROM..TO as --span (relative to it):
    /// residual covariance, centring and, with --identify, the model.
    /// Default: the application's `reference` in the plant file, else the
    /// first quarter.
    #[arg(long)]
    pub reference: Option<String>,
    /// Identify the nominal model by N4SID on the reference period when the
    /// plant file has no state_space model for the application.
    #[arg(long)]
    pub identify: bool,
    /// Model order for --identify. Default: from the singular values.
    #[arg(long, requires = "identify")]
    pub order: Option<usize>,
    /// Significance level α of the χ² limits. Default: 0.01 (§4.4).
    #[arg(long)]
    pub alpha: Option<f64>,
    /// Where η_AC starts (k_f of Eq. 4.14: a time, a duration from the
    /// start or a sample). Default: s + 1 samples after the first η_ABC alarm.
    #[arg(long)]
    pub kf: Option<String>,
    /// Parity order s (Eq. 4.5; `mismatch.order`). Default: n, the model's
    /// states (§4.3.1).
    #[arg(long)]
    pub parity_order: Option<usize>,
    /// EWMA factor λ of the residual filter (§4.3.2; `mismatch.ewma_lambda`,
    /// 1: no filter). Default: 0.2.
    #[arg(long)]
    pub ewma: Option<f64>,
    /// Fewest consecutive samples above the limit that make an alarm
    /// (`mismatch.min_run`). Default: 15.
    #[arg(long)]
    pub min_run: Option<usize>,
    /// Runs above the limit at most this many samples apart are one alarm
    /// (`mismatch.merge_gap`). Default: 5.
    #[arg(long)]
    pub merge_gap: Option<usize>,
    /// Every option from a TOML file (max_fill and sections [mismatch],
    /// [n4sid]; see docs/mismatch.md). Flags override it.
    #[arg(long)]
    pub options: Option<PathBuf>,
    /// Largest share of invalid samples per tag bridged by straight lines.
    /// Default: 0.05.
    #[arg(long)]
    pub max_fill: Option<f64>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub rerun: RerunArgs,
    /// Exit with code 1 when η_ABC raises an alarm.
    #[arg(long, value_enum)]
    pub fail_on: Option<MismatchFailOn>,
    /// Print one JSON document (schema: schemas/mismatch.schema.json).
    #[arg(long)]
    pub json: bool,
}

/// `stiction`.
#[derive(Debug, Args)]
pub struct StictionArgs {
    #[command(flatten)]
    #[allow(missing_docs)]
    pub log: LogArgs,
    /// Plant description (TOML) with the loops' tags.
    #[arg(long)]
    pub plant: PathBuf,
    /// Loops to assess (comma-separated or repeated). Default: every loop
    /// with an op tag.
    #[arg(long = "loop", value_delimiter = ',')]
    pub loops: Vec<String>,
    /// Analyse only this stretch, FROM..TO (RFC 3339 times, durations from
    /// the log start such as 2h, or sample indices). Sample indices in the
    /// output count from its start.
    #[arg(long)]
    pub span: Option<String>,
    /// Print one JSON document (schema: schemas/stiction.schema.json).
    #[arg(long)]
    pub json: bool,
}

/// `--fail-on` of `mismatch`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum MismatchFailOn {
    /// Any η_ABC alarm (mismatch somewhere in A, B, C).
    Mismatch,
}

/// The tests of `validate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ValidateMethod {
    /// Two-model divergence, algorithms 1 and 2, with CUSUM (ch. 5).
    Divergence,
    /// Robust-stability propositions 6.4.1–6.4.3 (§6.4).
    Robust,
    /// FM modelling-error index and RMQI (§6.5).
    Fm,
    /// All three.
    All,
}

/// `--fail-on` of `validate`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ValidateFailOn {
    /// Any alarm of any test.
    Alarm,
    /// A plant change (both divergence algorithms alarm).
    PlantChange,
}

/// Several logs at once: the manifest, which entry, how many jobs and how much memory.
#[derive(Debug, Args, Clone, Default)]
pub struct FleetArgs {
    /// A fleet manifest listing the logs (TOML `[[log]]` tables or CSV with a
    /// `path,plant,plant_name,app` header; relative paths from the manifest's
    /// folder; docs/fleet.md). Replaces the LOG arguments.
    #[arg(long, value_name = "FILE", help_heading = "Fleet (several logs)")]
    pub manifest: Option<PathBuf>,
    /// Run only this entry of the manifest (1-based, or the log's path as
    /// written there): one job per log on a batch system (Slurm array, GNU
    /// parallel, Kubernetes indexed Job), every job writing its own files.
    #[arg(long, value_name = "N|LOG", requires = "manifest", help_heading = "Fleet (several logs)")]
    pub entry: Option<String>,
    /// Logs processed at the same time. Default: the number of cores, fewer
    /// when their estimated memory exceeds --memory-budget.
    #[arg(long, short = 'j', value_name = "N", value_parser = clap::value_parser!(u32).range(1..), help_heading = "Fleet (several logs)")]
    pub jobs: Option<u32>,
    /// Memory the running jobs may use together (512MiB, 8GiB). A log is
    /// started only when the running logs' estimates plus its own fit (a log
    /// bigger than the budget runs alone). Default: half the available memory.
    #[arg(long, value_name = "SIZE", help_heading = "Fleet (several logs)")]
    pub memory_budget: Option<String>,
}

impl FleetArgs {
    /// Whether this is a fleet run: a manifest, or more than one log.
    pub fn is_fleet(&self, logs: usize) -> bool {
        self.manifest.is_some() || logs > 1
    }
}

/// A log, which part of it to read, and how to put it on a grid.
#[derive(Debug, Args, Clone)]
pub struct LogArgs {
    /// The log: .mcap, .parquet or .csv (format detected from content).
    pub log: PathBuf,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub read: ReadArgs,
}

/// Which part of a log to read, and how to put it on a grid.
#[derive(Debug, Args, Clone, Default)]
pub struct ReadArgs {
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
    /// long ago, for historians that store on change: `5min` for every tag,
    /// `TAG=5min` for one (comma-separated or repeated). A tag's own rule,
    /// here or as `tags."TAG".hold` in the plant file (this one first),
    /// beats the rule for every tag. Default: a tag whose holes look stored
    /// on change (many and short), and the plant file's mode, set-point,
    /// MPC status and limit tags, are held from their last sample across
    /// their holes while the historian was up, and said so (not by `info`).
    /// `TAG=none` leaves that tag's holes; `none` fills nothing but those
    /// state tags.
    #[arg(long, value_delimiter = ',', value_name = "[TAG=]DURATION")]
    pub hold: Vec<String>,
    /// Use every intact message of a damaged MCAP file and report what was lost.
    #[arg(long)]
    pub salvage: bool,
    /// Reorder samples whose timestamps go backwards (and keep the last of
    /// exact duplicates) instead of refusing the file.
    #[arg(long)]
    pub sort: bool,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub table: TableArgs,
}

/// How to read a historian's table export (CSV); docs/historian.md.
#[derive(Debug, Args, Clone, Default)]
pub struct TableArgs {
    /// The time column of a table (case-insensitive). Default: the first of
    /// timestamp, time, datetime, date time, ts, date, … present.
    #[arg(long, value_name = "NAME")]
    pub time_column: Option<String>,
    /// Format of the time column: a strftime format ('%d/%m/%Y %H:%M:%S')
    /// or unix-s, unix-ms, unix-us, unix-ns, excel. Default: detected (ISO
    /// 8601, PI's 01-Mar-26 08:00:00, 3/1/2026 8:00:00 AM, 01.03.2026
    /// 08:00:00, Unix time, Excel days).
    #[arg(long, value_name = "FORMAT")]
    pub time_format: Option<String>,
    /// IANA time zone (Europe/Berlin) of times written without a UTC
    /// offset, handling the daylight-saving repeat and gap; times are also
    /// printed in it. Default: UTC.
    #[arg(long, value_name = "ZONE")]
    pub timezone: Option<String>,
    /// CSV field delimiter: ',', ';', 'tab' or a vertical bar. Default: detected.
    #[arg(long, value_name = "CHAR")]
    pub delimiter: Option<String>,
    /// CSV decimal separator. Default: detected (comma with a ';' delimiter
    /// and numbers such as 12,5).
    #[arg(long, value_enum)]
    pub decimal: Option<DecimalArg>,
    /// The sheet of a workbook (.xlsx, .xls, .ods) to read. Default: the
    /// first.
    #[arg(long, value_name = "NAME")]
    pub sheet: Option<String>,
}

/// `--decimal`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DecimalArg {
    /// `12.5`
    Point,
    /// `12,5`
    Comma,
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
    /// Output format. Default: from the output file's extension.
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
    /// Write Parquet/CSV in the long layout (timestamp, tag, value, quality).
    #[arg(long)]
    pub long: bool,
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
    /// Use every intact message of a damaged MCAP file and report what was lost.
    #[arg(long)]
    pub salvage: bool,
    /// Reorder samples whose timestamps go backwards (and keep the last of
    /// exact duplicates) instead of refusing the file.
    #[arg(long)]
    pub sort: bool,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub table: TableArgs,
    /// MCAP output: `sample` writes one forensics.TagSample JSON message per
    /// sample (readable by any MCAP tool); `block` writes forensics.TagBlock
    /// protobuf messages of up to --block samples each (several times
    /// smaller and faster to read; schemas/forensics.TagBlock.proto).
    #[arg(long, value_enum, default_value_t = EncodingArg::Sample)]
    pub encoding: EncodingArg,
    /// Most samples per TagBlock message (with --encoding block). Default
    /// 4096 (docs/benchmarks.md).
    #[arg(long, value_name = "SAMPLES", value_parser = clap::value_parser!(u32).range(1..))]
    pub block: Option<u32>,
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
    #[command(flatten)]
    #[allow(missing_docs)]
    pub rerun: RerunArgs,
    /// Skip the diagnostics: replay the tags and operating periods only.
    #[arg(long)]
    pub no_diagnostics: bool,
    /// Oscillation analysis window: `auto` (default: about a day, 4 096 to
    /// 16 384 samples, every half window; the whole log when it is at most
    /// 1.5 such windows), `whole` (the log as one window), or a length in
    /// samples or a duration such as 4h.
    #[arg(long)]
    pub window: Option<String>,
    /// Step between windows (samples or duration) of a --window LENGTH.
    /// Default: half a window.
    #[arg(long, requires = "window")]
    pub step: Option<String>,
    /// Reference period for model validation and the mismatch test,
    /// FROM..TO (RFC 3339 times, durations from the log start, or sample
    /// indices): the stretch the models are trusted on. Default: the first
    /// quarter of the log (for the mismatch test, an application's
    /// `reference` in the plant file first).
    #[arg(long)]
    pub reference: Option<String>,
    /// Print a JSON summary of the recording (schema: schemas/replay.schema.json).
    #[arg(long)]
    pub json: bool,
}

/// Where a Rerun recording goes.
#[derive(Debug, Args, Clone, Default)]
pub struct RerunArgs {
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
    /// Send every valid sample to the recording. By default a sample whose
    /// value equals both neighbours' (bit for bit) is left out, but for one
    /// in 256: the line drawn and the value at every time stay the same and
    /// flat tags (limits, modes, set points) cost almost nothing.
    #[arg(long)]
    pub every_sample: bool,
    /// Logs longer than this many samples also get a min/max overview of
    /// every tag (an "Overview" tab that shows the whole log at once; the
    /// tag plots open on a window). 0: always; a huge number: never.
    #[arg(long, value_name = "SAMPLES", default_value_t = crate::sink::rerun::DEFAULT_OVERVIEW_ABOVE)]
    pub overview_above: usize,
}

impl RerunArgs {
    /// The destination asked for, if any.
    pub fn target(&self) -> Option<crate::sink::rerun::RerunTarget> {
        use crate::sink::rerun::RerunTarget;
        match (&self.rrd, self.rerun, &self.connect) {
            (Some(p), _, _) => Some(RerunTarget::Save(p.clone())),
            (None, true, _) => Some(RerunTarget::Spawn),
            (None, false, Some(addr)) => Some(RerunTarget::Connect(addr.clone())),
            (None, false, None) => None,
        }
    }

    /// The recording options asked for (the rest at their defaults).
    pub fn options(&self) -> crate::sink::rerun::RerunOptions {
        crate::sink::rerun::RerunOptions::default().with_keep_repeats(self.every_sample).with_overview_above(self.overview_above)
    }
}

/// `oscillation`.
#[derive(Debug, Args)]
pub struct OscillationArgs {
    /// The logs: .mcap, .parquet or .csv. Not needed with --no-data.
    /// Several logs (or --manifest) run as a fleet: see -o and docs/fleet.md.
    #[arg(value_name = "LOG", required_unless_present_any = ["no_data", "manifest"], conflicts_with = "manifest")]
    pub logs: Vec<PathBuf>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub read: ReadArgs,
    /// Plant description (TOML): the loops (pv, op, sp) and their
    /// interaction edges. Without it only the spectral part runs.
    #[arg(long, required_if_eq("no_data", "true"))]
    pub plant: Option<PathBuf>,
    /// Analysis window: `auto` (default: about a day, 4 096 to 16 384
    /// samples, every half window; the whole log when it is at most 1.5
    /// such windows), `whole` (the log as one window), or a length in
    /// samples or a duration such as 4h.
    #[arg(long)]
    pub window: Option<String>,
    /// Step between window starts (samples or duration) of a --window
    /// LENGTH. Default: half a window.
    #[arg(long, requires = "window")]
    pub step: Option<String>,
    /// Significance level α of the χ² test (Eq. 2.13). Default: 0.001
    /// (limit 13.82).
    #[arg(long)]
    pub alpha: Option<f64>,
    /// Envelope form: diagonal (Eq. 2.11, normalised tags, default) or full
    /// (Eq. 2.9, needs a well-conditioned covariance).
    #[arg(long, value_enum)]
    pub form: Option<FormArg>,
    /// Conventions of the envelope: thesis (default) or astsa (R astsa's
    /// specenv: no demeaning, padding, modified Daniell spans).
    #[arg(long, value_enum)]
    pub convention: Option<ConventionArg>,
    /// Largest share of a window's samples that may be invalid and bridged
    /// by straight lines; a tag with more is left out of the window.
    /// Default: 0.05.
    #[arg(long)]
    pub max_fill: Option<f64>,
    /// Every option of the analysis from a TOML file (sections
    /// [oscillation.envelope], [oscillation.peaks], [oscillation.categorise],
    /// [oci], [spca], [nonlinearity]; see docs/oscillation.md). Flags override it.
    #[arg(long)]
    pub options: Option<PathBuf>,
    /// Use only the plant file's digraph: which loops can reach every
    /// oscillating loop (§3.5), without reading any data.
    #[arg(long, conflicts_with = "manifest")]
    pub no_data: bool,
    /// With --no-data: the loops seen oscillating (comma-separated).
    /// Default: all loops.
    #[arg(long, value_delimiter = ',', requires = "no_data")]
    pub oscillating: Vec<String>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub rerun: RerunArgs,
    /// Exit with code 1 when a finding of this kind is made: oscillation
    /// (any significant peak), nonlinear (a loop judged nonlinear or
    /// sticky), stiction (a loop judged sticky), root-cause (a root cause named).
    #[arg(long, value_enum)]
    pub fail_on: Option<FailOn>,
    /// Print one JSON document (schema: schemas/oscillation.schema.json; for
    /// a fleet schemas/fleet.schema.json, one entry per log).
    #[arg(long)]
    pub json: bool,
    /// Write oscillation.json and findings.parquet into this directory; for
    /// a fleet DIR/<plant>/<log>/oscillation.json and the findings as
    /// hive-partitioned Parquet under DIR/findings/ (docs/fleet.md).
    #[arg(long, short = 'o', value_name = "DIR", conflicts_with = "no_data")]
    pub out: Option<PathBuf>,
    #[command(flatten)]
    #[allow(missing_docs)]
    pub fleet: FleetArgs,
}

/// `--fail-on` of `oscillation`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FailOn {
    /// Any oscillation found.
    Oscillation,
    /// Any loop nonlinear (stiction included).
    Nonlinear,
    /// Any loop with stiction.
    Stiction,
    /// A root cause named.
    RootCause,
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
    /// Output format. Default: from the output file's extension.
    #[arg(long, value_enum)]
    pub format: Option<FormatArg>,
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
    fn value_enums_spell_the_library_names() {
        use clap::ValueEnum;
        fn same<A: ValueEnum + Copy, L: From<A> + serde::Serialize>() {
            for v in A::value_variants() {
                let name = v.to_possible_value().expect("no hidden values").get_name().to_string();
                assert_eq!(serde_json::to_value(L::from(*v)).unwrap(), name.as_str());
            }
        }
        same::<FormatArg, crate::source::Format>();
        same::<EncodingArg, crate::source::mcap::Encoding>();
        same::<FormArg, crate::diag::oscillation::Form>();
        same::<ConventionArg, crate::diag::oscillation::Convention>();
        let names: Vec<String> = CalendarArg::value_variants().iter().map(|v| v.to_possible_value().unwrap().get_name().into()).collect();
        assert_eq!(names, ["day", "week"]);
    }

    #[test]
    fn replay_needs_one_target_kind() {
        let e = Cli::try_parse_from(["forensics", "replay", "x.mcap", "--rrd", "a.rrd", "--rerun"]).unwrap_err();
        assert_eq!(e.kind(), clap::error::ErrorKind::ArgumentConflict);
        let ok = Cli::try_parse_from(["forensics", "replay", "x.mcap", "--tags", "LC*.pv,FC1.op", "--rrd", "a.rrd"]).unwrap();
        match ok.command {
            Command::Replay(r) => assert_eq!(r.log.read.tags, ["LC*.pv", "FC1.op"]),
            _ => unreachable!(),
        }
    }
}
