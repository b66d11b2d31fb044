//! The spoofed-source attack on `blimp fly`, in process: lines that claim to
//! come from the gondola (a raw socket can forge the source address of a
//! UDP datagram, so the connected socket's filter is no defence) with
//! sequence numbers of 10^6 and impossible ranges. On the landed v1 fly they
//! made every real reading after them "out of order" for the rest of the
//! flight; under protocol v2 they fail authentication and move nothing.

mod common;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use blimp_core::{Env, MotorCommand};
use blimp_link::auth::{Direction, LinkKey};
use blimp_link::protocol::{encode, encode_sealed, Frame, Message};
use blimp_link::{GondolaEnv, LinkConfig};
use common::{sealed, ScriptedGondola, SPEED};

#[test]
fn forged_gondola_lines_never_reach_the_filter_nor_block_the_real_ones() {
    let key = LinkKey::from_bytes([0x5a; 32]);
    // The forger's lines first, then the gondola's real reading.
    let script = Box::new(|t_ms: u64, gondola: &mut _| {
        let forged = Frame {
            seq: 1_000_000 + t_ms,
            message: Message::Range {
                t_ms: 1,
                range_mm: Some(4_294_967_295),
            },
        };
        let guessed = LinkKey::from_bytes([0xee; 32]).hello_key(Direction::ToController);
        let mut lines = vec![
            encode(&forged).into_bytes(),
            encode_sealed(&forged, &guessed).into_bytes(),
        ];
        lines.extend(sealed(
            gondola,
            Message::Range {
                t_ms,
                range_mm: Some(2000),
            },
        ));
        lines
    });
    let config = LinkConfig {
        speed: SPEED,
        ..LinkConfig::default()
    };
    let mut env = GondolaEnv::new(
        Box::new(ScriptedGondola::new(&key, script)),
        config,
        Some(key),
        Arc::new(AtomicBool::new(false)),
    )
    .expect("valid settings");
    env.reset(0).expect("the handshake succeeds");
    let (hover, _) = MotorCommand::clamped(0.0);
    let mut readings = Vec::new();
    let ticks = 100;
    for _ in 0..ticks {
        let step = env.step(hover).expect("a step");
        readings.extend(step.observation.readings);
    }
    // Only real readings, and (allowing for scheduling on a busy machine)
    // most of them: a tick gets one.
    assert!(
        readings.iter().all(|r| r.range_m == Some(2.0)),
        "a forged range got through"
    );
    assert!(
        readings.len() >= ticks / 2,
        "{} readings in {ticks} ticks",
        readings.len()
    );
    let health = env.link_health();
    assert!(health.up);
    assert_eq!(health.counters.out_of_order, 0, "{:?}", health.counters);
    assert!(
        health.counters.unauthenticated >= 2 * readings.len() as u64 - 2,
        "{:?}",
        health.counters
    );
}
