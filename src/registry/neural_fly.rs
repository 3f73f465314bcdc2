//! `neural_fly`: Neural-Fly (O'Connell et al., Science Robotics 2022) on a manipulator, in joint
//! space: a basis trained offline on armlab's own runs (`armlab train-basis`, committed in
//! `bases/`), then online composite adaptation of its linear coefficients. A baseline from the
//! field, and its table `[controller.neural_fly]`.

use super::look::{Dash, Mark, Pen};
use super::spec::{BuildAnyLinks, Built, ControllerSpec, RateSpec, TableSpec};
use crate::arm::VecN;
use crate::control::neural_fly::{Basis, NeuralFly, NeuralFlyConfig};
use crate::scenario::Scenario;
use crate::scenario::validate::{Bad, Check, bad, non_negative, per_link_gains};
use serde::{Deserialize, Serialize};
use std::sync::{Arc, OnceLock};

/// The committed bases, built in by name: `bases/NAME.json`, each the output of
/// `armlab train-basis bases/NAME.toml`.
const BUILT_IN: [(&str, &str); 2] = [
    ("paper", include_str!("../../bases/paper.json")),
    ("three_link", include_str!("../../bases/three_link.json")),
];

/// `[controller.neural_fly]`: Neural-Fly.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeuralFlyFile {
    /// The basis: a built-in name (`paper`, `three_link`) or the path of a basis file that
    /// `armlab train-basis` wrote.
    pub basis: String,
    /// P(0) = p0 I.
    pub p0: f64,
    /// Q = q I, how fast the coefficients may drift.
    pub q: f64,
    /// R = r I, the measurement noise of the residual, in (N·m)².
    pub r: f64,
    /// λ, the damping of the adaptation, in 1/s.
    pub damping: f64,
    /// Cutoff of the low-pass on the measured residual and its features, in Hz (0: none).
    #[serde(default)]
    pub filter_hz: f64,
    /// Λ diagonal, in 1/s, one per joint.
    pub lambda: Vec<f64>,
    /// K_D diagonal, in N·m·s/rad, one per joint.
    pub kd: Vec<f64>,
    /// Skip adaptation while the actuators saturate (anti-windup).
    #[serde(default = "yes")]
    pub pause_when_saturated: bool,
}

fn yes() -> bool {
    true
}

/// A built-in basis by name, parsed once.
fn built_in(name: &str) -> Option<Result<Arc<Basis>, String>> {
    static CACHE: OnceLock<Vec<Result<Arc<Basis>, String>>> = OnceLock::new();
    let all = CACHE.get_or_init(|| {
        BUILT_IN
            .iter()
            .map(|(n, text)| {
                Basis::from_json(text, &format!("built-in basis `{n}`"))
                    .map(Arc::new)
                    .map_err(|e| e.to_string())
            })
            .collect()
    });
    BUILT_IN
        .iter()
        .position(|(n, _)| *n == name)
        .map(|i| all[i].clone())
}

/// The basis a table names: built in, or read from its file.
pub fn basis(name: &str) -> Result<Arc<Basis>, Bad> {
    let key = "controller.neural_fly.basis";
    if let Some(b) = built_in(name) {
        return b.map_err(|m| Bad::said(key, m));
    }
    let path = std::path::Path::new(name);
    let text = crate::input::read_text(path, crate::input::MAX_JSON_BYTES, "basis file").map_err(
        |e| {
            bad(
                key,
                format!(
                    "a built-in basis ({}) or a readable basis file: {e}",
                    BUILT_IN.map(|b| b.0).join(", ")
                ),
            )
        },
    )?;
    Basis::from_json(&text, name)
        .map(Arc::new)
        .map_err(|e| Bad::said(key, e))
}

/// `[controller.neural_fly]` in effect on `sc`: a basis for this arm, p0, q, λ, the filter ≥ 0,
/// r > 0, positive Λ and K_D.
fn check(sc: &Scenario) -> Check {
    let f: NeuralFlyFile = table().read(sc)?;
    let b = basis(&f.basis)?;
    if b.links != sc.links() {
        return Err(bad(
            "controller.neural_fly.basis",
            format!(
                "a basis trained for this arm's {} links, got one for {} (`{}`)",
                sc.links(),
                b.links,
                f.basis
            ),
        ));
    }
    for (key, v) in [
        ("p0", f.p0),
        ("q", f.q),
        ("damping", f.damping),
        ("filter_hz", f.filter_hz),
    ] {
        non_negative(&format!("controller.neural_fly.{key}"), v, "gain")?;
    }
    if !(f.r > 0.0 && f.r.is_finite()) {
        return Err(bad(
            "controller.neural_fly.r",
            format!("a positive measurement noise in (N·m)², got {}", f.r),
        ));
    }
    per_link_gains(sc, "controller.neural_fly.lambda", &f.lambda, "1/s")?;
    per_link_gains(sc, "controller.neural_fly.kd", &f.kd, "N·m·s/rad")
}

/// `[controller.neural_fly]` in effect on `sc`.
pub fn file(sc: &Scenario) -> Result<NeuralFlyFile, Bad> {
    table().read(sc)
}

fn table() -> TableSpec {
    TableSpec::with_paper_defaults("neural_fly", check)
}

/// The Neural-Fly controller on `sc`.
pub fn controller<const N: usize>(sc: &Scenario) -> crate::error::Result<NeuralFly<N>> {
    let f: NeuralFlyFile = table().read(sc).map_err(|b| sc.refuse(&b))?;
    let b = basis(&f.basis).map_err(|b| sc.refuse(&b))?;
    NeuralFly::new(
        NeuralFlyConfig {
            p0: f.p0,
            q: f.q,
            r: f.r,
            damping: f.damping,
            filter_hz: f.filter_hz,
            lambda: VecN::from(Scenario::per_link::<N>(&f.lambda)),
            kd: VecN::from(Scenario::per_link::<N>(&f.kd)),
            pause_when_saturated: f.pause_when_saturated,
        },
        &b,
        sc.nominal_arm(),
        &sc.q0(),
        sc.singularity(),
        sc.timing.control_period_s,
    )
}

/// How `neural_fly` is built, for any number of links (with a basis of that many).
struct BuildNeuralFly;

impl BuildAnyLinks for BuildNeuralFly {
    fn build<const N: usize>(&self, sc: &Scenario) -> crate::Result<Built<N>> {
        Ok(Box::new(controller::<N>(sc)?))
    }
}

/// The spec of `neural_fly`.
pub fn spec() -> ControllerSpec {
    ControllerSpec::any_links(
        "neural_fly",
        "Neural-Fly: a basis trained offline on armlab runs, its coefficients adapted online, joint space",
        BuildNeuralFly,
    )
    .with_table(table())
    // Q, with P(0) keeping its ratio: Q/R sets the stationary Kalman gain, Neural-Fly's rate.
    .with_rate(RateSpec::new(&["q", "p0"], "Q", 1e-3, 1e5))
    .with_pen(Pen::new([23, 190, 207], Dash::Solid, Mark::FilledDiamond))
    .with_label(|_| "neural_fly: Neural-Fly, a trained basis adapted online, joint space".into())
    .with_figure(
        "extra_neural_fly",
        "Beyond the paper: Neural-Fly, a trained basis adapted online (neural_fly)",
    )
    .requiring(crate::scenario::validate::joint_reference_check)
}

/// This file's controller.
pub fn specs() -> Vec<ControllerSpec> {
    vec![spec()]
}
