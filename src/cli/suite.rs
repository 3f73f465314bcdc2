//! The commands over a suite of scenarios: the robustness matrix, the stability margins of every
//! learning controller, and the rates tuned from them.

use super::commands::{exporter, interrupted_or, output_file, output_files, print};
use super::progress::CaseBar;
use super::stop_flag;
use crate::error::{Error, Result};
use crate::experiment::Parallel;
use crate::experiment::margins::{Margin, MarginOptions};
use crate::experiment::robustness::robustness as run_suite;
use crate::output;
use crate::registry::{ControllerSpec, Registry};
use crate::scenario::Scenario;
use std::path::{Component, Path, PathBuf};
use std::sync::Arc;

/// The suite folder `robustness` and `margins` read when `--dir` is not given.
pub const DEFAULT_SUITE: &str = "scenarios/robustness";

/// [`crate::experiment::robustness::load_suite`], saying, when the folder is missing, that it
/// is read from the current folder and can be given with `--dir`.
fn load_suite(dir: &Path, overrides: &[String], reg: &Registry) -> Result<Vec<Scenario>> {
    if !dir.exists() {
        let hint = if dir == Path::new(DEFAULT_SUITE) {
            format!(
                " (the default suite, {DEFAULT_SUITE}, is read from the current folder, {}: run from armlab's repository, or give the suite's folder with --dir)",
                std::env::current_dir()
                    .map(|d| d.display().to_string())
                    .unwrap_or_else(|_| "unknown".into())
            )
        } else {
            String::new()
        };
        return Err(Error::input(format!(
            "{}: no such suite folder{hint}",
            dir.display()
        )));
    }
    crate::experiment::robustness::load_suite(dir, overrides, reg)
}

/// The `base` that a fragment written to `out` names when `--base` is not given: the file the
/// suite's first scenario starts from (its own `base`), as a path from `out`'s folder, so that
/// the fragment resolves wherever it is written. `None` when that scenario has no base (the
/// fragment then starts, as it does, from the built-in defaults).
fn default_base(suite: &Path, out: &Path) -> Result<Option<String>> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(suite)
        .map_err(|e| Error::input(format!("{}: cannot read: {e}", suite.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .collect();
    files.sort();
    let Some(first) = files.first() else {
        return Ok(None);
    };
    let text = crate::input::read_text(first, crate::input::MAX_TEXT_BYTES, "a scenario file")?;
    let table: toml::Table = text
        .parse()
        .map_err(|e| Error::input(format!("{}: {e}", first.display())))?;
    let Some(toml::Value::String(base)) = table.get("base") else {
        return Ok(None);
    };
    let canon = |p: &Path| {
        std::fs::canonicalize(p).map_err(|e| Error::input(format!("{}: {e}", p.display())))
    };
    let target = canon(&first.parent().unwrap_or(Path::new(".")).join(base))?;
    let from = canon(
        out.parent()
            .filter(|p| !p.as_os_str().is_empty())
            .unwrap_or(Path::new(".")),
    )?;
    Ok(Some(relative(&target, &from).display().to_string()))
}

/// The path of `target` seen from the folder `from` (both absolute): `../paper.toml`.
fn relative(target: &Path, from: &Path) -> PathBuf {
    let (t, f): (Vec<Component>, Vec<Component>) =
        (target.components().collect(), from.components().collect());
    let common = t.iter().zip(&f).take_while(|(a, b)| a == b).count();
    let mut out = PathBuf::new();
    for _ in common..f.len() {
        out.push("..");
    }
    for c in &t[common..] {
        out.push(c.as_os_str());
    }
    out
}

/// The command as typed (with `armlab` for the binary's path), for a comment line: an argument
/// with a newline or another control character is quoted, so that it stays on the line.
fn command_line() -> String {
    std::iter::once("armlab".to_string())
        .chain(std::env::args().skip(1).map(|a| {
            if a.chars().any(char::is_control) {
                format!("{a:?}")
            } else {
                a
            }
        }))
        .collect::<Vec<_>>()
        .join(" ")
}

/// `armlab robustness`.
pub fn robustness(
    reg: &Registry,
    dir: &Path,
    controllers: &[Arc<ControllerSpec>],
    set: &[String],
    batch: usize,
    json: bool,
) -> Result<()> {
    let scenarios = load_suite(dir, set, reg)?;
    let stop = stop_flag();
    let par = Parallel {
        stop: Some(&stop),
        batch,
        ..Parallel::default()
    };
    let rows = interrupted_or(
        run_suite(&scenarios, controllers, par),
        "nothing was written",
    )?;
    print(&exporter(json).robustness(&rows))
}

/// The margins scan of a suite on the grid of `opts`, against `baseline`, with a progress bar,
/// `batch` runs per rapier world per thread.
pub(super) fn scan_margins(
    reg: &Registry,
    dir: &Path,
    (controllers, baseline): (&[Arc<ControllerSpec>], &ControllerSpec),
    overrides: &[String],
    (batch, opts): (usize, MarginOptions),
) -> Result<(Vec<Margin>, MarginOptions)> {
    let scenarios = load_suite(dir, overrides, reg)?;
    // The baseline once per scenario, then each pair at its own rate, its grid and about four refinement
    // runs.
    let per_scenario: usize = controllers.iter().map(|s| opts.grid(s).len() + 5).sum();
    let bar = CaseBar::new(scenarios.len() * (1 + per_scenario));
    let tick = || bar.tick();
    let stop = stop_flag();
    let par = Parallel {
        progress: Some(&tick),
        stop: Some(&stop),
        batch,
        ..Parallel::default()
    };
    let m =
        crate::experiment::margins::margins_against(&scenarios, controllers, baseline, &opts, par);
    drop(bar);
    Ok((interrupted_or(m, "nothing was written")?, opts))
}

/// `armlab margins`.
pub fn margins(
    reg: &Registry,
    dir: &Path,
    controllers: (&[Arc<ControllerSpec>], &ControllerSpec),
    overrides: &[String],
    out_dir: Option<&Path>,
    scan: (usize, MarginOptions),
    json: bool,
) -> Result<()> {
    if let Some(d) = out_dir {
        output_files(d, &MARGINS_FILES)?;
    }
    let (m, _) = scan_margins(reg, dir, controllers, overrides, scan)?;
    if let Some(d) = out_dir {
        write_margins(&m, controllers.0, d)?;
    }
    if json {
        print(&output::json::pretty(&m))
    } else {
        print(&output::markdown::margins_table(&m))
    }
}

/// The files `write_margins` writes.
pub(super) const MARGINS_FILES: [&str; 3] = ["margins.json", "margins.svg", "margins.png"];

/// `margins.json` and the margins heatmap (SVG and PNG) in `dir`.
pub(super) fn write_margins(
    m: &[Margin],
    controllers: &[Arc<ControllerSpec>],
    dir: &Path,
) -> Result<()> {
    output::files::write_atomic(
        &dir.join("margins.json"),
        output::json::pretty(m).as_bytes(),
    )?;
    let h = crate::plot::heatmap::margins_heatmap(m, controllers);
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
    /// Controllers to tune.
    pub controllers: &'a [Arc<ControllerSpec>],
    /// Overrides for every scenario.
    pub overrides: &'a [String],
    /// Where to write the fragment.
    pub out: Option<&'a Path>,
    /// The fragment's `base`, relative to where it is written (default: see `default_base`).
    pub base: Option<&'a str>,
    /// Runs sharing one rapier world per thread (0: the default).
    pub batch: usize,
    /// The scan's grid.
    pub grid: MarginOptions,
}

/// `armlab tune`.
pub fn tune(reg: &Registry, suite: &Path, t: Tuning<'_>, json: bool) -> Result<()> {
    let base = match t.out {
        Some(p) => {
            output_file(p)?;
            match t.base {
                Some(b) => Some(b.to_string()),
                None => default_base(suite, p)?,
            }
        }
        None => None,
    };
    let ct = crate::registry::ct::ct();
    let on = (t.controllers, &ct);
    let (m, opts) = scan_margins(reg, suite, on, t.overrides, (t.batch, t.grid))?;
    let first = load_suite(suite, t.overrides, reg)?.remove(0);
    let grids = opts.grids(t.controllers);
    let choices = crate::experiment::tune::tune(&m, &grids, t.objective, t.min_margin);
    if let Some(p) = t.out {
        let command = command_line();
        let name = p
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_else(|| "tuned".into());
        let extra = crate::scenario::load::table_from_overrides(t.overrides)?;
        let text = crate::experiment::tune::fragment(
            &choices,
            t.controllers,
            &first,
            &extra,
            &command,
            base.as_deref(),
            &name,
        );
        output::files::write_atomic(p, text.as_bytes())?;
    }
    if json {
        print(&output::json::pretty(&choices))
    } else {
        print(&output::markdown::tune_table(&choices))
    }
}

impl super::args::RobustnessArgs {
    /// `armlab robustness` with these arguments.
    pub fn run(&self, reg: &Registry) -> Result<()> {
        robustness(
            reg,
            &self.dir,
            &reg.pick(&self.controllers)?,
            &self.suite_set.resolve()?,
            self.batch.size(),
            self.json,
        )
    }
}

impl super::args::MarginsArgs {
    /// `armlab margins` with these arguments.
    pub fn run(&self, reg: &Registry) -> Result<()> {
        let baseline = reg.find(&self.baseline)?;
        margins(
            reg,
            &self.dir,
            (&reg.pick_learning(&self.controllers)?, baseline.as_ref()),
            &self.suite_set.resolve()?,
            self.out_dir.as_deref(),
            (self.batch.size(), self.grid.options()),
            self.json,
        )
    }
}

impl super::args::TuneArgs {
    /// `armlab tune` with these arguments.
    pub fn run(&self, reg: &Registry) -> Result<()> {
        tune(
            reg,
            &self.suite,
            Tuning {
                objective: self.objective,
                min_margin: self.min_margin,
                controllers: &reg.pick_learning(&self.controllers)?,
                overrides: &self.suite_set.resolve()?,
                out: self.out.as_deref(),
                base: self.base.as_deref(),
                batch: self.batch.size(),
                grid: self.grid.options(),
            },
            self.json,
        )
    }
}
