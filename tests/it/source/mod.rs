//! Readers and writers through the real crates (mcap, polars) and the real
//! binary.

mod foreign;
mod fuzz_inputs;
mod historian;
mod interop;
mod roundtrip;
mod salvage;
mod tagblock;
