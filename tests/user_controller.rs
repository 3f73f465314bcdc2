//! Controllers defined here, outside armlab's `src/`, registered through the library and run by
//! every multi-run path (compare, robustness, margins, tune, sweeps, reproduce, MCAP logs, the
//! command line) exactly as the built-ins are.

mod common;

use armlab::arm::{Arm, Singularity, VecN};
use armlab::control::{Command, Controller, Gains, Learning, Sensed};
use armlab::experiment::margins::{MarginOptions, margins};
use armlab::experiment::robustness::{load_suite, robustness};
use armlab::experiment::{Parallel, compare};
use armlab::registry::{ControllerSpec, RateSpec, Registry, TableSpec};
use armlab::scenario::Scenario;
use armlab::scenario::validate::bad;
use armlab::trajectory::Desired;
use std::path::Path;
use std::sync::Arc;

/// Cartesian computed torque (eqs. 5–6) written again from armlab's public model API: with the
/// same arithmetic in the same order as the built-in `ct`, including its Ë estimate for v.
struct MyCt {
    model: Arm<2>,
    gains: Gains<2>,
    sing: Singularity,
    period_s: f64,
    /// The Ë low-pass's gain per sample (1: no filter).
    filter: f64,
    prev_ed: Option<VecN<2>>,
    edd: VecN<2>,
}

impl MyCt {
    fn new(sc: &Scenario) -> Self {
        let (period_s, hz) = (sc.timing.control_period_s, sc.controller.accel_filter_hz);
        let filter = if hz > 0.0 {
            let tau = 1.0 / (2.0 * std::f64::consts::PI * hz);
            period_s / (period_s + tau)
        } else {
            1.0
        };
        Self {
            model: sc.nominal_arm::<2>(),
            gains: sc.gains::<2>(),
            sing: sc.singularity(),
            period_s,
            filter,
            prev_ed: None,
            edd: VecN::zeros(),
        }
    }
}

impl Controller<2> for MyCt {
    fn control(&mut self, s: &Sensed<2>, d: &Desired<2>) -> Command<2> {
        let c = self.model.cartesian(&s.q, &s.qd, &self.sing);
        let (kp, kd) = (self.gains.kp, self.gains.kd);
        let e = d.x - c.x;
        let ed = d.xd - c.xd;
        let u = d.xdd + kd * ed + kp * e; // eq. (6)
        // eq. (11) with Ë from the measured Ė, differenced and low-passed as the built-in does.
        let v = self.prev_ed.replace(ed).map(|prev| {
            let raw = (ed - prev) / self.period_s;
            self.edd += (raw - self.edd) * self.filter;
            self.edd + kd * ed + kp * e
        });
        let f = c.d_star * u + c.h_star; // eq. (5)
        let zero = VecN::zeros();
        Command {
            tau: c.j.transpose() * (f + c.d_star * zero + zero) + zero,
            u,
            f,
            phi: zero,
            v: v.unwrap_or(zero),
            singular: c.singular,
            param_l1: 0.0,
            extra: armlab::control::Signals::NONE,
        }
    }
}

/// `ct` again, as a user would register it.
fn my_ct() -> ControllerSpec {
    ControllerSpec::new("my_ct", "computed torque, written outside armlab", |sc| {
        Ok(Box::new(MyCt::new(sc)))
    })
    .with_phi_unit("")
}

/// Computed torque plus a learned constant bias b added to U, descending I = ½‖v‖² with the
/// scheme-3 gradient (G = I, so ∂I/∂b = −v): b ← b + γ v. A network with no hidden layer and a
/// constant input; γ is its learning rate, in its own table `[controller.bias]`.
struct Bias {
    ct: MyCt,
    gamma: f64,
    b: VecN<2>,
    learning: bool,
}

impl Controller<2> for Bias {
    fn control(&mut self, s: &Sensed<2>, d: &Desired<2>) -> Command<2> {
        let base = self.ct.control(s, d);
        if self.learning {
            self.b += self.gamma * self.ct.period_s * base.v;
        }
        let c = self.ct.model.cartesian(&s.q, &s.qd, &self.ct.sing);
        Command {
            tau: base.tau + c.j.transpose() * (c.d_star * self.b),
            phi: self.b,
            param_l1: self.b.abs().sum(),
            ..base
        }
    }

    fn learning(&mut self) -> Option<&mut dyn Learning> {
        Some(self)
    }
}

impl Learning for Bias {
    fn set_learning(&mut self, on: bool) {
        self.learning = on;
    }
}

/// The learned-bias controller with `[controller.bias] gamma` (default 1) as its rate.
fn bias() -> ControllerSpec {
    let table = || {
        TableSpec::new("bias", "gamma = 1.0".parse().unwrap(), |sc: &Scenario| {
            let g = sc
                .controller_table("bias")
                .and_then(|t| t.get("gamma"))
                .and_then(|v| v.as_float())
                .unwrap_or(1.0);
            if g >= 0.0 && g.is_finite() {
                Ok(())
            } else {
                Err(bad("controller.bias.gamma", format!("a rate ≥ 0, got {g}")))
            }
        })
    };
    let spec_table = Arc::new(table());
    let read = spec_table.clone();
    ControllerSpec::new(
        "bias",
        "computed torque plus a learned bias in U",
        move |sc| {
            let gamma = read
                .effective(sc)
                .get("gamma")
                .and_then(|v| v.as_float())
                .unwrap_or(1.0);
            Ok(Box::new(Bias {
                ct: MyCt::new(sc),
                gamma,
                b: VecN::zeros(),
                learning: true,
            }))
        },
    )
    .with_table(spec_table)
    .with_rate(RateSpec::new(&["gamma"], "γ", 1e-2, 1e4))
    .with_phi_unit("m/s²")
}

/// The built-ins with both of this file's controllers.
fn registry() -> Registry {
    Registry::builtin()
        .with(my_ct())
        .unwrap()
        .with(bias())
        .unwrap()
}

/// A summary without its wall-clock fields (the only ones that vary run to run), as JSON but for
/// the controller's name.
fn numbers(s: &armlab::sim::Summary) -> String {
    let mut s = s.clone();
    s.wall_s = 0.0;
    s.steps_per_s = 0.0;
    s.controller = armlab::control::ControllerId::new("ct");
    serde_json::to_string(&s).unwrap()
}

#[test]
fn a_user_reimplementation_of_ct_gives_exactly_cts_summary_in_compare() {
    let reg = registry();
    let sc = common::paper(&["timing.duration_s=3.0"]);
    let rows = compare(&sc, reg.all()).unwrap();
    assert_eq!(
        rows.len(),
        common::ALL.len() + 2,
        "the built-ins and the two of this file"
    );
    let (ct, mine) = (
        common::by_scheme(&rows, "ct"),
        common::by_scheme(&rows, "my_ct"),
    );
    assert_eq!(numbers(ct), numbers(mine));
    assert!(ct.rms_v > 0.0, "v is compared too, and is not zero");
    // The learned bias does better than ct on the wrong model (measured about 5× lower).
    let b = common::by_scheme(&rows, "bias");
    assert!(!b.diverged && b.rms_error_late_m * 2.0 < ct.rms_error_late_m);
}

#[test]
fn robustness_gives_the_user_controllers_their_columns_with_cts_numbers_for_the_copy() {
    let reg = registry();
    let picked = reg
        .pick(&["ct".into(), "my_ct".into(), "bias".into()])
        .unwrap();
    let suite = load_suite(
        Path::new("scenarios/robustness"),
        &["timing.duration_s=9.0".into()],
        &reg,
    )
    .unwrap();
    let rows = robustness(&suite, &picked, Parallel::default()).unwrap();
    assert_eq!(rows.len(), 16);
    for r in &rows {
        let names: Vec<&str> = r.runs.iter().map(|s| s.controller.name()).collect();
        assert_eq!(names, ["ct", "my_ct", "bias"]);
        assert_eq!(numbers(&r.runs[0]), numbers(&r.runs[1]), "{}", r.effect);
    }
    let table = armlab::output::Exporter::robustness(&armlab::output::Markdown, &rows);
    assert!(
        table.starts_with("| effect | ct | my_ct | bias |"),
        "{table}"
    );
}

#[test]
fn margins_scan_a_user_controllers_rate_and_its_edge_is_where_independent_runs_stop_working() {
    let reg = registry();
    let sc = vec![common::paper(&["timing.duration_s=4.0"])];
    let opts = MarginOptions {
        per_decade: 1,
        ..MarginOptions::default()
    };
    let picked = reg.pick_learning(&["bias".into()]).unwrap();
    let m = margins(&sc, &picked, &opts, Parallel::default()).unwrap();
    assert_eq!(m.len(), 1);
    let r = &m[0];
    assert_eq!(r.controller, "bias");
    assert_eq!(r.rate_own, 1.0, "the table's default rate");
    let hi = r.rate_high.expect("some γ works");
    assert!(!r.open_above, "a fast enough bias destabilises the loop");
    let works = |gamma: f64| {
        let mut at = sc[0].clone();
        reg.get("bias").unwrap().set_rate(&mut at, gamma);
        assert_eq!(
            at.controller_table("bias").unwrap()["gamma"].as_float(),
            Some(gamma)
        );
        let ct = common::summary(&sc[0], "ct");
        let s = armlab::experiment::summarize(&at, reg.get("bias").unwrap()).unwrap();
        !s.diverged && s.rms_error_late_m < ct.rms_error_late_m
    };
    assert!(works(hi), "a run at the edge γ = {hi} does not work");
    let above = r
        .probes
        .iter()
        .filter(|p| p.rate > hi)
        .map(|p| p.rate)
        .fold(f64::INFINITY, f64::min);
    assert!(!works(above), "a run above the edge, at γ = {above}, works");
    // A controller without a rate is refused by name.
    let err = reg
        .pick_learning(&["my_ct".into()])
        .unwrap_err()
        .to_string();
    assert!(err.contains("my_ct has no learning rate"), "{err}");
}

#[test]
fn the_command_line_of_a_users_program_runs_logs_and_compares_its_controllers() {
    use armlab::cli::{Cli, execute_with};
    use clap::Parser;
    let reg = registry();
    let dir = common::tmp_dir("user-cli");
    let log = dir.join("bias.mcap");
    let args = [
        "armlab",
        "run",
        "--set",
        "timing.duration_s=1.0",
        "--controller",
        "bias",
        "--out",
        log.to_str().unwrap(),
    ];
    execute_with(Cli::parse_from(args), &reg).unwrap();
    let info = armlab::log::inspect(&log).unwrap();
    let ctl = armlab::log::read_topic(&log, armlab::log::topics::CONTROLLER).unwrap();
    assert_eq!(ctl.len(), 100, "{info}");
    assert!(ctl.iter().all(|m| m["controller"] == "bias"));
    // The scenario's own table is set like any other key, and checked by the controller's code.
    let bad = [
        "armlab",
        "run",
        "--set",
        "controller.bias.gamma=-1.0",
        "--controller",
        "bias",
    ];
    let err = execute_with(Cli::parse_from(bad), &reg).unwrap_err();
    let msg = err.to_string();
    assert_eq!(armlab::cli::exit_code(&Err(err)), 2);
    assert!(msg.contains("controller.bias.gamma"), "{msg}");
    // compare writes one log per controller, the user's among them.
    let out = dir.join("compare");
    let args = [
        "armlab",
        "compare",
        "--set",
        "timing.duration_s=0.5",
        "--controllers",
        "ct,my_ct",
        "--out-dir",
        out.to_str().unwrap(),
    ];
    execute_with(Cli::parse_from(args), &reg).unwrap();
    assert!(out.join("paper_my_ct.mcap").is_file());
    // Without the registry that knows them, the same names are refused, listing the known ones.
    let err = execute_with(Cli::parse_from(args), &Registry::builtin()).unwrap_err();
    assert!(err.to_string().contains("no controller `my_ct`"), "{err}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_user_table_left_out_takes_its_defaults_and_a_key_merges_over_them() {
    let reg = registry();
    let bias = reg.get("bias").unwrap();
    let sc = Scenario::paper();
    assert!(sc.controller_table("bias").is_none());
    assert_eq!(bias.rate_on(&sc), Some(1.0));
    let sc = common::paper(&["controller.bias.gamma=2.5"]);
    assert_eq!(bias.rate_on(&sc), Some(2.5));
    // A table nobody registered is refused, naming the tables there are.
    let err = reg
        .parse(
            armlab::scenario::PAPER_TOML,
            "x.toml",
            &["controller.bais.gamma=1".into()],
        )
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("controller.bais") && err.contains("bias"),
        "{err}"
    );
}

#[test]
fn a_sweep_sets_a_user_controllers_rate_and_reproduce_draws_its_figure() {
    let reg = registry();
    let dir = common::tmp_dir("user-sweep");
    let file = common::rate_sweep(&dir, &["my_ct", "bias"], &["timing.duration_s=1.0"]);
    let sweep = armlab::experiment::sweep::Sweep::load(&file, &reg).unwrap();
    assert_eq!(sweep.cases.len(), 4);
    for (case, sc, spec) in &sweep.cases {
        let v: f64 = case.values[0].1.parse().unwrap();
        match spec.name() {
            "bias" => assert_eq!(spec.rate_on(sc), Some(v)),
            "my_ct" => assert!(sc.controller_table("bias").is_none()),
            other => panic!("{other}"),
        }
    }
    let out = sweep.run(0, 1, Parallel::default()).unwrap();
    assert!(out.results.iter().all(|r| !r.summary.diverged));
    // reproduce: the paper's figures for the paper's controllers, one of its own for the user's.
    let sc = common::paper(&["timing.duration_s=1.0"]);
    let picked = reg
        .pick(&["ct".into(), "tau".into(), "bias".into()])
        .unwrap();
    let fig_dir = dir.join("reproduce");
    let rows = armlab::output::reproduce::reproduce::<2, _>(
        &sc,
        &picked,
        &fig_dir,
        Parallel::default(),
        |_| Ok(()),
    )
    .unwrap();
    assert_eq!(rows.len(), 3);
    assert!(fig_dir.join("extra_bias.png").is_file());
    assert!(fig_dir.join("fig5a_tau.png").is_file());
    let report = std::fs::read_to_string(fig_dir.join("report.md")).unwrap();
    assert!(
        report.contains("| bias |"),
        "the comparison table has its row"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_user_controller_enters_the_benchmark_and_scores_exactly_as_the_builtin_it_copies() {
    use armlab::cli::{Cli, execute_with};
    use armlab::experiment::benchmark::{self, Entry, Protocol, entry};
    use clap::Parser;
    let reg = registry();
    let p = Protocol::load(Path::new("tests/data/benchmark/tiny.toml"), &reg, false).unwrap();
    let given: Vec<Entry> = ["my_ct", "bias"]
        .iter()
        .map(|n| Entry::parse(n, &reg, Path::new("."), "user").unwrap())
        .collect();
    let r = benchmark::run(
        &p,
        &reg,
        &entry::entries(&p, &reg, &given).unwrap(),
        Parallel::default(),
    )
    .unwrap();
    let row = |n: &str| r.board.iter().find(|b| b.entry == n).unwrap();
    let (ct, mine, bias) = (row("ct"), row("my_ct"), row("bias"));
    assert_eq!(ct.aggregates, mine.aggregates);
    assert_eq!(ct.worst_regret.value, mine.worst_regret.value);
    // The learning bias has its margins searched as a built-in's are, through its own rate.
    let step = bias
        .step_margin
        .as_ref()
        .expect("a learning entry has a step margin");
    assert_eq!(step.searches, 2);
    assert!(bias.delay_margin.is_some() && !bias.effects.is_empty());
    // A user's program gets the command, and the leaderboard files, for its controllers.
    let dir = common::tmp_dir("user-bench");
    let args = [
        "armlab",
        "benchmark",
        "tests/data/benchmark/tiny.toml",
        "--entry",
        "bias",
        "--out-dir",
        dir.to_str().unwrap(),
    ];
    execute_with(Cli::parse_from(args), &reg).unwrap();
    let md = std::fs::read_to_string(dir.join("leaderboard.md")).unwrap();
    assert!(md.contains("| bias |"), "{md}");
    std::fs::remove_dir_all(&dir).ok();
}

/// `ct` whose command carries a NaN or an infinity in one of U, F or v from t = `at_s` on (its
/// torque stays finite): a user's controller whose learning blew up in a part the runner did not
/// look at.
struct PoisonedPart {
    ct: MyCt,
    part: usize,
    at_s: f64,
}

impl Controller<2> for PoisonedPart {
    fn control(&mut self, s: &Sensed<2>, d: &Desired<2>) -> Command<2> {
        let mut c = self.ct.control(s, d);
        if s.t_s >= self.at_s {
            let bad = VecN::<2>::new(f64::NAN, f64::INFINITY);
            match self.part {
                0 => c.u = bad,
                1 => c.f = bad,
                _ => c.v = bad,
            }
        }
        c
    }
}

#[test]
fn a_non_finite_u_f_or_v_diverges_the_run_as_a_non_finite_torque_does() {
    // Issue 28: a Python controller's `v: [nan, nan]` was logged as NaN with `diverged = false`
    // and `rms_v = None`. The runner now checks every part of every controller's command.
    let mut sc = Scenario::paper();
    sc.timing.duration_s = 1.0;
    for part in 0..3 {
        let spec = ControllerSpec::new("poisoned", "ct with a NaN part", move |sc| {
            Ok(Box::new(PoisonedPart {
                ct: MyCt::new(sc),
                part,
                at_s: 0.5,
            }))
        });
        let mut rec = armlab::sim::Recorder::<2>::default();
        let out = armlab::experiment::run_scenario::<2>(&sc, &spec, &mut [&mut rec], None).unwrap();
        assert!(out.summary.diverged, "part {part}");
        assert_eq!(
            out.divergence,
            Some(armlab::sim::Divergence::NonFiniteCommand),
            "part {part}"
        );
        // It stopped at the first poisoned instant, t = 0.5 s, and its summary stays finite.
        assert_eq!(rec.records.last().unwrap().t_s, 0.5);
        assert!(out.summary.rms_v.is_finite(), "part {part}");
    }
}

/// A controller with a bug: it panics at t = 0.3 s.
struct Panicky(MyCt);

impl Controller<2> for Panicky {
    fn control(&mut self, s: &Sensed<2>, d: &Desired<2>) -> Command<2> {
        assert!(s.t_s < 0.3, "the user's bug at t = {}", s.t_s);
        self.0.control(s, d)
    }
}

#[test]
fn a_panic_in_one_case_fails_the_call_with_its_message_on_every_path() {
    // Issue 28: a panic on a worker must become an error for the caller, batched or not, and
    // never leave it waiting; the pool survives it for the next call.
    let mut sc = Scenario::paper();
    sc.timing.duration_s = 1.0;
    let reg = Registry::builtin()
        .with(ControllerSpec::new("panicky", "panics at 0.3 s", |sc| {
            Ok(Box::new(Panicky(MyCt::new(sc))))
        }))
        .unwrap();
    let picked = reg
        .pick(&["ct".into(), "panicky".into(), "u".into()])
        .unwrap();
    let cases = armlab::experiment::every_controller(&sc, &picked);
    for batch in [1, 0] {
        let par = Parallel {
            batch,
            ..Parallel::default()
        };
        let err = armlab::experiment::summaries_with::<2, (), _>(&cases, par, |_| Ok(()))
            .unwrap_err()
            .to_string();
        assert!(
            err.contains("a worker thread panicked") && err.contains("the user's bug at t = 0.3"),
            "batch {batch}: {err}"
        );
    }
    // The same pool runs the next call as if nothing had happened.
    let ok = compare(&sc, &reg.pick(&["ct".into()]).unwrap()).unwrap();
    assert!(!ok[0].diverged);
}

/// `MyCt` that can be downcast, for its batched form.
struct BatchableCt(MyCt);

impl Controller<2> for BatchableCt {
    fn control(&mut self, s: &Sensed<2>, d: &Desired<2>) -> Command<2> {
        self.0.control(s, d)
    }

    fn as_any(&mut self) -> Option<&mut dyn std::any::Any> {
        Some(self)
    }
}

/// The batched form of `BatchableCt`: every arm's own law, in one call, counted.
struct CountingBatch(
    Arc<std::sync::atomic::AtomicUsize>,
    Arc<std::sync::atomic::AtomicUsize>,
);

impl<const N: usize> armlab::registry::BatchControl<N> for CountingBatch {
    fn control_batch(&mut self, arms: &mut [armlab::registry::BatchArm<'_, N>]) {
        use std::sync::atomic::Ordering::Relaxed;
        self.0.fetch_add(1, Relaxed);
        self.1.fetch_add(arms.len(), Relaxed);
        for a in arms.iter_mut() {
            let (s, d) = (a.sensed, a.desired);
            a.command = a.controller.control(&s, &d);
        }
    }
}

/// How `CountingBatch` is made for a world.
struct Counting(
    Arc<std::sync::atomic::AtomicUsize>,
    Arc<std::sync::atomic::AtomicUsize>,
);

impl armlab::registry::BatchAnyLinks for Counting {
    fn start<const N: usize>(&self) -> Box<dyn armlab::registry::BatchControl<N>> {
        Box::new(CountingBatch(self.0.clone(), self.1.clone()))
    }
}

#[test]
fn a_rust_controllers_batched_form_answers_a_worlds_instants_in_one_call_with_the_same_results() {
    use std::sync::atomic::{AtomicUsize, Ordering::Relaxed};
    let mut sc = Scenario::paper();
    sc.timing.duration_s = 2.0;
    let (calls, arms) = (Arc::new(AtomicUsize::new(0)), Arc::new(AtomicUsize::new(0)));
    let batched = ControllerSpec::new("batched_ct", "ct, batched", |sc| {
        Ok(Box::new(BatchableCt(MyCt::new(sc))))
    })
    .with_batch(Counting(calls.clone(), arms.clone()));
    let reg = Registry::builtin()
        .with(batched)
        .unwrap()
        .with(my_ct())
        .unwrap();
    let names: Vec<String> = ["batched_ct"; 8]
        .iter()
        .map(|s| s.to_string())
        .chain(["my_ct".to_string()])
        .collect();
    let rows = compare(&sc, &reg.pick(&names).unwrap()).unwrap();
    for r in &rows[..8] {
        assert_eq!(numbers(r), numbers(&rows[8]), "batched equals per arm");
    }
    // 200 instants of 8 runs on (at most) 2 worlds: at most 2 calls an instant, 8 arms each
    // instant in all.
    assert_eq!(arms.load(Relaxed), 8 * 200);
    assert!(
        calls.load(Relaxed) <= 2 * 200,
        "{} calls",
        calls.load(Relaxed)
    );
}
