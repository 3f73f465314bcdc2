//! The structural effects as scenario options: the shipped suite (every effect on two and three
//! links), bad input named by key, every controller on every effect (batched and alone, the same
//! bits), a controller that reads the rotors, and the hidden states in the logs.

mod common;

use armlab::control::{Command, Controller, Sensed};
use armlab::experiment::robustness::{load_suite, robustness};
use armlab::experiment::{Parallel, run_scenario};
use armlab::log::{inspect, read_topic};
use armlab::registry::ControllerSpec;
use armlab::scenario::Scenario;
use armlab::sim::Recorder;
use armlab::trajectory::Desired;
use common::{ALL, armlab, reg, spec, stderr, tmp_dir};
use std::path::Path;
use std::sync::{Arc, Mutex};

const SUITE: &str = "scenarios/structural";

/// The suite with every run cut to `duration_s`.
fn suite(duration_s: f64) -> Vec<Scenario> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join(SUITE);
    load_suite(&dir, &[format!("timing.duration_s={duration_s}")], reg()).unwrap()
}

#[test]
fn every_effect_has_a_two_link_and_a_three_link_scenario() {
    let sc = suite(1.0);
    let effects = [
        "flexible_joints",
        "flexible_joints_rotor",
        "backlash",
        "pendulum",
        "contact",
        "flexible_links",
        "armature",
    ];
    for e in effects {
        for (name, n) in [(e.to_string(), 2), (format!("{e}_3l"), 3)] {
            let s = sc
                .iter()
                .find(|s| s.name == name)
                .unwrap_or_else(|| panic!("no scenario {name}"));
            assert_eq!(s.links(), n, "{name}");
            assert!(s.is_structural(), "{name} has no structural effect");
        }
    }
    assert_eq!(
        sc.len(),
        2 * effects.len(),
        "a file of the suite is not one of the effects"
    );
    // The effect named is the one built (the name's first word is its table).
    for s in &sc {
        let names = armlab::with_links!(s.links(), |N| s.structure::<N>().effect_names());
        let base = s.name.trim_end_matches("_3l").trim_end_matches("_rotor");
        assert!(names.contains(&base), "{}: builds {names:?}", s.name);
    }
}

/// A paper scenario with these extra lines (in `[arm.…]` tables), parsed.
fn with(extra: &str) -> Result<Scenario, String> {
    let text = format!("{}\n{extra}", armlab::scenario::PAPER_TOML);
    Scenario::parse(&text, "x.toml", &[]).map_err(|e| e.to_string())
}

#[test]
fn bad_structural_tables_are_refused_by_key() {
    let cases = [
        (
            "[arm.flexible_joints]\nstiffness_nm_per_rad = [1.0]\nrotor_inertia_kgm2 = [1e-4, 1e-4]\ngear_ratio = [50.0, 50.0]",
            "arm.flexible_joints.stiffness_nm_per_rad",
        ),
        (
            "[arm.flexible_joints]\nstiffness_nm_per_rad = [1.0, -2.0]\nrotor_inertia_kgm2 = [1e-4, 1e-4]\ngear_ratio = [50.0, 50.0]",
            "arm.flexible_joints.stiffness_nm_per_rad[1]",
        ),
        (
            "[arm.flexible_joints]\nstiffness_nm_per_rad = [1.0, 2.0]\nrotor_inertia_kgm2 = [0.0, 1e-4]\ngear_ratio = [50.0, 50.0]",
            "arm.flexible_joints.rotor_inertia_kgm2[0]",
        ),
        (
            "[arm.flexible_joints]\nstiffness_nm_per_rad = [1.0, 2.0]\nrotor_inertia_kgm2 = [1e-4, 1e-4]\ngear_ratio = [50.0, 50.0]\n[arm.backlash]\nhalf_gap_rad = [0.01, 0.01]\nrotor_inertia_kgm2 = [1e-4, 1e-4]\ngear_ratio = [50.0, 50.0]",
            "arm.backlash",
        ),
        (
            "[arm.backlash]\nhalf_gap_rad = [0.01, 0.9]\nrotor_inertia_kgm2 = [1e-4, 1e-4]\ngear_ratio = [50.0, 50.0]",
            "arm.backlash.half_gap_rad[1]",
        ),
        (
            "[arm.pendulum]\nmass_kg = 0.0\nlength_m = 0.3",
            "arm.pendulum.mass_kg",
        ),
        (
            "[arm.pendulum]\nmass_kg = 0.5\nlength_m = 0.3\nspring = 1.0",
            "spring",
        ),
        (
            "[arm.flexible_links]\nsegments = 3\nbending_stiffness_nm2 = [10.0, 10.0]",
            "arm.mass_model",
        ),
        (
            "[arm.contact]\nwall_point_m = [1.36, 0.93]\nwall_normal = [-1.0, 0.0]",
            "arm.contact.wall_point_m",
        ),
        (
            "[arm.contact]\nwall_point_m = [1.7, 0.9]\nwall_normal = [0.0, 0.0]",
            "arm.contact.wall_normal",
        ),
        (
            "[arm.armature]\nrotor_inertia_kgm2 = [1e-4, 1e-4]\ngear_ratio = [0.0, 1.0]",
            "arm.armature.gear_ratio[0]",
        ),
    ];
    for (extra, key) in cases {
        let err = with(extra).expect_err(extra);
        assert!(err.contains("x.toml") && err.contains(key), "{key}: {err}");
    }
    // The flexible-links case is fine once the links are rods.
    with("[arm.flexible_links]\nsegments = 3\nbending_stiffness_nm2 = [10.0, 10.0]")
        .expect_err("point masses");
    let ok = Scenario::parse(
        armlab::scenario::PAPER_TOML,
        "x.toml",
        &[
            "arm.mass_model=\"uniform_rod\"".into(),
            "arm.flexible_links.segments=3".into(),
            "arm.flexible_links.bending_stiffness_nm2=[10.0,10.0]".into(),
        ],
    );
    assert!(ok.is_ok(), "{:?}", ok.err());
}

#[test]
fn a_rigid_scenario_is_written_as_it_was() {
    // No new key appears in the TOML text of a scenario without structural effects (its logs
    // and sweep fingerprints stay what they were).
    let text = Scenario::paper().to_toml();
    for key in [
        "flexible_joints",
        "backlash",
        "pendulum",
        "contact",
        "flexible_links",
        "armature",
    ] {
        assert!(!text.contains(key), "{key} in {text}");
    }
    assert!(!Scenario::paper().is_structural());
}

#[test]
fn every_controller_runs_on_every_effect_and_batching_changes_no_bit() {
    let sc = suite(1.5);
    let specs: Vec<Arc<ControllerSpec>> = ALL.iter().map(|n| spec(n).clone()).collect();
    let batched = robustness(&sc, &specs, Parallel::default()).unwrap();
    let alone = robustness(
        &sc,
        &specs,
        Parallel {
            batch: 1,
            ..Parallel::default()
        },
    )
    .unwrap();
    for (a, b) in batched.iter().zip(&alone) {
        assert_eq!(a.runs.len(), ALL.len());
        for (x, y) in a.runs.iter().zip(&b.runs) {
            assert_eq!(x.controller, y.controller);
            assert_eq!(
                x.rms_error_m.to_bits(),
                y.rms_error_m.to_bits(),
                "{} / {}",
                a.effect,
                x.controller
            );
            assert_eq!(x.diverged, y.diverged);
            assert_eq!(x.steps, y.steps);
        }
    }
}

/// A PD in joint space that keeps every angle it was sensed with.
struct Recording {
    sensed: Arc<Mutex<Vec<[f64; 2]>>>,
    kp: f64,
}

impl Controller<2> for Recording {
    fn control(&mut self, s: &Sensed<2>, _d: &Desired<2>) -> Command<2> {
        self.sensed.lock().unwrap().push([s.q[0], s.q[1]]);
        let target = armlab::arm::VecN::<2>::new(0.0, 1.2);
        Command::torque((target - s.q) * self.kp - s.qd * 5.0)
    }
}

#[test]
fn a_controller_of_an_arm_measured_at_the_motor_reads_the_rotor_angles() {
    let sensed = Arc::new(Mutex::new(Vec::new()));
    let seen = sensed.clone();
    let user = ControllerSpec::new(
        "recording",
        "a joint PD that keeps its inputs",
        move |_sc| {
            Ok(Box::new(Recording {
                sensed: seen.clone(),
                kp: 200.0,
            }))
        },
    );
    let mut sc = common::load("scenarios/structural/flexible_joints_rotor.toml");
    sc.timing.duration_s = 1.0;
    let mut rec = Recorder::<2>::default();
    run_scenario(&sc, &user, &mut [&mut rec], None).unwrap();
    let got = sensed.lock().unwrap();
    assert_eq!(got.len(), rec.records.len());
    let mut apart: f64 = 0.0;
    for (s, r) in got.iter().zip(&rec.records) {
        // What the controller read is the rotor angle, not the link's.
        assert_eq!(s[0], r.hidden.rotor_rad[0]);
        assert_eq!(s[1], r.hidden.rotor_rad[1]);
        apart = apart.max((s[1] - r.q[1]).abs());
    }
    assert!(
        apart > 1e-3,
        "rotor and link never differed ({apart:.3e} rad)"
    );
}

#[test]
fn a_structural_log_holds_the_hidden_states_its_metadata_lists() {
    let dir = tmp_dir("structural-log");
    // The tool first reaches the wall at 4.4 s.
    for (file, fields, count, seconds) in [
        (
            "contact.toml",
            "contact_force,contact_point,penetration,in_contact",
            "contact",
            8,
        ),
        (
            "flexible_joints.toml",
            "rotor_q,rotor_qd,deflection",
            "flexible_joints",
            2,
        ),
        ("pendulum_3l.toml", "pendulum", "pendulum", 2),
        (
            "flexible_links.toml",
            "rotor_q,rotor_qd,segment_q,bend",
            "flexible_links,armature",
            2,
        ),
    ] {
        let out = dir.join(file.replace(".toml", ".mcap"));
        let path = format!("{SUITE}/{file}");
        let o = armlab(&[
            "run",
            &path,
            "--controller",
            "ct",
            "--set",
            &format!("timing.duration_s={seconds}.0"),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{file}: {}", stderr(&o));
        let log = inspect(&out).unwrap();
        let hidden = &log.metadata["hidden"];
        assert_eq!(hidden["topic"], "/arm/hidden");
        assert_eq!(hidden["fields"], fields, "{file}");
        assert_eq!(hidden["effects"], count, "{file}");
        let msgs = read_topic(&out, "/arm/hidden").unwrap();
        assert_eq!(msgs.len(), 100 * seconds, "{file}");
        for m in &msgs {
            for f in fields.split(',') {
                let v = &m[f];
                assert!(!v.is_null(), "{file}: {f} missing in {m}");
                if let Some(a) = v.as_array() {
                    assert!(!a.is_empty(), "{file}: {f} empty");
                }
            }
        }
        if file == "contact.toml" {
            // The tool reaches the wall, and /scene/contact marks each logged instant.
            assert!(
                msgs.iter().any(|m| m["in_contact"] == true),
                "never in contact"
            );
            assert_eq!(read_topic(&out, "/scene").unwrap().len(), 1);
            let contact = read_topic(&out, "/scene/contact").unwrap();
            assert_eq!(contact.len(), 800);
            // Drawn where the hidden states say, while in contact.
            let (m, c) = msgs
                .iter()
                .zip(&contact)
                .find(|(m, _)| m["in_contact"] == true)
                .unwrap();
            let sphere = &c["entities"][0]["spheres"][0]["pose"]["position"];
            assert_eq!(sphere["x"], m["contact_point"][0]);
            assert_eq!(sphere["y"], m["contact_point"][1]);
        }
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_benchmarks_effects_are_the_shipped_scenarios() {
    // `armlab bench` builds each effect from overrides; they must build the file's structure.
    use armlab::bench::structural::{EFFECTS, scenario};
    for (i, (name, _)) in EFFECTS.iter().enumerate() {
        let shipped = common::load(&format!("{SUITE}/{name}.toml"));
        let bench = scenario(i, 1.0);
        assert_eq!(bench.structure::<2>(), shipped.structure::<2>(), "{name}");
        assert_eq!(
            bench.arm_spec::<2>().arm,
            shipped.arm_spec::<2>().arm,
            "{name}"
        );
    }
}
