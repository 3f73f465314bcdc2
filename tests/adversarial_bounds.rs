//! Inputs that must be bounded and outputs checked before any work, one case per root cause,
//! through the real binary (issue 20's hostile battery): each is a clear error, exit 2, before
//! any work, naming what it refused, and leaves nothing behind.
#![cfg(unix)]

mod common;

use armlab::scenario::PAPER_TOML;
use common::cases::{Case, case, check, paper_with, shard_json};

fn input_cases() -> Vec<Case> {
    let deep_key: &'static str =
        Box::leak(format!("{}=1", vec!["a"; 60_000].join(".")).into_boxed_str());
    vec![
        case(
            "live speed of 1e-300",
            &["run", "--live", "127.0.0.1:0", "--live-speed", "1e-300"],
            2,
            &["--live-speed", "0.001"],
        ),
        case(
            "lewis with 1e12 hidden units",
            &[
                "run",
                "--controller",
                "lewis",
                "--set",
                "controller.lewis.hidden=1000000000000",
            ],
            2,
            &[
                "controller.lewis.hidden",
                "limits.max_nn_weights = 100000",
                "13000000000002",
            ],
        ),
        case(
            "a control delay of a million periods",
            &[
                "run",
                "--set",
                "timing.duration_s=20000",
                "--set",
                "io.delay_periods=1000000",
            ],
            2,
            &[
                "io.delay_periods",
                "limits.max_delay_periods = 10000",
                "got 1000000",
            ],
        ),
        case(
            "a training delay of a million periods",
            &[
                "run",
                "--set",
                "timing.duration_s=20000",
                "--set",
                "controller.nn.train_delay_periods=1000000",
            ],
            2,
            &[
                "controller.nn.train_delay_periods",
                "limits.max_delay_periods = 10000",
            ],
        ),
        case(
            "a billion substeps",
            &["run", "--set", "arm.solver.substeps=1000000000"],
            2,
            &[
                "arm.solver.substeps",
                "limits.max_solver_iterations = 400000000",
                "8000 physics steps × 1000000000 substeps × 1 PGS iterations is 8000000000000",
            ],
        ),
        case(
            "a billion PGS iterations",
            &["run", "--set", "arm.solver.pgs_iterations=1000000000"],
            2,
            &["limits.max_solver_iterations"],
        ),
        case(
            "long steps in a short run",
            &[
                "run",
                "--set",
                "timing.duration_s=0.02",
                "--set",
                "arm.solver.substeps=100000",
            ],
            2,
            &[
                "limits.max_solver_iterations_per_period = 10000",
                "a signal is answered between periods",
            ],
        ),
        case(
            "flush every 1e-300 s",
            &["run", "--flush-every", "1e-300"],
            2,
            &["--flush-every", "at least 0.001"],
        ),
        case(
            "a 60 000-deep key",
            &["run", "--set", deep_key],
            2,
            &["at most 16 dotted parts", "60000"],
        ),
        case(
            "a newline in a value",
            &["run", "--set", "seed=1\nbogus = 2"],
            2,
            &["--set seed=1\\nbogus = 2", "more than one key"],
        ),
        case(
            "/dev/zero as a scenario",
            &["validate", "/dev/zero"],
            2,
            &["/dev/zero", "character device, not a regular file"],
        ),
        case(
            "/dev/zero as a base",
            &["validate", "{dir}/s.toml"],
            2,
            &["s.toml", "key `base`", "/dev/zero", "character device"],
        )
        .with("s.toml", "base = \"/dev/zero\"\n"),
        case(
            "/dev/zero with --with",
            &["robustness", "--with", "/dev/zero"],
            2,
            &["/dev/zero", "character device"],
        ),
        case(
            "/dev/zero to recover",
            &["recover", "/dev/zero", "{dir}/fixed.mcap"],
            2,
            &["/dev/zero", "character device"],
        ),
        case(
            "/dev/zero as a shard",
            &["sweep-merge", "/dev/zero"],
            2,
            &["/dev/zero", "character device"],
        ),
        case(
            "/dev/zero to inspect",
            &["inspect", "/dev/zero"],
            2,
            &["/dev/zero", "character device"],
        ),
        case(
            "a FIFO as a scenario",
            &["validate", "{dir}/pipe.toml"],
            2,
            &["pipe.toml", "FIFO"],
        )
        .fifo("pipe.toml"),
        case(
            "a FIFO as a sweep",
            &["sweep", "{dir}/pipe.toml"],
            2,
            &["pipe.toml", "FIFO"],
        )
        .fifo("pipe.toml"),
        case(
            "a scenario with 100 000 events in 5 MB",
            &["validate", "{dir}/big.toml"],
            2,
            &["big.toml", "at most 4194304 bytes"],
        )
        .with("big.toml", many_events(100_000)),
        case(
            "a 5 MB array",
            &["validate", "{dir}/big.toml"],
            2,
            &["big.toml", "at most 4194304 bytes"],
        )
        .with(
            "big.toml",
            paper_with(
                "lengths_m = [1.0, 1.0]",
                &format!("lengths_m = [{}1.0]", "1.0, ".repeat(1_000_000)),
            ),
        ),
        case(
            "a forged shard next to 2^64",
            &["sweep-merge", "{dir}/a"],
            2,
            &["shard(s) 0/18446744073709551615", "missing"],
        )
        .with(
            "a/sweep.json",
            shard_json(0, 2, |v| {
                v["shard"] = serde_json::json!([u64::MAX - 1, u64::MAX]);
                v["results"] = serde_json::json!([]);
            }),
        ),
        case(
            "a forged shard at 2^40",
            &["sweep-merge", "{dir}/a"],
            2,
            &["shard(s) 0/1099511627777"],
        )
        .with(
            "a/sweep.json",
            shard_json(0, 2, |v| {
                v["shard"] = serde_json::json!([1u64 << 40, (1u64 << 40) + 1]);
                v["results"] = serde_json::json!([]);
            }),
        ),
    ]
}

/// The paper scenario with `n` timed events appended.
fn many_events(n: usize) -> String {
    let mut s = PAPER_TOML.to_string();
    for i in 0..n {
        s += &format!(
            "\n[[events]]\nkind = \"freeze_learning\"\nt_s = {}\n",
            i as f64 * 1e-5
        );
    }
    s
}

fn output_cases() -> Vec<Case> {
    let merge_refused = case(
        "sweep-merge refused with an out-dir",
        &[
            "sweep-merge",
            "{dir}/a",
            "{dir}/b",
            "--out-dir",
            "{dir}/merged",
        ],
        2,
        &["shard(s) 1/3 missing"],
    )
    .with("a/sweep.json", shard_json(0, 3, |_| {}))
    .with("b/sweep.json", shard_json(2, 3, |_| {}));
    vec![
        case(
            "tune into /dev/full",
            &["tune", "{root}/scenarios/robustness", "--out", "/dev/full"],
            2,
            &["/dev/full", "character device, not a regular file"],
        ),
        case(
            "tune into a folder that cannot be written",
            &[
                "tune",
                "{root}/scenarios/robustness",
                "--out",
                "/proc/tuned.toml",
            ],
            2,
            &["/proc", "cannot write there"],
        ),
        case(
            "margins whose margins.json is a folder",
            &["margins", "--out-dir", "{dir}/out"],
            2,
            &["margins.json", "a folder, not a regular file"],
        )
        .folder("out/margins.json"),
        case(
            "compare whose log name is a folder",
            &[
                "compare",
                "--set",
                "timing.duration_s=0.2",
                "--out-dir",
                "{dir}/out",
            ],
            2,
            &["paper_u.mcap", "a folder, not a regular file"],
        )
        .folder("out/paper_u.mcap"),
        case(
            "run into nodir/",
            &["run", "--out", "{dir}/nodir/"],
            2,
            &["nodir/", "ends like a folder"],
        ),
        case(
            "reproduce whose report is a folder",
            &["reproduce", "--no-logs", "--out-dir", "{dir}/out"],
            2,
            &["report.md", "a folder"],
        )
        .folder("out/report.md"),
        merge_refused,
    ]
}

fn message_cases() -> Vec<Case> {
    vec![
        case(
            "a bad value in a --with fragment",
            &[
                "robustness",
                "--dir",
                "{dir}/suite",
                "--with",
                "{dir}/frag.toml",
                "--controllers",
                "u",
            ],
            2,
            // The fragment's own file, line and column (it is merged whole, as a base is).
            &["{dir}/frag.toml:3:1: key `controller.nn.eta.u`"],
        )
        .with("suite/a.toml", PAPER_TOML)
        .with(
            "frag.toml",
            "base = \"ignored.toml\"\n[controller.nn.eta]\nu = -1.0\n",
        ),
        case(
            "an exact step limit",
            &["run", "--set", "timing.duration_s=100001"],
            2,
            &[
                "limits.max_physics_steps = 100000000 physics steps",
                "is 100001000 (",
            ],
        ),
        case(
            "the default suite outside the repository",
            &["robustness"],
            2,
            &["scenarios/robustness", "--dir", "current folder"],
        )
        .in_dir(),
    ]
}

#[test]
fn inputs_that_must_be_bounded_exit_2_before_any_work() {
    for c in input_cases() {
        check(&c);
    }
}

#[test]
fn outputs_are_checked_before_any_work_and_nothing_is_written() {
    for c in output_cases() {
        check(&c);
    }
}

#[test]
fn messages_name_the_fragment_the_exact_limit_and_the_way_out() {
    for c in message_cases() {
        check(&c);
    }
}

#[test]
fn recover_says_what_it_found_and_inspect_believes_a_recovered_complete_log() {
    let d = common::tmp_dir("bounds-recover");
    let s = |p: &std::path::Path| p.to_str().unwrap().to_string();
    // A file of the magic alone: the writer wrote nothing more, which is not a complete log.
    let magic = d.join("magic.mcap");
    std::fs::write(&magic, mcap::MAGIC).unwrap();
    let o = common::armlab(&["recover", &s(&magic), &s(&d.join("m.mcap")), "--json"]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["messages"], 0);
    assert_eq!(r["bytes_read"], 8);
    let stopped = r["stopped"].as_str().unwrap();
    assert!(stopped.contains("ends after its magic"), "{stopped}");
    assert!(!stopped.contains("complete"), "{stopped}");
    // A complete log, recovered: the summary is there, so the run's end is not missing.
    let good = d.join("good.mcap");
    let o = common::armlab(&["run", "--set", "timing.duration_s=0.3", "--out", &s(&good)]);
    assert!(o.status.success(), "{}", common::stderr(&o));
    let fixed = d.join("fixed.mcap");
    let o = common::armlab(&["recover", &s(&good), &s(&fixed), "--json"]);
    let r: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(r["stopped"], "nothing: the log was complete");
    let info = armlab::log::inspect(&fixed).unwrap();
    assert!(info.summary().is_some());
    assert!(info.problems.is_empty(), "{:?}", info.problems);
    assert_eq!(
        info.messages,
        armlab::log::inspect(&good).unwrap().messages,
        "every message kept"
    );
    std::fs::remove_dir_all(&d).ok();
}

#[test]
fn min_margin_is_a_factor_not_a_time() {
    let o = common::armlab(&["tune", "scenarios/robustness", "--min-margin", "0"]);
    let err = common::stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("positive factor"), "{err}");
    assert!(!err.contains("second"), "{err}");
}

#[test]
fn tune_help_names_every_learning_controller_not_only_the_nn_schemes() {
    let o = common::armlab(&["--help"]);
    let help = common::stdout(&o);
    let line = help
        .lines()
        .find(|l| l.trim_start().starts_with("tune"))
        .unwrap();
    assert!(line.contains("learning controller"), "{line}");
    assert!(!line.contains("per NN scheme"), "{line}");
}
