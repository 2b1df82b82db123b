//! Diagnostics: pure functions from windows (and the plant) to findings.
//!
//! # A map of the diagnostics
//!
//! Each family has kernels (pure functions of slices or one window, named
//! `run` where a family has one entry point) and one **driver over a log**,
//! always called `analyse(frame, plant, …, options)`: it picks the tags and
//! models from the plant file, bridges short gaps, calls the kernels and
//! returns one serialisable report. Sinks draw or tabulate that report and
//! compute nothing ([`crate::sink::Sink`], [`crate::sink::findings`]).
//!
//! | family | thesis | kernels | driver over a log | report | sink writers |
//! | --- | --- | --- | --- | --- | --- |
//! | oscillation | ch. 2, Eqs. 2.1–2.13; OCI Eq. 3.1 | [`oscillation::spectral_envelope`], [`oscillation::find_peaks`], [`oscillation::categorise`], [`oscillation::oci`], [`oscillation::spectral_pca`]; [`oscillation::run`] for one window | [`plantwide::analyse`] | [`plantwide::OscillationReport`] (`windows`, `diagnosis`) | `Sink::write_oscillation`, `findings::oscillation_table` |
//! | nonlinearity, stiction | §3.2.1 (bicoherence, NGI/NLI, pv–op ellipse) | [`nonlinearity::bicoherence`], [`nonlinearity::fit_ellipse`], [`nonlinearity::diagnose_loop`] | [`plantwide::analyse`] (per loop) | `OscillationReport::loops` | `Sink::write_oscillation`, `findings::oscillation_table` |
//! | topology | §3.3–3.5, Eqs. 3.3–3.4 | [`topology::Digraph::power`], [`topology::Digraph::reachability`], [`topology::Digraph::root_causes`] | [`plantwide::analyse`]; [`plantwide::no_data`] without a log | `OscillationReport::reachability`, `diagnosis[].digraph_candidates` | `Sink::write_oscillation` |
//! | model-plant mismatch | ch. 4, Eqs. 4.5–4.22, Table 4.1 | [`mismatch::parity_matrices`], [`mismatch::left_null_space`], [`mismatch::run`], [`mismatch::isolate`] | [`mismatch::app::analyse`] (one MPC application) | [`mismatch::app::AppMismatch`] | `Sink::write_mismatch` |
//! | model validation | ch. 5 (Eqs. 5.13, 5.28, CUSUM); §6.4 (Props. 6.4.1–6.4.3); §6.5 (FM, RMQI) | [`validation::divergence::run`], [`validation::cusum::LowerCusum::run`], [`validation::robust::run`], [`validation::fm::run`] | [`validation::loops::analyse`] (every loop with a model) | [`validation::loops::ValidationReport`] | `Sink::write_validation`, `findings::validation_table` |
//! | MPC audit | ch. 7: Eqs. 7.2–7.8, §7.4 (service factor, limits), §7.4.2 (cause, PID layer), §7.7 (re-identification) | [`mpc::fit::quality`], [`mpc::limits::activation`], [`mpc::limits::violations`], [`mpc::limits::variance_on_off`], [`mpc::cause::run`], [`mpc::regulatory::kpis`], [`mpc::reident::reidentify`] | [`mpc::analyse`] (every application, the whole log and each calendar window) | [`mpc::AuditReport`] | `Sink::write_audit`, `sink::report::write_report`, `findings::audit_table` |
//!
//! [`alarm`] holds the alarm intervals (a stated persistence rule) that
//! every family uses.

pub mod alarm;
pub mod mismatch;
pub mod mpc;
pub mod nonlinearity;
pub mod oscillation;
pub mod plantwide;
pub mod stiction;
pub mod topology;
pub mod validation;
