//! The controller contract: estimate in, motor command out.

use crate::StateEstimate;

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
}
