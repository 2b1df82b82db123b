//! The oscillation findings in the recording and their tab (entity paths
//! in [`super::paths::oscillation`]):
//!
//! | entity | what | archetype |
//! | --- | --- | --- |
//! | `diag/oscillation/envelope` | λ̂(ω) of each window in dB above its smallest value, up to 5× the highest oscillation (≥ 0.05 cycles/sample), at the window's first sample | `BarChart` |
//! | `diag/oscillation/osc<r>/statistic/<tag>` | 2\|β̂\|²/σ per window (Eq. 2.13) | `Scalars` (points) |
//! | `diag/oscillation/osc<r>/limit` | χ²₂(α) beside them | `Scalars` |
//! | `diag/oscillation/osc<r>/oci/<tag>` | OCI per window (Eq. 3.1), with `oci_limit` | `Scalars` (points) |
//! | `diag/oscillation/osc<r>/summary` | the diagnosis and the per-tag table | `TextDocument` (static) |
//! | `diag/oscillation/diagnosis` | one entry per oscillation at its first window | `TextLog` |
//! | `diag/oscillation/loops/<loop>/bicoherence` | bic²(f1, f2) map (Eq. 3.2) | `Image` (static) |
//! | `diag/oscillation/loops/<loop>/pv_op` | band-passed (op, pv) points and the fitted `ellipse` | `Points2D`, `LineStrips2D` (static) |
//! | `diag/oscillation/loops/<loop>/stiction` | the stiction assessment: verdict, S and J, reasoning, the methods table | `TextDocument` (static) |
//! | `diag/oscillation/loops/<loop>/stiction_pv_op` | raw (op, pv) over the stretches the Hammerstein fit used, and its `model` (op, pv) path | `Points2D`, `LineStrips2D` (static) |
//! | `diag/oscillation/digraph/{adjacency,reachability}` | the matrices, oscillating loops tinted | `Image` (static) |
//! | `diag/oscillation/digraph/table` | the same with names | `TextDocument` (static) |
//!
//! `osc<r>` is the oscillation's rank in the diagnosis (1 = strongest). The
//! values are the report's; nothing is derived here but colours and the
//! ellipse's outline points.

use std::fmt::Write as _;

use rerun::blueprint::{BarChartView, ContainerLike, Grid, Spatial2DView, TextDocumentView, TextLogView, TimeSeriesView, Vertical};
use rerun::components::TextLogLevel;
use rerun::{BarChart, ColorModel, EntityPath, Image, LineStrips2D, Points2D, Scalars, SeriesLines, SeriesPoints, TextDocument, TextLog};

use super::layout::ViewExtra;
use super::paths::{self, oscillation as osc};
use super::stream::rerun_err;
use super::{EntityKind, RerunSink};
use crate::diag::nonlinearity::Verdict;
use crate::diag::plantwide::{LoopReport, OscillationReport};
use crate::diag::stiction::StictionAssessment;
use crate::error::Result;
use crate::frame::TagFrame;

/// What the oscillation tab of the layout shows.
#[derive(Debug, Clone, Default)]
pub(super) struct OscillationLayout {
    pub ranks: usize,
    pub loops: Vec<String>,
    /// Loops with a stiction assessment.
    pub stiction: Vec<String>,
    pub digraph: bool,
}

/// Viridis, five stops (value in [0, 1] → RGB).
fn viridis(v: f32) -> [u8; 3] {
    const STOPS: [[f32; 3]; 5] = [[68.0, 1.0, 84.0], [59.0, 82.0, 139.0], [33.0, 145.0, 140.0], [94.0, 201.0, 98.0], [253.0, 231.0, 37.0]];
    let x = v.clamp(0.0, 1.0) * 4.0;
    let i = (x.floor() as usize).min(3);
    let t = x - i as f32;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    [0, 1, 2].map(|c| (a[c] + (b[c] - a[c]) * t).round() as u8)
}

/// A 0/1 matrix as an image, one 8 × 8 block per entry: ones dark, zeros
/// light; rows and columns of `marked` nodes tinted orange.
fn matrix_image(nodes: &[String], matrix: &[Vec<u8>], marked: &[String]) -> Image {
    const CELL: usize = 8;
    let n = nodes.len();
    let side = n * CELL;
    let mut rgb = vec![0u8; side * side * 3];
    let is_marked: Vec<bool> = nodes.iter().map(|x| marked.contains(x)).collect();
    for (i, row) in matrix.iter().enumerate() {
        for (j, &v) in row.iter().enumerate() {
            let tint = is_marked[i] || is_marked[j];
            let c = match (v != 0, tint) {
                (true, true) => [214, 96, 0],
                (true, false) => [40, 40, 60],
                (false, true) => [253, 219, 190],
                (false, false) => [245, 245, 245],
            };
            for y in i * CELL..(i + 1) * CELL {
                for x in j * CELL..(j + 1) * CELL {
                    let edge = y % CELL == CELL - 1 || x % CELL == CELL - 1;
                    let px = if edge { [200, 200, 200] } else { c };
                    rgb[(y * side + x) * 3..(y * side + x) * 3 + 3].copy_from_slice(&px);
                }
            }
        }
    }
    Image::from_elements(&rgb, [side as u32, side as u32], ColorModel::RGB)
}

/// The assessment as markdown: verdict, S and J, reasoning, one row per
/// method (values as the report gives them).
fn stiction_markdown(name: &str, a: &StictionAssessment) -> String {
    let mut md = format!("## {name}: {} (P = {:.2})\n\n", a.verdict.words(), a.probability);
    if let (Some(s), Some(j)) = (&a.s_pct, &a.j_pct) {
        let unit = if a.percent_of_travel { " %" } else { "" };
        let _ =
            writeln!(md, "S = {:.2}{unit} ({:.2}–{:.2}), J = {:.2}{unit} ({:.2}–{:.2})\n", s.value, s.low, s.high, j.value, j.low, j.high);
    }
    for r in &a.reasoning {
        let _ = writeln!(md, "- {r}");
    }
    md.push_str("\n| method | verdict | statistic | weight | why |\n| --- | --- | --- | --- | --- |\n");
    for m in &a.methods {
        let stat = m.statistic.map_or("—".to_string(), |v| format!("{} {v:.3}", m.statistic_name));
        let _ =
            writeln!(md, "| {} | {} | {stat} | {:+.2} | {} |", m.method.label(), m.verdict.words(), m.weight, m.reason.replace('|', "/"));
    }
    md
}

fn matrix_markdown(title: &str, nodes: &[String], matrix: &[Vec<u8>], marked: &[String]) -> String {
    let name = |n: &String| if marked.contains(n) { format!("**{n}**") } else { n.clone() };
    let mut s = format!("### {title}\n\n| from \\ to |");
    for n in nodes {
        let _ = write!(s, " {} |", name(n));
    }
    s.push_str("\n|---|");
    s.push_str(&"---|".repeat(nodes.len()));
    for (n, row) in nodes.iter().zip(matrix) {
        let _ = write!(s, "\n| {} |", name(n));
        for v in row {
            let _ = write!(s, " {v} |");
        }
    }
    s.push('\n');
    s
}

impl RerunSink {
    /// Draw an [`OscillationReport`] (see the module docs for the paths).
    ///
    /// # Errors
    /// [`crate::Error::Rerun`] when the recording refuses the data.
    pub(super) fn log_oscillation(&mut self, frame: &TagFrame, report: &OscillationReport) -> Result<()> {
        let rec = self.rec.clone();
        let ranks = report.diagnosis.len();
        // Series styles: statistic points per tag, limits as lines.
        for r in 1..=ranks {
            rec.log_static(osc::limit(r), &SeriesLines::new().with_names(["χ²₂(α) limit"]).with_colors([[200, 0, 0]]).with_widths([1.5]))
                .map_err(rerun_err)?;
            rec.log_static(osc::oci_limit(r), &SeriesLines::new().with_names(["OCI = 1"]).with_colors([[200, 0, 0]]).with_widths([1.5]))
                .map_err(rerun_err)?;
        }
        let highest = report.diagnosis.iter().map(|d| d.cycles_per_sample).fold(0.0, f64::max);
        let shown = (5.0 * highest).clamp(0.05, 0.5);
        for w in &report.windows {
            // At the window's first sample: scrubbing shows the window that
            // starts at the cursor, and a single window shows from the start.
            self.at_sample(frame, w.first_sample.min(frame.len.saturating_sub(1)));
            if !w.envelope.is_empty() {
                // One bar per Fourier frequency, as wide as the bin (the
                // default width is 1 abscissa unit, i.e. the whole axis), up
                // to 5× the highest oscillation found (at least 0.05 cycles
                // per sample): the whole band hides the peaks in a sliver.
                let n = w.frequencies.iter().take_while(|&&f| f <= shown).count().max(1).min(w.envelope.len());
                let bin = w.frequencies.get(1).zip(w.frequencies.first()).map_or(1.0, |(b, a)| (b - a) as f32);
                // In dB above the window's smallest value: the low-frequency
                // ramp is often 20× the oscillation peak and would flatten it
                // on a linear axis (the peaks' own values are in the JSON).
                let floor = w.envelope.iter().copied().filter(|v| *v > 0.0).fold(f64::INFINITY, f64::min);
                let db: Vec<f64> = w.envelope[..n].iter().map(|&v| if v > 0.0 { 10.0 * (v / floor).log10() } else { 0.0 }).collect();
                let chart = BarChart::new(db.as_slice())
                    .with_abscissa(&w.frequencies[..n])
                    .with_widths(std::iter::repeat_n(bin, n))
                    .with_color([31, 119, 180]);
                rec.log(osc::envelope(), &chart).map_err(rerun_err)?;
                self.count(&osc::envelope(), EntityKind::BarChart, 1);
            }
            // One value per oscillation and window: when two peaks of a
            // window fall into one oscillation, the higher envelope's.
            let mut strongest: std::collections::BTreeMap<usize, &crate::diag::plantwide::PeakReport> = std::collections::BTreeMap::new();
            for p in w.peaks.iter().filter(|p| p.oscillation > 0) {
                let e = strongest.entry(p.oscillation).or_insert(p);
                if p.envelope > e.envelope {
                    *e = p;
                }
            }
            for (&r, p) in &strongest {
                rec.log(osc::limit(r), &Scalars::single(report.threshold)).map_err(rerun_err)?;
                rec.log(osc::oci_limit(r), &Scalars::single(1.0)).map_err(rerun_err)?;
                for t in &p.tags {
                    rec.log(osc::statistic(r, &t.tag), &Scalars::single(t.statistic)).map_err(rerun_err)?;
                    if let Some(oci) = t.oci {
                        rec.log(osc::oci(r, &t.tag), &Scalars::single(oci)).map_err(rerun_err)?;
                    }
                }
                self.count(&osc::statistic_root(r), EntityKind::Scalars, p.tags.len());
            }
        }
        // The statistics are one value per window: points, not lines, so a
        // single window still shows.
        for r in 1..=ranks {
            let tags: std::collections::BTreeSet<&str> = report
                .windows
                .iter()
                .flat_map(|w| w.peaks.iter().filter(move |p| p.oscillation == r))
                .flat_map(|p| p.tags.iter().map(|t| t.tag.as_str()))
                .collect();
            for t in tags {
                rec.log_static(osc::statistic(r, t), &SeriesPoints::new().with_names([t]).with_marker_sizes([4.0])).map_err(rerun_err)?;
                rec.log_static(osc::oci(r, t), &SeriesPoints::new().with_names([t]).with_marker_sizes([4.0])).map_err(rerun_err)?;
            }
        }
        for d in &report.diagnosis {
            let first = report.windows.iter().find(|w| w.peaks.iter().any(|p| p.oscillation == d.rank));
            if let Some(w) = first {
                self.at_sample(frame, w.first_sample);
            }
            let head = match &d.root_cause {
                Some(rc) => format!("Oscillation {} (period {:.0} s): root cause {rc}", d.rank, d.period_s),
                None => format!("Oscillation {} (period {:.0} s): root cause not determined", d.rank, d.period_s),
            };
            let level = if d.root_cause.is_some() { TextLogLevel::WARN } else { TextLogLevel::INFO };
            let text = format!("{head}. {}", d.reasoning.join(" "));
            rec.log(osc::diagnosis(), &TextLog::new(text).with_level(level)).map_err(rerun_err)?;
            self.count(&osc::diagnosis(), EntityKind::TextLog, 1);
            let mut md = format!("## {head}\n\n");
            for s in &d.reasoning {
                let _ = writeln!(md, "- {s}");
            }
            if let Some((w, p)) = report
                .windows
                .iter()
                .find_map(|w| w.peaks.iter().find(|p| p.oscillation == d.rank && (p.envelope - d.envelope).abs() <= 0.0).map(|p| (w, p)))
            {
                let _ = writeln!(
                    md,
                    "\n### Window {} ({} .. {})\n\n| tag | statistic | oscillating | OCI |\n|---|---|---|---|",
                    w.label, w.start, w.end
                );
                for t in &p.tags {
                    let oci = t.oci.map_or_else(|| "–".into(), |o| format!("{o:.2}"));
                    let _ = writeln!(md, "| {} | {:.1} | {} | {oci} |", t.tag, t.statistic, if t.significant { "yes" } else { "no" });
                }
                if let Some(spca) = &w.spca {
                    let ev: Vec<String> = spca.explained_variance.iter().take(5).map(|v| format!("{:.1} %", 100.0 * v)).collect();
                    let groups: Vec<String> =
                        spca.clusters.iter().filter(|g| g.len() > 1).map(|g| format!("{{{}}}", g.join(", "))).collect();
                    let _ = writeln!(
                        md,
                        "\n### Spectral PCA baseline (Thornhill et al. 2002)\n\nExplained: {}. Groups of similar spectra: {}.",
                        ev.join(", "),
                        if groups.is_empty() { "none".into() } else { groups.join(" ") }
                    );
                }
            }
            rec.log_static(osc::summary(d.rank), &TextDocument::from_markdown(md)).map_err(rerun_err)?;
            self.count(&osc::summary(d.rank), EntityKind::TextDocument, 1);
        }
        rec.reset_time();
        for l in &report.loops {
            let r = &l.result;
            if let Some(b) = &r.bicoherence {
                let max = b.max().2.max(1e-12);
                let (w, h) = (b.f1.len(), b.f2.len());
                // x = f1, y = f2 growing upwards; outside the principal domain white.
                let mut rgb = Vec::with_capacity(w * h * 3);
                for j in (0..h).rev() {
                    for i in 0..w {
                        let v = b.get(i, j).map_or([255, 255, 255], |v| viridis((v / max) as f32));
                        rgb.extend_from_slice(&v);
                    }
                }
                let path = osc::bicoherence(&l.name);
                rec.log_static(path.clone(), &Image::from_elements(&rgb, [w as u32, h as u32], ColorModel::RGB)).map_err(rerun_err)?;
                self.count(&path, EntityKind::Image, 1);
            }
            if let Some((op, pv)) = &r.filtered {
                let pts: Vec<(f32, f32)> = op.iter().zip(pv).map(|(&x, &y)| (x as f32, y as f32)).collect();
                let colour = if r.verdict == Verdict::Stiction { [214, 39, 40] } else { [31, 119, 180] };
                rec.log_static(
                    osc::pv_op(&l.name),
                    &Points2D::new(pts.iter().copied()).with_radii([rerun::components::Radius::new_ui_points(1.5)]).with_colors([colour]),
                )
                .map_err(rerun_err)?;
                self.count(&osc::pv_op(&l.name), EntityKind::Points, pts.len());
                if let Some(e) = &r.ellipse {
                    let outline: Vec<(f32, f32)> = e.outline(128).into_iter().map(|(x, y)| (x as f32, y as f32)).collect();
                    let path = osc::ellipse(&l.name);
                    let strip = LineStrips2D::new([outline])
                        .with_colors([[255, 200, 0]])
                        .with_radii([rerun::components::Radius::new_ui_points(1.5)]);
                    rec.log_static(path.clone(), &strip).map_err(rerun_err)?;
                    self.count(&path, EntityKind::Lines, 1);
                }
            }
        }
        for l in &report.loops {
            if let Some(a) = &l.stiction {
                self.log_stiction(frame, l, a)?;
            }
        }
        let marked: Vec<String> = report.diagnosis.first().map(|d| d.oscillating_loops.clone()).unwrap_or_default();
        let mut md = String::new();
        let adjacency = report.adjacency.as_ref().map(|m| (osc::adjacency(), "Adjacency X (§3.5)", &m.nodes, &m.matrix));
        let reachability = report.reachability.as_ref().map(|m| (osc::reachability(), "Reachability R (Eq. 3.4)", &m.nodes, &m.matrix));
        for (path, title, nodes, matrix) in adjacency.into_iter().chain(reachability) {
            rec.log_static(path.clone(), &matrix_image(nodes, matrix, &marked)).map_err(rerun_err)?;
            self.count(&path, EntityKind::Image, 1);
            md.push_str(&matrix_markdown(title, nodes, matrix, &marked));
            md.push('\n');
        }
        if !md.is_empty() {
            if !marked.is_empty() {
                let _ =
                    write!(md, "Oscillating loops (strongest oscillation) in **bold** and tinted in the images: {}.", marked.join(", "));
            }
            rec.log_static(osc::digraph_table(), &TextDocument::from_markdown(md)).map_err(rerun_err)?;
            self.count(&osc::digraph_table(), EntityKind::TextDocument, 1);
        }
        let layout = self.osc_layout.get_or_insert_with(OscillationLayout::default);
        layout.ranks = ranks;
        layout.loops =
            report.loops.iter().filter(|l| l.result.bicoherence.is_some() || l.result.filtered.is_some()).map(|l| l.name.clone()).collect();
        layout.stiction = report.loops.iter().filter(|l| l.stiction.is_some()).map(|l| l.name.clone()).collect();
        layout.digraph = report.reachability.is_some();
        Ok(())
    }

    /// One loop's stiction assessment: its table, and the data with the
    /// fitted model's (op, pv) path over it.
    fn log_stiction(&mut self, frame: &TagFrame, l: &LoopReport, a: &StictionAssessment) -> Result<()> {
        let rec = self.rec.clone();
        let path = osc::stiction(&l.name);
        rec.log_static(path.clone(), &TextDocument::from_markdown(stiction_markdown(&l.name, a))).map_err(rerun_err)?;
        self.count(&path, EntityKind::TextDocument, 1);
        let (Some(series), Some(op_tag)) = (&a.series, &l.op) else { return Ok(()) };
        let (Some(jp), Some(jo)) = (frame.column(&l.pv), frame.column(op_tag)) else { return Ok(()) };
        let (pv, op) = (&frame.columns[jp], &frame.columns[jo]);
        let mut data = Vec::new();
        let mut model = Vec::new();
        for (k, &m) in series.pv_stiction.iter().enumerate() {
            let i = l.first_sample + series.start + k;
            if m.is_finite() && i < pv.len() && pv[i].is_finite() && op[i].is_finite() {
                data.push((op[i] as f32, pv[i] as f32));
                model.push((op[i] as f32, m as f32));
            }
        }
        if data.is_empty() {
            return Ok(());
        }
        let colour = if a.verdict.flags_stiction() { [214, 39, 40] } else { [31, 119, 180] };
        let path = osc::stiction_pv_op(&l.name);
        rec.log_static(
            path.clone(),
            &Points2D::new(data.iter().copied()).with_radii([rerun::components::Radius::new_ui_points(1.5)]).with_colors([colour]),
        )
        .map_err(rerun_err)?;
        self.count(&path, EntityKind::Points, data.len());
        let path = osc::stiction_model(&l.name);
        let strip = LineStrips2D::new([model]).with_colors([[255, 200, 0]]).with_radii([rerun::components::Radius::new_ui_points(1.0)]);
        rec.log_static(path.clone(), &strip).map_err(rerun_err)?;
        self.count(&path, EntityKind::Lines, 1);
        Ok(())
    }

    /// The oscillation tab.
    pub(super) fn oscillation_views(&self, plots: &mut Vec<(EntityPath, ViewExtra)>) -> Option<ContainerLike> {
        let l = self.osc_layout.as_ref()?;
        let mut top: Vec<ContainerLike> =
            vec![BarChartView::new("Spectral envelope (dB above its minimum) vs cycles/sample").with_origin(osc::envelope()).into()];
        top.push(TextLogView::new("Diagnosis").with_origin(osc::diagnosis()).into());
        let mut rows: Vec<ContainerLike> = vec![Grid::new(top).with_grid_columns(2).into()];
        for r in 1..=l.ranks.min(3) {
            let root = osc::root(r);
            let stats = TimeSeriesView::new(format!("Oscillation {r}: χ² statistic per tag"))
                .with_origin(root.clone())
                .with_contents([paths::include_subtree(&osc::statistic_root(r)), paths::include(&osc::limit(r))]);
            let oci = TimeSeriesView::new(format!("Oscillation {r}: OCI"))
                .with_origin(root.clone())
                .with_contents([paths::include_subtree(&osc::oci_root(r)), paths::include(&osc::oci_limit(r))]);
            let summary = TextDocumentView::new(format!("Oscillation {r}")).with_origin(osc::summary(r));
            let (stats, oci) = (ContainerLike::from(stats), ContainerLike::from(oci));
            for v in [&stats, &oci] {
                if let ContainerLike::View(v) = v {
                    plots.push((v.blueprint_path(), ViewExtra::Plot { legend: true }));
                }
            }
            rows.push(Grid::new([stats, oci, summary.into()]).with_grid_columns(3).into());
        }
        let mut loops: Vec<ContainerLike> = Vec::new();
        for name in &l.loops {
            let bic = Spatial2DView::new(format!("{name}: bicoherence")).with_origin(osc::bicoherence(name));
            let pvop = Spatial2DView::new(format!("{name}: pv vs op")).with_origin(osc::pv_op(name));
            loops.push(Vertical::new([bic.into(), pvop.into()]).into());
        }
        for name in &l.stiction {
            let table = TextDocumentView::new(format!("{name}: stiction")).with_origin(osc::stiction(name));
            let fit = Spatial2DView::new(format!("{name}: pv vs op, stiction model")).with_origin(osc::stiction_pv_op(name));
            loops.push(Vertical::new([fit.into(), table.into()]).into());
        }
        if !loops.is_empty() {
            let cols = loops.len().clamp(1, 6) as u32;
            rows.push(Grid::new(loops).with_grid_columns(cols).into());
        }
        if l.digraph {
            let views: Vec<ContainerLike> = vec![
                Spatial2DView::new("Adjacency").with_origin(osc::adjacency()).into(),
                Spatial2DView::new("Reachability").with_origin(osc::reachability()).into(),
                TextDocumentView::new("Digraph").with_origin(osc::digraph_table()).into(),
            ];
            rows.push(Grid::new(views).with_grid_columns(3).into());
        }
        Some(Vertical::new(rows).with_name("Oscillation").into())
    }
}
