//! # blimp-core: the contract every room of blimp-rl speaks
//!
//! The data flow of the project is
//! `sensor -> filter -> state -> policy/learner -> action -> plant`.
//! This crate holds only the types that cross those borders, so that the
//! simulator and real hardware are interchangeable behind [`Env`], and every
//! controller (PD^2-T_2, dynamic programming, the GP learner) is interchangeable
//! behind [`Controller`].
//!
//! * [`RangeReading`]: what the ultrasound sensor delivers (a reading may be missing).
//! * [`StateEstimate`]: what the Kalman filter makes of the readings (metres, m/s).
//! * [`MotorCommand`]: the action, a motor command in `[-0.8, 0.8]` (paper, Sec. VI).
//! * [`Env`]: the Gymnasium-style environment contract (`reset(seed)`, `step(action)`).
//!
//! ```
//! use blimp_core::{MotorCommand, COMMAND_MAX};
//!
//! let (command, clamped) = MotorCommand::clamped(1.3);
//! assert!(clamped);
//! assert_eq!(command.value(), COMMAND_MAX);
//! assert!(MotorCommand::new(1.3).is_err());
//! ```
#![deny(missing_docs)]

mod action;
mod chain;
mod controller;
mod env;
mod event;
pub mod files;
pub mod nan_as_null;
pub mod order;
pub mod provenance;
mod state;
mod validation;

pub use action::{CommandError, MotorCommand, COMMAND_MAX, COMMAND_MIN};
pub use chain::error_chain;
pub use controller::{Controller, ControllerError, Decision};
pub use env::{
    Env, EnvError, EnvHealth, EnvSpec, GroundTruth, LinkCounters, LinkCounts, MavlinkCounts,
    Observation, RangeReading, Step, TrueState,
};
pub use event::{Event, EventKind, LinkDown, Severity};
pub use state::StateEstimate;
pub use validation::{readable_number, FieldDocs, FieldError, Fields};
