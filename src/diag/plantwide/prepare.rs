//! Turning a frame's window into the finite, gap-free columns the spectral
//! methods need, and saying exactly what was done to each tag.
//!
//! Rule (docs/oscillation.md, "Gaps in a window"): invalid samples (gaps,
//! bad quality) are bridged by straight lines between the valid samples on
//! either side (held flat at the window's ends) when they are at most
//! `max_fill` of the window; otherwise the tag is left out of the window.
//! Either way the report names the tag and the count, so no number the
//! analysis used is hidden.

use serde::Serialize;

/// A tag left out of a window and why.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Excluded {
    /// The tag.
    pub tag: String,
    /// In plain words.
    pub reason: String,
}

/// A tag whose invalid samples were bridged.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Filled {
    /// The tag.
    pub tag: String,
    /// Grid points bridged.
    pub samples: usize,
}

/// One column of a window, ready for the spectral methods, or the reason it
/// is not.
pub(crate) enum Prepared {
    /// Finite values; `filled` of them bridged.
    Ready { values: Vec<f64>, filled: usize },
    /// Not usable in this window.
    Unusable(String),
}

/// Bridge the invalid points of `values[range]` (per `valid`) if they are at
/// most `max_fill` of the window.
pub(crate) fn prepare(values: &[f64], valid: &[bool], max_fill: f64) -> Prepared {
    let n = values.len();
    let ok = |i: usize| valid[i] && values[i].is_finite();
    let bad = (0..n).filter(|&i| !ok(i)).count();
    if bad == n {
        return Prepared::Unusable("no valid sample in the window".into());
    }
    if bad as f64 > max_fill * n as f64 {
        return Prepared::Unusable(format!(
            "{bad} of {n} samples invalid, {:.1} % > the {:.1} % that may be bridged (--max-fill)",
            100.0 * bad as f64 / n as f64,
            100.0 * max_fill
        ));
    }
    let mut out = values.to_vec();
    if bad > 0 {
        let mut last: Option<usize> = None;
        let mut i = 0;
        while i < n {
            if ok(i) {
                last = Some(i);
                i += 1;
                continue;
            }
            let start = i;
            while i < n && !ok(i) {
                i += 1;
            }
            // [start, i) is a run of invalid points.
            match (last, (i < n).then_some(i)) {
                (Some(a), Some(b)) => {
                    let (ya, yb) = (values[a], values[b]);
                    for (k, v) in out.iter_mut().enumerate().take(b).skip(start) {
                        *v = ya + (yb - ya) * (k - a) as f64 / (b - a) as f64;
                    }
                }
                (Some(a), None) => out[start..].fill(values[a]),
                (None, Some(b)) => out[..b].fill(values[b]),
                (None, None) => unreachable!("at least one valid sample"),
            }
        }
    }
    Prepared::Ready { values: out, filled: bad }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bridges_short_gaps_and_refuses_long_ones() {
        let v = [1.0, f64::NAN, 3.0, 4.0, 0.0, 6.0, 7.0, 8.0, 9.0, 10.0];
        let valid = [true, false, true, true, false, true, true, true, true, true];
        match prepare(&v, &valid, 0.2) {
            Prepared::Ready { values, filled } => {
                assert_eq!(filled, 2);
                assert_eq!(values, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]);
            }
            Prepared::Unusable(r) => panic!("{r}"),
        }
        assert!(matches!(prepare(&v, &valid, 0.1), Prepared::Unusable(r) if r.contains("2 of 10")));
        // Ends are held flat.
        let valid = [false, true, true, true, true, true, true, true, true, false];
        match prepare(&[0.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 0.0], &valid, 0.2) {
            Prepared::Ready { values, .. } => assert_eq!((values[0], values[9]), (2.0, 9.0)),
            Prepared::Unusable(r) => panic!("{r}"),
        }
        assert!(matches!(prepare(&[1.0; 4], &[false; 4], 1.0), Prepared::Unusable(_)));
    }
}
