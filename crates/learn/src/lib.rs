//! # blimp-learn: returns, safety and model-free Monte Carlo control
//!
//! * [`returns`]: the paper's episodes from a sliding window (Sec. V, eq. 7-8):
//!   each state-action pair's return is `sum_{i=0..p} gamma^i r_{t+i}` with
//!   `r = -|d|` and `p` the smallest length with `gamma^p < theta`. Shared by
//!   every Monte Carlo learner.
//! * [`safety`]: the paper's rule `d * a < 0` whenever `|d| > 1.5 m`, with
//!   an optional look-ahead that brakes in time.
//! * [`mc`]: epsilon-greedy on-policy Monte Carlo control over any
//!   [`mc::QFunction`], the learner the flight loop drives.
//! * [`gp_q`]: the paper's Q-function, a Gaussian process (Sec. IV-B),
//!   optionally with the previous command as an input and over a
//!   least-squares trend in `(d, v, a)`, and its `model.json` form.
//! * [`tabular`]: standard Monte Carlo control on a grid (Sec. VI-A).
//! * [`in_force`]: the previous command a Q-function sees, the mean over the
//!   last control period when the frozen policy decides more often.
//! * [`target_trim`]: integral action around the greedy policy, the target
//!   it is asked to hold moved by the offset it leaves.
//!
//! The DP "base-line policy" and the policy-error metric live in
//! `blimp-baseline`: they need the plant, and this crate must not.
//!
//! ```
//! use blimp_learn::returns::{ReturnWindow, Transition};
//!
//! let mut window = ReturnWindow::new(0.5, 0.3)?; // p = 2 (0.5^2 = 0.25 < 0.3)
//! assert_eq!(window.horizon(), 2);
//! let mut done = vec![];
//! for (t, d) in [1.0, 0.5, 0.25, 0.0].into_iter().enumerate() {
//!     done.extend(window.push(Transition { state: [d, 0.0], action: 0.1, previous_action: 0.1, offset_m: d, t_s: t as f64, random: false }));
//! }
//! // The first return: -(1.0 + 0.5 * 0.5 + 0.25 * 0.25).
//! assert_eq!(done[0].value, -1.3125);
//! # Ok::<(), blimp_learn::LearnConfigError>(())
//! ```
#![deny(missing_docs)]

pub mod champion;
pub mod config;
pub mod files;
pub mod gp_q;
pub mod in_force;
pub mod mc;
pub mod returns;
pub mod safety;
pub mod tabular;
pub mod target_trim;

pub use config::{LearnConfig, LearnConfigError};
