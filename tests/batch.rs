//! Many arms in one rapier world: bit-identical to each arm alone, at the plant, in `run_many` and
//! from the real binary (tables and MCAP logs).

mod common;

use armlab::arm::{VecN, paper_arm};
use armlab::experiment::sweep::Sweep;
use armlab::experiment::{Case, CaseResult, Parallel, run_many};
use armlab::plant::{
    ArmSpec, JointFriction, Payload, Plant, PlantView, RapierArm, RapierBatch, RapierSettings,
    StaleArm, WorldKey,
};
use armlab::scenario::{LINKS, Scenario};
use armlab::sim::{Record, Recorder, RunEvent, Sink, Summary};
use common::{armlab, paper, stderr, tmp_dir};
use nalgebra::Vector2;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};

/// Every number an arm reports, as bits: equal only when bit-identical (unlike `==` on -0.0/+0.0).
fn state_bits(p: &dyn PlantView<2>) -> Vec<u64> {
    let (q, qd, x, xd) = (p.q(), p.qd(), p.ee_position(), p.ee_velocity());
    q.iter()
        .chain(qd.iter())
        .chain(x.iter())
        .chain(xd.iter())
        .chain([p.time_s()].iter())
        .map(|v| v.to_bits())
        .collect()
}

/// Arm `i` of the plant-level test: its own start, limits, friction and, for some, a payload and
/// a force pulse part way.
fn spec(i: usize) -> ArmSpec<2> {
    let mut s = ArmSpec::new(
        paper_arm(),
        VecN::<2>::new(-0.4 + 0.15 * i as f64, 0.3 + 0.1 * i as f64),
    );
    s.qd0 = VecN::<2>::new(0.2 * (i % 3) as f64, -0.1);
    if i.is_multiple_of(2) {
        s.limits = [Some([-1.0, 0.2]), Some([0.1, 1.0])];
    }
    if i % 3 != 1 {
        s.friction = [
            JointFriction {
                coulomb_nm: 0.5,
                viscous_nms: 0.1 * i as f64,
            },
            JointFriction {
                coulomb_nm: 0.2,
                viscous_nms: 0.0,
            },
        ];
    }
    s
}

/// What arm `i` is told at step `k`: its torque, and now and then a payload, a friction change
/// or a force pulse, the same for the arm in the batch and its twin alone.
fn drive(p: &mut dyn PlantView<2>, i: usize, k: usize) {
    let t = k as f64 * 1e-3;
    let w = 1.0 + 0.3 * i as f64;
    p.set_torque(&VecN::<2>::new(
        20.0 + 8.0 * (w * t).sin(),
        6.0 * (2.0 * w * t).cos(),
    ));
    match (k + 97 * i) % 700 {
        100 => p.set_payloads(&[Payload::at_end_effector(&paper_arm(), 0.3 * i as f64)]),
        250 => p.set_external_force(Vector2::new(5.0, -3.0 * i as f64)),
        300 => p.set_external_force(Vector2::zeros()),
        400 => p.set_joint_friction(
            i % 2,
            JointFriction {
                coulomb_nm: 1.0,
                viscous_nms: 0.3,
            },
        ),
        600 => p.set_payloads(&[]),
        _ => {}
    }
}

#[test]
fn a_removed_arms_id_is_refused_and_never_reaches_the_arm_that_takes_its_slot() {
    // Regression: ids were bare slot numbers, so an id kept after its arm left drove whichever
    // arm took the slot next.
    let key = WorldKey::new(RapierSettings::default(), 1e-3, paper_arm().gravity_mps2);
    let mut batch = RapierBatch::<2>::new(key);
    let old = batch.insert(spec(0));
    batch.remove(old).unwrap();
    let new = batch.insert(spec(1));
    assert_ne!(old, new);
    assert_eq!(batch.len(), 1);
    assert_eq!(batch.arm(old).err(), Some(StaleArm(old)));
    assert_eq!(batch.remove(old), Err(StaleArm(old)));
    let message = StaleArm(old).to_string();
    assert!(message.contains("not in this batch"), "{message}");
    // The new arm is untouched: still one arm, at its start pose, and it falls as its twin alone.
    assert_eq!(batch.len(), 1);
    let mut alone = RapierArm::new(spec(1), RapierSettings::default());
    assert_eq!(state_bits(&batch.arm(new).unwrap()), state_bits(&alone));
    for _ in 0..50 {
        batch.step();
        alone.step(1e-3);
    }
    assert_eq!(state_bits(&batch.arm(new).unwrap()), state_bits(&alone));
    // An id of another batch is refused too, though its slot and generation exist here.
    let mut other = RapierBatch::<2>::new(key);
    let foreign = other.insert(spec(2));
    assert!(batch.arm(foreign).is_err());
    assert_eq!(batch.remove(foreign), Err(StaleArm(foreign)));
    assert!(other.arm(foreign).is_ok());
    // Removing the new arm works once, then its id is stale as well.
    batch.remove(new).unwrap();
    assert!(batch.is_empty());
    assert!(batch.arm(new).is_err());
}

#[test]
fn arms_in_one_world_are_bit_identical_to_each_alone_as_others_leave_and_join() {
    let settings = RapierSettings::default();
    let key = WorldKey::new(settings, 1e-3, paper_arm().gravity_mps2);
    let mut batch = RapierBatch::<2>::new(key);
    // (arm number, its id in the batch, its twin alone in a world of its own)
    let mut arms: Vec<_> = (0..6)
        .map(|i| (i, batch.insert(spec(i)), RapierArm::new(spec(i), settings)))
        .collect();
    let mut compared = 0;
    let mut freed = Vec::new();
    for k in 0..3000 {
        if k == 1000 {
            // Two arms finish: they leave the world (one from the middle of the slots).
            for i in [1, 4] {
                let at = arms.iter().position(|a| a.0 == i).unwrap();
                let id = arms.remove(at).1;
                batch.remove(id).unwrap();
                freed.push(id);
            }
            assert_eq!(batch.len(), 4);
        }
        if k == 1500 {
            // Two new arms join the running world (in the freed slots, under new generations) and
            // start at t = 0; the freed ids stay refused.
            for i in [6, 7] {
                let id = batch.insert(spec(i));
                assert!(
                    !freed.contains(&id),
                    "arm {i} got a removed arm's id {id:?}"
                );
                arms.push((i, id, RapierArm::new(spec(i), settings)));
            }
            assert_eq!(batch.len(), 6);
            for f in &freed {
                assert!(batch.arm(*f).is_err(), "a removed id {f:?} reached an arm");
            }
        }
        for (i, id, alone) in arms.iter_mut() {
            drive(&mut batch.arm(*id).unwrap(), *i, k);
            drive(alone, *i, k);
        }
        batch.step();
        for (i, id, alone) in arms.iter_mut() {
            alone.step(1e-3);
            assert_eq!(
                state_bits(&batch.arm(*id).unwrap()),
                state_bits(alone),
                "arm {i} differs from its twin after step {k}"
            );
            compared += 1;
        }
    }
    assert_eq!(compared, 6 * 1000 + 4 * 500 + 6 * 1500);
    // The test drove real motion: the arms with limits reached them, and all moved.
    for (i, id, _) in arms.iter_mut() {
        let q = batch.arm(*id).unwrap().q();
        assert!(q.iter().all(|x| x.is_finite()), "arm {i}: {q}");
        assert!((q - spec(*i).q0).amax() > 0.05, "arm {i} barely moved");
    }
}

#[test]
#[should_panic(expected = "cannot join a world with gravity")]
fn an_arm_with_other_gravity_is_refused_by_a_world() {
    let key = WorldKey::new(RapierSettings::default(), 1e-3, 9.81);
    let mut arm = paper_arm();
    arm.gravity_mps2 = 0.0;
    RapierBatch::<2>::new(key).insert(ArmSpec::new(arm, VecN::zeros()));
}

/// A recorder whose records stop being accepted after `fail_after` of them, if set.
#[derive(Default)]
struct Picky {
    rec: Recorder<LINKS>,
    fail_after: Option<usize>,
}

impl Sink<LINKS> for Picky {
    fn record(&mut self, r: &Record<LINKS>) -> anyhow::Result<()> {
        if self.fail_after.is_some_and(|n| self.rec.records.len() >= n) {
            anyhow::bail!("disk full");
        }
        self.rec.record(r)
    }
    fn event(&mut self, t: f64, e: &RunEvent) -> anyhow::Result<()> {
        self.rec.event(t, e)
    }
    fn finish(&mut self, s: &Summary) -> anyhow::Result<()> {
        self.rec.finish(s)
    }
}

/// Everything a case produced, as text that is equal only if every number is bit-identical: its
/// records, events and summary (wall-clock fields aside), or its error.
fn case_text(r: &CaseResult<Picky>) -> String {
    match r {
        None => "not run".into(),
        Some(Err(e)) => format!("error: {e:#}"),
        Some(Ok((outcome, sink))) => {
            let mut s = outcome.summary.clone();
            s.wall_s = 0.0;
            s.steps_per_s = 0.0;
            let mut stored = sink.rec.summary.clone().expect("the sink was finished");
            stored.wall_s = 0.0;
            stored.steps_per_s = 0.0;
            assert_eq!(format!("{s:?}"), format!("{stored:?}"));
            format!(
                "{s:?}\n{:?}\n{:?}\n{:?}",
                outcome.divergence, sink.rec.events, sink.rec.records
            )
        }
    }
}

/// Cases of several world keys, durations and control periods, with a payload, a pulse and
/// friction changes, one diverging, in an order that interleaves the keys.
fn mixed_scenarios() -> Vec<Scenario> {
    let events = r#"events=[{ kind = "attach_payload", t_s = 0.25, mass_kg = 0.8 },
        { kind = "force_pulse", t_s = 0.33, force_n = [6.0, 2.0], duration_s = 0.07 },
        { kind = "set_friction", t_s = 0.5, joint = 0, coulomb_nm = 0.4 }]"#;
    vec![
        paper(&["timing.duration_s=1.0", events]),
        paper(&["timing.duration_s=0.6", "timing.physics_dt_s=0.002"]),
        paper(&[
            "timing.duration_s=0.8",
            "timing.control_period_s=0.005",
            events,
        ]),
        paper(&["timing.duration_s=0.9", "arm.solver.substeps=2", events]),
        paper(&["timing.duration_s=1.2", "controller.nn.eta.xd=5.0"]),
        paper(&[
            "timing.duration_s=0.7",
            "arm.gravity_mps2=0.0",
            "io.q_noise_rad=1e-4",
        ]),
    ]
}

fn run_mixed(cases: &[Case], threads: usize, batch: usize) -> Vec<String> {
    run_mixed_counting(cases, threads, batch, None)
}

/// [`run_mixed`], raising `peak` to the most arms a world of this call held.
fn run_mixed_counting(
    cases: &[Case],
    threads: usize,
    batch: usize,
    peak: Option<&AtomicUsize>,
) -> Vec<String> {
    let par = Parallel {
        threads,
        batch,
        peak_arms: peak,
        ..Parallel::default()
    };
    run_many(cases, par, |i| {
        Ok(Picky {
            rec: Recorder::<2>::default(),
            // One case's sink fails part way: only that case reports an error.
            fail_after: (i == 7).then_some(20),
        })
    })
    .unwrap()
    .iter()
    .map(case_text)
    .collect()
}

#[test]
fn run_many_gives_every_case_the_same_records_for_any_batch_size_and_thread_count() {
    let scenarios = mixed_scenarios();
    let cases: Vec<Case> = scenarios
        .iter()
        .flat_map(|sc| ["ct", "xd", "u"].map(|name| Case::new(sc, common::spec(name))))
        .collect();
    let keys: std::collections::BTreeSet<_> = scenarios.iter().map(|s| s.world_key()).collect();
    assert_eq!(keys.len(), 4, "the cases span four world keys");
    let alone = run_mixed(&cases, 2, 1);
    let peak = AtomicUsize::new(0);
    for (threads, batch) in [(1, 0), (2, 0), (1, 4), (2, 3)] {
        let got = run_mixed_counting(&cases, threads, batch, Some(&peak));
        for (i, (a, b)) in alone.iter().zip(&got).enumerate() {
            assert!(
                a == b,
                "case {i} differs with {threads} threads, batch {batch}"
            );
        }
    }
    // The cases did share worlds: identical results alone cannot show it. The count is this
    // test's own (per call), not a process-wide one another test could have raised.
    let peak = peak.load(Ordering::Relaxed);
    assert!(peak >= 3, "at most {peak} arm(s) ever shared a world");
    // The mix was real: one sink error, one divergence, and full runs around them.
    assert!(alone[7].starts_with("error: disk full"), "{}", alone[7]);
    assert_eq!(
        alone
            .iter()
            .filter(|t| t.contains("diverged: true"))
            .count(),
        1
    );
    assert!(
        alone
            .iter()
            .filter(|t| t.contains("diverged: false"))
            .count()
            >= 15
    );
}

#[test]
fn a_stop_request_interrupts_the_batched_cases_in_flight_and_starts_no_more() {
    let (short, long) = (
        paper(&["timing.duration_s=0.5"]),
        paper(&["timing.duration_s=2.0"]),
    );
    let cases: Vec<Case> = (0..40usize)
        .map(|i| {
            Case::new(
                if i.is_multiple_of(2) { &short } else { &long },
                common::spec(common::ALL[i % 6]),
            )
        })
        .collect();
    let stop = AtomicBool::new(false);
    // The stop comes as the first case completes, 0.5 s into the first world's eight cases.
    let set_stop = || stop.store(true, Ordering::Relaxed);
    let par = Parallel {
        threads: 1,
        batch: 8,
        stop: Some(&stop),
        progress: Some(&set_stop),
        ..Parallel::default()
    };
    let out = run_many(&cases, par, |_| Ok(Recorder::<LINKS>::default())).unwrap();
    assert!(
        out[8..].iter().all(Option::is_none),
        "no case starts after the stop"
    );
    for (i, r) in out[..8].iter().enumerate() {
        let (outcome, rec) = r.as_ref().unwrap().as_ref().unwrap();
        assert!(rec.summary.is_some(), "case {i}'s sink was finalised");
        if i.is_multiple_of(2) {
            assert!(!outcome.interrupted, "case {i} completed before the stop");
            assert_eq!(outcome.summary.steps, 500);
        } else {
            // Stopped at its next control instant, with the event logged.
            assert!(outcome.interrupted, "case {i}");
            assert!(matches!(
                rec.events.last(),
                Some((_, RunEvent::Interrupted))
            ));
            let steps = outcome.summary.steps;
            assert!(steps > 500 && steps <= 520, "case {i}: {steps} steps");
        }
    }
}

/// A sweep's CSV without its wall-clock columns.
fn csv_without_timing(path: &Path) -> Vec<Vec<String>> {
    let mut reader = csv::Reader::from_path(path).unwrap();
    let header: Vec<String> = reader.headers().unwrap().iter().map(String::from).collect();
    let keep: Vec<usize> = (0..header.len())
        .filter(|&i| !armlab::log::WALL_CLOCK_FIELDS.contains(&header[i].as_str()))
        .collect();
    assert_eq!(keep.len() + 2, header.len());
    let mut rows = vec![keep.iter().map(|&i| header[i].clone()).collect()];
    for r in reader.records() {
        let r = r.unwrap();
        rows.push(keep.iter().map(|&i| r[i].to_string()).collect());
    }
    rows
}

/// A sweep's JSON without its wall-clock fields.
fn json_without_timing(path: &Path) -> serde_json::Value {
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    for r in v["results"].as_array_mut().unwrap() {
        let s = r["summary"].as_object_mut().unwrap();
        for k in armlab::log::WALL_CLOCK_FIELDS {
            assert!(s.remove(k).is_some());
        }
    }
    v
}

#[test]
fn a_sweep_with_every_effect_writes_the_same_tables_and_logs_batched_and_unbatched() {
    let file = "tests/data/sweep_batch_identity.toml";
    let sweep = Sweep::load(Path::new(file), common::reg()).unwrap();
    assert_eq!(sweep.cases.len(), 48 * common::ALL.len());
    let d = tmp_dir("batch-identity");
    let (one, many) = (d.join("batch1"), d.join("batched"));
    let o = armlab(&[
        "sweep",
        file,
        "--batch",
        "1",
        "--mcap",
        "--out-dir",
        one.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let unbatched_stdout = o.stdout;
    let o = armlab(&["sweep", file, "--mcap", "--out-dir", many.to_str().unwrap()]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert_eq!(o.stdout, unbatched_stdout, "the printed tables differ");
    assert_eq!(
        csv_without_timing(&one.join("sweep.csv")),
        csv_without_timing(&many.join("sweep.csv"))
    );
    let json = json_without_timing(&one.join("sweep.json"));
    assert_eq!(json, json_without_timing(&many.join("sweep.json")));
    let mut logs = 0;
    for entry in std::fs::read_dir(&one).unwrap() {
        let p = entry.unwrap().path();
        if p.extension().is_some_and(|x| x == "mcap") {
            let name = p.file_name().unwrap();
            assert!(
                std::fs::read(&p).unwrap() == std::fs::read(many.join(name)).unwrap(),
                "{name:?} differs"
            );
            logs += 1;
        }
    }
    assert_eq!(logs, sweep.cases.len());
    // The sweep exercised what it claims: divergences among completed runs, and the tight joint
    // limit held joint 1 at 0.6 rad where the path asks 0.7 (the late error of ct is then far
    // above the loose limit's).
    let results = json["results"].as_array().unwrap();
    let diverged = results
        .iter()
        .filter(|r| r["summary"]["diverged"] == true)
        .count();
    assert!(
        diverged > 20 && diverged < sweep.cases.len() / 2,
        "{diverged} of {} diverged",
        sweep.cases.len()
    );
    let late_ct = |limit: &str| -> f64 {
        let v: Vec<f64> = results
            .iter()
            .filter(|r| r["case"]["controller"] == "ct")
            .filter(|r| r["case"]["values"][2][1] == limit)
            .map(|r| r["summary"]["rms_error_late_m"].as_f64().unwrap())
            .collect();
        v.iter().sum::<f64>() / v.len() as f64
    };
    assert!(late_ct("[0.6, 2.5]") > 3.0 * late_ct("[3.0, 3.0]"));
    let _ = std::fs::remove_dir_all(&d);
}

#[test]
fn compare_prints_the_same_rows_batched_and_unbatched() {
    let rows = |batch: &str| -> Vec<serde_json::Value> {
        let o = armlab(&[
            "compare",
            "--json",
            "--batch",
            batch,
            "--set",
            "timing.duration_s=1.0",
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let mut v: Vec<serde_json::Value> = serde_json::from_slice(&o.stdout).unwrap();
        for r in &mut v {
            for k in armlab::log::WALL_CLOCK_FIELDS {
                r.as_object_mut().unwrap().remove(k);
            }
        }
        v
    };
    let alone = rows("1");
    assert_eq!(alone.len(), common::ALL.len());
    assert_eq!(alone, rows("8"));
    assert_eq!(alone, rows("2"));
}

#[test]
fn a_batch_of_zero_is_refused_as_bad_input() {
    let o = armlab(&["sweep", "tests/data/sweep_small.toml", "--batch", "0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--batch"), "{}", stderr(&o));
}

/// The shipped robustness suite (16 effects × 8 controllers, two world keys) batched and not.
#[test]
#[ignore = "about 20 s: two runs of the whole robustness suite"]
fn the_robustness_matrix_is_the_same_batched_and_unbatched() {
    let rows = |batch: &str| -> serde_json::Value {
        let o = armlab(&["robustness", "--json", "--batch", batch]);
        assert!(o.status.success(), "{}", stderr(&o));
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
        for row in v.as_array_mut().unwrap() {
            for r in row["runs"].as_array_mut().unwrap() {
                for k in armlab::log::WALL_CLOCK_FIELDS {
                    r.as_object_mut().unwrap().remove(k);
                }
            }
        }
        v
    };
    let alone = rows("1");
    assert_eq!(alone.as_array().unwrap().len(), 16);
    assert_eq!(alone, rows("32"));
}

/// `armlab bench --json` carries the batched figures beside the unbatched ones (the values are
/// the machine's; only their presence and sanity are asserted, never a speed).
#[test]
#[ignore = "about 20 s: the whole bench"]
fn bench_reports_the_batched_rates_their_ratios_and_the_batch_size() {
    let o = armlab(&["bench", "--seconds", "2", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(
        v["batch_size"],
        armlab::experiment::batch::DEFAULT_BATCH as u64
    );
    for k in [
        "sweep_cases_per_s_1_thread",
        "sweep_cases_per_s_all_threads",
        "sweep_cases_per_s_batched_1_thread",
        "sweep_cases_per_s_batched_all_threads",
        "batched_over_unbatched",
        "sweep_scaling",
        "sweep_scaling_unbatched",
        "margins_runs_per_s",
    ] {
        let x = v[k].as_f64().unwrap_or_else(|| panic!("{k} missing: {v}"));
        assert!(x.is_finite() && x > 0.0, "{k} = {x}");
    }
}
