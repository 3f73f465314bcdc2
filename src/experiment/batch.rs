//! [`run_many`](super::run_many)'s batched path: many cases share one rapier world per thread.
//!
//! Cases are grouped by the physics settings a world holds for all its arms ([`WorldKey`]: dt,
//! substeps, PGS iterations, gravity). Each worker thread keeps one [`RapierBatch`] of up to B
//! arms and refills it from its group's queue as cases end (each group's cases are dealt
//! round-robin to the workers, and a worker left with no case of its own takes from the
//! others'), so the world stays full and only B cases per thread are ever in flight (memory
//! stays flat in the number of cases). The world steps once per physics step for all its arms; each arm's
//! [`Runner`] opens its own control periods, so cases with different control periods, durations
//! or events share a world. A case that ends or diverges leaves the world at once, one that is
//! stopped or whose sink fails at its next control instant or period end, and then costs nothing
//! more.
//!
//! Every arm's physics is bit-identical to the same case in a world of its own (see
//! [`crate::plant::batch`]); results therefore do not depend on B, on the thread count or on
//! which cases happened to share a world.
//!
//! Each arm is one [`Runner`], the stepping core [`crate::sim::run`] drives for a lone case: it
//! says when its instant is due, ends it on a stop request, a sink error or a divergence. The
//! instants that open together in a world are answered together: the arms of a controller
//! with a batched form ([`crate::registry::batch`]) in one call per controller, the others one
//! by one.

use super::{Case, CaseResult, CaseSinks, Panics, Parallel};
use crate::control::{Command, Controller};
use crate::plant::{ArmId, RapierBatch, WorldKey};
use crate::registry::{BatchArm, BatchControl, ControllerSpec};
use crate::sim::{End, Instant as Open, Outcome, Poll, Runner};
use crate::trajectory::Trajectory;
use rayon::prelude::*;
use std::collections::BTreeMap;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

/// Arms per world per thread when [`Parallel::batch`] is 0.
///
/// The cost per arm-step falls with B and flattens past a few dozen arms (README,
/// "Performance"); 32 takes most of the gain while a 2-thread machine still gets two full
/// worlds from a sweep of 64 cases.
pub const DEFAULT_BATCH: usize = 32;

/// A list of cases that workers take from the front of, one at a time.
struct Queue {
    /// Indices into the cases, in case order.
    cases: Vec<usize>,
    /// The next position in `cases` to start.
    next: AtomicUsize,
}

impl Queue {
    fn take(&self) -> Option<usize> {
        let k = self.next.fetch_add(1, Ordering::Relaxed);
        self.cases.get(k).copied()
    }
}

/// The cases of one world key, dealt round-robin into one queue per worker.
struct Group {
    key: WorldKey,
    /// Worker j's queue is `queues[j]`; a worker whose own queue is empty takes from the
    /// others'.
    queues: Vec<Queue>,
    /// Arms per world for this group: B, or fewer so that every worker gets some.
    slots: usize,
}

impl Group {
    /// The next case for worker `j`: from its own queue, else from another's, whose cases would
    /// otherwise wait for a free slot in that worker's world (so that a worker whose cases ended
    /// early, by diverging say, neither sits idle nor runs a half-empty world).
    fn take(&self, j: usize) -> Option<usize> {
        let n = self.queues.len();
        (0..n).find_map(|d| self.queues[(j + d) % n].take())
    }
}

/// One case in flight: its arm in the world and everything its runner is lent.
struct Flight<'c, const N: usize, S> {
    index: usize,
    arm: ArmId,
    runner: Runner<N>,
    spec: &'c ControllerSpec,
    controller: Box<dyn Controller<N> + Send>,
    traj: Box<dyn Trajectory<N> + Send + Sync>,
    sinks: S,
    /// Its open control instant, while one waits for its command.
    due: Option<Open<N>>,
    /// Its command for that instant, when a batched call gave it.
    command: Option<Command<N>>,
    /// This case's share of the wall time of the world steps it took part in, in s.
    wall_s: f64,
}

impl<const N: usize, S: CaseSinks<N>> Flight<'_, N, S> {
    /// Close the run: its sinks' `finish`, its outcome.
    fn finish(mut self, end: End) -> anyhow::Result<(Outcome, S)> {
        let outcome = self
            .runner
            .finish(end, self.wall_s, &mut self.sinks.sinks())?;
        Ok((outcome, self.sinks))
    }
}

/// Run `cases` batched, B arms per world, on the current rayon pool; results in case order, with
/// `None` for the cases a stop request kept from starting.
pub(super) fn run_batched<const N: usize, S, F>(
    cases: &[Case<'_>],
    par: Parallel<'_>,
    batch: usize,
    make: &F,
    panics: &Panics,
) -> Vec<CaseResult<S>>
where
    S: CaseSinks<N>,
    F: Fn(usize) -> anyhow::Result<S> + Sync,
{
    let lanes = rayon::current_num_threads().min(cases.len()).max(1);
    let mut by_key: BTreeMap<WorldKey, Vec<usize>> = BTreeMap::new();
    for (i, c) in cases.iter().enumerate() {
        by_key.entry(c.scenario.world_key()).or_default().push(i);
    }
    let groups: Vec<Group> = by_key
        .into_iter()
        .map(|(key, cases)| Group {
            key,
            slots: batch.min(cases.len().div_ceil(lanes)).max(1),
            // Dealt round-robin, so that equal cases give every worker equal work.
            queues: (0..lanes)
                .map(|j| Queue {
                    cases: cases.iter().skip(j).step_by(lanes).copied().collect(),
                    next: AtomicUsize::new(0),
                })
                .collect(),
        })
        .collect();
    let done: Vec<Vec<(usize, CaseResult<S>)>> = (0..lanes)
        .into_par_iter()
        .map(|j| {
            let mut out = Vec::new();
            for g in &groups {
                // A panic in a world loses the cases in it (the call fails) and stops the
                // others at their next control instant.
                panics.catch(|| lane::<N, S, F>(cases, g, j, par, panics, make, &mut out));
            }
            out
        })
        .collect();
    let mut results: Vec<CaseResult<S>> = (0..cases.len()).map(|_| None).collect();
    for (i, r) in done.into_iter().flatten() {
        results[i] = r;
    }
    results
}

/// Start case `i`: its sinks, its arm in `world`, its controller, path and runner.
fn start<'c, const N: usize, S, F>(
    cases: &[Case<'c>],
    i: usize,
    world: &mut RapierBatch<N>,
    make: &F,
) -> anyhow::Result<Flight<'c, N, S>>
where
    F: Fn(usize) -> anyhow::Result<S>,
{
    let c = cases[i];
    let sc = super::drawn_case(c)?;
    // The controller before the sinks, so that one that refuses to be built leaves no log.
    let controller = c.controller.build::<N>(&sc)?;
    let sinks = make(i)?;
    Ok(Flight {
        index: i,
        arm: world.insert(sc.arm_spec()),
        runner: Runner::new(&sc.run_config(c.controller.id())),
        spec: c.controller,
        controller,
        traj: sc.trajectory(),
        sinks,
        due: None,
        command: None,
        wall_s: 0.0,
    })
}

/// Worker `worker`'s share of a group: a world of up to `g.slots` arms, refilled from the group's
/// queues, stepped until they are empty and the world has drained.
///
/// Each pass is one physics step of the world: every arm's runner is polled (a case that is over
/// leaves the world), the control instants that are due are answered ([`answer`]), then every
/// arm's pre-step bookkeeping, the world's step, and every arm's post-step bookkeeping.
fn lane<'c, const N: usize, S, F>(
    cases: &[Case<'c>],
    g: &Group,
    worker: usize,
    par: Parallel<'_>,
    panics: &Panics,
    make: &F,
    out: &mut Vec<(usize, CaseResult<S>)>,
) where
    S: CaseSinks<N>,
    F: Fn(usize) -> anyhow::Result<S>,
{
    let stopped = || par.stop.is_some_and(|s| s.load(Ordering::Relaxed)) || panics.seen();
    let mut done = |i: usize, r: anyhow::Result<(Outcome, S)>| {
        out.push((i, Some(r)));
        if let Some(p) = par.progress {
            p();
        }
    };
    let mut world = RapierBatch::<N>::new(g.key);
    let mut flights: Vec<Flight<'c, N, S>> = Vec::with_capacity(g.slots);
    let mut batches = Batches::default();
    loop {
        while flights.len() < g.slots && !stopped() {
            let Some(i) = g.take(worker) else { break };
            match start(cases, i, &mut world, make) {
                Ok(f) => flights.push(f),
                Err(e) => done(i, Err(e)),
            }
        }
        if flights.is_empty() {
            return;
        }
        if let Some(peak) = par.peak_arms {
            peak.fetch_max(flights.len(), Ordering::Relaxed);
        }
        let started = Instant::now();
        let stop = stopped().then_some(&STOPPED);
        for f in flights.iter_mut() {
            if let Poll::Control(open) = f.runner.poll(
                &mut live(&mut world, f.arm),
                f.controller.as_mut(),
                f.traj.as_ref(),
                &mut f.sinks.sinks(),
                stop,
            ) {
                f.due = Some(open);
            }
        }
        answer(&mut flights, &mut world, &mut batches);
        let mut j = 0;
        while j < flights.len() {
            let f = &mut flights[j];
            let polled = f.runner.poll(
                &mut live(&mut world, f.arm),
                f.controller.as_mut(),
                f.traj.as_ref(),
                &mut f.sinks.sinks(),
                stop,
            );
            match polled {
                Poll::Done(end) => {
                    let f = flights.swap_remove(j);
                    world.remove(f.arm).expect(FLIGHT);
                    done(f.index, f.finish(end));
                }
                _ => j += 1,
            }
        }
        if flights.is_empty() {
            continue;
        }
        for f in flights.iter_mut() {
            f.runner.before_physics_step(&mut live(&mut world, f.arm));
        }
        world.step();
        let share = started.elapsed().as_secs_f64() / flights.len() as f64;
        for f in flights.iter_mut() {
            f.wall_s += share;
            f.runner.after_physics_step();
        }
    }
}

/// Why a flight's arm is always in its world: a flight holds the id its own insert returned, and
/// the arm leaves only when the flight ends.
const FLIGHT: &str = "a flight's arm is in its world until the flight ends";

/// The arm of a flight in flight.
fn live<const N: usize>(world: &mut RapierBatch<N>, id: ArmId) -> crate::plant::BatchArm<'_, N> {
    world.arm(id).expect(FLIGHT)
}

/// A stop flag that is set: what a lane hands its runners once it must stop.
static STOPPED: std::sync::atomic::AtomicBool = std::sync::atomic::AtomicBool::new(true);

/// The batched forms a lane has made, one per controller that has one (by the address of its
/// spec), kept for the lane's life.
#[derive(Default)]
struct Batches<const N: usize> {
    made: Vec<(usize, Option<Box<dyn BatchControl<N>>>)>,
}

impl<const N: usize> Batches<N> {
    /// The batched form of `spec`, made on first use; `None` when it has none.
    fn of(&mut self, spec: &ControllerSpec) -> Option<&mut Box<dyn BatchControl<N>>> {
        let key = spec as *const ControllerSpec as usize;
        let at = match self.made.iter().position(|(k, _)| *k == key) {
            Some(at) => at,
            None => {
                self.made.push((key, spec.batch::<N>()));
                self.made.len() - 1
            }
        };
        self.made[at].1.as_mut()
    }
}

/// Answer every due control instant of a world: first, for each controller with a batched
/// form, all of its arms that are due in one call; then every other due arm by its own
/// controller. Each arm's runner then acts on its command, as a lone run's would.
fn answer<const N: usize, S: CaseSinks<N>>(
    flights: &mut [Flight<'_, N, S>],
    world: &mut RapierBatch<N>,
    batches: &mut Batches<N>,
) {
    let mut first = 0;
    while let Some(k) =
        (first..flights.len()).find(|&k| flights[k].due.is_some() && flights[k].command.is_none())
    {
        first = k + 1;
        let spec = flights[k].spec;
        let Some(batch) = batches.of(spec) else {
            continue;
        };
        let mut arms: Vec<BatchArm<'_, N>> = flights[k..]
            .iter_mut()
            .filter(|f| f.due.is_some() && std::ptr::eq(f.spec, spec))
            .map(|f| {
                let open = f.due.expect("due");
                BatchArm {
                    controller: f.controller.as_mut(),
                    sensed: open.sensed,
                    desired: open.desired,
                    command: Command::torque(crate::arm::VecN::zeros()),
                }
            })
            .collect();
        batch.control_batch(&mut arms);
        let commands: Vec<Command<N>> = arms.into_iter().map(|a| a.command).collect();
        let mine = flights[k..]
            .iter_mut()
            .filter(|f| f.due.is_some() && std::ptr::eq(f.spec, spec));
        for (f, c) in mine.zip(commands) {
            f.command = Some(c);
        }
    }
    for f in flights.iter_mut() {
        let Some(open) = f.due.take() else { continue };
        let mut arm = live(world, f.arm);
        match f.command.take() {
            Some(cmd) => {
                let failure = f.controller.failure();
                f.runner.act(&mut arm, cmd, failure, &mut f.sinks.sinks());
            }
            None => {
                f.runner
                    .control(&mut arm, f.controller.as_mut(), &open, &mut f.sinks.sinks());
            }
        }
    }
}
