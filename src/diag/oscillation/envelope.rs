//! The spectral envelope λ(ω_k) and optimal scalings β(ω_k) (§2.2, Eqs. 2.1–2.11).
//!
//! Two forms:
//!
//! * [`Form::Diagonal`] (Eq. 2.11, §2.2.2): V̂ = diag(V̂_X). The series are
//!   normalised to zero mean and unit variance, so V̂ = I and λ̂(ω_k) is the
//!   largest eigenvalue of P̂_X(ω_k), β̂(ω_k) its unit eigenvector.
//! * [`Form::Full`] (Eqs. 2.9–2.10): V̂_X = Cov(X). λ̂(ω_k) is the largest
//!   eigenvalue of Ĥ = V̂_X^{−½} P̂_X V̂_X^{−½}, β̂ = V̂_X^{−½} β̂₀.
//!
//! Both are computed the same way: the normalised series y = D^{−½} x
//! (D = diag V̂_X) are, for the full form, whitened once more by R^{−½}, R the
//! correlation matrix (faer Hermitian eigen-decomposition), so that in either
//! case the envelope is the top eigenpair of the smoothed periodogram matrix
//! of the transformed series. Whitening with R^{−½}D^{−½} instead of the
//! symmetric V̂_X^{−½} gives the same eigenvalues and the same β (any W with
//! W V̂_X Wᵀ = I does: P̂β = λV̂_Xβ with β = Wᵀv), and conditions on the
//! scale-free R.
//!
//! # The low-rank route
//!
//! P̂(ω_k) = Σ_c w_c d(b_c) d(b_c)^*/n (Eq. 2.8) is A A^* with
//! A = [√(w_c/n) d(b_c)] of size m × p, p ≤ 2r + 2 (p ≤ 2(2r + 2) for the
//! real part used by the astsa convention). Its non-zero eigenpairs come from
//! the p × p Gram matrix G = A^* A: if G u = μ u then P̂ (A u) = μ (A u) and
//! ‖A u‖² = μ, so v = A u/√μ. Cost per frequency O(m p²) instead of the dense
//! O(m³) eigensolve; eq. 2.12 needs only the non-zero eigenvalues
//! (zero ones contribute λ_i = 0). [`Solver::Dense`] does the m × m
//! eigensolve of the same P̂ for comparison.
//!
//! # Singular covariance
//!
//! The full form needs R^{−½}. Its condition number κ = e_max/e_min (from
//! the eigenvalues of R; κ = ∞ when e_min ≤ 0) is compared with
//! [`EnvelopeOptions::max_condition`] (default 1e8: beyond it R^{−½}
//! amplifies rounding by √κ ≥ 1e4 and the envelope is dominated by
//! near-null combinations such as sp − pv of a tight loop). Above it the
//! full form returns [`Error::Singular`] with κ; the diagonal form
//! (Eq. 2.11) needs only the variances and still works. A constant series
//! (variance ≤ 1e-24 × its mean square) is singular for either form.
//!
//! # Conventions
//!
//! [`Convention::Thesis`]: detrend as asked, no padding, V̂ with divisor n,
//! P̂ Hermitian (complex β), λ in the units of Eq. 2.7 (P̂ of normalised data,
//! ≈ 1 per bin for white noise), β for the normalised series (‖β‖ = 1 for
//! Eq. 2.11, β^* R β = 1 for Eq. 2.9).
//! [`Convention::Astsa`] reproduces R astsa's `specenv`: padding to a
//! 2·3·5-smooth length N ([`Padding::Smooth235`]), I divided by the sample
//! count n, V̂ with divisor n − 1, the real part of P̂, λ scaled by 2/N,
//! β for the raw series scaled to unit Euclidean length. Pair it with
//! [`Detrend::None`] and a [`Kernel::from_spans`] kernel to match astsa.
//! Both conventions replace the DC bin by ½(I₁ + I_{N−1}) and extend the
//! periodogram periodically at the ends ([`crate::dsp`]). β's phase is fixed
//! so that its largest-modulus element is real and positive.

use faer::{Mat, MatRef, Side, c64};
use serde::{Deserialize, Serialize};

use crate::dsp::{Detrend, Kernel, MultiDft, Padding, check_columns, detrend_in_place, smoothing_terms};
use crate::error::{Error, Result};

/// Which normalisation matrix the envelope uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Form {
    /// V̂ = diag(V̂_X) (Eq. 2.11); what the thesis uses for categorisation (§2.3) and the case studies.
    Diagonal,
    /// V̂ = V̂_X, the full covariance (Eqs. 2.9–2.10).
    Full,
}

/// Numerical conventions (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "snake_case")]
pub enum Convention {
    /// The thesis: no padding, V̂ divisor n, complex Hermitian P̂, λ in Eq. 2.7 units.
    Thesis,
    /// R astsa `specenv`: 2·3·5 padding, divisor n − 1, Re P̂, λ × 2/N, unit-length raw β.
    Astsa,
}

/// How the eigenpairs of P̂(ω_k) are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// Low-rank when P̂ has fewer rank-one terms than series, dense otherwise.
    Auto,
    /// The p × p Gram problem (p rank-one terms).
    LowRank,
    /// The m × m Hermitian eigensolve (faer).
    Dense,
}

/// Options of [`spectral_envelope`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct EnvelopeOptions {
    /// Normalisation matrix. Default: [`Form::Diagonal`] (Eq. 2.11, used in
    /// §2.3 and the case studies §2.5–2.6).
    pub form: Form,
    /// Periodogram smoothing weights (Eq. 2.8). Default: triangular r = 1,
    /// {1/4, 1/2, 1/4} (Remark 2.2.1, as in §2.5.3 and §2.6.3; §2.2.4 uses r = 2).
    pub kernel: Kernel,
    /// What each series loses before everything else. Default: [`Detrend::Mean`]
    /// (the thesis normalises to zero mean and unit variance, §2.2.3, §2.4 step 1).
    pub detrend: Detrend,
    /// Numerical convention. Default: [`Convention::Thesis`].
    pub convention: Convention,
    /// Largest condition number of the correlation matrix accepted by the
    /// full form (Eq. 2.10 needs V̂_X^{−½}). Default: 1e8.
    pub max_condition: f64,
    /// Eigen-solver. Default: [`Solver::Auto`].
    pub solver: Solver,
}

impl Default for EnvelopeOptions {
    fn default() -> Self {
        EnvelopeOptions {
            form: Form::Diagonal,
            kernel: Kernel::triangular(1),
            detrend: Detrend::Mean,
            convention: Convention::Thesis,
            max_condition: 1e8,
            solver: Solver::Auto,
        }
    }
}

impl EnvelopeOptions {
    /// Set [`form`](Self::form).
    pub fn with_form(mut self, form: Form) -> Self {
        self.form = form;
        self
    }
    /// Set [`kernel`](Self::kernel).
    pub fn with_kernel(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
        self
    }
    /// Set [`detrend`](Self::detrend).
    pub fn with_detrend(mut self, detrend: Detrend) -> Self {
        self.detrend = detrend;
        self
    }
    /// Set [`convention`](Self::convention).
    pub fn with_convention(mut self, convention: Convention) -> Self {
        self.convention = convention;
        self
    }
    /// Set [`max_condition`](Self::max_condition).
    pub fn with_max_condition(mut self, max_condition: f64) -> Self {
        self.max_condition = max_condition;
        self
    }
    /// Set [`solver`](Self::solver).
    pub fn with_solver(mut self, solver: Solver) -> Self {
        self.solver = solver;
        self
    }
    /// R astsa `specenv(x, spans)`: full form, no detrending, the astsa
    /// convention and `Kernel::from_spans(spans)`.
    ///
    /// # Errors
    /// As [`Kernel::from_spans`].
    pub fn astsa(spans: &[usize]) -> Result<Self> {
        Ok(EnvelopeOptions {
            form: Form::Full,
            kernel: Kernel::from_spans(spans)?,
            detrend: Detrend::None,
            convention: Convention::Astsa,
            ..EnvelopeOptions::default()
        })
    }

    /// Check the options.
    ///
    /// # Errors
    /// [`Error::BadOption`] if `max_condition` is not a finite number ≥ 1.
    pub fn validate(&self) -> Result<()> {
        if !(self.max_condition.is_finite() && self.max_condition >= 1.0) {
            return Err(Error::BadOption {
                option: "max_condition", detail: format!("{} is not a finite number ≥ 1", self.max_condition)
            });
        }
        Ok(())
    }

    fn padding(&self) -> Padding {
        match self.convention {
            Convention::Thesis => Padding::None,
            Convention::Astsa => Padding::Smooth235,
        }
    }
}

/// λ̂(ω_k) and β̂(ω_k) at the Fourier frequencies ω_k = k/N, k = 1 … ⌊N/2⌋.
///
/// Slices returned by [`lambda`](Self::lambda) have element k − 1 for
/// Fourier index k; the `*_at(k)` accessors take k itself.
#[derive(Debug, Clone)]
pub struct SpectralEnvelope {
    n_samples: usize,
    n_fft: usize,
    m: usize,
    form: Form,
    convention: Convention,
    kernel: Kernel,
    condition: Option<f64>,
    lambda: Vec<f64>,
    beta: Vec<c64>,
    raw_statistic: Option<Vec<f64>>,
}

impl SpectralEnvelope {
    /// Number of samples n.
    pub fn n_samples(&self) -> usize {
        self.n_samples
    }
    /// FFT length N (n unless padded).
    pub fn n_fft(&self) -> usize {
        self.n_fft
    }
    /// Number of series m.
    pub fn n_series(&self) -> usize {
        self.m
    }
    /// Number of Fourier frequencies ⌊N/2⌋.
    pub fn n_freqs(&self) -> usize {
        self.lambda.len()
    }
    /// The form used.
    pub fn form(&self) -> Form {
        self.form
    }
    /// The convention used.
    pub fn convention(&self) -> Convention {
        self.convention
    }
    /// The smoothing kernel used.
    pub fn kernel(&self) -> &Kernel {
        &self.kernel
    }
    /// Condition number of the correlation matrix (full form only).
    pub fn condition(&self) -> Option<f64> {
        self.condition
    }
    /// ω_k = k/N, cycles per sample.
    pub fn frequency(&self, k: usize) -> f64 {
        k as f64 / self.n_fft as f64
    }
    /// All Fourier frequencies (element k − 1 is k/N).
    pub fn frequencies(&self) -> Vec<f64> {
        (1..=self.n_freqs()).map(|k| self.frequency(k)).collect()
    }
    /// λ̂(ω_k) for k = 1 … ⌊N/2⌋ (element k − 1).
    pub fn lambda(&self) -> &[f64] {
        &self.lambda
    }
    /// λ̂(ω_k) at Fourier index k (1 ≤ k ≤ ⌊N/2⌋).
    ///
    /// # Panics
    /// If k is out of range.
    pub fn lambda_at(&self, k: usize) -> f64 {
        self.lambda[self.pos(k)]
    }
    /// β̂(ω_k) at Fourier index k: one complex scaling per series.
    ///
    /// # Panics
    /// If k is out of range.
    pub fn beta_at(&self, k: usize) -> &[c64] {
        let p = self.pos(k);
        &self.beta[p * self.m..(p + 1) * self.m]
    }
    /// The χ² statistic 2|β̂_j|²/σ_j of Eq. 2.13 *before* the ν_n factor of
    /// Eq. 2.12, i.e. with σ_j = λ₁ Σ_{i≥2} λ_i (λ₁ − λ_i)^{−2} |β_{i,j}|²,
    /// per series at Fourier index k. Only for [`Form::Diagonal`] (§2.3 uses
    /// Eq. 2.11); 0 for every series where λ₁ is not distinct
    /// ((λ₁ − λ₂) ≤ 1e-10 λ₁, where the asymptotics do not hold), and
    /// `f64::MAX` where σ_j = 0 but β_j ≠ 0. [`super::categorise`] applies ν_n.
    ///
    /// # Panics
    /// If k is out of range.
    pub fn raw_statistic_at(&self, k: usize) -> Option<&[f64]> {
        let p = self.pos(k);
        self.raw_statistic.as_ref().map(|s| &s[p * self.m..(p + 1) * self.m])
    }

    #[track_caller]
    fn pos(&self, k: usize) -> usize {
        assert!(k >= 1 && k <= self.n_freqs(), "Fourier index {k} outside 1..={}", self.n_freqs());
        k - 1
    }
}

/// Eigenpairs of A A^*, largest first.
struct Eig {
    values: Vec<f64>,
    /// values.len() × m, row i = eigenvector i.
    vectors: Vec<c64>,
}

fn evd_error(k: usize) -> Error {
    Error::Singular {
        what: format!("smoothed periodogram matrix at Fourier index {k} (eigen-solver did not converge)"),
        condition: f64::INFINITY,
    }
}

/// Non-zero eigenpairs of A A^* from the Gram matrix A^* A.
fn eig_low_rank(a: MatRef<'_, c64>, k: usize) -> Result<Eig> {
    let (m, p) = (a.nrows(), a.ncols());
    let mut g = Mat::<c64>::zeros(p, p);
    for j in 0..p {
        let cj = a.col(j);
        for i in j..p {
            let ci = a.col(i);
            let mut s = c64::new(0.0, 0.0);
            for t in 0..m {
                s += ci[t].conj() * cj[t];
            }
            g[(i, j)] = s;
            g[(j, i)] = s.conj();
        }
    }
    let e = g.self_adjoint_eigen(Side::Lower).map_err(|_| evd_error(k))?;
    let s = e.S().column_vector();
    let u = e.U();
    let mu_max = s[p - 1].re.max(0.0);
    let mut values = Vec::with_capacity(p);
    let mut vectors = Vec::with_capacity(p * m);
    for idx in (0..p).rev() {
        let mu = s[idx].re;
        if !(mu > mu_max * 1e-12 && mu > 0.0) {
            break;
        }
        let sc = 1.0 / mu.sqrt();
        values.push(mu);
        for t in 0..m {
            let mut v = c64::new(0.0, 0.0);
            for c in 0..p {
                v += a[(t, c)] * u[(c, idx)];
            }
            vectors.push(v * sc);
        }
    }
    Ok(Eig { values, vectors })
}

/// All m eigenpairs of A A^* by the dense Hermitian eigensolve.
fn eig_dense(a: MatRef<'_, c64>, k: usize) -> Result<Eig> {
    let (m, p) = (a.nrows(), a.ncols());
    let mut h = Mat::<c64>::zeros(m, m);
    for c in 0..p {
        for j in 0..m {
            let ajc = a[(j, c)].conj();
            for i in j..m {
                h[(i, j)] += a[(i, c)] * ajc;
            }
        }
    }
    let e = h.self_adjoint_eigen(Side::Lower).map_err(|_| evd_error(k))?;
    let s = e.S().column_vector();
    let u = e.U();
    let mut values = Vec::with_capacity(m);
    let mut vectors = Vec::with_capacity(m * m);
    for idx in (0..m).rev() {
        values.push(s[idx].re.max(0.0));
        vectors.extend((0..m).map(|t| u[(t, idx)]));
    }
    Ok(Eig { values, vectors })
}

/// Rotate `v` so that its largest-modulus element is real and positive.
fn fix_phase(v: &mut [c64]) {
    let Some(big) = v.iter().copied().max_by(|a, b| a.norm_sqr().total_cmp(&b.norm_sqr())) else {
        return;
    };
    let r = big.norm();
    if r > 0.0 {
        let ph = big.conj() / r;
        v.iter_mut().for_each(|x| *x *= ph);
    }
}

/// The spectral envelope of m equally long series (columns), Eqs. 2.7–2.11.
///
/// ```
/// use forensics::diag::oscillation::{spectral_envelope, EnvelopeOptions};
/// let n = 512;
/// let cols: Vec<Vec<f64>> = (0..3)
///     .map(|j| (0..n).map(|t| (2.0 * std::f64::consts::PI * 0.2 * t as f64 + j as f64).cos()
///                           + ((t * 7919 + j * 104729) % 97) as f64 / 97.0).collect())
///     .collect();
/// let env = spectral_envelope(&cols, &EnvelopeOptions::default()).unwrap();
/// let kmax = 1 + env.lambda().iter().enumerate().max_by(|a, b| a.1.total_cmp(b.1)).unwrap().0;
/// assert!((env.frequency(kmax) - 0.2).abs() < 2.0 / n as f64);
/// ```
///
/// # Errors
/// [`Error::EmptySelection`] for no columns; [`Error::BadLayout`] for unequal
/// lengths; [`Error::NotNumeric`] for a non-finite value; [`Error::BadOption`]
/// for invalid options or fewer Fourier frequencies ⌊N/2⌋ than kernel weights;
/// [`Error::Singular`] for a constant series, or (full form) a correlation
/// matrix with condition number above `max_condition`.
pub fn spectral_envelope<C: AsRef<[f64]>>(columns: &[C], opts: &EnvelopeOptions) -> Result<SpectralEnvelope> {
    envelope_impl(columns, opts, None)
}

/// [`spectral_envelope`] solved only at the Fourier indices `only` (λ, β and
/// the statistics are 0 elsewhere): the χ² test needs the eigenpairs at the
/// peaks alone, so a second kernel for it costs one DFT, not a second
/// envelope.
pub(crate) fn spectral_envelope_at<C: AsRef<[f64]>>(columns: &[C], opts: &EnvelopeOptions, only: &[usize]) -> Result<SpectralEnvelope> {
    envelope_impl(columns, opts, Some(only))
}

fn envelope_impl<C: AsRef<[f64]>>(columns: &[C], opts: &EnvelopeOptions, only: Option<&[usize]>) -> Result<SpectralEnvelope> {
    opts.validate()?;
    let n = check_columns(columns, 2)?;
    let m = columns.len();
    let pad = opts.padding();
    let n_fft = match pad {
        Padding::None => n,
        Padding::Smooth235 => crate::dsp::next_fast_len(n),
    };
    let n_freqs = n_fft / 2;
    if n_freqs < opts.kernel.len() {
        return Err(Error::BadOption {
            option: "--window",
            detail: format!(
                "{n} samples give {n_freqs} Fourier frequencies, fewer than the kernel's {} weights; use a longer window or a narrower kernel",
                opts.kernel.len()
            ),
        });
    }

    // Detrend, then the covariance (centred; divisor by convention).
    // Eq. 2.11 normalises every series, so it is scale-free: work at unit
    // scale (exact, see `unit_scale`) and 1e300 and 1e-300 tags normalise
    // like any other. The full form's β̂ is in the series' own units: as is.
    let mut x: Vec<Vec<f64>> = columns
        .iter()
        .map(|c| {
            let s = if opts.form == Form::Diagonal { crate::dsp::unit_scale(c.as_ref()) } else { 1.0 };
            c.as_ref().iter().map(|v| v * s).collect()
        })
        .collect();
    let mean_sq: Vec<f64> = x.iter().map(|c| c.iter().map(|v| v * v).sum::<f64>() / n as f64).collect();
    for c in x.iter_mut() {
        detrend_in_place(c, opts.detrend);
    }
    let div = match opts.convention {
        Convention::Thesis => n as f64,
        Convention::Astsa => (n - 1) as f64,
    };
    let means: Vec<f64> = x.iter().map(|c| c.iter().sum::<f64>() / n as f64).collect();
    let var: Vec<f64> = x.iter().zip(&means).map(|(c, mu)| c.iter().map(|v| (v - mu).powi(2)).sum::<f64>() / div).collect();
    for (j, (&v, &ms)) in var.iter().zip(&mean_sq).enumerate() {
        if !(v > 1e-24 * ms && v > 0.0) {
            return Err(Error::Singular {
                what: format!("variance of column {j} (a constant series has no spectrum; leave it out)"),
                condition: f64::INFINITY,
            });
        }
    }
    let inv_sd: Vec<f64> = var.iter().map(|v| 1.0 / v.sqrt()).collect();
    for (c, s) in x.iter_mut().zip(&inv_sd) {
        c.iter_mut().for_each(|v| *v *= s);
    }

    // Full form: whiten the normalised series with R^{-1/2}.
    let mut whitener: Option<Mat<f64>> = None;
    let mut condition = None;
    if opts.form == Form::Full {
        let yc = Mat::<f64>::from_fn(n, m, |t, j| x[j][t] - means[j] * inv_sd[j]);
        let r = (yc.transpose() * &yc) * faer::Scale(1.0 / div);
        let e = r.self_adjoint_eigen(Side::Lower).map_err(|_| Error::Singular {
            what: format!("covariance V_X of the {m} series (eigen-solver did not converge)"),
            condition: f64::INFINITY,
        })?;
        let s = e.S().column_vector();
        let (emin, emax) = (s[0], s[m - 1]);
        let kappa = if emin > 0.0 { emax / emin } else { f64::INFINITY };
        condition = Some(kappa);
        if kappa > opts.max_condition {
            return Err(Error::Singular {
                what: format!(
                    "covariance V_X of the {m} series (eqs 2.9-2.10 need V_X^-1/2, limit {:.0e}; the normalised form, eq. 2.11, does not)",
                    opts.max_condition
                ),
                condition: kappa,
            });
        }
        let u = e.U();
        let w = Mat::<f64>::from_fn(m, m, |i, j| (0..m).map(|l| u[(i, l)] * u[(j, l)] / s[l].sqrt()).sum());
        let y = Mat::<f64>::from_fn(n, m, |t, j| x[j][t]);
        let z = &y * &w;
        for (j, c) in x.iter_mut().enumerate() {
            for (t, v) in c.iter_mut().enumerate() {
                *v = z[(t, j)];
            }
        }
        whitener = Some(w);
    }

    let dft = MultiDft::new(&x, Detrend::None, pad)?;
    drop(x);
    let real = opts.convention == Convention::Astsa;
    let lambda_scale = match opts.convention {
        Convention::Thesis => 1.0,
        Convention::Astsa => 2.0 / n_fft as f64,
    };
    let max_terms = (opts.kernel.len() + 1) * if real { 2 } else { 1 };
    let mut abuf = Mat::<c64>::zeros(m, max_terms);
    let mut lambda = Vec::with_capacity(n_freqs);
    let mut beta = Vec::with_capacity(n_freqs * m);
    let want_stat = opts.form == Form::Diagonal;
    let mut raw_stat = if want_stat { Vec::with_capacity(n_freqs * m) } else { Vec::new() };
    let mut b = vec![c64::new(0.0, 0.0); m];
    for k in 1..=n_freqs {
        if only.is_some_and(|ks| !ks.contains(&k)) {
            lambda.push(0.0);
            beta.extend(std::iter::repeat_n(c64::new(0.0, 0.0), m));
            if want_stat {
                raw_stat.extend(std::iter::repeat_n(0.0, m));
            }
            continue;
        }
        let terms = smoothing_terms(k, n_fft, &opts.kernel);
        let mut p = 0;
        for &(bin, w) in &terms {
            let s = (w / n as f64).sqrt();
            let d = dft.dft(bin);
            if real {
                for t in 0..m {
                    abuf[(t, p)] = c64::new(d[t].re * s, 0.0);
                    abuf[(t, p + 1)] = c64::new(d[t].im * s, 0.0);
                }
                p += 2;
            } else {
                for t in 0..m {
                    abuf[(t, p)] = d[t] * s;
                }
                p += 1;
            }
        }
        let a = abuf.as_ref().subcols(0, p);
        let dense = match opts.solver {
            Solver::Dense => true,
            Solver::LowRank => false,
            Solver::Auto => p >= m,
        };
        let eig = if dense { eig_dense(a, k)? } else { eig_low_rank(a, k)? };
        let l1 = eig.values.first().copied().unwrap_or(0.0);
        lambda.push(l1 * lambda_scale);
        if l1 <= 0.0 {
            beta.extend(std::iter::repeat_n(c64::new(0.0, 0.0), m));
            if want_stat {
                raw_stat.extend(std::iter::repeat_n(0.0, m));
            }
            continue;
        }
        let v1 = &eig.vectors[..m];
        // β for the normalised series.
        match &whitener {
            Some(w) => {
                for (i, bi) in b.iter_mut().enumerate() {
                    *bi = (0..m).map(|j| v1[j] * w[(i, j)]).sum();
                }
            }
            None => b.copy_from_slice(v1),
        }
        if opts.convention == Convention::Astsa {
            for (bi, s) in b.iter_mut().zip(&inv_sd) {
                *bi *= *s;
            }
            let norm = b.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
            if norm > 0.0 {
                b.iter_mut().for_each(|v| *v /= norm);
            }
        }
        fix_phase(&mut b);
        beta.extend_from_slice(&b);
        if want_stat {
            let distinct = eig.values.get(1).is_none_or(|&l2| l1 - l2 > 1e-10 * l1);
            for (j, v1j) in v1.iter().enumerate() {
                let stat = if !distinct {
                    0.0
                } else {
                    let mut sigma = 0.0;
                    for (i, &li) in eig.values.iter().enumerate().skip(1) {
                        sigma += li / (l1 - li).powi(2) * eig.vectors[i * m + j].norm_sqr();
                    }
                    sigma *= l1;
                    let num = 2.0 * v1j.norm_sqr();
                    if num == 0.0 {
                        0.0
                    } else if sigma > 0.0 {
                        (num / sigma).min(f64::MAX)
                    } else {
                        f64::MAX
                    }
                };
                raw_stat.push(stat);
            }
        }
    }
    Ok(SpectralEnvelope {
        n_samples: n,
        n_fft,
        m,
        form: opts.form,
        convention: opts.convention,
        kernel: opts.kernel.clone(),
        condition,
        lambda,
        beta,
        raw_statistic: want_stat.then_some(raw_stat),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::PI;

    use crate::testing::noise_from as noise;

    /// m series, the first `osc` with a common 0.1 oscillation (random phases), plus noise.
    fn data(m: usize, n: usize, osc: usize, seed: u64) -> Vec<Vec<f64>> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        (0..m)
            .map(|j| {
                let ph = rng.random::<f64>() * 2.0 * PI;
                let e = noise(n, &mut rng);
                (0..n).map(|t| e[t] + if j < osc { 0.7 * (2.0 * PI * 0.1 * t as f64 + ph).cos() } else { 0.0 } + 3.0 * j as f64).collect()
            })
            .collect()
    }

    fn opts(form: Form, solver: Solver, kernel: Kernel) -> EnvelopeOptions {
        EnvelopeOptions { form, solver, kernel, ..EnvelopeOptions::default() }
    }

    fn assert_same(a: &SpectralEnvelope, b: &SpectralEnvelope, tol: f64) {
        let lmax = a.lambda().iter().cloned().fold(0.0, f64::max);
        for k in 1..=a.n_freqs() {
            let (la, lb) = (a.lambda_at(k), b.lambda_at(k));
            assert!((la - lb).abs() <= tol * lmax, "λ at {k}: {la} vs {lb}");
            // β agrees up to phase (fix_phase makes the phase canonical unless the largest entries tie).
            let dot: c64 = a.beta_at(k).iter().zip(b.beta_at(k)).map(|(x, y)| x.conj() * y).sum();
            let na: f64 = a.beta_at(k).iter().map(|v| v.norm_sqr()).sum();
            assert!((dot.norm() - na).abs() < 1e-7 * na, "β at {k}: |<a,b>| = {} vs {na}", dot.norm());
            if let (Some(sa), Some(sb)) = (a.raw_statistic_at(k), b.raw_statistic_at(k)) {
                for (x, y) in sa.iter().zip(sb) {
                    assert!((x - y).abs() <= 1e-6 * (1.0 + x.abs()), "statistic at {k}: {x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn low_rank_equals_dense() {
        let cols = data(12, 512, 5, 1);
        for kernel in [Kernel::triangular(1), Kernel::triangular(2), Kernel::from_spans(&[5, 5]).unwrap()] {
            for form in [Form::Diagonal, Form::Full] {
                let fast = spectral_envelope(&cols, &opts(form, Solver::LowRank, kernel.clone())).unwrap();
                let dense = spectral_envelope(&cols, &opts(form, Solver::Dense, kernel.clone())).unwrap();
                assert_same(&fast, &dense, 1e-12);
            }
        }
        let astsa = EnvelopeOptions {
            convention: Convention::Astsa,
            detrend: Detrend::None,
            ..opts(Form::Full, Solver::LowRank, Kernel::triangular(1))
        };
        let fast = spectral_envelope(&cols, &astsa).unwrap();
        let dense = spectral_envelope(&cols, &EnvelopeOptions { solver: Solver::Dense, ..astsa.clone() }).unwrap();
        assert_same(&fast, &dense, 1e-12);
    }

    #[test]
    fn dense_matches_explicit_smoothed_periodogram() {
        // The envelope equals λ_max of MultiDft::smoothed_periodogram of the normalised data.
        let cols = data(4, 200, 2, 2);
        let kernel = Kernel::triangular(2);
        let env = spectral_envelope(&cols, &opts(Form::Diagonal, Solver::Auto, kernel.clone())).unwrap();
        let norm: Vec<Vec<f64>> = cols
            .iter()
            .map(|c| {
                let mu = c.iter().sum::<f64>() / c.len() as f64;
                let sd = (c.iter().map(|v| (v - mu).powi(2)).sum::<f64>() / c.len() as f64).sqrt();
                c.iter().map(|v| (v - mu) / sd).collect()
            })
            .collect();
        let dft = MultiDft::new(&norm, Detrend::None, Padding::None).unwrap();
        for k in [1, 2, 20, 99, 100] {
            let p = dft.smoothed_periodogram(k, &kernel);
            let ev = p.self_adjoint_eigenvalues(Side::Lower).unwrap();
            let top = ev.iter().copied().fold(f64::MIN, f64::max);
            assert!((top - env.lambda_at(k)).abs() < 1e-12 * top, "k = {k}");
        }
    }

    #[test]
    fn forms_agree_on_independent_series() {
        // Independent series (each its own frequency): V_X ≈ diag, so eqs 2.9 and 2.11 nearly agree (§2.2.2).
        let n = 8192;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
        let cols: Vec<Vec<f64>> = (0..6)
            .map(|j| {
                let e = noise(n, &mut rng);
                let f = 0.1 * (j + 1) as f64;
                (0..n).map(|t| e[t] + if j < 3 { 0.7 * (2.0 * PI * f * t as f64).cos() } else { 0.0 }).collect()
            })
            .collect();
        let k = Kernel::triangular(2);
        let d = spectral_envelope(&cols, &opts(Form::Diagonal, Solver::Auto, k.clone())).unwrap();
        let f = spectral_envelope(&cols, &opts(Form::Full, Solver::Auto, k)).unwrap();
        assert!(f.condition().unwrap() < 1.2, "{:?}", f.condition());
        for j in 0..3 {
            let kp = (0.1 * (j + 1) as f64 * n as f64).round() as usize;
            let rel = (d.lambda_at(kp) - f.lambda_at(kp)).abs() / d.lambda_at(kp);
            assert!(rel < 0.05, "{rel}");
            // Both put the weight on the oscillating series.
            assert!(d.beta_at(kp)[j].norm() > 0.99 && f.beta_at(kp)[j].norm() > 0.99);
        }
        let mean_rel: f64 =
            (1..=d.n_freqs()).map(|k| (d.lambda_at(k) - f.lambda_at(k)).abs() / d.lambda_at(k)).sum::<f64>() / d.n_freqs() as f64;
        assert!(mean_rel < 0.05, "{mean_rel}");
    }

    #[test]
    fn scalings_are_normalised_and_invariant_to_units() {
        let cols = data(5, 400, 3, 4);
        let o = opts(Form::Diagonal, Solver::Auto, Kernel::triangular(1));
        let a = spectral_envelope(&cols, &o).unwrap();
        let scaled: Vec<Vec<f64>> =
            cols.iter().enumerate().map(|(j, c)| c.iter().map(|v| v * 10f64.powi(j as i32 * 3)).collect()).collect();
        let b = spectral_envelope(&scaled, &o).unwrap();
        assert_same(&a, &b, 1e-9);
        for k in 1..=a.n_freqs() {
            let nrm: f64 = a.beta_at(k).iter().map(|v| v.norm_sqr()).sum();
            assert!((nrm - 1.0).abs() < 1e-10);
        }
        // Full form: β^* R β = 1.
        let f = spectral_envelope(&cols, &opts(Form::Full, Solver::Auto, Kernel::triangular(1))).unwrap();
        let norm: Vec<Vec<f64>> = cols
            .iter()
            .map(|c| {
                let mu = c.iter().sum::<f64>() / c.len() as f64;
                let sd = (c.iter().map(|v| (v - mu).powi(2)).sum::<f64>() / c.len() as f64).sqrt();
                c.iter().map(|v| (v - mu) / sd).collect()
            })
            .collect();
        let n = norm[0].len() as f64;
        let r = |i: usize, j: usize| norm[i].iter().zip(&norm[j]).map(|(a, b)| a * b).sum::<f64>() / n;
        let b = f.beta_at(40);
        let q: c64 = (0..5).flat_map(|i| (0..5).map(move |j| (i, j))).map(|(i, j)| b[i].conj() * b[j] * r(i, j)).sum();
        assert!((q.re - 1.0).abs() < 1e-10 && q.im.abs() < 1e-10, "{q}");
    }

    #[test]
    fn singular_and_bad_inputs() {
        let mut cols = data(3, 256, 1, 5);
        let d: Vec<f64> = cols[0].iter().zip(&cols[1]).map(|(a, b)| 2.0 * a - b).collect();
        cols.push(d);
        let full = opts(Form::Full, Solver::Auto, Kernel::triangular(1));
        match spectral_envelope(&cols, &full) {
            Err(Error::Singular { condition, what }) => {
                assert!(condition > 1e8, "{condition}");
                assert!(what.contains("eq. 2.11"), "{what}");
            }
            other => panic!("expected Singular, got {other:?}"),
        }
        let diag = spectral_envelope(&cols, &opts(Form::Diagonal, Solver::Auto, Kernel::triangular(1))).unwrap();
        assert!(diag.lambda().iter().all(|v| v.is_finite()));
        assert!((1..=diag.n_freqs()).all(|k| diag.raw_statistic_at(k).unwrap().iter().all(|v| v.is_finite())));

        let mut cols = data(2, 64, 1, 6);
        cols.push(vec![4.0; 64]);
        assert!(matches!(spectral_envelope(&cols, &EnvelopeOptions::default()), Err(Error::Singular { .. })));
        let short = data(2, 5, 1, 7);
        assert!(matches!(
            spectral_envelope(&short, &opts(Form::Diagonal, Solver::Auto, Kernel::triangular(2))),
            Err(Error::BadOption { .. })
        ));
        let mut bad = data(2, 64, 1, 8);
        bad[1][10] = f64::INFINITY;
        assert!(matches!(spectral_envelope(&bad, &EnvelopeOptions::default()), Err(Error::NotNumeric { row: 10, .. })));
        let o = EnvelopeOptions { max_condition: f64::NAN, ..EnvelopeOptions::default() };
        assert!(o.validate().is_err());
    }

    /// Speed of the low-rank route against the dense eigensolve at the
    /// Eastman case size (48 × 8640). `cargo test --release -- --ignored speed --nocapture`.
    #[test]
    #[ignore]
    fn speed_48_by_8640() {
        let cols = data(48, 8640, 12, 9);
        for kernel in [Kernel::triangular(1), Kernel::triangular(2)] {
            let t = std::time::Instant::now();
            let fast = spectral_envelope(&cols, &opts(Form::Diagonal, Solver::LowRank, kernel.clone())).unwrap();
            let tf = t.elapsed();
            let t = std::time::Instant::now();
            let dense = spectral_envelope(&cols, &opts(Form::Diagonal, Solver::Dense, kernel.clone())).unwrap();
            let td = t.elapsed();
            let lmax = fast.lambda().iter().cloned().fold(0.0, f64::max);
            let dl = (1..=fast.n_freqs()).map(|k| (fast.lambda_at(k) - dense.lambda_at(k)).abs()).fold(0.0, f64::max) / lmax;
            let ds = (1..=fast.n_freqs())
                .flat_map(|k| {
                    let (a, b) = (fast.raw_statistic_at(k).unwrap(), dense.raw_statistic_at(k).unwrap());
                    a.iter().zip(b).map(|(x, y)| (x - y).abs() / (1.0 + x.abs())).collect::<Vec<_>>()
                })
                .fold(0.0, f64::max);
            println!("r = {}: low-rank {tf:?}, dense {td:?}, max |Δλ|/λmax = {dl:.2e}, max rel Δstat = {ds:.2e}", kernel.half_width());
        }
    }
}
