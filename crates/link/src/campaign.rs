//! The recovery campaign of docs/protocol.md ("Recovery") over real
//! sockets: a controller ([`GondolaEnv`]) flies the simulator server
//! ([`crate::serve`]) through the [`FaultProxy`], a fault strikes five
//! seconds into the flight, and the run reports how long after the network
//! healed the controller saw the link up again for good (the gondola
//! applying its commands and streaming readings). The link's integration
//! tests fly a few runs of it; `cargo run --release -p blimp-link --example
//! link_faults` flies the campaign that BENCHMARKS.md reports.

use std::net::{SocketAddr, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::Duration;

use blimp_core::{Env, MotorCommand};
use blimp_sim::SimConfig;

use crate::auth::LinkKey;
use crate::fault_proxy::{FaultProxy, Faults};
use crate::server::{serve, ServerError, ServerOptions, ServerReport};
use crate::state::LinkConfig;
use crate::transport::UdpTransport;
use crate::GondolaEnv;

/// Flight seconds before a fault strikes.
pub const FAULT_AT_S: f64 = 5.0;
/// Flight seconds flown after the network heals: long enough to see the
/// link come back and stay.
pub const AFTER_HEAL_S: f64 = 8.0;

/// What goes wrong in a run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Scenario {
    /// 3 s of flight time in which nothing reaches the gondola.
    LossToGondola,
    /// 3 s in which nothing gets through either way.
    LossBothWays,
    /// The gondola is off for 1 s and comes back knowing no session.
    GondolaRestart,
    /// 0.1 s of wall time added each way, all flight long.
    Delay,
    /// 10 s of 5 % loss either way with up to 20 ms of jitter (datagrams
    /// overtake each other) and 2 % duplicates.
    LossyReordering,
    /// The gondola restarts (off for 1 s) while someone replays an
    /// authentic controller hello at it 20 times a second.
    RestartUnderReplay,
    /// 2,000 replayed hellos a second from before the flight starts until
    /// the end: the opening handshake and the flight under a flood.
    ReplayFlood,
}

impl Scenario {
    /// Every scenario, in the order the campaign flies them.
    pub const ALL: [Scenario; 7] = [
        Scenario::LossToGondola,
        Scenario::LossBothWays,
        Scenario::GondolaRestart,
        Scenario::Delay,
        Scenario::LossyReordering,
        Scenario::RestartUnderReplay,
        Scenario::ReplayFlood,
    ];

    /// Its name in tables.
    pub fn name(self) -> &'static str {
        match self {
            Scenario::LossToGondola => "3 s loss to the gondola",
            Scenario::LossBothWays => "3 s loss both ways",
            Scenario::GondolaRestart => "1 s gondola restart",
            Scenario::Delay => "0.1 s delay each way",
            Scenario::LossyReordering => "5 % loss, reordering",
            Scenario::RestartUnderReplay => "restart under 20 replayed hellos/s",
            Scenario::ReplayFlood => "2,000 replayed hellos/s",
        }
    }

    /// Replayed hellos a second, sent straight to the gondola from another
    /// socket (the proxy's faults do not touch them).
    fn replays_per_s(self) -> f64 {
        match self {
            Scenario::RestartUnderReplay => 20.0,
            Scenario::ReplayFlood => 2000.0,
            _ => 0.0,
        }
    }

    /// The proxy's faults at `speed` times real time (wall seconds), and
    /// the gondola's restart window in flight seconds.
    fn faults(self, speed: f64, seed: u64) -> (Faults, Option<(f64, f64)>) {
        let wall = |flight_s: f64| flight_s / speed;
        let strike = (wall(FAULT_AT_S), wall(FAULT_AT_S + 3.0));
        let mut faults = Faults {
            seed,
            ..Faults::default()
        };
        let mut restart = None;
        match self {
            Scenario::LossToGondola => faults.cut_to_gondola = vec![strike],
            Scenario::LossBothWays => {
                faults.cut_to_gondola = vec![strike];
                faults.cut_to_controller = vec![strike];
            }
            Scenario::GondolaRestart | Scenario::RestartUnderReplay => {
                restart = Some((FAULT_AT_S, FAULT_AT_S + 1.0));
            }
            Scenario::ReplayFlood => {}
            Scenario::Delay => faults.delay_s = 0.1,
            Scenario::LossyReordering => {
                faults.lossy = vec![(wall(FAULT_AT_S), wall(FAULT_AT_S + 10.0))];
                faults.random_loss = 0.05;
                faults.jitter_s = 0.02;
                faults.duplicate = 0.02;
            }
        }
        (faults, restart)
    }
}

/// One run's outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct RunOutcome {
    /// Flight time the network (or the gondola) was whole again, seconds;
    /// 0 for a fault that lasts the whole flight (the delay).
    pub healed_at_s: f64,
    /// Flight seconds from then until the link was up for good; `None`
    /// when it was down at the end.
    pub recovered_after_s: Option<f64>,
    /// Outages the controller counted.
    pub outages: u64,
    /// Flight seconds it spent with the link down.
    pub seconds_lost: f64,
    /// Sessions the gondola bound (over both lives, for a restart).
    pub sessions: u64,
    /// Authentic hellos the gondola left unanswered.
    pub hellos_refused: u64,
    /// Wall seconds the opening handshake took (from the first hello to
    /// the flight's start).
    pub handshake_s: f64,
    /// Bytes the replayer sent, and the bytes the gondola answered it with.
    pub replayed_bytes: (u64, u64),
}

/// Authentic controller hellos replayed at `rate_hz` from their own socket
/// until stopped; counts the bytes out and the bytes answered.
struct Replayer {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<(u64, u64)>,
}

impl Replayer {
    fn start(key: &LinkKey, to: SocketAddr, rate_hz: f64) -> std::io::Result<Replayer> {
        let socket = UdpSocket::bind("127.0.0.1:0")?;
        socket.set_nonblocking(true)?;
        // An attacker's captured hello: authentic, of a handshake long over.
        let hello = crate::session::ControllerSession::new(Some(key.clone()))
            .hello(true)
            .map_err(|e| std::io::Error::other(e.to_string()))?;
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || {
            let (mut out, mut back) = (0u64, 0u64);
            let started = std::time::Instant::now();
            let mut sent = 0u64;
            let mut buffer = [0u8; 512];
            while !flag.load(Ordering::Relaxed) {
                let due = (started.elapsed().as_secs_f64() * rate_hz) as u64;
                while sent < due {
                    if socket.send_to(hello.as_bytes(), to).is_ok() {
                        out += hello.len() as u64;
                    }
                    sent += 1;
                }
                while let Ok(n) = socket.recv(&mut buffer) {
                    back += n as u64;
                }
                std::thread::sleep(Duration::from_micros(500));
            }
            (out, back)
        });
        Ok(Replayer { stop, thread })
    }

    fn stop(self) -> (u64, u64) {
        self.stop.store(true, Ordering::Relaxed);
        self.thread.join().unwrap_or((0, 0))
    }
}

/// Why a run could not be flown.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CampaignError {
    /// A socket could not be had.
    #[error("the campaign's loopback sockets")]
    Io(#[from] std::io::Error),
    /// The link refused to fly.
    #[error("the controller's link")]
    Env(#[from] blimp_core::EnvError),
    /// The simulator server failed.
    #[error("the simulator server")]
    Server(#[from] ServerError),
}

/// A free loopback UDP port (bound and released: the server binds it next).
fn free_port() -> std::io::Result<SocketAddr> {
    UdpSocket::bind("127.0.0.1:0")?.local_addr()
}

/// A simulator server on its own thread, and what stops it.
struct Server {
    stop: Arc<AtomicBool>,
    thread: JoinHandle<Result<ServerReport, ServerError>>,
}

impl Server {
    fn start(options: ServerOptions) -> Server {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::spawn(move || serve(SimConfig::default(), &options, &flag));
        Server { stop, thread }
    }

    fn stop(self) -> Result<ServerReport, CampaignError> {
        self.stop.store(true, Ordering::Relaxed);
        match self.thread.join() {
            Ok(report) => Ok(report?),
            Err(_) => Err(CampaignError::Io(std::io::Error::other(
                "the simulator server's thread panicked",
            ))),
        }
    }
}

/// Fly one run of `scenario` at `speed` times real time.
pub fn fly(scenario: Scenario, speed: f64, seed: u64) -> Result<RunOutcome, CampaignError> {
    let key = LinkKey::generate().map_err(|e| std::io::Error::other(e.to_string()))?;
    let listen = free_port()?;
    let options = ServerOptions {
        listen,
        speed,
        seed,
        failsafe_timeout_s: 2.0,
        failsafe_command: 0.0,
        seconds: None,
        truth_log: None,
        key: Some(key.clone()),
        signing_state: None,
    };
    let (faults, restart) = scenario.faults(speed, seed);
    let healed_at_s = restart
        .map(|(_, end)| end)
        .unwrap_or(faults.healed_at_s() * speed);
    let mut server = Some(Server::start(options.clone()));
    // The server binds its port on its own thread: give it a moment.
    std::thread::sleep(Duration::from_millis(50));
    let proxy = FaultProxy::start(listen, faults)?;
    let config = LinkConfig {
        speed,
        ..LinkConfig::default()
    };
    let stop = Arc::new(AtomicBool::new(false));
    let transport = Box::new(
        UdpTransport::connect(proxy.address()).map_err(|e| std::io::Error::other(e.to_string()))?,
    );
    let replayer = match scenario.replays_per_s() {
        r if r > 0.0 => Some(Replayer::start(&key, listen, r)?),
        _ => None,
    };
    if replayer.is_some() {
        // The flood is on before the first hello.
        std::thread::sleep(Duration::from_millis(100));
    }
    let mut env = GondolaEnv::new(transport, config, Some(key), stop)?;
    let handshake = std::time::Instant::now();
    env.reset(seed)?;
    let handshake_s = handshake.elapsed().as_secs_f64();
    let tick_s = env.spec().tick_s;
    let end_s = healed_at_s.max(FAULT_AT_S) + AFTER_HEAL_S;
    let mut sessions = 0;
    let mut hellos_refused = 0;
    let mut last_down_s: Option<f64> = None;
    let mut t_s = 0.0;
    let mut restarted = false;
    while t_s < end_s {
        if let Some((off, on)) = restart {
            if t_s >= off && !restarted {
                if let Some(s) = server.take() {
                    let report = s.stop()?;
                    sessions += report.sessions;
                    hellos_refused += report.hellos_refused;
                }
            }
            if t_s >= on && !restarted {
                restarted = true;
                server = Some(Server::start(options.clone()));
            }
        }
        env.step(MotorCommand::clamped(0.0).0)?;
        t_s += tick_s;
        if !env.link_health().up && t_s >= healed_at_s - 1e-9 {
            last_down_s = Some(t_s);
        }
    }
    if let Some(s) = server.take() {
        let report = s.stop()?;
        sessions += report.sessions;
        hellos_refused += report.hellos_refused;
    }
    drop(proxy);
    let replayed_bytes = replayer.map_or((0, 0), Replayer::stop);
    let health = env.link_health();
    let recovered_after_s = match last_down_s {
        None => Some(0.0),
        Some(t) if t < end_s - tick_s - 1e-9 => Some(t + tick_s - healed_at_s),
        Some(_) => None,
    };
    Ok(RunOutcome {
        healed_at_s,
        recovered_after_s,
        outages: health.outages,
        seconds_lost: health.seconds_lost,
        sessions,
        hellos_refused,
        handshake_s,
        replayed_bytes,
    })
}
