//! The rapier plant against the RK4 analytic model, open loop, for several solver substeps h.
//!
//! `cargo run --release --example plant_agreement` prints, for each h = dt / substeps, the largest
//! joint-angle gap over 1 s and 2 s under a fixed torque profile (the one of tests/plant.rs), and the
//! energy drift over 10 s of free swing.

use armlab::arm::{VecN, paper_arm};
use armlab::plant::{AnalyticArm, ArmSpec, Plant, PlantView, RapierArm, RapierSettings};

fn main() {
    let q0 = VecN::<2>::new(-std::f64::consts::FRAC_PI_2 + 0.4, 0.5);
    let torque = |t: f64| VecN::<2>::new(8.0 * (2.0 * t).sin(), 3.0 * (3.0 * t).cos());
    println!("| substeps | h (ms) | gap 1 s (rad) | gap 2 s (rad) | energy drift 10 s (J) |");
    println!("|---:|---:|---:|---:|---:|");
    for substeps in [1, 2, 4, 8, 16] {
        let settings = RapierSettings {
            substeps,
            pgs_iterations: 1,
        };
        let spec = ArmSpec::new(paper_arm(), q0);
        let mut rapier = RapierArm::new(spec, settings);
        let mut rk4 = AnalyticArm::new(spec).unwrap();
        let (mut g1, mut g2) = (0.0f64, 0.0f64);
        for k in 0..2000 {
            let tau = torque(k as f64 * 1e-3);
            rapier.set_torque(&tau);
            rk4.set_torque(&tau);
            rapier.step(1e-3);
            rk4.step(1e-3);
            let gap = (rapier.q() - rk4.q()).amax();
            if k < 1000 {
                g1 = g1.max(gap);
            }
            g2 = g2.max(gap);
        }
        let arm = paper_arm();
        let mut free = RapierArm::new(
            ArmSpec::new(arm, VecN::<2>::new(-std::f64::consts::FRAC_PI_2 + 0.5, 0.3)),
            settings,
        );
        let e0 = arm.energy(&free.q(), &free.qd());
        let mut drift = 0.0f64;
        for _ in 0..10_000 {
            free.step(1e-3);
            drift = drift.max((arm.energy(&free.q(), &free.qd()) - e0).abs());
        }
        println!(
            "| {substeps} | {:.4} | {g1:.2e} | {g2:.2e} | {drift:.2e} |",
            1.0 / substeps as f64
        );
    }
}
