//! Hammerstein fit: the two-parameter stiction model of Choudhury, Thornhill
//! & Shah (2005) ([`crate::sim::stiction::Stiction`]) in series with a
//! low-order linear model with delay (`linear`), fitted to op → pv
//! by separable least squares over a coarse-to-fine (S, J) grid (Jelali
//! 2008), against the best purely linear model of the same family.
//!
//! For each candidate (S, J) the valve position v = stiction(op; S, J) is
//! simulated at the record's own rate (block-averaged like op and pv when
//! the record is fitted on block means), and the criterion is the one-step
//! prediction of pv's increments from pv's own past and v's (`arx`;
//! its module docs say why not the output error of op → pv in closed loop),
//! each model at its best delay:
//!
//!   LR = N ln(RSS_linear / RSS_stiction),  N the rows fitted.
//!
//! On a slow, self-regulating loop without a regular oscillation (where pv's
//! level is a column too), each valve model is taken at its own best delay
//! d and op at its best delay from d − `OP_LEAD` on, and the cell of the
//! largest LR wins: op's lags shorter than the process's dead time are a
//! sensor path (the controller computed op from pv, between the logged
//! samples too), which a valve position does not have (docs/stiction.md).
//!
//! The grid steps S geometrically by `S_RATIO`, J/S over `J_RATIOS` and
//! where the valve stuck before the record began (the first break-away,
//! `FIRST`), then a fine stage around the best cell with every delay.
//! S = 0 lies on the boundary and the grid maximum inflates LR, so its
//! thresholds are not χ² quantiles but calibrated on the simulated benchmark
//! (`docs/stiction.md`). The marginal 95 % interval of S (and of J) is the
//! profile-likelihood set { S : N ln(min_J RSS(S, J) / RSS_min) ≤ χ²₁(0.95) }
//! read off the grid (research notes §3.7). The output-error fits of
//! `linear` still give τ, delay and gain of both models and the
//! drawn series.
//!
//! # References
//! M. A. A. S. Choudhury, N. F. Thornhill, S. L. Shah, "Modelling valve
//! stiction", Control Eng. Practice 13 (2005) 641–658. M. Jelali,
//! "Estimation of valve stiction in control loops using separable
//! least-squares and global search algorithms", J. Process Control 18
//! (2008) 632–642. M. A. A. S. Choudhury, M. Jain, S. L. Shah, "Stiction –
//! definition, modelling, detection and quantification", J. Process Control
//! 18 (2008) 232–243.

use statrs::distribution::{ChiSquared, ContinuousCDF};

use super::arx::{self, Fits};
use super::linear::{self, Design, Dynamics, Eval, Family};
use super::thresholds;
use crate::sim::stiction::Stiction;

/// J/S values of the coarse grid.
const J_RATIOS: [f64; 4] = [0.0, 1.0 / 3.0, 2.0 / 3.0, 1.0];
/// Ratio between neighbouring S values of the coarse (geometric) grid. A
/// limit cycle's slips happen only where op's swing just exceeds S, so the
/// fit is sharp in S: a grid of 1.8× steps missed most sticky valves.
const S_RATIO: f64 = 1.08;
/// First break-aways (× S) every cell tries. A record starts mid-operation
/// and until the model's first slip its valve is this guess: the coarse
/// grid once tried ½ only, and found no valve where the true one (known to
/// the simulator) predicted pv far better than op.
const FIRST: [f64; 3] = [0.25, 0.5, 1.0];
/// Longest delay of the criterion, samples (after decimation).
const MAX_DELAY: usize = 10;
/// Where op's short lags are its sensor path (a slow self-regulating loop
/// without a regular oscillation), op may lead a valve model's own delay
/// by at most this many samples. Calibrated on the benchmark's calibration
/// half: at LR 22, 2 to 5 give 0.820, 0.827, 0.827 and 0.820; 1 let
/// plant-oscillation's free PC1 read possible (docs/stiction.md).
pub(super) const OP_LEAD: usize = 4;

/// What the fit found.
#[derive(Debug, Clone)]
pub(crate) struct Fit {
    /// The linear comparator.
    pub linear: (Dynamics, Eval),
    /// The best stiction model: S, J (% of travel), its linear part and RSS.
    pub s: f64,
    pub j: f64,
    pub dynamics: Dynamics,
    /// 95 % profile intervals of S and J (grid bounds).
    pub s_interval: [f64; 2],
    pub j_interval: [f64; 2],
    /// The smallest S of the grid (an Ŝ there is no evidence).
    pub s_floor: f64,
    /// Rows of the one-step fit (N of the LR) and the likelihood ratio.
    pub n_eff: f64,
    pub lr: f64,
    /// RSS_linear / RSS_stiction.
    pub ratio: f64,
    /// Share of pv's variance beyond the slow basis that the linear model
    /// explains, 1 − RSS_linear / RSS_slow.
    pub r2_linear: f64,
    /// Same for the stiction model.
    pub r2_stiction: f64,
    /// Delays of the one-step models (criterion rows, after decimation):
    /// linear, stiction.
    pub one_step_delay: [usize; 2],
    /// Decimation applied before fitting (1: none).
    pub decimation: usize,
    /// The fitted first break-away, × S.
    pub first: f64,
    /// Both one-step models had pv's smoothed state (a slow loop), and the
    /// set point's moves (a set point logged that moved in the stretches).
    pub state: bool,
    pub setpoint: bool,
}

/// The fitted series at the record's sampling (for drawing): valve position
/// and model output per sample of the stretches fitted (NaN elsewhere),
/// from sample `start` of the record on (only the span the fit used is
/// kept: a quarter at 1 min is 131 040 samples per loop, the fit a few
/// thousand).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FittedSeries {
    /// Record index of the first value of each series.
    pub start: usize,
    /// Valve position v of the fitted stiction model, % of travel (as op).
    pub valve: Vec<f64>,
    /// The stiction model's pv.
    pub pv_stiction: Vec<f64>,
    /// The linear model's pv.
    pub pv_linear: Vec<f64>,
}

/// Simulate the valve over each stretch into `v`, each starting stuck at its
/// first op value with a first break-away of `first` × S (the record starts
/// mid-operation: where the valve stuck is not known, and the model's
/// behaviour depends on it until the first slip).
fn valve(u: &[f64], stretches: &[std::ops::Range<usize>], s: f64, j: f64, first: f64, v: &mut [f64]) {
    for r in stretches {
        Stiction::mid_record(s, j, u[r.start], first * s).run(&u[r.clone()], &mut v[r.clone()]);
    }
}

/// [`valve`] for every first break-away of [`FIRST`] at once, into `v[i]`.
/// The starts matter only until the valves' states meet (after a slip or
/// two); from there on a variant is a copy of the first. Returns, per
/// variant, whether its position differs from the first's anywhere.
fn valves(u: &[f64], stretches: &[std::ops::Range<usize>], s: f64, j: f64, v: &mut [Vec<f64>; 3]) -> [bool; 3] {
    let mut differs = [false; 3];
    let [v0, v1, v2] = v;
    for r in stretches {
        let mut m = FIRST.map(|f| Stiction::mid_record(s, j, u[r.start], f * s));
        let mut apart = [false, true, true];
        let mut k = r.start;
        // Until the starts' states meet, each runs on its own.
        while k < r.end && (apart[1] || apart[2]) {
            [v0[k], v1[k], v2[k]] = step_apart(&mut m, &mut apart, &mut differs, u[k]);
            k += 1;
        }
        // Then they are one valve.
        m[0].run(&u[k..r.end], &mut v0[k..r.end]);
        v1[k..r.end].copy_from_slice(&v0[k..r.end]);
        v2[k..r.end].copy_from_slice(&v0[k..r.end]);
    }
    differs
}

/// One sample of the three starts' valves while some are apart: a start
/// still apart steps on its own, one that met the first gives the first's
/// position. Updates which are apart and which ever differed from the first.
fn step_apart(m: &mut [Stiction; 3], apart: &mut [bool; 3], differs: &mut [bool; 3], x: f64) -> [f64; 3] {
    let a = m[0].step(x);
    let mut out = [a; 3];
    for i in 1..3 {
        if apart[i] {
            out[i] = m[i].step(x);
            differs[i] |= out[i].to_bits() != a.to_bits();
            apart[i] = m[i] != m[0];
        }
    }
    out
}

/// [`valves`] then [`decimate`] by `q`, in one pass that never stores the
/// positions at the record's rate: the same block means, summed in the
/// same order. A stretch's samples past its last whole block fall in no
/// block and are not simulated (each stretch starts its own valve).
fn valves_decimated(u: &[f64], stretches: &[std::ops::Range<usize>], q: usize, s: f64, j: f64, v: &mut [Vec<f64>; 3]) -> [bool; 3] {
    let mut differs = [false; 3];
    for out in v.iter_mut() {
        out.clear();
    }
    let qf = q as f64;
    for r in stretches {
        let end = r.start + r.len() / q * q;
        let mut m = FIRST.map(|f| Stiction::mid_record(s, j, u[r.start], f * s));
        let mut apart = [false, true, true];
        let mut acc = [0.0f64; 3];
        let mut fill = 0;
        let mut k = r.start;
        // Until the starts' states meet each runs on its own; then the
        // block they met in is finished with the one valve.
        while k < end && (apart[1] || apart[2] || fill != 0) {
            for (a, x) in acc.iter_mut().zip(step_apart(&mut m, &mut apart, &mut differs, u[k])) {
                *a += x;
            }
            k += 1;
            fill += 1;
            if fill == q {
                for (out, a) in v.iter_mut().zip(&mut acc) {
                    out.push(*a / qf);
                    *a = 0.0;
                }
                fill = 0;
            }
        }
        // Then whole blocks of one valve, copied to the other two.
        let [v0, v1, v2] = v;
        let from = v0.len();
        // (In pieces of whole blocks, so the positions need no record-long buffer.)
        let piece = q * 256;
        let mut buf = vec![0.0; piece.min(end - k)];
        for c in u[k..end].chunks(piece) {
            let buf = &mut buf[..c.len()];
            m[0].run(c, buf);
            v0.extend(buf.chunks_exact(q).map(|b| {
                let mut a = 0.0;
                for x in b {
                    a += x;
                }
                a / qf
            }));
        }
        v1.extend_from_slice(&v0[from..]);
        v2.extend_from_slice(&v0[from..]);
    }
    differs
}

/// Block means of `x` over `q` samples, per stretch; the stretches' new
/// ranges.
fn decimate(x: &[f64], stretches: &[std::ops::Range<usize>], q: usize) -> (Vec<f64>, Vec<std::ops::Range<usize>>) {
    let mut out = Vec::new();
    let mut ranges = Vec::new();
    for r in stretches {
        let start = out.len();
        for c in x[r.clone()].chunks_exact(q) {
            out.push(c.iter().sum::<f64>() / q as f64);
        }
        ranges.push(start..out.len());
    }
    (out, ranges)
}

/// The stretches, cut to at most `cap` samples in all: the contiguous
/// window (over the concatenated stretches) with the largest op travel.
fn busiest(u: &[f64], stretches: &[std::ops::Range<usize>], cap: usize) -> Vec<std::ops::Range<usize>> {
    let total: usize = stretches.iter().map(|r| r.len()).sum();
    if total <= cap {
        return stretches.to_vec();
    }
    let idx: Vec<usize> = stretches.iter().flat_map(|r| r.clone()).collect();
    let step = (cap / 8).max(1);
    let mut best = (f64::NEG_INFINITY, 0usize);
    let mut a = 0;
    while a + cap <= idx.len() {
        let w = &idx[a..a + cap];
        let (lo, hi) = w.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &k| (l.min(u[k]), h.max(u[k])));
        if hi - lo > best.0 {
            best = (hi - lo, a);
        }
        a += step;
    }
    let (lo, hi) = (idx[best.1], idx[best.1 + cap - 1] + 1);
    stretches
        .iter()
        .filter_map(|r| {
            let (s, e) = (r.start.max(lo), r.end.min(hi));
            (e > s).then_some(s..e)
        })
        .collect()
}

/// The delays a stage fits: for a valve position that changes rarely (the
/// criterion's sparse path) and for one that moves most of the time.
struct Delays<'a> {
    sparse: &'a [usize],
    dense: &'a [usize],
}

/// One fit of the grid: S, J, the first break-away (× S) and its fits
/// (`[i]` at delay i + 1, `None` where not fitted).
struct Cell {
    s: f64,
    j: f64,
    first: f64,
    fits: Fits,
}

/// A valve model against op: the valve's delay and RSS, op's, and the rows
/// of op's fit (N of the LR).
#[derive(Clone, Copy)]
struct Comparison {
    d_st: usize,
    rss_st: f64,
    d_lin: usize,
    rss_lin: f64,
    rows: usize,
}

impl Comparison {
    fn lr(&self) -> f64 {
        self.rows as f64 * (self.rss_lin / self.rss_st).ln()
    }
}

/// The best delay from `floor` on (first on ties): (delay, RSS, rows).
fn from_floor(fits: &[Option<(f64, usize)>], floor: usize) -> Option<(usize, f64, usize)> {
    let mut best: Option<(usize, f64, usize)> = None;
    for (i, f) in fits.iter().enumerate().skip(floor.saturating_sub(1)) {
        if let Some((r, n)) = *f
            && best.is_none_or(|b| r < b.1)
        {
            best = Some((i + 1, r, n));
        }
    }
    best
}

/// Inputs of [`fit`].
pub(crate) struct Problem<'a> {
    /// op in % of travel (full record; NaN outside the stretches).
    pub u: &'a [f64],
    /// pv (same length).
    pub y: &'a [f64],
    /// The set point (same length), when logged.
    pub sp: Option<&'a [f64]>,
    pub stretches: &'a [std::ops::Range<usize>],
    pub family: Family,
    /// Largest S of the grid, % of travel.
    pub s_max: f64,
    /// Smallest S of the grid.
    pub s_min: f64,
    /// Largest record length fitted without decimation.
    pub max_samples: usize,
    /// The oscillation period, samples, if one was found: block means must
    /// keep 16 samples per cycle.
    pub period: Option<f64>,
}

/// Fit both models. `None` when the stretches are too short to fit.
pub(crate) fn fit(p: &Problem) -> Option<(Fit, FittedSeries)> {
    let total: usize = p.stretches.iter().map(|r| r.len()).sum();
    let q_cap = p.period.map_or(usize::MAX, |per| ((per / 16.0).floor() as usize).max(1));
    let q = total.div_ceil(p.max_samples).clamp(1, q_cap);
    // Still too long after the block means (a fast cycle): the window of
    // the record where op travels most.
    let window = busiest(p.u, p.stretches, p.max_samples * q);
    let (u, y, sp, stretches) = if q > 1 {
        let (u, r) = decimate(p.u, &window, q);
        let (y, _) = decimate(p.y, &window, q);
        (u, y, p.sp.map(|s| decimate(s, &window, q).0), r)
    } else {
        (p.u.to_vec(), p.y.to_vec(), p.sp.map(<[f64]>::to_vec), window.clone())
    };
    let stretches: Vec<_> = stretches.into_iter().filter(|r| r.len() >= 16).collect();
    let n: usize = stretches.iter().map(|r| r.len()).sum();
    if n < 40 || !(p.s_max > p.s_min && p.s_min > 0.0) {
        return None;
    }
    let design = Design::new(&y, &stretches);
    let shortest = stretches.iter().map(|r| r.len()).min().unwrap_or(0) as f64;
    let max_tau = shortest / 4.0;
    let max_delay = (shortest / 8.0) as usize;
    // The output-error fits give the dynamics (τ, delay, gain) and the
    // drawn series; the criterion is the one-step prediction ([`arx`]).
    let lin = linear::best(&design, &u, p.family, max_tau, max_delay);
    let rss_slow = design.rss_slow();
    if !(rss_slow > 1e-12 * design.stretches.iter().map(|s| s.y_energy()).sum::<f64>()) {
        return None;
    }
    let d_max = max_delay.clamp(1, MAX_DELAY);
    // pv's state column only for a loop slower than the fast limit at the
    // fitted resolution (`arx` module docs): one that settles within a few
    // samples has no state beyond its last increments, and the column then
    // only gives a valve model room to fit op's snapshot noise.
    let slow = lin.0.tau + lin.0.delay as f64 > thresholds::FAST_SAMPLES;
    // pv's level too for a slow self-regulating loop without a regular
    // oscillation (`arx` module docs).
    let level = slow && p.family == Family::SelfRegulating && p.period.is_none();
    let criterion = arx::Criterion::new(&y, sp.as_deref(), &stretches, slow, level);
    let all: Vec<usize> = (1..=d_max).collect();
    let lin_at = criterion.at_delays(&u, &all);
    let (d_lin0, _, _) = from_floor(&lin_at, 1)?;
    let near: Vec<usize> = (d_lin0.saturating_sub(1).max(1)..=(d_lin0 + 1).min(d_max)).collect();
    // Where pv's level is used, op's short lags are its sensor path: each
    // valve model is compared at its own delay (`gain` below).
    let own_delay = level;
    let steps = ((p.s_max / p.s_min).ln() / S_RATIO.ln()).ceil().max(1.0) as usize + 1;
    let ratio = (p.s_max / p.s_min).powf(1.0 / (steps - 1) as f64);
    let s_grid: Vec<f64> = (0..steps).map(|i| p.s_min * ratio.powi(i as i32)).collect();
    // Every fit of the grid: (S, J, first break-away, fit per delay of `all`).
    let mut table: Vec<Cell> = Vec::new();
    // The valve runs at the record's own rate and its position is then
    // block-averaged like op and pv: the nonlinearity of block-mean op is
    // not the block mean of the nonlinearity (a slip inside a block would
    // be lost).
    let full_len = if q > 1 { p.u.len() } else { 0 };
    let simulate = |s: f64, j: f64, first: f64, v: &mut Vec<f64>, full: &mut Vec<f64>| {
        if q == 1 {
            valve(&u, &stretches, s, j, first, v);
        } else {
            valve(p.u, &window, s, j, first, full);
            *v = decimate(full, &window, q).0;
        }
    };
    // The three first break-aways of one (S, J), simulated together; a
    // variant whose position never differs from the first's shares its fit.
    // The fits at `delays`, placed at their index (delay − 1) of `all`.
    let at = |w: &[f64], delays: &Delays| -> Fits {
        let mut out = vec![None; all.len()];
        let (taken, fits) = criterion.at_delays_by_path(w, delays.sparse, delays.dense);
        for (&d, f) in taken.iter().zip(fits) {
            out[d - 1] = f;
        }
        out
    };
    let fit_firsts = |s: f64, j: f64, delays: &Delays, v: &mut [Vec<f64>; 3]| -> [Fits; 3] {
        let differs = if q == 1 { valves(&u, &stretches, s, j, v) } else { valves_decimated(p.u, &window, q, s, j, v) };
        let first = at(&v[0], delays);
        let other = |i: usize| if differs[i] { at(&v[i], delays) } else { first.clone() };
        let (second, third) = (other(1), other(2));
        [first, second, third]
    };
    // Each (S, J) is fitted on its own, so a stage's cells are fitted in
    // parallel; the table is then filled in cell order (S, J, first
    // break-away), as a serial pass would.
    let stage = |cells: &[(f64, f64)], delays: &Delays, table: &mut Vec<Cell>| {
        use rayon::prelude::*;
        let fits: Vec<[Fits; 3]> = cells
            .par_iter()
            .map_init(|| std::array::from_fn(|_| vec![f64::NAN; u.len()]), |v, &(s, j)| fit_firsts(s, j, delays, v))
            .collect();
        for (&(s, j), fits) in cells.iter().zip(fits) {
            for (&first, fit) in FIRST.iter().zip(fits) {
                table.push(Cell { s, j, first, fits: fit });
            }
        }
    };
    let coarse: Vec<(f64, f64)> = s_grid.iter().flat_map(|&s| J_RATIOS.iter().map(move |&jr| (s, jr * s))).collect();
    // Where valve models are taken at their own delay, the coarse stage
    // tries every delay for a valve that sticks most of the time (the
    // sparse path, cheap per delay); one that moves most of the time is
    // op, nearly, with op's best delay.
    let coarse_delays = Delays { sparse: if own_delay { &all } else { &near }, dense: &near };
    stage(&coarse, &coarse_delays, &mut table);
    // Each valve model at its own best delay against op from `OP_LEAD`
    // samples before it on. op at lags shorter than the process's dead time
    // is a sensor, not an actuator: the controller computed it from pv,
    // between the logged samples too, so it carries a reading of the
    // process's state that a valve position does not. Elsewhere op keeps
    // every delay.
    let gain = |c: &Cell| -> Option<Comparison> {
        let (d_st, rss_st, _) = from_floor(&c.fits, 1)?;
        let floor = if own_delay { d_st.saturating_sub(OP_LEAD).max(1) } else { 1 };
        let (d_lin, rss_lin, rows) = from_floor(&lin_at, floor)?;
        Some(Comparison { d_st, rss_st, d_lin, rss_lin, rows })
    };
    let best_cell = |table: &[Cell]| -> Option<(usize, Comparison)> {
        let mut best: Option<(usize, Comparison)> = None;
        for (i, c) in table.iter().enumerate() {
            if let Some(g) = gain(c)
                && best.is_none_or(|b| g.lr() > b.1.lr())
            {
                best = Some((i, g));
            }
        }
        best
    };
    // Fine stage around the best cell.
    let (i0, _) = best_cell(&table)?;
    let (s0, j0) = (table[i0].s, table[i0].j);
    let jr0 = if s0 > 0.0 { j0 / s0 } else { 0.0 };
    let mut fine = Vec::new();
    for sf in [0.85, 0.9, 0.95, 1.0, 1.05, 1.1, 1.18, 1.25] {
        for dj in [-0.2, -0.1, 0.0, 0.1, 0.2] {
            let s = s0 * sf;
            let jr = (jr0 + dj).clamp(0.0, 1.0);
            if s >= p.s_min * 0.8 && s <= p.s_max * 1.25 {
                fine.push((s, jr * s));
            }
        }
    }
    stage(&fine, &Delays { sparse: &all, dense: &all }, &mut table);
    let (ib, g) = best_cell(&table)?;
    let Comparison { d_st, rss_st, d_lin, rss_lin, rows } = g;
    let (mut s, mut j, first) = (table[ib].s, table[ib].j, table[ib].first);
    // The profile set by each cell's own comparison: its RSS scaled so that
    // N ln(RSS / RSS_best) is the best cell's LR less its own (where op
    // keeps every delay, its RSS as it is).
    let table: Vec<(f64, f64, f64)> =
        table.iter().filter_map(|c| gain(c).map(|gc| (c.s, c.j, rss_st * ((g.lr() - gc.lr()) / rows as f64).exp()))).collect();
    // No valve of the grid predicts better than op itself: the best model
    // is the linear one, S = 0 (the grid's cells all lie outside the
    // profile set, so the intervals are [0, the grid's floor]).
    let no_gain = rss_st >= rss_lin;
    if no_gain {
        (s, j) = (0.0, 0.0);
    }
    let mut v = vec![f64::NAN; u.len()];
    simulate(s, j, first, &mut v, &mut vec![f64::NAN; full_len]);
    let (dynamics, eval) = linear::best(&design, &v, p.family, max_tau, max_delay);
    let n_eff = rows as f64;
    let rss_st = rss_st.min(rss_lin);
    let lr = n_eff * (rss_lin / rss_st).ln();
    // Profile intervals from the table.
    let chi2 = ChiSquared::new(1.0).expect("one degree of freedom is valid").inverse_cdf(0.95);
    let limit = rss_st * (chi2 / n_eff).exp();
    let inside: Vec<&(f64, f64, f64)> = table.iter().filter(|t| t.2 <= limit).collect();
    let bound = |f: fn(&(f64, f64, f64)) -> f64| {
        let lo = inside.iter().map(|t| f(t)).fold(f64::INFINITY, f64::min);
        let hi = inside.iter().map(|t| f(t)).fold(f64::NEG_INFINITY, f64::max);
        [lo, hi]
    };
    let (s_interval, j_interval) =
        if no_gain || inside.is_empty() { ([0.0, s_grid[0]], [0.0, s_grid[0]]) } else { (bound(|t| t.0), bound(|t| t.1)) };
    let r2 = |rss: f64| if rss_slow > 0.0 { (1.0 - rss / rss_slow).clamp(0.0, 1.0) } else { 0.0 };
    let fit = Fit {
        linear: lin,
        s,
        j,
        dynamics,
        s_interval,
        j_interval,
        s_floor: s_grid[0],
        n_eff,
        lr,
        ratio: rss_lin / rss_st,
        r2_linear: r2(lin.1.rss),
        r2_stiction: r2(eval.rss),
        one_step_delay: [d_lin, d_st],
        decimation: q,
        first,
        state: slow,
        setpoint: criterion.has_setpoint_moves(),
    };
    // The drawn series at the record's own sampling.
    let series = full_series(p, &fit);
    Some((fit, series))
}

/// The fitted models evaluated at the record's sampling over its stretches
/// (the decimated fit's parameters, gains re-solved at full rate).
fn full_series(p: &Problem, f: &Fit) -> FittedSeries {
    let n = p.u.len();
    let stretches: Vec<_> = busiest(p.u, p.stretches, p.max_samples * f.decimation).into_iter().filter(|r| r.len() >= 16).collect();
    let mut out = FittedSeries { start: 0, valve: vec![f64::NAN; n], pv_stiction: vec![f64::NAN; n], pv_linear: vec![f64::NAN; n] };
    let (Some(first), Some(last)) = (stretches.first(), stretches.last()) else {
        return FittedSeries::default();
    };
    let span = first.start..last.end;
    let q = f.decimation as f64;
    let scale = |d: Dynamics| Dynamics { tau: d.tau * q, delay: d.delay * f.decimation, family: d.family };
    let design = Design::new(p.y, &stretches);
    valve(p.u, &stretches, f.s, f.j, f.first, &mut out.valve);
    linear::fitted(&design, &out.valve, scale(f.dynamics), &mut out.pv_stiction);
    linear::fitted(&design, p.u, scale(f.linear.0), &mut out.pv_linear);
    let cut = |v: &[f64]| v[span.clone()].to_vec();
    FittedSeries { start: span.start, valve: cut(&out.valve), pv_stiction: cut(&out.pv_stiction), pv_linear: cut(&out.pv_linear) }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The one-pass block means of the three starts' valves are those of
    /// the record-rate positions, bit for bit, on stretches with and without
    /// a remainder past their last block, and whether each start differs.
    #[test]
    fn decimated_valves_are_the_block_means_of_the_valves() {
        use rand::Rng;
        let mut rng = crate::sim::signal::rng(3);
        let mut x: f64 = 50.0;
        let u: Vec<f64> = (0..3000)
            .map(|_| {
                x = (x + rng.random_range(-0.6..0.6)).clamp(20.0, 80.0);
                x
            })
            .collect();
        let stretches = [0..1000, 1010..1999, 2000..2017, 2100..3000];
        let mut apart = 0;
        for q in [2, 3, 7] {
            for (s, j) in [(0.3, 0.0), (1.5, 0.5), (4.0, 4.0)] {
                let mut full: [Vec<f64>; 3] = std::array::from_fn(|_| vec![f64::NAN; u.len()]);
                let differs = valves(&u, &stretches, s, j, &mut full);
                let mut one: [Vec<f64>; 3] = Default::default();
                let one_differs = valves_decimated(&u, &stretches, q, s, j, &mut one);
                for i in 0..3 {
                    let want = decimate(&full[i], &stretches, q).0;
                    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                    assert_eq!(bits(&one[i]), bits(&want), "q {q}, S {s}, J {j}, start {i}");
                }
                assert_eq!(one_differs, differs, "q {q}, S {s}, J {j}");
                apart += differs.iter().filter(|d| **d).count();
            }
        }
        assert!(apart > 0, "no start ever differed: the test would not see the merge");
    }

    /// Open loop: a staircase op through a sticky valve into a first-order
    /// process. The fit recovers S and J and beats the linear model.
    #[test]
    fn recovers_s_and_j_in_open_loop() {
        let n = 2000;
        let mut rng = crate::sim::signal::rng(11);
        // A slow random ramp, reversing at random: the valve sticks at reversals.
        let mut u = Vec::with_capacity(n);
        let mut x: f64 = 50.0;
        let mut dir: f64 = 1.0;
        use rand::Rng;
        for _ in 0..n {
            if rng.random_bool(0.02) {
                dir = -dir;
            }
            x = (x + dir * 0.15).clamp(30.0, 70.0);
            u.push(x);
        }
        let (s_true, j_true) = (3.0, 1.5);
        let mut valve_m = Stiction::new(s_true, j_true, u[0]);
        let mut valve_prev = u[0];
        let noise = crate::testing::noise(n, 12);
        let a = (-1.0f64 / 3.0).exp();
        let mut y = vec![0.0; n];
        let mut st = 0.5 * u[0];
        for k in 0..n {
            let vk = valve_m.step(u[k]);
            st = a * st + (1.0 - a) * 0.5 * if k >= 1 { valve_prev } else { vk };
            valve_prev = vk;
            y[k] = st + 0.02 * noise[k];
        }
        let r = vec![0..n];
        let p = Problem {
            u: &u,
            y: &y,
            sp: None,
            stretches: &r,
            family: Family::SelfRegulating,
            s_max: 10.0,
            s_min: 0.1,
            max_samples: 4000,
            period: None,
        };
        let (f, series) = fit(&p).unwrap();
        assert!((f.s - s_true).abs() < 0.4, "S {} J {}", f.s, f.j);
        assert!((f.j - j_true).abs() < 0.5, "S {} J {}", f.s, f.j);
        // One-step prediction of Δpv: the valve explains the jumps, the
        // noise of the increments stays in both models.
        assert!(f.lr > 100.0 && f.ratio > 1.5, "{f:?}");
        assert!(f.s_interval[0] <= f.s && f.s <= f.s_interval[1]);
        assert!(f.s_interval[0] > 1.0, "{:?}", f.s_interval);
        assert_eq!((series.start, series.valve.len()), (0, n));
        assert!(series.pv_stiction.iter().all(|v| v.is_finite()));
    }

    /// The same process without stiction: the linear model is as good.
    #[test]
    fn linear_process_gives_no_evidence() {
        let n = 2000;
        let mut rng = crate::sim::signal::rng(13);
        let u: Vec<f64> = crate::sim::signal::held_binary(&mut rng, n, 25, 3.0).into_iter().map(|v| 50.0 + v).collect();
        let noise = crate::testing::noise(n, 14);
        let a = (-1.0f64 / 6.0).exp();
        let mut y = vec![0.0; n];
        let mut st = 0.5 * u[0];
        for k in 0..n {
            st = a * st + (1.0 - a) * 0.5 * if k >= 2 { u[k - 2] } else { u[0] };
            y[k] = st + 0.02 * noise[k];
        }
        let r = vec![0..n];
        let p = Problem {
            u: &u,
            y: &y,
            sp: None,
            stretches: &r,
            family: Family::SelfRegulating,
            s_max: 5.0,
            s_min: 0.1,
            max_samples: 4000,
            period: None,
        };
        let (f, _) = fit(&p).unwrap();
        assert!(f.lr < 10.0, "{f:?}");
        assert!(f.r2_linear > 0.9, "{f:?}");
    }
}
