//! The paper's four NN schemes, `tau`, `force`, `u` and `xd`: Cartesian computed torque on the
//! wrong model plus an online-trained network (eqs. 22–24) whose Φ enters where the scheme says
//! ([`NnScheme`]), and their shared table `[controller.nn]`.

use super::ct::cartesian;
use super::look::{Dash, Mark, Pen};
use super::spec::{BuildAnyLinks, Built, ControllerSpec, RateSpec, TableSpec};
use crate::arm::VecN;
use crate::control::nn::Activation;
use crate::control::{InputScale, NnConfig, NnInputs, NnScheme, RobustLaw};
use crate::scenario::validate::{Check, bad, control_steps, non_negative, within_weight_limit};
use crate::scenario::Scenario;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, OnceLock};

/// `[controller.nn]`: the network and its training, shared by the four schemes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NnFile {
    /// Hidden layer sizes.
    pub hidden: Vec<usize>,
    /// Hidden-unit activation.
    pub activation: Activation,
    /// Inputs.
    pub inputs: NnInputs,
    /// Momentum α.
    pub alpha: f64,
    /// K'_P / K_P for scheme 4's gradient.
    pub kp_train_factor: f64,
    /// Learning rate η per scheme.
    pub eta: EtaFile,
    /// Skip training while the actuators saturate (anti-windup; no effect without torque limits).
    #[serde(default = "yes")]
    pub pause_when_saturated: bool,
    /// Periods of actuation delay the training accounts for (0: none, as in the paper).
    #[serde(default)]
    pub train_delay_periods: usize,
    /// A factor on the effective step, applied after every law that changes η (caps
    /// included): the knob of the margin on the effective step (1: none).
    #[serde(default = "one", skip_serializing_if = "is_one")]
    pub step_scale: f64,
    /// `[controller.nn.robust]`: robust modifications of the update (all off by default).
    #[serde(default, skip_serializing_if = "RobustLaw::is_plain")]
    pub robust: RobustLaw,
}

fn yes() -> bool {
    true
}

fn one() -> f64 {
    1.0
}

fn is_one(v: &f64) -> bool {
    *v == 1.0
}

/// `[controller.nn.eta]`: η for each NN scheme.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EtaFile {
    /// Scheme 1.
    pub tau: f64,
    /// Scheme 2.
    pub force: f64,
    /// Scheme 3.
    pub u: f64,
    /// Scheme 4.
    pub xd: f64,
}

impl EtaFile {
    /// η of one scheme.
    pub fn get(&self, s: NnScheme) -> f64 {
        match s {
            NnScheme::Tau => self.tau,
            NnScheme::Force => self.force,
            NnScheme::U => self.u,
            NnScheme::Xd => self.xd,
        }
    }
}

/// The table `[controller.nn]`, with the paper's defaults; one value shared by the four schemes.
pub fn table() -> Arc<TableSpec> {
    static TABLE: OnceLock<Arc<TableSpec>> = OnceLock::new();
    TABLE
        .get_or_init(|| Arc::new(TableSpec::with_paper_defaults("nn", check)))
        .clone()
}

/// The table `[controller.nn]` in effect on `sc`.
pub fn nn_file(sc: &Scenario) -> Result<NnFile, crate::scenario::validate::Bad> {
    table().read(sc)
}

/// `[controller.nn]`: a sane network within `[limits]`, a momentum in [0, 1), rates ≥ 0, sane
/// robust laws, and a training delay shorter than the run.
fn check(sc: &Scenario) -> Check {
    let nn = nn_file(sc)?;
    if nn.hidden.is_empty() || nn.hidden.contains(&0) {
        return Err(bad(
            "controller.nn.hidden",
            "one or more positive layer sizes, e.g. [8]",
        ));
    }
    // The paper's 6-8-2 on two links: 3N inputs (X_d, Ẋ_d, Ẍ_d), the hidden layers, N outputs.
    let n = sc.links();
    let mut sizes = vec![3 * n];
    sizes.extend(nn.hidden.iter().copied());
    sizes.push(n);
    let weights: f64 = sizes
        .windows(2)
        .map(|w| (w[0] as f64 + 1.0) * w[1] as f64)
        .sum();
    within_weight_limit(
        sc,
        "controller.nn.hidden",
        weights,
        &format!("hidden layers {:?}", nn.hidden),
    )?;
    if !(0.0..1.0).contains(&nn.alpha) {
        return Err(bad(
            "controller.nn.alpha",
            format!("a momentum in [0, 1), got {}", nn.alpha),
        ));
    }
    for s in NnScheme::ALL {
        let eta = nn.eta.get(s);
        if !(eta >= 0.0 && eta.is_finite()) {
            return Err(bad(
                format!("controller.nn.eta.{s}"),
                format!("a learning rate ≥ 0, got {eta}"),
            ));
        }
    }
    if !(nn.step_scale > 0.0 && nn.step_scale.is_finite()) {
        return Err(bad(
            "controller.nn.step_scale",
            format!("a positive factor on the effective step, got {}", nn.step_scale),
        ));
    }
    if !(nn.kp_train_factor > 0.0) {
        return Err(bad("controller.nn.kp_train_factor", "a positive factor"));
    }
    let r = &nn.robust;
    for (key, v) in [
        ("clip_mu", r.clip_mu),
        ("regressor_mu", r.regressor_mu),
        ("sigma", r.sigma),
        ("e_mod", r.e_mod),
        ("dead_zone_mps2", r.dead_zone_mps2),
    ] {
        non_negative(&format!("controller.nn.robust.{key}"), v, "gain")?;
    }
    // s may exceed 1: λ̂ of eq. (R3) bounds the loop's gain from above, so the true edge lies at
    // or beyond s = 1 (`control::laws::RobustLaw::stable_step`).
    if !(r.stable_step >= 0.0 && r.stable_step.is_finite()) {
        return Err(bad(
            "controller.nn.robust.stable_step",
            format!(
                "a fraction ≥ 0 of the stability bound (0: off; above 1 is allowed, the bound being an upper bound on the loop's gain), got {}",
                r.stable_step
            ),
        ));
    }
    check_step_law(r)?;
    if let Some(m) = r.max_weight_norm
        && !(m > 0.0)
    {
        return Err(bad(
            "controller.nn.robust.max_weight_norm",
            format!("a positive norm, got {m}"),
        ));
    }
    crate::scenario::validate::within_delay_limit(
        sc,
        "controller.nn.train_delay_periods",
        nn.train_delay_periods,
    )?;
    let steps = control_steps(sc);
    if nn.train_delay_periods >= steps {
        return Err(bad(
            "controller.nn.train_delay_periods",
            format!("fewer control periods than the run has ({steps})"),
        ));
    }
    Ok(())
}

/// The keys of the step that follows the loop (eqs. A1–A5 of `control::step_law`): in range, and
/// given only with it on (`tight_mu` > 0).
fn check_step_law(r: &RobustLaw) -> Check {
    let key = |k: &str| format!("controller.nn.robust.{k}");
    if !(r.tight_mu >= 0.0 && r.tight_mu.is_finite()) {
        return Err(bad(key("tight_mu"), format!("a normalised step μ ≥ 0 (0: off), got {}", r.tight_mu)));
    }
    if !(r.tight_c > 0.0 && r.tight_c.is_finite()) {
        return Err(bad(key("tight_c"), format!("a positive regulariser c, got {}", r.tight_c)));
    }
    non_negative(&key("filter_hz"), r.filter_hz, "cutoff in Hz")?;
    if !r.follows_the_loop() {
        for (k, on) in [
            ("augmented_error", r.augmented_error),
            ("tight_exact", r.tight_exact),
            ("filter_hz", r.filter_hz > 0.0),
            ("vss", r.vss.is_some()),
            ("switching_sigma", r.switching_sigma.is_some()),
        ] {
            if on {
                return Err(bad(key(k), "tight_mu > 0 as well: it is a part of the step that follows the loop"));
            }
        }
    }
    if let Some(v) = &r.vss {
        if !(v.a > 0.0 && v.a < 1.0) {
            return Err(bad(key("vss.a"), format!("a memory in (0, 1), got {}", v.a)));
        }
        if !(v.beta >= 0.0 && v.beta < 1.0) {
            return Err(bad(key("vss.beta"), format!("a memory in [0, 1), got {}", v.beta)));
        }
        non_negative(&key("vss.gamma"), v.gamma, "gain")?;
        if !(v.mu_min > 0.0 && v.mu_min <= r.tight_mu) {
            return Err(bad(key("vss.mu_min"), format!("a floor in (0, tight_mu = {}], got {}", r.tight_mu, v.mu_min)));
        }
    }
    if let Some(s) = &r.switching_sigma {
        if !(s.m0 > 0.0 && s.m0.is_finite()) {
            return Err(bad(key("switching_sigma.m0"), format!("a positive norm, got {}", s.m0)));
        }
        if !(s.sigma0 >= 0.0 && s.sigma0 < 1.0) {
            return Err(bad(key("switching_sigma.sigma0"), format!("a leakage per period in [0, 1), got {}", s.sigma0)));
        }
    }
    Ok(())
}

/// The map that takes the network's inputs to [−1, 1]: from the range of the desired path
/// (and its derivatives, or its delayed copies) sampled at every control instant of the run.
pub fn input_scale(sc: &Scenario, inputs: NnInputs) -> InputScale {
    crate::with_links!(sc.links(), |N| input_scale_of::<N>(sc, inputs))
}

fn input_scale_of<const N: usize>(sc: &Scenario, inputs: NnInputs) -> InputScale {
    let traj = sc.trajectory::<N>();
    let n = (sc.timing.duration_s / sc.timing.control_period_s).round() as usize;
    let dt = sc.timing.control_period_s;
    let mut lo = vec![f64::INFINITY; 3 * N];
    let mut hi = vec![f64::NEG_INFINITY; 3 * N];
    for k in 0..=n {
        let d = traj.sample(k as f64 * dt);
        let parts: [&VecN<N>; 3] = match inputs {
            NnInputs::Desired => [&d.x, &d.xd, &d.xdd],
            // Delayed copies of X_d span the same range as X_d.
            NnInputs::Delayed => [&d.x, &d.x, &d.x],
        };
        for (j, p) in parts.iter().enumerate() {
            for i in 0..N {
                lo[j * N + i] = lo[j * N + i].min(p[i]);
                hi[j * N + i] = hi[j * N + i].max(p[i]);
            }
        }
    }
    // A constant input (a held position, zero acceleration) keeps a unit gain.
    let (offset, gain) = lo
        .iter()
        .zip(&hi)
        .map(|(l, h)| {
            let half = 0.5 * (h - l);
            (0.5 * (h + l), if half > 1e-9 { 1.0 / half } else { 1.0 })
        })
        .unzip();
    InputScale { offset, gain }
}

/// The learning settings of scheme `scheme` on `sc`.
pub fn nn_config(
    sc: &Scenario,
    scheme: NnScheme,
) -> Result<NnConfig, crate::scenario::validate::Bad> {
    let nn = nn_file(sc)?;
    Ok(NnConfig {
        eta: nn.eta.get(scheme),
        hidden: nn.hidden,
        activation: nn.activation,
        alpha: nn.alpha,
        kp_train_factor: nn.kp_train_factor,
        inputs: nn.inputs,
        seed: sc.seed,
        pause_when_saturated: nn.pause_when_saturated,
        train_delay_periods: nn.train_delay_periods,
        step_scale: nn.step_scale,
        // ‖K_D‖₂ T: the largest derivative gain of the loop (the gains are diagonal) times T.
        loop_kd_t: sc.controller.kd.iter().copied().fold(0.0, f64::max) * sc.timing.control_period_s,
        period_s: sc.timing.control_period_s,
        robust: nn.robust,
        input_scale: nn.robust.input_scale.then(|| input_scale(sc, nn.inputs)),
    })
}

/// The pen and tracking figure of each scheme (the paper's Fig. 5a–d).
fn look(s: NnScheme) -> (Pen, &'static str, &'static str, &'static str) {
    match s {
        NnScheme::Tau => (
            Pen::new([0, 114, 178], Dash::Long, Mark::Circle),
            "fig5a_tau",
            "Fig. 5a: scheme 1, torque compensation (tau)",
            "Φ at the torque",
        ),
        NnScheme::Force => (
            Pen::new([213, 94, 0], Dash::Solid, Mark::Triangle),
            "fig5b_force",
            "Fig. 5b: scheme 2, force compensation (force)",
            "Φ at the force",
        ),
        NnScheme::U => (
            Pen::new([0, 158, 115], Dash::Short, Mark::Square),
            "fig5c_u",
            "Fig. 5c: scheme 3, compensation at U (u)",
            "Φ at U",
        ),
        NnScheme::Xd => (
            Pen::new([204, 121, 167], Dash::Solid, Mark::Cross),
            "fig5d_xd",
            "Fig. 5d: scheme 4, compensation at X_d (xd)",
            "Φ at X_d",
        ),
    }
}

/// Scheme `scheme` on `sc`, as its own type (to read its network, say).
pub fn controller<const N: usize>(
    sc: &Scenario,
    scheme: NnScheme,
) -> crate::error::Result<crate::control::CartesianController<N>> {
    let cfg = nn_config(sc, scheme).map_err(|b| sc.refuse(&b))?;
    cartesian(sc, sc.nominal_arm(), Some((scheme, cfg)))
}

/// How one scheme is built, for any number of links (a 3N-h-N network).
struct BuildScheme(NnScheme);

impl BuildAnyLinks for BuildScheme {
    fn build<const N: usize>(&self, sc: &Scenario) -> crate::Result<Built<N>> {
        Ok(Box::new(controller::<N>(sc, self.0)?))
    }
}

/// The spec of one scheme.
pub fn spec(s: NnScheme) -> ControllerSpec {
    let (pen, stem, title, at) = look(s);
    let label = format!("{s}: scheme {}, {at}", s.number());
    ControllerSpec::any_links(
        s.name(),
        format!(
            "scheme {}: computed torque plus an online-trained network, {at}",
            s.number()
        ),
        BuildScheme(s),
    )
    .with_table(table())
    .with_rate(RateSpec::new(&[&format!("eta.{s}")], "η", 1e-5, 1e2).with_step_scale("step_scale"))
    .with_phi_unit(s.phi_unit())
    .with_pen(pen)
    .with_label(move |_| label.clone())
    .with_figure(stem, title)
    .in_paper()
}

/// The four schemes, in the paper's order.
pub fn specs() -> Vec<ControllerSpec> {
    NnScheme::ALL.into_iter().map(spec).collect()
}
