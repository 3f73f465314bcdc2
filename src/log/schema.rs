//! JSON Schemas of armlab's own topics, built from the field table in [`super::fields`], and the
//! rules a viewer's JSON-schema parser holds them to ([`viewer_problems`]).

use super::fields::{Kind, Topic};
use super::message::NONFINITE;
use serde_json::{Value, json};

/// An object schema with these properties, of which `required` must be present.
fn object(title: &str, desc: &str, props: &[(&str, Value)], required: &[&str]) -> Value {
    let properties: serde_json::Map<String, Value> = props
        .iter()
        .map(|(k, v)| (k.to_string(), v.clone()))
        .collect();
    json!({
        "title": title,
        "description": desc,
        "type": "object",
        "properties": properties,
        "required": required,
    })
}

/// The schema of one field.
fn field(kind: Kind, doc: &str) -> Value {
    match kind {
        Kind::Time | Kind::Number => json!({"type": "number", "description": doc}),
        Kind::Vector => {
            json!({"type": "array", "items": {"type": "number"}, "description": doc})
        }
        Kind::Bool => json!({"type": "boolean", "description": doc}),
        Kind::Text => json!({"type": "string", "description": doc}),
    }
}

/// True when a field of this kind is in every message (numbers are left out when not finite).
fn always_present(kind: Kind) -> bool {
    matches!(kind, Kind::Bool | Kind::Text)
}

/// The JSON Schema of a topic's messages: the table's fields, then the [`NONFINITE`] list.
pub fn topic_schema<M>(t: &Topic<M>) -> Value {
    let mut props: Vec<(&str, Value)> = t
        .fields
        .iter()
        .map(|f| (f.name, field(f.kind, f.doc)))
        .collect();
    props.push((
        NONFINITE,
        json!({
            "type": "array",
            "items": {"type": "string"},
            "description": "the fields left out of this message because they held a non-finite \
                number (NaN or ±∞, which JSON cannot hold; a vector is left out whole); empty \
                when every number is finite",
        }),
    ));
    let mut required: Vec<&str> = t
        .fields
        .iter()
        .filter(|f| always_present(f.kind))
        .map(|f| f.name)
        .collect();
    required.push(NONFINITE);
    object(t.schema, t.doc, &props, &required)
}

/// Everything in a JSON Schema that a viewer's JSON-schema parser refuses or misreads, one line
/// each (empty when it is accepted).
///
/// The rules are those of Foxglove Studio 1.48's `parseJsonSchema` (the same in Lichtblick's),
/// which turns a `jsonschema` record into the datatypes its panels use, plus the constructs it
/// silently ignores:
/// - every object, the root and array items included, has `"type": "object"` and `properties`;
/// - a field's `type` is one string of `boolean`, `string`, `number`, `integer`, `object` or
///   `array` (not a list such as `["number", "null"]`, and not `null`), or the field is a `oneOf`
///   of numeric `const`s (an enum);
/// - a string has no `contentEncoding` but `base64` (array items none at all);
/// - array items are `boolean`, `string`, `number`, `integer` or `object` (no arrays of arrays);
/// - no `$ref` anywhere (it is not resolved).
pub fn viewer_problems(schema: &Value) -> Vec<String> {
    let mut out = Vec::new();
    refs(schema, "$", &mut out);
    object_rules(schema, "$", &mut out);
    out
}

fn refs(v: &Value, at: &str, out: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                if k == "$ref" {
                    out.push(format!("{at}: `$ref` is not resolved"));
                }
                refs(x, &format!("{at}.{k}"), out);
            }
        }
        Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                refs(x, &format!("{at}[{i}]"), out);
            }
        }
        _ => {}
    }
}

fn object_rules(s: &Value, at: &str, out: &mut Vec<String>) {
    if s.get("type") != Some(&json!("object")) {
        out.push(format!(
            "{at}: expected \"type\": \"object\", got {}",
            s.get("type").unwrap_or(&Value::Null)
        ));
        return;
    }
    let Some(props) = s.get("properties").and_then(Value::as_object) else {
        out.push(format!("{at}: an object without `properties`"));
        return;
    };
    for (name, f) in props {
        field_rules(f, &format!("{at}.{name}"), out);
    }
}

fn field_rules(f: &Value, at: &str, out: &mut Vec<String>) {
    if let Some(alts) = f.get("oneOf") {
        let numeric = alts.as_array().is_some_and(|a| {
            a.iter()
                .all(|x| x.get("const").is_some_and(Value::is_number))
        });
        if !numeric {
            out.push(format!(
                "{at}: `oneOf` alternatives must be numeric `const`s"
            ));
        }
        return;
    }
    match f.get("type").and_then(Value::as_str) {
        Some("boolean" | "number" | "integer") => {}
        Some("string") => match f.get("contentEncoding") {
            None => {}
            Some(e) if e == "base64" => {}
            Some(e) => out.push(format!("{at}: unsupported contentEncoding {e}")),
        },
        Some("object") => object_rules(f, at, out),
        Some("array") => {
            let item = f.get("items").unwrap_or(&Value::Null);
            let at = format!("{at}[]");
            match item.get("type").and_then(Value::as_str) {
                Some("boolean" | "number" | "integer") => {}
                Some("string") if item.get("contentEncoding").is_none() => {}
                Some("object") => object_rules(item, &at, out),
                _ => out.push(format!(
                    "{at}: unsupported array item type {}",
                    item.get("type").unwrap_or(&Value::Null)
                )),
            }
        }
        _ => out.push(format!(
            "{at}: unsupported type {} (one type name is needed)",
            f.get("type").unwrap_or(&Value::Null)
        )),
    }
}
