//! The stepping behind `armlab.gym`: one episode is one run of the scenario, with the action
//! as the controller. Each step completes the control instant the last observation opened
//! (actuation through the scenario's delay and saturation, the divergence check), holds the
//! torque over the period's physics steps, and opens the next instant (its events, its sensing).
//!
//! [`Env`] is one arm in a rapier world of its own; [`VecEnv`] is many arms in one
//! [`RapierBatch`] world, stepped together. Every arm of a batch is bit-identical to the same arm
//! alone, so a `VecEnv` gives each of its arms exactly what an `Env` gives for the same actions.
//!
//! The observation is `[q, q̇, X_d, Ẋ_d, Ẍ_d]` (sensed joints, after noise and delay, and the
//! desired state), 5N values; the reward is −‖E‖² = −‖X_d − X‖² at the instant the step ends
//! in, from the engine's true X. An episode ends when the run does: truncated at the scenario's
//! duration, terminated when the run diverges. The last observation of a truncated episode (no
//! instant is sensed past the end) is the true state with the desired state at the end time.

use crate::model::{ByLinks, MAX_LINKS, by_links, on_links, vec_arg};
use armlab::arm::VecN;
use armlab::control::{Command, Controller, ControllerId, Sensed};
use armlab::plant::{ArmId, Plant, PlantView, RapierArm, RapierBatch};
use armlab::scenario::Scenario as Sc;
use armlab::sim::{RunConfig, Runner, Step, state_divergence};
use armlab::trajectory::{Desired, Trajectory};
use numpy::ndarray::Array2;
use numpy::{IntoPyArray, PyArray1};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

/// Most arms a vector environment holds: each is a rapier multibody and its runner, some tens
/// of kB, so 65 536 arms are a few GB.
pub const MAX_ENVS: usize = 1 << 16;

/// Most rapier worlds (threads) a vector environment spreads its arms over, as `--threads`.
pub const MAX_THREADS: usize = 1024;

/// Length of an observation of an arm of N links: q, q̇, X_d, Ẋ_d, Ẍ_d.
pub const fn obs_len(n: usize) -> usize {
    5 * n
}

/// The controller the runner is lent for the events of an instant: the action comes from
/// outside, through [`Runner::act`], so it is never asked for a command.
struct Outside;

impl<const N: usize> Controller<N> for Outside {
    fn control(&mut self, _: &Sensed<N>, _: &Desired<N>) -> Command<N> {
        Command::torque(VecN::zeros())
    }
}

/// An observation of an arm of N links, `[q, q̇, X_d, Ẋ_d, Ẍ_d]`, in a fixed array (nothing
/// allocated per step).
#[derive(Clone, Copy)]
struct Observation {
    values: [f64; obs_len(MAX_LINKS)],
    len: usize,
}

impl Observation {
    /// Its 5N values.
    fn as_slice(&self) -> &[f64] {
        &self.values[..self.len]
    }
}

/// The observation of the sensed joints `q`, `qd` and the desired state `d`.
fn observe<const N: usize>(q: &VecN<N>, qd: &VecN<N>, d: &Desired<N>) -> Observation {
    let mut o = Observation {
        values: [0.0; obs_len(MAX_LINKS)],
        len: obs_len(N),
    };
    for (k, v) in [q, qd, &d.x, &d.xd, &d.xdd].into_iter().enumerate() {
        o.values[k * N..(k + 1) * N].copy_from_slice(v.as_slice());
    }
    o
}

/// The engine's task position: (x, y) of the end effector, then φ = Σq for a third dimension.
fn task_x<const N: usize>(plant: &dyn PlantView<N>) -> VecN<N> {
    let p = plant.ee_position();
    let phi = plant.q().sum();
    VecN::from_fn(|i, _| match i {
        0 => p.x,
        1 => p.y,
        _ => phi,
    })
}

/// What one step gave: observation, reward, terminated, truncated, and why a run diverged.
struct Transition {
    obs: Observation,
    reward: f64,
    terminated: bool,
    truncated: bool,
    diverged: Option<String>,
    t_s: f64,
    e_norm_m: f64,
}

/// One episode's loop state (the plant is lent to each call).
struct Episode<const N: usize> {
    runner: Runner<N>,
    traj: Box<dyn Trajectory<N> + Send + Sync>,
    desired: Desired<N>,
    over: bool,
}

impl<const N: usize> Episode<N> {
    /// A new episode on a fresh plant: its first instant opened, and its observation.
    fn start(
        cfg: &RunConfig<N>,
        traj: Box<dyn Trajectory<N> + Send + Sync>,
        plant: &mut dyn PlantView<N>,
    ) -> (Self, Observation) {
        let mut runner = Runner::new(cfg);
        let (s, d) = runner
            .sense(plant, &mut Outside, traj.as_ref(), &mut [])
            .expect("a scenario lasts at least one control period");
        let obs = observe(&s.q, &s.qd, &d);
        let ep = Self {
            runner,
            traj,
            desired: d,
            over: false,
        };
        (ep, obs)
    }

    /// Complete the open instant with `tau`; `Some` when the run diverged there.
    fn act(&mut self, plant: &mut dyn PlantView<N>, tau: VecN<N>) -> Option<Transition> {
        match self
            .runner
            .act(plant, &self.desired, Command::torque(tau), &mut [])
        {
            Step::Continue => None,
            other => {
                self.over = true;
                let e = self.desired.x - task_x(plant);
                Some(Transition {
                    obs: observe(&plant.q(), &plant.qd(), &self.desired),
                    reward: -e.norm_squared(),
                    terminated: true,
                    truncated: false,
                    diverged: match other {
                        Step::Diverged(why) => Some(why.to_string()),
                        _ => None,
                    },
                    t_s: self.runner.time_s(),
                    e_norm_m: e.norm(),
                })
            }
        }
    }

    /// After the period's physics steps: close it and open the next instant.
    fn advance(&mut self, plant: &mut dyn PlantView<N>) -> Transition {
        self.runner.end_period();
        let t = self.runner.time_s();
        let (obs, truncated) =
            match self
                .runner
                .sense(plant, &mut Outside, self.traj.as_ref(), &mut [])
            {
                Some((s, d)) => {
                    self.desired = d;
                    (observe(&s.q, &s.qd, &d), false)
                }
                None => {
                    self.desired = self.traj.sample(t);
                    self.over = true;
                    (observe(&plant.q(), &plant.qd(), &self.desired), true)
                }
            };
        let e = self.desired.x - task_x(plant);
        // The state this period ended in may already have diverged: the episode ends on this
        // step, whose observation shows it, not one step later (issue 28).
        let diverged =
            state_divergence(&plant.q(), &plant.qd(), e.norm(), self.runner.max_error_m());
        if diverged.is_some() {
            self.over = true;
        }
        Transition {
            obs,
            reward: -e.norm_squared(),
            terminated: diverged.is_some(),
            truncated: truncated && diverged.is_none(),
            diverged: diverged.map(|d| d.to_string()),
            t_s: t,
            e_norm_m: e.norm(),
        }
    }
}

/// The scenario of an episode, with `seed` (if given) as its seed.
fn seeded(sc: &Sc, seed: Option<u64>) -> Sc {
    let mut sc = sc.clone();
    if let Some(s) = seed {
        sc.seed = s;
    }
    sc
}

/// An action as N finite torques.
fn torque<const N: usize>(action: &Bound<'_, PyAny>, what: &str) -> PyResult<VecN<N>> {
    let tau = vec_arg::<N>(action, what)?;
    if !tau.iter().all(|x| x.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}: expected finite joint torques, got {:?}",
            tau.as_slice()
        )));
    }
    Ok(tau)
}

/// The info dict of a transition.
fn info<'py>(py: Python<'py>, tr: &Transition) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py);
    d.set_item("t", tr.t_s)?;
    d.set_item("e_norm", tr.e_norm_m)?;
    if let Some(why) = &tr.diverged {
        d.set_item("diverged", why)?;
    }
    Ok(d)
}

/// The result of a step as Python returns it: (obs, reward, terminated, truncated, info).
type StepResult<'py> = (
    Bound<'py, PyArray1<f64>>,
    f64,
    bool,
    bool,
    Bound<'py, PyDict>,
);

/// The result of a vector step as Python returns it: (obs, rewards, terminated, truncated,
/// info), the first four arrays.
type VecStepResult<'py> = (
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyAny>,
    Bound<'py, PyDict>,
);

/// One arm of N links in a rapier world of its own, and its episode.
struct Single<const N: usize> {
    sc: Sc,
    plant: RapierArm<N>,
    ep: Option<Episode<N>>,
}

impl<const N: usize> Single<N> {
    fn new(sc: &Sc) -> Self {
        Self {
            plant: sc.rapier_plant(),
            sc: sc.clone(),
            ep: None,
        }
    }

    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> Bound<'py, PyArray1<f64>> {
        let sc = seeded(&self.sc, seed);
        self.plant = sc.rapier_plant();
        let (ep, obs) = Episode::start(
            &sc.run_config(ControllerId::intern("gym")),
            sc.trajectory(),
            &mut self.plant,
        );
        self.ep = Some(ep);
        PyArray1::from_slice(py, obs.as_slice())
    }

    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<StepResult<'py>> {
        let tau = torque::<N>(action, "action")?;
        let ep = match &mut self.ep {
            Some(ep) if !ep.over => ep,
            _ => {
                return Err(PyRuntimeError::new_err(
                    "the episode is over (or never began): call reset() first",
                ));
            }
        };
        let tr = match ep.act(&mut self.plant, tau) {
            Some(tr) => tr,
            None => {
                let dt = ep.runner.physics_dt_s();
                for _ in 0..ep.runner.steps_per_control() {
                    ep.runner.before_physics_step(&mut self.plant);
                    self.plant.step(dt);
                }
                ep.advance(&mut self.plant)
            }
        };
        let i = info(py, &tr)?;
        Ok((
            PyArray1::from_slice(py, tr.obs.as_slice()),
            tr.reward,
            tr.terminated,
            tr.truncated,
            i,
        ))
    }
}

/// A [`Single`] of one of the supported numbers of links.
type AnySingle = ByLinks<Single<2>, Single<3>>;

/// One arm in a rapier world of its own, stepped one control period per `step`.
#[pyclass(module = "armlab._native")]
pub struct Env {
    inner: AnySingle,
}

#[pymethods]
impl Env {
    /// An environment on `scenario`; call `reset` before the first `step`.
    #[new]
    fn new(scenario: &crate::Scenario) -> Self {
        let sc = &scenario.sc;
        Self {
            inner: armlab::with_links!(sc.links(), |N| by_links!(Single::<N>::new(sc))),
        }
    }

    /// Start an episode (the scenario's seed, or `seed`, seeds the sensor noise): the first
    /// observation.
    #[pyo3(signature = (seed=None))]
    fn reset<'py>(&mut self, py: Python<'py>, seed: Option<u64>) -> Bound<'py, PyArray1<f64>> {
        on_links!(&mut self.inner, |e| e.reset(py, seed))
    }

    /// One control period under `action` (N joint torques): (obs, reward, terminated,
    /// truncated, info).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        action: &Bound<'py, PyAny>,
    ) -> PyResult<StepResult<'py>> {
        on_links!(&mut self.inner, |e| e.step(py, action))
    }

    /// Joint angles of the true plant now, in rad (for drawing).
    fn true_q<'py>(&self, py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
        on_links!(&self.inner, |e| crate::model::vec(py, &e.plant.q()))
    }
}

/// Arms in one rapier world, each its own episode.
struct World<const N: usize> {
    batch: RapierBatch<N>,
    arms: Vec<Option<(ArmId, Episode<N>)>>,
}

impl<const N: usize> World<N> {
    /// Start local arm `j`'s episode on a fresh arm: its first observation.
    fn start(&mut self, sc: &Sc, j: usize) -> Observation {
        if let Some((id, _)) = self.arms[j].take() {
            self.batch.remove(id);
        }
        let id = self.batch.insert(sc.arm_spec());
        let (ep, obs) = Episode::start(
            &sc.run_config(ControllerId::intern("gym")),
            sc.trajectory(),
            &mut self.batch.arm(id),
        );
        self.arms[j] = Some((id, ep));
        obs
    }

    /// One control period for every running arm, one world step per physics step for all of
    /// them; an arm whose episode is over gives its last observation again, reward 0.
    fn step(&mut self, taus: &[VecN<N>]) -> Vec<Transition> {
        let mut out: Vec<Option<Transition>> = (0..self.arms.len()).map(|_| None).collect();
        let mut running = Vec::new();
        for (j, slot) in self.arms.iter_mut().enumerate() {
            let (id, ep) = slot.as_mut().expect("every arm was reset");
            if ep.over {
                continue;
            }
            match ep.act(&mut self.batch.arm(*id), taus[j]) {
                Some(tr) => out[j] = Some(tr),
                None => running.push(j),
            }
        }
        if let Some(&first) = running.first() {
            let spc = self.arms[first]
                .as_ref()
                .expect("running")
                .1
                .runner
                .steps_per_control();
            for _ in 0..spc {
                for &j in &running {
                    let (id, ep) = self.arms[j].as_mut().expect("running");
                    ep.runner.before_physics_step(&mut self.batch.arm(*id));
                }
                self.batch.step();
            }
            for &j in &running {
                let (id, ep) = self.arms[j].as_mut().expect("running");
                out[j] = Some(ep.advance(&mut self.batch.arm(*id)));
            }
        }
        out.into_iter()
            .enumerate()
            .map(|(j, tr)| {
                tr.unwrap_or_else(|| {
                    let (id, ep) = self.arms[j].as_mut().expect("every arm was reset");
                    let arm = self.batch.arm(*id);
                    Transition {
                        obs: observe(&arm.q(), &arm.qd(), &ep.desired),
                        reward: 0.0,
                        terminated: false,
                        truncated: false,
                        diverged: None,
                        t_s: ep.runner.time_s(),
                        e_norm_m: f64::NAN,
                    }
                })
            })
            .collect()
    }
}

/// Many arms of N links, each its own episode, in one rapier world per thread.
struct Many<const N: usize> {
    sc: Sc,
    worlds: Vec<World<N>>,
    /// Arm i is `worlds[w].arms[j]` for `(w, j) = at[i]`.
    at: Vec<(usize, usize)>,
}

impl<const N: usize> Many<N> {
    /// Start arm `i`'s episode (seeded with `seed` when given): its first observation.
    fn start(&mut self, i: usize, seed: Option<u64>) -> Observation {
        let (w, j) = self.at[i];
        self.worlds[w].start(&seeded(&self.sc, seed), j)
    }

    fn ready(&self) -> bool {
        self.worlds
            .iter()
            .all(|w| w.arms.iter().all(Option::is_some))
    }

    /// `num_envs` arms of `sc` over `lanes` worlds.
    fn new(sc: &Sc, num_envs: usize, lanes: usize) -> Self {
        let mut worlds: Vec<World<N>> = (0..lanes)
            .map(|_| World {
                batch: RapierBatch::new(sc.world_key()),
                arms: Vec::new(),
            })
            .collect();
        // Contiguous shares: arms 0..n/L in the first world, and so on.
        let at = (0..num_envs)
            .map(|i| {
                let w = i * lanes / num_envs;
                worlds[w].arms.push(None);
                (w, worlds[w].arms.len() - 1)
            })
            .collect();
        Self {
            sc: sc.clone(),
            worlds,
            at,
        }
    }

    fn reset<'py>(&mut self, py: Python<'py>, seeds: &[u64]) -> PyResult<Bound<'py, PyAny>> {
        let n = self.at.len();
        if seeds.len() != n {
            return Err(PyValueError::new_err(format!(
                "seeds: expected one per arm ({n}), got {}",
                seeds.len()
            )));
        }
        let mut obs = Vec::with_capacity(n * obs_len(N));
        for (i, &seed) in seeds.iter().enumerate() {
            obs.extend_from_slice(self.start(i, Some(seed)).as_slice());
        }
        Ok(Array2::from_shape_vec((n, obs_len(N)), obs)
            .expect("n rows of an observation")
            .into_pyarray(py)
            .into_any())
    }

    fn reset_one<'py>(
        &mut self,
        py: Python<'py>,
        i: usize,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        if i >= self.at.len() {
            return Err(PyValueError::new_err(format!(
                "arm {i}: expected 0 ≤ i < {}",
                self.at.len()
            )));
        }
        Ok(PyArray1::from_slice(py, self.start(i, seed).as_slice()))
    }

    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<VecStepResult<'py>> {
        let n = self.at.len();
        let np = py.import("numpy")?;
        let a = np.call_method1("asarray", (actions, np.getattr("float64")?))?;
        let shape: Vec<usize> = a.getattr("shape")?.extract()?;
        if shape != [n, N] {
            return Err(PyValueError::new_err(format!(
                "actions: expected an array of shape ({n}, {N}), got shape {shape:?}"
            )));
        }
        let a: numpy::PyReadonlyArray2<'_, f64> = a.extract()?;
        let a = a.as_array();
        let mut taus: Vec<Vec<VecN<N>>> = self
            .worlds
            .iter()
            .map(|w| Vec::with_capacity(w.arms.len()))
            .collect();
        for (i, &(w, _)) in self.at.iter().enumerate() {
            let tau = VecN::<N>::from_fn(|j, _| a[(i, j)]);
            if !tau.iter().all(|x| x.is_finite()) {
                return Err(PyValueError::new_err(format!(
                    "actions[{i}]: expected finite joint torques, got {:?}",
                    tau.as_slice()
                )));
            }
            taus[w].push(tau);
        }
        if !self.ready() {
            return Err(PyRuntimeError::new_err("call reset() first"));
        }
        let worlds = &mut self.worlds;
        let results: Vec<Vec<Transition>> = crate::work::on_pool(py, "ArmVectorEnv.step", || {
            use rayon::prelude::*;
            worlds
                .par_iter_mut()
                .zip(&taus)
                .map(|(w, t)| w.step(t))
                .collect()
        })?;
        let mut obs = Vec::with_capacity(n * obs_len(N));
        let (mut rew, mut term, mut trunc) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        let (mut t, mut e, mut diverged) = (
            Vec::with_capacity(n),
            Vec::with_capacity(n),
            Vec::with_capacity(n),
        );
        for &(w, j) in &self.at {
            let tr = &results[w][j];
            obs.extend_from_slice(tr.obs.as_slice());
            rew.push(tr.reward);
            term.push(tr.terminated);
            trunc.push(tr.truncated);
            t.push(tr.t_s);
            e.push(tr.e_norm_m);
            diverged.push(tr.diverged.clone());
        }
        let info = PyDict::new(py);
        info.set_item("t", PyArray1::from_vec(py, t))?;
        info.set_item("e_norm", PyArray1::from_vec(py, e))?;
        if diverged.iter().any(Option::is_some) {
            info.set_item("diverged", diverged)?;
        }
        Ok((
            Array2::from_shape_vec((n, obs_len(N)), obs)
                .expect("n rows of an observation")
                .into_pyarray(py)
                .into_any(),
            PyArray1::from_vec(py, rew).into_any(),
            PyArray1::from_vec(py, term).into_any(),
            PyArray1::from_vec(py, trunc).into_any(),
            info,
        ))
    }

    fn true_q<'py>(&mut self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let Some(&(w, j)) = self.at.get(i) else {
            return Err(PyValueError::new_err(format!("arm {i}: no such arm")));
        };
        let world = &mut self.worlds[w];
        match &world.arms[j] {
            Some((id, _)) => Ok(crate::model::vec(py, &world.batch.arm(*id).q())),
            None => Err(PyValueError::new_err(format!(
                "arm {i}: call reset() first"
            ))),
        }
    }
}

/// A [`Many`] of one of the supported numbers of links.
type AnyMany = ByLinks<Many<2>, Many<3>>;

/// Many arms, each its own episode, in one rapier world per thread, the worlds stepped in
/// parallel with the GIL released.
#[pyclass(module = "armlab._native")]
pub struct VecEnv {
    inner: AnyMany,
}

#[pymethods]
impl VecEnv {
    /// `num_envs` arms of `scenario`, spread over `threads` rapier worlds stepped in parallel
    /// (0: one per core, at most one per arm).
    #[new]
    #[pyo3(signature = (scenario, num_envs, threads=0))]
    fn new(scenario: &crate::Scenario, num_envs: usize, threads: usize) -> PyResult<Self> {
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
            inner: armlab::with_links!(sc.links(), |N| by_links!(Many::<N>::new(
                sc, num_envs, lanes
            ))),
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

    /// Start every arm's episode, arm i seeded with `seeds[i]`: the observations,
    /// (num_envs, 5N).
    fn reset<'py>(&mut self, py: Python<'py>, seeds: Vec<u64>) -> PyResult<Bound<'py, PyAny>> {
        on_links!(&mut self.inner, |m| m.reset(py, &seeds))
    }

    /// Arm `i` alone back to the start of its episode (seeded with `seed` when given): its
    /// observation. The others are not touched.
    #[pyo3(signature = (i, seed=None))]
    fn reset_one<'py>(
        &mut self,
        py: Python<'py>,
        i: usize,
        seed: Option<u64>,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        on_links!(&mut self.inner, |m| m.reset_one(py, i, seed))
    }

    /// One control period for every arm whose episode is running: (obs (n, 5N), rewards (n,),
    /// terminated (n,), truncated (n,), info: a dict of arrays `t` (s) and `e_norm` (‖E‖, m; NaN
    /// for an arm whose episode was over), and `diverged` (a list, None for an arm that did
    /// not) when one did). `actions` is (n, N); an arm whose episode is over gets its last
    /// observation again, reward 0, and neither flag (reset it with `reset_one`).
    fn step<'py>(
        &mut self,
        py: Python<'py>,
        actions: &Bound<'py, PyAny>,
    ) -> PyResult<VecStepResult<'py>> {
        on_links!(&mut self.inner, |m| m.step(py, actions))
    }

    /// Joint angles of arm `i`'s true plant now, in rad (for drawing).
    fn true_q<'py>(&mut self, py: Python<'py>, i: usize) -> PyResult<Bound<'py, PyArray1<f64>>> {
        on_links!(&mut self.inner, |m| m.true_q(py, i))
    }
}
