//! The simulation loop and what flows out of it.
//!
//! - [`runner`]: the [`Runner`] that wires a plant, a controller, a path and sinks together, one
//!   control period at a time, and [`run`] that drives it to the end;
//! - [`io`]: the effects between controller and arm (sensor noise, actuation delay, saturation);
//! - [`event`]: scheduled scenario events and the typed [`RunEvent`]s sinks receive;
//! - [`sink`]: the [`Sink`] trait, the per-instant [`Record`] and the in-memory [`Recorder`];
//! - [`metrics`]: the running sums of a run and its [`Summary`].

pub mod event;
pub mod io;
pub mod metrics;
pub mod runner;
pub mod sink;

pub use event::{Divergence, Event, EventKind, RunEvent, bounds};
pub use io::{Io, IoState};
pub use metrics::{CONVERGE_THRESHOLD_M, Metrics, Summary};
pub use runner::{Outcome, RunConfig, Runner, Step, Timing, run, state_divergence};
pub use sink::{Record, Recorder, Sink};
