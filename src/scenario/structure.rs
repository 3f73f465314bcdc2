//! The `[arm]` sub-tables of the structural effects (serde types), and the plant's
//! [`Structure`] they build. Validation is in `validate/structure.rs`.
//!
//! ```toml
//! [arm.flexible_joints]        # a rotor and gear per joint, a spring K to the link
//! stiffness_nm_per_rad = [2000.0, 1000.0]
//! damping_nms = [2.0, 1.0]     # default 0
//! rotor_inertia_kgm2 = [2e-4, 2e-4]
//! gear_ratio = [50.0, 50.0]
//! gear_inertia_kgm2 = [1e-2, 1e-2]   # default 2% of n² J_m
//! measure = "link"             # or "rotor": the encoders read θ_m / n
//!
//! [arm.backlash]               # the same drive, a dead band ±δ to the link
//! half_gap_rad = [0.01, 0.01]
//! # rotor_inertia_kgm2, gear_ratio, gear_inertia_kgm2, measure as above
//!
//! [arm.pendulum]               # a point mass on a free joint at the tool
//! mass_kg = 0.5
//! length_m = 0.4
//! damping_nms = 0.0            # default 0
//! start_rad = 0.0              # from the downward vertical, default 0
//!
//! [arm.contact]                # a fixed wall, a ball on the tool, Coulomb friction
//! wall_point_m = [1.2, 1.0]
//! wall_normal = [-1.0, 0.0]    # towards the arm's side
//! wall_half_length_m = 1.0     # default 1
//! wall_thickness_m = 0.1       # default 0.1
//! tool_radius_m = 0.02         # default 0.02
//! friction = 0.3               # μ, default 0.3
//!
//! [arm.flexible_links]         # every link k uniform-rod segments with springs EI k / L
//! segments = 4
//! bending_stiffness_nm2 = [500.0, 200.0]
//! damping_nms = [0.1, 0.1]     # default 0
//!
//! [arm.armature]               # rotor inertia n² J_m on each joint, rigid
//! rotor_inertia_kgm2 = [2e-4, 2e-4]
//! gear_ratio = [50.0, 50.0]    # default 1
//! ```

use super::Scenario;
use crate::plant::{Contact, Coupling, Drive, FlexibleLinks, Measure, Pendulum, Structure};
use serde::{Deserialize, Serialize};

/// The default gear-output inertia, as a fraction of the rotor's reflected inertia n² J_m.
///
/// The engine needs it positive (gear output and link turn about one point; a massless output
/// would make their two DoFs move one body). Below about 1% rapier's one PGS iteration per
/// substep solves the gear's coupling and a loaded dead band's stop together only loosely
/// (measured on the paper's arm: 1.1e-2 rad past a ±0.05 rad band at 0.2%, 1.8e-3 rad at 2%;
/// tests/flexible_joints.rs). 2% is of the order of a harmonic drive's output side.
pub const GEAR_INERTIA_FRACTION: f64 = 0.02;

/// `[arm.flexible_joints]`: a rotor and gear behind each joint and a torsional spring to the link.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlexibleJointsFile {
    /// K per joint, in N·m/rad (link side).
    pub stiffness_nm_per_rad: Vec<f64>,
    /// D per joint, in N·m·s/rad (default: none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub damping_nms: Vec<f64>,
    /// Rotor inertia J_m per joint, in kg·m² (motor side).
    pub rotor_inertia_kgm2: Vec<f64>,
    /// Gear ratio n per joint.
    pub gear_ratio: Vec<f64>,
    /// Gear-output inertia per joint, in kg·m² (default: [`GEAR_INERTIA_FRACTION`] of n² J_m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gear_inertia_kgm2: Option<Vec<f64>>,
    /// Which angle the encoders read (default: the link's).
    #[serde(default)]
    pub measure: Measure,
}

/// `[arm.backlash]`: the drive of `[arm.flexible_joints]` with a dead band in place of the spring.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BacklashFile {
    /// δ per joint, in rad: the link turns freely within ±δ of the gear output.
    pub half_gap_rad: Vec<f64>,
    /// Rotor inertia J_m per joint, in kg·m² (motor side).
    pub rotor_inertia_kgm2: Vec<f64>,
    /// Gear ratio n per joint.
    pub gear_ratio: Vec<f64>,
    /// Gear-output inertia per joint, in kg·m² (default: [`GEAR_INERTIA_FRACTION`] of n² J_m).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gear_inertia_kgm2: Option<Vec<f64>>,
    /// Which angle the encoders read (default: the link's).
    #[serde(default)]
    pub measure: Measure,
}

/// `[arm.pendulum]`: a point mass on a massless rod, hung from the tool by a free joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PendulumFile {
    /// Bob mass, in kg.
    pub mass_kg: f64,
    /// Rod length, in m.
    pub length_m: f64,
    /// Viscous damping at the pivot, in N·m·s/rad (default 0).
    #[serde(default)]
    pub damping_nms: f64,
    /// Start angle from the downward vertical, in rad (default 0: hanging).
    #[serde(default)]
    pub start_rad: f64,
}

/// `[arm.contact]`: a fixed wall the tool's ball touches, with Coulomb friction.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactFile {
    /// A point on the wall's surface, in m.
    #[serde(deserialize_with = "crate::exact::array")]
    pub wall_point_m: [f64; 2],
    /// The surface's outward normal, towards the arm's side (any length but 0).
    #[serde(deserialize_with = "crate::exact::array")]
    pub wall_normal: [f64; 2],
    /// Half the wall's length along its surface, in m (default 1).
    #[serde(default = "default_half_length")]
    pub wall_half_length_m: f64,
    /// The wall's thickness behind the surface, in m (default 0.1).
    #[serde(default = "default_thickness")]
    pub wall_thickness_m: f64,
    /// The tool ball's radius, in m (default 0.02).
    #[serde(default = "default_tool_radius")]
    pub tool_radius_m: f64,
    /// Coulomb friction coefficient μ (default 0.3).
    #[serde(default = "default_friction")]
    pub friction: f64,
}

fn default_half_length() -> f64 {
    1.0
}
fn default_thickness() -> f64 {
    0.1
}
fn default_tool_radius() -> f64 {
    0.02
}
fn default_friction() -> f64 {
    0.3
}

/// `[arm.flexible_links]`: every link made of k uniform-rod segments joined by springs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FlexibleLinksFile {
    /// Segments per link, k (2 to [`MAX_SEGMENTS`]).
    pub segments: usize,
    /// EI per link, in N·m²; each inner joint gets K = EI k / L.
    pub bending_stiffness_nm2: Vec<f64>,
    /// Viscous damping at each inner joint, per link, in N·m·s/rad (default: none).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub damping_nms: Vec<f64>,
}

/// The most segments a flexible link may have (so that N (k − 1) inner joints fit
/// [`crate::plant::MAX_SEGMENT_JOINTS`] for three links).
pub const MAX_SEGMENTS: usize = 9;

/// `[arm.armature]`: rotor inertia reflected to each joint, n² J_m, on a rigid joint.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArmatureFile {
    /// Rotor inertia J_m per joint, in kg·m².
    pub rotor_inertia_kgm2: Vec<f64>,
    /// Gear ratio n per joint (default 1).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub gear_ratio: Vec<f64>,
}

/// The rotor keys that `[arm.flexible_joints]` and `[arm.backlash]` share.
pub(crate) struct RotorKeys<'a> {
    pub(crate) jm: &'a [f64],
    pub(crate) n: &'a [f64],
    pub(crate) jg: &'a Option<Vec<f64>>,
    pub(crate) measure: Measure,
}

impl FlexibleJointsFile {
    /// Its rotor keys.
    pub(crate) fn rotor(&self) -> RotorKeys<'_> {
        RotorKeys {
            jm: &self.rotor_inertia_kgm2,
            n: &self.gear_ratio,
            jg: &self.gear_inertia_kgm2,
            measure: self.measure,
        }
    }
}

impl BacklashFile {
    /// Its rotor keys.
    pub(crate) fn rotor(&self) -> RotorKeys<'_> {
        RotorKeys {
            jm: &self.rotor_inertia_kgm2,
            n: &self.gear_ratio,
            jg: &self.gear_inertia_kgm2,
            measure: self.measure,
        }
    }
}

/// `v` as N values, or zeros when it was left out.
fn or_zeros<const N: usize>(v: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| v.get(i).copied().unwrap_or(0.0))
}

/// The gear-output inertia of a drive: as given, or the default fraction of n² J_m.
fn gear_inertia<const N: usize>(given: &Option<Vec<f64>>, jm: &[f64], n: &[f64]) -> [f64; N] {
    std::array::from_fn(|i| match given {
        Some(g) => g[i],
        None => GEAR_INERTIA_FRACTION * n[i] * n[i] * jm[i],
    })
}

impl Scenario {
    /// The structural effects of the true arm, from `[arm.*]` (validated: per-link arrays of N).
    pub fn structure<const N: usize>(&self) -> Structure<N> {
        let a = &self.arm;
        let per = |v: &[f64]| Self::per_link::<N>(v);
        let drive = |r: &RotorKeys<'_>, coupling| Drive {
            rotor_inertia_kgm2: per(r.jm),
            gear_ratio: per(r.n),
            gear_inertia_kgm2: gear_inertia(r.jg, r.jm, r.n),
            coupling,
            measure: r.measure,
        };
        let drive = if let Some(f) = &a.flexible_joints {
            Some(drive(
                &f.rotor(),
                Coupling::Spring {
                    stiffness_nm_per_rad: per(&f.stiffness_nm_per_rad),
                    damping_nms: or_zeros(&f.damping_nms),
                },
            ))
        } else {
            a.backlash.as_ref().map(|b| {
                drive(
                    &b.rotor(),
                    Coupling::Backlash {
                        half_gap_rad: per(&b.half_gap_rad),
                    },
                )
            })
        };
        Structure {
            drive,
            pendulum: a.pendulum.as_ref().map(|p| Pendulum {
                mass_kg: p.mass_kg,
                length_m: p.length_m,
                damping_nms: p.damping_nms,
                start_rad: p.start_rad,
            }),
            contact: a.contact.as_ref().map(|c| Contact {
                wall_point_m: c.wall_point_m,
                wall_normal: c.wall_normal,
                wall_half_length_m: c.wall_half_length_m,
                wall_thickness_m: c.wall_thickness_m,
                tool_radius_m: c.tool_radius_m,
                friction: c.friction,
            }),
            flexible_links: a.flexible_links.as_ref().map(|f| FlexibleLinks {
                segments: f.segments,
                bending_stiffness_nm2: per(&f.bending_stiffness_nm2),
                damping_nms: or_zeros(&f.damping_nms),
            }),
            armature_kgm2: a.armature.as_ref().map(|r| {
                std::array::from_fn(|i| {
                    let n = r.gear_ratio.get(i).copied().unwrap_or(1.0);
                    n * n * r.rotor_inertia_kgm2[i]
                })
            }),
        }
    }

    /// True when the true arm has a structural effect (its log then has the hidden-state topic).
    pub fn is_structural(&self) -> bool {
        let a = &self.arm;
        a.flexible_joints.is_some()
            || a.backlash.is_some()
            || a.pendulum.is_some()
            || a.contact.is_some()
            || a.flexible_links.is_some()
            || a.armature.is_some()
    }
}
