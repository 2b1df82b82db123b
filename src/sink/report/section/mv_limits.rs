//! MV limit activation (Table 7.7): how long each MV's LP target sat at a
//! limit while the MPC was on.

use super::{Builder, cost_name};
use crate::diag::mpc::{AppAudit, MvStats};
use crate::sink::report::charts::{self, StackRow};
use crate::sink::report::doc::{Block, Figure, Rich, Section, Span, Table, Tone, b, badge, code, t};
use crate::sink::report::fmt::{self, NULL};
use crate::sink::report::svg::PALETTE;

impl Builder<'_> {
    pub(super) fn mv_limits(&mut self) -> Section {
        let r = self.report;
        let mut blocks = vec![Block::Note(vec![t(
            "Limit activation: the share of MPC-on time each MV's LP target sits at its high or low limit (Table 7.7). \
             An MV that is always at the limit its cost action pushes to has no freedom left for control (§7.4.1).",
        )])];
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            let rows: Vec<StackRow> = app
                .mvs
                .iter()
                .map(|m| StackRow {
                    label: m.name.clone(),
                    values: vec![m.low_limit_activation_pct, m.free_pct, m.high_limit_activation_pct],
                    note: format!("{}{}", cost_name(m.cost_action), if m.stuck_at_limit { " · stuck at limit" } else { "" }),
                    alert: m.stuck_at_limit,
                })
                .collect();
            let id = self.id(&format!("mv-activation-{}", app.app));
            let plot = charts::stacked_hbars(
                &id,
                &format!("{} MV limit activation", app.app),
                "Per MV, share of MPC-on time the LP target is at the low limit, free between the limits, and at the high limit; the cost action is written on the right.",
                &[("at low limit", PALETTE[0]), ("free", "#9ccfb4"), ("at high limit", PALETTE[1])],
                &rows,
            );
            blocks.push(Block::Figure(Figure {
                plot,
                caption: vec![t(format!("{}: where the MV LP targets sit while the MPC is on.", app.app))],
            }));
            blocks.push(Block::Table(mv_table(app)));
            if let Some(span) = app.longest_on {
                let papp = self.plant_app(&app.app);
                let mut figs = Vec::new();
                for mv in &app.mvs {
                    let pmv = papp.and_then(|p| p.mv.iter().find(|m| m.name == mv.name));
                    let traces = self.limit_traces(
                        &mv.tag,
                        mv.lp_tag.as_deref(),
                        pmv.and_then(|m| m.high.as_ref()),
                        pmv.and_then(|m| m.low.as_ref()),
                        span.start_sample,
                        span.end_sample,
                        420,
                    );
                    if traces.is_empty() {
                        continue;
                    }
                    let id = self.id(&format!("mv-trajectory-{}-{}", app.app, mv.name));
                    let plot = charts::trajectory(
                        &id,
                        &format!("{} {} over the longest MPC-on stretch", app.app, mv.name),
                        &format!(
                            "{} ({}) from {}: the value sent down, its LP target and its limits.",
                            mv.name,
                            mv.tag,
                            self.span_text(span.start_sample, span.end_sample)
                        ),
                        self.t_ns(span.start_sample) as f64,
                        self.t_ns(span.end_sample) as f64,
                        &traces,
                        2,
                        &[],
                        470.0,
                        210.0,
                    );
                    figs.push(Figure { plot, caption: vec![b(mv.name.clone()), t(" "), code(mv.tag.clone())] });
                }
                if !figs.is_empty() {
                    blocks.push(Block::Para(vec![t(format!(
                        "MV moves over the longest MPC-on stretch ({}; cf. Figure 7.8):",
                        self.span_text(span.start_sample, span.end_sample)
                    ))]));
                    blocks.push(Block::Grid(figs));
                }
            }
        }
        Section { id: "mv-limits".into(), title: "MV limit activation".into(), blocks }
    }
}

fn mv_table(app: &AppAudit) -> Table {
    let mut tab = Table::new(
        format!("{} MV limit activation (cf. Table 7.7)", app.app),
        &["MV", "Set-point tag", "LP target", "Cost action", "At high limit#", "At low limit#", "Free#", "Stuck", "MPC-on samples#"],
    );
    for m in &app.mvs {
        tab.row(mv_row(m));
    }
    tab
}

fn mv_row(m: &MvStats) -> Vec<Rich> {
    vec![
        vec![b(m.name.clone())],
        vec![code(m.tag.clone())],
        vec![opt_text(&m.lp_tag)],
        vec![t(cost_name(m.cost_action))],
        vec![t(fmt::pct(m.high_limit_activation_pct))],
        vec![t(fmt::pct(m.low_limit_activation_pct))],
        vec![t(fmt::pct(m.free_pct))],
        vec![if m.stuck_at_limit { badge(Tone::Alarm, "stuck") } else { t("no") }],
        vec![t(fmt::int(m.on_samples))],
    ]
}

fn opt_text(s: &Option<String>) -> Span {
    s.as_ref().map_or_else(|| t(NULL), |s| code(s.clone()))
}
