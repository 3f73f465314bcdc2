//! The book's reference pages are generated from the code, and this test fails when the
//! committed pages (`docs/book/src/reference/`) differ from what the code says today:
//! - `cli.md`: every command and flag, walked from clap's `CommandFactory` of [`armlab::cli::Cli`];
//! - `scenario.md`: every scenario key, from the serde types of the scenario (parsed with `syn`),
//!   their defaults from the paper scenario and the controllers' tables, and their allowed range
//!   as the validator itself states it when probed with a bad value;
//! - `mcap.md`: every topic and field, from the field table of `src/log/fields.rs`;
//! - `controllers.md`: every built-in controller, from its `ControllerSpec` in the registry.
//!
//! The test only reads the tree. To rewrite the pages after a change to the code, run
//! `ARMLAB_WRITE_REFERENCE=1 cargo test --release --test reference_pages` (CI never sets it).

#[path = "reference_pages/cli.rs"]
mod cli;
#[path = "reference_pages/controllers.rs"]
mod controllers;
#[path = "reference_pages/mcap.rs"]
mod mcap;
#[path = "reference_pages/scenario.rs"]
mod scenario;

use std::path::{Path, PathBuf};

/// Where the generated pages live, from the repository root.
const DIR: &str = "docs/book/src/reference";

/// The environment variable that makes the test write the pages instead of comparing.
const WRITE: &str = "ARMLAB_WRITE_REFERENCE";

/// The header every generated page starts with.
fn header(title: &str, source: &str) -> String {
    format!(
        "# {title}\n\n<!-- Generated from {source} by tests/reference_pages.rs: do not edit. \
         Regenerate with `{WRITE}=1 cargo test --release --test reference_pages`. -->\n\n"
    )
}

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).to_path_buf()
}

/// Compare (or, with the variable set, write) one page; returns a complaint if stale.
fn check(name: &str, text: &str) -> Option<String> {
    let path = root().join(DIR).join(name);
    if std::env::var_os(WRITE).is_some() {
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(&path, text).unwrap();
        return None;
    }
    let committed = std::fs::read_to_string(&path).unwrap_or_default();
    if committed == text {
        return None;
    }
    let first = committed
        .lines()
        .zip(text.lines())
        .position(|(a, b)| a != b)
        .unwrap_or(committed.lines().count().min(text.lines().count()));
    Some(format!(
        "{DIR}/{name} is stale (first difference at line {}: committed {:?}, generated {:?})",
        first + 1,
        committed.lines().nth(first).unwrap_or("<end>"),
        text.lines().nth(first).unwrap_or("<end>")
    ))
}

#[test]
fn the_generated_reference_pages_match_the_code() {
    let pages = [
        ("cli.md", cli::page()),
        ("controllers.md", controllers::page()),
        ("scenario.md", scenario::page()),
        ("mcap.md", mcap::page()),
    ];
    let stale: Vec<String> = pages.iter().filter_map(|(n, t)| check(n, t)).collect();
    assert!(
        stale.is_empty(),
        "{}\nrun `{WRITE}=1 cargo test --release --test reference_pages` to regenerate",
        stale.join("\n")
    );
}

#[test]
fn the_cli_page_names_every_command_and_the_scenario_page_every_table() {
    let cli = cli::page();
    for c in [
        "## `armlab run`",
        "## `armlab compare`",
        "`--set <KEY=VALUE>`",
    ] {
        assert!(cli.contains(c), "the CLI page lacks {c}");
    }
    let sc = scenario::page();
    for k in [
        "`arm.masses_kg`",
        "`controller.nn.alpha`",
        "`arm.flexible_joints.stiffness_nm_per_rad`",
        "`timing.control_period_s`",
        "`io.torque_limit_nm`",
    ] {
        assert!(sc.contains(k), "the scenario page lacks {k}");
    }
    // The range column is the validator's own words: a mass must be positive.
    let mass = sc
        .lines()
        .find(|l| l.starts_with("| `arm.masses_kg`"))
        .unwrap();
    assert!(mass.contains("positive"), "{mass}");
    let mcap = mcap::page();
    assert!(mcap.contains("`/arm/joint_state`") && mcap.contains("| `q` |"));
}

/// Escape a table cell.
pub fn cell(s: &str) -> String {
    s.replace('|', "\\|").replace('\n', " ")
}
