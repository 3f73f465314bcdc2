//! The messages of a run, encoded once for every consumer: the MCAP file ([`super::encode`]) and
//! the live Foxglove WebSocket server ([`super::live`]) get the same channels, schemas and bytes.
//!
//! Every topic is protobuf: armlab's own topics are encoded from the field table
//! ([`super::fields`], through [`super::proto`]); `/tf` and `/scene` are the well-known types of
//! [`super::foxglove`].

use super::fields::{EVENTS, EventRow, RecordTopics, Topic};
use super::foxglove::{self, TfMessage};
use super::scene::{ArmDrawing, Frame};
use super::{PATH_POINTS, proto, topics};
use crate::scenario::Scenario;
use crate::sim::Record;

/// Nanoseconds of a time in s, as MCAP log times.
pub(super) fn nanos(t_s: f64) -> u64 {
    let ns = (t_s * 1e9).round();
    if ns.is_finite() && ns > 0.0 {
        ns as u64
    } else {
        0
    }
}

/// One channel: its topic, schema and message encoding.
#[derive(Clone, Debug, PartialEq)]
pub struct ChannelSpec {
    /// The topic name.
    pub topic: &'static str,
    /// The schema name.
    pub schema_name: String,
    /// `protobuf`.
    pub schema_encoding: String,
    /// The schema: a serialised protobuf `FileDescriptorSet`.
    pub schema: Vec<u8>,
    /// `protobuf`.
    pub message_encoding: String,
}

/// Channel indices, in [`topics::ALL`] order.
pub(super) mod channel {
    /// `/arm/joint_state`; the record topics follow it in [`super::RecordTopics::all`] order.
    pub const JOINT_STATE: usize = 0;
    /// `/events`.
    pub const EVENTS: usize = 3;
    /// `/tf`.
    pub const TF: usize = 4;
    /// `/scene`.
    pub const SCENE: usize = 5;
    /// `/arm/hidden`, in the logs of arms with structural effects only.
    pub const HIDDEN: usize = 6;
    /// `/scene/contact`, in the logs of arms with a wall only.
    pub const SCENE_CONTACT: usize = 7;
}

/// The channel of one of armlab's own topics.
fn own<M>(t: &Topic<M>) -> anyhow::Result<ChannelSpec> {
    Ok(ChannelSpec {
        topic: t.topic,
        schema_name: t.schema.into(),
        schema_encoding: "protobuf".into(),
        schema: proto::descriptor_set(t),
        message_encoding: "protobuf".into(),
    })
}

/// Every channel of a run log, in [`topics::ALL`] order.
pub fn channels<const N: usize>() -> anyhow::Result<Vec<ChannelSpec>> {
    let known = |topic, s: foxglove::SchemaRecord| ChannelSpec {
        topic,
        schema_name: s.name,
        schema_encoding: s.encoding,
        schema: s.data,
        message_encoding: foxglove::message_encoding(),
    };
    let mut out = RecordTopics::<N>::all()
        .into_iter()
        .map(own)
        .collect::<anyhow::Result<Vec<_>>>()?;
    out.push(own(&EVENTS)?);
    out.push(known(topics::TF, foxglove::frame_transforms_schema()));
    out.push(known(topics::SCENE, foxglove::scene_update_schema()));
    debug_assert!(out.iter().map(|c| c.topic).eq(topics::ALL));
    Ok(out)
}

/// Every channel of the log of an arm drawn as `drawing`: [`channels`], then `/arm/hidden` if
/// the arm has hidden states and `/scene/contact` if it has a wall.
pub fn channels_for<const N: usize>(drawing: &ArmDrawing) -> anyhow::Result<Vec<ChannelSpec>> {
    let mut out = channels::<N>()?;
    if drawing.has_hidden() {
        out.push(own(&RecordTopics::<N>::HIDDEN)?);
    }
    if drawing.contact.is_some() {
        let s = foxglove::scene_update_schema();
        out.push(ChannelSpec {
            topic: topics::SCENE_CONTACT,
            schema_name: s.name,
            schema_encoding: s.encoding,
            schema: s.data,
            message_encoding: foxglove::message_encoding(),
        });
    }
    Ok(out)
}

/// `PATH_POINTS` points of the scenario's desired path over its duration, for `/scene`.
pub(super) fn desired_path(scenario: &Scenario) -> Vec<[f64; 2]> {
    crate::with_links!(scenario.links(), |N| desired_path_of::<N>(scenario))
}

fn desired_path_of<const N: usize>(scenario: &Scenario) -> Vec<[f64; 2]> {
    let traj = scenario.trajectory::<N>();
    let duration = scenario.timing.duration_s;
    (0..PATH_POINTS)
        .map(|i| {
            let x = traj
                .sample(duration * i as f64 / (PATH_POINTS - 1) as f64)
                .x;
            [x[0], x[1]]
        })
        .collect()
}

/// Encodes the messages of one run into a reused buffer.
pub(super) struct Encoder<const N: usize> {
    buf: Vec<u8>,
    tf: TfMessage,
    drawing: ArmDrawing,
    frames: Vec<Frame>,
    /// Scratch: each frame's angle at the instant being encoded.
    angles: Vec<f64>,
}

impl<const N: usize> Encoder<N> {
    /// An encoder for an arm drawn as `drawing`.
    pub(super) fn new(drawing: &ArmDrawing) -> Self {
        let frames = drawing.frames();
        Self {
            buf: Vec::with_capacity(4096),
            tf: TfMessage::new(&frames),
            angles: Vec::with_capacity(frames.len()),
            frames,
            drawing: drawing.clone(),
        }
    }

    /// The `/scene` message: the arm and the desired path.
    pub(super) fn scene(&mut self, path_xy: &[[f64; 2]]) -> anyhow::Result<&[u8]> {
        self.buf.clear();
        foxglove::encode_scene(&self.drawing.scene(path_xy), &mut self.buf)?;
        Ok(&self.buf)
    }

    /// One control instant: a message on every record topic, then `/tf`, then (an arm with
    /// structural effects) `/arm/hidden` and `/scene/contact`, each handed to `put` with its
    /// channel index.
    pub(super) fn record(
        &mut self,
        r: &Record<N>,
        mut put: impl FnMut(usize, &[u8]) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        for (c, t) in RecordTopics::<N>::all().into_iter().enumerate() {
            self.buf.clear();
            proto::encode(&mut self.buf, t.fields, r);
            put(channel::JOINT_STATE + c, &self.buf)?;
        }
        self.buf.clear();
        ArmDrawing::angles(&self.frames, r, &mut self.angles);
        self.tf.encode(&mut self.buf, nanos(r.t_s), &self.angles)?;
        put(channel::TF, &self.buf)?;
        if self.drawing.has_hidden() {
            self.buf.clear();
            proto::encode(&mut self.buf, RecordTopics::<N>::HIDDEN.fields, r);
            put(channel::HIDDEN, &self.buf)?;
        }
        if let Some(update) = self.drawing.contact_update(r) {
            self.buf.clear();
            foxglove::encode_scene(&update, &mut self.buf)?;
            put(channel::SCENE_CONTACT, &self.buf)?;
        }
        Ok(())
    }

    /// The `/events` message of an event.
    pub(super) fn event(&mut self, row: &EventRow) -> &[u8] {
        self.buf.clear();
        proto::encode(&mut self.buf, EVENTS.fields, row);
        &self.buf
    }
}

/// An event row for `/events`.
pub(super) fn event_row(t_s: f64, ev: &crate::sim::RunEvent) -> EventRow {
    EventRow {
        t: t_s,
        kind: ev.name(),
        detail: ev.detail(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::sim::Recorder;

    #[test]
    fn a_non_finite_field_is_kept_in_the_message_and_left_out_and_named_in_its_json_form() {
        let mut sc = Scenario::paper();
        sc.timing.duration_s = 0.05;
        let mut rec = Recorder::<2>::default();
        let u = crate::registry::schemes::spec(crate::control::NnScheme::U);
        crate::experiment::run_scenario(&sc, &u, &mut [&mut rec], None).unwrap();
        let mut r = rec.records[3];
        r.q[1] = f64::NAN;
        r.e_norm = f64::INFINITY;
        r.cmd.phi[0] = f64::NEG_INFINITY;
        let mut enc = Encoder::<2>::new(&ArmDrawing::of(&sc));
        let topics = RecordTopics::<2>::all();
        let mut json = Vec::new();
        enc.record(&r, |c, data| {
            if c != channel::TF {
                let t = topics[c - channel::JOINT_STATE];
                json.push(proto::decode_json(t.fields, data)?);
                // The message itself holds the non-finite numbers, bit for bit.
                let nan = r.q[1].to_le_bytes();
                if c == channel::JOINT_STATE {
                    assert!(
                        data.windows(8).any(|w| w == nan),
                        "q[1] = NaN is not written"
                    );
                }
            }
            Ok(())
        })
        .unwrap();
        let [js, cart, ctl] = &json[..] else {
            panic!("three messages, got {json:?}")
        };
        assert_eq!(js[proto::NONFINITE], serde_json::json!(["q"]));
        assert_eq!(cart[proto::NONFINITE], serde_json::json!(["e_norm"]));
        assert_eq!(ctl[proto::NONFINITE], serde_json::json!(["phi"]));
        for (m, gone) in [(js, "q"), (cart, "e_norm"), (ctl, "phi")] {
            assert!(m.get(gone).is_none(), "{gone} is in the JSON form: {m}");
        }
        // Everything else is as it was, to the bit.
        assert_eq!(js["qd"][1].as_f64(), Some(r.qd[1]));
        assert_eq!(cart["x"][0].as_f64(), Some(r.x[0]));
        assert_eq!(ctl["v"][1].as_f64(), Some(r.cmd.v[1]));
        assert_eq!(ctl["controller"], "u");
        // A finite record names nothing.
        let mut names = Vec::new();
        enc.record(&rec.records[3], |c, data| {
            if c != channel::TF {
                let m = proto::decode_json(topics[c - channel::JOINT_STATE].fields, data)?;
                names.push(m[proto::NONFINITE].clone());
            }
            Ok(())
        })
        .unwrap();
        assert!(
            names.iter().all(|n| n == &serde_json::json!([])),
            "{names:?}"
        );
    }
}
