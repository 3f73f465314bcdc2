//! The MCAP sink: it copies each record into a batch and hands batches to a writer thread
//! through a bounded channel, so that logging costs the control loop little.

use super::encode::{LogWriter, event_row};
use super::fields::EventRow;
use super::file::{self, LogFile};
use super::message::desired_path;
use super::scene::ArmDrawing;
use super::{BATCH, CHANNEL_CAPACITY, RAPIER2D_VERSION};
use crate::control::ControllerId;
use crate::scenario::{LINKS, Scenario};
use crate::sim::{Record, RunEvent, Sink, Summary};
use anyhow::{Context, anyhow, bail};
use mcap::records::Metadata;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// What the sink hands its writer thread.
pub(super) enum Msg<const N: usize> {
    /// Up to [`BATCH`] records, in order; the writer sends the emptied buffer back for reuse.
    Records(Vec<Record<N>>),
    /// An event, as it is logged.
    Event(EventRow),
    /// End the open chunk and hand the file's data to the operating system.
    Flush,
    /// The run's summary: the last message.
    Finish(Box<Summary>),
}

/// Everything the writer thread needs besides the messages.
pub(super) struct Setup {
    pub(super) drawing: ArmDrawing,
    pub(super) path_xy: Vec<[f64; 2]>,
    pub(super) metadata: Vec<Metadata>,
}

/// How a log is written.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LogOptions {
    /// Log control instant i when i is a multiple of this (events are never thinned).
    pub log_every: usize,
    /// End a chunk and hand it to the operating system at least every this many simulated
    /// seconds: a killed process loses at most this much of its log.
    pub flush_every_s: f64,
}

/// The shortest flush interval, in simulated s: 1 ms, the physics step of the paper scenario.
/// Flushing more often than the log has records is pointless, and an interval far below the
/// spacing of floating-point times (1e-300 s) would never move the next flush time.
pub const MIN_FLUSH_EVERY_S: f64 = 1e-3;

impl Default for LogOptions {
    fn default() -> Self {
        // One simulated second: at the measured speeds a fraction of a wall-clock second, and a
        // chunk big enough (100 control instants at 100 Hz) to compress well.
        Self {
            log_every: 1,
            flush_every_s: 1.0,
        }
    }
}

impl LogOptions {
    /// The defaults with one record in `log_every`.
    pub fn every(log_every: usize) -> Self {
        Self {
            log_every,
            ..Self::default()
        }
    }
}

/// A [`Sink`] that logs a run to an MCAP file through a background writer thread.
///
/// `record` copies the record into a batch; every [`BATCH`] records the batch goes to the writer
/// thread through a bounded channel, and its buffer comes back for reuse, so that logging neither
/// allocates nor wakes the writer at every control instant. A full channel blocks: nothing is lost.
pub struct McapSink<const N: usize = LINKS> {
    path: PathBuf,
    /// The partial file the log is written to until it is finalised.
    partial: PathBuf,
    tx: Option<SyncSender<Msg<N>>>,
    /// Emptied batch buffers coming back from the writer thread.
    spare: Option<Receiver<Vec<Record<N>>>>,
    batch: Vec<Record<N>>,
    thread: Option<JoinHandle<anyhow::Result<LogFile>>>,
    flush_every_s: f64,
    /// Simulated time of the next flush, in s.
    next_flush_s: f64,
    thinning: super::Thinning<N>,
}

impl<const N: usize> McapSink<N> {
    /// Start logging a run of `controller` on `scenario` (an arm of N links) to `path`, one record in
    /// `log_every`, with the default flush interval.
    pub fn create(
        path: &Path,
        scenario: &Scenario,
        controller: ControllerId,
        log_every: usize,
    ) -> anyhow::Result<Self> {
        Self::create_with(path, scenario, controller, LogOptions::every(log_every))
    }

    /// Start logging a run of `controller` on `scenario` to `path` (written to a partial file of its
    /// own, `path.<pid>.<n>.partial`, and renamed once finalised; see [`file`]).
    pub fn create_with(
        path: &Path,
        scenario: &Scenario,
        controller: ControllerId,
        opts: LogOptions,
    ) -> anyhow::Result<Self> {
        let log_every = opts.log_every;
        // The scenario the run builds from: with its `[randomize]` draws, which are listed.
        let drawn = scenario.drawn()?;
        let scenario = drawn.as_ref();
        let path_xy = desired_path(scenario);
        let meta = |name: &str, kv: &[(&str, String)]| Metadata {
            name: name.into(),
            metadata: kv.iter().map(|(k, v)| (k.to_string(), v.clone())).collect(),
        };
        let drawing = ArmDrawing::of(scenario);
        let mut metadata = vec![
            meta("scenario", &[("toml", scenario.to_toml())]),
            meta(
                "versions",
                &[
                    ("armlab", env!("CARGO_PKG_VERSION").into()),
                    ("rapier2d-f64", RAPIER2D_VERSION.into()),
                    ("mcap", mcap::VERSION.into()),
                ],
            ),
            meta("seed", &[("seed", scenario.seed.to_string())]),
            meta(
                "run",
                &[
                    ("scenario", scenario.name.clone()),
                    ("controller", controller.name().into()),
                    ("log_every", log_every.to_string()),
                    (
                        "control_period_s",
                        scenario.timing.control_period_s.to_string(),
                    ),
                ],
            ),
        ];
        if drawing.has_hidden() {
            // The hidden states' topic and what it holds (structural arms only, so that a rigid
            // arm's log is what it was).
            metadata.push(meta("hidden", &drawing.metadata()));
        }
        if !scenario.drawn_values().is_empty() {
            let draws: Vec<(&str, String)> = scenario
                .drawn_values()
                .iter()
                .map(|(k, v)| (k.as_str(), v.to_string()))
                .collect();
            metadata.push(meta("randomize", &draws));
        }
        let setup = Setup {
            drawing,
            path_xy,
            metadata,
        };
        Self::open(path, setup, opts)
    }

    fn open(path: &Path, setup: Setup, opts: LogOptions) -> anyhow::Result<Self> {
        if opts.log_every == 0 {
            bail!("log_every must be at least 1");
        }
        if !(opts.flush_every_s >= MIN_FLUSH_EVERY_S) {
            bail!(
                "flush_every_s must be at least {MIN_FLUSH_EVERY_S} s, got {}",
                opts.flush_every_s
            );
        }
        // The log is renamed over its final name: never over a device, a pipe or a folder.
        if path.exists() && !path.is_file() {
            bail!(
                "{}: not a regular file; a log can only replace a file",
                path.display()
            );
        }
        let file = LogFile::create(path).with_context(|| {
            format!(
                "cannot create a partial file for {} beside it",
                path.display()
            )
        })?;
        let partial = file.temp_path().to_path_buf();
        let out = match LogWriter::new(file, &setup) {
            Ok(out) => out,
            Err(e) => {
                file::discard(&partial);
                return Err(e.context(format!("cannot start the MCAP log {}", path.display())));
            }
        };
        let slots = CHANNEL_CAPACITY / BATCH;
        let (tx, rx) = sync_channel::<Msg<N>>(slots);
        // Room for every buffer in circulation, so that returning one never blocks.
        let (spare_tx, spare) = sync_channel::<Vec<Record<N>>>(slots + 2);
        let thread = std::thread::Builder::new()
            .name("mcap-writer".into())
            .spawn(move || out.run(rx, spare_tx))
            .context("cannot start the MCAP writer thread")?;
        Ok(Self {
            path: path.to_path_buf(),
            partial,
            tx: Some(tx),
            spare: Some(spare),
            batch: Vec::with_capacity(BATCH),
            thread: Some(thread),
            flush_every_s: opts.flush_every_s,
            next_flush_s: opts.flush_every_s,
            thinning: super::Thinning::new(opts.log_every),
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// The partial file the log is written to until it is finalised and renamed to [`path`].
    ///
    /// [`path`]: Self::path
    pub fn partial_path(&self) -> &Path {
        &self.partial
    }

    fn send_closed(&self) -> anyhow::Result<()> {
        bail!("MCAP log {}: already closed", self.path.display())
    }

    /// Send to the writer thread; if it has stopped, collect its error.
    fn send(&mut self, msg: Msg<N>) -> anyhow::Result<()> {
        let Some(tx) = &self.tx else {
            return self.send_closed();
        };
        if tx.send(msg).is_ok() {
            return Ok(());
        }
        // The receiver is gone: the writer thread stopped on an error. Nothing more can be sent.
        self.tx = None;
        Err(self
            .close()
            .err()
            .unwrap_or_else(|| anyhow!("the MCAP writer thread stopped")))
    }

    /// Hand the records batched so far to the writer thread.
    fn flush_batch(&mut self) -> anyhow::Result<()> {
        if self.batch.is_empty() {
            return Ok(());
        }
        let next = self
            .spare
            .as_ref()
            .and_then(|r| r.try_recv().ok())
            .unwrap_or_else(|| Vec::with_capacity(BATCH));
        let full = std::mem::replace(&mut self.batch, next);
        self.send(Msg::Records(full))
    }

    /// Hand over the last records, close the channel and wait for the writer thread, which
    /// finalises the file; then commit it under its final name (or discard it on an error).
    fn close(&mut self) -> anyhow::Result<()> {
        let flushed = if self.tx.is_some() {
            self.flush_batch()
        } else {
            Ok(())
        };
        self.tx = None;
        let Some(thread) = self.thread.take() else {
            return flushed;
        };
        let written = thread
            .join()
            .map_err(|_| anyhow!("the MCAP writer thread panicked"))
            .and_then(|r| r);
        // The record buffers are not needed any more: a closed sink that is kept (a sweep keeps
        // every case's until the end) must not hold on to them.
        self.batch = Vec::new();
        self.spare = None;
        let result = match (written, flushed) {
            (Ok(file), Ok(())) => file
                .commit(&self.path)
                .map_err(|e| anyhow!("cannot finish {}: {e}", self.path.display())),
            (Ok(_), Err(e)) | (Err(e), _) => {
                Err(e.context(format!("cannot write the log {}", self.path.display())))
            }
        };
        if result.is_err() {
            file::discard(&self.partial);
        }
        result
    }
}

impl<const N: usize> Sink<N> for McapSink<N> {
    #[inline]
    fn record(&mut self, rec: &Record<N>) -> anyhow::Result<()> {
        if self.tx.is_none() {
            return self.send_closed();
        }
        if !self.thinning.keep(rec) {
            return Ok(());
        }
        self.batch.push(*rec);
        if rec.t_s >= self.next_flush_s {
            // By simulated time, so that the chunks, hence the bytes, are the same every run.
            while self.next_flush_s <= rec.t_s {
                self.next_flush_s += self.flush_every_s;
            }
            self.flush_batch()?;
            return self.send(Msg::Flush);
        }
        if self.batch.len() >= BATCH {
            self.flush_batch()
        } else {
            Ok(())
        }
    }

    fn event(&mut self, t_s: f64, event: &RunEvent) -> anyhow::Result<()> {
        // The state a run diverged in is always logged, even when thinning skipped it.
        if let Some(rec) = self.thinning.before(event) {
            self.batch.push(rec);
        }
        // Records before the event go first, so that the file keeps the run's order.
        self.flush_batch()?;
        self.send(Msg::Event(event_row(t_s, event)))
    }

    fn finish(&mut self, summary: &Summary) -> anyhow::Result<()> {
        if self.tx.is_none() && self.thread.is_none() {
            return Ok(());
        }
        self.flush_batch()?;
        self.send(Msg::Finish(Box::new(summary.clone())))?;
        self.close()
    }
}

impl<const N: usize> Drop for McapSink<N> {
    /// Finalise the file (summary section and index) if `finish` was never called.
    fn drop(&mut self) {
        if let Err(e) = self.close() {
            eprintln!("warning: {e:#}");
        }
    }
}
