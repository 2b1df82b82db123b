//! The audit's Rerun output end to end: a three-week, one-minute log of a
//! KHU-like MPC (3 MVs, 4 CVs, 1 FF, two level loops) with its on/off
//! periods, and an `AuditReport` written by hand the way the audit fills it
//! (weekly windows, fits, limit activation, violation episodes with cause
//! and effect, re-identified step responses, findings), go through
//! `RerunSink` into a real `.rrd`. The file is read back with Rerun's own
//! decoder and checked entity by entity against the `RecordingSummary`;
//! `rerun rrd verify` checks it too when the viewer is on `PATH`.
//!
//! `FORENSICS_KEEP_RRD=F cargo test --test it recording::audit` keeps the recording
//! (for `scripts/screenshot.sh F docs/audit-rerun-screenshot.png`).

use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::io::BufReader;
use std::path::Path;

use forensics::diag::mpc::*;
use forensics::diag::stiction::Likelihood;
use forensics::frame::TagFrame;
use forensics::plant::{CostAction, Objective, Plant};
use forensics::segment::{Period, PeriodKind};
use forensics::sink::Sink;
use forensics::sink::rerun::audit::apaths;
use forensics::sink::rerun::{EntityKind, RecordingSummary, RerunOptions, RerunSink, RerunTarget, SAMPLE_TIMELINE, TIME_TIMELINE, paths};
use rerun::external::re_log_encoding::DecoderApp;
use rerun::log::{Chunk, LogMsg};
use rerun::{BarChart, Scalars, SeriesLines, StoreKind, TextDocument, TextLog};

/// 2024-05-13T00:00:00Z, the Monday of ISO week 2024-W20.
const START_NS: i64 = 1_715_558_400_000_000_000;
/// One minute, the KHU's control interval (§7.3).
const PERIOD_NS: i64 = 60_000_000_000;
const DAY: usize = 1440;
const WEEK: usize = 7 * DAY;
const LEN: usize = 3 * WEEK;
/// Prediction horizon, control intervals.
const P: usize = 30;

const PLANT: &str = r#"
name = "KHU audit"

[[loops]]
name = "LIC19"
unit = "KHU"
pv = "LIC19.PV"
sp = "LIC19.SP"
op = "LIC19.OPT"

[[loops]]
name = "LIC17"
unit = "KHU"
pv = "LIC17.PV"
sp = "LIC17.SP"
op = "LIC17.OP"

[[mpc]]
name = "KHU"
status = "KHU.ON"
control_interval_s = 60.0
prediction_horizon = 30

[[mpc.mv]]
name = "MV1"
sp = "FC10.SP"
lp_target = "MV1.LP"
high = 100.0
low = 40.0
cost_action = "maximize"

[[mpc.mv]]
name = "MV2"
sp = "FC11.SP"
lp_target = "MV2.LP"
high = 60.0
low = 20.0
cost_action = "minimize"

[[mpc.mv]]
name = "MV3"
sp = "TC12.SP"
lp_target = "MV3.LP"
high = 30.0
low = 5.0
cost_action = "minimize"

[[mpc.cv]]
name = "CV1"
pv = "LIC17.OP"
lp_target = "CV1.LP"
high = 70.0
low = 30.0
rank = 2

[[mpc.cv]]
name = "CV2"
pv = "PIC36.OP"
lp_target = "CV2.LP"
high = 90.0
low = 10.0
rank = 2

[[mpc.cv]]
name = "CV3"
pv = "TI67.PV"
lp_target = "CV3.LP"
high = 140.0
low = 100.0
rank = 3

[[mpc.cv]]
name = "CV4"
pv = "LIC19.OPT"
lp_target = "CV4.LP"
high = "CV4.HI"
low = 10.0
rank = 2
objective = "low_limit"

[[mpc.ff]]
name = "FF1"
tag = "TI5.PV"
"#;

/// MPC-on spans `[start, end)`: 52 % of W20, 20 % of W21, 79 % of W22.
fn on_spans() -> Vec<(usize, usize)> {
    vec![(DAY + 480, 3 * DAY + 720), (4 * DAY + 360, 5 * DAY + 1080), (8 * DAY + 600, 9 * DAY + 1200), (14 * DAY, 19 * DAY + 720)]
}

/// First samples of the CV4 dips below its low limit: every 7 h while on.
fn incidents() -> Vec<usize> {
    on_spans().iter().flat_map(|&(a, b)| (0..).map(move |j| a + 180 + 420 * j).take_while(move |s| s + 120 < b)).collect()
}

/// Deterministic noise in [-1, 1].
fn noise(k: usize, seed: u64) -> f64 {
    let mut x = (k as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15) ^ seed.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x ^= x >> 31;
    x = x.wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^= x >> 29;
    (x % 2001) as f64 / 1000.0 - 1.0
}

/// A bump of height 1 over `[s, s + n)`, else 0.
fn bump(k: usize, s: usize, n: usize) -> f64 {
    if k >= s && k < s + n { (PI * (k - s) as f64 / n as f64).sin() } else { 0.0 }
}

fn frame() -> TagFrame {
    let on: Vec<bool> = (0..LEN).map(|k| on_spans().iter().any(|&(a, b)| (a..b).contains(&k))).collect();
    let inc = incidents();
    let dip = |k: usize, lag: usize, n: usize| inc.iter().map(|&s| bump(k, s + lag, n)).sum::<f64>();
    let mut cols: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    let mut put = |tag: &'static str, f: &dyn Fn(usize, bool) -> f64| {
        cols.insert(tag, (0..LEN).map(|k| f(k, on[k])).collect());
    };
    let slow = |k: usize, period: f64| (2.0 * PI * k as f64 / period).sin();
    put("KHU.ON", &|_, on| if on { 1.0 } else { 0.0 });
    // MV1 maximised against its high limit; MV2/MV3 minimised, answering
    // each CV4 violation with a move up.
    put("MV1.LP", &|_, on| if on { 100.0 } else { 85.0 });
    put("FC10.SP", &|k, on| if on { 99.0 + 0.8 * noise(k, 1) } else { 84.0 + 2.0 * slow(k, 900.0) });
    put("MV2.LP", &|k, on| if on { 20.0 + 12.0 * dip(k, 4, 90) } else { 35.0 });
    put("FC11.SP", &|k, on| if on { 20.5 + 11.0 * dip(k, 6, 95) + 0.3 * noise(k, 2) } else { 35.0 + slow(k, 700.0) });
    put("MV3.LP", &|k, on| if on { 5.0 + 6.0 * dip(k, 4, 60) + if k % 2000 < 500 { 4.0 } else { 0.0 } } else { 12.0 });
    put("TC12.SP", &|k, on| if on { 5.3 + 5.5 * dip(k, 6, 65) + if k % 2000 < 500 { 4.0 } else { 0.0 } } else { 12.0 + 0.5 * noise(k, 3) });
    // CVs: CV4 (the sluggish level valve) dips below its low limit, CV3
    // (lower rank) is given up when the MVs answer.
    put("CV1.LP", &|_, _| 50.0);
    put("LIC17.OP", &|k, _| 50.0 + 4.0 * slow(k, 400.0) + noise(k, 4));
    put("CV2.LP", &|k, on| if on { 60.0 + 5.0 * dip(k, 10, 120) } else { 55.0 });
    put("PIC36.OP", &|k, on| 55.0 + 6.0 * slow(k, 1300.0) + 2.0 * noise(k, 5) + if on { 5.0 * dip(k, 12, 120) } else { 0.0 });
    put("CV3.LP", &|_, _| 118.0);
    put("TI67.PV", &|k, on| 118.0 + 3.0 * slow(k, 2000.0) + noise(k, 6) - if on { 24.0 * dip(k, 15, 25) } else { 0.0 });
    put("CV4.LP", &|_, on| if on { 10.0 } else { 14.0 });
    put("CV4.HI", &|k, _| if k < 10 * DAY { 40.0 } else { 35.0 });
    put("LIC19.OPT", &|k, on| 13.5 + 1.5 * slow(k, 300.0) + 0.4 * noise(k, 7) - if on { 7.5 * dip(k, 0, 45) } else { 0.0 });
    put("TI5.PV", &|k, _| 25.0 + 4.0 * slow(k, DAY as f64) + 0.3 * noise(k, 8));
    // The two level loops: LIC19 sluggish, LIC17 tight.
    put("LIC19.SP", &|_, _| 50.0);
    put("LIC19.PV", &|k, _| 50.0 + 6.0 * slow(k, 300.0) + 1.5 * noise(k, 9));
    put("LIC17.SP", &|_, _| 45.0);
    put("LIC17.PV", &|k, _| 45.0 + 0.5 * noise(k, 10));
    let tags: Vec<String> = cols.keys().map(|t| t.to_string()).collect();
    let mut columns: Vec<Vec<f64>> = cols.into_values().collect();
    let mut valid = vec![vec![true; LEN]; tags.len()];
    // A two-hour hole in the CV4 measurement.
    let j = tags.iter().position(|t| t == "LIC19.OPT").unwrap();
    for k in 11 * DAY..11 * DAY + 120 {
        valid[j][k] = false;
        columns[j][k] = f64::NAN;
    }
    TagFrame { start_ns: START_NS, period_ns: PERIOD_NS, len: LEN, stats: vec![Default::default(); tags.len()], tags, columns, valid }
}

fn periods() -> Vec<Period> {
    let mut out = Vec::new();
    let mut k = 0;
    let p = |kind, start, end| Period { kind, app: Some("KHU".into()), tag: None, start, end };
    for (a, b) in on_spans() {
        if a > k {
            out.push(p(PeriodKind::MpcOff, k, a));
        }
        out.push(p(PeriodKind::MpcOn, a, b));
        k = b;
    }
    out.push(p(PeriodKind::MpcOff, k, LEN));
    out
}

fn windows() -> Vec<WindowInfo> {
    ["2024-W20", "2024-W21", "2024-W22"]
        .iter()
        .enumerate()
        .map(|(i, l)| WindowInfo { label: l.to_string(), start_sample: i * WEEK, end_sample: (i + 1) * WEEK })
        .collect()
}

fn on_in(a: usize, b: usize) -> usize {
    on_spans().iter().map(|&(s, e)| e.min(b).saturating_sub(s.max(a))).sum()
}

fn quality(sim: f64, k1: f64, kp: f64, verdict: ModelVerdict) -> ModelQuality {
    let pred: Vec<f64> = (0..P).map(|i| k1 + (kp - k1) * i as f64 / (P - 1) as f64).collect();
    let mean = pred.iter().sum::<f64>() / P as f64;
    ModelQuality {
        simulation_fit_pct: Some(sim),
        prediction_fit_pct: pred,
        model_index_pct: Some((mean + sim) / 2.0),
        model_verdict: Some(verdict),
        noise_model: Some("integrated (DMC bias)".into()),
        simulated_std: Some(1.0),
        measured_std: Some(1.5),
        fit_samples: WEEK,
        fit_skipped: None,
    }
}

struct CvSpec {
    name: &'static str,
    tag: &'static str,
    rank: u32,
    objective: Objective,
}

const CVS: [CvSpec; 4] = [
    CvSpec { name: "CV1", tag: "LIC17.OP", rank: 2, objective: Objective::BetweenLimits },
    CvSpec { name: "CV2", tag: "PIC36.OP", rank: 2, objective: Objective::BetweenLimits },
    CvSpec { name: "CV3", tag: "TI67.PV", rank: 3, objective: Objective::BetweenLimits },
    CvSpec { name: "CV4", tag: "LIC19.OPT", rank: 2, objective: Objective::LowLimit },
];

/// CV statistics; `w` is the window (0–2) or 3 for the whole log.
fn cv_stats(c: &CvSpec, w: usize, on: usize) -> CvStats {
    let t = w.min(2) as f64;
    let (model, low, out, avg, peak, vr) = match c.name {
        "CV1" => (quality(78.0 - t, 95.0, 82.0 - t, ModelVerdict::Good), 0.0, 0.0, 0.0, 0.0, 45.0),
        "CV2" if w == 1 => (
            ModelQuality { fit_skipped: Some("MV3 missing over 14 % of the window (at most 10 %)".into()), ..Default::default() },
            0.0,
            0.0,
            0.0,
            0.0,
            30.0,
        ),
        "CV2" => (quality(62.0, 93.0, 70.0, ModelVerdict::Good), 0.0, 0.0, 0.0, 0.0, 30.0),
        "CV3" => (quality(12.0 + 3.0 * t, 88.0, 58.0, ModelVerdict::Disturbance), 2.9, 2.0 + t, 4.6, 14.5, -12.0),
        _ => (
            quality(38.0 - 22.0 * t, 91.0 - 2.0 * t, 58.0 - 19.0 * t, if w >= 2 { ModelVerdict::BadModel } else { ModelVerdict::Marginal }),
            30.1,
            9.0 + 4.0 * t,
            12.0 + 5.0 * t,
            116.6,
            8.0,
        ),
    };
    CvStats {
        name: c.name.into(),
        tag: c.tag.into(),
        lp_tag: Some(format!("{}.LP", c.name)),
        rank: Some(c.rank),
        objective: c.objective,
        on_samples: on,
        high_limit_activation_pct: Some(if c.name == "CV4" { 0.3 } else { 0.0 }),
        low_limit_activation_pct: Some(low),
        lp_out_of_limits_pct: Some(0.0),
        out_of_limits_pct: Some(out),
        average_violation_pct: Some(avg),
        average_violation_all_pct: Some(avg * out / 100.0),
        peak_violation_pct: Some(peak),
        operating_range: Some(40.0),
        variance_on: Some(1.0),
        variance_off: Some(1.0 / (1.0 - vr / 100.0)),
        variance_reduction_pct: Some(vr),
        variance_reduction_blocked_pct: Some(vr - 3.0),
        variance_on_blocked: Some(0.9),
        variance_off_blocked: Some(0.9 / (1.0 - (vr - 3.0) / 100.0)),
        mean_on: Some(50.0),
        mean_off: Some(51.0),
        off_samples: WEEK - on.min(WEEK),
        model,
    }
}

fn mv_stats(name: &str, w: usize, on: usize) -> MvStats {
    let t = w.min(2) as f64;
    let (tag, cost, high, low) = match name {
        "MV1" => ("FC10.SP", CostAction::Maximize, 99.8 - t, 0.1),
        "MV2" => ("FC11.SP", CostAction::Minimize, 0.0, 98.2 - 4.0 * t),
        _ => ("TC12.SP", CostAction::Minimize, 0.0, 75.0 - 10.0 * t),
    };
    MvStats {
        name: name.into(),
        tag: tag.into(),
        lp_tag: Some(format!("{name}.LP")),
        cost_action: cost,
        on_samples: on,
        high_limit_activation_pct: Some(high),
        low_limit_activation_pct: Some(low),
        free_pct: Some(100.0 - high - low),
        stuck_at_limit: name != "MV3",
    }
}

/// A first-order step response with `gain`, time constant `tau` and delay
/// `delay` (samples), `n` samples long.
fn step(gain: f64, tau: f64, delay: usize, n: usize) -> Vec<f64> {
    (0..n).map(|k| if k < delay { 0.0 } else { gain * (1.0 - (-((k - delay) as f64) / tau).exp()) }).collect()
}

#[allow(clippy::too_many_arguments)]
fn channel(
    input: &str,
    tag: &str,
    grade: Grade,
    gain: f64,
    old: Option<f64>,
    tau: f64,
    delay: usize,
    skipped: Option<&str>,
) -> ChannelReident {
    let n = 150;
    ChannelReident {
        input: input.into(),
        tag: tag.into(),
        grade,
        relative_bound: match grade {
            Grade::A => 0.1,
            Grade::B => 0.3,
            Grade::C => 0.8,
            Grade::D => 1e12,
        },
        gain: if skipped.is_some() { 0.0 } else { gain },
        gain_bound: 0.15 * gain.abs(),
        old_gain: old,
        num: vec![gain * (1.0 - (-1.0 / tau).exp())],
        den: vec![1.0, -(-1.0 / tau).exp()],
        delay,
        step: if skipped.is_some() { vec![0.0; n] } else { step(gain, tau, delay, n) },
        old_step: old.map(|g| step(g, tau * 0.8, delay, n)),
        sign_change: old.is_some_and(|o| o * gain < 0.0) && skipped.is_none(),
        gain_mismatch: old.is_some_and(|o| (gain / o).abs() > 2.0 || (gain / o).abs() < 0.5) && skipped.is_none(),
        skipped: skipped.map(str::to_string),
    }
}

fn clock(k: usize) -> String {
    forensics::frame::rfc3339(START_NS + k as i64 * PERIOD_NS)
}

fn episodes() -> Vec<ViolationEpisode> {
    let mut out = Vec::new();
    for (n, &s) in incidents().iter().enumerate() {
        let movers = vec![
            Mover { name: "FF1".into(), kind: "ff".into(), tag: "TI5.PV".into(), sample: s - 16, lead_s: 1200.0, direction: "down".into() },
            Mover { name: "MV2".into(), kind: "mv".into(), tag: "MV2.LP".into(), sample: s + 9, lead_s: -300.0, direction: "up".into() },
            Mover { name: "MV3".into(), kind: "mv".into(), tag: "MV3.LP".into(), sample: s + 10, lead_s: -360.0, direction: "up".into() },
        ];
        let text = format!(
            "CV4 (LIC19.OPT) went below its low limit first at {} (peak 13.3 % of range, 36 min); before it moved: FF1 down (20 min before); the MVs answered: MV2 (+5 min), MV3 (+6 min); CV3 was sacrificed",
            clock(s + 4)
        );
        out.push(ViolationEpisode {
            cv: "CV4".into(),
            tag: "LIC19.OPT".into(),
            rank: Some(2),
            side: Side::Low,
            start_sample: s + 4,
            end_sample: s + 40,
            duration_s: 36.0 * 60.0,
            peak_violation_pct: 13.3,
            incident: n,
            initiating: true,
            follows: None,
            sacrificed: false,
            movers: movers.clone(),
            text: text.clone(),
        });
        out.push(ViolationEpisode {
            cv: "CV3".into(),
            tag: "TI67.PV".into(),
            rank: Some(3),
            side: Side::Low,
            start_sample: s + 20,
            end_sample: s + 35,
            duration_s: 15.0 * 60.0,
            peak_violation_pct: 12.9,
            incident: n,
            initiating: false,
            follows: Some("CV4".into()),
            sacrificed: true,
            movers,
            text: format!("part of incident {n}: {text}"),
        });
    }
    out
}

fn report() -> AuditReport {
    let wins = windows();
    let app_windows: Vec<AppWindow> = wins
        .iter()
        .enumerate()
        .map(|(i, w)| {
            let on = on_in(w.start_sample, w.end_sample);
            AppWindow {
                label: w.label.clone(),
                start_sample: w.start_sample,
                end_sample: w.end_sample,
                service_factor_pct: 100.0 * on as f64 / WEEK as f64,
                longest_on_s: on_spans().iter().map(|&(a, b)| b.min(w.end_sample).saturating_sub(a.max(w.start_sample))).max().unwrap_or(0)
                    as f64
                    * 60.0,
                mvs: ["MV1", "MV2", "MV3"].iter().map(|m| mv_stats(m, i, on)).collect(),
                cvs: CVS.iter().map(|c| cv_stats(c, i, on)).collect(),
            }
        })
        .collect();
    let on_total = on_in(0, LEN);
    let longest = on_spans().into_iter().max_by_key(|&(a, b)| b - a).unwrap();
    let app = AppAudit {
        app: "KHU".into(),
        status_tag: "KHU.ON".into(),
        service_factor_pct: 100.0 * on_total as f64 / LEN as f64,
        service_factor_known_pct: 100.0 * on_total as f64 / LEN as f64,
        longest_on_s: (longest.1 - longest.0) as f64 * 60.0,
        longest_on: Some(SampleSpan { start_sample: longest.0, end_sample: longest.1 }),
        on_samples: on_total,
        off_samples: LEN - on_total,
        prediction_horizon: P,
        samples_per_interval: 1,
        mvs: ["MV1", "MV2", "MV3"].iter().map(|m| mv_stats(m, 3, on_total)).collect(),
        cvs: CVS.iter().map(|c| cv_stats(c, 3, on_total)).collect(),
        windows: app_windows,
        step_test: None,
        episodes: episodes(),
        reident: vec![
            CvReident {
                cv: "CV4".into(),
                tag: "LIC19.OPT".into(),
                samples: LEN - on_total,
                period_s: 60.0,
                arx_order: 30,
                channels: vec![
                    channel("MV1", "FC10.SP", Grade::A, 0.55, Some(0.5), 12.0, 2, None),
                    channel("MV2", "FC11.SP", Grade::B, -0.3, Some(0.8), 20.0, 3, None),
                    channel("MV3", "TC12.SP", Grade::B, 0.6, Some(0.2), 15.0, 1, None),
                ],
                skipped: None,
            },
            CvReident {
                cv: "CV3".into(),
                tag: "TI67.PV".into(),
                samples: LEN - on_total,
                period_s: 60.0,
                arx_order: 30,
                channels: vec![
                    channel("MV2", "FC11.SP", Grade::B, -1.0, Some(-1.2), 25.0, 5, None),
                    channel("FF1", "TI5.PV", Grade::C, 0.4, None, 40.0, 8, None),
                ],
                skipped: None,
            },
            CvReident {
                cv: "CV1".into(),
                tag: "LIC17.OP".into(),
                samples: LEN - on_total,
                period_s: 60.0,
                arx_order: 30,
                channels: vec![channel(
                    "MV1",
                    "FC10.SP",
                    Grade::D,
                    0.2,
                    Some(0.25),
                    10.0,
                    1,
                    Some("MV1 did not move over the usable samples"),
                )],
                skipped: None,
            },
        ],
    };
    let kpis = |name: &str, std: f64, travel: f64, osc: Option<(f64, f64)>| LoopKpis {
        loop_name: name.into(),
        unit: Some("KHU".into()),
        under_mpc: None,
        samples: LEN,
        error_variance: Some(std * std),
        error_std_pct: Some(std),
        iae_per_hour: Some(std * 40.0),
        oscillation_index: osc.map(|o| o.0),
        oscillation_period_s: osc.map(|o| o.1),
        valve_travel_pct_per_day: Some(travel),
        manual_pct: Some(0.0),
        auto_pct: Some(100.0),
        cascade_pct: Some(0.0),
        quiet_error_std_pct: Some(std * 0.9),
        stiction: Some(if osc.is_some() { Likelihood::Likely } else { Likelihood::Unlikely }),
        stiction_probability: Some(if osc.is_some() { 0.9 } else { 0.2 }),
        stiction_s_pct: osc.map(|_| 2.5),
        stiction_j_pct: osc.map(|_| 1.0),
        stiction_reason: Some("Verdict: stiction likely.".into()),
    };
    let finding = |severity, topic: &str, app: Option<&str>, subject: &str, text: &str| Finding {
        severity,
        topic: topic.into(),
        app: app.map(str::to_string),
        subject: subject.into(),
        text: text.into(),
    };
    let n = incidents().len();
    AuditReport {
        apps: vec![app],
        loops: vec![kpis("LIC19", 4.3, 310.0, Some((1.8, 18_000.0))), kpis("LIC17", 0.6, 95.0, None)],
        alike: vec![AlikeComparison {
            worse: "LIC19".into(),
            better: "LIC17".into(),
            error_std_ratio: Some(7.2),
            valve_travel_ratio: Some(3.3),
            flagged: true,
            text: "LIC19's control error is 7.2 times LIC17's (valve travel 3.3 times): the two are alike, LIC19 is the one to look at"
                .into(),
        }],
        windows: wins,
        findings: vec![
            finding(
                Severity::Alarm,
                "model",
                Some("KHU"),
                "CV4",
                "CV4's model looks bad: simulation fit -6.0 %, k-step fits fall from 87.0 % to 20.0 % (model index 11.7 %)",
            ),
            finding(
                Severity::Alarm,
                "violation",
                Some("KHU"),
                "CV4",
                "CV4 (LIC19.OPT) out of limits 17.0 % of MPC-on time; average violation 22.0 %, peak 116.6 % of its operating range",
            ),
            finding(
                Severity::Alarm,
                "reident",
                Some("KHU"),
                "CV4/MV2",
                "CV4 ← MV2: the gain changed sign (0.8000 in the MPC, -0.3000 ± 0.0450 from the data, grade B): re-identify",
            ),
            finding(
                Severity::Warning,
                "limits",
                Some("KHU"),
                "MV1",
                "MV1 sits at its high limit 98.8 % of MPC-on time (cost action maximize): it moves the right way but has no room left for control",
            ),
            finding(
                Severity::Warning,
                "limits",
                Some("KHU"),
                "MV2",
                "MV2 sits at its low limit 94.2 % of MPC-on time (cost action minimize): it moves the right way but has no room left for control",
            ),
            finding(
                Severity::Warning,
                "cause",
                Some("KHU"),
                "CV4",
                &format!("CV4 violated first in {n} of {n} incidents ({n} sacrificed CV episodes followed)"),
            ),
            finding(
                Severity::Warning,
                "reident",
                Some("KHU"),
                "CV4/MV3",
                "CV4 ← MV3: gain mismatch (0.2000 in the MPC, 0.6000 ± 0.0900 from the data, grade B)",
            ),
            finding(Severity::Warning, "regulatory", None, "LIC19", "LIC19's control error is 7.2 times LIC17's (valve travel 3.3 times)"),
            finding(Severity::Warning, "regulatory", None, "LIC19", "LIC19 oscillates regularly (index 1.80, period 5 h)"),
            finding(Severity::Info, "service", Some("KHU"), "KHU", "KHU was on 50.4 % of the time; longest stretch 5 d 12 h"),
            finding(
                Severity::Info,
                "variance",
                Some("KHU"),
                "CV3",
                "CV3's variance is 12.0 % higher with the MPC on (rank 3): variability moved there",
            ),
        ],
        skipped: vec![Skipped {
            what: "KHU/CV2 model fits, 2024-W21".into(),
            reason: "MV3 missing over 14 % of the window (at most 10 %)".into(),
        }],
        // The plant-wide oscillations go to the recording as `oscillation`
        // writes them (the command does that), not through the audit sink.
        oscillation: None,
    }
}

#[derive(Debug, Default)]
struct Decoded {
    scalar_values: usize,
    scalar_breaks: usize,
    samples: Vec<i64>,
    values: Vec<f64>,
    texts: Vec<(i64, String, String)>,
    names: Vec<String>,
    bars: usize,
    documents: Vec<String>,
}

struct Recording {
    entities: BTreeMap<String, Decoded>,
    blueprint_paths: Vec<String>,
}

fn decode(path: &Path) -> Recording {
    let file = std::fs::File::open(path).expect("rrd exists");
    let mut rec = Recording { entities: BTreeMap::new(), blueprint_paths: Vec::new() };
    let scalars = Scalars::descriptor_scalars().component;
    let text = TextLog::descriptor_text().component;
    let level = TextLog::descriptor_level().component;
    let names = SeriesLines::descriptor_names().component;
    let bars = BarChart::descriptor_values().component;
    let doc = TextDocument::descriptor_text().component;
    for msg in DecoderApp::decode_lazy(BufReader::new(file)) {
        let msg = msg.expect("decodes");
        let LogMsg::ArrowMsg(_, arrow) = &msg else { continue };
        let chunk = Chunk::from_arrow_msg(arrow).expect("chunk");
        if msg.store_id().kind() != StoreKind::Recording {
            rec.blueprint_paths.push(chunk.entity_path().to_string());
            continue;
        }
        if chunk.entity_path().is_reserved() {
            continue;
        }
        let d = rec.entities.entry(chunk.entity_path().to_string()).or_default();
        if chunk.is_static() {
            for n in chunk.iter_slices::<String>(names) {
                d.names.extend(n.iter().map(|s| s.to_string()));
            }
            d.bars += chunk.num_rows() * usize::from(chunk.components_identifiers().any(|c| c == bars));
            for t in chunk.iter_slices::<String>(doc) {
                d.documents.extend(t.iter().map(|s| s.to_string()));
            }
            continue;
        }
        let timelines = chunk.timelines();
        let time = timelines.get(&TIME_TIMELINE.into()).unwrap_or_else(|| panic!("{}: no time timeline", chunk.entity_path()));
        let sample = timelines.get(&SAMPLE_TIMELINE.into()).unwrap_or_else(|| panic!("{}: no sample timeline", chunk.entity_path()));
        assert_eq!(timelines.len(), 2, "{}: only our two timelines", chunk.entity_path());
        for (t, k) in time.times_raw().iter().zip(sample.times_raw()) {
            assert_eq!(*t, START_NS + k * PERIOD_NS, "{}: time and sample agree", chunk.entity_path());
        }
        let ks = sample.times_raw().to_vec();
        d.samples.extend(&ks);
        for v in chunk.iter_slices::<f64>(scalars) {
            match v.len() {
                0 => d.scalar_breaks += 1,
                1 => {
                    d.scalar_values += 1;
                    d.values.push(v[0]);
                }
                n => panic!("{n} values in one row"),
            }
        }
        let texts: Vec<String> = chunk.iter_slices::<String>(text).flat_map(|s| s.into_iter().map(|s| s.to_string())).collect();
        let levels: Vec<String> = chunk.iter_slices::<String>(level).flat_map(|s| s.into_iter().map(|s| s.to_string())).collect();
        for (i, t) in texts.into_iter().enumerate() {
            d.texts.push((ks[i], t, levels.get(i).cloned().unwrap_or_default()));
        }
    }
    rec
}

fn write(path: &Path) -> RecordingSummary {
    let plant = Plant::parse(PLANT).expect("plant parses");
    let frame = frame();
    let opts = RerunOptions::default().with_recording_id("audit-test").with_recording_name("KHU audit, 2024-W20 – W22");
    let mut sink = RerunSink::open(&RerunTarget::Save(path.to_path_buf()), "KHU audit", &opts, Some(frame.start_ns)).expect("open");
    sink.write_frame(&frame, Some(&plant)).expect("frame");
    sink.write_periods(&frame, &periods()).expect("periods");
    sink.write_audit(&frame, &report()).expect("audit");
    sink.focus_diagnostics();
    sink.finish().expect("finish")
}

#[test]
fn audit_recording_holds_fits_limits_episodes_findings_and_step_responses() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("audit.rrd");
    let summary = write(&path);
    if let Some(keep) = std::env::var_os("FORENSICS_KEEP_RRD") {
        std::fs::copy(&path, &keep).expect("copy to FORENSICS_KEEP_RRD");
    }
    let rec = decode(&path);
    let p = |e: rerun::EntityPath| e.to_string();
    let cv = |name: &str, parts: &[&str]| p(apaths::var("KHU", "cv", name, parts));
    let mv = |name: &str, parts: &[&str]| p(apaths::var("KHU", "mv", name, parts));

    // Per-window series: first and last sample of each of the three weeks.
    let held: Vec<i64> = (0..3).flat_map(|w| [(w * WEEK) as i64, ((w + 1) * WEEK - 1) as i64]).collect();
    let mut expected: Vec<(String, usize, usize)> = vec![(p(apaths::of_app("KHU", &["service_factor"])), 6, 0)];
    for c in ["CV1", "CV3", "CV4"] {
        for f in ["simulation", "prediction_1", "prediction_p", "model_index"] {
            expected.push((cv(c, &["fit", f]), 6, 0));
        }
    }
    // CV2's fits were not computed in W21: a break over that week.
    for f in ["simulation", "prediction_1", "prediction_p", "model_index"] {
        expected.push((cv("CV2", &["fit", f]), 4, 1));
    }
    for c in ["CV1", "CV2", "CV3", "CV4"] {
        expected.push((cv(c, &["out_of_limits"]), 6, 0));
        expected.push((cv(c, &["average_violation"]), 6, 0));
    }
    for m in ["MV1", "MV2", "MV3"] {
        expected.push((mv(m, &["high_limit_activation"]), 6, 0));
        expected.push((mv(m, &["low_limit_activation"]), 6, 0));
    }
    for (path, values, breaks) in &expected {
        let d = rec.entities.get(path).unwrap_or_else(|| panic!("{path} missing; have {:?}", rec.entities.keys()));
        assert_eq!((d.scalar_values, d.scalar_breaks), (*values, *breaks), "{path}: values, breaks");
        let s = summary.entity(path).unwrap_or_else(|| panic!("{path} not in the summary"));
        assert_eq!((s.kind, s.values, s.breaks), (EntityKind::Scalars, *values, *breaks), "{path}: the summary agrees with the file");
        if *breaks == 0 {
            assert_eq!(d.samples, held, "{path}: held over each window");
        }
    }
    let cv2 = &rec.entities[&cv("CV2", &["fit", "simulation"])];
    assert_eq!(cv2.samples, vec![0, WEEK as i64 - 1, WEEK as i64, 2 * WEEK as i64, 3 * WEEK as i64 - 1]);
    // The values are the report's, the same at both ends of a window.
    let sf = &rec.entities[&p(apaths::of_app("KHU", &["service_factor"]))];
    let r = report();
    let want: Vec<f64> = r.apps[0].windows.iter().flat_map(|w| [w.service_factor_pct; 2]).collect();
    assert_eq!(sf.values, want);
    let mi = &rec.entities[&cv("CV4", &["fit", "model_index"])];
    assert_eq!(mi.values[4], r.apps[0].windows[2].cvs[3].model.model_index_pct.unwrap());
    assert_eq!(rec.entities[&cv("CV4", &["fit", "prediction_p"])].values[0], r.apps[0].windows[0].cvs[3].model.prediction_fit_pct[P - 1]);
    // Names and colours are the same for every CV.
    for c in ["CV1", "CV2", "CV3", "CV4"] {
        assert_eq!(rec.entities[&cv(c, &["fit", "simulation"])].names, vec!["simulation fit"]);
        assert_eq!(rec.entities[&cv(c, &["fit", "prediction_p"])].names, vec!["30-step prediction fit"]);
    }

    // Episodes: one entry per episode (WARN initiating, INFO the others) and
    // one DEBUG line per mover of each incident, in sample order.
    let n = incidents().len();
    assert!(n >= 10, "{n} incidents");
    let ep = &rec.entities[&p(apaths::of_app("KHU", &["episodes"]))];
    assert_eq!(ep.texts.len(), 2 * n + 3 * n);
    assert_eq!(ep.texts.iter().filter(|t| t.2 == "WARN").count(), n);
    assert_eq!(ep.texts.iter().filter(|t| t.2 == "INFO").count(), n);
    assert_eq!(ep.texts.iter().filter(|t| t.2 == "DEBUG").count(), 3 * n);
    assert!(ep.samples.windows(2).all(|w| w[0] <= w[1]), "episodes in sample order");
    let s0 = incidents()[0] as i64;
    assert!(
        ep.texts.contains(&(s0 - 16, "incident 0: FF1 (TI5.PV) moved down 20 min before CV4 left its limits".into(), "DEBUG".into())),
        "{:?}",
        &ep.texts[..4]
    );
    assert!(ep.texts.iter().any(|t| t.0 == s0 + 4 && t.2 == "WARN" && t.1.starts_with("CV4 (LIC19.OPT) went below its low limit first")));
    assert!(ep.texts.iter().any(|t| t.0 == s0 + 20
        && t.2 == "INFO"
        && t.1.starts_with("CV3 (TI67.PV) below its low limit for 15 min, peak 12.9 % of range, sacrificed for CV4; part of incident 0")));
    let s = summary.entity(&p(apaths::of_app("KHU", &["episodes"]))).unwrap();
    assert_eq!((s.kind, s.values), (EntityKind::TextLog, 5 * n));

    // Findings at sample 0, levels by severity, most severe last (the view
    // scrolls to the last entry at the time cursor, which opens at 0); those
    // of no application apart.
    let f = &rec.entities[&p(apaths::of_app("KHU", &["findings"]))];
    assert_eq!(f.texts.len(), 9);
    assert!(f.texts.iter().all(|t| t.0 == 0));
    assert_eq!(
        f.texts.iter().map(|t| t.2.as_str()).collect::<Vec<_>>(),
        ["INFO", "INFO", "WARN", "WARN", "WARN", "WARN", "ERROR", "ERROR", "ERROR"]
    );
    assert!(f.texts[6].1.starts_with("[model] CV4's model looks bad"), "{}", f.texts[6].1);
    let g = &rec.entities[&p(apaths::audit("findings"))];
    assert_eq!(g.texts.len(), 2);
    assert!(g.texts.iter().all(|t| t.2 == "WARN" && t.1.starts_with("[regulatory] LIC19")));

    // Step responses: static bar charts, old where the plant has a model,
    // new where one was identified.
    let rp = |c: &str, i: &str, w: &str| p(apaths::reident("KHU", c, i, w));
    for (c, i, old, new) in [
        ("CV4", "MV1", true, true),
        ("CV4", "MV2", true, true),
        ("CV4", "MV3", true, true),
        ("CV3", "MV2", true, true),
        ("CV3", "FF1", false, true),
        ("CV1", "MV1", true, false),
    ] {
        for (which, there) in [("old", old), ("new", new)] {
            let path = rp(c, i, which);
            assert_eq!(rec.entities.get(&path).map_or(0, |d| d.bars), usize::from(there), "{path}");
            assert_eq!(summary.entity(&path).map(|e| (e.kind, e.values)), there.then_some((EntityKind::BarChart, 150)), "{path}");
        }
    }

    // Summaries as markdown.
    let doc = &rec.entities[&p(apaths::of_app("KHU", &["summary"]))].documents;
    assert_eq!(doc.len(), 1);
    for needle in [
        "## MPC KHU",
        "| CV4 | LIC19.OPT | 2 | low limit |",
        "**bad model**",
        "**gain sign changed**",
        "| MV1 | FC10.SP | maximize |",
        "2024-W22",
    ] {
        assert!(doc[0].contains(needle), "{needle} not in\n{}", doc[0]);
    }
    let reg = &rec.entities[&p(apaths::audit("summary"))].documents;
    assert!(reg[0].contains("| LIC19 (KHU) |") && reg[0].contains("**flagged**") && reg[0].contains("## Not computed"), "{}", reg[0]);

    // The MPC's own series the Audit tab shows beside the fits are there.
    for e in [
        paths::mpc_var("KHU", "cv", "CV4", "pv"),
        paths::mpc_var("KHU", "cv", "CV4", "lp_target"),
        paths::mpc_var("KHU", "cv", "CV4", "high"),
        paths::mpc_var("KHU", "cv", "CV4", "low"),
        paths::mpc_var("KHU", "mv", "MV1", "lp_target"),
        paths::mpc_state("KHU"),
    ] {
        assert!(rec.entities.contains_key(&p(e.clone())), "{e}");
    }

    // Layout: a time axis per plot: Tags has 12 (two loops × pv/sp and op;
    // 3 MVs, 4 CVs, 1 FF), Audit 19 (per CV its value and fits; service
    // factor; per MV its value and activation; per CV its violations).
    let axes = rec.blueprint_paths.iter().filter(|p| p.ends_with("/TimeAxis")).count();
    assert_eq!(axes, 12 + 19, "{:?}", rec.blueprint_paths);
    // The two text logs (findings, episodes) drop the entity-path column.
    let columns = rec.blueprint_paths.iter().filter(|p| p.ends_with("/TextLogColumns")).count();
    assert_eq!(columns, 2, "{:?}", rec.blueprint_paths);

    // The summary lists every entity the file has (but the recording
    // properties).
    let listed: std::collections::BTreeSet<&str> = summary.entities.iter().map(|e| e.path.as_str()).collect();
    for path in rec.entities.keys() {
        if !rec.entities[path].names.is_empty() && rec.entities[path].samples.is_empty() && rec.entities[path].bars == 0 {
            continue; // a style without data (a series with no value at all is not logged)
        }
        assert!(listed.contains(path.as_str()), "{path} in the file but not in the summary");
    }

    // The viewer's own check, when it is installed.
    if let Ok(out) = std::process::Command::new("rerun").args(["rrd", "verify"]).arg(&path).output() {
        assert!(
            out.status.success(),
            "rerun rrd verify: {}\n{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        );
    } else {
        eprintln!("rerun not on PATH: `rerun rrd verify` skipped");
    }
}
