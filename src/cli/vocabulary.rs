//! One vocabulary across the commands, checked: an option name means the
//! same in every command that has it; `docs/cli.md` lists every option clap
//! knows, with the commands that take it and clap's defaults; the library
//! names options by key, never by flag, and knows no clap.

use std::collections::{BTreeMap, BTreeSet};

use clap::{ArgAction, CommandFactory};

use super::Cli;

/// Options whose meaning is the same everywhere but whose help names the
/// command's own schema, sections, defaults or findings; docs/cli.md lists
/// the same names under "Phrased per command".
const PER_COMMAND: &[&str] = &[
    "--alpha",
    "--fail-on",
    "--identify",
    "--json",
    "--loop",
    "--max-fill",
    "--options",
    "--out",
    "--plant",
    "--reference",
    "--span",
    "--step",
    "--window",
];

/// One use of an option: the command, its value names (empty for a switch)
/// and its help.
struct Use {
    command: String,
    values: String,
    help: String,
}

fn uses() -> BTreeMap<String, Vec<Use>> {
    let mut cmd = Cli::command();
    cmd.build();
    let mut out: BTreeMap<String, Vec<Use>> = BTreeMap::new();
    for sc in cmd.get_subcommands().filter(|c| c.get_name() != "help") {
        // clap's own --help and --version word their help by what the command has.
        for a in sc
            .get_arguments()
            .filter(|a| !matches!(a.get_action(), ArgAction::Help | ArgAction::HelpShort | ArgAction::HelpLong | ArgAction::Version))
        {
            let Some(long) = a.get_long() else { continue };
            let values = if a.get_action().takes_values() {
                a.get_value_names().map_or_else(|| a.get_id().as_str().to_uppercase(), |v| v.join(" "))
            } else {
                String::new()
            };
            let help = a.get_help().map(ToString::to_string).unwrap_or_default();
            out.entry(format!("--{long}")).or_default().push(Use { command: sc.get_name().to_string(), values, help });
        }
    }
    out
}

fn commands() -> BTreeSet<String> {
    Cli::command().get_subcommands().map(|c| c.get_name().to_string()).collect()
}

/// The rows of docs/cli.md's table: option → (commands, default cell).
fn documented() -> (BTreeMap<String, (BTreeSet<String>, String)>, BTreeSet<String>) {
    let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/docs/cli.md")).expect("docs/cli.md");
    let mut rows = BTreeMap::new();
    for line in text.lines().filter(|l| l.starts_with("| `--")) {
        let cells: Vec<&str> = line.trim_matches('|').split('|').map(str::trim).collect();
        assert_eq!(cells.len(), 5, "docs/cli.md: option, commands, meaning, default, unit: {line}");
        let name = cells[0].split('`').nth(1).expect("`--name`").to_string();
        let cmds = if cells[1] == "all" { commands() } else { cells[1].split(',').map(|c| c.trim().to_string()).collect() };
        assert!(rows.insert(name.clone(), (cmds, cells[3].to_string())).is_none(), "docs/cli.md lists {name} twice");
    }
    let per_command = text
        .lines()
        .find_map(|l| l.strip_prefix("Phrased per command: "))
        .expect("docs/cli.md: a 'Phrased per command: ' line")
        .split(',')
        .map(|s| s.trim().trim_end_matches('.').trim_matches('`').to_string())
        .collect();
    (rows, per_command)
}

#[test]
fn one_name_one_meaning() {
    let mut bad = Vec::new();
    for (name, us) in uses() {
        let values: BTreeSet<&str> = us.iter().map(|u| u.values.as_str()).collect();
        if values.len() > 1 {
            bad.push(format!("{name}: values {values:?} in {:?}", us.iter().map(|u| (&u.command, &u.values)).collect::<Vec<_>>()));
        }
        let helps: BTreeSet<&str> = us.iter().map(|u| u.help.as_str()).collect();
        match (helps.len() > 1, PER_COMMAND.contains(&name.as_str())) {
            (true, false) => bad.push(format!(
                "{name}: phrased differently in {:?}; make the help one text or, for the same meaning in the command's words, add it to PER_COMMAND and docs/cli.md",
                us.iter().map(|u| &u.command).collect::<Vec<_>>()
            )),
            (false, true) if us.len() > 1 => bad.push(format!("{name}: phrased alike everywhere; drop it from PER_COMMAND")),
            _ => {}
        }
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

#[test]
fn docs_cli_md_lists_every_option() {
    let (rows, per_command) = documented();
    let uses = uses();
    let mut bad = Vec::new();
    for (name, us) in &uses {
        let cmds: BTreeSet<String> = us.iter().map(|u| u.command.clone()).collect();
        match rows.get(name) {
            None => bad.push(format!("{name} ({}) is not in docs/cli.md", cmds.iter().cloned().collect::<Vec<_>>().join(", "))),
            Some((doc, _)) if *doc != cmds => bad.push(format!("{name}: docs/cli.md says {doc:?}, clap has {cmds:?}")),
            Some(_) => {}
        }
    }
    for name in rows.keys().filter(|n| !uses.contains_key(*n)) {
        bad.push(format!("docs/cli.md lists {name}, which no command has"));
    }
    // clap's own defaults (the rest are the library's, written in the help).
    let mut cmd = Cli::command();
    cmd.build();
    for a in cmd.get_subcommands().flat_map(|c| c.get_arguments()).filter(|a| a.get_action().takes_values()) {
        let (Some(long), Some((_, cell))) = (a.get_long(), a.get_long().and_then(|l| rows.get(&format!("--{l}")))) else { continue };
        for d in a.get_default_values().iter().map(|d| d.to_string_lossy()) {
            if !cell.contains(d.as_ref()) {
                bad.push(format!("--{long}: clap's default {d} is not in the default column ({cell})"));
            }
        }
    }
    let ours: BTreeSet<String> = PER_COMMAND.iter().map(|s| s.to_string()).collect();
    if per_command != ours {
        bad.push(format!("docs/cli.md 'Phrased per command' {per_command:?} differs from PER_COMMAND {ours:?}"));
    }
    assert!(bad.is_empty(), "{}", bad.join("\n"));
}

/// The library's sources: every `.rs` file under `src/` but `src/cli/`.
fn library_sources() -> String {
    fn walk(dir: &std::path::Path, out: &mut String) {
        for e in std::fs::read_dir(dir).expect("src/").flatten() {
            let p = e.path();
            if p.is_dir() && !p.ends_with("cli") {
                walk(&p, out);
            } else if p.extension().is_some_and(|x| x == "rs") {
                out.push_str(&std::fs::read_to_string(&p).expect("a source file"));
            }
        }
    }
    let mut out = String::new();
    walk(std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/src")), &mut out);
    out
}

#[test]
fn the_library_names_keys_and_knows_no_clap() {
    let lib = library_sources();
    for (key, _) in super::keys::FLAGS {
        assert!(lib.contains(&format!("\"{key}\"")), "cli::keys::FLAGS has {key}, which no library error names");
    }
    assert!(!lib.contains("option: \"--") && !lib.contains("bad(\"--"), "a library error names a flag instead of a key");
    assert!(!lib.contains("clap"), "clap outside src/cli");
}
