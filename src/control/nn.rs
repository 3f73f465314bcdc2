//! A small multilayer perceptron trained online by back-propagation with momentum (eqs. 22–24).
//!
//! It knows nothing of robots: inputs in, outputs Φ out, and a gradient ∂I/∂Φ back. All buffers are
//! allocated at construction; `forward`, `backward` and `update` never touch the heap.

use crate::error::{Error, Result};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// The activation of the hidden units (the output layer is always linear).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Activation {
    /// The logistic function 1 / (1 + e⁻ˣ).
    Sigmoid,
    /// The hyperbolic tangent.
    Tanh,
}

impl Activation {
    /// The unit's output for the pre-activation `x`.
    #[inline]
    pub fn apply(self, x: f64) -> f64 {
        match self {
            Activation::Sigmoid => 1.0 / (1.0 + (-x).exp()),
            Activation::Tanh => x.tanh(),
        }
    }

    /// The largest slope the unit has anywhere: ¼ for the sigmoid (at 0), 1 for tanh.
    pub fn max_slope(self) -> f64 {
        match self {
            Activation::Sigmoid => 0.25,
            Activation::Tanh => 1.0,
        }
    }

    /// The derivative, written in terms of the unit's output y.
    #[inline]
    pub fn slope_from_output(self, y: f64) -> f64 {
        match self {
            Activation::Sigmoid => y * (1.0 - y),
            Activation::Tanh => 1.0 - y * y,
        }
    }
}

/// A fully connected network with biases: input, hidden layers of `activation`, linear output.
///
/// ```
/// use armlab::control::nn::{Activation, Mlp};
/// let mut net = Mlp::new(&[2, 8, 1], Activation::Tanh, 5).unwrap();
/// assert_eq!(net.forward(&[0.5, -0.5]), [0.0]); // the output layer starts at zero
/// for _ in 0..200 {
///     let phi = net.forward(&[0.5, -0.5])[0];
///     net.backward(&[phi - 1.0]); // ∂I/∂Φ of I = ½ (Φ − 1)²
///     net.update(0.05, 0.9);
/// }
/// assert!((net.forward(&[0.5, -0.5])[0] - 1.0).abs() < 1e-3);
/// ```
#[derive(Clone, Debug)]
pub struct Mlp {
    sizes: Vec<usize>,
    activation: Activation,
    /// Weights of every layer, row-major per layer: row j of layer l holds the `sizes[l]` weights
    /// into unit j followed by its bias.
    weights: Vec<f64>,
    /// Start of each layer's block in `weights`.
    offsets: Vec<usize>,
    /// ∂I/∂w from the last `backward`.
    grad: Vec<f64>,
    /// The previous weight change Δw(t−1), for momentum.
    delta: Vec<f64>,
    /// Unit outputs of every layer from the last `forward`, inputs first.
    acts: Vec<f64>,
    /// Start of each layer's block in `acts`.
    act_offsets: Vec<usize>,
    /// Back-propagated ∂I/∂(pre-activation) for every layer.
    deltas: Vec<f64>,
    /// Σ|w| after the last update.
    weight_l1: f64,
}

impl Mlp {
    /// A network with layer sizes `sizes` (at least input and output), e.g. `[6, 8, 2]`.
    ///
    /// Hidden-layer weights start uniform in ±1/√fan_in from `seed` (identical hidden units would
    /// stay identical forever); the output layer starts at exactly 0, as in the paper, so the
    /// network's first output is Φ = 0 and the controller starts as plain computed torque.
    ///
    /// # Errors
    /// [`Error::Input`] for fewer than two layers or an empty one.
    pub fn new(sizes: &[usize], activation: Activation, seed: u64) -> Result<Self> {
        if sizes.len() < 2 || sizes.contains(&0) {
            return Err(Error::input(format!(
                "a network needs at least an input and an output layer, none empty; got layer sizes {sizes:?}"
            )));
        }
        let mut offsets = Vec::with_capacity(sizes.len());
        let mut total = 0;
        for l in 0..sizes.len() - 1 {
            offsets.push(total);
            total += sizes[l + 1] * (sizes[l] + 1);
        }
        offsets.push(total);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let mut weights = vec![0.0; total];
        for l in 0..sizes.len() - 2 {
            let bound = 1.0 / (sizes[l] as f64).sqrt();
            for w in &mut weights[offsets[l]..offsets[l + 1]] {
                *w = rng.gen_range(-bound..bound);
            }
        }
        let weight_l1 = weights.iter().map(|w| w.abs()).sum();
        let mut act_offsets = Vec::with_capacity(sizes.len() + 1);
        let mut n = 0;
        for &s in sizes {
            act_offsets.push(n);
            n += s;
        }
        act_offsets.push(n);
        Ok(Self {
            sizes: sizes.to_vec(),
            activation,
            grad: vec![0.0; total],
            delta: vec![0.0; total],
            weights,
            offsets,
            acts: vec![0.0; n],
            act_offsets,
            deltas: vec![0.0; n],
            weight_l1,
        })
    }

    /// Number of outputs.
    pub fn outputs(&self) -> usize {
        *self.sizes.last().expect("at least two layers")
    }

    /// All weights and biases, layer by layer.
    pub fn weights(&self) -> &[f64] {
        &self.weights
    }

    /// Mutable weights, for tests and for loading a trained network (the cached Σ|w| is
    /// refreshed on the next `update`).
    pub fn weights_mut(&mut self) -> &mut [f64] {
        &mut self.weights
    }

    /// ∂I/∂w from the last `backward`.
    pub fn gradient(&self) -> &[f64] {
        &self.grad
    }

    /// The forward pass: Φ for `input`, kept for the next `backward`.
    pub fn forward(&mut self, input: &[f64]) -> &[f64] {
        let layers = self.sizes.len();
        self.acts[..self.sizes[0]].copy_from_slice(input);
        for l in 0..layers - 1 {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (a_in, a_out) = (self.act_offsets[l], self.act_offsets[l + 1]);
            let w = &self.weights[self.offsets[l]..self.offsets[l + 1]];
            let hidden = l + 1 < layers - 1;
            let (lo, hi) = self.acts.split_at_mut(a_out);
            let x = &lo[a_in..a_in + n_in];
            for (out, row) in hi[..n_out].iter_mut().zip(w.chunks_exact(n_in + 1)) {
                let (wr, bias) = row.split_at(n_in);
                *out = wr.iter().zip(x).fold(bias[0], |z, (w, x)| z + w * x);
            }
            if hidden {
                let act = self.activation;
                for y in &mut hi[..n_out] {
                    *y = act.apply(*y);
                }
            }
        }
        let last = self.act_offsets[layers - 1];
        &self.acts[last..last + self.outputs()]
    }

    /// Φ of the last `forward`.
    pub fn outputs_of_last_forward(&self) -> &[f64] {
        let last = self.act_offsets[self.sizes.len() - 1];
        &self.acts[last..last + self.outputs()]
    }

    /// The backward pass: ∂I/∂w from ∂I/∂Φ at the inputs of the last `forward`.
    pub fn backward(&mut self, d_i_d_phi: &[f64]) {
        let layers = self.sizes.len();
        let out = self.act_offsets[layers - 1];
        let n_out = self.outputs();
        self.deltas[out..out + n_out].copy_from_slice(d_i_d_phi);
        for l in (0..layers - 1).rev() {
            let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
            let (a_in, a_out) = (self.act_offsets[l], self.act_offsets[l + 1]);
            let (w0, w1) = (self.offsets[l], self.offsets[l + 1]);
            // Gradient of this layer's weights: δ_j · x_i, and δ_j for the bias.
            let x = &self.acts[a_in..a_in + n_in];
            let deltas_out = &self.deltas[a_out..a_out + n_out];
            let grad = &mut self.grad[w0..w1];
            for (row, &d) in grad.chunks_exact_mut(n_in + 1).zip(deltas_out) {
                let (wrow, bias) = row.split_at_mut(n_in);
                for (g, &xi) in wrow.iter_mut().zip(x) {
                    *g = d * xi;
                }
                bias[0] = d;
            }
            // Propagate to the previous layer's pre-activations (not needed for the inputs):
            // δ_i = f'(y_i) Σ_j w_ji δ_j, accumulated row by row.
            if l > 0 {
                let (lo, hi) = self.deltas.split_at_mut(a_out);
                let back = &mut lo[a_in..a_in + n_in];
                back.fill(0.0);
                for (row, &d) in self.weights[w0..w1]
                    .chunks_exact(n_in + 1)
                    .zip(&hi[..n_out])
                {
                    for (b, &w) in back.iter_mut().zip(&row[..n_in]) {
                        *b += w * d;
                    }
                }
                for (b, &y) in back.iter_mut().zip(x) {
                    *b *= self.activation.slope_from_output(y);
                }
            }
        }
    }

    /// The momentum update of eq. (24), as gradient descent on I:
    /// Δw(t) = −η ∂I/∂w + α Δw(t−1), w ← w + Δw(t).
    pub fn update(&mut self, eta: f64, alpha: f64) {
        self.update_with_leakage(eta, alpha, 0.0)
    }

    /// The momentum update with leakage λ ≥ 0 toward zero:
    /// Δw(t) = −η (∂I/∂w + λ w) + α Δw(t−1), w ← w + Δw(t). With λ = 0 it is [`Mlp::update`]
    /// exactly (g + 0·w = g for finite w).
    pub fn update_with_leakage(&mut self, eta: f64, alpha: f64, leak: f64) {
        // Σ|w| comes along almost for free: four partial sums let the loop vectorise, and NaN or
        // ∞ propagates through them.
        let mut l1 = [0.0; 4];
        let mut ws = self.weights.chunks_exact_mut(4);
        let mut ds = self.delta.chunks_exact_mut(4);
        let mut gs = self.grad.chunks_exact(4);
        for ((w, d), g) in (&mut ws).zip(&mut ds).zip(&mut gs) {
            for k in 0..4 {
                d[k] = -eta * (g[k] + leak * w[k]) + alpha * d[k];
                w[k] += d[k];
                l1[k] += w[k].abs();
            }
        }
        let tail = ws
            .into_remainder()
            .iter_mut()
            .zip(ds.into_remainder())
            .zip(gs.remainder());
        for ((w, d), g) in tail {
            *d = -eta * (g + leak * *w) + alpha * *d;
            *w += *d;
            l1[0] += w.abs();
        }
        self.weight_l1 = l1.iter().sum();
    }

    /// ‖∂I/∂w‖², over every weight and bias, from the last `backward`.
    pub fn gradient_norm2(&self) -> f64 {
        self.grad.iter().map(|g| g * g).sum()
    }

    /// Σ_l (‖x_l‖² + 1) over the inputs x_l of every layer in the last `forward` (the network's
    /// inputs, then each hidden layer's outputs), the bias input counted as 1: the sum that
    /// scales ‖G‖² in the regressor norm of the normalised law.
    pub fn layer_input_norm2(&self) -> f64 {
        let hidden_end = self.act_offsets[self.sizes.len() - 1];
        let bias = (self.sizes.len() - 1) as f64;
        bias + self.acts[..hidden_end].iter().map(|x| x * x).sum::<f64>()
    }

    /// ∂I/∂w, to set it (a law that forms its own gradient, as a filtered regressor times a
    /// filtered error).
    pub fn gradient_mut(&mut self) -> &mut [f64] {
        &mut self.grad
    }

    /// The number of layers of weights.
    pub fn layers(&self) -> usize {
        self.sizes.len() - 1
    }

    /// ‖W_l‖₂ of layer `l`'s weights (its bias column left out): exact from the smaller Gram
    /// matrix when that side has at most 16 rows, else the Frobenius norm (an upper bound).
    pub fn layer_spectral_norm(&self, l: usize) -> f64 {
        let (n_in, n_out) = (self.sizes[l], self.sizes[l + 1]);
        let w = &self.weights[self.offsets[l]..self.offsets[l + 1]];
        let at = |j: usize, i: usize| w[j * (n_in + 1) + i];
        let side = n_in.min(n_out);
        if side > 16 {
            let f: f64 = (0..n_out)
                .flat_map(|j| (0..n_in).map(move |i| (j, i)))
                .map(|(j, i)| at(j, i).powi(2))
                .sum();
            return f.sqrt();
        }
        let mut gram = [0.0; 256];
        for a in 0..side {
            for b in 0..side {
                gram[a * side + b] = if n_out <= n_in {
                    (0..n_in).map(|i| at(a, i) * at(b, i)).sum()
                } else {
                    (0..n_out).map(|j| at(j, a) * at(j, b)).sum()
                };
            }
        }
        let mut eig = [0.0; 16];
        super::dense::sym_eigenvalues(&mut gram[..side * side], side, &mut eig);
        eig[side - 1].max(0.0).sqrt()
    }

    /// Σ_l (Π_{k>l} s_max² ‖W_k‖₂²)(‖x_l‖² + 1) over the layers of the last `forward`: a bound on
    /// ‖∂Φ/∂w‖₂² (the output layer's term is ‖h̄‖², each layer below it scaled by what the
    /// layers above can amplify: their weights' spectral norms times the activation's largest
    /// slope, [`Activation::max_slope`]).
    pub fn jacobian_bound(&self) -> f64 {
        let s2 = self.activation.max_slope().powi(2);
        let mut above = 1.0;
        let mut total = 0.0;
        for l in (0..self.layers()).rev() {
            let x = &self.acts[self.act_offsets[l]..self.act_offsets[l + 1]];
            total += above * (1.0 + x.iter().map(|v| v * v).sum::<f64>());
            above *= s2 * self.layer_spectral_norm(l).powi(2);
        }
        total
    }

    /// ‖w‖₂ over every weight and bias.
    pub fn weight_norm(&self) -> f64 {
        self.weights.iter().map(|w| w * w).sum::<f64>().sqrt()
    }

    /// Project the weights onto the ball ‖w‖₂ ≤ `max` (scale them down if outside).
    ///
    /// The momentum term keeps the step as the update made it, before the projection (the
    /// heavy-ball step is projected, not the velocity): at the bound, outward momentum builds up
    /// to at most η‖g‖/(1 − α) and takes a few periods to turn when the gradient does. Making Δw
    /// the projected displacement instead is the other common choice; the measured tables of the
    /// README were made with this one.
    pub fn project(&mut self, max: f64) {
        let n = self.weight_norm();
        if n > max {
            let k = max / n;
            for w in &mut self.weights {
                *w *= k;
            }
            self.weight_l1 = self.weights.iter().map(|w| w.abs()).sum();
        }
    }

    /// Σ|w| over every weight and bias after the last update (NaN or ∞ if any is not finite).
    pub fn weight_l1(&self) -> f64 {
        self.weight_l1
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// I = ½ Σ (Φ_k − target_k)² for the finite-difference check.
    fn loss(net: &mut Mlp, x: &[f64], target: &[f64]) -> f64 {
        let phi = net.forward(x).to_vec();
        0.5 * phi
            .iter()
            .zip(target)
            .map(|(p, t)| (p - t).powi(2))
            .sum::<f64>()
    }

    #[test]
    fn backward_pass_matches_finite_differences() {
        for act in [Activation::Sigmoid, Activation::Tanh] {
            let mut net = Mlp::new(&[6, 8, 5, 2], act, 3).unwrap();
            // Give the output layer non-zero weights so every path carries gradient.
            let mut rng = ChaCha8Rng::seed_from_u64(9);
            for w in net.weights_mut() {
                *w += rng.gen_range(-0.5..0.5);
            }
            let x = [0.3, -1.2, 0.8, 0.05, 2.0, -0.4];
            let target = [0.7, -0.2];
            let phi = net.forward(&x).to_vec();
            let d: Vec<f64> = phi.iter().zip(&target).map(|(p, t)| p - t).collect();
            net.backward(&d);
            let grad = net.gradient().to_vec();
            let eps = 1e-6;
            for k in 0..grad.len() {
                let w0 = net.weights()[k];
                net.weights_mut()[k] = w0 + eps;
                let up = loss(&mut net, &x, &target);
                net.weights_mut()[k] = w0 - eps;
                let down = loss(&mut net, &x, &target);
                net.weights_mut()[k] = w0;
                let fd = (up - down) / (2.0 * eps);
                // Central differences are O(eps²) ≈ 1e-12 accurate; roundoff ≈ 1e-16/eps = 1e-10.
                assert!(
                    (fd - grad[k]).abs() < 1e-8,
                    "{act:?} weight {k}: {fd} vs {}",
                    grad[k]
                );
            }
        }
    }

    #[test]
    fn output_layer_starts_at_zero_and_hidden_layer_is_seeded() {
        let a = Mlp::new(&[6, 8, 2], Activation::Sigmoid, 1).unwrap();
        let b = Mlp::new(&[6, 8, 2], Activation::Sigmoid, 1).unwrap();
        let c = Mlp::new(&[6, 8, 2], Activation::Sigmoid, 2).unwrap();
        let hidden = 8 * 7;
        assert!(a.weights()[hidden..].iter().all(|&w| w == 0.0));
        assert!(
            a.weights()[..hidden]
                .iter()
                .all(|&w| w != 0.0 && w.abs() < 1.0 / 6f64.sqrt())
        );
        assert_eq!(a.weights(), b.weights());
        assert_ne!(a.weights(), c.weights());
    }

    #[test]
    fn the_jacobian_bound_holds_at_random_weights_and_inputs() {
        // ‖∂Φ/∂w‖₂² = λ_max(J Jᵀ) (J the N × n_w Jacobian, one backward pass per output) never
        // exceeds the bound. With the hidden units in their working range (weights up to 1) the
        // bound is within 10× of it; with saturated units (weights up to 10) it is as loose as
        // the largest slope s_max is above the slopes there.
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut worst: f64 = 0.0;
        let mut worst_saturated: f64 = 0.0;
        for act in [Activation::Sigmoid, Activation::Tanh] {
            for trial in 0..40 {
                let mut net = Mlp::new(&[6, 8, 2], act, trial).unwrap();
                let scale = [0.3, 1.0, 3.0, 10.0][trial as usize % 4];
                for w in net.weights_mut() {
                    *w = rng.gen_range(-scale..scale);
                }
                let x: Vec<f64> = (0..6).map(|_| rng.gen_range(-2.0..2.0)).collect();
                net.forward(&x);
                let bound = net.jacobian_bound();
                let mut rows = Vec::new();
                for n in 0..2 {
                    let mut e = [0.0; 2];
                    e[n] = 1.0;
                    net.backward(&e);
                    rows.push(net.gradient().to_vec());
                }
                let g = |a: usize, b: usize| -> f64 {
                    rows[a].iter().zip(&rows[b]).map(|(x, y)| x * y).sum()
                };
                let (a, b, c) = (g(0, 0), g(1, 1), g(0, 1));
                let lmax = 0.5 * (a + b) + (0.25 * (a - b).powi(2) + c * c).sqrt();
                assert!(
                    lmax <= bound * (1.0 + 1e-12),
                    "{act:?}: λ_max {lmax} > bound {bound}"
                );
                if scale <= 1.0 {
                    worst = worst.max(bound / lmax);
                } else {
                    worst_saturated = worst_saturated.max(bound / lmax);
                }
            }
        }
        println!("bound / λ_max at worst {worst:.2} (weights ≤ 1), {worst_saturated:.1} (≤ 10)");
        assert!(worst < 10.0, "{worst}");
    }

    #[test]
    fn momentum_descent_fits_a_fixed_target() {
        let mut net = Mlp::new(&[2, 8, 1], Activation::Tanh, 5).unwrap();
        let x = [0.5, -0.5];
        let first = loss(&mut net, &x, &[1.0]);
        for _ in 0..200 {
            let phi = net.forward(&x)[0];
            net.backward(&[phi - 1.0]);
            net.update(0.05, 0.9);
        }
        let last = loss(&mut net, &x, &[1.0]);
        assert!(first == 0.5 && last < 1e-6, "loss {first} → {last}");
    }
}
