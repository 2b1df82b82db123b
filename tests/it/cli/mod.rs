//! The real `forensics` binary, command by command.

mod audit;
mod bad_input;
mod determinism;
mod fleet;
mod historian;
mod limits;
mod mismatch;
mod options;
mod oscillation;
mod stiction;
mod validate;
