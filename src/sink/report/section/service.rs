//! Service factor (§7.4): the share of time each application was on, per
//! window, with its on/off strip.

use super::{Builder, COLS};
use crate::sink::report::charts::{self, StatusLane};
use crate::sink::report::doc::{Block, Figure, Section, Table, b, code, t};
use crate::sink::report::fmt::{self, NULL};
use crate::sink::report::series;

impl Builder<'_> {
    pub(super) fn service(&mut self) -> Section {
        let r = self.report;
        let f = self.frame;
        let mut blocks = vec![Block::Note(vec![t(
            "Service factor: the share of the log with the MPC on (status tag non-zero), over the whole log and over the \
             share with a valid status (§7.4). The longest on stretch is what the trajectories below show.",
        )])];
        let mut tab = Table::new(
            "Service factor per application",
            &[
                "App",
                "Status tag",
                "Service factor#",
                "Of valid status#",
                "Longest on#",
                "Longest on stretch",
                "On samples#",
                "Off samples#",
            ],
        );
        for app in &r.apps {
            tab.row(vec![
                vec![b(app.app.clone())],
                vec![code(app.status_tag.clone())],
                vec![t(fmt::pct_plain(app.service_factor_pct))],
                vec![t(fmt::pct_plain(app.service_factor_known_pct))],
                vec![t(fmt::dur(app.longest_on_s))],
                vec![t(app.longest_on.map_or_else(|| NULL.into(), |s| self.span_text(s.start_sample, s.end_sample)))],
                vec![t(fmt::int(app.on_samples))],
                vec![t(fmt::int(app.off_samples))],
            ]);
        }
        blocks.push(Block::Table(tab));
        let lanes: Vec<StatusLane> = r
            .apps
            .iter()
            .map(|app| StatusLane {
                label: app.app.clone(),
                runs: series::status_runs(f, &app.status_tag, 0, f.len, COLS),
                longest: app.longest_on.map(|s| (self.t_ns(s.start_sample) as f64, self.t_ns(s.end_sample) as f64)),
            })
            .collect();
        let windows: Vec<(f64, String)> = r.windows.iter().map(|w| (self.t_ns(w.start_sample) as f64, w.label.clone())).collect();
        let id = self.id("service-timeline");
        let plot = charts::timeline(
            &id,
            "MPC on/off over the log",
            &format!(
                "Status strip per application from {} to {}; green = on, grey = off; the bracket under each strip marks the longest on stretch; dashed lines are window boundaries.",
                fmt::time(f.start_ns),
                fmt::time(f.time_ns(f.len))
            ),
            f.start_ns as f64,
            f.time_ns(f.len) as f64,
            &lanes,
            &windows,
            &charts::MPC_STATUS,
        );
        blocks.push(Block::Figure(Figure {
            plot,
            caption: vec![t("MPC status over the whole log; the bracket marks the longest on stretch.")],
        }));
        for app in &r.apps {
            if app.windows.is_empty() {
                continue;
            }
            self.app_heading(&mut blocks, app);
            let labels: Vec<String> = app.windows.iter().map(|w| w.label.clone()).collect();
            let values: Vec<Option<f64>> = app.windows.iter().map(|w| Some(w.service_factor_pct)).collect();
            let id = self.id(&format!("service-windows-{}", app.app));
            let plot = charts::vbars(
                &id,
                &format!("{} service factor per window", app.app),
                &format!("Bars: service factor of {} in each window; dashed line: the whole log.", app.app),
                &labels,
                &values,
                super::super::svg::ON,
                100.0,
                Some((app.service_factor_pct, "whole log")),
            );
            let fig = Block::Figure(Figure { plot, caption: vec![t(format!("{}: service factor per window.", app.app))] });
            let mut tab = Table::new(format!("{} per window", app.app), &["Window", "From", "To", "Service factor#", "Longest on#"]);
            for w in &app.windows {
                tab.row(vec![
                    vec![b(w.label.clone())],
                    vec![t(fmt::time(self.t_ns(w.start_sample)))],
                    vec![t(fmt::time(self.t_ns(w.end_sample)))],
                    vec![t(fmt::pct_plain(w.service_factor_pct))],
                    vec![t(fmt::dur(w.longest_on_s))],
                ]);
            }
            blocks.push(Block::Row(vec![fig, Block::Table(tab)]));
        }
        Section { id: "service".into(), title: "Service factor".into(), blocks }
    }
}
