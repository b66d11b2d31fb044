//! Property tests of the MAVLink frame path (`mav::frames`): whatever
//! bytes arrive, in whatever pieces, the reader never panics and its counts
//! add up; frames among junk and corrupted frames all come out, in order;
//! with a key, only frames signed with it pass. `scripts/fuzz-long.sh
//! mavlink 600` runs it for ten minutes.

use blimp_link::mav::{FrameReader, FrameWriter};
use mavlink::dialects::ardupilotmega::{
    MavDistanceSensor, MavMessage, MavSensorOrientation, DISTANCE_SENSOR_DATA,
    RC_CHANNELS_OVERRIDE_DATA,
};
use proptest::prelude::*;
use proptest::test_runner::TestCaseError;

fn message() -> impl Strategy<Value = MavMessage> {
    prop_oneof![
        (
            any::<u32>(),
            any::<u16>(),
            any::<u16>(),
            any::<u16>(),
            any::<u8>()
        )
            .prop_map(
                |(time_boot_ms, min_distance, max_distance, current_distance, covariance)| {
                    MavMessage::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
                        time_boot_ms,
                        min_distance,
                        max_distance,
                        current_distance,
                        mavtype: MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND,
                        id: 0,
                        orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
                        covariance,
                    })
                }
            ),
        (any::<[u16; 8]>(), any::<u8>(), any::<u8>()).prop_map(
            |(c, target_system, target_component)| {
                MavMessage::RC_CHANNELS_OVERRIDE(RC_CHANNELS_OVERRIDE_DATA {
                    chan1_raw: c[0],
                    chan2_raw: c[1],
                    chan3_raw: c[2],
                    chan4_raw: c[3],
                    chan5_raw: c[4],
                    chan6_raw: c[5],
                    chan7_raw: c[6],
                    chan8_raw: c[7],
                    target_system,
                    target_component,
                })
            }
        ),
    ]
}

/// What arrives: frames, some with one bit flipped (`Some(bit)`), with
/// junk before each.
fn traffic() -> impl Strategy<Value = Vec<(Vec<u8>, MavMessage, Option<usize>)>> {
    proptest::collection::vec(
        (
            proptest::collection::vec(any::<u8>(), 0..40),
            message(),
            proptest::option::weighted(0.3, any::<usize>()),
        ),
        0..20,
    )
}

/// Split `bytes` at the given fractions, as a serial line delivers them.
fn pieces(bytes: &[u8], cuts: &[u16]) -> Vec<Vec<u8>> {
    let mut at: Vec<usize> = cuts
        .iter()
        .map(|c| usize::from(*c) * bytes.len() / usize::from(u16::MAX))
        .collect();
    at.sort_unstable();
    let mut out = Vec::new();
    let mut from = 0;
    for to in at.into_iter().chain([bytes.len()]) {
        out.push(bytes[from..to.max(from)].to_vec());
        from = to.max(from);
    }
    out
}

/// The wire bytes, the sequence numbers of the intact frames, and how many
/// were corrupted.
fn wire(
    traffic: &[(Vec<u8>, MavMessage, Option<usize>)],
    key: Option<[u8; 32]>,
) -> (Vec<u8>, Vec<u8>, usize) {
    let mut writer = FrameWriter::new(1, 1, key);
    let mut bytes = Vec::new();
    let mut intact = Vec::new();
    let mut corrupted = 0;
    for (sequence, (junk, message, flip)) in traffic.iter().enumerate() {
        bytes.extend_from_slice(junk);
        let mut frame = writer.encode(message);
        match flip {
            // A bit past the header (payload, CRC or signature): the CRC
            // catches every single-bit error in what it covers, the
            // signature the rest.
            Some(bit) if frame.len() > 10 => {
                let bits = (frame.len() - 10) * 8;
                let bit = 80 + bit % bits;
                frame[bit / 8] ^= 1 << (bit % 8);
                corrupted += 1;
            }
            _ => intact.push(sequence as u8),
        }
        bytes.extend(frame);
    }
    (bytes, intact, corrupted)
}

/// `small` in `big` in order.
fn is_subsequence(small: &[u8], big: &[u8]) -> bool {
    let mut big = big.iter();
    small.iter().all(|s| big.any(|b| b == s))
}

/// The frames that came out split into the real ones (sequence numbers of
/// frames sent intact, with their message) and how many others: bytes of
/// junk or of a corrupted frame whose 16-bit CRC matched by chance (1 in
/// 65,536 per false start byte), which MAVLink cannot tell from a frame.
fn real_and_false(
    out: &[blimp_link::mav::frames::Frame],
    traffic: &[(Vec<u8>, MavMessage, Option<usize>)],
) -> (Vec<u8>, usize) {
    let mut real = Vec::new();
    let mut chance = 0;
    for frame in out {
        let sequence = frame.header.sequence;
        match traffic.get(usize::from(sequence)) {
            Some((_, message, None))
                if frame.header.system_id == 1 && &frame.message == message =>
            {
                real.push(sequence);
            }
            _ => chance += 1,
        }
    }
    (real, chance)
}

/// What must hold of one reading of the wire: the real frames in order,
/// and, unless a chance CRC match swallowed some bytes, every intact one.
/// Returns whether there was no chance match (then the counts are exact).
fn check_reading(
    out: &[blimp_link::mav::frames::Frame],
    traffic: &[(Vec<u8>, MavMessage, Option<usize>)],
    intact: &[u8],
    chance_drops: u64,
) -> Result<bool, TestCaseError> {
    let (real, chance) = real_and_false(out, traffic);
    prop_assert!(
        is_subsequence(&real, intact),
        "{:?} out of order against {:?}",
        real,
        intact
    );
    let clean = chance == 0 && chance_drops == 0;
    if clean {
        prop_assert_eq!(&real, &intact.to_vec());
    }
    Ok(clean)
}

proptest! {
    #[test]
    fn any_bytes_in_any_pieces_never_panic_and_counts_add_up(
        bytes in proptest::collection::vec(any::<u8>(), 0..3000),
        cuts in proptest::collection::vec(any::<u16>(), 0..8),
        key in proptest::option::of(any::<[u8; 32]>()),
    ) {
        let mut stream = FrameReader::new(key);
        let mut out = Vec::new();
        for piece in pieces(&bytes, &cuts) {
            stream.push(&piece, &mut out);
        }
        let c = stream.counters();
        prop_assert_eq!(c.accepted, out.len() as u64);
        prop_assert!(c.junk_bytes <= bytes.len() as u64);
        let mut datagram = FrameReader::new(key);
        let mut out = Vec::new();
        datagram.push_datagram(&bytes, &mut out);
        prop_assert_eq!(datagram.counters().accepted, out.len() as u64);
    }

    #[test]
    fn frames_among_junk_and_corruption_all_come_out_in_order(
        traffic in traffic(),
        cuts in proptest::collection::vec(any::<u16>(), 0..8),
        key in proptest::option::of(any::<[u8; 32]>()),
    ) {
        let (bytes, intact, corrupted) = wire(&traffic, key);
        // One datagram. With a key, a good CRC without our signature is a
        // chance match too (counted, and skipped whole).
        let mut reader = FrameReader::new(key);
        let mut out = Vec::new();
        reader.push_datagram(&bytes, &mut out);
        let c = reader.counters();
        if check_reading(&out, &traffic, &intact, c.unsigned + c.bad_signatures)? {
            // A flipped bit fails the CRC, or (in a signed frame's last 13
            // bytes) the signature.
            prop_assert!(c.checksum_failures + c.bad_signatures >= corrupted as u64);
        }
        // A stream in pieces, with quiet bytes after it so that a start
        // byte in the junk near the end cannot keep the last frames waiting.
        let mut reader = FrameReader::new(key);
        let mut out = Vec::new();
        for piece in pieces(&bytes, &cuts) {
            reader.push(&piece, &mut out);
        }
        reader.push(&[0u8; 300], &mut out);
        let c = reader.counters();
        let _exact_counts = check_reading(&out, &traffic, &intact, c.unsigned + c.bad_signatures)?;
    }

    #[test]
    fn with_a_key_only_its_signed_frames_pass(
        messages in proptest::collection::vec((message(), 0u8..3), 1..20),
        key in any::<[u8; 32]>(),
        other in any::<[u8; 32]>(),
    ) {
        prop_assume!(key != other);
        let mut ours = FrameWriter::new(1, 1, Some(key));
        let mut unsigned = FrameWriter::new(1, 1, None);
        let mut stranger = FrameWriter::new(1, 1, Some(other));
        let mut bytes = Vec::new();
        let mut expected = (0u64, 0u64, 0u64);
        for (message, who) in &messages {
            match who {
                0 => { bytes.extend(ours.encode(message)); expected.0 += 1; }
                1 => { bytes.extend(unsigned.encode(message)); expected.1 += 1; }
                _ => { bytes.extend(stranger.encode(message)); expected.2 += 1; }
            }
        }
        let mut reader = FrameReader::new(Some(key));
        let mut out = Vec::new();
        reader.push_datagram(&bytes, &mut out);
        let c = reader.counters();
        prop_assert_eq!((c.accepted, c.unsigned, c.bad_signatures), expected);
    }
}
