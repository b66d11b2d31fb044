//! The environment contract shared by the simulator and the real blimp.
//!
//! Modelled on Gymnasium's `Env`: `reset(seed)` starts an episode and
//! `step(action)` advances one tick. A tick returns what a real blimp's
//! controller would receive in that interval (the range readings, each
//! timestamped, some missing) and never the true state: the simulator exposes
//! its true state through [`GroundTruth`], kept apart from [`Env`] and used by
//! the flight loop for scoring and logging only. What only a link has
//! (silence, dropped lines) is reported as [`EnvHealth`].
//!
//! There is no reward here on purpose: the reward `-|d|` depends on the target
//! altitude, which belongs to the task, not to the vehicle.

use serde::{Deserialize, Serialize};

use crate::MotorCommand;

/// One ultrasound measurement as the controller receives it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RangeReading {
    /// When the echo was taken, seconds since reset, on the vehicle's clock.
    pub t_s: f64,
    /// Measured distance to the floor, metres; `None` when no echo came back.
    pub range_m: Option<f64>,
}

/// What `reset` and `step` hand to the controller.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Observation {
    /// The readings that arrived during the interval, oldest first (may be empty).
    pub readings: Vec<RangeReading>,
}

/// The result of one tick.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Step {
    /// What the sensor delivered during the tick.
    pub observation: Observation,
    /// A real terminal state was reached (for the simulator: only when configured
    /// to end on a collision; online learning never ends the flight).
    pub terminated: bool,
    /// The episode was cut off from outside (time limit, lost link).
    pub truncated: bool,
}

/// Static facts about an environment, for the flight loop and for checks.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EnvSpec {
    /// Length of one `step`, seconds.
    pub tick_s: f64,
    /// Nominal interval between two range readings, seconds.
    pub sensor_period_s: f64,
    /// Height of the floor, metres (0 by convention).
    pub floor_m: f64,
    /// Highest height the range sensor can reach before the hull touches the ceiling, metres.
    pub max_height_m: f64,
}

/// Why an environment could not step.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum EnvError {
    /// `step` was called before `reset`.
    #[error("step called before reset")]
    NotReset,
    /// The link to the vehicle failed (a protocol or handshake problem).
    #[error("link to the vehicle failed: {0}")]
    Link(String),
    /// The link's transport failed (socket or serial port).
    #[error("link to the vehicle failed")]
    LinkIo(#[from] std::io::Error),
    /// The environment is in a state it cannot continue from.
    #[error("environment cannot continue: {0}")]
    Invalid(String),
}

/// What an environment says about its own health (a link's, for hardware).
/// Missing fields read as their defaults, so a record with more or fewer
/// counters (an older file) still reads.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct EnvHealth {
    /// Readings are arriving: the vehicle can be flown.
    pub up: bool,
    /// The vehicle says it is in its own failsafe (motors at its failsafe command).
    pub vehicle_failsafe: bool,
    /// What the link counted, for logs and live views (`None`: no link).
    /// Typed, so that a reader names a field the compiler checks; copied at
    /// every tick without allocating.
    pub link: Option<LinkCounts>,
}

/// What a link to the vehicle counted since it opened. Missing fields read
/// as zero.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct LinkCounts {
    /// Times the link was lost.
    pub outages: u64,
    /// Flight seconds spent with the link lost.
    pub seconds_lost: f64,
    /// Ticks that started after their deadline (the loop was late).
    pub deadline_misses: u64,
    /// Readings received.
    pub readings: u64,
    /// Messages sent.
    pub sent: u64,
    /// What the receiver accepted and dropped.
    pub messages: LinkCounters,
    /// Lines dropped for length.
    pub too_long: u64,
    /// The vehicle's battery, millivolts, if it reports it.
    pub battery_mv: Option<u32>,
    /// MAVLink links: the frames dropped by reason.
    pub mavlink: Option<MavlinkCounts>,
}

/// Counts of what a receiver saw on a link.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct LinkCounters {
    /// Frames accepted.
    pub accepted: u64,
    /// Lines that were not messages (framing, fields, unknown type, too long).
    pub malformed: u64,
    /// Lines whose checksum failed.
    pub checksum_failures: u64,
    /// Frames seen before (same sequence number), dropped.
    pub duplicates: u64,
    /// Frames older than the newest, dropped.
    pub out_of_order: u64,
    /// Sequence numbers skipped (frames that never arrived, or arrive late).
    pub lost: u64,
    /// Lines without a valid MAC of the session or its handshake (version
    /// 2): a stranger's, a replay of another session's, or corrupted. They
    /// are dropped before anything in them is believed, so they move no
    /// sequence number.
    #[serde(default)]
    pub unauthenticated: u64,
}

/// What a MAVLink link dropped, by reason.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default)]
pub struct MavlinkCounts {
    /// Bytes that were no frame.
    pub junk_bytes: u64,
    /// Frames of messages this side does not know.
    pub unknown_messages: u64,
    /// Frames without a signature where one is required.
    pub unsigned: u64,
    /// Frames whose signature does not check.
    pub bad_signatures: u64,
    /// Frames from other systems.
    pub other_systems: u64,
}

/// A vertical-axis blimp the controller can fly: simulated or real.
pub trait Env {
    /// Static facts: tick length, sensor rate, flight envelope.
    fn spec(&self) -> EnvSpec;

    /// Start a new flight from the configured start state, with all randomness drawn from `seed`.
    fn reset(&mut self, seed: u64) -> Result<Observation, EnvError>;

    /// How the environment is doing, for the flight loop to pass on to the
    /// controller and the observers. A simulator has nothing to report
    /// (`None`); a link to hardware reports whether readings arrive.
    fn health(&self) -> Option<EnvHealth> {
        None
    }

    /// Apply `command` for one tick (zero-order hold) and return what arrived meanwhile.
    ///
    /// A `MotorCommand` is in range by construction: the flight loop turns a
    /// controller's raw wish into one with [`MotorCommand::clamped`] and counts
    /// every clamping, so nothing out of range is accepted silently.
    fn step(&mut self, command: MotorCommand) -> Result<Step, EnvError>;
}

/// The true vertical state of a simulated blimp, for evaluation and logging only.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TrueState {
    /// Simulated time, seconds since reset.
    pub t_s: f64,
    /// Height of the range sensor above the floor, metres.
    pub height_m: f64,
    /// Vertical velocity, metres per second, positive upward.
    pub velocity_mps: f64,
    /// Contacts with floor or ceiling after the first lift-off, so far.
    pub collisions: u32,
}

/// Access to the true state, which only a simulator has.
///
/// Kept apart from [`Env`] on purpose: a controller is handed estimates, never
/// an environment, and the flight loop uses this only to score and log a flight.
/// Real hardware returns `None`.
pub trait GroundTruth {
    /// The true state now, if this environment knows it.
    fn true_state(&self) -> Option<TrueState>;
}
