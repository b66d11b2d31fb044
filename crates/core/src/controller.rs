//! The controller contract: estimate in, motor command out.

use serde::{Deserialize, Serialize};

use crate::{EnvHealth, Event, StateEstimate};

/// What a controller reports about one decision, for the flight loop's
/// observers (trace, learning curve, progress, live view). A learner reports
/// one per decision; a classical controller reports none.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Decision {
    /// Time, seconds.
    pub t_s: f64,
    /// The state `(d, v)`: metres from the target, metres per second.
    pub state: [f64; 2],
    /// The action chosen (a command in `[-0.8, 0.8]`).
    pub action: f64,
    /// Exploration rate at the time.
    pub epsilon: f64,
    /// Whether the action was random (explored) rather than greedy.
    pub random: bool,
    /// Samples (or visited cells) in the Q-function after the decision.
    pub samples: usize,
    /// Time spent choosing the action (excluding the learning update and
    /// any hyperparameter fit that followed), seconds.
    pub choose_s: f64,
}

/// Why a controller could not produce a command.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerError {
    /// The controller's own computation failed (for example a model that cannot be evaluated).
    #[error("controller {name} failed: {reason}")]
    Failed {
        /// The controller's name.
        name: String,
        /// What went wrong.
        reason: String,
    },
}

/// Anything that turns a state estimate into a motor command.
///
/// The flight loop calls [`Controller::decide`] every [`Controller::period_s`]
/// seconds and holds the command in between (zero-order hold), so a 1 s
/// learner and a 10 Hz PD law share one loop.
pub trait Controller {
    /// A short name for logs and summaries, e.g. `constant:0.3` or `pd2t2`.
    fn name(&self) -> String;

    /// Seconds between two decisions.
    fn period_s(&self) -> f64;

    /// The command to hold until the next decision, as a raw number.
    ///
    /// `target_m` is the target altitude `h*` in metres. The flight loop clamps
    /// the result into `[-0.8, 0.8]` with [`MotorCommand::clamped`](crate::MotorCommand::clamped) and counts
    /// each clamping, so a controller cannot slip an out-of-range command past it.
    fn decide(&mut self, estimate: &StateEstimate, target_m: f64) -> Result<f64, ControllerError>;

    /// Forget all internal state, as at switch-on. Stateless controllers need not override it.
    fn reset(&mut self) {}

    /// What the last [`Controller::decide`] did, for observers; `None` for
    /// controllers with nothing to report beyond the command.
    fn last_decision(&self) -> Option<Decision> {
        None
    }

    /// The action the controller's present policy takes at `(d_m, v_mps)`
    /// without exploring or learning (a learner's greedy policy), for policy
    /// maps and the policy error; `None` if it has no such policy to show.
    fn greedy_action(&self, _d_m: f64, _v_mps: f64) -> Option<f64> {
        None
    }

    /// The controller's fitted numbers (hyperparameters), named, for live views.
    fn fitted_numbers(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }

    /// Events the controller noted so far (the link lost and back,
    /// learning done, ...), oldest first, for logs, views and ground stations.
    fn events(&self) -> &[Event] {
        &[]
    }

    /// The environment's health, handed over by the flight loop before each
    /// decision when the environment reports one (hardware links do). A
    /// supervisor reacts to it (failsafe while the link is down); ordinary
    /// controllers ignore it and see only estimates.
    fn observe_env_health(&mut self, _health: &EnvHealth) {}
}
