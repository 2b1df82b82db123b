//! Entity paths of the recording: the one place they are built.
//!
//! Every name argument (tag, loop, unit, application, MV/CV/FF, input) is
//! raw (unescaped); each becomes one [`EntityPathPart`], so reserved
//! characters are escaped by Rerun and a `/` in a name never creates a
//! level. An empty name becomes `(empty)`. The fixed parts of the hierarchy
//! (`plant`, `diag`, `cusum`, …) are the constants and functions here; the
//! writers and the layout name no path part of their own.
//!
//! Families: the replay's (`plant/…`, `mpc/…`, `tags/…`, `overview/…`,
//! `events/…`) at the top level, the diagnostics' in [`oscillation`],
//! [`validation`], [`mismatch`] and [`audit`], the layout's view queries
//! ([`include()`], [`include_child`], …) and the blueprint's view properties
//! ([`view_time_axis`], …) at the end.

use rerun::{EntityPath, EntityPathPart};

fn part(s: &str) -> EntityPathPart {
    if s.is_empty() { EntityPathPart::new("(empty)") } else { EntityPathPart::new(s) }
}

fn path(parts: &[&str]) -> EntityPath {
    EntityPath::new(parts.iter().map(|p| part(p)).collect())
}

/// `<root>/<leaf>`: one more part under `root` (a role or leaf constant of
/// this module).
pub fn child(root: &EntityPath, leaf: &str) -> EntityPath {
    root.join(&path(&[leaf]))
}

/// Roles: the leaves under a loop (`plant/<unit>/<loop>/<role>`) or an MPC
/// variable (`mpc/<app>/<kind>/<name>/<role>`), and the status line.
pub mod role {
    /// A loop's or CV's measurement, an FF's value.
    pub const PV: &str = "pv";
    /// A loop's set point, an MV's value sent down.
    pub const SP: &str = "sp";
    /// A loop's controller output.
    pub const OP: &str = "op";
    /// A loop's mode.
    pub const MODE: &str = "mode";
    /// The pv range's upper end (from `[tags]`).
    pub const PV_HIGH: &str = "pv_high";
    /// The pv range's lower end.
    pub const PV_LOW: &str = "pv_low";
    /// The op range's upper end.
    pub const OP_HIGH: &str = "op_high";
    /// The op range's lower end.
    pub const OP_LOW: &str = "op_low";
    /// An MV's or CV's LP target.
    pub const LP_TARGET: &str = "lp_target";
    /// An MV's or CV's high limit.
    pub const HIGH: &str = "high";
    /// An MV's or CV's low limit.
    pub const LOW: &str = "low";
    /// An application's status (`mpc/<app>/on`).
    pub const ON: &str = "on";
}

/// Kind of an MPC variable: manipulated.
pub const MV: &str = "mv";
/// Kind of an MPC variable: controlled.
pub const CV: &str = "cv";
/// Kind of an MPC variable: feed-forward (measured disturbance).
pub const FF: &str = "ff";

/// `plant/<unit>/<loop>`, or `plant/<loop>` without a unit.
pub fn loop_root(unit: Option<&str>, name: &str) -> EntityPath {
    match unit {
        Some(u) => path(&["plant", u, name]),
        None => path(&["plant", name]),
    }
}

/// `plant/<unit>/<loop>/<role>` (a [`role`]: `pv`, `op`, `sp`, `mode`, `pv_high`, …).
pub fn loop_var(unit: Option<&str>, name: &str, role: &str) -> EntityPath {
    child(&loop_root(unit, name), role)
}

/// `mpc/<app>`.
pub fn mpc_root(app: &str) -> EntityPath {
    path(&["mpc", app])
}

/// `mpc/<app>/on`: the status tag, or 0/1 from the periods.
pub fn mpc_on(app: &str) -> EntityPath {
    child(&mpc_root(app), role::ON)
}

/// `mpc/<app>/state`: `on`/`off` state lanes.
pub fn mpc_state(app: &str) -> EntityPath {
    path(&["mpc", app, "state"])
}

/// `mpc/<app>/events`: the app's period boundaries as text.
pub fn mpc_events(app: &str) -> EntityPath {
    path(&["mpc", app, "events"])
}

/// `mpc/<app>/<kind>/<name>` with kind [`MV`], [`CV`] or [`FF`].
pub fn mpc_var_root(app: &str, kind: &str, name: &str) -> EntityPath {
    path(&["mpc", app, kind, name])
}

/// `mpc/<app>/<kind>/<name>/<role>` (`sp`, `pv`, `lp_target`, `high`, `low`).
pub fn mpc_var(app: &str, kind: &str, name: &str, role: &str) -> EntityPath {
    path(&["mpc", app, kind, name, role])
}

/// `tags`: root of the tags the plant does not place.
pub fn tags_root() -> EntityPath {
    path(&["tags"])
}

/// `tags/<tag>`: one part, whatever the tag contains.
pub fn tag(tag: &str) -> EntityPath {
    path(&["tags", tag])
}

/// `overview`: root of the downsampled series of long frames.
pub fn overview_root() -> EntityPath {
    path(&["overview"])
}

/// `overview/<path>`: the min/max overview of the series at `of` (e.g.
/// `overview/plant/<unit>/<loop>/pv` for `plant/<unit>/<loop>/pv`).
pub fn overview(of: &EntityPath) -> EntityPath {
    overview_root().join(of)
}

/// `events/periods`: every period boundary as text.
pub fn periods() -> EntityPath {
    path(&["events", "periods"])
}

/// `events/quality`: root of the data-quality state lanes.
pub fn quality_root() -> EntityPath {
    path(&["events", "quality"])
}

/// `events/quality/<tag>` (or `events/quality/all-tags` for periods
/// that concern the whole log).
pub fn quality(tag: Option<&str>) -> EntityPath {
    path(&["events", "quality", tag.unwrap_or("all-tags")])
}

/// The oscillation findings (`diag/oscillation/…`; drawn by
/// `oscillation.rs`).
pub mod oscillation {
    use super::{EntityPath, child, path};

    /// `diag/oscillation/envelope`: the spectral envelope of each window.
    pub fn envelope() -> EntityPath {
        path(&["diag", "oscillation", "envelope"])
    }

    /// `diag/oscillation/diagnosis`: one text entry per oscillation.
    pub fn diagnosis() -> EntityPath {
        path(&["diag", "oscillation", "diagnosis"])
    }

    /// `diag/oscillation/osc<rank>`: one oscillation's series.
    pub fn root(rank: usize) -> EntityPath {
        path(&["diag", "oscillation", &format!("osc{rank}")])
    }

    /// `diag/oscillation/osc<rank>/statistic`.
    pub fn statistic_root(rank: usize) -> EntityPath {
        child(&root(rank), "statistic")
    }

    /// `diag/oscillation/osc<rank>/statistic/<tag>`: Eq. 2.13 per window.
    pub fn statistic(rank: usize, tag: &str) -> EntityPath {
        child(&statistic_root(rank), tag)
    }

    /// `diag/oscillation/osc<rank>/limit`: χ²₂(α).
    pub fn limit(rank: usize) -> EntityPath {
        child(&root(rank), "limit")
    }

    /// `diag/oscillation/osc<rank>/oci`.
    pub fn oci_root(rank: usize) -> EntityPath {
        child(&root(rank), "oci")
    }

    /// `diag/oscillation/osc<rank>/oci/<tag>`: Eq. 3.1 per window.
    pub fn oci(rank: usize, tag: &str) -> EntityPath {
        child(&oci_root(rank), tag)
    }

    /// `diag/oscillation/osc<rank>/oci_limit`: OCI = 1.
    pub fn oci_limit(rank: usize) -> EntityPath {
        child(&root(rank), "oci_limit")
    }

    /// `diag/oscillation/osc<rank>/summary`: the diagnosis as markdown.
    pub fn summary(rank: usize) -> EntityPath {
        child(&root(rank), "summary")
    }

    fn of_loop(name: &str, what: &str) -> EntityPath {
        path(&["diag", "oscillation", "loops", name, what])
    }

    /// `diag/oscillation/loops/<loop>/bicoherence`: the bic² map.
    pub fn bicoherence(name: &str) -> EntityPath {
        of_loop(name, "bicoherence")
    }

    /// `diag/oscillation/loops/<loop>/pv_op`: band-passed (op, pv) points.
    pub fn pv_op(name: &str) -> EntityPath {
        of_loop(name, "pv_op")
    }

    /// `diag/oscillation/loops/<loop>/pv_op/ellipse`: the fitted ellipse.
    pub fn ellipse(name: &str) -> EntityPath {
        child(&pv_op(name), "ellipse")
    }

    /// `diag/oscillation/loops/<loop>/stiction`: the stiction assessment's
    /// verdict, reasoning and methods table.
    pub fn stiction(name: &str) -> EntityPath {
        of_loop(name, "stiction")
    }

    /// `diag/oscillation/loops/<loop>/stiction_pv_op`: raw (op, pv) over the
    /// fitted stretches.
    pub fn stiction_pv_op(name: &str) -> EntityPath {
        of_loop(name, "stiction_pv_op")
    }

    /// `diag/oscillation/loops/<loop>/stiction_pv_op/model`: (op, pv) of the
    /// fitted stiction model, drawn over the data.
    pub fn stiction_model(name: &str) -> EntityPath {
        child(&stiction_pv_op(name), "model")
    }

    fn digraph(what: &str) -> EntityPath {
        path(&["diag", "oscillation", "digraph", what])
    }

    /// `diag/oscillation/digraph/adjacency`: the adjacency matrix X.
    pub fn adjacency() -> EntityPath {
        digraph("adjacency")
    }

    /// `diag/oscillation/digraph/reachability`: the reachability matrix R.
    pub fn reachability() -> EntityPath {
        digraph("reachability")
    }

    /// `diag/oscillation/digraph/table`: both matrices with names.
    pub fn digraph_table() -> EntityPath {
        digraph("table")
    }
}

/// The loop-validation findings (`diag/validation/…`; see
/// [`super::validation`]). Each loop's methods have a root; their series
/// are the leaf constants under it ([`child`]).
pub mod validation {
    use super::{EntityPath, path};

    /// The test statistic η_t or μ_t under a divergence root.
    pub const STATISTIC: &str = "statistic";
    /// The lower CUSUM s_L under a divergence root.
    pub const CUSUM: &str = "cusum";
    /// The limit beside a method's series (H, 1, the FM limit).
    pub const LIMIT: &str = "limit";
    /// A proposition's largest test value per window.
    pub const WORST: &str = "worst";
    /// A proposition's test value per frequency.
    pub const SPECTRUM: &str = "spectrum";
    /// FM per window.
    pub const FM: &str = "fm";
    /// RMQI per window.
    pub const RMQI: &str = "rmqi";
    /// |1/G_Δ(f)| of the whole record.
    pub const INV_G_DELTA: &str = "inv_g_delta";
    /// |T̂Δ_m(f)| of the whole record.
    pub const T_DELTA_M: &str = "t_delta_m";

    /// `diag/validation/<loop>/divergence/alg<k>`: the two-model test.
    pub fn divergence(name: &str, algorithm: u8) -> EntityPath {
        path(&["diag", "validation", name, "divergence", &format!("alg{algorithm}")])
    }

    /// `diag/validation/<loop>/robust/<proposition>`.
    pub fn robust(name: &str, proposition: &str) -> EntityPath {
        path(&["diag", "validation", name, "robust", proposition])
    }

    /// `diag/validation/<loop>/fm`: FM and RMQI.
    pub fn fm(name: &str) -> EntityPath {
        path(&["diag", "validation", name, FM])
    }

    /// `diag/validation/alarms`: every validation alarm interval.
    pub fn alarms() -> EntityPath {
        path(&["diag", "validation", "alarms"])
    }
}

/// The parity-space findings (`diag/mismatch/…`; see [`super::validation`]).
pub mod mismatch {
    use super::{EntityPath, path};

    /// An index's value per sample, under [`index`].
    pub const VALUE: &str = "value";
    /// χ²_dof(α) beside it.
    pub const LIMIT: &str = "limit";

    /// `diag/mismatch/<app>/<index>` (`eta_abc`, `eta_ac`, `eta_c`).
    pub fn index(app: &str, index: &str) -> EntityPath {
        path(&["diag", "mismatch", app, index])
    }

    /// `diag/mismatch/<app>/isolation`: the Table 4.1 verdicts and alarms.
    pub fn isolation(app: &str) -> EntityPath {
        path(&["diag", "mismatch", app, "isolation"])
    }
}

/// The MPC audit (`diag/mpc/…`, `diag/audit/…`; see [`super::audit`]):
/// roots by application and variable, the leaves as constants.
pub mod audit {
    use super::{EntityPath, path};

    /// Service factor per window, under an application.
    pub const SERVICE_FACTOR: &str = "service_factor";
    /// Limit-violation episodes, under an application.
    pub const EPISODES: &str = "episodes";
    /// Findings, under an application or [`audit`].
    pub const FINDINGS: &str = "findings";
    /// The whole-log tables, under an application or [`audit`].
    pub const SUMMARY: &str = "summary";
    /// A CV's fits per window (the group), with the four below under it.
    pub const FIT: &str = "fit";
    /// Simulation fit.
    pub const SIMULATION: &str = "simulation";
    /// 1-step prediction fit.
    pub const PREDICTION_1: &str = "prediction_1";
    /// p-step prediction fit.
    pub const PREDICTION_P: &str = "prediction_p";
    /// Model index (Eq. 7.8).
    pub const MODEL_INDEX: &str = "model_index";
    /// A CV's share of MPC-on time out of limits.
    pub const OUT_OF_LIMITS: &str = "out_of_limits";
    /// A CV's mean violation.
    pub const AVERAGE_VIOLATION: &str = "average_violation";
    /// An MV's share of MPC-on time at its high limit.
    pub const HIGH_LIMIT_ACTIVATION: &str = "high_limit_activation";
    /// An MV's share of MPC-on time at its low limit.
    pub const LOW_LIMIT_ACTIVATION: &str = "low_limit_activation";
    /// Re-identification, under an application.
    pub const REIDENT: &str = "reident";
    /// The re-identified model's step response.
    pub const NEW: &str = "new";
    /// The plant file's model's step response.
    pub const OLD: &str = "old";

    /// `diag/mpc/<app>`.
    pub fn app_root(app: &str) -> EntityPath {
        path(&["diag", "mpc", app])
    }

    /// `diag/mpc/<app>/<parts…>` (`service_factor`, `episodes`, `findings`, `summary`).
    pub fn of_app(app: &str, parts: &[&str]) -> EntityPath {
        let mut v = vec!["diag", "mpc", app];
        v.extend_from_slice(parts);
        path(&v)
    }

    /// `diag/mpc/<app>/<kind>/<name>/<parts…>` with kind `mv` or `cv`.
    pub fn var(app: &str, kind: &str, name: &str, parts: &[&str]) -> EntityPath {
        let mut v = vec!["diag", "mpc", app, kind, name];
        v.extend_from_slice(parts);
        path(&v)
    }

    /// `diag/mpc/<app>/reident/<cv>/<input>/<which>` with which `new` or `old`.
    pub fn reident(app: &str, cv: &str, input: &str, which: &str) -> EntityPath {
        path(&["diag", "mpc", app, REIDENT, cv, input, which])
    }

    /// `diag/audit/<what>` (`findings`, `summary`): what belongs to no application.
    pub fn audit(what: &str) -> EntityPath {
        path(&["diag", "audit", what])
    }
}

/// View contents: the whole subtree of the view's origin.
pub const ORIGIN_SUBTREE: &str = "$origin/**";

/// View contents: `+ <path>`.
pub fn include(p: &EntityPath) -> String {
    format!("+ {p}")
}

/// View contents: `+ <path>/**`, the path and everything under it.
pub fn include_subtree(p: &EntityPath) -> String {
    format!("+ {p}/**")
}

/// View contents: `+ $origin/<leaf>`, one part under the view's origin.
pub fn include_child(leaf: &str) -> String {
    format!("+ $origin/{}", part(leaf).escaped_string())
}

/// Blueprint: a time-series view's `TimeAxis` property.
pub fn view_time_axis(view: &EntityPath) -> EntityPath {
    view.join(&EntityPath::from_single_string("TimeAxis"))
}

/// Blueprint: a time-series view's `PlotLegend` property.
pub fn view_legend(view: &EntityPath) -> EntityPath {
    view.join(&EntityPath::from_single_string("PlotLegend"))
}

/// Blueprint: a text-log view's `TextLogColumns` property.
pub fn view_text_log_columns(view: &EntityPath) -> EntityPath {
    view.join(&EntityPath::from_single_string("TextLogColumns"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_escape_reserved_characters_in_one_part() {
        let p = tag("/plant/LC2.pv");
        assert_eq!(p.len(), 2);
        assert_eq!(p.to_string(), r"/tags/\/plant\/LC2.pv");
        let p = tag("FIC 101 Δp");
        assert_eq!(p.to_string(), r"/tags/FIC\ 101\ Δp");
        assert_eq!(EntityPath::from(p.to_string()), p, "the printed path parses back");
        assert_eq!(loop_var(Some("Unit 1"), "LC1", role::PV).to_string(), r"/plant/Unit\ 1/LC1/pv");
        assert_eq!(loop_var(None, "LC1", role::PV).to_string(), "/plant/LC1/pv");
        assert_eq!(mpc_var("KHU", MV, "MV1", role::HIGH).to_string(), "/mpc/KHU/mv/MV1/high");
        assert_eq!(tag("").to_string(), r"/tags/\(empty\)");
    }

    #[test]
    fn diagnostic_families_keep_their_layout() {
        assert_eq!(oscillation::statistic(2, "LC1.pv").to_string(), "/diag/oscillation/osc2/statistic/LC1.pv");
        assert_eq!(oscillation::ellipse("FC1").to_string(), "/diag/oscillation/loops/FC1/pv_op/ellipse");
        assert_eq!(child(&validation::divergence("LC1", 2), validation::CUSUM).to_string(), "/diag/validation/LC1/divergence/alg2/cusum");
        assert_eq!(child(&validation::fm("LC1"), validation::FM).to_string(), "/diag/validation/LC1/fm/fm");
        assert_eq!(child(&mismatch::index("KHU", "eta_ac"), mismatch::VALUE).to_string(), "/diag/mismatch/KHU/eta_ac/value");
        assert_eq!(audit::var("KHU", CV, "CV4", &[audit::FIT, audit::SIMULATION]).to_string(), "/diag/mpc/KHU/cv/CV4/fit/simulation");
        assert_eq!(audit::reident("KHU", "CV4", "MV1", audit::OLD).to_string(), "/diag/mpc/KHU/reident/CV4/MV1/old");
        assert_eq!(include_child("a b"), r"+ $origin/a\ b");
    }
}
