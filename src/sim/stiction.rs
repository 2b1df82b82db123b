//! Control-valve stiction: the two-parameter data-driven model of Choudhury,
//! Thornhill & Shah (2005), the model the thesis uses to simulate a sticky
//! valve (§5.6.2; stiction as a root cause of plant-wide oscillation, §3.2.1).
//!
//! Parameters, both in % of valve travel:
//! - **S** = deadband + stickband: how far the input must travel after a
//!   reversal before a stuck valve moves again;
//! - **J** = slip jump: the jump of the output when it breaks free; it is
//!   also the travel needed to break free when the input keeps its
//!   direction after the valve stopped.
//!
//! Algorithm (per sample; x is the input clamped to 0–100 %, v = x(k) − x(k−1)):
//! 1. A moving valve *sticks* when v = 0 or v changes sign; the stick point
//!    is x_ss = x(k−1) and the output holds.
//! 2. A stuck valve *slips* when |x − x_ss| > S with x on the other side of
//!    x_ss from the direction it was moving before it stuck (a reversal), or
//!    |x − x_ss| > J on the same side (continuing in the same direction).
//! 3. While moving, y = x − sign(v)·(S − J)/2, clamped to 0–100 %.
//!
//! So on a slow triangle the output lags the input by (S − J)/2, holds for S
//! of input travel at every reversal, and then jumps by J. The valve starts
//! at rest with y = x; the first break-away then needs S in either direction.
//! Whether the model sticks much in closed loop depends on S and J relative
//! to the controller's typical move per sample (errata, §5.6.2).
//!
//! ```
//! use forensics::sim::stiction::Stiction;
//! let mut v = Stiction::new(3.0, 1.0, 50.0);
//! assert_eq!(v.step(52.0), 50.0); // within S of the rest point: stuck
//! assert_eq!(v.step(53.5), 52.5); // broke free: 53.5 − (3 − 1)/2
//! ```
//!
//! # References
//! M. A. A. S. Choudhury, N. F. Thornhill, S. L. Shah, "Modelling valve
//! stiction", Control Engineering Practice 13 (2005) 641–658.

/// A valve with stiction (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Stiction {
    s: f64,
    j: f64,
    active: bool,
    y: f64,
    x_prev: f64,
    stuck: bool,
    x_ss: f64,
    /// Direction of motion before the valve stuck (−1, 0, +1).
    d_stick: f64,
    /// Direction of the current (or last) motion.
    d_move: f64,
    /// The displacement the first break-away needs (S from rest; a fit
    /// that starts mid-record does not know where the valve stuck).
    first: Option<f64>,
}

impl Stiction {
    /// A sticky valve at rest at position `x0` (%).
    ///
    /// # Panics
    /// If S or J is negative or not finite.
    #[track_caller]
    pub fn new(s: f64, j: f64, x0: f64) -> Stiction {
        assert!(s.is_finite() && s >= 0.0 && j.is_finite() && j >= 0.0, "S and J must be ≥ 0");
        let x0 = x0.clamp(0.0, 100.0);
        Stiction { s, j, active: true, y: x0, x_prev: x0, stuck: true, x_ss: x0, d_stick: 0.0, d_move: 0.0, first: None }
    }

    /// A valve stuck at `x0` whose first break-away needs a displacement of
    /// `first` in either direction (then S or J as usual): for a record that
    /// starts mid-operation, where the valve stuck somewhere between
    /// x0 − S and x0 + S, `first` = S/2 is the middle of that ignorance.
    pub fn mid_record(s: f64, j: f64, x0: f64, first: f64) -> Stiction {
        let mut v = Stiction::new(s, j, x0);
        v.first = Some(first.clamp(0.0, s));
        v
    }

    /// A valve that passes its input through (clamped) until
    /// [`Stiction::activate`] is called.
    pub fn inactive(s: f64, j: f64, x0: f64) -> Stiction {
        let mut v = Stiction::new(s, j, x0);
        v.active = false;
        v.stuck = false;
        v
    }

    /// Start sticking now, at the current position (stiction onset).
    pub fn activate(&mut self) {
        if !self.active {
            self.active = true;
            self.stuck = true;
            self.x_ss = self.x_prev;
            self.d_stick = self.d_move;
        }
    }

    /// Deadband plus stickband S, %.
    pub fn s(&self) -> f64 {
        self.s
    }

    /// Slip jump J, %.
    pub fn j(&self) -> f64 {
        self.j
    }

    /// Current valve position, %.
    pub fn position(&self) -> f64 {
        self.y
    }

    /// One sample: controller output in, valve position out (both %).
    pub fn step(&mut self, u: f64) -> f64 {
        let x = u.clamp(0.0, 100.0);
        let s = sign(x - self.x_prev);
        if !self.active {
            if s != 0.0 {
                self.d_move = s;
            }
            self.y = x;
            self.x_prev = x;
            return x;
        }
        if !self.stuck {
            if s == 0.0 || (self.d_move != 0.0 && s != self.d_move) {
                self.stuck = true;
                self.x_ss = self.x_prev;
                self.d_stick = self.d_move;
            } else {
                self.d_move = s;
                self.y = x - s * (self.s - self.j) / 2.0;
            }
        }
        if self.stuck {
            let disp = x - self.x_ss;
            let sd = sign(disp);
            if sd != 0.0 && disp.abs() > self.limit(sd) {
                self.first = None;
                self.stuck = false;
                self.d_move = sd;
                self.y = x - sd * (self.s - self.j) / 2.0;
            }
        }
        self.y = self.y.clamp(0.0, 100.0);
        self.x_prev = x;
        self.y
    }

    /// The displacement from the stick point a stuck valve needs to slip
    /// towards `d` (±1): the first break-away's, else J where it keeps its
    /// direction, S where it reverses.
    fn limit(&self, d: f64) -> f64 {
        self.first.unwrap_or(if self.d_stick != 0.0 && d == self.d_stick { self.j } else { self.s })
    }

    /// [`Stiction::step`] over every sample of `u` into `out` (same
    /// length), with the same result bit for bit; while the valve holds,
    /// only the break-away test runs (a fit simulates many valves over a
    /// whole record, and a sticky one holds most of the time).
    pub fn run(&mut self, u: &[f64], out: &mut [f64]) {
        assert_eq!(u.len(), out.len(), "one output per input");
        let mut k = 0;
        while k < u.len() {
            if self.active && self.stuck {
                // The break-away thresholds above and below the stick point.
                let (up, down, x_ss, y) = (self.limit(1.0), self.limit(-1.0), self.x_ss, self.y);
                let start = k;
                while k < u.len() {
                    let disp = u[k].clamp(0.0, 100.0) - x_ss;
                    if disp > up || -disp > down {
                        break;
                    }
                    out[k] = y;
                    k += 1;
                }
                if k > start {
                    self.x_prev = u[k - 1].clamp(0.0, 100.0);
                }
                if k == u.len() {
                    break;
                }
            }
            out[k] = self.step(u[k]);
            k += 1;
        }
    }
}

fn sign(v: f64) -> f64 {
    if v > 0.0 {
        1.0
    } else if v < 0.0 {
        -1.0
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Triangle from 50 up to 60, down to 40, up to 60, slope `rate` per sample.
    fn triangle(rate: f64) -> Vec<f64> {
        let mut x = vec![50.0];
        for (target, dir) in [(60.0, 1.0), (40.0, -1.0), (60.0, 1.0)] {
            loop {
                let last = *x.last().unwrap();
                let next = last + dir * rate;
                if (dir > 0.0 && next > target + 1e-9) || (dir < 0.0 && next < target - 1e-9) {
                    break;
                }
                x.push(next);
            }
        }
        x
    }

    /// At the reversal after sample `peak`: input travel while the output
    /// holds, and the jump when it moves.
    fn deadband_and_jump(x: &[f64], y: &[f64], peak: usize) -> (f64, f64) {
        let hold = y[peak];
        let k = (peak + 1..y.len()).find(|&k| y[k] != hold).expect("valve moves again");
        ((x[k - 1] - x[peak]).abs(), (y[k] - hold).abs())
    }

    /// [`Stiction::run`] is [`Stiction::step`] sample by sample, bit for
    /// bit: from rest and mid-record starts, with J below, at and above S
    /// and J = 0, over an input that dwells, ramps, reverses and saturates.
    #[test]
    fn run_is_step_by_step() {
        use rand::Rng;
        let mut rng = crate::sim::signal::rng(8);
        let mut x: f64 = 50.0;
        let u: Vec<f64> = (0..20_000)
            .map(|k| {
                if k % 997 < 40 {
                    return x; // dwell
                }
                if k % 1499 < 300 {
                    x = (x + if k % 2998 < 1499 { 0.3 } else { -0.3 }).clamp(-5.0, 105.0);
                    return x; // a long ramp, into saturation at times
                }
                x = (x + rng.random_range(-1.5..1.6)).clamp(-5.0, 105.0);
                x
            })
            .collect();
        for (s, j) in [(0.5, 0.0), (2.0, 1.0), (3.0, 3.0), (2.0, 4.0), (8.0, 0.5)] {
            for start in [None, Some(0.0), Some(0.5 * s), Some(s)] {
                let new = || match start {
                    None => Stiction::new(s, j, u[0]),
                    Some(f) => Stiction::mid_record(s, j, u[0], f),
                };
                let (mut a, mut b) = (new(), new());
                let want: Vec<u64> = u.iter().map(|&x| a.step(x).to_bits()).collect();
                let mut out = vec![f64::NAN; u.len()];
                // In pieces, as a fit runs it over blocks.
                for (c, o) in u.chunks(7).zip(out.chunks_mut(7)) {
                    b.run(c, o);
                }
                let got: Vec<u64> = out.iter().map(|x| x.to_bits()).collect();
                assert_eq!(got, want, "S {s}, J {j}, start {start:?}");
                assert_eq!(a, b, "S {s}, J {j}, start {start:?}: final states");
            }
        }
    }

    #[test]
    fn slow_triangle_shows_deadband_s_and_jump_j() {
        let (s, j, rate) = (3.0, 1.0, 0.01);
        let x = triangle(rate);
        let mut v = Stiction::new(s, j, x[0]);
        let y: Vec<f64> = x.iter().map(|&u| v.step(u)).collect();
        let top = x.iter().position(|&u| (u - 60.0).abs() < 1e-9).unwrap();
        let bottom = top + x[top..].iter().position(|&u| (u - 40.0).abs() < 1e-9).unwrap();
        for peak in [top, bottom] {
            let (db, jump) = deadband_and_jump(&x, &y, peak);
            assert!((db - s).abs() <= rate + 1e-9, "deadband {db} at sample {peak}");
            assert!((jump - j).abs() <= rate + 1e-9, "jump {jump} at sample {peak}");
        }
        // While moving, the output lags the input by (S − J)/2.
        let mid = (top + bottom) / 2;
        assert!((y[mid] - (x[mid] + (s - j) / 2.0)).abs() < 1e-9);
        // Held output between reversal and slip: the stick band.
        assert!(y[top..top + 250].iter().all(|&o| o == y[top]));
    }

    #[test]
    fn pause_then_same_direction_needs_only_j() {
        let (s, j) = (4.0, 1.5);
        let mut v = Stiction::new(s, j, 20.0);
        let mut x = 20.0;
        for _ in 0..600 {
            x += 0.01;
            v.step(x);
        }
        let stuck_at = v.step(x); // zero velocity: sticks
        for _ in 0..20 {
            assert_eq!(v.step(x), stuck_at);
        }
        let x_ss = x;
        let mut moved = None;
        for _ in 0..400 {
            x += 0.01;
            let y = v.step(x);
            if y != stuck_at {
                moved = Some((x - x_ss, y - stuck_at));
                break;
            }
        }
        let (travel, jump) = moved.expect("valve breaks free");
        assert!((travel - j).abs() <= 0.011, "travel {travel}");
        assert!((jump - j).abs() <= 0.011, "jump {jump}");
    }

    #[test]
    fn small_wiggle_never_moves_the_valve_and_output_is_clamped() {
        let mut v = Stiction::new(2.0, 0.5, 50.0);
        for k in 0..1000 {
            let u = 50.0 + 0.9 * ((k as f64) * 0.7).sin();
            assert_eq!(v.step(u), 50.0);
        }
        // J > S: the moving output leads the input by (J − S)/2, clamped at 100 %.
        let mut w = Stiction::new(0.5, 2.0, 98.0);
        assert_eq!(w.step(150.0), 100.0);
        let mut w = Stiction::new(0.5, 2.0, 2.0);
        assert_eq!(w.step(-20.0), 0.0);
    }

    #[test]
    fn inactive_valve_passes_through_until_onset() {
        let mut v = Stiction::inactive(3.0, 1.0, 10.0);
        assert_eq!(v.step(12.0), 12.0);
        assert_eq!(v.step(11.0), 11.0);
        v.activate();
        assert_eq!(v.step(12.5), 11.0);
        assert_eq!(v.step(14.5), 14.5 - 1.0);
    }
}
