//! Loops of one plant that share a cycle. A sticky valve's limit cycle
//! travels with the process to the loops downstream of it, and there it is
//! an outside disturbance that looks like stick-slip to a single-loop test
//! (a square-ish wave in pv that op answers with ramps: docs/stiction.md,
//! Limits). When a loop's lead oscillates at the period of another loop
//! whose valve reads stiction *likely*, the lead may be that cycle passed
//! on; the assessment of one loop cannot know, so this step over all the
//! assessed loops says it. Which loop is the source is the plant-wide
//! question of `forensics oscillation` (thesis §3.6).

use serde::Serialize;

use super::{Likelihood, StictionAssessment};

/// Periods within this ratio of each other (either way) are one cycle.
pub const SAME_PERIOD: f64 = 1.1;

/// Another loop whose cycle this loop shares.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SharedCycle {
    /// The loop whose valve reads stiction likely.
    pub with: String,
    /// This loop's oscillation period, samples.
    pub period: f64,
    /// The other loop's, samples.
    pub other_period: f64,
}

impl SharedCycle {
    /// The note for the reasoning.
    pub fn words(&self) -> String {
        format!(
            "Its oscillation ({:.0} samples) matches {}'s ({:.0} samples), whose valve reads stiction likely: this loop's lead may be {}'s cycle passed on through the process, not a valve of its own (`forensics oscillation` traces the source).",
            self.period, self.with, self.other_period, self.with
        )
    }
}

/// For each assessment (`None`: not assessed), the loop of most probable
/// stiction among those reading *likely* whose oscillation period matches
/// this loop's, when this loop's own verdict flags stiction with a lower
/// probability.
pub fn shared_cycles(loops: &[(&str, Option<&StictionAssessment>)]) -> Vec<Option<SharedCycle>> {
    loops
        .iter()
        .map(|&(name, a)| {
            let a = a?;
            let own = a.oscillation.as_ref()?;
            if !a.verdict.flags_stiction() {
                return None;
            }
            loops
                .iter()
                .filter_map(|&(other, b)| Some((other, b?)))
                .filter(|(other, b)| *other != name && b.verdict == Likelihood::Likely && b.probability > a.probability)
                .filter_map(|(other, b)| {
                    let p = b.oscillation.as_ref()?.period;
                    let ratio = own.period / p;
                    (1.0 / SAME_PERIOD..=SAME_PERIOD).contains(&ratio).then_some((other, b.probability, p))
                })
                .max_by(|x, y| x.1.total_cmp(&y.1))
                .map(|(other, _, p)| SharedCycle { with: other.to_string(), period: own.period, other_period: p })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diag::stiction::{Oscillation, StictionOptions, assess};
    use crate::sim::stiction_bench::{Case, simulate};

    /// A lead at the period of a likely valve is named after it; one at
    /// another period, a loop that reads unlikely, the likely valve itself
    /// and a loop not assessed are not.
    #[test]
    fn a_lead_at_a_likely_valves_period_names_it() {
        let rec = simulate(&Case::generate(576));
        let base = assess(&rec.input(), &StictionOptions::default());
        let with = |verdict: Likelihood, probability: f64, period: f64| {
            let mut a = base.clone();
            a.verdict = verdict;
            a.probability = probability;
            a.oscillation = Some(Oscillation { period, regularity: 5.0, cycles: 20.0 });
            a
        };
        let fc = with(Likelihood::Likely, 0.92, 368.0);
        let tc = with(Likelihood::Possible, 0.66, 346.0);
        let pc = with(Likelihood::Possible, 0.6, 150.0);
        let lc = with(Likelihood::Unlikely, 0.3, 365.0);
        let got = shared_cycles(&[("FC1", Some(&fc)), ("TC1", Some(&tc)), ("PC1", Some(&pc)), ("LC2", Some(&lc)), ("XC", None)]);
        assert_eq!(got[1], Some(SharedCycle { with: "FC1".into(), period: 346.0, other_period: 368.0 }));
        assert!(got[1].as_ref().unwrap().words().contains("FC1's cycle passed on"));
        for i in [0, 2, 3, 4] {
            assert_eq!(got[i], None, "{i}");
        }
    }
}
