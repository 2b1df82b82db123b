//! χ² categorisation of the series oscillating at a frequency (§2.3.1,
//! Eqs. 2.12–2.13).
//!
//! At an oscillation frequency ω, series j oscillates when the hypothesis
//! β_{1,j}(ω) = 0 is rejected: 2|β̂_{1,j}|²/σ_j > χ²₂(α) (Eq. 2.13), σ_j the
//! j-th diagonal element of
//! V̂_β(ω) = ν_n^{−2} λ₁ Σ_{i≥2} λ_i (λ₁ − λ_i)^{−2} β_i β_i^* (Eq. 2.12),
//! from the eigenpairs of P̂_X(ω) of the normalised series (Eq. 2.11).
//!
//! ν_n: the thesis writes ν_n = (Σh_j²)^{1/2}, which read literally makes
//! ν_n^{−2} = 1/Σh². Stoffer's asymptotics (the variance of β̂ shrinks as
//! more ordinates are averaged) put the factor Σh² there. The two readings
//! differ by (Σh²)² (≈ 18.2 for {1, 2, 3, 2, 1}/9). [`NuReading::Stoffer`]
//! (V̂_β ∝ Σh²) is the default: it gives statistics of the order of
//! Table 2.1; the literal reading gives statistics ≈ 18 times smaller
//! (see `docs/oscillation.md` and `tests/it/thesis/s2_2_4.rs`).

use serde::{Deserialize, Serialize};
use statrs::distribution::{ChiSquared, ContinuousCDF};

use super::envelope::{Form, SpectralEnvelope};
use crate::error::{Error, Result};

/// Which reading of ν_n in Eq. 2.12.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum NuReading {
    /// ν_n^{−2} = Σh² (Stoffer et al. 1993; variance shrinks with smoothing).
    Stoffer,
    /// ν_n^{−2} = 1/Σh² (the thesis's text taken literally).
    Literal,
}

impl NuReading {
    /// The factor ν_n^{−2} of Eq. 2.12 for kernel weights with Σh² = `sum_h2`.
    pub fn factor(self, sum_h2: f64) -> f64 {
        match self {
            NuReading::Stoffer => sum_h2,
            NuReading::Literal => 1.0 / sum_h2,
        }
    }
}

/// Options of [`categorise`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct CategoriseOptions {
    /// Significance level α of the χ²₂ test (Eq. 2.13). Default: 0.001
    /// (χ²₂(0.001) = 13.82, §2.3.1).
    pub alpha: f64,
    /// Reading of ν_n in Eq. 2.12. Default: [`NuReading::Stoffer`].
    pub nu: NuReading,
    /// Smoothing kernel of the envelope [`super::run`] tests on, when it
    /// should differ from the detection kernel. Default: `None`, the
    /// detection kernel (the thesis uses one kernel for both). The χ²₂
    /// approximation needs many averaged ordinates: with 5 (r = 2) a
    /// noise-only series exceeds χ²₂(0.001) in ≈ 10 % of cases, with 41 in
    /// ≈ 0.1 % (`docs/oscillation.md`); a wider kernel here buys a test
    /// closer to its nominal α at the price of frequency resolution.
    pub kernel: Option<crate::dsp::Kernel>,
}

impl Default for CategoriseOptions {
    fn default() -> Self {
        CategoriseOptions { alpha: 0.001, nu: NuReading::Stoffer, kernel: None }
    }
}

impl CategoriseOptions {
    /// Set [`alpha`](Self::alpha).
    pub fn with_alpha(mut self, alpha: f64) -> Self {
        self.alpha = alpha;
        self
    }
    /// Set [`nu`](Self::nu).
    pub fn with_nu(mut self, nu: NuReading) -> Self {
        self.nu = nu;
        self
    }
    /// Set [`kernel`](Self::kernel).
    pub fn with_kernel(mut self, kernel: Option<crate::dsp::Kernel>) -> Self {
        self.kernel = kernel;
        self
    }

    /// Check the options.
    ///
    /// # Errors
    /// [`Error::BadOption`] unless 0 < α < 1 and the kernel (if any) has ≥ 3 weights.
    pub fn validate(&self) -> Result<()> {
        if !(self.alpha > 0.0 && self.alpha < 1.0) {
            return Err(Error::BadOption { option: "oscillation.categorise.alpha", detail: format!("{} is not in (0, 1)", self.alpha) });
        }
        if self.kernel.as_ref().is_some_and(|k| k.len() < 3) {
            return Err(Error::BadOption {
                option: "oscillation.categorise.kernel",
                detail: "the χ² test (eq. 2.12) needs a smoothing kernel with at least 3 weights".into(),
            });
        }
        Ok(())
    }

    /// The cut-off χ²₂(α), the upper-α quantile of χ² with 2 degrees of freedom (statrs).
    ///
    /// # Errors
    /// As [`validate`](Self::validate).
    pub fn threshold(&self) -> Result<f64> {
        self.validate()?;
        let chi2 = ChiSquared::new(2.0).expect("2 degrees of freedom is valid");
        Ok(chi2.inverse_cdf(1.0 - self.alpha))
    }
}

/// The test of one series at one frequency (Eq. 2.13).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TagStatistic {
    /// Column index of the series.
    pub tag: usize,
    /// |β̂_{1,j}|, the magnitude of its optimal scaling (normalised series).
    pub scaling: f64,
    /// 2|β̂_{1,j}|²/σ_j (Eq. 2.13).
    pub statistic: f64,
    /// statistic > χ²₂(α).
    pub significant: bool,
}

/// The categorisation at one frequency.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct FrequencyCategory {
    /// Fourier index k (ω = k/N).
    pub index: usize,
    /// One test per series, in column order.
    pub tags: Vec<TagStatistic>,
    /// Columns whose statistic exceeds χ²₂(α), in column order.
    pub oscillating: Vec<usize>,
}

/// A series found oscillating at more than one of the tested frequencies.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MultiFrequencyTag {
    /// Column index.
    pub tag: usize,
    /// The Fourier indices where it is significant, in the order tested.
    pub indices: Vec<usize>,
}

/// The χ² categorisation at several frequencies (§2.3.1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Categorisation {
    /// χ²₂(α).
    pub threshold: f64,
    /// ν_n^{−2} used in Eq. 2.12.
    pub nu_factor: f64,
    /// One entry per tested frequency, in the order given.
    pub frequencies: Vec<FrequencyCategory>,
    /// Series significant at two or more of them (e.g. x9, x10 of §2.2.4).
    pub multi_frequency: Vec<MultiFrequencyTag>,
}

/// Test every series at the Fourier indices `indices` (Eqs. 2.12–2.13).
///
/// # Errors
/// [`Error::BadOption`] for invalid options, for an envelope of the full
/// form (§2.3 uses Eq. 2.11), or for a kernel with a single weight (without
/// smoothing P̂ has rank one and V̂_β = 0: the test needs 2r + 1 ≥ 3);
/// [`Error::BadOption`] for an index outside 1 … ⌊N/2⌋.
pub fn categorise(env: &SpectralEnvelope, indices: &[usize], opts: &CategoriseOptions) -> Result<Categorisation> {
    let threshold = opts.threshold()?;
    if env.form() != Form::Diagonal {
        return Err(Error::BadOption {
            option: "oscillation.envelope.form",
            detail: "the χ² categorisation (§2.3) uses the normalised form, eq. 2.11; compute the envelope with form = diagonal".into(),
        });
    }
    if env.kernel().len() < 3 {
        return Err(Error::BadOption {
            option: "oscillation.envelope.kernel",
            detail: "the χ² test (eq. 2.12) needs a smoothing kernel with at least 3 weights".into(),
        });
    }
    let nu_factor = opts.nu.factor(env.kernel().sum_of_squares());
    let mut frequencies = Vec::with_capacity(indices.len());
    for &k in indices {
        if k == 0 || k > env.n_freqs() {
            return Err(Error::BadOption { option: "index", detail: format!("Fourier index {k} is outside 1..={}", env.n_freqs()) });
        }
        let raw = env.raw_statistic_at(k).expect("diagonal form has statistics");
        let beta = env.beta_at(k);
        let tags: Vec<TagStatistic> = raw
            .iter()
            .zip(beta)
            .enumerate()
            .map(|(tag, (&r, b))| {
                let statistic = (r / nu_factor).min(f64::MAX);
                TagStatistic { tag, scaling: b.norm(), statistic, significant: statistic > threshold }
            })
            .collect();
        let oscillating = tags.iter().filter(|t| t.significant).map(|t| t.tag).collect();
        frequencies.push(FrequencyCategory { index: k, tags, oscillating });
    }
    let mut multi_frequency = Vec::new();
    for tag in 0..env.n_series() {
        let idx: Vec<usize> = frequencies.iter().filter(|f| f.oscillating.contains(&tag)).map(|f| f.index).collect();
        if idx.len() >= 2 {
            multi_frequency.push(MultiFrequencyTag { tag, indices: idx });
        }
    }
    Ok(Categorisation { threshold, nu_factor, frequencies, multi_frequency })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chi2_threshold_is_13_82() {
        let t = CategoriseOptions::default().threshold().unwrap();
        assert!((t - 13.815510557964274).abs() < 1e-9, "{t}");
        // χ²₂ is exponential with mean 2: quantile −2 ln α.
        let o = CategoriseOptions { alpha: 0.05, ..CategoriseOptions::default() };
        assert!((o.threshold().unwrap() - (-2.0 * 0.05f64.ln())).abs() < 1e-9);
        assert!(CategoriseOptions { alpha: 0.0, ..CategoriseOptions::default() }.validate().is_err());
    }

    #[test]
    fn nu_readings_differ_by_sum_h2_squared() {
        let s = crate::dsp::Kernel::triangular(2).sum_of_squares();
        let ratio = NuReading::Literal.factor(s) / NuReading::Stoffer.factor(s);
        assert!((ratio - (81.0f64 / 19.0).powi(2)).abs() < 1e-12, "{ratio}");
    }
}
