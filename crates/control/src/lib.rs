//! # blimp-control: classical controllers
//!
//! [`Constant`] (open loop), [`Pd2T2`], the paper's hand-tuned PD^2-T_2
//! with its [`VirtualPwm`] for the motor dead zone, and [`Excite`], the
//! excitation flight that system identification fits a model to.
//!
//! Controllers that need no learning. Each implements
//! [`blimp_core::Controller`]; a new one goes in its own module here and gets a
//! name in the flight crate's controller registry.
//!
//! ```
//! use blimp_control::Constant;
//! use blimp_core::{Controller, StateEstimate};
//!
//! let mut hold = Constant::new(0.3);
//! let estimate = StateEstimate { t_s: 0.0, height_m: 1.0, velocity_mps: 0.0, initialised: true, reading_age_s: 0.0 };
//! assert_eq!(hold.decide(&estimate, 2.0).unwrap(), 0.3);
//! ```
#![deny(missing_docs)]

mod constant;
pub mod excite;
pub mod pd2t2;
pub mod pwm;

pub use constant::Constant;
pub use excite::Excite;
pub use pd2t2::{Pd2T2, Pd2T2Gains};
pub use pwm::{ThrustModel, VirtualPwm};
