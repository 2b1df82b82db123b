//! CV limits and violations (Tables 7.8–7.9, Figure 7.9).

use super::{Builder, COLS, cv_label, side_name, violated, worst_order};
use crate::diag::mpc::AppAudit;
use crate::plant::Objective;
use crate::sink::report::charts::{self, BarPanel, BarSeries, WIDE};
use crate::sink::report::doc::{Block, Figure, Section, Table, b, code, t};
use crate::sink::report::fmt::{self, NULL};
use crate::sink::report::svg::PALETTE;

impl Builder<'_> {
    pub(super) fn cv_limits(&mut self) -> Section {
        let r = self.report;
        let mut blocks = vec![Block::Note(vec![t(
            "Limit activation of the CV LP targets (Table 7.8) and violations of the measured CVs with the MPC on, \
             in % of each CV's operating range (Table 7.9).",
        )])];
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            let labels: Vec<String> = app.cvs.iter().map(cv_label).collect();
            let panels = vec![
                BarPanel {
                    title: "Violation, % of operating range".into(),
                    unit: " %",
                    series: vec![
                        BarSeries {
                            name: "mean (violating samples)".into(),
                            color: PALETTE[1],
                            values: app.cvs.iter().map(|c| c.average_violation_pct).collect(),
                        },
                        BarSeries {
                            name: "peak".into(),
                            color: PALETTE[3],
                            values: app.cvs.iter().map(|c| c.peak_violation_pct).collect(),
                        },
                    ],
                    at_least: (0.0, 1.0),
                },
                BarPanel {
                    title: "Share of MPC-on time".into(),
                    unit: " %",
                    series: vec![
                        BarSeries {
                            name: "measurement out of limits".into(),
                            color: PALETTE[0],
                            values: app.cvs.iter().map(|c| c.out_of_limits_pct).collect(),
                        },
                        BarSeries {
                            name: "LP target beyond limits".into(),
                            color: PALETTE[4],
                            values: app.cvs.iter().map(|c| c.lp_out_of_limits_pct).collect(),
                        },
                    ],
                    at_least: (0.0, 1.0),
                },
            ];
            let id = self.id(&format!("cv-violations-{}", app.app));
            let plot = charts::hbars(
                &id,
                &format!("{} CV limit violations", app.app),
                "Per CV: mean and peak violation in % of the operating range (left); share of MPC-on time the measurement is out of limits and the LP target beyond them (right).",
                &labels,
                &panels,
                &[],
            );
            blocks.push(Block::Figure(Figure { plot, caption: vec![t(format!("{}: CV violations with the MPC on.", app.app))] }));
            blocks.push(Block::Table(cv_table(app)));
            // The worst CV's trajectory.
            let worst = worst_order(&app.cvs).into_iter().find(|c| violated(c));
            if let (Some(cv), Some(span)) = (worst, app.longest_on) {
                let pcv = self.plant_app(&app.app).and_then(|p| p.cv.iter().find(|c| c.name == cv.name));
                let traces = self.limit_traces(
                    &cv.tag,
                    cv.lp_tag.as_deref(),
                    pcv.and_then(|c| c.high.as_ref()),
                    pcv.and_then(|c| c.low.as_ref()),
                    span.start_sample,
                    span.end_sample,
                    COLS,
                );
                if !traces.is_empty() {
                    let shade: Vec<(f64, f64, String)> = app
                        .episodes
                        .iter()
                        .filter(|e| e.cv == cv.name && e.start_sample < span.end_sample && e.end_sample > span.start_sample)
                        .map(|e| {
                            (
                                self.t_ns(e.start_sample) as f64,
                                self.t_ns(e.end_sample) as f64,
                                format!(
                                    "{} {} limit, {}, peak {}",
                                    e.cv,
                                    side_name(e.side),
                                    fmt::dur(e.duration_s),
                                    fmt::pct_plain(e.peak_violation_pct)
                                ),
                            )
                        })
                        .collect();
                    let id = self.id(&format!("cv-trajectory-{}-{}", app.app, cv.name));
                    let plot = charts::trajectory(
                        &id,
                        &format!("{} {} over the longest MPC-on stretch", app.app, cv.name),
                        &format!(
                            "{} ({}) from {}: measurement, LP target and limits; shaded: violation episodes.",
                            cv.name,
                            cv.tag,
                            self.span_text(span.start_sample, span.end_sample)
                        ),
                        self.t_ns(span.start_sample) as f64,
                        self.t_ns(span.end_sample) as f64,
                        &traces,
                        2,
                        &shade,
                        WIDE,
                        300.0,
                    );
                    blocks.push(Block::Figure(Figure {
                        plot,
                        caption: vec![
                            b(cv.name.clone()),
                            t(" "),
                            code(cv.tag.clone()),
                            t(format!(
                                ", the CV with the largest violation, over the longest MPC-on stretch ({}, {}; cf. Figure 7.9).",
                                self.span_text(span.start_sample, span.end_sample),
                                fmt::dur(app.longest_on_s)
                            )),
                        ],
                    }));
                }
            }
        }
        Section { id: "cv-limits".into(), title: "CV limits and violations".into(), blocks }
    }
}

fn cv_table(app: &AppAudit) -> Table {
    let mut tab = Table::new(
        format!("{} CV limits and violations (cf. Tables 7.8 and 7.9)", app.app),
        &[
            "CV",
            "Tag",
            "Rank#",
            "Objective",
            "LP at high#",
            "LP at low#",
            "LP beyond#",
            "Out of limits#",
            "Mean viol.#",
            "Mean viol., all on-time#",
            "Peak viol.#",
            "Range#",
        ],
    );
    for c in &app.cvs {
        tab.row(vec![
            vec![b(c.name.clone())],
            vec![code(c.tag.clone())],
            vec![t(c.rank.map_or_else(|| NULL.into(), |r| r.to_string()))],
            vec![t(objective_name(c.objective))],
            vec![t(fmt::pct(c.high_limit_activation_pct))],
            vec![t(fmt::pct(c.low_limit_activation_pct))],
            vec![t(fmt::pct(c.lp_out_of_limits_pct))],
            vec![t(fmt::pct(c.out_of_limits_pct))],
            vec![t(fmt::pct(c.average_violation_pct))],
            vec![t(fmt::pct(c.average_violation_all_pct))],
            vec![t(fmt::pct(c.peak_violation_pct))],
            vec![t(fmt::num(c.operating_range))],
        ]);
    }
    tab
}

fn objective_name(o: Objective) -> &'static str {
    match o {
        Objective::BetweenLimits => "between limits",
        Objective::HighLimit => "high limit",
        Objective::LowLimit => "low limit",
        Objective::Setpoint => "set point",
    }
}
