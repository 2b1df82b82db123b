//! The one-screen summary: service factor and longest on stretch per
//! application, the findings, the worst CVs, MVs stuck at limits, bad
//! models, root causes and re-identified model changes.

use std::collections::BTreeMap;

use super::{Builder, cost_name, cv_label, grade_letter, grade_tone, k_step, sev_name, sev_tone, verdict_badge, violated, worst_order};
use crate::diag::mpc::{ModelVerdict, Severity, ViolationEpisode};
use crate::plant::CostAction;
use crate::sink::report::doc::{Block, Card, Panel, Rich, Section, Span, Tone, b, badge, t};
use crate::sink::report::fmt::{self, NULL};

/// Findings listed in the summary.
const SUMMARY_FINDINGS: usize = 7;

impl Builder<'_> {
    pub(super) fn summary(&mut self) -> Section {
        let r = self.report;
        let mut blocks = Vec::new();
        let mut cards = Vec::new();
        let worst_finding = |topic: &[&str], app: Option<&str>| {
            r.findings
                .iter()
                .filter(|f| topic.contains(&f.topic.as_str()) && (app.is_none() || f.app.as_deref() == app))
                .map(|f| f.severity)
                .min()
        };
        for app in &r.apps {
            let tone = match worst_finding(&["service"], Some(&app.app)) {
                Some(Severity::Alarm) => Tone::Alarm,
                Some(Severity::Warning) => Tone::Warning,
                _ => Tone::Good,
            };
            cards.push(Card {
                label: format!("{} service factor", app.app),
                value: fmt::pct_plain(app.service_factor_pct),
                sub: vec![t(format!("longest on stretch {}", fmt::dur(app.longest_on_s)))],
                tone,
            });
        }
        let count = |s: Severity| r.findings.iter().filter(|f| f.severity == s).count();
        let (na, nw, ni) = (count(Severity::Alarm), count(Severity::Warning), count(Severity::Info));
        cards.push(Card {
            label: "Findings".into(),
            value: format!("{na} alarm{}", if na == 1 { "" } else { "s" }),
            sub: vec![t(format!("{nw} warning{} · {ni} note{}", if nw == 1 { "" } else { "s" }, if ni == 1 { "" } else { "s" }))],
            tone: if na > 0 {
                Tone::Alarm
            } else if nw > 0 {
                Tone::Warning
            } else {
                Tone::Good
            },
        });
        for app in &r.apps {
            let mut incidents: Vec<usize> = app.episodes.iter().map(|e| e.incident).collect();
            incidents.sort_unstable();
            incidents.dedup();
            let n_cv = app.cvs.iter().filter(|c| violated(c)).count();
            cards.push(Card {
                label: format!("{} violation incidents", app.app),
                value: incidents.len().to_string(),
                sub: vec![t(format!("{n_cv} of {} CVs out of limits with MPC on", app.cvs.len()))],
                tone: match worst_finding(&["violation", "cause"], Some(&app.app)) {
                    Some(Severity::Alarm) => Tone::Alarm,
                    Some(Severity::Warning) => Tone::Warning,
                    _ if incidents.is_empty() => Tone::Good,
                    _ => Tone::Neutral,
                },
            });
            // Bad over the whole log or in any window, as the findings count
            // them; alarm when that includes the whole log or the latest
            // window (the trend's end is what matters now).
            let is_bad = |q: &crate::diag::mpc::ModelQuality| q.model_verdict == Some(ModelVerdict::BadModel);
            let latest = app.windows.last();
            let (mut bad, mut bad_now) = (0, 0);
            for (i, cv) in app.cvs.iter().enumerate() {
                let now = is_bad(&cv.model) || latest.is_some_and(|w| is_bad(&w.cvs[i].model));
                bad += usize::from(now || app.windows.iter().any(|w| is_bad(&w.cvs[i].model)));
                bad_now += usize::from(now);
            }
            let rated = app.cvs.iter().filter(|c| c.model.model_verdict.is_some()).count();
            cards.push(Card {
                label: format!("{} bad models", app.app),
                value: format!("{bad} of {rated}"),
                sub: vec![t(format!(
                    "CVs whose model reads bad, whole log or any window (§7.3.4); {bad_now} in the whole log or latest window"
                ))],
                tone: match (bad_now, bad) {
                    (0, 0) => Tone::Good,
                    (0, _) => Tone::Warning,
                    _ => Tone::Alarm,
                },
            });
        }
        if let Some(o) = &r.oscillation {
            let f: Vec<_> = o.diagnosis.iter().filter(|d| !d.is_harmonic()).collect();
            let causes: Vec<&str> = f.iter().filter_map(|d| d.root_cause.as_deref()).collect();
            cards.push(Card {
                label: "Plant-wide oscillations".into(),
                value: f.len().to_string(),
                sub: vec![t(match (f.len(), causes.is_empty()) {
                    (0, _) => format!("none in {} analysis window{}", o.windows.len(), if o.windows.len() == 1 { "" } else { "s" }),
                    (_, true) => "root cause not determined".into(),
                    _ => format!("root cause{} {}", if causes.len() == 1 { "" } else { "s" }, causes.join(", ")),
                })],
                tone: match worst_finding(&["oscillation"], None) {
                    Some(Severity::Alarm | Severity::Warning) => Tone::Warning,
                    _ if f.is_empty() => Tone::Good,
                    _ => Tone::Neutral,
                },
            });
        }
        blocks.push(Block::Cards(cards));

        // Key findings.
        let mut items: Vec<Rich> = Vec::new();
        for f in r.findings.iter().filter(|f| f.severity != Severity::Info).take(SUMMARY_FINDINGS) {
            let mut it = vec![badge(sev_tone(f.severity), sev_name(f.severity))];
            if let Some(a) = f.app.as_ref().filter(|_| self.multi) {
                it.push(t(format!("{a} ")));
            }
            it.push(t(" "));
            // Findings often name their subject first: bold it there
            // rather than repeat it.
            match f.text.strip_prefix(f.subject.as_str()) {
                Some(rest) if !f.subject.is_empty() => {
                    it.push(b(f.subject.clone()));
                    it.push(t(rest.to_string()));
                }
                _ => {
                    it.push(b(f.subject.clone()));
                    it.push(t(format!(" — {}", f.text)));
                }
            }
            items.push(it);
        }
        let shown = items.len();
        blocks.push(Block::Heading("Key findings".into()));
        if items.is_empty() {
            blocks.push(Block::Para(vec![t("No alarm and no warning.")]));
        } else {
            blocks.push(Block::List(items));
        }
        if r.findings.len() > shown {
            blocks.push(Block::Note(vec![
                t(format!("{} more in ", r.findings.len() - shown)),
                Span::Link("findings".into(), "all findings".into()),
                t("."),
            ]));
        }

        // Panels.
        let mut worst = Vec::new();
        let mut stuck = Vec::new();
        let mut bad = Vec::new();
        let mut causes = Vec::new();
        let mut changes = Vec::new();
        for app in &r.apps {
            for cv in worst_order(&app.cvs).into_iter().filter(|c| violated(c)).take(3) {
                let mut it = self.app_prefix(&app.app);
                it.extend([
                    b(cv_label(cv)),
                    t(format!(
                        ": peak {} of range, out of limits {} of MPC-on time",
                        fmt::pct(cv.peak_violation_pct),
                        fmt::pct(cv.out_of_limits_pct)
                    )),
                ]);
                worst.push(it);
            }
            for mv in app.mvs.iter().filter(|m| m.stuck_at_limit) {
                let (side, v) = match mv.cost_action {
                    CostAction::Maximize => ("high", mv.high_limit_activation_pct),
                    CostAction::Minimize => ("low", mv.low_limit_activation_pct),
                    CostAction::None => {
                        if mv.high_limit_activation_pct.unwrap_or(0.0) >= mv.low_limit_activation_pct.unwrap_or(0.0) {
                            ("high", mv.high_limit_activation_pct)
                        } else {
                            ("low", mv.low_limit_activation_pct)
                        }
                    }
                };
                let mut it = self.app_prefix(&app.app);
                it.extend([
                    b(mv.name.clone()),
                    t(format!(" ({}): at its {side} limit {} of MPC-on time", cost_name(mv.cost_action), fmt::pct(v))),
                ]);
                stuck.push(it);
            }
            let model_subjects: Vec<&str> = r
                .findings
                .iter()
                .filter(|f| f.topic == "model" && f.app.as_deref() == Some(app.app.as_str()) && f.severity != Severity::Info)
                .map(|f| f.subject.as_str())
                .collect();
            for (i, cv) in app.cvs.iter().enumerate().filter(|(i, c)| {
                c.model.model_verdict == Some(ModelVerdict::BadModel)
                    || app.windows.last().is_some_and(|w| w.cvs[*i].model.model_verdict == Some(ModelVerdict::BadModel))
                    || model_subjects.contains(&c.name.as_str())
            }) {
                // The latest window's fits when there is one: the state the plant is in now.
                let (label, q) = match app.windows.last() {
                    Some(w) => (format!(" in {}", w.label), &w.cvs[i].model),
                    None => (String::new(), &cv.model),
                };
                let mut it = self.app_prefix(&app.app);
                it.extend([
                    b(cv.name.clone()),
                    t(format!(
                        "{label}: model index {}, simulation fit {}, 1-step fit {} ",
                        fmt::pct(q.model_index_pct),
                        fmt::pct(q.simulation_fit_pct),
                        fmt::pct(k_step(q, 1))
                    )),
                    verdict_badge(q.model_verdict),
                ]);
                bad.push(it);
            }
            // Root causes: who starts the incidents.
            let mut incidents: BTreeMap<usize, Option<&ViolationEpisode>> = BTreeMap::new();
            for e in &app.episodes {
                let slot = incidents.entry(e.incident).or_default();
                if e.initiating && slot.is_none() {
                    *slot = Some(e);
                }
            }
            let mut starters: Vec<(&str, usize)> = Vec::new();
            for e in incidents.values().flatten() {
                match starters.iter_mut().find(|(n, _)| *n == e.cv) {
                    Some(s) => s.1 += 1,
                    None => starters.push((&e.cv, 1)),
                }
            }
            starters.sort_by_key(|s| std::cmp::Reverse(s.1));
            for (cv, n) in starters {
                let mut it = self.app_prefix(&app.app);
                it.extend([b(cv.to_string()), t(format!(" started {n} of {} violation incidents", incidents.len()))]);
                causes.push(it);
            }
            let mut sacrificed: Vec<&str> = app.episodes.iter().filter(|e| e.sacrificed).map(|e| e.cv.as_str()).collect();
            sacrificed.sort_unstable();
            sacrificed.dedup();
            if !sacrificed.is_empty() {
                let mut it = self.app_prefix(&app.app);
                it.extend([b(sacrificed.join(", ")), t(" given up by the MPC for higher-ranked CVs")]);
                causes.push(it);
            }
            for cv in &app.reident {
                for ch in cv.channels.iter().filter(|c| c.skipped.is_none() && (c.sign_change || c.gain_mismatch)) {
                    let what = if ch.sign_change { "gain sign changed" } else { "gain changed" };
                    let mut it = self.app_prefix(&app.app);
                    it.extend([
                        b(format!("{} ← {}", cv.cv, ch.input)),
                        t(format!(": {what}, {} now vs {} in the plant file ", fmt::num_plain(ch.gain), fmt::num(ch.old_gain))),
                        badge(grade_tone(ch.grade), format!("grade {}", grade_letter(ch.grade))),
                    ]);
                    changes.push(it);
                }
            }
        }
        for a in r.alike.iter().filter(|a| a.flagged) {
            causes.push(vec![
                b(a.worse.clone()),
                t(format!(
                    " controls worse than its twin {} (error std ×{})",
                    a.better,
                    a.error_std_ratio.map_or_else(|| NULL.to_string(), fmt::num_plain)
                )),
            ]);
        }
        blocks.push(Block::Panels(vec![
            Panel { title: "Worst CVs".into(), link: Some("cv-limits".into()), items: worst, empty: "No CV left its limits.".into() },
            Panel { title: "MVs stuck at limits".into(), link: Some("mv-limits".into()), items: stuck, empty: "None.".into() },
            Panel { title: "Bad models".into(), link: Some("model".into()), items: bad, empty: "None.".into() },
            Panel { title: "Root causes".into(), link: Some("cause".into()), items: causes, empty: "None found.".into() },
            Panel {
                title: "Model changes".into(),
                link: Some("reident".into()),
                items: changes,
                empty: "No sign change or gain mismatch.".into(),
            },
        ]));
        Section { id: "summary".into(), title: "Summary".into(), blocks }
    }
}
