//! `armlab reproduce --tables DIR`: every marked results table of the book's pages, rewritten
//! from the command its marker names (see [`crate::output::notebook`]).

use super::outputs::print;
use crate::error::{Error, Result};
use crate::output::notebook::{self, Block};
use anyhow::anyhow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Rewrite (or, with `check`, compare) every marked table of the Markdown pages under `dir`.
/// Each distinct command runs once, as a child process of this same program (so a user's
/// binary built on `armlab::cli::main_with` runs its own controllers), from the current folder.
pub fn reproduce_tables(dir: &Path, check: bool) -> Result<()> {
    let pages = markdown_pages(dir)?;
    let exe = std::env::current_exe()
        .map_err(|e| Error::Run(anyhow!("cannot find this program to run the tables: {e}")))?;
    let mut printed: BTreeMap<(Vec<String>, Option<usize>), String> = BTreeMap::new();
    let (mut tables_seen, mut stale) = (0, Vec::new());
    let mut rewrites = Vec::new();
    for page in &pages {
        let text = std::fs::read_to_string(page)
            .map_err(|e| Error::Input(format!("{}: cannot read: {e}", page.display())))?;
        let blocks = notebook::blocks(&text)
            .map_err(|e| Error::Input(format!("{}: {e}", page.display())))?;
        let mut tables = Vec::new();
        for b in &blocks {
            let t = match printed.get(&(b.args.clone(), b.table)) {
                Some(t) => t.clone(),
                None => {
                    let t = table(&exe, page, b)?;
                    printed.insert((b.args.clone(), b.table), t.clone());
                    t
                }
            };
            if text[b.body.clone()] != t {
                stale.push(format!("{}:{}: {}", page.display(), b.line, b.command()));
            }
            tables.push(t);
        }
        tables_seen += blocks.len();
        let new = notebook::splice(&text, &blocks, &tables);
        if new != text {
            rewrites.push((page.clone(), new));
        }
    }
    if check {
        if stale.is_empty() {
            return print(&format!(
                "{tables_seen} tables on {} pages are current ({} commands)",
                pages.len(),
                printed.len()
            ));
        }
        return Err(Error::Input(format!(
            "{} of {tables_seen} tables differ from what their command prints now (rewrite them with `armlab reproduce --tables {}`):\n  {}",
            stale.len(),
            dir.display(),
            stale.join("\n  ")
        )));
    }
    for (page, new) in &rewrites {
        crate::output::files::write_atomic(page, new.as_bytes())?;
    }
    print(&format!(
        "{tables_seen} tables on {} pages from {} commands; {} rewritten{}",
        pages.len(),
        printed.len(),
        stale.len(),
        stale.iter().map(|s| format!("\n  {s}")).collect::<String>()
    ))
}

/// The table the command of `b` prints, run as a child of `exe`.
fn table(exe: &Path, page: &Path, b: &Block) -> Result<String> {
    let at = format!("{}:{}: `{}`", page.display(), b.line, b.command());
    if b.args[0] == "reproduce" {
        return Err(Error::Input(format!(
            "{at}: a table cannot be made by `reproduce` itself"
        )));
    }
    eprintln!("{at}");
    let out = Command::new(exe)
        .args(&b.args)
        .output()
        .map_err(|e| Error::Run(anyhow!("{at}: cannot start: {e}")))?;
    let stdout = String::from_utf8_lossy(&out.stdout);
    if !out.status.success() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = stderr.lines().rev().take(5).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        return Err(Error::Input(format!(
            "{at}: failed ({}):\n{}",
            out.status,
            tail.join("\n")
        )));
    }
    notebook::table_of(&stdout, b.table).ok_or_else(|| {
        Error::Input(format!(
            "{at}: printed no such table (a table is a run of lines starting with `|`)"
        ))
    })
}

/// The `.md` files under `dir` (recursively), sorted, so that the order of the runs and of the
/// report is fixed.
fn markdown_pages(dir: &Path) -> Result<Vec<PathBuf>> {
    let mut out = Vec::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        let entries = std::fs::read_dir(&d)
            .map_err(|e| Error::Input(format!("{}: cannot read the folder: {e}", d.display())))?;
        for e in entries {
            let p = e
                .map_err(|e| Error::Input(format!("{}: {e}", d.display())))?
                .path();
            // A symbolic link (the book's figure links) is not followed.
            let meta = std::fs::symlink_metadata(&p)
                .map_err(|e| Error::Input(format!("{}: {e}", p.display())))?;
            if meta.is_dir() {
                todo.push(p);
            } else if meta.is_file() && p.extension().is_some_and(|x| x == "md") {
                out.push(p);
            }
        }
    }
    out.sort();
    Ok(out)
}
