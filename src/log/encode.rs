//! The writer thread: it writes every message of the run (encoded by [`super::message`]),
//! compresses and writes the MCAP file, and finalises it when the sink closes.

use super::chunked::ChunkedWriter;
use super::file::LogFile;
use super::message::{Encoder, channel, channels_for, nanos};
use super::summary_metadata;
use super::writer::{Msg, Setup};
use crate::sim::Record;
use mcap::WriteOptions;
use mcap::records::Metadata;
use std::sync::mpsc::{Receiver, SyncSender};

pub(super) use super::message::event_row;

/// The MCAP writer and the per-channel state.
struct Out {
    mcap: ChunkedWriter<LogFile>,
    channel: [u16; 8],
    sequence: [u32; 8],
}

impl Out {
    /// Write `data` as the next message of channel `c`, at log time `ns`.
    fn put(&mut self, c: usize, ns: u64, data: &[u8]) -> anyhow::Result<()> {
        self.mcap
            .message(self.channel[c], self.sequence[c], ns, data)?;
        self.sequence[c] += 1;
        Ok(())
    }
}

/// The file and the message encoder, owned by the writer thread.
pub(super) struct LogWriter<const N: usize> {
    out: Out,
    encoder: Encoder<N>,
}

/// How the `mcap` crate writes the logs `armlab recover` makes, as [`ChunkedWriter`] writes a
/// run's: `role` names the writer (`"recover "`).
///
/// Chunks are not compressed. The messages are protobuf, mostly doubles, which zstd (level 1)
/// shrinks by only 1.8× and lz4 by 1.6×, while compressing them cost the writer thread more than
/// all the rest of its work (callgrind: 20 k of 35 k instructions per logged instant with zstd;
/// 12 k in all uncompressed). On the shared 2-core machine, in back-to-back `armlab bench`
/// runs, the 1 kHz logged loop ran at 0.56× the unlogged one with zstd, 0.60× with lz4 and 0.76×
/// uncompressed. The files are 1.8× those with zstd.
pub(super) fn write_options(role: &str) -> WriteOptions {
    WriteOptions::new().compression(None).library(format!(
        "armlab/{} {role}{}",
        env!("CARGO_PKG_VERSION"),
        mcap::LIBRARY_IDENTIFIER
    ))
}

impl<const N: usize> LogWriter<N> {
    /// Start the file: header, metadata, schemas and channels, and the `/scene` message.
    pub(super) fn new(out: LogFile, setup: &Setup) -> anyhow::Result<Self> {
        let library = format!("armlab/{}", env!("CARGO_PKG_VERSION"));
        let mut mcap = ChunkedWriter::new(out, &library)?;
        // Metadata first: each one closes the open chunk, and here there is none yet.
        for m in &setup.metadata {
            mcap.write_metadata(m)?;
        }
        let mut channel = [0u16; 8];
        for (i, c) in channels_for::<N>(&setup.drawing)?.iter().enumerate() {
            let schema_id = mcap.add_schema(&c.schema_name, &c.schema_encoding, &c.schema)?;
            channel[i] = mcap.add_channel(schema_id, c.topic, &c.message_encoding)?;
        }
        let mut w = Self {
            out: Out {
                mcap,
                channel,
                sequence: [0; 8],
            },
            encoder: Encoder::new(&setup.drawing),
        };
        let scene = w.encoder.scene(&setup.path_xy)?;
        w.out.put(channel::SCENE, 0, scene)?;
        Ok(w)
    }

    /// One control instant: a message on every record topic, then `/tf`.
    fn record(&mut self, r: &Record<N>) -> anyhow::Result<()> {
        let ns = nanos(r.t_s);
        let out = &mut self.out;
        self.encoder.record(r, |c, data| out.put(c, ns, data))
    }

    /// The thread's loop: write messages until the channel closes, then finalise the file and
    /// hand it back to be committed under its final name.
    pub(super) fn run(
        mut self,
        rx: Receiver<Msg<N>>,
        spare: SyncSender<Vec<Record<N>>>,
    ) -> anyhow::Result<LogFile> {
        let mut finished = false;
        let result = rx
            .iter()
            .try_for_each(|msg| self.handle(msg, &mut finished, &spare));
        drop(rx);
        if result.is_ok() && !finished {
            // Dropped without `finish` (an error or a panic): say so in the file.
            let _ = self.out.mcap.write_metadata(&Metadata {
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
            Msg::Event(row) => {
                let data = self.encoder.event(&row);
                self.out.put(channel::EVENTS, nanos(row.t), data)
            }
            Msg::Flush => {
                // End the open chunk and hand everything to the operating system.
                self.out.mcap.flush()?;
                Ok(())
            }
            Msg::Finish(summary) => {
                *finished = true;
                self.out.mcap.write_metadata(&Metadata {
                    name: "summary".into(),
                    metadata: summary_metadata(&summary),
                })?;
                Ok(())
            }
        }
    }

    /// Write the summary section and footer; the file is the caller's to commit.
    fn finalise(mut self) -> anyhow::Result<LogFile> {
        self.out.mcap.finish()?;
        Ok(self.out.mcap.into_inner())
    }
}
