//! `forensics`: offline forensics of process-control plants.
//!
//! Data flows one way: a log ([`source`]) becomes a [`frame::RawLog`], then an
//! aligned [`frame::TagFrame`]; [`segment`] cuts it into operating periods and
//! windows; diagnostics (pure functions) turn windows into findings; sinks
//! ([`sink`]) write Rerun recordings, the audit report and the findings
//! table, and the commands print JSON. The [`plant`] description says
//! what the tags mean. [`fleet`] schedules one job per log over many logs.
//! [`sim`] makes realistic closed-loop logs with known ground truth.
#![warn(missing_docs)]

pub mod cli;
pub mod diag;
pub mod dsp;
pub mod error;
pub mod fleet;
pub mod frame;
pub mod model;
pub mod plant;
pub mod segment;
pub mod sim;
pub mod sink;
pub mod source;
#[cfg(test)]
mod testing;

pub use error::{Error, Result};
