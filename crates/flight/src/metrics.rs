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
            return Err(ObserverError::new(
                "hold metrics",
                "the environment has no true state to score",
            ));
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

/// One scored flight in `blimp eval`'s report (fields in the order the
/// first releases printed them: alphabetical).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SeedHold {
    /// Collisions with floor or ceiling.
    pub collisions: u32,
    /// Mean |command|.
    pub mean_abs_action: f64,
    /// Largest excursion past the target, metres.
    pub overshoot_m: f64,
    /// RMS of true `h - h*`, metres.
    pub rms_error_m: f64,
    /// The same after the first 60 s, metres.
    pub rms_error_settled_m: f64,
    /// The seed of the disturbances.
    pub seed: u64,
    /// Settling time, seconds (`None`: never settled).
    pub settling_time_s: Option<f64>,
}

/// Means over the flights of a `blimp eval`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanHold {
    /// Mean collisions per flight.
    pub collisions: f64,
    /// Mean |command|.
    pub mean_abs_action: f64,
    /// Mean overshoot, metres.
    pub overshoot_m: f64,
    /// Mean RMS error, metres.
    pub rms_error_m: f64,
    /// Mean settled RMS error, metres.
    pub rms_error_settled_m: f64,
    /// Mean settling time of the flights that settled, seconds (`None`
    /// if none did).
    pub settling_time_s: Option<f64>,
    /// How many flights settled (into +-0.1 m and stayed).
    pub settled_flights: usize,
}

/// `blimp eval`'s report: one controller over seeds from one start.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct EvalReport {
    /// The controller as named on the command line.
    pub controller: String,
    /// Means over the flights.
    pub mean: MeanHold,
    /// Every flight.
    pub per_seed: Vec<SeedHold>,
    /// Seconds per flight.
    pub seconds: f64,
    /// Start height, metres.
    pub start_m: f64,
    /// Target altitude, metres.
    pub target_m: f64,
}

impl EvalReport {
    /// The report of `flights` (at least one) of `controller`.
    pub fn new(
        controller: String,
        flights: &[crate::tuning::ScoredFlight],
        seconds: f64,
        start_m: f64,
        target_m: f64,
    ) -> EvalReport {
        let n = flights.len() as f64;
        let settled: Vec<f64> = flights
            .iter()
            .filter_map(|x| x.summary.settling_time_s)
            .collect();
        let mean =
            |f: fn(&HoldSummary) -> f64| flights.iter().map(|x| f(&x.summary)).sum::<f64>() / n;
        EvalReport {
            controller,
            mean: MeanHold {
                collisions: mean(|s| f64::from(s.collisions)),
                mean_abs_action: mean(|s| s.mean_abs_action),
                overshoot_m: mean(|s| s.overshoot_m),
                rms_error_m: mean(|s| s.rms_error_m),
                rms_error_settled_m: mean(|s| s.rms_error_settled_m),
                settling_time_s: (!settled.is_empty())
                    .then(|| settled.iter().sum::<f64>() / settled.len() as f64),
                settled_flights: settled.len(),
            },
            per_seed: flights
                .iter()
                .map(|f| SeedHold {
                    collisions: f.summary.collisions,
                    mean_abs_action: f.summary.mean_abs_action,
                    overshoot_m: f.summary.overshoot_m,
                    rms_error_m: f.summary.rms_error_m,
                    rms_error_settled_m: f.summary.rms_error_settled_m,
                    seed: f.seed,
                    settling_time_s: f.summary.settling_time_s,
                })
                .collect(),
            seconds,
            start_m,
            target_m,
        }
    }
}
