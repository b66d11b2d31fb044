//! What the controller's side of either link is set to ([`LinkConfig`],
//! with its limits) and what it knows of the link ([`LinkHealth`]: up or
//! down, outages, what was accepted and dropped, what the vehicle said of
//! itself), and that health as the flight loop carries it ([`EnvHealth`]).

use blimp_core::{EnvError, EnvHealth, EnvSpec, LinkCounts, MavlinkCounts};
use serde::{Deserialize, Serialize};

use crate::protocol::LinkCounters;

/// The slowest a link may run against real time: 100 times slower. A tick
/// then lasts 10 s of wall time; any slower and a stop request (Ctrl-C,
/// SIGTERM) waits minutes for the tick to end.
pub const SPEED_MIN: f64 = 0.01;
/// The fastest a link may run against real time. At 1000x a 0.1 s tick is
/// 0.1 ms of wall time, already below what a UDP round trip and a decision
/// take on a small computer; beyond it every tick misses its deadline.
pub const SPEED_MAX: f64 = 1000.0;
/// The longest link timeout or failsafe timeout, seconds: a minute of
/// silence is an outage by any measure; a longer timeout would in effect
/// switch the failsafe off.
pub const TIMEOUT_MAX_S: f64 = 60.0;

/// `value` is a finite speed-up in [[`SPEED_MIN`], [`SPEED_MAX`]].
pub fn speed_is_valid(value: f64) -> bool {
    (SPEED_MIN..=SPEED_MAX).contains(&value)
}

/// Settings of the controller's side of the link.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LinkConfig {
    /// Wall-clock speed-up: 1 for hardware; N against a simulator server
    /// running N times faster than real time.
    pub speed: f64,
    /// No reading for this long (gondola time, seconds) means the link is
    /// lost. 1 s: ten sensor periods, so a few dropped echoes do not count.
    pub link_timeout_s: f64,
    /// How long to wait for the gondola's hello, seconds of wall time.
    pub handshake_timeout_s: f64,
    /// Highest safe height the hall allows, metres (the paper's hall: 5 m).
    pub max_height_m: f64,
    /// MAVLink links: where the signing timestamps seen are kept across
    /// runs (beside the key file: [`crate::mav::replay::state_path_for`]);
    /// `None` keeps them for this run alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub signing_state: Option<std::path::PathBuf>,
    /// MAVLink links: the telemetry log of every frame both ways
    /// ([`crate::mav::tlog`]); `None` keeps none.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tlog: Option<std::path::PathBuf>,
}

impl Default for LinkConfig {
    fn default() -> Self {
        LinkConfig {
            speed: 1.0,
            link_timeout_s: 1.0,
            handshake_timeout_s: 5.0,
            max_height_m: 5.0,
            signing_state: None,
            tlog: None,
        }
    }
}

impl LinkConfig {
    /// Check the speed-up and the link timeout (either link's `new` does).
    pub fn validate(&self) -> Result<(), EnvError> {
        if !speed_is_valid(self.speed) {
            return Err(EnvError::Invalid(format!(
                "link speed {} must be in [{SPEED_MIN}, {SPEED_MAX}] times real time",
                self.speed
            )));
        }
        if !(self.link_timeout_s > 0.0 && self.link_timeout_s <= TIMEOUT_MAX_S) {
            return Err(EnvError::Invalid(format!(
                "link_timeout_s {} must be in (0, {TIMEOUT_MAX_S}] seconds",
                self.link_timeout_s
            )));
        }
        Ok(())
    }

    /// A link's spec at `tick_s` (one tick per reading): the hall from the
    /// floor to this config's highest safe height.
    pub fn spec(&self, tick_s: f64) -> EnvSpec {
        EnvSpec {
            tick_s,
            sensor_period_s: tick_s,
            floor_m: 0.0,
            max_height_m: self.max_height_m,
        }
    }
}

/// What the gondola said about itself in its hello and status messages.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct GondolaInfo {
    /// Range readings per second.
    pub sensor_rate_hz: f64,
    /// The gondola's failsafe timeout, milliseconds.
    pub failsafe_timeout_ms: u64,
    /// The gondola's failsafe command.
    pub failsafe_command: f64,
    /// Last battery voltage reported, millivolts.
    pub battery_mv: Option<u32>,
    /// Last command the gondola said it applies.
    pub applied_command: Option<f64>,
    /// Whether the gondola last said it was in failsafe.
    pub gondola_failsafe: bool,
}

/// Link quality and state, for supervisors, summaries and live views.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LinkHealth {
    /// Readings are arriving and the gondola applies commands (it does not
    /// report its own failsafe).
    pub up: bool,
    /// Times the link was lost.
    pub outages: u64,
    /// Flight seconds spent with the link lost.
    pub seconds_lost: f64,
    /// What the receiver accepted and dropped.
    pub counters: LinkCounters,
    /// Lines dropped for length.
    pub too_long: u64,
    /// Readings received (with and without echo).
    pub readings: u64,
    /// Ticks that started after their deadline (the loop was late).
    pub deadline_misses: u64,
    /// Messages sent.
    pub sent: u64,
    /// Gondola facts (over MAVLink: the planned sensor rate and whether the
    /// vehicle reports a failsafe).
    pub gondola: GondolaInfo,
    /// MAVLink links: the frames accepted and dropped, by reason.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mavlink: Option<crate::mav::FrameCounters>,
    /// MAVLink links: the vehicle as its last HEARTBEAT described it.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub vehicle: Option<crate::mav::VehicleStatus>,
    /// MAVLink links: the telemetry log, what it holds (at the flight's end).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub tlog: Option<crate::mav::tlog::TlogCounts>,
}

impl LinkHealth {
    /// The health as the flight loop carries it: up, the gondola's own
    /// failsafe, and what the link counted.
    pub fn as_env_health(&self) -> EnvHealth {
        EnvHealth {
            up: self.up,
            vehicle_failsafe: self.gondola.gondola_failsafe,
            link: Some(LinkCounts {
                outages: self.outages,
                seconds_lost: self.seconds_lost,
                deadline_misses: self.deadline_misses,
                readings: self.readings,
                sent: self.sent,
                messages: self.counters,
                too_long: self.too_long,
                battery_mv: self.gondola.battery_mv,
                mavlink: self.mavlink.map(|m| MavlinkCounts {
                    junk_bytes: m.junk_bytes,
                    unknown_messages: m.unknown_messages,
                    unsigned: m.unsigned,
                    bad_signatures: m.bad_signatures,
                    other_systems: m.other_systems,
                }),
            }),
        }
    }
}
