//! MAVLink 2 signing timestamps as the signing spec asks a receiver to keep
//! them (mavlink.io, "Message signing", timestamp handling): per stream
//! (link id, system, component) the newest timestamp seen, frames not newer
//! refused; kept across restarts in a small state file beside the link key
//! (ArduPilot keeps its in a parameter), so frames captured before a
//! restart are refused after it; and a timestamp more than a minute ahead
//! of this computer's clock refused too (the spec's margin for a new
//! stream, applied the other way: a forged future stamp would lock out
//! every genuine frame after it).
//!
//! The `mavlink` crate checks each stream's order within one run, but its
//! state starts empty and accepts any stream up to a minute old, which is
//! why a replay into a freshly started vehicle was obeyed. This guard runs
//! after its signature check (a timestamp is believed only once its
//! signature holds).

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant, SystemTime};

use serde::{Deserialize, Serialize};

/// Units of a signing timestamp per second: 10 microseconds.
const UNITS_PER_S: u64 = 100_000;
/// MAVLink signing timestamps count from 1 January 2015, 00:00 UTC.
const EPOCH_2015_UNIX_S: u64 = 1_420_070_400;
/// How far ahead of this computer's clock a timestamp may be: the spec's
/// one minute.
pub const FUTURE_MARGIN_S: u64 = 60;
/// Streams remembered at most (a stream per sender and link); beyond it the
/// oldest stream is forgotten, keeping the file small whatever is sent.
pub const MAX_STREAMS: usize = 256;
/// How often the state file is rewritten while frames arrive, at most: a
/// crash (kill -9, a power cut) may lose this much, so frames of the last
/// half second before it could be replayed once after a restart. A clean
/// stop writes it at once.
pub const SAVE_EVERY: Duration = Duration::from_millis(500);
/// The largest state file read, bytes (256 streams are about 10 kB).
const MAX_STATE_BYTES: u64 = 256 << 10;
const STATE_FORMAT: &str = "blimp-rl MAVLink signing timestamps";

/// A stream: link id, system id, component id.
type Stream = (u8, u8, u8);

/// The state file's content.
#[derive(Debug, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
struct StateFile {
    format: String,
    version: u32,
    /// `[link id, system, component, newest timestamp]` per stream.
    streams: Vec<(u8, u8, u8, u64)>,
}

/// Why the state file could not be read or written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ReplayStateError {
    /// Reading or writing failed.
    #[error("MAVLink signing state {path}")]
    Io {
        /// The file.
        path: PathBuf,
        /// What the system said.
        #[source]
        source: std::io::Error,
    },
    /// The file is not a state file (damaged, or another file).
    #[error("MAVLink signing state {path} is not a blimp-rl signing state file ({reason}); remove it only if no one can have captured this link's frames, since without it frames from before can be replayed once")]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// What the guard says of a signed frame's timestamp.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Newer than anything of its stream (or its stream is new and newer
    /// than anything before this start): accepted.
    Fresh,
    /// Not newer: a replay, or a frame from before a restart.
    Stale,
    /// More than [`FUTURE_MARGIN_S`] ahead of this computer's clock.
    Future,
}

/// This computer's clock as a signing timestamp.
pub fn now_timestamp() -> u64 {
    let unix = SystemTime::now()
        .duration_since(SystemTime::UNIX_EPOCH)
        .unwrap_or_default();
    let since_2015 = unix.saturating_sub(Duration::from_secs(EPOCH_2015_UNIX_S));
    since_2015.as_secs() * UNITS_PER_S + u64::from(since_2015.subsec_micros()) / 10
}

/// The signing timestamps seen, and where they are kept.
#[derive(Debug)]
pub struct ReplayGuard {
    streams: HashMap<Stream, u64>,
    /// The newest timestamp of any stream when this run started: a stream
    /// first seen in this run must be newer.
    floor: u64,
    path: Option<PathBuf>,
    dirty: bool,
    last_saved: Option<Instant>,
}

impl ReplayGuard {
    /// A guard that keeps nothing across runs (no state file: `--insecure`
    /// has no signing, a key from the environment has no file beside it).
    pub fn in_memory() -> ReplayGuard {
        ReplayGuard {
            streams: HashMap::new(),
            floor: 0,
            path: None,
            dirty: false,
            last_saved: None,
        }
    }

    /// The guard kept in `path` (a missing file is a first start).
    pub fn load(path: &Path) -> Result<ReplayGuard, ReplayStateError> {
        let mut guard = ReplayGuard::in_memory();
        guard.path = Some(path.to_path_buf());
        let bytes = match blimp_core::files::read_capped(path, MAX_STATE_BYTES) {
            Ok(bytes) => bytes,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(guard),
            Err(e) if e.kind() == std::io::ErrorKind::InvalidData => {
                return Err(ReplayStateError::Format {
                    path: path.to_path_buf(),
                    reason: format!("longer than {MAX_STATE_BYTES} bytes"),
                })
            }
            Err(source) => {
                return Err(ReplayStateError::Io {
                    path: path.to_path_buf(),
                    source,
                })
            }
        };
        let bad = |reason: String| ReplayStateError::Format {
            path: path.to_path_buf(),
            reason,
        };
        let file: StateFile = serde_json::from_slice(&bytes).map_err(|e| bad(e.to_string()))?;
        if file.format != STATE_FORMAT || file.version != 1 {
            return Err(bad(format!("`{}` version {}", file.format, file.version)));
        }
        if file.streams.len() > MAX_STREAMS {
            return Err(bad(format!("{} streams", file.streams.len())));
        }
        for (link, system, component, timestamp) in file.streams {
            guard.streams.insert((link, system, component), timestamp);
            guard.floor = guard.floor.max(timestamp);
        }
        Ok(guard)
    }

    /// Judge a signed frame's timestamp (its signature already checked) of
    /// `stream`, with this computer's clock at `now` (a signing timestamp);
    /// a fresh one becomes its stream's newest.
    pub fn judge(&mut self, stream: (u8, u8, u8), timestamp: u64, now: u64) -> Verdict {
        if timestamp > now.saturating_add(FUTURE_MARGIN_S * UNITS_PER_S) {
            return Verdict::Future;
        }
        let newest = self.streams.get(&stream).copied().unwrap_or(self.floor);
        if timestamp <= newest {
            return Verdict::Stale;
        }
        if !self.streams.contains_key(&stream) && self.streams.len() >= MAX_STREAMS {
            // Forget the stream heard least recently (the smallest stamp);
            // the floor keeps it from coming back with an old frame.
            if let Some(oldest) = self
                .streams
                .iter()
                .min_by_key(|(_, t)| **t)
                .map(|(s, t)| (*s, *t))
            {
                self.streams.remove(&oldest.0);
                self.floor = self.floor.max(oldest.1);
            }
        }
        self.streams.insert(stream, timestamp);
        self.dirty = true;
        Verdict::Fresh
    }

    /// Write the state file if it changed and [`SAVE_EVERY`] has passed.
    pub fn save_now_and_then(&mut self) -> Result<(), ReplayStateError> {
        if self.last_saved.is_some_and(|at| at.elapsed() < SAVE_EVERY) {
            return Ok(());
        }
        self.save()
    }

    /// Write the state file if it changed (atomically: a reader, or a
    /// crash, sees the previous file or this one).
    pub fn save(&mut self) -> Result<(), ReplayStateError> {
        let Some(path) = &self.path else {
            return Ok(());
        };
        if !self.dirty {
            return Ok(());
        }
        let mut streams: Vec<(u8, u8, u8, u64)> = self
            .streams
            .iter()
            .map(|((l, s, c), t)| (*l, *s, *c, *t))
            .collect();
        streams.sort_unstable();
        let file = StateFile {
            format: STATE_FORMAT.into(),
            version: 1,
            streams,
        };
        let io = |source| ReplayStateError::Io {
            path: path.clone(),
            source,
        };
        let bytes = serde_json::to_vec(&file).map_err(|e| io(std::io::Error::other(e)))?;
        blimp_core::files::write_atomically(path, &bytes).map_err(io)?;
        self.dirty = false;
        self.last_saved = Some(Instant::now());
        Ok(())
    }
}

/// Where the signing state of the key in `key_file` is kept: beside it.
pub fn state_path_for(key_file: &Path) -> PathBuf {
    let mut name = key_file.as_os_str().to_owned();
    name.push(".mavlink-timestamps");
    PathBuf::from(name)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stale_and_future_stamps_are_refused_and_the_state_survives_a_restart() {
        let dir = tempfile::tempdir().expect("a folder");
        let path = dir.path().join("link.key.mavlink-timestamps");
        let now = now_timestamp();
        let mut guard = ReplayGuard::load(&path).expect("a first start");
        let gcs = (0, 255, 190);
        assert_eq!(guard.judge(gcs, now - 100, now), Verdict::Fresh);
        assert_eq!(guard.judge(gcs, now - 100, now), Verdict::Stale, "a replay");
        assert_eq!(guard.judge(gcs, now - 200, now), Verdict::Stale, "older");
        assert_eq!(guard.judge(gcs, now + 10, now), Verdict::Fresh);
        assert_eq!(
            guard.judge(gcs, now + 61 * UNITS_PER_S, now),
            Verdict::Future
        );
        guard.save().expect("saved");
        // A restart: frames captured before it are refused on every
        // stream, new ones too, fresh ones pass.
        let mut again = ReplayGuard::load(&path).expect("loads");
        assert_eq!(again.judge(gcs, now - 50, now), Verdict::Stale);
        assert_eq!(again.judge((0, 255, 230), now, now), Verdict::Stale);
        assert_eq!(again.judge(gcs, now + 20, now), Verdict::Fresh);
        // A damaged file is named, not silently reset.
        std::fs::write(&path, b"{\"format\":1").expect("write");
        let e = ReplayGuard::load(&path).expect_err("damaged");
        assert!(e.to_string().contains("mavlink-timestamps"), "{e}");
    }

    #[test]
    fn the_streams_kept_are_bounded_and_a_forgotten_one_cannot_come_back_old() {
        let mut guard = ReplayGuard::in_memory();
        let now = now_timestamp();
        for k in 0..(MAX_STREAMS as u64 + 10) {
            let stream = ((k / 256) as u8, (k % 256) as u8, 1);
            assert_eq!(guard.judge(stream, now - 10_000 + k, now), Verdict::Fresh);
        }
        assert!(guard.streams.len() <= MAX_STREAMS);
        assert_eq!(guard.judge((0, 0, 1), now - 10_000, now), Verdict::Stale);
    }

    #[test]
    fn the_clock_is_a_signing_timestamp() {
        // 2026 is about 11 years after 2015: 3.5e13 units of 10 us.
        let t = now_timestamp();
        assert!(t > 3.4e13 as u64 && t < 2.0e14 as u64, "{t}");
    }
}
