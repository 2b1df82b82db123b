//! The parity space of a nominal model {A₀, B₀, C₀} (§4.3.1): the stacked
//! matrices Γ_s, H_s, G_s of Eq. 4.5, the left null spaces W_o (of Γ_s) and
//! W^o (of Ψ_s = [Γ_s | G_s]), the primary residual vectors of Eqs. 4.7 and
//! 4.21 and their covariance from the noise covariances (Eqs. 4.8, 4.22).

use faer::{Mat, MatRef};

use super::linalg;
use crate::error::{Error, Result};

/// A nominal discrete-time state-space model x(k+1) = A x(k) + B u(k),
/// y(k) = C x(k) (Eq. 4.1 without the noises), n states, l inputs, m outputs.
#[derive(Debug, Clone, PartialEq)]
pub struct Model {
    a: Mat<f64>,
    b: Mat<f64>,
    c: Mat<f64>,
}

impl Model {
    /// A model from A (n × n), B (n × l), C (m × n).
    ///
    /// # Errors
    /// [`Error::BadOption`] (`model`) when the shapes do not fit,
    /// a dimension is zero, or an entry is not finite.
    pub fn new(a: Mat<f64>, b: Mat<f64>, c: Mat<f64>) -> Result<Model> {
        let bad = |detail: String| Err(Error::BadOption { option: "model", detail });
        let n = a.nrows();
        if n == 0 || a.ncols() != n {
            return bad(format!("A is {}×{}, not square with at least one state", a.nrows(), a.ncols()));
        }
        if b.nrows() != n || b.ncols() == 0 {
            return bad(format!("B is {}×{}, need {n} rows and at least one input", b.nrows(), b.ncols()));
        }
        if c.ncols() != n || c.nrows() == 0 {
            return bad(format!("C is {}×{}, need {n} columns and at least one output", c.nrows(), c.ncols()));
        }
        for (name, m) in [("A", &a), ("B", &b), ("C", &c)] {
            for j in 0..m.ncols() {
                for i in 0..m.nrows() {
                    if !m[(i, j)].is_finite() {
                        return bad(format!("{name}[{i}, {j}] = {} is not finite", m[(i, j)]));
                    }
                }
            }
        }
        Ok(Model { a, b, c })
    }

    /// A (n × n).
    pub fn a(&self) -> MatRef<'_, f64> {
        self.a.as_ref()
    }
    /// B (n × l).
    pub fn b(&self) -> MatRef<'_, f64> {
        self.b.as_ref()
    }
    /// C (m × n).
    pub fn c(&self) -> MatRef<'_, f64> {
        self.c.as_ref()
    }
    /// n, the number of states.
    pub fn states(&self) -> usize {
        self.a.nrows()
    }
    /// l, the number of inputs.
    pub fn inputs(&self) -> usize {
        self.b.ncols()
    }
    /// m, the number of outputs.
    pub fn outputs(&self) -> usize {
        self.c.nrows()
    }
}

/// The stacked matrices of Eq. 4.5 for parity order s, with m_s = m(s+1)
/// rows. Block row i (i = 0 … s) belongs to y(k − s + i).
#[derive(Debug, Clone, PartialEq)]
pub struct ParitySpace {
    /// Parity order s.
    pub s: usize,
    /// Γ_s = [C; CA; …; CA^s], m_s × n (extended observability matrix).
    pub gamma: Mat<f64>,
    /// H_s, m_s × l(s+1): block (i, j) = C A^{i−1−j} B for j < i, else 0;
    /// block column j multiplies u(k − s + j).
    pub h: Mat<f64>,
    /// G_s, m_s × ns: block (i, j) = C A^{i−1−j} for j < i, else 0; block
    /// column j multiplies p(k − s + j).
    pub g: Mat<f64>,
}

impl ParitySpace {
    /// Ψ_s = [Γ_s | G_s], m_s × n(s+1) (§4.3.4).
    pub fn psi(&self) -> Mat<f64> {
        let (ms, n, ns) = (self.gamma.nrows(), self.gamma.ncols(), self.g.ncols());
        Mat::from_fn(ms, n + ns, |i, j| if j < n { self.gamma[(i, j)] } else { self.g[(i, j - n)] })
    }
}

/// Γ_s, H_s and G_s of Eq. 4.5.
///
/// # Panics
/// If s = 0 (a caller bug: [`super::MismatchOptions::validate`] refuses it).
pub fn parity_matrices(model: &Model, s: usize) -> ParitySpace {
    assert!(s >= 1, "parity order s must be at least 1");
    let (n, l, m) = (model.states(), model.inputs(), model.outputs());
    let ms = m * (s + 1);
    // ca[i] = C A^i, i = 0 … s.
    let mut ca = vec![model.c.clone()];
    for i in 1..=s {
        let next = &ca[i - 1] * &model.a;
        ca.push(next);
    }
    let cab: Vec<Mat<f64>> = ca.iter().map(|x| x * &model.b).collect();
    let gamma = Mat::from_fn(ms, n, |r, c| ca[r / m][(r % m, c)]);
    let h = Mat::from_fn(ms, l * (s + 1), |r, c| {
        let (i, j) = (r / m, c / l);
        if j < i { cab[i - 1 - j][(r % m, c % l)] } else { 0.0 }
    });
    let g = Mat::from_fn(ms, n * s, |r, c| {
        let (i, j) = (r / m, c / n);
        if j < i { ca[i - 1 - j][(r % m, c % n)] } else { 0.0 }
    });
    ParitySpace { s, gamma, h, g }
}

/// An orthonormal basis W of the left null space of a matrix M (W M ≈ 0,
/// W Wᵀ = I), from the full SVD M = U S Vᵀ: the columns of U beyond the
/// numerical rank, transposed. η is invariant to the choice of basis: any
/// other basis T W gives T R Tᵀ as covariance and the same eᵀR⁻¹e.
#[derive(Debug, Clone, PartialEq)]
pub struct LeftNullSpace {
    /// W, (rows of M − rank) × rows of M; zero rows when M has full row rank.
    pub basis: Mat<f64>,
    /// Numerical rank of M: singular values above `tolerance · σ_max`.
    pub rank: usize,
    /// Singular values of M, descending.
    pub singular_values: Vec<f64>,
    /// The relative tolerance used for the rank.
    pub tolerance: f64,
}

/// The left null space of `m` with rank decided by `rel_tol` (relative to
/// the largest singular value).
///
/// # Errors
/// [`Error::Singular`] if the SVD does not converge.
pub fn left_null_space(m: MatRef<'_, f64>, rel_tol: f64, what: &str) -> Result<LeftNullSpace> {
    let (sv, u) = linalg::svd_seq(m, true, what)?;
    let u = u.expect("asked for U");
    let rank = linalg::rank(&sv, rel_tol);
    let rows = m.nrows();
    let basis = Mat::from_fn(rows - rank, rows, |i, j| u[(j, rank + i)]);
    Ok(LeftNullSpace { basis, rank, singular_values: sv, tolerance: rel_tol })
}

/// The stacked (block-Hankel) data matrix: column j is
/// [x(j)ᵀ x(j+1)ᵀ … x(j+s)ᵀ]ᵀ for sample k = j + s, so `x_s(k)` of §4.3.1.
/// `x` is N × p (samples in rows); the result is p(s+1) × (N − s).
pub fn stacked(x: MatRef<'_, f64>, s: usize) -> Mat<f64> {
    let (n, p) = x.shape();
    let cols = n.saturating_sub(s);
    Mat::from_fn(p * (s + 1), cols, |r, j| x[(j + r / p, r % p)])
}

/// Primary residual vectors W [I | −H_s] z_s(k) (Eq. 4.7 with W = W_o,
/// Eq. 4.21 with W = W^o) for k = s … N − 1, one column per sample.
/// `y` is N × m, `u` is N × l.
pub fn primary_residuals(w: MatRef<'_, f64>, h: MatRef<'_, f64>, y: MatRef<'_, f64>, u: MatRef<'_, f64>, s: usize) -> Mat<f64> {
    let ys = stacked(y, s);
    let us = stacked(u, s);
    let wh = w * h;
    w * ys - wh * us
}

/// Covariance of the (EWMA-filtered) primary residual W [G_s p_{s−1}(k−1) +
/// o_s(k)] from the noise covariances.
///
/// λ = 1 (no filter) gives Eq. 4.8, W (G_s R_{s,p} G_sᵀ + R_{s,o}) Wᵀ, with
/// R_{s,p} = I_s ⊗ R_p and R_{s,o} = I_{s+1} ⊗ R_o; with W = W^o (which
/// annihilates G_s) it is Eq. 4.22. The residual is an MA(s) process, not
/// white, so the EWMA f(k) = (1−λ) f(k−1) + λ e(k) does not simply scale
/// it by λ/(2−λ): with Γ_e(j) = E[e(k) e(k−j)ᵀ] and β = 1 − λ,
///
/// Cov f = λ/(2−λ) · [Γ_e(0) + Σ_{j=1}^{s} β^j (Γ_e(j) + Γ_e(j)ᵀ)],
///
/// where Γ_e(j) = W [G (T_j ⊗ R_p) Gᵀ + S_j ⊗ R_o] Wᵀ and S_j, T_j are the
/// (s+1)- and s-square shift matrices with ones at (i, i + j).
pub fn residual_covariance(
    w: MatRef<'_, f64>,
    g: MatRef<'_, f64>,
    r_o: MatRef<'_, f64>,
    r_p: MatRef<'_, f64>,
    s: usize,
    lambda: f64,
) -> Mat<f64> {
    let (m, n) = (r_o.nrows(), r_p.nrows());
    let ms = m * (s + 1);
    let gammas: Vec<Mat<f64>> = (0..=s)
        .map(|j| {
            // S_j ⊗ R_o: R_o at block (i, i + j); T_j ⊗ R_p: R_p at block (a, a + j).
            let so = Mat::<f64>::from_fn(ms, ms, |r, c| if c / m == r / m + j { r_o[(r % m, c % m)] } else { 0.0 });
            let tp = Mat::<f64>::from_fn(n * s, n * s, |r, c| if c / n == r / n + j { r_p[(r % n, c % n)] } else { 0.0 });
            w * (g * &tp * g.transpose() + so) * w.transpose()
        })
        .collect();
    linalg::ewma_covariance(&gammas, lambda)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn thesis_model() -> Model {
        Model::new(
            faer::mat![[0.6082, -0.0100], [2.2668, 0.0364]],
            faer::mat![[0.5602, 0.0008], [1.3760, 0.3026]],
            faer::mat![[1.0, 0.0], [0.0, 1.0], [1.0, 0.0], [0.0, 1.0]],
        )
        .unwrap()
    }

    #[test]
    fn stacked_equation_holds_for_a_noise_free_run() {
        // y_s(k) = Γ_s x(k−s) + H_s u_s(k) + G_s p_{s−1}(k−1) exactly (Eq. 4.5).
        let m = thesis_model();
        let s = 2;
        let p = parity_matrices(&m, s);
        let nk = 12;
        let u = Mat::<f64>::from_fn(nk, 2, |k, i| ((k * 5 + i * 3) % 7) as f64 - 3.0);
        let pn = Mat::<f64>::from_fn(nk, 2, |k, i| 0.1 * ((k * 3 + i) % 4) as f64);
        let mut x = vec![Mat::<f64>::from_fn(2, 1, |i, _| i as f64 + 0.5)];
        let mut y = Mat::<f64>::zeros(nk, 4);
        for k in 0..nk {
            let yk = m.c() * &x[k];
            for i in 0..4 {
                y[(k, i)] = yk[(i, 0)];
            }
            let next = m.a() * &x[k] + m.b() * u.as_ref().subrows(k, 1).transpose() + pn.as_ref().subrows(k, 1).transpose();
            x.push(next);
        }
        let ys = stacked(y.as_ref(), s);
        let us = stacked(u.as_ref(), s);
        let ps = stacked(pn.as_ref(), s - 1);
        for k in s..nk {
            let j = k - s;
            let rhs = &p.gamma * &x[k - s] + &p.h * us.as_ref().subcols(j, 1) + &p.g * ps.as_ref().subcols(j, 1);
            assert!((ys.as_ref().subcols(j, 1) - rhs).norm_max() < 1e-12);
        }
    }

    #[test]
    fn null_spaces_annihilate_and_have_the_errata_dimensions() {
        let m = thesis_model();
        let p = parity_matrices(&m, 2);
        let wo = left_null_space(p.gamma.as_ref(), 1e-10, "Γ").unwrap();
        assert_eq!((wo.rank, wo.basis.nrows(), wo.basis.ncols()), (2, 10, 12));
        assert!((&wo.basis * &p.gamma).norm_max() < 1e-12);
        assert!((&wo.basis * wo.basis.transpose() - Mat::<f64>::identity(10, 10)).norm_max() < 1e-12);
        let psi = p.psi();
        let wu = left_null_space(psi.as_ref(), 1e-10, "Ψ").unwrap();
        assert_eq!((wu.rank, wu.basis.nrows()), (6, 6));
        assert!((&wu.basis * &psi).norm_max() < 1e-12);
    }

    #[test]
    fn unfiltered_covariance_is_eq_4_8() {
        let m = thesis_model();
        let p = parity_matrices(&m, 2);
        let w = left_null_space(p.gamma.as_ref(), 1e-10, "Γ").unwrap().basis;
        let r_o = Mat::<f64>::from_fn(4, 4, |i, j| if i == j { 0.01 * (i + 1) as f64 } else { 0.0 });
        let r_p = faer::mat![[0.02, 0.005], [0.005, 0.03]];
        let got = residual_covariance(w.as_ref(), p.g.as_ref(), r_o.as_ref(), r_p.as_ref(), 2, 1.0);
        let rsp = Mat::<f64>::from_fn(4, 4, |i, j| if i / 2 == j / 2 { r_p[(i % 2, j % 2)] } else { 0.0 });
        let rso = Mat::<f64>::from_fn(12, 12, |i, j| if i / 4 == j / 4 { r_o[(i % 4, j % 4)] } else { 0.0 });
        let want = &w * (&p.g * rsp * p.g.transpose() + rso) * w.transpose();
        assert!((got - want).norm_max() < 1e-14);
    }

    #[test]
    fn model_shapes_are_checked() {
        let e = Model::new(Mat::zeros(2, 2), Mat::zeros(3, 1), Mat::zeros(1, 2)).unwrap_err();
        assert!(e.to_string().contains("B is 3×1"), "{e}");
        let e = Model::new(faer::mat![[f64::NAN]], Mat::zeros(1, 1), Mat::zeros(1, 1)).unwrap_err();
        assert!(e.to_string().contains("A[0, 0]"), "{e}");
    }
}
