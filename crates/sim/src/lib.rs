//! # blimp-sim: the plant and the sensor
//!
//! A physically grounded model of a small indoor blimp's vertical motion and
//! of its downward ultrasound range sensor, behind the [`blimp_core::Env`]
//! contract so that controllers fly it exactly as they would fly hardware.
//!
//! * [`config`]: every parameter with unit, default and source.
//! * [`hull`]: volume, lift, mass, Lamb's added mass, drag area.
//! * [`motor`]: dead zone, rotor lag, quadratic thrust.
//! * [`disturbance`]: Ornstein-Uhlenbeck gusts, lift drift, payload steps.
//! * [`plant`]: the equations of motion, RK4, floor and ceiling contact.
//! * [`sensor`]: noise, quantisation, spikes, dropouts, range limits.
//! * [`SimEnv`]: all of it as an environment.
//!
//! ```
//! use blimp_core::{Env, GroundTruth, MotorCommand};
//! use blimp_sim::{SimConfig, SimEnv};
//!
//! let mut env = SimEnv::new(SimConfig::default())?;
//! env.reset(42)?;
//! let climb = MotorCommand::new(0.8)?;
//! for _ in 0..100 {
//!     env.step(climb)?; // 100 ticks of 0.1 s
//! }
//! let truth = env.true_state().expect("reset was called");
//! assert!(truth.height_m > 1.0, "full thrust for 10 s climbs: {truth:?}");
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod config;
pub mod disturbance;
mod env;
pub mod hull;
pub mod motor;
pub mod plant;
pub mod sensor;

pub use config::{SensorFault, SensorFaultKind, SimConfig, SimConfigError};
pub use env::SimEnv;
