//! One plant loop's record taken from the time grid: the input of
//! [`super::assess`] for `oscillation`, `stiction` and the audit alike.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::StictionInput;
use crate::frame::TagFrame;
use crate::plant::{Loop, Plant};

/// One of a loop's tags held on the grid without a rule of the user's
/// (`frame::AutoHold`: stored on change, or a state: the mode, the set
/// point), as `--hold` would hold it. Over the whole log: a range of it may have fewer.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct HeldTag {
    /// The tag.
    pub tag: String,
    /// The longest hole filled, grid points; `None` for a state (the mode,
    /// the set point: held across any hole while the historian was up).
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
        let mut held = Vec::new();
        // The grid's holds of tags stored on change and of states
        // (`frame::AutoHold`, made as the log was aligned) are named, so the
        // reasoning can say which values were held.
        let mut col = |tag: &str| -> Option<Vec<f64>> {
            let j = frame.column(tag)?;
            if let Some(h) = frame.stats.get(j).and_then(|s| s.auto_hold) {
                held.push(HeldTag { tag: tag.to_string(), limit: (!h.state).then_some(h.longest), filled: h.filled });
            }
            Some(
                frame.columns[j][range.clone()]
                    .iter()
                    .zip(&frame.valid[j][range.clone()])
                    .map(|(&v, &ok)| if ok && v.is_finite() { v } else { f64::NAN })
                    .collect(),
            )
        };
        let pv = col(&l.pv).ok_or_else(|| format!("tag {} is not in the log", l.pv))?;
        let op = col(op_tag).ok_or_else(|| format!("tag {op_tag} is not in the log"))?;
        let sp = l.sp.as_deref().and_then(|t| col(t));
        let codes = &l.mode_codes;
        let auto = l.mode.as_deref().and_then(|t| col(t)).map(|m| m.iter().map(|&v| v == codes.auto || v == codes.cascade).collect());
        Ok(LoopSeries {
            name: l.name.clone(),
            pv,
            op,
            sp,
            auto,
            op_range: plant.file.tag_range(op_tag),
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
