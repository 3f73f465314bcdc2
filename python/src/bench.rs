//! `armlab.benchmark` and `armlab.benchmark_merge`: a benchmark protocol from Python, with
//! Python controllers as entries beside the built-ins, exactly as `armlab benchmark` runs it.

use crate::calls::{finish, registry_for, to_python};
use crate::controller::Shared;
use crate::errors::py_err;
use crate::work::interruptible;
use armlab::experiment::benchmark::{self as bm, Entry, Protocol, entry};
use armlab::output::files::{self, BENCHMARK_FILES, shard_file};
use pyo3::prelude::*;
use pyo3::types::PyList;
use std::path::{Path, PathBuf};
use std::sync::Arc;

/// Make sure every file `names` can be written in `dir` (created if missing), before any work.
fn outputs(py: Python<'_>, dir: &Path, names: &[String]) -> PyResult<()> {
    std::fs::create_dir_all(dir).map_err(|e| {
        py_err(
            py,
            armlab::Error::input(format!("{}: cannot create the folder: {e}", dir.display())),
        )
    })?;
    names
        .iter()
        .try_for_each(|n| files::output_file(&dir.join(n)).map_err(|e| py_err(py, e)))
}

/// Run `protocol` (shard `shard` = (i, n) of it, or the whole) with `controllers` (Python
/// controller objects or registered names) and `entries` (`NAME` or `NAME@FILE` strings) as
/// entries beside the protocol's own: the results (`benchmark --json`), or the shard's output,
/// written into `out_dir` if given.
#[pyfunction]
#[pyo3(signature = (protocol, controllers=None, entries=Vec::new(), quick=false, shard=None, out_dir=None))]
pub fn benchmark<'py>(
    py: Python<'py>,
    protocol: PathBuf,
    controllers: Option<&Bound<'_, PyList>>,
    entries: Vec<String>,
    quick: bool,
    shard: Option<(usize, usize)>,
    out_dir: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let shared = Arc::new(Shared::default());
    let (reg, specs) = registry_for(controllers, &shared)?;
    let protocol = Protocol::load(&protocol, &reg, quick).map_err(|e| py_err(py, e))?;
    let mut given: Vec<Entry> = match controllers {
        Some(_) => specs.iter().map(|s| Entry::controller(s, "user")).collect(),
        None => Vec::new(),
    };
    for e in &entries {
        given.push(Entry::parse(e, &reg, Path::new("."), "user").map_err(|e| py_err(py, e))?);
    }
    let all = entry::entries(&protocol, &reg, &given).map_err(|e| py_err(py, e))?;
    if let Some(dir) = &out_dir {
        let names: Vec<String> = match shard {
            Some(s) => vec![shard_file(s)],
            None => BENCHMARK_FILES.iter().map(|s| s.to_string()).collect(),
        };
        outputs(py, dir, &names)?;
    }
    let par = shared.parallel();
    let which = shard.unwrap_or((0, 1));
    let out = interruptible(py, "armlab.benchmark", shared.stop(), || {
        bm::run_shard(&protocol, &reg, &all, which, par)
    })?;
    let out = finish(py, &shared, out)?;
    if shard.is_some() {
        if let Some(dir) = &out_dir {
            files::write_shard(&out, dir).map_err(|e| py_err(py, armlab::Error::Run(e)))?;
        }
        return to_python(py, &out);
    }
    let res = bm::results::merge(vec![out]).map_err(|e| py_err(py, e))?;
    if let Some(dir) = &out_dir {
        files::write_benchmark(&res, dir).map_err(|e| py_err(py, armlab::Error::Run(e)))?;
    }
    to_python(py, &res)
}

/// Merge the shards at `paths` (shard files, or folders holding one each) into the whole
/// benchmark's results, written into `out_dir` if given. Shards of other protocols, builds or
/// entries are refused.
#[pyfunction]
#[pyo3(signature = (paths, out_dir=None))]
pub fn benchmark_merge<'py>(
    py: Python<'py>,
    paths: Vec<PathBuf>,
    out_dir: Option<PathBuf>,
) -> PyResult<Bound<'py, PyAny>> {
    let shards = bm::results::read_shards(&paths).map_err(|e| py_err(py, e))?;
    let res = bm::results::merge(shards).map_err(|e| py_err(py, e))?;
    if let Some(dir) = &out_dir {
        let names: Vec<String> = BENCHMARK_FILES.iter().map(|s| s.to_string()).collect();
        outputs(py, dir, &names)?;
        files::write_benchmark(&res, dir).map_err(|e| py_err(py, armlab::Error::Run(e)))?;
    }
    to_python(py, &res)
}
