//! Inverse kinematics: the joint motion (q, q̇, q̈) that gives a task motion (X, Ẋ, Ẍ), on one
//! elbow branch, for the joint-space controllers.

use super::cartesian::Singularity;
use super::linalg::determinant;
use super::{Arm, VecN};
use std::f64::consts::TAU;

/// A joint motion from inverse kinematics.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointMotion<const N: usize> {
    /// Joint angles, in rad.
    pub q: VecN<N>,
    /// Joint rates q̇ = J⁻¹ Ẋ, in rad/s.
    pub qd: VecN<N>,
    /// Joint accelerations q̈ = J⁻¹ (Ẍ − J̇ q̇), in rad/s².
    pub qdd: VecN<N>,
    /// True when J was near singular and the damped inverse was used for q̇ and q̈.
    pub singular: bool,
    /// True when the position was out of reach and was clamped onto the boundary.
    pub clamped: bool,
}

/// The elbow branch of a pose: the sign of sin q2 (+1 for one link, or on the singular q2 = 0).
pub fn elbow_of<const N: usize>(q: &VecN<N>) -> f64 {
    if N >= 2 && q[1].sin() < 0.0 {
        -1.0
    } else {
        1.0
    }
}

/// `angle` plus the whole turn that brings it nearest to `near`.
fn unwrap_near(angle: f64, near: f64) -> f64 {
    angle + TAU * ((near - angle) / TAU).round()
}

impl<const N: usize> Arm<N> {
    /// Joint angles that put the task position at `x`, on the elbow branch `elbow` (the sign of
    /// sin q2, see [`elbow_of`]), each angle within half a turn of `near`; and whether `x` was out
    /// of reach (it is then clamped onto the nearest reachable point of the same direction).
    ///
    /// Two links: the law of cosines for q2 and the direction to the wrist for q1. Three links: the
    /// same for the wrist point X − l3 (cos φ, sin φ), then q3 = φ − q1 − q2. One link: q1 = elbow ·
    /// arccos(x / l1).
    pub fn inverse_kinematics(&self, x: &VecN<N>, elbow: f64, near: &VecN<N>) -> (VecN<N>, bool) {
        let mut q = VecN::<N>::zeros();
        let l = |i: usize| self.links[i].length_m;
        let clamp = |c: f64| (c.clamp(-1.0, 1.0), !(c.abs() <= 1.0));
        let clamped = if N == 1 {
            let (c, out) = clamp(x[0] / l(0));
            q[0] = elbow * c.acos();
            out
        } else {
            let (mut wx, mut wy) = (x[0], x[1]);
            if N == 3 {
                let (s, c) = x[2].sin_cos();
                wx -= l(2) * c;
                wy -= l(2) * s;
            }
            let (l1, l2) = (l(0), l(1));
            let r2 = wx * wx + wy * wy;
            let (c2, out) = clamp((r2 - l1 * l1 - l2 * l2) / (2.0 * l1 * l2));
            q[1] = elbow * c2.acos();
            let s2 = q[1].sin();
            q[0] = wy.atan2(wx) - (l2 * s2).atan2(l1 + l2 * c2);
            if N == 3 {
                q[2] = x[2] - q[0] - q[1];
            }
            out
        };
        (VecN::from_fn(|i, _| unwrap_near(q[i], near[i])), clamped)
    }

    /// The joint motion for a task motion (X, Ẋ, Ẍ): inverse kinematics on branch `elbow` near
    /// `near`, then q̇ = J⁻¹ Ẋ and q̈ = J⁻¹ (Ẍ − J̇ q̇), differentiating eq. (1) analytically. Near
    /// a singular J the damped inverse of [`Arm::cartesian`] is used and `singular` is set.
    pub fn joint_motion(
        &self,
        (x, xd, xdd): (&VecN<N>, &VecN<N>, &VecN<N>),
        elbow: f64,
        near: &VecN<N>,
        sing: &Singularity,
    ) -> JointMotion<N> {
        let (q, clamped) = self.inverse_kinematics(x, elbow, near);
        let f = self.frames(&q);
        let j = Self::jacobian_from(&f);
        let (j_inv, singular) = self.jacobian_inverse(&j, determinant(&j), sing);
        let qd = j_inv * xd;
        let qdd = j_inv * (xdd - self.jdot_qdot_from(&f, &Self::link_rates(&qd)));
        JointMotion {
            q,
            qd,
            qdd,
            singular,
            clamped,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::Link;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// A joint motion mapped forward by eq. (1) and back recovers itself, on both branches and
    /// across whole turns of the joints.
    fn round_trip<const N: usize>(arm: &Arm<N>, seed: u64) {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let sing = Singularity::default();
        for _ in 0..200 {
            let q = VecN::<N>::from_fn(|_, _| rng.gen_range(-7.0..7.0));
            if N >= 2 && q[1].sin().abs() < 0.1 {
                continue;
            }
            let qd = VecN::<N>::from_fn(|_, _| rng.gen_range(-3.0..3.0));
            let qdd = VecN::<N>::from_fn(|_, _| rng.gen_range(-10.0..10.0));
            let (x, xd, xdd) = arm.task_motion(&q, &qd, &qdd);
            let near = q + VecN::from_fn(|_, _| rng.gen_range(-1.0..1.0));
            let m = arm.joint_motion((&x, &xd, &xdd), elbow_of(&q), &near, &sing);
            assert!(!m.singular && !m.clamped);
            // Angles to round-off of the arc functions; the rates through J⁻¹ (|J⁻¹| ≤ 10 here).
            assert!((m.q - q).amax() < 1e-9, "q {} vs {q}", m.q);
            assert!((m.qd - qd).amax() < 1e-8, "q̇ {} vs {qd}", m.qd);
            assert!((m.qdd - qdd).amax() < 1e-7, "q̈ {} vs {qdd}", m.qdd);
        }
    }

    #[test]
    fn joint_motion_inverts_task_motion_on_the_elbow_branch() {
        round_trip(&crate::arm::paper_arm(), 1);
        let link = |l: f64| Link::point_mass(l, 1.0);
        round_trip(
            &Arm {
                links: [link(1.0), link(0.7), link(0.3)],
                gravity_mps2: 9.81,
            },
            2,
        );
    }

    #[test]
    fn out_of_reach_position_is_clamped_and_flagged() {
        let arm = crate::arm::paper_arm();
        let x = VecN::<2>::new(2.5, 0.0);
        let (q, clamped) = arm.inverse_kinematics(&x, 1.0, &VecN::zeros());
        assert!(clamped);
        assert!(q.amax() < 1e-12, "a stretched arm along x, got {q}");
    }
}
