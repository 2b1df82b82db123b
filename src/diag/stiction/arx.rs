//! The Hammerstein fit's criterion: one-step prediction of pv's increments
//! from its own past, the set point's and the valve's (ARX form, Ljung 1999
//! §4.2),
//!
//!   Δy(k) = a₁ Δy(k−1) + a₂ Δy(k−2) + h s(k−1) + g (y(k−1) − ȳ)
//!           + r₀ Δr(k) + r₁ Δr(k−1)
//!           + Σ_{i=0..2} bᵢ Δw(k−d−i) + c (w(k−d) − w̄) + e₀ + ε(k),
//!
//! w the input (op for the linear model, the stiction model's valve
//! position for the Hammerstein one), d ≥ 1, r the set point (its columns
//! are 0 without one), s = EWMA(y) − y pv's smoothed state (for slow loops
//! only, [`STATE_ALPHA`]), y(k−1) − ȳ pv's level (for slow self-regulating
//! loops without a regular oscillation only; ȳ the stretch's mean). The Δw
//! terms carry a self-regulating process, the level term an integrating one.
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
//!
//! Why the set point: it is the closed loop's outside input (an operator's
//! or an MPC's move, not computed from this pv), so both models may use it.
//! A loop that settles within one logged sample, its set point moved just
//! before the historian's snapshot, shows op's proportional kick a sample
//! before pv follows; op's own noise at the snapshot, meanwhile, never
//! reaches the next sample's pv. No linear filter of op fits both, and a
//! deadband that drops op's small moves and passes the large ones did,
//! whether or not the valve had one. With Δr in both models the set
//! point's moves are explained by it in either. Two lags, chosen on the
//! benchmark's calibration half from one to four (combined 0.760, 0.760,
//! 0.747, 0.743, before the state column and the benchmark's set-point
//! steps of one sample; of the first two, the one that flags fewer free
//! valves).
//!
//! Why the smoothed state: the controller runs faster than the historian
//! logs, so op integrates many readings of pv between two logged samples
//! and carries a less noisy estimate of the process state than pv's last
//! two logged increments. Without s the criterion credited op with that,
//! whatever the valve did: on 78 of the 103 sticky valves of the benchmark
//! the fit missed, even the true valve position (known to the simulator)
//! predicted pv worse than op. It is used only for loops slower than the
//! fast limit (τ + delay above 4 samples at the fitted resolution, the limit
//! of the stuck-segments method): a loop that settles within a few samples
//! has no state beyond its last increments, and the column only gave a
//! valve model room to fit op's snapshot noise (free flow valves read
//! possible). One smoothing factor, 0.2, against {0.5, 0.2}: a tie on the
//! calibration half (0.773), and the second moves plant-oscillation's free
//! LC1 to possible (and its TC1 to unlikely) where the first leaves every
//! sample-log verdict as it was.
//!
//! Why pv's level, for a slow self-regulating loop: such a process settles
//! towards its input's level, Δy(k) = −(1 − a)(y(k−1) − K w(k−d)) + …, so
//! that a valve stuck at the wrong position shows as pv drifting to the
//! wrong level until the valve slips, not in one sample's increment. With
//! the input's level but not pv's the criterion could not form that
//! relation. On 12 slow sticky benchmark loops the fit missed, the true
//! valve position (known to the simulator) then predicted pv better than op
//! on 9 (LR up to 212), against 4 without it. Not for an integrating loop:
//! there pv's level and op's together rebuild the controller's integral of
//! the error, an estimate of the load, which the valve's position cannot
//! give (sticky levels went from LR 379 to 0). Not for a fast loop, for the
//! state column's reason. Not for a loop in a regular oscillation: there
//! the two levels predict the cycle's phase, whatever drives it, and the
//! shape methods judge the loop; plant-oscillation's free LC1, whose tank
//! FC1's stick-slip flow fills, read possible at LR 170 with them. Benchmark
//! (calibration / held out) 0.787 / 0.797 → 0.800 / 0.803, the same with
//! oscillating loops included (but LC1 flagged); on fast loops too 0.803 /
//! 0.790, on integrating ones too 0.790 / 0.780.

use std::ops::Range;

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

/// One-step fits (RSS, rows) per delay; `None` where a delay leaves too few
/// rows or a singular fit.
pub(crate) type Fits = Vec<Option<(f64, usize)>>;

/// Smoothing factor of pv's state column s(k − 1), s = EWMA(y) − y.
pub(crate) const STATE_ALPHA: f64 = 0.2;
/// Lags of the set point's increments among the columns: Δr(k), …, Δr(k − NR + 1).
const NR: usize = 2;
/// Extra columns: pv's state, pv's level, then the set point's increments.
const NX: usize = 2 + NR;
/// First extra column of the set point's.
const XR: usize = NX - NR;
/// pv's and the set point's columns: Δy(k−1), Δy(k−2), s(k−1), y(k−1) − ȳ, Δr(k), Δr(k−1).
const NF: usize = 2 + NX;
/// First column of the input's increments Δw(k−d), Δw(k−d−1), Δw(k−d−2).
const D0: usize = NF;
/// The input's level w(k−d) − w̄, and the constant.
const LV: usize = D0 + 3;
const C1: usize = LV + 1;
/// Columns in all.
const P: usize = C1 + 1;
/// Per-row sums of pv's columns kept as prefix sums: Σφₐ, Σt, Σφₐφ_b (b ≤ a),
/// Σφₐt, Σt².
const NQ: usize = NF + 1 + NF * (NF + 1) / 2 + NF + 1;
const Q_T: usize = NF;
const Q_FF: usize = NF + 1;
const Q_FT: usize = Q_FF + NF * (NF + 1) / 2;
const Q_TT: usize = Q_FT + NF;

fn tri(a: usize, b: usize) -> usize {
    a * (a + 1) / 2 + b
}

/// The normal equations of the fit: lower triangle of XᵀX, Xᵀt, tᵀt, rows.
struct Normal {
    g: [[f64; P]; P],
    b: [f64; P],
    tt: f64,
    rows: usize,
}

impl Default for Normal {
    fn default() -> Normal {
        Normal { g: [[0.0; P]; P], b: [0.0; P], tt: 0.0, rows: 0 }
    }
}

impl Normal {
    #[cfg(test)]
    fn add(&mut self, x: &[f64; P], t: f64) {
        for i in 0..P {
            self.b[i] += x[i] * t;
            for j in 0..=i {
                self.g[i][j] += x[i] * x[j];
            }
        }
        self.tt += t * t;
        self.rows += 1;
    }

    /// pv's columns and the constant over rows whose sums are `f`.
    fn add_fixed(&mut self, f: &[f64; NQ], rows: usize) {
        for a in 0..NF {
            for b in 0..=a {
                self.g[a][b] += f[Q_FF + tri(a, b)];
            }
            self.g[C1][a] += f[a];
            self.b[a] += f[Q_FT + a];
        }
        self.g[C1][C1] += rows as f64;
        self.b[C1] += f[Q_T];
        self.tt += f[Q_TT];
        self.rows += rows;
    }

    fn solve(&self) -> Option<(f64, usize)> {
        let Normal { g, b, tt, rows } = self;
        if *rows < 4 * P {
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
        Some(((tt - explained).max(1e-12 * tt), *rows))
    }
}

/// The criterion for one pv over fixed stretches, for the many inputs of the
/// Hammerstein grid. The sums of pv's own columns are prefix sums computed
/// once; an input that holds still most of the time (a sticky valve's
/// position) then costs only its changes ([`Criterion::rss`]), and one that
/// moves costs one pass for all its delays ([`Criterion::dense`]).
pub(crate) struct Criterion<'a> {
    y: &'a [f64],
    stretches: &'a [Range<usize>],
    /// The extra columns at each row: pv's state s(k − 1) and its level
    /// y(k − 1) − ȳ (each 0 when not asked for), the set point's Δr(k),
    /// Δr(k − 1) (0 where r is not finite, and without a set point); all 0
    /// outside the stretches.
    extra: [Vec<f64>; NX],
    /// `pre[k]`: the sums of [`NQ`] over the rows j < k.
    pre: Vec<[f64; NQ]>,
    /// pv's increments y(k) − y(k − 1) within each stretch (0 at its first
    /// sample and outside), for the dense path's cross sums.
    incr: Vec<f64>,
}

/// An input with fewer changes than this share of its samples takes the
/// sparse path (on the benchmark, 0.03 to 0.25 time the same within 2 %).
const SPARSE_SHARE: f64 = 0.1;

impl<'a> Criterion<'a> {
    /// The criterion for `y` over `stretches`, with the set point's columns
    /// when `sp` is given, pv's state column when `state` and pv's level
    /// when `level`.
    pub(crate) fn new(y: &'a [f64], sp: Option<&[f64]>, stretches: &'a [Range<usize>], state: bool, level: bool) -> Criterion<'a> {
        let extra: [Vec<f64>; NX] = std::array::from_fn(|j| {
            let mut c = vec![0.0; y.len()];
            if j == 1 {
                if level {
                    for r in stretches {
                        if r.len() < 2 {
                            continue;
                        }
                        let m = y[r.clone()].iter().sum::<f64>() / r.len() as f64;
                        for k in r.start + 1..r.end {
                            c[k] = y[k - 1] - m;
                        }
                    }
                }
            } else if j == 0 {
                if state {
                    // s(k − 1) at row k; the average starts at the stretch's first pv.
                    for r in stretches {
                        let Some(&first) = y.get(r.start) else { continue };
                        let mut m = first;
                        for k in r.start..r.end.saturating_sub(1) {
                            m = (1.0 - STATE_ALPHA) * m + STATE_ALPHA * y[k];
                            c[k + 1] = m - y[k];
                        }
                    }
                }
            } else if let Some(sp) = sp {
                let lag = j - XR;
                for r in stretches {
                    for k in r.start + 1 + lag..r.end {
                        let v = sp[k - lag] - sp[k - lag - 1];
                        c[k] = if v.is_finite() { v } else { 0.0 };
                    }
                }
            }
            c
        });
        let mut valid = vec![false; y.len()];
        for r in stretches {
            for v in &mut valid[(r.start + 3).min(r.end)..r.end] {
                *v = true;
            }
        }
        let mut pre = Vec::with_capacity(y.len() + 1);
        let mut acc = [0.0f64; NQ];
        pre.push(acc);
        for (j, &ok) in valid.iter().enumerate() {
            if ok {
                let phi = fixed(y, &extra, j);
                let t = y[j] - y[j - 1];
                for a in 0..NF {
                    acc[a] += phi[a];
                    for b in 0..=a {
                        acc[Q_FF + tri(a, b)] += phi[a] * phi[b];
                    }
                    acc[Q_FT + a] += phi[a] * t;
                }
                acc[Q_T] += t;
                acc[Q_TT] += t * t;
            }
            pre.push(acc);
        }
        let mut incr = vec![0.0; y.len()];
        for r in stretches {
            for k in r.start + 1..r.end {
                incr[k] = y[k] - y[k - 1];
            }
        }
        Criterion { y, stretches, extra, pre, incr }
    }

    /// The set point's columns are not all 0: a set point was given and
    /// moved in the stretches.
    pub(crate) fn has_setpoint_moves(&self) -> bool {
        self.extra[XR..].iter().any(|c| c.iter().any(|v| *v != 0.0))
    }

    fn sum(&self, a: usize, b: usize) -> [f64; NQ] {
        std::array::from_fn(|i| self.pre[b][i] - self.pre[a][i])
    }

    /// The whole row `k` at delay `d` (`wm` the stretch's mean of w).
    fn row(&self, w: &[f64], k: usize, d: usize, wm: f64) -> [f64; P] {
        let mut x = [0.0; P];
        x[..NF].copy_from_slice(&fixed(self.y, &self.extra, k));
        x[D0] = w[k - d] - w[k - d - 1];
        x[D0 + 1] = w[k - d - 1] - w[k - d - 2];
        x[D0 + 2] = w[k - d - 2] - w[k - d - 3];
        x[LV] = w[k - d] - wm;
        x[C1] = 1.0;
        x
    }

    /// Residual sum of squares and rows of the fit of `w` at delay `d`,
    /// summed row by row (the reference of the faster paths); `None` with
    /// fewer than 4 × P rows.
    #[cfg(test)]
    pub(crate) fn plain(&self, w: &[f64], d: usize) -> Option<(f64, usize)> {
        let d = d.max(1);
        let skip = d + 3;
        let mut n = Normal::default();
        for r in self.stretches {
            if r.len() <= skip + 2 {
                continue;
            }
            let wm = w[r.clone()].iter().sum::<f64>() / r.len() as f64;
            for k in r.start + skip..r.end {
                n.add(&self.row(w, k, d, wm), self.y[k] - self.y[k - 1]);
            }
        }
        n.solve()
    }

    /// [`Criterion::plain`] of an input that changes at `changes` only (per
    /// stretch), with the same result up to rounding.
    pub(crate) fn rss(&self, w: &[f64], changes: &[Vec<usize>], d: usize) -> Option<(f64, usize)> {
        let d = d.max(1);
        let skip = d + 3;
        let mut n = Normal::default();
        for (r, here) in self.stretches.iter().zip(changes) {
            if r.len() <= skip + 2 {
                continue;
            }
            let (k0, k1) = (r.start + skip, r.end);
            let wm = w[r.clone()].iter().sum::<f64>() / r.len() as f64;
            n.add_fixed(&self.sum(k0, k1), k1 - k0);
            // The level column w(k − d) − w̄, constant between changes.
            let level = |a: usize, b: usize, n: &mut Normal| {
                if b <= a {
                    return;
                }
                let v = w[a - d] - wm;
                let s = self.sum(a, b);
                for c in 0..NF {
                    n.g[LV][c] += v * s[c];
                }
                n.g[LV][LV] += v * v * (b - a) as f64;
                n.g[C1][LV] += v * (b - a) as f64;
                n.b[LV] += v * s[Q_T];
            };
            let mut a = k0;
            for &e in here {
                // w changes at sample e: the level column changes at row e + d.
                let b = (e + d).clamp(k0, k1);
                level(a, b, &mut n);
                a = a.max(b);
            }
            level(a, k1, &mut n);
            // Rows where an increment column is non-zero: e + d + i, i = 0,
            // 1, 2, in order (the changes are), each once.
            let mut next = k0;
            for k in here.iter().flat_map(|&e| e + d..e + d + 3) {
                if k < next || k >= k1 {
                    continue;
                }
                next = k + 1;
                let x = self.row(w, k, d, wm);
                let t = self.y[k] - self.y[k - 1];
                for i in D0..D0 + 3 {
                    n.b[i] += x[i] * t;
                    for j in 0..=i {
                        n.g[i][j] += x[i] * x[j];
                    }
                }
                for i in LV..P {
                    for j in D0..D0 + 3 {
                        n.g[i][j] += x[i] * x[j];
                    }
                }
            }
        }
        n.solve()
    }

    /// The samples where `w` changes (w(k) ≠ w(k − 1)), per stretch, when
    /// they are few enough for the sparse path.
    pub(crate) fn changes(&self, w: &[f64]) -> Option<Vec<Vec<usize>>> {
        let total: usize = self.stretches.iter().map(|r| r.len()).sum();
        let mut left = (SPARSE_SHARE * total as f64) as usize;
        let mut out = Vec::with_capacity(self.stretches.len());
        for r in self.stretches {
            let mut here = Vec::new();
            for k in r.start + 1..r.end {
                if w[k] != w[k - 1] {
                    left = left.checked_sub(1)?;
                    here.push(k);
                }
            }
            out.push(here);
        }
        Some(out)
    }

    /// The fit (RSS, rows) at each delay of `delays`, in their order.
    pub(crate) fn at_delays(&self, w: &[f64], delays: &[usize]) -> Fits {
        self.at_delays_by_path(w, delays, delays).1
    }

    /// [`Criterion::at_delays`] at `sparse` for an input that changes rarely
    /// (the sparse path costs only its changes, per delay) and at `dense`
    /// otherwise; the delays taken beside their fits.
    pub(crate) fn at_delays_by_path<'d>(&self, w: &[f64], sparse: &'d [usize], dense: &'d [usize]) -> (&'d [usize], Fits) {
        match self.changes(w) {
            Some(c) => (sparse, sparse.iter().map(|&d| self.rss(w, &c, d.max(1))).collect()),
            None => {
                let delays: Vec<usize> = dense.iter().map(|&d| d.max(1)).collect();
                (dense, self.dense(w, &delays))
            }
        }
    }

    /// The best delay (first on ties) and its fit.
    #[cfg(test)]
    pub(crate) fn best_delay(&self, w: &[f64], delays: impl IntoIterator<Item = usize>) -> Option<(usize, f64, usize)> {
        let delays: Vec<usize> = delays.into_iter().map(|d| d.max(1)).collect();
        let fits = self.at_delays(w, &delays);
        let mut best: Option<(usize, f64, usize)> = None;
        for (&d, fit) in delays.iter().zip(fits) {
            if let Some((r, n)) = fit
                && best.is_none_or(|b| r < b.1)
            {
                best = Some((d, r, n));
            }
        }
        best
    }

    /// [`Criterion::plain`] of an input that moves most of the time, at
    /// every delay of `delays` from one pass: per stretch, prefix sums of the
    /// input's own products (its increments δ at lags 0–2 against each other
    /// and its level ℓ) and of pv's columns against δ and ℓ at every lag the
    /// delays need; each delay's sums are then differences of those.
    fn dense(&self, w: &[f64], delays: &[usize]) -> Vec<Option<(f64, usize)>> {
        let (Some(&dmin), Some(&dmax)) = (delays.iter().min(), delays.iter().max()) else {
            return Vec::new();
        };
        // Lags of δ and ℓ against pv's increment Δy(j) (for t, x₀ and x₁,
        // which are its lags 0, 1, 2: L = d + i − a) and against the extra
        // columns (L = d + i), as offsets from their smallest.
        let lo_t = dmin as isize - 2;
        let (n_td, n_tl) = (dmax - dmin + 5, dmax - dmin + 3);
        let (n_sd, n_sl) = (dmax - dmin + 3, dmax - dmin + 1);
        let mut normals: Vec<Normal> = delays.iter().map(|_| Normal::default()).collect();
        for r in self.stretches {
            let n = r.len();
            let (o, wr) = (r.start, &w[r.clone()]);
            let wm = wr.iter().sum::<f64>() / n as f64;
            let dl = |m: usize| wr[m] - wr[m - 1];
            let lv = |m: usize| wr[m] - wm;
            // The input's own products, prefix over m (valid where every
            // factor is). The rows' sums below read the prefix only at
            // m + 1 ≤ 3 and at m + 1 ≥ n − dmax − 2, so only those are kept.
            let first_tail = n.saturating_sub(dmax + 2);
            let mut head = [[0.0f64; 9]; 4];
            let mut tail = vec![[0.0f64; 9]; n + 1 - first_tail];
            let mut acc = [0.0f64; 9];
            let (mut delta, mut level) = (Vec::with_capacity(n), Vec::with_capacity(n));
            for m in 0..n {
                let l = lv(m);
                if m >= 1 {
                    let d0 = dl(m);
                    let d1 = if m >= 2 { dl(m - 1) } else { 0.0 };
                    let d2 = if m >= 3 { dl(m - 2) } else { 0.0 };
                    for (a, v) in acc.iter_mut().zip([d0 * d0, d0 * d1, d0 * d2, l * d0, l * d1, l * d2, l * l, l, d0]) {
                        *a += v;
                    }
                    delta.push(d0);
                } else {
                    acc[6] += l * l;
                    acc[7] += l;
                    delta.push(0.0);
                }
                level.push(l);
                if m < 3 {
                    head[m + 1] = acc;
                }
                if m + 1 >= first_tail {
                    tail[m + 1 - first_tail] = acc;
                }
            }
            // pv's columns against δ(p − L) and ℓ(p − L), prefix over p.
            let incr = &self.incr[r.clone()];
            let td = Cross::new(incr, &delta, 1, lo_t, n_td);
            let tl = Cross::new(incr, &level, 0, lo_t, n_tl);
            let lo_s = dmin as isize;
            // (A column that is 0 over the stretch adds nothing: a set point
            // that holds still, the state when not asked for.)
            let extra: Vec<(usize, Cross, Cross)> = self
                .extra
                .iter()
                .enumerate()
                .filter(|(_, f)| f[o..r.end].iter().any(|v| *v != 0.0))
                .map(|(j, f)| {
                    let f = &f[o..r.end];
                    (j, Cross::new(f, &delta, 1, lo_s, n_sd), Cross::new(f, &level, 0, lo_s, n_sl))
                })
                .collect();
            let own_at = |i: usize| if i >= first_tail { &tail[i - first_tail] } else { &head[i] };
            let own_sum = |c: usize, a: usize, b: usize| own_at(b)[c] - own_at(a)[c];
            for (&d, nm) in delays.iter().zip(&mut normals) {
                let skip = d + 3;
                if n <= skip + 2 {
                    continue;
                }
                nm.add_fixed(&self.sum(o + skip, r.end), n - skip);
                // m = k − d over the rows k ∈ [skip, n).
                let (m0, m1) = (3, n - d);
                nm.g[D0][D0] += own_sum(0, m0, m1);
                nm.g[D0 + 1][D0 + 1] += own_sum(0, m0 - 1, m1 - 1);
                nm.g[D0 + 2][D0 + 2] += own_sum(0, m0 - 2, m1 - 2);
                nm.g[D0 + 1][D0] += own_sum(1, m0, m1);
                nm.g[D0 + 2][D0 + 1] += own_sum(1, m0 - 1, m1 - 1);
                nm.g[D0 + 2][D0] += own_sum(2, m0, m1);
                nm.g[LV][D0] += own_sum(3, m0, m1);
                nm.g[LV][D0 + 1] += own_sum(4, m0, m1);
                nm.g[LV][D0 + 2] += own_sum(5, m0, m1);
                nm.g[LV][LV] += own_sum(6, m0, m1);
                nm.g[C1][LV] += own_sum(7, m0, m1);
                nm.g[C1][D0] += own_sum(8, m0, m1);
                nm.g[C1][D0 + 1] += own_sum(8, m0 - 1, m1 - 1);
                nm.g[C1][D0 + 2] += own_sum(8, m0 - 2, m1 - 2);
                // pv's increment at lag a (t: 0, x₀: 1, x₁: 2) against
                // δ(k − d − i): j = k − a over [skip − a, n − a), L = d + i − a.
                for a in 0..3 {
                    for i in 0..3 {
                        let v = td.range((d + i) as isize - a as isize, skip - a, n - a);
                        match a {
                            0 => nm.b[D0 + i] += v,
                            _ => nm.g[D0 + i][a - 1] += v,
                        }
                    }
                    let v = tl.range(d as isize - a as isize, skip - a, n - a);
                    match a {
                        0 => nm.b[LV] += v,
                        _ => nm.g[LV][a - 1] += v,
                    }
                }
                // The extra columns against δ(k − d − i) and ℓ(k − d).
                for (j, sd, sl) in &extra {
                    for i in 0..3 {
                        nm.g[D0 + i][2 + j] += sd.range((d + i) as isize, skip, n);
                    }
                    nm.g[LV][2 + j] += sl.range(d as isize, skip, n);
                }
            }
        }
        normals.iter().map(Normal::solve).collect()
    }
}

/// Σ f(p) g(p − L) over ranges of p, for the lags L = lo, lo + 1, …: the
/// whole valid range's sum per lag once, and a range's sum from it minus the
/// few terms at either end (every query starts within a few samples of the
/// stretch's start and ends within two of its end).
struct Cross<'b> {
    f: &'b [f64],
    g: &'b [f64],
    /// First valid index of g (f is valid from 1).
    g_min: usize,
    lo: isize,
    totals: Vec<f64>,
}

impl<'b> Cross<'b> {
    fn new(f: &'b [f64], g: &'b [f64], g_min: usize, lo: isize, count: usize) -> Cross<'b> {
        let mut c = Cross { f, g, g_min, lo, totals: Vec::with_capacity(count) };
        for i in 0..count {
            let (a, b) = c.valid(lo + i as isize);
            let total = c.direct(lo + i as isize, a, b);
            c.totals.push(total);
        }
        c
    }

    /// The valid range of p at lag L: f(p) and g(p − L) both defined.
    fn valid(&self, lag: isize) -> (usize, usize) {
        let n = self.f.len() as isize;
        let a = (self.g_min as isize + lag).max(1).min(n) as usize;
        let b = ((n + lag).min(n) as usize).max(a);
        (a, b)
    }

    fn direct(&self, lag: isize, a: usize, b: usize) -> f64 {
        if b <= a {
            return 0.0;
        }
        let g0 = (a as isize - lag) as usize;
        dot(&self.f[a..b], &self.g[g0..g0 + (b - a)])
    }

    /// Σ over p ∈ [a, b), a range inside the valid one.
    fn range(&self, lag: isize, a: usize, b: usize) -> f64 {
        let (va, vb) = self.valid(lag);
        debug_assert!(va <= a && b <= vb, "lag {lag}: [{a}, {b}) outside [{va}, {vb})");
        self.totals[(lag - self.lo) as usize] - self.direct(lag, va, a) - self.direct(lag, b, vb)
    }
}

/// Σ x y over two equal slices, in four independent sums (the compiler
/// keeps one strictly ordered sum in one register).
fn dot(x: &[f64], y: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (xc, yc) = (x.chunks_exact(4), y.chunks_exact(4));
    let tail: f64 = xc.remainder().iter().zip(yc.remainder()).map(|(a, b)| a * b).sum();
    for (a, b) in xc.zip(yc) {
        for i in 0..4 {
            acc[i] += a[i] * b[i];
        }
    }
    (acc[0] + acc[1]) + (acc[2] + acc[3]) + tail
}

/// pv's and the set point's columns of row `k`: Δy(k−1), Δy(k−2), s(k−1), y(k−1) − ȳ, Δr(k), Δr(k−1).
fn fixed(y: &[f64], extra: &[Vec<f64>; NX], k: usize) -> [f64; NF] {
    let mut x = [0.0; NF];
    x[0] = y[k - 1] - y[k - 2];
    x[1] = y[k - 2] - y[k - 3];
    for j in 0..NX {
        x[2 + j] = extra[j][k];
    }
    x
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
        let (d, rss, rows) = Criterion::new(&y, None, &r, true, false).best_delay(&w, 1..=5).unwrap();
        assert_eq!(d, 2);
        let sigma2 = rss / rows as f64;
        assert!(sigma2 < 2.0 * 2.0 * 1e-4, "{sigma2}");
        let flat = vec![0.0; n];
        let (rss0, _) = rss_or(&y, &flat, &r);
        assert!(rss0 > 10.0 * rss);
    }

    fn rss_or(y: &[f64], w: &[f64], r: &[Range<usize>]) -> (f64, usize) {
        Criterion::new(y, None, r, true, false).plain(w, 2).unwrap()
    }

    /// Slow sticky benchmark loops (temperature, τ 16–18 samples, logged
    /// once per 2–10 controller steps): with pv's level, the true valve
    /// position (the simulator's) predicts pv better than op, and by far
    /// more than without it (`arx` module docs).
    #[test]
    fn pv_level_lets_the_true_valve_of_a_slow_loop_win() {
        for id in [37, 137] {
            let case = crate::sim::stiction_bench::Case::generate(id);
            assert!(case.sticky && !case.integrating);
            let rec = crate::sim::stiction_bench::simulate(&case);
            let r = [0..rec.pv.len()];
            let lr = |level: bool| {
                let c = Criterion::new(&rec.pv, Some(&rec.sp), &r, true, level);
                let (_, op, rows) = c.best_delay(&rec.op, 1..=10).unwrap();
                let (_, valve, _) = c.best_delay(&rec.valve, 1..=10).unwrap();
                rows as f64 * (op / valve).ln()
            };
            let (without, with) = (lr(false), lr(true));
            eprintln!("case {id}: LR of the true valve {without:.1} without pv's level, {with:.1} with it");
            assert!(with > 22.0 && with > without + 20.0, "case {id}: {without} → {with}");
        }
    }

    /// Slow sticky benchmark loops (a temperature and a composition, dead
    /// times 7.3 and 15.3 samples, ten and five controller steps per logged
    /// sample): op at every delay predicts pv as well as the true valve
    /// position (the simulator's) or better, through its short lags, which
    /// carry the controller's reading of pv between the logged samples;
    /// from `OP_LEAD` samples before the valve's own delay on, the valve
    /// wins (`hammerstein`).
    #[test]
    fn op_short_lags_are_a_sensor_path() {
        use super::super::hammerstein::OP_LEAD;
        for id in [264, 501] {
            let case = crate::sim::stiction_bench::Case::generate(id);
            assert!(case.sticky && !case.integrating && case.dead > 5.0);
            let rec = crate::sim::stiction_bench::simulate(&case);
            let r = [0..rec.pv.len()];
            let c = Criterion::new(&rec.pv, Some(&rec.sp), &r, true, true);
            let (d, valve, rows) = c.best_delay(&rec.valve, 1..=10).unwrap();
            let (d_any, op_any, _) = c.best_delay(&rec.op, 1..=10).unwrap();
            let (_, op_from, _) = c.best_delay(&rec.op, d.saturating_sub(OP_LEAD).max(1)..=10).unwrap();
            let lr = |op: f64| rows as f64 * (op / valve).ln();
            eprintln!(
                "case {id}: valve at delay {d}; LR {:.1} against op at any delay ({d_any}), {:.1} from {}",
                lr(op_any),
                lr(op_from),
                d.saturating_sub(OP_LEAD).max(1)
            );
            assert!(d_any < d.saturating_sub(OP_LEAD), "case {id}: op's best delay {d_any}, the valve's {d}");
            let yes = super::super::thresholds::HAMMERSTEIN_LR[2];
            assert!(lr(op_any) < yes && lr(op_from) > yes + 30.0, "case {id}: {} → {}", lr(op_any), lr(op_from));
        }
    }

    /// A pv that follows its set point within the sample: the set point's
    /// columns explain it, whatever the input, and without them an input
    /// unrelated to pv leaves its moves unexplained.
    #[test]
    fn the_set_point_explains_its_own_moves() {
        let n = 2000;
        let noise = crate::testing::noise(n, 9);
        let sp: Vec<f64> = (0..n).map(|k| 10.0 * ((k / 50) % 2) as f64).collect();
        let y: Vec<f64> = (0..n).map(|k| 0.7 * sp[k] + 0.3 * sp[k.saturating_sub(1)] + 0.01 * noise[k]).collect();
        let w: Vec<f64> = (0..n).map(|k| (k as f64 / 7.0).sin()).collect();
        let r = [0..n];
        let (_, with, rows) = Criterion::new(&y, Some(&sp), &r, false, false).best_delay(&w, 1..=3).unwrap();
        let (_, without, _) = Criterion::new(&y, None, &r, false, false).best_delay(&w, 1..=3).unwrap();
        assert!(with / (rows as f64) < 4.0 * 1e-4, "{}", with / rows as f64);
        assert!(without > 100.0 * with, "{without} against {with}");
    }

    /// The sparse path (prefix sums of pv's columns, the input's changes)
    /// and the all-delays path give the row-by-row sums' fit: a sticky
    /// valve's position over three stretches with NaN between them, at every
    /// delay, a held input that changes at a stretch's first samples, and a
    /// set point that moves in steps (one reading missing).
    #[test]
    fn sparse_path_matches_the_dense_sums() {
        let n = 2400;
        let noise = crate::testing::noise(n, 8);
        let mut valve = crate::sim::stiction::Stiction::new(3.0, 1.0, 50.0);
        let mut w = vec![f64::NAN; n];
        let mut y = vec![f64::NAN; n];
        let stretches = [3..700, 760..1500, 1530..n];
        let mut x = 50.0;
        for r in &stretches {
            for k in r.clone() {
                let op = 50.0 + 6.0 * (k as f64 / 40.0).sin() + 0.3 * noise[k];
                w[k] = valve.step(op);
                x = 0.9 * x + 0.1 * w[k.saturating_sub(2).max(r.start)];
                y[k] = x + 0.05 * noise[(k + 7) % n];
            }
        }
        // A change at the first samples of a stretch.
        w[761] += 0.5;
        let mut sp: Vec<f64> = (0..n).map(|k| 50.0 + ((k / 97) % 3) as f64).collect();
        sp[1000] = f64::NAN;
        for k in 1..n {
            y[k] += 0.3 * (sp[k] - 50.0).max(0.0) * (k % 2) as f64;
        }
        let c = Criterion::new(&y, Some(&sp), &stretches, true, true);
        let changes = c.changes(&w).expect("a sticky valve changes rarely");
        assert!(changes.iter().map(Vec::len).sum::<usize>() > 20);
        for d in 1..=8 {
            let (dense, rows) = c.plain(&w, d).unwrap();
            let (sparse, rows_s) = c.rss(&w, &changes, d).unwrap();
            assert_eq!(rows, rows_s);
            assert!(((sparse - dense) / dense).abs() < 1e-9, "d {d}: sparse {sparse} dense {dense}");
        }
        // An input that moves every sample takes the prefix-sum path, with
        // the dense sums' fit at every delay.
        let moving: Vec<f64> =
            (0..n).map(|k| if w[k].is_nan() { f64::NAN } else { 50.0 + 6.0 * (k as f64 / 40.0).sin() + 0.3 * noise[k] }).collect();
        assert!(c.changes(&moving).is_none());
        let delays: Vec<usize> = (1..=10).collect();
        for (&d, fit) in delays.iter().zip(c.dense(&moving, &delays)) {
            let (dense, rows) = c.plain(&moving, d).unwrap();
            let (prefix, rows_p) = fit.unwrap();
            assert_eq!(rows, rows_p);
            assert!(((prefix - dense) / dense).abs() < 1e-9, "d {d}: prefix sums {prefix} dense {dense}");
        }
        let (d, _, _) = c.best_delay(&moving, 1..=10).unwrap();
        assert!((1..=10).contains(&d));
    }
}
