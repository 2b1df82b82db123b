//! Cause and effect of CV limit violations (§7.4.2): "plot all the MV and CV
//! LP-targets in one figure and see which LP-target changes first just
//! before a limit violation occurs", as a rule.
//!
//! 1. *Episodes.* Per CV, MPC-on stretches where the measurement is beyond a
//!    limit by more than `threshold_pct` % of its operating range, lasting at
//!    least `min_episode_s`; stretches of one CV closer than `merge_gap_s`
//!    are one episode.
//! 2. *Incidents.* Episodes of all CVs that overlap (or follow within
//!    `merge_gap_s`), and start within `incident_window_s` of the first,
//!    form one incident. Its *initiating* CV is the one that violated first
//!    (ties: the more important rank).
//! 3. *Movers.* Over [t₀ − `lookback_s`, t₀ + `lookahead_s`] around the
//!    incident's first violation t₀, each MV LP target (its set point when
//!    it has none), each CV LP target and each FF measurement is watched; it
//!    *moved* at the first sample where it departs from its value at the
//!    start of that window by more than `move_pct` % of its range (the
//!    operating range, else the tag range, else the 5–95 % spread of the
//!    series). Lead time = t₀ − that sample (positive: before). The window
//!    does not reach back before the MPC came on: moves at the switch-on
//!    are the operator's handover, not a cause.
//! 4. *Sacrificed.* A CV of the incident, of lower rank than the initiating
//!    one, whose violation began after an MV moved in response (at or after
//!    t₀): the MPC gave it up to bring the more important CV back (CV3 and
//!    CV7 of the KHU).

use serde::{Deserialize, Serialize};

use super::limits::{Signal, Variable};
use super::report::{Mover, Side, ViolationEpisode};
use crate::error::{Error, Result};
use crate::frame::human_duration;

/// Options of the cause-and-effect analysis. Defaults in the field docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct CauseOptions {
    /// A violation counts when beyond the limit by more than this share of
    /// the operating range, %. Default 2 (a CV riding its limit crosses it
    /// by its noise all the time; that is not an episode).
    pub threshold_pct: f64,
    /// Shortest episode, s. Default 600.
    pub min_episode_s: f64,
    /// Episodes closer than this are merged (per CV) or chained (across
    /// CVs), s. Default 600.
    pub merge_gap_s: f64,
    /// Episodes starting this long after an incident's first belong to a new
    /// incident, s. Default 7 200.
    pub incident_window_s: f64,
    /// How far before the first violation movers are looked for, s. Default 3 600.
    pub lookback_s: f64,
    /// How far after, s. Default 3 600.
    pub lookahead_s: f64,
    /// A series has moved when it departs by more than this share of its
    /// range, %. Default 2.
    pub move_pct: f64,
}

impl Default for CauseOptions {
    fn default() -> Self {
        CauseOptions {
            threshold_pct: 2.0,
            min_episode_s: 600.0,
            merge_gap_s: 600.0,
            incident_window_s: 7200.0,
            lookback_s: 3600.0,
            lookahead_s: 3600.0,
            move_pct: 2.0,
        }
    }
}

impl CauseOptions {
    /// Check the values.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let fields = [
            ("cause.threshold_pct", self.threshold_pct),
            ("cause.min_episode_s", self.min_episode_s),
            ("cause.merge_gap_s", self.merge_gap_s),
            ("cause.incident_window_s", self.incident_window_s),
            ("cause.lookback_s", self.lookback_s),
            ("cause.lookahead_s", self.lookahead_s),
            ("cause.move_pct", self.move_pct),
        ];
        for (name, v) in fields {
            if !(v.is_finite() && v >= 0.0) {
                return Err(Error::BadOption { option: name, detail: format!("{v} must be a finite number ≥ 0") });
            }
        }
        Ok(())
    }
}

/// One CV as the analysis sees it.
#[derive(Debug, Clone, Copy)]
pub struct CauseCv<'a> {
    /// CV name.
    pub name: &'a str,
    /// Measured tag.
    pub tag: &'a str,
    /// Rank (1 = most important).
    pub rank: Option<u32>,
    /// Measurement, limits, LP target.
    pub var: Variable<'a>,
    /// LP-target tag.
    pub lp_tag: Option<&'a str>,
}

/// An MV or FF watched for moves.
#[derive(Debug, Clone, Copy)]
pub struct Watched<'a> {
    /// Name (`MV2`, `FF1`).
    pub name: &'a str,
    /// `mv` or `ff`.
    pub kind: &'a str,
    /// The tag watched.
    pub tag: &'a str,
    /// The series.
    pub signal: Signal<'a>,
    /// Its range for the move threshold (operating or tag range).
    pub range: Option<f64>,
}

/// Where sample times come from (for the sentences).
#[derive(Debug, Clone, Copy)]
pub struct TimeBase {
    /// Time of sample 0, ns.
    pub start_ns: i64,
    /// Period, ns.
    pub period_ns: i64,
}

impl TimeBase {
    fn clock(&self, k: usize) -> String {
        crate::frame::rfc3339(self.start_ns + k as i64 * self.period_ns).trim_end_matches('Z').replacen('T', " ", 1)
    }
    fn secs(&self) -> f64 {
        self.period_ns as f64 * 1e-9
    }
}

/// Episodes, incidents and movers (module docs), for the MPC-on samples `on`.
pub fn run(cvs: &[CauseCv<'_>], others: &[Watched<'_>], on: &[bool], time: TimeBase, o: &CauseOptions) -> Vec<ViolationEpisode> {
    let dt = time.secs();
    let to_samples = |s: f64| (s / dt).round() as usize;
    let (min_len, gap) = (to_samples(o.min_episode_s).max(1), to_samples(o.merge_gap_s));
    // 1. Episodes per CV.
    let mut eps: Vec<ViolationEpisode> = Vec::new();
    for cv in cvs {
        for side in [Side::High, Side::Low] {
            let beyond: Vec<Option<f64>> = (0..on.len())
                .map(|t| {
                    if !on[t] {
                        return None;
                    }
                    let y = cv.var.value.at(t)?;
                    let r = cv.var.range_at(t)?;
                    let x = match side {
                        Side::High => y - cv.var.high.at(t)?,
                        Side::Low => cv.var.low.at(t)? - y,
                    };
                    (x > o.threshold_pct / 100.0 * r).then_some(100.0 * x / r)
                })
                .collect();
            let mut runs: Vec<(usize, usize, f64)> = Vec::new();
            let mut t = 0;
            while t < beyond.len() {
                if beyond[t].is_none() {
                    t += 1;
                    continue;
                }
                let s = t;
                let mut peak = 0.0f64;
                while t < beyond.len()
                    && let Some(p) = beyond[t]
                {
                    peak = peak.max(p);
                    t += 1;
                }
                match runs.last_mut() {
                    Some(last) if s <= last.1 + gap => {
                        last.1 = t;
                        last.2 = last.2.max(peak);
                    }
                    _ => runs.push((s, t, peak)),
                }
            }
            for (s, e, peak) in runs.into_iter().filter(|r| r.1 - r.0 >= min_len) {
                eps.push(ViolationEpisode {
                    cv: cv.name.into(),
                    tag: cv.tag.into(),
                    rank: cv.rank,
                    side,
                    start_sample: s,
                    end_sample: e,
                    duration_s: (e - s) as f64 * dt,
                    peak_violation_pct: peak,
                    incident: 0,
                    initiating: false,
                    follows: None,
                    sacrificed: false,
                    movers: Vec::new(),
                    text: String::new(),
                });
            }
        }
    }
    eps.sort_by(|a, b| a.start_sample.cmp(&b.start_sample).then(rank_key(a.rank).cmp(&rank_key(b.rank))).then(a.cv.cmp(&b.cv)));
    // 2. Incidents.
    let window = to_samples(o.incident_window_s);
    let mut incidents: Vec<Vec<usize>> = Vec::new();
    let (mut first, mut reach) = (0usize, 0usize);
    for (i, e) in eps.iter().enumerate() {
        if incidents.is_empty() || e.start_sample > reach + gap || e.start_sample > first + window {
            incidents.push(Vec::new());
            first = e.start_sample;
            reach = e.end_sample;
        }
        reach = reach.max(e.end_sample);
        incidents.last_mut().expect("pushed").push(i);
    }
    // 3. Movers and 4. sacrificed, per incident.
    let (back, ahead) = (to_samples(o.lookback_s), to_samples(o.lookahead_s));
    for (n, members) in incidents.iter().enumerate() {
        let head = members[0];
        let t0 = eps[head].start_sample;
        // Not before the MPC came on: moves at the switch-on are the operator's.
        let on_since = (0..t0).rev().find(|&t| !on[t]).map_or(0, |t| t + 1);
        let lo = t0.saturating_sub(back).max(on_since);
        let hi = (t0 + ahead).min(on.len());
        let mut movers: Vec<Mover> = Vec::new();
        let cv_watch = cvs.iter().filter_map(|c| {
            c.var.lp.map(|s| Watched { name: c.name, kind: "cv", tag: c.lp_tag.unwrap_or(c.tag), signal: s, range: c.var.range_at(t0) })
        });
        for w in others.iter().copied().chain(cv_watch) {
            if let Some(m) = first_move(&w, lo, hi, t0, dt, o.move_pct) {
                movers.push(m);
            }
        }
        movers.sort_by(|a, b| a.sample.cmp(&b.sample).then(a.name.cmp(&b.name)));
        let first_response = movers.iter().filter(|m| m.kind == "mv" && m.sample >= t0).map(|m| m.sample).min();
        let head_rank = rank_key(eps[head].rank);
        let head_name = eps[head].cv.clone();
        for &i in members {
            let e = &mut eps[i];
            e.incident = n;
            e.initiating = i == head;
            if i != head {
                e.follows = (e.cv != head_name).then(|| head_name.clone());
                e.sacrificed = e.cv != head_name && rank_key(e.rank) > head_rank && first_response.is_some_and(|r| e.start_sample >= r);
            }
        }
        let sacrificed: Vec<String> = dedup(members.iter().filter(|&&i| eps[i].sacrificed).map(|&i| eps[i].cv.clone()));
        let followers: Vec<String> =
            dedup(members.iter().filter(|&&i| i != head && !eps[i].sacrificed && eps[i].cv != head_name).map(|&i| eps[i].cv.clone()));
        let text = sentence(&eps[head], &movers, &sacrificed, &followers, time);
        for &i in members {
            eps[i].movers = movers.clone();
            eps[i].text = if i == head { text.clone() } else { format!("part of incident {n}: {text}") };
        }
    }
    eps
}

/// Unranked CVs come last.
fn rank_key(r: Option<u32>) -> u32 {
    r.unwrap_or(u32::MAX)
}

fn dedup(it: impl Iterator<Item = String>) -> Vec<String> {
    let mut out: Vec<String> = Vec::new();
    for s in it {
        if !out.contains(&s) {
            out.push(s);
        }
    }
    out
}

/// The first significant departure of `w` within `[lo, hi)` (module docs).
fn first_move(w: &Watched<'_>, lo: usize, hi: usize, t0: usize, dt: f64, move_pct: f64) -> Option<Mover> {
    let range = w.range.filter(|r| *r > 0.0).or_else(|| spread(w.signal, lo, hi))?;
    let thr = move_pct / 100.0 * range;
    let reference = (lo..hi).find_map(|t| w.signal.at(t))?;
    (lo..hi).find_map(|t| {
        let x = w.signal.at(t)?;
        (x - reference).abs().gt(&thr).then(|| Mover {
            name: w.name.into(),
            kind: w.kind.into(),
            tag: w.tag.into(),
            sample: t,
            lead_s: (t0 as f64 - t as f64) * dt,
            direction: if x > reference { "up" } else { "down" }.into(),
        })
    })
}

/// The 5–95 % spread of a series over `[lo, hi)`, a stand-in range.
fn spread(s: Signal<'_>, lo: usize, hi: usize) -> Option<f64> {
    let mut v: Vec<f64> = (lo..hi).filter_map(|t| s.at(t)).collect();
    if v.len() < 20 {
        return None;
    }
    v.sort_by(f64::total_cmp);
    let q = |p: f64| v[((v.len() - 1) as f64 * p).round() as usize];
    Some(q(0.95) - q(0.05)).filter(|r| *r > 0.0)
}

fn lead(s: f64) -> String {
    if s >= 0.0 { format!("{} before", human_duration(s)) } else { format!("+{}", human_duration(-s)) }
}

fn sentence(head: &ViolationEpisode, movers: &[Mover], sacrificed: &[String], followers: &[String], time: TimeBase) -> String {
    let side = match head.side {
        Side::High => "above its high limit",
        Side::Low => "below its low limit",
    };
    let mut s = format!(
        "{} ({}) went {side} first at {} (peak {:.1} % of range, {})",
        head.cv,
        head.tag,
        time.clock(head.start_sample),
        head.peak_violation_pct,
        human_duration(head.duration_s)
    );
    let before: Vec<String> = movers
        .iter()
        .filter(|m| m.lead_s > 0.0 && m.name != head.cv)
        .map(|m| format!("{} {} ({})", m.name, m.direction, lead(m.lead_s)))
        .collect();
    let after: Vec<String> =
        movers.iter().filter(|m| m.lead_s <= 0.0 && m.kind == "mv").map(|m| format!("{} ({})", m.name, lead(m.lead_s))).collect();
    if !before.is_empty() {
        s += &format!("; before it moved: {}", before.join(", "));
    }
    if !after.is_empty() {
        s += &format!("; then {} moved", after.join(", "));
    }
    if !sacrificed.is_empty() {
        s += &format!("; {} {} sacrificed (lower rank)", sacrificed.join(" and "), if sacrificed.len() == 1 { "was" } else { "were" });
    }
    if !followers.is_empty() {
        s += &format!("; {} also violated", followers.join(" and "));
    }
    s + "."
}

#[cfg(test)]
mod tests {
    use super::super::limits::LimitSeries;
    use super::*;

    #[test]
    fn the_first_violator_initiates_and_lower_ranks_are_sacrificed() {
        let n = 400;
        let ok = vec![true; n];
        // CV A (rank 1) below its low limit 0 from 100 to 200; the MV moves at
        // 110; CV B (rank 3) above its high limit from 130 to 220.
        let a: Vec<f64> = (0..n).map(|t| if (100..200).contains(&t) { -5.0 } else { 1.0 }).collect();
        let b: Vec<f64> = (0..n).map(|t| if (130..220).contains(&t) { 15.0 } else { 5.0 }).collect();
        let mv: Vec<f64> = (0..n).map(|t| if t >= 110 { 8.0 } else { 2.0 }).collect();
        let var = |x: &'static [f64], okk: &'static [bool]| Variable {
            value: Signal { value: x, valid: okk },
            lp: None,
            high: LimitSeries::Const(10.0),
            low: LimitSeries::Const(0.0),
            tag_range: None,
        };
        let (a, b, mv, ok): (&'static [f64], &'static [f64], &'static [f64], &'static [bool]) = (a.leak(), b.leak(), mv.leak(), ok.leak());
        let cvs = [
            CauseCv { name: "A", tag: "a", rank: Some(1), var: var(a, ok), lp_tag: None },
            CauseCv { name: "B", tag: "b", rank: Some(3), var: var(b, ok), lp_tag: None },
        ];
        let w = [Watched { name: "MV1", kind: "mv", tag: "mv", signal: Signal { value: mv, valid: ok }, range: Some(10.0) }];
        let time = TimeBase { start_ns: 0, period_ns: 60_000_000_000 };
        let eps = run(&cvs, &w, ok, time, &CauseOptions::default());
        assert_eq!(eps.len(), 2);
        assert!(eps[0].initiating && eps[0].cv == "A" && eps[0].side == Side::Low);
        assert!(eps[1].sacrificed && eps[1].follows.as_deref() == Some("A"));
        assert_eq!(eps[0].movers[0].name, "MV1");
        assert!((eps[0].movers[0].lead_s + 600.0).abs() < 1e-9);
        assert!(eps[0].text.contains("B was sacrificed"), "{}", eps[0].text);
    }
}
