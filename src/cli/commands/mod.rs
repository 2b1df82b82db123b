//! One file per command, each a `run(args, global) -> exit code`. They share
//! helpers through `cli::load`, `cli::output` and `cli::fleet`, never through
//! each other.

pub mod audit;
pub mod convert;
pub mod info;
pub mod mismatch;
pub mod oscillation;
pub mod replay;
pub mod segment;
pub mod simulate;
pub mod stiction;
pub mod validate;
