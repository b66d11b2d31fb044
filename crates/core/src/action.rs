//! The action: a motor command, a dimensionless fraction of full motor speed.

use serde::{Deserialize, Serialize};

/// Lowest command the controller may send (paper, Sec. VI: `a_min = -0.8`).
pub const COMMAND_MIN: f64 = -0.8;
/// Highest command the controller may send (paper, Sec. VI: `a_max = 0.8`).
pub const COMMAND_MAX: f64 = 0.8;

/// A motor command in `[COMMAND_MIN, COMMAND_MAX]`, positive = upward thrust.
///
/// The value is the fraction of full motor speed (the paper's "engine speed in
/// percent"). A `MotorCommand` always holds a finite value inside the range:
/// construct it with [`MotorCommand::new`] (rejects bad values) or
/// [`MotorCommand::clamped`] (clamps and tells the caller it did, so that the
/// caller can count it; nothing is clamped silently).
#[derive(Debug, Clone, Copy, PartialEq, PartialOrd, Serialize, Deserialize, Default)]
pub struct MotorCommand(f64);

/// Why a raw number is not a motor command.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum CommandError {
    /// The value is NaN or infinite.
    #[error("motor command {0} is not a finite number")]
    NotFinite(f64),
    /// The value lies outside `[COMMAND_MIN, COMMAND_MAX]`.
    #[error("motor command {value} is outside [{COMMAND_MIN}, {COMMAND_MAX}]")]
    OutOfRange {
        /// The offending command.
        value: f64,
    },
}

impl MotorCommand {
    /// Zero thrust.
    pub const ZERO: MotorCommand = MotorCommand(0.0);

    /// A command exactly as given, or an error if it is not finite or out of range.
    pub fn new(value: f64) -> Result<Self, CommandError> {
        if !value.is_finite() {
            return Err(CommandError::NotFinite(value));
        }
        if !(COMMAND_MIN..=COMMAND_MAX).contains(&value) {
            return Err(CommandError::OutOfRange { value });
        }
        Ok(MotorCommand(value))
    }

    /// The command clamped into range, and whether clamping changed it.
    ///
    /// NaN maps to zero thrust (the safe choice) and counts as clamped.
    pub fn clamped(value: f64) -> (Self, bool) {
        if value.is_nan() {
            return (MotorCommand::ZERO, true);
        }
        let inside = value.clamp(COMMAND_MIN, COMMAND_MAX);
        (MotorCommand(inside), inside != value)
    }

    /// The dimensionless command value.
    pub fn value(self) -> f64 {
        self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn clamped_is_always_in_range_and_flags_changes(x in proptest::num::f64::ANY) {
            let (c, was_clamped) = MotorCommand::clamped(x);
            prop_assert!(c.value() >= COMMAND_MIN && c.value() <= COMMAND_MAX);
            prop_assert_eq!(was_clamped, c.value() != x);
        }
    }

    #[test]
    fn new_rejects_out_of_range_and_non_finite() {
        assert!(MotorCommand::new(0.8).is_ok());
        assert!(MotorCommand::new(-0.8).is_ok());
        assert_eq!(
            MotorCommand::new(0.81),
            Err(CommandError::OutOfRange { value: 0.81 })
        );
        assert!(matches!(
            MotorCommand::new(f64::NAN),
            Err(CommandError::NotFinite(_))
        ));
    }
}
