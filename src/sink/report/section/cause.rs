//! Cause and effect of limit violations (§7.4.2): episodes, the incidents
//! they form, and what moved first.

use std::collections::BTreeMap;

use super::{Builder, COLS, cv_label, side_name};
use crate::diag::mpc::ViolationEpisode;
use crate::sink::report::charts::{self, EventLane};
use crate::sink::report::doc::{Block, Figure, Rich, Section, Table, Tone, b, badge, t};
use crate::sink::report::fmt::{self, NULL};
use crate::sink::report::series;
use crate::sink::report::svg::{Key, LegendItem, PALETTE, WARN};

/// Episodes listed in the cause-and-effect table (the largest, when more).
const MAX_EPISODES: usize = 30;
/// Incidents whose account is spelled out.
const MAX_INCIDENTS: usize = 8;

impl Builder<'_> {
    pub(super) fn cause(&mut self) -> Section {
        let r = self.report;
        let f = self.frame;
        let mut blocks = vec![Block::Note(vec![t(
            "CV limit-violation episodes with the MPC on, grouped into incidents (overlapping episodes). The first CV of an \
             incident to violate initiates it; a lower-ranked CV that violates after the MVs moved was given up by the MPC \
             for a more important one (§7.4.2). Movers are the LP targets and tags that moved around the incident's start.",
        )])];
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            let mut lanes: Vec<EventLane> = Vec::new();
            for cv in &app.cvs {
                let events: Vec<(f64, f64, &'static str, String)> = app
                    .episodes
                    .iter()
                    .filter(|e| e.cv == cv.name)
                    .map(|e| {
                        let col = if e.initiating {
                            "#b71c1c"
                        } else if e.sacrificed {
                            PALETTE[4]
                        } else {
                            WARN
                        };
                        (self.t_ns(e.start_sample) as f64, self.t_ns(e.end_sample) as f64, col, e.text.clone())
                    })
                    .collect();
                if !events.is_empty() {
                    lanes.push(EventLane { label: cv_label(cv), events });
                }
            }
            let on = series::status_runs(f, &app.status_tag, 0, f.len, COLS);
            let id = self.id(&format!("episodes-{}", app.app));
            let plot = charts::lanes(
                &id,
                &format!("{} violation episodes", app.app),
                "One lane per CV with episodes over the whole log: dark red = initiating an incident, purple = sacrificed, orange = following; green band: MPC on.",
                f.start_ns as f64,
                f.time_ns(f.len) as f64,
                &lanes,
                on.as_deref(),
                &[
                    LegendItem { label: "initiating", color: "#b71c1c", key: Key::Box },
                    LegendItem { label: "sacrificed", color: PALETTE[4], key: Key::Box },
                    LegendItem { label: "following", color: WARN, key: Key::Box },
                ],
            );
            blocks.push(Block::Figure(Figure {
                plot,
                caption: vec![t(format!("{}: when each CV left its limits with the MPC on.", app.app))],
            }));
            if app.episodes.is_empty() {
                continue;
            }
            // Incident accounts.
            let mut by_incident: BTreeMap<usize, Vec<&ViolationEpisode>> = BTreeMap::new();
            for e in &app.episodes {
                by_incident.entry(e.incident).or_default().push(e);
            }
            // The largest incidents (by peak violation) when there are many,
            // in time order.
            let peak = |eps: &Vec<&ViolationEpisode>| eps.iter().map(|e| e.peak_violation_pct).fold(f64::NEG_INFINITY, f64::max);
            let mut chosen: Vec<(&usize, &Vec<&ViolationEpisode>)> = by_incident.iter().collect();
            if chosen.len() > MAX_INCIDENTS {
                chosen.sort_by(|a, b| peak(b.1).total_cmp(&peak(a.1)));
                chosen.truncate(MAX_INCIDENTS);
                chosen.sort_by_key(|(n, _)| **n);
                blocks.push(Block::Para(vec![t(format!(
                    "The {MAX_INCIDENTS} largest of {} incidents (by peak violation):",
                    by_incident.len()
                ))]));
            }
            let mut items: Vec<Rich> = Vec::new();
            for (n, eps) in chosen {
                let mut eps = eps.clone();
                eps.sort_by_key(|e| (!e.initiating, e.start_sample));
                let start = eps.iter().map(|e| e.start_sample).min().unwrap_or(0);
                let mut it = vec![b(format!("Incident {n}")), t(format!(" ({}): ", fmt::time(self.t_ns(start))))];
                it.push(t(eps.iter().map(|e| e.text.as_str()).collect::<Vec<_>>().join(" ")));
                items.push(it);
            }
            blocks.push(Block::List(items));
            let mut tab = Table::new(
                format!("{} violation episodes", app.app),
                &["Incident#", "CV", "Rank#", "Side", "Start", "Duration#", "Peak#", "Role", "Moved first (lead)"],
            );
            // The largest episodes when there are many, in time order.
            let mut shown: Vec<&ViolationEpisode> = app.episodes.iter().collect();
            if shown.len() > MAX_EPISODES {
                shown.sort_by(|a, b| b.peak_violation_pct.total_cmp(&a.peak_violation_pct));
                shown.truncate(MAX_EPISODES);
                shown.sort_by_key(|e| (e.start_sample, e.incident));
            }
            for e in shown {
                let role = if e.initiating {
                    vec![badge(Tone::Alarm, "initiating")]
                } else if e.sacrificed {
                    vec![badge(Tone::Warning, "sacrificed"), t(format!(" for {}", e.follows.as_deref().unwrap_or(NULL)))]
                } else {
                    vec![t(format!("follows {}", e.follows.as_deref().unwrap_or(NULL)))]
                };
                let movers = if e.movers.is_empty() {
                    NULL.to_string()
                } else {
                    e.movers
                        .iter()
                        .map(|m| {
                            let arrow = match m.direction.as_str() {
                                "up" => "↑",
                                "down" => "↓",
                                _ => "",
                            };
                            let lead = if m.lead_s > 0.0 {
                                format!("{} before", fmt::dur(m.lead_s))
                            } else if m.lead_s < 0.0 {
                                format!("{} after", fmt::dur(-m.lead_s))
                            } else {
                                "at the start".into()
                            };
                            format!("{}{arrow} {lead}", m.name)
                        })
                        .collect::<Vec<_>>()
                        .join("; ")
                };
                tab.row(vec![
                    vec![t(e.incident.to_string())],
                    vec![b(e.cv.clone())],
                    vec![t(e.rank.map_or_else(|| NULL.into(), |r| r.to_string()))],
                    vec![t(side_name(e.side))],
                    vec![t(fmt::time(self.t_ns(e.start_sample)))],
                    vec![t(fmt::dur(e.duration_s))],
                    vec![t(fmt::pct_plain(e.peak_violation_pct))],
                    role,
                    vec![t(movers)],
                ]);
            }
            blocks.push(Block::Table(tab));
            if app.episodes.len() > MAX_EPISODES {
                blocks.push(Block::Note(vec![t(format!(
                    "The {MAX_EPISODES} largest of {} episodes (by peak violation), in time order; all are in the JSON report.",
                    app.episodes.len()
                ))]));
            }
        }
        Section { id: "cause".into(), title: "Cause and effect".into(), blocks }
    }
}
