//! Property tests of the wire parser: whatever arrives, it never panics;
//! every message survives the round trip; no single corrupted byte gets a
//! different message through. `PROPTEST_CASES=N` runs it longer (the
//! closing note of the link issue records a long run).

use blimp_link::auth::{Direction, LinkKey, Nonce};
use blimp_link::protocol::{
    encode, encode_sealed, parse, parse_body, unseal, Frame, LineBuffer, Message, Receiver, Seal,
};
use blimp_link::session::{ControllerSession, GondolaFacts, GondolaSessions, Heard};
use proptest::prelude::*;

fn nonce() -> impl Strategy<Value = Nonce> {
    any::<[u8; 16]>().prop_map(Nonce)
}

const FACTS: GondolaFacts = GondolaFacts {
    sensor_rate_hz: 10.0,
    failsafe_timeout_ms: 2000,
    failsafe_command: 0.0,
};

fn command() -> impl Strategy<Value = f64> {
    (-800i32..=800).prop_map(|k| f64::from(k) / 1000.0)
}

fn message() -> impl Strategy<Value = Message> {
    prop_oneof![
        (
            any::<u32>(),
            1u32..1000,
            any::<u64>(),
            command(),
            proptest::option::of((nonce(), nonce()))
        )
            .prop_map(|(version, rate, timeout, fs, nonces)| {
                Message::GondolaHello {
                    version,
                    sensor_rate_hz: f64::from(rate),
                    failsafe_timeout_ms: timeout,
                    failsafe_command: fs,
                    nonces,
                }
            }),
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
        (any::<u32>(), proptest::option::of(nonce()), 0u8..80).prop_map(
            |(version, nonce, padding)| {
                Message::ControllerHello {
                    version,
                    padding: if nonce.is_some() { padding } else { 0 },
                    nonce,
                }
            }
        ),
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
    fn messages_round_trip(seq in any::<u64>(), message in message(), key in any::<[u8; 32]>()) {
        let frame = Frame { seq, message };
        let line = encode(&frame);
        prop_assert!(line.len() <= blimp_link::protocol::MAX_LINE, "{}", line);
        prop_assert_eq!(parse(line.as_bytes()), Ok(frame));
        let mac = LinkKey::from_bytes(key).hello_key(Direction::ToGondola);
        let sealed = encode_sealed(&frame, &mac);
        prop_assert!(sealed.len() <= blimp_link::protocol::MAX_LINE, "{}", sealed);
        let parts = unseal(sealed.as_bytes()).expect("framed");
        let Seal::Mac(tag) = parts.seal else { panic!("{sealed}") };
        prop_assert!(mac.verify(parts.body, &tag));
        prop_assert_eq!(parse_body(parts.body), Ok(frame));
    }

    /// Whatever a stranger without the key sends, framed or not, sealed
    /// with a guessed MAC or a checksum, the gondola obeys none of it and
    /// the controller believes none of it.
    #[test]
    fn a_stranger_without_the_key_is_never_obeyed(
        lines in proptest::collection::vec(
            prop_oneof![
                proptest::collection::vec(any::<u8>(), 0..200),
                (any::<u64>(), message()).prop_map(|(seq, message)| encode(&Frame { seq, message }).into_bytes()),
                (any::<u64>(), message(), any::<[u8; 32]>()).prop_map(|(seq, message, k)| {
                    encode_sealed(&Frame { seq, message }, &LinkKey::from_bytes(k).hello_key(Direction::ToGondola)).into_bytes()
                }),
            ],
            1..20,
        ),
    ) {
        let key = LinkKey::from_bytes([42; 32]);
        let mut gondola: GondolaSessions<u8> = GondolaSessions::new(Some(key.clone()), FACTS);
        let mut controller = ControllerSession::new(Some(key));
        let _ = controller.hello(true).expect("random");
        for line in &lines {
            prop_assert_eq!(gondola.accept(line, 7, 0.0), Heard::Nothing);
            prop_assert_eq!(controller.accept(line), None);
        }
        prop_assert_eq!(gondola.peer(), None);
        prop_assert!(!controller.established());
        prop_assert_eq!(gondola.counters().accepted, 0);
        prop_assert_eq!(controller.counters().accepted, 0);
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
