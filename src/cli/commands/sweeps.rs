//! `sweep`, `sweep-merge` and `reproduce`: many runs, their tables, shards and figures.

use super::super::args::ScenarioArgs;
use super::super::progress::CaseBar;
use super::super::stop_flag;
use super::super::suite::{scan_margins, write_margins};
use super::outputs::{exporter, interrupted_or, output_files, print};
use crate::error::{Error, Result};
use crate::experiment::Parallel;
use crate::experiment::margins::MarginOptions;
use crate::experiment::sweep::{self, Sweep};
use crate::log::McapSink;
use crate::output::{self, Exporter, Markdown};
use crate::registry::{ControllerSpec, Registry};
use anyhow::anyhow;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// `armlab sweep`: with `--mcap`, each case's log is written in the same pass that runs it. A
/// signal stops it with the logs finalised and no `sweep.json` (so a merge reports the shard
/// missing rather than taking part of it).
#[allow(clippy::too_many_arguments)] // one per flag of the command, as the CLI gives them
pub fn sweep(
    reg: &Registry,
    file: &Path,
    threads: usize,
    batch: usize,
    out_dir: Option<&Path>,
    mcap: bool,
    shard: Option<(usize, usize)>,
    json: bool,
) -> Result<()> {
    let sw = Sweep::load(file, reg)?;
    let (i, n) = shard.unwrap_or((0, 1));
    if let Some(dir) = out_dir {
        output_files(dir, &SWEEP_FILES)?;
    }
    let stop = stop_flag();
    let bar = CaseBar::new(sw.shard(i, n).len());
    let tick = || bar.tick();
    let par = Parallel {
        threads,
        progress: Some(&tick),
        stop: Some(&stop),
        batch,
        ..Parallel::default()
    };
    let result = match out_dir.filter(|_| mcap) {
        Some(dir) => crate::with_links!(sw.links(), |N| sw.run_with::<N, _>(
            i,
            n,
            par,
            |case, sc| {
                let path = dir.join(format!("case_{:05}_{}.mcap", case.index, case.controller));
                McapSink::<N>::create(&path, sc, case.controller, 1)
            }
        )),
        None => sw.run(i, n, par),
    };
    drop(bar);
    let out = interrupted_or(result, "no sweep.json was written; finished logs are valid")?;
    if let Some(dir) = out_dir {
        output::files::write_sweep(&out, dir)?;
    }
    print(&exporter(json).sweep(&out))
}

/// The files a sweep's `--out-dir` receives.
const SWEEP_FILES: [&str; 2] = ["sweep.json", "sweep.csv"];

/// `armlab sweep-merge`.
pub fn sweep_merge(dirs: &[PathBuf], out_dir: Option<&Path>, json: bool) -> Result<()> {
    let parts = dirs
        .iter()
        .map(|d| Ok((d.display().to_string(), sweep::read(d)?)))
        .collect::<Result<Vec<_>>>()?;
    // The merge first: a refused merge leaves no folder behind.
    let out = sweep::merge(parts)?;
    if let Some(dir) = out_dir {
        output_files(dir, &SWEEP_FILES)?;
        output::files::write_sweep(&out, dir)?;
    }
    print(&exporter(json).sweep(&out))
}

/// `armlab reproduce`: every controller (with an MCAP log each unless `no_logs`), the figures
/// and the report.
pub fn reproduce(
    reg: &Registry,
    scenario: &ScenarioArgs,
    controllers: &[Arc<ControllerSpec>],
    out_dir: &Path,
    no_logs: bool,
    margins_suite: Option<&Path>,
) -> Result<()> {
    let sc = scenario.load(reg)?;
    reg.check(&sc, &scenario.file_name(), controllers)?;
    let stem = sc.file_stem();
    let mut names = vec!["summary.json".to_string(), "report.md".to_string()];
    if !no_logs {
        names.extend(
            controllers
                .iter()
                .map(|s| format!("{stem}_{}.mcap", s.name())),
        );
    }
    if margins_suite.is_some() {
        names.extend(super::super::suite::MARGINS_FILES.map(String::from));
    }
    output_files(out_dir, &names)?;
    let stop = stop_flag();
    let par = Parallel {
        stop: Some(&stop),
        ..Parallel::default()
    };
    let rows = crate::with_links!(sc.links(), |N| output::reproduce::reproduce::<N, _>(
        &sc,
        controllers,
        out_dir,
        par,
        |s| {
            if no_logs {
                return Ok(None);
            }
            let path = out_dir.join(format!("{stem}_{}.mcap", s.name()));
            McapSink::<N>::create(&path, &sc, s.id(), 1).map(Some)
        }
    ));
    let rows = interrupted_or(rows, "the logs written so far were finalised; no report")?;
    if let Some(suite) = margins_suite {
        let learning = reg.learning();
        let ct = crate::registry::ct::ct();
        let on = (learning.as_slice(), &ct);
        let (m, _) = scan_margins(reg, suite, on, &[], (0, MarginOptions::default()))?;
        write_margins(&m, &learning, out_dir)?;
        let report = out_dir.join("report.md");
        let mut md = std::fs::read_to_string(&report)
            .map_err(|e| Error::Run(anyhow!("cannot read {}: {e}", report.display())))?;
        md += &output::report::margins_section(&m, suite);
        output::files::write_atomic(&report, md.as_bytes())?;
    }
    print(&Markdown.summaries(&rows))?;
    print(&format!("wrote {}", out_dir.join("report.md").display()))
}
