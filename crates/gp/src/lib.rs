//! # blimp-gp: exact Gaussian-process regression for an online learner
//!
//! The learner represents its Q-function as a GP (paper, Sec. IV-B, eq. 4-6);
//! this crate is that GP and knows nothing about blimps. It is built for a
//! model that receives one sample a second and must answer 30-200 queries per
//! decision without waiting:
//!
//! * [`Kernel`]: the covariance behind a small trait; [`SquaredExponentialArd`] (eq. 5).
//! * [`Hyperparameters`], [`Tuning`]: hyperparameters as data; each fixed or
//!   fitted within bounds; a constant prior mean, fixed, set to the targets'
//!   mean or fitted; optionally [`SharedNoise`], observation noise that
//!   samples close in time share (overlapping Monte Carlo returns), with
//!   [`Gp::add_at`] / [`Gp::insert_at`] taking each sample's step.
//! * [`Gp`]: exact inference by Cholesky (faer), with O(N^2) online edits:
//!   [`Gp::add`] (extend the factor by a row), [`Gp::set_target`],
//!   [`Gp::remove`] (rank-one update); [`Gp::insert`] merges near samples
//!   (paper, Sec. VI-A) and keeps a budget.
//! * [`log_marginal_likelihood_with_gradient`] and [`Gp::fit`] /
//!   [`Snapshot::fit`] + [`Gp::adopt`]: maximum marginal likelihood by L-BFGS,
//!   runnable on another thread while the live model serves.
//! * [`GpState`]: serde form; the factor is rebuilt on load, so a loaded model
//!   predicts as the saved one did to rounding (1e-12), and every load of the
//!   same state predicts bit-identically.
//!
//! ```
//! use blimp_gp::{FitOptions, Gp, Hyperparameters, MeanTuning, SquaredExponentialArd, StoreOptions, Tuning};
//!
//! let kernel = SquaredExponentialArd::new(1.0, vec![1.0, 1.0]);
//! let hyper = Hyperparameters { kernel, noise_variance: 0.1, mean: 0.0, shared_noise: None };
//! let tuning = Tuning::all_fitted(&hyper.kernel, 1e-3, 1e3, 1e-6, MeanTuning::Fitted);
//! let mut gp = Gp::new(hyper, tuning, StoreOptions::default())?;
//! for i in 0..40 {
//!     let (a, b) = (i as f64 * 0.15, (i % 7) as f64 * 0.3);
//!     gp.insert(&[a, b], -(a - 3.0).abs() - 0.1 * b)?;
//! }
//! let report = gp.fit(&FitOptions::default())?;
//! assert!(report.lml_after >= report.lml_before);
//! let q = gp.predict_mean(&[3.0, 0.0])?;
//! assert!(q > -0.3 && q < 0.3, "{q}");
//! # Ok::<(), blimp_gp::GpError>(())
//! ```
#![deny(missing_docs)]

mod error;
mod factor;
mod fit;
mod kernel;
mod likelihood;
mod model;
mod nearest;
mod params;
mod samples;
mod shared_noise;
mod state;

pub use error::GpError;
pub use fit::{fit_hyperparameters, FitOptions, FitOutcome, FitReport, FitStatus, Snapshot};
pub use kernel::{Kernel, SquaredExponentialArd};
pub use likelihood::{
    log_marginal_likelihood, log_marginal_likelihood_with_gradient, LmlGradient, MeanMode,
};
pub use model::{Diagnostics, Gp, Insertion, Prediction};
pub use params::{Hyperparameters, MeanTuning, ParamTuning, StoreOptions, Tuning};
pub use shared_noise::SharedNoise;
pub use state::GpState;
