//! Neural-Fly (M. O'Connell, G. Shi, X. Shi, K. Azizzadenesheli, A. Anandkumar, Y. Yue and
//! S.-J. Chung, "Neural-Fly enables rapid learning for agile flight in strong winds", Science
//! Robotics 7(66), eabm6597, 2022), on a manipulator: the baseline `neural_fly`, in joint space.
//!
//! A basis φ(x) ∈ ℝ^h, a network trained offline on armlab's own runs over randomised conditions
//! ([`Basis`]; the training is [`crate::experiment::basis`]), makes the residual torque linear in
//! a few coefficients, y ≈ Aᵀφ(x) with A ∈ ℝ^{h×N} (one column per joint); online, only A adapts,
//! by the paper's composite law (tracking error plus prediction error, with a Kalman-filter gain).
//! With s, q̇_r, q̈_r of [`super::joint::Sliding`]:
//!
//! - (F1) τ = Y(q, q̇, q̇_r, q̈_r) â₀ − K_D s + Âᵀφ(x), x = [q, q̇, q̈_r];
//! - (F2) the measured residual of the last period, y = τ − Y(q̄, q̇̄, q̇̄, q̈̄) â₀ at x̄ = [q̄, q̇̄, q̈̄]
//!   ([`super::joint::PeriodSample`]), and the prediction error Âᵀφ(x̄) − y;
//! - (F3) Â' = −λ Â − P φ(x̄) R⁻¹ (φ(x̄)ᵀ Â − yᵀ) − P φ(x) sᵀ (the paper's adaptation law, with
//!   the sign of the tracking term for a residual added to the torque);
//! - (F4) Ṗ = −2λ P + Q − P φ(x̄) R⁻¹ φ(x̄)ᵀ P, with R = r I and Q = q I (so that P, shared by
//!   the N columns, is h × h).
//!
//! With V = ½ sᵀ D s + ½ Σ_n ãₙᵀ P⁻¹ ãₙ the paper shows exponential convergence of s and Ã to a
//! ball set by the representation error and the rate of change of the true coefficients.
//!
//! Discretisation (armlab's choice): the prediction part of (F3)–(F4) is the discrete Kalman
//! (recursive least squares) step that (F3)–(F4) are the continuous limit of, gain
//! K = T P φ / (r + T φᵀ P φ), A ← A − K (φᵀA − yᵀ), P ← P − K φᵀ P, which keeps P positive
//! definite at any step; the −2λP + Q and −λA and tracking terms are Euler steps. Optionally y
//! and φ(x̄) pass through the same first-order low-pass (`filter_hz`), as the paper filters its
//! measured residual force; the same filter on both keeps the regression consistent.

use super::joint::{PeriodMeter, Sliding};
use super::nn::{Activation, Mlp};
use super::reference::JointReference;
use super::{Command, Controller, Learning, Sensed};
use crate::arm::{Arm, Params, Singularity, VecN};
use crate::error::{Error, Result};
use crate::trajectory::Desired;
use nalgebra::DMatrix;
use serde::{Deserialize, Serialize};

/// A trained basis φ(x) = [net((x − offset) ⊙ gain); 1], x = [q, q̇, q̈] of an arm of `links`
/// joints, with the recipe that made it. It is the committed file `bases/NAME.json`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Basis {
    /// The format, for readers: `armlab-basis-1`.
    pub format: String,
    /// Joints of the arm it was trained for (inputs 3N).
    pub links: usize,
    /// Layer sizes of the network, inputs first; its outputs are the h − 1 learned features.
    pub sizes: Vec<usize>,
    /// Hidden-unit activation.
    pub activation: Activation,
    /// Input offset, one per input.
    pub offset: Vec<f64>,
    /// Input gain, one per input.
    pub gain: Vec<f64>,
    /// Every weight, layer by layer as [`Mlp::weights`] holds them.
    pub weights: Vec<f64>,
    /// The recipe it was trained from, as written (TOML).
    pub recipe: String,
    /// What the training measured, in words and numbers (held-out residual RMS with and without
    /// the adapted coefficients).
    pub report: BasisReport,
}

/// The numbers the training reports with the basis it wrote.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BasisReport {
    /// Training conditions (runs).
    pub conditions: usize,
    /// Samples over all conditions.
    pub samples: usize,
    /// RMS of the residual torque over the held-out samples, in N·m.
    pub residual_rms_nm: f64,
    /// RMS of what the basis leaves of it with coefficients fitted on each condition's other
    /// samples, before training, in N·m.
    pub fit_rms_before_nm: f64,
    /// The same after training, in N·m.
    pub fit_rms_after_nm: f64,
}

/// The format string of a basis file.
pub const BASIS_FORMAT: &str = "armlab-basis-1";

impl Basis {
    /// The number of basis functions h (the network's outputs and the constant).
    pub fn dim(&self) -> usize {
        self.sizes.last().copied().unwrap_or(0) + 1
    }

    /// Read a basis from JSON text; `what` names it in errors.
    ///
    /// # Errors
    /// [`Error::Input`] for a file that is not a basis or whose sizes disagree.
    pub fn from_json(text: &str, what: &str) -> Result<Self> {
        let b: Basis = serde_json::from_str(text)
            .map_err(|e| Error::input(format!("{what}: not a basis file: {e}")))?;
        b.check()
            .map_err(|m| Error::input(format!("{what}: {m}")))?;
        Ok(b)
    }

    /// The basis as JSON text: one line (pretty-printing puts every weight on a line of its
    /// own, 50% more bytes), then a newline. Every number is written in its shortest form that
    /// reads back to the same bits.
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string(self).expect("a basis serialises");
        s.push('\n');
        s
    }

    fn check(&self) -> std::result::Result<(), String> {
        if self.format != BASIS_FORMAT {
            return Err(format!(
                "format {:?}, expected {BASIS_FORMAT:?}",
                self.format
            ));
        }
        let n_in = 3 * self.links;
        if self.sizes.len() < 2 || self.sizes[0] != n_in || self.sizes.contains(&0) {
            return Err(format!(
                "layer sizes {:?}: expected {n_in} inputs first and no empty layer",
                self.sizes
            ));
        }
        if self.offset.len() != n_in || self.gain.len() != n_in {
            return Err(format!("expected {n_in} input offsets and gains"));
        }
        let want: usize = self.sizes.windows(2).map(|w| (w[0] + 1) * w[1]).sum();
        if self.weights.len() != want {
            return Err(format!(
                "{} weights, expected {want} for layers {:?}",
                self.weights.len(),
                self.sizes
            ));
        }
        if self
            .weights
            .iter()
            .chain(&self.offset)
            .chain(&self.gain)
            .any(|w| !w.is_finite())
        {
            return Err("a weight, offset or gain is not finite".into());
        }
        Ok(())
    }

    /// The network, ready to evaluate.
    pub fn network(&self) -> Result<Mlp> {
        let mut net = Mlp::new(&self.sizes, self.activation, 0)?;
        net.weights_mut().copy_from_slice(&self.weights);
        Ok(net)
    }
}

/// A basis ready to evaluate: the network and the input map.
#[derive(Clone, Debug)]
pub struct Features {
    net: Mlp,
    offset: Vec<f64>,
    gain: Vec<f64>,
    input: Vec<f64>,
}

impl Features {
    /// The features of `basis`.
    pub fn new(basis: &Basis) -> Result<Self> {
        Ok(Self {
            net: basis.network()?,
            offset: basis.offset.clone(),
            gain: basis.gain.clone(),
            input: vec![0.0; basis.offset.len()],
        })
    }

    /// φ(x) for x = [q, q̇, q̈], into `out` (h values, the constant last).
    pub fn eval<const N: usize>(
        &mut self,
        q: &VecN<N>,
        qd: &VecN<N>,
        qdd: &VecN<N>,
        out: &mut [f64],
    ) {
        for (k, v) in [q, qd, qdd].iter().enumerate() {
            for i in 0..N {
                let j = k * N + i;
                self.input[j] = (v[i] - self.offset[j]) * self.gain[j];
            }
        }
        let y = self.net.forward(&self.input);
        let h = y.len();
        out[..h].copy_from_slice(y);
        out[h] = 1.0;
    }
}

/// The settings of the Neural-Fly controller.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct NeuralFlyConfig<const N: usize> {
    /// P(0) = p0 I.
    pub p0: f64,
    /// Q = q I, the process noise of (F4): how fast the coefficients may drift.
    pub q: f64,
    /// R = r I, the measurement noise of (F3)–(F4), in (N·m)².
    pub r: f64,
    /// λ, the damping of (F3)–(F4), in 1/s.
    pub damping: f64,
    /// Cutoff of the low-pass on y and φ(x̄), in Hz (0: none).
    pub filter_hz: f64,
    /// Λ (diagonal), in 1/s.
    pub lambda: VecN<N>,
    /// K_D (diagonal), in N·m·s/rad.
    pub kd: VecN<N>,
    /// Skip adaptation on periods when the actuators clipped (anti-windup).
    pub pause_when_saturated: bool,
}

/// The Neural-Fly controller on the joint-space reference of the path.
#[derive(Clone, Debug)]
pub struct NeuralFly<const N: usize> {
    cfg: NeuralFlyConfig<N>,
    model: Arm<N>,
    a0: Params<N>,
    reference: JointReference<N>,
    period_s: f64,
    learning: bool,
    features: Features,
    /// h, the number of basis functions.
    h: usize,
    /// Â, h × N row-major.
    a: Vec<f64>,
    /// P, h × h row-major.
    p: Vec<f64>,
    meter: PeriodMeter<N>,
    /// φ at the control instant, h.
    phi: Vec<f64>,
    /// φ(x̄) of the last period, h; then filtered, with the filtered y.
    phi_bar: Vec<f64>,
    phi_f: Vec<f64>,
    y_f: VecN<N>,
    /// True once a period has been measured (the filter's state is set).
    measured: bool,
    /// P φ, h (scratch).
    p_phi: Vec<f64>,
}

impl<const N: usize> NeuralFly<N> {
    /// A fresh controller on `basis`: Â = 0, P = p0 I.
    ///
    /// # Errors
    /// [`Error::Input`] when the basis was trained for another number of joints.
    pub fn new(
        cfg: NeuralFlyConfig<N>,
        basis: &Basis,
        model: Arm<N>,
        q0: &VecN<N>,
        sing: Singularity,
        period_s: f64,
    ) -> Result<Self> {
        if basis.links != N {
            return Err(Error::input(format!(
                "a basis trained for {} links, on an arm of {N}",
                basis.links
            )));
        }
        let h = basis.dim();
        let mut p = vec![0.0; h * h];
        for i in 0..h {
            p[i * h + i] = cfg.p0;
        }
        Ok(Self {
            a0: model.params(),
            model,
            reference: JointReference::new(q0, sing),
            period_s,
            learning: true,
            features: Features::new(basis)?,
            h,
            a: vec![0.0; h * N],
            p,
            meter: PeriodMeter::new(period_s),
            phi: vec![0.0; h],
            phi_bar: vec![0.0; h],
            phi_f: vec![0.0; h],
            y_f: VecN::zeros(),
            measured: false,
            p_phi: vec![0.0; h],
            cfg,
        })
    }

    /// The coefficients Â (h × N).
    pub fn coefficients(&self) -> DMatrix<f64> {
        DMatrix::from_row_slice(self.h, N, &self.a)
    }

    /// P (h × h).
    pub fn gain(&self) -> DMatrix<f64> {
        DMatrix::from_row_slice(self.h, self.h, &self.p)
    }

    /// Eq. (F3)–(F4) for the prediction error at the filtered (φ̄, y): the discrete Kalman step
    /// K = T P φ̄ / (r + T φ̄ᵀ P φ̄), Â ← Â − K (φ̄ᵀ Â − yᵀ), P ← P − K φ̄ᵀ P.
    fn predict_step(&mut self) {
        let (t, h) = (self.period_s, self.h);
        for i in 0..h {
            self.p_phi[i] = (0..h).map(|j| self.p[i * h + j] * self.phi_f[j]).sum();
        }
        let quad: f64 = (0..h).map(|i| self.phi_f[i] * self.p_phi[i]).sum();
        let k = t / (self.cfg.r + t * quad);
        for n in 0..N {
            let pred: f64 = (0..h).map(|i| self.phi_f[i] * self.a[i * N + n]).sum();
            let err = pred - self.y_f[n];
            for i in 0..h {
                self.a[i * N + n] -= k * self.p_phi[i] * err;
            }
        }
        for i in 0..h {
            for j in 0..h {
                self.p[i * h + j] -= k * self.p_phi[i] * self.p_phi[j];
            }
        }
    }

    /// The Euler part of (F3)–(F4): damping, drift and the tracking term at the control
    /// instant's φ.
    fn track_step(&mut self, s: &VecN<N>) {
        let (t, h) = (self.period_s, self.h);
        for i in 0..h {
            self.p_phi[i] = (0..h).map(|j| self.p[i * h + j] * self.phi[j]).sum();
        }
        for i in 0..h {
            for n in 0..N {
                let a = &mut self.a[i * N + n];
                *a -= t * (self.cfg.damping * *a + self.p_phi[i] * s[n]);
            }
        }
        for i in 0..h {
            for j in 0..h {
                let q = if i == j { self.cfg.q } else { 0.0 };
                let pij = 0.5 * (self.p[i * h + j] + self.p[j * h + i]);
                self.p[i * h + j] = pij + t * (q - 2.0 * self.cfg.damping * pij);
            }
        }
    }
}

impl<const N: usize> Controller<N> for NeuralFly<N> {
    fn control(&mut self, s: &Sensed<N>, des: &Desired<N>) -> Command<N> {
        let sl = Sliding::at(
            &mut self.reference,
            &self.model,
            des,
            &s.q,
            &s.qd,
            &self.cfg.lambda,
        );
        let active = self.learning && !(s.saturated && self.cfg.pause_when_saturated);
        if let (true, Some(p)) = (active, self.meter.close(&s.q, &s.qd)) {
            self.features.eval(&p.q, &p.qd, &p.qdd, &mut self.phi_bar);
            let y = p.residual(&self.model, &self.a0);
            let g = if self.cfg.filter_hz > 0.0 && self.measured {
                let tau = 1.0 / (2.0 * std::f64::consts::PI * self.cfg.filter_hz);
                self.period_s / (self.period_s + tau)
            } else {
                1.0
            };
            for (f, x) in self.phi_f.iter_mut().zip(&self.phi_bar) {
                *f += (x - *f) * g;
            }
            self.y_f += (y - self.y_f) * g;
            self.measured = true;
            self.predict_step();
        }
        self.features.eval(&s.q, &s.qd, &sl.qdd_r, &mut self.phi);
        let phi = VecN::from_fn(|n, _| (0..self.h).map(|i| self.a[i * N + n] * self.phi[i]).sum());
        let model = self
            .model
            .regressor(&s.q, &s.qd, &sl.qd_r, &sl.qdd_r)
            .apply(&self.a0);
        let tau = model - self.cfg.kd.component_mul(&sl.s) + phi; // eq. (F1)
        if active {
            self.track_step(&sl.s);
        }
        self.meter.open(&s.q, &s.qd, &tau);
        let l1 = self.a.iter().map(|x| x.abs()).sum();
        Command::joint_space(tau, phi, sl.desired.singular, l1)
    }

    fn learning(&mut self) -> Option<&mut dyn Learning> {
        Some(self)
    }
}

impl<const N: usize> Learning for NeuralFly<N> {
    fn set_learning(&mut self, on: bool) {
        self.learning = on;
    }
}
