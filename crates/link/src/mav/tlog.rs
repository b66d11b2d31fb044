//! A telemetry log of a MAVLink link, as MAVProxy writes it (`.tlog`):
//! every frame, both ways, each after the time it was sent or taken in
//! as 8 bytes of big-endian microseconds since the Unix epoch. pymavlink
//! (`mavutil.mavlink_connection("flight.tlog")`), MAVExplorer and Mission
//! Planner read it. Written as the flight goes, whole frames flushed at
//! least every [`FLUSH_EVERY`]; a log that cannot be written stops being
//! written and says why at the end (the flight goes on).

use std::fs::File;
use std::io::{BufWriter, Write as _};
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime, UNIX_EPOCH};

use serde::{Deserialize, Serialize};

/// The longest wall time a logged frame waits in memory.
pub const FLUSH_EVERY: Duration = Duration::from_millis(200);

/// What a telemetry log holds, for the flight's summary.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct TlogCounts {
    /// The log file.
    pub path: PathBuf,
    /// Frames we sent.
    pub frames_sent: u64,
    /// Frames we took in (whole, checked and, with a key, signed).
    pub frames_received: u64,
    /// Why the log stopped being written, if it did.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub error: Option<String>,
}

/// The open log.
pub struct Tlog {
    writer: Option<BufWriter<File>>,
    counts: TlogCounts,
    last_flush: Instant,
}

impl Tlog {
    /// A new log at `path` (created, or truncated).
    pub fn create(path: &Path) -> std::io::Result<Tlog> {
        Ok(Tlog {
            writer: Some(BufWriter::new(File::create(path)?)),
            counts: TlogCounts {
                path: path.to_path_buf(),
                ..TlogCounts::default()
            },
            last_flush: Instant::now(),
        })
    }

    /// A frame we sent, now.
    pub fn sent(&mut self, frame: &[u8]) {
        if self.write(frame) {
            self.counts.frames_sent += 1;
        }
    }

    /// A frame we took in, now.
    pub fn received(&mut self, frame: &[u8]) {
        if self.write(frame) {
            self.counts.frames_received += 1;
        }
    }

    fn write(&mut self, frame: &[u8]) -> bool {
        let Some(w) = self.writer.as_mut() else {
            return false;
        };
        let micros = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(0, |d| u64::try_from(d.as_micros()).unwrap_or(u64::MAX));
        // One write of stamp and frame together: the kernel gets whole records.
        let mut record = Vec::with_capacity(8 + frame.len());
        record.extend_from_slice(&micros.to_be_bytes());
        record.extend_from_slice(frame);
        let written = w.write_all(&record);
        let flushed = if self.last_flush.elapsed() >= FLUSH_EVERY {
            self.last_flush = Instant::now();
            w.flush()
        } else {
            Ok(())
        };
        match written.and(flushed) {
            Ok(()) => true,
            Err(e) => {
                self.fail(e);
                false
            }
        }
    }

    fn fail(&mut self, e: std::io::Error) {
        self.writer = None;
        self.counts
            .error
            .get_or_insert_with(|| format!("cannot write {}: {e}", self.counts.path.display()));
    }

    /// Flush and sync what was logged (at the end of a flight).
    pub fn finish(&mut self) {
        if let Some(w) = self.writer.as_mut() {
            if let Err(e) = w.flush().and_then(|()| w.get_ref().sync_data()) {
                self.fail(e);
            }
        }
    }

    /// What the log holds.
    pub fn counts(&self) -> &TlogCounts {
        &self.counts
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_frame_follows_its_big_endian_microsecond_stamp() {
        let dir = tempfile::tempdir().expect("temp");
        let path = dir.path().join("flight.tlog");
        let mut log = Tlog::create(&path).expect("created");
        let before = SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .expect("after 1970")
            .as_micros() as u64;
        log.sent(&[0xFD, 1, 2]);
        log.received(&[0xFE, 3]);
        log.finish();
        let bytes = std::fs::read(&path).expect("read");
        assert_eq!(bytes.len(), 8 + 3 + 8 + 2);
        let stamp = u64::from_be_bytes(bytes[..8].try_into().expect("8 bytes"));
        assert!(
            stamp >= before && stamp < before + 10_000_000,
            "{stamp} {before}"
        );
        assert_eq!(&bytes[8..11], &[0xFD, 1, 2]);
        assert_eq!(&bytes[19..], &[0xFE, 3]);
        assert_eq!(
            (log.counts().frames_sent, log.counts().frames_received),
            (1, 1)
        );
    }
}
