//! Python bindings of fovservo: the module `fovservo._fovservo`, re-exported
//! by the pure-Python package `fovservo` (see `fovservo/__init__.py` and the
//! stubs `fovservo/_fovservo.pyi`).
//!
//! Everything goes through the public library API of the workspace crates:
//! `fovservo-sim` for scenarios, closed loops and sweeps, `fovservo-cli` for
//! the exact JSON the command line writes (`eval` lines, `summary.json`),
//! and the core's measurement-first [`fovservo::servo::Servo`] (`servo`).
//! `model` and `laws` wrap the core's rigs, navigation functions, pullback
//! and controllers as classes: numpy arrays in, the core's fixed-size
//! vectors to its own functions, arrays out; the core's errors as
//! `ValueError`.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyKeyboardInterrupt, PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use serde_json::Value;

mod laws;
mod model;
mod panda;
mod servo;

use fovservo_cli::cmd::{
    args as cli_args, compare as cli_compare, simulate as cli_simulate, sweep as cli_sweep,
};
use fovservo_cli::report::{self, RigInfo, Run};
use fovservo_sim::scenario::RigModel;
use fovservo_sim::{presets, AnyScenario, ScenarioOf, Simulation};

fn value_error(message: impl std::fmt::Display) -> PyErr {
    PyValueError::new_err(message.to_string())
}

/// Where a scenario came from: what `--set` overrides are applied to.
#[derive(Clone)]
enum Source {
    /// A preset or a file, by the name the CLI would be given.
    Named(String),
    /// TOML text.
    Text(String),
}

/// A validated scenario (planar or stereo).
///
/// Build one with `Scenario.preset(name)`, `Scenario.from_file(path)` or
/// `Scenario.from_toml(text)`. A scenario that the command line would refuse
/// raises `ValueError` with the same message (naming the key).
#[pyclass(module = "fovservo._fovservo", frozen)]
pub struct Scenario {
    source: Source,
    inner: AnyScenario,
}

impl Scenario {
    /// The scenario with `--set key=value` overrides applied, as the CLI does.
    fn with_overrides(&self, sets: &[String]) -> PyResult<AnyScenario> {
        if sets.is_empty() {
            return Ok(self.inner.clone());
        }
        match &self.source {
            Source::Named(name) => cli_simulate::load_any(name, sets).map_err(value_error),
            Source::Text(text) => {
                // The CLI applies overrides to a named file: write the text to a
                // private temporary file and load that.
                let dir = TempDir::new()?;
                let path = dir.path.join("scenario.toml");
                std::fs::write(&path, text).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
                cli_simulate::load_any(&path.to_string_lossy(), sets).map_err(value_error)
            }
        }
    }
}

fn sets_of(set: Option<&Bound<'_, PyAny>>) -> PyResult<Vec<String>> {
    let Some(set) = set else { return Ok(Vec::new()) };
    if set.is_none() {
        return Ok(Vec::new());
    }
    if let Ok(d) = set.cast::<PyDict>() {
        let mut out = Vec::new();
        for (k, v) in d.iter() {
            let key: String = k.extract()?;
            // numpy scalars and arrays as plain Python values first.
            let v = if v.hasattr("tolist")? {
                v.call_method0("tolist")?
            } else {
                v
            };
            let value: String = if v.is_none() {
                String::new()
            } else if let Ok(s) = v.extract::<String>() {
                s
            } else if let Ok(b) = v.extract::<bool>() {
                b.to_string()
            } else {
                // Numbers and (nested) lists of numbers: JSON is TOML here.
                json_dumps(set.py(), &v)?
            };
            out.push(format!("{key}={value}"));
        }
        return Ok(out);
    }
    if let Ok(s) = set.extract::<String>() {
        return Ok(vec![s]);
    }
    set.extract::<Vec<String>>().map_err(|_| {
        value_error("set: expected a dict {key: value}, a list of \"key=value\" strings, or one such string")
    })
}

#[pymethods]
impl Scenario {
    /// A built-in preset by name (see `fovservo.presets()`).
    ///
    /// Raises `ValueError` for an unknown name.
    #[staticmethod]
    fn preset(name: &str) -> PyResult<Self> {
        if presets::get(name).is_none() {
            return Err(value_error(format!(
                "no preset named {name:?}; the presets are: {}",
                presets::names().join(", ")
            )));
        }
        let inner = AnyScenario::load(name).map_err(value_error)?;
        Ok(Self {
            source: Source::Named(name.to_string()),
            inner,
        })
    }

    /// A scenario file (TOML; every key in docs/scenario.md).
    ///
    /// Raises `ValueError` with the command line's message (file, key, line).
    #[staticmethod]
    fn from_file(path: std::path::PathBuf) -> PyResult<Self> {
        let name = path.to_string_lossy().to_string();
        if presets::get(&name).is_some() && !path.exists() {
            return Err(value_error(format!(
                "cannot read scenario {name:?}: no such file"
            )));
        }
        let inner = AnyScenario::load(&name).map_err(value_error)?;
        Ok(Self {
            source: Source::Named(name),
            inner,
        })
    }

    /// A scenario from TOML text.
    ///
    /// Raises `ValueError` with the command line's message (key, line).
    #[staticmethod]
    fn from_toml(text: &str) -> PyResult<Self> {
        let inner = AnyScenario::from_toml(text).map_err(value_error)?;
        Ok(Self {
            source: Source::Text(text.to_string()),
            inner,
        })
    }

    /// The scenario's `name` key (or "scenario").
    #[getter]
    fn name(&self) -> String {
        match &self.inner {
            AnyScenario::Planar(s) => s.file.name.clone().unwrap_or_else(|| "scenario".into()),
            AnyScenario::Stereo(s) => s.name(),
        }
    }

    /// Whether this is a 3-D rectified stereo scenario.
    #[getter]
    fn is_stereo(&self) -> bool {
        matches!(self.inner, AnyScenario::Stereo(_))
    }

    /// The dimension N of points and images (2 planar, 3 stereo; n for a
    /// chain NF without a rig).
    #[getter]
    fn dim(&self) -> usize {
        use fovservo_sim::Model;
        match &self.inner {
            AnyScenario::Stereo(_) => 3,
            AnyScenario::Planar(s) => match &s.model {
                Model::ImageChain(c) => c.dimension(),
                _ => 2,
            },
        }
    }

    /// The scenario as TOML (every key resolved, as the reports echo it).
    fn to_toml(&self) -> PyResult<String> {
        let r = match &self.inner {
            AnyScenario::Planar(s) => toml::to_string(&s.file),
            AnyScenario::Stereo(s) => toml::to_string(&s.file),
        };
        r.map_err(|e| PyRuntimeError::new_err(e.to_string()))
    }

    /// The scenario with `--set` style overrides applied: `set` is a dict
    /// `{"controller.gain": 2}` or a list of `"key=value"` strings (a TOML
    /// value; an empty value or `None` removes the key).
    #[pyo3(signature = (set))]
    fn with_set(&self, set: &Bound<'_, PyAny>) -> PyResult<Self> {
        let sets = sets_of(Some(set))?;
        let inner = self.with_overrides(&sets)?;
        let text = match &inner {
            AnyScenario::Planar(s) => toml::to_string(&s.file),
            AnyScenario::Stereo(s) => toml::to_string(&s.file),
        }
        .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        Ok(Self {
            source: Source::Text(text),
            inner,
        })
    }

    /// Evaluates the camera map and the NF, as `fovservo eval`.
    ///
    /// Give either `x` (a world point [m]: 2 numbers, 3 for stereo) or `y`
    /// (an image point, normalised). A 1-D input returns a dict with the
    /// keys of `fovservo eval`: `x`, `y`, `visible`, `dc` (row i = camera i),
    /// `det_dc`, `triangulated`, `depths`, `phi` (φ̃(y)), `grad_phi_image`
    /// (∇_y φ̃), `grad_phi_task` (∇_x φ = Dcᵀ ∇_y φ̃), `boundary_distance`,
    /// `hess_phi_image`, `hess_phi_task` (None unless `hessian=True`) and
    /// `error`: numpy arrays for vectors and matrices, `None` where a field
    /// does not apply (`error` says why).
    ///
    /// An (n, N) input returns the same keys with arrays of n rows: vectors
    /// (n, N), matrices (n, N, N), numbers (n,), NaN where a row's field does
    /// not apply (`None` if it applies to no row); `visible` a bool array
    /// (False where unknown); `error` a list of n strings or None.
    #[pyo3(signature = (x=None, y=None, hessian=false))]
    fn eval<'py>(
        &self,
        py: Python<'py>,
        x: Option<&Bound<'py, PyAny>>,
        y: Option<&Bound<'py, PyAny>>,
        hessian: bool,
    ) -> PyResult<Bound<'py, PyDict>> {
        let (key, input) = match (x.filter(|v| !v.is_none()), y.filter(|v| !v.is_none())) {
            (Some(x), None) => ("x", x),
            (None, Some(y)) => ("y", y),
            (Some(_), Some(_)) => return Err(value_error("give either x or y, not both")),
            (None, None) => return Err(value_error("give x (a world point) or y (an image point)")),
        };
        let arr = as_f64_array(py, input)?;
        let shape = arr.shape().to_vec();
        let data: Vec<f64> = arr.to_vec()?;
        match shape.len() {
            1 => {
                let v = self.eval_one(key, &data, hessian)?;
                eval_dict(py, &v)
            }
            2 => {
                let (n, m) = (shape[0], shape[1]);
                let mut rows = Vec::with_capacity(n);
                for r in 0..n {
                    rows.push(self.eval_one(key, &data[r * m..(r + 1) * m], hessian)?);
                }
                eval_batch_dict(py, &rows)
            }
            d => Err(value_error(format!(
                "{key} must be a 1-D array (one point) or a 2-D (n, N) array (n points), got {d} dimensions"
            ))),
        }
    }

    fn __repr__(&self) -> String {
        format!(
            "Scenario(name={:?}, {})",
            self.name(),
            if self.is_stereo() { "stereo" } else { "planar" }
        )
    }
}

impl Scenario {
    /// One `fovservo eval` line, as the CLI computes it.
    fn eval_one(&self, key: &str, values: &[f64], hessian: bool) -> PyResult<Value> {
        if let Some(bad) = values.iter().find(|v| !v.is_finite()) {
            return Err(value_error(format!(
                "{key} must contain only finite numbers, got {bad}"
            )));
        }
        let line = serde_json::json!({ key: values }).to_string();
        let (out, valid) = match &self.inner {
            AnyScenario::Planar(s) => fovservo_cli::cmd::eval::evaluate_line(&s.model, &line, hessian),
            AnyScenario::Stereo(s) => fovservo_cli::cmd::eval::evaluate_stereo_line(&s.model, &line, hessian),
        };
        let mut v: Value = serde_json::from_str(&out).map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
        if !valid {
            let message = v["error"].as_str().unwrap_or("invalid input").to_string();
            return Err(value_error(message));
        }
        for k in ["hess_phi_image", "hess_phi_task"] {
            if v.get(k).is_none() {
                v[k] = Value::Null;
            }
        }
        Ok(v)
    }
}

/// `numpy.asarray(obj, dtype=float64)`.
fn as_f64_array<'py>(py: Python<'py>, obj: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyArrayDyn<f64>>> {
    let np = py.import("numpy")?;
    let kwargs = PyDict::new(py);
    kwargs.set_item("dtype", "float64")?;
    let a = np.call_method("ascontiguousarray", (obj,), Some(&kwargs))?;
    Ok(a.cast_into::<PyArrayDyn<f64>>()?)
}

const EVAL_KEYS: [&str; 14] = [
    "x",
    "y",
    "visible",
    "dc",
    "det_dc",
    "triangulated",
    "depths",
    "phi",
    "grad_phi_image",
    "grad_phi_task",
    "boundary_distance",
    "hess_phi_image",
    "hess_phi_task",
    "error",
];

/// A JSON value as Python: arrays of numbers as numpy arrays.
fn to_py<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyAny>> {
    Ok(match v {
        Value::Null => py.None().into_bound(py),
        Value::Bool(b) => b.into_pyobject(py)?.to_owned().into_any(),
        Value::Number(n) => n.as_f64().unwrap_or(f64::NAN).into_pyobject(py)?.into_any(),
        Value::String(s) => s.into_pyobject(py)?.into_any(),
        Value::Array(a) => {
            let (shape, flat) = flatten(v).ok_or_else(|| PyRuntimeError::new_err("ragged array"))?;
            let _ = a;
            PyArray1::from_vec(py, flat).reshape(shape)?.into_any()
        }
        Value::Object(_) => json_loads(py, &v.to_string())?,
    })
}

/// A nested JSON array of numbers: its shape and row-major values.
fn flatten(v: &Value) -> Option<(Vec<usize>, Vec<f64>)> {
    match v {
        Value::Number(n) => Some((vec![], vec![n.as_f64()?])),
        Value::Array(a) => {
            let mut flat = Vec::new();
            let mut inner: Option<Vec<usize>> = None;
            for e in a {
                let (s, f) = flatten(e)?;
                if inner.as_ref().is_some_and(|i| *i != s) {
                    return None;
                }
                inner = Some(s);
                flat.extend(f);
            }
            let mut shape = vec![a.len()];
            shape.extend(inner.unwrap_or_default());
            Some((shape, flat))
        }
        _ => None,
    }
}

fn json_dumps(py: Python<'_>, v: &Bound<'_, PyAny>) -> PyResult<String> {
    py.import("json")?.call_method1("dumps", (v,))?.extract()
}

fn json_loads<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

fn eval_dict<'py>(py: Python<'py>, v: &Value) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for k in EVAL_KEYS {
        d.set_item(k, to_py(py, &v[k])?)?;
    }
    Ok(d)
}

fn eval_batch_dict<'py>(py: Python<'py>, rows: &[Value]) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    for k in EVAL_KEYS {
        match k {
            "visible" => {
                let v: Vec<bool> = rows.iter().map(|r| r[k].as_bool().unwrap_or(false)).collect();
                d.set_item(k, PyArray1::from_vec(py, v))?;
            }
            "error" => {
                let v: Vec<Option<String>> = rows.iter().map(|r| r[k].as_str().map(String::from)).collect();
                d.set_item(k, PyList::new(py, v)?)?;
            }
            _ => {
                let shape = rows.iter().find_map(|r| flatten(&r[k]).map(|(s, _)| s));
                let Some(shape) = shape else {
                    d.set_item(k, py.None())?;
                    continue;
                };
                let size: usize = shape.iter().product();
                let mut flat = Vec::with_capacity(rows.len() * size);
                for r in rows {
                    match flatten(&r[k]) {
                        Some((s, f)) if s == shape => flat.extend(f),
                        _ => flat.extend(std::iter::repeat_n(f64::NAN, size)),
                    }
                }
                let mut full = vec![rows.len()];
                full.extend(shape);
                d.set_item(k, PyArray1::from_vec(py, flat).reshape(full)?)?;
            }
        }
    }
    Ok(d)
}

/// CSV text (as `trace.csv` or `starts.csv`) as a dict of columns: numeric
/// columns as float arrays (empty cells NaN), other columns as lists of str.
fn csv_columns<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyDict>> {
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or_default().split(',').collect();
    let mut cols: Vec<Vec<&str>> = vec![Vec::new(); header.len()];
    for line in lines.filter(|l| !l.is_empty()) {
        for (i, cell) in line.split(',').enumerate().take(header.len()) {
            cols[i].push(cell);
        }
    }
    let d = PyDict::new(py);
    for (name, cells) in header.iter().zip(&cols) {
        let numbers: Option<Vec<f64>> = cells
            .iter()
            .map(|c| {
                if c.is_empty() {
                    Some(f64::NAN)
                } else {
                    match *c {
                        "true" => Some(1.0),
                        "false" => Some(0.0),
                        _ => c.parse::<f64>().ok(),
                    }
                }
            })
            .collect();
        match numbers {
            Some(n) => d.set_item(*name, PyArray1::from_vec(py, n))?,
            None => d.set_item(*name, PyList::new(py, cells.iter().map(|c| c.to_string()))?)?,
        }
    }
    Ok(d)
}

/// A private temporary folder, removed on drop.
struct TempDir {
    path: std::path::PathBuf,
}

impl TempDir {
    fn new() -> PyResult<Self> {
        use std::sync::atomic::AtomicU64;
        static COUNTER: AtomicU64 = AtomicU64::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.subsec_nanos())
            .unwrap_or(0);
        let path = std::env::temp_dir().join(format!("fovservo-py-{}-{n}-{nanos}", std::process::id()));
        std::fs::create_dir(&path)
            .map_err(|e| PyRuntimeError::new_err(format!("{}: {e}", path.display())))?;
        Ok(Self { path })
    }
}

impl Drop for TempDir {
    fn drop(&mut self) {
        let _ = std::fs::remove_dir_all(&self.path);
    }
}

/// Runs `work` on another thread with the GIL released, checking for
/// signals (Ctrl-C) every 50 ms; on one, sets the stop flag `work` watches,
/// waits for it to stop, and raises the signal's exception
/// (`KeyboardInterrupt`).
fn interruptible<T: Send>(py: Python<'_>, work: impl FnOnce(&AtomicBool) -> T + Send) -> PyResult<T> {
    // The simulator's process-wide stop request (checked inside every run)
    // is ours while the work runs: cleared before, raised with `stop` on a
    // Ctrl-C so that a long run stops within a step, cleared after.
    let global = fovservo_sim::interrupt::flag();
    global.store(false, Ordering::SeqCst);
    let stop = AtomicBool::new(false);
    let mut signal: Option<PyErr> = None;
    let out = std::thread::scope(|s| {
        let handle = s.spawn(|| work(&stop));
        loop {
            let done = py.detach(|| {
                for _ in 0..10 {
                    if handle.is_finished() {
                        return true;
                    }
                    std::thread::sleep(Duration::from_millis(5));
                }
                handle.is_finished()
            });
            if done {
                break;
            }
            if signal.is_none() {
                if let Err(e) = py.check_signals() {
                    stop.store(true, Ordering::Relaxed);
                    global.store(true, Ordering::SeqCst);
                    signal = Some(e);
                }
            }
        }
        handle.join()
    });
    global.store(false, Ordering::SeqCst);
    if let Some(e) = signal {
        return Err(e);
    }
    out.map_err(|_| PyRuntimeError::new_err("the simulation thread panicked"))
}

/// Every start of `sc` as `fovservo simulate` runs it, on either rig, with
/// a stop point between starts: `summary.json` and `trace.csv` as text,
/// from the CLI's one writer.
fn simulate_files<M, P, const N: usize>(py: Python<'_>, sc: &ScenarioOf<M>) -> PyResult<(String, String)>
where
    M: RigModel<Simulation = Simulation<M, P, N>> + RigInfo<N>,
    Simulation<M, P, N>: cli_simulate::Simulated<N, Model = M> + Sync,
{
    use cli_simulate::Simulated as _;
    let sim = sc.simulation().map_err(value_error)?;
    let runs = interruptible(py, |stop| {
        let mut runs = Vec::new();
        for (i, start) in sim.starts().iter().enumerate() {
            if stop.load(Ordering::Relaxed) {
                break;
            }
            let mut trace = Vec::new();
            let result = sim
                .traced(*start, &mut trace)
                .map_err(|e| format!("start {}: {e}", i + 1))?;
            runs.push(Run {
                controller: sim.law().name().to_string(),
                start: i,
                result,
                trace,
                dense: Vec::new(),
            });
        }
        Ok::<_, String>(runs)
    })?
    .map_err(PyRuntimeError::new_err)?;
    Ok((
        report::summary_json(sc, &sim, &runs).to_string(),
        report::trace_csv(&runs),
    ))
}

/// Simulates every start of a scenario, as `fovservo simulate`.
///
/// Returns the summary as `summary.json` (a dict), plus the key `trace`: a
/// dict of numpy arrays, the columns of `trace.csv` (`controller` a list of
/// str; empty cells NaN). `set` overrides keys as `--set` does (a dict
/// `{"sim.t_end": 5}` or a list of `"key=value"`). The GIL is released
/// while it runs; Ctrl-C raises `KeyboardInterrupt` between starts (a
/// single run has no stop point, so it is raised when it ends).
#[pyfunction]
#[pyo3(signature = (scenario, set=None))]
fn simulate<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    set: Option<&Bound<'py, PyAny>>,
) -> PyResult<Bound<'py, PyDict>> {
    let sets = sets_of(set)?;
    let any = scenario.with_overrides(&sets)?;
    let (summary, trace) = match &any {
        AnyScenario::Planar(sc) => simulate_files(py, sc)?,
        AnyScenario::Stereo(sc) => simulate_files(py, sc)?,
    };
    let d = json_loads(py, &summary)?.cast_into::<PyDict>()?;
    d.set_item("trace", csv_columns(py, &trace)?)?;
    Ok(d)
}

fn parse_shard(shard: Option<&Bound<'_, PyAny>>) -> PyResult<(usize, usize)> {
    let Some(s) = shard.filter(|s| !s.is_none()) else {
        return Ok((1, 1));
    };
    let (i, n): (usize, usize) = if let Ok(t) = s.extract::<(usize, usize)>() {
        t
    } else {
        let text: String = s.extract()?;
        let bad = || {
            value_error(format!(
                "shard {text:?}: expected I/N with 1 ≤ I ≤ N, e.g. \"3/8\""
            ))
        };
        let (i, n) = text.split_once('/').ok_or_else(bad)?;
        (
            i.trim().parse().map_err(|_| bad())?,
            n.trim().parse().map_err(|_| bad())?,
        )
    };
    if n == 0 || i == 0 || i > n {
        return Err(value_error(format!("shard {i}/{n}: expected I/N with 1 ≤ I ≤ N")));
    }
    Ok((i, n))
}

/// Runs starts `range` on `lp` with the GIL released (Ctrl-C stops it):
/// whether it was stopped (or why it failed), the summary and the rows as
/// `starts.csv` text, for either rig.
#[allow(clippy::type_complexity)]
fn run_rows<L, S, const N: usize>(
    py: Python<'_>,
    lp: &L,
    starts: &fovservo_sim::sweep::Starts<'_, S, N>,
    range: std::ops::Range<usize>,
) -> PyResult<(
    Result<bool, String>,
    fovservo_sim::sweep::Summary<fovservo_sim::sweep::Row<N>>,
    String,
)>
where
    L: fovservo_sim::sweep::SweepLoop<N>,
    S: fovservo_sim::sweep::SweepSpace<N> + Sync,
{
    run_rows_tallied(py, lp, starts, range, |_| None).map(|(r, summary, csv, _)| (r, summary, csv))
}

/// What [`run_rows_tallied`] returns: the run's result, its summary, its
/// rows as CSV text and `compare`'s tally.
type Tallied<const N: usize> = (
    Result<bool, String>,
    fovservo_sim::sweep::Summary<fovservo_sim::sweep::Row<N>>,
    String,
    cli_compare::Tally,
);

/// [`run_rows`], and `compare`'s tally of the rows (`start_margin` for the
/// FOV margin lost).
fn run_rows_tallied<L, S, const N: usize>(
    py: Python<'_>,
    lp: &L,
    starts: &fovservo_sim::sweep::Starts<'_, S, N>,
    range: std::ops::Range<usize>,
    start_margin: impl Fn(&fovservo_sim::sweep::Row<N>) -> Option<f64> + Sync,
) -> PyResult<Tallied<N>>
where
    L: fovservo_sim::sweep::SweepLoop<N>,
    S: fovservo_sim::sweep::SweepSpace<N> + Sync,
{
    use fovservo_sim::sweep::{Row, Summary};
    interruptible(py, |stop| {
        let mut summary = Summary::default();
        let mut tally = cli_compare::Tally::default();
        let mut csv = format!("{}\n", Row::<N>::header());
        let r = fovservo_sim::sweep::run(lp, starts, range, stop, |rows, _| {
            for row in rows {
                summary.add(row);
                tally.add(row, start_margin(row));
                csv.push_str(&row.to_csv());
                csv.push('\n');
            }
        });
        (r.map_err(|e| e.to_string()), summary, csv, tally)
    })
}

/// A sweep as `fovservo sweep` describes it in `summary.json`.
struct SweepRun<'a> {
    name: String,
    file: &'a fovservo_sim::scenario::ScenarioFile,
    law: &'static str,
    starts: &'a str,
    spec: fovservo_sim::sweep::StartSpec,
}

impl<'a> SweepRun<'a> {
    /// The sweep of the scenario `name` (its file `file`, its law's name
    /// and order) over the starts `start_args` gives.
    fn new(
        name: String,
        file: &'a fovservo_sim::scenario::ScenarioFile,
        law: &'static str,
        starts: &'a str,
        start_args: &cli_sweep::StartArgs,
        order: u8,
    ) -> PyResult<Self> {
        let spec = start_args.spec(order).map_err(value_error)?;
        Ok(Self {
            name,
            file,
            law,
            starts,
            spec,
        })
    }

    /// Runs shard `(index, of)` of the sweep on `lp`: `summary.json` with
    /// the run's timing, and the rows as `starts.csv` text.
    fn report<L, S, const N: usize>(
        &self,
        py: Python<'_>,
        lp: &L,
        starts: &fovservo_sim::sweep::Starts<'_, S, N>,
        (si, sn): (usize, usize),
    ) -> PyResult<(Value, String)>
    where
        L: fovservo_sim::sweep::SweepLoop<N>,
        S: fovservo_sim::sweep::SweepSpace<N> + Sync,
    {
        use fovservo_sim::sweep::{Layout, Space};
        use serde_json::json;
        let count = starts.count();
        let range = cli_sweep::shard_range(count, si, sn);
        let spec = self.spec;
        let meta = json!({
            "scenario": self.name,
            "scenario_toml": toml::to_string(self.file).unwrap_or_default(),
            "controller": self.law,
            "starts": self.starts,
            "layout": match spec.layout { Layout::Grid(n) => json!({"grid": n}), Layout::Random(n) => json!({"random": n}) },
            "space": match spec.space { Space::Task => "task", Space::Image => "image" },
            "seed": spec.seed,
            "max_speed": spec.max_speed,
            "candidates": count,
            "shard": { "index": si, "of": sn, "range": [range.start, range.end] },
        });
        let started = std::time::Instant::now();
        let (result, summary, csv) = run_rows(py, lp, starts, range)?;
        let interrupted = result.map_err(PyRuntimeError::new_err)?;
        let elapsed = started.elapsed().as_secs_f64();
        let mut out = cli_sweep::summary_json(&summary, &meta);
        out["interrupted"] = json!(interrupted);
        out["elapsed_s"] = json!(elapsed);
        out["starts_per_second"] = json!(summary.total as f64 / elapsed.max(1e-9));
        Ok((out, csv))
    }
}

/// A basin-of-attraction sweep, as `fovservo sweep --json` (no files).
///
/// `starts` is `"random:N"` or `"grid:N"`; `seed` seeds the random starts
/// and velocities; `space` is `"task"` or `"image"`; `max_speed` gives each
/// start a random velocity (second-order plants); `shard` is `"I/N"` or
/// `(I, N)`; `set` overrides keys as `--set` does. Returns the summary as
/// `summary.json` (`total`, `outcomes`, `fractions`, quantiles, `worst`, …)
/// plus `rows`: a dict of numpy arrays, the columns of `starts.csv`
/// (`outcome` and `exit_limit` as lists of str). The GIL is released while
/// it runs in parallel; Ctrl-C stops it between chunks and raises
/// `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (scenario, starts="random:2000", seed=7, shard=None, set=None, space="task", max_speed=0.0))]
#[allow(clippy::too_many_arguments)]
fn sweep<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    starts: &str,
    seed: u64,
    shard: Option<&Bound<'py, PyAny>>,
    set: Option<&Bound<'py, PyAny>>,
    space: &str,
    max_speed: f64,
) -> PyResult<Bound<'py, PyDict>> {
    use fovservo_sim::sweep::Starts;
    let start_args = start_args(starts, seed, space, max_speed)?;
    let (si, sn) = parse_shard(shard)?;
    let sets = sets_of(set)?;
    let any = scenario.with_overrides(&sets)?;
    let sweep_run = |name, file, law, order| SweepRun::new(name, file, law, starts, &start_args, order);
    let (mut out, csv) = match &any {
        AnyScenario::Planar(sc) => {
            let sim = sc.simulation().map_err(value_error)?;
            let run = sweep_run(sc.name(), &sc.file, sim.law.name(), sim.law.order())?;
            let starts_gen = Starts::new(&sim.model, run.spec);
            run.report(py, &sim.closed_loop(), &starts_gen, (si, sn))?
        }
        AnyScenario::Stereo(sc) => {
            let sim = sc.simulation().map_err(value_error)?;
            let run = sweep_run(sc.name(), &sc.file, sim.law.name(), sim.law.order())?;
            let starts_gen = Starts::new(&sc.model, run.spec);
            run.report(py, &sim.closed_loop(), &starts_gen, (si, sn))?
        }
    };
    if out.get("interrupted").and_then(Value::as_bool) == Some(true) {
        return Err(PyKeyboardInterrupt::new_err("sweep interrupted"));
    }
    let _ = &mut out;
    let d = json_loads(py, &out.to_string())?.cast_into::<PyDict>()?;
    d.set_item("rows", csv_columns(py, &csv)?)?;
    Ok(d)
}

/// The starts of a sweep or a comparison as the CLI's `--starts`,
/// `--seed`, `--space` and `--max-speed` give them, with the start space
/// (`"task"` or `"image"`) and the layout checked.
fn start_args(starts: &str, seed: u64, space: &str, max_speed: f64) -> PyResult<cli_sweep::StartArgs> {
    crate::model::choose("space", space, &[("task", ()), ("image", ())])?;
    fovservo_sim::sweep::parse_layout(starts).map_err(value_error)?;
    Ok(cli_sweep::StartArgs {
        layout: cli_args::LayoutArgs {
            starts: starts.to_string(),
            seed,
        },
        space: space.to_string(),
        max_speed,
    })
}

/// NF against classical IBVS on the same starts, as `fovservo compare`
/// (no files).
///
/// The classical law of the same order is tuned to the NF law's slowest
/// local rate at the goal (first order: `g λ_min` of the metric's Hessian;
/// second order: the stiffness `α λ_min(∇²φ)`). `classical_jacobian` is
/// `"current"`, `"goal"`, `"mean"` or `"transpose"`; `shield_classical`
/// gives the classical velocity law the scenario's sampled-data shield.
/// Returns `compare.json` as a dict (the same layout for planar and stereo
/// scenarios) plus `rows`: for each controller by name, the columns of its
/// `starts.csv` as numpy arrays. The
/// GIL is released; Ctrl-C stops it and raises `KeyboardInterrupt`.
#[pyfunction]
#[pyo3(signature = (scenario, starts="random:2000", seed=7, set=None, space="task", max_speed=0.0,
                    classical_jacobian="current", shield_classical=false))]
#[allow(clippy::too_many_arguments)]
fn compare<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    starts: &str,
    seed: u64,
    set: Option<&Bound<'py, PyAny>>,
    space: &str,
    max_speed: f64,
    classical_jacobian: &str,
    shield_classical: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let jacobian = crate::laws::jacobian_kind("classical_jacobian", classical_jacobian)?;
    let start_args = start_args(starts, seed, space, max_speed)?;
    let sets = sets_of(set)?;
    let any = scenario.with_overrides(&sets)?;
    let rows = PyDict::new(py);
    let run = CompareRun {
        start_args: &start_args,
        jacobian,
        classical_jacobian,
        shield_classical,
    };
    let report = match &any {
        AnyScenario::Planar(sc) => {
            let sim = sc.simulation().map_err(value_error)?;
            compare_rig(py, &cli_compare::PlanarCompare { scenario: sc, sim }, &run, &rows)?
        }
        AnyScenario::Stereo(sc) => {
            let sim = sc.simulation().map_err(value_error)?;
            compare_rig(py, &cli_compare::StereoCompare { scenario: sc, sim }, &run, &rows)?
        }
    };
    let d = json_loads(py, &report.to_string())?.cast_into::<PyDict>()?;
    d.set_item("rows", rows)?;
    Ok(d)
}

/// The arguments of a [`compare`] call.
struct CompareRun<'a> {
    start_args: &'a cli_sweep::StartArgs,
    jacobian: fovservo::ClassicalJacobian,
    classical_jacobian: &'a str,
    shield_classical: bool,
}

/// `compare.json` of a scenario of either rig, as the CLI's one body
/// writes it, and each controller's rows into `rows`.
fn compare_rig<'py, R, const N: usize>(
    py: Python<'py>,
    rig: &R,
    run: &CompareRun<'_>,
    rows: &Bound<'py, PyDict>,
) -> PyResult<Value>
where
    R: cli_compare::CompareRig<N> + Sync,
{
    use fovservo_sim::sweep::Starts;
    let interrupted = |r: Result<bool, String>| -> PyResult<()> {
        match r {
            Ok(false) => Ok(()),
            Ok(true) => Err(PyKeyboardInterrupt::new_err("compare interrupted")),
            Err(e) => Err(PyRuntimeError::new_err(e)),
        }
    };
    let spec = run.start_args.spec(rig.order()).map_err(value_error)?;
    let list = rig.contenders(run.jacobian).map_err(value_error)?;
    let starts_gen = Starts::new(rig.space(), spec);
    let name = rig.file().name.clone().unwrap_or_else(|| "scenario".into());
    let mut results = Vec::new();
    let mut csvs = Vec::new();
    for c in &list {
        let (lp, shielded) = rig.with_law(c.law, run.shield_classical);
        let (r, summary, csv, tally) =
            run_rows_tallied(py, &lp, &starts_gen, 0..starts_gen.count(), |row| {
                rig.start_margin(row)
            })?;
        interrupted(r)?;
        // A stop raises KeyboardInterrupt instead (interrupted: false).
        let mut entry = cli_compare::controller_json(&summary, c.law.name(), &c.tuning, shielded, false);
        tally.annotate(&mut entry, c.fallback);
        results.push(entry);
        rows.set_item(c.law.name(), csv_columns(py, &csv)?)?;
        csvs.push(csv);
    }
    annotate_common::<N>(&csvs, starts_gen.count(), &mut results)?;
    Ok(cli_compare::ReportHead {
        name: &name,
        scenario_toml: toml::to_string(rig.file()).unwrap_or_default().into(),
        start: run.start_args,
        candidates: starts_gen.count(),
        sampled: rig.sampled(),
        classical_jacobian: run.classical_jacobian,
        shield_classical: run.shield_classical,
    }
    .json(&results, false))
}

/// `compare`'s median time over the starts every controller converged from
/// (`time_to_converge_common`), from each controller's `starts.csv` text.
fn annotate_common<const N: usize>(
    csvs: &[String],
    starts: usize,
    entries: &mut [serde_json::Value],
) -> PyResult<()> {
    let mut common = cli_compare::CommonStarts::new(starts);
    for csv in csvs {
        common.begin();
        for line in csv.lines().skip(1) {
            let row = fovservo_sim::sweep::Row::<N>::from_csv(line)
                .map_err(|e| PyRuntimeError::new_err(e.to_string()))?;
            common.add(row.index, row.outcome, row.time_to_converge);
        }
    }
    common.annotate(entries);
    Ok(())
}

/// The names of the built-in presets.
#[pyfunction]
fn presets_list() -> Vec<&'static str> {
    presets::names()
}

/// A preset's TOML text (what `fovservo scenarios show NAME` prints).
#[pyfunction]
fn preset_toml(name: &str) -> PyResult<&'static str> {
    presets::get(name).ok_or_else(|| {
        value_error(format!(
            "no preset named {name:?}; the presets are: {}",
            presets::names().join(", ")
        ))
    })
}

/// A preset's one-line description.
#[pyfunction]
fn preset_description(name: &str) -> Option<String> {
    presets::description(name)
}

/// The compiled part of the `fovservo` package.
#[pymodule]
fn _fovservo(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scenario>()?;
    m.add_class::<servo::Servo>()?;
    m.add_class::<panda::PandaServo>()?;
    m.add_class::<model::PyRig>()?;
    m.add_class::<model::PyStereoRig>()?;
    m.add_class::<model::PyNf>()?;
    m.add_class::<model::PyChainNf>()?;
    m.add_class::<model::PyBoxNf>()?;
    m.add_class::<model::PyPrismNf>()?;
    m.add_class::<model::PyIntervalNf>()?;
    m.add_class::<model::PyPullback>()?;
    m.add_class::<laws::PyFirstOrder>()?;
    m.add_class::<laws::PySecondOrder>()?;
    m.add_class::<laws::PyClassical>()?;
    m.add_class::<laws::PyCbfVelocity>()?;
    m.add_class::<laws::PyCbfForce>()?;
    m.add_class::<laws::PyMpc>()?;
    m.add_function(wrap_pyfunction!(simulate, m)?)?;
    m.add_function(wrap_pyfunction!(sweep, m)?)?;
    m.add_function(wrap_pyfunction!(compare, m)?)?;
    m.add_function(wrap_pyfunction!(presets_list, m)?)?;
    m.add_function(wrap_pyfunction!(preset_toml, m)?)?;
    m.add_function(wrap_pyfunction!(preset_description, m)?)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
