//! The audit's numbers as a long Parquet table (`findings.parquet`): one row
//! per metric of each application, MV, CV, loop and re-identified channel,
//! per window — for spreadsheets, dashboards and trend databases.
//!
//! Columns (stable names; add, never rename):
//!
//! | column | type | meaning |
//! |---|---|---|
//! | `app` | str, nullable | MPC application; null for regulatory loops |
//! | `window` | str | window label (`2024-W20`), `all` for the whole log, `step_test` for the step-test period |
//! | `window_start`, `window_end` | datetime ns UTC | the window's span (end exclusive) |
//! | `kind` | str | `app`, `mv`, `cv`, `loop`, `channel` |
//! | `name` | str | `KHU`, `MV1`, `CV4`, `LIC19`, `CV2/MV1` |
//! | `tag` | str, nullable | status tag (app), set-point tag (mv), measured tag (cv), input tag (channel); null for loops |
//! | `metric` | str | `service_factor_pct`, `high_limit_activation_pct`, `prediction_fit_pct`, … (the audit's field names) |
//! | `k` | u32, nullable | prediction step k of `prediction_fit_pct` |
//! | `value` | f64, nullable | the number; null when the audit could not compute it; flags are 0/1 |
//! | `text` | str, nullable | non-numeric values: `grade` (A–D), `model_verdict`, `cost_action`, `skipped` (why a channel has no model; its numbers are then null), the better loop of an `alike_*` row |
//!
//! The oscillation analysis and the loop validation use the same columns
//! ([`oscillation_table`], [`validation_table`]); [`FindingsSink`] takes any
//! of them through [`Sink`] and writes one table.
//!
//! Like every sink it computes nothing: the values are the reports', the
//! times the frame's.

use std::path::Path;

use polars::prelude::*;

use crate::diag::mpc::{AuditReport, CvStats, Grade, ModelQuality, ModelVerdict, MvStats};
use crate::diag::plantwide::OscillationReport;
use crate::diag::validation::loops::ValidationReport;
use crate::error::{Result, ResultExt};
use crate::frame::TagFrame;
use crate::plant::CostAction;
use crate::sink::Sink;

/// Where a group of rows belongs.
#[derive(Clone, Copy)]
struct Key<'a> {
    app: Option<&'a str>,
    window: &'a str,
    start_ns: i64,
    end_ns: i64,
    kind: &'static str,
    name: &'a str,
    tag: Option<&'a str>,
}

#[derive(Default)]
struct Rows {
    app: Vec<Option<String>>,
    window: Vec<String>,
    start: Vec<i64>,
    end: Vec<i64>,
    kind: Vec<&'static str>,
    name: Vec<String>,
    tag: Vec<Option<String>>,
    metric: Vec<String>,
    k: Vec<Option<u32>>,
    value: Vec<Option<f64>>,
    text: Vec<Option<String>>,
}

impl Rows {
    fn push(&mut self, key: Key<'_>, metric: &str, k: Option<u32>, value: Option<f64>, text: Option<String>) {
        self.app.push(key.app.map(str::to_string));
        self.window.push(key.window.to_string());
        self.start.push(key.start_ns);
        self.end.push(key.end_ns);
        self.kind.push(key.kind);
        self.name.push(key.name.to_string());
        self.tag.push(key.tag.map(str::to_string));
        self.metric.push(metric.to_string());
        self.k.push(k);
        self.value.push(value);
        self.text.push(text);
    }

    fn num(&mut self, key: Key<'_>, metric: &str, value: Option<f64>) {
        self.push(key, metric, None, value, None);
    }

    fn count(&mut self, key: Key<'_>, metric: &str, value: usize) {
        self.push(key, metric, None, Some(value as f64), None);
    }

    fn flag(&mut self, key: Key<'_>, metric: &str, value: bool) {
        self.push(key, metric, None, Some(f64::from(u8::from(value))), None);
    }

    fn text(&mut self, key: Key<'_>, metric: &str, text: Option<&str>) {
        self.push(key, metric, None, None, text.map(str::to_string));
    }

    fn mv(&mut self, key: Key<'_>, m: &MvStats) {
        self.count(key, "on_samples", m.on_samples);
        self.num(key, "high_limit_activation_pct", m.high_limit_activation_pct);
        self.num(key, "low_limit_activation_pct", m.low_limit_activation_pct);
        self.num(key, "free_pct", m.free_pct);
        self.flag(key, "stuck_at_limit", m.stuck_at_limit);
        self.text(key, "cost_action", Some(cost_action(m.cost_action)));
    }

    fn cv(&mut self, key: Key<'_>, c: &CvStats) {
        self.count(key, "on_samples", c.on_samples);
        self.count(key, "off_samples", c.off_samples);
        self.num(key, "high_limit_activation_pct", c.high_limit_activation_pct);
        self.num(key, "low_limit_activation_pct", c.low_limit_activation_pct);
        self.num(key, "lp_out_of_limits_pct", c.lp_out_of_limits_pct);
        self.num(key, "out_of_limits_pct", c.out_of_limits_pct);
        self.num(key, "average_violation_pct", c.average_violation_pct);
        self.num(key, "average_violation_all_pct", c.average_violation_all_pct);
        self.num(key, "peak_violation_pct", c.peak_violation_pct);
        self.num(key, "operating_range", c.operating_range);
        self.num(key, "variance_on", c.variance_on);
        self.num(key, "variance_off", c.variance_off);
        self.num(key, "mean_on", c.mean_on);
        self.num(key, "mean_off", c.mean_off);
        self.num(key, "variance_reduction_pct", c.variance_reduction_pct);
        self.num(key, "variance_on_blocked", c.variance_on_blocked);
        self.num(key, "variance_off_blocked", c.variance_off_blocked);
        self.num(key, "variance_reduction_blocked_pct", c.variance_reduction_blocked_pct);
        self.model(key, &c.model);
    }

    fn model(&mut self, key: Key<'_>, m: &ModelQuality) {
        self.count(key, "fit_samples", m.fit_samples);
        self.num(key, "simulation_fit_pct", m.simulation_fit_pct);
        for (i, v) in m.prediction_fit_pct.iter().enumerate() {
            self.push(key, "prediction_fit_pct", Some(i as u32 + 1), Some(*v), None);
        }
        self.num(key, "model_index_pct", m.model_index_pct);
        self.text(key, "model_verdict", m.model_verdict.map(verdict));
    }
}

fn cost_action(c: CostAction) -> &'static str {
    match c {
        CostAction::Maximize => "maximize",
        CostAction::Minimize => "minimize",
        CostAction::None => "none",
    }
}

fn verdict(v: ModelVerdict) -> &'static str {
    match v {
        ModelVerdict::Good => "good",
        ModelVerdict::BadModel => "bad_model",
        ModelVerdict::Disturbance => "disturbance",
        ModelVerdict::Marginal => "marginal",
    }
}

fn grade(g: Grade) -> &'static str {
    match g {
        Grade::A => "A",
        Grade::B => "B",
        Grade::C => "C",
        Grade::D => "D",
    }
}

/// The audit's rows (see the module docs).
fn audit_rows(rows: &mut Rows, frame: &TagFrame, report: &AuditReport) {
    let t = |k: usize| frame.time_ns(k);
    let (all_start, all_end) = (frame.start_ns, frame.time_ns(frame.len));
    for app in &report.apps {
        let a = Some(app.app.as_str());
        let whole = |kind, name, tag| Key { app: a, window: "all", start_ns: all_start, end_ns: all_end, kind, name, tag };
        let k = whole("app", &app.app, Some(&app.status_tag));
        rows.num(k, "service_factor_pct", Some(app.service_factor_pct));
        rows.num(k, "service_factor_known_pct", Some(app.service_factor_known_pct));
        rows.num(k, "longest_on_s", Some(app.longest_on_s));
        rows.count(k, "on_samples", app.on_samples);
        rows.count(k, "off_samples", app.off_samples);
        rows.count(k, "prediction_horizon", app.prediction_horizon);
        rows.count(k, "samples_per_interval", app.samples_per_interval);
        for m in &app.mvs {
            rows.mv(whole("mv", &m.name, Some(&m.tag)), m);
        }
        for c in &app.cvs {
            rows.cv(whole("cv", &c.name, Some(&c.tag)), c);
        }
        for w in &app.windows {
            let key =
                |kind, name, tag| Key { app: a, window: &w.label, start_ns: t(w.start_sample), end_ns: t(w.end_sample), kind, name, tag };
            let k = key("app", &app.app, Some(&app.status_tag));
            rows.num(k, "service_factor_pct", Some(w.service_factor_pct));
            rows.num(k, "longest_on_s", Some(w.longest_on_s));
            for m in &w.mvs {
                rows.mv(key("mv", &m.name, Some(&m.tag)), m);
            }
            for c in &w.cvs {
                rows.cv(key("cv", &c.name, Some(&c.tag)), c);
            }
        }
        if let Some(st) = &app.step_test {
            for c in &st.cvs {
                let k = Key {
                    app: a,
                    window: "step_test",
                    start_ns: t(st.start_sample),
                    end_ns: t(st.end_sample),
                    kind: "cv",
                    name: &c.name,
                    tag: Some(&c.tag),
                };
                rows.model(k, &c.model);
            }
        }
        for cv in &app.reident {
            let k = whole("cv", &cv.cv, Some(&cv.tag));
            rows.count(k, "reident_samples", cv.samples);
            rows.count(k, "arx_order", cv.arx_order);
            for ch in &cv.channels {
                let name = format!("{}/{}", cv.cv, ch.input);
                let k = Key { name: &name, tag: Some(&ch.tag), kind: "channel", ..whole("channel", &cv.cv, None) };
                rows.text(k, "grade", Some(grade(ch.grade)));
                // A channel without a model carries placeholder numbers: null here.
                let has = ch.skipped.is_none();
                rows.num(k, "relative_bound", Some(ch.relative_bound).filter(|_| has));
                rows.num(k, "gain", Some(ch.gain).filter(|_| has));
                rows.num(k, "gain_bound", Some(ch.gain_bound).filter(|_| has));
                rows.num(k, "old_gain", ch.old_gain);
                rows.num(k, "delay_samples", Some(ch.delay as f64).filter(|_| has));
                rows.flag(k, "sign_change", ch.sign_change);
                rows.flag(k, "gain_mismatch", ch.gain_mismatch);
                rows.text(k, "skipped", ch.skipped.as_deref());
            }
        }
    }
    for l in &report.loops {
        let k = Key { app: None, window: "all", start_ns: all_start, end_ns: all_end, kind: "loop", name: &l.loop_name, tag: None };
        rows.count(k, "samples", l.samples);
        rows.num(k, "error_variance", l.error_variance);
        rows.num(k, "error_std_pct", l.error_std_pct);
        rows.num(k, "quiet_error_std_pct", l.quiet_error_std_pct);
        rows.num(k, "iae_per_hour", l.iae_per_hour);
        rows.num(k, "oscillation_index", l.oscillation_index);
        rows.num(k, "oscillation_period_s", l.oscillation_period_s);
        rows.num(k, "valve_travel_pct_per_day", l.valve_travel_pct_per_day);
        rows.num(k, "manual_pct", l.manual_pct);
        rows.num(k, "auto_pct", l.auto_pct);
        rows.num(k, "cascade_pct", l.cascade_pct);
        rows.num(k, "stiction_probability", l.stiction_probability);
        rows.num(k, "stiction_s_pct", l.stiction_s_pct);
        rows.num(k, "stiction_j_pct", l.stiction_j_pct);
        rows.text(k, "stiction", l.stiction.map(|v| v.words()));
    }
    for al in &report.alike {
        let k = Key { app: None, window: "all", start_ns: all_start, end_ns: all_end, kind: "loop", name: &al.worse, tag: None };
        rows.push(k, "alike_error_std_ratio", None, al.error_std_ratio, Some(al.better.clone()));
        rows.push(k, "alike_valve_travel_ratio", None, al.valve_travel_ratio, Some(al.better.clone()));
        rows.push(k, "alike_flagged", None, Some(f64::from(u8::from(al.flagged))), Some(al.better.clone()));
    }
    // The plant-wide oscillations, as the oscillation analysis writes them.
    if let Some(o) = &report.oscillation {
        diagnosis_rows(rows, frame, &o.diagnosis);
    }
}

fn to_frame(rows: Rows) -> Result<DataFrame> {
    let time = |name: &str, v: Vec<i64>| -> Result<Column> {
        Ok(Series::new(name.into(), v).cast(&DataType::Datetime(TimeUnit::Nanoseconds, Some(TimeZone::UTC)))?.into_column())
    };
    let cols = vec![
        Series::new("app".into(), rows.app).cast(&DataType::String)?.into_column(),
        Column::new("window".into(), rows.window),
        time("window_start", rows.start)?,
        time("window_end", rows.end)?,
        Column::new("kind".into(), rows.kind),
        Column::new("name".into(), rows.name),
        Series::new("tag".into(), rows.tag).cast(&DataType::String)?.into_column(),
        Column::new("metric".into(), rows.metric),
        Series::new("k".into(), rows.k).cast(&DataType::UInt32)?.into_column(),
        Series::new("value".into(), rows.value).cast(&DataType::Float64)?.into_column(),
        Series::new("text".into(), rows.text).cast(&DataType::String)?.into_column(),
    ];
    Ok(DataFrame::new_infer_height(cols)?)
}

/// Write the audit's metrics to `path` as Parquet (zstd), one row per
/// metric (see the module docs for the columns); returns the row count.
///
/// # Errors
/// I/O and Parquet encoding errors, wrapped with the path.
pub fn write_findings(path: &Path, frame: &TagFrame, report: &AuditReport) -> Result<usize> {
    let mut df = audit_table(frame, report)?;
    write_table(path, &mut df)
}

/// The audit's metrics as a [`DataFrame`] (the columns of the module docs).
///
/// # Errors
/// Polars errors building the columns.
pub fn audit_table(frame: &TagFrame, report: &AuditReport) -> Result<DataFrame> {
    let mut rows = Rows::default();
    audit_rows(&mut rows, frame, report);
    to_frame(rows)
}

/// Write a findings table to `path` as Parquet (zstd); returns the row count.
///
/// Text columns are written as plain Arrow `large_string`, not the
/// `string_view` that polars holds in memory and its eager `ParquetWriter`
/// records in the file's Arrow schema: pyarrow (26) cannot filter a dataset
/// on a view column, and older readers cannot read one. The lazy sink takes
/// the compatibility level that chooses this (`CompatLevel::oldest`).
///
/// # Errors
/// I/O and Parquet encoding errors, wrapped with the path.
pub fn write_table(path: &Path, df: &mut DataFrame) -> Result<usize> {
    let n = df.height();
    let options = ParquetWriteOptions {
        compression: ParquetCompression::Zstd(None),
        compat_level: Some(CompatLevel::oldest()),
        ..Default::default()
    };
    let target = SinkTarget::Path(PlRefPath::new(path.to_string_lossy().as_ref()));
    df.clone()
        .lazy()
        .sink(SinkDestination::File { target }, FileWriteFormat::Parquet(Arc::new(options)), UnifiedSinkArgs::default())
        .and_then(|lf| lf.collect_with_engine(Engine::Streaming))
        .at_path(path)?;
    Ok(n)
}

/// A serialised enum as its JSON label (`"stiction"`, `"plant_change"`).
fn label<T: serde::Serialize>(v: &T) -> Option<String> {
    serde_json::to_value(v).ok()?.as_str().map(str::to_string)
}

/// The oscillation analysis in the same long layout (`app` is null):
/// per window (`kind = "window"`, the window's label and span) its sample
/// and peak counts; per peak of a window (`kind = "peak"`, `name` the
/// oscillation's rank, `tag` null) its period, frequency, envelope and
/// ratio, and per tag significant at it (`kind = "tag"`) the χ² statistic
/// and OCI; per oscillation over the whole log (`window = "all"`,
/// `kind = "oscillation"`, `name` its rank) period, envelope, windows seen,
/// the oscillating tags and loops (count, and the names comma-separated in
/// `text`) and the root cause (`text`); per loop (`kind = "loop"`, `tag` its
/// pv) NGI, NLI, apparent stiction and the verdict (`text`).
///
/// # Errors
/// Polars errors building the columns.
pub fn oscillation_table(frame: &TagFrame, r: &OscillationReport) -> Result<DataFrame> {
    let mut rows = Rows::default();
    oscillation_rows(&mut rows, frame, r);
    to_frame(rows)
}

fn oscillation_rows(rows: &mut Rows, frame: &TagFrame, r: &OscillationReport) {
    let (all_start, all_end) = (frame.start_ns, frame.time_ns(frame.len));
    for w in &r.windows {
        fn key<'a>(w: &'a crate::diag::plantwide::WindowReport, kind: &'static str, name: &'a str, tag: Option<&'a str>) -> Key<'a> {
            Key { app: None, window: &w.label, start_ns: w.start_ns, end_ns: w.end_ns, kind, name, tag }
        }
        let k = key(w, "window", &w.label, None);
        rows.count(k, "samples", w.samples);
        rows.count(k, "peaks", w.peaks.len());
        if let Some(why) = &w.not_computable {
            rows.text(k, "not_computable", Some(why));
        }
        for p in &w.peaks {
            let rank = p.oscillation.to_string();
            let k = key(w, "peak", &rank, None);
            rows.num(k, "period_s", Some(p.period_s));
            rows.num(k, "cycles_per_sample", Some(p.cycles_per_sample));
            rows.num(k, "envelope", Some(p.envelope));
            rows.num(k, "ratio", Some(p.ratio));
            rows.count(k, "oscillating_tags", p.oscillating.len());
            for t in p.tags.iter().filter(|t| t.significant) {
                let k = key(w, "tag", &t.tag, Some(&t.tag));
                rows.push(k, "chi2_statistic", None, Some(t.statistic), Some(rank.clone()));
                rows.push(k, "oci", None, t.oci, Some(rank.clone()));
            }
        }
    }
    diagnosis_rows(rows, frame, &r.diagnosis);
    for l in &r.loops {
        let k = Key { app: None, window: "all", start_ns: all_start, end_ns: all_end, kind: "loop", name: &l.name, tag: Some(&l.pv) };
        rows.count(k, "samples", l.samples);
        rows.num(k, "ngi", l.result.ngi);
        rows.num(k, "nli", l.result.nli);
        rows.num(k, "apparent_stiction_pct", l.result.apparent_stiction_pct);
        rows.text(k, "verdict", label(&l.verdict()).as_deref());
    }
}

/// One group of rows per oscillation over the whole log (`window = "all"`,
/// `kind = "oscillation"`, `name` its rank): the oscillation analysis's and
/// the audit's alike.
fn diagnosis_rows(rows: &mut Rows, frame: &TagFrame, diagnosis: &[crate::diag::plantwide::Diagnosis]) {
    let (all_start, all_end) = (frame.start_ns, frame.time_ns(frame.len));
    for d in diagnosis {
        let rank = d.rank.to_string();
        let k = Key { app: None, window: "all", start_ns: all_start, end_ns: all_end, kind: "oscillation", name: &rank, tag: None };
        rows.num(k, "period_s", Some(d.period_s));
        rows.num(k, "period_samples", Some(d.period_samples));
        rows.num(k, "envelope", Some(d.envelope));
        rows.count(k, "windows", d.windows);
        rows.push(k, "oscillating_tags", None, Some(d.oscillating_tags.len() as f64), Some(d.oscillating_tags.join(",")));
        rows.push(k, "oscillating_loops", None, Some(d.oscillating_loops.len() as f64), Some(d.oscillating_loops.join(",")));
        rows.text(k, "root_cause", d.root_cause.as_deref());
    }
}

/// Loop-model validation in the same long layout (`app` null, one group of
/// rows per loop over the analysed stretch, `window = "all"`, `kind =
/// "loop"`, `tag` the pv): `alarmed` (0/1); `divergence_verdict` (`text`)
/// and `divergence_alarms` per algorithm (`k` = 1, 2); per robust-stability
/// proposition `proposition_6_4_x_max` (largest test value),
/// `…_alarms` and `…_verdict`; `fm`, `benchmark_fm`, `rmqi`, `fm_alarms`,
/// `fm_verdict`; `skipped` (`text` = `method: reason`).
///
/// # Errors
/// Polars errors building the columns.
pub fn validation_table(frame: &TagFrame, r: &ValidationReport) -> Result<DataFrame> {
    let mut rows = Rows::default();
    validation_rows(&mut rows, frame, r);
    to_frame(rows)
}

fn validation_rows(rows: &mut Rows, frame: &TagFrame, r: &ValidationReport) {
    let (all_start, all_end) = (frame.start_ns, frame.time_ns(frame.len));
    for l in &r.loops {
        let k = Key { app: None, window: "all", start_ns: all_start, end_ns: all_end, kind: "loop", name: &l.loop_name, tag: Some(&l.pv) };
        rows.flag(k, "alarmed", l.alarmed());
        if let Some(d) = &l.divergence {
            rows.text(k, "divergence_verdict", label(&d.verdict).as_deref());
            for a in &d.algorithms {
                rows.push(k, "divergence_alarms", Some(u32::from(a.algorithm)), Some(a.alarms.len() as f64), label(&a.verdict));
            }
        }
        if let Some(rb) = &l.robust {
            for p in &rb.propositions {
                rows.num(k, &format!("{}_max", p.method), p.max_value);
                rows.count(k, &format!("{}_alarms", p.method), p.alarms.len());
                rows.text(k, &format!("{}_verdict", p.method), label(&p.verdict).as_deref());
            }
        }
        if let Some(fm) = &l.fm {
            rows.num(k, "fm", Some(fm.fm));
            rows.num(k, "benchmark_fm", fm.benchmark_fm);
            rows.num(k, "rmqi", fm.rmqi);
            rows.count(k, "fm_alarms", fm.alarms.len());
            rows.text(k, "fm_verdict", label(&fm.verdict).as_deref());
        }
        for s in &l.skipped {
            rows.text(k, "skipped", Some(&format!("{}: {}", s.method, s.reason)));
        }
    }
}

/// The findings as one long table: every audit, oscillation analysis and
/// loop validation written to it adds its rows ([`audit_table`],
/// [`oscillation_table`], [`validation_table`] describe them), in the
/// order written; [`FindingsSink::write`] writes `findings.parquet`. The
/// other results (the frame, the periods, the parity-space test) have no
/// rows here and are ignored.
///
/// ```no_run
/// # fn run(frame: &forensics::frame::TagFrame, report: &forensics::diag::mpc::AuditReport) -> forensics::Result<()> {
/// use forensics::sink::Sink;
/// use forensics::sink::findings::FindingsSink;
/// let mut findings = FindingsSink::default();
/// findings.write_audit(frame, report)?;
/// let rows = findings.write("out/findings.parquet".as_ref())?;
/// # Ok(()) }
/// ```
#[derive(Default)]
pub struct FindingsSink {
    rows: Rows,
}

impl FindingsSink {
    /// Rows so far.
    pub fn len(&self) -> usize {
        self.rows.metric.len()
    }

    /// Whether nothing with rows was written.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The rows as a [`DataFrame`] (the columns of the module docs).
    ///
    /// # Errors
    /// Polars errors building the columns.
    pub fn into_table(self) -> Result<DataFrame> {
        to_frame(self.rows)
    }

    /// Write the rows to `path` as Parquet (zstd); returns the row count.
    ///
    /// # Errors
    /// Polars errors, and I/O and Parquet encoding errors wrapped with the
    /// path.
    pub fn write(self, path: &Path) -> Result<usize> {
        let mut df = self.into_table()?;
        write_table(path, &mut df)
    }
}

impl Sink for FindingsSink {
    fn write_oscillation(&mut self, frame: &TagFrame, report: &OscillationReport) -> Result<()> {
        oscillation_rows(&mut self.rows, frame, report);
        Ok(())
    }

    fn write_validation(&mut self, frame: &TagFrame, report: &ValidationReport) -> Result<()> {
        validation_rows(&mut self.rows, frame, report);
        Ok(())
    }

    fn write_audit(&mut self, frame: &TagFrame, report: &AuditReport) -> Result<()> {
        audit_rows(&mut self.rows, frame, report);
        Ok(())
    }
}

/// Where one log's findings go in a hive-partitioned tree.
pub struct HivePart<'a> {
    /// The command that made them (`audit`, `oscillation`, `validate`): the
    /// `command` column.
    pub command: &'a str,
    /// The log as listed: the `log` column.
    pub log: &'a str,
    /// The `plant=` partition (null when unknown).
    pub plant: Option<&'a str>,
    /// The `app=` partition of rows without an application.
    pub default_app: Option<&'a str>,
    /// The file name without `.parquet`, unique per log and command, so
    /// jobs never collide and a re-run replaces its own files.
    pub file_stem: &'a str,
}

/// The value Hive, Spark, polars and DuckDB read as null.
pub const HIVE_NULL: &str = "__HIVE_DEFAULT_PARTITION__";

/// A partition value as a path segment: ASCII letters, digits, `.`, `_`,
/// `-` and non-ASCII characters as they are, every other byte `%XX` (as
/// Hive escapes; polars, DuckDB and Spark decode it); null or empty →
/// [`HIVE_NULL`].
pub fn hive_escape(v: Option<&str>) -> String {
    match v {
        None | Some("") => HIVE_NULL.to_string(),
        Some(v) => {
            let mut out = String::new();
            for c in v.chars() {
                if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') || !c.is_ascii() {
                    out.push(c);
                } else {
                    out.push_str(&format!("%{:02X}", c as u32));
                }
            }
            out
        }
    }
}

/// ISO week (UTC) of a time in ns: `2024-W20`.
pub fn iso_week(ns: i64) -> String {
    use chrono::Datelike;
    let w = chrono::DateTime::from_timestamp_nanos(ns).date_naive().iso_week();
    format!("{:04}-W{:02}", w.year(), w.week())
}

/// The `week=` partition of the whole-log rows (`window = "all"`): their
/// own folder, not the week the log starts in.
pub const WHOLE_LOG_WEEK: &str = "all";

/// Write a findings table (the long layout, with `app`) as hive partitions
/// under `root`: `plant=<p>/app=<a>/week=<YYYY-Www>/<file_stem>.parquet`,
/// `week` the ISO week of each row's `window_start` ([`WHOLE_LOG_WEEK`]
/// for the whole-log rows), `app` the row's
/// application or `part.default_app`. The partition columns are not in the
/// files (hive readers add them from the path); `log` and `command` are
/// added in front. Any earlier file of the same name under `root` is removed
/// first; files are written beside and renamed into place. Returns the
/// files written, sorted.
///
/// # Errors
/// I/O and Parquet errors, wrapped with the path.
pub fn write_hive(root: &Path, df: &DataFrame, part: &HivePart<'_>) -> Result<Vec<std::path::PathBuf>> {
    let name = format!("{}.parquet", part.file_stem);
    remove_named(root, &name, 3)?;
    let apps = df.column("app")?.str()?.clone();
    let windows = df.column("window")?.str()?.clone();
    let starts = df.column("window_start")?.as_materialized_series().to_physical_repr().i64()?.clone();
    let mut groups: std::collections::BTreeMap<(String, String), Vec<IdxSize>> = std::collections::BTreeMap::new();
    for i in 0..df.height() {
        let app = apps.get(i).or(part.default_app);
        let week = match windows.get(i) {
            Some("all") => WHOLE_LOG_WEEK.to_string(),
            _ => starts.get(i).map_or_else(|| HIVE_NULL.to_string(), iso_week),
        };
        groups.entry((hive_escape(app), week)).or_default().push(i as IdxSize);
    }
    let plant_dir = format!("plant={}", hive_escape(part.plant));
    let mut written = Vec::new();
    for ((app, week), idx) in groups {
        let dir = root.join(&plant_dir).join(format!("app={app}")).join(format!("week={week}"));
        std::fs::create_dir_all(&dir).at_path(&dir)?;
        let idx = IdxCa::from_vec("idx".into(), idx);
        let mut body = df.take(&idx)?.drop("app")?;
        let n = body.height();
        body.insert_column(0, Column::new("command".into(), vec![part.command; n]))?;
        body.insert_column(0, Column::new("log".into(), vec![part.log; n]))?;
        let path = dir.join(&name);
        let tmp = dir.join(format!(".{name}.tmp"));
        write_table(&tmp, &mut body)?;
        std::fs::rename(&tmp, &path).at_path(&path)?;
        written.push(path);
    }
    written.sort();
    Ok(written)
}

/// Remove files called `name` at most `depth` folders below `dir`.
fn remove_named(dir: &Path, name: &str, depth: usize) -> Result<()> {
    let Ok(rd) = std::fs::read_dir(dir) else { return Ok(()) };
    for e in rd.flatten() {
        let p = e.path();
        let is_dir = e.file_type().is_ok_and(|t| t.is_dir());
        if is_dir && depth > 0 {
            remove_named(&p, name, depth - 1)?;
        } else if !is_dir && e.file_name() == name {
            std::fs::remove_file(&p).at_path(&p)?;
        }
    }
    Ok(())
}
