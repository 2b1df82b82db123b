//! Open-loop multivariable discrete state-space systems (thesis ch. 4,
//! §4.4): the plant of the parity-space mismatch test.
//!
//! A `[[systems]]` entry of the scenario is
//!
//! ```toml
//! [[systems]]
//! name = "SYS"
//! a = [[0.6082, -0.0100], [2.2668, 0.0364]]   # n×n, row-major rows
//! b = [[0.5602, 0.0008], [1.3760, 0.3026]]    # n×l
//! c = [[1.0, 0.0], [0.0, 1.0]]                # m×n
//! inputs = [{ amplitude = 0.1, clock_s = 5.0 }, { amplitude = 0.1, clock_s = 5.0 }]
//! noise_std = [0.01, 0.02]                    # per output; omitted: none
//! changes = [{ at_s = 500.0, a = [[0.669, -0.011], [2.4935, 0.04]] }]
//! ```
//!
//! The matrices are discrete at the **log** period: the system steps once
//! per logged sample k (t = k·`period_s`), also when `sim_step_s` is finer
//! (it is not part of the closed-loop plant, so nothing needs the finer
//! step):
//!
//! y(k) = C x(k) + o(k),  x(k+1) = A x(k) + B u(k),  x(0) = 0,
//!
//! with u(k) the inputs' values at t and o(k) white Gaussian measurement
//! noise of standard deviation `noise_std`. Each input is a random binary
//! signal ±`amplitude` whose sign flips with probability ½ at every
//! `clock_s` from t = 0 (the set-point RBS of the loops, its own ChaCha8
//! stream). A change sets the matrices it gives from `at_s` on (the others
//! keep their values), so a change of A or B at sample k first shows in
//! y(k + 1), one of C in y(k). The plant file's model is the first set of
//! matrices (the nominal model).
//!
//! Tags: `<name>.u1` … `<name>.ul`, `<name>.y1` … `<name>.ym` and
//! `<name>.on` (constant 1: the status tag of the MPC application the plant
//! file describes the system as).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

use super::signal::Rbs;

/// A discrete state-space system, logged open loop (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemSpec {
    /// Name; the tags are `<name>.u<i>`, `<name>.y<i>`, `<name>.on`.
    pub name: String,
    /// Free text for the tag metadata.
    #[serde(default)]
    pub description: Option<String>,
    /// A, n×n, row-major rows, discrete at the log period; stable.
    pub a: Vec<Vec<f64>>,
    /// B, n×l.
    pub b: Vec<Vec<f64>>,
    /// C, m×n.
    pub c: Vec<Vec<f64>>,
    /// One random binary excitation per input (l of them).
    pub inputs: Vec<PrbsInput>,
    /// Standard deviation of the white measurement noise of each output
    /// (m of them). Default: no noise.
    #[serde(default)]
    pub noise_std: Vec<f64>,
    /// Changes of the plant's matrices.
    #[serde(default)]
    pub changes: Vec<SystemChange>,
    /// The stretch the plant file's model is trusted on, [from, to) in
    /// seconds from the start (its training or commissioning data, §4.2),
    /// written to the plant file as the application's `reference`.
    #[serde(default)]
    pub reference_s: Option<[f64; 2]>,
}

/// A random binary input ±`amplitude`; at every `clock_s` (from t = 0) the
/// sign flips with probability ½.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PrbsInput {
    /// Amplitude (≥ 0).
    pub amplitude: f64,
    /// Clock period, s (> 0).
    pub clock_s: f64,
}

/// From `at_s` on, the plant's matrices are the ones given (at least one).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SystemChange {
    /// Time of the change, s from the start.
    pub at_s: f64,
    /// New A (same shape; stable).
    #[serde(default)]
    pub a: Option<Vec<Vec<f64>>>,
    /// New B (same shape).
    #[serde(default)]
    pub b: Option<Vec<Vec<f64>>>,
    /// New C (same shape).
    #[serde(default)]
    pub c: Option<Vec<Vec<f64>>>,
}

impl SystemChange {
    /// The matrices it changes, `A`, `B`, `C` in that order.
    pub fn matrices(&self) -> Vec<&'static str> {
        [("A", self.a.is_some()), ("B", self.b.is_some()), ("C", self.c.is_some())].into_iter().filter(|x| x.1).map(|x| x.0).collect()
    }
}

impl SystemSpec {
    /// Number of states n.
    pub fn states(&self) -> usize {
        self.a.len()
    }

    /// Number of inputs l.
    pub fn n_inputs(&self) -> usize {
        self.b.first().map_or(0, Vec::len)
    }

    /// Number of outputs m.
    pub fn n_outputs(&self) -> usize {
        self.c.len()
    }

    /// Tag of input `i` (from 0): `<name>.u<i+1>`.
    pub fn input_tag(&self, i: usize) -> String {
        format!("{}.u{}", self.name, i + 1)
    }

    /// Tag of output `i` (from 0): `<name>.y<i+1>`.
    pub fn output_tag(&self, i: usize) -> String {
        format!("{}.y{}", self.name, i + 1)
    }

    /// The status tag, `<name>.on`.
    pub fn status_tag(&self) -> String {
        format!("{}.on", self.name)
    }

    /// Its logged tags, in the order the runner records them: inputs,
    /// outputs, status.
    pub fn tags(&self) -> Vec<String> {
        let mut out: Vec<String> = (0..self.n_inputs()).map(|i| self.input_tag(i)).collect();
        out.extend((0..self.n_outputs()).map(|i| self.output_tag(i)));
        out.push(self.status_tag());
        out
    }

    /// The changes in time order (stable: equal times keep file order).
    pub fn sorted_changes(&self) -> Vec<&SystemChange> {
        let mut v: Vec<&SystemChange> = self.changes.iter().collect();
        v.sort_by(|x, y| x.at_s.total_cmp(&y.at_s));
        v
    }

    /// Check shapes, finiteness, stability, inputs, noise and changes; `key`
    /// is the entry's key (`systems[0]`).
    ///
    /// # Errors
    /// The offending key (under `key`) and what is wrong with it.
    pub fn check(&self, key: &str) -> Result<(), (String, String)> {
        let n = self.states();
        if n == 0 {
            return Err(bad(format!("{key}.a"), "must have at least one row (one state)"));
        }
        let l = self.n_inputs();
        if l == 0 {
            return Err(bad(format!("{key}.b"), format!("must be {n}×l with l ≥ 1 (one column per input)")));
        }
        let m = self.n_outputs();
        if m == 0 {
            return Err(bad(format!("{key}.c"), format!("must be m×{n} with m ≥ 1 (one row per output)")));
        }
        check_matrix(&format!("{key}.a"), &self.a, n, n)?;
        check_matrix(&format!("{key}.b"), &self.b, n, l)?;
        check_matrix(&format!("{key}.c"), &self.c, m, n)?;
        check_stable(&format!("{key}.a"), &self.a)?;
        if self.inputs.len() != l {
            return Err(bad(format!("{key}.inputs"), format!("B has {l} columns, so give {l} inputs, not {}", self.inputs.len())));
        }
        for (i, u) in self.inputs.iter().enumerate() {
            if !(u.amplitude.is_finite() && u.amplitude >= 0.0) {
                return Err(bad(format!("{key}.inputs[{i}].amplitude"), format!("must be finite and ≥ 0, got {}", u.amplitude)));
            }
            if !(u.clock_s.is_finite() && u.clock_s > 0.0) {
                return Err(bad(format!("{key}.inputs[{i}].clock_s"), format!("must be > 0 s, got {}", u.clock_s)));
            }
        }
        if !self.noise_std.is_empty() && self.noise_std.len() != m {
            return Err(bad(
                format!("{key}.noise_std"),
                format!("C has {m} rows, so give {m} standard deviations (or none), not {}", self.noise_std.len()),
            ));
        }
        for (i, &sd) in self.noise_std.iter().enumerate() {
            if !(sd.is_finite() && sd >= 0.0) {
                return Err(bad(format!("{key}.noise_std[{i}]"), format!("must be finite and ≥ 0, got {sd}")));
            }
        }
        for (i, ch) in self.changes.iter().enumerate() {
            let k = format!("{key}.changes[{i}]");
            if !(ch.at_s.is_finite() && ch.at_s >= 0.0) {
                return Err(bad(format!("{k}.at_s"), format!("must be ≥ 0 s, got {}", ch.at_s)));
            }
            if ch.matrices().is_empty() {
                return Err(bad(&k, "changes nothing; give a, b and/or c"));
            }
            if let Some(a) = &ch.a {
                check_matrix(&format!("{k}.a"), a, n, n)?;
                check_stable(&format!("{k}.a"), a)?;
            }
            if let Some(b) = &ch.b {
                check_matrix(&format!("{k}.b"), b, n, l)?;
            }
            if let Some(c) = &ch.c {
                check_matrix(&format!("{k}.c"), c, m, n)?;
            }
        }
        Ok(())
    }
}

fn check_matrix(key: &str, x: &[Vec<f64>], rows: usize, cols: usize) -> Result<(), (String, String)> {
    if x.len() != rows || x.iter().any(|r| r.len() != cols) {
        let got: Vec<usize> = x.iter().map(Vec::len).collect();
        return Err(bad(key, format!("must be {rows}×{cols}, got {} rows of lengths {got:?}", x.len())));
    }
    for (i, r) in x.iter().enumerate() {
        if let Some(j) = r.iter().position(|v| !v.is_finite()) {
            return Err(bad(key, format!("entry [{i}][{j}] is not finite")));
        }
    }
    Ok(())
}

fn check_stable(key: &str, a: &[Vec<f64>]) -> Result<(), (String, String)> {
    let poles = crate::model::poly::state_space_poles(a).map_err(|e| bad(key, format!("eigenvalues: {e}")))?;
    let rho = crate::model::poly::max_modulus(&poles);
    if rho >= 1.0 {
        return Err(bad(key, format!("spectral radius {rho:.6} ≥ 1: the system is not stable; use a stable A")));
    }
    Ok(())
}

/// (key, detail) of a bad value.
fn bad(key: impl Into<String>, detail: impl std::fmt::Display) -> (String, String) {
    (key.into(), detail.to_string())
}

fn mat_vec(m: &[Vec<f64>], x: &[f64]) -> Vec<f64> {
    m.iter().map(|r| r.iter().zip(x).map(|(a, b)| a * b).sum()).collect()
}

/// What a run of one system gives.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct SystemRun {
    /// One column per tag of [`SystemSpec::tags`] (inputs, outputs, status),
    /// one value per logged sample, unrounded.
    pub columns: Vec<Vec<f64>>,
    /// Per output, STD of the noise / STD of the noise-free output over the
    /// log, % (§4.4); `None` when the noise-free output is constant.
    pub nsr_pct: Vec<Option<f64>>,
}

/// Simulate `spec` for `samples` logged samples `period_s` apart. Input i
/// uses ChaCha8 stream `input_stream + i` of `seed`, the noise of output i
/// stream `noise_stream + i`.
pub(crate) fn simulate(spec: &SystemSpec, seed: u64, input_stream: u64, noise_stream: u64, samples: usize, period_s: f64) -> SystemRun {
    let (n, l, m) = (spec.states(), spec.n_inputs(), spec.n_outputs());
    let mut inputs: Vec<Rbs> =
        spec.inputs.iter().enumerate().map(|(i, u)| Rbs::new(u.amplitude, u.clock_s, 0.0, None, seed, input_stream + i as u64)).collect();
    let mut noise: Vec<ChaCha8Rng> = (0..m)
        .map(|i| {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(noise_stream + i as u64);
            rng
        })
        .collect();
    let sd: Vec<f64> = (0..m).map(|i| spec.noise_std.get(i).copied().unwrap_or(0.0)).collect();
    let changes = spec.sorted_changes();
    let (mut a, mut b, mut c) = (&spec.a, &spec.b, &spec.c);
    let mut next = 0;
    let mut x = vec![0.0; n];
    let mut columns = vec![Vec::with_capacity(samples); l + m + 1];
    let mut clean = vec![Vec::with_capacity(samples); m];
    let mut noises = vec![Vec::with_capacity(samples); m];
    for k in 0..samples {
        let t = k as f64 * period_s;
        while next < changes.len() && changes[next].at_s <= t + 1e-9 {
            let ch = changes[next];
            a = ch.a.as_ref().unwrap_or(a);
            b = ch.b.as_ref().unwrap_or(b);
            c = ch.c.as_ref().unwrap_or(c);
            next += 1;
        }
        let u: Vec<f64> = inputs.iter_mut().map(|r| r.value(t)).collect();
        let y0 = mat_vec(c, &x);
        for i in 0..m {
            let e: f64 = StandardNormal.sample(&mut noise[i]);
            let o = sd[i] * e;
            columns[l + i].push(y0[i] + o);
            clean[i].push(y0[i]);
            noises[i].push(o);
        }
        for (i, &v) in u.iter().enumerate() {
            columns[i].push(v);
        }
        columns[l + m].push(1.0);
        let ax = mat_vec(a, &x);
        let bu = mat_vec(b, &u);
        x = ax.iter().zip(&bu).map(|(p, q)| p + q).collect();
    }
    let nsr_pct = (0..m)
        .map(|i| {
            let s0 = std(&clean[i]);
            (s0 > 0.0).then(|| 100.0 * std(&noises[i]) / s0)
        })
        .collect();
    SystemRun { columns, nsr_pct }
}

/// Sample standard deviation (n − 1).
fn std(x: &[f64]) -> f64 {
    let n = x.len() as f64;
    if x.len() < 2 {
        return 0.0;
    }
    let mean = x.iter().sum::<f64>() / n;
    (x.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}
