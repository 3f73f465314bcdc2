//! A Python controller as one more registered controller: a [`ControllerSpec`] whose build
//! wraps the Python object, so it reaches every command the registry reaches, batched where the
//! physics is batched.
//!
//! A controller is any object with `control(self, obs)`, a `name`, and optionally `reset(self)`,
//! `description` (one line), `phi_unit`, `params` (a dict: its own scenario table
//! `[controller.NAME]` and its defaults, which are also its schema: a key they lack, or a value
//! of another kind, is refused as a Rust table refuses it) and `rate = (key, symbol, lo, hi)` (a
//! number of `params` that margins and tune scan, over [lo, hi], checked by the registry's rule).
//! `control` returns N joint torques, or a mapping with `tau` and any of `u`, `f`, `phi`, `v`,
//! `singular` and `param_l1`, which are logged, summarised and checked as a built-in's are: a
//! NaN or infinity in any of them, or a Σ|w| past the runner's bound, is a divergence.
//!
//! armlab never changes the user's object: each run gets its own `copy.deepcopy` of it, whose
//! `params` is set to the table in effect on the run's scenario and whose `reset()` is called
//! before the first instant (`run` hands its copy back as `Run.controller`).
//!
//! The GIL is taken once per control instant. A Python exception, or a command of the wrong
//! shape or kind, stops the run at that instant as a divergence with the message (the logs are
//! finalised), stops every other run of the call, and is raised in Python as a
//! `ControllerError` naming the controller and the instant (the exception as its cause).

use crate::convert::{table_to_py, to_table, type_name};
use crate::errors::controller_error;
use crate::model::{Model, vec_arg};
pub use crate::obs::Obs;
use armlab::arm::VecN;
use armlab::control::{Command, Controller, Sensed, Signals};
use armlab::registry::{BuildAnyLinks, Built, ControllerSpec, RateSpec, TableSpec};
use armlab::scenario::Scenario;
use armlab::trajectory::Desired;
use pyo3::exceptions::{PyAttributeError, PyTypeError, PyValueError};
use pyo3::prelude::*;
use pyo3::sync::PyOnceLock;
use pyo3::types::{PyDict, PyType};
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, Ordering};

/// What the runs of one call share: the first Python error, the flag that stops the others,
/// and (for `run`) the copy of the controller that ran.
#[derive(Default)]
pub struct Shared {
    error: Mutex<Option<PyErr>>,
    stop: AtomicBool,
    ran: Mutex<Option<Py<PyAny>>>,
    arms: std::sync::atomic::AtomicU64,
}

impl Shared {
    /// A number for the next run's controller, unique in the call.
    fn next_arm(&self) -> u64 {
        self.arms.fetch_add(1, Ordering::Relaxed)
    }

    /// Keep `e` if it is the first error, and stop every run.
    pub(crate) fn fail(&self, e: PyErr) {
        let mut slot = self.error.lock().unwrap_or_else(|p| p.into_inner());
        slot.get_or_insert(e);
        self.stop.store(true, Ordering::Relaxed);
    }

    /// The first error, if any.
    pub fn take_error(&self) -> Option<PyErr> {
        self.error.lock().unwrap_or_else(|p| p.into_inner()).take()
    }

    /// The flag that stops every run of the call.
    pub fn stop(&self) -> &AtomicBool {
        &self.stop
    }

    /// The copy of a Python controller that the call's last run was built with.
    pub fn take_ran(&self) -> Option<Py<PyAny>> {
        self.ran.lock().unwrap_or_else(|p| p.into_inner()).take()
    }

    /// How the call runs many runs: in parallel on all cores, stopped by [`Self::stop`].
    pub fn parallel(&self) -> armlab::experiment::Parallel<'_> {
        armlab::experiment::Parallel {
            stop: Some(&self.stop),
            ..armlab::experiment::Parallel::default()
        }
    }
}

/// A Python controller in the loop, for an arm of any supported number of links.
pub(crate) struct PyController {
    pub(crate) obj: Py<PyAny>,
    pub(crate) name: &'static str,
    pub(crate) model: Py<Model>,
    shared: std::sync::Arc<Shared>,
    pub(crate) failure: Option<String>,
    /// The table in effect on its run's scenario (its `params`), if it has one.
    pub(crate) params: Option<toml::Table>,
    /// Its number among the runs of its call (`obs.arm` of a batched call).
    pub(crate) arm: u64,
}

impl PyController {
    /// One call of `control(obs)`, its result read as a command; an error is a
    /// `ControllerError` naming the controller and the instant.
    fn call<const N: usize>(
        &self,
        py: Python<'_>,
        s: &Sensed<N>,
        d: &Desired<N>,
    ) -> PyResult<Command<N>> {
        let what = At {
            name: self.name,
            t_s: s.t_s,
        };
        let obs = Obs::new(s, d, self.model.clone_ref(py));
        let out = self
            .obj
            .bind(py)
            .call_method1("control", (obs,))
            .map_err(|e| {
                let msg = format!("{what} raised {}", e);
                controller_error(py, msg, self.name, Some(s.t_s), Some(e))
            })?;
        command::<N>(&out, what).map_err(|e| {
            let msg = e.value(py).to_string();
            controller_error(py, msg, self.name, Some(s.t_s), None)
        })
    }
}

/// Which call of `control()` a message is about: "controller `NAME` at t = T s: control()",
/// written only when a message is made, never in the loop.
#[derive(Clone, Copy)]
pub(crate) struct At<'a> {
    pub(crate) name: &'a str,
    pub(crate) t_s: f64,
}

impl std::fmt::Display for At<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "controller `{}` at t = {} s: control()",
            self.name, self.t_s
        )
    }
}

/// A message's subject: what `control()` returned, or one key of the dict it returned.
struct Returned<'a>(At<'a>, Option<&'a str>);

impl std::fmt::Display for Returned<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.1 {
            None => write!(f, "{} returned", self.0),
            Some(k) => write!(f, "{}[\"{k}\"]", self.0),
        }
    }
}

/// The keys of a dict that `control()` may return: `tau` and what a built-in's command also
/// carries (the logs' U, F, Φ, v, the damped-inverse flag, Σ|w| of what it adapts, and its
/// named extra signals, `{name: number}`, as `Command::with_signal` sets them).
pub(crate) const COMMAND_KEYS: [&str; 8] =
    ["tau", "u", "f", "phi", "v", "singular", "param_l1", "extra"];

/// What `control()` returned as a command: an array is the torque alone; a dict has `tau` and
/// any of the other [`COMMAND_KEYS`] (missing ones are zero, as for a built-in that has none).
fn command<const N: usize>(out: &Bound<'_, PyAny>, what: At<'_>) -> PyResult<Command<N>> {
    let converted;
    let dict = match out.cast::<PyDict>() {
        Ok(d) => d,
        Err(_) if is_mapping(out)? => {
            converted = out
                .py()
                .get_type::<PyDict>()
                .call1((out,))?
                .cast_into::<PyDict>()?;
            &converted
        }
        Err(_) => return Ok(Command::torque(vec_arg(out, Returned(what, None))?)),
    };
    for k in dict.keys() {
        let k = k.str()?.to_string();
        if !COMMAND_KEYS.contains(&k.as_str()) {
            return Err(PyValueError::new_err(format!(
                "{what} returned a dict with the key `{k}`; expected `tau` and any of u, f, phi, v, \
                 singular, param_l1, extra"
            )));
        }
    }
    let part = |k: &str| -> PyResult<Option<VecN<N>>> {
        dict.get_item(k)?
            .map(|v| vec_arg(&v, Returned(what, Some(k))))
            .transpose()
    };
    let tau = part("tau")?
        .ok_or_else(|| PyValueError::new_err(format!("{what} returned a dict without `tau`")))?;
    let zero = |k: &str| part(k).map(|v| v.unwrap_or_else(VecN::zeros));
    let param_l1 = match dict.get_item("param_l1")? {
        Some(v)
            if v.is_instance_of::<pyo3::types::PyBool>()
                || v.is_instance_of::<pyo3::types::PyString>() =>
        {
            return Err(PyValueError::new_err(format!(
                "{what}[\"param_l1\"]: expected a number (Σ|w|), got {}",
                type_name(&v)
            )));
        }
        Some(v) => v.extract::<f64>().map_err(|_| {
            PyValueError::new_err(format!(
                "{what}[\"param_l1\"]: expected a number (Σ|w|), got {}",
                type_name(&v)
            ))
        })?,
        None => 0.0,
    };
    if param_l1 < 0.0 {
        return Err(PyValueError::new_err(format!(
            "{what}[\"param_l1\"]: expected Σ|w| ≥ 0, got {param_l1}"
        )));
    }
    let singular = match dict.get_item("singular")? {
        Some(v) => v
            .extract::<bool>()
            .map_err(|_| PyValueError::new_err(format!("{what}[\"singular\"]: expected a bool")))?,
        None => false,
    };
    // A NaN or infinity anywhere in the command is the runner's to find: the run diverges at
    // this instant, as a built-in's does.
    Ok(Command {
        tau,
        u: zero("u")?,
        f: zero("f")?,
        phi: zero("phi")?,
        v: zero("v")?,
        singular,
        param_l1,
        extra: match dict.get_item("extra")? {
            Some(e) => {
                let mut s = Signals::NONE;
                each_signal(&e, &Key(&what, "extra"), |name, v, at| {
                    s.set(name, real(v, at)?);
                    Ok(())
                })?;
                s
            }
            None => Signals::NONE,
        },
    })
}

/// `what[\"key\"]` in a message, written only when a message is made (never in the loop).
pub(crate) struct Key<'a>(pub(crate) &'a dyn std::fmt::Display, pub(crate) &'a str);

impl std::fmt::Display for Key<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}[\"{}\"]", self.0, self.1)
    }
}

/// Each named extra signal of `extra` (what `control()` or `control_batch()` returned under
/// `"extra"`), in the mapping's order: `f(name, value, what)`. The mapping must hold at most
/// `armlab::control::MAX_SIGNALS` names of 1 to [`MAX_SIGNAL_NAME`] ASCII letters, digits and
/// `_`; `f` reads the value (a number for one arm, an array of n for a batch).
pub(crate) fn each_signal(
    extra: &Bound<'_, PyAny>,
    what: &dyn std::fmt::Display,
    mut f: impl FnMut(&'static str, &Bound<'_, PyAny>, &dyn std::fmt::Display) -> PyResult<()>,
) -> PyResult<()> {
    if !is_mapping(extra)? {
        return Err(PyValueError::new_err(format!(
            "{what}: expected a dict of name: value, got {}",
            type_name(extra)
        )));
    }
    let items = extra.call_method0("items")?;
    for (i, item) in items.try_iter()?.enumerate() {
        let (k, v): (Bound<'_, PyAny>, Bound<'_, PyAny>) = item?.extract()?;
        let name = signal_name(&k, what)?;
        if i == armlab::control::MAX_SIGNALS {
            return Err(PyValueError::new_err(format!(
                "{what}: expected at most {} extra signals, got more (`{name}` is one too many)",
                armlab::control::MAX_SIGNALS
            )));
        }
        f(name, &v, &Key(what, name))?;
    }
    Ok(())
}

/// Longest extra signal name, in bytes (names are stored once for the life of the process).
pub(crate) const MAX_SIGNAL_NAME: usize = 64;

/// A signal name of an `extra` dict, checked and stored once.
fn signal_name(k: &Bound<'_, PyAny>, what: &dyn std::fmt::Display) -> PyResult<&'static str> {
    let s = k.cast::<pyo3::types::PyString>().map_err(|_| {
        PyValueError::new_err(format!(
            "{what}: a signal's name must be a str, got {}",
            type_name(k)
        ))
    })?;
    let name = s.to_cow()?;
    let name: &str = &name;
    if !Signals::valid_name(name) || name.len() > MAX_SIGNAL_NAME {
        return Err(PyValueError::new_err(format!(
            "{what}: the signal name {:?} is not 1 to {MAX_SIGNAL_NAME} ASCII letters, digits and `_`",
            armlab::text::clip(name)
        )));
    }
    Ok(armlab::control::ControllerId::intern(name).name())
}

/// A real number (not a bool, a str or a complex) for `what`.
pub(crate) fn real(v: &Bound<'_, PyAny>, what: &dyn std::fmt::Display) -> PyResult<f64> {
    let refused = v.is_instance_of::<pyo3::types::PyBool>()
        || v.is_instance_of::<pyo3::types::PyString>()
        || v.is_instance_of::<pyo3::types::PyComplex>();
    match v.extract::<f64>() {
        Ok(x) if !refused => Ok(x),
        _ => Err(PyValueError::new_err(format!(
            "{what}: expected a number, got {}",
            type_name(v)
        ))),
    }
}

impl<const N: usize> Controller<N> for PyController {
    fn control(&mut self, s: &Sensed<N>, d: &Desired<N>) -> Command<N> {
        let out = Python::attach(|py| {
            self.call(py, s, d).map_err(|e| {
                let msg = e.value(py).str().map(|m| m.to_string());
                (e, msg.unwrap_or_default())
            })
        });
        match out {
            Ok(cmd) => cmd,
            Err((e, message)) => {
                self.failure = Some(message);
                self.shared.fail(e);
                Command::torque(VecN::repeat(f64::NAN))
            }
        }
    }

    fn failure(&mut self) -> Option<String> {
        self.failure.take()
    }

    fn as_any(&mut self) -> Option<&mut dyn std::any::Any> {
        Some(self)
    }
}

/// `collections.abc.Mapping`, looked up once.
static MAPPING: PyOnceLock<Py<PyType>> = PyOnceLock::new();

/// Whether `v` is a mapping (a read-only `MappingProxyType`, say) other than a dict.
pub(crate) fn is_mapping(v: &Bound<'_, PyAny>) -> PyResult<bool> {
    let py = v.py();
    let m = MAPPING.get_or_try_init(py, || {
        py.import("collections.abc")?
            .getattr("Mapping")?
            .cast_into::<PyType>()
            .map(Bound::unbind)
            .map_err(PyErr::from)
    })?;
    v.is_instance(m.bind(py))
}

/// How a Python controller is made for each run, for an arm of any supported size.
struct PyBuild {
    /// The object the user gave, never changed: each run gets a deep copy.
    source: Py<PyAny>,
    shared: std::sync::Arc<Shared>,
    /// Its own scenario table, if it has `params`.
    table: Option<TableSpec>,
    name: String,
}

impl PyBuild {
    /// The object for one run: a deep copy of the user's, its `params` set to the table in
    /// effect on `sc`, reset. Every error is a `ControllerError` naming the controller.
    fn object(&self, py: Python<'_>, sc: &Scenario) -> PyResult<Py<PyAny>> {
        let name = self.name.as_str();
        let fail = |step: &str, e: PyErr| {
            let msg = format!("controller `{name}`: {step} raised {e}");
            controller_error(py, msg, name, None, Some(e))
        };
        let obj = py
            .import("copy")?
            .call_method1("deepcopy", (self.source.bind(py),))
            .map_err(|e| {
                fail(
                    "copy.deepcopy(controller) (armlab runs a copy of each controller, so that \
                     it never changes yours; give its class a __deepcopy__ if it holds what \
                     cannot be copied)",
                    e,
                )
            })?;
        if let Some(t) = &self.table {
            let params = table_to_py(py, &t.effective(sc))?;
            obj.setattr("params", params)
                .map_err(|e| fail("setting `params` on its copy", e))?;
        }
        if obj.hasattr("reset")? {
            obj.call_method0("reset").map_err(|e| fail("reset()", e))?;
        }
        Ok(obj.unbind())
    }
}

impl BuildAnyLinks for PyBuild {
    fn build<const N: usize>(&self, sc: &Scenario) -> armlab::Result<Built<N>> {
        Python::attach(|py| {
            let obj = self.object(py, sc).map_err(|e| {
                let msg = e.value(py).str().map(|m| m.to_string()).unwrap_or_default();
                self.shared.fail(e);
                armlab::Error::input(msg)
            })?;
            *self.shared.ran.lock().unwrap_or_else(|p| p.into_inner()) = Some(obj.clone_ref(py));
            let model = Py::new(py, Model::new(sc.nominal_arm::<N>(), sc.singularity()))
                .map_err(|e| armlab::Error::input(e.to_string()))?;
            let id = armlab::control::ControllerId::intern(&self.name);
            Ok(Box::new(PyController {
                obj,
                name: id.name(),
                model,
                shared: self.shared.clone(),
                failure: None,
                params: self.table.as_ref().map(|t| t.effective(sc)),
                arm: self.shared.next_arm(),
            }) as Built<N>)
        })
    }
}

/// An optional attribute of a controller: `None` when it is absent (an `AttributeError`) or
/// `None`; any other exception its getter raises is a `ControllerError` naming `name`.
fn optional<'py>(
    obj: &Bound<'py, PyAny>,
    attr: &str,
    name: &str,
) -> PyResult<Option<Bound<'py, PyAny>>> {
    let py = obj.py();
    match obj.getattr(attr) {
        Ok(v) if v.is_none() => Ok(None),
        Ok(v) => Ok(Some(v)),
        Err(e) if e.is_instance_of::<PyAttributeError>(py) => Ok(None),
        Err(e) => Err(controller_error(
            py,
            format!("controller `{name}`: reading its `{attr}` raised {e}"),
            name,
            None,
            Some(e),
        )),
    }
}

/// A `ControllerError` about how controller `name` is defined.
fn badly_defined(py: Python<'_>, name: &str, what: impl std::fmt::Display) -> PyErr {
    controller_error(py, format!("controller `{name}`: {what}"), name, None, None)
}

/// The number at a dotted key of a table, if there is one.
fn number_at(t: &toml::Table, key: &str) -> Option<f64> {
    let mut parts = key.split('.');
    let mut v = t.get(parts.next()?)?;
    for p in parts {
        v = v.as_table()?.get(p)?;
    }
    v.as_float().or_else(|| v.as_integer().map(|i| i as f64))
}

/// Making specs of Python controllers.
pub struct PySpec;

impl PySpec {
    /// The name of a Python controller object (its `name`), with what is wrong with it if it is
    /// not one.
    pub fn name(obj: &Bound<'_, PyAny>) -> PyResult<String> {
        let py = obj.py();
        let shown = || obj.repr().map(|r| r.to_string()).unwrap_or_default();
        match obj.getattr("control") {
            Ok(c) if c.is_callable() => {}
            Ok(_) | Err(_) => {
                return Err(PyTypeError::new_err(format!(
                    "a controller is a built-in's name or an object with control(obs) and a name; got {}",
                    shown()
                )));
            }
        }
        let value = match obj.getattr("name") {
            Ok(v) => v,
            Err(e) if e.is_instance_of::<PyAttributeError>(py) => {
                return Err(PyTypeError::new_err(format!(
                    "the controller {} has no `name` attribute",
                    shown()
                )));
            }
            Err(e) => {
                let msg = format!("the controller {}: reading its `name` raised {e}", shown());
                return Err(controller_error(py, msg, "", None, Some(e)));
            }
        };
        value.extract().map_err(|_| {
            PyTypeError::new_err(format!(
                "the controller {}: `name` must be a string, got {}",
                shown(),
                type_name(&value)
            ))
        })
    }

    /// The spec of a Python controller object, its runs recorded in `shared`.
    pub fn spec(
        obj: &Bound<'_, PyAny>,
        shared: &std::sync::Arc<Shared>,
    ) -> PyResult<ControllerSpec> {
        let py = obj.py();
        let name = Self::name(obj)?;
        let description: String = match optional(obj, "description", &name)? {
            Some(d) => d
                .extract()
                .map_err(|_| badly_defined(py, &name, "description must be a string"))?,
            None => format!("Python controller {}", obj.get_type().qualname()?),
        };
        let params = match optional(obj, "params", &name)? {
            Some(p) => {
                let d = p
                    .cast::<PyDict>()
                    .map_err(|_| badly_defined(py, &name, "params must be a dict"))?;
                Some(
                    to_table(d, &format!("controller.{name}"))
                        .map_err(|e| badly_defined(py, &name, e.value(py)))?,
                )
            }
            None => None,
        };
        let rate = match optional(obj, "rate", &name)? {
            Some(r) => {
                let (key, symbol, lo, hi): (String, String, f64, f64) =
                    r.extract().map_err(|_| {
                        badly_defined(
                            py,
                            &name,
                            "rate must be (key, symbol, lo, hi), a key of params",
                        )
                    })?;
                let rate = RateSpec::new(&[key.as_str()], &symbol, lo, hi);
                rate.check(&name)
                    .map_err(|m| controller_error(py, m, &name, None, None))?;
                match params.as_ref().and_then(|t| number_at(t, &key)) {
                    Some(_) => Some(rate),
                    None => {
                        return Err(badly_defined(
                            py,
                            &name,
                            format!(
                                "rate: its key `{key}` must be a number of params (params has {})",
                                params
                                    .as_ref()
                                    .map(|t| t.keys().cloned().collect::<Vec<_>>().join(", "))
                                    .filter(|k| !k.is_empty())
                                    .unwrap_or_else(|| "no keys".into())
                            ),
                        ));
                    }
                }
            }
            None => None,
        };
        let phi_unit: Option<String> = match optional(obj, "phi_unit", &name)? {
            Some(u) => Some(
                u.extract()
                    .map_err(|_| badly_defined(py, &name, "phi_unit must be a string"))?,
            ),
            None => None,
        };
        let table = params.map(|p| TableSpec::typed_by_defaults(&name, p));
        let build = PyBuild {
            source: obj.clone().unbind(),
            shared: shared.clone(),
            table: table.clone(),
            name: name.clone(),
        };
        let mut spec = ControllerSpec::any_links(&name, description, build);
        if let Some(t) = table {
            spec = spec.with_table(t);
        }
        if let Some(r) = rate {
            spec = spec.with_rate(r);
        }
        if let Some(u) = phi_unit {
            spec = spec.with_phi_unit(u);
        }
        if let Some(cb) = optional(obj, "control_batch", &name)? {
            if !cb.is_callable() {
                return Err(badly_defined(py, &name, "control_batch must be a method"));
            }
            let name = spec.name();
            spec = spec.with_batch(crate::batched::PyBatchBuild {
                source: obj.clone().unbind(),
                shared: shared.clone(),
                name,
            });
        }
        Ok(spec)
    }
}
