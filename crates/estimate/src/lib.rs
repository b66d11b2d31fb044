//! # blimp-estimate: readings in, height and velocity out
//!
//! A Kalman filter that knows nothing about the blimp's dynamics (the paper's
//! learner must stay model-free): it assumes constant velocity disturbed by
//! white-noise acceleration of power spectral density `q` (Bar-Shalom, Li and
//! Kirubarajan, *Estimation with Applications to Tracking and Navigation*,
//! 2001, sec. 6.2.2), and a range sensor with noise `R = sigma^2 + res^2 / 12`
//! (Gaussian noise plus uniform quantisation error, Sheppard's correction).
//!
//! Robustness, each counted in [`FilterStats`]:
//! * a reading whose innovation exceeds `gate_sigma` standard deviations is a
//!   spike and is rejected (innovation gating);
//! * a missing echo gives a predict-only step;
//! * NaN, infinite and negative readings are rejected, and, once the hall is
//!   known ([`KalmanFilter::set_plausible_range`]), readings outside it;
//! * after `reinit_after_rejections` consecutive gated readings that agree
//!   with each other (within `reinit_max_speed_mps`) the filter concludes
//!   that it, not the sensor, is wrong and re-initialises at the reading (a
//!   real jump, say after a long dropout, is otherwise never accepted); a
//!   burst of scattered spikes never restarts it;
//! * an estimate that drifts out of the hall between readings is not
//!   trusted until a reading restarts the filter.
//!
//! ```
//! use blimp_core::RangeReading;
//! use blimp_estimate::{FilterConfig, KalmanFilter, ReadingOutcome};
//!
//! let mut filter = KalmanFilter::new(FilterConfig::default())?;
//! for k in 0..50 {
//!     let t_s = 0.1 * k as f64;
//!     let range_m = ((1.0 + 0.2 * t_s) * 100.0).round() / 100.0; // climbing at 0.2 m/s
//!     filter.process(&RangeReading { t_s, range_m: Some(range_m) });
//! }
//! let estimate = filter.estimate();
//! assert!((estimate.velocity_mps - 0.2).abs() < 0.05);
//! let spike = RangeReading { t_s: 5.0, range_m: Some(4.0) };
//! assert_eq!(filter.process(&spike), ReadingOutcome::Gated);
//! # Ok::<(), blimp_estimate::FilterConfigError>(())
//! ```
#![deny(missing_docs)]

mod kalman;

pub use kalman::{
    steady_state_gain, FilterConfig, FilterConfigError, FilterStats, KalmanFilter, ReadingOutcome,
};
