//! Re-identification from routine data (§7.7): grades, gains and step
//! responses, old against new.

use super::{Builder, grade_letter, grade_tone};
use crate::diag::mpc::Grade;
use crate::sink::report::charts;
use crate::sink::report::doc::{Block, Figure, Rich, Section, Span, Table, Tone, b, badge, code, t};
use crate::sink::report::fmt::{self, NULL};
use crate::sink::report::svg::{BAD, WARN};

impl Builder<'_> {
    pub(super) fn reident(&mut self) -> Section {
        let r = self.report;
        let mut blocks = vec![Block::Note(vec![t(
            "Models re-identified from routine operating data (§7.7, high-order ARX reduced per channel), graded A (very good) \
             to D (poor) by the error bound relative to the model's size over the control band. Grade A and B channels are \
             drawn against the plant file's model; a sign change or a gain outside the tolerated ratio is flagged. C and D \
             channels are too uncertain to draw.",
        )])];
        for app in &r.apps {
            self.app_heading(&mut blocks, app);
            if app.reident.is_empty() {
                blocks.push(Block::Para(vec![t("Re-identification was not run.")]));
                continue;
            }
            let mut tab = Table::new(
                format!("{} re-identified channels", app.app),
                &["CV", "Input", "Grade", "Relative bound#", "Gain ± 3σ#", "Plant-file gain#", "Delay#", "Flags"],
            );
            for cv in &app.reident {
                let mut head = vec![b(cv.cv.clone()), t(" "), code(cv.tag.clone())];
                match &cv.skipped {
                    Some(why) => head.push(t(format!(": not identified — {why}"))),
                    None => head.push(t(format!(": {} samples, ARX order {}.", fmt::int(cv.samples), cv.arx_order))),
                }
                blocks.push(Block::Para(head));
                let mut figs = Vec::new();
                let mut weak: Vec<Rich> = Vec::new();
                for ch in &cv.channels {
                    let mut flags: Vec<Span> = Vec::new();
                    if ch.sign_change {
                        flags.push(badge(Tone::Alarm, "sign change"));
                    }
                    if ch.gain_mismatch {
                        if !flags.is_empty() {
                            flags.push(t(" "));
                        }
                        flags.push(badge(Tone::Warning, "gain mismatch"));
                    }
                    let gain_text = match ch.old_gain {
                        Some(g) => format!("gain {}, plant file {}", fmt::gain_pm(ch.gain, ch.gain_bound), fmt::num_plain(g)),
                        None => format!("gain {}, no model in the plant file", fmt::gain_pm(ch.gain, ch.gain_bound)),
                    };
                    if let Some(why) = &ch.skipped {
                        // No model: the numbers are placeholders.
                        tab.row(vec![
                            vec![b(cv.cv.clone())],
                            vec![t(ch.input.clone())],
                            vec![badge(grade_tone(ch.grade), grade_letter(ch.grade))],
                            vec![t(NULL)],
                            vec![t(NULL)],
                            vec![t(fmt::num(ch.old_gain))],
                            vec![t(NULL)],
                            vec![t(format!("not identified: {why}"))],
                        ]);
                        weak.push(vec![
                            b(ch.input.clone()),
                            t(" "),
                            code(ch.tag.clone()),
                            t(": "),
                            badge(grade_tone(ch.grade), format!("grade {}", grade_letter(ch.grade))),
                            t(format!(" not identified — {why}.")),
                        ]);
                        continue;
                    }
                    tab.row(vec![
                        vec![b(cv.cv.clone())],
                        vec![t(ch.input.clone())],
                        vec![badge(grade_tone(ch.grade), grade_letter(ch.grade))],
                        vec![t(fmt::num_plain(ch.relative_bound))],
                        vec![t(fmt::gain_pm(ch.gain, ch.gain_bound))],
                        vec![t(fmt::num(ch.old_gain))],
                        vec![t(ch.delay.to_string())],
                        if flags.is_empty() { vec![t(NULL)] } else { flags.clone() },
                    ]);
                    if matches!(ch.grade, Grade::A | Grade::B) {
                        let id = self.id(&format!("reident-{}-{}-{}", app.app, cv.cv, ch.input));
                        let plot = charts::step_overlay(
                            &id,
                            &format!("{} ← {} step response, grade {}", cv.cv, ch.input, grade_letter(ch.grade)),
                            &format!(
                                "Unit step response of {} to {}: re-identified (solid) and plant file (dashed); {gain_text}.",
                                cv.cv, ch.input
                            ),
                            cv.period_s,
                            &ch.step,
                            ch.old_step.as_deref(),
                            (grade_letter(ch.grade), grade_color(ch.grade)),
                        );
                        let mut caption = vec![
                            b(format!("{} ← {}", cv.cv, ch.input)),
                            t(" "),
                            badge(grade_tone(ch.grade), format!("grade {}", grade_letter(ch.grade))),
                        ];
                        if !flags.is_empty() {
                            caption.push(t(" "));
                            caption.extend(flags);
                        }
                        caption.push(t(format!(" {gain_text}")));
                        figs.push(Figure { plot, caption });
                    } else {
                        weak.push(vec![
                            b(ch.input.clone()),
                            t(" "),
                            code(ch.tag.clone()),
                            t(": "),
                            badge(grade_tone(ch.grade), format!("grade {}", grade_letter(ch.grade))),
                            t(format!(" {gain_text} — not drawn.")),
                        ]);
                    }
                }
                if !figs.is_empty() {
                    blocks.push(Block::Grid(figs));
                }
                if !weak.is_empty() {
                    blocks.push(Block::List(weak));
                }
            }
            if !tab.rows.is_empty() {
                blocks.push(Block::Table(tab));
            }
        }
        Section { id: "reident".into(), title: "Re-identification".into(), blocks }
    }
}

fn grade_color(g: Grade) -> &'static str {
    match g {
        Grade::A => "#2f9e6f",
        Grade::B => "#5e9e4a",
        Grade::C => WARN,
        Grade::D => BAD,
    }
}
