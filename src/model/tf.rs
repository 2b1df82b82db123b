//! Discrete transfer functions in the backward shift q⁻¹, as values: algebra
//! (series, parallel, feedback), frequency response and filtering of whole
//! signals. The stateful sample-by-sample form is a
//! [`Filter`]; [`Tf::filter_state`] gives one.
//!
//! ```text
//! G(q) = q^{-d} (b0 + b1 q⁻¹ + … + bn q⁻ⁿ) / (1 + a1 q⁻¹ + … + am q⁻ᵐ)
//! ```
//!
//! The delay d is kept apart from the numerator so that a pure delay of 30
//! samples does not become 30 leading zeros; every operation keeps the
//! numerator's first coefficient non-zero (leading zeros move into d) and the
//! denominator monic.
//!
//! ```
//! use forensics::model::tf::Tf;
//! // Closed loop of §5.6: G = q⁻⁴ 0.33/(1 − 0.67 q⁻¹), C = (0.7 − 0.47 q⁻¹)/(0.33 − 0.10 q⁻¹ − 0.23 q⁻⁴).
//! let g = Tf::new(vec![0.33], vec![1.0, -0.67], 4).unwrap();
//! let c = Tf::new(vec![0.7, -0.47], vec![0.33, -0.10, 0.0, 0.0, -0.23], 0).unwrap();
//! let s = Tf::sensitivity(&g, &c);
//! // S is monic (S(∞) = 1 since G is strictly causal) and S(1) = 0: integral action.
//! assert!((s.num()[0] - 1.0).abs() < 1e-12 && s.delay() == 0);
//! assert!(s.dc_gain().abs() < 1e-12);
//! ```

use crate::error::{Error, Result};
use crate::model::filter::Filter;
use crate::model::poly::{self, Stability, c64};

/// A discrete rational transfer function q^{-d} B(q⁻¹)/A(q⁻¹), A monic.
#[derive(Debug, Clone, PartialEq)]
pub struct Tf {
    num: Vec<f64>,
    den: Vec<f64>,
    delay: usize,
}

impl Tf {
    /// From coefficients in q⁻¹. The denominator is normalised to `den[0] = 1`;
    /// leading zeros of `num` move into the delay, trailing zeros are dropped.
    ///
    /// # Errors
    /// [`Error::BadOption`] if a coefficient is not finite, `den` is empty or
    /// `den[0]` is zero.
    pub fn new(num: Vec<f64>, den: Vec<f64>, delay: usize) -> Result<Tf> {
        let bad = |detail: String| Error::BadOption { option: "transfer function", detail };
        if den.is_empty() || den[0] == 0.0 {
            return Err(bad(format!("denominator {den:?} must start with a non-zero coefficient")));
        }
        if let Some(c) = num.iter().chain(&den).find(|c| !c.is_finite()) {
            return Err(bad(format!("coefficient {c} is not finite")));
        }
        Ok(Tf::normalised(num, den, delay))
    }

    /// A static gain.
    pub fn gain(k: f64) -> Tf {
        Tf::normalised(vec![k], vec![1.0], 0)
    }

    /// The pure delay q^{-d}.
    pub fn delay_only(d: usize) -> Tf {
        Tf::normalised(vec![1.0], vec![1.0], d)
    }

    /// Internal constructor for coefficients known to be finite with a
    /// non-zero `den[0]`.
    fn normalised(mut num: Vec<f64>, mut den: Vec<f64>, mut delay: usize) -> Tf {
        let d0 = den[0];
        if d0 != 1.0 {
            num.iter_mut().for_each(|b| *b /= d0);
            den.iter_mut().for_each(|a| *a /= d0);
        }
        trim_trailing(&mut den);
        let lead = num.iter().position(|&b| b != 0.0);
        match lead {
            None => return Tf { num: vec![0.0], den: vec![1.0], delay: 0 },
            Some(l) => {
                num.drain(..l);
                delay += l;
            }
        }
        trim_trailing(&mut num);
        Tf { num, den, delay }
    }

    /// Numerator b0, b1, … (b0 ≠ 0 unless the function is zero).
    pub fn num(&self) -> &[f64] {
        &self.num
    }

    /// Monic denominator 1, a1, ….
    pub fn den(&self) -> &[f64] {
        &self.den
    }

    /// Pure delay d in samples.
    pub fn delay(&self) -> usize {
        self.delay
    }

    /// True for G = 0.
    pub fn is_zero(&self) -> bool {
        self.num == [0.0]
    }

    /// The numerator with the delay written out: q^{-d} B as one polynomial.
    pub fn full_num(&self) -> Vec<f64> {
        let mut v = vec![0.0; self.delay];
        v.extend_from_slice(&self.num);
        v
    }

    /// G evaluated at a point z of the complex plane (q = z).
    pub fn eval(&self, z: c64) -> c64 {
        let zi = z.inv();
        let b = horner(&self.num, zi);
        let a = horner(&self.den, zi);
        b / a * zi.powi(self.delay as i32)
    }

    /// Frequency response G(e^{jω}) at ω in radians per sample.
    pub fn freq_response(&self, omega: f64) -> c64 {
        self.eval(c64::new(omega.cos(), omega.sin()))
    }

    /// Frequency response on a grid of ω (radians per sample).
    pub fn freq_response_on(&self, omegas: &[f64]) -> Vec<c64> {
        omegas.iter().map(|&w| self.freq_response(w)).collect()
    }

    /// Steady-state gain G(1); infinite for an integrator.
    pub fn dc_gain(&self) -> f64 {
        let b: f64 = self.num.iter().sum();
        let a: f64 = self.den.iter().sum();
        b / a
    }

    /// Poles (roots of the denominator in z).
    ///
    /// # Errors
    /// [`Error::BadOption`] if the eigenvalue iteration fails.
    pub fn poles(&self) -> Result<Vec<c64>> {
        poly::discrete_poles(&self.den).map_err(|e| Error::BadOption { option: "transfer function", detail: format!("poles: {e}") })
    }

    /// Zeros of the numerator B (the delay's zeros at the origin excluded).
    ///
    /// # Errors
    /// As [`Tf::poles`].
    pub fn zeros(&self) -> Result<Vec<c64>> {
        poly::discrete_zeros(&self.num).map_err(|e| Error::BadOption { option: "transfer function", detail: format!("zeros: {e}") })
    }

    /// Stability from the poles.
    ///
    /// # Errors
    /// As [`Tf::poles`].
    pub fn stability(&self) -> Result<Stability> {
        Ok(poly::discrete_stability(&self.poles()?))
    }

    /// Largest pole modulus (0 for an FIR model).
    ///
    /// # Errors
    /// As [`Tf::poles`].
    pub fn spectral_radius(&self) -> Result<f64> {
        Ok(poly::max_modulus(&self.poles()?))
    }

    /// Series connection G·H.
    pub fn series(&self, other: &Tf) -> Tf {
        Tf::normalised(polymul(&self.num, &other.num), polymul(&self.den, &other.den), self.delay + other.delay)
    }

    /// Parallel connection G + H.
    pub fn parallel(&self, other: &Tf) -> Tf {
        self.add_scaled(other, 1.0)
    }

    /// G − H.
    pub fn minus(&self, other: &Tf) -> Tf {
        self.add_scaled(other, -1.0)
    }

    fn add_scaled(&self, other: &Tf, k: f64) -> Tf {
        if self.den == other.den {
            // Common denominator: avoids squaring it (and doubling its poles).
            let d = self.delay.min(other.delay);
            let a = shifted(&self.num, self.delay - d);
            let b: Vec<f64> = shifted(&other.num, other.delay - d).into_iter().map(|x| k * x).collect();
            return Tf::normalised(polyadd(&a, &b), self.den.clone(), d);
        }
        let d = self.delay.min(other.delay);
        let a = shifted(&polymul(&self.num, &other.den), self.delay - d);
        let b: Vec<f64> = shifted(&polymul(&other.num, &self.den), other.delay - d).into_iter().map(|x| k * x).collect();
        Tf::normalised(polyadd(&a, &b), polymul(&self.den, &other.den), d)
    }

    /// Scalar multiple k·G.
    pub fn scaled(&self, k: f64) -> Tf {
        Tf::normalised(self.num.iter().map(|b| k * b).collect(), self.den.clone(), self.delay)
    }

    /// 1 + G·H written over the common denominator: returns (numerator,
    /// denominator) of 1 + GH, both without delay.
    fn one_plus_loop(g: &Tf, h: &Tf) -> (Vec<f64>, Vec<f64>) {
        let aa = polymul(&g.den, &h.den);
        let bb = shifted(&polymul(&g.num, &h.num), g.delay + h.delay);
        (polyadd(&aa, &bb), aa)
    }

    /// Sensitivity S = 1/(1 + G C) (§5.3, Eq. 6.2 with Ĝ).
    pub fn sensitivity(g: &Tf, c: &Tf) -> Tf {
        let (num_1gc, den_1gc) = Tf::one_plus_loop(g, c);
        Tf::checked_ratio(den_1gc, num_1gc, 0)
    }

    /// Complementary sensitivity T = G C/(1 + G C) (Eq. 6.3).
    pub fn complementary_sensitivity(g: &Tf, c: &Tf) -> Tf {
        let (num_1gc, _) = Tf::one_plus_loop(g, c);
        Tf::checked_ratio(polymul(&g.num, &c.num), num_1gc, g.delay + c.delay)
    }

    /// The IMC controller Q = C/(1 + Ĝ C) (Eq. 6.5).
    pub fn imc_controller(g: &Tf, c: &Tf) -> Tf {
        let (num_1gc, _) = Tf::one_plus_loop(g, c);
        // C (A_g A_c)/(A_c (A_g A_c + q^{-d} B_g B_c)) = B_c A_g q^{-dc}/(A_g A_c + …).
        Tf::checked_ratio(polymul(&c.num, &g.den), num_1gc, c.delay)
    }

    /// Negative feedback G/(1 + G H).
    pub fn feedback(&self, h: &Tf) -> Tf {
        let (num_1gh, _) = Tf::one_plus_loop(self, h);
        Tf::checked_ratio(polymul(&self.num, &h.den), num_1gh, self.delay)
    }

    /// num/den where den may start with a zero coefficient (an algebraic
    /// loop: G(∞)C(∞) = −1). Then the leading zero is divided out as a
    /// forward shift, which the caller cannot realise; we keep the ratio of
    /// the first non-zero coefficients so the frequency response is still
    /// right, and shift the numerator accordingly.
    fn checked_ratio(num: Vec<f64>, den: Vec<f64>, delay: usize) -> Tf {
        let lead = den.iter().position(|&a| a.abs() > 0.0).unwrap_or(0);
        let den = den[lead..].to_vec();
        if den.is_empty() {
            return Tf::gain(0.0);
        }
        // Dividing by q^{-lead}: the numerator advances by `lead` samples.
        let (num, delay) = if delay >= lead {
            (num, delay - lead)
        } else {
            let drop = lead - delay;
            (num.into_iter().skip(drop).collect::<Vec<_>>(), 0)
        };
        if num.is_empty() {
            return Tf::gain(0.0);
        }
        Tf::normalised(num, den, delay)
    }

    /// The inverse 1/G when it is causal (b0 ≠ 0 and no delay).
    ///
    /// # Errors
    /// [`Error::BadOption`] when G has a delay or is zero: its inverse would
    /// need future samples.
    pub fn inverse(&self) -> Result<Tf> {
        if self.delay > 0 || self.is_zero() {
            return Err(Error::BadOption {
                option: "transfer function",
                detail: format!("1/G is not causal: G has a delay of {} samples or is zero", self.delay),
            });
        }
        Ok(Tf::normalised(self.den.clone(), self.num.clone(), 0))
    }

    /// y = G u from zero initial conditions (u before the first sample is 0).
    pub fn filter(&self, u: &[f64]) -> Vec<f64> {
        self.filter_from(u, &[])
    }

    /// Samples of output history the recursion reaches back to before every
    /// term of it lies inside the record: max(d + nb − 1, na − 1).
    pub fn history_len(&self) -> usize {
        (self.delay + self.num.len() - 1).max(self.den.len() - 1)
    }

    /// y = G u continuing from a known start: the first `start.len()` outputs
    /// are `start` (a record's own values) and the recursion carries on from
    /// them, with u before the first sample taken as 0. With
    /// [`Tf::history_len`] samples of a record that G produced, the result
    /// is that record: the filter's state, an integrator's included, is the
    /// record's, not rest.
    pub fn filter_from(&self, u: &[f64], start: &[f64]) -> Vec<f64> {
        let (b, a, d) = (&self.num, &self.den, self.delay);
        let mut y = vec![0.0; u.len()];
        let given = start.len().min(u.len());
        y[..given].copy_from_slice(&start[..given]);
        // Past the first d + len(b) and len(a) samples every term exists: a
        // loop without the bounds checks, summing in the same order (so the
        // result is bit-identical), is several times faster; this filter runs
        // over every sample of every loop and CV.
        let warm = (d + b.len()).max(a.len()).min(u.len()).max(given);
        for k in given..warm {
            let mut acc = 0.0;
            for (i, bi) in b.iter().enumerate() {
                if let Some(j) = k.checked_sub(d + i) {
                    acc += bi * u[j];
                }
            }
            for (j, aj) in a.iter().enumerate().skip(1) {
                if let Some(l) = k.checked_sub(j) {
                    acc -= aj * y[l];
                }
            }
            y[k] = acc;
        }
        let a1 = a.get(1..).unwrap_or(&[]);
        for k in warm..u.len() {
            let mut acc = 0.0;
            let us = &u[k + 1 - d - b.len()..k + 1 - d];
            for (bi, uj) in b.iter().zip(us.iter().rev()) {
                acc += bi * uj;
            }
            let ys = &y[k - a1.len()..k];
            for (aj, yl) in a1.iter().zip(ys.iter().rev()) {
                acc -= aj * yl;
            }
            y[k] = acc;
        }
        y
    }

    /// The first `n` impulse-response coefficients g0, g1, ….
    pub fn impulse(&self, n: usize) -> Vec<f64> {
        let mut u = vec![0.0; n];
        if n > 0 {
            u[0] = 1.0;
        }
        self.filter(&u)
    }

    /// The first `n` samples of the unit-step response.
    pub fn step(&self, n: usize) -> Vec<f64> {
        self.filter(&vec![1.0; n])
    }

    /// The stateful form, at rest, for sample-by-sample filtering.
    pub fn filter_state(&self) -> Filter {
        Filter::new(self.clone())
    }

    /// Whether y(k) is independent of u(k): a delay of at least one sample
    /// (or G = 0).
    pub fn is_strictly_causal(&self) -> bool {
        self.delay >= 1 || self.is_zero()
    }

    /// q·G, the same model one sample earlier: `g.without_one_delay()` fed
    /// u(k−1) gives what `g` gives fed u(k). The simulator computes outputs
    /// from the previous step's inputs this way.
    ///
    /// # Panics
    /// If G is not strictly causal.
    #[track_caller]
    pub fn without_one_delay(&self) -> Tf {
        assert!(self.is_strictly_causal(), "model has a direct feed-through term");
        Tf { delay: self.delay.saturating_sub(1), ..self.clone() }
    }
}

impl std::fmt::Display for Tf {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let p = |c: &[f64]| -> String {
            c.iter().enumerate().map(|(i, v)| if i == 0 { format!("{v}") } else { format!("{v:+} q^-{i}") }).collect::<Vec<_>>().join(" ")
        };
        if self.delay > 0 {
            write!(f, "q^-{} ", self.delay)?;
        }
        write!(f, "({}) / ({})", p(&self.num), p(&self.den))
    }
}

fn horner(c: &[f64], x: c64) -> c64 {
    c.iter().rev().fold(c64::new(0.0, 0.0), |acc, &ci| acc * x + c64::new(ci, 0.0))
}

/// Product of two polynomials in q⁻¹.
pub fn polymul(a: &[f64], b: &[f64]) -> Vec<f64> {
    if a.is_empty() || b.is_empty() {
        return Vec::new();
    }
    let mut out = vec![0.0; a.len() + b.len() - 1];
    for (i, ai) in a.iter().enumerate() {
        for (j, bj) in b.iter().enumerate() {
            out[i + j] += ai * bj;
        }
    }
    out
}

/// Sum of two polynomials in q⁻¹.
pub fn polyadd(a: &[f64], b: &[f64]) -> Vec<f64> {
    let mut out = vec![0.0; a.len().max(b.len())];
    for (i, v) in a.iter().enumerate() {
        out[i] += v;
    }
    for (i, v) in b.iter().enumerate() {
        out[i] += v;
    }
    out
}

fn shifted(c: &[f64], by: usize) -> Vec<f64> {
    let mut v = vec![0.0; by];
    v.extend_from_slice(c);
    v
}

fn trim_trailing(c: &mut Vec<f64>) {
    while c.len() > 1 && *c.last().unwrap() == 0.0 {
        c.pop();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: c64, b: c64) -> bool {
        (a - b).norm() <= 1e-10 * (1.0 + b.norm())
    }

    fn sample_g() -> Tf {
        Tf::new(vec![0.33], vec![1.0, -0.67], 4).unwrap()
    }

    fn sample_c() -> Tf {
        Tf::new(vec![0.7, -0.47], vec![0.33, -0.10, 0.0, 0.0, -0.23], 0).unwrap()
    }

    #[test]
    fn leading_zeros_move_into_the_delay() {
        let g = Tf::new(vec![0.0, 0.0, 2.0, 0.0], vec![2.0, -1.0], 1).unwrap();
        assert_eq!((g.num(), g.den(), g.delay()), (&[1.0][..], &[1.0, -0.5][..], 3));
    }

    #[test]
    fn algebra_matches_pointwise_frequency_response() {
        let (g, c) = (sample_g(), sample_c());
        for &w in &[0.01, 0.3, 1.0, 2.5, 3.1] {
            let (gw, cw) = (g.freq_response(w), c.freq_response(w));
            let one = c64::new(1.0, 0.0);
            assert!(close(g.series(&c).freq_response(w), gw * cw));
            assert!(close(g.parallel(&c).freq_response(w), gw + cw));
            assert!(close(g.minus(&c).freq_response(w), gw - cw));
            assert!(close(Tf::sensitivity(&g, &c).freq_response(w), one / (one + gw * cw)));
            assert!(close(Tf::complementary_sensitivity(&g, &c).freq_response(w), gw * cw / (one + gw * cw)));
            assert!(close(Tf::imc_controller(&g, &c).freq_response(w), cw / (one + gw * cw)));
            assert!(close(g.feedback(&c).freq_response(w), gw / (one + gw * cw)));
        }
    }

    #[test]
    fn s_plus_t_is_one() {
        let (g, c) = (sample_g(), sample_c());
        let sum = Tf::sensitivity(&g, &c).parallel(&Tf::complementary_sensitivity(&g, &c));
        for &w in &[0.05, 0.7, 2.0] {
            assert!(close(sum.freq_response(w), c64::new(1.0, 0.0)));
        }
    }

    #[test]
    fn filter_from_a_record_continues_it_where_filter_from_rest_sits_offset() {
        // The integrating controller C run on e from t = −300: the record
        // from t = 0 on starts with a non-zero integral state.
        let c = sample_c();
        let e: Vec<f64> = (0..600).map(|k| ((k * 7919) % 13) as f64 / 6.0 - 1.0 + if k < 300 { 0.3 } else { 0.0 }).collect();
        let full = c.filter(&e);
        let (e, u) = (&e[300..], &full[300..]);
        let h = c.history_len();
        assert_eq!(h, 4);
        let cont = c.filter_from(e, &u[..h]);
        assert!(cont.iter().zip(u).all(|(a, b)| (a - b).abs() < 1e-9));
        let rest = c.filter(e);
        assert!((rest[299] - u[299]).abs() > 1.0, "from rest {} vs {}", rest[299], u[299]);
    }

    #[test]
    fn filter_agrees_with_the_filter_state_and_the_impulse_response() {
        let g = Tf::new(vec![1.0, 0.5], vec![1.0, -0.9, 0.2], 2).unwrap();
        let u: Vec<f64> = (0..50).map(|k| ((k * 7) % 5) as f64 - 2.0).collect();
        let y = g.filter(&u);
        let mut sim = g.filter_state();
        let ys: Vec<f64> = u.iter().map(|&x| sim.step(x)).collect();
        for (a, b) in y.iter().zip(&ys) {
            assert!((a - b).abs() < 1e-12);
        }
        let h = g.impulse(200);
        let conv: f64 = (0..50).map(|i| h[i] * u[49 - i]).sum();
        assert!((conv - y[49]).abs() < 1e-10);
        assert!((g.step(400)[399] - g.dc_gain()).abs() < 1e-9);
    }

    /// The checked per-sample recursion the fast path replaced.
    fn filter_checked(g: &Tf, u: &[f64]) -> Vec<f64> {
        let mut y = vec![0.0; u.len()];
        for k in 0..u.len() {
            let mut acc = 0.0;
            for (i, bi) in g.num.iter().enumerate() {
                if let Some(j) = k.checked_sub(g.delay + i) {
                    acc += bi * u[j];
                }
            }
            for (j, aj) in g.den.iter().enumerate().skip(1) {
                if let Some(l) = k.checked_sub(j) {
                    acc -= aj * y[l];
                }
            }
            y[k] = acc;
        }
        y
    }

    #[test]
    fn filter_is_bit_identical_to_the_checked_recursion() {
        let u: Vec<f64> = (0..300).map(|k| ((k * 37 % 101) as f64 - 50.0) / 7.0).collect();
        for (num, den, d) in [
            (vec![0.33], vec![1.0, -0.67], 4),
            (vec![1.0, 0.5, -0.2], vec![1.0, -0.9, 0.2], 0),
            (vec![0.1; 9], vec![1.0], 3),
            (vec![0.5], vec![1.0, -0.5, 0.1, 0.02, -0.01], 0),
            (vec![0.2, 0.1], vec![1.0, -0.3], 299),
            (vec![0.2, 0.1], vec![1.0, -0.3], 400),
        ] {
            let g = Tf::new(num, den, d).unwrap();
            for n in [0, 1, 5, 300] {
                let (fast, slow) = (g.filter(&u[..n]), filter_checked(&g, &u[..n]));
                assert!(fast.iter().zip(&slow).all(|(a, b)| a.to_bits() == b.to_bits()), "{g:?} n={n}");
                assert_eq!(fast.len(), n);
            }
        }
    }

    #[test]
    fn inverse_refuses_delays_and_round_trips_otherwise() {
        assert!(sample_g().inverse().is_err());
        let n = Tf::new(vec![1.0, -0.4], vec![1.0, -0.17], 0).unwrap();
        let one = n.series(&n.inverse().unwrap());
        assert!(close(one.freq_response(0.9), c64::new(1.0, 0.0)));
    }

    #[test]
    fn bad_coefficients_are_refused() {
        assert!(Tf::new(vec![1.0], vec![0.0, 1.0], 0).is_err());
        assert!(Tf::new(vec![f64::NAN], vec![1.0], 0).is_err());
        assert!(Tf::new(vec![1.0], vec![], 0).is_err());
    }

    #[test]
    fn closed_loop_of_section_5_6_is_stable() {
        let s = Tf::sensitivity(&sample_g(), &sample_c());
        assert_eq!(s.stability().unwrap(), Stability::Stable);
    }
}
