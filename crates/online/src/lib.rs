//! # blimp-online: learning flights, the hold, and the pilot
//!
//! Everything a flight that learns needs besides the loop itself, as library
//! code the CLI, the experiments and (later) Python call alike:
//!
//! * [`observers`]: what a learning flight records, as observers of the one
//!   flight loop: every [`Decision`](blimp_core::Decision) ([`DecisionLog`]),
//!   the policy error against the DP at checkpoints ([`LearningCurve`]), and
//!   every tick ([`TruthLog`]); what a MAVLink ground station is told
//!   ([`GroundStationReports`]).
//! * [`online`]: one learning flight from switch-on on the simulator
//!   ([`learn_online`]).
//! * [`hold`]: the frozen policy and PD^2-T_2 flown from the same start on
//!   the same disturbances ([`hold_against_pd2t2`]), and the DP policy's
//!   hold, the yardstick at the learner's control period ([`dp_hold`]).
//! * [`guard`]: a fixed controller (PD^2-T_2, a model, a constant) on a
//!   gondola, behind the same link failsafe as the pilot's.
//! * [`pilot`]: the supervisor that flies the learner on a gondola: failsafe
//!   while the link is down, learning paused and resumed, checkpoints, and
//!   resuming from one ([`Pilot`], [`Checkpoint`]).
//!
//! ```
//! use blimp_flight::config::Config;
//! use blimp_learn::mc::MonteCarloLearner;
//! use blimp_learn::tabular::TabularQ;
//! use blimp_online::{learn_online, Schedule};
//!
//! let config = Config::default();
//! let learner = MonteCarloLearner::new(
//!     TabularQ::new(config.tabular.clone()),
//!     config.learn.clone(),
//!     config.epsilon.clone(),
//!     7,
//! )?;
//! // Against a zero reference the policy error is the sum of squared actions.
//! let reference = vec![0.0; blimp_baseline::policy_error_grid().len()];
//! let schedule = Schedule { seconds: 30.0, seed: 7, checkpoints: &[10.0], keep_truth: false };
//! let run = learn_online(&config, learner, &reference, schedule, &mut [])?;
//! // At reset and once a control period (0.5 s by default).
//! assert_eq!(run.decisions.len(), 61);
//! assert_eq!(run.curve.len(), 2); // the checkpoint at 10 s and the end
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
#![deny(missing_docs)]

pub mod guard;
pub mod hold;
pub mod observers;
pub mod online;
pub mod pilot;

pub use guard::Guarded;
pub use hold::{dp_hold, hold_against_pd2t2, pd2t2_hold, Holds};
pub use observers::{CurvePoint, DecisionLog, GroundStationReports, LearningCurve, TruthLog};
pub use online::{learn_online, learn_online_until, OnlineError, OnlineRun, Schedule};
pub use pilot::{Checkpoint, CheckpointError, Pilot, PilotSettings, FAILSAFE_COMMAND};
