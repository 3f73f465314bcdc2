//! MCAP run logs: a [`Sink`] that writes every control instant to an MCAP file, a live
//! Foxglove WebSocket server for the same messages ([`live`]), and readers for the files.
//!
//! Every topic is protobuf (schemas are serialised `FileDescriptorSet`s, which Foxglove, Rerun
//! and the `mcap-protobuf-support` reader decode): armlab's own from the field table
//! ([`fields`], [`proto`]), `/tf` and `/scene` Foxglove's well-known types; chunks are not
//! compressed (see [`encode`]):
//!
//! | topic | schema | fields |
//! | --- | --- | --- |
//! | `/arm/joint_state` | `armlab.JointState` | `t`, `q`, `qd`, `tau` (the torque applied from `t` to the next instant) |
//! | `/arm/cartesian` | `armlab.Cartesian` | `t`, `x`, `xd`, `x_des`, `xd_des`, `xdd_des`, `e`, `e_norm` |
//! | `/controller` | `armlab.Controller` | `t`, `controller`, `v`, `phi`, `u`, `f`, `tau_cmd`, `singular`, `param_norm` |
//! | `/events` | `armlab.Event` | `t`, `kind`, `detail` |
//! | `/tf` | `foxglove.FrameTransforms` | `world` → `link1` → `link2` → `ee` at every logged instant |
//! | `/scene` | `foxglove.SceneUpdate` | once at t = 0: the links (locked to their frames) and the desired path |
//!
//! Units are SI, `t` is in s, vectors are `repeated double` and numbers `double`, NaN and ±∞
//! included. The readers ([`read`]) hand messages out in a JSON form, where a non-finite field is
//! left out and named in the message's `nonfinite` list (see [`fields::Kind::Number`]). Message
//! log and publish times are round(t · 10⁹) ns. Metadata
//! records: `scenario` (`toml`), `versions`, `seed`, `run` (`controller`, `log_every`) and, at the
//! end, `summary` (the [`Summary`] fields as text, without the wall-clock ones). The same scenario
//! and seed give a byte-identical file.
//!
//! With `log_every` = k, control instant i is logged when i is a multiple of k; events are never
//! thinned. A sink dropped without `finish` (an error or a panic) still finalises its file, summary
//! section and index included, with an `incomplete` metadata record in place of `summary`.
//!
//! The sink only copies each record into a batch handed to a writer thread through a bounded
//! channel; the writer thread encodes and writes (armlab's own chunk writer, [`chunked`]), so logging costs the control loop
//! little (see [`McapSink`]).
//!
//! The modules: [`fields`] (the one table of armlab's topics and fields), [`proto`] (their
//! protobuf encoding, schemas and decoding, from that table), [`schema`] (the rules Foxglove holds
//! a JSON-schema channel to), [`foxglove`] (the `/tf` and `/scene`
//! well-known types), [`message`] (the channels and the encoding of every message, shared by the
//! file and the live server), [`writer`] (the sink), [`encode`] (the writer thread), [`chunked`] (the MCAP records of a run's file, one copy per message), [`live`] (the
//! live server and its sink) and [`read`] (inspecting and reading logs back).

pub mod chunked;
pub mod encode;
pub mod fields;
pub mod file;
pub mod foxglove;
#[cfg(feature = "live")]
pub mod live;
pub mod message;
pub mod proto;
pub mod read;
pub mod recover;
pub mod scan;
pub mod scene;
pub mod schema;
pub mod writer;

pub use read::{ChannelInfo, Inspection, inspect, inspect_bytes, read_topic};
pub use recover::recover;
pub use writer::{LogOptions, McapSink};

use crate::sim::{Record, RunEvent, Summary};
use serde_json::Value;
use std::collections::BTreeMap;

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
    /// The hidden states of an arm with structural effects (after [`ALL`] in its logs only).
    pub const HIDDEN: &str = "/arm/hidden";
    /// The contact point and force of an arm with a wall, as `foxglove.SceneUpdate` at every
    /// logged instant (after `/arm/hidden`). Not on `/scene`: a viewer that seeks shows each
    /// topic's latest message, and `/scene`'s must stay the bodies of t = 0.
    pub const SCENE_CONTACT: &str = "/scene/contact";
}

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

/// Which control instants a log keeps: instant i when i is a multiple of `every`, and the one a
/// run diverged in always. The file sink and the live sink both thin through it.
#[derive(Debug)]
pub struct Thinning<const N: usize> {
    every: usize,
    k: usize,
    /// The last record thinning skipped, kept in case the run diverges on it.
    skipped: Option<Record<N>>,
}

impl<const N: usize> Thinning<N> {
    /// Keep one control instant in `every` (at least 1).
    pub fn new(every: usize) -> Self {
        Self {
            every: every.max(1),
            k: 0,
            skipped: None,
        }
    }

    /// True when `rec`, the next control instant, is to be logged; otherwise it is kept aside.
    #[inline]
    pub fn keep(&mut self, rec: &Record<N>) -> bool {
        let k = self.k;
        self.k += 1;
        if k.is_multiple_of(self.every) {
            self.skipped = None;
            true
        } else {
            self.skipped = Some(*rec);
            false
        }
    }

    /// The skipped record to log before `event`: the state the run diverged in, if thinning
    /// skipped it.
    pub fn before(&mut self, event: &RunEvent) -> Option<Record<N>> {
        match event {
            RunEvent::Diverged(_) => self.skipped.take(),
            _ => None,
        }
    }
}
