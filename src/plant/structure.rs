//! Structural effects of the true arm: bodies and joints the controller's rigid model does not
//! have at all (a rotor and gear behind each joint, elastic or with backlash, a pendulum at the
//! tool, a wall the tool touches, links that bend, rotor inertia). Each is built by rapier from
//! bodies, joints, springs, limits, couplings and colliders ([`super::rapier`]); none is a force
//! computed by hand.

/// Which angle the joint encoders of an arm with drives read.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Measure {
    /// The link angle q (an encoder on the link side of the gear).
    #[default]
    Link,
    /// The rotor angle divided by the gear ratio, θ = θ_m / n (an encoder on the motor, as on
    /// most real robots).
    Rotor,
}

/// How the link follows the output of its gear.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Coupling<const N: usize> {
    /// A torsional spring K with viscous damping D between gear output and link (Spong's
    /// elastic joint): τ = K (θ − q) + D (θ̇ − q̇) at the link.
    Spring {
        /// K per joint, in N·m/rad (link side).
        stiffness_nm_per_rad: [f64; N],
        /// D per joint, in N·m·s/rad.
        damping_nms: [f64; N],
    },
    /// A dead band: the link turns freely within ±δ of the gear output and is stopped by the
    /// engine's joint limit at either end.
    Backlash {
        /// δ per joint, in rad (link side).
        half_gap_rad: [f64; N],
    },
}

/// A motor and a gear behind every joint.
///
/// Each joint becomes three engine DoFs on the parent link: the rotor's angle θ_m (a body of
/// inertia J_m spinning on the parent link, so that its kinetic energy is ½ J_m (ω_parent + θ̇_m)²,
/// Tomei's full model), the gear output angle φ held at θ_m / n by rapier's DoF coupling (a
/// velocity-level equality constraint, the gear), and the link's angle against the gear output
/// (the spring or the dead band). The actuator torque τ/n acts on the rotor, so that the gear
/// hands the link τ: the controller's torque keeps its meaning.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Drive<const N: usize> {
    /// Rotor inertia J_m about its axis, in kg·m² (motor side).
    pub rotor_inertia_kgm2: [f64; N],
    /// Gear ratio n: the rotor turns n times for one turn of the gear output.
    pub gear_ratio: [f64; N],
    /// Inertia of the gear's output side, in kg·m². It must be positive: the gear output and the
    /// link turn about the same point, and with a massless output their two DoFs would move one
    /// body (a singular mass matrix).
    pub gear_inertia_kgm2: [f64; N],
    /// Spring or dead band between gear output and link.
    pub coupling: Coupling<N>,
    /// Which angle the controller reads.
    pub measure: Measure,
}

impl<const N: usize> Drive<N> {
    /// The rotor inertia reflected to the link side, n² J_m, in kg·m².
    pub fn reflected_inertia_kgm2(&self, joint: usize) -> f64 {
        self.gear_ratio[joint].powi(2) * self.rotor_inertia_kgm2[joint]
    }
}

/// A pendulum hung from the tool on a free revolute joint: a point mass on a massless rod.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pendulum {
    /// Bob mass, in kg.
    pub mass_kg: f64,
    /// Rod length, in m.
    pub length_m: f64,
    /// Viscous damping at the pivot, in N·m·s/rad.
    pub damping_nms: f64,
    /// Start angle from the downward vertical, in rad (counter-clockwise positive).
    pub start_rad: f64,
}

/// A fixed wall and a ball on the tool that touches it, with Coulomb friction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Contact {
    /// A point on the wall's surface, in m (world frame).
    pub wall_point_m: [f64; 2],
    /// The surface's outward normal (towards the side the arm works in); need not be unit length.
    pub wall_normal: [f64; 2],
    /// Half the wall's length along its surface, in m.
    pub wall_half_length_m: f64,
    /// The wall's thickness behind the surface, in m.
    pub wall_thickness_m: f64,
    /// Radius of the tool's ball, in m (its centre is the end effector).
    pub tool_radius_m: f64,
    /// Coulomb friction coefficient μ between tool and wall.
    pub friction: f64,
}

impl Contact {
    /// The unit outward normal.
    pub fn unit_normal(&self) -> [f64; 2] {
        let [x, y] = self.wall_normal;
        let n = x.hypot(y);
        [x / n, y / n]
    }

    /// The wall's centre and its rotation angle (its local y axis along the normal), in m and rad.
    pub fn wall_pose(&self) -> ([f64; 2], f64) {
        let [nx, ny] = self.unit_normal();
        let h = 0.5 * self.wall_thickness_m;
        let c = [self.wall_point_m[0] - nx * h, self.wall_point_m[1] - ny * h];
        (c, ny.atan2(nx) - std::f64::consts::FRAC_PI_2)
    }
}

/// Links that bend: each made of k rigid segments joined by torsional springs.
///
/// A beam of bending stiffness EI cut into k segments of length ℓ = L/k gets a spring of
/// K = EI / ℓ at each of its k − 1 inner joints (the moment EI κ with curvature κ = Δθ / ℓ).
/// Each segment carries 1/k of the link's mass as a uniform rod, so the link must be a uniform
/// rod (a point-mass link has no mass on its inner segments, and the segments' DoFs would move
/// nothing).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlexibleLinks<const N: usize> {
    /// Segments per link, k ≥ 2.
    pub segments: usize,
    /// EI per link, in N·m².
    pub bending_stiffness_nm2: [f64; N],
    /// Viscous damping at each inner joint, in N·m·s/rad.
    pub damping_nms: [f64; N],
}

impl<const N: usize> FlexibleLinks<N> {
    /// The spring at each inner joint of link `link` of length `length_m`: K = EI k / L, in
    /// N·m/rad.
    pub fn joint_stiffness_nm_per_rad(&self, link: usize, length_m: f64) -> f64 {
        self.bending_stiffness_nm2[link] * self.segments as f64 / length_m
    }
}

/// The most inner joints of flexible links a plant reports (k − 1 per link).
pub const MAX_SEGMENT_JOINTS: usize = 24;

/// Every structural effect of one arm; all are off by default.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Structure<const N: usize> {
    /// A rotor and gear behind each joint (flexible joints or backlash).
    pub drive: Option<Drive<N>>,
    /// A pendulum at the tool.
    pub pendulum: Option<Pendulum>,
    /// A wall the tool touches.
    pub contact: Option<Contact>,
    /// Links that bend.
    pub flexible_links: Option<FlexibleLinks<N>>,
    /// Rotor inertia reflected to each joint (n² J_m, rapier's multibody armature), in kg·m².
    pub armature_kgm2: Option<[f64; N]>,
}

impl<const N: usize> Default for Structure<N> {
    fn default() -> Self {
        Self {
            drive: None,
            pendulum: None,
            contact: None,
            flexible_links: None,
            armature_kgm2: None,
        }
    }
}

impl<const N: usize> Structure<N> {
    /// True when the arm has no structural effect (the rigid arm the model describes, up to
    /// parameters).
    pub fn is_rigid(&self) -> bool {
        *self == Self::default()
    }

    /// Segments per link (1 for rigid links).
    pub fn segments(&self) -> usize {
        self.flexible_links.map_or(1, |f| f.segments)
    }

    /// The names of the effects present, in a fixed order (for logs and captions).
    pub fn effect_names(&self) -> Vec<&'static str> {
        let mut out = Vec::new();
        match self.drive.map(|d| d.coupling) {
            Some(Coupling::Spring { .. }) => out.push("flexible_joints"),
            Some(Coupling::Backlash { .. }) => out.push("backlash"),
            None => {}
        }
        let mut add = |on: bool, name| {
            if on {
                out.push(name)
            }
        };
        add(self.pendulum.is_some(), "pendulum");
        add(self.contact.is_some(), "contact");
        add(self.flexible_links.is_some(), "flexible_links");
        add(self.armature_kgm2.is_some(), "armature");
        out
    }
}
