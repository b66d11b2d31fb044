//! A MAVLink flight controller (ArduPilot Blimp, or the simulator serving
//! as one) behind the [`Env`] trait, so the learner, the pilot, the
//! failsafes, checkpoints and the live view fly it as they fly the text
//! protocol's gondola.
//!
//! One `step` is one sensor period of wall time (divided by the speed-up):
//! the held command goes out at its start as an RC_CHANNELS_OVERRIDE of the
//! throttle channel, and the DISTANCE_SENSOR (or RANGEFINDER) readings that
//! arrive until its deadline come back. blimp-rl announces itself with a
//! HEARTBEAT once a second as a companion computer and watches the
//! vehicle's: without it for [`VEHICLE_TIMEOUT_S`], the override is
//! released so the flight controller's own failsafe has the blimp.
//! Everything dropped is counted in [`LinkHealth`]. The messages and
//! parameters are in docs/mavlink.md.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use blimp_core::{
    Env, EnvError, EnvHealth, EnvSpec, GroundTruth, MotorCommand, Observation, RangeReading, Step,
    TrueState,
};
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavCmd, MavMessage, MavModeFlag, MavSensorOrientation, MavSeverity, MavState,
    MavType, COMMAND_LONG_DATA, DISTANCE_SENSOR_DATA, HEARTBEAT_DATA, NAMED_VALUE_FLOAT_DATA,
    RC_CHANNELS_OVERRIDE_DATA, STATUSTEXT_DATA,
};
use mavlink::MessageData as _;
use serde::{Deserialize, Serialize};

use super::address::{MavAddress, MavOptions};
use super::frames::{Frame, FrameReader, FrameWriter, SequenceGaps};
use super::port::MavPort;
use super::replay::ReplayGuard;
use crate::auth::LinkKey;
use crate::realtime::{Stamper, Tick, TickClock};
use crate::state::{LinkConfig, LinkHealth};

/// Seconds between our HEARTBEATs: MAVLink's heartbeat microservice rate.
pub const HEARTBEAT_PERIOD_S: f64 = 1.0;
/// Flight seconds without the vehicle's HEARTBEAT after which it counts as
/// gone and the override is released: three missed heartbeats, the usual
/// MAVLink rule for a lost connection.
pub const VEHICLE_TIMEOUT_S: f64 = 3.0;
/// A release (and the STATUSTEXT saying so) goes out this many times when
/// blimp-rl stops: over UDP one datagram may be lost.
const RELEASE_REPEATS: usize = 3;
/// ArduPilot Blimp's MANUAL mode number (Blimp/mode.h, `Mode::Number`):
/// the one mode in which the throttle stick is a thrust.
pub const ARDUPILOT_BLIMP_MANUAL: u32 = 1;
/// Ground station reports queued at most (a stalled link must not grow it).
const GROUND_QUEUE: usize = 64;
/// STATUSTEXT carries 50 characters; a longer event is sent in up to this
/// many pieces.
const STATUSTEXT_PIECES: usize = 3;
const STATUSTEXT_CHARS: usize = 50;

/// How serious a ground-station text is (MAVLink's MAV_SEVERITY, in part).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// A state change worth attention (failsafe).
    Warning,
    /// Normal but significant (resume, checkpoint).
    Notice,
    /// Information.
    Info,
}

#[derive(Debug, Clone)]
enum Report {
    Value(&'static str, f32),
    Text(Severity, String),
}

/// What the learner tells the ground station, queued here by an observer
/// and sent by the link at its next tick: NAMED_VALUE_FLOAT values and
/// STATUSTEXT events, so MAVProxy shows what the learner is doing.
#[derive(Debug, Clone, Default)]
pub struct GroundStation {
    queue: Arc<Mutex<VecDeque<Report>>>,
}

impl GroundStation {
    fn push(&self, report: Report) {
        // A poisoned lock means a panicking observer: reports are lost, the
        // flight is not.
        if let Ok(mut queue) = self.queue.lock() {
            if queue.len() >= GROUND_QUEUE {
                queue.pop_front();
            }
            queue.push_back(report);
        }
    }

    /// A named value (NAMED_VALUE_FLOAT; the name is cut to 10 bytes).
    pub fn value(&self, name: &'static str, value: f64) {
        self.push(Report::Value(name, value as f32));
    }

    /// An event (STATUSTEXT).
    pub fn text(&self, severity: Severity, text: impl Into<String>) {
        self.push(Report::Text(severity, text.into()));
    }

    fn take(&self) -> Vec<Report> {
        self.queue
            .lock()
            .map(|mut q| q.drain(..).collect())
            .unwrap_or_default()
    }
}

/// The vehicle as its HEARTBEAT describes it.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct VehicleStatus {
    /// Its system id.
    pub system_id: u8,
    /// Its autopilot's component id.
    pub component_id: u8,
    /// MAV_TYPE, by name.
    pub kind: String,
    /// MAV_AUTOPILOT, by name.
    pub autopilot: String,
    /// The autopilot's own mode number.
    pub custom_mode: u32,
    /// The mode by name where known (ArduPilot Blimp), else its number.
    pub mode: String,
    /// Whether it says its motors are armed.
    pub armed: bool,
    /// MAV_STATE, by name.
    pub system_status: String,
    /// Whether it says it is in a failsafe (MAV_STATE_CRITICAL or EMERGENCY).
    pub failsafe: bool,
    /// HEARTBEATs heard from it.
    pub heartbeats: u64,
}

fn is_ardupilot_blimp(h: &HEARTBEAT_DATA) -> bool {
    h.autopilot == MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA
        && h.mavtype == MavType::MAV_TYPE_AIRSHIP
}

/// Blimp's mode names (Blimp/mode.h).
fn mode_name(h: &HEARTBEAT_DATA) -> String {
    if is_ardupilot_blimp(h) {
        match h.custom_mode {
            0 => return "LAND".into(),
            1 => return "MANUAL".into(),
            2 => return "VELOCITY".into(),
            3 => return "LOITER".into(),
            4 => return "RTL".into(),
            _ => {}
        }
    }
    format!("custom mode {}", h.custom_mode)
}

impl VehicleStatus {
    fn update(&mut self, h: &HEARTBEAT_DATA) {
        self.kind = format!("{:?}", h.mavtype);
        self.autopilot = format!("{:?}", h.autopilot);
        self.custom_mode = h.custom_mode;
        self.mode = mode_name(h);
        self.armed = h
            .base_mode
            .contains(MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED);
        self.system_status = format!("{:?}", h.system_status);
        self.failsafe = matches!(
            h.system_status,
            MavState::MAV_STATE_CRITICAL | MavState::MAV_STATE_EMERGENCY
        );
        self.heartbeats = self.heartbeats.saturating_add(1);
    }

    /// Why the vehicle cannot be flown by the override now, if it cannot.
    fn not_flyable(&self, ardupilot_blimp: bool) -> Option<String> {
        if !self.armed {
            Some("the vehicle is disarmed".into())
        } else if self.failsafe {
            Some(format!("the vehicle reports {}", self.system_status))
        } else if ardupilot_blimp && self.custom_mode != ARDUPILOT_BLIMP_MANUAL {
            Some(format!(
                "the vehicle is in {}, not MANUAL: the throttle stick is not a thrust there",
                self.mode
            ))
        } else {
            None
        }
    }
}

/// A HEARTBEAT of a flight controller (not a ground station, a companion
/// or another component): MAVLink marks the others MAV_AUTOPILOT_INVALID.
fn is_autopilot(h: &HEARTBEAT_DATA) -> bool {
    h.autopilot != MavAutopilot::MAV_AUTOPILOT_INVALID
        && !matches!(
            h.mavtype,
            MavType::MAV_TYPE_GCS | MavType::MAV_TYPE_ONBOARD_CONTROLLER
        )
}

/// The MAVLink vehicle as an [`Env`].
pub struct MavlinkEnv {
    port: Box<dyn MavPort>,
    reader: FrameReader,
    writer: FrameWriter,
    options: MavOptions,
    config: LinkConfig,
    signed: bool,
    stop: Arc<AtomicBool>,
    ground: GroundStation,
    /// The vehicle's system and autopilot component, once heard.
    vehicle: Option<(u8, u8)>,
    ardupilot_blimp: bool,
    status: VehicleStatus,
    vehicle_sequence: SequenceGaps,
    last_vehicle_heartbeat_s: f64,
    last_heartbeat_sent_s: f64,
    /// Whether our override is in force (sent since the last release).
    overriding: bool,
    /// DISTANCE_SENSOR seen: ArduPilot sends RANGEFINDER too, which is
    /// then ignored (the same reading twice would count double).
    distance_sensor_seen: bool,
    tick_s: f64,
    clock: TickClock,
    /// Readings on the flight's clock by the vehicle's boot clock (its
    /// offset from the first timed reading).
    stamper: Stamper,
    last_boot_ms: Option<u32>,
    last_reading_heard_s: f64,
    /// Why the vehicle could not be flown at the last tick (said once).
    not_flyable: Option<String>,
    health: LinkHealth,
    frames: Vec<Frame>,
    /// The telemetry log, if the flight keeps one.
    tlog: Option<Box<super::tlog::Tlog>>,
}

impl MavlinkEnv {
    /// A vehicle on `port` as `address` describes; frames are signed with
    /// `key` and only signed ones accepted, or (`None`: `--insecure`)
    /// neither. `stop` ends the flight at the next tick.
    pub fn new(
        port: Box<dyn MavPort>,
        address: &MavAddress,
        config: LinkConfig,
        key: Option<LinkKey>,
        stop: Arc<AtomicBool>,
    ) -> Result<MavlinkEnv, EnvError> {
        config.validate()?;
        let secret = key.as_ref().map(LinkKey::mavlink_secret);
        let options = address.options.clone();
        let mut health = LinkHealth::default();
        health.gondola.sensor_rate_hz = options.sensor_rate_hz;
        let (tick_s, speed) = (1.0 / options.sensor_rate_hz, config.speed);
        let replay = match (&config.signing_state, secret) {
            (Some(path), Some(_)) => ReplayGuard::load(path)
                .map_err(|e| EnvError::Invalid(blimp_core::error_chain(&e)))?,
            _ => ReplayGuard::in_memory(),
        };
        let tlog = match &config.tlog {
            Some(path) => Some(Box::new(
                super::tlog::Tlog::create(path).map_err(EnvError::LinkIo)?,
            )),
            None => None,
        };
        Ok(MavlinkEnv {
            port,
            reader: FrameReader::with_replay_guard(secret, replay),
            writer: FrameWriter::new(options.system_id, options.component_id, secret),
            tick_s,
            options,
            config,
            signed: secret.is_some(),
            stop,
            ground: GroundStation::default(),
            vehicle: None,
            ardupilot_blimp: false,
            status: VehicleStatus::default(),
            vehicle_sequence: SequenceGaps::default(),
            last_vehicle_heartbeat_s: 0.0,
            last_heartbeat_sent_s: f64::NEG_INFINITY,
            overriding: false,
            distance_sensor_seen: false,
            clock: TickClock::new(tick_s, speed),
            stamper: Stamper::default(),
            last_boot_ms: None,
            last_reading_heard_s: 0.0,
            not_flyable: None,
            health,
            frames: Vec::new(),
            tlog,
        })
        .map(|mut env| {
            if env.tlog.is_some() {
                env.reader.record();
            }
            env
        })
    }

    /// Where the learner's reports for the ground station go.
    pub fn ground_station(&self) -> GroundStation {
        self.ground.clone()
    }

    /// The link's health in full.
    pub fn link_health(&self) -> &LinkHealth {
        &self.health
    }

    fn send(&mut self, message: &MavMessage) -> Result<(), EnvError> {
        let frame = self.writer.encode(message);
        self.port.send(&frame).map_err(EnvError::LinkIo)?;
        if let Some(tlog) = self.tlog.as_mut() {
            tlog.sent(&frame);
        }
        self.health.sent = self.health.sent.saturating_add(1);
        Ok(())
    }

    fn heartbeat(&mut self) -> Result<(), EnvError> {
        self.send(&MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode: 0,
            mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
            autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
            base_mode: MavModeFlag::empty(),
            system_status: MavState::MAV_STATE_ACTIVE,
            mavlink_version: 3,
        }))
    }

    /// The override of the throttle channel at `pwm` (0: released to the
    /// RC radio); the other channels are left alone (UINT16_MAX).
    fn override_throttle(&mut self, pwm: u16) -> Result<(), EnvError> {
        let (target_system, target_component) = self.vehicle.unwrap_or((0, 0));
        let mut channels = [u16::MAX; 8];
        channels[usize::from(self.options.throttle_channel - 1)] = pwm;
        self.send(&MavMessage::RC_CHANNELS_OVERRIDE(
            RC_CHANNELS_OVERRIDE_DATA {
                chan1_raw: channels[0],
                chan2_raw: channels[1],
                chan3_raw: channels[2],
                chan4_raw: channels[3],
                chan5_raw: channels[4],
                chan6_raw: channels[5],
                chan7_raw: channels[6],
                chan8_raw: channels[7],
                target_system,
                target_component,
            },
        ))
    }

    /// Ask the vehicle for DISTANCE_SENSOR at the planned rate
    /// (MAV_CMD_SET_MESSAGE_INTERVAL): a vehicle whose telemetry streams
    /// send it slower, or not at all, then sends it at one reading a tick.
    fn request_readings(&mut self) -> Result<(), EnvError> {
        let (target_system, target_component) = self.vehicle.unwrap_or((0, 0));
        self.send(&MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            // DISTANCE_SENSOR's message id, and its interval in microseconds.
            param1: DISTANCE_SENSOR_DATA::ID as f32,
            param2: (1e6 / self.options.sensor_rate_hz) as f32,
            param3: 0.0,
            param4: 0.0,
            param5: 0.0,
            param6: 0.0,
            param7: 0.0,
            command: MavCmd::MAV_CMD_SET_MESSAGE_INTERVAL,
            target_system,
            target_component,
            confirmation: 0,
        }))
    }

    fn status_text(&mut self, severity: Severity, text: &str) -> Result<(), EnvError> {
        let severity = match severity {
            Severity::Warning => MavSeverity::MAV_SEVERITY_WARNING,
            Severity::Notice => MavSeverity::MAV_SEVERITY_NOTICE,
            Severity::Info => MavSeverity::MAV_SEVERITY_INFO,
        };
        let chars: Vec<char> = text.chars().collect();
        for piece in chars.chunks(STATUSTEXT_CHARS).take(STATUSTEXT_PIECES) {
            let mut piece: String = piece.iter().collect();
            // At most 50 bytes: a multi-byte character is cut whole.
            while piece.len() > STATUSTEXT_CHARS {
                piece.pop();
            }
            self.send(&MavMessage::STATUSTEXT(STATUSTEXT_DATA {
                severity,
                text: piece.as_str().into(),
            }))?;
        }
        Ok(())
    }

    fn send_reports(&mut self) -> Result<(), EnvError> {
        let boot_ms = self.flight_ms();
        for report in self.ground.take() {
            match report {
                Report::Value(name, value) => {
                    self.send(&MavMessage::NAMED_VALUE_FLOAT(NAMED_VALUE_FLOAT_DATA {
                        time_boot_ms: boot_ms,
                        value,
                        name: name.into(),
                    }))?;
                }
                Report::Text(severity, text) => self.status_text(severity, &text)?,
            }
        }
        Ok(())
    }

    fn flight_ms(&self) -> u32 {
        (self.clock.ticks() as f64 * self.tick_s * 1000.0).round() as u32
    }

    /// Release the override and say so, now: when blimp-rl stops (the
    /// flight's end, a signal, an error) the flight controller's own RC
    /// input and failsafe take the blimp back at once instead of after its
    /// override timeout.
    pub fn release(&mut self, why: &str) -> Result<(), EnvError> {
        for _ in 0..RELEASE_REPEATS {
            self.override_throttle(0)?;
        }
        self.overriding = false;
        // The flight is over: the timestamps seen are kept for the next.
        self.reader
            .keep_timestamps_now()
            .map_err(|e| EnvError::Invalid(blimp_core::error_chain(&e)))?;
        let text = format!("blimp-rl {why}: RC override released");
        let said = self.status_text(Severity::Warning, &text);
        if let Some(tlog) = self.tlog.as_mut() {
            tlog.finish();
            self.health.tlog = Some(tlog.counts().clone());
        }
        said
    }

    /// Wait up to `timeout` for frames, into the link's reusable buffer
    /// (given back with `self.frames = frames` once read).
    fn receive(&mut self, timeout: Duration) -> Result<Vec<Frame>, EnvError> {
        let mut frames = std::mem::take(&mut self.frames);
        frames.clear();
        self.port
            .receive(timeout, &mut self.reader, &mut frames)
            .map_err(EnvError::LinkIo)?;
        if let Some(tlog) = self.tlog.as_mut() {
            for frame in self.reader.take_recorded() {
                tlog.received(&frame);
            }
        }
        Ok(frames)
    }

    /// The vehicle's HEARTBEAT: its state, and the health's copy of it
    /// (refreshed here, once a second, not at every tick).
    fn heard_heartbeat(&mut self, h: &HEARTBEAT_DATA) {
        self.status.update(h);
        self.ardupilot_blimp = is_ardupilot_blimp(h);
        self.health.vehicle = Some(self.status.clone());
        self.health.gondola.gondola_failsafe = self.status.failsafe;
    }

    /// Take in what arrived; readings go to `readings`.
    fn absorb(&mut self, frames: &[Frame], now_s: f64, readings: &mut Vec<RangeReading>) {
        for frame in frames {
            let system = frame.header.system_id as u8;
            let component = frame.header.component_id;
            if (system, component) == (self.options.system_id, self.options.component_id) {
                // Our own frames, echoed by a router or a broadcast.
                continue;
            }
            let Some((vehicle_system, vehicle_component)) = self.vehicle else {
                continue;
            };
            if system != vehicle_system {
                self.reader.count_other_system();
                continue;
            }
            if component == vehicle_component {
                let lost = self.vehicle_sequence.skipped(frame.header.sequence);
                self.reader.count_lost(lost);
            }
            match &frame.message {
                MavMessage::HEARTBEAT(h) if component == vehicle_component => {
                    self.heard_heartbeat(h);
                    self.last_vehicle_heartbeat_s = now_s;
                }
                MavMessage::DISTANCE_SENSOR(d)
                    if d.orientation == MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270 =>
                {
                    self.distance_sensor_seen = true;
                    let t_s = self.stamp(d, now_s);
                    readings.push(RangeReading {
                        t_s,
                        range_m: range_of(d),
                    });
                    self.last_reading_heard_s = now_s;
                }
                MavMessage::RANGEFINDER(r) if !self.distance_sensor_seen => {
                    let t_s = self.stamper.stamp_now(now_s);
                    let distance = f64::from(r.distance);
                    readings.push(RangeReading {
                        t_s,
                        range_m: (distance.is_finite() && distance > 0.0).then_some(distance),
                    });
                    self.last_reading_heard_s = now_s;
                }
                _ => {}
            }
        }
    }

    /// A DISTANCE_SENSOR reading's time on the flight clock, by the
    /// vehicle's boot clock: kept in order and never in the future (the
    /// filter needs both); a boot clock that went back (a reboot) starts
    /// the mapping anew.
    fn stamp(&mut self, d: &DISTANCE_SENSOR_DATA, now_s: f64) -> f64 {
        if self
            .last_boot_ms
            .is_some_and(|last| d.time_boot_ms.saturating_add(1000) < last)
        {
            self.stamper.clock_restarted();
        }
        self.last_boot_ms = Some(d.time_boot_ms);
        self.stamper
            .stamp(f64::from(d.time_boot_ms) / 1000.0, now_s)
    }

    fn receive_until(
        &mut self,
        deadline: Instant,
        now_s: f64,
        readings: &mut Vec<RangeReading>,
    ) -> Result<(), EnvError> {
        loop {
            // At least one look per tick, even a late one: what waits in
            // the socket is read now, not a tick later.
            let frames = self.receive(deadline.saturating_duration_since(Instant::now()))?;
            self.absorb(&frames, now_s, readings);
            self.frames = frames;
            if Instant::now() >= deadline {
                return Ok(());
            }
        }
    }

    fn refresh_counters(&mut self) {
        let c = self.reader.counters();
        let counters = &mut self.health.counters;
        counters.accepted = c.accepted;
        counters.malformed = c.malformed.saturating_add(c.unknown_messages);
        counters.checksum_failures = c.checksum_failures;
        counters.lost = c.lost;
        counters.unauthenticated = c.unsigned.saturating_add(c.bad_signatures);
        self.health.mavlink = Some(c);
    }

    /// Accept the first flight controller's HEARTBEAT (of the configured
    /// system, if one is).
    fn vehicle_heard(&mut self, frames: &[Frame]) -> bool {
        for frame in frames {
            let MavMessage::HEARTBEAT(h) = &frame.message else {
                continue;
            };
            let system = frame.header.system_id as u8;
            let ours = (system, frame.header.component_id)
                == (self.options.system_id, self.options.component_id);
            if ours || !is_autopilot(h) || self.options.target_system.is_some_and(|t| t != system) {
                continue;
            }
            self.vehicle = Some((system, frame.header.component_id));
            self.port.follow(system);
            self.status = VehicleStatus {
                system_id: system,
                component_id: frame.header.component_id,
                ..VehicleStatus::default()
            };
            self.heard_heartbeat(h);
            self.vehicle_sequence.skipped(frame.header.sequence);
            break;
        }
        self.vehicle.is_some()
    }
}

/// A DISTANCE_SENSOR's range in metres, or `None` (no echo) when it says
/// the reading is outside the sensor's own limits (ArduPilot sends
/// max_distance + 1 then) or unknown (UINT16_MAX).
fn range_of(d: &DISTANCE_SENSOR_DATA) -> Option<f64> {
    let cm = d.current_distance;
    (cm != u16::MAX && cm >= d.min_distance && cm <= d.max_distance && cm > 0)
        .then(|| f64::from(cm) / 100.0)
}

impl Env for MavlinkEnv {
    fn health(&self) -> Option<EnvHealth> {
        Some(self.health.as_env_health())
    }

    fn spec(&self) -> EnvSpec {
        self.config.spec(self.tick_s)
    }

    /// Wait for the vehicle's HEARTBEAT, announcing ourselves once a second
    /// (of flight time), then start the flight clock. The seed is unused.
    fn reset(&mut self, _seed: u64) -> Result<Observation, EnvError> {
        let begun = Instant::now();
        let deadline = begun + Duration::from_secs_f64(self.config.handshake_timeout_s.max(0.1));
        let period = Duration::from_secs_f64(HEARTBEAT_PERIOD_S / self.config.speed);
        self.vehicle = None;
        loop {
            self.heartbeat()?;
            let next = (Instant::now() + period).min(deadline);
            while Instant::now() < next {
                let frames = self.receive(next.saturating_duration_since(Instant::now()))?;
                let heard = self.vehicle_heard(&frames);
                self.frames = frames;
                if heard {
                    self.clock.start(self.tick_s);
                    self.stamper.reset();
                    self.last_boot_ms = None;
                    self.last_reading_heard_s = 0.0;
                    self.last_vehicle_heartbeat_s = 0.0;
                    self.last_heartbeat_sent_s = 0.0;
                    self.health.up = true;
                    self.refresh_counters();
                    let hello = format!(
                        "blimp-rl connected to {} {}",
                        self.status.kind.trim_start_matches("MAV_TYPE_"),
                        self.status.system_id
                    );
                    self.status_text(Severity::Info, &hello)?;
                    self.request_readings()?;
                    return Ok(Observation::default());
                }
            }
            if Instant::now() >= deadline {
                self.refresh_counters();
                let c = self.reader.counters();
                let why = if c.unsigned > 0 && self.signed {
                    format!(" {} unsigned frame(s) arrived and were dropped: is signing set up on the vehicle with this key (docs/mavlink.md)?", c.unsigned)
                } else if c.bad_signatures > 0 {
                    format!(
                        " {} frame(s) were signed with another key.",
                        c.bad_signatures
                    )
                } else if c.accepted > 0 {
                    format!(
                        " {} frame(s) arrived, none a flight controller's HEARTBEAT{}.",
                        c.accepted,
                        self.options
                            .target_system
                            .map_or(String::new(), |t| format!(" of system {t}"))
                    )
                } else {
                    String::new()
                };
                return Err(EnvError::Link(format!(
                    "no HEARTBEAT from a flight controller within {} s (is it powered, MAVLink on that port, the address right?).{why}",
                    self.config.handshake_timeout_s
                )));
            }
        }
    }

    fn step(&mut self, command: MotorCommand) -> Result<Step, EnvError> {
        let Tick {
            now_s,
            deadline,
            late,
            ..
        } = self.clock.next()?;
        self.reader
            .keep_timestamps()
            .map_err(|e| EnvError::Invalid(blimp_core::error_chain(&e)))?;
        let vehicle_heard = now_s - self.last_vehicle_heartbeat_s <= VEHICLE_TIMEOUT_S;
        if vehicle_heard {
            let pwm = self.options.pwm_of(command.value());
            self.override_throttle(pwm)?;
            self.overriding = true;
        } else if self.overriding {
            // The vehicle is gone: whatever comes back first must be its
            // own RC input and failsafe, not our last command.
            self.override_throttle(0)?;
            self.overriding = false;
        }
        if now_s - self.last_heartbeat_sent_s >= HEARTBEAT_PERIOD_S - 1e-9 {
            self.heartbeat()?;
            self.last_heartbeat_sent_s = now_s;
        }
        self.send_reports()?;
        let mut readings = Vec::new();
        self.receive_until(deadline, now_s, &mut readings)?;
        let hearing = now_s - self.last_reading_heard_s <= self.config.link_timeout_s;
        let vehicle_heard = now_s - self.last_vehicle_heartbeat_s <= VEHICLE_TIMEOUT_S;
        let not_flyable = if !vehicle_heard {
            Some(format!(
                "no HEARTBEAT from the vehicle for {VEHICLE_TIMEOUT_S} s"
            ))
        } else {
            self.status.not_flyable(self.ardupilot_blimp)
        };
        if not_flyable != self.not_flyable {
            if let Some(why) = &not_flyable {
                let text = format!("blimp-rl paused: {why}");
                self.status_text(Severity::Warning, &text)?;
            }
            self.not_flyable = not_flyable;
        }
        let up = hearing && self.not_flyable.is_none();
        self.health
            .account_tick(up, self.tick_s, readings.len(), late);
        self.refresh_counters();
        Ok(Step {
            observation: Observation { readings },
            terminated: false,
            truncated: self.stop.load(Ordering::Relaxed),
        })
    }
}

impl GroundTruth for MavlinkEnv {
    /// A real vehicle does not know its true state.
    fn true_state(&self) -> Option<TrueState> {
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mav::dialect::RANGEFINDER_DATA;
    use mavlink::dialects::ardupilotmega::MavDistanceSensor;

    type Queue = Arc<Mutex<VecDeque<Vec<u8>>>>;

    /// A port in memory: the test queues the vehicle's datagrams and reads
    /// what the env sent.
    struct FakePort {
        inbox: Queue,
        sent: Arc<Mutex<Vec<Vec<u8>>>>,
    }

    impl MavPort for FakePort {
        fn send(&mut self, frame: &[u8]) -> std::io::Result<()> {
            self.sent.lock().expect("lock").push(frame.to_vec());
            Ok(())
        }

        fn receive(
            &mut self,
            timeout: Duration,
            reader: &mut FrameReader,
            out: &mut Vec<Frame>,
        ) -> std::io::Result<()> {
            let queued: Vec<Vec<u8>> = self.inbox.lock().expect("lock").drain(..).collect();
            if queued.is_empty() {
                std::thread::sleep(timeout.min(Duration::from_micros(200)));
            }
            for datagram in &queued {
                reader.push_datagram(datagram, out);
            }
            Ok(())
        }
    }

    struct Bench {
        env: MavlinkEnv,
        inbox: Queue,
        sent: Arc<Mutex<Vec<Vec<u8>>>>,
        vehicle: FrameWriter,
        stranger: FrameWriter,
    }

    fn heartbeat(custom_mode: u32, state: MavState) -> MavMessage {
        MavMessage::HEARTBEAT(HEARTBEAT_DATA {
            custom_mode,
            mavtype: MavType::MAV_TYPE_AIRSHIP,
            autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
            base_mode: MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED,
            system_status: state,
            mavlink_version: 3,
        })
    }

    fn distance(t_ms: u32, cm: u16) -> MavMessage {
        MavMessage::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
            time_boot_ms: t_ms,
            min_distance: 3,
            max_distance: 600,
            current_distance: cm,
            mavtype: MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND,
            id: 0,
            orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
            covariance: 1,
        })
    }

    impl Bench {
        /// An env at 100x (a 1 ms tick), reset against a vehicle that has
        /// said its first HEARTBEAT; what is queued before a step arrives
        /// in it.
        fn new() -> Bench {
            let inbox: Queue = Arc::default();
            let sent = Arc::new(Mutex::new(Vec::new()));
            let port = FakePort {
                inbox: Arc::clone(&inbox),
                sent: Arc::clone(&sent),
            };
            let address: MavAddress = "mavlink+udp://127.0.0.1:9".parse().expect("address");
            let config = LinkConfig {
                speed: 100.0,
                link_timeout_s: 1.0,
                ..LinkConfig::default()
            };
            let env = MavlinkEnv::new(
                Box::new(port),
                &address,
                config,
                None,
                Arc::new(AtomicBool::new(false)),
            )
            .expect("env");
            let mut bench = Bench {
                env,
                inbox,
                sent,
                vehicle: FrameWriter::new(1, 1, None),
                stranger: FrameWriter::new(9, 1, None),
            };
            bench.vehicle_says(&heartbeat(1, MavState::MAV_STATE_ACTIVE));
            bench.env.reset(0).expect("reset");
            bench
        }

        fn vehicle_says(&mut self, m: &MavMessage) {
            let frame = self.vehicle.encode(m);
            self.inbox.lock().expect("lock").push_back(frame);
        }

        fn stranger_says(&mut self, m: &MavMessage) {
            let frame = self.stranger.encode(m);
            self.inbox.lock().expect("lock").push_back(frame);
        }

        fn step(&mut self, command: f64) -> Step {
            let (command, _) = MotorCommand::clamped(command);
            self.env.step(command).expect("step")
        }

        /// The throttle PWMs of the overrides sent since the last call.
        fn overrides(&mut self) -> Vec<u16> {
            let frames: Vec<Vec<u8>> = std::mem::take(&mut *self.sent.lock().expect("lock"));
            let mut reader = FrameReader::new(None);
            let mut out = Vec::new();
            for f in &frames {
                reader.push_datagram(f, &mut out);
            }
            out.iter()
                .filter_map(|f| match &f.message {
                    MavMessage::RC_CHANNELS_OVERRIDE(o) => Some(o.chan3_raw),
                    _ => None,
                })
                .collect()
        }
    }

    #[test]
    fn readings_arrive_stamped_and_out_of_range_ones_read_as_no_echo() {
        let mut b = Bench::new();
        b.vehicle_says(&distance(5_000, 150));
        b.vehicle_says(&distance(5_100, 601));
        b.vehicle_says(&distance(5_200, u16::MAX));
        let mut readings = Vec::new();
        for _ in 0..5 {
            readings.extend(b.step(0.3).observation.readings);
        }
        let ranges: Vec<Option<f64>> = readings.iter().map(|r| r.range_m).collect();
        assert_eq!(ranges, [Some(1.5), None, None]);
        assert!(readings.windows(2).all(|w| w[0].t_s <= w[1].t_s));
        assert_eq!(b.overrides(), [1620; 5], "0.3 is 1500 + 0.3 x 400 us");
    }

    #[test]
    fn rangefinder_counts_until_a_distance_sensor_speaks() {
        let mut b = Bench::new();
        b.vehicle_says(&MavMessage::RANGEFINDER(RANGEFINDER_DATA {
            distance: 1.25,
            voltage: 0.0,
        }));
        b.vehicle_says(&distance(1_000, 140));
        b.vehicle_says(&MavMessage::RANGEFINDER(RANGEFINDER_DATA {
            distance: 1.26,
            voltage: 0.0,
        }));
        let mut ranges = Vec::new();
        for _ in 0..5 {
            ranges.extend(b.step(0.0).observation.readings.iter().map(|r| r.range_m));
        }
        assert_eq!(ranges, [Some(1.25), Some(1.4)]);
    }

    #[test]
    fn other_systems_are_counted_and_never_read() {
        let mut b = Bench::new();
        b.stranger_says(&distance(1_000, 300));
        b.stranger_says(&heartbeat(1, MavState::MAV_STATE_ACTIVE));
        let mut readings = 0;
        for _ in 0..5 {
            readings += b.step(0.0).observation.readings.len();
        }
        assert_eq!(readings, 0);
        assert_eq!(
            b.env.link_health().mavlink.map(|m| m.other_systems),
            Some(2)
        );
    }

    #[test]
    fn a_mode_other_than_manual_or_a_failsafe_pauses_flying() {
        let mut b = Bench::new();
        b.vehicle_says(&distance(1_000, 150));
        b.step(0.0);
        assert!(b.env.link_health().up);
        b.vehicle_says(&heartbeat(3, MavState::MAV_STATE_ACTIVE));
        b.vehicle_says(&distance(1_100, 150));
        b.step(0.0);
        assert!(!b.env.link_health().up, "LOITER is not MANUAL");
        assert_eq!(b.env.link_health().outages, 1);
        b.vehicle_says(&heartbeat(1, MavState::MAV_STATE_CRITICAL));
        b.vehicle_says(&distance(1_200, 150));
        b.step(0.0);
        let health = b.env.link_health();
        assert!(!health.up && health.gondola.gondola_failsafe);
        b.vehicle_says(&heartbeat(1, MavState::MAV_STATE_ACTIVE));
        b.vehicle_says(&distance(1_300, 150));
        b.step(0.0);
        assert!(b.env.link_health().up);
    }

    #[test]
    fn a_silent_vehicle_gets_its_override_released_and_no_more() {
        let mut b = Bench::new();
        b.step(0.5);
        assert_eq!(b.overrides(), [1700]);
        // 3 s of flight without a HEARTBEAT: 30 ticks, then the release.
        for _ in 0..30 {
            b.step(0.5);
        }
        assert_eq!(
            b.overrides(),
            [1700; 29].iter().copied().chain([0]).collect::<Vec<_>>()
        );
        for _ in 0..20 {
            b.step(0.5);
        }
        assert!(
            b.overrides().is_empty(),
            "nothing while the vehicle is silent"
        );
        // It speaks again: overrides resume.
        b.vehicle_says(&heartbeat(1, MavState::MAV_STATE_ACTIVE));
        b.step(0.5);
        b.step(0.5);
        assert_eq!(b.overrides(), [1700]);
    }

    #[test]
    fn release_sends_a_zero_override_and_says_so() {
        let mut b = Bench::new();
        b.step(0.2);
        b.overrides();
        b.env.release("stopped").expect("release");
        let sent: Vec<Vec<u8>> = b.sent.lock().expect("lock").clone();
        assert_eq!(b.overrides(), [0; RELEASE_REPEATS]);
        let mut reader = FrameReader::new(None);
        let mut out = Vec::new();
        for f in &sent {
            reader.push_datagram(f, &mut out);
        }
        assert!(out.iter().any(|f| matches!(&f.message,
            MavMessage::STATUSTEXT(t) if t.text.to_str().is_ok_and(|s| s.contains("RC override released")))));
    }
}
