//! The regulatory layer under the MPC (§7.4.2): KPIs per PID loop and the
//! comparison of loops the plant marks as alike (LIC19 against LIC17).
//!
//! - Control error e = sp − pv over samples where both are valid; its
//!   variance, its standard deviation in % of the pv range (so loops of
//!   different units compare), IAE per hour (mean |e| × 3 600 s).
//! - Oscillation index: the regularity r of e's autocorrelation zero
//!   crossings (Thornhill, Huang & Zhang 2003; r > 1 = a regular
//!   oscillation), with its period.
//! - Valve travel: Σ|Δop| over consecutive valid samples, per day, in % of
//!   the op range (100 % when the plant gives none: op in %).
//! - Mode shares from the mode tag and its codes.
//! - The "quiet" error: e over samples whose set point has not moved for
//!   `quiet_s` — the loop alone, without the MPC's moves (the thesis's
//!   argument about the boxed periods of Fig. 7.10).

use serde::{Deserialize, Serialize};

use super::limits::{Signal, finite, sample_variance};
use super::report::{AlikeComparison, LoopKpis};
use crate::dsp::oscillation_period;
use crate::error::{Error, Result};

/// Options of the regulatory KPIs. Defaults in the field docs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct RegulatoryOptions {
    /// A set point unmoved this long makes a sample "quiet", s. Default 1 800.
    pub quiet_s: f64,
    /// Alike loops are flagged when one's normalised error std is this many
    /// times the other's. Default 2.
    pub alike_ratio: f64,
    /// Oscillation index above which a loop is reported oscillating. Default 1.
    pub oscillation_index: f64,
    /// Share of time in manual above which a loop is reported, %. Default 10.
    pub manual_pct: f64,
}

impl Default for RegulatoryOptions {
    fn default() -> Self {
        RegulatoryOptions { quiet_s: 1800.0, alike_ratio: 2.0, oscillation_index: 1.0, manual_pct: 10.0 }
    }
}

impl RegulatoryOptions {
    /// Check the values.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the field.
    pub fn validate(&self) -> Result<()> {
        if !(self.quiet_s.is_finite() && self.quiet_s >= 0.0) {
            return Err(Error::BadOption { option: "regulatory.quiet_s", detail: format!("{} must be ≥ 0", self.quiet_s) });
        }
        if !(self.alike_ratio.is_finite() && self.alike_ratio >= 1.0) {
            return Err(Error::BadOption { option: "regulatory.alike_ratio", detail: format!("{} must be ≥ 1", self.alike_ratio) });
        }
        Ok(())
    }
}

/// One loop's signals.
#[derive(Debug, Clone, Copy)]
pub struct LoopSignals<'a> {
    /// Process value.
    pub pv: Signal<'a>,
    /// Set point.
    pub sp: Option<Signal<'a>>,
    /// Controller output.
    pub op: Option<Signal<'a>>,
    /// Mode tag with codes (manual, auto, cascade).
    pub mode: Option<(Signal<'a>, [f64; 3])>,
    /// pv range from the plant file.
    pub pv_range: Option<f64>,
    /// op range (100 when not given).
    pub op_range: f64,
}

/// The KPIs of one loop over `span` (module docs); `period_s` is the sample period.
pub fn kpis(
    name: &str,
    unit: Option<&str>,
    under_mpc: Option<String>,
    s: &LoopSignals<'_>,
    span: std::ops::Range<usize>,
    period_s: f64,
    o: &RegulatoryOptions,
) -> LoopKpis {
    let mut k = LoopKpis {
        loop_name: name.into(),
        unit: unit.map(Into::into),
        under_mpc,
        samples: 0,
        error_variance: None,
        error_std_pct: None,
        iae_per_hour: None,
        oscillation_index: None,
        oscillation_period_s: None,
        valve_travel_pct_per_day: None,
        manual_pct: None,
        auto_pct: None,
        cascade_pct: None,
        quiet_error_std_pct: None,
        stiction: None,
        stiction_probability: None,
        stiction_s_pct: None,
        stiction_j_pct: None,
        stiction_reason: None,
    };
    let days = span.len() as f64 * period_s / 86_400.0;
    if let Some(sp) = s.sp {
        let quiet_n = (o.quiet_s / period_s).round() as usize;
        let mut e = Vec::new();
        let mut quiet = Vec::new();
        let mut unmoved = 0usize;
        let mut prev_sp: Option<f64> = None;
        for t in span.clone() {
            let r = sp.at(t);
            unmoved = match (r, prev_sp) {
                (Some(a), Some(b)) if a == b => unmoved + 1,
                _ => 0,
            };
            prev_sp = r;
            if let (Some(r), Some(y)) = (r, s.pv.at(t)) {
                e.push(r - y);
                if unmoved >= quiet_n {
                    quiet.push(r - y);
                }
            }
        }
        k.samples = e.len();
        if e.len() >= 2 {
            let var = sample_variance(&e);
            k.error_variance = var;
            k.error_std_pct = finite(var.and_then(|v| s.pv_range.map(|r| 100.0 * v.sqrt() / r)));
            k.iae_per_hour = finite(Some(e.iter().map(|v| v.abs()).sum::<f64>() / e.len() as f64 * 3600.0));
            if let Some((period, r)) = oscillation_period(&e, period_s) {
                k.oscillation_index = Some(r.min(1e6));
                k.oscillation_period_s = Some(period);
            }
        }
        if quiet.len() >= 30 {
            k.quiet_error_std_pct = finite(sample_variance(&quiet).and_then(|v| s.pv_range.map(|r| 100.0 * v.sqrt() / r)));
        }
    }
    if let Some(op) = s.op
        && days > 0.0
    {
        let mut travel = 0.0;
        let mut prev: Option<f64> = None;
        for t in span.clone() {
            let x = op.at(t);
            if let (Some(a), Some(b)) = (x, prev) {
                travel += (a - b).abs();
            }
            prev = x;
        }
        k.valve_travel_pct_per_day = finite(Some(100.0 * travel / s.op_range / days));
    }
    if let Some((mode, [manual, auto, cascade])) = s.mode {
        let (mut n, mut m, mut a, mut c) = (0usize, 0usize, 0usize, 0usize);
        for t in span {
            if let Some(v) = mode.at(t) {
                n += 1;
                m += usize::from(v == manual);
                a += usize::from(v == auto);
                c += usize::from(v == cascade);
            }
        }
        if n > 0 {
            let p = |x: usize| Some(100.0 * x as f64 / n as f64);
            (k.manual_pct, k.auto_pct, k.cascade_pct) = (p(m), p(a), p(c));
        }
    }
    k
}

/// Compare two alike loops' KPIs.
pub fn compare(a: &LoopKpis, b: &LoopKpis, o: &RegulatoryOptions) -> AlikeComparison {
    let (worse, better) = match (a.error_std_pct, b.error_std_pct) {
        (Some(x), Some(y)) if y > x => (b, a),
        _ => (a, b),
    };
    let ratio = match (worse.error_std_pct, better.error_std_pct) {
        (Some(w), Some(b)) if b > 0.0 => Some(w / b),
        _ => None,
    };
    let travel = match (worse.valve_travel_pct_per_day, better.valve_travel_pct_per_day) {
        (Some(w), Some(b)) if b > 0.0 => Some(w / b),
        _ => None,
    };
    let flagged = ratio.is_some_and(|r| r > o.alike_ratio);
    let text = match ratio {
        Some(r) if flagged => format!(
            "{}'s control error ({:.2} % of range) is {r:.1}× that of its alike loop {} ({:.2} %): look at {}'s tuning and valve",
            worse.loop_name,
            worse.error_std_pct.unwrap_or(0.0),
            better.loop_name,
            better.error_std_pct.unwrap_or(0.0),
            worse.loop_name
        ),
        Some(r) => format!("{} and {} perform alike (error ratio {r:.1})", worse.loop_name, better.loop_name),
        None => format!("{} and {} cannot be compared: give both a set point and a pv range", worse.loop_name, better.loop_name),
    };
    AlikeComparison {
        worse: worse.loop_name.clone(),
        better: better.loop_name.clone(),
        error_std_ratio: ratio,
        valve_travel_ratio: travel,
        flagged,
        text,
    }
}
