//! Many arms in one rapier world, stepped together: the same physics as one [`RapierArm`] per
//! world, at a lower cost per arm-step.
//!
//! Each arm is exactly what [`RapierArm`] builds (its own fixed root, its own multibody, and
//! colliders that meet only the same arm's), so rapier's solver never couples two of them: every arm's state after every step
//! is bit-identical to the same arm alone in its own world (`tests/batch.rs` checks this, with
//! limits, friction, payloads and force pulses, and with arms leaving and joining mid-run).
//! What the arms share is the per-world part of a step (the pipeline's stages, island and solver
//! bookkeeping, allocation), which for a 2-link arm is about half of the step.
//!
//! The arms of one world must agree on everything rapier holds per world; [`WorldKey`] names it.
//!
//! ```
//! use armlab::arm::{VecN, paper_arm};
//! use armlab::plant::{ArmSpec, Plant, PlantView, RapierArm, RapierBatch, RapierSettings, WorldKey};
//! let arm = paper_arm();
//! let spec = |q0: [f64; 2]| ArmSpec::new(arm, VecN::from(q0));
//! let key = WorldKey::new(RapierSettings::default(), 1e-3, arm.gravity_mps2);
//! let mut batch = RapierBatch::new(key);
//! let a = batch.insert(spec([0.3, 0.9]));
//! let b = batch.insert(spec([-0.5, 1.2]));
//! let mut alone = RapierArm::new(spec([-0.5, 1.2]), RapierSettings::default());
//! for _ in 0..200 {
//!     batch.arm(a)?.set_torque(&VecN::<2>::new(1.0, 0.5));
//!     batch.step();
//!     alone.step(1e-3);
//! }
//! // Arm b, never driven, fell exactly as the same arm alone.
//! assert_eq!(batch.arm(b)?.q(), alone.q());
//! assert_eq!(batch.arm(b)?.time_s(), alone.time_s());
//! // Once b has left, its id is refused, even after a new arm takes b's slot.
//! batch.remove(b)?;
//! let c = batch.insert(spec([0.1, 0.2]));
//! assert!(batch.arm(b).is_err() && batch.remove(b).is_err());
//! assert_eq!(batch.arm(c)?.q(), VecN::<2>::new(0.1, 0.2));
//! # Ok::<(), armlab::plant::StaleArm>(())
//! ```

use super::bodies::{ArmBodies, SameArm};
use super::rapier::new_world;
use super::{ArmSpec, Hidden, JointFriction, Payload, PlantView, RapierSettings};
use crate::arm::VecN;
use nalgebra::Vector2;
use rapier2d_f64::prelude as rp;

/// What every arm of one rapier world shares: the physics step dt, the solver settings and
/// gravity. Everything else rapier keeps per world (`IntegrationParameters`' contact, CCD, joint
/// softness and warm-start settings) armlab leaves at rapier's defaults, so these four are all
/// that can differ between scenarios; arms whose keys differ must not share a world.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct WorldKey {
    /// dt in s, as bits (so that the key is `Eq` and `Ord`).
    dt_bits: u64,
    /// Solver substeps, at least 1.
    substeps: usize,
    /// PGS iterations per substep, at least 1.
    pgs_iterations: usize,
    /// Gravity in m/s², as bits.
    gravity_bits: u64,
}

impl WorldKey {
    /// The key of a world with these solver settings, physics step `dt_s` (in s) and gravity (in
    /// m/s², downwards).
    pub fn new(settings: RapierSettings, dt_s: f64, gravity_mps2: f64) -> Self {
        Self {
            dt_bits: dt_s.to_bits(),
            // rapier runs at least one of each, as `RapierArm` does.
            substeps: settings.substeps.max(1),
            pgs_iterations: settings.pgs_iterations.max(1),
            gravity_bits: gravity_mps2.to_bits(),
        }
    }

    /// The physics step, in s.
    pub fn dt_s(&self) -> f64 {
        f64::from_bits(self.dt_bits)
    }

    /// Gravity, in m/s².
    pub fn gravity_mps2(&self) -> f64 {
        f64::from_bits(self.gravity_bits)
    }

    /// The solver settings.
    pub fn settings(&self) -> RapierSettings {
        RapierSettings {
            substeps: self.substeps,
            pgs_iterations: self.pgs_iterations,
        }
    }
}

/// Which arm of a [`RapierBatch`]: its batch, its slot and the generation of the arm in that slot.
/// Valid until that arm is removed; the slot is then reused by a later arm under a new generation,
/// so a kept id is refused ([`StaleArm`]) and never reaches the arm that took its place.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct ArmId {
    batch: u64,
    slot: usize,
    generation: u64,
}

/// An [`ArmId`] whose arm is not in the batch asked: removed, or of another batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq, thiserror::Error)]
#[error(
    "arm {} (generation {}) is not in this batch: it was removed, or belongs to another batch",
    .0.slot,
    .0.generation
)]
pub struct StaleArm(pub ArmId);

/// One slot of a batch: the arm in it, if any, and how many arms have left it.
struct Slot<const N: usize> {
    generation: u64,
    arm: Option<ArmBodies<N>>,
}

/// The number of the next batch made, so that an id of one batch is refused by another.
static NEXT_BATCH: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(0);

/// Many arms, each its own multibody, in one rapier world that steps them all at once.
///
/// Arms join ([`RapierBatch::insert`]) and leave ([`RapierBatch::remove`]) at any step; one that
/// left costs nothing more. Each arm keeps its own inputs, payloads, friction, limits and clock,
/// and is read and driven through [`RapierBatch::arm`], a [`PlantView`]: the control loop's
/// [`Runner`](crate::sim::Runner) drives it exactly as it drives a lone [`RapierArm`], but only
/// the batch can step it.
pub struct RapierBatch<const N: usize> {
    world: rp::PhysicsWorld,
    key: WorldKey,
    /// This batch's number ([`ArmId`]s carry it).
    batch: u64,
    /// The arms, by slot; a slot with no arm is free.
    slots: Vec<Slot<N>>,
    len: usize,
    /// The tag of the next arm's colliders: every arm gets its own, so that arms never touch.
    next_tag: u128,
}

impl<const N: usize> RapierBatch<N> {
    /// An empty world with these shared settings.
    pub fn new(key: WorldKey) -> Self {
        Self {
            world: new_world(key.settings(), key.gravity_mps2()),
            key,
            batch: NEXT_BATCH.fetch_add(1, std::sync::atomic::Ordering::Relaxed),
            slots: Vec::new(),
            len: 0,
            next_tag: 0,
        }
    }

    /// The settings every arm of this world shares.
    pub fn key(&self) -> WorldKey {
        self.key
    }

    /// Arms in the world.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when no arm is in the world.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// Add an arm built from `spec` at its start pose and rates, with its own clock at 0.
    ///
    /// Panics if the spec's gravity is not the world's: such an arm needs another world.
    pub fn insert(&mut self, spec: ArmSpec<N>) -> ArmId {
        assert_eq!(
            spec.arm.gravity_mps2.to_bits(),
            self.key.gravity_bits,
            "an arm with gravity {} m/s² cannot join a world with gravity {} m/s²",
            spec.arm.gravity_mps2,
            self.key.gravity_mps2()
        );
        let arm = ArmBodies::insert(&mut self.world, spec, self.next_tag);
        self.next_tag += 1;
        self.len += 1;
        let slot = match self.slots.iter().position(|s| s.arm.is_none()) {
            Some(i) => i,
            None => {
                self.slots.push(Slot {
                    generation: 0,
                    arm: None,
                });
                self.slots.len() - 1
            }
        };
        self.slots[slot].arm = Some(arm);
        ArmId {
            batch: self.batch,
            slot,
            generation: self.slots[slot].generation,
        }
    }

    /// The slot of `id`'s arm, if that arm is still in this batch.
    fn live(&mut self, id: ArmId) -> Result<&mut Slot<N>, StaleArm> {
        match self.slots.get_mut(id.slot) {
            Some(s)
                if id.batch == self.batch && s.generation == id.generation && s.arm.is_some() =>
            {
                Ok(s)
            }
            _ => Err(StaleArm(id)),
        }
    }

    /// Take an arm out of the world: its bodies and multibody are removed, and it costs nothing
    /// from the next step on. An id already removed (or of another batch) is refused.
    pub fn remove(&mut self, id: ArmId) -> Result<(), StaleArm> {
        let slot = self.live(id)?;
        let arm = slot.arm.take().ok_or(StaleArm(id))?;
        slot.generation += 1;
        arm.remove(&mut self.world);
        self.len -= 1;
        Ok(())
    }

    /// One arm, to read and drive between steps; an id removed (or of another batch) is refused.
    pub fn arm(&mut self, id: ArmId) -> Result<BatchArm<'_, N>, StaleArm> {
        let world = &mut self.world;
        let slot = match self.slots.get_mut(id.slot) {
            Some(s) if id.batch == self.batch && s.generation == id.generation => s,
            _ => return Err(StaleArm(id)),
        };
        Ok(BatchArm {
            world,
            arm: slot.arm.as_mut().ok_or(StaleArm(id))?,
        })
    }

    /// One physics step of the world's dt for every arm, each under the inputs it holds.
    pub fn step(&mut self) {
        for arm in self.slots.iter().filter_map(|s| s.arm.as_ref()) {
            arm.load_inputs(&mut self.world);
        }
        let dt = self.key.dt_s();
        self.world.integration_parameters.dt = dt;
        self.world.step_with_events(&SameArm, &());
        for arm in self.slots.iter_mut().filter_map(|s| s.arm.as_mut()) {
            arm.time_s += dt;
        }
    }
}

/// One arm of a [`RapierBatch`], borrowed to be read and driven between the batch's steps.
pub struct BatchArm<'a, const N: usize> {
    world: &'a mut rp::PhysicsWorld,
    arm: &'a mut ArmBodies<N>,
}

impl<const N: usize> PlantView<N> for BatchArm<'_, N> {
    fn set_torque(&mut self, tau_nm: &VecN<N>) {
        self.arm.set_torque(tau_nm);
    }

    fn time_s(&self) -> f64 {
        self.arm.time_s
    }

    fn q(&self) -> VecN<N> {
        self.arm.q(self.world)
    }

    fn qd(&self) -> VecN<N> {
        self.arm.qd(self.world)
    }

    fn ee_position(&self) -> Vector2<f64> {
        self.arm.ee_position(self.world)
    }

    fn ee_velocity(&self) -> Vector2<f64> {
        self.arm.ee_velocity(self.world)
    }

    fn set_payloads(&mut self, payloads: &[Payload]) {
        self.arm.set_payloads(self.world, payloads);
    }

    fn set_joint_friction(&mut self, joint: usize, friction: JointFriction) {
        self.arm.set_joint_friction(self.world, joint, friction);
    }

    fn set_external_force(&mut self, force_n: Vector2<f64>) {
        self.arm.set_external_force(force_n);
    }

    fn sensed_state(&self) -> (VecN<N>, VecN<N>) {
        self.arm.sensed(self.world)
    }

    fn hidden(&self) -> Hidden<N> {
        self.arm.hidden(self.world)
    }
}
