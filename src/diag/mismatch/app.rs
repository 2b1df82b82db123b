//! The parity-space test over a log, for one MPC application of the plant
//! file: its inputs are the MV set points then the FF tags, its outputs the
//! CV tags (the plant file's order), its model the application's
//! `state_space` model or, when asked, one identified by N4SID from the
//! reference period (§4.2: "{A₀, B₀, C₀} … usually identified from training
//! data using a subspace identification method").
//!
//! Pure: frame and plant in, report out. Signals are deviations from their
//! means over the reference period; invalid samples are bridged by straight
//! lines up to `max_fill` of the log, beyond which the tag is refused with
//! the share named.

use std::ops::Range;

use faer::Mat;
use serde::Serialize;

use super::{MismatchInput, MismatchOptions, MismatchReport, Model, run};
use crate::error::{Error, Result};
use crate::frame::{TagFrame, bridge_gaps};
use crate::model::ident::n4sid::{N4sidOptions, n4sid};
use crate::plant::{self, MpcApp, Plant};

/// Where the nominal model came from.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "source", rename_all = "snake_case")]
pub enum ModelSource {
    /// The application's `state_space` model in the plant file.
    PlantFile {
        /// Its name under `[models]`.
        name: String,
    },
    /// Identified by N4SID on the reference period.
    N4sid {
        /// Order chosen.
        order: usize,
        /// Singular values the order was read from, descending.
        singular_values: Vec<f64>,
        /// A, B, C row by row, so the model can be pasted into a plant file.
        a: Vec<Vec<f64>>,
        /// B.
        b: Vec<Vec<f64>>,
        /// C.
        c: Vec<Vec<f64>>,
    },
}

/// The parity-space findings of one application.
#[derive(Debug, Clone, Serialize)]
pub struct AppMismatch {
    /// Application name.
    pub app: String,
    /// Input tags (MV set points, then FFs).
    pub inputs: Vec<String>,
    /// Output tags (CVs).
    pub outputs: Vec<String>,
    /// The nominal model used.
    pub model: ModelSource,
    /// Invalid samples bridged, per tag (only tags with any).
    pub filled: Vec<(String, usize)>,
    /// The findings (η_ABC, η_AC, η_C, Table 4.1).
    #[serde(flatten)]
    pub report: MismatchReport,
}

/// Options of the procedure (an `--options` file: `max_fill` and the
/// sections `[mismatch]`, `[n4sid]`).
#[derive(Debug, Clone, PartialEq, serde::Deserialize)]
#[serde(default, deny_unknown_fields)]
#[non_exhaustive]
pub struct AppOptions {
    /// The parity-space options; their reference period is set from
    /// `reference`.
    pub mismatch: MismatchOptions,
    /// Reference period; `None`: the first quarter of the log.
    #[serde(skip)]
    pub reference: Option<Range<usize>>,
    /// Identify the model by N4SID when the plant file has none.
    #[serde(skip)]
    pub identify: bool,
    /// N4SID settings (order: from the singular values unless given).
    pub n4sid: N4sidOptions,
    /// Largest share of invalid samples bridged. Default: 0.05.
    pub max_fill: f64,
}

impl Default for AppOptions {
    fn default() -> Self {
        AppOptions {
            mismatch: MismatchOptions::default(),
            reference: None,
            identify: false,
            n4sid: N4sidOptions::default(),
            max_fill: 0.05,
        }
    }
}

/// The application named `app`, or the only one.
///
/// # Errors
/// [`Error::BadOption`] naming the applications when `app` is unknown or
/// when there are several and none was named; [`Error::EmptySelection`]
/// when the plant file has none.
pub fn find_app<'a>(plant: &'a Plant, app: Option<&str>) -> Result<&'a MpcApp> {
    let names = || plant.file.mpc.iter().map(|a| a.name.as_str()).collect::<Vec<_>>().join(", ");
    match app {
        Some(n) => plant.file.mpc.iter().find(|a| a.name == n).ok_or_else(|| Error::BadOption {
            option: "app",
            detail: format!("no MPC application '{n}' in the plant file; applications: {}", names()),
        }),
        None => match plant.file.mpc.as_slice() {
            [] => Err(Error::EmptySelection {
                what: "MPC applications".into(),
                hint: "the parity-space test needs an [[mpc]] entry with its MVs, FFs and CVs in the plant file".into(),
            }),
            [one] => Ok(one),
            _ => {
                Err(Error::BadOption { option: "app", detail: format!("the plant file has several applications ({}); name one", names()) })
            }
        },
    }
}

/// Run the parity-space test for `app` over `frame`.
///
/// # Errors
/// "No model for X" ([`Error::Plant`]) when the application has no
/// `state_space` model and `identify` is off; a tag missing from the log,
/// a tag with too many invalid samples, a model for another period, and the
/// refusals of [`run`] and [`n4sid`] otherwise.
pub fn analyse(frame: &TagFrame, plant: &Plant, app: &MpcApp, o: &AppOptions) -> Result<AppMismatch> {
    let inputs: Vec<String> = app.mv.iter().map(|m| m.sp.clone()).chain(app.ff.iter().map(|f| f.tag.clone())).collect();
    let outputs: Vec<String> = app.cv.iter().map(|c| c.pv.clone()).collect();
    if outputs.is_empty() || inputs.is_empty() {
        return Err(Error::Plant {
            key: format!("mpc.{}", app.name),
            detail: "the parity-space test needs at least one MV or FF and one CV".into(),
        });
    }
    let reference = o.reference.clone().unwrap_or_else(|| 0..(frame.len / 4).max(1));
    if reference.end > frame.len || reference.len() < 2 {
        return Err(Error::BadOption {
            option: "reference",
            detail: format!("{reference:?} is not inside the {} samples analysed", frame.len),
        });
    }
    let mut filled = Vec::new();
    let mut column = |tag: &str| -> Result<Vec<f64>> {
        let j = frame.require(tag)?;
        let (x, n) = bridge_gaps(&frame.columns[j], &frame.valid[j]).ok_or_else(|| Error::EmptySelection {
            what: format!("valid samples of {tag}"),
            hint: "the tag has no valid sample in the analysed stretch".into(),
        })?;
        let share = n as f64 / frame.len.max(1) as f64;
        if share > o.max_fill {
            return Err(Error::BadOption {
                option: "max_fill",
                detail: format!(
                    "{tag} has {:.1} % invalid samples (more than {:.1} %); analyse a stretch without the gaps (--span FROM..TO)",
                    100.0 * share,
                    100.0 * o.max_fill
                ),
            });
        }
        if n > 0 {
            filled.push((tag.to_string(), n));
        }
        let m = x[reference.clone()].iter().sum::<f64>() / reference.len() as f64;
        Ok(x.into_iter().map(|v| v - m).collect())
    };
    let u: Vec<Vec<f64>> = inputs.iter().map(|t| column(t)).collect::<Result<_>>()?;
    let y: Vec<Vec<f64>> = outputs.iter().map(|t| column(t)).collect::<Result<_>>()?;
    let (model, source) = nominal_model(frame, plant, app, &u, &y, &reference, o)?;
    let um = Mat::<f64>::from_fn(frame.len, u.len(), |k, i| u[i][k]);
    let ym = Mat::<f64>::from_fn(frame.len, y.len(), |k, i| y[i][k]);
    let mut mo = o.mismatch.clone();
    mo.reference_start = reference.start;
    mo.reference_end = reference.end;
    let report = run(&MismatchInput { model: &model, u: um.as_ref(), y: ym.as_ref(), noise: None }, &mo)?;
    Ok(AppMismatch { app: app.name.clone(), inputs, outputs, model: source, filled, report })
}

fn rows(m: &Mat<f64>) -> Vec<Vec<f64>> {
    (0..m.nrows()).map(|i| (0..m.ncols()).map(|j| m[(i, j)]).collect()).collect()
}

fn nominal_model(
    frame: &TagFrame,
    plant: &Plant,
    app: &MpcApp,
    u: &[Vec<f64>],
    y: &[Vec<f64>],
    reference: &Range<usize>,
    o: &AppOptions,
) -> Result<(Model, ModelSource)> {
    if let Some(name) = &app.state_space {
        let Some(plant::Model::StateSpace { a, b, c, period_s, .. }) = plant.file.models.get(name) else {
            return Err(Error::Plant {
                key: format!("mpc.{}.state_space", app.name),
                detail: format!("'{name}' is not a state_space model"),
            });
        };
        if let Some(p) = period_s
            && (p - frame.period_secs()).abs() > 1e-9 * p.max(1.0)
        {
            return Err(Error::Plant {
                key: format!("models.{name}.period_s"),
                detail: format!(
                    "the model is for a period of {p} s but the log's is {} s; resample the log (--period {p}s) or give the model at the log's period",
                    frame.period_secs()
                ),
            });
        }
        let mat = |r: &Vec<Vec<f64>>| Mat::<f64>::from_fn(r.len(), r.first().map_or(0, Vec::len), |i, j| r[i][j]);
        let model = Model::new(mat(a), mat(b), mat(c))?;
        return Ok((model, ModelSource::PlantFile { name: name.clone() }));
    }
    if !o.identify {
        return Err(Error::Plant {
            key: format!("mpc.{}.state_space", app.name),
            detail: format!(
                "no model for {}: add a state_space model of the application to the plant file (mpc.state_space, inputs = MVs then FFs, outputs = CVs) or pass --identify to identify one from the reference period by N4SID",
                app.name
            ),
        });
    }
    let ur: Vec<&[f64]> = u.iter().map(|x| &x[reference.clone()]).collect();
    let yr: Vec<&[f64]> = y.iter().map(|x| &x[reference.clone()]).collect();
    let ss = n4sid(&yr, &ur, &o.n4sid)?;
    let model = Model::new(ss.a.clone(), ss.b.clone(), ss.c.clone())?;
    let source = ModelSource::N4sid {
        order: ss.a.nrows(),
        singular_values: ss.singular_values.clone(),
        a: rows(&ss.a),
        b: rows(&ss.b),
        c: rows(&ss.c),
    };
    Ok((model, source))
}
