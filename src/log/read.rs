//! Reading MCAP logs back: what a file holds ([`inspect`]) and the messages of one topic
//! ([`read_topic`]).

use super::scan::{Mode, ScanError, scan};
use anyhow::{Context, bail};
use mcap::records::Record;
use serde::Serialize;
use serde_json::Value;
use std::collections::BTreeMap;
use std::fmt;
use std::path::Path;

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
    Ok(crate::input::read_bytes(
        path,
        crate::input::MAX_LOG_BYTES,
        "an MCAP log",
    )?)
}

/// Scan a file strictly; on failure, say whether it is unfinished (and recoverable) or corrupt.
fn strict_scan(
    bytes: &[u8],
    name: &str,
    visit: &mut dyn FnMut(Record<'_>) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let end = scan(bytes, Mode::Strict, visit);
    let Some(error) = end.error else {
        return Ok(());
    };
    if let ScanError::Visitor(why) = error {
        bail!("{name}: {why}");
    }
    // Unfinished, or broken? A lenient pass tells: an unfinished log reads cleanly to its end.
    let mut messages = 0u64;
    let salvage = scan(bytes, Mode::Salvage, &mut |r| {
        if matches!(r, Record::Message { .. }) {
            messages += 1;
        }
        Ok(())
    });
    // A finalised file ends with the footer and the magic; one that starts right but does not
    // end so was cut off (the writer killed mid-run, or the file truncated since).
    let unfinished = bytes.starts_with(mcap::MAGIC)
        && (bytes.len() <= mcap::MAGIC.len() || !bytes.ends_with(mcap::MAGIC));
    match salvage.error {
        _ if unfinished => {
            bail!(
                "{name}: an unfinished log: it has no footer, so the writer stopped before finalising it (killed, or still running); {messages} messages are readable, and `armlab recover {name} FIXED.mcap` rewrites them into a valid log"
            )
        }
        _ => bail!(
            "{name}: not a valid MCAP log: {error} (within the first {} bytes)",
            end.bytes_read
        ),
    }
}

/// Read an MCAP file's channels, message counts, time span and metadata. Every CRC is checked
/// and every length bounded: a corrupt or unfinished file is an error that says which.
pub fn inspect(path: &Path) -> anyhow::Result<Inspection> {
    let bytes = read_bytes(path)?;
    inspect_bytes(&bytes, &path.display().to_string())
}

/// [`inspect`] for the bytes of a file named `name`.
pub fn inspect_bytes(bytes: &[u8], name: &str) -> anyhow::Result<Inspection> {
    let mut library = String::new();
    let mut metadata = BTreeMap::new();
    let mut compression = String::new();
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    let mut channels: BTreeMap<u16, ChannelInfo> = BTreeMap::new();
    let mut stats: Option<(u64, BTreeMap<u16, u64>)> = None;
    let (mut chunks, mut total) = (0u64, 0u64);
    let (mut start, mut end) = (u64::MAX, 0u64);
    strict_scan(bytes, name, &mut |r| {
        match r {
            Record::Header(h) => library = h.library,
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            Record::Channel(c) => {
                let schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                let e = channels.entry(c.id).or_insert(ChannelInfo {
                    topic: c.topic,
                    schema,
                    message_encoding: c.message_encoding,
                    messages: 0,
                });
                let _ = e;
            }
            Record::Message { header, .. } => {
                let Some(c) = channels.get_mut(&header.channel_id) else {
                    bail!(
                        "a message on channel {} before its channel record",
                        header.channel_id
                    );
                };
                c.messages += 1;
                total += 1;
                start = start.min(header.log_time);
                end = end.max(header.log_time);
            }
            Record::Metadata(m) => {
                metadata.insert(m.name, m.metadata);
            }
            Record::ChunkIndex(ci) => {
                chunks += 1;
                if compression.is_empty() {
                    compression = ci.compression;
                }
            }
            Record::Statistics(s) => {
                stats = Some((s.message_count, s.channel_message_counts));
            }
            _ => {}
        }
        Ok(())
    })?;
    let mut problems = Vec::new();
    match &stats {
        Some((count, per_channel)) => {
            if *count != total {
                problems.push(format!(
                    "statistics count {count} messages, the file holds {total}"
                ));
            }
            for (id, n) in per_channel {
                let found = channels.get(id).map(|c| c.messages).unwrap_or(0);
                if *n != found {
                    problems.push(format!(
                        "channel {id}: statistics count {n} messages, the file holds {found}"
                    ));
                }
            }
        }
        None => problems.push("no statistics in the summary section".into()),
    }
    if metadata.contains_key("incomplete") {
        problems.push("the log was closed before the end of the run".into());
    } else if metadata.contains_key("recovered") && !metadata.contains_key("summary") {
        // A recovered log with the run's summary was recovered from a complete one.
        problems.push("recovered from an unfinished log: the run's end is missing".into());
    } else if !metadata.contains_key("summary") {
        problems.push("no `summary` metadata record".into());
    }
    let (start_s, end_s) = if total > 0 {
        (Some(start as f64 * 1e-9), Some(end as f64 * 1e-9))
    } else {
        (None, None)
    };
    Ok(Inspection {
        path: name.to_string(),
        bytes: bytes.len() as u64,
        library,
        channels: channels.into_values().collect(),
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

/// A message as JSON: JSON messages as they are (an older armlab log's), armlab's own protobuf
/// topics in the JSON form of [`super::proto::decode_json`] (non-finite numbers left out and named
/// in `nonfinite`), and the Foxglove well-known types armlab writes in theirs (see
/// [`super::foxglove::decode_json`]).
pub fn decode(encoding: &str, schema: &str, data: &[u8]) -> anyhow::Result<Value> {
    use super::fields::{EVENTS, RecordTopics};
    use super::proto;
    match encoding {
        "json" => Ok(serde_json::from_slice(data)?),
        "protobuf" => {
            type Own = RecordTopics<{ crate::scenario::LINKS }>;
            let own = Own::all();
            if let Some(t) = own
                .into_iter()
                .chain([&Own::HIDDEN])
                .find(|t| t.schema == schema)
            {
                proto::decode_json(t.fields, data)
            } else if schema == EVENTS.schema {
                proto::decode_json(EVENTS.fields, data)
            } else {
                super::foxglove::decode_json(schema, data)
            }
        }
        e => bail!("{e}-encoded messages (schema {schema:?}) are not read"),
    }
}

/// Every message of `topic`, in file order, as JSON (see [`decode`]; the file checked as by
/// [`inspect`]).
pub fn read_topic(path: &Path, topic: &str) -> anyhow::Result<Vec<Value>> {
    let bytes = read_bytes(path)?;
    let name = path.display().to_string();
    let mut out = Vec::new();
    let mut schemas: BTreeMap<u16, String> = BTreeMap::new();
    // The topic's channel: id, message encoding and schema name.
    let mut channel: Option<(u16, String, String)> = None;
    strict_scan(&bytes, &name, &mut |r| {
        match r {
            Record::Schema { header, .. } => {
                schemas.insert(header.id, header.name);
            }
            Record::Channel(c) if c.topic == topic => {
                let schema = schemas.get(&c.schema_id).cloned().unwrap_or_default();
                channel = Some((c.id, c.message_encoding, schema));
            }
            Record::Message { header, data } => {
                let Some((id, encoding, schema)) = &channel else {
                    return Ok(());
                };
                if header.channel_id != *id {
                    return Ok(());
                }
                let v = decode(encoding, schema, &data).with_context(|| {
                    format!("message {} of {topic} cannot be decoded", header.sequence)
                })?;
                out.push(v);
            }
            _ => {}
        }
        Ok(())
    })?;
    if channel.is_none() {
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
