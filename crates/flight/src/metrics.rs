//! How well a flight held its altitude: the figures of `blimp eval`.

use serde::{Deserialize, Serialize};

use crate::stats::rms;
use crate::{FlightObserver, ObserverError, TickRecord};

/// When the "settled" part of a flight begins, seconds (`rms_error_settled_m`).
pub const SETTLED_AFTER_S: f64 = 60.0;
/// Half-width of the band a settled blimp stays in, metres.
pub const SETTLING_BAND_M: f64 = 0.1;
/// How long a blimp must stay in the band, up to the end of the flight, to
/// count as settled, seconds: one that entered it in the last seconds of a
/// hold has not shown that it stays (the hold figure read "settling 180 s"
/// for a 180 s hold that never settled). 30 s is also the window `experiment
/// adapt` scores recovery over.
pub const SETTLING_DWELL_S: f64 = 30.0;

/// One scored flight.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ScoredFlight {
    /// Seed of the disturbances.
    pub seed: u64,
    /// Start height, metres.
    pub start_m: f64,
    /// The figures.
    pub summary: HoldSummary,
}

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
    #[serde(with = "blimp_core::nan_as_null")]
    pub rms_error_m: f64,
    /// The same after the first 60 s, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub rms_error_settled_m: f64,
    /// First time after which the blimp stays within +-0.1 m of the target
    /// to the end of the flight, seconds; `None` if it is outside at the
    /// end or has been inside for less than [`SETTLING_DWELL_S`].
    pub settling_time_s: Option<f64>,
    /// Largest excursion past the target on the far side from the start, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub overshoot_m: f64,
    /// Collisions with floor or ceiling.
    pub collisions: u32,
    /// Mean |command|.
    #[serde(with = "blimp_core::nan_as_null")]
    pub mean_abs_action: f64,
}

impl HoldSummary {
    /// The figures of a hold that was not flown (the run was stopped
    /// first): every RMS and mean not a number (null in JSON), no contact.
    pub fn not_flown() -> HoldSummary {
        HoldSummary {
            rms_error_m: f64::NAN,
            rms_error_settled_m: f64::NAN,
            settling_time_s: None,
            overshoot_m: f64::NAN,
            collisions: 0,
            mean_abs_action: f64::NAN,
        }
    }
}

impl HoldMetrics {
    /// The figures so far.
    pub fn summary(&self) -> HoldSummary {
        HoldSummary {
            rms_error_m: rms(self.sum_sq, self.ticks),
            rms_error_settled_m: rms(self.settled_sum_sq, self.settled_ticks),
            settling_time_s: {
                let since = self.last_outside_s.unwrap_or(0.0);
                (self.ticks > 0 && self.last_t_s - since >= SETTLING_DWELL_S).then_some(since)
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
    #[serde(with = "blimp_core::nan_as_null")]
    pub mean_abs_action: f64,
    /// Largest excursion past the target, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub overshoot_m: f64,
    /// RMS of true `h - h*`, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub rms_error_m: f64,
    /// The same after the first 60 s, metres.
    #[serde(with = "blimp_core::nan_as_null")]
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
    #[serde(with = "blimp_core::nan_as_null")]
    pub mean_abs_action: f64,
    /// Mean overshoot, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub overshoot_m: f64,
    /// Mean RMS error, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub rms_error_m: f64,
    /// Mean settled RMS error, metres.
    #[serde(with = "blimp_core::nan_as_null")]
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
        flights: &[ScoredFlight],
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

impl std::fmt::Display for EvalReport {
    /// The report for a person: the means, then a line per flight.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let m = &self.mean;
        let n = self.per_seed.len();
        let settling = |s: Option<f64>| s.map_or("never".to_string(), |s| format!("{s:.1} s"));
        // The settled error needs more than 60 s of flight.
        let metres = |x: f64| {
            if x.is_finite() {
                format!("{x:.3} m")
            } else {
                "none".to_string()
            }
        };
        let mut text = format!(
            "{} over {n} flight(s) of {:.0} s from {} m to {} m:\n  RMS error {:.3} m, {} after the first 60 s; settled in {}/{n} (mean {}); overshoot {:.3} m; {:.1} collisions per flight; mean |action| {:.2}\n",
            self.controller,
            self.seconds,
            self.start_m,
            self.target_m,
            m.rms_error_m,
            metres(m.rms_error_settled_m),
            m.settled_flights,
            settling(m.settling_time_s),
            m.overshoot_m,
            m.collisions,
            m.mean_abs_action,
        );
        for s in &self.per_seed {
            text += &format!(
                "  seed {}: RMS {:.3} m (after 60 s: {}), settling {}, overshoot {:.3} m, {} collisions\n",
                s.seed,
                s.rms_error_m,
                metres(s.rms_error_settled_m),
                settling(s.settling_time_s),
                s.overshoot_m,
                s.collisions
            );
        }
        f.write_str(&text)
    }
}

#[cfg(test)]
mod tests {
    use blimp_core::{StateEstimate, TrueState};

    use super::*;

    /// Score a flight of 0.1 s ticks whose height is `height(t)`.
    fn score(seconds: f64, height: impl Fn(f64) -> f64) -> HoldSummary {
        let mut metrics = HoldMetrics::default();
        let ticks = (seconds / 0.1).round() as u64;
        for k in 1..=ticks {
            let t_s = k as f64 * 0.1;
            let record = TickRecord {
                tick: k,
                t_s,
                truth: Some(TrueState {
                    t_s,
                    height_m: height(t_s),
                    velocity_mps: 0.0,
                    collisions: 0,
                }),
                readings: Vec::new(),
                estimate: StateEstimate {
                    t_s,
                    height_m: height(t_s),
                    velocity_mps: 0.0,
                    initialised: true,
                    reading_age_s: 0.0,
                },
                command: 0.0,
                target_m: 2.0,
                health: None,
            };
            metrics.observe(&record).expect("a true state");
        }
        metrics.summary()
    }

    #[test]
    fn settling_is_the_last_exit_from_the_band_when_the_blimp_stays_in() {
        // Rises to the target by 20 s, then holds it.
        let s = score(180.0, |t| if t < 20.0 { 0.5 + 0.075 * t } else { 2.0 });
        let settled = s.settling_time_s.expect("settled");
        assert!((settled - 18.6).abs() < 0.11, "{settled}");
    }

    #[test]
    fn a_blimp_that_enters_the_band_just_before_the_end_has_not_settled() {
        // Outside until 175 s of a 180 s hold: the figure once read
        // "settling 180 s" for such a hold.
        let s = score(180.0, |t| if t < 175.0 { 1.5 } else { 2.0 });
        assert_eq!(s.settling_time_s, None);
        // Outside at the very end.
        let s = score(180.0, |t| if t < 179.95 { 2.0 } else { 1.5 });
        assert_eq!(s.settling_time_s, None);
        // In the band for a little more than the dwell: settled.
        let s = score(180.0, |t| if t < 145.0 { 1.5 } else { 2.0 });
        assert!(
            s.settling_time_s.is_some_and(|t| (t - 145.0).abs() < 0.11),
            "{s:?}"
        );
    }

    #[test]
    fn a_flight_shorter_than_the_dwell_never_counts_as_settled() {
        assert_eq!(score(20.0, |_| 2.0).settling_time_s, None);
        assert_eq!(score(40.0, |_| 2.0).settling_time_s, Some(0.0));
    }
}
