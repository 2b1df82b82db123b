//! Plant-wide oscillations (ch. 2–3): the oscillation analysis's diagnoses
//! over its own windows, one strip per oscillation showing the windows it is
//! found in, and a table with the root cause and its confidence.

use super::Builder;
use crate::diag::plantwide::{Confidence, Diagnosis};
use crate::sink::report::charts::{self, StatusLane, StripWords};
use crate::sink::report::doc::{Block, Figure, Section, Table, Tone, b, badge, t};
use crate::sink::report::fmt::{self, NULL};
use crate::sink::report::series::State;

const FOUND: StripWords = StripWords {
    on: "found in the window",
    off: "not found in the window",
    unknown: "window not analysed",
    longest: "first to last seen",
    missing: "no windows",
};

fn tone(c: Confidence) -> Tone {
    match c {
        Confidence::High => Tone::Alarm,
        Confidence::Medium => Tone::Warning,
        Confidence::Low => Tone::Info,
    }
}

impl Builder<'_> {
    pub(super) fn oscillation(&mut self) -> Section {
        let mut blocks = vec![Block::Note(vec![t(
            "Oscillations that run through the plant, found by the spectral envelope and its χ² test per tag (ch. 2) over \
             windows of the log, and their root cause from the loops' oscillation contribution index and the control-loop \
             digraph (ch. 3). The same analysis, over the same windows, as `forensics oscillation` and `replay`.",
        )])];
        let section = |blocks| Section { id: "oscillation".into(), title: "Plant-wide oscillations".into(), blocks };
        let Some(o) = &self.report.oscillation else {
            let why = self.report.skipped.iter().find(|s| s.what.contains("oscillation")).map(|s| s.reason.clone());
            blocks.push(Block::Para(vec![t(match why {
                Some(r) => format!("Not analysed: {r}."),
                None => "Not analysed (--no-oscillation).".into(),
            })]));
            return section(blocks);
        };
        blocks.push(Block::Para(vec![t(format!("Windows: {}.", o.windowing.reason))]));
        let fundamentals: Vec<_> = o.diagnosis.iter().filter(|d| !d.is_harmonic()).collect();
        if fundamentals.is_empty() {
            blocks.push(Block::Para(vec![t("No oscillation found in any window.")]));
            return section(blocks);
        }
        let f = self.frame;
        let (t0, t1) = (f.start_ns as f64, f.time_ns(f.len) as f64);
        // A window's span, ns, and the first to the last window that finds
        // an oscillation (its first and last seen).
        let span = |i: usize| (f.time_ns(o.windows[i].start_sample) as f64, f.time_ns(o.windows[i].end_sample) as f64);
        let seen = |d: &Diagnosis| match (d.seen_in.first(), d.seen_in.last()) {
            (Some(&a), Some(&z)) => Some((span(a).0, span(z).1)),
            _ => None,
        };
        let lanes: Vec<StatusLane> = fundamentals
            .iter()
            .map(|d| {
                // Windows overlap: the ones without it first, so that a
                // window with it is never painted over.
                let mut runs: Vec<(f64, f64, State)> =
                    (0..o.windows.len()).filter(|i| !d.seen_in.contains(i)).map(|i| (span(i).0, span(i).1, State::Off)).collect();
                runs.extend(d.seen_in.iter().map(|&i| (span(i).0, span(i).1, State::On)));
                let label = match &d.root_cause {
                    Some(rc) => format!("{} · {rc}", fmt::dur(d.period_s)),
                    None => fmt::dur(d.period_s),
                };
                StatusLane { label, runs: Some(runs), longest: seen(d) }
            })
            .collect();
        let id = self.id("oscillation-timeline");
        let plot = charts::timeline(
            &id,
            "Where each oscillation is found",
            &format!(
                "One strip per oscillation (period · root cause) from {} to {}: green where a window finds it, grey where a window \
                 does not; the bracket runs from the first to the last window that finds it.",
                fmt::time(f.start_ns),
                fmt::time(f.time_ns(f.len))
            ),
            t0,
            t1,
            &lanes,
            &[],
            &FOUND,
        );
        blocks.push(Block::Figure(Figure {
            plot,
            caption: vec![t(format!("The oscillations over the {} analysis windows (not the calendar windows).", o.windows.len()))],
        }));
        let mut tab = Table::new(
            "Plant-wide oscillations",
            &["Period#", "Found in#", "First seen", "Last seen", "Oscillating loops", "Root cause", "Confidence", "Harmonics", "Caveats"],
        );
        for d in &fundamentals {
            let harmonics = d.harmonics.iter().map(|h| format!("{}×", h.n)).collect::<Vec<_>>().join(", ");
            let cause = match (&d.root_cause, d.root_cause_confidence) {
                (Some(rc), Some(c)) => vec![b(rc.clone()), t(" "), badge(tone(c), c.name())],
                (Some(rc), None) => vec![b(rc.clone())],
                (None, _) => vec![t("not determined")],
            };
            let (first, last) = seen(d).map_or((NULL.into(), NULL.into()), |(a, z)| (fmt::time(a as i64), fmt::time(z as i64)));
            tab.row(vec![
                vec![t(fmt::dur(d.period_s))],
                vec![t(format!("{} of {}", d.windows, d.windows_analysed))],
                vec![t(first)],
                vec![t(last)],
                vec![t(if d.oscillating_loops.is_empty() { NULL.into() } else { d.oscillating_loops.join(", ") })],
                cause,
                vec![badge(tone(d.confidence), d.confidence.name())],
                vec![t(if harmonics.is_empty() { NULL.into() } else { harmonics })],
                vec![t(if d.caveats.is_empty() { NULL.into() } else { d.caveats.join(" ") })],
            ]);
        }
        blocks.push(Block::Table(tab));
        section(blocks)
    }
}
