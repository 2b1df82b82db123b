//! Diagnostics on simulated plants the analysis was not tuned on, and their
//! numerical guards.

mod multi_unit;
mod nonlinearity;
mod plantwide;
mod reident;
mod robustness;
mod stiction;
mod topology;
