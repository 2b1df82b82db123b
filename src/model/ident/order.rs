//! ARX order selection by an information criterion over a grid of
//! (na, nb, nk), or given orders.
//!
//! Every candidate is fitted on the *same* equations t = t₀ … N−1, t₀ the
//! largest start over the grid (max na, max nk + max nb − 1), so that the
//! losses compare; the candidate with the smallest
//!
//! ```text
//! AIC = n ln V + 2p            (Akaike 1974)
//! BIC = n ln V + p ln n        (Schwarz 1978)
//! ```
//!
//! wins (n equations, p = na + Σnbᵢ parameters, V the mean squared
//! residual; ties go to the fewer parameters, then the earlier grid entry).
//! AIC is not consistent: with many samples it over-fits by a parameter or
//! two with positive probability; BIC is consistent and the default. For
//! several inputs the same nb and nk are tried for every input.
//!
//! ```
//! use forensics::model::ident::order::{Criterion, OrderGrid, select_arx};
//! let u: Vec<f64> = (0..600).map(|t| if (t * 7919) % 13 < 6 { 1.0 } else { -1.0 }).collect();
//! // White-ish uniform noise from a linear congruential generator.
//! let mut s = 7u64;
//! let mut noise = || {
//!     s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
//!     (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
//! };
//! let mut y = vec![0.0; 600];
//! for t in 2..600 {
//!     y[t] = 0.6 * y[t - 1] + 0.8 * u[t - 2] + 0.2 * noise();
//! }
//! let s = select_arx(&y, &[&u], &OrderGrid::default(), Criterion::Bic).unwrap();
//! assert_eq!((s.best.na, s.best.nb[0], s.best.nk[0]), (1, 1, 2));
//! ```
//!
//! # References
//! H. Akaike, "A new look at the statistical model identification", *IEEE
//! Trans. Automatic Control* 19 (1974) 716–723. G. Schwarz, "Estimating the
//! dimension of a model", *Annals of Statistics* 6 (1978) 461–464.

use serde::{Deserialize, Serialize};

use super::arx::{Arx, ArxOrders, fit_arx, fit_arx_from};
use super::check_signals;
use crate::error::{Error, Result};

/// Which criterion ranks the candidates.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Criterion {
    /// n ln V + 2p.
    Aic,
    /// n ln V + p ln n (consistent).
    #[default]
    Bic,
}

/// Inclusive ranges [lo, hi] of the orders tried.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct OrderGrid {
    /// Degrees of A. Default: [1, 4].
    pub na: [usize; 2],
    /// Numbers of B coefficients (every input). Default: [1, 4].
    pub nb: [usize; 2],
    /// Delays in samples (every input). Default: [1, 5].
    pub nk: [usize; 2],
}

impl Default for OrderGrid {
    fn default() -> Self {
        OrderGrid { na: [1, 4], nb: [1, 4], nk: [1, 5] }
    }
}

impl OrderGrid {
    /// A grid from inclusive ranges.
    pub fn new(na: [usize; 2], nb: [usize; 2], nk: [usize; 2]) -> OrderGrid {
        OrderGrid { na, nb, nk }
    }

    /// Check that every range has lo ≤ hi.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the bad range.
    pub fn validate(&self) -> Result<()> {
        for (name, [lo, hi]) in [("order.na", self.na), ("order.nb", self.nb), ("order.nk", self.nk)] {
            if lo > hi {
                return Err(Error::BadOption { option: name, detail: format!("range [{lo}, {hi}] is empty") });
            }
        }
        Ok(())
    }

    /// The candidate orders for `n_inputs` inputs, na outermost, then nb, nk.
    pub fn candidates(&self, n_inputs: usize) -> Vec<ArxOrders> {
        let mut out = Vec::new();
        for na in self.na[0]..=self.na[1] {
            for nb in self.nb[0]..=self.nb[1] {
                for nk in self.nk[0]..=self.nk[1] {
                    let o = ArxOrders { na, nb: vec![nb; n_inputs], nk: vec![nk; n_inputs] };
                    if o.n_params() > 0 {
                        out.push(o);
                    }
                }
            }
        }
        out
    }
}

/// Given orders, or a search.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OrderChoice {
    /// Fit these orders as they are.
    Given(ArxOrders),
    /// Search the grid with the criterion.
    Search {
        /// The candidates.
        grid: OrderGrid,
        /// The ranking.
        criterion: Criterion,
    },
}

/// One fitted candidate.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Candidate {
    /// Its orders.
    pub orders: ArxOrders,
    /// Number of parameters p.
    pub n_params: usize,
    /// Loss V (mean squared residual).
    pub loss: f64,
    /// n ln V + 2p.
    pub aic: f64,
    /// n ln V + p ln n.
    pub bic: f64,
}

/// The result of a selection.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OrderSelection {
    /// The chosen orders.
    pub best: ArxOrders,
    /// The chosen model, refitted on all the samples its own orders allow.
    pub model: Arx,
    /// Every candidate that could be fitted, in grid order (empty for
    /// given orders).
    pub table: Vec<Candidate>,
    /// Candidates left out because their regressor was rank-deficient
    /// (orders too high for the excitation) or the data too short for them.
    pub rejected: Vec<ArxOrders>,
}

/// Choose ARX orders by `criterion` over `grid` (module docs).
///
/// # Errors
/// As [`fit_arx`] for the signals and the grid ([`Error::BadOption`] for an
/// empty range); if no candidate can be fitted, the error of the first one
/// (e.g. [`Error::Singular`] for an input that is not persistently exciting).
pub fn select_arx(y: &[f64], u: &[&[f64]], grid: &OrderGrid, criterion: Criterion) -> Result<OrderSelection> {
    grid.validate()?;
    check_signals(y, u)?;
    let candidates = grid.candidates(u.len());
    let Some(t0) = candidates.iter().map(ArxOrders::start).max() else {
        return Err(Error::BadOption { option: "order", detail: "the grid has no candidate with a parameter".into() });
    };
    let mut table = Vec::new();
    let mut rejected = Vec::new();
    let mut first_error = None;
    for o in candidates {
        match fit_arx_from(y, u, &o, t0) {
            Ok(m) => table.push(Candidate { n_params: m.n_params(), loss: m.loss, aic: m.aic(), bic: m.bic(), orders: o }),
            // Too high for the excitation or for the data: skip, remember.
            Err(e @ (Error::Singular { .. } | Error::BadOption { .. })) => {
                first_error.get_or_insert(e);
                rejected.push(o);
            }
            Err(e) => return Err(e),
        }
    }
    let score = |c: &Candidate| match criterion {
        Criterion::Aic => c.aic,
        Criterion::Bic => c.bic,
    };
    let best = table.iter().min_by(|a, b| score(a).total_cmp(&score(b)).then(a.n_params.cmp(&b.n_params)));
    let Some(best) = best.map(|c| c.orders.clone()) else {
        return Err(first_error.expect("no candidate fitted and none rejected"));
    };
    let model = fit_arx(y, u, &best)?;
    Ok(OrderSelection { best, model, table, rejected })
}

/// Fit given orders, or search (see [`select_arx`]).
///
/// # Errors
/// As [`fit_arx`] or [`select_arx`].
pub fn choose_arx(y: &[f64], u: &[&[f64]], choice: &OrderChoice) -> Result<OrderSelection> {
    match choice {
        OrderChoice::Given(o) => {
            let model = fit_arx(y, u, o)?;
            Ok(OrderSelection { best: o.clone(), model, table: Vec::new(), rejected: Vec::new() })
        }
        OrderChoice::Search { grid, criterion } => select_arx(y, u, grid, *criterion),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;
    use rand_distr::{Distribution, Normal};

    /// ARX(2, 2, 1): A = 1 − 1.2q⁻¹ + 0.5q⁻², B = q⁻¹(1 + 0.5q⁻¹), σ_e = 0.5.
    fn arx221(n: usize, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let d = Normal::new(0.0, 0.5).unwrap();
        let u: Vec<f64> = (0..n).map(|_| if rng.random::<bool>() { 1.0 } else { -1.0 }).collect();
        let mut y = vec![0.0; n];
        for t in 2..n {
            y[t] = 1.2 * y[t - 1] - 0.5 * y[t - 2] + u[t - 1] + 0.5 * u[t - 2] + d.sample(&mut rng);
        }
        (y, u)
    }

    #[test]
    fn bic_and_aic_find_the_true_order() {
        let (y, u) = arx221(2000, 11);
        for c in [Criterion::Bic, Criterion::Aic] {
            let s = select_arx(&y, &[&u], &OrderGrid::default(), c).unwrap();
            assert_eq!(s.best, ArxOrders::siso(2, 2, 1), "{c:?}");
            assert_eq!(s.table.len(), 4 * 4 * 5);
        }
    }

    #[test]
    fn given_orders_and_bad_grid() {
        let (y, u) = arx221(500, 12);
        let s = choose_arx(&y, &[&u], &OrderChoice::Given(ArxOrders::siso(1, 1, 1))).unwrap();
        assert!(s.table.is_empty() && s.best == ArxOrders::siso(1, 1, 1));
        assert!(matches!(select_arx(&y, &[&u], &OrderGrid::new([3, 1], [1, 1], [1, 1]), Criterion::Aic), Err(Error::BadOption { .. })));
    }
}
