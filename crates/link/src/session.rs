//! Which lines each side acts on: the handshake that agrees a session, and
//! the check of every line against it (docs/protocol.md, "Sessions" and
//! "Recovery").
//!
//! Protocol version 2, in three lines:
//!
//! 1. the controller says hello with a fresh nonce, sealed with the
//!    controller's hello key and padded to [`HELLO_LINE_BYTES`]:
//!    `CH,seq,2,<nc>,000...`;
//! 2. the gondola answers with that nonce and one of its own, sealed with
//!    the gondola's hello key: `HI,seq,2,rate,timeout,failsafe,<nc>,<ng>`;
//!    both sides derive the session's keys from the link key and both
//!    nonces ([`crate::auth`]);
//! 3. the controller's first command sealed with the session key proves it
//!    holds the key *and* took part in this handshake: only then does the
//!    gondola bind to the session (and to the address it came from) and
//!    obey it.
//!
//! A session is replaced only by one that has proven itself, on both sides:
//! the gondola stays bound to its session until a command of a newer one
//! arrives, and the controller keeps accepting the lines of its older
//! sessions until a line of its newest arrives (so a handshake under way
//! never silences the session in force). A replayed hello makes at most an
//! unconfirmed session, which never displaces the bound one; each sender
//! has a budget of hellos and of pending handshakes, and no answer is
//! longer than the hello it answers.
//!
//! A line without a valid MAC of a session (or, for hellos, of the
//! handshake) is counted as unauthenticated and dropped before anything in
//! it is believed: it moves no sequence number, so a stranger can neither
//! take control nor lock the controller out. Within a session, sequence
//! numbers drop replays and stale lines ([`Receiver`]).
//!
//! Version 1 (`--insecure`) is the old protocol: checksums only, anyone who
//! can send to the gondola can steer it.

use std::collections::VecDeque;

use crate::auth::{Direction, KeyError, LinkKey, MacKey, Nonce};
use crate::protocol::{
    checksum, encode, encode_sealed, parse_body, unseal, Frame, LinkCounters, Message, ParseError,
    Receiver, Seal, Sealed, HELLO_LINE_BYTES, INSECURE_VERSION, VERSION,
};

/// Sessions a controller keeps the keys of: the newest, which it seals
/// with, and older ones the gondola may still be bound to (and stream in)
/// until the newest's first line arrives. Three: the one in force, one
/// agreed during an outage, and one more agreed before the gondola took
/// the second (a long round trip).
pub const CONTROLLER_SESSIONS_KEPT: usize = 3;
/// Unconfirmed handshakes a gondola remembers over all senders; a new one
/// past it evicts the oldest. Sixteen sessions of keys are 1 KiB.
pub const MAX_PENDING: usize = 16;
/// Unconfirmed handshakes kept per sender address: a controller confirms
/// only its newest, and the one before it covers an answer that crossed a
/// fresh hello. So hellos replayed from elsewhere never evict a
/// controller's own handshake.
pub const MAX_PENDING_PER_SOURCE: usize = 2;
/// Hellos a sender may have answered in a burst. A controller greets every
/// 200 ms while it waits (5 a second), so ten is two seconds of retries.
pub const HELLO_BURST: f64 = 10.0;
/// Hellos a sender has answered per second once its burst is spent: a
/// controller's own rate; a replayer gets no more.
pub const HELLO_RATE_HZ: f64 = 5.0;
/// Senders whose hello budgets are remembered; the least recently heard is
/// forgotten first (so memory is bounded whatever the flood).
pub const HELLO_SOURCES_KEPT: usize = 64;

/// The two keys of an agreed session.
#[derive(Debug, Clone)]
struct SessionKeys {
    to_gondola: MacKey,
    to_controller: MacKey,
}

impl SessionKeys {
    fn derive(key: &LinkKey, controller: &Nonce, gondola: &Nonce) -> SessionKeys {
        SessionKeys {
            to_gondola: key.session_key(Direction::ToGondola, controller, gondola),
            to_controller: key.session_key(Direction::ToController, controller, gondola),
        }
    }
}

/// The link key and the hello keys derived from it, once: every line that
/// is not of the session is checked against a hello key, and deriving it
/// is an HMAC of its own.
#[derive(Debug, Clone)]
struct LinkKeys {
    link: LinkKey,
    hello_to_gondola: MacKey,
    hello_to_controller: MacKey,
}

impl LinkKeys {
    fn new(link: LinkKey) -> LinkKeys {
        LinkKeys {
            hello_to_gondola: link.hello_key(Direction::ToGondola),
            hello_to_controller: link.hello_key(Direction::ToController),
            link,
        }
    }
}

fn bump(counter: &mut u64) {
    *counter = counter.saturating_add(1);
}

/// The body and MAC of a version 2 line. A checksummed line (anyone can
/// compute a checksum) is counted as unauthenticated and handed back as
/// `Err(Some(..))`; a line that is not framed is counted and `Err(None)`.
fn mac_body<'a>(
    line: &'a [u8],
    counters: &mut Receiver,
) -> Result<(&'a [u8], [u8; 16]), Option<Sealed<'a>>> {
    match unseal(line) {
        Ok(sealed) => match sealed.seal {
            Seal::Mac(tag) => Ok((sealed.body, tag)),
            Seal::Checksum(_) => {
                bump(&mut counters.counters.unauthenticated);
                Err(Some(sealed))
            }
        },
        Err(e) => {
            counters.count_refused(&e);
            Err(None)
        }
    }
}

fn is_hello(message: &Message) -> bool {
    matches!(
        message,
        Message::GondolaHello { .. } | Message::ControllerHello { .. }
    )
}

/// A session's authentic line: admitted by its numbering, unless it is a
/// hello (which has no place inside a session) or not a message.
fn admit_in_session(receiver: &mut Receiver, body: &[u8]) -> Option<Message> {
    match parse_body(body) {
        Ok(frame) if !is_hello(&frame.message) => receiver.admit(frame),
        Ok(_) => {
            receiver.count_refused(&ParseError::Framing("a hello inside a session".into()));
            None
        }
        Err(e) => {
            receiver.count_refused(&e);
            None
        }
    }
}

/// A session the controller agreed with the gondola.
#[derive(Debug)]
struct Agreed {
    keys: SessionKeys,
    /// The controller's nonce in it (answers to its hello are repeats).
    nonce: Nonce,
    receiver: Receiver,
    /// A line of it arrived: the gondola is bound to it.
    heard: bool,
}

/// The controller's side of the link (`blimp fly`).
#[derive(Debug)]
pub struct ControllerSession {
    keys: Option<LinkKeys>,
    /// The nonce of the hello being answered, if a handshake is under way.
    handshake: Option<Nonce>,
    /// Agreed sessions, oldest first.
    agreed: VecDeque<Agreed>,
    /// The one lines go out sealed with: the newest, unless it was given
    /// up for an older one the gondola is still heard in.
    sealing: usize,
    /// Version 1: a gondola hello has been accepted.
    insecure_greeted: bool,
    /// Version 1: a hello was sent and not yet answered.
    insecure_greeting: bool,
    /// Lines outside any session (and version 1's numbering).
    stray: Receiver,
    /// What sessions now forgotten accepted and dropped.
    retired: LinkCounters,
    seq: u64,
    insecure_hellos: u64,
}

impl ControllerSession {
    /// Version 2 with `key`, or version 1 (`None`: `--insecure`).
    pub fn new(key: Option<LinkKey>) -> ControllerSession {
        ControllerSession {
            keys: key.map(LinkKeys::new),
            handshake: None,
            agreed: VecDeque::new(),
            sealing: 0,
            insecure_greeted: false,
            insecure_greeting: false,
            stray: Receiver::default(),
            retired: LinkCounters::default(),
            seq: 0,
            insecure_hellos: 0,
        }
    }

    /// The protocol version spoken.
    pub fn version(&self) -> u32 {
        if self.keys.is_some() {
            VERSION
        } else {
            INSECURE_VERSION
        }
    }

    /// Whether a session is agreed (version 1: the gondola said hello).
    pub fn established(&self) -> bool {
        !self.agreed.is_empty() || self.insecure_greeted
    }

    /// Whether a hello awaits its answer.
    pub fn handshaking(&self) -> bool {
        self.handshake.is_some() || self.insecure_greeting
    }

    /// Whether the gondola has been heard in the session lines are sealed
    /// with (version 1: whether it said hello): it is bound to it.
    pub fn sealing_heard(&self) -> bool {
        match self.agreed.get(self.sealing) {
            Some(session) => session.heard,
            None => self.insecure_greeted,
        }
    }

    /// Whether an older session the gondola was heard in is kept beside
    /// the one sealed with (it may still be bound to it).
    pub fn has_older(&self) -> bool {
        self.agreed.iter().take(self.sealing).any(|a| a.heard)
    }

    /// Seal with the newest older session the gondola was heard in again:
    /// the one sealed with was never taken (its answer was lost to the
    /// gondola, or it forgot the handshake). Its keys are kept, so that if
    /// the gondola did take it after all, its first line makes it the one
    /// sealed with again. `false` when there is no such older session.
    pub fn fall_back(&mut self) -> bool {
        match (0..self.sealing).rev().find(|k| self.agreed[*k].heard) {
            Some(k) => {
                self.sealing = k;
                true
            }
            None => false,
        }
    }

    /// Forget the oldest sessions but `keep`.
    fn retire_oldest(&mut self, keep: usize) {
        while self.agreed.len() > keep {
            if let Some(gone) = self.agreed.pop_front() {
                add(&mut self.retired, &gone.receiver.counters);
            }
            self.sealing = self.sealing.saturating_sub(1);
        }
    }

    /// Version 1 hellos seen while speaking version 2 (a gondola that needs
    /// `--insecure`, or a stranger's).
    pub fn insecure_hellos(&self) -> u64 {
        self.insecure_hellos
    }

    /// What was accepted and dropped.
    pub fn counters(&self) -> LinkCounters {
        let mut total = self.stray.counters;
        add(&mut total, &self.retired);
        for session in &self.agreed {
            add(&mut total, &session.receiver.counters);
        }
        total
    }

    fn next_seq(&mut self) -> u64 {
        let seq = self.seq;
        self.seq = self.seq.saturating_add(1);
        seq
    }

    /// Start over, as at a flight's start: no session, no numbering.
    pub fn begin(&mut self) {
        self.handshake = None;
        self.retire_oldest(0);
        self.sealing = 0;
        self.insecure_greeted = false;
        self.insecure_greeting = false;
        self.stray.restart();
    }

    /// The hello to send. `fresh` starts a new handshake (a new nonce);
    /// otherwise the one under way is repeated, so that any of its answers
    /// will do. The agreed sessions stay in force until a line of the new
    /// one arrives.
    pub fn hello(&mut self, fresh: bool) -> Result<String, KeyError> {
        let seq = self.next_seq();
        let Some(keys) = &self.keys else {
            self.insecure_greeting = true;
            return Ok(encode(&Frame {
                seq,
                message: Message::ControllerHello {
                    version: INSECURE_VERSION,
                    nonce: None,
                    padding: 0,
                },
            }));
        };
        let nonce = match self.handshake {
            Some(n) if !fresh => n,
            _ => Nonce::generate()?,
        };
        self.handshake = Some(nonce);
        let hello = |padding| Frame {
            seq,
            message: Message::ControllerHello {
                version: VERSION,
                nonce: Some(nonce),
                padding,
            },
        };
        // The padding field adds a comma and its `0`s.
        let bare = encode_sealed(&hello(0), &keys.hello_to_gondola).len();
        let padding = HELLO_LINE_BYTES
            .saturating_sub(bare + 1)
            .clamp(1, usize::from(u8::MAX));
        Ok(encode_sealed(
            &hello(u8::try_from(padding).unwrap_or(u8::MAX)),
            &keys.hello_to_gondola,
        ))
    }

    /// The line carrying `message` in the session sealed with (the newest,
    /// unless it fell back); `None` before a session is agreed (nothing the
    /// gondola would act on can be sent).
    pub fn seal(&mut self, message: Message) -> Option<String> {
        if self.keys.is_none() {
            let seq = self.next_seq();
            return Some(encode(&Frame { seq, message }));
        }
        let seq = self.next_seq();
        let session = self.agreed.get(self.sealing)?;
        Some(encode_sealed(
            &Frame { seq, message },
            &session.keys.to_gondola,
        ))
    }

    /// What a line from the gondola says, if it is authentic and fresh: a
    /// gondola hello that answers this controller's handshake (a session
    /// is then agreed), or a reading or status of an agreed session.
    /// Everything else is counted and dropped.
    pub fn accept(&mut self, line: &[u8]) -> Option<Message> {
        if self.keys.is_none() {
            return self.accept_insecure(line);
        }
        let (body, tag) = match mac_body(line, &mut self.stray) {
            Ok(sealed) => sealed,
            Err(Some(v1)) => {
                // Remembered so that a handshake that times out can say the
                // gondola needs --insecure.
                let hello = matches!(v1.seal, Seal::Checksum(c) if c == checksum(v1.body))
                    && matches!(
                        parse_body(v1.body),
                        Ok(Frame {
                            message: Message::GondolaHello { .. },
                            ..
                        })
                    );
                if hello {
                    self.insecure_hellos = self.insecure_hellos.saturating_add(1);
                }
                return None;
            }
            Err(None) => return None,
        };
        // The newest session first: it is the one the gondola is meant to be on.
        for k in (0..self.agreed.len()).rev() {
            if !self.agreed[k].keys.to_controller.verify(body, &tag) {
                continue;
            }
            let message = admit_in_session(&mut self.agreed[k].receiver, body)?;
            self.agreed[k].heard = true;
            if k >= self.sealing {
                // The gondola is on this one: the sessions before it are over.
                self.sealing = k;
                let keep = self.agreed.len() - k;
                self.retire_oldest(keep);
            }
            return Some(message);
        }
        let Some(keys) = &self.keys else {
            return None;
        };
        if !keys.hello_to_controller.verify(body, &tag) {
            bump(&mut self.stray.counters.unauthenticated);
            return None;
        }
        let frame = match parse_body(body) {
            Ok(frame) => frame,
            Err(e) => {
                self.stray.count_refused(&e);
                return None;
            }
        };
        if let Message::GondolaHello {
            nonces: Some((echoed, gondola)),
            ..
        } = frame.message
        {
            if Some(echoed) == self.handshake {
                let keys = SessionKeys::derive(&keys.link, &echoed, &gondola);
                self.handshake = None;
                // The gondola numbers its lines anew for each session.
                let mut receiver = Receiver::default();
                let message = receiver.admit(frame);
                self.agreed.push_back(Agreed {
                    keys,
                    nonce: echoed,
                    receiver,
                    heard: false,
                });
                self.sealing = self.agreed.len() - 1;
                self.retire_oldest(CONTROLLER_SESSIONS_KEPT);
                return message;
            }
            if self.agreed.iter().any(|a| a.nonce == echoed) {
                // Another answer to a hello a session came from (the
                // controller repeated it): not a stranger's.
                bump(&mut self.stray.counters.duplicates);
                return None;
            }
        } else if matches!(frame.message, Message::GondolaHello { nonces: None, .. })
            && self.handshake.is_some()
        {
            // A gondola of another version answering: the caller names both.
            return self.stray.admit(frame);
        }
        // An authentic hello of another handshake: a replay.
        bump(&mut self.stray.counters.unauthenticated);
        None
    }

    /// Version 1: checksums only. A gondola hello is believed only as the
    /// answer to a hello of ours; one nobody asked for (anyone can send it)
    /// is counted and dropped, so it can neither restart the numbering nor
    /// change the flight's rate.
    fn accept_insecure(&mut self, line: &[u8]) -> Option<Message> {
        let frame = match crate::protocol::parse(line) {
            Ok(frame) => frame,
            Err(e) => {
                self.stray.count_refused(&e);
                return None;
            }
        };
        if matches!(frame.message, Message::GondolaHello { .. }) {
            if !self.insecure_greeting {
                bump(&mut self.stray.counters.unauthenticated);
                return None;
            }
            self.insecure_greeting = false;
            self.insecure_greeted = true;
            self.stray.restart();
        }
        self.stray.admit(frame)
    }
}

/// What a gondola heard in a line.
#[derive(Debug, Clone, PartialEq)]
pub enum Heard {
    /// A controller's hello: send `reply` back to where it came from.
    Hello {
        /// The gondola hello answering it.
        reply: String,
    },
    /// A command or heartbeat of the bound controller.
    Controller(Message),
    /// Nothing to act on (counted).
    Nothing,
}

/// What the gondola says of itself in its hello.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GondolaFacts {
    /// Range readings per second.
    pub sensor_rate_hz: f64,
    /// Its failsafe timeout, milliseconds.
    pub failsafe_timeout_ms: u64,
    /// Its failsafe command.
    pub failsafe_command: f64,
}

/// A session the gondola obeys, and where its controller is.
#[derive(Debug)]
struct Bound<P> {
    /// `None` in version 1, which has no keys.
    keys: Option<SessionKeys>,
    /// Version 2: the session's nonces, controller's then gondola's (a
    /// repeat of its hello is answered with them again).
    nonces: Option<(Nonce, Nonce)>,
    receiver: Receiver,
    peer: P,
}

/// A handshake answered and not yet confirmed.
#[derive(Debug)]
struct Pending<P> {
    source: P,
    nonces: (Nonce, Nonce),
    keys: SessionKeys,
}

/// A sender's budget of answered hellos (a token bucket).
#[derive(Debug)]
struct HelloBudget<P> {
    source: P,
    tokens: f64,
    at_s: f64,
}

/// The gondola's side of the link (the simulator server, and the reference
/// sketch): one bound controller session at a time, any number of
/// strangers ignored. `P` is the sender's address (a `SocketAddr` over UDP,
/// `()` on a serial line).
#[derive(Debug)]
pub struct GondolaSessions<P> {
    keys: Option<LinkKeys>,
    facts: GondolaFacts,
    bound: Option<Bound<P>>,
    pending: VecDeque<Pending<P>>,
    budgets: VecDeque<HelloBudget<P>>,
    /// Counts of lines outside any session, and of sessions gone.
    stray: Receiver,
    seq: u64,
    sessions: u64,
    hellos_refused: u64,
}

impl<P: PartialEq + Copy> GondolaSessions<P> {
    /// Version 2 with `key`, or version 1 (`None`: `--insecure`).
    pub fn new(key: Option<LinkKey>, facts: GondolaFacts) -> GondolaSessions<P> {
        GondolaSessions {
            keys: key.map(LinkKeys::new),
            facts,
            bound: None,
            pending: VecDeque::new(),
            budgets: VecDeque::new(),
            stray: Receiver::default(),
            seq: 0,
            sessions: 0,
            hellos_refused: 0,
        }
    }

    /// Where the bound controller is (where readings go).
    pub fn peer(&self) -> Option<P> {
        self.bound.as_ref().map(|b| b.peer)
    }

    /// Controller sessions bound so far.
    pub fn sessions(&self) -> u64 {
        self.sessions
    }

    /// Authentic hellos left unanswered: over their sender's budget, or
    /// shorter than the answer would be.
    pub fn hellos_refused(&self) -> u64 {
        self.hellos_refused
    }

    /// Handshakes answered and not yet confirmed.
    pub fn pending(&self) -> usize {
        self.pending.len()
    }

    /// What was accepted and dropped, over every session.
    pub fn counters(&self) -> LinkCounters {
        let mut total = self.stray.counters;
        if let Some(b) = &self.bound {
            add(&mut total, &b.receiver.counters);
        }
        total
    }

    fn next_seq(&mut self) -> u64 {
        let seq = self.seq;
        self.seq = self.seq.saturating_add(1);
        seq
    }

    /// The line carrying `message` to the bound controller; `None` when no
    /// controller is bound.
    pub fn seal(&mut self, message: Message) -> Option<String> {
        let seq = self.next_seq();
        let bound = self.bound.as_ref()?;
        Some(match &bound.keys {
            Some(keys) => encode_sealed(&Frame { seq, message }, &keys.to_controller),
            None => encode(&Frame { seq, message }),
        })
    }

    fn hello(&mut self, version: u32, nonces: Option<(Nonce, Nonce)>) -> Message {
        Message::GondolaHello {
            version,
            sensor_rate_hz: self.facts.sensor_rate_hz,
            failsafe_timeout_ms: self.facts.failsafe_timeout_ms,
            failsafe_command: self.facts.failsafe_command,
            nonces,
        }
    }

    /// The gondola hello answering a controller's, sealed with the gondola
    /// hello key.
    fn answer(&mut self, hello_key: &MacKey, nonces: Option<(Nonce, Nonce)>) -> String {
        let message = self.hello(VERSION, nonces);
        let seq = self.next_seq();
        encode_sealed(&Frame { seq, message }, hello_key)
    }

    /// Bind to a new session (its first confirmed line came from `peer`).
    fn bind(&mut self, keys: Option<SessionKeys>, nonces: Option<(Nonce, Nonce)>, peer: P) {
        if let Some(old) = self.bound.take() {
            add(&mut self.stray.counters, &old.receiver.counters);
        }
        self.bound = Some(Bound {
            keys,
            nonces,
            receiver: Receiver::default(),
            peer,
        });
        self.sessions = self.sessions.saturating_add(1);
    }

    /// Spend one of `from`'s hellos at `now_s` (seconds on any clock that
    /// does not go back); `false` when its budget is spent.
    fn spend_hello(&mut self, from: P, now_s: f64) -> bool {
        let at = self.budgets.iter().position(|b| b.source == from);
        let mut budget = match at.and_then(|k| self.budgets.remove(k)) {
            Some(b) => b,
            None => HelloBudget {
                source: from,
                tokens: HELLO_BURST,
                at_s: now_s,
            },
        };
        let elapsed = (now_s - budget.at_s).max(0.0);
        budget.tokens = (budget.tokens + elapsed * HELLO_RATE_HZ).min(HELLO_BURST);
        budget.at_s = budget.at_s.max(now_s);
        let allowed = budget.tokens >= 1.0;
        if allowed {
            budget.tokens -= 1.0;
        }
        // Most recently heard last; the least recent is forgotten first.
        self.budgets.push_back(budget);
        while self.budgets.len() > HELLO_SOURCES_KEPT {
            self.budgets.pop_front();
        }
        allowed
    }

    /// Decide on a line from `from`, received at `now_s` (seconds on a
    /// clock that does not go back: it paces each sender's hellos).
    pub fn accept(&mut self, line: &[u8], from: P, now_s: f64) -> Heard {
        if self.keys.is_none() {
            return self.accept_insecure(line, from);
        }
        let Ok((body, tag)) = mac_body(line, &mut self.stray) else {
            return Heard::Nothing;
        };
        // The bound session's controller, from its address.
        if let Some(b) = &mut self.bound {
            if b.keys
                .as_ref()
                .is_some_and(|k| k.to_gondola.verify(body, &tag))
            {
                if b.peer != from {
                    // Its line, from elsewhere: replayed by someone else.
                    bump(&mut self.stray.counters.unauthenticated);
                    return Heard::Nothing;
                }
                return admit_in_session(&mut b.receiver, body)
                    .map_or(Heard::Nothing, Heard::Controller);
            }
        }
        // A controller confirming a handshake with its first session line.
        if let Some(k) = self
            .pending
            .iter()
            .rposition(|p| p.keys.to_gondola.verify(body, &tag))
        {
            return match parse_body(body) {
                Ok(frame) if !is_hello(&frame.message) => {
                    // Handshakes answered before this one are over; a newer
                    // one (the controller greeted again meanwhile) may
                    // still be confirmed.
                    self.pending.drain(..k);
                    let Some(confirmed) = self.pending.pop_front() else {
                        return Heard::Nothing;
                    };
                    self.bind(Some(confirmed.keys), Some(confirmed.nonces), from);
                    match self.bound.as_mut().and_then(|b| b.receiver.admit(frame)) {
                        Some(m) => Heard::Controller(m),
                        None => Heard::Nothing,
                    }
                }
                Ok(_) | Err(_) => {
                    self.stray.count_refused(&ParseError::Framing(
                        "not a command in a new session".into(),
                    ));
                    Heard::Nothing
                }
            };
        }
        let Some(keys) = &self.keys else {
            return Heard::Nothing;
        };
        if !keys.hello_to_gondola.verify(body, &tag) {
            bump(&mut self.stray.counters.unauthenticated);
            return Heard::Nothing;
        }
        // Rare (a handshake): the keys are copied out of `self`.
        let keys = keys.clone();
        let Ok(Frame {
            message:
                Message::ControllerHello {
                    version,
                    nonce: Some(controller),
                    ..
                },
            ..
        }) = parse_body(body)
        else {
            self.stray.count_refused(&ParseError::Framing(
                "a controller hello without a nonce".into(),
            ));
            return Heard::Nothing;
        };
        bump(&mut self.stray.counters.accepted);
        if !self.spend_hello(from, now_s) {
            bump(&mut self.hellos_refused);
            return Heard::Nothing;
        }
        self.answer_hello(&keys, version, controller, from, line.len())
    }

    /// Answer an authentic hello of `version` with `controller`'s nonce
    /// from `from`, if the answer is no longer than the `hello_bytes` it
    /// answers: with the nonces already agreed for that nonce (a repeated
    /// hello makes no new handshake), or with a fresh one of ours.
    fn answer_hello(
        &mut self,
        keys: &LinkKeys,
        version: u32,
        controller: Nonce,
        from: P,
        hello_bytes: usize,
    ) -> Heard {
        if version != VERSION {
            // Say which version this gondola speaks, so the controller can name both.
            let reply = self.answer(&keys.hello_to_controller, None);
            return self.reply_within(reply, hello_bytes);
        }
        let bound_nonces = self
            .bound
            .as_ref()
            .filter(|b| b.peer == from)
            .and_then(|b| b.nonces)
            .filter(|(c, _)| *c == controller);
        let pending_nonces = self
            .pending
            .iter()
            .find(|p| p.source == from && p.nonces.0 == controller)
            .map(|p| p.nonces);
        if let Some(nonces) = bound_nonces.or(pending_nonces) {
            let reply = self.answer(&keys.hello_to_controller, Some(nonces));
            return self.reply_within(reply, hello_bytes);
        }
        let Ok(gondola) = Nonce::generate() else {
            // No randomness, no session: the controller retries.
            return Heard::Nothing;
        };
        let nonces = (controller, gondola);
        let reply = self.answer(&keys.hello_to_controller, Some(nonces));
        if reply.len() > hello_bytes {
            bump(&mut self.hellos_refused);
            return Heard::Nothing;
        }
        let from_same = self.pending.iter().filter(|p| p.source == from).count();
        if from_same >= MAX_PENDING_PER_SOURCE {
            if let Some(oldest) = self.pending.iter().position(|p| p.source == from) {
                self.pending.remove(oldest);
            }
        }
        self.pending.push_back(Pending {
            source: from,
            nonces,
            keys: SessionKeys::derive(&keys.link, &controller, &gondola),
        });
        while self.pending.len() > MAX_PENDING {
            self.pending.pop_front();
        }
        Heard::Hello { reply }
    }

    fn reply_within(&mut self, reply: String, hello_bytes: usize) -> Heard {
        if reply.len() > hello_bytes {
            bump(&mut self.hellos_refused);
            Heard::Nothing
        } else {
            Heard::Hello { reply }
        }
    }

    /// Version 1: a hello from anyone binds its sender (that is why it is
    /// insecure); other senders' lines are dropped without touching the
    /// bound sender's numbering.
    fn accept_insecure(&mut self, line: &[u8], from: P) -> Heard {
        let frame = match crate::protocol::parse(line) {
            Ok(frame) => frame,
            Err(e) => {
                self.stray.count_refused(&e);
                return Heard::Nothing;
            }
        };
        if let Message::ControllerHello { .. } = frame.message {
            self.pending.clear();
            self.bind(None, None, from);
            if let Some(b) = &mut self.bound {
                b.receiver.admit(frame);
            }
            let hello = self.hello(INSECURE_VERSION, None);
            let seq = self.next_seq();
            return Heard::Hello {
                reply: encode(&Frame {
                    seq,
                    message: hello,
                }),
            };
        }
        match &mut self.bound {
            Some(b) if b.peer == from => b
                .receiver
                .admit(frame)
                .map_or(Heard::Nothing, Heard::Controller),
            _ => {
                bump(&mut self.stray.counters.unauthenticated);
                Heard::Nothing
            }
        }
    }
}

fn add(total: &mut LinkCounters, more: &LinkCounters) {
    total.accepted = total.accepted.saturating_add(more.accepted);
    total.malformed = total.malformed.saturating_add(more.malformed);
    total.checksum_failures = total
        .checksum_failures
        .saturating_add(more.checksum_failures);
    total.duplicates = total.duplicates.saturating_add(more.duplicates);
    total.out_of_order = total.out_of_order.saturating_add(more.out_of_order);
    total.lost = total.lost.saturating_add(more.lost);
    total.unauthenticated = total.unauthenticated.saturating_add(more.unauthenticated);
}

#[cfg(test)]
mod tests {
    use super::*;

    const FACTS: GondolaFacts = GondolaFacts {
        sensor_rate_hz: 10.0,
        failsafe_timeout_ms: 2000,
        failsafe_command: 0.0,
    };
    const CONTROLLER: u16 = 5000;
    const STRANGER: u16 = 6666;

    fn key() -> LinkKey {
        LinkKey::from_bytes([9; 32])
    }

    /// A controller and a gondola that agreed a session.
    fn pair() -> (ControllerSession, GondolaSessions<u16>) {
        let mut c = ControllerSession::new(Some(key()));
        let mut g = GondolaSessions::new(Some(key()), FACTS);
        let hello = c.hello(true).expect("random");
        let Heard::Hello { reply } = g.accept(hello.as_bytes(), CONTROLLER, 0.0) else {
            panic!("the gondola answers an authentic hello");
        };
        assert!(matches!(
            c.accept(reply.as_bytes()),
            Some(Message::GondolaHello {
                version: VERSION,
                ..
            })
        ));
        assert!(c.established());
        assert_eq!(g.peer(), None, "not bound before the first command");
        let cm = c
            .seal(Message::Command { command: 0.3 })
            .expect("a session");
        assert_eq!(
            g.accept(cm.as_bytes(), CONTROLLER, 0.0),
            Heard::Controller(Message::Command { command: 0.3 })
        );
        assert_eq!(g.peer(), Some(CONTROLLER));
        (c, g)
    }

    fn command(c: &mut ControllerSession, g: &mut GondolaSessions<u16>, u: f64) -> Heard {
        let line = c.seal(Message::Command { command: u }).expect("a session");
        g.accept(line.as_bytes(), CONTROLLER, 0.0)
    }

    #[test]
    fn a_session_carries_commands_one_way_and_readings_the_other() {
        let (mut c, mut g) = pair();
        assert_eq!(
            command(&mut c, &mut g, -0.5),
            Heard::Controller(Message::Command { command: -0.5 })
        );
        let reading = Message::Range {
            t_ms: 100,
            range_mm: Some(1234),
        };
        let line = g.seal(reading).expect("bound");
        assert!(line.contains('#'), "{line}");
        assert_eq!(c.accept(line.as_bytes()), Some(reading));
        assert_eq!(g.sessions(), 1);
    }

    #[test]
    fn one_forged_datagram_does_not_lock_the_controller_out() {
        // The landed v1 server kept one sequence counter for every sender:
        // `$HB,18446744073709551615*27` made it drop the controller's lines.
        let (mut c, mut g) = pair();
        assert_eq!(
            g.accept(b"$HB,18446744073709551615*27\n", STRANGER, 0.0),
            Heard::Nothing
        );
        let forged = encode_sealed(
            &Frame {
                seq: u64::MAX,
                message: Message::Heartbeat,
            },
            &LinkKey::from_bytes([1; 32]).hello_key(Direction::ToGondola),
        );
        assert_eq!(g.accept(forged.as_bytes(), STRANGER, 0.0), Heard::Nothing);
        assert_eq!(
            g.accept(forged.as_bytes(), CONTROLLER, 0.0),
            Heard::Nothing,
            "even from its address"
        );
        assert_eq!(
            command(&mut c, &mut g, 0.1),
            Heard::Controller(Message::Command { command: 0.1 })
        );
        assert_eq!(g.counters().unauthenticated, 3);
        assert_eq!(g.counters().out_of_order, 0);
    }

    #[test]
    fn a_stranger_cannot_take_control() {
        let (mut c, mut g) = pair();
        // The v1 hijack: a hello, then commands with high numbers.
        assert_eq!(g.accept(b"$CH,0,1*0A\n", STRANGER, 0.0), Heard::Nothing);
        let v1 = encode(&Frame {
            seq: 1_000_000,
            message: Message::Command { command: -0.555 },
        });
        assert_eq!(g.accept(v1.as_bytes(), STRANGER, 0.0), Heard::Nothing);
        // A replay of the controller's own hello makes an unconfirmed
        // session the stranger cannot use, and leaves the bound one alone.
        let mut old = ControllerSession::new(Some(key()));
        let replayed_hello = old.hello(true).expect("random");
        assert!(matches!(
            g.accept(replayed_hello.as_bytes(), STRANGER, 0.0),
            Heard::Hello { .. }
        ));
        assert_eq!(g.peer(), Some(CONTROLLER));
        // The controller's own lines, replayed, from anywhere.
        let line = c
            .seal(Message::Command { command: 0.2 })
            .expect("a session");
        assert_eq!(
            g.accept(line.as_bytes(), CONTROLLER, 0.0),
            Heard::Controller(Message::Command { command: 0.2 })
        );
        assert_eq!(
            g.accept(line.as_bytes(), CONTROLLER, 0.0),
            Heard::Nothing,
            "a replay"
        );
        assert_eq!(
            g.accept(line.as_bytes(), STRANGER, 0.0),
            Heard::Nothing,
            "a replay from elsewhere"
        );
        assert_eq!(
            command(&mut c, &mut g, 0.25),
            Heard::Controller(Message::Command { command: 0.25 })
        );
        assert_eq!(g.peer(), Some(CONTROLLER));
        assert_eq!(g.sessions(), 1);
    }

    #[test]
    fn spoofed_readings_do_not_move_the_controllers_numbering() {
        // The landed fly took `RG` frames numbered 10^6 from a spoofed
        // source and then dropped every real reading as out of order.
        let (mut c, mut g) = pair();
        let spoofed = encode(&Frame {
            seq: 1_000_000,
            message: Message::Range {
                t_ms: 1,
                range_mm: Some(4_294_967_295),
            },
        });
        assert_eq!(c.accept(spoofed.as_bytes()), None);
        let guessed = encode_sealed(
            &Frame {
                seq: 1_000_000,
                message: Message::Range {
                    t_ms: 1,
                    range_mm: Some(1),
                },
            },
            &LinkKey::from_bytes([2; 32]).hello_key(Direction::ToController),
        );
        assert_eq!(c.accept(guessed.as_bytes()), None);
        let real = Message::Range {
            t_ms: 200,
            range_mm: Some(2000),
        };
        let line = g.seal(real).expect("bound");
        assert_eq!(c.accept(line.as_bytes()), Some(real));
        assert_eq!(c.counters().unauthenticated, 2);
        assert_eq!(c.counters().out_of_order, 0);
    }

    #[test]
    fn an_old_gondola_hello_does_not_start_a_session() {
        let mut c = ControllerSession::new(Some(key()));
        let mut g: GondolaSessions<u16> = GondolaSessions::new(Some(key()), FACTS);
        let first = c.hello(true).expect("random");
        let Heard::Hello { reply: old } = g.accept(first.as_bytes(), CONTROLLER, 0.0) else {
            panic!("answered");
        };
        // A new handshake: the answer to the old one is a replay now.
        let _ = c.hello(true).expect("random");
        assert_eq!(c.accept(old.as_bytes()), None);
        assert!(!c.established());
        assert_eq!(c.counters().unauthenticated, 1);
    }

    #[test]
    fn a_restarted_gondola_binds_to_the_controllers_new_session() {
        let (mut c, _) = pair();
        let mut restarted: GondolaSessions<u16> = GondolaSessions::new(Some(key()), FACTS);
        // The old session means nothing to it.
        assert_eq!(command(&mut c, &mut restarted, 0.1), Heard::Nothing);
        let hello = c.hello(true).expect("random");
        let Heard::Hello { reply } = restarted.accept(hello.as_bytes(), CONTROLLER, 0.0) else {
            panic!("answered");
        };
        assert!(c.accept(reply.as_bytes()).is_some());
        assert_eq!(
            command(&mut c, &mut restarted, 0.4),
            Heard::Controller(Message::Command { command: 0.4 })
        );
        assert_eq!(restarted.peer(), Some(CONTROLLER));
    }

    #[test]
    fn a_wrong_key_never_agrees_a_session() {
        let mut c = ControllerSession::new(Some(LinkKey::from_bytes([1; 32])));
        let mut g: GondolaSessions<u16> = GondolaSessions::new(Some(key()), FACTS);
        let hello = c.hello(true).expect("random");
        assert_eq!(g.accept(hello.as_bytes(), CONTROLLER, 0.0), Heard::Nothing);
        assert_eq!(g.counters().unauthenticated, 1);
    }

    #[test]
    fn version_1_still_flies_when_asked_for() {
        let mut c = ControllerSession::new(None);
        let mut g: GondolaSessions<u16> = GondolaSessions::new(None, FACTS);
        let hello = c.hello(true).expect("no randomness needed");
        assert_eq!(hello, "$CH,0,1*0A\n", "the documented v1 hello");
        let Heard::Hello { reply } = g.accept(hello.as_bytes(), CONTROLLER, 0.0) else {
            panic!("answered");
        };
        assert!(matches!(
            c.accept(reply.as_bytes()),
            Some(Message::GondolaHello {
                version: INSECURE_VERSION,
                nonces: None,
                ..
            })
        ));
        assert_eq!(
            command(&mut c, &mut g, 0.3),
            Heard::Controller(Message::Command { command: 0.3 })
        );
        // Still: another sender's lines leave the bound sender's numbering alone.
        assert_eq!(
            g.accept(b"$HB,18446744073709551615*27\n", STRANGER, 0.0),
            Heard::Nothing
        );
        assert_eq!(
            command(&mut c, &mut g, 0.2),
            Heard::Controller(Message::Command { command: 0.2 })
        );
    }

    #[test]
    fn a_hello_is_padded_and_never_answered_with_more_bytes() {
        let mut c = ControllerSession::new(Some(key()));
        let hello = c.hello(true).expect("random");
        assert_eq!(hello.len(), HELLO_LINE_BYTES, "{hello}");
        let mut g: GondolaSessions<u16> = GondolaSessions::new(Some(key()), FACTS);
        let Heard::Hello { reply } = g.accept(hello.as_bytes(), CONTROLLER, 0.0) else {
            panic!("answered");
        };
        assert!(
            reply.len() <= hello.len(),
            "{} > {}",
            reply.len(),
            hello.len()
        );
        // An authentic hello without its padding (an older controller, or
        // one trimmed by a replayer to amplify) draws nothing.
        let bare = encode_sealed(
            &Frame {
                seq: 7,
                message: Message::ControllerHello {
                    version: VERSION,
                    nonce: Some(Nonce([3; 16])),
                    padding: 0,
                },
            },
            &key().hello_key(Direction::ToGondola),
        );
        assert_eq!(g.accept(bare.as_bytes(), CONTROLLER, 0.0), Heard::Nothing);
        assert_eq!(g.hellos_refused(), 1);
    }

    #[test]
    fn replayed_hellos_spend_their_senders_budget_and_leave_the_controllers_handshake() {
        let mut g: GondolaSessions<u16> = GondolaSessions::new(Some(key()), FACTS);
        let mut old = ControllerSession::new(Some(key()));
        let replayed: Vec<String> = (0..40).map(|_| old.hello(true).expect("random")).collect();
        // The controller's hello, then 40 distinct replayed ones within a
        // second from elsewhere: only the burst is answered, and none of
        // them displaces the controller's pending handshake.
        let mut c = ControllerSession::new(Some(key()));
        let hello = c.hello(true).expect("random");
        let Heard::Hello { reply } = g.accept(hello.as_bytes(), CONTROLLER, 0.0) else {
            panic!("answered");
        };
        let answered = replayed
            .iter()
            .filter(|h| matches!(g.accept(h.as_bytes(), STRANGER, 0.5), Heard::Hello { .. }))
            .count();
        assert_eq!(answered, HELLO_BURST as usize, "the burst");
        let later = old.hello(true).expect("random");
        assert!(
            matches!(
                g.accept(later.as_bytes(), STRANGER, 0.8),
                Heard::Hello { .. }
            ),
            "one more at 5 a second"
        );
        assert!(g.pending() <= MAX_PENDING_PER_SOURCE + 1, "{}", g.pending());
        assert!(c.accept(reply.as_bytes()).is_some());
        assert_eq!(
            command(&mut c, &mut g, 0.3),
            Heard::Controller(Message::Command { command: 0.3 })
        );
        assert_eq!(g.peer(), Some(CONTROLLER));
        // A repeated hello makes no new handshake: the same nonces again.
        let mut r = ControllerSession::new(Some(key()));
        let first = r.hello(true).expect("random");
        let again = r.hello(false).expect("random");
        let mut h: GondolaSessions<u16> = GondolaSessions::new(Some(key()), FACTS);
        let (Heard::Hello { reply: a }, Heard::Hello { reply: b }) = (
            h.accept(first.as_bytes(), CONTROLLER, 0.0),
            h.accept(again.as_bytes(), CONTROLLER, 0.0),
        ) else {
            panic!("both answered");
        };
        assert_eq!(h.pending(), 1);
        assert_eq!(
            a.rsplit(',').next().map(|t| &t[..32]),
            b.rsplit(',').next().map(|t| &t[..32])
        );
    }

    #[test]
    fn a_new_session_never_silences_the_one_in_force() {
        let (mut c, mut g) = pair();
        // An outage: the controller greets again and gets its answer, but
        // the gondola has not yet had a command of the new session and
        // still streams in the old one. Those lines are believed.
        let hello = c.hello(true).expect("random");
        let Heard::Hello { reply } = g.accept(hello.as_bytes(), CONTROLLER, 1.0) else {
            panic!("answered");
        };
        assert!(c.accept(reply.as_bytes()).is_some());
        assert!(!c.sealing_heard());
        let old_line = g
            .seal(Message::Status {
                t_ms: 1000,
                battery_mv: 3700,
                command: 0.0,
                failsafe: true,
            })
            .expect("bound");
        assert!(
            c.accept(old_line.as_bytes()).is_some(),
            "the old session's status"
        );
        assert!(c.has_older());
        // The new session's first command rebinds the gondola; its lines
        // then retire the old session.
        assert_eq!(
            command(&mut c, &mut g, 0.2),
            Heard::Controller(Message::Command { command: 0.2 })
        );
        assert_eq!(g.sessions(), 2);
        let new_line = g
            .seal(Message::Range {
                t_ms: 1100,
                range_mm: Some(1000),
            })
            .expect("bound");
        assert!(c.accept(new_line.as_bytes()).is_some());
        assert!(c.sealing_heard());
        assert!(!c.has_older());
        assert!(c.accept(old_line.as_bytes()).is_none(), "retired");
    }

    #[test]
    fn a_session_the_gondola_never_took_is_fallen_back_from() {
        let (mut c, mut g) = pair();
        let hello = c.hello(true).expect("random");
        let Heard::Hello { reply } = g.accept(hello.as_bytes(), CONTROLLER, 1.0) else {
            panic!("answered");
        };
        assert!(c.accept(reply.as_bytes()).is_some());
        // The gondola forgets the handshake (a flood evicted it).
        let mut forgetful: GondolaSessions<u16> = GondolaSessions::new(Some(key()), FACTS);
        std::mem::swap(&mut g.bound, &mut forgetful.bound);
        forgetful.seq = g.seq;
        assert_eq!(command(&mut c, &mut forgetful, 0.1), Heard::Nothing);
        let line = forgetful
            .seal(Message::Range {
                t_ms: 1,
                range_mm: Some(1),
            })
            .expect("bound");
        assert!(c.accept(line.as_bytes()).is_some());
        assert!(c.fall_back());
        assert_eq!(
            command(&mut c, &mut forgetful, 0.15),
            Heard::Controller(Message::Command { command: 0.15 })
        );
    }

    #[test]
    fn an_unsolicited_version_1_hello_changes_nothing() {
        // Under --insecure anyone can send `HI`; the landed controller
        // believed one with rate 1000 mid-flight and ended the flight.
        let mut c = ControllerSession::new(None);
        let mut g: GondolaSessions<u16> = GondolaSessions::new(None, FACTS);
        let hello = c.hello(true).expect("no randomness needed");
        let Heard::Hello { reply } = g.accept(hello.as_bytes(), CONTROLLER, 0.0) else {
            panic!("answered");
        };
        assert!(
            c.accept(reply.as_bytes()).is_some(),
            "the answer to our hello"
        );
        let forged = encode(&Frame {
            seq: 0,
            message: Message::GondolaHello {
                version: INSECURE_VERSION,
                sensor_rate_hz: 1000.0,
                failsafe_timeout_ms: 1,
                failsafe_command: 0.8,
                nonces: None,
            },
        });
        assert_eq!(c.accept(forged.as_bytes()), None, "nobody asked");
        assert_eq!(c.counters().unauthenticated, 1);
        let reading = g
            .seal(Message::Range {
                t_ms: 100,
                range_mm: Some(1500),
            })
            .expect("bound");
        assert!(
            c.accept(reading.as_bytes()).is_some(),
            "numbering untouched"
        );
    }
}
