//! MCAP run logs: a [`Sink`] that writes every control instant to an MCAP file, and readers for it.
//!
//! The file holds JSON messages (`jsonschema` schemas, zstd chunks) that Foxglove opens as is:
//!
//! | topic | schema | fields |
//! | --- | --- | --- |
//! | `/arm/joint_state` | `armlab.JointState` | `t`, `q`, `qd`, `tau` (the torque applied from `t` to the next instant) |
//! | `/arm/cartesian` | `armlab.Cartesian` | `t`, `x`, `xd`, `x_des`, `xd_des`, `xdd_des`, `e`, `e_norm` |
//! | `/controller` | `armlab.Controller` | `t`, `scheme`, `v`, `phi`, `u`, `f`, `tau_cmd`, `singular` |
//! | `/events` | `armlab.Event` | `t`, `kind`, `detail` |
//! | `/tf` | `foxglove.FrameTransforms` | `world` → `link1` → `link2` → `ee` at every logged instant |
//! | `/scene` | `foxglove.SceneUpdate` | once at t = 0: the links (locked to their frames) and the desired path |
//!
//! Units are SI, `t` is in s and vectors are JSON arrays (a non-finite number is `null`). Message
//! log and publish times are round(t · 10⁹) ns. Metadata records: `scenario` (`toml`), `versions`,
//! `seed`, `run` (`scheme`, `log_every`) and, at the end, `summary` (the [`Summary`] fields as text,
//! without the wall-clock ones). The same scenario and seed give a byte-identical file.
//!
//! With `log_every` = k, control instant i is logged when i is a multiple of k; events are never
//! thinned. A sink dropped without `finish` (an error or a panic) still finalises its file, summary
//! section and index included, with an `incomplete` metadata record in place of `summary`.
//!
//! The sink only copies each record into a batch handed to a writer thread through a bounded
//! channel; the writer thread encodes, compresses and writes, so logging costs the control loop
//! little (see [`McapSink`]).

use crate::control::Scheme;
use crate::metrics::Summary;
use crate::model::Arm;
use crate::scenario::{LINKS, Scenario};
use crate::sim::{Record, Sink};
use anyhow::{Context, anyhow, bail};
use mcap::records::{MessageHeader, Metadata};
use mcap::{Compression, WriteOptions, Writer};
use serde::Serialize;
use serde_json::ser::{CompactFormatter, Formatter};
use serde_json::{Value, json};
use std::collections::BTreeMap;
use std::fmt;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

/// The rapier2d-f64 version this crate is built against (checked against Cargo.lock by a test).
pub const RAPIER2D_VERSION: &str = "0.36.1";

/// Records the sink hands its writer thread at a time.
pub const BATCH: usize = 64;

/// Records in flight between the sink and its writer thread before `record` blocks.
pub const CHANNEL_CAPACITY: usize = 4096;

/// Points of the desired path drawn on `/scene`.
pub const PATH_POINTS: usize = 400;

/// Topic names.
pub mod topics {
    /// Joint angles, rates and applied torques.
    pub const JOINT_STATE: &str = "/arm/joint_state";
    /// Task-space state, desired state and error.
    pub const CARTESIAN: &str = "/arm/cartesian";
    /// The controller's signals.
    pub const CONTROLLER: &str = "/controller";
    /// Run events, warnings and the end of the run.
    pub const EVENTS: &str = "/events";
    /// Link frames, as `foxglove.FrameTransforms`.
    pub const TF: &str = "/tf";
    /// The arm and the desired path, as `foxglove.SceneUpdate`.
    pub const SCENE: &str = "/scene";
    /// Every topic, in channel order.
    pub const ALL: [&str; 6] = [JOINT_STATE, CARTESIAN, CONTROLLER, EVENTS, TF, SCENE];
}

// Channel indices, in `topics::ALL` order.
const JOINT_STATE: usize = 0;
const CARTESIAN: usize = 1;
const CONTROLLER: usize = 2;
const EVENTS: usize = 3;
const TF: usize = 4;
const SCENE: usize = 5;

/// Summary fields left out of the `summary` metadata record because they vary from run to run.
pub const WALL_CLOCK_FIELDS: [&str; 2] = ["wall_s", "steps_per_s"];

/// The `summary` metadata record of a run: every [`Summary`] field but [`WALL_CLOCK_FIELDS`], as
/// text (numbers in round-trip form, `null` for none or not-a-number).
pub fn summary_metadata(summary: &Summary) -> BTreeMap<String, String> {
    let Ok(Value::Object(map)) = serde_json::to_value(summary) else {
        unreachable!("a Summary serialises to a JSON object")
    };
    map.into_iter()
        .filter(|(k, _)| !WALL_CLOCK_FIELDS.contains(&k.as_str()))
        .map(|(k, v)| {
            let s = match v {
                Value::String(s) => s,
                other => other.to_string(),
            };
            (k, s)
        })
        .collect()
}

/// What the sink hands its writer thread.
enum Msg<const N: usize> {
    /// Up to [`BATCH`] records, in order; the writer sends the emptied buffer back for reuse.
    Records(Vec<Record<N>>),
    Event {
        t_s: f64,
        kind: String,
        detail: String,
    },
    Finish(Box<Summary>),
}

/// Everything the writer thread needs besides the messages.
struct Setup<const N: usize> {
    arm: Arm<N>,
    scheme: String,
    path_xy: Vec<[f64; 2]>,
    metadata: Vec<Metadata>,
}

/// A [`Sink`] that logs a run to an MCAP file through a background writer thread.
///
/// `record` copies the record into a batch; every [`BATCH`] records the batch goes to the writer
/// thread through a bounded channel, and its buffer comes back for reuse, so that logging neither
/// allocates nor wakes the writer at every control instant. A full channel blocks: nothing is lost.
pub struct McapSink<const N: usize = LINKS> {
    path: PathBuf,
    tx: Option<SyncSender<Msg<N>>>,
    /// Emptied batch buffers coming back from the writer thread.
    spare: Receiver<Vec<Record<N>>>,
    batch: Vec<Record<N>>,
    thread: Option<JoinHandle<anyhow::Result<()>>>,
    log_every: usize,
    /// The last record that thinning skipped, kept in case the run diverges on it.
    skipped: Option<Record<N>>,
    k: usize,
}

impl McapSink<LINKS> {
    /// Create `path` and start logging a run of `scheme` on `scenario`, one record in `log_every`.
    pub fn create(
        path: &Path,
        scenario: &Scenario,
        scheme: Scheme,
        log_every: usize,
    ) -> anyhow::Result<Self> {
        let traj = scenario.trajectory();
        let duration = scenario.timing.duration_s;
        let path_xy = (0..PATH_POINTS)
            .map(|i| {
                let x = traj
                    .sample(duration * i as f64 / (PATH_POINTS - 1) as f64)
                    .x;
                [x[0], x[1]]
            })
            .collect();
        let meta = |name: &str, kv: &[(&str, String)]| Metadata {
            name: name.into(),
            metadata: kv.iter().map(|(k, v)| (k.to_string(), v.clone())).collect(),
        };
        let metadata = vec![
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
                    ("scheme", scheme.name().into()),
                    ("log_every", log_every.to_string()),
                    (
                        "control_period_s",
                        scenario.timing.control_period_s.to_string(),
                    ),
                ],
            ),
        ];
        let setup = Setup {
            arm: scenario.true_arm(),
            scheme: scheme.name().into(),
            path_xy,
            metadata,
        };
        Self::open(path, setup, log_every)
    }
}

impl<const N: usize> McapSink<N> {
    fn open(path: &Path, setup: Setup<N>, log_every: usize) -> anyhow::Result<Self> {
        if log_every == 0 {
            bail!("log_every must be at least 1");
        }
        let file =
            File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
        let out = LogWriter::new(BufWriter::with_capacity(1 << 16, file), &setup)
            .with_context(|| format!("cannot start the MCAP log {}", path.display()))?;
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
            tx: Some(tx),
            spare,
            batch: Vec::with_capacity(BATCH),
            thread: Some(thread),
            log_every,
            skipped: None,
            k: 0,
        })
    }

    /// The file being written.
    pub fn path(&self) -> &Path {
        &self.path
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
            .try_recv()
            .unwrap_or_else(|_| Vec::with_capacity(BATCH));
        let full = std::mem::replace(&mut self.batch, next);
        self.send(Msg::Records(full))
    }

    /// Hand over the last records, close the channel and wait for the writer thread, which
    /// finalises the file.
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
        let result = thread
            .join()
            .map_err(|_| anyhow!("the MCAP writer thread panicked"))
            .and_then(|r| r)
            .and(flushed);
        result.with_context(|| format!("MCAP log {}", self.path.display()))
    }
}

impl<const N: usize> Sink<N> for McapSink<N> {
    #[inline]
    fn record(&mut self, rec: &Record<N>) -> anyhow::Result<()> {
        let k = self.k;
        self.k += 1;
        if self.tx.is_none() {
            return self.send_closed();
        }
        if !k.is_multiple_of(self.log_every) {
            self.skipped = Some(*rec);
            return Ok(());
        }
        self.skipped = None;
        self.batch.push(*rec);
        if self.batch.len() >= BATCH {
            self.flush_batch()
        } else {
            Ok(())
        }
    }

    fn event(&mut self, t_s: f64, kind: &str, detail: &str) -> anyhow::Result<()> {
        // The state a run diverged in is always logged, even when thinning skipped it.
        if kind == "diverged"
            && let Some(rec) = self.skipped.take()
        {
            self.batch.push(rec);
        }
        // Records before the event go first, so that the file keeps the run's order.
        self.flush_batch()?;
        self.send(Msg::Event {
            t_s,
            kind: kind.into(),
            detail: detail.into(),
        })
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

// ---------------------------------------------------------------------------------------------
// Writer thread

/// Nanoseconds of a time in s, as MCAP log times.
fn nanos(t_s: f64) -> u64 {
    let ns = (t_s * 1e9).round();
    if ns.is_finite() && ns > 0.0 {
        ns as u64
    } else {
        0
    }
}

/// A JSON text being built by hand, for the per-record messages (serde's field-by-field calls
/// cost more than the writing): numbers in serde_json's shortest round-trip form, non-finite
/// numbers as `null`, as serde_json writes them.
struct Json<'a>(&'a mut Vec<u8>);

impl Json<'_> {
    #[inline]
    fn raw(&mut self, s: &str) -> &mut Self {
        self.0.extend_from_slice(s.as_bytes());
        self
    }

    #[inline]
    fn num(&mut self, x: f64) -> &mut Self {
        if x.is_finite() {
            // Writing to a Vec cannot fail.
            let _ = CompactFormatter.write_f64(self.0, x);
        } else {
            self.0.extend_from_slice(b"null");
        }
        self
    }

    #[inline]
    fn int(&mut self, x: u64) -> &mut Self {
        let _ = CompactFormatter.write_u64(self.0, x);
        self
    }

    #[inline]
    fn vec(&mut self, v: &[f64]) -> &mut Self {
        self.0.push(b'[');
        for (i, x) in v.iter().enumerate() {
            if i > 0 {
                self.0.push(b',');
            }
            self.num(*x);
        }
        self.0.push(b']');
        self
    }
}

#[derive(Serialize)]
struct EventMsg<'a> {
    t: f64,
    kind: &'a str,
    detail: &'a str,
}

/// `world`, `link1` … `linkN`, `ee`.
fn frame_names(n: usize) -> Vec<String> {
    let mut frames = vec!["world".to_string()];
    frames.extend((1..=n).map(|i| format!("link{i}")));
    frames.push("ee".into());
    frames
}

/// The MCAP writer and the per-channel state, owned by the writer thread.
struct LogWriter<const N: usize> {
    mcap: Writer<BufWriter<File>>,
    channel: [u16; 6],
    sequence: [u32; 6],
    buf: Vec<u8>,
    /// The scheme name as a JSON string.
    scheme_json: String,
    /// The constant middle of transform i on `/tf`, from the end of its timestamp to its
    /// rotation's `"z":` (frames `world`, `link1` … `linkN`, `ee`).
    tf_mid: Vec<String>,
    lengths: [f64; N],
}

impl<const N: usize> LogWriter<N> {
    fn new(out: BufWriter<File>, setup: &Setup<N>) -> anyhow::Result<Self> {
        let options = WriteOptions::new()
            .compression(Some(Compression::Zstd))
            // Level 1: on these logs (mostly float digits) it is both faster and smaller than
            // zstd's default level 3.
            .compression_level(1)
            // Compress on this thread only: no extra threads, and the output does not depend on
            // the machine's core count.
            .compression_threads(0)
            .library(format!(
                "armlab/{} {}",
                env!("CARGO_PKG_VERSION"),
                mcap::LIBRARY_IDENTIFIER
            ));
        let mut mcap = options.create(out)?;
        // Metadata first: each one closes the open chunk, and here there is none yet.
        for m in &setup.metadata {
            mcap.write_metadata(m)?;
        }
        let schemas: [(&str, Value); 6] = [
            ("armlab.JointState", joint_state_schema()),
            ("armlab.Cartesian", cartesian_schema()),
            ("armlab.Controller", controller_schema()),
            ("armlab.Event", event_schema()),
            ("foxglove.FrameTransforms", frame_transforms_schema()),
            ("foxglove.SceneUpdate", scene_update_schema()),
        ];
        let mut channel = [0u16; 6];
        for (i, (name, schema)) in schemas.iter().enumerate() {
            let data = serde_json::to_vec(schema)?;
            let schema_id = mcap.add_schema(name, "jsonschema", &data)?;
            channel[i] = mcap.add_channel(schema_id, topics::ALL[i], "json", &BTreeMap::new())?;
        }
        let lengths: [f64; N] = std::array::from_fn(|i| setup.arm.links[i].length_m);
        let frames = frame_names(N);
        let tf_mid = (0..=N)
            .map(|i| {
                // Frame i + 1 sits at the end of link i (the world's child at the origin).
                let x = if i == 0 { 0.0 } else { lengths[i - 1] };
                let mut s = String::from("},\"parent_frame_id\":");
                s += &serde_json::to_string(&frames[i])?;
                s += ",\"child_frame_id\":";
                s += &serde_json::to_string(&frames[i + 1])?;
                s += ",\"translation\":{\"x\":";
                s += &serde_json::to_string(&x)?;
                s += ",\"y\":0.0,\"z\":0.0},\"rotation\":{\"x\":0.0,\"y\":0.0,\"z\":";
                Ok(s)
            })
            .collect::<anyhow::Result<_>>()?;
        let mut w = Self {
            mcap,
            channel,
            sequence: [0; 6],
            buf: Vec::with_capacity(4096),
            scheme_json: serde_json::to_string(&setup.scheme)?,
            tf_mid,
            lengths,
        };
        let scene = w.scene(&setup.path_xy);
        w.buf.clear();
        serde_json::to_writer(&mut w.buf, &scene)?;
        w.put(SCENE, 0)?;
        Ok(w)
    }

    /// Write `self.buf` as the next message of channel `c`.
    fn put(&mut self, c: usize, ns: u64) -> anyhow::Result<()> {
        let header = MessageHeader {
            channel_id: self.channel[c],
            sequence: self.sequence[c],
            log_time: ns,
            publish_time: ns,
        };
        self.sequence[c] += 1;
        self.mcap.write_to_known_channel(&header, &self.buf)?;
        Ok(())
    }

    /// Encode `msg` into `self.buf` and write it to channel `c`.
    fn put_json<T: Serialize>(&mut self, c: usize, ns: u64, msg: &T) -> anyhow::Result<()> {
        self.buf.clear();
        serde_json::to_writer(&mut self.buf, msg)?;
        self.put(c, ns)
    }

    fn record(&mut self, r: &Record<N>) -> anyhow::Result<()> {
        let ns = nanos(r.t_s);
        self.buf.clear();
        Json(&mut self.buf)
            .raw("{\"t\":")
            .num(r.t_s)
            .raw(",\"q\":")
            .vec(r.q.as_slice())
            .raw(",\"qd\":")
            .vec(r.qd.as_slice())
            .raw(",\"tau\":")
            .vec(r.tau_applied.as_slice())
            .raw("}");
        self.put(JOINT_STATE, ns)?;

        self.buf.clear();
        Json(&mut self.buf)
            .raw("{\"t\":")
            .num(r.t_s)
            .raw(",\"x\":")
            .vec(r.x.as_slice())
            .raw(",\"xd\":")
            .vec(r.xd.as_slice())
            .raw(",\"x_des\":")
            .vec(r.desired.x.as_slice())
            .raw(",\"xd_des\":")
            .vec(r.desired.xd.as_slice())
            .raw(",\"xdd_des\":")
            .vec(r.desired.xdd.as_slice())
            .raw(",\"e\":")
            .vec(r.e.as_slice())
            .raw(",\"e_norm\":")
            .num(r.e_norm)
            .raw("}");
        self.put(CARTESIAN, ns)?;

        self.buf.clear();
        Json(&mut self.buf)
            .raw("{\"t\":")
            .num(r.t_s)
            .raw(",\"scheme\":")
            .raw(&self.scheme_json)
            .raw(",\"v\":")
            .vec(r.cmd.v.as_slice())
            .raw(",\"phi\":")
            .vec(r.cmd.phi.as_slice())
            .raw(",\"u\":")
            .vec(r.cmd.u.as_slice())
            .raw(",\"f\":")
            .vec(r.cmd.f.as_slice())
            .raw(",\"tau_cmd\":")
            .vec(r.cmd.tau.as_slice())
            .raw(if r.cmd.singular {
                ",\"singular\":true}"
            } else {
                ",\"singular\":false}"
            });
        self.put(CONTROLLER, ns)?;

        // The frame chain: joint i turns by q_i about z; the end effector has no joint.
        self.buf.clear();
        let mut j = Json(&mut self.buf);
        j.raw("{\"transforms\":[");
        for (i, mid) in self.tf_mid.iter().enumerate() {
            let (sin, cos) = (0.5 * if i < N { r.q[i] } else { 0.0 }).sin_cos();
            j.raw(if i == 0 {
                "{\"timestamp\":{\"sec\":"
            } else {
                ",{\"timestamp\":{\"sec\":"
            })
            .int(ns / 1_000_000_000)
            .raw(",\"nsec\":")
            .int(ns % 1_000_000_000)
            .raw(mid)
            .num(sin)
            .raw(",\"w\":")
            .num(cos)
            .raw("}}");
        }
        j.raw("]}");
        self.put(TF, ns)
    }

    /// The arm and the desired path, written once at t = 0.
    fn scene(&self, path_xy: &[[f64; 2]]) -> Value {
        let zero_pose = json!({"position": {"x": 0.0, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}});
        let pose_at = |x: f64| json!({"position": {"x": x, "y": 0.0, "z": 0.0}, "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}});
        let entity =
            |frame: &str, id: &str, cubes: Vec<Value>, spheres: Vec<Value>, lines: Vec<Value>| {
                json!({
                    "timestamp": {"sec": 0, "nsec": 0},
                    "frame_id": frame,
                    "id": id,
                    "lifetime": {"sec": 0, "nsec": 0},
                    "frame_locked": true,
                    "metadata": [],
                    "arrows": [],
                    "cubes": cubes,
                    "spheres": spheres,
                    "cylinders": [],
                    "lines": lines,
                    "triangles": [],
                    "texts": [],
                    "models": [],
                })
            };
        let link_color = json!({"r": 0.27, "g": 0.51, "b": 0.71, "a": 1.0});
        let joint_color = json!({"r": 0.2, "g": 0.2, "b": 0.2, "a": 1.0});
        let mut entities = Vec::new();
        for i in 0..N {
            let l = self.lengths[i];
            let cube = json!({"pose": pose_at(0.5 * l), "size": {"x": l, "y": 0.04, "z": 0.04}, "color": link_color});
            let joint = json!({"pose": zero_pose, "size": {"x": 0.08, "y": 0.08, "z": 0.08}, "color": joint_color});
            let name = format!("link{}", i + 1);
            entities.push(entity(&name, &name, vec![cube], vec![joint], vec![]));
        }
        let ee = json!({"pose": zero_pose, "size": {"x": 0.06, "y": 0.06, "z": 0.06}, "color": {"r": 0.85, "g": 0.2, "b": 0.2, "a": 1.0}});
        entities.push(entity("ee", "ee", vec![], vec![ee], vec![]));
        let points: Vec<Value> = path_xy
            .iter()
            .map(|p| json!({"x": p[0], "y": p[1], "z": 0.0}))
            .collect();
        let line = json!({
            "type": 0,
            "pose": zero_pose,
            "thickness": 0.01,
            "scale_invariant": false,
            "points": points,
            "color": {"r": 1.0, "g": 0.6, "b": 0.0, "a": 1.0},
            "colors": [],
            "indices": [],
        });
        entities.push(entity("world", "desired_path", vec![], vec![], vec![line]));
        json!({"deletions": [], "entities": entities})
    }

    /// The thread's loop: write messages until the channel closes, then finalise the file.
    fn run(
        mut self,
        rx: Receiver<Msg<N>>,
        spare: SyncSender<Vec<Record<N>>>,
    ) -> anyhow::Result<()> {
        let mut finished = false;
        let result = rx
            .iter()
            .try_for_each(|msg| self.handle(msg, &mut finished, &spare));
        drop(rx);
        if result.is_ok() && !finished {
            // Dropped without `finish` (an error or a panic): say so in the file.
            let _ = self.mcap.write_metadata(&Metadata {
                name: "incomplete".into(),
                metadata: [(
                    "reason".to_string(),
                    "the log was closed before the end of the run".to_string(),
                )]
                .into(),
            });
        }
        let finalised = self.finalise();
        result.and(finalised)
    }

    fn handle(
        &mut self,
        msg: Msg<N>,
        finished: &mut bool,
        spare: &SyncSender<Vec<Record<N>>>,
    ) -> anyhow::Result<()> {
        match msg {
            Msg::Records(mut batch) => {
                for r in &batch {
                    self.record(r)?;
                }
                batch.clear();
                // If the sink is gone or has buffers enough, this one is simply dropped.
                let _ = spare.try_send(batch);
                Ok(())
            }
            Msg::Event { t_s, kind, detail } => self.put_json(
                EVENTS,
                nanos(t_s),
                &EventMsg {
                    t: t_s,
                    kind: &kind,
                    detail: &detail,
                },
            ),
            Msg::Finish(summary) => {
                *finished = true;
                self.mcap.write_metadata(&Metadata {
                    name: "summary".into(),
                    metadata: summary_metadata(&summary),
                })?;
                Ok(())
            }
        }
    }

    /// Write the summary section and footer, and flush the file.
    fn finalise(mut self) -> anyhow::Result<()> {
        self.mcap.finish()?;
        let out = self.mcap.into_inner();
        out.into_inner().map_err(|e| e.into_error())?;
        Ok(())
    }
}

// ---------------------------------------------------------------------------------------------
// Schemas

fn number() -> Value {
    json!({"type": "number"})
}

fn vector(desc: &str) -> Value {
    json!({"type": "array", "items": {"type": ["number", "null"]}, "description": desc})
}

fn object(title: &str, desc: &str, props: &[(&str, Value)]) -> Value {
    let properties: serde_json::Map<String, Value> = props
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    let required: Vec<&str> = props.iter().map(|(k, _)| *k).collect();
    json!({
        "title": title,
        "description": desc,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

fn time_field() -> (&'static str, Value) {
    ("t", json!({"type": "number", "description": "time, in s"}))
}

fn joint_state_schema() -> Value {
    object(
        "armlab.JointState",
        "True joint state at a control instant",
        &[
            time_field(),
            ("q", vector("joint angles, in rad")),
            ("qd", vector("joint rates, in rad/s")),
            (
                "tau",
                vector("torque applied from t to the next instant, in N·m"),
            ),
        ],
    )
}

fn cartesian_schema() -> Value {
    object(
        "armlab.Cartesian",
        "Task-space state, desired state and error at a control instant",
        &[
            time_field(),
            ("x", vector("task position X, in m")),
            ("xd", vector("task velocity, in m/s")),
            ("x_des", vector("desired position X_d, in m")),
            ("xd_des", vector("desired velocity, in m/s")),
            ("xdd_des", vector("desired acceleration, in m/s²")),
            ("e", vector("E = X_d − X, in m")),
            (
                "e_norm",
                json!({"type": ["number", "null"], "description": "‖E‖, in m"}),
            ),
        ],
    )
}

fn controller_schema() -> Value {
    object(
        "armlab.Controller",
        "The controller's signals at a control instant",
        &[
            time_field(),
            (
                "scheme",
                json!({"type": "string", "description": "controller name"}),
            ),
            ("v", vector("training signal v, in m/s²")),
            (
                "phi",
                vector("network output Φ, in the unit of where it enters"),
            ),
            ("u", vector("control input U, in m/s²")),
            ("f", vector("Cartesian force F, in N")),
            (
                "tau_cmd",
                vector("commanded torque before delay and saturation, in N·m"),
            ),
            (
                "singular",
                json!({"type": "boolean", "description": "J near singular"}),
            ),
        ],
    )
}

fn event_schema() -> Value {
    object(
        "armlab.Event",
        "Something that happened during the run",
        &[
            time_field(),
            ("kind", json!({"type": "string"})),
            ("detail", json!({"type": "string"})),
        ],
    )
}

fn stamp_schema() -> Value {
    object(
        "time",
        "timestamp",
        &[
            ("sec", json!({"type": "integer", "minimum": 0})),
            ("nsec", json!({"type": "integer", "minimum": 0})),
        ],
    )
}

fn vector3_schema() -> Value {
    object(
        "foxglove.Vector3",
        "3D vector",
        &[("x", number()), ("y", number()), ("z", number())],
    )
}

fn quaternion_schema() -> Value {
    object(
        "foxglove.Quaternion",
        "quaternion",
        &[
            ("x", number()),
            ("y", number()),
            ("z", number()),
            ("w", number()),
        ],
    )
}

fn pose_schema() -> Value {
    object(
        "foxglove.Pose",
        "pose",
        &[
            ("position", vector3_schema()),
            ("orientation", quaternion_schema()),
        ],
    )
}

fn color_schema() -> Value {
    object(
        "foxglove.Color",
        "RGBA color",
        &[
            ("r", number()),
            ("g", number()),
            ("b", number()),
            ("a", number()),
        ],
    )
}

fn array_of(items: Value) -> Value {
    json!({"type": "array", "items": items})
}

fn frame_transforms_schema() -> Value {
    let transform = object(
        "foxglove.FrameTransform",
        "A transform between two frames",
        &[
            ("timestamp", stamp_schema()),
            ("parent_frame_id", json!({"type": "string"})),
            ("child_frame_id", json!({"type": "string"})),
            ("translation", vector3_schema()),
            ("rotation", quaternion_schema()),
        ],
    );
    object(
        "foxglove.FrameTransforms",
        "An array of FrameTransform messages",
        &[("transforms", array_of(transform))],
    )
}

fn scene_update_schema() -> Value {
    let sized = |title: &str| {
        object(
            title,
            "A primitive",
            &[
                ("pose", pose_schema()),
                ("size", vector3_schema()),
                ("color", color_schema()),
            ],
        )
    };
    let line = object(
        "foxglove.LinePrimitive",
        "Points connected by lines",
        &[
            (
                "type",
                json!({"type": "integer", "description": "0 line strip, 1 line loop, 2 line list"}),
            ),
            ("pose", pose_schema()),
            ("thickness", number()),
            ("scale_invariant", json!({"type": "boolean"})),
            ("points", array_of(vector3_schema())),
            ("color", color_schema()),
            ("colors", array_of(color_schema())),
            (
                "indices",
                array_of(json!({"type": "integer", "minimum": 0})),
            ),
        ],
    );
    let any = || array_of(json!({"type": "object"}));
    let entity = object(
        "foxglove.SceneEntity",
        "A visual element in a 3D scene",
        &[
            ("timestamp", stamp_schema()),
            ("frame_id", json!({"type": "string"})),
            ("id", json!({"type": "string"})),
            ("lifetime", stamp_schema()),
            ("frame_locked", json!({"type": "boolean"})),
            ("metadata", any()),
            ("arrows", any()),
            ("cubes", array_of(sized("foxglove.CubePrimitive"))),
            ("spheres", array_of(sized("foxglove.SpherePrimitive"))),
            ("cylinders", any()),
            ("lines", array_of(line)),
            ("triangles", any()),
            ("texts", any()),
            ("models", any()),
        ],
    );
    object(
        "foxglove.SceneUpdate",
        "An update to the entities displayed in a 3D scene",
        &[("deletions", any()), ("entities", array_of(entity))],
    )
}

// ---------------------------------------------------------------------------------------------
// Reading

/// One channel of a log.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ChannelInfo {
    /// Topic name.
    pub topic: String,
    /// Schema name (empty for none).
    pub schema: String,
    /// Message encoding.
    pub message_encoding: String,
    /// Messages counted in the file.
    pub messages: u64,
}

/// What an MCAP log holds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Inspection {
    /// The file.
    pub path: String,
    /// File size, in bytes.
    pub bytes: u64,
    /// The writing library, from the file header.
    pub library: String,
    /// Channels, in channel-id order.
    pub channels: Vec<ChannelInfo>,
    /// Messages counted in the file.
    pub messages: u64,
    /// Chunks, from the summary section.
    pub chunks: u64,
    /// Chunk compression (empty for none).
    pub compression: String,
    /// Earliest message log time, in s.
    pub start_s: Option<f64>,
    /// Latest message log time, in s.
    pub end_s: Option<f64>,
    /// end_s − start_s, in s (0 without messages).
    pub duration_s: f64,
    /// Metadata records: name → key → value.
    pub metadata: BTreeMap<String, BTreeMap<String, String>>,
    /// Inconsistencies found (missing summary section, counts that disagree, incomplete run).
    pub problems: Vec<String>,
}

impl Inspection {
    /// The run summary stored at the end of the run, if there is one.
    pub fn summary(&self) -> Option<&BTreeMap<String, String>> {
        self.metadata.get("summary")
    }

    /// The channel of `topic`, if the file has it.
    pub fn channel(&self, topic: &str) -> Option<&ChannelInfo> {
        self.channels.iter().find(|c| c.topic == topic)
    }
}

fn read_bytes(path: &Path) -> anyhow::Result<Vec<u8>> {
    std::fs::read(path).with_context(|| format!("cannot read {}", path.display()))
}

/// Read an MCAP file's channels, message counts, time span and metadata.
pub fn inspect(path: &Path) -> anyhow::Result<Inspection> {
    let bytes = read_bytes(path)?;
    let name = path.display().to_string();
    let ctx = || format!("{name}: not a valid MCAP file");
    let summary = mcap::Summary::read(&bytes).with_context(ctx)?;
    let mut problems = Vec::new();

    // Header, metadata and chunk compression from a linear pass over the top-level records.
    let mut library = String::new();
    let mut metadata = BTreeMap::new();
    let mut compression = String::new();
    for rec in mcap::read::LinearReader::new(&bytes).with_context(ctx)? {
        match rec.with_context(ctx)? {
            mcap::records::Record::Header(h) => library = h.library,
            mcap::records::Record::Metadata(m) => {
                metadata.insert(m.name, m.metadata);
            }
            mcap::records::Record::Chunk { header, .. } if compression.is_empty() => {
                compression = header.compression;
            }
            _ => {}
        }
    }

    // Messages: counts and time span per channel.
    let mut counts: BTreeMap<u16, (ChannelInfo, u64)> = BTreeMap::new();
    let (mut start, mut end) = (u64::MAX, 0u64);
    let mut total = 0u64;
    for msg in mcap::MessageStream::new(&bytes).with_context(ctx)? {
        let msg = msg.with_context(ctx)?;
        total += 1;
        start = start.min(msg.log_time);
        end = end.max(msg.log_time);
        let entry = counts
            .entry(msg.channel.id)
            .or_insert_with(|| (channel_info(&msg.channel), 0));
        entry.1 += 1;
    }
    let mut chunks = 0;
    match &summary {
        Some(s) => {
            chunks = s.chunk_indexes.len() as u64;
            for (id, ch) in &s.channels {
                counts.entry(*id).or_insert_with(|| (channel_info(ch), 0));
            }
            if let Some(stats) = &s.stats {
                if stats.message_count != total {
                    problems.push(format!(
                        "statistics count {} messages, the file holds {total}",
                        stats.message_count
                    ));
                }
                for (id, n) in &stats.channel_message_counts {
                    let found = counts.get(id).map(|c| c.1).unwrap_or(0);
                    if *n != found {
                        problems.push(format!(
                            "channel {id}: statistics count {n} messages, the file holds {found}"
                        ));
                    }
                }
            }
        }
        None => problems.push("no summary section (the file was not finalised)".into()),
    }
    if metadata.contains_key("incomplete") {
        problems.push("the log was closed before the end of the run".into());
    } else if !metadata.contains_key("summary") {
        problems.push("no `summary` metadata record".into());
    }
    let channels: Vec<ChannelInfo> = counts
        .into_values()
        .map(|(mut c, n)| {
            c.messages = n;
            c
        })
        .collect();
    let (start_s, end_s) = if total > 0 {
        (Some(start as f64 * 1e-9), Some(end as f64 * 1e-9))
    } else {
        (None, None)
    };
    Ok(Inspection {
        path: name,
        bytes: bytes.len() as u64,
        library,
        channels,
        messages: total,
        chunks,
        compression,
        start_s,
        end_s,
        duration_s: if total > 0 {
            (end - start) as f64 * 1e-9
        } else {
            0.0
        },
        metadata,
        problems,
    })
}

fn channel_info(ch: &mcap::Channel<'_>) -> ChannelInfo {
    ChannelInfo {
        topic: ch.topic.clone(),
        schema: ch
            .schema
            .as_ref()
            .map(|s| s.name.clone())
            .unwrap_or_default(),
        message_encoding: ch.message_encoding.clone(),
        messages: 0,
    }
}

/// Every message of `topic`, in file order, decoded from JSON.
pub fn read_topic(path: &Path, topic: &str) -> anyhow::Result<Vec<Value>> {
    let bytes = read_bytes(path)?;
    let name = path.display();
    let mut out = Vec::new();
    let mut seen = false;
    if let Some(s) =
        mcap::Summary::read(&bytes).with_context(|| format!("{name}: not a valid MCAP file"))?
    {
        seen = s.channels.values().any(|c| c.topic == topic);
    }
    for msg in mcap::MessageStream::new(&bytes)
        .with_context(|| format!("{name}: not a valid MCAP file"))?
    {
        let msg = msg.with_context(|| format!("{name}: not a valid MCAP file"))?;
        if msg.channel.topic != topic {
            continue;
        }
        seen = true;
        if msg.channel.message_encoding != "json" {
            bail!(
                "{name}: topic {topic} is {}-encoded, not JSON",
                msg.channel.message_encoding
            );
        }
        let v: Value = serde_json::from_slice(&msg.data).with_context(|| {
            format!(
                "{name}: message {} of {topic} is not valid JSON",
                msg.sequence
            )
        })?;
        out.push(v);
    }
    if !seen {
        bail!("{name}: no topic {topic}");
    }
    Ok(out)
}

impl fmt::Display for Inspection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "{} ({} bytes, written by {})",
            self.path, self.bytes, self.library
        )?;
        match (self.start_s, self.end_s) {
            (Some(a), Some(b)) => writeln!(
                f,
                "{} messages from {a:.3} s to {b:.3} s ({:.3} s), in {} {} chunk(s)",
                self.messages,
                self.duration_s,
                self.chunks,
                if self.compression.is_empty() {
                    "uncompressed"
                } else {
                    &self.compression
                }
            )?,
            _ => writeln!(f, "no messages")?,
        }
        writeln!(f)?;
        let tw = self
            .channels
            .iter()
            .map(|c| c.topic.len())
            .max()
            .unwrap_or(0)
            .max(5);
        let sw = self
            .channels
            .iter()
            .map(|c| c.schema.len())
            .max()
            .unwrap_or(0)
            .max(6);
        writeln!(
            f,
            "{:<tw$}  {:<sw$}  {:<8}  {:>9}",
            "topic", "schema", "encoding", "messages"
        )?;
        for c in &self.channels {
            writeln!(
                f,
                "{:<tw$}  {:<sw$}  {:<8}  {:>9}",
                c.topic, c.schema, c.message_encoding, c.messages
            )?;
        }
        // The summary first, then the other records; long values (the scenario TOML) as a line count.
        let mut names: Vec<&String> = self.metadata.keys().collect();
        names.sort_by_key(|n| {
            (
                n.as_str() != "summary",
                n.as_str() == "scenario",
                n.as_str(),
            )
        });
        for name in names {
            writeln!(f)?;
            writeln!(f, "{name}:")?;
            let map = &self.metadata[name];
            let kw = map.keys().map(|k| k.len()).max().unwrap_or(0);
            for (k, v) in map {
                if v.contains('\n') {
                    writeln!(f, "  {k:<kw$} = <{} lines>", v.lines().count())?;
                } else {
                    writeln!(f, "  {k:<kw$} = {v}")?;
                }
            }
        }
        if !self.problems.is_empty() {
            writeln!(f)?;
            writeln!(f, "problems:")?;
            for p in &self.problems {
                writeln!(f, "  {p}")?;
            }
        }
        Ok(())
    }
}
