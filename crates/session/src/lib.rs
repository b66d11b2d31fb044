//! # blimp-session: where a flight is put together
//!
//! The rooms below this one each do one job (the loop, the filter, the
//! learner, the plant, the link); this is where they are assembled into the
//! flights a user asks for, once, for the CLI, the experiments and Python
//! alike:
//!
//! * [`config`] and [`presets`]: the whole validated configuration (every
//!   section, its documented TOML form) and the built-in presets (the
//!   paper's learner, the variant blimps).
//! * [`learner`]: the learner of a configuration ([`Config::learner`], the
//!   one place one is built from a `Config`).
//! * [`controllers`]: a controller by name (`pd2t2`, `dp`, `model:PATH`,
//!   `constant:0.3`, ...); [`tuning`]: scoring a controller over seeds and
//!   tuning PD^2-T_2 by Nelder-Mead.
//! * [`online`]: one learning flight from switch-on on the simulator, with
//!   its recorders ([`observers`]); [`hold`]: the frozen policy, PD^2-T_2
//!   and the DP flown by one [`HoldProtocol`] on the same disturbances.
//! * [`learn`]: `blimp learn` (a learning flight, its hold, every file);
//!   [`simulate`]: `blimp sim` (a fixed controller on the simulator).
//! * [`fly`](mod@fly): `blimp fly` (the learner or a fixed controller on a real
//!   blimp behind its link, every file); [`guard`], [`pilot`],
//!   [`checkpoint`]: the link failsafe, the learner supervised (learning
//!   paused and resumed, checkpoints), and the checkpoint a flight resumes
//!   from.
//! * [`settings`]: settings refused before anything flies; [`keys`]: the
//!   link key a command flies with, and new key files; [`errors`]: the
//!   class of a failure, which the CLI's exit codes and Python's exceptions
//!   both follow.
//! * [`outputs`]: the files a flight leaves (trace, readings, policy,
//!   figures); [`live_log`]: the logs written as a flight goes;
//!   [`run_folder`]: a run's folder, described and taken back on failure;
//!   [`redraw`]: a run's figures drawn again from its folder alone;
//!   [`order`]: medians and percentiles.
//!
//! ```
//! use blimp_session::config::Config;
//! use blimp_session::{learn_online, Schedule};
//!
//! let config = Config::default();
//! let learner = config.tabular_learner(7)?;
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

pub mod checkpoint;
pub mod config;
pub mod controllers;
pub mod errors;
pub mod fly;
pub mod guard;
pub mod hold;
pub mod identify;
pub mod keys;
pub mod learn;
pub mod learner;
pub mod live_log;
pub mod observers;
pub mod online;
pub use blimp_core::order;
pub mod outputs;
pub mod pilot;
pub mod presets;
pub mod redraw;
pub mod run_folder;
pub mod settings;
pub mod simulate;
pub mod tuning;

pub use checkpoint::{Checkpoint, CheckpointError};
pub use config::Config;
pub use errors::{classify, ErrorClass};
pub use fly::{fly, FlyError, FlySettings, FlySummary, ValidFlySettings, Vehicle};
pub use guard::{Guarded, FAILSAFE_COMMAND};
pub use hold::{
    dp_hold, dp_hold_until, hold_against_pd2t2, hold_against_pd2t2_until, limit_hold, pd2t2_hold,
    HoldProgress, HoldProtocol, HoldWatch, Holds, Oscillation,
};
pub use learner::LearnerError;
pub use observers::{CurvePoint, DecisionLog, GroundStationReports, LearningCurve, TruthLog};
pub use online::{
    learn_online, learn_online_until, learn_online_visited, OnlineRun, Schedule, Visits,
};
pub use pilot::{Pilot, PilotSettings};
pub use settings::SettingsError;

/// Why a flight could not be put together or flown.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum SessionError {
    /// The simulator's configuration is invalid.
    #[error("the simulator cannot be built")]
    Sim(#[from] blimp_sim::SimConfigError),
    /// The filter's configuration is invalid.
    #[error("the Kalman filter cannot be built")]
    Filter(#[from] blimp_estimate::FilterConfigError),
    /// The configuration for a hold is invalid (say, its start height).
    #[error("invalid configuration for the hold")]
    Config(#[from] config::ConfigError),
    /// The flight failed.
    #[error("the flight failed")]
    Flight(#[from] blimp_flight::FlightError),
    /// The optimiser that tunes PD^2-T_2 failed.
    #[error("the PD^2-T_2 tuner failed")]
    Tuning(#[source] Box<dyn std::error::Error + Send + Sync>),
}
