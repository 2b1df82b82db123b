//! Model-plant mismatch detection and isolation in the parity space
//! (thesis ch. 4, Eqs. 4.5–4.22, Table 4.1).
//!
//! Given a nominal model {A₀, B₀, C₀} ([`Model`]) and logged inputs u and
//! outputs y (deviation variables, one row per sample), [`run`]
//!
//! 1. builds Γ_s, H_s, G_s (Eq. 4.5, [`parity_matrices`]), s = n by default;
//! 2. takes W_o, an orthonormal basis of the left null space of Γ_s, and
//!    W^o, that of Ψ_s = [Γ_s | G_s] ([`left_null_space`]);
//! 3. forms the primary residual vectors e_s(k) = W_o [I | −H_s] z_s(k)
//!    (Eq. 4.7) and e_{s,c}(k) = W^o [I | −H_s] z_s(k) (Eq. 4.21), centres
//!    them on their reference-period mean and smooths them with an EWMA;
//! 4. gets their covariance from the noise covariances (Eqs. 4.8, 4.22,
//!    corrected for the EWMA, [`residual_covariance`]) or, without them,
//!    from the filtered residuals of a fault-free reference period;
//! 5. computes η_ABC (Eq. 4.10), η_C (§4.3.4) and, from k_f on, η_AC from
//!    the residuals with the row space of the post-change stacked inputs
//!    projected out (Eqs. 4.14–4.19), each against χ²_dof(α) with
//!    dof = rows of W (m_s − rank Γ_s, m_s − rank Ψ_s; errata);
//! 6. turns persistent exceedances into alarms ([`crate::diag::alarm`]) and
//!    the three alarm flags into a verdict per sample (Table 4.1,
//!    [`isolate`]), per η_ABC alarm and for the record (shares of the
//!    alarm samples, [`MismatchOptions::isolation_share`]).
//!
//! Every choice the thesis leaves open is an option of
//! [`MismatchOptions`] and is discussed in `docs/mismatch.md`.
//!
//! ```
//! use faer::Mat;
//! use forensics::diag::mismatch::{MismatchInput, MismatchOptions, Model, run};
//! // A first-order plant y = x, x(k+1) = 0.5 x(k) + u(k), measured twice.
//! let model = Model::new(faer::mat![[0.5]], faer::mat![[1.0]], faer::mat![[1.0], [1.0]]).unwrap();
//! let n = 1200;
//! let u = Mat::<f64>::from_fn(n, 1, |k, _| if (k / 7) % 3 == 0 { 1.0 } else { -1.0 });
//! let mut y = Mat::<f64>::zeros(n, 2);
//! let mut x = 0.0;
//! for k in 0..n {
//!     let wobble = 0.01 * ((k * 7919 % 101) as f64 / 50.0 - 1.0);
//!     y[(k, 0)] = x + wobble;
//!     y[(k, 1)] = x - wobble;
//!     x = 0.5 * x + u[(k, 0)];
//! }
//! let input = MismatchInput { model: &model, u: u.as_ref(), y: y.as_ref(), noise: None };
//! let report = run(&input, &MismatchOptions::default()).unwrap();
//! assert_eq!(report.method, "parity_space");
//! assert!(report.alarms.is_empty());
//! ```

pub mod app;
mod isolation;
mod linalg;
mod parity;

pub use isolation::{Isolation, IsolationInterval, isolate, isolation_intervals};
pub use parity::{LeftNullSpace, Model, ParitySpace, left_null_space, parity_matrices, primary_residuals, residual_covariance, stacked};

use faer::{Mat, MatRef};
use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use crate::diag::alarm::{AlarmInterval, Persistence, Series, alarm_intervals};
use crate::error::{Error, Result};

/// The reference period must give at least this many filtered residuals per
/// degree of freedom for R to be estimated at all (50 or more per degree of
/// freedom are advisable: with fewer, the estimation error of R inflates η).
pub const MIN_REFERENCE_PER_DOF: usize = 5;

/// Options of [`run`]. Defaults: the thesis where it gives a value (α, s),
/// otherwise the choices of `docs/mismatch.md`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct MismatchOptions {
    /// Significance level α of the χ² limits χ²_dof(α) (Eq. 4.10). Default:
    /// 0.01 (§4.4).
    pub alpha: f64,
    /// Parity order s (≥ 1); `None`: s = n, the number of states (§4.3.1,
    /// after Chow & Willsky 1984). Default: `None`.
    pub order: Option<usize>,
    /// Relative tolerance of the numerical ranks of Γ_s and Ψ_s: singular
    /// values at or below `rank_tolerance · σ_max` count as zero. Default:
    /// 1e-9 (well above round-off, ≈ 1e-15 · m_s, and below any structural
    /// singular value of a model printed with four digits).
    pub rank_tolerance: f64,
    /// EWMA factor λ in (0, 1] of the residual filter
    /// f(k) = (1 − λ) f(k − 1) + λ e(k), f(s − 1) = 0 (§4.3.2); 1: no filter.
    /// Default: 0.2. The covariance R is that of the *filtered* residual
    /// (see [`residual_covariance`] and `docs/mismatch.md`).
    pub ewma_lambda: f64,
    /// First sample of the fault-free reference period. Default: 0. Not an
    /// options-file key: a log's reference period is set by time.
    #[serde(skip)]
    pub reference_start: usize,
    /// End (exclusive) of the fault-free reference period. R is estimated
    /// from the filtered residuals of samples max(reference_start, s +
    /// EWMA warm-up) … reference_end − 1 when no noise covariances are
    /// given; the residuals are centred on their mean over
    /// [reference_start, reference_end) when `centre` is set. Default: 500
    /// (the mismatch of §4.4 starts at sample 500). Not an options-file key.
    #[serde(skip)]
    pub reference_end: usize,
    /// Subtract the reference-period mean of each residual before
    /// filtering, which removes the operating point of absolute (not
    /// deviation) signals. Default: true.
    pub centre: bool,
    /// First sample k_f of the post-change window of η_AC (Eq. 4.14);
    /// `None`: n_f + s + 1, where n_f is the first sample of the first
    /// η_ABC alarm (the smallest k_f §4.3.3 allows). Default: `None`.
    pub k_f: Option<usize>,
    /// Shortest run of samples above the limit that is an alarm. Default:
    /// 15, about 1.5 times the memory (2 − λ)/λ ≈ 9 samples of the default
    /// EWMA, so that one noise excursion of the filtered index is no alarm.
    pub min_run: usize,
    /// Runs above the limit separated by at most this many samples below
    /// it are one alarm. Default: 5.
    pub merge_gap: usize,
    /// Largest condition number accepted for R (the residual covariance)
    /// and for U Uᵀ (persistent excitation, Eq. 4.16). Default: 1e10.
    pub max_condition: f64,
    /// Summary verdicts (whole record and per η_ABC alarm): over the
    /// samples where η_ABC alarms and η_AC, η_C are defined, η_AC (η_C)
    /// reads 1 when its alarms cover at least this share of them, then
    /// Table 4.1. In (0, 1]. Default: 0.1, ten times α: without mismatch in
    /// A or C, η_AC is above its limit on a share α of the samples, and in
    /// persistent alarms on far fewer.
    pub isolation_share: f64,
}

impl Default for MismatchOptions {
    fn default() -> Self {
        MismatchOptions {
            alpha: 0.01,
            order: None,
            rank_tolerance: 1e-9,
            ewma_lambda: 0.2,
            reference_start: 0,
            reference_end: 500,
            centre: true,
            k_f: None,
            min_run: 15,
            merge_gap: 5,
            max_condition: 1e10,
            isolation_share: 0.1,
        }
    }
}

impl MismatchOptions {
    /// Check every field.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        let bad = |option: &'static str, detail: String| Err(Error::BadOption { option, detail });
        if !(self.alpha.is_finite() && self.alpha > 0.0 && self.alpha < 1.0) {
            return bad("mismatch.alpha", format!("{} is not in (0, 1)", self.alpha));
        }
        if self.order == Some(0) {
            return bad("mismatch.order", "the parity order s must be at least 1".into());
        }
        if !(self.rank_tolerance.is_finite() && self.rank_tolerance > 0.0 && self.rank_tolerance < 1.0) {
            return bad("mismatch.rank_tolerance", format!("{} is not in (0, 1)", self.rank_tolerance));
        }
        if !(self.ewma_lambda.is_finite() && self.ewma_lambda > 0.0 && self.ewma_lambda <= 1.0) {
            return bad("mismatch.ewma_lambda", format!("{} is not in (0, 1] (1: no filter)", self.ewma_lambda));
        }
        if self.reference_end <= self.reference_start {
            return bad(
                "mismatch.reference_end",
                format!("the reference period [{}, {}) is empty", self.reference_start, self.reference_end),
            );
        }
        if self.min_run == 0 {
            return bad("mismatch.min_run", "an alarm needs at least 1 sample".into());
        }
        if !(self.max_condition.is_finite() && self.max_condition > 1.0) {
            return bad("mismatch.max_condition", format!("{} is not a finite number > 1", self.max_condition));
        }
        if !(self.isolation_share.is_finite() && self.isolation_share > 0.0 && self.isolation_share <= 1.0) {
            return bad("mismatch.isolation_share", format!("{} is not in (0, 1]", self.isolation_share));
        }
        Ok(())
    }

    /// The persistence rule of the alarms.
    pub fn persistence(&self) -> Persistence {
        Persistence { min_run: self.min_run, merge_gap: self.merge_gap }
    }

    /// Set [`alpha`](Self::alpha).
    pub fn with_alpha(mut self, alpha: f64) -> Self {
        self.alpha = alpha;
        self
    }

    /// Set the parity [`order`](Self::order) s.
    pub fn with_order(mut self, s: usize) -> Self {
        self.order = Some(s);
        self
    }

    /// Set [`ewma_lambda`](Self::ewma_lambda) (1: no filter).
    pub fn with_ewma_lambda(mut self, lambda: f64) -> Self {
        self.ewma_lambda = lambda;
        self
    }

    /// Set the reference period [start, end).
    pub fn with_reference(mut self, start: usize, end: usize) -> Self {
        self.reference_start = start;
        self.reference_end = end;
        self
    }

    /// Set [`k_f`](Self::k_f).
    pub fn with_k_f(mut self, k_f: usize) -> Self {
        self.k_f = Some(k_f);
        self
    }

    /// Set the persistence rule ([`min_run`](Self::min_run),
    /// [`merge_gap`](Self::merge_gap)).
    pub fn with_persistence(mut self, p: Persistence) -> Self {
        self.min_run = p.min_run;
        self.merge_gap = p.merge_gap;
        self
    }
}

/// Known noise covariances of Eq. 4.1: R_o of the measurement noise o(k)
/// (m × m) and R_p of the process disturbance p(k) (n × n).
#[derive(Debug, Clone, PartialEq)]
pub struct NoiseCovariance {
    /// R_o, m × m.
    pub r_o: Mat<f64>,
    /// R_p, n × n (zeros when there is no process noise).
    pub r_p: Mat<f64>,
}

/// What [`run`] analyses: one stretch of data on one time grid.
#[derive(Debug, Clone, Copy)]
pub struct MismatchInput<'a> {
    /// The nominal model {A₀, B₀, C₀}.
    pub model: &'a Model,
    /// Inputs, N × l (one row per sample), deviation variables.
    pub u: MatRef<'a, f64>,
    /// Outputs, N × m, deviation variables.
    pub y: MatRef<'a, f64>,
    /// Noise covariances, if known: R comes from Eqs. 4.8/4.22 instead of
    /// the reference period.
    pub noise: Option<&'a NoiseCovariance>,
}

/// The three mismatch detection indices.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum IndexName {
    /// η_ABC (Eq. 4.10): mismatch in A, B and/or C.
    #[serde(rename = "eta_abc")]
    EtaAbc,
    /// η_AC (§4.3.3): mismatch in A and/or C.
    #[serde(rename = "eta_ac")]
    EtaAc,
    /// η_C (§4.3.4): mismatch in C.
    #[serde(rename = "eta_c")]
    EtaC,
}

impl IndexName {
    /// The stable name (`eta_abc`, …), also the series name.
    pub fn as_str(self) -> &'static str {
        match self {
            IndexName::EtaAbc => "eta_abc",
            IndexName::EtaAc => "eta_ac",
            IndexName::EtaC => "eta_c",
        }
    }
}

/// Where the residual covariance R came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum CovarianceSource {
    /// From R_o and R_p (Eqs. 4.8, 4.22, EWMA-corrected).
    NoiseModel,
    /// Second moment of the filtered residuals over the reference period.
    Reference,
}

/// One index: its series, limit, alarms and numerical health. No field is
/// ever NaN or infinite.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IndexReport {
    /// Which index.
    pub index: IndexName,
    /// χ²_dof(α); `None` when dof = 0.
    pub limit: Option<f64>,
    /// Degrees of freedom: rows of W_o (η_ABC, η_AC) or W^o (η_C).
    pub dof: usize,
    /// Persistent exceedances of the limit.
    pub alarms: Vec<AlarmInterval>,
    /// The index, one value per sample (`null` where undefined).
    pub series: Series,
    /// Condition number of the residual covariance R.
    pub covariance_condition: Option<f64>,
    /// Condition number of U Uᵀ over [k_f, N) (η_AC only).
    pub excitation_condition: Option<f64>,
    /// First sample where the index is defined.
    pub first_sample: Option<usize>,
    /// Share of the defined samples above the limit (no persistence rule).
    pub share_above: Option<f64>,
    /// Samples of the reference period inside runs that would be alarms
    /// elsewhere. The reference period is taken as mismatch-free, so they
    /// are not alarms; more than none means the model does not fit the
    /// stretch it is trusted on (the verdict reason says so).
    pub reference_alarm_samples: usize,
    /// Why the index could not be computed, if it could not.
    pub not_computable: Option<String>,
}

impl IndexReport {
    fn empty(index: IndexName, n: usize, dof: usize, limit: Option<f64>, reason: String) -> IndexReport {
        IndexReport {
            index,
            limit,
            dof,
            alarms: Vec::new(),
            series: Series { name: index.as_str().into(), values: vec![None; n] },
            covariance_condition: None,
            excitation_condition: None,
            first_sample: None,
            share_above: None,
            reference_alarm_samples: 0,
            not_computable: Some(reason),
        }
    }

    /// The alarm flag at sample k: `None` where the index is undefined.
    fn flag(&self, k: usize) -> Option<bool> {
        self.series.values[k]?;
        Some(self.alarms.iter().any(|a| a.start_sample <= k && k <= a.end_sample))
    }
}

/// The findings of [`run`]. The top-level `limit` and `alarms` are those of
/// η_ABC, the detection index; `indices` has all three. Sample indices are
/// 0-based positions in the analysed data.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MismatchReport {
    /// `"parity_space"`.
    pub method: &'static str,
    /// χ²_dof(α) of η_ABC.
    pub limit: Option<f64>,
    /// η_ABC's alarms.
    pub alarms: Vec<AlarmInterval>,
    /// Table 4.1 over the whole record: over the samples where η_ABC alarms
    /// and the other two indices are defined, η_AC and η_C read 1 when they
    /// alarm on at least [`MismatchOptions::isolation_share`] of them.
    /// `none` without an η_ABC alarm; `undetermined` when η_ABC alarms only
    /// where η_AC or η_C is undefined.
    pub verdict: Isolation,
    /// The verdict in words, with the numbers.
    pub verdict_reason: String,
    /// η_ABC, η_AC, η_C, one value per sample (the same as in `indices`).
    pub series: Vec<Series>,
    /// The three indices.
    pub indices: Vec<IndexReport>,
    /// Runs of equal per-sample Table 4.1 verdicts (each index's flag is
    /// its persistent alarm), covering every sample.
    pub isolation: Vec<IsolationInterval>,
    /// One summary verdict per η_ABC alarm, by the rule of `verdict`.
    pub episodes: Vec<IsolationInterval>,
    /// N, the number of samples analysed.
    pub samples: usize,
    /// Parity order s.
    pub s: usize,
    /// α of the limits.
    pub alpha: f64,
    /// EWMA factor λ (1: none).
    pub ewma_lambda: f64,
    /// Where R came from.
    pub covariance_source: CovarianceSource,
    /// Reference period [start, end) (for R when estimated, and centring).
    pub reference_start: usize,
    /// End (exclusive) of the reference period.
    pub reference_end: usize,
    /// Filtered residuals R was estimated from (0 with the noise model).
    pub reference_samples_used: usize,
    /// First sample of η_AC's window, if η_AC was computed.
    pub k_f: Option<usize>,
    /// Relative tolerance of the ranks.
    pub rank_tolerance: f64,
    /// Numerical rank of Γ_s.
    pub gamma_rank: usize,
    /// Singular values of Γ_s, descending.
    pub gamma_singular_values: Vec<f64>,
    /// Numerical rank of Ψ_s = [Γ_s | G_s].
    pub psi_rank: usize,
    /// Singular values of Ψ_s, descending.
    pub psi_singular_values: Vec<f64>,
    /// The alarm persistence rule.
    pub persistence: Persistence,
    /// The Table 4.1 verdict of every sample (not serialised: `isolation`
    /// has the same as runs).
    #[serde(skip)]
    pub per_sample: Vec<Isolation>,
}

/// `report[IndexName::EtaAc]`: the report of one index (all three are
/// always present).
impl std::ops::Index<IndexName> for MismatchReport {
    type Output = IndexReport;
    fn index(&self, which: IndexName) -> &IndexReport {
        self.indices.iter().find(|i| i.index == which).expect("all three indices are reported")
    }
}

/// χ²_dof(α), the (1 − α) quantile.
fn chi2_limit(dof: usize, alpha: f64) -> Option<f64> {
    (dof > 0).then(|| ChiSquared::new(dof as f64).expect("positive degrees of freedom").inverse_cdf(1.0 - alpha))
}

/// The residual side of one index, shared by η_ABC and η_C.
struct Residuals {
    /// Centred, unfiltered residuals, column j ↔ sample j + s.
    e: Mat<f64>,
    whitener: std::result::Result<linalg::Whitener, String>,
    reference_used: usize,
}

/// Check the data: shapes and finiteness.
fn check_data(input: &MismatchInput) -> Result<()> {
    let (m, l) = (input.model.outputs(), input.model.inputs());
    let n = input.y.nrows();
    let bad = |detail: String| Err(Error::BadOption { option: "data", detail });
    if input.y.ncols() != m {
        return bad(format!("y has {} columns, the model has {m} outputs", input.y.ncols()));
    }
    if input.u.ncols() != l {
        return bad(format!("u has {} columns, the model has {l} inputs", input.u.ncols()));
    }
    if input.u.nrows() != n {
        return bad(format!("u has {} samples, y has {n}", input.u.nrows()));
    }
    for (name, x) in [("u", input.u), ("y", input.y)] {
        for k in 0..x.nrows() {
            for i in 0..x.ncols() {
                let v = x[(k, i)];
                if !v.is_finite() {
                    return Err(Error::NotNumeric { tag: format!("{name}[{i}]"), row: k, value: v.to_string() });
                }
            }
        }
    }
    if let Some(nc) = input.noise {
        let ns = input.model.states();
        for (name, r, d) in [("noise.r_o", &nc.r_o, m), ("noise.r_p", &nc.r_p, ns)] {
            let option = if name == "noise.r_o" { "mismatch.noise.r_o" } else { "mismatch.noise.r_p" };
            if r.nrows() != d || r.ncols() != d {
                return Err(Error::BadOption { option, detail: format!("{}×{}, need {d}×{d}", r.nrows(), r.ncols()) });
            }
            for i in 0..d {
                for j in 0..d {
                    let (a, b) = (r[(i, j)], r[(j, i)]);
                    if !(a.is_finite() && (a - b).abs() <= 1e-12 * (a.abs() + b.abs())) || (i == j && a < 0.0) {
                        return Err(Error::BadOption { option, detail: format!("entry ({i}, {j}) = {a} breaks symmetry or positivity") });
                    }
                }
            }
        }
    }
    Ok(())
}

/// Detect and isolate model-plant mismatch (module docs).
///
/// # Errors
/// - [`Error::BadOption`]: invalid options, data that do not fit the model
///   (`mismatch.data`), noise covariances of the wrong shape, fewer samples
///   than s + 1 (`mismatch.order`), or a reference period that does not
///   fit in the data or holds too few samples (`mismatch.reference_end`),
///   a given k_f outside [s, N) (`mismatch.k_f`).
/// - [`Error::NotNumeric`]: a NaN or infinite input or output (tag `u[i]` or
///   `y[i]`, row = sample).
///
/// A singular residual covariance or inputs that are not persistently
/// exciting are not errors: the index concerned reports `not_computable`
/// with the reason and the condition number.
pub fn run(input: &MismatchInput, o: &MismatchOptions) -> Result<MismatchReport> {
    o.validate()?;
    check_data(input)?;
    let model = input.model;
    let n = input.y.nrows();
    let s = o.order.unwrap_or(model.states());
    if n < s + 1 {
        return Err(Error::BadOption {
            option: "mismatch.order",
            detail: format!("the data has {n} samples, parity order s = {s} needs at least s + 1 = {}", s + 1),
        });
    }
    let needs_reference = input.noise.is_none() || o.centre;
    if needs_reference && o.reference_end > n {
        return Err(Error::BadOption {
            option: "mismatch.reference_end",
            detail: format!(
                "the reference period [{}, {}) does not fit in the {n} samples of the data",
                o.reference_start, o.reference_end
            ),
        });
    }
    let ps = parity_matrices(model, s);
    let w_o = left_null_space(ps.gamma.as_ref(), o.rank_tolerance, "Γ_s")?;
    let psi = ps.psi();
    let w_u = left_null_space(psi.as_ref(), o.rank_tolerance, "Ψ_s")?;
    let dof_abc = w_o.basis.nrows();
    let dof_c = w_u.basis.nrows();
    let lambda = o.ewma_lambda;
    let warmup = linalg::ewma_warmup(lambda);

    // Residuals, centring and R for one left-null-space basis.
    let residuals = |w: &Mat<f64>, what: &str| -> Result<Residuals> {
        let mut e = primary_residuals(w.as_ref(), ps.h.as_ref(), input.y, input.u, s);
        let (r0, r1) = (o.reference_start.max(s) - s, o.reference_end.min(n).saturating_sub(s));
        if o.centre && r1 > r0 {
            for i in 0..e.nrows() {
                let mean = (r0..r1).map(|j| e[(i, j)]).sum::<f64>() / (r1 - r0) as f64;
                for j in 0..e.ncols() {
                    e[(i, j)] -= mean;
                }
            }
        }
        let (r, used) = match input.noise {
            Some(nc) => (residual_covariance(w.as_ref(), ps.g.as_ref(), nc.r_o.as_ref(), nc.r_p.as_ref(), s, lambda), 0),
            None => {
                // Skip the EWMA start-up (f starts at 0 with a smaller variance).
                let c0 = o.reference_start.max(s + warmup) - s;
                let need = MIN_REFERENCE_PER_DOF * w.nrows();
                if r1 < c0 + need {
                    return Err(Error::BadOption {
                        option: "mismatch.reference_end",
                        detail: format!(
                            "the reference period [{}, {}) leaves {} filtered residuals after the parity order s = {s} and the EWMA warm-up of {warmup} samples; estimating the {d}×{d} covariance of {what} needs at least {need}",
                            o.reference_start,
                            o.reference_end,
                            r1.saturating_sub(c0),
                            d = w.nrows()
                        ),
                    });
                }
                let f = linalg::ewma(e.as_ref(), lambda);
                (linalg::second_moment(f.as_ref().subcols(c0, r1 - c0)), r1 - c0)
            }
        };
        let what_r = format!("covariance of {what}");
        let mut whitener = linalg::Whitener::new(r.as_ref(), &what_r, o.max_condition).map_err(|e| e.to_string());
        // A residual at round-off level (outputs explained exactly, e.g.
        // noise-free data) would be whitened into a meaningless index.
        let (y0, y1) = (o.reference_start.min(n), o.reference_end.min(n));
        let ms_y = if y1 > y0 {
            (y0..y1).flat_map(|k| (0..input.y.ncols()).map(move |i| (k, i))).map(|(k, i)| input.y[(k, i)].powi(2)).sum::<f64>()
                / ((y1 - y0) * input.y.ncols()) as f64
        } else {
            0.0
        };
        let trace = (0..r.nrows()).map(|i| r[(i, i)]).sum::<f64>() / r.nrows() as f64;
        if whitener.is_ok() && trace <= 1e-24 * ms_y * lambda / (2.0 - lambda) {
            whitener = Err(format!(
                "{what_r} is negligible (mean variance {trace:.3e} against a mean square output of {ms_y:.3e}): the model explains the outputs to round-off, there is no noise to test against"
            ));
        }
        Ok(Residuals { e, whitener, reference_used: used })
    };

    let persistence = o.persistence();
    // One index from residuals (columns ↔ samples first..n) and a whitener.
    let finish = |index: IndexName, dof: usize, f: MatRef<'_, f64>, first: usize, wh: &linalg::Whitener| -> IndexReport {
        let limit = chi2_limit(dof, o.alpha);
        let eta = wh.eta(f);
        let mut values = vec![None; n];
        for (j, v) in eta.iter().enumerate() {
            values[first + j] = v.is_finite().then_some(*v);
        }
        let lim = limit.unwrap_or(f64::INFINITY);
        let above: Vec<bool> = values.iter().map(|v| v.is_some_and(|v| v > lim)).collect();
        let defined = eta.len().max(1) as f64;
        // Runs inside the mismatch-free reference period are no alarms; the
        // samples of such runs are counted apart.
        let in_reference = |k: usize| (o.reference_start..o.reference_end).contains(&k);
        let alarms = alarm_intervals(above.iter().enumerate().map(|(k, &a)| a && !in_reference(k)), persistence);
        let inside: usize =
            alarm_intervals(above.iter().enumerate().map(|(k, &a)| a && in_reference(k)), persistence).iter().map(AlarmInterval::len).sum();
        IndexReport {
            index,
            limit,
            dof,
            reference_alarm_samples: inside,
            alarms,
            share_above: Some(above.iter().filter(|&&a| a).count() as f64 / defined),
            series: Series { name: index.as_str().into(), values },
            covariance_condition: Some(wh.condition),
            excitation_condition: None,
            first_sample: Some(first),
            not_computable: None,
        }
    };

    let covariance_source = if input.noise.is_some() { CovarianceSource::NoiseModel } else { CovarianceSource::Reference };
    let mut reference_used = 0;

    // η_ABC (Eq. 4.10).
    let limit_abc = chi2_limit(dof_abc, o.alpha);
    let mut abc_whitener = None;
    let mut abc_e = None;
    let abc = if dof_abc == 0 {
        IndexReport::empty(
            IndexName::EtaAbc,
            n,
            0,
            None,
            format!(
                "Γ_s ({}×{}) has rank {} = m_s: no left null space (raise the parity order s, mismatch.order)",
                ps.gamma.nrows(),
                ps.gamma.ncols(),
                w_o.rank
            ),
        )
    } else {
        let r = residuals(&w_o.basis, "the primary residual W_o [I | −H_s] z_s of Eq. 4.7")?;
        reference_used = r.reference_used;
        match r.whitener {
            Ok(wh) => {
                let f = linalg::ewma(r.e.as_ref(), lambda);
                let rep = finish(IndexName::EtaAbc, dof_abc, f.as_ref(), s, &wh);
                abc_whitener = Some(wh);
                abc_e = Some(r.e);
                rep
            }
            Err(why) => IndexReport::empty(IndexName::EtaAbc, n, dof_abc, limit_abc, why),
        }
    };

    // η_C (§4.3.4, Eqs. 4.20–4.22).
    let c = if dof_c == 0 {
        IndexReport::empty(
            IndexName::EtaC,
            n,
            0,
            None,
            format!(
                "Ψ_s = [Γ_s | G_s] ({}×{}) has rank {} = m_s: no left null space, so η_C is not computable ({})",
                psi.nrows(),
                psi.ncols(),
                w_u.rank,
                if input.model.a().nrows() >= input.y.ncols() {
                    format!(
                        "Ψ_s has n(s + 1) columns for m(s + 1) rows: with n = {} states and m = {} outputs no parity order s gives one; η_C needs a model with fewer states than outputs. Isolation then rests on η_AC alone",
                        input.model.a().nrows(),
                        input.y.ncols()
                    )
                } else {
                    "raise the parity order s (mismatch.order)".to_string()
                }
            ),
        )
    } else {
        let r = residuals(&w_u.basis, "the residual W^o [I | −H_s] z_s of Eq. 4.21")?;
        match r.whitener {
            Ok(wh) => {
                let f = linalg::ewma(r.e.as_ref(), lambda);
                finish(IndexName::EtaC, dof_c, f.as_ref(), s, &wh)
            }
            Err(why) => IndexReport::empty(IndexName::EtaC, n, dof_c, chi2_limit(dof_c, o.alpha), why),
        }
    };

    // η_AC (§4.3.3, Eqs. 4.14–4.19): R_{s,e,ac} = R_{s,e} (Remark 4.3.3).
    if let Some(kf) = o.k_f
        && !(s..n).contains(&kf)
    {
        return Err(Error::BadOption { option: "mismatch.k_f", detail: format!("k_f = {kf} is not in [s, N) = [{s}, {n})") });
    }
    let mut k_f_used = None;
    let ac = match (&abc_whitener, &abc_e) {
        (Some(wh), Some(e)) => {
            let kf = match o.k_f {
                Some(k) => Ok(k),
                None => match abc.alarms.first() {
                    Some(a) if a.start_sample + s + 1 < n => Ok(a.start_sample + s + 1),
                    Some(a) => Err(format!("k_f = n_f + s + 1 = {} is past the end of the data ({n} samples)", a.start_sample + s + 1)),
                    None => {
                        Err("η_ABC never alarms, so there is no n_f and no default k_f = n_f + s + 1; give k_f to compute η_AC anyway"
                            .into())
                    }
                },
            };
            match kf {
                Err(why) => IndexReport::empty(IndexName::EtaAc, n, dof_abc, limit_abc, why),
                Ok(kf) => {
                    k_f_used = Some(kf);
                    let j0 = kf - s;
                    let us = stacked(input.u, s);
                    let cols = e.ncols() - j0;
                    match linalg::project_out(e.as_ref().subcols(j0, cols), us.as_ref().subcols(j0, cols), o.max_condition) {
                        Ok((eac, cond)) => {
                            let f = linalg::ewma(eac.as_ref(), lambda);
                            let mut rep = finish(IndexName::EtaAc, dof_abc, f.as_ref(), kf, wh);
                            rep.excitation_condition = Some(cond);
                            rep
                        }
                        Err(err) => {
                            let (why, cond) = match err {
                                Error::Singular { condition, .. } => (
                                    format!(
                                        "U Uᵀ of the stacked inputs over samples [{kf}, {n}) is singular (condition number {condition:.3e}, limit {:.1e}): the inputs are not persistently exciting there (Eq. 4.16)",
                                        o.max_condition
                                    ),
                                    condition.is_finite().then_some(condition),
                                ),
                                other => (other.to_string(), None),
                            };
                            let mut rep = IndexReport::empty(IndexName::EtaAc, n, dof_abc, limit_abc, why);
                            rep.excitation_condition = cond;
                            rep
                        }
                    }
                }
            }
        }
        _ => IndexReport::empty(
            IndexName::EtaAc,
            n,
            dof_abc,
            limit_abc,
            "η_ABC is not computable, and η_AC uses its residuals and covariance".into(),
        ),
    };

    // Table 4.1, sample by sample.
    let per_sample: Vec<Isolation> = (0..n).map(|k| isolate(abc.flag(k), ac.flag(k), c.flag(k))).collect();
    let isolation = isolation_intervals(&per_sample);
    let share = o.isolation_share;
    let (verdict, verdict_reason) = match &abc.not_computable {
        Some(why) => (Isolation::Undetermined, format!("η_ABC is not computable: {why}")),
        None if abc.alarms.is_empty() => (Isolation::None, "η_ABC never exceeds its limit persistently: no mismatch detected".into()),
        None => {
            let all: Vec<usize> = abc.alarms.iter().flat_map(|a| a.start_sample..=a.end_sample).collect();
            let (v, why) = summarise(&all, &ac, &c, share);
            let total = all.len();
            (v, format!("η_ABC alarms on {total} samples from sample {} ({} alarms); {why}", abc.alarms[0].start_sample, abc.alarms.len()))
        }
    };
    let verdict_reason = match abc.reference_alarm_samples {
        0 => verdict_reason,
        k => format!(
            "{verdict_reason}. Caveat: inside the reference period [{}, {}), taken as mismatch-free, η_ABC exceeds its limit persistently on {k} samples (not counted as alarms): the model does not fit the stretch it is trusted on; choose a reference period without a change, or check the model",
            o.reference_start, o.reference_end
        ),
    };
    let episodes = abc
        .alarms
        .iter()
        .map(|a| {
            let ks: Vec<usize> = (a.start_sample..=a.end_sample).collect();
            IsolationInterval { start_sample: a.start_sample, end_sample: a.end_sample, matrices: summarise(&ks, &ac, &c, share).0 }
        })
        .collect();

    let indices = vec![abc, ac, c];
    Ok(MismatchReport {
        method: "parity_space",
        limit: indices[0].limit,
        alarms: indices[0].alarms.clone(),
        verdict,
        verdict_reason,
        series: indices.iter().map(|i| i.series.clone()).collect(),
        indices,
        isolation,
        episodes,
        samples: n,
        s,
        alpha: o.alpha,
        ewma_lambda: lambda,
        covariance_source,
        reference_start: o.reference_start,
        reference_end: o.reference_end,
        reference_samples_used: reference_used,
        k_f: k_f_used,
        rank_tolerance: o.rank_tolerance,
        gamma_rank: w_o.rank,
        gamma_singular_values: w_o.singular_values,
        psi_rank: w_u.rank,
        psi_singular_values: w_u.singular_values,
        persistence,
        per_sample,
    })
}

/// Table 4.1 over η_ABC alarm samples `ks`: η_AC (η_C) reads 1 when it
/// alarms on at least `share` of the samples of `ks` where both are defined.
/// When η_C is not computable at all (no left null space of Ψ_s), η_AC
/// reads alone (Table 4.1 with η_C unknown: "B" or "A or C").
fn summarise(ks: &[usize], ac: &IndexReport, c: &IndexReport, share: f64) -> (Isolation, String) {
    let without_c = c.not_computable.is_some();
    let both: Vec<usize> = ks.iter().copied().filter(|&k| ac.flag(k).is_some() && (without_c || c.flag(k).is_some())).collect();
    if both.is_empty() {
        let why = ac.not_computable.as_deref().or(c.not_computable.as_deref()).unwrap_or("η_AC starts after these samples");
        return (Isolation::Undetermined, format!("η_AC or η_C is not available there ({why}): mismatch detected, not isolated"));
    }
    let frac = |ix: &IndexReport| both.iter().filter(|&&k| ix.flag(k) == Some(true)).count() as f64 / both.len() as f64;
    let f_ac = frac(ac);
    if without_c {
        let v = isolate(Some(true), Some(f_ac >= share), None);
        return (
            v,
            format!(
                "on the {} of them where η_AC is defined, η_AC alarms on {:.1} % (threshold {:.0} %); η_C is not computable, so C is not told apart: \"{v}\"",
                both.len(),
                100.0 * f_ac,
                100.0 * share
            ),
        );
    }
    let f_c = frac(c);
    let v = isolate(Some(true), Some(f_ac >= share), Some(f_c >= share));
    (
        v,
        format!(
            "on the {} of them where η_AC and η_C are defined, η_AC alarms on {:.1} % and η_C on {:.1} % (threshold {:.0} %): \"{v}\"",
            both.len(),
            100.0 * f_ac,
            100.0 * f_c,
            100.0 * share
        ),
    )
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::noise;

    /// The worst |eᵀR⁻¹e / eᵀR̂⁻¹e − 1| over 50 fixed directions e: how far
    /// η computed with R̂ strays from η computed with R.
    fn mismatch_of(r: MatRef<'_, f64>, r_hat: MatRef<'_, f64>) -> f64 {
        let (wh, wh_hat) = (linalg::Whitener::new(r, "R", 1e12).unwrap(), linalg::Whitener::new(r_hat, "R̂", 1e12).unwrap());
        let d = r.nrows();
        (0..50)
            .map(|k| {
                let v = Mat::<f64>::from_fn(d, 1, |i, _| ((i * 31 + k * 17) % 13) as f64 - 6.0 + 0.1 * k as f64);
                (wh.eta(v.as_ref())[0] / wh_hat.eta(v.as_ref())[0] - 1.0).abs()
            })
            .fold(0.0, f64::max)
    }

    #[test]
    fn filtered_covariance_of_the_ma_residual() {
        // The fault-free residual W_o o_s(k) of the §4.4 model is MA(2): its
        // EWMA has covariance residual_covariance(…, λ), not λ/(2−λ) R_{s,e}.
        let model = Model::new(
            faer::mat![[0.6082, -0.0100], [2.2668, 0.0364]],
            faer::mat![[0.5602, 0.0008], [1.3760, 0.3026]],
            faer::mat![[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]],
        )
        .unwrap();
        let p = parity_matrices(&model, 2);
        let w = left_null_space(p.gamma.as_ref(), 1e-9, "Γ").unwrap().basis;
        let n = 40_000;
        let sd = [0.1, 0.05, 0.1, 0.05];
        let cols: Vec<Vec<f64>> = (0..4).map(|i| noise(n, 11 + i as u64)).collect();
        let y = Mat::<f64>::from_fn(n, 4, |k, i| sd[i] * cols[i][k]);
        let u = Mat::<f64>::zeros(n, 2);
        let e = primary_residuals(w.as_ref(), p.h.as_ref(), y.as_ref(), u.as_ref(), 2);
        let r_o = Mat::<f64>::from_fn(4, 4, |i, j| if i == j { sd[i] * sd[i] } else { 0.0 });
        let r_p = Mat::<f64>::zeros(2, 2);
        let lambda = 0.2;
        let f = linalg::ewma(e.as_ref(), lambda);
        let est = linalg::second_moment(f.as_ref().subcols(100, f.ncols() - 100));
        let exact = residual_covariance(w.as_ref(), p.g.as_ref(), r_o.as_ref(), r_p.as_ref(), 2, lambda);
        let naive =
            residual_covariance(w.as_ref(), p.g.as_ref(), r_o.as_ref(), r_p.as_ref(), 2, 1.0) * faer::Scale(lambda / (2.0 - lambda));
        let (good, bad) = (mismatch_of(exact.as_ref(), est.as_ref()), mismatch_of(naive.as_ref(), est.as_ref()));
        println!("EWMA covariance, worst η ratio error: exact formula {good:.3}, naive λ/(2−λ) scaling {bad:.3}");
        assert!(good < 0.1, "exact formula off by {good}");
        assert!(bad > 0.3, "the naive λ/(2−λ) scaling should be visibly wrong, off by {bad}");
    }

    #[test]
    fn options_are_validated_with_their_names() {
        let check = |f: fn(&mut MismatchOptions), want: &str| {
            let mut o = MismatchOptions::default();
            f(&mut o);
            let e = o.validate().unwrap_err().to_string();
            assert!(e.starts_with(want), "{e}");
        };
        check(|o| o.alpha = 1.0, "mismatch.alpha");
        check(|o| o.order = Some(0), "mismatch.order");
        check(|o| o.ewma_lambda = 1.5, "mismatch.ewma_lambda");
        check(|o| o.reference_end = 0, "mismatch.reference_end");
        check(|o| o.min_run = 0, "mismatch.min_run");
        check(|o| o.rank_tolerance = 0.0, "mismatch.rank_tolerance");
        check(|o| o.max_condition = f64::NAN, "mismatch.max_condition");
        check(|o| o.isolation_share = 0.0, "mismatch.isolation_share");
        assert!(MismatchOptions::default().validate().is_ok());
        let o: MismatchOptions = toml::from_str("alpha = 0.05\nk_f = 600").unwrap();
        assert_eq!((o.alpha, o.k_f, o.order, o.min_run), (0.05, Some(600), None, 15));
    }
}
