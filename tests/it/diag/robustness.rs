//! Numerical guards: property tests over random finite
//! inputs — lengths 2 … 2000, 1 … 8 columns, magnitudes from 1e-300 to
//! 1e300, constants, steps, spikes — through every diagnostic. Never a
//! panic; every `Ok` holds only finite numbers (checked on the serialised
//! form, where serde_json would silently write NaN/inf as `null`, and on the
//! accessors of the types that are not serialised); every `Err` is one of the
//! documented variants.

use forensics::Error;
use forensics::diag::mismatch::{self, MismatchInput, MismatchOptions};
use forensics::diag::nonlinearity::{LoopInput, NonlinearityOptions, diagnose_loop, fit_ellipse};
use forensics::diag::oscillation::{
    EnvelopeOptions, Form, OciOptions, OscillationOptions, SpcaOptions, TagStatistic, oci, run, spectral_envelope, spectral_pca,
};
use forensics::diag::plantwide::{self, PlantwideOptions, Selection};
use forensics::diag::validation::divergence::{self, DivergenceOptions};
use forensics::diag::validation::fm::{self, FmInputs, FmOptions};
use forensics::diag::validation::robust::{self, LoopSignals, RobustOptions};
use forensics::frame::TagFrame;
use forensics::model::tf::Tf;
use forensics::segment::Window;
use proptest::prelude::*;

// ---------------------------------------------------------------------------
// A serde serializer that only looks for non-finite floats, with their path.

#[derive(Debug)]
struct Stop(String);
impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}
impl std::error::Error for Stop {}
impl serde::ser::Error for Stop {
    fn custom<T: std::fmt::Display>(msg: T) -> Self {
        Stop(msg.to_string())
    }
}

#[derive(Default)]
struct Finite {
    path: Vec<String>,
    bad: Vec<String>,
}

impl Finite {
    fn float(&mut self, v: f64) {
        if !v.is_finite() {
            self.bad.push(format!("{} = {v}", self.path.join(".")));
        }
    }
}

/// Paths of the non-finite numbers in `v`'s serialised form.
fn non_finite<T: serde::Serialize>(v: &T) -> Vec<String> {
    let mut f = Finite::default();
    v.serialize(&mut f).expect("serialises");
    f.bad
}

macro_rules! ok_scalars {
    ($($m:ident: $t:ty),*) => { $(fn $m(self, _: $t) -> Result<(), Stop> { Ok(()) })* };
}

impl serde::Serializer for &mut Finite {
    type Ok = ();
    type Error = Stop;
    type SerializeSeq = Self;
    type SerializeTuple = Self;
    type SerializeTupleStruct = Self;
    type SerializeTupleVariant = Self;
    type SerializeMap = Self;
    type SerializeStruct = Self;
    type SerializeStructVariant = Self;
    ok_scalars!(serialize_bool: bool, serialize_i8: i8, serialize_i16: i16, serialize_i32: i32, serialize_i64: i64,
        serialize_u8: u8, serialize_u16: u16, serialize_u32: u32, serialize_u64: u64, serialize_char: char,
        serialize_str: &str, serialize_bytes: &[u8]);
    fn serialize_f32(self, v: f32) -> Result<(), Stop> {
        self.float(f64::from(v));
        Ok(())
    }
    fn serialize_f64(self, v: f64) -> Result<(), Stop> {
        self.float(v);
        Ok(())
    }
    fn serialize_none(self) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_some<T: ?Sized + serde::Serialize>(self, v: &T) -> Result<(), Stop> {
        v.serialize(self)
    }
    fn serialize_unit(self) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_unit_struct(self, _: &'static str) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_unit_variant(self, _: &'static str, _: u32, _: &'static str) -> Result<(), Stop> {
        Ok(())
    }
    fn serialize_newtype_struct<T: ?Sized + serde::Serialize>(self, _: &'static str, v: &T) -> Result<(), Stop> {
        v.serialize(self)
    }
    fn serialize_newtype_variant<T: ?Sized + serde::Serialize>(self, _: &'static str, _: u32, _: &'static str, v: &T) -> Result<(), Stop> {
        v.serialize(self)
    }
    fn serialize_seq(self, _: Option<usize>) -> Result<Self, Stop> {
        Ok(self)
    }
    fn serialize_tuple(self, _: usize) -> Result<Self, Stop> {
        Ok(self)
    }
    fn serialize_tuple_struct(self, _: &'static str, _: usize) -> Result<Self, Stop> {
        Ok(self)
    }
    fn serialize_tuple_variant(self, _: &'static str, _: u32, _: &'static str, _: usize) -> Result<Self, Stop> {
        Ok(self)
    }
    fn serialize_map(self, _: Option<usize>) -> Result<Self, Stop> {
        Ok(self)
    }
    fn serialize_struct(self, _: &'static str, _: usize) -> Result<Self, Stop> {
        Ok(self)
    }
    fn serialize_struct_variant(self, _: &'static str, _: u32, _: &'static str, _: usize) -> Result<Self, Stop> {
        Ok(self)
    }
}

macro_rules! compound {
    ($($tr:ident :: $m:ident),*) => {$(
        impl serde::ser::$tr for &mut Finite {
            type Ok = ();
            type Error = Stop;
            fn $m<T: ?Sized + serde::Serialize>(&mut self, v: &T) -> Result<(), Stop> {
                v.serialize(&mut **self)
            }
            fn end(self) -> Result<(), Stop> {
                Ok(())
            }
        }
    )*};
}
compound!(
    SerializeSeq::serialize_element,
    SerializeTuple::serialize_element,
    SerializeTupleStruct::serialize_field,
    SerializeTupleVariant::serialize_field
);

impl serde::ser::SerializeMap for &mut Finite {
    type Ok = ();
    type Error = Stop;
    fn serialize_key<T: ?Sized + serde::Serialize>(&mut self, k: &T) -> Result<(), Stop> {
        k.serialize(&mut **self)
    }
    fn serialize_value<T: ?Sized + serde::Serialize>(&mut self, v: &T) -> Result<(), Stop> {
        v.serialize(&mut **self)
    }
    fn end(self) -> Result<(), Stop> {
        Ok(())
    }
}

macro_rules! fields {
    ($($tr:ident),*) => {$(
        impl serde::ser::$tr for &mut Finite {
            type Ok = ();
            type Error = Stop;
            fn serialize_field<T: ?Sized + serde::Serialize>(&mut self, key: &'static str, v: &T) -> Result<(), Stop> {
                self.path.push(key.to_string());
                let r = v.serialize(&mut **self);
                self.path.pop();
                r
            }
            fn end(self) -> Result<(), Stop> {
                Ok(())
            }
        }
    )*};
}
fields!(SerializeStruct, SerializeStructVariant);

#[test]
fn the_checker_sees_what_serde_json_hides() {
    #[derive(serde::Serialize)]
    struct S {
        a: f64,
        b: Vec<Option<f64>>,
    }
    let s = S { a: 1.0, b: vec![Some(2.0), None, Some(f64::NAN)] };
    assert_eq!(serde_json::to_string(&s).unwrap(), r#"{"a":1.0,"b":[2.0,null,null]}"#);
    assert_eq!(non_finite(&s), ["b = NaN"]);
}

// ---------------------------------------------------------------------------
// Inputs.

/// One column's shape: noise, sines, constants, steps, spikes, ramps, at a
/// random magnitude and offset.
#[derive(Debug, Clone)]
enum Shape {
    Noise(u64),
    Sine { period: f64, phase: f64, noise: u64 },
    Constant,
    Step { at: f64 },
    Spike { at: f64 },
    Ramp,
    Square { period: f64 },
}

fn shape() -> impl Strategy<Value = Shape> {
    prop_oneof![
        3 => any::<u64>().prop_map(Shape::Noise),
        3 => (2.5f64..200.0, 0.0f64..6.3, any::<u64>()).prop_map(|(period, phase, noise)| Shape::Sine { period, phase, noise }),
        1 => Just(Shape::Constant),
        1 => (0.0f64..1.0).prop_map(|at| Shape::Step { at }),
        1 => (0.0f64..1.0).prop_map(|at| Shape::Spike { at }),
        1 => Just(Shape::Ramp),
        1 => (2.0f64..100.0).prop_map(|period| Shape::Square { period }),
    ]
}

/// Magnitudes including the extremes of f64.
fn magnitude() -> impl Strategy<Value = f64> {
    prop_oneof![
        4 => Just(1.0),
        1 => Just(1e-300),
        1 => Just(1e300),
        1 => Just(1e-150),
        1 => Just(1e150),
        1 => Just(f64::MIN_POSITIVE),
        2 => (-30i32..30).prop_map(|e| 10f64.powi(e)),
    ]
}

fn offset() -> impl Strategy<Value = f64> {
    prop_oneof![4 => Just(0.0), 1 => Just(1e300), 1 => Just(-1e6), 1 => Just(1e-300), 1 => -1e3f64..1e3]
}

fn lcg(seed: u64) -> impl FnMut() -> f64 {
    let mut s = seed | 1;
    move || {
        s = s.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (s >> 11) as f64 / (1u64 << 53) as f64 - 0.5
    }
}

fn column(n: usize, sh: &Shape, mag: f64, off: f64) -> Vec<f64> {
    let unit: Vec<f64> = match sh {
        Shape::Noise(seed) => {
            let mut r = lcg(*seed);
            (0..n).map(|_| r()).collect()
        }
        Shape::Sine { period, phase, noise } => {
            let mut r = lcg(*noise);
            (0..n).map(|t| (std::f64::consts::TAU * t as f64 / period + phase).sin() + 0.1 * r()).collect()
        }
        Shape::Constant => vec![0.0; n],
        Shape::Step { at } => (0..n).map(|t| if (t as f64) < at * n as f64 { 0.0 } else { 1.0 }).collect(),
        Shape::Spike { at } => {
            let k = ((at * n as f64) as usize).min(n - 1);
            (0..n).map(|t| if t == k { 1.0 } else { 0.0 }).collect()
        }
        Shape::Ramp => (0..n).map(|t| t as f64 / n as f64).collect(),
        Shape::Square { period } => (0..n).map(|t| if (t as f64 / period).fract() < 0.5 { 1.0 } else { -1.0 }).collect(),
    };
    // Keep every value finite: 1e300 · unit + 1e300 stays below f64::MAX.
    unit.into_iter().map(|u| u * mag + off).map(|v: f64| if v.is_finite() { v } else { f64::MAX.copysign(v) }).collect()
}

#[derive(Debug, Clone)]
struct Cols {
    cols: Vec<Vec<f64>>,
}

/// 1 … 8 columns of 2 … `max_len` samples.
fn columns(max_len: usize) -> impl Strategy<Value = Cols> {
    (2usize..=max_len, prop::collection::vec((shape(), magnitude(), offset()), 1..=8))
        .prop_map(|(n, specs)| Cols { cols: specs.iter().map(|(s, m, o)| column(n, s, *m, *o)).collect() })
}

/// The documented error variants of the diagnostics.
fn documented(e: &Error) -> bool {
    matches!(
        e.kind(),
        Error::EmptySelection { .. }
            | Error::BadLayout { .. }
            | Error::NotNumeric { .. }
            | Error::BadOption { .. }
            | Error::Singular { .. }
            | Error::UnstableModel { .. }
    )
}

fn all_finite(v: &[f64]) -> bool {
    v.iter().all(|x| x.is_finite())
}

fn config() -> ProptestConfig {
    // Modest: the whole file runs in well under a minute in a debug build.
    ProptestConfig { cases: 96, max_shrink_iters: 200, failure_persistence: None, ..ProptestConfig::default() }
}

// ---------------------------------------------------------------------------
// Properties.

proptest! {
    #![proptest_config(config())]

    #[test]
    fn oscillation_run_is_finite_or_a_documented_error(c in columns(2000)) {
        match run(&c.cols, 1.0, &OscillationOptions::default()) {
            Ok(f) => {
                prop_assert!(all_finite(f.envelope.lambda()), "λ not finite");
                prop_assert!(f.threshold.is_finite());
                for p in &f.peaks {
                    let bad = non_finite(p);
                    prop_assert!(bad.is_empty(), "non-finite in a peak: {bad:?}");
                }
                prop_assert!(non_finite(&f.multi_frequency).is_empty());
            }
            Err(e) => prop_assert!(documented(&e), "undocumented error: {e:?}"),
        }
    }

    #[test]
    fn spectral_envelope_both_forms(c in columns(1000), full in any::<bool>()) {
        let form = if full { Form::Full } else { Form::Diagonal };
        match spectral_envelope(&c.cols, &EnvelopeOptions::default().with_form(form)) {
            Ok(env) => {
                prop_assert!(all_finite(env.lambda()), "λ not finite ({form:?})");
                if let Some(cond) = env.condition() {
                    prop_assert!(cond.is_finite(), "condition {cond}");
                }
                for k in 1..=env.n_freqs() {
                    prop_assert!(env.beta_at(k).iter().all(|b| b.re.is_finite() && b.im.is_finite()), "β at {k}");
                    if let Some(s) = env.raw_statistic_at(k) {
                        prop_assert!(all_finite(s), "raw statistic at {k}: {s:?}");
                    }
                }
            }
            Err(e) => prop_assert!(documented(&e), "undocumented error: {e:?}"),
        }
    }

    #[test]
    fn oci_over_random_scalings(
        scalings in prop::collection::vec(prop_oneof![Just(0.0), Just(1e-300), Just(1e300), Just(f64::MAX), 0.0f64..10.0], 1..=8),
        mask in any::<u8>(),
    ) {
        let tags: Vec<TagStatistic> = scalings
            .iter()
            .enumerate()
            .map(|(j, &s)| TagStatistic { tag: j, scaling: s, statistic: 2.0 * s * s, significant: true })
            .collect();
        let osc: Vec<usize> = (0..tags.len()).filter(|j| mask & (1 << j) != 0).collect();
        match oci(&tags, &osc, &OciOptions::default()) {
            Ok(r) => {
                let bad = non_finite(&r);
                prop_assert!(bad.is_empty(), "{bad:?}");
            }
            Err(e) => prop_assert!(documented(&e), "undocumented error: {e:?}"),
        }
    }

    #[test]
    fn spectral_pca_is_finite(c in columns(1000)) {
        match spectral_pca(&c.cols, &SpcaOptions::default()) {
            Ok(p) => {
                let bad = non_finite(&p);
                prop_assert!(bad.is_empty(), "{bad:?}");
                let _ = p.clusters(30.0);
            }
            Err(e) => prop_assert!(documented(&e), "undocumented error: {e:?}"),
        }
    }

    #[test]
    fn diagnose_loop_is_finite(c in columns(2000), with_op in any::<bool>(), with_sp in any::<bool>(), freq in prop::option::of(0.001f64..0.5)) {
        let pv = &c.cols[0];
        let op = c.cols.get(1).filter(|_| with_op).map(Vec::as_slice);
        let sp = c.cols.get(2).filter(|_| with_sp).map(Vec::as_slice);
        let input = LoopInput { pv, op, sp, op_range: [0.0, 100.0], frequency: freq };
        let r = diagnose_loop(&input, &NonlinearityOptions::default());
        let bad = non_finite(&r);
        prop_assert!(bad.is_empty(), "{bad:?} (verdict {:?}: {})", r.verdict, r.reason);
    }

    #[test]
    fn fit_ellipse_is_finite(c in columns(2000)) {
        let x = &c.cols[0];
        let y = c.cols.get(1).unwrap_or(x);
        match fit_ellipse(x, y) {
            Ok(e) => {
                let bad = non_finite(&e);
                prop_assert!(bad.is_empty(), "{bad:?}");
                prop_assert!(e.extent_x().is_finite() && e.extent_y().is_finite() && e.width_x().is_finite());
            }
            Err(e) => prop_assert!(documented(&e), "undocumented error: {e:?}"),
        }
    }

    #[test]
    fn plantwide_analyse_is_finite(c in columns(600), invalid in prop::collection::vec(any::<u16>(), 0..20)) {
        let n = c.cols[0].len();
        let tags: Vec<String> = (0..c.cols.len()).map(|j| format!("T{j}.pv")).collect();
        let mut valid = vec![vec![true; n]; c.cols.len()];
        // A few invalid points (gaps), bridged or excluded by the analysis.
        for (i, r) in invalid.iter().enumerate() {
            valid[i % c.cols.len()][*r as usize % n] = false;
        }
        let frame = TagFrame {
            start_ns: 1_700_000_000_000_000_000,
            period_ns: 1_000_000_000,
            len: n,
            tags,
            columns: c.cols.clone(),
            valid,
            stats: vec![Default::default(); c.cols.len()],
        };
        let sel = Selection { columns: (0..c.cols.len()).collect(), windows: vec![Window { start: 0, end: n, label: "0".into() }], windowing: None };
        match plantwide::analyse(&frame, None, &sel, &PlantwideOptions::default(), &mut |_| {}) {
            Ok(r) => {
                let bad = non_finite(&r);
                prop_assert!(bad.is_empty(), "{bad:?}");
                prop_assert!(serde_json::to_string(&r).is_ok());
            }
            Err(e) => prop_assert!(documented(&e), "undocumented error: {e:?}"),
        }
    }
}

/// σ = 0 at a peak (a tag that is a pure sinusoid at the Fourier frequency,
/// no noise): the χ² statistic 2|β|²/σ is capped at `f64::MAX`, finite, and
/// flagged significant — not inf, not NaN.
#[test]
fn zero_variance_statistic_is_finite() {
    let n = 512;
    let cols: Vec<Vec<f64>> =
        (0..3).map(|j| (0..n).map(|t| (std::f64::consts::TAU * 32.0 * t as f64 / n as f64 + j as f64).sin()).collect()).collect();
    if let Ok(f) = run(&cols, 1.0, &OscillationOptions::default()) {
        for p in &f.peaks {
            assert!(non_finite(p).is_empty());
            for t in &p.tags {
                assert!(t.statistic.is_finite() && t.statistic >= 0.0, "{t:?}");
            }
        }
    }
}

// ---------------------------------------------------------------------------
// The model-validation diagnostics (ch. 4–6) on random finite signals: a
// report with no NaN or infinity in it, or a documented error. Short records
// with options scaled to them, so each case stays fast in a debug build.

/// Three equally long signals (r, u, y) from `columns`.
fn three(c: &Cols) -> Option<(Vec<f64>, Vec<f64>, Vec<f64>)> {
    let n = c.cols[0].len();
    let pick = |i: usize| c.cols.get(i).cloned().unwrap_or_else(|| c.cols[0].iter().map(|v| -v).collect());
    (n >= 2).then(|| (pick(0), pick(1), pick(2)))
}

fn loop_models() -> (Tf, Tf) {
    (Tf::new(vec![0.33], vec![1.0, -0.67], 4).unwrap(), Tf::new(vec![0.7, -0.47], vec![0.33, -0.10, 0.0, 0.0, -0.23], 0).unwrap())
}

fn validation_config() -> ProptestConfig {
    ProptestConfig { cases: 24, max_shrink_iters: 50, failure_persistence: None, ..ProptestConfig::default() }
}

proptest! {
    #![proptest_config(validation_config())]

    #[test]
    fn divergence_is_finite_or_a_documented_error(c in columns(1200)) {
        let Some((r, _, y)) = three(&c) else { return Ok(()) };
        let n = y.len();
        let mut o = DivergenceOptions::default();
        o.model_reference = 0..(n / 3).max(1);
        o.sigma_reference = (n / 3).max(1)..(2 * n / 3).max(2);
        o.burn_in = 0;
        o.alarm_min_run = 10;
        let (_, ctl) = loop_models();
        match divergence::run(&r, &y, Some(&ctl), None, &o) {
            Ok(rep) => prop_assert!(non_finite(&rep).is_empty(), "non-finite: {:?}", non_finite(&rep)),
            Err(e) => prop_assert!(documented(&e), "undocumented error: {e:?}"),
        }
    }

    #[test]
    fn robust_propositions_are_finite_or_a_documented_error(c in columns(1500)) {
        let Some((r, u, y)) = three(&c) else { return Ok(()) };
        let mut o = RobustOptions::default();
        o.window_len = 256;
        o.step = 128;
        o.welch = forensics::dsp::WelchOptions::new(64, 32, forensics::dsp::Window::Hann, forensics::dsp::Detrend::Mean);
        let (g, ctl) = loop_models();
        match robust::run(&LoopSignals { r: &r, u: &u, y: &y }, &g, &ctl, &o) {
            Ok(rep) => prop_assert!(non_finite(&rep).is_empty(), "non-finite: {:?}", non_finite(&rep)),
            Err(e) => prop_assert!(documented(&e), "undocumented error: {e:?}"),
        }
    }

    #[test]
    fn fm_is_finite_or_a_documented_error(c in columns(1500)) {
        let Some((_, u, y)) = three(&c) else { return Ok(()) };
        let mut o = FmOptions::default();
        o.max_ar_order = 8;
        o.window_len = Some(512);
        o.step = 256;
        o.grid_points = 129;
        let (g, _) = loop_models();
        let inputs = FmInputs { u: &u, y: &y, g_hat: &g, noise_model: None, benchmark_fm: Some(0.05), disturbance: None, true_inv_g_delta: None };
        match fm::run(&inputs, &o) {
            Ok(rep) => prop_assert!(non_finite(&rep).is_empty(), "non-finite: {:?}", non_finite(&rep)),
            Err(e) => prop_assert!(documented(&e), "undocumented error: {e:?}"),
        }
    }

    #[test]
    fn parity_space_is_finite_or_a_documented_error(c in columns(800)) {
        let n = c.cols[0].len();
        let l = 1 + c.cols.len() % 2;
        let m = 2;
        let col = |i: usize| &c.cols[i % c.cols.len()];
        let u = faer::Mat::<f64>::from_fn(n, l, |k, j| col(j)[k]);
        let y = faer::Mat::<f64>::from_fn(n, m, |k, j| col(j + l)[k]);
        let model = mismatch::Model::new(
            faer::mat![[0.6082, -0.0100], [2.2668, 0.0364]],
            faer::Mat::<f64>::from_fn(2, l, |i, j| [[0.5602, 0.0008], [1.3760, 0.3026]][i][j]),
            faer::mat![[1.0, 0.0], [0.0, 1.0]],
        )
        .unwrap();
        let mut o = MismatchOptions::default();
        o.reference_end = (n / 3).max(1);
        match mismatch::run(&MismatchInput { model: &model, u: u.as_ref(), y: y.as_ref(), noise: None }, &o) {
            Ok(rep) => prop_assert!(non_finite(&rep).is_empty(), "non-finite: {:?}", non_finite(&rep)),
            Err(e) => prop_assert!(documented(&e), "undocumented error: {e:?}"),
        }
    }
}

/// A small MPC application over six columns: status (sign of column 0), one
/// MV with constant limits, two CVs (one with limit tags), one FF.
const AUDIT_PLANT: &str = r#"
[tags.on]
[tags.mv]
[tags.cv1]
range = [-1e300, 1e300]
[tags.cv2]
[tags.ff]
[tags.hi]
[[loops]]
name = "FC1"
pv = "mv"
sp = "mv"
op = "cv2"
alike = ["FC2"]
[[loops]]
name = "FC2"
pv = "cv1"
sp = "ff"
alike = ["FC1"]
[[mpc]]
name = "A"
status = "on"
control_interval_s = 1.0
prediction_horizon = 4
[[mpc.mv]]
name = "MV1"
sp = "mv"
high = 1.0
low = -1.0
cost_action = "maximize"
[[mpc.cv]]
name = "CV1"
pv = "cv1"
lp_target = "cv2"
high = "hi"
low = -0.5
rank = 1
[[mpc.cv]]
name = "CV2"
pv = "cv2"
high = 0.5
low = -0.5
rank = 2
noise_model = "N"
[[mpc.ff]]
name = "FF1"
tag = "ff"
[[mpc.models]]
cv = "CV1"
input = "MV1"
model = "G"
[[mpc.models]]
cv = "CV2"
input = "FF1"
model = "G"
[[mpc.models]]
cv = "CV2"
input = "MV1"
model = "G"
[models.G]
type = "discrete_tf"
num = [0.5]
den = [1.0, -0.5]
delay = 1
[models.N]
type = "discrete_tf"
num = [1.0, -0.5]
den = [1.0, -1.0]
"#;

proptest! {
    #![proptest_config(validation_config())]

    #[test]
    fn the_audit_is_finite_or_a_documented_error(c in columns(1500)) {
        use forensics::diag::mpc::{AuditOptions, analyse};
        let n = c.cols[0].len();
        let col = |i: usize| c.cols[i % c.cols.len()].clone();
        let status: Vec<f64> = col(0).iter().map(|v| f64::from(*v > 0.0)).collect();
        let tags: Vec<String> = ["on", "mv", "cv1", "cv2", "ff", "hi"].iter().map(|s| s.to_string()).collect();
        let columns = vec![status, col(1), col(2), col(3), col(4), col(5)];
        let frame = TagFrame {
            start_ns: 1_700_000_000_000_000_000,
            period_ns: 60_000_000_000,
            len: n,
            tags,
            columns,
            valid: vec![vec![true; n]; 6],
            stats: vec![Default::default(); 6],
        };
        let plant = forensics::plant::Plant::parse(AUDIT_PLANT).unwrap();
        let mut o = AuditOptions::default();
        o.identification = o.identification.clone().with_min_samples(50);
        match analyse(&frame, &plant, &o) {
            Ok(rep) => prop_assert!(non_finite(&rep).is_empty(), "non-finite: {:?}", non_finite(&rep)),
            Err(e) => prop_assert!(documented(&e), "undocumented error: {e:?}"),
        }
    }
}
