//! The online-trained network of one NN scheme: what it sees, how it trains (eqs. 22–24), and
//! which forward pass each training signal v belongs to. The robust learning laws it can apply
//! are in [`super::laws`].

pub use super::laws::RobustLaw;
use super::laws::{regressor_norm2, stable_gain};
use super::nn::{Activation, Mlp};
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
    /// g*(α, d) of eq. (R2), for [`RobustLaw::stable_step`].
    stable_gain: f64,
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
        Ok(Self {
            net: Mlp::new(&sizes, cfg.activation, cfg.seed)?,
            kp_train: kp * cfg.kp_train_factor,
            cfg,
            input: vec![0.0; 3 * N],
            history: [VecN::zeros(); 2],
            learning: true,
            past_inputs: vec![0.0; past],
            past_g: vec![MatN::zeros(); cfg_delay + 1],
            stable_gain: stable_gain(cfg_alpha, cfg_delay),
            instants: 0,
        })
    }

    /// The network.
    pub fn net(&self) -> &Mlp {
        &self.net
    }

    /// The network, to set its weights (tests, or loading a trained network).
    pub fn net_mut(&mut self) -> &mut Mlp {
        &mut self.net
    }

    /// The weight update of eq. (24), descent, with the robust modifications that are on;
    /// `g_norm2` is ‖G‖²_F of the G paired with v.
    fn update(&mut self, v_norm: f64, g_norm2: f64) {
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
            || regressor_norm2(g_norm2, net.layer_input_norm2()), // eq. (R1)
            self.stable_gain,
        ) * scale;
        // σ- and e-modification: leakage σ + κ‖v‖.
        let leak = r.sigma + r.e_mod * v_norm;
        self.net.update_with_leakage(eta, self.cfg.alpha, leak);
        if let Some(max) = r.max_weight_norm {
            self.net.project(max);
        }
    }

    /// Train on v (which measures the previous Φ), then produce Φ for this instant.
    pub(super) fn step(
        &mut self,
        v: Option<&VecN<N>>,
        g_now: MatN<N>,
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
            let g = self.past_g[at];
            // I = ½ vᵀv with v = d − GΦ, so ∂I/∂Φ = −Gᵀv (eqs. 22–23). Without delay the net still
            // holds the forward pass of the previous instant, whose Φ this v measures; with a
            // delay of d periods the pass of instant k − 1 − d is redone first.
            if d > 0 {
                let acted = &self.past_inputs[slot..slot + n_in];
                self.net.forward(acted);
            }
            let d_i_d_phi = -(g.transpose() * v);
            self.net.backward(d_i_d_phi.as_slice());
            self.update(v.norm(), g.norm_squared());
        }
        self.past_g[at] = g_now;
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
        VecN::from_column_slice(self.net.forward(&self.input))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::nn::Activation;

    /// A compensator with these robust laws, no momentum unless given, η = 0.1.
    fn comp(robust: RobustLaw, alpha: f64) -> Compensator<2> {
        let cfg = NnConfig {
            hidden: vec![8],
            activation: Activation::Sigmoid,
            eta: 0.1,
            alpha,
            kp_train_factor: 1.0,
            inputs: NnInputs::Desired,
            seed: 3,
            pause_when_saturated: true,
            train_delay_periods: 0,
            step_scale: 1.0,
            robust,
            input_scale: None,
        };
        let mut c = Compensator::new(cfg, &MatN::identity()).unwrap();
        // Non-zero output weights, so every law has something to act on.
        for (i, w) in c.net_mut().weights_mut().iter_mut().enumerate() {
            *w += 0.05 * ((i % 7) as f64 - 3.0);
        }
        c
    }

    fn des(t: f64) -> Desired<2> {
        Desired {
            x: VecN::<2>::new(1.2 + 0.1 * t.sin(), 1.1),
            xd: VecN::<2>::new(0.1 * t.cos(), 0.0),
            xdd: VecN::<2>::new(-0.1 * t.sin(), 0.0),
        }
    }

    /// Instant k with training signal v (the first instant only primes the net).
    fn step(c: &mut Compensator<2>, k: usize, v: VecN<2>) {
        c.step(Some(&v), MatN::identity(), &des(k as f64 * 0.01), false);
    }

    #[test]
    fn with_v_zero_sigma_leakage_decays_the_weights_at_the_predicted_rate() {
        let sigma = 0.5;
        let mut c = comp(
            RobustLaw {
                sigma,
                ..RobustLaw::default()
            },
            0.0,
        );
        step(&mut c, 0, VecN::zeros());
        let w0 = c.net().weights().to_vec();
        for k in 1..=50 {
            step(&mut c, k, VecN::zeros());
        }
        // v = 0 makes ∂I/∂w = 0, so w_k = (1 − ησ)^k w_0 exactly (up to roundoff).
        let factor = (1.0f64 - 0.1 * sigma).powi(50);
        for (w, w0) in c.net().weights().iter().zip(&w0) {
            assert!(
                (w - factor * w0).abs() <= 1e-12 * w0.abs().max(1.0),
                "{w} vs {}",
                factor * w0
            );
        }
        // With momentum α the decay follows w_{k+1} = w_k − ηλ w_k + α(w_k − w_{k−1}).
        let mut c = comp(
            RobustLaw {
                sigma,
                ..RobustLaw::default()
            },
            0.9,
        );
        step(&mut c, 0, VecN::zeros());
        let (mut prev, mut now) = (c.net().weights()[0], c.net().weights()[0]);
        for k in 1..=50 {
            step(&mut c, k, VecN::zeros());
            let next = now - 0.1 * sigma * now + 0.9 * (now - prev);
            (prev, now) = (now, next);
        }
        assert!(
            (c.net().weights()[0] - now).abs() < 1e-12,
            "{} vs {now}",
            c.net().weights()[0]
        );
    }

    #[test]
    fn e_modification_leaks_in_proportion_to_v_and_not_at_all_when_v_is_zero() {
        let mut c = comp(
            RobustLaw {
                e_mod: 2.0,
                ..RobustLaw::default()
            },
            0.0,
        );
        step(&mut c, 0, VecN::zeros());
        let w0 = c.net().weights().to_vec();
        for k in 1..=20 {
            step(&mut c, k, VecN::zeros());
        }
        assert_eq!(c.net().weights(), &w0[..], "leakage with ‖v‖ = 0");
        // The leakage is κ‖v‖: against plain descent with the same v, the difference after one
        // step is −η κ ‖v‖ w.
        let v = VecN::<2>::new(0.3, -0.4); // ‖v‖ = 0.5
        let mut plain = comp(RobustLaw::default(), 0.0);
        let mut emod = comp(
            RobustLaw {
                e_mod: 2.0,
                ..RobustLaw::default()
            },
            0.0,
        );
        for c in [&mut plain, &mut emod] {
            step(c, 0, VecN::zeros());
        }
        let w = emod.net().weights().to_vec();
        step(&mut plain, 1, v);
        step(&mut emod, 1, v);
        for ((e, p), w) in emod
            .net()
            .weights()
            .iter()
            .zip(plain.net().weights())
            .zip(&w)
        {
            assert!((e - p - (-0.1 * 2.0 * 0.5 * w)).abs() < 1e-14);
        }
    }

    #[test]
    fn projection_never_lets_the_weights_past_their_bound() {
        let max = 3.0;
        let mut c = comp(
            RobustLaw {
                max_weight_norm: Some(max),
                ..RobustLaw::default()
            },
            0.9,
        );
        let mut hit = false;
        for k in 0..400 {
            // Large, changing signals that plain descent would ride far past the bound.
            let v = VecN::<2>::new(50.0 * (k as f64 * 0.37).sin(), 80.0);
            step(&mut c, k, v);
            let n = c.net().weight_norm();
            assert!(n <= max * (1.0 + 1e-12), "‖w‖ = {n} at k = {k}");
            hit |= n > 0.999 * max;
        }
        assert!(
            hit,
            "the bound was never reached, so the test tested nothing"
        );
    }

    #[test]
    fn below_the_dead_zone_nothing_changes_and_above_it_learning_goes_on() {
        let mut c = comp(
            RobustLaw {
                dead_zone_mps2: 0.1,
                ..RobustLaw::default()
            },
            0.9,
        );
        step(&mut c, 0, VecN::zeros());
        let w0 = c.net().weights().to_vec();
        for k in 1..50 {
            step(&mut c, k, VecN::<2>::new(0.06, -0.07)); // ‖v‖ ≈ 0.092 < 0.1
        }
        assert_eq!(c.net().weights(), &w0[..]);
        step(&mut c, 50, VecN::<2>::new(0.2, 0.0));
        assert_ne!(c.net().weights(), &w0[..]);
    }

    /// ‖a − b‖₂.
    fn dist(a: &[f64], b: &[f64]) -> f64 {
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).powi(2))
            .sum::<f64>()
            .sqrt()
    }

    /// The weight change of one training step: prime with `g0` on inputs scaled by `input`, then
    /// train on v.
    fn one_step(c: &mut Compensator<2>, g0: MatN<2>, input: f64, v: VecN<2>) -> Vec<f64> {
        let mut d = des(0.0);
        d.x *= input;
        d.xd *= input;
        d.xdd *= input;
        c.step(None, g0, &d, false);
        let before = c.net().weights().to_vec();
        c.step(Some(&v), MatN::identity(), &des(0.01), false);
        c.net()
            .weights()
            .iter()
            .zip(&before)
            .map(|(a, b)| a - b)
            .collect()
    }

    #[test]
    fn the_clipped_step_is_bounded_whatever_the_size_of_the_signal_and_shrinks_for_large_ones() {
        let mu = 4.0;
        let law = RobustLaw {
            clip_mu: mu,
            ..RobustLaw::default()
        };
        // Without momentum ‖Δw‖ = η‖g‖/(1 + μ‖g‖²) ≤ η/(2√μ) = 0.025, for v of any size.
        let mut per_v = Vec::new();
        for scale in [1e-3, 1.0, 1e3, 1e6, 1e9] {
            let v = VecN::<2>::new(scale, -scale);
            let dw = one_step(&mut comp(law, 0.0), MatN::identity(), 1.0, v);
            let n = dist(&dw, &vec![0.0; dw.len()]);
            assert!(
                n <= 0.1 / (2.0 * mu.sqrt()) * (1.0 + 1e-12),
                "scale {scale}: {n}"
            );
            assert!(n > 0.0);
            per_v.push(n / v.norm());
        }
        // It is not the literature's normalisation: the step per unit of error falls as the
        // error grows (by more than 10⁶ from ‖v‖ = 1 to 10⁹).
        assert!(per_v[4] < 1e-6 * per_v[1], "{per_v:?}");
    }

    /// C = max_l c_l of eq. (R1) for the 6-8-2 sigmoid net: max(1, ‖W_out‖_F / 4).
    fn c_bound(c: &Compensator<2>) -> f64 {
        let w = c.net().weights();
        let out = &w[8 * 7..];
        let norm = out.iter().map(|x| x * x).sum::<f64>().sqrt();
        (0.25 * norm).max(1.0)
    }

    #[test]
    fn the_normalised_step_is_proportional_to_v_and_bounded_by_it_for_any_input_and_g() {
        let (eta, mu) = (0.1, 4.0);
        let law = RobustLaw {
            regressor_mu: mu,
            ..RobustLaw::default()
        };
        let v = VecN::<2>::new(0.3, -0.4);
        for input in [1e-3, 1.0, 1e3, 1e6, 1e9] {
            for gs in [1e-3, 1.0, 1e3, 1e6] {
                let g = MatN::<2>::new(gs, 0.3 * gs, -0.2 * gs, 0.7 * gs);
                let c0 = comp(law, 0.0);
                let bound = eta * c_bound(&c0) / (2.0 * mu.sqrt());
                let dw = one_step(&mut c0.clone(), g, input, v);
                let n = dist(&dw, &vec![0.0; dw.len()]);
                // ‖Δw‖ ≤ η‖v‖C/(2√μ), whatever the size of the inputs and of G...
                assert!(
                    n <= bound * v.norm() * (1.0 + 1e-12) && n > 0.0,
                    "input {input}, G {gs}: ‖Δw‖ = {n}, bound {}",
                    bound * v.norm()
                );
                // ...and the step is linear in v: 1000 v gives 1000 Δw (the normaliser holds no v),
                // to the roundoff of w + Δw − w with |w| < 1 (about 1e-16 absolute, then × 1000).
                let big = one_step(&mut c0.clone(), g, input, v * 1e3);
                for (b, d) in big.iter().zip(&dw) {
                    assert!(
                        (b - 1e3 * d).abs() <= 1e-9 * (1e3 * d).abs() + 1e-12,
                        "input {input}, G {gs}: {b} vs 1000 × {d}"
                    );
                }
            }
        }
    }

    #[test]
    fn with_momentum_the_normalised_step_stays_under_its_geometric_bound() {
        let (eta, mu, alpha) = (0.1, 4.0, 0.9);
        let mut c = comp(
            RobustLaw {
                regressor_mu: mu,
                ..RobustLaw::default()
            },
            alpha,
        );
        // Signals up to ‖v‖ = V on inputs from 1e-2 to 1e4: ‖Δw(t)‖ ≤ η V C/(2√μ(1 − α)).
        let big_v = 50.0;
        let (mut c_max, mut worst) = (c_bound(&c), 0.0f64);
        let mut prev = c.net().weights().to_vec();
        for k in 0..300 {
            let mut d = des(k as f64 * 0.01);
            d.x *= 10f64.powi(k % 7 - 2);
            let v = VecN::<2>::new(big_v * (k as f64 * 0.37).sin(), 0.6 * big_v);
            c.step(
                Some(&v.cap_magnitude(big_v)),
                MatN::identity() * 0.1,
                &d,
                false,
            );
            let w = c.net().weights().to_vec();
            c_max = c_max.max(c_bound(&c));
            worst = worst.max(dist(&w, &prev) / c_max);
            prev = w;
        }
        let bound = eta * big_v / (2.0 * mu.sqrt() * (1.0 - alpha));
        assert!(worst <= bound, "‖Δw‖/C = {worst} > {bound}");
        // The momentum matters: the steps do add up beyond the momentum-free bound.
        assert!(worst > eta * big_v / (2.0 * mu.sqrt()), "{worst}");
    }

    #[test]
    fn the_stability_bound_caps_the_step_at_its_share_of_g_star_over_the_regressor_norm() {
        let law = RobustLaw {
            stable_step: 0.5,
            ..RobustLaw::default()
        };
        let g = MatN::<2>::new(2.0, 0.5, -0.3, 1.5);
        let v = VecN::<2>::new(0.3, -0.4);
        let mut capped = comp(law, 0.9);
        capped.cfg.eta = 1e3; // far above the bound
        // The regressor norm of the pass that v will train: the one primed with g.
        let mut probe = capped.clone();
        probe.step(None, g, &des(0.0), false);
        let ns2 = g.norm_squared() * probe.net().layer_input_norm2();
        let eta_max = 0.5 * stable_gain(0.9, 0) / ns2;
        let dw = one_step(&mut capped, g, 1.0, v);
        let mut plain = comp(RobustLaw::default(), 0.9);
        plain.cfg.eta = eta_max;
        let want = one_step(&mut plain, g, 1.0, v);
        assert!(dist(&dw, &want) <= 1e-12 * dist(&want, &vec![0.0; want.len()]));
        // Below the bound η is left alone.
        let mut slow = comp(law, 0.9);
        slow.cfg.eta = 0.5 * eta_max;
        let mut plain = comp(RobustLaw::default(), 0.9);
        plain.cfg.eta = 0.5 * eta_max;
        assert_eq!(
            one_step(&mut slow, g, 1.0, v),
            one_step(&mut plain, g, 1.0, v)
        );
    }

    #[test]
    fn the_step_scale_multiplies_the_effective_step_after_the_cap() {
        let g = MatN::<2>::new(2.0, 0.5, -0.3, 1.5);
        let v = VecN::<2>::new(0.3, -0.4);
        let capped = |scale: f64| {
            let mut c = comp(
                RobustLaw {
                    stable_step: 0.5,
                    ..RobustLaw::default()
                },
                0.0,
            );
            c.cfg.eta = 1e3; // far above the cap, so η itself no longer matters
            c.cfg.step_scale = scale;
            one_step(&mut c, g, 1.0, v)
        };
        let (one, three) = (capped(1.0), capped(3.0));
        // The cap binds at both: without momentum one step is exactly linear in the step.
        for (a, b) in three.iter().zip(&one) {
            // To the roundoff of w + Δw − w (|w| < 1).
            assert!(
                (a - 3.0 * b).abs() <= 1e-9 * b.abs() + 1e-15,
                "{a} vs 3 × {b}"
            );
        }
        // Plain descent: a scale of k is a rate of kη, bit for bit.
        let mut scaled = comp(RobustLaw::default(), 0.9);
        scaled.cfg.step_scale = 4.0;
        let mut plain = comp(RobustLaw::default(), 0.9);
        plain.cfg.eta = 0.4;
        assert_eq!(
            one_step(&mut scaled, g, 1.0, v),
            one_step(&mut plain, g, 1.0, v)
        );
    }

    #[test]
    fn with_a_training_delay_v_is_paired_with_the_g_of_the_instant_it_measures() {
        // d = 1: v at instant 2 measures the Φ of instant 0, so it trains with G₀ (2I), not
        // G₁ (5I): a run whose G is 2I throughout ends with the same weights.
        let with_delay = || {
            let mut c = comp(RobustLaw::default(), 0.9);
            c.cfg.train_delay_periods = 1;
            c.past_inputs = vec![0.0; 12];
            c.past_g = vec![MatN::zeros(); 2];
            c
        };
        let v = VecN::<2>::new(0.3, -0.4);
        let (mut a, mut b) = (with_delay(), with_delay());
        for (k, g) in [(0, 2.0), (1, 5.0), (2, 7.0)] {
            a.step(Some(&v), MatN::identity() * g, &des(k as f64 * 0.01), false);
            b.step(
                Some(&v),
                MatN::identity() * 2.0,
                &des(k as f64 * 0.01),
                false,
            );
        }
        assert_eq!(a.net().weights(), b.net().weights());
        let fresh = with_delay();
        assert_ne!(
            a.net().weights(),
            fresh.net().weights(),
            "no training happened"
        );
    }
}
