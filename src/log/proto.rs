//! armlab's own topics as protobuf, all from the field table ([`super::fields`]): the wire
//! encoding of a message ([`encode`]), its schema as a serialised `FileDescriptorSet`
//! ([`descriptor_set`]), and the decoding back into the JSON form the readers hand out
//! ([`decode_json`]).
//!
//! Field i of a table (from 0) is protobuf field i + 1. [`Kind::Time`] and [`Kind::Number`] are
//! `double`, [`Kind::Vector`] `repeated double` (packed), [`Kind::Bool`] `bool`, [`Kind::Text`]
//! `string`; the files are proto3, and every field is written in every message, in table order,
//! so the same record always gives the same bytes. A double holds NaN and ±∞ as they are.

use super::fields::{Field, Kind, Topic, Value};
use anyhow::{Context, bail};
use prost::Message as _;
use prost_types::field_descriptor_proto::{Label, Type};
use prost_types::source_code_info::Location;
use prost_types::{
    DescriptorProto, FieldDescriptorProto, FileDescriptorProto, FileDescriptorSet, SourceCodeInfo,
};
use serde_json::{Map, Value as Json};

/// The key of the list of non-finite fields in a message's JSON form: JSON has no NaN or ±∞, so
/// a field holding one is left out of the JSON form and named there.
pub const NONFINITE: &str = "nonfinite";

/// The protobuf field number of field `i` (from 0) of a table.
pub fn field_number(i: usize) -> u32 {
    i as u32 + 1
}

/// Wire type of varints (`bool`, `uint32`).
pub(super) const VARINT: u8 = 0;
/// Wire type of 8-byte values (`double`).
pub(super) const FIXED64: u8 = 1;
/// Wire type of length-delimited values (`string`, messages, packed `repeated double`).
pub(super) const LEN: u8 = 2;

/// Append `v` as a protobuf varint.
#[inline]
pub(super) fn varint(buf: &mut Vec<u8>, mut v: u64) {
    while v >= 0x80 {
        buf.push(v as u8 | 0x80);
        v >>= 7;
    }
    buf.push(v as u8);
}

/// Append the key of field `field` with wire type `wire`.
#[inline]
pub(super) fn key(buf: &mut Vec<u8>, field: u32, wire: u8) {
    varint(buf, u64::from(field) << 3 | u64::from(wire));
}

/// Append the protobuf encoding of `m`, a message of a topic with these fields.
#[inline]
pub fn encode<M>(buf: &mut Vec<u8>, fields: &[Field<M>], m: &M) {
    for (i, f) in fields.iter().enumerate() {
        let n = field_number(i);
        match (f.get)(m) {
            Value::Number(x) => {
                key(buf, n, FIXED64);
                buf.extend_from_slice(&x.to_le_bytes());
            }
            Value::Vector(v) => {
                key(buf, n, LEN);
                varint(buf, 8 * v.len() as u64);
                for x in v {
                    buf.extend_from_slice(&x.to_le_bytes());
                }
            }
            Value::Bool(b) => {
                key(buf, n, VARINT);
                buf.push(u8::from(b));
            }
            Value::Text(s) => {
                key(buf, n, LEN);
                varint(buf, s.len() as u64);
                buf.extend_from_slice(s.as_bytes());
            }
            Value::Names(names) => {
                for s in names {
                    key(buf, n, LEN);
                    varint(buf, s.len() as u64);
                    buf.extend_from_slice(s.as_bytes());
                }
            }
        }
    }
}

/// The protobuf type and label of a field of this kind.
fn type_of(kind: Kind) -> (Type, Label) {
    match kind {
        Kind::Time | Kind::Number => (Type::Double, Label::Optional),
        Kind::Vector => (Type::Double, Label::Repeated),
        Kind::Bool => (Type::Bool, Label::Optional),
        Kind::Text => (Type::String, Label::Optional),
        Kind::Names => (Type::String, Label::Repeated),
    }
}

/// A comment of the descriptor's source info: `doc` on the element at `path`.
fn comment(path: Vec<i32>, doc: &str) -> Location {
    Location {
        path,
        span: vec![0, 0, 0],
        leading_comments: Some(format!(" {doc}\n")),
        ..Default::default()
    }
}

/// The schema of a topic: a serialised `FileDescriptorSet` holding one proto3 file with the
/// topic's message (`package.Name` from the schema name), its fields from the table, and each
/// field's meaning and unit as its comment.
pub fn descriptor_set<M>(t: &Topic<M>) -> Vec<u8> {
    let (package, name) = t
        .schema
        .split_once('.')
        .expect("armlab's schema names are package.Message");
    let field = t
        .fields
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let (ty, label) = type_of(f.kind);
            FieldDescriptorProto {
                name: Some(f.name.into()),
                number: Some(field_number(i) as i32),
                label: Some(label as i32),
                r#type: Some(ty as i32),
                ..Default::default()
            }
        })
        .collect();
    // Paths into FileDescriptorProto: message_type = 4, its field = 2.
    let mut location = vec![comment(vec![4, 0], t.doc)];
    location.extend(
        t.fields
            .iter()
            .enumerate()
            .map(|(i, f)| comment(vec![4, 0, 2, i as i32], f.doc)),
    );
    let file = FileDescriptorProto {
        name: Some(format!("{package}/{name}.proto")),
        package: Some(package.into()),
        message_type: vec![DescriptorProto {
            name: Some(name.into()),
            field,
            ..Default::default()
        }],
        source_code_info: Some(SourceCodeInfo { location }),
        syntax: Some("proto3".into()),
        ..Default::default()
    };
    FileDescriptorSet { file: vec![file] }.encode_to_vec()
}

/// Reads protobuf wire data, every length checked against what is left.
struct Wire<'a>(&'a [u8]);

impl<'a> Wire<'a> {
    fn varint(&mut self) -> anyhow::Result<u64> {
        let mut v = 0u64;
        for shift in (0..64).step_by(7) {
            let (&b, rest) = self.0.split_first().context("cut off in a varint")?;
            self.0 = rest;
            v |= u64::from(b & 0x7f) << shift;
            if b < 0x80 {
                return Ok(v);
            }
        }
        bail!("a varint longer than 10 bytes")
    }

    fn take(&mut self, n: u64) -> anyhow::Result<&'a [u8]> {
        let n = usize::try_from(n).ok().filter(|&n| n <= self.0.len());
        let n = n.context("a length past the end of the message")?;
        let (head, rest) = self.0.split_at(n);
        self.0 = rest;
        Ok(head)
    }

    fn double(&mut self) -> anyhow::Result<f64> {
        let b = self.take(8)?;
        Ok(f64::from_le_bytes(b.try_into().expect("8 bytes")))
    }
}

/// A decoded field value.
enum Got {
    Number(f64),
    Vector(Vec<f64>),
    Bool(bool),
    Text(String),
    Names(Vec<String>),
}

impl Got {
    /// The value of a field that is not in the message (proto3's defaults).
    fn default_of(kind: Kind) -> Self {
        match kind {
            Kind::Time | Kind::Number => Got::Number(0.0),
            Kind::Vector => Got::Vector(Vec::new()),
            Kind::Bool => Got::Bool(false),
            Kind::Text => Got::Text(String::new()),
            Kind::Names => Got::Names(Vec::new()),
        }
    }

    fn finite(&self) -> bool {
        match self {
            Got::Number(x) => x.is_finite(),
            Got::Vector(v) => v.iter().all(|x| x.is_finite()),
            Got::Bool(_) | Got::Text(_) | Got::Names(_) => true,
        }
    }

    fn into_json(self) -> Json {
        match self {
            Got::Number(x) => Json::from(x),
            Got::Vector(v) => Json::from(v),
            Got::Bool(b) => Json::Bool(b),
            Got::Text(s) => Json::String(s),
            Got::Names(v) => Json::from(v),
        }
    }
}

/// Read one field's value of this kind (`wire` its wire type), adding to what is there (a
/// repeated field may come in several pieces).
fn read_value(w: &mut Wire<'_>, wire: u8, kind: Kind, into: &mut Got) -> anyhow::Result<()> {
    match (kind, wire, into) {
        (Kind::Time | Kind::Number, FIXED64, Got::Number(x)) => *x = w.double()?,
        (Kind::Vector, FIXED64, Got::Vector(v)) => v.push(w.double()?),
        (Kind::Vector, LEN, Got::Vector(v)) => {
            let n = w.varint()?;
            let mut packed = Wire(w.take(n)?);
            if packed.0.len() % 8 != 0 {
                bail!("packed doubles of {} bytes", packed.0.len());
            }
            while !packed.0.is_empty() {
                v.push(packed.double()?);
            }
        }
        (Kind::Bool, VARINT, Got::Bool(b)) => *b = w.varint()? != 0,
        (Kind::Text, LEN, Got::Text(s)) => {
            let n = w.varint()?;
            *s = std::str::from_utf8(w.take(n)?)
                .context("a string that is not UTF-8")?
                .to_string();
        }
        (Kind::Names, LEN, Got::Names(v)) => {
            let n = w.varint()?;
            let s = std::str::from_utf8(w.take(n)?).context("a string that is not UTF-8")?;
            v.push(s.to_string());
        }
        (kind, wire, _) => bail!("wire type {wire} for a {kind:?} field"),
    }
    Ok(())
}

/// Skip a field this table does not have.
fn skip(w: &mut Wire<'_>, wire: u8) -> anyhow::Result<()> {
    match wire {
        VARINT => w.varint().map(drop),
        FIXED64 => w.take(8).map(drop),
        LEN => {
            let n = w.varint()?;
            w.take(n).map(drop)
        }
        5 => w.take(4).map(drop),
        other => bail!("unsupported wire type {other}"),
    }
}

/// A message of a topic with these fields, decoded into its JSON form: an object with the table's
/// fields in order (a field the message lacks at its proto3 default), then the [`NONFINITE`] list
/// of the fields left out because they hold NaN or ±∞.
pub fn decode_json<M>(fields: &[Field<M>], data: &[u8]) -> anyhow::Result<Json> {
    let mut got: Vec<Got> = fields.iter().map(|f| Got::default_of(f.kind)).collect();
    let mut w = Wire(data);
    while !w.0.is_empty() {
        let k = w.varint()?;
        let wire = (k & 7) as u8;
        let slot = usize::try_from(k >> 3)
            .ok()
            .and_then(|n| n.checked_sub(1))
            .filter(|&i| i < fields.len());
        match slot {
            Some(i) => read_value(&mut w, wire, fields[i].kind, &mut got[i])
                .with_context(|| format!("field {}", fields[i].name))?,
            None => skip(&mut w, wire)?,
        }
    }
    let mut obj = Map::new();
    let mut nonfinite = Vec::new();
    for (f, v) in fields.iter().zip(got) {
        if v.finite() {
            obj.insert(f.name.into(), v.into_json());
        } else {
            nonfinite.push(Json::from(f.name));
        }
    }
    obj.insert(NONFINITE.into(), Json::Array(nonfinite));
    Ok(Json::Object(obj))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::fields::{EVENTS, EventRow, RecordTopics};

    #[test]
    fn an_event_round_trips_through_the_wire_encoding() {
        let row = EventRow {
            t: 1.25,
            kind: "attach_payload",
            detail: "0.3 kg at the end of link 2 — “payload”".into(),
        };
        let mut buf = Vec::new();
        encode(&mut buf, EVENTS.fields, &row);
        let v = decode_json(EVENTS.fields, &buf).unwrap();
        assert_eq!(
            v,
            serde_json::json!({"t": 1.25, "kind": "attach_payload", "detail": row.detail, "nonfinite": []})
        );
    }

    #[test]
    fn the_descriptor_declares_every_field_of_the_table_in_order() {
        let t = &RecordTopics::<2>::CONTROLLER;
        let set = FileDescriptorSet::decode(&descriptor_set(t)[..]).unwrap();
        let file = &set.file[0];
        assert_eq!((file.package(), file.syntax()), ("armlab", "proto3"));
        let m = &file.message_type[0];
        assert_eq!(m.name(), "Controller");
        let names: Vec<(&str, i32)> = m.field.iter().map(|f| (f.name(), f.number())).collect();
        let want: Vec<(&str, i32)> = t
            .fields
            .iter()
            .enumerate()
            .map(|(i, f)| (f.name, i as i32 + 1))
            .collect();
        assert_eq!(names, want);
    }

    #[test]
    fn cut_or_mistyped_messages_are_errors_not_panics() {
        let row = EventRow {
            t: 2.0,
            kind: "diverged",
            detail: "‖E‖ > 1 m".into(),
        };
        let mut buf = Vec::new();
        encode(&mut buf, EVENTS.fields, &row);
        for n in 1..buf.len() {
            // Every cut inside a field is refused; a cut between fields reads as defaults.
            let _ = decode_json(EVENTS.fields, &buf[..n]);
        }
        assert!(decode_json(EVENTS.fields, &buf[..buf.len() - 1]).is_err());
        // `t` as a varint.
        assert!(decode_json(EVENTS.fields, &[0x08, 0x01]).is_err());
    }
}
