//! `blimp fly` acts on what the gondola reports: a gondola that says it is
//! in its own failsafe (it applies its failsafe command, not ours) is an
//! outage, counted and ended when it applies our commands again. The landed
//! fly recorded `gondola_failsafe: true` and flew on, learning from
//! commands that were never applied.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::{Duration, Instant};

use blimp_core::{Env, MotorCommand};
use blimp_link::auth::LinkKey;
use blimp_link::protocol::Message;
use blimp_link::session::{GondolaFacts, GondolaSessions, Heard};
use blimp_link::{GondolaEnv, LinkConfig, Transport};

const SPEED: f64 = 50.0;

/// A gondola that streams readings and, once a second of its time, a
/// status that says failsafe during `failsafe_s`.
struct ReportingGondola {
    gondola: GondolaSessions<()>,
    outbox: Vec<Vec<u8>>,
    next_reading: Instant,
    t_ms: u64,
    failsafe_s: (f64, f64),
}

impl Transport for ReportingGondola {
    fn send(&mut self, line: &[u8]) -> std::io::Result<()> {
        if let Heard::Hello { reply } = self.gondola.accept(line, ()) {
            self.outbox.push(reply.into_bytes());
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
        let t_s = self.t_ms as f64 / 1000.0;
        let mut say = |m| {
            if let Some(line) = self.gondola.seal(m) {
                out.push(line.into_bytes());
            }
        };
        say(Message::Range {
            t_ms: self.t_ms,
            range_mm: Some(2000),
        });
        if self.t_ms.is_multiple_of(1000) {
            say(Message::Status {
                t_ms: self.t_ms,
                battery_mv: 3700,
                command: 0.0,
                failsafe: t_s >= self.failsafe_s.0 && t_s < self.failsafe_s.1,
            });
        }
        Ok(())
    }

    fn too_long(&self) -> u64 {
        0
    }
}

#[test]
fn a_gondola_in_its_own_failsafe_is_an_outage_until_it_applies_commands_again() {
    let key = LinkKey::from_bytes([0x33; 32]);
    let transport = ReportingGondola {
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
        failsafe_s: (4.0, 8.0),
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
    let mut up_at = Vec::new();
    for tick in 1..=150u32 {
        env.step(hover).expect("a step");
        up_at.push((f64::from(tick) * 0.1, env.link_health().up));
    }
    let health = env.link_health();
    assert_eq!(health.outages, 1, "{health:?}");
    // Down from the first failsafe status (4 s, give or take a tick of
    // scheduling) to the first status that says commands apply again (8 s).
    assert!((3.5..=4.6).contains(&health.seconds_lost), "{health:?}");
    let down_then: Vec<bool> = up_at
        .iter()
        .filter(|(t, _)| (5.0..7.5).contains(t))
        .map(|(_, up)| *up)
        .collect();
    assert!(
        down_then.iter().all(|up| !up),
        "up while the gondola was in failsafe"
    );
    assert!(
        up_at.last().is_some_and(|(_, up)| *up),
        "back once commands apply"
    );
    let health_as_the_loop_sees_it = env.health().expect("a link reports health");
    assert!(health_as_the_loop_sees_it.up);
}

/// A gondola that restarts (silent from 3 s) at another sensor rate.
struct RestartingGondola {
    key: LinkKey,
    gondola: GondolaSessions<()>,
    outbox: Vec<Vec<u8>>,
    next_reading: Instant,
    t_ms: u64,
    restarted: bool,
}

impl Transport for RestartingGondola {
    fn send(&mut self, line: &[u8]) -> std::io::Result<()> {
        if let Heard::Hello { reply } = self.gondola.accept(line, ()) {
            self.outbox.push(reply.into_bytes());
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
        if self.t_ms == 3000 && !self.restarted {
            // Power-cycled with a new firmware: 5 readings a second.
            self.restarted = true;
            self.gondola = GondolaSessions::new(
                Some(self.key.clone()),
                GondolaFacts {
                    sensor_rate_hz: 5.0,
                    failsafe_timeout_ms: 2000,
                    failsafe_command: 0.0,
                },
            );
        }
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
fn a_gondola_back_at_another_sensor_rate_stops_the_flight_with_a_message() {
    let key = LinkKey::from_bytes([0x44; 32]);
    let transport = RestartingGondola {
        key: key.clone(),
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
        restarted: false,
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
    let mut stopped = None;
    for tick in 1..=300u32 {
        if let Err(e) = env.step(hover) {
            stopped = Some((tick, e.to_string()));
            break;
        }
    }
    let (tick, message) = stopped.expect("the flight stops");
    assert!(tick > 30, "stopped at tick {tick}, before the restart");
    assert!(
        message.contains("5 times a second, not the 10"),
        "{message}"
    );
}
