//! Diagnostics: pure functions from windows (and the plant) to findings.

pub mod oscillation;
