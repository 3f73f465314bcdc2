//! The class `armlab.gym`'s environments step: [`VecEnv`], the arms of a scenario over one
//! rapier world per thread ([`crate::env`] holds the stepping), with the arrays it writes.

use crate::env::{Buffers, MAX_ENVS, MAX_THREADS, Many, obs_len};
use crate::model::on_links;
use armlab::links::{Family, OneOf};
use numpy::{PyArray1, PyArray2, PyReadonlyArray1};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyList;

/// The family of [`Many`]s: `Many<N>`.
struct Manys;
impl Family for Manys {
    type Of<const N: usize> = Many<N>;
}

/// A [`Many`] of one of the supported numbers of links.
type AnyMany = OneOf<Manys>;

/// A bool array argument of `n` flags, or none.
fn flags(v: Option<PyReadonlyArray1<'_, bool>>) -> PyResult<Option<Vec<bool>>> {
    Ok(v.map(|a| a.as_array().iter().copied().collect()))
}

/// Arms of a scenario, each its own episode, in one rapier world per thread: what both of
/// `armlab.gym`'s environments step (`ArmEnv` is one arm in one world).
#[pyclass(module = "armlab._native")]
pub struct VecEnv {
    inner: AnyMany,
    buf: Buffers,
}

#[pymethods]
impl VecEnv {
    /// `num_envs` arms of `scenario`, spread over `threads` rapier worlds stepped in parallel
    /// (0: one per core, at most one per arm).
    #[new]
    #[pyo3(signature = (scenario, num_envs, threads=0))]
    fn new(
        py: Python<'_>,
        scenario: &crate::Scenario,
        num_envs: usize,
        threads: usize,
    ) -> PyResult<Self> {
        if !(1..=MAX_ENVS).contains(&num_envs) {
            return Err(PyValueError::new_err(format!(
                "num_envs: expected 1 to {MAX_ENVS} arms, got {num_envs}"
            )));
        }
        if threads > MAX_THREADS {
            return Err(PyValueError::new_err(format!(
                "threads: expected 0 (one world per core) to {MAX_THREADS}, got {threads}"
            )));
        }
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        let lanes = if threads == 0 { cores } else { threads }.min(num_envs);
        let sc = &scenario.sc;
        Ok(Self {
            inner: armlab::with_links!(sc.links(), |N| AnyMany::new::<N>(Many::<N>::new(
                sc, num_envs, lanes
            ))),
            buf: Buffers::new(py, num_envs, obs_len(sc.links())),
        })
    }

    /// The number of arms.
    #[getter]
    fn num_envs(&self) -> usize {
        on_links!(&self.inner, |m| m.at.len())
    }

    /// The number of rapier worlds (threads) the arms are spread over.
    #[getter]
    fn worlds(&self) -> usize {
        on_links!(&self.inner, |m| m.worlds.len())
    }

    /// The torque of an action of 1 at each joint, in N·m (`action_scale_nm`).
    #[getter]
    fn action_scale_nm<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        on_links!(&self.inner, |m| crate::model::vec(py, &m.scale))
    }

    /// Start the episodes of the arms `mask` selects (every arm when it is None), arm i seeded
    /// with `seeds[i]`: the observations of every arm, (num_envs, 5N) (the buffer itself).
    #[pyo3(signature = (seeds, mask=None))]
    fn reset<'py>(
        &mut self,
        py: Python<'py>,
        seeds: Vec<u64>,
        mask: Option<PyReadonlyArray1<'py, bool>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let mask = flags(mask)?;
        let buf = &self.buf;
        on_links!(&mut self.inner, |m| m.reset(
            py,
            buf,
            &seeds,
            mask.as_deref()
        ))?;
        Ok(self.buf.obs.bind(py).clone())
    }

    /// One control period for every arm whose episode is running, under `actions` (n, N),
    /// each in [−1, 1] of its joint's range (clipped there); the arms `reset` selects are not
    /// stepped but start new episodes after the others' steps, arm i seeded with `seeds[i]`
    /// (next-step autoreset). The buffers (obs (n, 5N), rewards (n,), terminated (n,),
    /// truncated (n,), t (n,), e_norm (n,), stepped (n,)) and the list of (arm, why) of the arms
    /// that diverged. An arm not stepped has its observation (a new episode's, if it restarted),
    /// reward 0, neither flag, e_norm NaN.
    #[pyo3(signature = (actions, reset=None, seeds=None))]
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
        reset: Option<PyReadonlyArray1<'py, bool>>,
        seeds: Option<Vec<u64>>,
    ) -> PyResult<Bound<'py, pyo3::types::PyTuple>> {
        let reset = flags(reset)?;
        let restart = match (&reset, &seeds) {
            (Some(m), Some(s)) => Some((m.as_slice(), s.as_slice())),
            (None, None) => None,
            _ => {
                return Err(PyValueError::new_err(
                    "reset and seeds: give both or neither",
                ));
            }
        };
        let buf = &self.buf;
        let diverged = on_links!(&mut self.inner, |m| m.step(py, buf, actions, restart))?;
        let b = &self.buf;
        let diverged = PyList::new(py, diverged)?;
        pyo3::types::PyTuple::new(
            py,
            [
                b.obs.bind(py).clone().into_any(),
                b.reward.bind(py).clone().into_any(),
                b.terminated.bind(py).clone().into_any(),
                b.truncated.bind(py).clone().into_any(),
                b.t.bind(py).clone().into_any(),
                b.e_norm.bind(py).clone().into_any(),
                b.stepped.bind(py).clone().into_any(),
                diverged.into_any(),
            ],
        )
    }

    /// Joint angles of arm `i`'s true plant now, in rad (for drawing).
    fn true_q<'py>(&mut self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        on_links!(&mut self.inner, |m| m.true_q(py, i))
    }

    /// Arm `i`'s episode's `[randomize]` draws (key → value; empty without `[randomize]`).
    fn draws<'py>(&self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        on_links!(&self.inner, |m| m.draws(py, i))
    }

    /// True when the scenario has a `[randomize]` table.
    #[getter]
    fn randomized(&self) -> bool {
        on_links!(&self.inner, |m| !m.sc.randomize.is_empty())
    }
}
