//! `forensics audit` on a simulated MPC plant (the simulator's heater and
//! splitter under its MPC-like supervisor, off on day 1 and the morning of
//! day 3, on otherwise, with limits that bind): every statistic of the JSON
//! document against a value computed here, independently, from the log and
//! the plant file, by the definitions of docs/audit.md.

use crate::common;

use std::path::{Path, PathBuf};

use crate::common::{bin, tmp, validate_schema};
use forensics::frame::{AlignOptions, TagFrame};
use forensics::plant::{Limit, Model, Plant};
use forensics::source::{ReadOptions, read};
use serde_json::Value;

const P: usize = 10; // prediction horizon of the test application

fn scenario() -> String {
    let base = std::fs::read_to_string(PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("sample-logs/mpc-unit.scenario.toml")).unwrap();
    let mut s = String::new();
    for line in base.lines() {
        let l = if line.starts_with("schedule = ") {
            // Off on day 1 and until 12:00 on day 3, on otherwise.
            "schedule = { on_spans_s = [[86400.0, 172800.0], [216000.0, 259200.0]] }".to_string()
        } else if line.starts_with("jitter_ms") {
            "jitter_ms = 0.0".into()
        } else if line.starts_with("decimals") {
            "decimals = 9".into()
        } else if line.starts_with("prediction_horizon") {
            format!("prediction_horizon = {P}")
        } else {
            line.to_string()
        };
        s.push_str(&l);
        s.push('\n');
    }
    s
}

struct Case {
    _dir: tempfile::TempDir,
    log: PathBuf,
    plant_path: PathBuf,
    plant: Plant,
    frame: TagFrame,
}

fn simulate() -> Case {
    let dir = tmp();
    let sc = dir.path().join("unit.scenario.toml");
    std::fs::write(&sc, scenario()).unwrap();
    let log = dir.path().join("unit.parquet");
    bin().args(["simulate", sc.to_str().unwrap(), "-o", log.to_str().unwrap(), "-q"]).assert().success();
    let plant_path = dir.path().join("unit.plant.toml");
    // Two alike loops for the regulatory comparison.
    let text = std::fs::read_to_string(&plant_path).unwrap();
    let text = text.replacen("controller = \"C_FC101\"\nalike = []", "controller = \"C_FC101\"\nalike = [\"FC103\"]", 1);
    std::fs::write(&plant_path, &text).unwrap();
    let plant = Plant::load(&plant_path).unwrap();
    let raw = read(&log, &ReadOptions::default()).unwrap();
    let frame = TagFrame::align(&raw, &AlignOptions::default()).unwrap();
    Case { _dir: dir, log, plant_path, plant, frame }
}

fn audit_json(c: &Case, extra: &[&str]) -> Value {
    let mut args = vec!["audit", c.log.to_str().unwrap(), "--plant", c.plant_path.to_str().unwrap(), "--json", "-q"];
    args.extend_from_slice(extra);
    let out = bin().args(&args).output().unwrap();
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: Value = serde_json::from_slice(&out.stdout).unwrap();
    validate_schema("audit.schema.json", &v);
    v
}

fn col<'a>(f: &'a TagFrame, tag: &str) -> (&'a [f64], &'a [bool]) {
    let j = f.column(tag).unwrap_or_else(|| panic!("no {tag}"));
    (&f.columns[j], &f.valid[j])
}

fn limit_at(f: &TagFrame, l: &Option<Limit>, t: usize) -> Option<f64> {
    match l {
        None => None,
        Some(Limit::Const(c)) => Some(*c),
        Some(Limit::Tag(tag)) => {
            let (v, ok) = col(f, tag);
            ok[t].then(|| v[t])
        }
    }
}

fn close(got: &Value, want: f64, what: &str) {
    let g = got.as_f64().unwrap_or_else(|| panic!("{what}: {got} is not a number"));
    assert!((g - want).abs() <= 1e-9 * want.abs().max(1.0), "{what}: {g} against {want}");
}

fn runs(mask: &[bool]) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    let mut t = 0;
    while t < mask.len() {
        if mask[t] {
            let s = t;
            while t < mask.len() && mask[t] {
                t += 1;
            }
            out.push((s, t));
        } else {
            t += 1;
        }
    }
    out
}

/// y = q^{-d} B/A u from rest, by the difference equation.
fn filter(num: &[f64], den: &[f64], delay: usize, u: &[f64]) -> Vec<f64> {
    let mut y = vec![0.0; u.len()];
    for k in 0..u.len() {
        let mut acc = 0.0;
        for (i, b) in num.iter().enumerate() {
            if k >= delay + i {
                acc += b * u[k - delay - i];
            }
        }
        for (j, a) in den.iter().enumerate().skip(1) {
            if k >= j {
                acc -= a * y[k - j];
            }
        }
        y[k] = acc / den[0];
    }
    y
}

fn tf(plant: &Plant, name: &str) -> (Vec<f64>, Vec<f64>, usize) {
    match &plant.file.models[name] {
        Model::DiscreteTf { num, den, delay, .. } => (num.clone(), den.clone(), *delay),
        m => panic!("{name}: {m:?}"),
    }
}

fn fit(y: &[f64], yhat: &[f64], score: &[bool]) -> f64 {
    let idx: Vec<usize> = (0..y.len()).filter(|&t| score[t]).collect();
    let mean = idx.iter().map(|&t| y[t]).sum::<f64>() / idx.len() as f64;
    let num: f64 = idx.iter().map(|&t| (y[t] - yhat[t]).powi(2)).sum();
    let den: f64 = idx.iter().map(|&t| (y[t] - mean).powi(2)).sum();
    100.0 * (1.0 - (num / den).sqrt())
}

/// Pooled within-block variance of one state (docs/audit.md).
fn pooled(x: &[f64], ok: &[bool], mask: &[bool], block: usize) -> (f64, f64, usize) {
    let m: Vec<bool> = (0..x.len()).map(|t| mask[t] && ok[t]).collect();
    let (mut ss, mut dof, mut all) = (0.0, 0usize, Vec::new());
    for (s, e) in runs(&m) {
        let seg = &x[s..e];
        all.extend_from_slice(seg);
        let mut b = 0;
        let mut bounds = Vec::new();
        while b < seg.len() {
            let end = (b + block).min(seg.len());
            if end - b < block.div_ceil(2) && !bounds.is_empty() {
                let last: &mut (usize, usize) = bounds.last_mut().unwrap();
                last.1 = end;
            } else {
                bounds.push((b, end));
            }
            b = end;
        }
        for (a, z) in bounds {
            let part = &seg[a..z];
            let mean = part.iter().sum::<f64>() / part.len() as f64;
            ss += part.iter().map(|v| (v - mean).powi(2)).sum::<f64>();
            dof += part.len() - 1;
        }
    }
    let mean = all.iter().sum::<f64>() / all.len() as f64;
    let raw = all.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (all.len() - 1) as f64;
    (ss / dof as f64, raw, all.len())
}

#[test]
fn every_statistic_matches_its_definition() {
    let c = simulate();
    let f = &c.frame;
    let n = f.len;
    assert_eq!(n, 4320);
    let doc = audit_json(&c, &["--calendar", "day", "--no-reident"]);
    let app = &c.plant.file.mpc[0];
    let a = &doc["apps"][0];
    let (status, sok) = col(f, &app.status);
    let on: Vec<bool> = (0..n).map(|t| sok[t] && status[t] != 0.0).collect();
    let known: Vec<bool> = sok.to_vec();
    let n_on = on.iter().filter(|x| **x).count();

    // Service factor and longest stretch (§7.4).
    assert_eq!(n_on, 1440 + 720, "the schedule: day 2 and the afternoon of day 3");
    close(&a["service_factor_pct"], 100.0 * n_on as f64 / n as f64, "service factor");
    let longest = runs(&on).iter().map(|r| r.1 - r.0).max().unwrap();
    close(&a["longest_on_s"], longest as f64 * 60.0, "longest on");
    let w = doc["windows"].as_array().unwrap();
    assert_eq!(w.len(), 3);
    for (i, win) in a["windows"].as_array().unwrap().iter().enumerate() {
        let (s, e) = (win["start_sample"].as_u64().unwrap() as usize, win["end_sample"].as_u64().unwrap() as usize);
        assert_eq!((s, e), (i * 1440, (i + 1) * 1440));
        let k = on[s..e].iter().filter(|x| **x).count();
        close(&win["service_factor_pct"], 100.0 * k as f64 / 1440.0, "window service factor");
    }

    // MV limit activation, tolerance 1 % of the limit span (Table 7.7): at
    // a limit means within the tolerance of it, not further beyond it.
    for (i, mv) in app.mv.iter().enumerate() {
        let (lp, lok) = col(f, mv.lp_target.as_ref().unwrap());
        let (mut hi, mut lo, mut cnt) = (0usize, 0usize, 0usize);
        for t in (0..n).filter(|&t| on[t] && lok[t]) {
            let (h, l) = (limit_at(f, &mv.high, t).unwrap(), limit_at(f, &mv.low, t).unwrap());
            let tol = 0.01 * (h - l);
            cnt += 1;
            hi += usize::from((h - tol..=h + tol).contains(&lp[t]));
            lo += usize::from((l - tol..=l + tol).contains(&lp[t]));
        }
        let j = &a["mvs"][i];
        let free = (0..n)
            .filter(|&t| on[t] && lok[t])
            .filter(|&t| {
                let (h, l) = (limit_at(f, &mv.high, t).unwrap(), limit_at(f, &mv.low, t).unwrap());
                let tol = 0.01 * (h - l);
                lp[t] < h - tol && lp[t] > l + tol
            })
            .count();
        close(&j["free_pct"], 100.0 * free as f64 / cnt as f64, &format!("{} free", mv.name));
        close(&j["high_limit_activation_pct"], 100.0 * hi as f64 / cnt as f64, &format!("{} high", mv.name));
        close(&j["low_limit_activation_pct"], 100.0 * lo as f64 / cnt as f64, &format!("{} low", mv.name));
    }
    // The supervisor pushes MV1 to its high limit, MV2 and MV3 to their low ones.
    assert!(a["mvs"][0]["high_limit_activation_pct"].as_f64().unwrap() > 50.0);

    // CV activation, violations (both averages), variance on/off (Tables 7.8, 7.9, 7.15).
    let mut any_violation = false;
    for (i, cv) in app.cv.iter().enumerate() {
        let j = &a["cvs"][i];
        let (y, yok) = col(f, &cv.pv);
        let (lp, lok) = col(f, cv.lp_target.as_ref().unwrap());
        let range_at = |t: usize| match (limit_at(f, &cv.high, t), limit_at(f, &cv.low, t)) {
            (Some(h), Some(l)) if h > l => h - l,
            _ => {
                let r = c.plant.file.tags[&cv.pv].range.unwrap();
                r[1] - r[0]
            }
        };
        let (mut hi, mut lo, mut cnt_h, mut cnt_l, mut beyond, mut cnt_lp) = (0usize, 0usize, 0usize, 0usize, 0usize, 0usize);
        let (mut viol_n, mut viol_sum, mut peak, mut samples) = (0usize, 0.0, 0.0f64, 0usize);
        for t in (0..n).filter(|&t| on[t]) {
            let r = range_at(t);
            let (h, l) = (limit_at(f, &cv.high, t), limit_at(f, &cv.low, t));
            if lok[t] {
                cnt_lp += 1;
                beyond += usize::from(h.is_some_and(|h| lp[t] > h + 0.01 * r)) + usize::from(l.is_some_and(|l| lp[t] < l - 0.01 * r));
                if let Some(h) = h {
                    cnt_h += 1;
                    hi += usize::from((h - 0.01 * r..=h + 0.01 * r).contains(&lp[t]));
                }
                if let Some(l) = l {
                    cnt_l += 1;
                    lo += usize::from((l - 0.01 * r..=l + 0.01 * r).contains(&lp[t]));
                }
            }
            if yok[t] {
                samples += 1;
                let v = h.map_or(0.0, |h| (y[t] - h).max(0.0)) + l.map_or(0.0, |l| (l - y[t]).max(0.0));
                if v > 0.0 {
                    viol_n += 1;
                    viol_sum += v / r;
                    peak = peak.max(v / r);
                }
            }
        }
        if cnt_h > 0 {
            close(&j["high_limit_activation_pct"], 100.0 * hi as f64 / cnt_h as f64, &format!("{} high", cv.name));
        }
        if cnt_l > 0 {
            close(&j["low_limit_activation_pct"], 100.0 * lo as f64 / cnt_l as f64, &format!("{} low", cv.name));
        }
        close(&j["out_of_limits_pct"], 100.0 * viol_n as f64 / samples as f64, &format!("{} out", cv.name));
        close(&j["lp_out_of_limits_pct"], 100.0 * beyond as f64 / cnt_lp as f64, &format!("{} LP beyond", cv.name));
        let avg = if viol_n > 0 { 100.0 * viol_sum / viol_n as f64 } else { 0.0 };
        close(&j["average_violation_pct"], avg, &format!("{} average", cv.name));
        close(&j["average_violation_all_pct"], 100.0 * viol_sum / samples as f64, &format!("{} average over all", cv.name));
        close(&j["peak_violation_pct"], 100.0 * peak, &format!("{} peak", cv.name));
        any_violation |= viol_n > 0;
        let off: Vec<bool> = (0..n).map(|t| known[t] && !on[t]).collect();
        let (von, raw_on, _) = pooled(y, yok, &on, 1440);
        let (voff, raw_off, noff) = pooled(y, yok, &off, 1440);
        close(&j["variance_reduction_pct"], 100.0 * (1.0 - raw_on / raw_off), &format!("{} variance reduction", cv.name));
        close(&j["variance_reduction_blocked_pct"], 100.0 * (1.0 - von / voff), &format!("{} blocked variance reduction", cv.name));
        assert_eq!(j["off_samples"].as_u64().unwrap() as usize, noff);
    }
    assert!(any_violation, "the cold feed of day 2 makes a CV violate its limit");

    // Model fits (Eqs. 7.2, 7.6 with N = 1/(1 − q⁻¹), 7.7, 7.8), whole log and day 3.
    let inputs: Vec<(String, String)> =
        app.mv.iter().map(|m| (m.name.clone(), m.sp.clone())).chain(app.ff.iter().map(|x| (x.name.clone(), x.tag.clone()))).collect();
    let settle = app
        .models
        .iter()
        .map(|e| {
            let (b, a_, d) = tf(&c.plant, &e.model);
            let s = filter(&b, &a_, d, &vec![1.0; 20_000]);
            let fin = *s.last().unwrap();
            s.iter().rposition(|v| (v - fin).abs() > 0.01 * fin.abs()).map_or(0, |k| k + 1)
        })
        .max()
        .unwrap();
    let warmup = P.max(settle);
    for (i, cv) in app.cv.iter().enumerate() {
        let (y, yok) = col(f, &cv.pv);
        for (label, span, q) in [("all", 0..n, &a["cvs"][i]), ("day 3", 2880..n, &a["windows"][2]["cvs"][i])] {
            let start = span.start.saturating_sub(warmup);
            let first_scored = if span.start >= warmup { span.start } else { warmup };
            let len = span.end - start;
            let mut ysim = vec![0.0; len];
            for e in app.models.iter().filter(|e| e.cv == cv.name) {
                let tag = &inputs.iter().find(|x| x.0 == e.input).unwrap().1;
                let (u, _) = col(f, tag);
                let u: Vec<f64> = u[start..span.end].iter().map(|v| v - u[start]).collect();
                let (b, a_, d) = tf(&c.plant, &e.model);
                for (s, v) in ysim.iter_mut().zip(filter(&b, &a_, d, &u)) {
                    *s += v;
                }
            }
            let yy = &y[start..span.end];
            let score: Vec<bool> = (0..len).map(|t| t + start >= first_scored && yok[t + start]).collect();
            let nscore = score.iter().filter(|x| **x).count();
            let vbar = (0..len).filter(|&t| score[t]).map(|t| yy[t] - ysim[t]).sum::<f64>() / nscore as f64;
            let sim: Vec<f64> = ysim.iter().map(|s| s + vbar).collect();
            let sim_fit = fit(yy, &sim, &score);
            close(&q["simulation_fit_pct"], sim_fit, &format!("{} {label} simulation fit", cv.name));
            assert_eq!(q["fit_samples"].as_u64().unwrap() as usize, nscore);
            // The CV's noise model N = C/D (default 1/(1 − q⁻¹)); e = N⁻¹ (v − v̄)
            // from rest, and ŷ(t|t−k) = ŷ_sim(t) + v̄ + Σ_{l ≥ k} h(l) e(t − l).
            let (c_, d_) = match &cv.noise_model {
                Some(m) => {
                    let (num, den, delay) = tf(&c.plant, m);
                    assert_eq!(delay, 0);
                    (num, den)
                }
                None => (vec![1.0], vec![1.0, -1.0]),
            };
            let mut held = vbar;
            let vdev: Vec<f64> = (0..len)
                .map(|t| {
                    if yok[t + start] {
                        held = yy[t] - ysim[t];
                    }
                    held - vbar
                })
                .collect();
            let e = filter(&d_, &c_, 0, &vdev);
            let mut imp = vec![0.0; len];
            imp[0] = 1.0;
            let h = filter(&c_, &d_, 0, &imp);
            let mut preds = Vec::new();
            for k in 1..=P {
                let pred: Vec<f64> = (0..len).map(|t| sim[t] + (k..=t).map(|l| h[l] * e[t - l]).sum::<f64>()).collect();
                let pf = fit(yy, &pred, &score);
                close(&q["prediction_fit_pct"][k - 1], pf, &format!("{} {label} {k}-step fit", cv.name));
                preds.push(pf);
            }
            let index = (preds.iter().sum::<f64>() / P as f64 + sim_fit) / 2.0;
            close(&q["model_index_pct"], index, &format!("{} {label} model index", cv.name));
        }
    }

    // Violation episodes: > 2 % of range beyond a limit for ≥ 10 min, merged across < 10 min.
    let mut expect: Vec<(String, &str, usize, usize)> = Vec::new();
    for cv in &app.cv {
        let (y, yok) = col(f, &cv.pv);
        for side in ["high", "low"] {
            let mask: Vec<bool> = (0..n)
                .map(|t| {
                    let h = limit_at(f, &cv.high, t);
                    let l = limit_at(f, &cv.low, t);
                    let r = match (h, l) {
                        (Some(h), Some(l)) if h > l => h - l,
                        _ => c.plant.file.tags[&cv.pv].range.map(|r| r[1] - r[0]).unwrap(),
                    };
                    on[t]
                        && yok[t]
                        && match side {
                            "high" => h.is_some_and(|h| y[t] - h > 0.02 * r),
                            _ => l.is_some_and(|l| l - y[t] > 0.02 * r),
                        }
                })
                .collect();
            let mut merged: Vec<(usize, usize)> = Vec::new();
            for (s, e) in runs(&mask) {
                match merged.last_mut() {
                    Some(m) if s <= m.1 + 10 => m.1 = e,
                    _ => merged.push((s, e)),
                }
            }
            for (s, e) in merged.into_iter().filter(|r| r.1 - r.0 >= 10) {
                expect.push((cv.name.clone(), side, s, e));
            }
        }
    }
    let mut got: Vec<(String, &str, usize, usize)> = a["episodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|e| {
            (
                e["cv"].as_str().unwrap().to_string(),
                if e["side"] == "high" { "high" } else { "low" },
                e["start_sample"].as_u64().unwrap() as usize,
                e["end_sample"].as_u64().unwrap() as usize,
            )
        })
        .collect();
    expect.sort();
    got.sort();
    assert_eq!(got, expect);
    assert!(!got.is_empty());
    for e in a["episodes"].as_array().unwrap().iter().filter(|e| e["initiating"] == true) {
        assert!(e["text"].as_str().unwrap().contains("first at"), "{e}");
    }

    // Regulatory KPIs of FC101: error variance, valve travel per day, mode shares.
    let l = c.plant.find_loop("FC101").unwrap();
    let k = doc["loops"].as_array().unwrap().iter().find(|x| x["loop_name"] == "FC101").unwrap();
    let (sp, spok) = col(f, l.sp.as_ref().unwrap());
    let (pv, pvok) = col(f, &l.pv);
    let e: Vec<f64> = (0..n).filter(|&t| spok[t] && pvok[t]).map(|t| sp[t] - pv[t]).collect();
    let m = e.iter().sum::<f64>() / e.len() as f64;
    let var = e.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (e.len() - 1) as f64;
    close(&k["error_variance"], var, "FC101 error variance");
    let r = c.plant.file.tags[&l.pv].range.unwrap();
    close(&k["error_std_pct"], 100.0 * var.sqrt() / (r[1] - r[0]), "FC101 error std, % of range");
    close(&k["iae_per_hour"], e.iter().map(|v| v.abs()).sum::<f64>() / e.len() as f64 * 3600.0, "FC101 IAE per hour");
    let (op, opok) = col(f, l.op.as_ref().unwrap());
    let travel: f64 = (1..n).filter(|&t| opok[t] && opok[t - 1]).map(|t| (op[t] - op[t - 1]).abs()).sum();
    close(&k["valve_travel_pct_per_day"], 100.0 * travel / 100.0 / 3.0, "FC101 valve travel");
    let (mode, mok) = col(f, l.mode.as_ref().unwrap());
    let valid = (0..n).filter(|&t| mok[t]).count() as f64;
    let cascade = (0..n).filter(|&t| mok[t] && mode[t] == 2.0).count() as f64;
    close(&k["cascade_pct"], 100.0 * cascade / valid, "FC101 cascade share");
    assert_eq!(k["under_mpc"], "UNIT/MV1");
    let alike = doc["alike"].as_array().unwrap();
    assert_eq!(alike.len(), 1);
    let ratio = alike[0]["error_std_ratio"].as_f64().unwrap();
    assert!(ratio >= 1.0);
}

#[test]
fn the_audit_writes_its_report_findings_and_recording() {
    let c = simulate();
    let out = c._dir.path().join("audit");
    bin()
        .args(["audit", c.log.to_str().unwrap(), "--plant", c.plant_path.to_str().unwrap(), "-o", out.to_str().unwrap(), "-q"])
        .assert()
        .success();
    for f in ["report.html", "report.md", "findings.parquet", "audit.json", "audit.rrd"] {
        assert!(out.join(f).is_file(), "{f} missing");
    }
    let html = std::fs::read_to_string(out.join("report.html")).unwrap();
    assert!(html.contains("<svg") && html.contains("UNIT"));
    // The real report in the browser: it parses with every plot, and nothing
    // on the console.
    if let Some(chrome) = common::browser::chromium_or_skip("audit report in chromium") {
        let dom = c._dir.path().join("dom.html");
        let page = out.join("report.html").canonicalize().unwrap();
        let err = common::browser::run_chromium(&chrome, &c._dir.path().join("profile"), &page, &["--dump-dom".into()], &dom);
        let dom = std::fs::read_to_string(&dom).unwrap();
        assert_eq!(dom.matches("<svg").count(), html.matches("<svg").count());
        assert!(dom.matches("<svg").count() >= 15, "{} plots", dom.matches("<svg").count());
        let errs = common::browser::console_errors(&err);
        assert!(errs.is_empty(), "console: {errs:?}");
    }
    let doc: Value = serde_json::from_str(&std::fs::read_to_string(out.join("audit.json")).unwrap()).unwrap();
    validate_schema("audit.schema.json", &doc);
    assert!(!doc["apps"][0]["reident"].as_array().unwrap().is_empty(), "re-identification ran");
    read_findings(&out.join("findings.parquet"));
}

fn read_findings(p: &Path) {
    use polars::prelude::*;
    let df = ParquetReader::new(std::fs::File::open(p).unwrap()).finish().unwrap();
    for c in ["app", "window", "kind", "name", "metric", "value"] {
        assert!(df.column(c).is_ok(), "findings.parquet lacks column {c}");
    }
    assert!(df.height() > 100, "{} rows", df.height());
}

#[test]
fn bad_inputs_exit_2_with_one_line() {
    let c = simulate();
    // A plant naming a tag the log lacks.
    let text = std::fs::read_to_string(&c.plant_path).unwrap().replace("pv = \"TI204.pv\"", "pv = \"TI999.pv\"");
    let bad = c._dir.path().join("bad.plant.toml");
    std::fs::write(&bad, text).unwrap();
    let out = bin().args(["audit", c.log.to_str().unwrap(), "--plant", bad.to_str().unwrap(), "-q"]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("TI999.pv") && err.lines().count() == 1, "{err}");
    // Options out of range.
    let opts = c._dir.path().join("o.toml");
    std::fs::write(&opts, "[limits]\ntolerance_pct = -1\n").unwrap();
    let out = bin()
        .args(["audit", c.log.to_str().unwrap(), "--plant", c.plant_path.to_str().unwrap(), "--options", opts.to_str().unwrap(), "-q"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("tolerance_pct"));
    // --fail-on alarm on a log with findings above thresholds exits 1 or 0, never 2.
    let out = bin()
        .args(["audit", c.log.to_str().unwrap(), "--plant", c.plant_path.to_str().unwrap(), "--no-reident", "--fail-on", "violation", "-q"])
        .output()
        .unwrap();
    assert!(matches!(out.status.code(), Some(0 | 1)));
}

/// A 10 s log under a 1 min MPC: re-identification runs on one-minute block
/// means (docs/audit.md), against the plant file's models taken to a minute,
/// and finds what the same plant logged at 1 min gives.
#[test]
fn reidentification_runs_at_the_control_interval() {
    let dir = tmp();
    let run = |name: &str, text: &str| -> Vec<Value> {
        let sc = dir.path().join(format!("{name}.scenario.toml"));
        std::fs::write(&sc, text).unwrap();
        let log = dir.path().join(format!("{name}.parquet"));
        bin().args(["simulate", sc.to_str().unwrap(), "-o", log.to_str().unwrap(), "-q"]).assert().success();
        let plant = dir.path().join(format!("{name}.plant.toml"));
        let out = bin().args(["audit", log.to_str().unwrap(), "--plant", plant.to_str().unwrap(), "--json", "-q"]).output().unwrap();
        assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
        let doc: Value = serde_json::from_slice(&out.stdout).unwrap();
        validate_schema("audit.schema.json", &doc);
        doc["apps"][0]["reident"].as_array().unwrap().clone()
    };
    let slow = run("slow", &scenario());
    let text = scenario().replace("period_s = 60.0\n", "period_s = 10.0\n").replace("samples = 4320 ", "samples = 25920 ");
    assert!(text.contains("period_s = 10.0") && text.contains("samples = 25920"), "scenario edit");
    // The same simulated plant (same seed and simulation step), logged every 10 s.
    let fast = run("fast", &text);
    assert_eq!(fast.len(), slow.len());
    let mut compared = 0;
    for (f, s) in fast.iter().zip(&slow) {
        assert_eq!((f["period_s"].as_f64(), s["period_s"].as_f64()), (Some(60.0), Some(60.0)), "{}", f["cv"]);
        // 25 920 samples of 10 s are 4 320 minutes, less the ARX's lags.
        let n = f["samples"].as_u64().unwrap();
        assert!(n > 4_000 && n <= 4_320, "{} samples", n);
        for (cf, cs) in f["channels"].as_array().unwrap().iter().zip(s["channels"].as_array().unwrap()) {
            assert_eq!(cf["input"], cs["input"]);
            let step = cf["step"].as_array().unwrap();
            assert!(step.is_empty() || step.len() == 120, "step_len counts minutes");
            // The plant file's model, discrete at 10 s, taken to 1 min, has the gain of the 1 min one.
            match (cf["old_gain"].as_f64(), cs["old_gain"].as_f64()) {
                (Some(a), Some(b)) => assert!((a - b).abs() <= 1e-5 * b.abs().max(1.0), "{}←{}: old gain {a} vs {b}", f["cv"], cf["input"]),
                (a, b) => assert_eq!(a, b, "{}←{}", f["cv"], cf["input"]),
            }
            let good = |c: &Value| matches!(c["grade"].as_str(), Some("A" | "B"));
            if good(cf) && good(cs) {
                let (gf, bf) = (cf["gain"].as_f64().unwrap(), cf["gain_bound"].as_f64().unwrap());
                let (gs, bs) = (cs["gain"].as_f64().unwrap(), cs["gain_bound"].as_f64().unwrap());
                assert!((gf - gs).abs() <= bf.max(bs), "{}←{}: {gf} ± {bf} at 10 s vs {gs} ± {bs} at 1 min", f["cv"], cf["input"]);
                compared += 1;
            }
        }
    }
    assert!(compared >= 3, "too few well-graded channels to compare: {compared}");
}

/// The audit's plant-wide oscillation analysis takes `oscillation`'s window
/// options (auto by default, `--window whole`), is skipped with
/// `--no-oscillation` (no `oscillation` key, and the report says so), and a
/// bad window is refused naming the flag (exit 2).
#[test]
fn the_audit_windows_its_oscillation_analysis_as_oscillation_does() {
    let c = simulate();
    let auto = audit_json(&c, &["--no-reident"]);
    assert_eq!(auto["oscillation"]["windowing"]["mode"], "auto");
    let whole = audit_json(&c, &["--no-reident", "--window", "whole"]);
    assert_eq!(whole["oscillation"]["windowing"]["mode"], "whole");
    assert_eq!(whole["oscillation"]["windows"].as_array().unwrap().len(), 1);
    let osc = bin()
        .args(["oscillation", c.log.to_str().unwrap(), "--plant", c.plant_path.to_str().unwrap(), "--window", "whole", "--json", "-q"])
        .output()
        .unwrap();
    let osc: Value = serde_json::from_slice(&osc.stdout).unwrap();
    assert_eq!(osc["windowing"], whole["oscillation"]["windowing"]);
    let none = audit_json(&c, &["--no-reident", "--no-oscillation"]);
    assert!(none.get("oscillation").is_none(), "{:?}", none.get("oscillation"));
    assert!(none["findings"].as_array().unwrap().iter().all(|f| f["topic"] != "oscillation"));
    let dir = c._dir.path().join("no-osc");
    bin()
        .args([
            "audit",
            c.log.to_str().unwrap(),
            "--plant",
            c.plant_path.to_str().unwrap(),
            "--no-reident",
            "--no-oscillation",
            "-o",
            dir.to_str().unwrap(),
            "-q",
        ])
        .assert()
        .success();
    let html = std::fs::read_to_string(dir.join("report.html")).unwrap();
    assert!(html.contains("Not analysed (--no-oscillation)."), "the report says why the section is empty");
    let out = bin()
        .args(["audit", c.log.to_str().unwrap(), "--plant", c.plant_path.to_str().unwrap(), "--window", "3 fortnights", "-q"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--window") && err.lines().count() == 1, "{err}");
}
