//! Concurrent learning on the output layer of a network (G. Chowdhary and E. Johnson,
//! "Concurrent learning for convergence in adaptive control without persistency of excitation",
//! 49th IEEE Conference on Decision and Control, 3674–3679, 2010; the stack's update rule from
//! G. Chowdhary and E. Johnson, "A singular value maximizing data recording algorithm for
//! concurrent learning", American Control Conference, 3547–3552, 2011): the baseline
//! `concurrent`, in joint space.
//!
//! The uncertainty, the torque the model misses, Δ(x) = W*ᵀσ(x) + ε(x), is linear in the output
//! weights W of a radial-basis network whose hidden layer is fixed (the network of the 2010
//! paper's example): σ_i(x) = exp(−‖x̃ − c_i‖²/(2w²)) with x̃ the mapped input, and a constant 1
//! last. With s, q̇_r, q̈_r of [`super::joint::Sliding`]:
//!
//! - (L1) τ = Y(q, q̇, q̇_r, q̈_r) â₀ − K_D s + Ŵᵀσ(x), x = [q, q̇, q̈_r];
//! - (L2) the recorded stack: points x_j = [q̄, q̇̄, q̈̄] of a control period with the residual
//!   Δ_j = τ − Y(q̄, q̇̄, q̇̄, q̈̄) â₀ measured over it ([`super::joint::PeriodSample`]), and the
//!   model error of each, ε_j = Ŵᵀσ(x_j) − Δ_j;
//! - (L3) Ŵ' = −Γ (σ(x) sᵀ + k_c Σ_j σ(x_j) ε_jᵀ), Γ = γ I: the tracking term of the usual law
//!   and the concurrent term, gradient descent on the stack's squared model error;
//! - (L4) the rank condition: the stack Z = [σ(x_1), …, σ(x_p)] has rank m, the number of basis
//!   functions. Then, with Δ in the span, V = ½ sᵀ D s + ½ tr(W̃ᵀ Γ⁻¹ W̃) has
//!   V̇ = −sᵀ K_D s − k_c tr(W̃ᵀ Z Zᵀ W̃) ≤ −sᵀ K_D s − k_c λ_min(Z Zᵀ) ‖W̃‖²_F: W̃ → 0
//!   exponentially, with no persistent excitation (the recorded data excite instead);
//! - (L5) the stack's update rule: a new point is a candidate when ‖x − x_last‖²/‖x‖ ≥ ε̄ (x_last
//!   the last point recorded); while the stack has room it is added; once full, it replaces the
//!   point whose replacement maximises σ_min(Z), if that raises σ_min, and is dropped otherwise.
//!
//! Choices the papers leave open, and armlab's: Chowdhary & Johnson estimate ẋ_j for Δ_j with a
//! fixed-point smoother; here the acceleration is the period's mean, paired with the period's
//! midpoint and the torque held over it, which is exact to second order in T with no lag. The
//! network input at control time is the reference acceleration q̈_r where the recorded points have
//! the measured one (the computed-torque reading of Δ). Each input is mapped to [−1, 1] over the
//! range the desired joint motion spans (`input_offset`, `input_gain`), and the centres c_i are
//! the mapped desired joint motion at evenly spaced instants of the run: the basis then covers
//! the path, where the controller works. Random sigmoid features (tried first) were nearly
//! collinear on a path (σ_min ≈ 1e-2), and the stack's least squares asked for output weights
//! 100× those the tracking law needs, so that the concurrent term made tracking worse at every
//! k_c; radial features are local, so the points recorded in the start transient, far from the
//! path, do not pull the fit on it.

use super::dense::{cholesky_solve, sym_eigenvalues};
use super::joint::{PeriodMeter, PeriodSample, Sliding};
use super::reference::JointReference;
use super::{Command, Controller, Learning, Sensed};
use crate::arm::{Arm, Params, Singularity, VecN};
use crate::trajectory::Desired;
use nalgebra::{DMatrix, DVector};

/// The settings of the concurrent-learning controller.
#[derive(Clone, Debug, PartialEq)]
pub struct ConcurrentConfig<const N: usize> {
    /// The centres c_i of the radial units, one row each, in mapped inputs (3N columns); the
    /// basis has one more function, the constant.
    pub centres: DMatrix<f64>,
    /// w, the units' width, in mapped inputs.
    pub width: f64,
    /// Γ = γ I, the adaptation gain.
    pub gamma: f64,
    /// k_c, the weight of the concurrent term (L3), in (rad/s) per N·m of model error.
    pub kc: f64,
    /// p̄, the most points the stack holds.
    pub stack_size: usize,
    /// ε̄ of (L5): how new a point must be to be a candidate.
    pub novelty: f64,
    /// Λ (diagonal), in 1/s.
    pub lambda: VecN<N>,
    /// K_D (diagonal), in N·m·s/rad.
    pub kd: VecN<N>,
    /// Skip adaptation and recording on periods when the actuators clipped (anti-windup).
    pub pause_when_saturated: bool,
    /// Subtracted from each input [q, q̇, q̈] before the hidden layer.
    pub input_offset: [[f64; N]; 3],
    /// Multiplying each input after the offset.
    pub input_gain: [[f64; N]; 3],
}

/// Scratch space, sized at construction, so that the loop allocates nothing.
#[derive(Clone, Debug, Default)]
struct Scratch {
    /// A mapped input, 3N.
    x: Vec<f64>,
    /// The basis at the control instant, m.
    sigma: Vec<f64>,
    /// A candidate point's basis, m.
    cand: Vec<f64>,
    /// An m × m matrix to factor or diagonalise.
    work: Vec<f64>,
    /// Singular values: of a trial stack, the best trial, the stack now; m each.
    trial: Vec<f64>,
    best: Vec<f64>,
    now: Vec<f64>,
    /// The right-hand side of the implicit step, m × N.
    rhs: Vec<f64>,
}

/// The concurrent-learning controller on the joint-space reference of the path.
#[derive(Clone, Debug)]
pub struct Concurrent<const N: usize> {
    cfg: ConcurrentConfig<N>,
    model: Arm<N>,
    a0: Params<N>,
    reference: JointReference<N>,
    period_s: f64,
    learning: bool,
    /// m, the number of basis functions.
    m: usize,
    /// Ŵ, m × N row-major.
    w: Vec<f64>,
    /// The stack's bases σ_j, one row of m each, `count` of `stack_size` rows in use.
    z: Vec<f64>,
    /// The stack's residuals Δ_j, one row of N each.
    delta: Vec<f64>,
    count: usize,
    /// Z Zᵀ of the stack, m × m.
    gram: Vec<f64>,
    /// The last point recorded (mapped), for the novelty gate; empty before the first.
    last_x: Vec<f64>,
    scratch: Scratch,
    meter: PeriodMeter<N>,
}

impl<const N: usize> Concurrent<N> {
    /// A fresh controller: Ŵ = 0, an empty stack.
    pub fn new(
        cfg: ConcurrentConfig<N>,
        model: Arm<N>,
        q0: &VecN<N>,
        sing: Singularity,
        period_s: f64,
    ) -> Self {
        let m = cfg.centres.nrows() + 1;
        let p = cfg.stack_size;
        Self {
            a0: model.params(),
            model,
            reference: JointReference::new(q0, sing),
            period_s,
            learning: true,
            m,
            w: vec![0.0; m * N],
            z: vec![0.0; p * m],
            delta: vec![0.0; p * N],
            count: 0,
            gram: vec![0.0; m * m],
            last_x: Vec::with_capacity(3 * N),
            scratch: Scratch {
                x: vec![0.0; 3 * N],
                sigma: vec![0.0; m],
                cand: vec![0.0; m],
                work: vec![0.0; m * m],
                trial: vec![0.0; m],
                best: vec![0.0; m],
                now: vec![0.0; m],
                rhs: vec![0.0; m * N],
            },
            meter: PeriodMeter::new(period_s),
            cfg,
        }
    }

    /// The mapped input x̃ of [q, q̇, q̈], into `x`.
    fn map_input(&self, q: &VecN<N>, qd: &VecN<N>, qdd: &VecN<N>, x: &mut [f64]) {
        for (k, v) in [q, qd, qdd].iter().enumerate() {
            for i in 0..N {
                x[k * N + i] = (v[i] - self.cfg.input_offset[k][i]) * self.cfg.input_gain[k][i];
            }
        }
    }

    /// σ of the mapped input `x`, into `out`: the radial units, then the constant 1.
    fn basis_of(&self, x: &[f64], out: &mut [f64]) {
        let c = &self.cfg.centres;
        let k = -0.5 / (self.cfg.width * self.cfg.width);
        for i in 0..c.nrows() {
            let d2: f64 = x
                .iter()
                .enumerate()
                .map(|(j, x)| (x - c[(i, j)]).powi(2))
                .sum();
            out[i] = (k * d2).exp();
        }
        out[c.nrows()] = 1.0;
    }

    /// The basis σ(x) at [q, q̇, q̈] (allocates; for tests and figures).
    pub fn basis(&self, q: &VecN<N>, qd: &VecN<N>, qdd: &VecN<N>) -> DVector<f64> {
        let mut x = vec![0.0; 3 * N];
        self.map_input(q, qd, qdd, &mut x);
        let mut out = DVector::zeros(self.m);
        self.basis_of(&x, out.as_mut_slice());
        out
    }

    /// The output weights Ŵ (m × N).
    pub fn weights(&self) -> DMatrix<f64> {
        DMatrix::from_row_slice(self.m, N, &self.w)
    }

    /// Set the output weights (tests).
    pub fn set_weights(&mut self, w: &DMatrix<f64>) {
        for i in 0..self.m {
            for n in 0..N {
                self.w[i * N + n] = w[(i, n)];
            }
        }
    }

    /// The recorded stack as Z (m × p) and Δ (p × N).
    pub fn stack(&self) -> (DMatrix<f64>, DMatrix<f64>) {
        let (m, p) = (self.m, self.count);
        let z = DMatrix::from_fn(m, p, |i, j| self.z[j * m + i]);
        let d = DMatrix::from_fn(p, N, |j, n| self.delta[j * N + n]);
        (z, d)
    }

    /// Put a point on the stack directly (tests), by the rule of (L5) without its novelty gate.
    pub fn record(&mut self, sigma: &DVector<f64>, delta: &VecN<N>) {
        let mut cand = std::mem::take(&mut self.scratch.cand);
        cand.copy_from_slice(sigma.as_slice());
        self.offer(&cand, delta);
        self.scratch.cand = cand;
    }

    /// σ_min(Z) of the stack, 0 while it holds fewer points than basis functions (eq. L4).
    pub fn min_singular_value(&self) -> f64 {
        let mut work = self.gram.clone();
        let mut out = vec![0.0; self.m];
        singular_values(&mut work, self.m, &mut out);
        out[0]
    }

    /// Z Zᵀ of the stack, recomputed from the rows in use.
    fn refresh_gram(&mut self) {
        let m = self.m;
        self.gram.iter_mut().for_each(|g| *g = 0.0);
        for row in self.z[..self.count * m].chunks_exact(m) {
            for i in 0..m {
                for j in 0..m {
                    self.gram[i * m + j] += row[i] * row[j];
                }
            }
        }
    }

    /// Store a point in row `j` of the stack.
    fn put(&mut self, j: usize, sigma: &[f64], delta: &VecN<N>) {
        let m = self.m;
        self.z[j * m..(j + 1) * m].copy_from_slice(sigma);
        self.delta[j * N..(j + 1) * N].copy_from_slice(delta.as_slice());
    }

    /// Eq. (L5): add the point while there is room; once full, replace the point whose
    /// replacement maximises σ_min(Z), if that raises it. While the stack is rank-deficient
    /// (σ_min = 0, as it is when the first points recorded all lie in the start transient, where
    /// every radial unit but the constant is near zero) no replacement can raise σ_min alone, so
    /// ties are broken by the next-smallest singular value, and so on up (armlab's extension of
    /// the rule; with a full-rank stack it is the rule as published).
    fn offer(&mut self, sigma: &[f64], delta: &VecN<N>) {
        let m = self.m;
        if self.count < self.cfg.stack_size {
            self.put(self.count, sigma, delta);
            self.count += 1;
            self.refresh_gram();
            return;
        }
        let mut sc = std::mem::take(&mut self.scratch);
        sc.work.copy_from_slice(&self.gram);
        singular_values(&mut sc.work, m, &mut sc.now);
        let mut best: Option<usize> = None;
        for j in 0..self.count {
            let old = &self.z[j * m..(j + 1) * m];
            for a in 0..m {
                for b in 0..m {
                    sc.work[a * m + b] =
                        self.gram[a * m + b] - old[a] * old[b] + sigma[a] * sigma[b];
                }
            }
            singular_values(&mut sc.work, m, &mut sc.trial);
            if best.is_none() || raises(&sc.trial, &sc.best) {
                best = Some(j);
                sc.best.copy_from_slice(&sc.trial);
            }
        }
        if let Some(j) = best
            && raises(&sc.best, &sc.now)
        {
            self.put(j, sigma, delta);
            self.refresh_gram();
        }
        self.scratch = sc;
    }

    /// The recording gate of (L5) for a measured period.
    fn consider(&mut self, p: &PeriodSample<N>) {
        let mut sc = std::mem::take(&mut self.scratch);
        self.map_input(&p.q, &p.qd, &p.qdd, &mut sc.x);
        let novel = self.last_x.is_empty() || {
            let d2: f64 =
                sc.x.iter()
                    .zip(&self.last_x)
                    .map(|(a, b)| (a - b).powi(2))
                    .sum();
            let norm = sc.x.iter().map(|a| a * a).sum::<f64>().sqrt().max(1e-12);
            d2 / norm >= self.cfg.novelty
        };
        if novel {
            self.last_x.clear();
            self.last_x.extend_from_slice(&sc.x);
            self.basis_of(&sc.x, &mut sc.cand);
            let delta = p.residual(&self.model, &self.a0);
            let cand = std::mem::take(&mut sc.cand);
            self.scratch = sc;
            self.offer(&cand, &delta);
            self.scratch.cand = cand;
        } else {
            self.scratch = sc;
        }
    }

    /// One step of (L3) for the tracking signal `s` at the basis `sigma`: the tracking term by
    /// Euler, the concurrent term by backward Euler, (I + γ T k_c Z Zᵀ) Ŵ⁺ = Ŵ − γ T σ sᵀ +
    /// γ T k_c Z Δ. The explicit step of the concurrent term is unstable once
    /// γ T k_c λ_max(Z Zᵀ) > 2 (measured: it diverged at γ = 100, k_c = 0.1 on the paper
    /// scenario); the implicit one decays every direction of W̃ by 1/(1 + γ T k_c λ) at any gain,
    /// the continuous law's e^{−γ k_c λ T} to first order.
    fn adapt(&mut self, sigma: &[f64], s: &VecN<N>) {
        let m = self.m;
        let step = self.cfg.gamma * self.period_s;
        let mut sc = std::mem::take(&mut self.scratch);
        for i in 0..m {
            for n in 0..N {
                sc.rhs[i * N + n] = self.w[i * N + n] - step * sigma[i] * s[n];
            }
        }
        let h = step * self.cfg.kc;
        let mut solved = false;
        if h > 0.0 && self.count > 0 {
            for (j, row) in self.z[..self.count * m].chunks_exact(m).enumerate() {
                for i in 0..m {
                    for n in 0..N {
                        sc.rhs[i * N + n] += h * row[i] * self.delta[j * N + n];
                    }
                }
            }
            for a in 0..m {
                for b in 0..m {
                    sc.work[a * m + b] = h * self.gram[a * m + b] + f64::from(a == b);
                }
            }
            solved = cholesky_solve(&mut sc.work, m, &mut sc.rhs, N);
        }
        if solved || h <= 0.0 || self.count == 0 {
            self.w.copy_from_slice(&sc.rhs);
        }
        self.scratch = sc;
    }

    /// Eq. (L3) at s = 0 with the basis of the origin, `steps` times (tests: the concurrent
    /// term alone).
    pub fn adapt_without_tracking(&mut self, sigma: &DVector<f64>, steps: usize) {
        for _ in 0..steps {
            self.adapt(sigma.as_slice(), &VecN::zeros());
        }
    }
}

/// The singular values of Z from its Gram matrix Z Zᵀ (m × m, destroyed), smallest first, into
/// `out` (roundoff below 1e-9 of the largest read as 0).
fn singular_values(gram: &mut [f64], m: usize, out: &mut [f64]) {
    sym_eigenvalues(gram, m, out);
    let top = out[m - 1].max(0.0);
    for x in out.iter_mut() {
        *x = if *x > 1e-9 * top { x.sqrt() } else { 0.0 };
    }
}

/// True when the spectrum `a` beats `b`: a larger smallest singular value, or on a tie (to
/// 1e-12 relative) a larger next one, and so on.
fn raises(a: &[f64], b: &[f64]) -> bool {
    for (x, y) in a.iter().zip(b) {
        let tol = 1e-12 * x.abs().max(y.abs());
        if *x > y + tol {
            return true;
        }
        if *x < y - tol {
            return false;
        }
    }
    false
}

impl<const N: usize> Controller<N> for Concurrent<N> {
    fn control(&mut self, s: &Sensed<N>, des: &Desired<N>) -> Command<N> {
        let sl = Sliding::at(
            &mut self.reference,
            &self.model,
            des,
            &s.q,
            &s.qd,
            &self.cfg.lambda,
        );
        let active = self.learning && !(s.saturated && self.cfg.pause_when_saturated);
        if let (true, Some(p)) = (active, self.meter.close(&s.q, &s.qd)) {
            self.consider(&p);
        }
        let mut sigma = std::mem::take(&mut self.scratch.sigma);
        let mut x = std::mem::take(&mut self.scratch.x);
        self.map_input(&s.q, &s.qd, &sl.qdd_r, &mut x);
        self.basis_of(&x, &mut sigma);
        self.scratch.x = x;
        let phi = VecN::from_fn(|n, _| (0..self.m).map(|i| self.w[i * N + n] * sigma[i]).sum());
        let model = self
            .model
            .regressor(&s.q, &s.qd, &sl.qd_r, &sl.qdd_r)
            .apply(&self.a0);
        let tau = model - self.cfg.kd.component_mul(&sl.s) + phi; // eq. (L1)
        if active {
            self.adapt(&sigma, &sl.s);
        }
        self.scratch.sigma = sigma;
        self.meter.open(&s.q, &s.qd, &tau);
        let l1 = self.w.iter().map(|x| x.abs()).sum();
        Command::joint_space(tau, phi, sl.desired.singular, l1)
    }

    fn learning(&mut self) -> Option<&mut dyn Learning> {
        Some(self)
    }
}

impl<const N: usize> Learning for Concurrent<N> {
    fn set_learning(&mut self, on: bool) {
        self.learning = on;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::paper_arm;

    /// The joint state of test point `j`.
    fn point(j: usize) -> [VecN<2>; 3] {
        let t = j as f64;
        [
            VecN::<2>::new(0.5 + 0.4 * (0.7 * t).sin(), 0.8 + 0.5 * (1.3 * t).cos()),
            VecN::<2>::new((0.9 * t).cos(), (0.4 * t).sin()),
            VecN::<2>::new(5.0 * (1.7 * t).sin(), -4.0 * (0.6 * t).cos()),
        ]
    }

    fn controller(kc: f64) -> Concurrent<2> {
        // Centres on every other test point, mapped as the controller maps its inputs.
        let (off, gain) = (
            [[0.5, 0.8], [0.0; 2], [0.0; 2]],
            [[2.0; 2], [1.0; 2], [0.2; 2]],
        );
        let centres = DMatrix::from_fn(6, 6, |i, j| {
            let p = point(2 * i);
            (p[j / 2][j % 2] - off[j / 2][j % 2]) * gain[j / 2][j % 2]
        });
        let cfg = ConcurrentConfig {
            centres,
            width: 1.0,
            gamma: 2.0,
            kc,
            stack_size: 12,
            novelty: 0.0,
            lambda: VecN::from([10.0; 2]),
            kd: VecN::from([100.0, 25.0]),
            pause_when_saturated: true,
            input_offset: off,
            input_gain: gain,
        };
        Concurrent::new(
            cfg,
            paper_arm(),
            &VecN::from([0.5, 0.5]),
            Singularity::default(),
            0.01,
        )
    }

    /// Twelve points spread over the joint space: a stack that meets the rank condition.
    fn fill(c: &mut Concurrent<2>, w_true: &DMatrix<f64>) {
        for j in 0..12 {
            let [q, qd, qdd] = point(j);
            let sigma = c.basis(&q, &qd, &qdd);
            let delta = VecN::from_iterator((w_true.transpose() * &sigma).iter().copied());
            c.record(&sigma, &delta);
        }
    }

    #[test]
    fn with_the_rank_condition_the_weights_converge_at_the_predicted_rate_without_excitation() {
        // (L4): with s = 0 (no tracking signal at all, so no excitation from the path) and Δ in
        // the span, W̃ obeys W̃' = −Γ k_c Z Zᵀ W̃: every direction decays at least as fast as
        // exp(−γ k_c λ_min t); the backward-Euler step makes that (1 + γ T k_c λ)^−k exactly.
        let w_true = DMatrix::from_fn(7, 2, |i, n| ((i * 3 + n) as f64 * 0.7).sin() * 2.0);
        let mut c = controller(1.0);
        fill(&mut c, &w_true);
        let sv = c.min_singular_value();
        assert!(
            sv > 1e-3,
            "the stack does not meet the rank condition: σ_min = {sv}"
        );
        let (z, _) = c.stack();
        let gram = &z * z.transpose();
        let eig = gram.clone().symmetric_eigenvalues();
        let (lmin, lmax) = (eig.min(), eig.max());
        let sigma0 = c.basis(&VecN::zeros(), &VecN::zeros(), &VecN::zeros());
        let e0 = (c.weights() - &w_true).norm();
        let h = 2.0 * 0.01;
        assert!(lmax > lmin, "a degenerate stack");
        let slowest = 1.0 / (1.0 + h * lmin);
        // As many steps as the bound needs to promise a 100-fold fall (40 s here).
        let k = (100f64.ln() / (1.0 + h * lmin).ln()).ceil() as i32;
        c.adapt_without_tracking(&sigma0, k as usize);
        let e1 = (c.weights() - &w_true).norm();
        assert!(
            e1 <= e0 * slowest.powi(k) * (1.0 + 1e-9),
            "‖W̃‖ {e0:.3e} → {e1:.3e}, bound {:.3e}",
            e0 * slowest.powi(k)
        );
        assert!(e1 < 1e-2 * e0, "{e0} → {e1}");
        // Without the concurrent term nothing moves at s = 0: the usual law needs excitation.
        let mut plain = controller(0.0);
        fill(&mut plain, &w_true);
        plain.adapt_without_tracking(&sigma0, k as usize);
        assert_eq!(plain.weights().norm(), 0.0);
    }

    #[test]
    fn a_full_stack_takes_a_point_only_if_it_raises_the_smallest_singular_value() {
        let w_true = DMatrix::zeros(7, 2);
        let mut c = controller(1.0);
        fill(&mut c, &w_true);
        let start = c.min_singular_value();
        let (mut taken, mut refused) = (0, 0);
        for k in 0..300 {
            let t = k as f64 * 0.37;
            let q = VecN::<2>::new(0.5 + 0.6 * t.sin(), 0.8 + 0.6 * (1.9 * t).cos());
            let qd = VecN::<2>::new(1.5 * (0.3 * t).cos(), -1.5 * t.sin());
            let qdd = VecN::<2>::new(6.0 * (0.8 * t).sin(), 5.0 * (1.1 * t).cos());
            let before = (c.stack().0, c.min_singular_value());
            c.record(&c.basis(&q, &qd, &qdd), &VecN::zeros());
            let after = (c.stack().0, c.min_singular_value());
            assert_eq!(after.0.ncols(), 12, "the stack stays full");
            if after.0 == before.0 {
                refused += 1;
            } else {
                // Replaced: σ_min did not fall (it rose, or on a tie the next one rose).
                taken += 1;
                assert!(
                    after.1 >= before.1 * (1.0 - 1e-12),
                    "{} → {}",
                    before.1,
                    after.1
                );
            }
        }
        let end = c.min_singular_value();
        assert!(taken > 0 && refused > 0, "taken {taken}, refused {refused}");
        assert!(end > 2.0 * start, "σ_min {start} → {end}");
    }
}
