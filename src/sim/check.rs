//! The rules of divergence: when a state, or a state and the command computed on it, ends a
//! run. One place for every path that steps a run ([`super::Runner`]).

use super::event::{Divergence, bounds};
use crate::arm::VecN;
use crate::control::Command;
use nalgebra::Vector2;

/// The task position and velocity as the engine reports them.
pub(super) fn task_state<const N: usize>(
    p: Vector2<f64>,
    v: Vector2<f64>,
    q: &VecN<N>,
    qd: &VecN<N>,
) -> (VecN<N>, VecN<N>) {
    let pick = |a: Vector2<f64>, phi: f64| {
        VecN::<N>::from_fn(|i, _| match i {
            0 => a.x,
            1 => a.y,
            _ => phi,
        })
    };
    (pick(p, q.sum()), pick(v, qd.sum()))
}

/// Why the state alone (before any command is known) counts as diverged, if it does: the
/// tracking error past `max_error_m`, a non-finite joint state, or a joint rate past
/// [`bounds::MAX_JOINT_RATE_RADPS`]. What [`super::Runner::act`] would find first at the instant that
/// opens on this state, whatever the command.
pub fn state_divergence<const N: usize>(
    q: &VecN<N>,
    qd: &VecN<N>,
    e_norm: f64,
    max_error_m: f64,
) -> Option<Divergence> {
    let none = Command::torque(VecN::zeros());
    divergence(q, qd, &none, e_norm, max_error_m)
}

/// Why a state counts as diverged, if it does.
pub(super) fn divergence<const N: usize>(
    q: &VecN<N>,
    qd: &VecN<N>,
    cmd: &Command<N>,
    e_norm: f64,
    max_error_m: f64,
) -> Option<Divergence> {
    if e_norm > max_error_m {
        return Some(Divergence::TrackingError {
            e_m: e_norm,
            limit_m: max_error_m,
        });
    }
    if !(q.iter().chain(qd.iter()).all(|x| x.is_finite())) {
        return Some(Divergence::NonFiniteState);
    }
    // Every part of the command, as any controller (a user's included) may return them: a
    // NaN U, F or v is as much a divergence as a NaN torque, and would poison the summary.
    let parts = [&cmd.tau, &cmd.phi, &cmd.u, &cmd.f, &cmd.v];
    if !parts.iter().all(|p| p.iter().all(|x| x.is_finite())) {
        return Some(Divergence::NonFiniteCommand);
    }
    if qd.amax() > bounds::MAX_JOINT_RATE_RADPS {
        return Some(Divergence::JointRate { radps: qd.amax() });
    }
    if !(cmd.param_l1 <= bounds::MAX_PARAM_L1) {
        return Some(Divergence::Parameters { l1: cmd.param_l1 });
    }
    None
}
