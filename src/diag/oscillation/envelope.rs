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
//! # Streaming and parallelism
//!
//! G(ω_k) = A^*A = Σ_tags a_t^* a_t (a_t the tag's row of A) is a sum over
//! tags, so the envelope is computed tag block by tag block: each block's
//! real-input DFTs (realfft, bins 0 … ⌊N/2⌋, the rest by conjugate symmetry)
//! are added into every frequency's packed p × p Gram matrix, then dropped.
//! λ̂ comes from the Gram matrices alone (a small faer Hermitian eigensolve
//! each, workspace reused).
//! β̂ = A u₁/√μ₁ and the Eq. 2.12–2.13 statistics need each tag's bins again,
//! but [`super::run`] needs them only at the peaks: it reads them from the
//! kept DFTs when all of them fit in 1 GiB, else a second pass transforms
//! each tag again. Memory is then one block of 32 tags' DFTs plus
//! ⌊N/2⌋ · p(p+1)/2 complex numbers (1 000 × 2^20, r = 1: 0.3 GB, where the
//! DFT of every tag would be 8.4 GB). [`spectral_envelope`] returns β̂ at
//! every frequency, so it keeps every DFT. The full form (Eq. 2.9) whitens
//! by R^{−½}, which mixes all tags at every sample: it whitens in memory
//! first, then runs the same way.
//!
//! Work is split over tags (DFTs) and over fixed blocks of 256 frequencies
//! (Gram sums, eigensolves) with rayon; each sum runs in tag order inside one
//! work item, so the results are bit-identical for any thread count.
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

use faer::diag::Diag;
use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::evd::{ComputeEigenvectors, self_adjoint_evd, self_adjoint_evd_scratch};
use faer::{Mat, MatRef, Par, Side, c64};
use serde::{Deserialize, Serialize};

use rayon::prelude::*;

use crate::dsp::{Detrend, Kernel, Padding, RealDft, check_columns, detrend_in_place, half_bin, smoothing_terms, sum_by};
use crate::error::{Error, Result};

/// Which normalisation matrix the envelope uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Form {
    /// V̂ = diag(V̂_X) (Eq. 2.11); what the thesis uses for categorisation (§2.3) and the case studies.
    Diagonal,
    /// V̂ = V̂_X, the full covariance (Eqs. 2.9–2.10).
    Full,
}

/// Numerical conventions (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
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
                option: "oscillation.envelope.max_condition",
                detail: format!("{} is not a finite number ≥ 1", self.max_condition),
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
    /// Fourier indices where β̂ and the statistics are held, ascending;
    /// `None`: every index.
    held: Option<Vec<usize>>,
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
    /// The Fourier indices where [`beta_at`](Self::beta_at) and
    /// [`raw_statistic_at`](Self::raw_statistic_at) answer, ascending; `None`
    /// for every index ([`spectral_envelope`] solves them all;
    /// [`super::run`] only at the peaks, which is what lets it stream).
    pub fn beta_indices(&self) -> Option<&[usize]> {
        self.held.as_deref()
    }
    /// β̂(ω_k) at Fourier index k: one complex scaling per series.
    ///
    /// # Panics
    /// If k is out of range or not among [`beta_indices`](Self::beta_indices).
    pub fn beta_at(&self, k: usize) -> &[c64] {
        let p = self.held_pos(k);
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
    /// If k is out of range or not among [`beta_indices`](Self::beta_indices).
    pub fn raw_statistic_at(&self, k: usize) -> Option<&[f64]> {
        let p = self.held_pos(k);
        self.raw_statistic.as_ref().map(|s| &s[p * self.m..(p + 1) * self.m])
    }

    #[track_caller]
    fn pos(&self, k: usize) -> usize {
        assert!(k >= 1 && k <= self.n_freqs(), "Fourier index {k} outside 1..={}", self.n_freqs());
        k - 1
    }

    #[track_caller]
    fn held_pos(&self, k: usize) -> usize {
        let p = self.pos(k);
        match &self.held {
            None => p,
            Some(h) => h
                .binary_search(&k)
                .unwrap_or_else(|_| panic!("β̂ is held only at Fourier indices {h:?}, not {k} (spectral_envelope solves every index)")),
        }
    }
}

/// Tags whose DFTs are held at once while the Gram matrices accumulate: the
/// streaming route's memory is one block (plus the Gram matrices), whatever m.
const BLOCK_TAGS: usize = 32;
/// Fourier indices per parallel work item. Fixed, and every sum runs in tag
/// order inside one item, so results do not depend on the thread count.
const CHUNK_FREQS: usize = 256;
/// The half spectra of all tags are kept between the passes up to this many
/// bytes (48 × 65 536: 25 MB); beyond, the second pass recomputes each tag's
/// DFT (1 000 × 2^20 would hold 8.4 GB).
const KEEP_DFT_BYTES: usize = 1 << 30;

/// Writes the transformed series j (n values) and returns its 1/σ_j factor.
type Fill<'a> = dyn Fn(usize, &mut [f64]) -> Result<f64> + Sync + 'a;

/// What a call of [`envelope_impl`] solves for β̂.
enum Mode<'s> {
    /// λ̂, β̂ and the statistics at every Fourier index.
    All,
    /// Only at these indices (λ̂ = 0 elsewhere).
    Only(&'s [usize]),
    /// λ̂ everywhere; β̂ and the statistics where the closure says after
    /// seeing λ̂ (the peaks).
    Select(Box<dyn FnOnce(&[f64], usize) -> Result<Vec<usize>> + 's>),
}

fn evd_error(k: usize) -> Error {
    Error::Singular {
        what: format!("smoothed periodogram matrix at Fourier index {k} (eigen-solver did not converge)"),
        condition: f64::INFINITY,
    }
}

/// Eigenpairs of A A^*, largest first (dense route).
struct Eig {
    values: Vec<f64>,
    /// values.len() × m, row i = eigenvector i.
    vectors: Vec<c64>,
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

/// faer's Hermitian eigensolver for the small Gram matrices (p ≤ pmax),
/// with its matrices and workspace allocated once per work item: at
/// 48 × 65 536 there are 32 768 of them, and the allocating
/// `self_adjoint_eigen` would spend more on set-up than on the solve.
/// Sequential inside (the frequency blocks are the parallel work).
struct SmallEvd {
    g: Mat<c64>,
    s: Diag<c64>,
    u: Option<Mat<c64>>,
    mem: MemBuffer,
}

impl SmallEvd {
    fn new(pmax: usize, vectors: bool) -> SmallEvd {
        let compute = if vectors { ComputeEigenvectors::Yes } else { ComputeEigenvectors::No };
        let req = self_adjoint_evd_scratch::<c64>(pmax, compute, Par::Seq, Default::default());
        SmallEvd { g: Mat::zeros(pmax, pmax), s: Diag::zeros(pmax), u: vectors.then(|| Mat::zeros(pmax, pmax)), mem: MemBuffer::new(req) }
    }

    /// Eigen-decomposition of the p × p lower triangle in `g`: eigenvalues
    /// ascending in `s`, eigenvectors (if asked at `new`) as columns of `u`.
    fn solve(&mut self, p: usize) -> std::result::Result<(), faer::linalg::evd::EvdError> {
        let a = self.g.as_ref().submatrix(0, 0, p, p);
        let s = self.s.as_mut().column_vector_mut().subrows_mut(0, p).as_diagonal_mut();
        let u = self.u.as_mut().map(|u| u.as_mut().submatrix_mut(0, 0, p, p));
        self_adjoint_evd(a, s, u, Par::Seq, MemStack::new(&mut self.mem), Default::default())
    }
}

/// The non-zero eigenpairs of one Gram matrix G = A^* A, largest first.
struct GramEig {
    p: usize,
    values: Vec<f64>,
    /// values.len() × p, row i = eigenvector u_i of G.
    u: Vec<c64>,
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

/// The raw χ² statistic of one series (Eqs. 2.12–2.13 before ν_n) from its
/// elements `v(i)` of the eigenvectors i of P̂ with eigenvalues `values`.
fn tag_statistic(values: &[f64], v: impl Fn(usize) -> c64) -> f64 {
    let l1 = values[0];
    let distinct = values.get(1).is_none_or(|&l2| l1 - l2 > 1e-10 * l1);
    if !distinct {
        return 0.0;
    }
    let mut sigma = 0.0;
    for (i, &li) in values.iter().enumerate().skip(1) {
        sigma += li / (l1 - li).powi(2) * v(i).norm_sqr();
    }
    sigma *= l1;
    let num = 2.0 * v(0).norm_sqr();
    if num == 0.0 {
        0.0
    } else if sigma > 0.0 {
        (num / sigma).min(f64::MAX)
    } else {
        f64::MAX
    }
}

/// The spectral-envelope computation over series produced one at a time
/// (module docs, "The low-rank route"): pass 1 transforms the series block
/// by block and adds each block's A^*A to every Fourier index's Gram matrix
/// G(ω_k) = Σ_tags (Eq. 2.8 is a sum over tags of rank-one terms, so G is
/// too); the eigenvalues of G give λ̂ (Eq. 2.11). The eigenvectors in tag
/// space, β̂ and the Eq. 2.12–2.13 statistics need each tag's DFT bins again:
/// from the kept half spectra, or by a second pass where they were not kept.
struct Engine<'a> {
    m: usize,
    n_fft: usize,
    /// Re P̂ (astsa): Re d and Im d as separate real columns of A.
    real: bool,
    solver: Solver,
    dft: RealDft,
    fill: &'a Fill<'a>,
    /// Fourier indices solved, ascending; q below is a position in it.
    ks: Vec<usize>,
    /// terms[off[q]..off[q + 1]] = (bin, √(w/n)) of Eq. 2.8 at ks[q].
    off: Vec<usize>,
    terms: Vec<(usize, f64)>,
    pmax: usize,
    /// Packed lower triangles of the Gram matrices, ks.len() × pmax(pmax+1)/2.
    gram: Vec<c64>,
    /// Half spectra of all tags, per block of BLOCK_TAGS (tag-major), when kept.
    kept: Option<Vec<Vec<c64>>>,
    /// 1/σ_j per series from `fill`.
    factors: Vec<f64>,
}

fn tri(p: usize) -> usize {
    p * (p + 1) / 2
}

impl<'a> Engine<'a> {
    #[allow(clippy::too_many_arguments)]
    fn new(
        m: usize,
        n: usize,
        n_fft: usize,
        opts: &EnvelopeOptions,
        ks: Vec<usize>,
        keep: bool,
        keep_bytes: usize,
        fill: &'a Fill<'a>,
    ) -> Engine<'a> {
        let real = opts.convention == Convention::Astsa;
        let mut off = Vec::with_capacity(ks.len() + 1);
        let mut terms = Vec::with_capacity(ks.len() * (opts.kernel.len() + 1));
        off.push(0);
        for &k in &ks {
            terms.extend(smoothing_terms(k, n_fft, &opts.kernel).into_iter().map(|(b, w)| (b, (w / n as f64).sqrt())));
            off.push(terms.len());
        }
        let pmax = (1..=ks.len()).map(|q| off[q] - off[q - 1]).max().unwrap_or(0) * if real { 2 } else { 1 };
        let dft = RealDft::new(n, n_fft);
        let dense_possible = match opts.solver {
            Solver::Dense => true,
            Solver::LowRank => false,
            Solver::Auto => pmax >= m,
        };
        let keep = keep || dense_possible || m * dft.half_len() * std::mem::size_of::<c64>() <= keep_bytes;
        let gram = if opts.solver == Solver::Dense { Vec::new() } else { vec![c64::new(0.0, 0.0); ks.len() * tri(pmax)] };
        Engine {
            m,
            n_fft,
            real,
            solver: opts.solver,
            dft,
            fill,
            ks,
            off,
            terms,
            pmax,
            gram,
            kept: keep.then(Vec::new),
            factors: Vec::with_capacity(m),
        }
    }

    fn terms(&self, q: usize) -> &[(usize, f64)] {
        &self.terms[self.off[q]..self.off[q + 1]]
    }

    fn p(&self, q: usize) -> usize {
        (self.off[q + 1] - self.off[q]) * if self.real { 2 } else { 1 }
    }

    fn dense_at(&self, q: usize) -> bool {
        match self.solver {
            Solver::Dense => true,
            Solver::LowRank => false,
            Solver::Auto => self.p(q) >= self.m,
        }
    }

    /// Row t of A at ks[q] from tag t's half spectrum; returns p.
    #[inline(always)]
    fn a_row(&self, q: usize, half: &[c64], a: &mut [c64]) -> usize {
        let mut p = 0;
        for &(bin, s) in self.terms(q) {
            let d = half_bin(half, self.n_fft, bin);
            if self.real {
                a[p] = c64::new(d.re * s, 0.0);
                a[p + 1] = c64::new(d.im * s, 0.0);
                p += 2;
            } else {
                a[p] = d * s;
                p += 1;
            }
        }
        p
    }

    fn kept_half(&self, t: usize) -> &[c64] {
        let h = self.dft.half_len();
        let blk = &self.kept.as_ref().expect("half spectra kept")[t / BLOCK_TAGS];
        &blk[(t % BLOCK_TAGS) * h..][..h]
    }

    /// Half spectra of tags b0 … b0 + bt − 1 (tag-major), and their 1/σ factors.
    fn transform_block(&self, b0: usize, bt: usize) -> Result<(Vec<c64>, Vec<f64>)> {
        let h = self.dft.half_len();
        let mut blk = vec![c64::new(0.0, 0.0); bt * h];
        let res: Vec<Result<f64>> = blk
            .par_chunks_mut(h)
            .enumerate()
            .map_init(
                || self.dft.buffers(),
                |buf, (i, out)| {
                    let f = (self.fill)(b0 + i, self.dft.input(buf))?;
                    self.dft.forward(buf, out);
                    Ok(f)
                },
            )
            .collect();
        Ok((blk, res.into_iter().collect::<Result<Vec<f64>>>()?))
    }

    /// Pass 1: every tag's DFT, block by block, into the Gram matrices.
    fn accumulate(&mut self) -> Result<()> {
        let h = self.dft.half_len();
        for b0 in (0..self.m).step_by(BLOCK_TAGS) {
            let bt = BLOCK_TAGS.min(self.m - b0);
            let (blk, f) = self.transform_block(b0, bt)?;
            self.factors.extend(f);
            if !self.gram.is_empty() {
                let tp = tri(self.pmax);
                let mut gram = std::mem::take(&mut self.gram);
                let this = &*self;
                gram.par_chunks_mut(CHUNK_FREQS * tp).enumerate().for_each(|(ci, g)| {
                    let mut a = vec![c64::new(0.0, 0.0); this.pmax];
                    for t in 0..bt {
                        let half = &blk[t * h..(t + 1) * h];
                        for (dq, gq) in g.chunks_mut(tp).enumerate() {
                            let p = this.a_row(ci * CHUNK_FREQS + dq, half, &mut a);
                            let mut idx = 0;
                            for i in 0..p {
                                let ai = a[i].conj();
                                for aj in &a[..=i] {
                                    gq[idx] += ai * *aj;
                                    idx += 1;
                                }
                            }
                        }
                    }
                });
                self.gram = gram;
            }
            if let Some(k) = &mut self.kept {
                k.push(blk);
            }
        }
        Ok(())
    }

    /// G(ω) at position q into the lower triangle of `g`; returns p.
    fn unpack(&self, q: usize, g: &mut Mat<c64>) -> usize {
        let p = self.p(q);
        let packed = &self.gram[q * tri(self.pmax)..];
        let mut idx = 0;
        for i in 0..p {
            for j in 0..=i {
                g[(i, j)] = packed[idx];
                idx += 1;
            }
        }
        p
    }

    /// λ₁ of the Gram route at q (0 when G = 0).
    fn gram_lambda(&self, q: usize, evd: &mut SmallEvd) -> Result<f64> {
        let p = self.unpack(q, &mut evd.g);
        if p == 0 {
            return Ok(0.0);
        }
        evd.solve(p).map_err(|_| evd_error(self.ks[q]))?;
        Ok(evd.s[p - 1].re.max(0.0))
    }

    /// The non-zero eigenpairs of G at q (those above 1e-12 of the largest).
    fn gram_eig(&self, q: usize, evd: &mut SmallEvd) -> Result<GramEig> {
        let p = self.unpack(q, &mut evd.g);
        let mut values = Vec::with_capacity(p);
        let mut u = Vec::with_capacity(p * p);
        if p > 0 {
            evd.solve(p).map_err(|_| evd_error(self.ks[q]))?;
            let vecs = evd.u.as_ref().expect("eigenvectors asked");
            let mu_max = evd.s[p - 1].re.max(0.0);
            // faer returns the eigenvalues ascending.
            for i in (0..p).rev() {
                let mu = evd.s[i].re;
                if !(mu > mu_max * 1e-12 && mu > 0.0) {
                    break;
                }
                values.push(mu);
                u.extend((0..p).map(|c| vecs[(c, i)]));
            }
        }
        Ok(GramEig { p, values, u })
    }

    /// β (element of the top eigenvector of P̂ = A A^*, v = A u/√μ) and the
    /// raw statistic of one tag at q, from its half spectrum.
    fn tag_solution(&self, q: usize, eig: &GramEig, half: &[c64], a: &mut [c64], want_stat: bool) -> (c64, f64) {
        let p = self.a_row(q, half, a);
        debug_assert_eq!(p, eig.p);
        let v = |i: usize| {
            let u = &eig.u[i * p..(i + 1) * p];
            let mut s = c64::new(0.0, 0.0);
            for c in 0..p {
                s += a[c] * u[c];
            }
            s * (1.0 / eig.values[i].sqrt())
        };
        let b = v(0);
        (b, if want_stat { tag_statistic(&eig.values, v) } else { 0.0 })
    }

    /// A (m × p) at q from the kept half spectra (dense route).
    fn a_matrix(&self, q: usize) -> Mat<c64> {
        let p = self.p(q);
        let mut a = Mat::<c64>::zeros(self.m, p);
        let mut row = vec![c64::new(0.0, 0.0); self.pmax];
        for t in 0..self.m {
            self.a_row(q, self.kept_half(t), &mut row);
            for c in 0..p {
                a[(t, c)] = row[c];
            }
        }
        a
    }

    /// λ₁ at every q (unscaled).
    fn lambdas(&self) -> Result<Vec<f64>> {
        let nq = self.ks.len();
        let mut lambda = vec![0.0; nq];
        let res: Vec<Result<()>> = lambda
            .par_chunks_mut(CHUNK_FREQS)
            .enumerate()
            .map(|(ci, out)| {
                let mut evd = SmallEvd::new(self.pmax, false);
                for (dq, l) in out.iter_mut().enumerate() {
                    let q = ci * CHUNK_FREQS + dq;
                    *l = if self.dense_at(q) {
                        eig_dense(self.a_matrix(q).as_ref(), self.ks[q])?.values[0]
                    } else {
                        self.gram_lambda(q, &mut evd)?
                    };
                }
                Ok(())
            })
            .collect();
        res.into_iter().collect::<Result<()>>()?;
        Ok(lambda)
    }

    /// λ₁, the top eigenvector of P̂ (m) and the raw statistics (m) at q,
    /// from the kept half spectra.
    fn solve_kept(&self, q: usize, v1: &mut [c64], stat: &mut [f64], want_stat: bool) -> Result<f64> {
        let m = self.m;
        if self.dense_at(q) {
            let eig = eig_dense(self.a_matrix(q).as_ref(), self.ks[q])?;
            let l1 = eig.values[0];
            if l1 > 0.0 {
                v1.copy_from_slice(&eig.vectors[..m]);
                if want_stat {
                    for (j, s) in stat.iter_mut().enumerate() {
                        *s = tag_statistic(&eig.values, |i| eig.vectors[i * m + j]);
                    }
                }
            }
            return Ok(l1);
        }
        let eig = self.gram_eig(q, &mut SmallEvd::new(self.pmax, true))?;
        let Some(&l1) = eig.values.first() else { return Ok(0.0) };
        let mut a = vec![c64::new(0.0, 0.0); self.pmax];
        for t in 0..m {
            (v1[t], stat[t]) = self.tag_solution(q, &eig, self.kept_half(t), &mut a, want_stat);
        }
        Ok(l1)
    }

    /// Everything at every q from the kept half spectra, one parallel pass.
    fn solve_all(&self, want_stat: bool) -> Result<(Vec<f64>, Vec<c64>, Vec<f64>)> {
        let (nq, m) = (self.ks.len(), self.m);
        let mut lambda = vec![0.0; nq];
        let mut v1 = vec![c64::new(0.0, 0.0); nq * m];
        let mut stat = vec![0.0; nq * m];
        let res: Vec<Result<()>> = lambda
            .par_chunks_mut(CHUNK_FREQS)
            .zip(v1.par_chunks_mut(CHUNK_FREQS * m))
            .zip(stat.par_chunks_mut(CHUNK_FREQS * m))
            .enumerate()
            .map(|(ci, ((l, v), s))| {
                for (dq, lq) in l.iter_mut().enumerate() {
                    let q = ci * CHUNK_FREQS + dq;
                    *lq = self.solve_kept(q, &mut v[dq * m..(dq + 1) * m], &mut s[dq * m..(dq + 1) * m], want_stat)?;
                }
                Ok(())
            })
            .collect();
        res.into_iter().collect::<Result<()>>()?;
        Ok((lambda, v1, stat))
    }

    /// λ₁, top eigenvectors and statistics at the positions `qs`: from the
    /// kept half spectra, or by pass 2 (each tag transformed again, its bins
    /// near the wanted frequencies used, then dropped).
    fn solve_at(&self, qs: &[usize], want_stat: bool) -> Result<(Vec<f64>, Vec<c64>, Vec<f64>)> {
        let m = self.m;
        let mut lambda = vec![0.0; qs.len()];
        let mut v1 = vec![c64::new(0.0, 0.0); qs.len() * m];
        let mut stat = vec![0.0; qs.len() * m];
        if self.kept.is_some() {
            let res: Vec<Result<f64>> = qs
                .par_iter()
                .zip(v1.par_chunks_mut(m).zip(stat.par_chunks_mut(m)))
                .map(|(&q, (v, s))| self.solve_kept(q, v, s, want_stat))
                .collect();
            for (l, r) in lambda.iter_mut().zip(res) {
                *l = r?;
            }
            return Ok((lambda, v1, stat));
        }
        // Not kept means not dense (dense keeps): Gram route only.
        let eigs: Vec<GramEig> =
            qs.par_iter().map_init(|| SmallEvd::new(self.pmax, true), |evd, &q| self.gram_eig(q, evd)).collect::<Result<_>>()?;
        for (l, e) in lambda.iter_mut().zip(&eigs) {
            *l = e.values.first().copied().unwrap_or(0.0);
        }
        let h = self.dft.half_len();
        let per_tag: Vec<Result<Vec<(c64, f64)>>> = (0..m)
            .into_par_iter()
            .map_init(
                || (self.dft.buffers(), vec![c64::new(0.0, 0.0); h], vec![c64::new(0.0, 0.0); self.pmax]),
                |(buf, half, a), t| {
                    (self.fill)(t, self.dft.input(buf))?;
                    self.dft.forward(buf, half);
                    Ok(qs
                        .iter()
                        .zip(&eigs)
                        .map(
                            |(&q, e)| {
                                if e.values.is_empty() { (c64::new(0.0, 0.0), 0.0) } else { self.tag_solution(q, e, half, a, want_stat) }
                            },
                        )
                        .collect())
                },
            )
            .collect();
        for (t, r) in per_tag.into_iter().enumerate() {
            for (i, (b, s)) in r?.into_iter().enumerate() {
                v1[i * m + t] = b;
                stat[i * m + t] = s;
            }
        }
        Ok((lambda, v1, stat))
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
/// β̂ and the statistics are solved at every Fourier index, so this holds
/// all the series' DFTs at once; [`super::run`] solves them at the peaks only
/// and streams the diagonal form (Eq. 2.11) through one block of tags.
/// Parallel (rayon) over tags and frequency blocks with a fixed partition:
/// the result does not depend on the number of threads.
///
/// # Errors
/// [`Error::EmptySelection`] for no columns; [`Error::BadLayout`] for unequal
/// lengths; [`Error::NotNumeric`] for a non-finite value; [`Error::BadOption`]
/// for invalid options or fewer Fourier frequencies ⌊N/2⌋ than kernel weights;
/// [`Error::Singular`] for a constant series, or (full form) a correlation
/// matrix with condition number above `max_condition`.
pub fn spectral_envelope<C: AsRef<[f64]>>(columns: &[C], opts: &EnvelopeOptions) -> Result<SpectralEnvelope> {
    envelope_impl(columns, opts, Mode::All, KEEP_DFT_BYTES)
}

/// [`spectral_envelope`] solved only at the Fourier indices `only` (λ, β and
/// the statistics are 0 elsewhere): the χ² test needs the eigenpairs at the
/// peaks alone, so a second kernel for it costs one DFT, not a second
/// envelope.
pub(crate) fn spectral_envelope_at<C: AsRef<[f64]>>(columns: &[C], opts: &EnvelopeOptions, only: &[usize]) -> Result<SpectralEnvelope> {
    envelope_impl(columns, opts, Mode::Only(only), KEEP_DFT_BYTES)
}

/// λ̂ at every Fourier index; β̂ and the statistics only at the indices
/// `select` picks from λ̂ (`lambda[k − 1]`, in the units of
/// [`SpectralEnvelope::lambda`]) and the FFT length N. For [`Form::Diagonal`] (Eq. 2.11) only one
/// block of tags' DFTs is in memory at a time unless all of them fit in
/// 1 GiB: the Gram matrices are summed tag by tag, and the tags' bins near
/// the selected indices are recomputed in a second pass. [`Form::Full`]
/// (Eq. 2.9) whitens with R^{−½}, which mixes all tags at every sample, so it
/// holds the whitened series in memory first (streaming it would need a
/// second pass for R and a third for R^{−½} x; not done).
pub(crate) fn spectral_envelope_select<'s, C: AsRef<[f64]>>(
    columns: &[C],
    opts: &EnvelopeOptions,
    select: impl FnOnce(&[f64], usize) -> Result<Vec<usize>> + 's,
) -> Result<SpectralEnvelope> {
    envelope_impl(columns, opts, Mode::Select(Box::new(select)), KEEP_DFT_BYTES)
}

/// `keep_bytes`: the largest half-spectrum store kept between the passes.
fn envelope_impl<C: AsRef<[f64]>>(columns: &[C], opts: &EnvelopeOptions, mode: Mode<'_>, keep_bytes: usize) -> Result<SpectralEnvelope> {
    opts.validate()?;
    let n = check_columns(columns, 2)?;
    let columns: Vec<&[f64]> = columns.iter().map(AsRef::as_ref).collect();
    let m = columns.len();
    let pad = opts.padding();
    let n_fft = match pad {
        Padding::None => n,
        Padding::Smooth235 => crate::dsp::next_fast_len(n),
    };
    let n_freqs = n_fft / 2;
    if n_freqs < opts.kernel.len() {
        return Err(Error::BadOption {
            option: "window",
            detail: format!(
                "{n} samples give {n_freqs} Fourier frequencies, fewer than the kernel's {} weights; use a longer window or a narrower kernel",
                opts.kernel.len()
            ),
        });
    }
    let div = match opts.convention {
        Convention::Thesis => n as f64,
        Convention::Astsa => (n - 1) as f64,
    };
    // Detrend, then the variance (centred; divisor by convention), then
    // normalise. Eq. 2.11 is scale-free: work at unit scale (exact, see
    // `unit_scale`) so 1e300 and 1e-300 tags normalise like any other. The
    // full form's β̂ is in the series' own units: as is.
    let unit = opts.form == Form::Diagonal;
    let normalise = |j: usize, c: &[f64], out: &mut [f64]| -> Result<(f64, f64)> {
        let s = if unit { crate::dsp::unit_scale(c) } else { 1.0 };
        for (o, v) in out.iter_mut().zip(c) {
            *o = v * s;
        }
        let mean_sq = sum_by(out, |v| v * v) / n as f64;
        detrend_in_place(out, opts.detrend);
        let mean = sum_by(out, |v| v) / n as f64;
        let var = sum_by(out, |v| (v - mean).powi(2)) / div;
        if !(var > 1e-24 * mean_sq && var > 0.0) {
            return Err(Error::Singular {
                what: format!("variance of column {j} (a constant series has no spectrum; leave it out)"),
                condition: f64::INFINITY,
            });
        }
        let inv_sd = 1.0 / var.sqrt();
        out.iter_mut().for_each(|v| *v *= inv_sd);
        Ok((inv_sd, mean))
    };

    // Full form: whiten the normalised series with R^{-1/2} (in memory).
    let mut whitener: Option<Mat<f64>> = None;
    let mut condition = None;
    let mut whitened: Vec<Vec<f64>> = Vec::new();
    let mut full_inv_sd: Vec<f64> = Vec::new();
    if opts.form == Form::Full {
        let mut x = vec![vec![0.0; n]; m];
        let mut means = Vec::with_capacity(m);
        for (j, (c, out)) in columns.iter().zip(x.iter_mut()).enumerate() {
            let (inv_sd, mean) = normalise(j, c, out)?;
            full_inv_sd.push(inv_sd);
            means.push(mean);
        }
        let yc = Mat::<f64>::from_fn(n, m, |t, j| x[j][t] - means[j] * full_inv_sd[j]);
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
        whitened = x;
        whitener = Some(w);
    }
    let fill_diag = |j: usize, out: &mut [f64]| -> Result<f64> { Ok(normalise(j, columns[j], out)?.0) };
    let fill_full = |j: usize, out: &mut [f64]| -> Result<f64> {
        out.copy_from_slice(&whitened[j]);
        Ok(full_inv_sd[j])
    };
    let fill: &Fill<'_> = if opts.form == Form::Full { &fill_full } else { &fill_diag };

    let (ks, all) = match &mode {
        Mode::Only(only) => {
            let mut ks: Vec<usize> = only.to_vec();
            ks.sort_unstable();
            ks.dedup();
            if let Some(&k) = ks.iter().find(|&&k| k == 0 || k > n_freqs) {
                return Err(Error::BadOption { option: "index", detail: format!("Fourier index {k} is outside 1..={n_freqs}") });
            }
            (ks, false)
        }
        Mode::All => ((1..=n_freqs).collect(), true),
        Mode::Select(_) => ((1..=n_freqs).collect(), false),
    };
    let mut eng = Engine::new(m, n, n_fft, opts, ks, all, keep_bytes, fill);
    eng.accumulate()?;
    let want_stat = opts.form == Form::Diagonal;
    let lambda_scale = match opts.convention {
        Convention::Thesis => 1.0,
        Convention::Astsa => 2.0 / n_fft as f64,
    };
    let mut lambda = vec![0.0; n_freqs];
    let (held, l1, v1, mut stat) = match mode {
        Mode::All => {
            let (l1, v1, stat) = eng.solve_all(want_stat)?;
            (None, l1, v1, stat)
        }
        Mode::Only(_) => {
            let qs: Vec<usize> = (0..eng.ks.len()).collect();
            let (l1, v1, stat) = eng.solve_at(&qs, want_stat)?;
            (Some(eng.ks.clone()), l1, v1, stat)
        }
        Mode::Select(select) => {
            let l = eng.lambdas()?;
            for (k, v) in eng.ks.iter().zip(&l) {
                lambda[k - 1] = v * lambda_scale;
            }
            let mut picked = select(&lambda, n_fft)?;
            picked.sort_unstable();
            picked.dedup();
            if let Some(&k) = picked.iter().find(|&&k| k == 0 || k > n_freqs) {
                return Err(Error::BadOption { option: "index", detail: format!("Fourier index {k} is outside 1..={n_freqs}") });
            }
            // ks is 1..=n_freqs here: position = k − 1.
            let qs: Vec<usize> = picked.iter().map(|k| k - 1).collect();
            let (l1, v1, stat) = eng.solve_at(&qs, want_stat)?;
            (Some(picked), l1, v1, stat)
        }
    };
    let held_ks: &[usize] = held.as_deref().unwrap_or(&eng.ks);
    for (k, v) in held_ks.iter().zip(&l1) {
        lambda[k - 1] = v * lambda_scale;
    }

    // β for the normalised (astsa: raw) series, phase fixed; zero where λ₁ = 0.
    let inv_sd = &eng.factors;
    let mut beta = v1;
    beta.par_chunks_mut(m.max(1)).zip(stat.par_chunks_mut(m.max(1))).zip(l1.par_iter()).for_each(|((b, s), &l)| {
        if l <= 0.0 {
            b.fill(c64::new(0.0, 0.0));
            s.fill(0.0);
            return;
        }
        if let Some(w) = &whitener {
            let v: Vec<c64> = b.to_vec();
            for (i, bi) in b.iter_mut().enumerate() {
                *bi = (0..m).map(|j| v[j] * w[(i, j)]).sum();
            }
        }
        if opts.convention == Convention::Astsa {
            for (bi, s) in b.iter_mut().zip(inv_sd) {
                *bi *= *s;
            }
            let norm = b.iter().map(|v| v.norm_sqr()).sum::<f64>().sqrt();
            if norm > 0.0 {
                b.iter_mut().for_each(|v| *v /= norm);
            }
        }
        fix_phase(b);
    });
    Ok(SpectralEnvelope {
        n_samples: n,
        n_fft,
        m,
        form: opts.form,
        convention: opts.convention,
        kernel: opts.kernel.clone(),
        condition,
        lambda,
        held,
        beta,
        raw_statistic: want_stat.then_some(stat),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::PI;

    use crate::dsp::MultiDft;
    use crate::testing::noise_from as noise;

    fn bits_equal(a: &SpectralEnvelope, b: &SpectralEnvelope, ks: &[usize]) {
        assert_eq!(a.lambda().len(), b.lambda().len());
        for (k, (x, y)) in a.lambda().iter().zip(b.lambda()).enumerate() {
            assert_eq!(x.to_bits(), y.to_bits(), "λ at {}: {x} vs {y}", k + 1);
        }
        for &k in ks {
            for (x, y) in a.beta_at(k).iter().zip(b.beta_at(k)) {
                assert!(x.re.to_bits() == y.re.to_bits() && x.im.to_bits() == y.im.to_bits(), "β at {k}: {x} vs {y}");
            }
            if let (Some(sa), Some(sb)) = (a.raw_statistic_at(k), b.raw_statistic_at(k)) {
                for (x, y) in sa.iter().zip(sb) {
                    assert_eq!(x.to_bits(), y.to_bits(), "statistic at {k}: {x} vs {y}");
                }
            }
        }
    }

    #[test]
    fn streaming_equals_in_memory() {
        // 70 tags: three blocks of BLOCK_TAGS, the last one short.
        let cols = data(70, 1500, 20, 11);
        let ks = [3, 150, 151, 600, 750];
        for (form, kernel) in
            [(Form::Diagonal, Kernel::triangular(1)), (Form::Diagonal, Kernel::triangular(2)), (Form::Full, Kernel::triangular(1))]
        {
            let o = opts(form, Solver::Auto, kernel);
            let all = spectral_envelope(&cols, &o).unwrap();
            assert!(all.beta_indices().is_none());
            let pick = |_: &[f64], n_fft: usize| {
                assert_eq!(n_fft, 1500);
                Ok(ks.to_vec())
            };
            // keep_bytes 0: pass 2 recomputes every tag's DFT.
            let streamed = envelope_impl(&cols, &o, Mode::Select(Box::new(pick)), 0).unwrap();
            let kept = envelope_impl(&cols, &o, Mode::Select(Box::new(pick)), usize::MAX).unwrap();
            assert_eq!(streamed.beta_indices(), Some(&ks[..]));
            bits_equal(&streamed, &kept, &ks);
            bits_equal(&streamed, &all, &ks);
            // Only: λ at those indices alone, the same numbers.
            let only = envelope_impl(&cols, &o, Mode::Only(&[750, 3, 150, 150]), 0).unwrap();
            assert_eq!(only.beta_indices(), Some(&[3, 150, 750][..]));
            for k in 1..=only.n_freqs() {
                let want = if [3, 150, 750].contains(&k) { all.lambda_at(k) } else { 0.0 };
                assert_eq!(only.lambda_at(k).to_bits(), want.to_bits(), "k = {k}");
            }
            // And the Gram route agrees with the dense m × m eigensolve.
            let dense = spectral_envelope(&cols, &opts(form, Solver::Dense, o.kernel.clone())).unwrap();
            assert_same(&all, &dense, 1e-12);
        }
        let o = opts(Form::Diagonal, Solver::Auto, Kernel::triangular(1));
        let e = envelope_impl(&cols, &o, Mode::Select(Box::new(|_: &[f64], _| Ok(vec![5]))), 0).unwrap();
        assert!(std::panic::catch_unwind(|| e.beta_at(6).len()).is_err());
        assert!(envelope_impl(&cols, &o, Mode::Select(Box::new(|_: &[f64], _| Ok(vec![751]))), 0).is_err());
    }

    #[test]
    fn thread_count_does_not_change_results() {
        let cols = data(70, 4096, 20, 12);
        let at = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let o = opts(Form::Diagonal, Solver::Auto, Kernel::triangular(1));
                let all = spectral_envelope(&cols, &o).unwrap();
                let streamed = envelope_impl(&cols, &o, Mode::Select(Box::new(|_: &[f64], _| Ok(vec![10, 409, 410]))), 0).unwrap();
                (all, streamed)
            })
        };
        let (a1, s1) = at(1);
        let (a2, s2) = at(2);
        let (a3, _) = at(3);
        let every: Vec<usize> = (1..=a1.n_freqs()).collect();
        bits_equal(&a1, &a2, &every);
        bits_equal(&a1, &a3, &every);
        bits_equal(&s1, &s2, &[10, 409, 410]);
    }

    #[test]
    fn small_evd_reuse_matches_faer() {
        // One workspace for every size, in a random order, with garbage left
        // above the diagonal: only the lower triangle of the p × p corner counts.
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(13);
        let mut evd = SmallEvd::new(9, true);
        let mut vals = SmallEvd::new(9, false);
        for trial in 0..60 {
            let p: usize = 1 + (trial * 7) % 9;
            // Random rank-deficient or full Hermitian G = B^* B, and one with repeated eigenvalues.
            let r = if trial % 3 == 0 { p.div_ceil(2) } else { p };
            let b = Mat::<c64>::from_fn(r, p, |_, _| c64::new(rng.random::<f64>() - 0.5, rng.random::<f64>() - 0.5));
            let mut g = b.adjoint() * &b;
            if trial == 1 {
                g = Mat::<c64>::from_fn(p, p, |i, j| c64::new(if i == j { 2.0 } else { 0.0 }, 0.0));
            }
            let ev = g.self_adjoint_eigenvalues(Side::Lower).unwrap();
            for w in [&mut evd, &mut vals] {
                w.g.fill(c64::new(1e3, -7.0));
                for i in 0..p {
                    for j in 0..=i {
                        w.g[(i, j)] = g[(i, j)];
                    }
                }
                w.solve(p).unwrap();
            }
            let scale = ev.iter().fold(0.0f64, |m, x| m.max(x.abs())).max(1e-300);
            for i in 0..p {
                assert!((evd.s[i].re - ev[i]).abs() <= 1e-13 * scale, "p {p}: {} vs {}", evd.s[i].re, ev[i]);
                assert!((vals.s[i].re - ev[i]).abs() <= 1e-13 * scale, "p {p}: eigenvalues alone");
            }
            // G u_i = μ_i u_i and U unitary.
            let u = evd.u.as_ref().unwrap();
            for i in 0..p {
                let mu = evd.s[i].re;
                for rr in 0..p {
                    let gu: c64 = (0..p).map(|c| g[(rr, c)] * u[(c, i)]).sum();
                    assert!((gu - u[(rr, i)] * mu).norm() <= 1e-13 * scale, "p {p}: residual");
                }
                for j in 0..p {
                    let d: c64 = (0..p).map(|c| u[(c, i)].conj() * u[(c, j)]).sum();
                    let want = if i == j { 1.0 } else { 0.0 };
                    assert!((d - c64::new(want, 0.0)).norm() < 1e-13);
                }
            }
        }
    }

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
