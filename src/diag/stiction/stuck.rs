//! Stuck segments for fast loops (flow, fast pressure): the valve is stuck
//! where op travels while pv stays still, and it slipped where pv then jumps
//! in the direction op travelled (Kano, Maruta, Kugemoto & Shimizu 2004,
//! method A; Yamashita 2006 reads the same op-moves-pv-holds pattern). No
//! oscillation is needed: one stick-slip episode in a record counts.
//!
//! Per stretch, with σ_y and σ_u the noise levels of pv and op (1.4826 ×
//! the median absolute first difference / √2; pv's at least half its
//! resolution):
//!
//! 1. a *jump* at k: the mean of pv over the `w` samples from k minus the
//!    mean over the `w` before exceeds `JUMP_SIGMAS` σ_y (w from the
//!    fitted time constant, 2 to 10 samples; the local maximum of the step);
//! 2. the *stuck span* before it: the longest run ending at k whose
//!    `w`-sample moving mean of pv stays within `BAND_SIGMAS` σ_y of its
//!    value at k, at least `MIN_STUCK` samples;
//! 3. op's net travel over the span (moving means) beyond
//!    `TRAVEL_SIGMAS` σ_u (and 0.05 % of travel): the valve was asked to
//!    move;
//! 4. the event is *consistent* when the jump has the sign of the process
//!    gain (the caller reads it off the controller's law) times op's
//!    travel (the valve slipped the way it was pushed),
//!    *inconsistent* otherwise. Jumps within two samples of a set-point
//!    move are not counted.
//!
//! Under feedback with a free valve, op moves because pv moved and in the
//! opposite sense: compression flats, quantisation and load steps give
//! inconsistent events as often as (or more often than) consistent ones.
//! The statistic is the count of consistent events and their share.
//!
//! # References
//! M. Kano, H. Maruta, H. Kugemoto, K. Shimizu, "Practical model and
//! detection algorithm for valve stiction", IFAC DYCOPS 7 (2004). Y.
//! Yamashita, "An automatic method for detection of valve stiction in
//! process control loops", Control Eng. Practice 14 (2006) 503–510.

use std::ops::Range;

use serde::Serialize;

/// A jump must exceed this many σ_y.
pub(crate) const JUMP_SIGMAS: f64 = 5.0;
/// The stuck pv stays within this many σ_y of its value before the jump.
pub(crate) const BAND_SIGMAS: f64 = 2.5;
/// op's travel over a stuck span must exceed this many σ_u.
pub(crate) const TRAVEL_SIGMAS: f64 = 4.0;
/// Shortest stuck span, samples.
pub(crate) const MIN_STUCK: usize = 4;

/// What the search found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StuckSegments {
    /// Stick-slip events whose jump follows op's travel.
    pub consistent: usize,
    /// Events whose jump goes against it.
    pub inconsistent: usize,
    /// Share of the analysed samples inside consistent stuck spans.
    pub stuck_share: f64,
    /// The 90th percentile of op's travel over consistent spans, % of
    /// travel (the apparent S of Kano et al.), when there are any.
    pub op_travel_pct: Option<f64>,
    /// The consistent events: (first stuck sample, jump sample), record indices.
    pub events: Vec<(usize, usize)>,
}

fn noise_level(x: &[f64]) -> f64 {
    let mut d: Vec<f64> = x.windows(2).map(|w| (w[1] - w[0]).abs()).collect();
    if d.is_empty() {
        return 0.0;
    }
    let mid = d.len() / 2;
    d.select_nth_unstable_by(mid, f64::total_cmp);
    1.4826 * d[mid] / std::f64::consts::SQRT_2
}

fn moving_mean(x: &[f64], w: usize) -> Vec<f64> {
    // Centred on sample t over [t + 1 − w, t] (trailing): the stuck span's
    // moving mean must not look past the jump.
    let mut out = Vec::with_capacity(x.len());
    let mut s = 0.0;
    for (t, v) in x.iter().enumerate() {
        s += v;
        if t >= w {
            s -= x[t - w];
        }
        out.push(s / (t + 1).min(w) as f64);
    }
    out
}

/// Search the stretches. `y` pv, `u` op in % of travel, `sp_moves[k]` true
/// where the set point changed at k; `gain_sign` the process gain's sign;
/// `w` the jump window; `resolution` pv's resolution (0 if none).
pub(crate) fn search(
    y: &[f64],
    u: &[f64],
    sp_moves: &[bool],
    stretches: &[Range<usize>],
    gain_sign: f64,
    w: usize,
    resolution: f64,
) -> StuckSegments {
    let (mut consistent, mut inconsistent, mut stuck, mut total) = (0usize, 0usize, 0usize, 0usize);
    let mut travels = Vec::new();
    let mut events = Vec::new();
    for r in stretches {
        let (ys, us) = (&y[r.clone()], &u[r.clone()]);
        let n = ys.len();
        total += n;
        if n < 2 * w + MIN_STUCK + 2 {
            continue;
        }
        let sy = noise_level(ys).max(0.5 * resolution);
        let su = noise_level(us);
        if !(sy > 0.0) {
            continue;
        }
        let my = moving_mean(ys, w);
        let mu = moving_mean(us, w);
        // Step statistic at k: mean of [k, k + w) minus mean of [k − w, k).
        let step = |k: usize| my[k + w - 1] - my[k - 1];
        let mut k = w;
        let mut last_end = 0usize;
        while k + w <= n {
            let s = step(k);
            if s.abs() <= JUMP_SIGMAS * sy {
                k += 1;
                continue;
            }
            // The local maximum of the step within the next w samples.
            let mut kb = k;
            for j in k..(k + w).min(n + 1 - w) {
                if step(j).abs() > step(kb).abs() {
                    kb = j;
                }
            }
            let s = step(kb);
            let near_sp = (kb.saturating_sub(2)..(kb + 3).min(n)).any(|j| sp_moves[r.start + j]);
            // The stuck span: moving mean within the band of its value just before the jump.
            let base = my[kb - 1];
            let mut a = kb - 1;
            while a > last_end.max(w - 1) && (my[a - 1] - base).abs() <= BAND_SIGMAS * sy {
                a -= 1;
            }
            let span = kb - a;
            if !near_sp && span >= MIN_STUCK {
                let travel = mu[kb - 1] - mu[a.max(w - 1)];
                if travel.abs() > (TRAVEL_SIGMAS * su).max(0.05) {
                    if s.signum() == gain_sign * travel.signum() {
                        consistent += 1;
                        stuck += span;
                        travels.push(travel.abs());
                        events.push((r.start + a, r.start + kb));
                    } else {
                        inconsistent += 1;
                    }
                }
            }
            last_end = kb;
            k = kb + w;
        }
    }
    travels.sort_by(f64::total_cmp);
    let op_travel_pct = (!travels.is_empty()).then(|| travels[((travels.len() - 1) as f64 * 0.9).round() as usize]);
    StuckSegments {
        consistent,
        inconsistent,
        stuck_share: if total > 0 { stuck as f64 / total as f64 } else { 0.0 },
        op_travel_pct,
        events,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A flow loop whose valve sticks: op ramps under integral action while
    /// pv holds, then pv jumps the way op went.
    #[test]
    fn counts_stick_slip_and_not_feedback_noise() {
        let n = 800;
        let noise = crate::testing::noise(n, 8);
        let mut valve = crate::sim::stiction::Stiction::new(2.0, 1.5, 50.0);
        let (mut op, mut pv) = (vec![0.0; n], vec![0.0; n]);
        let (kc, ti, sp) = (0.5, 3.0, 25.0);
        let (mut u, mut e_prev) = (50.0, 0.0);
        for k in 0..n {
            let v = valve.step(u);
            pv[k] = 0.5 * v + 0.03 * noise[k];
            let e = sp + if k > 400 { 1.0 } else { 0.0 } - pv[k];
            u += kc * (e - e_prev + e / ti);
            e_prev = e;
            op[k] = u;
        }
        let moves = vec![false; n];
        let s = search(&pv, &op, &moves, &[0..n], 1.0, 2, 0.0);
        assert!(s.consistent >= 5 && s.inconsistent <= 1, "{s:?}");
        assert!(s.op_travel_pct.unwrap() > 1.0, "{s:?}");
        // The same loop with a free valve: no consistent events.
        let (mut u, mut e_prev) = (50.0, 0.0);
        for k in 0..n {
            pv[k] = 0.5 * u + 0.03 * noise[k];
            let e = sp - pv[k];
            u += kc * (e - e_prev + e / ti);
            e_prev = e;
            op[k] = u;
        }
        let s = search(&pv, &op, &moves, &[0..n], 1.0, 2, 0.0);
        assert_eq!(s.consistent, 0, "{s:?}");
    }
}
