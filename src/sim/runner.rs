//! The runner: sample the plant, compute the control, step the plant, hand the record to the sinks.
//!
//! The controller runs every control period T and its torque is held (zero-order hold) over the
//! T / dt physics steps in between, as on a real robot. The desired path is sampled at control
//! instants only.
//!
//! [`Runner`] is the one stepping core of armlab: a state machine for the control period that
//! every path drives, a lone run ([`run`]), the batched world of `experiment::batch`, and the
//! Python environments. [`Runner::poll`] says what the run needs next, a control instant's
//! command ([`Poll::Control`]), a physics step ([`Poll::Physics`]) or nothing more
//! ([`Poll::Done`]); the caller supplies it ([`Runner::act`], or [`Runner::before_physics_step`],
//! the plant's or the world's step, and [`Runner::after_physics_step`]). The rules of when a run
//! ends live here and nowhere else: a stop request at the next control instant, a sink error
//! at the end of its period, a divergence at the instant that finds it.

// Size: 611 lines since it became the one stepping core (Runner::poll) that the single run, the
// batched world and both Gym environments drive; its next split is the divergence and stop
// rules into sim/check.rs, where the divergence checks already are.
use super::check::{divergence, state_divergence, task_state};
use super::event::{Divergence, Event, EventKind, RunEvent};
use super::io::{Io, IoState};
use super::metrics::{Metrics, Summary};
use super::sink::{Record, Sink};
use crate::arm::VecN;
use crate::control::{Command, Controller, ControllerId, Sensed};
use crate::plant::{Payload, Plant, PlantView};
use crate::trajectory::{Desired, Trajectory};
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

/// What one control period ended in ([`Runner::step`]).
#[derive(Clone, Debug, PartialEq)]
pub enum Step {
    /// The period ran; the run goes on.
    Continue,
    /// The run reached its duration (or was stopped, or a sink failed).
    Done,
    /// The state diverged, for this reason; the run is over.
    Diverged(Divergence),
}

/// How a run ended.
#[derive(Clone, Debug, PartialEq)]
pub enum End {
    /// It reached its duration.
    Finished,
    /// It diverged, for this reason, at the instant [`Runner::act`] found it.
    Diverged(Divergence),
    /// A stop request ended it at a control instant.
    Interrupted,
    /// A sink failed; the run ended at the end of that period (the error comes from
    /// [`Runner::finish`]).
    SinkFailed,
}

/// An open control instant: what the controller is to answer.
#[derive(Clone, Copy, Debug)]
pub struct Instant<const N: usize> {
    /// The sensed state (after noise and delay).
    pub sensed: Sensed<N>,
    /// The desired state.
    pub desired: Desired<N>,
}

/// What a run needs next ([`Runner::poll`]).
#[derive(Clone, Debug)]
pub enum Poll<const N: usize> {
    /// A control instant is open: give its command with [`Runner::act`].
    Control(Instant<N>),
    /// A physics step of the period is due: [`Runner::before_physics_step`], the plant's (or the
    /// world's) step, then [`Runner::after_physics_step`].
    Physics,
    /// The run is over; close it with [`Runner::finish`].
    Done(End),
}

/// The loop's state: one run's control periods, advanced by whoever drives it.
///
/// It owns only bookkeeping (clock, events, I/O effects, metrics, and where the period stands);
/// plant, controller, path and sinks are lent to each call, so the same core runs a case alone
/// ([`run`]), as one arm of many sharing a physics world (every call needs only a
/// [`PlantView`], which an arm of a [`RapierBatch`](crate::plant::RapierBatch) is, while the
/// world steps every arm at once), or driven from outside with actions (a Gymnasium
/// environment).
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
    /// Physics steps left in the current period (0: none is due).
    left: usize,
    /// The instant opened by [`Runner::poll`] and not yet answered.
    open: Option<Instant<N>>,
    /// How the run ended, once it has.
    over: Option<End>,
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
            left: 0,
            open: None,
            over: None,
        }
    }

    /// Time of the next control instant, in s.
    pub fn time_s(&self) -> f64 {
        self.k as f64 * self.cfg.timing.control_period_s
    }

    /// ‖E‖ past which the run counts as diverged, in m.
    pub fn max_error_m(&self) -> f64 {
        self.cfg.max_error_m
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

    /// What the run needs next. Between periods (no physics step due, no instant open) this is
    /// where a run ends: a sink that failed ends it ([`End::SinkFailed`]), then a stop request
    /// ([`End::Interrupted`]), then its duration ([`End::Finished`]); otherwise the next control
    /// instant opens (its events are applied, with `controller` for the learning switches, and
    /// its state sensed) and is returned until [`Runner::act`] answers it. Asking again changes
    /// nothing.
    pub fn poll(
        &mut self,
        plant: &mut dyn PlantView<N>,
        controller: &mut dyn Controller<N>,
        traj: &dyn Trajectory<N>,
        sinks: &mut [&mut dyn Sink<N>],
        stop: Option<&AtomicBool>,
    ) -> Poll<N> {
        if let Some(end) = &self.over {
            return Poll::Done(end.clone());
        }
        if let Some(open) = self.open {
            return Poll::Control(open);
        }
        if self.left > 0 {
            return Poll::Physics;
        }
        let end = if self.sink_error.is_some() {
            Some(End::SinkFailed)
        } else if stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            Some(End::Interrupted)
        } else if self.k >= self.cfg.timing.control_steps() {
            Some(End::Finished)
        } else {
            None
        };
        if let Some(end) = end {
            self.over = Some(end.clone());
            return Poll::Done(end);
        }
        let t = self.time_s();
        self.apply_events(t, plant, controller, sinks);
        let (q_m, qd_m) = plant.sensed_state();
        let (q_s, qd_s) = self.io.sense(&q_m, &qd_m);
        let open = Instant {
            sensed: Sensed {
                t_s: t,
                q: q_s,
                qd: qd_s,
                saturated: self.saturated,
            },
            desired: traj.sample(t),
        };
        self.open = Some(open);
        Poll::Control(open)
    }

    /// Why the state of the open instant has diverged whatever the command, if it has (the
    /// tracking error, a non-finite state, a joint rate past the bound): what [`Runner::act`]
    /// will find there. An environment ends its episode on the step that led to it.
    pub fn open_divergence(&self, plant: &dyn PlantView<N>) -> Option<Divergence> {
        let open = self.open.as_ref()?;
        let (q, qd) = (plant.q(), plant.qd());
        let (x, _) = task_state(plant.ee_position(), plant.ee_velocity(), &q, &qd);
        state_divergence(&q, &qd, (open.desired.x - x).norm(), self.cfg.max_error_m)
    }

    /// Answer the open instant with the controller's command (and its own report that it
    /// failed, which ends the run): actuation, the record, the divergence check. Then the
    /// period's physics steps are due ([`Poll::Physics`]), or the run is over
    /// ([`Poll::Done`], diverged).
    ///
    /// # Panics
    /// When no instant is open ([`Runner::poll`] did not return [`Poll::Control`]).
    pub fn act(
        &mut self,
        plant: &mut dyn PlantView<N>,
        cmd: Command<N>,
        failure: Option<String>,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> Poll<N> {
        let open = self
            .open
            .take()
            .expect("act answers the instant that poll opened");
        match self.finish_instant(plant, &open.desired, cmd, failure, sinks) {
            Some(why) => {
                self.over = Some(End::Diverged(why.clone()));
                Poll::Done(End::Diverged(why))
            }
            None => {
                self.left = self.cfg.timing.steps_per_control();
                Poll::Physics
            }
        }
    }

    /// [`Runner::act`] with `controller`'s command for the open instant.
    pub fn control(
        &mut self,
        plant: &mut dyn PlantView<N>,
        controller: &mut dyn Controller<N>,
        open: &Instant<N>,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> Poll<N> {
        let cmd = controller.control(&open.sensed, &open.desired);
        let failure = controller.failure();
        self.act(plant, cmd, failure, sinks)
    }

    /// Actuation, record and divergence check; `failure` is the controller's own report that it
    /// failed, which ends the run.
    fn finish_instant(
        &mut self,
        plant: &mut dyn PlantView<N>,
        desired: &Desired<N>,
        cmd: Command<N>,
        failure: Option<String>,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> Option<Divergence> {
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
            hidden: plant.hidden(),
        };
        for s in sinks.iter_mut() {
            if let Err(err) = s.record(&rec) {
                self.sink_error.get_or_insert(err);
            }
        }
        let why = match failure.or_else(|| cmd.extra.problem()) {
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
            return Some(why);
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
        None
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

    /// After a physics step of the period: the period ends with its last one.
    pub fn after_physics_step(&mut self) {
        debug_assert!(self.left > 0, "a physics step was due");
        self.left = self.left.saturating_sub(1);
        if self.left == 0 {
            self.k += 1;
        }
    }

    /// Physics steps left in the current period (0 when none is due).
    pub fn physics_left(&self) -> usize {
        self.left
    }

    /// Physics step dt, in s.
    pub fn physics_dt_s(&self) -> f64 {
        self.cfg.timing.physics_dt_s
    }

    /// Physics steps per control period.
    pub fn steps_per_control(&self) -> usize {
        self.cfg.timing.steps_per_control()
    }

    /// One control period on a plant of its own, with `controller`: the control instant, then
    /// the physics steps of the hold (the core driven for a benchmark or a test).
    pub fn step(
        &mut self,
        plant: &mut dyn Plant<N>,
        controller: &mut dyn Controller<N>,
        traj: &dyn Trajectory<N>,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> Step {
        let dt = self.physics_dt_s();
        loop {
            match self.poll(plant, controller, traj, sinks, None) {
                Poll::Control(open) => {
                    self.control(plant, controller, &open, sinks);
                }
                Poll::Physics => {
                    self.before_physics_step(plant);
                    plant.step(dt);
                    self.after_physics_step();
                    if self.left == 0 {
                        return Step::Continue;
                    }
                }
                Poll::Done(End::Diverged(why)) => return Step::Diverged(why),
                Poll::Done(_) => return Step::Done,
            }
        }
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

    /// Close a run that ended in `end`: the `interrupted` event if it was stopped, the summary,
    /// every sink's `finish`, and the first sink error if any.
    pub fn finish(
        &mut self,
        end: End,
        wall_s: f64,
        sinks: &mut [&mut dyn Sink<N>],
    ) -> anyhow::Result<Outcome> {
        let interrupted = end == End::Interrupted;
        if interrupted {
            let t = self.time_s();
            emit_event(sinks, &mut self.sink_error, t, &RunEvent::Interrupted);
        }
        let divergence = match end {
            End::Diverged(why) => Some(why),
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
    let dt = runner.physics_dt_s();
    let end = loop {
        match runner.poll(plant, controller, traj, sinks, stop) {
            Poll::Control(open) => {
                runner.control(plant, controller, &open, sinks);
            }
            Poll::Physics => {
                runner.before_physics_step(plant);
                plant.step(dt);
                runner.after_physics_step();
            }
            Poll::Done(end) => break end,
        }
    };
    let wall_s = started.elapsed().as_secs_f64();
    runner.finish(end, wall_s, sinks)
}
