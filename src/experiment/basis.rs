//! Training Neural-Fly's basis ([`crate::control::neural_fly::Basis`]) on armlab's own runs:
//! one command, `armlab train-basis RECIPE.toml`, from a recipe file with its seed, reproducible
//! bit for bit (every number is computed in one fixed order on one thread; the runs themselves
//! are deterministic on any number of threads).
//!
//! 1. **Conditions.** From the recipe's scenario, `conditions` variations drawn from its seed:
//!    every link's true mass scaled (the controller's model held at the scenario's own, so that
//!    the residual is what a fixed model misses), Coulomb and viscous friction at every joint, a
//!    payload at the end of the last link with some probability, and the joint-sine path's
//!    offsets, amplitudes and frequencies.
//! 2. **Data.** The recipe's controller (`ct`) runs each condition on the rapier plant; every
//!    `stride`-th control period gives a sample x = [q̄, q̇̄, q̈̄] with the residual torque
//!    y = τ − Y(q̄, q̇̄, q̇̄, q̈̄) â₀ of the controller's model ([`crate::control::joint`]).
//! 3. **Fit.** The meta-learning of O'Connell et al. (DAIML, Science Robotics 2022), without its
//!    adversarial discriminator: for each training condition in turn (shuffled every epoch), the
//!    coefficients a are the ridge least-squares fit of y on φ(x) over an adaptation batch, and
//!    the network φ takes one Adam step on the squared error of φ(x)ᵀa on a second, disjoint
//!    batch of the same condition, a held fixed. The basis thus learns features in which every
//!    condition's residual is linear. The discriminator of the paper keeps the condition's
//!    identity out of φ; here the conditions differ in physical parameters that the residual is
//!    linear in already (masses, friction), so the linear head is what matters, and armlab leaves
//!    the discriminator out (a choice, written here and in docs/book/src/baselines.md).
//! 4. **Report.** On held-out conditions (every `holdout_every`-th), the residual's RMS, and what
//!    the basis leaves of it with coefficients fitted on half of each condition's samples and
//!    judged on the other half, before and after training.

use super::{Case, Parallel, run_many};
use crate::control::joint::PeriodSample;
use crate::control::neural_fly::{BASIS_FORMAT, Basis, BasisReport};
use crate::control::nn::{Activation, Mlp};
use crate::error::{Error, Result};
use crate::registry::Registry;
use crate::scenario::{EventFile, Scenario, TrajectoryFile};
use crate::sim::Recorder;
use nalgebra::{DMatrix, DVector};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Deserialize;
use std::path::Path;

/// A basis-training recipe (`bases/NAME.toml`).
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Recipe {
    /// Name of the basis.
    pub name: String,
    /// The scenario the conditions vary, relative to the recipe's folder.
    pub scenario: String,
    /// The controller that collects the data (a registered name).
    pub controller: String,
    /// Seed of every random choice: the conditions, the network's start, the batches.
    pub seed: u64,
    /// Number of conditions (runs).
    pub conditions: usize,
    /// Length of each run, in s.
    pub duration_s: f64,
    /// Keep every `stride`-th control period.
    pub stride: usize,
    /// How the conditions vary.
    pub vary: Vary,
    /// The network.
    pub network: NetworkRecipe,
    /// The fit.
    pub training: TrainingRecipe,
}

/// The ranges conditions are drawn from, each uniform.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Vary {
    /// Factor on each link's true mass, [lo, hi].
    pub mass_scale: [f64; 2],
    /// Coulomb friction at each joint, in N·m, [lo, hi].
    pub coulomb_nm: [f64; 2],
    /// Viscous friction at each joint, in N·m·s/rad, [lo, hi].
    pub viscous_nms: [f64; 2],
    /// Probability of a payload at the end of the last link.
    pub payload_share: f64,
    /// Its mass, in kg, [lo, hi].
    pub payload_kg: [f64; 2],
    /// Per joint, the joint-sine path's offset range, in rad.
    pub offset_rad: Vec<[f64; 2]>,
    /// Per joint, its amplitude range, in rad.
    pub amplitude_rad: Vec<[f64; 2]>,
    /// Per joint, its frequency range, in rad/s.
    pub omega_radps: Vec<[f64; 2]>,
}

/// The basis network.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkRecipe {
    /// Hidden layer sizes.
    pub hidden: Vec<usize>,
    /// Learned features (the basis has one more, the constant 1).
    pub features: usize,
    /// Hidden-unit activation.
    pub activation: Activation,
}

/// The fit.
#[derive(Clone, Debug, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainingRecipe {
    /// Passes over the training conditions.
    pub epochs: usize,
    /// Samples of a condition the coefficients are fitted on, per step.
    pub adapt_samples: usize,
    /// Samples of the same condition the network's step is judged on.
    pub val_samples: usize,
    /// Ridge λ of the coefficients' least squares.
    pub ridge: f64,
    /// Adam's step size.
    pub learning_rate: f64,
    /// Every this-many-th condition is held out of the fit, for the report.
    pub holdout_every: usize,
}

/// One condition's samples: inputs [q̄, q̇̄, q̈̄] and residual torques, in order.
#[derive(Clone, Debug, Default)]
pub struct Dataset {
    /// The inputs, 3N each.
    pub x: Vec<Vec<f64>>,
    /// The residuals, N each, in N·m.
    pub y: Vec<Vec<f64>>,
}

impl Recipe {
    /// Read a recipe file: the recipe and its text.
    pub fn load(path: &Path) -> Result<(Self, String)> {
        let text = crate::input::read_text(path, crate::input::MAX_TEXT_BYTES, "basis recipe")?;
        let r: Recipe = toml::from_str(&text)
            .map_err(|e| Error::input(format!("{}: {}", path.display(), e.message())))?;
        r.check()
            .map_err(|m| Error::input(format!("{}: {m}", path.display())))?;
        Ok((r, text))
    }

    fn check(&self) -> std::result::Result<(), String> {
        let t = &self.training;
        let positive = [
            ("conditions", self.conditions),
            ("stride", self.stride),
            ("training.epochs", t.epochs),
            ("training.adapt_samples", t.adapt_samples),
            ("training.val_samples", t.val_samples),
            ("training.holdout_every", t.holdout_every),
            ("network.features", self.network.features),
        ];
        if let Some((k, _)) = positive.iter().find(|(_, v)| *v == 0) {
            return Err(format!("{k}: expected a positive whole number"));
        }
        if self.conditions < 2 || t.holdout_every < 2 {
            return Err("conditions and training.holdout_every: expected at least 2 each, so that some conditions train and some are held out".into());
        }
        if !(self.duration_s > 0.0) || !(t.ridge >= 0.0) || !(t.learning_rate > 0.0) {
            return Err("duration_s, training.ridge, training.learning_rate: expected a positive duration and step, and a ridge ≥ 0".into());
        }
        if self.network.hidden.contains(&0) {
            return Err("network.hidden: expected positive layer sizes".into());
        }
        let v = &self.vary;
        let ranges = [
            ("vary.mass_scale", v.mass_scale),
            ("vary.coulomb_nm", v.coulomb_nm),
            ("vary.viscous_nms", v.viscous_nms),
            ("vary.payload_kg", v.payload_kg),
        ];
        for (k, [lo, hi]) in ranges {
            if !(lo >= 0.0 && hi >= lo && hi.is_finite()) {
                return Err(format!("{k}: expected a range [lo, hi] with 0 ≤ lo ≤ hi"));
            }
        }
        if v.mass_scale[0] <= 0.0 {
            return Err("vary.mass_scale: expected a positive lower end".into());
        }
        if !(0.0..=1.0).contains(&v.payload_share) {
            return Err("vary.payload_share: expected a probability in [0, 1]".into());
        }
        Ok(())
    }

    /// The conditions, drawn from the seed, each a variation of `base`.
    pub fn conditions(&self, base: &Scenario) -> Result<Vec<Scenario>> {
        let n = base.links();
        let v = &self.vary;
        for (k, rows) in [
            ("offset_rad", &v.offset_rad),
            ("amplitude_rad", &v.amplitude_rad),
            ("omega_radps", &v.omega_radps),
        ] {
            if rows.len() != n {
                return Err(Error::input(format!(
                    "vary.{k}: expected one range per joint ({n}), got {}",
                    rows.len()
                )));
            }
        }
        let TrajectoryFile::JointSines { joints } = &base.trajectory else {
            return Err(Error::input(
                "scenario: the conditions vary a joint-sine path; this scenario has another",
            ));
        };
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        let mut draw = |[lo, hi]: [f64; 2]| if hi > lo { rng.gen_range(lo..hi) } else { lo };
        let mut out = Vec::with_capacity(self.conditions);
        for c in 0..self.conditions {
            let mut sc = base.clone();
            sc.name = format!("{}_{c}", self.name);
            sc.seed = c as u64;
            sc.timing.duration_s = self.duration_s;
            for i in 0..n {
                let f = draw(v.mass_scale);
                sc.arm.masses_kg[i] *= f;
                // The model stays the scenario's own: its factors shrink as the truth grows.
                sc.model.mass_factors[i] /= f;
                sc.model.inertia_factors[i] /= f;
                sc.arm.coulomb_nm[i] = draw(v.coulomb_nm);
                sc.arm.viscous_nms[i] = draw(v.viscous_nms);
            }
            let mut path = joints.clone();
            for (i, s) in path.iter_mut().enumerate() {
                s.offset_rad = draw(v.offset_rad[i]);
                s.amplitude_rad = draw(v.amplitude_rad[i]);
                s.omega_radps = draw(v.omega_radps[i]);
            }
            sc.trajectory = TrajectoryFile::JointSines { joints: path };
            let payload = draw([0.0, 1.0]) < v.payload_share;
            let mass = draw(v.payload_kg);
            if payload && mass > 0.0 {
                sc.events.push(EventFile::AttachPayload {
                    t_s: 0.0,
                    mass_kg: mass,
                    link: None,
                    at_m: None,
                    name: "payload".into(),
                });
            }
            sc.validate(&sc.name.clone())?;
            out.push(sc);
        }
        Ok(out)
    }
}

/// Run the recipe's controller on every condition and turn the runs into samples.
pub fn collect(recipe: &Recipe, conditions: &[Scenario], reg: &Registry) -> Result<Vec<Dataset>> {
    let spec = reg.find(&recipe.controller)?;
    let n = conditions.first().map_or(2, |c| c.links());
    crate::with_links!(n, |N| collect_n::<N>(recipe, conditions, spec))
}

fn collect_n<const N: usize>(
    recipe: &Recipe,
    conditions: &[Scenario],
    spec: &crate::registry::ControllerSpec,
) -> Result<Vec<Dataset>> {
    let cases: Vec<Case<'_>> = conditions.iter().map(|sc| Case::new(sc, spec)).collect();
    let runs = run_many::<N, _, _>(
        &cases,
        Parallel::default(),
        |_| Ok(Recorder::<N>::default()),
    )?;
    let mut out = Vec::with_capacity(runs.len());
    for (run, sc) in runs.into_iter().zip(conditions) {
        let what = || format!("{} on {}", spec.name(), sc.name);
        let (outcome, rec) = run
            .ok_or_else(|| Error::interrupted(format!("{} did not run", what())))?
            .map_err(|e| Error::Run(e.context(what())))?;
        if outcome.summary.diverged || outcome.interrupted {
            return Err(Error::input(format!(
                "{} diverged or was cut short: no training data from it (narrow the recipe's ranges)",
                what()
            )));
        }
        let model = sc.nominal_arm::<N>();
        let a0 = model.params();
        let dt = sc.timing.control_period_s;
        let mut d = Dataset::default();
        for (k, w) in rec.records.windows(2).enumerate() {
            if k % recipe.stride != 0 {
                continue;
            }
            let (a, b) = (&w[0], &w[1]);
            let p = PeriodSample {
                q: (a.q + b.q) * 0.5,
                qd: (a.qd + b.qd) * 0.5,
                qdd: (b.qd - a.qd) / dt,
                tau: a.tau_applied,
            };
            let y = p.residual(&model, &a0);
            d.x.push(
                p.q.iter()
                    .chain(p.qd.iter())
                    .chain(p.qdd.iter())
                    .copied()
                    .collect(),
            );
            d.y.push(y.iter().copied().collect());
        }
        out.push(d);
    }
    Ok(out)
}

/// A sample's features φ(x) = [net(x̃); 1], x̃ = (x − offset) ⊙ gain.
fn features(net: &mut Mlp, map: &(Vec<f64>, Vec<f64>), x: &[f64], out: &mut [f64]) {
    let xt: Vec<f64> = x
        .iter()
        .zip(map.0.iter().zip(&map.1))
        .map(|(x, (o, g))| (x - o) * g)
        .collect();
    let y = net.forward(&xt);
    out[..y.len()].copy_from_slice(y);
    out[y.len()] = 1.0;
}

/// The ridge least-squares coefficients of `ys` on the features of `xs` (h × N).
fn fit(
    net: &mut Mlp,
    map: &(Vec<f64>, Vec<f64>),
    data: &Dataset,
    idx: &[usize],
    ridge: f64,
    h: usize,
) -> DMatrix<f64> {
    let n_out = data.y[0].len();
    let mut ftf = DMatrix::<f64>::identity(h, h) * ridge.max(1e-12);
    let mut fty = DMatrix::<f64>::zeros(h, n_out);
    let mut f = vec![0.0; h];
    for &i in idx {
        features(net, map, &data.x[i], &mut f);
        let fv = DVector::from_column_slice(&f);
        ftf += &fv * fv.transpose();
        let yv = DMatrix::from_row_slice(1, n_out, &data.y[i]);
        fty += &fv * yv;
    }
    ftf.cholesky()
        .map(|c| c.solve(&fty))
        .unwrap_or_else(|| DMatrix::zeros(h, n_out))
}

/// Σ‖φ(x)ᵀa − y‖² over `idx`, and the count of residual entries.
fn misfit(
    net: &mut Mlp,
    map: &(Vec<f64>, Vec<f64>),
    data: &Dataset,
    idx: &[usize],
    a: &DMatrix<f64>,
) -> (f64, usize) {
    let h = a.nrows();
    let mut f = vec![0.0; h];
    let mut sum = 0.0;
    for &i in idx {
        features(net, map, &data.x[i], &mut f);
        for (n, y) in data.y[i].iter().enumerate() {
            let p: f64 = (0..h).map(|j| f[j] * a[(j, n)]).sum();
            sum += (p - y).powi(2);
        }
    }
    (sum, idx.len() * data.y[0].len())
}

/// Held-out RMS of what the basis leaves of the residual, coefficients fitted on the even
/// samples of each condition and judged on the odd ones.
fn held_out_fit(
    net: &mut Mlp,
    map: &(Vec<f64>, Vec<f64>),
    held: &[&Dataset],
    ridge: f64,
    h: usize,
) -> f64 {
    let (mut sum, mut count) = (0.0, 0);
    for d in held {
        let even: Vec<usize> = (0..d.x.len()).step_by(2).collect();
        let odd: Vec<usize> = (1..d.x.len()).step_by(2).collect();
        let a = fit(net, map, d, &even, ridge, h);
        let (s, c) = misfit(net, map, d, &odd, &a);
        sum += s;
        count += c;
    }
    (sum / count.max(1) as f64).sqrt()
}

/// Fit the basis to the conditions' data (the recipe's `training`), and report on the held-out
/// conditions.
pub fn train(recipe: &Recipe, text: &str, links: usize, data: &[Dataset]) -> Result<Basis> {
    let n_in = 3 * links;
    if data.iter().any(|d| d.x.is_empty()) {
        return Err(Error::input(
            "a condition gave no samples (a run shorter than its stride)",
        ));
    }
    // The input map: each input standardised over every sample, in order.
    let count = data.iter().map(|d| d.x.len()).sum::<usize>() as f64;
    let mut mean = vec![0.0; n_in];
    for x in data.iter().flat_map(|d| &d.x) {
        for (m, v) in mean.iter_mut().zip(x) {
            *m += v / count;
        }
    }
    let mut var = vec![0.0; n_in];
    for x in data.iter().flat_map(|d| &d.x) {
        for ((s, v), m) in var.iter_mut().zip(x).zip(&mean) {
            *s += (v - m).powi(2) / count;
        }
    }
    let gain: Vec<f64> = var
        .iter()
        .map(|v| if *v > 1e-18 { 1.0 / v.sqrt() } else { 1.0 })
        .collect();
    let map = (mean, gain);
    let net_r = &recipe.network;
    let mut sizes = vec![n_in];
    sizes.extend(&net_r.hidden);
    sizes.push(net_r.features);
    let mut net = Mlp::new(&sizes, net_r.activation, recipe.seed)?;
    // The output layer starts random too (Mlp starts it at zero): zero features would make the
    // first fits degenerate.
    let mut rng = ChaCha8Rng::seed_from_u64(recipe.seed ^ 0x6261_7369); // "basi"
    let fan = *sizes.iter().rev().nth(1).expect("two layers") as f64;
    let n_last = net_r.features * (fan as usize + 1);
    let total = net.weights().len();
    for w in &mut net.weights_mut()[total - n_last..] {
        *w = rng.gen_range(-1.0..1.0) / fan.sqrt();
    }
    let h = net_r.features + 1;
    let t = &recipe.training;
    let (train_idx, held_idx): (Vec<usize>, Vec<usize>) =
        (0..data.len()).partition(|c| (c + 1) % t.holdout_every != 0);
    let held: Vec<&Dataset> = held_idx.iter().map(|&c| &data[c]).collect();
    let residual_rms = {
        let (mut s, mut n) = (0.0, 0);
        for d in &held {
            for y in &d.y {
                s += y.iter().map(|v| v * v).sum::<f64>();
                n += y.len();
            }
        }
        (s / n.max(1) as f64).sqrt()
    };
    let before = held_out_fit(&mut net, &map, &held, t.ridge, h);
    let mut adam = Adam::new(net.weights().len(), t.learning_rate);
    let mut order = train_idx.clone();
    let mut grad = vec![0.0; net.weights().len()];
    let mut f = vec![0.0; h];
    for _ in 0..t.epochs {
        order.shuffle(&mut rng);
        for &c in &order {
            let d = &data[c];
            let mut idx: Vec<usize> = (0..d.x.len()).collect();
            idx.shuffle(&mut rng);
            let k_a = t.adapt_samples.min(idx.len() / 2).max(1);
            let k_v = t.val_samples.min(idx.len() - k_a).max(1);
            let (adapt, val) = idx.split_at(k_a);
            let a = fit(&mut net, &map, d, adapt, t.ridge, h);
            grad.iter_mut().for_each(|g| *g = 0.0);
            let n_out = d.y[0].len();
            for &i in &val[..k_v] {
                features(&mut net, &map, &d.x[i], &mut f);
                // ∂/∂φ_j of (1/k_v) Σ_n (φᵀa_n − y_n)² = (2/k_v) Σ_n a_jn r_n, for the learned φ_j.
                let r: Vec<f64> = (0..n_out)
                    .map(|n| (0..h).map(|j| f[j] * a[(j, n)]).sum::<f64>() - d.y[i][n])
                    .collect();
                let dphi: Vec<f64> = (0..h - 1)
                    .map(|j| 2.0 / k_v as f64 * (0..n_out).map(|n| a[(j, n)] * r[n]).sum::<f64>())
                    .collect();
                net.backward(&dphi);
                for (g, x) in grad.iter_mut().zip(net.gradient()) {
                    *g += x;
                }
            }
            adam.step(net.weights_mut(), &grad);
        }
    }
    let after = held_out_fit(&mut net, &map, &held, t.ridge, h);
    Ok(Basis {
        format: BASIS_FORMAT.into(),
        links,
        sizes,
        activation: net_r.activation,
        offset: map.0,
        gain: map.1,
        weights: net.weights().to_vec(),
        recipe: text.to_string(),
        report: BasisReport {
            conditions: data.len(),
            samples: count as usize,
            residual_rms_nm: residual_rms,
            fit_rms_before_nm: before,
            fit_rms_after_nm: after,
        },
    })
}

/// Adam (Kingma & Ba 2015) with the usual β₁ = 0.9, β₂ = 0.999, ε = 1e-8.
struct Adam {
    m: Vec<f64>,
    v: Vec<f64>,
    t: i32,
    lr: f64,
}

impl Adam {
    fn new(n: usize, lr: f64) -> Self {
        Self {
            m: vec![0.0; n],
            v: vec![0.0; n],
            t: 0,
            lr,
        }
    }

    fn step(&mut self, w: &mut [f64], g: &[f64]) {
        let (b1, b2, eps): (f64, f64, f64) = (0.9, 0.999, 1e-8);
        self.t += 1;
        let (c1, c2) = (1.0 - b1.powi(self.t), 1.0 - b2.powi(self.t));
        for ((w, g), (m, v)) in w.iter_mut().zip(g).zip(self.m.iter_mut().zip(&mut self.v)) {
            *m = b1 * *m + (1.0 - b1) * g;
            *v = b2 * *v + (1.0 - b2) * g * g;
            *w -= self.lr * (*m / c1) / ((*v / c2).sqrt() + eps);
        }
    }
}

/// The whole command: read the recipe, make the conditions, collect, train.
pub fn train_from_recipe(path: &Path, reg: &Registry) -> Result<Basis> {
    let (recipe, text) = Recipe::load(path)?;
    let dir = path.parent().unwrap_or(Path::new("."));
    let scenario = dir.join(&recipe.scenario);
    let base = reg.load(&scenario, &[])?;
    let conditions = recipe.conditions(&base)?;
    let data = collect(&recipe, &conditions, reg)?;
    train(&recipe, &text, base.links(), &data)
}
