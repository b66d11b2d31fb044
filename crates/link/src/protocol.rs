//! The wire protocol between the controller and the gondola (docs/protocol.md).
//!
//! One message per line of printable ASCII, NMEA style:
//! `$<TYPE>,<SEQ>[,<FIELD>...]<SEAL>\n`. Text because a hobbyist can read
//! it on a serial monitor and write the gondola side with `Serial.print`.
//! The seal is, in protocol version 2, `#` and the line's MAC (32 hex
//! digits, [`crate::auth`]): only the holder of the link key can write a
//! line the other side acts on. Version 1's seal, `*` and two hex digits of
//! the bytes' XOR, only catches noise (ultrasound boards are electrically
//! noisy and a corrupted motor command must not fly); anyone on the network
//! can forge it, so version 1 is spoken only when asked for (`--insecure`).
//!
//! This module frames and parses lines; [`crate::session`] decides which
//! lines are authentic and fresh.

use std::fmt::Write as _;

use crate::auth::{MacKey, Nonce, TAG_BYTES};

/// Protocol version this build speaks: authenticated sessions.
pub const VERSION: u32 = 2;
/// The unauthenticated version, spoken only with `--insecure`.
pub const INSECURE_VERSION: u32 = 1;

/// Longest line accepted, bytes including `$`, the seal and the newline.
/// The longest version 2 line, a gondola hello with two nonces and a MAC,
/// is 164 bytes with every number at its widest; version 1 lines fit in 96.
pub const MAX_LINE: usize = 192;

/// Bytes a version 2 controller hello is padded to: the gondola answers a
/// hello only with a line no longer than it (QUIC's anti-amplification
/// rule, RFC 9000 section 8.1), and the widest gondola hello is 164 bytes.
pub const HELLO_LINE_BYTES: usize = 176;

/// A message, either direction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Message {
    /// Gondola hello: version, sensor rate, failsafe timeout and thrust.
    GondolaHello {
        /// Protocol version.
        version: u32,
        /// Range readings per second.
        sensor_rate_hz: f64,
        /// The gondola applies `failsafe_command` when no command or
        /// heartbeat has arrived for this long, milliseconds.
        failsafe_timeout_ms: u64,
        /// The failsafe motor command, in [-0.8, 0.8].
        failsafe_command: f64,
        /// Version 2: the controller's nonce it answers, and its own.
        nonces: Option<(Nonce, Nonce)>,
    },
    /// One ultrasound reading: gondola time, range (None: no echo).
    Range {
        /// Gondola clock, milliseconds since boot.
        t_ms: u64,
        /// Range to the floor, millimetres; `None` when no echo came back.
        range_mm: Option<u32>,
    },
    /// Gondola status, about once a second.
    Status {
        /// Gondola clock, milliseconds since boot.
        t_ms: u64,
        /// Battery voltage, millivolts.
        battery_mv: u32,
        /// The motor command in effect.
        command: f64,
        /// Whether the gondola is in failsafe (no command for too long).
        failsafe: bool,
    },
    /// Controller hello: the version it speaks.
    ControllerHello {
        /// Protocol version.
        version: u32,
        /// Version 2: the controller's fresh nonce for the session.
        nonce: Option<Nonce>,
        /// Version 2: `0` characters after the nonce, so that the hello is
        /// at least as long as the gondola's answer ([`HELLO_LINE_BYTES`]):
        /// a replayed hello then never draws more bytes than it costs.
        padding: u8,
    },
    /// Motor command, in [-0.8, 0.8] (the gondola clamps anything else).
    Command {
        /// The command.
        command: f64,
    },
    /// Heartbeat: "still here" when there is no new command to send.
    Heartbeat,
}

/// A message with its sequence number.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Frame {
    /// The sender's sequence number, +1 per message, from 0 at its start.
    pub seq: u64,
    /// The message.
    pub message: Message,
}

/// Why a line was not a message.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum ParseError {
    /// Too long (a lost newline, or garbage).
    #[error("line longer than {MAX_LINE} bytes")]
    TooLong,
    /// No `$` at the start, or no `*CK` or `#MAC` at the end.
    #[error("not framed as $...*CK or $...#MAC: {0}")]
    Framing(String),
    /// The checksum does not match.
    #[error("checksum {got:02X}, computed {want:02X}")]
    Checksum {
        /// In the line.
        got: u8,
        /// Computed over the body.
        want: u8,
    },
    /// Unknown message type.
    #[error("unknown message type `{0}`")]
    UnknownType(String),
    /// A field is missing, extra, or not a number in range.
    #[error("message {kind}: {reason}")]
    Field {
        /// The message type.
        kind: &'static str,
        /// What is wrong.
        reason: String,
    },
}

/// XOR of the bytes (the NMEA checksum).
pub fn checksum(body: &[u8]) -> u8 {
    body.iter().fold(0, |a, b| a ^ b)
}

fn number(v: f64) -> String {
    // Three decimals: commands have no finer meaning, and lines stay short.
    let s = format!("{v:.3}");
    if s == "-0.000" {
        "0.000".into()
    } else {
        s
    }
}

/// What closes a line: the version 1 checksum, or a version 2 MAC.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Seal {
    /// `*` and the XOR of the body's bytes.
    Checksum(u8),
    /// `#` and the body's truncated HMAC.
    Mac([u8; TAG_BYTES]),
}

/// A line split into its body (between `$` and the seal) and its seal,
/// before anything in the body is believed.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Sealed<'a> {
    /// The bytes between `$` and the seal.
    pub body: &'a [u8],
    /// The seal.
    pub seal: Seal,
}

/// The version 1 line for `frame` (checksum seal), newline included.
pub fn encode(frame: &Frame) -> String {
    let body = encode_body(frame);
    let mut line = String::with_capacity(body.len() + 6);
    let _ = writeln!(line, "${body}*{:02X}", checksum(body.as_bytes()));
    line
}

/// The version 2 line for `frame`, sealed with `key`'s MAC, newline included.
pub fn encode_sealed(frame: &Frame, key: &MacKey) -> String {
    let body = encode_body(frame);
    let tag = key.tag(body.as_bytes());
    let mut line = String::with_capacity(body.len() + 2 * TAG_BYTES + 4);
    let _ = write!(line, "${body}#");
    for b in tag {
        let _ = write!(line, "{b:02x}");
    }
    line.push('\n');
    line
}

fn encode_body(frame: &Frame) -> String {
    let seq = frame.seq;
    match frame.message {
        Message::GondolaHello {
            version,
            sensor_rate_hz,
            failsafe_timeout_ms,
            failsafe_command,
            nonces,
        } => {
            let mut body = format!(
                "HI,{seq},{version},{},{failsafe_timeout_ms},{}",
                number(sensor_rate_hz),
                number(failsafe_command)
            );
            if let Some((controller, gondola)) = nonces {
                let _ = write!(body, ",{},{}", controller.to_hex(), gondola.to_hex());
            }
            body
        }
        Message::Range { t_ms, range_mm } => match range_mm {
            Some(mm) => format!("RG,{seq},{t_ms},{mm}"),
            None => format!("RG,{seq},{t_ms},NONE"),
        },
        Message::Status {
            t_ms,
            battery_mv,
            command,
            failsafe,
        } => format!(
            "ST,{seq},{t_ms},{battery_mv},{},{}",
            number(command),
            u8::from(failsafe)
        ),
        Message::ControllerHello {
            version,
            nonce,
            padding,
        } => match nonce {
            Some(n) if padding > 0 => format!(
                "CH,{seq},{version},{},{}",
                n.to_hex(),
                "0".repeat(usize::from(padding))
            ),
            Some(n) => format!("CH,{seq},{version},{}", n.to_hex()),
            None => format!("CH,{seq},{version}"),
        },
        Message::Command { command } => format!("CM,{seq},{}", number(command)),
        Message::Heartbeat => format!("HB,{seq}"),
    }
}

fn field<T: std::str::FromStr>(
    kind: &'static str,
    name: &str,
    text: &str,
) -> Result<T, ParseError> {
    text.parse().map_err(|_| ParseError::Field {
        kind,
        reason: format!("{name} `{text}` is not valid"),
    })
}

fn finite(
    kind: &'static str,
    name: &str,
    text: &str,
    range: (f64, f64),
) -> Result<f64, ParseError> {
    let v: f64 = field(kind, name, text)?;
    if v.is_finite() && v >= range.0 && v <= range.1 {
        Ok(v)
    } else {
        Err(ParseError::Field {
            kind,
            reason: format!("{name} {text} outside [{}, {}]", range.0, range.1),
        })
    }
}

fn arity(kind: &'static str, fields: &[&str], want: usize) -> Result<(), ParseError> {
    if fields.len() == want {
        Ok(())
    } else {
        Err(ParseError::Field {
            kind,
            reason: format!("{} fields, expected {want}", fields.len()),
        })
    }
}

/// Split a line (with or without its newline) into body and seal. Never
/// panics; believes nothing in the body.
pub fn unseal(line: &[u8]) -> Result<Sealed<'_>, ParseError> {
    if line.len() > MAX_LINE {
        return Err(ParseError::TooLong);
    }
    let line = line.strip_suffix(b"\n").unwrap_or(line);
    let line = line.strip_suffix(b"\r").unwrap_or(line);
    let shown = || String::from_utf8_lossy(line).into_owned();
    let inner = line
        .strip_prefix(b"$")
        .ok_or_else(|| ParseError::Framing(shown()))?;
    let at = inner
        .iter()
        .rposition(|b| *b == b'*' || *b == b'#')
        .ok_or_else(|| ParseError::Framing(shown()))?;
    let (body, tail) = (&inner[..at], &inner[at + 1..]);
    let hex_bytes = |want: usize| -> Option<Vec<u8>> {
        let text = std::str::from_utf8(tail).ok()?;
        // Digits only: from_str_radix would also take a sign.
        if text.len() != 2 * want || !text.bytes().all(|b| b.is_ascii_hexdigit()) {
            return None;
        }
        (0..want)
            .map(|k| u8::from_str_radix(text.get(2 * k..2 * k + 2)?, 16).ok())
            .collect()
    };
    let seal = if inner[at] == b'*' {
        Seal::Checksum(hex_bytes(1).ok_or_else(|| ParseError::Framing(shown()))?[0])
    } else {
        let bytes = hex_bytes(TAG_BYTES).ok_or_else(|| ParseError::Framing(shown()))?;
        let mut tag = [0u8; TAG_BYTES];
        tag.copy_from_slice(&bytes);
        Seal::Mac(tag)
    };
    Ok(Sealed { body, seal })
}

/// Parse a version 1 line (with or without its newline): its checksum must
/// hold. Never panics.
pub fn parse(line: &[u8]) -> Result<Frame, ParseError> {
    let sealed = unseal(line)?;
    match sealed.seal {
        Seal::Checksum(got) => {
            let want = checksum(sealed.body);
            if got != want {
                return Err(ParseError::Checksum { got, want });
            }
            parse_body(sealed.body)
        }
        Seal::Mac(_) => Err(ParseError::Framing(
            "a version 2 line (#MAC) needs its session to be checked".into(),
        )),
    }
}

/// Parse a body whose seal has been checked. Never panics.
pub fn parse_body(body: &[u8]) -> Result<Frame, ParseError> {
    if body.len() > MAX_LINE {
        return Err(ParseError::TooLong);
    }
    let shown = || String::from_utf8_lossy(body).into_owned();
    let body = std::str::from_utf8(body).map_err(|_| ParseError::Framing(shown()))?;
    if !body.bytes().all(|b| b.is_ascii_graphic()) {
        return Err(ParseError::Framing(shown()));
    }
    let fields: Vec<&str> = body.split(',').collect();
    let kind = fields[0];
    let seq_text = fields.get(1).copied().unwrap_or("");
    let (name, want_fields): (&'static str, usize) = match kind {
        // Hellos carry nonces in version 2.
        "HI" if fields.len() == 8 => ("HI", 8),
        "HI" => ("HI", 6),
        "RG" => ("RG", 4),
        "ST" => ("ST", 6),
        "CH" if fields.len() == 5 => ("CH", 5),
        "CH" if fields.len() == 4 => ("CH", 4),
        "CH" => ("CH", 3),
        "CM" => ("CM", 3),
        "HB" => ("HB", 2),
        other => return Err(ParseError::UnknownType(other.chars().take(8).collect())),
    };
    arity(name, &fields, want_fields)?;
    let nonce = |text: &str| {
        Nonce::from_hex(text).ok_or_else(|| ParseError::Field {
            kind: name,
            reason: format!("nonce `{text}` is not 32 hex digits"),
        })
    };
    let padding = |text: &str| {
        u8::try_from(text.len())
            .ok()
            .filter(|_| !text.is_empty() && text.bytes().all(|b| b == b'0'))
            .ok_or_else(|| ParseError::Field {
                kind: name,
                reason: "padding is not a run of `0`s".into(),
            })
    };
    let seq: u64 = field(name, "sequence number", seq_text)?;
    let command_range = (blimp_core::COMMAND_MIN, blimp_core::COMMAND_MAX);
    let message = match name {
        "HI" => Message::GondolaHello {
            version: field(name, "version", fields[2])?,
            sensor_rate_hz: finite(name, "sensor rate", fields[3], (0.1, 1000.0))?,
            failsafe_timeout_ms: field(name, "failsafe timeout", fields[4])?,
            failsafe_command: finite(name, "failsafe command", fields[5], command_range)?,
            nonces: if want_fields == 8 {
                Some((nonce(fields[6])?, nonce(fields[7])?))
            } else {
                None
            },
        },
        "RG" => Message::Range {
            t_ms: field(name, "time", fields[2])?,
            range_mm: if fields[3] == "NONE" {
                None
            } else {
                Some(field(name, "range", fields[3])?)
            },
        },
        "ST" => Message::Status {
            t_ms: field(name, "time", fields[2])?,
            battery_mv: field(name, "battery", fields[3])?,
            // The gondola reports what it applies, which it has clamped.
            command: finite(name, "command", fields[4], command_range)?,
            failsafe: match fields[5] {
                "0" => false,
                "1" => true,
                other => {
                    return Err(ParseError::Field {
                        kind: name,
                        reason: format!("failsafe flag `{other}` is not 0 or 1"),
                    })
                }
            },
        },
        "CH" => Message::ControllerHello {
            version: field(name, "version", fields[2])?,
            nonce: if want_fields >= 4 {
                Some(nonce(fields[3])?)
            } else {
                None
            },
            padding: if want_fields == 5 {
                padding(fields[4])?
            } else {
                0
            },
        },
        "CM" => Message::Command {
            command: finite(name, "command", fields[2], (-1e6, 1e6))?,
        },
        _ => Message::Heartbeat,
    };
    Ok(Frame { seq, message })
}

/// What a receiver decided about a frame's sequence number.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Order {
    /// The next one, or later (the gap was lost).
    Fresh,
    /// Seen already.
    Duplicate,
    /// Older than the newest seen.
    Late,
}

/// Counts of what a receiver saw on a link (the type lives in core, where
/// the flight loop's `EnvHealth` carries it too).
pub use blimp_core::LinkCounters;

/// Tracks one sender's sequence numbers and counts what was dropped.
#[derive(Debug, Clone, Default)]
pub struct Receiver {
    newest: Option<u64>,
    recent: std::collections::VecDeque<u64>,
    /// The counts so far.
    pub counters: LinkCounters,
}

impl Receiver {
    /// Forget the sender's numbering (it restarted: a new hello).
    pub fn restart(&mut self) {
        self.newest = None;
        self.recent.clear();
    }

    /// Parse a version 1 line and decide whether to act on it; `None` when
    /// it was dropped (and counted).
    pub fn accept(&mut self, line: &[u8]) -> Option<Message> {
        match parse(line) {
            Ok(frame) => {
                // A hello starts a new numbering.
                if matches!(
                    frame.message,
                    Message::GondolaHello { .. } | Message::ControllerHello { .. }
                ) && frame.seq == 0
                {
                    self.restart();
                }
                self.admit(frame)
            }
            Err(e) => {
                self.count_refused(&e);
                None
            }
        }
    }

    /// Count a line that was not a message.
    pub fn count_refused(&mut self, error: &ParseError) {
        counters_bump(match error {
            ParseError::Checksum { .. } => &mut self.counters.checksum_failures,
            _ => &mut self.counters.malformed,
        });
    }

    /// Decide on an authentic frame by its sequence number: `Some` when it
    /// is the newest yet, `None` (counted) when seen before or older.
    pub fn admit(&mut self, frame: Frame) -> Option<Message> {
        match self.order(frame.seq) {
            Order::Fresh => {
                counters_bump(&mut self.counters.accepted);
                Some(frame.message)
            }
            Order::Duplicate => {
                counters_bump(&mut self.counters.duplicates);
                None
            }
            Order::Late => {
                counters_bump(&mut self.counters.out_of_order);
                None
            }
        }
    }

    fn order(&mut self, seq: u64) -> Order {
        const REMEMBERED: usize = 64;
        let order = match self.newest {
            None => Order::Fresh,
            Some(n) if seq > n => {
                self.counters.lost = self.counters.lost.saturating_add(seq - n - 1);
                Order::Fresh
            }
            Some(_) if self.recent.contains(&seq) => Order::Duplicate,
            Some(_) => Order::Late,
        };
        if order == Order::Fresh {
            self.newest = Some(seq);
            self.recent.push_back(seq);
            if self.recent.len() > REMEMBERED {
                self.recent.pop_front();
            }
        }
        order
    }
}

fn counters_bump(counter: &mut u64) {
    *counter = counter.saturating_add(1);
}

/// Splits a byte stream (serial) or datagrams (UDP) into lines, dropping
/// (and counting) lines longer than [`MAX_LINE`].
#[derive(Debug, Default)]
pub struct LineBuffer {
    pending: Vec<u8>,
    overflowing: bool,
    /// Lines dropped for length.
    pub too_long: u64,
}

impl LineBuffer {
    /// Feed one datagram: it is complete, so a missing final newline is implied.
    pub fn push_datagram(&mut self, datagram: &[u8], out: &mut Vec<Vec<u8>>) {
        self.push(datagram, out);
        if datagram.last() != Some(&b'\n') {
            self.push(b"\n", out);
        }
    }

    /// Feed bytes; complete lines (with their newline) go to `out`.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<Vec<u8>>) {
        for &b in bytes {
            if b == b'\n' {
                if self.overflowing {
                    self.too_long = self.too_long.saturating_add(1);
                } else {
                    self.pending.push(b);
                    out.push(std::mem::take(&mut self.pending));
                }
                self.pending.clear();
                self.overflowing = false;
            } else if !self.overflowing {
                self.pending.push(b);
                if self.pending.len() >= MAX_LINE {
                    self.overflowing = true;
                    self.pending.clear();
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn all_messages() -> Vec<Message> {
        vec![
            Message::GondolaHello {
                version: 1,
                sensor_rate_hz: 10.0,
                failsafe_timeout_ms: 2000,
                failsafe_command: 0.0,
                nonces: None,
            },
            Message::GondolaHello {
                version: 2,
                sensor_rate_hz: 1000.0,
                failsafe_timeout_ms: u64::MAX,
                failsafe_command: -0.8,
                nonces: Some((Nonce([0xab; 16]), Nonce([0x01; 16]))),
            },
            Message::Range {
                t_ms: 123_456,
                range_mm: Some(2013),
            },
            Message::Range {
                t_ms: 7,
                range_mm: None,
            },
            Message::Status {
                t_ms: 99,
                battery_mv: 3712,
                command: -0.25,
                failsafe: true,
            },
            Message::ControllerHello {
                version: 1,
                nonce: None,
                padding: 0,
            },
            Message::ControllerHello {
                version: 2,
                nonce: Some(Nonce([0xfe; 16])),
                padding: 0,
            },
            Message::ControllerHello {
                version: 2,
                nonce: Some(Nonce([0xfe; 16])),
                padding: 60,
            },
            Message::Command { command: 0.8 },
            Message::Heartbeat,
        ]
    }

    #[test]
    fn every_message_round_trips() {
        let key =
            crate::auth::LinkKey::from_bytes([3; 32]).hello_key(crate::auth::Direction::ToGondola);
        for (k, message) in all_messages().into_iter().enumerate() {
            // The widest sequence number makes the longest lines.
            let seq = if k % 2 == 0 { u64::MAX } else { k as u64 };
            let frame = Frame { seq, message };
            let line = encode(&frame);
            assert!(line.len() <= MAX_LINE, "{line}");
            assert_eq!(parse(line.as_bytes()), Ok(frame), "{line}");
            let sealed = encode_sealed(&frame, &key);
            assert!(sealed.len() <= MAX_LINE, "{} bytes: {sealed}", sealed.len());
            let parts = unseal(sealed.as_bytes()).expect("framed");
            let Seal::Mac(tag) = parts.seal else {
                panic!("a version 2 line has a MAC seal: {sealed}");
            };
            assert!(key.verify(parts.body, &tag), "{sealed}");
            assert_eq!(parse_body(parts.body), Ok(frame), "{sealed}");
            assert!(
                parse(sealed.as_bytes()).is_err(),
                "no checksum path for a MAC line"
            );
        }
    }

    #[test]
    fn a_known_line_has_the_documented_checksum() {
        // The example in docs/protocol.md.
        let line = encode(&Frame {
            seq: 42,
            message: Message::Command { command: 0.35 },
        });
        assert_eq!(line, "$CM,42,0.350*20\n");
    }

    #[test]
    fn corrupted_lines_are_refused() {
        let line = encode(&Frame {
            seq: 3,
            message: Message::Range {
                t_ms: 100,
                range_mm: Some(1500),
            },
        });
        let mut bad = line.clone().into_bytes();
        bad[8] ^= 0x01;
        assert!(matches!(parse(&bad), Err(ParseError::Checksum { .. })));
        assert!(
            parse(&line.as_bytes()[..line.len() - 4]).is_err(),
            "truncated"
        );
        assert!(parse(b"$XX,1*00\n").is_err(), "unknown type");
        assert!(parse(b"CM,1,0.1*00\n").is_err(), "no $");
    }

    #[test]
    fn the_receiver_drops_and_counts_duplicates_late_and_lost_frames() {
        let mut rx = Receiver::default();
        let line = |seq| {
            encode(&Frame {
                seq,
                message: Message::Heartbeat,
            })
        };
        for seq in [0, 1, 1, 4, 2, 5] {
            rx.accept(line(seq).as_bytes());
        }
        assert_eq!(rx.counters.accepted, 4, "0, 1, 4, 5");
        assert_eq!(rx.counters.duplicates, 1);
        assert_eq!(rx.counters.out_of_order, 1, "2 after 4");
        assert_eq!(rx.counters.lost, 2, "2 and 3 skipped");
    }

    #[test]
    fn long_lines_are_dropped_and_the_stream_recovers() {
        let mut buffer = LineBuffer::default();
        let mut out = Vec::new();
        buffer.push(&vec![b'x'; 500], &mut out);
        buffer.push(b"\n$HB,1*", &mut out);
        buffer.push(b"00\n", &mut out);
        assert_eq!(buffer.too_long, 1);
        assert_eq!(out, vec![b"$HB,1*00\n".to_vec()]);
    }
}
