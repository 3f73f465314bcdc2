//! Robust and accurate, measured the same way for every learning law: each law (a scenario file
//! of `[controller.nn.robust]` settings, or `plain` for none) is scanned by `margins` on the
//! robustness suite and on `scenarios/generalisation/`, tuned for regret under a margin of at
//! least 2 on the robustness suite (as `armlab tune --objective regret --min-margin 2` would),
//! and judged at the tuned rate on both suites; every grid rate gives one point of the margin
//! against regret front. Prints the README's table, writes `front.json` and `front.{svg,png}`.
//!
//! ```sh
//! cargo run --release --example law_front -- [--per-decade N] OUT_DIR plain scenarios/robust_laws/LAW.toml ...
//! ```
//!
//! `--per-decade` sets the scan's grid (4 points per decade by default, as `armlab margins`); a
//! coarser grid is faster and measures regret against the best of that coarser grid.
//!
//! Each law's scans are kept in `OUT_DIR/LAW/` and read back when present, so a run that is
//! stopped goes on where it stopped.

use armlab::experiment::Parallel;
use armlab::experiment::front::{Setting, settings, tuned};
use armlab::experiment::margins::{Margin, MarginOptions, margins};
use armlab::experiment::robustness::load_suite;
use armlab::plot::front::{FrontLine, FrontPanel, pareto};
use armlab::registry::Registry;
use armlab::scenario::load::overrides_from;
use std::path::{Path, PathBuf};

/// The margin every tuned rate keeps on the robustness suite.
const MIN_MARGIN: f64 = 2.0;
/// The issue's goal: worst regret and worst ratio to ct.
const GOAL_REGRET: f64 = 3.0;
const GOAL_RATIO: f64 = 0.2;

/// The margins of the four NN schemes on `dir` under `law`, from `cache` when it is there.
fn scan(
    reg: &Registry,
    dir: &str,
    law: &[String],
    opts: &MarginOptions,
    cache: &Path,
) -> armlab::Result<Vec<Margin>> {
    if let Ok(text) = std::fs::read_to_string(cache) {
        return Ok(serde_json::from_str(&text).expect("a cached scan reads back"));
    }
    let t = std::time::Instant::now();
    let scenarios = load_suite(Path::new(dir), law, reg)?;
    let nn: Vec<_> = ["tau", "force", "u", "xd"]
        .iter()
        .map(|n| reg.get(n).cloned().expect("built in"))
        .collect();
    let m = margins(&scenarios, &nn, opts, Parallel::default())?;
    std::fs::write(cache, serde_json::to_string_pretty(&m).expect("serialises"))
        .expect("the output folder is writable");
    eprintln!("{}: {:.0} s", cache.display(), t.elapsed().as_secs_f64());
    Ok(m)
}

/// One law: its name, the tuned choice and setting of each scheme, and every grid setting.
type Law = (
    String,
    Vec<(armlab::experiment::tune::Choice, Setting)>,
    Vec<Setting>,
);

/// A number for the table (DIV for ∞).
fn num(x: f64) -> String {
    if x.is_finite() {
        format!("{x:.3}")
    } else {
        "DIV".into()
    }
}

fn main() -> armlab::Result<()> {
    let mut args: Vec<String> = std::env::args().skip(1).collect();
    let mut opts = MarginOptions::default();
    if let Some(k) = args.iter().position(|a| a == "--per-decade") {
        opts.per_decade = args
            .get(k + 1)
            .and_then(|n| n.parse().ok())
            .expect("--per-decade takes a whole number");
        args.drain(k..k + 2);
    }
    let (out, laws) = args
        .split_first()
        .expect("usage: law_front [--per-decade N] OUT_DIR LAW...");
    let out = PathBuf::from(out);
    let reg = Registry::builtin();
    let nn = ["tau", "force", "u", "xd"];
    let grids = opts.grids(
        &nn.iter()
            .map(|n| reg.get(n).cloned().expect("built in"))
            .collect::<Vec<_>>(),
    );
    let mut all: Vec<Law> = Vec::new();
    for law in laws {
        let (name, o) = if law == "plain" {
            ("plain".to_string(), Vec::new())
        } else {
            let p = Path::new(law);
            let stem = p
                .file_stem()
                .unwrap_or_default()
                .to_string_lossy()
                .into_owned();
            (stem, overrides_from(p)?)
        };
        let dir = out.join(&name);
        std::fs::create_dir_all(&dir).expect("the output folder is writable");
        let rob = scan(
            &reg,
            "scenarios/robustness",
            &o,
            &opts,
            &dir.join("robustness.json"),
        )?;
        let held = scan(
            &reg,
            "scenarios/generalisation",
            &o,
            &opts,
            &dir.join("generalisation.json"),
        )?;
        let picks = tuned(&rob, &held, &grids, MIN_MARGIN);
        let every: Vec<Setting> = picks
            .iter()
            .flat_map(|(c, _)| settings(&rob, &held, &grids, c.controller))
            .collect();
        all.push((name, picks, every));
    }
    println!(
        "| law | scheme | η | margin (on) | robustness: worst regret (on) · median · converged · worst ratio to ct | generalisation: worst regret (on) · median · converged · worst ratio to ct | goal |"
    );
    println!("|---|---|---:|---|---|---|---|");
    for (name, picks, _) in &all {
        for (c, s) in picks {
            let side = |x: &armlab::experiment::front::SuiteStats| {
                format!(
                    "{} ({}) · {} · {}/{} · {} ({})",
                    num(x.worst_regret),
                    x.binding,
                    num(x.median_regret),
                    x.converged,
                    x.scenarios,
                    num(x.worst_ratio),
                    x.binding_ratio
                ) + &if x.excluded.is_empty() {
                    String::new()
                } else {
                    format!(" · left out: {}", x.excluded.join(", "))
                }
            };
            let ok = s.tuning.converged == s.tuning.scenarios
                && s.held_out.converged == s.held_out.scenarios
                && s.worst_regret() <= GOAL_REGRET
                && s.tuning.worst_ratio.max(s.held_out.worst_ratio) <= GOAL_RATIO;
            println!(
                "| {name} | {} | {} | {}× ({}){} | {} | {} | {} |",
                c.controller,
                c.rate,
                armlab::text::short(c.min_margin),
                c.tightest,
                match (c.feasible, c.kept_base) {
                    (true, _) => "",
                    (false, false) => ", short of 2×: the widest",
                    (false, true) => ", no rate works everywhere: tune keeps the base's",
                },
                side(&s.tuning),
                side(&s.held_out),
                if ok { "reached" } else { "not reached" }
            );
        }
    }
    let panels: Vec<FrontPanel> = nn
        .iter()
        .map(|scheme| FrontPanel {
            scheme: scheme.to_string(),
            lines: all
                .iter()
                .map(|(name, picks, every)| {
                    let mut points: Vec<(f64, f64)> = every
                        .iter()
                        .filter(|s| s.controller.name() == *scheme && s.on_front)
                        .map(|s| (s.min_margin, s.worst_regret()))
                        .collect();
                    points.sort_by(|a, b| a.0.total_cmp(&b.0));
                    let tuned = picks
                        .iter()
                        .find(|(c, _)| c.controller.name() == *scheme)
                        .map(|(_, s)| (s.min_margin, s.worst_regret()));
                    FrontLine {
                        law: name.clone(),
                        points,
                        tuned,
                    }
                })
                .collect(),
        })
        .collect();
    let json: Vec<_> = all
        .iter()
        .map(|(name, picks, every)| {
            serde_json::json!({
                "law": name,
                "tuned": picks.iter().map(|(c, s)| serde_json::json!({"choice": c, "setting": s})).collect::<Vec<_>>(),
                "front": every.iter().filter(|s| s.on_front).collect::<Vec<_>>(),
            })
        })
        .collect();
    std::fs::write(
        out.join("front.json"),
        serde_json::to_string_pretty(&json).expect("serialises"),
    )
    .expect("the output folder is writable");
    for ext in ["svg", "png"] {
        pareto(
            &panels,
            (MIN_MARGIN, GOAL_REGRET),
            &out.join(format!("front.{ext}")),
        )
        .expect("the figure draws");
    }
    Ok(())
}
