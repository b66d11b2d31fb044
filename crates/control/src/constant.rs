//! The open-loop constant command, for identification flights and as a floor for comparisons.

use blimp_core::{Controller, ControllerError, StateEstimate};

/// Always the same command, whatever the state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Constant {
    command: f64,
}

impl Constant {
    /// A controller that always asks for `command` (clamped by the flight loop if out of range).
    pub fn new(command: f64) -> Constant {
        Constant { command }
    }
}

impl Controller for Constant {
    fn name(&self) -> String {
        format!("constant:{}", self.command)
    }

    /// Decides once per second; it makes no difference to an open-loop command.
    fn period_s(&self) -> f64 {
        1.0
    }

    fn decide(&mut self, _: &StateEstimate, _: f64) -> Result<f64, ControllerError> {
        Ok(self.command)
    }
}
