//! A gondola for in-process tests of `GondolaEnv`: the gondola's side of
//! the protocol ([`GondolaSessions`]) as a [`Transport`], answering hellos,
//! and once per reading period (at `SPEED` times real time) sending what a
//! test's script says.

use std::time::{Duration, Instant};

use blimp_link::auth::LinkKey;
use blimp_link::protocol::Message;
use blimp_link::session::{GondolaFacts, GondolaSessions, Heard};
use blimp_link::Transport;

/// Times real time the scripted gondolas run at.
pub const SPEED: f64 = 50.0;

/// What the gondola says at 10 Hz and what it can do.
pub const FACTS: GondolaFacts = GondolaFacts {
    sensor_rate_hz: 10.0,
    failsafe_timeout_ms: 2000,
    failsafe_command: 0.0,
};

/// What a script hands the transport at each reading: the lines to send
/// (raw, or sealed by the gondola's session), given its clock in ms.
pub type Script = Box<dyn FnMut(u64, &mut GondolaSessions<()>) -> Vec<Vec<u8>> + Send>;

/// The scripted gondola.
pub struct ScriptedGondola {
    /// Its side of the protocol.
    pub gondola: GondolaSessions<()>,
    outbox: Vec<Vec<u8>>,
    next_reading: Instant,
    t_ms: u64,
    script: Script,
    /// When it was switched on (its hello budget's clock).
    started: Instant,
    /// Commands it obeyed.
    pub commands: u64,
}

impl ScriptedGondola {
    /// A gondola with `key` that runs `script` every reading period.
    pub fn new(key: &LinkKey, script: Script) -> ScriptedGondola {
        ScriptedGondola {
            gondola: GondolaSessions::new(Some(key.clone()), FACTS),
            outbox: Vec::new(),
            next_reading: Instant::now(),
            t_ms: 0,
            script,
            started: Instant::now(),
            commands: 0,
        }
    }
}

/// `message` sealed by the gondola's bound session, if one is bound.
pub fn sealed(gondola: &mut GondolaSessions<()>, message: Message) -> Vec<Vec<u8>> {
    gondola
        .seal(message)
        .map(String::into_bytes)
        .into_iter()
        .collect()
}

impl Transport for ScriptedGondola {
    fn send(&mut self, line: &[u8]) -> std::io::Result<()> {
        match self
            .gondola
            .accept(line, (), self.started.elapsed().as_secs_f64())
        {
            Heard::Hello { reply } => self.outbox.push(reply.into_bytes()),
            Heard::Controller(Message::Command { .. }) => self.commands += 1,
            _ => {}
        }
        Ok(())
    }

    fn receive(&mut self, timeout: Duration, out: &mut Vec<Vec<u8>>) -> std::io::Result<()> {
        out.append(&mut self.outbox);
        let now = Instant::now();
        if now < self.next_reading {
            std::thread::sleep(timeout.min(self.next_reading - now));
            return Ok(());
        }
        self.next_reading += Duration::from_secs_f64(0.1 / SPEED);
        self.t_ms += 100;
        out.extend((self.script)(self.t_ms, &mut self.gondola));
        Ok(())
    }

    fn too_long(&self) -> u64 {
        0
    }
}
