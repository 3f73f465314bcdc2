//! The MCAP log read back against the records of the run that wrote it.

mod common;

use armlab::experiment::run_scenario;
use armlab::log::{self, McapSink, topics};
use armlab::scenario::{LINKS, Scenario};
use armlab::sim::{Record, Recorder, RunEvent, Sink, Summary};
use common::short_paper;
use serde_json::Value;
use std::path::{Path, PathBuf};

/// Passes records and events on, but never `finish`: the sink is dropped as on an error path.
struct NoFinish(McapSink);

impl Sink<LINKS> for NoFinish {
    fn record(&mut self, rec: &Record<LINKS>) -> anyhow::Result<()> {
        self.0.record(rec)
    }
    fn event(&mut self, t_s: f64, event: &RunEvent) -> anyhow::Result<()> {
        self.0.event(t_s, event)
    }
    fn finish(&mut self, _: &Summary) -> anyhow::Result<()> {
        Ok(())
    }
}

fn tmp(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("log-{name}.mcap"))
}

fn f64s(v: &Value) -> Vec<f64> {
    v.as_array()
        .unwrap_or_else(|| panic!("expected an array, got {v}"))
        .iter()
        .map(|x| x.as_f64().unwrap_or(f64::NAN))
        .collect()
}

fn num(v: &Value) -> f64 {
    v.as_f64()
        .unwrap_or_else(|| panic!("expected a number, got {v}"))
}

/// The stored summary equals the run's, field by field.
fn assert_summary_matches(stored: &std::collections::BTreeMap<String, String>, s: &Summary) {
    // Numbers in round-trip form; NaN (an RMS over no samples) and none are stored as "null".
    let same = |k: &str, x: f64| {
        if x.is_nan() {
            assert_eq!(stored[k], "null", "{k}");
        } else {
            let got: f64 = stored[k]
                .parse()
                .unwrap_or_else(|_| panic!("{k} = {:?} is not a number", stored[k]));
            assert_eq!(got, x, "{k}");
        }
    };
    assert_eq!(stored["scenario"], s.scenario);
    assert_eq!(stored["controller"], s.controller.name());
    same("rms_error_m", s.rms_error_m);
    same("rms_error_late_m", s.rms_error_late_m);
    same("max_error_m", s.max_error_m);
    same("final_error_m", s.final_error_m);
    same("converge_time_s", s.converge_time_s.unwrap_or(f64::NAN));
    same("rms_v", s.rms_v);
    same("rms_phi", s.rms_phi);
    same("peak_torque_nm", s.peak_torque_nm);
    assert_eq!(stored["steps"], s.steps.to_string());
    assert_eq!(stored["diverged"], s.diverged.to_string());
    for k in log::WALL_CLOCK_FIELDS {
        assert!(
            !stored.contains_key(k),
            "{k} varies run to run and must not be stored"
        );
    }
    assert_eq!(*stored, log::summary_metadata(s));
}

#[test]
fn the_log_holds_every_record_exactly() {
    let sc = short_paper();
    let (p1, p3) = (tmp("every"), tmp("every3"));
    let mut all =
        McapSink::<2>::create(&p1, &sc, armlab::control::ControllerId::new("tau"), 1).unwrap();
    let mut third =
        McapSink::<2>::create(&p3, &sc, armlab::control::ControllerId::new("tau"), 3).unwrap();
    let mut got = Recorder::<2>::default();
    let out = run_scenario(
        &sc,
        common::spec("tau"),
        &mut [&mut got, &mut all, &mut third],
        None,
    )
    .unwrap();
    drop((all, third)); // finish already closed them; dropping is a no-op
    let n = got.records.len();
    assert_eq!(n, 200);
    assert!(out.divergence.is_none());

    let info = log::inspect(&p1).unwrap();
    assert!(info.problems.is_empty(), "{:?}", info.problems);
    for (topic, schema, encoding, count) in [
        (topics::JOINT_STATE, "armlab.JointState", "protobuf", n),
        (topics::CARTESIAN, "armlab.Cartesian", "protobuf", n),
        (topics::CONTROLLER, "armlab.Controller", "protobuf", n),
        (topics::EVENTS, "armlab.Event", "protobuf", got.events.len()),
        (topics::TF, "foxglove.FrameTransforms", "protobuf", n),
        (topics::SCENE, "foxglove.SceneUpdate", "protobuf", 1),
    ] {
        let c = info.channel(topic).unwrap_or_else(|| panic!("no {topic}"));
        assert_eq!(
            (c.schema.as_str(), c.message_encoding.as_str(), c.messages),
            (schema, encoding, count as u64),
            "{topic}"
        );
    }
    // Uncompressed chunks (see log::encode::write_options).
    assert_eq!(info.compression, "");
    assert_eq!(info.start_s, Some(0.0));
    assert!((info.end_s.unwrap() - got.records[n - 1].t_s).abs() < 1e-9);
    assert_eq!(info.metadata["seed"]["seed"], "1");
    assert_eq!(info.metadata["scenario"]["toml"], sc.to_toml());
    assert_eq!(
        info.metadata["versions"]["armlab"],
        env!("CARGO_PKG_VERSION")
    );
    assert_eq!(info.metadata["run"]["controller"], "tau");
    assert_summary_matches(info.summary().unwrap(), &out.summary);
    let text = info.to_string();
    assert!(
        text.contains("/arm/joint_state") && text.contains("rms_error_m"),
        "{text}"
    );

    let js = log::read_topic(&p1, topics::JOINT_STATE).unwrap();
    let cart = log::read_topic(&p1, topics::CARTESIAN).unwrap();
    let ctl = log::read_topic(&p1, topics::CONTROLLER).unwrap();
    let tf = log::read_topic(&p1, topics::TF).unwrap();
    let l1 = sc.true_arm::<2>().links[0].length_m;
    for (k, r) in got.records.iter().enumerate() {
        for m in [&js[k], &cart[k], &ctl[k]] {
            assert_eq!(num(&m["t"]), r.t_s);
        }
        assert_eq!(f64s(&js[k]["q"]), r.q.as_slice());
        assert_eq!(f64s(&js[k]["qd"]), r.qd.as_slice());
        assert_eq!(f64s(&js[k]["tau"]), r.tau_applied.as_slice());
        assert_eq!(f64s(&cart[k]["x"]), r.x.as_slice());
        assert_eq!(f64s(&cart[k]["x_des"]), r.desired.x.as_slice());
        assert_eq!(f64s(&cart[k]["xdd_des"]), r.desired.xdd.as_slice());
        assert_eq!(f64s(&cart[k]["e"]), r.e.as_slice());
        assert_eq!(num(&cart[k]["e_norm"]), r.e_norm);
        assert_eq!(f64s(&ctl[k]["phi"]), r.cmd.phi.as_slice());
        assert_eq!(f64s(&ctl[k]["v"]), r.cmd.v.as_slice());
        assert_eq!(f64s(&ctl[k]["u"]), r.cmd.u.as_slice());
        assert_eq!(f64s(&ctl[k]["f"]), r.cmd.f.as_slice());
        assert_eq!(num(&ctl[k]["param_norm"]), r.cmd.param_l1);
        assert_eq!(ctl[k]["controller"], "tau");
        for m in [&js[k], &cart[k], &ctl[k]] {
            assert_eq!(
                m["nonfinite"],
                serde_json::json!([]),
                "every number is finite"
            );
        }
        let chain = tf[k]["transforms"].as_array().unwrap();
        let frames: Vec<(&str, &str)> = chain
            .iter()
            .map(|t| {
                (
                    t["parent_frame_id"].as_str().unwrap(),
                    t["child_frame_id"].as_str().unwrap(),
                )
            })
            .collect();
        assert_eq!(
            frames,
            [("world", "link1"), ("link1", "link2"), ("link2", "ee")]
        );
        assert_eq!(num(&chain[0]["rotation"]["z"]), (0.5 * r.q[0]).sin());
        assert_eq!(num(&chain[1]["rotation"]["w"]), (0.5 * r.q[1]).cos());
        assert_eq!(num(&chain[1]["translation"]["x"]), l1);
        let ns = (r.t_s * 1e9).round() as u64;
        assert_eq!(
            chain[0]["timestamp"]["sec"].as_u64().unwrap() * 1_000_000_000
                + chain[0]["timestamp"]["nsec"].as_u64().unwrap(),
            ns
        );
    }
    let scene = log::read_topic(&p1, topics::SCENE).unwrap();
    let entities = scene[0]["entities"].as_array().unwrap();
    let ids: Vec<&str> = entities.iter().map(|e| e["id"].as_str().unwrap()).collect();
    assert_eq!(ids, ["link1", "link2", "ee", "desired_path"]);
    assert_eq!(entities[0]["frame_id"], "link1");
    assert_eq!(
        entities[3]["lines"][0]["points"].as_array().unwrap().len(),
        log::PATH_POINTS
    );
    let events = log::read_topic(&p1, topics::EVENTS).unwrap();
    for (e, (t, ev)) in events.iter().zip(&got.events) {
        assert_eq!(
            (
                num(&e["t"]),
                e["kind"].as_str().unwrap(),
                e["detail"].as_str().unwrap()
            ),
            (*t, ev.name(), ev.detail().as_str())
        );
    }

    // One record in three: records 0, 3, 6, …
    let info3 = log::inspect(&p3).unwrap();
    assert!(info3.problems.is_empty(), "{:?}", info3.problems);
    for topic in [
        topics::JOINT_STATE,
        topics::CARTESIAN,
        topics::CONTROLLER,
        topics::TF,
    ] {
        assert_eq!(
            info3.channel(topic).unwrap().messages,
            n.div_ceil(3) as u64,
            "{topic}"
        );
    }
    let js3 = log::read_topic(&p3, topics::JOINT_STATE).unwrap();
    for (m, r) in js3.iter().zip(got.records.iter().step_by(3)) {
        assert_eq!(num(&m["t"]), r.t_s);
        assert_eq!(f64s(&m["q"]), r.q.as_slice());
    }
    assert_eq!(info3.metadata["run"]["log_every"], "3");
    assert!(log::read_topic(&p3, "/nope").is_err());
}

#[test]
fn the_same_run_gives_the_same_bytes() {
    // 4000 control instants, so that the file spans several chunks.
    let mut sc = Scenario::paper();
    sc.timing.duration_s = 4.0;
    sc.timing.control_period_s = 0.001;
    // An event, so that /events is part of the comparison.
    sc.events.push(common::payload_at(0.5));
    let files: Vec<Vec<u8>> = ["same-a", "same-b"]
        .iter()
        .map(|name| {
            let p = tmp(name);
            let mut sink =
                McapSink::<2>::create(&p, &sc, armlab::control::ControllerId::new("force"), 1)
                    .unwrap();
            run_scenario(&sc, common::spec("force"), &mut [&mut sink], None).unwrap();
            drop(sink);
            std::fs::read(&p).unwrap()
        })
        .collect();
    assert!(
        files[0] == files[1],
        "two runs of the same scenario wrote different files"
    );
    let info = log::inspect(&tmp("same-a")).unwrap();
    assert!(info.problems.is_empty(), "{:?}", info.problems);
    assert!(info.chunks > 1, "{} chunk(s)", info.chunks);
    assert_eq!(info.channel(topics::TF).unwrap().messages, 4000);
    let events = log::read_topic(&tmp("same-a"), topics::EVENTS).unwrap();
    assert!(
        events.iter().any(|e| e["kind"] == "attach_payload"),
        "{events:?}"
    );
}

#[test]
fn a_diverged_run_still_gives_a_valid_log() {
    let mut sc = short_paper();
    common::spec("xd").set_rate(&mut sc, 50.0);
    let p = tmp("diverged");
    let mut sink =
        McapSink::<2>::create(&p, &sc, armlab::control::ControllerId::new("xd"), 1).unwrap();
    let mut got = Recorder::<2>::default();
    let out = run_scenario(&sc, common::spec("xd"), &mut [&mut got, &mut sink], None).unwrap();
    drop(sink);
    assert!(
        out.divergence.is_some(),
        "η = 50 was meant to diverge: {:?}",
        out.summary
    );
    let info = log::inspect(&p).unwrap();
    assert!(info.problems.is_empty(), "{:?}", info.problems);
    assert_eq!(info.summary().unwrap()["diverged"], "true");
    assert_summary_matches(info.summary().unwrap(), &out.summary);
    let events = log::read_topic(&p, topics::EVENTS).unwrap();
    let last = events.last().unwrap();
    assert_eq!(last["kind"], "diverged");
    assert_eq!(
        last["detail"].as_str().unwrap(),
        out.divergence.as_ref().unwrap().to_string()
    );
    // The record of the diverged instant is there too: its finite fields as they are, the
    // others left out and named in `nonfinite`.
    let js = log::read_topic(&p, topics::JOINT_STATE).unwrap();
    assert_eq!(js.len(), got.records.len());
    let (m, r) = (js.last().unwrap(), got.records.last().unwrap());
    assert_eq!(num(&m["t"]), num(&last["t"]));
    let mut left_out = Vec::new();
    for (key, v) in [("q", r.q), ("qd", r.qd), ("tau", r.tau_applied)] {
        if v.iter().all(|x| x.is_finite()) {
            assert_eq!(f64s(&m[key]), v.as_slice(), "{key}");
        } else {
            assert!(m.get(key).is_none(), "{key} = {v:?} is not left out: {m}");
            left_out.push(key);
        }
    }
    assert_eq!(m["nonfinite"], serde_json::json!(left_out));
}

#[test]
fn the_diverged_instant_is_logged_even_when_thinning_would_skip_it() {
    let mut sc = short_paper();
    common::spec("xd").set_rate(&mut sc, 50.0);
    let p = tmp("diverged-thinned");
    let mut got = Recorder::<2>::default();
    let mut sink =
        McapSink::<2>::create(&p, &sc, armlab::control::ControllerId::new("xd"), 7).unwrap();
    run_scenario(&sc, common::spec("xd"), &mut [&mut got, &mut sink], None).unwrap();
    drop(sink);
    let n = got.records.len();
    let js = log::read_topic(&p, topics::JOINT_STATE).unwrap();
    let last_t = got.records.last().unwrap().t_s;
    assert_eq!(num(&js.last().unwrap()["t"]), last_t);
    // Every 7th instant, plus the diverged one if thinning skipped it.
    let expected = n.div_ceil(7) + usize::from((n - 1) % 7 != 0);
    assert_eq!(js.len(), expected);
}

#[test]
fn a_log_dropped_without_finish_is_still_valid() {
    let sc = short_paper();
    let p = tmp("dropped");
    let mut sink = NoFinish(
        McapSink::<2>::create(&p, &sc, armlab::control::ControllerId::new("u"), 2).unwrap(),
    );
    let mut got = Recorder::<2>::default();
    run_scenario(&sc, common::spec("u"), &mut [&mut got, &mut sink], None).unwrap();
    drop(sink);
    let info = log::inspect(&p).unwrap();
    assert!(info.summary().is_none());
    assert!(info.metadata.contains_key("incomplete"));
    assert_eq!(
        info.problems,
        ["the log was closed before the end of the run"]
    );
    assert_eq!(
        info.channel(topics::JOINT_STATE).unwrap().messages,
        got.records.len().div_ceil(2) as u64
    );
    // The summary section (statistics and chunk index) is written, so indexed readers work.
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::Summary::read(&bytes)
        .unwrap()
        .expect("a summary section");
    assert_eq!(summary.stats.unwrap().message_count, info.messages);
    assert!(!summary.chunk_indexes.is_empty());
}

#[test]
fn a_log_never_replaces_a_device_or_a_folder() {
    let sc = short_paper();
    for p in ["/dev/null", env!("CARGO_TARGET_TMPDIR")] {
        let err = McapSink::<2>::create(
            Path::new(p),
            &sc,
            armlab::control::ControllerId::new("tau"),
            1,
        )
        .err()
        .expect("refused");
        assert!(format!("{err:#}").contains("not a regular file"), "{err:#}");
    }
    assert!(Path::new("/dev/null").exists());
}

#[test]
fn the_recorded_rapier_version_is_the_locked_one() {
    let lock =
        std::fs::read_to_string(Path::new(env!("CARGO_MANIFEST_DIR")).join("Cargo.lock")).unwrap();
    let at = lock
        .find("name = \"rapier2d-f64\"\nversion = \"")
        .expect("rapier2d-f64 in Cargo.lock");
    let rest = &lock[at..];
    let version = rest
        .lines()
        .nth(1)
        .unwrap()
        .trim_start_matches("version = ")
        .trim_matches('"');
    assert_eq!(
        version,
        log::RAPIER2D_VERSION,
        "update armlab::log::RAPIER2D_VERSION"
    );
}

#[test]
fn bad_arguments_are_refused() {
    let sc = short_paper();
    assert!(
        McapSink::<2>::create(
            &tmp("zero"),
            &sc,
            armlab::control::ControllerId::new("ct"),
            0
        )
        .is_err()
    );
    assert!(
        McapSink::<2>::create(
            Path::new("/nonexistent-dir/x.mcap"),
            &sc,
            armlab::control::ControllerId::new("ct"),
            1
        )
        .is_err()
    );
    assert!(log::inspect(Path::new("/nonexistent-dir/x.mcap")).is_err());
    let junk = tmp("junk");
    std::fs::write(&junk, b"not an mcap file").unwrap();
    assert!(log::inspect(&junk).is_err());
}

#[test]
fn controller_topic_logs_the_baselines_parameter_norms_as_they_adapt() {
    // /controller's param_norm is Σ|â| for Slotine–Li and
    // Σ|w| of both layers for Lewis: the numbers the runner watches for divergence.
    let sc = short_paper();
    for name in ["adaptive", "lewis"] {
        let p = tmp(&format!("param-norm-{name}"));
        let mut got = Recorder::<LINKS>::default();
        let mut sink =
            McapSink::<2>::create(&p, &sc, armlab::control::ControllerId::new(name), 1).unwrap();
        run_scenario(&sc, common::spec(name), &mut [&mut got, &mut sink], None).unwrap();
        let ctl = log::read_topic(&p, topics::CONTROLLER).unwrap();
        assert_eq!(ctl.len(), got.records.len());
        for (m, r) in ctl.iter().zip(&got.records) {
            assert_eq!(num(&m["param_norm"]), r.cmd.param_l1);
            assert_eq!(m["controller"], name);
        }
        let (first, last) = (
            num(&ctl[0]["param_norm"]),
            num(&ctl[ctl.len() - 1]["param_norm"]),
        );
        println!("{name}: param_norm {first:.4} → {last:.4}");
        assert!(
            (last - first).abs() > 1e-3 * first,
            "{name} did not adapt: {first} → {last}"
        );
        std::fs::remove_file(&p).ok();
    }
}
