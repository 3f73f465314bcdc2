//! The cost per physics step of each structural effect, as a ratio to the rigid arm measured in
//! the same repetition: the plant alone, and one arm-step in a world of [`BATCH`] such arms.

use super::{median, paired, rate};
use crate::arm::VecN;
use crate::plant::{Plant, PlantView, RapierBatch};
use crate::scenario::{LINKS, Scenario};
use serde::Serialize;

/// Arms per world in the batched figures.
pub const BATCH: usize = 16;

/// Each effect of scenarios/structural/ on the paper's arm, as `--set` overrides of the paper
/// scenario with that file's values (a test checks that they build the file's structure).
pub const EFFECTS: [(&str, &[&str]); 7] = [
    (
        "flexible_joints",
        &[
            "arm.flexible_joints.stiffness_nm_per_rad=[10000.0,2500.0]",
            "arm.flexible_joints.damping_nms=[10.0,1.5]",
            "arm.flexible_joints.rotor_inertia_kgm2=[2e-5,2e-5]",
            "arm.flexible_joints.gear_ratio=[100.0,100.0]",
        ],
    ),
    (
        "flexible_joints_rotor",
        &[
            "arm.flexible_joints.stiffness_nm_per_rad=[10000.0,2500.0]",
            "arm.flexible_joints.damping_nms=[10.0,1.5]",
            "arm.flexible_joints.rotor_inertia_kgm2=[2e-4,2e-4]",
            "arm.flexible_joints.gear_ratio=[100.0,100.0]",
            "arm.flexible_joints.measure=\"rotor\"",
        ],
    ),
    (
        "backlash",
        &[
            "arm.backlash.half_gap_rad=[0.005,0.005]",
            "arm.backlash.rotor_inertia_kgm2=[2e-5,2e-5]",
            "arm.backlash.gear_ratio=[100.0,100.0]",
        ],
    ),
    (
        "pendulum",
        &[
            "arm.pendulum.mass_kg=0.5",
            "arm.pendulum.length_m=0.3",
            "arm.pendulum.damping_nms=0.01",
        ],
    ),
    (
        "contact",
        &[
            "arm.contact.wall_point_m=[1.60,1.2]",
            "arm.contact.wall_normal=[-1.0,0.0]",
            "arm.contact.wall_half_length_m=1.0",
            "arm.contact.wall_thickness_m=0.1",
            "arm.contact.tool_radius_m=0.02",
            "arm.contact.friction=0.3",
        ],
    ),
    (
        "flexible_links",
        &[
            "arm.mass_model=\"uniform_rod\"",
            "model.mass_model=\"uniform_rod\"",
            "arm.flexible_links.segments=4",
            "arm.flexible_links.bending_stiffness_nm2=[500.0,175.0]",
            "arm.flexible_links.damping_nms=[0.05,0.05]",
            "arm.armature.rotor_inertia_kgm2=[1e-4,1e-4]",
            "arm.armature.gear_ratio=[100.0,100.0]",
        ],
    ),
    (
        "armature",
        &[
            "arm.armature.rotor_inertia_kgm2=[2e-5,2e-5]",
            "arm.armature.gear_ratio=[100.0,100.0]",
        ],
    ),
];

/// The bench's scenario with effect `i` of [`EFFECTS`].
pub fn scenario(i: usize, duration_s: f64) -> Scenario {
    let mut o: Vec<String> = EFFECTS[i].1.iter().map(|s| s.to_string()).collect();
    o.extend([
        "timing.control_period_s=0.001".into(),
        "timing.physics_dt_s=0.001".into(),
        format!("timing.duration_s={duration_s:?}"),
    ]);
    Scenario::parse(crate::scenario::PAPER_TOML, "<built-in paper.toml>", &o)
        .expect("the structural bench scenarios are valid")
}

/// One effect's cost.
#[derive(Clone, Debug, Serialize)]
pub struct EffectCost {
    /// The effect (the scenario of scenarios/structural/ it copies).
    pub effect: String,
    /// The plant alone, physics steps per second.
    pub plant_steps_per_s: f64,
    /// Its cost per step over the rigid arm's, both alone (paired within each repetition).
    pub plant_cost_over_rigid: f64,
    /// One arm-step in a world of [`BATCH`] such arms, per second.
    pub batched_arm_steps_per_s: f64,
    /// Its cost per arm-step over the rigid arm's in a world of as many.
    pub batched_cost_over_rigid: f64,
}

/// Arm-steps per second of [`BATCH`] arms of `sc` in one world under the replayed torques.
fn batched_rate(budget_s: f64, sc: &Scenario, torques: &[VecN<LINKS>]) -> f64 {
    let make = || {
        let mut b = RapierBatch::<LINKS>::new(sc.world_key());
        let ids: Vec<_> = (0..BATCH).map(|_| b.insert(sc.arm_spec())).collect();
        (b, ids)
    };
    let (mut world, mut ids) = make();
    let mut i = 0;
    rate(budget_s, (100 * BATCH) as u64, || {
        for _ in 0..100 {
            if i == torques.len() {
                (world, ids) = make();
                i = 0;
            }
            for &id in &ids {
                world
                    .arm(id)
                    .expect("the ids were made by this world")
                    .set_torque(&torques[i]);
            }
            world.step();
            i += 1;
        }
    })
}

/// The plant alone: steps per second under the replayed torques, restarting at their end.
fn alone_rate(budget_s: f64, sc: &Scenario, torques: &[VecN<LINKS>]) -> f64 {
    let mut plant = sc.rapier_plant::<LINKS>();
    let mut i = 0;
    rate(budget_s, 1000, || {
        for _ in 0..1000 {
            if i == torques.len() {
                plant = sc.rapier_plant();
                i = 0;
            }
            plant.set_torque(&torques[i]);
            plant.step(1e-3);
            i += 1;
        }
    })
}

/// Every effect's cost: `reps` interleaved repetitions of `budget_s` per item, each effect's
/// rates paired with the rigid arm's of the same repetition. Each plant replays the torques
/// that ct applied on it in a closed loop, so that it follows its own scenario's motion.
pub fn costs(budget_s: f64, reps: usize) -> Vec<EffectCost> {
    let rigid = super::scenario(20.0);
    let rigid_torques = super::recorded_torques::<LINKS>(&rigid);
    let effects: Vec<(Scenario, Vec<VecN<LINKS>>)> = (0..EFFECTS.len())
        .map(|i| {
            let sc = scenario(i, 20.0);
            let t = super::recorded_torques::<LINKS>(&sc);
            (sc, t)
        })
        .collect();
    let n = effects.len();
    let (mut r_alone, mut r_batch) = (Vec::new(), Vec::new());
    let (mut alone, mut batch) = (vec![Vec::new(); n], vec![Vec::new(); n]);
    for _ in 0..reps {
        r_alone.push(alone_rate(budget_s, &rigid, &rigid_torques));
        r_batch.push(batched_rate(budget_s, &rigid, &rigid_torques));
        for (k, (sc, t)) in effects.iter().enumerate() {
            alone[k].push(alone_rate(budget_s, sc, t));
            batch[k].push(batched_rate(budget_s, sc, t));
        }
    }
    (0..n)
        .map(|k| EffectCost {
            effect: EFFECTS[k].0.to_string(),
            plant_steps_per_s: median(alone[k].clone()),
            plant_cost_over_rigid: paired(&r_alone, &alone[k]),
            batched_arm_steps_per_s: median(batch[k].clone()),
            batched_cost_over_rigid: paired(&r_batch, &batch[k]),
        })
        .collect()
}
