//! Error statistics of a flight: how good were the readings and the estimates.

use serde::{Deserialize, Serialize};

use crate::{FlightObserver, ObserverError, TickRecord};
use blimp_estimate::ReadingOutcome;

/// Accumulates squared errors against the true state while the flight runs.
#[derive(Debug, Clone, Default)]
pub struct ErrorStats {
    reading_sq_m2: f64,
    readings: u64,
    missing_readings: u64,
    est_height_sq_m2: f64,
    est_velocity_sq_m2s2: f64,
    estimates: u64,
    rejected: u64,
    collisions: u32,
    ticks: u64,
}

/// The figures of a flight, as written to `summary.json`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ErrorSummary {
    /// RMS of reading minus true height over the readings that arrived, metres.
    pub reading_rmse_m: f64,
    /// RMS of estimated minus true height, metres.
    pub est_height_rmse_m: f64,
    /// RMS of estimated minus true velocity, m/s.
    pub est_velocity_rmse_mps: f64,
    /// Readings the filter rejected (spikes and invalid values).
    pub rejected_readings: u64,
    /// Ticks without a reading (missing echoes).
    pub missing_readings: u64,
    /// Collisions with floor or ceiling after lift-off.
    pub collisions: u32,
}

/// Root of the mean of `n` squares summing to `sum_sq`; NaN for none.
pub(crate) fn rms(sum_sq: f64, n: u64) -> f64 {
    if n == 0 {
        f64::NAN
    } else {
        (sum_sq / n as f64).sqrt()
    }
}

impl ErrorStats {
    /// The figures so far.
    pub fn summary(&self) -> ErrorSummary {
        ErrorSummary {
            reading_rmse_m: rms(self.reading_sq_m2, self.readings),
            est_height_rmse_m: rms(self.est_height_sq_m2, self.estimates),
            est_velocity_rmse_mps: rms(self.est_velocity_sq_m2s2, self.estimates),
            rejected_readings: self.rejected,
            missing_readings: self.missing_readings,
            collisions: self.collisions,
        }
    }
}

impl FlightObserver for ErrorStats {
    fn observe(&mut self, record: &TickRecord) -> Result<(), ObserverError> {
        self.ticks += 1;
        match record.reading_outcome() {
            Some(ReadingOutcome::Gated | ReadingOutcome::Invalid | ReadingOutcome::Repeated) => {
                self.rejected += 1
            }
            Some(ReadingOutcome::Missing) | None => self.missing_readings += 1,
            _ => {}
        }
        let Some(truth) = record.truth else {
            return Ok(());
        };
        self.collisions = truth.collisions;
        if let Some(z) = record.reading().and_then(|r| r.range_m) {
            self.reading_sq_m2 += (z - truth.height_m).powi(2);
            self.readings += 1;
        }
        if record.estimate.initialised {
            self.est_height_sq_m2 += (record.estimate.height_m - truth.height_m).powi(2);
            self.est_velocity_sq_m2s2 +=
                (record.estimate.velocity_mps - truth.velocity_mps).powi(2);
            self.estimates += 1;
        }
        Ok(())
    }
}
