//! Sweeps: deterministic across threads and shards, and divergence is a result, not a crash.

use armlab::sweep::{Sweep, merge, table};
use std::path::Path;

fn small() -> Sweep {
    Sweep::load(Path::new("tests/data/sweep_small.toml")).unwrap()
}

/// The results without wall-clock fields, which are the only non-deterministic ones.
fn results_without_wall_time(out: &armlab::sweep::SweepOutput) -> Vec<(usize, String, String)> {
    out.results
        .iter()
        .map(|r| {
            let mut s = r.summary.clone();
            s.wall_s = 0.0;
            s.steps_per_s = 0.0;
            (
                r.case.index,
                r.case.scheme.to_string(),
                serde_json::to_string(&s).unwrap(),
            )
        })
        .collect()
}

#[test]
fn sweep_table_is_identical_for_one_and_two_threads_and_for_merged_shards() {
    let sweep = small();
    assert_eq!(sweep.cases.len(), 12);
    let one = sweep.run(1, 0, 1, &|| {});
    let two = sweep.run(2, 0, 1, &|| {});
    assert_eq!(table(&one), table(&two));
    assert_eq!(
        results_without_wall_time(&one),
        results_without_wall_time(&two)
    );
    // Three interleaved shards, merged out of order.
    let shards: Vec<_> = [2, 0, 1]
        .iter()
        .map(|&i| sweep.run(1, i, 3, &|| {}))
        .collect();
    assert!(shards.iter().all(|s| s.results.len() == 4));
    let merged = merge(shards).unwrap();
    assert_eq!(table(&merged), table(&one));
    assert_eq!(
        results_without_wall_time(&merged),
        results_without_wall_time(&one)
    );
}

#[test]
fn merging_incomplete_shards_is_refused() {
    let sweep = small();
    let a = sweep.run(1, 0, 2, &|| {});
    let err = merge(vec![a]).unwrap_err();
    assert!(err.contains("missing"), "{err}");
}

#[test]
fn a_diverging_case_is_reported_while_its_neighbours_complete() {
    let out = small().run(2, 0, 1, &|| {});
    for r in &out.results {
        let s = &r.summary;
        if r.case.scheme.name() == "xd" {
            assert!(s.diverged, "xd at η = 5 should diverge: {s:?}");
            assert!(s.steps < 3000, "a diverged run stops early");
        } else {
            assert!(!s.diverged, "{} diverged", r.case.scheme);
            assert_eq!(s.steps, 3000);
            assert!(s.rms_error_late_m.is_finite());
        }
    }
    let t = table(&out);
    let xd_row = t.lines().find(|l| l.starts_with("| xd |")).unwrap();
    assert!(xd_row.trim_end().ends_with("| 4 |"), "{xd_row}");
}

#[test]
fn every_shipped_sweep_loads() {
    for f in ["sweeps/eta.toml", "sweeps/mass_error.toml"] {
        let s = Sweep::load(Path::new(f)).unwrap_or_else(|e| panic!("{e}"));
        assert!(!s.cases.is_empty());
    }
    // The η sweep: 13 values × 4 schemes, and each case sets its own scheme's η.
    let eta = Sweep::load(Path::new("sweeps/eta.toml")).unwrap();
    assert_eq!(eta.cases.len(), 52);
    for (case, sc) in &eta.cases {
        let v: f64 = case.values[0].1.parse().unwrap();
        assert_eq!(sc.controller.nn.eta.get(case.scheme), v);
    }
}
