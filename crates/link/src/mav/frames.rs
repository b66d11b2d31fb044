//! MAVLink frames off the wire and onto it: finding frames in a byte stream
//! or a datagram, checking their CRC and (with a key) their signature, and
//! counting everything dropped; numbering and signing what goes out.
//!
//! The `mavlink` crate decodes and encodes the messages. Its readers skip
//! bad frames without a word, and a link must count them (a noisy radio, a
//! stranger on the network, a board speaking another dialect), so the frame
//! boundaries are found here, by hand, after the MAVLink serialisation
//! guide's layout: v1 `FE len seq sys comp id payload crc`, v2 `FD len
//! incompat compat seq sys comp id(3) payload crc [signature(13)]`.

use mavlink::dialects::ardupilotmega::MavMessage;
use mavlink::{
    calculate_crc, MAVLinkV2MessageRaw, MavHeader, MavlinkVersion, Message, SigningConfig,
    SigningData,
};
use serde::{Deserialize, Serialize};

use super::replay::{now_timestamp, ReplayGuard, ReplayStateError, Verdict};

/// First byte of a MAVLink 1 frame.
const STX_V1: u8 = 0xFE;
/// First byte of a MAVLink 2 frame.
const STX_V2: u8 = 0xFD;
/// MAVLink 1: STX, length, sequence, system, component, message id.
const V1_HEADER: usize = 6;
/// MAVLink 2: STX, length, two flag bytes, sequence, system, component,
/// three bytes of message id.
const V2_HEADER: usize = 10;
/// Both versions end the frame (before any signature) with a 16-bit CRC.
const CRC_BYTES: usize = 2;
/// A signed MAVLink 2 frame carries link id, 6-byte timestamp, 6-byte signature.
const SIGNATURE_BYTES: usize = 13;
/// The one incompatibility flag MAVLink 2 defines: the frame is signed. A
/// frame with any other set cannot be understood and is dropped (the
/// serialisation guide's rule).
const IFLAG_SIGNED: u8 = 0x01;
/// The longest frame: a signed MAVLink 2 frame with 255 bytes of payload.
pub const MAX_FRAME: usize = V2_HEADER + 255 + CRC_BYTES + SIGNATURE_BYTES;

/// What the frame reader accepted and dropped, by reason.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct FrameCounters {
    /// Frames that passed every check and decoded.
    pub accepted: u64,
    /// Bytes outside any frame (line noise, another protocol).
    pub junk_bytes: u64,
    /// Frames cut short (a datagram that ended mid-frame), with an unknown
    /// incompatibility flag, or whose payload does not decode.
    pub malformed: u64,
    /// Frames whose CRC did not match.
    pub checksum_failures: u64,
    /// Frames of a message this dialect does not know (their CRC cannot be
    /// checked, so they are not believed).
    pub unknown_messages: u64,
    /// With signing on: frames without a signature (MAVLink 1 included).
    pub unsigned: u64,
    /// With signing on: frames whose signature is wrong, or whose timestamp
    /// is not newer than the last of their stream within this run.
    pub bad_signatures: u64,
    /// With signing on: signed frames whose timestamp is older than any
    /// seen before this run (frames captured before a restart, replayed),
    /// or more than a minute ahead of this computer's clock.
    #[serde(default)]
    pub replayed: u64,
    /// Frames from a system other than the peer's, dropped (counted by
    /// the side that knows who its peer is).
    pub other_systems: u64,
    /// Sequence numbers the peer skipped: frames that never arrived.
    pub lost: u64,
}

/// A frame that passed every check.
#[derive(Debug, Clone)]
pub struct Frame {
    /// Sender and sequence number.
    pub header: MavHeader,
    /// MAVLink 1 or 2.
    pub version: MavlinkVersion,
    /// The message.
    pub message: MavMessage,
}

/// Why one candidate frame was dropped.
enum Drop {
    /// An incompatibility flag this side does not know (checked before the
    /// CRC: the start byte may be noise).
    UnknownFlags,
    /// Whole and checked, but its payload does not decode.
    Undecodable,
    Checksum,
    Unknown,
    Unsigned,
    BadSignature,
    Replayed,
}

/// Signing of one direction of a link.
fn signing(secret: Option<[u8; 32]>) -> Option<SigningData> {
    // Link id 0: one link between two systems. Outgoing frames are signed;
    // incoming unsigned ones are refused.
    secret.map(|key| SigningData::from_config(SigningConfig::new(key, 0, true, false)))
}

/// Finds, checks and decodes frames; counts the rest.
pub struct FrameReader {
    /// Bytes of a frame not yet complete (a stream split mid-frame). At
    /// most one frame long: anything that cannot start a frame is dropped
    /// as it comes.
    pending: Vec<u8>,
    signing: Option<SigningData>,
    /// The signing timestamps seen (this run's, and any kept before it).
    replay: ReplayGuard,
    counters: FrameCounters,
    /// With recording on, the bytes of every accepted frame since the
    /// last [`FrameReader::take_recorded`] (for a telemetry log).
    recorded: Option<Vec<Vec<u8>>>,
}

impl FrameReader {
    /// Keep the bytes of every accepted frame, for [`FrameReader::take_recorded`].
    pub fn record(&mut self) {
        self.recorded.get_or_insert_with(Vec::new);
    }

    /// The accepted frames' bytes since the last call (none unless recording).
    pub fn take_recorded(&mut self) -> Vec<Vec<u8>> {
        self.recorded
            .as_mut()
            .map(std::mem::take)
            .unwrap_or_default()
    }

    /// A reader that, with `secret`, accepts signed MAVLink 2 frames only;
    /// its signing timestamps are this run's alone.
    pub fn new(secret: Option<[u8; 32]>) -> FrameReader {
        FrameReader::with_replay_guard(secret, ReplayGuard::in_memory())
    }

    /// A reader that, with `secret`, accepts signed MAVLink 2 frames only,
    /// and only those newer than every timestamp `replay` has kept.
    pub fn with_replay_guard(secret: Option<[u8; 32]>, replay: ReplayGuard) -> FrameReader {
        FrameReader {
            pending: Vec::with_capacity(2 * MAX_FRAME),
            signing: signing(secret),
            replay,
            counters: FrameCounters::default(),
            recorded: None,
        }
    }

    /// Keep the signing timestamps seen (now and then while frames arrive;
    /// see [`ReplayGuard::save_now_and_then`]).
    pub fn keep_timestamps(&mut self) -> Result<(), ReplayStateError> {
        self.replay.save_now_and_then()
    }

    /// Keep the signing timestamps seen, now (at a clean stop).
    pub fn keep_timestamps_now(&mut self) -> Result<(), ReplayStateError> {
        self.replay.save()
    }

    /// What was accepted and dropped so far.
    pub fn counters(&self) -> FrameCounters {
        self.counters
    }

    /// Count frames from systems other than the peer's (the caller knows
    /// who its peer is).
    pub fn count_other_system(&mut self) {
        self.counters.other_systems = self.counters.other_systems.saturating_add(1);
    }

    /// Count `n` frames the peer numbered but that never arrived.
    pub fn count_lost(&mut self, n: u64) {
        self.counters.lost = self.counters.lost.saturating_add(n);
    }

    /// Bytes of a stream (a serial line): frames may continue in the next call.
    pub fn push(&mut self, bytes: &[u8], out: &mut Vec<Frame>) {
        self.pending.extend_from_slice(bytes);
        self.scan(out, false);
    }

    /// One datagram: frames never span datagrams, so a frame it leaves
    /// unfinished is malformed, and the bytes after its start byte are
    /// searched again (a noise byte that looked like a start must not hide
    /// the frames behind it).
    pub fn push_datagram(&mut self, datagram: &[u8], out: &mut Vec<Frame>) {
        self.pending.clear();
        self.pending.extend_from_slice(datagram);
        self.scan(out, true);
        self.pending.clear();
    }

    /// Take every frame out of `pending`; at the end of a datagram
    /// (`whole`) nothing can complete later.
    fn scan(&mut self, out: &mut Vec<Frame>, whole: bool) {
        let mut at = 0;
        while at < self.pending.len() {
            let rest = &self.pending[at..];
            let Some(start) = rest.iter().position(|b| *b == STX_V1 || *b == STX_V2) else {
                self.counters.junk_bytes =
                    self.counters.junk_bytes.saturating_add(rest.len() as u64);
                at = self.pending.len();
                break;
            };
            self.counters.junk_bytes = self.counters.junk_bytes.saturating_add(start as u64);
            at += start;
            let rest = &self.pending[at..];
            let length = frame_length(rest).filter(|length| rest.len() >= *length);
            let Some(length) = length else {
                if !whole {
                    // The frame may complete with the next bytes.
                    break;
                }
                self.counters.malformed = self.counters.malformed.saturating_add(1);
                at += 1;
                continue;
            };
            match check(&rest[..length], self.signing.as_ref(), &mut self.replay) {
                Ok(frame) => {
                    self.counters.accepted = self.counters.accepted.saturating_add(1);
                    if let Some(recorded) = self.recorded.as_mut() {
                        recorded.push(rest[..length].to_vec());
                    }
                    out.push(frame);
                    at += length;
                }
                Err(why) => {
                    let c = &mut self.counters;
                    let counter = match why {
                        Drop::UnknownFlags | Drop::Undecodable => &mut c.malformed,
                        Drop::Checksum => &mut c.checksum_failures,
                        Drop::Unknown => &mut c.unknown_messages,
                        Drop::Unsigned => &mut c.unsigned,
                        Drop::BadSignature => &mut c.bad_signatures,
                        Drop::Replayed => &mut c.replayed,
                    };
                    *counter = counter.saturating_add(1);
                    at += match why {
                        // A frame with a good CRC is a real frame (MAVLink's
                        // readers consume it whole too): skipped whole.
                        Drop::Unsigned | Drop::BadSignature | Drop::Replayed => length,
                        // The start byte may have been noise and a real
                        // frame may begin inside: look again one byte on.
                        // A good CRC over a payload that does not decode is
                        // likelier a chance match (1 in 65,536) than a real
                        // frame, so it is searched too.
                        Drop::Checksum | Drop::Unknown | Drop::UnknownFlags | Drop::Undecodable => {
                            1
                        }
                    };
                }
            }
        }
        self.pending.drain(..at.min(self.pending.len()));
    }
}

/// The whole length of the frame `bytes` starts (with its start byte), once
/// enough of its header is there to tell.
fn frame_length(bytes: &[u8]) -> Option<usize> {
    match *bytes.first()? {
        STX_V1 => Some(V1_HEADER + usize::from(*bytes.get(1)?) + CRC_BYTES),
        STX_V2 => {
            let payload = usize::from(*bytes.get(1)?);
            let signed = bytes.get(2)? & IFLAG_SIGNED != 0;
            Some(V2_HEADER + payload + CRC_BYTES + if signed { SIGNATURE_BYTES } else { 0 })
        }
        _ => None,
    }
}

/// Check one whole candidate frame and decode it.
fn check(
    frame: &[u8],
    signing: Option<&SigningData>,
    replay: &mut ReplayGuard,
) -> Result<Frame, Drop> {
    let (version, header_len, message_id, header) = if frame[0] == STX_V2 {
        if frame[2] & !IFLAG_SIGNED != 0 {
            return Err(Drop::UnknownFlags);
        }
        let id = u32::from_le_bytes([frame[7], frame[8], frame[9], 0]);
        let header = MavHeader {
            sequence: frame[4],
            system_id: u32::from(frame[5]),
            component_id: frame[6],
        };
        (MavlinkVersion::V2, V2_HEADER, id, header)
    } else {
        let header = MavHeader {
            sequence: frame[2],
            system_id: u32::from(frame[3]),
            component_id: frame[4],
        };
        (MavlinkVersion::V1, V1_HEADER, u32::from(frame[5]), header)
    };
    if MavMessage::default_message_from_id(message_id).is_none() {
        return Err(Drop::Unknown);
    }
    let payload_end = header_len + usize::from(frame[1]);
    let crc = u16::from_le_bytes([frame[payload_end], frame[payload_end + 1]]);
    if calculate_crc(&frame[1..payload_end], MavMessage::extra_crc(message_id)) != crc {
        return Err(Drop::Checksum);
    }
    if let Some(signing) = signing {
        if version == MavlinkVersion::V1 || frame[2] & IFLAG_SIGNED == 0 {
            return Err(Drop::Unsigned);
        }
        let mut raw = MAVLinkV2MessageRaw::new();
        raw.as_mut_slice()[..frame.len()].copy_from_slice(frame);
        if !signing.verify_signature(&raw) {
            return Err(Drop::BadSignature);
        }
        // The signature holds, so its timestamp is the sender's: link id,
        // then six bytes of timestamp, little-endian.
        let at = frame.len() - SIGNATURE_BYTES;
        let mut stamp = [0u8; 8];
        stamp[..6].copy_from_slice(&frame[at + 1..at + 7]);
        let stream = (frame[at], frame[5], frame[6]);
        match replay.judge(stream, u64::from_le_bytes(stamp), now_timestamp()) {
            Verdict::Fresh => {}
            Verdict::Stale | Verdict::Future => return Err(Drop::Replayed),
        }
    }
    let message = MavMessage::parse(version, message_id, &frame[header_len..payload_end])
        .map_err(|_| Drop::Undecodable)?;
    Ok(Frame {
        header,
        version,
        message,
    })
}

/// Numbers, serialises and (with a key) signs outgoing frames, always
/// MAVLink 2.
pub struct FrameWriter {
    system_id: u8,
    component_id: u8,
    sequence: u8,
    signing: Option<SigningData>,
}

impl FrameWriter {
    /// Frames from `system_id`/`component_id`, signed with `secret` if given.
    pub fn new(system_id: u8, component_id: u8, secret: Option<[u8; 32]>) -> FrameWriter {
        FrameWriter {
            system_id,
            component_id,
            sequence: 0,
            signing: signing(secret),
        }
    }

    /// The next frame carrying `message`.
    pub fn encode(&mut self, message: &MavMessage) -> Vec<u8> {
        let header = MavHeader {
            system_id: u32::from(self.system_id),
            component_id: self.component_id,
            sequence: self.sequence,
        };
        self.sequence = self.sequence.wrapping_add(1);
        let mut raw = MAVLinkV2MessageRaw::new();
        match &self.signing {
            Some(signing) => {
                raw.serialize_message_for_signing(header, message);
                signing.sign_message(&mut raw);
            }
            None => raw.serialize_message(header, message),
        }
        raw.raw_bytes().to_vec()
    }
}

/// Counts a peer's sequence gaps: MAVLink numbers each sender's frames
/// 0..=255 and wraps.
#[derive(Debug, Clone, Copy, Default)]
pub struct SequenceGaps {
    last: Option<u8>,
}

impl SequenceGaps {
    /// Frames skipped before `sequence` (0 for the next in turn, and for
    /// the first one heard).
    pub fn skipped(&mut self, sequence: u8) -> u64 {
        let gap = self
            .last
            .map_or(0, |last| sequence.wrapping_sub(last).wrapping_sub(1));
        self.last = Some(sequence);
        // A repeated or reordered frame looks like a gap of nearly a whole
        // wrap; a gap over half the range is taken as that, not as loss.
        if gap > 127 {
            0
        } else {
            u64::from(gap)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mavlink::dialects::ardupilotmega::{
        MavAutopilot, MavModeFlag, MavState, MavType, HEARTBEAT_DATA,
    };

    fn heartbeat() -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 1,
            mavtype: MavType::MAV_TYPE_AIRSHIP,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        })
    }

    fn read_all(reader: &mut FrameReader, bytes: &[u8]) -> Vec<Frame> {
        let mut out = Vec::new();
        reader.push(bytes, &mut out);
        out
    }

    #[test]
    fn frames_round_trip_through_a_stream_split_anywhere() {
        let mut writer = FrameWriter::new(1, 1, None);
        let mut bytes = b"noise".to_vec();
        for _ in 0..3 {
            bytes.extend(writer.encode(&heartbeat()));
        }
        for split in 0..bytes.len() {
            let mut reader = FrameReader::new(None);
            let mut frames = read_all(&mut reader, &bytes[..split]);
            frames.extend(read_all(&mut reader, &bytes[split..]));
            assert_eq!(frames.len(), 3, "split at {split}");
            assert_eq!(
                frames.iter().map(|f| f.header.sequence).collect::<Vec<_>>(),
                [0, 1, 2]
            );
            assert!(matches!(frames[0].message, MavMessage::HEARTBEAT(_)));
            assert_eq!(reader.counters().junk_bytes, 5);
        }
    }

    #[test]
    fn a_corrupted_frame_is_counted_and_the_next_one_still_read() {
        let mut writer = FrameWriter::new(1, 1, None);
        let mut first = writer.encode(&heartbeat());
        let second = writer.encode(&heartbeat());
        first[12] ^= 0x40;
        let mut reader = FrameReader::new(None);
        let frames = read_all(&mut reader, &[first, second].concat());
        assert_eq!(frames.len(), 1);
        assert_eq!(frames[0].header.sequence, 1);
        assert_eq!(reader.counters().checksum_failures, 1);
    }

    #[test]
    fn a_datagram_ending_mid_frame_is_malformed() {
        let mut writer = FrameWriter::new(1, 1, None);
        let frame = writer.encode(&heartbeat());
        let mut reader = FrameReader::new(None);
        let mut out = Vec::new();
        reader.push_datagram(&frame[..frame.len() - 3], &mut out);
        reader.push_datagram(&frame, &mut out);
        assert_eq!(out.len(), 1);
        assert_eq!(reader.counters().malformed, 1);
    }

    #[test]
    fn with_a_key_only_signed_frames_of_that_key_pass() {
        let key = [7u8; 32];
        let mut signed = FrameWriter::new(1, 1, Some(key));
        let mut unsigned = FrameWriter::new(1, 1, None);
        let mut stranger = FrameWriter::new(1, 1, Some([8u8; 32]));
        let mut reader = FrameReader::new(Some(key));
        let good = signed.encode(&heartbeat());
        let frames = read_all(
            &mut reader,
            &[
                unsigned.encode(&heartbeat()),
                stranger.encode(&heartbeat()),
                good.clone(),
                // A replay: the same timestamp again.
                good,
            ]
            .concat(),
        );
        assert_eq!(frames.len(), 1);
        let c = reader.counters();
        assert_eq!((c.unsigned, c.bad_signatures, c.accepted), (1, 2, 1));
    }

    #[test]
    fn sequence_gaps_count_lost_frames_across_the_wrap() {
        let mut gaps = SequenceGaps::default();
        assert_eq!(gaps.skipped(250), 0);
        assert_eq!(gaps.skipped(251), 0);
        assert_eq!(gaps.skipped(2), 6);
        assert_eq!(gaps.skipped(2), 0, "a duplicate is not a loss");
    }
}
