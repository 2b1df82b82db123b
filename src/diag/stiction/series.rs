//! One plant loop's record taken from the time grid: the input of
//! [`super::assess`] for `oscillation`, `stiction` and the audit alike.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::StictionInput;
use crate::frame::TagFrame;
use crate::plant::{Loop, Plant};

/// One of a loop's tags that the historian stores on change (its holes on
/// the grid short and many, `segment::stored_on_change`; a mode tag with
/// any hole), held from its last sample as `--hold` would hold it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct HeldTag {
    /// The tag.
    pub tag: String,
    /// The longest hole filled, grid points; `None` for a mode tag (a
    /// state until it changes, any hole).
    pub limit: Option<usize>,
    /// Grid points filled.
    pub filled: usize,
}

/// A loop's pv, op, sp and auto flags over a range of the grid (invalid
/// samples NaN), owned.
#[derive(Debug, Clone)]
pub struct LoopSeries {
    /// Loop name.
    pub name: String,
    /// Process value.
    pub pv: Vec<f64>,
    /// Controller output.
    pub op: Vec<f64>,
    /// Set point, when the plant names a tag the log holds.
    pub sp: Option<Vec<f64>>,
    /// Auto or cascade per sample, from the mode tag (with the loop's
    /// mode codes); `None` without a mode tag.
    pub auto: Option<Vec<bool>>,
    /// op's range from the plant file's tag entry.
    pub op_range: Option<[f64; 2]>,
    /// The op tag's unit in the plant file.
    pub op_unit: Option<String>,
    /// The loop's tags held on the grid as stored on change.
    pub held: Vec<HeldTag>,
    /// Grid period, seconds.
    pub period_s: f64,
    /// The plant file's `kind` and `integrating`.
    pub kind: Option<super::LoopKind>,
    /// See `kind`.
    pub integrating: Option<bool>,
}

impl LoopSeries {
    /// The loop `l` of `plant` over `range` of `frame`.
    ///
    /// # Errors
    /// Why the loop cannot be assessed (no op, a tag missing from the log),
    /// in words.
    pub fn from_frame(frame: &TagFrame, plant: &Plant, l: &Loop, range: Range<usize>) -> std::result::Result<LoopSeries, String> {
        let op_tag = l.op.as_deref().ok_or("the plant file names no op tag for the loop")?;
        let signals: Vec<&str> = [Some(l.pv.as_str()), Some(op_tag), l.sp.as_deref()].into_iter().flatten().collect();
        // Grid points where the historian stored one of the loop's signals:
        // it was up there.
        let columns: Vec<usize> = signals.iter().filter_map(|t| frame.column(t)).collect();
        let mut alive = vec![0usize; range.len() + 1];
        for k in 0..range.len() {
            let up = columns.iter().any(|&j| frame.valid[j][range.start + k]);
            alive[k + 1] = alive[k] + usize::from(up);
        }
        let mut held = Vec::new();
        // A tag the historian stores on change, with no hold of the user's
        // (none filled anything), is held on the grid as `--hold` would hold
        // it: a compressed record is the rule, and left with holes it reads
        // as mostly invalid. A hole longer than the tag's usual ones is held
        // too while another of the loop's signals was stored (the historian
        // was up, the value did not move: a stuck valve's pv is such a
        // hole); one that silences them all is an outage and stays. A mode
        // tag is a state, held until it changes whatever hold the user gave
        // (`--hold 2min` for every tag would leave a mode written once an
        // hour mostly unknown, so manual).
        let mut col = |tag: &str, state: bool| -> Option<Vec<f64>> {
            let j = frame.column(tag)?;
            let mut v: Vec<f64> = frame.columns[j][range.clone()]
                .iter()
                .zip(&frame.valid[j][range.clone()])
                .map(|(&v, &ok)| if ok && v.is_finite() { v } else { f64::NAN })
                .collect();
            // Grid points without a sample (a bad-quality sample is not a hole).
            let holes: Vec<bool> = range.clone().map(|k| !frame.valid[j][k] && !frame.columns[j][k].is_finite()).collect();
            let holes = crate::frame::runs(&holes, true);
            let limit = if state {
                Some(usize::MAX)
            } else if frame.stats.get(j).is_some_and(|s| s.held > 0) {
                None
            } else {
                // Judged as `segment` judges a tag's holes.
                let mut lens: Vec<usize> = holes.iter().map(|r| r.len()).collect();
                lens.sort_unstable();
                crate::segment::stored_on_change(&lens)
            };
            let Some(limit) = limit else { return Some(v) };
            let (mut filled, mut longest) = (0, 0);
            for r in holes {
                // Held from a sample before it, if it is short or the
                // historian was up.
                if r.start > 0 && v[r.start - 1].is_finite() && (r.len() <= limit || alive[r.end] > alive[r.start]) {
                    let last = v[r.start - 1];
                    v[r.clone()].fill(last);
                    filled += r.len();
                    longest = longest.max(r.len());
                }
            }
            if filled > 0 {
                held.push(HeldTag { tag: tag.to_string(), limit: (!state).then_some(longest), filled });
            }
            Some(v)
        };
        let pv = col(&l.pv, false).ok_or_else(|| format!("tag {} is not in the log", l.pv))?;
        let op = col(op_tag, false).ok_or_else(|| format!("tag {op_tag} is not in the log"))?;
        let sp = l.sp.as_deref().and_then(|t| col(t, false));
        let codes = &l.mode_codes;
        let auto = l.mode.as_deref().and_then(|t| col(t, true)).map(|m| m.iter().map(|&v| v == codes.auto || v == codes.cascade).collect());
        Ok(LoopSeries {
            name: l.name.clone(),
            pv,
            op,
            sp,
            auto,
            op_range: plant.file.tags.get(op_tag).and_then(|m| m.range),
            op_unit: plant.file.tags.get(op_tag).and_then(|m| m.unit.clone()),
            held,
            period_s: frame.period_ns as f64 * 1e-9,
            kind: l.kind,
            integrating: l.integrating,
        })
    }

    /// The input of [`super::assess`].
    pub fn input(&self) -> StictionInput<'_> {
        StictionInput {
            name: &self.name,
            pv: &self.pv,
            op: &self.op,
            sp: self.sp.as_deref(),
            auto: self.auto.as_deref(),
            op_range: self.op_range,
            op_unit: self.op_unit.as_deref(),
            held: &self.held,
            period_s: self.period_s,
            kind: self.kind,
            integrating: self.integrating,
        }
    }
}
