//! Cartesian computed torque (eqs. 5–6) and the four NN compensation schemes (eqs. 9–21).
//!
//! Every controller here is one [`CartesianController`]: computed torque on a nominal model, plus
//! an optional [`Compensator`]. A scheme differs from the others only in where Φ enters the control
//! law and in its gradient factor G (with v = d − GΦ); both are stated once, in [`Scheme::inject`]
//! and [`Scheme::gradient_factor`].

use crate::model::{Arm, Cartesian, MatN, Singularity, VecN, inverse};
use crate::nn::{Activation, Mlp};
use crate::trajectory::Desired;
use serde::{Deserialize, Serialize};

/// Which controller runs.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scheme {
    /// Computed torque alone on the wrong model: the baseline.
    Ct,
    /// Scheme 1: Φ_τ added to the joint torque (eq. 9).
    Tau,
    /// Scheme 2: Φ_f added to the Cartesian force (eq. 13).
    Force,
    /// Scheme 3: Φ_u added to the control input U (eq. 16).
    U,
    /// Scheme 4: Φ_x added to the reference trajectory X_d (eq. 19).
    Xd,
    /// Computed torque on the exact model: the upper bound.
    Oracle,
}

impl Scheme {
    /// Every controller, in the order of the paper's table: baseline, schemes 1–4, oracle.
    pub const ALL: [Scheme; 6] = [
        Scheme::Ct,
        Scheme::Tau,
        Scheme::Force,
        Scheme::U,
        Scheme::Xd,
        Scheme::Oracle,
    ];

    /// The four NN schemes.
    pub const NN: [Scheme; 4] = [Scheme::Tau, Scheme::Force, Scheme::U, Scheme::Xd];

    /// The name used in files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Scheme::Ct => "ct",
            Scheme::Tau => "tau",
            Scheme::Force => "force",
            Scheme::U => "u",
            Scheme::Xd => "xd",
            Scheme::Oracle => "oracle",
        }
    }

    /// Parse a name as used in files and on the command line.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|x| x.name() == s)
    }

    /// True for the four schemes that carry a network.
    pub fn has_nn(self) -> bool {
        Self::NN.contains(&self)
    }

    /// Where Φ enters the control law, as (Φ_u-like term added to U, term added to F, term added
    /// to τ): the single place where the schemes differ in their law.
    ///
    /// τ = Jᵀ(D̂*(U + a) + ĥ* + b) + c, with
    /// - scheme 1 (eq. 9):  c = Φ_τ;
    /// - scheme 2 (eq. 13): b = Φ_f (with ĥ*, as corrected);
    /// - scheme 3 (eq. 16): a = Φ_u;
    /// - scheme 4 (eq. 19): a = K_P Φ_x, since X_d + Φ_x enters U only through K_P(X_d + Φ_x − X).
    fn inject<const N: usize>(self, phi: &VecN<N>, kp: &MatN<N>) -> [VecN<N>; 3] {
        let z = VecN::zeros();
        match self {
            Scheme::Tau => [z, z, *phi],
            Scheme::Force => [z, *phi, z],
            Scheme::U => [*phi, z, z],
            Scheme::Xd => [kp * phi, z, z],
            Scheme::Ct | Scheme::Oracle => [z, z, z],
        }
    }

    /// The gradient factor G with v = d − GΦ (corrected eqs. 23–24).
    ///
    /// - scheme 1: G = D̂*⁻¹ J⁻ᵀ (eq. 10);
    /// - scheme 2: G = D̂*⁻¹ (eq. 14);
    /// - scheme 3: G = I (eq. 17);
    /// - scheme 4: G = K'_P, the paper's 0.01 K_P in place of K_P (eq. 20 and §6).
    fn gradient_factor<const N: usize>(self, cart: &Cartesian<N>, kp_train: &MatN<N>) -> MatN<N> {
        // D̂* is symmetric positive definite away from singular J; a failed inverse gives G = 0,
        // which pauses learning rather than corrupting it.
        let d_star_inv = || inverse(&cart.d_star).unwrap_or_else(MatN::zeros);
        match self {
            Scheme::Tau => d_star_inv() * cart.j_inv.transpose(),
            Scheme::Force => d_star_inv(),
            Scheme::U => MatN::identity(),
            Scheme::Xd => *kp_train,
            Scheme::Ct | Scheme::Oracle => MatN::zeros(),
        }
    }
}

impl std::fmt::Display for Scheme {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The sensed state handed to a controller at a control instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sensed<const N: usize> {
    /// Time, in s.
    pub t_s: f64,
    /// Joint angles, in rad.
    pub q: VecN<N>,
    /// Joint rates, in rad/s.
    pub qd: VecN<N>,
    /// True when the actuators clipped the torque applied over the last control period.
    pub saturated: bool,
}

/// What a controller computes at one control instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Command<const N: usize> {
    /// Joint torque τ to hold until the next instant, in N·m.
    pub tau: VecN<N>,
    /// Control input U of eq. (6), in m/s².
    pub u: VecN<N>,
    /// Cartesian force F = D̂*U + ĥ* of eq. (5) (before any Φ_f), in N.
    pub f: VecN<N>,
    /// The network output Φ (zero without a network), in the unit of where it enters.
    pub phi: VecN<N>,
    /// The training signal v = Ë + K_D Ė + K_P E of eq. (11), in m/s².
    pub v: VecN<N>,
    /// True when J was near singular and the damped inverse was used.
    pub singular: bool,
}

/// How the network's inputs are formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NnInputs {
    /// X_d, Ẋ_d, Ẍ_d.
    Desired,
    /// X_d(t), X_d(t − T), X_d(t − 2T), with T the control period.
    Delayed,
}

/// The learning settings of a compensator.
#[derive(Clone, Debug, PartialEq)]
pub struct NnConfig {
    /// Hidden layer sizes (the paper's 6-8-2 has `[8]`).
    pub hidden: Vec<usize>,
    /// Hidden-unit activation.
    pub activation: Activation,
    /// Learning rate η of eq. (24).
    pub eta: f64,
    /// Momentum α of eq. (24).
    pub alpha: f64,
    /// K'_P = factor · K_P, used in scheme 4's gradient in place of K_P (the paper's 0.01).
    pub kp_train_factor: f64,
    /// What the network sees.
    pub inputs: NnInputs,
    /// Seed of the hidden layer's random start.
    pub seed: u64,
    /// Skip training on periods when the actuators saturated (anti-windup): v then measures the
    /// clipping, not the network's output.
    pub pause_when_saturated: bool,
    /// Control periods of actuation delay the training accounts for: v is paired with the input
    /// whose Φ acted over the measured period (0: the paper's pairing with the latest Φ).
    pub train_delay_periods: usize,
}

/// The PD gains of eq. (6).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains<const N: usize> {
    /// K_P, in 1/s².
    pub kp: MatN<N>,
    /// K_D, in 1/s.
    pub kd: MatN<N>,
}

impl<const N: usize> Gains<N> {
    /// Diagonal gains.
    pub fn diag(kp: [f64; N], kd: [f64; N]) -> Self {
        Self {
            kp: MatN::from_diagonal(&VecN::from(kp)),
            kd: MatN::from_diagonal(&VecN::from(kd)),
        }
    }
}

/// A controller: sensed state and desired state in, command out.
pub trait Controller<const N: usize> {
    /// Compute the command at a control instant.
    fn control(&mut self, sensed: &Sensed<N>, desired: &Desired<N>) -> Command<N>;
    /// Turn learning on or off (the network keeps producing Φ either way).
    fn set_learning(&mut self, on: bool);
    /// Σ|w| over the network's weights, or 0 without one (for divergence checks).
    fn weight_l1(&self) -> f64;
    /// Which scheme this is.
    fn scheme(&self) -> Scheme;
}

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

/// The online-trained network of one scheme and the state of its training.
#[derive(Clone, Debug)]
pub struct Compensator<const N: usize> {
    net: Mlp,
    cfg: NnConfig,
    kp_train: MatN<N>,
    input: Vec<f64>,
    /// X_d(t − T), X_d(t − 2T) for delayed inputs.
    history: [VecN<N>; 2],
    /// G at the previous instant, the one whose Φ produced the motion now measured.
    prev_g: Option<MatN<N>>,
    learning: bool,
    /// The inputs of the last `train_delay_periods + 1` instants, a ring indexed by instant.
    past_inputs: Vec<f64>,
    /// Instants seen so far.
    instants: usize,
}

impl<const N: usize> Compensator<N> {
    /// A fresh network for the scheme's compensator.
    pub fn new(cfg: NnConfig, kp: &MatN<N>) -> Self {
        let mut sizes = vec![3 * N];
        sizes.extend(&cfg.hidden);
        sizes.push(N);
        let past = 3 * N * (cfg.train_delay_periods + 1);
        Self {
            net: Mlp::new(&sizes, cfg.activation, cfg.seed),
            kp_train: kp * cfg.kp_train_factor,
            cfg,
            input: vec![0.0; 3 * N],
            history: [VecN::zeros(); 2],
            prev_g: None,
            learning: true,
            past_inputs: vec![0.0; past],
            instants: 0,
        }
    }

    /// The network.
    pub fn net(&self) -> &Mlp {
        &self.net
    }

    /// Train on v (which measures the previous Φ), then produce Φ for this instant.
    fn step(
        &mut self,
        v: Option<&VecN<N>>,
        g_now: MatN<N>,
        des: &Desired<N>,
        saturated: bool,
    ) -> VecN<N> {
        let first = self.prev_g.is_none();
        if first {
            self.history = [des.x, des.x];
        }
        let paused = saturated && self.cfg.pause_when_saturated;
        let d = self.cfg.train_delay_periods;
        let n_in = 3 * N;
        // The ring slot of this instant holds, until overwritten below, the input of instant
        // k − 1 − d: the one whose Φ acted over the last period when the actuation lags d periods.
        let slot = (self.instants % (d + 1)) * n_in;
        let acted_known = self.instants > d;
        if let (Some(v), Some(g), true, false, true) =
            (v, self.prev_g, self.learning, paused, acted_known)
        {
            // I = ½ vᵀv with v = d − GΦ, so ∂I/∂Φ = −Gᵀv (eqs. 22–23). Without delay the net still
            // holds the forward pass of the previous instant, whose Φ this v measures; with a
            // delay of d periods the pass of instant k − 1 − d is redone first.
            if d > 0 {
                let acted = &self.past_inputs[slot..slot + n_in];
                self.net.forward(acted);
            }
            let d_i_d_phi = -(g.transpose() * v);
            self.net.backward(d_i_d_phi.as_slice());
            self.net.update(self.cfg.eta, self.cfg.alpha); // eq. (24), descent
        }
        self.prev_g = Some(g_now);
        let parts = match self.cfg.inputs {
            NnInputs::Desired => [des.x, des.xd, des.xdd],
            NnInputs::Delayed => [des.x, self.history[0], self.history[1]],
        };
        self.history = [des.x, self.history[0]];
        for (k, p) in parts.iter().enumerate() {
            self.input[k * N..(k + 1) * N].copy_from_slice(p.as_slice());
        }
        self.past_inputs[slot..slot + n_in].copy_from_slice(&self.input);
        self.instants += 1;
        VecN::from_column_slice(self.net.forward(&self.input))
    }
}

/// Cartesian computed torque on a nominal model, with an optional NN compensator.
#[derive(Clone, Debug)]
pub struct CartesianController<const N: usize> {
    scheme: Scheme,
    /// The controller's model of the arm (wrong masses, or exact for the oracle).
    pub model: Arm<N>,
    gains: Gains<N>,
    sing: Singularity,
    accel: ErrorAccel<N>,
    nn: Option<Compensator<N>>,
}

impl<const N: usize> CartesianController<N> {
    /// Computed torque (eqs. 5–6) on `model`, sampled every `period_s`, with Ë estimated by
    /// differencing Ė and low-passing at `accel_cutoff_hz` (0 for none). `nn` is required for the
    /// four NN schemes and ignored otherwise.
    pub fn new(
        scheme: Scheme,
        model: Arm<N>,
        gains: Gains<N>,
        sing: Singularity,
        period_s: f64,
        accel_cutoff_hz: f64,
        nn: Option<NnConfig>,
    ) -> Self {
        let nn = if scheme.has_nn() {
            Some(Compensator::new(
                nn.expect("an NN scheme needs an NN config"),
                &gains.kp,
            ))
        } else {
            None
        };
        Self {
            scheme,
            model,
            gains,
            sing,
            accel: ErrorAccel::new(period_s, accel_cutoff_hz),
            nn,
        }
    }

    /// The compensator, if this scheme has one.
    pub fn compensator(&self) -> Option<&Compensator<N>> {
        self.nn.as_ref()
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
        let phi = match &mut self.nn {
            Some(nn) => {
                let g = self.scheme.gradient_factor(&cart, &nn.kp_train);
                nn.step(v.as_ref(), g, des, s.saturated)
            }
            None => VecN::zeros(),
        };
        let [a, b, c] = self.scheme.inject(&phi, &kp);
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
        }
    }

    fn set_learning(&mut self, on: bool) {
        if let Some(nn) = &mut self.nn {
            nn.learning = on;
        }
    }

    fn weight_l1(&self) -> f64 {
        self.nn.as_ref().map(|nn| nn.net.weight_l1()).unwrap_or(0.0)
    }

    fn scheme(&self) -> Scheme {
        self.scheme
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::paper_arm;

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
            Scheme::Oracle,
            arm,
            Gains::diag([100.0; 2], [20.0; 2]),
            Singularity::default(),
            0.01,
            0.0,
            None,
        );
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
        };
        let gains = Gains::diag([100.0; 2], [20.0; 2]);
        let make = |scheme| {
            CartesianController::new(
                scheme,
                arm,
                gains,
                Singularity::default(),
                0.01,
                0.0,
                Some(cfg.clone()),
            )
        };
        let base = make(Scheme::Ct).control(&s, &des);
        for scheme in Scheme::NN {
            let mut c = make(scheme);
            let w = c.nn.as_mut().unwrap().net.weights_mut();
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
