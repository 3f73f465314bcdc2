//! Ranges and consistency of a scenario, one function per section. Every check names the dotted
//! key and what was expected ([`Bad`]); [`Scenario::validate`] places it in the file that set it.

// Size: 603 lines; the structural tables already have their own file (validate/structure.rs).
// The next section to move out is the controller tables' checks.
use super::schema::{EventFile, MassModel, TrajectoryFile};
use super::{SUPPORTED_LINKS, Scenario};

mod controller;
mod structure;
use controller::controller;
pub use controller::{per_link_gains, positive_gains};

/// A value a check refused: its dotted key (`arm.lengths_m[1]`) and what is wrong with it.
#[derive(Clone, Debug, PartialEq)]
pub struct Bad {
    /// The dotted key, as in the file.
    pub key: String,
    /// What is wrong, in words ("expected a positive length in m, got 0").
    pub message: String,
}

impl Bad {
    /// A refused value at `key`, with the message as given (not prefixed by "expected").
    pub fn said(key: impl Into<String>, message: impl std::fmt::Display) -> Self {
        Self {
            key: key.into(),
            message: message.to_string(),
        }
    }
}

/// The outcome of a check.
pub type Check = std::result::Result<(), Bad>;

/// A refused value at `key`.
pub fn bad(key: impl Into<String>, expected: impl std::fmt::Display) -> Bad {
    Bad::said(key, format!("expected {expected}"))
}

/// The dotted key of the first NaN or infinite float in a TOML value, if any.
fn first_non_finite(v: &toml::Value, path: &str) -> Option<String> {
    let join = |k: &str| {
        if path.is_empty() {
            k.to_string()
        } else {
            format!("{path}.{k}")
        }
    };
    match v {
        toml::Value::Float(x) if !x.is_finite() => Some(path.to_string()),
        toml::Value::Table(t) => t.iter().find_map(|(k, v)| first_non_finite(v, &join(k))),
        toml::Value::Array(a) => a
            .iter()
            .enumerate()
            .find_map(|(i, v)| first_non_finite(v, &format!("{path}[{i}]"))),
        _ => None,
    }
}

/// Every check, in the order of the file's sections.
pub(super) fn validate(sc: &Scenario) -> Check {
    // Every number in the file must be finite: NaN would slip past every range check below.
    if let Some(key) = first_non_finite(&toml::Value::Table(sc.to_table()), "") {
        return Err(bad(&key, "a finite number (not nan or inf)"));
    }
    name(sc)?;
    links(sc)?;
    arm(sc)?;
    structure::structure(sc)?;
    model(sc)?;
    timing(sc)?;
    limits(sc)?;
    controller(sc)?;
    io(sc)?;
    trajectory(sc)?;
    events(sc)?;
    start_pose(sc)?;
    Ok(())
}

/// For the joint-space baselines: inverse kinematics on the start pose's elbow branch must follow
/// the path away from a singular J (sampled at up to 2000 instants), or q̇_d = J⁻¹Ẋ_d is lost.
pub(super) fn joint_reference(sc: &Scenario) -> Check {
    joint_reference_check(sc)
}

/// The check of [`joint_reference`], for a controller's spec to require.
pub fn joint_reference_check(sc: &Scenario) -> Check {
    crate::with_links!(sc.links(), |N| joint_reference_on::<N>(sc))
}

fn joint_reference_on<const N: usize>(sc: &Scenario) -> Check {
    let arm = sc.true_arm::<N>();
    // The very reference the baselines track.
    let mut reference =
        crate::control::reference::JointReference::new(&sc.q0::<N>(), sc.singularity());
    let traj = sc.trajectory::<N>();
    let t = &sc.timing;
    let samples = 2000.min(control_steps(sc).max(1));
    for k in 0..=samples {
        let time = t.duration_s * k as f64 / samples as f64;
        let m = reference.sample(&arm, &traj.sample(time));
        if m.singular || m.clamped {
            return Err(bad(
                "trajectory",
                format!(
                    "a path the joint-space controllers (adaptive, lewis) can follow by inverse kinematics on the start pose's elbow branch, away from a singular J (|sin q2| ≥ controller.singular_det = {}), but at t = {time:.3} s |sin q2| = {:.5}",
                    sc.controller.singular_det,
                    arm.manipulability(&m.q)
                ),
            ));
        }
    }
    Ok(())
}

/// A network of `weights` weights within `[limits]` (`what` says how its size was given), or an
/// error naming `key`.
pub fn within_weight_limit(sc: &Scenario, key: &str, weights: f64, what: &str) -> Check {
    let max = sc.limits.max_nn_weights;
    if weights <= max {
        return Ok(());
    }
    Err(bad(
        key,
        format!(
            "a network of at most limits.max_nn_weights = {max} weights, but {what} make {weights} (raise limits.max_nn_weights if you mean it)"
        ),
    ))
}

/// A delay of `periods` control periods (at `key`) within `limits.max_delay_periods`.
pub fn within_delay_limit(sc: &Scenario, key: &str, periods: usize) -> Check {
    let max = sc.limits.max_delay_periods;
    if periods as f64 <= max {
        return Ok(());
    }
    Err(bad(
        key,
        format!(
            "at most limits.max_delay_periods = {max} control periods of delay (each is buffered up front), got {periods} (raise limits.max_delay_periods if you mean it)"
        ),
    ))
}

/// A non-negative value, or an error naming `key`.
pub(crate) fn non_negative(key: &str, v: f64, what: &str) -> Check {
    if v >= 0.0 && v.is_finite() {
        Ok(())
    } else {
        Err(bad(key, format!("a non-negative {what}, got {v}")))
    }
}

/// The number of links: one armlab is compiled for, and every per-link array of that length
/// (φ keys of the path only with 3 links, where the task space has φ).
fn links(sc: &Scenario) -> Check {
    let a = &sc.arm;
    let n = sc.links();
    let (key, from) = match a.links {
        Some(_) => ("arm.links", format!("arm.links = {n}")),
        None => ("arm.lengths_m", format!("arm.lengths_m has {n} values")),
    };
    if !SUPPORTED_LINKS.contains(&n) {
        return Err(bad(
            key,
            format!(
                "an arm of {SUPPORTED_LINKS:?} links (one value per link in arm.lengths_m), got {n}"
            ),
        ));
    }
    let opt = |v: &Option<Vec<f64>>| v.as_ref().map(Vec::len);
    let mut arrays: Vec<(&str, Option<usize>)> = vec![
        ("arm.lengths_m", Some(a.lengths_m.len())),
        ("arm.masses_kg", Some(a.masses_kg.len())),
        ("arm.com_m", a.com_m.as_ref().map(Vec::len)),
        ("arm.inertia_kgm2", opt(&a.inertia_kgm2)),
        ("arm.q0_rad", Some(a.q0_rad.len())),
        ("arm.qd0_radps", Some(a.qd0_radps.len())),
        ("arm.coulomb_nm", Some(a.coulomb_nm.len())),
        ("arm.viscous_nms", Some(a.viscous_nms.len())),
        ("arm.limits_lower_rad", opt(&a.limits_lower_rad)),
        ("arm.limits_upper_rad", opt(&a.limits_upper_rad)),
        ("model.mass_factors", Some(sc.model.mass_factors.len())),
        (
            "model.inertia_factors",
            Some(sc.model.inertia_factors.len()),
        ),
        ("controller.kp", Some(sc.controller.kp.len())),
        ("controller.kd", Some(sc.controller.kd.len())),
        ("io.torque_limit_nm", opt(&sc.io.torque_limit_nm)),
    ];
    if let TrajectoryFile::JointSines { joints } = &sc.trajectory {
        arrays.push(("trajectory.joints", Some(joints.len())));
    }
    for (k, len) in arrays {
        if let Some(len) = len
            && len != n
        {
            return Err(bad(
                k,
                format!("exactly {n} values, one per link ({from}), got {len}"),
            ));
        }
    }
    let phi_key = match &sc.trajectory {
        TrajectoryFile::Circle(c) if c.sets_phi() => Some("trajectory.phi_rad"),
        TrajectoryFile::MinJerk {
            to_phi_rad: Some(_),
            ..
        } => Some("trajectory.to_phi_rad"),
        _ => None,
    };
    if let Some(k) = phi_key
        && n < 3
    {
        return Err(bad(
            k,
            format!("no φ on a {n}-link arm (its task space is (x, y); φ needs 3 links)"),
        ));
    }
    Ok(())
}

/// `[arm]`: positive lengths and masses, non-negative friction, consistent limits and solver.
fn arm(sc: &Scenario) -> Check {
    let a = &sc.arm;
    for i in 0..sc.links() {
        if !(a.lengths_m[i] > 0.0 && a.lengths_m[i].is_finite()) {
            return Err(bad(
                format!("arm.lengths_m[{i}]"),
                format!("a positive length in m, got {}", a.lengths_m[i]),
            ));
        }
        if !(a.masses_kg[i] > 0.0 && a.masses_kg[i].is_finite()) {
            return Err(bad(
                format!("arm.masses_kg[{i}]"),
                format!("a positive mass in kg, got {}", a.masses_kg[i]),
            ));
        }
        non_negative(&format!("arm.coulomb_nm[{i}]"), a.coulomb_nm[i], "friction")?;
        non_negative(
            &format!("arm.viscous_nms[{i}]"),
            a.viscous_nms[i],
            "friction",
        )?;
    }
    if a.mass_model == MassModel::Custom && (a.com_m.is_none() || a.inertia_kgm2.is_none()) {
        return Err(bad(
            "arm.com_m",
            "com_m and inertia_kgm2 with mass_model = \"custom\"",
        ));
    }
    if let Some(inertia) = &a.inertia_kgm2
        && inertia.iter().any(|&v| !(v >= 0.0))
    {
        return Err(bad("arm.inertia_kgm2", "non-negative inertias in kg·m²"));
    }
    if a.limits_lower_rad.is_some() != a.limits_upper_rad.is_some() {
        return Err(bad(
            "arm.limits_upper_rad",
            "both limits_lower_rad and limits_upper_rad, or neither",
        ));
    }
    if let (Some(lo), Some(hi)) = (&a.limits_lower_rad, &a.limits_upper_rad) {
        for i in 0..sc.links() {
            if !(lo[i] < hi[i]) || a.q0_rad[i] < lo[i] || a.q0_rad[i] > hi[i] {
                return Err(bad(
                    format!("arm.limits_lower_rad[{i}]"),
                    format!(
                        "lower < upper with q0 between them, got [{}, {}] and q0 {}",
                        lo[i], hi[i], a.q0_rad[i]
                    ),
                ));
            }
        }
    }
    if a.solver.substeps == 0 || a.solver.pgs_iterations == 0 {
        return Err(bad(
            "arm.solver.substeps",
            "at least 1 substep and 1 PGS iteration",
        ));
    }
    Ok(())
}

/// `[model]`: positive mass factors (a massless model cannot invert D̂*), a perturbation below 1.
fn model(sc: &Scenario) -> Check {
    let m = &sc.model;
    for i in 0..sc.links() {
        if !(m.mass_factors[i] > 0.0) {
            return Err(bad(
                format!("model.mass_factors[{i}]"),
                format!("a positive factor, got {}", m.mass_factors[i]),
            ));
        }
        if !(m.inertia_factors[i] >= 0.0) {
            return Err(bad(
                format!("model.inertia_factors[{i}]"),
                format!("a non-negative factor, got {}", m.inertia_factors[i]),
            ));
        }
    }
    if !(0.0..1.0).contains(&m.perturbation) {
        return Err(bad(
            "model.perturbation",
            format!("a fraction in [0, 1), got {}", m.perturbation),
        ));
    }
    Ok(())
}

/// `[timing]`: positive times, a control period that is a whole number of physics steps.
fn timing(sc: &Scenario) -> Check {
    let t = &sc.timing;
    for (key, v) in [
        ("duration_s", t.duration_s),
        ("control_period_s", t.control_period_s),
        ("physics_dt_s", t.physics_dt_s),
    ] {
        if !(v > 0.0 && v.is_finite()) {
            return Err(bad(
                format!("timing.{key}"),
                format!("a positive time in s, got {v}"),
            ));
        }
    }
    let ratio = t.control_period_s / t.physics_dt_s;
    if (ratio - ratio.round()).abs() > 1e-9 * ratio.max(1.0) || ratio.round() < 1.0 {
        return Err(bad(
            "timing.control_period_s",
            format!(
                "a whole multiple of timing.physics_dt_s ({} s), got {} s",
                t.physics_dt_s, t.control_period_s
            ),
        ));
    }
    if t.duration_s < t.control_period_s {
        return Err(bad("timing.duration_s", "at least one control period"));
    }
    Ok(())
}

/// The name becomes part of file names (`NAME_u.mcap`): it must not be empty or too long.
fn name(sc: &Scenario) -> Check {
    let n = &sc.name;
    if n.trim().is_empty() || n.chars().count() > 100 || n.chars().any(char::is_control) {
        return Err(bad(
            "name",
            format!("a short, printable name (1 to 100 characters), got {n:?}"),
        ));
    }
    Ok(())
}

/// `[limits]`, and the run's size against them: steps, network weights, events.
fn limits(sc: &Scenario) -> Check {
    let l = &sc.limits;
    for (key, v) in [
        ("max_physics_steps", l.max_physics_steps),
        ("max_nn_weights", l.max_nn_weights),
        ("max_events", l.max_events),
        ("max_delay_periods", l.max_delay_periods),
        ("max_solver_iterations", l.max_solver_iterations),
        (
            "max_solver_iterations_per_period",
            l.max_solver_iterations_per_period,
        ),
    ] {
        if !(v >= 1.0) {
            return Err(bad(
                format!("limits.{key}"),
                format!("a count ≥ 1, got {v}"),
            ));
        }
    }
    let t = &sc.timing;
    let steps = t.duration_s / t.physics_dt_s;
    if !(steps <= l.max_physics_steps) {
        return Err(bad(
            "timing.duration_s / timing.physics_dt_s",
            format!(
                "at most limits.max_physics_steps = {} physics steps, but {:?} s at {:?} s per step is {steps} (raise limits.max_physics_steps if you mean it)",
                l.max_physics_steps, t.duration_s, t.physics_dt_s
            ),
        ));
    }
    // The solver's work, in the whole run and between two control instants (where a signal is
    // answered): substeps and PGS iterations multiply the cost of every step.
    let solver = &sc.arm.solver;
    let per_step = solver.substeps as f64 * solver.pgs_iterations as f64;
    // The key of the larger factor, whose origin the message names.
    let key = if solver.substeps >= solver.pgs_iterations {
        "arm.solver.substeps"
    } else {
        "arm.solver.pgs_iterations"
    };
    if !(steps * per_step <= l.max_solver_iterations) {
        return Err(bad(
            key,
            format!(
                "at most limits.max_solver_iterations = {} solver iterations, but {steps} physics steps × {} substeps × {} PGS iterations is {} (raise limits.max_solver_iterations if you mean it)",
                l.max_solver_iterations,
                solver.substeps,
                solver.pgs_iterations,
                steps * per_step
            ),
        ));
    }
    let per_period = (t.control_period_s / t.physics_dt_s).ceil().max(1.0) * per_step;
    if !(per_period <= l.max_solver_iterations_per_period) {
        return Err(bad(
            key,
            format!(
                "at most limits.max_solver_iterations_per_period = {} solver iterations per control period (a signal is answered between periods), but {} substeps × {} PGS iterations in each of the period's {} physics steps is {per_period} (raise limits.max_solver_iterations_per_period if you mean it)",
                l.max_solver_iterations_per_period,
                solver.substeps,
                solver.pgs_iterations,
                (t.control_period_s / t.physics_dt_s).ceil().max(1.0)
            ),
        ));
    }
    if !(sc.events.len() as f64 <= l.max_events) {
        return Err(bad(
            "events",
            format!(
                "at most limits.max_events = {} events, got {}",
                l.max_events,
                sc.events.len()
            ),
        ));
    }
    Ok(())
}

/// The number of control instants of a run.
pub(crate) fn control_steps(sc: &Scenario) -> usize {
    (sc.timing.duration_s / sc.timing.control_period_s).round() as usize
}

/// `[io]`: positive torque limits, non-negative noise, a delay shorter than the run.
fn io(sc: &Scenario) -> Check {
    let io = &sc.io;
    if let Some(lim) = &io.torque_limit_nm
        && lim.iter().any(|&l| !(l > 0.0))
    {
        return Err(bad("io.torque_limit_nm", "positive limits in N·m"));
    }
    non_negative("io.q_noise_rad", io.q_noise_rad, "noise level")?;
    non_negative("io.qd_noise_radps", io.qd_noise_radps, "noise level")?;
    within_delay_limit(sc, "io.delay_periods", io.delay_periods)?;
    let steps = control_steps(sc);
    if io.delay_periods >= steps {
        return Err(bad(
            "io.delay_periods",
            format!(
                "fewer control periods than the run has ({steps}), got {}",
                io.delay_periods
            ),
        ));
    }
    let per_period = (sc.timing.control_period_s / sc.timing.physics_dt_s).round() as usize;
    if io.delay_steps >= per_period {
        return Err(bad(
            "io.delay_steps",
            format!(
                "fewer physics steps than a control period has ({per_period}; whole periods go in io.delay_periods), got {}",
                io.delay_steps
            ),
        ));
    }
    Ok(())
}

/// `[trajectory]`: positive sizes and times, and a path that stays within the arm's reach
/// (sampled at up to 2000 instants).
fn trajectory(sc: &Scenario) -> Check {
    match &sc.trajectory {
        TrajectoryFile::Circle(cir) if !(cir.radius_m > 0.0 && cir.period_s > 0.0) => {
            return Err(bad("trajectory.radius_m", "a positive radius and period"));
        }
        TrajectoryFile::MinJerk { duration_s, .. } if !(*duration_s > 0.0) => {
            return Err(bad("trajectory.duration_s", "a positive move time"));
        }
        _ => {}
    }
    crate::with_links!(sc.links(), |N| within_reach::<N>(sc))
}

/// The path within reach: X itself for 2 links; for 3, the wrist point X − l3 (cos φ, sin φ),
/// which the first two links must reach.
fn within_reach<const N: usize>(sc: &Scenario) -> Check {
    let l = &sc.arm.lengths_m;
    let (reach, inner) = (l[0] + l[1], (l[0] - l[1]).abs());
    let traj = sc.trajectory::<N>();
    let t = &sc.timing;
    let samples = 2000.min(control_steps(sc).max(1));
    for k in 0..=samples {
        let time = t.duration_s * k as f64 / samples as f64;
        let x = traj.sample(time).x;
        let (mut wx, mut wy) = (x[0], x[1]);
        if N == 3 {
            wx -= l[2] * x[2].cos();
            wy -= l[2] * x[2].sin();
        }
        let r = wx.hypot(wy);
        if !(r <= reach && r >= inner) {
            let what = if N == 3 {
                "a path whose wrist point X − l3 (cos φ, sin φ) stays within the first two links' reach"
            } else {
                "a path within the arm's reach"
            };
            return Err(bad(
                "trajectory",
                format!(
                    "{what} ({inner} to {reach} m from the base), but at t = {time:.3} s it is {r:.4} m away"
                ),
            ));
        }
    }
    Ok(())
}

/// `[[events]]`: times within the run, valid links and joints, and detaches of attached payloads.
fn events(sc: &Scenario) -> Check {
    let duration = sc.timing.duration_s;
    for (i, e) in sc.events.iter().enumerate() {
        // An event at the very end would never act: the last control instant is before it.
        if !(e.t_s() >= 0.0 && e.t_s() < duration) {
            return Err(bad(
                format!("events[{i}].t_s"),
                format!(
                    "a time within the run, from 0 to before {duration} s, got {}",
                    e.t_s()
                ),
            ));
        }
        event(sc, i, e)?;
    }
    Ok(())
}

/// One event's own fields.
fn event(sc: &Scenario, i: usize, e: &EventFile) -> Check {
    let key = |k: &str| format!("events[{i}].{k}");
    match e {
        EventFile::AttachPayload { mass_kg, link, .. } => {
            non_negative(&key("mass_kg"), *mass_kg, "mass in kg")?;
            let n = sc.links();
            if link.is_some_and(|l| l >= n) {
                return Err(bad(key("link"), format!("a link index below {n}")));
            }
        }
        EventFile::DetachPayload { t_s, name: Some(n) } => {
            // A detach by name must name a payload attached before it.
            let attached = sc.events.iter().any(|a| {
                matches!(a, EventFile::AttachPayload { t_s: ta, name, .. } if name == n && ta <= t_s)
            });
            if !attached {
                return Err(bad(
                    key("name"),
                    format!("the name of a payload attached before {t_s} s, got \"{n}\""),
                ));
            }
        }
        EventFile::SetFriction {
            joint,
            coulomb_nm,
            viscous_nms,
            ..
        } => {
            let n = sc.links();
            if *joint >= n {
                return Err(bad(key("joint"), format!("a joint index below {n}")));
            }
            non_negative(&key("coulomb_nm"), *coulomb_nm, "friction")?;
            non_negative(&key("viscous_nms"), *viscous_nms, "friction")?;
        }
        EventFile::ForcePulse { duration_s, .. } if !(*duration_s > 0.0) => {
            return Err(bad(key("duration_s"), "a positive duration in s"));
        }
        _ => {}
    }
    Ok(())
}

/// The start pose must be away from a singular J.
fn start_pose(sc: &Scenario) -> Check {
    let m = crate::with_links!(sc.links(), |N| sc
        .true_arm::<N>()
        .manipulability(&sc.q0::<N>()));
    if m < sc.controller.singular_det {
        return Err(bad(
            "arm.q0_rad",
            format!(
                "a start pose away from a singular J (|sin q2| = {m:.3} is below controller.singular_det = {})",
                sc.controller.singular_det
            ),
        ));
    }
    Ok(())
}
