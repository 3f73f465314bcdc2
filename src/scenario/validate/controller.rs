//! `[controller]` and the baselines' tables: gains, network, training and robust laws.

use super::{control_steps, non_negative};
use crate::control::Scheme;
use crate::error::Result;
use crate::scenario::load::err;
use crate::scenario::{LINKS, Scenario};

/// `[controller]`: positive gains, a filter cutoff ≥ 0, and a sane network and training.
pub(super) fn controller(sc: &Scenario, file: &str) -> Result<()> {
    let c = &sc.controller;
    for i in 0..LINKS {
        if !(c.kp[i] > 0.0 && c.kd[i] > 0.0) {
            return Err(err(
                file,
                &format!("controller.kp[{i}]"),
                "positive gains kp and kd",
            ));
        }
    }
    if c.accel_filter_hz < 0.0 {
        return Err(err(
            file,
            "controller.accel_filter_hz",
            "a cutoff ≥ 0 Hz (0 for none)",
        ));
    }
    if !(c.singular_det > 0.0 && c.singular_det < 1.0) {
        return Err(err(
            file,
            "controller.singular_det",
            "a threshold in (0, 1)",
        ));
    }
    let nn = &c.nn;
    if nn.hidden.is_empty() || nn.hidden.contains(&0) {
        return Err(err(
            file,
            "controller.nn.hidden",
            "one or more positive layer sizes, e.g. [8]",
        ));
    }
    if !(0.0..1.0).contains(&nn.alpha) {
        return Err(err(
            file,
            "controller.nn.alpha",
            format!("a momentum in [0, 1), got {}", nn.alpha),
        ));
    }
    for s in Scheme::NN {
        let eta = nn.eta.get(s);
        if !(eta >= 0.0 && eta.is_finite()) {
            return Err(err(
                file,
                &format!("controller.nn.eta.{s}"),
                format!("a learning rate ≥ 0, got {eta}"),
            ));
        }
    }
    if !(nn.kp_train_factor > 0.0) {
        return Err(err(
            file,
            "controller.nn.kp_train_factor",
            "a positive factor",
        ));
    }
    let r = &nn.robust;
    for (key, v) in [
        ("normalize_mu", r.normalize_mu),
        ("sigma", r.sigma),
        ("e_mod", r.e_mod),
        ("dead_zone_mps2", r.dead_zone_mps2),
    ] {
        non_negative(file, &format!("controller.nn.robust.{key}"), v, "gain")?;
    }
    if let Some(m) = r.max_weight_norm
        && !(m > 0.0)
    {
        return Err(err(
            file,
            "controller.nn.robust.max_weight_norm",
            format!("a positive norm, got {m}"),
        ));
    }
    let steps = control_steps(sc);
    if nn.train_delay_periods >= steps {
        return Err(err(
            file,
            "controller.nn.train_delay_periods",
            format!("fewer control periods than the run has ({steps})"),
        ));
    }
    Ok(())
}

/// Positive entries of a per-joint gain, or an error naming `key`.
fn positive_gains(file: &str, key: &str, v: &[f64; LINKS], unit: &str) -> Result<()> {
    match v.iter().position(|&x| !(x > 0.0 && x.is_finite())) {
        Some(i) => Err(err(
            file,
            &format!("{key}[{i}]"),
            format!("a positive gain in {unit}, got {}", v[i]),
        )),
        None => Ok(()),
    }
}

/// `[controller.adaptive]` and `[controller.lewis]`: positive feedback gains, non-negative
/// learning gains, at least one hidden unit.
pub(super) fn baselines(sc: &Scenario, file: &str) -> Result<()> {
    let a = &sc.controller.adaptive;
    non_negative(
        file,
        "controller.adaptive.gamma",
        a.gamma,
        "adaptation gain",
    )?;
    positive_gains(file, "controller.adaptive.lambda", &a.lambda, "1/s")?;
    positive_gains(file, "controller.adaptive.kd", &a.kd, "N·m·s/rad")?;
    let l = &sc.controller.lewis;
    if l.hidden == 0 {
        return Err(err(
            file,
            "controller.lewis.hidden",
            "at least one hidden unit",
        ));
    }
    for (key, v) in [
        ("f", l.f),
        ("g", l.g),
        ("kappa", l.kappa),
        ("kz", l.kz),
        ("z_bound", l.z_bound),
    ] {
        non_negative(file, &format!("controller.lewis.{key}"), v, "gain")?;
    }
    positive_gains(file, "controller.lewis.kv", &l.kv, "N·m·s/rad")?;
    positive_gains(file, "controller.lewis.lambda", &l.lambda, "1/s")
}
