//! Control-relevant on-line model validation with the robust stability
//! condition (§6.4): propositions 6.4.1–6.4.3 on sliding windows of closed-loop
//! data {r, u, y}, a nominal model Ĝ and the controller C.
//!
//! The output error is the *simulation* error e = y − Ĝu (Fig. 6.2, Ĝ run
//! from rest over the whole record, not a one-step predictor), and
//! Q = C/(1 + ĜC) the IMC controller (Eq. 6.5). Each window gives, at every
//! frequency ω of its spectral grid, a test value that a loop satisfying the
//! robust stability theorem (Theorem 6.1, |T̂Δ_m| = |QΔ_a| < 1) keeps below 1:
//!
//! ```text
//! 6.4.1 (Eq. 6.26)   |Q|² (γ Φ_e − γ/(1−γ) Φ_d) / Φ_u
//! 6.4.2 (Eq. 6.32)   |Q| |Φ_er| / |Φ_ur|
//! 6.4.3 (Eq. 6.35)   (γ Φ_e − γ/(1−γ) Φ_d) / Φ_{r−e}
//! ```
//!
//! A window whose largest test value exceeds 1 violates the condition; an
//! alarm is a run of such windows (persistence below).
//!
//! **What the tests measure.** With r independent of d and Φ_r ≫ Φ_d,
//! 6.4.2 estimates |T̂Δ_m(ω)| itself (Eq. 6.34), so it sits at 1 when the loop
//! is at the robust-stability limit. Since u = Q(r − e), Φ_u = |Q|² Φ_{r−e}:
//! 6.4.1 and 6.4.3 are the same quantity, ≈ γ |T̂Δ_m|² (from Eq. 6.10), and
//! exceed 1 only once |T̂Δ_m| > 1/√γ (√2 for γ = ½). They are sufficient
//! tests, weaker than 6.4.2 (errata, ch. 6; docs/validation.md).
//!
//! **Choices** (all in [`RobustOptions`], defaults as stated there):
//! - windows of 1 024 samples (§6.4.1) moved by 256 samples;
//! - spectra by [`crate::dsp::welch_auto`] / [`crate::dsp::welch_cross`]
//!   inside each window: segments of 256 samples, 50 % overlap (7 segments
//!   per window), Hann window, mean removed per segment; frequencies
//!   f_k = k/256 cycles/sample, k = 1 … 128 (DC left out: the mean is
//!   removed);
//! - Φ_d (6.4.1, 6.4.3) is Φ_e over a reference period when the model is
//!   adequate (Remark 6.4.2): by default the first window;
//! - a frequency is left out of a window where the spectrum divided by
//!   (Φ_u, |Φ_ur|, Φ_{r−e}) is at or below `relative_floor` (10⁻³) times its
//!   largest value in that window, so no test value is ever infinite;
//!   6.4.2 and 6.4.3 are not computable in a window where r does not move;
//! - persistence: an alarm is at least 2 consecutive violating windows
//!   (runs separated by one quiet window merge); it runs from the last
//!   sample of its first violating window to the last sample of its last
//!   one (so it can be raised on-line `step` samples after its start).
//!
//! ```
//! use forensics::diag::validation::robust::{run, LoopSignals, RobustOptions, Verdict};
//! use forensics::model::tf::Tf;
//! // Ĝ = G = q⁻¹ 0.5/(1 − 0.5 q⁻¹) under an integral controller: no model error.
//! let g = Tf::new(vec![0.5], vec![1.0, -0.5], 1).unwrap();
//! let c = Tf::new(vec![0.3], vec![1.0, -1.0], 0).unwrap();
//! let n = 4096;
//! let r: Vec<f64> = (0..n).map(|k| if (k * 7919 / 3) % 5 < 2 { 1.0 } else { -1.0 }).collect();
//! let d: Vec<f64> = (0..n).map(|k| 0.1 * (((k * 104729) % 201) as f64 / 100.0 - 1.0)).collect();
//! let (mut u, mut y) = (vec![0.0; n], vec![0.0; n]);
//! let mut gs = g.filter_state();
//! let mut cs = c.filter_state();
//! for k in 0..n {
//!     y[k] = gs.step(if k > 0 { u[k - 1] } else { 0.0 }) + d[k];
//!     u[k] = cs.step(r[k] - y[k]);
//! }
//! // g.filter_state() consumes u(k) at step k; the loop above fed it u(k−1): Ĝ without one delay.
//! let g1 = Tf::new(vec![0.5], vec![1.0, -0.5], 2).unwrap();
//! let rep = run(&LoopSignals { r: &r, u: &u, y: &y }, &g1, &c, &RobustOptions::default()).unwrap();
//! assert!(rep.propositions.iter().all(|p| p.verdict == Verdict::NoViolation));
//! ```

use faer::c64;
use serde::{Deserialize, Serialize};

use crate::diag::alarm::{AlarmInterval, Persistence, Series, alarm_intervals};
use crate::dsp::{Detrend, WelchOptions, Window, welch_auto, welch_cross};
use crate::error::{Error, Result};
use crate::model::tf::Tf;

/// Test limit of every proposition: a value above 1 violates the robust
/// stability condition.
pub const LIMIT: f64 = 1.0;

/// Where Φ_d of propositions 6.4.1 and 6.4.3 comes from.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(tag = "type", rename_all = "snake_case", deny_unknown_fields)]
pub enum DisturbanceSpectrum {
    /// Φ_e over the first window of the data (Remark 6.4.2: e = d when the
    /// model is right; the data must start in such a period).
    #[default]
    FirstWindow,
    /// Φ_e over samples `start_sample .. end_sample` of the data (a
    /// reference period, e.g. commissioning).
    Reference {
        /// First sample of the reference period.
        start_sample: usize,
        /// One past its last sample.
        end_sample: usize,
    },
    /// A white disturbance of known variance: Φ_d = σ² at every frequency
    /// (Welch's scale, on which white noise of variance σ² has level σ²), or
    /// an upper bound of it (Remark 6.4.3).
    White {
        /// σ², in the unit of y squared.
        variance: f64,
    },
}

/// Settings of the three propositions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct RobustOptions {
    /// Window length, samples. Default: 1 024 (§6.4.1).
    pub window_len: usize,
    /// Samples between the starts of consecutive windows. Default: 256.
    pub step: usize,
    /// γ of Eqs. 6.26 and 6.35, 0 < γ < 1. Default: 0.5 (§6.4.1; Remark
    /// 6.4.1 recommends 0.4–0.6).
    pub gamma: f64,
    /// Spectral estimator inside each window. Default: segments of 256,
    /// overlap 128, Hann, mean removed.
    pub welch: WelchOptions,
    /// A frequency is excluded where the divisor spectrum is at or below
    /// this share of its largest value in the window. Default: 1e-3.
    pub relative_floor: f64,
    /// Proposition 6.4.2 divides cross spectra: a frequency is excluded
    /// where the squared coherence |Φ_ur|²/(Φ_u Φ_r) of u with r is below
    /// this (the ratio |Φ_er|/|Φ_ur| is then mostly estimation noise: with
    /// K Welch segments an incoherent pair still shows a coherence of about
    /// 1/K; on the sample log 0.5 still let a false alarm through). In
    /// [0, 1). Default: 0.7.
    pub min_coherence: f64,
    /// Band analysed, cycles/sample, `[low, high]` within [0, ½]; DC is
    /// always excluded. Default: [0, 0.5].
    pub band: [f64; 2],
    /// Source of Φ_d. Default: the first window.
    pub disturbance: DisturbanceSpectrum,
    /// Fewest consecutive violating windows that make an alarm. Default: 2.
    pub alarm_min_windows: usize,
    /// Violating runs separated by at most this many quiet windows merge.
    /// Default: 1.
    pub alarm_merge_gap: usize,
}

impl Default for RobustOptions {
    fn default() -> Self {
        RobustOptions {
            window_len: 1024,
            step: 256,
            gamma: 0.5,
            welch: WelchOptions::new(256, 128, Window::Hann, Detrend::Mean),
            relative_floor: 1e-3,
            min_coherence: 0.7,
            band: [0.0, 0.5],
            disturbance: DisturbanceSpectrum::FirstWindow,
            alarm_min_windows: 2,
            alarm_merge_gap: 1,
        }
    }
}

impl RobustOptions {
    /// These options with another γ (checked by [`RobustOptions::validate`]).
    pub fn with_gamma(mut self, gamma: f64) -> Self {
        self.gamma = gamma;
        self
    }

    /// These options with another window length and step, samples.
    pub fn with_window(mut self, window_len: usize, step: usize) -> Self {
        self.window_len = window_len;
        self.step = step;
        self
    }

    /// These options with another source of Φ_d.
    pub fn with_disturbance(mut self, disturbance: DisturbanceSpectrum) -> Self {
        self.disturbance = disturbance;
        self
    }

    /// Check the options.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the field: γ outside (0, 1), a window
    /// shorter than one Welch segment, step 0, a floor outside [0, 1), a band
    /// outside [0, ½], a non-positive white variance, or invalid Welch options.
    pub fn validate(&self) -> Result<()> {
        let bad = |option: &'static str, detail: String| Err(Error::BadOption { option, detail });
        if !(self.gamma > 0.0 && self.gamma < 1.0) {
            return bad(
                "robust.gamma",
                format!("γ = {} must satisfy 0 < γ < 1 (Eqs. 6.26, 6.35; Remark 6.4.1 suggests 0.4–0.6)", self.gamma),
            );
        }
        // The Welch block's own check knows its fields only.
        self.welch.validate().map_err(|e| match e {
            Error::BadOption { option: "segment_len", detail } => Error::BadOption { option: "robust.welch.segment_len", detail },
            Error::BadOption { option: "overlap", detail } => Error::BadOption { option: "robust.welch.overlap", detail },
            e => e,
        })?;
        if self.window_len < self.welch.segment_len {
            return bad(
                "robust.window_len",
                format!("window of {} samples is shorter than one spectral segment ({})", self.window_len, self.welch.segment_len),
            );
        }
        if self.step == 0 {
            return bad("robust.step", "the window step must be at least 1 sample".into());
        }
        if !(self.min_coherence >= 0.0 && self.min_coherence < 1.0) {
            return bad("robust.min_coherence", format!("{} must be in [0, 1)", self.min_coherence));
        }
        if !(self.relative_floor >= 0.0 && self.relative_floor < 1.0) {
            return bad("robust.relative_floor", format!("{} must be in [0, 1)", self.relative_floor));
        }
        let [lo, hi] = self.band;
        if !(0.0 <= lo && lo < hi && hi <= 0.5) {
            return bad("robust.band", format!("[{lo}, {hi}] must satisfy 0 ≤ low < high ≤ 0.5 cycles/sample"));
        }
        if self.alarm_min_windows == 0 {
            return bad("robust.alarm_min_windows", "an alarm needs at least 1 window".into());
        }
        if let DisturbanceSpectrum::White { variance } = self.disturbance
            && !(variance.is_finite() && variance > 0.0)
        {
            return bad("robust.disturbance.variance", format!("{variance} must be positive"));
        }
        if let DisturbanceSpectrum::Reference { start_sample, end_sample } = self.disturbance
            && end_sample < start_sample + self.welch.segment_len
        {
            return bad(
                "robust.disturbance",
                format!("reference period {start_sample}..{end_sample} is shorter than one spectral segment ({})", self.welch.segment_len),
            );
        }
        Ok(())
    }
}

/// The three logged signals of one loop, equally long, on one time grid, as
/// deviations from a steady state at the first sample (the loop at rest).
#[derive(Debug, Clone, Copy)]
pub struct LoopSignals<'a> {
    /// Set point r.
    pub r: &'a [f64],
    /// Controller output (plant input) u.
    pub u: &'a [f64],
    /// Measured output y.
    pub y: &'a [f64],
}

/// Overall outcome of one proposition.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Verdict {
    /// At least one alarm: the model is rejected (significant process change).
    Violation,
    /// Windows were tested and none alarmed.
    NoViolation,
    /// No window could be tested (too short, or no set-point activity for
    /// 6.4.2/6.4.3).
    NotComputable,
}

/// One window's result.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowResult {
    /// First sample of the window.
    pub start_sample: usize,
    /// Last sample of the window (inclusive).
    pub end_sample: usize,
    /// Frequency of the largest test value, cycles/sample (`null` when none
    /// could be computed).
    pub worst_frequency: Option<f64>,
    /// Largest test value over the band.
    pub worst_value: Option<f64>,
    /// Frequencies left out (divisor below the floor).
    pub excluded: usize,
    /// Test value at each of the report's `frequencies` (`null` = excluded).
    pub test_values: Vec<Option<f64>>,
}

/// The result of one proposition over the record.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PropositionReport {
    /// `proposition_6_4_1`, `proposition_6_4_2` or `proposition_6_4_3`.
    pub method: &'static str,
    /// The equation tested.
    pub equation: &'static str,
    /// Test limit (1).
    pub limit: f64,
    /// Alarm intervals in samples (module docs: persistence).
    pub alarms: Vec<AlarmInterval>,
    /// Last sample of the first alarming window run, if any.
    pub first_alarm_sample: Option<usize>,
    /// Overall outcome.
    pub verdict: Verdict,
    /// `worst_value`: per sample, the worst value of the latest window that
    /// ends at or before it (`null` before the first).
    pub series: Vec<Series>,
    /// Per window.
    pub windows: Vec<WindowResult>,
    /// Frequencies of `test_values`, cycles/sample.
    pub frequencies: Vec<f64>,
    /// Largest worst value over all windows.
    pub max_value: Option<f64>,
    /// Share of tested windows whose worst value exceeds the limit.
    pub share_of_windows_above: f64,
}

/// The result of [`run`]: one entry per proposition, in the order 6.4.1,
/// 6.4.2, 6.4.3.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RobustReport {
    /// Propositions 6.4.1, 6.4.2, 6.4.3.
    pub propositions: Vec<PropositionReport>,
    /// Samples analysed.
    pub n_samples: usize,
    /// The settings used.
    pub options: RobustOptions,
    /// Samples `[start, end)` whose Φ_e served as Φ_d (`null` for a white
    /// Φ_d given as a variance).
    pub disturbance_reference: Option<[usize; 2]>,
}

impl RobustReport {
    /// The report of one proposition by method name.
    pub fn get(&self, method: &str) -> Option<&PropositionReport> {
        self.propositions.iter().find(|p| p.method == method)
    }
}

/// Method names, in report order.
pub const METHODS: [&str; 3] = ["proposition_6_4_1", "proposition_6_4_2", "proposition_6_4_3"];
const EQUATIONS: [&str; 3] = ["Eq. 6.26", "Eq. 6.32", "Eq. 6.35"];

/// Propositions 6.4.1–6.4.3 with Q = C/(1 + ĜC) from the discrete Ĝ and C
/// (Eq. 6.5, [`Tf::imc_controller`]).
///
/// # Errors
/// As [`run_with_q`].
pub fn run(signals: &LoopSignals<'_>, g_hat: &Tf, controller: &Tf, opts: &RobustOptions) -> Result<RobustReport> {
    let q = Tf::imc_controller(g_hat, controller);
    run_with_q(signals, g_hat, |w| q.freq_response(w), opts)
}

/// Propositions 6.4.1–6.4.3 with Q(ω) given as a frequency response (ω in
/// rad/sample), e.g. from continuous Ĝ(s) and C(s) when the loop is
/// continuous and only sampled (§6.4.1, example 1). Ĝ gives e = y − Ĝu.
///
/// # Errors
/// [`Error::BadOption`] for invalid options (γ outside (0, 1) first), a
/// reference period outside the data; [`Error::BadLayout`] for signals of
/// unequal length; [`Error::NotNumeric`] for a non-finite sample.
pub fn run_with_q(signals: &LoopSignals<'_>, g_hat: &Tf, q: impl Fn(f64) -> c64, opts: &RobustOptions) -> Result<RobustReport> {
    opts.validate()?;
    let LoopSignals { r, u, y } = *signals;
    let n = r.len();
    if u.len() != n || y.len() != n {
        return Err(Error::BadLayout {
            detail: format!("r, u and y have {}, {} and {} samples", n, u.len(), y.len()),
            hint: "pass the three signals of one loop on one time grid",
        });
    }
    for (name, s) in [("r", r), ("u", u), ("y", y)] {
        if let Some(row) = s.iter().position(|v| !v.is_finite()) {
            return Err(Error::NotNumeric { tag: name.to_string(), row, value: s[row].to_string() });
        }
    }
    let yhat = g_hat.filter(u);
    let e: Vec<f64> = y.iter().zip(&yhat).map(|(a, b)| a - b).collect();
    let r_minus_e: Vec<f64> = r.iter().zip(&e).map(|(a, b)| a - b).collect();
    let l = opts.welch.segment_len;
    let freqs_all: Vec<f64> = (0..=l / 2).map(|k| k as f64 / l as f64).collect();
    let bins: Vec<usize> = (1..=l / 2).filter(|&k| freqs_all[k] >= opts.band[0] && freqs_all[k] <= opts.band[1]).collect();
    let frequencies: Vec<f64> = bins.iter().map(|&k| freqs_all[k]).collect();
    let q_mag: Vec<f64> = bins.iter().map(|&k| q(2.0 * std::f64::consts::PI * freqs_all[k]).norm()).collect();

    // Φ_d on the Welch grid.
    let (phi_d, reference): (Vec<f64>, Option<[usize; 2]>) = match opts.disturbance {
        DisturbanceSpectrum::White { variance } => (vec![variance; bins.len()], None),
        ref src => {
            let (a, b) = match *src {
                DisturbanceSpectrum::Reference { start_sample, end_sample } => (start_sample, end_sample),
                _ => (0, opts.window_len.min(n)),
            };
            if b > n || b < a + l {
                return Err(Error::BadOption {
                    option: "robust.disturbance",
                    detail: format!("reference period {a}..{b} must lie within the {n} samples and hold at least {l}"),
                });
            }
            let s = welch_auto(&e[a..b], &opts.welch)?;
            (bins.iter().map(|&k| s.values[k].re).collect(), Some([a, b]))
        }
    };

    let gamma = opts.gamma;
    let g2 = gamma / (1.0 - gamma);
    let mut windows: [Vec<WindowResult>; 3] = [Vec::new(), Vec::new(), Vec::new()];
    let mut start = 0;
    while start + opts.window_len <= n {
        let end = start + opts.window_len;
        let w = |x: &[f64]| -> Result<Vec<c64>> { Ok(welch_auto(&x[start..end], &opts.welch)?.values) };
        let phi_u = w(u)?;
        let phi_e = w(&e)?;
        let phi_r = w(r)?;
        let phi_y = w(y)?;
        let phi_rme = w(&r_minus_e)?;
        let phi_er = welch_cross(&e[start..end], &r[start..end], &opts.welch)?.values;
        let phi_ur = welch_cross(&u[start..end], &r[start..end], &opts.welch)?.values;
        // No set-point activity: r's power below 1e-20 of y's (rounding of a constant).
        let r_max = bins.iter().map(|&k| phi_r[k].re).fold(0.0, f64::max);
        let y_max = bins.iter().map(|&k| phi_y[k].re).fold(0.0, f64::max);
        let r_moves = r_max > 1e-20 * y_max.max(f64::MIN_POSITIVE);
        let numer: Vec<f64> = bins.iter().enumerate().map(|(i, &k)| gamma * phi_e[k].re - g2 * phi_d[i]).collect();
        let divisors: [Vec<f64>; 3] = [
            bins.iter().map(|&k| phi_u[k].re).collect(),
            bins.iter().map(|&k| phi_ur[k].norm()).collect(),
            bins.iter().map(|&k| phi_rme[k].re).collect(),
        ];
        for (p, div) in divisors.iter().enumerate() {
            let usable = p == 0 || r_moves;
            let dmax = div.iter().copied().fold(0.0, f64::max);
            let floor = opts.relative_floor * dmax;
            let mut values = Vec::with_capacity(bins.len());
            for (i, &dv) in div.iter().enumerate() {
                let k = bins[i];
                let coherent = p != 1 || {
                    let denom = phi_u[k].re * phi_r[k].re;
                    denom > 0.0 && dv * dv / denom >= opts.min_coherence
                };
                let ok = usable && coherent && dv > floor && dv > 0.0 && dv.is_finite();
                let v = if !ok {
                    None
                } else {
                    let t = match p {
                        0 => q_mag[i] * q_mag[i] * numer[i] / dv,
                        1 => q_mag[i] * phi_er[bins[i]].norm() / dv,
                        _ => numer[i] / dv,
                    };
                    t.is_finite().then_some(t)
                };
                values.push(v);
            }
            let worst = values.iter().enumerate().filter_map(|(i, v)| v.map(|v| (i, v))).max_by(|a, b| a.1.total_cmp(&b.1));
            windows[p].push(WindowResult {
                start_sample: start,
                end_sample: end - 1,
                worst_frequency: worst.map(|(i, _)| frequencies[i]),
                worst_value: worst.map(|(_, v)| v),
                excluded: values.iter().filter(|v| v.is_none()).count(),
                test_values: values,
            });
        }
        start += opts.step;
    }

    let persistence = Persistence { min_run: opts.alarm_min_windows, merge_gap: opts.alarm_merge_gap };
    let propositions = windows
        .into_iter()
        .enumerate()
        .map(|(p, wins)| summarise(METHODS[p], EQUATIONS[p], wins, frequencies.clone(), n, persistence))
        .collect();
    Ok(RobustReport { propositions, n_samples: n, options: opts.clone(), disturbance_reference: reference })
}

fn summarise(
    method: &'static str,
    equation: &'static str,
    windows: Vec<WindowResult>,
    frequencies: Vec<f64>,
    n: usize,
    persistence: Persistence,
) -> PropositionReport {
    let above: Vec<bool> = windows.iter().map(|w| w.worst_value.is_some_and(|v| v > LIMIT)).collect();
    let runs = alarm_intervals(above.iter().copied(), persistence);
    let alarms: Vec<AlarmInterval> = runs
        .iter()
        .map(|run| AlarmInterval { start_sample: windows[run.start_sample].end_sample, end_sample: windows[run.end_sample].end_sample })
        .collect();
    let tested = windows.iter().filter(|w| w.worst_value.is_some()).count();
    let verdict = if tested == 0 {
        Verdict::NotComputable
    } else if alarms.is_empty() {
        Verdict::NoViolation
    } else {
        Verdict::Violation
    };
    let mut per_sample = vec![None; n];
    for (i, w) in windows.iter().enumerate() {
        let until = windows.get(i + 1).map_or(n, |next| next.end_sample);
        for v in per_sample.iter_mut().take(until).skip(w.end_sample) {
            *v = w.worst_value;
        }
    }
    let max_value = windows.iter().filter_map(|w| w.worst_value).max_by(f64::total_cmp);
    let share = if tested == 0 { 0.0 } else { above.iter().filter(|a| **a).count() as f64 / tested as f64 };
    PropositionReport {
        method,
        equation,
        limit: LIMIT,
        first_alarm_sample: alarms.first().map(|a| a.start_sample),
        alarms,
        verdict,
        series: vec![Series { name: "worst_value".into(), values: per_sample }],
        windows,
        frequencies,
        max_value,
        share_of_windows_above: share,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::testing::noise;

    /// Closed loop y = G u + d, u = C (r − y) with G strictly causal; returns (r, u, y).
    fn closed_loop(g: &Tf, c: &Tf, r: &[f64], d: &[f64]) -> (Vec<f64>, Vec<f64>) {
        assert!(g.delay() >= 1);
        let g1 = Tf::new(g.num().to_vec(), g.den().to_vec(), g.delay() - 1).unwrap();
        let (mut gs, mut cs) = (g1.filter_state(), c.filter_state());
        let n = r.len();
        let (mut u, mut y) = (vec![0.0; n], vec![0.0; n]);
        let mut prev = 0.0;
        for k in 0..n {
            y[k] = gs.step(prev) + d[k];
            u[k] = cs.step(r[k] - y[k]);
            prev = u[k];
        }
        (u, y)
    }

    fn rbs(n: usize, seed: u64) -> Vec<f64> {
        noise(n, seed).into_iter().map(|v| if v >= 0.0 { 1.0 } else { -1.0 }).collect()
    }

    fn setup() -> (Tf, Tf) {
        // Ĝ = q⁻¹ 0.4/(1 − 0.6 q⁻¹), PI-like C = 0.5 (1 − 0.6 q⁻¹)/(1 − q⁻¹): T̂ = 0.2 q⁻¹/(1 − 0.8 q⁻¹).
        (Tf::new(vec![0.4], vec![1.0, -0.6], 1).unwrap(), Tf::new(vec![0.5, -0.3], vec![1.0, -1.0], 0).unwrap())
    }

    #[test]
    fn gamma_outside_the_open_unit_interval_is_refused() {
        let (g, c) = setup();
        let x = vec![0.0; 2048];
        for gamma in [0.0, 1.0, -0.2, 1.5, f64::NAN] {
            let opts = RobustOptions { gamma, ..Default::default() };
            let e = run(&LoopSignals { r: &x, u: &x, y: &x }, &g, &c, &opts).unwrap_err();
            assert!(matches!(e, Error::BadOption { option: "robust.gamma", .. }), "{e}");
        }
    }

    #[test]
    fn no_model_error_no_alarm_and_a_gain_change_alarms_in_6_4_2() {
        let (g, c) = setup();
        let n = 8192;
        let r = rbs(n, 1);
        let d: Vec<f64> = noise(n, 2).iter().map(|v| 0.1 * v).collect();
        let (u, y) = closed_loop(&g, &c, &r, &d);
        let rep = run(&LoopSignals { r: &r, u: &u, y: &y }, &g, &c, &RobustOptions::default()).unwrap();
        for p in &rep.propositions {
            assert_eq!(p.verdict, Verdict::NoViolation, "{}: max {:?}", p.method, p.max_value);
            assert!(p.max_value.unwrap() < 0.3, "{}: {:?}", p.method, p.max_value);
            assert_eq!(p.series[0].values.len(), n);
            assert!(p.series[0].values[1022].is_none() && p.series[0].values[1023].is_some());
        }
        // True gain ×3.5: QΔ_a = 2.5 T̂, sup |T̂| = 1 at ω = 0, so |T̂Δ_m| → 2.5 at low frequency.
        let g3 = g.scaled(3.5);
        let (u3, y3) = closed_loop(&g3, &c, &r, &d);
        let opts = RobustOptions { disturbance: DisturbanceSpectrum::White { variance: 0.01 }, ..Default::default() };
        let rep = run(&LoopSignals { r: &r, u: &u3, y: &y3 }, &g, &c, &opts).unwrap();
        let p2 = rep.get("proposition_6_4_2").unwrap();
        assert_eq!(p2.verdict, Verdict::Violation);
        let w = &p2.windows[0];
        assert!((w.worst_value.unwrap() - 2.5).abs() < 0.3, "{w:?}");
        assert!(w.worst_frequency.unwrap() < 0.02);
        // 6.4.1 and 6.4.3 ≈ γ |T̂Δ_m|² = 0.5 · 6.25 at low frequency: also above 1.
        for m in ["proposition_6_4_1", "proposition_6_4_3"] {
            let p = rep.get(m).unwrap();
            assert_eq!(p.verdict, Verdict::Violation, "{m}");
            assert!((p.windows[0].worst_value.unwrap() - 3.125).abs() < 0.8, "{m}: {:?}", p.windows[0].worst_value);
        }
        assert_eq!(p2.alarms[0].start_sample, p2.windows[0].end_sample);
        assert_eq!(p2.first_alarm_sample, Some(1023));
    }

    #[test]
    fn constant_set_point_leaves_6_4_2_and_6_4_3_not_computable() {
        let (g, c) = setup();
        let n = 4096;
        let r = vec![0.0; n];
        let d = noise(n, 3);
        let (u, y) = closed_loop(&g, &c, &r, &d);
        let rep = run(&LoopSignals { r: &r, u: &u, y: &y }, &g, &c, &RobustOptions::default()).unwrap();
        assert_eq!(rep.get("proposition_6_4_2").unwrap().verdict, Verdict::NotComputable);
        assert_eq!(rep.get("proposition_6_4_3").unwrap().verdict, Verdict::NotComputable);
        assert_eq!(rep.get("proposition_6_4_1").unwrap().verdict, Verdict::NoViolation);
        let json = serde_json::to_value(&rep).unwrap();
        let p = &json["propositions"][1];
        assert_eq!(p["method"], "proposition_6_4_2");
        assert_eq!(p["verdict"], "not_computable");
        assert!(p["windows"][0]["test_values"][0].is_null());
        for key in ["limit", "alarms", "series", "windows", "frequencies"] {
            assert!(!p[key].is_null(), "{key}");
        }
    }

    #[test]
    fn bad_layout_and_non_finite_samples_are_errors() {
        let (g, c) = setup();
        let x = vec![0.0; 2048];
        assert!(matches!(
            run(&LoopSignals { r: &x, u: &x[..100], y: &x }, &g, &c, &RobustOptions::default()),
            Err(Error::BadLayout { .. })
        ));
        let mut z = x.clone();
        z[7] = f64::NAN;
        assert!(matches!(
            run(&LoopSignals { r: &x, u: &x, y: &z }, &g, &c, &RobustOptions::default()),
            Err(Error::NotNumeric { row: 7, .. })
        ));
        let short = vec![0.0; 500];
        let rep = run(&LoopSignals { r: &short, u: &short, y: &short }, &g, &c, &RobustOptions::default()).unwrap();
        assert!(rep.propositions.iter().all(|p| p.verdict == Verdict::NotComputable && p.windows.is_empty()));
    }
}
