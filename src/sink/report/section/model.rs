//! Model quality (§7.2–7.3): simulation and prediction fits (Eqs. 7.6–7.7)
//! and the model index (Eq. 7.8), whole log and per window.

use super::{Builder, k_step, verdict_badge};
use crate::diag::mpc::{AppAudit, CvStats, ModelQuality};
use crate::sink::report::charts::{self, LineSeries, WIDE, XAxis};
use crate::sink::report::doc::{Block, Figure, Rich, Section, Table, b, t};
use crate::sink::report::fmt::{self, NULL};
use crate::sink::report::svg::{Dash, PALETTE};

impl Builder<'_> {
    pub(super) fn model(&mut self) -> Section {
        let r = self.report;
        let mut blocks = Vec::new();
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            let p = app.prediction_horizon;
            blocks.push(Block::Note(vec![t(format!(
                "Fits of the plant file's models over all samples of each span, MPC on and off (Eqs. 7.6–7.7): the simulation fit \
                 (ŷ = G u), the k-step-ahead prediction fits for k = 1 … p = {p} control intervals ({} samples each), and the \
                 model index, the mean of the k-step fits and the simulation fit averaged (Eq. 7.8). A model whose fits fall fast \
                 with k and whose simulation fit is low is a bad model (§7.3.4).",
                app.samples_per_interval
            ))]));
            // Trend small multiples.
            let mut cats: Vec<String> = Vec::new();
            let step = app.step_test.as_ref();
            if step.is_some() {
                cats.push("step test".into());
            }
            cats.extend(short_labels(app.windows.iter().map(|w| w.label.as_str())));
            let mut figs = Vec::new();
            if !app.windows.is_empty() || step.is_some() {
                for cv in &app.cvs {
                    let st = step.and_then(|s| s.cvs.iter().find(|c| c.name == cv.name)).map(|c| &c.model);
                    let per_window = |g: &dyn Fn(&ModelQuality) -> Option<f64>| -> Vec<Option<f64>> {
                        let mut v = Vec::new();
                        if step.is_some() {
                            v.push(st.and_then(g));
                        }
                        v.extend(app.windows.iter().map(|w| w.cvs.iter().find(|c| c.name == cv.name).and_then(|c| g(&c.model))));
                        v
                    };
                    let series = vec![
                        LineSeries {
                            name: "simulation".into(),
                            color: PALETTE[0],
                            dash: Dash::Solid,
                            values: per_window(&|m| m.simulation_fit_pct),
                        },
                        LineSeries { name: "1-step".into(), color: PALETTE[1], dash: Dash::Solid, values: per_window(&|m| k_step(m, 1)) },
                        LineSeries {
                            name: "index".into(),
                            color: PALETTE[2],
                            dash: Dash::Dashed,
                            values: per_window(&|m| m.model_index_pct),
                        },
                    ];
                    let dom = fit_domain(series.iter().flat_map(|s| s.values.iter().flatten()));
                    let id = self.id(&format!("model-trend-{}-{}", app.app, cv.name));
                    let plot = charts::lines(
                        &id,
                        &format!("{} {} model fits per window", app.app, cv.name),
                        &format!("{}: simulation fit, 1-step prediction fit and model index in % for {}.", cv.name, cats.join(", ")),
                        &XAxis::Categories(cats.clone()),
                        &series,
                        dom,
                        " %",
                        step.map(|_| 1),
                        true,
                        360.0,
                        200.0,
                    );
                    let mut caption = vec![b(cv.name.clone()), t(" "), verdict_badge(cv.model.model_verdict)];
                    if let Some(why) = &cv.model.fit_skipped {
                        caption.push(t(format!(" {why}")));
                    }
                    figs.push(Figure { plot, caption });
                }
            }
            if !figs.is_empty() {
                blocks.push(Block::Para(vec![t(if step.is_some() {
                    "Trend per CV: at the step test, then per window (verdict for the whole log):"
                } else {
                    "Trend per CV, per window (verdict for the whole log):"
                })]));
                blocks.push(Block::Grid(figs));
            }
            // k-step curves.
            let with_fits: Vec<&CvStats> = app.cvs.iter().filter(|c| !c.model.prediction_fit_pct.is_empty()).collect();
            if !with_fits.is_empty() {
                let n = with_fits.iter().map(|c| c.model.prediction_fit_pct.len()).max().unwrap_or(1);
                let series: Vec<LineSeries> = with_fits
                    .iter()
                    .enumerate()
                    .map(|(i, c)| LineSeries {
                        name: c.name.clone(),
                        color: PALETTE[i % PALETTE.len()],
                        dash: if i >= PALETTE.len() { Dash::Dashed } else { Dash::Solid },
                        values: c.model.prediction_fit_pct.iter().map(|v| Some(*v)).collect(),
                    })
                    .collect();
                let dom = fit_domain(series.iter().flat_map(|s| s.values.iter().flatten()));
                let id = self.id(&format!("model-kstep-{}", app.app));
                let plot = charts::lines(
                    &id,
                    &format!("{} k-step prediction fits, whole log", app.app),
                    &format!("k-step-ahead prediction fit in % against k = 1 … {n} control intervals, one line per CV."),
                    &XAxis::Steps(n, format!("k, control intervals ({} samples each)", app.samples_per_interval)),
                    &series,
                    dom,
                    " %",
                    None,
                    true,
                    WIDE,
                    280.0,
                );
                blocks.push(Block::Figure(Figure {
                    plot,
                    caption: vec![t(format!(
                        "{}: k-step prediction fit over the whole log (cf. Figures 7.4–7.7); a good model degrades slowly with k.",
                        app.app
                    ))],
                }));
            }
            blocks.push(Block::Table(model_table(app)));
            let skipped: Vec<Rich> = app
                .cvs
                .iter()
                .filter_map(|c| c.model.fit_skipped.as_ref().map(|why| vec![b(c.name.clone()), t(format!(": {why}"))]))
                .collect();
            if !skipped.is_empty() {
                blocks.push(Block::Para(vec![t("Fits not computed:")]));
                blocks.push(Block::List(skipped));
            }
        }
        Section { id: "model".into(), title: "Model quality".into(), blocks }
    }
}

/// Window labels for a crowded axis: a year prefix common to all dropped
/// (`2024-W20` → `W20`, `2024-05-13` → `05-13`).
fn short_labels<'l>(labels: impl Iterator<Item = &'l str>) -> Vec<String> {
    let labels: Vec<&str> = labels.collect();
    let prefix = labels.first().and_then(|l| l.get(..5)).filter(|p| p.ends_with('-') && p[..4].chars().all(|c| c.is_ascii_digit()));
    match prefix {
        Some(p) if labels.iter().all(|l| l.starts_with(p) && l.len() > 5) => labels.iter().map(|l| l[5..].to_string()).collect(),
        _ => labels.iter().map(|l| l.to_string()).collect(),
    }
}

fn model_table(app: &AppAudit) -> Table {
    let p = app.prediction_horizon;
    let step = app.step_test.as_ref();
    let p_head = format!("{p}-step fit#");
    let mut head = vec!["CV", "Simulation fit#", "1-step fit#", p_head.as_str(), "Model index#", "Verdict", "Noise model", "Fit samples#"];
    if step.is_some() {
        head.extend(["Step test: simulation#", "Step test: index#"]);
    }
    let mut tab = Table::new(format!("{} model quality, whole log (cf. Tables 7.4–7.6)", app.app), &head);
    for c in &app.cvs {
        let m = &c.model;
        let mut row = vec![
            vec![b(c.name.clone())],
            vec![t(fmt::pct(m.simulation_fit_pct))],
            vec![t(fmt::pct(k_step(m, 1)))],
            vec![t(fmt::pct(m.prediction_fit_pct.last().copied()))],
            vec![t(fmt::pct(m.model_index_pct))],
            vec![verdict_badge(m.model_verdict)],
            vec![t(m.noise_model.clone().unwrap_or_else(|| NULL.into()))],
            vec![t(fmt::int(m.fit_samples))],
        ];
        if let Some(s) = step {
            let sm = s.cvs.iter().find(|x| x.name == c.name).map(|x| &x.model);
            row.push(vec![t(fmt::pct(sm.and_then(|m| m.simulation_fit_pct)))]);
            row.push(vec![t(fmt::pct(sm.and_then(|m| m.model_index_pct)))]);
        }
        tab.row(row);
    }
    tab
}

/// The fits' value axis: 0–100 %, down to the lowest fit (at most −100 %).
fn fit_domain<'v>(values: impl Iterator<Item = &'v f64>) -> (f64, f64) {
    let lo = values.copied().fold(0.0f64, f64::min);
    if lo >= 0.0 { (0.0, 100.0) } else { (((lo / 25.0).floor() * 25.0).max(-100.0), 100.0) }
}
