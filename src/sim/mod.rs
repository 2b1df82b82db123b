//! Closed-loop plant simulator that makes the sample logs and test data.
//!
//! A [`Scenario`] (TOML, `sample-logs/NAME.scenario.toml`) describes a small
//! plant — regulatory loops with FOPDT/SOPDT/discrete process models and
//! ideal-form PI(D) controllers, couplings between loops, valve stiction,
//! disturbances, sensor decalibration, MPC-like supervisors — and the
//! data-quality faults to inject. [`run`] simulates it and returns a
//! [`SimOutput`]: the log ([`RawLog`], ready for `source::write`), the plant
//! file describing the simulated plant (validated with
//! [`crate::plant::Plant::from_file`]) and the [`GroundTruth`] the
//! diagnostics should find.
//!
//! The linear parts (transfer functions, their ZOH equivalents with the dead
//! time rounded to whole simulation steps, the PID) are [`crate::model`]'s.
//!
//! Modules, one concept each:
//! - [`stiction`]: the Choudhury–Thornhill–Shah (2005) two-parameter valve
//!   stiction model (§5.6.2, §3.2.1);
//! - [`disturbance`]: white noise through N(q), random walk, drift,
//!   sinusoid, step; sensor decalibration;
//! - [`supervisor`]: MPC-like set-point supervisor with LP-like targets at
//!   limits (ch. 7);
//! - [`system`]: open-loop multivariable discrete state-space systems
//!   with random binary inputs, measurement noise and changes of A, B, C
//!   (the plant of the parity-space mismatch test, §4.4);
//! - [`scenario`]: the scenario file format and its checks;
//! - `process`: what the simulator needs of a process model (a
//!   [`crate::plant::Model`]) and the model at the simulation step;
//! - [`signal`]: seeded white noise and random binary test signals;
//! - `run`, `emit`, `faults`, [`truth`]: the runner, the emitted plant
//!   file, fault injection, and the ground truth.
//!
//! Everything is deterministic: one seed drives ChaCha8 streams (one per
//! disturbance, schedule and the jitter), so the same scenario gives the
//! same log. The random sequences are platform-independent; the rest is
//! plain f64 arithmetic plus `exp`/`sin`, whose last bit may differ between
//! platform maths libraries (the logged values are rounded to `decimals`).
//!
//! ```
//! use forensics::sim::{Scenario, run};
//! let s = Scenario::parse(r#"
//!     name = "one-loop"
//!     seed = 1
//!     start = "2024-01-01T00:00:00Z"
//!     period_s = 1.0
//!     samples = 600
//!     [[loops]]
//!     name = "FC1"
//!     pv0 = 10.0
//!     op0 = 50.0
//!     model = { type = "fopdt", gain = 0.2, tau_s = 5.0, dead_s = 1.0 }
//!     pid = { kc = 1.0, ti_s = 5.0 }
//!     sp_changes = [{ at_s = 60.0, value = 12.0 }]
//! "#).unwrap();
//! let out = run(&s).unwrap();
//! let pv = &out.log.series.iter().find(|t| t.tag == "FC1.pv").unwrap().value;
//! assert!((pv[599] - 12.0).abs() < 1e-3);
//! ```

pub mod disturbance;
mod emit;
mod faults;
mod process;
mod run;
pub mod scenario;
pub mod signal;
pub mod stiction;
pub mod stiction_bench;
pub mod stiction_oracle;
pub mod supervisor;
pub mod system;
pub mod truth;

pub use scenario::Scenario;
pub use truth::GroundTruth;

use crate::error::Result;
use crate::frame::RawLog;
use crate::plant::PlantFile;

/// What a simulation produces.
#[derive(Debug, Clone, PartialEq)]
pub struct SimOutput {
    /// The log, with faults and jitter, one series per tag sorted by name.
    pub log: RawLog,
    /// The plant file of the simulated plant (validated).
    pub plant: PlantFile,
    /// What the log is known to contain.
    pub truth: GroundTruth,
}

/// Simulate a scenario. Pure: no I/O.
///
/// # Errors
/// [`crate::Error::BadOption`] (option `scenario`) when the scenario fails
/// [`Scenario::check`]; a plant-validation error if the emitted plant file
/// does not validate.
pub fn run(scenario: &Scenario) -> Result<SimOutput> {
    scenario.check()?;
    let plant = emit::plant_file(scenario)?;
    let rec = run::simulate(scenario);
    let truth = truth::ground_truth(scenario, &rec);
    let log = faults::make_log(scenario, &rec);
    Ok(SimOutput { log, plant, truth })
}
