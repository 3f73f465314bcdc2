//! The paper's claims, measured on the rapier plant with the built-in paper scenario.

use armlab::control::Scheme;
use armlab::experiment::{compare, summarize};
use armlab::metrics::Summary;
use armlab::scenario::Scenario;

/// Late RMS error of the four NN schemes, in order, with every scheme at the same η.
fn late_at_shared_eta(sc: &Scenario, eta: f64) -> Vec<f64> {
    let mut sc = sc.clone();
    for s in Scheme::NN {
        sc.controller.nn.eta.set(s, eta);
    }
    let late: Vec<f64> = Scheme::NN
        .iter()
        .map(|&s| summarize(&sc, s).rms_error_late_m)
        .collect();
    println!(
        "{}: late RMS at η = {eta}: {:?} mm",
        sc.name,
        late.iter().map(|x| x * 1e3).collect::<Vec<_>>()
    );
    late
}

fn by_scheme(rows: &[Summary], s: Scheme) -> &Summary {
    rows.iter()
        .find(|r| r.scheme == s.name())
        .expect("every scheme ran")
}

#[test]
fn every_nn_scheme_beats_computed_torque_on_paper_scenario() {
    let rows = compare(&Scenario::paper());
    let ct = by_scheme(&rows, Scheme::Ct).rms_error_late_m;
    for s in Scheme::NN {
        let r = by_scheme(&rows, s);
        println!(
            "{s}: late RMS {:.4} mm vs ct {:.4} mm",
            r.rms_error_late_m * 1e3,
            ct * 1e3
        );
        assert!(!r.diverged);
        // Claim 1: every scheme beats the uncompensated controller. Measured ≥ 700× better; 10×
        // is the bar that a scheme which merely "runs" would not clear.
        assert!(r.rms_error_late_m < ct / 10.0, "{s} does not beat ct");
    }
}

#[test]
fn oracle_is_at_least_ten_times_better_than_computed_torque() {
    let sc = Scenario::paper();
    let ct = summarize(&sc, Scheme::Ct);
    let oracle = summarize(&sc, Scheme::Oracle);
    println!(
        "ct {:.4} mm, oracle {:.4} mm",
        ct.rms_error_late_m * 1e3,
        oracle.rms_error_late_m * 1e3
    );
    // The oracle's residual is the 10 ms zero-order hold and rapier's integration, not the model.
    assert!(oracle.rms_error_late_m * 10.0 < ct.rms_error_late_m);
}

#[test]
fn phi_x_has_the_smallest_magnitude_of_the_four_outputs() {
    // The paper compares the raw magnitudes of the NN outputs (§4, after eq. 21): Φ_τ in N·m,
    // Φ_f in N, Φ_u in m/s², Φ_x in m. Ideally Φ_x = K_P⁻¹ Φ_u, 100× smaller than Φ_u.
    let rows = compare(&Scenario::paper());
    let phi = |s| by_scheme(&rows, s).rms_phi;
    println!(
        "RMS Φ: tau {:.4}, force {:.4}, u {:.4}, xd {:.5}",
        phi(Scheme::Tau),
        phi(Scheme::Force),
        phi(Scheme::U),
        phi(Scheme::Xd)
    );
    for s in [Scheme::Tau, Scheme::Force, Scheme::U] {
        assert!(
            phi(Scheme::Xd) < phi(s) / 10.0,
            "Φ_x is not the smallest against {s}"
        );
    }
    // And Φ_x ≈ K_P⁻¹ Φ_u within a factor 2 (the networks learn separately).
    let ratio = phi(Scheme::U) / phi(Scheme::Xd) / 100.0;
    assert!((0.5..2.0).contains(&ratio), "Φ_u / (K_P Φ_x) = {ratio}");
}

#[test]
fn at_a_shared_learning_rate_error_falls_from_scheme_one_to_four() {
    // Claim 2 ("convergence gets faster from scheme 1 to scheme 4") holds at one shared η,
    // because each scheme's gradient factor G is larger in scale than the last:
    // J D̂⁻¹ < D̂*⁻¹ < I < K_P (the effective one, though trained with K'_P).
    let late = late_at_shared_eta(&Scenario::paper(), 0.01);
    for w in late.windows(2) {
        assert!(w[1] < w[0], "order broken: {late:?}");
    }
}

#[test]
fn schemes_three_and_four_are_almost_identical_at_their_chosen_rates() {
    let sc = Scenario::paper();
    let u = summarize(&sc, Scheme::U).rms_error_late_m;
    let xd = summarize(&sc, Scheme::Xd).rms_error_late_m;
    println!("late RMS: u {:.5} mm, xd {:.5} mm", u * 1e3, xd * 1e3);
    // Claim 3: within a factor 1.5 of each other, while ct is > 1000× away.
    assert!((u / xd - 1.0).abs() < 0.5);
}

#[test]
fn rapier_and_rk4_plants_agree_closed_loop_to_well_under_the_mass_error_effect() {
    use armlab::plant::AnalyticArm;
    use armlab::sim::run;
    let sc = Scenario::paper();
    let traj = sc.trajectory();
    let late = |rapier: bool| {
        let mut c = sc.controller(Scheme::Ct);
        let out = if rapier {
            run(
                &mut sc.rapier_plant(),
                &mut c,
                traj.as_ref(),
                &sc.run_config(),
                &mut [],
                None,
            )
        } else {
            let mut p = AnalyticArm::new(sc.arm_spec()).unwrap();
            run(
                &mut p,
                &mut c,
                traj.as_ref(),
                &sc.run_config(),
                &mut [],
                None,
            )
        };
        out.unwrap().summary.rms_error_late_m
    };
    let (r, a) = (late(true), late(false));
    println!(
        "ct late RMS: rapier {:.5} mm, RK4 {:.5} mm",
        r * 1e3,
        a * 1e3
    );
    // The 10% mass error causes ~8 mm; the engines' integration gap must be under 1% of it.
    assert!((r - a).abs() < 0.01 * a);
}

#[test]
fn learning_rates_in_paper_toml_follow_the_measured_sweep_rule() {
    // The rule written in paper.toml: on the grid of sweeps/eta.toml, each scheme's η is one grid
    // step below the η with the lowest late RMS error.
    let sweep = armlab::sweep::Sweep::load(std::path::Path::new("sweeps/eta.toml")).unwrap();
    let out = sweep.run(0, 0, 1, &|| {});
    let sc = Scenario::paper();
    for s in Scheme::NN {
        let mine: Vec<_> = out.results.iter().filter(|r| r.case.scheme == s).collect();
        let grid: Vec<f64> = mine
            .iter()
            .map(|r| r.case.values[0].1.parse().unwrap())
            .collect();
        let best = mine
            .iter()
            .enumerate()
            .filter(|(_, r)| !r.summary.diverged)
            .min_by(|a, b| {
                a.1.summary
                    .rms_error_late_m
                    .total_cmp(&b.1.summary.rms_error_late_m)
            })
            .map(|(i, _)| i)
            .unwrap();
        let chosen = sc.controller.nn.eta.get(s);
        println!("{s}: best η {}, chosen {chosen}", grid[best]);
        assert!(
            best > 0 && chosen == grid[best - 1],
            "{s}: chosen {chosen}, rule gives {}",
            grid[best.max(1) - 1]
        );
    }
}

#[test]
fn the_claims_hold_with_the_other_sign_of_the_mass_error() {
    // paper_minus10.toml: the model's masses 10% low. Claims 1 and 4, and the shared-η ordering.
    let sc = Scenario::load(std::path::Path::new("scenarios/paper_minus10.toml"), &[]).unwrap();
    let rows = compare(&sc);
    let ct = by_scheme(&rows, Scheme::Ct).rms_error_late_m;
    for s in Scheme::NN {
        assert!(
            by_scheme(&rows, s).rms_error_late_m < ct / 10.0,
            "{s} does not beat ct at −10%"
        );
    }
    let phi = |s| by_scheme(&rows, s).rms_phi;
    for s in [Scheme::Tau, Scheme::Force, Scheme::U] {
        assert!(phi(Scheme::Xd) < phi(s) / 10.0);
    }
    let late = late_at_shared_eta(&sc, 0.01);
    for w in late.windows(2) {
        assert!(w[1] < w[0], "order broken at −10%: {late:?}");
    }
}
