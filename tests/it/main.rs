//! The integration tests, one crate (as ripgrep's `tests/tests.rs`): one
//! link of polars and rerun instead of one per file. A module per area;
//! files are named for what they test.
//!
//! - [`thesis`]: the thesis's published examples regenerated from the text,
//!   one file per section (`s2_2_4` is §2.2.4).
//! - [`source`]: readers and writers: round trips, TagBlock, salvage of
//!   damaged files, files of other tools, fuzzer-found inputs.
//! - [`recording`]: Rerun recordings written by the sink and read back with
//!   Rerun's own decoder.
//! - [`cli`]: the real binary, command by command: exit codes, one-line
//!   errors, JSON against the schemas, determinism, fleets.
//! - [`diag`]: diagnostics on simulated plants with known truth.
//! - [`ident`], [`plant`], [`sim`], [`report`]: identification, the plant
//!   file, the simulator, the audit report.
//! - [`sink`]: the sinks fed through the `Sink` trait.
//!
//! [`common`] holds the shared fixtures: logs, the binary, Python peers,
//! closed loops, test signals.

mod acceptance;
mod cli;
mod common;
mod diag;
mod ident;
mod plant;
mod recording;
mod report;
mod sim;
mod sink;
mod source;
mod thesis;
