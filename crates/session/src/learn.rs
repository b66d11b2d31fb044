//! `blimp learn` as a library: switch the simulated blimp on, learn altitude
//! control online with GP Monte Carlo, freeze the policy, fly the hold with
//! it, with PD^2-T_2 and with the DP on the same disturbances, and write
//! every output.

use std::path::Path;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use blimp_baseline::DpPolicy;
use blimp_core::nan_as_null::shown;
use blimp_core::provenance::Header;
use blimp_flight::metrics::HoldSummary;
use blimp_flight::FlightObserver;
use blimp_learn::gp_q::{FitMode, FitRecord, ModelFile};
use blimp_learn::mc::QFunction;
use blimp_plot::Resolution;
use serde::{Deserialize, Serialize};

use crate::config::Config;
use crate::hold::{dp_hold_until, hold_against_pd2t2_until, HoldProtocol};
use crate::live_log::LiveLogs;
use crate::online::{learn_online_until, OnlineRun, Schedule};
use crate::order::percentile;
use crate::outputs::{
    draw_hold, draw_learning_altitude, epsilon_series, latency_by_samples, write_hold,
    write_policy, DrawnFlight, HyperparameterSummary, LatencyBand,
};
use crate::settings::{flight_seconds, in_range, SettingsError};

/// How often the learning curve (policy error vs DP) is recorded over the
/// first 300 s (the paper's run), seconds; after that every 300 s, and
/// after 3,000 s every 3,000 s (see [`curve_checkpoints`]).
pub const CURVE_EVERY_S: f64 = 30.0;

/// The times the learning curve of a run of `seconds` is recorded at: every
/// 30 s to 300 s, every 300 s to 3,000 s, then every 3,000 s, evenly on the
/// log-time axis the learning curves are read on. One point costs 403
/// greedy policies of the learned Q-function; at a fixed 30 s spacing the
/// curve was most of the CPU time of an hour's run.
pub fn curve_checkpoints(seconds: f64) -> Vec<f64> {
    let mut times = Vec::new();
    let mut t = 0.0;
    while t < seconds {
        times.push(t);
        t += if t < 300.0 {
            CURVE_EVERY_S
        } else if t < 3000.0 {
            10.0 * CURVE_EVERY_S
        } else {
            100.0 * CURVE_EVERY_S
        };
    }
    times
}

/// What a learning run is asked to do (checked by the caller: positive,
/// finite times; a start height the configuration accepts).
#[derive(Debug, Clone)]
pub struct LearnSettings {
    /// Simulated seconds of online learning.
    pub seconds: f64,
    /// The evaluation hold after learning (and its PD^2-T_2 and DP comparisons).
    pub hold: HoldProtocol,
    /// Resolution of the PNG figures (each is written as SVG too).
    pub resolution: Resolution,
    /// Set (by Ctrl-C or SIGTERM) to end the learning early: the run then
    /// writes what it learned, without the hold, marked interrupted.
    pub stop: Option<Arc<AtomicBool>>,
    /// Told how the holds after learning go (a progress bar), if anything is.
    pub hold_progress: Option<Arc<dyn crate::hold::HoldProgress>>,
}

/// `format` of a learning run's `summary.json`.
pub const LEARN_SUMMARY_FORMAT: &str = "blimp-rl learn summary";
/// Its version: 1 is the first with a format.
pub const LEARN_SUMMARY_VERSION: u32 = 1;

/// `summary.json` of one learning run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearnSummary {
    /// [`LEARN_SUMMARY_FORMAT`] version [`LEARN_SUMMARY_VERSION`], and the
    /// build that wrote it.
    #[serde(flatten)]
    pub header: Header,
    /// Target altitude, metres (`[flight] target_m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_m: Option<f64>,
    /// Seconds learned.
    pub seconds: f64,
    /// Seed of the disturbances and the exploration.
    pub seed: u64,
    /// Samples in the GP at the end.
    pub samples: usize,
    /// Returns handed to the GP.
    pub returns: u64,
    /// Floor or ceiling contacts while learning.
    pub collisions: u32,
    /// Seconds of the hold.
    pub hold_seconds: f64,
    /// Start height of the hold, metres.
    pub hold_start_m: f64,
    /// Seconds between the learned hold's decisions (`[learn]
    /// hold_decision_period_s`; absent in summaries from before it existed,
    /// whose holds decided once per control period).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub hold_decision_period_s: Option<f64>,
    /// Time constant of the integral action around the greedy policy,
    /// seconds (`[learn] target_trim_time_s`, 0 = none; absent in summaries
    /// from before it existed, which had none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub target_trim_time_s: Option<f64>,
    /// RMS error of the learned hold, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub hold_rms_error_m: f64,
    /// Contacts during the learned hold.
    pub hold_collisions: u32,
    /// RMS error of PD^2-T_2's hold, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub pd2t2_hold_rms_error_m: f64,
    /// The learned hold's RMS over PD^2-T_2's.
    #[serde(with = "blimp_core::nan_as_null")]
    pub hold_ratio_to_pd2t2: f64,
    /// RMS error of the learned hold after its first 60 s, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub hold_settled_rms_error_m: f64,
    /// The same for PD^2-T_2, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub pd2t2_hold_settled_rms_error_m: f64,
    /// RMS error of the DP policy's hold (same period, start, disturbances), metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub dp_hold_rms_error_m: f64,
    /// The learned hold's RMS over the DP's: the learner's quality apart
    /// from what the control period allows.
    #[serde(with = "blimp_core::nan_as_null")]
    pub hold_ratio_to_dp: f64,
    /// The learned hold's figures.
    pub hold: HoldSummary,
    /// PD^2-T_2's.
    pub pd2t2_hold: HoldSummary,
    /// The DP policy's.
    pub dp_hold: HoldSummary,
    /// Policy error vs DP at the end of learning (the paper's Fig. 2
    /// metric, uniform over its grid of states).
    #[serde(with = "blimp_core::nan_as_null")]
    pub policy_error_vs_dp: f64,
    /// The same, each grid state weighted by how often the flight was there
    /// while learning, on the same scale
    /// ([`blimp_baseline::weighted_policy_error`]): the error where the
    /// learner had a chance to learn.
    #[serde(with = "blimp_core::nan_as_null")]
    pub policy_error_visit_weighted: f64,
    /// Median decision time, milliseconds.
    #[serde(with = "blimp_core::nan_as_null")]
    pub decision_p50_ms: f64,
    /// 99th percentile decision time, milliseconds.
    #[serde(with = "blimp_core::nan_as_null")]
    pub decision_p99_ms: f64,
    /// Decision times by how many samples the GP held, so the cost at the
    /// budget is visible apart from the cheap early decisions.
    pub decision_ms_by_samples: Vec<LatencyBand>,
    /// The GP's hyperparameters at the end.
    pub hyperparameters: HyperparameterSummary,
    /// Every hyperparameter fit.
    pub fits: Vec<FitRecord>,
    /// What the champion guard did (`[learn] champion_window_s`): every
    /// rollback to the best policy so far and every reset of its
    /// reference, with its flight time (empty in summaries from before it).
    #[serde(default)]
    pub guard_events: Vec<GuardEvent>,
    /// Wall time of the run, seconds.
    pub wall_seconds: f64,
    /// Whether learning was stopped early (Ctrl-C, SIGTERM): `seconds` is
    /// then the time learned and no hold was flown (its figures are null).
    #[serde(default)]
    pub interrupted: bool,
}

/// One event of the champion guard in `summary.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GuardEvent {
    /// Flight time, seconds.
    pub t_s: f64,
    /// `rolled_back` or `guard_reset` ([`blimp_core::EventKind::code`]).
    pub code: String,
    /// What happened, in words.
    pub what: String,
}

impl GuardEvent {
    /// The guard's events among a learner's `events`.
    pub fn all_of(events: &[blimp_core::Event]) -> Vec<GuardEvent> {
        events
            .iter()
            .filter(|e| {
                matches!(
                    e.kind,
                    blimp_core::EventKind::RolledBack { .. }
                        | blimp_core::EventKind::GuardReset { .. }
                )
            })
            .map(|e| GuardEvent {
                t_s: e.t_s,
                code: e.kind.code().to_string(),
                what: e.kind.to_string(),
            })
            .collect()
    }
}

impl LearnSummary {
    /// The run for people, in one line naming the output folder `out`.
    pub fn describe(&self, out: &Path) -> String {
        let summary = self;
        if summary.interrupted {
            return format!(
            "stopped after learning {:.0} s (seed {}): {} samples, {} collisions, policy error vs DP {} ({} where it flew); no hold flown; wrote the model, trace and policy to {}",
            summary.seconds,
            summary.seed,
            summary.samples,
            summary.collisions,
            shown(summary.policy_error_vs_dp, 1, ""),
            shown(summary.policy_error_visit_weighted, 1, ""),
            out.display()
        );
        }
        let m = |v: f64| shown(v, 3, " m");
        let x = |v: f64| shown(v, 2, "x");
        format!(
            "learned {:.0} s (seed {}): {} samples, {} collisions, policy error vs DP {} ({} where it flew); hold RMS {} vs PD^2-T_2 {} ({}) and DP {} ({}), {} hold collisions; decision p99 {}; wrote {}",
            summary.seconds,
            summary.seed,
            summary.samples,
            summary.collisions,
            shown(summary.policy_error_vs_dp, 1, ""),
            shown(summary.policy_error_visit_weighted, 1, ""),
            m(summary.hold_rms_error_m),
            m(summary.pd2t2_hold_rms_error_m),
            x(summary.hold_ratio_to_pd2t2),
            m(summary.dp_hold_rms_error_m),
            x(summary.hold_ratio_to_dp),
            summary.hold_collisions,
            shown(summary.decision_p99_ms, 2, " ms"),
            out.display()
        )
    }
}

/// The longest hold a run is scored by, seconds: an hour, 20 times the
/// paper's 180 s. The hold keeps every tick's state to score it (about
/// 300 bytes a tick at 10 Hz: 11 MB for an hour), so a typo of 1e6 would
/// ask for gigabytes before the first tick.
pub const HOLD_SECONDS_MOST: f64 = 3600.0;

impl LearnSettings {
    /// Check the learning time and the hold's: a positive learning time
    /// up to the longest flight, and a hold of at least a second (the hold
    /// is what a run is scored by) and at most [`HOLD_SECONDS_MOST`].
    pub fn check_times(seconds: f64, hold: HoldProtocol) -> Result<(), SettingsError> {
        flight_seconds("--seconds", seconds)?;
        in_range("--hold-seconds", hold.seconds, 1.0, HOLD_SECONDS_MOST)
    }
}

/// One learning run and its hold; writes `trace.csv`, `readings.csv`,
/// `events.jsonl` and `scalars.csv` as it learns ([`crate::live_log`]),
/// then `learning_curve.csv`, `hold.csv`,
/// `model.json`, `policy.csv`, the plots and `summary.json` into `out`.
/// `watchers` (a progress bar, a live view) observe the learning flight.
pub fn learn(
    config: &Config,
    dp: &Arc<DpPolicy>,
    reference: &[f64],
    settings: &LearnSettings,
    seed: u64,
    out: &Path,
    watchers: &mut [&mut dyn FlightObserver],
) -> anyhow::Result<LearnSummary> {
    let wall = Instant::now();
    let learner = config.learner(seed, FitMode::Deterministic)?;
    let checkpoints = curve_checkpoints(settings.seconds);
    let about = format!("learning on the simulator, seed {seed}");
    let mut logs = LiveLogs::create(out, true, true, &about);
    let stop_flag = settings
        .stop
        .clone()
        .unwrap_or_else(|| Arc::new(AtomicBool::new(false)));
    let flown = {
        let mut watchers = blimp_flight::Fanout(watchers);
        let mut observers: [&mut dyn FlightObserver; 2] = [&mut watchers, &mut logs];
        learn_online_until(
            config,
            learner,
            reference,
            Schedule {
                seconds: settings.seconds,
                seed,
                checkpoints: &checkpoints,
                keep_truth: true,
            },
            &mut observers,
            Arc::clone(&stop_flag),
        )
    };
    let failure = flown.as_ref().err().map(|e| e as &dyn std::error::Error);
    let stopped = flown.as_ref().is_ok_and(|run| run.interrupted);
    if let Some(log) = logs.finish(failure, stopped).into_iter().next() {
        let path = out.join(log.name);
        return Err(
            anyhow::Error::new(log.error).context(format!("cannot write {}", path.display()))
        );
    }
    let run = flown?;
    let OnlineRun {
        mut learner,
        decisions,
        curve: curve_points,
        policies,
        truth,
        collisions,
        learned_s,
        interrupted,
    } = run;
    let truth = truth.unwrap_or_default();
    let final_error = curve_points.last().map_or(f64::NAN, |p| p.policy_error);
    let visits = blimp_baseline::visits_on_grid(decisions.iter().map(|d| d.state));
    let final_error_where_flown = policies
        .last()
        .and_then(|actions| blimp_baseline::weighted_policy_error(reference, actions, &visits))
        .unwrap_or(f64::NAN);
    let decision_ms: Vec<f64> = decisions.iter().map(|d| d.choose_s * 1e3).collect();
    learner.freeze();
    // A stopped run flies no hold, and a stop during the holds ends them:
    // what was learned is written at once either way.
    let stop = settings.stop.as_deref();
    let stopped = || stop.is_some_and(|s| s.load(std::sync::atomic::Ordering::Relaxed));
    let holds = if interrupted {
        None
    } else {
        let watch = crate::hold::HoldWatch {
            stop,
            progress: settings.hold_progress.as_deref(),
        };
        let flown = hold_against_pd2t2_until(config, &mut learner, settings.hold, seed, watch)
            .and_then(|holds| {
                dp_hold_until(config, dp, settings.hold, seed, watch).map(|dp| (holds, dp))
            });
        match flown {
            Ok(holds) => Some(holds),
            Err(_) if stopped() => None,
            Err(e) => return Err(e.into()),
        }
    };
    let interrupted = interrupted || holds.is_none();
    let ratio = holds.as_ref().map_or(f64::NAN, |(h, _)| h.ratio());
    let (hold_summary, pd_summary, dp_summary) = holds.as_ref().map_or(
        (
            HoldSummary::not_flown(),
            HoldSummary::not_flown(),
            HoldSummary::not_flown(),
        ),
        |(h, dp)| (h.learned, h.pd2t2, *dp),
    );

    let curve_path = out.join("learning_curve.csv");
    let mut curve = crate::outputs::CsvFile::new(&curve_path);
    curve.write_record(["t_s", "policy_error_vs_dp", "samples"])?;
    for p in &curve_points {
        curve.write_record([
            p.t_s.to_string(),
            p.policy_error.to_string(),
            p.samples.to_string(),
        ])?;
    }
    curve.finish()?;
    ModelFile::of(learner.q(), learner.config()).save(&out.join("model.json"))?;
    write_policy(
        out,
        settings.resolution,
        &learner,
        dp,
        config.flight.target_m,
    )?;
    draw_learning_altitude(
        out,
        settings.resolution,
        &DrawnFlight::of(&truth),
        epsilon_series(&decisions),
        config.flight.target_m,
    )?;
    if let Some((holds, _)) = &holds {
        let (learned, pd2t2) = (
            DrawnFlight::of(&holds.learned_log),
            DrawnFlight::of(&holds.pd2t2_log),
        );
        write_hold(out, &learned, &pd2t2)?;
        draw_hold(
            out,
            settings.resolution,
            &learned,
            &pd2t2,
            config.flight.target_m,
        )?;
    }

    let summary = LearnSummary {
        header: Header::new(LEARN_SUMMARY_FORMAT, LEARN_SUMMARY_VERSION),
        target_m: Some(config.flight.target_m),
        seconds: learned_s,
        seed,
        samples: learner.q().samples(),
        returns: learner.returns(),
        collisions,
        hold_seconds: if interrupted {
            0.0
        } else {
            settings.hold.seconds
        },
        hold_start_m: settings.hold.start_m,
        hold_decision_period_s: Some(learner.config().hold_decision_period_s),
        target_trim_time_s: Some(learner.config().target_trim_time_s),
        hold_rms_error_m: hold_summary.rms_error_m,
        hold_collisions: hold_summary.collisions,
        pd2t2_hold_rms_error_m: pd_summary.rms_error_m,
        hold_ratio_to_pd2t2: ratio,
        hold_settled_rms_error_m: hold_summary.rms_error_settled_m,
        pd2t2_hold_settled_rms_error_m: pd_summary.rms_error_settled_m,
        dp_hold_rms_error_m: dp_summary.rms_error_m,
        hold_ratio_to_dp: hold_summary.rms_error_m / dp_summary.rms_error_m,
        hold: hold_summary,
        pd2t2_hold: pd_summary,
        dp_hold: dp_summary,
        policy_error_vs_dp: final_error,
        policy_error_visit_weighted: final_error_where_flown,
        decision_p50_ms: percentile(&decision_ms, 0.5),
        decision_p99_ms: percentile(&decision_ms, 0.99),
        decision_ms_by_samples: latency_by_samples(&decisions),
        hyperparameters: HyperparameterSummary::of(&learner),
        fits: learner.q().fits().to_vec(),
        guard_events: GuardEvent::all_of(blimp_core::Controller::events(&learner)),
        wall_seconds: wall.elapsed().as_secs_f64(),
        interrupted,
    };
    let path = out.join("summary.json");
    std::fs::write(&path, serde_json::to_string_pretty(&summary)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(summary)
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_curve_is_dense_over_the_papers_run_and_sparse_after() {
        let times = super::curve_checkpoints(10_000.0);
        assert_eq!(&times[..3], &[0.0, 30.0, 60.0]);
        assert!(times.contains(&300.0) && times.contains(&600.0) && times.contains(&3000.0));
        assert!(!times.contains(&330.0) && !times.contains(&3300.0));
        assert_eq!(times.last(), Some(&9000.0));
        assert_eq!(times.len(), 10 + 9 + 3);
        assert_eq!(super::curve_checkpoints(300.0).len(), 10);
    }
}
