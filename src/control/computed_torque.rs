//! Cartesian computed torque (eqs. 5–6) on a nominal model, with an optional NN compensator:
//! the baseline `ct`, the `oracle` and the four schemes are all this one controller.

use super::compensator::{Compensator, NnConfig};
use super::{Command, Controller, Gains, Learning, NnScheme, Sensed};
use crate::arm::{Arm, Singularity, VecN};
use crate::trajectory::Desired;

/// The estimate of Ë: the measured Ė differenced over the control period, optionally low-passed.
///
/// Ẋ is measured as J(q)q̇ from the sensed joints, so Ë comes from the plant's motion, never from
/// the controller's model. The first instant has no previous sample and gives no estimate.
#[derive(Clone, Copy, Debug)]
struct ErrorAccel<const N: usize> {
    period_s: f64,
    /// First-order filter gain per sample, in (0, 1]; 1 is no filter.
    gain: f64,
    prev_ed: Option<VecN<N>>,
    est: VecN<N>,
}

impl<const N: usize> ErrorAccel<N> {
    fn new(period_s: f64, cutoff_hz: f64) -> Self {
        let gain = if cutoff_hz > 0.0 {
            let tau = 1.0 / (2.0 * std::f64::consts::PI * cutoff_hz);
            period_s / (period_s + tau)
        } else {
            1.0
        };
        Self {
            period_s,
            gain,
            prev_ed: None,
            est: VecN::zeros(),
        }
    }

    /// Feed Ė at this instant; returns the Ë estimate, or `None` on the first call.
    fn update(&mut self, ed: &VecN<N>) -> Option<VecN<N>> {
        let prev = self.prev_ed.replace(*ed)?;
        let raw = (ed - prev) / self.period_s;
        self.est += (raw - self.est) * self.gain;
        Some(self.est)
    }
}

/// Cartesian computed torque on a nominal model, with an optional NN compensator.
#[derive(Clone, Debug)]
pub struct CartesianController<const N: usize> {
    /// The controller's model of the arm (wrong masses, or exact for the oracle).
    pub model: Arm<N>,
    gains: Gains<N>,
    sing: Singularity,
    accel: ErrorAccel<N>,
    /// The network of an NN scheme, and where its Φ enters.
    nn: Option<(NnScheme, Compensator<N>)>,
}

impl<const N: usize> CartesianController<N> {
    /// Computed torque (eqs. 5–6) on `model`, sampled every `period_s`, with Ë estimated by
    /// differencing Ė and low-passing at `accel_cutoff_hz` (0 for none); with `nn`, the network
    /// of an NN scheme compensates where that scheme says (without, it is `ct` or the oracle).
    pub fn new(
        model: Arm<N>,
        gains: Gains<N>,
        sing: Singularity,
        period_s: f64,
        accel_cutoff_hz: f64,
        nn: Option<(NnScheme, NnConfig)>,
    ) -> crate::error::Result<Self> {
        let nn = match nn {
            Some((scheme, cfg)) => Some((scheme, Compensator::new(cfg, &gains.kp)?)),
            None => None,
        };
        Ok(Self {
            model,
            gains,
            sing,
            accel: ErrorAccel::new(period_s, accel_cutoff_hz),
            nn,
        })
    }

    /// The compensator, if this controller has one.
    pub fn compensator(&self) -> Option<&Compensator<N>> {
        self.nn.as_ref().map(|(_, c)| c)
    }

    /// The NN scheme, if this controller has a network.
    pub fn scheme(&self) -> Option<NnScheme> {
        self.nn.as_ref().map(|(s, _)| *s)
    }
}

impl<const N: usize> Controller<N> for CartesianController<N> {
    fn control(&mut self, s: &Sensed<N>, des: &Desired<N>) -> Command<N> {
        let cart = self.model.cartesian(&s.q, &s.qd, &self.sing);
        let Gains { kp, kd } = self.gains;
        let e = des.x - cart.x;
        let ed = des.xd - cart.xd;
        let u = des.xdd + kd * ed + kp * e; // eq. (6)
        // eq. (11): v = Ë + K_D Ė + K_P E, with Ë from the measured motion.
        let edd = self.accel.update(&ed);
        let v = edd.map(|edd| edd + kd * ed + kp * e);
        let (phi, [a, b, c]) = match &mut self.nn {
            Some((scheme, nn)) => {
                let g = scheme.gradient_factor(&cart, &nn.kp_train);
                // The loop's own G (K_P, not K'_P, for scheme 4), for the laws that bound the
                // loop's gain (eq. R3); the others never read it.
                let g_true = if nn.needs_loop_factor() {
                    scheme.gradient_factor(&cart, &kp)
                } else {
                    g
                };
                let phi = nn.step(v.as_ref(), g, g_true, des, s.saturated);
                (phi, scheme.inject(&phi, &kp))
            }
            None => (VecN::zeros(), [VecN::zeros(); 3]),
        };
        let f = cart.d_star * u + cart.h_star; // eq. (5)
        // eqs. (9), (13), (16), (19) in one: τ = Jᵀ(D̂*(U + a) + ĥ* + b) + c.
        let tau = cart.j.transpose() * (f + cart.d_star * a + b) + c;
        Command {
            tau,
            u,
            f,
            phi,
            v: v.unwrap_or_else(VecN::zeros),
            singular: cart.singular,
            param_l1: self.nn.as_ref().map_or(0.0, |(_, nn)| nn.net().weight_l1()),
            extra: super::Signals::NONE,
        }
    }

    fn learning(&mut self) -> Option<&mut dyn Learning> {
        self.nn.as_mut().map(|(_, nn)| nn as &mut dyn Learning)
    }
}

impl<const N: usize> Learning for Compensator<N> {
    fn set_learning(&mut self, on: bool) {
        self.learning = on;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::arm::paper_arm;
    use crate::control::compensator::NnInputs;
    use crate::control::nn::Activation;

    /// A sensed state off the path and a desired state, shared by the tests below.
    fn fixture() -> (Sensed<2>, Desired<2>) {
        let s = Sensed {
            t_s: 0.0,
            q: VecN::<2>::new(0.4, 0.9),
            qd: VecN::<2>::new(0.2, -0.5),
            saturated: false,
        };
        let des = Desired {
            x: VecN::<2>::new(1.2, 1.1),
            xd: VecN::<2>::new(0.1, 0.2),
            xdd: VecN::<2>::new(0.3, -0.2),
        };
        (s, des)
    }

    /// The task acceleration Ẍ (eq. 1) that torque τ gives `arm` at the sensed state.
    fn task_accel(arm: &Arm<2>, s: &Sensed<2>, tau: &VecN<2>) -> VecN<2> {
        let qdd = arm.forward_dynamics(&s.q, &s.qd, tau);
        arm.task_motion(&s.q, &s.qd, &qdd).2
    }

    /// With the exact model and Φ = 0, the law reproduces the model's inverse dynamics: applying
    /// its τ to the model gives Ẍ = U exactly (eq. 8).
    #[test]
    fn computed_torque_on_exact_model_yields_commanded_acceleration() {
        let arm = paper_arm();
        let mut c = CartesianController::new(
            arm,
            Gains::diag([100.0; 2], [20.0; 2]),
            Singularity::default(),
            0.01,
            0.0,
            None,
        )
        .unwrap();
        let (s, des) = fixture();
        let cmd = c.control(&s, &des);
        let xdd = task_accel(&arm, &s, &cmd.tau);
        assert!((xdd - cmd.u).norm() < 1e-10, "{xdd} vs {}", cmd.u);
    }

    /// Each scheme's G is the true sensitivity of v to its Φ, through the controller's own law:
    /// a network whose output is the constant δ (output weights 0, output biases δ) changes the
    /// acceleration of the controller's own model, hence v = U − Ẍ, by −Gδ.
    #[test]
    fn gradient_factor_is_the_sensitivity_of_v_to_phi() {
        let arm = paper_arm();
        let (s, des) = fixture();
        let delta = VecN::<2>::new(0.01, -0.02);
        let cfg = NnConfig {
            hidden: vec![8],
            activation: Activation::Sigmoid,
            eta: 0.0,
            alpha: 0.0,
            kp_train_factor: 1.0,
            inputs: NnInputs::Desired,
            seed: 1,
            pause_when_saturated: true,
            train_delay_periods: 0,
            step_scale: 1.0,
            loop_kd_t: 0.2,
            period_s: 0.01,
            robust: Default::default(),
            input_scale: None,
        };
        let gains = Gains::diag([100.0; 2], [20.0; 2]);
        let make = |nn: Option<NnScheme>| {
            CartesianController::new(
                arm,
                gains,
                Singularity::default(),
                0.01,
                0.0,
                nn.map(|s| (s, cfg.clone())),
            )
            .unwrap()
        };
        let base = make(None).control(&s, &des);
        for scheme in NnScheme::ALL {
            let mut c = make(Some(scheme));
            let w = c.nn.as_mut().unwrap().1.net_mut().weights_mut();
            let n = w.len();
            // The output layer is the last 2 × (8 + 1) weights: row j is 8 weights then a bias.
            w[n - 18..].fill(0.0);
            w[n - 10] = delta[0];
            w[n - 1] = delta[1];
            let cmd = c.control(&s, &des);
            assert_eq!(cmd.phi, delta, "{scheme}: the network did not output δ");
            let g = scheme.gradient_factor(
                &arm.cartesian(&s.q, &s.qd, &Singularity::default()),
                &gains.kp,
            );
            let dv = -(task_accel(&arm, &s, &cmd.tau) - task_accel(&arm, &s, &base.tau));
            assert!(
                (dv + g * delta).norm() < 1e-10,
                "{scheme}: δv = {dv}, −Gδ = {}",
                -(g * delta)
            );
        }
    }
}
