//! Smoothing kernels for periodogram averaging (Eq. 2.8).
//!
//! A [`Kernel`] holds symmetric, non-negative weights h₋ᵣ … hᵣ that sum to 1.
//! The smoothed periodogram is P̂(ω_k) = Σ_{|j|≤r} h_j I(ω_{k+j}) (Eq. 2.8).
//!
//! ```
//! use forensics::dsp::Kernel;
//! let k = Kernel::triangular(2); // {1, 2, 3, 2, 1}/9, §2.2.4
//! assert_eq!(k.half_width(), 2);
//! assert!((k.weight(0) - 3.0 / 9.0).abs() < 1e-15);
//! assert!((k.sum_of_squares() - 19.0 / 81.0).abs() < 1e-15);
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Symmetric smoothing weights h₋ᵣ … hᵣ, non-negative, summing to 1 (Eq. 2.8).
///
/// In configuration files a kernel is written as one of
/// `"identity"`, `{ triangular = r }`, `{ daniell = m }`,
/// `{ modified_daniell = [m1, m2, …] }` (the convolution, as R's
/// `kernel("modified.daniell", c(m1, m2))`) or `{ weights = [h₋ᵣ, …, hᵣ] }`;
/// it is always written back as `{ weights = [...] }`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(try_from = "KernelSpec", into = "KernelSpec")]
pub struct Kernel {
    /// h₋ᵣ … hᵣ (length 2r + 1).
    weights: Vec<f64>,
}

/// How a kernel is written in configuration files (see [`Kernel`]).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum KernelSpec {
    /// No smoothing: the raw periodogram (h₀ = 1).
    Identity,
    /// The thesis's triangular weights of half-width r (Remark 2.2.1).
    Triangular(usize),
    /// Daniell (moving average) weights 1/(2m + 1) of half-width m.
    Daniell(usize),
    /// Convolution of modified Daniell kernels of the given half-widths.
    ModifiedDaniell(Vec<usize>),
    /// Explicit weights h₋ᵣ … hᵣ.
    Weights(Vec<f64>),
}

impl TryFrom<KernelSpec> for Kernel {
    type Error = String;
    fn try_from(spec: KernelSpec) -> std::result::Result<Kernel, String> {
        Ok(match spec {
            KernelSpec::Identity => Kernel::identity(),
            KernelSpec::Triangular(r) => Kernel::triangular(r),
            KernelSpec::Daniell(m) => Kernel::daniell(m),
            KernelSpec::ModifiedDaniell(ms) => {
                if ms.is_empty() || ms.contains(&0) {
                    return Err("modified_daniell needs half-widths ≥ 1, e.g. [2] or [2, 2]".into());
                }
                ms.iter().fold(Kernel::identity(), |k, &m| k.convolve(&Kernel::modified_daniell(m)))
            }
            KernelSpec::Weights(w) => Kernel::from_weights(w).map_err(|e| e.to_string())?,
        })
    }
}

impl From<Kernel> for KernelSpec {
    fn from(k: Kernel) -> KernelSpec {
        KernelSpec::Weights(k.weights)
    }
}

impl Kernel {
    /// No smoothing (h₀ = 1): the raw periodogram.
    pub fn identity() -> Kernel {
        Kernel { weights: vec![1.0] }
    }

    /// The thesis's triangular weights h_j = (r − |j| + 1)/(r + 1)², |j| ≤ r
    /// (Remark 2.2.1): r = 1 gives {1/4, 1/2, 1/4}, r = 2 gives {1, 2, 3, 2, 1}/9.
    /// r = 0 is the identity.
    pub fn triangular(r: usize) -> Kernel {
        let d = ((r + 1) * (r + 1)) as f64;
        let weights = (0..=2 * r).map(|i| (r + 1 - i.abs_diff(r)) as f64 / d).collect();
        Kernel { weights }
    }

    /// Daniell (flat) weights h_j = 1/(2m + 1), |j| ≤ m. m = 0 is the identity.
    pub fn daniell(m: usize) -> Kernel {
        let w = 1.0 / (2 * m + 1) as f64;
        Kernel { weights: vec![w; 2 * m + 1] }
    }

    /// Modified Daniell weights as R's `kernel("modified.daniell", m)`:
    /// h_j = 1/(2m) for |j| < m and 1/(4m) at |j| = m (m = 1: {1/4, 1/2, 1/4};
    /// m = 2: {1, 2, 2, 2, 1}/8). m = 0 is the identity.
    pub fn modified_daniell(m: usize) -> Kernel {
        if m == 0 {
            return Kernel::identity();
        }
        let inner = 1.0 / (2 * m) as f64;
        let weights = (0..=2 * m).map(|i| if i == 0 || i == 2 * m { inner / 2.0 } else { inner }).collect();
        Kernel { weights }
    }

    /// The kernel R astsa's `mvspec`/`specenv` build from `spans`:
    /// the convolution of `modified_daniell(s / 2)` over the spans
    /// (`spans = [3]` gives {1/4, 1/2, 1/4}; `[5, 5]` gives
    /// {1, 4, 8, 12, 14, 12, 8, 4, 1}/64). An empty list is the identity.
    ///
    /// # Errors
    /// [`Error::BadOption`] if a span is below 2 (R rejects half-width 0).
    pub fn from_spans(spans: &[usize]) -> Result<Kernel> {
        let mut k = Kernel::identity();
        for &s in spans {
            if s < 2 {
                return Err(Error::BadOption {
                    option: "spans",
                    detail: format!("span {s} is too small; spans are odd widths ≥ 3 (e.g. 3 or 5,5)"),
                });
            }
            k = k.convolve(&Kernel::modified_daniell(s / 2));
        }
        Ok(k)
    }

    /// Kernel from explicit weights h₋ᵣ … hᵣ.
    ///
    /// # Errors
    /// [`Error::BadOption`] unless the length is odd, every weight finite and
    /// ≥ 0, the weights symmetric (to 1e-12) and summing to 1 (to 1e-9). They
    /// are rescaled to sum to 1 exactly.
    pub fn from_weights(weights: Vec<f64>) -> Result<Kernel> {
        let bad = |detail: String| Error::BadOption { option: "kernel", detail };
        if weights.len().is_multiple_of(2) {
            return Err(bad(format!("{} weights; a symmetric kernel has an odd number (2r + 1)", weights.len())));
        }
        if let Some(w) = weights.iter().find(|w| !w.is_finite() || **w < 0.0) {
            return Err(bad(format!("weight {w} is negative or not finite")));
        }
        let n = weights.len();
        if (0..n / 2).any(|i| (weights[i] - weights[n - 1 - i]).abs() > 1e-12) {
            return Err(bad("weights are not symmetric (h_j = h_-j, Eq. 2.8)".into()));
        }
        let s: f64 = weights.iter().sum();
        if (s - 1.0).abs() > 1e-9 {
            return Err(bad(format!("weights sum to {s}, not 1 (Eq. 2.8)")));
        }
        Ok(Kernel { weights: weights.iter().map(|w| w / s).collect() })
    }

    /// The convolution of two kernels (smoothing twice).
    pub fn convolve(&self, other: &Kernel) -> Kernel {
        let (a, b) = (&self.weights, &other.weights);
        let mut w = vec![0.0; a.len() + b.len() - 1];
        for (i, x) in a.iter().enumerate() {
            for (j, y) in b.iter().enumerate() {
                w[i + j] += x * y;
            }
        }
        Kernel { weights: w }
    }

    /// Half-width r (the kernel has 2r + 1 weights).
    pub fn half_width(&self) -> usize {
        self.weights.len() / 2
    }

    /// Number of weights, 2r + 1.
    pub fn len(&self) -> usize {
        self.weights.len()
    }

    /// Always false: a kernel has at least one weight.
    pub fn is_empty(&self) -> bool {
        false
    }

    /// h_j for |j| ≤ r, 0 outside.
    pub fn weight(&self, j: isize) -> f64 {
        let r = self.half_width() as isize;
        if j.abs() > r { 0.0 } else { self.weights[(j + r) as usize] }
    }

    /// The weights h₋ᵣ … hᵣ.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Σ h_j², the variance factor of the smoothed periodogram; ν_n of
    /// §2.3.1 is built from it (Eq. 2.12).
    pub fn sum_of_squares(&self) -> f64 {
        self.weights.iter().map(|w| w * w).sum()
    }

    /// 1/Σ h_j², the equivalent number of averaged periodogram ordinates
    /// (R's `Lh`).
    pub fn equivalent_terms(&self) -> f64 {
        1.0 / self.sum_of_squares()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sums_to_one(k: &Kernel) {
        let s: f64 = k.weights().iter().sum();
        assert!((s - 1.0).abs() < 1e-15, "{k:?} sums to {s}");
        let n = k.len();
        for i in 0..n {
            assert!((k.weights()[i] - k.weights()[n - 1 - i]).abs() < 1e-16);
        }
    }

    #[test]
    fn kernels_sum_to_one() {
        for r in 0..6 {
            sums_to_one(&Kernel::triangular(r));
            sums_to_one(&Kernel::daniell(r));
            sums_to_one(&Kernel::modified_daniell(r));
        }
        sums_to_one(&Kernel::from_spans(&[5, 5]).unwrap());
        sums_to_one(&Kernel::from_spans(&[3, 5, 7]).unwrap());
    }

    #[test]
    fn thesis_weights() {
        assert_eq!(Kernel::triangular(1).weights(), &[0.25, 0.5, 0.25]);
        let k2 = Kernel::triangular(2);
        for (w, e) in k2.weights().iter().zip([1.0, 2.0, 3.0, 2.0, 1.0]) {
            assert!((w - e / 9.0).abs() < 1e-16);
        }
        assert!((k2.sum_of_squares() - 19.0 / 81.0).abs() < 1e-15);
        assert_eq!(Kernel::triangular(0), Kernel::identity());
    }

    #[test]
    fn r_modified_daniell() {
        assert_eq!(Kernel::modified_daniell(1).weights(), &[0.25, 0.5, 0.25]);
        assert_eq!(Kernel::modified_daniell(2).weights(), &[0.125, 0.25, 0.25, 0.25, 0.125]);
        let k = Kernel::from_spans(&[5, 5]).unwrap();
        let expect = [1.0, 4.0, 8.0, 12.0, 14.0, 12.0, 8.0, 4.0, 1.0];
        for (w, e) in k.weights().iter().zip(expect) {
            assert!((w - e / 64.0).abs() < 1e-16);
        }
        // R's mvspec reports Lh = 1/Σh² ≈ 6.34 for spans c(5, 5).
        assert!((k.equivalent_terms() - 6.34).abs() < 0.005, "{}", k.equivalent_terms());
        assert!(Kernel::from_spans(&[1]).is_err());
    }

    #[test]
    fn from_weights_validates() {
        assert!(Kernel::from_weights(vec![0.25, 0.5, 0.25]).is_ok());
        assert!(Kernel::from_weights(vec![0.5, 0.5]).is_err());
        assert!(Kernel::from_weights(vec![0.2, 0.5, 0.3]).is_err());
        assert!(Kernel::from_weights(vec![0.3, 0.5, 0.3]).is_err());
        assert!(Kernel::from_weights(vec![-0.25, 1.5, -0.25]).is_err());
    }

    #[test]
    fn serde_forms() {
        #[derive(Deserialize)]
        struct W {
            kernel: Kernel,
        }
        let w: W = toml::from_str("kernel = { triangular = 2 }").unwrap();
        assert_eq!(w.kernel, Kernel::triangular(2));
        let w: W = toml::from_str("kernel = { modified_daniell = [2, 2] }").unwrap();
        assert_eq!(w.kernel, Kernel::from_spans(&[5, 5]).unwrap());
        let w: W = toml::from_str("kernel = \"identity\"").unwrap();
        assert_eq!(w.kernel, Kernel::identity());
        assert!(toml::from_str::<W>("kernel = { weights = [0.5, 0.5] }").is_err());
        let back = serde_json::to_string(&Kernel::triangular(1)).unwrap();
        assert_eq!(back, r#"{"weights":[0.25,0.5,0.25]}"#);
    }
}
