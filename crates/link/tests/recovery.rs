//! The link's recovery as a state machine (docs/protocol.md, "Recovery"):
//! the controller's side ([`ControllerLink`]) and a gondola
//! ([`GondolaSessions`] with the failsafe of docs/protocol.md) over a
//! simulated network on flight time, with loss one way or both, constant
//! delay, jitter that reorders, duplication, random loss and gondola
//! restarts. Whatever the schedule, once the network is healed the gondola
//! applies the controller's commands again within 2 s (plus the one-way
//! delay the commands need to get there) and the controller knows it
//! within 2 s plus a round trip; replayed hellos do not change that.
//!
//! What broke before: after the gondola's failsafe the controller
//! re-handshook every 0.5 s, each new session discarded the previous
//! session's lines, so no status got through and a 3 s one-way loss left
//! the blimp uncommanded for the rest of the flight; a network delaying
//! more than the link timeout never converged at all.

use std::collections::VecDeque;

use blimp_link::auth::LinkKey;
use blimp_link::protocol::Message;
use blimp_link::session::{GondolaFacts, GondolaSessions, Heard};
use blimp_link::supervisor::ControllerLink;
use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;

/// One sensor period, seconds of flight time.
const TICK_S: f64 = 0.1;
const FACTS: GondolaFacts = GondolaFacts {
    sensor_rate_hz: 10.0,
    failsafe_timeout_ms: 2000,
    failsafe_command: 0.0,
};
/// Where datagrams come from, as the gondola sees it.
const CONTROLLER: u8 = 1;
const REPLAYER: u8 = 2;

/// The network's coin flips: seeded, so a failing schedule replays.
type Coins = Pcg64;

/// What goes wrong, in ticks of flight time.
#[derive(Debug, Clone)]
struct Faults {
    /// Datagrams to the gondola are lost in [start, end).
    loss_to_gondola: Option<(u64, u64)>,
    /// Datagrams to the controller are lost in [start, end).
    loss_to_controller: Option<(u64, u64)>,
    /// The gondola is off in [start, end) and comes back knowing nothing.
    restart: Option<(u64, u64)>,
    /// Constant delay each way, ticks.
    delay: u64,
    /// Extra random delay of up to this many ticks (reorders).
    jitter: u64,
    /// Chance a datagram is delivered twice.
    duplicate: f64,
    /// Datagrams either way are lost at random, `random_loss` of them, in
    /// [start, end).
    lossy: Option<(u64, u64)>,
    /// Chance a datagram is lost in the lossy window.
    random_loss: f64,
    /// Replayed controller hellos per tick from another address.
    replayed_hellos_per_tick: u32,
    seed: u64,
}

impl Faults {
    fn healed_at(&self) -> u64 {
        [
            self.loss_to_gondola,
            self.loss_to_controller,
            self.restart,
            self.lossy,
        ]
        .iter()
        .flatten()
        .map(|(_, end)| *end)
        .max()
        .unwrap_or(0)
    }

    fn lost(window: Option<(u64, u64)>, tick: u64) -> bool {
        window.is_some_and(|(a, b)| (a..b).contains(&tick))
    }
}

/// One direction of the network.
struct Wire {
    in_flight: Vec<(u64, u64, Vec<u8>)>,
    order: u64,
}

impl Wire {
    fn new() -> Wire {
        Wire {
            in_flight: Vec::new(),
            order: 0,
        }
    }

    fn send(&mut self, line: Vec<u8>, tick: u64, faults: &Faults, coins: &mut Coins, cut: bool) {
        let lossy = Faults::lost(faults.lossy, tick);
        if cut || (lossy && coins.gen_bool(faults.random_loss.clamp(0.0, 1.0))) {
            return;
        }
        let copies = if coins.gen_bool(faults.duplicate.clamp(0.0, 1.0)) {
            2
        } else {
            1
        };
        for _ in 0..copies {
            let at = tick + faults.delay + coins.gen_range(0..=faults.jitter);
            self.order += 1;
            self.in_flight.push((at, self.order, line.clone()));
        }
    }

    fn deliver(&mut self, tick: u64) -> Vec<Vec<u8>> {
        let mut due: Vec<(u64, u64, Vec<u8>)> = Vec::new();
        self.in_flight.retain(|d| {
            if d.0 <= tick {
                due.push(d.clone());
                false
            } else {
                true
            }
        });
        due.sort_by_key(|d| (d.0, d.1));
        due.into_iter().map(|d| d.2).collect()
    }
}

/// The gondola: its sessions and its failsafe (no command for 2 s: motors
/// off), streaming a reading every tick and a status every second to the
/// bound controller.
struct Gondola {
    sessions: GondolaSessions<u8>,
    last_command_tick: Option<u64>,
}

impl Gondola {
    fn new(key: &LinkKey) -> Gondola {
        Gondola {
            sessions: GondolaSessions::new(Some(key.clone()), FACTS),
            last_command_tick: None,
        }
    }

    fn in_failsafe(&self, tick: u64) -> bool {
        self.last_command_tick
            .is_none_or(|at| (tick - at) as f64 * TICK_S > 2.0)
    }
}

/// Per tick: is the gondola applying the controller's commands, and does
/// the controller say the link is up.
struct Flight {
    applying: Vec<bool>,
    up: Vec<bool>,
    sessions: u64,
    largest_reply_over_hello: f64,
}

fn fly(faults: &Faults, ticks: u64) -> Flight {
    let key = LinkKey::from_bytes([5; 32]);
    let mut coins = Coins::seed_from_u64(faults.seed);
    let mut gondola = Gondola::new(&key);
    let mut controller = ControllerLink::new(Some(key.clone()), 1.0);
    // The opening handshake, on a quiet network (a flight does not start
    // until it succeeds); one of its hellos is what the replayer captured.
    let hello = controller.hello(true).expect("random");
    let captured = hello.clone().into_bytes();
    let Heard::Hello { reply } = gondola.sessions.accept(hello.as_bytes(), CONTROLLER, 0.0) else {
        panic!("the gondola answers the controller's hello");
    };
    assert!(controller.receive(reply.as_bytes(), 0.0).is_some());
    // `GondolaEnv::reset` measures the opening round trip on the wall
    // clock; here it is the network's.
    controller.start(2.0 * faults.delay as f64 * TICK_S);
    let mut to_gondola = Wire::new();
    let mut to_controller = Wire::new();
    let mut flight = Flight {
        applying: Vec::new(),
        up: Vec::new(),
        sessions: 0,
        largest_reply_over_hello: 0.0,
    };
    let mut replies: VecDeque<(usize, usize)> = VecDeque::new();
    for tick in 1..=ticks {
        let now_s = tick as f64 * TICK_S;
        let cut_to_gondola = Faults::lost(faults.loss_to_gondola, tick);
        let cut_to_controller = Faults::lost(faults.loss_to_controller, tick);
        let off = Faults::lost(faults.restart, tick);
        if faults.restart.is_some_and(|(_, end)| end == tick) {
            gondola = Gondola::new(&key);
        }
        // The controller's command opens the tick.
        let command = Message::Command {
            command: 0.001 * (tick % 800) as f64,
        };
        if let Some(line) = controller.seal(command) {
            to_gondola.send(line.into_bytes(), tick, faults, &mut coins, cut_to_gondola);
        }
        for _ in 0..faults.replayed_hellos_per_tick {
            // The replayer's datagrams are never lost: the worst case.
            to_gondola
                .in_flight
                .push((tick, u64::MAX, captured.clone()));
        }
        // The gondola's tick.
        for line in to_gondola.deliver(tick) {
            if off {
                continue;
            }
            // The controller never sends the same bytes twice (every line
            // has its own sequence number): the captured hello is a replay.
            let from = if line == captured {
                REPLAYER
            } else {
                CONTROLLER
            };
            match gondola.sessions.accept(&line, from, now_s) {
                Heard::Hello { reply } => {
                    replies.push_back((line.len(), reply.len()));
                    if from == CONTROLLER {
                        to_controller.send(
                            reply.into_bytes(),
                            tick,
                            faults,
                            &mut coins,
                            cut_to_controller,
                        );
                    }
                }
                Heard::Controller(Message::Command { .. } | Message::Heartbeat) => {
                    gondola.last_command_tick = Some(tick);
                }
                _ => {}
            }
        }
        if !off && gondola.sessions.peer() == Some(CONTROLLER) {
            let reading = Message::Range {
                t_ms: tick * 100,
                range_mm: Some(1500),
            };
            if let Some(line) = gondola.sessions.seal(reading) {
                to_controller.send(
                    line.into_bytes(),
                    tick,
                    faults,
                    &mut coins,
                    cut_to_controller,
                );
            }
            if tick % 10 == 0 {
                let status = Message::Status {
                    t_ms: tick * 100,
                    battery_mv: 3700,
                    command: 0.0,
                    failsafe: gondola.in_failsafe(tick),
                };
                if let Some(line) = gondola.sessions.seal(status) {
                    to_controller.send(
                        line.into_bytes(),
                        tick,
                        faults,
                        &mut coins,
                        cut_to_controller,
                    );
                }
            }
        }
        // The controller's end of the tick.
        for line in to_controller.deliver(tick) {
            let _ = controller.receive(&line, now_s);
        }
        let end = controller.end_tick(now_s).expect("random");
        if let Some(hello) = end.hello {
            to_gondola.send(hello.into_bytes(), tick, faults, &mut coins, cut_to_gondola);
        }
        flight.applying.push(
            !off && !gondola.in_failsafe(tick) && gondola.sessions.peer() == Some(CONTROLLER),
        );
        flight.up.push(end.up);
        flight.sessions = gondola.sessions.sessions();
    }
    for (hello, reply) in replies {
        flight.largest_reply_over_hello = flight
            .largest_reply_over_hello
            .max(reply as f64 / hello as f64);
    }
    flight
}

/// The first tick from which `ok` holds to the end, if any.
fn settled_from(ok: &[bool]) -> Option<u64> {
    let last_bad = ok.iter().rposition(|v| !v);
    match last_bad {
        None => Some(1),
        Some(k) if k + 1 < ok.len() => Some(k as u64 + 2),
        Some(_) => None,
    }
}

/// Check `faults`: control back, and known to be back, in time.
fn assert_recovers(faults: &Faults) -> Result<(), TestCaseError> {
    let healed = faults.healed_at();
    let ticks = healed + 150;
    let flight = fly(faults, ticks);
    // After a restart the controller notices the silence after the link
    // timeout, greets at its next retry and binds after a round trip and a
    // command's way: 2 s with no delay, and 4 one-way delays more. It then
    // knows from the gondola's next status (once a second, and a delay).
    let delay = faults.delay + faults.jitter;
    let applying = settled_from(&flight.applying);
    let up = settled_from(&flight.up);
    let applying_bound = healed + 20 + 4 * delay + 1;
    let up_bound = applying_bound + delay + 10;
    prop_assert!(
        applying.is_some_and(|t| t <= applying_bound),
        "the gondola applies commands again from tick {applying:?}, healed at {healed}, bound {applying_bound}: {faults:?}"
    );
    prop_assert!(
        up.is_some_and(|t| t <= up_bound),
        "the controller sees the link up again from tick {up:?}, healed at {healed}, bound {up_bound}: {faults:?}"
    );
    prop_assert!(
        flight.largest_reply_over_hello <= 1.0,
        "a reply {}x its hello",
        flight.largest_reply_over_hello
    );
    Ok(())
}

fn window() -> impl Strategy<Value = Option<(u64, u64)>> {
    proptest::option::of((20u64..80, 1u64..60).prop_map(|(start, len)| (start, start + len)))
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 96, ..ProptestConfig::default() })]

    #[test]
    fn after_any_outage_control_comes_back_within_two_seconds(
        loss_to_gondola in window(),
        loss_to_controller in window(),
        restart in proptest::option::of((20u64..80, 1u64..30).prop_map(|(s, l)| (s, s + l))),
        delay in 0u64..=3,
        jitter in 0u64..=2,
        duplicate in 0.0f64..0.2,
        lossy in window(),
        random_loss in 0.0f64..0.05,
        replayed in 0u32..=2,
        seed in any::<u64>(),
    ) {
        assert_recovers(&Faults {
            loss_to_gondola,
            loss_to_controller,
            restart,
            delay,
            jitter,
            duplicate,
            lossy,
            random_loss,
            replayed_hellos_per_tick: replayed,
            seed,
        })?;
    }
}

fn clean() -> Faults {
    Faults {
        loss_to_gondola: None,
        loss_to_controller: None,
        restart: None,
        delay: 0,
        jitter: 0,
        duplicate: 0.0,
        lossy: None,
        random_loss: 0.0,
        replayed_hellos_per_tick: 0,
        seed: 1,
    }
}

#[test]
fn a_three_second_loss_to_the_gondola_alone_is_recovered_from() {
    // The landed link never recovered from this one in 3 of 4 flights.
    let faults = Faults {
        loss_to_gondola: Some((50, 80)),
        ..clean()
    };
    assert_recovers(&faults).expect("recovers");
    let flight = fly(&faults, 250);
    assert_eq!(flight.sessions, 1, "no new session was needed");
}

#[test]
fn five_percent_loss_with_reordering_and_duplicates_is_recovered_from() {
    for seed in 0..20 {
        assert_recovers(&Faults {
            lossy: Some((20, 120)),
            random_loss: 0.05,
            jitter: 2,
            duplicate: 0.05,
            seed,
            ..clean()
        })
        .expect("recovers");
    }
}

#[test]
fn a_delay_longer_than_the_link_timeout_converges() {
    // 0.1 s of wall delay each way at 20x: 2 s of flight time each way.
    // The opening lines take 4 s to come back, longer than the link
    // timeout, so the link starts with an outage; it then converges on one
    // session instead of agreeing a new one every retry. Control cannot be
    // known back sooner than a round trip: that is the speed-up's bound.
    let faults = Faults {
        delay: 20,
        ..clean()
    };
    let flight = fly(&faults, 400);
    let up = settled_from(&flight.up).expect("settles");
    assert!(up <= 150, "up from tick {up}");
    assert!(flight.sessions <= 3, "{} sessions", flight.sessions);
    let applying = settled_from(&flight.applying).expect("settles");
    assert!(applying <= 30, "applying from tick {applying}");
}

#[test]
fn a_restarted_gondola_under_replayed_hellos_rebinds_within_two_seconds() {
    // 20 replayed hellos a second (2 a tick) while the gondola restarts.
    let faults = Faults {
        restart: Some((50, 60)),
        replayed_hellos_per_tick: 2,
        ..clean()
    };
    assert_recovers(&faults).expect("rebinds");
}

#[test]
fn a_replay_flood_at_start_delays_binding_by_at_most_a_second() {
    // 2,000 replayed hellos a second (200 a tick) from the start, with a
    // restart at once so that the controller must bind under the flood.
    let faults = Faults {
        restart: Some((1, 2)),
        replayed_hellos_per_tick: 200,
        ..clean()
    };
    let flight = fly(&faults, 100);
    let applying = settled_from(&flight.applying).expect("binds");
    // Silent for the link timeout (1 s), a hello at the next retry, then
    // bound: the flood adds nothing to that.
    let without = fly(
        &Faults {
            replayed_hellos_per_tick: 0,
            ..faults.clone()
        },
        100,
    );
    let baseline = settled_from(&without.applying).expect("binds");
    assert!(
        applying <= baseline + 10,
        "bound from tick {applying} under the flood, {baseline} without"
    );
    assert!(flight.largest_reply_over_hello <= 1.0);
}
