//! Where every series of a frame goes, from the plant file: entity paths,
//! styles and the views they group into. Pure placement; nothing is sent.

use std::collections::BTreeSet;

use rerun::EntityPath;

use super::paths::{self, role};
use super::style::{Style, colour, const_style, role_style};
use crate::frame::TagFrame;
use crate::plant::{Limit, Plant};

/// Where a series' values come from.
pub(super) enum Source {
    /// Column `j` of the frame.
    Tag(usize),
    /// A constant (a range end, a limit given as a number).
    Const(f64),
}

/// One series of the recording: its path, the tag it shows, its style.
pub(super) struct Series {
    pub(super) path: EntityPath,
    pub(super) tag: Option<String>,
    pub(super) style: Style,
    pub(super) source: Source,
}

/// One time-series view of the default layout.
pub(super) struct ViewSpec {
    pub(super) name: String,
    pub(super) origin: EntityPath,
    /// Children of `origin` to show; empty = the whole subtree.
    pub(super) children: Vec<String>,
    /// Height share within a loop's column.
    pub(super) share: f32,
    /// Show the legend (off where the title says it all: op, mode).
    pub(super) legend: bool,
}

/// A group of views: one loop (a column: pv/sp, op, mode) or one MPC app (a
/// grid of MV, CV and FF plots).
pub(super) struct Group {
    pub(super) mpc: bool,
    pub(super) views: Vec<ViewSpec>,
}

/// Where every series goes, from the frame and the plant; pure placement.
pub(super) struct Plan {
    pub(super) series: Vec<Series>,
    pub(super) groups: Vec<Group>,
    pub(super) missing: Vec<String>,
    /// Apps whose `mpc/<app>/on` comes from the status tag.
    pub(super) on_from_tag: BTreeSet<String>,
    pub(super) other_tags: bool,
}

/// Place every tag of `frame`: the plant's loops and MPC applications at
/// their paths, the rest under `tags/`.
pub(super) fn plan(frame: &TagFrame, plant: Option<&Plant>) -> Plan {
    let mut p = Plan { series: Vec::new(), groups: Vec::new(), missing: Vec::new(), on_from_tag: BTreeSet::new(), other_tags: false };
    let mut placed = vec![false; frame.tags.len()];
    let mut missing = BTreeSet::new();
    let mut add_tag = |p: &mut Plan, path: EntityPath, role: &str, tag: &str| -> bool {
        match frame.column(tag) {
            Some(j) => {
                placed[j] = true;
                p.series.push(Series { path, tag: Some(tag.to_string()), style: role_style(role, tag), source: Source::Tag(j) });
                true
            }
            None => {
                missing.insert(tag.to_string());
                false
            }
        }
    };
    if let Some(plant) = plant {
        let file = &plant.file;
        let range = |tag: &str| file.tag_range(tag);
        for l in &file.loops {
            let unit = l.unit.as_deref();
            let mut pv_view = vec![role::PV.to_string()];
            let mut op_view = Vec::new();
            add_tag(&mut p, paths::loop_var(unit, &l.name, role::PV), role::PV, &l.pv);
            if let Some([lo, hi]) = range(&l.pv) {
                for (role, end, v) in [(role::PV_HIGH, role::HIGH, hi), (role::PV_LOW, role::LOW, lo)] {
                    let name = format!("pv range {end} = {v}");
                    p.series.push(Series {
                        path: paths::loop_var(unit, &l.name, role),
                        tag: None,
                        // The instrument span would flatten a well-controlled
                        // pv: in the legend, hidden until clicked.
                        style: Style { visible: false, ..const_style(name, colour::RANGE) },
                        source: Source::Const(v),
                    });
                    pv_view.push(role.to_string());
                }
            }
            if let Some(sp) = &l.sp {
                add_tag(&mut p, paths::loop_var(unit, &l.name, role::SP), role::SP, sp);
                pv_view.push(role::SP.into());
            }
            if let Some(op) = &l.op {
                add_tag(&mut p, paths::loop_var(unit, &l.name, role::OP), role::OP, op);
                op_view.push(role::OP.to_string());
                if let Some([lo, hi]) = range(op) {
                    for (role, end, v) in [(role::OP_HIGH, role::HIGH, hi), (role::OP_LOW, role::LOW, lo)] {
                        let name = format!("op range {end} = {v}");
                        p.series.push(Series {
                            path: paths::loop_var(unit, &l.name, role),
                            tag: None,
                            style: const_style(name, colour::RANGE),
                            source: Source::Const(v),
                        });
                        op_view.push(role.to_string());
                    }
                }
            }
            let title = match unit {
                Some(u) => format!("{} ({u})", l.name),
                None => l.name.clone(),
            };
            let mut views = vec![ViewSpec {
                name: format!("{title} · pv, sp"),
                origin: paths::loop_root(unit, &l.name),
                children: pv_view,
                share: 3.0,
                legend: true,
            }];
            if !op_view.is_empty() {
                views.push(ViewSpec {
                    name: format!("{title} · op"),
                    origin: paths::loop_root(unit, &l.name),
                    children: op_view,
                    share: 2.0,
                    legend: false,
                });
            }
            if let Some(mode) = &l.mode {
                add_tag(&mut p, paths::loop_var(unit, &l.name, role::MODE), role::MODE, mode);
                views.push(ViewSpec {
                    name: format!("{title} · mode"),
                    origin: paths::loop_root(unit, &l.name),
                    children: vec![role::MODE.into()],
                    share: 1.5,
                    legend: false,
                });
            }
            p.groups.push(Group { mpc: false, views });
        }
        for app in &file.mpc {
            let a = app.name.as_str();
            let mut views = Vec::new();
            if !app.status.is_empty() && add_tag(&mut p, paths::mpc_on(a), role::ON, &app.status) {
                p.on_from_tag.insert(a.to_string());
            }
            let mut var = |p: &mut Plan,
                           kind: &str,
                           name: &str,
                           value: (&str, &str),
                           lp: Option<&String>,
                           high: Option<&Limit>,
                           low: Option<&Limit>| {
                add_tag(p, paths::mpc_var(a, kind, name, value.0), value.0, value.1);
                if let Some(t) = lp {
                    add_tag(p, paths::mpc_var(a, kind, name, role::LP_TARGET), role::LP_TARGET, t);
                }
                for (role, lim) in [(role::HIGH, high), (role::LOW, low)] {
                    match lim {
                        Some(Limit::Tag(t)) => {
                            add_tag(p, paths::mpc_var(a, kind, name, role), role, t);
                        }
                        Some(Limit::Const(v)) => p.series.push(Series {
                            path: paths::mpc_var(a, kind, name, role),
                            tag: None,
                            style: const_style(format!("{role} = {v}"), colour::LIMIT),
                            source: Source::Const(*v),
                        }),
                        None => {}
                    }
                }
                views.push(ViewSpec {
                    name: format!("{a} · {} {name}", kind.to_uppercase()),
                    origin: paths::mpc_var_root(a, kind, name),
                    children: Vec::new(),
                    share: 1.0,
                    legend: true,
                });
            };
            for mv in &app.mv {
                var(&mut p, paths::MV, &mv.name, (role::SP, &mv.sp), mv.lp_target.as_ref(), mv.high.as_ref(), mv.low.as_ref());
            }
            for cv in &app.cv {
                var(&mut p, paths::CV, &cv.name, (role::PV, &cv.pv), cv.lp_target.as_ref(), cv.high.as_ref(), cv.low.as_ref());
            }
            for ff in &app.ff {
                var(&mut p, paths::FF, &ff.name, (role::PV, &ff.tag), None, None, None);
            }
            views.insert(
                0,
                ViewSpec {
                    name: format!("MPC {a} · on"),
                    origin: paths::mpc_root(a),
                    children: vec![role::ON.into()],
                    share: 1.0,
                    legend: false,
                },
            );
            p.groups.push(Group { mpc: true, views });
        }
    }
    for (j, tag) in frame.tags.iter().enumerate() {
        if !placed[j] {
            p.other_tags = true;
            p.series.push(Series {
                path: paths::tag(tag),
                tag: Some(tag.clone()),
                style: Style { name: tag.clone(), color: None, width: 1.5, step: false, visible: true },
                source: Source::Tag(j),
            });
        }
    }
    p.missing = missing.into_iter().collect();
    p
}
