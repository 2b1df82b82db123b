//! The lower one-sided tabular CUSUM of §5.6 (Eqs. 5.42–5.43; Montgomery &
//! Runger 1994):
//!
//! ```text
//! s_L(t) = max[0, (x_tar − K) − x(t) + s_L(t − 1)],   s_L(start − 1) = 0
//! ```
//!
//! for x = η (algorithm 1) or x = μ (algorithm 2). A negative mean shift of x
//! is signalled when s_L(t) > H. With σ the standard deviation of x over a
//! reference stretch where no change is assumed, the thesis uses x_tar = 0,
//! K = 0.5σ and H = 5σ (good average run length against a 1σ shift).
//!
//! ```
//! use forensics::diag::validation::cusum::lower_cusum;
//! // A shift to −1 after sample 3, K = 0.5: s_L grows by 0.5 per sample.
//! let x = [Some(0.0), Some(0.2), Some(-0.1), Some(-1.0), Some(-1.0)];
//! let s = lower_cusum(&x, 0.0, 0.5, 1);
//! assert_eq!(s, vec![None, Some(0.0), Some(0.0), Some(0.5), Some(1.0)]);
//! ```

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// Target and CUSUM constants in units of the reference σ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct CusumOptions {
    /// Target value η_tar or μ_tar. Default: 0 (§5.6).
    pub target: f64,
    /// Reference value K in units of σ. Default: 0.5 (§5.6).
    pub k_sigmas: f64,
    /// Decision interval H in units of σ. Default: 5 (§5.6; 4 is also given).
    pub h_sigmas: f64,
}

impl Default for CusumOptions {
    fn default() -> Self {
        CusumOptions { target: 0.0, k_sigmas: 0.5, h_sigmas: 5.0 }
    }
}

impl CusumOptions {
    /// Check the ranges.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the field.
    pub fn validate(&self) -> Result<()> {
        if !self.target.is_finite() {
            return Err(Error::BadOption { option: "divergence.cusum.target", detail: format!("must be finite, got {}", self.target) });
        }
        if !(self.k_sigmas.is_finite() && self.k_sigmas >= 0.0) {
            return Err(Error::BadOption { option: "divergence.cusum.k_sigmas", detail: format!("must be ≥ 0, got {}", self.k_sigmas) });
        }
        if !(self.h_sigmas.is_finite() && self.h_sigmas > 0.0) {
            return Err(Error::BadOption { option: "divergence.cusum.h_sigmas", detail: format!("must be > 0, got {}", self.h_sigmas) });
        }
        Ok(())
    }
}

/// A lower CUSUM run: its constants and s_L per sample.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct LowerCusum {
    /// Target x_tar.
    pub target: f64,
    /// Standard deviation σ of the statistic over the reference stretch.
    pub sigma: f64,
    /// Reference value K = k_sigmas · σ.
    pub k: f64,
    /// Decision interval H = h_sigmas · σ.
    pub h: f64,
    /// First sample of the CUSUM (s_L = 0 before it).
    pub start_sample: usize,
    /// s_L(t), `None` before `start_sample`.
    pub s_l: Vec<Option<f64>>,
}

impl LowerCusum {
    /// Run Eq. 5.42/5.43 on `x` from `start`, with σ taken over `reference`
    /// (sample indices, half-open).
    ///
    /// # Errors
    /// [`Error::BadOption`] for bad options; the `Err(String)` of
    /// [`reference_sigma`] as [`Error::BadOption`] on `cusum.reference`.
    pub fn run(x: &[Option<f64>], reference: std::ops::Range<usize>, start: usize, opts: &CusumOptions) -> Result<LowerCusum> {
        opts.validate()?;
        let sigma = reference_sigma(x, reference).map_err(|detail| Error::BadOption { option: "divergence.sigma_reference", detail })?;
        let (k, h) = (opts.k_sigmas * sigma, opts.h_sigmas * sigma);
        Ok(LowerCusum { target: opts.target, sigma, k, h, start_sample: start, s_l: lower_cusum(x, opts.target, k, start) })
    }

    /// Whether s_L(t) > H, per sample (false where s_L is undefined).
    pub fn above_limit(&self) -> Vec<bool> {
        self.s_l.iter().map(|s| s.is_some_and(|s| s > self.h)).collect()
    }
}

/// Sample standard deviation (n − 1) of the defined values of `x` in
/// `reference`.
///
/// # Errors
/// A sentence saying why σ is not usable: the stretch is outside `x`, has
/// fewer than two defined values, or σ is zero or not finite.
pub fn reference_sigma(x: &[Option<f64>], reference: std::ops::Range<usize>) -> std::result::Result<f64, String> {
    if reference.end > x.len() || reference.start >= reference.end {
        return Err(format!(
            "the σ reference stretch {}..{} is empty or outside the {} samples of the statistic",
            reference.start,
            reference.end,
            x.len()
        ));
    }
    let v: Vec<f64> = x[reference.clone()].iter().flatten().copied().filter(|v| v.is_finite()).collect();
    if v.len() < 2 {
        return Err(format!("the statistic has {} defined values in the σ reference stretch; need at least 2", v.len()));
    }
    let mean = v.iter().sum::<f64>() / v.len() as f64;
    let var = v.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (v.len() - 1) as f64;
    let sigma = var.sqrt();
    if !(sigma.is_finite() && sigma > 0.0) {
        return Err(format!("the statistic's standard deviation over the σ reference stretch is {sigma}: CUSUM limits K and H would be 0"));
    }
    Ok(sigma)
}

/// Eqs. 5.42–5.43: s_L(t) = max[0, (target − K) − x(t) + s_L(t−1)] for
/// t ≥ `start`, s_L(start − 1) = 0; `None` before `start`. A sample where x
/// is undefined leaves s_L unchanged.
pub fn lower_cusum(x: &[Option<f64>], target: f64, k: f64, start: usize) -> Vec<Option<f64>> {
    let mut s = 0.0;
    x.iter()
        .enumerate()
        .map(|(t, xi)| {
            if t < start {
                return None;
            }
            if let Some(v) = xi.filter(|v| v.is_finite()) {
                s = f64::max(0.0, (target - k) - v + s);
            }
            Some(s)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cusum_resets_at_zero_and_accumulates_negative_shifts() {
        let x: Vec<Option<f64>> = [1.0, 1.0, -2.0, -2.0, 3.0, 0.0].iter().map(|&v| Some(v)).collect();
        let s = lower_cusum(&x, 0.0, 0.5, 0);
        assert_eq!(s, vec![Some(0.0), Some(0.0), Some(1.5), Some(3.0), Some(0.0), Some(0.0)]);
        // Undefined samples carry s_L.
        let x = [Some(-2.0), None, Some(-2.0)];
        assert_eq!(lower_cusum(&x, 0.0, 0.5, 0), vec![Some(1.5), Some(1.5), Some(3.0)]);
    }

    #[test]
    fn limits_are_multiples_of_the_reference_sigma() {
        let x: Vec<Option<f64>> = (0..100).map(|i| Some(if i % 2 == 0 { 1.0 } else { -1.0 })).collect();
        let c = LowerCusum::run(&x, 0..100, 100, &CusumOptions::default()).unwrap();
        let sigma = (100.0f64 / 99.0).sqrt();
        assert!((c.sigma - sigma).abs() < 1e-12 && (c.k - 0.5 * sigma).abs() < 1e-12 && (c.h - 5.0 * sigma).abs() < 1e-12);
        assert!(c.s_l.iter().all(Option::is_none));
    }

    #[test]
    fn constant_or_missing_reference_is_refused() {
        let x = vec![Some(1.0); 10];
        assert!(reference_sigma(&x, 0..10).unwrap_err().contains("standard deviation"));
        assert!(reference_sigma(&x, 5..20).unwrap_err().contains("outside"));
        assert!(reference_sigma(&[None, None, Some(1.0)], 0..3).unwrap_err().contains("1 defined"));
        let bad = CusumOptions { h_sigmas: 0.0, ..Default::default() };
        assert!(matches!(bad.validate(), Err(Error::BadOption { option: "divergence.cusum.h_sigmas", .. })));
    }
}
