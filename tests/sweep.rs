//! Sweeps: deterministic across threads and shards, and divergence is a result, not a crash.

mod common;

use armlab::experiment::Parallel;
use armlab::experiment::sweep::{Sweep, SweepOutput, merge};
use armlab::output::{Exporter, Markdown};
use std::path::Path;

fn small() -> Sweep {
    Sweep::load(Path::new("tests/data/sweep_small.toml"), common::reg()).unwrap()
}

fn threads(n: usize) -> Parallel<'static> {
    Parallel {
        threads: n,
        ..Parallel::default()
    }
}

/// The results without wall-clock fields, which are the only non-deterministic ones.
fn results_without_wall_time(out: &SweepOutput) -> Vec<(usize, String, String)> {
    out.results
        .iter()
        .map(|r| {
            let mut s = r.summary.clone();
            s.wall_s = 0.0;
            s.steps_per_s = 0.0;
            (
                r.case.index,
                r.case.controller.to_string(),
                serde_json::to_string(&s).unwrap(),
            )
        })
        .collect()
}

#[test]
fn sweep_table_is_identical_for_one_and_two_threads_and_for_merged_shards() {
    let sweep = small();
    assert_eq!(sweep.cases.len(), 12);
    let one = sweep.run(0, 1, threads(1)).unwrap();
    let two = sweep.run(0, 1, threads(2)).unwrap();
    assert_eq!(Markdown.sweep(&one), Markdown.sweep(&two));
    assert_eq!(
        results_without_wall_time(&one),
        results_without_wall_time(&two)
    );
    // Three interleaved shards, merged out of order.
    let shards: Vec<_> = [2, 0, 1]
        .iter()
        .map(|&i| (format!("shard {i}"), sweep.run(i, 3, threads(1)).unwrap()))
        .collect();
    assert!(shards.iter().all(|s| s.1.results.len() == 4));
    let merged = merge(shards).unwrap();
    assert_eq!(Markdown.sweep(&merged), Markdown.sweep(&one));
    assert_eq!(
        results_without_wall_time(&merged),
        results_without_wall_time(&one)
    );
}

#[test]
fn merging_incomplete_shards_is_refused() {
    let sweep = small();
    let a = sweep.run(0, 2, threads(1)).unwrap();
    let err = merge(vec![("a".into(), a.clone())])
        .unwrap_err()
        .to_string();
    assert!(err.contains("shard(s) 1/2 missing"), "{err}");
    // The same shard twice is refused, naming both.
    let err = merge(vec![("a".into(), a.clone()), ("b".into(), a.clone())])
        .unwrap_err()
        .to_string();
    assert!(err.contains("b: shard 0/2 again (also in a)"), "{err}");
    // A shard of another sweep (same name, cases and axes, other values) is refused by name.
    let mut other = sweep.run(1, 2, threads(1)).unwrap();
    other.fingerprint = "0".repeat(64);
    let err = merge(vec![("a".into(), a), ("odd".into(), other)])
        .unwrap_err()
        .to_string();
    assert!(err.contains("odd: a shard of another sweep"), "{err}");
}

#[test]
fn a_diverging_case_is_reported_while_its_neighbours_complete() {
    let out = small().run(0, 1, threads(2)).unwrap();
    for r in &out.results {
        let s = &r.summary;
        if r.case.controller == "xd" {
            assert!(s.diverged, "xd at η = 5 should diverge: {s:?}");
            assert!(s.steps < 3000, "a diverged run stops early");
        } else {
            assert!(!s.diverged, "{} diverged", r.case.controller);
            assert_eq!(s.steps, 3000);
            assert!(s.rms_error_late_m.is_finite());
        }
    }
    let t = Markdown.sweep(&out);
    let xd_row = t.lines().find(|l| l.starts_with("| xd |")).unwrap();
    assert!(xd_row.trim_end().ends_with("| 4 |"), "{xd_row}");
}

#[test]
fn every_shipped_sweep_loads() {
    // Each file's cases are the product of its axes and its controllers (every registered one
    // when the file names none), each case a distinct (controller, values) pair.
    let every = common::reg().all().len();
    for (f, count) in [
        ("sweeps/eta.toml", 13 * 4),
        ("sweeps/mass_error.toml", 12 * every),
        ("sweeps/baselines.toml", 16 * 2),
        ("sweeps/paper_1000.toml", 1000),
    ] {
        let s = Sweep::load(Path::new(f), common::reg()).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.cases.len(), count, "{f}");
        let distinct: std::collections::BTreeSet<String> = s
            .cases
            .iter()
            .map(|(c, _, _)| format!("{} {:?}", c.controller, c.values))
            .collect();
        assert_eq!(distinct.len(), count, "{f}: repeated cases");
    }
    // The timing sweep of the README: 200 seeded model draws × 5 controllers.
    let p = Sweep::load(Path::new("sweeps/paper_1000.toml"), common::reg()).unwrap();
    assert_eq!(p.cases.len(), 1000);
    let seeds: std::collections::BTreeSet<u64> = p.cases.iter().map(|(_, sc, _)| sc.seed).collect();
    assert_eq!(seeds.len(), 200, "every draw is a different model");
    // The η sweep: 13 values × 4 schemes, and each case sets its own scheme's η.
    let eta = Sweep::load(Path::new("sweeps/eta.toml"), common::reg()).unwrap();
    assert_eq!(eta.cases.len(), 52);
    for (case, sc, spec) in &eta.cases {
        let v: f64 = case.values[0].1.parse().unwrap();
        assert_eq!(spec.rate_on(sc), Some(v), "{}", case.controller);
    }
}

#[test]
fn the_csv_has_the_case_the_axes_and_every_summary_field_in_order() {
    use armlab::output::Csv;
    let out = small().run(0, 1, threads(2)).unwrap();
    let text = Csv.sweep(&out);
    let mut reader = csv::Reader::from_reader(text.as_bytes());
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    // The summary's fields, in declaration order, from serde: the same names as the JSON.
    let json = serde_json::to_value(&out.results[0].summary).unwrap();
    let fields = json.as_object().unwrap().len();
    let n_axes = out.axes.len();
    assert_eq!(header.len(), 1 + n_axes + fields);
    assert_eq!(header[0], "case");
    assert_eq!(header[1..=n_axes], out.axes[..]);
    assert_eq!(header[1 + n_axes], "scenario");
    assert_eq!(header.last().unwrap(), "steps_per_s");
    for h in &header[1 + n_axes..] {
        assert!(json.get(h).is_some(), "{h} is not a summary field");
    }
    // One row per case, with its axis values, and the late error reads back exactly.
    let rows: Vec<csv::StringRecord> = reader.records().map(|r| r.unwrap()).collect();
    assert_eq!(rows.len(), out.results.len());
    let late = header.iter().position(|h| h == "rms_error_late_m").unwrap();
    for (row, r) in rows.iter().zip(&out.results) {
        assert_eq!(row[0].parse::<usize>().unwrap(), r.case.index);
        assert_eq!(row[1], r.case.values[0].1);
        let x = &row[late];
        if r.summary.diverged && r.summary.rms_error_late_m.is_nan() {
            assert_eq!(x, "");
        } else {
            assert_eq!(x.parse::<f64>().unwrap(), r.summary.rms_error_late_m);
        }
    }
}

#[test]
fn the_rate_axis_sets_each_controllers_own_learning_rate_baselines_included() {
    // `controller.nn.eta.{controller}` (or `{scheme}`) is the rate axis: η for an NN scheme, γ for
    // adaptive, f and g for lewis; ct has no rate and runs once per value, unchanged.
    let dir = common::tmp_dir("sweep-rates");
    let file = common::rate_sweep(&dir, &["ct", "u", "adaptive", "lewis"], &[]);
    let sweep = Sweep::load(&file, common::reg()).unwrap();
    let paper = armlab::scenario::Scenario::paper();
    assert_eq!(sweep.cases.len(), 8);
    // Every controller's table as the paper scenario has it, by key.
    let tables = |sc: &armlab::scenario::Scenario| {
        ["nn", "adaptive", "lewis"].map(|k| sc.controller_table(k).cloned())
    };
    for (case, sc, _) in &sweep.cases {
        let v: f64 = case.values[0].1.parse().unwrap();
        let rates = (
            common::rate(sc, "u"),
            common::rate(sc, "adaptive"),
            armlab::registry::lewis::file(sc)
                .map(|l| (l.f, l.g))
                .unwrap(),
        );
        let own = (
            common::rate(&paper, "u"),
            common::rate(&paper, "adaptive"),
            (215.0, 215.0),
        );
        match case.controller.name() {
            "ct" => assert_eq!(tables(sc), tables(&paper)),
            // f and g move together: g keeps its ratio to f (1 in the paper scenario).
            "u" => assert_eq!(rates, (v, own.1, own.2)),
            "adaptive" => assert_eq!(rates, (own.0, v, own.2)),
            "lewis" => assert_eq!(rates, (own.0, own.1, (v, v))),
            other => panic!("unexpected controller {other}"),
        }
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn summaries_and_sweep_cases_written_with_the_old_key_scheme_still_read() {
    use armlab::sim::metrics::Summary;
    // tests/data/old_keys/summary.json is docs/figures/summary.json as written when the key was `scheme` (without the wall-clock
    // fields, which a committed file leaves out: they are put back to read it as summaries).
    let text = std::fs::read_to_string("tests/data/old_keys/summary.json").unwrap();
    let mut raw: serde_json::Value = serde_json::from_str(&text).unwrap();
    for r in raw.as_array_mut().unwrap() {
        r["wall_s"] = 1.0.into();
        r["steps_per_s"] = 1.0.into();
    }
    let rows: Vec<Summary> = serde_json::from_value(raw.clone()).unwrap();
    assert!(rows.len() >= 6);
    for (s, j) in rows.iter().zip(raw.as_array().unwrap()) {
        assert_eq!(s.controller.name(), j["scheme"].as_str().unwrap());
        assert_eq!(s.rms_error_late_m, j["rms_error_late_m"].as_f64().unwrap());
    }
    let now = serde_json::to_value(&rows[0]).unwrap();
    assert!(now.get("controller").is_some() && now.get("scheme").is_none());
    // A sweep's output of before: its cases said `scheme`.
    let out = small().run(0, 2, threads(2)).unwrap();
    let old = serde_json::to_string(&out)
        .unwrap()
        .replace("\"controller\":", "\"scheme\":");
    assert!(old.contains("\"scheme\":"));
    let back: SweepOutput = serde_json::from_str(&old).unwrap();
    // (Compared as text: a diverged case's NaN is not equal to itself.)
    assert_eq!(
        serde_json::to_string(&back).unwrap(),
        serde_json::to_string(&out).unwrap()
    );
}

#[test]
fn a_sweep_file_in_the_old_spelling_gives_the_same_cases() {
    // `schemes` and `{scheme}` were the keys' first names: a file that uses them loads to the same
    // cases, with the same scenarios, as the shipped one in the new spelling.
    let dir = common::tmp_dir("sweep-old-spelling");
    let base = std::env::current_dir().unwrap().join("scenarios");
    let new = std::fs::read_to_string("sweeps/baselines.toml")
        .unwrap()
        .replace("\"../scenarios/", &format!("\"{}/", base.display()));
    assert!(new.contains("controllers = ") && new.contains("{controller}"));
    let old = new
        .replace("controllers = ", "schemes = ")
        .replace("{controller}", "{scheme}");
    let load = |name: &str, text: &str| {
        let p = dir.join(name);
        std::fs::write(&p, text).unwrap();
        Sweep::load(&p, common::reg()).unwrap()
    };
    let (a, b) = (load("new.toml", &new), load("old.toml", &old));
    assert_eq!(a.cases.len(), 16 * 2);
    assert_eq!(a.cases.len(), b.cases.len());
    for ((ca, sa, _), (cb, sb, _)) in a.cases.iter().zip(&b.cases) {
        assert_eq!(ca.controller, cb.controller);
        assert_eq!(ca.values.len(), 1);
        assert_eq!(sa.to_toml(), sb.to_toml(), "case {}", ca.index);
    }
    // Each case's rate is its axis value, in both (γ for adaptive, f for lewis).
    for (case, sc, spec) in &b.cases {
        let v: f64 = case.values[0].1.parse().unwrap();
        assert_eq!(spec.rate_on(sc), Some(v), "{}", case.controller);
    }
}
