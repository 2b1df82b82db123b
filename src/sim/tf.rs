//! Discrete transfer functions in the backward-shift operator q⁻¹, and the
//! zero-order-hold (ZOH) discretisation of the continuous FOPDT and SOPDT
//! process models the thesis uses for its examples (§5.6, §6.4.1, ch. 7).
//!
//! A [`DiscreteTf`] is
//!
//! ```text
//! G(q) = q^{-d} (b0 + b1 q⁻¹ + … + bn q⁻ⁿ) / (1 + a1 q⁻¹ + … + am q⁻ᵐ)
//! ```
//!
//! and is stateful: [`DiscreteTf::step`] takes u(k) and returns y(k) from the
//! difference equation y(k) = Σ bᵢ u(k−d−i) − Σ aⱼ y(k−j).
//!
//! **Dead time.** A continuous dead time θ is rounded to whole simulation
//! steps, d = round(θ/T). The ZOH discretisation of a strictly proper G(s)
//! adds one more sample of delay, so a ZOH model always has `delay ≥ 1`:
//! y(k) never depends on u(k). The simulator relies on this (no algebraic
//! loops).
//!
//! ```
//! use forensics::sim::tf::DiscreteTf;
//! // K = 2, τ = 10 s, θ = 3 s at T = 1 s.
//! let mut g = DiscreteTf::fopdt(2.0, 10.0, 3.0, 1.0);
//! assert_eq!(g.delay(), 4);
//! let y: Vec<f64> = (0..200).map(|_| g.step(1.0)).collect();
//! assert_eq!(y[3], 0.0);
//! assert!((y[199] - 2.0).abs() < 1e-6);
//! ```

use std::collections::VecDeque;

/// A discrete rational transfer function in q⁻¹ with a pure delay, holding
/// its own past inputs and outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct DiscreteTf {
    num: Vec<f64>,
    den: Vec<f64>,
    delay: usize,
    /// u(k), u(k−1), …, u(k−delay−nb+1).
    u: VecDeque<f64>,
    /// y(k−1), …, y(k−na).
    y: VecDeque<f64>,
}

impl DiscreteTf {
    /// A transfer function from its coefficients; `den` is normalised so
    /// that `den[0] = 1`. State starts at zero.
    ///
    /// # Panics
    /// If `num` or `den` is empty, `den[0]` is zero, or a coefficient is not
    /// finite (the scenario checks these before building models).
    #[track_caller]
    pub fn new(num: Vec<f64>, den: Vec<f64>, delay: usize) -> DiscreteTf {
        assert!(!num.is_empty() && !den.is_empty(), "transfer function needs num and den");
        assert!(den[0] != 0.0, "den[0] must be non-zero");
        assert!(num.iter().chain(&den).all(|c| c.is_finite()), "coefficients must be finite");
        let d0 = den[0];
        let num: Vec<f64> = num.iter().map(|b| b / d0).collect();
        let den: Vec<f64> = den.iter().map(|a| a / d0).collect();
        let u = VecDeque::from(vec![0.0; delay + num.len()]);
        let y = VecDeque::from(vec![0.0; den.len() - 1]);
        DiscreteTf { num, den, delay, u, y }
    }

    /// A static gain with a delay of `delay` samples: y(k) = K u(k − delay).
    pub fn gain(gain: f64, delay: usize) -> DiscreteTf {
        DiscreteTf::new(vec![gain], vec![1.0], delay)
    }

    /// ZOH discretisation of the first-order-plus-dead-time model
    /// K e^{−θs}/(τs + 1) at step T:
    ///
    /// ```text
    /// a = e^{−T/τ},   G(q) = q^{−(d+1)} K (1 − a) / (1 − a q⁻¹),   d = round(θ/T)
    /// ```
    ///
    /// τ = 0 gives the pure gain-and-delay K q^{−(d+1)}.
    ///
    /// # Panics
    /// If T ≤ 0, τ < 0 or θ < 0, or any is not finite.
    #[track_caller]
    pub fn fopdt(gain: f64, tau_s: f64, dead_s: f64, step_s: f64) -> DiscreteTf {
        check_times(tau_s, dead_s, step_s);
        let d = dead_samples(dead_s, step_s);
        if tau_s == 0.0 {
            return DiscreteTf::gain(gain, d + 1);
        }
        let a = (-step_s / tau_s).exp();
        DiscreteTf::new(vec![gain * (1.0 - a)], vec![1.0, -a], d + 1)
    }

    /// ZOH discretisation of the second-order-plus-dead-time model
    /// K e^{−θs}/((τ₁s + 1)(τ₂s + 1)) at step T, with aᵢ = e^{−T/τᵢ}:
    ///
    /// ```text
    /// G(q) = q^{−(d+1)} K (b₁ + b₂ q⁻¹) / (1 − (a₁+a₂) q⁻¹ + a₁a₂ q⁻²)
    /// b₁ = 1 + (τ₂a₂ − τ₁a₁)/(τ₁ − τ₂),   b₂ = a₁a₂ + (τ₂a₁ − τ₁a₂)/(τ₁ − τ₂)
    /// ```
    ///
    /// (sampled step response K[1 − (τ₁e^{−t/τ₁} − τ₂e^{−t/τ₂})/(τ₁ − τ₂)]
    /// times 1 − q⁻¹). For τ₁ = τ₂ = τ (repeated pole, a = e^{−T/τ}):
    /// b₁ = 1 − a − (T/τ)a, b₂ = a² − a + (T/τ)a. A zero time constant
    /// reduces to [`DiscreteTf::fopdt`].
    ///
    /// # Panics
    /// As [`DiscreteTf::fopdt`].
    #[track_caller]
    pub fn sopdt(gain: f64, tau1_s: f64, tau2_s: f64, dead_s: f64, step_s: f64) -> DiscreteTf {
        check_times(tau1_s, dead_s, step_s);
        check_times(tau2_s, dead_s, step_s);
        if tau1_s == 0.0 || tau2_s == 0.0 {
            return DiscreteTf::fopdt(gain, tau1_s.max(tau2_s), dead_s, step_s);
        }
        let d = dead_samples(dead_s, step_s);
        let (t1, t2) = (tau1_s, tau2_s);
        let (a1, a2) = ((-step_s / t1).exp(), (-step_s / t2).exp());
        let (b1, b2) = if (t1 - t2).abs() <= 1e-9 * t1.max(t2) {
            let a = a1;
            let r = step_s / t1;
            (1.0 - a - r * a, a * a - a + r * a)
        } else {
            (1.0 + (t2 * a2 - t1 * a1) / (t1 - t2), a1 * a2 + (t2 * a1 - t1 * a2) / (t1 - t2))
        };
        DiscreteTf::new(vec![gain * b1, gain * b2], vec![1.0, -(a1 + a2), a1 * a2], d + 1)
    }

    /// Numerator b0, b1, … (after normalisation).
    pub fn num(&self) -> &[f64] {
        &self.num
    }

    /// Denominator 1, a1, … (normalised).
    pub fn den(&self) -> &[f64] {
        &self.den
    }

    /// Pure delay, samples.
    pub fn delay(&self) -> usize {
        self.delay
    }

    /// Steady-state gain G(1) = Σb / Σa; infinite for a pole at q = 1.
    pub fn dc_gain(&self) -> f64 {
        let a: f64 = self.den.iter().sum();
        let b: f64 = self.num.iter().sum();
        if a == 0.0 { f64::INFINITY * b.signum() } else { b / a }
    }

    /// Whether y(k) is independent of u(k): a delay of at least one sample,
    /// or b0 = 0.
    pub fn is_strictly_causal(&self) -> bool {
        self.delay >= 1 || self.num[0] == 0.0
    }

    /// The same model with one sample of delay removed, so that
    /// `g.step(u(k))` equals `g.without_one_delay().step(u(k−1))`. The
    /// simulator uses this to compute outputs from the previous inputs.
    ///
    /// # Panics
    /// If the model is not strictly causal.
    #[track_caller]
    pub fn without_one_delay(&self) -> DiscreteTf {
        assert!(self.is_strictly_causal(), "model has a direct feed-through term");
        if self.delay >= 1 {
            DiscreteTf::new(self.num.clone(), self.den.clone(), self.delay - 1)
        } else {
            let num = if self.num.len() > 1 { self.num[1..].to_vec() } else { vec![0.0] };
            DiscreteTf::new(num, self.den.clone(), 0)
        }
    }

    /// Put the state at the steady state of a constant input `u0`
    /// (y = G(1)·u0). For a pole at q = 1 the output starts at zero.
    pub fn reset(&mut self, u0: f64) {
        let g = self.dc_gain();
        let y0 = if g.is_finite() { g * u0 } else { 0.0 };
        self.u.iter_mut().for_each(|u| *u = u0);
        self.y.iter_mut().for_each(|y| *y = y0);
    }

    /// Advance one sample: take u(k), return y(k).
    pub fn step(&mut self, u: f64) -> f64 {
        self.u.pop_back();
        self.u.push_front(u);
        let mut y = 0.0;
        for (i, b) in self.num.iter().enumerate() {
            y += b * self.u[self.delay + i];
        }
        for (j, a) in self.den.iter().enumerate().skip(1) {
            y -= a * self.y[j - 1];
        }
        if !self.y.is_empty() {
            self.y.pop_back();
            self.y.push_front(y);
        }
        y
    }
}

/// Whether all roots of den(q⁻¹) = 1 + a₁q⁻¹ + … + aₘq⁻ᵐ (the poles) lie
/// strictly inside the unit circle: the Schur–Cohn step-down recursion
/// kₘ = aₘ, aᵢ ← (aᵢ − kₘ aₘ₋ᵢ)/(1 − kₘ²), stable iff every |kₘ| < 1.
/// `den[0]` must be non-zero; a non-finite coefficient is unstable.
pub fn is_stable(den: &[f64]) -> bool {
    let Some(&d0) = den.first() else { return true };
    if d0 == 0.0 || den.iter().any(|c| !c.is_finite()) {
        return false;
    }
    let mut a: Vec<f64> = den.iter().map(|c| c / d0).collect();
    while a.last() == Some(&0.0) && a.len() > 1 {
        a.pop();
    }
    while a.len() > 1 {
        let m = a.len() - 1;
        let k = a[m];
        if k.abs() >= 1.0 {
            return false;
        }
        let next: Vec<f64> = (0..m).map(|i| (a[i] - k * a[m - i]) / (1.0 - k * k)).collect();
        a = next;
    }
    true
}

/// d = round(θ/T), the dead time in whole simulation steps.
pub fn dead_samples(dead_s: f64, step_s: f64) -> usize {
    (dead_s / step_s).round() as usize
}

#[track_caller]
fn check_times(tau_s: f64, dead_s: f64, step_s: f64) {
    assert!(step_s.is_finite() && step_s > 0.0, "step must be positive, got {step_s}");
    assert!(tau_s.is_finite() && tau_s >= 0.0, "time constant must be ≥ 0, got {tau_s}");
    assert!(dead_s.is_finite() && dead_s >= 0.0, "dead time must be ≥ 0, got {dead_s}");
}

#[cfg(test)]
mod tests {
    use super::*;

    fn step_response(g: &mut DiscreteTf, n: usize) -> Vec<f64> {
        (0..n).map(|_| g.step(1.0)).collect()
    }

    #[test]
    fn fopdt_matches_continuous_step_response_at_samples() {
        let (k, tau, theta, t) = (1.5, 7.0, 2.0, 0.5);
        let mut g = DiscreteTf::fopdt(k, tau, theta, t);
        let y = step_response(&mut g, 100);
        for (i, yi) in y.iter().enumerate() {
            // ZOH: input applied at sample 0, y(i) is the continuous response at t = i·T.
            let tc = i as f64 * t - theta;
            let exact = if tc <= 0.0 { 0.0 } else { k * (1.0 - (-tc / tau).exp()) };
            assert!((yi - exact).abs() < 1e-12, "sample {i}: {yi} vs {exact}");
        }
        assert!((g.dc_gain() - k).abs() < 1e-12);
    }

    #[test]
    fn sopdt_matches_continuous_step_response_at_samples() {
        for (t1, t2) in [(5.0, 2.0), (3.0, 3.0)] {
            let (k, theta, t) = (-0.8, 1.0, 1.0);
            let mut g = DiscreteTf::sopdt(k, t1, t2, theta, t);
            let y = step_response(&mut g, 60);
            for (i, yi) in y.iter().enumerate() {
                let tc = i as f64 * t - theta;
                let exact = if tc <= 0.0 {
                    0.0
                } else if t1 == t2 {
                    k * (1.0 - (1.0 + tc / t1) * (-tc / t1).exp())
                } else {
                    k * (1.0 - (t1 * (-tc / t1).exp() - t2 * (-tc / t2).exp()) / (t1 - t2))
                };
                assert!((yi - exact).abs() < 1e-12, "τ=({t1},{t2}) sample {i}: {yi} vs {exact}");
            }
        }
    }

    #[test]
    fn dead_time_rounds_to_whole_steps() {
        assert_eq!(DiscreteTf::fopdt(1.0, 5.0, 2.4, 1.0).delay(), 3);
        assert_eq!(DiscreteTf::fopdt(1.0, 5.0, 2.6, 1.0).delay(), 4);
        assert_eq!(DiscreteTf::fopdt(1.0, 0.0, 0.0, 1.0).delay(), 1);
    }

    #[test]
    fn reset_starts_at_steady_state_and_shift_removes_one_delay() {
        let g = DiscreteTf::sopdt(2.0, 4.0, 1.0, 3.0, 1.0);
        let mut a = g.clone();
        a.reset(3.0);
        assert!((a.step(3.0) - 6.0).abs() < 1e-12);
        let mut b = g.without_one_delay();
        let mut c = g.clone();
        let u: Vec<f64> = (0..30).map(|i| ((i * 7) % 5) as f64).collect();
        let mut prev = 0.0;
        for &ui in &u {
            let yc = c.step(ui);
            let yb = b.step(prev);
            prev = ui;
            assert!((yc - yb).abs() < 1e-12);
        }
    }

    #[test]
    fn stability_of_denominators() {
        assert!(is_stable(&[1.0]));
        assert!(is_stable(&[1.0, -0.9]));
        assert!(!is_stable(&[1.0, -1.0]));
        assert!(!is_stable(&[1.0, 1.2]));
        // (1 − 0.5q⁻¹)(1 − 0.8q⁻¹) stable; (1 − 0.5q⁻¹)(1 − 1.1q⁻¹) not.
        assert!(is_stable(&[1.0, -1.3, 0.4]));
        assert!(!is_stable(&[1.0, -1.6, 0.55]));
        // Complex pair of modulus 0.95 and 1.05.
        assert!(is_stable(&[1.0, -1.0, 0.95 * 0.95]));
        assert!(!is_stable(&[1.0, -1.0, 1.05 * 1.05]));
        assert!(is_stable(DiscreteTf::sopdt(1.0, 30.0, 5.0, 0.0, 1.0).den()));
    }

    #[test]
    fn difference_equation_with_feedthrough() {
        // y(k) = 0.5 u(k) + 0.5 y(k-1)
        let mut g = DiscreteTf::new(vec![1.0], vec![2.0, -1.0], 0);
        assert_eq!(g.num(), &[0.5]);
        assert_eq!(g.step(1.0), 0.5);
        assert_eq!(g.step(1.0), 0.75);
        assert!(!g.is_strictly_causal());
    }
}
