//! `sinew._native`: the Python extension module behind the `sinew` package (python/sinew).
//! Everything it computes goes through the facade's own entry points — `sinew::job` for
//! transformations (as `sinew transform`), `sinew::batch` for manifests (as `sinew batch`) —
//! so a Python result equals the command line's for the same inputs. Computation runs with the
//! interpreter detached (other Python threads go on); a progress callback is called with it
//! attached. Sinew's errors are raised as `sinew.SinewError` with the same messages.

#![allow(clippy::result_large_err)] // Sinew's errors carry file, line and element context.

use std::sync::Arc;

use numpy::{PyArray1, PyArray2, PyReadonlyArray1, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyException, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

pyo3::create_exception!(_native, SinewError, PyException, "An error of Sinew (bad input, a failed computation).");

fn err(e: impl std::fmt::Display) -> PyErr {
    SinewError::new_err(e.to_string())
}

/// A Python object (dict, list, number, string) as JSON text, by the `json` module.
fn to_json(py: Python<'_>, value: &Bound<'_, PyAny>) -> PyResult<String> {
    py.import("json")?.call_method1("dumps", (value,))?.extract()
}

/// JSON text as a Python object, by the `json` module.
fn from_json<'py>(py: Python<'py>, text: &str) -> PyResult<Bound<'py, PyAny>> {
    py.import("json")?.call_method1("loads", (text,))
}

/// A musculoskeletal model (`sinew.load_model`).
#[pyclass(module = "sinew._native", frozen)]
struct Model {
    name: String,
    model: Arc<sinew::model::Model>,
}

#[pymethods]
impl Model {
    /// The name or path it was loaded from.
    #[getter]
    fn name(&self) -> &str {
        &self.name
    }
    /// Coordinate names, in the order of a motion's columns.
    #[getter]
    fn coordinates(&self) -> Vec<String> {
        self.model.coordinates().iter().map(|c| c.name.clone()).collect()
    }
    /// Muscle names, in the order of static optimization's force columns.
    #[getter]
    fn muscles(&self) -> Vec<String> {
        self.model.muscles().iter().map(|m| m.name.clone()).collect()
    }
    /// Body names (ground first).
    #[getter]
    fn bodies(&self) -> Vec<String> {
        self.model.bodies().iter().map(|b| b.name.clone()).collect()
    }
    /// Total mass [kg].
    #[getter]
    fn mass(&self) -> f64 {
        self.model.total_mass()
    }
    fn __repr__(&self) -> String {
        format!(
            "Model({:?}: {} bodies, {} coordinates, {} muscles, {:.2} kg)",
            self.name,
            self.model.bodies().len(),
            self.model.nq(),
            self.model.nmuscles(),
            self.model.total_mass()
        )
    }
}

/// Loads a model: `gait2392` (embedded), a `.osim` or a Sinew `.json`.
#[pyfunction]
fn load_model(py: Python<'_>, name: &str) -> PyResult<Model> {
    let model = py
        .detach(|| {
            let spec = sinew::load_model(name).map_err(|e| format!("loading model `{name}`: {e}"))?;
            let model = spec.compile().map_err(|e| format!("compiling model `{name}`: {e}"))?;
            Ok::<_, String>(model)
        })
        .map_err(err)?;
    Ok(Model { name: name.to_owned(), model: Arc::new(model) })
}

/// A motion opened on a model (`sinew.open_motion`).
#[pyclass(module = "sinew._native", frozen)]
struct Motion {
    source: String,
    /// Made from arrays (no file to open again): transformed from `opened` itself.
    in_memory: bool,
    model_name: String,
    window: Option<(f64, f64)>,
    opened: sinew::input::OpenedMotion,
    model: Arc<sinew::model::Model>,
}

/// Times \[s\] and coordinates \[T × nq\] as numpy arrays.
type Samples<'py> = (Bound<'py, PyArray1<f64>>, Bound<'py, PyArray2<f64>>);

/// Samples `motion` at `rate` Hz: times [s] and coordinates [T × nq] (rad or m).
fn sample<'py>(py: Python<'py>, motion: &sinew::solver::motion::Motion, rate: f64) -> PyResult<Samples<'py>> {
    if !(rate.is_finite() && rate > 0.0 && rate <= 10_000.0) {
        return Err(PyValueError::new_err(format!("rate = {rate}: expected (0, 10000] Hz")));
    }
    let times = sinew::contact_plan::sample_times(motion.duration, rate);
    let nq = motion.n_coordinates();
    let (mut q, mut v, mut a) = (vec![0.0; nq], vec![0.0; nq], vec![0.0; nq]);
    let rows: Vec<Vec<f64>> = times
        .iter()
        .map(|&t| {
            motion.eval(t, &mut q, &mut v, &mut a);
            q.clone()
        })
        .collect();
    let q = PyArray2::from_vec2(py, &rows).map_err(err)?;
    Ok((PyArray1::from_vec(py, times), q))
}

#[pymethods]
impl Motion {
    /// Duration [s].
    #[getter]
    fn duration(&self) -> f64 {
        self.opened.motion.duration
    }
    /// Where it was opened from.
    #[getter]
    fn source(&self) -> &str {
        &self.source
    }
    /// The window `(t0, t1)` it was opened with [s], or None.
    #[getter]
    fn window(&self) -> Option<(f64, f64)> {
        self.window
    }
    /// The base model's name or path.
    #[getter]
    fn model(&self) -> &str {
        &self.model_name
    }
    /// Coordinate names (the columns of `sample`).
    #[getter]
    fn coordinates(&self) -> Vec<String> {
        self.model.coordinates().iter().map(|c| c.name.clone()).collect()
    }
    /// The motion sampled at `rate` Hz: `(times [s], q [T × nq] in rad or m)` as numpy arrays.
    #[pyo3(signature = (rate = 60.0))]
    fn sample<'py>(&self, py: Python<'py>, rate: f64) -> PyResult<Samples<'py>> {
        sample(py, &self.opened.motion, rate)
    }
    /// Writes the motion (`.mot`, `.sto`, `.glb`, `.json`), atomically.
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        let name = self.opened.file.name.clone();
        py.detach(|| {
            let export = sinew::output::Export {
                model: &self.model,
                motion: &self.opened.motion,
                name: &name,
                rate: self.opened.file.sample_rate.min(120.0),
                provenance: Some(&self.opened.file),
                rig: None,
            };
            sinew::output::export_motion(&path, &export)
        })
        .map_err(err)
    }
    fn __repr__(&self) -> String {
        format!("Motion({:?} on {:?}, {:.3} s)", self.source, self.model_name, self.opened.motion.duration)
    }
}

/// The model argument: a `Model`, a name or path, or None (gait2392).
fn model_name(model: Option<&Bound<'_, PyAny>>) -> PyResult<String> {
    match model {
        None => Ok("gait2392".into()),
        Some(m) => {
            if let Ok(m) = m.cast::<Model>() {
                Ok(m.get().name.clone())
            } else {
                m.extract::<String>().map_err(|_| PyValueError::new_err("model: a sinew.Model, a name or a path"))
            }
        }
    }
}

/// Opens a motion: `walk`, `kick_front`, `kick_side` (embedded), a Sinew `.json`, a `.mot`/`.sto`
/// of the model or a `.bvh` clip (imported onto the model). `window=(t0, t1)` [s] opens only
/// that part.
#[pyfunction]
#[pyo3(signature = (name, model = None, window = None))]
fn open_motion(
    py: Python<'_>,
    name: &str,
    model: Option<&Bound<'_, PyAny>>,
    window: Option<(f64, f64)>,
) -> PyResult<Motion> {
    let model_name = model_name(model)?;
    let (opened, compiled) = py
        .detach(|| {
            let base = sinew::load_model(&model_name).map_err(|e| format!("loading model `{model_name}`: {e}"))?;
            let options = sinew::input::OpenOptions { window, ..Default::default() };
            // Messages as the command line's: reading names the file, opening says what.
            let source = sinew::input::read_source(name).map_err(|e| e.to_string())?;
            let opened = sinew::input::map_source(&source, &base, &model_name, &options)
                .map_err(|e| format!("opening `{name}`: {e}"))?;
            let compiled = opened.spec.compile().map_err(|e| format!("compiling the model of `{name}`: {e}"))?;
            Ok::<_, String>((opened, compiled))
        })
        .map_err(err)?;
    Ok(Motion { source: name.to_owned(), in_memory: false, window, model_name, opened, model: Arc::new(compiled) })
}

/// A motion from numpy arrays: `times` [s, increasing] and `q` [T × nq] (the model's
/// coordinates in its order, rad or m), fitted with the B-spline as an imported `.mot` is.
#[pyfunction]
#[pyo3(signature = (times, q, model = None, name = "arrays"))]
fn motion_from_arrays(
    py: Python<'_>,
    times: PyReadonlyArray1<'_, f64>,
    q: PyReadonlyArray2<'_, f64>,
    model: Option<&Bound<'_, PyAny>>,
    name: &str,
) -> PyResult<Motion> {
    let model_name = model_name(model)?;
    let t: Vec<f64> = times.as_array().iter().copied().collect();
    let shape = q.shape();
    let rows: Vec<Vec<f64>> = q.as_array().rows().into_iter().map(|r| r.to_vec()).collect();
    let (opened, compiled) = py
        .detach(|| {
            let spec = sinew::load_model(&model_name).map_err(|e| format!("loading model `{model_name}`: {e}"))?;
            let compiled = spec.compile().map_err(|e| format!("compiling model `{model_name}`: {e}"))?;
            if shape[0] != t.len() || shape[1] != compiled.nq() {
                return Err(format!(
                    "q has shape {shape:?}: expected ({}, {}) (one row per time, one column per coordinate of {model_name})",
                    t.len(),
                    compiled.nq()
                ));
            }
            if t.len() < 4 || t.windows(2).any(|w| w[1] <= w[0]) || t.iter().chain(rows.iter().flatten()).any(|x| !x.is_finite()) {
                return Err("times must be finite and increasing (at least 4), q finite".to_owned());
            }
            let t0 = t[0];
            let time: Vec<f64> = t.iter().map(|x| x - t0).collect();
            let fit = sinew::input::OpenOptions::default().fit;
            let (mut file, motion) = sinew::input::motion_file::MotionFile::from_samples(&compiled, &time, &rows, &fit)
                .map_err(|e| format!("fitting the arrays: {e}"))?;
            file.name = name.to_owned();
            file.source = format!("{name} (arrays)");
            file.model.clone_from(&model_name);
            let opened = sinew::input::OpenedMotion { file, spec, motion, bvh: None };
            Ok::<_, String>((opened, compiled))
        })
        .map_err(err)?;
    Ok(Motion { source: name.to_owned(), in_memory: true, window: None, model_name, opened, model: Arc::new(compiled) })
}

/// A transformation's result (`sinew.transform`).
#[pyclass(module = "sinew._native", name = "Result", frozen)]
struct TransformResult {
    outcome: sinew::job::Outcome,
    report_json: String,
}

#[pymethods]
impl TransformResult {
    /// The report, as `sinew transform --report` writes it (a dict).
    #[getter]
    fn report<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        from_json(py, &self.report_json)
    }
    /// `feasible`, `not_converged`, `not_feasible` or `failed`.
    #[getter]
    fn verdict(&self) -> &'static str {
        use sinew::transform::Verdict;
        match self.outcome.transformed.report.verdict().0 {
            Verdict::Failed => "failed",
            Verdict::NotFeasible => "not_feasible",
            Verdict::NotConverged => "not_converged",
            Verdict::Feasible => "feasible",
        }
    }
    /// The verdict in words (where and on what the residual is left).
    #[getter]
    fn message(&self) -> String {
        self.outcome.transformed.report.verdict().1
    }
    /// Every pass converged.
    #[getter]
    fn converged(&self) -> bool {
        let passes = &self.outcome.transformed.report.passes;
        !passes.is_empty() && passes.iter().all(|p| p.status == sinew::spacetime::Status::Converged)
    }
    /// The residual left is feasible (RMS ≤ 2 N·m).
    #[getter]
    fn feasible(&self) -> bool {
        self.outcome.transformed.report.last().is_some_and(|p| p.residual.feasible)
    }
    /// Warnings a user must see: the contact plan's, unconverged passes, an infeasible result.
    #[getter]
    fn warnings(&self) -> Vec<String> {
        let mut w = self.outcome.prepared.contact_messages();
        w.extend(sinew::job::warnings(&self.outcome.transformed.report.passes));
        w
    }
    /// Duration of the result [s].
    #[getter]
    fn duration(&self) -> f64 {
        self.outcome.transformed.motion.duration
    }
    /// Coordinate names (the columns of `sample`).
    #[getter]
    fn coordinates(&self) -> Vec<String> {
        self.outcome.transformed.model.coordinates().iter().map(|c| c.name.clone()).collect()
    }
    /// The result sampled at `rate` Hz: `(times [s], q [T × nq] in rad or m)`.
    #[pyo3(signature = (rate = 60.0))]
    fn sample<'py>(&self, py: Python<'py>, rate: f64) -> PyResult<Samples<'py>> {
        sample(py, &self.outcome.transformed.motion, rate)
    }
    /// Writes the result (`.mot`, `.sto`, `.glb`, `.json`; `.bvh` when the input was a `.bvh`),
    /// atomically, as `sinew transform --out` does.
    fn save(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        py.detach(|| self.outcome.save(&path, None)).map_err(err)
    }
    /// Writes the report as JSON, as `sinew transform --report` does.
    fn save_report(&self, py: Python<'_>, path: std::path::PathBuf) -> PyResult<()> {
        py.detach(|| sinew::io::write_atomic(&path, (self.report_json.clone() + "\n").as_bytes())).map_err(err)
    }
    /// Goes on optimizing from where this result stopped (`sinew::transform::Resume`): the
    /// first pass is kept, the last pass continues from its last iterate for another
    /// `iterations` (default: the settings' iteration limit), with the same motion, window,
    /// conditions and settings. Not for repetitions (a `SinewError` says why).
    #[pyo3(signature = (iterations = None, progress = None))]
    fn keep_optimizing(
        &self,
        py: Python<'_>,
        iterations: Option<usize>,
        progress: Option<Py<PyAny>>,
    ) -> PyResult<TransformResult> {
        let mut prepared = self.outcome.prepared.clone();
        prepared.options.resume = Some(self.outcome.transformed.resume.clone());
        if let Some(n) = iterations {
            prepared.options.iterations = n;
            prepared.options.first_pass_iterations = n;
        }
        run_prepared(py, Ok(prepared), progress)
    }
    fn __repr__(&self) -> String {
        format!("Result({}: {})", self.verdict(), self.message())
    }
}

/// Transforms a motion under conditions (a dict, as a conditions file: e.g.
/// `{"strength": {"right_leg": 0.2}}`), as `sinew transform` does. `window=(t0, t1)` [s of the
/// motion's source]: only that part (default: the window the motion was opened with).
/// `settings`: a dict of `sinew::job::JobSettings` (rate, iterations, tracking_weight, …).
/// `progress(pass_index, pass_name, iteration, J, total)` is called per iterate; returning
/// False cancels (the best iterate is returned, status cancelled).
#[pyfunction]
#[pyo3(signature = (motion, conditions = None, window = None, settings = None, window_padding = None, progress = None))]
fn transform(
    py: Python<'_>,
    motion: &Motion,
    conditions: Option<&Bound<'_, PyAny>>,
    window: Option<(f64, f64)>,
    settings: Option<&Bound<'_, PyAny>>,
    window_padding: Option<f64>,
    progress: Option<Py<PyAny>>,
) -> PyResult<TransformResult> {
    let mut job = sinew::job::TransformJob::new(&motion.source);
    job.model.clone_from(&motion.model_name);
    if let Some(c) = conditions {
        let text = to_json(py, c)?;
        job.conditions =
            sinew::transform::Conditions::from_json(&text, std::path::Path::new("conditions")).map_err(err)?;
    }
    if let Some(s) = settings {
        let text = to_json(py, s)?;
        job.settings = serde_json::from_str(&text).map_err(|e| err(format!("settings: {e}")))?;
    }
    job.window = window.or(motion.window).map(|(a, b)| [a, b]);
    if let Some(p) = window_padding {
        job.window_padding = p;
    }
    let opened = motion.in_memory.then(|| motion.opened.clone());
    run_job(py, &job, opened, progress)
}

/// Runs `job` (opened from its motion's name, or `opened` when the motion lives in memory).
fn run_job(
    py: Python<'_>,
    job: &sinew::job::TransformJob,
    opened: Option<sinew::input::OpenedMotion>,
    progress: Option<Py<PyAny>>,
) -> PyResult<TransformResult> {
    let prepared = py.detach(|| {
        match opened {
            Some(o) => {
                let base =
                    sinew::load_model(&job.model).map_err(|e| err(format!("loading model `{}`: {e}", job.model)))?;
                sinew::job::prepare_opened(job, base, o)
            }
            None => sinew::job::prepare(job, None),
        }
        .map_err(err)
    });
    run_prepared(py, prepared, progress)
}

/// Runs a prepared job (with the progress callback) and turns its outcome into a result.
fn run_prepared(
    py: Python<'_>,
    prepared: PyResult<sinew::job::Prepared>,
    progress: Option<Py<PyAny>>,
) -> PyResult<TransformResult> {
    let mut callback_error: Option<PyErr> = None;
    let outcome = py.detach(|| {
        let prepared = prepared?;
        let mut observer = |p: &sinew::transform::Progress| {
            Python::attach(|py| {
                // Ctrl-C in the interpreter stops the optimization.
                if let Err(e) = py.check_signals() {
                    callback_error = Some(e);
                    return sinew::spacetime::Control::Stop;
                }
                let Some(cb) = &progress else { return sinew::spacetime::Control::Continue };
                let args = (p.pass, p.name, p.iterate.iteration, p.iterate.terms.j, p.iterate.terms.total);
                match cb.call1(py, args) {
                    Ok(v) if v.bind(py).is_instance_of::<pyo3::types::PyBool>() && !v.is_truthy(py).unwrap_or(true) => {
                        sinew::spacetime::Control::Stop
                    }
                    Ok(_) => sinew::spacetime::Control::Continue,
                    Err(e) => {
                        callback_error = Some(e);
                        sinew::spacetime::Control::Stop
                    }
                }
            })
        };
        let transformed = sinew::job::execute(&prepared, &mut observer)
            .map_err(|e| err(format!("the transformation failed: {e}")))?;
        Ok::<_, PyErr>(sinew::job::Outcome { prepared, transformed })
    });
    if let Some(e) = callback_error {
        return Err(e);
    }
    let outcome = outcome?;
    let failures = sinew::job::failures(&outcome.transformed.report.passes, false);
    if !failures.is_empty() && !failures.iter().all(|f| f.contains("Cancelled")) {
        return Err(err(format!("the transformation failed: {}", failures.join("; "))));
    }
    // An unconverged or infeasible result is never silent: a Python warning each (the
    // contact plan's too), as the command line prints them.
    let mut said = outcome.prepared.contact_messages();
    said.extend(sinew::job::warnings(&outcome.transformed.report.passes));
    let category = py.get_type::<pyo3::exceptions::PyUserWarning>();
    for w in said {
        let text = std::ffi::CString::new(format!("sinew: {}", w.trim_start_matches("warning: ")).replace('\0', " "))
            .map_err(err)?;
        PyErr::warn(py, category.as_any(), &text, 1)?;
    }
    let report_json = serde_json::to_string_pretty(&outcome.transformed.report).map_err(err)?;
    Ok(TransformResult { outcome, report_json })
}

/// Runs a job given as JSON (a `sinew::job::TransformJob`: motion, model, conditions, window,
/// window_padding, settings), as `sinew transform` would.
#[pyfunction]
#[pyo3(signature = (job_json, progress = None))]
fn transform_job(py: Python<'_>, job_json: &str, progress: Option<Py<PyAny>>) -> PyResult<TransformResult> {
    let job: sinew::job::TransformJob = serde_json::from_str(job_json).map_err(|e| err(format!("job: {e}")))?;
    run_job(py, &job, None, progress)
}

/// Static optimization over a motion (sampled at `rate` Hz, default the motion's own rate up to
/// 120 Hz), the ground reaction chosen at the planned contacts, as `sinew so` does. Returns a dict
/// of numpy arrays: `time` [s], `forces` [T × muscles+actuators, N or N·m], `activations`,
/// `residuals` [T × nq, N·m or N], and the column names `force_names`, `coordinates`.
#[pyfunction]
#[pyo3(signature = (motion, strength = None, rate = None))]
fn static_optimization<'py>(
    py: Python<'py>,
    motion: &Motion,
    strength: Option<std::collections::BTreeMap<String, f64>>,
    rate: Option<f64>,
) -> PyResult<Bound<'py, PyDict>> {
    let rate = rate.unwrap_or_else(|| motion.opened.file.sample_rate.min(120.0));
    if !(rate.is_finite() && rate > 0.0 && rate <= 1000.0) {
        return Err(PyValueError::new_err(format!("rate = {rate}: expected (0, 1000] Hz")));
    }
    let model = &motion.model;
    let outputs = py
        .detach(|| {
            let m = &motion.opened.motion;
            let states = sinew::states::states_of_motion(m, 0.0, m.duration, rate);
            let mut factors = sinew::model::Strength::full(model);
            for (name, f) in strength.iter().flatten() {
                factors.scale_named(model, name, *f).map_err(|e| e.to_string())?;
            }
            let mut options = sinew::frame::FrameOptions::new(model);
            let settings = sinew::contact_plan::ContactSettings::default();
            let plan = sinew::contact_plan::plan_contacts_states(model, &states, &settings);
            options.thresholds = plan.thresholds;
            let run = sinew::static_opt::static_optimization(model, &states, None, options, Some(factors.factors()))
                .map_err(|e| e.to_string())?;
            Ok::<_, String>(sinew::output::tables::so_storages(model, &run))
        })
        .map_err(err)?;
    let table = |s: &sinew::io::Storage| -> PyResult<Bound<'py, PyArray2<f64>>> {
        let rows: Vec<Vec<f64>> = (0..s.time().len()).map(|k| s.columns().iter().map(|c| c[k]).collect()).collect();
        if rows.is_empty() {
            return Ok(PyArray2::zeros(py, [0, s.columns().len()], false));
        }
        PyArray2::from_vec2(py, &rows).map_err(err)
    };
    let d = PyDict::new(py);
    d.set_item("time", PyArray1::from_slice(py, outputs.forces.time()))?;
    d.set_item("forces", table(&outputs.forces)?)?;
    d.set_item("activations", table(&outputs.activations)?)?;
    d.set_item("residuals", table(&outputs.residuals)?)?;
    d.set_item("force_names", PyList::new(py, outputs.forces.labels())?)?;
    d.set_item("coordinates", PyList::new(py, outputs.residuals.labels())?)?;
    Ok(d)
}

/// The items of a manifest (`.json` or `.csv`, as `sinew batch` reads it), each as JSON text of
/// a `sinew::batch::Item` (`{"id", "job", "format"}`): what an engine hands its workers.
#[pyfunction]
#[pyo3(signature = (path, shard = None))]
fn read_manifest(path: std::path::PathBuf, shard: Option<(usize, usize)>) -> PyResult<Vec<String>> {
    let mut items = sinew::batch::read_manifest(&path).map_err(err)?;
    if let Some((i, n)) = shard {
        items = sinew::batch::shard(&items, i, n).map_err(err)?;
    }
    items.iter().map(|i| serde_json::to_string(i).map_err(err)).collect()
}

/// Runs one item (JSON from `read_manifest`) into `out_dir` on `threads` threads (0: all cores),
/// as `sinew batch` does: skipped when finished before (unless `force`), a failure recorded and
/// returned, never raised. Returns the summary record as JSON.
#[pyfunction]
#[pyo3(signature = (item_json, out_dir, force = false, threads = 1))]
fn run_item(
    py: Python<'_>,
    item_json: &str,
    out_dir: std::path::PathBuf,
    force: bool,
    threads: usize,
) -> PyResult<String> {
    let item: sinew::batch::Item = serde_json::from_str(item_json).map_err(|e| err(format!("item: {e}")))?;
    py.detach(|| {
        std::fs::create_dir_all(&out_dir).map_err(|e| err(format!("{}: {e}", out_dir.display())))?;
        let record = sinew::batch::run_item(&item, &out_dir, force, threads);
        serde_json::to_string(&record).map_err(err)
    })
}

/// Runs items (JSON from `read_manifest`) into `out_dir`, `jobs` at a time on this machine
/// (0: one per core), as `sinew batch` does. Returns the records as JSON, in the items' order.
#[pyfunction]
#[pyo3(signature = (items_json, out_dir, force = false, jobs = 0))]
fn run_items(
    py: Python<'_>,
    items_json: Vec<String>,
    out_dir: std::path::PathBuf,
    force: bool,
    jobs: usize,
) -> PyResult<Vec<String>> {
    let items: Vec<sinew::batch::Item> = items_json
        .iter()
        .map(|t| serde_json::from_str(t).map_err(|e| err(format!("item: {e}"))))
        .collect::<PyResult<_>>()?;
    let records = py
        .detach(|| sinew::batch::run_batch(&items, &out_dir, sinew::batch::BatchOptions { force, jobs }, &|_| {}))
        .map_err(err)?;
    records.iter().map(|r| serde_json::to_string(r).map_err(err)).collect()
}

/// Writes `NAME.csv` and `NAME.json` in `out_dir` from records (JSON from `run_item`).
#[pyfunction]
#[pyo3(signature = (out_dir, records_json, name = "summary"))]
fn write_summary(out_dir: std::path::PathBuf, records_json: Vec<String>, name: &str) -> PyResult<()> {
    let records: Vec<sinew::batch::Record> = records_json
        .iter()
        .map(|t| serde_json::from_str(t).map_err(|e| err(format!("record: {e}"))))
        .collect::<PyResult<_>>()?;
    sinew::batch::write_summary(&out_dir, name, &records).map_err(err)
}

/// The extension module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("SinewError", m.py().get_type::<SinewError>())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<Model>()?;
    m.add_class::<Motion>()?;
    m.add_class::<TransformResult>()?;
    m.add_function(wrap_pyfunction!(load_model, m)?)?;
    m.add_function(wrap_pyfunction!(open_motion, m)?)?;
    m.add_function(wrap_pyfunction!(motion_from_arrays, m)?)?;
    m.add_function(wrap_pyfunction!(transform, m)?)?;
    m.add_function(wrap_pyfunction!(transform_job, m)?)?;
    m.add_function(wrap_pyfunction!(static_optimization, m)?)?;
    m.add_function(wrap_pyfunction!(read_manifest, m)?)?;
    m.add_function(wrap_pyfunction!(run_item, m)?)?;
    m.add_function(wrap_pyfunction!(run_items, m)?)?;
    m.add_function(wrap_pyfunction!(write_summary, m)?)?;
    Ok(())
}
