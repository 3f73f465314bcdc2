//! `armlab reproduce --tables`: the book's results tables, rewritten from the commands their
//! markers name, and a stale one named by `--check`.

mod common;

use common::{armlab, stderr, stdout, tmp_dir};
use std::path::PathBuf;

/// A page `results.md` holding `body` in a fresh folder `tag`.
fn page(tag: &str, body: &str) -> (PathBuf, PathBuf) {
    let dir = tmp_dir(tag);
    let p = dir.join("results.md");
    std::fs::write(&p, body).unwrap();
    (dir, p)
}

#[test]
fn reproduce_tables_writes_each_table_from_its_command_and_check_names_a_stale_one() {
    let listed = stdout(&armlab(&["controllers"]));
    let rows: Vec<&str> = listed.lines().filter(|l| l.starts_with('|')).collect();
    assert!(rows.len() >= 3 + 2, "{listed}");
    let text =
        "# R\n\nBefore.\n\n<!-- armlab: controllers -->\n| old |\n<!-- /armlab -->\n\nAfter.\n";
    let (dir, p) = page("notebook", text);
    let d = dir.to_str().unwrap();

    // --check on the old table fails, names the page, the line and the command, writes nothing.
    let o = armlab(&["reproduce", "--tables", d, "--check"]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(e.contains("results.md:5: armlab controllers"), "{e}");
    assert_eq!(std::fs::read_to_string(&p).unwrap(), text);

    // Rewriting puts exactly what the command prints between the markers, and nothing else moves.
    let o = armlab(&["reproduce", "--tables", d]);
    assert!(o.status.success(), "{}", stderr(&o));
    let now = std::fs::read_to_string(&p).unwrap();
    let expected = format!(
        "# R\n\nBefore.\n\n<!-- armlab: controllers -->\n{}\n<!-- /armlab -->\n\nAfter.\n",
        rows.join("\n")
    );
    assert_eq!(now, expected);
    let o = armlab(&["reproduce", "--tables", d, "--check"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        stdout(&o).starts_with("1 tables on 1 pages are current"),
        "{}",
        stdout(&o)
    );

    // One changed digit is stale again.
    std::fs::write(&p, now.replacen("| ct |", "| cT |", 1)).unwrap();
    let o = armlab(&["reproduce", "--tables", d, "--check"]);
    assert!(
        !o.status.success() && stderr(&o).contains("1 of 1 tables differ"),
        "{}",
        stderr(&o)
    );
}

#[test]
fn a_bad_marker_or_a_failing_command_is_refused_naming_the_page_and_line() {
    let cases = [
        (
            "<!-- armlab: controllers -->\n| x |\n",
            "results.md: line 1: the table marker is not closed",
        ),
        (
            "<!-- armlab: no-such-command -->\n<!-- /armlab -->\n",
            "results.md:1: `armlab no-such-command`: failed",
        ),
        (
            "<!-- armlab: controllers --json -->\n<!-- /armlab -->\n",
            "printed no such table",
        ),
        (
            "<!-- armlab table 9: controllers -->\n<!-- /armlab -->\n",
            "printed no such table",
        ),
        (
            "<!-- armlab: reproduce -->\n<!-- /armlab -->\n",
            "cannot be made by `reproduce` itself",
        ),
    ];
    for (i, (body, says)) in cases.into_iter().enumerate() {
        let (dir, p) = page(&format!("notebook-bad-{i}"), body);
        let o = armlab(&["reproduce", "--tables", dir.to_str().unwrap()]);
        assert!(!o.status.success(), "{body}");
        assert!(stderr(&o).contains(says), "{body}: {}", stderr(&o));
        assert_eq!(
            std::fs::read_to_string(&p).unwrap(),
            body,
            "the page is untouched"
        );
    }
    let o = armlab(&[
        "reproduce",
        "scenarios/paper.toml",
        "--tables",
        "docs/book/src",
    ]);
    assert!(!o.status.success() && stderr(&o).contains("takes no scenario"));
}

#[test]
#[ignore = "runs every command the book's results tables name (minutes); .ci/run runs it"]
fn the_books_results_tables_are_what_their_commands_print() {
    let o = armlab(&["reproduce", "--tables", "docs/book/src", "--check"]);
    assert!(
        o.status.success(),
        "{}\nrewrite them with `armlab reproduce --tables docs/book/src`",
        stderr(&o)
    );
}
