//! Scenario files: what is accepted, what is refused, and how the refusal reads.

use armlab::control::Scheme;
use armlab::scenario::{PAPER_TOML, Scenario};

fn refuse(text: &str, overrides: &[&str]) -> String {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    match Scenario::parse(text, "bad.toml", &o) {
        Ok(_) => panic!("accepted a bad scenario ({overrides:?})"),
        Err(e) => e.0,
    }
}

fn edit(from: &str, to: &str) -> String {
    assert!(PAPER_TOML.contains(from), "{from} not in paper.toml");
    PAPER_TOML.replacen(from, to, 1)
}

#[test]
fn every_shipped_scenario_validates() {
    let mut n = 0;
    for dir in ["scenarios", "scenarios/robustness"] {
        let Ok(entries) = std::fs::read_dir(dir) else {
            continue;
        };
        for e in entries {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                Scenario::load(&p, &[]).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
    }
    assert!(n >= 4, "only {n} scenarios found");
}

#[test]
fn syntax_error_names_file_line_and_column() {
    let msg = refuse(&edit("seed = 1", "seed = = 1"), &[]);
    assert!(msg.starts_with("bad.toml:"), "{msg}");
    let line = PAPER_TOML
        .lines()
        .position(|l| l.starts_with("seed"))
        .unwrap()
        + 1;
    assert!(msg.contains(&format!(":{line}:")), "{msg}");
}

#[test]
fn unknown_key_is_refused_by_name() {
    let msg = refuse(
        &edit(
            "gravity_mps2 = 9.81",
            "gravity_mps2 = 9.81\ngravity_typo = 1.0",
        ),
        &[],
    );
    assert!(msg.contains("gravity_typo"), "{msg}");
    let msg = refuse(PAPER_TOML, &["arm.nonsense=3"]);
    assert!(msg.contains("nonsense"), "{msg}");
}

#[test]
fn wrong_type_names_the_key_and_the_expectation() {
    let msg = refuse(&edit("seed = 1", "seed = \"one\""), &[]);
    assert!(
        msg.contains("bad.toml:") && msg.contains("key `seed`") && msg.contains("u64"),
        "{msg}"
    );
    let msg = refuse(PAPER_TOML, &["timing.duration_s=long"]);
    assert!(
        msg.contains("timing.duration_s") && msg.contains("f64"),
        "{msg}"
    );
}

#[test]
fn out_of_range_values_are_refused_with_key_and_expectation() {
    let cases: &[(&[&str], &str, &str)] = &[
        (
            &["arm.masses_kg=[-0.8, 2.4]"],
            "arm.masses_kg[0]",
            "positive mass",
        ),
        (
            &["arm.lengths_m=[1.0, 0.0]"],
            "arm.lengths_m[1]",
            "positive length",
        ),
        (
            &["timing.physics_dt_s=0"],
            "timing.physics_dt_s",
            "positive time",
        ),
        (
            &["timing.control_period_s=0.0105"],
            "timing.control_period_s",
            "whole multiple",
        ),
        (&["arm.q0_rad=[0.3, 0.0]"], "arm.q0_rad", "singular"),
        (
            &["controller.nn.alpha=1.5"],
            "controller.nn.alpha",
            "momentum",
        ),
    ];
    for (o, key, expect) in cases {
        let msg = refuse(PAPER_TOML, o);
        assert!(msg.contains(key) && msg.contains(expect), "{o:?}: {msg}");
        assert!(msg.starts_with("bad.toml"), "{msg}");
    }
}

#[test]
fn event_after_the_end_of_the_run_is_refused() {
    let text = format!("{PAPER_TOML}\n[[events]]\nkind = \"freeze_learning\"\nt_s = 9.0\n");
    let msg = refuse(&text, &[]);
    assert!(
        msg.contains("events[0].t_s") && msg.contains("within the run"),
        "{msg}"
    );
}

#[test]
fn overrides_use_the_dotted_paths_of_the_file() {
    let o = vec![
        "controller.scheme=xd".to_string(),
        "timing.duration_s=2.5".to_string(),
        "controller.nn.eta.u=0.5".to_string(),
        "arm.q0_rad=[0.1, 1.0]".to_string(),
    ];
    let s = Scenario::parse(PAPER_TOML, "paper.toml", &o).unwrap();
    assert_eq!(s.controller.scheme, Scheme::Xd);
    assert_eq!(s.timing.duration_s, 2.5);
    assert_eq!(s.controller.nn.eta.u, 0.5);
    assert_eq!(s.arm.q0_rad, [0.1, 1.0]);
    // And the resolved scenario round-trips through its TOML text.
    let again = Scenario::parse(&s.to_toml(), "resolved.toml", &[]).unwrap();
    assert_eq!(again, s);
}

#[test]
fn paper_minus10_differs_from_paper_only_in_the_sign_of_the_error() {
    let a = Scenario::paper();
    let b = Scenario::load(std::path::Path::new("scenarios/paper_minus10.toml"), &[]).unwrap();
    let ratio = b.nominal_arm().links[1].mass_kg / a.nominal_arm().links[1].mass_kg;
    assert!((ratio - 0.9 / 1.1).abs() < 1e-12);
    assert_eq!(a.true_arm(), b.true_arm());
    assert_eq!(a.controller, b.controller);
}
