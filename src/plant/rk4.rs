//! The reference plant: the analytic model integrated with classic fourth-order Runge–Kutta.

use super::{ArmSpec, JointFriction, Payload, Plant, PlantView};
use crate::arm::{Arm, VecN};
use nalgebra::Vector2;

/// The reference plant: the analytic model integrated with classic fourth-order Runge–Kutta.
///
/// It models viscous joint friction and payloads exactly; it has no Coulomb friction, no joint
/// limits (both are non-smooth and belong to the engine) and no structural effect (it is the
/// rigid model), and [`AnalyticArm::new`] refuses them.
#[derive(Clone, Debug)]
pub struct AnalyticArm<const N: usize> {
    spec: ArmSpec<N>,
    /// The arm with the current payloads.
    arm: Arm<N>,
    q: VecN<N>,
    qd: VecN<N>,
    tau_nm: VecN<N>,
    force_n: Vector2<f64>,
    viscous: VecN<N>,
    time_s: f64,
}

/// Why an analytic plant cannot represent a spec.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AnalyticPlantError {
    /// Coulomb friction is set on a joint.
    #[error("the RK4 reference plant has no Coulomb friction (joint {0}); use the rapier plant")]
    Coulomb(usize),
    /// A joint limit is set.
    #[error("the RK4 reference plant has no joint limits (joint {0}); use the rapier plant")]
    Limits(usize),
    /// A structural effect (a rotor, a pendulum, a wall, bending links, armature) is set.
    #[error("the RK4 reference plant is the rigid model and has no {0}; use the rapier plant")]
    Structural(&'static str),
}

impl<const N: usize> AnalyticArm<N> {
    /// An RK4 plant for `spec`; fails if the spec asks for Coulomb friction or joint limits.
    pub fn new(spec: ArmSpec<N>) -> Result<Self, AnalyticPlantError> {
        if let Some(name) = spec.structure.effect_names().first() {
            return Err(AnalyticPlantError::Structural(name));
        }
        for i in 0..N {
            if spec.friction[i].coulomb_nm != 0.0 {
                return Err(AnalyticPlantError::Coulomb(i));
            }
            if spec.limits[i].is_some() {
                return Err(AnalyticPlantError::Limits(i));
            }
        }
        Ok(Self {
            spec,
            arm: spec.arm,
            q: spec.q0,
            qd: spec.qd0,
            tau_nm: VecN::zeros(),
            force_n: Vector2::zeros(),
            viscous: VecN::from_fn(|i, _| spec.friction[i].viscous_nms),
            time_s: 0.0,
        })
    }

    /// q̈ at a state under the held torque, viscous friction and external force.
    fn accel(&self, q: &VecN<N>, qd: &VecN<N>) -> VecN<N> {
        let mut tau = self.tau_nm - self.viscous.component_mul(qd);
        if self.force_n != Vector2::zeros() {
            // τ_ext = J_eeᵀ F (eq. 3 for the position rows).
            tau += self.arm.ee_jacobian(q).transpose() * self.force_n;
        }
        self.arm.forward_dynamics(q, qd, &tau)
    }

    /// The arm with its current payloads.
    pub fn arm(&self) -> &Arm<N> {
        &self.arm
    }
}

impl<const N: usize> PlantView<N> for AnalyticArm<N> {
    fn set_torque(&mut self, tau_nm: &VecN<N>) {
        self.tau_nm = *tau_nm;
    }

    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn q(&self) -> VecN<N> {
        self.q
    }

    fn qd(&self) -> VecN<N> {
        self.qd
    }

    fn ee_position(&self) -> Vector2<f64> {
        self.arm.ee_position(&self.q)
    }

    fn ee_velocity(&self) -> Vector2<f64> {
        self.arm.ee_jacobian(&self.q) * self.qd
    }

    fn set_payloads(&mut self, payloads: &[Payload]) {
        self.arm = self.spec.arm_with(payloads);
    }

    fn set_joint_friction(&mut self, joint: usize, friction: JointFriction) {
        // Coulomb friction cannot be represented here; only the viscous part is taken.
        self.viscous[joint] = friction.viscous_nms;
    }

    fn set_external_force(&mut self, force_n: Vector2<f64>) {
        self.force_n = force_n;
    }
}

impl<const N: usize> Plant<N> for AnalyticArm<N> {
    fn step(&mut self, dt: f64) {
        let (q, v) = (self.q, self.qd);
        let a1 = self.accel(&q, &v);
        let (q2, v2) = (q + v * (0.5 * dt), v + a1 * (0.5 * dt));
        let a2 = self.accel(&q2, &v2);
        let (q3, v3) = (q + v2 * (0.5 * dt), v + a2 * (0.5 * dt));
        let a3 = self.accel(&q3, &v3);
        let (q4, v4) = (q + v3 * dt, v + a3 * dt);
        let a4 = self.accel(&q4, &v4);
        self.q = q + (v + v2 * 2.0 + v3 * 2.0 + v4) * (dt / 6.0);
        self.qd = v + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (dt / 6.0);
        self.time_s += dt;
    }
}
