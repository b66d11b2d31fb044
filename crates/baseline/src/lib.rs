//! # blimp-baseline: the yardsticks that know the plant
//!
//! The learner in `blimp-learn` is model-free; this room is where the model
//! is allowed. It holds the paper's "base-line policy" (Sec. VI), optimal for
//! the simulator's noise-free dynamics, and the Fig. 2 metric that measures a
//! learned policy against it. Keeping it apart lets Cargo enforce that the
//! learner never sees `blimp-sim`: `cargo tree -p blimp-learn -e normal`.
//!
//! * [`dp`]: value iteration over `(d, v, a_prev)` on the simulator's plant,
//!   its on-disk cache, and the policy flown as a controller.
//! * [`mpc`]: model-predictive control on the true plant, the limit a
//!   hold ratio is shown against.
//! * [`policy_error`]: the sum of squared action differences to the DP over a
//!   fixed grid of 403 states, uniformly (the paper's) or weighted by the
//!   states a flight visited.
//!
//! ```
//! use blimp_baseline::policy_error::{policy_error_against, policy_error_grid};
//!
//! // A policy that matches the reference everywhere has no error.
//! let grid = policy_error_grid();
//! let reference: Vec<f64> = grid.iter().map(|[d, v]| -(d + 2.0 * v).clamp(-0.8, 0.8)).collect();
//! let error = policy_error_against(&reference, |d, v| -(d + 2.0 * v).clamp(-0.8, 0.8));
//! assert_eq!(grid.len(), 403);
//! assert_eq!(error, 0.0);
//! ```
#![deny(missing_docs)]

pub mod dp;
pub mod mpc;
pub mod policy_error;

pub use dp::{DpConfig, DpController, DpError, DpKey, DpPolicy};
pub use mpc::{MpcController, MpcSettings};
pub use policy_error::{
    dp_reference, grid_actions, nearest_grid_state, policy_error, policy_error_against,
    policy_error_grid, policy_error_of_actions, unvisited_policy_error, visited_policy_error,
    visits_on_grid, weighted_policy_error,
};
