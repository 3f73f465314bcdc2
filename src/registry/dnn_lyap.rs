//! `dnn_lyap`: a deep network with Lyapunov-based real-time updates of every layer (Patil, Le,
//! Greene & Dixon, IEEE Control Systems Letters 2022) in joint space, a baseline from the field,
//! and its table `[controller.dnn_lyap]`.

use super::look::{Dash, Mark, Pen};
use super::spec::{BuildAnyLinks, Built, ControllerSpec, RateSpec, TableSpec};
use crate::arm::VecN;
use crate::control::dnn_lyap::{DnnLyap, DnnLyapConfig};
use crate::control::nn::Activation;
use crate::scenario::Scenario;
use crate::scenario::validate::{Check, bad, non_negative, per_link_gains, within_weight_limit};
use serde::{Deserialize, Serialize};

/// `[controller.dnn_lyap]`: the deep Lyapunov-based network controller.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DnnLyapFile {
    /// Hidden layer sizes (at least two).
    pub hidden: Vec<usize>,
    /// Hidden-unit activation.
    pub activation: Activation,
    /// Γ = γ I, the adaptation gain of every layer.
    pub gamma: f64,
    /// θ̄, the projection's bound on ‖θ̂‖.
    pub weight_bound: f64,
    /// k_s of the sliding term, in N·m (0: none).
    #[serde(default)]
    pub ks: f64,
    /// K_v diagonal, in N·m·s/rad, one per joint.
    pub kv: Vec<f64>,
    /// Λ diagonal, in 1/s, one per joint.
    pub lambda: Vec<f64>,
    /// Add the nominal model's torque for the reference motion.
    #[serde(default)]
    pub model_feedforward: bool,
    /// Skip adaptation while the actuators saturate (anti-windup).
    #[serde(default = "yes")]
    pub pause_when_saturated: bool,
}

fn yes() -> bool {
    true
}

/// The number of weights of a 5N-hidden-N network.
fn weights(hidden: &[usize], links: usize) -> f64 {
    let mut sizes = vec![5 * links];
    sizes.extend(hidden);
    sizes.push(links);
    sizes
        .windows(2)
        .map(|w| (w[0] as f64 + 1.0) * w[1] as f64)
        .sum()
}

/// `[controller.dnn_lyap]` in effect on `sc`: two or more positive hidden layers within
/// `[limits]`, γ, k_s ≥ 0, a positive bound, positive K_v and Λ.
fn check(sc: &Scenario) -> Check {
    let d: DnnLyapFile = table().read(sc)?;
    if d.hidden.len() < 2 || d.hidden.contains(&0) {
        return Err(bad(
            "controller.dnn_lyap.hidden",
            "two or more positive hidden layer sizes (a deep network: at least 3 layers of weights), e.g. [10, 10]",
        ));
    }
    within_weight_limit(
        sc,
        "controller.dnn_lyap.hidden",
        weights(&d.hidden, sc.links()),
        &format!("hidden layers {:?}", d.hidden),
    )?;
    non_negative("controller.dnn_lyap.gamma", d.gamma, "adaptation gain")?;
    non_negative("controller.dnn_lyap.ks", d.ks, "gain")?;
    if !(d.weight_bound > 0.0) {
        return Err(bad(
            "controller.dnn_lyap.weight_bound",
            format!("a positive bound on ‖θ̂‖, got {}", d.weight_bound),
        ));
    }
    per_link_gains(sc, "controller.dnn_lyap.kv", &d.kv, "N·m·s/rad")?;
    per_link_gains(sc, "controller.dnn_lyap.lambda", &d.lambda, "1/s")
}

/// `[controller.dnn_lyap]` in effect on `sc`.
pub fn file(sc: &Scenario) -> Result<DnnLyapFile, crate::scenario::validate::Bad> {
    table().read(sc)
}

fn table() -> TableSpec {
    TableSpec::with_paper_defaults("dnn_lyap", check)
}

/// The deep network controller on `sc`.
pub fn controller<const N: usize>(sc: &Scenario) -> crate::error::Result<DnnLyap<N>> {
    let d: DnnLyapFile = table().read(sc).map_err(|b| sc.refuse(&b))?;
    DnnLyap::new(
        DnnLyapConfig {
            hidden: d.hidden,
            activation: d.activation,
            gamma: d.gamma,
            weight_bound: d.weight_bound,
            ks: d.ks,
            kv: VecN::from(Scenario::per_link::<N>(&d.kv)),
            lambda: VecN::from(Scenario::per_link::<N>(&d.lambda)),
            model_feedforward: d.model_feedforward,
            pause_when_saturated: d.pause_when_saturated,
            seed: sc.seed,
        },
        sc.nominal_arm(),
        &sc.q0(),
        sc.singularity(),
        sc.timing.control_period_s,
    )
}

/// How `dnn_lyap` is built, for any number of links.
struct BuildDnnLyap;

impl BuildAnyLinks for BuildDnnLyap {
    fn build<const N: usize>(&self, sc: &Scenario) -> crate::Result<Built<N>> {
        Ok(Box::new(controller::<N>(sc)?))
    }
}

/// The spec of `dnn_lyap`.
pub fn spec() -> ControllerSpec {
    ControllerSpec::any_links(
        "dnn_lyap",
        "Patil et al.'s deep network, every layer adapted by a Lyapunov-based law, joint space",
        BuildDnnLyap,
    )
    .with_table(table())
    .with_rate(RateSpec::new(&["gamma"], "γ", 1e-2, 1e5))
    .with_pen(Pen::new([140, 86, 75], Dash::Dot, Mark::Hexagon))
    .with_label(|_| "dnn_lyap: Patil et al.'s deep Lyapunov-based network, joint space".into())
    .with_figure(
        "extra_dnn_lyap",
        "Beyond the paper: Patil et al.'s deep Lyapunov-based network (dnn_lyap)",
    )
    .requiring(crate::scenario::validate::joint_reference_check)
}

/// This file's controller.
pub fn specs() -> Vec<ControllerSpec> {
    vec![spec()]
}
