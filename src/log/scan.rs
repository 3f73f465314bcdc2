//! One pass over an MCAP file's records that trusts nothing in it: every record length is
//! bounded before anything is allocated, chunk CRCs are checked before a chunk's records are
//! handed out, and (in [`Mode::Strict`]) the data and summary section CRCs too.

use mcap::records::Record;
use mcap::sans_io::linear_reader::{LinearReadEvent, LinearReader, LinearReaderOptions};

/// The longest record accepted, in bytes: armlab's own records are at most one chunk (about
/// 1 MiB decompressed); a length field past 64 MiB is corruption, not data.
pub const RECORD_LIMIT: usize = 64 << 20;

/// How much of a file a scan demands.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Mode {
    /// A finalised log: end magic, footer, and every CRC (chunks, data section, summary).
    Strict,
    /// Whatever can be read: no end magic needed, chunk CRCs still checked, stops at the first
    /// record that is cut off or corrupt.
    Salvage,
}

/// How a scan ended.
#[derive(Clone, Debug, PartialEq)]
pub struct ScanEnd {
    /// Bytes of the file handed to the reader when it stopped.
    pub bytes_read: u64,
    /// Why it stopped before the end, if it did: `None` is a clean end.
    pub error: Option<ScanError>,
}

/// Why a scan stopped early.
#[derive(Clone, Debug, PartialEq)]
pub enum ScanError {
    /// The file ends in the middle of a record, or before its footer.
    Truncated,
    /// Bytes that are not a valid MCAP record (bad magic, CRC, length or content).
    Corrupt(String),
    /// The visitor refused a record.
    Visitor(String),
}

impl std::fmt::Display for ScanError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            ScanError::Truncated => f.write_str("the file ends before its footer"),
            ScanError::Corrupt(why) | ScanError::Visitor(why) => f.write_str(why),
        }
    }
}

fn options(mode: Mode) -> LinearReaderOptions {
    let strict = mode == Mode::Strict;
    LinearReaderOptions::default()
        .with_skip_end_magic(!strict)
        .with_check_finishes_after_end_magic(strict)
        .with_emit_chunks(false)
        .with_prevalidate_chunk_crcs(true)
        .with_validate_chunk_crcs(true)
        .with_validate_data_section_crc(strict)
        .with_validate_summary_section_crc(strict)
        .with_record_length_limit(RECORD_LIMIT)
}

/// Read `bytes` record by record (chunks opened), handing each to `visit`.
pub fn scan(
    bytes: &[u8],
    mode: Mode,
    visit: &mut dyn FnMut(Record<'_>) -> anyhow::Result<()>,
) -> ScanEnd {
    let mut reader = LinearReader::new_with_options(options(mode));
    let mut fed = 0usize;
    let stop = |fed: usize, error| ScanEnd {
        bytes_read: fed as u64,
        error: Some(error),
    };
    while let Some(event) = reader.next_event() {
        match event {
            Ok(LinearReadEvent::ReadRequest(need)) => {
                let n = need.min(bytes.len() - fed);
                reader.insert(n).copy_from_slice(&bytes[fed..fed + n]);
                reader.notify_read(n);
                fed += n;
            }
            Ok(LinearReadEvent::Record { data, opcode }) => {
                let record = match mcap::parse_record(opcode, data) {
                    Ok(r) => r,
                    Err(e) => return stop(fed, ScanError::Corrupt(e.to_string())),
                };
                if let Err(e) = visit(record) {
                    return stop(fed, ScanError::Visitor(format!("{e:#}")));
                }
            }
            Err(mcap::McapError::UnexpectedEof) => return stop(fed, ScanError::Truncated),
            Err(e) => return stop(fed, ScanError::Corrupt(e.to_string())),
        }
    }
    ScanEnd {
        bytes_read: fed as u64,
        error: None,
    }
}
