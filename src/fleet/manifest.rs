//! The logs of a fleet: a manifest (TOML `[[log]]` tables or CSV) or the
//! logs named on the command line, resolved to [`Entry`]s with their plant
//! files, output folder names and stable identities.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde::Deserialize;

use crate::error::{Error, Result};
use crate::plant::Plant;

/// One log of a manifest, as written (`schemas/fleet-manifest.schema.json`).
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ManifestEntry {
    /// The log, relative to the manifest's folder unless absolute.
    pub path: String,
    /// Its plant file, relative as `path`.
    pub plant: Option<String>,
    /// The plant's name in partitions and output folders.
    pub plant_name: Option<String>,
    /// Application label of rows that belong to no MPC application.
    pub app: Option<String>,
}

/// The manifest as written (TOML).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct ManifestFile {
    #[serde(default)]
    log: Vec<ManifestEntry>,
}

/// The columns a CSV manifest may have.
const COLUMNS: [&str; 4] = ["path", "plant", "plant_name", "app"];

fn bad(option: &'static str, detail: String) -> Error {
    Error::BadOption { option, detail }
}

/// Read a manifest: TOML (`[[log]]` tables with `path`, `plant`,
/// `plant_name`, `app`) or, for a `.csv` name, CSV with a header naming
/// those columns.
///
/// # Errors
/// [`Error::BadOption`] (`manifest`) with the file's path for a syntax
/// error, an unknown key or column, a missing path, or no log at all.
pub fn read_manifest(path: &Path) -> Result<Vec<ManifestEntry>> {
    let text = std::fs::read_to_string(path).map_err(|e| Error::Io(e).at_path(path))?;
    let is_csv = path.extension().and_then(|e| e.to_str()).is_some_and(|e| e.eq_ignore_ascii_case("csv"));
    let entries = if is_csv {
        parse_csv(&text).map_err(|d| bad("manifest", d).at_path(path))?
    } else {
        toml::from_str::<ManifestFile>(text.trim_start_matches('\u{feff}'))
            .map_err(|e| bad("manifest", format!("{}; hint: see docs/fleet.md for the format", one_line(&e.to_string()))).at_path(path))?
            .log
    };
    if entries.is_empty() {
        return Err(bad("manifest", "lists no log; hint: add [[log]] tables with a path (docs/fleet.md)".into()).at_path(path));
    }
    Ok(entries)
}

fn one_line(s: &str) -> String {
    s.lines().map(str::trim).filter(|l| !l.is_empty()).collect::<Vec<_>>().join(" ")
}

/// A CSV manifest (RFC 4180 through the `csv` crate: quoted fields with
/// commas, quotes or line breaks, CRLF, a UTF-8 BOM); `#` lines are
/// comments, blank lines are skipped, fields are trimmed, empty ones absent.
fn parse_csv(text: &str) -> Result<Vec<ManifestEntry>, String> {
    let text = text.trim_start_matches('\u{feff}');
    let mut r = csv::ReaderBuilder::new().comment(Some(b'#')).trim(csv::Trim::All).flexible(true).from_reader(text.as_bytes());
    let header = r.headers().map_err(|e| format!("header: {e}"))?.clone();
    if header.is_empty() {
        return Ok(Vec::new());
    }
    let mut col = BTreeMap::new();
    for (i, h) in header.iter().enumerate() {
        let h = h.to_ascii_lowercase();
        if !COLUMNS.contains(&h.as_str()) {
            return Err(format!("header: unknown column '{h}'; hint: the columns are path, plant, plant_name, app (docs/fleet.md)"));
        }
        col.insert(h, i);
    }
    if !col.contains_key("path") {
        return Err("header: no 'path' column; hint: the first line names the columns, e.g. path,plant,plant_name,app".into());
    }
    let mut out = Vec::new();
    for rec in r.records() {
        let rec = rec.map_err(|e| e.to_string())?;
        let line = rec.position().map_or(0, |p| line_of(text, p.byte() as usize));
        if rec.len() > header.len() {
            return Err(format!("line {line}: {} fields but the header has {}", rec.len(), header.len()));
        }
        let get = |k: &str| col.get(k).and_then(|&i| rec.get(i)).filter(|v| !v.is_empty()).map(str::to_string);
        let Some(path) = get("path") else { return Err(format!("line {line}: empty path")) };
        out.push(ManifestEntry { path, plant: get("plant"), plant_name: get("plant_name"), app: get("app") });
    }
    Ok(out)
}

/// The file's line of a record the reader says starts at `byte`: the
/// reader counts neither the comment nor the blank lines it skipped, and
/// places the record where it started looking, before them.
fn line_of(text: &str, byte: usize) -> usize {
    let before = text.get(..byte).map_or(0, |t| t.matches('\n').count());
    let skipped =
        text.get(byte..).unwrap_or_default().lines().take_while(|l| l.trim().is_empty() || l.trim_start().starts_with('#')).count();
    before + skipped + 1
}

/// One log of a fleet, resolved.
#[derive(Debug, Clone)]
pub struct Entry {
    /// The log as written in the manifest or on the command line.
    pub shown: String,
    /// The log's path (relative paths resolved against the manifest's folder).
    pub log: PathBuf,
    /// Its plant file (the manifest's, else the default plant).
    pub plant: Option<PathBuf>,
    /// Plant name for the partitions and output folders (default: the plant
    /// file's `name`, else its file stem).
    pub plant_name: Option<String>,
    /// Application label of rows that belong to no MPC application.
    pub app: Option<String>,
    /// The per-log folder name under `DIR/<plant>/`: the log's file stem,
    /// with a hash of the path when two logs of the list share a stem.
    pub stem: String,
    /// Stable identity of the log (hash of its path), in partition file names.
    pub id: String,
}

impl Entry {
    /// The plant name of the log: the manifest's, else the plant file's
    /// `name`, else the plant file's stem.
    pub fn plant_name(&self, plant: Option<&Plant>) -> Option<String> {
        self.plant_name
            .clone()
            .or_else(|| plant.and_then(|p| p.file.name.clone()))
            .or_else(|| self.plant.as_ref().and_then(|p| p.file_stem()).map(|s| s.to_string_lossy().trim_end_matches(".plant").to_string()))
    }

    /// The per-log folder: `out/<plant>/<log stem>/`.
    pub fn dir(&self, out: &Path, plant_name: Option<&str>) -> PathBuf {
        out.join(plant_name.map_or_else(|| "no-plant".to_string(), safe_name)).join(&self.stem)
    }
}

/// FNV-1a, 64 bits: a stable short identity of a path (no new dependency).
fn fnv(s: &str) -> u64 {
    s.bytes().fold(0xcbf2_9ce4_8422_2325_u64, |h, b| (h ^ u64::from(b)).wrapping_mul(0x0100_0000_01b3))
}

/// A file-system-safe folder name: letters, digits, `.`, `_`, `-` and
/// non-ASCII kept, everything else `_`; never empty, never `.`/`..`.
pub fn safe_name(s: &str) -> String {
    let mut out: String =
        s.chars().map(|c| if c.is_ascii_alphanumeric() || matches!(c, '.' | '_' | '-') || !c.is_ascii() { c } else { '_' }).collect();
    if out.is_empty() || out.chars().all(|c| c == '.') {
        out = format!("_{out}");
    }
    out
}

/// As listed: shown, path, plant, plant name, app.
type Listed = (String, PathBuf, Option<PathBuf>, Option<String>, Option<String>);

/// The entries of a fleet run: the manifest's (paths resolved against its
/// folder, `plant` as the default plant file) or `logs`; with `entry`
/// (1-based, or a log's path as written) only that one.
///
/// # Errors
/// As [`read_manifest`]; [`Error::BadOption`] for a log listed twice
/// (`manifest`, or `logs` without a manifest) and for an `entry` that is
/// not in the list (`entry`).
pub fn entries(manifest: Option<&Path>, logs: &[PathBuf], plant: Option<&Path>, entry: Option<&str>) -> Result<Vec<Entry>> {
    let listed: Vec<Listed> = match manifest {
        Some(m) => {
            let base = m.parent().map(Path::to_path_buf).unwrap_or_default();
            read_manifest(m)?
                .into_iter()
                .map(|e| {
                    let plant = e.plant.map(|p| base.join(p)).or_else(|| plant.map(Path::to_path_buf));
                    (e.path.clone(), base.join(&e.path), plant, e.plant_name, e.app)
                })
                .collect()
        }
        None => logs.iter().map(|l| (l.display().to_string(), l.clone(), plant.map(Path::to_path_buf), None, None)).collect(),
    };
    let mut seen = BTreeMap::new();
    for (i, (shown, log, ..)) in listed.iter().enumerate() {
        if let Some(j) = seen.insert(log.clone(), i) {
            return Err(match manifest {
                Some(m) => {
                    bad("manifest", format!("'{shown}' is listed twice (entries {} and {}); hint: list each log once", j + 1, i + 1))
                        .at_path(m)
                }
                None => bad("logs", format!("'{shown}' is given twice; hint: name each log once")),
            });
        }
    }
    let stem = |p: &Path| safe_name(&p.file_stem().map(|s| s.to_string_lossy().into_owned()).unwrap_or_default());
    let mut stems: BTreeMap<String, usize> = BTreeMap::new();
    for (_, log, ..) in &listed {
        *stems.entry(stem(log)).or_default() += 1;
    }
    let mut out = Vec::new();
    for (shown, log, plant, plant_name, app) in listed {
        let key = std::fs::canonicalize(&log).unwrap_or_else(|_| log.clone()).display().to_string();
        let id = format!("{:016x}", fnv(&key));
        let s = stem(&log);
        let stem = if stems[&s] > 1 { format!("{s}-{}", &id[..8]) } else { s };
        out.push(Entry { shown, log, plant, plant_name, app, stem, id });
    }
    if let Some(sel) = entry {
        let pick = match sel.parse::<usize>() {
            Ok(n) if (1..=out.len()).contains(&n) => Some(n - 1),
            Ok(n) => return Err(bad("entry", format!("{n} is not an entry of the manifest (1..{})", out.len()))),
            Err(_) => out.iter().position(|e| e.shown == sel || e.log == Path::new(sel)),
        };
        let Some(k) = pick else {
            return Err(bad(
                "entry",
                format!("'{sel}' is not a log of the manifest; hint: give its 1-based number or its path as written"),
            ));
        };
        out = vec![out.swap_remove(k)];
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(path: &str, plant: Option<&str>, plant_name: Option<&str>, app: Option<&str>) -> ManifestEntry {
        ManifestEntry { path: path.into(), plant: plant.map(Into::into), plant_name: plant_name.map(Into::into), app: app.map(Into::into) }
    }

    #[test]
    fn csv_manifest() {
        let m = parse_csv("# fleet\npath, plant ,app\n\"a,b.parquet\",p.toml,\nc.mcap,,X\n").unwrap();
        assert_eq!(m, [e("a,b.parquet", Some("p.toml"), None, None), e("c.mcap", None, None, Some("X"))]);
        assert!(parse_csv("log,plant\n").unwrap_err().contains("unknown column 'log'"));
        assert!(parse_csv("plant\np.toml\n").unwrap_err().contains("no 'path' column"));
    }

    #[test]
    fn csv_quotes_bom_crlf_and_blank_lines() {
        let text = "\u{feff}Path,plant_name\r\n\r\n\"say \"\"hi\"\".mcap\",\"North, 2\"\r\n\"two\nlines.csv\",\r\n# done\r\n";
        let m = parse_csv(text).unwrap();
        assert_eq!(m, [e("say \"hi\".mcap", None, Some("North, 2"), None), e("two\nlines.csv", None, None, None)]);
        assert_eq!(parse_csv("").unwrap(), []);
        assert_eq!(parse_csv("# only a comment\n").unwrap(), []);
    }

    #[test]
    fn csv_errors_name_the_line() {
        assert_eq!(parse_csv("path,app\n# c\na.mcap,X,extra\n").unwrap_err(), "line 3: 3 fields but the header has 2");
        assert_eq!(parse_csv("path,app\na.mcap,X\n,Y\n").unwrap_err(), "line 3: empty path");
    }

    #[test]
    fn manifests_resolve_against_their_folder() {
        let d = tempfile::tempdir().unwrap();
        let m = d.path().join("fleet.toml");
        std::fs::write(&m, "[[log]]\npath = \"a/x.mcap\"\nplant = \"p.toml\"\n[[log]]\npath = \"b/x.mcap\"\napp = \"U\"\n").unwrap();
        let list = entries(Some(&m), &[], Some(Path::new("/default.toml")), None).unwrap();
        assert_eq!(list.len(), 2);
        assert_eq!(list[0].log, d.path().join("a/x.mcap"));
        assert_eq!(list[0].plant.as_deref(), Some(d.path().join("p.toml").as_path()));
        assert_eq!(list[1].plant.as_deref(), Some(Path::new("/default.toml")));
        assert_eq!(list[1].app.as_deref(), Some("U"));
        // Same stem: both get a hash suffix, and differ.
        assert!(list[0].stem.starts_with("x-") && list[1].stem.starts_with("x-") && list[0].stem != list[1].stem);
        assert_eq!(list[0].plant_name(None).as_deref(), Some("p"));
        assert_eq!(list[0].dir(Path::new("out"), Some("KHU/2")), Path::new("out").join("KHU_2").join(&list[0].stem));
        let one = entries(Some(&m), &[], None, Some("2")).unwrap();
        assert_eq!((one.len(), one[0].shown.as_str(), one[0].id.as_str()), (1, "b/x.mcap", list[1].id.as_str()));
        assert_eq!(entries(Some(&m), &[], None, Some("a/x.mcap")).unwrap()[0].id, list[0].id);
        assert!(matches!(entries(Some(&m), &[], None, Some("3")), Err(Error::BadOption { option: "entry", .. })));
        assert!(matches!(entries(Some(&m), &[], None, Some("c.mcap")), Err(Error::BadOption { option: "entry", .. })));
    }

    #[test]
    fn repeats_and_empty_manifests_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let m = d.path().join("fleet.toml");
        std::fs::write(&m, "[[log]]\npath = \"a.mcap\"\n[[log]]\npath = \"a.mcap\"\n").unwrap();
        let err = entries(Some(&m), &[], None, None).unwrap_err();
        assert!(matches!(err.kind(), Error::BadOption { option: "manifest", detail } if detail.contains("entries 1 and 2")), "{err}");
        assert!(err.to_string().starts_with(&m.display().to_string()), "{err}");
        std::fs::write(&m, "").unwrap();
        assert!(read_manifest(&m).unwrap_err().to_string().contains("lists no log"));
        std::fs::write(&m, "[[log]]\npath = \"a.mcap\"\nplnat = \"p.toml\"\n").unwrap();
        assert!(read_manifest(&m).unwrap_err().to_string().contains("plnat"));
        let twice = [PathBuf::from("a.mcap"), PathBuf::from("a.mcap")];
        assert!(matches!(entries(None, &twice, None, None), Err(Error::BadOption { option: "logs", .. })));
    }

    #[test]
    fn names() {
        assert_eq!(safe_name("KHU/unit 2"), "KHU_unit_2");
        assert_eq!(safe_name(".."), "_..");
        assert_eq!(safe_name(""), "_");
        assert_eq!(safe_name("température"), "température");
    }
}
