//! The Parquet and CSV front doors (`forensics::source::read`, polars
//! underneath). Inputs starting with the Parquet magic `PAR1` are written to
//! `x.parquet`, all others to `x.csv`.
#![no_main]
use std::path::PathBuf;
use std::sync::OnceLock;

use forensics::source::{ReadOptions, read};
use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fn dir() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let d = tempfile::Builder::new().prefix("forensics-fuzz-table").tempdir().unwrap();
        d.keep()
    })
}

fuzz_target!(|data: &[u8]| {
    let name = if data.starts_with(b"PAR1") { "x.parquet" } else { "x.csv" };
    let path = dir().join(name);
    std::fs::write(&path, data).unwrap();
    match read(&path, &ReadOptions::default()) {
        Ok(log) => common::check_structure(&log),
        Err(e) => {
            // One clear message (the CLI prints it and exits 2).
            let msg = e.to_string();
            assert!(!msg.is_empty());
        }
    }
});
