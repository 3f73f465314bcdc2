//! The commands over a suite of scenarios: the robustness matrix, the stability margins of every
//! learning controller, and the rates tuned from them.

use super::commands::{exporter, interrupted_or, output_dir, output_file, print};
use super::progress::CaseBar;
use super::stop_flag;
use crate::control::Scheme;
use crate::error::{Error, Result};
use crate::experiment::Parallel;
use crate::experiment::margins::MarginOptions;
use crate::experiment::robustness::{load_suite, robustness as run_suite};
use crate::output;
use std::path::Path;

/// `armlab robustness`.
pub fn robustness(dir: &Path, set: &[String], batch: usize, json: bool) -> Result<()> {
    let scenarios = load_suite(dir, set)?;
    let stop = stop_flag();
    let par = Parallel {
        stop: Some(&stop),
        batch,
        ..Parallel::default()
    };
    let rows = interrupted_or(run_suite(&scenarios, par), "nothing was written")?;
    print(&exporter(json).robustness(&rows))
}

/// The controllers a margins or tune command works on: those given, else every one that learns
/// (the four NN schemes and the two baselines).
pub(super) fn nn_schemes(given: &[Scheme]) -> Result<Vec<Scheme>> {
    if given.is_empty() {
        return Ok(Scheme::ALL.into_iter().filter(|s| s.learns()).collect());
    }
    if let Some(s) = given.iter().find(|s| !s.learns()) {
        return Err(Error::input(format!(
            "--schemes: {s} has no learning rate to scan; expected tau, force, u, xd, adaptive or lewis"
        )));
    }
    Ok(given.to_vec())
}

/// The margins scan of a suite, with a progress bar, `batch` runs per rapier world per thread.
pub(super) fn scan_margins(
    dir: &Path,
    schemes: &[Scheme],
    overrides: &[String],
    batch: usize,
) -> Result<(Vec<crate::experiment::margins::Margin>, MarginOptions)> {
    let scenarios = load_suite(dir, overrides)?;
    let opts = MarginOptions::default();
    // ct once per scenario, then each pair's grid and about four refinement runs.
    let per_scenario: usize = schemes.iter().map(|s| opts.grid(*s).len() + 4).sum();
    let bar = CaseBar::new(scenarios.len() * (1 + per_scenario));
    let tick = || bar.tick();
    let stop = stop_flag();
    let par = Parallel {
        progress: Some(&tick),
        stop: Some(&stop),
        batch,
        ..Parallel::default()
    };
    let m = crate::experiment::margins::margins(&scenarios, schemes, &opts, par);
    drop(bar);
    Ok((interrupted_or(m, "nothing was written")?, opts))
}

/// `armlab margins`.
pub fn margins(
    dir: &Path,
    schemes: &[Scheme],
    overrides: &[String],
    out_dir: Option<&Path>,
    batch: usize,
    json: bool,
) -> Result<()> {
    let schemes = nn_schemes(schemes)?;
    if let Some(d) = out_dir {
        output_dir(d)?;
    }
    let (m, _) = scan_margins(dir, &schemes, overrides, batch)?;
    if let Some(d) = out_dir {
        write_margins(&m, d)?;
    }
    if json {
        print(&output::json::pretty(&m))
    } else {
        print(&output::markdown::margins_table(&m))
    }
}

/// `margins.json` and the margins heatmap (SVG and PNG) in `dir`.
pub(super) fn write_margins(m: &[crate::experiment::margins::Margin], dir: &Path) -> Result<()> {
    output::files::write_atomic(
        &dir.join("margins.json"),
        output::json::pretty(m).as_bytes(),
    )?;
    let h = crate::plot::heatmap::margins_heatmap(m);
    for ext in ["svg", "png"] {
        crate::plot::heatmap::render(&h, &dir.join(format!("margins.{ext}")))?;
    }
    Ok(())
}

/// What `armlab tune` is asked.
pub struct Tuning<'a> {
    /// The objective over the suite.
    pub objective: crate::experiment::tune::Objective,
    /// The margin every chosen η must keep.
    pub min_margin: f64,
    /// Schemes to tune (empty: the four NN schemes).
    pub schemes: &'a [Scheme],
    /// Overrides for every scenario.
    pub overrides: &'a [String],
    /// Where to write the fragment.
    pub out: Option<&'a Path>,
    /// The fragment's `base`.
    pub base: &'a str,
    /// Runs sharing one rapier world per thread (0: the default).
    pub batch: usize,
}

/// `armlab tune`.
pub fn tune(suite: &Path, t: Tuning<'_>, json: bool) -> Result<()> {
    let schemes = nn_schemes(t.schemes)?;
    if let Some(p) = t.out {
        output_file(p)?;
    }
    let (m, opts) = scan_margins(suite, &schemes, t.overrides, t.batch)?;
    let first = load_suite(suite, t.overrides)?.remove(0);
    let choices = crate::experiment::tune::tune(&m, &opts, t.objective, t.min_margin);
    if let Some(p) = t.out {
        // The command as typed (with `armlab` for the binary's path), to reproduce the file.
        let command = std::iter::once("armlab".to_string())
            .chain(std::env::args().skip(1))
            .collect::<Vec<_>>()
            .join(" ");
        let name = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "tuned".into());
        let extra = crate::scenario::load::table_from_overrides(t.overrides)?;
        let text =
            crate::experiment::tune::fragment(&choices, &first, &extra, &command, t.base, &name);
        output::files::write_atomic(p, text.as_bytes())?;
    }
    if json {
        print(&output::json::pretty(&choices))
    } else {
        print(&output::markdown::tune_table(&choices))
    }
}
