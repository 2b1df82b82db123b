//! Operating statistics of an MPC application (§7.4, §7.6): limit activation
//! of the MV and CV LP targets (Tables 7.7, 7.8, 7.16), CV limit violations
//! (Table 7.9) and the variance with the MPC on against off (Table 7.15).
//!
//! Definitions (the thesis leaves them open, errata ch. 7; `docs/audit.md`):
//! - *Operating range* at a sample: high − low limit when both exist there;
//!   otherwise the tag's `range` from the plant file.
//! - *At a limit*: an LP target within `tolerance_pct` % of the operating
//!   range of the limit (§7.4.1: *at* its limit). *Limit activation* is the
//!   share of MPC-on samples (with a valid target and limit) at that limit.
//!   A target further beyond a limit is *out of limits* (§7.6.2) and counts
//!   there only: each sample is at the high limit, at the low limit, out of
//!   limits or free, once.
//! - *Violation*: v(t) = max(0, y − high) + max(0, low − y), the measurement
//!   beyond a limit, with no tolerance. Average violation is reported two
//!   ways (mean of v over violating samples, and over all MPC-on samples),
//!   peak is max v; all in % of the operating range at that sample.
//! - *Variance on/off* (Table 7.15): the variance of all MPC-on samples
//!   about their mean against that of all MPC-off samples about theirs, as
//!   the thesis computes it; the two means (the operating points) and
//!   sample counts are reported beside. Because a drifting CV's variance
//!   grows with the length of the stretch, the comparison is also made on
//!   equal footing: each contiguous on (off) stretch is cut into blocks of
//!   `variance_block_s` (a last piece shorter than half a block joins the
//!   previous one), each block about its own mean, pooled
//!   (Σ squares / Σ (n_b − 1)). The blocked figure discards what varies
//!   slower than a block, so it measures regulation within a block only.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Options of the operating statistics. Defaults in the field docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct LimitOptions {
    /// An LP target is at a limit within this share of the operating range, %.
    /// Default 1.
    pub tolerance_pct: f64,
    /// Block length of the equal-footing variance comparison, s. Default
    /// 86 400 (one day: blocks hold the diurnal swing and the MPC's moves).
    pub variance_block_s: f64,
    /// An MV is "stuck" when its LP target sits at the limit its cost action
    /// pushes to at least this share of MPC-on time, %. Default 90.
    pub stuck_pct: f64,
}

impl Default for LimitOptions {
    fn default() -> Self {
        LimitOptions { tolerance_pct: 1.0, variance_block_s: 86_400.0, stuck_pct: 90.0 }
    }
}

impl LimitOptions {
    /// Check the values.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the field.
    pub fn validate(&self) -> Result<()> {
        if !(self.tolerance_pct >= 0.0 && self.tolerance_pct < 100.0) {
            return Err(Error::BadOption { option: "limits.tolerance_pct", detail: format!("{} must be in [0, 100)", self.tolerance_pct) });
        }
        if !(self.variance_block_s.is_finite() && self.variance_block_s > 0.0) {
            return Err(Error::BadOption {
                option: "limits.variance_block_s",
                detail: format!("{} must be a positive number of seconds", self.variance_block_s),
            });
        }
        if !(self.stuck_pct > 0.0 && self.stuck_pct <= 100.0) {
            return Err(Error::BadOption { option: "limits.stuck_pct", detail: format!("{} must be in (0, 100]", self.stuck_pct) });
        }
        Ok(())
    }
}

/// A signal with its validity.
#[derive(Debug, Clone, Copy)]
pub struct Signal<'a> {
    /// Values.
    pub value: &'a [f64],
    /// Validity.
    pub valid: &'a [bool],
}

impl Signal<'_> {
    /// The value at `t` when valid and finite.
    pub fn at(&self, t: usize) -> Option<f64> {
        (self.valid[t] && self.value[t].is_finite()).then(|| self.value[t])
    }
}

/// A limit: none, a constant or a tag.
#[derive(Debug, Clone, Copy)]
pub enum LimitSeries<'a> {
    /// No limit.
    None,
    /// A constant.
    Const(f64),
    /// A tag.
    Tag(Signal<'a>),
}

impl LimitSeries<'_> {
    /// The limit at `t`, when known.
    pub fn at(&self, t: usize) -> Option<f64> {
        match self {
            LimitSeries::None => None,
            LimitSeries::Const(c) => Some(*c),
            LimitSeries::Tag(s) => s.at(t),
        }
    }

    /// Whether there is a limit at all.
    pub fn exists(&self) -> bool {
        !matches!(self, LimitSeries::None)
    }
}

/// One MV or CV as the statistics see it.
#[derive(Debug, Clone, Copy)]
pub struct Variable<'a> {
    /// The measurement (CV) or set point (MV).
    pub value: Signal<'a>,
    /// LP target (for an MV without one, its set point).
    pub lp: Option<Signal<'a>>,
    /// High limit.
    pub high: LimitSeries<'a>,
    /// Low limit.
    pub low: LimitSeries<'a>,
    /// The plant file's tag range `[low, high]`.
    pub tag_range: Option<[f64; 2]>,
}

impl Variable<'_> {
    /// The operating range at `t` (module docs).
    pub fn range_at(&self, t: usize) -> Option<f64> {
        if let (Some(h), Some(l)) = (self.high.at(t), self.low.at(t))
            && h > l
        {
            return Some(h - l);
        }
        self.tag_range.map(|[l, h]| h - l).filter(|r| *r > 0.0)
    }

    /// The violation v(t) ≥ 0 of the measurement, when it and a limit are known.
    pub fn violation_at(&self, t: usize) -> Option<f64> {
        let y = self.value.at(t)?;
        let (h, l) = (self.high.at(t), self.low.at(t));
        if h.is_none() && l.is_none() {
            return None;
        }
        Some(h.map_or(0.0, |h| (y - h).max(0.0)) + l.map_or(0.0, |l| (l - y).max(0.0)))
    }
}

/// Counts of MPC-on samples an LP target is at its high or low limit,
/// beyond a limit by more than the tolerance, or free; each sample in one.
pub fn activation(v: &Variable<'_>, on: &[bool], span: std::ops::Range<usize>, tolerance_pct: f64) -> Activation {
    let mut a = Activation::default();
    let Some(lp) = v.lp else { return a };
    let (mut nh, mut nl) = (0usize, 0usize);
    for t in span {
        if !on[t] {
            continue;
        }
        let Some(x) = lp.at(t) else { continue };
        let Some(range) = v.range_at(t) else { continue };
        let tol = tolerance_pct / 100.0 * range;
        a.samples += 1;
        let (h, l) = (v.high.at(t), v.low.at(t));
        let above = h.is_some_and(|h| x > h + tol);
        let below = l.is_some_and(|l| x < l - tol);
        let at_high = !above && h.is_some_and(|h| x >= h - tol);
        let at_low = !below && l.is_some_and(|l| x <= l + tol);
        nh += usize::from(h.is_some());
        nl += usize::from(l.is_some());
        a.high += usize::from(at_high);
        a.low += usize::from(at_low);
        a.beyond += usize::from(above || below);
        a.free += usize::from(!at_high && !at_low && !above && !below);
    }
    a.high_n = nh;
    a.low_n = nl;
    a
}

/// Counts behind the activation percentages.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Activation {
    /// MPC-on samples with a valid target and operating range.
    pub samples: usize,
    /// …of which with a known high limit.
    pub high_n: usize,
    /// …of which with a known low limit.
    pub low_n: usize,
    /// At the high limit (within the tolerance, not beyond it).
    pub high: usize,
    /// At the low limit (within the tolerance, not beyond it).
    pub low: usize,
    /// Beyond a limit by more than the tolerance.
    pub beyond: usize,
    /// At neither limit and not beyond one.
    pub free: usize,
}

/// `x` when it is a finite number: a variance of 1e300-sized values does not
/// fit in f64, and is then `None` (JSON `null`), never infinity.
pub fn finite(x: Option<f64>) -> Option<f64> {
    x.filter(|v| v.is_finite())
}

/// `100 k / n`, `None` for n = 0.
pub fn pct(k: usize, n: usize) -> Option<f64> {
    (n > 0).then(|| 100.0 * k as f64 / n as f64)
}

impl Activation {
    /// High-limit activation, %.
    pub fn high_pct(&self) -> Option<f64> {
        pct(self.high, self.high_n)
    }
    /// Low-limit activation, %.
    pub fn low_pct(&self) -> Option<f64> {
        pct(self.low, self.low_n)
    }
    /// Beyond a limit, %.
    pub fn beyond_pct(&self) -> Option<f64> {
        pct(self.beyond, self.samples)
    }
    /// At neither limit, %.
    pub fn free_pct(&self) -> Option<f64> {
        pct(self.free, self.samples)
    }
}

/// Violation statistics of a CV over MPC-on samples (Table 7.9).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Violations {
    /// MPC-on samples with a known measurement, limit and range.
    pub samples: usize,
    /// …of which violating (v > 0).
    pub violating: usize,
    /// Σ v/range over violating samples.
    pub sum_ratio: f64,
    /// max v/range.
    pub peak_ratio: f64,
    /// Median operating range over the samples.
    pub range: Option<f64>,
}

impl Violations {
    /// Share of samples out of limits, %.
    pub fn out_pct(&self) -> Option<f64> {
        pct(self.violating, self.samples)
    }
    /// Mean violation over the violating samples, % of range (0 when none).
    pub fn average_pct(&self) -> Option<f64> {
        finite((self.samples > 0).then(|| if self.violating > 0 { 100.0 * self.sum_ratio / self.violating as f64 } else { 0.0 }))
    }
    /// Mean violation over all samples, % of range.
    pub fn average_all_pct(&self) -> Option<f64> {
        finite((self.samples > 0).then(|| 100.0 * self.sum_ratio / self.samples as f64))
    }
    /// Peak violation, % of range.
    pub fn peak_pct(&self) -> Option<f64> {
        finite((self.samples > 0).then(|| 100.0 * self.peak_ratio))
    }
}

/// The violations of `v` over the MPC-on samples of `span`.
pub fn violations(v: &Variable<'_>, on: &[bool], span: std::ops::Range<usize>) -> Violations {
    let mut out = Violations::default();
    let mut ranges = Vec::new();
    for t in span {
        if !on[t] {
            continue;
        }
        let (Some(x), Some(r)) = (v.violation_at(t), v.range_at(t)) else { continue };
        out.samples += 1;
        ranges.push(r);
        if x > 0.0 {
            out.violating += 1;
            out.sum_ratio += x / r;
            out.peak_ratio = out.peak_ratio.max(x / r);
        }
    }
    if !ranges.is_empty() {
        ranges.sort_by(f64::total_cmp);
        out.range = finite(Some(ranges[ranges.len() / 2]));
    }
    out
}

/// Variance with the MPC on and off (module docs).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VarianceOnOff {
    /// Variance of all on samples about their mean (Table 7.15).
    pub on: Option<f64>,
    /// The same, MPC off.
    pub off: Option<f64>,
    /// Pooled within-block variance, MPC on.
    pub blocked_on: Option<f64>,
    /// Pooled within-block variance, MPC off.
    pub blocked_off: Option<f64>,
    /// Mean with the MPC on (its operating point).
    pub mean_on: Option<f64>,
    /// Mean with the MPC off.
    pub mean_off: Option<f64>,
    /// Samples used, on.
    pub on_samples: usize,
    /// Samples used, off.
    pub off_samples: usize,
}

impl VarianceOnOff {
    /// 100 (1 − on/off), % (Table 7.15).
    pub fn reduction_pct(&self) -> Option<f64> {
        reduction(self.on, self.off)
    }
    /// The same from the blocked variances.
    pub fn blocked_reduction_pct(&self) -> Option<f64> {
        reduction(self.blocked_on, self.blocked_off)
    }
}

fn reduction(on: Option<f64>, off: Option<f64>) -> Option<f64> {
    let (on, off) = (on?, off?);
    (off > 0.0).then(|| 100.0 * (1.0 - on / off)).filter(|r| r.is_finite())
}

/// Variance of `x` with the MPC on against off over `span`; `known` marks
/// samples whose MPC status is known (unknown ones belong to neither);
/// `block` in samples.
pub fn variance_on_off(x: Signal<'_>, on: &[bool], known: &[bool], span: std::ops::Range<usize>, block: usize) -> VarianceOnOff {
    let mut out = VarianceOnOff::default();
    let block = block.max(2);
    for state in [true, false] {
        // Contiguous stretches of this state with a valid x.
        let mut stretches: Vec<Vec<f64>> = Vec::new();
        let mut cur: Vec<f64> = Vec::new();
        for t in span.clone() {
            match x.at(t).filter(|_| known[t] && on[t] == state) {
                Some(v) => cur.push(v),
                None => {
                    if !cur.is_empty() {
                        stretches.push(std::mem::take(&mut cur));
                    }
                }
            }
        }
        if !cur.is_empty() {
            stretches.push(cur);
        }
        let all: Vec<f64> = stretches.iter().flatten().copied().collect();
        let mean = finite((!all.is_empty()).then(|| all.iter().sum::<f64>() / all.len() as f64));
        let plain = sample_variance(&all);
        let (mut ss, mut dof) = (0.0, 0usize);
        for s in &stretches {
            for b in blocks(s.len(), block) {
                if b.len() >= 2 {
                    ss += sum_sq(&s[b.clone()]);
                    dof += b.len() - 1;
                }
            }
        }
        let pooled = finite((dof > 0).then(|| ss / dof as f64));
        if state {
            (out.on, out.blocked_on, out.mean_on, out.on_samples) = (plain, pooled, mean, all.len());
        } else {
            (out.off, out.blocked_off, out.mean_off, out.off_samples) = (plain, pooled, mean, all.len());
        }
    }
    out
}

/// The sample variance Σ (x − x̄)²/(n − 1): `None` below two values or when
/// f64 cannot hold it.
pub(super) fn sample_variance(x: &[f64]) -> Option<f64> {
    finite((x.len() >= 2).then(|| sum_sq(x) / (x.len() - 1) as f64))
}

/// Σ (x − x̄)².
fn sum_sq(x: &[f64]) -> f64 {
    let m = x.iter().sum::<f64>() / x.len() as f64;
    x.iter().map(|v| (v - m).powi(2)).sum()
}

/// Blocks of `block` samples over `0..n`; a last piece shorter than half a
/// block joins the previous one.
pub fn blocks(n: usize, block: usize) -> Vec<std::ops::Range<usize>> {
    let mut out = Vec::new();
    let mut s = 0;
    while s < n {
        let e = (s + block).min(n);
        if e - s < block.div_ceil(2) && !out.is_empty() {
            let last: &mut std::ops::Range<usize> = out.last_mut().expect("non-empty");
            last.end = e;
        } else {
            out.push(s..e);
        }
        s = e;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn short_tails_join_the_previous_block() {
        assert_eq!(blocks(10, 4), vec![0..4, 4..8, 8..10]);
        assert_eq!(blocks(9, 4), vec![0..4, 4..9]);
        assert_eq!(blocks(3, 4), vec![0..3]);
    }

    #[test]
    fn activation_counts_each_target_once_at_or_beyond_a_limit() {
        let lp = [10.0, 9.95, 9.0, 0.0, 11.0];
        let ok = [true; 5];
        let v = Variable {
            value: Signal { value: &lp, valid: &ok },
            lp: Some(Signal { value: &lp, valid: &ok }),
            high: LimitSeries::Const(10.0),
            low: LimitSeries::Const(0.0),
            tag_range: None,
        };
        let a = activation(&v, &[true; 5], 0..5, 1.0);
        // 11 is beyond the high limit, not at it: counted once, out of limits.
        assert_eq!((a.high, a.low, a.beyond, a.free, a.samples), (2, 1, 1, 1, 5));
        let w = violations(&v, &[true; 5], 0..5);
        assert_eq!(w.violating, 1);
        assert!((w.peak_pct().unwrap() - 10.0).abs() < 1e-12 && (w.average_all_pct().unwrap() - 2.0).abs() < 1e-12);
    }
}
