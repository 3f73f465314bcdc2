//! Composite adaptive control of Slotine & Li (J.-J. E. Slotine and W. Li, "Composite adaptive
//! control of robot manipulators", Automatica 25(4), 509–519, 1989; also their *Applied
//! Nonlinear Control*, Prentice Hall 1991, §9.3): the baseline `composite`, in joint space.
//!
//! Slotine–Li's law ([`super::adaptive`]) adapts on the tracking error s alone. The composite
//! law adds the error with which the estimate predicts the torque the arm was given, filtered so
//! that no acceleration is measured. The equations, numbered here as armlab states them (the
//! stored copies of the paper this work could read did not reach its equation numbers):
//!
//! - (C1) τ = Y(q, q̇, q̇_r, q̈_r) â − K_D s, with s, q̇_r, q̈_r of [`super::joint::Sliding`];
//! - (C2) the filtered torque. With the filter F(p) = λ_f/(p + λ_f), the momentum identity
//!   τ = d/dt(D q̇) − Cᵀq̇ + g (Ḋ = C + Cᵀ) gives F[τ] = W(t) a with
//!   W = λ_f (Y_p − F[Y_p]) + F[Y_b], Y_p a = D(q) q̇ and Y_b a = g(q) − C(q, q̇)ᵀ q̇, and F[Y_p]
//!   started at Y_p(0): no q̈ is needed (the paper's filtered torque, derived from the energy
//!   identity instead of by differentiating);
//! - (C3) the prediction error e = W â − F[τ] = W ã (ã = â − a);
//! - (C4) â' = −Γ (Yᵀ s + Wᵀ R e), with Γ = γ I and R = ρ I (the paper's gradient-type composite
//!   law; its least-squares variant with bounded-gain forgetting replaces Γ by a time-varying P).
//!
//! With V = ½ sᵀ D s + ½ ãᵀ Γ⁻¹ ã, (C1)–(C4) give V̇ = −sᵀ K_D s − ρ eᵀ e ≤ 0: the prediction
//! error adds a second dissipation, of parameter error itself, which is why the estimate
//! converges faster and more smoothly than with s alone (tested in `tests/field_baselines.rs`).
//!
//! Discretisation (armlab's choice): the filters are stepped exactly, F[τ] for the torque held
//! over the period (zero-order hold) and F[Y_p], F[Y_b] for regressors that vary linearly between
//! samples (first-order hold). (C4) is stepped once a period with its tracking term explicit (an
//! Euler step, as `adaptive` does) and its prediction term implicit:
//! (I + γTρ WᵀW) â⁺ = â − γT Yᵀs + γTρ Wᵀ F[τ]. The explicit step of the prediction term is
//! unstable once γTρ λ_max(WᵀW) > 2 (measured: on the exciting path of the theory test, at
//! T = 0.5 ms, every γρ ≥ 1 diverged); the implicit one contracts ã along W at any gain, and is
//! the continuous law to first order in T.

use super::dense::cholesky_solve;
use super::joint::{PeriodMeter, Sliding, columns, combine, params_l1};
use super::reference::JointReference;
use super::{Command, Controller, Learning, Sensed};
use crate::arm::{Arm, LINK_PARAMS, Params, Regressor, Singularity, VecN};
use crate::trajectory::Desired;

/// The gains of the composite law.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CompositeGains<const N: usize> {
    /// Γ = γ I, the adaptation gain.
    pub gamma: f64,
    /// R = ρ I, the weight of the prediction error against the tracking error, in
    /// (rad/s) per (N·m) of prediction error, per N·m.
    pub rho: f64,
    /// λ_f, the filter's bandwidth, in 1/s.
    pub filter_radps: f64,
    /// Λ (diagonal), in 1/s.
    pub lambda: VecN<N>,
    /// K_D (diagonal), in N·m·s/rad.
    pub kd: VecN<N>,
    /// Skip adaptation on periods when the actuators clipped (anti-windup).
    pub pause_when_saturated: bool,
}

/// The state of the filters of (C2).
#[derive(Clone, Copy, Debug)]
struct Filtered<const N: usize> {
    /// F[Y_p].
    yp: Regressor<N>,
    /// F[Y_b].
    yb: Regressor<N>,
    /// F[τ], in N·m.
    tau: VecN<N>,
    /// Y_p and Y_b at the last instant, for the first-order hold.
    last: (Regressor<N>, Regressor<N>),
}

/// Slotine & Li's composite adaptive controller on the joint-space reference of the path.
#[derive(Clone, Debug)]
pub struct Composite<const N: usize> {
    model: Arm<N>,
    a_hat: Params<N>,
    a0: Params<N>,
    gains: CompositeGains<N>,
    reference: JointReference<N>,
    period_s: f64,
    learning: bool,
    filtered: Option<Filtered<N>>,
    meter: PeriodMeter<N>,
    /// The last prediction error e of (C3), in N·m.
    prediction_error: VecN<N>,
    /// Scratch for the implicit step: the system matrix (4N × 4N) and the right-hand side (4N).
    system: Vec<f64>,
    rhs: Vec<f64>,
}

impl<const N: usize> Composite<N> {
    /// The controller on `model`, â starting from its parameters, on the elbow branch of `q0`.
    pub fn new(
        model: Arm<N>,
        gains: CompositeGains<N>,
        q0: &VecN<N>,
        sing: Singularity,
        period_s: f64,
    ) -> Self {
        let a0 = model.params();
        Self {
            model,
            a_hat: a0,
            a0,
            gains,
            reference: JointReference::new(q0, sing),
            period_s,
            learning: true,
            filtered: None,
            meter: PeriodMeter::new(period_s),
            prediction_error: VecN::zeros(),
            system: vec![0.0; (LINK_PARAMS * N).pow(2)],
            rhs: vec![0.0; LINK_PARAMS * N],
        }
    }

    /// One step of (C4): â⁺ solves (I + γTρ WᵀW) â⁺ = â − γT Yᵀs + γTρ Wᵀ F[τ].
    fn adapt(&mut self, y: &Regressor<N>, s: &VecN<N>, w: &Regressor<N>, tau_f: &VecN<N>) {
        let p = LINK_PARAMS * N;
        let step = self.gains.gamma * self.period_s;
        let h = step * self.gains.rho;
        for (i, (a, (yc, wc))) in self
            .a_hat
            .iter()
            .flatten()
            .zip(columns(y).zip(columns(w)))
            .enumerate()
        {
            self.rhs[i] = a - step * yc.dot(s) + h * wc.dot(tau_f);
        }
        for (i, wi) in columns(w).enumerate() {
            for (j, wj) in columns(w).enumerate() {
                self.system[i * p + j] = h * wi.dot(wj) + f64::from(i == j);
            }
        }
        if cholesky_solve(&mut self.system, p, &mut self.rhs, 1) {
            for (a, x) in self.a_hat.iter_mut().flatten().zip(&self.rhs) {
                *a = *x;
            }
        }
    }

    /// The parameter estimate â, `[m, m c_x, m c_y, Ī]` per link.
    pub fn estimate(&self) -> &Params<N> {
        &self.a_hat
    }

    /// The prediction error e = W â − F[τ] of the last instant, in N·m (eq. C3).
    pub fn prediction_error(&self) -> VecN<N> {
        self.prediction_error
    }

    /// Y_p and Y_b of (C2) at (q, q̇): Y_p a = D q̇ and Y_b a = g − Cᵀ q̇.
    fn momentum_regressors(&self, q: &VecN<N>, qd: &VecN<N>) -> (Regressor<N>, Regressor<N>) {
        let z = VecN::zeros();
        let g = self.model.regressor(q, &z, &z, &z);
        let yp = combine(1.0, &self.model.regressor(q, &z, &z, qd), -1.0, &g);
        // (Cᵀq̇)_i = q̇ · (C e_i), and C e_i = Y(q, q̇, e_i, 0) a − g.
        let g_qd = self.model.regressor(q, qd, &z, &z);
        let mut yb = g;
        for i in 0..N {
            let c_ei = combine(
                1.0,
                &self
                    .model
                    .regressor(q, qd, &VecN::from_fn(|r, _| f64::from(r == i)), &z),
                -1.0,
                &g_qd,
            );
            for (out, col) in yb.cols.iter_mut().flatten().zip(c_ei.cols.iter().flatten()) {
                out[i] -= qd.dot(col);
            }
        }
        (yp, yb)
    }

    /// Step the filters of (C2) to this instant and return W.
    fn filter(&mut self, q: &VecN<N>, qd: &VecN<N>, tau_held: Option<VecN<N>>) -> Regressor<N> {
        let (yp, yb) = self.momentum_regressors(q, qd);
        let lt = self.gains.filter_radps * self.period_s;
        let decay = (-lt).exp();
        // ż = λ(u − z) over one period: u held gives z ← e^{−λT} z + β u; u linear from u₀ to u₁
        // gives z ← e^{−λT} z + β u₀ + β₁ (u₁ − u₀).
        let beta = 1.0 - decay;
        let beta1 = if lt > 0.0 {
            beta - (beta - lt * decay) / lt
        } else {
            0.0
        };
        let f = match (self.filtered, tau_held) {
            (Some(mut f), Some(tau)) => {
                let step = |z: &Regressor<N>, u0: &Regressor<N>, u1: &Regressor<N>| {
                    let held = combine(decay, z, beta - beta1, u0);
                    combine(1.0, &held, beta1, u1)
                };
                f.yp = step(&f.yp, &f.last.0, &yp);
                f.yb = step(&f.yb, &f.last.1, &yb);
                f.tau = f.tau * decay + tau * beta;
                f.last = (yp, yb);
                f
            }
            // At rest before the start: F[Y_p] starts at Y_p, so that F[ṗ] = λ(p − F[p]).
            _ => Filtered {
                yp,
                yb: Regressor {
                    cols: [[VecN::zeros(); LINK_PARAMS]; N],
                },
                tau: VecN::zeros(),
                last: (yp, yb),
            },
        };
        self.filtered = Some(f);
        let lf = self.gains.filter_radps;
        combine(1.0, &combine(lf, &yp, -lf, &f.yp), 1.0, &f.yb)
    }
}

impl<const N: usize> Controller<N> for Composite<N> {
    fn control(&mut self, s: &Sensed<N>, des: &Desired<N>) -> Command<N> {
        let sl = Sliding::at(
            &mut self.reference,
            &self.model,
            des,
            &s.q,
            &s.qd,
            &self.gains.lambda,
        );
        let held = self.meter.close(&s.q, &s.qd).map(|p| p.tau);
        let w = self.filter(&s.q, &s.qd, held);
        let tau_f = self.filtered.map_or(VecN::zeros(), |f| f.tau);
        let e = w.apply(&self.a_hat) - tau_f; // eq. (C3)
        self.prediction_error = e;
        let y = self.model.regressor(&s.q, &s.qd, &sl.qd_r, &sl.qdd_r);
        let tau_model = y.apply(&self.a_hat);
        let tau = tau_model - self.gains.kd.component_mul(&sl.s); // eq. (C1)
        let phi = tau_model - y.apply(&self.a0);
        if self.learning && !(s.saturated && self.gains.pause_when_saturated) {
            self.adapt(&y, &sl.s, &w, &tau_f); // eq. (C4)
        }
        self.meter.open(&s.q, &s.qd, &tau);
        Command::joint_space(tau, phi, sl.desired.singular, params_l1(&self.a_hat))
    }

    fn learning(&mut self) -> Option<&mut dyn Learning> {
        Some(self)
    }
}

impl<const N: usize> Learning for Composite<N> {
    fn set_learning(&mut self, on: bool) {
        self.learning = on;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::paper_arm;

    fn gains() -> CompositeGains<2> {
        CompositeGains {
            gamma: 1.0,
            rho: 1.0,
            filter_radps: 10.0,
            lambda: VecN::from([10.0; 2]),
            kd: VecN::from([50.0; 2]),
            pause_when_saturated: true,
        }
    }

    #[test]
    fn the_momentum_regressors_give_d_qdot_and_g_minus_c_transpose_qdot() {
        let arm = paper_arm();
        let a = arm.params();
        let c = Composite::new(
            arm,
            gains(),
            &VecN::from([0.1, 1.0]),
            Singularity::default(),
            0.01,
        );
        let (q, qd) = (VecN::<2>::new(0.4, 0.9), VecN::<2>::new(0.7, -1.3));
        let (yp, yb) = c.momentum_regressors(&q, &qd);
        let dq = arm.mass_matrix(&q) * qd;
        let g = arm.bias(&q, &VecN::zeros());
        let ctq = arm.coriolis_matrix(&q, &qd).transpose() * qd;
        assert!((yp.apply(&a) - dq).amax() < 1e-12, "{}", yp.apply(&a));
        assert!(
            (yb.apply(&a) - (g - ctq)).amax() < 1e-12,
            "{}",
            yb.apply(&a)
        );
    }
}
