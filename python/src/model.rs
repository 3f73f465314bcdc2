//! The analytic arm model as Python sees it (`obs.model`): the same functions armlab's own
//! controllers call, with NumPy arrays in and out. Every array is of length N (joints, and the
//! task (x, y) for two links or (x, y, φ) for three), every matrix N×N.
//!
//! Python's classes cannot be generic, so a [`Model`] holds an [`AnyArm`], an arm of one of the
//! sizes armlab is compiled for (`armlab::links::OneOf`), and [`on_links!`] runs the same
//! generic code on whichever it is.

use armlab::arm::{Arm, MatN, Singularity, VecN};
use armlab::links::{Family, OneOf};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// The largest number of links armlab is compiled for (`armlab::scenario::SUPPORTED_LINKS`).
pub(crate) const MAX_LINKS: usize = armlab::links::MAX_LINKS;

/// An N-vector as a NumPy array.
pub(crate) fn vec<'py, const N: usize>(py: Python<'py>, v: &VecN<N>) -> Bound<'py, PyArray1<f64>> {
    PyArray1::from_slice(py, v.as_slice())
}

/// An N×N matrix as a NumPy array.
pub(crate) fn mat<'py, const N: usize>(py: Python<'py>, m: &MatN<N>) -> Bound<'py, PyAny> {
    Array2::from_shape_fn((N, N), |(i, j)| m[(i, j)])
        .into_pyarray(py)
        .into_any()
}

/// Read an N-vector argument (a NumPy array of any real dtype and strides, or any sequence of
/// real numbers); `what` names it in the error (written only then, so that a caller in the
/// control loop formats nothing).
pub(crate) fn vec_arg<const N: usize>(
    v: &Bound<'_, PyAny>,
    what: impl std::fmt::Display,
) -> PyResult<VecN<N>> {
    let values = crate::convert::reals_1d(v, &what)?;
    if values.len() != N {
        return Err(PyValueError::new_err(format!(
            "{what}: expected an array of shape ({N},), got shape ({},)",
            values.len()
        )));
    }
    Ok(VecN::from_column_slice(&values))
}

/// `$body` with `$a` bound to the value inside a `OneOf`, whichever its number of links.
pub(crate) use armlab::on_links;

/// The family of arms: `Arm<N>`.
pub(crate) struct Arms;
impl Family for Arms {
    type Of<const N: usize> = Arm<N>;
}

/// An arm of one of the supported numbers of links.
pub(crate) type AnyArm = OneOf<Arms>;

/// The arm's analytic model: D(q), h(q, q̇), J(q), J̇q̇ and X(q) (eqs. 1–2).
#[pyclass(module = "armlab._native", frozen)]
#[derive(Clone)]
pub struct Model {
    pub(crate) arm: AnyArm,
    pub(crate) sing: Singularity,
}

impl Model {
    /// The model of `arm`, with the scenario's singularity handling for D* and h*.
    pub(crate) fn new<const N: usize>(arm: Arm<N>, sing: Singularity) -> Self {
        Self {
            arm: AnyArm::new::<N>(arm),
            sing,
        }
    }
}

#[pymethods]
#[allow(non_snake_case)]
impl Model {
    /// The number of links N.
    #[getter]
    fn n(&self) -> usize {
        self.arm.links()
    }

    /// The link lengths, in m.
    #[getter]
    fn lengths_m<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let l: Vec<f64> = on_links!(&self.arm, |a| a.links.iter().map(|l| l.length_m).collect());
        PyArray1::from_vec(py, l)
    }

    /// The link masses, in kg.
    #[getter]
    fn masses_kg<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        let m: Vec<f64> = on_links!(&self.arm, |a| a.links.iter().map(|l| l.mass_kg).collect());
        PyArray1::from_vec(py, m)
    }

    /// The joint-space inertia matrix D(q) of eq. (2), N×N.
    fn D<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        on_links!(&self.arm, |a| Ok(mat(
            py,
            &a.mass_matrix(&vec_arg(q, "q")?)
        )))
    }

    /// The bias torque h(q, q̇) of eq. (2) (Coriolis, centrifugal and gravity), N.
    fn h<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        on_links!(&self.arm, |a| {
            let (q, qd) = (vec_arg(q, "q")?, vec_arg(qd, "qd")?);
            Ok(vec(py, &a.bias(&q, &qd)))
        })
    }

    /// The task Jacobian J(q) of eq. (1), with Ẋ = J q̇, N×N.
    fn J<'py>(&self, py: Python<'py>, q: &Bound<'py, PyAny>) -> PyResult<Bound<'py, PyAny>> {
        on_links!(&self.arm, |a| Ok(mat(py, &a.jacobian(&vec_arg(q, "q")?))))
    }

    /// J̇(q, q̇) q̇ of eq. (1), so that Ẍ = J q̈ + J̇ q̇, N.
    fn Jdot_qd<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        on_links!(&self.arm, |a| {
            let (q, qd) = (vec_arg(q, "q")?, vec_arg(qd, "qd")?);
            let zero = VecN::zeros();
            Ok(vec(py, &a.task_motion(&q, &qd, &zero).2))
        })
    }

    /// The task position X(q) of eq. (1), N.
    fn X<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        on_links!(&self.arm, |a| Ok(vec(
            py,
            &a.task_position(&vec_arg(q, "q")?)
        )))
    }

    /// The Cartesian inertia D*(q) and bias h*(q, q̇) of eq. (4), as armlab's controllers
    /// compute them (with the scenario's damped inverse near singular J).
    fn cartesian<'py>(
        &self,
        py: Python<'py>,
        q: &Bound<'py, PyAny>,
        qd: &Bound<'py, PyAny>,
    ) -> PyResult<(Bound<'py, PyAny>, Bound<'py, PyArray1<f64>>)> {
        on_links!(&self.arm, |a| {
            let (q, qd) = (vec_arg(q, "q")?, vec_arg(qd, "qd")?);
            let c = a.cartesian(&q, &qd, &self.sing);
            Ok((mat(py, &c.d_star), vec(py, &c.h_star)))
        })
    }

    /// A model cannot change: a copy is itself (so that a controller holding one can be copied
    /// for each run).
    fn __copy__(slf: Py<Self>) -> Py<Self> {
        slf
    }

    /// As `__copy__`.
    fn __deepcopy__(slf: Py<Self>, _memo: &Bound<'_, PyAny>) -> Py<Self> {
        slf
    }

    fn __repr__(&self) -> String {
        let (l, m): (Vec<String>, Vec<String>) = on_links!(&self.arm, |a| a
            .links
            .iter()
            .map(|l| (format!("{}", l.length_m), format!("{}", l.mass_kg)))
            .unzip());
        format!(
            "Model(lengths_m=[{}], masses_kg=[{}])",
            l.join(", "),
            m.join(", ")
        )
    }
}
