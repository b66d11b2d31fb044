//! # blimp-flight: the one loop that flies every controller
//!
//! [`fly`] drives the data flow of the project,
//! `env (sensor) -> filter -> estimate -> controller -> command -> env (plant)`,
//! one tick at a time. It owns timing (decisions every controller period,
//! zero-order hold in between), clamping of commands (counted) and the time
//! limit; everything else, the CSV trace, the error statistics, progress bars
//! and plots, observes it through [`FlightObserver`].
//!
//! It knows no plant and no learner: any [`Env`](blimp_core::Env) (the
//! simulator, a gondola over a link), the filter, and any
//! [`Controller`](blimp_core::Controller). A flight is put together (the
//! configuration, a controller by name, the learner, the hold) in
//! `blimp-session`.
//!
//! ```
//! use blimp_flight::{fly, FlightPlan, stats::ErrorStats};
//!
//! let mut env = blimp_sim::SimEnv::new(blimp_sim::SimConfig::default())?;
//! let mut filter = blimp_estimate::KalmanFilter::new(blimp_estimate::FilterConfig::default())?;
//! let mut controller = blimp_control::Constant::new(0.5);
//! let mut stats = ErrorStats::default();
//! let plan = FlightPlan { seconds: 20.0, seed: 1, target_m: 2.0 };
//! let outcome = fly(&mut env, &mut filter, &mut controller, &plan, &mut [&mut stats])?;
//! assert_eq!(outcome.ticks, 200);
//! assert!(stats.summary().est_height_rmse_m < 0.05);
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

mod flight_loop;
pub mod interrupt;
pub mod metrics;
pub mod stats;
pub mod trace;

pub use flight_loop::{
    fly, is_whole_ticks, ticks_in, DecisionEvent, Fanout, FlightError, FlightObserver,
    FlightOutcome, FlightPlan, ObserverError, TickRecord, TickStep, Ticker, LONGEST_FLIGHT_S,
};
