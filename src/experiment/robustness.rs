//! The robustness suite: every controller on every scenario of a folder, each scenario a change
//! from the paper baseline.

use super::{Case, Parallel, summarize_many};
use crate::error::{Error, Result};
use crate::registry::{ControllerSpec, Registry};
use crate::scenario::Scenario;
use crate::sim::Summary;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// One row of the robustness matrix: an effect and every controller's summary on it.
#[derive(Clone, Debug, serde::Serialize)]
pub struct RobustnessRow {
    /// The scenario (effect) name.
    pub effect: String,
    /// Summaries, in the order of the controllers run.
    pub runs: Vec<Summary>,
}

impl RobustnessRow {
    /// The summary of one controller on this effect.
    pub fn run(&self, controller: &str) -> Option<&Summary> {
        self.runs.iter().find(|r| r.controller == controller)
    }
}

/// Every controller of `controllers` on every scenario, all runs in parallel; rows in the order
/// given.
pub fn robustness(
    scenarios: &[Scenario],
    controllers: &[Arc<ControllerSpec>],
    par: Parallel<'_>,
) -> Result<Vec<RobustnessRow>> {
    let cases: Vec<Case> = scenarios
        .iter()
        .flat_map(|sc| controllers.iter().map(move |c| Case::new(sc, c)))
        .collect();
    let results = summarize_many(&cases, par)?;
    let mut rows = Vec::with_capacity(scenarios.len());
    for (sc, runs) in scenarios
        .iter()
        .zip(results.chunks(controllers.len().max(1)))
    {
        let runs = runs
            .iter()
            .cloned()
            .collect::<Option<Vec<Summary>>>()
            .ok_or_else(|| Error::interrupted("a case did not run"))?;
        rows.push(RobustnessRow {
            effect: sc.name.clone(),
            runs,
        });
    }
    Ok(rows)
}

/// Every scenario file (`*.toml`) in a folder, sorted by name, with the same overrides applied
/// to each, each checked by `registry` (its controller tables belong to registered controllers).
pub fn load_suite(dir: &Path, overrides: &[String], registry: &Registry) -> Result<Vec<Scenario>> {
    let entries = std::fs::read_dir(dir).map_err(|e| {
        Error::input(format!(
            "{}: cannot read the suite folder: {e}",
            dir.display()
        ))
    })?;
    let mut files: Vec<PathBuf> = entries
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    if files.is_empty() {
        return Err(Error::input(format!(
            "{}: no scenario files (*.toml)",
            dir.display()
        )));
    }
    files
        .iter()
        .map(|f| registry.load(f, overrides))
        .collect::<Result<_>>()
        .map_err(|e| match e {
            Error::Input(m) if !overrides.is_empty() && m.contains("one per link") => {
                Error::Input(format!("{m}{}", links_hint(dir)))
            }
            other => other,
        })
}

/// The hint for a suite whose files meet overrides (a `--with` fragment, `--set`s) for another
/// number of links: which suite is for which arm.
fn links_hint(dir: &Path) -> String {
    let two = dir.ends_with("robustness");
    let other = if two {
        "robustness_three_link"
    } else {
        "robustness"
    };
    format!(
        " (the overrides are for an arm of another number of links than this suite's files;          the shipped suites are scenarios/robustness for two links and          scenarios/robustness_three_link for three: try --dir {})",
        dir.with_file_name(other).display()
    )
}
