//! Helpers shared by the integration tests: scenarios, recorded runs, temporary folders and the
//! real binary.
#![allow(dead_code)]

pub mod arms;
pub mod cases;
pub mod lagrange;
pub mod params;

use armlab::experiment::run_scenario;
use armlab::registry::{ControllerSpec, Registry};
use armlab::scenario::{LINKS, PAPER_TOML, Scenario};
use armlab::sim::{Recorder, Summary};
use std::path::PathBuf;
use std::process::{Command, Output};
use std::sync::{Arc, OnceLock};

/// The paper scenario with `--set`-style overrides.
pub fn paper(overrides: &[&str]) -> Scenario {
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Scenario::parse(PAPER_TOML, "paper", &o).unwrap_or_else(|e| panic!("{e}"))
}

/// The paper scenario cut to 2 s: long enough for every controller to settle.
pub fn short_paper() -> Scenario {
    paper(&["timing.duration_s=2.0"])
}

/// A 0.3 kg payload attached at `t_s` (an event for `/events`).
pub fn payload_at(t_s: f64) -> armlab::scenario::EventFile {
    armlab::scenario::EventFile::AttachPayload {
        t_s,
        mass_kg: 0.3,
        link: None,
        at_m: None,
        name: "payload".into(),
    }
}

/// A shipped scenario file.
pub fn load(f: &str) -> Scenario {
    reg()
        .load(std::path::Path::new(f), &[])
        .unwrap_or_else(|e| panic!("{e}"))
}

/// Every built-in controller, in the tables' order.
pub const ALL: [&str; 12] = [
    "ct",
    "tau",
    "force",
    "u",
    "xd",
    "oracle",
    "adaptive",
    "lewis",
    "composite",
    "concurrent",
    "dnn_lyap",
    "neural_fly",
];

/// The paper's four NN schemes.
pub const NN: [&str; 4] = ["tau", "force", "u", "xd"];

/// The built-in registry.
pub fn reg() -> &'static Registry {
    static REG: OnceLock<Registry> = OnceLock::new();
    REG.get_or_init(Registry::builtin)
}

/// A built-in controller by name.
pub fn spec(name: &str) -> &'static Arc<ControllerSpec> {
    reg()
        .get(name)
        .unwrap_or_else(|| panic!("no controller {name}"))
}

/// The summary of one run.
pub fn summary(sc: &Scenario, name: &str) -> Summary {
    armlab::experiment::summarize(sc, spec(name)).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// A controller's learning rate on `sc`.
pub fn rate(sc: &Scenario, name: &str) -> f64 {
    spec(name).rate_on(sc).unwrap()
}

/// `sc` with a controller's learning rate set to `rate`.
pub fn with_rate(sc: &Scenario, name: &str, rate: f64) -> Scenario {
    let mut sc = sc.clone();
    spec(name).set_rate(&mut sc, rate);
    sc
}

/// The `[controller.nn]` table in effect on `sc`.
pub fn nn(sc: &Scenario) -> armlab::registry::schemes::NnFile {
    armlab::registry::schemes::nn_file(sc).unwrap()
}

/// One run with every record kept.
pub fn record(sc: &Scenario, name: &str) -> Recorder<LINKS> {
    let mut rec = Recorder::<2>::default();
    run_scenario(sc, spec(name), &mut [&mut rec], None).unwrap();
    rec
}

/// The summary of one controller among several.
pub fn by_scheme<'a>(rows: &'a [Summary], s: &str) -> &'a Summary {
    rows.iter()
        .find(|r| r.controller == s)
        .unwrap_or_else(|| panic!("{s} did not run"))
}

/// A fresh, empty folder for one test, under the target's temporary folder (unique per process
/// and tag, so tests run in parallel and rerun cleanly).
pub fn tmp_dir(tag: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR"))
        .join(format!("armlab-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// The real binary, run with `args` from the crate root.
pub fn armlab(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_armlab"))
        .args(args)
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .output()
        .expect("the binary runs")
}

/// Standard output as text.
pub fn stdout(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned()
}

/// Standard error as text.
pub fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// ‖E‖ at the first control instant at or after `t`.
pub fn error_at(rec: &Recorder<LINKS>, t: f64) -> f64 {
    rec.records
        .iter()
        .find(|r| r.t_s >= t - 1e-9)
        .unwrap()
        .e_norm
}

/// Send signal `sig` (`INT`, `TERM`, `KILL`, …) to process `pid` with the system's `kill`, as a
/// user or a scheduler would.
pub fn signal(pid: u32, sig: &str) {
    let ok = Command::new("kill")
        .args([&format!("-{sig}"), &pid.to_string()])
        .status()
        .unwrap()
        .success();
    assert!(ok, "kill -{sig} {pid} failed");
}

/// A sweep file in `dir` over the paper scenario with the rate axis `controller.nn.eta.{controller}`
/// at 0.5 and 3.0 for the controllers named, with `set` applied to every case.
pub fn rate_sweep(dir: &std::path::Path, controllers: &[&str], set: &[&str]) -> PathBuf {
    let base = std::env::current_dir()
        .unwrap()
        .join("scenarios/paper.toml");
    let file = dir.join("rates.toml");
    std::fs::write(
        &file,
        format!(
            "base = {:?}\ncontrollers = {controllers:?}\nset = {set:?}\n[[axes]]\nkey = \"controller.nn.eta.{{controller}}\"\nvalues = [0.5, 3.0]\n",
            base.display().to_string()
        ),
    )
    .unwrap();
    file
}
