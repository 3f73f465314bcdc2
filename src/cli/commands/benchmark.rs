//! `benchmark` and `benchmark-merge`: a protocol's runs, shards and leaderboard.

use super::super::args::BenchmarkArgs;
use super::super::progress::CaseBar;
use super::super::stop_flag;
use super::outputs::{interrupted_or, output_file, output_files, print};
use crate::error::{Error, Result};
use crate::experiment::Parallel;
use crate::experiment::benchmark::{self, Entry, Protocol, Results, entry};
use crate::output;
use crate::output::files::{BENCHMARK_FILES, shard_file};
use crate::registry::Registry;
use anyhow::anyhow;
use std::path::{Path, PathBuf};

/// `armlab benchmark`.
pub fn benchmark(reg: &Registry, a: &BenchmarkArgs) -> Result<()> {
    let protocol = Protocol::load(&a.protocol, reg, a.quick)?;
    let stop = stop_flag();
    let started = std::time::Instant::now();
    if a.reference_set {
        let path = protocol.reference_path();
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| {
                Error::input(format!("{}: cannot create the folder: {e}", dir.display()))
            })?;
        }
        output_file(&path)?;
        let bar = CaseBar::new(0);
        let tick = || bar.tick();
        let par = Parallel {
            progress: Some(&tick),
            stop: Some(&stop),
            batch: a.batch.size(),
            ..Parallel::default()
        };
        let r = benchmark::reference::compute(&protocol, reg, par);
        drop(bar);
        let r = interrupted_or(r, "no reference values were written")?;
        let text = serde_json::to_string_pretty(&r).expect("reference values serialise") + "\n";
        output::files::write_atomic(&path, text.as_bytes())?;
        eprintln!(
            "armlab: {} reference runs in {:.0} s",
            r.runs,
            started.elapsed().as_secs_f64()
        );
        return print(&format!("wrote {}", path.display()));
    }
    let given = a
        .entries
        .iter()
        .map(|e| Entry::parse(e, reg, Path::new("."), "user"))
        .collect::<Result<Vec<_>>>()?;
    let entries = entry::entries(&protocol, reg, &given)?;
    let shard = a.shard.unwrap_or((0, 1));
    if let Some(dir) = &a.out_dir {
        match a.shard {
            Some(s) => output_files(dir, &[shard_file(s)])?,
            None => output_files(dir, &BENCHMARK_FILES)?,
        }
    }
    let bar = CaseBar::new(0);
    let tick = || bar.tick();
    let par = Parallel {
        progress: Some(&tick),
        stop: Some(&stop),
        batch: a.batch.size(),
        ..Parallel::default()
    };
    let out = benchmark::run_shard(&protocol, reg, &entries, shard, par);
    drop(bar);
    let out = interrupted_or(out, "no results were written")?;
    eprintln!(
        "armlab: {} of {} ({} entries, {} runs and {} margin searches) in {:.0} s",
        if a.shard.is_some() {
            format!("shard {}/{}", shard.0, shard.1)
        } else {
            "the whole benchmark".into()
        },
        protocol.label(),
        entries.len(),
        out.runs.len(),
        out.margins.len(),
        started.elapsed().as_secs_f64()
    );
    if a.shard.is_some() {
        if let Some(dir) = &a.out_dir {
            output::files::write_shard(&out, dir)?;
        }
        return print(&format!(
            "shard {}/{}: {} runs, {} margin searches{}",
            shard.0,
            shard.1,
            out.runs.len(),
            out.margins.len(),
            match &a.out_dir {
                Some(d) => format!("; wrote {}", d.join(shard_file(shard)).display()),
                None => "; no --out-dir, nothing written".into(),
            }
        ));
    }
    finish(
        benchmark::results::merge(vec![out])?,
        a.out_dir.as_deref(),
        a.json,
    )
}

/// Write a whole benchmark's files and print its leaderboard.
fn finish(res: Results, out_dir: Option<&Path>, json: bool) -> Result<()> {
    if let Some(dir) = out_dir {
        output::files::write_benchmark(&res, dir)?;
    }
    if json {
        print(&serde_json::to_string_pretty(&res).expect("results serialise"))
    } else {
        print(&output::leaderboard::markdown(&res))
    }
}

/// `armlab benchmark-merge`.
pub fn benchmark_merge(paths: &[PathBuf], out_dir: Option<&Path>, json: bool) -> Result<()> {
    let shards = benchmark::results::read_shards(paths)?;
    // The merge first: a refused merge leaves no folder behind.
    let res = benchmark::results::merge(shards)?;
    if let Some(dir) = out_dir {
        output_files(dir, &BENCHMARK_FILES)?;
    }
    finish(res, out_dir, json).map_err(|e| match e {
        Error::Run(r) => Error::Run(anyhow!("{r:#}")),
        other => other,
    })
}
