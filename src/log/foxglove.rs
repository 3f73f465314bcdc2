//! The Foxglove well-known types armlab writes: `/tf` (`foxglove.FrameTransforms`) and `/scene`
//! (`foxglove.SceneUpdate`), protobuf-encoded with the message types and schemas (serialised
//! `FileDescriptorSet`s) of the official Foxglove SDK crate, `foxglove`.
//!
//! Protobuf rather than JSON because that is the encoding all three viewers read as these types:
//! Foxglove and Lichtblick read either, but Rerun turns only the protobuf `foxglove.*` schemas into
//! 3D transforms. The SDK crate rather than a vendored copy of the schema text, so the schema
//! records are Foxglove's own and stay in step with the message structs that encode them.

use super::proto;
use anyhow::{Context, bail};
use foxglove::messages::{FrameTransforms, SceneUpdate};
#[cfg(test)]
use foxglove::messages::{Quaternion, Timestamp, Vector3};
use foxglove::{Decode, Encode};
use serde_json::Value;

/// Schema name of `/tf`.
pub const FRAME_TRANSFORMS: &str = "foxglove.FrameTransforms";
/// Schema name of `/scene`.
pub const SCENE_UPDATE: &str = "foxglove.SceneUpdate";

/// A schema record: name, encoding and data.
pub(super) struct SchemaRecord {
    pub(super) name: String,
    pub(super) encoding: String,
    pub(super) data: Vec<u8>,
}

/// The schema record of a Foxglove SDK message type.
fn schema_of<T: Encode>() -> SchemaRecord {
    let s = T::get_schema().expect("the SDK's well-known types carry their schema");
    SchemaRecord {
        name: s.name,
        encoding: s.encoding,
        data: s.data.into_owned(),
    }
}

/// The schema record of `/tf`.
pub(super) fn frame_transforms_schema() -> SchemaRecord {
    schema_of::<FrameTransforms>()
}

/// The schema record of `/scene`.
pub(super) fn scene_update_schema() -> SchemaRecord {
    schema_of::<SceneUpdate>()
}

/// The message encoding of both well-known types (`protobuf`).
pub(super) fn message_encoding() -> String {
    FrameTransforms::get_message_encoding()
}

/// The `/tf` message of every logged instant: the frames of an [`ArmDrawing`](super::scene::ArmDrawing)
/// (for a rigid arm frame i + 1 sits at the end of link i, the world's child at the origin, and
/// joint i turns it by q_i about z; the end effector has no joint), each turned by its angle.
///
/// Encoded by hand, into the very bytes the SDK's `FrameTransforms` (prost) gives for the same
/// message (fields at their proto3 default left out; a test compares the two), at a fraction of
/// the cost: the writer thread encodes one at every logged instant.
pub(super) struct TfMessage {
    /// (parent, child, translation x in m) of each transform.
    links: Vec<(String, String, f64)>,
    /// Scratch space for one transform.
    scratch: Vec<u8>,
    /// Scratch space for the timestamp.
    stamp: Vec<u8>,
}

/// Append field `n` of a protobuf message as a double, unless it is 0 (proto3's default).
fn double_field(buf: &mut Vec<u8>, n: u32, x: f64) {
    if x != 0.0 {
        proto::key(buf, n, proto::FIXED64);
        buf.extend_from_slice(&x.to_le_bytes());
    }
}

/// Append field `n` as a message of doubles (`(field, value)`, 0 left out).
fn doubles_field(buf: &mut Vec<u8>, n: u32, fields: &[(u32, f64)]) {
    let len = 9 * fields.iter().filter(|(_, x)| *x != 0.0).count();
    proto::key(buf, n, proto::LEN);
    proto::varint(buf, len as u64);
    for &(k, x) in fields {
        double_field(buf, k, x);
    }
}

/// Append field `n` as a varint, unless it is 0.
fn varint_field(buf: &mut Vec<u8>, n: u32, v: u64) {
    if v != 0 {
        proto::key(buf, n, proto::VARINT);
        proto::varint(buf, v);
    }
}

/// Append field `n` as a length-delimited value (a string or a message).
fn bytes_field(buf: &mut Vec<u8>, n: u32, data: &[u8]) {
    proto::key(buf, n, proto::LEN);
    proto::varint(buf, data.len() as u64);
    buf.extend_from_slice(data);
}

impl TfMessage {
    /// The transforms of these frames.
    pub(super) fn new(frames: &[super::scene::Frame]) -> Self {
        let links = frames
            .iter()
            .map(|f| (f.parent.clone(), f.child.clone(), f.x_m))
            .collect();
        Self {
            links,
            scratch: Vec::with_capacity(128),
            stamp: Vec::with_capacity(12),
        }
    }

    /// Append the message at log time `ns` to `buf`, frame i turned by `q[i]` (0 past its end).
    pub(super) fn encode(&mut self, buf: &mut Vec<u8>, ns: u64, q: &[f64]) -> anyhow::Result<()> {
        let sec = u32::try_from(ns / 1_000_000_000).context("a log time past 2106")?;
        let nsec = ns % 1_000_000_000;
        // FrameTransforms: transforms = 1. FrameTransform: timestamp = 1, parent_frame_id = 2,
        // child_frame_id = 3, translation = 4 (Vector3: x, y, z = 1, 2, 3), rotation = 5
        // (Quaternion: x, y, z, w = 1 … 4). Timestamp: sec = 1, nsec = 2.
        self.stamp.clear();
        varint_field(&mut self.stamp, 1, u64::from(sec));
        varint_field(&mut self.stamp, 2, nsec);
        for (i, (parent, child, x)) in self.links.iter().enumerate() {
            let (sin, cos) = (0.5 * q.get(i).copied().unwrap_or(0.0)).sin_cos();
            let t = &mut self.scratch;
            t.clear();
            bytes_field(t, 1, &self.stamp);
            bytes_field(t, 2, parent.as_bytes());
            bytes_field(t, 3, child.as_bytes());
            doubles_field(t, 4, &[(1, *x), (2, 0.0), (3, 0.0)]);
            doubles_field(t, 5, &[(1, 0.0), (2, 0.0), (3, sin), (4, cos)]);
            bytes_field(buf, 1, t);
        }
        Ok(())
    }

    /// The same message as the SDK's type, for checking the hand encoding against prost's.
    #[cfg(test)]
    fn sdk_message(&self, ns: u64, q: &[f64]) -> FrameTransforms {
        use foxglove::messages::FrameTransform;
        let stamp = Timestamp::new((ns / 1_000_000_000) as u32, (ns % 1_000_000_000) as u32);
        let transforms = self
            .links
            .iter()
            .enumerate()
            .map(|(i, (parent, child, x))| {
                let (sin, cos) = (0.5 * q.get(i).copied().unwrap_or(0.0)).sin_cos();
                FrameTransform {
                    timestamp: Some(stamp),
                    parent_frame_id: parent.clone(),
                    child_frame_id: child.clone(),
                    translation: Some(Vector3 {
                        x: *x,
                        y: 0.0,
                        z: 0.0,
                    }),
                    rotation: Some(Quaternion {
                        x: 0.0,
                        y: 0.0,
                        z: sin,
                        w: cos,
                    }),
                }
            })
            .collect();
        FrameTransforms { transforms }
    }
}

/// Append the `/scene` message to `buf`.
pub(super) fn encode_scene(scene: &SceneUpdate, buf: &mut Vec<u8>) -> anyhow::Result<()> {
    scene.encode(buf)?;
    Ok(())
}

/// A protobuf message of one of the well-known types armlab writes, decoded into its JSON form
/// (the field names of the schema; enums by name, as Foxglove's JSON form has them).
pub fn decode_json(schema: &str, data: &[u8]) -> anyhow::Result<Value> {
    let value = match schema {
        FRAME_TRANSFORMS => serde_json::to_value(FrameTransforms::decode(data)?)?,
        SCENE_UPDATE => serde_json::to_value(SceneUpdate::decode(data)?)?,
        other => bail!("no protobuf decoder for schema {other}"),
    };
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_hand_encoded_tf_is_byte_for_byte_the_sdk_encoding() {
        let mut tf = TfMessage::new(&super::super::scene::ArmDrawing::rigid(&[1.0, 0.8]).frames());
        let cases: [(u64, [f64; 2]); 6] = [
            (0, [0.0, 0.0]),
            (10_000_000, [0.5, 1.2]),
            (1_000_000_000, [-0.0, -3.0]),
            (7_990_000_000, [f64::NAN, 2.0]),
            (123_456_789_012, [1e-300, f64::INFINITY]),
            (4_000_000_000_000_000_000, [std::f64::consts::PI, -1.0]),
        ];
        for (ns, q) in cases {
            let mut mine = Vec::new();
            tf.encode(&mut mine, ns, &q).unwrap();
            let mut sdk = Vec::new();
            tf.sdk_message(ns, &q).encode(&mut sdk).unwrap();
            assert_eq!(mine, sdk, "t = {ns} ns, q = {q:?}");
        }
        // A time past what a u32 of seconds holds is an error, not a wrapped stamp.
        assert!(tf.encode(&mut Vec::new(), u64::MAX, &[0.0, 0.0]).is_err());
    }
}
