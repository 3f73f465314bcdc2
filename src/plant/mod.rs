//! The plants a controller acts on, behind two small traits ([`PlantView`] to read and drive an
//! arm, [`Plant`] to also step it): the true rapier2d multibody arm ([`RapierArm`]), many such
//! arms sharing one rapier world ([`RapierBatch`]), and an RK4 integration of the analytic model
//! ([`AnalyticArm`]) that serves as the reference and the speed limit. A true arm may have
//! structural effects the model lacks ([`structure`]: rotors and gears, elastic or with backlash,
//! a pendulum, a wall, bending links, rotor inertia); their states are the plant's [`Hidden`]
//! states.

pub mod batch;
mod bodies;
pub mod hidden;
pub mod rapier;
pub mod rk4;
mod state;
pub mod structure;

pub use batch::{ArmId, BatchArm, RapierBatch, StaleArm, WorldKey};
pub use hidden::{Hidden, HiddenKinds};
pub use rapier::{RapierArm, RapierSettings};
pub use rk4::{AnalyticArm, AnalyticPlantError};
pub use structure::{
    Contact, Coupling, Drive, FlexibleLinks, MAX_SEGMENT_JOINTS, Measure, Pendulum, Structure,
};

use crate::arm::{Arm, VecN};
use nalgebra::Vector2;
use serde::{Deserialize, Serialize};

/// Friction at one joint: dry (Coulomb) and viscous.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointFriction {
    /// Coulomb (dry) friction torque, in N·m.
    #[serde(default)]
    pub coulomb_nm: f64,
    /// Viscous friction coefficient, in N·m·s/rad.
    #[serde(default)]
    pub viscous_nms: f64,
}

/// A point mass rigidly attached to a link.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    /// Index of the link that carries it (0 is the link at the base).
    pub link: usize,
    /// Mass, in kg.
    pub mass_kg: f64,
    /// Position in the link frame (x along the link from its joint), in m.
    pub at_m: [f64; 2],
}

impl Payload {
    /// A point mass at the end effector of an arm.
    pub fn at_end_effector<const N: usize>(arm: &Arm<N>, mass_kg: f64) -> Self {
        Self {
            link: N - 1,
            mass_kg,
            at_m: [arm.links[N - 1].length_m, 0.0],
        }
    }
}

/// Everything that defines a physical arm and its start: the true parameters, not the model's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmSpec<const N: usize> {
    /// Link parameters and gravity.
    pub arm: Arm<N>,
    /// Friction at each joint.
    pub friction: [JointFriction; N],
    /// Optional [lower, upper] limit of each joint angle, in rad.
    pub limits: [Option<[f64; 2]>; N],
    /// Initial joint angles, in rad.
    pub q0: VecN<N>,
    /// Initial joint rates, in rad/s.
    pub qd0: VecN<N>,
    /// Bodies and joints the model does not have (none by default).
    pub structure: Structure<N>,
}

impl<const N: usize> ArmSpec<N> {
    /// A frictionless arm without limits, starting at `q0` at rest.
    pub fn new(arm: Arm<N>, q0: VecN<N>) -> Self {
        Self {
            arm,
            friction: [JointFriction::default(); N],
            limits: [None; N],
            q0,
            qd0: VecN::zeros(),
            structure: Structure::default(),
        }
    }

    /// The arm's links with these payloads rigidly added.
    pub fn arm_with(&self, payloads: &[Payload]) -> Arm<N> {
        payloads.iter().fold(self.arm, |arm, p| {
            arm.with_point_mass(p.link, p.mass_kg, p.at_m)
        })
    }
}

/// An arm as the control loop sees it between physics steps: its state, its torque, and the
/// effects that scheduled events change. It does not step itself: a stand-alone plant adds that
/// ([`Plant`]); an arm of a [`RapierBatch`] is stepped together with the rest of its world.
pub trait PlantView<const N: usize> {
    /// Hold these joint torques, in N·m, until they are set again.
    fn set_torque(&mut self, tau_nm: &VecN<N>);
    /// Simulated time, in s.
    fn time_s(&self) -> f64;
    /// Joint angles, in rad (unwrapped).
    fn q(&self) -> VecN<N>;
    /// Joint rates, in rad/s.
    fn qd(&self) -> VecN<N>;
    /// End-effector position, in m.
    fn ee_position(&self) -> Vector2<f64>;
    /// End-effector velocity, in m/s.
    fn ee_velocity(&self) -> Vector2<f64>;
    /// Replace the set of attached payloads; takes effect from the next step.
    fn set_payloads(&mut self, payloads: &[Payload]);
    /// Change the friction of one joint; takes effect from the next step.
    fn set_joint_friction(&mut self, joint: usize, friction: JointFriction);
    /// Hold an external force, in N, on the end effector until it is set again.
    fn set_external_force(&mut self, force_n: Vector2<f64>);
    /// The joint angles and rates the controller's encoders read, in rad and rad/s: q and q̇,
    /// unless the arm's drives are measured at the motor (see [`Measure`]).
    fn sensed_state(&self) -> (VecN<N>, VecN<N>) {
        (self.q(), self.qd())
    }
    /// The states the controller's model does not have (none for a rigid arm).
    fn hidden(&self) -> Hidden<N> {
        Hidden::default()
    }
}

/// A simulated arm that steps itself: joint torques in, sensed joint and end-effector state out.
pub trait Plant<const N: usize>: PlantView<N> {
    /// Advance the simulation by `dt_s` seconds.
    fn step(&mut self, dt_s: f64);
}
