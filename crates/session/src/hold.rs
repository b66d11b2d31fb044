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

/// The limit controller's hold ([`blimp_baseline::mpc`]) from the same
/// start on the same seed: the best hold known on these disturbances, so
/// that a ratio to PD^2-T_2 shows how far below 1.0 it can go.
pub fn limit_hold(
    config: &Config,
    protocol: HoldProtocol,
    seed: u64,
) -> Result<HoldSummary, SessionError> {
    let HoldProtocol { seconds, start_m } = protocol;
    let hold_config = starting_at(config, start_m)?;
    let mut controller = crate::controllers::limit_controller(config);
    Ok(hold(
        &hold_config,
        &mut controller,
        seconds,
        seed,
        HoldWatch::default(),
        "limit",
    )?
    .0)
}

/// The oscillation left in a hold once it has settled: what tells a limit
/// cycle (a policy that keeps overshooting both ways at one period) from
/// the broadband wander gusts cause.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Oscillation {
    /// Amplitude of the settled error's dominant sinusoid, metres: the
    /// largest of its Fourier amplitudes at periods from 1 s to half the
    /// settled time.
    pub amplitude_m: f64,
    /// Its period, seconds.
    pub period_s: f64,
}

impl Oscillation {
    /// Dominant amplitude above which a settled hold is a limit cycle,
    /// metres: 0.05 m, the threshold the long-horizon targets name, more
    /// than four times the settled RMS of PD^2-T_2's hold on the default
    /// blimp (0.011 m, BENCHMARKS.md).
    pub const LIMIT_CYCLE_M: f64 = 0.05;

    /// Shortest period looked at, seconds: the rotors' lag and the 0.5 s
    /// control period make anything faster than 1 s sensor noise, not a
    /// cycle of the policy.
    const SHORTEST_PERIOD_S: f64 = 1.0;

    /// The settled part of `log` (after `after_s`): its error from
    /// `target_m`, ticks evenly spaced. `None` if fewer than four ticks
    /// there know the true height.
    pub fn of(log: &TruthLog, target_m: f64, after_s: f64) -> Option<Oscillation> {
        let settled: Vec<(f64, f64)> = log
            .ticks
            .iter()
            .filter(|t| t.t_s > after_s)
            .filter_map(|t| t.truth.map(|x| (t.t_s, x.height_m - target_m)))
            .collect();
        let (first, last) = (settled.first()?.0, settled.last()?.0);
        let tick_s = (last - first) / (settled.len().saturating_sub(1)).max(1) as f64;
        let errors: Vec<f64> = settled.iter().map(|(_, e)| *e).collect();
        Oscillation::of_errors(&errors, tick_s)
    }

    /// The dominant oscillation of errors sampled every `tick_s` seconds
    /// (`None` for fewer than four, or a step that is not a positive
    /// time). Amplitudes are evaluated at half the DFT's frequency spacing,
    /// so a sinusoid between two of its bins loses at most 10% of its
    /// amplitude, from two periods in the window up to 1 Hz. Written by
    /// hand: a direct sum over that band costs about 0.3 ms for a 120 s
    /// settled hold, and the band, not the whole spectrum, is what is needed.
    pub fn of_errors(errors: &[f64], tick_s: f64) -> Option<Oscillation> {
        let n = errors.len();
        if n < 4 || !(tick_s.is_finite() && tick_s > 0.0) {
            return None;
        }
        let mean = errors.iter().sum::<f64>() / n as f64;
        let window_s = n as f64 * tick_s;
        let mut best = Oscillation {
            amplitude_m: 0.0,
            period_s: f64::NAN,
        };
        // Frequencies j / (2 window): two periods in the window (j = 4) up
        // to one per shortest period.
        let highest = (2.0 * window_s / Oscillation::SHORTEST_PERIOD_S).floor() as usize;
        for j in 4..=highest.max(4) {
            let omega = std::f64::consts::TAU * j as f64 / (2.0 * window_s);
            let (mut re, mut im) = (0.0, 0.0);
            for (k, e) in errors.iter().enumerate() {
                let phase = omega * k as f64 * tick_s;
                re += (e - mean) * phase.cos();
                im -= (e - mean) * phase.sin();
            }
            let amplitude = 2.0 * (re * re + im * im).sqrt() / n as f64;
            if amplitude > best.amplitude_m {
                best = Oscillation {
                    amplitude_m: amplitude,
                    period_s: std::f64::consts::TAU / omega,
                };
            }
        }
        Some(best)
    }

    /// Whether it is a limit cycle: a dominant amplitude above
    /// [`Oscillation::LIMIT_CYCLE_M`].
    pub fn is_limit_cycle(&self) -> bool {
        self.amplitude_m > Oscillation::LIMIT_CYCLE_M
    }
}

#[cfg(test)]
mod tests {
    use super::Oscillation;

    /// 120 s of errors every 0.1 s, the settled part of a 180 s hold.
    fn settled(f: &dyn Fn(f64) -> f64) -> Option<Oscillation> {
        let errors: Vec<f64> = (0..1200).map(|k| f(f64::from(k) * 0.1)).collect();
        Oscillation::of_errors(&errors, 0.1)
    }

    #[test]
    fn a_cycle_is_told_from_an_offset_a_drift_and_small_gusts() {
        // +-0.2 m every 8 s (and every 7.3 s, between two frequencies
        // looked at): the limit cycle of an unlearning seed.
        for period_s in [8.0, 7.3] {
            let cycle = settled(&|t| 0.3 + 0.2 * (t * std::f64::consts::TAU / period_s).sin())
                .expect("errors");
            assert!((cycle.amplitude_m - 0.2).abs() < 0.02, "{cycle:?}");
            assert!((cycle.period_s - period_s).abs() < 0.3, "{cycle:?}");
            assert!(cycle.is_limit_cycle());
        }
        // A steady offset, one decaying back, and a 1 cm wobble: no cycle.
        let offset = settled(&|_| 0.3).expect("errors");
        assert!(
            offset.amplitude_m < 1e-9 && !offset.is_limit_cycle(),
            "{offset:?}"
        );
        let drift = settled(&|t| 0.3 * (-t / 10.0).exp()).expect("errors");
        assert!(!drift.is_limit_cycle(), "{drift:?}");
        let wobble = settled(&|t| 0.01 * (t * 3.0).sin()).expect("errors");
        assert!((wobble.amplitude_m - 0.01).abs() < 0.002, "{wobble:?}");
        assert!(!wobble.is_limit_cycle());
        assert_eq!(Oscillation::of_errors(&[0.1, 0.2], 0.1), None);
        assert_eq!(Oscillation::of_errors(&[0.0; 100], 0.0), None);
    }
}
