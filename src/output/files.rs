//! Writing output files: each is written to a temporary file in the same folder and renamed over
//! its final name only once complete, so a failure (a full disk, a crash) never leaves a partial
//! file under the final name and never destroys a good old one.

use anyhow::Context;
use std::io::Write;
use std::path::{Path, PathBuf};

/// The temporary name beside `path` that a write goes to first.
pub fn temp_path(path: &Path) -> PathBuf {
    let name = path
        .file_name()
        .map(|n| n.to_string_lossy().into_owned())
        .unwrap_or_default();
    path.with_file_name(format!(".{name}.partial-{}", std::process::id()))
}

/// Write `bytes` to `path` atomically: a temporary file beside it, flushed to disk, then renamed.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    if path.exists() && !path.is_file() {
        anyhow::bail!(
            "{}: not a regular file; an output can only replace a file",
            path.display()
        );
    }
    let tmp = temp_path(path);
    let result = (|| -> std::io::Result<()> {
        let mut f = std::fs::File::create(&tmp)?;
        f.write_all(bytes)?;
        f.sync_all()?;
        std::fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    result.with_context(|| format!("cannot write {}", path.display()))
}

/// Write a sweep's `sweep.json` and `sweep.csv` into `dir`, creating it.
pub fn write_sweep(out: &crate::experiment::sweep::SweepOutput, dir: &Path) -> anyhow::Result<()> {
    use super::Exporter;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    write_atomic(&dir.join("sweep.json"), super::Json.sweep(out).as_bytes())?;
    write_atomic(&dir.join("sweep.csv"), super::Csv.sweep(out).as_bytes())
}

/// The files a whole benchmark's output folder receives.
pub const BENCHMARK_FILES: [&str; 3] = ["results.json", "leaderboard.md", "leaderboard.html"];

/// Write a whole benchmark's results.json, leaderboard.md and leaderboard.html into `dir`
/// (which exists), each atomically.
pub fn write_benchmark(
    res: &crate::experiment::benchmark::Results,
    dir: &Path,
) -> anyhow::Result<()> {
    let json = serde_json::to_string(res).expect("results serialise") + "\n";
    for (name, text) in [
        ("results.json", json),
        ("leaderboard.md", super::leaderboard::markdown(res)),
        ("leaderboard.html", super::leaderboard_html::page(res)),
    ] {
        write_atomic(&dir.join(name), text.as_bytes())?;
    }
    Ok(())
}

/// Write a benchmark shard's file (named by [`shard_file`]) into `dir` (which exists), atomically.
pub fn write_shard(
    out: &crate::experiment::benchmark::ShardOutput,
    dir: &Path,
) -> anyhow::Result<()> {
    let text = serde_json::to_string(out).expect("a shard serialises") + "\n";
    let [i, n] = out.shard;
    write_atomic(&dir.join(shard_file((i, n))), text.as_bytes())
}

/// A benchmark shard's file name, for shard `i` of `n`.
pub fn shard_file((i, n): (usize, usize)) -> String {
    format!("benchmark-shard-{i}-of-{n}.json")
}

/// Whether a file can be created in the folder `dir`: a probe created exclusively (never
/// through a planted link) and removed at once.
pub(crate) fn writable(dir: &Path) -> crate::error::Result<()> {
    let probe = dir.join(format!(".armlab-write-test-{}", std::process::id()));
    std::fs::OpenOptions::new()
        .write(true)
        .create_new(true)
        .open(&probe)
        .map_err(|e| crate::Error::input(format!("{}: cannot write there: {e}", dir.display())))?;
    let _ = std::fs::remove_file(&probe);
    Ok(())
}

/// Make sure an output file can be written, before any work starts: its name names a file, its
/// folder exists and can be written, and what is there now, if anything, is a regular file (a
/// folder, a device such as `/dev/full` or a FIFO is never replaced).
pub fn output_file(path: &Path) -> crate::error::Result<()> {
    let shown = path.display();
    if path.as_os_str().as_encoded_bytes().ends_with(b"/") || path.file_name().is_none() {
        return Err(crate::Error::input(format!(
            "{shown}: expected a file name, but it ends like a folder"
        )));
    }
    let parent = path
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    if !parent.is_dir() {
        return Err(crate::Error::input(format!(
            "{shown}: the folder {} does not exist",
            parent.display()
        )));
    }
    if let Ok(meta) = std::fs::metadata(path)
        && !meta.is_file()
    {
        return Err(crate::Error::input(format!(
            "{shown}: expected a new file or a regular file to replace, but it is {}, not a regular file",
            crate::input::kind(&meta.file_type())
        )));
    }
    writable(parent)
}
