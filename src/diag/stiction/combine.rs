//! The combination rule: one verdict per loop from the methods' graded
//! votes.
//!
//! Each method that ran grades its evidence on five levels (strong or weak
//! stiction, inconclusive, weak or strong no stiction). Each (method, level)
//! carries a weight in [`LN_LR`]: the coefficients of an L2-regularised
//! logistic regression of the truth on the levels (one indicator per method
//! and level; inconclusive and not applicable weigh 0), fitted on the
//! calibration half of the simulated benchmark
//! ([`crate::sim::stiction_bench`], even case numbers), then rounded and made
//! monotone in the level. Unlike likelihood ratios counted one method at a
//! time, the joint fit discounts methods that read the same evidence. The
//! log odds are [`PRIOR_LOG_ODDS`] plus the sum over the methods (times
//! [`SHRINK`], 1 for the joint fit), and the probability of stiction is
//! σ(log odds). The bicoherence only confirms: a nonlinearity is no evidence
//! of stiction unless another method votes for it (thesis §3.2.1), so a
//! positive weight of it counts only then (the fitted weights give it none).
//!
//! Verdict: *likely* at P ≥ [`LIKELY`], *possible* at P ≥ [`POSSIBLE`],
//! *unlikely* at P ≤ [`UNLIKELY`], *cannot tell* in between or when no
//! method could grade the record.

use serde::Serialize;

/// Graded evidence of one method.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum Level {
    /// Strong evidence against stiction.
    StrongNo,
    /// Evidence against stiction.
    No,
    /// The method ran but cannot decide.
    Inconclusive,
    /// Evidence of stiction.
    Yes,
    /// Strong evidence of stiction.
    StrongYes,
}

impl Level {
    /// All levels, weakest "no" first.
    pub const ALL: [Level; 5] = [Level::StrongNo, Level::No, Level::Inconclusive, Level::Yes, Level::StrongYes];

    pub(crate) fn index(self) -> usize {
        self as usize
    }
}

/// The methods, in the order of [`LN_LR`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, PartialOrd, Ord, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Method {
    /// Bicoherence NGI/NLI with null critical values (thesis §3.2.1).
    Bicoherence,
    /// Stiction model + linear model against the linear model.
    Hammerstein,
    /// Op travels while pv holds, then pv jumps (fast loops).
    StuckSegments,
    /// Horch's cross-correlation test (self-regulating, oscillating).
    HorchCcf,
    /// Horch's test for integrating loops (second difference of pv).
    HorchIntegrating,
    /// He et al.'s curve fitting (oscillating).
    CurveFit,
}

impl Method {
    /// All methods, in table order.
    pub const ALL: [Method; 6] =
        [Method::Bicoherence, Method::Hammerstein, Method::StuckSegments, Method::HorchCcf, Method::HorchIntegrating, Method::CurveFit];

    /// Short human name.
    pub fn label(self) -> &'static str {
        match self {
            Method::Bicoherence => "bicoherence",
            Method::Hammerstein => "Hammerstein fit",
            Method::StuckSegments => "stuck segments",
            Method::HorchCcf => "Horch CCF",
            Method::HorchIntegrating => "Horch (integrating)",
            Method::CurveFit => "curve fitting",
        }
    }

    pub(crate) fn index(self) -> usize {
        self as usize
    }
}

/// Weight (log odds) per method (rows, [`Method::ALL`] order) and level
/// (columns, [`Level::ALL`] order), fitted on the calibration half of the
/// benchmark (module docs).
pub const LN_LR: [[f64; 5]; 6] = [
    [-0.4, -0.4, 0.0, 0.0, 0.0],
    [-0.25, -0.25, 0.0, 1.2, 1.2],
    [-0.6, -0.6, 0.0, 0.6, 0.75],
    [-0.3, 0.0, 0.0, 0.1, 0.5],
    [0.0, 0.0, 0.0, 0.0, 0.3],
    [-0.4, 0.0, 0.0, 0.95, 0.95],
];

/// The log odds of stiction before any method speaks (the intercept of the
/// same fit).
pub const PRIOR_LOG_ODDS: f64 = -0.15;

/// Scale of the summed weights (1: the joint fit already accounts for
/// methods that share the record).
pub const SHRINK: f64 = 1.0;
/// P(stiction) from which the verdict is "likely".
pub const LIKELY: f64 = 0.85;
/// P(stiction) from which the verdict is "possible".
pub const POSSIBLE: f64 = 0.5;
/// P(stiction) up to which the verdict is "unlikely".
pub const UNLIKELY: f64 = 0.4;

/// The combined verdict.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Likelihood {
    /// Stiction is likely.
    Likely,
    /// Stiction is possible: leaning to it, not firmly.
    Possible,
    /// Stiction is unlikely.
    Unlikely,
    /// The evidence does not lean either way, or no method could judge.
    CannotTell,
}

impl Likelihood {
    /// Counted as "stiction" (likely or possible).
    pub fn flags_stiction(self) -> bool {
        matches!(self, Likelihood::Likely | Likelihood::Possible)
    }

    /// Words for the reasoning.
    pub fn words(self) -> &'static str {
        match self {
            Likelihood::Likely => "stiction likely",
            Likelihood::Possible => "stiction possible",
            Likelihood::Unlikely => "stiction unlikely",
            Likelihood::CannotTell => "cannot tell",
        }
    }
}

/// The weight (ln LR) of each vote as counted, and the probability.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Combined {
    pub weights: Vec<(Method, f64)>,
    pub probability: f64,
    pub verdict: Likelihood,
}

/// Combine graded votes (methods that could not run are left out).
pub(crate) fn combine(votes: &[(Method, Level)]) -> Combined {
    let other_yes = |m: Method| votes.iter().any(|&(x, l)| x != m && x != Method::Bicoherence && l >= Level::Yes);
    let weights: Vec<(Method, f64)> = votes
        .iter()
        .map(|&(m, l)| {
            let w = LN_LR[m.index()][l.index()];
            let w = if m == Method::Bicoherence && w > 0.0 && !other_yes(m) { 0.0 } else { w };
            (m, w)
        })
        .collect();
    let log_odds = PRIOR_LOG_ODDS + SHRINK * weights.iter().map(|w| w.1).sum::<f64>();
    let probability = 1.0 / (1.0 + (-log_odds).exp());
    let graded = votes.iter().any(|&(_, l)| l != Level::Inconclusive);
    let verdict = if !graded {
        Likelihood::CannotTell
    } else if probability >= LIKELY {
        Likelihood::Likely
    } else if probability >= POSSIBLE {
        Likelihood::Possible
    } else if probability <= UNLIKELY {
        Likelihood::Unlikely
    } else {
        Likelihood::CannotTell
    };
    Combined { weights, probability, verdict }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bicoherence_only_confirms() {
        let alone = combine(&[(Method::Bicoherence, Level::StrongYes)]);
        assert_eq!(alone.probability, 1.0 / (1.0 + (-PRIOR_LOG_ODDS).exp()));
        let with = combine(&[(Method::Bicoherence, Level::StrongYes), (Method::Hammerstein, Level::Yes)]);
        let without = combine(&[(Method::Hammerstein, Level::Yes)]);
        assert!(with.probability >= without.probability);
        assert_eq!(combine(&[]).verdict, Likelihood::CannotTell);
        assert_eq!(combine(&[(Method::CurveFit, Level::Inconclusive)]).verdict, Likelihood::CannotTell);
        assert_eq!(combine(&[(Method::Hammerstein, Level::StrongNo), (Method::StuckSegments, Level::No)]).verdict, Likelihood::Unlikely);
        assert_eq!(combine(&[(Method::Hammerstein, Level::StrongYes), (Method::CurveFit, Level::Yes)]).verdict, Likelihood::Likely);
    }

    #[test]
    fn table_is_monotone_in_the_level() {
        for row in LN_LR {
            assert!(row.windows(2).all(|w| w[0] <= w[1]), "{row:?}");
            assert_eq!(row[2], 0.0);
        }
    }
}
