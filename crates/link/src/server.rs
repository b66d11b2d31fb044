//! The simulated blimp as a gondola would be, on a UDP socket: it runs on its
//! own clock (`speed` times real time), streams readings at the sensor rate
//! to whichever controller said hello last, applies the last command it got,
//! and falls back to the failsafe command when commands stop. It never waits
//! for the controller. Its true state goes to a CSV file for evaluation.

use std::io::Write as _;
use std::net::{SocketAddr, UdpSocket};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use blimp_core::{Env, GroundTruth, MotorCommand, COMMAND_MAX, COMMAND_MIN};
use blimp_sim::{SimConfig, SimEnv};
use serde::{Deserialize, Serialize};

use crate::auth::LinkKey;
use crate::protocol::{LineBuffer, LinkCounters, Message};
use crate::session::{GondolaFacts, GondolaSessions, Heard};

/// How the server runs.
#[derive(Debug, Clone)]
pub struct ServerOptions {
    /// Where to listen.
    pub listen: SocketAddr,
    /// Times real time (1 = real time).
    pub speed: f64,
    /// Seed of the simulator's disturbances.
    pub seed: u64,
    /// No command or heartbeat for this long (simulated seconds) puts the
    /// gondola in failsafe. Default 2 s: two control periods.
    pub failsafe_timeout_s: f64,
    /// Command applied in failsafe. Default 0 (motors off): the blimp is
    /// near neutral buoyancy and drifts slowly, which is safer than any
    /// thrust held blindly.
    pub failsafe_command: f64,
    /// Stop after this many simulated seconds (None: until stopped).
    pub seconds: Option<f64>,
    /// CSV of the true state at every tick.
    pub truth_log: Option<PathBuf>,
    /// The link key (protocol version 2), or `None` for the unauthenticated
    /// version 1 (`--insecure`).
    pub key: Option<LinkKey>,
    /// MAVLink: where the signing timestamps seen are kept across runs
    /// (beside the key file); `None` keeps them for this run alone.
    pub signing_state: Option<PathBuf>,
}

impl ServerOptions {
    /// What the server is about to do, in a line (`mavlink`: as a MAVLink
    /// vehicle, else as a gondola).
    pub fn describe(&self, mavlink: bool) -> String {
        format!(
            "sim-server on {}://{}, {}x real time, seed {}; true state to {}",
            if mavlink { "mavlink+udp" } else { "udp" },
            self.listen,
            self.speed,
            self.seed,
            self.truth_log
                .as_deref()
                .map_or("nowhere".to_string(), |p| p.display().to_string())
        )
    }

    /// Check the speed, the failsafe timeout and the failsafe command (the
    /// messages name the `blimp sim-server` flags that set them).
    pub fn validate(&self) -> Result<(), ServerError> {
        if !crate::state::speed_is_valid(self.speed) {
            return Err(ServerError::Option(format!(
                "--speed {} must be in [{}, {}] times real time",
                self.speed,
                crate::state::SPEED_MIN,
                crate::state::SPEED_MAX
            )));
        }
        let timeout_max = crate::state::TIMEOUT_MAX_S;
        if !(self.failsafe_timeout_s > 0.0 && self.failsafe_timeout_s <= timeout_max) {
            return Err(ServerError::Option(format!(
                "--failsafe-timeout {} must be in (0, {timeout_max}] seconds",
                self.failsafe_timeout_s
            )));
        }
        if !(COMMAND_MIN..=COMMAND_MAX).contains(&self.failsafe_command) {
            return Err(ServerError::Option(format!(
                "--failsafe-command must be a motor command in [{COMMAND_MIN}, {COMMAND_MAX}], not {}",
                self.failsafe_command
            )));
        }
        Ok(())
    }
}

/// What the server saw. As JSON, a MAVLink vehicle's report has only the
/// fields it speaks of (`heartbeats` heard, `commands` for the overrides
/// applied, `mavlink`); the text protocol's hellos, sessions and line
/// counters are the gondola's alone.
#[derive(Debug, Clone, Default, PartialEq, Deserialize)]
pub struct ServerReport {
    /// Simulated seconds run.
    pub seconds: f64,
    /// Floor or ceiling contacts after lift-off.
    pub collisions: u32,
    /// Times the gondola entered failsafe.
    pub failsafe_entries: u64,
    /// Simulated seconds spent in failsafe.
    pub failsafe_seconds: f64,
    /// Commands applied.
    pub commands: u64,
    /// What the receiver accepted and dropped.
    pub counters: LinkCounters,
    /// Controller hellos answered (authentic ones; in version 1, any).
    pub hellos: u64,
    /// Controller sessions bound (the first confirmed command of each).
    #[serde(default)]
    pub sessions: u64,
    /// Authentic hellos left unanswered: over their sender's budget, or
    /// shorter than the answer (a replay flood, or an old controller).
    #[serde(default)]
    pub hellos_refused: u64,
    /// MAVLink vehicle (`--protocol mavlink`): frames accepted and dropped,
    /// by reason.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mavlink: Option<crate::mav::FrameCounters>,
}

impl Serialize for ServerReport {
    fn serialize<S: serde::Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        /// The gondola's report: every field.
        #[derive(Serialize)]
        struct Gondola<'a> {
            seconds: f64,
            collisions: u32,
            failsafe_entries: u64,
            failsafe_seconds: f64,
            commands: u64,
            counters: &'a LinkCounters,
            hellos: u64,
            sessions: u64,
            hellos_refused: u64,
        }
        /// A MAVLink vehicle's: what it speaks of.
        #[derive(Serialize)]
        struct Vehicle<'a> {
            seconds: f64,
            collisions: u32,
            failsafe_entries: u64,
            failsafe_seconds: f64,
            /// Overrides applied.
            commands: u64,
            /// HEARTBEATs heard from the ground station.
            heartbeats: u64,
            mavlink: &'a crate::mav::FrameCounters,
        }
        match &self.mavlink {
            Some(frames) => Vehicle {
                seconds: self.seconds,
                collisions: self.collisions,
                failsafe_entries: self.failsafe_entries,
                failsafe_seconds: self.failsafe_seconds,
                commands: self.commands,
                heartbeats: self.hellos,
                mavlink: frames,
            }
            .serialize(serializer),
            None => Gondola {
                seconds: self.seconds,
                collisions: self.collisions,
                failsafe_entries: self.failsafe_entries,
                failsafe_seconds: self.failsafe_seconds,
                commands: self.commands,
                counters: &self.counters,
                hellos: self.hellos,
                sessions: self.sessions,
                hellos_refused: self.hellos_refused,
            }
            .serialize(serializer),
        }
    }
}

impl std::fmt::Display for ServerReport {
    /// The report for people, in one line.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        if let Some(frames) = &self.mavlink {
            write!(
            f,
            "served {:.0} s: {} overrides applied, {} heartbeat(s) heard, {} failsafe entries ({:.1} s in failsafe), {} collisions; MAVLink: {} frames accepted, {} unsigned, {} bad signatures, {} malformed, {} checksum failures, {} unknown messages, {} from other systems, {} junk bytes",
            self.seconds,
            self.commands,
            self.hellos,
            self.failsafe_entries,
            self.failsafe_seconds,
            self.collisions,
            frames.accepted,
            frames.unsigned,
            frames.bad_signatures,
            frames.malformed,
            frames.checksum_failures,
            frames.unknown_messages,
            frames.other_systems,
            frames.junk_bytes,
        )
        } else {
            write!(
            f,
            "served {:.0} s: {} commands applied, {} hello(s) ({} refused), {} session(s), {} failsafe entries ({:.1} s in failsafe), {} collisions; link: {} lines accepted, {} unauthenticated, {} malformed, {} checksum failures, {} duplicates, {} out of order, {} lost",
            self.seconds,
            self.commands,
            self.hellos,
            self.hellos_refused,
            self.sessions,
            self.failsafe_entries,
            self.failsafe_seconds,
            self.collisions,
            self.counters.accepted,
            self.counters.unauthenticated,
            self.counters.malformed,
            self.counters.checksum_failures,
            self.counters.duplicates,
            self.counters.out_of_order,
            self.counters.lost,
        )
        }
    }
}

/// Why the server stopped with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ServerError {
    /// The socket or the log failed.
    #[error("sim-server: the socket or the truth log failed")]
    Io(#[from] std::io::Error),
    /// An option cannot work.
    #[error("sim-server: {0}")]
    Option(String),
    /// The simulator refused its configuration.
    #[error("sim-server: the simulator cannot be built")]
    Config(#[from] blimp_sim::SimConfigError),
    /// The simulator could not step.
    #[error("sim-server: the simulator stopped")]
    Env(#[from] blimp_core::EnvError),
    /// The MAVLink signing state could not be read or kept.
    #[error("sim-server: the MAVLink signing state")]
    SigningState(#[from] crate::mav::replay::ReplayStateError),
}

/// A served blimp's true state, one CSV line per tick (both protocols'
/// servers write it), with the draught acting on it: what an identified
/// model's gust statistics are checked against (`scripts/identify-variants-table.py`),
/// since one flight meets one realisation of the gust process.
pub(crate) struct TruthCsv(Option<std::io::LineWriter<std::fs::File>>);

impl TruthCsv {
    /// A new log at `path` with its header, or none.
    pub(crate) fn create(path: Option<&std::path::Path>) -> std::io::Result<TruthCsv> {
        let Some(path) = path else {
            return Ok(TruthCsv(None));
        };
        if let Some(parent) = path.parent().filter(|p| !p.as_os_str().is_empty()) {
            std::fs::create_dir_all(parent)?;
        }
        // One write per line: a kill -9 (or a power cut) leaves whole
        // lines, never a torn last one.
        let mut file = std::io::LineWriter::new(std::fs::File::create(path)?);
        writeln!(
            file,
            "t_s,height_m,velocity_mps,command,failsafe,collisions,gust_force_n"
        )?;
        Ok(TruthCsv(Some(file)))
    }

    /// The tick's line: the true state, the command applied, whether in
    /// failsafe, and the gust force, newtons (empty before the first reset).
    pub(crate) fn write(
        &mut self,
        truth: Option<blimp_core::TrueState>,
        gust_n: Option<f64>,
        applied: f64,
        failsafe: bool,
    ) -> std::io::Result<()> {
        let (Some(file), Some(t)) = (self.0.as_mut(), truth) else {
            return Ok(());
        };
        writeln!(
            file,
            "{},{},{},{},{},{},{}",
            t.t_s,
            t.height_m,
            t.velocity_mps,
            applied,
            u8::from(failsafe),
            t.collisions,
            gust_n.map_or(String::new(), |g| g.to_string())
        )
    }

    /// Flush what is left.
    pub(crate) fn finish(self) -> std::io::Result<()> {
        match self.0 {
            Some(mut file) => file.flush(),
            None => Ok(()),
        }
    }
}

/// What a served blimp applies, for both protocols' servers: the last
/// command, until none (nor a sign of life) has come for the failsafe
/// timeout or it was released; then the failsafe command. Entries into
/// failsafe and the seconds spent there go to the report.
pub(crate) struct CommandHold {
    command: f64,
    last_command_s: f64,
    released: bool,
    failsafe: bool,
    timeout_s: f64,
    failsafe_command: f64,
}

impl CommandHold {
    /// In failsafe until the first command.
    pub(crate) fn new(options: &ServerOptions) -> CommandHold {
        CommandHold {
            command: options.failsafe_command,
            last_command_s: f64::NEG_INFINITY,
            released: false,
            failsafe: true,
            timeout_s: options.failsafe_timeout_s,
            failsafe_command: options.failsafe_command,
        }
    }

    /// A command at `sim_s`, clamped into range and counted.
    pub(crate) fn command(&mut self, command: f64, sim_s: f64, report: &mut ServerReport) {
        self.command = command.clamp(COMMAND_MIN, COMMAND_MAX);
        self.last_command_s = sim_s;
        self.released = false;
        report.commands = report.commands.saturating_add(1);
    }

    /// A sign of life that keeps the held command (a heartbeat).
    pub(crate) fn keep_alive(&mut self, sim_s: f64) {
        self.last_command_s = sim_s;
    }

    /// The controller gave the command up: failsafe at once.
    pub(crate) fn release(&mut self) {
        self.released = true;
    }

    /// Whether a controller has commanded it yet.
    pub(crate) fn ever_commanded(&self) -> bool {
        self.last_command_s.is_finite()
    }

    /// The command to apply in the tick ending at `sim_s`, and whether it
    /// is the failsafe's.
    pub(crate) fn applied(
        &mut self,
        sim_s: f64,
        tick_s: f64,
        report: &mut ServerReport,
    ) -> (f64, bool) {
        let failsafe = self.released || sim_s - self.last_command_s > self.timeout_s;
        if failsafe && !self.failsafe && self.ever_commanded() {
            report.failsafe_entries = report.failsafe_entries.saturating_add(1);
        }
        self.failsafe = failsafe;
        if failsafe {
            report.failsafe_seconds += tick_s;
            (self.failsafe_command, true)
        } else {
            (self.command, false)
        }
    }
}

/// Receive datagrams on `socket` until `deadline`, handing each on with
/// its sender. The server never waits for a controller beyond that.
pub(crate) fn listen_until(
    socket: &UdpSocket,
    deadline: Instant,
    buffer: &mut [u8],
    mut datagram: impl FnMut(&[u8], SocketAddr),
) -> Result<(), ServerError> {
    loop {
        let left = deadline.saturating_duration_since(Instant::now());
        if left.is_zero() {
            return Ok(());
        }
        socket.set_read_timeout(Some(crate::transport::at_least_a_tick(left)))?;
        match socket.recv_from(buffer) {
            Ok((n, from)) => datagram(&buffer[..n], from),
            Err(e) if crate::transport::quiet(e.kind()) => {}
            Err(e) => return Err(e.into()),
        }
    }
}

/// Run until `stop` is set or `options.seconds` have been simulated.
pub fn serve(
    config: SimConfig,
    options: &ServerOptions,
    stop: &Arc<AtomicBool>,
) -> Result<ServerReport, ServerError> {
    options.validate()?;
    let socket = UdpSocket::bind(options.listen)?;
    let mut env = SimEnv::new(config)?;
    let spec = env.spec();
    let rate_hz = 1.0 / spec.sensor_period_s;
    env.reset(options.seed)?;
    let mut log = TruthCsv::create(options.truth_log.as_deref())?;
    let mut report = ServerReport::default();
    let mut sessions: GondolaSessions<SocketAddr> = GondolaSessions::new(
        options.key.clone(),
        GondolaFacts {
            sensor_rate_hz: rate_hz,
            failsafe_timeout_ms: (options.failsafe_timeout_s * 1000.0).round() as u64,
            failsafe_command: options.failsafe_command,
        },
    );
    let mut lines = LineBuffer::default();
    let mut hold = CommandHold::new(options);
    let mut buffer = vec![0u8; 2048];
    let mut complete = Vec::new();
    let started = Instant::now();
    // A controller that went away makes sends fail: the gondola carries on.
    let send = |socket: &UdpSocket, to: SocketAddr, line: Option<String>| {
        if let Some(line) = line {
            let _ = socket.send_to(line.as_bytes(), to);
        }
    };
    for tick in 1u64.. {
        let sim_s = tick as f64 * spec.tick_s;
        if stop.load(Ordering::Relaxed) || options.seconds.is_some_and(|s| sim_s > s + 1e-9) {
            break;
        }
        let deadline = started + Duration::from_secs_f64(sim_s / options.speed);
        listen_until(&socket, deadline, &mut buffer, |datagram, from| {
            lines.push_datagram(datagram, &mut complete);
            for line in complete.drain(..) {
                match sessions.accept(&line, from, started.elapsed().as_secs_f64()) {
                    Heard::Hello { reply } => {
                        report.hellos = report.hellos.saturating_add(1);
                        send(&socket, from, Some(reply));
                    }
                    Heard::Controller(Message::Command { command }) => {
                        hold.command(command, sim_s, &mut report);
                    }
                    Heard::Controller(Message::Heartbeat) => hold.keep_alive(sim_s),
                    Heard::Controller(_) | Heard::Nothing => {}
                }
            }
        })?;
        let (applied, failsafe) = hold.applied(sim_s, spec.tick_s, &mut report);
        let (motor, _) = MotorCommand::clamped(applied);
        let step = env.step(motor)?;
        if let Some(to) = sessions.peer() {
            for reading in &step.observation.readings {
                let line = sessions.seal(Message::Range {
                    t_ms: (reading.t_s * 1000.0).round() as u64,
                    range_mm: reading
                        .range_m
                        .map(|m| (m * 1000.0).round().max(0.0) as u32),
                });
                send(&socket, to, line);
            }
            if tick.is_multiple_of((1.0 / spec.tick_s).round().max(1.0) as u64) {
                let line = sessions.seal(Message::Status {
                    t_ms: (sim_s * 1000.0).round() as u64,
                    // The simulator has no battery: a nominal LiPo cell.
                    battery_mv: 3700,
                    command: applied,
                    failsafe,
                });
                send(&socket, to, line);
            }
        }
        let truth = env.true_state();
        log.write(truth, env.gust_n(), applied, failsafe)?;
        report.seconds = sim_s;
        report.collisions = truth.map_or(0, |t| t.collisions);
    }
    log.finish()?;
    report.counters = sessions.counters();
    report.sessions = sessions.sessions();
    report.hellos_refused = sessions.hellos_refused();
    Ok(report)
}
