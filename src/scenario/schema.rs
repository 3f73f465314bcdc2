//! The scenario file format: serde types, one per table. Unknown keys are refused.

use crate::arm::Singularity;
use crate::plant::RapierSettings;
use crate::trajectory::{Circle, Sine};
use serde::{Deserialize, Serialize};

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
///
/// The per-link arrays (`lengths_m`, `masses_kg`, `q0_rad`, …) give one value per link: their
/// common length is the number of links N ([`super::SUPPORTED_LINKS`]), or `links` states it.
/// Arrays left out take one default per link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmFile {
    /// The number of links (default: the length of `lengths_m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub links: Option<usize>,
    /// Mass distribution.
    pub mass_model: MassModel,
    /// Link lengths, in m.
    pub lengths_m: Vec<f64>,
    /// Link masses, in kg.
    pub masses_kg: Vec<f64>,
    /// Centres of mass in the link frames, in m (`custom` only).
    #[serde(
        default,
        skip_serializing_if = "Option::is_none",
        deserialize_with = "crate::exact::option_rows"
    )]
    pub com_m: Option<Vec<[f64; 2]>>,
    /// Inertias about the centres of mass, in kg·m² (`custom` only).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub inertia_kgm2: Option<Vec<f64>>,
    /// Gravity along −y, in m/s².
    pub gravity_mps2: f64,
    /// Start joint angles, in rad.
    pub q0_rad: Vec<f64>,
    /// Start joint rates, in rad/s (default: at rest).
    #[serde(default)]
    pub qd0_radps: Vec<f64>,
    /// Coulomb friction per joint, in N·m (default: none).
    #[serde(default)]
    pub coulomb_nm: Vec<f64>,
    /// Viscous friction per joint, in N·m·s/rad (default: none).
    #[serde(default)]
    pub viscous_nms: Vec<f64>,
    /// Lower joint limits, in rad (omit for none; use ±1e9 for a free joint).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits_lower_rad: Option<Vec<f64>>,
    /// Upper joint limits, in rad.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub limits_upper_rad: Option<Vec<f64>>,
    /// Rapier solver settings.
    #[serde(default)]
    pub solver: SolverSpec,
}

/// `[model]`: what the controller believes, as changes from the true arm.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ModelFile {
    /// Per-link factors on mass.
    pub mass_factors: Vec<f64>,
    /// Per-link factors on inertia about the centre of mass (default: 1 per link).
    #[serde(default)]
    pub inertia_factors: Vec<f64>,
    /// A different mass distribution for the model (e.g. point masses for a rod arm).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mass_model: Option<MassModel>,
    /// Seeded ±p: every factor is further multiplied by a uniform draw from [1 − p, 1 + p].
    #[serde(default)]
    pub perturbation: f64,
}

/// `[trajectory]`: the desired path.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum TrajectoryFile {
    /// Joint-space sines mapped through forward kinematics (the paper's path).
    JointSines {
        /// One sine per joint.
        joints: Vec<Sine>,
    },
    /// A circle.
    Circle(Circle),
    /// A minimum-jerk move from the start pose's end effector to `to_m`.
    MinJerk {
        /// End point, in m.
        #[serde(deserialize_with = "crate::exact::array")]
        to_m: [f64; 2],
        /// End angle φ of the last link, in rad (3 links only; default: the start pose's φ).
        #[serde(default, skip_serializing_if = "Option::is_none")]
        to_phi_rad: Option<f64>,
        /// Move time, in s.
        duration_s: f64,
    },
}

/// `[controller]`: which controller runs, the task-space gains every Cartesian controller shares,
/// and each controller's own table.
///
/// Every key but `scheme` may be left out and takes the paper scenario's value. A controller's
/// own table (`[controller.nn]`, `[controller.adaptive]`, …) is read and checked by that
/// controller's code ([`crate::registry`]), and is needed only when that controller runs: a
/// table left out takes the controller's defaults, a table given is merged over them key by key.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerFile {
    /// Which controller runs by default (`armlab run`); any registered controller's name.
    pub scheme: String,
    /// K_P diagonal, in 1/s² (default: the paper scenario's, one per task coordinate).
    #[serde(default)]
    pub kp: Vec<f64>,
    /// K_D diagonal, in 1/s (default: the paper scenario's).
    #[serde(default)]
    pub kd: Vec<f64>,
    /// Low-pass cutoff of the Ë estimate, in Hz (0 for a plain difference).
    #[serde(default)]
    pub accel_filter_hz: f64,
    /// Normalised |det J| below which the damped inverse is used.
    #[serde(default = "default_det")]
    pub singular_det: f64,
    /// Each controller's own table, by key (`nn`, `adaptive`, `lewis`, …), as written in the
    /// scenario (before any defaults), read by the registry.
    #[serde(skip)]
    pub tables: std::collections::BTreeMap<String, toml::Table>,
}

/// The paper scenario's `[controller]` gains: the defaults of a file that leaves them out.
fn paper_gains() -> &'static (Vec<f64>, Vec<f64>) {
    static GAINS: std::sync::OnceLock<(Vec<f64>, Vec<f64>)> = std::sync::OnceLock::new();
    GAINS.get_or_init(|| {
        let c = &super::Scenario::paper_text_table()["controller"];
        let get = |k: &str| -> Vec<f64> {
            c[k].as_array()
                .expect("the paper sets its gains")
                .iter()
                .map(|v| v.as_float().expect("gains are floats"))
                .collect()
        };
        (get("kp"), get("kd"))
    })
}

/// The paper's gain for task coordinate `i` (the last one for coordinates it does not have).
pub(super) fn paper_gain(kd: bool, i: usize) -> f64 {
    let g = if kd {
        &paper_gains().1
    } else {
        &paper_gains().0
    };
    g[i.min(g.len() - 1)]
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
    pub torque_limit_nm: Option<Vec<f64>>,
    /// Control delay, in whole control periods.
    #[serde(default)]
    pub delay_periods: usize,
    /// Further control delay, in physics steps (fewer than a control period has): each torque
    /// starts acting this many physics steps into its period, the previous one held until then
    /// (0: none). With `delay_periods` it gives any whole number of physics steps of delay.
    #[serde(default, skip_serializing_if = "is_zero")]
    pub delay_steps: usize,
    /// Sensor noise on q (standard deviation), in rad.
    #[serde(default)]
    pub q_noise_rad: f64,
    /// Sensor noise on q̇ (standard deviation), in rad/s.
    #[serde(default)]
    pub qd_noise_radps: f64,
}

/// `[limits]`: resource bounds a run must stay within. Each guards against a typo that would
/// take hours or gigabytes; a file can raise them explicitly (README, "Failure behaviour").
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LimitsFile {
    /// Most physics steps a run may take (duration / physics step). 1e8 steps is 27 hours
    /// simulated at 1 ms, and about 15 minutes of wall time at the measured 120 000 steps/s.
    #[serde(default = "default_max_steps")]
    pub max_physics_steps: f64,
    /// Most weights and biases a network may have. The paper's 6-8-2 has 74; 100 000 already
    /// makes the network, not the engine, the cost of every step.
    #[serde(default = "default_max_weights")]
    pub max_nn_weights: f64,
    /// Most timed events a run may have.
    #[serde(default = "default_max_events")]
    pub max_events: f64,
    /// Most control periods of delay, in `io.delay_periods` and in
    /// `controller.nn.train_delay_periods`: both buffer that many past instants up front.
    /// 10 000 is 10 s at 1 kHz.
    #[serde(
        default = "default_max_delay",
        skip_serializing_if = "is_default_max_delay"
    )]
    pub max_delay_periods: f64,
    /// Most solver iterations a run may take: physics steps × `arm.solver.substeps` ×
    /// `arm.solver.pgs_iterations`. 4e8 is the step limit at the default 4 substeps of 1 PGS
    /// iteration each.
    #[serde(
        default = "default_max_solver",
        skip_serializing_if = "is_default_max_solver"
    )]
    pub max_solver_iterations: f64,
    /// Most solver iterations between two control instants, where a signal is answered: 10 000
    /// (the default solver takes 4 per 1 ms step), a few ms of wall time.
    #[serde(
        default = "default_max_solver_period",
        skip_serializing_if = "is_default_max_solver_period"
    )]
    pub max_solver_iterations_per_period: f64,
}

// New limits are written out only when raised, so that the scenario text of a log (and a sweep's
// fingerprint) stays what it was for every file that does not set them.
fn default_max_delay() -> f64 {
    1e4
}
fn is_default_max_delay(v: &f64) -> bool {
    *v == default_max_delay()
}
fn default_max_solver() -> f64 {
    4e8
}
fn is_default_max_solver(v: &f64) -> bool {
    *v == default_max_solver()
}
fn default_max_solver_period() -> f64 {
    1e4
}
fn is_default_max_solver_period(v: &f64) -> bool {
    *v == default_max_solver_period()
}

fn is_zero(v: &usize) -> bool {
    *v == 0
}

fn default_max_steps() -> f64 {
    1e8
}
fn default_max_weights() -> f64 {
    1e5
}
fn default_max_events() -> f64 {
    1e4
}

impl Default for LimitsFile {
    fn default() -> Self {
        Self {
            max_physics_steps: default_max_steps(),
            max_nn_weights: default_max_weights(),
            max_events: default_max_events(),
            max_delay_periods: default_max_delay(),
            max_solver_iterations: default_max_solver(),
            max_solver_iterations_per_period: default_max_solver_period(),
        }
    }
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
        #[serde(
            default,
            skip_serializing_if = "Option::is_none",
            deserialize_with = "crate::exact::option"
        )]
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
        #[serde(deserialize_with = "crate::exact::array")]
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
