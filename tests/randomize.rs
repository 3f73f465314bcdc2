//! `[randomize]`: conditions drawn from the scenario's seed for each run, in a lone run, in a
//! batched compare, in a sweep over seeds, and listed in each run's log.

mod common;

use armlab::experiment::sweep::Sweep;
use armlab::experiment::{Parallel, summarize};
use armlab::log::{self, LogOptions, McapSink};
use armlab::scenario::{PAPER_TOML, Scenario};
use armlab::sim::Sink;
use std::path::Path;

/// The paper scenario for 2 s with a drawn outer mass, a drawn model error and a drawn payload
/// time, seeded with `seed`.
fn randomized(seed: u64) -> Scenario {
    let text = format!(
        "{PAPER_TOML}\n[[events]]\nkind = \"attach_payload\"\nt_s = 1.0\nmass_kg = 0.5\n\n[randomize]\n\"arm.masses_kg[1]\" = {{ uniform = [2.0, 3.0] }}\n\"model.mass_factors\" = {{ normal = [1.1, 0.05] }}\n\"events[0].t_s\" = {{ choice = [0.5, 1.0, 1.5] }}\n"
    );
    let mut sc = common::reg()
        .parse(&text, "randomized.toml", &["timing.duration_s=2.0".into()])
        .unwrap();
    sc.seed = seed;
    sc
}

#[test]
fn a_run_draws_its_conditions_from_its_seed() {
    let reg = common::reg();
    let ct = reg.get("ct").unwrap();
    let late = |sc: &Scenario| summarize(sc, ct).unwrap().rms_error_late_m;
    let (a, b) = (randomized(1), randomized(2));
    // The same seed, the same run; another seed, other draws and another run.
    assert_eq!(late(&a), late(&randomized(1)));
    assert_ne!(late(&a), late(&b));
    let (da, db) = (a.drawn().unwrap(), b.drawn().unwrap());
    assert_ne!(da.arm.masses_kg[1], db.arm.masses_kg[1]);
    assert!((2.0..=3.0).contains(&da.arm.masses_kg[1]));
    // A run of the drawn scenario, written out without [randomize], is the same run.
    let fixed = Scenario::parse(&da.to_toml(), "fixed.toml", &[]).unwrap();
    assert!(fixed.randomize.is_empty());
    assert_eq!(late(&a), late(&fixed));
}

#[test]
fn a_batched_compare_and_a_sweep_over_seeds_draw_per_case() {
    let reg = common::reg();
    let scenarios: Vec<Scenario> = (1..=4).map(randomized).collect();
    let ct = reg.get("ct").unwrap();
    let cases: Vec<_> = scenarios
        .iter()
        .map(|sc| armlab::experiment::Case::new(sc, ct))
        .collect();
    let batched = armlab::experiment::summarize_many(&cases, Parallel::default()).unwrap();
    for (sc, s) in scenarios.iter().zip(&batched) {
        let alone = summarize(sc, ct).unwrap();
        assert_eq!(s.as_ref().unwrap().rms_error_m, alone.rms_error_m);
    }
    // A sweep over `seed` varies the draws with it: each case is the lone run of its seed.
    let dir = common::tmp_dir("randomize-sweep");
    let scenario = dir.join("randomized.toml");
    std::fs::write(
        &scenario,
        format!("{PAPER_TOML}\n[randomize]\n\"arm.masses_kg[1]\" = {{ uniform = [2.0, 3.0] }}\n"),
    )
    .unwrap();
    std::fs::write(
        dir.join("sweep.toml"),
        "base = \"randomized.toml\"\nschemes = [\"ct\"]\nset = [\"timing.duration_s=2.0\"]\n[[axes]]\nkey = \"seed\"\nvalues = [1, 2, 3]\n",
    )
    .unwrap();
    let out = Sweep::load(&dir.join("sweep.toml"), reg)
        .unwrap()
        .run(0, 1, Parallel::default())
        .unwrap();
    let errors: Vec<f64> = out.results.iter().map(|r| r.summary.rms_error_m).collect();
    assert!(
        errors[0] != errors[1] && errors[1] != errors[2],
        "{errors:?}"
    );
    for (r, seed) in out.results.iter().zip(1..) {
        let sc = reg
            .load(
                &scenario,
                &["timing.duration_s=2.0".into(), format!("seed={seed}")],
            )
            .unwrap();
        assert_eq!(
            r.summary.rms_error_m,
            summarize(&sc, ct).unwrap().rms_error_m
        );
    }
}

#[test]
fn a_randomized_runs_log_lists_its_draws_and_holds_the_drawn_scenario() {
    let sc = randomized(7);
    let dir = common::tmp_dir("randomize-log");
    let path = dir.join("r.mcap");
    let reg = common::reg();
    let spec = reg.get("ct").unwrap();
    let mut sink =
        McapSink::<2>::create_with(&path, &sc, spec.id(), LogOptions::default()).unwrap();
    {
        let mut sinks: Vec<&mut dyn Sink<2>> = vec![&mut sink];
        armlab::experiment::run_scenario(&sc, spec, &mut sinks, None).unwrap();
    }
    drop(sink);
    let info = log::inspect(&path).unwrap();
    let drawn = sc.drawn().unwrap();
    assert_eq!(info.metadata["scenario"]["toml"], drawn.to_toml());
    let listed = &info.metadata["randomize"];
    assert_eq!(listed.len(), 3);
    assert_eq!(
        listed["arm.masses_kg[1]"],
        drawn.drawn_values()[0].1.to_string()
    );
    assert!(Path::new(&path).exists());
}
