//! What a Python controller's `control(obs)` is given at each control instant: the sensed
//! and desired state, kept in fixed arrays, and the controller's nominal model. Arrays are made
//! only when read.

use crate::model::{MAX_LINKS, Model, on_links, vec};
use armlab::arm::{Arm, VecN};
use armlab::control::Sensed;
use armlab::trajectory::Desired;
use numpy::PyArray1;
use pyo3::prelude::*;

/// An N-vector in a fixed array of [`MAX_LINKS`].
fn fixed<const N: usize>(v: &VecN<N>) -> [f64; MAX_LINKS] {
    let mut a = [0.0; MAX_LINKS];
    a[..N].copy_from_slice(v.as_slice());
    a
}

/// Ẋ = J(q) q̇ on `arm`.
fn task_rate<const N: usize>(arm: &Arm<N>, q: &[f64], qd: &[f64]) -> VecN<N> {
    arm.jacobian(&VecN::from_column_slice(q)) * VecN::<N>::from_column_slice(qd)
}

/// What armlab hands a Python controller at each control instant.
#[pyclass(module = "armlab._native", frozen)]
pub struct Obs {
    n: usize,
    t_s: f64,
    q: [f64; MAX_LINKS],
    qd: [f64; MAX_LINKS],
    x_des: [f64; MAX_LINKS],
    xd_des: [f64; MAX_LINKS],
    xdd_des: [f64; MAX_LINKS],
    saturated: bool,
    model: Py<Model>,
}

impl Obs {
    /// The observation of an instant of an arm of N links.
    pub(crate) fn new<const N: usize>(s: &Sensed<N>, d: &Desired<N>, model: Py<Model>) -> Self {
        Self {
            n: N,
            t_s: s.t_s,
            q: fixed(&s.q),
            qd: fixed(&s.qd),
            x_des: fixed(&d.x),
            xd_des: fixed(&d.xd),
            xdd_des: fixed(&d.xdd),
            saturated: s.saturated,
            model,
        }
    }

    /// The first N values of `a` as a NumPy array.
    fn array<'py>(&self, py: Python<'py>, a: &[f64; MAX_LINKS]) -> Bound<'py, PyAny> {
        PyArray1::from_slice(py, &a[..self.n]).into_any()
    }
}

#[pymethods]
impl Obs {
    /// Time, in s.
    #[getter]
    fn t(&self) -> f64 {
        self.t_s
    }

    /// Sensed joint angles (after noise and delay), in rad, (N,).
    #[getter]
    fn q<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.array(py, &self.q)
    }

    /// Sensed joint rates, in rad/s, (N,).
    #[getter]
    fn qd<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.array(py, &self.qd)
    }

    /// Task position X from the sensed joints (the model's kinematics), in m, (N,).
    #[getter]
    fn x<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let q = &self.q[..self.n];
        on_links!(&self.model.get().arm, |a| vec(
            py,
            &a.task_position(&VecN::from_column_slice(q))
        )
        .into_any())
    }

    /// Task rate Ẋ = J q̇ from the sensed joints, in m/s, (N,).
    #[getter]
    fn xd<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        let (q, qd) = (&self.q[..self.n], &self.qd[..self.n]);
        on_links!(&self.model.get().arm, |a| vec(py, &task_rate(a, q, qd))
            .into_any())
    }

    /// Desired task position X_d, in m, (N,).
    #[getter]
    fn x_des<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.array(py, &self.x_des)
    }

    /// Desired task velocity Ẋ_d, in m/s, (N,).
    #[getter]
    fn xd_des<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.array(py, &self.xd_des)
    }

    /// Desired task acceleration Ẍ_d, in m/s², (N,).
    #[getter]
    fn xdd_des<'py>(&self, py: Python<'py>) -> Bound<'py, PyAny> {
        self.array(py, &self.xdd_des)
    }

    /// True when the actuators clipped the torque of the last period.
    #[getter]
    fn saturated(&self) -> bool {
        self.saturated
    }

    /// The controller's nominal (wrong) model.
    #[getter]
    fn model(&self, py: Python<'_>) -> Py<Model> {
        self.model.clone_ref(py)
    }

    fn __repr__(&self) -> String {
        format!(
            "Obs(t={}, q={:?}, qd={:?})",
            self.t_s,
            &self.q[..self.n],
            &self.qd[..self.n]
        )
    }
}
