//! The step that follows the loop (issue 31's "Law A", improved): the state that
//! [`super::compensator::Compensator`] keeps for it, and its equations.
//!
//! - (A1) Δw_k = η μ_k ξ̃_kᵀ v̂_k / (c + λ̂_k) − σ_k w_k, with no momentum (α = 0: momentum is
//!   what makes one period of delay cost 27–32× in stable rate, against 2.4–2.7× without it;
//!   measured in the notes of issue 31), λ̂_k the tight bound of eq. (R3)
//!   ([`super::laws::tight_bound`]) at the pass being trained, and η a factor on the whole step
//!   (1 in the law's files, so that margins measure the step's factor to its edge);
//! - (A2) the delay-corrected error v̂_k = v_k − G_true,k−1−d [Φ(w_k; x_{k−1−d}) − Φ_{k−1−d}] for an
//!   actuation delay of d periods: what v would have been had the current weights acted, so that
//!   the error equation loses the delay, and its stable step is g*(0, 0) = 2 instead of
//!   g*(0, d) (Monopoli's augmented error, as in model-reference adaptive control);
//! - (A3) the variable step of Aboulnasr & Mayyas ([`super::laws::VariableStep`]), on the
//!   normalised correlation of successive v̂;
//! - (A4) switching σ ([`super::laws::SwitchingSigma`]);
//! - (A5) under noise, v̂ and ξ through the same first-order low-pass H(z): Δw ∝ (Hξ)ᵀ(Hv̂).

use super::laws::VariableStep;
use crate::arm::VecN;

/// The state of the step law between control instants.
#[derive(Clone, Debug)]
pub struct StepState<const N: usize> {
    /// μ_k of eq. (A1).
    pub mu: f64,
    /// p_k and r_k of eq. (A3).
    corr: f64,
    power: f64,
    /// v̂_{k−1}, once there is one.
    prev: Option<VecN<N>>,
    /// Filter gain per period of (A5), in (0, 1]; 1 is no filter.
    filter_gain: f64,
    /// Hv̂, and Hξ (N rows of the weights' count), once started.
    pub v_f: VecN<N>,
    /// Hξ, row-major, N × n_w.
    pub xi_f: Vec<f64>,
    filter_started: bool,
    /// Φ of the last d + 1 instants, the ring of the compensator's inputs: for (A2).
    pub past_phi: Vec<VecN<N>>,
}

impl<const N: usize> StepState<N> {
    /// A fresh state: μ at its ceiling `mu`, a filter of `filter_hz` at `period_s` over `weights`
    /// weights (none when 0), a ring of `ring` past outputs.
    pub fn new(mu: f64, filter_hz: f64, period_s: f64, weights: usize, ring: usize) -> Self {
        let filter_gain = if filter_hz > 0.0 {
            let tau = 1.0 / (2.0 * std::f64::consts::PI * filter_hz);
            period_s / (period_s + tau)
        } else {
            1.0
        };
        Self {
            mu,
            corr: 0.0,
            power: 0.0,
            prev: None,
            filter_gain,
            v_f: VecN::zeros(),
            xi_f: if filter_hz > 0.0 {
                vec![0.0; N * weights]
            } else {
                Vec::new()
            },
            filter_started: false,
            past_phi: vec![VecN::zeros(); ring],
        }
    }

    /// True when (A5) filters v̂ and ξ.
    pub fn filters(&self) -> bool {
        !self.xi_f.is_empty()
    }

    /// Eq. (A3): after training on v̂, the step of the next instant.
    pub fn next_mu(&mut self, vss: &VariableStep, mu_max: f64, v_hat: &VecN<N>) {
        if let Some(prev) = self.prev {
            let b = vss.beta;
            self.corr = b * self.corr + (1.0 - b) * v_hat.dot(&prev);
            self.power = b * self.power + (1.0 - b) * v_hat.norm() * prev.norm();
            let rho = if self.power > 0.0 {
                self.corr / self.power
            } else {
                0.0
            };
            self.mu = (vss.a * self.mu + vss.gamma * rho * rho).clamp(vss.mu_min, mu_max);
        }
        self.prev = Some(*v_hat);
    }

    /// Eq. (A5): one step of H on v̂ and on the rows of ξ (`xi`, N × n_w row-major).
    pub fn filter(&mut self, v_hat: &VecN<N>, xi: &[f64]) {
        let g = if self.filter_started {
            self.filter_gain
        } else {
            1.0
        };
        self.filter_started = true;
        self.v_f += (v_hat - self.v_f) * g;
        for (f, x) in self.xi_f.iter_mut().zip(xi) {
            *f += (x - *f) * g;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};

    fn vss() -> VariableStep {
        VariableStep {
            a: 0.97,
            beta: 0.99,
            gamma: 0.05,
            mu_min: 0.01,
        }
    }

    #[test]
    fn white_noise_lowers_the_step_to_its_floor_and_a_lasting_error_keeps_it_high() {
        // Eq. (A3): white v̂ has no correlation from one period to the next, so μ decays by a
        // per period to μ_min; a slowly turning error (a weight error still to learn) is fully
        // correlated, and μ settles at its ceiling (γ/(1 − a) = 1.67 is above it).
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(5);
        let mut noise = StepState::<2>::new(1.0, 0.0, 0.01, 0, 1);
        let mut lasting = StepState::<2>::new(1.0, 0.0, 0.01, 0, 1);
        for k in 0..3000 {
            let w = VecN::<2>::new(rng.gen_range(-1.0..1.0), rng.gen_range(-1.0..1.0));
            noise.next_mu(&vss(), 1.0, &w);
            let t = k as f64 * 0.01;
            lasting.next_mu(&vss(), 1.0, &(VecN::<2>::new(t.cos(), t.sin()) * 1e-3));
        }
        assert!(noise.mu < 0.05, "under white noise μ = {}", noise.mu);
        assert_eq!(lasting.mu, 1.0, "under a lasting error μ = {}", lasting.mu);
        // Scale-free: the same error a million times larger gives the same μ path.
        let mut big = StepState::<2>::new(1.0, 0.0, 0.01, 0, 1);
        let mut small = StepState::<2>::new(1.0, 0.0, 0.01, 0, 1);
        for k in 0..500 {
            let v = VecN::<2>::new((k as f64 * 1.3).sin(), (k as f64 * 0.2).cos());
            big.next_mu(&vss(), 1.0, &(v * 1e6));
            small.next_mu(&vss(), 1.0, &v);
            assert!((big.mu - small.mu).abs() < 1e-12 * small.mu.max(1.0));
        }
    }
}
