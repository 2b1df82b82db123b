//! Variance with the MPC on and off (Table 7.15).

use super::Builder;
use crate::sink::report::charts::{self, BarPanel, BarSeries};
use crate::sink::report::doc::{Block, Figure, Section, Table, b, code, t};
use crate::sink::report::fmt;
use crate::sink::report::svg::PALETTE;

impl Builder<'_> {
    pub(super) fn variance(&mut self) -> Section {
        let r = self.report;
        let mut blocks = vec![Block::Note(vec![t(
            "Variance reduction 100 (1 − σ²on / σ²off) per CV: from the variances of all MPC-on and all MPC-off samples, each \
             about its own mean (Table 7.15), and on equal footing from blocks of equal length, each about its own mean, so \
             neither the length of the periods nor operating-point moves between them decide. It needs MPC-off data.",
        )])];
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            let labels: Vec<String> = app.cvs.iter().map(|c| c.name.clone()).collect();
            let notes: Vec<String> =
                app.cvs.iter().map(|c| format!("on {} · off {} samples", fmt::int(c.on_samples), fmt::int(c.off_samples))).collect();
            let id = self.id(&format!("variance-{}", app.app));
            let plot = charts::hbars(
                &id,
                &format!("{} variance reduction with the MPC on", app.app),
                "Per CV, variance reduction in % (all samples and equal blocks); right: MPC-on and MPC-off samples used.",
                &labels,
                &[BarPanel {
                    title: "Variance reduction, %".into(),
                    unit: " %",
                    series: vec![
                        BarSeries {
                            name: "all samples (Table 7.15)".into(),
                            color: PALETTE[2],
                            values: app.cvs.iter().map(|c| c.variance_reduction_pct).collect(),
                        },
                        BarSeries {
                            name: "equal blocks".into(),
                            color: "#9ccfb4",
                            values: app.cvs.iter().map(|c| c.variance_reduction_blocked_pct).collect(),
                        },
                    ],
                    at_least: (0.0, 10.0),
                }],
                &notes,
            );
            blocks.push(Block::Figure(Figure { plot, caption: vec![t(format!("{}: variance with the MPC on against off.", app.app))] }));
            let mut tab = Table::new(
                format!("{} variance on vs off", app.app),
                &[
                    "CV",
                    "Tag",
                    "Mean on#",
                    "Mean off#",
                    "Var. on#",
                    "Var. off#",
                    "Reduction#",
                    "Block var. on#",
                    "Block var. off#",
                    "Reduction (blocks)#",
                    "On samples#",
                    "Off samples#",
                ],
            );
            for c in &app.cvs {
                tab.row(vec![
                    vec![b(c.name.clone())],
                    vec![code(c.tag.clone())],
                    vec![t(fmt::num(c.mean_on))],
                    vec![t(fmt::num(c.mean_off))],
                    vec![t(fmt::num(c.variance_on))],
                    vec![t(fmt::num(c.variance_off))],
                    vec![t(fmt::pct(c.variance_reduction_pct))],
                    vec![t(fmt::num(c.variance_on_blocked))],
                    vec![t(fmt::num(c.variance_off_blocked))],
                    vec![t(fmt::pct(c.variance_reduction_blocked_pct))],
                    vec![t(fmt::int(c.on_samples))],
                    vec![t(fmt::int(c.off_samples))],
                ]);
            }
            blocks.push(Block::Table(tab));
        }
        Section { id: "variance".into(), title: "Variance on vs off".into(), blocks }
    }
}
