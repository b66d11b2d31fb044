//! # blimp-experiments: runs, studies and the paper's figures
//!
//! The experiment runner: everything between a parsed command line and the
//! files a run leaves behind. It calls the library rooms (the online flight
//! and the hold in `blimp-session`, the DP yardstick in `blimp-baseline`) and
//! returns typed results; the binary only parses, calls and prints. As the
//! runner at the edge it reports errors with `anyhow`.
//!
//! * [`study`]: learning over many seeds (`blimp learn --seeds`), each a
//!   `blimp_session::learn` run, with their medians, sliced and merged.
//! * [`runner`]: every experiment from independent seeded runs in
//!   parallel (or a slice of them, or their merge), with [`stats`]
//!   (confidence intervals, Welch's test) and the [`report`]; the paper's
//!   Fig. 2-6 one function each in [`figures`], each returning the typed
//!   rows and summary of [`results`]; what they share in [`experiment`].
//! * [`beyond`]: what the paper does not have: time to parity with
//!   PD^2-T_2 per learner, and the default learner on variant blimps;
//!   [`lifelong`]: the hold after minutes to hours of learning; [`ladder`]:
//!   the ablation ladder from the paper's learner to the default.
//! * [`progress`]: progress bars as observers of the flight loop.
//! * [`shard`]: an experiment's runs cut into slices over processes or
//!   machines (`--shard K/N`) and merged back.
//! * [`bench`]: what one decision and one refit cost at a given GP size.
//! * [`classify`]: the class of any failure (for exit codes and exceptions).
//!
//! ```
//! use blimp_experiments::classify;
//! use blimp_session::{ErrorClass, SettingsError};
//!
//! let refused = SettingsError::new("--runs must be at least 1");
//! assert_eq!(classify(&refused), Some(ErrorClass::Usage));
//! ```
#![deny(missing_docs)]

use blimp_session::ErrorClass;

pub mod bench;
pub mod beyond;
pub mod experiment;
pub mod faults;
pub mod figures;
pub mod ladder;
pub mod lifelong;
pub mod progress;
pub mod report;
pub mod results;
pub mod runner;
pub mod shard;
pub mod stats;
pub mod study;

/// The class of a failure of any room, this one's included: what the CLI's
/// exit codes and Python's exceptions follow (see
/// [`blimp_session::errors`]). `None`: no class fits.
pub fn classify(error: &(dyn std::error::Error + 'static)) -> Option<ErrorClass> {
    blimp_session::errors::classify_with(error, &|cause| {
        let shard = cause.downcast_ref::<shard::ShardError>()?;
        // A slice that could not be read or written decides by its I/O
        // error, next in the chain; any other complaint is bad data.
        (!matches!(
            shard,
            shard::ShardError::Read { .. } | shard::ShardError::Write { .. }
        ))
        .then_some(ErrorClass::Data)
    })
}
