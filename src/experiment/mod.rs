//! Experiments built from scenarios: one run, and many runs in parallel through the one
//! [`run_many`] that every multi-run command shares (compare, robustness, sweeps, reproduce,
//! benchmarks).
//!
//! - [`batch`]: how [`run_many`] runs many cases in one rapier world per thread;
//! - [`basis`]: training Neural-Fly's basis on armlab's own runs over randomised conditions;
//! - [`robustness`]: every controller on every scenario of a suite;
//! - [`sweep`]: sweep files, their cases, shards and merging;
//! - [`margins`]: the working interval of the rate of every learning controller on every scenario of a
//!   suite;
//! - [`tune`]: one rate per learning controller for a whole suite, with a margin to the stability edge;
//! - [`front`]: every rate judged on a tuning and a held-out suite, and the margin–regret front;
//! - [`claims`]: the paper's claims and the README's headline verdicts, decided in one place;
//! - [`paper`]: every controller recorded on one scenario, and the evidence for the claims.

/// Kept here for the Python bindings, which start their pool's workers with it.
pub use crate::platform::spawn_worker;
pub mod basis;
pub mod batch;
pub mod benchmark;
pub mod claims;
pub mod front;
pub mod margins;
pub mod paper;
pub mod robustness;
pub mod sweep;
pub mod tune;

use crate::error::{Error, Result};
use crate::registry::ControllerSpec;
use crate::scenario::Scenario;
use crate::sim::{Outcome, Sink, Summary, run};
use rayon::prelude::*;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// Run one controller on a scenario's rapier plant of N links, feeding `sinks`: bad input (the
/// controller's table, or a scenario it cannot run on, N not the scenario's included) is refused
/// before the run starts.
pub fn run_scenario<const N: usize>(
    sc: &Scenario,
    controller: &ControllerSpec,
    sinks: &mut [&mut dyn Sink<N>],
    stop: Option<&AtomicBool>,
) -> Result<Outcome> {
    same_links::<N>(sc)?;
    controller.check(sc).map_err(|b| sc.refuse(&b))?;
    let sc = sc.drawn()?;
    controller.check(&sc).map_err(|b| sc.refuse(&b))?;
    let built = controller.build::<N>(&sc)?;
    run_built(&sc, controller, built, sinks, stop)
}

/// An error unless `sc` is an arm of N links.
fn same_links<const N: usize>(sc: &Scenario) -> Result<()> {
    if sc.links() == N {
        Ok(())
    } else {
        Err(Error::input(format!(
            "scenario `{}` is an arm of {} links, run as one of {N}",
            sc.name,
            sc.links()
        )))
    }
}

/// Run a controller already built from `controller` on a scenario's rapier plant.
fn run_built<const N: usize>(
    sc: &Scenario,
    controller: &ControllerSpec,
    mut built: crate::registry::Built<N>,
    sinks: &mut [&mut dyn Sink<N>],
    stop: Option<&AtomicBool>,
) -> Result<Outcome> {
    let mut plant = sc.rapier_plant::<N>();
    let traj = sc.trajectory::<N>();
    Ok(run(
        &mut plant,
        built.as_mut(),
        traj.as_ref(),
        &sc.run_config(controller.id()),
        sinks,
        stop,
    )?)
}

/// The summary of one run without sinks, on an arm of any number of links.
pub fn summarize(sc: &Scenario, controller: &ControllerSpec) -> Result<Summary> {
    crate::with_links!(sc.links(), |N| Ok(run_scenario::<N>(
        sc,
        controller,
        &mut [],
        None
    )?
    .summary))
}

/// One run of many: a scenario and the controller to run on it.
#[derive(Clone, Copy, Debug)]
pub struct Case<'a> {
    /// The scenario.
    pub scenario: &'a Scenario,
    /// The controller.
    pub controller: &'a ControllerSpec,
}

impl<'a> Case<'a> {
    /// `controller` on `scenario`.
    pub fn new(scenario: &'a Scenario, controller: &'a ControllerSpec) -> Self {
        Self {
            scenario,
            controller,
        }
    }
}

/// Check every case before any runs (each scenario and controller pair once): the first bad
/// input is returned, and nothing has run or been written.
pub fn check_cases(cases: &[Case<'_>]) -> Result<()> {
    let mut seen: std::collections::HashSet<(usize, usize)> = Default::default();
    for c in cases {
        let key = (
            c.scenario as *const Scenario as usize,
            c.controller as *const ControllerSpec as usize,
        );
        if seen.insert(key) {
            c.controller
                .check(c.scenario)
                .map_err(|b| c.scenario.refuse(&b))?;
        }
    }
    Ok(())
}

/// How [`run_many`] runs its cases.
#[derive(Clone, Copy, Default)]
pub struct Parallel<'a> {
    /// Worker threads; 0 uses the current rayon pool (all cores by default).
    pub threads: usize,
    /// Called once after each case, from the thread that ran it.
    pub progress: Option<&'a (dyn Fn() + Sync)>,
    /// When set from outside (a signal handler), every running case stops at its next control
    /// instant, finalising its sinks, and cases not yet started are not run.
    pub stop: Option<&'a AtomicBool>,
    /// Cases sharing one rapier world per thread (B); 0 picks [`batch::DEFAULT_BATCH`], 1 gives
    /// every case a world of its own. Results are the same for every B.
    pub batch: usize,
    /// When set, raised to the most arms any one rapier world of this call held at once:
    /// evidence that cases did share worlds (their results cannot show it, being identical).
    pub peak_arms: Option<&'a std::sync::atomic::AtomicUsize>,
}

impl Parallel<'_> {
    /// The batch size in effect: [`Parallel::batch`], with 0 read as [`batch::DEFAULT_BATCH`].
    pub fn batch_size(&self) -> usize {
        match self.batch {
            0 => batch::DEFAULT_BATCH,
            b => b,
        }
    }
}

/// Most sinks one case may have (a recorder, a log, a live view and a progress bar are four).
pub const MAX_CASE_SINKS: usize = 8;

/// One case's sinks as the runner takes them: on the stack, so that handing them to the runner
/// at every control instant allocates nothing (`tests/alloc.rs`).
pub type SinkList<'a, const N: usize> = arrayvec::ArrayVec<&'a mut dyn Sink<N>, MAX_CASE_SINKS>;

/// The sinks of one case of an arm of N links, made on the thread that runs it and handed back
/// with its outcome.
pub trait CaseSinks<const N: usize>: Send {
    /// The sinks, in the order they receive each record (at most [`MAX_CASE_SINKS`]; a
    /// combination with more panics, which `run_many` reports as the case's error).
    fn sinks(&mut self) -> SinkList<'_, N>;
}

impl<const N: usize> CaseSinks<N> for () {
    fn sinks(&mut self) -> SinkList<'_, N> {
        SinkList::new()
    }
}

impl<const N: usize, S: Sink<N> + Send> CaseSinks<N> for S {
    fn sinks(&mut self) -> SinkList<'_, N> {
        let mut v = SinkList::new();
        v.push(self as &mut dyn Sink<N>);
        v
    }
}

impl<const N: usize, A: CaseSinks<N>, B: CaseSinks<N>> CaseSinks<N> for (A, B) {
    fn sinks(&mut self) -> SinkList<'_, N> {
        let mut v = self.0.sinks();
        v.extend(self.1.sinks());
        v
    }
}

impl<const N: usize, A: CaseSinks<N>> CaseSinks<N> for Option<A> {
    fn sinks(&mut self) -> SinkList<'_, N> {
        self.as_mut().map(|a| a.sinks()).unwrap_or_default()
    }
}

/// What happened to one case of [`run_many`]: its outcome and its sinks, or why it could not
/// run (its sinks failed), or `None` when a stop request came before it started.
pub type CaseResult<S> = Option<anyhow::Result<(Outcome, S)>>;

/// Run every case on a thread pool, each with the sinks `make(i)` builds for case `i`; results
/// come back in the order of `cases`, so the output is the same on any number of threads and for
/// any batch size.
///
/// By default up to [`batch::DEFAULT_BATCH`] cases share one rapier world per thread (see
/// [`batch`]); with [`Parallel::batch`] = 1 each case gets a world of its own.
///
/// Every case is checked first ([`check_cases`]): bad input is refused before anything runs.
///
/// ```
/// use armlab::experiment::{Case, Parallel, run_many};
/// use armlab::registry::Registry;
/// use armlab::scenario::Scenario;
/// use armlab::sim::Recorder;
/// let mut sc = Scenario::paper();
/// sc.timing.duration_s = 0.5;
/// let reg = Registry::builtin();
/// let cases = ["ct", "u"].map(|name| Case::new(&sc, reg.get(name).unwrap()));
/// // A recorder per case, made on the thread that runs it and handed back.
/// let out = run_many::<2, _, _>(&cases, Parallel::default(), |_| Ok(Recorder::<2>::default())).unwrap();
/// let (outcome, rec) = out[1].as_ref().unwrap().as_ref().unwrap();
/// assert_eq!(rec.records.len(), 50);
/// assert_eq!(outcome.summary.controller, "u");
/// ```
pub fn run_many<const N: usize, S, F>(
    cases: &[Case<'_>],
    par: Parallel<'_>,
    make: F,
) -> Result<Vec<CaseResult<S>>>
where
    S: CaseSinks<N>,
    F: Fn(usize) -> anyhow::Result<S> + Sync,
{
    cases.iter().try_for_each(|c| same_links::<N>(c.scenario))?;
    check_cases(cases)?;
    let panics = Panics::default();
    let one = |i: usize| -> CaseResult<S> {
        if par
            .stop
            .is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed))
            || panics.seen()
        {
            return None;
        }
        let c = cases[i];
        // The controller before the sinks, so that one that refuses to be built leaves no log.
        let result = drawn_case(c).map_err(anyhow::Error::from).and_then(|sc| {
            let built = c.controller.build::<N>(&sc)?;
            let mut sinks = make(i)?;
            let outcome = run_built(&sc, c.controller, built, &mut sinks.sinks(), par.stop)?;
            Ok((outcome, sinks))
        });
        if let Some(p) = par.progress {
            p();
        }
        Some(result)
    };
    let batch = par.batch_size();
    let all = || -> Vec<CaseResult<S>> {
        if batch == 1 {
            (0..cases.len())
                .into_par_iter()
                .map(|i| panics.catch(|| one(i)).flatten())
                .collect()
        } else {
            batch::run_batched(cases, par, batch, &make, &panics)
        }
    };
    let results = if par.threads == 0 {
        all()
    } else {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(par.threads)
            .spawn_handler(crate::platform::spawn_with_headroom)
            .build()
            .map_err(|e| {
                Error::input(format!("cannot start {} worker threads: {e}", par.threads))
            })?;
        pool.install(all)
    };
    panics.into_result()?;
    Ok(results)
}

/// The first panic of a call's worker threads, kept as an error for the caller: a panic inside
/// one case (a bug, in armlab or in a user's controller) fails the call, stops the cases not
/// yet started and, in a batched world, those sharing the world, but never tears down the
/// thread pool nor leaves the caller waiting.
#[derive(Default)]
pub(crate) struct Panics {
    first: std::sync::Mutex<Option<String>>,
    seen: AtomicBool,
}

impl Panics {
    /// `f()`, or `None` after keeping its panic's message.
    pub(crate) fn catch<T>(&self, f: impl FnOnce() -> T) -> Option<T> {
        match std::panic::catch_unwind(std::panic::AssertUnwindSafe(f)) {
            Ok(v) => Some(v),
            Err(payload) => {
                let msg = panic_message(payload.as_ref());
                let mut first = self.first.lock().unwrap_or_else(|p| p.into_inner());
                first.get_or_insert(msg);
                self.seen.store(true, std::sync::atomic::Ordering::SeqCst);
                None
            }
        }
    }

    /// True once a worker has panicked.
    pub(crate) fn seen(&self) -> bool {
        self.seen.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// The first panic as an error, if there was one.
    fn into_result(self) -> Result<()> {
        match self.first.into_inner().unwrap_or_else(|p| p.into_inner()) {
            Some(msg) => Err(Error::Run(anyhow::anyhow!(
                "a worker thread panicked: {msg} (a bug: please report it with the scenario)"
            ))),
            None => Ok(()),
        }
    }
}

/// The message a panic was raised with (a `&str` or a `String`; anything else is unnamed).
pub fn panic_message(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}

/// The scenario a case runs on: its own, with its `[randomize]` draws for its seed (see
/// [`Scenario::drawn`]), checked again for its controller.
pub(crate) fn drawn_case<'a>(c: Case<'a>) -> Result<std::borrow::Cow<'a, Scenario>> {
    let sc = c.scenario.drawn()?;
    if !sc.drawn_values().is_empty() {
        c.controller.check(&sc).map_err(|b| sc.refuse(&b))?;
    }
    Ok(sc)
}

/// The summaries of `cases`, run without sinks in parallel; the cases may be arms of different
/// numbers of links (each number's cases run together, and come back in the order given).
pub fn summarize_many(cases: &[Case<'_>], par: Parallel<'_>) -> Result<Vec<Option<Summary>>> {
    check_cases(cases)?;
    let mut out: Vec<Option<Summary>> = vec![None; cases.len()];
    for n in crate::scenario::SUPPORTED_LINKS {
        let (index, mine): (Vec<usize>, Vec<Case<'_>>) = cases
            .iter()
            .enumerate()
            .filter(|(_, c)| c.scenario.links() == n)
            .map(|(i, c)| (i, *c))
            .unzip();
        if mine.is_empty() {
            continue;
        }
        let got = crate::with_links!(n, |N| run_many::<N, (), _>(&mine, par, |_| Ok(())))?;
        for (i, r) in index.into_iter().zip(got) {
            out[i] = r
                .map(|r| r.map(|(o, _)| o.summary).map_err(case_error))
                .transpose()?;
        }
    }
    Ok(out)
}

/// A case's error as the library's: bad input stays bad input (a controller that refused to be
/// built), anything else is a failed run.
pub fn case_error(e: anyhow::Error) -> Error {
    match e.downcast::<Error>() {
        Ok(err) => err,
        Err(e) => Error::Run(e),
    }
}

/// The summaries of `cases`, each run with the sinks `make(i)` builds: an error if any case
/// failed, was stopped before it started, or was interrupted while running (its sinks were still
/// finalised).
pub fn summaries_with<const N: usize, S, F>(
    cases: &[Case<'_>],
    par: Parallel<'_>,
    make: F,
) -> Result<Vec<Summary>>
where
    S: CaseSinks<N>,
    F: Fn(usize) -> anyhow::Result<S> + Sync,
{
    let mut out = Vec::with_capacity(cases.len());
    for (r, c) in run_many::<N, S, F>(cases, par, make)?
        .into_iter()
        .zip(cases)
    {
        let what = || format!("{} on {}", c.controller.name(), c.scenario.name);
        let r = r.ok_or_else(|| Error::interrupted(format!("{} did not run", what())))?;
        let (outcome, _) = r.map_err(|e| match case_error(e) {
            Error::Input(m) => Error::Input(format!("{}: {m}", what())),
            other => Error::Run(anyhow::Error::from(other).context(what())),
        })?;
        if outcome.interrupted {
            return Err(Error::interrupted(format!(
                "{} was cut short; its outputs were finalised",
                what()
            )));
        }
        out.push(outcome.summary);
    }
    Ok(out)
}

/// Every controller of `controllers` on one scenario, as cases for [`run_many`], in order.
pub fn every_controller<'a>(
    sc: &'a Scenario,
    controllers: &'a [Arc<ControllerSpec>],
) -> Vec<Case<'a>> {
    controllers.iter().map(|c| Case::new(sc, c)).collect()
}

/// Every controller of `controllers` on the same scenario, in order, run in parallel.
pub fn compare(sc: &Scenario, controllers: &[Arc<ControllerSpec>]) -> Result<Vec<Summary>> {
    let cases = every_controller(sc, controllers);
    crate::with_links!(sc.links(), |N| summaries_with::<N, (), _>(
        &cases,
        Parallel::default(),
        |_| Ok(())
    ))
}
