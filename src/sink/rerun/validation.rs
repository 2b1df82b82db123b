//! The loop-validation findings (ch. 5–6) and the parity-space findings
//! (ch. 4) in the recording, and their tab (entity paths in
//! [`super::paths::validation`] and [`super::paths::mismatch`]):
//!
//! | entity | what | archetype |
//! | --- | --- | --- |
//! | `diag/validation/<loop>/divergence/alg<k>/{statistic,cusum,limit}` | η_t or μ_t (Eqs. 5.13, 5.28), the lower CUSUM s_L (Eqs. 5.42–5.43) and H beside it, per sample | `Scalars` |
//! | `diag/validation/<loop>/robust/<proposition>/{worst,limit}` | the largest test value of each window (at its last sample) and 1 | `Scalars` |
//! | `diag/validation/<loop>/robust/<proposition>/spectrum` | the test value per frequency of each window | `BarChart` |
//! | `diag/validation/<loop>/fm/{fm,rmqi,limit}` | FM and RMQI per window (Eqs. 6.40–6.42) and the alarm limit | `Scalars` |
//! | `diag/validation/<loop>/fm/inv_g_delta` | \|1/G_Δ(f)\| of the whole record (1 = no modelling error) | `BarChart` (static) |
//! | `diag/validation/<loop>/fm/t_delta_m` | \|T̂Δ_m(f)\| = \|1/G_Δ − 1\| (Eq. 6.38; Theorem 6.1 wants < 1) | `BarChart` (static) |
//! | `diag/validation/alarms` | one entry per alarm interval, at its start | `TextLog` |
//! | `diag/mismatch/<app>/<index>/{value,limit}` | η_ABC, η_AC, η_C (Eqs. 4.10–4.22) per sample and χ²_dof(α) beside them | `Scalars` |
//! | `diag/mismatch/<app>/isolation` | the Table 4.1 verdict, one entry per run, and the alarms | `TextLog` |
//!
//! Values are the report's; nothing is computed here.

use rerun::blueprint::{BarChartView, ContainerLike, Grid, TextLogView, TimeSeriesView, Vertical};
use rerun::components::TextLogLevel;
use rerun::{BarChart, EntityPath, TextLog};

use super::layout::ViewExtra;
use super::paths::{self, child, mismatch as mpaths, validation as vpaths};
use super::stream::rerun_err;
use super::{EntityKind, RerunSink};
use crate::diag::alarm::{AlarmInterval, Series};
use crate::diag::mismatch::Isolation;
use crate::diag::mismatch::app::AppMismatch;
use crate::diag::validation::loops::ValidationReport;
use crate::error::Result;
use crate::frame::{TagFrame, human_duration, rfc3339};

/// What the validation tab shows.
#[derive(Debug, Clone, Default)]
pub(super) struct ValidationLayout {
    /// Per loop: (divergence algorithms, robust propositions, fm).
    pub loops: Vec<(String, Vec<u8>, Vec<String>, bool)>,
    /// Applications with parity-space findings, and their computed indices.
    pub apps: Vec<(String, Vec<&'static str>)>,
}

impl RerunSink {
    fn alarm_logs(&mut self, frame: &TagFrame, what: &str, alarms: &[AlarmInterval]) -> Result<()> {
        for a in alarms {
            self.at_sample(frame, a.start_sample);
            let text = format!(
                "{what}: alarm {} – {} ({})",
                rfc3339(frame.time_ns(a.start_sample)),
                rfc3339(frame.time_ns(a.end_sample)),
                human_duration(a.len() as f64 * frame.period_secs())
            );
            self.rec.log(vpaths::alarms(), &TextLog::new(text).with_level(TextLogLevel::WARN)).map_err(rerun_err)?;
            self.count(&vpaths::alarms(), EntityKind::TextLog, 1);
        }
        Ok(())
    }

    /// Draw a [`ValidationReport`] (module docs list the paths).
    ///
    /// # Errors
    /// [`crate::Error::Rerun`] when the recording refuses the data.
    pub(super) fn log_validation(&mut self, frame: &TagFrame, report: &ValidationReport) -> Result<()> {
        // Callable once per batch of loops (replay streams them): a loop
        // drawn again replaces its layout entry, the others stay in order.
        let mut layout = self.val_layout.take().unwrap_or_default();
        layout.loops.retain(|(n, ..)| !report.loops.iter().any(|l| &l.loop_name == n));
        let series = |s: &[Series], name: &str| s.iter().find(|x| x.name == name).map(|x| x.values.clone());
        for l in &report.loops {
            let name = l.loop_name.as_str();
            let mut algs = Vec::new();
            if let Some(d) = &l.divergence {
                for a in &d.algorithms {
                    let stat_name = if a.algorithm == 1 { "eta" } else { "mu" };
                    let root = vpaths::divergence(name, a.algorithm);
                    let p_stat = child(&root, vpaths::STATISTIC);
                    let p_cusum = child(&root, vpaths::CUSUM);
                    let p_limit = child(&root, vpaths::LIMIT);
                    self.line_style(&p_stat, if a.algorithm == 1 { "η_t" } else { "μ_t" }, [150, 150, 150], 1.0)?;
                    self.line_style(&p_cusum, "CUSUM s_L", [31, 119, 180], 1.5)?;
                    self.line_style(&p_limit, "H", [214, 39, 40], 1.5)?;
                    if let Some(v) = series(&a.series, stat_name) {
                        self.send_series(frame, &p_stat, &v, |i| i)?;
                    }
                    if let Some(v) = series(&a.series, "cusum") {
                        self.send_series(frame, &p_cusum, &v, |i| i)?;
                    }
                    if let Some(v) = series(&a.series, "limit") {
                        self.send_series(frame, &p_limit, &v, |i| i)?;
                    }
                    self.alarm_logs(frame, &format!("{name} divergence algorithm {}", a.algorithm), &a.alarms)?;
                    algs.push(a.algorithm);
                }
            }
            let mut props = Vec::new();
            if let Some(rb) = &l.robust {
                for p in &rb.propositions {
                    let root = vpaths::robust(name, p.method);
                    let p_worst = child(&root, vpaths::WORST);
                    let p_limit = child(&root, vpaths::LIMIT);
                    let p_spec = child(&root, vpaths::SPECTRUM);
                    self.line_style(&p_worst, "largest test value", [31, 119, 180], 1.5)?;
                    self.line_style(&p_limit, "limit 1", [214, 39, 40], 1.5)?;
                    let worst: Vec<Option<f64>> = p.windows.iter().map(|w| w.worst_value).collect();
                    let ends: Vec<usize> = p.windows.iter().map(|w| w.end_sample).collect();
                    self.send_series(frame, &p_worst, &worst, |i| ends[i])?;
                    let limit: Vec<Option<f64>> = p.windows.iter().map(|_| Some(p.limit)).collect();
                    self.send_series(frame, &p_limit, &limit, |i| ends[i])?;
                    for w in &p.windows {
                        self.at_sample(frame, w.end_sample.min(frame.len.saturating_sub(1)));
                        let bars: Vec<f64> = w.test_values.iter().map(|v| v.filter(|x| x.is_finite()).unwrap_or(0.0)).collect();
                        if bars.is_empty() {
                            continue;
                        }
                        let df = if p.frequencies.len() > 1 { p.frequencies[1] - p.frequencies[0] } else { 1.0 };
                        let chart = BarChart::new(bars.as_slice()).with_abscissa(p.frequencies.as_slice()).with_widths([df as f32]);
                        self.rec.log(p_spec.clone(), &chart).map_err(rerun_err)?;
                        self.count(&p_spec, EntityKind::BarChart, bars.len());
                    }
                    self.alarm_logs(frame, &format!("{name} {}", p.method.replace('_', " ")), &p.alarms)?;
                    props.push(p.method.to_string());
                }
            }
            let mut has_fm = false;
            if let Some(fm) = &l.fm {
                has_fm = true;
                let ends: Vec<usize> = fm.windows.iter().map(|w| w.end_sample).collect();
                let root = vpaths::fm(name);
                let p_fm = child(&root, vpaths::FM);
                let p_rmqi = child(&root, vpaths::RMQI);
                self.line_style(&p_fm, "FM", [31, 119, 180], 1.5)?;
                self.line_style(&p_rmqi, "RMQI", [44, 160, 44], 1.5)?;
                let fmv: Vec<Option<f64>> = fm.windows.iter().map(|w| w.fm).collect();
                let rq: Vec<Option<f64>> = fm.windows.iter().map(|w| w.rmqi).collect();
                self.send_series(frame, &p_fm, &fmv, |i| ends[i])?;
                self.send_series(frame, &p_rmqi, &rq, |i| ends[i])?;
                if let Some(limit) = fm.limit {
                    let p_limit = child(&root, vpaths::LIMIT);
                    let label = match fm.limit_on {
                        Some("rmqi") => "RMQI limit".to_string(),
                        Some(x) => format!("{} limit", x.to_uppercase()),
                        None => "limit".to_string(),
                    };
                    self.line_style(&p_limit, &label, [214, 39, 40], 1.5)?;
                    let lim: Vec<Option<f64>> = fm.windows.iter().map(|_| Some(limit)).collect();
                    self.send_series(frame, &p_limit, &lim, |i| ends[i])?;
                }
                if !fm.inv_g_delta.is_empty() {
                    let p_inv = child(&root, vpaths::INV_G_DELTA);
                    let df = if fm.frequencies.len() > 1 { fm.frequencies[1] - fm.frequencies[0] } else { 1.0 };
                    let chart = BarChart::new(fm.inv_g_delta.as_slice()).with_abscissa(fm.frequencies.as_slice()).with_widths([df as f32]);
                    self.rec.log_static(p_inv.clone(), &chart).map_err(rerun_err)?;
                    self.count(&p_inv, EntityKind::BarChart, fm.inv_g_delta.len());
                }
                if !fm.t_delta_m.is_empty() {
                    let p_t = child(&root, vpaths::T_DELTA_M);
                    let df = if fm.frequencies.len() > 1 { fm.frequencies[1] - fm.frequencies[0] } else { 1.0 };
                    let chart = BarChart::new(fm.t_delta_m.as_slice()).with_abscissa(fm.frequencies.as_slice()).with_widths([df as f32]);
                    self.rec.log_static(p_t.clone(), &chart).map_err(rerun_err)?;
                    self.count(&p_t, EntityKind::BarChart, fm.t_delta_m.len());
                }
                self.alarm_logs(frame, &format!("{name} FM"), &fm.alarms)?;
            }
            layout.loops.push((l.loop_name.clone(), algs, props, has_fm));
        }
        self.val_layout = Some(layout);
        Ok(())
    }

    /// Draw the parity-space findings of one application (module docs).
    ///
    /// # Errors
    /// [`crate::Error::Rerun`] when the recording refuses the data.
    pub(super) fn log_mismatch(&mut self, frame: &TagFrame, r: &AppMismatch) -> Result<()> {
        let app = r.app.as_str();
        let mut shown = Vec::new();
        for ix in &r.report.indices {
            if ix.not_computable.is_some() {
                continue;
            }
            let name = ix.index.as_str();
            let label = match name {
                "eta_abc" => "η_ABC",
                "eta_ac" => "η_AC",
                _ => "η_C",
            };
            let root = mpaths::index(app, name);
            let p_val = child(&root, mpaths::VALUE);
            self.line_style(&p_val, label, [31, 119, 180], 1.0)?;
            self.send_series(frame, &p_val, &ix.series.values, |i| i)?;
            if let Some(limit) = ix.limit {
                let p_lim = child(&root, mpaths::LIMIT);
                self.line_style(&p_lim, &format!("χ²_{}(α)", ix.dof), [214, 39, 40], 1.5)?;
                let first = ix.first_sample.unwrap_or(0);
                let lim: Vec<Option<f64>> = (0..frame.len).map(|k| (k >= first).then_some(limit)).collect();
                self.send_series(frame, &p_lim, &lim, |i| i)?;
            }
            let p_iso = mpaths::isolation(app);
            for a in &ix.alarms {
                self.at_sample(frame, a.start_sample);
                let text = format!(
                    "{app}: {label} above its limit {} – {} ({})",
                    rfc3339(frame.time_ns(a.start_sample)),
                    rfc3339(frame.time_ns(a.end_sample)),
                    human_duration(a.len() as f64 * frame.period_secs())
                );
                self.rec.log(p_iso.clone(), &TextLog::new(text).with_level(TextLogLevel::WARN)).map_err(rerun_err)?;
                self.count(&p_iso, EntityKind::TextLog, 1);
            }
            shown.push(name);
        }
        // One entry per η_ABC alarm with Table 4.1 over it (the per-sample
        // verdicts flicker as η_AC crosses its limit; they are in the JSON).
        let p_iso = mpaths::isolation(app);
        for e in &r.report.episodes {
            self.at_sample(frame, e.start_sample);
            let level = if e.matrices == Isolation::None { TextLogLevel::INFO } else { TextLogLevel::WARN };
            let text = format!(
                "{app}: mismatch in {} (Table 4.1 over the η_ABC alarm {} – {})",
                e.matrices.label(),
                rfc3339(frame.time_ns(e.start_sample)),
                rfc3339(frame.time_ns(e.end_sample))
            );
            self.rec.log(p_iso.clone(), &TextLog::new(text).with_level(level)).map_err(rerun_err)?;
            self.count(&p_iso, EntityKind::TextLog, 1);
        }
        let layout = self.val_layout.get_or_insert_with(ValidationLayout::default);
        layout.apps.retain(|(a, _)| a != app);
        layout.apps.push((app.to_string(), shown));
        Ok(())
    }

    /// The validation tab.
    pub(super) fn validation_views(&self, plots: &mut Vec<(EntityPath, ViewExtra)>) -> Option<ContainerLike> {
        let l = self.val_layout.as_ref()?;
        let (mut rows, mut shares): (Vec<ContainerLike>, Vec<f32>) = (Vec::new(), Vec::new());
        if !l.loops.is_empty() {
            // The log is a list; the plots need the height.
            rows.push(TextLogView::new("Validation alarms").with_origin(vpaths::alarms()).into());
            shares.push(1.0);
        }
        let mut plot = |v: TimeSeriesView| -> ContainerLike {
            let c = ContainerLike::from(v);
            if let ContainerLike::View(v) = &c {
                plots.push((v.blueprint_path(), ViewExtra::Plot { legend: true }));
            }
            c
        };
        for (name, algs, props, fm) in &l.loops {
            let mut views: Vec<ContainerLike> = Vec::new();
            for a in algs {
                views.push(plot(
                    TimeSeriesView::new(format!("{name}: divergence algorithm {a}, CUSUM vs H"))
                        .with_origin(vpaths::divergence(name, *a))
                        .with_contents([paths::include_child(vpaths::CUSUM), paths::include_child(vpaths::LIMIT)]),
                ));
            }
            for p in props {
                views.push(plot(
                    TimeSeriesView::new(format!("{name}: {} (largest test value per window)", p.replace('_', " ")))
                        .with_origin(vpaths::robust(name, p))
                        .with_contents([paths::include_child(vpaths::WORST), paths::include_child(vpaths::LIMIT)]),
                ));
            }
            if *fm {
                views.push(plot(
                    TimeSeriesView::new(format!("{name}: FM and RMQI per window"))
                        .with_origin(vpaths::fm(name))
                        .with_contents([vpaths::FM, vpaths::RMQI, vpaths::LIMIT].map(paths::include_child)),
                ));
                views.push(
                    BarChartView::new(format!("{name}: |T̂Δm| vs cycles/sample (Eq. 6.38; below 1 is robustly stable)"))
                        .with_origin(child(&vpaths::fm(name), vpaths::T_DELTA_M))
                        .into(),
                );
            }
            if !views.is_empty() {
                let cols = views.len().clamp(1, 4) as u32;
                shares.push(1.5 * views.len().div_ceil(cols as usize) as f32);
                rows.push(Grid::new(views).with_grid_columns(cols).into());
            }
        }
        for (app, indices) in &l.apps {
            let mut views: Vec<ContainerLike> = Vec::new();
            for ix in indices {
                let label = match *ix {
                    "eta_abc" => "η_ABC (A, B or C)",
                    "eta_ac" => "η_AC (A or C)",
                    _ => "η_C (C)",
                };
                views.push(plot(
                    TimeSeriesView::new(format!("{app}: {label} vs its χ² limit"))
                        .with_origin(mpaths::index(app, ix))
                        .with_contents([paths::include_child(mpaths::VALUE), paths::include_child(mpaths::LIMIT)]),
                ));
            }
            views.push(TextLogView::new(format!("{app}: isolation (Table 4.1)")).with_origin(mpaths::isolation(app)).into());
            shares.push(1.5 * views.len().div_ceil(2) as f32);
            rows.push(Grid::new(views).with_grid_columns(2).into());
        }
        Some(Vertical::new(rows).with_row_shares(shares).with_name("Validation").into())
    }
}
