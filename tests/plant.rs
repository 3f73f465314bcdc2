//! The rapier plant proven against the analytic model, and the analytic model against physics.

use armlab::arm::{Arm, VecN, paper_arm};
use armlab::plant::{AnalyticArm, ArmSpec, JointFriction, Payload, Plant, PlantView, RapierArm};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;
use common::arms::{energy_drift, settings};

/// Start pose of the open-loop runs: 0.4 rad from hanging straight down, elbow bent.
const Q0: [f64; 2] = [-std::f64::consts::FRAC_PI_2 + 0.4, 0.5];

/// A smooth torque profile of a few N·m that swings the paper arm by about a radian about its
/// stable hanging pose. (About an unstable pose, or in a whirl, the double pendulum is chaotic and
/// any integration gap grows exponentially: that would measure chaos, not the integrator.)
fn torque_profile(t: f64) -> VecN<2> {
    VecN::<2>::new(8.0 * (2.0 * t).sin(), 3.0 * (3.0 * t).cos())
}

/// Largest joint-angle gap between rapier and RK4 over `duration_s`, both stepped at 1 ms.
fn open_loop_gap(substeps: usize, duration_s: f64) -> f64 {
    let spec = ArmSpec::new(paper_arm(), VecN::<2>::from(Q0));
    let mut rapier = RapierArm::new(spec, settings(substeps));
    let mut rk4 = AnalyticArm::new(spec).unwrap();
    let dt = 1e-3;
    let steps = (duration_s / dt).round() as usize;
    let mut gap: f64 = 0.0;
    for k in 0..steps {
        let tau = torque_profile(k as f64 * dt);
        rapier.set_torque(&tau);
        rk4.set_torque(&tau);
        rapier.step(dt);
        rk4.step(dt);
        gap = gap.max((rapier.q() - rk4.q()).amax());
    }
    gap
}

#[test]
fn rapier_acceleration_matches_analytic_forward_dynamics_at_random_states() {
    // A single step of 10 µs from a state measures the engine's acceleration at that state to
    // O(dt): the velocity-dependent terms move by about q̈·dt ≈ 1e-4 relative over the step.
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let arm = paper_arm();
    let dt = 1e-5;
    let mut worst: f64 = 0.0;
    for _ in 0..100 {
        let q = VecN::<2>::new(rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0));
        let qd = VecN::<2>::new(rng.gen_range(-3.0..3.0), rng.gen_range(-3.0..3.0));
        let tau = VecN::<2>::new(rng.gen_range(-40.0..40.0), rng.gen_range(-20.0..20.0));
        let mut spec = ArmSpec::new(arm, q);
        spec.qd0 = qd;
        let mut plant = RapierArm::new(spec, settings(1));
        plant.set_torque(&tau);
        plant.step(dt);
        let measured = (plant.qd() - qd) / dt;
        let expected = arm.forward_dynamics(&q, &qd, &tau);
        let rel = (measured - expected).norm() / expected.norm().max(1.0);
        worst = worst.max(rel);
    }
    println!("worst relative acceleration error: {worst:.3e}");
    // O(dt) with |q̈| up to ~1e3 rad/s² and |q̇| ≤ 6: the velocity moves by ≤ 1e-2 in one step,
    // which changes the centrifugal terms by ~1e-3 relative at worst.
    assert!(
        worst < 2e-3,
        "rapier's acceleration departs from D⁻¹(τ − h) by {worst:.3e}"
    );
}

#[test]
fn rapier_plant_matches_rk4_open_loop_and_gap_shrinks_with_substep() {
    let g1_1 = open_loop_gap(1, 1.0);
    let g4_1 = open_loop_gap(4, 1.0);
    let g1_2 = open_loop_gap(1, 2.0);
    let g4_2 = open_loop_gap(4, 2.0);
    println!(
        "h = 1 ms: 1 s {g1_1:.3e}, 2 s {g1_2:.3e}; h = 0.25 ms: 1 s {g4_1:.3e}, 2 s {g4_2:.3e}"
    );
    // Semi-implicit Euler is first order in h: 4 substeps should cut the gap about 4×. Allow 2.5–6×
    // for the higher-order terms and the phase of the torque profile.
    for (coarse, fine) in [(g1_1, g4_1), (g1_2, g4_2)] {
        let ratio = coarse / fine;
        assert!(
            (2.5..6.0).contains(&ratio),
            "gap ratio {ratio:.2} is not first order"
        );
    }
    // Measured: 3.7e-3 rad over 2 s at h = 1 ms, 9.4e-4 at 0.25 ms (the notes found ≈ 4e-3 rad
    // per ms of h with gravity off). Bounds at 1.6× the measurement: loose enough for another
    // libm, tight enough that a wrong mass or a missed torque (≫ 1e-2 rad) fails.
    assert!(
        g1_2 < 6e-3 && g4_2 < 1.5e-3,
        "open-loop gap {g1_2:.3e} / {g4_2:.3e}"
    );
    assert!(g1_1 <= g1_2 && g4_1 <= g4_2);
}

/// The paper's arm released 0.5 rad from hanging straight down: a swing of about 11 J of kinetic
/// energy that stays away from the chaotic whirling of a double pendulum released from above.
fn paper_drift(substeps: usize) -> (f64, f64) {
    let q0 = VecN::<2>::new(-std::f64::consts::FRAC_PI_2 + 0.5, 0.3);
    energy_drift(paper_arm(), q0, substeps)
}

#[test]
fn free_swinging_energy_drift_is_small_and_shrinks_with_substep() {
    let (d1, ke) = paper_drift(1);
    let (d4, _) = paper_drift(4);
    println!("peak kinetic energy {ke:.2} J, drift h=1ms {d1:.3e} J, h=0.25ms {d4:.3e} J");
    // Semi-implicit Euler in generalized coordinates is first order and not symplectic for this
    // coupled Hamiltonian, so energy drifts ∝ h: measured 0.3% of the peak kinetic energy at
    // h = 1 ms. Bound it at 1% (h = 1 ms) and 0.3% (h = 0.25 ms), and demand ≥ 3× shrinkage for 4×.
    assert!(ke > 10.0, "the arm should swing hard, got {ke} J");
    assert!(d1 < 0.01 * ke, "drift {d1} J at h = 1 ms");
    assert!(d4 < 0.003 * ke, "drift {d4} J at h = 0.25 ms");
    assert!(d4 < d1 / 3.0, "drift did not shrink with h: {d4} vs {d1}");
}

/// A single link: a point mass 1 kg at 1 m, gravity off, spinning at 3 rad/s.
fn spinning_link(friction: JointFriction) -> (RapierArm<1>, f64) {
    let arm: Arm<1> = Arm::point_masses([1.0], [1.0], 0.0);
    let mut spec = ArmSpec::new(arm, VecN::<1>::new(0.0));
    spec.qd0 = VecN::<1>::new(3.0);
    spec.friction[0] = friction;
    (RapierArm::new(spec, settings(4)), 1.0)
}

#[test]
fn coulomb_friction_stops_a_spinning_joint_on_time() {
    let c = 2.0;
    let (mut plant, inertia) = spinning_link(JointFriction {
        coulomb_nm: c,
        viscous_nms: 0.0,
    });
    let predicted = inertia * 3.0 / c; // ω̇ = −c / I until rest
    let dt = 1e-4;
    let mut t_stop = None;
    for k in 1..=20_000 {
        plant.step(dt);
        if plant.qd()[0].abs() < 1e-6 {
            t_stop = Some(k as f64 * dt);
            break;
        }
    }
    let t_stop = t_stop.expect("joint never stopped");
    println!("stopped at {t_stop:.4} s, predicted {predicted:.4} s");
    assert!((t_stop - predicted).abs() < 0.01 * predicted);
    // And it stays stopped: dry friction holds an unforced joint at rest.
    for _ in 0..1000 {
        plant.step(dt);
    }
    assert!(plant.qd()[0].abs() < 1e-9);
}

#[test]
fn viscous_damping_decays_at_the_predicted_rate() {
    let b = 0.5;
    let (mut plant, inertia) = spinning_link(JointFriction {
        coulomb_nm: 0.0,
        viscous_nms: b,
    });
    let dt = 1e-3;
    for _ in 0..2000 {
        plant.step(dt);
    }
    let expected = 3.0 * (-b / inertia * 2.0f64).exp();
    let got = plant.qd()[0];
    println!("ω(2 s) = {got:.6}, predicted {expected:.6}");
    // Implicit damping per step multiplies ω by 1/(1 + b h / I): over 2 s at h = 0.25 ms the decay
    // rate is off by b h / 2I ≈ 6e-5 relative, so 1e-3 is a safe bound that still catches a wrong rate.
    assert!((got / expected - 1.0).abs() < 1e-3);
}

#[test]
fn joint_limit_holds_a_driven_joint_with_bounded_overshoot() {
    let arm: Arm<1> = Arm::point_masses([1.0], [1.0], 9.81);
    let mut spec = ArmSpec::new(arm, VecN::<1>::new(0.0));
    let limit = 1.0;
    spec.limits[0] = Some([-1.0, limit]);
    let sub = 4;
    let dt = 1e-3;
    let h = dt / sub as f64;
    let mut plant = RapierArm::new(spec, settings(sub));
    plant.set_torque(&VecN::<1>::new(20.0)); // beats gravity (9.81 N·m) and drives into the limit
    let mut worst_excess: f64 = f64::MIN;
    let mut overshoot: f64 = 0.0;
    let mut impact: f64 = 0.0;
    let mut prev_qd: f64 = 0.0;
    for _ in 0..3000 {
        plant.step(dt);
        let q = plant.q()[0];
        // Allowed: one substep h of motion at the speed it had, plus 10% for the rebound.
        let allowed = 1.1 * prev_qd.abs() * h + 1e-9;
        worst_excess = worst_excess.max((q - limit) - allowed);
        if q - limit > overshoot {
            overshoot = q - limit;
            impact = prev_qd;
        }
        prev_qd = plant.qd()[0];
    }
    println!(
        "largest overshoot {overshoot:.3e} rad at |q̇| = {impact:.2} rad/s (|q̇|·h = {:.3e}); worst excess over 1.1|q̇|·h: {worst_excess:.3e}",
        impact.abs() * h
    );
    assert!(worst_excess <= 0.0);
    assert!(
        (plant.q()[0] - limit).abs() < 1e-3,
        "did not rest on the limit: q = {}",
        plant.q()[0]
    );
    assert!(plant.qd()[0].abs() < 1e-3);
}

#[test]
fn rapier_follows_the_combined_model_after_a_payload_is_attached() {
    let arm = paper_arm();
    let spec = ArmSpec::new(arm, VecN::<2>::from(Q0));
    let payload = Payload::at_end_effector(&arm, 0.5);
    let mut rapier = RapierArm::new(spec, settings(4));
    let mut rk4 = AnalyticArm::new(spec).unwrap();
    let dt = 1e-3;
    let mut gap: f64 = 0.0;
    let mut moved: f64 = 0.0;
    let mut without = AnalyticArm::new(spec).unwrap();
    for k in 0..2000 {
        if k == 500 {
            rapier.set_payloads(&[payload]);
            rk4.set_payloads(&[payload]);
        }
        let tau = torque_profile(k as f64 * dt);
        for p in [&mut rapier as &mut dyn Plant<2>, &mut rk4, &mut without] {
            p.set_torque(&tau);
            p.step(dt);
        }
        gap = gap.max((rapier.q() - rk4.q()).amax());
        moved = moved.max((rk4.q() - without.q()).amax());
    }
    println!("gap to combined model {gap:.3e} rad; payload effect {moved:.3e} rad");
    // Same bound as open loop at h = 0.25 ms (measured 8.8e-4 rad); the payload must matter at
    // least 20× more than the gap (measured 0.24 rad), so the test sees the mass, not noise.
    assert!(gap < 1.5e-3);
    assert!(moved > 20.0 * gap);
    // The analytic plant's combined arm is the link-level combination.
    let combined = arm.with_point_mass(1, 0.5, [1.0, 0.0]);
    assert_eq!(*rk4.arm(), combined);
}

#[test]
fn end_effector_readings_come_from_the_engine_and_agree_with_kinematics() {
    let arm = paper_arm();
    let mut spec = ArmSpec::new(arm, VecN::<2>::new(0.4, 0.9));
    spec.qd0 = VecN::<2>::new(0.7, -1.1);
    let mut plant = RapierArm::new(spec, settings(4));
    for _ in 0..300 {
        plant.set_torque(&torque_profile(0.0));
        plant.step(1e-3);
    }
    let (q, qd) = (plant.q(), plant.qd());
    let x = arm.ee_position(&q);
    let v = arm.ee_jacobian(&q) * qd;
    // Rigid-body poses and joint coordinates are the same state: agreement to roundoff.
    assert!((plant.ee_position() - x).norm() < 1e-9);
    // The reading is J(q) q̇ from the engine's joint rates and link poses.
    assert!((plant.ee_velocity() - v).norm() < 1e-9);
    // The engine's own body velocity (v + ω × r of the last link) is an independent reading of
    // the same motion: it lags the generalized velocity by at most a substep, h = 0.25 ms here,
    // so the two differ by no more than ‖Ẍ‖·h (Ẍ from the readings one step apart).
    let body = plant.ee_body_velocity();
    plant.step(1e-3);
    let accel = (plant.ee_velocity() - v).norm() / 1e-3;
    let lag = (body - v).norm();
    println!(
        "body velocity {body:?} vs J q̇ {v:?}: {lag:.3e} m/s apart, ‖Ẍ‖ h = {:.3e}",
        accel * 0.25e-3
    );
    assert!(v.norm() > 0.5, "the arm moves: ‖Ẋ‖ = {}", v.norm());
    // Measured: 2.82e-3 m/s apart against ‖Ẍ‖ h = 2.82e-3; a wrong J would be off by ~‖Ẋ‖.
    assert!(lag <= 1.5 * accel * 0.25e-3, "{lag:.3e} m/s apart");
}
