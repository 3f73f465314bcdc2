//! The sink that serves a run live: it encodes the run, paces it and hands every message to the
//! server.

use super::LiveServer;
use crate::log::fields::EventRow;
use crate::log::message::{Encoder, channel, desired_path, event_row, nanos};
use crate::log::scene::ArmDrawing;
use crate::scenario::Scenario;
use crate::sim::{Record, RunEvent, Sink, Summary};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// The slowest live speed but 0: 1/1000 of real time (a 20 s run then takes 5.6 hours).
pub const MIN_SPEED: f64 = 1e-3;

/// Real-time pacing: control instant t is handed on no sooner than t / speed after the first.
struct Pacing {
    /// Simulated seconds per wall-clock second; 0 for as fast as possible.
    speed: f64,
    start: Option<(Instant, f64)>,
}

impl Pacing {
    /// Sleep until instant `t_s` is due, or until `stop` is set.
    fn wait(&mut self, t_s: f64, stop: Option<&AtomicBool>) {
        if self.speed <= 0.0 {
            return;
        }
        let (wall0, t0) = *self.start.get_or_insert((Instant::now(), t_s));
        // `speed` ≥ MIN_SPEED keeps the delay finite; a delay past what an Instant can hold
        // waits until `stop`.
        let delay = Duration::try_from_secs_f64(((t_s - t0) / self.speed).max(0.0))
            .unwrap_or(Duration::MAX);
        let due = wall0.checked_add(delay);
        loop {
            let now = Instant::now();
            if due.is_some_and(|d| now >= d) || stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
                return;
            }
            let left = due.map_or(Duration::MAX, |d| d - now);
            std::thread::sleep(left.min(Duration::from_millis(50)));
        }
    }
}

/// A [`Sink`] that serves a run live: every message the MCAP file of the same run holds (one
/// control instant in `log_every`, the diverged one always), paced to `speed` × real time.
pub struct LiveSink<'a, const N: usize = 2> {
    server: &'a LiveServer,
    encoder: Encoder<N>,
    /// The `/scene` message, until it is sent with the run's first message.
    scene: Option<Vec<u8>>,
    pacing: Pacing,
    stop: Option<&'a AtomicBool>,
    thinning: crate::log::Thinning<N>,
}

impl<'a, const N: usize> LiveSink<'a, N> {
    /// Serve a run of `scenario` on `server`, at `speed` × real time (0: as fast as possible),
    /// one control instant in `log_every`; pacing stops waiting once `stop` is set. The `/scene`
    /// message goes out with the run's first message.
    pub fn new(
        server: &'a LiveServer,
        scenario: &Scenario,
        speed: f64,
        log_every: usize,
        stop: Option<&'a AtomicBool>,
    ) -> anyhow::Result<Self> {
        anyhow::ensure!(log_every >= 1, "log_every must be at least 1");
        anyhow::ensure!(
            speed == 0.0 || (speed.is_finite() && speed >= MIN_SPEED),
            "the live speed must be 0 (as fast as possible) or a finite number ≥ {MIN_SPEED}, not {speed}"
        );
        let mut encoder = Encoder::new(&ArmDrawing::of(scenario));
        let scene = encoder.scene(&desired_path(scenario))?.to_vec();
        Ok(Self {
            server,
            encoder,
            scene: Some(scene),
            pacing: Pacing { speed, start: None },
            stop,
            thinning: crate::log::Thinning::new(log_every),
        })
    }

    /// The scene, at t = 0 on the run's clock, before anything else (as in the file).
    fn publish_scene(&mut self) {
        if let Some(scene) = self.scene.take() {
            self.server.publish_time(0);
            self.server.publish(channel::SCENE, 0, &scene);
        }
    }

    fn publish_record(&mut self, r: &Record<N>) -> anyhow::Result<()> {
        self.publish_scene();
        let ns = nanos(r.t_s);
        let server = self.server;
        server.publish_time(ns);
        self.encoder.record(r, |c, data| {
            server.publish(c, ns, data);
            Ok(())
        })
    }

    fn publish_event(&mut self, row: &EventRow) {
        self.publish_scene();
        let data = self.encoder.event(row);
        self.server.publish(channel::EVENTS, nanos(row.t), data);
    }
}

impl<const N: usize> Sink<N> for LiveSink<'_, N> {
    fn record(&mut self, rec: &Record<N>) -> anyhow::Result<()> {
        self.pacing.wait(rec.t_s, self.stop);
        if !self.thinning.keep(rec) {
            return Ok(());
        }
        self.publish_record(rec)
    }

    fn event(&mut self, t_s: f64, event: &RunEvent) -> anyhow::Result<()> {
        // As in the file: the state a run diverged in is always sent.
        if let Some(rec) = self.thinning.before(event) {
            self.publish_record(&rec)?;
        }
        self.publish_event(&event_row(t_s, event));
        Ok(())
    }

    fn finish(&mut self, _: &Summary) -> anyhow::Result<()> {
        self.publish_scene();
        Ok(())
    }
}
