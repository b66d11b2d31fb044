//! The hold: the frozen learned policy and PD^2-T_2 flown for the same time
//! from the same start on the same disturbances (the paper's Fig. 6, and the
//! score of every `blimp learn`).

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::Arc;

use blimp_baseline::{DpController, DpPolicy};
use blimp_control::{Pd2T2, Pd2T2Gains};
use blimp_core::Controller;
use blimp_flight::metrics::HoldSummary;
use blimp_flight::{FlightObserver, ObserverError, TickRecord};

use crate::config::Config;
use crate::controllers::thrust_model;
use crate::observers::TruthLog;
use crate::tuning::fly_scored;
use crate::SessionError;

/// How a hold is flown: for how long, from which height. The target and the
/// disturbances are the run's own (its configuration and seed).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HoldProtocol {
    /// Length of the hold, seconds.
    pub seconds: f64,
    /// Height the hold starts from, metres.
    pub start_m: f64,
}

impl HoldProtocol {
    /// The hold every learning run is scored by: 180 s (the paper's Fig. 6
    /// shows "a time period of three minutes", Sec. VI-C) from 0.5 m, near
    /// the floor as Fig. 6 starts, to the target.
    pub const PAPER: HoldProtocol = HoldProtocol {
        seconds: 180.0,
        start_m: 0.5,
    };
}

impl Default for HoldProtocol {
    fn default() -> HoldProtocol {
        HoldProtocol::PAPER
    }
}

/// The frozen policy's hold and PD^2-T_2's, from the same start on the same seed.
#[derive(Debug, Clone)]
pub struct Holds {
    /// The learned policy's figures.
    pub learned: HoldSummary,
    /// Every tick of its hold.
    pub learned_log: TruthLog,
    /// PD^2-T_2's figures.
    pub pd2t2: HoldSummary,
    /// Every tick of PD^2-T_2's hold.
    pub pd2t2_log: TruthLog,
}

impl Holds {
    /// RMS error of the learned hold over PD^2-T_2's.
    pub fn ratio(&self) -> f64 {
        self.learned.rms_error_m / self.pd2t2.rms_error_m
    }
}

/// Fly `learner` (freeze it first) and PD^2-T_2 by `protocol` on `seed`.
pub fn hold_against_pd2t2(
    config: &Config,
    learner: &mut dyn Controller,
    protocol: HoldProtocol,
    seed: u64,
) -> Result<Holds, SessionError> {
    hold_against_pd2t2_until(config, learner, protocol, seed, HoldWatch::default())
}

/// Told how the holds after learning go, for a progress bar: they fly
/// one after the other, each from switch-on.
pub trait HoldProgress: Send + Sync + std::fmt::Debug {
    /// The hold of `which` ("learned", "PD^2-T_2", "DP") has flown `t_s` of
    /// its `seconds`.
    fn holding(&self, which: &'static str, t_s: f64, seconds: f64);
}

/// What watches a hold: a flag that ends it (Ctrl-C; the caller then
/// writes what it learned) and a progress display, each if any.
#[derive(Debug, Clone, Copy, Default)]
pub struct HoldWatch<'a> {
    /// Set to end the hold with an error at its next tick.
    pub stop: Option<&'a AtomicBool>,
    /// Told of every second flown.
    pub progress: Option<&'a dyn HoldProgress>,
}

/// [`hold_against_pd2t2`], watched by `watch` (ended at the first tick
/// after its flag is set, its progress told).
pub fn hold_against_pd2t2_until(
    config: &Config,
    learner: &mut dyn Controller,
    protocol: HoldProtocol,
    seed: u64,
    watch: HoldWatch<'_>,
) -> Result<Holds, SessionError> {
    let HoldProtocol { seconds, start_m } = protocol;
    let hold_config = starting_at(config, start_m)?;
    let (learned, learned_log) = hold(&hold_config, learner, seconds, seed, watch, "learned")?;
    let (pd2t2, pd2t2_log) = hold(
        &hold_config,
        &mut pd2t2_of(config, config.pd2t2),
        seconds,
        seed,
        watch,
        "PD^2-T_2",
    )?;
    Ok(Holds {
        learned,
        learned_log,
        pd2t2,
        pd2t2_log,
    })
}

/// PD^2-T_2 with `gains` on the configured motors, at the sensor's rate.
fn pd2t2_of(config: &Config, gains: Pd2T2Gains) -> Pd2T2 {
    Pd2T2::new(gains, thrust_model(config), 1.0 / config.sim.sensor.rate_hz)
}

/// PD^2-T_2 with other `gains` than the configured ones (re-tuned for a
/// variant blimp, say) on the hold of [`hold_against_pd2t2`]: same start,
/// same seed, same disturbances.
pub fn pd2t2_hold(
    config: &Config,
    gains: Pd2T2Gains,
    protocol: HoldProtocol,
    seed: u64,
) -> Result<HoldSummary, SessionError> {
    let HoldProtocol { seconds, start_m } = protocol;
    let hold_config = starting_at(config, start_m)?;
    Ok(hold(
        &hold_config,
        &mut pd2t2_of(config, gains),
        seconds,
        seed,
        HoldWatch::default(),
        "PD^2-T_2",
    )?
    .0)
}

/// `config` with the simulator starting at `start_m` metres, checked.
fn starting_at(config: &Config, start_m: f64) -> Result<Config, SessionError> {
    let mut hold_config = config.clone();
    hold_config.sim.start_height_m = start_m;
    hold_config.validate("--hold-start")?;
    Ok(hold_config)
}

/// Watches one hold: ends it with an error at the first tick after the
/// flag is set, and tells its progress once a flight second.
struct Watching<'a> {
    watch: HoldWatch<'a>,
    which: &'static str,
    seconds: f64,
    told_s: f64,
}

impl FlightObserver for Watching<'_> {
    fn observe(&mut self, record: &TickRecord) -> Result<(), ObserverError> {
        if self.watch.stop.is_some_and(|s| s.load(Ordering::Relaxed)) {
            return Err(ObserverError::new("stop", "stopped while holding"));
        }
        if let Some(progress) = self.watch.progress {
            if record.t_s >= self.told_s + 1.0 || record.t_s + 1e-9 >= self.seconds {
                self.told_s = record.t_s;
                progress.holding(self.which, record.t_s, self.seconds);
            }
        }
        Ok(())
    }
}

fn hold(
    config: &Config,
    controller: &mut dyn Controller,
    seconds: f64,
    seed: u64,
    watch: HoldWatch<'_>,
    which: &'static str,
) -> Result<(HoldSummary, TruthLog), SessionError> {
    let mut log = TruthLog::default();
    let mut watching = Watching {
        watch,
        which,
        seconds,
        told_s: f64::NEG_INFINITY,
    };
    let summary = fly_scored(
        config,
        controller,
        seconds,
        seed,
        &mut [&mut log, &mut watching],
    )?;
    Ok((summary, log))
}

/// The DP policy's hold from the same start on the same seed: the best any
/// policy at the learner's control period can do on these disturbances, so
/// that the learner's quality shows apart from the period's limit.
pub fn dp_hold(
    config: &Config,
    dp: &Arc<DpPolicy>,
    protocol: HoldProtocol,
    seed: u64,
) -> Result<HoldSummary, SessionError> {
    dp_hold_until(config, dp, protocol, seed, HoldWatch::default())
}

/// [`dp_hold`], watched by `watch`.
pub fn dp_hold_until(
    config: &Config,
    dp: &Arc<DpPolicy>,
    protocol: HoldProtocol,
    seed: u64,
    watch: HoldWatch<'_>,
) -> Result<HoldSummary, SessionError> {
    let HoldProtocol { seconds, start_m } = protocol;
    let hold_config = starting_at(config, start_m)?;
    let mut controller = DpController::new(Arc::clone(dp));
    Ok(hold(&hold_config, &mut controller, seconds, seed, watch, "DP")?.0)
}

/// The oscillation left in a hold once it has settled: what tells a limit
/// cycle (a policy that keeps overshooting both ways) from gusts.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Oscillation {
    /// Amplitude of the settled error about its mean, metres: sqrt(2) times
    /// its RMS, a sinusoid's amplitude.
    pub amplitude_m: f64,
    /// Times the settled error crosses its mean.
    pub crossings: usize,
}

impl Oscillation {
    /// Amplitude above which a settled hold's oscillation is a limit
    /// cycle, metres: 0.05 m, four times the settled RMS of PD^2-T_2's
    /// hold on the default blimp (0.011 m, BENCHMARKS.md) times sqrt(2).
    pub const LIMIT_CYCLE_M: f64 = 0.05;

    /// Fewest mean crossings of a limit cycle: three periods. An offset
    /// that drifts back once is not one.
    pub const LIMIT_CYCLE_CROSSINGS: usize = 6;

    /// The settled part of `log` (after `after_s`): its error from
    /// `target_m` about its mean. `None` if no tick there knows the true
    /// height.
    pub fn of(log: &TruthLog, target_m: f64, after_s: f64) -> Option<Oscillation> {
        let errors: Vec<f64> = log
            .ticks
            .iter()
            .filter(|t| t.t_s > after_s)
            .filter_map(|t| t.truth.map(|x| x.height_m - target_m))
            .collect();
        Oscillation::of_errors(&errors)
    }

    /// The oscillation of a series of errors about their mean (`None` for
    /// none).
    pub fn of_errors(errors: &[f64]) -> Option<Oscillation> {
        if errors.is_empty() {
            return None;
        }
        let mean = errors.iter().sum::<f64>() / errors.len() as f64;
        let rms =
            (errors.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / errors.len() as f64).sqrt();
        let crossings = errors
            .windows(2)
            .filter(|w| (w[0] - mean).signum() != (w[1] - mean).signum())
            .count();
        Some(Oscillation {
            amplitude_m: std::f64::consts::SQRT_2 * rms,
            crossings,
        })
    }

    /// Whether it is a limit cycle: above [`Oscillation::LIMIT_CYCLE_M`]
    /// with at least [`Oscillation::LIMIT_CYCLE_CROSSINGS`] crossings.
    pub fn is_limit_cycle(&self) -> bool {
        self.amplitude_m > Oscillation::LIMIT_CYCLE_M
            && self.crossings >= Oscillation::LIMIT_CYCLE_CROSSINGS
    }
}

#[cfg(test)]
mod tests {
    use super::Oscillation;

    #[test]
    fn a_cycle_is_told_from_an_offset_and_from_small_gusts() {
        let series = |f: &dyn Fn(f64) -> f64| -> Vec<f64> {
            (0..1200).map(|k| f(f64::from(k) * 0.1)).collect()
        };
        // +-0.2 m every 8 s: the limit cycle of an unlearning seed.
        let cycle =
            Oscillation::of_errors(&series(&|t| 0.2 * (t * std::f64::consts::TAU / 8.0).sin()))
                .expect("errors");
        assert!((cycle.amplitude_m - 0.2).abs() < 0.01, "{cycle:?}");
        assert!(cycle.is_limit_cycle());
        // A steady offset of 0.3 m, and one drifting back once: no cycle.
        let offset = Oscillation::of_errors(&series(&|_| 0.3)).expect("errors");
        assert!(offset.amplitude_m < 1e-12 && !offset.is_limit_cycle());
        let drift = Oscillation::of_errors(&series(&|t| 0.3 * (-t / 20.0).exp())).expect("errors");
        assert!(
            drift.crossings < Oscillation::LIMIT_CYCLE_CROSSINGS,
            "{drift:?}"
        );
        assert!(!drift.is_limit_cycle());
        // A settled hold's wobble of 1 cm: no cycle, however often it crosses.
        let wobble = Oscillation::of_errors(&series(&|t| 0.01 * (t * 3.0).sin())).expect("errors");
        assert!(wobble.crossings > 50 && !wobble.is_limit_cycle());
        assert_eq!(Oscillation::of_errors(&[]), None);
    }
}
