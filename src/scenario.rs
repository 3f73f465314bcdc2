//! Scenario files: the serde types, validation, overrides, and the built objects they describe.
//!
//! A scenario is TOML. Unknown keys are rejected; every key can be overridden with a dotted path
//! (`controller.scheme=xd`). Errors name the file, the line and column where known, the key and
//! what was expected. Files describe the paper's two-link arm (the model itself is N-link).

use crate::control::{CartesianController, Gains, NnConfig, NnInputs, Scheme};
use crate::model::{Arm, Link, Singularity, VecN};
use crate::nn::Activation;
use crate::plant::{ArmSpec, JointFriction, Payload, RapierArm, RapierSettings};
use crate::sim::{Event, EventKind, Loop, RunConfig, Timing};
use crate::trajectory::{Circle, JointSines, MinJerk, Sine, Trajectory};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Number of links in scenario files.
pub const LINKS: usize = 2;

/// The paper scenario, embedded so the tool runs with no file.
pub const PAPER_TOML: &str = include_str!("../scenarios/paper.toml");

/// How the links' mass is distributed.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MassModel {
    /// Point masses at the distal ends (Lewis et al.'s two-link example).
    PointMass,
    /// Uniform rods.
    UniformRod,
    /// `com_m` and `inertia_kgm2` given explicitly.
    Custom,
}

/// Rapier's solver settings.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// Solver substeps per physics step.
    #[serde(default = "default_substeps")]
    pub substeps: usize,
    /// PGS iterations per substep.
    #[serde(default = "default_pgs")]
    pub pgs_iterations: usize,
}

fn default_substeps() -> usize {
    RapierSettings::default().substeps
}
fn default_pgs() -> usize {
    RapierSettings::default().pgs_iterations
}

impl Default for SolverSpec {
    fn default() -> Self {
        Self {
            substeps: default_substeps(),
            pgs_iterations: default_pgs(),
        }
    }
}

/// `[arm]`: the true arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmFile {
    /// Mass distribution.
    pub mass_model: MassModel,
    /// Link lengths, in m.
    pub lengths_m: [f64; LINKS],
    /// Link masses, in kg.
    pub masses_kg: [f64; LINKS],
    /// Centres of mass in the link frames, in m (`custom` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub com_m: Option<[[f64; 2]; LINKS]>,
    /// Inertias about the centres of mass, in kg·m² (`custom` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia_kgm2: Option<[f64; LINKS]>,
    /// Gravity along −y, in m/s².
    pub gravity_mps2: f64,
    /// Start joint angles, in rad.
    pub q0_rad: [f64; LINKS],
    /// Start joint rates, in rad/s.
    #[serde(default)]
    pub qd0_radps: [f64; LINKS],
    /// Coulomb friction per joint, in N·m.
    #[serde(default)]
    pub coulomb_nm: [f64; LINKS],
    /// Viscous friction per joint, in N·m·s/rad.
    #[serde(default)]
    pub viscous_nms: [f64; LINKS],
    /// Lower joint limits, in rad (omit for none; use ±1e9 for a free joint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits_lower_rad: Option<[f64; LINKS]>,
    /// Upper joint limits, in rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits_upper_rad: Option<[f64; LINKS]>,
    /// Rapier solver settings.
    #[serde(default)]
    pub solver: SolverSpec,
}

/// `[model]`: what the controller believes, as changes from the true arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// Per-link factors on mass.
    pub mass_factors: [f64; LINKS],
    /// Per-link factors on inertia about the centre of mass.
    #[serde(default = "ones")]
    pub inertia_factors: [f64; LINKS],
    /// A different mass distribution for the model (e.g. point masses for a rod arm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_model: Option<MassModel>,
    /// Seeded ±p: every factor is further multiplied by a uniform draw from [1 − p, 1 + p].
    #[serde(default)]
    pub perturbation: f64,
}

fn ones() -> [f64; LINKS] {
    [1.0; LINKS]
}

/// `[trajectory]`: the desired path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrajectoryFile {
    /// Joint-space sines mapped through forward kinematics (the paper's path).
    JointSines {
        /// One sine per joint.
        joints: [Sine; LINKS],
    },
    /// A circle.
    Circle(Circle),
    /// A minimum-jerk move from the start pose's end effector to `to_m`.
    MinJerk {
        /// End point, in m.
        to_m: [f64; 2],
        /// Move time, in s.
        duration_s: f64,
    },
}

/// `[controller.nn]`: the network and its training.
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
}

fn yes() -> bool {
    true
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
    /// η of one scheme (0 for non-NN controllers).
    pub fn get(&self, s: Scheme) -> f64 {
        match s {
            Scheme::Tau => self.tau,
            Scheme::Force => self.force,
            Scheme::U => self.u,
            Scheme::Xd => self.xd,
            _ => 0.0,
        }
    }

    /// Set η of one scheme.
    pub fn set(&mut self, s: Scheme, eta: f64) {
        match s {
            Scheme::Tau => self.tau = eta,
            Scheme::Force => self.force = eta,
            Scheme::U => self.u = eta,
            Scheme::Xd => self.xd = eta,
            _ => {}
        }
    }
}

/// `[controller]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerFile {
    /// Which controller.
    pub scheme: Scheme,
    /// K_P diagonal, in 1/s².
    pub kp: [f64; LINKS],
    /// K_D diagonal, in 1/s.
    pub kd: [f64; LINKS],
    /// Low-pass cutoff of the Ë estimate, in Hz (0 for a plain difference).
    #[serde(default)]
    pub accel_filter_hz: f64,
    /// Normalised |det J| below which the damped inverse is used.
    #[serde(default = "default_det")]
    pub singular_det: f64,
    /// The network.
    pub nn: NnFile,
}

fn default_det() -> f64 {
    Singularity::default().det_threshold
}

/// `[timing]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TimingFile {
    /// Length of the run, in s.
    pub duration_s: f64,
    /// Control period, in s.
    pub control_period_s: f64,
    /// Physics step, in s.
    pub physics_dt_s: f64,
}

/// `[io]`: actuators and sensors.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct IoFile {
    /// Per-joint torque saturation, in N·m (omit for none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub torque_limit_nm: Option<[f64; LINKS]>,
    /// Control delay, in whole control periods.
    #[serde(default)]
    pub delay_periods: usize,
    /// Sensor noise on q (standard deviation), in rad.
    #[serde(default)]
    pub q_noise_rad: f64,
    /// Sensor noise on q̇ (standard deviation), in rad/s.
    #[serde(default)]
    pub qd_noise_radps: f64,
}

/// One `[[events]]` entry.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum EventFile {
    /// Attach a point mass; by default 0 kg… at the end effector of the last link.
    AttachPayload {
        /// When, in s.
        t_s: f64,
        /// Mass, in kg.
        mass_kg: f64,
        /// Link index (default: the last link).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        link: Option<usize>,
        /// Position in the link frame, in m (default: the end of the link).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        at_m: Option<[f64; 2]>,
        /// Name for a later detach (default "payload").
        #[serde(default = "default_payload_name")]
        name: String,
    },
    /// Detach a payload by name, or all.
    DetachPayload {
        /// When, in s.
        t_s: f64,
        /// Name (omit for all).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        name: Option<String>,
    },
    /// Change a joint's friction.
    SetFriction {
        /// When, in s.
        t_s: f64,
        /// Joint index.
        joint: usize,
        /// Coulomb friction, in N·m.
        #[serde(default)]
        coulomb_nm: f64,
        /// Viscous friction, in N·m·s/rad.
        #[serde(default)]
        viscous_nms: f64,
    },
    /// A constant force on the end effector for a while.
    ForcePulse {
        /// When, in s.
        t_s: f64,
        /// Force, in N.
        force_n: [f64; 2],
        /// Length, in s.
        duration_s: f64,
    },
    /// Stop NN learning.
    FreezeLearning {
        /// When, in s.
        t_s: f64,
    },
    /// Restart NN learning.
    UnfreezeLearning {
        /// When, in s.
        t_s: f64,
    },
}

fn default_payload_name() -> String {
    "payload".into()
}

impl EventFile {
    /// The event's time, in s.
    pub fn t_s(&self) -> f64 {
        match self {
            EventFile::AttachPayload { t_s, .. }
            | EventFile::DetachPayload { t_s, .. }
            | EventFile::SetFriction { t_s, .. }
            | EventFile::ForcePulse { t_s, .. }
            | EventFile::FreezeLearning { t_s }
            | EventFile::UnfreezeLearning { t_s } => *t_s,
        }
    }
}

/// A whole scenario file.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in summaries and file names.
    pub name: String,
    /// Seed of every random choice (NN start, model perturbation, sensor noise).
    pub seed: u64,
    /// The true arm.
    pub arm: ArmFile,
    /// The controller's model error.
    pub model: ModelFile,
    /// The desired path.
    pub trajectory: TrajectoryFile,
    /// The controller.
    pub controller: ControllerFile,
    /// The clock.
    pub timing: TimingFile,
    /// Actuators and sensors.
    #[serde(default)]
    pub io: IoFile,
    /// Timed events.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub events: Vec<EventFile>,
}

/// A scenario that could not be read: the message names file, place, key and expectation.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct ScenarioError(pub String);

fn err(file: &str, key: &str, expected: impl std::fmt::Display) -> ScenarioError {
    ScenarioError(format!("{file}: key `{key}`: expected {expected}"))
}

/// Parse a `--set` value: TOML if it parses as a value, else a bare string.
fn parse_value(raw: &str) -> toml::Value {
    let doc = format!("v = {raw}");
    match doc.parse::<toml::Table>() {
        Ok(mut t) => t
            .remove("v")
            .unwrap_or_else(|| toml::Value::String(raw.into())),
        Err(_) => toml::Value::String(raw.into()),
    }
}

/// Apply `key.path=value` to a TOML table, creating tables on the way.
fn apply_override(root: &mut toml::Table, file: &str, spec: &str) -> Result<(), ScenarioError> {
    let (path, raw) = spec
        .split_once('=')
        .ok_or_else(|| ScenarioError(format!("--set {spec}: expected dotted.key=value")))?;
    let keys: Vec<&str> = path.trim().split('.').collect();
    if keys.iter().any(|k| k.is_empty()) {
        return Err(ScenarioError(format!(
            "--set {spec}: empty key in `{path}`"
        )));
    }
    let mut table = root;
    for (i, k) in keys[..keys.len() - 1].iter().enumerate() {
        // Array elements can be addressed by index: events.0.t_s
        let entry = table
            .entry(k.to_string())
            .or_insert_with(|| toml::Value::Table(toml::Table::new()));
        let next = match entry {
            toml::Value::Table(t) => t,
            toml::Value::Array(a) => {
                let idx: usize = keys[i + 1]
                    .parse()
                    .map_err(|_| err(file, path, format!("an index into the array `{k}`")))?;
                let len = a.len();
                let el = a
                    .get_mut(idx)
                    .ok_or_else(|| err(file, path, format!("an index below {len} into `{k}`")))?;
                if i + 2 == keys.len() {
                    *el = parse_value(raw.trim());
                    return Ok(());
                }
                return apply_override(
                    match el {
                        toml::Value::Table(t) => t,
                        _ => return Err(err(file, path, "a table")),
                    },
                    file,
                    &format!("{}={raw}", keys[i + 2..].join(".")),
                );
            }
            _ => return Err(err(file, path, format!("`{k}` to be a table"))),
        };
        table = next;
    }
    table.insert(keys[keys.len() - 1].to_string(), parse_value(raw.trim()));
    Ok(())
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

/// Merge `over` into `base`: tables key by key, anything else replaced.
fn deep_merge(base: &mut toml::Table, over: toml::Table) {
    for (k, v) in over {
        match (base.get_mut(&k), v) {
            (Some(toml::Value::Table(b)), toml::Value::Table(o)) => deep_merge(b, o),
            (_, v) => {
                base.insert(k, v);
            }
        }
    }
}

/// Replace a table's `base = "file"` by the merged contents of that file (recursively).
fn resolve_base(
    mut table: toml::Table,
    file: &str,
    dir: &Path,
    depth: usize,
) -> Result<toml::Table, ScenarioError> {
    let Some(base) = table.remove("base") else {
        return Ok(table);
    };
    let toml::Value::String(rel) = base else {
        return Err(err(
            file,
            "base",
            "a file name (string) relative to this file",
        ));
    };
    if depth > 8 {
        return Err(err(
            file,
            "base",
            "a chain of at most 8 base files (is there a cycle?)",
        ));
    }
    let path = dir.join(&rel);
    let name = path.display().to_string();
    let text = std::fs::read_to_string(&path).map_err(|e| {
        err(
            file,
            "base",
            format!("a readable scenario file; {name}: {e}"),
        )
    })?;
    let parent: toml::Table = text
        .parse()
        .map_err(|e: toml::de::Error| ScenarioError(format!("{name}: {}", e.message().trim())))?;
    let mut merged = resolve_base(
        parent,
        &name,
        path.parent().unwrap_or(Path::new(".")),
        depth + 1,
    )?;
    deep_merge(&mut merged, table);
    Ok(merged)
}

/// 1-based line and column of a byte offset.
fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = &text[..offset.min(text.len())];
    let line = before.matches('\n').count() + 1;
    let col = before
        .rsplit('\n')
        .next()
        .map(|l| l.chars().count())
        .unwrap_or(0)
        + 1;
    (line, col)
}

impl Scenario {
    /// The built-in paper scenario.
    pub fn paper() -> Self {
        Self::parse(PAPER_TOML, "<built-in paper.toml>", &[])
            .expect("the built-in scenario is valid")
    }

    /// Read and validate a file, then apply overrides.
    ///
    /// A file may start from another with `base = "other.toml"` (relative to its own folder): its
    /// tables are merged key by key over the base's, and arrays (including `[[events]]`) replace.
    pub fn load(path: &Path, overrides: &[String]) -> Result<Self, ScenarioError> {
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path)
            .map_err(|e| ScenarioError(format!("{name}: cannot read: {e}")))?;
        Self::parse_in(&text, &name, path.parent(), overrides)
    }

    /// Parse, override and validate TOML text; `file` names it in errors. A `base` key is resolved
    /// against the current directory.
    pub fn parse(text: &str, file: &str, overrides: &[String]) -> Result<Self, ScenarioError> {
        Self::parse_in(text, file, None, overrides)
    }

    fn parse_in(
        text: &str,
        file: &str,
        dir: Option<&Path>,
        overrides: &[String],
    ) -> Result<Self, ScenarioError> {
        let located = |e: &toml::de::Error, key: Option<String>| {
            let at = e
                .span()
                .map(|s| {
                    let (l, c) = line_col(text, s.start);
                    format!(":{l}:{c}")
                })
                .unwrap_or_default();
            let key = key
                .filter(|k| k != ".")
                .map(|k| format!(" key `{k}`:"))
                .unwrap_or_default();
            ScenarioError(format!("{file}{at}:{key} {}", e.message().trim()))
        };
        let mut table: toml::Table = text.parse().map_err(|e| located(&e, None))?;
        let has_base = table.contains_key("base");
        let scenario: Scenario = if !has_base && overrides.is_empty() {
            // Straight from the text, so that type errors carry line and column.
            let de = toml::Deserializer::parse(text).map_err(|e| located(&e, None))?;
            serde_path_to_error::deserialize(de)
                .map_err(|e| located(e.inner(), Some(e.path().to_string())))?
        } else {
            if has_base {
                table = resolve_base(table, file, dir.unwrap_or(Path::new(".")), 0)?;
            }
            for o in overrides {
                apply_override(&mut table, file, o)?;
            }
            let note = match (has_base, overrides.is_empty()) {
                (true, true) => " (merged with its base)",
                (false, false) => " (after --set)",
                _ => " (merged with its base, after --set)",
            };
            serde_path_to_error::deserialize(toml::Value::Table(table)).map_err(|e| {
                ScenarioError(format!(
                    "{file}{note}: key `{}`: {}",
                    e.path(),
                    e.inner().to_string().trim()
                ))
            })?
        };
        scenario.validate(file)?;
        Ok(scenario)
    }

    /// The scenario as TOML text (after overrides), for logs.
    pub fn to_toml(&self) -> String {
        toml::to_string(self).expect("a scenario always serialises")
    }

    /// Check ranges and consistency.
    pub fn validate(&self, file: &str) -> Result<(), ScenarioError> {
        // Every number in the file must be finite: NaN would slip past every range check below.
        if let Ok(value) = toml::Value::try_from(self)
            && let Some(key) = first_non_finite(&value, "")
        {
            return Err(err(file, &key, "a finite number (not nan or inf)"));
        }
        let a = &self.arm;
        for i in 0..LINKS {
            if !(a.lengths_m[i] > 0.0 && a.lengths_m[i].is_finite()) {
                return Err(err(
                    file,
                    &format!("arm.lengths_m[{i}]"),
                    format!("a positive length in m, got {}", a.lengths_m[i]),
                ));
            }
            if !(a.masses_kg[i] > 0.0 && a.masses_kg[i].is_finite()) {
                return Err(err(
                    file,
                    &format!("arm.masses_kg[{i}]"),
                    format!("a positive mass in kg, got {}", a.masses_kg[i]),
                ));
            }
            for (key, v) in [
                ("coulomb_nm", a.coulomb_nm[i]),
                ("viscous_nms", a.viscous_nms[i]),
            ] {
                if !(v >= 0.0 && v.is_finite()) {
                    return Err(err(
                        file,
                        &format!("arm.{key}[{i}]"),
                        format!("a non-negative friction, got {v}"),
                    ));
                }
            }
            let m = &self.model;
            // A massless model cannot invert D̂*: the mass factors must be positive.
            if !(m.mass_factors[i] > 0.0) {
                return Err(err(
                    file,
                    &format!("model.mass_factors[{i}]"),
                    format!("a positive factor, got {}", m.mass_factors[i]),
                ));
            }
            if !(m.inertia_factors[i] >= 0.0) {
                return Err(err(
                    file,
                    &format!("model.inertia_factors[{i}]"),
                    format!("a non-negative factor, got {}", m.inertia_factors[i]),
                ));
            }
        }
        if a.mass_model == MassModel::Custom && (a.com_m.is_none() || a.inertia_kgm2.is_none()) {
            return Err(err(
                file,
                "arm.com_m",
                "com_m and inertia_kgm2 with mass_model = \"custom\"",
            ));
        }
        if let Some(inertia) = a.inertia_kgm2
            && inertia.iter().any(|&v| !(v >= 0.0))
        {
            return Err(err(
                file,
                "arm.inertia_kgm2",
                "non-negative inertias in kg·m²",
            ));
        }
        if a.limits_lower_rad.is_some() != a.limits_upper_rad.is_some() {
            return Err(err(
                file,
                "arm.limits_upper_rad",
                "both limits_lower_rad and limits_upper_rad, or neither",
            ));
        }
        if let (Some(lo), Some(hi)) = (a.limits_lower_rad, a.limits_upper_rad) {
            for i in 0..LINKS {
                if !(lo[i] < hi[i]) || a.q0_rad[i] < lo[i] || a.q0_rad[i] > hi[i] {
                    return Err(err(
                        file,
                        &format!("arm.limits_lower_rad[{i}]"),
                        format!(
                            "lower < upper with q0 between them, got [{}, {}] and q0 {}",
                            lo[i], hi[i], a.q0_rad[i]
                        ),
                    ));
                }
            }
        }
        if a.solver.substeps == 0 || a.solver.pgs_iterations == 0 {
            return Err(err(
                file,
                "arm.solver.substeps",
                "at least 1 substep and 1 PGS iteration",
            ));
        }
        if !(0.0..1.0).contains(&self.model.perturbation) {
            return Err(err(
                file,
                "model.perturbation",
                format!("a fraction in [0, 1), got {}", self.model.perturbation),
            ));
        }
        let t = &self.timing;
        for (key, v) in [
            ("duration_s", t.duration_s),
            ("control_period_s", t.control_period_s),
            ("physics_dt_s", t.physics_dt_s),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(err(
                    file,
                    &format!("timing.{key}"),
                    format!("a positive time in s, got {v}"),
                ));
            }
        }
        let ratio = t.control_period_s / t.physics_dt_s;
        if (ratio - ratio.round()).abs() > 1e-9 * ratio.max(1.0) || ratio.round() < 1.0 {
            return Err(err(
                file,
                "timing.control_period_s",
                format!(
                    "a whole multiple of timing.physics_dt_s ({} s), got {} s",
                    t.physics_dt_s, t.control_period_s
                ),
            ));
        }
        if t.duration_s < t.control_period_s {
            return Err(err(
                file,
                "timing.duration_s",
                "at least one control period",
            ));
        }
        let c = &self.controller;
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
        if let Some(lim) = self.io.torque_limit_nm
            && lim.iter().any(|&l| !(l > 0.0))
        {
            return Err(err(file, "io.torque_limit_nm", "positive limits in N·m"));
        }
        if self.io.q_noise_rad < 0.0 || self.io.qd_noise_radps < 0.0 {
            return Err(err(file, "io.q_noise_rad", "non-negative noise levels"));
        }
        // The desired path must stay where the arm can reach (sampled at up to 2000 instants).
        let (reach, inner) = {
            let l = self.arm.lengths_m;
            (l[0] + l[1], (l[0] - l[1]).abs())
        };
        let traj = self.trajectory();
        let samples = 2000.min((t.duration_s / t.control_period_s).round().max(1.0) as usize);
        for k in 0..=samples {
            let time = t.duration_s * k as f64 / samples as f64;
            let r = traj.sample(time).x.norm();
            if !(r <= reach && r >= inner) {
                return Err(err(
                    file,
                    "trajectory",
                    format!(
                        "a path within the arm's reach ({inner} to {reach} m from the base), but at t = {time:.3} s it is {r:.4} m away"
                    ),
                ));
            }
        }
        let control_steps = (t.duration_s / t.control_period_s).round() as usize;
        if self.controller.nn.train_delay_periods >= control_steps {
            return Err(err(
                file,
                "controller.nn.train_delay_periods",
                format!("fewer control periods than the run has ({control_steps})"),
            ));
        }
        if self.io.delay_periods >= control_steps {
            return Err(err(
                file,
                "io.delay_periods",
                format!(
                    "fewer control periods than the run has ({control_steps}), got {}",
                    self.io.delay_periods
                ),
            ));
        }
        // A detach by name must name a payload attached before it.
        let mut attached: Vec<(f64, &str)> = Vec::new();
        for e in &self.events {
            if let EventFile::AttachPayload { t_s, name, .. } = e {
                attached.push((*t_s, name));
            }
        }
        for (i, e) in self.events.iter().enumerate() {
            if let EventFile::DetachPayload { t_s, name: Some(n) } = e
                && !attached.iter().any(|(ta, na)| *na == n && ta <= t_s)
            {
                return Err(err(
                    file,
                    &format!("events[{i}].name"),
                    format!("the name of a payload attached before {t_s} s, got \"{n}\""),
                ));
            }
        }
        for (i, e) in self.events.iter().enumerate() {
            let key = format!("events[{i}].t_s");
            // An event at the very end would never act: the last control instant is before it.
            if !(e.t_s() >= 0.0 && e.t_s() < t.duration_s) {
                return Err(err(
                    file,
                    &key,
                    format!(
                        "a time within the run, from 0 to before {} s, got {}",
                        t.duration_s,
                        e.t_s()
                    ),
                ));
            }
            match e {
                EventFile::AttachPayload { mass_kg, link, .. } => {
                    if !(*mass_kg >= 0.0) {
                        return Err(err(
                            file,
                            &format!("events[{i}].mass_kg"),
                            "a non-negative mass in kg",
                        ));
                    }
                    if link.is_some_and(|l| l >= LINKS) {
                        return Err(err(
                            file,
                            &format!("events[{i}].link"),
                            format!("a link index below {LINKS}"),
                        ));
                    }
                }
                EventFile::SetFriction {
                    joint,
                    coulomb_nm,
                    viscous_nms,
                    ..
                } => {
                    if *joint >= LINKS {
                        return Err(err(
                            file,
                            &format!("events[{i}].joint"),
                            format!("a joint index below {LINKS}"),
                        ));
                    }
                    if *coulomb_nm < 0.0 || *viscous_nms < 0.0 {
                        return Err(err(
                            file,
                            &format!("events[{i}].coulomb_nm"),
                            "non-negative friction",
                        ));
                    }
                }
                EventFile::ForcePulse { duration_s, .. } if !(*duration_s > 0.0) => {
                    return Err(err(
                        file,
                        &format!("events[{i}].duration_s"),
                        "a positive duration in s",
                    ));
                }
                _ => {}
            }
        }
        let arm = self.true_arm();
        let q0 = VecN::<LINKS>::from(a.q0_rad);
        let m = arm.manipulability(&q0);
        if m < self.controller.singular_det {
            return Err(err(
                file,
                "arm.q0_rad",
                format!(
                    "a start pose away from a singular J (|sin q2| = {m:.3} is below controller.singular_det = {})",
                    self.controller.singular_det
                ),
            ));
        }
        if let TrajectoryFile::Circle(cir) = &self.trajectory
            && !(cir.radius_m > 0.0 && cir.period_s > 0.0)
        {
            return Err(err(
                file,
                "trajectory.radius_m",
                "a positive radius and period",
            ));
        }
        if let TrajectoryFile::MinJerk { duration_s, .. } = &self.trajectory
            && !(*duration_s > 0.0)
        {
            return Err(err(file, "trajectory.duration_s", "a positive move time"));
        }
        Ok(())
    }

    fn links(&self, model: MassModel, masses: [f64; LINKS]) -> Arm<LINKS> {
        let a = &self.arm;
        let links = std::array::from_fn(|i| match model {
            MassModel::PointMass => Link::point_mass(a.lengths_m[i], masses[i]),
            MassModel::UniformRod => Link::uniform_rod(a.lengths_m[i], masses[i]),
            MassModel::Custom => Link {
                length_m: a.lengths_m[i],
                mass_kg: masses[i],
                com_m: a.com_m.map(|c| c[i]).unwrap_or([a.lengths_m[i], 0.0]),
                inertia_kgm2: a.inertia_kgm2.map(|v| v[i]).unwrap_or(0.0),
            },
        });
        Arm {
            links,
            gravity_mps2: a.gravity_mps2,
        }
    }

    /// The true arm's parameters.
    pub fn true_arm(&self) -> Arm<LINKS> {
        self.links(self.arm.mass_model, self.arm.masses_kg)
    }

    /// The controller's (wrong) model of the arm.
    pub fn nominal_arm(&self) -> Arm<LINKS> {
        let m = &self.model;
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x6d6f_64656c); // "model"
        let mut draw = || {
            if m.perturbation > 0.0 {
                rng.gen_range(1.0 - m.perturbation..=1.0 + m.perturbation)
            } else {
                1.0
            }
        };
        let mf: [f64; LINKS] = std::array::from_fn(|i| m.mass_factors[i] * draw());
        let inf: [f64; LINKS] = std::array::from_fn(|i| m.inertia_factors[i] * draw());
        // The model keeps the true link geometry; a different mass model re-derives the inertia.
        let base = self.links(
            m.mass_model.unwrap_or(self.arm.mass_model),
            self.arm.masses_kg,
        );
        base.scaled(mf, inf)
    }

    /// The true plant's spec.
    pub fn arm_spec(&self) -> ArmSpec<LINKS> {
        let a = &self.arm;
        ArmSpec {
            arm: self.true_arm(),
            friction: std::array::from_fn(|i| JointFriction {
                coulomb_nm: a.coulomb_nm[i],
                viscous_nms: a.viscous_nms[i],
            }),
            limits: std::array::from_fn(|i| match (a.limits_lower_rad, a.limits_upper_rad) {
                (Some(lo), Some(hi)) => Some([lo[i], hi[i]]),
                _ => None,
            }),
            q0: VecN::from(a.q0_rad),
            qd0: VecN::from(a.qd0_radps),
        }
    }

    /// The rapier plant.
    pub fn rapier_plant(&self) -> RapierArm<LINKS> {
        RapierArm::new(
            self.arm_spec(),
            RapierSettings {
                substeps: self.arm.solver.substeps,
                pgs_iterations: self.arm.solver.pgs_iterations,
            },
        )
    }

    /// The desired path.
    pub fn trajectory(&self) -> Box<dyn Trajectory<LINKS> + Send + Sync> {
        let arm = self.true_arm();
        match &self.trajectory {
            TrajectoryFile::JointSines { joints } => Box::new(JointSines {
                arm,
                joints: *joints,
            }),
            TrajectoryFile::Circle(c) => Box::new(*c),
            TrajectoryFile::MinJerk { to_m, duration_s } => Box::new(MinJerk {
                from_m: arm.task_position(&VecN::from(self.arm.q0_rad)),
                to_m: VecN::from(*to_m),
                duration_s: *duration_s,
            }),
        }
    }

    /// The controller for `scheme` (the oracle gets the true arm).
    pub fn controller(&self, scheme: Scheme) -> CartesianController<LINKS> {
        let c = &self.controller;
        let model = if scheme == Scheme::Oracle {
            self.true_arm()
        } else {
            self.nominal_arm()
        };
        let nn = NnConfig {
            hidden: c.nn.hidden.clone(),
            activation: c.nn.activation,
            eta: c.nn.eta.get(scheme),
            alpha: c.nn.alpha,
            kp_train_factor: c.nn.kp_train_factor,
            inputs: c.nn.inputs,
            seed: self.seed,
            pause_when_saturated: c.nn.pause_when_saturated,
            train_delay_periods: c.nn.train_delay_periods,
        };
        CartesianController::new(
            scheme,
            model,
            Gains::diag(c.kp, c.kd),
            Singularity {
                det_threshold: c.singular_det,
                ..Singularity::default()
            },
            self.timing.control_period_s,
            c.accel_filter_hz,
            Some(nn),
        )
    }

    /// The runner's settings.
    pub fn run_config(&self) -> RunConfig<LINKS> {
        let arm = self.true_arm();
        let events = self
            .events
            .iter()
            .map(|e| Event {
                t_s: e.t_s(),
                kind: match e {
                    EventFile::AttachPayload {
                        mass_kg,
                        link,
                        at_m,
                        name,
                        ..
                    } => {
                        let link = link.unwrap_or(LINKS - 1);
                        EventKind::AttachPayload {
                            name: name.clone(),
                            payload: Payload {
                                link,
                                mass_kg: *mass_kg,
                                at_m: at_m.unwrap_or([arm.links[link].length_m, 0.0]),
                            },
                        }
                    }
                    EventFile::DetachPayload { name, .. } => {
                        EventKind::DetachPayload { name: name.clone() }
                    }
                    EventFile::SetFriction {
                        joint,
                        coulomb_nm,
                        viscous_nms,
                        ..
                    } => EventKind::SetFriction {
                        joint: *joint,
                        friction: JointFriction {
                            coulomb_nm: *coulomb_nm,
                            viscous_nms: *viscous_nms,
                        },
                    },
                    EventFile::ForcePulse {
                        force_n,
                        duration_s,
                        ..
                    } => EventKind::ForcePulse {
                        force_n: *force_n,
                        duration_s: *duration_s,
                    },
                    EventFile::FreezeLearning { .. } => EventKind::Learning { on: false },
                    EventFile::UnfreezeLearning { .. } => EventKind::Learning { on: true },
                },
            })
            .collect();
        RunConfig {
            name: self.name.clone(),
            timing: Timing {
                duration_s: self.timing.duration_s,
                control_period_s: self.timing.control_period_s,
                physics_dt_s: self.timing.physics_dt_s,
            },
            events,
            io: Loop {
                torque_limit_nm: VecN::from(
                    self.io.torque_limit_nm.unwrap_or([f64::INFINITY; LINKS]),
                ),
                delay_periods: self.io.delay_periods,
                q_noise_rad: self.io.q_noise_rad,
                qd_noise_radps: self.io.qd_noise_radps,
                noise_seed: self.seed ^ 0x006e_6f69_7365, // "noise"
            },
            max_error_m: arm.reach_m(),
        }
    }
}
