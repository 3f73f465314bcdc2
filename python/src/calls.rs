//! The calls that run armlab: one run ([`run`]), and the multi-run commands (compare, the
//! suites, sweeps). Each registers the Python controllers it is given beside the built-ins,
//! checks everything before anything runs, and works on armlab's threads
//! ([`crate::work::interruptible`]).

use crate::Scenario;
use crate::controller::{PySpec, Shared};
use crate::errors::{log_error, py_err};
use crate::work::interruptible;
use armlab::experiment;
use armlab::experiment::margins::{Grids, Margin};
use armlab::experiment::tune::Objective;
use armlab::log::{LogOptions, McapSink};
use armlab::registry::{ControllerSpec, Registry};
use armlab::scenario::Scenario as Sc;
use armlab::sim::{Recorder, Sink};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::path::PathBuf;
use std::sync::Arc;

/// Most control instants a [`run`] keeps in memory: 10⁷ instants of a two-link arm are about
/// 2.5 GB of records and as much again of arrays. More is a typo in the duration or period
/// (or a run to log with the command line, which streams to its log).
pub const MAX_RUN_INSTANTS: usize = 10_000_000;

/// The control instants of a run of `sc`.
fn instants_of(sc: &Sc) -> usize {
    let t = &sc.timing;
    (t.duration_s / t.control_period_s).round() as usize
}

/// A run's records and events, as NumPy arrays and Python values.
#[pyclass(module = "armlab._native", get_all)]
pub struct Run {
    /// Control instants, in s: shape (K,).
    t: Py<PyAny>,
    /// True joint angles, in rad: (K, N).
    q: Py<PyAny>,
    /// True joint rates, in rad/s: (K, N).
    qd: Py<PyAny>,
    /// True task position, in m: (K, N).
    x: Py<PyAny>,
    /// True task velocity, in m/s: (K, N).
    xd: Py<PyAny>,
    /// Desired task position X_d, in m: (K, N).
    x_des: Py<PyAny>,
    /// Desired task velocity, in m/s: (K, N).
    xd_des: Py<PyAny>,
    /// Desired task acceleration, in m/s²: (K, N).
    xdd_des: Py<PyAny>,
    /// E = X_d − X, in m: (K, N).
    error: Py<PyAny>,
    /// Torque applied over each period (after delay and saturation), in N·m: (K, N).
    tau: Py<PyAny>,
    /// The network output Φ (zero without one): (K, N).
    phi: Py<PyAny>,
    /// The training signal v of eq. (11), in m/s²: (K, N).
    v: Py<PyAny>,
    /// The control input U of eq. (6), in m/s²: (K, N).
    u: Py<PyAny>,
    /// The Cartesian force F of eq. (5), in N: (K, N).
    f: Py<PyAny>,
    /// The controller's named extra signals (`Command::with_signal`, or `"extra"` in a Python
    /// controller's dict), name → (K,) array, NaN at an instant that did not set it; names in
    /// the order they first appeared.
    extra: Py<PyAny>,
    /// Every event, as dicts {"t", "kind", "detail"}.
    events: Py<PyAny>,
    /// The summary, as `compare --json` gives it.
    summary: Py<PyAny>,
    /// The MCAP log written, if one was asked for.
    log: Option<PathBuf>,
    /// The copy of a Python controller that ran (its state after the run), or None for a
    /// built-in.
    controller: Option<Py<PyAny>>,
    /// The scenario's `[randomize]` draws for its seed (key → value; empty without one).
    randomize: Py<PyAny>,
}

#[pymethods]
impl Run {
    fn __repr__(&self, py: Python<'_>) -> String {
        let k = self.t.bind(py).len().unwrap_or(0);
        format!("Run({k} control instants)")
    }
}

/// A result of the library as Python values (dicts, lists, numbers; NaN as None, as in the
/// command line's `--json`), made from its serde form without a text in between. The
/// pure-Python API wraps them in its typed records (`armlab._results`).
pub(crate) fn to_python<'py, T: serde::Serialize>(
    py: Python<'py>,
    value: &T,
) -> PyResult<Bound<'py, PyAny>> {
    pythonize::pythonize(py, value)
        .map_err(|e| pyo3::exceptions::PyRuntimeError::new_err(e.to_string()))
}

impl Run {
    fn new<const N: usize>(
        py: Python<'_>,
        rec: &Recorder<N>,
        log: Option<PathBuf>,
        controller: Option<Py<PyAny>>,
        draws: &[armlab::scenario::randomize::Draw],
    ) -> PyResult<Self> {
        let randomize = PyDict::new(py);
        for (k, v) in draws {
            randomize.set_item(k, crate::convert::to_py(py, v)?)?;
        }
        let k = rec.records.len();
        let rows = |f: &dyn Fn(&armlab::sim::Record<N>) -> armlab::arm::VecN<N>| {
            let a = Array2::from_shape_fn((k, N), |(i, j)| f(&rec.records[i])[j]);
            a.into_pyarray(py).into_any().unbind()
        };
        let t: Vec<f64> = rec.records.iter().map(|r| r.t_s).collect();
        let mut names: Vec<&'static str> = Vec::new();
        for r in &rec.records {
            for n in r.cmd.extra.names() {
                if !names.contains(&n) {
                    names.push(n);
                }
            }
        }
        let extra = PyDict::new(py);
        for n in names {
            let column: Vec<f64> = rec
                .records
                .iter()
                .map(|r| r.cmd.extra.get(n).unwrap_or(f64::NAN))
                .collect();
            extra.set_item(n, PyArray1::from_vec(py, column))?;
        }
        let events = PyList::empty(py);
        for (t, ev) in &rec.events {
            let d = PyDict::new(py);
            d.set_item("t", t)?;
            d.set_item("kind", ev.name())?;
            d.set_item("detail", ev.detail())?;
            events.append(d)?;
        }
        let summary = match &rec.summary {
            Some(s) => {
                let d = to_python(py, s)?;
                py.import("armlab._results")?
                    .getattr("Summary")?
                    .call_method1("of", (d,))?
                    .unbind()
            }
            None => py.None(),
        };
        Ok(Self {
            t: PyArray1::from_vec(py, t).into_any().unbind(),
            q: rows(&|r| r.q),
            qd: rows(&|r| r.qd),
            x: rows(&|r| r.x),
            xd: rows(&|r| r.xd),
            x_des: rows(&|r| r.desired.x),
            xd_des: rows(&|r| r.desired.xd),
            xdd_des: rows(&|r| r.desired.xdd),
            error: rows(&|r| r.e),
            tau: rows(&|r| r.tau_applied),
            phi: rows(&|r| r.cmd.phi),
            v: rows(&|r| r.cmd.v),
            u: rows(&|r| r.cmd.u),
            f: rows(&|r| r.cmd.f),
            extra: extra.into_any().unbind(),
            events: events.into_any().unbind(),
            summary,
            log,
            controller,
            randomize: randomize.into_any().unbind(),
        })
    }
}

/// The registry of the built-ins and the Python controllers among `controllers`, and the specs
/// of `controllers` in order (every built-in when it is None). The same object given twice is
/// the same controller twice, as a name given twice is; an empty list names nothing and is
/// refused.
pub(crate) fn registry_for(
    controllers: Option<&Bound<'_, PyList>>,
    shared: &Arc<Shared>,
) -> PyResult<(Registry, Vec<Arc<ControllerSpec>>)> {
    let mut reg = Registry::builtin();
    let Some(list) = controllers else {
        let all = reg.all().to_vec();
        return Ok((reg, all));
    };
    let py = list.py();
    if list.is_empty() {
        return Err(PyValueError::new_err(
            "controllers: an empty list names no controller (None runs every built-in)",
        ));
    }
    let mut names = Vec::new();
    let mut objects: Vec<(Bound<'_, PyAny>, String)> = Vec::new();
    for item in list.iter() {
        if let Ok(name) = item.extract::<String>() {
            names.push(name);
        } else if let Some((_, name)) = objects.iter().find(|(o, _)| o.is(&item)) {
            names.push(name.clone());
        } else {
            let spec = PySpec::spec(&item, shared)?;
            let name = spec.name().to_string();
            reg.register(spec).map_err(|e| py_err(py, e))?;
            names.push(name.clone());
            objects.push((item, name));
        }
    }
    let picked = reg.pick(&names).map_err(|e| py_err(py, e))?;
    Ok((reg, picked))
}

/// After a call into armlab: the first Python controller's error if one was raised (it
/// stopped the work), else the library's own result.
pub(crate) fn finish<T>(py: Python<'_>, shared: &Shared, r: armlab::Result<T>) -> PyResult<T> {
    if let Some(e) = shared.take_error() {
        return Err(e);
    }
    r.map_err(|e| py_err(py, e))
}

/// One run of a controller (a registered name or a Python controller object) on `scenario`,
/// logged to `out` (MCAP) if given.
#[pyfunction]
#[pyo3(signature = (scenario, controller, out=None))]
pub fn run(
    py: Python<'_>,
    scenario: &Scenario,
    controller: &Bound<'_, PyAny>,
    out: Option<PathBuf>,
) -> PyResult<Run> {
    let shared = Arc::new(Shared::default());
    let list = PyList::new(py, [controller])?;
    let (reg, specs) = registry_for(Some(&list), &shared)?;
    let spec = specs[0].clone();
    reg.check(
        &scenario.sc,
        &scenario.file_name(),
        std::slice::from_ref(&spec),
    )
    .map_err(|e| py_err(py, e))?;
    let instants = instants_of(&scenario.sc);
    if instants > MAX_RUN_INSTANTS {
        return Err(PyValueError::new_err(format!(
            "run: {instants} control instants would not fit in memory: at most {MAX_RUN_INSTANTS} \
             are kept (shorten timing.duration_s or lengthen timing.control_period_s, or log a \
             long run with `armlab run --out`)"
        )));
    }
    if let Some(p) = &out {
        armlab::output::files::output_file(p).map_err(|e| py_err(py, e))?;
    }
    armlab::with_links!(scenario.sc.links(), |N| run_n::<N>(
        py,
        &scenario.sc,
        &spec,
        out,
        &shared
    ))
}

/// [`run`] on an arm of N links.
fn run_n<const N: usize>(
    py: Python<'_>,
    sc: &Sc,
    spec: &ControllerSpec,
    out: Option<PathBuf>,
    shared: &Shared,
) -> PyResult<Run> {
    let mut rec = Recorder::<N>::default();
    rec.records
        .try_reserve_exact(instants_of(sc) + 1)
        .map_err(|_| PyMemoryError::new_err("run: no memory for the run's records"))?;
    let logged = out.is_some();
    let result = interruptible(py, "armlab.run", shared.stop(), || {
        let mut file = match &out {
            Some(p) => Some(McapSink::create_with(
                p,
                sc,
                spec.id(),
                LogOptions::default(),
            )?),
            None => None,
        };
        let mut sinks: Vec<&mut dyn Sink<N>> = vec![&mut rec];
        sinks.extend(file.as_mut().map(|f| f as &mut dyn Sink<N>));
        experiment::run_scenario(sc, spec, &mut sinks, Some(shared.stop()))?;
        drop(sinks);
        drop(file);
        armlab::Result::Ok(())
    })?;
    match result {
        // With a log, the only sink that can fail is the log.
        Err(armlab::Error::Run(e)) if logged && shared.take_error().is_none() => {
            return Err(log_error(py, format!("{e:#}")));
        }
        r => finish(py, shared, r)?,
    }
    let draws = sc.drawn().map_err(|e| py_err(py, e))?;
    Run::new(py, &rec, out, shared.take_ran(), draws.drawn_values())
}

/// Every controller of `controllers` (None: every built-in) on `scenario`, in parallel: the
/// rows of `compare --json`.
#[pyfunction]
#[pyo3(signature = (scenario, controllers=None))]
pub fn compare<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    controllers: Option<&Bound<'_, PyList>>,
) -> PyResult<Bound<'py, PyAny>> {
    let shared = Arc::new(Shared::default());
    let (reg, specs) = registry_for(controllers, &shared)?;
    reg.check(&scenario.sc, &scenario.file_name(), &specs)
        .map_err(|e| py_err(py, e))?;
    let cases = experiment::every_controller(&scenario.sc, &specs);
    let par = shared.parallel();
    let r = armlab::with_links!(scenario.sc.links(), |N| interruptible(
        py,
        "armlab.compare",
        shared.stop(),
        || experiment::summaries_with::<N, _, _>(&cases, par, |_| Ok(()))
    ))?;
    to_python(py, &finish(py, &shared, r)?)
}

/// A suite folder: `suite`, or the embedded `scenarios/robustness` when it is None.
fn suite_dir(py: Python<'_>, suite: Option<PathBuf>) -> PyResult<PathBuf> {
    match suite {
        Some(s) => Ok(s),
        None => {
            let dir: PathBuf = py
                .import("armlab")?
                .getattr("scenarios_dir")?
                .call0()?
                .extract()?;
            Ok(dir.join("robustness"))
        }
    }
}

/// The robustness matrix of a suite (`robustness --json`); `overrides` apply
/// to every scenario (a `with_` file's settings first, then `--set` strings).
#[pyfunction]
#[pyo3(signature = (suite=None, controllers=None, overrides=Vec::new(), with_=None))]
pub fn robustness<'py>(
    py: Python<'py>,
    suite: Option<PathBuf>,
    controllers: Option<&Bound<'_, PyList>>,
    overrides: Vec<String>,
    with_: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let shared = Arc::new(Shared::default());
    let (reg, specs) = registry_for(controllers, &shared)?;
    let dir = suite_dir(py, suite)?;
    let mut all = match &with_ {
        Some(f) => armlab::scenario::load::overrides_from(f).map_err(|e| py_err(py, e))?,
        None => Vec::new(),
    };
    all.extend(overrides);
    let scenarios =
        experiment::robustness::load_suite(&dir, &all, &reg).map_err(|e| py_err(py, e))?;
    let par = shared.parallel();
    let r = interruptible(py, "armlab.robustness", shared.stop(), || {
        experiment::robustness::robustness(&scenarios, &specs, par)
    })?;
    to_python(py, &finish(py, &shared, r)?)
}

/// The margins scan of a suite for every learning controller of `controllers` (None: every
/// built-in that learns): the margins, and the grid scanned for each controller.
fn scan_margins(
    py: Python<'_>,
    what: &str,
    suite: Option<PathBuf>,
    controllers: Option<&Bound<'_, PyList>>,
    overrides: Vec<String>,
) -> PyResult<(Vec<Margin>, Grids)> {
    let shared = Arc::new(Shared::default());
    let (reg, specs) = registry_for(controllers, &shared)?;
    let names: Vec<String> = match controllers {
        Some(_) => specs.iter().map(|s| s.name().to_string()).collect(),
        None => Vec::new(),
    };
    let specs = reg.pick_learning(&names).map_err(|e| py_err(py, e))?;
    let dir = suite_dir(py, suite)?;
    let scenarios =
        experiment::robustness::load_suite(&dir, &overrides, &reg).map_err(|e| py_err(py, e))?;
    let opts = experiment::margins::MarginOptions::default();
    let par = shared.parallel();
    let r = interruptible(py, what, shared.stop(), || {
        experiment::margins::margins(&scenarios, &specs, &opts, par)
    })?;
    Ok((finish(py, &shared, r)?, opts.grids(&specs)))
}

/// The stability margins of every learning controller of `controllers` (None: every built-in
/// that learns) on a suite: the rows of `margins --json`.
#[pyfunction]
#[pyo3(signature = (suite=None, controllers=None, overrides=Vec::new()))]
pub fn margins<'py>(
    py: Python<'py>,
    suite: Option<PathBuf>,
    controllers: Option<&Bound<'_, PyList>>,
    overrides: Vec<String>,
) -> PyResult<Bound<'py, PyAny>> {
    let (m, _) = scan_margins(py, "armlab.margins", suite, controllers, overrides)?;
    to_python(py, &m)
}

/// Robust tuning of every learning controller of `controllers` (None: every built-in that
/// learns) on a suite, from its margins scan: the rows of `tune --json`.
/// `objective` is `worst`, `median` or `regret`; every chosen rate keeps `min_margin` to the
/// stability edge in every scenario where one can.
#[pyfunction]
#[pyo3(signature = (suite=None, controllers=None, overrides=Vec::new(), objective="worst", min_margin=2.0))]
pub fn tune<'py>(
    py: Python<'py>,
    suite: Option<PathBuf>,
    controllers: Option<&Bound<'_, PyList>>,
    overrides: Vec<String>,
    objective: &str,
    min_margin: f64,
) -> PyResult<Bound<'py, PyAny>> {
    let objective: Objective = objective
        .parse()
        .map_err(|e| PyValueError::new_err(format!("objective: {e}")))?;
    let min_margin = experiment::tune::check_factor(min_margin)
        .map_err(|e| PyValueError::new_err(format!("min_margin: {e}")))?;
    let (m, grids) = scan_margins(py, "armlab.tune", suite, controllers, overrides)?;
    let choices = experiment::tune::tune(&m, &grids, objective, min_margin);
    to_python(py, &choices)
}

/// Every case of a sweep file (`sweep --json`: its name, fingerprint, axes and results). The file's `controllers` may name the Python controllers among `controllers` beside
/// the built-ins, and its axes may set their tables (`controller.NAME.KEY`) or their rate.
#[pyfunction]
#[pyo3(signature = (file, controllers=None))]
pub fn sweep<'py>(
    py: Python<'py>,
    file: PathBuf,
    controllers: Option<&Bound<'_, PyList>>,
) -> PyResult<Bound<'py, PyAny>> {
    let shared = Arc::new(Shared::default());
    let (reg, _) = registry_for(controllers, &shared)?;
    let sw = experiment::sweep::Sweep::load(&file, &reg).map_err(|e| py_err(py, e))?;
    let par = shared.parallel();
    let r = interruptible(py, "armlab.sweep", shared.stop(), || sw.run(0, 1, par))?;
    to_python(py, &finish(py, &shared, r)?)
}
