//! The controller's side of the text link without its carrier or its
//! clock: which lines it believes (its [`ControllerSession`]), what it
//! knows of the gondola (when it was last heard, whether it reports its
//! failsafe, what it said of itself) and when it greets again
//! ([`Recovery`]). [`crate::GondolaEnv`] drives it on a transport in real
//! time; the recovery tests drive it against a gondola over a simulated
//! network with loss, delay, duplication, reordering and restarts.

use crate::auth::{KeyError, LinkKey};
use crate::protocol::{LinkCounters, Message};
use crate::recovery::{Action, Recovery, Seen};
use crate::session::ControllerSession;
use crate::state::GondolaInfo;

/// What the end of a tick decided.
#[derive(Debug, Clone, PartialEq)]
pub struct TickEnd {
    /// A reading of an agreed session arrived within the link timeout.
    pub hearing: bool,
    /// Hearing, and the gondola does not report its own failsafe: it
    /// applies the commands sent.
    pub up: bool,
    /// A hello to send now.
    pub hello: Option<String>,
}

/// The controller's knowledge of its gondola, on flight time.
#[derive(Debug)]
pub struct ControllerLink {
    session: ControllerSession,
    recovery: Recovery,
    link_timeout_s: f64,
    /// Flight time of the last reading of any agreed session.
    last_heard_s: f64,
    gondola: GondolaInfo,
}

impl ControllerLink {
    /// Version 2 with `key` (version 1 without); the link is lost after
    /// `link_timeout_s` of flight time without a reading.
    pub fn new(key: Option<LinkKey>, link_timeout_s: f64) -> ControllerLink {
        ControllerLink {
            session: ControllerSession::new(key),
            recovery: Recovery::new(link_timeout_s, 0.0),
            link_timeout_s,
            last_heard_s: 0.0,
            gondola: GondolaInfo::default(),
        }
    }

    /// The lines' session state (versions, counts, handshake).
    pub fn session(&self) -> &ControllerSession {
        &self.session
    }

    /// What the gondola said of itself.
    pub fn gondola(&self) -> &GondolaInfo {
        &self.gondola
    }

    /// What was accepted and dropped.
    pub fn counters(&self) -> LinkCounters {
        self.session.counters()
    }

    /// Start over before a flight's opening handshake.
    pub fn begin(&mut self) {
        self.session.begin();
        self.gondola = GondolaInfo::default();
    }

    /// The hello to send: a new handshake if `fresh`.
    pub fn hello(&mut self, fresh: bool) -> Result<String, KeyError> {
        self.session.hello(fresh)
    }

    /// The flight clock starts at 0 after the opening handshake, which took
    /// `round_trip_s` of flight time: the gondola counts as heard now.
    pub fn start(&mut self, round_trip_s: f64) {
        self.recovery = Recovery::new(self.link_timeout_s, round_trip_s);
        self.last_heard_s = 0.0;
    }

    /// The line carrying `message` in the newest session (`None` before one
    /// is agreed).
    pub fn seal(&mut self, message: Message) -> Option<String> {
        self.session.seal(message)
    }

    /// A line from the gondola at flight time `now_s`: what it says, if it
    /// is authentic and fresh (what it tells of the gondola is noted).
    pub fn receive(&mut self, line: &[u8], now_s: f64) -> Option<Message> {
        let message = self.session.accept(line)?;
        match message {
            Message::GondolaHello {
                version,
                sensor_rate_hz,
                failsafe_timeout_ms,
                failsafe_command,
                ..
            } if version == self.session.version() => {
                self.recovery.agreed(now_s);
                self.gondola.sensor_rate_hz = sensor_rate_hz;
                self.gondola.failsafe_timeout_ms = failsafe_timeout_ms;
                self.gondola.failsafe_command = failsafe_command;
            }
            Message::Range { .. } => self.last_heard_s = self.last_heard_s.max(now_s),
            Message::Status {
                battery_mv,
                command,
                failsafe,
                ..
            } => {
                self.gondola.battery_mv = Some(battery_mv);
                self.gondola.applied_command = Some(command);
                self.gondola.gondola_failsafe = failsafe;
            }
            _ => {}
        }
        Some(message)
    }

    /// The end of the tick at flight time `now_s`: is the link up, and is
    /// a hello due.
    pub fn end_tick(&mut self, now_s: f64) -> Result<TickEnd, KeyError> {
        let hearing = now_s - self.last_heard_s <= self.link_timeout_s + 1e-9;
        // A gondola in its own failsafe does not apply our commands: the
        // link is down for flying until it says it applies them again.
        let up = hearing && !self.gondola.gondola_failsafe;
        let seen = Seen {
            now_s,
            hearing,
            handshaking: self.session.handshaking(),
            sealing_heard: self.session.sealing_heard(),
            has_older: self.session.has_older(),
        };
        let hello = match self.recovery.decide(seen) {
            Action::Wait => None,
            Action::Greet { fresh } => Some(self.session.hello(fresh)?),
            Action::FallBack => {
                self.session.fall_back();
                None
            }
        };
        Ok(TickEnd { hearing, up, hello })
    }
}
