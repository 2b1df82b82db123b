//! The regulatory layer under the MPC (§7.4.2): loop KPIs and loops alike.

use super::Builder;
use crate::sink::report::charts::{self, BarPanel, BarSeries};
use crate::sink::report::doc::{Block, Figure, Section, Table, Tone, b, badge, t};
use crate::sink::report::fmt::{self, NULL};
use crate::sink::report::svg::PALETTE;

impl Builder<'_> {
    pub(super) fn regulatory(&mut self) -> Section {
        let r = self.report;
        let mut blocks = vec![Block::Note(vec![t(
            "The PID loops under the MPC (§7.4.2): control error e = sp − pv, its standard deviation in % of the pv range \
             (over all samples, and over stretches with no set-point move — the loop alone), IAE per hour, the regularity \
             of its oscillation (> 1: a regular oscillation), valve travel and modes.",
        )])];
        if r.loops.is_empty() {
            blocks.push(Block::Para(vec![t("The plant file describes no loops.")]));
            return Section { id: "regulatory".into(), title: "Regulatory layer".into(), blocks };
        }
        let labels: Vec<String> = r.loops.iter().map(|l| l.loop_name.clone()).collect();
        let notes: Vec<String> = r
            .loops
            .iter()
            .map(|l| {
                r.alike
                    .iter()
                    .find(|a| a.worse == l.loop_name && a.flagged)
                    .map(|a| format!("worse than {} (×{})", a.better, a.error_std_ratio.map_or_else(|| NULL.into(), fmt::num_plain)))
                    .unwrap_or_default()
            })
            .collect();
        let id = self.id("regulatory");
        let plot = charts::hbars(
            &id,
            "Control error of the regulatory loops",
            "Per loop, standard deviation of the control error in % of the pv range, over all samples and over stretches with no set-point move; right: alike loops flagged.",
            &labels,
            &[BarPanel {
                title: "Control-error std, % of pv range".into(),
                unit: " %",
                series: vec![
                    BarSeries { name: "all samples".into(), color: PALETTE[0], values: r.loops.iter().map(|l| l.error_std_pct).collect() },
                    BarSeries {
                        name: "no set-point move".into(),
                        color: PALETTE[5],
                        values: r.loops.iter().map(|l| l.quiet_error_std_pct).collect(),
                    },
                ],
                at_least: (0.0, 1.0),
            }],
            &notes,
        );
        blocks.push(Block::Figure(Figure { plot, caption: vec![t("Control error per loop (cf. Figure 7.10).")] }));
        let mut tab = Table::new(
            "Regulatory loop KPIs",
            &[
                "Loop",
                "Unit",
                "Under MPC",
                "Samples#",
                "Error std#",
                "Quiet error std#",
                "IAE/h#",
                "Osc. index#",
                "Osc. period#",
                "Valve travel/day#",
                "Manual#",
                "Auto#",
                "Cascade#",
                "Valve stiction",
            ],
        );
        for l in &r.loops {
            tab.row(vec![
                vec![b(l.loop_name.clone())],
                vec![t(l.unit.clone().unwrap_or_else(|| NULL.into()))],
                vec![t(l.under_mpc.clone().unwrap_or_else(|| NULL.into()))],
                vec![t(fmt::int(l.samples))],
                vec![t(fmt::pct(l.error_std_pct))],
                vec![t(fmt::pct(l.quiet_error_std_pct))],
                vec![t(fmt::num(l.iae_per_hour))],
                vec![t(fmt::num(l.oscillation_index))],
                vec![t(l.oscillation_period_s.map_or_else(|| NULL.into(), fmt::dur))],
                vec![t(fmt::pct(l.valve_travel_pct_per_day))],
                vec![t(fmt::pct(l.manual_pct))],
                vec![t(fmt::pct(l.auto_pct))],
                vec![t(fmt::pct(l.cascade_pct))],
                vec![t(stiction_cell(l))],
            ]);
        }
        blocks.push(Block::Table(tab));
        if !r.alike.is_empty() {
            blocks.push(Block::Heading("Loops that should behave alike".into()));
            let mut tab =
                Table::new("Alike loops compared", &["Worse", "Better", "Error std ratio#", "Valve travel ratio#", "Flagged", "Reading"]);
            for a in &r.alike {
                tab.row(vec![
                    vec![b(a.worse.clone())],
                    vec![t(a.better.clone())],
                    vec![t(a.error_std_ratio.map_or_else(|| NULL.into(), |v| format!("×{}", fmt::num_plain(v))))],
                    vec![t(a.valve_travel_ratio.map_or_else(|| NULL.into(), |v| format!("×{}", fmt::num_plain(v))))],
                    vec![if a.flagged { badge(Tone::Alarm, "yes") } else { t("no") }],
                    vec![t(a.text.clone())],
                ]);
            }
            blocks.push(Block::Table(tab));
        }
        Section { id: "regulatory".into(), title: "Regulatory layer".into(), blocks }
    }
}

/// "stiction likely (P 0.91; S 2.1 %, J 1.0 %)", or the null mark.
fn stiction_cell(l: &crate::diag::mpc::LoopKpis) -> String {
    let Some(v) = l.stiction else { return NULL.into() };
    let mut s = format!("{} (P {}", v.words(), l.stiction_probability.map_or_else(|| NULL.into(), |p| format!("{p:.2}")));
    if let (Some(a), Some(b)) = (l.stiction_s_pct, l.stiction_j_pct) {
        s.push_str(&format!("; S {} %, J {} %", fmt::num_plain(a), fmt::num_plain(b)));
    }
    s.push(')');
    s
}
