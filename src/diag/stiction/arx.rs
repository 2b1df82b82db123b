//! The Hammerstein fit's criterion: one-step prediction of pv's increments
//! from its own past and the valve's (ARX form, Ljung 1999 §4.2),
//!
//!   Δy(k) = a₁ Δy(k−1) + a₂ Δy(k−2) + Σ_{i=0..2} bᵢ Δw(k−d−i) + c (w(k−d) − w̄) + e₀ + ε(k),
//!
//! w the input (op for the linear model, the stiction model's valve
//! position for the Hammerstein one), d ≥ 1. The Δw terms carry a
//! self-regulating process, the level term an integrating one.
//!
//! Why not the output error of op → pv: in closed loop op is computed from
//! pv (op = C(sp − pv)), so a flexible linear filter of past op rebuilds
//! past pv through the controller's inverse, and a slowly wandering pv is
//! then "explained" by op whether or not the valve moved it. The output-
//! error comparison read most sticky valves of the simulated benchmark as
//! linear for that reason (the linear comparator explained 75–98 % of pv's
//! variance on loops whose valve stuck). With pv's own past in both models
//! that path adds nothing, and what is left to explain is the part of pv's
//! motion that the valve caused: the jumps at slips, and the absence of
//! motion while op travels and the valve holds.

use std::ops::Range;

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

/// Columns: Δy(k−1), Δy(k−2), Δw(k−d), Δw(k−d−1), Δw(k−d−2), w(k−d) − w̄, 1.
const P: usize = 7;

/// Residual sum of squares and rows of the fit of `w` to `y` over the
/// stretches at delay `d` (≥ 1); `None` with fewer than 4 × 7 rows.
pub(crate) fn rss(y: &[f64], w: &[f64], stretches: &[Range<usize>], d: usize) -> Option<(f64, usize)> {
    let d = d.max(1);
    let skip = d + 3;
    let mut g = [[0.0f64; P]; P];
    let mut b = [0.0f64; P];
    let mut tt = 0.0;
    let mut rows = 0usize;
    for r in stretches {
        if r.len() <= skip + 2 {
            continue;
        }
        let wm = w[r.clone()].iter().sum::<f64>() / r.len() as f64;
        for k in r.start + skip..r.end {
            let x = [
                y[k - 1] - y[k - 2],
                y[k - 2] - y[k - 3],
                w[k - d] - w[k - d - 1],
                w[k - d - 1] - w[k - d - 2],
                w[k - d - 2] - w[k - d - 3],
                w[k - d] - wm,
                1.0,
            ];
            let t = y[k] - y[k - 1];
            for i in 0..P {
                b[i] += x[i] * t;
                for j in 0..=i {
                    g[i][j] += x[i] * x[j];
                }
            }
            tt += t * t;
            rows += 1;
        }
    }
    if rows < 4 * P {
        return None;
    }
    // Scale the columns (a ridge relative to each diagonal keeps a column
    // that never moves, a valve stuck throughout, from making G singular).
    let scale: Vec<f64> = (0..P).map(|i| if g[i][i] > 0.0 { g[i][i].sqrt() } else { 1.0 }).collect();
    let gm = Mat::<f64>::from_fn(P, P, |i, j| {
        let (a, c) = if j <= i { (i, j) } else { (j, i) };
        g[a][c] / (scale[i] * scale[j]) + if i == j { 1e-9 } else { 0.0 }
    });
    let bm = Mat::<f64>::from_fn(P, 1, |i, _| b[i] / scale[i]);
    let beta = gm.llt(Side::Lower).ok()?.solve(&bm);
    let explained: f64 = (0..P).map(|i| beta[(i, 0)] * bm[(i, 0)]).sum();
    Some(((tt - explained).max(1e-12 * tt), rows))
}

/// The best delay in `1..=max_delay` (first on ties) and its fit.
pub(crate) fn best_delay(
    y: &[f64],
    w: &[f64],
    stretches: &[Range<usize>],
    delays: impl IntoIterator<Item = usize>,
) -> Option<(usize, f64, usize)> {
    let mut best: Option<(usize, f64, usize)> = None;
    for d in delays {
        if let Some((r, n)) = rss(y, w, stretches, d)
            && best.is_none_or(|b| r < b.1)
        {
            best = Some((d, r, n));
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A first-order process driven by w at delay 2: the fit at d = 2 leaves
    /// only the noise, and a pv that ignores w gains nothing from it.
    #[test]
    fn finds_the_delay_and_leaves_the_noise() {
        let n = 3000;
        let mut rng = crate::sim::signal::rng(5);
        let w: Vec<f64> = crate::sim::signal::held_binary(&mut rng, n, 15, 2.0);
        let noise = crate::testing::noise(n, 6);
        let mut y = vec![0.0; n];
        for k in 2..n {
            y[k] = 0.8 * y[k - 1] + 0.2 * 1.5 * w[k - 2] + 0.01 * noise[k];
        }
        let r = [0..n];
        let (d, rss, rows) = best_delay(&y, &w, &r, 1..=5).unwrap();
        assert_eq!(d, 2);
        let sigma2 = rss / rows as f64;
        assert!(sigma2 < 2.0 * 2.0 * 1e-4, "{sigma2}");
        let flat = vec![0.0; n];
        let (rss0, _) = rss_or(&y, &flat, &r);
        assert!(rss0 > 10.0 * rss);
    }

    fn rss_or(y: &[f64], w: &[f64], r: &[Range<usize>]) -> (f64, usize) {
        rss(y, w, r, 2).unwrap()
    }
}
