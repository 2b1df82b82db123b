//! Output-error fits of op (or the valve position) to pv over the usable
//! stretches of a record: the linear part of the Hammerstein model and the
//! linear comparator it is judged against.
//!
//! # Model
//!
//! For an input w (op in % of travel, or the stiction model's valve
//! position) and a pole a = e^{−1/τ}, τ in samples, and a delay d ≥ 0:
//!
//!   z = w (self-regulating) or z(k) = Σ_{i≤k} (w(i) − w̄) (integrating)
//!   f₀(k) = a f₀(k−1) + (1 − a) z(k − d)
//!   f₁(k) = a f₁(k−1) + f₀(k−1) − a f₀(k)      (second Laguerre function)
//!   ŷ = b₀ f₀ + b₁ f₁ + S c
//!
//! S is the slow basis of each stretch: an offset, a line and, from
//! `BOW_SAMPLES` samples on, the half-cosine of the stretch's own length,
//! so drifts slower than the record do not count as model error for either
//! model (Jelali 2008 fits an offset; integrating loops also need the load's
//! ramp). Nothing faster: a stick-slip cycle of a third of the record would
//! otherwise be absorbed by the basis instead of explained by the valve. The two Laguerre
//! functions give a double pole at a with a free zero: flexible enough that
//! a missing lag is not mistaken for a deadband (the failure of a
//! first-order comparator: research notes §3.8). The residual sum of squares
//! is the projected one,
//!
//!   RSS = ‖P y‖² − (FᵀP y)ᵀ (FᵀP F)⁻¹ (FᵀP y),   P = I − S Sᵀ (S orthonormal),
//!
//! so each candidate (a, d) costs one pass over the samples (the filters and
//! the inner products) and a 2 × 2 solve in closed form. The filters restart
//! at each stretch in the steady state of its first input value.
//!
//! # References
//! B. Wahlberg, "System identification using Laguerre models", IEEE TAC 36
//! (1991) 551–562. M. Jelali, "Estimation of valve stiction in control loops
//! using separable least-squares and global search algorithms", J. Process
//! Control 18 (2008) 632–642.

use std::ops::Range;

use faer::Mat;

/// Stretches this long get the half-cosine in their slow basis.
pub(crate) const BOW_SAMPLES: usize = 300;

/// Process family of the linear part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Family {
    /// Self-regulating: pv settles after a step in the valve.
    SelfRegulating,
    /// Integrating: pv ramps after a step (levels).
    Integrating,
}

/// One stretch's data and its orthonormal slow basis.
pub(crate) struct StretchDesign {
    pub range: Range<usize>,
    /// pv over the stretch.
    y: Vec<f64>,
    /// Orthonormal columns (offset, line, cosines), each contiguous, and
    /// their prefix sums (`cum[j][t]` = Σ_{i<t} column j at i).
    cols: Vec<Vec<f64>>,
    cum: Vec<Vec<f64>>,
    /// Prefix sums of y.
    ycum: Vec<f64>,
    /// Sᵀy.
    sty: Vec<f64>,
    /// ‖P y‖².
    yperp: f64,
}

/// The stretches a fit runs over.
pub(crate) struct Design {
    pub stretches: Vec<StretchDesign>,
}

impl Design {
    /// The design for `y` over `ranges` (each at least 8 samples long).
    pub fn new(y: &[f64], ranges: &[Range<usize>]) -> Design {
        let stretches: Vec<StretchDesign> = ranges.iter().map(|r| StretchDesign::new(&y[r.clone()], r.clone())).collect();
        Design { stretches }
    }

    /// ‖P y‖² summed over stretches: the RSS of the slow basis alone.
    pub fn rss_slow(&self) -> f64 {
        self.stretches.iter().map(|s| s.yperp).sum()
    }
}

impl StretchDesign {
    /// ‖y‖² of the stretch.
    pub fn y_energy(&self) -> f64 {
        dot(&self.y, &self.y)
    }

    fn new(y: &[f64], range: Range<usize>) -> StretchDesign {
        let n = y.len();
        let m = usize::from(n >= BOW_SAMPLES);
        let t0 = (n as f64 - 1.0) / 2.0;
        let mut cols: Vec<Vec<f64>> = vec![vec![1.0; n], (0..n).map(|t| t as f64 - t0).collect()];
        for k in 2..2 + m {
            cols.push((0..n).map(|t| (std::f64::consts::PI * k as f64 * (t as f64 + 0.5) / n as f64).cos()).collect());
        }
        let cols = orthonormal(&cols);
        let sty: Vec<f64> = cols.iter().map(|c| dot(c, y)).collect();
        let yperp = (dot(y, y) - sty.iter().map(|v| v * v).sum::<f64>()).max(0.0);
        let cum = cols.iter().map(|c| prefix(c)).collect();
        StretchDesign { range, y: y.to_vec(), cols, cum, ycum: prefix(y), sty, yperp }
    }
}

/// Orthonormal columns spanning `cols` (faer's QR); columns that add
/// nothing (rank deficiency) are dropped.
fn orthonormal(cols: &[Vec<f64>]) -> Vec<Vec<f64>> {
    let n = cols[0].len();
    let a = Mat::from_fn(n, cols.len(), |i, j| cols[j][i]);
    let qr = a.qr();
    let q = qr.compute_thin_Q();
    let r = qr.thin_R();
    let big = (0..cols.len()).map(|j| r[(j, j)].abs()).fold(0.0f64, f64::max);
    (0..cols.len()).filter(|&j| r[(j, j)].abs() > 1e-9 * big).map(|j| (0..n).map(|i| q[(i, j)]).collect()).collect()
}

/// Σ_{i<t} x(i) for t = 0 … n.
fn prefix(x: &[f64]) -> Vec<f64> {
    let mut acc = 0.0;
    std::iter::once(0.0)
        .chain(x.iter().map(|v| {
            acc += v;
            acc
        }))
        .collect()
}

pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// A candidate linear part: pole, delay, family.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Dynamics {
    /// Time constant τ, samples (a = e^{−1/τ}).
    pub tau: f64,
    /// Delay d, samples.
    pub delay: usize,
    pub family: Family,
}

/// The grid of time constants (samples) the fits search.
pub(crate) const TAU_GRID: [f64; 11] = [0.25, 0.6, 1.2, 2.5, 5.0, 10.0, 20.0, 40.0, 80.0, 160.0, 320.0];
/// The grid of delays (samples). At least one: op(k) is computed from pv(k)
/// in the same scan, so a zero delay would fit the controller's
/// proportional kick (pv explained by the op it caused) instead of the
/// process.
pub(crate) const DELAY_GRID: [usize; 9] = [1, 2, 3, 4, 6, 8, 12, 16, 24];

/// Result of one evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Eval {
    pub rss: f64,
    /// Static gain b₀ + b₁ (pv units per input unit; per unit per sample for
    /// integrating models).
    pub gain: f64,
}

/// Scratch buffers reused across evaluations.
#[derive(Default)]
pub(crate) struct Scratch {
    z: Vec<f64>,
    c0: Vec<f64>,
    c1: Vec<f64>,
}

/// [`gram`] at every delay of `delays` (τ and the family from `dy`, its
/// delay ignored) from one pass of the filters. The filters start in the
/// steady state of the first input, so at delay d they hold it for d
/// samples and are then the delay-0 filters shifted by d: the filters'
/// own products are prefix sums of the delay-0 ones, and the products
/// with y and the basis one contiguous dot product each.
fn gram_delays(s: &StretchDesign, w: &[f64], dy: Dynamics, delays: &[usize], scratch: &mut Scratch) -> Vec<[f64; 5]> {
    let n = w.len();
    let Scratch { z, c0, c1, .. } = scratch;
    input(w, dy.family, z);
    let a = (-1.0 / dy.tau).exp();
    let z0 = z[0];
    let (mut p0, mut p1) = (z0, z0);
    c0.clear();
    c1.clear();
    // Prefix sums of c0², c0c1 and c1².
    let mut own = Vec::with_capacity(n + 1);
    let mut acc = [0.0f64; 3];
    own.push(acc);
    for &zin in z.iter() {
        let f0 = a * p0 + (1.0 - a) * zin;
        let f1 = a * p1 + p0 - a * f0;
        p0 = f0;
        p1 = f1;
        c0.push(f0);
        c1.push(f1);
        acc[0] += f0 * f0;
        acc[1] += f0 * f1;
        acc[2] += f1 * f1;
        own.push(acc);
    }
    delays
        .iter()
        .map(|&d| {
            // Samples before the filters start (held at z0), and after.
            let pre = d.min(n);
            let len = n - pre;
            let held = pre as f64 * z0 * z0;
            let o = own[len];
            let (y_pre, y_post) = (s.ycum[pre], &s.y[pre..]);
            let mut g = [held + o[0], held + o[1], held + o[2], z0 * y_pre + dot(&c0[..len], y_post), z0 * y_pre + dot(&c1[..len], y_post)];
            for j in 0..s.cols.len() {
                let col = &s.cols[j][pre..];
                let q0 = z0 * s.cum[j][pre] + dot(&c0[..len], col);
                let q1 = z0 * s.cum[j][pre] + dot(&c1[..len], col);
                let cy = s.sty[j];
                g[0] -= q0 * q0;
                g[1] -= q0 * q1;
                g[2] -= q1 * q1;
                g[3] -= q0 * cy;
                g[4] -= q1 * cy;
            }
            g
        })
        .collect()
}

/// The filters' input: w itself (self-regulating) or its running sum about
/// its mean (integrating).
fn input(w: &[f64], family: Family, z: &mut Vec<f64>) {
    z.clear();
    match family {
        Family::SelfRegulating => z.extend_from_slice(w),
        Family::Integrating => {
            let mean = w.iter().sum::<f64>() / w.len() as f64;
            let mut acc = 0.0;
            z.extend(w.iter().map(|v| {
                acc += v - mean;
                acc
            }));
        }
    }
}

/// The projected normal equations of one stretch for input `w` at one
/// delay: the Laguerre filters and every inner product in one pass, the
/// reference of [`gram_delays`].
#[cfg(test)]
fn gram(s: &StretchDesign, w: &[f64], dy: Dynamics, scratch: &mut Scratch) -> [f64; 5] {
    let n = w.len();
    let z = &mut scratch.z;
    input(w, dy.family, z);
    let a = (-1.0 / dy.tau).exp();
    let m = s.cols.len();
    let mut proj = vec![0.0; 2 * m];
    let (mut g00, mut g01, mut g11, mut g0y, mut g1y) = (0.0, 0.0, 0.0, 0.0, 0.0);
    let z0 = z[0];
    let (mut p0, mut p1) = (z0, z0);
    for k in 0..n {
        let zin = if k >= dy.delay { z[k - dy.delay] } else { z0 };
        let c0 = a * p0 + (1.0 - a) * zin;
        let c1 = a * p1 + p0 - a * c0;
        p0 = c0;
        p1 = c1;
        let y = s.y[k];
        g00 += c0 * c0;
        g01 += c0 * c1;
        g11 += c1 * c1;
        g0y += c0 * y;
        g1y += c1 * y;
        for (j, col) in s.cols.iter().enumerate() {
            proj[j] += col[k] * c0;
            proj[m + j] += col[k] * c1;
        }
    }
    let mut g = [g00, g01, g11, g0y, g1y];
    for (j, &cy) in s.sty.iter().enumerate() {
        let (q0, q1) = (proj[j], proj[m + j]);
        g[0] -= q0 * q0;
        g[1] -= q0 * q1;
        g[2] -= q1 * q1;
        g[3] -= q0 * cy;
        g[4] -= q1 * cy;
    }
    g
}

/// RSS of the best (b₀, b₁, c) for input `w` (full record length, indexed
/// by the stretches' ranges) through `dy`: the reference of [`best`]'s
/// all-delays pass.
#[cfg(test)]
pub(crate) fn evaluate(design: &Design, w: &[f64], dy: Dynamics, scratch: &mut Scratch) -> Eval {
    let mut g = [0.0f64; 5];
    for s in &design.stretches {
        let gs = gram(s, &w[s.range.clone()], dy, scratch);
        for (a, b) in g.iter_mut().zip(gs) {
            *a += b;
        }
    }
    eval(design, g)
}

fn eval(design: &Design, g: [f64; 5]) -> Eval {
    let (b0, b1) = solve2(g);
    let rss = (design.rss_slow() - (b0 * g[3] + b1 * g[4])).max(0.0);
    Eval { rss, gain: b0 + b1 }
}

/// The fitted output ŷ over each stretch (for drawing and residuals).
pub(crate) fn fitted(design: &Design, w: &[f64], dy: Dynamics, out: &mut [f64]) {
    let mut scratch = Scratch::default();
    let mut g = [0.0f64; 5];
    let mut per: Vec<(Vec<f64>, Vec<f64>)> = Vec::new();
    for s in &design.stretches {
        let gs = gram_delays(s, &w[s.range.clone()], dy, &[dy.delay], &mut scratch);
        for (a, b) in g.iter_mut().zip(gs[0]) {
            *a += b;
        }
        // The filters at the delay: held at the first input, then the
        // delay-0 filters shifted.
        let z0 = scratch.z[0];
        let shifted = |c: &[f64]| -> Vec<f64> { (0..c.len()).map(|k| if k >= dy.delay { c[k - dy.delay] } else { z0 }).collect() };
        per.push((shifted(&scratch.c0), shifted(&scratch.c1)));
    }
    let (b0, b1) = solve2(g);
    for (s, (f0, f1)) in design.stretches.iter().zip(per) {
        let r: Vec<f64> = s.y.iter().zip(f0.iter().zip(&f1)).map(|(y, (a, b))| y - b0 * a - b1 * b).collect();
        // The slow part is the projection of the rest onto the basis.
        let c: Vec<f64> = s.cols.iter().map(|col| dot(col, &r)).collect();
        for (t, k) in s.range.clone().enumerate() {
            let slow: f64 = s.cols.iter().zip(&c).map(|(col, cj)| col[t] * cj).sum();
            out[k] = b0 * f0[t] + b1 * f1[t] + slow;
        }
    }
}

/// (b₀, b₁) from the projected normal equations [[g0, g1], [g1, g2]] b = [g3, g4];
/// a (near) singular pair falls back to the one regressor f₀. Two unknowns
/// in closed form: this runs for every candidate of the grid searches.
fn solve2(g: [f64; 5]) -> (f64, f64) {
    let det = g[0] * g[2] - g[1] * g[1];
    if det > 1e-10 * g[0] * g[2] && det.is_finite() {
        ((g[2] * g[3] - g[1] * g[4]) / det, (g[0] * g[4] - g[1] * g[3]) / det)
    } else if g[0] > 0.0 {
        (g[3] / g[0], 0.0)
    } else {
        (0.0, 0.0)
    }
}

/// The best linear part of `family` over the grids (τ ≤ `max_tau`, d ≤
/// `max_delay`), and every evaluation's RSS.
pub(crate) fn best(design: &Design, w: &[f64], family: Family, max_tau: f64, max_delay: usize) -> (Dynamics, Eval) {
    use rayon::prelude::*;
    let delays: Vec<usize> = DELAY_GRID.iter().copied().filter(|&d| d <= max_delay.max(DELAY_GRID[0])).collect();
    let taus: Vec<f64> = TAU_GRID.iter().copied().filter(|&t| t <= max_tau.max(TAU_GRID[0])).collect();
    // Each τ's Grams on its own (in parallel), then the best in grid order,
    // as a serial pass would pick it.
    let evals: Vec<Vec<Eval>> = taus
        .par_iter()
        .map_init(Scratch::default, |scratch, &tau| {
            let dy = Dynamics { tau, delay: 0, family };
            let mut sums = vec![[0.0f64; 5]; delays.len()];
            for s in &design.stretches {
                for (acc, g) in sums.iter_mut().zip(gram_delays(s, &w[s.range.clone()], dy, &delays, scratch)) {
                    for (a, b) in acc.iter_mut().zip(g) {
                        *a += b;
                    }
                }
            }
            sums.into_iter().map(|g| eval(design, g)).collect()
        })
        .collect();
    let mut best: Option<(Dynamics, Eval)> = None;
    for (&tau, es) in taus.iter().zip(evals) {
        for (&delay, e) in delays.iter().zip(es) {
            if best.is_none_or(|b| e.rss < b.1.rss) {
                best = Some((Dynamics { tau, delay, family }, e));
            }
        }
    }
    best.expect("the grids are not empty")
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A first-order process with delay 2, τ = 5, gain 0.4, driven by a
    /// random staircase: the fit finds it and the RSS is the noise.
    #[test]
    fn finds_a_first_order_process() {
        let n = 1500;
        let mut rng = crate::sim::signal::rng(3);
        let u = crate::sim::signal::held_binary(&mut rng, n, 15, 5.0);
        let noise = crate::testing::noise(n, 4);
        let a = (-1.0f64 / 5.0).exp();
        let mut y = vec![0.0; n];
        let mut x = 0.4 * u[0];
        for k in 0..n {
            x = a * x + (1.0 - a) * 0.4 * if k >= 2 { u[k - 2] } else { u[0] };
            y[k] = 3.0 + x + 0.01 * noise[k];
        }
        let design = Design::new(&y, &[0..n]);
        let (dy, e) = best(&design, &u, Family::SelfRegulating, 320.0, 24);
        assert_eq!(dy.delay, 2, "{dy:?}");
        assert!(DELAY_GRID[0] >= 1);
        assert_eq!(dy.tau, 5.0, "{dy:?}");
        assert!((e.gain - 0.4).abs() < 0.01, "{e:?}");
        assert!(e.rss / (n as f64) < 2.0 * 1e-4, "{e:?}");
        let mut out = vec![0.0; n];
        fitted(&design, &u, dy, &mut out);
        let rss: f64 = y.iter().zip(&out).map(|(a, b)| (a - b).powi(2)).sum();
        assert!((rss - e.rss).abs() < 1e-6 * (1.0 + e.rss), "{rss} vs {}", e.rss);
    }

    /// The all-delays pass gives each delay's one-pass Gram, for both
    /// families, over two stretches, with delays longer than a stretch.
    #[test]
    fn all_delays_match_one_delay_at_a_time() {
        let n = 900;
        let mut rng = crate::sim::signal::rng(11);
        let u = crate::sim::signal::held_binary(&mut rng, n, 9, 3.0);
        let noise = crate::testing::noise(n, 12);
        let y: Vec<f64> = (0..n).map(|k| 0.3 * u[k.saturating_sub(3)] + 0.1 * noise[k] + 0.001 * k as f64).collect();
        let design = Design::new(&y, &[0..20, 30..n]);
        let mut scratch = Scratch::default();
        for family in [Family::SelfRegulating, Family::Integrating] {
            for tau in [0.25, 5.0, 80.0] {
                let delays = [1, 4, 24, 30];
                for s in &design.stretches {
                    let w = &u[s.range.clone()];
                    let all = gram_delays(s, w, Dynamics { tau, delay: 0, family }, &delays, &mut scratch);
                    for (&delay, g) in delays.iter().zip(all) {
                        let one = gram(s, w, Dynamics { tau, delay, family }, &mut scratch);
                        for (a, b) in g.iter().zip(one) {
                            assert!((a - b).abs() <= 1e-9 * (1.0 + b.abs()), "{family:?} τ {tau} d {delay}: {a} against {b}");
                        }
                    }
                }
            }
        }
        let (dy, e) = best(&design, &u, Family::SelfRegulating, 320.0, 24);
        let one = evaluate(&design, &u, dy, &mut scratch);
        assert_eq!(dy.delay, 3, "{dy:?}");
        assert!((e.rss - one.rss).abs() <= 1e-9 * one.rss, "{e:?} {one:?}");
    }

    #[test]
    fn integrating_family_fits_a_level() {
        let n = 1200;
        let mut rng = crate::sim::signal::rng(5);
        let u = crate::sim::signal::held_binary(&mut rng, n, 40, 2.0);
        let mut y = vec![0.0; n];
        let mut level = 50.0;
        for k in 0..n {
            level += 0.05 * if k >= 1 { u[k - 1] } else { u[0] };
            y[k] = level;
        }
        let design = Design::new(&y, &[0..600, 600..n]);
        let (_, int) = best(&design, &u, Family::Integrating, 320.0, 24);
        let (_, sr) = best(&design, &u, Family::SelfRegulating, 320.0, 24);
        assert!(int.rss < 1e-2 * sr.rss, "int {int:?} sr {sr:?}");
    }
}
