//! What the runner hands out: one [`Record`] per control instant and typed [`RunEvent`]s, to
//! [`Sink`]s that observe the run and never alter it.

use super::event::RunEvent;
use super::metrics::Summary;
use crate::arm::VecN;
use crate::control::{Command, ControllerId};
use crate::plant::Hidden;
use crate::trajectory::Desired;

/// Everything logged at one control instant.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Record<const N: usize> {
    /// Time, in s.
    pub t_s: f64,
    /// True joint angles, in rad.
    pub q: VecN<N>,
    /// True joint rates, in rad/s.
    pub qd: VecN<N>,
    /// Torque applied from this instant to the next, in N·m (after delay and saturation).
    pub tau_applied: VecN<N>,
    /// True task position (from the engine), in m.
    pub x: VecN<N>,
    /// True task velocity, in m/s.
    pub xd: VecN<N>,
    /// The desired state.
    pub desired: Desired<N>,
    /// E = X_d − X, in m.
    pub e: VecN<N>,
    /// ‖E‖, in m.
    pub e_norm: f64,
    /// The controller's output.
    pub cmd: Command<N>,
    /// The controller that produced it.
    pub controller: ControllerId,
    /// The plant's states the controller's model does not have (empty for a rigid arm).
    pub hidden: Hidden<N>,
}

/// A consumer of records: it observes the run and never alters it.
pub trait Sink<const N: usize> {
    /// One control instant.
    fn record(&mut self, rec: &Record<N>) -> anyhow::Result<()>;
    /// Something happened at time `t_s`: a scheduled event, a warning or the end of the run.
    fn event(&mut self, t_s: f64, event: &RunEvent) -> anyhow::Result<()>;
    /// The run is over.
    fn finish(&mut self, summary: &Summary) -> anyhow::Result<()>;
}

/// A sink that keeps every record and event in memory (for figures and tests).
#[derive(Clone, Debug, Default)]
pub struct Recorder<const N: usize> {
    /// Every record, in order.
    pub records: Vec<Record<N>>,
    /// Every event, with its time in s.
    pub events: Vec<(f64, RunEvent)>,
    /// The summary, once the run is over.
    pub summary: Option<Summary>,
}

impl<const N: usize> Recorder<N> {
    /// True when the run diverged.
    pub fn diverged(&self) -> bool {
        self.summary.as_ref().is_some_and(|s| s.diverged)
            || self
                .events
                .iter()
                .any(|(_, e)| matches!(e, RunEvent::Diverged(_)))
    }
}

impl<const N: usize> Sink<N> for Recorder<N> {
    fn record(&mut self, rec: &Record<N>) -> anyhow::Result<()> {
        self.records.push(*rec);
        Ok(())
    }

    fn event(&mut self, t_s: f64, event: &RunEvent) -> anyhow::Result<()> {
        self.events.push((t_s, event.clone()));
        Ok(())
    }

    fn finish(&mut self, summary: &Summary) -> anyhow::Result<()> {
        self.summary = Some(summary.clone());
        Ok(())
    }
}
