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
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Arm<const N: usize> {
    /// The links, from the base outwards.
    pub links: [Link; N],
    /// Magnitude of gravity along −y, in m/s² (0 for a horizontal arm).
    pub gravity_mps2: f64,
}

/// Per-configuration kinematic quantities shared by the model's functions.
#[derive(Clone, Copy, Debug)]
struct Frames<const N: usize> {
    /// Unit vector along link i, (cos θ_i, sin θ_i).
    axis: [Vector2<f64>; N],
    /// World position of joint i (joint 0 is at the origin); `joint[N]` is the end effector.
    joint: [Vector2<f64>; N],
    /// World position of the end effector.
    ee: Vector2<f64>,
    /// World position of the centre of mass of link i.
    com: [Vector2<f64>; N],
    /// Centre of mass of link i relative to joint i, in world axes.
    com_rel: [Vector2<f64>; N],
}

/// z × v for a planar vector v: the velocity of a point at v from a unit rotation rate.
#[inline]
fn perp(v: Vector2<f64>) -> Vector2<f64> {
    Vector2::new(-v.y, v.x)
}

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

    fn frames(&self, q: &VecN<N>) -> Frames<N> {
        let mut axis = [Vector2::zeros(); N];
        let mut joint = [Vector2::zeros(); N];
        let mut com = [Vector2::zeros(); N];
        let mut com_rel = [Vector2::zeros(); N];
        let mut theta = 0.0;
        let mut p = Vector2::zeros();
        for i in 0..N {
            theta += q[i];
            let (s, c) = theta.sin_cos();
            let e = Vector2::new(c, s);
            let [cx, cy] = self.links[i].com_m;
            axis[i] = e;
            joint[i] = p;
            com_rel[i] = e * cx + perp(e) * cy;
            com[i] = p + com_rel[i];
            p += e * self.links[i].length_m;
        }
        Frames {
            axis,
            joint,
            ee: p,
            com,
            com_rel,
        }
    }

    /// Absolute link angular rates θ̇_i = q̇_0 + … + q̇_i.
    fn link_rates(qd: &VecN<N>) -> [f64; N] {
        let mut w = [0.0; N];
        let mut acc = 0.0;
        for i in 0..N {
            acc += qd[i];
            w[i] = acc;
        }
        w
    }

    /// End-effector position in the plane, in m.
    pub fn ee_position(&self, q: &VecN<N>) -> Vector2<f64> {
        self.frames(q).ee
    }

    /// Position of every joint and of the end effector (N+1 points), for drawing, in m.
    pub fn joint_positions(&self, q: &VecN<N>) -> Vec<Vector2<f64>> {
        let f = self.frames(q);
        let mut out: Vec<_> = f.joint.to_vec();
        out.push(f.ee);
        out
    }

    /// Forward kinematics in task space: X(q), the first N components of (x, y, φ).
    pub fn task_position(&self, q: &VecN<N>) -> VecN<N> {
        Self::task_from(&self.frames(q), q.sum())
    }

    fn task_from(f: &Frames<N>, phi: f64) -> VecN<N> {
        const {
            assert!(
                N >= 1 && N <= 3,
                "the task space is (x, y, φ) truncated to N ≤ 3"
            )
        };
        let full = [f.ee.x, f.ee.y, phi];
        VecN::from_fn(|r, _| full[r])
    }

    fn jacobian_from(f: &Frames<N>) -> MatN<N> {
        MatN::from_fn(|r, k| {
            let col = perp(f.ee - f.joint[k]);
            match r {
                0 => col.x,
                1 => col.y,
                _ => 1.0,
            }
        })
    }

    fn jdot_qdot_from(&self, f: &Frames<N>, w: &[f64; N]) -> VecN<N> {
        // d²/dt² of Σ l_k e(θ_k) with θ̈ = 0 is −Σ l_k θ̇_k² e(θ_k); φ̈ has no velocity term.
        let mut a = Vector2::zeros();
        for k in 0..N {
            a -= f.axis[k] * (self.links[k].length_m * w[k] * w[k]);
        }
        VecN::from_fn(|r, _| match r {
            0 => a.x,
            1 => a.y,
            _ => 0.0,
        })
    }

    /// X, Ẋ and Ẍ = J q̈ + J̇ q̇ (eq. 1) for a joint motion, from one kinematics pass.
    pub fn task_motion(
        &self,
        q: &VecN<N>,
        qd: &VecN<N>,
        qdd: &VecN<N>,
    ) -> (VecN<N>, VecN<N>, VecN<N>) {
        let f = self.frames(q);
        let j = Self::jacobian_from(&f);
        let xdd = j * qdd + self.jdot_qdot_from(&f, &Self::link_rates(qd));
        (Self::task_from(&f, q.sum()), j * qd, xdd)
    }

    /// The task Jacobian J(q) with Ẋ = J q̇ (eq. 1).
    pub fn jacobian(&self, q: &VecN<N>) -> MatN<N> {
        Self::jacobian_from(&self.frames(q))
    }

    /// The 2×N Jacobian of the end-effector position (x, y), whatever the task dimension.
    pub fn ee_jacobian(&self, q: &VecN<N>) -> SMatrix<f64, 2, N> {
        let f = self.frames(q);
        SMatrix::<f64, 2, N>::from_fn(|r, k| {
            let col = perp(f.ee - f.joint[k]);
            if r == 0 { col.x } else { col.y }
        })
    }

    /// J̇ q̇, so that Ẍ = J q̈ + J̇ q̇ (eq. 1).
    pub fn jdot_qdot(&self, q: &VecN<N>, qd: &VecN<N>) -> VecN<N> {
        self.jdot_qdot_from(&self.frames(q), &Self::link_rates(qd))
    }

    /// Column k of the Jacobian of link i's centre of mass: z × (c_i − p_k) for k ≤ i, else 0.
    #[inline]
    fn com_jacobian_col(f: &Frames<N>, i: usize, k: usize) -> Vector2<f64> {
        if k <= i {
            perp(f.com[i] - f.joint[k])
        } else {
            Vector2::zeros()
        }
    }

    fn mass_matrix_from(&self, f: &Frames<N>) -> MatN<N> {
        // D = Σ_i m_i J_ciᵀ J_ci + I_i ω_iᵀ ω_i, with ω_i = [1 … 1 0 … 0] (k ≤ i).
        let mut d = MatN::zeros();
        for i in 0..N {
            let link = &self.links[i];
            for a in 0..=i {
                let ja = Self::com_jacobian_col(f, i, a);
                for b in 0..=a {
                    let jb = Self::com_jacobian_col(f, i, b);
                    let v = link.mass_kg * ja.dot(&jb) + link.inertia_kgm2;
                    d[(a, b)] += v;
                    if a != b {
                        d[(b, a)] += v;
                    }
                }
            }
        }
        d
    }

    fn bias_from(&self, f: &Frames<N>, w: &[f64; N]) -> VecN<N> {
        // h = Σ_i J_ciᵀ m_i (J̇_ci q̇ + g ŷ): the velocity-product acceleration of each centre of
        // mass plus gravity, projected onto the joints (Kane's equations; planar links have no
        // gyroscopic term).
        let mut h = VecN::zeros();
        let mut a_joint = Vector2::zeros(); // velocity-product acceleration of joint i
        for i in 0..N {
            let link = &self.links[i];
            let a_com = a_joint - f.com_rel[i] * (w[i] * w[i]);
            let force = (a_com + Vector2::new(0.0, self.gravity_mps2)) * link.mass_kg;
            for k in 0..=i {
                h[k] += Self::com_jacobian_col(f, i, k).dot(&force);
            }
            a_joint -= f.axis[i] * (link.length_m * w[i] * w[i]);
        }
        h
    }

    /// The joint-space inertia matrix D(q) of eq. (2), in kg·m².
    pub fn mass_matrix(&self, q: &VecN<N>) -> MatN<N> {
        self.mass_matrix_from(&self.frames(q))
    }

    /// h(q, q̇) of eq. (2): Coriolis, centrifugal and gravity torques, in N·m.
    pub fn bias(&self, q: &VecN<N>, qd: &VecN<N>) -> VecN<N> {
        self.bias_from(&self.frames(q), &Self::link_rates(qd))
    }

    /// Joint accelerations q̈ = D⁻¹(τ − h) for the applied joint torques τ, in rad/s².
    pub fn forward_dynamics(&self, q: &VecN<N>, qd: &VecN<N>, tau: &VecN<N>) -> VecN<N> {
        let f = self.frames(q);
        let d = self.mass_matrix_from(&f);
        let rhs = tau - self.bias_from(&f, &Self::link_rates(qd));
        // D is symmetric positive definite for any physical arm; fall back to LU if roundoff
        // makes Cholesky fail (a massless chain).
        match d.cholesky() {
            Some(ch) => ch.solve(&rhs),
            None => inverse(&d).map(|inv| inv * rhs).unwrap_or_else(VecN::zeros),
        }
    }

    /// Kinetic energy ½ q̇ᵀ D q̇, in J.
    pub fn kinetic_energy(&self, q: &VecN<N>, qd: &VecN<N>) -> f64 {
        0.5 * qd.dot(&(self.mass_matrix(q) * qd))
    }

    /// Potential energy Σ m_i g y_ci, zero at y = 0, in J.
    pub fn potential_energy(&self, q: &VecN<N>) -> f64 {
        let f = self.frames(q);
        (0..N)
            .map(|i| self.links[i].mass_kg * self.gravity_mps2 * f.com[i].y)
            .sum()
    }

    /// Total mechanical energy, in J.
    pub fn energy(&self, q: &VecN<N>, qd: &VecN<N>) -> f64 {
        self.kinetic_energy(q, qd) + self.potential_energy(q)
    }

    /// The scale that normalises det J: l1 l2 (l1 alone for one link).
    fn det_scale(&self) -> f64 {
        self.links
            .iter()
            .take(N.min(2))
            .map(|l| l.length_m)
            .product()
    }

    /// |det J| normalised by the product of the link lengths (|sin q2| for two links).
    pub fn manipulability(&self, q: &VecN<N>) -> f64 {
        determinant(&self.jacobian(q)).abs() / self.det_scale()
    }

    /// The Cartesian dynamics of eq. (4) at (q, q̇).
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
        let m = det_j.abs() / self.det_scale();
        let (j_inv, singular) = match (m >= sing.det_threshold).then(|| inverse(&j)).flatten() {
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
        };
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

/// Gauss–Jordan elimination with partial pivoting: the inverse of a small square matrix, or `None`
/// if a pivot vanishes. (nalgebra's own inverse needs type-level bounds on `N` that would spread
/// through every generic signature.)
pub fn inverse<const N: usize>(m: &MatN<N>) -> Option<MatN<N>> {
    let mut a = *m;
    let mut inv = MatN::<N>::identity();
    for col in 0..N {
        let pivot =
            (col..N).max_by(|&r1, &r2| a[(r1, col)].abs().total_cmp(&a[(r2, col)].abs()))?;
        let p = a[(pivot, col)];
        if p.abs() < f64::MIN_POSITIVE * 1e10 || !p.is_finite() {
            return None;
        }
        a.swap_rows(col, pivot);
        inv.swap_rows(col, pivot);
        let scale = 1.0 / p;
        for c in 0..N {
            a[(col, c)] *= scale;
            inv[(col, c)] *= scale;
        }
        for r in 0..N {
            if r != col {
                let f = a[(r, col)];
                if f != 0.0 {
                    for c in 0..N {
                        a[(r, c)] -= f * a[(col, c)];
                        inv[(r, c)] -= f * inv[(col, c)];
                    }
                }
            }
        }
    }
    Some(inv)
}

/// The determinant of a small square matrix, by elimination with partial pivoting.
pub fn determinant<const N: usize>(m: &MatN<N>) -> f64 {
    let mut a = *m;
    let mut det = 1.0;
    for col in 0..N {
        let Some(pivot) =
            (col..N).max_by(|&r1, &r2| a[(r1, col)].abs().total_cmp(&a[(r2, col)].abs()))
        else {
            return 0.0;
        };
        let p = a[(pivot, col)];
        if p == 0.0 {
            return 0.0;
        }
        if pivot != col {
            a.swap_rows(col, pivot);
            det = -det;
        }
        det *= p;
        for r in col + 1..N {
            let f = a[(r, col)] / p;
            for c in col..N {
                a[(r, c)] -= f * a[(col, c)];
            }
        }
    }
    det
}

/// The paper's arm (Boutalis et al., §6): l1 = l2 = 1 m, m1 = 0.8 kg, m2 = 2.4 kg, point masses at
/// the distal ends, gravity in the plane of motion.
pub fn paper_arm() -> Arm<2> {
    Arm::point_masses([1.0, 1.0], [0.8, 2.4], STANDARD_GRAVITY_MPS2)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The closed-form two-link point-mass model (Lewis, Dawson & Abdallah, Example 2.2.1).
    fn lewis(
        q: &VecN<2>,
        qd: &VecN<2>,
        m1: f64,
        m2: f64,
        a1: f64,
        a2: f64,
        g: f64,
    ) -> (MatN<2>, VecN<2>) {
        let (c2, s2) = (q[1].cos(), q[1].sin());
        let d11 = (m1 + m2) * a1 * a1 + m2 * a2 * a2 + 2.0 * m2 * a1 * a2 * c2;
        let d12 = m2 * a2 * a2 + m2 * a1 * a2 * c2;
        let d22 = m2 * a2 * a2;
        let d = MatN::<2>::new(d11, d12, d12, d22);
        let v1 = -m2 * a1 * a2 * (2.0 * qd[0] * qd[1] + qd[1] * qd[1]) * s2;
        let v2 = m2 * a1 * a2 * qd[0] * qd[0] * s2;
        let g1 = (m1 + m2) * g * a1 * q[0].cos() + m2 * g * a2 * (q[0] + q[1]).cos();
        let g2 = m2 * g * a2 * (q[0] + q[1]).cos();
        (d, VecN::<2>::new(v1 + g1, v2 + g2))
    }

    #[test]
    fn two_link_point_mass_model_matches_lewis_closed_form() {
        let arm = Arm::point_masses([1.0, 0.7], [0.8, 2.4], 9.81);
        for (q1, q2, w1, w2) in [
            (0.3, 0.9, 1.0, -2.0),
            (-1.2, 2.5, 0.4, 3.0),
            (2.0, -0.4, -1.5, 0.2),
        ] {
            let q = VecN::<2>::new(q1, q2);
            let qd = VecN::<2>::new(w1, w2);
            let (d, h) = lewis(&q, &qd, 0.8, 2.4, 1.0, 0.7, 9.81);
            assert!((arm.mass_matrix(&q) - d).norm() < 1e-12);
            assert!((arm.bias(&q, &qd) - h).norm() < 1e-12);
        }
    }

    #[test]
    fn two_link_uniform_rod_model_matches_spong_closed_form() {
        // Spong, Hutchinson & Vidyasagar §7.3: links with COM at lc_i and inertia I_i about it.
        let (m1, m2, l1, l2, g) = (0.8, 2.4, 1.0, 0.7, 9.81);
        let arm = Arm::uniform_rods([l1, l2], [m1, m2], g);
        let (lc1, lc2) = (l1 / 2.0, l2 / 2.0);
        let (i1, i2) = (m1 * l1 * l1 / 12.0, m2 * l2 * l2 / 12.0);
        for (q1, q2, w1, w2) in [(0.3, 0.9, 1.0, -2.0), (-1.2, 2.5, 0.4, 3.0)] {
            let q = VecN::<2>::new(q1, q2);
            let qd = VecN::<2>::new(w1, w2);
            let c2 = q2.cos();
            let d11 = m1 * lc1 * lc1 + m2 * (l1 * l1 + lc2 * lc2 + 2.0 * l1 * lc2 * c2) + i1 + i2;
            let d12 = m2 * (lc2 * lc2 + l1 * lc2 * c2) + i2;
            let d22 = m2 * lc2 * lc2 + i2;
            let d = MatN::<2>::new(d11, d12, d12, d22);
            let hh = -m2 * l1 * lc2 * q2.sin();
            let g1 = (m1 * lc1 + m2 * l1) * g * q1.cos() + m2 * lc2 * g * (q1 + q2).cos();
            let g2 = m2 * lc2 * g * (q1 + q2).cos();
            let h = VecN::<2>::new(hh * w2 * w2 + 2.0 * hh * w1 * w2 + g1, -hh * w1 * w1 + g2);
            assert!((arm.mass_matrix(&q) - d).norm() < 1e-12);
            assert!((arm.bias(&q, &qd) - h).norm() < 1e-12);
        }
    }

    #[test]
    fn small_matrix_inverse_and_determinant_match_closed_form() {
        let m = MatN::<3>::new(2.0, 1.0, 0.5, -1.0, 3.0, 0.2, 0.4, 0.1, 1.5);
        let inv = inverse(&m).unwrap();
        assert!((inv * m - MatN::<3>::identity()).norm() < 1e-14);
        let m2 = MatN::<2>::new(1.0, 2.0, 3.0, 4.0);
        assert!((determinant(&m2) + 2.0).abs() < 1e-14);
        assert!(inverse(&MatN::<2>::new(1.0, 2.0, 2.0, 4.0)).is_none());
    }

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
