//! When the controller greets the gondola again, and when it gives up a
//! session the gondola never took: the controller's half of the recovery
//! state machine of docs/protocol.md ("Recovery"), as a pure function of
//! flight time so that it can be tested over any schedule of loss, delay
//! and restarts.
//!
//! The rules, each for a failure seen on a real network:
//! * greet only while the gondola is *silent* (no line of any agreed
//!   session for the link timeout). A gondola that streams in our session
//!   but reports its failsafe has our session and gets our commands again
//!   as soon as the network lets them through; a new handshake would only
//!   race them.
//! * one nonce per outage: the hello is repeated, never renewed, until it
//!   is answered, so a slow answer is still an answer.
//! * a session just agreed is given a round trip (twice, and a retry
//!   interval) to be heard before a new handshake would race it.
//! * no session's lines are dropped for a handshake: the controller keeps
//!   the keys of its most recent sessions and believes any of them, so whatever
//!   the timers, the two sides converge on the session the gondola is
//!   bound to, and a network that delays more than the link timeout
//!   converges too.
//! * a new session the gondola has not taken within the link timeout plus
//!   two round trips, while an older one is still heard, is fallen back
//!   from (the gondola forgot the handshake): the controller seals with
//!   the older one again, and keeps the new one's keys in case the gondola
//!   took it after all. The round trip is sampled only from handshakes
//!   answered at their first hello (Karn's rule, as TCP samples only
//!   segments it did not retransmit), so an outage that ate hellos does
//!   not inflate it; the opening handshake gives the first.

/// Seconds between hellos while the gondola is silent (flight time): twice
/// a second, five sensor periods at 10 Hz.
pub const RETRY_S: f64 = 0.5;

/// What the controller does at the end of a tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    /// Nothing: the link is up, or a session is proving itself.
    Wait,
    /// Say hello: a new handshake when `fresh`, else the one under way.
    Greet {
        /// A new nonce (no handshake is under way).
        fresh: bool,
    },
    /// Seal with the older session the gondola is still heard in.
    FallBack,
}

/// What the controller's session knows at the end of a tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Seen {
    /// Flight time, seconds.
    pub now_s: f64,
    /// A line of an agreed session arrived within the link timeout.
    pub hearing: bool,
    /// A hello awaits its answer.
    pub handshaking: bool,
    /// The gondola has been heard in the session lines are sealed with.
    pub sealing_heard: bool,
    /// There is an older session it was heard in to fall back to.
    pub has_older: bool,
}

/// The controller's recovery timers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Recovery {
    link_timeout_s: f64,
    last_greet_s: Option<f64>,
    /// When the hello under way was first sent, and how often it was.
    handshake_sent_s: Option<f64>,
    hellos_sent: u32,
    /// When the newest session was agreed, while it has not been heard.
    agreed_s: Option<f64>,
    /// The last handshake's round trip, seconds of flight time.
    round_trip_s: f64,
}

impl Recovery {
    /// Timers for a link that is lost after `link_timeout_s` of silence;
    /// `round_trip_s` is the opening handshake's round trip in flight time.
    pub fn new(link_timeout_s: f64, round_trip_s: f64) -> Recovery {
        Recovery {
            link_timeout_s,
            last_greet_s: None,
            handshake_sent_s: None,
            hellos_sent: 0,
            agreed_s: None,
            round_trip_s: round_trip_s.max(0.0),
        }
    }

    /// How long a new session may take to be heard before it is given up,
    /// seconds: the link timeout and two round trips (the command that
    /// confirms it out, its first reading back, and as much again).
    pub fn proof_timeout_s(&self) -> f64 {
        self.link_timeout_s + 2.0 * self.round_trip_s
    }

    /// How long a new session's first line takes to come back if the
    /// gondola took it, seconds: a round trip for the command that
    /// confirms it and the reading that answers, twice for margin, and a
    /// retry interval.
    pub fn first_line_s(&self) -> f64 {
        2.0 * self.round_trip_s + RETRY_S
    }

    /// The round trip in force, seconds of flight time.
    pub fn round_trip_s(&self) -> f64 {
        self.round_trip_s
    }

    /// A hello was sent at `now_s`.
    pub fn greeted(&mut self, now_s: f64, fresh: bool) {
        self.last_greet_s = Some(now_s);
        if fresh || self.handshake_sent_s.is_none() {
            self.handshake_sent_s = Some(now_s);
            self.hellos_sent = 0;
        }
        self.hellos_sent = self.hellos_sent.saturating_add(1);
    }

    /// The gondola answered the hello under way at `now_s`: a new session.
    pub fn agreed(&mut self, now_s: f64) {
        if let Some(sent) = self.handshake_sent_s.take() {
            // Which of several hellos was answered cannot be told.
            if self.hellos_sent == 1 {
                self.round_trip_s = (now_s - sent).max(0.0);
            }
        }
        self.hellos_sent = 0;
        self.agreed_s = Some(now_s);
    }

    /// What to do at the end of the tick described by `seen`.
    pub fn decide(&mut self, seen: Seen) -> Action {
        if seen.sealing_heard {
            self.agreed_s = None;
        }
        if seen.hearing {
            let overdue = self
                .agreed_s
                .is_some_and(|at| seen.now_s - at > self.proof_timeout_s());
            if overdue && seen.has_older {
                self.agreed_s = None;
                return Action::FallBack;
            }
            return Action::Wait;
        }
        let due = self
            .last_greet_s
            .is_none_or(|at| seen.now_s - at >= RETRY_S - 1e-9);
        // A session agreed a moment ago is heard a round trip later if the
        // gondola took it: a new handshake before then only races it.
        let proving = self
            .agreed_s
            .is_some_and(|at| seen.now_s - at < self.first_line_s());
        if !due || proving {
            return Action::Wait;
        }
        let fresh = !seen.handshaking;
        self.greeted(seen.now_s, fresh);
        Action::Greet { fresh }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn seen(now_s: f64, hearing: bool) -> Seen {
        Seen {
            now_s,
            hearing,
            handshaking: false,
            sealing_heard: true,
            has_older: false,
        }
    }

    #[test]
    fn a_heard_link_is_never_greeted_even_in_the_gondolas_failsafe() {
        let mut r = Recovery::new(1.0, 0.01);
        for k in 0..100 {
            assert_eq!(r.decide(seen(f64::from(k) * 0.1, true)), Action::Wait);
        }
    }

    #[test]
    fn a_silent_link_is_greeted_twice_a_second_with_one_nonce() {
        let mut r = Recovery::new(1.0, 0.01);
        let mut greets = Vec::new();
        for k in 0..30 {
            let now = f64::from(k) * 0.1;
            let mut s = seen(now, false);
            s.handshaking = !greets.is_empty();
            if let Action::Greet { fresh } = r.decide(s) {
                greets.push((k, fresh));
            }
        }
        assert_eq!(
            greets,
            vec![
                (0, true),
                (5, false),
                (10, false),
                (15, false),
                (20, false),
                (25, false)
            ]
        );
    }

    #[test]
    fn only_a_hello_answered_at_once_measures_the_round_trip() {
        let mut r = Recovery::new(1.0, 0.2);
        r.greeted(10.0, true);
        r.greeted(10.5, false);
        r.agreed(10.7);
        assert_eq!(r.round_trip_s(), 0.2, "two hellos: kept");
        r.greeted(20.0, true);
        r.agreed(20.3);
        assert!((r.round_trip_s() - 0.3).abs() < 1e-12);
    }

    #[test]
    fn a_silent_link_renews_its_nonce_only_after_an_answer() {
        let mut r = Recovery::new(1.0, 0.0);
        assert_eq!(r.decide(seen(1.0, false)), Action::Greet { fresh: true });
        let mut waiting = seen(1.5, false);
        waiting.handshaking = true;
        assert_eq!(r.decide(waiting), Action::Greet { fresh: false });
        // Answered: a new session, not yet heard. For a round trip and a
        // retry interval it is given the chance to be; if silence goes on
        // (a gondola that restarted after answering), greet on, afresh.
        r.agreed(1.7);
        let mut silent = seen(2.0, false);
        silent.sealing_heard = false;
        assert_eq!(r.decide(silent), Action::Wait);
        silent.now_s = 2.2;
        assert_eq!(r.decide(silent), Action::Greet { fresh: true });
    }

    #[test]
    fn a_session_the_gondola_never_took_is_fallen_back_from_while_the_old_one_is_heard() {
        let mut r = Recovery::new(1.0, 0.1);
        r.agreed(10.0);
        let mut s = seen(10.5, true);
        s.sealing_heard = false;
        s.has_older = true;
        assert_eq!(r.decide(s), Action::Wait);
        s.now_s = 11.3;
        assert_eq!(r.decide(s), Action::FallBack);
        s.now_s = 11.4;
        s.sealing_heard = true;
        assert_eq!(r.decide(s), Action::Wait);
    }
}
