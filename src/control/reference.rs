//! The joint-space reference of the joint-space baselines: the desired Cartesian path mapped to
//! (q_d, q̇_d, q̈_d) by inverse kinematics on the elbow branch of the start pose, with the angles
//! kept continuous from one instant to the next.

use crate::arm::{Arm, JointMotion, Singularity, VecN, elbow_of};
use crate::trajectory::Desired;

/// The desired joint motion, tracked instant by instant.
#[derive(Clone, Copy, Debug)]
pub struct JointReference<const N: usize> {
    /// The elbow branch (sign of sin q2) of the start pose.
    elbow: f64,
    /// The last q_d (the start pose before the first instant): each new solution is taken within
    /// half a turn of it, so q_d never jumps by a whole turn.
    last_q: VecN<N>,
    sing: Singularity,
}

impl<const N: usize> JointReference<N> {
    /// A reference on the elbow branch of the start pose `q0`.
    pub fn new(q0: &VecN<N>, sing: Singularity) -> Self {
        Self {
            elbow: elbow_of(q0),
            last_q: *q0,
            sing,
        }
    }

    /// (q_d, q̇_d, q̈_d) for the desired task motion at this instant, from the model's kinematics
    /// (lengths are known exactly; only the masses are wrong).
    pub fn sample(&mut self, model: &Arm<N>, des: &Desired<N>) -> JointMotion<N> {
        let m = model.joint_motion(
            (&des.x, &des.xd, &des.xdd),
            self.elbow,
            &self.last_q,
            &self.sing,
        );
        self.last_q = m.q;
        m
    }
}
