//! The states of a true arm that the controller's rigid model does not have, as the plant reports
//! them at a control instant (logged on their own topic, drawn in the scene).

use super::structure::MAX_SEGMENT_JOINTS;
use crate::arm::VecN;

/// Which groups of hidden states a plant has.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct HiddenKinds {
    /// Rotor angles and rates (drives, armature).
    pub rotors: bool,
    /// Deflections between rotor and link (flexible joints, backlash).
    pub deflections: bool,
    /// A pendulum's angle and rate.
    pub pendulum: bool,
    /// The tool's contact with a wall.
    pub contact: bool,
    /// Inner joints of flexible links.
    pub segments: bool,
}

impl HiddenKinds {
    /// True when the plant has none.
    pub fn is_empty(&self) -> bool {
        *self == Self::default()
    }
}

/// The hidden states at one instant; the groups a plant lacks are zero (and `kinds` says which it
/// has).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hidden<const N: usize> {
    /// Which groups are present.
    pub kinds: HiddenKinds,
    /// Rotor angles on the link side, θ = θ_m / n, in rad (relative to the parent link, as q).
    pub rotor_rad: VecN<N>,
    /// Rotor rates on the link side, θ̇ = θ̇_m / n, in rad/s.
    pub rotor_radps: VecN<N>,
    /// Deflection of each link from its gear output (the spring's or the dead band's angle), in
    /// rad: q ≈ θ + deflection.
    pub deflection_rad: VecN<N>,
    /// The pendulum's angle from the downward vertical and its rate, in rad and rad/s.
    pub pendulum: [f64; 2],
    /// The pendulum's joint angle relative to the tool's body, in rad (for drawing).
    pub pendulum_joint_rad: f64,
    /// The force of the wall on the tool, in N (world frame; 0 out of contact).
    pub contact_force_n: [f64; 2],
    /// The contact point, in m (world frame; the last one while out of contact).
    pub contact_point_m: [f64; 2],
    /// How deep the tool's ball is in the wall, in m (0 out of contact).
    pub penetration_m: f64,
    /// True while the tool touches the wall.
    pub in_contact: bool,
    /// Angles of the inner joints of the flexible links, link by link, in rad.
    pub segment_rad: [f64; MAX_SEGMENT_JOINTS],
    /// How many of `segment_rad` are used.
    pub segment_joints: usize,
    /// Each link's bending: how far its distal end lies off the line of its first segment, in m.
    pub bend_m: VecN<N>,
}

impl<const N: usize> Default for Hidden<N> {
    fn default() -> Self {
        Self {
            kinds: HiddenKinds::default(),
            rotor_rad: VecN::zeros(),
            rotor_radps: VecN::zeros(),
            deflection_rad: VecN::zeros(),
            pendulum: [0.0; 2],
            pendulum_joint_rad: 0.0,
            contact_force_n: [0.0; 2],
            contact_point_m: [0.0; 2],
            penetration_m: 0.0,
            in_contact: false,
            segment_rad: [0.0; MAX_SEGMENT_JOINTS],
            segment_joints: 0,
            bend_m: VecN::zeros(),
        }
    }
}

impl<const N: usize> Hidden<N> {
    /// The inner-joint angles in use.
    pub fn segments(&self) -> &[f64] {
        &self.segment_rad[..self.segment_joints]
    }
}
