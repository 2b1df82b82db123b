//! The sample logs as acceptance tests: each analysis command through the
//! binary with `--json` on every sample log it applies to, each verdict
//! against the log's `truth.json`; where a method cannot get the truth (a
//! documented limit), the caveat in the output is checked instead.

mod models;
mod oscillation;
