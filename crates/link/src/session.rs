//! Which lines each side acts on: the handshake that agrees a session, and
//! the check of every line against it (docs/protocol.md, "Sessions").
//!
//! Protocol version 2, in three lines:
//!
//! 1. the controller says hello with a fresh nonce, sealed with the
//!    controller's hello key: `CH,seq,2,<nc>`;
//! 2. the gondola answers with that nonce and one of its own, sealed with
//!    the gondola's hello key: `HI,seq,2,rate,timeout,failsafe,<nc>,<ng>`;
//!    both sides derive the session's keys from the link key and both
//!    nonces ([`crate::auth`]);
//! 3. the controller's first command sealed with the session key proves it
//!    holds the key *and* took part in this handshake: only then does the
//!    gondola bind to the session (and to the address it came from) and
//!    obey it. A replayed hello makes at most an unconfirmed session, which
//!    never displaces the bound one.
//!
//! A line without a valid MAC of the session (or, for hellos, of the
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
    Receiver, Seal, Sealed, INSECURE_VERSION, VERSION,
};

/// Unconfirmed handshakes a gondola remembers: a controller that retries
/// its hello makes one per retry before its first command confirms one; a
/// flood of replayed hellos only evicts the oldest.
pub const MAX_PENDING: usize = 4;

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

/// The controller's side of the link (`blimp fly`).
#[derive(Debug)]
pub struct ControllerSession {
    keys: Option<LinkKeys>,
    /// The nonce of the hello being answered, if a handshake is under way.
    handshake: Option<Nonce>,
    /// The agreed session: its keys and the controller's nonce in it.
    session: Option<(SessionKeys, Nonce)>,
    /// Version 1: a gondola hello has been accepted.
    insecure_greeted: bool,
    receiver: Receiver,
    seq: u64,
    insecure_hellos: u64,
}

impl ControllerSession {
    /// Version 2 with `key`, or version 1 (`None`: `--insecure`).
    pub fn new(key: Option<LinkKey>) -> ControllerSession {
        ControllerSession {
            keys: key.map(LinkKeys::new),
            handshake: None,
            session: None,
            insecure_greeted: false,
            receiver: Receiver::default(),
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
        self.session.is_some() || self.insecure_greeted
    }

    /// Version 1 hellos seen while speaking version 2 (a gondola that needs
    /// `--insecure`, or a stranger's).
    pub fn insecure_hellos(&self) -> u64 {
        self.insecure_hellos
    }

    /// What was accepted and dropped.
    pub fn counters(&self) -> LinkCounters {
        self.receiver.counters
    }

    fn next_seq(&mut self) -> u64 {
        let seq = self.seq;
        self.seq = self.seq.saturating_add(1);
        seq
    }

    /// Start over, as at a flight's start: no session, no numbering.
    pub fn begin(&mut self) {
        self.handshake = None;
        self.session = None;
        self.insecure_greeted = false;
        self.receiver.restart();
    }

    /// The hello to send. `fresh` starts a new handshake (a new nonce);
    /// otherwise the one under way is repeated, so that any of its answers
    /// will do. The agreed session, if any, stays in force until an answer
    /// to the new hello arrives.
    pub fn hello(&mut self, fresh: bool) -> Result<String, KeyError> {
        let seq = self.next_seq();
        let Some(keys) = &self.keys else {
            return Ok(encode(&Frame {
                seq,
                message: Message::ControllerHello {
                    version: INSECURE_VERSION,
                    nonce: None,
                },
            }));
        };
        let nonce = match self.handshake {
            Some(n) if !fresh => n,
            _ => Nonce::generate()?,
        };
        self.handshake = Some(nonce);
        let frame = Frame {
            seq,
            message: Message::ControllerHello {
                version: VERSION,
                nonce: Some(nonce),
            },
        };
        Ok(encode_sealed(&frame, &keys.hello_to_gondola))
    }

    /// The line carrying `message` in the agreed session; `None` before a
    /// session is agreed (nothing the gondola would act on can be sent).
    pub fn seal(&mut self, message: Message) -> Option<String> {
        if self.keys.is_none() {
            let seq = self.next_seq();
            return Some(encode(&Frame { seq, message }));
        }
        let seq = self.next_seq();
        let (keys, _) = self.session.as_ref()?;
        Some(encode_sealed(&Frame { seq, message }, &keys.to_gondola))
    }

    /// What a line from the gondola says, if it is authentic and fresh: a
    /// gondola hello that answers this controller's handshake (the session
    /// is then agreed), or a reading or status of the session. Everything
    /// else is counted and dropped.
    pub fn accept(&mut self, line: &[u8]) -> Option<Message> {
        let Some(keys) = &self.keys else {
            let message = self.receiver.accept(line)?;
            if matches!(message, Message::GondolaHello { .. }) {
                self.insecure_greeted = true;
            }
            return Some(message);
        };
        let (body, tag) = match mac_body(line, &mut self.receiver) {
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
        if let Some((keys, _)) = &self.session {
            if keys.to_controller.verify(body, &tag) {
                return match parse_body(body) {
                    Ok(frame) if !is_hello(&frame.message) => self.receiver.admit(frame),
                    Ok(_) => {
                        self.receiver
                            .count_refused(&ParseError::Framing("a hello inside a session".into()));
                        None
                    }
                    Err(e) => {
                        self.receiver.count_refused(&e);
                        None
                    }
                };
            }
        }
        if keys.hello_to_controller.verify(body, &tag) {
            let frame = match parse_body(body) {
                Ok(frame) => frame,
                Err(e) => {
                    self.receiver.count_refused(&e);
                    return None;
                }
            };
            if let Message::GondolaHello {
                nonces: Some((echoed, gondola)),
                ..
            } = frame.message
            {
                if Some(echoed) == self.handshake {
                    let session = SessionKeys::derive(&keys.link, &echoed, &gondola);
                    self.session = Some((session, echoed));
                    self.handshake = None;
                    // The gondola numbers its lines anew for each session.
                    self.receiver.restart();
                    return self.receiver.admit(frame);
                }
                if self.session.as_ref().is_some_and(|(_, n)| *n == echoed) {
                    // Another answer to the hello this session came from
                    // (the controller repeated it): not a stranger's.
                    bump(&mut self.receiver.counters.duplicates);
                    return None;
                }
            }
            // An authentic hello of another handshake: a replay.
            bump(&mut self.receiver.counters.unauthenticated);
            return None;
        }
        bump(&mut self.receiver.counters.unauthenticated);
        None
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
    receiver: Receiver,
    peer: P,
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
    pending: VecDeque<SessionKeys>,
    /// Counts of lines outside any session, and of sessions gone.
    stray: Receiver,
    seq: u64,
    sessions: u64,
}

impl<P: PartialEq + Copy> GondolaSessions<P> {
    /// Version 2 with `key`, or version 1 (`None`: `--insecure`).
    pub fn new(key: Option<LinkKey>, facts: GondolaFacts) -> GondolaSessions<P> {
        GondolaSessions {
            keys: key.map(LinkKeys::new),
            facts,
            bound: None,
            pending: VecDeque::new(),
            stray: Receiver::default(),
            seq: 0,
            sessions: 0,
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
    fn answer(&mut self, hello_key: &MacKey, nonces: Option<(Nonce, Nonce)>) -> Heard {
        let message = self.hello(VERSION, nonces);
        let seq = self.next_seq();
        let reply = encode_sealed(&Frame { seq, message }, hello_key);
        Heard::Hello { reply }
    }

    /// Bind to a new session (its first confirmed line came from `peer`).
    fn bind(&mut self, keys: Option<SessionKeys>, peer: P) {
        if let Some(old) = self.bound.take() {
            add(&mut self.stray.counters, &old.receiver.counters);
        }
        self.bound = Some(Bound {
            keys,
            receiver: Receiver::default(),
            peer,
        });
        self.pending.clear();
        self.sessions = self.sessions.saturating_add(1);
    }

    /// Decide on a line from `from`.
    pub fn accept(&mut self, line: &[u8], from: P) -> Heard {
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
                return match parse_body(body) {
                    Ok(frame) if !is_hello(&frame.message) => b
                        .receiver
                        .admit(frame)
                        .map_or(Heard::Nothing, Heard::Controller),
                    Ok(_) => {
                        b.receiver
                            .count_refused(&ParseError::Framing("a hello inside a session".into()));
                        Heard::Nothing
                    }
                    Err(e) => {
                        b.receiver.count_refused(&e);
                        Heard::Nothing
                    }
                };
            }
        }
        // A controller confirming a handshake with its first session line.
        if let Some(k) = self
            .pending
            .iter()
            .rposition(|keys| keys.to_gondola.verify(body, &tag))
        {
            return match parse_body(body) {
                Ok(frame) if !is_hello(&frame.message) => {
                    let keys = self.pending[k].clone();
                    self.bind(Some(keys), from);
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
        if keys.hello_to_gondola.verify(body, &tag) {
            // Rare (a handshake): the keys are copied out of `self`.
            let keys = keys.clone();
            if let Ok(Frame {
                message:
                    Message::ControllerHello {
                        version,
                        nonce: Some(controller),
                    },
                ..
            }) = parse_body(body)
            {
                bump(&mut self.stray.counters.accepted);
                if version != VERSION {
                    // Say which version this gondola speaks, so the controller can name both.
                    return self.answer(&keys.hello_to_controller, None);
                }
                let Ok(gondola) = Nonce::generate() else {
                    // No randomness, no session: the controller retries.
                    return Heard::Nothing;
                };
                self.pending
                    .push_back(SessionKeys::derive(&keys.link, &controller, &gondola));
                while self.pending.len() > MAX_PENDING {
                    self.pending.pop_front();
                }
                return self.answer(&keys.hello_to_controller, Some((controller, gondola)));
            }
            self.stray.count_refused(&ParseError::Framing(
                "a controller hello without a nonce".into(),
            ));
            return Heard::Nothing;
        }
        bump(&mut self.stray.counters.unauthenticated);
        Heard::Nothing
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
            self.bind(None, from);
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
        let Heard::Hello { reply } = g.accept(hello.as_bytes(), CONTROLLER) else {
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
            g.accept(cm.as_bytes(), CONTROLLER),
            Heard::Controller(Message::Command { command: 0.3 })
        );
        assert_eq!(g.peer(), Some(CONTROLLER));
        (c, g)
    }

    fn command(c: &mut ControllerSession, g: &mut GondolaSessions<u16>, u: f64) -> Heard {
        let line = c.seal(Message::Command { command: u }).expect("a session");
        g.accept(line.as_bytes(), CONTROLLER)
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
            g.accept(b"$HB,18446744073709551615*27\n", STRANGER),
            Heard::Nothing
        );
        let forged = encode_sealed(
            &Frame {
                seq: u64::MAX,
                message: Message::Heartbeat,
            },
            &LinkKey::from_bytes([1; 32]).hello_key(Direction::ToGondola),
        );
        assert_eq!(g.accept(forged.as_bytes(), STRANGER), Heard::Nothing);
        assert_eq!(
            g.accept(forged.as_bytes(), CONTROLLER),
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
        assert_eq!(g.accept(b"$CH,0,1*0A\n", STRANGER), Heard::Nothing);
        let v1 = encode(&Frame {
            seq: 1_000_000,
            message: Message::Command { command: -0.555 },
        });
        assert_eq!(g.accept(v1.as_bytes(), STRANGER), Heard::Nothing);
        // A replay of the controller's own hello makes an unconfirmed
        // session the stranger cannot use, and leaves the bound one alone.
        let mut old = ControllerSession::new(Some(key()));
        let replayed_hello = old.hello(true).expect("random");
        assert!(matches!(
            g.accept(replayed_hello.as_bytes(), STRANGER),
            Heard::Hello { .. }
        ));
        assert_eq!(g.peer(), Some(CONTROLLER));
        // The controller's own lines, replayed, from anywhere.
        let line = c
            .seal(Message::Command { command: 0.2 })
            .expect("a session");
        assert_eq!(
            g.accept(line.as_bytes(), CONTROLLER),
            Heard::Controller(Message::Command { command: 0.2 })
        );
        assert_eq!(
            g.accept(line.as_bytes(), CONTROLLER),
            Heard::Nothing,
            "a replay"
        );
        assert_eq!(
            g.accept(line.as_bytes(), STRANGER),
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
        let Heard::Hello { reply: old } = g.accept(first.as_bytes(), CONTROLLER) else {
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
        let Heard::Hello { reply } = restarted.accept(hello.as_bytes(), CONTROLLER) else {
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
        assert_eq!(g.accept(hello.as_bytes(), CONTROLLER), Heard::Nothing);
        assert_eq!(g.counters().unauthenticated, 1);
    }

    #[test]
    fn version_1_still_flies_when_asked_for() {
        let mut c = ControllerSession::new(None);
        let mut g: GondolaSessions<u16> = GondolaSessions::new(None, FACTS);
        let hello = c.hello(true).expect("no randomness needed");
        assert_eq!(hello, "$CH,0,1*0A\n", "the documented v1 hello");
        let Heard::Hello { reply } = g.accept(hello.as_bytes(), CONTROLLER) else {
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
            g.accept(b"$HB,18446744073709551615*27\n", STRANGER),
            Heard::Nothing
        );
        assert_eq!(
            command(&mut c, &mut g, 0.2),
            Heard::Controller(Message::Command { command: 0.2 })
        );
    }
}
