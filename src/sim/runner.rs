//! The runner: sample the plant, compute the control, step the plant, hand the record to the sinks.
//!
//! The controller runs every control period T and its torque is held (zero-order hold) over the
//! T / dt physics steps in between, as on a real robot. The desired path is sampled at control
//! instants only.

use super::event::{Divergence, Event, EventKind, RunEvent, bounds};
use super::io::{Io, IoState};
use super::metrics::{Metrics, Summary};
use super::sink::{Record, Sink};
use crate::arm::VecN;
use crate::control::{Command, Controller, ControllerId, Sensed};
use crate::plant::{Payload, Plant, PlantView};
use crate::trajectory::Trajectory;
use nalgebra::Vector2;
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

/// A run's settings besides plant, controller and path.
#[derive(Clone, Debug)]
pub struct RunConfig<const N: usize> {
    /// Scenario name, for the summary.
    pub name: String,
    /// The controller that runs, for the records and the summary.
    pub controller: ControllerId,
    /// The clock.
    pub timing: Timing,
    /// Timed events, in any order.
    pub events: Vec<Event>,
    /// Actuators and sensors.
    pub io: Io<N>,
    /// ‖E‖ past which the run counts as diverged, in m (the arm's reach: the end effector is then
    /// farther from its target than the arm is long).
    pub max_error_m: f64,
}

/// The result of a run.
#[derive(Clone, Debug)]
pub struct Outcome {
    /// The summary.
    pub summary: Summary,
    /// True when the run was stopped from outside (a signal) before its end.
    pub interrupted: bool,
    /// Why the run diverged, if it did.
    pub divergence: Option<Divergence>,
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
    e_norm: f64,
    max_error_m: f64,
) -> Option<Divergence> {
    if e_norm > max_error_m {
        return Some(Divergence::TrackingError {
            e_m: e_norm,
            limit_m: max_error_m,
        });
    }
    if !(q.iter().chain(qd.iter()).all(|x| x.is_finite())) {
        return Some(Divergence::NonFiniteState);
    }
    if !(cmd.tau.iter().chain(cmd.phi.iter()).all(|x| x.is_finite())) {
        return Some(Divergence::NonFiniteCommand);
    }
    if qd.amax() > bounds::MAX_JOINT_RATE_RADPS {
        return Some(Divergence::JointRate { radps: qd.amax() });
    }
    if !(cmd.param_l1 <= bounds::MAX_PARAM_L1) {
        return Some(Divergence::Parameters { l1: cmd.param_l1 });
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
    Diverged(Divergence),
}

/// The loop's state, advanced one control period at a time by [`Runner::step`].
///
/// It owns only bookkeeping (clock, events, I/O effects, metrics); plant, controller, path and
/// sinks are lent to each call, so the same pieces can be driven step by step (benchmarks), to
/// the end ([`run`]), or as one arm of many sharing a physics world: [`Runner::control_instant`]
/// and [`Runner::before_physics_step`] need only a [`PlantView`], which an arm of a
/// [`RapierBatch`](crate::plant::RapierBatch) is, while the world steps every arm at once.
pub struct Runner<const N: usize> {
    cfg: RunConfig<N>,
    k: usize,
    steps: u64,
    metrics: Metrics,
    next_event: usize,
    payloads: Vec<(String, Payload)>,
    payload_list: Vec<Payload>,
    pulse_end: Option<f64>,
    io: IoState<N>,
    was_singular: bool,
    saturated: bool,
    sink_error: Option<anyhow::Error>,
    /// The torque of this period while `io.delay_steps` holds the last one: set on the plant at
    /// that physics step of the period.
    pending: Option<VecN<N>>,
    /// Physics steps taken in the current control period.
    in_period: usize,
}

/// Hand an event to every sink, keeping the first error.
fn emit_event<const N: usize>(
    sinks: &mut [&mut dyn Sink<N>],
    first_error: &mut Option<anyhow::Error>,
    t_s: f64,
    event: &RunEvent,
) {
    for s in sinks.iter_mut() {
        if let Err(e) = s.event(t_s, event) {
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
            io: IoState::new(cfg.io),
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
            pending: None,
            in_period: 0,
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

    /// The first error a sink returned, if any (the run should stop).
    pub fn sink_error(&self) -> Option<&anyhow::Error> {
        self.sink_error.as_ref()
    }

    /// Apply one scheduled event to plant and controller.
    fn apply(
        &mut self,
        kind: &EventKind,
        plant: &mut dyn PlantView<N>,
        ctl: &mut dyn Controller<N>,
    ) {
        match kind {
            EventKind::AttachPayload { name, payload } => {
                self.payloads.push((name.clone(), *payload));
            }
            EventKind::DetachPayload { name } => {
                self.payloads
                    .retain(|(n, _)| name.as_ref().is_some_and(|x| x != n));
            }
            EventKind::SetFriction { joint, friction } => {
                plant.set_joint_friction(*joint, *friction);
            }
            EventKind::ForcePulse {
                force_n,
                duration_s,
            } => {
                plant.set_external_force(Vector2::from(*force_n));
                self.pulse_end = Some(self.time_s() + duration_s);
            }
            EventKind::Learning { on } => {
                if let Some(l) = ctl.learning() {
                    l.set_learning(*on);
                }
            }
        }
        if matches!(
            kind,
            EventKind::AttachPayload { .. } | EventKind::DetachPayload { .. }
        ) {
            self.payload_list.clear();
            self.payload_list
                .extend(self.payloads.iter().map(|(_, p)| *p));
            plant.set_payloads(&self.payload_list);
        }
    }

    /// Apply the events due by time `t`.
    fn apply_events(
        &mut self,
        t: f64,
        plant: &mut dyn PlantView<N>,
        controller: &mut dyn Controller<N>,
        sinks: &mut [&mut dyn Sink<N>],
    ) {
        let half_dt = 0.5 * self.cfg.timing.physics_dt_s;
        // A half-step tolerance, for event times such as 0.1 × 3.
        while self.next_event < self.cfg.events.len()
            && self.cfg.events[self.next_event].t_s <= t + half_dt
        {
            let kind = self.cfg.events[self.next_event].kind.clone();
            self.next_event += 1;
            self.apply(&kind, plant, controller);
            emit_event(sinks, &mut self.sink_error, t, &RunEvent::Scheduled(kind));
        }
    }

    /// The control instant that opens a period: events, sensing, control, actuation, the record,
    /// the divergence check. [`Step::Continue`] means the held torque is set and the period's
    /// physics steps are due ([`Runner::before_physics_step`], then [`Runner::end_period`]).
    pub fn control_instant(
        &mut self,
        plant: &mut dyn PlantView<N>,
        controller: &mut dyn Controller<N>,
        traj: &dyn Trajectory<N>,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> Step {
        let Some((sensed, desired)) = self.sense(plant, controller, traj, sinks) else {
            return Step::Done;
        };
        let cmd = controller.control(&sensed, &desired);
        let failure = controller.failure();
        self.finish_instant(plant, &desired, cmd, failure, sinks)
    }

    /// The first half of a control instant, for a controller driven from outside the loop (a
    /// Gymnasium environment): the events due, then the sensed and desired state the controller
    /// is to answer; `None` when the run has reached its duration. [`Runner::act`] completes
    /// the instant with the command.
    pub fn sense(
        &mut self,
        plant: &mut dyn PlantView<N>,
        controller: &mut dyn Controller<N>,
        traj: &dyn Trajectory<N>,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> Option<(Sensed<N>, crate::trajectory::Desired<N>)> {
        if self.k >= self.cfg.timing.control_steps() {
            return None;
        }
        let t = self.time_s();
        self.apply_events(t, plant, controller, sinks);
        let (q_s, qd_s) = self.io.sense(&plant.q(), &plant.qd());
        let sensed = Sensed {
            t_s: t,
            q: q_s,
            qd: qd_s,
            saturated: self.saturated,
        };
        Some((sensed, traj.sample(t)))
    }

    /// The second half of a control instant begun by [`Runner::sense`]: actuation of `cmd`, the
    /// record, the divergence check, as [`Runner::control_instant`] does.
    pub fn act(
        &mut self,
        plant: &mut dyn PlantView<N>,
        desired: &crate::trajectory::Desired<N>,
        cmd: Command<N>,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> Step {
        self.finish_instant(plant, desired, cmd, None, sinks)
    }

    /// Actuation, record and divergence check; `failure` is the controller's own report that it
    /// failed, which ends the run.
    fn finish_instant(
        &mut self,
        plant: &mut dyn PlantView<N>,
        desired: &crate::trajectory::Desired<N>,
        cmd: Command<N>,
        failure: Option<String>,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> Step {
        let t = self.time_s();
        let desired = *desired;
        let (q, qd) = (plant.q(), plant.qd());
        if cmd.singular != self.was_singular {
            self.was_singular = cmd.singular;
            let ev = RunEvent::Singularity {
                entered: cmd.singular,
            };
            emit_event(sinks, &mut self.sink_error, t, &ev);
        }
        let (tau_applied, saturated) = self.io.actuate(&cmd.tau);
        self.saturated = saturated;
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
            controller: self.cfg.controller,
        };
        for s in sinks.iter_mut() {
            if let Err(err) = s.record(&rec) {
                self.sink_error.get_or_insert(err);
            }
        }
        let why = match failure {
            Some(message) => Some(Divergence::ControllerFailed { message }),
            None => divergence(&q, &qd, &cmd, rec.e_norm, self.cfg.max_error_m),
        };
        if let Some(why) = why {
            emit_event(
                sinks,
                &mut self.sink_error,
                t,
                &RunEvent::Diverged(why.clone()),
            );
            return Step::Diverged(why);
        }
        self.metrics.add(
            t,
            rec.e_norm,
            cmd.v.norm(),
            cmd.phi.norm(),
            tau_applied.amax(),
        );
        self.in_period = 0;
        if self.cfg.io.delay_steps == 0 {
            plant.set_torque(&tau_applied);
        } else {
            self.pending = Some(tau_applied);
        }
        Step::Continue
    }

    /// Ready the plant for its next physics step: the period's torque once `io.delay_steps`
    /// have passed, and the end of a force pulse that is over.
    pub fn before_physics_step(&mut self, plant: &mut dyn PlantView<N>) {
        if self.in_period == self.cfg.io.delay_steps
            && let Some(tau) = self.pending.take()
        {
            plant.set_torque(&tau);
        }
        self.in_period += 1;
        let dt = self.cfg.timing.physics_dt_s;
        if let Some(end) = self.pulse_end
            && plant.time_s() >= end - 0.5 * dt
        {
            plant.set_external_force(Vector2::zeros());
            self.pulse_end = None;
        }
        self.steps += 1;
    }

    /// Close the control period whose physics steps have all been taken.
    pub fn end_period(&mut self) {
        self.k += 1;
    }

    /// Physics step dt, in s.
    pub fn physics_dt_s(&self) -> f64 {
        self.cfg.timing.physics_dt_s
    }

    /// Physics steps per control period.
    pub fn steps_per_control(&self) -> usize {
        self.cfg.timing.steps_per_control()
    }

    /// One control period: the control instant, then the physics steps of the hold.
    pub fn step(
        &mut self,
        plant: &mut dyn Plant<N>,
        controller: &mut dyn Controller<N>,
        traj: &dyn Trajectory<N>,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> Step {
        let step = self.control_instant(plant, controller, traj, sinks);
        if step != Step::Continue {
            return step;
        }
        let dt = self.physics_dt_s();
        for _ in 0..self.steps_per_control() {
            self.before_physics_step(plant);
            plant.step(dt);
        }
        self.end_period();
        Step::Continue
    }

    /// The summary so far.
    pub fn summary(&self, diverged: bool, wall_s: f64) -> Summary {
        self.metrics.summary(
            &self.cfg.name,
            self.cfg.controller,
            diverged,
            self.steps,
            wall_s,
        )
    }

    /// Close a run: the `interrupted` event if it was stopped, the summary, every sink's
    /// `finish`, and the first sink error if any.
    pub fn finish(
        &mut self,
        end: Step,
        interrupted: bool,
        wall_s: f64,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> anyhow::Result<Outcome> {
        if interrupted {
            let t = self.time_s();
            emit_event(sinks, &mut self.sink_error, t, &RunEvent::Interrupted);
        }
        let divergence = match end {
            Step::Diverged(why) => Some(why),
            _ => None,
        };
        let summary = self.summary(divergence.is_some(), wall_s);
        let mut err = self.sink_error.take();
        for s in sinks.iter_mut() {
            if let Err(e) = s.finish(&summary) {
                err.get_or_insert(e);
            }
        }
        if let Some(e) = err {
            return Err(e);
        }
        Ok(Outcome {
            summary,
            interrupted,
            divergence,
        })
    }
}

/// Run `controller` on `plant` along `traj` to the end; every record goes to every sink.
///
/// `stop`, when set from outside (a signal handler), ends the run at the next control instant; the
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
    let end = loop {
        if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            interrupted = true;
            break Step::Done;
        }
        match runner.step(plant, controller, traj, sinks) {
            Step::Continue if runner.sink_error.is_none() => {}
            other => break other,
        }
    };
    let wall_s = started.elapsed().as_secs_f64();
    runner.finish(end, interrupted, wall_s, sinks)
}
