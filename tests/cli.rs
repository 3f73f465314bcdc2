//! The real binary, driven as a user would.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn armlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armlab"))
        .args(args)
        .output()
        .expect("the binary runs")
}

fn tmp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("armlab-cli-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn compare_prints_one_row_per_controller_and_json_on_request() {
    let o = armlab(&["compare", "--set", "timing.duration_s=2.0"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = stdout(&o);
    let names = armlab::registry::Registry::builtin().names();
    for s in &names {
        assert!(
            text.lines().any(|l| l.starts_with(&format!("| {s} |"))),
            "no row for {s}:\n{text}"
        );
    }
    let o = armlab(&["compare", "--json", "--set", "timing.duration_s=2.0"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    let rows = v.as_array().unwrap();
    let listed: Vec<&str> = rows
        .iter()
        .map(|r| r["controller"].as_str().unwrap())
        .collect();
    assert_eq!(listed, names);
    // `--controllers` picks and orders them; `--schemes`, its old name, does the same.
    let picked = |flag: &str| {
        let o = armlab(&[
            "compare",
            "--json",
            flag,
            "xd,ct",
            "--set",
            "timing.duration_s=2.0",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        let rows = v.as_array().unwrap().clone();
        assert_eq!(rows.len(), 2);
        assert_eq!(
            (
                rows[0]["controller"].as_str(),
                rows[1]["controller"].as_str()
            ),
            (Some("xd"), Some("ct"))
        );
        rows
    };
    let (new, old) = (picked("--controllers"), picked("--schemes"));
    for (n, o) in new.iter().zip(&old) {
        assert_eq!(n["rms_error_late_m"], o["rms_error_late_m"]);
    }
    for key in [
        "rms_error_late_m",
        "converge_time_s",
        "peak_torque_nm",
        "diverged",
        "steps_per_s",
    ] {
        for (r, name) in rows.iter().zip(&names) {
            assert!(r.get(key).is_some(), "row {name} lacks {key}");
        }
    }
    // Every row is a finished, settled run of a 2 s scenario.
    for (r, name) in rows.iter().zip(&names) {
        assert_eq!(
            r["diverged"],
            serde_json::Value::Bool(false),
            "{name} diverged"
        );
        let late = r["rms_error_late_m"].as_f64().unwrap();
        assert!(
            late.is_finite() && late > 0.0 && late < 0.05,
            "{name}: {late} m"
        );
        assert!(r["peak_torque_nm"].as_f64().unwrap() > 0.0, "{name}");
    }
    // The late error of ct is far above the NN schemes' in the machine-readable output too.
    let late = |i: usize| rows[i]["rms_error_late_m"].as_f64().unwrap();
    assert!(late(0) > 10.0 * late(3));
}

#[test]
fn bad_input_exits_2_names_the_key_and_writes_nothing() {
    let d = tmp("bad");
    let out = d.join("run.mcap");
    let o = armlab(&[
        "run",
        "--set",
        "timing.physics_dt_s=-0.001",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("timing.physics_dt_s"), "{}", stderr(&o));
    assert!(!out.exists());
    // A file with an unknown key.
    let bad = d.join("bad.toml");
    std::fs::write(
        &bad,
        armlab::scenario::PAPER_TOML.replace("seed = 1", "seed = 1\nsed = 2"),
    )
    .unwrap();
    let o = armlab(&["validate", bad.to_str().unwrap()]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("bad.toml") && e.contains("sed"), "{e}");
    // Non-finite numbers and out-of-range sizes, each refused before anything is written.
    for (set, key) in [
        ("arm.gravity_mps2=nan", "arm.gravity_mps2"),
        ("arm.q0_rad=[nan, 1.2]", "arm.q0_rad[0]"),
        ("controller.kp=[inf, 100.0]", "controller.kp[0]"),
        ("io.delay_periods=1000000000000", "io.delay_periods"),
        ("model.mass_factors=[0.0, 1.1]", "model.mass_factors[0]"),
    ] {
        let o = armlab(&["run", "--set", set, "--out", out.to_str().unwrap()]);
        assert_eq!(o.status.code(), Some(2), "{set}: {}", stderr(&o));
        assert!(stderr(&o).contains(key), "{set}: {}", stderr(&o));
        assert!(!out.exists(), "{set} wrote a file");
    }
    // An unknown controller on the command line: exit 2, the name and the known names on stderr,
    // no log written.
    let o = armlab(&[
        "run",
        "--controller",
        "nope",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("nope"), "{e}");
    for known in ["ct", "u", "xd", "adaptive"] {
        assert!(e.contains(known), "the message should list {known}: {e}");
    }
    assert!(!out.exists(), "an unknown controller wrote a file");
    // An unknown margins baseline, refused before any run.
    let o = armlab(&[
        "margins",
        "--baseline",
        "nope",
        "--out-dir",
        d.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("nope"), "{}", stderr(&o));
    assert!(!d.join("margins.json").exists());
}

#[test]
fn validate_accepts_every_shipped_scenario() {
    let mut files: Vec<String> = Vec::new();
    for dir in ["scenarios", "scenarios/robustness"] {
        for e in std::fs::read_dir(dir).unwrap() {
            let p = e.unwrap().path();
            if p.extension().is_some_and(|x| x == "toml") {
                files.push(p.display().to_string());
            }
        }
    }
    let args: Vec<&str> = std::iter::once("validate")
        .chain(files.iter().map(|s| s.as_str()))
        .collect();
    let o = armlab(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(
        stdout(&o).lines().filter(|l| l.ends_with(": ok")).count(),
        files.len()
    );
}

#[test]
fn same_scenario_and_seed_give_byte_identical_logs_and_inspect_reads_them() {
    let d = tmp("ident");
    let (a, b) = (d.join("a.mcap"), d.join("b.mcap"));
    // `--scheme` is the old name of `--controller`, and still works.
    for (p, flag) in [(&a, "--controller"), (&b, "--scheme")] {
        let o = armlab(&[
            "run",
            flag,
            "force",
            "--set",
            "timing.duration_s=1.5",
            "--out",
            p.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
    }
    assert_eq!(std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
    let o = armlab(&["inspect", a.to_str().unwrap(), "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(v["problems"].as_array().unwrap().len(), 0, "{v}");
    let count = |topic: &str| {
        v["channels"]
            .as_array()
            .unwrap()
            .iter()
            .find(|c| c["topic"] == topic)
            .unwrap_or_else(|| panic!("inspect lacks {topic}: {v}"))["messages"]
            .as_u64()
            .unwrap()
    };
    // 1.5 s at a 10 ms control period: one state, Cartesian, controller and /tf message per
    // control instant, and one scene.
    let per_instant = count("/arm/joint_state");
    println!("{per_instant} messages per per-instant topic");
    assert!((150..=151).contains(&per_instant), "{per_instant}");
    for topic in ["/arm/cartesian", "/controller", "/tf"] {
        assert_eq!(count(topic), per_instant, "{topic}");
    }
    assert_eq!(count("/scene"), 1);
    let _ = count("/events");
    let total: u64 = v["channels"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["messages"].as_u64().unwrap())
        .sum();
    assert_eq!(v["messages"].as_u64(), Some(total));
    let duration = v["duration_s"].as_f64().unwrap();
    assert!((duration - 1.5).abs() < 0.02, "duration {duration} s");
}

#[test]
fn shards_merged_on_the_command_line_give_the_whole_sweep_table() {
    let d = tmp("shards");
    let sweep = Path::new("tests/data/sweep_small.toml");
    let whole = armlab(&["sweep", sweep.to_str().unwrap(), "--threads", "2"]);
    assert!(whole.status.success(), "{}", stderr(&whole));
    let mut dirs = Vec::new();
    for i in 0..2 {
        let dir = d.join(format!("shard{i}"));
        let o = armlab(&[
            "sweep",
            sweep.to_str().unwrap(),
            "--threads",
            "1",
            "--shard",
            &format!("{i}/2"),
            "--out-dir",
            dir.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(dir.join("sweep.csv").exists());
        dirs.push(dir.display().to_string());
    }
    let merged = armlab(&["sweep-merge", &dirs[0], &dirs[1]]);
    assert!(merged.status.success(), "{}", stderr(&merged));
    assert_eq!(stdout(&merged), stdout(&whole));
}

#[test]
fn run_with_a_baseline_scheme_refuses_a_path_it_cannot_follow_with_exit_2() {
    // q2 = 0.05 ± 0.2 rad crosses the stretched arm: in reach, so the file validates for its own
    // controller, but `--scheme adaptive` needs inverse kinematics on the start pose's elbow branch.
    let path = "trajectory.joints=[{offset_rad=0.5, amplitude_rad=0.2, omega_radps=0.785}, {offset_rad=0.05, amplitude_rad=0.2, omega_radps=1.25}]";
    let out = tmp("joint-ref").join("never.mcap");
    let o = armlab(&[
        "run",
        "--controller",
        "adaptive",
        "--set",
        path,
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let err = stderr(&o);
    assert!(
        err.contains("key `trajectory`") && err.contains("elbow branch"),
        "{err}"
    );
    assert!(!out.exists(), "a refused run wrote its log");
}
