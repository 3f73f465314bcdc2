//! The book's lab notebook kept current: every results table of the book sits between two
//! markers that name the armlab command which prints it,
//!
//! ```text
//! <!-- armlab: robustness --dir scenarios/robustness -->
//! | effect | ct | … |
//! <!-- /armlab -->
//! ```
//!
//! and `armlab reproduce --tables DIR` runs each named command and writes its table between the
//! markers (`--check` compares instead, and fails naming every stale table). A command that
//! prints several tables gives all of them, with what it prints between them, unless the marker
//! picks one: `<!-- armlab table 2: sweep sweeps/eta.toml -->`. This module is the
//! text half, with no I/O: finding the markers, cutting a command's table out of what it
//! printed, and splicing tables back in.
//!
//! ```
//! use armlab::output::notebook::{blocks, splice, table_of};
//! let page = "# R\n<!-- armlab: controllers -->\nold\n<!-- /armlab -->\ntext\n";
//! let b = blocks(page).unwrap();
//! assert_eq!((b[0].args.as_slice(), b[0].table), (&["controllers".to_string()][..], None));
//! let printed = "3 controllers\n| a | b |\n|---|---|\n| 1 | 2 |\nwrote x\n";
//! let table = table_of(printed, None).unwrap();
//! assert_eq!(table, "| a | b |\n|---|---|\n| 1 | 2 |\n");
//! let new = splice(page, &b, &[table]);
//! assert_eq!(new, "# R\n<!-- armlab: controllers -->\n| a | b |\n|---|---|\n| 1 | 2 |\n<!-- /armlab -->\ntext\n");
//! ```

use std::ops::Range;

/// The opening marker's start: `<!-- armlab: ARGS -->` (ARGS split at whitespace), or
/// `<!-- armlab table K: ARGS -->` for the K-th table (from 1) of what the command prints.
pub const OPEN: &str = "<!-- armlab";
/// The closing marker.
pub const CLOSE: &str = "<!-- /armlab -->";

/// One generated table of a page: the command that prints it and where its text is.
#[derive(Clone, Debug, PartialEq)]
pub struct Block {
    /// The armlab command's arguments (after `armlab`), e.g. `["robustness", "--dir", "…"]`.
    pub args: Vec<String>,
    /// Which of the tables it prints (from 1); `None`: all, from the first to the last.
    pub table: Option<usize>,
    /// The 1-based line of the opening marker.
    pub line: usize,
    /// The byte range of the text between the markers (each marker on a line of its own).
    pub body: Range<usize>,
}

impl Block {
    /// The command as a user would type it (and which of its tables).
    pub fn command(&self) -> String {
        let which = self
            .table
            .map(|k| format!(", table {k}"))
            .unwrap_or_default();
        format!("armlab {}{which}", self.args.join(" "))
    }
}

/// Every marked block of `text`, in order; an error names the line of a marker that is not
/// closed, a closing marker with no opening one, a nested opening, or a marker with no command.
pub fn blocks(text: &str) -> Result<Vec<Block>, String> {
    let mut out = Vec::new();
    let mut open: Option<(Vec<String>, Option<usize>, usize, usize)> = None;
    let mut at = 0;
    for (i, line) in text.split_inclusive('\n').enumerate() {
        let (n, t) = (i + 1, line.trim());
        if let Some(rest) = t.strip_prefix(OPEN).filter(|r| r.starts_with([':', ' '])) {
            if let Some((_, _, l, _)) = &open {
                return Err(format!(
                    "line {n}: a table marker inside the one opened at line {l}"
                ));
            }
            let (args, table) = marker(rest).map_err(|e| format!("line {n}: {e}"))?;
            open = Some((args, table, n, at + line.len()));
        } else if t == CLOSE {
            let Some((args, table, line, start)) = open.take() else {
                return Err(format!("line {n}: `{CLOSE}` closes no table marker"));
            };
            out.push(Block {
                args,
                table,
                line,
                body: start..at,
            });
        }
        at += line.len();
    }
    match open {
        Some((_, _, l, _)) => Err(format!(
            "line {l}: the table marker is not closed by `{CLOSE}`"
        )),
        None => Ok(out),
    }
}

/// What follows `<!-- armlab` in an opening marker: the command's arguments and which table.
fn marker(rest: &str) -> Result<(Vec<String>, Option<usize>), String> {
    let expected =
        || format!("expected `{OPEN}: COMMAND -->` or `{OPEN} table K: COMMAND -->` on one line");
    let body = rest.strip_suffix("-->").ok_or_else(expected)?;
    let (which, cmd) = body.split_once(':').ok_or_else(expected)?;
    let table = match which.split_whitespace().collect::<Vec<_>>()[..] {
        [] => None,
        ["table", k] => match k.parse::<usize>() {
            Ok(k) if k >= 1 => Some(k),
            _ => return Err(format!("expected a table number from 1, got `{k}`")),
        },
        _ => return Err(expected()),
    };
    let args: Vec<String> = cmd.split_whitespace().map(String::from).collect();
    if args.is_empty() {
        return Err("the table marker names no armlab command".into());
    }
    Ok((args, table))
}

/// The table of what a command printed, with trailing spaces cut: the `k`-th table (from 1; a
/// table is a run of lines that start with `|`), or with `None` its lines from the first to the
/// last that starts with `|` (several tables with what is printed between them); `None` if there
/// is no such table.
pub fn table_of(printed: &str, k: Option<usize>) -> Option<String> {
    let lines: Vec<&str> = printed.lines().map(str::trim_end).collect();
    let is_row = |i: usize| lines[i].starts_with('|');
    let range = match k {
        None => {
            let first = (0..lines.len()).find(|&i| is_row(i))?;
            let last = (0..lines.len()).rfind(|&i| is_row(i))?;
            first..last + 1
        }
        Some(k) => {
            let starts: Vec<usize> = (0..lines.len())
                .filter(|&i| is_row(i) && (i == 0 || !is_row(i - 1)))
                .collect();
            let s = *starts.get(k.checked_sub(1)?)?;
            let end = (s..lines.len())
                .find(|&i| !is_row(i))
                .unwrap_or(lines.len());
            s..end
        }
    };
    Some(lines[range].iter().map(|l| format!("{l}\n")).collect())
}

/// `text` with the body of each block replaced by the table of the same index.
pub fn splice(text: &str, blocks: &[Block], tables: &[String]) -> String {
    let mut out = String::with_capacity(text.len());
    let mut at = 0;
    for (b, t) in blocks.iter().zip(tables) {
        out += &text[at..b.body.start];
        out += t;
        at = b.body.end;
    }
    out + &text[at..]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn markers_that_do_not_pair_are_refused_by_line() {
        let e = |t: &str| blocks(t).unwrap_err();
        assert!(
            e("a\n<!-- armlab: x -->\nb\n").starts_with("line 2: the table marker is not closed")
        );
        assert!(e("<!-- /armlab -->\n").starts_with("line 1: `<!-- /armlab -->` closes"));
        assert!(
            e("<!-- armlab: x -->\n<!-- armlab: y -->\n")
                .starts_with("line 2: a table marker inside")
        );
        assert!(e("<!-- armlab: -->\n<!-- /armlab -->\n").contains("names no armlab command"));
        assert!(e("<!-- armlab: x\n").contains("on one line"));
        assert!(e("<!-- armlab table 0: x -->\n").contains("from 1, got `0`"));
        assert!(e("<!-- armlab tables 2: x -->\n").contains("expected `<!-- armlab: COMMAND"));
    }

    #[test]
    fn a_marker_picks_one_table_of_several() {
        let page = "<!-- armlab table 2: sweep s.toml -->\n<!-- /armlab -->\n";
        let b = blocks(page).unwrap();
        assert_eq!(
            (b[0].table, b[0].command()),
            (Some(2), "armlab sweep s.toml, table 2".into())
        );
        let printed = "head\n| a |\n| 1 |\nbetween\n| b |  \n| 2 |\nbest: 2\n";
        assert_eq!(table_of(printed, Some(2)).unwrap(), "| b |\n| 2 |\n");
        assert_eq!(table_of(printed, Some(1)).unwrap(), "| a |\n| 1 |\n");
        assert_eq!(
            table_of(printed, None).unwrap(),
            "| a |\n| 1 |\nbetween\n| b |\n| 2 |\n"
        );
        assert!(table_of(printed, Some(3)).is_none());
        // An HTML comment that is not a marker is text.
        assert!(blocks("<!-- armlabel -->\n").unwrap().is_empty());
    }

    #[test]
    fn splicing_the_bodies_back_gives_the_page_back() {
        let page = "<!-- armlab: a b -->\n| 1 |\n<!-- /armlab -->\nmid\n<!-- armlab: c -->\n<!-- /armlab -->\n";
        let b = blocks(page).unwrap();
        assert_eq!(b.len(), 2);
        assert_eq!((b[0].line, b[1].line), (1, 5));
        assert_eq!(b[0].command(), "armlab a b");
        let bodies: Vec<String> = b.iter().map(|x| page[x.body.clone()].to_string()).collect();
        assert_eq!(bodies, ["| 1 |\n", ""]);
        assert_eq!(splice(page, &b, &bodies), page);
        assert!(table_of("no table here\n", None).is_none());
    }
}
