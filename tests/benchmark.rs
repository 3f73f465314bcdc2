//! The benchmark: shards and merges, the fixed reference set, margins against independent runs,
//! η-insensitivity under a cap, refusals, and the leaderboard's outputs. On a small protocol
//! (`tests/data/benchmark/tiny.toml`: two 2 s scenarios, five seeds, coarse searches).

mod common;

use armlab::experiment::Parallel;
use armlab::experiment::benchmark::results::{self, Results, ShardOutput};
use armlab::experiment::benchmark::{self, Entry, Protocol, entry, reference};
use armlab::registry::Registry;
use common::{armlab, stderr, tmp_dir};
use std::path::Path;

const TINY: &str = "tests/data/benchmark/tiny.toml";

fn tiny() -> Protocol {
    Protocol::load(Path::new(TINY), &Registry::builtin(), false).unwrap()
}

/// The entries of the tiny protocol with these beside ct.
fn entries(p: &Protocol, given: &[&str]) -> Vec<Entry> {
    let reg = Registry::builtin();
    let given: Vec<Entry> = given
        .iter()
        .map(|g| Entry::parse(g, &reg, Path::new("."), "test").unwrap())
        .collect();
    entry::entries(p, &reg, &given).unwrap()
}

fn shard(p: &Protocol, e: &[Entry], s: (usize, usize)) -> ShardOutput {
    benchmark::run_shard(p, &Registry::builtin(), e, s, Parallel::default()).unwrap()
}

fn json(r: &Results) -> String {
    serde_json::to_string(r).unwrap()
}

#[test]
fn a_whole_benchmark_and_the_merge_of_its_shards_are_bit_identical() {
    let p = tiny();
    let e = entries(&p, &["u", "adaptive"]);
    let whole = benchmark::run(&p, &Registry::builtin(), &e, Parallel::default()).unwrap();
    // Shards given in any order; a shard's rows are only its units.
    let parts: Vec<ShardOutput> = [2, 0, 1].iter().map(|&i| shard(&p, &e, (i, 3))).collect();
    let total: usize = parts.iter().map(|s| s.runs.len() + s.margins.len()).sum();
    assert_eq!(total, whole.meta.units);
    assert!(parts.iter().all(|s| s.runs.len() + s.margins.len() < total));
    let merged = results::merge(parts).unwrap();
    assert_eq!(json(&whole), json(&merged));
    // One world per run or many: the same results.
    let alone = Parallel {
        batch: 1,
        ..Parallel::default()
    };
    let single = benchmark::run(&p, &Registry::builtin(), &e, alone).unwrap();
    assert_eq!(json(&whole), json(&single));
}

#[test]
fn a_merge_refuses_other_protocols_other_builds_and_missing_or_doubled_shards() {
    let p = tiny();
    let e = entries(&p, &["u"]);
    let (a, b) = (shard(&p, &e, (0, 2)), shard(&p, &e, (1, 2)));
    let err = |parts: Vec<ShardOutput>| results::merge(parts).unwrap_err().to_string();
    let mut other = b.clone();
    other.meta.hash = "0000000000000000".into();
    assert!(err(vec![a.clone(), other]).contains("different protocols"));
    let mut other = b.clone();
    other.meta.quick = true;
    assert!(err(vec![a.clone(), other]).contains("different protocols"));
    let mut other = b.clone();
    other.meta.build.commit = "another".into();
    assert!(err(vec![a.clone(), other]).contains("different builds"));
    let m = err(vec![a.clone()]);
    assert!(m.contains("missing 1/2"), "{m}");
    let m = err(vec![a.clone(), a.clone()]);
    assert!(m.contains("twice 0/2"), "{m}");
    let mut other = b.clone();
    other.meta.entries.pop();
    assert!(err(vec![a.clone(), other]).contains("different benchmark runs"));
    assert!(results::merge(vec![a, b]).is_ok());
}

#[test]
fn an_entrys_scores_and_intervals_do_not_depend_on_the_other_entries() {
    let p = tiny();
    let reg = Registry::builtin();
    let alone = benchmark::run(&p, &reg, &entries(&p, &["u"]), Parallel::default()).unwrap();
    let among = benchmark::run(
        &p,
        &reg,
        &entries(&p, &["adaptive", "u", "lewis"]),
        Parallel::default(),
    )
    .unwrap();
    let row = |r: &Results| r.board.iter().find(|b| b.entry == "u").unwrap().clone();
    let (x, y) = (row(&alone), row(&among));
    assert_eq!(x.aggregates, y.aggregates);
    assert_eq!(x.p_improvement_over_ct, y.p_improvement_over_ct);
    assert_eq!(x.worst_regret, y.worst_regret);
    let scores = |r: &Results| -> Vec<f64> {
        r.runs
            .iter()
            .filter(|s| s.run.entry == "u")
            .map(|s| s.score)
            .collect()
    };
    assert_eq!(scores(&alone), scores(&among));
}

#[test]
fn scores_follow_the_floor_regret_against_the_fixed_reference() {
    let p = tiny();
    let r = benchmark::run(
        &p,
        &Registry::builtin(),
        &entries(&p, &["u"]),
        Parallel::default(),
    )
    .unwrap();
    let refv = reference::read(&p).unwrap();
    for s in r
        .runs
        .iter()
        .filter(|s| s.run.variant == benchmark::plan::Variant::Own)
    {
        let v = refv
            .scenarios
            .iter()
            .find(|v| v.key == s.run.scenario)
            .unwrap();
        let eps = (1e-3 * v.e_ct_m).max(1e-9);
        match s.run.rms_error_late_m {
            Some(e) => {
                let want = (e + eps) / (v.e_star_m + eps);
                assert_eq!(s.regret, Some(want));
                assert_eq!(s.score, (1.0 - want.log10() / 3.0).max(0.0));
            }
            None => assert!(s.run.diverged && s.score == 0.0 && s.regret.is_none()),
        }
    }
    // ct on the paper scenario: 6.7 mm against the best of u's grid, about 37 µm: R ≈ 150, a
    // score of about 1/3.
    let ct = r.board.iter().find(|b| b.entry == "ct").unwrap();
    let worst = ct.worst_regret.value.unwrap();
    assert!((100.0..300.0).contains(&worst), "{worst}");
    // u at its paper rate diverges under one period of delay on every seed: half its runs.
    let u = r.board.iter().find(|b| b.entry == "u").unwrap();
    assert_eq!(u.converged, [5, 10]);
    assert!(u.worst_regret.value.is_none() && u.worst_regret.at.starts_with("s/delay"));
}

#[test]
fn a_cap_that_makes_the_step_is_found_rate_insensitive_and_its_step_margin_is_finite() {
    let p = tiny();
    let r = benchmark::run(
        &p,
        &Registry::builtin(),
        &entries(&p, &["u", "u@tests/data/benchmark/capped.toml"]),
        Parallel::default(),
    )
    .unwrap();
    let row = |n: &str| r.board.iter().find(|b| b.entry == n).unwrap();
    // η = 1000 under the stability bound: ten times that changes nothing, on every scenario.
    assert_eq!(row("u@capped").rate_insensitive, Some([2, 2]));
    assert_eq!(row("u").rate_insensitive, Some([0, 2]));
    // The margin on the effective step still finds the edge of the capped law, below the top.
    let m = row("u@capped").step_margin.clone().unwrap();
    assert_eq!(m.open, 0, "{m:?}");
    assert!(m.median.unwrap() < 64.0, "{m:?}");
}

#[test]
fn the_edges_a_search_reports_are_where_independent_runs_stop_working() {
    let p = tiny();
    let reg = Registry::builtin();
    let capped = "u@tests/data/benchmark/capped.toml";
    let r = benchmark::run(&p, &reg, &entries(&p, &[capped]), Parallel::default()).unwrap();
    let row = r
        .margins
        .iter()
        .find(|m| m.entry == "u@capped" && m.knob == "delay" && m.scenario == "s/paper")
        .unwrap();
    let (works, fails) = (row.edge.works.unwrap(), row.edge.fails.unwrap());
    // One physics step apart: the search ends at its quantum.
    assert!((fails - works - 0.001).abs() < 1e-12, "{:?}", row.edge);
    let at = |delay_s: f64, name: &str| {
        let steps = (delay_s / 0.001).round() as usize;
        let mut set: Vec<String> =
            armlab::scenario::load::overrides_from(Path::new("tests/data/benchmark/capped.toml"))
                .unwrap();
        set.extend([
            "timing.duration_s=2.0".to_string(),
            format!("io.delay_periods={}", steps / 10),
            format!("io.delay_steps={}", steps % 10),
        ]);
        let sc = Registry::builtin()
            .load(Path::new("tests/data/benchmark/suite/paper.toml"), &set)
            .unwrap();
        let s = common::summary(&sc, name);
        (!s.diverged).then_some(s.rms_error_late_m)
    };
    let beats = |d: f64| match (at(d, "u"), at(d, "ct")) {
        (Some(o), Some(c)) => o < c,
        (Some(_), None) => true,
        _ => false,
    };
    assert!(beats(works), "u@capped should work at {works} s of delay");
    assert!(!beats(fails), "u@capped should fail at {fails} s of delay");
}

#[test]
fn a_protocol_that_fixes_too_little_or_a_stale_reference_is_refused_naming_the_key() {
    let dir = tmp_dir("bench-bad");
    let text = std::fs::read_to_string(TINY).unwrap();
    let write = |name: &str, t: &str| {
        let f = dir.join(name);
        std::fs::write(&f, t).unwrap();
        f
    };
    let load = |f: &Path| {
        Protocol::load(f, &Registry::builtin(), false)
            .unwrap_err()
            .to_string()
    };
    let f = write(
        "seeds.toml",
        &text.replace("seeds = [1, 2, 3, 4, 5]", "seeds = [1, 2]"),
    );
    let m = load(&f);
    assert!(m.contains("key `seeds`") && m.contains("at least 5"), "{m}");
    let f = write(
        "family.toml",
        &text.replace("[margins.effects.noise_rad]", "[margins.effects.wind_n]"),
    );
    let m = load(&f);
    assert!(
        m.contains("margins.effects.wind_n") && m.contains("payload_kg"),
        "{m}"
    );
    // The reference values were computed for the suites as they were: another duration makes
    // them stale, and a run says how to recompute them.
    let abs = std::env::current_dir()
        .unwrap()
        .join("tests/data/benchmark");
    let moved = text
        .replace("duration_s = 2.0", "duration_s = 3.0")
        .replace("dir = \"suite\"", &format!("dir = {:?}", abs.join("suite")))
        .replace(
            "\"suite/paper.toml\"",
            &format!("{:?}", abs.join("suite/paper.toml")),
        )
        .replace(
            "file = \"tiny/reference.json\"",
            &format!("file = {:?}", abs.join("tiny/reference.json")),
        );
    let f = write("longer.toml", &moved);
    let p = Protocol::load(&f, &Registry::builtin(), false).unwrap();
    let m = reference::read(&p).unwrap_err().to_string();
    assert!(
        m.contains("another definition") && m.contains("--reference-set"),
        "{m}"
    );
}

#[test]
fn the_committed_tiny_reference_is_what_the_reference_set_gives() {
    let p = tiny();
    let got = reference::compute(&p, &Registry::builtin(), Parallel::default()).unwrap();
    let have = reference::read(&p).unwrap();
    assert_eq!(got.definition, have.definition);
    assert_eq!(got.scenarios, have.scenarios);
    // e* is the best of the set and ct's error is ct's: u learns the paper scenario's error
    // away, 6.7 mm to tens of µm.
    let paper = got.scenarios.iter().find(|v| v.key == "s/paper").unwrap();
    assert!(
        paper.e_star_m < 1e-4 && paper.best.starts_with("u@"),
        "{paper:?}"
    );
    assert!((5e-3..9e-3).contains(&paper.e_ct_m), "{paper:?}");
}

#[test]
fn the_leaderboard_files_hold_every_entry_and_chart_and_the_cli_merges_shards() {
    let dir = tmp_dir("bench-cli");
    let d = |s: &str| dir.join(s).display().to_string();
    for i in 0..2 {
        let o = armlab(&[
            "benchmark",
            TINY,
            "--entry",
            "u",
            "--shard",
            &format!("{i}/2"),
            "--out-dir",
            &d(&format!("s{i}")),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let o = armlab(&[
        "benchmark-merge",
        &d("s0"),
        &d("s1"),
        "--out-dir",
        &d("merged"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let o = armlab(&["benchmark", TINY, "--entry", "u", "--out-dir", &d("whole")]);
    assert!(o.status.success(), "{}", stderr(&o));
    let read = |p: &str| std::fs::read_to_string(dir.join(p)).unwrap();
    for f in ["results.json", "leaderboard.md", "leaderboard.html"] {
        assert_eq!(
            read(&format!("whole/{f}")),
            read(&format!("merged/{f}")),
            "{f}"
        );
    }
    let html = read("whole/leaderboard.html");
    let count = |needle: &str| html.matches(needle).count();
    assert_eq!(count("<polyline class=\"profile\""), 2);
    assert_eq!(count("<rect class=\"cell\""), 2 * 2);
    assert_eq!(count("<rect class=\"ci\""), 3 * 2);
    assert!(!html.contains("http://") && !html.contains("https://") && !html.contains("src="));
    let md = read("whole/leaderboard.md");
    assert!(
        md.contains("| 1 | u |") && md.contains("| 2 | ct |"),
        "{md}"
    );
    // A merge of one shard of two is refused, and writes nothing.
    let o = armlab(&["benchmark-merge", &d("s0"), "--out-dir", &d("half")]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("missing 1/2") && !dir.join("half").exists());
}

#[test]
#[ignore = "about 900 runs of 16 s; .ci/run runs it"]
fn the_committed_v1_reference_values_are_what_the_reference_set_gives_on_two_scenarios() {
    let p = Protocol::load(Path::new("benchmarks/v1.toml"), &Registry::builtin(), false).unwrap();
    let have = reference::read(&p).unwrap();
    let keys = ["robustness/control_delay", "three_link/payload_0p5_3l"];
    let (got, runs) =
        reference::values(&p, &Registry::builtin(), &keys, Parallel::default()).unwrap();
    assert_eq!(runs, 2 * have.runs / have.scenarios.len());
    for v in &got {
        let h = have.scenarios.iter().find(|h| h.key == v.key).unwrap();
        assert_eq!(v, h);
    }
}

#[test]
fn the_v1_protocol_fixes_five_seeds_four_suites_and_its_quick_subset_loads() {
    let reg = Registry::builtin();
    let p = Protocol::load(Path::new("benchmarks/v1.toml"), &reg, false).unwrap();
    assert!(p.seeds.len() >= 5);
    let suites: std::collections::BTreeSet<&str> =
        p.scenarios.iter().map(|s| s.suite.as_str()).collect();
    assert_eq!(
        suites.into_iter().collect::<Vec<_>>(),
        ["generalisation", "robustness", "structural", "three_link"]
    );
    assert!(
        p.scenarios
            .iter()
            .all(|s| s.scenario.timing.duration_s == 16.0)
    );
    // The protocol's seeds replace the generalisation suite's seed_* scenarios.
    assert!(!p.scenarios.iter().any(|s| s.name.starts_with("seed_")));
    assert_eq!(p.scenarios.len(), 16 + 11 + 15 + 14);
    let refv = reference::read(&p).unwrap();
    assert_eq!(refv.scenarios.len(), p.scenarios.len());
    let q = Protocol::load(Path::new("benchmarks/v1.toml"), &reg, true).unwrap();
    assert_ne!(q.hash, p.hash);
    assert_eq!(q.definition, p.definition);
    assert!(q.scenarios.len() < p.scenarios.len());
}

#[test]
fn the_committed_v1_results_read_under_their_old_keys_and_the_protocol_hash_is_theirs() {
    // docs/leaderboard/results.json was written before `eta_insensitive` became
    // `rate_insensitive`: it reads through the alias, every row's value the file's.
    let text = std::fs::read_to_string("docs/leaderboard/results.json").unwrap();
    let r: Results = serde_json::from_str(&text).unwrap();
    let raw: serde_json::Value = serde_json::from_str(&text).unwrap();
    let rows = raw["board"].as_array().unwrap();
    assert_eq!(r.board.len(), rows.len());
    assert!(r.board.iter().any(|b| b.rate_insensitive.is_some()));
    for (b, j) in r.board.iter().zip(rows) {
        let want: Option<[usize; 2]> =
            serde_json::from_value(j["eta_insensitive"].clone()).unwrap();
        assert_eq!(b.rate_insensitive, want, "{}", b.entry);
    }
    // Written again, it says `rate_insensitive`, and reads back the same.
    let again = json(&r);
    assert!(again.contains("\"rate_insensitive\"") && !again.contains("\"eta_insensitive\""));
    assert_eq!(serde_json::from_str::<Results>(&again).unwrap(), r);
    // The key names are not part of the protocol: its hash is still the one the results carry.
    let p = Protocol::load(Path::new("benchmarks/v1.toml"), &Registry::builtin(), false).unwrap();
    assert_eq!(p.hash, r.meta.hash);
}
