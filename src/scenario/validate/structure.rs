//! `[arm.flexible_joints]`, `[arm.backlash]`, `[arm.pendulum]`, `[arm.contact]`,
//! `[arm.flexible_links]`, `[arm.armature]`: per-link arrays of N, positive inertias and
//! stiffnesses, and a start pose the engine can build (the tool clear of the wall).

use super::{Check, bad, non_negative};
use crate::scenario::Scenario;
use crate::scenario::schema::MassModel;
use crate::scenario::structure::{MAX_SEGMENTS, RotorKeys};

/// An array of exactly `n` values at `key`, each passing `ok` (`what` says what it must be).
fn per_link(key: &str, v: &[f64], n: usize, ok: fn(f64) -> bool, what: &str) -> Check {
    if v.len() != n {
        return Err(bad(
            key,
            format!("exactly {n} values, one per joint, got {}", v.len()),
        ));
    }
    match v.iter().position(|&x| !ok(x)) {
        Some(i) => Err(bad(format!("{key}[{i}]"), format!("{what}, got {}", v[i]))),
        None => Ok(()),
    }
}

/// As [`per_link`], for an array that may be left out (empty).
fn optional(key: &str, v: &[f64], n: usize, ok: fn(f64) -> bool, what: &str) -> Check {
    if v.is_empty() {
        Ok(())
    } else {
        per_link(key, v, n, ok, what)
    }
}

fn positive(x: f64) -> bool {
    x > 0.0
}

fn non_neg(x: f64) -> bool {
    x >= 0.0
}

/// The rotor keys shared by `[arm.flexible_joints]` and `[arm.backlash]`.
fn rotor(table: &str, r: &RotorKeys<'_>, links: usize) -> Check {
    let (jm, n, jg) = (r.jm, r.n, r.jg);
    per_link(
        &format!("{table}.rotor_inertia_kgm2"),
        jm,
        links,
        positive,
        "a positive inertia in kg·m² (a massless rotor has nothing for its torque to turn)",
    )?;
    per_link(
        &format!("{table}.gear_ratio"),
        n,
        links,
        positive,
        "a positive gear ratio",
    )?;
    if let Some(g) = jg {
        per_link(
            &format!("{table}.gear_inertia_kgm2"),
            g,
            links,
            positive,
            "a positive inertia in kg·m² (the gear output and the link turn about one point: with no inertia of its own the output adds a DoF that moves nothing)",
        )?;
    }
    Ok(())
}

/// Every structural sub-table of `[arm]`.
pub(super) fn structure(sc: &Scenario) -> Check {
    let a = &sc.arm;
    let n = sc.links();
    if a.flexible_joints.is_some() && a.backlash.is_some() {
        return Err(bad(
            "arm.backlash",
            "either [arm.flexible_joints] or [arm.backlash], not both (a spring and a dead band in series need two deflections per joint)",
        ));
    }
    if let Some(f) = &a.flexible_joints {
        let t = "arm.flexible_joints";
        per_link(
            &format!("{t}.stiffness_nm_per_rad"),
            &f.stiffness_nm_per_rad,
            n,
            positive,
            "a positive stiffness in N·m/rad",
        )?;
        optional(
            &format!("{t}.damping_nms"),
            &f.damping_nms,
            n,
            non_neg,
            "a non-negative damping in N·m·s/rad",
        )?;
        rotor(t, &f.rotor(), n)?;
    }
    if let Some(b) = &a.backlash {
        let t = "arm.backlash";
        per_link(
            &format!("{t}.half_gap_rad"),
            &b.half_gap_rad,
            n,
            |x| x > 0.0 && x < 0.5,
            "a dead band half-width in (0, 0.5) rad",
        )?;
        rotor(t, &b.rotor(), n)?;
    }
    if let Some(p) = &a.pendulum {
        if !(p.mass_kg > 0.0) {
            return Err(bad(
                "arm.pendulum.mass_kg",
                format!("a positive mass in kg, got {}", p.mass_kg),
            ));
        }
        if !(p.length_m > 0.0) {
            return Err(bad(
                "arm.pendulum.length_m",
                format!("a positive length in m, got {}", p.length_m),
            ));
        }
        non_negative(
            "arm.pendulum.damping_nms",
            p.damping_nms,
            "damping in N·m·s/rad",
        )?;
    }
    if let Some(f) = &a.flexible_links {
        let t = "arm.flexible_links";
        if !(2..=MAX_SEGMENTS).contains(&f.segments) {
            return Err(bad(
                format!("{t}.segments"),
                format!("2 to {MAX_SEGMENTS} segments per link, got {}", f.segments),
            ));
        }
        if a.mass_model != MassModel::UniformRod {
            return Err(bad(
                "arm.mass_model",
                "mass_model = \"uniform_rod\" with [arm.flexible_links] (each segment carries its share of a uniform rod; a point-mass link has no mass on its inner segments)",
            ));
        }
        per_link(
            &format!("{t}.bending_stiffness_nm2"),
            &f.bending_stiffness_nm2,
            n,
            positive,
            "a positive bending stiffness EI in N·m²",
        )?;
        optional(
            &format!("{t}.damping_nms"),
            &f.damping_nms,
            n,
            non_neg,
            "a non-negative damping in N·m·s/rad",
        )?;
    }
    if let Some(r) = &a.armature {
        let t = "arm.armature";
        per_link(
            &format!("{t}.rotor_inertia_kgm2"),
            &r.rotor_inertia_kgm2,
            n,
            non_neg,
            "a non-negative inertia in kg·m²",
        )?;
        optional(
            &format!("{t}.gear_ratio"),
            &r.gear_ratio,
            n,
            positive,
            "a positive gear ratio",
        )?;
    }
    if a.contact.is_some() {
        contact(sc)?;
    }
    Ok(())
}

/// `[arm.contact]`: a real wall and ball, and the tool clear of the wall at the start.
fn contact(sc: &Scenario) -> Check {
    let c = sc.arm.contact.as_ref().expect("checked by the caller");
    let t = "arm.contact";
    if c.wall_normal[0] == 0.0 && c.wall_normal[1] == 0.0 {
        return Err(bad(format!("{t}.wall_normal"), "a non-zero normal vector"));
    }
    for (key, v) in [
        ("wall_half_length_m", c.wall_half_length_m),
        ("wall_thickness_m", c.wall_thickness_m),
        ("tool_radius_m", c.tool_radius_m),
    ] {
        if !(v > 0.0) {
            return Err(bad(
                format!("{t}.{key}"),
                format!("a positive length in m, got {v}"),
            ));
        }
    }
    non_negative(&format!("{t}.friction"), c.friction, "friction coefficient")?;
    let ee = crate::with_links!(sc.links(), |N| {
        let p = sc.true_arm::<N>().ee_position(&sc.q0::<N>());
        [p.x, p.y]
    });
    let len = c.wall_normal[0].hypot(c.wall_normal[1]);
    let (nx, ny) = (c.wall_normal[0] / len, c.wall_normal[1] / len);
    let (dx, dy) = (ee[0] - c.wall_point_m[0], ee[1] - c.wall_point_m[1]);
    let (across, along) = (dx * nx + dy * ny, -dx * ny + dy * nx);
    let r = c.tool_radius_m;
    let inside =
        across < r && across > -c.wall_thickness_m - r && along.abs() < c.wall_half_length_m + r;
    if inside {
        return Err(bad(
            format!("{t}.wall_point_m"),
            format!(
                "a wall clear of the tool's ball at the start pose, but the end effector ({:.3}, {:.3}) m is {across:.3} m from the surface (ball radius {r} m)",
                ee[0], ee[1]
            ),
        ));
    }
    Ok(())
}
