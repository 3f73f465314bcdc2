//! The runner: sample the plant, compute the control, step the plant, hand the record to the sinks.
//!
//! The controller runs every control period T and its torque is held (zero-order hold) over the
//! T / dt physics steps in between, as on a real robot. The desired path is sampled at control
//! instants only.

use crate::control::{Command, Controller, Sensed};
use crate::metrics::{Metrics, Summary};
use crate::model::VecN;
use crate::plant::{JointFriction, Payload, Plant};
use crate::trajectory::{Desired, Trajectory};
use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::sync::atomic::{AtomicBool, Ordering};

/// The clock of a run.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Timing {
    /// Length of the run, in s.
    pub duration_s: f64,
    /// Control period T, in s; a whole multiple of the physics step.
    pub control_period_s: f64,
    /// Physics step dt, in s.
    pub physics_dt_s: f64,
}

impl Timing {
    /// Physics steps per control period.
    pub fn steps_per_control(&self) -> usize {
        (self.control_period_s / self.physics_dt_s).round().max(1.0) as usize
    }

    /// Number of control instants in the run.
    pub fn control_steps(&self) -> usize {
        (self.duration_s / self.control_period_s).round() as usize
    }
}

/// Something that happens at a set time during a run.
#[derive(Clone, Debug, PartialEq)]
pub enum EventKind {
    /// Attach a point mass, under a name that a later detach can use.
    AttachPayload {
        /// Name of the payload.
        name: String,
        /// What and where.
        payload: Payload,
    },
    /// Detach the payload of that name, or every payload.
    DetachPayload {
        /// Name, or `None` for all.
        name: Option<String>,
    },
    /// Change one joint's friction.
    SetFriction {
        /// Joint index.
        joint: usize,
        /// New friction.
        friction: JointFriction,
    },
    /// Push on the end effector with a constant force for a while.
    ForcePulse {
        /// Force, in N.
        force_n: [f64; 2],
        /// Length of the pulse, in s.
        duration_s: f64,
    },
    /// Stop or restart NN learning.
    Learning {
        /// True to learn.
        on: bool,
    },
}

impl EventKind {
    /// The name used in logs.
    pub fn name(&self) -> &'static str {
        match self {
            EventKind::AttachPayload { .. } => "attach_payload",
            EventKind::DetachPayload { .. } => "detach_payload",
            EventKind::SetFriction { .. } => "set_friction",
            EventKind::ForcePulse { .. } => "force_pulse",
            EventKind::Learning { on: true } => "unfreeze_learning",
            EventKind::Learning { on: false } => "freeze_learning",
        }
    }
}

/// A timed event; it takes effect at the first control instant at or after `t_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Time, in s.
    pub t_s: f64,
    /// What happens.
    pub kind: EventKind,
}

/// What stands between the controller and the arm: actuators and sensors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Loop<const N: usize> {
    /// Per-joint torque saturation, in N·m (∞ for none).
    pub torque_limit_nm: VecN<N>,
    /// Whole control periods between computing a torque and applying it.
    pub delay_periods: usize,
    /// Standard deviation of the Gaussian noise added to sensed q, in rad.
    pub q_noise_rad: f64,
    /// Standard deviation of the Gaussian noise added to sensed q̇, in rad/s.
    pub qd_noise_radps: f64,
    /// Seed of the sensor noise.
    pub noise_seed: u64,
}

impl<const N: usize> Default for Loop<N> {
    fn default() -> Self {
        Self {
            torque_limit_nm: VecN::repeat(f64::INFINITY),
            delay_periods: 0,
            q_noise_rad: 0.0,
            qd_noise_radps: 0.0,
            noise_seed: 0,
        }
    }
}

/// Bounds past which a run counts as diverged.
pub mod bounds {
    /// Largest joint rate, in rad/s: 100 rad/s is 16 revolutions a second, far past any real arm.
    pub const MAX_JOINT_RATE_RADPS: f64 = 100.0;
    /// Largest Σ|w| of a network: the paper's 6-8-2 networks settle at Σ|w| ≲ 100.
    pub const MAX_NN_WEIGHT_L1: f64 = 1e6;
}

/// Everything logged at one control instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record<const N: usize> {
    /// Time, in s.
    pub t_s: f64,
    /// True joint angles, in rad.
    pub q: VecN<N>,
    /// True joint rates, in rad/s.
    pub qd: VecN<N>,
    /// Torque applied from this instant to the next, in N·m (after delay and saturation).
    pub tau_applied: VecN<N>,
    /// True task position (from the engine), in m.
    pub x: VecN<N>,
    /// True task velocity, in m/s.
    pub xd: VecN<N>,
    /// The desired state.
    pub desired: Desired<N>,
    /// E = X_d − X, in m.
    pub e: VecN<N>,
    /// ‖E‖, in m.
    pub e_norm: f64,
    /// The controller's output.
    pub cmd: Command<N>,
}

/// A consumer of records: it observes the run and never alters it.
pub trait Sink<const N: usize> {
    /// One control instant.
    fn record(&mut self, rec: &Record<N>) -> anyhow::Result<()>;
    /// Something happened: an event, a warning or the end of the run.
    fn event(&mut self, t_s: f64, kind: &str, detail: &str) -> anyhow::Result<()>;
    /// The run is over.
    fn finish(&mut self, summary: &Summary) -> anyhow::Result<()>;
}

/// A run's settings besides plant, controller and path.
#[derive(Clone, Debug)]
pub struct RunConfig<const N: usize> {
    /// Scenario name, for the summary.
    pub name: String,
    /// The clock.
    pub timing: Timing,
    /// Timed events, in any order.
    pub events: Vec<Event>,
    /// Actuators and sensors.
    pub io: Loop<N>,
    /// ‖E‖ past which the run counts as diverged, in m (the arm's reach: the end effector is then
    /// farther from its target than the arm is long).
    pub max_error_m: f64,
}

/// The result of a run.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The summary.
    pub summary: Summary,
    /// True when the run was stopped from outside (Ctrl-C) before its end.
    pub interrupted: bool,
    /// Why the run diverged, if it did.
    pub divergence: Option<String>,
}

/// The task position and velocity as the engine reports them.
fn task_state<const N: usize>(
    p: Vector2<f64>,
    v: Vector2<f64>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> (VecN<N>, VecN<N>) {
    let pick = |a: Vector2<f64>, phi: f64| {
        VecN::<N>::from_fn(|i, _| match i {
            0 => a.x,
            1 => a.y,
            _ => phi,
        })
    };
    (pick(p, q.sum()), pick(v, qd.sum()))
}

/// Why a state counts as diverged, if it does.
fn divergence<const N: usize>(
    q: &VecN<N>,
    qd: &VecN<N>,
    cmd: &Command<N>,
    max_w: f64,
    e_norm: f64,
    max_error_m: f64,
) -> Option<String> {
    if e_norm > max_error_m {
        return Some(format!(
            "tracking error {e_norm:.3} m passed {max_error_m} m, the arm's reach"
        ));
    }
    if !(q.iter().chain(qd.iter()).all(|x| x.is_finite())) {
        return Some("joint state is not finite".into());
    }
    if !(cmd.tau.iter().chain(cmd.phi.iter()).all(|x| x.is_finite())) {
        return Some("commanded torque or NN output is not finite".into());
    }
    if qd.amax() > bounds::MAX_JOINT_RATE_RADPS {
        return Some(format!(
            "joint rate {:.1} rad/s passed {} rad/s",
            qd.amax(),
            bounds::MAX_JOINT_RATE_RADPS
        ));
    }
    if !(max_w <= bounds::MAX_NN_WEIGHT_L1) {
        return Some(format!(
            "NN weights Σ|w| = {max_w:.3e} passed {:.0e}",
            bounds::MAX_NN_WEIGHT_L1
        ));
    }
    None
}

/// What one control period ended in.
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// The period ran; the run goes on.
    Continue,
    /// The run reached its duration.
    Done,
    /// The state diverged, for this reason; the run is over.
    Diverged(String),
}

/// The loop's state, advanced one control period at a time by [`Runner::step`].
///
/// It owns only bookkeeping (clock, events, delay line, noise, metrics); plant, controller, path
/// and sinks are lent to each call, so the same pieces can be driven step by step (benchmarks) or
/// to the end ([`run`]).
pub struct Runner<const N: usize> {
    cfg: RunConfig<N>,
    k: usize,
    steps: u64,
    metrics: Metrics,
    next_event: usize,
    payloads: Vec<(String, Payload)>,
    payload_list: Vec<Payload>,
    pulse_end: Option<f64>,
    delay: Vec<VecN<N>>,
    rng: ChaCha8Rng,
    was_singular: bool,
    saturated: bool,
    sink_error: Option<anyhow::Error>,
}

/// Hand a call to every sink, keeping the first error.
fn emit_all<const N: usize>(
    sinks: &mut [&mut dyn Sink<N>],
    first_error: &mut Option<anyhow::Error>,
    f: impl Fn(&mut dyn Sink<N>) -> anyhow::Result<()>,
) {
    for s in sinks.iter_mut() {
        if let Err(e) = f(&mut **s) {
            first_error.get_or_insert(e);
        }
    }
}

impl<const N: usize> Runner<N> {
    /// A runner at t = 0 for these settings (events are sorted by time here).
    pub fn new(cfg: &RunConfig<N>) -> Self {
        let mut cfg = cfg.clone();
        cfg.events.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        Self {
            metrics: Metrics::new(cfg.timing.duration_s),
            delay: vec![VecN::zeros(); cfg.io.delay_periods + 1],
            rng: ChaCha8Rng::seed_from_u64(cfg.io.noise_seed),
            cfg,
            k: 0,
            steps: 0,
            next_event: 0,
            payloads: Vec::new(),
            payload_list: Vec::new(),
            pulse_end: None,
            was_singular: false,
            saturated: false,
            sink_error: None,
        }
    }

    /// Time of the next control instant, in s.
    pub fn time_s(&self) -> f64 {
        self.k as f64 * self.cfg.timing.control_period_s
    }

    /// Physics steps taken so far.
    pub fn physics_steps(&self) -> u64 {
        self.steps
    }

    /// Apply the events due by time `t`.
    fn apply_events(
        &mut self,
        t: f64,
        plant: &mut dyn Plant<N>,
        controller: &mut dyn Controller<N>,
        sinks: &mut [&mut dyn Sink<N>],
    ) {
        let half_dt = 0.5 * self.cfg.timing.physics_dt_s;
        // A half-step tolerance, for event times such as 0.1 × 3.
        while self.next_event < self.cfg.events.len()
            && self.cfg.events[self.next_event].t_s <= t + half_dt
        {
            let ev = self.cfg.events[self.next_event].clone();
            self.next_event += 1;
            let detail = match &ev.kind {
                EventKind::AttachPayload { name, payload } => {
                    self.payloads.push((name.clone(), *payload));
                    format!(
                        "{name}: {} kg on link {} at {:?} m",
                        payload.mass_kg, payload.link, payload.at_m
                    )
                }
                EventKind::DetachPayload { name } => {
                    let before = self.payloads.len();
                    self.payloads
                        .retain(|(n, _)| name.as_ref().is_some_and(|x| x != n));
                    format!("{} payload(s) removed", before - self.payloads.len())
                }
                EventKind::SetFriction { joint, friction } => {
                    plant.set_joint_friction(*joint, *friction);
                    format!(
                        "joint {joint}: coulomb {} N·m, viscous {} N·m·s/rad",
                        friction.coulomb_nm, friction.viscous_nms
                    )
                }
                EventKind::ForcePulse {
                    force_n,
                    duration_s,
                } => {
                    plant.set_external_force(Vector2::from(*force_n));
                    self.pulse_end = Some(t + duration_s);
                    format!("{force_n:?} N for {duration_s} s")
                }
                EventKind::Learning { on } => {
                    controller.set_learning(*on);
                    String::new()
                }
            };
            if matches!(
                ev.kind,
                EventKind::AttachPayload { .. } | EventKind::DetachPayload { .. }
            ) {
                self.payload_list.clear();
                self.payload_list
                    .extend(self.payloads.iter().map(|(_, p)| *p));
                plant.set_payloads(&self.payload_list);
            }
            emit_all(sinks, &mut self.sink_error, |s| {
                s.event(t, ev.kind.name(), &detail)
            });
        }
    }

    /// One control period: events, sensing, control, record, then the physics steps of the hold.
    pub fn step(
        &mut self,
        plant: &mut dyn Plant<N>,
        controller: &mut dyn Controller<N>,
        traj: &dyn Trajectory<N>,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> Step {
        if self.k >= self.cfg.timing.control_steps() {
            return Step::Done;
        }
        let t = self.time_s();
        self.apply_events(t, plant, controller, sinks);
        let io = self.cfg.io;
        let (q, qd) = (plant.q(), plant.qd());
        let mut sensed = Sensed {
            t_s: t,
            q,
            qd,
            saturated: self.saturated,
        };
        if io.q_noise_rad > 0.0 || io.qd_noise_radps > 0.0 {
            for i in 0..N {
                let nq: f64 = StandardNormal.sample(&mut self.rng);
                let nqd: f64 = StandardNormal.sample(&mut self.rng);
                sensed.q[i] += io.q_noise_rad * nq;
                sensed.qd[i] += io.qd_noise_radps * nqd;
            }
        }
        let desired = traj.sample(t);
        let cmd = controller.control(&sensed, &desired);
        if cmd.singular != self.was_singular {
            self.was_singular = cmd.singular;
            let (kind, detail) = if cmd.singular {
                ("singularity", "J near singular: damped inverse in use")
            } else {
                ("singularity_cleared", "J regular again")
            };
            emit_all(sinks, &mut self.sink_error, |s| s.event(t, kind, detail));
        }
        self.delay.rotate_right(1);
        self.delay[0] = cmd.tau;
        let tau_wanted = self.delay[io.delay_periods];
        let tau_applied = tau_wanted.zip_map(&io.torque_limit_nm, |tau, lim| tau.clamp(-lim, lim));
        self.saturated = tau_applied != tau_wanted;
        let (x, xd) = task_state(plant.ee_position(), plant.ee_velocity(), &q, &qd);
        let e = desired.x - x;
        let rec = Record {
            t_s: t,
            q,
            qd,
            tau_applied,
            x,
            xd,
            desired,
            e,
            e_norm: e.norm(),
            cmd,
        };
        emit_all(sinks, &mut self.sink_error, |s| s.record(&rec));
        if let Some(why) = divergence(
            &q,
            &qd,
            &cmd,
            controller.weight_l1(),
            rec.e_norm,
            self.cfg.max_error_m,
        ) {
            emit_all(sinks, &mut self.sink_error, |s| {
                s.event(t, "diverged", &why)
            });
            return Step::Diverged(why);
        }
        self.metrics.add(
            t,
            rec.e_norm,
            cmd.v.norm(),
            cmd.phi.norm(),
            tau_applied.amax(),
        );

        plant.set_torque(&tau_applied);
        let dt = self.cfg.timing.physics_dt_s;
        for _ in 0..self.cfg.timing.steps_per_control() {
            if let Some(end) = self.pulse_end
                && plant.time_s() >= end - 0.5 * dt
            {
                plant.set_external_force(Vector2::zeros());
                self.pulse_end = None;
            }
            plant.step(dt);
            self.steps += 1;
        }
        self.k += 1;
        Step::Continue
    }

    /// The summary so far.
    pub fn summary(&self, scheme: &str, diverged: bool, wall_s: f64) -> Summary {
        self.metrics
            .summary(&self.cfg.name, scheme, diverged, self.steps, wall_s)
    }
}

/// Run `controller` on `plant` along `traj` to the end; every record goes to every sink.
///
/// `stop`, when set from outside (a Ctrl-C handler), ends the run at the next control instant; the
/// sinks still get their `finish`. Sink errors end the run and are returned after `finish`.
pub fn run<const N: usize>(
    plant: &mut dyn Plant<N>,
    controller: &mut dyn Controller<N>,
    traj: &dyn Trajectory<N>,
    cfg: &RunConfig<N>,
    sinks: &mut [&mut dyn Sink<N>],
    stop: Option<&AtomicBool>,
) -> anyhow::Result<Outcome> {
    let started = std::time::Instant::now();
    let mut runner = Runner::new(cfg);
    let mut interrupted = false;
    let mut divergence = None;
    loop {
        if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            interrupted = true;
            let t = runner.time_s();
            emit_all(sinks, &mut runner.sink_error, |s| {
                s.event(
                    t,
                    "interrupted",
                    "stopped from outside before the end of the run",
                )
            });
            break;
        }
        match runner.step(plant, controller, traj, sinks) {
            Step::Continue if runner.sink_error.is_none() => {}
            Step::Continue | Step::Done => break,
            Step::Diverged(why) => {
                divergence = Some(why);
                break;
            }
        }
    }
    let summary = runner.summary(
        controller.scheme().name(),
        divergence.is_some(),
        started.elapsed().as_secs_f64(),
    );
    let mut err = runner.sink_error.take();
    emit_all(sinks, &mut err, |s| s.finish(&summary));
    if let Some(e) = err {
        return Err(e);
    }
    Ok(Outcome {
        summary,
        interrupted,
        divergence,
    })
}

/// A sink that keeps every record and event in memory (for figures and tests).
#[derive(Clone, Debug, Default)]
pub struct Recorder<const N: usize> {
    /// Every record, in order.
    pub records: Vec<Record<N>>,
    /// Every event as (t_s, kind, detail).
    pub events: Vec<(f64, String, String)>,
    /// The summary, once the run is over.
    pub summary: Option<Summary>,
}

impl<const N: usize> Sink<N> for Recorder<N> {
    fn record(&mut self, rec: &Record<N>) -> anyhow::Result<()> {
        self.records.push(*rec);
        Ok(())
    }

    fn event(&mut self, t_s: f64, kind: &str, detail: &str) -> anyhow::Result<()> {
        self.events
            .push((t_s, kind.to_string(), detail.to_string()));
        Ok(())
    }

    fn finish(&mut self, summary: &Summary) -> anyhow::Result<()> {
        self.summary = Some(summary.clone());
        Ok(())
    }
}
