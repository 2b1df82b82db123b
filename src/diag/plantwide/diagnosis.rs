//! From per-window peaks to one ranked diagnosis per oscillation, with the
//! reasoning in words (§3.6: detect, then narrow the root cause down with
//! the digraph, the OCI and the stiction test).
//!
//! Ranking of the loops of an oscillation (docs/oscillation.md,
//! "Diagnosis"): loops the digraph allows (their reachability row covers
//! every oscillating loop) before the others; then by verdict (stiction,
//! other nonlinearity, linear, not computable); then by the largest OCI of
//! the loop's tags; then by name. The root cause is named only when the
//! best loop is allowed by the digraph and is nonlinear: a linear loop can
//! carry an oscillation but rarely starts a plant-wide one (§3.2.1), and
//! without that evidence the report lists candidates and says why it stops.

use serde::Serialize;

use super::{LoopMap, LoopReport, WindowReport};
use crate::diag::nonlinearity::Verdict;
use crate::diag::topology::Digraph;
use crate::frame::{human_duration, rfc3339};
use crate::plant::Plant;

/// Peaks of several windows at one frequency: `(window, peak)` indices,
/// the strongest first.
#[derive(Debug, Clone)]
pub(crate) struct Group {
    pub members: Vec<(usize, usize)>,
}

impl Group {
    fn strongest<'a>(&self, w: &'a [WindowReport]) -> (&'a WindowReport, &'a super::PeakReport) {
        let (i, p) = self.members[0];
        (&w[i], &w[i].peaks[p])
    }

    pub(crate) fn cycles_per_sample(&self, w: &[WindowReport]) -> f64 {
        self.strongest(w).1.cycles_per_sample
    }

    /// Oscillating tags over all member windows, with how many windows each
    /// oscillates in, in order of first appearance in the strongest window.
    fn tags(&self, w: &[WindowReport]) -> Vec<(String, usize)> {
        let mut out: Vec<(String, usize)> = Vec::new();
        for &(i, p) in &self.members {
            for t in &w[i].peaks[p].oscillating {
                match out.iter_mut().find(|(x, _)| x == t) {
                    Some((_, n)) => *n += 1,
                    None => out.push((t.clone(), 1)),
                }
            }
        }
        out
    }

    pub(crate) fn loops(&self, w: &[WindowReport]) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for &(i, p) in &self.members {
            for l in &w[i].peaks[p].oscillating_loops {
                if !out.contains(l) {
                    out.push(l.clone());
                }
            }
        }
        out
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
            None => groups.push(Group { members: vec![m] }),
        }
    }
    groups
}

/// One oscillation, diagnosed.
#[derive(Debug, Clone, Serialize)]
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
    /// When its frequency is n times that of a stronger oscillation
    /// (n = 2 … 4, within the grouping tolerance): that oscillation's rank.
    /// A harmonic says the wave is not sinusoidal, itself a sign of a
    /// nonlinearity (§3.2.1).
    pub harmonic_of: Option<usize>,
    /// The n of `harmonic_of`.
    pub harmonic: Option<usize>,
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
    /// Loops whose reachability row covers every oscillating loop (§3.5.4);
    /// empty without a plant file or when no loop oscillates.
    pub digraph_candidates: Vec<String>,
    /// When no loop reaches every oscillating loop: the loops that reach the
    /// most of them (at least two). One weakly flagged loop (a noise tag
    /// passing the χ² test) must not hide the source.
    pub partial_candidates: Vec<String>,
    /// The oscillating loops the first partial candidate cannot reach: a
    /// second source, or a weak or false detection.
    pub unexplained_loops: Vec<String>,
    /// Every oscillating or digraph-candidate loop, most likely root cause first.
    pub ranking: Vec<LoopRank>,
    /// The loop named as the root cause, when the evidence allows it.
    pub root_cause: Option<String>,
    /// The reasoning, one sentence per step.
    pub reasoning: Vec<String>,
}

/// A tag's OCI.
#[derive(Debug, Clone, Serialize)]
pub struct OciRank {
    /// The tag.
    pub tag: String,
    /// OCI_j(ω) (Eq. 3.1).
    pub oci: f64,
    /// Above the OCI rule's limit.
    pub candidate: bool,
}

/// A loop's standing in an oscillation's diagnosis.
#[derive(Debug, Clone, Serialize)]
pub struct LoopRank {
    /// Loop name.
    #[serde(rename = "loop")]
    pub name: String,
    /// It oscillates (one of its tags is in the χ² set).
    pub oscillating: bool,
    /// The digraph allows it as the single root cause: it reaches every
    /// oscillating loop, or, when no loop does, as many as any loop.
    pub digraph_candidate: bool,
    /// Its nonlinearity verdict.
    pub verdict: Verdict,
    /// Apparent stiction, % of the op range, when measured.
    pub apparent_stiction_pct: Option<f64>,
    /// Largest OCI of its tags in the strongest window.
    pub max_oci: Option<f64>,
}

impl Diagnosis {
    /// The loops the report offers as root-cause candidates: the ranking,
    /// restricted to digraph candidates (full or partial) when there are any.
    pub(crate) fn candidates(&self) -> Vec<String> {
        let any = !self.digraph_candidates.is_empty() || !self.partial_candidates.is_empty();
        let allowed = |r: &&LoopRank| !any || r.digraph_candidate;
        self.ranking.iter().filter(allowed).map(|r| r.name.clone()).collect()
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

/// Whether `f` is n·`f0` (n = 2 … 4) within the grouping tolerance.
fn harmonic(f: f64, f0: f64, tol: f64, bins: f64) -> Option<usize> {
    (2..=4).find(|&n| (f - n as f64 * f0).abs() <= (tol * n as f64 * f0).max(bins))
}

pub(crate) fn diagnose(
    groups: &[Group],
    windows: &[WindowReport],
    loops: &[LoopReport],
    digraph: Option<&Digraph>,
    plant: Option<&Plant>,
    tol: f64,
) -> Vec<Diagnosis> {
    let loop_of = LoopMap::new(plant);
    let names: Vec<String> = plant.map(|p| p.file.loops.iter().map(|l| l.name.clone()).collect()).unwrap_or_default();
    let has_edges = plant.is_some_and(|p| !p.file.edges.is_empty());
    groups
        .iter()
        .enumerate()
        .map(|(rank, g)| {
            let (w0, p0) = g.strongest(windows);
            let tags = g.tags(windows);
            let osc_tags: Vec<String> = tags.iter().map(|(t, _)| t.clone()).collect();
            let osc_loops = loop_of.loops_of(&osc_tags);
            let mut oci: Vec<OciRank> =
                p0.tags.iter().filter_map(|t| t.oci.map(|oci| OciRank { tag: t.tag.clone(), oci, candidate: t.oci_candidate })).collect();
            oci.sort_by(|a, b| b.oci.total_cmp(&a.oci).then_with(|| a.tag.cmp(&b.tag)));
            let idx: Vec<usize> = osc_loops.iter().filter_map(|l| names.iter().position(|n| n == l)).collect();
            let digraph_candidates: Vec<String> = match digraph {
                Some(d) if !idx.is_empty() => d.root_cause_candidates(&idx).into_iter().map(|i| names[i].clone()).collect(),
                _ => Vec::new(),
            };
            let (partial_candidates, unexplained_loops) = match digraph {
                Some(d) if digraph_candidates.is_empty() && idx.len() > 2 => partial_cover(d, &idx, &names),
                _ => (Vec::new(), Vec::new()),
            };
            let allowed: &[String] = if digraph_candidates.is_empty() { &partial_candidates } else { &digraph_candidates };
            let mut considered: Vec<String> = osc_loops.clone();
            considered.extend(allowed.iter().filter(|c| !osc_loops.contains(c)).cloned());
            let mut ranking: Vec<LoopRank> = considered
                .iter()
                .map(|name| {
                    let lr = loops.iter().find(|l| &l.name == name);
                    let max_oci = oci.iter().filter(|o| loop_of.of(&o.tag) == Some(name.as_str())).map(|o| o.oci).reduce(f64::max);
                    LoopRank {
                        name: name.clone(),
                        oscillating: osc_loops.contains(name),
                        digraph_candidate: allowed.contains(name),
                        verdict: lr.map_or(Verdict::NotComputable, LoopReport::verdict),
                        apparent_stiction_pct: lr.and_then(|l| l.result.apparent_stiction_pct),
                        max_oci,
                    }
                })
                .collect();
            ranking.sort_by(|a, b| {
                (b.digraph_candidate && has_edges)
                    .cmp(&(a.digraph_candidate && has_edges))
                    .then(verdict_rank(a.verdict).cmp(&verdict_rank(b.verdict)))
                    .then(b.max_oci.unwrap_or(f64::NEG_INFINITY).total_cmp(&a.max_oci.unwrap_or(f64::NEG_INFINITY)))
                    .then_with(|| a.name.cmp(&b.name))
            });
            let first = g.members.iter().map(|&(i, _)| i).min().unwrap_or(0);
            let last = g.members.iter().map(|&(i, _)| i).max().unwrap_or(0);
            let mut seen_in: Vec<usize> = g.members.iter().map(|&(i, _)| i).collect();
            seen_in.sort_unstable();
            seen_in.dedup();
            let bins = 2.0 / w0.samples as f64;
            let harmonic_of = groups[..rank]
                .iter()
                .enumerate()
                .find_map(|(j, h)| harmonic(p0.cycles_per_sample, h.cycles_per_sample(windows), tol, bins).map(|n| (j + 1, n)));
            let mut d = Diagnosis {
                rank: rank + 1,
                cycles_per_sample: p0.cycles_per_sample,
                period_s: p0.period_s,
                period_samples: p0.period_samples,
                envelope: p0.envelope,
                strongest_window: w0.label.clone(),
                windows: seen_in.len(),
                harmonic_of: harmonic_of.map(|h| h.0),
                harmonic: harmonic_of.map(|h| h.1),
                first_seen: rfc3339(windows[first].start_ns),
                last_seen: rfc3339(windows[last].end_ns),
                oscillating_tags: osc_tags,
                oscillating_loops: osc_loops,
                oci_ranking: oci,
                digraph_candidates,
                partial_candidates,
                unexplained_loops,
                ranking,
                root_cause: None,
                reasoning: Vec::new(),
            };
            d.root_cause = root_cause(&d, has_edges);
            d.reasoning = reasoning(&d, w0, &tags, windows.len(), loops, has_edges);
            d
        })
        .collect()
}

/// The loops reaching the most of the oscillating loops `idx` (at least two
/// of them, else none), by name, and the oscillating loops the first cannot
/// reach.
fn partial_cover(d: &Digraph, idx: &[usize], names: &[String]) -> (Vec<String>, Vec<String>) {
    let cover = |i: usize| idx.iter().filter(|&&j| i == j || d.reaches(i, j)).count();
    let best = (0..names.len()).map(cover).max().unwrap_or(0);
    if best < 2 {
        return (Vec::new(), Vec::new());
    }
    let mut partial: Vec<usize> = (0..names.len()).filter(|&i| cover(i) == best).collect();
    partial.sort_by(|&a, &b| names[a].cmp(&names[b]));
    let first = partial[0];
    let unexplained = idx.iter().filter(|&&j| !(first == j || d.reaches(first, j))).map(|&j| names[j].clone()).collect();
    (partial.into_iter().map(|i| names[i].clone()).collect(), unexplained)
}

fn root_cause(d: &Diagnosis, has_edges: bool) -> Option<String> {
    let best = d.ranking.first()?;
    let allowed = best.digraph_candidate || !has_edges;
    (allowed && matches!(best.verdict, Verdict::Stiction | Verdict::Nonlinear)).then(|| best.name.clone())
}

fn list(xs: &[String]) -> String {
    match xs.len() {
        0 => "none".into(),
        1 => xs[0].clone(),
        n => format!("{} and {}", xs[..n - 1].join(", "), xs[n - 1]),
    }
}

fn reasoning(
    d: &Diagnosis,
    w0: &WindowReport,
    tags: &[(String, usize)],
    n_windows: usize,
    loops: &[LoopReport],
    has_edges: bool,
) -> Vec<String> {
    let mut r = Vec::new();
    let seen = if n_windows > 1 {
        format!(" It is found in {} of {} windows, from {} to {}.", d.windows, n_windows, d.first_seen, d.last_seen)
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
            "Its frequency is {n} times that of oscillation {of}: it is most likely a harmonic of that one (a non-sinusoidal \
             wave, itself a sign of a nonlinearity), not a separate source."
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
        if d.digraph_candidates.is_empty() && !d.partial_candidates.is_empty() {
            r.push(format!(
                "No single loop can reach all of them in the control-loop digraph (§3.5); {} reach{} all but {}. Either {} \
                 a second source, or {} found oscillating only weakly (look at {} statistics): the ranking below takes {} as \
                 the candidates.",
                list(&d.partial_candidates),
                if d.partial_candidates.len() == 1 { "es" } else { "" },
                list(&d.unexplained_loops),
                if d.unexplained_loops.len() == 1 { "that loop has" } else { "those loops have" },
                if d.unexplained_loops.len() == 1 { "it was" } else { "they were" },
                if d.unexplained_loops.len() == 1 { "its" } else { "their" },
                if d.partial_candidates.len() == 1 { "it" } else { "them" },
            ));
        } else if d.digraph_candidates.is_empty() {
            r.push(
                "No single loop can reach all of them in the control-loop digraph (§3.5): either the oscillation has several \
                 sources, enters from outside the loops described, or the plant file misses an interaction."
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
    } else {
        r.push("The plant file has no interaction edges, so the digraph cannot narrow the candidates down.".into());
    }
    let any = !d.digraph_candidates.is_empty() || !d.partial_candidates.is_empty();
    for lr in d.ranking.iter().filter(|l| l.digraph_candidate || !any) {
        if let Some(l) = loops.iter().find(|l| l.name == lr.name) {
            r.push(format!("{}: {}", l.name, l.result.reason));
        }
    }
    match &d.root_cause {
        Some(rc) => {
            let best = &d.ranking[0];
            let what = match best.verdict {
                Verdict::Stiction => match best.apparent_stiction_pct {
                    Some(s) => format!("a sticky valve (apparent stiction {s:.1} % of the op range)"),
                    None => "a sticky valve".into(),
                },
                _ => "a nonlinearity in the loop (not the elliptical pv–op pattern of stiction)".into(),
            };
            r.push(format!("Conclusion: {rc} is the most likely root cause: {what}. Confirm with a valve test before maintenance."));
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
