//! The Cartesian dynamics of eq. (4): D* = J⁻ᵀ D J⁻¹ and h* = J⁻ᵀ h − D* J̇ q̇, with a damped
//! inverse near a singular Jacobian.

use super::linalg::{determinant, inverse};
use super::{Arm, MatN, VecN};
use serde::{Deserialize, Serialize};

/// The Cartesian dynamics of eq. (4) at one state, and the kinematics it was built from.
#[derive(Clone, Copy, Debug)]
pub struct Cartesian<const N: usize> {
    /// Task position X, in m (and rad for φ).
    pub x: VecN<N>,
    /// Task velocity Ẋ = J q̇ (eq. 1).
    pub xd: VecN<N>,
    /// The Jacobian J(q).
    pub j: MatN<N>,
    /// J⁻¹, or a damped least-squares inverse when `singular` is set.
    pub j_inv: MatN<N>,
    /// J̇ q̇, the velocity-product part of Ẍ (eq. 1).
    pub jdot_qdot: VecN<N>,
    /// D* = J⁻ᵀ D J⁻¹ (eq. 4).
    pub d_star: MatN<N>,
    /// h* = J⁻ᵀ h − D* J̇ q̇ (eq. 4).
    pub h_star: VecN<N>,
    /// det J.
    pub det_j: f64,
    /// True when |det J| fell below the singularity threshold and the damped inverse was used.
    pub singular: bool,
}

/// Parameters of the damped inverse used near a singular Jacobian.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Singularity {
    /// Threshold on |det J| / Π l_i below which J counts as singular (for 2 links: |sin q2|).
    pub det_threshold: f64,
    /// Largest damping λ of the damped least-squares inverse, reached at det J = 0, in m.
    pub max_damping: f64,
}

impl Default for Singularity {
    fn default() -> Self {
        // |sin q2| < 0.05 is within 2.9° of a stretched or folded arm: J⁻¹ grows 20× beyond its
        // value at q2 = 90°, which is where computed torque starts to demand unrealistic torques.
        Self {
            det_threshold: 0.05,
            max_damping: 0.05,
        }
    }
}

impl<const N: usize> Arm<N> {
    /// J⁻¹ and whether it is the damped one: below `sing.det_threshold` of normalised |det J| the
    /// damped least-squares inverse Jᵀ(J Jᵀ + λ² I)⁻¹ replaces it, with λ growing from 0 at the
    /// threshold to `sing.max_damping` at det J = 0.
    pub(super) fn jacobian_inverse(
        &self,
        j: &MatN<N>,
        det_j: f64,
        sing: &Singularity,
    ) -> (MatN<N>, bool) {
        let m = det_j.abs() / self.det_scale();
        match (m >= sing.det_threshold).then(|| inverse(j)).flatten() {
            Some(inv) => (inv, false),
            None => {
                let ratio = (m / sing.det_threshold).min(1.0);
                let lambda2 = sing.max_damping.powi(2) * (1.0 - ratio * ratio) + 1e-12;
                let jjt = j * j.transpose() + MatN::identity() * lambda2;
                let inv = inverse(&jjt)
                    .map(|x| j.transpose() * x)
                    .unwrap_or_else(MatN::zeros);
                (inv, true)
            }
        }
    }

    /// The Cartesian dynamics of eq. (4) at a state.
    ///
    /// Near a singular J (normalised |det J| below `sing.det_threshold`) the inverse is replaced by
    /// the damped least-squares inverse Jᵀ(J Jᵀ + λ² I)⁻¹, with λ growing from 0 at the threshold to
    /// `sing.max_damping` at det J = 0, and `singular` is set so the caller can record a warning.
    pub fn cartesian(&self, q: &VecN<N>, qd: &VecN<N>, sing: &Singularity) -> Cartesian<N> {
        let f = self.frames(q);
        let w = Self::link_rates(qd);
        let j = Self::jacobian_from(&f);
        let jdot_qdot = self.jdot_qdot_from(&f, &w);
        let d = self.mass_matrix_from(&f);
        let h = self.bias_from(&f, &w);
        let det_j = determinant(&j);
        let (j_inv, singular) = self.jacobian_inverse(&j, det_j, sing);
        let j_inv_t = j_inv.transpose();
        let d_star = j_inv_t * d * j_inv; // eq. (4)
        let h_star = j_inv_t * h - d_star * jdot_qdot; // eq. (4)
        Cartesian {
            x: Self::task_from(&f, q.sum()),
            xd: j * qd,
            j,
            j_inv,
            jdot_qdot,
            d_star,
            h_star,
            det_j,
            singular,
        }
    }
}
