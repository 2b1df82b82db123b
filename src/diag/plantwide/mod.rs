//! Plant-wide oscillation analysis of a log: the complete procedure of §3.6.
//!
//! 1. Over each window: the spectral envelope, its peaks and the χ² sets
//!    (ch. 2, [`crate::diag::oscillation`]), the OCI ranking per peak
//!    (Eq. 3.1) and the spectral PCA baseline (Thornhill et al. 2002).
//! 2. Peaks of different windows at the same frequency are one oscillation
//!    (`diagnosis::group`): it has a first and last window, so the timeline says when
//!    it started.
//! 3. Per loop of the plant file: bicoherence, NGI/NLI and the pv–op
//!    ellipse (§3.2.1, [`crate::diag::nonlinearity`]).
//! 4. The control-loop digraph (§3.5, [`crate::diag::topology`]): the loops
//!    that can reach every loop found oscillating.
//! 5. One ranked [`Diagnosis`] per oscillation, with its reasoning in words
//!    (`diagnosis`).
//!
//! Everything here is pure: frame and plant in, [`OscillationReport`] out.
//! The CLI prints it, the Rerun sink draws it.

mod diagnosis;
mod prepare;

pub use diagnosis::{Confidence, Diagnosis, HarmonicRef, LoopRank, OciRank, WindowLead};
pub use prepare::{Excluded, Filled};

use serde::{Deserialize, Serialize};

use crate::diag::nonlinearity::{self, LoopInput, LoopNonlinearity, NonlinearityOptions, Verdict};
use crate::diag::oscillation::{self, OciOptions, OscillationOptions, SpcaOptions, SpectralPca};
use crate::diag::stiction::{self, Likelihood, LoopSeries, StictionAssessment, StictionOptions};
use crate::diag::topology::{Adjacency, Digraph, Reachability};
use crate::error::{Error, Result};
use crate::frame::{TagFrame, rfc3339};
use crate::plant::Plant;
use crate::segment::{Window, WindowMode, Windowing};
use prepare::{Prepared, prepare};

/// Options of [`analyse`]; every block has the thesis's defaults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct PlantwideOptions {
    /// Envelope, peaks and χ² test (ch. 2).
    pub oscillation: OscillationOptions,
    /// The χ² test's kernel when `oscillation.categorise.kernel` is unset.
    /// Default: [`TestKernel::Scaled`].
    pub test_kernel: TestKernel,
    /// OCI rule (Eq. 3.1).
    pub oci: OciOptions,
    /// Spectral PCA baseline.
    pub spca: SpcaOptions,
    /// Tags whose spectral PCA score vectors lie within this angle are one
    /// group (Thornhill et al. 2002 read groups off the score plot).
    /// Default: 15°.
    pub spca_cluster_deg: f64,
    /// Bicoherence and stiction (§3.2.1).
    pub nonlinearity: NonlinearityOptions,
    /// Largest share of a window's samples that may be invalid and bridged
    /// by straight lines (`prepare`); a tag with more is left out of the
    /// window. Default: 0.05.
    pub max_fill: f64,
    /// Peaks are one oscillation when their frequencies differ by at most
    /// this fraction (or two Fourier bins, whichever is wider). Default:
    /// 0.15: a stiction limit cycle's period wanders by about ±10 % with the
    /// load, and splits its envelope peak when it does.
    pub same_frequency: f64,
}

impl Default for PlantwideOptions {
    fn default() -> Self {
        PlantwideOptions {
            oscillation: OscillationOptions::default(),
            test_kernel: TestKernel::Scaled,
            oci: OciOptions::default(),
            spca: SpcaOptions::default(),
            spca_cluster_deg: 15.0,
            nonlinearity: NonlinearityOptions::default(),
            max_fill: 0.05,
            same_frequency: 0.15,
        }
    }
}

impl PlantwideOptions {
    /// Check every block.
    ///
    /// # Errors
    /// [`Error::BadOption`] naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        self.oscillation.validate()?;
        self.nonlinearity.validate()?;
        if !(0.0..=1.0).contains(&self.max_fill) {
            return Err(Error::BadOption { option: "max_fill", detail: format!("{} is not a fraction in [0, 1]", self.max_fill) });
        }
        self.spca.validate()?;
        if !(self.spca_cluster_deg > 0.0 && self.spca_cluster_deg < 90.0) {
            return Err(Error::BadOption {
                option: "spca_cluster_deg",
                detail: format!("{} is not an angle in (0, 90) degrees", self.spca_cluster_deg),
            });
        }
        if !(self.same_frequency > 0.0 && self.same_frequency < 1.0) {
            return Err(Error::BadOption {
                option: "same_frequency",
                detail: format!("{} is not a fraction in (0, 1)", self.same_frequency),
            });
        }
        Ok(())
    }
}

/// Which smoothing kernel the χ² test of a window uses (Eq. 2.13), unless
/// `oscillation.categorise.kernel` names one.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TestKernel {
    /// The detection kernel, as the thesis does (triangular r = 1: 3
    /// ordinates, so a noise-only tag passes χ²₂(0.001) in ≈ 19 % of tests).
    Thesis,
    /// Daniell of half-width m = max(r, round(√n / 15)) for a window of n
    /// samples (m = 10, 21 ordinates, for 6 h at 1 s; m = 2 for 1 024
    /// samples). The test's χ²₂ approximation needs many averaged ordinates;
    /// one false flag removes the true source from the digraph's candidates
    /// (it must reach *every* oscillating loop). Growing m as √n keeps the
    /// bandwidth m/n shrinking. Detection (envelope, peaks) is unchanged.
    Scaled,
}

impl TestKernel {
    /// The χ² test's kernel for a window of `n` samples, or `None` for the
    /// detection kernel.
    pub fn kernel(self, n: usize, detection: &crate::dsp::Kernel) -> Option<crate::dsp::Kernel> {
        match self {
            TestKernel::Thesis => None,
            TestKernel::Scaled => {
                let m = ((n as f64).sqrt() / 15.0).round() as usize;
                (m > detection.half_width()).then(|| crate::dsp::Kernel::daniell(m))
            }
        }
    }
}

/// Everything the oscillation analysis found (`oscillation --json`, schema
/// `schemas/oscillation.schema.json`; field names are stable).
#[derive(Debug, Clone, Serialize)]
pub struct OscillationReport {
    /// Grid period, seconds.
    pub period_s: f64,
    /// χ²₂(α), the limit of the per-tag statistic (Eq. 2.13).
    pub threshold: f64,
    /// Tags analysed (before per-window exclusions).
    pub tags: Vec<String>,
    /// How the windows were chosen (automatically from the log, the whole
    /// log, or given), in numbers and words.
    pub windowing: Windowing,
    /// Per-window findings, in time order.
    pub windows: Vec<WindowReport>,
    /// Per-loop nonlinearity and stiction verdicts.
    pub loops: Vec<LoopReport>,
    /// The control-loop digraph's adjacency matrix (ones on the diagonal,
    /// §3.5), when the plant file has loops.
    pub adjacency: Option<Adjacency>,
    /// Its reachability matrix R (Eq. 3.4).
    pub reachability: Option<Reachability>,
    /// The edges of `adjacency` that the plant file does not list but an MPC
    /// application implies (`[digraph] mpc_edges`).
    pub implied_edges: Vec<ImpliedEdgeReport>,
    /// The loops most likely to be the root cause of the strongest
    /// oscillation, best first ([`Diagnosis::ranking`] of `diagnosis[0]`,
    /// restricted to loops the digraph allows).
    pub root_cause_candidates: Vec<String>,
    /// One ranked result per oscillation, strongest first.
    pub diagnosis: Vec<Diagnosis>,
}

/// An interaction implied by an MPC application.
#[derive(Debug, Clone, Serialize)]
pub struct ImpliedEdgeReport {
    /// Loop whose op acts through the application's CVs.
    pub from: String,
    /// Loop whose set point the application moves.
    pub to: String,
    /// The application.
    pub app: String,
}

fn implied_edges(plant: Option<&Plant>) -> Vec<ImpliedEdgeReport> {
    let Some(p) = plant.filter(|p| p.file.digraph.mpc_edges) else { return Vec::new() };
    let name = |i: usize| p.file.loops[i].name.clone();
    crate::diag::topology::mpc_edges(&p.file)
        .into_iter()
        .filter(|e| !p.file.edges.iter().any(|x| x.from == name(e.from) && x.to == name(e.to)))
        .map(|e| ImpliedEdgeReport { from: name(e.from), to: name(e.to), app: e.app })
        .collect()
}

/// What one window holds.
#[derive(Debug, Clone, Serialize)]
pub struct WindowReport {
    /// The window's label (its ordinal for sliding windows).
    pub label: String,
    /// First sample time (RFC 3339).
    pub start: String,
    /// Time just after the last sample (RFC 3339).
    pub end: String,
    /// `start` in ns since the epoch.
    pub start_ns: i64,
    /// `end` in ns since the epoch.
    pub end_ns: i64,
    /// First grid index.
    pub first_sample: usize,
    /// Grid points.
    pub samples: usize,
    /// The oscillations, by decreasing envelope value.
    pub peaks: Vec<PeakReport>,
    /// Spectral PCA of the window's tags; `None` when it could not be
    /// computed (the reason is in `spca_error`).
    pub spca: Option<WindowSpca>,
    /// Why the spectral PCA is missing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub spca_error: Option<String>,
    /// Tags constant in the window (no spectrum).
    pub constant: Vec<String>,
    /// Tags left out (too many invalid samples).
    pub excluded: Vec<Excluded>,
    /// Tags whose invalid samples were bridged.
    pub filled: Vec<Filled>,
    /// Why nothing could be analysed in this window, if so.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub not_computable: Option<String>,
    /// λ̂(k/N), k = 1 … ⌊N/2⌋, for drawing (not in the JSON: large).
    #[serde(skip)]
    pub envelope: Vec<f64>,
    /// The frequencies of `envelope`, cycles per sample.
    #[serde(skip)]
    pub frequencies: Vec<f64>,
}

/// The spectral PCA baseline of a window, with the tags its scores belong
/// to. The basis spectra (one value per Fourier frequency) stay out of the
/// JSON; they are in `pca` for drawing.
#[derive(Debug, Clone, Serialize)]
pub struct WindowSpca {
    /// The tags of `scores`, in order (the window's non-constant tags).
    pub tags: Vec<String>,
    /// Tags with similar spectra: score vectors within `spca_cluster_deg`
    /// of the group's strongest member, strongest group first.
    pub clusters: Vec<Vec<String>>,
    /// Share of the spectra's sum of squares per component, descending.
    pub explained_variance: Vec<f64>,
    /// Per tag, its coordinates on the kept components.
    pub scores: Vec<Vec<f64>>,
    /// Whether the spectra were mean-centred before the SVD.
    pub centred: bool,
    /// Everything, basis spectra included.
    #[serde(skip)]
    pub pca: SpectralPca,
}

/// One oscillation of one window.
#[derive(Debug, Clone, Serialize)]
pub struct PeakReport {
    /// Fourier index k.
    pub index: usize,
    /// k/N.
    pub cycles_per_sample: f64,
    /// N/k.
    pub period_samples: f64,
    /// N/k × the grid period.
    pub period_s: f64,
    /// λ̂ at the peak.
    pub envelope: f64,
    /// λ̂ over the peak's baseline (the peak rule's ratio).
    pub ratio: f64,
    /// Found by the tags' own tests (peak rule 5: several tags individually
    /// significant) where the envelope is too rough for its contrast rule.
    pub rescued: bool,
    /// Every analysed tag's test and OCI, by decreasing statistic.
    pub tags: Vec<PeakTag>,
    /// Tags found oscillating (statistic > threshold).
    pub oscillating: Vec<String>,
    /// Loops with an oscillating pv, op or sp.
    pub oscillating_loops: Vec<String>,
    /// The [`Diagnosis::rank`] of the oscillation this peak is part of.
    pub oscillation: usize,
}

/// One tag at one peak.
#[derive(Debug, Clone, Serialize)]
pub struct PeakTag {
    /// The tag.
    pub tag: String,
    /// |β̂_{1,j}|.
    pub scaling: f64,
    /// 2|β̂_{1,j}|²/σ_j (Eq. 2.13).
    pub statistic: f64,
    /// statistic > χ²₂(α).
    pub significant: bool,
    /// OCI (Eq. 3.1) for oscillating tags; `None` for the others, and when
    /// fewer than two tags oscillate (no spread to compare with).
    pub oci: Option<f64>,
    /// OCI above the rule's limit: a root-cause candidate tag.
    pub oci_candidate: bool,
}

/// One loop's nonlinearity test.
#[derive(Debug, Clone, Serialize)]
pub struct LoopReport {
    /// Loop name.
    #[serde(rename = "loop")]
    pub name: String,
    /// Tags used.
    pub pv: String,
    /// Controller output, if the plant names it.
    pub op: Option<String>,
    /// Set point, if the plant names it.
    pub sp: Option<String>,
    /// First grid index of the stretch analysed.
    pub first_sample: usize,
    /// Grid points analysed.
    pub samples: usize,
    /// Invalid points bridged in that stretch.
    pub filled: usize,
    /// The findings (`ngi`, `nli`, `apparent_stiction_pct`, `verdict`, ...);
    /// `verdict` is the stiction assessment's when it ran.
    #[serde(flatten)]
    pub result: LoopNonlinearity,
    /// The multi-method stiction assessment over the same span (absent
    /// without an op tag in the log).
    pub stiction: Option<StictionAssessment>,
}

/// What the caller analyses: which frame columns, which windows.
#[derive(Debug, Clone)]
pub struct Selection {
    /// Frame column indices.
    pub columns: Vec<usize>,
    /// Windows over the frame (one covering it all when none were asked).
    pub windows: Vec<Window>,
    /// How they were chosen; `None`: described from the windows as given.
    pub windowing: Option<Windowing>,
}

/// The default tags of an analysis: every tag of the frame except the ones
/// the plant file says are discrete or bookkeeping (loop modes, MPC status,
/// limits and LP targets), which would show spurious spectra.
pub fn default_columns(frame: &TagFrame, plant: Option<&Plant>) -> Vec<usize> {
    let mut skip: Vec<&str> = Vec::new();
    if let Some(p) = plant {
        let f = &p.file;
        skip.extend(f.loops.iter().filter_map(|l| l.mode.as_deref()));
        for app in &f.mpc {
            skip.push(&app.status);
            let limit_tags = app.mv.iter().flat_map(|m| [&m.high, &m.low]).chain(app.cv.iter().flat_map(|c| [&c.high, &c.low]));
            skip.extend(limit_tags.filter_map(|l| l.as_ref().and_then(|l| l.tag())));
            skip.extend(app.mv.iter().filter_map(|m| m.lp_target.as_deref()));
            skip.extend(app.cv.iter().filter_map(|c| c.lp_target.as_deref()));
        }
    }
    (0..frame.tags.len()).filter(|&j| !skip.contains(&frame.tags[j].as_str())).collect()
}

/// Run the whole analysis. `on_window` is called after each window (for
/// progress bars).
///
/// # Errors
/// [`Error::BadOption`] for invalid options; [`Error::EmptySelection`] when
/// there are no windows or no columns. Problems of one window or one loop
/// (too few samples, all constant, singular covariance) do not fail the
/// analysis: they are reported as not computable, with the reason.
pub fn analyse(
    frame: &TagFrame,
    plant: Option<&Plant>,
    sel: &Selection,
    o: &PlantwideOptions,
    on_window: &mut dyn FnMut(usize),
) -> Result<OscillationReport> {
    o.validate()?;
    if sel.columns.is_empty() {
        return Err(Error::EmptySelection { what: "the oscillation analysis".into(), hint: "select at least one tag with --tags".into() });
    }
    if sel.windows.is_empty() {
        return Err(Error::EmptySelection {
            what: format!("the oscillation analysis ({} samples)", frame.len),
            hint: "the log is shorter than one window: use a smaller --window".into(),
        });
    }
    let threshold = o.oscillation.categorise.threshold()?;
    let period_s = frame.period_secs();
    let loop_of = LoopMap::new(plant);
    // Windows in parallel, a batch of a few per thread at a time so progress
    // is still reported in order; each window's report depends on its own
    // samples only, so the result does not depend on the thread count.
    use rayon::prelude::*;
    let batch = 4 * rayon::current_num_threads();
    let mut windows = Vec::with_capacity(sel.windows.len());
    for (b, ws) in sel.windows.chunks(batch).enumerate() {
        windows.par_extend(ws.par_iter().map(|w| analyse_window(frame, &loop_of, &sel.columns, w, o)));
        for i in b * batch..b * batch + ws.len() {
            on_window(i);
        }
    }
    let digraph = plant.filter(|p| !p.file.loops.is_empty()).map(|p| Digraph::from_plant(&p.file)).transpose()?;
    let groups = diagnosis::split(diagnosis::group(&windows, o.same_frequency), &windows, &loop_of, digraph.as_ref(), plant);
    let groups = diagnosis::merge_wandering(groups, &windows, &loop_of, digraph.as_ref(), plant);
    // A peak shared by several sources is labelled with the strongest.
    for (rank, g) in groups.iter().enumerate().rev() {
        for &(i, p) in &g.members {
            windows[i].peaks[p].oscillation = rank + 1;
        }
    }
    let loops = analyse_loops(frame, plant, &sel.windows, &groups, &windows, &loop_of, o);
    let diagnosis = diagnosis::diagnose(&groups, &windows, &loops, digraph.as_ref(), plant);
    let root_cause_candidates = diagnosis.first().map(|d| d.candidates()).unwrap_or_default();
    Ok(OscillationReport {
        period_s,
        threshold,
        tags: sel.columns.iter().map(|&j| frame.tags[j].clone()).collect(),
        windowing: sel.windowing.clone().unwrap_or_else(|| described(frame, &sel.windows)),
        windows,
        loops,
        adjacency: digraph.as_ref().map(Digraph::adjacency),
        reachability: digraph.as_ref().map(Digraph::reachability),
        implied_edges: implied_edges(plant),
        root_cause_candidates,
        diagnosis,
    })
}

/// Windows a caller built itself, described from their lengths.
fn described(frame: &TagFrame, windows: &[Window]) -> Windowing {
    let length = windows.iter().map(|w| w.end - w.start).max().unwrap_or(0);
    let step = windows.windows(2).map(|p| p[1].start - p[0].start).min().unwrap_or(length);
    let whole = windows.len() == 1 && windows[0].start == 0 && windows[0].end == frame.len;
    let reason = if whole { "the whole log as one window".into() } else { format!("{} windows given by the caller", windows.len()) };
    Windowing::new(if whole { WindowMode::Whole } else { WindowMode::Given }, length, step, windows.len(), frame.period_secs(), reason)
}

/// Which loop a tag belongs to (as its pv, op or sp).
pub(crate) struct LoopMap<'a> {
    pairs: Vec<(&'a str, &'a str)>,
}

impl<'a> LoopMap<'a> {
    fn new(plant: Option<&'a Plant>) -> Self {
        let mut pairs = Vec::new();
        for l in plant.map(|p| p.file.loops.as_slice()).unwrap_or_default() {
            for t in [Some(&l.pv), l.op.as_ref(), l.sp.as_ref()].into_iter().flatten() {
                pairs.push((t.as_str(), l.name.as_str()));
            }
        }
        LoopMap { pairs }
    }

    pub(crate) fn of(&self, tag: &str) -> Option<&'a str> {
        self.pairs.iter().find(|(t, _)| *t == tag).map(|(_, l)| *l)
    }

    /// The loops of `tags`, each once, in first-seen order.
    pub(crate) fn loops_of<S: AsRef<str>>(&self, tags: &[S]) -> Vec<String> {
        let mut out: Vec<String> = Vec::new();
        for l in tags.iter().filter_map(|t| self.of(t.as_ref())) {
            if !out.iter().any(|x| x == l) {
                out.push(l.to_string());
            }
        }
        out
    }
}

fn analyse_window(frame: &TagFrame, loop_of: &LoopMap, columns: &[usize], w: &Window, o: &PlantwideOptions) -> WindowReport {
    let mut rep = WindowReport {
        label: w.label.clone(),
        start: rfc3339(frame.time_ns(w.start)),
        end: rfc3339(frame.time_ns(w.end)),
        start_ns: frame.time_ns(w.start),
        end_ns: frame.time_ns(w.end),
        first_sample: w.start,
        samples: w.end - w.start,
        peaks: Vec::new(),
        spca: None,
        spca_error: None,
        constant: Vec::new(),
        excluded: Vec::new(),
        filled: Vec::new(),
        not_computable: None,
        envelope: Vec::new(),
        frequencies: Vec::new(),
    };
    let mut names: Vec<&str> = Vec::new();
    let mut cols: Vec<Vec<f64>> = Vec::new();
    for &j in columns {
        let tag = &frame.tags[j];
        match prepare(&frame.columns[j][w.start..w.end], &frame.valid[j][w.start..w.end], o.max_fill) {
            Prepared::Ready { values, filled } => {
                if filled > 0 {
                    rep.filled.push(Filled { tag: tag.clone(), samples: filled });
                }
                names.push(tag);
                cols.push(values);
            }
            Prepared::Unusable(reason) => rep.excluded.push(Excluded { tag: tag.clone(), reason }),
        }
    }
    if cols.is_empty() {
        rep.not_computable = Some("no tag has enough valid samples in the window".into());
        return rep;
    }
    let mut osc = o.oscillation.clone();
    if osc.categorise.kernel.is_none() {
        osc.categorise.kernel = o.test_kernel.kernel(w.end - w.start, &osc.envelope.kernel);
    }
    let f = match oscillation::run(&cols, frame.period_secs(), &osc) {
        Ok(f) => f,
        Err(e) => {
            rep.not_computable = Some(e.to_string());
            return rep;
        }
    };
    rep.constant = f.constant.iter().map(|&j| names[j].to_string()).collect();
    rep.envelope = f.envelope.lambda().to_vec();
    rep.frequencies = f.envelope.frequencies();
    let analysed: Vec<&[f64]> = f.analysed.iter().map(|&j| cols[j].as_slice()).collect();
    match oscillation::spectral_pca(&analysed, &o.spca) {
        Ok(pca) => {
            let tags: Vec<String> = f.analysed.iter().map(|&j| names[j].to_string()).collect();
            let clusters = pca.clusters(o.spca_cluster_deg).into_iter().map(|g| g.into_iter().map(|i| tags[i].clone()).collect()).collect();
            rep.spca = Some(WindowSpca {
                tags,
                clusters,
                explained_variance: pca.explained_variance.clone(),
                scores: pca.scores.clone(),
                centred: pca.centred,
                pca,
            });
        }
        Err(e) => rep.spca_error = Some(e.to_string()),
    }
    for p in &f.peaks {
        // The statistics come from `run`, so every oscillating tag has one.
        let oci = oscillation::oci(&p.tags, &p.oscillating, &o.oci).map(|r| r.entries).unwrap_or_default();
        let mut tags: Vec<PeakTag> = p
            .tags
            .iter()
            .map(|t| {
                let entry = oci.iter().find(|e| e.tag == t.tag);
                PeakTag {
                    tag: names[t.tag].to_string(),
                    scaling: t.scaling,
                    statistic: t.statistic,
                    significant: t.significant,
                    oci: entry.and_then(|e| e.oci),
                    oci_candidate: entry.is_some_and(|e| e.candidate),
                }
            })
            .collect();
        tags.sort_by(|a, b| b.statistic.total_cmp(&a.statistic));
        let oscillating: Vec<String> = p.oscillating.iter().map(|&j| names[j].to_string()).collect();
        rep.peaks.push(PeakReport {
            index: p.peak.index,
            cycles_per_sample: p.peak.cycles_per_sample,
            period_samples: p.peak.period_samples,
            period_s: p.peak.period_s,
            envelope: p.peak.envelope,
            ratio: p.peak.ratio,
            rescued: p.peak.rescued,
            tags,
            oscillating_loops: loop_of.loops_of(&oscillating),
            oscillating,
            oscillation: 0,
        });
    }
    rep
}

/// Per loop of the plant: the nonlinearity test over the analysed span,
/// band-passed at the strongest oscillation that reaches the loop.
fn analyse_loops(
    frame: &TagFrame,
    plant: Option<&Plant>,
    sel: &[Window],
    groups: &[diagnosis::Group],
    windows: &[WindowReport],
    loop_of: &LoopMap,
    o: &PlantwideOptions,
) -> Vec<LoopReport> {
    let Some(plant) = plant else { return Vec::new() };
    let start = sel.iter().map(|w| w.start).min().unwrap_or(0);
    let end = sel.iter().map(|w| w.end).max().unwrap_or(frame.len);
    use rayon::prelude::*;
    plant
        .file
        .loops
        .par_iter()
        .map(|l| {
            // The strongest oscillation in which this loop takes part.
            let frequency =
                groups.iter().find(|g| g.loops(windows).iter().any(|x| x == &l.name)).map(|g| g.cycles_per_sample(windows, loop_of));
            let mut rep = LoopReport {
                name: l.name.clone(),
                pv: l.pv.clone(),
                op: l.op.clone(),
                sp: l.sp.clone(),
                first_sample: start,
                samples: end - start,
                filled: 0,
                result: LoopNonlinearity::not_computable(String::new()),
                stiction: None,
            };
            let mut get = |tag: &str| -> std::result::Result<Vec<f64>, String> {
                let j = frame.column(tag).ok_or_else(|| format!("tag {tag} is not in the log"))?;
                match prepare(&frame.columns[j][start..end], &frame.valid[j][start..end], o.max_fill) {
                    Prepared::Ready { values, filled } => {
                        rep.filled = rep.filled.max(filled);
                        Ok(values)
                    }
                    Prepared::Unusable(r) => Err(format!("{tag}: {r}")),
                }
            };
            let pv = get(&l.pv);
            let op = l.op.as_deref().map(&mut get);
            let sp = l.sp.as_deref().map(&mut get);
            rep.stiction =
                LoopSeries::from_frame(frame, plant, l, start..end).ok().map(|s| stiction::assess(&s.input(), &StictionOptions::default()));
            rep.result = match (pv, op.transpose(), sp.transpose()) {
                (Ok(pv), op, sp) => {
                    // The range the assessment read op on (the plant file's,
                    // else its unit's or the data's: a fraction, 4–20 mA), so
                    // the ellipse's width is on the same scale as S.
                    let op_range = stiction::OpScale::drawing_range(
                        rep.stiction.as_ref().map(|a| &a.op_scale),
                        l.op.as_deref().and_then(|t| plant.file.tag_range(t)),
                    )
                    .unwrap_or([0.0, 100.0]);
                    let mut why_op = None;
                    let op = op.unwrap_or_else(|e| {
                        why_op = Some(e);
                        None
                    });
                    let sp = sp.unwrap_or(None);
                    let input = LoopInput { pv: &pv, op: op.as_deref(), sp: sp.as_deref(), op_range, frequency };
                    let mut r = nonlinearity::diagnose_loop(&input, &o.nonlinearity);
                    if let Some(e) = why_op {
                        r.reason = format!("{}; op not usable ({e})", r.reason);
                    }
                    r
                }
                (Err(e), _, _) => LoopNonlinearity::not_computable(e),
            };
            if let Some(a) = &rep.stiction {
                verdict_from_assessment(&mut rep.result, a);
            }
            rep
        })
        .collect()
}

/// The loop's verdict with the stiction assessment beside it. The thesis's
/// test (§3.2.1) keeps its verdict where it could judge, with one
/// exception: the multi-method assessment's balanced accuracy on the
/// simulated benchmark is still below the thesis test's on limit cycles
/// (docs/stiction.md), so it decides a record the bicoherence could not
/// judge (too short, no peak), and otherwise only when it reads stiction
/// *likely*: 60 of the benchmark's 62 likely verdicts are sticky valves
/// (precision 0.97), where the bicoherence misses most stick-slip without a
/// clean limit cycle (a sticky valve of the quarter scale scenario, FC171,
/// read linear). Conversely a thesis *stiction* that the assessment reads
/// *unlikely* stays a nonlinearity but not a sticky valve: on the benchmark
/// 1 of 38 oscillating sticky valves with a nonlinear bicoherence reads
/// unlikely, while a loop that a sticky valve elsewhere drives shows the
/// same bicoherence and pattern (plant-oscillation's LC2, downstream of
/// FC1). A disagreement is said in the reason.
///
/// A thesis *stiction* whose ellipse is narrower than
/// [`stiction::thresholds::MIN_BAND_PCT`] of op's range, and that the
/// assessment does not read as stiction, is a nonlinearity too: a band that
/// small is a free valve's resolution, not stiction (the Hammerstein fit's
/// floor on S). Loops downstream of a sticky valve show it: the week scale
/// scenario's LC071, driven by FC071, with an ellipse 0.21 % of op's range
/// wide; the scale scenarios' sticky valves are 2.5 % to 3.8 % wide.
fn verdict_from_assessment(r: &mut LoopNonlinearity, a: &StictionAssessment) {
    let min_band = stiction::thresholds::MIN_BAND_PCT;
    let narrow = r.apparent_stiction_pct.is_some_and(|w| w < min_band) && !a.verdict.flags_stiction();
    let v = match (r.verdict, a.verdict) {
        (Verdict::NotComputable, Likelihood::Likely | Likelihood::Possible) => Verdict::Stiction,
        (Verdict::NotComputable, Likelihood::Unlikely) => Verdict::Linear,
        (Verdict::Linear | Verdict::Nonlinear, Likelihood::Likely) => Verdict::Stiction,
        (Verdict::Stiction, Likelihood::Unlikely) => Verdict::Nonlinear,
        (Verdict::Stiction, _) if narrow => Verdict::Nonlinear,
        (v, _) => v,
    };
    if v == Verdict::Nonlinear && r.verdict == Verdict::Stiction && narrow {
        r.reason = format!(
            "{}; the ellipse is {:.2} % of op's range wide, below the {min_band} % from which a band is stiction rather than a free valve's resolution: a nonlinearity, not a sticky valve",
            r.reason,
            r.apparent_stiction_pct.unwrap_or(0.0)
        );
    }
    let disagree = (v == Verdict::Stiction) != a.verdict.flags_stiction() && a.verdict != Likelihood::CannotTell;
    if v != r.verdict || disagree {
        r.reason = format!("{}; the stiction assessment: {}", r.reason, a.verdict_words());
    }
    r.verdict = v;
}

/// The digraph alone, for `--no-data`: the loops that can reach every loop
/// in `oscillating` (all loops when empty), without reading any log (§3.5:
/// the method needs only the process flowsheet).
///
/// # Errors
/// [`Error::EmptySelection`] when the plant has no loops;
/// [`Error::UnknownTag`] for a name in `oscillating` that is not a loop.
pub fn no_data(plant: &Plant, oscillating: &[String]) -> Result<OscillationReport> {
    if plant.file.loops.is_empty() {
        return Err(Error::EmptySelection {
            what: "the control-loop digraph".into(),
            hint: "describe the loops and edges in the plant file".into(),
        });
    }
    let g = Digraph::from_plant(&plant.file)?;
    let names: Vec<String> = plant.loop_names();
    let idx: Vec<usize> = if oscillating.is_empty() {
        (0..names.len()).collect()
    } else {
        oscillating
            .iter()
            .map(|o| {
                names
                    .iter()
                    .position(|n| n == o)
                    .ok_or_else(|| Error::UnknownTag { tag: o.clone(), near: crate::frame::near_names(o, &names) })
            })
            .collect::<Result<_>>()?
    };
    let candidates = g.root_cause_candidates(&idx).into_iter().map(|i| names[i].clone()).collect();
    Ok(OscillationReport {
        period_s: 0.0,
        threshold: 0.0,
        tags: Vec::new(),
        windowing: Windowing {
            mode: WindowMode::NoData,
            length: 0,
            step: 0,
            length_s: 0.0,
            step_s: 0.0,
            windows: 0,
            reason: "no log: the digraph alone".into(),
        },
        windows: Vec::new(),
        loops: Vec::new(),
        adjacency: Some(g.adjacency()),
        reachability: Some(g.reachability()),
        implied_edges: implied_edges(Some(plant)),
        root_cause_candidates: candidates,
        diagnosis: Vec::new(),
    })
}

impl LoopReport {
    /// The verdict, for ranking.
    pub fn verdict(&self) -> Verdict {
        self.result.verdict
    }

    /// The stiction assessment flags the valve (likely or possible).
    pub fn valve_flagged(&self) -> bool {
        self.stiction.as_ref().is_some_and(|a| a.verdict.flags_stiction())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::stiction_bench::{Case, simulate};

    /// A thesis "stiction" whose ellipse is narrower than the band floor
    /// reads as a nonlinearity unless the assessment flags the valve, and
    /// says why; a wide one keeps the thesis verdict when the assessment
    /// cannot tell.
    #[test]
    fn narrow_ellipse_is_a_nonlinearity_unless_the_assessment_flags_the_valve() {
        let rec = simulate(&Case { samples: 600, ..Case::example_sticky_flow(7) });
        let mut a = stiction::assess(&rec.input(), &StictionOptions::default());
        for (width, likelihood, expect) in [
            (0.21, Likelihood::CannotTell, Verdict::Nonlinear),
            (0.21, Likelihood::Unlikely, Verdict::Nonlinear),
            (0.21, Likelihood::Possible, Verdict::Stiction),
            (0.21, Likelihood::Likely, Verdict::Stiction),
            (2.5, Likelihood::CannotTell, Verdict::Stiction),
        ] {
            a.verdict = likelihood;
            let mut r = LoopNonlinearity::not_computable("thesis test".into());
            r.verdict = Verdict::Stiction;
            r.apparent_stiction_pct = Some(width);
            verdict_from_assessment(&mut r, &a);
            assert_eq!(r.verdict, expect, "ellipse {width} %, assessment {likelihood:?}: {}", r.reason);
            let said = r.reason.contains("0.21 % of op's range wide, below the 0.5 %");
            assert_eq!(said, width < 0.5 && !likelihood.flags_stiction(), "{}", r.reason);
        }
    }
}
