//! armlab's Python module `armlab._native`: scenarios, runs and suites of the library, Python
//! controllers in its Rust loop, and the stepping the Gymnasium environments of `armlab.gym`
//! stand on. The pure-Python part of the package (`python/armlab/`) wraps these in the public
//! API; the type stubs are in `armlab/_native.pyi`.
//!
//! The GIL is released while armlab runs (so that rayon's threads and rapier's batched worlds
//! work as from Rust) and taken once per control instant by each Python controller. armlab
//! works on threads of its own, which keep their Python thread states, while Python's main
//! thread watches for Ctrl-C ([`interruptible`]).

mod batched;
mod bench;
mod calls;
mod controller;
mod convert;
mod env;
mod errors;
mod model;
mod obs;
mod spaces;
mod vector;
mod work;

use armlab::registry::Registry;
use armlab::scenario::{LINKS, SUPPORTED_LINKS, Scenario as Sc};
use errors::{argument_err, py_err};
use numpy::PyArray1;
use pyo3::prelude::*;
use std::path::PathBuf;

mod embedded {
    include!(concat!(env!("OUT_DIR"), "/scenarios.rs"));
}

/// A scenario, checked: the paper's, or a file with its `base =` chain and `--set` overrides.
#[pyclass(module = "armlab._native", frozen)]
pub struct Scenario {
    pub(crate) sc: Sc,
    /// The file it was read from (`None`: the built-in paper scenario).
    pub(crate) file: Option<PathBuf>,
}

impl Scenario {
    /// The name errors give the scenario.
    pub(crate) fn file_name(&self) -> String {
        match &self.file {
            Some(p) => p.display().to_string(),
            None => "paper scenario".into(),
        }
    }
}

#[pymethods]
impl Scenario {
    /// The scenario's name.
    #[getter]
    fn name(&self) -> String {
        self.sc.name.clone()
    }

    /// The file it was read from, or None for the built-in paper scenario.
    #[getter]
    fn file(&self) -> Option<PathBuf> {
        self.file.clone()
    }

    /// The number of links N (joint and task dimension).
    #[getter]
    fn links(&self) -> usize {
        self.sc.links()
    }

    /// Length of a run, in s.
    #[getter]
    fn duration_s(&self) -> f64 {
        self.sc.timing.duration_s
    }

    /// Control period T, in s.
    #[getter]
    fn control_period_s(&self) -> f64 {
        self.sc.timing.control_period_s
    }

    /// Physics step dt, in s.
    #[getter]
    fn physics_dt_s(&self) -> f64 {
        self.sc.timing.physics_dt_s
    }

    /// The seed of the model error and the sensor noise.
    #[getter]
    fn seed(&self) -> u64 {
        self.sc.seed
    }

    /// The PD gains of eq. (6), (K_P in 1/s², K_D in 1/s), as N×N arrays.
    fn gains<'py>(&self, py: Python<'py>) -> (Bound<'py, PyAny>, Bound<'py, PyAny>) {
        armlab::with_links!(self.sc.links(), |N| {
            let g = self.sc.gains::<N>();
            (model::mat(py, &g.kp), model::mat(py, &g.kd))
        })
    }

    /// The controller's nominal (wrong) model of this scenario, as `obs.model` is.
    fn nominal_model(&self) -> model::Model {
        armlab::with_links!(self.sc.links(), |N| {
            model::Model::new(self.sc.nominal_arm::<N>(), self.sc.singularity())
        })
    }

    /// The true arm's model (what rapier simulates, without payloads, friction or limits).
    fn true_model(&self) -> model::Model {
        armlab::with_links!(self.sc.links(), |N| {
            model::Model::new(self.sc.true_arm::<N>(), self.sc.singularity())
        })
    }

    /// The actuator limit of each joint, in N·m (inf where there is none).
    fn torque_limits<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        armlab::with_links!(self.sc.links(), |N| {
            PyArray1::from_slice(py, self.sc.torque_limits::<N>().as_slice())
        })
    }

    /// The whole scenario as TOML (every key, defaults included).
    fn to_toml(&self) -> String {
        self.sc.to_toml()
    }

    fn __repr__(&self) -> String {
        format!("Scenario({:?}, file={})", self.sc.name, self.file_name())
    }

    /// A scenario cannot change: a copy is itself (so that a controller holding one can be
    /// copied for each run).
    fn __copy__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    /// As [`Scenario::__copy__`].
    fn __deepcopy__(slf: Py<Self>, _memo: &Bound<'_, PyAny>) -> Py<Self> {
        slf
    }

    /// Pickled as its TOML text (for `multiprocessing` with the `spawn` start method).
    fn __reduce__<'py>(&self, py: Python<'py>) -> PyResult<Reduced<'py>> {
        let f = py
            .import("armlab._native")?
            .getattr("_scenario_from_toml")?;
        Ok((f, (self.sc.to_toml(), self.file.clone())))
    }
}

/// How a scenario pickles: the function that rebuilds it, and its arguments (TOML, file).
type Reduced<'py> = (Bound<'py, PyAny>, (String, Option<PathBuf>));

/// A scenario from its whole TOML text (as `Scenario.to_toml` writes it), read from `file`:
/// how a pickled scenario is rebuilt.
#[pyfunction]
#[pyo3(signature = (text, file=None))]
fn _scenario_from_toml(py: Python<'_>, text: &str, file: Option<PathBuf>) -> PyResult<Scenario> {
    let name = file
        .as_ref()
        .map_or(armlab::scenario::PAPER_NAME.to_string(), |p| {
            p.display().to_string()
        });
    let sc = Sc::parse(text, &name, &[]).map_err(|e| py_err(py, e))?;
    Registry::builtin()
        .check_known(&sc, &name)
        .map_err(|e| py_err(py, e))?;
    Ok(Scenario { sc, file })
}

/// Load a scenario: the paper's when `path` is None; `overrides` are `--set` strings.
///
/// Every section is checked, and so is every controller table a built-in owns
/// ([`Registry::check_known`]); a table or a `controller.scheme` that names no built-in may
/// belong to a Python controller, and is checked when a run's registry has them all (`run`,
/// `compare`, the suites), with the same message.
#[pyfunction]
#[pyo3(signature = (path=None, overrides=Vec::new()))]
fn load_scenario(
    py: Python<'_>,
    path: Option<PathBuf>,
    overrides: Vec<String>,
) -> PyResult<Scenario> {
    let (sc, file) = match &path {
        Some(p) => (Sc::load(p, &overrides), p.display().to_string()),
        None => (
            Sc::parse(
                armlab::scenario::PAPER_TOML,
                armlab::scenario::PAPER_NAME,
                &overrides,
            ),
            armlab::scenario::PAPER_NAME.to_string(),
        ),
    };
    let sc = sc.map_err(|e| py_err(py, e))?;
    Registry::builtin()
        .check_known(&sc, &file)
        .map_err(|e| py_err(py, e))?;
    Ok(Scenario { sc, file: path })
}

/// Every scenario file of the repository (path under `scenarios/`, text), as embedded in the
/// module.
#[pyfunction]
fn scenario_files() -> Vec<(&'static str, &'static str)> {
    embedded::FILES.to_vec()
}

/// Every benchmark protocol and reference file of the repository (path under `benchmarks/`,
/// text), as embedded in the module.
#[pyfunction]
fn benchmark_files() -> Vec<(&'static str, &'static str)> {
    embedded::BENCHMARK_FILES.to_vec()
}

/// The true arm of `scenario` at joint angles `q` over the desired path, X_d(`t`) marked (the
/// arm panel of `armlab reproduce`'s `extra_arm` figure): (height, width, RGB bytes).
#[pyfunction]
#[pyo3(signature = (scenario, q, t, width=640, height=640))]
fn draw_arm<'py>(
    py: Python<'py>,
    scenario: &Scenario,
    q: &Bound<'_, PyAny>,
    t: f64,
    width: u32,
    height: u32,
) -> PyResult<(u32, u32, Bound<'py, pyo3::types::PyBytes>)> {
    let rgb = armlab::with_links!(scenario.sc.links(), |N| {
        let q = model::vec_arg::<N>(q, "q")?;
        armlab::plot::extra::arm_pose_rgb(&scenario.sc, &q, t, (width, height))
    })
    .map_err(|e| argument_err(py, e))?;
    Ok((height, width, pyo3::types::PyBytes::new(py, &rgb)))
}

/// The names of the built-in controllers, in the order the tables list them.
#[pyfunction]
fn builtin_controllers() -> Vec<&'static str> {
    Registry::builtin().names()
}

/// The module.
#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add_class::<Scenario>()?;
    m.add_class::<calls::Run>()?;
    m.add_class::<model::Model>()?;
    m.add_class::<controller::Obs>()?;
    m.add_class::<batched::BatchObs>()?;
    m.add_class::<batched::BatchModel>()?;
    m.add_class::<vector::VecEnv>()?;
    m.add_function(wrap_pyfunction!(spaces::observation_bounds, m)?)?;
    m.add_function(wrap_pyfunction!(load_scenario, m)?)?;
    m.add_function(wrap_pyfunction!(scenario_files, m)?)?;
    m.add_function(wrap_pyfunction!(benchmark_files, m)?)?;
    m.add_function(wrap_pyfunction!(bench::benchmark, m)?)?;
    m.add_function(wrap_pyfunction!(bench::benchmark_merge, m)?)?;
    m.add_function(wrap_pyfunction!(_scenario_from_toml, m)?)?;
    m.add_function(wrap_pyfunction!(calls::run, m)?)?;
    m.add_function(wrap_pyfunction!(calls::compare, m)?)?;
    m.add_function(wrap_pyfunction!(calls::robustness, m)?)?;
    m.add_function(wrap_pyfunction!(calls::margins, m)?)?;
    m.add_function(wrap_pyfunction!(calls::tune, m)?)?;
    m.add_function(wrap_pyfunction!(calls::sweep, m)?)?;
    m.add_function(wrap_pyfunction!(work::_panic_for_tests, m)?)?;
    m.add_function(wrap_pyfunction!(builtin_controllers, m)?)?;
    m.add_function(wrap_pyfunction!(draw_arm, m)?)?;
    m.add("LINKS", LINKS)?;
    m.add("SUPPORTED_LINKS", SUPPORTED_LINKS.to_vec())?;
    m.add("VERSION", env!("CARGO_PKG_VERSION"))?;
    Ok(())
}
