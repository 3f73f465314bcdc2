//! The paper's claims, measured on the rapier plant with the built-in paper scenario and judged
//! by the same claims module as the report (`armlab::experiment::claims`).

mod common;

use armlab::experiment::claims::{Judgement, Verdict, judge};
use armlab::experiment::paper::{SHARED_ETA, evidence, record_all, shared_eta};
use armlab::experiment::{Parallel, compare};
use armlab::scenario::Scenario;
use common::{by_scheme, load, reg};

/// Every controller recorded on `sc`, plus the shared-η comparison, judged.
fn judged(sc: &Scenario) -> Judgement {
    let runs = record_all::<2, ()>(sc, reg().all(), Parallel::default(), |_| Ok(())).unwrap();
    let shared = shared_eta(sc, SHARED_ETA, Parallel::default()).unwrap();
    println!("{}: shared η = {SHARED_ETA}: {:?}", sc.name, shared.late_m);
    let j = judge(&evidence(sc, &runs, Some(shared)));
    for (name, c) in j.paper_claims() {
        println!("{name} {}", c.map(|c| c.sentence()).unwrap_or_default());
    }
    j
}

/// The verdict of one of the paper's claims (1-based, as the paper numbers them).
fn verdict(j: &Judgement, claim: usize) -> Verdict {
    let (name, c) = j.paper_claims()[claim - 1];
    c.unwrap_or_else(|| panic!("{name} was not judged")).verdict
}

#[test]
fn every_paper_claim_agrees_on_the_paper_scenario() {
    let j = judged(&Scenario::paper());
    // 1: every scheme ≥ 10× below ct (measured 700–1500×); 2: at one shared η the error falls
    // strictly from scheme 1 to 4; 3: u and xd within 1.5× (measured 1.05×); 4: Φ_x ≥ 10× smaller.
    for claim in 1..=4 {
        assert_eq!(verdict(&j, claim), Verdict::Agrees, "claim {claim}");
    }
    // Fig. 4: ct keeps an offset ≥ 10× the oracle's (measured 126×).
    assert!(j.ct_offset.as_ref().unwrap().agrees());
}

#[test]
fn the_claims_hold_with_the_other_sign_of_the_mass_error() {
    // paper_minus10.toml: the model's masses 10% low. Claims 1, 2 (shared η) and 4 hold.
    let j = judged(&load("scenarios/paper_minus10.toml"));
    for claim in [1, 2, 4] {
        assert_eq!(verdict(&j, claim), Verdict::Agrees, "claim {claim} at −10%");
    }
}

#[test]
fn phi_u_equals_kp_times_phi_x_once_the_networks_have_learned() {
    // The ideal outputs are related by Φ_u = K_P Φ_x (K_P = 100). The two networks learn
    // separately, so their transients differ (the whole run's RMS ratio is 0.89), but once they
    // have learned the equality holds instant by instant: over the last second (100 control
    // instants) ‖Φ_u − K_P Φ_x‖ / ‖Φ_u‖ measured 7.1e-5. Bound it at 1e-3.
    let rows = compare(&Scenario::paper(), reg().all()).unwrap();
    let phi = |s| by_scheme(&rows, s).rms_phi;
    println!(
        "whole run: RMS Φ_u / (K_P RMS Φ_x) = {:.3}",
        phi("u") / phi("xd") / 100.0
    );
    let last_second = |s: &str| {
        let mut rec = armlab::sim::Recorder::<2>::default();
        armlab::experiment::run_scenario(
            &Scenario::paper(),
            common::spec(s),
            &mut [&mut rec],
            None,
        )
        .unwrap();
        let n = rec.records.len();
        rec.records[n - n / 8..]
            .iter()
            .map(|r| r.cmd.phi)
            .collect::<Vec<_>>()
    };
    let (u, x) = (last_second("u"), last_second("xd"));
    assert_eq!((u.len(), x.len()), (100, 100));
    let gap: f64 = u
        .iter()
        .zip(&x)
        .map(|(a, b)| (a - b * 100.0).norm_squared())
        .sum();
    let size: f64 = u.iter().map(|a| a.norm_squared()).sum();
    let rel = (gap / size).sqrt();
    let rms = (size / 100.0).sqrt();
    println!("last second: ‖Φ_u − K_P Φ_x‖ / ‖Φ_u‖ = {rel:.2e}, RMS ‖Φ_u‖ {rms:.3} m/s²");
    assert!(
        rms > 0.1,
        "Φ_u should be well away from zero (measured 0.76 m/s²), got {rms}"
    );
    assert!(rel < 1e-3, "Φ_u and K_P Φ_x differ by {rel} of Φ_u");
}

#[test]
fn every_nn_scheme_ends_below_the_oracle() {
    // Beyond the paper: the oracle's model is exact for the analytic arm, not for the sampled
    // rapier plant; the networks learn that remainder too.
    let j = judged(&Scenario::paper());
    let c = j.below_oracle.as_ref().unwrap();
    assert!(c.agrees(), "{}", c.text);
}

#[test]
fn rapier_and_rk4_plants_agree_closed_loop_to_well_under_the_mass_error_effect() {
    use armlab::plant::AnalyticArm;
    use armlab::sim::run;
    let sc = Scenario::paper();
    let traj = sc.trajectory::<2>();
    let late = |rapier: bool| {
        let mut c = common::spec("ct").build(&sc).unwrap();
        let out = if rapier {
            run(
                &mut sc.rapier_plant::<2>(),
                &mut c,
                traj.as_ref(),
                &sc.run_config::<2>(common::spec("ct").id()),
                &mut [],
                None,
            )
        } else {
            let mut p = AnalyticArm::new(sc.arm_spec::<2>()).unwrap();
            run(
                &mut p,
                &mut c,
                traj.as_ref(),
                &sc.run_config::<2>(common::spec("ct").id()),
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
    let sweep =
        armlab::experiment::sweep::Sweep::load(std::path::Path::new("sweeps/eta.toml"), reg())
            .unwrap();
    let out = sweep.run(0, 1, Parallel::default()).unwrap();
    let sc = Scenario::paper();
    for s in common::NN {
        let mine: Vec<_> = out
            .results
            .iter()
            .filter(|r| r.case.controller == s)
            .collect();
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
        let chosen = common::rate(&sc, s);
        println!("{s}: best η {}, chosen {chosen}", grid[best]);
        assert!(
            best > 0 && chosen == grid[best - 1],
            "{s}: chosen {chosen}, rule gives {}",
            grid[best.max(1) - 1]
        );
    }
}

#[test]
fn the_shared_eta_is_the_largest_grid_eta_where_every_scheme_converges_with_a_step_to_spare() {
    // SHARED_ETA's doc: on the grid of sweeps/eta.toml (3 per decade), the largest η at which
    // every scheme converges on the paper scenario and still does one grid step higher. So every
    // scheme converges at it and at the next step, and one converges no more at the step after.
    let step = 10f64.powf(1.0 / 3.0);
    let at = |eta: f64| {
        let mut sc = Scenario::paper();
        for s in common::NN {
            common::spec(s).set_rate(&mut sc, eta);
        }
        common::NN.map(|s| (s, common::summary(&sc, s).diverged))
    };
    for eta in [SHARED_ETA, SHARED_ETA * step] {
        for (s, diverged) in at(eta) {
            assert!(!diverged, "{s} diverged at η = {eta}");
        }
    }
    let beyond = at(SHARED_ETA * step * step);
    assert!(
        beyond.iter().any(|(_, d)| *d),
        "every scheme still converges two steps above SHARED_ETA: {beyond:?}"
    );
}
