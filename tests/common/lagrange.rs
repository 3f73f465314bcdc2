//! An independent model of planar multibody systems, for the agreement tests of the structural
//! effects: the Euler–Lagrange equations of a system of rigid bodies whose angles are linear in
//! the generalized coordinates (true of every planar chain of revolute joints, gears included).
//!
//! A body's angle is α_b = c_b · q + φ_b and its centre of mass p_b = Σ_j ℓ_j (cos α_j, sin α_j)
//! with α_j = c_j · q + φ_j. Then T = ½ q̇ᵀ M(q) q̇ with M = Σ_b m_b J_bᵀ J_b + I_b c_b c_bᵀ, and
//! M q̈ + Σ_l (∂M/∂q_l q̇_l) q̇ − ½ [q̇ᵀ (∂M/∂q_k) q̇]_k + ∂V/∂q = Q, with every derivative
//! analytic. Written from the physics, not from armlab's code: the arm model, the plant and
//! this share nothing.

use nalgebra::{DMatrix, DVector};

/// Generalized forces Q(t, q, q̇) as a boxed closure.
pub type Forces<'a> = Box<dyn Fn(f64, &DVector<f64>, &DVector<f64>) -> DVector<f64> + 'a>;

/// One term ℓ (cos α, sin α) of a position, α = c · q + φ.
#[derive(Clone, Debug)]
pub struct Arm {
    /// Length, in m.
    pub len: f64,
    /// Coefficients of α on the coordinates.
    pub c: Vec<f64>,
    /// Constant phase, in rad.
    pub phase: f64,
}

/// One rigid body.
#[derive(Clone, Debug)]
pub struct Body {
    /// Mass, in kg.
    pub mass: f64,
    /// Inertia about the centre of mass, in kg·m².
    pub inertia: f64,
    /// Coefficients of the body's angle on the coordinates.
    pub angle: Vec<f64>,
    /// The centre of mass as a sum of arms.
    pub com: Vec<Arm>,
}

/// A system: bodies, gravity along −y, and generalized forces (springs, damping, inputs) as a
/// function of time, coordinates and rates.
pub struct System<F: Fn(f64, &DVector<f64>, &DVector<f64>) -> DVector<f64>> {
    /// Number of coordinates.
    pub n: usize,
    /// The bodies.
    pub bodies: Vec<Body>,
    /// Gravity, in m/s².
    pub gravity: f64,
    /// Q(t, q, q̇), everything but gravity and inertia.
    pub forces: F,
}

fn dot(c: &[f64], q: &DVector<f64>) -> f64 {
    c.iter().zip(q.iter()).map(|(a, b)| a * b).sum()
}

impl<F: Fn(f64, &DVector<f64>, &DVector<f64>) -> DVector<f64>> System<F> {
    /// The position Jacobian of a body's centre of mass (2 × n) and its derivatives ∂J/∂q_l.
    fn jacobian(&self, b: &Body, q: &DVector<f64>) -> (DMatrix<f64>, Vec<DMatrix<f64>>) {
        let n = self.n;
        let mut j = DMatrix::zeros(2, n);
        let mut dj = vec![DMatrix::zeros(2, n); n];
        for a in &b.com {
            let al = dot(&a.c, q) + a.phase;
            let (s, co) = al.sin_cos();
            for k in 0..n {
                j[(0, k)] += -a.len * a.c[k] * s;
                j[(1, k)] += a.len * a.c[k] * co;
                for (l, d) in dj.iter_mut().enumerate() {
                    d[(0, k)] += -a.len * a.c[k] * a.c[l] * co;
                    d[(1, k)] += -a.len * a.c[k] * a.c[l] * s;
                }
            }
        }
        (j, dj)
    }

    /// M(q) and ∂M/∂q_l.
    pub fn mass_matrix(&self, q: &DVector<f64>) -> (DMatrix<f64>, Vec<DMatrix<f64>>) {
        let n = self.n;
        let mut m = DMatrix::zeros(n, n);
        let mut dm = vec![DMatrix::zeros(n, n); n];
        for b in &self.bodies {
            let (j, dj) = self.jacobian(b, q);
            m += j.transpose() * &j * b.mass;
            let c = DVector::from_column_slice(&b.angle);
            m += &c * c.transpose() * b.inertia;
            for l in 0..n {
                dm[l] += (dj[l].transpose() * &j + j.transpose() * &dj[l]) * b.mass;
            }
        }
        (m, dm)
    }

    /// The centre of mass of a body.
    pub fn com(&self, b: &Body, q: &DVector<f64>) -> [f64; 2] {
        b.com.iter().fold([0.0, 0.0], |p, a| {
            let al = dot(&a.c, q) + a.phase;
            [p[0] + a.len * al.cos(), p[1] + a.len * al.sin()]
        })
    }

    /// ∂V/∂q of gravity.
    fn gravity_force(&self, q: &DVector<f64>) -> DVector<f64> {
        let mut g = DVector::zeros(self.n);
        for b in &self.bodies {
            let (j, _) = self.jacobian(b, q);
            for k in 0..self.n {
                g[k] += b.mass * self.gravity * j[(1, k)];
            }
        }
        g
    }

    /// q̈ from the Euler–Lagrange equations.
    pub fn accel(&self, t: f64, q: &DVector<f64>, qd: &DVector<f64>) -> DVector<f64> {
        let (m, dm) = self.mass_matrix(q);
        let mut rhs = (self.forces)(t, q, qd) - self.gravity_force(q);
        for l in 0..self.n {
            rhs -= &dm[l] * qd * qd[l];
            rhs[l] += 0.5 * qd.dot(&(&dm[l] * qd));
        }
        m.lu().solve(&rhs).expect("M is positive definite")
    }

    /// Kinetic plus gravitational potential energy, in J (springs are the caller's).
    pub fn energy(&self, q: &DVector<f64>, qd: &DVector<f64>) -> f64 {
        let (m, _) = self.mass_matrix(q);
        let v: f64 = self
            .bodies
            .iter()
            .map(|b| b.mass * self.gravity * self.com(b, q)[1])
            .sum();
        0.5 * qd.dot(&(m * qd)) + v
    }

    /// Classic RK4 from (q, q̇) at time t over `steps` steps of `dt`, the forces sampled at each
    /// stage (a caller that holds an input over a step makes `forces` read it at the step start).
    pub fn integrate(
        &self,
        t: f64,
        q: &mut DVector<f64>,
        qd: &mut DVector<f64>,
        dt: f64,
        steps: usize,
    ) {
        for s in 0..steps {
            let t0 = t + s as f64 * dt;
            let (q0, v0) = (q.clone(), qd.clone());
            let a1 = self.accel(t0, &q0, &v0);
            let (q2, v2) = (&q0 + &v0 * (0.5 * dt), &v0 + &a1 * (0.5 * dt));
            let a2 = self.accel(t0 + 0.5 * dt, &q2, &v2);
            let (q3, v3) = (&q0 + &v2 * (0.5 * dt), &v0 + &a2 * (0.5 * dt));
            let a3 = self.accel(t0 + 0.5 * dt, &q3, &v3);
            let (q4, v4) = (&q0 + &v3 * dt, &v0 + &a3 * dt);
            let a4 = self.accel(t0 + dt, &q4, &v4);
            *q = &q0 + (&v0 + &v2 * 2.0 + &v3 * 2.0 + &v4) * (dt / 6.0);
            *qd = &v0 + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (dt / 6.0);
        }
    }
}

/// The unit vector e_k of length n.
pub fn unit(n: usize, k: usize) -> Vec<f64> {
    let mut c = vec![0.0; n];
    c[k] = 1.0;
    c
}

/// The sum of unit vectors e_k for k in `ks`.
pub fn sum_of(n: usize, ks: &[usize]) -> Vec<f64> {
    let mut c = vec![0.0; n];
    for &k in ks {
        c[k] += 1.0;
    }
    c
}

/// The coefficients of link i's absolute angle, q_0 + … + q_i, among n coordinates whose first
/// are the joint angles.
pub fn absolute(n: usize, i: usize) -> Vec<f64> {
    sum_of(n, &(0..=i).collect::<Vec<_>>())
}

/// The position of joint i of a planar chain of links (its proximal end), as a sum of arms.
pub fn joint_at(links: &[armlab::arm::Link], n: usize, i: usize) -> Vec<Arm> {
    (0..i)
        .map(|j| Arm {
            len: links[j].length_m,
            c: absolute(n, j),
            phase: 0.0,
        })
        .collect()
}

/// The rigid links of a planar chain as bodies, among n coordinates whose first are the joint
/// angles (only the links' data is read: length, mass, centre of mass and inertia).
pub fn chain_links(links: &[armlab::arm::Link], n: usize) -> Vec<Body> {
    (0..links.len())
        .map(|i| {
            let l = &links[i];
            let mut com = joint_at(links, n, i);
            com.push(Arm {
                len: l.com_m[0].hypot(l.com_m[1]),
                c: absolute(n, i),
                phase: l.com_m[1].atan2(l.com_m[0]),
            });
            Body {
                mass: l.mass_kg,
                inertia: l.inertia_kgm2,
                angle: absolute(n, i),
                com,
            }
        })
        .collect()
}
