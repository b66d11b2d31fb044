//! Property tests of the wire parser: whatever arrives, it never panics;
//! every message survives the round trip; no single corrupted byte gets a
//! different message through. `PROPTEST_CASES=N` runs it longer (the
//! closing note of the link issue records a long run).

use blimp_link::protocol::{encode, parse, Frame, LineBuffer, Message, Receiver};
use proptest::prelude::*;

fn command() -> impl Strategy<Value = f64> {
    (-800i32..=800).prop_map(|k| f64::from(k) / 1000.0)
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (any::<u32>(), 1u32..1000, any::<u32>(), command()).prop_map(
            |(version, rate, timeout, fs)| {
                Message::GondolaHello {
                    version,
                    sensor_rate_hz: f64::from(rate),
                    failsafe_timeout_ms: u64::from(timeout),
                    failsafe_command: fs,
                }
            }
        ),
        (any::<u64>(), proptest::option::of(any::<u32>()))
            .prop_map(|(t_ms, range_mm)| Message::Range { t_ms, range_mm }),
        (any::<u64>(), any::<u32>(), command(), any::<bool>()).prop_map(
            |(t_ms, battery_mv, command, failsafe)| {
                Message::Status {
                    t_ms,
                    battery_mv,
                    command,
                    failsafe,
                }
            }
        ),
        any::<u32>().prop_map(|version| Message::ControllerHello { version }),
        command().prop_map(|command| Message::Command { command }),
        Just(Message::Heartbeat),
    ]
}

proptest! {
    #[test]
    fn arbitrary_bytes_never_panic(bytes in proptest::collection::vec(any::<u8>(), 0..300)) {
        let _ = parse(&bytes);
        let mut receiver = Receiver::default();
        let mut buffer = LineBuffer::default();
        let mut lines = Vec::new();
        buffer.push(&bytes, &mut lines);
        for line in &lines {
            let _ = receiver.accept(line);
        }
    }

    #[test]
    fn framed_garbage_never_panics(body in "[ -~]{0,90}") {
        // Valid framing and checksum around arbitrary printable text: the
        // field parsing is what gets exercised.
        let sum = body.bytes().fold(0u8, |a, b| a ^ b);
        let line = format!("${body}*{sum:02X}\n");
        let _ = parse(line.as_bytes());
        let _ = Receiver::default().accept(line.as_bytes());
    }

    #[test]
    fn messages_round_trip(seq in any::<u64>(), message in message()) {
        let frame = Frame { seq, message };
        let line = encode(&frame);
        prop_assert!(line.len() <= blimp_link::protocol::MAX_LINE, "{}", line);
        prop_assert_eq!(parse(line.as_bytes()), Ok(frame));
    }

    #[test]
    fn one_corrupted_byte_never_passes_as_another_message(
        seq in any::<u64>(),
        message in message(),
        at in any::<prop::sample::Index>(),
        flip in 1u8..=255,
    ) {
        let frame = Frame { seq, message };
        let mut line = encode(&frame).into_bytes();
        let i = at.index(line.len());
        line[i] ^= flip;
        match parse(&line) {
            Err(_) => {}
            // Only a change that means the same (hex digit case) may pass.
            Ok(parsed) => prop_assert_eq!(parsed, frame),
        }
    }
}
