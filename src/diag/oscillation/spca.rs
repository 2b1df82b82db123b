//! Spectral principal component analysis (Thornhill et al. 2002), the
//! baseline the thesis compares the spectral envelope with (§2.2.4, §2.5.2,
//! §2.6.2).
//!
//! Rows of the data matrix are the tags' power spectra "over a range of
//! frequencies up to one-half of the sampling frequency" (§2.2.4); a PCA of
//! that matrix gives orthonormal basis spectra (the BVs of Figures 2.2, 2.7,
//! 2.11) and per-tag scores (the score plots of Figures 2.3, 2.8, 2.12) in
//! which tags with similar spectra cluster.
//!
//! Here, for m tags × n samples:
//!
//! 1. each tag is detrended ([`SpcaOptions::detrend`], default mean) and its
//!    smoothed auto-spectrum P_j(ω_k) taken at the Fourier frequencies
//!    ω_k = k/n, k = 1 … ⌊n/2⌋ (`MultiDft::auto_spectrum`, Eq. 2.8 with
//!    [`SpcaOptions::kernel`]);
//! 2. each spectrum is scaled to unit total power over those frequencies,
//!    Σ_k P_j(ω_k) = 1, so tags of different units and variances compare by
//!    spectral *shape* (Thornhill et al. normalise each spectrum);
//! 3. the m × ⌊n/2⌋ matrix Y (not mean-centred by default,
//!    [`SpcaOptions::centre`]) is decomposed by a thin SVD (faer),
//!    Y = U S Vᵀ: the basis spectra are the columns of V, the scores U S
//!    (tag j's coordinates, row j of Y projected on each basis spectrum),
//!    and the explained fractions s_i² / Σ s². Without centring the first
//!    basis spectrum is close to the average spectrum and non-negative,
//!    later ones have negative parts — the "non-causal" negative spectra the
//!    thesis objects to (§2.2.4). Signs: every basis spectrum has a
//!    non-negative sum (its largest-modulus entry positive if the sum is 0).
//!
//! [`SpectralPca::clusters`] groups tags whose score vectors point the same
//! way (Thornhill et al.'s clustering in the score plot). Choices in
//! `docs/oscillation.md`.
//!
//! # References
//! N. F. Thornhill, S. L. Shah, B. Huang, A. Vishnubhotla, "Spectral
//! principal component analysis of dynamic process data", *Control
//! Engineering Practice* 10 (2002) 833–846.
//!
//! ```
//! use forensics::diag::oscillation::{spectral_pca, SpcaOptions};
//! let n = 512;
//! let sine = |f: f64, p: f64| (0..n).map(move |t| (2.0 * std::f64::consts::PI * f * t as f64 + p).sin());
//! let cols: Vec<Vec<f64>> = vec![sine(0.1, 0.0).collect(), sine(0.1, 1.0).map(|v| 3.0 * v).collect(), sine(0.3, 0.0).collect()];
//! let p = spectral_pca(&cols, &SpcaOptions::default()).unwrap();
//! assert!((p.explained_variance.iter().sum::<f64>() - 1.0).abs() < 1e-12);
//! assert_eq!(p.clusters(10.0), vec![vec![0, 1], vec![2]]); // same shape, whatever the amplitude
//! ```

use faer::Mat;
use serde::{Deserialize, Serialize};

use crate::dsp::{Detrend, Kernel, MultiDft, Padding};
use crate::error::{Error, Result};

/// Options of [`spectral_pca`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct SpcaOptions {
    /// Smoothing kernel of each tag's spectrum (Eq. 2.8). Default:
    /// triangular r = 1, the envelope's default, so both methods see the
    /// same spectra.
    pub kernel: Kernel,
    /// What each tag loses before its DFT. Default: [`Detrend::Mean`].
    pub detrend: Detrend,
    /// Keep the fewest components whose explained fractions add up to at
    /// least this. Default: 0.95.
    pub variance_target: f64,
    /// Keep at most this many components. Default: 5.
    pub max_components: usize,
    /// Subtract the mean spectrum (column means of Y) before the SVD.
    /// Default: `false` (Thornhill et al.'s spectra are not centred; the
    /// first basis spectrum then carries the common shape).
    pub centre: bool,
}

impl Default for SpcaOptions {
    fn default() -> Self {
        SpcaOptions { kernel: Kernel::triangular(1), detrend: Detrend::Mean, variance_target: 0.95, max_components: 5, centre: false }
    }
}

impl SpcaOptions {
    /// Set [`kernel`](Self::kernel).
    pub fn with_kernel(mut self, kernel: Kernel) -> Self {
        self.kernel = kernel;
        self
    }
    /// Set [`variance_target`](Self::variance_target).
    pub fn with_variance_target(mut self, target: f64) -> Self {
        self.variance_target = target;
        self
    }
    /// Set [`max_components`](Self::max_components).
    pub fn with_max_components(mut self, max: usize) -> Self {
        self.max_components = max;
        self
    }
    /// Set [`centre`](Self::centre).
    pub fn with_centre(mut self, centre: bool) -> Self {
        self.centre = centre;
        self
    }

    /// Check the options.
    ///
    /// # Errors
    /// [`Error::BadOption`] unless 0 < `variance_target` ≤ 1 and `max_components` ≥ 1.
    pub fn validate(&self) -> Result<()> {
        if !(self.variance_target > 0.0 && self.variance_target <= 1.0) {
            return Err(Error::BadOption { option: "spca.variance_target", detail: format!("{} is not in (0, 1]", self.variance_target) });
        }
        if self.max_components == 0 {
            return Err(Error::BadOption { option: "spca.max_components", detail: "keep at least 1 component".into() });
        }
        Ok(())
    }
}

/// U, S, V of a thin SVD.
type ThinSvd = (Mat<f64>, faer::diag::Diag<f64>, Mat<f64>);

/// Thin SVD on one thread. faer's `thin_svd` follows the global (rayon)
/// parallelism, and its block splits change the last bits of the singular
/// values with the thread count; reports must be byte-identical whatever
/// the machine (tests/it/cli/determinism.rs).
fn thin_svd_seq(a: faer::MatRef<'_, f64>) -> std::result::Result<ThinSvd, faer::linalg::svd::SvdError> {
    use faer::dyn_stack::{MemBuffer, MemStack};
    use faer::linalg::svd::ComputeSvdVectors;
    let (m, n) = a.shape();
    let size = m.min(n);
    let mut u = Mat::zeros(m, size);
    let mut v = Mat::zeros(n, size);
    let mut s = faer::diag::Diag::zeros(size);
    let par = faer::Par::Seq;
    let thin = ComputeSvdVectors::Thin;
    let mut mem = MemBuffer::new(faer::linalg::svd::svd_scratch::<f64>(m, n, thin, thin, par, Default::default()));
    faer::linalg::svd::svd(a, s.as_mut(), Some(u.as_mut()), Some(v.as_mut()), par, MemStack::new(&mut mem), Default::default())?;
    Ok((u, s, v))
}

/// The spectral PCA of one window (Thornhill et al. 2002).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SpectralPca {
    /// ω_k = k/N, k = 1 … ⌊N/2⌋, cycles per sample: the columns of Y.
    pub frequencies: Vec<f64>,
    /// s_i² / Σ s² of *every* component (min(m, ⌊N/2⌋) of them), descending,
    /// summing to 1; the first `components.len()` are kept.
    pub explained_variance: Vec<f64>,
    /// The kept basis spectra (BVs), one per component, each of unit length
    /// over `frequencies`.
    pub components: Vec<Vec<f64>>,
    /// scores\[j\]\[c\]: tag j's coordinate on kept component c (row j of Y
    /// projected on basis spectrum c).
    pub scores: Vec<Vec<f64>>,
    /// Whether Y was mean-centred.
    pub centred: bool,
}

impl SpectralPca {
    /// Group tags whose score vectors (over the kept components) lie within
    /// `max_angle_deg` degrees of each other — tags with the same spectral
    /// shape, whatever their amplitude.
    ///
    /// Greedy and deterministic: tags are taken by decreasing score norm;
    /// each joins the first group whose *first* member (its seed, the
    /// strongest) is within the angle, else starts a group. Groups are
    /// returned in seed order, members in tag order. A tag with a zero score
    /// vector is a group of its own.
    pub fn clusters(&self, max_angle_deg: f64) -> Vec<Vec<usize>> {
        let cos_min = max_angle_deg.to_radians().cos();
        let norm = |v: &[f64]| v.iter().map(|x| x * x).sum::<f64>().sqrt();
        let mut order: Vec<usize> = (0..self.scores.len()).collect();
        order.sort_by(|&a, &b| norm(&self.scores[b]).total_cmp(&norm(&self.scores[a])).then(a.cmp(&b)));
        let mut groups: Vec<Vec<usize>> = Vec::new();
        for j in order {
            let sj = &self.scores[j];
            let nj = norm(sj);
            let home = groups.iter_mut().find(|g| {
                let s0 = &self.scores[g[0]];
                let d = norm(s0) * nj;
                d > 0.0 && s0.iter().zip(sj).map(|(a, b)| a * b).sum::<f64>() / d >= cos_min
            });
            match home {
                Some(g) => g.push(j),
                None => groups.push(vec![j]),
            }
        }
        for g in &mut groups {
            g.sort_unstable();
        }
        groups
    }
}

/// Spectral PCA of equally long tag columns (see the module docs).
///
/// # Errors
/// [`Error::EmptySelection`] for no columns, [`Error::BadLayout`] for unequal
/// lengths, [`Error::NotNumeric`] for a non-finite value, [`Error::BadOption`]
/// for invalid options or fewer than 4 samples, [`Error::Singular`] for a
/// column with no power after detrending (constant: leave it out) or when
/// the SVD does not converge.
pub fn spectral_pca<C: AsRef<[f64]>>(columns: &[C], opts: &SpcaOptions) -> Result<SpectralPca> {
    opts.validate()?;
    if columns.first().is_some_and(|c| c.as_ref().len() < 4) {
        return Err(Error::BadOption {
            option: "window",
            detail: format!("{} samples are too few for spectral PCA (at least 4 needed)", columns[0].as_ref().len()),
        });
    }
    let dft = MultiDft::new(columns, opts.detrend, Padding::None)?;
    let (m, nf) = (dft.n_series(), dft.n_freqs());
    let frequencies: Vec<f64> = (1..=nf).map(|k| dft.frequency(k)).collect();
    let mut y = Mat::<f64>::zeros(m, nf);
    for j in 0..m {
        let p = dft.auto_spectrum(j, &opts.kernel);
        let total: f64 = p.iter().sum();
        let ms = columns[j].as_ref().iter().map(|v| v * v).sum::<f64>() / dft.n_samples() as f64;
        // Inputs are finite (checked by MultiDft::new), so is `total`.
        if total <= 1e-28 * ms.max(f64::MIN_POSITIVE) * nf as f64 {
            return Err(Error::Singular {
                what: format!("power spectrum of column {j} (no variation after detrending; leave constant tags out)"),
                condition: f64::INFINITY,
            });
        }
        for (k, v) in p.iter().enumerate() {
            y[(j, k)] = v / total;
        }
    }
    if opts.centre {
        for k in 0..nf {
            let mean = (0..m).map(|j| y[(j, k)]).sum::<f64>() / m as f64;
            for j in 0..m {
                y[(j, k)] -= mean;
            }
        }
    }
    let (u, s, v) = thin_svd_seq(y.as_ref()).map_err(|_| Error::Singular {
        what: format!("spectral PCA matrix ({m} tags × {nf} frequencies; SVD did not converge)"),
        condition: f64::INFINITY,
    })?;
    let s = s.column_vector();
    let (u, v) = (u.as_ref(), v.as_ref());
    let r = m.min(nf);
    let ss: f64 = (0..r).map(|i| s[i] * s[i]).sum();
    if ss <= 0.0 {
        // Only possible when centring identical spectra.
        return Err(Error::Singular { what: "spectral PCA matrix (all spectra equal after centring)".into(), condition: f64::INFINITY });
    }
    let explained_variance: Vec<f64> = (0..r).map(|i| s[i] * s[i] / ss).collect();
    let mut kept = 0;
    let mut cum = 0.0;
    while kept < r.min(opts.max_components) && (kept == 0 || cum < opts.variance_target - 1e-12) {
        cum += explained_variance[kept];
        kept += 1;
    }
    let mut components = Vec::with_capacity(kept);
    let mut scores = vec![Vec::with_capacity(kept); m];
    for c in 0..kept {
        let mut bv: Vec<f64> = (0..nf).map(|k| v[(k, c)]).collect();
        let sum: f64 = bv.iter().sum();
        let big = bv.iter().copied().fold(0.0f64, |a, b| if b.abs() > a.abs() { b } else { a });
        let flip = if sum.abs() > 1e-12 * bv.iter().map(|x| x.abs()).sum::<f64>() { sum < 0.0 } else { big < 0.0 };
        let sign = if flip { -1.0 } else { 1.0 };
        for b in &mut bv {
            *b *= sign;
        }
        for (j, row) in scores.iter_mut().enumerate() {
            row.push(sign * u[(j, c)] * s[c]);
        }
        components.push(bv);
    }
    Ok(SpectralPca { frequencies, explained_variance, components, scores, centred: opts.centre })
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use std::f64::consts::PI;

    /// Tags 0–2 share a 0.1 cycles/sample oscillation (different amplitudes,
    /// phases), tag 3 oscillates at 0.3, tags 4–5 are white noise.
    fn data(seed: u64) -> Vec<Vec<f64>> {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let n = 2048;
        let spec: [(f64, f64); 6] = [(0.1, 1.0), (0.1, 2.0), (0.1, 0.7), (0.3, 1.0), (0.0, 0.0), (0.0, 0.0)];
        spec.iter()
            .enumerate()
            .map(|(j, &(f, a))| {
                (0..n)
                    .map(|t| a * (2.0 * PI * f * t as f64 + j as f64).sin() + 0.5 * rng.sample::<f64, _>(rand_distr::StandardNormal))
                    .collect()
            })
            .collect()
    }

    #[test]
    fn shared_oscillation_loads_on_the_first_component() {
        for seed in 0..5 {
            let cols = data(seed);
            let p = spectral_pca(&cols, &SpcaOptions::default()).unwrap();
            assert_eq!(p.frequencies.len(), 1024);
            assert!((p.frequencies[204] - 205.0 / 2048.0).abs() < 1e-15);
            assert!((p.explained_variance.iter().sum::<f64>() - 1.0).abs() < 1e-12);
            assert!(p.explained_variance.windows(2).all(|w| w[0] >= w[1]));
            assert_eq!(p.explained_variance.len(), 6);
            assert!(!p.components.is_empty() && p.components.len() <= 5);
            assert!(p.scores.iter().all(|s| s.len() == p.components.len()));
            // The first basis spectrum peaks at 0.1 and is the common shape.
            let bv1 = &p.components[0];
            let kmax = (0..bv1.len()).max_by(|&a, &b| bv1[a].total_cmp(&bv1[b])).unwrap();
            assert!((p.frequencies[kmax] - 0.1).abs() < 2.0 / 2048.0, "seed {seed}: BV1 peaks at {}", p.frequencies[kmax]);
            let norm: f64 = bv1.iter().map(|x| x * x).sum();
            assert!((norm - 1.0).abs() < 1e-10);
            // Tags 0–2 load on it, the noise tags hardly.
            let s1: Vec<f64> = p.scores.iter().map(|s| s[0]).collect();
            let weakest = s1[..3].iter().copied().fold(f64::INFINITY, f64::min);
            for j in [4, 5] {
                assert!(s1[j].abs() * 5.0 < weakest, "seed {seed}: noise tag {j} scores {} vs {weakest}", s1[j]);
            }
            // The 0.3 tag is elsewhere.
            assert!(s1[3].abs() * 5.0 < weakest, "seed {seed}: {s1:?}");
            // Same-shape tags cluster together, the others apart.
            let g = p.clusters(15.0);
            assert!(g.contains(&vec![0, 1, 2]), "seed {seed}: {g:?}");
            assert!(g.iter().all(|c| !c.contains(&3) || c == &vec![3]), "seed {seed}: {g:?}");
        }
    }

    #[test]
    fn centring_and_options() {
        let cols = data(9);
        let c = spectral_pca(&cols, &SpcaOptions::default().with_centre(true)).unwrap();
        assert!(c.centred);
        assert!((c.explained_variance.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        // Centred scores add up to zero over the tags.
        for comp in 0..c.components.len() {
            assert!(c.scores.iter().map(|s| s[comp]).sum::<f64>().abs() < 1e-12);
        }
        let one = spectral_pca(&cols, &SpcaOptions::default().with_max_components(1)).unwrap();
        assert_eq!(one.components.len(), 1);
        let all = spectral_pca(&cols, &SpcaOptions::default().with_variance_target(1.0).with_max_components(10)).unwrap();
        assert_eq!(all.components.len(), 6);
        // Scores reproduce Y: Σ_c score · BV = the normalised spectrum, which sums to 1.
        for s in &all.scores {
            let total: f64 = (0..1024).map(|k| (0..6).map(|c| s[c] * all.components[c][k]).sum::<f64>()).sum();
            assert!((total - 1.0).abs() < 1e-9, "{total}");
        }
        assert!(SpcaOptions::default().with_variance_target(0.0).validate().is_err());
        assert!(SpcaOptions::default().with_max_components(0).validate().is_err());
        let mut cols = cols;
        cols[2] = vec![4.0; 2048];
        assert!(matches!(spectral_pca(&cols, &SpcaOptions::default()), Err(Error::Singular { .. })));
        let j = serde_json::to_value(&one).unwrap();
        assert!(j["explained_variance"].is_array() && j["components"][0].is_array() && j["frequencies"].is_array());
    }

    #[test]
    fn rescaling_a_tag_changes_nothing() {
        let mut cols = data(3);
        let a = spectral_pca(&cols, &SpcaOptions::default()).unwrap();
        for v in &mut cols[1] {
            *v = 1000.0 * *v + 7.0;
        }
        let b = spectral_pca(&cols, &SpcaOptions::default()).unwrap();
        for (x, y) in a.explained_variance.iter().zip(&b.explained_variance) {
            assert!((x - y).abs() < 1e-10);
        }
        for (x, y) in a.scores.iter().flatten().zip(b.scores.iter().flatten()) {
            assert!((x - y).abs() < 1e-9);
        }
    }
}
