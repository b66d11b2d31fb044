//! # blimp-link: fly a real gondola
//!
//! The controller and the gondola (the board on the blimp that reads the
//! ultrasound sensor and drives the motors) talk a small line protocol
//! ([`protocol`], specified in `docs/protocol.md`) over UDP or a serial line
//! ([`transport`]). [`gondola::GondolaEnv`] puts the gondola behind the same
//! `Env` trait as the simulator, so the flight loop and the learner do not
//! know which they fly; [`server`] is the simulator speaking the gondola's
//! side, for tests and for rehearsing a flight. [`mav`] does the same for
//! flight controllers that speak MAVLink 2 (docs/mavlink.md), and
//! [`link_env::LinkEnv`] is either, chosen by the address. What the
//! controller's side is set to and knows of its link is in [`state`]; the
//! real-time bookkeeping both protocols share (the tick clock, stamping,
//! outages) in one private module. How the controller comes back after an
//! outage is [`recovery`] (the timers) and [`supervisor`] (what it knows of
//! the gondola); [`fault_proxy`] is a faulty loopback network to test it.
#![deny(missing_docs)]

pub mod auth;
pub mod campaign;
pub mod fault_proxy;
pub mod gondola;
pub mod link_env;
pub mod mav;
pub mod protocol;
mod realtime;
pub mod recovery;
pub mod server;
pub mod session;
pub mod state;
pub mod supervisor;
pub mod transport;

pub use gondola::GondolaEnv;

/// Every form of link address `blimp fly --link` takes, for messages that
/// refuse one.
pub const EVERY_SCHEME: &str = "expected udp://HOST:PORT or serial://PATH?baud=N (a gondola), or mavlink+udp://HOST:PORT, mavlink+udpin://HOST:PORT or mavlink+serial://PATH?baud=N (a MAVLink flight controller)";
pub use link_env::{AnyAddress, LinkEnv, LinkEnvError};
pub use protocol::{LinkCounters, Message};
pub use server::{serve, ServerOptions, ServerReport};
pub use state::{
    speed_is_valid, GondolaInfo, LinkConfig, LinkHealth, SPEED_MAX, SPEED_MIN, TIMEOUT_MAX_S,
};
pub use transport::{LinkAddress, LinkError, Transport};
