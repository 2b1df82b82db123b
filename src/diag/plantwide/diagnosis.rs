//! From per-window peaks to one ranked diagnosis per oscillation, with the
//! reasoning in words (§3.6: detect, then narrow the root cause down with
//! the digraph, then confirm with the stiction test).
//!
//! 1. Peaks of all windows at one frequency are one oscillation (`group`).
//! 2. When the loops oscillating at that frequency cannot all be reached
//!    from one of them in the control-loop digraph (§3.5), they have several
//!    sources: [`split`] covers them greedily, each time with the
//!    oscillating loop that reaches the most still uncovered ones, and each
//!    cover becomes an oscillation of its own (several units with sticky
//!    valves of similar periods).
//! 3. An oscillation whose frequency is n times that of a stronger one
//!    (n = 2 … 20) and whose loops are among that one's is its harmonic
//!    (a non-sinusoidal wave, itself a sign of a nonlinearity, §3.2.1): it is
//!    marked, takes its fundamental's root cause, and summaries fold it in.
//!
//! Ranking of the loops of an oscillation (docs/oscillation.md,
//! "Diagnosis"): oscillating loops before the others (a loop that does not
//! oscillate at this frequency is never a root cause, whatever the digraph
//! allows); then loops the digraph allows (they reach every oscillating
//! loop of this oscillation); without interaction edges, loops with an OCI
//! above its limit (Eq. 3.1) instead, the data-based narrowing step; then
//! by verdict (stiction, other nonlinearity, linear, not computable); then
//! by the largest OCI of the loop's tags; then by name. The root cause is
//! named only when the best loop oscillates, is allowed, and is nonlinear: a
//! linear loop can carry an oscillation but rarely starts a plant-wide one
//! (§3.2.1), and without that evidence the report lists candidates and says
//! why it stops. An oscillation confined to one loop whose valve the
//! stiction assessment flags is named after that loop at low confidence:
//! its source lies in the loop, whatever the bicoherence reads.

use serde::Serialize;

use super::{LoopMap, LoopReport, PeakReport, WindowReport};
use crate::diag::nonlinearity::Verdict;
use crate::diag::topology::Digraph;
use crate::frame::{human_duration, rfc3339};
use crate::plant::Plant;

/// Highest harmonic number folded into a fundamental.
const MAX_HARMONIC: usize = 20;
/// A frequency is n·f₀ when f/f₀ is within this of the integer n: a fifth of
/// the spacing between harmonics.
const HARMONIC_TOLERANCE: f64 = 0.2;

/// Peaks of several windows at one frequency: `(window, peak)` indices, the
/// strongest (by envelope value) first; restricted to some loops when the
/// peaks carry several sources ([`split`]).
#[derive(Debug, Clone)]
pub(crate) struct Group {
    pub members: Vec<(usize, usize)>,
    /// The loops of this oscillation when its peaks are shared with another
    /// source's; `None`: every loop of the peaks.
    pub only: Option<Vec<String>>,
    /// Whether the oscillating tags that belong to no loop stay here (the
    /// first source of a split keeps them).
    pub loopless: bool,
}

impl Group {
    fn peak<'a>(w: &'a [WindowReport], (i, p): (usize, usize)) -> &'a PeakReport {
        &w[i].peaks[p]
    }

    fn keeps_loop(&self, l: &str) -> bool {
        self.only.as_ref().is_none_or(|o| o.iter().any(|x| x == l))
    }

    fn keeps_tag(&self, tag: &str, loop_of: &LoopMap) -> bool {
        match loop_of.of(tag) {
            Some(l) => self.keeps_loop(l),
            None => self.loopless,
        }
    }

    /// The member peak that stands for the oscillation: the highest envelope
    /// for a whole group; for a source of a split, the peak where its own
    /// tags' statistics add up highest (its own frequency).
    fn strongest_member(&self, w: &[WindowReport], loop_of: &LoopMap) -> (usize, usize) {
        if self.only.is_none() {
            return self.members[0];
        }
        let weight = |m: &(usize, usize)| -> f64 {
            Self::peak(w, *m).tags.iter().filter(|t| t.significant && self.keeps_tag(&t.tag, loop_of)).map(|t| t.statistic).sum()
        };
        *self.members.iter().max_by(|a, b| weight(a).total_cmp(&weight(b)).then(b.cmp(a))).expect("a group has members")
    }

    fn strongest<'a>(&self, w: &'a [WindowReport], loop_of: &LoopMap) -> (&'a WindowReport, &'a PeakReport) {
        let (i, p) = self.strongest_member(w, loop_of);
        (&w[i], &w[i].peaks[p])
    }

    pub(crate) fn cycles_per_sample(&self, w: &[WindowReport], loop_of: &LoopMap) -> f64 {
        self.strongest(w, loop_of).1.cycles_per_sample
    }

    /// Oscillating tags over all member windows, with how many windows each
    /// oscillates in, in order of first appearance (strongest peak first).
    fn tags(&self, w: &[WindowReport], loop_of: &LoopMap) -> Vec<(String, usize)> {
        let mut out: Vec<(String, usize)> = Vec::new();
        for &m in &self.members {
            for t in Self::peak(w, m).oscillating.iter().filter(|t| self.keeps_tag(t, loop_of)) {
                match out.iter_mut().find(|(x, _)| x == t) {
                    Some((_, n)) => *n += 1,
                    None => out.push((t.clone(), 1)),
                }
            }
        }
        out
    }

    /// Oscillating loops over all member windows, in order of first appearance.
    pub(crate) fn loops(&self, w: &[WindowReport]) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for &m in &self.members {
            for l in Self::peak(w, m).oscillating_loops.iter().filter(|l| self.keeps_loop(l)) {
                if !out.contains(l) {
                    out.push(l.clone());
                }
            }
        }
        out
    }

    /// The distinct windows the oscillation is found in, in time order.
    fn windows(&self) -> Vec<usize> {
        let mut v: Vec<usize> = self.members.iter().map(|&(i, _)| i).collect();
        v.sort_unstable();
        v.dedup();
        v
    }
}

/// Gather the peaks of all windows into oscillations: a peak joins the
/// group whose strongest peak's frequency is within `tol` (relative) or two
/// Fourier bins of its own; groups are ordered by their strongest envelope
/// value. Two peaks of one window can fall into one group: a limit cycle
/// whose period wanders during the window splits its envelope peak in two.
pub(crate) fn group(windows: &[WindowReport], tol: f64) -> Vec<Group> {
    let mut all: Vec<(usize, usize)> = windows.iter().enumerate().flat_map(|(i, w)| (0..w.peaks.len()).map(move |p| (i, p))).collect();
    let peak = |&(i, p): &(usize, usize)| &windows[i].peaks[p];
    all.sort_by(|a, b| peak(b).envelope.total_cmp(&peak(a).envelope).then(a.cmp(b)));
    let mut groups: Vec<Group> = Vec::new();
    for m in all {
        let f = peak(&m).cycles_per_sample;
        let bins = 2.0 / (windows[m.0].samples as f64);
        let home = groups.iter_mut().find(|g| {
            let f0 = peak(&g.members[0]).cycles_per_sample;
            (f - f0).abs() <= (tol * f0).max(bins)
        });
        match home {
            Some(g) => g.members.push(m),
            None => groups.push(Group { members: vec![m], only: None, loopless: true }),
        }
    }
    groups
}

/// Split each group whose oscillating loops no single one of them reaches
/// in the digraph into one group per source (module docs, step 2); the
/// result is ordered by strength (envelope value at the representative
/// peak, then the sources' statistics). Without a digraph with edges
/// nothing is split: no interaction is known, so nothing tells one source
/// from several.
pub(crate) fn split(
    groups: Vec<Group>,
    w: &[WindowReport],
    loop_of: &LoopMap,
    digraph: Option<&Digraph>,
    plant: Option<&Plant>,
) -> Vec<Group> {
    let names: Vec<String> = plant.map(Plant::loop_names).unwrap_or_default();
    let Some(d) = digraph.filter(|d| d.has_edges()) else { return groups };
    let mut out: Vec<Group> = Vec::new();
    for g in groups {
        let osc = g.loops(w);
        let idx: Vec<usize> = osc.iter().filter_map(|l| names.iter().position(|n| n == l)).collect();
        let covers = |i: usize, set: &[usize]| set.iter().filter(|&&j| i == j || d.reaches(i, j)).count();
        if idx.len() < 2 || idx.iter().any(|&i| covers(i, &idx) == idx.len()) {
            out.push(g);
            continue;
        }
        let mut uncovered = idx.clone();
        let mut sources: Vec<Vec<String>> = Vec::new();
        while !uncovered.is_empty() {
            // The oscillating loop reaching the most uncovered ones; ties to
            // the one seen first (the strongest peak lists its loops first).
            let most = idx.iter().map(|&i| covers(i, &uncovered)).max().unwrap_or(0);
            let best = idx.iter().copied().find(|&i| covers(i, &uncovered) == most).expect("every uncovered loop covers itself");
            let (mine, rest): (Vec<usize>, Vec<usize>) = uncovered.iter().partition(|&&j| best == j || d.reaches(best, j));
            sources.push(mine.iter().map(|&j| names[j].clone()).collect());
            uncovered = rest;
        }
        let split: Vec<Group> = sources
            .into_iter()
            .enumerate()
            .map(|(s, loops)| {
                let members: Vec<(usize, usize)> =
                    g.members.iter().copied().filter(|&m| Group::peak(w, m).oscillating_loops.iter().any(|l| loops.contains(l))).collect();
                Group { members, only: Some(loops), loopless: s == 0 }
            })
            .collect();
        // A source seen once where its frequency is found in several
        // windows (a loop flagged once beside a strong oscillation) is no
        // oscillation of its own: its loops stay listed as unexplained.
        // Only that: a second, weaker source in the same frequency band is
        // often real (two sticky valves of similar periods).
        let seen: Vec<usize> = split.iter().map(|s| s.windows().len()).collect();
        let most = seen.iter().copied().max().unwrap_or(0);
        let floor = if g.windows().len() <= 2 { 0 } else { MIN_SOURCE_WINDOWS };
        out.extend(split.into_iter().zip(seen).filter(|&(_, n)| n >= floor || n == most).map(|(s, _)| s));
    }
    let strength = |g: &Group| {
        let (_, p) = g.strongest(w, loop_of);
        let own: f64 = p.tags.iter().filter(|t| t.significant && g.keeps_tag(&t.tag, loop_of)).map(|t| t.statistic).sum();
        (p.envelope, own)
    };
    let mut keyed: Vec<((f64, f64), Group)> = out.into_iter().map(|g| (strength(&g), g)).collect();
    // Stable: equal strengths keep the order of the frequency groups.
    keyed.sort_by(|a, b| b.0.0.total_cmp(&a.0.0).then(b.0.1.total_cmp(&a.0.1)));
    keyed.into_iter().map(|(_, g)| g).collect()
}

/// A source split from a frequency group must be seen in at least this many
/// windows when the group spans more than two.
const MIN_SOURCE_WINDOWS: usize = 2;
/// Oscillations are one wandering limit cycle ([`merge_wandering`]) when
/// they share loops, their nearest peaks are within this fraction in
/// frequency …
const WANDER_STEP: f64 = 0.2;
/// … and their strongest peaks within this one (short of a 2nd harmonic).
const WANDER: f64 = 0.45;

/// Join oscillations that are one limit cycle seen at different periods in
/// different windows (a sticky valve's period moves with the load and the
/// loop's gain, by ±20 % over weeks): some peak of one within
/// [`WANDER_STEP`] of a peak of the other, the strongest within [`WANDER`],
/// at least half of the smaller one's loops shared, and,
/// with a digraph, one of the joint loops reaching all of them (so the
/// join is still one source). Ordered as before, by the stronger member.
pub(crate) fn merge_wandering(
    groups: Vec<Group>,
    w: &[WindowReport],
    loop_of: &LoopMap,
    digraph: Option<&Digraph>,
    plant: Option<&Plant>,
) -> Vec<Group> {
    let names: Vec<String> = plant.map(Plant::loop_names).unwrap_or_default();
    let mut out: Vec<Group> = Vec::new();
    for g in groups {
        let f = g.cycles_per_sample(w, loop_of);
        let loops = g.loops(w);
        let home = out.iter_mut().find(|h| {
            let f0 = h.cycles_per_sample(w, loop_of);
            let mine = h.loops(w);
            let shared = loops.iter().filter(|l| mine.contains(l)).count();
            if (f - f0).abs() > WANDER * f0 || loops.is_empty() || mine.is_empty() || 2 * shared < loops.len().min(mine.len()) {
                return false;
            }
            let step = |a: f64, b: f64| (a - b).abs() <= WANDER_STEP * a.max(b);
            let cps = |m: &(usize, usize)| Group::peak(w, *m).cycles_per_sample;
            if !h.members.iter().any(|a| g.members.iter().any(|b| step(cps(a), cps(b)))) {
                return false;
            }
            let mut joint = mine.clone();
            joint.extend(loops.iter().filter(|l| !mine.contains(l)).cloned());
            let idx: Vec<usize> = joint.iter().filter_map(|l| names.iter().position(|n| n == l)).collect();
            match digraph.filter(|d| d.has_edges()) {
                Some(d) => idx.iter().any(|&i| idx.iter().all(|&j| i == j || d.reaches(i, j))),
                None => true,
            }
        });
        match home {
            Some(h) => {
                let whole = h.only.is_none() && g.only.is_none();
                let mut joint = h.loops(w);
                joint.extend(loops.into_iter().filter(|l| !joint.contains(l)).collect::<Vec<_>>());
                for m in g.members {
                    if !h.members.contains(&m) {
                        h.members.push(m);
                    }
                }
                h.only = (!whole).then_some(joint);
                h.loopless |= g.loopless;
            }
            None => out.push(g),
        }
    }
    out
}

/// How strong the evidence is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Confidence {
    /// Weak: one window of many, one tag, a peak found only by the tags'
    /// own tests, or a root cause the digraph could not narrow down.
    Low,
    /// Some of the strong signs, not all.
    Medium,
    /// Every sign agrees.
    High,
}

impl Confidence {
    /// The word, as in the JSON.
    pub fn name(self) -> &'static str {
        match self {
            Confidence::Low => "low",
            Confidence::Medium => "medium",
            Confidence::High => "high",
        }
    }
}

/// One oscillation, diagnosed.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Diagnosis {
    /// 1 = strongest.
    pub rank: usize,
    /// Frequency in the strongest window, cycles per sample.
    pub cycles_per_sample: f64,
    /// Period, seconds.
    pub period_s: f64,
    /// Period, samples.
    pub period_samples: f64,
    /// Largest envelope value over the windows.
    pub envelope: f64,
    /// Label of the window where it is strongest.
    pub strongest_window: String,
    /// Windows in which it is found, of all windows.
    pub windows: usize,
    /// All windows analysed.
    pub windows_analysed: usize,
    /// The windows it is found in, in time order (indices into the
    /// report's `windows`): where it comes and goes.
    pub seen_in: Vec<usize>,
    /// When its frequency is n times that of a stronger oscillation
    /// (n = 2 … 20, f/f₀ within 0.2 of n) whose loops include all of its
    /// own: that oscillation's rank. A harmonic says the wave is not
    /// sinusoidal, itself a sign of a nonlinearity (§3.2.1); it takes its
    /// fundamental's root cause.
    pub harmonic_of: Option<usize>,
    /// The n of `harmonic_of`.
    pub harmonic: Option<usize>,
    /// The oscillations that are this one's harmonics.
    pub harmonics: Vec<HarmonicRef>,
    /// The other oscillations at about the same frequency, split from this
    /// one because no single loop reaches all their loops (separate
    /// sources): their ranks.
    pub same_frequency_as: Vec<usize>,
    /// Start of the first window it is found in (RFC 3339).
    pub first_seen: String,
    /// End of the last window it is found in (RFC 3339).
    pub last_seen: String,
    /// Tags found oscillating in at least one of those windows.
    pub oscillating_tags: Vec<String>,
    /// Loops with an oscillating pv, op or sp.
    pub oscillating_loops: Vec<String>,
    /// OCI ranking in the strongest window (Eq. 3.1), highest first.
    pub oci_ranking: Vec<OciRank>,
    /// Oscillating loops whose reachability row covers every oscillating
    /// loop of this oscillation (§3.5.4); empty without a plant file, without
    /// interaction edges or when no loop oscillates.
    pub digraph_candidates: Vec<String>,
    /// Loops that reach every oscillating loop but do not oscillate at this
    /// frequency themselves: the digraph allows them, the data do not.
    pub upstream_not_oscillating: Vec<String>,
    /// When the oscillating loops at this frequency needed several sources:
    /// the loops that reach the most of them (at least two), before the
    /// split.
    pub partial_candidates: Vec<String>,
    /// The loops oscillating at this frequency that this oscillation's
    /// candidates cannot reach: the other sources' loops.
    pub unexplained_loops: Vec<String>,
    /// Every oscillating or digraph-allowed loop, most likely root cause first.
    pub ranking: Vec<LoopRank>,
    /// The loop named as the root cause, when the evidence allows it.
    pub root_cause: Option<String>,
    /// How strong the evidence for the oscillation is (windows, tags,
    /// contrast, how it was found).
    pub confidence: Confidence,
    /// How strong the evidence for the root cause is (`None` when none is
    /// named).
    pub root_cause_confidence: Option<Confidence>,
    /// What limits the verdict, in words (documented limits that apply).
    pub caveats: Vec<String>,
    /// Windows in which a different loop leads the oscillation (largest OCI
    /// of its oscillating tags) than the one named or ranked first.
    pub disagreeing_windows: Vec<WindowLead>,
    /// The reasoning, one sentence per step.
    pub reasoning: Vec<String>,
    /// The one-line summary ([`Diagnosis::headline`]).
    pub headline: String,
}

/// A harmonic of an oscillation.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct HarmonicRef {
    /// Its rank.
    pub rank: usize,
    /// Its harmonic number n.
    pub n: usize,
    /// Its period, seconds.
    pub period_s: f64,
}

/// The loop that leads an oscillation in one window.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowLead {
    /// Window label.
    pub window: String,
    /// Window start (RFC 3339).
    pub start: String,
    /// The loop with the largest OCI (or, without OCI, the largest
    /// statistic) among the oscillation's tags in that window.
    #[serde(rename = "loop")]
    pub name: String,
}

/// A tag's OCI.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OciRank {
    /// The tag.
    pub tag: String,
    /// OCI_j(ω) (Eq. 3.1).
    pub oci: f64,
    /// Above the OCI rule's limit.
    pub candidate: bool,
}

/// A loop's standing in an oscillation's diagnosis.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LoopRank {
    /// Loop name.
    #[serde(rename = "loop")]
    pub name: String,
    /// It oscillates (one of its tags is in the χ² set).
    pub oscillating: bool,
    /// The digraph allows it as the single root cause: it reaches every
    /// oscillating loop of the oscillation.
    pub digraph_candidate: bool,
    /// One of its tags has an OCI above the rule's limit (Eq. 3.1).
    pub oci_candidate: bool,
    /// Its nonlinearity verdict.
    pub verdict: Verdict,
    /// Apparent stiction, % of the op range, when measured.
    pub apparent_stiction_pct: Option<f64>,
    /// Largest OCI of its tags in the strongest window.
    pub max_oci: Option<f64>,
}

impl Diagnosis {
    /// The loops the report offers as root-cause candidates: the oscillating
    /// loops of the ranking, restricted to digraph candidates when there are
    /// any.
    pub(crate) fn candidates(&self) -> Vec<String> {
        let any = !self.digraph_candidates.is_empty();
        self.ranking.iter().filter(|r| r.oscillating && (!any || r.digraph_candidate)).map(|r| r.name.clone()).collect()
    }

    /// One line for summaries: period, spread, confidence, root cause and
    /// harmonics folded in (`14 min oscillation in 12 tags, 5 of 9 windows
    /// (confidence high): root cause FC1 (confidence high); harmonics 2×, 3×`).
    pub fn headline(&self) -> String {
        let seen =
            if self.windows_analysed > 1 { format!(", {} of {} windows", self.windows, self.windows_analysed) } else { String::new() };
        let cause = match (&self.root_cause, self.root_cause_confidence) {
            (Some(rc), Some(c)) => format!("root cause {rc} (confidence {})", c.name()),
            (Some(rc), None) => format!("root cause {rc}"),
            (None, _) => match self.candidates().as_slice() {
                [] => "root cause not determined".to_string(),
                c => format!("root cause not determined (candidates {})", list(&c.iter().take(4).cloned().collect::<Vec<_>>())),
            },
        };
        let harmonics = if self.harmonics.is_empty() {
            String::new()
        } else {
            format!("; harmonics {}", self.harmonics.iter().map(|h| format!("{}×", h.n)).collect::<Vec<_>>().join(", "))
        };
        format!(
            "{} oscillation in {} tag{}{seen} (confidence {}): {cause}{harmonics}",
            human_duration(self.period_s),
            self.oscillating_tags.len(),
            if self.oscillating_tags.len() == 1 { "" } else { "s" },
            self.confidence.name()
        )
    }

    /// Whether a summary folds it into another oscillation.
    pub fn is_harmonic(&self) -> bool {
        self.harmonic_of.is_some()
    }
}

fn verdict_rank(v: Verdict) -> u8 {
    match v {
        Verdict::Stiction => 0,
        Verdict::Nonlinear => 1,
        Verdict::Linear => 2,
        Verdict::NotComputable => 3,
    }
}

/// The n with f = n·f₀ (module docs), if any.
fn harmonic_number(f: f64, f0: f64) -> Option<usize> {
    let q = f / f0;
    let n = q.round();
    (n >= 2.0 && n <= MAX_HARMONIC as f64 && (q - n).abs() <= HARMONIC_TOLERANCE).then_some(n as usize)
}

pub(crate) fn diagnose(
    groups: &[Group],
    windows: &[WindowReport],
    loops: &[LoopReport],
    digraph: Option<&Digraph>,
    plant: Option<&Plant>,
) -> Vec<Diagnosis> {
    let loop_of = LoopMap::new(plant);
    let names: Vec<String> = plant.map(Plant::loop_names).unwrap_or_default();
    // Edges of the file or implied by an MPC application (`[digraph]`).
    let has_edges = digraph.is_some_and(Digraph::has_edges);
    let mut out: Vec<Diagnosis> = groups
        .iter()
        .enumerate()
        .map(|(rank, g)| {
            let (w0, p0) = g.strongest(windows, &loop_of);
            let tags = g.tags(windows, &loop_of);
            let osc_tags: Vec<String> = tags.iter().map(|(t, _)| t.clone()).collect();
            let osc_loops = g.loops(windows);
            let mut oci: Vec<OciRank> =
                p0.tags.iter().filter_map(|t| t.oci.map(|oci| OciRank { tag: t.tag.clone(), oci, candidate: t.oci_candidate })).collect();
            oci.sort_by(|a, b| b.oci.total_cmp(&a.oci).then_with(|| a.tag.cmp(&b.tag)));
            let idx: Vec<usize> = osc_loops.iter().filter_map(|l| names.iter().position(|n| n == l)).collect();
            let reaching: Vec<usize> = match digraph {
                Some(d) if !idx.is_empty() && has_edges => d.root_cause_candidates(&idx),
                _ => Vec::new(),
            };
            let digraph_candidates: Vec<String> = reaching.iter().map(|&i| names[i].clone()).filter(|n| osc_loops.contains(n)).collect();
            let upstream_not_oscillating: Vec<String> =
                reaching.iter().map(|&i| names[i].clone()).filter(|n| !osc_loops.contains(n)).collect();
            let all_at_frequency = |g: &Group| Group { only: None, loopless: true, ..g.clone() }.loops(windows);
            let unexplained_loops: Vec<String> =
                if g.only.is_some() { all_at_frequency(g).into_iter().filter(|l| !osc_loops.contains(l)).collect() } else { Vec::new() };
            let partial_candidates = match digraph {
                Some(d) if g.only.is_some() => {
                    let all: Vec<usize> = all_at_frequency(g).iter().filter_map(|l| names.iter().position(|n| n == l)).collect();
                    partial_cover(d, &all, &names)
                }
                _ => Vec::new(),
            };
            let mut considered: Vec<String> = osc_loops.clone();
            considered.extend(upstream_not_oscillating.iter().cloned());
            let mut ranking: Vec<LoopRank> = considered
                .iter()
                .map(|name| {
                    let lr = loops.iter().find(|l| &l.name == name);
                    let mine = |o: &&OciRank| loop_of.of(&o.tag) == Some(name.as_str());
                    LoopRank {
                        name: name.clone(),
                        oscillating: osc_loops.contains(name),
                        digraph_candidate: digraph_candidates.contains(name) || upstream_not_oscillating.contains(name),
                        oci_candidate: oci.iter().filter(mine).any(|o| o.candidate),
                        verdict: lr.map_or(Verdict::NotComputable, LoopReport::verdict),
                        apparent_stiction_pct: lr.and_then(|l| l.result.apparent_stiction_pct),
                        max_oci: oci.iter().filter(mine).map(|o| o.oci).reduce(f64::max),
                    }
                })
                .collect();
            ranking.sort_by(|a, b| {
                b.oscillating
                    .cmp(&a.oscillating)
                    .then((b.digraph_candidate && has_edges).cmp(&(a.digraph_candidate && has_edges)))
                    .then((b.oci_candidate && !has_edges).cmp(&(a.oci_candidate && !has_edges)))
                    .then(verdict_rank(a.verdict).cmp(&verdict_rank(b.verdict)))
                    .then(b.max_oci.unwrap_or(f64::NEG_INFINITY).total_cmp(&a.max_oci.unwrap_or(f64::NEG_INFINITY)))
                    .then_with(|| a.name.cmp(&b.name))
            });
            let seen_in = g.windows();
            let (first, last) = (seen_in[0], *seen_in.last().expect("a group has members"));
            let mut d = Diagnosis {
                rank: rank + 1,
                cycles_per_sample: p0.cycles_per_sample,
                period_s: p0.period_s,
                period_samples: p0.period_samples,
                envelope: p0.envelope,
                strongest_window: w0.label.clone(),
                windows: seen_in.len(),
                windows_analysed: windows.len(),
                seen_in: seen_in.clone(),
                harmonic_of: None,
                harmonic: None,
                harmonics: Vec::new(),
                same_frequency_as: Vec::new(),
                first_seen: rfc3339(windows[first].start_ns),
                last_seen: rfc3339(windows[last].end_ns),
                oscillating_tags: osc_tags,
                oscillating_loops: osc_loops,
                oci_ranking: oci,
                digraph_candidates,
                upstream_not_oscillating,
                partial_candidates,
                unexplained_loops,
                ranking,
                root_cause: None,
                confidence: Confidence::Low,
                root_cause_confidence: None,
                caveats: Vec::new(),
                disagreeing_windows: Vec::new(),
                reasoning: Vec::new(),
                headline: String::new(),
            };
            d.root_cause = root_cause(&d, loops, has_edges);
            d.confidence = oscillation_confidence(g, windows, &d, &loop_of);
            d.disagreeing_windows = disagreeing(g, windows, &d, &loop_of);
            d
        })
        .collect();
    link(&mut out, groups, windows);
    for (g, i) in groups.iter().zip(0..out.len()) {
        let (w0, _) = g.strongest(windows, &loop_of);
        let tags = g.tags(windows, &loop_of);
        let fundamental = out[i].harmonic_of.map(|r| out[r - 1].clone());
        let d = &mut out[i];
        if let Some(f) = &fundamental {
            d.root_cause = f.root_cause.clone();
        }
        d.root_cause_confidence = d.root_cause.as_ref().map(|_| root_cause_confidence(d, loops, has_edges));
        d.caveats = caveats(d, loops, has_edges, plant.is_some());
        d.reasoning = reasoning(d, w0, &tags, loops, has_edges);
        d.headline = d.headline();
    }
    out
}

/// Harmonics and shared frequencies between the oscillations (module docs).
fn link(out: &mut [Diagnosis], groups: &[Group], windows: &[WindowReport]) {
    for j in 0..out.len() {
        for i in 0..j {
            if out[i].harmonic_of.is_some() {
                continue;
            }
            let within = |a: &[String], b: &[String]| a.iter().all(|x| b.contains(x));
            let contained = if out[j].oscillating_loops.is_empty() {
                within(&out[j].oscillating_tags, &out[i].oscillating_tags)
            } else {
                within(&out[j].oscillating_loops, &out[i].oscillating_loops)
            };
            // Against every peak of the fundamental in the same window: a
            // limit cycle whose period wanders splits its peak, and its
            // harmonics wander with it.
            let same_window = groups[j].members.iter().flat_map(|&(wj, pj)| {
                groups[i]
                    .members
                    .iter()
                    .filter(move |m| m.0 == wj)
                    .map(move |&(_, pi)| (windows[wj].peaks[pj].cycles_per_sample, windows[wj].peaks[pi].cycles_per_sample))
            });
            let n = harmonic_number(out[j].cycles_per_sample, out[i].cycles_per_sample)
                .or_else(|| same_window.into_iter().find_map(|(f, f0)| harmonic_number(f, f0)));
            if let Some(n) = n.filter(|_| contained) {
                out[j].harmonic_of = Some(i + 1);
                out[j].harmonic = Some(n);
                let h = HarmonicRef { rank: j + 1, n, period_s: out[j].period_s };
                out[i].harmonics.push(h);
                break;
            }
        }
    }
    // Sources split from one frequency group share its members.
    for j in 0..groups.len() {
        for i in 0..groups.len() {
            if i != j
                && groups[i].only.is_some()
                && groups[j].only.is_some()
                && groups[i].members.iter().any(|m| groups[j].members.contains(m))
            {
                out[j].same_frequency_as.push(i + 1);
            }
        }
    }
}

/// The loops reaching the most of the oscillating loops `idx` (at least two
/// of them, else none), by name.
fn partial_cover(d: &Digraph, idx: &[usize], names: &[String]) -> Vec<String> {
    let cover = |i: usize| idx.iter().filter(|&&j| i == j || d.reaches(i, j)).count();
    let best = (0..names.len()).map(cover).max().unwrap_or(0);
    if best < 2 {
        return Vec::new();
    }
    let mut partial: Vec<String> = (0..names.len()).filter(|&i| cover(i) == best).map(|i| names[i].clone()).collect();
    partial.sort();
    partial
}

fn root_cause(d: &Diagnosis, loops: &[LoopReport], has_edges: bool) -> Option<String> {
    let best = d.ranking.first()?;
    let narrowed = if has_edges { best.digraph_candidate } else { best.oci_candidate || d.oci_ranking.iter().all(|o| !o.candidate) };
    let nonlinear = match best.verdict {
        Verdict::Stiction => true,
        Verdict::Nonlinear => !driven_through_sp(d, loops, &best.name),
        _ => false,
    };
    (best.oscillating && narrowed && (nonlinear || confined_to_flagged(d, loops, &best.name))).then(|| best.name.clone())
}

/// The oscillation is in `name` alone and the stiction assessment flags its
/// valve (likely or possible): the source lies in that loop even though the
/// thesis test reads it linear (a stick-slip cycle of a slow, sampled loop
/// often does). Named at low confidence.
fn confined_to_flagged(d: &Diagnosis, loops: &[LoopReport], name: &str) -> bool {
    let flagged = loops.iter().any(|l| l.name == name && l.valve_flagged());
    d.oscillating_loops.len() == 1 && d.oscillating_loops[0] == name && flagged
}

/// Whether `name`'s set point oscillates at this frequency while its valve
/// is not read as sticky (the stiction assessment flags nothing). The
/// bicoherence test runs on e = sp − pv, which carries the set point's
/// waveform: a non-sinusoidal cycle written into the set point (by an MPC
/// or a cascade master passing on another loop's oscillation) reads as a
/// nonlinearity of a loop that only follows it, so a generic nonlinearity
/// of such a loop does not make it the source; a sticky valve still does.
fn driven_through_sp(d: &Diagnosis, loops: &[LoopReport], name: &str) -> bool {
    let Some(l) = loops.iter().find(|l| l.name == name) else { return false };
    let sp_oscillates = l.sp.as_ref().is_some_and(|sp| d.oscillating_tags.contains(sp));
    sp_oscillates && !l.valve_flagged()
}

/// Oscillation confidence: high when it is seen in at least half of the
/// windows (or the only one) with a peak at least 10 times its baseline
/// and three or more oscillating tags; low when found only by the tags' own
/// tests, in a single tag, or in one window of three or more with a peak
/// below 5 times its baseline; medium otherwise.
fn oscillation_confidence(g: &Group, w: &[WindowReport], d: &Diagnosis, loop_of: &LoopMap) -> Confidence {
    let (_, p) = g.strongest(w, loop_of);
    let share = d.windows as f64 / d.windows_analysed.max(1) as f64;
    let rescued_only = g.members.iter().all(|&m| Group::peak(w, m).rescued);
    if rescued_only || d.oscillating_tags.len() < 2 || (d.windows == 1 && d.windows_analysed >= 3 && p.ratio < 5.0) {
        Confidence::Low
    } else if share >= 0.5 && p.ratio >= 10.0 && d.oscillating_tags.len() >= 3 {
        Confidence::High
    } else {
        Confidence::Medium
    }
}

/// Root-cause confidence: high when the digraph leaves this loop alone (or,
/// without edges, it alone has an OCI above the limit) and its verdict is
/// stiction; medium when one of the two holds; low otherwise.
fn root_cause_confidence(d: &Diagnosis, loops: &[LoopReport], has_edges: bool) -> Confidence {
    let Some(rc) = &d.root_cause else { return Confidence::Low };
    let narrowed_alone = if has_edges {
        d.digraph_candidates.len() == 1
    } else {
        d.ranking.iter().filter(|r| r.oscillating && r.oci_candidate).count() == 1
            && d.ranking.iter().any(|r| &r.name == rc && r.oci_candidate)
    };
    let sticky = loops.iter().any(|l| &l.name == rc && l.verdict() == Verdict::Stiction);
    let nonlinear = loops.iter().any(|l| &l.name == rc && matches!(l.verdict(), Verdict::Stiction | Verdict::Nonlinear));
    if !nonlinear {
        // Named because the oscillation is confined to it ([`confined_to_flagged`]).
        return Confidence::Low;
    }
    match (narrowed_alone, sticky) {
        (true, true) => Confidence::High,
        (false, false) => Confidence::Low,
        _ => Confidence::Medium,
    }
}

/// Per window of the oscillation, the loop leading it; those that differ
/// from the root cause (or the first candidate).
fn disagreeing(g: &Group, w: &[WindowReport], d: &Diagnosis, loop_of: &LoopMap) -> Vec<WindowLead> {
    let Some(reference) = d.root_cause.clone().or_else(|| d.candidates().into_iter().next()) else { return Vec::new() };
    let mut out = Vec::new();
    for i in g.windows() {
        // The member peaks of this window; the loop with the largest OCI, or
        // statistic, among its kept oscillating tags.
        let lead = g
            .members
            .iter()
            .filter(|m| m.0 == i)
            .flat_map(|&m| Group::peak(w, m).tags.iter())
            .filter(|t| t.significant && g.keeps_tag(&t.tag, loop_of))
            .filter_map(|t| loop_of.of(&t.tag).map(|l| (l, t.oci.unwrap_or(0.0), t.statistic)))
            .max_by(|a, b| a.1.total_cmp(&b.1).then(a.2.total_cmp(&b.2)))
            .map(|x| x.0.to_string());
        if let Some(l) = lead.filter(|l| *l != reference) {
            out.push(WindowLead { window: w[i].label.clone(), start: w[i].start.clone(), name: l });
        }
    }
    out
}

/// The documented limits that apply to this verdict, in words.
fn caveats(d: &Diagnosis, loops: &[LoopReport], has_edges: bool, has_plant: bool) -> Vec<String> {
    let mut c = Vec::new();
    if !has_plant {
        c.push("No plant file: tags are not grouped into loops, so no root cause can be named.".to_string());
    } else if !has_edges && !d.oscillating_loops.is_empty() {
        c.push(
            "The plant file has no interaction edges: the control-loop digraph cannot narrow the candidates down (§3.5), so the \
             ranking rests on the OCI and the loop tests alone."
                .to_string(),
        );
    }
    if d.confidence == Confidence::Low {
        c.push("Weak evidence for this oscillation (few windows, few tags or a low peak): it may be a false detection.".to_string());
    }
    if d.windows_analysed > 1 && !d.disagreeing_windows.is_empty() {
        c.push(format!(
            "In {} of the {} windows it is found in, another loop leads it (largest OCI): the source may move, or the windows \
             see different parts of it.",
            d.disagreeing_windows.len(),
            d.windows
        ));
    }
    if !d.unexplained_loops.is_empty() {
        c.push(format!(
            "{} also oscillate{} at about this frequency but cannot be reached from this oscillation's candidates: another source \
             (see same_frequency_as) or a coincidence.",
            list(&d.unexplained_loops),
            if d.unexplained_loops.len() == 1 { "s" } else { "" }
        ));
    }
    if let Some(rc) = &d.root_cause {
        let downstream_sticky: Vec<&str> = d
            .ranking
            .iter()
            .filter(|r| &r.name != rc && r.oscillating && loops.iter().any(|l| l.name == r.name && l.verdict() == Verdict::Stiction))
            .map(|r| r.name.as_str())
            .collect();
        if !downstream_sticky.is_empty() {
            c.push(format!(
                "{} also test{} sticky: loops that carry a sticky valve's non-sinusoidal wave can show its signature; the digraph, not \
                 the loop test, is what rules them out as the source.",
                list(&downstream_sticky.iter().map(|s| s.to_string()).collect::<Vec<_>>()),
                if downstream_sticky.len() == 1 { "s" } else { "" }
            ));
        }
    }
    c
}

fn list(xs: &[String]) -> String {
    match xs.len() {
        0 => "none".into(),
        1 => xs[0].clone(),
        n => format!("{} and {}", xs[..n - 1].join(", "), xs[n - 1]),
    }
}

fn reasoning(d: &Diagnosis, w0: &WindowReport, tags: &[(String, usize)], loops: &[LoopReport], has_edges: bool) -> Vec<String> {
    let mut r = Vec::new();
    let seen = if d.windows_analysed > 1 {
        format!(" It is found in {} of {} windows, from {} to {}.", d.windows, d.windows_analysed, d.first_seen, d.last_seen)
    } else {
        String::new()
    };
    r.push(format!(
        "An oscillation with a period of {} ({:.1} samples, {:.5} cycles/sample) is present in {} tag{}: {}.{seen}",
        human_duration(d.period_s),
        d.period_samples,
        d.cycles_per_sample,
        tags.len(),
        if tags.len() == 1 { "" } else { "s" },
        list(&d.oscillating_tags),
    ));
    if let (Some(of), Some(n)) = (d.harmonic_of, d.harmonic) {
        r.push(format!(
            "Its frequency is {n} times that of oscillation {of} and its loops are among that one's: it is a harmonic of that one (a \
             non-sinusoidal wave, itself a sign of a nonlinearity), not a separate source; its root cause is that oscillation's."
        ));
        return r;
    }
    if !d.harmonics.is_empty() {
        let h: Vec<String> = d.harmonics.iter().map(|h| format!("{}× ({})", h.n, human_duration(h.period_s))).collect();
        r.push(format!("Its harmonics are found too: {}. A wave with harmonics is not sinusoidal (§3.2.1).", h.join(", ")));
    }
    if !d.same_frequency_as.is_empty() {
        let others: Vec<String> = d.same_frequency_as.iter().map(|x| x.to_string()).collect();
        r.push(format!(
            "Oscillation{} {} {} at about the same frequency in other loops that no single loop can reach together with these \
             (§3.5): {} treated as separate sources.",
            if others.len() == 1 { "" } else { "s" },
            list(&others),
            if others.len() == 1 { "is" } else { "are" },
            if others.len() == 1 { "the two are" } else { "they are" }
        ));
    }
    if !d.oci_ranking.is_empty() {
        let top: Vec<String> = d.oci_ranking.iter().filter(|o| o.candidate).map(|o| format!("{} ({:.2})", o.tag, o.oci)).collect();
        if top.is_empty() {
            r.push("No tag stands out by its oscillation contribution (no OCI above the limit, Eq. 3.1).".into());
        } else {
            r.push(format!("The tags contributing most to the envelope peak (OCI above the limit, Eq. 3.1) are {}.", list(&top)));
        }
    }
    if let Some(spca) = &w0.spca {
        // Side by side with the baseline: the spectral PCA group holding most
        // of the oscillating tags.
        let overlap = |g: &Vec<String>| g.iter().filter(|t| d.oscillating_tags.contains(t)).count();
        if let Some(g) = spca.clusters.iter().filter(|g| g.len() > 1).max_by_key(|g| (overlap(g), std::cmp::Reverse(g.len()))) {
            let shared = overlap(g);
            let extra: Vec<String> = g.iter().filter(|t| !d.oscillating_tags.contains(t)).cloned().collect();
            if shared > 1 {
                let mut s = format!(
                    "The spectral PCA baseline (Thornhill et al. 2002) groups {shared} of the {} oscillating tags by their spectra",
                    d.oscillating_tags.len()
                );
                if !extra.is_empty() {
                    s.push_str(&format!(
                        "; the same group holds {}, which the χ² test does not find oscillating here (the baseline compares \
                         whole spectra, the test one frequency)",
                        list(&extra)
                    ));
                }
                s.push('.');
                r.push(s);
            }
        }
    }
    if d.oscillating_loops.is_empty() {
        r.push("None of the oscillating tags belongs to a loop of the plant file, so no loop can be blamed.".into());
        return r;
    }
    r.push(format!("The oscillating loops are {}.", list(&d.oscillating_loops)));
    if has_edges {
        if d.digraph_candidates.is_empty() {
            r.push(
                "No oscillating loop can reach all of them in the control-loop digraph (§3.5): the oscillation enters from outside \
                 the loops described, or the plant file misses an interaction."
                    .into(),
            );
        } else {
            r.push(format!(
                "In the control-loop digraph only {} can reach every oscillating loop (reachability, Eq. 3.4), so a single \
                 source must be {}.",
                list(&d.digraph_candidates),
                if d.digraph_candidates.len() == 1 { "that loop" } else { "one of them" }
            ));
        }
        if !d.upstream_not_oscillating.is_empty() {
            r.push(format!(
                "{} could reach them too but {} not oscillate at this frequency, so {} not the source.",
                list(&d.upstream_not_oscillating),
                if d.upstream_not_oscillating.len() == 1 { "does" } else { "do" },
                if d.upstream_not_oscillating.len() == 1 { "it is" } else { "they are" }
            ));
        }
    } else {
        r.push("The plant file has no interaction edges (nor an MPC application coupling its loops), so the digraph cannot narrow the candidates down.".into());
    }
    let any = !d.digraph_candidates.is_empty();
    for lr in d.ranking.iter().filter(|l| l.oscillating && (l.digraph_candidate || !any)) {
        if let Some(l) = loops.iter().find(|l| l.name == lr.name) {
            r.push(format!("{}: {}", l.name, l.result.reason));
        }
    }
    if let Some(best) = d.ranking.first().filter(|b| d.root_cause.is_none() && b.oscillating && b.verdict == Verdict::Nonlinear)
        && driven_through_sp(d, loops, &best.name)
    {
        r.push(format!(
            "{0}'s set point oscillates at this frequency too and its valve is not read as sticky: the bicoherence of \
             e = sp − pv carries the set point's waveform, so {0}'s nonlinearity may come with its set point (an MPC or a \
             cascade master passing another loop's cycle on) and does not make it the source.",
            best.name
        ));
    }
    match &d.root_cause {
        Some(rc) => {
            let best = &d.ranking[0];
            let what = match best.verdict {
                Verdict::Stiction => match best.apparent_stiction_pct {
                    Some(s) => format!("a sticky valve (apparent stiction {s:.1} % of the op range)"),
                    None => "a sticky valve".into(),
                },
                Verdict::Nonlinear => "a nonlinearity in the loop (not the elliptical pv–op pattern of stiction)".into(),
                v => {
                    let valve = loops
                        .iter()
                        .find(|l| &l.name == rc)
                        .and_then(|l| l.stiction.as_ref())
                        .map_or_else(String::new, |a| format!(", and the stiction assessment reads its valve: {}", a.verdict_words()));
                    format!(
                        "the oscillation is confined to {rc}, so its source lies in that loop; the thesis test reads it {}{valve}. \
                         A loop that oscillates on its own is also what tuning that no longer fits its process looks like \
                         (compare `forensics validate`)",
                        if v == Verdict::Linear { "linear" } else { "not computable" }
                    )
                }
            };
            let check = match best.verdict {
                Verdict::Stiction | Verdict::Nonlinear => "Confirm with a valve test before maintenance.",
                _ => "Before maintenance, test the valve and check the loop's tuning against its process.",
            };
            r.push(format!("Conclusion: {rc} is the most likely root cause: {what}. {check}"));
        }
        None => {
            let cands: Vec<String> = d.candidates();
            r.push(format!(
                "Conclusion: no loop shows the nonlinearity of a root cause; candidates to examine, most likely first: {}. \
                 Check their tuning and look for an external disturbance.",
                list(&cands)
            ));
        }
    }
    r
}
