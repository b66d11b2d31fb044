//! # blimp-experiments: runs, studies and the paper's figures
//!
//! The experiment runner: everything between a parsed command line and the
//! files a run leaves behind. It calls the library rooms (the online flight
//! and the hold in `blimp-online`, the DP yardstick in `blimp-baseline`) and
//! returns typed results; the binary only parses, calls and prints. As the
//! runner at the edge it reports errors with `anyhow`.
//!
//! * [`learn_run`]: one learning run and its hold, with every output file
//!   (`blimp learn`), and a study over seeds (`blimp learn --seeds`).
//! * [`paper`]: the paper's Fig. 2-6 from independent seeded runs in
//!   parallel, with [`stats`] (confidence intervals, Welch's test) and the
//!   [`report`]; one function per figure in [`figures`], each returning the
//!   typed rows and summary of [`results`].
//! * [`beyond`]: what the paper does not have: time to parity with
//!   PD^2-T_2 per learner, and the default learner on variant blimps.
//! * [`outputs`]: the files a learning flight leaves behind (trace, policy).
//! * [`progress`]: progress bars as observers of the flight loop.
//! * [`shard`]: an experiment's runs cut into slices over processes or
//!   machines (`--shard K/N`) and merged back.
//! * [`bench`]: what one decision and one refit cost at a given GP size.
//! * [`order`]: percentiles and medians.
//!
//! ```
//! use blimp_experiments::order::{median, percentile};
//!
//! assert_eq!(median(&[3.0, 1.0, 2.0, 10.0]), 2.5);
//! assert_eq!(percentile(&[1.0, 2.0, 3.0], 1.0), 3.0);
//! ```
#![deny(missing_docs)]

pub mod bench;
pub mod beyond;
pub mod faults;
pub mod figures;
pub mod learn_run;
pub mod order;
pub mod outputs;
pub mod paper;
pub mod progress;
pub mod report;
pub mod results;
pub mod shard;
pub mod stats;
