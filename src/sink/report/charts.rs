//! The report's chart types, drawn on a [`Canvas`]: status strips, bars
//! (vertical, horizontal grouped, stacked), line charts, trajectories with a
//! min/max envelope, event lanes and step-response small multiples. They
//! take values already computed by the audit (or series decimated for
//! display) and only place them.

use super::series::{Bin, State};
use super::svg::{
    AXIS, Anchor, Area, Canvas, Dash, GRID, INK, Key, LegendItem, Linear, MUTED, OFF, ON, Plot, Text, UNKNOWN, bold_width, nice_domain,
    nice_step, simplify, text_width, tick_label, ticks, x_time_axis, y_axis,
};

/// Width of full-width plots, px.
pub(crate) const WIDE: f64 = 1140.0;

/// Width of a column of bold 11 px labels, with the gap to the plot.
fn label_width(labels: impl Iterator<Item = impl AsRef<str>>, min: f64) -> f64 {
    labels.map(|l| bold_width(l.as_ref(), 11.0)).fold(min, f64::max) + 18.0
}

fn pct_text(v: f64) -> String {
    super::fmt::pct_plain(v)
}

/// One lane of a status strip.
#[derive(Debug, Clone)]
pub(crate) struct StatusLane {
    /// Application name.
    pub label: String,
    /// Runs of the status (`None`: the tag is not in the frame).
    pub runs: Option<Vec<(f64, f64, State)>>,
    /// The longest on stretch, ns.
    pub longest: Option<(f64, f64)>,
}

/// What the states of a status strip mean, in the legend and the tips.
#[derive(Debug, Clone, Copy)]
pub(crate) struct StripWords {
    /// [`State::On`].
    pub on: &'static str,
    /// [`State::Off`].
    pub off: &'static str,
    /// [`State::Unknown`].
    pub unknown: &'static str,
    /// The bracket under a lane.
    pub longest: &'static str,
    /// A lane without runs.
    pub missing: &'static str,
}

/// The MPC status strips of the service section.
pub(crate) const MPC_STATUS: StripWords = StripWords {
    on: "MPC on",
    off: "MPC off",
    unknown: "status not valid",
    longest: "longest on stretch",
    missing: "status tag not in the log",
};

/// On/off strips, one lane per application (or per oscillation: found / not
/// found per window), over `[t0, t1]` (ns), with window boundaries and the
/// longest on stretch marked.
#[allow(clippy::too_many_arguments)]
pub(crate) fn timeline(
    id: &str,
    title: &str,
    desc: &str,
    t0: f64,
    t1: f64,
    lanes: &[StatusLane],
    windows: &[(f64, String)],
    words: &StripWords,
) -> Plot {
    let left = label_width(lanes.iter().map(|l| &l.label), 40.0);
    let lane_h = 24.0;
    let top = 44.0;
    let h = top + lanes.len() as f64 * (lane_h + 18.0) + 34.0;
    let mut c = Canvas::new(id, WIDE, h);
    let area = Area { x: left, y: top, w: WIDE - left - 16.0, h: lanes.len() as f64 * (lane_h + 18.0) - 8.0 };
    let x = Linear::new(t0, t1, area.x, area.x + area.w);
    c.legend(
        left,
        14.0,
        &[
            LegendItem { label: words.on, color: ON, key: Key::Box },
            LegendItem { label: words.off, color: OFF, key: Key::Box },
            LegendItem { label: words.unknown, color: UNKNOWN, key: Key::Box },
            LegendItem { label: words.longest, color: INK, key: Key::Line(Dash::Solid) },
        ],
    );
    for (i, (ws, label)) in windows.iter().enumerate() {
        let px = x.at(*ws);
        c.line(px, area.y - 8.0, px, area.y + area.h, AXIS, 1.0, Dash::Dashed);
        let next = windows.get(i + 1).map_or(t1, |w| w.0);
        let mid = x.at((ws + next) / 2.0);
        c.text(mid, area.y - 10.0 + 6.0 - 4.0, label, Text::tick().at(Anchor::Middle));
    }
    for (i, lane) in lanes.iter().enumerate() {
        let y = area.y + i as f64 * (lane_h + 18.0);
        c.text(left - 8.0, y + lane_h / 2.0 + 4.0, &lane.label, Text::plain().at(Anchor::End).bold());
        match &lane.runs {
            None => {
                c.rect(area.x, y, area.w, lane_h, UNKNOWN, None);
                c.text(area.x + 8.0, y + lane_h / 2.0 + 4.0, words.missing, Text::tick().fill(INK));
            }
            Some(runs) => {
                for &(a, b, st) in runs {
                    let (fill, what) = match st {
                        State::On => (ON, words.on),
                        State::Off => (OFF, words.off),
                        State::Unknown => (UNKNOWN, words.unknown),
                    };
                    let tip = format!("{}: {what}: {} – {}", lane.label, super::fmt::time(a as i64), super::fmt::time(b as i64));
                    c.rect(x.at(a), y, (x.at(b) - x.at(a)).max(0.6), lane_h, fill, Some(&tip));
                }
            }
        }
        if let Some((a, b)) = lane.longest {
            let (pa, pb) = (x.at(a), x.at(b));
            let yb = y + lane_h + 5.0;
            c.line(pa, yb, pb, yb, INK, 2.0, Dash::Solid);
            c.line(pa, yb - 3.0, pa, yb + 3.0, INK, 1.5, Dash::Solid);
            c.line(pb, yb - 3.0, pb, yb + 3.0, INK, 1.5, Dash::Solid);
        }
    }
    x_time_axis(&mut c, Area { h: area.h + 2.0, ..area }, x, false);
    c.finish(title, desc)
}

/// Vertical bars, one per label, with the value on top; `reference` draws
/// a dashed line (the whole-log value) with its label.
#[allow(clippy::too_many_arguments)]
pub(crate) fn vbars(
    id: &str,
    title: &str,
    desc: &str,
    labels: &[String],
    values: &[Option<f64>],
    color: &str,
    y_max: f64,
    reference: Option<(f64, &str)>,
) -> Plot {
    let w = (150.0 + 110.0 * labels.len() as f64).clamp(420.0, WIDE);
    let h = 230.0;
    let mut c = Canvas::new(id, w, h);
    let area = Area { x: 48.0, y: 18.0, w: w - 48.0 - 120.0, h: h - 18.0 - 40.0 };
    let vmax = values.iter().flatten().copied().fold(y_max, f64::max);
    let y = Linear::new(0.0, nice_domain(0.0, vmax, 5).1, area.y + area.h, area.y);
    y_axis(&mut c, area, y, 5, " %");
    let slot = area.w / labels.len().max(1) as f64;
    let bw = (slot * 0.6).min(56.0);
    for (i, (l, v)) in labels.iter().zip(values).enumerate() {
        let cx = area.x + slot * (i as f64 + 0.5);
        match v {
            Some(v) => {
                let tip = format!("{l}: {}", pct_text(*v));
                c.rect(cx - bw / 2.0, y.at(v.max(0.0)), bw, y.at(0.0) - y.at(v.max(0.0)), color, Some(&tip));
                c.text(cx, y.at(v.max(0.0)) - 4.0, &pct_text(*v), Text::plain().at(Anchor::Middle).bold());
            }
            None => c.text(cx, y.at(0.0) - 4.0, "–", Text::plain().at(Anchor::Middle)),
        }
        c.text(cx, area.y + area.h + 15.0, l, Text::tick().fill(INK).at(Anchor::Middle));
    }
    if let Some((r, label)) = reference {
        let py = y.at(r);
        c.line(area.x, py, area.x + area.w, py, INK, 1.2, Dash::Dashed);
        c.text(area.x + area.w + 6.0, py + 3.5, &format!("{label} {}", pct_text(r)), Text::tick().fill(INK));
    }
    c.finish(title, desc)
}

/// One bar of a stacked bar chart.
#[derive(Debug, Clone)]
pub(crate) struct StackRow {
    /// Row label (`MV1`).
    pub label: String,
    /// Segment values in key order (`None`: not drawn).
    pub values: Vec<Option<f64>>,
    /// Text to the right (cost action, "stuck").
    pub note: String,
    /// Draw the note emphasised.
    pub alert: bool,
}

/// Horizontal 0–100 % stacked bars; `keys` are (name, colour) per segment.
pub(crate) fn stacked_hbars(id: &str, title: &str, desc: &str, keys: &[(&str, &str)], rows: &[StackRow]) -> Plot {
    let left = label_width(rows.iter().map(|r| &r.label), 36.0);
    let note_w = rows.iter().map(|r| bold_width(&r.note, 11.0)).fold(120.0, f64::max) + 24.0;
    let (row_h, gap, top) = (22.0, 10.0, 30.0);
    let h = top + rows.len() as f64 * (row_h + gap) + 26.0;
    let mut c = Canvas::new(id, WIDE, h);
    let area = Area { x: left, y: top, w: WIDE - left - note_w, h: rows.len() as f64 * (row_h + gap) - gap };
    let x = Linear::new(0.0, 100.0, area.x, area.x + area.w);
    let items: Vec<LegendItem<'_>> = keys.iter().map(|(n, col)| LegendItem { label: n, color: col, key: Key::Box }).collect();
    c.legend(left, 14.0, &items);
    for v in ticks(0.0, 100.0, 5) {
        let px = x.at(v);
        c.line(px, area.y - 4.0, px, area.y + area.h + 4.0, GRID, 1.0, Dash::Solid);
        c.text(px, area.y + area.h + 17.0, &format!("{} %", tick_label(v, 20.0)), Text::tick().at(Anchor::Middle));
    }
    for (i, r) in rows.iter().enumerate() {
        let y = area.y + i as f64 * (row_h + gap);
        c.text(left - 8.0, y + row_h / 2.0 + 4.0, &r.label, Text::plain().at(Anchor::End).bold());
        let mut acc = 0.0;
        for ((name, col), v) in keys.iter().zip(&r.values) {
            let Some(v) = v else { continue };
            let v = v.clamp(0.0, 100.0 - acc);
            let tip = format!("{}: {name} {}", r.label, pct_text(v));
            c.rect(x.at(acc), y, x.at(acc + v) - x.at(acc), row_h, col, Some(&tip));
            if x.at(acc + v) - x.at(acc) > 44.0 {
                c.text(
                    (x.at(acc) + x.at(acc + v)) / 2.0,
                    y + row_h / 2.0 + 4.0,
                    &pct_text(v),
                    Text::plain().at(Anchor::Middle).fill("#ffffff"),
                );
            }
            acc += v;
        }
        if r.values.iter().all(Option::is_none) {
            c.text(area.x + 6.0, y + row_h / 2.0 + 4.0, "no limits given", Text::tick());
        }
        let t = if r.alert { Text::plain().bold().fill(super::svg::BAD) } else { Text::plain().fill(MUTED) };
        c.text(area.x + area.w + 10.0, y + row_h / 2.0 + 4.0, &r.note, t);
    }
    c.finish(title, desc)
}

/// One series of a grouped horizontal bar chart.
#[derive(Debug, Clone)]
pub(crate) struct BarSeries {
    /// Legend name.
    pub name: String,
    /// Colour.
    pub color: &'static str,
    /// One value per row.
    pub values: Vec<Option<f64>>,
}

/// One panel of [`hbars`]: its own value axis.
#[derive(Debug, Clone)]
pub(crate) struct BarPanel {
    /// Axis title.
    pub title: String,
    /// Unit suffix of values (`" %"`).
    pub unit: &'static str,
    /// Series.
    pub series: Vec<BarSeries>,
    /// The domain always includes this interval.
    pub at_least: (f64, f64),
}

/// Grouped horizontal bars, rows shared by side-by-side panels; `notes` is
/// a column of text at the right (one per row, may be empty).
pub(crate) fn hbars(id: &str, title: &str, desc: &str, labels: &[String], panels: &[BarPanel], notes: &[String]) -> Plot {
    let left = label_width(labels.iter(), 36.0);
    let note_w =
        if notes.iter().any(|s| !s.is_empty()) { notes.iter().map(|s| text_width(s, 10.0)).fold(0.0, f64::max) + 18.0 } else { 8.0 };
    let nser = panels.iter().map(|p| p.series.len()).max().unwrap_or(1).max(1);
    let bar = 11.0;
    let row_h = nser as f64 * (bar + 2.0) + 10.0;
    let top = 44.0;
    let h = top + labels.len() as f64 * row_h + 30.0;
    let mut c = Canvas::new(id, WIDE, h);
    let total_w = WIDE - left - note_w;
    let pgap = 36.0;
    let pw = (total_w - pgap * (panels.len().max(1) - 1) as f64) / panels.len().max(1) as f64;
    // Legend: all series of all panels.
    let mut lx = left;
    for p in panels {
        let items: Vec<LegendItem<'_>> = p.series.iter().map(|s| LegendItem { label: &s.name, color: s.color, key: Key::Box }).collect();
        lx = c.legend(lx, 14.0, &items);
    }
    for (i, l) in labels.iter().enumerate() {
        let y = top + i as f64 * row_h;
        c.text(left - 8.0, y + row_h / 2.0 + 2.0, l, Text::plain().at(Anchor::End).bold());
        if i > 0 {
            c.line(left, y, WIDE - note_w, y, GRID, 1.0, Dash::Solid);
        }
        if let Some(n) = notes.get(i).filter(|n| !n.is_empty()) {
            c.text(WIDE - note_w + 10.0, y + row_h / 2.0 + 2.0, n, Text::tick());
        }
    }
    for (pi, p) in panels.iter().enumerate() {
        let px0 = left + pi as f64 * (pw + pgap);
        let vals = p.series.iter().flat_map(|s| s.values.iter().flatten().copied());
        let (lo, hi) = vals.fold(p.at_least, |(lo, hi), v| (lo.min(v), hi.max(v)));
        let (lo, hi) = nice_domain(lo.min(0.0), hi.max(0.0), 4);
        let text_room = 46.0;
        let x = Linear::new(lo, hi, px0 + if lo < 0.0 { text_room } else { 0.0 }, px0 + pw - text_room);
        let area_h = labels.len() as f64 * row_h;
        c.text(px0, top - 8.0, &p.title, Text::tick().fill(INK).bold());
        let step = nice_step(hi - lo, 4);
        for v in ticks(lo, hi, 4) {
            let tx = x.at(v);
            c.line(tx, top, tx, top + area_h, if v == 0.0 { AXIS } else { GRID }, 1.0, Dash::Solid);
            c.text(tx, top + area_h + 14.0, &format!("{}{}", tick_label(v, step), p.unit), Text::tick().at(Anchor::Middle));
        }
        for (i, l) in labels.iter().enumerate() {
            let y = top + i as f64 * row_h + 5.0;
            for (si, s) in p.series.iter().enumerate() {
                let by = y + si as f64 * (bar + 2.0);
                match s.values.get(i).copied().flatten() {
                    Some(v) => {
                        let (a, b) = (x.at(0.0), x.at(v));
                        let tip = format!("{l}: {} {}", s.name, super::fmt::num_unit(v, p.unit));
                        c.rect(a.min(b), by, (b - a).abs().max(if v != 0.0 { 1.0 } else { 0.0 }), bar, s.color, Some(&tip));
                        let txt = super::fmt::num_unit(v, p.unit);
                        if v >= 0.0 {
                            c.text(b + 4.0, by + bar - 2.0, &txt, Text::tick().fill(INK));
                        } else {
                            c.text(b - 4.0, by + bar - 2.0, &txt, Text::tick().fill(INK).at(Anchor::End));
                        }
                    }
                    None => c.text(x.at(0.0) + 4.0, by + bar - 2.0, "–", Text::tick()),
                }
            }
        }
    }
    c.finish(title, desc)
}

/// One drawn series of a trajectory.
#[derive(Debug, Clone)]
pub(crate) struct Trace {
    /// Legend name.
    pub name: String,
    /// Colour.
    pub color: &'static str,
    /// Stroke width.
    pub width: f64,
    /// Dash.
    pub dash: Dash,
    /// Decimated values.
    pub bins: Vec<Bin>,
}

/// Time series over `[t0, t1]` (ns) drawn as min/max envelopes, the first
/// `focus` traces setting the value axis (the others — limits — widen it
/// only when they are near, and are clipped otherwise); `shade` marks
/// spans (violation episodes) with a tooltip.
#[allow(clippy::too_many_arguments)]
pub(crate) fn trajectory(
    id: &str,
    title: &str,
    desc: &str,
    t0: f64,
    t1: f64,
    traces: &[Trace],
    focus: usize,
    shade: &[(f64, f64, String)],
    w: f64,
    h: f64,
) -> Plot {
    let mut c = Canvas::new(id, w, h);
    let area = Area { x: 58.0, y: 28.0, w: w - 58.0 - 14.0, h: h - 28.0 - 40.0 };
    let range_of = |t: &Trace| {
        t.bins
            .iter()
            .filter_map(|b| b.range)
            .fold(None, |acc: Option<(f64, f64)>, (a, b)| Some(acc.map_or((a, b), |(lo, hi)| (lo.min(a), hi.max(b)))))
    };
    let mut dom = traces
        .iter()
        .take(focus)
        .filter_map(range_of)
        .fold(None, |acc: Option<(f64, f64)>, (a, b)| Some(acc.map_or((a, b), |(lo, hi)| (lo.min(a), hi.max(b)))));
    for t in traces.iter().skip(focus) {
        if let Some((a, b)) = range_of(t) {
            dom = Some(match dom {
                None => (a, b),
                Some((lo, hi)) => {
                    let span = (hi - lo).max(1e-9 * hi.abs().max(1.0));
                    let (mut lo, mut hi) = (lo, hi);
                    if a >= lo - span && a < lo {
                        lo = a;
                    }
                    if b <= hi + span && b > hi {
                        hi = b;
                    }
                    if a <= hi + span && a > hi {
                        hi = a;
                    }
                    if b >= lo - span && b < lo {
                        lo = b;
                    }
                    (lo, hi)
                }
            });
        }
    }
    let (lo, hi) = dom.unwrap_or((0.0, 1.0));
    let pad = (hi - lo).abs() * 0.04;
    let (lo, hi) = nice_domain(lo - pad, hi + pad, 5);
    let x = Linear::new(t0, t1, area.x, area.x + area.w);
    let y = Linear::new(lo, hi, area.y + area.h, area.y);
    for (a, b, tip) in shade {
        let (pa, pb) = (x.at_clamped(*a), x.at_clamped(*b));
        c.rect(pa, area.y, (pb - pa).max(1.5), area.h, "#fbe0e0", Some(tip));
    }
    y_axis(&mut c, area, y, 5, "");
    x_time_axis(&mut c, area, x, true);
    let clip = c.clip_rect(area.x, area.y - 1.0, area.w, area.h + 2.0);
    // Limits first, then the measurement, the targets on top of it.
    let n = traces.len();
    let order = (focus.min(n)..n).chain(0..1.min(n)).chain(1..focus.min(n));
    for t in order.map(|i| &traces[i]) {
        let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut cur: Vec<(f64, f64)> = Vec::new();
        for b in &t.bins {
            match b.range {
                None => {
                    if !cur.is_empty() {
                        runs.push(simplify(&cur));
                        cur = Vec::new();
                    }
                }
                Some((a, bb)) => {
                    let px = x.at(b.t_ns);
                    let (ya, yb) = (y.at(a), y.at(bb));
                    if (ya - yb).abs() < 0.05 {
                        cur.push((px, ya));
                    } else {
                        // Start with the end nearer the previous point.
                        let prev = cur.last().map_or(ya, |p| p.1);
                        if (prev - ya).abs() <= (prev - yb).abs() {
                            cur.push((px, ya));
                            cur.push((px, yb));
                        } else {
                            cur.push((px, yb));
                            cur.push((px, ya));
                        }
                    }
                }
            }
        }
        if !cur.is_empty() {
            runs.push(simplify(&cur));
        }
        c.path(&runs, t.color, t.width, t.dash, Some(&clip));
    }
    // Name the traces that lie wholly outside the axis.
    let names: Vec<String> = traces
        .iter()
        .map(|t| match range_of(t) {
            Some((a, b)) if b < lo || a > hi => {
                let v = if (a - b).abs() <= 1e-12 * a.abs().max(1.0) {
                    super::fmt::num_plain(a)
                } else {
                    format!("{}…{}", super::fmt::num_plain(a), super::fmt::num_plain(b))
                };
                format!("{} (off scale: {v})", t.name)
            }
            _ => t.name.clone(),
        })
        .collect();
    let items: Vec<LegendItem<'_>> =
        traces.iter().zip(&names).map(|(t, n)| LegendItem { label: n, color: t.color, key: Key::Line(t.dash) }).collect();
    let lx = c.legend(area.x, 14.0, &items);
    if !shade.is_empty() {
        c.legend(lx, 14.0, &[LegendItem { label: "violation episode", color: "#fbe0e0", key: Key::Box }]);
    }
    c.frame(area.x, area.y, area.w, area.h, AXIS);
    c.finish(title, desc)
}

/// The x axis of a line chart.
#[derive(Debug, Clone)]
pub(crate) enum XAxis {
    /// Evenly spaced named points (windows).
    Categories(Vec<String>),
    /// Points 1 … n (k-step horizons), with an axis title.
    Steps(usize, String),
}

/// One series of a line chart; value `i` is at x position `i`.
#[derive(Debug, Clone)]
pub(crate) struct LineSeries {
    /// Legend name.
    pub name: String,
    /// Colour.
    pub color: &'static str,
    /// Dash.
    pub dash: Dash,
    /// Values (`None`: a gap).
    pub values: Vec<Option<f64>>,
}

/// Line chart with a value axis over `y_dom`, values below `y_dom.0` drawn
/// on the floor with an open marker; `split` draws a dotted separator
/// after that many categories (step test | weeks).
#[allow(clippy::too_many_arguments)]
pub(crate) fn lines(
    id: &str,
    title: &str,
    desc: &str,
    xa: &XAxis,
    series: &[LineSeries],
    y_dom: (f64, f64),
    unit: &str,
    split: Option<usize>,
    legend: bool,
    w: f64,
    h: f64,
) -> Plot {
    let mut c = Canvas::new(id, w, h);
    let top = if legend { 30.0 } else { 12.0 };
    let bottom = if matches!(xa, XAxis::Steps(..)) { 40.0 } else { 26.0 };
    let area = Area { x: 46.0, y: top, w: w - 46.0 - 14.0, h: h - top - bottom };
    let y = Linear::new(y_dom.0, y_dom.1, area.y + area.h, area.y);
    y_axis(&mut c, area, y, 5, unit);
    let (npts, xpos): (usize, Box<dyn Fn(usize) -> f64>) = match xa {
        XAxis::Categories(cats) => {
            let n = cats.len().max(1);
            let slot = area.w / n as f64;
            let ax = area.x;
            (n, Box::new(move |i| ax + slot * (i as f64 + 0.5)))
        }
        XAxis::Steps(n, _) => {
            let n = (*n).max(1);
            let xs = Linear::new(1.0, n as f64, area.x + 6.0, area.x + area.w - 6.0);
            (n, Box::new(move |i| xs.at(i as f64 + 1.0)))
        }
    };
    match xa {
        XAxis::Categories(cats) => {
            for (i, l) in cats.iter().enumerate() {
                c.text(xpos(i), area.y + area.h + 15.0, l, Text::tick().at(Anchor::Middle));
            }
        }
        XAxis::Steps(n, label) => {
            let step = nice_step(*n as f64, 8).max(1.0);
            for v in ticks(1.0, *n as f64, 8) {
                let i = v as usize;
                c.line(xpos(i - 1), area.y + area.h, xpos(i - 1), area.y + area.h + 4.0, AXIS, 1.0, Dash::Solid);
                c.text(xpos(i - 1), area.y + area.h + 15.0, &tick_label(v, step), Text::tick().at(Anchor::Middle));
            }
            c.text(area.x + area.w / 2.0, area.y + area.h + 32.0, label, Text::tick().fill(INK).at(Anchor::Middle));
        }
    }
    if let Some(s) = split.filter(|&s| s > 0 && s < npts) {
        let px = (xpos(s - 1) + xpos(s)) / 2.0;
        c.line(px, area.y, px, area.y + area.h, MUTED, 1.0, Dash::Dotted);
    }
    let floor = y_dom.0;
    let few = npts <= 16;
    for s in series {
        let mut runs: Vec<Vec<(f64, f64)>> = Vec::new();
        let mut cur = Vec::new();
        for i in 0..npts {
            match s.values.get(i).copied().flatten() {
                Some(v) => cur.push((xpos(i), y.at(v.max(floor)))),
                None => {
                    if !cur.is_empty() {
                        runs.push(std::mem::take(&mut cur));
                    }
                }
            }
        }
        if !cur.is_empty() {
            runs.push(cur);
        }
        c.path(&runs, s.color, 2.0, s.dash, None);
        for i in 0..npts {
            if let Some(v) = s.values.get(i).copied().flatten() {
                let tip = format!("{}: {}", s.name, super::fmt::num_unit(v, unit));
                if v < floor {
                    c.dot(xpos(i), y.at(floor), 3.5, "#ffffff", Some(&tip));
                    c.dot(xpos(i), y.at(floor), 2.0, s.color, None);
                } else if few {
                    c.dot(xpos(i), y.at(v), 3.0, s.color, Some(&tip));
                }
            }
        }
    }
    if legend {
        let items: Vec<LegendItem<'_>> =
            series.iter().map(|s| LegendItem { label: &s.name, color: s.color, key: Key::Line(s.dash) }).collect();
        c.legend(area.x, 14.0, &items);
    }
    c.frame(area.x, area.y, area.w, area.h, AXIS);
    c.finish(title, desc)
}

/// One lane of an event chart.
#[derive(Debug, Clone)]
pub(crate) struct EventLane {
    /// Lane label (`CV4 (rank 2)`).
    pub label: String,
    /// Events: start ns, end ns, colour, tooltip.
    pub events: Vec<(f64, f64, &'static str, String)>,
}

/// Events on lanes over `[t0, t1]` (ns), over a light band where the MPC
/// was on (`on`, from the status strip).
#[allow(clippy::too_many_arguments)]
pub(crate) fn lanes(
    id: &str,
    title: &str,
    desc: &str,
    t0: f64,
    t1: f64,
    lanes: &[EventLane],
    on: Option<&[(f64, f64, State)]>,
    legend: &[LegendItem<'_>],
) -> Plot {
    let left = label_width(lanes.iter().map(|l| &l.label), 40.0);
    let lane_h = 18.0;
    let top = 30.0;
    let h = top + lanes.len().max(1) as f64 * (lane_h + 6.0) + 36.0;
    let mut c = Canvas::new(id, WIDE, h);
    let area = Area { x: left, y: top, w: WIDE - left - 16.0, h: lanes.len().max(1) as f64 * (lane_h + 6.0) };
    let x = Linear::new(t0, t1, area.x, area.x + area.w);
    if let Some(on) = on {
        for &(a, b, st) in on {
            if st == State::On {
                c.rect(x.at(a), area.y, (x.at(b) - x.at(a)).max(0.6), area.h, "#e3f3ea", None);
            }
        }
    }
    x_time_axis(&mut c, area, x, true);
    for (i, lane) in lanes.iter().enumerate() {
        let y = area.y + i as f64 * (lane_h + 6.0) + 3.0;
        c.text(left - 8.0, y + lane_h / 2.0 + 4.0, &lane.label, Text::plain().at(Anchor::End).bold());
        c.line(area.x, y + lane_h / 2.0, area.x + area.w, y + lane_h / 2.0, GRID, 1.0, Dash::Solid);
        for (a, b, col, tip) in &lane.events {
            let (pa, pb) = (x.at(*a), x.at(*b));
            c.rect(pa, y, (pb - pa).max(3.0), lane_h, col, Some(tip));
        }
    }
    if lanes.is_empty() {
        c.text(area.x + 8.0, area.y + 16.0, "no violation episode with the MPC on", Text::tick().fill(INK));
    }
    let mut items = legend.to_vec();
    if on.is_some() {
        items.push(LegendItem { label: "MPC on", color: "#e3f3ea", key: Key::Box });
    }
    c.legend(left, 14.0, &items);
    c.frame(area.x, area.y, area.w, area.h, AXIS);
    c.finish(title, desc)
}

/// Old (dashed grey) and new (solid) step response of one channel; `period_s`
/// converts samples to time; `badge` is the grade letter and its colour.
pub(crate) fn step_overlay(
    id: &str,
    title: &str,
    desc: &str,
    period_s: f64,
    new: &[f64],
    old: Option<&[f64]>,
    badge: (&str, &str),
) -> Plot {
    let (w, h) = (360.0, 180.0);
    let mut c = Canvas::new(id, w, h);
    let area = Area { x: 46.0, y: 22.0, w: w - 46.0 - 10.0, h: h - 22.0 - 36.0 };
    let len = new.len().max(old.map_or(0, <[f64]>::len)).max(2);
    let total_s = (len - 1) as f64 * period_s;
    let (scale, unit) = if total_s >= 2.0 * 3600.0 {
        (3600.0, "h")
    } else if total_s >= 120.0 {
        (60.0, "min")
    } else {
        (1.0, "s")
    };
    let vals = new.iter().chain(old.into_iter().flatten()).copied().filter(|v| v.is_finite());
    let (lo, hi) = vals.fold((0.0f64, 0.0f64), |(lo, hi), v| (lo.min(v), hi.max(v)));
    let (lo, hi) = nice_domain(lo, hi, 4);
    let x = Linear::new(0.0, total_s / scale, area.x, area.x + area.w);
    let y = Linear::new(lo, hi, area.y + area.h, area.y);
    y_axis(&mut c, area, y, 4, "");
    let step = nice_step(total_s / scale, 4);
    for v in ticks(0.0, total_s / scale, 4) {
        let px = x.at(v);
        c.line(px, area.y + area.h, px, area.y + area.h + 3.0, AXIS, 1.0, Dash::Solid);
        c.text(px, area.y + area.h + 13.0, &tick_label(v, step), Text::tick().at(Anchor::Middle));
    }
    c.text(area.x + area.w / 2.0, area.y + area.h + 27.0, &format!("time after the step, {unit}"), Text::tick().at(Anchor::Middle));
    let pts = |s: &[f64]| -> Vec<(f64, f64)> {
        let stride = (s.len() / 240).max(1);
        let mut p: Vec<(f64, f64)> = s
            .iter()
            .enumerate()
            .step_by(stride)
            .filter(|(_, v)| v.is_finite())
            .map(|(i, v)| (x.at(i as f64 * period_s / scale), y.at(*v)))
            .collect();
        if let Some((i, v)) = s.iter().enumerate().next_back().filter(|(i, v)| i % stride != 0 && v.is_finite()) {
            p.push((x.at(i as f64 * period_s / scale), y.at(*v)));
        }
        p
    };
    if let Some(o) = old {
        c.path(&[pts(o)], "#7b8794", 1.8, Dash::Dashed, None);
    }
    c.path(&[pts(new)], super::svg::PALETTE[0], 2.2, Dash::Solid, None);
    c.legend(
        area.x,
        13.0,
        &[
            LegendItem { label: "new", color: super::svg::PALETTE[0], key: Key::Line(Dash::Solid) },
            LegendItem { label: "plant file", color: "#7b8794", key: Key::Line(Dash::Dashed) },
        ],
    );
    c.pill(w - 34.0, 3.0, 26.0, 16.0, badge.1);
    c.text(w - 21.0, 15.0, badge.0, Text::plain().bold().fill("#ffffff").at(Anchor::Middle));
    c.frame(area.x, area.y, area.w, area.h, AXIS);
    c.finish(title, desc)
}
