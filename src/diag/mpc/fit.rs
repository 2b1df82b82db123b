//! Model quality of one CV (§7.2–7.3): the simulation output ŷ = G u
//! (Eq. 7.2, MISO: every MV and FF into the CV), the k-step-ahead
//! predictions of Eq. 7.6, the model fit of Eq. 7.7 for the simulation and
//! for k = 1 … p, and the model index of Eq. 7.8.
//!
//! With the model y = G u + N e (Eq. 7.1) and v = y − G u,
//!
//! ```text
//! ŷ(t+k|t) = W_k G u(t+k) + (1 − W_k) y(t+k)        (Eq. 7.6, W_k = N̄_k N⁻¹)
//!          = G u(t+k) + (1 − W_k) v(t+k)
//! ```
//!
//! and 1 − W_k = (C − N̄_k D)/C for N = C/D, whose first k coefficients vanish
//! (N̄_k holds the first k impulse-response terms of N): the predictor uses v
//! up to time t only, and the future inputs, as an MPC's prediction does with
//! its planned moves. The thesis writes the inputs as u(t); the alignment is
//! Ljung's (1999, §3.2). Without a noise model the rule is the constant
//! output disturbance of DMC-type MPCs, N = 1/(1 − q⁻¹): then 1 − W_k = q^{-k}
//! and ŷ(t+k|t) = G u(t+k) + y(t) − G u(t), the "bias update".
//!
//! Initial conditions (a choice, `docs/audit.md`): the inputs enter as
//! deviations from their first value of the span simulated (the model starts
//! at steady state there), and v as a deviation from its mean over the
//! samples scored, so the simulation gets one free offset, as an MPC's bias
//! does. The fits are scored from `warmup` samples on, all k over the same
//! samples.

use serde::Serialize;

use super::report::{ModelQuality, ModelVerdict};
use crate::error::{Error, Result};
use crate::model::tf::{Tf, polymul};

/// Thresholds of the §7.3.4 reading of the fits. Defaults in the field docs.
#[derive(Debug, Clone, PartialEq, Serialize, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct VerdictOptions {
    /// A simulation fit below this is "low", %. Default 30 (the KHU initial
    /// model averaged 34 %, Table 7.6, and was judged usable).
    pub low_simulation_fit_pct: f64,
    /// The k-step fits are "good" when their mean is at least this, %. Default 50.
    pub good_prediction_fit_pct: f64,
    /// …and they "drop quickly" when fit(1) − fit(p) exceeds this, points.
    /// Default 25 (CV7 of the KHU: ≈ 90 % at k = 1, 40 % at k = 15).
    pub fast_drop_points: f64,
}

impl Default for VerdictOptions {
    fn default() -> Self {
        VerdictOptions { low_simulation_fit_pct: 30.0, good_prediction_fit_pct: 50.0, fast_drop_points: 25.0 }
    }
}

/// One CV's model: a transfer function per input (MVs then FFs, `None` where
/// the plant has no model) and the noise model N(q), all at the log period.
#[derive(Debug, Clone, PartialEq)]
pub struct CvModel {
    /// G_j per input.
    pub inputs: Vec<Option<Tf>>,
    /// N(q); `None` = the default 1/(1 − q⁻¹).
    pub noise: Option<Tf>,
}

/// The default noise model, N = 1/(1 − q⁻¹) (module docs).
pub fn integrated_noise() -> Tf {
    Tf::new(vec![1.0], vec![1.0, -1.0], 0).expect("finite coefficients")
}

/// The filter 1 − W_k = (C − N̄_k D)/C of Eq. 7.6 for N = C/D: a pure delay
/// of at least k samples times the rest.
///
/// # Errors
/// [`Error::BadOption`] when N has a delay or N(∞) = 0 (N⁻¹ not causal).
pub fn predictor_filter(noise: &Tf, k: usize) -> Result<Tf> {
    if noise.delay() > 0 || noise.num()[0] == 0.0 {
        return Err(Error::BadOption { option: "noise_model", detail: "N(q) has a delay; Eq. 7.6 needs a causal N⁻¹".into() });
    }
    let (c, d) = (noise.num(), noise.den());
    let h = noise.impulse(k);
    let nd = polymul(&h, d);
    let len = c.len().max(nd.len());
    let mut num: Vec<f64> = (0..len).map(|i| c.get(i).copied().unwrap_or(0.0) - nd.get(i).copied().unwrap_or(0.0)).collect();
    // The first k coefficients are zero by construction (N̄_k D ≡ C mod q^{-k}); make it exact.
    num.iter_mut().take(k).for_each(|v| *v = 0.0);
    Tf::new(num, c.to_vec(), 0)
}

/// The simulation output ŷ = Σ G_j (u_j − u_j(0)) (Eq. 7.2).
pub fn simulate(model: &CvModel, u: &[&[f64]]) -> Vec<f64> {
    let n = u.first().map_or(0, |x| x.len());
    let mut y = vec![0.0; n];
    for (g, x) in model.inputs.iter().zip(u) {
        let Some(g) = g else { continue };
        let x0 = x.first().copied().unwrap_or(0.0);
        let dev: Vec<f64> = x.iter().map(|v| v - x0).collect();
        for (acc, v) in y.iter_mut().zip(g.filter(&dev)) {
            *acc += v;
        }
    }
    y
}

/// ŷ(t|t−k) = ŷ_sim(t) + (1 − W_k) v(t) (Eq. 7.6 as in the module docs),
/// with v = y − ŷ_sim and `k` in samples.
///
/// # Errors
/// As [`predictor_filter`].
pub fn predict(ysim: &[f64], v: &[f64], noise: &Tf, k: usize) -> Result<Vec<f64>> {
    let f = predictor_filter(noise, k)?;
    Ok(f.filter(v).iter().zip(ysim).map(|(a, b)| a + b).collect())
}

/// Eq. 7.7 in %: 100 (1 − √(Σ(y − ŷ)² / Σ(y − ȳ)²)) over the samples where
/// `score` is true; `None` when y does not vary there or nothing is scored.
pub fn model_fit(y: &[f64], yhat: &[f64], score: &[bool]) -> Option<f64> {
    let (mut n, mut sum) = (0usize, 0.0);
    for (v, &s) in y.iter().zip(score) {
        if s {
            n += 1;
            sum += v;
        }
    }
    if n < 2 {
        return None;
    }
    let mean = sum / n as f64;
    let (mut num, mut den) = (0.0, 0.0);
    for ((v, p), &s) in y.iter().zip(yhat).zip(score) {
        if s {
            num += (v - p).powi(2);
            den += (v - mean).powi(2);
        }
    }
    let fit = 100.0 * (1.0 - (num / den).sqrt());
    (den > 0.0 && fit.is_finite()).then_some(fit)
}

/// How to score a span.
#[derive(Debug, Clone, PartialEq)]
pub struct FitSpan<'a> {
    /// Horizon p in control intervals.
    pub horizon: usize,
    /// Log samples per control interval (k steps ahead = k·this samples).
    pub samples_per_interval: usize,
    /// Samples from the start of the arrays that are simulated but not
    /// scored (the model's start-up, and the predictors' k-step look-back).
    pub warmup: usize,
    /// Samples that may be scored (valid measurement); same length as y.
    pub usable: &'a [bool],
}

/// All fits of one CV over the arrays given (inputs bridged, y with its
/// invalid samples excluded through `span.usable`).
///
/// # Errors
/// [`Error::BadOption`] for a noise model without a causal inverse, or
/// arrays of unequal length.
pub fn quality(y: &[f64], u: &[&[f64]], model: &CvModel, span: &FitSpan<'_>, verdict: &VerdictOptions) -> Result<ModelQuality> {
    let n = y.len();
    if u.iter().any(|x| x.len() != n) || span.usable.len() != n || u.len() != model.inputs.len() {
        return Err(Error::BadOption { option: "inputs", detail: "inputs, output and mask differ in length".into() });
    }
    let noise_name = if model.noise.is_some() { "plant file" } else { "1/(1 − q⁻¹) (default)" };
    let mut out = ModelQuality { noise_model: Some(noise_name.into()), ..ModelQuality::default() };
    let ysim = simulate(model, u);
    let score: Vec<bool> = (0..n).map(|t| t >= span.warmup && span.usable[t] && y[t].is_finite()).collect();
    out.fit_samples = score.iter().filter(|&&s| s).count();
    if out.fit_samples < 10 {
        out.fit_skipped = Some(format!("only {} usable samples after the {}-sample warm-up", out.fit_samples, span.warmup));
        return Ok(out);
    }
    // v = y − ŷ, as a deviation from its mean over the scored samples; where y
    // is unusable v is held (bridged) so the filters see no NaN.
    let mut v: Vec<f64> = y.iter().zip(&ysim).map(|(a, b)| a - b).collect();
    let vbar = v.iter().zip(&score).filter(|(_, s)| **s).map(|(x, _)| x).sum::<f64>() / out.fit_samples as f64;
    let mut last = vbar;
    for (t, x) in v.iter_mut().enumerate() {
        if span.usable[t] && x.is_finite() {
            last = *x;
        } else {
            *x = last;
        }
        *x -= vbar;
    }
    let sim: Vec<f64> = ysim.iter().map(|s| s + vbar).collect();
    out.simulated_std = std_over(&ysim, &score);
    out.measured_std = std_over(y, &score);
    out.simulation_fit_pct = model_fit(y, &sim, &score);
    if out.simulation_fit_pct.is_none() {
        out.fit_skipped = Some("the CV does not vary over the samples scored".into());
        return Ok(out);
    }
    let noise = model.noise.clone().unwrap_or_else(integrated_noise);
    for k in 1..=span.horizon {
        let pred = predict(&sim, &v, &noise, k * span.samples_per_interval)?;
        match model_fit(y, &pred, &score) {
            Some(fit) => out.prediction_fit_pct.push(fit),
            None => {
                out.fit_skipped = Some(format!("the {k}-step prediction is not finite"));
                out.prediction_fit_pct.clear();
                return Ok(out);
            }
        }
    }
    out.model_index_pct = model_index(&out.prediction_fit_pct, out.simulation_fit_pct);
    out.model_verdict = reading(&out, verdict);
    Ok(out)
}

/// Standard deviation of `x` over the samples where `score` is true.
fn std_over(x: &[f64], score: &[bool]) -> Option<f64> {
    let v: Vec<f64> = x.iter().zip(score).filter(|(_, s)| **s).map(|(v, _)| *v).collect();
    super::limits::sample_variance(&v).map(f64::sqrt)
}

/// Eq. 7.8: (mean of the k-step fits, k = 1 … p, + simulation fit)/2.
pub fn model_index(prediction_fit_pct: &[f64], simulation_fit_pct: Option<f64>) -> Option<f64> {
    let sim = simulation_fit_pct?;
    if prediction_fit_pct.is_empty() {
        return None;
    }
    let avg = prediction_fit_pct.iter().sum::<f64>() / prediction_fit_pct.len() as f64;
    Some((avg + sim) / 2.0)
}

/// The §7.3.4 remarks as a rule (thresholds in [`VerdictOptions`]).
fn reading(q: &ModelQuality, o: &VerdictOptions) -> Option<ModelVerdict> {
    let sim = q.simulation_fit_pct?;
    let first = *q.prediction_fit_pct.first()?;
    let last = *q.prediction_fit_pct.last()?;
    let mean = q.prediction_fit_pct.iter().sum::<f64>() / q.prediction_fit_pct.len() as f64;
    let good_k = mean >= o.good_prediction_fit_pct && first - last <= o.fast_drop_points;
    let low_sim = sim < o.low_simulation_fit_pct;
    Some(match (low_sim, good_k) {
        (true, false) => ModelVerdict::BadModel,
        (true, true) => ModelVerdict::Disturbance,
        (false, true) => ModelVerdict::Good,
        (false, false) => ModelVerdict::Marginal,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_default_noise_gives_the_bias_update() {
        let f = predictor_filter(&integrated_noise(), 3).unwrap();
        assert_eq!((f.num(), f.den(), f.delay()), (&[1.0][..], &[1.0][..], 3));
    }

    #[test]
    fn predictor_filter_of_an_ar1_noise() {
        // N = 1/(1 − a q⁻¹): h(l) = aˡ, 1 − W_k = aᵏ q⁻ᵏ.
        let a = 0.8;
        let n = Tf::new(vec![1.0], vec![1.0, -a], 0).unwrap();
        let f = predictor_filter(&n, 4).unwrap();
        assert_eq!(f.delay(), 4);
        assert!((f.num()[0] - a.powi(4)).abs() < 1e-12 && f.num().len() == 1);
    }

    #[test]
    fn a_perfect_model_fits_100_percent() {
        let g = Tf::new(vec![0.5], vec![1.0, -0.7], 2).unwrap();
        let u: Vec<f64> = (0..500).map(|t| if (t / 37) % 2 == 0 { 1.0 } else { -1.0 }).collect();
        let y: Vec<f64> = g.filter(&u.iter().map(|x| x - u[0]).collect::<Vec<_>>()).iter().map(|v| v + 3.0).collect();
        let usable = vec![true; 500];
        let span = FitSpan { horizon: 5, samples_per_interval: 1, warmup: 10, usable: &usable };
        let q = quality(&y, &[&u], &CvModel { inputs: vec![Some(g)], noise: None }, &span, &VerdictOptions::default()).unwrap();
        assert!((q.simulation_fit_pct.unwrap() - 100.0).abs() < 1e-9);
        assert!(q.prediction_fit_pct.iter().all(|f| (f - 100.0).abs() < 1e-9));
        assert_eq!(q.model_verdict, Some(ModelVerdict::Good));
    }
}
