//! The MPC health audit (ch. 7): model quality by simulation and k-step
//! prediction fits and the model index (§7.2–7.3), limit activation,
//! violations and variance reduction (§7.4, §7.6), cause and effect of limit
//! violations and the regulatory layer (§7.4.2), re-identification from
//! routine data (§7.7), and the plant-wide oscillations found by ch. 2–3
//! ([`oscillation`]). Pure: arrays and the plant in, [`report`] values out.

pub mod audit;
pub mod cause;
pub mod fit;
pub mod limits;
pub mod oscillation;
pub mod regulatory;
pub mod reident;
pub mod report;

pub use audit::{AuditOptions, analyse};
pub use oscillation::attach_oscillation;
pub use report::*;
