//! The audit report sinks (`sink::report`, `sink::findings`) on a hand-built
//! `AuditReport` of a KHU-like application (3 MVs, 4 CVs, 3 weekly windows,
//! violation incidents, re-identified channels, loops, findings; cf. §7.3–7.4)
//! over a real three-week frame at 15 s (120 960 samples).
//!
//! Checks: the files exist; the HTML is self-contained (no `src`/`href`
//! outside the page, no script), balanced, escaped, one `<svg>` per plot,
//! small plots, the summary first; the Markdown has the same tables and its
//! images exist; the output is deterministic; the Parquet findings read back
//! with the expected rows. Then headless Chromium renders the page without
//! a console message (skipped when `chromium` is not on PATH, unless
//! `FORENSICS_REQUIRE_CHROMIUM=1`).
//!
//! `FORENSICS_REPORT_OUT=dir` keeps the report (and the screenshot) there.

use crate::common;

use std::path::PathBuf;

use forensics::diag::mpc::*;
use forensics::diag::stiction::Likelihood;
use forensics::frame::{AlignStats, TagFrame};
use forensics::plant::{CostAction, Objective, Plant};
use forensics::sink::findings::write_findings;
use forensics::sink::report::{ReportMeta, write_report};

/// 2024-05-13T00:00:00Z, a Monday.
const T0: i64 = 1_715_558_400_000_000_000;
const PERIOD_NS: i64 = 15_000_000_000;
const MIN: usize = 4;
const HOUR: usize = 240;
const DAY: usize = 5760;
const N: usize = 21 * DAY;

/// MPC-on stretches (sample ranges); the first is the longest (2 d 5 h).
const ON: [(usize, usize); 4] = [
    (DAY + 6 * HOUR, 3 * DAY + 11 * HOUR),
    (8 * DAY + 8 * HOUR, 9 * DAY + 2 * HOUR),
    (15 * DAY, 16 * DAY + 12 * HOUR),
    (18 * DAY + 9 * HOUR, 18 * DAY + 17 * HOUR),
];
/// Status tag not valid (bad quality).
const STATUS_BAD: (usize, usize) = (12 * DAY, 12 * DAY + 3 * HOUR);

/// CV4 violation episodes below its low limit (start, end), in the long stretch and in the third.
fn cv4_episodes() -> Vec<(usize, usize)> {
    let a = ON[0].0;
    vec![
        (a + 3 * HOUR, a + 3 * HOUR + 40 * MIN),
        (a + 14 * HOUR, a + 15 * HOUR),
        (a + 30 * HOUR, a + 30 * HOUR + 30 * MIN),
        (a + 44 * HOUR, a + 45 * HOUR + 20 * MIN),
        (ON[2].0 + 10 * HOUR, ON[2].0 + 11 * HOUR),
    ]
}

/// CV3 episodes above its high limit, after CV4's (sacrificed).
fn cv3_episodes() -> Vec<(usize, usize)> {
    let e = cv4_episodes();
    vec![(e[1].0 + 20 * MIN, e[1].0 + 50 * MIN), (e[3].0 + 30 * MIN, e[3].0 + 70 * MIN)]
}

const PLANT: &str = r#"
name = "KHU hydrotreater"

[[loops]]
name = "FIC101"
unit = "feed"
pv = "FIC101.PV"
sp = "FIC101.SP"
op = "FIC101.OP"

[[loops]]
name = "LIC17"
unit = "flash drum"
pv = "LIC17.PV"
sp = "LIC17.SP"
op = "LIC17.OP"
alike = ["LIC19"]

[[loops]]
name = "LIC19"
unit = "accumulator"
pv = "LIC19.PV"
sp = "LIC19.SP"
op = "LIC19.OP"

[[mpc]]
name = "KHU"
status = "KHU.on"
control_interval_s = 60
prediction_horizon = 30

[[mpc.mv]]
name = "MV1"
sp = "FIC101.SP"
lp_target = "KHU.MV1.LP"
high = "KHU.MV1.HI"
low = 40.0
cost_action = "maximize"

[[mpc.mv]]
name = "MV2"
sp = "TIC102.SP"
lp_target = "KHU.MV2.LP"
high = 380.0
low = "KHU.MV2.LO"
cost_action = "minimize"

[[mpc.mv]]
name = "MV3"
sp = "PIC103.SP"
lp_target = "KHU.MV3.LP"
low = 2.0
cost_action = "minimize"

[[mpc.cv]]
name = "CV1"
pv = "TI201.PV"
lp_target = "KHU.CV1.LP"
high = 350.0
low = 330.0
rank = 1

[[mpc.cv]]
name = "CV2"
pv = "PI202.PV"
lp_target = "KHU.CV2.LP"
high = 12.0
low = 8.0
rank = 1

[[mpc.cv]]
name = "CV3"
pv = "AI203.PV"
lp_target = "KHU.CV3.LP"
high = 0.5
low = 0.0
rank = 3

[[mpc.cv]]
name = "CV4"
pv = "LIC19.OP"
lp_target = "KHU.CV4.LP"
high = "KHU.CV4.HI"
low = "KHU.CV4.LO"
rank = 2
objective = "low_limit"
"#;

/// Deterministic noise in [-1, 1).
struct Noise(u64);
impl Noise {
    fn next(&mut self) -> f64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        (self.0 >> 11) as f64 / (1u64 << 52) as f64 - 1.0
    }
}

fn on_mask() -> Vec<bool> {
    let mut m = vec![false; N];
    for (a, b) in ON {
        m[a..b].fill(true);
    }
    m
}

/// Bump 0 → 1 → 0 over [a, b), for excursions.
fn bump(k: usize, eps: &[(usize, usize)]) -> f64 {
    eps.iter().filter(|(a, b)| (*a..*b).contains(&k)).map(|(a, b)| (std::f64::consts::PI * (k - a) as f64 / (b - a) as f64).sin()).sum()
}

fn frame() -> TagFrame {
    let on = on_mask();
    let mut nz = Noise(0x9E37_79B9_7F4A_7C15);
    let mut tags: Vec<(String, Vec<f64>, Vec<bool>)> = Vec::new();
    let mut add = |name: &str, f: &mut dyn FnMut(usize) -> f64| {
        let x: Vec<f64> = (0..N).map(&mut *f).collect();
        tags.push((name.to_string(), x, vec![true; N]));
    };
    let day = |k: usize| (2.0 * std::f64::consts::PI * k as f64 / DAY as f64).sin();
    add("KHU.on", &mut |k| f64::from(u8::from(on[k])));
    // MV1: pushed to its high limit while on.
    add("KHU.MV1.HI", &mut |k| if k < 9 * DAY { 120.0 } else { 125.0 });
    add("KHU.MV1.LP", &mut |k| if on[k] { if k < 9 * DAY { 120.0 } else { 125.0 } } else { 100.0 + 5.0 * day(k) });
    add("FIC101.SP", &mut |k| if on[k] { if k < 9 * DAY { 119.6 } else { 124.6 } } else { 100.0 + 5.0 * day(k) });
    add("FIC101.PV", &mut |k| if on[k] { 119.5 } else { 100.0 + 5.0 * day(k) } + 0.4 * (k as f64 * 0.37).sin());
    add("FIC101.OP", &mut |k| 55.0 + 6.0 * day(k));
    // MV2: pushed to its low limit, backs off when CV4 violates.
    let e4 = cv4_episodes();
    add("KHU.MV2.LO", &mut |_| 350.0);
    add("KHU.MV2.LP", &mut |k| if on[k] { 350.0 + 14.0 * bump(k, &e4) } else { 362.0 + 4.0 * day(k) });
    add("TIC102.SP", &mut |k| if on[k] { 350.5 + 13.0 * bump(k, &e4) } else { 362.0 + 4.0 * day(k) });
    // MV3: free.
    add("KHU.MV3.LP", &mut |k| 4.0 + 1.2 * (k as f64 / 900.0).sin());
    add("PIC103.SP", &mut |k| 4.0 + 1.2 * (k as f64 / 900.0).sin() + 0.05 * (k as f64 * 0.21).sin());
    // CVs.
    add("KHU.CV1.LP", &mut |_| 340.0);
    add("TI201.PV", &mut |k| 340.0 + 2.0 * day(k) + 0.8 * (k as f64 * 0.05).sin());
    add("KHU.CV2.LP", &mut |_| 10.0);
    add("PI202.PV", &mut |k| 10.0 + 0.6 * day(k) + 0.9 * bump(k, &e4));
    let e3 = cv3_episodes();
    add("KHU.CV3.LP", &mut |_| 0.45);
    add("AI203.PV", &mut |k| 0.42 + 0.02 * (k as f64 / 400.0).sin() + 0.2 * bump(k, &e3));
    add("KHU.CV4.HI", &mut |_| 60.0);
    add("KHU.CV4.LO", &mut |k| if k < 10 * DAY { 20.0 } else { 18.0 });
    add("KHU.CV4.LP", &mut |k| if on[k] { if k < 10 * DAY { 20.0 } else { 18.0 } } else { 30.0 });
    add("LIC19.OP", &mut |k| if on[k] { 21.0 } else { 30.0 } + 1.5 * (k as f64 / 180.0).sin() - 12.0 * bump(k, &e4));
    add("LIC19.SP", &mut |_| 50.0);
    add("LIC19.PV", &mut |k| 50.0 + 6.0 * (k as f64 / 520.0).sin());
    add("LIC17.SP", &mut |_| 45.0);
    add("LIC17.PV", &mut |k| 45.0 + 0.5 * (k as f64 / 130.0).sin());
    add("LIC17.OP", &mut |k| 38.0 + 3.0 * (k as f64 / 130.0).cos());
    // Measurement noise on everything but the status and the limits.
    for (name, x, _) in tags.iter_mut() {
        if name.ends_with(".PV") || name.ends_with(".OP") {
            for v in x.iter_mut() {
                *v += 0.15 * nz.next();
            }
        }
    }
    let (status_j, _) = tags.iter().enumerate().find(|(_, t)| t.0 == "KHU.on").unwrap();
    tags[status_j].2[STATUS_BAD.0..STATUS_BAD.1].fill(false);
    tags.sort_by(|a, b| a.0.cmp(&b.0));
    let n_tags = tags.len();
    TagFrame {
        start_ns: T0,
        period_ns: PERIOD_NS,
        len: N,
        tags: tags.iter().map(|t| t.0.clone()).collect(),
        columns: tags.iter().map(|t| t.1.clone()).collect(),
        valid: tags.into_iter().map(|t| t.2).collect(),
        stats: vec![AlignStats::default(); n_tags],
    }
}

fn kfits(start: f64, end: f64, p: usize, curve: f64) -> Vec<f64> {
    (0..p).map(|i| start + (end - start) * (i as f64 / (p - 1) as f64).powf(curve)).collect()
}

fn mq(sim: Option<f64>, k1: f64, kp: f64, curve: f64, verdict: ModelVerdict, n: usize) -> ModelQuality {
    let fits = kfits(k1, kp, 30, curve);
    let mean = fits.iter().sum::<f64>() / 30.0;
    ModelQuality {
        simulation_fit_pct: sim,
        model_index_pct: sim.map(|s| (mean + s) / 2.0),
        prediction_fit_pct: fits,
        model_verdict: Some(verdict),
        noise_model: Some("integrated white (1/Δ)".into()),
        simulated_std: sim.map(|s| 0.5 + s / 200.0),
        measured_std: Some(1.0),
        fit_samples: n,
        fit_skipped: None,
    }
}

#[allow(clippy::too_many_arguments)]
fn mv(name: &str, tag: &str, lp: &str, cost: CostAction, hi: Option<f64>, lo: Option<f64>, stuck: bool, on: usize) -> MvStats {
    MvStats {
        name: name.into(),
        tag: tag.into(),
        lp_tag: Some(lp.into()),
        cost_action: cost,
        on_samples: on,
        high_limit_activation_pct: hi,
        low_limit_activation_pct: lo,
        free_pct: Some(100.0 - hi.unwrap_or(0.0) - lo.unwrap_or(0.0)),
        stuck_at_limit: stuck,
    }
}

#[allow(clippy::too_many_arguments)]
fn cv(
    name: &str,
    tag: &str,
    rank: u32,
    objective: Objective,
    act: (f64, f64),
    viol: (f64, f64, f64, f64),
    var: (Option<f64>, Option<f64>),
    model: ModelQuality,
    on: usize,
) -> CvStats {
    let (avg, avg_all, peak, ool) = viol;
    CvStats {
        name: name.into(),
        tag: tag.into(),
        lp_tag: Some(format!("KHU.{name}.LP")),
        rank: Some(rank),
        objective,
        on_samples: on,
        high_limit_activation_pct: Some(act.0),
        low_limit_activation_pct: Some(act.1),
        lp_out_of_limits_pct: Some(if name == "CV4" { 1.2 } else { 0.0 }),
        out_of_limits_pct: Some(ool),
        average_violation_pct: Some(avg),
        average_violation_all_pct: Some(avg_all),
        peak_violation_pct: Some(peak),
        operating_range: Some(if name == "CV4" { 40.0 } else { 20.0 }),
        variance_on: var.0,
        variance_off: var.1,
        variance_reduction_pct: match var {
            (Some(a), Some(b)) => Some(100.0 * (1.0 - a / b)),
            _ => None,
        },
        variance_reduction_blocked_pct: match var {
            (Some(a), Some(b)) => Some(100.0 * (1.0 - 1.15 * a / b)),
            _ => None,
        },
        variance_on_blocked: var.0.map(|v| v * 1.15),
        variance_off_blocked: var.1,
        mean_on: Some(if name == "CV4" { 21.0 } else { 10.0 }),
        mean_off: var.1.map(|_| if name == "CV4" { 30.0 } else { 10.2 }),
        off_samples: if var.1.is_some() { N - 27_600 - 720 } else { 0 },
        model,
    }
}

fn step(gain: f64, tau: f64, delay: usize) -> Vec<f64> {
    (0..240).map(|k| if k < delay { 0.0 } else { gain * (1.0 - (-((k - delay) as f64) / tau).exp()) }).collect()
}

fn channel(input: &str, tag: &str, grade: Grade, gain: f64, old: Option<f64>, sign: bool, mismatch: bool) -> ChannelReident {
    ChannelReident {
        input: input.into(),
        tag: tag.into(),
        grade,
        relative_bound: match grade {
            Grade::A => 0.08,
            Grade::B => 0.22,
            Grade::C => 0.6,
            Grade::D => 1.4,
        },
        gain,
        gain_bound: gain.abs() * 0.1 + 0.02,
        old_gain: old,
        num: vec![0.0, 0.05 * gain],
        den: vec![1.0, -0.95],
        delay: 4,
        step: step(gain, 30.0, 4),
        old_step: old.map(|g| step(g, 45.0, 6)),
        sign_change: sign,
        gain_mismatch: mismatch,
        skipped: None,
    }
}

/// Whole-log and per-window statistics of the application.
fn report() -> AuditReport {
    let on_total = 27_600;
    let good = |n| mq(Some(71.0), 95.0, 82.0, 1.0, ModelVerdict::Good, n);
    let cvs_whole = vec![
        cv("CV1", "TI201.PV", 1, Objective::BetweenLimits, (0.0, 0.0), (0.0, 0.0, 0.0, 0.0), (Some(0.9), None), good(N), on_total),
        cv(
            "CV2",
            "PI202.PV",
            1,
            Objective::BetweenLimits,
            (0.0, 0.0),
            (1.1, 0.02, 2.3, 0.9),
            (Some(0.12), Some(0.31)),
            mq(Some(64.0), 93.0, 75.0, 1.0, ModelVerdict::Good, N),
            on_total,
        ),
        cv(
            "CV3",
            "AI203.PV",
            3,
            Objective::BetweenLimits,
            (0.07, 2.85),
            (4.6, 0.35, 14.53, 3.1),
            (Some(0.0009), Some(0.0011)),
            mq(Some(18.0), 91.0, 70.0, 0.8, ModelVerdict::Disturbance, N),
            on_total,
        ),
        cv(
            "CV4",
            "LIC19.OP",
            2,
            Objective::LowLimit,
            (0.31, 30.08),
            (20.88, 3.84, 116.64, 18.4),
            (Some(9.8), Some(8.1)),
            mq(Some(-12.0), 92.0, 10.0, 0.45, ModelVerdict::BadModel, N),
            on_total,
        ),
    ];
    let mvs_whole = vec![
        mv("MV1", "FIC101.SP", "KHU.MV1.LP", CostAction::Maximize, Some(99.76), Some(0.14), true, on_total),
        mv("MV2", "TIC102.SP", "KHU.MV2.LP", CostAction::Minimize, Some(0.0), Some(98.16), true, on_total),
        mv("MV3", "PIC103.SP", "KHU.MV3.LP", CostAction::Minimize, None, Some(4.95), false, on_total),
    ];
    let windows_info = [
        ("2024-W20", 0, 7 * DAY, 31.55, 190_800.0),
        ("2024-W21", 7 * DAY, 14 * DAY, 10.71, 64_800.0),
        ("2024-W22", 14 * DAY, 21 * DAY, 26.19, 129_600.0),
    ];
    let windows: Vec<AppWindow> = windows_info
        .iter()
        .enumerate()
        .map(|(i, &(label, s, e, sf, longest))| {
            let drift = i as f64;
            AppWindow {
                label: label.into(),
                start_sample: s,
                end_sample: e,
                service_factor_pct: sf,
                longest_on_s: longest,
                mvs: mvs_whole.clone(),
                cvs: cvs_whole
                    .iter()
                    .map(|c| {
                        let mut c = c.clone();
                        let m = &mut c.model;
                        m.simulation_fit_pct = m.simulation_fit_pct.map(|v| v - 6.0 * drift);
                        for f in &mut m.prediction_fit_pct {
                            *f -= 2.0 * drift;
                        }
                        m.model_index_pct = m.model_index_pct.map(|v| v - 4.0 * drift);
                        m.fit_samples = e - s;
                        c.on_samples = (on_total as f64 * sf / 100.0) as usize;
                        c
                    })
                    .collect(),
            }
        })
        .collect();
    let step_test = StepTestQuality {
        start_sample: 0,
        end_sample: DAY,
        cvs: cvs_whole
            .iter()
            .map(|c| CvModelQuality {
                name: c.name.clone(),
                tag: c.tag.clone(),
                model: mq(Some(82.0), 96.0, 88.0, 1.0, ModelVerdict::Good, DAY),
            })
            .collect(),
    };
    // Episodes: CV4 starts every incident; CV2 follows in the first, CV3 is
    // sacrificed in the second and fourth.
    let e4 = cv4_episodes();
    let e3 = cv3_episodes();
    let mut episodes = Vec::new();
    let mover = |name: &str, kind: &str, tag: &str, sample: usize, lead_s: f64, dir: &str| Mover {
        name: name.into(),
        kind: kind.into(),
        tag: tag.into(),
        sample,
        lead_s,
        direction: dir.into(),
    };
    for (i, &(a, b)) in e4.iter().enumerate() {
        episodes.push(ViolationEpisode {
            cv: "CV4".into(),
            tag: "LIC19.OP".into(),
            rank: Some(2),
            side: Side::Low,
            start_sample: a,
            end_sample: b,
            duration_s: (b - a) as f64 * 15.0,
            peak_violation_pct: [32.0, 116.64, 41.0, 88.0, 25.0][i],
            incident: i + 1,
            initiating: true,
            follows: None,
            sacrificed: false,
            movers: vec![
                mover("CV4", "cv", "LIC19.OP", a - 2 * MIN, 120.0, "down"),
                mover("MV2", "mv", "KHU.MV2.LP", a + 3 * MIN, -180.0, "up"),
            ],
            text: format!(
                "CV4 (LIC19.OP) fell below its low limit first; the MPC raised MV2 {} later to bring it back.",
                if i == 1 { "3 min" } else { "2 min" }
            ),
        });
    }
    episodes.push(ViolationEpisode {
        cv: "CV2".into(),
        tag: "PI202.PV".into(),
        rank: Some(1),
        side: Side::High,
        start_sample: e4[0].0 + 10 * MIN,
        end_sample: e4[0].0 + 25 * MIN,
        duration_s: 15.0 * 60.0,
        peak_violation_pct: 2.3,
        incident: 1,
        initiating: false,
        follows: Some("CV4".into()),
        sacrificed: false,
        movers: vec![],
        text: "CV2 rose above its high limit 10 min after CV4's violation, as MV2 moved.".into(),
    });
    for (j, &(a, b)) in e3.iter().enumerate() {
        episodes.push(ViolationEpisode {
            cv: "CV3".into(),
            tag: "AI203.PV".into(),
            rank: Some(3),
            side: Side::High,
            start_sample: a,
            end_sample: b,
            duration_s: (b - a) as f64 * 15.0,
            peak_violation_pct: [14.53, 9.2][j],
            incident: [2, 4][j],
            initiating: false,
            follows: Some("CV4".into()),
            sacrificed: true,
            movers: vec![mover("MV2", "mv", "KHU.MV2.LP", a - 17 * MIN, 17.0 * 60.0, "up")],
            text: "CV3 (rank 3) was given up for CV4 (rank 2): it left its high limit after the MPC moved MV2.".into(),
        });
    }
    episodes.sort_by_key(|e| (e.start_sample, e.cv.clone()));
    let reident = vec![
        CvReident {
            cv: "CV1".into(),
            tag: "TI201.PV".into(),
            samples: 0,
            period_s: 60.0,
            arx_order: 0,
            channels: vec![],
            skipped: Some("too little excitation in the MVs with the MPC on".into()),
        },
        CvReident {
            cv: "CV2".into(),
            tag: "PI202.PV".into(),
            samples: 27_600,
            period_s: 60.0,
            arx_order: 30,
            channels: vec![
                channel("MV1", "FIC101.SP", Grade::A, 0.075, Some(0.08), false, false),
                channel("MV2", "TIC102.SP", Grade::B, -0.04, Some(0.05), true, false),
                ChannelReident {
                    gain: 0.0,
                    relative_bound: 1e12,
                    step: vec![0.0; 240],
                    skipped: Some("MV3 did not move over the usable samples".into()),
                    ..channel("MV3", "PIC103.SP", Grade::D, 0.0, None, false, false)
                },
            ],
            skipped: None,
        },
        CvReident {
            cv: "CV4".into(),
            tag: "LIC19.OP".into(),
            samples: 27_600,
            period_s: 60.0,
            arx_order: 30,
            channels: vec![
                channel("MV1", "FIC101.SP", Grade::B, 3.1, Some(1.2), false, true),
                channel("MV2", "TIC102.SP", Grade::A, -0.9, Some(-0.8), false, false),
                channel("MV3", "PIC103.SP", Grade::C, 0.2, Some(0.4), false, false),
            ],
            skipped: None,
        },
    ];
    let app = AppAudit {
        app: "KHU".into(),
        status_tag: "KHU.on".into(),
        service_factor_pct: 22.82,
        service_factor_known_pct: 22.95,
        longest_on_s: 190_800.0,
        longest_on: Some(SampleSpan { start_sample: ON[0].0, end_sample: ON[0].1 }),
        on_samples: on_total,
        off_samples: N - on_total - 720,
        prediction_horizon: 30,
        samples_per_interval: 4,
        mvs: mvs_whole,
        cvs: cvs_whole,
        windows,
        step_test: Some(step_test),
        episodes,
        reident,
    };
    let kpi = |name: &str, unit: &str, under: Option<&str>, std: f64, quiet: f64, osc: f64| LoopKpis {
        loop_name: name.into(),
        unit: Some(unit.into()),
        under_mpc: under.map(str::to_string),
        samples: N,
        error_variance: Some((std * 0.5).powi(2)),
        error_std_pct: Some(std),
        iae_per_hour: Some(std * 3.1),
        oscillation_index: Some(osc),
        oscillation_period_s: Some(3_260.0),
        valve_travel_pct_per_day: Some(std * 40.0),
        manual_pct: Some(0.0),
        auto_pct: Some(if under.is_some() { 0.0 } else { 100.0 }),
        cascade_pct: Some(if under.is_some() { 100.0 } else { 0.0 }),
        quiet_error_std_pct: Some(quiet),
        stiction: Some(if osc > 1.0 { Likelihood::Possible } else { Likelihood::Unlikely }),
        stiction_probability: Some(if osc > 1.0 { 0.7 } else { 0.2 }),
        stiction_s_pct: (osc > 1.0).then_some(2.0),
        stiction_j_pct: (osc > 1.0).then_some(0.8),
        stiction_reason: None,
    };
    let loops = vec![
        kpi("FIC101", "feed", Some("KHU/MV1"), 0.45, 0.3, 0.4),
        kpi("LIC17", "flash drum", None, 1.2, 1.1, 0.6),
        LoopKpis { oscillation_period_s: None, ..kpi("LIC19", "accumulator", None, 4.1, 3.9, 1.8) },
    ];
    let alike = vec![AlikeComparison {
        worse: "LIC19".into(),
        better: "LIC17".into(),
        error_std_ratio: Some(3.42),
        valve_travel_ratio: Some(3.4),
        flagged: true,
        text: "LIC19's control error is 3.4 times LIC17's, also where no set point moved: the loop itself (valve backlash, tuning), not the MPC.".into(),
    }];
    let finding = |severity, topic: &str, app: Option<&str>, subject: &str, text: &str| Finding {
        severity,
        topic: topic.into(),
        app: app.map(str::to_string),
        subject: subject.into(),
        text: text.into(),
    };
    let k = Some("KHU");
    let cv4_index = app.cvs[3].model.model_index_pct.unwrap();
    let bad_model = format!("bad model: model index {cv4_index:.1} %, simulation fit −12 %, k-step fits falling from 92 % to 10 %.");
    let findings = vec![
        finding(
            Severity::Alarm,
            "violation",
            k,
            "CV4",
            "out of limits 18.4 % of MPC-on time, peak violation 116.6 % of its operating range.",
        ),
        finding(
            Severity::Alarm,
            "cause",
            k,
            "CV4",
            "started all 5 violation incidents; the MPC sacrificed CV3 (rank 3) twice to bring it back.",
        ),
        finding(Severity::Alarm, "model", k, "CV4", &bad_model),
        finding(
            Severity::Alarm,
            "regulatory",
            None,
            "LIC19",
            "control error 3.4 × that of the alike loop LIC17, also without set-point moves.",
        ),
        finding(Severity::Warning, "service", k, "KHU", "service factor 22.8 %: the MPC was on less than a quarter of the log."),
        finding(Severity::Warning, "limits", k, "MV1", "at its high limit 99.8 % of MPC-on time (maximize): no freedom left for control."),
        finding(Severity::Warning, "limits", k, "MV2", "at its low limit 98.2 % of MPC-on time (minimize): no freedom left for control."),
        finding(Severity::Warning, "reident", k, "CV2 ← MV2", "re-identified gain −0.04 has the opposite sign of the plant file's 0.05."),
        finding(Severity::Warning, "reident", k, "CV4 ← MV1", "re-identified gain 3.1 is 2.6 × the plant file's 1.2."),
        finding(
            Severity::Info,
            "model",
            k,
            "CV3",
            "good k-step fits but a low simulation fit: probably unmeasured disturbances, not the model.",
        ),
        finding(Severity::Info, "variance", k, "CV4", "variance 21 % higher with the MPC on than off."),
    ];
    AuditReport {
        apps: vec![app],
        loops,
        alike,
        windows: windows_info.iter().map(|&(l, s, e, _, _)| WindowInfo { label: l.into(), start_sample: s, end_sample: e }).collect(),
        findings,
        skipped: vec![Skipped {
            what: "KHU/CV1 variance reduction".into(),
            reason:
                "no valid CV1 samples with the MPC off (<tag> TI201.PV bad while off) & so nothing to compare; check the historian export"
                    .into(),
        }],
        oscillation: Some(oscillation()),
    }
}

/// The plant-wide analysis over 20 two-day windows every day: LIC19's
/// 22-minute limit cycle from day 6 on, and its second harmonic.
fn oscillation() -> PlantOscillations {
    use forensics::diag::plantwide::{Confidence, Diagnosis, HarmonicRef, LoopRank, OciRank};
    use forensics::segment::{WindowMode, Windowing};
    let windows: Vec<WindowInfo> =
        (0..20).map(|i| WindowInfo { label: format!("w{}", i + 1), start_sample: i * DAY, end_sample: (i + 2) * DAY }).collect();
    let seen: Vec<usize> = (5..20).collect();
    let d = |rank: usize, period_s: f64, harmonic: Option<usize>| Diagnosis {
        rank,
        cycles_per_sample: 15.0 / period_s,
        period_s,
        period_samples: period_s / 15.0,
        envelope: 0.8,
        strongest_window: "w12".into(),
        windows: seen.len(),
        windows_analysed: windows.len(),
        seen_in: seen.clone(),
        harmonic_of: harmonic.map(|_| 1),
        harmonic,
        harmonics: if harmonic.is_none() { vec![HarmonicRef { rank: 2, n: 2, period_s: period_s / 2.0 }] } else { Vec::new() },
        same_frequency_as: Vec::new(),
        first_seen: "2024-05-18T00:00:00Z".into(),
        last_seen: "2024-06-03T00:00:00Z".into(),
        oscillating_tags: vec!["LIC19.PV".into(), "LIC19.OP".into()],
        oscillating_loops: vec!["LIC19".into()],
        oci_ranking: vec![OciRank { tag: "LIC19.PV".into(), oci: 9.7, candidate: true }],
        digraph_candidates: Vec::new(),
        upstream_not_oscillating: Vec::new(),
        partial_candidates: Vec::new(),
        unexplained_loops: Vec::new(),
        ranking: vec![LoopRank {
            name: "LIC19".into(),
            oscillating: true,
            digraph_candidate: false,
            oci_candidate: true,
            verdict: forensics::diag::nonlinearity::Verdict::Stiction,
            apparent_stiction_pct: Some(3.1),
            max_oci: Some(9.7),
        }],
        root_cause: Some("LIC19".into()),
        confidence: Confidence::High,
        root_cause_confidence: Some(Confidence::Medium),
        caveats: vec!["Only one loop oscillates: the digraph has nothing to narrow.".into()],
        disagreeing_windows: Vec::new(),
        reasoning: vec!["LIC19 alone oscillates at 22 min.".into()],
        headline: format!("{} s oscillation in 2 tags, 15 of 20 windows (confidence high): root cause LIC19 (confidence medium)", period_s),
    };
    let diagnosis = vec![d(1, 1320.0, None), d(2, 660.0, Some(2))];
    PlantOscillations {
        windowing: Windowing::new(
            WindowMode::Given,
            2 * DAY,
            DAY,
            windows.len(),
            15.0,
            "20 windows of 2 d every 1 d (--window, --step)".into(),
        ),
        windows,
        diagnosis,
    }
}

fn meta() -> ReportMeta {
    ReportMeta {
        log: "khu-2024-05.mcap".into(),
        plant: "KHU hydrotreater".into(),
        forensics_version: "0.1.0".into(),
        command: "forensics audit khu-2024-05.mcap --plant khu.toml --report out/".into(),
    }
}

/// Plots the HTML must hold for [`report`]: service timeline, SF per window,
/// MV activation, 3 MV trajectories, CV violations, worst-CV trajectory,
/// 4 model trends, k-step curves, variance, episodes, regulatory, the
/// plant-wide oscillations' strips, and the 4 grade A/B re-identified
/// channels.
const EXPECTED_PLOTS: usize = 1 + 1 + 1 + 3 + 1 + 1 + 4 + 1 + 1 + 1 + 1 + 1 + 4;

struct Out {
    _tmp: tempfile::TempDir,
    dir: PathBuf,
    files: Vec<PathBuf>,
    html: String,
}

fn write(sub: &str) -> Out {
    let tmp = tempfile::tempdir().unwrap();
    let dir = match std::env::var_os("FORENSICS_REPORT_OUT") {
        Some(d) => PathBuf::from(d).join(sub),
        None => tmp.path().join(sub),
    };
    let plant = Plant::parse(PLANT).unwrap();
    let files = write_report(&dir, &frame(), &plant, &report(), &meta()).unwrap();
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    Out { _tmp: tmp, dir, files, html }
}

/// Values of attribute `attr` (`src=`, `href=`) in `html`.
fn attr_values<'a>(html: &'a str, attr: &str) -> Vec<&'a str> {
    let mut out = Vec::new();
    let mut rest = html;
    while let Some(i) = rest.find(attr) {
        let after = &rest[i + attr.len()..];
        let q = after.chars().next().unwrap_or(' ');
        let v = if q == '"' || q == '\'' { after[1..].split(q).next().unwrap_or("") } else { after.split([' ', '>']).next().unwrap_or("") };
        out.push(v);
        rest = &after[1.min(after.len())..];
    }
    out
}

/// Tags open and close in order (void elements and `/>` aside; `<style>`
/// content skipped). Returns the first problem.
fn check_balanced(html: &str) -> Result<(), String> {
    const VOID: [&str; 6] = ["meta", "br", "hr", "img", "input", "link"];
    let mut stack: Vec<String> = Vec::new();
    let mut i = 0;
    let b = html.as_bytes();
    while let Some(off) = html[i..].find('<') {
        let s = i + off;
        let e = s + html[s..].find('>').ok_or("unclosed '<'")?;
        let inner = &html[s + 1..e];
        i = e + 1;
        if inner.starts_with('!') || inner.starts_with('?') {
            continue;
        }
        if let Some(name) = inner.strip_prefix('/') {
            let name = name.trim().to_ascii_lowercase();
            match stack.pop() {
                Some(top) if top == name => {}
                other => return Err(format!("</{name}> closes {other:?} at byte {s}")),
            }
            continue;
        }
        let name: String = inner.chars().take_while(|c| c.is_ascii_alphanumeric()).collect::<String>().to_ascii_lowercase();
        if name.is_empty() {
            return Err(format!("stray '<' at byte {s}"));
        }
        if inner.ends_with('/') || VOID.contains(&name.as_str()) {
            continue;
        }
        if name == "style" {
            let close = html[i..].find("</style>").ok_or("unclosed <style>")?;
            i += close + "</style>".len();
            continue;
        }
        stack.push(name);
        let _ = b;
    }
    if stack.is_empty() { Ok(()) } else { Err(format!("unclosed: {stack:?}")) }
}

#[test]
fn report_files_are_self_contained_and_complete() {
    let out = write("report");
    let html = &out.html;
    // Files.
    assert_eq!(out.files[0], out.dir.join("report.html"));
    assert_eq!(out.files[1], out.dir.join("report.md"));
    for f in &out.files {
        assert!(f.is_file(), "{} missing", f.display());
    }
    let svgs: Vec<&PathBuf> = out.files.iter().filter(|f| f.extension().is_some_and(|e| e == "svg")).collect();
    assert_eq!(svgs.len(), EXPECTED_PLOTS, "standalone SVGs");

    // Self-contained: no reference outside the page.
    for attr in ["src=", "href="] {
        for v in attr_values(html, attr) {
            assert!(v.starts_with('#') || v.starts_with("data:"), "{attr}{v:?} leaves the page");
        }
    }
    for bad in ["<script", "<link", "<img", "<iframe", "@import", "http://", "https://", "url(http", "<object", "<embed"] {
        assert!(!html.contains(bad), "HTML contains {bad}");
    }
    assert!(html.contains("Content-Security-Policy"), "CSP missing");

    // One inline SVG per plot, each titled, each small.
    assert_eq!(html.matches("<svg").count(), EXPECTED_PLOTS, "inline SVGs");
    assert_eq!(html.matches("role=\"img\" aria-labelledby=").count(), EXPECTED_PLOTS);
    let mut rest = html.as_str();
    let mut largest = 0;
    while let Some(s) = rest.find("<svg") {
        let e = rest[s..].find("</svg>").unwrap() + s + 6;
        let svg = &rest[s..e];
        assert!(svg.contains("<title id="), "SVG without a title");
        largest = largest.max(svg.len());
        rest = &rest[e..];
    }
    assert!(largest < 60_000, "largest SVG {largest} bytes: the trajectories are not decimated");

    // Valid structure, unique ids.
    check_balanced(html).unwrap();
    let mut ids: Vec<&str> = attr_values(html, " id=");
    let n_ids = ids.len();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), n_ids, "duplicate ids");
    for href in attr_values(html, "href=") {
        assert!(ids.contains(&&href[1..]), "link {href} has no target");
    }
    assert!(html.contains("<th scope=\"col\""), "table headers");

    // The summary comes first and says what matters.
    let summary = &html[html.find("id=\"summary\"").unwrap()..html.find("id=\"findings\"").unwrap()];
    for needle in [
        "KHU service factor",
        "22.8\u{a0}%",
        "longest on stretch 2 d 5 h",
        "Worst CVs",
        "CV4 (rank 2)",
        "116.6\u{a0}%",
        "MVs stuck at limits",
        "MV1",
        "MV2",
        "Bad models",
        "model index 1",
        "Root causes",
        "<strong>CV4</strong> started 5 of 5 violation incidents",
        "CV3",
        "<strong>LIC19</strong> controls worse than its twin LIC17",
        "CV2 ← MV2",
        "gain sign changed",
    ] {
        assert!(summary.contains(needle), "summary lacks {needle:?}");
    }
    assert!(html.find("id=\"summary\"").unwrap() < html.find("id=\"service\"").unwrap());
    // Every section is there.
    for id in [
        "summary",
        "findings",
        "service",
        "mv-limits",
        "cv-limits",
        "model",
        "variance",
        "cause",
        "regulatory",
        "oscillation",
        "reident",
        "notes",
    ] {
        assert!(html.contains(&format!("<section id=\"{id}\"")), "section {id}");
    }
    // Null as "–"; text escaped; C/D channels listed without a plot.
    assert!(html.contains("<td class=\"num\">–</td>"), "nulls shown as –");
    assert!(html.contains("(&lt;tag&gt; TI201.PV bad while off) &amp; so"), "skipped reason escaped");
    assert!(!html.contains("<tag>"));
    assert!(html.contains("not drawn."), "C/D channels listed");
    assert!(html.contains("sign change") && html.contains("gain mismatch"));
    assert!(html.contains("step test"), "step-test values in the model trend");
    // The plant-wide oscillations: a strip per fundamental (not its
    // harmonic), the table row with its root cause, the summary's card.
    let osc = &html[html.find("<section id=\"oscillation\"").unwrap()..];
    let osc = &osc[..osc.find("</section>").unwrap()];
    assert!(osc.contains("Where each oscillation is found"), "oscillation strips");
    assert!(osc.contains("22 min · LIC19"), "the strip names period and root cause");
    assert!(!osc.contains("11 min · LIC19"), "a harmonic has no strip of its own");
    assert!(osc.contains("15 of 20"), "windows found in");
    assert!(osc.contains("2×"), "harmonics listed");
    assert!(html.contains("root cause LIC19"), "summary card");
    eprintln!("report.html: {} bytes, largest SVG {largest} bytes", html.len());
    assert!(html.len() < 600_000, "report.html is {} bytes", html.len());

    // Markdown: the same sections and tables; its images exist.
    let md = std::fs::read_to_string(out.dir.join("report.md")).unwrap();
    for needle in [
        "# MPC health audit — KHU hydrotreater",
        "## Summary",
        "## CV limits and violations",
        "| CV | Tag | Rank |",
        "**[Worst CVs](#cv-limits-and-violations)**",
        "**ALARM**",
    ] {
        assert!(md.contains(needle), "Markdown lacks {needle:?}");
    }
    let images: Vec<&str> = md.match_indices("](report-plots/").map(|(i, _)| &md[i + 2..i + 2 + md[i + 2..].find(')').unwrap()]).collect();
    assert_eq!(images.len(), EXPECTED_PLOTS);
    for im in images {
        assert!(out.dir.join(im).is_file(), "{im} missing");
    }
    assert!(md.contains("| – |"), "nulls in Markdown tables");
    let svg0 = std::fs::read_to_string(svgs[0]).unwrap();
    assert!(svg0.starts_with("<?xml") && svg0.contains("xmlns=\"http://www.w3.org/2000/svg\""));
}

#[test]
fn report_is_deterministic() {
    let a = write("a");
    let b = write("b");
    assert_eq!(a.files.len(), b.files.len());
    for (fa, fb) in a.files.iter().zip(&b.files) {
        assert_eq!(fa.file_name(), fb.file_name());
        assert!(std::fs::read(fa).unwrap() == std::fs::read(fb).unwrap(), "{} differs between runs", fa.display());
    }
    // A second report into the same folder replaces the plots.
    let plant = Plant::parse(PLANT).unwrap();
    let mut small = report();
    small.apps[0].reident.clear();
    let files = write_report(&a.dir, &frame(), &plant, &small, &meta()).unwrap();
    let on_disk = std::fs::read_dir(a.dir.join("report-plots")).unwrap().count();
    assert_eq!(on_disk, files.len() - 2, "stale plots left behind");
    assert_eq!(on_disk, EXPECTED_PLOTS - 4);
}

#[test]
fn report_of_an_empty_audit_and_of_two_apps() {
    let tmp = tempfile::tempdir().unwrap();
    let plant = Plant::parse(PLANT).unwrap();
    // Nothing audited, a short frame.
    let f = frame().slice(0..10);
    let files = write_report(&tmp.path().join("empty"), &f, &plant, &AuditReport::default(), &meta()).unwrap();
    assert_eq!(files.len(), 3, "HTML, Markdown and the (empty) status strip: {files:?}");
    let html = std::fs::read_to_string(&files[0]).unwrap();
    check_balanced(&html).unwrap();
    assert!(html.contains("No alarm and no warning."));
    assert!(html.contains("The audit found nothing to report."));
    assert_eq!(write_findings(&tmp.path().join("empty.parquet"), &f, &AuditReport::default()).unwrap(), 0);

    // Two applications: headings per application, ids still unique.
    let mut two = report();
    let mut second = two.apps[0].clone();
    second.app = "NHU".into();
    second.longest_on = None;
    two.apps.push(second);
    let dir = tmp.path().join("two");
    write_report(&dir, &frame(), &plant, &two, &meta()).unwrap();
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    check_balanced(&html).unwrap();
    assert!(html.contains("<h3>Application NHU</h3>"));
    assert!(html.contains("NHU service factor"));
    let mut ids = attr_values(&html, " id=");
    let n = ids.len();
    ids.sort_unstable();
    ids.dedup();
    assert_eq!(ids.len(), n, "duplicate ids");
}

#[test]
fn findings_parquet_has_one_row_per_metric() {
    use polars::prelude::*;
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("findings.parquet");
    let rep = report();
    let rows = write_findings(&path, &frame(), &rep).unwrap();
    let df = ParquetReader::new(std::fs::File::open(&path).unwrap()).finish().unwrap();
    assert_eq!(df.height(), rows);
    let names: Vec<String> = df.get_column_names().iter().map(|s| s.to_string()).collect();
    assert_eq!(names, ["app", "window", "window_start", "window_end", "kind", "name", "tag", "metric", "k", "value", "text"]);
    let dt = df.column("window_start").unwrap().dtype().clone();
    assert!(matches!(dt, DataType::Datetime(TimeUnit::Nanoseconds, Some(ref tz)) if tz.to_string() == "UTC"), "{dt:?}");
    assert_eq!(df.column("k").unwrap().dtype(), &DataType::UInt32);
    assert_eq!(df.column("value").unwrap().dtype(), &DataType::Float64);

    let s = |c: &str| -> Vec<Option<String>> {
        df.column(c).unwrap().as_materialized_series().str().unwrap().iter().map(|v| v.map(str::to_string)).collect()
    };
    let (app, window, kind, name, tag, metric, text) = (s("app"), s("window"), s("kind"), s("name"), s("tag"), s("metric"), s("text"));
    let value: Vec<Option<f64>> = df.column("value").unwrap().as_materialized_series().f64().unwrap().iter().collect();
    let k: Vec<Option<u32>> = df.column("k").unwrap().as_materialized_series().u32().unwrap().iter().collect();
    let start: Vec<Option<i64>> =
        df.column("window_start").unwrap().as_materialized_series().datetime().unwrap().physical().iter().collect();
    let find = |w: &str, kd: &str, n: &str, m: &str| -> Vec<usize> {
        (0..rows)
            .filter(|&i| {
                window[i].as_deref() == Some(w)
                    && kind[i].as_deref() == Some(kd)
                    && name[i].as_deref() == Some(n)
                    && metric[i].as_deref() == Some(m)
            })
            .collect()
    };
    let one = |w: &str, kd: &str, n: &str, m: &str| -> usize {
        let r = find(w, kd, n, m);
        assert_eq!(r.len(), 1, "{w} {kd} {n} {m}: {r:?}");
        r[0]
    };
    // Application.
    let i = one("all", "app", "KHU", "service_factor_pct");
    assert_eq!(value[i], Some(22.82));
    assert_eq!(app[i].as_deref(), Some("KHU"));
    assert_eq!(tag[i].as_deref(), Some("KHU.on"));
    assert_eq!(start[i], Some(T0));
    let i = one("2024-W21", "app", "KHU", "service_factor_pct");
    assert_eq!(value[i], Some(10.71));
    assert_eq!(start[i], Some(T0 + 7 * 86_400 * 1_000_000_000));
    // MVs and CVs, whole log and per window.
    assert_eq!(value[one("all", "mv", "MV1", "high_limit_activation_pct")], Some(99.76));
    assert_eq!(value[one("all", "mv", "MV1", "stuck_at_limit")], Some(1.0));
    assert_eq!(value[one("all", "mv", "MV3", "high_limit_activation_pct")], None, "null stays null");
    assert_eq!(text[one("all", "mv", "MV2", "cost_action")].as_deref(), Some("minimize"));
    assert_eq!(value[one("2024-W22", "cv", "CV4", "peak_violation_pct")], Some(116.64));
    assert_eq!(value[one("all", "cv", "CV1", "variance_reduction_pct")], None);
    assert_eq!(text[one("all", "cv", "CV4", "model_verdict")].as_deref(), Some("bad_model"));
    // k-step fits: one row per k.
    let ks = find("all", "cv", "CV4", "prediction_fit_pct");
    assert_eq!(ks.len(), 30);
    assert_eq!(ks.iter().map(|&i| k[i].unwrap()).collect::<Vec<_>>(), (1..=30).collect::<Vec<u32>>());
    assert_eq!(value[ks[0]], Some(92.0));
    assert!(k.iter().zip(&metric).all(|(k, m)| k.is_some() == (m.as_deref() == Some("prediction_fit_pct"))));
    // Step test.
    assert_eq!(value[one("step_test", "cv", "CV2", "simulation_fit_pct")], Some(82.0));
    // Channels: grades as text.
    let i = one("all", "channel", "CV2/MV1", "grade");
    assert_eq!((text[i].as_deref(), value[i]), (Some("A"), None));
    assert_eq!(tag[i].as_deref(), Some("FIC101.SP"));
    assert_eq!(value[one("all", "channel", "CV2/MV2", "sign_change")], Some(1.0));
    assert_eq!(value[one("all", "channel", "CV4/MV1", "gain")], Some(3.1));
    // Loops, with no application.
    let i = one("all", "loop", "LIC19", "error_std_pct");
    assert_eq!((app[i].as_deref(), value[i]), (None, Some(4.1)));
    assert_eq!(value[one("all", "loop", "LIC19", "oscillation_period_s")], None);
    let i = one("all", "loop", "LIC19", "alike_error_std_ratio");
    assert_eq!((value[i], text[i].as_deref()), (Some(3.42), Some("LIC17")));
    // Per-window rows for every MV and CV metric: 3 windows + the whole log.
    assert_eq!(find("2024-W20", "cv", "CV3", "out_of_limits_pct").len(), 1);
    assert_eq!((0..rows).filter(|&i| metric[i].as_deref() == Some("free_pct")).count(), 3 * 4);
}

// ------------------------------------------------------------------ chromium

#[test]
fn chromium_renders_report() {
    let Some(bin) = common::browser::chromium_or_skip("chromium_renders_report") else { return };
    let out = write("chromium");
    let page = out.dir.join("report.html").canonicalize().unwrap();
    let work = tempfile::tempdir().unwrap();

    // Negative control: the console check sees a page that reaches out.
    let bad = work.path().join("bad.html");
    std::fs::write(
        &bad,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\">\
         <meta http-equiv=\"Content-Security-Policy\" content=\"default-src 'none'; style-src 'unsafe-inline'; img-src data:\">\
         <title>bad</title></head><body><img src=\"http://example.invalid/x.png\" alt=\"x\"></body></html>",
    )
    .unwrap();
    let err =
        common::browser::run_chromium(&bin, &work.path().join("profile-bad"), &bad, &["--dump-dom".into()], &work.path().join("bad.out"));
    assert!(!common::browser::console_errors(&err).is_empty(), "the console check misses a blocked load:\n{err}");

    // The DOM as chromium parsed it: every plot and the summary survive.
    let dom_path = work.path().join("dom.html");
    let err = common::browser::run_chromium(&bin, &work.path().join("profile-dom"), &page, &["--dump-dom".into()], &dom_path);
    let dom = std::fs::read_to_string(&dom_path).unwrap();
    assert_eq!(dom.matches("<svg").count(), EXPECTED_PLOTS, "SVGs in the parsed DOM");
    assert!(dom.contains("Worst CVs") && dom.contains("KHU service factor"));
    assert!(dom.contains("<section id=\"reident\""));
    let errs = common::browser::console_errors(&err);
    assert!(errs.is_empty(), "console messages while loading:\n{}", errs.join("\n"));

    // A screenshot of the first screens.
    let shot = out.dir.join("screenshot.png");
    let err = common::browser::run_chromium(
        &bin,
        &work.path().join("profile-shot"),
        &page,
        &[format!("--screenshot={}", shot.display()), "--window-size=1280,2000".into()],
        &work.path().join("shot.out"),
    );
    let errs = common::browser::console_errors(&err);
    assert!(errs.is_empty(), "console messages while rendering:\n{}", errs.join("\n"));
    let png = std::fs::read(&shot).unwrap();
    assert_eq!(&png[..8], b"\x89PNG\r\n\x1a\n");
    let w = u32::from_be_bytes(png[16..20].try_into().unwrap());
    let h = u32::from_be_bytes(png[20..24].try_into().unwrap());
    assert_eq!((w, h), (1280, 2000), "screenshot size");
    assert!(png.len() > 50_000, "screenshot of {} bytes looks blank", png.len());
    eprintln!("chromium rendered {} ({} bytes of PNG)", shot.display(), png.len());
}
