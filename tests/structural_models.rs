//! A swinging payload, flexible links and rotor inertia on the rapier plant, each against an
//! independent model, open loop, with the gap first order in the substep (as tests/three_link.rs
//! checks the rigid arm):
//! - pendulum: the Lagrangian of arm plus pendulum (tests/common/lagrange.rs);
//! - flexible links: armlab's own N-link dynamics (`Arm<N·k>`, one link per segment) with springs
//!   K = EI k / L at the inner joints;
//! - armature: (D(q) + diag(J)) q̈ + h(q, q̇) = τ.

use armlab::arm::{Arm, Link, MatN, VecN, inverse};
use armlab::plant::{ArmSpec, FlexibleLinks, Pendulum, Plant, PlantView, RapierArm};
use nalgebra::DVector;

mod common;
use common::arms::settings;
use common::lagrange::{Arm as Term, Body, Forces, System, absolute, chain_links, joint_at};

/// A smooth torque that swings an arm about its hanging pose.
fn torque<const N: usize>(t: f64) -> VecN<N> {
    VecN::from_fn(|i, _| [4.0, 1.5, 0.5][i] * ((2.0 + 0.5 * i as f64) * t).sin())
}

/// The hanging start pose with the outer joints bent a little.
fn start<const N: usize>() -> VecN<N> {
    VecN::from_fn(|i, _| [-std::f64::consts::FRAC_PI_2 + 0.4, 0.5, -0.3][i])
}

/// Assert that the gaps at a substep and at a quarter of it are first order and within `bounds`.
fn first_order(what: &str, coarse: f64, fine: f64, bounds: (f64, f64)) {
    println!("{what}: gap {coarse:.3e} rad coarse, {fine:.3e} rad 4× finer");
    let ratio = coarse / fine;
    assert!(
        (2.5..6.0).contains(&ratio),
        "{what}: gap ratio {ratio:.2} is not first order"
    );
    assert!(
        coarse < bounds.0 && fine < bounds.1,
        "{what}: {coarse:.3e} / {fine:.3e} rad"
    );
}

/// Arm plus pendulum: coordinates (q_0 … q_{N−1}, p), p the pendulum's angle against the tool.
fn pendulum_system<'a, const N: usize>(
    arm: &Arm<N>,
    p: &Pendulum,
    tau: &'a std::cell::Cell<VecN<N>>,
) -> System<Forces<'a>> {
    let n = N + 1;
    let mut bodies = chain_links(&arm.links, n);
    let mut bob = joint_at(&arm.links, n, N);
    bob.push(Term {
        len: p.length_m,
        c: absolute(n, N),
        phase: 0.0,
    });
    bodies.push(Body {
        mass: p.mass_kg,
        inertia: 0.0,
        angle: absolute(n, N),
        com: bob,
    });
    let damping = p.damping_nms;
    System {
        n,
        bodies,
        gravity: arm.gravity_mps2,
        forces: Box::new(move |_t: f64, _q: &DVector<f64>, qd: &DVector<f64>| {
            let t = tau.get();
            DVector::from_fn(n, |i, _| if i < N { t[i] } else { -damping * qd[N] })
        }),
    }
}

/// Largest gap in q and in the pendulum's angle from the vertical, over 2 s.
fn pendulum_gap<const N: usize>(arm: Arm<N>, p: Pendulum, substeps: usize) -> (f64, f64, f64) {
    let q0 = start::<N>();
    let mut spec = ArmSpec::new(arm, q0);
    spec.structure.pendulum = Some(p);
    let mut plant = RapierArm::new(spec, settings(substeps));
    let held = std::cell::Cell::new(VecN::<N>::zeros());
    let sys = pendulum_system(&arm, &p, &held);
    let p0 = p.start_rad - std::f64::consts::FRAC_PI_2 - q0.sum();
    let mut q = DVector::from_iterator(N + 1, q0.iter().copied().chain([p0]));
    let mut qd = DVector::zeros(N + 1);
    let dt = 1e-3;
    let (mut gq, mut gp, mut swing): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for k in 0..2000 {
        let tau = torque::<N>(k as f64 * dt);
        held.set(tau);
        plant.set_torque(&tau);
        plant.step(dt);
        sys.integrate(k as f64 * dt, &mut q, &mut qd, dt / 10.0, 10);
        let psi = q.sum() + std::f64::consts::FRAC_PI_2;
        let h = plant.hidden();
        gq = gq.max(
            (0..N)
                .map(|i| (plant.q()[i] - q[i]).abs())
                .fold(0.0, f64::max),
        );
        gp = gp.max((h.pendulum[0] - psi).abs());
        swing = swing.max(psi.abs());
    }
    (gq, gp, swing)
}

#[test]
fn rapier_pendulum_at_the_tool_matches_the_lagrangian_of_arm_and_pendulum_first_order() {
    let p = Pendulum {
        mass_kg: 0.5,
        length_m: 0.4,
        damping_nms: 0.01,
        start_rad: 0.3,
    };
    let two = armlab::arm::paper_arm();
    let three = Arm::point_masses([0.5; 3], [1.5, 1.0, 1.0], 9.81);
    let (q1, p1, swing) = pendulum_gap(two, p, 1);
    let (q4, p4, _) = pendulum_gap(two, p, 4);
    println!("two links: the pendulum swings up to {swing:.2} rad from the vertical");
    // The rigid arm's bounds (tests/three_link.rs): 6e-3 and 1.5e-3 rad over 2 s. A wrong bob
    // mass or a rod on the wrong body moves q and the pendulum by ≫ 1e-2 rad.
    first_order("two links, q", q1, q4, (6e-3, 1.5e-3));
    first_order("two links, pendulum", p1, p4, (1.2e-2, 3e-3));
    assert!(swing > 0.3, "the pendulum should swing, got {swing:.2} rad");
    let (q1, p1, _) = pendulum_gap(three, p, 1);
    let (q4, p4, _) = pendulum_gap(three, p, 4);
    first_order("three links, q", q1, q4, (6e-3, 1.5e-3));
    first_order("three links, pendulum", p1, p4, (1.2e-2, 3e-3));
}

/// A point-mass free joint: the pendulum alone, on a fixed tool, is the simple pendulum.
#[test]
fn a_pendulum_on_a_held_arm_swings_at_the_simple_pendulum_period() {
    // The arm hangs straight down (a stable rest, no torque), its point masses 10⁴ times the bob's:
    // the pivot barely moves, and the pendulum is the simple pendulum.
    let mut arm = armlab::arm::paper_arm();
    arm.links[1].mass_kg = 500.0;
    arm.links[0].mass_kg = 500.0;
    let p = Pendulum {
        mass_kg: 0.05,
        length_m: 0.5,
        damping_nms: 0.0,
        start_rad: 0.05,
    };
    let q0 = VecN::<2>::new(-std::f64::consts::FRAC_PI_2, 0.0);
    let mut spec = ArmSpec::new(arm, q0);
    spec.structure.pendulum = Some(p);
    let mut plant = RapierArm::new(spec, settings(4));
    let (dt, mut crossings, mut last) = (1e-4, Vec::new(), plant.hidden().pendulum[0]);
    for k in 1..=60_000 {
        plant.step(dt);
        let a = plant.hidden().pendulum[0];
        if last < 0.0 && a >= 0.0 {
            crossings.push(k as f64 * dt - dt * a / (a - last));
        }
        last = a;
    }
    let period = (crossings[crossings.len() - 1] - crossings[0]) / (crossings.len() - 1) as f64;
    // T = 2π √(L/g) (1 + θ₀²/16) at 0.05 rad.
    let expected =
        2.0 * std::f64::consts::PI * (0.5f64 / 9.81).sqrt() * (1.0 + 0.05f64.powi(2) / 16.0);
    println!(
        "period {period:.5} s, expected {expected:.5} s over {} swings",
        crossings.len()
    );
    assert!((period - expected).abs() < 2e-3 * expected);
}

/// One classic RK4 step of h for q̈ = accel(q, q̇).
fn rk4<const M: usize>(
    q: &mut VecN<M>,
    qd: &mut VecN<M>,
    h: f64,
    accel: impl Fn(&VecN<M>, &VecN<M>) -> VecN<M>,
) {
    let (q0, v0) = (*q, *qd);
    let a1 = accel(&q0, &v0);
    let (q2, v2) = (q0 + v0 * (0.5 * h), v0 + a1 * (0.5 * h));
    let a2 = accel(&q2, &v2);
    let (q3, v3) = (q0 + v2 * (0.5 * h), v0 + a2 * (0.5 * h));
    let a3 = accel(&q3, &v3);
    let (q4, v4) = (q0 + v3 * h, v0 + a3 * h);
    let a4 = accel(&q4, &v4);
    *q = q0 + (v0 + v2 * 2.0 + v3 * 2.0 + v4) * (h / 6.0);
    *qd = v0 + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (h / 6.0);
}

/// Armlab's N-link model of a link cut in segments: k uniform rods of length L/k and mass m/k.
fn segmented<const N: usize, const M: usize>(arm: &Arm<N>, k: usize) -> Arm<M> {
    assert_eq!(N * k, M);
    Arm {
        links: std::array::from_fn(|s| {
            let l = &arm.links[s / k];
            Link::uniform_rod(l.length_m / k as f64, l.mass_kg / k as f64)
        }),
        gravity_mps2: arm.gravity_mps2,
    }
}

/// Largest gap of the encoder angles and of the inner joints between rapier and `Arm<M>` with
/// joint springs, over 2 s.
fn flexible_gap<const N: usize, const M: usize>(
    arm: Arm<N>,
    f: FlexibleLinks<N>,
    substeps: usize,
) -> (f64, f64, f64) {
    let k = f.segments;
    let q0 = start::<N>();
    let mut spec = ArmSpec::new(arm, q0);
    spec.structure.flexible_links = Some(f);
    let mut plant = RapierArm::new(spec, settings(substeps));
    let model = segmented::<N, M>(&arm, k);
    let stiff: [f64; M] = std::array::from_fn(|s| {
        if s % k == 0 {
            0.0
        } else {
            f.joint_stiffness_nm_per_rad(s / k, arm.links[s / k].length_m)
        }
    });
    let damp: [f64; M] = std::array::from_fn(|s| {
        if s % k == 0 {
            0.0
        } else {
            f.damping_nms[s / k]
        }
    });
    let accel = |q: &VecN<M>, qd: &VecN<M>, tau: &VecN<N>| {
        let t = VecN::<M>::from_fn(|s, _| {
            let input = if s % k == 0 { tau[s / k] } else { 0.0 };
            input - stiff[s] * q[s] - damp[s] * qd[s]
        });
        model.forward_dynamics(q, qd, &t)
    };
    let mut q = VecN::<M>::from_fn(|s, _| if s % k == 0 { q0[s / k] } else { 0.0 });
    let mut qd = VecN::<M>::zeros();
    let (dt, sub) = (1e-3, 10);
    let h = dt / sub as f64;
    let (mut gq, mut gs, mut bent): (f64, f64, f64) = (0.0, 0.0, 0.0);
    for step in 0..2000 {
        let tau = torque::<N>(step as f64 * dt);
        plant.set_torque(&tau);
        plant.step(dt);
        for _ in 0..sub {
            rk4(&mut q, &mut qd, h, |q, v| accel(q, v, &tau));
        }
        let hid = plant.hidden();
        let inner: Vec<f64> = (0..M).filter(|s| s % k != 0).map(|s| q[s]).collect();
        assert_eq!(hid.segments().len(), inner.len());
        for (a, b) in hid.segments().iter().zip(&inner) {
            gs = gs.max((a - b).abs());
            bent = bent.max(b.abs());
        }
        for i in 0..N {
            gq = gq.max((plant.q()[i] - q[i * k]).abs());
        }
    }
    (gq, gs, bent)
}

#[test]
fn rapier_flexible_links_match_the_segmented_n_link_model_with_joint_springs_first_order() {
    // Uniform rods of the paper's masses; EI = 60 N·m² puts the outer link's first cantilever
    // mode near 18 rad/s (ω₁ = 1.875² √(EI / (μ L⁴))); four segments (K = 240 N·m/rad). The
    // segments' own fastest mode is ≈ 140 rad/s (K on a quarter rod), so the gap is in its
    // first-order regime only once ωh ≪ 1: measured 5.3e-3, 2.1e-3, 7.0e-4, 2.0e-4 rad at 1, 4,
    // 16 and 64 substeps (ratios 2.5, 3.0, 3.6). The check is made at 4 and 16.
    let two = Arm::uniform_rods([1.0, 1.0], [0.8, 2.4], 9.81);
    let f2 = FlexibleLinks {
        segments: 4,
        bending_stiffness_nm2: [60.0; 2],
        damping_nms: [0.05; 2],
    };
    let (q4, s4, bent) = flexible_gap::<2, 8>(two, f2, 4);
    let (q16, s16, _) = flexible_gap::<2, 8>(two, f2, 16);
    println!("two links: inner joints bend up to {bent:.3e} rad");
    // A link that bends a tenth as much as the gap would pass unseen; this one bends 7× the gap.
    assert!(bent > 5.0 * q4, "the links should bend, got {bent:.3e} rad");
    first_order("two links, q (4 and 16 substeps)", q4, q16, (3e-3, 1e-3));
    first_order(
        "two links, inner joints (4 and 16 substeps)",
        s4,
        s16,
        (3e-3, 1e-3),
    );
    let three = Arm::uniform_rods([0.5; 3], [1.5, 1.0, 1.0], 9.81);
    let f3 = FlexibleLinks {
        segments: 3,
        bending_stiffness_nm2: [20.0; 3],
        damping_nms: [0.02; 3],
    };
    let (q4, s4, _) = flexible_gap::<3, 9>(three, f3, 4);
    let (q16, s16, _) = flexible_gap::<3, 9>(three, f3, 16);
    first_order("three links, q (4 and 16 substeps)", q4, q16, (3e-3, 1e-3));
    first_order(
        "three links, inner joints (4 and 16 substeps)",
        s4,
        s16,
        (3e-3, 1e-3),
    );
}

/// Largest gap between rapier with armature J and (D + diag J) q̈ + h = τ, over 2 s.
fn armature_gap<const N: usize>(arm: Arm<N>, j: [f64; N], substeps: usize) -> f64 {
    let q0 = start::<N>();
    let mut spec = ArmSpec::new(arm, q0);
    spec.structure.armature_kgm2 = Some(j);
    let mut plant = RapierArm::new(spec, settings(substeps));
    let accel = |q: &VecN<N>, qd: &VecN<N>, tau: &VecN<N>| {
        let d = arm.mass_matrix(q) + MatN::<N>::from_diagonal(&VecN::from(j));
        inverse(&d).expect("D + diag(J) is invertible") * (tau - arm.bias(q, qd))
    };
    let (mut q, mut qd) = (q0, VecN::<N>::zeros());
    let (dt, sub) = (1e-3, 10);
    let h = dt / sub as f64;
    let mut gap: f64 = 0.0;
    for step in 0..2000 {
        let tau = torque::<N>(step as f64 * dt);
        plant.set_torque(&tau);
        plant.step(dt);
        for _ in 0..sub {
            rk4(&mut q, &mut qd, h, |q, v| accel(q, v, &tau));
        }
        gap = gap.max((plant.q() - q).amax());
    }
    gap
}

#[test]
fn rapier_armature_matches_d_plus_diag_j_first_order_and_moves_the_arm() {
    let two = armlab::arm::paper_arm();
    let j2 = [0.5, 0.3];
    first_order(
        "two links",
        armature_gap(two, j2, 1),
        armature_gap(two, j2, 4),
        (6e-3, 1.5e-3),
    );
    let three = Arm::point_masses([0.5; 3], [1.5, 1.0, 1.0], 9.81);
    let j3 = [0.2, 0.1, 0.05];
    first_order(
        "three links",
        armature_gap(three, j3, 1),
        armature_gap(three, j3, 4),
        (6e-3, 1.5e-3),
    );
    // The armature is not a rounding error: without it the arm moves by ≫ the gap.
    let without = armature_gap(two, [1e-12; 2], 4);
    let with = armature_gap(two, j2, 4);
    assert!(without < 1.5e-3 && with < 1.5e-3);
    let moved = {
        let mut a = RapierArm::new(ArmSpec::new(two, start::<2>()), settings(4));
        let mut spec = ArmSpec::new(two, start::<2>());
        spec.structure.armature_kgm2 = Some(j2);
        let mut b = RapierArm::new(spec, settings(4));
        let mut m: f64 = 0.0;
        for step in 0..2000 {
            let tau = torque::<2>(step as f64 * 1e-3);
            a.set_torque(&tau);
            b.set_torque(&tau);
            a.step(1e-3);
            b.step(1e-3);
            m = m.max((a.q() - b.q()).amax());
        }
        m
    };
    println!("armature moves the arm by {moved:.3e} rad");
    assert!(
        moved > 20.0 * with,
        "armature effect {moved:.3e} vs gap {with:.3e}"
    );
}
