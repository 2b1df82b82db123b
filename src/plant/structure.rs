//! The structure of a plant file: names unique, references resolve (loops,
//! models, controllers, MPC members), limits consistent, tags declared, and
//! models used as one input to one output where a reference needs it.

use std::collections::{BTreeSet, HashMap};

use super::validate::{Warnings, did_you_mean, err, finite, positive, seg};
use super::*;

// ---------------------------------------------------------------- top, tags

pub(super) fn check_top(file: &PlantFile) -> Result<()> {
    if let Some(p) = file.period_s {
        positive("period_s", p, " s")?;
    }
    Ok(())
}

pub(super) fn check_tag_meta(file: &PlantFile) -> Result<()> {
    for (name, meta) in &file.tags {
        let key = format!("tags.{}", seg(name));
        if name.trim().is_empty() {
            return Err(err(key, "tag name is empty; use the tag's name in the log"));
        }
        if let Some([lo, hi]) = meta.range {
            let key = format!("{key}.range");
            finite(&format!("{key}[0]"), lo)?;
            finite(&format!("{key}[1]"), hi)?;
            if lo >= hi {
                return Err(err(key, format!("range [{lo}, {hi}] needs low < high; write range = [low, high] in engineering units")));
            }
        }
        if let Some(h) = &meta.hold
            && let Err(e) = crate::segment::parse_duration_ns("hold", h)
        {
            let detail = match e {
                crate::error::Error::BadOption { detail, .. } => detail,
                e => e.to_string(),
            };
            return Err(err(format!("{key}.hold"), format!("{detail}; write a duration such as hold = \"5min\"")));
        }
    }
    Ok(())
}

/// Every referenced tag non-empty; when `[tags]` is non-empty, declared in it.
pub(super) fn check_declared_tags(file: &PlantFile) -> Result<()> {
    for (key, tag) in referenced_tags(file) {
        if tag.trim().is_empty() {
            return Err(err(key, "tag name is empty; give the tag's name in the log"));
        }
        if !file.tags.is_empty() && !file.tags.contains_key(&tag) {
            let hint = did_you_mean(&tag, file.tags.keys());
            return Err(err(
                key,
                format!(
                    "tag '{tag}' is not declared in [tags]{hint}; add a [tags.{}] entry or fix the name (once [tags] is given, every tag used must be in it)",
                    seg(&tag)
                ),
            ));
        }
    }
    Ok(())
}

// ---------------------------------------------------------------- loops, edges

pub(super) fn check_loops(file: &PlantFile, w: &mut Warnings) -> Result<()> {
    let mut seen: HashMap<&str, usize> = HashMap::new();
    for (i, l) in file.loops.iter().enumerate() {
        let key = format!("loops[{i}]");
        if l.name.trim().is_empty() {
            return Err(err(format!("{key}.name"), "loop name is empty; give the loop a unique name such as 'LC1'"));
        }
        if let Some(j) = seen.insert(&l.name, i) {
            return Err(err(
                format!("{key}.name"),
                format!("duplicate loop name '{}' (also loops[{j}]); loop names must be unique", l.name),
            ));
        }
        let mc = &l.mode_codes;
        for (k, v) in [("manual", mc.manual), ("auto", mc.auto), ("cascade", mc.cascade)] {
            finite(&format!("{key}.mode_codes.{k}"), v)?;
        }
        if mc.manual == mc.auto || mc.manual == mc.cascade || mc.auto == mc.cascade {
            return Err(err(
                format!("{key}.mode_codes"),
                format!(
                    "manual = {}, auto = {}, cascade = {} are not distinct; give each mode its own value of the mode tag",
                    mc.manual, mc.auto, mc.cascade
                ),
            ));
        }
        for (k, r) in [("model", &l.model), ("noise_model", &l.noise_model)] {
            if let Some(m) = r
                && !file.models.contains_key(m)
            {
                let hint = did_you_mean(m, file.models.keys());
                return Err(err(
                    format!("{key}.{k}"),
                    format!("unknown model '{m}'{hint}; define it as [models.{}] or fix the name", seg(m)),
                ));
            }
        }
        if let Some(c) = &l.controller
            && !file.controllers.contains_key(c)
        {
            let hint = did_you_mean(c, file.controllers.keys());
            return Err(err(
                format!("{key}.controller"),
                format!("unknown controller '{c}'{hint}; define it as [controllers.{}] or fix the name", seg(c)),
            ));
        }
        if l.op.is_none() {
            w.push(
                format!("{key}.op"),
                format!("loop '{}' has no op tag: stiction and valve diagnosis are impossible for it; add op if the controller output is logged", l.name),
            );
        }
    }
    let names: Vec<String> = file.loops.iter().map(|l| l.name.clone()).collect();
    for (i, l) in file.loops.iter().enumerate() {
        for (j, a) in l.alike.iter().enumerate() {
            if !names.contains(a) {
                return Err(unknown_loop(format!("loops[{i}].alike[{j}]"), a, &names));
            }
        }
    }
    Ok(())
}

fn unknown_loop(key: String, name: &str, names: &[String]) -> Error {
    let hint = did_you_mean(name, names);
    err(key, format!("unknown loop '{name}'{hint}; use the name of a loop in [[loops]]"))
}

/// Edges of the control-loop digraph (§3.5) join loops by name.
pub(super) fn check_edges(file: &PlantFile) -> Result<()> {
    let names: Vec<String> = file.loops.iter().map(|l| l.name.clone()).collect();
    for (i, e) in file.edges.iter().enumerate() {
        for (k, n) in [("from", &e.from), ("to", &e.to)] {
            if !names.contains(n) {
                return Err(unknown_loop(format!("edges[{i}].{k}"), n, &names));
            }
        }
    }
    Ok(())
}

// ---------------------------------------------------------------- MPC

pub(super) fn check_mpc(file: &PlantFile, w: &mut Warnings) -> Result<()> {
    let mut apps: HashMap<&str, usize> = HashMap::new();
    for (a, app) in file.mpc.iter().enumerate() {
        let key = format!("mpc[{a}]");
        if app.name.trim().is_empty() {
            return Err(err(format!("{key}.name"), "MPC application name is empty; give it a unique name such as 'KHU'"));
        }
        if let Some(j) = apps.insert(&app.name, a) {
            return Err(err(
                format!("{key}.name"),
                format!("duplicate MPC application name '{}' (also mpc[{j}]); application names must be unique", app.name),
            ));
        }
        positive(&format!("{key}.control_interval_s"), app.control_interval_s, " s")?;
        if app.prediction_horizon < 1 {
            return Err(err(
                format!("{key}.prediction_horizon"),
                "must be ≥ 1 control interval, found 0; give the controller's horizon p (Eq. 7.7)",
            ));
        }

        // MV, CV and FF names share one namespace per app.
        let mut names: HashMap<&str, String> = HashMap::new();
        let members = app
            .mv
            .iter()
            .enumerate()
            .map(|(i, v)| (format!("{key}.mv[{i}]"), &v.name, "MV"))
            .chain(app.cv.iter().enumerate().map(|(i, v)| (format!("{key}.cv[{i}]"), &v.name, "CV")))
            .chain(app.ff.iter().enumerate().map(|(i, v)| (format!("{key}.ff[{i}]"), &v.name, "FF")));
        for (k, name, what) in members {
            if name.trim().is_empty() {
                return Err(err(format!("{k}.name"), format!("{what} name is empty; give it a name unique within the application")));
            }
            if let Some(prev) = names.insert(name, k.clone()) {
                return Err(err(
                    format!("{k}.name"),
                    format!("name '{name}' is already used by {prev}; MV, CV and FF names must be unique within an application"),
                ));
            }
        }

        for (i, mv) in app.mv.iter().enumerate() {
            check_limits(&format!("{key}.mv[{i}]"), &mv.high, &mv.low)?;
        }
        for (i, cv) in app.cv.iter().enumerate() {
            let k = format!("{key}.cv[{i}]");
            check_limits(&k, &cv.high, &cv.low)?;
            if cv.rank == Some(0) {
                return Err(err(format!("{k}.rank"), "rank must be ≥ 1 (1 = most important); omit it if the CV has no priority"));
            }
            if let Some(m) = &cv.noise_model
                && !file.models.contains_key(m)
            {
                let hint = did_you_mean(m, file.models.keys());
                return Err(err(
                    format!("{k}.noise_model"),
                    format!("unknown model '{m}'{hint}; define it as [models.{}] or fix the name", seg(m)),
                ));
            }
        }

        let cvs: Vec<String> = app.cv.iter().map(|c| c.name.clone()).collect();
        let inputs: Vec<String> = app.mv.iter().map(|m| m.name.clone()).chain(app.ff.iter().map(|f| f.name.clone())).collect();
        let mut pairs: HashMap<(&str, &str), usize> = HashMap::new();
        for (i, e) in app.models.iter().enumerate() {
            let k = format!("{key}.models[{i}]");
            if !cvs.contains(&e.cv) {
                let hint = did_you_mean(&e.cv, &cvs);
                return Err(err(
                    format!("{k}.cv"),
                    format!("'{}' is not a CV of '{}'{hint}; use a name from its [[mpc.cv]]", e.cv, app.name),
                ));
            }
            if !inputs.contains(&e.input) {
                let hint = did_you_mean(&e.input, &inputs);
                return Err(err(
                    format!("{k}.input"),
                    format!("'{}' is not an MV or FF of '{}'{hint}; use a name from its [[mpc.mv]] or [[mpc.ff]]", e.input, app.name),
                ));
            }
            if !file.models.contains_key(&e.model) {
                let hint = did_you_mean(&e.model, file.models.keys());
                return Err(err(
                    format!("{k}.model"),
                    format!("unknown model '{}'{hint}; define it as [models.{}] or fix the name", e.model, seg(&e.model)),
                ));
            }
            if let Some(j) = pairs.insert((&e.cv, &e.input), i) {
                return Err(err(
                    k,
                    format!("second model for {} ← {} (also {key}.models[{j}]); keep one entry per CV/input pair", e.cv, e.input),
                ));
            }
        }

        if app.cv.is_empty() {
            w.push(
                format!("{key}.cv"),
                format!("MPC application '{}' has no CVs: nothing to assess (ch. 7); add [[mpc.cv]] entries", app.name),
            );
        }
        if app.mv.is_empty() {
            w.push(format!("{key}.mv"), format!("MPC application '{}' has no MVs; add [[mpc.mv]] entries", app.name));
        }
    }
    Ok(())
}

fn check_limits(key: &str, high: &Option<Limit>, low: &Option<Limit>) -> Result<()> {
    for (k, lim) in [("high", high), ("low", low)] {
        if let Some(Limit::Const(x)) = lim {
            finite(&format!("{key}.{k}"), *x)?;
        }
    }
    if let (Some(Limit::Const(hi)), Some(Limit::Const(lo))) = (high, low)
        && lo > hi
    {
        return Err(err(format!("{key}.low"), format!("low limit {lo} is above high limit {hi}; swap them")));
    }
    Ok(())
}

// ---------------------------------------------------------------- cross-checks

/// Loop and MPC references need SISO models (one op/input to one pv/CV).
/// Returns the models used as noise models (checked for invertibility by
/// [`super::models::check_noise_model`]).
pub(super) fn check_model_uses(file: &PlantFile) -> Result<BTreeSet<String>> {
    let mut noise: BTreeSet<&str> = BTreeSet::new();
    for (i, l) in file.loops.iter().enumerate() {
        for (k, r) in [("model", &l.model), ("noise_model", &l.noise_model)] {
            if let Some(m) = r {
                siso(&format!("loops[{i}].{k}"), m, &file.models[m])?;
            }
        }
        if let Some(m) = &l.noise_model {
            noise.insert(m);
        }
    }
    for (a, app) in file.mpc.iter().enumerate() {
        for (i, e) in app.models.iter().enumerate() {
            siso(&format!("mpc[{a}].models[{i}].model"), &e.model, &file.models[&e.model])?;
        }
        for (i, cv) in app.cv.iter().enumerate() {
            if let Some(m) = &cv.noise_model {
                siso(&format!("mpc[{a}].cv[{i}].noise_model"), m, &file.models[m])?;
                noise.insert(m);
            }
        }
        if let Some(name) = &app.state_space {
            let key = format!("mpc[{a}].state_space");
            match file.models.get(name) {
                None => {
                    return Err(err(
                        &key,
                        format!("no model '{name}' under [models]; add it (type = \"state_space\") or remove the reference"),
                    ));
                }
                Some(Model::StateSpace { b, c, .. }) => {
                    let (inputs, outputs) = (app.mv.len() + app.ff.len(), app.cv.len());
                    let (m, p) = (b.first().map_or(0, Vec::len), c.len());
                    if (m, p) != (inputs, outputs) {
                        return Err(err(
                            &key,
                            format!(
                                "model '{name}' has {m} inputs and {p} outputs, but {} has {} MVs + {} FFs and {outputs} CVs; the inputs are the MVs then the FFs, the outputs the CVs, in the plant file's order",
                                app.name,
                                app.mv.len(),
                                app.ff.len()
                            ),
                        ));
                    }
                }
                Some(_) => {
                    return Err(err(&key, format!("model '{name}' must be of type state_space (the parity-space test needs A, B, C)")));
                }
            }
        }
    }
    Ok(noise.into_iter().map(str::to_string).collect())
}

fn siso(key: &str, name: &str, model: &Model) -> Result<()> {
    if let Model::StateSpace { b, c, .. } = model {
        let (p, m) = (c.len(), b[0].len());
        if (p, m) != (1, 1) {
            return Err(err(
                key,
                format!(
                    "model '{name}' has {m} inputs and {p} outputs, but this reference maps one input to one output; use a single-input single-output model"
                ),
            ));
        }
    }
    Ok(())
}

/// Every tag the file refers to, with the key that refers to it, in file
/// order.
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
        if !app.status.is_empty() {
            push(format!("mpc[{a}].status"), &app.status);
        }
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
        if !all.contains(&tag) {
            let hint = did_you_mean(&tag, &all);
            return Err(Error::Plant { key, detail: format!("tag '{tag}' is not in the log{hint}; fix the plant file or select the tag") });
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(s: &str) -> Result<Plant> {
        Plant::parse(s)
    }

    fn key_detail(r: Result<Plant>) -> (String, String) {
        match r {
            Err(Error::Plant { key, detail }) => (key, detail),
            other => panic!("expected Error::Plant, got {other:?}"),
        }
    }

    #[test]
    fn duplicate_mv_cv_namespace() {
        let (k, d) = key_detail(parse(
            r#"
[[mpc]]
name = "A"
status = "A.on"
control_interval_s = 60
prediction_horizon = 10
[[mpc.mv]]
name = "X"
sp = "x.sp"
[[mpc.cv]]
name = "X"
pv = "x.pv"
"#,
        ));
        assert_eq!(k, "mpc[0].cv[0].name");
        assert!(d.contains("already used by mpc[0].mv[0]"), "{d}");
    }

    #[test]
    fn mpc_model_entry_must_be_siso() {
        let (k, d) = key_detail(parse(
            r#"
[[mpc]]
name = "A"
status = "s"
control_interval_s = 60
prediction_horizon = 10
mv = [{ name = "M", sp = "m" }]
cv = [{ name = "C", pv = "c" }]
models = [{ cv = "C", input = "M", model = "G" }]
[models.G]
type = "state_space"
a = [[0.5]]
b = [[1.0, 0.0]]
c = [[1.0]]
"#,
        ));
        assert_eq!(k, "mpc[0].models[0].model");
        assert!(d.contains("2 inputs and 1 outputs"), "{d}");
    }

    #[test]
    fn mode_codes_distinct() {
        let (k, _) = key_detail(parse("[[loops]]\nname = \"L\"\npv = \"p\"\nop = \"o\"\nmode_codes = { manual = 1, auto = 1 }\n"));
        assert_eq!(k, "loops[0].mode_codes");
    }
}
