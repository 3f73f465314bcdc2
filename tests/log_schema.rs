//! Every schema a fresh log declares is one that real viewers accept, and every message of the log
//! fits its schema.

mod common;

use armlab::experiment::run_scenario;
use armlab::log::{self, McapSink, message, schema::viewer_problems, topics};
use common::short_paper;
use prost::Message as _;
use serde_json::{Value, json};
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

fn tmp(name: &str) -> PathBuf {
    Path::new(env!("CARGO_TARGET_TMPDIR")).join(format!("schema-{name}.mcap"))
}

/// The fields (name, protobuf type) of message `full_name` in a serialised `FileDescriptorSet`.
fn protobuf_fields(data: &[u8], full_name: &str) -> Vec<(String, i32)> {
    let set = prost_types::FileDescriptorSet::decode(data).expect("a FileDescriptorSet");
    let (_, m) = set
        .file
        .iter()
        .flat_map(|f| f.message_type.iter().map(move |m| (f, m)))
        .find(|(f, m)| format!("{}.{}", f.package(), m.name()) == full_name)
        .unwrap_or_else(|| panic!("no message {full_name}"));
    m.field
        .iter()
        .map(|x| (x.name().to_string(), x.r#type.unwrap_or(0)))
        .collect()
}

/// The message types a serialised `FileDescriptorSet` defines, with their package.
fn protobuf_messages(data: &[u8]) -> Vec<String> {
    let set = prost_types::FileDescriptorSet::decode(data).expect("a FileDescriptorSet");
    set.file
        .iter()
        .flat_map(|f| {
            f.message_type
                .iter()
                .map(move |m| format!("{}.{}", f.package(), m.name()))
        })
        .collect()
}

#[test]
fn every_schema_a_fresh_log_declares_is_one_foxglove_accepts_and_every_message_fits_it() {
    let mut sc = short_paper();
    // An event, so that `/events` has a message to check.
    sc.events.push(common::payload_at(0.5));
    let p = tmp("fresh");
    let mut sink =
        McapSink::<2>::create(&p, &sc, armlab::control::ControllerId::new("xd"), 1).unwrap();
    run_scenario(&sc, common::spec("xd"), &mut [&mut sink], None).unwrap();
    drop(sink);
    let bytes = std::fs::read(&p).unwrap();
    let summary = mcap::Summary::read(&bytes).unwrap().expect("a summary");
    let expected = message::channels::<{ armlab::scenario::LINKS }>().unwrap();
    let mut channels: Vec<_> = summary.channels.values().collect();
    channels.sort_by_key(|c| c.id);
    assert_eq!(
        channels
            .iter()
            .map(|c| c.topic.as_str())
            .collect::<Vec<_>>(),
        topics::ALL
    );
    for (ch, spec) in channels.iter().zip(&expected) {
        let s = ch.schema.as_ref().expect("every channel has a schema");
        let topic = ch.topic.as_str();
        // The file declares what the live server advertises.
        assert_eq!(
            (
                s.name.as_str(),
                s.encoding.as_str(),
                &s.data[..],
                ch.message_encoding.as_str()
            ),
            (
                spec.schema_name.as_str(),
                spec.schema_encoding.as_str(),
                &spec.schema[..],
                spec.message_encoding.as_str()
            ),
            "{topic}"
        );
        let messages = log::read_topic(&p, topic).unwrap();
        assert!(!messages.is_empty(), "{topic} has no message to check");
        assert_eq!(
            (s.encoding.as_str(), ch.message_encoding.as_str()),
            ("protobuf", "protobuf")
        );
        assert!(
            protobuf_messages(&s.data).contains(&s.name),
            "{topic}: the descriptor set lacks {}",
            s.name
        );
        if !s.name.starts_with("armlab.") {
            continue;
        }
        // armlab's own: every message's JSON form has exactly the descriptor's fields and the
        // `nonfinite` list (these runs are finite, so nothing is left out), with the types the
        // descriptor declares.
        let declared = protobuf_fields(&s.data, &s.name);
        for (i, m) in messages.iter().enumerate() {
            let obj = m.as_object().expect("an object");
            let keys: BTreeSet<&str> = obj.keys().map(String::as_str).collect();
            let mut want: BTreeSet<&str> = declared.iter().map(|(n, _)| n.as_str()).collect();
            want.insert("nonfinite");
            assert_eq!(keys, want, "{topic}#{i}");
            for (name, ty) in &declared {
                // 1 = TYPE_DOUBLE, 8 = TYPE_BOOL, 9 = TYPE_STRING.
                let ok = match (ty, &obj[name]) {
                    (1, Value::Number(_)) => true,
                    (1, Value::Array(a)) => a.iter().all(Value::is_number),
                    (8, Value::Bool(_)) | (9, Value::String(_)) => true,
                    (9, Value::Array(a)) => a.iter().all(Value::is_string),
                    _ => false,
                };
                assert!(ok, "{topic}#{i}.{name}: {} for type {ty}", obj[name]);
            }
        }
    }
}

#[test]
fn the_viewer_rules_refuse_what_foxglove_studio_refused() {
    let wrap = |field: Value| json!({"type": "object", "properties": {"f": field}});
    // The defects Foxglove Studio 1.48 reported on the old armlab logs, and the constructs its
    // parser does not resolve.
    let refused: BTreeMap<&str, Value> = [
        (
            "a union in array items",
            wrap(json!({"type": "array", "items": {"type": ["number", "null"]}})),
        ),
        ("a union field", wrap(json!({"type": ["number", "null"]}))),
        (
            "array items: an object without properties",
            wrap(json!({"type": "array", "items": {"type": "object"}})),
        ),
        (
            "an object without properties",
            wrap(json!({"type": "object"})),
        ),
        ("a $ref", wrap(json!({"$ref": "#/definitions/x"}))),
        ("a null field", wrap(json!({"type": "null"}))),
        (
            "an array of arrays",
            wrap(json!({"type": "array", "items": {"type": "array", "items": {"type": "number"}}})),
        ),
        (
            "a non-object root",
            json!({"type": "array", "items": {"type": "number"}}),
        ),
    ]
    .into_iter()
    .collect();
    for (what, schema) in &refused {
        let problems = viewer_problems(schema);
        assert!(!problems.is_empty(), "{what} was accepted: {schema}");
    }
    assert!(
        viewer_problems(&refused["a union in array items"])[0].contains("$.f[]"),
        "the problem names the field"
    );
    // What Foxglove accepts: nested objects, arrays of objects, numeric enums, base64 bytes.
    let accepted = json!({
        "type": "object",
        "properties": {
            "pose": {"type": "object", "properties": {"x": {"type": "number"}}},
            "points": {"type": "array", "items": {"type": "object", "properties": {"y": {"type": "integer"}}}},
            "kind": {"oneOf": [{"title": "A", "const": 0}, {"title": "B", "const": 1}]},
            "data": {"type": "string", "contentEncoding": "base64"},
            "names": {"type": "array", "items": {"type": "string"}},
            "ok": {"type": "boolean"}
        }
    });
    assert_eq!(viewer_problems(&accepted), Vec::<String>::new());
}
