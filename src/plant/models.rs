//! The mathematics of the plant file's models and controllers: numbers
//! finite and in range, state-space dimensions, poles and stability (the
//! rules below, one for every model type), and the invertibility a noise
//! model needs. Discrete transfer functions are normalised to `den[0] = 1`.
//!
//! **Stability**, one rule ([`poly::discrete_stability`],
//! [`poly::continuous_stability`]): a pole outside the unit circle (Re p > 0
//! in s) is an error; a pole on it (within 1e-9) is legal, an integrator or
//! undamped mode, and a warning for a process model (open-loop simulation
//! drifts), nothing for a noise model or a controller (integrating
//! disturbances, integral action). **Time constants** of `fopdt` and
//! `sopdt` are > 0: a lag without one is a gain, written as a
//! `continuous_tf` with `den = [1]`.

use super::validate::{Warnings, coeffs, err, finite, non_negative, positive};
use super::*;
use crate::model::poly::{self, Stability, c64};

impl Model {
    /// The checks of a `[models.NAME]` entry, with `key` naming it in
    /// errors and warnings (the simulator checks its scenarios' process
    /// models with them); a discrete transfer function is normalised to
    /// `den[0] = 1`.
    ///
    /// # Errors
    /// [`Error::Plant`] naming the key and what is wrong.
    pub fn check(&mut self, key: &str) -> Result<Vec<PlantWarning>> {
        let mut w = Warnings(Vec::new());
        check_model(key, self, &mut w)?;
        Ok(w.0)
    }
}

// ---------------------------------------------------------------- models

/// Checks one model and normalises a discrete TF to `den[0] = 1`.
pub(super) fn check_model(key: &str, model: &mut Model, w: &mut Warnings) -> Result<()> {
    match model {
        Model::DiscreteTf { num, den, delay: _, period_s } => {
            coeffs(&format!("{key}.num"), num, "numerator")?;
            coeffs(&format!("{key}.den"), den, "denominator")?;
            if let Some(p) = period_s {
                positive(&format!("{key}.period_s"), *p, " s")?;
            }
            normalise(&format!("{key}.den"), num, den)?;
            if num.iter().all(|&b| b == 0.0) {
                w.push(format!("{key}.num"), "numerator is all zeros: the model has zero gain; check the coefficients");
            }
            let poles = poly::discrete_poles(den).map_err(|e| roots_err(key, e))?;
            discrete_stability(key, &poles, w)
        }
        Model::ContinuousTf { num, den, dead_s, hold: _ } => {
            let poles = check_rational_s(key, num, den, *dead_s, "a physical G(s) has deg num ≤ deg den")?;
            if num.iter().all(|&b| b == 0.0) {
                w.push(format!("{key}.num"), "numerator is all zeros: the model has zero gain; check the coefficients");
            }
            continuous_stability(key, &poles, w)
        }
        Model::Fopdt { gain, tau_s, dead_s, hold: _ } => {
            check_gain(key, *gain, w)?;
            positive(&format!("{key}.tau_s"), *tau_s, " s")?;
            non_negative(&format!("{key}.dead_s"), *dead_s, " s")
        }
        Model::Sopdt { gain, tau1_s, tau2_s, dead_s, hold: _ } => {
            check_gain(key, *gain, w)?;
            positive(&format!("{key}.tau1_s"), *tau1_s, " s")?;
            positive(&format!("{key}.tau2_s"), *tau2_s, " s")?;
            non_negative(&format!("{key}.dead_s"), *dead_s, " s")
        }
        Model::StateSpace { a, b, c, d, period_s } => {
            check_state_space_dims(key, a, b, c, d.as_deref())?;
            if let Some(p) = period_s {
                positive(&format!("{key}.period_s"), *p, " s")?;
            }
            let poles = poly::state_space_poles(a).map_err(|e| roots_err(key, e))?;
            discrete_stability(key, &poles, w)
        }
    }
}

/// num(s)/den(s) with a dead time: finite, `den[0] ≠ 0`, proper (`why` says
/// why for the error); returns the poles.
fn check_rational_s(key: &str, num: &[f64], den: &[f64], dead_s: f64, why: &str) -> Result<Vec<c64>> {
    coeffs(&format!("{key}.num"), num, "numerator")?;
    coeffs(&format!("{key}.den"), den, "denominator")?;
    non_negative(&format!("{key}.dead_s"), dead_s, " s")?;
    if den[0] == 0.0 {
        return Err(err(format!("{key}.den"), "leading coefficient den[0] is 0; den is in descending powers of s, so drop leading zeros"));
    }
    let deg_den = den.len() - 1;
    let deg_num = num.iter().position(|&b| b != 0.0).map_or(0, |lead| num.len() - 1 - lead);
    if deg_num > deg_den {
        return Err(err(format!("{key}.num"), format!("improper: numerator degree {deg_num} exceeds denominator degree {deg_den}; {why}")));
    }
    poly::roots(den).map_err(|e| roots_err(key, e))
}

/// Zero gain is legal (a placeholder entry) but suspicious: warning.
fn check_gain(key: &str, gain: f64, w: &mut Warnings) -> Result<()> {
    finite(&format!("{key}.gain"), gain)?;
    if gain == 0.0 {
        w.push(format!("{key}.gain"), "gain is 0: the model predicts no effect; give the steady-state gain or remove the model");
    }
    Ok(())
}

/// `den[0] ≠ 0`, then divide num and den by it so den = 1 + a1 q⁻¹ + ….
fn normalise(key: &str, num: &mut [f64], den: &mut [f64]) -> Result<()> {
    let d0 = den[0];
    if d0 == 0.0 {
        return Err(err(
            key,
            "den[0] is 0; den is 1 + a1 q⁻¹ + … and a zero leading coefficient makes the model non-causal; drop leading zeros (put pure delay in `delay`)",
        ));
    }
    if d0 != 1.0 {
        for x in num.iter_mut().chain(den.iter_mut()) {
            *x /= d0;
        }
        for (i, &x) in den.iter().enumerate() {
            finite(&format!("{key}[{i}]"), x)?;
        }
        for &x in num.iter() {
            if !x.is_finite() {
                return Err(err(key, format!("den[0] = {d0} is too small: scaling to den[0] = 1 overflows; rescale the coefficients")));
            }
        }
    }
    Ok(())
}

/// Discrete stability: |p| > 1 + 1e-9 is an error; on the unit circle a
/// warning (integrators are normal for level loops).
fn discrete_stability(key: &str, poles: &[c64], w: &mut Warnings) -> Result<()> {
    match poly::discrete_stability(poles) {
        Stability::Stable => Ok(()),
        Stability::Marginal => {
            let on = poles.iter().filter(|p| (p.norm() - 1.0).abs() <= poly::UNIT_CIRCLE_TOL);
            w.push(
                key,
                format!(
                    "pole(s) on the unit circle at z = {} (integrator or undamped mode): marginally stable — normal for level loops, but open-loop simulation (Eq. 7.2) drifts with any input bias",
                    list_poles(on)
                ),
            );
            Ok(())
        }
        Stability::Unstable => {
            let max = poly::max_modulus(poles);
            let out = poles.iter().filter(|p| p.norm() > 1.0 + poly::UNIT_CIRCLE_TOL);
            Err(err(
                key,
                format!(
                    "unstable: largest pole modulus {max:.4} > 1 (pole(s) at z = {}); check the coefficients' sign convention — den is 1 + a1 q⁻¹ + …, so y(t) = 0.8 y(t−1) + … is den = [1, -0.8]",
                    list_poles(out)
                ),
            ))
        }
    }
}

/// Continuous stability: Re p > 1e-12 is an error; on the imaginary axis a
/// warning.
fn continuous_stability(key: &str, poles: &[c64], w: &mut Warnings) -> Result<()> {
    match poly::continuous_stability(poles) {
        Stability::Stable => Ok(()),
        Stability::Marginal => {
            let on = poles.iter().filter(|p| p.re.abs() <= poly::IMAG_AXIS_TOL);
            w.push(
                key,
                format!(
                    "pole(s) on the imaginary axis at s = {} (integrator or undamped mode): marginally stable — normal for level loops, but open-loop simulation (Eq. 7.2) drifts with any input bias",
                    list_poles(on)
                ),
            );
            Ok(())
        }
        Stability::Unstable => {
            let out = poles.iter().filter(|p| p.re > poly::IMAG_AXIS_TOL);
            Err(err(
                key,
                format!(
                    "unstable: pole(s) at s = {} in the right half-plane (largest real part {:.4}); check the signs — den is in descending powers of s, so τs + 1 is den = [τ, 1]",
                    list_poles(out),
                    poly::max_real(poles)
                ),
            ))
        }
    }
}

/// Rows of equal length, entries finite; returns (rows, cols).
fn matrix_shape(key: &str, what: &str, rows: &[Vec<f64>]) -> Result<(usize, usize)> {
    let cols = rows.first().map_or(0, Vec::len);
    for (r, row) in rows.iter().enumerate() {
        if row.len() != cols {
            return Err(err(
                key,
                format!("row {r} of {what} has {} entries but row 0 has {cols}; every row of {what} must have the same length", row.len()),
            ));
        }
        for (c, &x) in row.iter().enumerate() {
            finite(&format!("{key}[{r}][{c}]"), x)?;
        }
    }
    Ok((rows.len(), cols))
}

/// A n×n (n ≥ 1), B n×m (m ≥ 1), C p×n (p ≥ 1), D p×m.
fn check_state_space_dims(key: &str, a: &[Vec<f64>], b: &[Vec<f64>], c: &[Vec<f64>], d: Option<&[Vec<f64>]>) -> Result<()> {
    let (ka, kb, kc, kd) = (format!("{key}.a"), format!("{key}.b"), format!("{key}.c"), format!("{key}.d"));
    let (n, na) = matrix_shape(&ka, "A", a)?;
    if n == 0 {
        return Err(err(ka, "A is empty; a state-space model needs at least one state (A is n×n, n ≥ 1)"));
    }
    if na != n {
        return Err(err(ka, format!("A is {n}×{na} but must be square (n×n)")));
    }
    let (nb, m) = matrix_shape(&kb, "B", b)?;
    if nb != n {
        return Err(err(kb, format!("B has {nb} rows but A is {n}×{n}; B must be n×m with n = {n}")));
    }
    if m == 0 {
        return Err(err(kb, format!("B has no columns; B must be {n}×m with m ≥ 1 inputs")));
    }
    let (p, nc) = matrix_shape(&kc, "C", c)?;
    if p == 0 {
        return Err(err(kc, format!("C is empty; C must be p×{n} with p ≥ 1 outputs")));
    }
    if nc != n {
        return Err(err(kc, format!("C has {nc} columns but A is {n}×{n}; C must be p×n with n = {n}")));
    }
    if let Some(d) = d {
        let (pd, md) = matrix_shape(&kd, "D", d)?;
        if (pd, md) != (p, m) {
            return Err(err(kd, format!("D is {pd}×{md} but must be p×m = {p}×{m} (C has {p} rows, B has {m} columns); omit D for zeros")));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------- controllers

/// PID numbers; a discrete C(q) normalised like a model; a continuous C(s)
/// proper; a state space of one input and one output. Integral action puts
/// a pole at z = 1 (s = 0), which is expected (no warning); only a pole
/// outside the unit circle (in the right half-plane) is an error.
/// `ti_s = 0` means no integral action and is normalised to `None`.
pub(super) fn check_controller(key: &str, ctl: &mut Controller) -> Result<()> {
    // Marginal poles are integral action: their warnings are dropped.
    let mut integral = Warnings(Vec::new());
    match ctl {
        Controller::Pid { kc, ti_s, td_s } => {
            finite(&format!("{key}.kc"), *kc)?;
            if *kc == 0.0 {
                return Err(err(
                    format!("{key}.kc"),
                    "kc is 0; a PID needs a non-zero gain (its sign gives the action: positive = reverse acting)",
                ));
            }
            if let Some(ti) = *ti_s {
                let k = format!("{key}.ti_s");
                finite(&k, ti)?;
                if ti < 0.0 {
                    return Err(err(k, format!("must be > 0 s, found {ti}; omit ti_s (or write 0) for no integral action")));
                }
                if ti == 0.0 {
                    *ti_s = None;
                }
            }
            non_negative(&format!("{key}.td_s"), *td_s, " s")
        }
        Controller::DiscreteTf { num, den } => {
            coeffs(&format!("{key}.num"), num, "numerator")?;
            coeffs(&format!("{key}.den"), den, "denominator")?;
            normalise(&format!("{key}.den"), num, den)?;
            let poles = poly::discrete_poles(den).map_err(|e| roots_err(key, e))?;
            controller_stability(key, &poles)
        }
        Controller::ContinuousTf { num, den, dead_s, hold: _ } => {
            let why = "a controller C(s) must be proper: add a filter pole (a PD as Kc(1 + Td s/(Td/N s + 1)))";
            let poles = check_rational_s(key, num, den, *dead_s, why)?;
            continuous_stability(key, &poles, &mut integral)
        }
        Controller::StateSpace { a, b, c, d, period_s } => {
            check_state_space_dims(key, a, b, c, d.as_deref())?;
            siso_controller(key, b, c)?;
            if let Some(p) = period_s {
                positive(&format!("{key}.period_s"), *p, " s")?;
            }
            let poles = poly::state_space_poles(a).map_err(|e| roots_err(key, e))?;
            controller_stability(key, &poles)
        }
        Controller::ContinuousStateSpace { a, b, c, d, hold: _ } => {
            check_state_space_dims(key, a, b, c, d.as_deref())?;
            siso_controller(key, b, c)?;
            let poles = poly::state_space_poles(a).map_err(|e| roots_err(key, e))?;
            continuous_stability(key, &poles, &mut integral)
        }
    }
}

/// A discrete controller's poles: |p| > 1 + 1e-9 is an error.
fn controller_stability(key: &str, poles: &[c64]) -> Result<()> {
    if poly::discrete_stability(poles) == Stability::Unstable {
        let max = poly::max_modulus(poles);
        let out = poles.iter().filter(|p| p.norm() > 1.0 + poly::UNIT_CIRCLE_TOL);
        return Err(err(
            key,
            format!(
                "unstable controller: largest pole modulus {max:.4} > 1 (z = {}); integral action gives a pole at exactly 1, anything outside the unit circle is a sign or coefficient error — den is 1 + a1 q⁻¹ + …",
                list_poles(out)
            ),
        ));
    }
    Ok(())
}

/// A controller maps the loop's error to its op: one input, one output.
fn siso_controller(key: &str, b: &[Vec<f64>], c: &[Vec<f64>]) -> Result<()> {
    let (m, p) = (b[0].len(), c.len());
    if (m, p) != (1, 1) {
        return Err(err(
            key,
            format!("the controller has {m} inputs and {p} outputs; a loop's controller maps its error to its op: B is n×1, C 1×n"),
        ));
    }
    Ok(())
}

/// N(q) must be stable (poles on the unit circle allowed: integrating
/// disturbances) and minimum phase with N(∞) ≠ 0, because the 1-step
/// predictor ŷ(t+1|t) = N⁻¹G u + (1 − N⁻¹) y (Eq. 7.3) and the k-step one with
/// W_k = N̄_k N⁻¹ (Eq. 7.6) need a causal, stable N⁻¹: zeros strictly inside
/// the unit circle (|z| < 1 − 1e-9), no delay, b0 ≠ 0 (D ≠ 0 in state space).
pub(super) fn check_noise_model(key: &str, model: &Model) -> Result<()> {
    let why = "the predictor of Eqs. 7.3/7.6 needs N⁻¹(q)";
    let zeros = match model {
        Model::DiscreteTf { num, delay, .. } => {
            if *delay > 0 {
                return Err(err(
                    format!("{key}.delay"),
                    format!("noise model has delay {delay}; {why}, so N must have no delay — set delay = 0"),
                ));
            }
            if num[0] == 0.0 {
                return Err(err(
                    format!("{key}.num"),
                    format!("noise model has num[0] = 0 (a delay), so N⁻¹ is not causal; {why} — make num[0] non-zero (usually 1)"),
                ));
            }
            poly::discrete_zeros(num).map_err(|e| roots_err(key, e))?
        }
        Model::StateSpace { a, b, c, d, .. } => {
            let d0 = d.as_ref().map_or(0.0, |d| d[0][0]);
            if d0 == 0.0 {
                return Err(err(
                    format!("{key}.d"),
                    format!("noise model has D = 0, so N⁻¹ is not causal; {why} — give a non-zero D (usually [[1.0]])"),
                ));
            }
            // Zeros of a SISO (A, b, c, d) are the eigenvalues of A − b c / d.
            let n = a.len();
            let az: Vec<Vec<f64>> = (0..n).map(|i| (0..n).map(|j| a[i][j] - b[i][0] * c[0][j] / d0).collect()).collect();
            poly::eigenvalues(&az).map_err(|e| roots_err(key, e))?
        }
        _ => {
            return Err(err(key, format!("noise model must be discrete (discrete_tf or state_space); {why}, defined in q")));
        }
    };
    let bad: Vec<&c64> = zeros.iter().filter(|z| z.norm() >= 1.0 - poly::UNIT_CIRCLE_TOL).collect();
    if !bad.is_empty() {
        return Err(err(
            key,
            format!(
                "noise model is not minimum phase: zero(s) at z = {} (largest modulus {:.4}) on or outside the unit circle; {why} to be stable — reflect the zeros inside (same spectrum) or re-identify N",
                list_poles(bad),
                poly::max_modulus(&zeros)
            ),
        ));
    }
    Ok(())
}

fn fmt_c(z: c64) -> String {
    // Rounding residue (a real part of 1e-17 beside ±1i) is shown as 0.
    let tiny = 1e-12 * z.norm();
    let zero_if_tiny = |x: f64| if x.abs() <= tiny { 0.0 } else { x };
    let (re, im) = (clean(zero_if_tiny(z.re)), clean(zero_if_tiny(z.im)));
    if im == 0.0 { format!("{re}") } else { format!("{re}±{}i", im.abs()) }
}

/// Round to 6 significant digits for messages.
fn clean(x: f64) -> f64 {
    if x == 0.0 {
        return 0.0; // also −0 → 0
    }
    if !x.is_finite() {
        return x;
    }
    let p = 10f64.powi(5 - x.abs().log10().floor() as i32);
    (x * p).round() / p
}

/// Distinct values, conjugate pairs once, for messages.
fn list_poles<'a>(z: impl IntoIterator<Item = &'a c64>) -> String {
    let mut out: Vec<String> = Vec::new();
    for p in z {
        let s = fmt_c(*p);
        if !out.contains(&s) {
            out.push(s);
        }
    }
    out.join(", ")
}

fn roots_err(key: &str, e: poly::RootsError) -> Error {
    err(key, format!("cannot compute poles/zeros ({e}); check the coefficients for extreme values"))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Plant> {
        Plant::parse(s)
    }

    fn key_detail(r: Result<Plant>) -> (String, String) {
        match r {
            Err(Error::Plant { key, detail }) => (key, detail),
            other => panic!("expected Error::Plant, got {other:?}"),
        }
    }

    #[test]
    fn clean_rounds_for_messages() {
        assert_eq!(clean(1.2500000000001), 1.25);
        assert_eq!(fmt_c(c64::new(0.6, -0.8)), "0.6±0.8i");
        assert_eq!(fmt_c(c64::new(2e-17, 1.0)), "0±1i");
    }

    #[test]
    fn pid_ti_zero_means_none() {
        let p = parse("[controllers.C]\ntype = \"pid\"\nkc = 1.0\nti_s = 0\n").unwrap();
        assert_eq!(p.file.controllers["C"], Controller::Pid { kc: 1.0, ti_s: None, td_s: 0.0 });
    }

    #[test]
    fn controller_integral_action_is_fine() {
        // PI in velocity form: (1.2 − q⁻¹)/(1 − q⁻¹), pole at 1, no warning.
        let p = parse("[controllers.C]\ntype = \"discrete_tf\"\nnum = [1.2, -1.0]\nden = [1.0, -1.0]\n").unwrap();
        assert!(p.warnings.is_empty());
        let (k, d) = key_detail(parse("[controllers.C]\ntype = \"discrete_tf\"\nnum = [1.0]\nden = [1.0, -1.1]\n"));
        assert_eq!(k, "controllers.C");
        assert!(d.contains("1.1000"), "{d}");
    }

    #[test]
    fn state_space_noise_model_zeros() {
        // N = 1 + 2/(z − 0.5): zero at z = 0.5 − 2 = −1.5.
        let base = |d: f64| {
            format!(
                "[[loops]]\nname = \"L\"\npv = \"p\"\nop = \"o\"\nnoise_model = \"N\"\n[models.N]\ntype = \"state_space\"\na = [[0.5]]\nb = [[1.0]]\nc = [[2.0]]\nd = [[{d}]]\n"
            )
        };
        let (k, d) = key_detail(parse(&base(1.0)));
        assert_eq!(k, "models.N");
        assert!(d.contains("not minimum phase") && d.contains("1.5000"), "{d}");
        // d = 4: zero at 0.5 − 0.5 = 0.
        assert!(parse(&base(4.0)).is_ok());
    }
}
