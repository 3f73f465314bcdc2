//! A deep neural network with Lyapunov-based real-time updates of every layer (O. S. Patil,
//! D. M. Le, M. L. Greene and W. E. Dixon, "Lyapunov-derived control and adaptive update laws
//! for inner and outer layer weights of a deep neural network", IEEE Control Systems Letters 6,
//! 1855–1860, 2022; the laws and the Jacobian are restated in their ResNet follow-up, Patil, Le,
//! Griffis and Dixon, "Lyapunov-based deep residual neural network (ResNet) adaptive control",
//! arXiv 2404.07385): the baseline `dnn_lyap`, in joint space.
//!
//! With e = q_d − q and r = ė + Λe (Lewis's sign, [`super::lewis`]), the network Φ(x, θ) of k ≥ 2
//! hidden layers, θ = [vec(V₀); …; vec(V_k)] all its weights, approximates the robot function
//! f = D(q̈_d + Λė) + C(q̇_d + Λe) + g (minus the model's share when the model is fed forward):
//!
//! - (D1) τ = Φ(x, θ̂) + K_v r + k_s sgn(r) (+ Y(q, q̇, q̇_d + Λe, q̈_d + Λė) â₀ with the model);
//! - (D2) θ̂' = proj(Γ Φ'(x, θ̂)ᵀ r), Φ' = ∂Φ/∂θ the Jacobian of the network's output with
//!   respect to every weight (for layer j, ∂Φ/∂vec(V_j) = (Π_{l>j} V_lᵀ Φ'_l) (I ⊗ φ_jᵀ), the
//!   chain rule through every layer above it), Γ = γ I, and proj keeping ‖θ̂‖ ≤ θ̄.
//!
//! The analysis takes the first-order Taylor expansion Φ(x, θ) − Φ(x, θ̂) = Φ' θ̃ + O(‖θ̃‖²): with
//! V = ½ rᵀ D r + ½ θ̃ᵀ Γ⁻¹ θ̃ (θ̃ = θ − θ̂) and ideal weights θ, (D1)–(D2) give
//! V̇ = −rᵀ K_v r + rᵀ(R₂ + ε − k_s sgn r), with R₂ the Taylor remainder and ε the approximation
//! error; the sliding term k_s ≥ ‖R₂ + ε‖ dominates both in the proof. Here Φ'ᵀr is computed by
//! back-propagating r through the network ([`super::nn::Mlp::backward`]): the same numbers as
//! the Jacobian product, without forming Φ'.
//!
//! Choices the papers leave open, and armlab's (each also in `scenarios/paper.toml`):
//! - the inputs x = [e, ė, q_d, q̇_d, q̈_d], Lewis's, so the two NN baselines see the same;
//! - the output layer starts at zero (Φ = 0, so the controller starts as the PD plus the model,
//!   as every armlab network does), the inner layers from the seed: the inner layers' Jacobian is
//!   then zero until the output layer has moved, and they start learning after it;
//! - k_s = 0 by default: at 100 Hz the sign term chatters, and (D2) with projection keeps θ̂
//!   bounded without it;
//! - (D2) is one Euler step per control period, followed by the projection onto the ball (the
//!   discrete form of proj).

use super::nn::{Activation, Mlp};
use super::reference::JointReference;
use super::{Command, Controller, Learning, Sensed};
use crate::arm::{Arm, Params, Singularity, VecN};
use crate::error::Result;
use crate::trajectory::Desired;

/// The settings of the deep Lyapunov-based network controller.
#[derive(Clone, Debug, PartialEq)]
pub struct DnnLyapConfig<const N: usize> {
    /// Hidden layer sizes (at least two: three layers of weights).
    pub hidden: Vec<usize>,
    /// Hidden-unit activation.
    pub activation: Activation,
    /// Γ = γ I, the adaptation gain of every layer.
    pub gamma: f64,
    /// θ̄, the radius of the projection's ball.
    pub weight_bound: f64,
    /// k_s of the sliding term, in N·m (0: none).
    pub ks: f64,
    /// K_v (diagonal), in N·m·s/rad.
    pub kv: VecN<N>,
    /// Λ (diagonal), in 1/s.
    pub lambda: VecN<N>,
    /// Add the nominal model's torque for the reference motion.
    pub model_feedforward: bool,
    /// Skip adaptation on periods when the actuators clipped (anti-windup).
    pub pause_when_saturated: bool,
    /// Seed of the inner layers' random start.
    pub seed: u64,
}

/// The deep network controller of Patil et al. on the joint-space reference of the path.
#[derive(Clone, Debug)]
pub struct DnnLyap<const N: usize> {
    cfg: DnnLyapConfig<N>,
    model: Arm<N>,
    a0: Params<N>,
    reference: JointReference<N>,
    period_s: f64,
    learning: bool,
    net: Mlp,
    x: Vec<f64>,
}

impl<const N: usize> DnnLyap<N> {
    /// A fresh controller: a 5N-…-N network, output layer at zero.
    ///
    /// # Errors
    /// [`crate::Error::Input`] for an empty layer.
    pub fn new(
        cfg: DnnLyapConfig<N>,
        model: Arm<N>,
        q0: &VecN<N>,
        sing: Singularity,
        period_s: f64,
    ) -> Result<Self> {
        let mut sizes = vec![5 * N];
        sizes.extend(&cfg.hidden);
        sizes.push(N);
        let net = Mlp::new(&sizes, cfg.activation, cfg.seed ^ 0x646e_6e6c)?; // "dnnl"
        Ok(Self {
            a0: model.params(),
            model,
            reference: JointReference::new(q0, sing),
            period_s,
            learning: true,
            net,
            x: vec![0.0; 5 * N],
            cfg,
        })
    }

    /// The network.
    pub fn net(&self) -> &Mlp {
        &self.net
    }

    /// The network, to set its weights (tests).
    pub fn net_mut(&mut self) -> &mut Mlp {
        &mut self.net
    }
}

impl<const N: usize> Controller<N> for DnnLyap<N> {
    fn control(&mut self, s: &Sensed<N>, des: &Desired<N>) -> Command<N> {
        let d = self.reference.sample(&self.model, des);
        let lambda = self.cfg.lambda;
        let e = d.q - s.q;
        let ed = d.qd - s.qd;
        let r = ed + lambda.component_mul(&e);
        for (k, part) in [e, ed, d.q, d.qd, d.qdd].iter().enumerate() {
            self.x[k * N..(k + 1) * N].copy_from_slice(part.as_slice());
        }
        let phi = VecN::from_column_slice(self.net.forward(&self.x));
        // eq. (D1).
        let mut tau = phi + self.cfg.kv.component_mul(&r);
        if self.cfg.ks > 0.0 {
            tau += r.map(|x| self.cfg.ks * x.signum() * f64::from(x != 0.0));
        }
        if self.cfg.model_feedforward {
            let qd_r = d.qd + lambda.component_mul(&e);
            let qdd_r = d.qdd + lambda.component_mul(&ed);
            tau += self
                .model
                .regressor(&s.q, &s.qd, &qd_r, &qdd_r)
                .apply(&self.a0);
        }
        if self.learning && !(s.saturated && self.cfg.pause_when_saturated) {
            // eq. (D2): θ̂ ← proj(θ̂ + T Γ Φ'ᵀ r). Back-propagating ∂I/∂Φ = −r gives ∂I/∂θ = −Φ'ᵀ r,
            // so a descent step of γT is the ascent along Φ'ᵀ r the law asks for.
            self.net.backward((-r).as_slice());
            self.net.update(self.cfg.gamma * self.period_s, 0.0);
            self.net.project(self.cfg.weight_bound);
        }
        Command::joint_space(tau, phi, d.singular, self.net.weight_l1())
    }

    fn learning(&mut self) -> Option<&mut dyn Learning> {
        Some(self)
    }
}

impl<const N: usize> Learning for DnnLyap<N> {
    fn set_learning(&mut self, on: bool) {
        self.learning = on;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::paper_arm;

    #[test]
    fn one_update_moves_every_layer_along_the_jacobian_times_r() {
        // With non-zero output weights the Jacobian reaches every layer: one step changes every
        // layer, and the change is γT Φ'ᵀ r, so rᵀΦ rises by γT‖Φ'ᵀr‖² to first order.
        let arm = paper_arm();
        let cfg = DnnLyapConfig {
            hidden: vec![6, 5],
            activation: Activation::Tanh,
            gamma: 1e-3,
            weight_bound: 1e6,
            ks: 0.0,
            kv: VecN::from([10.0; 2]),
            lambda: VecN::from([5.0; 2]),
            model_feedforward: false,
            pause_when_saturated: true,
            seed: 4,
        };
        let q0 = VecN::<2>::new(0.5, 0.5);
        let mut c = DnnLyap::new(cfg, arm, &q0, Singularity::default(), 0.01).unwrap();
        for (i, w) in c.net_mut().weights_mut().iter_mut().enumerate() {
            *w += 0.3 * ((i % 5) as f64 - 2.0);
        }
        let (x, xd, xdd) = arm.task_motion(&q0, &VecN::zeros(), &VecN::zeros());
        let des = Desired { x, xd, xdd };
        let s = Sensed {
            t_s: 0.0,
            q: q0 - VecN::from([0.02, -0.01]),
            qd: VecN::zeros(),
            saturated: false,
        };
        let before = c.net().weights().to_vec();
        let phi0 = c.control(&s, &des).phi;
        let after = c.net().weights().to_vec();
        let grad: Vec<f64> = after.iter().zip(&before).map(|(a, b)| a - b).collect();
        // Every layer moved.
        let sizes = [10usize, 6, 5, 2];
        let mut at = 0;
        for l in 0..3 {
            let n = sizes[l + 1] * (sizes[l] + 1);
            assert!(grad[at..at + n].iter().any(|g| g.abs() > 0.0), "layer {l}");
            at += n;
        }
        // The output moved along r: rᵀΔΦ = γT‖Φ'ᵀr‖² + O(step²) > 0.
        let mut probe = c.clone();
        probe.learning = false;
        let phi1 = probe.control(&s, &des).phi;
        let r = VecN::<2>::new(0.1, -0.05);
        let rise = r.dot(&(phi1 - phi0));
        let predicted: f64 = grad.iter().map(|g| g * g).sum::<f64>() / (1e-3 * 0.01);
        assert!(
            (rise - predicted).abs() < 0.05 * predicted,
            "{rise} vs {predicted}"
        );
    }
}
