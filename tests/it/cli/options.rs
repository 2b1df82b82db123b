//! `--options` files, one rule for every section of every command: each key
//! an options file can hold is accepted (the defaults written out read back
//! as the defaults) and each key misspelt is refused, in whichever section
//! it sits. The documents are what `forensics … --options FILE` parses
//! (`toml::from_str` of the command's options type), and one misspelt
//! `[divergence]` key goes through the binary.

use crate::common::{assert_bad_input, bin, small_log, tmp, write};
use forensics::diag::mismatch::MismatchOptions;
use forensics::diag::mismatch::app::AppOptions;
use forensics::diag::mpc::audit::AuditOptions;
use forensics::diag::plantwide::PlantwideOptions;
use forensics::diag::validation::loops::ValidationOptions;
use forensics::model::ident::n4sid::N4sidOptions;
use toml::{Table, Value};

/// Every leaf key of `t`, dotted.
fn leaves(t: &Table, prefix: &str, out: &mut Vec<String>) {
    for (k, v) in t {
        let key = if prefix.is_empty() { k.clone() } else { format!("{prefix}.{k}") };
        match v {
            Value::Table(sub) => leaves(sub, &key, out),
            _ => out.push(key),
        }
    }
}

/// `t` with the leaf `key` renamed to a misspelling of it.
fn misspelt(t: &Table, key: &str) -> Table {
    let mut t = t.clone();
    let parts: Vec<&str> = key.split('.').collect();
    let mut at = &mut t;
    for p in &parts[..parts.len() - 1] {
        at = at.get_mut(*p).and_then(Value::as_table_mut).unwrap();
    }
    let last = parts[parts.len() - 1];
    let v = at.remove(last).unwrap();
    at.insert(format!("{last}x"), v);
    t
}

/// Merge `extra` (settings whose default is "none", so the defaults do not
/// write them) into `t`.
fn merge(t: &mut Table, extra: &str) {
    fn go(t: &mut Table, e: Table) {
        for (k, v) in e {
            match (t.get_mut(&k), v) {
                (Some(Value::Table(a)), Value::Table(b)) => go(a, b),
                (_, v) => {
                    t.insert(k, v);
                }
            }
        }
    }
    go(t, extra.parse::<Table>().unwrap());
}

/// The rule for one command's options type.
fn one_rule<T: serde::de::DeserializeOwned + PartialEq + std::fmt::Debug + Default>(what: &str, doc: Table, extra: &str) {
    let text = toml::to_string(&doc).unwrap();
    let back: T = toml::from_str(&text).unwrap_or_else(|e| panic!("{what}: the defaults written out are refused: {e}\n{text}"));
    assert_eq!(back, T::default(), "{what}: the defaults written out read back differently");
    let mut doc = doc;
    merge(&mut doc, extra);
    toml::from_str::<T>(&toml::to_string(&doc).unwrap()).unwrap_or_else(|e| panic!("{what}: {extra} refused: {e}"));
    let mut keys = Vec::new();
    leaves(&doc, "", &mut keys);
    assert!(keys.len() > 5, "{what}: {keys:?}");
    let accepted: Vec<&String> =
        keys.iter().filter(|k| toml::from_str::<T>(&toml::to_string(&misspelt(&doc, k)).unwrap()).is_ok()).collect();
    assert!(accepted.is_empty(), "{what}: misspelt keys accepted: {accepted:?}");
}

fn table<S: serde::Serialize>(x: &S) -> Table {
    toml::to_string(x).unwrap().parse().unwrap()
}

#[test]
fn validate_sections() {
    one_rule::<ValidationOptions>(
        "validate",
        table(&ValidationOptions::default()),
        r#"
[divergence]
target_from_reference = false
structure = "closed_loop"
orders = { na = 0, nb = 30, nc = 0, nd = 10, nf = 0, nk = 4 }
[fm]
ar_order = 4
window_len = 2048
"#,
    );
}

#[test]
fn mismatch_sections() {
    let mut doc = Table::new();
    doc.insert("max_fill".into(), Value::Float(AppOptions::default().max_fill));
    doc.insert("mismatch".into(), Value::Table(table(&MismatchOptions::default())));
    doc.insert("n4sid".into(), Value::Table(table(&N4sidOptions::default())));
    one_rule::<AppOptions>("mismatch", doc, "[mismatch]\norder = 2\nk_f = 600\n[n4sid]\norder = 4\n");
}

#[test]
fn oscillation_and_audit_sections() {
    one_rule::<PlantwideOptions>("oscillation", table(&PlantwideOptions::default()), "");
    one_rule::<AuditOptions>("audit", table(&AuditOptions::default()), "");
}

/// `[divergence] target_from_reference = false` is what the run uses, and a
/// misspelt `[divergence]` key is refused naming it, as a `[robust]` one is.
#[test]
fn divergence_keys_through_the_binary() {
    let dir = tmp();
    let log = write(dir.path(), "l.mcap", &small_log(100), forensics::source::Format::Mcap);
    let plant = dir.path().join("p.toml");
    std::fs::write(&plant, "[[loops]]\nname = \"L\"\npv = \"LC1.pv\"\nop = \"LC1.op\"\n").unwrap();
    for (section, key) in [("divergence", "lamda"), ("robust", "gama"), ("divergence.cusum", "h_sigma")] {
        let opts = dir.path().join(format!("{key}.toml"));
        std::fs::write(&opts, format!("[{section}]\n{key} = 0.5\n")).unwrap();
        assert_bad_input(bin().args(["validate", "all"]).arg(&log).arg("--plant").arg(&plant).arg("--options").arg(&opts), &[key]);
    }
    let mut o: ValidationOptions = toml::from_str("[divergence]\ntarget_from_reference = false\n").unwrap();
    assert_eq!(o.divergence.target_from_reference, Some(false));
    o = toml::from_str("[divergence]\nlambda = 0.95\n").unwrap();
    assert_eq!(o.divergence.target_from_reference, None, "unset: validate takes its default (true)");
}
