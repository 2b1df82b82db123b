//! Prediction-error identification (Ljung 1999, §7.2 and §10.2) of the
//! general MISO polynomial model
//!
//! ```text
//! A(q) y(t) = Σᵢ q^{-nkᵢ} Bᵢ(q)/Fᵢ(q) uᵢ(t) + C(q)/D(q) e(t)
//! ```
//!
//! of which ARMAX (F = D = 1), output error (A = C = D = 1) and Box–Jenkins
//! (A = 1) are the cases [`PemOrders::armax`], [`PemOrders::oe`] and
//! [`PemOrders::bj`] build. All of A, C, D, Fᵢ are monic; G = q^{-nkᵢ}Bᵢ/(A Fᵢ),
//! H = C/(A D).
//!
//! **Criterion.** θ̂ minimises V(θ) = (1/n) Σ_{t ≥ t₀} ε(t, θ)² with the
//! one-step prediction error
//! ε = (D/C)(A y − Σᵢ q^{-nkᵢ}(Bᵢ/Fᵢ) uᵢ), all filters started from rest at
//! t = 0 and the sum taken from t₀ = the largest lag in the orders.
//!
//! **Search.** Levenberg–Marquardt on the gradient ψ = −∂ε/∂θ, obtained by
//! filtering (Ljung 1999, §10.3): ∂ε/∂aₖ = (D/C) y(t−k),
//! ∂ε/∂bᵢₖ = −(D/(C Fᵢ)) uᵢ(t−nkᵢ−k), ∂ε/∂fᵢₖ = (D/(C Fᵢ)) wᵢ(t−k) with
//! wᵢ = q^{-nkᵢ}(Bᵢ/Fᵢ)uᵢ, ∂ε/∂cₖ = −(1/C) ε(t−k), ∂ε/∂dₖ = (1/C) v(t−k) with
//! v = A y − Σ wᵢ. Each step solves min ‖J δ + ε‖² + λ‖diag(‖Jⱼ‖) δ‖² as one
//! augmented least-squares problem by QR (Marquardt's scaling), accepts it
//! if V decreases (λ ← λ/10) and otherwise retries with λ ← 10 λ.
//!
//! **Stability projection.** After every step the roots of C, D and Fᵢ with
//! modulus above [`PemOptions::max_root_modulus`] are reflected into the
//! unit circle (z → 1/z̄) and clamped, so the
//! predictor filters 1/C and 1/(C Fᵢ) stay stable. A is not projected: in
//! ARMAX it is the plant denominator and enters the predictor as an FIR
//! filter, so an unstable plant can be identified.
//!
//! **Stopping rule.** The search stops, converged, when an accepted step
//! lowers V by less than [`PemOptions::tolerance`] × V, or when no step
//! lowers V even with λ = 1e10 × ‖J‖ scaling (a stationary point to working
//! precision); it stops unconverged after [`PemOptions::max_iterations`]
//! accepted steps.
//!
//! **Initialisation** (high-order ARX, then reduction; Ljung 1999, §10.4):
//! 1. a high-order ARX(n_h, n_h, nkᵢ) fit gives Ĝᵢ = B_h,ᵢ/A_h and the
//!    innovation estimates ê = A_h y − Σ B_h,ᵢ uᵢ (consistent as n_h grows);
//!    if its regressor is singular (noise-free data, an input exciting few
//!    frequencies) n_h is lowered by a quarter at a time, down to the
//!    model's largest order;
//! 2. ARMAX-like orders (no Fᵢ): A, B, C by the linear regression of y on
//!    −y, uᵢ and ê (Hannan & Rissanen 1982);
//!    with Fᵢ: Bᵢ/Fᵢ by an ARX(nfᵢ, nbᵢ, nkᵢ) fit of the simulated
//!    x̂ᵢ = Ĝᵢ uᵢ on uᵢ (nearly noise-free, so equation error ≈ output error),
//!    then C/D by the Hannan–Rissanen regression of v = y − Σ x̂ᵢ on −v and ê;
//! 3. C, D, Fᵢ projected as above.
//!
//! ```
//! use forensics::model::ident::pem::{PemOptions, PemOrders, fit_pem};
//! use forensics::model::tf::Tf;
//! // Output error y = q⁻¹ 0.5/(1 − 0.8 q⁻¹) u, noise-free: recovered exactly.
//! let u: Vec<f64> = (0..400).map(|t| if (t * 7919) % 13 < 6 { 1.0 } else { -1.0 }).collect();
//! let y = Tf::new(vec![0.5], vec![1.0, -0.8], 1).unwrap().filter(&u);
//! let m = fit_pem(&y, &[&u], &PemOrders::oe(1, 1, 1), &PemOptions::default()).unwrap();
//! assert!((m.f[0][1] + 0.8).abs() < 1e-6 && (m.b[0][0] - 0.5).abs() < 1e-6);
//! assert!(m.converged);
//! ```
//!
//! # References
//! L. Ljung, *System Identification: Theory for the User*, 2nd ed., 1999.
//! E. J. Hannan, J. Rissanen, "Recursive estimation of mixed
//! autoregressive-moving average order", *Biometrika* 69 (1982) 81–94.
//! D. W. Marquardt, "An algorithm for least-squares estimation of nonlinear
//! parameters", *J. SIAM* 11 (1963) 431–441.

use faer::Mat;
use serde::{Deserialize, Serialize};

use super::arx::{ArxOrders, fit_arx_from};
use super::la;
use super::{check_signals, filter, stabilise};
use crate::error::{Error, Result};
use crate::model::tf::{Tf, polymul};

/// Orders of the general model (module docs). Per input: nbᵢ coefficients
/// of Bᵢ (≥ 1), nfᵢ the degree of Fᵢ, nkᵢ the delay.
#[derive(Debug, Clone, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct PemOrders {
    /// Degree of A.
    pub na: usize,
    /// Number of coefficients of each Bᵢ.
    pub nb: Vec<usize>,
    /// Degree of C.
    pub nc: usize,
    /// Degree of D.
    pub nd: usize,
    /// Degree of each Fᵢ.
    pub nf: Vec<usize>,
    /// Delay of each input, samples.
    pub nk: Vec<usize>,
}

impl PemOrders {
    /// SISO ARMAX A y = q^{-nk} B u + C e.
    pub fn armax(na: usize, nb: usize, nc: usize, nk: usize) -> PemOrders {
        PemOrders { na, nb: vec![nb], nc, nd: 0, nf: vec![0], nk: vec![nk] }
    }

    /// SISO output error y = q^{-nk} (B/F) u + e.
    pub fn oe(nb: usize, nf: usize, nk: usize) -> PemOrders {
        PemOrders::oe_miso(vec![nb], vec![nf], vec![nk])
    }

    /// MISO output error y = Σᵢ q^{-nkᵢ} (Bᵢ/Fᵢ) uᵢ + e.
    pub fn oe_miso(nb: Vec<usize>, nf: Vec<usize>, nk: Vec<usize>) -> PemOrders {
        PemOrders { na: 0, nb, nc: 0, nd: 0, nf, nk }
    }

    /// SISO Box–Jenkins y = q^{-nk} (B/F) u + (C/D) e.
    pub fn bj(nb: usize, nc: usize, nd: usize, nf: usize, nk: usize) -> PemOrders {
        PemOrders { na: 0, nb: vec![nb], nc, nd, nf: vec![nf], nk: vec![nk] }
    }

    /// Number of parameters na + Σnbᵢ + Σnfᵢ + nc + nd.
    pub fn n_params(&self) -> usize {
        self.na + self.nb.iter().sum::<usize>() + self.nf.iter().sum::<usize>() + self.nc + self.nd
    }

    /// First sample counted in the loss: the largest lag,
    /// max(na, nc, nd, nfᵢ, nkᵢ + nbᵢ − 1).
    pub fn start(&self) -> usize {
        let inputs = self.nb.iter().zip(&self.nk).map(|(nb, nk)| nk + nb.saturating_sub(1));
        inputs.chain(self.nf.iter().copied()).fold(self.na.max(self.nc).max(self.nd), usize::max)
    }

    /// Check the orders against the number of inputs.
    ///
    /// # Errors
    /// [`Error::BadOption`] unless `nb`, `nf`, `nk` have one entry per input
    /// and every nbᵢ ≥ 1, or if there is nothing to estimate.
    pub fn validate(&self, n_inputs: usize) -> Result<()> {
        let bad = |detail: String| Err(Error::BadOption { option: "ident.orders", detail });
        if self.nb.len() != n_inputs || self.nf.len() != n_inputs || self.nk.len() != n_inputs {
            return bad(format!(
                "{n_inputs} inputs need {n_inputs} nb, nf and nk, got {}, {} and {}",
                self.nb.len(),
                self.nf.len(),
                self.nk.len()
            ));
        }
        if let Some(i) = self.nb.iter().position(|&nb| nb == 0) {
            return bad(format!("nb[{i}] = 0: leave an input without effect out of u instead"));
        }
        if self.n_params() == 0 {
            return bad("every order is 0: nothing to estimate".into());
        }
        Ok(())
    }
}

/// Options of [`fit_pem`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct PemOptions {
    /// Most accepted Levenberg–Marquardt steps. Default: 100.
    pub max_iterations: usize,
    /// Converged when a step lowers V by less than this fraction of V.
    /// Default: 1e-9.
    pub tolerance: f64,
    /// Order n_h of the initial high-order ARX(n_h, n_h, nkᵢ) fit; `None`:
    /// max(20, 2 × the largest order), lowered to fit 10 samples per
    /// parameter. Either way lowered while its regressor is singular.
    /// Default: `None`.
    pub arx_order: Option<usize>,
    /// Roots of C, D, Fᵢ are kept within this modulus (stability
    /// projection). In (0, 1). Default: 0.999.
    pub max_root_modulus: f64,
    /// Initial Marquardt parameter λ (relative to ‖Jⱼ‖²). Default: 1e-3.
    pub initial_lambda: f64,
}

impl Default for PemOptions {
    fn default() -> Self {
        PemOptions { max_iterations: 100, tolerance: 1e-9, arx_order: None, max_root_modulus: 0.999, initial_lambda: 1e-3 }
    }
}

impl PemOptions {
    /// With at most `n` accepted steps.
    pub fn with_max_iterations(mut self, n: usize) -> Self {
        self.max_iterations = n;
        self
    }

    /// With the relative loss decrease below which the search stops.
    pub fn with_tolerance(mut self, tolerance: f64) -> Self {
        self.tolerance = tolerance;
        self
    }

    /// With the order of the initial high-order ARX (`None`: automatic).
    pub fn with_arx_order(mut self, order: Option<usize>) -> Self {
        self.arx_order = order;
        self
    }

    /// With the largest root modulus of C, D, Fᵢ.
    pub fn with_max_root_modulus(mut self, modulus: f64) -> Self {
        self.max_root_modulus = modulus;
        self
    }

    /// With the initial Marquardt parameter.
    pub fn with_initial_lambda(mut self, lambda: f64) -> Self {
        self.initial_lambda = lambda;
        self
    }

    /// Check every field.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        let bad = |option: &'static str, detail: String| Err(Error::BadOption { option, detail });
        if self.max_iterations == 0 {
            return bad("pem.max_iterations", "allow at least 1 iteration".into());
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return bad("pem.tolerance", format!("{} is not a positive number", self.tolerance));
        }
        if self.arx_order == Some(0) {
            return bad("pem.arx_order", "0 is not an ARX order".into());
        }
        if !(self.max_root_modulus > 0.0 && self.max_root_modulus < 1.0) {
            return bad("pem.max_root_modulus", format!("{} is not in (0, 1)", self.max_root_modulus));
        }
        if !(self.initial_lambda.is_finite() && self.initial_lambda > 0.0) {
            return bad("pem.initial_lambda", format!("{} is not a positive number", self.initial_lambda));
        }
        Ok(())
    }
}

/// A model identified by [`fit_pem`]. Every number is finite.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Pem {
    /// A = [1, a₁, …] (monic; just `[1.0]` outside ARMAX).
    pub a: Vec<f64>,
    /// Bᵢ per input.
    pub b: Vec<Vec<f64>>,
    /// C = [1, c₁, …] (monic, roots inside the unit circle).
    pub c: Vec<f64>,
    /// D = [1, d₁, …] (monic, roots inside the unit circle).
    pub d: Vec<f64>,
    /// Fᵢ = [1, fᵢ₁, …] per input (monic, roots inside the unit circle).
    pub f: Vec<Vec<f64>>,
    /// Delay of each input, samples.
    pub nk: Vec<usize>,
    /// Plant models Gᵢ = q^{-nkᵢ} Bᵢ/(A Fᵢ), one per input (not
    /// serialised: the polynomials are).
    #[serde(skip)]
    pub g: Vec<Tf>,
    /// Noise model H = C/(A D), monic (not serialised).
    #[serde(skip)]
    pub h: Tf,
    /// Innovation variance σ̂² = Σε²/(n_used − p).
    pub sigma2: f64,
    /// Loss V = Σε²/n_used at the estimate.
    pub loss: f64,
    /// Loss of the initial (ARX-based) estimate, for comparison.
    pub initial_loss: f64,
    /// Number of prediction errors in the loss.
    pub n_used: usize,
    /// Accepted Levenberg–Marquardt steps.
    pub iterations: usize,
    /// Whether the stopping rule was met before `max_iterations`.
    pub converged: bool,
    /// Standard errors √(σ̂² diag (JᵀJ)⁻¹) in the order of [`Pem::theta`];
    /// `None` when J is rank-deficient at the estimate (over-parameterised,
    /// e.g. a pole–zero cancellation).
    pub std_errors: Option<Vec<f64>>,
}

impl Pem {
    /// θ = [a₁…, b₁₀…, b₂₀…, f₁₁…, f₂₁…, c₁…, d₁…], the order of
    /// [`Pem::std_errors`].
    pub fn theta(&self) -> Vec<f64> {
        Poly { a: self.a.clone(), b: self.b.clone(), c: self.c.clone(), d: self.d.clone(), f: self.f.clone() }.theta()
    }

    /// Number of estimated parameters.
    pub fn n_params(&self) -> usize {
        self.theta().len()
    }

    /// The orders of this model.
    pub fn orders(&self) -> PemOrders {
        PemOrders {
            na: self.a.len() - 1,
            nb: self.b.iter().map(Vec::len).collect(),
            nc: self.c.len() - 1,
            nd: self.d.len() - 1,
            nf: self.f.iter().map(|f| f.len() - 1).collect(),
            nk: self.nk.clone(),
        }
    }

    /// One-step prediction errors ε(t) for t = t₀ … N−1 on (new) data,
    /// filters started from rest at t = 0.
    ///
    /// # Errors
    /// As [`fit_pem`] for the signals.
    pub fn residuals(&self, y: &[f64], u: &[&[f64]]) -> Result<Vec<f64>> {
        let orders = self.orders();
        orders.validate(u.len())?;
        check_signals(y, u)?;
        let p = Poly { a: self.a.clone(), b: self.b.clone(), c: self.c.clone(), d: self.d.clone(), f: self.f.clone() };
        let t0 = orders.start().min(y.len());
        Ok(p.errors(y, u, &self.nk).e[t0..].to_vec())
    }

    /// Akaike's information criterion n ln V + 2p.
    pub fn aic(&self) -> f64 {
        let n = self.n_used as f64;
        n * self.loss.max(f64::MIN_POSITIVE).ln() + 2.0 * self.n_params() as f64
    }

    /// Schwarz's criterion n ln V + p ln n.
    pub fn bic(&self) -> f64 {
        let n = self.n_used as f64;
        n * self.loss.max(f64::MIN_POSITIVE).ln() + self.n_params() as f64 * n.ln()
    }
}

/// Fit the general polynomial model by prediction error (module docs).
///
/// # Errors
/// - [`Error::BadOption`] for bad options or orders, or fewer than 10 p
///   prediction errors after t₀ (p parameters), or too few samples for the
///   initial ARX;
/// - [`Error::BadLayout`] / [`Error::NotNumeric`] for unequal or non-finite
///   signals;
/// - [`Error::Singular`] with the condition number when the initial ARX
///   regressor is rank-deficient (input not persistently exciting).
pub fn fit_pem(y: &[f64], u: &[&[f64]], orders: &PemOrders, opts: &PemOptions) -> Result<Pem> {
    opts.validate()?;
    orders.validate(u.len())?;
    check_signals(y, u)?;
    let p = orders.n_params();
    let t0 = orders.start();
    let n_used = y.len().saturating_sub(t0);
    if n_used < 10 * p {
        return Err(Error::BadOption {
            option: "ident.orders",
            detail: format!("{} samples leave {n_used} prediction errors for {p} parameters; need at least {}", y.len(), 10 * p),
        });
    }
    let init = initial_estimate(y, u, orders, opts)?;
    let mut poly = init.project(opts.max_root_modulus);
    let sse = |q: &Poly| -> f64 { q.errors(y, u, &orders.nk).e[t0..].iter().map(|e| e * e).sum() };
    let mut v = sse(&poly);
    let initial_loss = v / n_used as f64;
    let mut lambda = opts.initial_lambda;
    let (mut iterations, mut converged) = (0, false);
    'search: while iterations < opts.max_iterations {
        if v == 0.0 {
            converged = true;
            break;
        }
        let (e, jac) = poly.jacobian(y, u, &orders.nk, t0);
        let scale: Vec<f64> = (0..p).map(|j| jac.col(j).norm_l2()).collect();
        let theta = poly.theta();
        loop {
            let Some(step) = lm_step(&jac, &e, &scale, lambda) else {
                lambda *= 10.0;
                if lambda > 1e10 {
                    converged = true;
                    break 'search;
                }
                continue;
            };
            let trial: Vec<f64> = theta.iter().zip(&step).map(|(t, s)| t + s).collect();
            let candidate = poly.with_theta(&trial).project(opts.max_root_modulus);
            let vt = sse(&candidate);
            if vt.is_finite() && vt < v {
                let gain = (v - vt) / v;
                poly = candidate;
                v = vt;
                iterations += 1;
                lambda = (lambda / 10.0).max(1e-12);
                if gain < opts.tolerance {
                    converged = true;
                    break 'search;
                }
                break;
            }
            lambda *= 10.0;
            if lambda > 1e10 {
                // No descent even for a tiny gradient step: stationary.
                converged = true;
                break 'search;
            }
        }
    }
    let sigma2 = v / (n_used - p) as f64;
    let (_, jac) = poly.jacobian(y, u, &orders.nk, t0);
    let std_errors = la::lstsq(jac.as_ref(), Mat::<f64>::zeros(n_used, 1).as_ref(), la::MAX_CONDITION, String::new)
        .ok()
        .map(|s| s.unit_std.iter().map(|x| x * sigma2.sqrt()).collect::<Vec<f64>>());
    let model = poly.into_model(&orders.nk, sigma2, v / n_used as f64, initial_loss, n_used, iterations, converged, std_errors)?;
    Ok(model)
}

/// One Levenberg–Marquardt step: argmin ‖J δ + e‖² + λ Σ (sⱼ δⱼ)².
fn lm_step(jac: &Mat<f64>, e: &[f64], scale: &[f64], lambda: f64) -> Option<Vec<f64>> {
    let (n, p) = jac.shape();
    let sl = lambda.sqrt();
    // A zero column (a parameter with no effect) is damped with unit weight.
    let aug = Mat::from_fn(n + p, p, |i, j| {
        if i < n {
            jac[(i, j)]
        } else if i - n == j {
            sl * if scale[j] > 0.0 { scale[j] } else { 1.0 }
        } else {
            0.0
        }
    });
    let rhs = Mat::from_fn(n + p, 1, |i, _| if i < n { -e[i] } else { 0.0 });
    let sol = la::lstsq(aug.as_ref(), rhs.as_ref(), 1e14, String::new).ok()?;
    let step: Vec<f64> = (0..p).map(|i| sol.x[(i, 0)]).collect();
    step.iter().all(|s| s.is_finite()).then_some(step)
}

/// The polynomials of the general model.
#[derive(Debug, Clone)]
struct Poly {
    a: Vec<f64>,
    b: Vec<Vec<f64>>,
    c: Vec<f64>,
    d: Vec<f64>,
    f: Vec<Vec<f64>>,
}

/// ε and the intermediate signals of one predictor evaluation.
struct Errors {
    /// wᵢ = q^{-nkᵢ}(Bᵢ/Fᵢ)uᵢ.
    w: Vec<Vec<f64>>,
    /// v = A y − Σ wᵢ.
    v: Vec<f64>,
    /// ε = (D/C) v.
    e: Vec<f64>,
}

impl Poly {
    fn theta(&self) -> Vec<f64> {
        let mut t: Vec<f64> = self.a[1..].to_vec();
        t.extend(self.b.iter().flatten());
        t.extend(self.f.iter().flat_map(|f| f[1..].iter()));
        t.extend(&self.c[1..]);
        t.extend(&self.d[1..]);
        t
    }

    fn with_theta(&self, theta: &[f64]) -> Poly {
        let mut it = theta.iter().copied();
        let monic = |n: usize, it: &mut dyn Iterator<Item = f64>| -> Vec<f64> { std::iter::once(1.0).chain(it.take(n)).collect() };
        let a = monic(self.a.len() - 1, &mut it);
        let b = self.b.iter().map(|bi| it.by_ref().take(bi.len()).collect()).collect();
        let f = self.f.iter().map(|fi| monic(fi.len() - 1, &mut it)).collect();
        let c = monic(self.c.len() - 1, &mut it);
        let d = monic(self.d.len() - 1, &mut it);
        Poly { a, b, c, d, f }
    }

    fn project(mut self, max_modulus: f64) -> Poly {
        self.c = stabilise(&self.c, max_modulus);
        self.d = stabilise(&self.d, max_modulus);
        for f in &mut self.f {
            *f = stabilise(f, max_modulus);
        }
        self
    }

    fn errors(&self, y: &[f64], u: &[&[f64]], nk: &[usize]) -> Errors {
        let w: Vec<Vec<f64>> = u
            .iter()
            .zip(&self.b)
            .zip(&self.f)
            .zip(nk)
            .map(|(((ui, bi), fi), &k)| {
                let mut num = vec![0.0; k];
                num.extend(bi);
                filter(&num, fi, ui)
            })
            .collect();
        let mut v = filter(&self.a, &[1.0], y);
        for wi in &w {
            v.iter_mut().zip(wi).for_each(|(vt, wt)| *vt -= wt);
        }
        let e = filter(&self.d, &self.c, &v);
        Errors { w, v, e }
    }

    /// ε(t) and J = ∂ε/∂θ for t ≥ t₀ (module docs for the filters).
    fn jacobian(&self, y: &[f64], u: &[&[f64]], nk: &[usize], t0: usize) -> (Vec<f64>, Mat<f64>) {
        let Errors { w, v, e } = self.errors(y, u, nk);
        let n = y.len() - t0;
        let mut cols: Vec<(Vec<f64>, usize, f64)> = Vec::new(); // (signal, lag, sign)
        let yf = filter(&self.d, &self.c, y);
        for k in 1..self.a.len() {
            cols.push((yf.clone(), k, 1.0));
        }
        let cf: Vec<Vec<f64>> = self.f.iter().map(|fi| polymul(&self.c, fi)).collect();
        for (i, bi) in self.b.iter().enumerate() {
            let uf = filter(&self.d, &cf[i], u[i]);
            for k in 0..bi.len() {
                cols.push((uf.clone(), nk[i] + k, -1.0));
            }
        }
        for (i, fi) in self.f.iter().enumerate() {
            let wf = filter(&self.d, &cf[i], &w[i]);
            for k in 1..fi.len() {
                cols.push((wf.clone(), k, 1.0));
            }
        }
        let ef = filter(&[1.0], &self.c, &e);
        for k in 1..self.c.len() {
            cols.push((ef.clone(), k, -1.0));
        }
        let vf = filter(&[1.0], &self.c, &v);
        for k in 1..self.d.len() {
            cols.push((vf.clone(), k, 1.0));
        }
        let jac = Mat::from_fn(n, cols.len(), |r, j| {
            let (sig, lag, sign) = &cols[j];
            let t = t0 + r;
            if t >= *lag { sign * sig[t - lag] } else { 0.0 }
        });
        (e[t0..].to_vec(), jac)
    }

    #[allow(clippy::too_many_arguments)]
    fn into_model(
        self,
        nk: &[usize],
        sigma2: f64,
        loss: f64,
        initial_loss: f64,
        n_used: usize,
        iterations: usize,
        converged: bool,
        std_errors: Option<Vec<f64>>,
    ) -> Result<Pem> {
        let all_finite = self.theta().iter().chain([&sigma2, &loss, &initial_loss]).all(|v| v.is_finite());
        if !all_finite {
            return Err(Error::Singular { what: "prediction-error estimate (diverged)".into(), condition: f64::INFINITY });
        }
        let tf = |num: Vec<f64>, den: Vec<f64>, d: usize| Tf::new(num, den, d).expect("finite by the check above");
        let g = self.b.iter().zip(&self.f).zip(nk).map(|((bi, fi), &k)| tf(bi.clone(), polymul(&self.a, fi), k)).collect();
        let h = tf(self.c.clone(), polymul(&self.a, &self.d), 0);
        Ok(Pem {
            a: self.a,
            b: self.b,
            c: self.c,
            d: self.d,
            f: self.f,
            nk: nk.to_vec(),
            g,
            h,
            sigma2,
            loss,
            initial_loss,
            n_used,
            iterations,
            converged,
            std_errors,
        })
    }
}

/// The initial estimate (module docs, "Initialisation").
fn initial_estimate(y: &[f64], u: &[&[f64]], orders: &PemOrders, opts: &PemOptions) -> Result<Poly> {
    let m = u.len();
    let largest = [orders.na, orders.nc, orders.nd].into_iter().chain(orders.nb.iter().copied()).chain(orders.nf.iter().copied()).max();
    let largest = largest.unwrap_or(1).max(1);
    let mut nh = opts.arx_order.unwrap_or(20.max(2 * largest));
    let max_nk = orders.nk.iter().copied().max().unwrap_or(0);
    if opts.arx_order.is_none() {
        // 10 samples per parameter, but never below the model's own orders.
        while nh > largest && y.len().saturating_sub(nh + max_nk) < 10 * nh * (m + 1) {
            nh -= 1;
        }
    }
    // The highest order ≤ n_h whose regressor is well conditioned: noise-free
    // data or an input exciting few frequencies make high orders singular.
    let (high, arx) = loop {
        let high = ArxOrders { na: nh, nb: vec![nh; m], nk: orders.nk.clone() };
        match fit_arx_from(y, u, &high, high.start()) {
            Ok(arx) => break (high, arx),
            Err(Error::Singular { .. }) if nh > largest => nh = largest.max(nh * 3 / 4),
            Err(e) => return Err(e),
        }
    };
    let th = high.start();
    let mut innov = vec![0.0; th];
    innov.extend(arx.residuals(y, u)?);

    let has_f = orders.nf.iter().any(|&nf| nf > 0);
    let mut poly = Poly {
        a: vec![1.0; 1],
        b: orders.nb.iter().map(|&nb| vec![0.0; nb]).collect(),
        c: unit(orders.nc),
        d: unit(orders.nd),
        f: orders.nf.iter().map(|&nf| unit(nf)).collect(),
    };
    poly.a = unit(orders.na);
    if !has_f {
        // Hannan–Rissanen: y on −y(t−k), uᵢ(t−nkᵢ−k), ê(t−k).
        let mut inputs: Vec<&[f64]> = u.to_vec();
        inputs.push(&innov);
        let mut nb = orders.nb.clone();
        nb.push(orders.nc);
        let mut nk = orders.nk.clone();
        nk.push(1);
        let o = ArxOrders { na: orders.na, nb, nk };
        let fit = fit_arx_from(y, &inputs, &o, o.start().max(th + orders.nc))?;
        poly.a = fit.a;
        poly.b = fit.b[..m].to_vec();
        poly.c = std::iter::once(1.0).chain(fit.b[m].iter().copied()).collect();
    } else {
        let mut resid = y.to_vec();
        for (i, &ui) in u.iter().enumerate() {
            let x = arx.input_tf(i).filter(ui);
            let o = ArxOrders::siso(orders.nf[i], orders.nb[i], orders.nk[i]);
            let fit = fit_arx_from(&x, &[ui], &o, o.start().max(th))?;
            let xi = fit.input_tf(0).filter(ui);
            resid.iter_mut().zip(&xi).for_each(|(r, x)| *r -= x);
            poly.b[i] = fit.b[0].clone();
            poly.f[i] = fit.a;
        }
        if orders.nc + orders.nd > 0 {
            let o = ArxOrders { na: orders.nd, nb: vec![orders.nc], nk: vec![1] };
            let fit = fit_arx_from(&resid, &[&innov], &o, o.start().max(th + orders.nc))?;
            poly.d = fit.a;
            poly.c = std::iter::once(1.0).chain(fit.b[0].iter().copied()).collect();
        }
    }
    Ok(poly)
}

/// The monic polynomial 1 + 0 q⁻¹ + … of degree n.
fn unit(n: usize) -> Vec<f64> {
    let mut p = vec![0.0; n + 1];
    p[0] = 1.0;
    p
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::sim::signal::{binary as prbs, white};

    fn add(a: &[f64], b: &[f64]) -> Vec<f64> {
        a.iter().zip(b).map(|(x, y)| x + y).collect()
    }

    #[test]
    fn gradient_matches_finite_differences() {
        let (u, e) = (prbs(300, 1.0, 1), white(300, 0.5, 2));
        let y = add(&Tf::new(vec![0.4, 0.2], vec![1.0, -0.7], 2).unwrap().filter(&u), &e);
        let p = Poly { a: vec![1.0, -0.3], b: vec![vec![0.3, 0.1]], c: vec![1.0, 0.2], d: vec![1.0, -0.5], f: vec![vec![1.0, -0.6]] };
        let (e0, jac) = p.jacobian(&y, &[&u], &[2], 3);
        let theta = p.theta();
        for j in 0..theta.len() {
            let mut t = theta.clone();
            t[j] += 1e-6;
            let e1 = p.with_theta(&t).errors(&y, &[&u], &[2]).e;
            for r in [10, 100, 250] {
                let fd = (e1[3 + r] - e0[r]) / 1e-6;
                assert!((fd - jac[(r, j)]).abs() < 1e-4 * (1.0 + fd.abs()), "param {j} row {r}: {fd} vs {}", jac[(r, j)]);
            }
        }
    }

    #[test]
    fn armax_recovers_a_known_system() {
        // Åström–Ljung test system: A = 1 − 1.5q⁻¹ + 0.7q⁻², B = q⁻¹(1 + 0.5q⁻¹), C = 1 − q⁻¹ + 0.2q⁻².
        let n = 2000;
        let (u, e) = (prbs(n, 1.0, 3), white(n, 1.0, 4));
        let g = Tf::new(vec![1.0, 0.5], vec![1.0, -1.5, 0.7], 1).unwrap();
        let h = Tf::new(vec![1.0, -1.0, 0.2], vec![1.0, -1.5, 0.7], 0).unwrap();
        let y = add(&g.filter(&u), &h.filter(&e));
        let m = fit_pem(&y, &[&u], &PemOrders::armax(2, 2, 2, 1), &PemOptions::default()).unwrap();
        let want = [-1.5, 0.7, 1.0, 0.5, -1.0, 0.2];
        let th = m.theta();
        let se = m.std_errors.clone().unwrap();
        for k in 0..6 {
            assert!((th[k] - want[k]).abs() < 4.0 * se[k], "θ {th:?} ± {se:?}");
            assert!((th[k] - want[k]).abs() < 0.05, "θ {th:?}");
        }
        assert!(m.converged && m.loss <= m.initial_loss);
        assert!((m.sigma2 - 1.0).abs() < 0.1);
    }
}
