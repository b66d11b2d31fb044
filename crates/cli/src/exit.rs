//! Exit codes, one per class of failure, from the sysexits.h family (which
//! shell scripts and service managers know), plus 128 + N after signal N.
//! The class of an error is the library's (`blimp_experiments::classify`),
//! the same Python's exceptions follow.

use std::process::ExitCode;

use blimp_session::{ErrorClass, SettingsError};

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

/// `Err(SettingsError)` with the message, for `?` in a command: a command
/// line that cannot work, found after parsing (a count of 0, a seed range
/// past the largest seed).
pub fn usage<T>(message: impl Into<String>) -> anyhow::Result<T> {
    Err(SettingsError::new(message).into())
}

/// The code an error ends the program with: the first cause in the chain
/// (outermost first) that names a class decides.
pub fn code_for(error: &anyhow::Error) -> u8 {
    let root: &(dyn std::error::Error + 'static) = error.as_ref();
    match blimp_experiments::classify(root) {
        Some(ErrorClass::Usage) => USAGE,
        Some(ErrorClass::Data) => DATA,
        Some(ErrorClass::NoInput) => NO_INPUT,
        Some(ErrorClass::Unavailable) => UNAVAILABLE,
        Some(ErrorClass::Io) => IO,
        _ => FAILURE,
    }
}

/// [`code_for`] as the process's exit code.
pub fn exit_code_for(error: &anyhow::Error) -> ExitCode {
    ExitCode::from(code_for(error))
}
