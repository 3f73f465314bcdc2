//! Contact between the tool's ball and a fixed wall, with Coulomb friction, on the rapier plant.
//! No closed form covers an impact, so these check what any contact must do: the wall pushes
//! back what the arm pushes into it, friction holds below μ N and opposes the slip above it, the
//! penetration stays small, and contact never adds energy.

use armlab::arm::{Arm, VecN};
use armlab::plant::{ArmSpec, Contact, Plant, PlantView, RapierArm, RapierSettings};
use nalgebra::Vector2;

fn settings() -> RapierSettings {
    RapierSettings {
        substeps: 4,
        pgs_iterations: 1,
    }
}

/// A floor (normal +y) at height `y_m`, a 2 cm tool ball, friction μ.
fn floor(y_m: f64, mu: f64) -> Contact {
    Contact {
        wall_point_m: [1.0, y_m],
        wall_normal: [0.0, 1.0],
        wall_half_length_m: 2.0,
        wall_thickness_m: 0.1,
        tool_radius_m: 0.02,
        friction: mu,
    }
}

/// The paper's arm at q0 = (0.3, 1.2) rad with a floor just under its tool ball.
fn pressed_arm(mu: f64) -> (ArmSpec<2>, Arm<2>) {
    let arm = armlab::arm::paper_arm();
    let q0 = VecN::<2>::new(0.3, 1.2);
    let ee = arm.ee_position(&q0);
    let mut spec = ArmSpec::new(arm, q0);
    spec.structure.contact = Some(floor(ee.y - 0.02, mu));
    (spec, arm)
}

/// Drive the arm with gravity compensation plus Jᵀ F at the tool for `steps` ms; returns the
/// plant and the mean contact force and largest penetration over the last half.
fn push(
    spec: ArmSpec<2>,
    arm: &Arm<2>,
    f: Vector2<f64>,
    steps: usize,
) -> (RapierArm<2>, Vector2<f64>, f64) {
    let mut plant = RapierArm::new(spec, settings());
    let (mut sum, mut n, mut depth) = (Vector2::zeros(), 0, 0.0f64);
    for k in 0..steps {
        let q = plant.q();
        let tau = arm.bias(&q, &plant.qd()) + arm.ee_jacobian(&q).transpose() * f;
        plant.set_torque(&tau);
        plant.step(1e-3);
        let h = plant.hidden();
        if k >= steps / 2 {
            sum += Vector2::from(h.contact_force_n);
            n += 1;
            depth = depth.max(h.penetration_m);
        }
    }
    (plant, sum / n as f64, depth)
}

#[test]
fn the_wall_pushes_back_what_the_arm_presses_into_it() {
    let (spec, arm) = pressed_arm(0.5);
    let f = Vector2::new(0.0, -20.0);
    let (plant, mean, depth) = push(spec, &arm, f, 1000);
    let h = plant.hidden();
    println!(
        "pressing 20 N down: wall force {mean:?} N, penetration {depth:.3e} m, at {:?}",
        h.contact_point_m
    );
    assert!(h.in_contact);
    // The wall's force on the tool balances the push: −F, to 1%.
    assert!(
        (mean + f).norm() < 0.01 * f.norm(),
        "wall force {mean:?} against a push of {f:?}"
    );
    // Penetration stays within rapier's allowed error (a millimetre here), and the tool is at rest.
    assert!(depth < 2e-3, "penetration {depth:.3e} m");
    assert!(plant.ee_velocity().norm() < 1e-3);
    // The contact point is the ball's lowest point, on the floor.
    let ee = plant.ee_position();
    assert!((h.contact_point_m[0] - ee.x).abs() < 1e-3);
    assert!((h.contact_point_m[1] - (ee.y - 0.02)).abs() < 3e-3);
}

#[test]
fn friction_holds_below_mu_n_and_opposes_the_slip_above_it() {
    let mu = 0.5;
    let n = 20.0;
    // 0.6 μN sideways: the tool sticks, and friction carries the whole sideways push.
    let (spec, arm) = pressed_arm(mu);
    let stick = Vector2::new(0.6 * mu * n, -n);
    let (plant, mean, _) = push(spec, &arm, stick, 1500);
    let slip_speed = plant.ee_velocity().norm();
    println!("sticking: wall force {mean:?} N, tool speed {slip_speed:.2e} m/s");
    assert!(slip_speed < 2e-3, "the tool slid at {slip_speed:.3e} m/s");
    assert!(
        (mean.x + stick.x).abs() < 0.05 * stick.x,
        "friction {mean:?}"
    );
    // 2 μN sideways: the tool slides in +x, and friction is −μ N against the motion.
    let (spec, arm) = pressed_arm(mu);
    let slide = Vector2::new(2.0 * mu * n, -n);
    let mut plant = RapierArm::new(spec, settings());
    let (mut checked, mut worst): (usize, f64) = (0, 0.0);
    for k in 0..400 {
        let q = plant.q();
        let tau = arm.bias(&q, &plant.qd()) + arm.ee_jacobian(&q).transpose() * slide;
        plant.set_torque(&tau);
        plant.step(1e-3);
        let h = plant.hidden();
        let v = plant.ee_velocity();
        if k > 50 && h.in_contact && v.x > 0.05 {
            let fc = Vector2::from(h.contact_force_n);
            // Opposes the slip, with |F_t| = μ F_n (Coulomb, sliding).
            assert!(fc.x < 0.0, "friction {fc:?} does not oppose the slip {v:?}");
            worst = worst.max((fc.x.abs() - mu * fc.y).abs() / (mu * fc.y));
            checked += 1;
        }
    }
    println!("sliding: {checked} instants checked, worst |F_t| / μF_n − 1 = {worst:.3e}");
    assert!(checked > 100, "the tool should slide, {checked} instants");
    assert!(worst < 0.02, "sliding friction off μ F_n by {worst:.3e}");
}

#[test]
fn an_arm_falling_onto_the_floor_stops_with_shallow_penetration_and_only_loses_energy() {
    // No torque: the arm falls from rest and its tool strikes a floor 0.3 m below; energy (the
    // rigid model's, exact for this plant up to the integrator) may only fall at the impacts.
    let arm = armlab::arm::paper_arm();
    let q0 = VecN::<2>::new(0.3, 1.2);
    let ee = arm.ee_position(&q0);
    let mut spec = ArmSpec::new(arm, q0);
    spec.structure.contact = Some(floor(ee.y - 0.3, 0.3));
    let mut plant = RapierArm::new(spec, settings());
    let e0 = arm.energy(&plant.q(), &plant.qd());
    let (mut rise, mut depth, mut first, mut e_min) = (0.0f64, 0.0f64, None, e0);
    for k in 0..3000 {
        plant.step(1e-3);
        let h = plant.hidden();
        let e = arm.energy(&plant.q(), &plant.qd());
        rise = rise.max(e - e0);
        e_min = e_min.min(e);
        depth = depth.max(h.penetration_m);
        if h.in_contact && first.is_none() {
            first = Some(k);
        }
    }
    let first = first.expect("the tool never reached the floor");
    println!(
        "first contact at {first} ms; energy {e0:.3} → min {e_min:.3} J, largest rise {rise:.3e} J; penetration {depth:.3e} m"
    );
    // Free fall before the impact drifts by the integrator's 1% at most (tests/plant.rs); the
    // impact is inelastic (restitution 0) and takes energy out.
    assert!(
        rise < 0.01 * (e0 - e_min).max(1.0),
        "energy rose by {rise:.3e} J"
    );
    assert!(
        e_min < e0 - 1.0,
        "the impact took out {:.3} J only",
        e0 - e_min
    );
    // The tool arrives at about 2–3 m/s; the solver keeps it within 5 mm of the surface.
    assert!(depth < 5e-3, "penetration {depth:.3e} m");
    assert!(plant.ee_position().y > ee.y - 0.3 + 0.02 - 5e-3);
}

#[test]
fn out_of_contact_the_wall_exerts_nothing_and_the_point_is_the_nearest_on_the_ball() {
    let arm = armlab::arm::paper_arm();
    let q0 = VecN::<2>::new(0.3, 1.2);
    let ee = arm.ee_position(&q0);
    let mut spec = ArmSpec::new(arm, q0);
    spec.structure.contact = Some(floor(ee.y - 0.5, 0.3));
    let mut plant = RapierArm::new(spec, settings());
    plant.set_torque(&arm.bias(&q0, &VecN::zeros()));
    for _ in 0..100 {
        plant.step(1e-3);
        let h = plant.hidden();
        assert!(!h.in_contact && h.contact_force_n == [0.0; 2] && h.penetration_m == 0.0);
        let e = plant.ee_position();
        assert!((h.contact_point_m[0] - e.x).abs() < 1e-12);
        assert!((h.contact_point_m[1] - (e.y - 0.02)).abs() < 1e-12);
    }
}
