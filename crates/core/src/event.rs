//! What a controller notes as it flies (the link lost and back, learning
//! done, a checkpoint), as typed values with a severity: logs print them,
//! live views show them, ground stations get them as texts of that
//! severity, and summaries keep them, without parsing prose back.

use serde::ser::SerializeTuple;
use serde::{Serialize, Serializer};

/// How much an event matters.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Severity {
    /// Normal but significant: the link back, a checkpoint, learning done.
    Notice,
    /// A state change that needs attention: the failsafe.
    Warning,
}

/// Why the link counts as down.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkDown {
    /// Readings stopped arriving.
    Silent,
    /// The vehicle reports its own failsafe: it does not apply commands.
    VehicleFailsafe,
}

/// What happened.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum EventKind {
    /// The link went down: the failsafe command (motors off) is held;
    /// learning, if any, paused.
    LinkLost {
        /// Why the link counts as down.
        cause: LinkDown,
        /// Whether a learner paused its learning.
        learning_paused: bool,
    },
    /// The link came back: the learner learns on, or the controller flies again.
    LinkBack {
        /// Whether it was a learner that resumed.
        learning: bool,
    },
    /// A checkpoint was written.
    CheckpointWritten {
        /// Samples it holds.
        samples: usize,
    },
    /// A checkpoint could not be written; the previous one is kept.
    CheckpointFailed {
        /// Why, with its causes.
        error: String,
        /// Flight seconds before the next try.
        retry_s: f64,
    },
    /// Learning time is up: the frozen greedy policy flies from now on.
    LearningDone,
    /// Learning made the greedy policy fly worse (the learner's own mean
    /// `|d|` over its last windows against the recent good ones): the
    /// champion, the Q-function as it was after its last good window, is
    /// flown and learned on from here.
    RolledBack {
        /// Mean `|d|` of the last window, metres.
        window_error_m: f64,
        /// Median mean `|d|` of the recent good windows, metres.
        reference_error_m: f64,
        /// Learning time the champion is from, seconds.
        champion_at_s: f64,
        /// Whether the rollback came as learning ended (the frozen policy
        /// is the champion's) rather than while learning.
        at_freeze: bool,
    },
    /// After a rollback the champion flew as badly: the blimp or its air
    /// changed, not the learning; the guard measures anew from this level.
    GuardReset {
        /// Mean `|d|` of the champion's window, metres.
        window_error_m: f64,
    },
}

/// One event: when, and what.
#[derive(Debug, Clone, PartialEq)]
pub struct Event {
    /// Flight time, seconds.
    pub t_s: f64,
    /// What happened.
    pub kind: EventKind,
}

impl Event {
    /// How much it matters: the failsafe is a warning, the rest notices.
    pub fn severity(&self) -> Severity {
        match self.kind {
            EventKind::LinkLost { .. } | EventKind::RolledBack { .. } => Severity::Warning,
            _ => Severity::Notice,
        }
    }
}

impl EventKind {
    /// [`EventKind::RolledBack`]'s code, for readers of logs and summaries.
    pub const ROLLED_BACK: &'static str = "rolled_back";
    /// [`EventKind::GuardReset`]'s code.
    pub const GUARD_RESET: &'static str = "guard_reset";

    /// The event's name in logs (`events.jsonl`): `link_lost`,
    /// `link_back`, `checkpoint_written`, `checkpoint_failed`,
    /// `learning_done`, `rolled_back`, `guard_reset`.
    pub fn code(&self) -> &'static str {
        match self {
            EventKind::LinkLost { .. } => "link_lost",
            EventKind::LinkBack { .. } => "link_back",
            EventKind::CheckpointWritten { .. } => "checkpoint_written",
            EventKind::CheckpointFailed { .. } => "checkpoint_failed",
            EventKind::LearningDone => "learning_done",
            EventKind::RolledBack { .. } => Self::ROLLED_BACK,
            EventKind::GuardReset { .. } => Self::GUARD_RESET,
        }
    }
}

impl std::fmt::Display for EventKind {
    /// The event in words, as logs and summaries give it.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EventKind::LinkLost {
                cause,
                learning_paused,
            } => {
                let why = match cause {
                    LinkDown::Silent => "link lost",
                    LinkDown::VehicleFailsafe => {
                        "the gondola is in its own failsafe (it does not apply our commands)"
                    }
                };
                let paused = if *learning_paused {
                    ", learning paused"
                } else {
                    ""
                };
                write!(f, "{why}: failsafe (motors off){paused}")
            }
            EventKind::LinkBack { learning: true } => f.write_str("link back: learning resumed"),
            EventKind::LinkBack { learning: false } => f.write_str("link back: controller resumed"),
            EventKind::CheckpointWritten { samples } => {
                write!(f, "checkpoint written: {samples} samples")
            }
            EventKind::CheckpointFailed { error, retry_s } => write!(
                f,
                "{error}; the previous one is kept, retrying in {retry_s} s"
            ),
            EventKind::LearningDone => f.write_str("learning done: the greedy policy is frozen"),
            EventKind::RolledBack {
                window_error_m,
                reference_error_m,
                champion_at_s,
                at_freeze,
            } => {
                let then = if *at_freeze {
                    "the frozen policy is"
                } else {
                    "flying and learning on from"
                };
                write!(
                    f,
                    "learning made the policy worse (mean |d| {window_error_m:.3} m against \
                     {reference_error_m:.3} m): {then} the champion of {champion_at_s:.0} s"
                )
            }
            EventKind::GuardReset { window_error_m } => write!(
                f,
                "the champion flew as badly after the rollback (mean |d| {window_error_m:.3} m): \
                 the blimp or its air changed; the guard measures anew"
            ),
        }
    }
}

impl Serialize for Event {
    /// `[t_s, "what happened"]`, the form summaries have always kept.
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        let mut pair = serializer.serialize_tuple(2)?;
        pair.serialize_element(&self.t_s)?;
        pair.serialize_element(&self.kind.to_string())?;
        pair.end()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_event_reads_and_serialises_as_the_summaries_keep_it() {
        let lost = Event {
            t_s: 12.5,
            kind: EventKind::LinkLost {
                cause: LinkDown::Silent,
                learning_paused: true,
            },
        };
        assert_eq!(lost.severity(), Severity::Warning);
        assert_eq!(
            lost.kind.to_string(),
            "link lost: failsafe (motors off), learning paused"
        );
        let json = serde_json::to_string(&lost).expect("JSON");
        assert_eq!(
            json,
            r#"[12.5,"link lost: failsafe (motors off), learning paused"]"#
        );
        let back = Event {
            t_s: 14.0,
            kind: EventKind::LinkBack { learning: false },
        };
        assert_eq!(back.severity(), Severity::Notice);
        assert_eq!(back.kind.to_string(), "link back: controller resumed");
    }
}
