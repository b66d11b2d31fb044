//! `blimp fly` acts on what the gondola reports: a gondola that says it is
//! in its own failsafe (it applies its failsafe command, not ours) is an
//! outage, counted and ended when it applies our commands again. The landed
//! fly recorded `gondola_failsafe: true` and flew on, learning from
//! commands that were never applied. And a gondola that comes back at
//! another sensor rate stops the flight with a message.

mod common;

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use blimp_core::{Env, MotorCommand};
use blimp_link::auth::LinkKey;
use blimp_link::protocol::Message;
use blimp_link::session::{GondolaFacts, GondolaSessions};
use blimp_link::{GondolaEnv, LinkConfig};
use common::{sealed, Script, ScriptedGondola, FACTS, SPEED};

/// A flight's env on a scripted gondola, calling the link lost after
/// `link_timeout_s` of gondola time without a reading.
fn env(key: &LinkKey, script: Script, link_timeout_s: f64) -> GondolaEnv {
    let config = LinkConfig {
        speed: SPEED,
        link_timeout_s,
        ..LinkConfig::default()
    };
    GondolaEnv::new(
        Box::new(ScriptedGondola::new(key, script)),
        config,
        Some(key.clone()),
        Arc::new(AtomicBool::new(false)),
    )
    .expect("valid settings")
}

/// A reading at 2 m every period.
fn reading(t_ms: u64, gondola: &mut GondolaSessions<()>) -> Vec<Vec<u8>> {
    sealed(
        gondola,
        Message::Range {
            t_ms,
            range_mm: Some(2000),
        },
    )
}

#[test]
fn a_gondola_in_its_own_failsafe_is_an_outage_until_it_applies_commands_again() {
    let key = LinkKey::from_bytes([0x33; 32]);
    // Readings throughout; once a second a status, in failsafe from 4 to 8 s.
    let script = Box::new(|t_ms: u64, gondola: &mut GondolaSessions<()>| {
        let mut lines = reading(t_ms, gondola);
        if t_ms.is_multiple_of(1000) {
            let t_s = t_ms as f64 / 1000.0;
            lines.extend(sealed(
                gondola,
                Message::Status {
                    t_ms,
                    battery_mv: 3700,
                    command: 0.0,
                    failsafe: (4.0..8.0).contains(&t_s),
                },
            ));
        }
        lines
    });
    // Readings never stop here, so the only outage is the gondola's own
    // failsafe. A link timeout of 10 s (200 ms of wall time at 50x) keeps a
    // test machine's stall from adding one: at the default 1 s (20 ms of
    // wall time) a loaded CI machine counted 2.
    let mut env = env(&key, script, 10.0);
    env.reset(0).expect("the handshake succeeds");
    let (hover, _) = MotorCommand::clamped(0.0);
    let mut up_at = Vec::new();
    for tick in 1..=150u32 {
        env.step(hover).expect("a step");
        up_at.push((f64::from(tick) * 0.1, env.link_health().up));
    }
    let health = env.link_health();
    assert_eq!(health.outages, 1, "{health:?}");
    // Down from the first failsafe status (4 s) to the first that says
    // commands apply again (8 s), give or take a tick of scheduling.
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

#[test]
fn a_gondola_back_at_another_sensor_rate_stops_the_flight_with_a_message() {
    let key = LinkKey::from_bytes([0x44; 32]);
    let restart_key = key.clone();
    // Power-cycled at 3 s with new firmware: 5 readings a second, and no
    // session until the controller greets it again.
    let script = Box::new(move |t_ms: u64, gondola: &mut GondolaSessions<()>| {
        if t_ms == 3000 {
            *gondola = GondolaSessions::new(
                Some(restart_key.clone()),
                GondolaFacts {
                    sensor_rate_hz: 5.0,
                    ..FACTS
                },
            );
        }
        reading(t_ms, gondola)
    });
    let mut env = env(&key, script, LinkConfig::default().link_timeout_s);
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
