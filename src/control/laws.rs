//! The robust learning laws of the NN schemes' weight update (eq. 24): what each modifies, the
//! regressor norm of the normalised law (eq. R1), the discrete-time stability bound (eq. R2) and
//! the tight bound on the loop's gain (eq. R3). [`super::compensator::Compensator`] applies them;
//! the state of the law that follows the loop (its variable step and filters) is in
//! [`super::step_law`].

use serde::{Deserialize, Serialize};

/// Robust modifications of the weight update, each from the adaptive-control literature and
/// each off by default, so that the default is the paper's plain momentum descent (eq. 24).
/// They combine; every one keeps the descent direction of eq. (24) where it is inactive.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobustLaw {
    /// Scale every network input to [−1, 1] by the known bounds of the desired path (the
    /// trajectory's sampled range), so that η means the same whatever the path's units and
    /// size: x' = (x − c)/r.
    #[serde(default)]
    pub input_scale: bool,
    /// Gradient clipping, in its smooth form: η is replaced by η / (1 + μ‖∂I/∂w‖²), so that
    /// without momentum ‖Δw‖ = η‖g‖/(1 + μ‖g‖²) ≤ η/(2√μ) however large the gradient g, and with
    /// momentum α, ‖Δw‖ ≤ η/(2√μ(1 − α)) (0: off). The gradient holds v, so the step peaks at
    /// ‖g‖ = 1/√μ and then *shrinks* as the error grows: this is not the normalisation of the
    /// adaptive-control literature (that is [`RobustLaw::regressor_mu`]).
    #[serde(default)]
    pub clip_mu: f64,
    /// The normalised adaptive law of the literature (Ioannou & Sun, "Robust Adaptive Control",
    /// 1996, §4.3, the normalised gradient algorithm): η is replaced by η / m², with
    /// m² = 1 + μ n_s² and n_s² = ‖ξ‖² built from the regressor ξ, what multiplies the weight
    /// error in the linearised error equation v ≈ −ξ w̃, never from v itself (eq. (R1) below);
    /// so the step stays proportional to ‖v‖ for any input size (0: off).
    #[serde(default)]
    pub regressor_mu: f64,
    /// The discrete-time stability bound on the step (Widrow & Stearns 1985 for the LMS bound
    /// 0 < ηλ < 2; the heavy-ball and delayed forms by the root test of eq. (R2) below): η is
    /// replaced by min(η, s · g*(α, d) / λ̂), with s this fraction of the bound, λ̂ the tight bound
    /// of eq. (R3) on the loop's gain λ_max (the true G, the hidden layers' share, the K_D T of
    /// the loop; at least the same with every layer's inputs counted unscaled, eq. R1's sum, so
    /// that the first steps from W_out = 0, where λ̂ holds no hidden-layer share yet, stay
    /// bounded), d the training delay in control periods and g* the largest stable ηλ of the
    /// linearised update (0: off). s may exceed 1: λ̂ bounds λ_max from above (a spectral norm
    /// per layer, the activation's largest slope at every unit, ‖·‖ of a product by the product
    /// of norms), so the true edge lies at or above s = 1, and the margins measure where.
    #[serde(default)]
    pub stable_step: f64,
    /// σ-modification (Ioannou & Kokotović 1983): leakage toward zero,
    /// Δw = −η(∂I/∂w + σ w) + αΔw(t−1) (0: off).
    #[serde(default)]
    pub sigma: f64,
    /// e-modification (Narendra & Annaswamy 1987; Lewis et al. 1996): leakage in proportion to
    /// the error, Δw = −η(∂I/∂w + κ‖v‖ w) + αΔw(t−1), which vanishes as tracking converges
    /// (0: off).
    #[serde(default)]
    pub e_mod: f64,
    /// Projection onto the ball ‖w‖₂ ≤ this after every update (∞ or absent: off).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_weight_norm: Option<f64>,
    /// Dead-zone (Peterson & Narendra 1982): no update while ‖v‖ is below this noise floor, in
    /// m/s² (0: off).
    #[serde(default)]
    pub dead_zone_mps2: f64,
    /// The step that follows the loop (issue 31's "Law A"; [`super::step_law`]): μ of
    /// Δw = η μ_k ξᵀv̂ / (c + λ̂_k) − σ_k w, eq. (A1), with λ̂ the tight bound of eq. (R3); with
    /// [`RobustLaw::vss`] the ceiling of μ_k, else μ_k = μ (0: off).
    #[serde(default)]
    pub tight_mu: f64,
    /// λ̂ of eq. (A1) as the gain itself, ‖G_true J Jᵀ G_trainᵀ‖₂ (1 + K_D T) with J = ∂Φ/∂w at
    /// the pass (N backward passes), instead of eq. (R3)'s bound on it: the bound takes the
    /// activation's largest slope at every hidden unit, and saturated units have almost none, so
    /// it can overstate the gain 100-fold once the output weights are large.
    #[serde(default)]
    pub tight_exact: bool,
    /// c of eq. (A1), in the units of λ̂, which keeps the step finite where λ̂ vanishes.
    #[serde(default = "default_tight_c")]
    pub tight_c: f64,
    /// The delay-corrected error of eq. (A2): v̂ = v − G_true(Φ(w_k; x_{k−1−d}) − Φ_{k−1−d}) for
    /// the `train_delay_periods` d, what v would have been had the current weights acted.
    #[serde(default)]
    pub augmented_error: bool,
    /// The same first-order low-pass H(z) on v̂ and on the regressor ξ, in Hz (0: none): the
    /// swapping lemma keeps the filtered pair a linear regression of the same weights.
    #[serde(default)]
    pub filter_hz: f64,
    /// The variable step of Aboulnasr & Mayyas (eq. A3); absent: μ fixed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vss: Option<VariableStep>,
    /// Switching σ-modification of Ioannou & Tsakalis (eq. A4); absent: none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub switching_sigma: Option<SwitchingSigma>,
}

fn default_tight_c() -> f64 {
    1e-6
}

/// The variable step of Aboulnasr & Mayyas (IEEE Trans. Signal Processing 45(3), 631–639, 1997),
/// eq. (A3): p_k = β p_{k−1} + (1 − β) v̂_kᵀ v̂_{k−1}, μ_{k+1} = clip(a μ_k + γ ρ_k², μ_min, μ),
/// with ρ_k = p_k / r_k the correlation normalised by r_k = β r_{k−1} + (1 − β)‖v̂_k‖‖v̂_{k−1}‖
/// (armlab's change: unit-free, so that one γ serves schemes whose v̂ differ 10⁴ in scale).
/// White noise leaves ρ near 0, and μ decays toward μ_min; an error still correlated from one
/// period to the next (something left to learn) keeps μ high.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariableStep {
    /// a, the step's memory per period, in (0, 1).
    pub a: f64,
    /// β, the correlation's memory per period, in [0, 1).
    pub beta: f64,
    /// γ, how fast correlation raises the step.
    pub gamma: f64,
    /// μ_min, the floor of the step.
    pub mu_min: f64,
}

/// Switching σ-modification (Ioannou & Tsakalis, IEEE TAC 31(11), 1986), eq. (A4): no leakage
/// while ‖w‖ ≤ M₀, σ₀(‖w‖/M₀ − 1) up to 2M₀, σ₀ beyond: the weights the law needs inside the
/// ball are never pulled toward zero, and drift outside it is.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SwitchingSigma {
    /// M₀, the norm below which nothing leaks.
    pub m0: f64,
    /// σ₀, the leakage per period beyond 2M₀.
    pub sigma0: f64,
}

impl SwitchingSigma {
    /// σ_k for weights of norm `w_norm`, eq. (A4).
    pub fn at(&self, w_norm: f64) -> f64 {
        if w_norm <= self.m0 {
            0.0
        } else if w_norm <= 2.0 * self.m0 {
            self.sigma0 * (w_norm / self.m0 - 1.0)
        } else {
            self.sigma0
        }
    }
}

impl Default for RobustLaw {
    fn default() -> Self {
        Self {
            input_scale: false,
            clip_mu: 0.0,
            regressor_mu: 0.0,
            stable_step: 0.0,
            sigma: 0.0,
            e_mod: 0.0,
            max_weight_norm: None,
            dead_zone_mps2: 0.0,
            tight_mu: 0.0,
            tight_exact: false,
            tight_c: default_tight_c(),
            augmented_error: false,
            filter_hz: 0.0,
            vss: None,
            switching_sigma: None,
        }
    }
}

impl RobustLaw {
    /// True when no modification is on: the paper's plain update.
    pub fn is_plain(&self) -> bool {
        *self == Self::default()
    }

    /// True when the step follows the loop (eq. A1: [`RobustLaw::tight_mu`] on).
    pub fn follows_the_loop(&self) -> bool {
        self.tight_mu > 0.0
    }

    /// The step η of eq. (24) under the laws that change it: gradient clipping,
    /// η / (1 + μ‖g‖²) with `grad_norm2` = ‖∂I/∂w‖²; the normalised law, η / m² with
    /// m² = 1 + μ n_s² and `regressor_norm2` = n_s² of eq. (R1); and the stability bound,
    /// min(η, s g*(α, d) / λ̂), with `tight_bound` = λ̂ of eq. (R3) and `stable_gain` = g*(α, d)
    /// of eq. (R2). The norms are computed only when a law needs them.
    pub fn step_size(
        &self,
        eta: f64,
        grad_norm2: impl FnOnce() -> f64,
        regressor_norm2: impl FnOnce() -> f64,
        tight_bound: impl FnOnce() -> f64,
        stable_gain: f64,
    ) -> f64 {
        let mut eta = eta;
        if self.clip_mu > 0.0 {
            eta /= 1.0 + self.clip_mu * grad_norm2();
        }
        if self.regressor_mu > 0.0 {
            eta /= 1.0 + self.regressor_mu * regressor_norm2();
        }
        // ηλ_max ≤ s g*(α, d), with λ_max ≤ λ̂ (eqs. R2, R3).
        if self.stable_step > 0.0 {
            let lambda = tight_bound();
            if lambda > 0.0 {
                eta = eta.min(self.stable_step * stable_gain / lambda);
            }
        }
        eta
    }
}

/// Eq. (R1), the regressor norm of the normalised law and of the stability bound.
///
/// The training signal is v = d − GΦ(w), and the ideal weights w* make it (nearly) vanish, so to
/// first order v ≈ −ξ w̃ with w̃ = w − w* and ξ = G ∂Φ/∂w the regressor (Ioannou & Sun 1996,
/// §4.3, the linear parametric model z = θ*ᵀφ with φ = −ξᵀ); the descent step is −η∂I/∂w = ηξᵀv.
/// For the linear output layer ξ is exact: the column of weight W_ij is G_{:,i} h̄_j, so
/// ‖ξ_out‖²_F = ‖G‖²_F ‖h̄‖² with h̄ the hidden outputs and the bias input 1. For the layers
/// below, ξ also holds the downstream weights and slopes; as the literature does for an MLP, n_s
/// counts each layer's inputs scaled by ‖G‖:
///
///   n_s² = ‖G‖²_F Σ_l (‖x_l‖² + 1),  x_l the inputs of layer l (the network's inputs first).
///
/// Then ‖Δw_l‖ ≤ η‖v‖ c_l ‖G‖‖x̄_l‖ / (1 + μ n_s²) ≤ η‖v‖ c_l / (2√μ), with c_out = 1 and
/// c_l = Π_{k>l} s_max ‖W_k‖_F (s_max the largest slope of the activation): the step is at most a
/// constant times ‖v‖ for inputs and G of any size. With momentum α the steps add up
/// geometrically: ‖Δw(t)‖ ≤ η sup‖v‖ max_l c_l / (2√μ (1 − α)).
pub fn regressor_norm2(g_norm2: f64, layer_inputs_norm2: f64) -> f64 {
    g_norm2 * layer_inputs_norm2
}

/// Eq. (R3), λ̂ = (1 + K_D T) · ‖G_trainᵀ G_true‖₂ · Σ_l (Π_{k>l} s_max²‖W_k‖₂²)(‖x_l‖² + 1): a
/// bound on the gain λ_max of the linearised update in the loop the network sits in.
///
/// The update is Δw = η ξ_trainᵀ v, and v answers a weight change δw as −ξ_true δw, with
/// ξ = G ∂Φ/∂w and G the gradient factor the training uses (G_train: K'_P for scheme 4) or the
/// one the loop has (G_true: K_P for scheme 4, whose Φ_x reaches the acceleration as K_P Φ_x); so
/// the gain is λ_max(ξ_trainᵀ ξ_true) ≤ ‖G_trainᵀ G_true‖₂ ‖∂Φ/∂w‖₂², not ‖G_train‖²: for scheme
/// 4 that is K'_P K_P, 100× its ‖K'_P‖². ‖∂Φ/∂w‖₂² is bounded by [`super::nn::Mlp::jacobian_bound`],
/// which counts the hidden layers through the weights above them (the output layer alone is
/// ‖h̄‖²; eq. (R1)'s n_s² counts the hidden layer's inputs unscaled, which undercounts once
/// ‖W_out‖ > 1/s_max, 4 for the sigmoid). (1 + K_D T): v = Ë + K_D Ė + K_P E, and a change of
/// the acceleration over one period moves K_D Ė by K_D T of it by the period's end.
pub fn tight_bound(kd_t: f64, g_product: f64, jacobian_bound: f64) -> f64 {
    (1.0 + kd_t) * g_product * jacobian_bound
}

/// Eq. (R2), g*(α, d): the largest ηλ for which the linearised update is stable.
///
/// Along an eigenvector of ξᵀξ with eigenvalue λ, with the heavy-ball momentum α of eq. (24) and
/// v measuring the weights of d periods before, the weight error obeys
///
///   e_{k+1} = (1 + α) e_k − α e_{k−1} − ηλ e_{k−d},
///
/// stable while every root of z^{D} − (1 + α) z^{D−1} + α z^{D−2} + ηλ z^{D−1−d} (D = max(2, d + 1))
/// lies inside the unit circle. Closed forms it meets: d = 0 gives 2(1 + α) (α = 0: the LMS bound
/// 0 < ηλ < 2, Widrow & Stearns 1985; the momentum bound of Qian 1999, Neural Networks 12), and
/// α = 0 gives 2 cos(dπ/(2d + 1)) (Levin & May 1976, Theor. Popul. Biol. 9). Found by bisection
/// on the Schur–Cohn test.
pub fn stable_gain(alpha: f64, d: usize) -> f64 {
    let (mut lo, mut hi) = (0.0, 2.0 * (1.0 + alpha) + 1e-9);
    for _ in 0..80 {
        let g = 0.5 * (lo + hi);
        if schur_stable(&recurrence(alpha, d, g)) {
            lo = g;
        } else {
            hi = g;
        }
    }
    lo
}

/// The characteristic polynomial of eq. (R2)'s recurrence, leading coefficient first.
fn recurrence(alpha: f64, d: usize, g: f64) -> Vec<f64> {
    let deg = (d + 1).max(2);
    let mut c = vec![0.0; deg + 1];
    c[0] = 1.0;
    c[1] = -(1.0 + alpha);
    c[2] += alpha;
    c[d + 1] += g;
    c
}

/// True when every root of the polynomial `a` (leading coefficient first) lies strictly inside
/// the unit circle: the Schur–Cohn recursion a ← a − (a_n/a_0) ā, ā the reversed polynomial.
fn schur_stable(a: &[f64]) -> bool {
    let mut a = a.to_vec();
    while a.len() > 1 {
        let n = a.len() - 1;
        let r = a[n] / a[0];
        if !(r.abs() < 1.0) {
            return false;
        }
        a = (0..n).map(|k| a[k] - r * a[n - k]).collect();
    }
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stability_bound_meets_its_closed_forms_and_is_the_edge_of_the_recurrence() {
        for alpha in [0.0, 0.5, 0.9] {
            let g = stable_gain(alpha, 0);
            assert!((g - 2.0 * (1.0 + alpha)).abs() < 1e-9, "α {alpha}: {g}");
        }
        for d in 1..=4usize {
            let exact = 2.0 * (d as f64 * std::f64::consts::PI / (2.0 * d as f64 + 1.0)).cos();
            let g = stable_gain(0.0, d);
            assert!((g - exact).abs() < 1e-9, "d {d}: {g} vs {exact}");
        }
        // With momentum and delay there is no closed form: the recurrence itself decays just
        // below g* and grows just above it.
        for (alpha, d) in [(0.9, 1), (0.5, 2), (0.9, 3)] {
            let g = stable_gain(alpha, d);
            let run = |gain: f64| {
                let mut e = vec![1.0; d + 2];
                for _ in 0..20_000 {
                    let k = e.len() - 1;
                    let next = (1.0 + alpha) * e[k] - alpha * e[k - 1] - gain * e[k - d];
                    e.push(next);
                }
                e[e.len() - 50..]
                    .iter()
                    .map(|x: &f64| x.abs())
                    .fold(0.0, f64::max)
            };
            assert!(run(0.98 * g) < 1e-3, "α {alpha}, d {d}: {}", run(0.98 * g));
            assert!(run(1.02 * g) > 1e3, "α {alpha}, d {d}: {}", run(1.02 * g));
        }
    }
}
