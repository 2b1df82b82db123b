//! The plant-wide oscillations in the audit (ch. 2–3): the oscillation
//! analysis's diagnoses, over the same windows `oscillation` and `replay`
//! choose, carried into the audit's report and findings. The audit itself
//! computes nothing here: it takes the [`OscillationReport`] as it is, so that
//! the three commands cannot disagree on a log.

use super::report::{AuditReport, Finding, PlantOscillations, Severity, Skipped, WindowInfo};
use crate::diag::plantwide::{Confidence, OscillationReport};

/// Attach the oscillation analysis to the audit: its windows and diagnoses,
/// and one finding per oscillation (harmonics folded into their
/// fundamental's), a warning when the oscillation is found with at least
/// medium confidence, else a note. `Err` (the analysis could not run) is
/// recorded as skipped with its reason.
pub fn attach_oscillation(report: &mut AuditReport, osc: Result<&OscillationReport, String>) {
    let osc = match osc {
        Ok(o) => o,
        Err(reason) => {
            report.skipped.push(Skipped { what: "plant-wide oscillation analysis".into(), reason });
            return;
        }
    };
    let windows = osc
        .windows
        .iter()
        .map(|w| WindowInfo { label: w.label.clone(), start_sample: w.first_sample, end_sample: w.first_sample + w.samples })
        .collect();
    for d in osc.diagnosis.iter().filter(|d| !d.is_harmonic()) {
        let severity = if d.confidence >= Confidence::Medium { Severity::Warning } else { Severity::Info };
        let subject = d
            .root_cause
            .clone()
            .or_else(|| (d.oscillating_loops.len() == 1).then(|| d.oscillating_loops[0].clone()))
            .unwrap_or_else(|| "plant".into());
        let seen = if d.windows_analysed > 1 { format!(", from {} to {}", d.first_seen, d.last_seen) } else { String::new() };
        let caveat = d.caveats.first().map(|c| format!(" ({c})")).unwrap_or_default();
        report.findings.push(Finding {
            severity,
            topic: "oscillation".into(),
            app: None,
            subject,
            text: format!("Plant-wide: {}{seen}{caveat}", d.headline),
        });
    }
    // Stable: the oscillation findings go after the others of their severity.
    report.findings.sort_by_key(|f| f.severity);
    report.oscillation = Some(PlantOscillations { windowing: osc.windowing.clone(), windows, diagnosis: osc.diagnosis.clone() });
}
