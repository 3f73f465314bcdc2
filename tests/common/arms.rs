//! Arms and plant settings shared by the plant tests: the rapier settings of a given substep
//! count, the general three-link arm, and the free-swing energy drift.

use armlab::arm::{Arm, Link, VecN};
use armlab::plant::{ArmSpec, Plant, PlantView, RapierArm, RapierSettings};

/// Rapier settings with `substeps` substeps per step and one PGS iteration.
pub fn settings(substeps: usize) -> RapierSettings {
    RapierSettings {
        substeps,
        pgs_iterations: 1,
    }
}

/// The arm of scenarios/three_link.toml: point masses 1.5, 1.0, 1.0 kg on 0.5 m links.
pub fn three_link_arm() -> Arm<3> {
    Arm::point_masses([0.5; 3], [1.5, 1.0, 1.0], 9.81)
}

/// A three-link arm with offset centres of mass and inertias of their own, so that no term of
/// D, h or the regressor Y is zero by symmetry.
pub fn general_arm() -> Arm<3> {
    let link = |l: f64, m: f64, c: [f64; 2], i: f64| Link {
        length_m: l,
        mass_kg: m,
        com_m: c,
        inertia_kgm2: i,
    };
    Arm {
        links: [
            link(0.6, 2.0, [0.25, 0.03], 0.07),
            link(0.5, 1.2, [0.3, -0.02], 0.03),
            link(0.4, 0.7, [0.15, 0.01], 0.012),
        ],
        gravity_mps2: 9.81,
    }
}

/// Largest |E(t) − E(0)| over 10 s of free motion of `arm` released at `q0` on the rapier plant
/// with `substeps` substeps of a 1 ms step, and the peak kinetic energy, both in J.
pub fn energy_drift<const N: usize>(arm: Arm<N>, q0: VecN<N>, substeps: usize) -> (f64, f64) {
    let mut plant = RapierArm::new(ArmSpec::new(arm, q0), settings(substeps));
    let e0 = arm.energy(&plant.q(), &plant.qd());
    let (mut drift, mut swing): (f64, f64) = (0.0, 0.0);
    for _ in 0..10_000 {
        plant.step(1e-3);
        let e = arm.energy(&plant.q(), &plant.qd());
        drift = drift.max((e - e0).abs());
        swing = swing.max(arm.kinetic_energy(&plant.q(), &plant.qd()));
    }
    (drift, swing)
}
