//! The three-link arm: the analytic model against a recursive Newton–Euler written here, the
//! rapier plant against the model (acceleration, open loop, energy, friction, limits, payloads),
//! with the tolerances derived as in tests/plant.rs, and the three-link scenario end to end.

use armlab::arm::{Arm, MatN, VecN};
use armlab::plant::{AnalyticArm, ArmSpec, JointFriction, Payload, Plant, PlantView, RapierArm};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

mod common;
use common::arms::{energy_drift, general_arm, settings, three_link_arm};

/// 2-D cross product z = a × b.
fn cross(a: [f64; 2], b: [f64; 2]) -> f64 {
    a[0] * b[1] - a[1] * b[0]
}

/// Joint torques of a planar serial arm by the recursive Newton–Euler algorithm: accelerations
/// outward from the base (gravity as an upward acceleration of the base), then forces and moments
/// inward from the tip. Written from the physics, not from the model's code.
fn newton_euler(arm: &Arm<3>, q: &VecN<3>, qd: &VecN<3>, qdd: &VecN<3>, gravity: bool) -> VecN<3> {
    let n = 3;
    let (mut theta, mut w, mut al) = (0.0, 0.0, 0.0);
    let mut a_joint = [0.0, if gravity { arm.gravity_mps2 } else { 0.0 }];
    let mut to_next = vec![[0.0; 2]; n];
    let mut to_com = vec![[0.0; 2]; n];
    let mut a_com = vec![[0.0; 2]; n];
    let mut alpha = vec![0.0; n];
    for i in 0..n {
        theta += q[i];
        w += qd[i];
        al += qdd[i];
        let (s, c) = theta.sin_cos();
        let rot = |v: [f64; 2]| [c * v[0] - s * v[1], s * v[0] + c * v[1]];
        let link = &arm.links[i];
        to_next[i] = rot([link.length_m, 0.0]);
        to_com[i] = rot(link.com_m);
        // a_P = a_joint + α × r − ω² r for a point P at r from the joint.
        let acc = |r: [f64; 2]| {
            [
                a_joint[0] - al * r[1] - w * w * r[0],
                a_joint[1] + al * r[0] - w * w * r[1],
            ]
        };
        a_com[i] = acc(to_com[i]);
        alpha[i] = al;
        a_joint = acc(to_next[i]);
    }
    let mut tau = VecN::<3>::zeros();
    let (mut f_next, mut n_next) = ([0.0; 2], 0.0);
    for i in (0..n).rev() {
        let m = arm.links[i].mass_kg;
        let f = [m * a_com[i][0] + f_next[0], m * a_com[i][1] + f_next[1]];
        let moment = n_next
            + arm.links[i].inertia_kgm2 * alpha[i]
            + cross(to_com[i], [m * a_com[i][0], m * a_com[i][1]])
            + cross(to_next[i], f_next);
        tau[i] = moment;
        f_next = f;
        n_next = moment;
    }
    tau
}

fn random_state(rng: &mut ChaCha8Rng, scale: f64) -> VecN<3> {
    VecN::<3>::from_fn(|_, _| rng.gen_range(-scale..scale))
}

#[test]
fn mass_matrix_and_bias_match_a_recursive_newton_euler_at_random_states() {
    let mut rng = ChaCha8Rng::seed_from_u64(23);
    let mut worst: f64 = 0.0;
    for arm in [general_arm(), three_link_arm()] {
        for _ in 0..200 {
            let (q, qd) = (random_state(&mut rng, 3.0), random_state(&mut rng, 3.0));
            let zero = VecN::<3>::zeros();
            // h(q, q̇) = RNE with q̈ = 0 (gravity on); D e_j = RNE with q̇ = 0, q̈ = e_j, gravity off.
            let h = newton_euler(&arm, &q, &qd, &zero, true);
            let d = MatN::<3>::from_fn(|r, c| {
                newton_euler(&arm, &q, &zero, &VecN::<3>::ith(c, 1.0), false)[r]
            });
            let dh = (arm.bias(&q, &qd) - h).amax() / h.amax().max(1.0);
            let dd = (arm.mass_matrix(&q) - d).amax() / d.amax();
            worst = worst.max(dh).max(dd);
        }
    }
    println!("worst relative gap, D and h against Newton–Euler: {worst:.3e}");
    // Two exact formulations of the same physics in f64: agreement to roundoff (≈ 1e-15 × the
    // ~10 operations per term), so 1e-12 fails on any wrong term (a missing Coriolis term is O(1)).
    assert!(
        worst < 1e-12,
        "D or h departs from Newton–Euler by {worst:.3e}"
    );
}

#[test]
fn rapier_acceleration_matches_the_three_link_forward_dynamics_at_random_states() {
    // As for two links (tests/plant.rs): one 10 µs step measures q̈ to O(dt).
    let mut rng = ChaCha8Rng::seed_from_u64(31);
    let dt = 1e-5;
    let mut worst: f64 = 0.0;
    for arm in [general_arm(), three_link_arm()] {
        for _ in 0..100 {
            let q = random_state(&mut rng, 3.0);
            let qd = random_state(&mut rng, 3.0);
            let tau = VecN::<3>::new(
                rng.gen_range(-30.0..30.0),
                rng.gen_range(-15.0..15.0),
                rng.gen_range(-5.0..5.0),
            );
            let mut spec = ArmSpec::new(arm, q);
            spec.qd0 = qd;
            let mut plant = RapierArm::new(spec, settings(1));
            plant.set_torque(&tau);
            plant.step(dt);
            let measured = (plant.qd() - qd) / dt;
            let expected = arm.forward_dynamics(&q, &qd, &tau);
            worst = worst.max((measured - expected).norm() / expected.norm().max(1.0));
        }
    }
    println!("worst relative acceleration error: {worst:.3e}");
    // O(dt): |q̈| reaches ~1e3 rad/s² on this lighter arm and |q̇| ≤ 3√3 rad/s, so q̇ moves by up to
    // 1e-2 over the step and the centrifugal terms by ~2e-3 relative: the two-link bound, 2e-3,
    // doubled for the third link's extra coupling (measured below 1e-3).
    assert!(
        worst < 4e-3,
        "rapier's acceleration departs from D⁻¹(τ − h) by {worst:.3e}"
    );
}

/// Start of the open-loop runs: 0.4 rad from hanging down, the outer joints bent a little.
const Q0: [f64; 3] = [-std::f64::consts::FRAC_PI_2 + 0.4, 0.5, -0.3];

/// A smooth torque profile that swings the three-link arm about its stable hanging pose (as for
/// two links: away from the chaotic regime, so the gap measures the integrator).
fn torque_profile(t: f64) -> VecN<3> {
    VecN::<3>::new(
        4.0 * (2.0 * t).sin(),
        1.5 * (3.0 * t).cos(),
        0.5 * (2.5 * t).sin(),
    )
}

/// Largest joint-angle gap between rapier and RK4 over `duration_s`, both stepped at 1 ms, with
/// `payload` attached to both from `attach_s` on.
fn open_loop_gap(substeps: usize, duration_s: f64, payload: Option<(f64, Payload)>) -> (f64, f64) {
    let arm = three_link_arm();
    let spec = ArmSpec::new(arm, VecN::<3>::from(Q0));
    let mut rapier = RapierArm::new(spec, settings(substeps));
    let mut rk4 = AnalyticArm::new(spec).unwrap();
    let mut without = AnalyticArm::new(spec).unwrap();
    let dt = 1e-3;
    let steps = (duration_s / dt).round() as usize;
    let (mut gap, mut moved): (f64, f64) = (0.0, 0.0);
    for k in 0..steps {
        if let Some((at, p)) = payload
            && (k as f64 * dt - at).abs() < 0.5 * dt
        {
            rapier.set_payloads(&[p]);
            rk4.set_payloads(&[p]);
        }
        let tau = torque_profile(k as f64 * dt);
        for p in [&mut rapier as &mut dyn Plant<3>, &mut rk4, &mut without] {
            p.set_torque(&tau);
            p.step(dt);
        }
        gap = gap.max((rapier.q() - rk4.q()).amax());
        moved = moved.max((rk4.q() - without.q()).amax());
    }
    (gap, moved)
}

#[test]
fn rapier_matches_rk4_open_loop_and_the_gap_is_first_order_in_the_substep() {
    let (g1, _) = open_loop_gap(1, 2.0, None);
    let (g4, _) = open_loop_gap(4, 2.0, None);
    println!("open-loop gap over 2 s: h = 1 ms {g1:.3e} rad, h = 0.25 ms {g4:.3e} rad");
    // Semi-implicit Euler is first order in h: 4× finer should cut the gap about 4× (2.5–6× as
    // for two links).
    let ratio = g1 / g4;
    assert!(
        (2.5..6.0).contains(&ratio),
        "gap ratio {ratio:.2} is not first order"
    );
    // The two-link bounds (6e-3 and 1.5e-3 rad over 2 s, tests/plant.rs) hold here too; a wrong
    // mass or a missed torque moves the arm by ≫ 1e-2 rad.
    assert!(
        g1 < 6e-3 && g4 < 1.5e-3,
        "open-loop gap {g1:.3e} / {g4:.3e}"
    );
}

#[test]
fn rapier_follows_the_combined_model_after_a_payload_at_the_tool_tip() {
    let arm = three_link_arm();
    let payload = Payload::at_end_effector(&arm, 0.5);
    let (gap, moved) = open_loop_gap(4, 2.0, Some((0.5, payload)));
    println!("gap to combined model {gap:.3e} rad; payload effect {moved:.3e} rad");
    // The open-loop bound at h = 0.25 ms; the payload (half the last link's mass) must matter at
    // least 20× more than the gap, so the test sees the mass, not noise.
    assert!(gap < 1.5e-3);
    assert!(moved > 20.0 * gap);
    assert_eq!(payload.link, 2);
    let spec = ArmSpec::new(arm, VecN::<3>::from(Q0));
    assert_eq!(
        spec.arm_with(&[payload]),
        arm.with_point_mass(2, 0.5, [0.5, 0.0])
    );
}

/// The free-swing drift of the three-link arm released 0.5 rad from hanging straight down.
fn three_link_drift(substeps: usize) -> (f64, f64) {
    let q0 = VecN::<3>::new(-std::f64::consts::FRAC_PI_2 + 0.5, 0.3, -0.2);
    energy_drift(three_link_arm(), q0, substeps)
}

#[test]
fn free_swinging_energy_drift_is_small_and_shrinks_with_the_substep() {
    let (d1, ke) = three_link_drift(1);
    let (d4, _) = three_link_drift(4);
    println!("peak kinetic energy {ke:.2} J, drift h=1ms {d1:.3e} J, h=0.25ms {d4:.3e} J");
    // The two-link bounds (tests/plant.rs): first-order drift, ≤ 1% of the peak kinetic energy at
    // h = 1 ms and ≤ 0.3% at 0.25 ms, shrinking ≥ 3× for 4× finer.
    assert!(ke > 3.0, "the arm should swing, got {ke} J");
    assert!(d1 < 0.01 * ke, "drift {d1} J at h = 1 ms");
    assert!(d4 < 0.003 * ke, "drift {d4} J at h = 0.25 ms");
    assert!(d4 < d1 / 3.0, "drift did not shrink with h: {d4} vs {d1}");
}

#[test]
fn coulomb_friction_stops_the_whole_spinning_arm_on_time() {
    // The arm stretched out, gravity off, spinning about joint 1 at 3 rad/s, Coulomb friction c at
    // every joint. Friction at joints 2 and 3 holds them (they need at most α·Σ m_k r_k (r_k − r_j)
    // = 1.1 and 0.41 N·m at c = 2 N·m), so the arm stops as one body: t = I ω / c with
    // I = Σ m_k r_k² = 1.5·0.25 + 1·1 + 1·2.25 = 3.625 kg·m².
    let c = 2.0;
    let mut arm = three_link_arm();
    arm.gravity_mps2 = 0.0;
    let mut spec = ArmSpec::new(arm, VecN::<3>::zeros());
    spec.qd0 = VecN::<3>::new(3.0, 0.0, 0.0);
    spec.friction = [JointFriction {
        coulomb_nm: c,
        viscous_nms: 0.0,
    }; 3];
    let mut plant = RapierArm::new(spec, settings(4));
    let predicted = 3.625 * 3.0 / c;
    let dt = 1e-3;
    let mut t_stop = None;
    let mut bent: f64 = 0.0;
    for k in 1..=10_000 {
        plant.step(dt);
        bent = bent.max(plant.q()[1].abs()).max(plant.q()[2].abs());
        if plant.qd()[0].abs() < 1e-6 {
            t_stop = Some(k as f64 * dt);
            break;
        }
    }
    let t_stop = t_stop.expect("the arm never stopped");
    println!(
        "stopped at {t_stop:.4} s, predicted {predicted:.4} s; outer joints moved {bent:.2e} rad"
    );
    // The two-link test's 1%. The outer joints held: rapier's friction is a velocity-level motor
    // that creeps a little while it holds (measured 4.9e-3 rad over the 5.4 s), but a joint that
    // slipped would fold by radians (1.1 N·m on ≈ 1.25 kg·m² for 5 s), so 1e-2 rad tells them apart.
    assert!((t_stop - predicted).abs() < 0.01 * predicted);
    assert!(bent < 1e-2);
}

#[test]
fn a_driven_wrist_rests_on_its_limit_with_bounded_overshoot() {
    let mut arm = three_link_arm();
    arm.gravity_mps2 = 0.0;
    let mut spec = ArmSpec::new(arm, VecN::<3>::zeros());
    let limit = 1.0;
    spec.limits[2] = Some([-1.0, limit]);
    // Damping at the inner joints bleeds off the swing the wrist's torque reacts into.
    for j in 0..2 {
        spec.friction[j].viscous_nms = 1.0;
    }
    let (sub, dt) = (4, 1e-3);
    let h = dt / sub as f64;
    let mut plant = RapierArm::new(spec, settings(sub));
    plant.set_torque(&VecN::<3>::new(0.0, 0.0, 2.0));
    let (mut worst_excess, mut overshoot, mut prev_qd) = (f64::MIN, 0.0f64, 0.0f64);
    for _ in 0..20_000 {
        plant.step(dt);
        let q = plant.q()[2];
        // As for two links: at most one substep of motion at the speed it had, plus 10%.
        worst_excess = worst_excess.max((q - limit) - (1.1 * prev_qd.abs() * h + 1e-9));
        overshoot = overshoot.max(q - limit);
        prev_qd = plant.qd()[2];
    }
    println!(
        "largest overshoot {overshoot:.3e} rad; worst excess over 1.1|q̇|·h {worst_excess:.3e}"
    );
    assert!(
        overshoot > 0.0 || plant.q()[2] > limit - 1e-3,
        "never reached the limit"
    );
    assert!(worst_excess <= 0.0);
    assert!((plant.q()[2] - limit).abs() < 1e-3, "q3 = {}", plant.q()[2]);
    assert!(plant.qd()[2].abs() < 1e-3);
}

#[test]
fn the_three_link_scenario_runs_every_controller_and_the_schemes_beat_ct_tenfold() {
    let sc = common::reg()
        .load(std::path::Path::new("scenarios/three_link.toml"), &[])
        .unwrap();
    assert_eq!(sc.links(), 3);
    let reg = common::reg();
    let rows = armlab::experiment::compare(&sc, reg.all()).unwrap();
    assert_eq!(rows.len(), reg.all().len());
    let late = |name: &str| {
        let r = rows.iter().find(|r| r.controller == name).unwrap();
        assert!(!r.diverged, "{name} diverged");
        r.rms_error_late_m
    };
    let ct = late("ct");
    for s in ["tau", "force", "u", "xd"] {
        println!(
            "{s}: late RMS {:.3e} m, ct {ct:.3e} m, {:.1}×",
            late(s),
            ct / late(s)
        );
        assert!(late(s) * 10.0 <= ct, "{s} is not 10× below ct");
    }
    // The oracle knows the masses: it beats ct too, and the baselines run without diverging.
    assert!(late("oracle") < ct);
    for s in ["adaptive", "lewis"] {
        late(s);
    }
}

#[test]
fn phi_keys_are_refused_on_two_links_and_a_three_link_circle_holds_the_start_phi() {
    let two = armlab::scenario::Scenario::parse(
        &armlab::scenario::PAPER_TOML.replace(
            "[trajectory]\n",
            "[trajectory]\nkind = \"circle\"\ncenter_m = [1.0, 1.0]\nradius_m = 0.2\nperiod_s = 4.0\nphi_rad = 0.3\n",
        ).replace("kind = \"joint_sines\"\njoints = [\n  { offset_rad = 0.5, amplitude_rad = 0.2, omega_radps = 0.7853981633974483 },\n  { offset_rad = 0.5, amplitude_rad = 0.2, omega_radps = 1.2566370614359172 },\n]\n", ""),
        "two.toml",
        &[],
    );
    let e = two.unwrap_err().to_string();
    assert!(
        e.contains("trajectory.phi_rad") && e.contains("needs 3 links"),
        "{e}"
    );
    let sc = armlab::scenario::Scenario::load(
        std::path::Path::new("scenarios/three_link.toml"),
        &[
            "trajectory.kind=\"circle\"".into(),
            "trajectory.center_m=[0.5, 0.6]".into(),
            "trajectory.radius_m=0.1".into(),
            "trajectory.period_s=4.0".into(),
        ],
    )
    .unwrap();
    let start = sc.true_arm::<3>().task_position(&sc.q0::<3>());
    let traj = sc.trajectory::<3>();
    for t in [0.0, 1.3, 3.9] {
        let d = traj.sample(t);
        assert_eq!(d.x[2], start[2]);
        assert_eq!((d.xd[2], d.xdd[2]), (0.0, 0.0));
    }
}

#[test]
fn a_two_link_only_controller_is_refused_on_three_links_and_runs_once_given_a_three_link_build() {
    use armlab::registry::{Built, ControllerSpec, ct::cartesian};
    let sc = common::reg()
        .load(std::path::Path::new("scenarios/three_link.toml"), &[])
        .unwrap();
    let two = ControllerSpec::new("two_only", "ct, built for two links only", |sc| {
        Ok(Box::new(cartesian::<2>(sc, sc.nominal_arm(), None)?) as Built)
    });
    assert_eq!(two.links(), [2]);
    let e = armlab::experiment::summarize(&sc, &two)
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("arm.lengths_m")
            && e.contains("`two_only`")
            && e.contains("[2] links")
            && e.contains("got 3"),
        "{e}"
    );
    let both = two.with_three_links(|sc| {
        Ok(Box::new(cartesian::<3>(sc, sc.nominal_arm(), None)?) as Built<3>)
    });
    assert_eq!(both.links(), [2, 3]);
    let mine = armlab::experiment::summarize(&sc, &both).unwrap();
    let ct = armlab::experiment::summarize(&sc, common::spec("ct")).unwrap();
    // The same law on the same scenario: the same numbers, bit for bit.
    assert_eq!(
        mine.rms_error_late_m.to_bits(),
        ct.rms_error_late_m.to_bits()
    );
    assert_eq!(mine.max_error_m.to_bits(), ct.max_error_m.to_bits());
}
