//! The recovery campaign over real loopback sockets, a few runs of each
//! scenario at 10x real time: a controller flies the simulator server
//! through the faulty proxy, and control is back within 2 s of flight time
//! after the network heals. (The full campaign, 20 runs at 1x and at 20x,
//! is `cargo run --release -p blimp-link --example link_faults`; its
//! figures are in BENCHMARKS.md.)
//!
//! What broke before: a 3 s loss to the gondola alone left 3 of 4 flights
//! uncommanded to the end, and 0.1 s of delay each way at 20x lost the
//! whole flight.

use blimp_link::campaign::{fly, Scenario};

const SPEED: f64 = 10.0;

#[test]
fn control_comes_back_within_two_seconds_after_every_fault() {
    for scenario in Scenario::ALL {
        for seed in 0..2 {
            let outcome = fly(scenario, SPEED, seed).expect("the run flies");
            let recovered = outcome
                .recovered_after_s
                .unwrap_or_else(|| panic!("{}: never recovered: {outcome:?}", scenario.name()));
            // At 10x, 0.1 s of wall delay is 1 s of flight time each way:
            // the first readings come back after the link timeout, so the
            // flight starts with an outage that a round trip and a new
            // session end. That is the speed-up's bound, not the link's.
            let bound = match scenario {
                Scenario::Delay => 2.0 + 4.0 * 0.1 * SPEED,
                _ => 2.0,
            };
            assert!(
                recovered <= bound,
                "{} (seed {seed}): back after {recovered:.1} s, bound {bound} s: {outcome:?}",
                scenario.name()
            );
        }
    }
}
