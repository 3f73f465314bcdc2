//! The plants a controller acts on: the true rapier2d multibody arm, and an RK4 integration of the
//! analytic model that serves as the reference and the speed limit.

use crate::model::{Arm, Link, VecN};
use nalgebra::Vector2;
use rapier2d_f64::prelude as rp;
use serde::{Deserialize, Serialize};

/// Friction at one joint: dry (Coulomb) and viscous.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct JointFriction {
    /// Coulomb (dry) friction torque, in N·m.
    #[serde(default)]
    pub coulomb_nm: f64,
    /// Viscous friction coefficient, in N·m·s/rad.
    #[serde(default)]
    pub viscous_nms: f64,
}

/// A point mass rigidly attached to a link.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Payload {
    /// Index of the link that carries it (0 is the link at the base).
    pub link: usize,
    /// Mass, in kg.
    pub mass_kg: f64,
    /// Position in the link frame (x along the link from its joint), in m.
    pub at_m: [f64; 2],
}

impl Payload {
    /// A point mass at the end effector of an arm.
    pub fn at_end_effector<const N: usize>(arm: &Arm<N>, mass_kg: f64) -> Self {
        Self {
            link: N - 1,
            mass_kg,
            at_m: [arm.links[N - 1].length_m, 0.0],
        }
    }
}

/// Everything that defines a physical arm and its start: the true parameters, not the model's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ArmSpec<const N: usize> {
    /// Link parameters and gravity.
    pub arm: Arm<N>,
    /// Friction at each joint.
    pub friction: [JointFriction; N],
    /// Optional [lower, upper] limit of each joint angle, in rad.
    pub limits: [Option<[f64; 2]>; N],
    /// Initial joint angles, in rad.
    pub q0: VecN<N>,
    /// Initial joint rates, in rad/s.
    pub qd0: VecN<N>,
}

impl<const N: usize> ArmSpec<N> {
    /// A frictionless arm without limits, starting at `q0` at rest.
    pub fn new(arm: Arm<N>, q0: VecN<N>) -> Self {
        Self {
            arm,
            friction: [JointFriction::default(); N],
            limits: [None; N],
            q0,
            qd0: VecN::zeros(),
        }
    }

    /// The arm's links with these payloads rigidly added.
    pub fn arm_with(&self, payloads: &[Payload]) -> Arm<N> {
        payloads.iter().fold(self.arm, |arm, p| {
            arm.with_point_mass(p.link, p.mass_kg, p.at_m)
        })
    }
}

/// A simulated arm: joint torques in, sensed joint and end-effector state out.
pub trait Plant<const N: usize> {
    /// Hold these joint torques, in N·m, until they are set again.
    fn set_torque(&mut self, tau_nm: &VecN<N>);
    /// Advance the simulation by `dt_s` seconds.
    fn step(&mut self, dt_s: f64);
    /// Simulated time, in s.
    fn time_s(&self) -> f64;
    /// Joint angles, in rad (unwrapped).
    fn q(&self) -> VecN<N>;
    /// Joint rates, in rad/s.
    fn qd(&self) -> VecN<N>;
    /// End-effector position, in m.
    fn ee_position(&self) -> Vector2<f64>;
    /// End-effector velocity, in m/s.
    fn ee_velocity(&self) -> Vector2<f64>;
    /// Replace the set of attached payloads; takes effect from the next step.
    fn set_payloads(&mut self, payloads: &[Payload]);
    /// Change the friction of one joint; takes effect from the next step.
    fn set_joint_friction(&mut self, joint: usize, friction: JointFriction);
    /// Hold an external force, in N, on the end effector until it is set again.
    fn set_external_force(&mut self, force_n: Vector2<f64>);
}

/// Solver settings of the rapier plant.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RapierSettings {
    /// Solver substeps per step (rapier's `num_solver_iterations`); h = dt / substeps.
    pub substeps: usize,
    /// PGS iterations inside each substep (rapier's `num_internal_pgs_iterations`).
    pub pgs_iterations: usize,
}

impl Default for RapierSettings {
    fn default() -> Self {
        // rapier's own defaults.
        Self {
            substeps: 4,
            pgs_iterations: 1,
        }
    }
}

/// The true plant: a rapier2d multibody chain in reduced coordinates with the real parameters.
///
/// Link i is a dynamic body whose origin is its proximal joint, with explicit mass properties and
/// no colliders; it never sleeps. Joint torques are applied as +τ_i on link i and −τ_i on its
/// parent (rapier has no generalized-force API). Coulomb friction and viscous damping are rapier's
/// own per-DoF constraints; rapier's default joint damping is removed.
pub struct RapierArm<const N: usize> {
    world: rp::PhysicsWorld,
    spec: ArmSpec<N>,
    /// Handles of the root (index 0) and link bodies (1..=N).
    bodies: Vec<rp::RigidBodyHandle>,
    /// Index of the multibody in the joint set.
    mb: rp::MultibodyIndex,
    /// Offset of each joint's DoF in the generalized vectors.
    dof: [usize; N],
    /// Link id of each link in the multibody.
    link_id: [usize; N],
    tau_nm: VecN<N>,
    force_n: Vector2<f64>,
    time_s: f64,
}

/// Rapier mass properties for a link (its origin at the proximal joint).
fn mass_props(link: &Link) -> rp::MassProperties {
    rp::MassProperties::new(
        rp::Vector::new(link.com_m[0], link.com_m[1]),
        link.mass_kg,
        link.inertia_kgm2,
    )
}

impl<const N: usize> RapierArm<N> {
    /// Build the multibody for `spec`, with these solver settings.
    pub fn new(spec: ArmSpec<N>, settings: RapierSettings) -> Self {
        let mut world = rp::PhysicsWorld::new();
        world.gravity = rp::Vector::new(0.0, -spec.arm.gravity_mps2);
        world.integration_parameters.num_solver_iterations = settings.substeps.max(1);
        world.integration_parameters.num_internal_pgs_iterations = settings.pgs_iterations.max(1);

        let root = world.bodies.insert(rp::RigidBodyBuilder::fixed());
        let mut bodies = vec![root];
        let mut parent = root;
        let mut anchor = 0.0;
        for i in 0..N {
            let link = &spec.arm.links[i];
            let body = world.bodies.insert(
                rp::RigidBodyBuilder::dynamic()
                    .can_sleep(false)
                    .additional_mass_properties(mass_props(link)),
            );
            let mut joint = rp::RevoluteJointBuilder::new()
                .local_anchor1(rp::Vector::new(anchor, 0.0))
                .local_anchor2(rp::Vector::ZERO);
            if let Some(lim) = spec.limits[i] {
                joint = joint.limits(lim);
            }
            world.multibody_joints.insert(parent, body, joint, true);
            bodies.push(body);
            parent = body;
            anchor = link.length_m;
        }

        let mb = world
            .multibody_joints
            .rigid_body_link(bodies[1])
            .expect("link 1 is in a multibody")
            .multibody;
        let link_ids: [usize; N] = std::array::from_fn(|i| {
            world
                .multibody_joints
                .rigid_body_link(bodies[i + 1])
                .expect("link is in the multibody")
                .id
        });
        let mut arm = Self {
            world,
            spec,
            bodies,
            mb,
            dof: [0; N],
            link_id: link_ids,
            tau_nm: VecN::zeros(),
            force_n: Vector2::zeros(),
            time_s: 0.0,
        };
        arm.init_state();
        arm
    }

    /// Collapse the fixed root, then set the start pose, rates, damping and friction.
    fn init_state(&mut self) {
        let (multibody, bodies) = (&mut self.world.multibody_joints, &mut self.world.bodies);
        let mb = multibody
            .get_multibody_mut(self.mb)
            .expect("multibody exists");
        // Before this first pass the fixed root still has free DoFs and every index is shifted.
        mb.forward_kinematics(bodies, true);
        for i in 0..N {
            self.dof[i] = mb.link(self.link_id[i]).expect("link exists").assembly_id();
        }
        let mut disp = vec![0.0; mb.ndofs()];
        for i in 0..N {
            disp[self.dof[i]] = self.spec.q0[i];
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(bodies, true);
        mb.update_rigid_bodies(bodies, true);
        mb.damping_mut().fill(0.0);
        let mut vel = mb.generalized_velocity_mut();
        for i in 0..N {
            vel[self.dof[i]] = self.spec.qd0[i];
        }
        for i in 0..N {
            self.apply_friction(i);
        }
    }

    fn multibody(&self) -> &rp::Multibody {
        self.world
            .multibody_joints
            .get_multibody(self.mb)
            .expect("multibody exists")
    }

    fn multibody_mut(&mut self) -> &mut rp::Multibody {
        self.world
            .multibody_joints
            .get_multibody_mut(self.mb)
            .expect("multibody exists")
    }

    fn apply_friction(&mut self, joint: usize) {
        let f = self.spec.friction[joint];
        let dof = self.dof[joint];
        let mb = self.multibody_mut();
        mb.damping_mut()[dof] = f.viscous_nms;
        mb.frictions_mut()[dof] = f.coulomb_nm;
    }

    /// The end-effector point in world coordinates, from the engine's pose of the last link.
    fn ee_world(&self) -> rp::Vector {
        let body = &self.world.bodies[self.bodies[N]];
        body.position()
            .transform_point(rp::Vector::new(self.spec.arm.links[N - 1].length_m, 0.0))
    }

    /// The arm as built (true parameters, start state).
    pub fn spec(&self) -> &ArmSpec<N> {
        &self.spec
    }
}

impl<const N: usize> Plant<N> for RapierArm<N> {
    fn set_torque(&mut self, tau_nm: &VecN<N>) {
        self.tau_nm = *tau_nm;
    }

    fn step(&mut self, dt_s: f64) {
        let ee = self.ee_world();
        for i in 0..N {
            // Joint torque τ_i acts +τ_i on link i and −τ_i on its parent.
            let next = if i + 1 < N { self.tau_nm[i + 1] } else { 0.0 };
            let body = &mut self.world.bodies[self.bodies[i + 1]];
            body.reset_torques(false);
            body.reset_forces(false);
            body.add_torque(self.tau_nm[i] - next, false);
        }
        if self.force_n != Vector2::zeros() {
            let body = &mut self.world.bodies[self.bodies[N]];
            body.add_force_at_point(rp::Vector::new(self.force_n.x, self.force_n.y), ee, false);
        }
        self.world.integration_parameters.dt = dt_s;
        self.world.step();
        self.time_s += dt_s;
    }

    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn q(&self) -> VecN<N> {
        let mb = self.multibody();
        VecN::from_fn(|i, _| {
            let link = mb.link(self.link_id[i]).expect("link exists");
            link.joint().coords()[2]
        })
    }

    fn qd(&self) -> VecN<N> {
        let v = self.multibody().generalized_velocity();
        VecN::from_fn(|i, _| v[self.dof[i]])
    }

    fn ee_position(&self) -> Vector2<f64> {
        let p = self.ee_world();
        Vector2::new(p.x, p.y)
    }

    fn ee_velocity(&self) -> Vector2<f64> {
        // As an encoder-based robot does: Ẋ = J(q) q̇ from the measured joint rates and the
        // (exactly known) link lengths, with the link directions read from the engine's poses. The
        // rigid bodies' own velocities lag the generalized velocities by a substep inside rapier
        // (≈ 2e-3 m/s apart at 1 ms), so they are not used.
        let qd = self.qd();
        let ee = self.ee_world();
        let mut v = Vector2::zeros();
        for i in 0..N {
            // Joint i sits at the origin of link i's body.
            let p = self.world.bodies[self.bodies[i + 1]].position().translation;
            v += Vector2::new(-(ee.y - p.y), ee.x - p.x) * qd[i];
        }
        v
    }

    fn set_payloads(&mut self, payloads: &[Payload]) {
        let arm = self.spec.arm_with(payloads);
        for i in 0..N {
            let body = &mut self.world.bodies[self.bodies[i + 1]];
            body.set_additional_mass_properties(mass_props(&arm.links[i]), false);
        }
    }

    fn set_joint_friction(&mut self, joint: usize, friction: JointFriction) {
        self.spec.friction[joint] = friction;
        self.apply_friction(joint);
    }

    fn set_external_force(&mut self, force_n: Vector2<f64>) {
        self.force_n = force_n;
    }
}

/// The reference plant: the analytic model integrated with classic fourth-order Runge–Kutta.
///
/// It models viscous joint friction and payloads exactly; it has no Coulomb friction and no joint
/// limits (both are non-smooth and belong to the engine), and [`AnalyticArm::new`] refuses them.
#[derive(Clone, Debug)]
pub struct AnalyticArm<const N: usize> {
    spec: ArmSpec<N>,
    /// The arm with the current payloads.
    arm: Arm<N>,
    q: VecN<N>,
    qd: VecN<N>,
    tau_nm: VecN<N>,
    force_n: Vector2<f64>,
    viscous: VecN<N>,
    time_s: f64,
}

/// Why an analytic plant cannot represent a spec.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum AnalyticPlantError {
    /// Coulomb friction is set on a joint.
    #[error("the RK4 reference plant has no Coulomb friction (joint {0}); use the rapier plant")]
    Coulomb(usize),
    /// A joint limit is set.
    #[error("the RK4 reference plant has no joint limits (joint {0}); use the rapier plant")]
    Limits(usize),
}

impl<const N: usize> AnalyticArm<N> {
    /// An RK4 plant for `spec`; fails if the spec asks for Coulomb friction or joint limits.
    pub fn new(spec: ArmSpec<N>) -> Result<Self, AnalyticPlantError> {
        for i in 0..N {
            if spec.friction[i].coulomb_nm != 0.0 {
                return Err(AnalyticPlantError::Coulomb(i));
            }
            if spec.limits[i].is_some() {
                return Err(AnalyticPlantError::Limits(i));
            }
        }
        Ok(Self {
            spec,
            arm: spec.arm,
            q: spec.q0,
            qd: spec.qd0,
            tau_nm: VecN::zeros(),
            force_n: Vector2::zeros(),
            viscous: VecN::from_fn(|i, _| spec.friction[i].viscous_nms),
            time_s: 0.0,
        })
    }

    /// q̈ at a state under the held torque, viscous friction and external force.
    fn accel(&self, q: &VecN<N>, qd: &VecN<N>) -> VecN<N> {
        let mut tau = self.tau_nm - self.viscous.component_mul(qd);
        if self.force_n != Vector2::zeros() {
            // τ_ext = J_eeᵀ F (eq. 3 for the position rows).
            tau += self.arm.ee_jacobian(q).transpose() * self.force_n;
        }
        self.arm.forward_dynamics(q, qd, &tau)
    }

    /// The arm with its current payloads.
    pub fn arm(&self) -> &Arm<N> {
        &self.arm
    }
}

impl<const N: usize> Plant<N> for AnalyticArm<N> {
    fn set_torque(&mut self, tau_nm: &VecN<N>) {
        self.tau_nm = *tau_nm;
    }

    fn step(&mut self, dt: f64) {
        let (q, v) = (self.q, self.qd);
        let a1 = self.accel(&q, &v);
        let (q2, v2) = (q + v * (0.5 * dt), v + a1 * (0.5 * dt));
        let a2 = self.accel(&q2, &v2);
        let (q3, v3) = (q + v2 * (0.5 * dt), v + a2 * (0.5 * dt));
        let a3 = self.accel(&q3, &v3);
        let (q4, v4) = (q + v3 * dt, v + a3 * dt);
        let a4 = self.accel(&q4, &v4);
        self.q = q + (v + v2 * 2.0 + v3 * 2.0 + v4) * (dt / 6.0);
        self.qd = v + (a1 + a2 * 2.0 + a3 * 2.0 + a4) * (dt / 6.0);
        self.time_s += dt;
    }

    fn time_s(&self) -> f64 {
        self.time_s
    }

    fn q(&self) -> VecN<N> {
        self.q
    }

    fn qd(&self) -> VecN<N> {
        self.qd
    }

    fn ee_position(&self) -> Vector2<f64> {
        self.arm.ee_position(&self.q)
    }

    fn ee_velocity(&self) -> Vector2<f64> {
        self.arm.ee_jacobian(&self.q) * self.qd
    }

    fn set_payloads(&mut self, payloads: &[Payload]) {
        self.arm = self.spec.arm_with(payloads);
    }

    fn set_joint_friction(&mut self, joint: usize, friction: JointFriction) {
        // Coulomb friction cannot be represented here; only the viscous part is taken.
        self.viscous[joint] = friction.viscous_nms;
    }

    fn set_external_force(&mut self, force_n: Vector2<f64>) {
        self.force_n = force_n;
    }
}
