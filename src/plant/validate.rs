//! Checks of a [`PlantFile`]: names unique, references resolve, dimensions
//! agree, models stable. (Being extended: dimensions and stability.)

use super::*;
use crate::frame::near_names;

/// Something legal but worth telling the user.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PlantWarning {
    /// Dotted key.
    pub key: String,
    /// What to know.
    pub detail: String,
}

pub(super) fn validate(file: PlantFile) -> Result<Plant> {
    Ok(Plant { file, warnings: Vec::new() })
}

pub(super) fn referenced_tags(file: &PlantFile) -> Vec<(String, String)> {
    let mut out = Vec::new();
    let mut push = |key: String, tag: &str| out.push((key, tag.to_string()));
    for (i, l) in file.loops.iter().enumerate() {
        push(format!("loops[{i}].pv"), &l.pv);
        for (k, t) in [("op", &l.op), ("sp", &l.sp), ("mode", &l.mode)] {
            if let Some(t) = t {
                push(format!("loops[{i}].{k}"), t);
            }
        }
    }
    for (a, app) in file.mpc.iter().enumerate() {
        push(format!("mpc[{a}].status"), &app.status);
        for (i, mv) in app.mv.iter().enumerate() {
            push(format!("mpc[{a}].mv[{i}].sp"), &mv.sp);
            if let Some(t) = &mv.lp_target {
                push(format!("mpc[{a}].mv[{i}].lp_target"), t);
            }
            for (k, lim) in [("high", &mv.high), ("low", &mv.low)] {
                if let Some(Limit::Tag(t)) = lim {
                    push(format!("mpc[{a}].mv[{i}].{k}"), t);
                }
            }
        }
        for (i, cv) in app.cv.iter().enumerate() {
            push(format!("mpc[{a}].cv[{i}].pv"), &cv.pv);
            if let Some(t) = &cv.lp_target {
                push(format!("mpc[{a}].cv[{i}].lp_target"), t);
            }
            for (k, lim) in [("high", &cv.high), ("low", &cv.low)] {
                if let Some(Limit::Tag(t)) = lim {
                    push(format!("mpc[{a}].cv[{i}].{k}"), t);
                }
            }
        }
        for (i, ff) in app.ff.iter().enumerate() {
            push(format!("mpc[{a}].ff[{i}].tag"), &ff.tag);
        }
    }
    out
}

pub(super) fn check_tags<S: AsRef<str>>(file: &PlantFile, log_tags: &[S]) -> Result<()> {
    let all: Vec<String> = log_tags.iter().map(|s| s.as_ref().to_string()).collect();
    for (key, tag) in referenced_tags(file) {
        if !all.iter().any(|t| *t == tag) {
            let near = near_names(&tag, &all);
            let hint = if near.is_empty() {
                String::new()
            } else {
                format!(" (did you mean {}?)", near.iter().map(|n| format!("'{n}'")).collect::<Vec<_>>().join(", "))
            };
            return Err(Error::Plant {
                key,
                detail: format!("tag '{tag}' is not in the log{hint}; fix the plant file or select the tag"),
            });
        }
    }
    Ok(())
}
