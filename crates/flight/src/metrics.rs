//! How well a flight held its altitude: the figures of `blimp eval`.

use serde::{Deserialize, Serialize};

use crate::stats::rms;
use crate::{FlightObserver, ObserverError, TickRecord};

/// When the "settled" part of a flight begins, seconds (`rms_error_settled_m`).
pub const SETTLED_AFTER_S: f64 = 60.0;
/// Half-width of the band a settled blimp stays in, metres.
pub const SETTLING_BAND_M: f64 = 0.1;

/// Accumulates hold figures from the true state.
#[derive(Debug, Clone, Default)]
pub struct HoldMetrics {
    sum_sq: f64,
    ticks: u64,
    settled_sum_sq: f64,
    settled_ticks: u64,
    last_outside_s: Option<f64>,
    last_t_s: f64,
    start_offset_m: Option<f64>,
    overshoot_m: f64,
    abs_action: f64,
    collisions: u32,
}

/// The figures, as in `blimp eval`'s JSON.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HoldSummary {
    /// RMS of true `h - h*` over the whole flight, metres.
    pub rms_error_m: f64,
    /// The same after the first 60 s, metres.
    pub rms_error_settled_m: f64,
    /// First time after which the blimp stays within +-0.1 m of the target,
    /// seconds; `None` if it is outside at the end.
    pub settling_time_s: Option<f64>,
    /// Largest excursion past the target on the far side from the start, metres.
    pub overshoot_m: f64,
    /// Collisions with floor or ceiling.
    pub collisions: u32,
    /// Mean |command|.
    pub mean_abs_action: f64,
}

impl HoldMetrics {
    /// The figures so far.
    pub fn summary(&self) -> HoldSummary {
        HoldSummary {
            rms_error_m: rms(self.sum_sq, self.ticks),
            rms_error_settled_m: rms(self.settled_sum_sq, self.settled_ticks),
            settling_time_s: match self.last_outside_s {
                None => Some(0.0),
                Some(t) if t < self.last_t_s => Some(t),
                Some(_) => None,
            },
            overshoot_m: self.overshoot_m,
            collisions: self.collisions,
            mean_abs_action: if self.ticks == 0 {
                f64::NAN
            } else {
                self.abs_action / self.ticks as f64
            },
        }
    }
}

impl FlightObserver for HoldMetrics {
    fn observe(&mut self, r: &TickRecord) -> Result<(), ObserverError> {
        let Some(truth) = r.truth else {
            return Err(ObserverError {
                observer: "hold metrics",
                reason: "the environment has no true state to score".into(),
            });
        };
        let offset = truth.height_m - r.target_m;
        let start = *self.start_offset_m.get_or_insert(offset);
        self.sum_sq += offset * offset;
        self.ticks += 1;
        if r.t_s > SETTLED_AFTER_S {
            self.settled_sum_sq += offset * offset;
            self.settled_ticks += 1;
        }
        if offset.abs() > SETTLING_BAND_M {
            self.last_outside_s = Some(r.t_s);
        }
        self.last_t_s = r.t_s;
        // Past the target on the side away from where the flight began.
        let past = if start < 0.0 { offset } else { -offset };
        self.overshoot_m = self.overshoot_m.max(past);
        self.abs_action += r.command.abs();
        self.collisions = truth.collisions;
        Ok(())
    }
}
