//! The state the controller sees: the filter's estimate, never the true state.

use serde::{Deserialize, Serialize};

/// Height and vertical velocity as estimated from the range readings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StateEstimate {
    /// Time of the estimate, seconds since the environment was reset.
    pub t_s: f64,
    /// Estimated height of the range sensor above the floor, metres.
    pub height_m: f64,
    /// Estimated vertical velocity, metres per second, positive upward.
    pub velocity_mps: f64,
    /// Whether the filter has seen enough readings to be trusted.
    pub initialised: bool,
    /// Seconds since the last reading the filter fused (0 at a fresh one;
    /// it grows through a dropout, a stuck sensor or a burst of spikes):
    /// how far the estimate is a prediction rather than a measurement.
    #[serde(default)]
    pub reading_age_s: f64,
}

impl StateEstimate {
    /// Distance to the target altitude, `d = h - h*` (paper, Sec. V), metres.
    pub fn offset_m(&self, target_m: f64) -> f64 {
        self.height_m - target_m
    }
}
