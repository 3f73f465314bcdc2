//! Events: the timed changes a scenario schedules ([`Event`]), and everything the runner tells its
//! sinks besides records ([`RunEvent`]), typed end to end.

use crate::plant::{JointFriction, Payload};
use std::fmt;

/// Something a scenario makes happen at a set time during a run.
#[derive(Clone, Debug, PartialEq)]
pub enum EventKind {
    /// Attach a point mass, under a name that a later detach can use.
    AttachPayload {
        /// Name of the payload.
        name: String,
        /// What and where.
        payload: Payload,
    },
    /// Detach the payload of that name, or every payload.
    DetachPayload {
        /// Name, or `None` for all.
        name: Option<String>,
    },
    /// Change one joint's friction.
    SetFriction {
        /// Joint index.
        joint: usize,
        /// New friction.
        friction: JointFriction,
    },
    /// Push on the end effector with a constant force for a while.
    ForcePulse {
        /// Force, in N.
        force_n: [f64; 2],
        /// Length of the pulse, in s.
        duration_s: f64,
    },
    /// Stop or restart online learning.
    Learning {
        /// True to learn.
        on: bool,
    },
}

impl EventKind {
    /// The name used in scenario files and logs.
    pub fn name(&self) -> &'static str {
        match self {
            EventKind::AttachPayload { .. } => "attach_payload",
            EventKind::DetachPayload { .. } => "detach_payload",
            EventKind::SetFriction { .. } => "set_friction",
            EventKind::ForcePulse { .. } => "force_pulse",
            EventKind::Learning { on: true } => "unfreeze_learning",
            EventKind::Learning { on: false } => "freeze_learning",
        }
    }
}

impl fmt::Display for EventKind {
    /// A one-line description for logs.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            EventKind::AttachPayload { name, payload } => write!(
                f,
                "{name}: {} kg on link {} at {:?} m",
                payload.mass_kg, payload.link, payload.at_m
            ),
            EventKind::DetachPayload { name: Some(n) } => write!(f, "payload {n} removed"),
            EventKind::DetachPayload { name: None } => write!(f, "every payload removed"),
            EventKind::SetFriction { joint, friction } => write!(
                f,
                "joint {joint}: coulomb {} N·m, viscous {} N·m·s/rad",
                friction.coulomb_nm, friction.viscous_nms
            ),
            EventKind::ForcePulse {
                force_n,
                duration_s,
            } => write!(f, "{force_n:?} N for {duration_s} s"),
            EventKind::Learning { on } => {
                write!(f, "learning {}", if *on { "on" } else { "off" })
            }
        }
    }
}

/// A timed event; it takes effect at the first control instant at or after `t_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct Event {
    /// Time, in s.
    pub t_s: f64,
    /// What happens.
    pub kind: EventKind,
}

/// Why a run counts as diverged.
#[derive(Clone, Debug, PartialEq)]
pub enum Divergence {
    /// ‖E‖ passed the arm's reach: the end effector is farther from its target than the arm is
    /// long.
    TrackingError {
        /// ‖E‖, in m.
        e_m: f64,
        /// The reach, in m.
        limit_m: f64,
    },
    /// A joint angle or rate is NaN or infinite.
    NonFiniteState,
    /// A part of the command (τ, U, F, Φ or v) is NaN or infinite.
    NonFiniteCommand,
    /// A joint rate passed [`bounds::MAX_JOINT_RATE_RADPS`].
    JointRate {
        /// The largest |q̇_i|, in rad/s.
        radps: f64,
    },
    /// The adapted parameters' Σ|w| passed [`bounds::MAX_PARAM_L1`] (or is not finite).
    Parameters {
        /// Σ|w|.
        l1: f64,
    },
    /// The controller reported that it failed (a user's controller raised an error); the
    /// message is its own.
    ControllerFailed {
        /// What the controller said.
        message: String,
    },
}

/// Bounds past which a run counts as diverged.
pub mod bounds {
    /// Largest joint rate, in rad/s: 100 rad/s is 16 revolutions a second, far past any real arm.
    pub const MAX_JOINT_RATE_RADPS: f64 = 100.0;
    /// Largest Σ|w| of adapted parameters: the paper's 6-8-2 networks settle at Σ|w| ≲ 100.
    pub const MAX_PARAM_L1: f64 = 1e6;
}

impl fmt::Display for Divergence {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Divergence::TrackingError { e_m, limit_m } => write!(
                f,
                "tracking error {e_m:.3} m passed {limit_m} m, the arm's reach"
            ),
            Divergence::NonFiniteState => f.write_str("joint state is not finite"),
            Divergence::NonFiniteCommand => {
                f.write_str("the command (τ, U, F, Φ or v) is not finite")
            }
            Divergence::JointRate { radps } => write!(
                f,
                "joint rate {radps:.1} rad/s passed {} rad/s",
                bounds::MAX_JOINT_RATE_RADPS
            ),
            Divergence::Parameters { l1 } => write!(
                f,
                "adapted parameters Σ|w| = {l1:.3e} passed {:.0e}",
                bounds::MAX_PARAM_L1
            ),
            Divergence::ControllerFailed { message } => {
                write!(f, "the controller failed: {message}")
            }
        }
    }
}

/// Everything a run tells its sinks besides the records, at the control instant it happens.
#[derive(Clone, Debug, PartialEq)]
pub enum RunEvent {
    /// A scheduled scenario event took effect.
    Scheduled(EventKind),
    /// J became near singular (the damped inverse is in use), or regular again.
    Singularity {
        /// True on entering the singular region.
        entered: bool,
    },
    /// The run diverged and stops here.
    Diverged(Divergence),
    /// The run was stopped from outside (a signal) before its end.
    Interrupted,
}

impl RunEvent {
    /// The event's kind as logged (`/events` topic).
    pub fn name(&self) -> &'static str {
        match self {
            RunEvent::Scheduled(k) => k.name(),
            RunEvent::Singularity { entered: true } => "singularity",
            RunEvent::Singularity { entered: false } => "singularity_cleared",
            RunEvent::Diverged(_) => "diverged",
            RunEvent::Interrupted => "interrupted",
        }
    }

    /// A one-line description for logs.
    pub fn detail(&self) -> String {
        match self {
            RunEvent::Scheduled(k) => k.to_string(),
            RunEvent::Singularity { entered: true } => {
                "J near singular: damped inverse in use".into()
            }
            RunEvent::Singularity { entered: false } => "J regular again".into(),
            RunEvent::Diverged(why) => why.to_string(),
            RunEvent::Interrupted => "stopped from outside before the end of the run".into(),
        }
    }
}
