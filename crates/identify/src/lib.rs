//! # blimp-identify: your blimp as a simulator
//!
//! Fits the simulator's vertical model to a flight log, so that the
//! baselines, the rehearsal against `sim-server` and the variant checks run
//! on a model of the hull a user actually has.
//!
//! * [`flight`]: a flight as readings and the commands applied.
//! * [`excitation`]: whether a flight excites every parameter, and what is missing.
//! * [`params`]: the fitted parameters, their coordinates, and the configuration they make.
//! * [`filter`]: the likelihood of a flight under a model (an extended Kalman filter).
//! * [`fit`]: the maximum-likelihood fit, its uncertainties, the open-loop validation.
//!
//! The excitation flight itself is `blimp_control::Excite`; reading run
//! folders and writing the configuration is the session's (`blimp identify`).
#![deny(missing_docs)]

pub mod excitation;
pub mod filter;
pub mod fit;
pub mod flight;
pub mod params;

pub use excitation::Excitation;
pub use filter::Model;
pub use fit::{fit, predict, DelayFit, Estimate, FitError, FitOptions, Identified, Prediction};
pub use flight::{Command, Flight, Reading};
pub use params::{per_mass, Params, FITTED};
