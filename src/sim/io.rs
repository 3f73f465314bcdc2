//! What stands between the controller and the arm: sensors (noise) and actuators (delay and
//! saturation).

use crate::arm::VecN;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

/// The settings of the actuators and sensors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Io<const N: usize> {
    /// Per-joint torque saturation, in N·m (∞ for none).
    pub torque_limit_nm: VecN<N>,
    /// Whole control periods between computing a torque and applying it.
    pub delay_periods: usize,
    /// Physics steps, fewer than a control period has, by which each torque's application is
    /// delayed further within its period: the previous torque is held over the first
    /// `delay_steps` physics steps of every period (a fraction of a period of actuation delay).
    pub delay_steps: usize,
    /// Standard deviation of the Gaussian noise added to sensed q, in rad.
    pub q_noise_rad: f64,
    /// Standard deviation of the Gaussian noise added to sensed q̇, in rad/s.
    pub qd_noise_radps: f64,
    /// Seed of the sensor noise.
    pub noise_seed: u64,
}

impl<const N: usize> Default for Io<N> {
    fn default() -> Self {
        Self {
            torque_limit_nm: VecN::repeat(f64::INFINITY),
            delay_periods: 0,
            delay_steps: 0,
            q_noise_rad: 0.0,
            qd_noise_radps: 0.0,
            noise_seed: 0,
        }
    }
}

/// The state of the I/O effects during a run: the delay line and the noise generator.
#[derive(Clone, Debug)]
pub struct IoState<const N: usize> {
    cfg: Io<N>,
    /// Commanded torques, newest first; `delay[d]` is the one applied now.
    delay: Vec<VecN<N>>,
    rng: ChaCha8Rng,
}

impl<const N: usize> IoState<N> {
    /// Fresh state for these settings (an empty delay line holds zero torque).
    pub fn new(cfg: Io<N>) -> Self {
        Self {
            delay: vec![VecN::zeros(); cfg.delay_periods + 1],
            rng: ChaCha8Rng::seed_from_u64(cfg.noise_seed),
            cfg,
        }
    }

    /// The joint state as the sensors report it: the true state plus Gaussian noise.
    pub fn sense(&mut self, q: &VecN<N>, qd: &VecN<N>) -> (VecN<N>, VecN<N>) {
        let (mut q, mut qd) = (*q, *qd);
        let io = &self.cfg;
        if io.q_noise_rad > 0.0 || io.qd_noise_radps > 0.0 {
            for i in 0..N {
                let nq: f64 = StandardNormal.sample(&mut self.rng);
                let nqd: f64 = StandardNormal.sample(&mut self.rng);
                q[i] += io.q_noise_rad * nq;
                qd[i] += io.qd_noise_radps * nqd;
            }
        }
        (q, qd)
    }

    /// Push a commanded torque through the delay line and the saturation: the torque applied
    /// now, and whether the actuators clipped it.
    pub fn actuate(&mut self, tau_cmd: &VecN<N>) -> (VecN<N>, bool) {
        self.delay.rotate_right(1);
        self.delay[0] = *tau_cmd;
        let wanted = self.delay[self.cfg.delay_periods];
        let applied = wanted.zip_map(&self.cfg.torque_limit_nm, |tau, lim| tau.clamp(-lim, lim));
        (applied, applied != wanted)
    }
}
