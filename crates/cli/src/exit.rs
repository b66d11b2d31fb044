//! Exit codes, one per class of failure, from the sysexits.h family (which
//! shell scripts and service managers know), plus 128 + N after signal N.

use std::process::ExitCode;

use blimp_core::EnvError;
use blimp_flight::config::ConfigError;
use blimp_flight::FlightError;
use blimp_learn::gp_q::ModelError;
use blimp_link::server::ServerError;
use blimp_link::LinkError;
use blimp_online::CheckpointError;

/// Done.
pub const OK: u8 = 0;
/// A failure none of the classes below describes.
pub const FAILURE: u8 = 1;
/// Bad usage: an unknown flag, a flag's value out of range (EX_USAGE).
pub const USAGE: u8 = 64;
/// Bad data: a config, model or checkpoint file that cannot work (EX_DATAERR).
pub const DATA: u8 = 65;
/// An input file that does not exist (EX_NOINPUT).
pub const NO_INPUT: u8 = 66;
/// The gondola cannot be reached or stopped answering (EX_UNAVAILABLE).
pub const UNAVAILABLE: u8 = 69;
/// Reading or writing a file failed (EX_IOERR).
pub const IO: u8 = 74;
/// Stopped by SIGINT (Ctrl-C), after a clean stop: 128 + 2.
pub const INTERRUPTED: u8 = 130;
/// Stopped by SIGTERM, after a clean stop: 128 + 15.
pub const TERMINATED: u8 = 143;

/// A command line that cannot work, found after parsing (a count of 0, a
/// seed range past the largest seed).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// `Err(UsageError)` with the message, for `?` in a command.
pub fn usage<T>(message: impl Into<String>) -> anyhow::Result<T> {
    Err(UsageError(message.into()).into())
}

/// The code an error ends the program with: the first cause in the chain
/// (outermost first) that names a class decides.
pub fn code_for(error: &anyhow::Error) -> u8 {
    for cause in error.chain() {
        if cause.is::<UsageError>() || cause.is::<blimp_experiments::paper::SettingsError>() {
            return USAGE;
        }
        if cause.is::<LinkError>() {
            return UNAVAILABLE;
        }
        if let Some(ServerError::Option(_)) = cause.downcast_ref::<ServerError>() {
            return USAGE;
        }
        // A flight's environment error is transparent (it is not a cause of
        // its own in the chain), so it is looked for inside the flight's too.
        let env = cause.downcast_ref::<EnvError>().or_else(|| {
            match cause.downcast_ref::<FlightError>() {
                Some(FlightError::Env(e)) => Some(e),
                _ => None,
            }
        });
        if matches!(env, Some(EnvError::Link(_) | EnvError::LinkIo(_))) {
            return UNAVAILABLE;
        }
        if let Some(e) = cause.downcast_ref::<std::io::Error>() {
            return match e.kind() {
                std::io::ErrorKind::NotFound => NO_INPUT,
                _ => IO,
            };
        }
        // A file that could not be read decides by its I/O error (next in
        // the chain); any other complaint about a file's content is bad data.
        // A key that is not one, or is open to others, is bad data; one that
        // could not be read decides by its I/O error, next in the chain.
        if let Some(e) = cause.downcast_ref::<blimp_link::auth::KeyError>() {
            if matches!(
                e,
                blimp_link::auth::KeyError::Format { .. }
                    | blimp_link::auth::KeyError::Permissions { .. }
            ) {
                return DATA;
            }
        }
        if let Some(e) = cause.downcast_ref::<ConfigError>() {
            if !matches!(e, ConfigError::Read { .. }) {
                return DATA;
            }
        }
        if let Some(e) = cause.downcast_ref::<ModelError>() {
            if !matches!(e, ModelError::Io { .. }) {
                return DATA;
            }
        }
        if let Some(e) = cause.downcast_ref::<blimp_experiments::shard::ShardError>() {
            if !matches!(
                e,
                blimp_experiments::shard::ShardError::Read { .. }
                    | blimp_experiments::shard::ShardError::Write { .. }
            ) {
                return DATA;
            }
        }
        if let Some(e) = cause.downcast_ref::<CheckpointError>() {
            if !matches!(e, CheckpointError::Read { .. }) {
                return DATA;
            }
        }
    }
    FAILURE
}

/// [`code_for`] as the process's exit code.
pub fn exit_code_for(error: &anyhow::Error) -> ExitCode {
    ExitCode::from(code_for(error))
}
