//! Option names. The library names a bad setting by its key in an
//! `--options` file (`oscillation.categorise.alpha`, `divergence.lambda`,
//! `max_fill`; a setting no file holds by its parameter: `loop`, `app`,
//! `tags`), never by a flag. [`FLAGS`] is the one table from those keys to
//! the flags that set them, so an error names what the user typed: the flag
//! when the value came from one, the key (and the file) when it came from an
//! options file.

use clap::parser::ValueSource;

use super::args::Global;
use crate::error::Error;

/// Library key → the flag that sets it, for every command that has the
/// flag. A key is renamed only when its flag was typed.
pub const FLAGS: &[(&str, &str)] = &[
    // Read and grid (every command that reads a log).
    ("tags", "--tags"),
    ("period_ns", "--period"),
    ("time_format", "--time-format"),
    ("timezone", "--timezone"),
    // oscillation, replay: `PlantwideOptions` and the windows.
    ("oscillation.categorise.alpha", "--alpha"),
    ("oscillation.envelope.form", "--form"),
    ("window", "--window"),
    ("max_fill", "--max-fill"),
    // validate: `ValidationOptions` (the periods are set from the flags).
    ("divergence.lambda", "--lambda"),
    ("divergence.model_reference", "--reference"),
    ("divergence.sigma_reference", "--sigma-reference"),
    ("robust.gamma", "--gamma"),
    ("robust.window_len", "--window"),
    ("robust.step", "--step"),
    ("loop", "--loop"),
    ("identify", "--identify"),
    // mismatch: `AppOptions`.
    ("app", "--app"),
    ("reference", "--reference"),
    ("mismatch.alpha", "--alpha"),
    ("mismatch.k_f", "--kf"),
    ("mismatch.order", "--parity-order"),
    ("mismatch.ewma_lambda", "--ewma"),
    ("mismatch.min_run", "--min-run"),
    ("n4sid", "--order"),
    // Fleets.
    ("logs", "LOG"),
    ("manifest", "--manifest"),
    ("entry", "--entry"),
    ("memory_budget", "--memory-budget"),
];

/// The flag that sets `key`, if any.
pub fn flag(key: &str) -> Option<&'static str> {
    FLAGS.iter().find(|(k, _)| *k == key).map(|&(_, f)| f)
}

/// `e` with a [`Error::BadOption`] naming the flag instead of the key when
/// that flag was typed (`g.typed`); anything else unchanged.
pub fn name_flag(e: Error, g: &Global) -> Error {
    match e {
        Error::BadOption { option, detail } => {
            let option = flag(option).filter(|f| g.typed.iter().any(|t| t == f)).unwrap_or(option);
            Error::BadOption { option, detail }
        }
        Error::WithPath { path, err } => Error::WithPath { path, err: Box::new(name_flag(*err, g)) },
        e => e,
    }
}

/// [`name_flag`] on a command's error, when it is a library error with no
/// context added (the options-file errors with a hint keep theirs: their
/// keys come from the file).
pub fn name_flag_in(e: anyhow::Error, g: &Global) -> anyhow::Error {
    if e.chain().count() == 1 && e.downcast_ref::<Error>().is_some() {
        match e.downcast::<Error>() {
            Ok(err) => name_flag(err, g).into(),
            Err(e) => e,
        }
    } else {
        e
    }
}

/// How an argument is named to the user: `--long`, else its value name (`LOG`).
pub fn name(a: &clap::Arg) -> String {
    match a.get_long() {
        Some(l) => format!("--{l}"),
        None => a.get_value_names().and_then(|v| v.first()).map_or_else(|| a.get_id().to_string(), ToString::to_string),
    }
}

/// The flags typed on the command line (`--long`, or the value name of a
/// positional argument such as `LOG`), subcommands included.
pub fn typed(cmd: &clap::Command, m: &clap::ArgMatches) -> Vec<String> {
    let mut out: Vec<String> =
        cmd.get_arguments().filter(|a| m.value_source(a.get_id().as_str()) == Some(ValueSource::CommandLine)).map(name).collect();
    if let Some((name, sub)) = m.subcommand()
        && let Some(c) = cmd.find_subcommand(name)
    {
        out.extend(typed(c, sub));
    }
    out
}

#[cfg(test)]
mod tests {
    use clap::{CommandFactory, FromArgMatches};

    use super::*;
    use crate::cli::Cli;

    fn global(args: &[&str]) -> Global {
        let m = Cli::command().try_get_matches_from(args).unwrap();
        let mut cli = Cli::from_arg_matches(&m).unwrap();
        cli.global.typed = typed(&Cli::command(), &m);
        cli.global
    }

    #[test]
    fn typed_flags_and_positionals() {
        let g = global(&["forensics", "oscillation", "a.mcap", "b.mcap", "--max-fill", "0.1", "-q"]);
        assert_eq!(g.typed, ["--quiet", "LOG", "--max-fill"]);
    }

    #[test]
    fn a_key_becomes_its_flag_only_when_typed() {
        let bad = || Error::BadOption { option: "max_fill", detail: "2 is not a fraction in [0, 1]".into() };
        let typed = global(&["forensics", "oscillation", "a.mcap", "--max-fill", "2"]);
        assert_eq!(name_flag(bad(), &typed).to_string(), "--max-fill: 2 is not a fraction in [0, 1]");
        let from_file = global(&["forensics", "oscillation", "a.mcap", "--options", "o.toml"]);
        assert_eq!(name_flag(bad().at_path("o.toml"), &from_file).to_string(), "o.toml: max_fill: 2 is not a fraction in [0, 1]");
        let wrapped = name_flag_in(anyhow::Error::from(bad().at_path("p.toml")), &typed);
        assert_eq!(wrapped.to_string(), "p.toml: --max-fill: 2 is not a fraction in [0, 1]");
    }

    #[test]
    fn every_flag_of_the_table_exists() {
        let cmd = Cli::command();
        let mut known = std::collections::BTreeSet::new();
        for c in std::iter::once(&cmd).chain(cmd.get_subcommands()) {
            known.extend(c.get_arguments().map(name));
        }
        for (key, f) in FLAGS {
            assert!(known.contains(*f), "{key} → {f}: no such flag");
            assert!(!key.starts_with('-'), "{key}: a key, not a flag");
        }
    }
}
