//! Experiments built from scenarios: one run, every controller on one scenario, and η sweeps.

use crate::control::Scheme;
use crate::metrics::Summary;
use crate::scenario::{LINKS, Scenario};
use crate::sim::{Outcome, Sink, run};
use rayon::prelude::*;
use std::sync::atomic::AtomicBool;

/// Run one controller on a scenario's rapier plant, feeding `sinks`.
pub fn run_scenario(
    sc: &Scenario,
    scheme: Scheme,
    sinks: &mut [&mut dyn Sink<LINKS>],
    stop: Option<&AtomicBool>,
) -> anyhow::Result<Outcome> {
    let mut plant = sc.rapier_plant();
    let mut controller = sc.controller(scheme);
    let traj = sc.trajectory();
    run(
        &mut plant,
        &mut controller,
        traj.as_ref(),
        &sc.run_config(),
        sinks,
        stop,
    )
}

/// The summary of one run without sinks.
pub fn summarize(sc: &Scenario, scheme: Scheme) -> Summary {
    run_scenario(sc, scheme, &mut [], None)
        .expect("a run without sinks cannot fail")
        .summary
}

/// Every controller on the same scenario, in [`Scheme::ALL`] order, run in parallel.
pub fn compare(sc: &Scenario) -> Vec<Summary> {
    Scheme::ALL.par_iter().map(|&s| summarize(sc, s)).collect()
}

/// One row of the robustness matrix: an effect and every controller's summary on it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RobustnessRow {
    /// The scenario (effect) name.
    pub effect: String,
    /// Summaries in [`Scheme::ALL`] order.
    pub runs: Vec<Summary>,
}

/// Every controller on every scenario, all runs in parallel; rows in the order given.
pub fn robustness(scenarios: &[Scenario]) -> Vec<RobustnessRow> {
    let cases: Vec<(usize, Scheme)> = (0..scenarios.len())
        .flat_map(|i| Scheme::ALL.iter().map(move |&s| (i, s)))
        .collect();
    let results: Vec<Summary> = cases
        .par_iter()
        .map(|&(i, s)| summarize(&scenarios[i], s))
        .collect();
    scenarios
        .iter()
        .zip(results.chunks(Scheme::ALL.len()))
        .map(|(sc, runs)| RobustnessRow {
            effect: sc.name.clone(),
            runs: runs.to_vec(),
        })
        .collect()
}
