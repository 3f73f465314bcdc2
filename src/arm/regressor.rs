//! The dynamics written linear in the inertial parameters, for adaptive control:
//! Y(q, q̇, q̇_r, q̈_r) a = D(q) q̈_r + C(q, q̇) q̇_r + g(q) (Slotine & Li, 1987), and the matrix C
//! itself, chosen so that Ḋ − 2C is skew-symmetric.
//!
//! A planar link's dynamics are linear in four parameters: its mass m, its first moments m c_x and
//! m c_y (centre of mass times mass, in the link frame) and its inertia about its own joint,
//! Ī = I + m (c_x² + c_y²). For a rigid planar body the gyroscopic term vanishes, so
//! C = Σ_i m_i J_ciᵀ J̇_ci (J_ci the Jacobian of link i's centre of mass): then C + Cᵀ = Ḋ, hence
//! Ḋ − 2C = Cᵀ − C is skew-symmetric, and C q̇ is the velocity-product part of h (Kane's sum in
//! [`super::dynamics`]).
//!
//! Not every parameter is excited: the first link's mass never enters (its centre of mass turns
//! about a fixed joint), and the second link's mass enters only in fixed combinations with the
//! first link's first moment and inertia. Those directions lie in the null space of Y at every
//! state, so gradient adaptation (â' = −Γ Yᵀ s) never moves them: they keep the value they start
//! with.

use super::kinematics::perp;
use super::{Arm, Link, MatN, VecN};
use nalgebra::Vector2;

/// Parameters per link: m (kg), m c_x and m c_y (kg·m), Ī = I + m|c|² (kg·m²).
pub const LINK_PARAMS: usize = 4;

/// The inertial parameters of every link, `[m, m c_x, m c_y, Ī]` per link.
pub type Params<const N: usize> = [[f64; LINK_PARAMS]; N];

/// Y at one state: for link `i` and parameter `p`, `cols[i][p]` is the column of joint torques
/// that parameter multiplies.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Regressor<const N: usize> {
    /// Columns of Y, grouped by link.
    pub cols: [[VecN<N>; LINK_PARAMS]; N],
}

impl<const N: usize> Regressor<N> {
    /// Y a: the joint torques, in N·m, that the parameters `a` give.
    pub fn apply(&self, a: &Params<N>) -> VecN<N> {
        let mut tau = VecN::zeros();
        for (cols, link) in self.cols.iter().zip(a) {
            for (col, p) in cols.iter().zip(link) {
                tau += col * *p;
            }
        }
        tau
    }

    /// Yᵀ s, grouped as the parameters are.
    pub fn transpose_mul(&self, s: &VecN<N>) -> Params<N> {
        self.cols.map(|link| link.map(|col| col.dot(s)))
    }
}

impl Link {
    /// The four parameters the dynamics are linear in: `[m, m c_x, m c_y, I + m|c|²]`.
    pub fn params(&self) -> [f64; LINK_PARAMS] {
        let [cx, cy] = self.com_m;
        let m = self.mass_kg;
        [
            m,
            m * cx,
            m * cy,
            self.inertia_kgm2 + m * (cx * cx + cy * cy),
        ]
    }
}

impl<const N: usize> Arm<N> {
    /// Every link's parameters (see [`Link::params`]).
    pub fn params(&self) -> Params<N> {
        self.links.map(|l| l.params())
    }

    /// The regressor Y(q, q̇, q̇_r, q̈_r) with Y a = D(q) q̈_r + C(q, q̇) q̇_r + g(q) for this arm's
    /// geometry and gravity, whatever its inertial parameters a (Slotine & Li's reference motion
    /// q̇_r, q̈_r; with q̇_r = q̇ and q̈_r = q̈ it is the inverse dynamics).
    ///
    /// Per link i, with joint positions p_k, link axis e_i, link rate θ̇_i and the world offset
    /// ρ_i = R_i c_i of the centre of mass, the reference acceleration of the centre of mass is
    /// β_i + Ω̇_i ρ_i^⊥ − Ω_i θ̇_i ρ_i, where β_i = Σ_k≤i q̈_rk (p_i − p_k)^⊥ + q̇_rk (ṗ_i − ṗ_k)^⊥,
    /// Ω_i = Σ_k≤i q̇_rk and Ω̇_i = Σ_k≤i q̈_rk. Projected on joint k ≤ i through the column
    /// a_ik + ρ_i^⊥ (a_ik = (p_i − p_k)^⊥) and with gravity b_i = β_i + g ŷ, the torque is linear
    /// in m_i (a_ik·b_i), in m_i ρ_i (which is m c_x e_i + m c_y e_i^⊥) and in Ī_i (Ω̇_i).
    pub fn regressor(
        &self,
        q: &VecN<N>,
        qd: &VecN<N>,
        qd_r: &VecN<N>,
        qdd_r: &VecN<N>,
    ) -> Regressor<N> {
        let f = self.frames(q);
        let w = Self::link_rates(qd);
        let g = Vector2::new(0.0, self.gravity_mps2);
        // Joint velocities ṗ_i.
        let mut pd = [Vector2::zeros(); N];
        for i in 1..N {
            pd[i] = pd[i - 1] + perp(f.axis[i - 1]) * (self.links[i - 1].length_m * w[i - 1]);
        }
        let mut cols = [[VecN::zeros(); LINK_PARAMS]; N];
        let (mut om, mut om_d) = (0.0, 0.0);
        for i in 0..N {
            om += qd_r[i];
            om_d += qdd_r[i];
            let beta: Vector2<f64> = (0..=i)
                .map(|k| perp(f.joint[i] - f.joint[k]) * qdd_r[k] + perp(pd[i] - pd[k]) * qd_r[k])
                .sum();
            let b = beta + g;
            let e = f.axis[i];
            let e_perp = perp(e);
            for k in 0..=i {
                let a = perp(f.joint[i] - f.joint[k]);
                // The torque at joint k per unit of a first moment along ρ' (world axes).
                let first = |rho: Vector2<f64>| {
                    a.dot(&(perp(rho) * om_d - rho * (om * w[i]))) + perp(rho).dot(&b)
                };
                cols[i][0][k] = a.dot(&b);
                cols[i][1][k] = first(e);
                cols[i][2][k] = first(e_perp);
                cols[i][3][k] = om_d;
            }
        }
        Regressor { cols }
    }

    /// C(q, q̇) = Σ_i m_i J_ciᵀ J̇_ci, in kg·m²/s: C q̇ + g(q) = h(q, q̇) of eq. (2), and Ḋ − 2C is
    /// skew-symmetric.
    pub fn coriolis_matrix(&self, q: &VecN<N>, qd: &VecN<N>) -> MatN<N> {
        let f = self.frames(q);
        let w = Self::link_rates(qd);
        // Velocities of the joints and of the centres of mass.
        let mut pd = [Vector2::zeros(); N];
        let mut cd = [Vector2::zeros(); N];
        let mut v = Vector2::zeros();
        for i in 0..N {
            pd[i] = v;
            cd[i] = v + perp(f.com_rel[i]) * w[i];
            v += perp(f.axis[i]) * (self.links[i].length_m * w[i]);
        }
        let mut c = MatN::zeros();
        for i in 0..N {
            let m = self.links[i].mass_kg;
            for k in 0..=i {
                let jk = Self::com_jacobian_col(&f, i, k);
                for j in 0..=i {
                    // d/dt of J_ci's column j, z × (c_i − p_j).
                    c[(k, j)] += m * jk.dot(&perp(cd[i] - pd[j]));
                }
            }
        }
        c
    }
}
