//! The pilot: the GP learner flown on a gondola, supervised.
//!
//! The flight loop hands the pilot the link's health before every decision
//! ([`Controller::observe_env_health`]). While the link is down the pilot
//! commands [`FAILSAFE_COMMAND`] and learning pauses (transitions before the
//! gap are never joined to those after it); when readings return, learning
//! resumes. When the learning time is up it writes a checkpoint and freezes
//! the greedy policy for the hold. Every `checkpoint_every_s` of learning it
//! writes a [`Checkpoint`], atomically, from which a later flight resumes with
//! the same samples, hyperparameters and exploration schedule.

use std::path::PathBuf;

// `chain`: an error and its causes on one line, as the summary keeps them.
use blimp_core::error_chain as chain;
use blimp_core::{
    Controller, ControllerError, Decision, EnvHealth, Event, EventKind, StateEstimate,
};
use blimp_learn::gp_q::{GpQ, ModelFile};
use blimp_learn::mc::{EpsilonSchedule, MonteCarloLearner, QFunction};

use crate::checkpoint::{unix_now_s, Checkpoint, CHECKPOINT_FORMAT, CHECKPOINT_VERSION};
use crate::guard::{Change, LinkFailsafe, FAILSAFE_COMMAND};

/// Flight seconds before a checkpoint that could not be written is tried
/// again (if sooner than the next on the schedule): a full disk or a
/// network share comes back within seconds to minutes, and learning done
/// meanwhile is what a crash would lose.
pub const CHECKPOINT_RETRY_S: f64 = 5.0;
/// What the pilot is asked to do.
#[derive(Debug, Clone, PartialEq)]
pub struct PilotSettings {
    /// Seconds of learning in this flight; after that the greedy policy is frozen.
    pub learn_seconds: f64,
    /// Flight seconds between checkpoints.
    pub checkpoint_every_s: f64,
    /// Where checkpoints are written (`checkpoint.json` in the output folder).
    pub checkpoint_path: PathBuf,
    /// The exploration seed of the first flight (kept in checkpoints).
    pub seed: u64,
    /// The exploration schedule (kept in checkpoints).
    pub epsilon: EpsilonSchedule,
}

/// The GP learner as the flight loop sees it when flying a gondola.
pub struct Pilot {
    learner: MonteCarloLearner<GpQ>,
    settings: PilotSettings,
    link: LinkFailsafe,
    events: Vec<Event>,
    reported: Option<Decision>,
    next_checkpoint_s: f64,
    checkpoints_written: u64,
    checkpoint_errors: Vec<String>,
    last_estimate: Option<StateEstimate>,
    last_decision_t_s: Option<f64>,
    /// The learner's own events (its champion guard's) copied into `events` so far.
    learner_events_seen: usize,
}

impl Pilot {
    /// A pilot for `learner` (new, or from [`Checkpoint::learner`]).
    pub fn new(learner: MonteCarloLearner<GpQ>, settings: PilotSettings) -> Pilot {
        Pilot {
            learner,
            next_checkpoint_s: settings.checkpoint_every_s,
            settings,
            link: LinkFailsafe::default(),
            events: Vec::new(),
            reported: None,
            checkpoints_written: 0,
            checkpoint_errors: Vec::new(),
            learner_events_seen: 0,
            last_estimate: None,
            last_decision_t_s: None,
        }
    }

    /// The learner.
    pub fn learner(&self) -> &MonteCarloLearner<GpQ> {
        &self.learner
    }

    /// Whether the pilot is holding the failsafe command now.
    pub fn in_failsafe(&self) -> bool {
        self.link.in_failsafe()
    }

    /// Checkpoints written so far.
    pub fn checkpoints_written(&self) -> u64 {
        self.checkpoints_written
    }

    /// Checkpoints that could not be written, with why.
    pub fn checkpoint_errors(&self) -> &[String] {
        &self.checkpoint_errors
    }

    /// The flight ended (normally or not) at flight time `t_s`: finish the
    /// background fits and, if still learning, write a last checkpoint. A
    /// flight that never decided leaves nothing behind.
    pub fn finish(&mut self, t_s: f64) {
        if self.last_decision_t_s.is_none() {
            return;
        }
        self.learner.q_mut().settle();
        if self.learner.is_learning() {
            self.checkpoint(t_s.min(self.settings.learn_seconds));
        }
    }

    /// Flight time of the last decision that went through the learner.
    pub fn last_decision_t_s(&self) -> Option<f64> {
        self.last_decision_t_s
    }

    fn note(&mut self, t_s: f64, kind: EventKind) {
        self.events.push(Event { t_s, kind });
    }

    /// Copy the learner's new events (a rollback of its champion guard)
    /// into the flight's, in the order they came.
    fn take_learner_events(&mut self) {
        let new = self
            .learner
            .events()
            .get(self.learner_events_seen..)
            .unwrap_or_default();
        self.learner_events_seen += new.len();
        self.events.extend_from_slice(new);
    }

    /// Write a checkpoint now (at flight time `t_s`); a failure is noted as
    /// an event and counted, never fatal: the flight goes on. Whether it
    /// was written.
    pub fn checkpoint(&mut self, t_s: f64) -> bool {
        self.learner.q_mut().poll();
        let checkpoint = Checkpoint {
            format: CHECKPOINT_FORMAT.into(),
            version: CHECKPOINT_VERSION,
            made_by: blimp_core::provenance::MadeBy::this_build(),
            learning_s: self
                .learner
                .learning_time_s(t_s.min(self.settings.learn_seconds)),
            returns: self.learner.q().returns(),
            seed: self.settings.seed,
            model: ModelFile::of(self.learner.q(), self.learner.config()),
            epsilon: self.settings.epsilon.clone(),
            filter: self.last_estimate.unwrap_or(StateEstimate {
                t_s,
                height_m: 0.0,
                velocity_mps: 0.0,
                initialised: false,
                reading_age_s: 0.0,
            }),
            link: self.link.health().cloned(),
            written_unix_s: unix_now_s(),
        };
        match checkpoint.save(&self.settings.checkpoint_path) {
            Ok(()) => {
                self.checkpoints_written += 1;
                let samples = self.learner.q().samples();
                self.note(t_s, EventKind::CheckpointWritten { samples });
                true
            }
            Err(e) => {
                let message = chain(&e);
                self.note(
                    t_s,
                    EventKind::CheckpointFailed {
                        error: message.clone(),
                        retry_s: CHECKPOINT_RETRY_S,
                    },
                );
                self.checkpoint_errors.push(message);
                false
            }
        }
    }

    /// The learner, to save its model or fly it elsewhere after the flight.
    pub fn into_learner(self) -> MonteCarloLearner<GpQ> {
        self.learner
    }
}

impl Controller for Pilot {
    fn name(&self) -> String {
        "gp-mc over a link".into()
    }

    fn period_s(&self) -> f64 {
        self.learner.period_s()
    }

    fn observe_env_health(&mut self, health: &EnvHealth) {
        self.link.observe(health);
    }

    fn decide(&mut self, estimate: &StateEstimate, target_m: f64) -> Result<f64, ControllerError> {
        self.reported = None;
        let t_s = estimate.t_s;
        let gate = self.link.gate(estimate);
        match gate.change {
            Some(Change::Lost) => {
                self.learner.interrupt();
                let cause = self.link.why_down();
                self.note(
                    t_s,
                    EventKind::LinkLost {
                        cause,
                        learning_paused: true,
                    },
                );
            }
            Some(Change::Back) => self.note(t_s, EventKind::LinkBack { learning: true }),
            None => {}
        }
        if !gate.fly {
            // The link is down, or no reading yet: nothing to act on.
            return Ok(FAILSAFE_COMMAND.value());
        }
        self.last_estimate = Some(*estimate);
        if t_s >= self.settings.learn_seconds && self.learner.is_learning() {
            self.checkpoint(t_s);
            self.learner.freeze();
            self.take_learner_events();
            self.note(t_s, EventKind::LearningDone);
        }
        let action = self.learner.decide(estimate, target_m)?;
        self.take_learner_events();
        self.reported = self.learner.last_decision();
        self.last_decision_t_s = Some(t_s);
        if self.learner.is_learning() && t_s >= self.next_checkpoint_s {
            let every = self.settings.checkpoint_every_s;
            self.next_checkpoint_s = if self.checkpoint(t_s) {
                // The next on the schedule, however late this one was.
                ((t_s / every).floor() + 1.0) * every
            } else {
                t_s + CHECKPOINT_RETRY_S.min(every)
            };
        }
        Ok(action)
    }

    fn reset(&mut self) {
        self.learner.reset();
    }

    fn last_decision(&self) -> Option<Decision> {
        self.reported
    }

    fn greedy_action(&self, d_m: f64, v_mps: f64) -> Option<f64> {
        Some(self.learner.greedy(d_m, v_mps))
    }

    fn fitted_numbers(&self) -> Vec<(&'static str, f64)> {
        self.learner.q().fitted_numbers()
    }

    fn events(&self) -> &[Event] {
        &self.events
    }
}
