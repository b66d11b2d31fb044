//! What kind of failure an error is, for the edge: the CLI turns the class
//! into an exit code (sysexits), Python into an exception type. One
//! classification for both, walking the chain of causes.

use std::error::Error;

use blimp_core::EnvError;
use blimp_flight::FlightError;
use blimp_learn::gp_q::ModelError;
use blimp_link::server::ServerError;
use blimp_link::LinkError;

use crate::checkpoint::CheckpointError;
use crate::config::ConfigError;
use crate::fly::FlyError;
use crate::keys::{KeyChoiceError, NewKeyError};
use crate::settings::SettingsError;

/// The class of a failure.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[non_exhaustive]
pub enum ErrorClass {
    /// Bad usage: a flag's value out of range, settings that cannot work.
    Usage,
    /// Bad data: a config, model, checkpoint or key file that cannot work.
    Data,
    /// An input file that does not exist.
    NoInput,
    /// The blimp cannot be reached, or stopped answering.
    Unavailable,
    /// Reading or writing a file failed.
    Io,
}

/// The class of `error`: the first cause in its chain (outermost first)
/// that names one; `extra` is asked first about each cause (the rooms above
/// this one add their own error types). `None`: no class fits.
pub fn classify_with(
    error: &(dyn Error + 'static),
    extra: &dyn Fn(&(dyn Error + 'static)) -> Option<ErrorClass>,
) -> Option<ErrorClass> {
    let mut cause = Some(error);
    while let Some(e) = cause {
        if let Some(class) = extra(e).or_else(|| class_of(e)) {
            return Some(class);
        }
        cause = e.source();
    }
    None
}

/// [`classify_with`] for the errors of this room and those below it.
pub fn classify(error: &(dyn Error + 'static)) -> Option<ErrorClass> {
    classify_with(error, &|_| None)
}

/// The class one cause names by itself, if any. Transparent wrappers (a
/// flight's environment error, a fly's inner errors) are not causes of
/// their own in the chain, so they are looked into here.
fn class_of(cause: &(dyn Error + 'static)) -> Option<ErrorClass> {
    if cause.is::<SettingsError>() {
        return Some(ErrorClass::Usage);
    }
    if let Some(e) = cause.downcast_ref::<NewKeyError>() {
        return match e {
            NewKeyError::Exists { .. } => Some(ErrorClass::Usage),
            NewKeyError::Key(e) => classify(e),
        };
    }
    if let Some(e) = cause.downcast_ref::<KeyChoiceError>() {
        return match e {
            KeyChoiceError::Missing { .. } => Some(ErrorClass::Usage),
            KeyChoiceError::Env(e) => classify(e),
            _ => None,
        };
    }
    if let Some(e) = cause.downcast_ref::<LinkError>() {
        // An address that is not one is a flag's value; the rest is the
        // network's or the device's.
        return Some(match e {
            LinkError::Address { .. } => ErrorClass::Usage,
            _ => ErrorClass::Unavailable,
        });
    }
    if let Some(ServerError::Option(_)) = cause.downcast_ref::<ServerError>() {
        return Some(ErrorClass::Usage);
    }
    if let Some(e) = cause.downcast_ref::<FlyError>() {
        return match e {
            FlyError::Settings(_) => Some(ErrorClass::Usage),
            FlyError::Address(e) => classify(e),
            FlyError::NothingToResume { .. } => Some(ErrorClass::NoInput),
            FlyError::Checkpoint(e) => classify(e),
            FlyError::Model(e) => classify(e),
            FlyError::Link(e) => classify(e),
            FlyError::Flight { source, .. } => classify(source),
            _ => None,
        };
    }
    let env =
        cause
            .downcast_ref::<EnvError>()
            .or_else(|| match cause.downcast_ref::<FlightError>() {
                Some(FlightError::Env(e)) => Some(e),
                _ => None,
            });
    if matches!(env, Some(EnvError::Link(_) | EnvError::LinkIo(_))) {
        return Some(ErrorClass::Unavailable);
    }
    if let Some(e) = cause.downcast_ref::<std::io::Error>() {
        return Some(match e.kind() {
            std::io::ErrorKind::NotFound => ErrorClass::NoInput,
            _ => ErrorClass::Io,
        });
    }
    // A file that could not be read decides by its I/O error (next in the
    // chain); any other complaint about a file's content is bad data. A key
    // that is not one, or is open to others, is bad data.
    if let Some(e) = cause.downcast_ref::<blimp_link::auth::KeyError>() {
        if matches!(
            e,
            blimp_link::auth::KeyError::Format { .. }
                | blimp_link::auth::KeyError::Permissions { .. }
        ) {
            return Some(ErrorClass::Data);
        }
    }
    if let Some(e) = cause.downcast_ref::<crate::identify::IdentifyError>() {
        use crate::identify::IdentifyError as E;
        return match e {
            E::NotAFolder { .. } | E::NoReadings { .. } | E::NoTrace { .. } => {
                Some(ErrorClass::NoInput)
            }
            E::Read { source, .. } => classify(source),
            E::Config { source, .. } => classify(source.as_ref()),
            _ => Some(ErrorClass::Data),
        };
    }
    if let Some(e) = cause.downcast_ref::<crate::redraw::RedrawError>() {
        return Some(match e {
            crate::redraw::RedrawError::Nothing { .. } => ErrorClass::NoInput,
            _ => ErrorClass::Data,
        });
    }
    if let Some(e) = cause.downcast_ref::<ConfigError>() {
        if matches!(e, ConfigError::UnknownPreset { .. }) {
            return Some(ErrorClass::Usage);
        }
        if !matches!(e, ConfigError::Read { .. }) {
            return Some(ErrorClass::Data);
        }
    }
    if let Some(e) = cause.downcast_ref::<ModelError>() {
        if !matches!(e, ModelError::Io { .. }) {
            return Some(ErrorClass::Data);
        }
    }
    if let Some(e) = cause.downcast_ref::<CheckpointError>() {
        if !matches!(e, CheckpointError::Read { .. }) {
            return Some(ErrorClass::Data);
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_first_cause_that_names_a_class_decides() {
        let io = std::io::Error::from(std::io::ErrorKind::PermissionDenied);
        assert_eq!(classify(&io), Some(ErrorClass::Io));
        let missing = std::io::Error::from(std::io::ErrorKind::NotFound);
        assert_eq!(classify(&missing), Some(ErrorClass::NoInput));
        assert_eq!(
            classify(&SettingsError::new("--seeds must be at least 1")),
            Some(ErrorClass::Usage)
        );
        let fly = FlyError::NothingToResume { dir: "x".into() };
        assert_eq!(classify(&fly), Some(ErrorClass::NoInput));
        let wrapped = FlyError::Flight {
            checkpoint_in: None,
            source: FlightError::Env(EnvError::Link("silent".into())),
        };
        assert_eq!(classify(&wrapped), Some(ErrorClass::Unavailable));
        let plain = FlightError::Plan("no".into());
        assert_eq!(classify(&plain), None);
        let extra = |_: &(dyn Error + 'static)| Some(ErrorClass::Data);
        assert_eq!(classify_with(&plain, &extra), Some(ErrorClass::Data));
    }
}
