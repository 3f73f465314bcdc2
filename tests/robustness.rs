//! The robustness suite: what the engine-level effects do, measured on the rapier plant.

mod common;

use armlab::experiment::claims::robustness_headline;
use armlab::experiment::{Parallel, run_scenario};
use armlab::output::{Exporter, Markdown};
use armlab::scenario::Scenario;
use armlab::sim::Recorder;
use common::load;

/// The paper scenario over the suite's 16 s, the baseline each robustness file changes.
fn paper_16s() -> Scenario {
    common::paper(&["timing.duration_s=16.0"])
}

#[test]
fn in_the_payload_step_scenarios_every_nn_scheme_ends_below_computed_torque() {
    for f in [
        "scenarios/payload_step.toml",
        "scenarios/payload_drop.toml",
        "scenarios/robustness/payload_0p5.toml",
        "scenarios/robustness/payload_1p0.toml",
        "scenarios/robustness/payload_drop.toml",
    ] {
        let sc = load(f);
        let ct = common::summary(&sc, "ct").rms_error_late_m;
        for s in common::NN {
            let r = common::summary(&sc, s);
            println!(
                "{f} {s}: late {:.4} mm vs ct {:.4} mm",
                r.rms_error_late_m * 1e3,
                ct * 1e3
            );
            // Measured ≥ 25× better; demand 5×, so a scheme that merely survives the step fails.
            assert!(
                !r.diverged && r.rms_error_late_m < ct / 5.0,
                "{f}: {s} does not beat ct"
            );
        }
    }
}

#[test]
fn the_payload_changes_the_plant_the_controller_sees() {
    // Computed torque alone must feel the payload: with 1 kg (42% of link 2's mass) its late error
    // is more than twice that of the same run without the event (measured: 2.5×). (The 0.5 kg
    // payload partly cancels the model's +10% mass error, so it moves the error by only 18%.)
    let with = load("scenarios/robustness/payload_1p0.toml");
    let mut without = with.clone();
    without.events.clear();
    let a = common::summary(&with, "ct").rms_error_late_m;
    let b = common::summary(&without, "ct").rms_error_late_m;
    println!(
        "ct late error with payload {:.3} mm, without {:.3} mm",
        a * 1e3,
        b * 1e3
    );
    assert!(
        a > 2.0 * b,
        "with {a} m, without {b} m: expected at least 2×"
    );
}

#[test]
fn joint_limit_is_respected_under_every_controller() {
    let sc = load("scenarios/robustness/joint_limit.toml");
    let upper = sc.arm.limits_upper_rad.as_ref().unwrap()[0];
    for s in common::ALL {
        let mut rec = Recorder::<2>::default();
        run_scenario(&sc, common::spec(s), &mut [&mut rec], None).unwrap();
        let worst = rec
            .records
            .iter()
            .map(|r| r.q[0] - upper)
            .fold(f64::MIN, f64::max);
        let fastest = rec
            .records
            .iter()
            .map(|r| r.qd[0].abs())
            .fold(0.0, f64::max);
        println!("{s}: q1 passes the limit by at most {worst:.2e} rad (|q̇1| ≤ {fastest:.2})");
        // rapier's overshoot is about |q̇|·h with h = 0.25 ms; allow |q̇|max · 1 ms.
        assert!(worst <= fastest * 1e-3 + 1e-9, "{s}: overshoot {worst}");
        // And the path does press against it: the arm reaches the limit.
        assert!(worst > -1e-3, "{s} never reached the limit");
    }
}

#[test]
fn unmodelled_friction_raises_computed_torque_error_with_its_level() {
    let base = paper_16s();
    let e = |sc: &Scenario| common::summary(sc, "ct").rms_error_late_m;
    let (e0, e1, e2) = (
        e(&base),
        e(&load("scenarios/robustness/coulomb_0p5.toml")),
        e(&load("scenarios/robustness/coulomb_2.toml")),
    );
    println!(
        "ct late error: no friction {:.3} mm, 0.5 N·m {:.3} mm, 2 N·m {:.3} mm",
        e0 * 1e3,
        e1 * 1e3,
        e2 * 1e3
    );
    assert!(e0 < e1 && e1 < e2);
}

#[test]
fn coarse_physics_moves_computed_torque_error_by_less_than_the_model_error_does() {
    // The engine's integration error at h = 5 ms is small next to the 10% mass error: ct's late
    // error changes by under 10% (measured 0.7%), while the oracle's, which has no model error to
    // hide it, grows by more than 20% (measured 41%: 0.120 → 0.170 mm).
    let base = paper_16s();
    let coarse = load("scenarios/robustness/coarse_physics.toml");
    let ct = |sc: &Scenario| common::summary(sc, "ct").rms_error_late_m;
    let oracle = |sc: &Scenario| common::summary(sc, "oracle").rms_error_late_m;
    let (a, b) = (ct(&base), ct(&coarse));
    println!(
        "ct: fine {:.3} mm, coarse {:.3} mm; oracle: fine {:.4} mm, coarse {:.4} mm",
        a * 1e3,
        b * 1e3,
        oracle(&base) * 1e3,
        oracle(&coarse) * 1e3
    );
    assert!((b / a - 1.0).abs() < 0.1);
    assert!(oracle(&coarse) > 1.2 * oracle(&base));
}

/// The whole suite for every controller (96 runs): the README's headline about the matrix,
/// judged by the claims module.
#[test]
#[ignore]
fn robustness_matrix_every_scheme_beats_ct_on_the_smooth_effects() {
    let scenarios = armlab::experiment::robustness::load_suite(
        std::path::Path::new("scenarios/robustness"),
        &[],
        common::reg(),
    )
    .unwrap();
    assert_eq!(scenarios.len(), 16);
    let rows = armlab::experiment::robustness::robustness(
        &scenarios,
        common::reg().all(),
        Parallel::default(),
    )
    .unwrap();
    print!("{}", Markdown.robustness(&rows));
    for row in &rows {
        let ct = row.run("ct").unwrap();
        assert!(!ct.diverged, "ct diverged on {}", row.effect);
    }
    let headline = robustness_headline(rows.iter().map(|r| (r.effect.as_str(), r.runs.as_slice())));
    assert!(headline.agrees(), "{}", headline.text);
}

#[test]
fn a_three_link_fragment_on_the_two_link_suite_is_told_which_suite_to_use() {
    let with =
        armlab::scenario::load::overrides_from(std::path::Path::new("scenarios/three_link.toml"))
            .unwrap();
    let msg = armlab::experiment::robustness::load_suite(
        std::path::Path::new("scenarios/robustness"),
        &with,
        &armlab::registry::Registry::builtin(),
    )
    .unwrap_err()
    .to_string();
    assert!(msg.contains("one per link"), "{msg}");
    assert!(
        msg.contains("try --dir scenarios/robustness_three_link"),
        "{msg}"
    );
}
