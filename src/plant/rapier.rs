//! The true plant: a rapier2d multibody arm in reduced coordinates with the real parameters.

use super::bodies::{ArmBodies, SameArm};
use super::{ArmSpec, Hidden, JointFriction, Payload, Plant, PlantView};
use crate::arm::VecN;
use nalgebra::Vector2;
use rapier2d_f64::prelude as rp;
use serde::{Deserialize, Serialize};

/// Solver settings of the rapier plant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RapierSettings {
    /// Solver substeps per step (rapier's `num_solver_iterations`); h = dt / substeps.
    pub substeps: usize,
    /// PGS iterations inside each substep (rapier's `num_internal_pgs_iterations`).
    pub pgs_iterations: usize,
}

impl Default for RapierSettings {
    fn default() -> Self {
        // rapier's own defaults.
        Self {
            substeps: 4,
            pgs_iterations: 1,
        }
    }
}

/// The true plant: a rapier2d multibody chain in reduced coordinates with the real parameters.
///
/// Link i is a dynamic body whose origin is its proximal joint, with explicit mass properties and
/// no colliders; it never sleeps. Joint torques are applied as +τ_i on link i and −τ_i on its
/// parent (rapier has no generalized-force API). Coulomb friction and viscous damping are rapier's
/// own per-DoF constraints; rapier's default joint damping is removed. The spec's
/// [`Structure`](super::Structure) adds rotors, gears, springs, segments, a pendulum and colliders
/// ([`super::bodies`]).
///
/// ```
/// use armlab::arm::{VecN, paper_arm};
/// use armlab::plant::{ArmSpec, Plant, PlantView, RapierArm, RapierSettings};
/// // The paper's arm, held still against gravity by the model's own gravity torque.
/// let arm = paper_arm();
/// let q0 = VecN::<2>::new(0.3, 0.9);
/// let mut plant = RapierArm::new(ArmSpec::new(arm, q0), RapierSettings::default());
/// plant.set_torque(&arm.bias(&q0, &VecN::zeros()));
/// for _ in 0..100 {
///     plant.step(1e-3);
/// }
/// assert!((plant.q() - q0).norm() < 1e-6);
/// ```
pub struct RapierArm<const N: usize> {
    world: rp::PhysicsWorld,
    arm: ArmBodies<N>,
}

impl<const N: usize> RapierArm<N> {
    /// Build the multibody for `spec` in a world of its own, with these solver settings.
    pub fn new(spec: ArmSpec<N>, settings: RapierSettings) -> Self {
        let mut world = new_world(settings, spec.arm.gravity_mps2);
        let arm = ArmBodies::insert(&mut world, spec, 0);
        Self { world, arm }
    }

    /// The end effector's velocity as the engine's last link body has it, v + ω × r, in m/s:
    /// a reading independent of [`PlantView::ee_velocity`]'s J(q) q̇ (inside rapier the bodies'
    /// velocities lag the generalized velocities by up to a substep).
    pub fn ee_body_velocity(&self) -> Vector2<f64> {
        let body = &self.world.bodies[self.arm.tool.0];
        let v = body.velocity_at_point(self.arm.ee_world(&self.world));
        Vector2::new(v.x, v.y)
    }
}

/// An empty rapier world with armlab's solver settings and this gravity, in m/s² (downwards).
pub(super) fn new_world(settings: RapierSettings, gravity_mps2: f64) -> rp::PhysicsWorld {
    let mut world = rp::PhysicsWorld::new();
    world.gravity = rp::Vector::new(0.0, -gravity_mps2);
    world.integration_parameters.num_solver_iterations = settings.substeps.max(1);
    world.integration_parameters.num_internal_pgs_iterations = settings.pgs_iterations.max(1);
    world
}

impl<const N: usize> PlantView<N> for RapierArm<N> {
    fn set_torque(&mut self, tau_nm: &VecN<N>) {
        self.arm.set_torque(tau_nm);
    }

    fn time_s(&self) -> f64 {
        self.arm.time_s
    }

    fn q(&self) -> VecN<N> {
        self.arm.q(&self.world)
    }

    fn qd(&self) -> VecN<N> {
        self.arm.qd(&self.world)
    }

    fn ee_position(&self) -> Vector2<f64> {
        self.arm.ee_position(&self.world)
    }

    fn ee_velocity(&self) -> Vector2<f64> {
        self.arm.ee_velocity(&self.world)
    }

    fn set_payloads(&mut self, payloads: &[Payload]) {
        self.arm.set_payloads(&mut self.world, payloads);
    }

    fn set_joint_friction(&mut self, joint: usize, friction: JointFriction) {
        self.arm
            .set_joint_friction(&mut self.world, joint, friction);
    }

    fn set_external_force(&mut self, force_n: Vector2<f64>) {
        self.arm.set_external_force(force_n);
    }

    fn sensed_state(&self) -> (VecN<N>, VecN<N>) {
        self.arm.sensed(&self.world)
    }

    fn hidden(&self) -> Hidden<N> {
        self.arm.hidden(&self.world)
    }
}

impl<const N: usize> Plant<N> for RapierArm<N> {
    fn step(&mut self, dt_s: f64) {
        self.arm.load_inputs(&mut self.world);
        self.world.integration_parameters.dt = dt_s;
        self.world.step_with_events(&SameArm, &());
        self.arm.time_s += dt_s;
    }
}
