//! The operating periods in the recording: text events at each boundary
//! (`events/periods`, `mpc/<app>/events`), on/off and data-quality state
//! lanes (`mpc/<app>/state`, `events/quality/<tag>`), and `mpc/<app>/on`
//! from the periods when no status tag was logged.

use std::collections::BTreeMap;

use rerun::components::TextLogLevel;
use rerun::{EntityPath, StateConfiguration};

use super::columns::Rows;
use super::plan::{Group, ViewSpec};
use super::stream::rerun_err;
use super::style::{Style, colour};
use super::{EntityKind, RerunSink, paths};
use crate::error::Result;
use crate::frame::TagFrame;
use crate::segment::{Period, PeriodKind};

impl RerunSink {
    /// Write operating periods; their `start`/`end` are grid indices into
    /// `frame`.
    pub(super) fn log_periods(&mut self, frame: &TagFrame, periods: &[Period]) -> Result<()> {
        if periods.is_empty() {
            return Ok(());
        }
        let mut sorted: Vec<&Period> = periods.iter().collect();
        sorted.sort_by_key(|p| (p.start, p.end));
        let last = frame.len.saturating_sub(1);
        let at = |k: usize| k.min(last);

        // Text entries: all at events/periods, app ones also at mpc/<app>/events.
        let mut all = Vec::new();
        let mut per_app: BTreeMap<&str, Vec<(usize, String, &'static str)>> = BTreeMap::new();
        for p in &sorted {
            let (text, level) = period_text(p, frame.period_ns);
            if let Some(a) = &p.app {
                per_app.entry(a.as_str()).or_default().push((at(p.start), text.clone(), level));
            }
            all.push((at(p.start), text, level));
        }
        self.send_text(frame, &paths::periods(), &all)?;
        self.period_events = true;
        for (a, entries) in &per_app {
            self.send_text(frame, &paths::mpc_events(a), entries)?;
        }

        // State lanes: mpc/<app>/state and events/quality/<tag>.
        let mut lanes: BTreeMap<EntityPath, Vec<(usize, usize, &'static str)>> = BTreeMap::new();
        for p in &sorted {
            let (path, state) = match (p.kind, &p.app) {
                (PeriodKind::MpcOn, Some(a)) => (paths::mpc_state(a), "on"),
                (PeriodKind::MpcOff, Some(a)) => (paths::mpc_state(a), "off"),
                (PeriodKind::MpcOn | PeriodKind::MpcOff, None) => continue,
                (PeriodKind::Gap, _) => (paths::quality(p.tag.as_deref()), "gap"),
                (PeriodKind::BadData, _) => (paths::quality(p.tag.as_deref()), "bad data"),
                (PeriodKind::Flatline, _) => (paths::quality(p.tag.as_deref()), "flatline"),
            };
            lanes.entry(path).or_default().push((p.start, p.end, state));
        }
        for (path, spans) in &lanes {
            let is_mpc = spans.iter().any(|s| s.2 == "on" || s.2 == "off");
            let config = if is_mpc {
                StateConfiguration::new().with_values(["on", "off"]).with_colors([colour::ON, colour::OFF])
            } else {
                self.quality_lanes += 1;
                StateConfiguration::new().with_values(["gap", "bad data", "flatline"]).with_colors([colour::OFF, colour::BAD, colour::FLAT])
            };
            self.rec.log_static(path.clone(), &config).map_err(rerun_err)?;
            let mut changes: Vec<(usize, &str)> = Vec::new();
            for (i, &(start, end, state)) in spans.iter().enumerate() {
                changes.push((start, state));
                let next_start = spans.get(i + 1).map(|s| s.0);
                if end < frame.len && next_start != Some(end) {
                    changes.push((end, ""));
                }
            }
            changes.sort_by_key(|c| c.0); // overlapping periods of one tag
            self.send_states(frame, path, &changes)?;
            if is_mpc && !self.state_paths.contains(path) {
                self.state_paths.push(path.clone());
            }
        }

        // mpc/<app>/on as a 0/1 step from the periods when no status tag was logged.
        let mut on_spans: BTreeMap<&str, Vec<(usize, usize, f64)>> = BTreeMap::new();
        for p in &sorted {
            let v = match p.kind {
                PeriodKind::MpcOn => 1.0,
                PeriodKind::MpcOff => 0.0,
                _ => continue,
            };
            if let Some(a) = p.app.as_deref().filter(|a| !self.on_from_tag.contains(*a)) {
                on_spans.entry(a).or_default().push((p.start, p.end, v));
            }
        }
        for (a, spans) in on_spans {
            let path = paths::mpc_on(a);
            self.style(
                &path,
                &Style { name: format!("MPC {a} on (from periods)"), color: Some(colour::ON), width: 1.5, step: true, visible: true },
            )?;
            let (mut rows, mut values, mut lengths) = (Rows::default(), Vec::new(), Vec::new());
            let mut n = (0, 0);
            for (i, &(start, end, v)) in spans.iter().enumerate() {
                if start >= frame.len || end <= start {
                    continue;
                }
                for k in [start, end.min(frame.len) - 1] {
                    if rows.sample.last() != Some(&(k as i64)) {
                        rows.push(frame, k);
                        values.push(v);
                        lengths.push(1);
                        n.0 += 1;
                    }
                }
                let next_start = spans.get(i + 1).map(|s| s.0);
                if end < frame.len && next_start != Some(end) {
                    rows.push(frame, end);
                    lengths.push(0);
                    n.1 += 1;
                }
            }
            let chunks = rows.len().div_ceil(self.opts.chunk_rows);
            // Few rows (two per period): one chunk unless chunk_rows is tiny.
            while rows.len() > 0 {
                let take = rows.len().min(self.opts.chunk_rows);
                let mut part = Rows { time_ns: rows.time_ns.drain(..take).collect(), sample: rows.sample.drain(..take).collect() };
                let mut part_len: Vec<usize> = lengths.drain(..take).collect();
                let nv = part_len.iter().sum::<usize>();
                let mut part_val: Vec<f64> = values.drain(..nv).collect();
                self.send_scalars(std::slice::from_ref(&path), &mut part, &mut part_val, &mut part_len)?;
            }
            let e = self.entry(&path, EntityKind::Scalars, None);
            e.values += n.0;
            e.breaks += n.1;
            e.chunks += chunks;
            if !self.groups.iter().any(|g| g.views.iter().any(|v| v.origin == paths::mpc_root(a))) {
                self.groups.push(Group {
                    mpc: true,
                    views: vec![ViewSpec {
                        name: format!("MPC {a} · on"),
                        origin: paths::mpc_root(a),
                        children: vec![paths::role::ON.into()],
                        share: 1.0,
                        legend: false,
                    }],
                });
            }
        }
        Ok(())
    }
}

/// Human duration: `45 s`, `7 min 30 s`, `2 h 13 min`, `3 d 4 h`.
pub fn format_duration(ns: i128) -> String {
    let s = (ns.max(0) as f64 / 1e9).round() as i64;
    if s < 60 {
        format!("{s} s")
    } else if s < 3600 {
        let (m, s) = (s / 60, s % 60);
        if s > 0 && m < 10 { format!("{m} min {s} s") } else { format!("{m} min") }
    } else if s < 86_400 {
        let m = (s + 30) / 60;
        let (h, m) = (m / 60, m % 60);
        if m > 0 { format!("{h} h {m} min") } else { format!("{h} h") }
    } else {
        let h = (s + 1800) / 3600;
        let (d, h) = (h / 24, h % 24);
        if h > 0 { format!("{d} d {h} h") } else { format!("{d} d") }
    }
}

/// The text and level of a period's boundary entry.
fn period_text(p: &Period, period_ns: i64) -> (String, &'static str) {
    let dur = format_duration((p.end.saturating_sub(p.start)) as i128 * period_ns as i128);
    let app = p.app.as_deref().unwrap_or("?");
    let what = p.tag.as_deref().unwrap_or("all tags");
    match p.kind {
        PeriodKind::MpcOn => (format!("MPC {app} on ({dur})"), TextLogLevel::INFO),
        PeriodKind::MpcOff => (format!("MPC {app} off ({dur})"), TextLogLevel::INFO),
        PeriodKind::Gap => (format!("gap in {what} ({dur})"), TextLogLevel::WARN),
        PeriodKind::BadData => (format!("bad data in {what} ({dur})"), TextLogLevel::WARN),
        PeriodKind::Flatline => (format!("{what} flat-lined ({dur})"), TextLogLevel::WARN),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_like_a_person_wrote_them() {
        let s = 1_000_000_000i128;
        assert_eq!(format_duration(45 * s), "45 s");
        assert_eq!(format_duration(450 * s), "7 min 30 s");
        assert_eq!(format_duration(25 * 60 * s), "25 min");
        assert_eq!(format_duration((2 * 3600 + 13 * 60) * s), "2 h 13 min");
        assert_eq!(format_duration(3 * 3600 * s), "3 h");
        assert_eq!(format_duration((3 * 86_400 + 4 * 3600) * s), "3 d 4 h");
    }
}
