//! Scenario files: what is accepted, what is refused, and how the refusal reads.

mod common;

use armlab::scenario::{PAPER_TOML, Scenario, TrajectoryFile};
use std::path::Path;

/// The error a bad scenario gets, checked as every command checks it (with the registry's
/// controller tables).
fn refuse(text: &str, overrides: &[&str]) -> String {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    match common::reg().parse(text, "bad.toml", &o) {
        Ok(_) => panic!("accepted a bad scenario ({overrides:?})"),
        Err(e) => e.to_string(),
    }
}

fn edit(from: &str, to: &str) -> String {
    assert!(PAPER_TOML.contains(from), "{from} not in paper.toml");
    PAPER_TOML.replacen(from, to, 1)
}

/// Every `*.toml` under a folder, recursively, sorted.
fn toml_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            out.extend(toml_files(&p));
        } else if p.extension().is_some_and(|x| x == "toml") {
            out.push(p);
        }
    }
    out.sort();
    out
}

#[test]
fn every_shipped_scenario_validates() {
    let files = toml_files(Path::new("scenarios"));
    for p in files
        .iter()
        .chain(&toml_files(Path::new("scenarios/robustness")))
    {
        let sc = Scenario::load(p, &[]).unwrap_or_else(|e| panic!("{e}"));
        // Every shipped path is one the joint-space baselines can follow, so their cells in
        // compare and robustness never come from a singular reference.
        sc.check_joint_reference(&p.display().to_string())
            .unwrap_or_else(|e| panic!("{e}"));
    }
    // The robustness suite is the README's 16-row matrix; the top folder has the paper, its
    // other sign, the two payload scenarios and the circle example at least.
    let robustness = toml_files(Path::new("scenarios/robustness"));
    assert_eq!(robustness.len(), 16, "{robustness:?}");
    for name in [
        "paper.toml",
        "paper_minus10.toml",
        "payload_step.toml",
        "payload_drop.toml",
        "paper_circle.toml",
    ] {
        assert!(
            files.iter().any(|f| f.ends_with(name)),
            "scenarios/{name} is missing"
        );
    }
}

#[test]
fn a_few_lines_based_on_paper_toml_run_the_paper_setup_on_a_circle() {
    let sc = Scenario::load(Path::new("scenarios/paper_circle.toml"), &[]).unwrap();
    let paper = Scenario::paper();
    assert!(matches!(sc.trajectory, TrajectoryFile::Circle(_)));
    // Everything but the path (and the name) is the paper's.
    assert_eq!(sc.arm, paper.arm);
    assert_eq!(sc.model, paper.model);
    assert_eq!(sc.controller, paper.controller);
    assert_eq!(sc.timing, paper.timing);
    let text = std::fs::read_to_string("scenarios/paper_circle.toml").unwrap();
    let keys = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.trim_start().starts_with('#'))
        .count();
    assert!(keys <= 10, "{keys} lines: not a few");
    // And it runs: computed torque keeps an offset that the networks learn away.
    let ct = common::summary(&sc, "ct");
    let u = common::summary(&sc, "u");
    println!(
        "circle: ct {:.3} mm, u {:.4} mm late RMS",
        ct.rms_error_late_m * 1e3,
        u.rms_error_late_m * 1e3
    );
    assert!(!u.diverged && u.rms_error_late_m * 10.0 < ct.rms_error_late_m);
}

#[test]
fn inheritance_merges_a_table_of_the_same_kind_and_replaces_one_of_another() {
    let dir = std::env::temp_dir().join(format!("armlab-inherit-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let base = dir.join("base.toml");
    std::fs::write(&base, PAPER_TOML).unwrap();
    // Same kind: the joint sines keep the base's keys and take the new ones.
    let same = dir.join("same.toml");
    std::fs::write(
        &same,
        "base = \"base.toml\"\n[io]\ndelay_periods = 1\nq_noise_rad = 0.001\n",
    )
    .unwrap();
    let s = Scenario::load(&same, &[]).unwrap();
    assert_eq!((s.io.delay_periods, s.io.q_noise_rad), (1, 0.001));
    assert_eq!(s.trajectory, Scenario::paper().trajectory);
    // replace = true: the derived table alone, the base's keys dropped.
    let derived = dir.join("derived.toml");
    std::fs::write(
        &derived,
        "base = \"same.toml\"\n[io]\nreplace = true\nqd_noise_radps = 0.01\n",
    )
    .unwrap();
    let d = Scenario::load(&derived, &[]).unwrap();
    assert_eq!(
        (d.io.delay_periods, d.io.q_noise_rad, d.io.qd_noise_radps),
        (0, 0.0, 0.01)
    );
    // A new kind without its keys is refused, naming the missing key.
    let bad = dir.join("bad.toml");
    std::fs::write(
        &bad,
        "base = \"base.toml\"\n[trajectory]\nkind = \"circle\"\n",
    )
    .unwrap();
    let msg = Scenario::load(&bad, &[]).unwrap_err().to_string();
    assert!(
        msg.contains("center_m") || msg.contains("missing field"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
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
        (
            &["controller.adaptive.gamma=-1.0"],
            "controller.adaptive.gamma",
            "non-negative adaptation gain",
        ),
        (
            &["controller.adaptive.kd=[100.0, 0.0]"],
            "controller.adaptive.kd[1]",
            "positive gain",
        ),
        (
            &["controller.lewis.hidden=0"],
            "controller.lewis.hidden",
            "hidden unit",
        ),
        (
            &["controller.lewis.kappa=-0.1"],
            "controller.lewis.kappa",
            "non-negative",
        ),
        (
            &["controller.lewis.lambda=[0.0, 10.0]"],
            "controller.lewis.lambda[0]",
            "positive gain",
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
    assert_eq!(s.controller.scheme, "xd");
    assert_eq!(s.timing.duration_s, 2.5);
    assert_eq!(common::rate(&s, "u"), 0.5);
    assert_eq!(s.arm.q0_rad, [0.1, 1.0]);
    // And the resolved scenario round-trips through its TOML text.
    let again = Scenario::parse(&s.to_toml(), "resolved.toml", &[]).unwrap();
    assert_eq!(again, s);
}

#[test]
fn paper_minus10_differs_from_paper_only_in_the_sign_of_the_error() {
    let a = Scenario::paper();
    let b = Scenario::load(std::path::Path::new("scenarios/paper_minus10.toml"), &[]).unwrap();
    let ratio = b.nominal_arm::<2>().links[1].mass_kg / a.nominal_arm::<2>().links[1].mass_kg;
    assert!((ratio - 0.9 / 1.1).abs() < 1e-12);
    assert_eq!(a.true_arm::<2>(), b.true_arm::<2>());
    assert_eq!(a.controller, b.controller);
}

#[test]
fn a_path_the_joint_space_baselines_cannot_follow_is_refused_for_them_only() {
    // q2 = 0.05 ± 0.2 rad crosses the stretched arm: in reach, but inverse kinematics on the start
    // pose's elbow branch meets a singular J there.
    let path = "trajectory.joints=[{offset_rad=0.5, amplitude_rad=0.2, omega_radps=0.785}, {offset_rad=0.05, amplitude_rad=0.2, omega_radps=1.25}]";
    for scheme in ["adaptive", "lewis"] {
        let msg = refuse(PAPER_TOML, &[path, &format!("controller.scheme={scheme}")]);
        assert!(
            msg.contains("`trajectory`")
                && msg.contains("elbow branch")
                && msg.contains("|sin q2|"),
            "{msg}"
        );
    }
    // The Cartesian controllers run it (through the damped inverse, with a warning).
    common::reg()
        .parse(PAPER_TOML, "ok.toml", &[path.to_string()])
        .unwrap();
}

/// `input_scale` maps every input the network sees over the run into [−1, 1], and each input
/// that varies reaches ±1 at both ends of its range: on the paper's joint sines, a circle, and
/// the delayed inputs (three copies of X_d).
#[test]
fn the_input_map_takes_every_network_input_onto_minus_one_to_one() {
    use armlab::scenario::LINKS;
    let cases = [
        ("scenarios/paper.toml", vec![]),
        ("scenarios/generalisation/circle.toml", vec![]),
        (
            "scenarios/paper.toml",
            vec!["controller.nn.inputs=\"delayed\"".to_string()],
        ),
    ];
    for (file, set) in cases {
        let sc = Scenario::load(Path::new(file), &set).unwrap();
        let inputs = common::nn(&sc).inputs;
        let map = armlab::registry::schemes::input_scale(&sc, inputs);
        assert_eq!(map.offset.len(), 3 * LINKS);
        let traj = sc.trajectory::<LINKS>();
        let dt = sc.timing.control_period_s;
        let n = (sc.timing.duration_s / dt).round() as usize;
        let (mut lo, mut hi) = ([f64::INFINITY; 3 * LINKS], [f64::NEG_INFINITY; 3 * LINKS]);
        for k in 0..=n {
            let d = traj.sample(k as f64 * dt);
            let delayed = inputs == armlab::control::NnInputs::Delayed;
            let x: Vec<f64> = if delayed {
                [d.x, d.x, d.x]
                    .iter()
                    .flat_map(|v| v.iter().copied())
                    .collect()
            } else {
                [d.x, d.xd, d.xdd]
                    .iter()
                    .flat_map(|v| v.iter().copied())
                    .collect()
            };
            for j in 0..3 * LINKS {
                let y = (x[j] - map.offset[j]) * map.gain[j];
                lo[j] = lo[j].min(y);
                hi[j] = hi[j].max(y);
            }
        }
        for j in 0..3 * LINKS {
            assert!(
                lo[j] >= -1.0 - 1e-9 && hi[j] <= 1.0 + 1e-9,
                "{file} {set:?} input {j}: {}..{}",
                lo[j],
                hi[j]
            );
            if map.gain[j] != 1.0 {
                assert!(
                    (lo[j] + 1.0).abs() < 1e-9 && (hi[j] - 1.0).abs() < 1e-9,
                    "{file} {set:?} input {j}: {}..{}",
                    lo[j],
                    hi[j]
                );
            }
        }
        // The paths move in both coordinates: at least the positions are scaled.
        assert!(
            map.gain[..LINKS].iter().all(|g| *g != 1.0),
            "{file}: {:?}",
            map.gain
        );
    }
}

/// The paper scenario's text without the given `[controller.*]` tables (each up to the next
/// table header).
fn without_tables(names: &[&str]) -> String {
    let mut out = String::new();
    let mut skip = false;
    for line in PAPER_TOML.lines() {
        if line.starts_with('[') {
            skip = names
                .iter()
                .any(|n| line.starts_with(&format!("[controller.{n}")));
        }
        if !skip {
            out.push_str(line);
            out.push('\n');
        }
    }
    out
}

/// Every controller's summary on a scenario text, without the wall-clock fields.
fn every_summary(text: &str) -> Vec<String> {
    let sc = common::reg()
        .parse(text, "x.toml", &["timing.duration_s=1.5".into()])
        .unwrap_or_else(|e| panic!("{e}"));
    armlab::experiment::compare(&sc, common::reg().all())
        .unwrap()
        .into_iter()
        .map(|mut s| {
            (s.wall_s, s.steps_per_s) = (0.0, 0.0);
            serde_json::to_string(&s).unwrap()
        })
        .collect()
}

#[test]
fn a_file_without_the_tables_of_the_controllers_it_does_not_use_validates_and_runs_every_one() {
    // Without the baselines' tables, and with `[controller]` holding nothing but the scheme:
    // both are valid, and every controller then runs on the paper scenario's defaults, so every
    // summary is exactly the paper's.
    let baselines = [
        "adaptive",
        "lewis",
        "composite",
        "concurrent",
        "dnn_lyap",
        "neural_fly",
    ];
    let no_baselines = without_tables(&baselines);
    assert!(!no_baselines.contains("[controller.lewis]"));
    let mut bare = without_tables(&[&["nn"][..], &baselines].concat());
    for key in ["kp =", "kd =", "accel_filter_hz", "singular_det"] {
        bare = bare
            .lines()
            .filter(|l| !l.starts_with(key))
            .collect::<Vec<_>>()
            .join("\n");
    }
    assert!(!bare.contains("[controller.") && !bare.contains("kp ="));
    let paper = every_summary(PAPER_TOML);
    assert_eq!(paper.len(), common::ALL.len());
    assert_eq!(every_summary(&no_baselines), paper);
    assert_eq!(every_summary(&bare), paper);
    // A table given only in part is merged over its defaults, as `base =` merges files.
    let partial = format!("{no_baselines}\n[controller.adaptive]\ngamma = 0.1\n");
    let sc = common::reg().parse(&partial, "p.toml", &[]).unwrap();
    let a = armlab::registry::adaptive::file(&sc).unwrap();
    assert_eq!((a.gamma, a.lambda), (0.1, vec![10.0, 10.0]));
}

#[test]
fn an_error_in_a_base_chain_names_the_file_and_line_that_set_the_value() {
    let dir = common::tmp_dir("scenario-chain");
    std::fs::write(
        dir.join("base.toml"),
        edit("alpha = 0.9", "alpha = 1.5").replace("duration_s = 8.0", "duration_s = -8.0"),
    )
    .unwrap();
    std::fs::write(
        dir.join("mid.toml"),
        "base = \"base.toml\"\nname = \"mid\"\n[arm]\nmasses_kg = [0.8, 2.4]\n",
    )
    .unwrap();
    std::fs::write(
        dir.join("derived.toml"),
        "base = \"mid.toml\"\n# a comment\n[arm]\nmasses_kg = [0.8, -2.4]\n",
    )
    .unwrap();
    let load = |f: &str, set: &[&str]| {
        let set: Vec<String> = set.iter().map(|s| s.to_string()).collect();
        common::reg()
            .load(&dir.join(f), &set)
            .unwrap_err()
            .to_string()
    };
    let line_of =
        |text: &str, needle: &str| text.lines().position(|l| l.starts_with(needle)).unwrap() + 1;
    let base = std::fs::read_to_string(dir.join("base.toml")).unwrap();
    let at = |f: &str| dir.join(f).display().to_string();
    // A range error set by the derived file: its line 4, the second element (column 19).
    let msg = load("derived.toml", &[]);
    assert!(
        msg.starts_with(&format!(
            "{}:4:19: key `arm.masses_kg[1]`",
            at("derived.toml")
        )),
        "{msg}"
    );
    // Once the derived file is right, the base's own bad duration, at its line in the base.
    let msg = load("derived.toml", &["arm.masses_kg=[0.8, 2.4]"]);
    let line = line_of(&base, "duration_s");
    assert!(
        msg.starts_with(&format!(
            "{}:{line}:1: key `timing.duration_s`",
            at("base.toml")
        )),
        "{msg}"
    );
    // A controller table's error, checked by the controller's own code, is placed the same way.
    let msg = load("mid.toml", &["timing.duration_s=8.0"]);
    let line = line_of(&base, "alpha");
    assert!(
        msg.starts_with(&format!(
            "{}:{line}:1: key `controller.nn.alpha`",
            at("base.toml")
        )),
        "{msg}"
    );
    // A type error, too; and a value set by --set is named by its --set.
    std::fs::write(
        dir.join("typo.toml"),
        "base = \"mid.toml\"\nseed = \"one\"\n",
    )
    .unwrap();
    let msg = load("typo.toml", &[]);
    assert!(
        msg.starts_with(&format!("{}:2:1: key `seed`", at("typo.toml"))),
        "{msg}"
    );
    let msg = load(
        "mid.toml",
        &["timing.duration_s=8.0", "controller.nn.alpha=2.0"],
    );
    assert!(
        msg.contains("(--set controller.nn.alpha=2.0): key `controller.nn.alpha`"),
        "{msg}"
    );
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn a_set_value_holding_a_newline_is_refused_not_cut_short() {
    let msg = refuse(PAPER_TOML, &["seed=1\nbogus = 2"]);
    assert!(msg.contains("more than one key"), "{msg}");
    // A multi-line value that is one TOML value is kept whole.
    let sc = common::reg()
        .parse(PAPER_TOML, "x.toml", &["arm.q0_rad=[0.1,\n1.0]".into()])
        .unwrap();
    assert_eq!(sc.arm.q0_rad, [0.1, 1.0]);
    // A key thousands of parts deep is refused before it nests a table per part.
    let deep = format!("{}=1", vec!["a"; 60_000].join("."));
    let msg = refuse(PAPER_TOML, &[&deep]);
    assert!(msg.contains("at most 16 dotted parts"), "{msg}");
}

#[test]
fn the_readmes_example_scenario_validates_and_runs_every_controller() {
    // The example of the book's scenario tutorial (it was the README's before the book).
    let readme = std::fs::read_to_string("docs/book/src/scenarios.md").unwrap();
    let section = &readme[readme.find("## Writing a scenario").expect("the section")..];
    let start = section.find("```toml\n").expect("a TOML example") + "```toml\n".len();
    let text = &section[start..start + section[start..].find("```").unwrap()];
    assert!(!text.contains("base ="), "the example stands alone");
    let sc = common::reg()
        .parse(text, "README example", &["timing.duration_s=5.0".into()])
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sc.events.len(), 1);
    let rows = armlab::experiment::compare(&sc, common::reg().all()).unwrap();
    assert_eq!(rows.len(), common::ALL.len());
    // Every controller follows the circle (the baselines by inverse kinematics), and every NN
    // scheme ends below ct despite the payload.
    let ct = common::by_scheme(&rows, "ct").rms_error_late_m;
    for s in &rows {
        assert!(!s.diverged, "{} diverged", s.controller);
    }
    for s in common::NN {
        assert!(common::by_scheme(&rows, s).rms_error_late_m < ct, "{s}");
    }
}

#[test]
fn a_with_fragment_is_applied_as_a_whole_table_as_a_base_is() {
    // Issue 28: the keys of a `--with` fragment were applied one by one in alphabetical order,
    // so `center_m` came before `kind = "circle"`, which then cleared it: "missing field
    // `center_m`", blamed on paper.toml. The fragment now merges whole, as a derived file does.
    let dir = common::tmp_dir("with-fragment");
    std::fs::write(dir.join("a.toml"), PAPER_TOML).unwrap();
    let frag = dir.join("circle.toml");
    std::fs::write(
        &frag,
        "base = \"ignored.toml\"\nname = \"ignored\"\n\n[trajectory]\nkind = \"circle\"\ncenter_m = [1.0, 0.5]\nradius_m = 0.3\nperiod_s = 4.0\n",
    )
    .unwrap();
    let o = armlab::scenario::load::overrides_from(&frag).unwrap();
    let sc = common::reg().load(&dir.join("a.toml"), &o).unwrap();
    assert!(matches!(sc.trajectory, TrajectoryFile::Circle(_)));
    // The same keys as a base give the same scenario (but for its name).
    std::fs::write(
        dir.join("derived.toml"),
        "base = \"a.toml\"\n[trajectory]\nkind = \"circle\"\ncenter_m = [1.0, 0.5]\nradius_m = 0.3\nperiod_s = 4.0\n",
    )
    .unwrap();
    let via_base = common::reg().load(&dir.join("derived.toml"), &[]).unwrap();
    assert_eq!(sc.trajectory, via_base.trajectory);
    assert_eq!(sc.name, "paper", "the fragment's name is not applied");
    // A --set after it still applies over it.
    let mut more = o.clone();
    more.push("trajectory.radius_m=0.2".into());
    let sc = common::reg().load(&dir.join("a.toml"), &more).unwrap();
    let TrajectoryFile::Circle(c) = &sc.trajectory else {
        panic!("a circle")
    };
    assert_eq!(c.radius_m, 0.2);
    // An error in the fragment names the fragment, its line and column, not the scenario.
    std::fs::write(
        &frag,
        "[trajectory]\nkind = \"circle\"\ncenter_m = [1.0, 0.5]\nradius_m = -0.3\nperiod_s = 4.0\n",
    )
    .unwrap();
    let o = armlab::scenario::load::overrides_from(&frag).unwrap();
    let msg = common::reg()
        .load(&dir.join("a.toml"), &o)
        .unwrap_err()
        .to_string();
    assert!(
        msg.starts_with(&format!(
            "{}:4:1: key `trajectory.radius_m`",
            frag.display()
        )),
        "{msg}"
    );
}

#[test]
fn a_long_set_value_is_clipped_in_the_message() {
    // Issue 28: 100 000 values of `arm.q0_rad` made a 500 kB message that repeated them all.
    let values = vec!["0.1"; 100_000].join(",");
    let msg = refuse(PAPER_TOML, &[&format!("arm.q0_rad=[{values}]")]);
    assert!(msg.len() < 600, "{} bytes: {}", msg.len(), &msg[..300]);
    assert!(
        msg.contains("key `arm.q0_rad`") && msg.contains("more characters"),
        "{msg}"
    );
}

#[test]
fn a_bad_kd_is_named_as_kd() {
    // Issue 28: `controller.kd = [-20, 20]` was reported as `controller.kp[0]`.
    let msg = refuse(PAPER_TOML, &["controller.kd=[-20, 20]"]);
    assert!(msg.contains("key `controller.kd[0]`"), "{msg}");
    let msg = refuse(PAPER_TOML, &["controller.kp=[100, 0]"]);
    assert!(msg.contains("key `controller.kp[1]`"), "{msg}");
}

#[test]
fn an_error_inside_an_event_or_the_trajectory_names_the_key_and_its_line() {
    // Issue 28: `mass_kg = "heavy"` on line 17 was reported as `events[0]` at the table's
    // header. Both kind-tagged tables now name the key and point at its line.
    let text = format!(
        "{PAPER_TOML}\n[[events]]\nkind = \"attach_payload\"\nt_s = 1.0\nmass_kg = \"heavy\"\n"
    );
    let line = text.lines().position(|l| l.starts_with("mass_kg")).unwrap() + 1;
    let msg = refuse(&text, &[]);
    assert!(
        msg.starts_with(&format!(
            "bad.toml:{line}:1: key `events[0].mass_kg`: invalid type"
        )),
        "{msg}"
    );
    let msg = refuse(
        PAPER_TOML,
        &[
            "trajectory.kind=\"circle\"",
            "trajectory.center_m=[1.0, 0.5]",
            "trajectory.radius_m=\"big\"",
            "trajectory.period_s=4.0",
        ],
    );
    assert!(
        msg.contains("key `trajectory.radius_m`: invalid type"),
        "{msg}"
    );
    // A missing key is named as serde names it; a typo gets a "did you mean".
    let msg = refuse(PAPER_TOML, &["timing.durration_s=1.0"]);
    assert!(msg.contains("(did you mean `duration_s`?)"), "{msg}");
    let msg = refuse(PAPER_TOML, &["trajectory.kind=\"cirle\""]);
    assert!(msg.contains("(did you mean `circle`?)"), "{msg}");
    let msg = refuse(PAPER_TOML, &["controller.scheme=\"xdd\""]);
    assert!(msg.contains("(did you mean `xd`?)"), "{msg}");
}
