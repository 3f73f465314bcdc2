//! `[controller]`'s own keys: the gains the Cartesian controllers share. Each controller's own
//! table is checked by that controller's code (see [`crate::registry`]).

use super::{Check, bad};
use crate::scenario::Scenario;

/// `[controller]`: a controller name, positive gains, a filter cutoff ≥ 0, a singularity
/// threshold in (0, 1).
pub(super) fn controller(sc: &Scenario) -> Check {
    let c = &sc.controller;
    if c.scheme.trim().is_empty() {
        return Err(bad(
            "controller.scheme",
            "the name of a controller, e.g. \"tau\"",
        ));
    }
    let n = sc.links();
    positive_gains("controller.kp", &c.kp[..n.min(c.kp.len())], "1/s²")?;
    positive_gains("controller.kd", &c.kd[..n.min(c.kd.len())], "1/s")?;
    if c.accel_filter_hz < 0.0 {
        return Err(bad(
            "controller.accel_filter_hz",
            "a cutoff ≥ 0 Hz (0 for none)",
        ));
    }
    if !(c.singular_det > 0.0 && c.singular_det < 1.0) {
        return Err(bad("controller.singular_det", "a threshold in (0, 1)"));
    }
    Ok(())
}

/// Positive, finite entries of a per-joint gain, or the key of the first that is not.
pub fn positive_gains(key: &str, v: &[f64], unit: &str) -> Check {
    match v.iter().position(|&x| !(x > 0.0 && x.is_finite())) {
        Some(i) => Err(bad(
            format!("{key}[{i}]"),
            format!("a positive gain in {unit}, got {}", v[i]),
        )),
        None => Ok(()),
    }
}

/// A per-joint gain of a controller's own table: one positive, finite entry per link.
pub fn per_link_gains(sc: &Scenario, key: &str, v: &[f64], unit: &str) -> Check {
    let n = sc.links();
    if v.len() != n {
        return Err(bad(
            key,
            format!(
                "exactly {n} values, one per link (the arm has {n} links), got {}",
                v.len()
            ),
        ));
    }
    positive_gains(key, v, unit)
}
