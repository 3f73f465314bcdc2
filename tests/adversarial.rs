//! An adversarial regression suite, through the real binary: bad files, bad overrides, resource
//! bombs, forged sweep outputs, unsafe output paths, damaged logs, full disks and closed pipes.
//! Every case asserts the exit code, what the message names, and that nothing is left behind:
//! the case's folder holds after the command exactly what it held before.
#![cfg(unix)]

mod common;

use armlab::scenario::PAPER_TOML;
use common::cases::{Case, ROOT, case, check, listing, paper_with, shard_json};
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// "bad.toml:L:" for the line of `seed = 1` in the paper scenario.
fn line_of_seed() -> &'static str {
    let line = PAPER_TOML
        .lines()
        .position(|l| l.starts_with("seed"))
        .unwrap()
        + 1;
    Box::leak(format!("bad.toml:{line}:").into_boxed_str())
}

fn scenario_cases() -> Vec<Case> {
    let bad = |name, from, to, says: &[&'static str]| {
        case(name, &["validate", "{dir}/bad.toml"], 2, says).with("bad.toml", paper_with(from, to))
    };
    vec![
        bad("syntax error", "seed = 1", "seed = = 1", &[line_of_seed()]),
        bad("unknown key", "seed = 1", "seed = 1\nsed = 2", &["bad.toml", "sed"]),
        bad("wrong type", "seed = 1", "seed = \"one\"", &["key `seed`", "u64"]),
        bad("missing key", "seed = 1\n", "", &["bad.toml", "seed"]),
        bad("overlong array", "q0_rad = [0.0, 1.2]", "q0_rad = [0.0, 1.2, 7.0]", &["arm.q0_rad", "exactly 2 values, one per link", "got 3"]),
        bad("short array", "q0_rad = [0.0, 1.2]", "q0_rad = [0.0]", &["arm.q0_rad", "exactly 2 values", "got 1"]),
        bad("junk in an array", "lengths_m = [1.0, 1.0]", "lengths_m = [1.0, 1.0, \"junk\"]", &["arm.lengths_m", "invalid type"]),
        bad("overlong gains", "kp = [100.0, 100.0]", "kp = [100.0, 100.0, 100.0]", &["controller.kp", "exactly 2 values", "got 3"]),
        bad("overlong joints", "  { offset_rad = 0.5, amplitude_rad = 0.2, omega_radps = 1.2566370614359172 },\n", "  { offset_rad = 0.5, amplitude_rad = 0.2, omega_radps = 1.2566370614359172 },\n  { offset_rad = 0.5, amplitude_rad = 0.2, omega_radps = 1.0 },\n", &["key `trajectory.joints`", "exactly 2 values", "got 3"]),
        bad("links that disagree", "lengths_m = [1.0, 1.0]", "lengths_m = [1.0, 1.0, 0.5]", &["arm.masses_kg", "exactly 3 values, one per link (arm.lengths_m has 3 values)", "got 2"]),
        bad("four links", "lengths_m = [1.0, 1.0]", "lengths_m = [1.0, 1.0, 0.5, 0.5]", &["arm.lengths_m", "[2, 3] links", "got 4"]),
        bad("links key against the arrays", "lengths_m = [1.0, 1.0]", "links = 3\nlengths_m = [1.0, 1.0]", &["arm.lengths_m", "exactly 3 values", "arm.links = 3", "got 2"]),
        bad("nan", "gravity_mps2 = 9.81", "gravity_mps2 = nan", &["arm.gravity_mps2", "finite"]),
        bad("infinity", "duration_s = 8.0", "duration_s = inf", &["timing.duration_s", "finite"]),
        bad("negative mass", "masses_kg = [0.8, 2.4]", "masses_kg = [-0.8, 2.4]", &["arm.masses_kg[0]", "positive mass"]),
        bad("zero length", "lengths_m = [1.0, 1.0]", "lengths_m = [1.0, 0.0]", &["arm.lengths_m[1]", "positive length"]),
        bad("negative friction", "coulomb_nm = [0.0, 0.0]", "coulomb_nm = [0.0, -1.0]", &["arm.coulomb_nm[1]", "non-negative"]),
        bad("singular start", "q0_rad = [0.0, 1.2]", "q0_rad = [0.0, 0.0]", &["arm.q0_rad", "singular"]),
        bad("period not a multiple", "control_period_s = 0.01", "control_period_s = 0.0105", &["timing.control_period_s", "whole multiple"]),
        bad("zero physics step", "physics_dt_s = 0.001", "physics_dt_s = 0.0", &["timing.physics_dt_s", "positive time"]),
        bad("momentum of one", "alpha = 0.9", "alpha = 1.0", &["controller.nn.alpha", "momentum"]),
        bad("negative eta", "xd = 0.01", "xd = -0.01", &["controller.nn.eta.xd", "learning rate"]),
        bad("unknown scheme", "scheme = \"tau\"", "scheme = \"taux\"", &["controller.scheme", "taux"]),
        bad("unknown activation", "activation = \"sigmoid\"", "activation = \"relu\"", &["controller.nn.activation", "relu"]),
        case("path out of reach", &["validate", "{dir}/bad.toml"], 2, &["bad.toml", "key `trajectory`", "within the arm's reach"])
            .with("bad.toml", "base = \"paper.toml\"\n[trajectory]\nkind = \"circle\"\ncenter_m = [3.0, 3.0]\nradius_m = 0.2\nperiod_s = 4.0\n")
            .with("paper.toml", PAPER_TOML),
        bad("empty name", "name = \"paper\"", "name = \"\"", &["key `name`", "printable name"]),
        bad("huge network", "hidden = [8]", "hidden = [100000000]", &["controller.nn.hidden", "limits.max_nn_weights"]),
        bad("network size as a float", "hidden = [8]", "hidden = [1e12]", &["controller.nn.hidden"]),
        bad("tiny physics step", "physics_dt_s = 0.001", "physics_dt_s = 1e-300", &["timing.duration_s / timing.physics_dt_s", "limits.max_physics_steps"]),
        bad("endless run", "duration_s = 8.0", "duration_s = 1e308", &["timing.duration_s / timing.physics_dt_s", "limits.max_physics_steps"]),
        bad("event after the end", "physics_dt_s = 0.001", "physics_dt_s = 0.001\n\n[[events]]\nkind = \"freeze_learning\"\nt_s = 9.0", &["events[0].t_s", "within the run"]),
        bad("detach of nothing", "physics_dt_s = 0.001", "physics_dt_s = 0.001\n\n[[events]]\nkind = \"detach_payload\"\nt_s = 1.0\nname = \"ghost\"", &["events[0].name", "ghost"]),
        bad("event on joint 5", "physics_dt_s = 0.001", "physics_dt_s = 0.001\n\n[[events]]\nkind = \"set_friction\"\nt_s = 1.0\njoint = 5", &["events[0].joint", "below 2"]),
        case("base that does not exist", &["validate", "{dir}/bad.toml"], 2, &["bad.toml", "key `base`", "missing.toml"])
            .with("bad.toml", "base = \"missing.toml\"\nname = \"x\"\n"),
        case("base cycle", &["validate", "{dir}/a.toml"], 2, &["key `base`", "cycle"])
            .with("a.toml", "base = \"b.toml\"\n")
            .with("b.toml", "base = \"a.toml\"\n"),
        case("new kind without its keys", &["validate", "{dir}/bad.toml"], 2, &["bad.toml", "center_m"])
            .with("bad.toml", "base = \"paper.toml\"\n[trajectory]\nkind = \"circle\"\n")
            .with("paper.toml", PAPER_TOML),
        case("scenario that does not exist", &["run", "{dir}/nope.toml"], 2, &["nope.toml", "cannot read"]),
        case("a folder as scenario", &["run", "{dir}"], 2, &["cannot read"]),
        case("an empty scenario", &["validate", "{dir}/empty.toml"], 2, &["empty.toml", "missing field"])
            .with("empty.toml", ""),
        case("binary garbage as scenario", &["validate", "{dir}/junk.toml"], 2, &["junk.toml"])
            .with("junk.toml", vec![0xff, 0xfe, 0x00, 0x13, 0x37]),
    ]
}

fn override_cases() -> Vec<Case> {
    vec![
        case(
            "set without equals",
            &["run", "--set", "timing.duration_s"],
            2,
            &["--set timing.duration_s", "dotted.key=value"],
        ),
        case(
            "set with an empty key",
            &["run", "--set", "timing..duration_s=1"],
            2,
            &["empty key"],
        ),
        case(
            "set into a missing array",
            &["run", "--set", "events.0.t_s=1"],
            2,
            &["events.0.t_s", "no `events` to index"],
        ),
        case(
            "set past an array's end",
            &[
                "run",
                "{root}/scenarios/payload_step.toml",
                "--set",
                "events.7.t_s=1",
            ],
            2,
            &["events.7.t_s", "below 1"],
        ),
        case(
            "set of the wrong type",
            &["run", "--set", "timing.duration_s=long"],
            2,
            &["timing.duration_s", "f64"],
        ),
        case(
            "set of an overlong array",
            &["run", "--set", "arm.q0_rad=[0.0,1.2,7.0]"],
            2,
            &["arm.q0_rad", "exactly 2 values", "got 3"],
        ),
        case(
            "set of an unknown key",
            &["run", "--set", "arm.nonsense=3"],
            2,
            &["nonsense"],
        ),
        case(
            "set of a table no controller owns, placed at that --set",
            &["run", "--set", "controller.foo.k=1"],
            2,
            &[
                "(--set controller.foo.k=1): key `controller.foo`",
                "the table of a registered controller",
            ],
        ),
        case(
            "set of nan",
            &["run", "--set", "controller.kp=[nan, 100.0]"],
            2,
            &["controller.kp[0]", "finite"],
        ),
        case(
            "unknown controller flag",
            &["run", "--controller", "nope"],
            2,
            &["expected one of ct, tau"],
        ),
        case(
            "log every zero",
            &["run", "--log-every", "0"],
            2,
            &["log-every"],
        ),
        case(
            "flush every zero",
            &["run", "--flush-every", "0"],
            2,
            &["at least 0.001"],
        ),
        case(
            "shard past its count",
            &["sweep", "{root}/sweeps/eta.toml", "--shard", "4/4"],
            2,
            &["0 ≤ i < n"],
        ),
        case(
            "five thousand threads",
            &["sweep", "{root}/sweeps/eta.toml", "--threads", "5000"],
            2,
            &["--threads"],
        ),
    ]
}

fn sweep_cases() -> Vec<Case> {
    let sweep = |text: &str| format!("base = \"{ROOT}/scenarios/paper.toml\"\n{text}");
    vec![
        case("sweep of a missing base", &["sweep", "{dir}/s.toml"], 2, &["s.toml", "case 0", "cannot read"])
            .with("s.toml", "base = \"nope.toml\"\n[[axes]]\nkey = \"seed\"\nvalues = [1]\n"),
        case("sweep without controllers", &["sweep", "{dir}/s.toml"], 2, &["s.toml", "key `controllers`"])
            .with("s.toml", sweep("controllers = []\n")),
        case("sweep without schemes (the key's old name)", &["sweep", "{dir}/s.toml"], 2, &["s.toml", "key `schemes`"])
            .with("s.toml", sweep("schemes = []\n")),
        case("sweep axis without values", &["sweep", "{dir}/s.toml"], 2, &["axes[0]", "non-empty `values`"])
            .with("s.toml", sweep("[[axes]]\nkey = \"seed\"\nvalues = []\n")),
        case("sweep axis of a bad key", &["sweep", "{dir}/s.toml"], 2, &["case 0", "nonsense"])
            .with("s.toml", sweep("[[axes]]\nkey = \"arm.nonsense\"\nvalues = [1]\n")),
        case("random axis of 1e8 draws", &["sweep", "{dir}/s.toml"], 2, &["axes[0]", "max_cases"])
            .with("s.toml", sweep("[[axes]]\nkey = \"seed\"\nrandom = { min = 0.0, max = 9.0, count = 100000000, integer = true }\n")),
        case("product of axes too large", &["sweep", "{dir}/s.toml"], 2, &["max_cases"])
            .with("s.toml", sweep("[[axes]]\nkey = \"seed\"\nrandom = { min = 0.0, max = 9.0, count = 90000, integer = true }\n[[axes]]\nkey = \"controller.nn.alpha\"\nvalues = [0.1, 0.2, 0.3]\n")),
        case("sweep into a file as out-dir", &["sweep", "{root}/tests/data/sweep_small.toml", "--out-dir", "{dir}/afile"], 2, &["afile", "it is a file"])
            .with("afile", "not a folder"),
    ]
}

fn merge_cases() -> Vec<Case> {
    let merge =
        |name, says: &[&'static str]| case(name, &["sweep-merge", "{dir}/a", "{dir}/b"], 2, says);
    vec![
        merge("merge of a missing shard", &["shard(s) 1/3 missing"])
            .with("a/sweep.json", shard_json(0, 3, |_| {}))
            .with("b/sweep.json", shard_json(2, 3, |_| {})),
        merge(
            "merge of one shard twice",
            &["b: shard 0/2 again", "also in"],
        )
        .with("a/sweep.json", shard_json(0, 2, |_| {}))
        .with("b/sweep.json", shard_json(0, 2, |_| {})),
        merge("merge of two sweeps", &["b: a shard of another sweep"])
            .with("a/sweep.json", shard_json(0, 2, |_| {}))
            .with(
                "b/sweep.json",
                shard_json(1, 2, |v| v["fingerprint"] = "f00d".into()),
            ),
        merge(
            "merge of other shard counts",
            &["shard 1/3", "one of 2 shards"],
        )
        .with("a/sweep.json", shard_json(0, 2, |_| {}))
        .with("b/sweep.json", shard_json(1, 3, |_| {})),
        merge(
            "merge with a crafted case count",
            &["b: a shard of another sweep"],
        )
        .with("a/sweep.json", shard_json(0, 2, |_| {}))
        .with(
            "b/sweep.json",
            shard_json(1, 2, |v| v["total_cases"] = u64::MAX.into()),
        ),
        merge(
            "merge of a crafted shard count",
            &["does not belong to shard 0/18446744073709551615"],
        )
        .with(
            "a/sweep.json",
            shard_json(0, 2, |v| v["shard"] = serde_json::json!([0, u64::MAX])),
        )
        .with(
            "b/sweep.json",
            shard_json(1, 2, |v| v["shard"] = serde_json::json!([1, u64::MAX])),
        ),
        merge(
            "merge with a foreign case",
            &["case 0 does not belong to shard 1/2"],
        )
        .with("a/sweep.json", shard_json(0, 2, |_| {}))
        .with(
            "b/sweep.json",
            shard_json(1, 2, |v| v["results"][0]["case"]["index"] = 0.into()),
        ),
        merge("merge of garbage", &["b/sweep.json"])
            .with("a/sweep.json", shard_json(0, 2, |_| {}))
            .with("b/sweep.json", "{\"name\": 3"),
        merge(
            "merge of an old sweep.json",
            &["b/sweep.json", "fingerprint"],
        )
        .with("a/sweep.json", shard_json(0, 2, |_| {}))
        .with(
            "b/sweep.json",
            shard_json(1, 2, |v| {
                v.as_object_mut().unwrap().remove("fingerprint");
            }),
        ),
        case(
            "merge of nothing there",
            &["sweep-merge", "{dir}/nowhere"],
            2,
            &["nowhere"],
        ),
    ]
}

fn output_cases() -> Vec<Case> {
    vec![
        case(
            "name that escapes the out-dir",
            &[
                "compare",
                "--set",
                "name=\"../escaped\"",
                "--set",
                "timing.duration_s=0.2",
                "--out-dir",
                "{dir}/out",
            ],
            0,
            &[],
        )
        .may_create("out")
        .logs("out/", "_escaped"),
        case(
            "absolute name",
            &[
                "compare",
                "--set",
                "name=\"/tmp/abs\"",
                "--set",
                "timing.duration_s=0.2",
                "--out-dir",
                "{dir}",
            ],
            0,
            &[],
        )
        .logs("", "_tmp_abs"),
        case(
            "log into a missing folder",
            &["run", "--out", "{dir}/no/such/run.mcap"],
            2,
            &["no/such", "does not exist"],
        ),
        case(
            "log onto a folder",
            &["run", "--out", "{dir}"],
            2,
            &["is a folder"],
        ),
        case(
            "log onto a device",
            &["run", "--out", "/dev/null"],
            2,
            &["/dev/null", "not a regular file"],
        ),
        case(
            "compare into a file",
            &["compare", "--out-dir", "{dir}/afile"],
            2,
            &["afile", "it is a file"],
        )
        .with("afile", "x"),
        case(
            "reproduce into a file",
            &["reproduce", "--out-dir", "{dir}/afile"],
            2,
            &["afile", "it is a file"],
        )
        .with("afile", "x"),
        case(
            "plot onto its own log",
            &["plot", "{dir}/log.png"],
            2,
            &["log.png", "replace its own log"],
        )
        .with("log.png", "a log that happens to end in .png"),
        case(
            "plot to an unknown format",
            &["plot", "{dir}/run.mcap", "--out", "{dir}/run.jpg"],
            1,
            &[".svg or .png"],
        )
        .with("run.mcap", good_log()),
        case(
            "recover onto itself",
            &["recover", "{dir}/run.mcap", "{dir}/run.mcap"],
            2,
            &["another name"],
        )
        .with("run.mcap", good_log()),
    ]
}

/// A finalised log of a short run.
fn good_log() -> Vec<u8> {
    static LOG: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
    LOG.get_or_init(|| {
        let d = common::tmp_dir("adv-good-log");
        let p = d.join("good.mcap");
        let o = common::armlab(&[
            "run",
            "--set",
            "timing.duration_s=0.5",
            "--out",
            p.to_str().unwrap(),
        ]);
        assert!(o.status.success());
        std::fs::read(&p).unwrap()
    })
    .clone()
}

fn log_cases() -> Vec<Case> {
    let log = good_log();
    let mut flipped = log.clone();
    flipped[log.len() / 2] ^= 0x10;
    let cut = log[..log.len() * 2 / 3].to_vec();
    vec![
        case(
            "inspect of nothing",
            &["inspect", "{dir}/none.mcap"],
            2,
            &["none.mcap", "cannot read"],
        ),
        case(
            "inspect of an empty file",
            &["inspect", "{dir}/e.mcap"],
            2,
            &["e.mcap", "not a valid MCAP log"],
        )
        .with("e.mcap", ""),
        case(
            "inspect of text",
            &["inspect", "{dir}/t.mcap"],
            2,
            &["t.mcap", "not a valid MCAP log"],
        )
        .with("t.mcap", "hello"),
        case(
            "inspect of a flipped bit",
            &["inspect", "{dir}/f.mcap"],
            2,
            &["f.mcap", "not a valid MCAP log"],
        )
        .with("f.mcap", flipped.clone()),
        case(
            "inspect of a cut log",
            &["inspect", "{dir}/c.mcap"],
            2,
            &["c.mcap", "unfinished log", "armlab recover"],
        )
        .with("c.mcap", cut.clone()),
        case(
            "plot of a flipped bit",
            &["plot", "{dir}/f.mcap"],
            2,
            &["f.mcap", "not a valid MCAP log"],
        )
        .with("f.mcap", flipped),
        case(
            "plot of a cut log",
            &["plot", "{dir}/c.mcap"],
            2,
            &["c.mcap", "unfinished"],
        )
        .with("c.mcap", cut.clone()),
        case(
            "recover of text",
            &["recover", "{dir}/t.mcap", "{dir}/fixed.mcap"],
            2,
            &["t.mcap", "not an MCAP file"],
        )
        .with("t.mcap", "hello"),
        case(
            "recover of a cut log",
            &["recover", "{dir}/c.mcap", "{dir}/fixed.mcap"],
            0,
            &[],
        )
        .with("c.mcap", cut)
        .may_create("fixed.mcap"),
        case(
            "plot of a log without the topic",
            &["plot", "{dir}/x.mcap"],
            2,
            &["no topic /arm/cartesian"],
        )
        .with("x.mcap", topicless_log()),
    ]
}

/// A valid MCAP file without armlab's topics.
fn topicless_log() -> Vec<u8> {
    let mut w = mcap::Writer::new(std::io::Cursor::new(Vec::new())).unwrap();
    let ch = w
        .add_channel(0, "/other", "json", &Default::default())
        .unwrap();
    w.write_to_known_channel(
        &mcap::records::MessageHeader {
            channel_id: ch,
            sequence: 0,
            log_time: 0,
            publish_time: 0,
        },
        b"{}",
    )
    .unwrap();
    w.finish().unwrap();
    w.into_inner().into_inner()
}

#[test]
fn bad_scenario_files_exit_2_naming_file_key_and_expectation() {
    for c in scenario_cases() {
        check(&c);
    }
}

#[test]
fn bad_overrides_and_arguments_exit_2_naming_the_key() {
    for c in override_cases() {
        check(&c);
    }
}

#[test]
fn bad_sweeps_exit_2_before_any_case_runs() {
    for c in sweep_cases() {
        check(&c);
    }
}

#[test]
fn forged_or_partial_shard_sets_are_refused_naming_the_odd_shard() {
    for c in merge_cases() {
        check(&c);
    }
}

#[test]
fn outputs_stay_inside_their_folder_and_never_replace_what_they_should_not() {
    for c in output_cases() {
        check(&c);
    }
}

#[test]
fn damaged_logs_exit_2_and_a_cut_one_can_be_recovered() {
    for c in log_cases() {
        check(&c);
    }
}

#[test]
fn the_suite_has_sixty_cases_or_more() {
    let n = scenario_cases().len()
        + override_cases().len()
        + sweep_cases().len()
        + merge_cases().len()
        + output_cases().len()
        + log_cases().len();
    assert!(n >= 60, "{n} cases");
}

/// Run a shell line (with the binary as `$ARMLAB`) in `dir`.
fn sh(dir: &Path, line: &str) -> Output {
    Command::new("sh")
        .args(["-c", line])
        .env("ARMLAB", env!("CARGO_BIN_EXE_armlab"))
        .current_dir(dir)
        .output()
        .unwrap()
}

#[test]
fn a_full_disk_gives_a_clear_error_and_keeps_the_old_file() {
    // RLIMIT_FSIZE with SIGXFSZ ignored: every write past 256 KiB fails, as on a full disk, for
    // any user (the real thing, a full tmpfs, is in scripts/diskfull_check.sh, run by .ci/run).
    let d = common::tmp_dir("adv-full-disk");
    std::fs::write(d.join("run.mcap"), b"the old, good log").unwrap();
    let o = sh(
        &d,
        "trap '' XFSZ; ulimit -f 256; exec \"$ARMLAB\" run --set timing.duration_s=60 --out run.mcap",
    );
    let err = common::stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("run.mcap") && err.contains("File too large"),
        "{err}"
    );
    assert_eq!(
        std::fs::read(d.join("run.mcap")).unwrap(),
        b"the old, good log"
    );
    // No partial log is left, whatever its name (`run.mcap.<pid>.<n>.partial`).
    let partials: Vec<_> = listing(&d)
        .into_iter()
        .filter(|p| {
            p.to_string_lossy()
                .ends_with(armlab::log::file::PARTIAL_SUFFIX)
        })
        .collect();
    assert!(partials.is_empty(), "partial logs were left: {partials:?}");
    // A sweep whose outputs cannot be written says so and leaves no partial sweep.json.
    std::fs::write(d.join("sweep.json"), b"old").unwrap();
    let o = sh(
        &d,
        &format!(
            "trap '' XFSZ; ulimit -f 8; exec \"$ARMLAB\" sweep {ROOT}/sweeps/mass_error.toml --out-dir ."
        ),
    );
    let err = common::stderr(&o);
    assert_eq!(o.status.code(), Some(1), "{err}");
    assert!(
        err.contains("sweep.json") && err.contains("File too large"),
        "{err}"
    );
    assert_eq!(std::fs::read(d.join("sweep.json")).unwrap(), b"old");
    let left: Vec<_> = listing(&d).into_iter().collect();
    assert_eq!(
        left,
        [PathBuf::from("run.mcap"), PathBuf::from("sweep.json")],
        "{left:?}"
    );
}

#[test]
fn a_thread_pool_that_cannot_start_is_a_clear_error() {
    // 1000 thread stacks do not fit in 400 MB of address space.
    let d = common::tmp_dir("adv-threads");
    let o = sh(
        &d,
        &format!(
            "ulimit -v 400000; exec \"$ARMLAB\" sweep {ROOT}/tests/data/sweep_small.toml --threads 1000 --out-dir ."
        ),
    );
    let err = common::stderr(&o);
    assert_eq!(o.status.code(), Some(2), "{err}");
    assert!(err.contains("cannot start 1000 worker threads"), "{err}");
    assert!(!d.join("sweep.json").exists());
}

#[test]
fn a_closed_pipe_ends_quietly() {
    let d = common::tmp_dir("adv-pipe");
    std::fs::write(d.join("run.mcap"), good_log()).unwrap();
    for line in [
        "\"$ARMLAB\" run --json | true",
        "\"$ARMLAB\" compare --set timing.duration_s=0.5 | head -c 10",
        "\"$ARMLAB\" inspect run.mcap --json | head -n 1",
        "\"$ARMLAB\" sweep {root}/tests/data/sweep_small.toml --json | head -n 2",
    ] {
        // bash's PIPESTATUS gives the first command's code.
        let o = Command::new("bash")
            .args([
                "-c",
                &format!("{}; exit ${{PIPESTATUS[0]}}", line.replace("{root}", ROOT)),
            ])
            .env("ARMLAB", env!("CARGO_BIN_EXE_armlab"))
            .current_dir(&d)
            .output()
            .unwrap();
        let code = o.status.code();
        assert!(matches!(code, Some(0) | Some(141)), "{line}: {code:?}");
        let err = common::stderr(&o);
        assert!(
            !err.contains("panicked") && !err.contains("Broken pipe"),
            "{line}: {err}"
        );
    }
}
