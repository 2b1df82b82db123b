//! Diagnostics on simulated plants the analysis was not tuned on, and their
//! numerical guards.

mod nonlinearity;
mod multi_unit;
mod plantwide;
mod reident;
mod robustness;
mod stiction;
mod topology;
