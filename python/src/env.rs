//! The stepping behind `armlab.gym`: one episode is one run of the scenario, with the action
//! as the controller, driven through the library's stepping core ([`Runner`]): each step answers
//! the control instant the last observation opened (actuation through the scenario's delay and
//! saturation, the divergence check), takes the period's physics steps, and opens the next
//! instant (its events, its sensing).
//!
//! [`Arms`] holds the arms: a lone environment ([`Env`]) is one arm in a rapier world of its
//! own, a vector environment ([`VecEnv`]) many arms in one [`RapierBatch`] world per thread,
//! stepped together on armlab's thread pool. Every arm of a batch is bit-identical to the same
//! arm alone, so a `VecEnv` gives each of its arms exactly what an `Env` gives for the same
//! actions and seeds. The results of a step are written into arrays made once (`Buffers`).
//!
//! The observation is `[q, q̇, X_d, Ẋ_d, Ẍ_d]` (sensed joints, after noise and delay, and the
//! desired state), 5N values; the action is N torques, each a fraction in [−1, 1] of its joint's
//! actuator range ([`action_scale_nm`]); the reward is −‖E‖² = −‖X_d − X‖² at the instant the
//! step ends in, from the engine's true X. An episode ends when the run does: truncated at the
//! scenario's duration, terminated on the step whose observation shows it diverged. The last
//! observation of a truncated episode (no instant is sensed past the end) is the true state
//! with the desired state at the end time.

use crate::model::MAX_LINKS;
use crate::spaces::action_scale_nm;
use armlab::arm::VecN;
use armlab::control::{Command, Controller, ControllerId, Sensed};
use armlab::plant::{ArmId, PlantView, RapierBatch};
use armlab::scenario::Scenario as Sc;
use armlab::sim::{End, Poll, Runner};
use armlab::trajectory::{Desired, Trajectory};
use numpy::ndarray::{Array1, Array2};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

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

/// What one step of one arm gave.
#[derive(Clone, Copy, Default)]
struct Transition {
    obs: [f64; obs_len(MAX_LINKS)],
    reward: f64,
    terminated: bool,
    truncated: bool,
    /// Why the run diverged, if it did (an index into the arm's last reasons).
    diverged: bool,
    t_s: f64,
    e_norm_m: f64,
    /// False for an arm that was not stepped (its episode was over, or it was skipped).
    stepped: bool,
}

/// The observation of the sensed joints `q`, `qd` and the desired state `d`.
fn observe<const N: usize>(q: &VecN<N>, qd: &VecN<N>, d: &Desired<N>) -> [f64; obs_len(MAX_LINKS)] {
    let mut o = [0.0; obs_len(MAX_LINKS)];
    for (k, v) in [q, qd, &d.x, &d.xd, &d.xdd].into_iter().enumerate() {
        o[k * N..(k + 1) * N].copy_from_slice(v.as_slice());
    }
    o
}

/// One arm's episode: its arm in the world, its runner, its path.
struct Episode<const N: usize> {
    /// Its arm in the world while the episode runs (it leaves the world when it ends).
    id: Option<ArmId>,
    /// The true joint angles when the episode ended.
    final_q: VecN<N>,
    runner: Runner<N>,
    traj: Box<dyn Trajectory<N> + Send + Sync>,
    /// The desired state of the open instant (or of the end time once truncated).
    desired: Desired<N>,
    /// The last observation.
    obs: [f64; obs_len(MAX_LINKS)],
    over: bool,
    /// Why its run diverged, if it did.
    diverged: Option<String>,
    /// The `[randomize]` draws of its scenario.
    draws: Vec<armlab::scenario::randomize::Draw>,
}

/// Why an episode's arm id is live: the episode holds the id its own insert returned and drops it
/// when it removes the arm.
const IN_WORLD: &str = "an episode's arm is in the world until the episode removes it";

/// Arms in one rapier world, each its own episode.
pub(crate) struct World<const N: usize> {
    batch: RapierBatch<N>,
    arms: Vec<Option<Episode<N>>>,
    /// This step's results of each arm, written in place.
    out: Vec<Transition>,
}

impl<const N: usize> World<N> {
    /// Start local arm `j`'s episode on a fresh arm of `sc`: its first observation.
    fn start(&mut self, sc: &Sc, j: usize) {
        if let Some(id) = self.arms[j].take().and_then(|ep| ep.id) {
            self.batch.remove(id).expect(IN_WORLD);
        }
        let id = self.batch.insert(sc.arm_spec());
        let mut runner = Runner::new(&sc.run_config(ControllerId::intern("gym")));
        let traj = sc.trajectory();
        let open = match runner.poll(
            &mut self.batch.arm(id).expect(IN_WORLD),
            &mut Outside,
            traj.as_ref(),
            &mut [],
            None,
        ) {
            Poll::Control(open) => open,
            _ => unreachable!("a scenario lasts at least one control period"),
        };
        let obs = observe(&open.sensed.q, &open.sensed.qd, &open.desired);
        self.arms[j] = Some(Episode {
            id: Some(id),
            final_q: VecN::zeros(),
            runner,
            traj,
            desired: open.desired,
            obs,
            over: false,
            diverged: None,
            draws: sc.drawn_values().to_vec(),
        });
    }

    /// One control period for every running arm, with torques `taus`, one world step per
    /// physics step for all of them; then the arms `restart` gives a scenario for start a new
    /// episode (on fresh arms, after the world's steps). The results are in `self.out`.
    fn step(&mut self, taus: &[VecN<N>], restart: &[Option<Sc>]) {
        let World { batch, arms, out } = self;
        for (j, slot) in arms.iter_mut().enumerate() {
            let ep = slot.as_mut().expect("every arm was reset");
            out[j] = Transition {
                obs: ep.obs,
                t_s: ep.runner.time_s(),
                e_norm_m: f64::NAN,
                ..Transition::default()
            };
            let Some(id) = ep.id.filter(|_| !ep.over && restart[j].is_none()) else {
                continue;
            };
            out[j].stepped = true;
            let cmd = Command::torque(taus[j]);
            if let Poll::Done(End::Diverged(why)) =
                ep.runner
                    .act(&mut batch.arm(id).expect(IN_WORLD), cmd, None, &mut [])
            {
                ep.diverged = Some(why.to_string());
            }
        }
        let due = |ep: &Episode<N>| ep.id.is_some() && ep.runner.physics_left() > 0;
        while arms.iter().flatten().any(due) {
            for ep in arms.iter_mut().flatten().filter(|e| due(e)) {
                let id = ep.id.expect("in the world");
                ep.runner
                    .before_physics_step(&mut batch.arm(id).expect(IN_WORLD));
            }
            batch.step();
            for ep in arms.iter_mut().flatten().filter(|e| due(e)) {
                ep.runner.after_physics_step();
            }
        }
        for (j, slot) in arms.iter_mut().enumerate() {
            if !out[j].stepped {
                continue;
            }
            let ep = slot.as_mut().expect("stepped");
            let id = ep.id.expect("stepped in the world");
            out[j] = ep.close(&mut batch.arm(id).expect(IN_WORLD));
            if ep.over {
                ep.final_q = batch.arm(id).expect(IN_WORLD).q();
                batch.remove(id).expect(IN_WORLD);
                ep.id = None;
            }
        }
        for (j, sc) in restart.iter().enumerate() {
            if let Some(sc) = sc {
                self.start(sc, j);
                let ep = self.arms[j].as_ref().expect("started");
                self.out[j] = Transition {
                    obs: ep.obs,
                    e_norm_m: f64::NAN,
                    ..Transition::default()
                };
            }
        }
    }

    /// The true joint angles of local arm `j` now (at its end, once its episode is over).
    fn true_q(&mut self, j: usize) -> Option<VecN<N>> {
        let ep = self.arms[j].as_ref()?;
        Some(match ep.id {
            Some(id) => self.batch.arm(id).expect(IN_WORLD).q(),
            None => ep.final_q,
        })
    }
}

impl<const N: usize> Episode<N> {
    /// After the period: open the next instant (or find the end), and what the step gave.
    fn close(&mut self, plant: &mut dyn PlantView<N>) -> Transition {
        let mut truncated = false;
        if self.diverged.is_none() {
            match self
                .runner
                .poll(plant, &mut Outside, self.traj.as_ref(), &mut [], None)
            {
                Poll::Control(open) => {
                    self.desired = open.desired;
                    self.obs = observe(&open.sensed.q, &open.sensed.qd, &open.desired);
                    // The state this period ended in may have diverged already: the episode
                    // ends on this step, whose observation shows it.
                    if let Some(why) = self.runner.open_divergence(plant) {
                        self.diverged = Some(why.to_string());
                    }
                }
                _ => {
                    self.desired = self.traj.sample(self.runner.time_s());
                    self.obs = observe(&plant.q(), &plant.qd(), &self.desired);
                    truncated = true;
                }
            }
        } else {
            self.obs = observe(&plant.q(), &plant.qd(), &self.desired);
        }
        let terminated = self.diverged.is_some();
        self.over = terminated || truncated;
        let e = self.desired.x - task_x(plant);
        Transition {
            obs: self.obs,
            reward: -e.norm_squared(),
            terminated,
            truncated: truncated && !terminated,
            diverged: terminated,
            t_s: self.runner.time_s(),
            e_norm_m: e.norm(),
            stepped: true,
        }
    }
}

/// The arrays one step writes, made once: observations (n, 5N), rewards, the two flags, the
/// instant's time and ‖E‖ (NaN for an arm not stepped), and whether each arm was stepped.
pub(crate) struct Buffers {
    pub(crate) obs: Py<PyArray2<f64>>,
    pub(crate) reward: Py<PyArray1<f64>>,
    pub(crate) terminated: Py<PyArray1<bool>>,
    pub(crate) truncated: Py<PyArray1<bool>>,
    pub(crate) t: Py<PyArray1<f64>>,
    pub(crate) e_norm: Py<PyArray1<f64>>,
    pub(crate) stepped: Py<PyArray1<bool>>,
}

impl Buffers {
    pub(crate) fn new(py: Python<'_>, n: usize, len: usize) -> Self {
        Self {
            obs: Array2::<f64>::zeros((n, len)).into_pyarray(py).unbind(),
            reward: Array1::<f64>::zeros(n).into_pyarray(py).unbind(),
            terminated: Array1::from_elem(n, false).into_pyarray(py).unbind(),
            truncated: Array1::from_elem(n, false).into_pyarray(py).unbind(),
            t: Array1::<f64>::zeros(n).into_pyarray(py).unbind(),
            e_norm: Array1::<f64>::zeros(n).into_pyarray(py).unbind(),
            stepped: Array1::from_elem(n, false).into_pyarray(py).unbind(),
        }
    }
}

/// Many arms of N links, each its own episode, in one rapier world per thread.
pub(crate) struct Many<const N: usize> {
    pub(crate) sc: Sc,
    pub(crate) worlds: Vec<World<N>>,
    /// Arm i is `worlds[w].arms[j]` for `(w, j) = at[i]`.
    pub(crate) at: Vec<(usize, usize)>,
    /// τ of an action of 1, per joint.
    pub(crate) scale: VecN<N>,
    /// Each world's torques and restarts for this step, made once.
    taus: Vec<Vec<VecN<N>>>,
    restarts: Vec<Vec<Option<Sc>>>,
}

impl<const N: usize> Many<N> {
    /// `num_envs` arms of `sc` over `lanes` worlds.
    pub(crate) fn new(sc: &Sc, num_envs: usize, lanes: usize) -> Self {
        let mut worlds: Vec<World<N>> = (0..lanes)
            .map(|_| World {
                batch: RapierBatch::new(sc.world_key()),
                arms: Vec::new(),
                out: Vec::new(),
            })
            .collect();
        // Contiguous shares: arms 0..n/L in the first world, and so on.
        let at = (0..num_envs)
            .map(|i| {
                let w = i * lanes / num_envs;
                worlds[w].arms.push(None);
                worlds[w].out.push(Transition::default());
                (w, worlds[w].arms.len() - 1)
            })
            .collect();
        let taus = worlds
            .iter()
            .map(|w| vec![VecN::zeros(); w.arms.len()])
            .collect();
        let restarts = worlds.iter().map(|w| vec![None; w.arms.len()]).collect();
        Self {
            scale: action_scale_nm::<N>(sc),
            sc: sc.clone(),
            worlds,
            at,
            taus,
            restarts,
        }
    }

    pub(crate) fn ready(&self) -> bool {
        self.worlds
            .iter()
            .all(|w| w.arms.iter().all(Option::is_some))
    }

    /// Start the episodes of the arms `mask` selects (every arm without one), arm i seeded with
    /// `seeds[i]`; the observations are written into `buf.obs`.
    pub(crate) fn reset(
        &mut self,
        py: Python<'_>,
        buf: &Buffers,
        seeds: &[u64],
        mask: Option<&[bool]>,
    ) -> PyResult<()> {
        let n = self.at.len();
        if seeds.len() != n || mask.is_some_and(|m| m.len() != n) {
            return Err(PyValueError::new_err(format!(
                "seeds and mask: expected one per arm ({n})"
            )));
        }
        let obs = buf.obs.bind(py);
        let mut obs = obs.readwrite();
        let mut obs = obs.as_array_mut();
        for (i, &(w, j)) in self.at.iter().enumerate() {
            if mask.is_some_and(|m| !m[i]) {
                continue;
            }
            let sc = self.seeded(py, seeds[i])?;
            self.worlds[w].start(&sc, j);
            let ep = self.worlds[w].arms[j].as_ref().expect("started");
            for (k, v) in ep.obs[..obs_len(N)].iter().enumerate() {
                obs[(i, k)] = *v;
            }
        }
        Ok(())
    }

    /// The scenario of an episode seeded with `seed`, with its `[randomize]` draws.
    pub(crate) fn seeded(&self, py: Python<'_>, seed: u64) -> PyResult<Sc> {
        let mut sc = self.sc.clone();
        sc.seed = seed;
        let drawn = sc.drawn().map_err(|e| crate::errors::py_err(py, e))?;
        Ok(drawn.into_owned())
    }

    /// One step of every running arm but those `restart` selects, with `actions` (n, N) in
    /// [−1, 1] (clipped there); then the arms `restart` selects start new episodes, arm i
    /// seeded with `seeds[i]` (its action is not used). The results are written into `buf`;
    /// the reasons of the arms that diverged are returned.
    pub(crate) fn step(
        &mut self,
        py: Python<'_>,
        buf: &Buffers,
        actions: &Bound<'_, PyAny>,
        restart: Option<(&[bool], &[u64])>,
    ) -> PyResult<Vec<(usize, String)>> {
        let n = self.at.len();
        let a = crate::convert::real_array(actions, &"actions")?;
        let shape = a.shape().to_vec();
        if shape != [n, N] {
            return Err(PyValueError::new_err(format!(
                "actions: expected an array of shape ({n}, {N}), got shape {shape:?}"
            )));
        }
        if restart.is_some_and(|(m, s)| m.len() != n || s.len() != n) {
            return Err(PyValueError::new_err(format!(
                "reset mask and seeds: expected one per arm ({n})"
            )));
        }
        if !self.ready() {
            return Err(PyRuntimeError::new_err("call reset() first"));
        }
        {
            let a = a.readonly();
            let a = a.as_array();
            for (i, &(w, j)) in self.at.iter().enumerate() {
                let mut tau = VecN::<N>::zeros();
                for k in 0..N {
                    let x = a[[i, k]];
                    if !x.is_finite() {
                        return Err(PyValueError::new_err(format!(
                            "actions[{i}]: expected finite numbers, got {x}"
                        )));
                    }
                    tau[k] = x.clamp(-1.0, 1.0) * self.scale[k];
                }
                self.taus[w][j] = tau;
                self.restarts[w][j] = match restart {
                    Some((m, s)) if m[i] => Some(self.seeded(py, s[i])?),
                    _ => None,
                };
            }
        }
        let (worlds, taus, restarts) = (&mut self.worlds, &self.taus, &self.restarts);
        if worlds.len() == 1 {
            py.detach(|| worlds[0].step(&taus[0], &restarts[0]));
        } else {
            crate::work::on_pool(py, "ArmVectorEnv.step", || {
                use rayon::prelude::*;
                worlds
                    .par_iter_mut()
                    .zip(taus)
                    .zip(restarts)
                    .for_each(|((w, t), r)| w.step(t, r));
            })?;
        }
        self.write(py, buf)
    }

    /// Copy this step's results into the buffers; the reasons of the arms that diverged.
    pub(crate) fn write(&self, py: Python<'_>, buf: &Buffers) -> PyResult<Vec<(usize, String)>> {
        let mut diverged = Vec::new();
        let (obs, rew, term, trunc, t, e, stepped) = (
            buf.obs.bind(py),
            buf.reward.bind(py),
            buf.terminated.bind(py),
            buf.truncated.bind(py),
            buf.t.bind(py),
            buf.e_norm.bind(py),
            buf.stepped.bind(py),
        );
        let (mut obs, mut rew, mut term, mut trunc, mut t, mut e, mut stepped) = (
            obs.readwrite(),
            rew.readwrite(),
            term.readwrite(),
            trunc.readwrite(),
            t.readwrite(),
            e.readwrite(),
            stepped.readwrite(),
        );
        let mut obs = obs.as_array_mut();
        let (rew, term, trunc, t, e, stepped) = (
            rew.as_slice_mut()?,
            term.as_slice_mut()?,
            trunc.as_slice_mut()?,
            t.as_slice_mut()?,
            e.as_slice_mut()?,
            stepped.as_slice_mut()?,
        );
        for (i, &(w, j)) in self.at.iter().enumerate() {
            let tr = &self.worlds[w].out[j];
            for (k, v) in tr.obs[..obs_len(N)].iter().enumerate() {
                obs[(i, k)] = *v;
            }
            rew[i] = if tr.stepped { tr.reward } else { 0.0 };
            term[i] = tr.terminated;
            trunc[i] = tr.truncated;
            t[i] = tr.t_s;
            e[i] = tr.e_norm_m;
            stepped[i] = tr.stepped;
            if tr.diverged {
                let why = self.worlds[w].arms[j]
                    .as_ref()
                    .and_then(|ep| ep.diverged.clone())
                    .unwrap_or_default();
                diverged.push((i, why));
            }
        }
        Ok(diverged)
    }

    /// Arm `i`'s episode's `[randomize]` draws, as a dict.
    pub(crate) fn draws<'py>(
        &self,
        py: Python<'py>,
        i: usize,
    ) -> PyResult<Bound<'py, pyo3::types::PyDict>> {
        let d = pyo3::types::PyDict::new(py);
        let Some(&(w, j)) = self.at.get(i) else {
            return Err(PyValueError::new_err(format!("arm {i}: no such arm")));
        };
        if let Some(ep) = &self.worlds[w].arms[j] {
            for (k, v) in &ep.draws {
                d.set_item(k, crate::convert::to_py(py, v)?)?;
            }
        }
        Ok(d)
    }

    pub(crate) fn true_q<'py>(
        &mut self,
        py: Python<'py>,
        i: usize,
    ) -> PyResult<Bound<'py, PyArray1<f64>>> {
        let Some(&(w, j)) = self.at.get(i) else {
            return Err(PyValueError::new_err(format!("arm {i}: no such arm")));
        };
        match self.worlds[w].true_q(j) {
            Some(q) => Ok(crate::model::vec(py, &q)),
            None => Err(PyValueError::new_err(format!(
                "arm {i}: call reset() first"
            ))),
        }
    }
}
