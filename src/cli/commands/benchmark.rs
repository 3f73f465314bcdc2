//! `benchmark` and `benchmark-merge`: a protocol's runs, shards and leaderboard.

use super::super::args::BenchmarkArgs;
use super::super::progress::CaseBar;
use super::super::stop_flag;
use super::outputs::{interrupted_or, output_file, output_files, print};
use crate::error::{Error, Result};
use crate::experiment::Parallel;
use crate::experiment::benchmark::{self, Entry, Protocol, Results, ShardOutput, entry};
use crate::output;
use crate::registry::Registry;
use anyhow::anyhow;
use std::path::{Path, PathBuf};

/// The files a whole benchmark's `--out-dir` receives.
pub const BENCHMARK_FILES: [&str; 3] = ["results.json", "leaderboard.md", "leaderboard.html"];

/// A shard's file name.
fn shard_file((i, n): (usize, usize)) -> String {
    format!("benchmark-shard-{i}-of-{n}.json")
}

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
            let text = serde_json::to_string(&out).expect("a shard serialises") + "\n";
            output::files::write_atomic(&dir.join(shard_file(shard)), text.as_bytes())?;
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
        write_results(&res, dir)?;
    }
    if json {
        print(&serde_json::to_string_pretty(&res).expect("results serialise"))
    } else {
        print(&output::leaderboard::markdown(&res))
    }
}

/// Write results.json, leaderboard.md and leaderboard.html into `dir`, each atomically.
pub fn write_results(res: &Results, dir: &Path) -> Result<()> {
    let json = serde_json::to_string(res).expect("results serialise") + "\n";
    for (name, text) in [
        ("results.json", json),
        ("leaderboard.md", output::leaderboard::markdown(res)),
        ("leaderboard.html", output::leaderboard_html::page(res)),
    ] {
        output::files::write_atomic(&dir.join(name), text.as_bytes())?;
    }
    Ok(())
}

/// A shard file: `path` itself, or the one shard file in the folder `path`.
fn shard_path(path: &Path) -> Result<PathBuf> {
    if !path.is_dir() {
        return Ok(path.to_path_buf());
    }
    let found: Vec<PathBuf> = std::fs::read_dir(path)
        .map_err(|e| Error::input(format!("{}: {e}", path.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .is_some_and(|n| n.to_string_lossy().starts_with("benchmark-shard-"))
        })
        .collect();
    match found.as_slice() {
        [one] => Ok(one.clone()),
        [] => Err(Error::input(format!(
            "{}: no benchmark-shard-*.json in this folder (was the shard stopped?)",
            path.display()
        ))),
        _ => Err(Error::input(format!(
            "{}: more than one shard file; name them one by one",
            path.display()
        ))),
    }
}

/// `armlab benchmark-merge`.
pub fn benchmark_merge(paths: &[PathBuf], out_dir: Option<&Path>, json: bool) -> Result<()> {
    let shards = paths
        .iter()
        .map(|p| {
            let f = shard_path(p)?;
            let text = crate::input::read_text(&f, 1 << 30, "a benchmark shard")?;
            serde_json::from_str::<ShardOutput>(&text)
                .map_err(|e| Error::input(format!("{}: not a benchmark shard: {e}", f.display())))
        })
        .collect::<Result<Vec<_>>>()?;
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
