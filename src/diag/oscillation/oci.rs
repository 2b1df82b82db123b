//! The oscillation contribution index (§3.2, Eq. 3.1): which of the tags
//! oscillating at ω contribute most to the spectral-envelope peak there, as
//! a ranked list of root-cause candidates.
//!
//!   OCI_j(ω) = |β̂_{1,j}(ω)| / (2 σ_β̂(ω))   (Eq. 3.1)
//!
//! β̂_{1,j}(ω) is tag j's optimal scaling at ω (Eq. 2.11,
//! [`TagStatistic::scaling`] = |β̂_{1,j}|), σ_β̂(ω) the standard deviation of
//! the scalings of the tags found oscillating at ω (§2.3.1), here the
//! *sample* standard deviation (divisor n − 1, MATLAB's `std`). Tags with
//! OCI > 1, i.e. |β̂_j| > 2σ, are the likely root causes (§3.2); the
//! "three-sigma test" of §3.2 is read as |β̂_j| > 3σ, i.e. OCI > 1.5
//! ([`OciRule::ThreeSigma`]). Within one frequency the OCI orders tags as
//! |β̂| does; its value sets the cut (Remark 3.2.1: the ranking stands even
//! when no tag passes). Choices in `docs/oscillation.md`.
//!
//! ```
//! use forensics::diag::oscillation::{oci, OciOptions, TagStatistic};
//! let t = |tag, scaling| TagStatistic { tag, scaling, statistic: 50.0, significant: true };
//! let tags = [t(0, 0.1), t(1, 0.2), t(2, 0.3), t(3, 0.8)];
//! let r = oci(&tags, &[0, 1, 2, 3], &OciOptions::default()).unwrap();
//! assert_eq!(r.entries[0].tag, 3);                          // largest |β̂| first
//! assert!((r.entries[0].oci.unwrap() - 1.2865).abs() < 1e-4); // 0.8 / (2 · 0.3109)
//! assert!(r.entries[0].candidate && !r.entries[1].candidate);
//! ```

use serde::{Deserialize, Serialize};

use super::OscillationPeak;
use super::categorise::TagStatistic;
use crate::error::{Error, Result};

/// Which OCI values make a root-cause candidate (§3.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OciRule {
    /// OCI > 1, i.e. |β̂_j| > 2σ: "a general criteria" (§3.2).
    #[default]
    OverOne,
    /// OCI > 1.5, i.e. |β̂_j| > 3σ: the "more stringent and discriminating"
    /// three-sigma test of §3.2, read with the same σ and no mean shift
    /// (the factor 2 of Eq. 3.1 makes OCI > 1 a two-sigma test).
    ThreeSigma,
}

impl OciRule {
    /// The OCI a tag must exceed: 1 or 1.5.
    pub fn threshold(self) -> f64 {
        match self {
            OciRule::OverOne => 1.0,
            OciRule::ThreeSigma => 1.5,
        }
    }
}

/// Options of [`oci`].
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct OciOptions {
    /// Candidate rule. Default: [`OciRule::OverOne`] (OCI > 1, §3.2, Tables 3.1–3.2).
    pub rule: OciRule,
}

impl OciOptions {
    /// Set [`rule`](Self::rule).
    pub fn with_rule(mut self, rule: OciRule) -> Self {
        self.rule = rule;
        self
    }
}

/// One oscillating tag's index.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OciEntry {
    /// Column index of the tag (as in [`TagStatistic::tag`]).
    pub tag: usize,
    /// |β̂_{1,j}(ω)|.
    pub scaling: f64,
    /// OCI_j(ω) (Eq. 3.1); `None` when σ_β̂ is not defined (fewer than two
    /// oscillating tags) or zero (all scalings equal).
    pub oci: Option<f64>,
    /// OCI above the rule's threshold ([`OciRule::threshold`]).
    pub candidate: bool,
    /// OCI > 1.5 (|β̂_j| > 3σ), whatever the rule.
    pub three_sigma: bool,
}

/// The OCI of every tag oscillating at one frequency, ranked (§3.2, Tables 3.1–3.2).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct OciRanking {
    /// The rule applied for [`OciEntry::candidate`].
    pub rule: OciRule,
    /// σ_β̂(ω): sample standard deviation of the oscillating tags' scalings;
    /// `None` with fewer than two, or when it is zero.
    pub sigma: Option<f64>,
    /// Mean of the oscillating tags' scalings (informative); `None` when there are none.
    pub mean_scaling: Option<f64>,
    /// The oscillating tags, by decreasing OCI (equivalently |β̂|), ties by tag index.
    pub entries: Vec<OciEntry>,
}

impl OciRanking {
    /// Tags passing the rule, in rank order.
    pub fn candidates(&self) -> Vec<usize> {
        self.entries.iter().filter(|e| e.candidate).map(|e| e.tag).collect()
    }
}

/// The OCI (Eq. 3.1) of the tags `oscillating` at one frequency, from the
/// tests `tags` of that frequency (e.g. [`OscillationPeak::tags`]). Tags not
/// in `oscillating` are not ranked and do not enter σ. Repeated indices
/// count once; an empty `oscillating` gives an empty ranking.
///
/// # Errors
/// [`Error::BadOption`] when an oscillating tag has no statistic in `tags`,
/// or its scaling is negative or not finite.
pub fn oci(tags: &[TagStatistic], oscillating: &[usize], opts: &OciOptions) -> Result<OciRanking> {
    let mut osc: Vec<usize> = oscillating.to_vec();
    osc.sort_unstable();
    osc.dedup();
    let mut entries = Vec::with_capacity(osc.len());
    for &j in &osc {
        let t = tags.iter().find(|t| t.tag == j).ok_or_else(|| Error::BadOption {
            option: "oscillating",
            detail: format!("tag {j} is listed as oscillating but has no statistic at this frequency"),
        })?;
        if !(t.scaling.is_finite() && t.scaling >= 0.0) {
            return Err(Error::BadOption {
                option: "scaling",
                detail: format!("tag {j}: optimal scaling |β| = {} is not a finite non-negative number", t.scaling),
            });
        }
        entries.push(OciEntry { tag: j, scaling: t.scaling, oci: None, candidate: false, three_sigma: false });
    }
    let n = entries.len();
    // Mean and σ of the scalings relative to the largest one, so that huge
    // scalings (up to f64::MAX) cannot overflow the sums; OCI is a ratio
    // and does not depend on the scale.
    let max = entries.iter().map(|e| e.scaling).fold(0.0, f64::max);
    let unit = |x: f64| if max > 0.0 { x / max } else { 0.0 };
    let mean_unit = (n > 0).then(|| entries.iter().map(|e| unit(e.scaling)).sum::<f64>() / n as f64);
    let mean_scaling = mean_unit.map(|m| m * max);
    let sigma_unit = mean_unit.filter(|_| n >= 2).and_then(|m| {
        let s = (entries.iter().map(|e| (unit(e.scaling) - m).powi(2)).sum::<f64>() / (n - 1) as f64).sqrt();
        // All scalings equal up to rounding: σ is zero and Eq. 3.1 undefined.
        (s > 1e-12).then_some(s)
    });
    let sigma = sigma_unit.map(|s| s * max);
    if let Some(s) = sigma_unit {
        for e in &mut entries {
            let v = unit(e.scaling) / (2.0 * s);
            e.oci = Some(v);
            e.candidate = v > opts.rule.threshold();
            e.three_sigma = v > OciRule::ThreeSigma.threshold();
        }
    }
    entries.sort_by(|a, b| b.scaling.total_cmp(&a.scaling).then(a.tag.cmp(&b.tag)));
    Ok(OciRanking { rule: opts.rule, sigma, mean_scaling, entries })
}

/// [`oci`] at one peak of [`super::run`]: its tests and its oscillating tags
/// (input column indices).
///
/// # Errors
/// As [`oci`].
pub fn oci_at_peak(peak: &OscillationPeak, opts: &OciOptions) -> Result<OciRanking> {
    oci(&peak.tags, &peak.oscillating, opts)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn t(tag: usize, scaling: f64) -> TagStatistic {
        TagStatistic { tag, scaling, statistic: 100.0, significant: true }
    }

    #[test]
    fn hand_computed_example() {
        // Oscillating scalings 0.1, 0.2, 0.3, 0.8: mean 0.35, squared
        // deviations 0.0625 + 0.0225 + 0.0025 + 0.2025 = 0.29, σ = √(0.29/3)
        // = 0.310913; OCI = |β|/(2σ). Tag 4 (0.9) is not oscillating: left out.
        let tags = [t(0, 0.2), t(1, 0.8), t(2, 0.1), t(3, 0.3), t(4, 0.9)];
        let r = oci(&tags, &[2, 0, 3, 1], &OciOptions::default()).unwrap();
        let sigma = (0.29f64 / 3.0).sqrt();
        assert!((r.sigma.unwrap() - sigma).abs() < 1e-15);
        assert!((r.sigma.unwrap() - 0.310_912_635).abs() < 1e-9);
        assert!((r.mean_scaling.unwrap() - 0.35).abs() < 1e-15);
        assert_eq!(r.entries.iter().map(|e| e.tag).collect::<Vec<_>>(), vec![1, 3, 0, 2]);
        let want = [0.8, 0.3, 0.2, 0.1].map(|b| b / (2.0 * sigma));
        for (e, w) in r.entries.iter().zip(want) {
            assert!((e.oci.unwrap() - w).abs() < 1e-14, "{e:?} vs {w}");
        }
        assert!((r.entries[0].oci.unwrap() - 1.286_535).abs() < 1e-6);
        assert_eq!(r.candidates(), vec![1]);
        assert!(r.entries.iter().all(|e| !e.three_sigma));
        let s = oci(&tags, &[0, 1, 2, 3], &OciOptions::default().with_rule(OciRule::ThreeSigma)).unwrap();
        assert!(s.candidates().is_empty());
        assert_eq!(s.entries, r.entries.iter().map(|e| OciEntry { candidate: false, ..e.clone() }).collect::<Vec<_>>());
    }

    #[test]
    fn ranking_and_three_sigma() {
        // Ten tags at 0.1 and one at 1.0: σ = 0.2714, OCI(1.0) = 1.842 > 1.5.
        let mut tags: Vec<TagStatistic> = (0..10).map(|j| t(j, 0.1)).collect();
        tags.push(t(10, 1.0));
        let all: Vec<usize> = (0..11).collect();
        let r = oci(&tags, &all, &OciOptions::default().with_rule(OciRule::ThreeSigma)).unwrap();
        assert_eq!(r.entries[0].tag, 10);
        assert!(r.entries[0].three_sigma && r.entries[0].candidate);
        assert!((r.entries[0].oci.unwrap() - 1.0 / (2.0 * (0.81f64 * 10.0 / 11.0 / 10.0).sqrt())).abs() < 1e-12);
        // Ties keep tag order.
        assert_eq!(r.entries[1..].iter().map(|e| e.tag).collect::<Vec<_>>(), (0..10).collect::<Vec<_>>());
        assert_eq!(r.candidates(), vec![10]);
        // Descending OCI throughout.
        assert!(r.entries.windows(2).all(|w| w[0].oci >= w[1].oci));
    }

    #[test]
    fn single_oscillating_tag_has_no_oci() {
        let tags = [t(0, 0.9), t(1, 0.1)];
        let r = oci(&tags, &[0], &OciOptions::default()).unwrap();
        assert_eq!(r.sigma, None);
        assert_eq!(r.entries.len(), 1);
        assert_eq!(r.entries[0].oci, None);
        assert!(!r.entries[0].candidate && !r.entries[0].three_sigma);
        // Equal scalings: σ = 0, no OCI either; never NaN or infinity.
        let r = oci(&[t(0, 0.5), t(1, 0.5)], &[0, 1, 1], &OciOptions::default()).unwrap();
        assert_eq!(r.sigma, None);
        assert!(r.entries.iter().all(|e| e.oci.is_none()));
        assert_eq!(r.entries.len(), 2);
        // Nothing oscillating: empty.
        let r = oci(&tags, &[], &OciOptions::default()).unwrap();
        assert!(r.entries.is_empty() && r.sigma.is_none() && r.mean_scaling.is_none());
        // JSON: null, not NaN.
        let j = serde_json::to_string(&oci(&tags, &[1], &OciOptions::default()).unwrap()).unwrap();
        assert!(j.contains(r#""oci":null"#), "{j}");
    }

    #[test]
    fn bad_input_is_an_error() {
        assert!(oci(&[t(0, 0.5)], &[0, 3], &OciOptions::default()).is_err());
        assert!(oci(&[t(0, f64::NAN), t(1, 0.2)], &[0, 1], &OciOptions::default()).is_err());
        let o: OciOptions = toml::from_str("rule = \"three_sigma\"").unwrap();
        assert_eq!(o.rule, OciRule::ThreeSigma);
        assert!(toml::from_str::<OciOptions>("rules = 1").is_err());
    }
}
