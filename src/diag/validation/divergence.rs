//! Control-relevant closed-loop model validation by the two-model divergence
//! method (ch. 5): a fixed model M̂0 = {Ŝ0, N̂0, σ̂0²} fitted on a reference
//! period, a model M̂1 = {Ŝ1, N̂1, σ̂1²} tracked recursively with forgetting
//! factor λ, and two statistics whose mean is zero while the loop behaves as
//! M̂0 and negative after a change (Lemmas 5.1–5.2, Theorem 5.1):
//!
//! - **Algorithm 1** (§5.3), Eq. 5.13, with the innovations
//!   e = (1/(Ŝ N̂)) (y − (1 − Ŝ) r) of Eq. 5.14:
//!   η = −e⁰²/(2σ̂0²) + e¹²/(2σ̂1²) + ½ − (σ̂0² + (e⁰ − e¹)²)/(2σ̂1²).
//!   Sensitive to changes of S (the plant as the loop sees it) and of N.
//! - **Algorithm 2** (§5.4), Eqs. 5.28–5.30, with v = y − (1 − Ŝ) r:
//!   μ = −v⁰² + v¹² − (v⁰ − v¹)². Sensitive to changes of S only.
//!
//! Each statistic goes through the lower CUSUM of Eqs. 5.42–5.43
//! ([`super::cusum`]) with K = 0.5σ, H = 5σ, σ its standard deviation over a
//! σ reference stretch after the model reference period (§5.6: M̂0 on samples
//! 1–1000, σ on 1001–1900, CUSUM from 1901).
//!
//! **Model structures.** Two ways to get Ŝ and N̂ (Remark 5.3.1):
//! - [`Structure::ClosedLoop`] (the thesis's route; the default without a
//!   controller, and what the §5.6 tests use): T = 1 − S and
//!   H = S N identified from {r, y} as y = T r + H a. r is external, so this
//!   is an open-loop problem and a Box–Jenkins-type structure (T and H
//!   parameterised apart) gives a T̂ that does not depend on the noise
//!   model, which algorithm 2 needs. Default orders BJ(nb 30, nc 0, nd 10,
//!   nf 0, nk 4): y = q⁻⁴B(q) r + a/D(q), an FIR T̂ long enough for the
//!   §5.6 closed-loop impulse response and an AR(10) Ŝ N̂ (which has a zero
//!   at z = 1 from integral action, so no finite AR is exact; no 1/C filter
//!   is needed). Then e = D̂ (y − B̂ r) (Eq. 5.14) and v = y − B̂ r (Eq. 5.29).
//! - [`Structure::KnownController`] (the default when [`run`] is given C):
//!   G and N identified from {u, y} with
//!   u = C(r − y) rebuilt from the known controller C (started from the
//!   logged u when there is one), as a Box–Jenkins model
//!   y = q^{-nk} B/F u + C/D a; then Ŝ = 1/(1 + ĜC). Algebraically
//!   e = (1/N̂)(y − Ĝu) equals Eq. 5.14 (the pole of 1/Ŝ at z = 1 from
//!   integral action cancels). Default orders BJ(1, 1, 1, 1, nk 4), the
//!   structure of the §5.6 plant. Far fewer parameters, so M̂1 is much less
//!   noisy and the test much more sensitive: on §5.6 it also flags the
//!   Kp = 0.40 change that the thesis calls not control-relevant.
//!
//! M̂0 is fitted by [`fit_plr`] (iterated pseudo-linear regression) on the
//! model reference period; M̂1 by [`RecursivePlr`] started at M̂0 at the first
//! sample, so e¹(t) and σ̂1²(t−1) are a-priori quantities; v¹(t) uses
//! Ŝ1 = Ŝ(θ̂(t−1)) applied to r as a fixed filter (its impulse response up
//! to where it has decayed to 1e-9). A θ̂(t−1) whose closed loop Ŝ1 is
//! unstable is replaced by the last stable one (counted in the report).
//!
//! **Persistent violation** (errata, ch. 5). An algorithm alarms when s_L > H
//! for at least `alarm_min_run` consecutive samples (default 400), runs
//! closer than `alarm_merge_gap` (default 0) samples merging first
//! ([`crate::diag::alarm::Persistence`]). Under a real shift s_L grows
//! without bound and stays above H; without one it returns below H after
//! tens to a couple of hundred samples (the statistics are autocorrelated
//! through M̂1, whose memory is 1/(1 − λ) ≈ 33 samples). A brief crossing is
//! reported in `first_crossing_sample` but is no alarm.
//!
//! **Verdict** (§5.6, case 3): both algorithms alarm → plant change (the
//! sensitivity function changed; the disturbance may have changed too);
//! algorithm 1 only → disturbance change; algorithm 2 only → a change of S
//! that algorithm 1 did not confirm (η weights mismatch by 1/|Ŝ N̂|², μ by
//! Φ_r alone; treat as a suspected plant change); neither → no change.
//!
//! ```
//! use forensics::diag::validation::divergence::{DivergenceOptions, Verdict, run};
//! use forensics::model::ident::recursive::Orders;
//! // A loop that never changes: y = q⁻¹ 0.5/(1 − 0.5q⁻¹) u + 0.3 w, u = 0.5 (r − y).
//! let n = 2000;
//! let (mut y, mut u, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
//! let mut seed = 1u64;
//! let mut rand = || {
//!     seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
//!     (seed >> 11) as f64 / (1u64 << 53) as f64 - 0.5
//! };
//! let mut yp = 0.0;
//! for t in 0..n {
//!     r[t] = if rand() > 0.0 { 1.0 } else { -1.0 };
//!     if t > 0 { yp = 0.5 * yp + 0.5 * u[t - 1]; }
//!     y[t] = yp + 0.3 * rand();
//!     u[t] = 0.5 * (r[t] - y[t]);
//! }
//! let opts = DivergenceOptions::default()
//!     .with_orders(Orders::bj(10, 0, 2, 0, 1))
//!     .with_reference_periods(0..500, 500..1000);
//! let report = run(&r, &y, None, None, &opts).unwrap();
//! assert_eq!(report.verdict, Verdict::NoChange);
//! ```

use std::ops::Range;

use serde::{Deserialize, Serialize};

use super::cusum::{CusumOptions, LowerCusum};
use crate::diag::alarm::{AlarmInterval, Persistence, Series, alarm_intervals};
use crate::error::{Error, Result};
use crate::model::ident::recursive::{Orders, PolyModel, RecursiveOptions, RecursivePlr, fit_plr};
use crate::model::tf::Tf;

/// How Ŝ and N̂ are obtained (Remark 5.3.1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Structure {
    /// T̂ = 1 − Ŝ and Ĥ = Ŝ N̂ from {r, y}, the thesis's route (Eq. 5.14).
    ClosedLoop,
    /// Ĝ, N̂ from {u = C(r − y), y} as a Box–Jenkins model; Ŝ = 1/(1 + ĜC)
    /// (Remark 5.3.1, second method).
    KnownController,
}

impl Structure {
    /// Default orders for §5.6 (nk = 4, the plant's dead time):
    /// BJ(nb 30, nc 0, nd 10, nf 0): y = q⁻⁴B(q) r + a/D(q) from {r, y}
    /// (an FIR T̂ spanning the closed-loop impulse response, an AR(10)
    /// Ŝ N̂); BJ(1, 1, 1, 1) from {u, y} with a known controller (the
    /// structure of the §5.6 plant and disturbance).
    pub fn default_orders(self) -> Orders {
        match self {
            Structure::ClosedLoop => Orders::bj(30, 0, 10, 0, 4),
            Structure::KnownController => Orders::bj(1, 1, 1, 1, 4),
        }
    }
}

/// Settings of the two-model divergence test. Sample indices are 0-based
/// (the thesis's sample n is index n − 1); ranges are half-open.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct DivergenceOptions {
    /// Take each CUSUM target (η_tar, μ_tar of Eqs. 5.42–5.43) as the
    /// statistic's mean over `sigma_reference` instead of `cusum.target`.
    /// Lemma 5.1 gives E(η) = 0 under H0 only for the true models; with M̂1
    /// adapting to the same data (λ = 0.97 remembers ~33 samples) η is biased
    /// below 0 on slow loops, and a target of 0 then alarms on no change.
    /// `None`: the caller's default, false here (the thesis's 0); `forensics
    /// validate` takes true unless the options file says otherwise.
    pub target_from_reference: Option<bool>,
    /// Model structure. Default `None`: [`Structure::KnownController`] when
    /// [`run`] is given the controller, else [`Structure::ClosedLoop`] (the
    /// thesis's {r, y} route, which the §5.6 tests use).
    pub structure: Option<Structure>,
    /// Orders of M̂0 and M̂1; `None`: [`Structure::default_orders`]. Set nk
    /// to the loop's dead time in samples.
    pub orders: Option<Orders>,
    /// Forgetting factor λ of M̂1. Default: 0.97 (§5.6).
    pub lambda: f64,
    /// Samples M̂0 is fitted on. Default: 0..1000 (§5.6, samples 1–1000).
    /// Not an options-file key: a log's periods are set by time
    /// (`--reference`).
    #[serde(skip)]
    pub model_reference: Range<usize>,
    /// Samples σ_η, σ_μ are estimated on; the CUSUM starts after them.
    /// Default: 1000..1900 (§5.6, samples 1001–1900). Not an options-file
    /// key (`--sigma-reference`).
    #[serde(skip)]
    pub sigma_reference: Range<usize>,
    /// CUSUM target, K and H in σ. Default: 0, 0.5σ, 5σ (§5.6).
    pub cusum: CusumOptions,
    /// Shortest run of consecutive samples with s_L > H that is an alarm
    /// ("persistent violation"). Default: 400 (40 % of the §5.6 post-change
    /// window; see docs/validation.md for the measured run lengths).
    pub alarm_min_run: usize,
    /// Runs of s_L > H separated by at most this many samples merge.
    /// Default: 0 (consecutive samples only).
    pub alarm_merge_gap: usize,
    /// P(0) = δI of the estimators. Default: 1e4.
    pub initial_covariance: f64,
    /// Passes of the M̂0 fit ([`fit_plr`]). Default: 4.
    pub reference_passes: usize,
    /// Samples at the start of the model reference period left out of
    /// σ̂0² (filter transient). Default: 50.
    pub burn_in: usize,
}

impl Default for DivergenceOptions {
    fn default() -> Self {
        DivergenceOptions {
            target_from_reference: None,
            structure: None,
            orders: None,
            lambda: 0.97,
            model_reference: 0..1000,
            sigma_reference: 1000..1900,
            cusum: CusumOptions::default(),
            alarm_min_run: 400,
            alarm_merge_gap: 0,
            initial_covariance: 1e4,
            reference_passes: 4,
            burn_in: 50,
        }
    }
}

impl DivergenceOptions {
    /// Check the options on their own (the data length is checked by
    /// [`run`]).
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |option: &'static str, detail: String| Err(Error::BadOption { option, detail });
        if !(self.lambda > 0.0 && self.lambda <= 1.0) {
            return bad("divergence.lambda", format!("forgetting factor must be in (0, 1], got {}", self.lambda));
        }
        if self.model_reference.start >= self.model_reference.end {
            return bad("divergence.model_reference", format!("{:?} is empty", self.model_reference));
        }
        if self.sigma_reference.start >= self.sigma_reference.end {
            return bad("divergence.sigma_reference", format!("{:?} is empty", self.sigma_reference));
        }
        if self.sigma_reference.start < self.model_reference.end {
            return bad(
                "divergence.sigma_reference",
                format!(
                    "{:?} starts inside the model reference period {:?}; σ must come from samples M̂0 was not fitted on",
                    self.sigma_reference, self.model_reference
                ),
            );
        }
        if self.alarm_min_run == 0 {
            return bad("divergence.alarm_min_run", "must be at least 1 sample".into());
        }
        if !(self.initial_covariance.is_finite() && self.initial_covariance > 0.0) {
            return bad("divergence.initial_covariance", format!("must be a positive number, got {}", self.initial_covariance));
        }
        if self.reference_passes == 0 {
            return bad("divergence.reference_passes", "must be at least 1".into());
        }
        if self.burn_in >= self.model_reference.len() {
            return bad(
                "divergence.burn_in",
                format!("{} samples leave nothing of the model reference period {:?}", self.burn_in, self.model_reference),
            );
        }
        if let Some(o) = self.orders {
            o.validate()?;
            if o.nb == 0 {
                return bad("divergence.orders", "nb must be ≥ 1: the test needs the r → y (or u → y) relation".into());
            }
        }
        self.cusum.validate()
    }

    /// Set the model structure.
    pub fn with_structure(mut self, structure: Structure) -> Self {
        self.structure = Some(structure);
        self
    }

    /// Set the orders of M̂0 and M̂1.
    pub fn with_orders(mut self, orders: Orders) -> Self {
        self.orders = Some(orders);
        self
    }

    /// Set the model and σ reference periods (sample indices, half-open).
    pub fn with_reference_periods(mut self, model: Range<usize>, sigma: Range<usize>) -> Self {
        self.model_reference = model;
        self.sigma_reference = sigma;
        self
    }

    /// Set the persistence rule: runs of at least `min_run` samples with
    /// s_L > H, merged across gaps of at most `merge_gap`.
    pub fn with_alarm_rule(mut self, min_run: usize, merge_gap: usize) -> Self {
        self.alarm_min_run = min_run;
        self.alarm_merge_gap = merge_gap;
        self
    }

    /// The alarm rule as a [`Persistence`].
    pub fn persistence(&self) -> Persistence {
        Persistence { min_run: self.alarm_min_run, merge_gap: self.alarm_merge_gap }
    }
}

/// An inclusive stretch of samples.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub struct SampleRange {
    /// First sample.
    pub start_sample: usize,
    /// Last sample (inclusive).
    pub end_sample: usize,
}

impl From<&Range<usize>> for SampleRange {
    fn from(r: &Range<usize>) -> Self {
        SampleRange { start_sample: r.start, end_sample: r.end - 1 }
    }
}

/// What the pair of algorithms says (§5.6, case 3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Verdict {
    /// Neither algorithm alarms.
    #[serde(rename = "no_change")]
    NoChange,
    /// Both alarm: the sensitivity function (the plant, an actuator or a
    /// sensor as the loop sees it) changed; the disturbance may have too.
    #[serde(rename = "plant_change")]
    PlantChange,
    /// Only algorithm 1 alarms: the disturbance dynamics changed, S did not.
    #[serde(rename = "disturbance_change")]
    DisturbanceChange,
    /// Only algorithm 2 alarms: a change of S that algorithm 1 did not
    /// confirm; a suspected plant change.
    #[serde(rename = "algorithm_2_only")]
    Algorithm2Only,
    /// At least one algorithm could not be computed (see `reason`).
    #[serde(rename = "not_computable")]
    NotComputable,
}

/// One algorithm's outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum AlgorithmVerdict {
    /// At least one persistent violation.
    Alarm,
    /// No persistent violation.
    NoAlarm,
    /// The statistic or its CUSUM limits could not be computed.
    NotComputable,
}

/// Algorithm 1 or 2: the statistic, its CUSUM and the alarms.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct AlgorithmReport {
    /// 1 (η, §5.3) or 2 (μ, §5.4).
    pub algorithm: u8,
    /// `eta_lower_cusum` (Eqs. 5.13, 5.42) or `mu_lower_cusum` (Eqs. 5.28,
    /// 5.43).
    pub method: &'static str,
    /// Decision interval H = h_sigmas · σ (`None` if not computable).
    pub limit: Option<f64>,
    /// Reference value K.
    pub k: Option<f64>,
    /// σ of the statistic over the σ reference stretch.
    pub sigma: Option<f64>,
    /// CUSUM target.
    pub target: f64,
    /// Persistent violations (s_L > H), sample indices.
    pub alarms: Vec<AlarmInterval>,
    /// First sample of the first alarm (where its run of s_L > H began).
    pub first_alarm_sample: Option<usize>,
    /// Sample at which the first alarm became persistent (its start plus
    /// `alarm_min_run` − 1): when an on-line user would have known.
    pub first_alarm_confirmed_sample: Option<usize>,
    /// First sample with s_L > H, persistent or not.
    pub first_crossing_sample: Option<usize>,
    /// Samples with s_L > H.
    pub samples_above_limit: usize,
    /// Alarm, no alarm, or not computable.
    pub verdict: AlgorithmVerdict,
    /// Why it is not computable.
    pub reason: Option<String>,
    /// `eta` or `mu`, `cusum` (s_L), `limit` (H): one value per input
    /// sample, `null` where undefined.
    pub series: Vec<Series>,
}

impl AlgorithmReport {
    /// The series called `name`.
    pub fn series(&self, name: &str) -> Option<&Series> {
        self.series.iter().find(|s| s.name == name)
    }

    /// Share of the samples `range` (where s_L is defined) with s_L > H.
    pub fn share_above_limit(&self, range: Range<usize>) -> Option<f64> {
        let h = self.limit?;
        let s = self.series("cusum")?;
        let v: Vec<f64> = s.values.get(range)?.iter().flatten().copied().collect();
        (!v.is_empty()).then(|| v.iter().filter(|&&x| x > h).count() as f64 / v.len() as f64)
    }
}

/// Report of [`run`] (JSON: `method` = `two_model_divergence`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DivergenceReport {
    /// Always `two_model_divergence`.
    pub method: &'static str,
    /// Overall verdict.
    pub verdict: Verdict,
    /// Why the verdict is `not_computable`.
    pub reason: Option<String>,
    /// Model structure used.
    pub structure: Structure,
    /// Orders of M̂0 and M̂1.
    pub orders: Orders,
    /// Forgetting factor of M̂1.
    pub lambda: f64,
    /// Samples M̂0 was fitted on.
    pub model_reference: SampleRange,
    /// Samples σ was estimated on.
    pub sigma_reference: SampleRange,
    /// First CUSUM sample.
    pub cusum_start_sample: usize,
    /// K in σ.
    pub k_sigmas: f64,
    /// H in σ.
    pub h_sigmas: f64,
    /// The persistence rule for alarms.
    pub alarm_rule: Persistence,
    /// M̂0 (polynomials in q⁻¹).
    pub model0: PolyModel,
    /// σ̂0², the innovation variance of M̂0 on its reference period.
    pub sigma0_sq: f64,
    /// M̂1 at the last sample.
    pub model1_final: PolyModel,
    /// M̂1 updates rejected by the stability projection.
    pub model1_rejected_updates: usize,
    /// Samples where Ŝ1 was unstable and the last stable Ŝ1 was used.
    pub model1_unstable_samples: usize,
    /// Algorithms 1 and 2.
    pub algorithms: Vec<AlgorithmReport>,
    /// Documented limits that apply to this verdict, in words (empty when
    /// none does): a `plant_change` after which the disturbance grew may be
    /// a disturbance change (algorithm 2's μ grows with v⁰'s variance).
    pub caveats: Vec<String>,
}

impl DivergenceReport {
    /// Algorithm 1 or 2.
    pub fn algorithm(&self, k: u8) -> Option<&AlgorithmReport> {
        self.algorithms.iter().find(|a| a.algorithm == k)
    }
}

/// Run algorithms 1 and 2 on a reference r and output y of one loop.
/// `controller` is the loop's C(q⁻¹) (needed by
/// [`Structure::KnownController`]). `logged_u` is the loop's controller
/// output on the same grid and about the same operating point, when the
/// log has it: the rebuilt u = C(r − y) then starts from its first samples
/// (C's state, an integrator's included, is the log's, not rest) and is
/// moved by its mean offset from it over the model reference period (a
/// controller without integral action keeps a bias). Without it u is
/// rebuilt from rest, which is right only for a log that starts at rest;
/// on one that starts in steady operation an integrating C's rebuild sits
/// a constant offset from the u the plant got, and algorithm 1 alarms.
///
/// # Errors
/// [`Error::BadLayout`] if r and y differ in length; [`Error::NotNumeric`]
/// for a non-finite sample; [`Error::BadOption`] for bad options, a
/// reference stretch outside the data or too short for the orders, or a
/// known-controller structure without a controller; [`Error::UnstableModel`]
/// if M̂0's closed loop Ŝ0 or its predictor is unstable. A statistic whose σ
/// is zero makes that algorithm (and the verdict) `not_computable`, with the
/// reason.
pub fn run(r: &[f64], y: &[f64], controller: Option<&Tf>, logged_u: Option<&[f64]>, opts: &DivergenceOptions) -> Result<DivergenceReport> {
    opts.validate()?;
    check_data(r, y, logged_u, opts)?;
    let structure = opts.structure.unwrap_or(if controller.is_some() { Structure::KnownController } else { Structure::ClosedLoop });
    let c = match (structure, controller) {
        (Structure::KnownController, None) => {
            return Err(Error::BadOption {
                option: "divergence.structure",
                detail: "known_controller needs the loop's controller C (give it in the plant file) or use closed_loop".into(),
            });
        }
        (s, c) => (s == Structure::KnownController).then(|| c.cloned()).flatten(),
    };
    let orders = opts.orders.unwrap_or(structure.default_orders());
    orders.validate()?;
    let n = y.len();
    let mr = opts.model_reference.clone();
    let need = 2 * orders.n_params() + orders.lag() + opts.burn_in + 1;
    if mr.len() < need {
        return Err(Error::BadOption {
            option: "divergence.model_reference",
            detail: format!("{} samples are too few to fit {} parameters (need at least {need})", mr.len(), orders.n_params()),
        });
    }

    // The model input: u = C(r − y) with a known controller, r otherwise.
    let x: Vec<f64> = match (&c, logged_u) {
        (Some(c), Some(u)) => {
            let e: Vec<f64> = r.iter().zip(y).map(|(r, y)| r - y).collect();
            let mut x = c.filter_from(&e, &u[..c.history_len().min(n)]);
            let offset = mr.clone().map(|t| u[t] - x[t]).sum::<f64>() / mr.len() as f64;
            x.iter_mut().for_each(|v| *v += offset);
            x
        }
        (Some(c), None) => c.filter(&r.iter().zip(y).map(|(r, y)| r - y).collect::<Vec<_>>()),
        (None, _) => r.to_vec(),
    };

    // M̂0 on the model reference period.
    let (m0, _) = fit_plr(orders, &x[mr.clone()], &y[mr.clone()], opts.reference_passes, opts.initial_covariance)?;
    let t0 = complementary(&m0, c.as_ref());
    let rho0 = stable_s0(&t0)?;
    let e0 = m0.innovations(&x, y)?;
    let tail = &e0[mr.start + opts.burn_in..mr.end];
    let sigma0_sq = tail.iter().map(|e| e * e).sum::<f64>() / tail.len() as f64;
    if !(sigma0_sq.is_finite() && sigma0_sq > 0.0) {
        return Err(Error::BadOption {
            option: "divergence.model_reference",
            detail: format!("M̂0 predicts the reference period exactly (σ̂0² = {sigma0_sq}); the divergence test needs noise"),
        });
    }
    let t0r = t0.filter(r);

    // M̂1, recursively from M̂0, over the whole record.
    let ropts = RecursiveOptions {
        lambda: opts.lambda,
        initial_covariance: opts.initial_covariance,
        max_trace_per_parameter: opts.initial_covariance,
    };
    let mut plr = RecursivePlr::from_model(&m0, &ropts, Some(sigma0_sq))?;
    let mut eta = vec![None; n];
    let mut mu = vec![None; n];
    let mut v0s = vec![0.0; n];
    let mut last_stable = (t0.clone(), fir_len(&t0, rho0));
    let mut unstable = 0;
    for t in 0..n {
        let analysed = t >= mr.end;
        if analysed {
            // Ŝ1 from θ̂(t−1), as a fixed filter on r.
            let t1 = complementary(&plr.model(), c.as_ref());
            match t1.spectral_radius() {
                Ok(rho) if rho < 1.0 => {
                    let len = fir_len(&t1, rho);
                    last_stable = (t1, len);
                }
                _ => unstable += 1,
            }
        }
        let step = plr.step(x[t], y[t]);
        if !analysed {
            continue;
        }
        // Eq. 5.13.
        if let Some(s1) = step.prior_variance.filter(|s| *s > 0.0) {
            let (a, b, s0) = (e0[t], step.prior_error, sigma0_sq);
            let v = -a * a / (2.0 * s0) + b * b / (2.0 * s1) + 0.5 - (s0 + (a - b) * (a - b)) / (2.0 * s1);
            eta[t] = v.is_finite().then_some(v);
        }
        // Eqs. 5.28–5.30.
        let (t1, len) = &last_stable;
        let v0 = y[t] - t0r[t];
        v0s[t] = v0;
        let v1 = y[t] - fir_at(t1, *len, r, t);
        let m = -v0 * v0 + v1 * v1 - (v0 - v1) * (v0 - v1);
        mu[t] = m.is_finite().then_some(m);
    }

    let start = opts.sigma_reference.end;
    let algorithms = vec![
        algorithm_report(1, "eta_lower_cusum", "eta", &eta, opts, start),
        algorithm_report(2, "mu_lower_cusum", "mu", &mu, opts, start),
    ];
    let (verdict, reason) = verdict(&algorithms);
    let caveats = plant_change_caveat(verdict, &algorithms, &v0s, &opts.sigma_reference).into_iter().collect();
    Ok(DivergenceReport {
        method: "two_model_divergence",
        verdict,
        reason,
        structure,
        orders,
        lambda: opts.lambda,
        model_reference: (&opts.model_reference).into(),
        sigma_reference: (&opts.sigma_reference).into(),
        cusum_start_sample: start,
        k_sigmas: opts.cusum.k_sigmas,
        h_sigmas: opts.cusum.h_sigmas,
        alarm_rule: opts.persistence(),
        model0: m0,
        sigma0_sq,
        model1_final: plr.model(),
        model1_rejected_updates: plr.rejected_updates(),
        model1_unstable_samples: unstable,
        algorithms,
        caveats,
    })
}

/// Variance of v⁰ after the first alarm against the σ stretch above which a
/// `plant_change` is said to be possibly a disturbance change.
const DISTURBANCE_GROWTH: f64 = 2.0;

/// The caveat of a `plant_change` whose disturbance grew (docs/validation.md,
/// known limit 1): μ = −2v⁰(v⁰ − v¹) has a variance proportional to v⁰'s,
/// so a disturbance that grows drives algorithm 2's CUSUM over H without a
/// change of S. A real change of S raises v⁰'s variance too, so this says
/// "may", with the ratio.
fn plant_change_caveat(verdict: Verdict, a: &[AlgorithmReport], v0: &[f64], sigma: &Range<usize>) -> Option<String> {
    if verdict != Verdict::PlantChange {
        return None;
    }
    let first = a.iter().filter_map(|a| a.first_alarm_sample).min()?;
    let var = |x: &[f64]| {
        let m = x.iter().sum::<f64>() / x.len() as f64;
        x.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / x.len() as f64
    };
    let (before, after) = (var(v0.get(sigma.clone())?), var(v0.get(first..)?));
    let ratio = after / before;
    (ratio.is_finite() && ratio > DISTURBANCE_GROWTH).then(|| {
        format!(
            "y − T̂0 r varies {ratio:.1}× as much after the first alarm as on the σ stretch: algorithm 2 also alarms when the disturbance grows without any change of S (a documented limit), so this plant change may be a disturbance change; compare the set-point response before and after, or the {{r, y}} route (structure = \"closed_loop\")"
        )
    })
}

fn check_data(r: &[f64], y: &[f64], u: Option<&[f64]>, opts: &DivergenceOptions) -> Result<()> {
    if r.len() != y.len() || u.is_some_and(|u| u.len() != y.len()) {
        return Err(Error::BadLayout {
            detail: format!(
                "reference r has {} samples, output y has {}{}",
                r.len(),
                y.len(),
                u.map(|u| format!(", controller output u has {}", u.len())).unwrap_or_default()
            ),
            hint: "pass r, y and u on the same time grid",
        });
    }
    for (name, s) in [("r", r), ("y", y), ("u", u.unwrap_or_default())] {
        if let Some(row) = s.iter().position(|v| !v.is_finite()) {
            return Err(Error::NotNumeric { tag: format!("validation signal {name}"), row, value: s[row].to_string() });
        }
    }
    let n = y.len();
    if opts.model_reference.end > n {
        return Err(Error::BadOption {
            option: "divergence.model_reference",
            detail: format!("{:?} is outside the data ({n} samples)", opts.model_reference),
        });
    }
    if opts.sigma_reference.end >= n {
        return Err(Error::BadOption {
            option: "divergence.sigma_reference",
            detail: format!("{:?} leaves no sample for the CUSUM in {n} samples (the CUSUM starts after it)", opts.sigma_reference),
        });
    }
    Ok(())
}

/// 1 − Ŝ: ĜC/(1 + ĜC) with a known controller, the r → y model otherwise.
fn complementary(m: &PolyModel, c: Option<&Tf>) -> Tf {
    match c {
        Some(c) => Tf::complementary_sensitivity(&m.plant(), c),
        None => m.plant(),
    }
}

/// The spectral radius of Ŝ0 = 1 − T̂0 (the poles of T̂0).
///
/// # Errors
/// [`Error::UnstableModel`] if it is ≥ 1 (or the poles cannot be computed).
fn stable_s0(t0: &Tf) -> Result<f64> {
    let rho = t0.spectral_radius().unwrap_or(f64::INFINITY);
    if rho >= 1.0 {
        return Err(Error::UnstableModel { model: "Ŝ0 (closed loop of M̂0)".into(), max_pole_modulus: rho });
    }
    Ok(rho)
}

/// Impulse-response length of G: the decay length, at least its FIR part.
fn fir_len(g: &Tf, rho: f64) -> usize {
    filter_length(rho).max(g.delay() + g.num().len())
}

/// Impulse-response length after which ρ^L < 1e-9.
fn filter_length(rho: f64) -> usize {
    if rho <= 1e-3 {
        return 64;
    }
    ((1e-9f64).ln() / rho.ln()).ceil().clamp(64.0, 20_000.0) as usize
}

/// (G r)(t) from the first `len` impulse-response coefficients of G.
fn fir_at(g: &Tf, len: usize, r: &[f64], t: usize) -> f64 {
    let len = len.min(t + 1);
    let h = g.impulse(len);
    h.iter().enumerate().map(|(k, hk)| hk * r[t - k]).sum()
}

fn algorithm_report(
    algorithm: u8,
    method: &'static str,
    name: &str,
    x: &[Option<f64>],
    opts: &DivergenceOptions,
    start: usize,
) -> AlgorithmReport {
    let stat = Series { name: name.into(), values: x.to_vec() };
    let mut cusum = opts.cusum;
    if opts.target_from_reference == Some(true) {
        // The statistic's own mean over the σ stretch: an adaptive M̂1
        // biases η (less so μ) below 0 even without a change.
        let r: Vec<f64> = x.get(opts.sigma_reference.clone()).unwrap_or_default().iter().flatten().copied().collect();
        if !r.is_empty() {
            cusum.target = r.iter().sum::<f64>() / r.len() as f64;
        }
    }
    let opts = &DivergenceOptions { cusum, ..opts.clone() };
    match LowerCusum::run(x, opts.sigma_reference.clone(), start, &opts.cusum) {
        Err(e) => AlgorithmReport {
            algorithm,
            method,
            limit: None,
            k: None,
            sigma: None,
            target: opts.cusum.target,
            alarms: Vec::new(),
            first_alarm_sample: None,
            first_alarm_confirmed_sample: None,
            first_crossing_sample: None,
            samples_above_limit: 0,
            verdict: AlgorithmVerdict::NotComputable,
            reason: Some(format!(
                "algorithm {algorithm} not computable: {}",
                match e {
                    Error::BadOption { detail, .. } => detail,
                    e => e.to_string(),
                }
            )),
            series: vec![stat],
        },
        Ok(cusum) => {
            let above = cusum.above_limit();
            let alarms = alarm_intervals(above.iter().copied(), opts.persistence());
            let limit: Vec<Option<f64>> = cusum.s_l.iter().map(|s| s.map(|_| cusum.h)).collect();
            AlgorithmReport {
                algorithm,
                method,
                limit: Some(cusum.h),
                k: Some(cusum.k),
                sigma: Some(cusum.sigma),
                target: cusum.target,
                first_alarm_sample: alarms.first().map(|a| a.start_sample),
                first_alarm_confirmed_sample: alarms.first().map(|a| a.start_sample + opts.alarm_min_run - 1),
                first_crossing_sample: above.iter().position(|&a| a),
                samples_above_limit: above.iter().filter(|&&a| a).count(),
                verdict: if alarms.is_empty() { AlgorithmVerdict::NoAlarm } else { AlgorithmVerdict::Alarm },
                alarms,
                reason: None,
                series: vec![stat, Series { name: "cusum".into(), values: cusum.s_l }, Series { name: "limit".into(), values: limit }],
            }
        }
    }
}

fn verdict(a: &[AlgorithmReport]) -> (Verdict, Option<String>) {
    let reasons: Vec<String> = a.iter().filter_map(|a| a.reason.clone()).collect();
    if !reasons.is_empty() {
        return (Verdict::NotComputable, Some(reasons.join("; ")));
    }
    let alarm = |k: usize| a[k].verdict == AlgorithmVerdict::Alarm;
    let v = match (alarm(0), alarm(1)) {
        (false, false) => Verdict::NoChange,
        (true, true) => Verdict::PlantChange,
        (true, false) => Verdict::DisturbanceChange,
        (false, true) => Verdict::Algorithm2Only,
    };
    (v, None)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn report(verdicts: [AlgorithmVerdict; 2]) -> Vec<AlgorithmReport> {
        verdicts
            .iter()
            .enumerate()
            .map(|(i, &v)| AlgorithmReport {
                algorithm: i as u8 + 1,
                method: "m",
                limit: Some(1.0),
                k: Some(0.1),
                sigma: Some(0.2),
                target: 0.0,
                alarms: Vec::new(),
                first_alarm_sample: None,
                first_alarm_confirmed_sample: None,
                first_crossing_sample: None,
                samples_above_limit: 0,
                verdict: v,
                reason: (v == AlgorithmVerdict::NotComputable).then(|| "σ = 0".to_string()),
                series: Vec::new(),
            })
            .collect()
    }

    #[test]
    fn verdict_table() {
        use AlgorithmVerdict::*;
        assert_eq!(verdict(&report([NoAlarm, NoAlarm])).0, Verdict::NoChange);
        assert_eq!(verdict(&report([Alarm, Alarm])).0, Verdict::PlantChange);
        assert_eq!(verdict(&report([Alarm, NoAlarm])).0, Verdict::DisturbanceChange);
        assert_eq!(verdict(&report([NoAlarm, Alarm])).0, Verdict::Algorithm2Only);
        let (v, why) = verdict(&report([NotComputable, Alarm]));
        assert_eq!(v, Verdict::NotComputable);
        assert!(why.unwrap().contains("σ = 0"));
    }

    #[test]
    fn options_are_validated() {
        let mut o = DivergenceOptions::default();
        assert!(o.validate().is_ok());
        o.sigma_reference = 500..900;
        assert!(matches!(o.validate(), Err(Error::BadOption { option: "divergence.sigma_reference", .. })));
        let o = DivergenceOptions { lambda: 0.0, ..Default::default() };
        assert!(matches!(o.validate(), Err(Error::BadOption { option: "divergence.lambda", .. })));
        let o = DivergenceOptions { alarm_min_run: 0, ..Default::default() };
        assert!(o.validate().is_err());
        let o = DivergenceOptions { orders: Some(Orders { na: 2, nb: 0, nc: 0, nd: 0, nf: 0, nk: 1 }), ..Default::default() };
        assert!(matches!(o.validate(), Err(Error::BadOption { option: "divergence.orders", .. })));
    }

    #[test]
    fn bad_data_is_refused() {
        let o = DivergenceOptions::default();
        let c = Tf::gain(0.5);
        let short = vec![0.0; 1500];
        let e = run(&short, &short, Some(&c), None, &o).unwrap_err();
        assert!(matches!(e, Error::BadOption { option: "divergence.sigma_reference", .. }), "{e}");
        let mut y = vec![0.0; 2000];
        y[7] = f64::NAN;
        let e = run(&vec![0.0; 2000], &y, Some(&c), None, &o).unwrap_err();
        assert!(matches!(&e, Error::NotNumeric { row: 7, .. }), "{e}");
        assert!(matches!(run(&vec![0.0; 2000], &vec![0.0; 1999], Some(&c), None, &o), Err(Error::BadLayout { .. })));
        let o = DivergenceOptions { structure: Some(Structure::KnownController), ..Default::default() };
        assert!(matches!(
            run(&vec![0.0; 2000], &vec![0.0; 2000], None, None, &o),
            Err(Error::BadOption { option: "divergence.structure", .. })
        ));
    }

    /// y = q⁻¹ g/(1 − 0.5q⁻¹) u + 0.3 w, u = 0.5 (r − y), g = 0.5 before
    /// `change` and `g_after` from it; r and w uniform-ish from an LCG.
    fn small_loop(n: usize, change: usize, g_after: f64, seed: u64) -> (Vec<f64>, Vec<f64>) {
        let (mut y, mut u, mut r) = (vec![0.0; n], vec![0.0; n], vec![0.0; n]);
        let mut s = seed;
        let mut rand = || {
            s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        };
        let mut yp = 0.0;
        for t in 0..n {
            r[t] = if rand() > 0.0 { 1.0 } else { -1.0 };
            let g = if t >= change { g_after } else { 0.5 };
            if t > 0 {
                yp = 0.5 * yp + g * u[t - 1];
            }
            y[t] = yp + 0.3 * rand();
            u[t] = 0.5 * (r[t] - y[t]);
        }
        (r, y)
    }

    fn small_opts() -> DivergenceOptions {
        DivergenceOptions {
            orders: Some(Orders::bj(10, 0, 2, 0, 1)),
            model_reference: 0..500,
            sigma_reference: 500..1000,
            ..Default::default()
        }
    }

    #[test]
    fn unchanged_loop_passes_and_a_large_gain_change_alarms_both() {
        let (r, y) = small_loop(2000, usize::MAX, 0.5, 1);
        let rep = run(&r, &y, None, None, &small_opts()).unwrap();
        assert_eq!(rep.verdict, Verdict::NoChange);
        let (r, y) = small_loop(2500, 1200, 1.5, 1);
        let rep = run(&r, &y, None, None, &small_opts()).unwrap();
        assert_eq!(rep.verdict, Verdict::PlantChange, "{:?}", rep.algorithms.iter().map(|a| &a.alarms).collect::<Vec<_>>());
        for a in &rep.algorithms {
            assert!(a.first_alarm_sample.is_some_and(|s| (1200..1400).contains(&s)), "{:?}", a.alarms);
            assert_eq!(a.first_alarm_confirmed_sample, a.first_alarm_sample.map(|s| s + 399));
            assert!(a.share_above_limit(1500..2500).unwrap() > 0.9);
        }
        // The known-controller route sees the same change.
        let o = DivergenceOptions { orders: Some(Orders::bj(1, 0, 0, 1, 1)), ..small_opts() };
        let rep = run(&r, &y, Some(&Tf::gain(0.5)), None, &o).unwrap();
        assert_eq!(rep.verdict, Verdict::PlantChange);
        assert_eq!(rep.structure, Structure::KnownController);
    }

    #[test]
    fn series_are_null_before_they_are_defined_and_json_has_no_nan() {
        let (r, y) = small_loop(2000, usize::MAX, 0.5, 2);
        let rep = run(&r, &y, None, None, &small_opts()).unwrap();
        let a1 = rep.algorithm(1).unwrap();
        let eta = &a1.series("eta").unwrap().values;
        assert_eq!(eta.len(), 2000);
        assert!(eta[..500].iter().all(Option::is_none) && eta[500..].iter().all(Option::is_some));
        let s_l = &a1.series("cusum").unwrap().values;
        assert!(s_l[..1000].iter().all(Option::is_none) && s_l[1000] == Some(s_l[1000].unwrap()));
        assert_eq!(a1.series("limit").unwrap().values[1500], a1.limit);
        let json = serde_json::to_string(&rep).unwrap();
        assert!(!json.contains("NaN") && !json.contains("inf"));
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["method"], "two_model_divergence");
        assert_eq!(v["verdict"], "no_change");
        assert_eq!(v["algorithms"][1]["algorithm"], 2);
        assert_eq!(v["algorithms"][1]["method"], "mu_lower_cusum");
        assert_eq!(v["algorithms"][1]["series"][0]["name"], "mu");
        assert!(v["algorithms"][0]["series"][0]["values"][0].is_null());
        assert_eq!(v["sigma_reference"]["start_sample"], 500);
        assert_eq!(v["sigma_reference"]["end_sample"], 999);
    }

    #[test]
    fn constant_statistic_is_not_computable() {
        // r ≡ 0: v¹ − v⁰ = (T̂0 − T̂1) r = 0, so μ ≡ 0 and σ_μ = 0.
        let (_, y) = small_loop(1500, usize::MAX, 0.5, 3);
        let r = vec![0.0; 1500];
        let rep = run(&r, &y, None, None, &small_opts()).unwrap();
        assert_eq!(rep.verdict, Verdict::NotComputable);
        let a2 = rep.algorithm(2).unwrap();
        assert_eq!(a2.verdict, AlgorithmVerdict::NotComputable);
        assert!(a2.reason.as_ref().unwrap().contains("algorithm 2 not computable"), "{:?}", a2.reason);
        assert!(a2.limit.is_none());
        assert!(rep.reason.unwrap().contains("standard deviation"));
    }

    #[test]
    fn short_reference_and_unstable_s0_are_refused() {
        let (r, y) = small_loop(1500, usize::MAX, 0.5, 4);
        // 12 parameters, lag 11, burn-in 10: 46 samples needed.
        let o = DivergenceOptions { model_reference: 0..40, sigma_reference: 40..500, burn_in: 10, ..small_opts() };
        let Err(e) = run(&r, &y, None, None, &o) else { panic!("a 40-sample model reference was accepted") };
        assert!(matches!(&e, Error::BadOption { option: "divergence.model_reference", detail } if detail.contains("too few")), "{e}");
        let unstable = Tf::new(vec![1.0], vec![1.0, -1.2], 1).unwrap();
        assert!(matches!(stable_s0(&unstable), Err(Error::UnstableModel { .. })));
        assert!(stable_s0(&Tf::new(vec![1.0], vec![1.0, -0.5], 1).unwrap()).is_ok());
    }

    #[test]
    fn filter_length_covers_the_decay() {
        assert_eq!(filter_length(0.0), 64);
        let l = filter_length(0.9);
        assert!(0.9f64.powi(l as i32) < 1e-9 && 0.9f64.powi(l as i32 - 1) >= 1e-9);
        let g = Tf::new(vec![1.0], vec![1.0, -0.5], 1).unwrap();
        let r: Vec<f64> = (0..300).map(|t| ((t * 37) % 11) as f64 - 5.0).collect();
        let full = g.filter(&r);
        assert!((fir_at(&g, filter_length(0.5), &r, 299) - full[299]).abs() < 1e-8);
    }
}
