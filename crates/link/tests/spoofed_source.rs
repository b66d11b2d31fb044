//! The spoofed-source attack on `blimp fly`, in process: lines that claim to
//! come from the gondola (a raw socket can forge the source address of a
//! UDP datagram, so the connected socket's filter is no defence) with
//! sequence numbers of 10^6 and impossible ranges. On the landed v1 fly they
//! made every real reading after them "out of order" for the rest of the
//! flight; under protocol v2 they fail authentication and move nothing.
//!
//! The transport here is the gondola's side of the protocol
//! ([`GondolaSessions`]) with the forger's lines mixed into what it sends.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use blimp_core::{Env, MotorCommand};
use blimp_link::auth::{Direction, LinkKey};
use blimp_link::protocol::{encode, encode_sealed, Frame, Message};
use blimp_link::session::{GondolaFacts, GondolaSessions, Heard};
use blimp_link::{GondolaEnv, LinkConfig, Transport};

/// Readings come every 0.1 s of gondola time, at `SPEED` times real time.
const SPEED: f64 = 50.0;

struct ForgedGondola {
    gondola: GondolaSessions<()>,
    outbox: Vec<Vec<u8>>,
    next_reading: Instant,
    t_ms: u64,
    commands: u64,
}

impl Transport for ForgedGondola {
    fn send(&mut self, line: &[u8]) -> std::io::Result<()> {
        match self.gondola.accept(line, ()) {
            Heard::Hello { reply } => self.outbox.push(reply.into_bytes()),
            Heard::Controller(Message::Command { .. }) => self.commands += 1,
            _ => {}
        }
        Ok(())
    }

    fn receive(&mut self, timeout: Duration, out: &mut Vec<Vec<u8>>) -> std::io::Result<()> {
        out.append(&mut self.outbox);
        let now = Instant::now();
        if now < self.next_reading {
            std::thread::sleep(timeout.min(self.next_reading - now));
            return Ok(());
        }
        self.next_reading += Duration::from_secs_f64(0.1 / SPEED);
        self.t_ms += 100;
        // The forger's lines first, then the gondola's real reading.
        let forged = Message::Range {
            t_ms: 1,
            range_mm: Some(4_294_967_295),
        };
        out.push(
            encode(&Frame {
                seq: 1_000_000 + self.t_ms,
                message: forged,
            })
            .into_bytes(),
        );
        out.push(
            encode_sealed(
                &Frame {
                    seq: 1_000_000 + self.t_ms,
                    message: forged,
                },
                &LinkKey::from_bytes([0xee; 32]).hello_key(Direction::ToController),
            )
            .into_bytes(),
        );
        if let Some(line) = self.gondola.seal(Message::Range {
            t_ms: self.t_ms,
            range_mm: Some(2000),
        }) {
            out.push(line.into_bytes());
        }
        Ok(())
    }

    fn too_long(&self) -> u64 {
        0
    }
}

#[test]
fn forged_gondola_lines_never_reach_the_filter_nor_block_the_real_ones() {
    let key = LinkKey::from_bytes([0x5a; 32]);
    let transport = ForgedGondola {
        gondola: GondolaSessions::new(
            Some(key.clone()),
            GondolaFacts {
                sensor_rate_hz: 10.0,
                failsafe_timeout_ms: 2000,
                failsafe_command: 0.0,
            },
        ),
        outbox: Vec::new(),
        next_reading: Instant::now(),
        t_ms: 0,
        commands: 0,
    };
    let config = LinkConfig {
        speed: SPEED,
        ..LinkConfig::default()
    };
    let mut env = GondolaEnv::new(
        Box::new(transport),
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
