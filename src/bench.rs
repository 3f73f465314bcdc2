//! `armlab bench`: what this machine does, as steps per second and ratios measured in one run.
//!
//! Setup: the paper scenario at 1 kHz control with a 1 ms physics step, so that every physics step
//! includes a controller call (the hardest case for overhead). Each figure is the median of several
//! repetitions, interleaved so that drift and noise hit every item alike.

use crate::arm::VecN;
use crate::plant::{AnalyticArm, Plant};
use crate::registry::{ControllerSpec, Registry};
use crate::scenario::{LINKS, PAPER_TOML, Scenario};

/// The three-link scenario, embedded so that `armlab bench` runs with no file.
pub const THREE_LINK_TOML: &str = include_str!("../scenarios/three_link.toml");
use crate::sim::{Runner, Sink, Step};
use serde::Serialize;

pub mod structural;
use std::collections::BTreeMap;
use std::time::Instant;

/// The benchmark's results; field names are stable (the `--json` output).
#[derive(Clone, Debug, Serialize)]
pub struct BenchReport {
    /// The RK4 analytic plant alone, physics steps per second.
    pub rk4_plant_steps_per_s: f64,
    /// The rapier plant alone (default 4 substeps), steps per second.
    pub rapier_plant_steps_per_s: f64,
    /// The closed loop at 1 kHz control, steps per second, by controller.
    pub loop_steps_per_s: BTreeMap<String, f64>,
    /// Loop / rapier-alone steps per second by controller, each the median of its ratios to the
    /// plant measured in the same repetition.
    pub loop_over_rapier_by_controller: BTreeMap<String, f64>,
    /// The closed loop (scheme u) with MCAP logging of every control instant, steps per second.
    pub loop_logged_steps_per_s: f64,
    /// Sweep throughput on one thread, a rapier world per case (`--batch 1`), cases per second.
    pub sweep_cases_per_s_1_thread: f64,
    /// Sweep throughput on all threads, a rapier world per case, cases per second.
    pub sweep_cases_per_s_all_threads: f64,
    /// Sweep throughput on one thread, `batch_size` cases per world (the default), cases per second.
    pub sweep_cases_per_s_batched_1_thread: f64,
    /// Sweep throughput on all threads, `batch_size` cases per world per thread, cases per second.
    pub sweep_cases_per_s_batched_all_threads: f64,
    /// Cases sharing one rapier world per thread in the batched figures.
    pub batch_size: usize,
    /// Threads used for the all-threads figures.
    pub threads: usize,
    /// The lowest over the controllers of loop / rapier-alone steps per second, each the median of
    /// its ratios to the plant measured in the same repetition (target ≥ 0.9).
    pub loop_over_rapier: f64,
    /// Logged / unlogged loop steps per second for scheme u: the median over back-to-back pairs
    /// (target ≥ 0.9).
    pub logged_over_loop: f64,
    /// Batched / unbatched sweep throughput on one thread: the gain per core of sharing a world
    /// (target ≥ 1.5).
    pub batched_over_unbatched: f64,
    /// All-threads / one-thread throughput of the batched sweep, the default (target ≥ 1.8 on 2
    /// cores).
    pub sweep_scaling: f64,
    /// All-threads / one-thread throughput of the unbatched sweep.
    pub sweep_scaling_unbatched: f64,
    /// The margins workload on all threads, runs per second: the four NN schemes on 16 s paper
    /// runs (as in the robustness suite) over a grid of one η per decade and its refinement, so
    /// that divergence cuts runs short as it does in `armlab margins`.
    pub margins_runs_per_s: f64,
    /// The same plant, loop and batched-sweep figures on the three-link arm
    /// (scenarios/three_link.toml at the same 1 kHz), measured in the same repetitions.
    pub three_link: ThreeLinkReport,
    /// The structural effects' cost per physics step against the rigid arm's (the plant alone,
    /// and an arm of a world of several), measured in the same repetitions.
    pub structural: Vec<structural::EffectCost>,
    /// Peak RSS of a short logged run, in MB (filled in by the CLI, which measures a child).
    pub peak_rss_mb_short: Option<f64>,
    /// Peak RSS of a 10× longer logged run, in MB.
    pub peak_rss_mb_long: Option<f64>,
}

/// The three-link figures of [`BenchReport`], with their ratios to the two-link ones.
#[derive(Clone, Debug, Serialize)]
pub struct ThreeLinkReport {
    /// The RK4 analytic plant alone, physics steps per second.
    pub rk4_plant_steps_per_s: f64,
    /// The rapier plant alone, steps per second.
    pub rapier_plant_steps_per_s: f64,
    /// The closed loop at 1 kHz control, steps per second, by controller.
    pub loop_steps_per_s: BTreeMap<String, f64>,
    /// Sweep throughput on all threads, batched (the default), cases per second.
    pub sweep_cases_per_s_batched_all_threads: f64,
    /// Three-link / two-link rapier plant steps per second (paired within each repetition).
    pub rapier_over_two_link: f64,
    /// Three-link / two-link closed-loop steps per second, by controller.
    pub loop_over_two_link: BTreeMap<String, f64>,
    /// Three-link / two-link batched sweep throughput.
    pub sweep_over_two_link: f64,
}

/// The benchmark scenario: the paper's, at 1 kHz control and a 1 ms physics step.
pub fn scenario(duration_s: f64) -> Scenario {
    at_1khz(PAPER_TOML, "<built-in paper.toml>", duration_s)
}

/// The three-link benchmark scenario: scenarios/three_link.toml, at 1 kHz control.
pub fn three_link_scenario(duration_s: f64) -> Scenario {
    at_1khz(THREE_LINK_TOML, "<built-in three_link.toml>", duration_s)
}

fn at_1khz(text: &str, name: &str, duration_s: f64) -> Scenario {
    Scenario::parse(
        text,
        name,
        &[
            "timing.control_period_s=0.001".into(),
            "timing.physics_dt_s=0.001".into(),
            format!("timing.duration_s={duration_s:?}"),
        ],
    )
    .expect("the benchmark scenario is valid")
}

/// Steps per second of `f`, which performs `chunk` steps per call, over about `budget_s`.
fn rate(budget_s: f64, chunk: u64, mut f: impl FnMut()) -> f64 {
    let start = Instant::now();
    let mut steps = 0;
    while steps == 0 || start.elapsed().as_secs_f64() < budget_s {
        f();
        steps += chunk;
    }
    steps as f64 / start.elapsed().as_secs_f64()
}

/// The torques a closed-loop run of computed torque applied, one per 1 ms step: replaying them
/// open loop makes the plant-alone figures follow the same motion as the loops they are compared
/// with (the engine's cost depends a little on the state).
pub fn recorded_torques<const N: usize>(sc: &Scenario) -> Vec<VecN<N>> {
    let mut rec = crate::sim::Recorder::<N>::default();
    crate::experiment::run_scenario(sc, &crate::registry::ct::ct(), &mut [&mut rec], None)
        .expect("a run without files cannot fail");
    rec.records.iter().map(|r| r.tau_applied).collect()
}

/// Plant steps per second: the plant alone, stepped at 1 ms under the replayed torques.
fn plant_rate<const N: usize>(
    budget_s: f64,
    sc: &Scenario,
    torques: &[VecN<N>],
    rapier: bool,
) -> f64 {
    let make = || -> Box<dyn Plant<N>> {
        if rapier {
            Box::new(sc.rapier_plant())
        } else {
            Box::new(
                AnalyticArm::new(sc.arm_spec()).expect("the paper arm has no Coulomb friction"),
            )
        }
    };
    let mut plant = make();
    let mut i = 0;
    rate(budget_s, 1000, || {
        for _ in 0..1000 {
            if i == torques.len() {
                plant = make();
                i = 0;
            }
            plant.set_torque(&torques[i]);
            plant.step(1e-3);
            i += 1;
        }
    })
}

/// Closed-loop steps per second for a scheme, restarting the run whenever it ends.
///
/// `sinks` makes fresh sinks for each run. Building a run (plant, controller, sinks) is outside
/// the timed part; the `step` calls are timed, and so is finishing the sinks (for an MCAP log: the
/// writer thread catching up, the summary section and the final sync to disk), so that a log's
/// writer cannot hide a backlog behind the end of the budget.
pub fn loop_rate<const N: usize>(
    budget_s: f64,
    sc: &Scenario,
    controller: &ControllerSpec,
    sinks: &mut dyn FnMut() -> crate::Result<Vec<Box<dyn Sink<N>>>>,
) -> crate::Result<f64> {
    let traj = sc.trajectory::<N>();
    let cfg = sc.run_config::<N>(controller.id());
    let mut steps: u64 = 0;
    let mut spent = 0.0;
    while steps == 0 || spent < budget_s {
        let mut plant = sc.rapier_plant::<N>();
        let mut built = controller.build::<N>(sc)?;
        let mut runner = Runner::new(&cfg);
        let mut owned = sinks()?;
        let mut refs: Vec<&mut dyn Sink<N>> = owned
            .iter_mut()
            .map(|b| &mut **b as &mut dyn Sink<N>)
            .collect();
        let start = Instant::now();
        while spent + start.elapsed().as_secs_f64() < budget_s || runner.physics_steps() == 0 {
            match runner.step(&mut plant, &mut built, traj.as_ref(), &mut refs) {
                Step::Continue => {}
                _ => break,
            }
        }
        let summary = runner.summary(false, 0.0);
        for s in refs.iter_mut() {
            let _ = s.finish(&summary);
        }
        spent += start.elapsed().as_secs_f64();
        steps += runner.physics_steps();
    }
    Ok(steps as f64 / spent)
}

/// Cases per second of a fixed set of short paper runs on `threads` threads, `batch` cases per
/// world, through the same [`run_many`](crate::experiment::run_many) that sweeps use.
fn sweep_rate(threads: usize, batch: usize, cases: &[(Scenario, &ControllerSpec)]) -> f64 {
    use crate::experiment::{Case, Parallel, summarize_many};
    let cases: Vec<Case> = cases.iter().map(|(sc, s)| Case::new(sc, s)).collect();
    let start = Instant::now();
    let par = Parallel {
        threads,
        batch,
        ..Parallel::default()
    };
    std::hint::black_box(summarize_many(&cases, par).expect("a thread pool"));
    cases.len() as f64 / start.elapsed().as_secs_f64()
}

fn median(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Back-to-back pairs of a logged and an unlogged closed loop per repetition, for
/// [`BenchReport::logged_over_loop`].
const LOGGED_PAIRS: usize = 4;

/// Repetitions of every budgeted measurement, interleaved.
const REPS: usize = 5;

/// What the benchmark runs: the paper's and the three-link scenario with the torques ct applied
/// on them (the plants replay those), and the sweep cases.
struct Workload<'a> {
    reg: &'a Registry,
    /// Wall time of each budgeted measurement, in s.
    budget: f64,
    threads: usize,
    batch_size: usize,
    sc: Scenario,
    torques: Vec<VecN<LINKS>>,
    sc3: Scenario,
    torques3: Vec<VecN<3>>,
    cases: Vec<(Scenario, &'a ControllerSpec)>,
    cases3: Vec<(Scenario, &'a ControllerSpec)>,
}

impl<'a> Workload<'a> {
    /// The workload of a benchmark of about `seconds`.
    fn new(seconds: f64, reg: &'a Registry) -> Self {
        let all = reg.all();
        let threads = rayon::current_num_threads().max(1);
        // 2 + one per controller + 1 budgeted items per repetition (the plants, the loops, the
        // logged loop); the 4 sweeps and the margins workload have fixed sizes (about 10 s in
        // all on this project's machine), so the whole takes about `seconds` + 10 s.
        let items = 3 + all.len() + 2 + all.len() + 2 * LOGGED_PAIRS - 1;
        let batch_size = crate::experiment::batch::DEFAULT_BATCH;
        // Enough 1 s runs to fill two worlds of the default batch size per thread, every
        // controller alike: batched and unbatched runs do the same work, long enough (about
        // 0.1 s at the fastest) for the figure to be steady.
        let cases = |short: Scenario| -> Vec<(Scenario, &'a ControllerSpec)> {
            (0..2 * batch_size * threads)
                .map(|i| (short.clone(), all[i % all.len()].as_ref()))
                .collect()
        };
        let (sc, sc3) = (scenario(60.0), three_link_scenario(60.0));
        Self {
            reg,
            budget: (seconds / (REPS * items) as f64).max(0.02),
            threads,
            batch_size,
            torques: recorded_torques(&sc),
            torques3: recorded_torques(&sc3),
            sc,
            sc3,
            cases: cases(scenario(1.0)),
            cases3: cases(three_link_scenario(1.0)),
        }
    }
}

/// Every rate the benchmark measured, one per repetition (per controller for the loops).
#[derive(Default)]
struct Samples {
    rk4: Vec<f64>,
    rapier: Vec<f64>,
    rk4_3: Vec<f64>,
    rapier3: Vec<f64>,
    loops: BTreeMap<String, Vec<f64>>,
    loops3: BTreeMap<String, Vec<f64>>,
    /// Each controller's loop over the rapier plant of the same repetition.
    over_rapier: BTreeMap<String, Vec<f64>>,
    /// Each controller's three-link loop over its two-link loop of the same repetition.
    three_over_two: BTreeMap<String, Vec<f64>>,
    logged: Vec<f64>,
    /// Each back-to-back pair's logged over unlogged rate.
    logged_pairs: Vec<f64>,
    sweep1: Vec<f64>,
    sweep_all: Vec<f64>,
    batched1: Vec<f64>,
    batched_all: Vec<f64>,
    batched3: Vec<f64>,
}

/// The median of each controller's samples.
fn medians(m: BTreeMap<String, Vec<f64>>) -> BTreeMap<String, f64> {
    m.into_iter().map(|(s, v)| (s, median(v))).collect()
}

/// The median of the ratios within each repetition, whose two rates were measured moments
/// apart: a neighbour's load that changes between repetitions cancels out of them.
fn paired(num: &[f64], den: &[f64]) -> f64 {
    median(num.iter().zip(den).map(|(a, b)| a / b).collect())
}

impl Samples {
    /// One repetition of everything.
    fn repeat(
        &mut self,
        w: &Workload<'_>,
        logged_sink: &mut dyn FnMut() -> crate::Result<Box<dyn Sink<LINKS>>>,
    ) -> crate::Result<()> {
        self.rk4
            .push(plant_rate(w.budget, &w.sc, &w.torques, false));
        self.rapier
            .push(plant_rate(w.budget, &w.sc, &w.torques, true));
        self.rk4_3
            .push(plant_rate(w.budget, &w.sc3, &w.torques3, false));
        self.rapier3
            .push(plant_rate(w.budget, &w.sc3, &w.torques3, true));
        let plant = *self.rapier.last().expect("measured above");
        for s in w.reg.all() {
            let two = loop_rate::<LINKS>(w.budget, &w.sc, s, &mut || Ok(Vec::new()))?;
            let three = loop_rate::<3>(w.budget, &w.sc3, s, &mut || Ok(Vec::new()))?;
            let name = s.name().to_string();
            self.over_rapier
                .entry(name.clone())
                .or_default()
                .push(two / plant);
            self.loops.entry(name.clone()).or_default().push(two);
            self.loops3.entry(name.clone()).or_default().push(three);
            self.three_over_two
                .entry(name)
                .or_default()
                .push(three / two);
        }
        // The logged loop against the unlogged one, in back-to-back pairs whose order
        // alternates (ABBA), so that the machine's speed, which can change by 2× from one
        // second to the next on a shared host, cancels out of each pair's ratio.
        let u = w.reg.get("u").expect("a built-in");
        for pair in 0..LOGGED_PAIRS {
            let unlogged = || loop_rate::<LINKS>(w.budget, &w.sc, u, &mut || Ok(Vec::new()));
            let mut with_log = || loop_rate(w.budget, &w.sc, u, &mut || Ok(vec![logged_sink()?]));
            let (plain, log) = if pair % 2 == 0 {
                let a = unlogged()?;
                (a, with_log()?)
            } else {
                let b = with_log()?;
                (unlogged()?, b)
            };
            self.logged.push(log);
            self.logged_pairs.push(log / plain);
        }
        // Each ratio's two rates are measured one right after the other: all / 1 thread
        // unbatched, batched / unbatched on 1 thread, all / 1 thread batched.
        let (threads, batch) = (w.threads, w.batch_size);
        self.sweep_all.push(sweep_rate(threads, 1, &w.cases));
        self.sweep1.push(sweep_rate(1, 1, &w.cases));
        self.batched1.push(sweep_rate(1, batch, &w.cases));
        self.batched_all.push(sweep_rate(threads, batch, &w.cases));
        self.batched3.push(sweep_rate(threads, batch, &w.cases3));
        Ok(())
    }

    /// The report: medians of the rates and of the paired ratios, and the margins workload.
    fn report(self, w: &Workload<'_>) -> BenchReport {
        let over_rapier = medians(self.over_rapier);
        // The worst controller's loop against the plant.
        let loop_over_rapier = over_rapier.values().cloned().fold(f64::INFINITY, f64::min);
        let three_link = ThreeLinkReport {
            rk4_plant_steps_per_s: median(self.rk4_3),
            rapier_over_two_link: paired(&self.rapier3, &self.rapier),
            rapier_plant_steps_per_s: median(self.rapier3),
            loop_steps_per_s: medians(self.loops3),
            loop_over_two_link: medians(self.three_over_two),
            sweep_over_two_link: paired(&self.batched3, &self.batched_all),
            sweep_cases_per_s_batched_all_threads: median(self.batched3),
        };
        BenchReport {
            rk4_plant_steps_per_s: median(self.rk4),
            rapier_plant_steps_per_s: median(self.rapier),
            loop_over_rapier,
            loop_over_rapier_by_controller: over_rapier,
            logged_over_loop: median(self.logged_pairs),
            loop_steps_per_s: medians(self.loops),
            loop_logged_steps_per_s: median(self.logged),
            batched_over_unbatched: paired(&self.batched1, &self.sweep1),
            sweep_scaling: paired(&self.batched_all, &self.batched1),
            sweep_scaling_unbatched: paired(&self.sweep_all, &self.sweep1),
            sweep_cases_per_s_1_thread: median(self.sweep1),
            sweep_cases_per_s_all_threads: median(self.sweep_all),
            sweep_cases_per_s_batched_1_thread: median(self.batched1),
            sweep_cases_per_s_batched_all_threads: median(self.batched_all),
            batch_size: w.batch_size,
            threads: w.threads,
            margins_runs_per_s: margins_rate(),
            three_link,
            structural: structural::costs(w.budget, REPS),
            peak_rss_mb_short: None,
            peak_rss_mb_long: None,
        }
    }
}

/// Run the benchmark in about `seconds` of wall time; `logged_sink` makes the MCAP sink for the
/// logged-loop figure (a fresh one per run).
///
/// # Errors
/// The first failure to build a controller or to make the logged sink.
pub fn run(
    seconds: f64,
    logged_sink: &mut dyn FnMut() -> crate::Result<Box<dyn Sink<LINKS>>>,
) -> crate::Result<BenchReport> {
    let reg = Registry::builtin();
    let w = Workload::new(seconds, &reg);
    let mut samples = Samples::default();
    for _ in 0..REPS {
        samples.repeat(&w, logged_sink)?;
    }
    Ok(samples.report(&w))
}

impl std::fmt::Display for BenchReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "paper scenario, 1 kHz control, 1 ms physics step, medians of 5 interleaved repetitions"
        )?;
        writeln!(f, "| what | steps/s | ratio |")?;
        writeln!(f, "|---|---:|---:|")?;
        writeln!(
            f,
            "| RK4 plant alone | {:.0} | {:.2}× rapier |",
            self.rk4_plant_steps_per_s,
            self.rk4_plant_steps_per_s / self.rapier_plant_steps_per_s
        )?;
        writeln!(
            f,
            "| rapier plant alone | {:.0} | 1.00 |",
            self.rapier_plant_steps_per_s
        )?;
        for (s, v) in &self.loop_steps_per_s {
            writeln!(
                f,
                "| closed loop, {s} | {v:.0} | {:.3}× rapier |",
                self.loop_over_rapier_by_controller[s]
            )?;
        }
        writeln!(
            f,
            "| closed loop u, MCAP every step | {:.0} | {:.3}× unlogged |",
            self.loop_logged_steps_per_s, self.logged_over_loop
        )?;
        writeln!(
            f,
            "| sweep, a world per case, 1 thread (cases/s) | {:.1} | |",
            self.sweep_cases_per_s_1_thread
        )?;
        writeln!(
            f,
            "| sweep, a world per case, {} threads (cases/s) | {:.1} | {:.2}× |",
            self.threads, self.sweep_cases_per_s_all_threads, self.sweep_scaling_unbatched
        )?;
        writeln!(
            f,
            "| sweep, {} cases per world, 1 thread (cases/s) | {:.1} | {:.2}× unbatched |",
            self.batch_size, self.sweep_cases_per_s_batched_1_thread, self.batched_over_unbatched
        )?;
        writeln!(
            f,
            "| sweep, {} cases per world, {} threads (cases/s) | {:.1} | {:.2}× |",
            self.batch_size,
            self.threads,
            self.sweep_cases_per_s_batched_all_threads,
            self.sweep_scaling
        )?;
        writeln!(
            f,
            "| margins scan, {} threads (runs/s) | {:.1} | |",
            self.threads, self.margins_runs_per_s
        )?;
        let t = &self.three_link;
        writeln!(
            f,
            "| three links: rapier plant alone | {:.0} | {:.2}× two links |",
            t.rapier_plant_steps_per_s, t.rapier_over_two_link
        )?;
        writeln!(
            f,
            "| three links: RK4 plant alone | {:.0} | {:.2}× two links |",
            t.rk4_plant_steps_per_s,
            t.rk4_plant_steps_per_s / self.rk4_plant_steps_per_s
        )?;
        for (s, v) in &t.loop_steps_per_s {
            writeln!(
                f,
                "| three links: closed loop, {s} | {v:.0} | {:.2}× two links |",
                t.loop_over_two_link[s]
            )?;
        }
        writeln!(
            f,
            "| three links: sweep, {} cases per world, {} threads (cases/s) | {:.1} | {:.2}× two links |",
            self.batch_size,
            self.threads,
            t.sweep_cases_per_s_batched_all_threads,
            t.sweep_over_two_link
        )?;
        for c in &self.structural {
            writeln!(
                f,
                "| structural, {}: rapier plant alone | {:.0} | {:.2}× the rigid arm's cost per step |",
                c.effect, c.plant_steps_per_s, c.plant_cost_over_rigid
            )?;
            writeln!(
                f,
                "| structural, {}: one arm of {} in a world | {:.0} | {:.2}× the rigid arm's cost per arm-step |",
                c.effect,
                structural::BATCH,
                c.batched_arm_steps_per_s,
                c.batched_cost_over_rigid
            )?;
        }
        if let (Some(a), Some(b)) = (self.peak_rss_mb_short, self.peak_rss_mb_long) {
            writeln!(
                f,
                "| peak RSS, logged run of 5 s / 50 s | {a:.1} MB / {b:.1} MB | +{:.1} MB |",
                b - a
            )?;
        }
        writeln!(
            f,
            "targets: loop ≥ 0.9× rapier (worst {:.3}), logged ≥ 0.9× loop ({:.3}), batched ≥ 1.5× unbatched per core ({:.2}), batched sweep ≥ 1.8× on 2 threads ({:.2})",
            self.loop_over_rapier,
            self.logged_over_loop,
            self.batched_over_unbatched,
            self.sweep_scaling
        )
    }
}

/// Runs per second of a small margins scan (see [`BenchReport::margins_runs_per_s`]).
fn margins_rate() -> f64 {
    use crate::experiment::margins::{MarginOptions, margins};
    let mut sc = Scenario::paper();
    sc.timing.duration_s = 16.0;
    let opts = MarginOptions {
        per_decade: 1,
        refine_to: 1.25,
    };
    let start = Instant::now();
    let m = margins(
        std::slice::from_ref(&sc),
        &crate::registry::schemes::specs()
            .into_iter()
            .map(std::sync::Arc::new)
            .collect::<Vec<_>>(),
        &opts,
        crate::experiment::Parallel::default(),
    )
    .expect("the current pool needs no new threads");
    let runs: usize = 1 + m.iter().map(|x| x.probes.len()).sum::<usize>();
    runs as f64 / start.elapsed().as_secs_f64()
}
