//! # blimp-flight: the one loop that flies every controller
//!
//! [`fly`] drives the data flow of the project,
//! `env (sensor) -> filter -> estimate -> controller -> command -> env (plant)`,
//! one tick at a time. It owns timing (decisions every controller period,
//! zero-order hold in between), clamping of commands (counted) and the time
//! limit; everything else, the CSV trace, the error statistics, progress bars
//! and plots, observes it through [`FlightObserver`].
//!
//! [`config`] holds the whole validated configuration (`[sim]`, `[filter]`,
//! `[flight]`) and its documented TOML form; [`controllers`] turns a name like
//! `constant:0.3` into a controller.
//!
//! ```
//! use blimp_flight::{config::Config, controllers::ControllerSpec, fly, FlightPlan, stats::ErrorStats};
//!
//! let config = Config::default();
//! let mut env = blimp_sim::SimEnv::new(config.sim.clone())?;
//! let mut filter = blimp_estimate::KalmanFilter::new(config.filter.clone())?;
//! let context = blimp_flight::controllers::BuildContext { config: &config, cache_dir: std::path::Path::new("runs/cache") };
//! let mut controller = "constant:0.5".parse::<ControllerSpec>()?.build(context)?;
//! let mut stats = ErrorStats::default();
//! let plan = FlightPlan { seconds: 20.0, seed: 1, target_m: config.flight.target_m };
//! let outcome = fly(&mut env, &mut filter, controller.as_mut(), &plan, &mut [&mut stats])?;
//! assert_eq!(outcome.ticks, 200);
//! assert!(stats.summary().est_height_rmse_m < 0.05);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod config;
pub mod controllers;
mod flight_loop;
pub mod interrupt;
pub mod metrics;
pub mod presets;
pub mod stats;
pub mod trace;
pub mod tuning;

pub use flight_loop::{
    fly, ticks_in, DecisionEvent, Fanout, FlightError, FlightObserver, FlightOutcome, FlightPlan,
    ObserverError, TickRecord, TickStep, Ticker, LONGEST_FLIGHT_S,
};
