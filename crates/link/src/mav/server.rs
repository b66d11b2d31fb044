//! The simulated blimp as a MAVLink vehicle on UDP, shaped after ArduPilot
//! Blimp in MANUAL mode: it runs on its own clock (`speed` times real
//! time), sends HEARTBEAT once a second (and at once when its state
//! changes), DISTANCE_SENSOR at the sensor rate and RC_CHANNELS once a
//! second to wherever its ground station's system last sent from, applies
//! the throttle channel of RC_CHANNELS_OVERRIDE from the ground station's
//! system, and goes to its failsafe command when the override is released
//! or stops for the failsafe timeout (ArduPilot's `RC_OVERRIDE_TIME`, with
//! no RC radio behind it). It never waits for the controller. Its true
//! state goes to the same CSV as the text protocol's server.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use blimp_core::{Env, GroundTruth, MotorCommand};
use blimp_sim::{SimConfig, SimEnv};
use mavlink::dialects::ardupilotmega::{
    MavAutopilot, MavDistanceSensor, MavMessage, MavModeFlag, MavSensorOrientation, MavState,
    MavType, DISTANCE_SENSOR_DATA, HEARTBEAT_DATA, RC_CHANNELS_DATA,
};

use super::address::MavOptions;
use super::frames::{Frame, FrameReader, FrameWriter};
use super::replay::ReplayGuard;
use super::vehicle::ARDUPILOT_BLIMP_MANUAL;
use crate::server::{
    listen_until, CommandHold, ServerError, ServerOptions, ServerReport, TruthCsv,
};

/// The served vehicle's system id: ArduPilot's `MAV_SYSID` default.
pub const VEHICLE_SYSTEM_ID: u8 = 1;
/// Its component: MAV_COMP_ID_AUTOPILOT1.
pub const VEHICLE_COMPONENT_ID: u8 = 1;
/// The only system whose RC overrides it obeys: ArduPilot's
/// `MAV_GCS_SYSID` default (blimp-rl's default system id).
pub const GROUND_SYSTEM_ID: u8 = 255;
/// Seconds between HEARTBEATs and RC_CHANNELS reports.
const REPORT_PERIOD_S: f64 = 1.0;
/// DISTANCE_SENSOR's covariance field, cm^2: the simulated sensor's 1 cm
/// noise.
const RANGE_COVARIANCE_CM2: u8 = 1;

fn heartbeat(state: MavState) -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: ARDUPILOT_BLIMP_MANUAL,
        mavtype: MavType::MAV_TYPE_AIRSHIP,
        autopilot: MavAutopilot::MAV_AUTOPILOT_ARDUPILOTMEGA,
        // What ArduPilot Blimp reports armed (GCS_MAVLink_Blimp.cpp).
        base_mode: MavModeFlag::MAV_MODE_FLAG_STABILIZE_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
            | MavModeFlag::MAV_MODE_FLAG_SAFETY_ARMED
            | MavModeFlag::MAV_MODE_FLAG_CUSTOM_MODE_ENABLED,
        system_status: state,
        mavlink_version: 3,
    })
}

/// Run the simulated MAVLink vehicle until `stop` is set or
/// `options.seconds` have been simulated.
pub fn serve_mavlink(
    config: SimConfig,
    options: &ServerOptions,
    stop: &Arc<AtomicBool>,
) -> Result<ServerReport, ServerError> {
    options.validate()?;
    let socket = UdpSocket::bind(options.listen)?;
    let min_cm = (config.sensor.min_range_m * 100.0)
        .round()
        .clamp(0.0, 65534.0) as u16;
    let max_cm = (config.sensor.max_range_m * 100.0)
        .round()
        .clamp(1.0, 65533.0) as u16;
    let mut env = SimEnv::new(config)?;
    let spec = env.spec();
    env.reset(options.seed)?;
    let mut log = TruthCsv::create(options.truth_log.as_deref())?;
    let secret = options
        .key
        .as_ref()
        .map(crate::auth::LinkKey::mavlink_secret);
    let replay = match (&options.signing_state, secret) {
        (Some(path), Some(_)) => ReplayGuard::load(path)?,
        _ => ReplayGuard::in_memory(),
    };
    let mut reader = FrameReader::with_replay_guard(secret, replay);
    let mut writer = FrameWriter::new(VEHICLE_SYSTEM_ID, VEHICLE_COMPONENT_ID, secret);
    let pwm = MavOptions::default();
    let mut report = ServerReport::default();
    let mut peer: Option<SocketAddr> = None;
    // The ground station that commands: its component, and when it was
    // last heard (simulated seconds). Another component of system 255 (a
    // second keyholder) is neither obeyed nor streamed to until it has been
    // silent for the failsafe timeout.
    let mut bound: Option<(u8, f64)> = None;
    let mut hold = CommandHold::new(options);
    let mut announced: Option<MavState> = None;
    let mut buffer = vec![0u8; 2048];
    let mut frames: Vec<Frame> = Vec::new();
    let started = Instant::now();
    let send =
        |socket: &UdpSocket, peer: Option<SocketAddr>, writer: &mut FrameWriter, m: &MavMessage| {
            if let Some(to) = peer {
                // A controller that went away makes sends fail: the vehicle
                // carries on.
                let _ = socket.send_to(&writer.encode(m), to);
            }
        };
    let ticks_per_report = (REPORT_PERIOD_S / spec.tick_s).round().max(1.0) as u64;
    for tick in 1u64.. {
        let sim_s = tick as f64 * spec.tick_s;
        if stop.load(Ordering::Relaxed) || options.seconds.is_some_and(|s| sim_s > s + 1e-9) {
            break;
        }
        let deadline = started + Duration::from_secs_f64(sim_s / options.speed);
        listen_until(&socket, deadline, &mut buffer, |datagram, from| {
            reader.push_datagram(datagram, &mut frames);
            for frame in frames.drain(..) {
                let system = frame.header.system_id as u8;
                let component = frame.header.component_id;
                // The commanding component, while it is alive.
                let commander = bound
                    .filter(|(_, heard_s)| sim_s - heard_s <= options.failsafe_timeout_s)
                    .map(|(c, _)| c);
                let ours = commander.is_none_or(|c| c == component);
                if system == GROUND_SYSTEM_ID {
                    if ours {
                        // Streamed to at the address its frames come from.
                        peer = Some(from);
                        if commander.is_some() {
                            bound = Some((component, sim_s));
                        }
                    } else if peer != Some(from) {
                        // Another ground station elsewhere while ours is
                        // alive: it does not redirect the stream. (Another
                        // component at our station's address, say a
                        // MAVProxy in between, is heard but not obeyed.)
                        reader.count_other_system();
                        continue;
                    }
                }
                match frame.message {
                    MavMessage::HEARTBEAT(_) => {
                        report.hellos = report.hellos.saturating_add(1);
                    }
                    MavMessage::RC_CHANNELS_OVERRIDE(o) => {
                        if system != GROUND_SYSTEM_ID
                            || !ours
                            || o.target_system != VEHICLE_SYSTEM_ID
                            || !matches!(o.target_component, 0 | VEHICLE_COMPONENT_ID)
                        {
                            reader.count_other_system();
                            continue;
                        }
                        bound = Some((component, sim_s));
                        match o.chan3_raw {
                            // Released to the RC radio, which this vehicle
                            // does not have: its radio failsafe, at once.
                            0 => hold.release(),
                            u16::MAX => {}
                            raw => hold.command(pwm.command_of(raw), sim_s, &mut report),
                        }
                    }
                    _ => {}
                }
            }
        })?;
        reader.keep_timestamps()?;
        let (applied, failsafe) = hold.applied(sim_s, spec.tick_s, &mut report);
        let (motor, _) = MotorCommand::clamped(applied);
        let step = env.step(motor)?;
        // Standby until first commanded; critical (ArduPilot's state in any
        // failsafe) once a controller has flown it and stopped.
        let state = match (failsafe, hold.ever_commanded()) {
            (false, _) => MavState::MAV_STATE_ACTIVE,
            (true, false) => MavState::MAV_STATE_STANDBY,
            (true, true) => MavState::MAV_STATE_CRITICAL,
        };
        if announced != Some(state) || tick.is_multiple_of(ticks_per_report) {
            send(&socket, peer, &mut writer, &heartbeat(state));
            announced = Some(state);
        }
        for reading in &step.observation.readings {
            let current = reading.range_m.map_or(max_cm.saturating_add(1), |m| {
                (m * 100.0).round().clamp(0.0, 65534.0) as u16
            });
            let message = MavMessage::DISTANCE_SENSOR(DISTANCE_SENSOR_DATA {
                time_boot_ms: (reading.t_s * 1000.0).round() as u32,
                min_distance: min_cm,
                max_distance: max_cm,
                current_distance: current,
                mavtype: MavDistanceSensor::MAV_DISTANCE_SENSOR_ULTRASOUND,
                id: 0,
                orientation: MavSensorOrientation::MAV_SENSOR_ROTATION_PITCH_270,
                covariance: RANGE_COVARIANCE_CM2,
            });
            send(&socket, peer, &mut writer, &message);
        }
        if tick.is_multiple_of(ticks_per_report) {
            let throttle = if failsafe { 0 } else { pwm.pwm_of(applied) };
            let unused = u16::MAX;
            let message = MavMessage::RC_CHANNELS(RC_CHANNELS_DATA {
                time_boot_ms: (sim_s * 1000.0).round() as u32,
                chan1_raw: unused,
                chan2_raw: unused,
                chan3_raw: throttle,
                chan4_raw: unused,
                chan5_raw: unused,
                chan6_raw: unused,
                chan7_raw: unused,
                chan8_raw: unused,
                chan9_raw: unused,
                chan10_raw: unused,
                chan11_raw: unused,
                chan12_raw: unused,
                chan13_raw: unused,
                chan14_raw: unused,
                chan15_raw: unused,
                chan16_raw: unused,
                chan17_raw: unused,
                chan18_raw: unused,
                chancount: 3,
                rssi: u8::MAX,
            });
            send(&socket, peer, &mut writer, &message);
        }
        let truth = env.true_state();
        log.write(truth, env.gust_n(), applied, failsafe)?;
        report.seconds = sim_s;
        report.collisions = truth.map_or(0, |t| t.collisions);
    }
    log.finish()?;
    reader.keep_timestamps_now()?;
    let c = reader.counters();
    report.counters.accepted = c.accepted;
    report.counters.malformed = c.malformed.saturating_add(c.unknown_messages);
    report.counters.checksum_failures = c.checksum_failures;
    report.counters.unauthenticated = c.unsigned.saturating_add(c.bad_signatures);
    report.mavlink = Some(c);
    Ok(report)
}
