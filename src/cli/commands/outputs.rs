//! Printing and the checks that every output can be written before any work starts.

use super::super::{check_signal, out};
use crate::error::{Error, Result};
pub use crate::output::files::output_file;
use crate::output::files::writable;
use crate::output::{Exporter, Json, Markdown};
use std::path::Path;

/// Print to stdout with a final newline.
pub(in crate::cli) fn print(text: &str) -> Result<()> {
    if text.ends_with('\n') {
        out(text)
    } else {
        out(&format!("{text}\n"))
    }
}

/// The exporter a `--json` flag picks.
pub(in crate::cli) fn exporter(json: bool) -> &'static dyn Exporter {
    if json { &Json } else { &Markdown }
}

/// Make sure `dir` is a folder that can be written, before any work starts.
pub(in crate::cli) fn output_dir(dir: &Path) -> Result<()> {
    if dir.exists() && !dir.is_dir() {
        return Err(Error::input(format!(
            "{}: expected an output folder, but it is a file",
            dir.display()
        )));
    }
    std::fs::create_dir_all(dir)
        .map_err(|e| Error::input(format!("{}: cannot create the folder: {e}", dir.display())))?;
    writable(dir)
}

/// [`output_dir`] for `dir`, then [`output_file`] for each of `names` in it.
pub(in crate::cli) fn output_files<S: AsRef<str>>(dir: &Path, names: &[S]) -> Result<()> {
    output_dir(dir)?;
    names
        .iter()
        .try_for_each(|n| output_file(&dir.join(n.as_ref())))
}

/// Whether two paths name the same file (the second may not exist yet).
pub(super) fn same_file(a: &Path, b: &Path) -> bool {
    let canon = |p: &Path| {
        let name = p.file_name()?;
        let parent = p.parent().filter(|x| !x.as_os_str().is_empty());
        Some(
            std::fs::canonicalize(parent.unwrap_or(Path::new(".")))
                .ok()?
                .join(name),
        )
    };
    match (canon(a), canon(b)) {
        (Some(x), Some(y)) => x == y,
        _ => false,
    }
}

/// A result, or the interruption a signal caused (whatever error stopping produced).
pub(in crate::cli) fn interrupted_or<T>(r: Result<T>, kept: &str) -> Result<T> {
    check_signal(kept)?;
    r
}
