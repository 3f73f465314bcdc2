//! Flexible joints and backlash on the rapier plant: a rotor and gear behind each joint.
//!
//! The independent model is Tomei's full model of the elastic-joint arm (the rotor's kinetic
//! energy ½ J_m (ω_parent + n θ̇)², with the parent link's rotation in it), written with the
//! planar Lagrangian of tests/common/lagrange.rs. Not Spong's reduced model, which drops the
//! parent's rotation from the rotor's energy: rapier's rotor is a body on the parent link, so its
//! energy has that term, and the reduced model is measurably further from the engine at a low
//! gear ratio (tested below). Backlash has no closed form: its tests check the dead band, when
//! torque first reaches the link, and that impacts never add energy.

use armlab::arm::{Arm, VecN};
use armlab::plant::{
    ArmSpec, Coupling, Drive, Measure, Plant, PlantView, RapierArm, RapierSettings,
};
use nalgebra::DVector;

mod common;
use common::arms::settings;
use common::lagrange::{Body, System, chain_links, joint_at, sum_of};

/// A drive on every joint with these rotor and gear parameters and a spring K with damping D.
fn drive<const N: usize>(jm: f64, n: f64, jg: f64, k: f64, d: f64) -> Drive<N> {
    Drive {
        rotor_inertia_kgm2: [jm; N],
        gear_ratio: [n; N],
        gear_inertia_kgm2: [jg; N],
        coupling: Coupling::Spring {
            stiffness_nm_per_rad: [k; N],
            damping_nms: [d; N],
        },
        measure: Measure::Link,
    }
}

/// Which rotor energy the independent model gives the rotors.
#[derive(Clone, Copy, PartialEq)]
enum RotorModel {
    /// ½ J_m (ω_parent + n θ̇)² (Tomei).
    Full,
    /// ½ J_m (n θ̇)², the parent's rotation left out (Spong).
    Reduced,
}

/// The elastic-joint arm: coordinates (q_0 … q_{N−1}, θ_0 … θ_{N−1}), θ the rotor angle over n,
/// both relative to the parent link; link i and, on its parent, rotor i and gear output i.
fn elastic_bodies<const N: usize>(arm: &Arm<N>, d: &Drive<N>, model: RotorModel) -> Vec<Body> {
    let n = 2 * N;
    let parent = |i: usize| sum_of(n, &(0..i).collect::<Vec<_>>());
    let mut bodies = chain_links(&arm.links, n);
    for i in 0..N {
        let spin = |ratio: f64, inertia: f64| {
            let mut c = if model == RotorModel::Full {
                parent(i)
            } else {
                vec![0.0; n]
            };
            c[N + i] += ratio;
            Body {
                mass: 0.0,
                inertia,
                angle: c,
                com: joint_at(&arm.links, n, i),
            }
        };
        bodies.push(spin(d.gear_ratio[i], d.rotor_inertia_kgm2[i]));
        bodies.push(spin(1.0, d.gear_inertia_kgm2[i]));
    }
    bodies
}

/// Spring and damper between link and rotor, and the actuator torque on the rotor coordinate.
fn elastic_forces<const N: usize>(
    d: &Drive<N>,
    q: &DVector<f64>,
    qd: &DVector<f64>,
    tau: &VecN<N>,
) -> DVector<f64> {
    let Coupling::Spring {
        stiffness_nm_per_rad: k,
        damping_nms: c,
    } = d.coupling
    else {
        unreachable!("a spring drive")
    };
    let mut f = DVector::zeros(2 * N);
    for i in 0..N {
        let s = k[i] * (q[i] - q[N + i]) + c[i] * (qd[i] - qd[N + i]);
        f[i] -= s;
        f[N + i] += s + tau[i];
    }
    f
}

/// A smooth torque that swings an arm about its hanging pose.
fn torque<const N: usize>(t: f64) -> VecN<N> {
    VecN::from_fn(|i, _| [4.0, 1.5, 0.5][i] * ((2.0 + 0.5 * i as f64) * t).sin())
}

/// The hanging start pose with the outer joints bent a little.
fn start<const N: usize>() -> VecN<N> {
    VecN::from_fn(|i, _| [-std::f64::consts::FRAC_PI_2 + 0.4, 0.5, -0.3][i])
}

/// Largest link-angle and rotor-angle gaps between rapier at `substeps` and the independent
/// model over `duration_s`, both driven by [`torque`] held over 1 ms steps.
fn gap<const N: usize>(
    arm: Arm<N>,
    d: Drive<N>,
    model: RotorModel,
    substeps: usize,
    duration_s: f64,
) -> (f64, f64) {
    let q0 = start::<N>();
    let mut spec = ArmSpec::new(arm, q0);
    spec.structure.drive = Some(d);
    let mut plant = RapierArm::new(spec, settings(substeps));
    let held = std::cell::Cell::new(VecN::<N>::zeros());
    let sys = System {
        n: 2 * N,
        bodies: elastic_bodies(&arm, &d, model),
        gravity: arm.gravity_mps2,
        forces: |_t: f64, q: &DVector<f64>, qd: &DVector<f64>| {
            elastic_forces(&d, q, qd, &held.get())
        },
    };
    let mut q = DVector::from_iterator(2 * N, q0.iter().chain(q0.iter()).copied());
    let mut qd = DVector::zeros(2 * N);
    let dt = 1e-3;
    let (mut gq, mut gth): (f64, f64) = (0.0, 0.0);
    for k in 0..(duration_s / dt).round() as usize {
        let tau = torque::<N>(k as f64 * dt);
        held.set(tau);
        plant.set_torque(&tau);
        plant.step(dt);
        sys.integrate(k as f64 * dt, &mut q, &mut qd, dt / 10.0, 10);
        let h = plant.hidden();
        for i in 0..N {
            gq = gq.max((plant.q()[i] - q[i]).abs());
            gth = gth.max((h.rotor_rad[i] - q[N + i]).abs());
        }
    }
    (gq, gth)
}

#[test]
fn rapier_flexible_joints_match_tomeis_full_model_and_the_gap_is_first_order_in_the_substep() {
    // The paper's arm and the three-link arm, rotors with n = 50 and J_m = 2e-4 kg·m² (0.5 kg·m²
    // reflected), K = 200 N·m/rad: a link mode near 9 rad/s, so the deflection reaches 0.05 rad.
    let two = armlab::arm::paper_arm();
    let three = Arm::point_masses([0.5; 3], [1.5, 1.0, 1.0], 9.81);
    let d2 = drive::<2>(2e-4, 50.0, 1e-2, 200.0, 0.5);
    let d3 = drive::<3>(2e-4, 50.0, 1e-2, 200.0, 0.5);
    let (q1, t1) = gap(two, d2, RotorModel::Full, 1, 2.0);
    let (q4, t4) = gap(two, d2, RotorModel::Full, 4, 2.0);
    let (r1, _) = gap(three, d3, RotorModel::Full, 1, 2.0);
    let (r4, _) = gap(three, d3, RotorModel::Full, 4, 2.0);
    println!(
        "two links: q gap {q1:.3e} / {q4:.3e} rad, θ gap {t1:.3e} / {t4:.3e}; three links: {r1:.3e} / {r4:.3e}"
    );
    for (coarse, fine, what) in [
        (q1, q4, "two-link q"),
        (t1, t4, "two-link θ"),
        (r1, r4, "three-link q"),
    ] {
        // Semi-implicit Euler with an implicit spring: first order in h, so 4× finer cuts the gap
        // about 4× (2.5–6×, the rigid arm's band, tests/three_link.rs).
        let ratio = coarse / fine;
        assert!(
            (2.5..6.0).contains(&ratio),
            "{what}: gap ratio {ratio:.2} is not first order ({coarse:.3e} / {fine:.3e})"
        );
        // The rigid arm's bounds over 2 s (6e-3 rad at h = 1 ms, 1.5e-3 at 0.25 ms) doubled for
        // the spring's own integration error; a missing rotor term moves q by ≫ 1e-2 rad.
        assert!(
            coarse < 1.2e-2 && fine < 3e-3,
            "{what}: {coarse:.3e} / {fine:.3e}"
        );
    }
}

#[test]
fn the_full_model_fits_the_engine_better_than_spongs_reduced_model_at_a_low_gear_ratio() {
    // n = 5 with J_m = 0.02 kg·m²: the same 0.5 kg·m² reflected as above, but the rotor's share
    // of the parent's rotation (J_m ω_parent² / 2 + n J_m ω_parent θ̇) is now 10% of the
    // rotor's energy, and the reduced model leaves it out.
    let arm = armlab::arm::paper_arm();
    let d = drive::<2>(0.02, 5.0, 1e-2, 200.0, 0.5);
    let (full, _) = gap(arm, d, RotorModel::Full, 4, 2.0);
    let (reduced, _) = gap(arm, d, RotorModel::Reduced, 4, 2.0);
    println!("h = 0.25 ms: full model {full:.3e} rad, reduced model {reduced:.3e} rad");
    // The full model stays at the integration gap; the reduced one is ≥ 5× further off.
    assert!(full < 3e-3, "full model gap {full:.3e}");
    assert!(
        reduced > 5.0 * full,
        "reduced {reduced:.3e} vs full {full:.3e}"
    );
}

#[test]
fn an_arm_measured_at_the_motor_senses_the_rotor_angle_over_the_gear_ratio() {
    let arm = armlab::arm::paper_arm();
    let mut d = drive::<2>(2e-4, 50.0, 1e-2, 200.0, 0.5);
    d.measure = Measure::Rotor;
    let mut spec = ArmSpec::new(arm, VecN::<2>::new(0.0, 1.2));
    spec.structure.drive = Some(d);
    let mut plant = RapierArm::new(spec, settings(4));
    let mut max_defl: f64 = 0.0;
    for _ in 0..500 {
        plant.step(1e-3);
        let (qs, qds) = plant.sensed_state();
        let h = plant.hidden();
        assert_eq!(qs, h.rotor_rad);
        assert_eq!(qds, h.rotor_radps);
        // θ + deflection is the link angle, to the gear constraint's drift (≪ the deflection).
        let drift = (h.rotor_rad + h.deflection_rad - plant.q()).amax();
        assert!(drift < 1e-6, "θ + δ − q = {drift:.3e}");
        max_defl = max_defl.max(h.deflection_rad.amax());
    }
    // Under gravity the spring deflects by m g l / K ≈ 0.1 rad and oscillates: the sensed angle is
    // not the link's.
    assert!(max_defl > 0.02, "deflection {max_defl:.3e}");
}

/// An arm with backlash of ±δ on both joints: rotor n = 50, J_m = 2e-4 kg·m² (0.5 reflected),
/// gear output 1e-2 kg·m² (2% of it, the scenario's default; at 0.2% rapier's one PGS iteration
/// leaves the loaded dead band's stop 1e-2 rad soft, measured).
fn backlash_arm(delta: f64, gravity: f64) -> ArmSpec<2> {
    let mut arm = armlab::arm::paper_arm();
    arm.gravity_mps2 = gravity;
    let mut spec = ArmSpec::new(arm, VecN::<2>::new(0.0, 1.2));
    spec.structure.drive = Some(Drive {
        rotor_inertia_kgm2: [2e-4; 2],
        gear_ratio: [50.0; 2],
        gear_inertia_kgm2: [1e-2; 2],
        coupling: Coupling::Backlash {
            half_gap_rad: [delta; 2],
        },
        measure: Measure::Link,
    });
    spec
}

#[test]
fn backlash_passes_no_torque_until_the_rotor_has_crossed_the_dead_band() {
    // No gravity, at rest, the link centred in its dead band; a torque τ on joint 1's motor turns
    // rotor and gear alone (inertia n² J_m + J_g = 0.51 kg·m² on the link side, against the fixed
    // base) until they have turned δ: t = √(2 δ (n² J_m + J_g) / τ). The links must not move before.
    let delta = 0.02;
    let mut plant = RapierArm::new(backlash_arm(delta, 0.0), settings(4));
    let tau = 2.0;
    plant.set_torque(&VecN::<2>::new(tau, 0.0));
    let predicted = (2.0 * delta * (50.0f64.powi(2) * 2e-4 + 1e-2) / tau).sqrt();
    let dt = 1e-4;
    let mut moved_at = None;
    for k in 1..=20_000 {
        plant.step(dt);
        let t = k as f64 * dt;
        if moved_at.is_none() && plant.qd()[0].abs() > 1e-6 {
            moved_at = Some(t);
        }
        if t < 0.9 * predicted {
            assert!(
                plant.qd().amax() < 1e-9,
                "the link moved at {t:.4} s: {:?}",
                plant.qd()
            );
        }
    }
    let t = moved_at.expect("the link never moved");
    println!("first push at {t:.4} s, predicted {predicted:.4} s");
    assert!((t - predicted).abs() < 0.03 * predicted + 2.0 * dt);
}

#[test]
fn backlash_holds_each_link_within_its_dead_band_and_impacts_never_add_energy() {
    // Free motion under gravity, no torque, no damping: the links swing and slam the ends of the
    // dead band. Energy (links, rotors, gear outputs) may only fall at the impacts, never rise
    // beyond the integrator's drift, and the deflection never leaves ±δ by more than the
    // stop's give under load.
    let delta = 0.05;
    let spec = backlash_arm(delta, 9.81);
    let d = spec.structure.drive.unwrap();
    let sys = System {
        n: 4,
        bodies: elastic_bodies(&spec.arm, &d, RotorModel::Full),
        gravity: 9.81,
        forces: |_t: f64, _q: &DVector<f64>, _qd: &DVector<f64>| DVector::zeros(4),
    };
    let energy = |p: &RapierArm<2>| {
        let hid = p.hidden();
        let q = DVector::from_vec(vec![p.q()[0], p.q()[1], hid.rotor_rad[0], hid.rotor_rad[1]]);
        let v = DVector::from_vec(vec![
            p.qd()[0],
            p.qd()[1],
            hid.rotor_radps[0],
            hid.rotor_radps[1],
        ]);
        sys.energy(&q, &v)
    };
    let run = |pgs: usize| {
        let mut plant = RapierArm::new(
            spec,
            RapierSettings {
                substeps: 4,
                pgs_iterations: pgs,
            },
        );
        let e0 = energy(&plant);
        let (mut rise, mut over, mut impacts, mut e_min): (f64, f64, usize, f64) =
            (0.0, 0.0, 0, e0);
        let mut was_free = true;
        for _ in 0..5000 {
            plant.step(1e-3);
            let hid = plant.hidden();
            over = over.max(hid.deflection_rad.amax() - delta);
            let free = hid.deflection_rad.amax() < delta - 1e-3;
            if was_free && !free {
                impacts += 1;
            }
            was_free = free;
            let e = energy(&plant);
            e_min = e_min.min(e);
            rise = rise.max(e - e0);
        }
        println!(
            "PGS {pgs}: impacts {impacts}, energy {e0:.3} J → min {e_min:.3} J, largest rise {rise:.3e} J, worst excess over the band {over:.3e} rad"
        );
        (e0, e_min, rise, over, impacts)
    };
    let (e0, e_min, rise, over1, impacts) = run(1);
    let (_, _, _, over4, _) = run(4);
    assert!(
        impacts >= 5,
        "the links should hit the ends of the band, got {impacts}"
    );
    // The stops are velocity-level constraints solved together with the gear's: under a loaded
    // link one PGS iteration per substep leaves them a little give (measured 1.8e-3 rad, 4% of
    // δ); more iterations make them stiffer.
    assert!(
        over1 < 0.06 * delta,
        "deflection left the band by {over1:.3e} rad"
    );
    assert!(
        over4 < 0.5 * over1,
        "4 PGS iterations: {over4:.3e} vs {over1:.3e} rad"
    );
    // The impacts are inelastic (rapier's limits rebound by ~7%): energy falls.
    assert!(
        e_min < e0 - 0.1 * e0.abs(),
        "no energy was lost at the impacts"
    );
    // A rise is integration error only: ≤ 1% of the energy lost.
    assert!(rise < 0.01 * (e0 - e_min), "energy rose by {rise:.3e} J");
}

#[test]
fn the_link_side_inertia_of_a_drive_is_what_its_rotor_and_gear_make_it() {
    // A static check of the model's own assumptions: at q̇ = 0, a torque on joint 1 of a stiff
    // drive accelerates links, rotor and gear together as D₁₁ + n² J_m + J_g (the model's M).
    let arm = armlab::arm::paper_arm();
    let d = drive::<2>(2e-4, 50.0, 1e-2, 200.0, 0.0);
    let sys = System {
        n: 4,
        bodies: elastic_bodies(&arm, &d, RotorModel::Full),
        gravity: 0.0,
        forces: |_t: f64, _q: &DVector<f64>, _qd: &DVector<f64>| DVector::zeros(4),
    };
    let q = DVector::from_vec(vec![0.3, 0.9, 0.3, 0.9]);
    let (m, _) = sys.mass_matrix(&q);
    let d11 = arm.mass_matrix(&VecN::<2>::new(0.3, 0.9));
    // Rotor 2 and gear output 2 sit on link 1 and turn with it.
    assert!((m[(0, 0)] - (d11[(0, 0)] + 2e-4 + 1e-2)).abs() < 1e-12);
    assert!((m[(2, 2)] - (2500.0 * 2e-4 + 1e-2)).abs() < 1e-12);
    // Rotor 2 rides on link 1: its coupling to q_1 is n J_m + J_g (Tomei), 0 in Spong's model.
    assert!(
        (m[(0, 3)] - (50.0 * 2e-4 + 1e-2)).abs() < 1e-12,
        "{}",
        m[(0, 3)]
    );
}
