//! `composite`: Slotine & Li's composite adaptive control (Automatica 1989) in joint space, a
//! baseline from the field, and its table `[controller.composite]`.

use super::look::{Dash, Mark, Pen};
use super::spec::{BuildAnyLinks, Built, ControllerSpec, RateSpec, TableSpec};
use crate::arm::VecN;
use crate::control::composite::{Composite, CompositeGains};
use crate::scenario::Scenario;
use crate::scenario::validate::{Check, non_negative, per_link_gains};
use serde::{Deserialize, Serialize};

/// `[controller.composite]`: Slotine & Li's composite adaptation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CompositeFile {
    /// Γ = γ I, the adaptation gain.
    pub gamma: f64,
    /// R = ρ I, the weight of the filtered-torque prediction error.
    pub rho: f64,
    /// λ_f, the bandwidth of the torque filter, in 1/s.
    pub filter_radps: f64,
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

/// `[controller.composite]` in effect on `sc`: γ, ρ ≥ 0, a positive filter bandwidth, positive
/// Λ and K_D.
fn check(sc: &Scenario) -> Check {
    let a: CompositeFile = table().read(sc)?;
    non_negative("controller.composite.gamma", a.gamma, "adaptation gain")?;
    non_negative("controller.composite.rho", a.rho, "prediction weight")?;
    if !(a.filter_radps > 0.0 && a.filter_radps.is_finite()) {
        return Err(crate::scenario::validate::bad(
            "controller.composite.filter_radps",
            format!("a positive filter bandwidth in 1/s, got {}", a.filter_radps),
        ));
    }
    per_link_gains(sc, "controller.composite.lambda", &a.lambda, "1/s")?;
    per_link_gains(sc, "controller.composite.kd", &a.kd, "N·m·s/rad")
}

/// `[controller.composite]` in effect on `sc`.
pub fn file(sc: &Scenario) -> Result<CompositeFile, crate::scenario::validate::Bad> {
    table().read(sc)
}

fn table() -> TableSpec {
    TableSpec::with_paper_defaults("composite", check)
}

/// The composite controller on `sc`, â starting from the nominal (wrong) model.
pub fn controller<const N: usize>(sc: &Scenario) -> crate::error::Result<Composite<N>> {
    let a: CompositeFile = table().read(sc).map_err(|b| sc.refuse(&b))?;
    Ok(Composite::new(
        sc.nominal_arm(),
        CompositeGains {
            gamma: a.gamma,
            rho: a.rho,
            filter_radps: a.filter_radps,
            lambda: VecN::from(Scenario::per_link::<N>(&a.lambda)),
            kd: VecN::from(Scenario::per_link::<N>(&a.kd)),
            pause_when_saturated: a.pause_when_saturated,
        },
        &sc.q0(),
        sc.singularity(),
        sc.timing.control_period_s,
    ))
}

/// How `composite` is built, for any number of links.
struct BuildComposite;

impl BuildAnyLinks for BuildComposite {
    fn build<const N: usize>(&self, sc: &Scenario) -> crate::Result<Built<N>> {
        Ok(Box::new(controller::<N>(sc)?))
    }
}

/// The spec of `composite`.
pub fn spec() -> ControllerSpec {
    ControllerSpec::any_links(
        "composite",
        "Slotine–Li composite adaptation (tracking and filtered-torque prediction errors), joint space",
        BuildComposite,
    )
    .with_table(table())
    // γ on the η grid, as adaptive's; ρ is kept.
    .with_rate(RateSpec::new(&["gamma"], "γ", 1e-5, 1e2))
    .with_pen(Pen::new([148, 103, 189], Dash::Long, Mark::TriangleDown))
    .with_label(|_| "composite: Slotine–Li composite adaptation, joint space".into())
    .with_figure(
        "extra_composite",
        "Beyond the paper: Slotine–Li composite adaptation (composite)",
    )
    .requiring(crate::scenario::validate::joint_reference_check)
}

/// This file's controller.
pub fn specs() -> Vec<ControllerSpec> {
    vec![spec()]
}
