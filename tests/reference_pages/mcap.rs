//! `mcap.md`: every topic and field, from the one field table the writer, the schemas and the
//! readers share (`src/log/fields.rs`), and the docs of the topic names (`src/log/mod.rs`).

use armlab::log::fields::{EVENTS, Kind, RecordTopics, Topic};
use armlab::log::topics;

/// The page.
pub fn page() -> String {
    let mut out = super::header(
        "MCAP topics and fields",
        "the field table `armlab::log::fields` and the topic names of `armlab::log::topics`",
    );
    out += "A log written by `armlab run --out FILE.mcap` (or `compare --out-dir`) has these \
            channels, in this order. armlab's own topics are protobuf messages whose schemas \
            are built from the field table below (field i is protobuf field i + 1); `/tf` and \
            `/scene` use Foxglove's well-known schemas, so that Foxglove Studio, Lichtblick and \
            Rerun draw the arm with no configuration. Vector fields hold one value per joint or \
            task coordinate.\n\n";
    let docs = topic_docs();
    out += "| topic | schema | what a message holds |\n|---|---|---|\n";
    let mut names: Vec<&str> = topics::ALL.to_vec();
    names.extend([topics::HIDDEN, topics::SCENE_CONTACT]);
    for t in names {
        let schema = own(t)
            .map(|x| format!("`{x}`"))
            .unwrap_or_else(|| "Foxglove".into());
        let doc = docs.get(t).cloned().unwrap_or_default();
        out += &format!("| `{t}` | {schema} | {} |\n", super::cell(&doc));
    }
    let record = RecordTopics::<2>::all();
    for t in record {
        out += &topic(t);
    }
    out += &topic(&EVENTS);
    out += &topic(&RecordTopics::<2>::HIDDEN);
    out
}

/// The schema name of one of armlab's own topics.
fn own(name: &str) -> Option<&'static str> {
    let mut all: Vec<&'static str> = RecordTopics::<2>::all()
        .iter()
        .filter(|t| t.topic == name)
        .map(|t| t.schema)
        .collect();
    if EVENTS.topic == name {
        all.push(EVENTS.schema);
    }
    if RecordTopics::<2>::HIDDEN.topic == name {
        all.push(RecordTopics::<2>::HIDDEN.schema);
    }
    all.first().copied()
}

fn topic<M>(t: &Topic<M>) -> String {
    let mut out = format!(
        "\n## `{}`\n\nSchema `{}`: {}.\n\n| field | type | meaning |\n|---|---|---|\n",
        t.topic, t.schema, t.doc
    );
    for f in t.fields {
        let kind = match f.kind {
            Kind::Time => "time (double, s)",
            Kind::Number => "double",
            Kind::Vector => "repeated double",
            Kind::Bool => "bool",
            Kind::Text => "string",
            Kind::Names => "repeated string",
        };
        out += &format!("| `{}` | {kind} | {} |\n", f.name, super::cell(f.doc));
    }
    out
}

/// The doc comment of each constant of `pub mod topics` in `src/log/mod.rs`, by its value.
fn topic_docs() -> std::collections::BTreeMap<&'static str, String> {
    let text = std::fs::read_to_string(super::root().join("src/log/mod.rs")).unwrap();
    let file = syn::parse_file(&text).unwrap();
    let mut docs = std::collections::BTreeMap::new();
    for item in &file.items {
        let syn::Item::Mod(m) = item else { continue };
        if m.ident != "topics" {
            continue;
        }
        for i in &m.content.as_ref().unwrap().1 {
            let syn::Item::Const(c) = i else { continue };
            let value = match c.ident.to_string().as_str() {
                "JOINT_STATE" => topics::JOINT_STATE,
                "CARTESIAN" => topics::CARTESIAN,
                "CONTROLLER" => topics::CONTROLLER,
                "EVENTS" => topics::EVENTS,
                "TF" => topics::TF,
                "SCENE" => topics::SCENE,
                "HIDDEN" => topics::HIDDEN,
                "SCENE_CONTACT" => topics::SCENE_CONTACT,
                _ => continue,
            };
            docs.insert(value, super::scenario::doc_of(&c.attrs));
        }
    }
    docs
}
