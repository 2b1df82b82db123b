//! Many logs, one job per log: the list of logs ([`manifest`]), what each
//! job is expected to need and what may be spent ([`memory`]), and the
//! scheduler that runs the jobs within both ([`schedule`](mod@schedule)). The commands
//! that run over a fleet (`audit`, `oscillation`, `validate`) and the
//! hive-partitioned findings ([`crate::sink::findings::write_hive`]) are
//! the CLI's; docs/fleet.md describes the whole.
//!
//! The rules, in one place:
//! - A run is a fleet when a manifest is given or more than one log; one
//!   log keeps the single-log behaviour byte for byte.
//! - Jobs start in manifest order. A job starts when fewer than `jobs` run
//!   and the running jobs' estimated memory plus its own fits in the
//!   budget; when nothing runs it starts whatever its estimate (a log
//!   bigger than the budget runs alone). Estimate = 64 MiB + 64 B × samples,
//!   samples from the file's metadata ([`estimate_bytes`]).
//! - A failing log does not stop the others; results come back in manifest
//!   order whatever the number of jobs.
//! - Exit code: 2 when any log was bad input, else 1 when any log hit
//!   `--fail-on`, else 0 ([`exit_code`]).

pub mod manifest;
pub mod memory;
pub mod schedule;

pub use manifest::{Entry, ManifestEntry, entries, read_manifest, safe_name};
pub use memory::{available_memory, budget, estimate_bytes, human_bytes, parse_size};
pub use schedule::schedule;

/// The exit code of a fleet from its logs' codes (0 ok, 1 `--fail-on`, 2
/// bad input): 2 when any log is 2, else the largest.
pub fn exit_code(codes: impl IntoIterator<Item = u8>) -> u8 {
    codes.into_iter().fold(0, |acc, c| if acc == 2 || c == 2 { 2 } else { acc.max(c) })
}

#[cfg(test)]
mod tests {
    use super::exit_code;

    #[test]
    fn bad_input_wins_then_fail_on() {
        assert_eq!(exit_code([]), 0);
        assert_eq!(exit_code([0, 1, 0]), 1);
        assert_eq!(exit_code([1, 2, 1]), 2);
        assert_eq!(exit_code([2, 0]), 2);
        assert_eq!(exit_code([0, 0]), 0);
    }
}
