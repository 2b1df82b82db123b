//! The command line: parse, call the library, print. Thin on purpose: every
//! computation lives in the library so tests and other front ends share it.
//!
//! - `args`: the clap types (and the CLI's own value enums);
//! - `commands/<command>.rs`: one file per command; commands never use each
//!   other, they share
//! - `load` (the log, the plant file, the options file with the flags on
//!   top, the windows) and `output` (progress, JSON documents, `-o DIR`
//!   files, recordings), and `fleet` (many logs: the glue around
//!   [`crate::fleet`]);
//! - [`keys`]: the one table from the library's option keys to the flags;
//! - `vocabulary` (tests): one meaning per option name, and `docs/cli.md`
//!   lists them all.
//!
//! Exit codes: 0 ok; 1 findings above alarm thresholds (when asked with
//! `--fail-on`); 2 bad input or usage.

mod args;
mod commands;
mod fleet;
pub mod keys;
mod load;
mod output;
#[cfg(test)]
mod vocabulary;

pub use args::{Cli, Command};

use clap::{CommandFactory, FromArgMatches};

/// Run the binary: parse `std::env::args`, dispatch, map the outcome to an
/// exit code. Errors are printed once, on one line, as `error: …`.
pub fn main() -> std::process::ExitCode {
    let cmd = Cli::command();
    let parsed = cmd.clone().try_get_matches().and_then(|m| {
        let mut cli = Cli::from_arg_matches(&m)?;
        cli.global.typed = keys::typed(&cmd, &m);
        Ok(cli)
    });
    let cli = match parsed {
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

/// Run one parsed command; returns the exit code on success. A bad option
/// is named as the user gave it ([`keys::name_flag`]).
pub fn dispatch(cli: &Cli) -> anyhow::Result<u8> {
    let g = &cli.global;
    let r = match &cli.command {
        Command::Info(a) => commands::info::run(a, &cli.global),
        Command::Convert(a) => commands::convert::run(a, &cli.global),
        Command::Segment(a) => commands::segment::run(a, &cli.global),
        Command::Replay(a) => commands::replay::run(a, &cli.global),
        Command::Oscillation(a) => commands::oscillation::run(a, &cli.global),
        Command::Simulate(a) => commands::simulate::run(a, &cli.global),
        Command::Validate(a) => commands::validate::run(a, &cli.global),
        Command::Mismatch(a) => commands::mismatch::run(a, &cli.global),
        Command::Audit(a) => commands::audit::run(a, &cli.global),
        Command::Stiction(a) => commands::stiction::run(a, &cli.global),
    };
    r.map_err(|e| keys::name_flag_in(e, g))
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
