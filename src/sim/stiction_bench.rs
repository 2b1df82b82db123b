//! The simulated stiction benchmark: several hundred single loops, sticky
//! and not, over loop kinds, integrating and self-regulating processes and
//! the confounders that fool stiction tests, each with its truth. The
//! thresholds and the combination rule of [`crate::diag::stiction`] are
//! calibrated on its even-numbered cases and scored on the odd ones
//! (`docs/stiction.md`).
//!
//! Each [`Case`] is drawn from its number alone (ChaCha8, seed = number), so
//! the benchmark is the same everywhere. A loop is simulated the way a
//! plant and its historian behave:
//!
//! - the process (first or second order with dead time, or an integrator
//!   with a lag), the velocity-form PI controller (SIMC tuning, scaled for
//!   aggressive or sluggish loops) and the valve run at a step `substeps`
//!   times shorter than the logging period; the historian keeps a snapshot
//!   per period;
//! - the valve is linear, sticky (Choudhury, Thornhill & Shah 2005, or the
//!   single-layer model of He et al. 2007), or has a deadband without slip;
//! - measurement noise, loads (first-order random), external oscillating
//!   disturbances (sine, square), set-point steps, a cascade master's
//!   moving set point or an MPC's ramps written at the logging instant,
//!   manual spells (mode tag logged or not), op
//!   saturation, a frozen transmitter, a slowly drifting sensor, spikes;
//! - the log: pv rounded to a resolution, or compressed (stored on change
//!   with a deadband, then held or interpolated), op held for several
//!   periods by a slow output card;
//! - records of 200 to 20 000 samples that start mid-operation (after a
//!   burn-in), sampled from 0.1 s to 1 min.
//! - flow and pressure loops logged slower than they settle ([`Case::fast`]).
//!
//! ```
//! use forensics::sim::stiction_bench::{Case, simulate};
//! let c = Case::generate(7);
//! let r = simulate(&c);
//! assert_eq!(r.pv.len(), c.samples);
//! assert_eq!(simulate(&c).pv, r.pv); // deterministic
//! ```
//!
//! # References
//! S. Skogestad, "Simple analytic rules for model reduction and PID
//! controller tuning", J. Process Control 13 (2003) 291–309 (SIMC).

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

use super::stiction::Stiction;
use crate::diag::stiction::{LoopKind, StictionInput};

/// The benchmark's size: cases 0 … `SIZE` − 1.
pub const SIZE: usize = 600;

/// The valve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum Valve {
    /// Follows op.
    Linear,
    /// Choudhury et al. (2005) stiction, S and J in % of travel.
    Stiction {
        /// Deadband + stickband.
        s: f64,
        /// Slip jump.
        j: f64,
    },
    /// He et al. (2007) single-layer model: static friction f_s, dynamic
    /// friction f_d (S = f_s + f_d, J = f_s − f_d).
    He {
        /// f_s, %.
        fs: f64,
        /// f_d, %.
        fd: f64,
    },
    /// A deadband (backlash) of width `s` without slip: not stiction.
    Deadband {
        /// Width, %.
        s: f64,
    },
}

/// An external disturbance entering the loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum External {
    /// None.
    None,
    /// A sinusoid at the process output (amplitude in % of op equivalents,
    /// period in logged samples).
    Sine {
        /// Amplitude, op-% equivalent.
        amplitude: f64,
        /// Period, logged samples.
        period: f64,
    },
    /// A square wave (an upstream on/off or sticky loop).
    Square {
        /// Amplitude, op-% equivalent.
        amplitude: f64,
        /// Period, logged samples.
        period: f64,
    },
}

/// The set point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "snake_case")]
pub enum SetPoint {
    /// Constant.
    Constant,
    /// `count` random steps of up to `size` (op-% equivalent).
    Steps {
        /// Steps over the record.
        count: usize,
        /// Largest step, op-% equivalent.
        size: f64,
    },
    /// `count` ramps of up to `size` (op-% equivalent), each over `length`
    /// samples, moved once per sample just before the historian's snapshot:
    /// an MPC writing a flow's set point at the logging instant, its moves
    /// limited in rate.
    Ramps {
        /// Ramps over the record.
        count: usize,
        /// Largest ramp, op-% equivalent.
        size: f64,
        /// Samples per ramp.
        length: usize,
    },
    /// Moved every sample by a cascade master (a smoothed random walk).
    Cascade {
        /// Step s.d. of the walk, op-% equivalent.
        sd: f64,
    },
}

/// Historian and sensor faults of the log.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Faults {
    /// pv rounded to this resolution (pv units).
    pub quantise: Option<f64>,
    /// pv stored on change with this deadband (pv units), `true`: linear
    /// interpolation between stored values, `false`: held.
    pub compress: Option<(f64, bool)>,
    /// The transmitter freezes over [start, start + len) of the record
    /// (fractions): the controller sees the frozen value too.
    pub frozen: Option<(f64, f64)>,
    /// Sensor drift over the record, pv units.
    pub drift: f64,
    /// Spikes in the logged pv.
    pub spikes: usize,
    /// A manual spell [start, start + len) (fractions); `true`: the mode tag is logged.
    pub manual: Option<(f64, f64, bool)>,
    /// op held for this many periods by a slow output card.
    pub op_hold: Option<usize>,
    /// The operating point pushes op against its upper limit part of the time.
    pub saturate: bool,
}

/// What a case is meant to test, for the per-confounder figures.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, PartialOrd, Ord, Hash)]
#[serde(rename_all = "snake_case")]
pub enum Confounder {
    /// A sticky valve in an otherwise plain loop.
    Plain,
    /// Aggressive tuning (a linear limit cycle or poorly damped loop).
    Aggressive,
    /// An external oscillating disturbance.
    ExternalOscillation,
    /// pv quantised.
    Quantisation,
    /// pv compressed by the historian.
    Compression,
    /// A deadband without slip.
    Deadband,
    /// A frozen transmitter.
    FrozenSensor,
    /// Sensor drift and spikes.
    SensorDrift,
    /// Set-point steps.
    SetPointSteps,
    /// A cascade slave's moving set point.
    Cascade,
    /// Manual spells.
    ManualSpells,
    /// op saturation.
    Saturation,
    /// High measurement noise.
    Noise,
    /// A nonlinear process (equal-percentage valve characteristic).
    ProcessNonlinearity,
    /// A large dead time.
    DeadTime,
    /// op held by a slow output card.
    OpHold,
    /// He et al.'s stiction model instead of Choudhury's.
    HeModel,
    /// A sluggish loop with rare stick-slip episodes (no limit cycle).
    Sluggish,
}

/// One benchmark loop.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Case {
    /// Case number (= its seed).
    pub id: usize,
    /// Truth: the valve sticks.
    pub sticky: bool,
    /// What the case tests.
    pub confounder: Confounder,
    /// Loop kind.
    pub kind: LoopKind,
    /// Integrating process.
    pub integrating: bool,
    /// Logging period, s.
    pub period_s: f64,
    /// Logged samples.
    pub samples: usize,
    /// Simulation steps per logged sample.
    pub substeps: usize,
    /// Process gain, pv units per % (per % and logged sample for integrating ones).
    pub gain: f64,
    /// First time constant, logged samples.
    pub tau1: f64,
    /// Second time constant, logged samples (0: none).
    pub tau2: f64,
    /// Dead time, logged samples.
    pub dead: f64,
    /// Controller gain relative to SIMC.
    pub tuning: f64,
    /// Smallest integral time, logged samples.
    pub ti_min: f64,
    /// Measurement noise s.d., op-% equivalent.
    pub noise: f64,
    /// Load: stationary s.d. of a first-order (AR(1)) load, op-% equivalent.
    pub load: f64,
    /// The load's correlation time, logged samples.
    pub load_time: f64,
    /// External disturbance.
    pub external: External,
    /// Set point.
    pub setpoint: SetPoint,
    /// The valve.
    pub valve: Valve,
    /// Equal-percentage valve characteristic (process nonlinearity).
    pub equal_percentage: bool,
    /// Faults of the log.
    pub faults: Faults,
    /// Logged slower than the loop settles: a flow or pressure loop whose
    /// process (τ of 0.05–0.5 samples) and controller (Ti of 0.2–1 sample,
    /// 5 to 12 controller steps per sample) settle within one logged sample,
    /// as a historian logging flows every 10 s or 1 min sees them.
    pub fast: bool,
}

/// A simulated record.
#[derive(Debug, Clone, PartialEq)]
pub struct Record {
    /// Logged pv.
    pub pv: Vec<f64>,
    /// Logged op, %.
    pub op: Vec<f64>,
    /// Logged sp.
    pub sp: Vec<f64>,
    /// Mode tag (1 auto, 0 manual), when logged.
    pub mode: Option<Vec<f64>>,
    /// Auto flags from the mode tag.
    pub auto: Option<Vec<bool>>,
    /// Logging period, s.
    pub period_s: f64,
    /// Truth.
    pub sticky: bool,
    /// Loop kind (for the plant-file variant).
    pub kind: LoopKind,
    /// Integrating (for the plant-file variant).
    pub integrating: bool,
    /// Times the valve broke free after sticking for a logged sample or
    /// more during the record (0 for a free valve).
    pub slips: usize,
    /// The true valve position at each logged sample (the simulation's; never logged by a plant).
    pub valve: Vec<f64>,
}

impl Record {
    /// The record as a plant file without `kind` and `integrating` gives it
    /// (the loop named `L`: no ISA letters either).
    pub fn input(&self) -> StictionInput<'_> {
        StictionInput {
            name: "L",
            pv: &self.pv,
            op: &self.op,
            sp: Some(&self.sp),
            auto: self.auto.as_deref(),
            op_range: Some([0.0, 100.0]),
            op_unit: None,
            held: &[],
            period_s: self.period_s,
            kind: None,
            integrating: None,
        }
    }

    /// The record with the plant file's `kind` and `integrating`.
    pub fn input_with_kind(&self) -> StictionInput<'_> {
        StictionInput { kind: Some(self.kind), integrating: Some(self.integrating), ..self.input() }
    }
}

fn log_uniform(rng: &mut ChaCha8Rng, lo: f64, hi: f64) -> f64 {
    (lo.ln() + rng.random::<f64>() * (hi.ln() - lo.ln())).exp()
}

impl Case {
    /// Case number `id` of the benchmark (any `id` works; the benchmark is
    /// 0 … [`SIZE`] − 1). Pairs of numbers alternate sticky and not. A
    /// sticky case is kept only when its valve sticks and slips at least
    /// twice in the record (a valve never asked to move cannot show that it
    /// sticks); otherwise it is drawn again from the next sub-seed.
    pub fn generate(id: usize) -> Case {
        for attempt in 0..50u64 {
            let c = Case::draw(id, attempt);
            let slips = if c.sticky { simulate(&c).slips } else { 2 };
            // At least two stick-slip episodes, and sticking between slips
            // for 8 samples on average (a valve dithered free by noise at
            // every sample shows no stick-slip either).
            if (2..=(c.samples / 8).max(2)).contains(&slips) {
                return c;
            }
        }
        Case::draw(id, 0)
    }

    fn draw(id: usize, attempt: u64) -> Case {
        let mut rng = ChaCha8Rng::seed_from_u64(0x5717_0000 + id as u64 + (attempt << 32));
        let sticky = (id / 2) % 2 == 0;
        let kinds = [
            (LoopKind::Flow, 0.35),
            (LoopKind::Level, 0.25),
            (LoopKind::Pressure, 0.15),
            (LoopKind::Temperature, 0.15),
            (LoopKind::Composition, 0.10),
        ];
        let kind = weighted(rng.random::<f64>(), &kinds, LoopKind::Flow);
        let integrating = kind == LoopKind::Level && rng.random_bool(0.85);
        let periods = [0.1, 1.0, 10.0, 60.0];
        let period_s = periods[rng.random_range(0..periods.len())];
        let samples = match rng.random_range(0..10) {
            0..=2 => rng.random_range(200..600),
            3..=6 => rng.random_range(600..2500),
            _ => log_uniform(&mut rng, 2500.0, 20000.0) as usize,
        };
        let substeps = [1, 2, 5, 10][rng.random_range(0..4)];
        let (tau1, tau2, dead) = match kind {
            LoopKind::Flow => (log_uniform(&mut rng, 0.1, 3.0), 0.0, rng.random_range(0.0..1.5)),
            LoopKind::Pressure => (log_uniform(&mut rng, 0.5, 10.0), 0.0, rng.random_range(0.0..2.0)),
            LoopKind::Temperature => (log_uniform(&mut rng, 5.0, 80.0), log_uniform(&mut rng, 1.0, 15.0), rng.random_range(0.0..8.0)),
            LoopKind::Composition => (log_uniform(&mut rng, 5.0, 60.0), 0.0, rng.random_range(2.0..20.0)),
            _ => (log_uniform(&mut rng, 0.2, 5.0), 0.0, rng.random_range(0.0..2.0)),
        };
        let gain_mag = log_uniform(&mut rng, 0.3, 3.0);
        let gain = if rng.random_bool(0.2) { -gain_mag } else { gain_mag } * if integrating { 0.02 } else { 1.0 };
        let noise = log_uniform(&mut rng, 0.02, 0.4);
        // The confounder: sticky cases get the data artefacts and stiction
        // variants, non-sticky ones also the other causes of oscillation.
        let sticky_mix = [
            (Confounder::Plain, 3.0),
            (Confounder::Quantisation, 1.0),
            (Confounder::Compression, 1.5),
            (Confounder::SetPointSteps, 1.5),
            (Confounder::Cascade, 1.0),
            (Confounder::ManualSpells, 1.0),
            (Confounder::Saturation, 0.7),
            (Confounder::Noise, 1.0),
            (Confounder::SensorDrift, 0.7),
            (Confounder::DeadTime, 0.7),
            (Confounder::OpHold, 0.5),
            (Confounder::HeModel, 1.5),
            (Confounder::Sluggish, 1.5),
            (Confounder::ProcessNonlinearity, 0.7),
            (Confounder::ExternalOscillation, 0.5),
        ];
        let healthy_mix = [
            (Confounder::Plain, 2.0),
            (Confounder::Aggressive, 2.0),
            (Confounder::ExternalOscillation, 2.0),
            (Confounder::Quantisation, 1.0),
            (Confounder::Compression, 1.5),
            (Confounder::Deadband, 1.5),
            (Confounder::FrozenSensor, 1.0),
            (Confounder::SensorDrift, 0.7),
            (Confounder::SetPointSteps, 1.5),
            (Confounder::Cascade, 1.0),
            (Confounder::ManualSpells, 1.0),
            (Confounder::Saturation, 0.7),
            (Confounder::Noise, 1.0),
            (Confounder::ProcessNonlinearity, 1.0),
            (Confounder::DeadTime, 0.7),
            (Confounder::OpHold, 0.5),
            (Confounder::Sluggish, 0.7),
        ];
        let mix: &[(Confounder, f64)] = if sticky { &sticky_mix } else { &healthy_mix };
        let total: f64 = mix.iter().map(|m| m.1).sum();
        let confounder = weighted(rng.random::<f64>() * total, mix, Confounder::Plain);
        let mut c = Case {
            id,
            sticky,
            confounder,
            kind,
            integrating,
            period_s,
            samples,
            substeps,
            gain,
            tau1,
            tau2,
            dead,
            tuning: log_uniform(&mut rng, 0.6, 1.2),
            ti_min: log_uniform(&mut rng, 2.0, 10.0),
            noise,
            load: 0.0,
            load_time: 0.0,
            external: External::None,
            setpoint: SetPoint::Constant,
            valve: Valve::Linear,
            equal_percentage: false,
            faults: Faults::default(),
            fast: false,
        };
        // Stiction size: S from 0.5 to 10 % of travel, J/S from 0.1 to 1; the
        // noise is kept below S so that the valve sticks (both classes draw the
        // same noise rule, so noise says nothing of the class).
        let s = log_uniform(&mut rng, 0.5, 10.0);
        let jr = rng.random_range(0.1..1.0);
        c.noise = c.noise.min(s / 6.0);
        if sticky {
            c.valve = Valve::Stiction { s, j: jr * s };
        }
        match confounder {
            Confounder::Plain => {}
            Confounder::Aggressive => {
                c.tuning = rng.random_range(1.8..3.0);
                if c.dead < 1.0 {
                    c.dead += rng.random_range(1.0..3.0);
                }
            }
            Confounder::ExternalOscillation => {
                let period = log_uniform(&mut rng, 12.0, 400.0);
                let amplitude = log_uniform(&mut rng, 0.5, 5.0);
                c.external =
                    if rng.random_bool(0.5) { External::Sine { amplitude, period } } else { External::Square { amplitude, period } };
            }
            Confounder::Quantisation => c.faults.quantise = Some(c.unit() * log_uniform(&mut rng, 0.05, 1.0)),
            Confounder::Compression => c.faults.compress = Some((c.unit() * log_uniform(&mut rng, 0.1, 1.0), rng.random_bool(0.5))),
            Confounder::Deadband => c.valve = Valve::Deadband { s },
            Confounder::FrozenSensor => c.faults.frozen = Some((rng.random_range(0.2..0.6), rng.random_range(0.05..0.25))),
            Confounder::SensorDrift => {
                c.faults.drift = c.unit() * rng.random_range(-3.0..3.0);
                c.faults.spikes = rng.random_range(0..6);
            }
            Confounder::SetPointSteps => {
                c.setpoint = SetPoint::Steps { count: rng.random_range(1..6), size: log_uniform(&mut rng, 1.0, 8.0) }
            }
            Confounder::Cascade => c.setpoint = SetPoint::Cascade { sd: log_uniform(&mut rng, 0.02, 0.3) },
            Confounder::ManualSpells => {
                c.faults.manual = Some((rng.random_range(0.1..0.6), rng.random_range(0.05..0.3), rng.random_bool(0.8)))
            }
            Confounder::Saturation => c.faults.saturate = true,
            Confounder::Noise => c.noise = (c.noise * 4.0).min(s / 2.0),
            Confounder::ProcessNonlinearity => c.equal_percentage = true,
            Confounder::DeadTime => c.dead = c.dead.max(c.tau1) * rng.random_range(1.0..2.0) + 1.0,
            Confounder::OpHold => c.faults.op_hold = Some(rng.random_range(2..5)),
            Confounder::HeModel => {
                let (fs, fd) = ((s + jr * s) / 2.0, (s - jr * s) / 2.0);
                c.valve = Valve::He { fs, fd };
            }
            Confounder::Sluggish => c.tuning = rng.random_range(0.15..0.4),
        }
        c.log_slowly(attempt);
        // A load slow against the controller, of a fraction of S: it keeps
        // the valve moving now and then without dithering it (the same rule
        // for both classes).
        c.load = log_uniform(&mut rng, 0.05, 0.3) * s;
        c.load_time = log_uniform(&mut rng, 5.0, 50.0) * c.controller().1;
        // Measurement noise moves op through the proportional action by
        // Kc·σ each sample: keep that dither below S/5 (S/2 for the noisy
        // confounder), so that the valve sticks rather than being dithered
        // free; the same rule for both classes.
        let dither = c.controller().0 * c.noise * c.unit();
        let limit = if confounder == Confounder::Noise { s / 2.0 } else { s / 5.0 };
        if dither > limit {
            c.noise *= limit / dither;
        }
        if rng.random_bool(0.25) && matches!(c.setpoint, SetPoint::Constant) {
            c.setpoint = SetPoint::Steps { count: rng.random_range(1..3), size: log_uniform(&mut rng, 0.5, 4.0) };
        }
        c
    }

    /// Makes some flow and pressure loops settle within one logged sample
    /// (see [`Case::fast`]). Drawn from a generator of its own, so that every
    /// other case is as it was before this regime was added.
    fn log_slowly(&mut self, attempt: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(0x5717_F000 + self.id as u64 + (attempt << 32));
        let share = match self.kind {
            LoopKind::Flow => 0.4,
            LoopKind::Pressure => 0.3,
            _ => 0.0,
        };
        // A long dead time or an aggressive retune is a slow loop's confounder.
        let slow = matches!(self.confounder, Confounder::Aggressive | Confounder::DeadTime);
        if slow || !rng.random_bool(share) {
            return;
        }
        self.fast = true;
        self.period_s = [1.0, 10.0, 60.0][rng.random_range(0..3)];
        self.substeps = [5, 10, 12][rng.random_range(0..3)];
        self.tau1 = log_uniform(&mut rng, 0.05, 0.5);
        self.tau2 = 0.0;
        self.dead = rng.random_range(0.0..0.3);
        self.ti_min = log_uniform(&mut rng, 0.2, 1.0);
        // Half of them are the flows an MPC moves: a ramp (or a step, a ramp
        // of one sample) every 20 to 200 samples.
        if rng.random_bool(0.5) {
            let count = (self.samples as f64 / log_uniform(&mut rng, 20.0, 200.0)).ceil() as usize;
            self.setpoint = SetPoint::Ramps { count, size: log_uniform(&mut rng, 0.5, 4.0), length: rng.random_range(1..15) };
        }
    }

    /// The PI controller (gain in % per pv unit, integral time in logged
    /// samples): SIMC on the FOPDT of the half rule (Skogestad 2003), the
    /// gain scaled by `tuning`, Ti no shorter than `ti_min` (a plant's
    /// controllers integrate over seconds to minutes, and a loop logged every
    /// Ts is tuned with Ti of a few Ts at least).
    pub fn controller(&self) -> (f64, f64) {
        let h = 1.0 / self.substeps.max(1) as f64;
        let k = self.gain.abs();
        let (kc, ti) = if self.integrating {
            let theta = self.dead + self.tau1 + h;
            let tc = theta.max(8.0) * 3.0;
            (self.tuning / (k * (tc + theta)), 4.0 * (tc + theta))
        } else {
            let tau = self.tau1 + self.tau2 / 2.0;
            let theta = self.dead + self.tau2 / 2.0 + h / 2.0;
            let tc = theta.max(0.5 * tau).max(h);
            (self.tuning * tau.max(h) / (k * (tc + theta)), tau.max(h).min(4.0 * (tc + theta)))
        };
        (kc, ti.max(self.ti_min))
    }

    /// pv units per % of op (an integrating process: over 20 samples).
    pub fn unit(&self) -> f64 {
        self.gain.abs() * if self.integrating { 20.0 } else { 1.0 }
    }

    /// The same loop (seed, noise, confounders) with a linear valve: the
    /// free twin of a sticky case.
    pub fn free_twin(&self) -> Case {
        Case { sticky: false, valve: Valve::Linear, ..self.clone() }
    }

    /// A plain sticky flow loop (for examples and doctests).
    pub fn example_sticky_flow(seed: u64) -> Case {
        Case {
            id: seed as usize,
            sticky: true,
            confounder: Confounder::Plain,
            kind: LoopKind::Flow,
            integrating: false,
            period_s: 1.0,
            samples: 1500,
            substeps: 2,
            gain: 0.8,
            tau1: 1.0,
            tau2: 0.0,
            dead: 0.5,
            tuning: 1.0,
            ti_min: 3.0,
            noise: 0.05,
            load: 1.0,
            load_time: 100.0,
            external: External::None,
            setpoint: SetPoint::Constant,
            valve: Valve::Stiction { s: 3.0, j: 1.5 },
            equal_percentage: false,
            faults: Faults::default(),
            fast: false,
        }
    }
}

/// The valve in the simulation.
pub(crate) enum ValveSim {
    Linear,
    Choudhury(Stiction),
    He { fs: f64, fd: f64, v: f64 },
}

impl ValveSim {
    /// The valve `v`, at rest at `op0`.
    pub(crate) fn new(v: Valve, op0: f64) -> ValveSim {
        match v {
            Valve::Linear => ValveSim::Linear,
            Valve::Stiction { s, j } => ValveSim::Choudhury(Stiction::new(s, j, op0)),
            Valve::Deadband { s } => ValveSim::Choudhury(Stiction::new(s, 0.0, op0)),
            Valve::He { fs, fd } => ValveSim::He { fs, fd, v: op0 },
        }
    }

    pub(crate) fn step(&mut self, u: f64) -> f64 {
        match self {
            ValveSim::Linear => u.clamp(0.0, 100.0),
            ValveSim::Choudhury(s) => s.step(u),
            ValveSim::He { fs, fd, v } => {
                let ur = u.clamp(0.0, 100.0) - *v;
                if ur.abs() > *fs {
                    *v = (u - ur.signum() * *fd).clamp(0.0, 100.0);
                }
                *v
            }
        }
    }
}

/// The item whose weight band `x` falls in (weights taken in order, each a
/// band of its width from 0), or `fallback` past the last.
fn weighted<T: Copy>(mut x: f64, items: &[(T, f64)], fallback: T) -> T {
    items
        .iter()
        .find(|(_, w)| {
            x -= w;
            x < 0.0
        })
        .map_or(fallback, |i| i.0)
}

/// Simulate a case (pure, deterministic).
pub fn simulate(c: &Case) -> Record {
    simulate_traced(c, false).0
}

/// What the simulation knew and a historian never logs, at every simulation
/// step from the start of the burn-in: the input to
/// [`super::stiction_oracle`].
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Trace {
    /// op at rest before the first step (where the valve starts).
    pub op0: f64,
    /// op after each step's controller move (clamped).
    pub op: Vec<f64>,
    /// The external disturbance and saturation push (op-% equivalent).
    pub ext: Vec<f64>,
    /// The measurement the controller saw (before the historian's faults).
    pub meas: Vec<f64>,
    /// The sensor's drift (pv units).
    pub drift: Vec<f64>,
    /// The measurement is the frozen transmitter's, not the process's.
    pub frozen: Vec<bool>,
    /// First step of the record (after the burn-in).
    pub start: usize,
}

/// pv at rest (the set point's start and the process's operating point).
const PV0: f64 = 50.0;

/// The process of a case at the simulation step: the valve's delay line,
/// the lags and the integrator, without the load (shared by [`simulate`] and
/// the oracle, which runs it on a hypothesised valve position).
pub(crate) struct Plant {
    k: f64,
    a1: f64,
    a2: f64,
    h: f64,
    v_bal: f64,
    integrating: bool,
    tau2: bool,
    equal_percentage: bool,
    delay: usize,
    vbuf: Vec<f64>,
    x1: f64,
    x2: f64,
    level: f64,
}

impl Plant {
    pub(crate) fn new(c: &Case, op0: f64) -> Plant {
        let h = 1.0 / c.substeps.max(1) as f64;
        let delay = (c.dead / h).round() as usize;
        let mut p = Plant {
            k: c.gain,
            a1: (-h / c.tau1.max(1e-3)).exp(),
            a2: if c.tau2 > 0.0 { (-h / c.tau2).exp() } else { 0.0 },
            h,
            v_bal: 0.0,
            integrating: c.integrating,
            tau2: c.tau2 > 0.0,
            equal_percentage: c.equal_percentage,
            delay,
            vbuf: vec![op0; delay + 1],
            x1: 0.0,
            x2: 0.0,
            level: PV0,
        };
        p.v_bal = p.charac(op0);
        p
    }

    fn charac(&self, v: f64) -> f64 {
        if self.equal_percentage { 100.0 * (50f64.powf(v / 100.0) - 1.0) / 49.0 } else { v }
    }

    /// The process output this step, with the load and external push `dist`
    /// (op-% equivalents), from the valve position of `delay` steps ago.
    pub(crate) fn output(&mut self, dist: f64) -> f64 {
        self.vbuf.rotate_right(1);
        let vd = self.vbuf[self.delay.min(self.vbuf.len() - 1)];
        let u = self.charac(vd) - self.v_bal;
        if self.integrating {
            self.x1 = self.a1 * self.x1 + (1.0 - self.a1) * (u + dist);
            self.level += self.h * self.k * self.x1;
            self.level
        } else {
            self.x1 = self.a1 * self.x1 + (1.0 - self.a1) * self.k * u;
            self.x2 = if self.tau2 { self.a2 * self.x2 + (1.0 - self.a2) * self.x1 } else { self.x1 };
            PV0 + self.x2 + self.k * dist
        }
    }

    /// The valve position written this step.
    pub(crate) fn push(&mut self, v: f64) {
        self.vbuf[0] = v;
    }
}

/// [`simulate`], and with `trace` what the simulation knew at every step.
pub fn simulate_traced(c: &Case, trace: bool) -> (Record, Trace) {
    let mut rng = ChaCha8Rng::seed_from_u64(0x5717_8000 + c.id as u64);
    let m = c.substeps.max(1);
    let h = 1.0 / m as f64; // simulation step in logged samples
    let burn = (400.0 + 20.0 * (c.tau1 + c.tau2 + c.dead)).min(4000.0) as usize;
    let total = (burn + c.samples) * m;
    let op0 = if c.faults.saturate { 88.0 } else { rng.random_range(25.0..75.0) };
    let (kc, ti) = c.controller();
    let kc = kc * c.gain.signum();
    let mut valve = ValveSim::new(c.valve, op0);
    let mut plant = Plant::new(c, op0);
    let mut tr = Trace { op0, start: burn * m, ..Trace::default() };
    let (mut op, mut e_prev) = (op0, 0.0);
    let mut load = 0.0;
    let unit = c.unit();
    let noise_sd = c.noise * unit;
    let mut sp_target = PV0;
    let mut cascade = 0.0;
    // Set-point step times (logged samples from the start of the record).
    let steps: Vec<(usize, f64)> = match c.setpoint {
        SetPoint::Steps { count, size } => {
            (0..count).map(|_| (rng.random_range(0..c.samples), unit * rng.random_range(-size..size))).collect()
        }
        _ => Vec::new(),
    };
    let ramps: Vec<(usize, f64)> = match c.setpoint {
        SetPoint::Ramps { count, size, .. } => {
            (0..count).map(|_| (rng.random_range(0..c.samples), unit * rng.random_range(-size..size))).collect()
        }
        _ => Vec::new(),
    };
    let frozen = c.faults.frozen.map(|(s, l)| {
        let a = (s * c.samples as f64) as usize + burn;
        (a, a + (l * c.samples as f64) as usize)
    });
    let manual = c.faults.manual.map(|(s, l, tag)| {
        let a = (s * c.samples as f64) as usize + burn;
        (a, a + (l * c.samples as f64).max(20.0) as usize, tag)
    });
    let mut frozen_value = PV0;
    let mut out = Record {
        pv: Vec::with_capacity(c.samples),
        op: Vec::with_capacity(c.samples),
        sp: Vec::with_capacity(c.samples),
        mode: manual.filter(|m| m.2).map(|_| Vec::with_capacity(c.samples)),
        auto: None,
        period_s: c.period_s,
        sticky: c.sticky,
        kind: c.kind,
        integrating: c.integrating,
        slips: 0,
        valve: Vec::with_capacity(c.samples),
    };
    let mut held_op = op0;
    let (mut v_last, mut still) = (op0, 0usize);
    for step in 0..total {
        let t = step as f64 * h; // logged samples since the start of the burn-in
        let sample = step / m;
        // Disturbances (op-% equivalents, scaled by the gain).
        if step % m == 0 {
            let phi = (-1.0 / c.load_time).exp();
            load = phi * load + c.load * (1.0 - phi * phi).sqrt() * rng.sample::<f64, _>(rand_distr::StandardNormal);
        }
        let saturating = c.faults.saturate && sample >= burn + c.samples / 2;
        let ext = if saturating { -15.0 } else { 0.0 }
            + match c.external {
                External::None => 0.0,
                External::Sine { amplitude, period } => amplitude * (2.0 * std::f64::consts::PI * t / period).sin(),
                External::Square { amplitude, period } => amplitude * if (t / period).fract() < 0.5 { 1.0 } else { -1.0 },
            };
        let y_true = plant.output(load + ext);
        let drift = c.faults.drift * (sample.saturating_sub(burn)) as f64 / c.samples as f64;
        let mut meas = y_true + drift + noise_sd * rng.sample::<f64, _>(rand_distr::StandardNormal);
        let mut is_frozen = false;
        if let Some((a, b)) = frozen {
            if sample < a {
                frozen_value = meas;
            } else if sample < b {
                meas = frozen_value;
                is_frozen = true;
            }
        }
        // Set point.
        let rec = sample.checked_sub(burn);
        if step % m == 0 {
            if let Some(r) = rec {
                for &(at, dv) in &steps {
                    if at == r {
                        sp_target += dv;
                    }
                }
            }
            if let SetPoint::Cascade { sd } = c.setpoint {
                cascade = 0.97 * cascade + sd * unit * rng.sample::<f64, _>(rand_distr::StandardNormal);
                sp_target = PV0 + cascade * 10.0;
            }
        }
        if let (SetPoint::Ramps { length, .. }, Some(r)) = (c.setpoint, rec)
            && step % m == m - 1
        {
            for &(at, dv) in &ramps {
                if (at..at + length).contains(&r) {
                    sp_target += dv / length as f64;
                }
            }
        }
        let sp = sp_target;
        // Controller (velocity PI), manual spells hold op.
        let in_manual = manual.is_some_and(|(a, b, _)| sample >= a && sample < b);
        let e = sp - meas;
        if in_manual {
            if step % (20 * m) == 0 && rng.random_bool(0.3) {
                op += rng.random_range(-3.0..3.0);
            }
        } else {
            op += kc * ((e - e_prev) + h / ti * e);
        }
        op = op.clamp(0.0, 100.0);
        e_prev = e;
        let v = valve.step(op);
        plant.push(v);
        if trace {
            tr.op.push(op);
            tr.ext.push(ext);
            tr.meas.push(meas);
            tr.drift.push(drift);
            tr.frozen.push(is_frozen);
        }
        if v == v_last {
            still += 1;
        } else {
            if still >= m && rec.is_some() && !matches!(c.valve, Valve::Linear) {
                out.slips += 1;
            }
            still = 0;
            v_last = v;
        }
        // Log a snapshot every period after the burn-in.
        if step % m == m - 1
            && let Some(r) = rec
        {
            if let Some(n) = c.faults.op_hold {
                if r % n == 0 {
                    held_op = op;
                }
            } else {
                held_op = op;
            }
            out.pv.push(meas);
            out.op.push(held_op);
            out.sp.push(sp);
            out.valve.push(v);
            if let Some(mode) = &mut out.mode {
                mode.push(if in_manual { 0.0 } else { 1.0 });
            }
        }
    }
    historian(c, &mut out, &mut rng);
    out.auto = out.mode.as_ref().map(|m| m.iter().map(|&v| v == 1.0).collect());
    (out, tr)
}

/// The historian's faults on the logged pv.
fn historian(c: &Case, r: &mut Record, rng: &mut ChaCha8Rng) {
    if let Some(q) = c.faults.quantise {
        for v in &mut r.pv {
            *v = (*v / q).round() * q;
        }
    }
    if let Some((db, interpolate)) = c.faults.compress {
        let n = r.pv.len();
        let mut kept = vec![0usize];
        for k in 1..n {
            if (r.pv[k] - r.pv[*kept.last().expect("non-empty")]).abs() > db {
                kept.push(k);
            }
        }
        if kept.last() != Some(&(n - 1)) {
            kept.push(n - 1);
        }
        let orig = r.pv.clone();
        for w in kept.windows(2) {
            let (a, b) = (w[0], w[1]);
            for k in a..b {
                r.pv[k] = if interpolate { orig[a] + (orig[b] - orig[a]) * (k - a) as f64 / (b - a) as f64 } else { orig[a] };
            }
        }
    }
    for _ in 0..c.faults.spikes {
        let k = rng.random_range(0..r.pv.len());
        r.pv[k] += c.unit() * rng.random_range(3.0..10.0) * if rng.random_bool(0.5) { 1.0 } else { -1.0 };
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn classes_are_balanced_and_cases_deterministic() {
        let cases: Vec<Case> = (0..SIZE).map(Case::generate).collect();
        let sticky = cases.iter().filter(|c| c.sticky).count();
        assert_eq!(sticky, SIZE / 2);
        assert!(cases.iter().any(|c| c.integrating) && cases.iter().any(|c| c.samples < 300) && cases.iter().any(|c| c.samples > 10_000));
        assert_eq!(Case::generate(17), Case::generate(17));
        let r = simulate(&Case::generate(3));
        assert!(r.pv.iter().chain(&r.op).chain(&r.sp).all(|v| v.is_finite()));
    }

    #[test]
    fn sticky_flow_loop_sticks_and_slips() {
        let r = simulate(&Case::example_sticky_flow(1));
        // op travels while the valve holds: long runs of an almost still pv
        // between jumps much larger than the noise.
        let jumps = r.pv.windows(2).filter(|w| (w[1] - w[0]).abs() > 0.5).count();
        assert!(jumps >= 5, "{jumps}");
    }
}
