//! The real blimp behind the [`Env`] trait: a gondola at the other end of a
//! [`Transport`], flown in real time (or `speed` times faster, against a
//! simulator server that runs at that speed).
//!
//! One `step` is one sensor period of wall time: the held command goes out at
//! its start, and whatever readings arrive until its deadline come back. The
//! flight loop and the learner cannot tell this from the simulator. What only
//! a link has (silence, malformed lines, late ticks) is counted in its
//! [`LinkHealth`], which the flight loop hands on as [`EnvHealth`] to the
//! controller (a supervisor goes to failsafe and back on it) and to observers.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;
use std::time::{Duration, Instant};

use blimp_core::{
    Env, EnvError, EnvHealth, EnvSpec, GroundTruth, MotorCommand, Observation, RangeReading, Step,
    TrueState,
};

use crate::auth::LinkKey;
use crate::protocol::Message;
use crate::realtime::{Stamper, Tick, TickClock};
use crate::state::{LinkConfig, LinkHealth};
use crate::supervisor::{ControllerLink, TickEnd};
use crate::transport::Transport;

/// The gondola as an [`Env`].
pub struct GondolaEnv {
    transport: Box<dyn Transport>,
    config: LinkConfig,
    /// Which lines are believed, what the gondola said, when to greet.
    link: ControllerLink,
    tick_s: f64,
    clock: TickClock,
    /// Readings on the flight's clock by the gondola's (its offset set by
    /// the first reading after (re)connection).
    stamper: Stamper,
    health: LinkHealth,
    stop: Arc<AtomicBool>,
    lines: Vec<Vec<u8>>,
    /// A sensor rate announced mid-flight that differs from the flight's.
    rate_changed_to: Option<f64>,
}

fn link_err(e: std::io::Error) -> EnvError {
    EnvError::LinkIo(e)
}

impl GondolaEnv {
    /// A gondola on `transport`, speaking protocol version 2 with `key`, or
    /// version 1 without (`None`: `--insecure`). `stop` ends the flight at
    /// the next tick (Ctrl-C).
    pub fn new(
        transport: Box<dyn Transport>,
        config: LinkConfig,
        key: Option<LinkKey>,
        stop: Arc<AtomicBool>,
    ) -> Result<GondolaEnv, EnvError> {
        config.validate()?;
        let clock = TickClock::new(0.1, config.speed);
        let link = ControllerLink::new(key, config.link_timeout_s);
        Ok(GondolaEnv {
            transport,
            config,
            link,
            tick_s: 0.1,
            clock,
            stamper: Stamper::default(),
            health: LinkHealth::default(),
            stop,
            lines: Vec::new(),
            rate_changed_to: None,
        })
    }

    /// Send `command` now, outside the tick rhythm (the failsafe command
    /// when a flight ends or is interrupted).
    pub fn send_command(&mut self, command: MotorCommand) -> Result<(), EnvError> {
        self.send(Message::Command {
            command: command.value(),
        })
    }

    /// The link's health in full (the flight loop sees it as
    /// [`EnvHealth`] through [`Env::health`]).
    pub fn link_health(&self) -> &LinkHealth {
        &self.health
    }

    fn update_health(&mut self, f: impl FnOnce(&mut LinkHealth)) {
        f(&mut self.health);
    }

    /// Send `message` in the session; before a session is agreed nothing
    /// the gondola would act on can be sent, and nothing is.
    fn send(&mut self, message: Message) -> Result<(), EnvError> {
        let Some(line) = self.link.seal(message) else {
            return Ok(());
        };
        self.send_line(&line)
    }

    fn send_line(&mut self, line: &str) -> Result<(), EnvError> {
        self.transport.send(line.as_bytes()).map_err(link_err)?;
        self.update_health(|h| h.sent = h.sent.saturating_add(1));
        Ok(())
    }

    /// Say hello: a new handshake if `fresh`, else the one under way again.
    fn greet(&mut self, fresh: bool) -> Result<(), EnvError> {
        let line = self
            .link
            .hello(fresh)
            .map_err(|e| EnvError::Link(format!("cannot start a session: {e}")))?;
        self.send_line(&line)
    }

    /// Handle what arrived; readings go to `readings`.
    fn absorb(&mut self, now_s: f64, readings: &mut Vec<RangeReading>) {
        let lines = std::mem::take(&mut self.lines);
        for line in &lines {
            match self.link.receive(line, now_s) {
                Some(Message::GondolaHello {
                    version,
                    sensor_rate_hz,
                    ..
                }) if version == self.link.session().version() => {
                    if (sensor_rate_hz * self.tick_s - 1.0).abs() > 1e-6 {
                        // The tick is one sensor period: a new rate would
                        // need another plan for the whole flight.
                        self.rate_changed_to = Some(sensor_rate_hz);
                    }
                    // A (re)started gondola: its clock starts anew.
                    self.stamper.clock_restarted();
                }
                Some(Message::Range { t_ms, range_mm }) => {
                    let t_s = self.stamper.stamp(t_ms as f64 / 1000.0, now_s);
                    readings.push(RangeReading {
                        t_s,
                        range_m: range_mm.map(|mm| f64::from(mm) / 1000.0),
                    });
                }
                // Status is noted by the link; a hello of another version,
                // or controller messages echoed back, are ignored.
                _ => {}
            }
        }
        self.lines = lines;
        self.lines.clear();
        self.health.gondola = *self.link.gondola();
    }
}

impl Env for GondolaEnv {
    fn health(&self) -> Option<EnvHealth> {
        Some(self.health.as_env_health())
    }

    fn spec(&self) -> EnvSpec {
        self.config.spec(self.tick_s)
    }

    /// Handshake: say hello until the gondola answers with its own, then
    /// start the flight clock. The seed is unused: a real blimp has its own.
    fn reset(&mut self, _seed: u64) -> Result<Observation, EnvError> {
        let deadline =
            Instant::now() + Duration::from_secs_f64(self.config.handshake_timeout_s.max(0.1));
        self.link.begin();
        let first_hello = Instant::now();
        let mut fresh = true;
        let mut heard_anything = false;
        let mut probed_at: Option<Instant> = None;
        let wait = Duration::from_secs_f64(self.config.handshake_timeout_s.max(0.1));
        loop {
            self.greet(fresh)?;
            fresh = false;
            // Silent for half the wait: perhaps an old gondola that does not
            // read version 2. A version 1 hello (it binds nothing a command
            // would move) once a second tells: its answer names version 1.
            let silent_half = !heard_anything && first_hello.elapsed() >= wait / 2;
            let secure = self.link.session().version() > crate::protocol::INSECURE_VERSION;
            if secure
                && silent_half
                && probed_at.is_none_or(|t| t.elapsed() >= Duration::from_secs(1))
            {
                probed_at = Some(Instant::now());
                let probe = crate::protocol::encode(&crate::protocol::Frame {
                    seq: 0,
                    message: Message::ControllerHello {
                        version: crate::protocol::INSECURE_VERSION,
                        nonce: None,
                        padding: 0,
                    },
                });
                self.send_line(&probe)?;
            }
            let retry = Instant::now() + Duration::from_millis(200);
            while Instant::now() < retry {
                let mut lines = std::mem::take(&mut self.lines);
                self.transport
                    .receive(retry.saturating_duration_since(Instant::now()), &mut lines)
                    .map_err(link_err)?;
                let arrived: Vec<Vec<u8>> = std::mem::take(&mut lines);
                heard_anything |= !arrived.is_empty();
                for line in arrived {
                    match self.link.receive(&line, 0.0) {
                        Some(Message::GondolaHello {
                            version,
                            sensor_rate_hz,
                            failsafe_timeout_ms,
                            failsafe_command,
                            ..
                        }) => {
                            let speaks = self.link.session().version();
                            if version != speaks {
                                return Err(EnvError::Link(format!(
                                    "the gondola speaks protocol version {version}; this controller speaks {speaks}{}",
                                    if version < speaks { " (version 1 is unauthenticated: --insecure speaks it)" } else { "" }
                                )));
                            }
                            self.tick_s = 1.0 / sensor_rate_hz;
                            self.update_health(|h| {
                                h.gondola.sensor_rate_hz = sensor_rate_hz;
                                h.gondola.failsafe_timeout_ms = failsafe_timeout_ms;
                                h.gondola.failsafe_command = failsafe_command;
                                h.up = true;
                            });
                            self.clock.start(self.tick_s);
                            let round_trip_s =
                                first_hello.elapsed().as_secs_f64() * self.config.speed;
                            self.link.start(round_trip_s);
                            self.stamper.reset();
                            self.lines = lines;
                            return Ok(Observation::default());
                        }
                        _ => continue,
                    }
                }
                self.lines = lines;
            }
            if Instant::now() >= deadline {
                self.health.counters = self.link.counters();
                let why = if self.link.session().insecure_hellos() > 0 {
                    " It answered in protocol version 1, which is unauthenticated: give both sides --insecure to fly it anyway, or update the gondola.".to_string()
                } else if self.health.counters.unauthenticated > 0 {
                    format!(
                        " {} of its lines failed authentication: do both sides hold the same link key?",
                        self.health.counters.unauthenticated
                    )
                } else if heard_anything {
                    " Lines came back but none was a hello: is it a blimp-rl gondola at that address?".to_string()
                } else if self.transport.refused() > 0 {
                    format!(
                        " Nothing listens there: the address refused {} of our hellos (port unreachable). Is the gondola's program running, and the port right?",
                        self.transport.refused()
                    )
                } else {
                    " Nothing came back, and nothing refused: most likely the gondola holds another link key (a version 2 gondola never answers a hello it cannot authenticate: give both sides the same key file); else it is off or out of reach, or the address is wrong.".to_string()
                };
                return Err(EnvError::Link(format!(
                    "no hello from the gondola within {} s.{why}",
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
        } = self.clock.next()?;
        self.send(Message::Command {
            command: command.value(),
        })?;
        let mut readings = Vec::new();
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                break;
            }
            let mut lines = std::mem::take(&mut self.lines);
            self.transport.receive(left, &mut lines).map_err(link_err)?;
            self.lines = lines;
            self.absorb(now_s, &mut readings);
        }
        if let Some(rate) = self.rate_changed_to {
            return Err(EnvError::Link(format!(
                "the gondola now reads {rate} times a second, not the {} this flight was planned for (one tick per reading): the flight stops; start it again to fly at the new rate",
                1.0 / self.tick_s
            )));
        }
        let TickEnd { hearing, up, hello } = self
            .link
            .end_tick(now_s)
            .map_err(|e| EnvError::Link(format!("cannot start a session: {e}")))?;
        let too_long = self.transport.too_long();
        let counters = self.link.counters();
        let tick_s = self.tick_s;
        let arrived = readings.len();
        self.update_health(|h| {
            h.account_tick(up, tick_s, arrived, late);
            h.counters = counters;
            h.too_long = too_long;
        });
        if !hearing {
            // The gondola's clock may have restarted meanwhile.
            self.stamper.clock_restarted();
        }
        if let Some(line) = hello {
            self.send_line(&line)?;
        }
        Ok(Step {
            observation: Observation { readings },
            terminated: false,
            truncated: self.stop.load(Ordering::Relaxed),
        })
    }
}

impl GroundTruth for GondolaEnv {
    /// A real blimp does not know its true state.
    fn true_state(&self) -> Option<TrueState> {
        None
    }
}
