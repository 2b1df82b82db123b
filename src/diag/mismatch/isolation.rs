//! Mismatch isolation (§4.3.5, Table 4.1): which system matrices the three
//! indices' alarm flags (η_ABC, η_AC, η_C) point to, sample by sample.

use serde::{Deserialize, Serialize};

/// The verdict of Table 4.1 for one sample (or a run of samples).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Isolation {
    /// (0, 0, 0): no mismatch.
    #[serde(rename = "none")]
    None,
    /// (1, 0, 0): mismatch in B only.
    #[serde(rename = "B")]
    B,
    /// (1, 1, 0): mismatch in A, or in A and B.
    #[serde(rename = "A or AB")]
    AOrAb,
    /// (1, 1, 1): mismatch in C, possibly with A and/or B.
    #[serde(rename = "C or AC or BC or ABC")]
    COrAny,
    /// η_ABC and η_AC alarm and η_C is not available: A or C (or both,
    /// with or without B), the union of the last two rows of Table 4.1.
    #[serde(rename = "A or AB or C or AC or BC or ABC")]
    AOrC,
    /// A combination Table 4.1 does not list, e.g. (0, 1, 0) or (1, 0, 1):
    /// the indices contradict each other (a false alarm of one, or a
    /// mismatch the model structure does not cover).
    #[serde(rename = "inconsistent")]
    Inconsistent,
    /// η_ABC alarms but η_AC or η_C is not available at this sample
    /// (before k_f, or not computable): mismatch detected, not isolated.
    #[serde(rename = "undetermined")]
    Undetermined,
}

impl Isolation {
    /// The label used in JSON ("B", "A or AB", …).
    pub fn label(self) -> &'static str {
        match self {
            Isolation::None => "none",
            Isolation::B => "B",
            Isolation::AOrAb => "A or AB",
            Isolation::COrAny => "C or AC or BC or ABC",
            Isolation::AOrC => "A or AB or C or AC or BC or ABC",
            Isolation::Inconsistent => "inconsistent",
            Isolation::Undetermined => "undetermined",
        }
    }
}

impl std::fmt::Display for Isolation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.label())
    }
}

/// Table 4.1 for one sample. Each flag is `Some(alarm)` where the index is
/// available, `None` where it is not (before k_f, not computable).
///
/// η_ABC = 0 reads "none" unless an available η_AC or η_C alarms
/// (inconsistent: a mismatch in A or C would raise η_ABC too). η_ABC = 1
/// needs both other flags; (1, 0, 1) is inconsistent. Without η_ABC the
/// verdict is [`Isolation::Undetermined`].
pub fn isolate(abc: Option<bool>, ac: Option<bool>, c: Option<bool>) -> Isolation {
    match (abc, ac, c) {
        (None, _, _) => Isolation::Undetermined,
        (Some(false), ac, c) => {
            if ac == Some(true) || c == Some(true) {
                Isolation::Inconsistent
            } else {
                Isolation::None
            }
        }
        (Some(true), Some(false), Some(false)) => Isolation::B,
        (Some(true), Some(true), Some(false)) => Isolation::AOrAb,
        (Some(true), Some(true), Some(true)) => Isolation::COrAny,
        (Some(true), Some(false), Some(true)) => Isolation::Inconsistent,
        // η_AC is sensitive to A and C: without its alarm neither drifted.
        (Some(true), Some(false), None) => Isolation::B,
        (Some(true), Some(true), None) => Isolation::AOrC,
        (Some(true), None, _) => Isolation::Undetermined,
    }
}

/// A run of samples `start_sample ..= end_sample` with one verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct IsolationInterval {
    /// First sample of the run.
    pub start_sample: usize,
    /// Last sample of the run (inclusive).
    pub end_sample: usize,
    /// The verdict over the run.
    pub matrices: Isolation,
}

/// Runs of equal verdicts, in order (every sample belongs to one run).
pub fn isolation_intervals(verdicts: &[Isolation]) -> Vec<IsolationInterval> {
    let mut out: Vec<IsolationInterval> = Vec::new();
    for (k, &v) in verdicts.iter().enumerate() {
        match out.last_mut() {
            Some(last) if last.matrices == v => last.end_sample = k,
            _ => out.push(IsolationInterval { start_sample: k, end_sample: k, matrices: v }),
        }
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn table_4_1() {
        let t = Some(true);
        let f = Some(false);
        assert_eq!(isolate(t, f, f), Isolation::B);
        assert_eq!(isolate(t, t, f), Isolation::AOrAb);
        assert_eq!(isolate(t, t, t), Isolation::COrAny);
        assert_eq!(isolate(f, f, f), Isolation::None);
        assert_eq!(isolate(f, None, f), Isolation::None);
        assert_eq!(isolate(f, t, f), Isolation::Inconsistent);
        assert_eq!(isolate(f, f, t), Isolation::Inconsistent);
        assert_eq!(isolate(t, f, t), Isolation::Inconsistent);
        assert_eq!(isolate(t, None, f), Isolation::Undetermined);
        assert_eq!(isolate(t, f, None), Isolation::B);
        assert_eq!(isolate(t, t, None), Isolation::AOrC);
        assert_eq!(isolate(None, f, f), Isolation::Undetermined);
    }

    #[test]
    fn runs_and_labels() {
        use Isolation::*;
        let r = isolation_intervals(&[None, None, B, B, AOrAb]);
        assert_eq!(r.len(), 3);
        assert_eq!((r[1].start_sample, r[1].end_sample, r[1].matrices), (2, 3, B));
        assert_eq!(serde_json::to_string(&AOrAb).unwrap(), "\"A or AB\"");
        assert_eq!(serde_json::to_string(&COrAny).unwrap(), "\"C or AC or BC or ABC\"");
        assert_eq!(Inconsistent.to_string(), "inconsistent");
    }
}
