//! Stability margins and robust tuning: the scan's edges are where runs start to fail, the scan
//! does not depend on the number of threads or the batch size, and the shipped tuned rates are
//! what `armlab tune` chooses.

mod common;

use armlab::control::ControllerId;
use armlab::experiment::Parallel;
use armlab::experiment::margins::{MarginOptions, margins};
use armlab::registry::ControllerSpec;
use std::sync::Arc;

/// A short paper scenario and a coarse grid (one point per decade), so the test runs in seconds.
fn small() -> (Vec<armlab::scenario::Scenario>, MarginOptions) {
    let sc = common::paper(&["timing.duration_s=4.0"]);
    let opts = MarginOptions {
        per_decade: 1,
        refine_to: 1.25,
    };
    (vec![sc], opts)
}

/// The built-in controllers named.
fn specs(names: &[&str]) -> Vec<Arc<ControllerSpec>> {
    names.iter().map(|n| common::spec(n).clone()).collect()
}

/// Whether controller `s` at rate `rate` works on `sc`, from runs of its own (not the scan's): it
/// does not diverge and ends below ct's late error; with that late error.
fn works_alone(sc: &armlab::scenario::Scenario, s: ControllerId, rate: f64) -> (bool, f64) {
    use armlab::experiment::{Case, summarize_many};
    let at = common::with_rate(sc, s.name(), rate);
    let cases = [
        Case::new(sc, common::spec("ct")),
        Case::new(&at, common::spec(s.name())),
    ];
    let r = summarize_many(&cases, Parallel::default()).unwrap();
    let (ct, x) = (r[0].as_ref().unwrap(), r[1].as_ref().unwrap());
    (
        !x.diverged && x.rms_error_late_m < ct.rms_error_late_m,
        x.rms_error_late_m,
    )
}

#[test]
fn the_refined_edge_works_and_the_next_probe_above_it_fails_within_the_refinement_factor() {
    let (sc, opts) = small();
    let m = margins(&sc, &specs(&["u", "xd"]), &opts, Parallel::default()).unwrap();
    for r in &m {
        // The scan's verdicts at its edges are those of independent runs: the edge works, the
        // probe above it does not, and the best rate's error is what a run at it gives.
        let hi = r.rate_high.unwrap();
        assert!(
            works_alone(&sc[0], r.controller, hi).0,
            "{:?}: a run at the edge {hi} fails",
            r.controller
        );
        let (ok, late) = works_alone(&sc[0], r.controller, r.rate_best.unwrap());
        assert!(
            ok && late == r.rms_error_late_best_m.unwrap(),
            "{:?}: best {late}",
            r.controller
        );
        if let Some(p) = r
            .probes
            .iter()
            .filter(|p| p.rate > hi)
            .min_by(|a, b| a.rate.total_cmp(&b.rate))
        {
            assert!(
                !works_alone(&sc[0], r.controller, p.rate).0,
                "{:?}: a run above the edge, at {}, works",
                r.controller,
                p.rate
            );
        }
        assert!(r.converges_anywhere, "{:?} converges nowhere", r.controller);
        // The scan's own verdicts agree: its edge works, its next probe above does not.
        let at = |rate: f64| r.probes.iter().find(|p| p.rate == rate).unwrap();
        assert!(
            at(hi).works,
            "{:?}: the edge {hi} does not work",
            r.controller
        );
        if !r.open_above {
            let above = r
                .probes
                .iter()
                .filter(|p| p.rate > hi)
                .min_by(|a, b| a.rate.total_cmp(&b.rate))
                .unwrap();
            assert!(
                !above.works,
                "{:?}: {} above the edge works",
                r.controller, above.rate
            );
            assert!(
                above.rate / hi <= 1.25 + 1e-9,
                "{:?}: bracket {hi}..{}",
                r.controller,
                above.rate
            );
        }
        // The margin is the edge over the scenario's own rate, and the best is inside.
        let own = common::rate(&sc[0], r.controller.name());
        assert_eq!(r.margin, Some(hi / own));
        let best = r.rate_best.unwrap();
        assert!(best >= r.rate_low.unwrap() && best <= hi);
        println!(
            "{:?}: works {:?}..{hi}, margin {:.2}",
            r.controller,
            r.rate_low,
            hi / own
        );
    }
}

#[test]
fn regret_is_the_own_rates_late_error_over_the_best_of_the_scan() {
    let (sc, opts) = small();
    let m = margins(&sc, &specs(&["tau", "xd"]), &opts, Parallel::default()).unwrap();
    for r in &m {
        // The own-rate run is an independent run at the scenario's own rate...
        let own = common::rate(&sc[0], r.controller.name());
        let (_, late) = works_alone(&sc[0], r.controller, own);
        assert_eq!(r.rms_error_late_own_m, Some(late), "{:?}", r.controller);
        // ...and regret is its late error over the scan's best, so at least 1 unless the own
        // rate (off the grid) beats every probe.
        let best = r.rms_error_late_best_m.unwrap();
        assert_eq!(r.regret, Some(late / best));
        let beats_grid = r
            .probes
            .iter()
            .all(|p| p.diverged || p.rms_error_late_m > late);
        assert!(r.regret.unwrap() >= 1.0 || beats_grid, "{r:?}");
        println!("{:?}: regret {:.3}", r.controller, r.regret.unwrap());
    }
}

/// `armlab tune --objective regret` on a one-scenario suite picks, of the grid rates that keep
/// the margin, the one with the lowest late error, and reports its regret against the scan's
/// best (what `armlab margins` finds on the same suite).
#[test]
fn tune_for_regret_picks_the_grid_rate_nearest_the_best_that_keeps_the_margin() {
    let d = common::tmp_dir("tune-regret");
    let base = std::env::current_dir()
        .unwrap()
        .join("scenarios/paper.toml");
    std::fs::write(
        d.join("short.toml"),
        format!(
            "base = {:?}\nname = \"short\"\n[timing]\nduration_s = 2.0\n",
            base.display().to_string()
        ),
    )
    .unwrap();
    let dir = d.to_str().unwrap();
    let o = common::armlab(&[
        "tune",
        dir,
        "--controllers",
        "xd",
        "--objective",
        "regret",
        "--json",
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let c: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let c = &c[0];
    assert_eq!(c["by"], "regret");
    let o = common::armlab(&["margins", "--dir", dir, "--controllers", "xd", "--json"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let m: Vec<armlab::experiment::margins::Margin> = serde_json::from_slice(&o.stdout).unwrap();
    let grid = armlab::experiment::margins::log_grid(1e-5, 1e2, 4);
    let best = m[0].rms_error_late_best_m.unwrap();
    let want = grid
        .iter()
        .filter(|&&e| armlab::experiment::tune::margin_at(&m[0], e) >= 2.0)
        .map(|&e| (e, armlab::experiment::tune::regret_at(&m[0], e)))
        .min_by(|a, b| a.1.total_cmp(&b.1).then(b.0.total_cmp(&a.0)))
        .unwrap();
    assert_eq!(c["rate"].as_f64().unwrap(), want.0);
    assert_eq!(c["objective"].as_f64().unwrap(), want.1);
    let late = m[0].probes.iter().find(|p| p.rate == want.0).unwrap();
    assert_eq!(want.1, late.rms_error_late_m / best);
    assert!(want.1 >= 1.0, "a grid rate beat the best: {}", want.1);
}

#[test]
fn the_scan_is_the_same_on_one_thread_and_on_two_and_for_any_batch_size() {
    let (sc, opts) = small();
    let one = |threads, batch| {
        let par = Parallel {
            threads,
            batch,
            ..Parallel::default()
        };
        let m = margins(&sc, &specs(&["force", "lewis"]), &opts, par).unwrap();
        serde_json::to_string(&m).unwrap()
    };
    let alone = one(1, 1);
    assert!(alone.contains("\"probes\""), "{alone}");
    assert_eq!(alone, one(2, 1));
    assert_eq!(alone, one(1, 0));
    assert_eq!(alone, one(2, 3));
}

/// The whole robustness suite, through the binary: `armlab tune` chooses exactly the rates of
/// `scenarios/tuned_robust.toml` (its header comment names the command), and `margins --json`
/// has every field for every scheme and scenario. Minutes; `.ci/run` runs it.
#[test]
#[ignore]
fn armlab_tune_reproduces_the_shipped_tuned_rates_and_margins_has_every_field() {
    let d = common::tmp_dir("tune");
    let out = d.join("tuned_robust.toml");
    let o = common::armlab(&[
        "tune",
        "scenarios/robustness",
        "--objective",
        "worst",
        "--min-margin",
        "2",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    // Everything but the command line and the base, which names the paper scenario as seen from
    // where the file is written (`paper.toml` beside it in scenarios/, a longer path from d).
    let body = |text: &str| -> Vec<String> {
        text.lines()
            .filter(|l| !l.starts_with("# Learning rates tuned") && !l.starts_with("base = "))
            .map(String::from)
            .collect()
    };
    let shipped = std::fs::read_to_string("scenarios/tuned_robust.toml").unwrap();
    let written = std::fs::read_to_string(&out).unwrap();
    assert_eq!(body(&written), body(&shipped));
    assert!(shipped.contains("\nbase = \"paper.toml\"\n"), "{shipped}");
    let base: toml::Table = written.parse().unwrap();
    let base = base["base"].as_str().unwrap();
    assert_eq!(
        std::fs::canonicalize(d.join(base)).unwrap(),
        std::fs::canonicalize("scenarios/paper.toml").unwrap(),
        "base = {base:?}"
    );
    assert!(shipped.contains("armlab tune scenarios/robustness --objective worst --min-margin 2"));

    let o = common::armlab(&["margins", "--controllers", "tau,force,u,xd", "--json"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = v.as_array().unwrap();
    assert_eq!(rows.len(), 4 * 16);
    for r in rows {
        for k in [
            "controller",
            "scenario",
            "rate_own",
            "rate_low",
            "rate_high",
            "rate_best",
            "rms_error_late_best_m",
            "margin",
            "rms_error_late_own_m",
            "regret",
            "converges_anywhere",
        ] {
            assert!(r.get(k).is_some(), "no {k} in {r}");
        }
    }
}

#[test]
fn a_non_ct_baseline_moves_the_bar_and_the_ratio_but_not_the_runs() {
    // The same scan against ct and against the oracle (the exact model: a lower bar). Every run
    // is the same run, so the probes' errors agree bit for bit; the bar is the baseline's own late
    // error, every verdict is `error < bar`, and the ratio to the baseline (own error / bar, the
    // ratio column of `tune`'s objective) scales by exactly ct's bar over the oracle's.
    use armlab::experiment::margins::margins_against;
    use armlab::experiment::{Case, summarize_many};
    let (sc, opts) = small();
    let scan = |b: &str| {
        margins_against(
            &sc,
            &specs(&["u"]),
            common::spec(b),
            &opts,
            Parallel::default(),
        )
        .unwrap()
    };
    let (by_ct, by_oracle) = (scan("ct"), scan("oracle"));
    let bars = summarize_many(
        &[
            Case::new(&sc[0], common::spec("ct")),
            Case::new(&sc[0], common::spec("oracle")),
        ],
        Parallel::default(),
    )
    .unwrap();
    let (bar_ct, bar_oracle) = (
        bars[0].as_ref().unwrap().rms_error_late_m,
        bars[1].as_ref().unwrap().rms_error_late_m,
    );
    println!("bars: ct {bar_ct:.3e} m, oracle {bar_oracle:.3e} m");
    assert!(
        bar_oracle < bar_ct / 2.0,
        "the oracle should set a lower bar"
    );
    let (a, b) = (&by_ct[0], &by_oracle[0]);
    assert_eq!((a.baseline.name(), b.baseline.name()), ("ct", "oracle"));
    assert_eq!(a.baseline_rms_error_late_m, bar_ct);
    assert_eq!(b.baseline_rms_error_late_m, bar_oracle);
    for (r, bar) in [(a, bar_ct), (b, bar_oracle)] {
        for p in &r.probes {
            assert_eq!(p.works, !p.diverged && p.rms_error_late_m < bar, "{p:?}");
        }
    }
    // The own-rate run is the same run; its ratio to the baseline scales as the bars do.
    let own = a.rms_error_late_own_m.unwrap();
    assert_eq!(b.rms_error_late_own_m, Some(own));
    let (ratio_ct, ratio_oracle) = (own / bar_ct, own / bar_oracle);
    assert!((ratio_oracle / ratio_ct - bar_ct / bar_oracle).abs() < 1e-12 * ratio_oracle);
    // A probe at a rate both scans ran agrees bit for bit, and works against the oracle only if
    // it works against ct: the oracle's working set is inside ct's.
    for p in &b.probes {
        if let Some(q) = a.probes.iter().find(|q| q.rate == p.rate) {
            assert_eq!(p.rms_error_late_m.to_bits(), q.rms_error_late_m.to_bits());
            assert!(
                !p.works || q.works,
                "η = {} works against the oracle only",
                p.rate
            );
        }
    }
    // The table's bar column names the baseline and shows its error.
    let t = armlab::output::markdown::margins_table(&by_oracle);
    assert!(
        t.lines()
            .next()
            .unwrap()
            .contains("| oracle late RMS (mm) |"),
        "{t}"
    );
    let row = t.lines().nth(2).unwrap();
    assert!(
        row.contains(&format!("| {:.3} |", bar_oracle * 1e3)),
        "{row}"
    );
}

#[test]
fn margins_and_choices_written_with_the_old_keys_still_read() {
    use armlab::experiment::margins::Margin;
    use armlab::experiment::tune::Choice;
    // tests/data/old_keys/margins.json is six rows of docs/figures/margins.json as written when
    // the keys were `scheme`, `eta_own`, `eta_low`,
    // `eta_high`, `eta_best` and each probe's `eta`: every value reads into the new fields.
    let text = std::fs::read_to_string("tests/data/old_keys/margins.json").unwrap();
    let raw: serde_json::Value = serde_json::from_str(&text).unwrap();
    let m: Vec<Margin> = serde_json::from_str(&text).unwrap();
    let rows = raw.as_array().unwrap();
    assert!(!m.is_empty() && m.len() == rows.len());
    for (r, j) in m.iter().zip(rows) {
        assert_eq!(r.controller.name(), j["scheme"].as_str().unwrap());
        assert_eq!(r.rate_own, j["eta_own"].as_f64().unwrap());
        assert_eq!(r.rate_low, j["eta_low"].as_f64());
        assert_eq!(r.rate_high, j["eta_high"].as_f64());
        assert_eq!(r.rate_best, j["eta_best"].as_f64());
        let probes = j["probes"].as_array().unwrap();
        assert_eq!(r.probes.len(), probes.len());
        for (p, q) in r.probes.iter().zip(probes) {
            assert_eq!(p.rate, q["eta"].as_f64().unwrap());
        }
    }
    // Written now, the keys are the new ones, and they read back to the same rows.
    let again = serde_json::to_value(&m).unwrap();
    let first = again[0].as_object().unwrap();
    for k in [
        "controller",
        "rate_own",
        "rate_low",
        "rate_high",
        "rate_best",
    ] {
        assert!(first.contains_key(k), "{k}");
    }
    assert!(!first.contains_key("scheme") && !first.contains_key("eta_own"));
    assert!(again[0]["probes"][0].get("rate").is_some());
    // (Compared as text: a diverged probe's NaN is not equal to itself.)
    let back: Vec<Margin> = serde_json::from_value(again.clone()).unwrap();
    assert!(
        serde_json::to_value(&back).unwrap() == again,
        "the rows read back differ"
    );
    // A tune choice (`tune --json`) of before reads too.
    let old = r#"{"scheme":"u","eta":0.5,"by":"worst","objective":0.1,"min_margin":2.0,
        "tightest":"viscous","feasible":true,"kept_base":false,"excluded":[]}"#;
    let c: Choice = serde_json::from_str(old).unwrap();
    assert_eq!((c.controller.name(), c.rate), ("u", 0.5));
    let now = serde_json::to_value(&c).unwrap();
    assert_eq!(
        (&now["controller"], &now["rate"]),
        (&"u".into(), &0.5.into())
    );
}
