//! Quantifying modelling error in the frequency domain (§6.5): the FM index
//! (Eq. 6.40, or Eq. 6.42 when the disturbance model is unknown), the
//! relative model quality index RMQI (Eq. 6.41) against a benchmark period,
//! and the variance-ratio bounds of Theorems 6.2 and 6.3.
//!
//! In the regulatory case the simulation error e = y − Ĝu is
//! e = G_Δ N a with G_Δ = 1/(1 + T̂Δ_m) = 1/(1 + QΔ_a) (Eqs. 6.13, 6.19,
//! 6.38), so |1/G_Δ| = 1 at every frequency when the model is right. Here
//! G_Δ is identified from routine data as an AR model of e
//! ([`crate::model::ident::arx::fit_arx`] with no input; G_Δ = 1/A, monic like
//! the true G_Δ since QΔ_a is strictly causal):
//!
//! - N known (§6.5.2, route 2): e is filtered by N⁻¹ first, so the AR fit
//!   gives G_Δ and FM = ∫ ||1/G_Δ| − 1| (Eq. 6.40);
//! - N unknown: the fit gives G_Δ N, and FM = ∫ ||1/(G_Δ N)| − 1|
//!   (Eq. 6.42, with the inner modulus of Eq. 6.40; the printed equation
//!   drops it), meaningful relative to a benchmark through RMQI.
//!
//! **Normalisation.** The thesis integrates "from −∞ to ∞"; for a sampled
//! G_Δ the integral runs over the Nyquist band in cycles per sample:
//!
//! ```text
//! FM = ∫₀^{½} | |1/G_Δ(e^{j2πf})| − 1 | df   =   (1/2π) ∫₀^π | |1/G_Δ(e^{jω})| − 1 | dω
//! ```
//!
//! (trapezoidal rule on [`FmOptions::grid_points`] equally spaced f). With
//! this reading and T = 1 s the exact G_Δ of §6.5.4 gives 0.026, 0.029,
//! 0.049, 0.067 for the four modelling errors of Table 6.1, against the
//! printed 0.0253, 0.0263, 0.0439, 0.0637 (docs/validation.md).
//!
//! **AR order.** By default chosen by BIC among [`BIC_CANDIDATES`] up to
//! [`FmOptions::max_ar_order`] (64) on the whole record, all candidates
//! fitted on the same equations ([`fit_g_delta`]); the same order is used
//! for the sliding windows. Estimation noise puts a floor
//! under FM of about ½·√(2/π)·√(p/N) for a model without error (p the AR
//! order, N the samples): what "no modelling error" measures.
//!
//! **Variance bounds** (Theorems 6.2/6.3, Eqs. 6.14, 6.17, 6.21): with
//! x = T̂Δ_m = QΔ_a = 1/G_Δ − 1 and h = ‖x‖∞,
//!
//! ```text
//! 1/‖1 + x‖∞²  ≤  Var(e)/Var(d)  ≤  ‖1/(1 + x)‖∞²                 (6.17)
//! 1/(1 + h)²   ≤  Var(e)/Var(d)  ≤  1/(1 − h)²       for h < 1     (6.14, 6.21)
//! ```
//!
//! from the identified G_Δ always (N known or N = 1), and from the models
//! when G, Ĝ and C are known (a simulation), beside the measured ratio when
//! d is known.
//!
//! ```
//! use forensics::diag::validation::fm::fm_index;
//! // A model without error: 1/G_Δ = 1 everywhere, FM = 0.
//! assert_eq!(fm_index(|_| forensics::model::poly::c64::new(1.0, 0.0), 257), 0.0);
//! // |1/G_Δ| = 1 + 0.1 cos ω: FM = ∫₀^½ 0.1 |cos 2πf| df = 0.1/π.
//! let fm = fm_index(|w| forensics::model::poly::c64::new(1.0 + 0.1 * w.cos(), 0.0), 4097);
//! assert!((fm - 0.1 / std::f64::consts::PI).abs() < 1e-6);
//! ```

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::diag::alarm::{AlarmInterval, Persistence, Series, alarm_intervals};
use crate::error::{Error, Result};
use crate::model::freq;
use crate::model::ident::arx::{Arx, ArxOrders, fit_arx};
use crate::model::poly::c64;
use crate::model::tf::Tf;

/// Settings of the FM index.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct FmOptions {
    /// AR order of G_Δ (or G_Δ N); `None` chooses it by BIC. Default: `None`.
    pub ar_order: Option<usize>,
    /// Largest AR order tried by BIC ([`BIC_CANDIDATES`]). Default: 64.
    pub max_ar_order: usize,
    /// Points of the frequency grid on f ∈ [0, ½] (trapezoidal rule).
    /// Default: 1 025.
    pub grid_points: usize,
    /// Sliding-window length for the FM/RMQI series, samples; `None` for the
    /// whole record only. Default: 8 192.
    pub window_len: Option<usize>,
    /// Step between windows, samples. Default: 2 048.
    pub step: usize,
    /// With a benchmark: alarm where RMQI falls below this. Default: 0.5
    /// (FM doubled against the benchmark).
    pub rmqi_limit: f64,
    /// Without a benchmark: alarm where FM exceeds this; `None` = no
    /// alarms, verdict `not_assessed`. Default: `None`.
    pub fm_limit: Option<f64>,
    /// Fewest consecutive alarming windows that make an alarm. Default: 2.
    pub alarm_min_windows: usize,
    /// Alarming runs separated by at most this many quiet windows merge.
    /// Default: 1.
    pub alarm_merge_gap: usize,
}

impl Default for FmOptions {
    fn default() -> Self {
        FmOptions {
            ar_order: None,
            max_ar_order: 64,
            grid_points: 1025,
            window_len: Some(8192),
            step: 2048,
            rmqi_limit: 0.5,
            fm_limit: None,
            alarm_min_windows: 2,
            alarm_merge_gap: 1,
        }
    }
}

impl FmOptions {
    /// These options with a fixed AR order (`None`: BIC).
    pub fn with_ar_order(mut self, order: Option<usize>) -> Self {
        self.ar_order = order;
        self
    }

    /// These options with another BIC ceiling.
    pub fn with_max_ar_order(mut self, max_order: usize) -> Self {
        self.max_ar_order = max_order;
        self
    }

    /// These options with other sliding windows (`None`: whole record only).
    pub fn with_window(mut self, window_len: Option<usize>, step: usize) -> Self {
        self.window_len = window_len;
        self.step = step;
        self
    }

    /// Check the options.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the field.
    pub fn validate(&self) -> Result<()> {
        let bad = |option: &'static str, detail: String| Err(Error::BadOption { option, detail });
        if self.ar_order == Some(0) || self.max_ar_order == 0 {
            return bad("fm.ar_order", "the AR order of G_Δ must be at least 1".into());
        }
        if self.grid_points < 3 {
            return bad("fm.grid_points", format!("{} < 3", self.grid_points));
        }
        if let Some(w) = self.window_len
            && w < 16 * self.ar_order.unwrap_or(self.max_ar_order).max(1)
        {
            return bad(
                "fm.window_len",
                format!(
                    "a window of {w} samples is too short for AR order {} (need 16 per parameter)",
                    self.ar_order.unwrap_or(self.max_ar_order)
                ),
            );
        }
        if self.step == 0 {
            return bad("fm.step", "the window step must be at least 1 sample".into());
        }
        if !(self.rmqi_limit.is_finite() && self.rmqi_limit > 0.0) {
            return bad("fm.rmqi_limit", format!("{} must be positive", self.rmqi_limit));
        }
        if let Some(l) = self.fm_limit
            && !(l.is_finite() && l > 0.0)
        {
            return bad("fm.fm_limit", format!("{l} must be positive"));
        }
        if self.alarm_min_windows == 0 {
            return bad("fm.alarm_min_windows", "an alarm needs at least 1 window".into());
        }
        Ok(())
    }
}

/// What the FM of one period is computed from.
#[derive(Clone, Copy)]
pub struct FmInputs<'a> {
    /// Plant input u (deviations from a steady state at the first sample).
    pub u: &'a [f64],
    /// Measured output y (same grid).
    pub y: &'a [f64],
    /// Nominal model Ĝ, for e = y − Ĝu (simulation, from rest).
    pub g_hat: &'a Tf,
    /// Disturbance model N when known (Eq. 6.40 after filtering e by N⁻¹);
    /// `None`: unknown (Eq. 6.42). N = 1 is `Some(&Tf::gain(1.0))`.
    pub noise_model: Option<&'a Tf>,
    /// FM of a benchmark period (Eq. 6.41), e.g. `run(...)?.fm` on it.
    pub benchmark_fm: Option<f64>,
    /// The disturbance d = N a when known (simulation): gives the measured
    /// Var(e)/Var(d).
    pub disturbance: Option<&'a [f64]>,
    /// The true 1/G_Δ(ω) = 1 + QΔ_a at ω rad/sample when G, Ĝ and C are
    /// known ([`inv_g_delta_from_models`]): bounds from the models and the
    /// exact FM.
    pub true_inv_g_delta: Option<&'a dyn Fn(f64) -> c64>,
}

/// Bounds on Var(e)/Var(d) from x = QΔ_a (Theorems 6.2/6.3).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct VarianceBounds {
    /// h = ‖QΔ_a‖∞ = ‖T̂Δ_m‖∞.
    pub hinf_q_delta_a: f64,
    /// Where it peaks, cycles/sample.
    pub peak_frequency: f64,
    /// 1/(1 + h)² (Eq. 6.14/6.21).
    pub lower_6_14: f64,
    /// 1/(1 − h)² for h < 1 (Eq. 6.14/6.21), `null` otherwise.
    pub upper_6_14: Option<f64>,
    /// 1/‖1 + x‖∞² (Eq. 6.17).
    pub lower_6_17: f64,
    /// ‖1/(1 + x)‖∞² (Eq. 6.17).
    pub upper_6_17: f64,
}

impl VarianceBounds {
    /// The bounds of a given 1/G_Δ = 1 + x (ω in rad/sample), peaks on the
    /// grid of `grid_points` frequencies refined by golden section
    /// ([`freq::peak`]).
    pub fn from_inv_g_delta(inv: impl Fn(f64) -> c64, grid_points: usize) -> VarianceBounds {
        let grid = freq::union_grid(grid_points.max(2));
        let x = freq::peak(|w| inv(w) - c64::new(1.0, 0.0), &grid);
        let one_plus = freq::peak(&inv, &grid);
        let g_delta = freq::peak(|w| c64::new(1.0, 0.0) / inv(w), &grid);
        let h = x.value;
        VarianceBounds {
            hinf_q_delta_a: h,
            peak_frequency: x.omega / (2.0 * PI),
            lower_6_14: 1.0 / (1.0 + h).powi(2),
            upper_6_14: (h < 1.0).then(|| 1.0 / (1.0 - h).powi(2)),
            lower_6_17: 1.0 / one_plus.value.powi(2),
            upper_6_17: g_delta.value.powi(2),
        }
    }

    /// Whether a ratio lies within the Eq. 6.17 bounds (and the Eq. 6.14
    /// ones where they exist).
    pub fn contains(&self, ratio: f64) -> bool {
        let in17 = self.lower_6_17 <= ratio && ratio <= self.upper_6_17;
        let in14 = self.lower_6_14 <= ratio && self.upper_6_14.is_none_or(|u| ratio <= u);
        in17 && in14
    }
}

/// Measured variances and the bounds beside them.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct VarianceCheck {
    /// Var(e) over the record (`null` when it exceeds the range of f64).
    pub var_e: Option<f64>,
    /// Var(d) when d is known.
    pub var_d: Option<f64>,
    /// Var(e)/Var(d) when d is known.
    pub measured_ratio: Option<f64>,
    /// From the identified G_Δ (N known); `null` when N is unknown.
    pub from_identified: Option<VarianceBounds>,
    /// From the models (when the true 1/G_Δ is given).
    pub from_models: Option<VarianceBounds>,
}

/// Overall outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum FmVerdict {
    /// RMQI below its limit (or FM above its limit).
    ModellingError,
    /// Within the limit.
    Adequate,
    /// No limit to judge against (no benchmark and no FM limit).
    NotAssessed,
}

/// One window of the FM series.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FmWindow {
    /// First sample.
    pub start_sample: usize,
    /// Last sample (inclusive).
    pub end_sample: usize,
    /// FM of the window (`null` if the AR fit failed).
    pub fm: Option<f64>,
    /// FM_benchmark/FM (Eq. 6.41), with a benchmark.
    pub rmqi: Option<f64>,
}

/// The FM report (JSON contract: `method`, `fm`, `rmqi`, `limit`, `alarms`,
/// `verdict`, `series`, `inv_g_delta`, `frequencies`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FmReport {
    /// `fm`.
    pub method: &'static str,
    /// `Eq. 6.40` (N known) or `Eq. 6.42` (N unknown).
    pub equation: &'static str,
    /// FM of the whole record.
    pub fm: f64,
    /// FM_benchmark/FM (Eq. 6.41), with a benchmark.
    pub rmqi: Option<f64>,
    /// The benchmark FM used.
    pub benchmark_fm: Option<f64>,
    /// The limit alarms are judged against (on RMQI with a benchmark, on FM
    /// otherwise), `null` without one.
    pub limit: Option<f64>,
    /// `rmqi`, `fm` or `null`: what `limit` applies to.
    pub limit_on: Option<&'static str>,
    /// Alarm intervals in samples: from the last sample of the first
    /// alarming window of a run to the last sample of its last window.
    pub alarms: Vec<AlarmInterval>,
    /// `modelling_error` when any window alarms or the whole record's index
    /// is beyond the limit, `adequate` otherwise, `not_assessed` without a
    /// limit.
    pub verdict: FmVerdict,
    /// `fm` (and `rmqi`) per sample: the value of the latest window ending
    /// at or before the sample.
    pub series: Vec<Series>,
    /// The sliding windows.
    pub windows: Vec<FmWindow>,
    /// |1/G_Δ| (|1/(G_Δ N)| for N unknown) of the whole record at
    /// `frequencies`.
    pub inv_g_delta: Vec<f64>,
    /// |T̂Δ_m(f)| = |1/G_Δ(f) − 1| on `frequencies` (Eq. 6.38; with N known
    /// or N = 1): above 1 somewhere, the robust-stability condition of
    /// Theorem 6.1 no longer holds.
    pub t_delta_m: Vec<f64>,
    /// Frequencies of `inv_g_delta`, cycles/sample, 0 … ½.
    pub frequencies: Vec<f64>,
    /// How FM is normalised.
    pub normalisation: &'static str,
    /// AR order of the G_Δ fit.
    pub ar_order: usize,
    /// `bic` or `fixed`.
    pub ar_order_selection: &'static str,
    /// Innovation variance of the fit, σ̂² (≈ Var(a) for N known).
    pub sigma2: f64,
    /// FM of the true G_Δ, when given.
    pub fm_from_models: Option<f64>,
    /// Theorems 6.2/6.3 beside the measured variance ratio.
    pub variance: VarianceCheck,
}

/// The normalisation of FM, as reported.
pub const NORMALISATION: &str = "integral over f in [0, 1/2] cycles/sample (= (1/2π)∫₀^π dω), trapezoidal";

/// FM = ∫₀^{½} ||1/G_Δ(e^{j2πf})| − 1| df (Eq. 6.40, module docs) for 1/G_Δ
/// given at ω rad/sample, on `grid_points` equally spaced f.
///
/// # Panics
/// If `grid_points < 2`.
#[track_caller]
pub fn fm_index(inv_g_delta: impl Fn(f64) -> c64, grid_points: usize) -> f64 {
    let grid = freq::linear_grid(grid_points);
    let dev: Vec<f64> = grid.iter().map(|&w| (inv_g_delta(w).norm() - 1.0).abs()).collect();
    freq::trapezoid(&grid, &dev) / (2.0 * PI)
}

/// 1/G_Δ = 1 + QΔ_a = 1 + Q(G − Ĝ), Q = C/(1 + ĜC), from discrete models,
/// at ω rad/sample (Eqs. 6.18–6.19). Through Q (a [`Tf`] of its own) so that
/// an integrating C stays finite at ω = 0.
pub fn inv_g_delta_from_models(g: &Tf, g_hat: &Tf, c: &Tf) -> impl Fn(f64) -> c64 + use<> {
    let q = Tf::imc_controller(g_hat, c);
    let delta_a = g.minus(g_hat);
    move |w| c64::new(1.0, 0.0) + q.freq_response(w) * delta_a.freq_response(w)
}

/// e = y − Ĝu, Ĝ simulated from rest (the simulation error of Fig. 6.2).
///
/// # Errors
/// [`Error::BadLayout`] for unequal lengths, [`Error::NotNumeric`] for a
/// non-finite sample.
pub fn output_error(g_hat: &Tf, u: &[f64], y: &[f64]) -> Result<Vec<f64>> {
    if u.len() != y.len() {
        return Err(Error::BadLayout {
            detail: format!("u has {} samples, y {}", u.len(), y.len()),
            hint: "pass u and y of one loop on one time grid",
        });
    }
    for (name, s) in [("u", u), ("y", y)] {
        if let Some(row) = s.iter().position(|v| !v.is_finite()) {
            return Err(Error::NotNumeric { tag: name.to_string(), row, value: s[row].to_string() });
        }
    }
    Ok(y.iter().zip(g_hat.filter(u)).map(|(a, b)| a - b).collect())
}

/// AR orders BIC tries, up to [`FmOptions::max_ar_order`] (about √2 apart:
/// fits cost in proportion to the order, so a dense grid of high orders is
/// expensive and BIC is flat near its minimum there).
pub const BIC_CANDIDATES: [usize; 14] = [1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128];

/// The AR fit of G_Δ (or G_Δ N): the given order, or the BIC choice among
/// [`BIC_CANDIDATES`] up to `max_order` (and `max_order` itself), every
/// candidate fitted on the same equations (t = max_order … N−1). All
/// candidates are fitted: BIC is not unimodal in the order when the loop has
/// a dead time (it stays flat until the order passes the delay, then drops).
///
/// # Errors
/// As [`fit_arx`]; [`Error::BadOption`] when no order can be fitted.
pub fn fit_g_delta(e: &[f64], order: Option<usize>, max_order: usize) -> Result<Arx> {
    if let Some(p) = order {
        return fit_arx(e, &[], &ArxOrders::ar(p));
    }
    let max_order = max_order.min(e.len()).max(1);
    let mut candidates: Vec<usize> = BIC_CANDIDATES.iter().copied().filter(|&p| p < max_order).collect();
    candidates.push(max_order);
    let top = max_order;
    let mut best: Option<Arx> = None;
    let mut first_err = None;
    for p in candidates {
        // e[top − p ..] makes the first complete regressor t = top for every p.
        match fit_arx(&e[top - p..], &[], &ArxOrders::ar(p)) {
            Ok(m) => {
                if best.as_ref().is_none_or(|b| m.bic() < b.bic()) {
                    best = Some(m);
                }
            }
            Err(err) => {
                first_err.get_or_insert(err);
                break;
            }
        }
    }
    match (best, first_err) {
        (Some(b), _) => Ok(b),
        (None, Some(e)) => Err(e),
        (None, None) => Err(Error::BadOption { option: "fm.max_ar_order", detail: "no AR order to try".into() }),
    }
}

fn variance(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / n
}

/// FM, RMQI and the variance bounds of one record (module docs).
///
/// # Errors
/// [`Error::BadOption`] for invalid options or a non-invertible N (a delay,
/// or b₀ = 0), a benchmark FM that is not positive, or a record too short
/// for the AR fit; [`Error::BadLayout`], [`Error::NotNumeric`] as
/// [`output_error`]; [`Error::Singular`] when e is not rich enough for the
/// AR order.
pub fn run(inputs: &FmInputs<'_>, opts: &FmOptions) -> Result<FmReport> {
    opts.validate()?;
    if let Some(b) = inputs.benchmark_fm
        && !(b.is_finite() && b > 0.0)
    {
        return Err(Error::BadOption {
            option: "benchmark_fm",
            detail: format!("{b} must be positive (RMQI = FM_benchmark/FM, Eq. 6.41)"),
        });
    }
    let e_raw = output_error(inputs.g_hat, inputs.u, inputs.y)?;
    // G_Δ (a monic AR model) does not depend on e's scale: work at unit
    // scale (an exact power of two) so that 1e300-sized signals neither
    // overflow the fit nor the variances.
    if let Some(k) = e_raw.iter().position(|v| !v.is_finite()) {
        return Err(Error::NotNumeric {
            tag: "output error e = y − Ĝu".into(),
            row: k,
            value: format!("{} (the simulation output overflows; rescale u and y)", e_raw[k]),
        });
    }
    let scale = crate::dsp::unit_scale(&e_raw);
    let e: Vec<f64> = e_raw.iter().map(|v| v * scale).collect();
    let n = e.len();
    if let Some(d) = inputs.disturbance
        && d.len() != n
    {
        return Err(Error::BadLayout { detail: format!("d has {} samples, e {n}", d.len()), hint: "pass d on the grid of u and y" });
    }
    let filtered = match inputs.noise_model {
        Some(nm) => nm
            .inverse()
            .map_err(|err| Error::BadOption {
                option: "noise_model",
                detail: format!("N must be causally invertible to filter e by N⁻¹ (§6.5.2): {err}"),
            })?
            .filter(&e),
        None => e.clone(),
    };
    let ar = fit_g_delta(&filtered, opts.ar_order, opts.max_ar_order.min(n / 16).max(1))?;
    let order = ar.a.len() - 1;
    let h = ar.noise_tf();
    let inv = |w: f64| c64::new(1.0, 0.0) / h.freq_response(w);
    let fm = fm_index(inv, opts.grid_points);
    if !fm.is_finite() {
        return Err(Error::Singular {
            what: format!("the AR({order}) model of G_Δ (its frequency response is not finite: e is too poor for the order)"),
            condition: ar.condition,
        });
    }
    let rmqi = inputs.benchmark_fm.map(|b| b / fm.max(f64::MIN_POSITIVE));
    let grid = freq::linear_grid(opts.grid_points);
    let inv_curve: Vec<f64> = grid.iter().map(|&w| inv(w).norm()).collect();
    // Eq. 6.38: 1/G_Δ = 1 + T̂Δ_m, so the identified G_Δ also shows the
    // robust-stability product |T̂Δ_m| that Theorem 6.1 keeps below 1.
    let t_delta_m: Vec<f64> = grid.iter().map(|&w| (inv(w) - c64::new(1.0, 0.0)).norm()).collect();
    let frequencies: Vec<f64> = grid.iter().map(|w| w / (2.0 * PI)).collect();

    // Windows, with the record's AR order.
    let mut windows = Vec::new();
    if let Some(wl) = opts.window_len {
        let mut start = 0;
        while start + wl <= n {
            let w_fm = fit_arx(&filtered[start..start + wl], &[], &ArxOrders::ar(order))
                .ok()
                .map(|m| {
                    let hw = m.noise_tf();
                    fm_index(|w| c64::new(1.0, 0.0) / hw.freq_response(w), opts.grid_points)
                })
                .filter(|f| f.is_finite());
            let w_rmqi = inputs.benchmark_fm.and_then(|b| w_fm.map(|f| b / f.max(f64::MIN_POSITIVE)));
            windows.push(FmWindow { start_sample: start, end_sample: start + wl - 1, fm: w_fm, rmqi: w_rmqi });
            start += opts.step;
        }
    }
    let (limit, limit_on) = match (inputs.benchmark_fm, opts.fm_limit) {
        (Some(_), _) => (Some(opts.rmqi_limit), Some("rmqi")),
        (None, Some(l)) => (Some(l), Some("fm")),
        (None, None) => (None, None),
    };
    let alarming = |fm: Option<f64>, rmqi: Option<f64>| match limit_on {
        Some("rmqi") => rmqi.is_some_and(|r| r < opts.rmqi_limit),
        Some(_) => fm.is_some_and(|f| f > opts.fm_limit.unwrap_or(f64::INFINITY)),
        None => false,
    };
    let runs = alarm_intervals(
        windows.iter().map(|w| alarming(w.fm, w.rmqi)),
        Persistence { min_run: opts.alarm_min_windows, merge_gap: opts.alarm_merge_gap },
    );
    let alarms: Vec<AlarmInterval> = runs
        .iter()
        .map(|r| AlarmInterval { start_sample: windows[r.start_sample].end_sample, end_sample: windows[r.end_sample].end_sample })
        .collect();
    let verdict = match limit_on {
        None => FmVerdict::NotAssessed,
        Some(_) if !alarms.is_empty() || alarming(Some(fm), rmqi) => FmVerdict::ModellingError,
        Some(_) => FmVerdict::Adequate,
    };
    let per_sample = |get: &dyn Fn(&FmWindow) -> Option<f64>| {
        let mut v = vec![None; n];
        for (i, w) in windows.iter().enumerate() {
            let until = windows.get(i + 1).map_or(n, |next| next.end_sample);
            for x in v.iter_mut().take(until).skip(w.end_sample) {
                *x = get(w);
            }
        }
        v
    };
    let mut series = vec![Series { name: "fm".into(), values: per_sample(&|w| w.fm) }];
    if inputs.benchmark_fm.is_some() {
        series.push(Series { name: "rmqi".into(), values: per_sample(&|w| w.rmqi) });
    }

    // Ratios at e's unit scale; the variances themselves only where f64
    // holds them (`null` for a 1e300-sized signal).
    let finite = |v: f64| v.is_finite().then_some(v);
    let var_e_unit = variance(&e);
    let d_unit: Option<Vec<f64>> = inputs.disturbance.map(|d| d.iter().map(|v| v * scale).collect());
    let var_d_unit = d_unit.as_deref().map(variance);
    let variance_check = VarianceCheck {
        var_e: finite(var_e_unit / (scale * scale)),
        var_d: var_d_unit.and_then(|v| finite(v / (scale * scale))),
        measured_ratio: var_d_unit.and_then(|vd| finite(var_e_unit / vd)),
        from_identified: inputs.noise_model.map(|_| VarianceBounds::from_inv_g_delta(inv, opts.grid_points)),
        from_models: inputs.true_inv_g_delta.map(|f| VarianceBounds::from_inv_g_delta(f, opts.grid_points)),
    };
    Ok(FmReport {
        method: "fm",
        equation: if inputs.noise_model.is_some() { "Eq. 6.40" } else { "Eq. 6.42" },
        fm,
        rmqi,
        benchmark_fm: inputs.benchmark_fm,
        limit,
        limit_on,
        alarms,
        verdict,
        series,
        windows,
        inv_g_delta: inv_curve,
        t_delta_m,
        frequencies,
        normalisation: NORMALISATION,
        ar_order: order,
        ar_order_selection: if opts.ar_order.is_some() { "fixed" } else { "bic" },
        sigma2: ar.sigma2,
        fm_from_models: inputs.true_inv_g_delta.map(|f| fm_index(f, opts.grid_points)),
        variance: variance_check,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::noise;

    /// Regulatory loop y = G u + a, u = −C y (G strictly causal).
    fn regulatory(g: &Tf, c: &Tf, a: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let g1 = Tf::new(g.num().to_vec(), g.den().to_vec(), g.delay() - 1).unwrap();
        let (mut gs, mut cs) = (g1.filter_state(), c.filter_state());
        let (mut u, mut y) = (vec![0.0; a.len()], vec![0.0; a.len()]);
        let mut prev = 0.0;
        for k in 0..a.len() {
            y[k] = gs.step(prev) + a[k];
            u[k] = cs.step(-y[k]);
            prev = u[k];
        }
        (u, y)
    }

    fn plant() -> (Tf, Tf) {
        (Tf::new(vec![0.3], vec![1.0, -0.7], 2).unwrap(), Tf::new(vec![0.8, -0.56], vec![1.0, -1.0], 0).unwrap())
    }

    #[test]
    fn fm_of_known_curves() {
        assert_eq!(fm_index(|_| c64::new(1.0, 0.0), 65), 0.0);
        // |1/G_Δ| = 2 everywhere: FM = ½.
        assert!((fm_index(|_| c64::new(0.0, 2.0), 65) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn no_model_error_is_near_zero_and_a_gain_error_is_not() {
        let (g, c) = plant();
        let a = noise(8_000, 11);
        let (u, y) = regulatory(&g, &c, &a);
        let one = Tf::gain(1.0);
        let inputs = FmInputs {
            u: &u,
            y: &y,
            g_hat: &g,
            noise_model: Some(&one),
            benchmark_fm: None,
            disturbance: Some(&a),
            true_inv_g_delta: None,
        };
        let opts = FmOptions { window_len: Some(4096), step: 2048, ..FmOptions::default() };
        let rep = run(&inputs, &opts).unwrap();
        assert!(rep.fm < 0.01, "FM {}", rep.fm);
        assert_eq!(rep.windows.len(), 2);
        assert!((rep.variance.measured_ratio.unwrap() - 1.0).abs() < 1e-9);
        assert_eq!(rep.verdict, FmVerdict::NotAssessed);
        // Gain ×1.5 in the plant.
        let g2 = g.scaled(1.5);
        let (u2, y2) = regulatory(&g2, &c, &a);
        let truth = inv_g_delta_from_models(&g2, &g, &c);
        let inputs2 = FmInputs { u: &u2, y: &y2, benchmark_fm: Some(rep.fm), true_inv_g_delta: Some(&truth), ..inputs };
        let rep2 = run(&inputs2, &opts).unwrap();
        let exact = rep2.fm_from_models.unwrap();
        assert!((rep2.fm - exact).abs() < 0.2 * exact, "identified {} vs exact {exact}", rep2.fm);
        assert!(rep2.rmqi.unwrap() < 0.5 && rep2.verdict == FmVerdict::ModellingError);
        let ratio = rep2.variance.measured_ratio.unwrap();
        assert!(rep2.variance.from_models.unwrap().contains(ratio), "{ratio} {:?}", rep2.variance.from_models);
        assert!(rep2.variance.from_identified.unwrap().contains(ratio), "{ratio} {:?}", rep2.variance.from_identified);
        assert!(!rep2.alarms.is_empty());
        let json = serde_json::to_value(&rep2).unwrap();
        for key in ["method", "fm", "rmqi", "limit", "alarms", "verdict", "series", "inv_g_delta", "frequencies"] {
            assert!(!json[key].is_null(), "{key}");
        }
        assert_eq!(json["method"], "fm");
        assert_eq!(json["verdict"], "modelling_error");
    }

    #[test]
    fn bic_search_on_a_short_record_does_not_panic() {
        let e = noise(10, 5);
        let _ = fit_g_delta(&e, None, 64);
        assert!(fit_g_delta(&[], None, 8).is_err());
    }

    #[test]
    fn bad_inputs_are_refused() {
        let (g, _) = plant();
        let x = vec![0.0; 100];
        let delayed = Tf::delay_only(1);
        let inputs = FmInputs {
            u: &x,
            y: &x,
            g_hat: &g,
            noise_model: Some(&delayed),
            benchmark_fm: None,
            disturbance: None,
            true_inv_g_delta: None,
        };
        assert!(matches!(
            run(&inputs, &FmOptions { window_len: None, ..Default::default() }),
            Err(Error::BadOption { option: "noise_model", .. })
        ));
        let inputs = FmInputs { noise_model: None, benchmark_fm: Some(0.0), ..inputs };
        assert!(matches!(run(&inputs, &FmOptions::default()), Err(Error::BadOption { option: "benchmark_fm", .. })));
    }
}
