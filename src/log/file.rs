//! The file under an MCAP log: buffered, written to `NAME.partial` beside its final name, and
//! renamed over it only once the log is finalised, so that a failure never leaves a broken file
//! under the final name and never destroys a good old one.
//!
//! Every flush (the writer flushes a chunk at least every `flush_every_s` simulated seconds)
//! hands the data to the operating system, so a killed process loses at most that much; at most
//! once per wall-clock second a flush also syncs the file to disk, which bounds what a power loss
//! takes. `armlab recover` rewrites what a killed run left in `NAME.partial` into a valid log.

use std::fs::File;
use std::io::{BufWriter, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

/// Where a log is written until it is finalised: `NAME.partial` beside `NAME`.
pub fn partial_path(path: &Path) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(".partial");
    path.with_file_name(name)
}

/// How often a flush also syncs to disk, at most.
const SYNC_INTERVAL: Duration = Duration::from_secs(1);

/// A buffered file that syncs to disk on flush, at most once per [`SYNC_INTERVAL`].
pub struct LogFile {
    out: BufWriter<File>,
    last_sync: Instant,
    /// Where it is written until committed.
    temp: PathBuf,
}

impl LogFile {
    /// Create the partial file for the log `path` ([`partial_path`]).
    pub fn create(path: &Path) -> std::io::Result<Self> {
        Self::create_temp(&partial_path(path))
    }

    /// Create a log written at `temp` until it is committed.
    pub fn create_temp(temp: &Path) -> std::io::Result<Self> {
        let file = File::create(temp)?;
        Ok(Self {
            out: BufWriter::with_capacity(1 << 16, file),
            last_sync: Instant::now(),
            temp: temp.to_path_buf(),
        })
    }

    /// Flush, sync to disk, and rename the file to `path`.
    pub fn commit(self, path: &Path) -> std::io::Result<()> {
        let file = self.out.into_inner().map_err(|e| e.into_error())?;
        file.sync_all()?;
        drop(file);
        std::fs::rename(&self.temp, path)
    }
}

/// Remove the partial file of `path`, after a failure (it holds an unfinished log).
pub fn discard(path: &Path) {
    let _ = std::fs::remove_file(partial_path(path));
}

impl Write for LogFile {
    fn write(&mut self, buf: &[u8]) -> std::io::Result<usize> {
        self.out.write(buf)
    }

    fn write_all(&mut self, buf: &[u8]) -> std::io::Result<()> {
        self.out.write_all(buf)
    }

    fn flush(&mut self) -> std::io::Result<()> {
        self.out.flush()?;
        if self.last_sync.elapsed() >= SYNC_INTERVAL {
            self.out.get_ref().sync_data()?;
            self.last_sync = Instant::now();
        }
        Ok(())
    }
}

impl Seek for LogFile {
    fn seek(&mut self, pos: SeekFrom) -> std::io::Result<u64> {
        self.out.seek(pos)
    }
}
