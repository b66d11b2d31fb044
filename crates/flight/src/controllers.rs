//! The controller registry: a name on the command line becomes a controller.
//!
//! To add a controller: implement [`blimp_core::Controller`] (in
//! `blimp-control` for classical ones), add a variant here, its parse rule
//! and its `build` arm.

use std::str::FromStr;

use blimp_core::Controller;

/// A controller named on the command line.
#[derive(Debug, Clone, PartialEq)]
#[non_exhaustive]
pub enum ControllerSpec {
    /// `constant:U`: always command `U`.
    Constant(f64),
}

/// A controller name that does not parse.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ControllerSpecError {
    /// Unknown controller name.
    #[error("unknown controller `{0}`; known: constant:U (U a command in [-0.8, 0.8])")]
    Unknown(String),
    /// The parameter of a controller is not valid.
    #[error("controller `{spec}`: {reason}")]
    BadParameter {
        /// The whole spec as given.
        spec: String,
        /// What is wrong with it.
        reason: String,
    },
}

impl FromStr for ControllerSpec {
    type Err = ControllerSpecError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        let (name, parameter) = s.split_once(':').unwrap_or((s, ""));
        match name {
            "constant" => {
                let u: f64 = parameter
                    .parse()
                    .map_err(|_| ControllerSpecError::BadParameter {
                        spec: s.to_owned(),
                        reason: format!("`{parameter}` is not a number; write e.g. constant:0.3"),
                    })?;
                blimp_core::MotorCommand::new(u).map_err(|e| {
                    ControllerSpecError::BadParameter {
                        spec: s.to_owned(),
                        reason: e.to_string(),
                    }
                })?;
                Ok(ControllerSpec::Constant(u))
            }
            _ => Err(ControllerSpecError::Unknown(s.to_owned())),
        }
    }
}

impl ControllerSpec {
    /// Build the controller.
    pub fn build(&self) -> Result<Box<dyn Controller>, ControllerSpecError> {
        match self {
            ControllerSpec::Constant(u) => Ok(Box::new(blimp_control::Constant::new(*u))),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_constant_and_rejects_nonsense() {
        assert_eq!("constant:0.3".parse(), Ok(ControllerSpec::Constant(0.3)));
        assert!(matches!(
            "constant:x".parse::<ControllerSpec>(),
            Err(ControllerSpecError::BadParameter { .. })
        ));
        assert!(matches!(
            "constant:0.9".parse::<ControllerSpec>(),
            Err(ControllerSpecError::BadParameter { .. })
        ));
        assert!(matches!(
            "warp".parse::<ControllerSpec>(),
            Err(ControllerSpecError::Unknown(_))
        ));
    }
}
