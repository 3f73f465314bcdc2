//! A user's controller logs named signals of its own (`Command::with_signal`): they reach the
//! MCAP log on `/controller` (`extra_names`, `extra`) and read back bit for bit, `armlab plot`
//! draws them, and a bad name ends the run with a clear message.

mod common;

use armlab::control::{Command, ControllerId, Learning, Sensed};
use armlab::experiment::run_scenario;
use armlab::log::{McapSink, read_topic, topics};
use armlab::registry::{ControllerSpec, ct};
use armlab::sim::Recorder;
use armlab::trajectory::Desired;

/// Computed torque (the built-in, built through its spec) that also reports the instant's
/// number, ‖Ẋ_d‖ in m/s, and the first joint's angle in degrees: a user's controller with
/// signals of its own.
struct Watcher {
    inner: armlab::registry::Built<2>,
    instant: u32,
    bad_name: bool,
}

impl armlab::control::Controller<2> for Watcher {
    fn control(&mut self, s: &Sensed<2>, d: &Desired<2>) -> Command<2> {
        let cmd = self.inner.control(s, d);
        self.instant += 1;
        let cmd = cmd
            .with_signal("instant", f64::from(self.instant))
            .with_signal("speed_des_mps", d.xd.norm())
            .with_signal("q1_deg", s.q[0].to_degrees());
        if self.bad_name && self.instant == 50 {
            cmd.with_signal("not a name", 1.0)
        } else {
            cmd
        }
    }

    fn learning(&mut self) -> Option<&mut dyn Learning> {
        self.inner.learning()
    }
}

/// The watcher's spec; `bad_name` makes it set an invalid signal name at its 50th instant.
fn watcher(bad_name: bool) -> ControllerSpec {
    ControllerSpec::new("watcher", "ct with signals of its own", move |sc| {
        Ok(Box::new(Watcher {
            inner: ct::ct().build::<2>(sc)?,
            instant: 0,
            bad_name,
        }))
    })
}

#[test]
fn a_user_controllers_extra_signals_reach_the_log_and_read_back_equal() {
    let sc = common::short_paper();
    let path = common::tmp_dir("extra").join("watcher.mcap");
    let mut rec = Recorder::<2>::default();
    let mut sink = McapSink::<2>::create(&path, &sc, ControllerId::new("watcher"), 1).unwrap();
    run_scenario(&sc, &watcher(false), &mut [&mut rec, &mut sink], None).unwrap();
    let ctl = read_topic(&path, topics::CONTROLLER).unwrap();
    assert_eq!(ctl.len(), rec.records.len());
    assert_eq!(ctl.len(), 200, "2 s at a 10 ms control period");
    for (k, (m, r)) in ctl.iter().zip(&rec.records).enumerate() {
        assert_eq!(
            m["extra_names"],
            serde_json::json!(["instant", "speed_des_mps", "q1_deg"])
        );
        let got: Vec<f64> = m["extra"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect();
        let want = r.cmd.extra.values();
        assert_eq!(got.len(), 3);
        for (g, w) in got.iter().zip(want) {
            assert_eq!(g.to_bits(), w.to_bits(), "instant {k}: {g} vs {w}");
        }
        // The values are the controller's: its count, and the desired speed of the record.
        assert_eq!(got[0], (k + 1) as f64);
        assert_eq!(got[1], r.desired.xd.norm());
    }
    // The built-in's own messages carry none.
    let plain = common::tmp_dir("extra-plain").join("ct.mcap");
    let mut sink = McapSink::<2>::create(&plain, &sc, ControllerId::new("ct"), 1).unwrap();
    run_scenario(&sc, common::spec("ct"), &mut [&mut sink], None).unwrap();
    let ctl = read_topic(&plain, topics::CONTROLLER).unwrap();
    assert!(
        ctl.iter()
            .all(|m| m["extra_names"] == serde_json::json!([]))
    );
    assert!(ctl.iter().all(|m| m["extra"] == serde_json::json!([])));
    // `armlab plot` draws one line per signal, labelled with its name; the plain log has no such
    // panel.
    let svg = path.with_extension("svg");
    armlab::plot::plot_log(&path, &svg).unwrap();
    let text = std::fs::read_to_string(&svg).unwrap();
    for name in ["instant", "speed_des_mps", "q1_deg"] {
        assert!(
            text.contains(&format!("extra: {name}")),
            "no line for {name}"
        );
    }
    assert!(text.contains("extra signals"));
    let plain_svg = plain.with_extension("svg");
    armlab::plot::plot_log(&plain, &plain_svg).unwrap();
    assert!(
        !std::fs::read_to_string(&plain_svg)
            .unwrap()
            .contains("extra signals")
    );
}

#[test]
fn a_bad_extra_signal_name_ends_the_run_with_a_message_naming_it() {
    let sc = common::short_paper();
    let mut rec = Recorder::<2>::default();
    let out = run_scenario(&sc, &watcher(true), &mut [&mut rec], None).unwrap();
    assert!(out.summary.diverged);
    assert_eq!(
        rec.records.len(),
        50,
        "the run stops at the instant of the bad name"
    );
    let why = format!("{:?}", rec.events.last().unwrap().1);
    assert!(why.contains("not a name"), "{why}");
}

#[test]
fn a_ninth_signal_is_refused_and_the_eight_kept() {
    use armlab::control::{MAX_SIGNALS, Signals};
    const NAMES: [&str; 9] = ["a", "b", "c", "d", "e", "f", "g", "h", "i"];
    let mut s = Signals::NONE;
    for (k, n) in NAMES.iter().enumerate() {
        s.set(n, k as f64);
    }
    assert_eq!(s.len(), MAX_SIGNALS);
    assert_eq!(s.get("h"), Some(7.0));
    assert_eq!(s.get("i"), None);
    assert!(s.problem().unwrap().contains("`i` is one too many"));
    // Setting a name again replaces its value, and is no new signal.
    s.set("a", 10.0);
    assert_eq!((s.len(), s.get("a")), (MAX_SIGNALS, Some(10.0)));
}
