//! The command line: parse, call the library, print. Thin on purpose: every
//! computation lives in the library so tests and other front ends share it.
//!
//! Exit codes: 0 ok; 1 findings above alarm thresholds (when asked with
//! `--fail-on`); 2 bad input or usage.

mod args;
mod audit;
mod convert;
mod fleet;
mod info;
mod mismatch;
mod oscillation;
mod output;
mod replay;
mod segment;
mod simulate;
mod validate;

pub use args::{Cli, Command};

use clap::Parser;

/// Run the binary: parse `std::env::args`, dispatch, map the outcome to an
/// exit code. Errors are printed once, on one line, as `error: …`.
pub fn main() -> std::process::ExitCode {
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            let _ = e.print();
            return std::process::ExitCode::from(code);
        }
    };
    match dispatch(&cli) {
        Ok(code) => std::process::ExitCode::from(code),
        Err(e) => {
            if is_broken_pipe(&e) {
                return std::process::ExitCode::SUCCESS;
            }
            eprintln!("error: {}", one_line(&format!("{e:#}")));
            std::process::ExitCode::from(2)
        }
    }
}

/// Run one parsed command; returns the exit code on success.
pub fn dispatch(cli: &Cli) -> anyhow::Result<u8> {
    match &cli.command {
        Command::Info(a) => info::run(a, &cli.global),
        Command::Convert(a) => convert::run(a, &cli.global),
        Command::Segment(a) => segment::run(a, &cli.global),
        Command::Replay(a) => replay::run(a, &cli.global),
        Command::Oscillation(a) => oscillation::run(a, &cli.global),
        Command::Simulate(a) => simulate::run(a, &cli.global),
        Command::Validate(a) => validate::run(a, &cli.global),
        Command::Mismatch(a) => mismatch::run(a, &cli.global),
        Command::Audit(a) => audit::run(a, &cli.global),
    }
}

fn one_line(s: &str) -> String {
    s.lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ")
}

fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>().is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
            || c.downcast_ref::<crate::Error>()
                .is_some_and(|f| matches!(f.kind(), crate::Error::Io(io) if io.kind() == std::io::ErrorKind::BrokenPipe))
    })
}
