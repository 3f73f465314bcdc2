//! A controller's batched form: commands for many arms at one control instant in one call.
//!
//! A batched world (`experiment::batch`) holds many runs, each with its own controller built by
//! its spec. When several of those runs' instants open together, a spec with a batched form
//! ([`ControllerSpec::with_batch`](super::ControllerSpec::with_batch)) answers all of them in
//! one call of its [`BatchControl`], given every arm's own controller, sensed and desired state:
//! a NumPy law computes a whole world's torques at once, and a Rust controller could run them
//! as one SIMD or GPU batch. Each arm's command must be what its own controller's `control`
//! would have given; the batched world then runs exactly as it does without the batched form.

use crate::control::{Command, Controller, Sensed};
use crate::trajectory::Desired;

/// One arm of a batched call: its own controller (as its spec built it for its run), its open
/// instant, and the command to fill in.
pub struct BatchArm<'a, const N: usize> {
    /// The arm's controller, for its per-run state and parameters (downcast it through
    /// [`Controller::as_any`]); a failure is reported by its `failure()`, as its own `control`
    /// would report it.
    pub controller: &'a mut (dyn Controller<N> + Send),
    /// The sensed state of its open instant.
    pub sensed: Sensed<N>,
    /// The desired state of its open instant.
    pub desired: Desired<N>,
    /// The command, to be filled in (a zero torque until then).
    pub command: Command<N>,
}

/// Commands for many arms at one control instant, in one call (kept by a batched world for its
/// life, so it may keep scratch memory between calls).
pub trait BatchControl<const N: usize>: Send {
    /// Fill in the command of every arm of `arms`.
    fn control_batch(&mut self, arms: &mut [BatchArm<'_, N>]);
}

/// A batched world's [`BatchControl`] for arms of any supported number of links: one generic
/// function, which [`ControllerSpec::with_batch`](super::ControllerSpec::with_batch)
/// instantiates for every size armlab is compiled for.
pub trait BatchAnyLinks: Send + Sync + 'static {
    /// A batched form for a world of arms of N links.
    fn start<const N: usize>(&self) -> Box<dyn BatchControl<N>>;
}

/// How a batched form is made for a world of arms of N links.
pub type BatchFn<const N: usize> = dyn Fn() -> Box<dyn BatchControl<N>> + Send + Sync;
