//! The benchmark's ceiling: how well *any* stiction test could do on a
//! simulated loop of [`super::stiction_bench`].
//!
//! An oracle that knows everything the simulator drew except whether the
//! valve sticks — the process and its dead time, the controller's every
//! move (op at each simulation step, from the start of the burn-in), the
//! external push, the sensor's drift, the load's and the noise's laws, and
//! the sticky valve's S and J — decides between the two hypotheses with the
//! exact likelihood ratio (Neyman–Pearson): the valve follows op, or it is
//! the sticky valve driven by op. Given op, each hypothesis fixes the valve
//! position and so the process's deterministic response; what is left of
//! the measurement is the load (a first-order autoregression at the logged
//! rate, through the process's lag and integrator where it integrates) plus
//! white noise, a linear Gaussian state-space model whose likelihood the
//! Kalman filter gives exactly.
//!
//! The oracle reads every measurement the controller saw (at every
//! simulation step, before the historian's quantisation, compression and
//! spikes): more than any record holds. The controller's moves carry the
//! unlogged measurements, so the exact likelihood of the logged record
//! given op would need them anyway. Knowing more cannot make the Bayes
//! decision worse, so the oracle's balanced accuracy bounds that of every
//! method reading the logged record: a floor above it cannot be met.
//! `cargo run --release --example stiction_oracle` runs it over the
//! benchmark's sticky cases and their free twins (docs/stiction.md).

use super::stiction_bench::{Case, Plant, Trace, Valve, ValveSim, simulate_traced};

/// The oracle's ratios on a sticky case and on its free twin (the same
/// loop, seed, noise and confounders with a linear valve): the sticky
/// record should score above 0, the twin at or below.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TwinRatios {
    /// (sticky, twin), reading every measurement the controller saw.
    pub all: (f64, f64),
    /// (sticky, twin), reading the logged snapshots only.
    pub logged: (f64, f64),
}

/// A sticky case and its free twin, simulated once and judged under any
/// sticky hypothesis.
pub struct Twins<'a> {
    case: &'a Case,
    free: Case,
    sticky: Trace,
    twin: Trace,
}

impl<'a> Twins<'a> {
    /// Simulates the sticky case `case` and its free twin.
    pub fn simulate(case: &'a Case) -> Twins<'a> {
        let free = case.free_twin();
        let (_, sticky) = simulate_traced(case, true);
        let (_, twin) = simulate_traced(&free, true);
        Twins { case, free, sticky, twin }
    }

    /// ([`log_likelihood_ratio`] on the sticky record, on the twin) with
    /// `valve` as the sticky hypothesis.
    pub fn ratios(&self, valve: Valve, logged_only: bool) -> (f64, f64) {
        (
            log_likelihood_ratio(self.case, valve, &self.sticky, logged_only),
            log_likelihood_ratio(&self.free, valve, &self.twin, logged_only),
        )
    }
}

/// Simulates the sticky case `c` and its free twin and judges both under
/// the case's own valve.
pub fn twin_ratios(c: &Case) -> TwinRatios {
    let t = Twins::simulate(c);
    TwinRatios { all: t.ratios(c.valve, false), logged: t.ratios(c.valve, true) }
}

/// The oracle's log likelihood ratio, ln p(meas | sticky) − ln p(meas |
/// free), of the measurements in `tr` (a simulation of `c`, sticky or not),
/// the sticky hypothesis being `valve` (the sticky case's valve; for its
/// free twin, the valve it would have had). With `logged_only`, only the
/// measurements the historian snapshots (one per logged sample) are read:
/// exact where the controller runs once per sample, an approximation
/// otherwise (op then carries the unlogged measurements).
pub fn log_likelihood_ratio(c: &Case, valve: Valve, tr: &Trace, logged_only: bool) -> f64 {
    let m = c.substeps.max(1);
    let n = tr.op.len();
    // Each hypothesis's residual: the measurement less the deterministic
    // response to its valve position.
    let residual = |v: Valve| -> Vec<f64> {
        let mut plant = Plant::new(c, tr.op0);
        let mut valve = ValveSim::new(v, tr.op0);
        (0..n)
            .map(|t| {
                let y = plant.output(tr.ext[t]);
                plant.push(valve.step(tr.op[t]));
                tr.meas[t] - tr.drift[t] - y
            })
            .collect()
    };
    let (r1, r0) = (residual(valve), residual(Valve::Linear));
    // The load's state z = (load L, its lag X, its integral Y); the
    // measurement reads k·L (self-regulating) or Y (integrating).
    let h = 1.0 / m as f64;
    let a1 = (-h / c.tau1.max(1e-3)).exp();
    let phi = (-1.0 / c.load_time).exp();
    let q = c.load * c.load * (1.0 - phi * phi);
    let sigma2 = (c.noise * c.unit()).powi(2);
    let obs = if c.integrating { [0.0, 0.0, 1.0] } else { [c.gain, 0.0, 0.0] };
    // One step of the load's part of the process: X ← a1 X + (1 − a1) L,
    // Y ← Y + h k X.
    let hk = h * c.gain;
    let f = [[1.0, 0.0, 0.0], [1.0 - a1, a1, 0.0], [hk * (1.0 - a1), hk * a1, 1.0]];
    let mut p = [[0.0f64; 3]; 3];
    let (mut z1, mut z0) = ([0.0f64; 3], [0.0f64; 3]);
    let mut llr = 0.0;
    for t in 0..n {
        if t % m == 0 {
            // The load's new draw (before the step's process move).
            z1[0] *= phi;
            z0[0] *= phi;
            for row in &mut p {
                row[0] *= phi;
            }
            for x in &mut p[0] {
                *x *= phi;
            }
            p[0][0] += q;
        }
        if c.integrating {
            z1 = mat_vec(&f, &z1);
            z0 = mat_vec(&f, &z0);
            p = mat_mul(&mat_mul(&f, &p), &transpose(&f));
        }
        let seen = t >= tr.start && !tr.frozen[t] && (!logged_only || t % m == m - 1);
        if !seen {
            continue;
        }
        let ph = mat_vec(&p, &obs);
        let s = dot(&obs, &ph) + sigma2;
        let (nu1, nu0) = (r1[t] - dot(&obs, &z1), r0[t] - dot(&obs, &z0));
        llr += (nu0 * nu0 - nu1 * nu1) / (2.0 * s);
        for i in 0..3 {
            let k = ph[i] / s;
            z1[i] += k * nu1;
            z0[i] += k * nu0;
        }
        for i in 0..3 {
            for j in 0..3 {
                p[i][j] -= ph[i] * ph[j] / s;
            }
        }
    }
    llr
}

fn dot(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

fn mat_vec(a: &[[f64; 3]; 3], x: &[f64; 3]) -> [f64; 3] {
    [dot(&a[0], x), dot(&a[1], x), dot(&a[2], x)]
}

fn transpose(a: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
}

fn mat_mul(a: &[[f64; 3]; 3], b: &[[f64; 3]; 3]) -> [[f64; 3]; 3] {
    std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The oracle tells a plainly sticky flow valve from its free twin, and
    /// its statistic has the sign of the truth on both.
    #[test]
    fn oracle_separates_a_sticky_valve_from_its_free_twin() {
        let c = Case::example_sticky_flow(1);
        let t = Twins::simulate(&c);
        let (sticky, twin) = t.ratios(c.valve, false);
        assert!(sticky > 50.0 && twin < -50.0, "{sticky} {twin}");
        // Its own valve under the wrong label: the ratio of a free valve
        // against itself is 0.
        assert_eq!(t.ratios(Valve::Linear, true).1, 0.0);
    }
}
