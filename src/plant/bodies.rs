//! One arm's bodies, joints and colliders in a rapier world, built from its [`ArmSpec`]: a fixed
//! root, then per joint either one revolute joint or a drive (rotor, gear output coupled to it,
//! and a spring or dead band to the link), the link's segments, a pendulum at the tool, and a
//! tool ball with a wall on a fixed body of its own. [`super::state`] reads and drives it.

use super::structure::{Coupling, Structure};
use super::{ArmSpec, Payload};
use crate::arm::{Link, VecN};
use nalgebra::Vector2;
use rapier2d_f64::prelude as rp;

/// Rapier mass properties for a link or segment (its origin at the proximal joint).
pub(super) fn mass_props(link: &Link) -> rp::MassProperties {
    rp::MassProperties::new(
        rp::Vector::new(link.com_m[0], link.com_m[1]),
        link.mass_kg,
        link.inertia_kgm2,
    )
}

/// One body of the arm's multibody: its handle, its multibody link id and the index of the DoF
/// of the joint that carries it (in the generalized vectors).
#[derive(Clone, Copy, Debug)]
pub(super) struct Part {
    pub(super) body: rp::RigidBodyHandle,
    pub(super) link: usize,
    pub(super) dof: usize,
}

/// What carries joint i.
#[derive(Clone, Debug)]
pub(super) struct JointParts {
    /// The DoF that q_i is (a rigid joint), or the gear output's (a drive); friction, viscous
    /// damping, limits and armature act here.
    pub(super) main: Part,
    /// The link's deflection from the gear output (a drive): q_i = main + deflection.
    pub(super) deflection: Option<Part>,
    /// The rotor (a drive) and the gear ratio.
    pub(super) rotor: Option<(Part, f64)>,
    /// The body the joint turns against: `None` for the fixed root.
    pub(super) parent: Option<rp::RigidBodyHandle>,
    /// The link's segments, first (carried by the joint) to last; inner joints carry the rest.
    pub(super) segments: Vec<Part>,
}

impl JointParts {
    /// The body the actuator torque acts on and its scale: the link (1) or the rotor (1/n).
    pub(super) fn actuated(&self) -> (rp::RigidBodyHandle, f64) {
        match self.rotor {
            Some((r, n)) => (r.body, 1.0 / n),
            None => (self.main.body, 1.0),
        }
    }
}

/// The tool's and the wall's colliders.
#[derive(Clone, Copy, Debug)]
pub(super) struct Colliders {
    pub(super) tool: rp::ColliderHandle,
    pub(super) wall: rp::ColliderHandle,
}

/// Lets two colliders meet only when they belong to the same arm (the same `user_data` tag), so
/// that arms sharing a world never touch each other's walls.
pub(super) struct SameArm;

impl rp::PhysicsHooks for SameArm {
    fn filter_contact_pair(&self, c: &rp::PairFilterContext) -> Option<rp::SolverFlags> {
        (c.colliders[c.collider1].user_data == c.colliders[c.collider2].user_data)
            .then_some(rp::SolverFlags::COMPUTE_RIGID_IMPULSES)
    }
}

/// One arm in a rapier world: its bodies' handles, its spec, and the inputs it holds.
///
/// Its own fixed root, its own multibody, and colliders (if any) that meet only each other
/// ([`SameArm`]): nothing in rapier's solver couples it to another arm of the same world.
pub(super) struct ArmBodies<const N: usize> {
    pub(super) spec: ArmSpec<N>,
    /// Every body of the arm, the root first, in the order they were inserted.
    pub(super) bodies: Vec<rp::RigidBodyHandle>,
    /// Index of the multibody in the joint set.
    pub(super) mb: rp::MultibodyIndex,
    /// Joint by joint.
    pub(super) joints: Vec<JointParts>,
    /// The pivots from the root to the tool: every DoF whose rate moves the end effector.
    pub(super) chain: Vec<Part>,
    /// The body that carries the tool point, and the point's x in its frame, in m.
    pub(super) tool: (rp::RigidBodyHandle, f64),
    /// The pendulum's body and joint.
    pub(super) pendulum: Option<Part>,
    /// The tool ball and the wall.
    pub(super) colliders: Option<Colliders>,
    pub(super) tau_nm: VecN<N>,
    pub(super) force_n: Vector2<f64>,
    /// This arm's own clock: the sum of the steps it took, in s.
    pub(super) time_s: f64,
}

/// The mass properties of segment `j` of `k` of `link`, with the payloads that lie on it: the
/// link itself when it is one segment; otherwise 1/k of a uniform rod.
pub(super) fn segment_link<'p>(
    link: &Link,
    k: usize,
    j: usize,
    payloads: impl Iterator<Item = &'p Payload>,
) -> Link {
    if k == 1 {
        return payloads.fold(*link, |l, p| l.with_point_mass(p.mass_kg, p.at_m));
    }
    let len = link.length_m / k as f64;
    let start = len * j as f64;
    let last = j + 1 == k;
    let rod = Link::uniform_rod(len, link.mass_kg / k as f64);
    payloads
        .filter(|p| p.at_m[0] >= start && (p.at_m[0] < start + len || last))
        .fold(rod, |l, p| {
            l.with_point_mass(p.mass_kg, [p.at_m[0] - start, p.at_m[1]])
        })
}

/// A revolute joint of the multibody, anchored at x = `anchor` in the parent's frame.
fn revolute(anchor: f64) -> rp::RevoluteJointBuilder {
    rp::RevoluteJointBuilder::new()
        .local_anchor1(rp::Vector::new(anchor, 0.0))
        .local_anchor2(rp::Vector::ZERO)
}

/// A body of pure inertia about its origin.
fn spin(inertia_kgm2: f64) -> rp::MassProperties {
    rp::MassProperties::new(rp::Vector::ZERO, 0.0, inertia_kgm2)
}

/// The bodies of one joint, before the multibody has given them link ids.
struct JointBodies {
    main: rp::RigidBodyHandle,
    deflection: Option<rp::RigidBodyHandle>,
    rotor: Option<(rp::RigidBodyHandle, f64)>,
    parent: Option<rp::RigidBodyHandle>,
    segments: Vec<rp::RigidBodyHandle>,
}

/// Inserts one arm's bodies and joints into a world, in a fixed order.
struct Builder<'w, const N: usize> {
    world: &'w mut rp::PhysicsWorld,
    spec: ArmSpec<N>,
    bodies: Vec<rp::RigidBodyHandle>,
}

impl<const N: usize> Builder<'_, N> {
    /// A dynamic body that never sleeps, with these mass properties.
    fn body(&mut self, props: rp::MassProperties) -> rp::RigidBodyHandle {
        let b = self.world.bodies.insert(
            rp::RigidBodyBuilder::dynamic()
                .can_sleep(false)
                .additional_mass_properties(props),
        );
        self.bodies.push(b);
        b
    }

    fn attach(
        &mut self,
        parent: rp::RigidBodyHandle,
        child: rp::RigidBodyHandle,
        joint: rp::RevoluteJointBuilder,
    ) {
        self.world
            .multibody_joints
            .insert(parent, child, joint, true)
            .expect("a tree joint between two bodies of one arm");
    }

    /// Joint i (rigid, or rotor and gear output with a spring or dead band to the link) and the
    /// segments of link i, anchored at x = `anchor` on `parent`.
    fn joint_and_link(
        &mut self,
        i: usize,
        parent: rp::RigidBodyHandle,
        anchor: f64,
    ) -> JointBodies {
        let s = self.spec.structure;
        let link = self.spec.arm.links[i];
        let k = s.segments();
        let seg = |j| mass_props(&segment_link(&link, k, j, std::iter::empty()));
        let limit = self.spec.limits[i];
        let limited = |mut j: rp::RevoluteJointBuilder| {
            if let Some(lim) = limit {
                j = j.limits(lim);
            }
            j
        };
        let (main, first, rotor) = if let Some(d) = s.drive {
            let (gear_joint, rotor_joint) = (limited(revolute(anchor)), revolute(anchor));
            let r = self.body(spin(d.rotor_inertia_kgm2[i]));
            self.attach(parent, r, rotor_joint);
            let g = self.body(spin(d.gear_inertia_kgm2[i]));
            self.attach(parent, g, gear_joint);
            let first = self.body(seg(0));
            let to_link = match d.coupling {
                Coupling::Spring { .. } => revolute(0.0),
                Coupling::Backlash { half_gap_rad: gap } => revolute(0.0).limits([-gap[i], gap[i]]),
            };
            self.attach(g, first, to_link);
            (g, Some(first), Some((r, d.gear_ratio[i])))
        } else {
            let joint = limited(revolute(anchor));
            let first = self.body(seg(0));
            self.attach(parent, first, joint);
            (first, None, None)
        };
        let mut segments = vec![first.unwrap_or(main)];
        let len = link.length_m / k as f64;
        for j in 1..k {
            let b = self.body(seg(j));
            self.attach(segments[j - 1], b, revolute(len));
            segments.push(b);
        }
        JointBodies {
            main,
            deflection: first,
            rotor,
            parent: Some(parent),
            segments,
        }
    }

    /// The tool ball on `tool` at x = `at`, and the wall on a fixed body of its own (on the root
    /// it would be a self-contact of the multibody, and the arm's self-contacts are disabled).
    /// Both carry `tag`.
    fn colliders(&mut self, tool: rp::RigidBodyHandle, at: f64, tag: u128) -> Option<Colliders> {
        let c = self.spec.structure.contact?;
        let ground = self.world.bodies.insert(rp::RigidBodyBuilder::fixed());
        self.bodies.push(ground);
        let ball = rp::ColliderBuilder::ball(c.tool_radius_m)
            .translation(rp::Vector::new(at, 0.0))
            // No mass: the arm's mass properties are given explicitly.
            .density(0.0)
            .friction(c.friction)
            .restitution(0.0)
            .user_data(tag)
            .active_hooks(rp::ActiveHooks::FILTER_CONTACT_PAIRS);
        let ([x, y], angle) = c.wall_pose();
        let wall = rp::ColliderBuilder::cuboid(c.wall_half_length_m, 0.5 * c.wall_thickness_m)
            .position(rp::Pose::new(rp::Vector::new(x, y), angle))
            .friction(c.friction)
            .restitution(0.0)
            .user_data(tag)
            .active_hooks(rp::ActiveHooks::FILTER_CONTACT_PAIRS);
        let w = &mut *self.world;
        let tool = w.colliders.insert_with_parent(ball, tool, &mut w.bodies);
        let wall = w.colliders.insert_with_parent(wall, ground, &mut w.bodies);
        Some(Colliders { tool, wall })
    }
}

impl<const N: usize> ArmBodies<N> {
    /// Insert the root, links, joints and colliders of `spec` into `world`, at its start pose and
    /// rates; `tag` marks its colliders (see [`SameArm`]).
    pub(super) fn insert(world: &mut rp::PhysicsWorld, spec: ArmSpec<N>, tag: u128) -> Self {
        let root = world.bodies.insert(rp::RigidBodyBuilder::fixed());
        let mut b = Builder {
            world,
            spec,
            bodies: vec![root],
        };
        let (mut parent, mut anchor) = (root, 0.0);
        let mut raw = Vec::with_capacity(N);
        for i in 0..N {
            let mut j = b.joint_and_link(i, parent, anchor);
            j.parent = (i > 0).then_some(parent);
            parent = *j.segments.last().expect("a link has a segment");
            anchor = spec.arm.links[i].length_m / spec.structure.segments() as f64;
            raw.push(j);
        }
        let pendulum = spec.structure.pendulum.map(|p| {
            let bob = b.body(rp::MassProperties::new(
                rp::Vector::new(p.length_m, 0.0),
                p.mass_kg,
                0.0,
            ));
            b.attach(parent, bob, revolute(anchor));
            bob
        });
        let colliders = b.colliders(parent, anchor, tag);
        let bodies = b.bodies;
        let part = |body: rp::RigidBodyHandle| {
            let link = world
                .multibody_joints
                .rigid_body_link(body)
                .expect("every body of the arm is in its multibody");
            Part {
                body,
                link: link.id,
                dof: 0,
            }
        };
        let mb = world
            .multibody_joints
            .rigid_body_link(bodies[1])
            .expect("the first link is in the multibody")
            .multibody;
        let joints: Vec<JointParts> = raw
            .iter()
            .map(|j| JointParts {
                main: part(j.main),
                deflection: j.deflection.map(part),
                rotor: j.rotor.map(|(r, n)| (part(r), n)),
                parent: j.parent,
                segments: j.segments.iter().map(|&s| part(s)).collect(),
            })
            .collect();
        let mut arm = Self {
            spec,
            bodies,
            mb,
            joints,
            chain: Vec::new(),
            tool: (parent, anchor),
            pendulum: pendulum.map(part),
            colliders,
            tau_nm: VecN::zeros(),
            force_n: Vector2::zeros(),
            time_s: 0.0,
        };
        arm.init_state(world);
        arm
    }

    /// Take the arm out of `world`: its multibody, then its bodies (and their colliders), last
    /// first.
    pub(super) fn remove(self, world: &mut rp::PhysicsWorld) {
        world
            .multibody_joints
            .remove_multibody_articulations(self.bodies[1], false);
        for &b in self.bodies.iter().rev() {
            world.remove_body(b);
        }
    }

    /// Every part, for giving each its DoF index.
    fn parts_mut(&mut self) -> impl Iterator<Item = &mut Part> {
        self.joints
            .iter_mut()
            .flat_map(|j| {
                std::iter::once(&mut j.main)
                    .chain(j.deflection.as_mut())
                    .chain(j.rotor.as_mut().map(|(r, _)| r))
                    .chain(j.segments.iter_mut().skip(1))
            })
            .chain(self.pendulum.as_mut())
    }

    /// Collapse the fixed root, then set the start pose, rates, damping, friction, springs, gear
    /// couplings and armature.
    fn init_state(&mut self, world: &mut rp::PhysicsWorld) {
        let (multibody, bodies) = (&mut world.multibody_joints, &mut world.bodies);
        let mb = multibody
            .get_multibody_mut(self.mb)
            .expect("multibody exists");
        // Before this first pass the fixed root still has free DoFs and every index is shifted.
        mb.forward_kinematics(bodies, true);
        for p in self.parts_mut() {
            p.dof = mb.link(p.link).expect("link exists").assembly_id();
        }
        for j in self.joints.iter_mut() {
            if let Some(d) = &mut j.deflection {
                // The first segment is the deflection's body; keep the two the same part.
                j.segments[0] = *d;
            } else {
                j.segments[0] = j.main;
            }
        }
        self.chain = self
            .joints
            .iter()
            .flat_map(|j| {
                std::iter::once(j.main)
                    .chain(j.deflection)
                    .chain(j.segments.iter().skip(1).copied())
            })
            .collect();
        let spec = self.spec;
        let q_tool: f64 = spec.q0.sum();
        let mut disp = vec![0.0; mb.ndofs()];
        for (i, j) in self.joints.iter().enumerate() {
            disp[j.main.dof] = spec.q0[i];
            if let Some((r, n)) = j.rotor {
                disp[r.dof] = n * spec.q0[i];
            }
        }
        if let (Some(p), Some(pend)) = (self.pendulum, spec.structure.pendulum) {
            // From the downward vertical, absolute, to the joint's angle against the tool's body.
            disp[p.dof] = pend.start_rad - std::f64::consts::FRAC_PI_2 - q_tool;
        }
        mb.apply_displacements(&disp);
        mb.forward_kinematics(bodies, true);
        mb.update_rigid_bodies(bodies, true);
        mb.damping_mut().fill(0.0);
        let mut vel = mb.generalized_velocity_mut();
        for (i, j) in self.joints.iter().enumerate() {
            vel[j.main.dof] = spec.qd0[i];
            if let Some((r, n)) = j.rotor {
                vel[r.dof] = n * spec.qd0[i];
            }
        }
        if let Some(p) = self.pendulum {
            // At rest in the world: its joint turns back what the arm turns the tool.
            vel[p.dof] = -spec.qd0.sum();
        }
        for i in 0..N {
            self.apply_friction(world, i);
        }
        self.apply_structure(world);
    }

    /// Springs, spring and pendulum damping, gear couplings and armature.
    fn apply_structure(&self, world: &mut rp::PhysicsWorld) {
        let s: Structure<N> = self.spec.structure;
        let mb = world
            .multibody_joints
            .get_multibody_mut(self.mb)
            .expect("multibody exists");
        for (i, j) in self.joints.iter().enumerate() {
            if let (Some(d), Some(defl), Some((rotor, n))) = (s.drive, j.deflection, j.rotor) {
                if let Coupling::Spring {
                    stiffness_nm_per_rad: k,
                    damping_nms: c,
                } = d.coupling
                {
                    let link = mb.link_mut(defl.link).expect("link exists");
                    link.joint.set_spring(2, k[i], 0.0);
                    mb.damping_mut()[defl.dof] = c[i];
                }
                // The gear: φ = θ_m / n, a velocity-level equality rapier holds each substep.
                mb.add_dof_coupling(rp::MultibodyDofCoupling {
                    link1: rotor.link,
                    dof1: 0,
                    axis1: 2,
                    link2: j.main.link,
                    dof2: 0,
                    axis2: 2,
                    coeff: 1.0 / n,
                    offset: 0.0,
                });
            }
            if let Some(f) = s.flexible_links {
                let k = f.joint_stiffness_nm_per_rad(i, self.spec.arm.links[i].length_m);
                for seg in j.segments.iter().skip(1) {
                    let link = mb.link_mut(seg.link).expect("link exists");
                    link.joint.set_spring(2, k, 0.0);
                    mb.damping_mut()[seg.dof] = f.damping_nms[i];
                }
            }
            if let Some(a) = s.armature_kgm2 {
                mb.armature_mut()[j.main.dof] = a[i];
            }
        }
        if let (Some(p), Some(pend)) = (self.pendulum, s.pendulum) {
            mb.damping_mut()[p.dof] = pend.damping_nms;
        }
        // The links never touch each other (rapier enables a multibody's self-contacts by
        // default); only the tool's ball has a collider today, so this guards future ones.
        if self.colliders.is_some() {
            mb.set_self_contacts_enabled(false);
        }
    }

    /// Set joint `joint`'s friction from the spec, on its main DoF.
    pub(super) fn apply_friction(&self, world: &mut rp::PhysicsWorld, joint: usize) {
        let f = self.spec.friction[joint];
        let dof = self.joints[joint].main.dof;
        let mb = world
            .multibody_joints
            .get_multibody_mut(self.mb)
            .expect("multibody exists");
        mb.damping_mut()[dof] = f.viscous_nms;
        mb.frictions_mut()[dof] = f.coulomb_nm;
    }

    /// Give every segment the mass of its share of its link and of these payloads.
    pub(super) fn set_payloads(&self, world: &mut rp::PhysicsWorld, payloads: &[Payload]) {
        let k = self.spec.structure.segments();
        for (i, j) in self.joints.iter().enumerate() {
            let link = &self.spec.arm.links[i];
            for (s, part) in j.segments.iter().enumerate() {
                let on = payloads.iter().filter(|p| p.link == i);
                let props = mass_props(&segment_link(link, k, s, on));
                world.bodies[part.body].set_additional_mass_properties(props, false);
            }
        }
    }
}
