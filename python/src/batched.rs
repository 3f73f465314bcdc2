//! A Python controller's batched form: `control_batch(obs)`, called once per control instant
//! for all the arms of a batched world whose instants open together, through the library's
//! hook for batched controllers ([`armlab::registry::batch`]).
//!
//! `obs` is a [`BatchObs`]: the per-arm values of an [`crate::controller::Obs`] stacked along a
//! first axis of n arms (`t` (n,), `q` (n, N), …), each arm's `params` gathered key by key
//! (numbers as arrays of n), `arm` (each run's number in the call) and `model`, whose functions
//! take and give stacks of n (each arm's own nominal model: the arms of a world may come from
//! different scenarios). It returns (n, N) torques, or a mapping of (n, N) arrays `tau`, `u`,
//! `f`, `phi`, `v`, (n,) `singular` and `param_l1`: checked as a lone command is.
//!
//! It is called on a copy of the controller kept by the batched world (made once per world);
//! whatever is per run comes in `obs`. Every arm's own copy is still made, its `params` set and
//! its `reset()` called, as for a lone run, and its own `control` is what `run` calls.

use crate::controller::{COMMAND_KEYS, PyController, Shared, is_mapping};
use crate::convert::{real_array, to_py};
use crate::errors::controller_error;
use armlab::arm::{Arm, Singularity, VecN};
use armlab::control::Command;
use armlab::links::{Family, OneOf};
use armlab::registry::{BatchAnyLinks, BatchArm, BatchControl};
use numpy::ndarray::{Array1, Array2, Array3};
use numpy::{IntoPyArray, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};
use std::sync::Arc;

/// How a Python controller's batched form is made for a world.
pub struct PyBatchBuild {
    /// The user's object, never changed.
    pub source: Py<PyAny>,
    /// The call's shared state.
    pub shared: Arc<Shared>,
    /// The controller's name.
    pub name: &'static str,
}

impl BatchAnyLinks for PyBatchBuild {
    fn start<const N: usize>(&self) -> Box<dyn BatchControl<N>> {
        let source = Python::attach(|py| self.source.clone_ref(py));
        Box::new(PyBatch::<N> {
            source,
            copy: None,
            shared: self.shared.clone(),
            name: self.name,
        })
    }
}

/// A batched world's form of one Python controller.
struct PyBatch<const N: usize> {
    source: Py<PyAny>,
    /// The world's copy of the controller, made on first use.
    copy: Option<Py<PyAny>>,
    shared: Arc<Shared>,
    name: &'static str,
}

/// An arm's Python controller in a batched call.
fn py_controller<'a, const N: usize>(arm: &'a mut BatchArm<'_, N>) -> &'a mut PyController {
    arm.controller
        .as_any()
        .and_then(|a| a.downcast_mut::<PyController>())
        .expect("a Python controller's spec builds Python controllers")
}

/// A model's arm of N links.
fn arm_of<const N: usize>(c: &PyController, py: Python<'_>) -> Arm<N> {
    *c.model
        .bind(py)
        .get()
        .arm
        .get::<N>()
        .expect("the model of the run's arm")
}

impl<const N: usize> BatchControl<N> for PyBatch<N> {
    fn control_batch(&mut self, arms: &mut [BatchArm<'_, N>]) {
        let result = Python::attach(|py| -> PyResult<Vec<Command<N>>> {
            let copy = match &self.copy {
                Some(c) => c.clone_ref(py),
                None => {
                    let c = py
                        .import("copy")?
                        .call_method1("deepcopy", (self.source.bind(py),))?
                        .unbind();
                    self.copy = Some(c.clone_ref(py));
                    c
                }
            };
            let t0 = arms.first().map_or(0.0, |a| a.sensed.t_s);
            let obs = BatchObs::new::<N>(py, arms)?;
            let out = copy
                .bind(py)
                .call_method1("control_batch", (obs,))
                .map_err(|e| {
                    let msg = format!(
                        "controller `{}` at t = {t0} s: control_batch() raised {e}",
                        self.name
                    );
                    controller_error(py, msg, self.name, Some(t0), Some(e))
                })?;
            let what = format!("controller `{}` at t = {t0} s", self.name);
            commands::<N>(&out, arms.len(), &what).map_err(|e| {
                let msg = e.value(py).to_string();
                controller_error(py, msg, self.name, Some(t0), None)
            })
        });
        match result {
            Ok(cmds) => {
                for (a, c) in arms.iter_mut().zip(cmds) {
                    a.command = c;
                }
            }
            Err(e) => {
                let message = Python::attach(|py| e.value(py).to_string());
                for a in arms.iter_mut() {
                    py_controller(a).failure = Some(message.clone());
                    a.command = Command::torque(VecN::repeat(f64::NAN));
                }
                self.shared.fail(e);
            }
        }
    }
}

/// What `control_batch` is given: n arms' observations stacked.
#[pyclass(module = "armlab._native", frozen, get_all)]
pub struct BatchObs {
    /// The number of arms, n.
    n: usize,
    /// Each arm's run's number in the call: (n,).
    arm: Py<PyAny>,
    /// Time of each arm's instant, in s: (n,).
    t: Py<PyAny>,
    /// Sensed joint angles, in rad: (n, N).
    q: Py<PyAny>,
    /// Sensed joint rates, in rad/s: (n, N).
    qd: Py<PyAny>,
    /// Task position from the sensed joints (each arm's model), in m: (n, N).
    x: Py<PyAny>,
    /// Task rate J q̇ from the sensed joints, in m/s: (n, N).
    xd: Py<PyAny>,
    /// Desired task position, in m: (n, N).
    x_des: Py<PyAny>,
    /// Desired task velocity, in m/s: (n, N).
    xd_des: Py<PyAny>,
    /// Desired task acceleration, in m/s²: (n, N).
    xdd_des: Py<PyAny>,
    /// True for an arm whose actuators clipped the last period's torque: (n,).
    saturated: Py<PyAny>,
    /// Each key of the arms' `params`: numbers as an array of n, anything else a list of n.
    params: Py<PyAny>,
    /// Each arm's nominal model, as functions of stacks of n.
    model: Py<BatchModel>,
}

impl BatchObs {
    fn new<const N: usize>(py: Python<'_>, arms: &mut [BatchArm<'_, N>]) -> PyResult<Self> {
        let n = arms.len();
        let models: Vec<Arm<N>> = arms
            .iter_mut()
            .map(|a| arm_of::<N>(py_controller(a), py))
            .collect();
        let sing = py_controller(&mut arms[0]).model.bind(py).get().sing;
        let rows = |f: &dyn Fn(usize) -> VecN<N>| {
            Array2::from_shape_fn((n, N), |(i, j)| f(i)[j])
                .into_pyarray(py)
                .into_any()
                .unbind()
        };
        let sensed: Vec<_> = arms.iter().map(|a| (a.sensed, a.desired)).collect();
        let params = gather_params(py, arms)?;
        let ids: Vec<u64> = arms.iter_mut().map(|a| py_controller(a).arm).collect();
        Ok(Self {
            n,
            arm: Array1::from(ids).into_pyarray(py).into_any().unbind(),
            t: Array1::from_iter(sensed.iter().map(|s| s.0.t_s))
                .into_pyarray(py)
                .into_any()
                .unbind(),
            q: rows(&|i| sensed[i].0.q),
            qd: rows(&|i| sensed[i].0.qd),
            x: rows(&|i| models[i].task_position(&sensed[i].0.q)),
            xd: rows(&|i| models[i].jacobian(&sensed[i].0.q) * sensed[i].0.qd),
            x_des: rows(&|i| sensed[i].1.x),
            xd_des: rows(&|i| sensed[i].1.xd),
            xdd_des: rows(&|i| sensed[i].1.xdd),
            saturated: Array1::from_iter(sensed.iter().map(|s| s.0.saturated))
                .into_pyarray(py)
                .into_any()
                .unbind(),
            params,
            model: Py::new(
                py,
                BatchModel {
                    arms: OneOf::new::<N>(models),
                    sing,
                },
            )?,
        })
    }
}

#[pymethods]
impl BatchObs {
    fn __repr__(&self) -> String {
        format!("BatchObs({} arms)", self.n)
    }
}

/// The arms' `params`, key by key: numbers (and booleans) as an array of n, anything else a list.
fn gather_params<const N: usize>(
    py: Python<'_>,
    arms: &mut [BatchArm<'_, N>],
) -> PyResult<Py<PyAny>> {
    let tables: Vec<Option<toml::Table>> = arms
        .iter_mut()
        .map(|a| py_controller(a).params.clone())
        .collect();
    let d = PyDict::new(py);
    let Some(Some(first)) = tables.first() else {
        return Ok(d.into_any().unbind());
    };
    for key in first.keys() {
        let values: Vec<Option<&toml::Value>> = tables
            .iter()
            .map(|t| t.as_ref().and_then(|t| t.get(key)))
            .collect();
        let numbers: Option<Vec<f64>> = values
            .iter()
            .map(|v| v.and_then(|v| v.as_float().or_else(|| v.as_integer().map(|i| i as f64))))
            .collect();
        let ints = values.iter().all(|v| v.is_some_and(|v| v.is_integer()));
        let bools: Option<Vec<bool>> = values.iter().map(|v| v.and_then(|v| v.as_bool())).collect();
        if let Some(b) = bools {
            d.set_item(key, Array1::from(b).into_pyarray(py))?;
        } else if ints {
            let i: Vec<i64> = values
                .iter()
                .map(|v| v.and_then(|v| v.as_integer()).unwrap_or(0))
                .collect();
            d.set_item(key, Array1::from(i).into_pyarray(py))?;
        } else if let Some(x) = numbers {
            d.set_item(key, Array1::from(x).into_pyarray(py))?;
        } else {
            let l = PyList::empty(py);
            for v in &values {
                match v {
                    Some(v) => l.append(to_py(py, v)?)?,
                    None => l.append(py.None())?,
                }
            }
            d.set_item(key, l)?;
        }
    }
    Ok(d.into_any().unbind())
}

/// `NAME: control_batch()` or `NAME: control_batch()["KEY"]` in a message, written only when a
/// message is made (never at a control instant that goes well).
struct Returned<'a>(&'a str, &'a str);

impl std::fmt::Display for Returned<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self.1 {
            "" => write!(f, "{}: control_batch() returned", self.0),
            key => write!(f, "{}: control_batch()[\"{key}\"]", self.0),
        }
    }
}

/// `control_batch`'s result as n commands: (n, N) torques, or a mapping of stacked parts.
fn commands<const N: usize>(
    out: &Bound<'_, PyAny>,
    n: usize,
    what: &str,
) -> PyResult<Vec<Command<N>>> {
    let stacked = |v: &Bound<'_, PyAny>, key: &str| -> PyResult<Vec<VecN<N>>> {
        let shown = Returned(what, key);
        let a = real_array(v, &shown)?;
        if a.shape() != [n, N] {
            return Err(PyValueError::new_err(format!(
                "{shown}: expected an array of shape ({n}, {N}), got shape {:?}",
                a.shape()
            )));
        }
        let a = a.readonly();
        let a = a.as_array();
        Ok((0..n).map(|i| VecN::from_fn(|j, _| a[[i, j]])).collect())
    };
    let per_arm = |v: &Bound<'_, PyAny>, key: &str| -> PyResult<Vec<f64>> {
        let shown = Returned(what, key);
        let a = real_array(v, &shown)?;
        if a.shape() != [n] {
            return Err(PyValueError::new_err(format!(
                "{shown}: expected an array of shape ({n},), got shape {:?}",
                a.shape()
            )));
        }
        Ok(a.readonly().as_array().iter().copied().collect())
    };
    let dict = match out.cast::<PyDict>() {
        Ok(d) => d.clone(),
        Err(_) if is_mapping(out)? => out
            .py()
            .get_type::<PyDict>()
            .call1((out,))?
            .cast_into::<PyDict>()?,
        Err(_) => return Ok(stacked(out, "")?.into_iter().map(Command::torque).collect()),
    };
    for k in dict.keys() {
        let k = k.str()?.to_string();
        if !COMMAND_KEYS.contains(&k.as_str()) {
            return Err(PyValueError::new_err(format!(
                "{what}: control_batch() returned a mapping with the key `{k}`; expected `tau` and any of u, f, phi, v, singular, param_l1, extra"
            )));
        }
    }
    let part = |k: &str| -> PyResult<Option<Vec<VecN<N>>>> {
        dict.get_item(k)?.map(|v| stacked(&v, k)).transpose()
    };
    let tau = part("tau")?.ok_or_else(|| {
        PyValueError::new_err(format!(
            "{what}: control_batch() returned a mapping without `tau`"
        ))
    })?;
    let zeros = || vec![VecN::<N>::zeros(); n];
    let (u, f, phi, v) = (
        part("u")?.unwrap_or_else(zeros),
        part("f")?.unwrap_or_else(zeros),
        part("phi")?.unwrap_or_else(zeros),
        part("v")?.unwrap_or_else(zeros),
    );
    let l1 = match dict.get_item("param_l1")? {
        Some(x) => per_arm(&x, "param_l1")?,
        None => vec![0.0; n],
    };
    if let Some(bad) = l1.iter().find(|x| **x < 0.0) {
        return Err(PyValueError::new_err(format!(
            "{what}: control_batch()[\"param_l1\"]: expected Σ|w| ≥ 0, got {bad}"
        )));
    }
    let singular: Vec<bool> = match dict.get_item("singular")? {
        Some(x) => {
            let a = x
                .py()
                .import("numpy")?
                .call_method1("asarray", (x,))?
                .cast_into::<PyArrayDyn<bool>>()
                .map_err(|_| {
                    PyValueError::new_err(format!(
                        "{what}: control_batch()[\"singular\"]: expected an array of n bools"
                    ))
                })?;
            let s: Vec<bool> = a.readonly().as_array().iter().copied().collect();
            if s.len() != n {
                return Err(PyValueError::new_err(format!(
                    "{what}: control_batch()[\"singular\"]: expected {n} bools"
                )));
            }
            s
        }
        None => vec![false; n],
    };
    let mut extra = vec![armlab::control::Signals::NONE; n];
    if let Some(e) = dict.get_item("extra")? {
        let at = Returned(what, "extra");
        crate::controller::each_signal(&e, &at, |name, v, at| {
            let a = real_array(v, &at)?;
            if a.shape() != [n] {
                return Err(PyValueError::new_err(format!(
                    "{at}: expected an array of shape ({n},), got shape {:?}",
                    a.shape()
                )));
            }
            for (s, x) in extra.iter_mut().zip(a.readonly().as_array().iter()) {
                s.set(name, *x);
            }
            Ok(())
        })?;
    }
    Ok((0..n)
        .map(|i| Command {
            tau: tau[i],
            u: u[i],
            f: f[i],
            phi: phi[i],
            v: v[i],
            singular: singular[i],
            param_l1: l1[i],
            extra: extra[i],
        })
        .collect())
}

/// The family of stacks of arms: `Vec<Arm<N>>`.
struct ArmStacks;
impl Family for ArmStacks {
    type Of<const N: usize> = Vec<Arm<N>>;
}

/// The arms' nominal models, each a function of its own row of a stack of n.
#[pyclass(module = "armlab._native", frozen)]
pub struct BatchModel {
    arms: OneOf<ArmStacks>,
    sing: Singularity,
}

/// Rows of a (n, N) argument, one per arm.
fn rows_arg<const N: usize>(v: &Bound<'_, PyAny>, n: usize, what: &str) -> PyResult<Vec<VecN<N>>> {
    let a = real_array(v, &what)?;
    if a.shape() != [n, N] {
        return Err(PyValueError::new_err(format!(
            "{what}: expected an array of shape ({n}, {N}), got shape {:?}",
            a.shape()
        )));
    }
    let a = a.readonly();
    let a = a.as_array();
    Ok((0..n).map(|i| VecN::from_fn(|j, _| a[[i, j]])).collect())
}

/// A stack of n vectors as an (n, N) array.
fn stack_vec<'py, const N: usize>(py: Python<'py>, v: &[VecN<N>]) -> Bound<'py, PyAny> {
    Array2::from_shape_fn((v.len(), N), |(i, j)| v[i][j])
        .into_pyarray(py)
        .into_any()
}

/// A stack of n matrices as an (n, N, N) array.
fn stack_mat<'py, const N: usize>(
    py: Python<'py>,
    m: &[armlab::arm::MatN<N>],
) -> Bound<'py, PyAny> {
    Array3::from_shape_fn((m.len(), N, N), |(i, j, k)| m[i][(j, k)])
        .into_pyarray(py)
        .into_any()
}

#[pymethods]
#[allow(non_snake_case)]
impl BatchModel {
    /// The number of arms.
    #[getter]
    fn n(&self) -> usize {
        crate::model::on_links!(&self.arms, |a| a.len())
    }

    /// D(q) of eq. (2) for each arm: (n, N, N).
    fn D<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        crate::model::on_links!(&self.arms, |a| {
            let q = rows_arg(q, a.len(), "q")?;
            let m: Vec<_> = a
                .iter()
                .zip(&q)
                .map(|(arm, q)| arm.mass_matrix(q))
                .collect();
            Ok(stack_mat(py, &m))
        })
    }

    /// h(q, q̇) of eq. (2) for each arm: (n, N).
    fn h<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        crate::model::on_links!(&self.arms, |a| {
            let (q, qd) = (rows_arg(q, a.len(), "q")?, rows_arg(qd, a.len(), "qd")?);
            let v: Vec<_> = (0..a.len()).map(|i| a[i].bias(&q[i], &qd[i])).collect();
            Ok(stack_vec(py, &v))
        })
    }

    /// J(q) of eq. (1) for each arm: (n, N, N).
    fn J<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        crate::model::on_links!(&self.arms, |a| {
            let q = rows_arg(q, a.len(), "q")?;
            let m: Vec<_> = a.iter().zip(&q).map(|(arm, q)| arm.jacobian(q)).collect();
            Ok(stack_mat(py, &m))
        })
    }

    /// J̇(q, q̇) q̇ of eq. (1) for each arm: (n, N).
    fn Jdot_qd<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyAny>> {
        crate::model::on_links!(&self.arms, |a| {
            let (q, qd) = (rows_arg(q, a.len(), "q")?, rows_arg(qd, a.len(), "qd")?);
            let zero = VecN::zeros();
            let v: Vec<_> = (0..a.len())
                .map(|i| a[i].task_motion(&q[i], &qd[i], &zero).2)
                .collect();
            Ok(stack_vec(py, &v))
        })
    }

    /// X(q) of eq. (1) for each arm: (n, N).
    fn X<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        crate::model::on_links!(&self.arms, |a| {
            let q = rows_arg(q, a.len(), "q")?;
            let v: Vec<_> = a
                .iter()
                .zip(&q)
                .map(|(arm, q)| arm.task_position(q))
                .collect();
            Ok(stack_vec(py, &v))
        })
    }

    /// D*(q) and h*(q, q̇) of eq. (4) for each arm, as `Model.cartesian` gives them: (n, N, N)
    /// and (n, N).
    fn cartesian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyAny>)> {
        crate::model::on_links!(&self.arms, |a| {
            let (q, qd) = (rows_arg(q, a.len(), "q")?, rows_arg(qd, a.len(), "qd")?);
            let c: Vec<_> = (0..a.len())
                .map(|i| a[i].cartesian(&q[i], &qd[i], &self.sing))
                .collect();
            let d: Vec<_> = c.iter().map(|c| c.d_star).collect();
            let h: Vec<_> = c.iter().map(|c| c.h_star).collect();
            Ok((stack_mat(py, &d), stack_vec(py, &h)))
        })
    }

    fn __repr__(&self) -> String {
        format!("BatchModel({} arms)", self.n())
    }
}
