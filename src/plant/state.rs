//! Reading and driving one arm of a rapier world ([`ArmBodies`]): joint state as the encoders
//! give it, the end effector, the hidden states, and the torques and forces it holds.

use super::JointFriction;
use super::bodies::{ArmBodies, Part};
use super::hidden::{Hidden, HiddenKinds};
use super::structure::Measure;
use crate::arm::VecN;
use nalgebra::Vector2;
use rapier2d_f64::prelude as rp;

impl<const N: usize> ArmBodies<N> {
    fn multibody<'w>(&self, world: &'w rp::PhysicsWorld) -> &'w rp::Multibody {
        world
            .multibody_joints
            .get_multibody(self.mb)
            .expect("multibody exists")
    }

    /// The angle of the joint that carries `p`, in rad (unwrapped).
    fn coord(mb: &rp::Multibody, p: &Part) -> f64 {
        mb.link(p.link).expect("link exists").joint().coords()[2]
    }

    /// The end-effector point in world coordinates, from the engine's pose of the tool's body.
    pub(super) fn ee_world(&self, world: &rp::PhysicsWorld) -> rp::Vector {
        let (body, at) = self.tool;
        world.bodies[body]
            .position()
            .transform_point(rp::Vector::new(at, 0.0))
    }

    /// Load the held torques and external force into the bodies for the coming world step.
    pub(super) fn load_inputs(&self, world: &mut rp::PhysicsWorld) {
        for &b in &self.bodies[1..] {
            let body = &mut world.bodies[b];
            body.reset_torques(false);
            body.reset_forces(false);
        }
        for (i, j) in self.joints.iter().enumerate() {
            // Joint torque τ_i (τ_i / n at a rotor) acts on what the joint turns and, reversed, on
            // what it turns against.
            let (carrier, scale) = j.actuated();
            let tau = self.tau_nm[i] * scale;
            world.bodies[carrier].add_torque(tau, false);
            if let Some(parent) = j.parent {
                world.bodies[parent].add_torque(-tau, false);
            }
        }
        if self.force_n != Vector2::zeros() {
            let ee = self.ee_world(world);
            let body = &mut world.bodies[self.tool.0];
            body.add_force_at_point(rp::Vector::new(self.force_n.x, self.force_n.y), ee, false);
        }
    }

    pub(super) fn set_torque(&mut self, tau_nm: &VecN<N>) {
        self.tau_nm = *tau_nm;
    }

    /// The link angles q: the joint's DoF, or gear output plus deflection.
    pub(super) fn q(&self, world: &rp::PhysicsWorld) -> VecN<N> {
        let mb = self.multibody(world);
        VecN::from_fn(|i, _| {
            let j = &self.joints[i];
            let q = Self::coord(mb, &j.main);
            match &j.deflection {
                Some(d) => q + Self::coord(mb, d),
                None => q,
            }
        })
    }

    pub(super) fn qd(&self, world: &rp::PhysicsWorld) -> VecN<N> {
        let v = self.multibody(world).generalized_velocity();
        VecN::from_fn(|i, _| {
            let j = &self.joints[i];
            match &j.deflection {
                Some(d) => v[j.main.dof] + v[d.dof],
                None => v[j.main.dof],
            }
        })
    }

    /// The rotor angles and rates on the link side, θ_m / n and θ̇_m / n, of an arm with drives.
    fn rotors(&self, world: &rp::PhysicsWorld) -> Option<(VecN<N>, VecN<N>)> {
        self.spec.structure.drive?;
        let mb = self.multibody(world);
        let v = mb.generalized_velocity();
        let rotor = |i: usize| self.joints[i].rotor.expect("a drive has rotors");
        Some((
            VecN::from_fn(|i, _| {
                let (r, n) = rotor(i);
                Self::coord(mb, &r) / n
            }),
            VecN::from_fn(|i, _| {
                let (r, n) = rotor(i);
                v[r.dof] / n
            }),
        ))
    }

    /// What the joint encoders read: the link angles and rates, or the rotors' (a drive measured
    /// at the motor).
    pub(super) fn sensed(&self, world: &rp::PhysicsWorld) -> (VecN<N>, VecN<N>) {
        match self.spec.structure.drive.map(|d| d.measure) {
            Some(Measure::Rotor) => self.rotors(world).expect("a drive has rotors"),
            _ => (self.q(world), self.qd(world)),
        }
    }

    pub(super) fn ee_position(&self, world: &rp::PhysicsWorld) -> Vector2<f64> {
        let p = self.ee_world(world);
        Vector2::new(p.x, p.y)
    }

    pub(super) fn ee_velocity(&self, world: &rp::PhysicsWorld) -> Vector2<f64> {
        // As an encoder-based robot does: Ẋ = Σ ẑ × (X − p_k) q̇_k over the pivots p_k from the root
        // to the tool (for a rigid arm J(q) q̇), from the measured joint rates and the link
        // directions in the engine's poses. The rigid bodies' own velocities lag the generalized
        // velocities by a substep inside rapier (≈ 2e-3 m/s apart at 1 ms), so they are not used.
        let v = self.multibody(world).generalized_velocity();
        let ee = self.ee_world(world);
        let mut out = Vector2::zeros();
        for p in &self.chain {
            // The joint sits at the origin of the body it carries.
            let at = world.bodies[p.body].position().translation;
            out += Vector2::new(-(ee.y - at.y), ee.x - at.x) * v[p.dof];
        }
        out
    }

    pub(super) fn set_joint_friction(
        &mut self,
        world: &mut rp::PhysicsWorld,
        joint: usize,
        friction: JointFriction,
    ) {
        self.spec.friction[joint] = friction;
        self.apply_friction(world, joint);
    }

    pub(super) fn set_external_force(&mut self, force_n: Vector2<f64>) {
        self.force_n = force_n;
    }

    /// The hidden states: rotors, deflections, pendulum, contact, inner joints of the links.
    pub(super) fn hidden(&self, world: &rp::PhysicsWorld) -> Hidden<N> {
        let s = self.spec.structure;
        let mut h = Hidden::<N> {
            kinds: HiddenKinds::of(&s),
            ..Hidden::default()
        };
        if h.kinds.is_empty() {
            return h;
        }
        let mb = self.multibody(world);
        let v = mb.generalized_velocity();
        if let Some((th, thd)) = self.rotors(world) {
            h.rotor_rad = th;
            h.rotor_radps = thd;
            h.deflection_rad = VecN::from_fn(|i, _| {
                let d = self.joints[i].deflection.expect("a drive has a deflection");
                Self::coord(mb, &d)
            });
        } else if s.armature_kgm2.is_some() {
            // A rigid rotor turns with its joint.
            h.rotor_rad = self.q(world);
            h.rotor_radps = self.qd(world);
        }
        if let Some(p) = self.pendulum {
            let rel = Self::coord(mb, &p);
            let tool: f64 = self.chain.iter().map(|c| Self::coord(mb, c)).sum();
            let tool_rate: f64 = self.chain.iter().map(|c| v[c.dof]).sum();
            h.pendulum = [
                tool + rel + std::f64::consts::FRAC_PI_2,
                tool_rate + v[p.dof],
            ];
            h.pendulum_joint_rad = rel;
        }
        if s.flexible_links.is_some() {
            self.read_segments(mb, &mut h);
        }
        if self.colliders.is_some() {
            self.read_contact(world, &mut h);
        }
        h
    }

    /// The inner joints' angles and each link's bending.
    fn read_segments(&self, mb: &rp::Multibody, h: &mut Hidden<N>) {
        let k = self.spec.structure.segments();
        let mut n = 0;
        for (i, j) in self.joints.iter().enumerate() {
            let len = self.spec.arm.links[i].length_m / k as f64;
            let (mut angle, mut y) = (0.0, 0.0);
            for seg in j.segments.iter().skip(1) {
                let a = Self::coord(mb, seg);
                if n < h.segment_rad.len() {
                    h.segment_rad[n] = a;
                    n += 1;
                }
                angle += a;
                y += len * angle.sin();
            }
            h.bend_m[i] = y;
        }
        h.segment_joints = n;
    }

    /// The wall's force on the tool and where it acts, from the solver's impulses of the last
    /// step: on the first collider, λ_n along −n and λ_t along the tangent (−n)⊥ (rapier's
    /// `force_dir1` and its orthonormal basis), summed over the step's substeps, over dt. Out of
    /// contact the point is where the tool's ball comes nearest the wall's surface.
    fn read_contact(&self, world: &rp::PhysicsWorld, h: &mut Hidden<N>) {
        let c = self.colliders.expect("checked by the caller");
        let wall = self
            .spec
            .structure
            .contact
            .expect("colliders come from contact");
        let mut force = rp::Vector::ZERO;
        let (mut at, mut weight, mut depth) = (rp::Vector::ZERO, 0.0, 0.0f64);
        if let Some(pair) = world.narrow_phase.contact_pair(c.tool, c.wall) {
            let tool_first = pair.collider1 == c.tool;
            let frame = world.colliders[pair.collider1].position();
            for m in pair.manifolds() {
                let d1 = -m.data.normal;
                let t1 = rp::Vector::new(-d1.y, d1.x);
                for p in &m.points {
                    depth = depth.max(-p.dist);
                    if p.data.impulse <= 0.0 {
                        continue;
                    }
                    let on_first = d1 * p.data.impulse + t1 * p.data.tangent_impulse[0];
                    force += if tool_first { on_first } else { -on_first };
                    at += frame.transform_point(p.local_p1) * p.data.impulse;
                    weight += p.data.impulse;
                }
            }
        }
        let f = force / world.integration_parameters.dt;
        h.contact_force_n = [f.x, f.y];
        h.in_contact = weight > 0.0;
        let p = if h.in_contact {
            at / weight
        } else {
            let [nx, ny] = wall.unit_normal();
            let ee = self.ee_world(world);
            ee - rp::Vector::new(nx, ny) * wall.tool_radius_m
        };
        h.contact_point_m = [p.x, p.y];
        h.penetration_m = depth;
    }
}

impl HiddenKinds {
    /// The groups of hidden states an arm with this structure has.
    pub fn of<const N: usize>(s: &super::Structure<N>) -> Self {
        Self {
            rotors: s.drive.is_some() || s.armature_kgm2.is_some(),
            deflections: s.drive.is_some(),
            pendulum: s.pendulum.is_some(),
            contact: s.contact.is_some(),
            segments: s.flexible_links.is_some(),
        }
    }
}
