//! The analytic planar N-link revolute arm: kinematics, joint-space dynamics and the Cartesian
//! dynamics of eq. (4).
//!
//! Everything here is a pure function of the parameters and the state. The arm moves in the x–y
//! plane; gravity, when present, points along −y (a vertical plane of motion).
//!
//! Conventions:
//! - `q[i]` is the angle of joint `i`, relative to link `i−1` (absolute for link 0), in rad.
//! - `θ_i = q_0 + … + q_i` is the absolute angle of link `i`.
//! - Link `i` spans from joint `i` (its proximal end, the origin of its local frame) to joint `i+1`
//!   along its local x axis.
//! - The task space has dimension `N`: the first `N` components of (x, y, φ) of the end effector.
//!   For the paper's 2-link arm that is (x, y); a 3-link arm gets (x, y, φ).

//!
//! The model is split by what it computes: [`kinematics`] (X, J, J̇q̇), [`dynamics`] (D, h),
//! [`cartesian`] (D*, h* of eq. 4), [`inverse`] (inverse kinematics for joint-space control),
//! [`regressor`] (the dynamics linear in the inertial parameters, and the matrix C) and [`linalg`]
//! (the small-matrix algebra they share).

pub mod cartesian;
pub mod dynamics;
pub mod inverse;
pub mod kinematics;
pub mod linalg;
pub mod regressor;

pub use cartesian::{Cartesian, Singularity};
pub use inverse::{JointMotion, elbow_of};
pub use linalg::{determinant, inverse};
pub use regressor::{LINK_PARAMS, Params, Regressor};

use nalgebra::{SMatrix, SVector, Vector2};
use serde::{Deserialize, Serialize};

/// An N-vector of joint or task quantities.
pub type VecN<const N: usize> = SVector<f64, N>;
/// An N×N matrix of joint or task quantities.
pub type MatN<const N: usize> = SMatrix<f64, N, N>;

/// Standard gravity, in m/s².
pub const STANDARD_GRAVITY_MPS2: f64 = 9.81;

/// The inertial and geometric parameters of one rigid link.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Link {
    /// Distance from this link's joint to the next joint (or the end effector), in m.
    pub length_m: f64,
    /// Mass of the link, in kg.
    pub mass_kg: f64,
    /// Centre of mass in the link frame (x along the link, y across it), in m.
    pub com_m: [f64; 2],
    /// Moment of inertia about the centre of mass, about the z axis, in kg·m².
    pub inertia_kgm2: f64,
}

impl Link {
    /// A massless rod of length `length_m` carrying a point mass `mass_kg` at its distal end.
    pub fn point_mass(length_m: f64, mass_kg: f64) -> Self {
        Self {
            length_m,
            mass_kg,
            com_m: [length_m, 0.0],
            inertia_kgm2: 0.0,
        }
    }

    /// A uniform thin rod: centre of mass at mid-length, inertia m l² / 12.
    pub fn uniform_rod(length_m: f64, mass_kg: f64) -> Self {
        Self {
            length_m,
            mass_kg,
            com_m: [0.5 * length_m, 0.0],
            inertia_kgm2: mass_kg * length_m * length_m / 12.0,
        }
    }

    /// The link with its mass and inertia multiplied by the given factors (the centre of mass stays).
    pub fn scaled(&self, mass_factor: f64, inertia_factor: f64) -> Self {
        Self {
            mass_kg: self.mass_kg * mass_factor,
            inertia_kgm2: self.inertia_kgm2 * inertia_factor,
            ..*self
        }
    }

    /// The rigid combination of this link with a point mass `mass_kg` at `at_m` in the link frame.
    ///
    /// Mass adds, the centre of mass is the weighted mean, and the inertia follows the parallel-axis
    /// theorem. A zero total mass keeps the link's own centre of mass.
    pub fn with_point_mass(&self, mass_kg: f64, at_m: [f64; 2]) -> Self {
        let m = self.mass_kg + mass_kg;
        if m <= 0.0 {
            return *self;
        }
        let c1 = Vector2::from(self.com_m);
        let c2 = Vector2::from(at_m);
        let c = (c1 * self.mass_kg + c2 * mass_kg) / m;
        let inertia = self.inertia_kgm2
            + self.mass_kg * (c1 - c).norm_squared()
            + mass_kg * (c2 - c).norm_squared();
        Self {
            length_m: self.length_m,
            mass_kg: m,
            com_m: [c.x, c.y],
            inertia_kgm2: inertia,
        }
    }
}

/// A planar serial arm of `N` revolute joints, with gravity along −y in the plane of motion.
///
/// ```
/// use armlab::arm::{VecN, paper_arm};
/// let arm = paper_arm();
/// let q = VecN::<2>::new(0.5, 0.5);
/// // D is symmetric positive definite, and the end effector is within reach.
/// let d = arm.mass_matrix(&q);
/// assert!(d[(0, 1)] == d[(1, 0)] && d.determinant() > 0.0);
/// assert!(arm.ee_position(&q).norm() <= arm.reach_m());
/// ```
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arm<const N: usize> {
    /// The links, from the base outwards.
    pub links: [Link; N],
    /// Magnitude of gravity along −y, in m/s² (0 for a horizontal arm).
    pub gravity_mps2: f64,
}

impl<const N: usize> Arm<N> {
    /// An arm whose links are point masses at their distal ends (the classic Lewis et al. example).
    pub fn point_masses(lengths_m: [f64; N], masses_kg: [f64; N], gravity_mps2: f64) -> Self {
        Self {
            links: std::array::from_fn(|i| Link::point_mass(lengths_m[i], masses_kg[i])),
            gravity_mps2,
        }
    }

    /// An arm made of uniform rods.
    pub fn uniform_rods(lengths_m: [f64; N], masses_kg: [f64; N], gravity_mps2: f64) -> Self {
        Self {
            links: std::array::from_fn(|i| Link::uniform_rod(lengths_m[i], masses_kg[i])),
            gravity_mps2,
        }
    }

    /// The arm with every link's mass and inertia scaled by per-link factors.
    pub fn scaled(&self, mass_factors: [f64; N], inertia_factors: [f64; N]) -> Self {
        Self {
            links: std::array::from_fn(|i| {
                self.links[i].scaled(mass_factors[i], inertia_factors[i])
            }),
            gravity_mps2: self.gravity_mps2,
        }
    }

    /// The arm with a point mass `mass_kg` rigidly attached to link `link` at `at_m` (link frame).
    pub fn with_point_mass(&self, link: usize, mass_kg: f64, at_m: [f64; 2]) -> Self {
        let mut out = *self;
        out.links[link] = self.links[link].with_point_mass(mass_kg, at_m);
        out
    }

    /// Sum of the link lengths: the reach of the arm, in m.
    pub fn reach_m(&self) -> f64 {
        self.links.iter().map(|l| l.length_m).sum()
    }
}

/// The paper's arm (Boutalis et al., §6): l1 = l2 = 1 m, m1 = 0.8 kg, m2 = 2.4 kg, point masses at
/// the distal ends, gravity in the plane of motion.
pub fn paper_arm() -> Arm<2> {
    Arm::point_masses([1.0, 1.0], [0.8, 2.4], STANDARD_GRAVITY_MPS2)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn attached_point_mass_combines_by_parallel_axis() {
        let rod = Link::uniform_rod(1.0, 1.2);
        let both = rod.with_point_mass(0.5, [1.0, 0.0]);
        assert!((both.mass_kg - 1.7).abs() < 1e-15);
        let c = (1.2 * 0.5 + 0.5 * 1.0) / 1.7;
        assert!((both.com_m[0] - c).abs() < 1e-15);
        let i = 0.1 + 1.2 * (0.5 - c).powi(2) + 0.5 * (1.0 - c).powi(2);
        assert!((both.inertia_kgm2 - i).abs() < 1e-14);
    }
}
