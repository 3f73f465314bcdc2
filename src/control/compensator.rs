//! The online-trained network of one NN scheme: what it sees, how it trains (eqs. 22–24), and
//! which forward pass each training signal v belongs to. The robust learning laws it can apply
//! are in [`super::laws`].

pub use super::laws::RobustLaw;
use super::laws::{regressor_norm2, stable_gain, tight_bound};
use super::nn::{Activation, Mlp};
use super::step_law::StepState;
use crate::arm::{MatN, VecN};
use crate::error::{Error, Result};
use crate::trajectory::Desired;
use serde::{Deserialize, Serialize};

/// How the network's inputs are formed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum NnInputs {
    /// X_d, Ẋ_d, Ẍ_d.
    Desired,
    /// X_d(t), X_d(t − T), X_d(t − 2T), with T the control period.
    Delayed,
}

/// An affine map of the network's inputs, x' = (x − offset) ⊙ gain (for [`RobustLaw::input_scale`]).
#[derive(Clone, Debug, PartialEq)]
pub struct InputScale {
    /// Subtracted from each input.
    pub offset: Vec<f64>,
    /// Multiplying each input after the offset.
    pub gain: Vec<f64>,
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
    /// A factor on the effective step, after every law that changes η (1: none).
    pub step_scale: f64,
    /// ‖K_D‖₂ T of the loop the network sits in (the control period T times its largest
    /// derivative gain), for the tight bound of eq. (R3).
    pub loop_kd_t: f64,
    /// The control period T, in s, for the filter of eq. (A5).
    pub period_s: f64,
    /// Robust modifications of the update (none by default).
    pub robust: RobustLaw,
    /// The input map, when `robust.input_scale` is on.
    pub input_scale: Option<InputScale>,
}

/// The online-trained network of one scheme and the state of its training.
#[derive(Clone, Debug)]
pub struct Compensator<const N: usize> {
    net: Mlp,
    cfg: NnConfig,
    /// K'_P of scheme 4's gradient.
    pub(super) kp_train: MatN<N>,
    input: Vec<f64>,
    /// X_d(t − T), X_d(t − 2T) for delayed inputs.
    history: [VecN<N>; 2],
    pub(super) learning: bool,
    /// The inputs of the last `train_delay_periods + 1` instants, a ring indexed by instant.
    past_inputs: Vec<f64>,
    /// G of the same instants, the same ring: v measured now is paired with the G of the instant
    /// whose Φ it measures.
    past_g: Vec<MatN<N>>,
    /// G_true of the same instants, the same ring (eq. R3 and A2).
    past_g_true: Vec<MatN<N>>,
    /// g*(α, d) of eq. (R2), for [`RobustLaw::stable_step`].
    stable_gain: f64,
    /// The state of the step that follows the loop (eqs. A1–A5).
    law: StepState<N>,
    /// J's rows of one instant, then ξ's, for the exact gain and the filter of eq. (A5)
    /// (empty without them).
    xi_scratch: Vec<f64>,
    /// Instants seen so far.
    instants: usize,
}

impl<const N: usize> Compensator<N> {
    /// A fresh network for the scheme's compensator.
    ///
    /// # Errors
    /// [`Error::Input`] when the robust law's input-map flag and the map disagree, the map has
    /// the wrong length, or a layer is empty.
    pub fn new(cfg: NnConfig, kp: &MatN<N>) -> Result<Self> {
        let mut sizes = vec![3 * N];
        sizes.extend(&cfg.hidden);
        sizes.push(N);
        let past = 3 * N * (cfg.train_delay_periods + 1);
        // The flag and the map say one thing twice: a map whenever, and only when, the law is on,
        // with one offset and one gain per input (`zip` would silently drop the rest).
        if cfg.robust.input_scale != cfg.input_scale.is_some() {
            return Err(Error::input(format!(
                "robust.input_scale = {} and the input map must agree (a map whenever, and only when, the law is on)",
                cfg.robust.input_scale
            )));
        }
        if let Some(m) = &cfg.input_scale
            && !(m.offset.len() == 3 * N && m.gain.len() == 3 * N)
        {
            return Err(Error::input(format!(
                "an input map needs {} offsets and gains, got {} and {}",
                3 * N,
                m.offset.len(),
                m.gain.len()
            )));
        }
        let (cfg_alpha, cfg_delay) = (cfg.alpha, cfg.train_delay_periods);
        let net = Mlp::new(&sizes, cfg.activation, cfg.seed)?;
        let n_weights = net.weights().len();
        let r = cfg.robust;
        let law = StepState::new(
            r.tight_mu,
            r.filter_hz,
            cfg.period_s,
            n_weights,
            cfg_delay + 1,
        );
        Ok(Self {
            net,
            kp_train: kp * cfg.kp_train_factor,
            cfg,
            input: vec![0.0; 3 * N],
            history: [VecN::zeros(); 2],
            learning: true,
            past_inputs: vec![0.0; past],
            past_g: vec![MatN::zeros(); cfg_delay + 1],
            past_g_true: vec![MatN::zeros(); cfg_delay + 1],
            stable_gain: stable_gain(cfg_alpha, cfg_delay),
            // J's rows (for the exact gain or the filter), then ξ's (for the filter).
            xi_scratch: vec![
                0.0;
                N * n_weights
                    * (usize::from(r.tight_exact || r.filter_hz > 0.0)
                        + usize::from(r.filter_hz > 0.0))
            ],
            law,
            instants: 0,
        })
    }

    /// True when a law of this compensator reads the loop's own G (eq. R3).
    pub fn needs_loop_factor(&self) -> bool {
        let r = &self.cfg.robust;
        r.stable_step > 0.0 || r.follows_the_loop()
    }

    /// The network.
    pub fn net(&self) -> &Mlp {
        &self.net
    }

    /// The network, to set its weights (tests, or loading a trained network).
    pub fn net_mut(&mut self) -> &mut Mlp {
        &mut self.net
    }

    /// ‖G_trainᵀ G_true‖₂ for the G pair (training, loop) of a pass.
    fn g_product(g: &MatN<N>, g_true: &MatN<N>) -> f64 {
        // From the N × N Gram matrix (N ≤ 4 links fit the stack buffer).
        let m = g.transpose() * g_true;
        let gram = m.transpose() * m;
        let (mut work, mut eig) = ([0.0; 16], [0.0; 4]);
        for (i, x) in gram.iter().enumerate() {
            work[i] = *x;
        }
        super::dense::sym_eigenvalues(&mut work[..N * N], N, &mut eig);
        eig[N - 1].max(0.0).sqrt()
    }

    /// λ̂ of eq. (R3) at the pass the net holds, for the G pair (training, loop) of that pass.
    fn tight_bound(&self, g: &MatN<N>, g_true: &MatN<N>) -> f64 {
        let g_product = Self::g_product(g, g_true);
        tight_bound(self.cfg.loop_kd_t, g_product, self.net.jacobian_bound())
    }

    /// The gain `stable_step` divides by: eq. (R3)'s λ̂, and at least the same product with every
    /// layer's inputs counted unscaled (eq. R1's Σ_l(‖x_l‖² + 1)). λ̂ is the gain at the weights the
    /// net holds; while the output weights are near zero (the first instants), it leaves out the
    /// hidden layer's share, which the first capped steps themselves then create (‖W_out‖ from 0
    /// to ~10 in one step saturates the sigmoid units for the rest of the run: measured on the
    /// paper scenario over 2 s, u at η = 1000 with `stable_step = 0.5`: 0.56 m late error without
    /// the floor, 0.35 mm with it). The unscaled count bounds that share while ‖W_out‖ ≤ 1/s_max.
    fn stable_bound(&self, g: &MatN<N>, g_true: &MatN<N>) -> f64 {
        let g_product = Self::g_product(g, g_true);
        let kd_t = self.cfg.loop_kd_t;
        tight_bound(kd_t, g_product, self.net.jacobian_bound()).max(tight_bound(
            kd_t,
            g_product,
            self.net.layer_input_norm2(),
        ))
    }

    /// The gain of the update in the loop at the pass whose Jacobian rows are `j_rows`
    /// (N × n_w): ‖G_true J Jᵀ G_trainᵀ‖₂ times (1 + K_D T), eq. (R3) with the exact
    /// instantaneous gain in place of its bound.
    fn exact_gain(&self, j_rows: &[f64], g: &MatN<N>, g_true: &MatN<N>) -> f64 {
        let n_w = self.net.weights().len();
        let jj = MatN::<N>::from_fn(|a, b| {
            let (ra, rb) = (
                &j_rows[a * n_w..(a + 1) * n_w],
                &j_rows[b * n_w..(b + 1) * n_w],
            );
            ra.iter().zip(rb).map(|(x, y)| x * y).sum()
        });
        let m = g_true * jj * g.transpose();
        let gram = m.transpose() * m;
        let (mut work, mut eig) = ([0.0; 16], [0.0; 4]);
        for (i, x) in gram.iter().enumerate() {
            work[i] = *x;
        }
        super::dense::sym_eigenvalues(&mut work[..N * N], N, &mut eig);
        (1.0 + self.cfg.loop_kd_t) * eig[N - 1].max(0.0).sqrt()
    }

    /// The weight update of eq. (24), descent, with the robust modifications that are on; `g`
    /// and `g_true` are the G pair (training, loop) of the pass v measures.
    fn update(&mut self, v_norm: f64, g: &MatN<N>, g_true: &MatN<N>) {
        let r = &self.cfg.robust;
        let scale = self.cfg.step_scale;
        if r.is_plain() {
            self.net.update(self.cfg.eta * scale, self.cfg.alpha); // eq. (24)
            return;
        }
        // Dead-zone: below the noise floor, v measures noise, not Φ.
        if v_norm < r.dead_zone_mps2 {
            return;
        }
        let net = &self.net;
        let eta = r.step_size(
            self.cfg.eta,
            || net.gradient_norm2(),
            || regressor_norm2(g.norm_squared(), net.layer_input_norm2()), // eq. (R1)
            || self.stable_bound(g, g_true),                               // eq. (R3)
            self.stable_gain,
        ) * scale;
        // σ- and e-modification: leakage σ + κ‖v‖.
        let leak = r.sigma + r.e_mod * v_norm;
        self.net.update_with_leakage(eta, self.cfg.alpha, leak);
        if let Some(max) = r.max_weight_norm {
            self.net.project(max);
        }
    }

    /// Eqs. (A1)–(A5): train the pass the net holds (that of instant k − 1 − d, whose Φ was
    /// `phi_then`) on v, with the G pair of that instant.
    fn follow_the_loop(&mut self, v: &VecN<N>, g: &MatN<N>, g_true: &MatN<N>, phi_then: &VecN<N>) {
        let r = self.cfg.robust;
        // eq. (A2): what v would have been had the current weights acted.
        let v_hat = if r.augmented_error {
            let phi_now = VecN::<N>::from_column_slice(self.net.outputs_of_last_forward());
            v - g_true * (phi_now - phi_then)
        } else {
            *v
        };
        let n_w = self.net.weights().len();
        let mut rows = std::mem::take(&mut self.xi_scratch);
        if !rows.is_empty() {
            // The rows of J = ∂Φ/∂w at the pass, one backward pass per output.
            for n in 0..N {
                let e = VecN::<N>::from_fn(|i, _| f64::from(i == n));
                self.net.backward(e.as_slice());
                rows[n * n_w..(n + 1) * n_w].copy_from_slice(self.net.gradient());
            }
        }
        let lambda = if r.tight_exact {
            self.exact_gain(&rows[..N * n_w], g, g_true) // eq. (R3), the gain itself
        } else {
            self.tight_bound(g, g_true) // eq. (R3)
        };
        if self.law.filters() {
            // eq. (A5): ξ = G_train J row by row, ξ and v̂ filtered, then the gradient −(Hξ)ᵀ(Hv̂).
            let (j_rows, xi) = rows.split_at_mut(N * n_w);
            for n in 0..N {
                for w in 0..n_w {
                    xi[n * n_w + w] = (0..N).map(|m| g[(n, m)] * j_rows[m * n_w + w]).sum();
                }
            }
            self.law.filter(&v_hat, xi);
            let grad = self.net.gradient_mut();
            for (j, gj) in grad.iter_mut().enumerate() {
                *gj = -(0..N)
                    .map(|n| self.law.xi_f[n * n_w + j] * self.law.v_f[n])
                    .sum::<f64>();
            }
        } else {
            self.net.backward((-(g.transpose() * v_hat)).as_slice());
        }
        self.xi_scratch = rows;
        let mut eta = self.cfg.eta * self.law.mu / (r.tight_c + lambda) * self.cfg.step_scale;
        if !eta.is_finite() {
            eta = 0.0;
        }
        // eq. (A4) as a leak: Δw = −η(∂I/∂w + (σ/η) w) = η ξᵀv̂ − σ w.
        let sigma = r
            .switching_sigma
            .map_or(0.0, |s| s.at(self.net.weight_norm()));
        let leak = if eta > 0.0 { sigma / eta } else { 0.0 };
        self.net.update_with_leakage(eta, self.cfg.alpha, leak);
        if let Some(max) = r.max_weight_norm {
            self.net.project(max);
        }
        if let Some(vss) = &r.vss {
            self.law.next_mu(vss, r.tight_mu, &v_hat); // eq. (A3)
        }
    }

    /// Train on v (which measures the previous Φ), then produce Φ for this instant.
    pub(super) fn step(
        &mut self,
        v: Option<&VecN<N>>,
        g_now: MatN<N>,
        g_true_now: MatN<N>,
        des: &Desired<N>,
        saturated: bool,
    ) -> VecN<N> {
        let first = self.instants == 0;
        if first {
            self.history = [des.x, des.x];
        }
        let paused = saturated && self.cfg.pause_when_saturated;
        let d = self.cfg.train_delay_periods;
        let n_in = 3 * N;
        // The ring slots of this instant hold, until overwritten below, the input and the G of
        // instant k − 1 − d: the ones whose Φ acted over the last period when the actuation lags
        // d periods (with d = 0, the previous instant's).
        let at = self.instants % (d + 1);
        let slot = at * n_in;
        let acted_known = self.instants > d;
        if let (Some(v), true, false, true) = (v, self.learning, paused, acted_known) {
            let (g, g_true) = (self.past_g[at], self.past_g_true[at]);
            // I = ½ vᵀv with v = d − GΦ, so ∂I/∂Φ = −Gᵀv (eqs. 22–23). Without delay the net still
            // holds the forward pass of the previous instant, whose Φ this v measures; with a
            // delay of d periods the pass of instant k − 1 − d is redone first.
            if d > 0 {
                let acted = &self.past_inputs[slot..slot + n_in];
                self.net.forward(acted);
            }
            if self.cfg.robust.follows_the_loop() {
                let phi_then = self.law.past_phi[at];
                self.follow_the_loop(v, &g, &g_true, &phi_then);
            } else {
                let d_i_d_phi = -(g.transpose() * v);
                self.net.backward(d_i_d_phi.as_slice());
                self.update(v.norm(), &g, &g_true);
            }
        }
        self.past_g[at] = g_now;
        self.past_g_true[at] = g_true_now;
        let parts = match self.cfg.inputs {
            NnInputs::Desired => [des.x, des.xd, des.xdd],
            NnInputs::Delayed => [des.x, self.history[0], self.history[1]],
        };
        self.history = [des.x, self.history[0]];
        for (k, p) in parts.iter().enumerate() {
            self.input[k * N..(k + 1) * N].copy_from_slice(p.as_slice());
        }
        if let Some(sc) = &self.cfg.input_scale {
            for ((x, o), g) in self.input.iter_mut().zip(&sc.offset).zip(&sc.gain) {
                *x = (*x - o) * g;
            }
        }
        self.past_inputs[slot..slot + n_in].copy_from_slice(&self.input);
        self.instants += 1;
        let phi = VecN::from_column_slice(self.net.forward(&self.input));
        self.law.past_phi[at] = phi;
        phi
    }
}

#[cfg(test)]
#[path = "compensator_tests.rs"]
mod tests;
