//! The simulation loop and what flows out of it.
//!
//! - [`runner`]: the [`Runner`], the one stepping core (a state machine for the control period:
//!   [`Runner::poll`] says whether a command, a physics step or nothing is needed), which every
//!   path drives, and [`run`] that drives it to the end for one plant;
//! - [`check`]: the rules of divergence;
//! - [`io`]: the effects between controller and arm (sensor noise, actuation delay, saturation);
//! - [`event`]: scheduled scenario events and the typed [`RunEvent`]s sinks receive;
//! - [`sink`]: the [`Sink`] trait, the per-instant [`Record`] and the in-memory [`Recorder`];
//! - [`metrics`]: the running sums of a run and its [`Summary`].

pub mod check;
pub mod event;
pub mod io;
pub mod metrics;
pub mod runner;
pub mod sink;

pub use check::state_divergence;
pub use event::{Divergence, Event, EventKind, RunEvent, bounds};
pub use io::{Io, IoState};
pub use metrics::{CONVERGE_THRESHOLD_M, Metrics, Summary};
pub use runner::{End, Instant, Outcome, Poll, RunConfig, Runner, Step, Timing, run};
pub use sink::{Record, Recorder, Sink};
