//! What the model-validation diagnostics (chapters 4–6) have in common: an
//! index against time, a limit, and the intervals where the index stays above
//! it. Everything here is in samples; the CLI turns samples into log times.
//!
//! **Persistence.** The thesis judges "persistent violation" by eye
//! (errata, ch. 5). Here an alarm is a run of at least `min_run` consecutive
//! samples above the limit; runs separated by fewer than `merge_gap` samples
//! below it are one alarm. `min_run = 1, merge_gap = 0` is the literal
//! sample-by-sample reading.
//!
//! ```
//! use forensics::diag::alarm::{alarm_intervals, Persistence};
//! let above = [false, true, true, false, true, true, true, false];
//! let a = alarm_intervals(above.iter().copied(), Persistence { min_run: 2, merge_gap: 1 });
//! assert_eq!((a[0].start_sample, a[0].end_sample), (1, 6));
//! ```

use serde::Serialize;

/// A stretch of samples `start_sample ..= end_sample` (inclusive) where an
/// index is above its limit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct AlarmInterval {
    /// First sample above the limit.
    pub start_sample: usize,
    /// Last sample above the limit (inclusive).
    pub end_sample: usize,
}

impl AlarmInterval {
    /// Number of samples in the interval.
    pub fn len(&self) -> usize {
        self.end_sample - self.start_sample + 1
    }

    /// Never true: an interval holds at least one sample.
    pub fn is_empty(&self) -> bool {
        false
    }
}

/// When a run of samples above the limit counts as an alarm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct Persistence {
    /// Shortest run above the limit that is reported (≥ 1).
    pub min_run: usize,
    /// Runs separated by at most this many samples below the limit merge.
    pub merge_gap: usize,
}

impl Default for Persistence {
    /// Literal reading: every sample above the limit, no merging.
    fn default() -> Self {
        Persistence { min_run: 1, merge_gap: 0 }
    }
}

/// The alarm intervals of a sequence of "above the limit" flags: runs are
/// merged across gaps of at most `merge_gap` samples first, then runs shorter
/// than `min_run` samples are dropped.
pub fn alarm_intervals(above: impl IntoIterator<Item = bool>, p: Persistence) -> Vec<AlarmInterval> {
    let mut runs: Vec<AlarmInterval> = Vec::new();
    for (i, a) in above.into_iter().enumerate() {
        if !a {
            continue;
        }
        match runs.last_mut() {
            Some(last) if i - last.end_sample - 1 <= p.merge_gap => last.end_sample = i,
            _ => runs.push(AlarmInterval { start_sample: i, end_sample: i }),
        }
    }
    runs.retain(|r| r.len() >= p.min_run.max(1));
    runs
}

/// A named series of index values, one per sample; `None` where the index is
/// not defined (before the first full window, during a gap), which JSON shows
/// as `null`, never as NaN.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Series {
    /// Stable name (`eta_abc`, `cusum`, `limit`, …).
    pub name: String,
    /// Values, one per sample of the analysed stretch.
    pub values: Vec<Option<f64>>,
}

impl Series {
    /// A series from values where non-finite entries become `None`.
    pub fn from_values(name: impl Into<String>, values: impl IntoIterator<Item = f64>) -> Series {
        let values = values.into_iter().map(|v| v.is_finite().then_some(v)).collect();
        Series { name: name.into(), values }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn literal_reading_reports_every_run() {
        let a = alarm_intervals([true, false, true, true].into_iter(), Persistence::default());
        assert_eq!(a, vec![AlarmInterval { start_sample: 0, end_sample: 0 }, AlarmInterval { start_sample: 2, end_sample: 3 }]);
    }

    #[test]
    fn short_runs_are_dropped_after_merging() {
        let p = Persistence { min_run: 3, merge_gap: 0 };
        let a = alarm_intervals([true, true, false, true, true, true, false].into_iter(), p);
        assert_eq!(a, vec![AlarmInterval { start_sample: 3, end_sample: 5 }]);
        let p = Persistence { min_run: 3, merge_gap: 1 };
        let a = alarm_intervals([true, true, false, true, false, false, true].into_iter(), p);
        assert_eq!(a, vec![AlarmInterval { start_sample: 0, end_sample: 3 }]);
    }

    #[test]
    fn non_finite_values_become_null() {
        let s = Series::from_values("x", [1.0, f64::NAN, f64::INFINITY]);
        assert_eq!(s.values, vec![Some(1.0), None, None]);
        assert_eq!(serde_json::to_string(&s).unwrap(), r#"{"name":"x","values":[1.0,null,null]}"#);
    }
}
