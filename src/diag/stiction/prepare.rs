//! What of a record the methods may use: auto-mode, valid, unsaturated
//! stretches with a pv that is not held, op on its travel scale, the set
//! point's moves, pv's resolution, pv's single-sample spikes mended.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::diag::oscillation::median;

/// Why samples were left out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Exclusion {
    /// pv or op missing or not finite.
    Invalid,
    /// The mode tag says manual (or any mode other than auto and cascade).
    Manual,
    /// op at the end of its travel (within 0.5 %).
    Saturated,
    /// pv repeats the same value longer than its own repeat rate allows: a
    /// frozen transmitter or historian compression (on a coarse pv, only
    /// while op travels more than 20 % of its range: see `frozen_travel`).
    PvHeld,
    /// A usable run too short to analyse.
    Short,
}

/// A left-out stretch, sample indices [start, end).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Excluded {
    /// First sample.
    pub start: usize,
    /// One past the last sample.
    pub end: usize,
    /// Why.
    pub reason: Exclusion,
}

/// pv's resolution and repeats.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct PvQuality {
    /// Share of consecutive valid samples with exactly the same pv.
    pub repeat_share: f64,
    /// Smallest typical non-zero step of pv (its 10th percentile), when pv
    /// repeats in 10 % of samples or more; 0 otherwise.
    pub resolution: f64,
    /// Repeats in 30 % of samples or more: pv is quantised, compressed or
    /// stored on change, and flat stretches or straight segments may be the
    /// historian's, not the process's.
    pub coarse: bool,
}

/// Where op's travel scale (the range S and J are a percentage of) came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ScaleSource {
    /// The op tag's `range` in the plant file.
    PlantFile,
    /// The op tag's `unit` in the plant file: `%` (0–100) or `mA` (4–20).
    Unit,
    /// No range or unit given, and op lies within 0–1 throughout: a
    /// fraction of travel.
    Fraction,
    /// No range or unit given: op lies within 0–100 and is taken as % of
    /// travel.
    Assumed,
    /// op's own units: the plant file gives op a unit that is not a
    /// valve's (a cascade master's op is its slave's set point, in m3/h).
    ForeignUnit,
    /// op's own units: nothing given, and more than a tenth of op lies
    /// below 0 without being pinned there (a mean-centred or normalised
    /// export, a split-range output).
    Centred,
    /// op's own units: nothing given, and op leaves 0–100.
    OpUnits,
}

/// op's travel scale.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct OpScale {
    /// The range [lo, hi] op is a percentage of; `None` in op's own units.
    pub range: Option<[f64; 2]>,
    /// Where it came from.
    pub source: ScaleSource,
    /// op lies outside `range` (more than 2 % of samples beyond 2 % of it):
    /// S and J are then in op's own units.
    pub outside: bool,
}

impl OpScale {
    /// S and J are in % of travel.
    pub fn percent(&self) -> bool {
        self.travel_range().is_some()
    }

    /// The range op was read on as % of travel; `None` in op's own units.
    pub fn travel_range(&self) -> Option<[f64; 2]> {
        self.range.filter(|_| !self.outside)
    }

    /// op's range for a drawing or a width on S's scale: the plant file's
    /// `file_range` for the op tag, else the one the assessment read op on
    /// (its unit's, or the data's), where it has one.
    pub fn drawing_range(scale: Option<&OpScale>, file_range: Option<[f64; 2]>) -> Option<[f64; 2]> {
        file_range.or_else(|| scale.and_then(OpScale::travel_range))
    }
}

/// The prepared record.
pub(crate) struct Prepared {
    /// op on the travel scale: % of the op range, or op's own units.
    pub u: Vec<f64>,
    /// op's travel scale and where it came from.
    pub scale: OpScale,
    pub y: Vec<f64>,
    /// sp − pv where both are valid (NaN elsewhere); −pv without a set point.
    pub e: Vec<f64>,
    /// sp changed at k (by more than rounding).
    pub sp_moves: Vec<bool>,
    /// Share of samples with a set-point move.
    pub sp_move_share: f64,
    pub stretches: Vec<Range<usize>>,
    pub excluded: Vec<Excluded>,
    pub pv: PvQuality,
    /// Samples where pv was a single-sample spike, replaced in `y` by the
    /// mean of its neighbours (see `mend_spikes`).
    pub spikes: Vec<usize>,
}

impl Prepared {
    /// Whether `u` is in % of travel.
    pub fn percent(&self) -> bool {
        self.scale.percent()
    }
}

/// Shortest usable stretch, samples.
pub(crate) const MIN_STRETCH: usize = 50;

/// Prepare a record (`auto[k]`: the controller was in auto or cascade).
pub(crate) fn prepare(
    pv: &[f64],
    op: &[f64],
    sp: Option<&[f64]>,
    auto: Option<&[bool]>,
    op_range: Option<[f64; 2]>,
    op_unit: Option<&str>,
) -> Prepared {
    let n = pv.len();
    let (op_scale, u) = travel_scale(op, op_range, op_unit);
    let percent = op_scale.percent();
    let mut reason: Vec<Option<Exclusion>> = (0..n)
        .map(|k| {
            if !(pv[k].is_finite() && op[k].is_finite()) {
                Some(Exclusion::Invalid)
            } else if auto.is_some_and(|a| !a[k]) {
                Some(Exclusion::Manual)
            } else if percent && !(0.5..=99.5).contains(&u[k]) {
                Some(Exclusion::Saturated)
            } else {
                None
            }
        })
        .collect();
    let mut y = pv.to_vec();
    let spikes = mend_spikes(&mut y, &reason);
    let pv = &y[..];
    let pvq = pv_quality(pv, &reason);
    // Runs of exactly repeated pv longer than the record's own repeat rate
    // makes plausible (a geometric run length, P(run ≥ L) · n < 1 %).
    let p = pvq.repeat_share.clamp(0.005, 0.9);
    let crit = (1.0 + (0.01 / n.max(1) as f64).ln() / p.ln()).ceil().max(4.0) as usize;
    let mut k = 0;
    while k < n {
        let mut j = k + 1;
        while j < n && reason[j].is_none() && reason[k].is_none() && pv[j] == pv[k] {
            j += 1;
        }
        if j - k >= crit && (!pvq.coarse || frozen_travel(&u[k..j], percent)) {
            for r in &mut reason[k..j] {
                *r = Some(Exclusion::PvHeld);
            }
        }
        k = j;
    }
    let mut stretches = Vec::new();
    let mut excluded: Vec<Excluded> = Vec::new();
    let push_ex = |start: usize, end: usize, why: Exclusion, ex: &mut Vec<Excluded>| match ex.last_mut() {
        Some(last) if last.end == start && last.reason == why => last.end = end,
        _ => ex.push(Excluded { start, end, reason: why }),
    };
    let mut k = 0;
    while k < n {
        let mut j = k + 1;
        while j < n && reason[j] == reason[k] {
            j += 1;
        }
        match reason[k] {
            None if j - k >= MIN_STRETCH => stretches.push(k..j),
            None => push_ex(k, j, Exclusion::Short, &mut excluded),
            Some(why) => push_ex(k, j, why, &mut excluded),
        }
        k = j;
    }
    let e: Vec<f64> = match sp {
        Some(sp) => sp.iter().zip(pv).map(|(s, p)| if s.is_finite() && p.is_finite() { s - p } else { f64::NAN }).collect(),
        None => pv.iter().map(|p| -p).collect(),
    };
    let scale = pv.iter().filter(|v| v.is_finite()).fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
    let sp_moves: Vec<bool> = match sp {
        Some(sp) => {
            (0..n).map(|k| k > 0 && sp[k].is_finite() && sp[k - 1].is_finite() && (sp[k] - sp[k - 1]).abs() > 1e-9 * scale).collect()
        }
        None => vec![false; n],
    };
    let sp_move_share = sp_moves.iter().filter(|&&m| m).count() as f64 / n.max(1) as f64;
    Prepared { u, scale: op_scale, y, e, sp_moves, sp_move_share, stretches, excluded, pv: pvq, spikes }
}

/// How far beyond pv's typical increment a single-sample excursion must go,
/// both ways, to be a spike.
const SPIKE_SCALE: f64 = 8.0;

/// Mends pv's single-sample spikes: a sample that leaves both neighbours by
/// more than `SPIKE_SCALE` typical increments, one way then back, while the
/// neighbours agree with each other (within a tenth of the excursion: a
/// fast process decays back over samples, a glitch is gone at once), and
/// it leaves its neighbourhood by twice the neighbourhood's range.
/// A transmitter glitch or a historian's bad value; no valve moves pv out
/// and back within one sample, a stick-slip jump stays. Left in, one spike
/// outweighs a record's residuals: a free valve's Hammerstein fit read
/// LR 2 237 on a benchmark loop with one. The sample is replaced by its
/// neighbours' mean rather than dropped, so that a stretch is not cut in two.
/// The typical increment is the robust s.d. of Δpv (1.4826 × median |Δpv|),
/// or on a coarse pv whose increments are mostly zero, the median non-zero
/// |Δpv|. Returns the mended samples.
fn mend_spikes(y: &mut [f64], reason: &[Option<Exclusion>]) -> Vec<usize> {
    let n = y.len();
    let ok = |k: usize| reason[k].is_none();
    let mut steps: Vec<f64> = (1..n).filter(|&k| ok(k) && ok(k - 1)).map(|k| (y[k] - y[k - 1]).abs()).collect();
    if steps.len() < 20 {
        return Vec::new();
    }
    let mut typical = 1.4826 * median(&mut steps);
    if typical == 0.0 {
        let mut moves: Vec<f64> = steps.into_iter().filter(|&d| d > 0.0).collect();
        if moves.is_empty() {
            return Vec::new();
        }
        typical = median(&mut moves);
    }
    let bar = SPIKE_SCALE * typical;
    let mut mended = Vec::new();
    for k in 1..n.saturating_sub(1) {
        if !(ok(k - 1) && ok(k) && ok(k + 1)) {
            continue;
        }
        let (up, down) = (y[k] - y[k - 1], y[k + 1] - y[k]);
        let across = (y[k + 1] - y[k - 1]).abs();
        if !(up.abs() > bar && down.abs() > bar && up.signum() != down.signum() && across < 0.1 * up.abs().min(down.abs())) {
            continue;
        }
        // Out of its neighbourhood too: twice the range of the three valid
        // samples either side. A compressed pv's straight segments make the
        // typical increment small, and a noisy point the historian kept
        // between two of them is a measurement, not a glitch.
        let near = (k.saturating_sub(3)..(k + 4).min(n)).filter(|&j| j != k && ok(j));
        let (lo, hi) = near.fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), j| (l.min(y[j]), h.max(y[j])));
        let mid = 0.5 * (y[k - 1] + y[k + 1]);
        if (y[k] - mid).abs() > 2.0 * (hi - lo) {
            y[k] = mid;
            mended.push(k);
        }
    }
    mended
}

/// A held pv on a coarse record (quantised or stored on change) is the
/// historian's: a stuck valve's pv holds still too, and that is the
/// evidence. It is a frozen transmitter only when op travels further
/// during it than any stick band of the fit (`FROZEN_TRAVEL_PCT`), as the
/// controller winds up against a reading that never moves.
fn frozen_travel(u: &[f64], percent: bool) -> bool {
    let (lo, hi) = u.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &v| (l.min(v), h.max(v)));
    percent && hi - lo > FROZEN_TRAVEL_PCT
}

/// op travel (% of travel) over a held pv beyond which a coarse record's
/// hold is a frozen transmitter: the Hammerstein grid's largest S.
const FROZEN_TRAVEL_PCT: f64 = 20.0;

/// op in % of its range when it lies in the range (98 % of samples within
/// 2 % of it), else op as it is. The range is the plant file's, else its
/// unit's (`%`, `mA`; another unit is not a valve's travel), else read from
/// the data: a fraction of travel when op lies within 0–1 throughout, op's
/// own units when it goes below 0 unpinned (a mean-centred or normalised
/// export), 0–100 % when it lies within that, op's own units otherwise.
fn travel_scale(op: &[f64], range: Option<[f64; 2]>, unit: Option<&str>) -> (OpScale, Vec<f64>) {
    let finite: Vec<f64> = op.iter().copied().filter(|v| v.is_finite()).collect();
    let within = |[lo, hi]: [f64; 2], slack: f64| {
        let span = hi - lo;
        let inside = finite.iter().filter(|&&v| v >= lo - slack * span && v <= hi + slack * span).count();
        span > 0.0 && span.is_finite() && !finite.is_empty() && inside as f64 >= 0.98 * finite.len() as f64
    };
    let unit = unit.map(str::trim).filter(|u| !u.is_empty());
    let unit_range = unit.map(str::to_ascii_lowercase).and_then(|u| match u.as_str() {
        u if u.starts_with('%') || u == "pct" || u == "percent" => Some([0.0, 100.0]),
        "ma" => Some([4.0, 20.0]),
        _ => None,
    });
    let (range, source) = match (range, unit_range, unit) {
        (Some(r), ..) => (r, ScaleSource::PlantFile),
        (None, Some(r), _) => (r, ScaleSource::Unit),
        // A unit that is not a valve's (a cascade master's op is its
        // slave's set point, in m3/h): op's own units.
        (None, None, Some(_)) => return (OpScale { range: None, source: ScaleSource::ForeignUnit, outside: false }, op.to_vec()),
        (None, None, None) => {
            let (lo, hi) = finite.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| (a.min(v), b.max(v)));
            if hi > lo && lo >= -0.02 && hi <= 1.02 {
                ([0.0, 1.0], ScaleSource::Fraction)
            } else if centred(&finite) {
                return (OpScale { range: None, source: ScaleSource::Centred, outside: false }, op.to_vec());
            } else if !within([0.0, 100.0], 0.02) {
                return (OpScale { range: None, source: ScaleSource::OpUnits, outside: false }, op.to_vec());
            } else {
                ([0.0, 100.0], ScaleSource::Assumed)
            }
        }
    };
    if within(range, 0.02) {
        let [lo, hi] = range;
        (OpScale { range: Some(range), source, outside: false }, op.iter().map(|v| 100.0 * (v - lo) / (hi - lo)).collect())
    } else {
        (OpScale { range: Some(range), source, outside: true }, op.to_vec())
    }
}

/// More than a tenth of op below −0.5 (half a percent under a 0–100 range)
/// without most of it pinned at one value: not a valve's % of travel (a
/// valve below its range is saturated there), a mean-centred export.
fn centred(op: &[f64]) -> bool {
    let mut below: Vec<f64> = op.iter().copied().filter(|&v| v < -0.5).collect();
    if below.len() * 10 <= op.len() {
        return false;
    }
    below.sort_by(f64::total_cmp);
    let (mut best, mut run) = (1, 1);
    for k in 1..below.len() {
        run = if below[k] == below[k - 1] { run + 1 } else { 1 };
        best = best.max(run);
    }
    2 * best < below.len()
}

fn pv_quality(pv: &[f64], reason: &[Option<Exclusion>]) -> PvQuality {
    let mut steps = Vec::new();
    let (mut repeats, mut pairs) = (0usize, 0usize);
    for k in 1..pv.len() {
        if reason[k].is_none() && reason[k - 1].is_none() {
            pairs += 1;
            let d = (pv[k] - pv[k - 1]).abs();
            if d == 0.0 {
                repeats += 1;
            } else {
                steps.push(d);
            }
        }
    }
    let repeat_share = if pairs > 0 { repeats as f64 / pairs as f64 } else { 0.0 };
    let resolution = if repeat_share >= 0.1 && !steps.is_empty() {
        let i = (steps.len() - 1) / 10;
        steps.select_nth_unstable_by(i, f64::total_cmp);
        steps[i]
    } else {
        0.0
    };
    PvQuality { repeat_share, resolution, coarse: repeat_share >= 0.3 }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stretches_leave_out_manual_saturated_and_held() {
        let n = 600;
        let noise = crate::testing::noise(n, 1);
        let mut pv: Vec<f64> = noise.iter().map(|v| 10.0 + 0.1 * v).collect();
        let mut op = vec![50.0; n];
        for (k, o) in op.iter_mut().enumerate() {
            *o = 50.0 + 0.01 * k as f64;
        }
        for o in &mut op[400..460] {
            *o = 100.0;
        }
        for p in &mut pv[200..230] {
            *p = 10.0;
        }
        let auto: Vec<bool> = (0..n).map(|k| !(100..180).contains(&k)).collect();
        let p = prepare(&pv, &op, None, Some(&auto), Some([0.0, 100.0]), None);
        assert!(p.percent());
        let reasons: Vec<(usize, usize, Exclusion)> = p.excluded.iter().map(|e| (e.start, e.end, e.reason)).collect();
        assert!(reasons.contains(&(100, 180, Exclusion::Manual)), "{reasons:?}");
        assert!(reasons.contains(&(200, 230, Exclusion::PvHeld)), "{reasons:?}");
        assert!(reasons.contains(&(400, 460, Exclusion::Saturated)), "{reasons:?}");
        assert_eq!(p.stretches, vec![0..100, 230..400, 460..600]);
        assert!(!p.pv.coarse);
        // op outside its range is used as it is.
        let big: Vec<f64> = op.iter().map(|v| v * 4.0).collect();
        assert!(!prepare(&pv, &big, None, None, None, None).percent());
    }

    /// op's scale without a range in the plant file: its unit, else the
    /// data (a fraction, a mean-centred export, a valve pinned below 0).
    #[test]
    fn op_scale_comes_from_the_unit_or_the_data() {
        let n = 400;
        let op: Vec<f64> = (0..n).map(|k| 40.0 + 10.0 * (0.05 * k as f64).sin()).collect();
        let scale = |op: &[f64], range, unit| travel_scale(op, range, unit);
        let (s, u) = scale(&op, None, None);
        let same = |u: &[f64]| u.iter().zip(&op).all(|(a, b)| (a - b).abs() < 1e-9);
        assert_eq!((s.source, s.range, s.percent()), (ScaleSource::Assumed, Some([0.0, 100.0]), true));
        assert!(same(&u));
        let (s, _) = scale(&op, Some([0.0, 200.0]), Some("mA"));
        assert_eq!((s.source, s.range), (ScaleSource::PlantFile, Some([0.0, 200.0])), "the range wins over the unit");
        // A fraction of travel reads as the same % of travel.
        let frac: Vec<f64> = op.iter().map(|v| v / 100.0).collect();
        let (s, u) = scale(&frac, None, None);
        assert_eq!((s.source, s.percent()), (ScaleSource::Fraction, true));
        assert!(same(&u));
        // 4–20 mA by its unit.
        let ma: Vec<f64> = op.iter().map(|v| 4.0 + 0.16 * v).collect();
        let (s, u) = scale(&ma, None, Some(" mA "));
        assert_eq!((s.source, s.range, s.percent()), (ScaleSource::Unit, Some([4.0, 20.0]), true));
        assert!(same(&u));
        let (s, _) = scale(&ma, None, Some("%"));
        assert_eq!((s.source, s.percent()), (ScaleSource::Unit, true));
        // A cascade master's op, in its slave's units.
        let (s, u) = scale(&op, None, Some("m3/h"));
        assert_eq!((s.source, s.percent()), (ScaleSource::ForeignUnit, false));
        assert_eq!(u, op);
        // Mean-centred: below 0 and not pinned there.
        let centred: Vec<f64> = op.iter().map(|v| (v - 40.0) / 10.0).collect();
        let (s, u) = scale(&centred, None, None);
        assert_eq!((s.source, s.percent()), (ScaleSource::Centred, false));
        assert_eq!(u, centred);
        // A valve pinned below its range (overdrive at −1.5 %) for a third
        // of the record is saturated there, still on the % scale.
        let pinned: Vec<f64> = op.iter().enumerate().map(|(k, &v)| if k < n / 3 { -1.5 } else { v }).collect();
        let (s, _) = scale(&pinned, None, None);
        assert_eq!((s.source, s.percent()), (ScaleSource::Assumed, true));
        let pv = crate::testing::noise(n, 3);
        let p = prepare(&pv, &pinned, None, None, None, None);
        assert!(p.excluded.iter().any(|e| e.reason == Exclusion::Saturated && e.start == 0), "{:?}", p.excluded);
        // Beyond 0–100: op's own units; beyond a given range too, said so.
        let big: Vec<f64> = op.iter().map(|v| 390.0 + v / 10.0).collect();
        assert_eq!(scale(&big, None, None).0.source, ScaleSource::OpUnits);
        let (s, u) = scale(&big, Some([0.0, 100.0]), None);
        assert_eq!((s.source, s.outside, s.percent()), (ScaleSource::PlantFile, true, false));
        assert_eq!(u, big);
    }

    /// On a quantised pv the holds of a stuck valve stay in (they are the
    /// evidence); a hold while op winds up across a fifth of its travel is
    /// a frozen transmitter and goes.
    #[test]
    fn coarse_pv_keeps_stick_holds_and_drops_a_frozen_transmitter() {
        let n = 900;
        let noise = crate::testing::noise(n, 2);
        // Stick-slip: pv holds for 40 samples while op ramps 3 %, then jumps.
        let mut pv = vec![0.0; n];
        let mut op = vec![0.0; n];
        for k in 0..n {
            let cycle = (k / 40) % 2;
            op[k] = 50.0 + if cycle == 0 { 0.075 * (k % 40) as f64 } else { 3.0 - 0.075 * (k % 40) as f64 };
            pv[k] = (10.0 + if cycle == 0 { 0.5 } else { -0.5 } + 0.02 * noise[k]).round();
        }
        // Then the transmitter freezes while op winds up by 30 %.
        for k in 700..800 {
            pv[k] = pv[699];
            op[k] = 50.0 + 0.3 * (k - 700) as f64;
        }
        let p = prepare(&pv, &op, None, None, Some([0.0, 100.0]), None);
        assert!(p.pv.coarse);
        let held: Vec<(usize, usize)> = p.excluded.iter().filter(|e| e.reason == Exclusion::PvHeld).map(|e| (e.start, e.end)).collect();
        assert_eq!(held.len(), 1, "{held:?}");
        assert!(held[0].0 <= 700 && (800..840).contains(&held[0].1), "{held:?}");
        assert!(p.stretches.iter().any(|r| r.start == 0 && r.end >= 680), "{:?}", p.stretches);
    }

    /// A glitch of one sample is mended; a stick-slip jump of the same size
    /// stays, and so does a noisy point a compressing historian kept
    /// between two straight segments.
    #[test]
    fn single_sample_spikes_are_mended_and_jumps_kept() {
        let n = 600;
        let noise = crate::testing::noise(n, 3);
        let mut pv: Vec<f64> = (0..n).map(|k| 10.0 + 0.05 * noise[k] + if k >= 300 { 3.0 } else { 0.0 }).collect();
        let op: Vec<f64> = (0..n).map(|k| 40.0 + 0.01 * k as f64).collect();
        pv[150] += 3.0;
        pv[451] -= 4.0;
        let p = prepare(&pv, &op, None, None, Some([0.0, 100.0]), None);
        assert_eq!(p.spikes, vec![150, 451]);
        assert!((p.y[150] - 10.0).abs() < 0.3 && (p.y[451] - 13.0).abs() < 0.3, "{} {}", p.y[150], p.y[451]);
        assert!((p.y[300] - pv[300]).abs() < 1e-12 && (p.e[150] + p.y[150]).abs() < 1e-12);
        // Straight segments between kept points, one of them a lone noisy
        // sample (as on a benchmark loop: … 50.071 50.139 49.858 50.085
        // 50.019 …): the typical increment is tiny, but the point is within
        // its neighbourhood's swing.
        let mut saw: Vec<f64> = (0..200).map(|k| 50.0 + 0.01 * (k % 20) as f64).collect();
        let kept = [50.006, 49.971, 49.935, 50.003, 50.071, 50.139, 49.858, 50.085, 50.019, 49.952, 49.886, 49.819, 49.893];
        saw[94..107].copy_from_slice(&kept);
        let p = prepare(&saw, &op[..200], None, None, Some([0.0, 100.0]), None);
        assert!(p.spikes.is_empty(), "{:?}", p.spikes);
    }
}
