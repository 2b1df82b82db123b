//! Diagnostics: pure functions from windows (and the plant) to findings.
