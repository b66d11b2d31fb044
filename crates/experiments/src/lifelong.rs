//! Learning for hours (not in the paper): the hold ratio to PD^2-T_2 after
//! 120 s, 300 s, 1,000 s, 3,000 s and 10,000 s of learning (up to
//! `--seconds`), each hold flown by a frozen copy of one learning flight at
//! that moment, for the learner under test and the paper preset; whether
//! any hold is a limit cycle ([`Oscillation`]) and whether any seed's hold
//! got worse than after 300 s. Beside them, one flight of the learner under
//! test learning on for 4 h through a payload step at 1 h and a lift drift
//! from 2 h, its rolling 60 s RMS error against PD^2-T_2's on the same
//! disturbances ([`LearningOn`]). And the limit: the hold of model-predictive
//! control on the true plant on each seed ([`LimitHold`]), how far below
//! PD^2-T_2 any hold can be shown to go.

use blimp_control::Pd2T2;
use blimp_core::EventKind;
use blimp_learn::gp_q::FitMode;
use blimp_plot::{time_series_with_panel, Panel, Series};
use blimp_session::config::Config;
use blimp_session::controllers::thrust_model;
use blimp_session::learn::GuardEvent;
use blimp_session::order::{median, percentile};
use blimp_session::outputs::PD2T2_FIGURE_LABEL;
use blimp_session::presets;
use blimp_session::tuning::fly_scored;
use blimp_session::{
    hold_against_pd2t2, learn_online_visited, limit_hold, pd2t2_hold, HoldProtocol, Holds,
    Oscillation, Schedule, Visits,
};
use blimp_session::{learn_online, TruthLog};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::beyond::Learner;
use crate::experiment::{Context, Outcome};
use crate::progress::SharedBar;
use crate::results::{FigureData, FigureResult, LifelongCell, LifelongRow, LifelongSummary};

/// Learning times, seconds: the paper's 300 s, the first two minutes, and
/// on to about three hours.
pub const LIFELONG_TIMES_S: [f64; 5] = [120.0, 300.0, 1000.0, 3000.0, 10_000.0];

/// The learners compared: the one under test and the paper's.
const LEARNERS: [Learner; 2] = [Learner::GpDefault, Learner::GpPaper];

/// "Within" means a hold ratio of at most this (the paper's "as efficient").
const WITHIN: f64 = 1.2;

/// A hold after T >= 1,000 s worse than this times the same seed's hold
/// after 300 s is a seed that unlearned.
const WORSE_THAN_300_S: f64 = 1.05;

/// Length of the learning-on flight with the longest learning time at
/// 10,000 s, seconds (4 h); with a shorter `--seconds` it shrinks in
/// proportion, its changes with it.
pub const LEARNING_ON_S: f64 = 4.0 * 3600.0;

/// The payload picked up a quarter into the learning-on flight (1 h),
/// newtons: the adaptation experiment's 4 g.
const PAYLOAD_STEP_N: f64 = -0.004;

/// The lift lost from half-way (2 h), newtons per second: 2 uN/s, 7.2 mN per
/// hour, 0.2% of the default envelope's 3.5 N of gross lift per hour (a
/// slowly leaking envelope). At 4 h the blimp is then 0.025 N heavier than
/// at switch-on, a fifth of the two motors' 0.12 N.
const DRIFT_N_PER_S: f64 = -2e-6;

/// The rolling window of the learning-on flight's score, seconds.
const ROLLING_S: f64 = 60.0;

/// Minutes scored from this time on, when exploring stops (the paper's
/// 300 s of learning).
const SCORED_FROM_S: f64 = 300.0;

/// Within this factor of PD^2-T_2's rolling error, a minute is as good.
const LEARNING_ON_WITHIN: f64 = 1.5;

/// The learning-on flight: the learner under test and PD^2-T_2 through the
/// same payload step and drift, minute by minute.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LearningOn {
    /// Seed of its disturbances and exploration.
    pub seed: u64,
    /// Length, seconds.
    pub seconds: f64,
    /// When the payload was picked up, seconds.
    pub payload_at_s: f64,
    /// The payload, newtons.
    pub payload_n: f64,
    /// When the lift started to drift, seconds.
    pub drift_from_s: f64,
    /// When exploring stopped and the scoring began, seconds.
    pub scored_from_s: f64,
    /// The drift, newtons per second.
    pub drift_n_per_s: f64,
    /// End of each scored minute, seconds.
    pub minute_end_s: Vec<f64>,
    /// The learner's RMS error over the 60 s before each, metres.
    pub learned_rms_m: Vec<f64>,
    /// PD^2-T_2's, metres.
    pub pd2t2_rms_m: Vec<f64>,
    /// Their ratio.
    pub ratio: Vec<f64>,
    /// Minutes within 1.5x of PD^2-T_2.
    pub minutes_within_1_5x: usize,
    /// The worst minute's ratio.
    pub worst_ratio: f64,
    /// Contacts while learning on.
    pub collisions: u32,
    /// What the champion guard did while learning on (`[learn]
    /// champion_*`): each rollback and reset with its flight time (empty
    /// in results from before it was recorded).
    #[serde(default)]
    pub guard_events: Vec<GuardEvent>,
}

/// RMS of the errors from `target_m` of `log`'s ticks in `[from, to)`.
fn rms_in(log: &TruthLog, target_m: f64, from: f64, to: f64) -> f64 {
    let squares: Vec<f64> = log
        .ticks
        .iter()
        .filter(|t| t.t_s >= from && t.t_s < to)
        .filter_map(|t| t.truth.map(|x| (x.height_m - target_m).powi(2)))
        .collect();
    if squares.is_empty() {
        return f64::NAN;
    }
    (squares.iter().sum::<f64>() / squares.len() as f64).sqrt()
}

/// Fly the learning-on flight of `seconds` on `seed`.
fn learning_on(
    ctx: &Context,
    base: &Config,
    seconds: f64,
    seed: u64,
    bar: &crate::progress::Progress,
) -> anyhow::Result<LearningOn> {
    let (payload_at_s, drift_from_s) = (seconds / 4.0, seconds / 2.0);
    let mut config = base.clone();
    config
        .sim
        .scenario
        .payload_steps
        .push(blimp_sim::config::PayloadStep {
            t_s: payload_at_s,
            delta_lift_n: PAYLOAD_STEP_N,
        });
    config.sim.scenario.lift_drift_n_per_s = DRIFT_N_PER_S;
    config.sim.scenario.lift_drift_from_s = drift_from_s;
    // Exploring stops when the scoring starts: from then on it learns on
    // from the greedy policy's own experience (as `experiment adapt`).
    // Exploring on at the floor costs more than it teaches: on development
    // seeds 101 and 102, 18 and 55 of 235 minutes within 1.5x, against 177
    // and 151 with exploring stopped (2026-12-25). A flight shortened by
    // `--seconds` starts scoring a quarter in at most.
    let scored_from_s = SCORED_FROM_S.min(seconds / 4.0);
    config.epsilon.explore_until_s = scored_from_s;
    let mut progress = SharedBar::new(bar.clone());
    let run = learn_online(
        &config,
        config.learner(seed, FitMode::Deterministic)?,
        ctx.reference,
        Schedule {
            seconds,
            seed,
            checkpoints: &[],
            keep_truth: true,
        },
        &mut [&mut progress],
    )?;
    let guard_events = GuardEvent::all_of(blimp_core::Controller::events(&run.learner));
    let learned = run.truth.unwrap_or_default();
    let mut pd = Pd2T2::new(
        config.pd2t2,
        thrust_model(&config),
        1.0 / config.sim.sensor.rate_hz,
    );
    let mut pd_log = TruthLog::default();
    fly_scored(&config, &mut pd, seconds, seed, &mut [&mut pd_log])?;
    let target_m = config.flight.target_m;
    let minute_end_s: Vec<f64> = (1..)
        .map(|k| scored_from_s + f64::from(k) * ROLLING_S)
        .take_while(|t| *t <= seconds + 1e-9)
        .collect();
    let learned_rms_m: Vec<f64> = minute_end_s
        .iter()
        .map(|t| rms_in(&learned, target_m, t - ROLLING_S, *t))
        .collect();
    let pd2t2_rms_m: Vec<f64> = minute_end_s
        .iter()
        .map(|t| rms_in(&pd_log, target_m, t - ROLLING_S, *t))
        .collect();
    let ratio: Vec<f64> = learned_rms_m
        .iter()
        .zip(&pd2t2_rms_m)
        .map(|(l, p)| l / p)
        .collect();
    Ok(LearningOn {
        seed,
        seconds,
        payload_at_s,
        payload_n: PAYLOAD_STEP_N,
        drift_from_s,
        scored_from_s,
        drift_n_per_s: DRIFT_N_PER_S,
        minutes_within_1_5x: ratio.iter().filter(|r| **r <= LEARNING_ON_WITHIN).count(),
        // A minute that is not a number counts as the worst.
        worst_ratio: ratio
            .iter()
            .map(|r| if r.is_nan() { f64::INFINITY } else { *r })
            .fold(0.0, f64::max),
        minute_end_s,
        learned_rms_m,
        pd2t2_rms_m,
        ratio,
        collisions: run.collisions,
        guard_events,
    })
}

/// The champion guard's events of a flight in words: how many rollbacks
/// and resets, and when.
fn guard_said(events: &[GuardEvent]) -> String {
    // "N things" and " (at t1, t2 s)" for the events of one code.
    let of = |code: &str, thing: &str| {
        let times: Vec<String> = events
            .iter()
            .filter(|e| e.code == code)
            .map(|e| format!("{:.0}", e.t_s))
            .collect();
        let plural = if times.len() == 1 { "" } else { "s" };
        let at = if times.is_empty() {
            String::new()
        } else {
            format!(" (at {} s)", times.join(", "))
        };
        (format!("{} {thing}{plural}", times.len()), at)
    };
    let (rollbacks, rolled_at) = of(EventKind::ROLLED_BACK, "rollback");
    let (resets, reset_at) = of(EventKind::GUARD_RESET, "reset");
    format!("{rollbacks} by the champion guard{rolled_at}, {resets}{reset_at}")
}

/// The learning-on flight's figure: both rolling errors, and their ratio.
fn draw_learning_on(ctx: &Context, on: &LearningOn) -> anyhow::Result<()> {
    let line = |label: &str, values: &[f64], colour: usize| Series {
        label: label.to_string(),
        t_s: on.minute_end_s.clone(),
        values: values.to_vec(),
        colour: Some(colour),
        faint: false,
    };
    let errors = [
        line("learner under test, learning on", &on.learned_rms_m, 0),
        line(PD2T2_FIGURE_LABEL, &on.pd2t2_rms_m, 1),
    ];
    let ratio = [line("ratio", &on.ratio, 0)];
    let title = format!(
        "Learning on for {:.1} h (seed {}): payload {} N at {:.0} s, lift drift {:.0} uN/s from {:.0} s",
        on.seconds / 3600.0,
        on.seed,
        on.payload_n,
        on.payload_at_s,
        on.drift_n_per_s * 1e6,
        on.drift_from_s
    );
    crate::figures::both_formats(ctx, "lifelong-on", |p, r| {
        time_series_with_panel(
            p,
            r,
            &title,
            Panel {
                y_label: "RMS error over the last 60 s (m)",
                series: &errors,
                reference: None,
            },
            Panel {
                y_label: "ratio to PD^2-T_2",
                series: &ratio,
                reference: Some((LEARNING_ON_WITHIN, "1.5x")),
            },
        )
    })?;
    Ok(())
}

/// One seed's runs: a flight per learner, the limit's hold, and for the
/// first seed the learning-on flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct SeedRecord {
    flights: Vec<LifelongFlight>,
    /// Absent from shards written before the limit was flown.
    #[serde(default)]
    limit: Option<LimitHold>,
    learning_on: Option<LearningOn>,
}

/// The limit controller's hold ([`blimp_session::limit_hold`]: model-predictive
/// control on the true plant) on one seed, against PD^2-T_2's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LimitHold {
    /// Hold RMS over PD^2-T_2's.
    #[serde(with = "blimp_core::nan_as_null")]
    pub ratio: f64,
    /// The limit's RMS after the hold's first 60 s, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub settled_rms_m: f64,
    /// PD^2-T_2's, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub pd2t2_settled_rms_m: f64,
    /// Contacts in the limit's hold.
    pub collisions: u32,
}

/// The limit's ratios' lowest, median and highest; `None` without any.
fn limit_band(limits: &[LimitHold]) -> Option<[f64; 3]> {
    let ratios: Vec<f64> = limits.iter().map(|l| l.ratio).collect();
    (!ratios.is_empty()).then(|| {
        [
            ratios.iter().copied().fold(f64::INFINITY, f64::min),
            median(&ratios),
            ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        ]
    })
}

/// Fly the limit and PD^2-T_2 by the hold protocol on `seed`.
fn limit_of(config: &Config, seed: u64) -> anyhow::Result<LimitHold> {
    let limit = limit_hold(config, HoldProtocol::PAPER, seed)?;
    let pd2t2 = pd2t2_hold(config, config.pd2t2, HoldProtocol::PAPER, seed)?;
    Ok(LimitHold {
        ratio: limit.rms_error_m / pd2t2.rms_error_m,
        settled_rms_m: limit.rms_error_settled_m,
        pd2t2_settled_rms_m: pd2t2.rms_error_settled_m,
        collisions: limit.collisions,
    })
}

/// One frozen copy's hold.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct LifelongHold {
    /// Learning time before it, seconds.
    pub t_s: f64,
    /// Hold RMS over PD^2-T_2's.
    #[serde(with = "blimp_core::nan_as_null")]
    pub ratio: f64,
    /// The learned hold's RMS after its first 60 s, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub settled_rms_m: f64,
    /// Its settled oscillation.
    pub oscillation: Option<Oscillation>,
    /// Contacts in the learned hold.
    pub collisions: u32,
}

/// One learner's flight on one seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LifelongFlight {
    /// A hold per learning time.
    pub holds: Vec<LifelongHold>,
    /// Contacts while learning.
    pub collisions_learning: u32,
}

fn scored(t_s: f64, holds: &Holds, target_m: f64) -> LifelongHold {
    LifelongHold {
        t_s,
        ratio: holds.ratio(),
        settled_rms_m: holds.learned.rms_error_settled_m,
        oscillation: Oscillation::of(
            &holds.learned_log,
            target_m,
            blimp_flight::metrics::SETTLED_AFTER_S,
        ),
        collisions: holds.learned.collisions,
    }
}

/// Learn for the longest of `times`, a frozen copy holding against
/// PD^2-T_2 at each of the others, and the learner itself at the end.
fn one_flight(
    ctx: &Context,
    config: &Config,
    times: &[f64],
    seed: u64,
    bar: &crate::progress::Progress,
) -> anyhow::Result<LifelongFlight> {
    let longest = times.last().copied().unwrap_or(0.0);
    let earlier = &times[..times.len().saturating_sub(1)];
    let target_m = config.flight.target_m;
    let mut holds = Vec::with_capacity(times.len());
    let mut visit = |t_s: f64, learner: &blimp_learn::mc::MonteCarloLearner<_>| {
        let mut frozen = learner.clone();
        frozen.freeze();
        let flown = hold_against_pd2t2(config, &mut frozen, HoldProtocol::PAPER, seed)?;
        holds.push(scored(t_s, &flown, target_m));
        Ok(())
    };
    let mut progress = SharedBar::new(bar.clone());
    let run = learn_online_visited(
        config,
        config.learner(seed, FitMode::Deterministic)?,
        ctx.reference,
        Schedule {
            seconds: longest,
            seed,
            checkpoints: &[],
            keep_truth: false,
        },
        &mut [&mut progress],
        std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
        Some(Visits {
            times_s: earlier,
            visit: &mut visit,
        }),
    )?;
    let mut last = run.learner;
    last.freeze();
    let flown = hold_against_pd2t2(config, &mut last, HoldProtocol::PAPER, seed)?;
    holds.push(scored(longest, &flown, target_m));
    Ok(LifelongFlight {
        holds,
        collisions_learning: run.collisions,
    })
}

fn cell(holds: &[LifelongHold], after_300_s: Option<&[LifelongHold]>) -> LifelongCell {
    let ratios: Vec<f64> = holds.iter().map(|h| h.ratio).collect();
    let settled: Vec<f64> = holds.iter().map(|h| h.settled_rms_m).collect();
    LifelongCell {
        median: median(&ratios),
        q25: percentile(&ratios, 0.25),
        q75: percentile(&ratios, 0.75),
        worst: ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        within_1_2x: ratios.iter().filter(|r| **r <= WITHIN).count(),
        settled_median_m: median(&settled),
        limit_cycles: holds
            .iter()
            .filter(|h| h.oscillation.is_some_and(|o| o.is_limit_cycle()))
            .count(),
        collisions: holds.iter().map(|h| h.collisions).sum(),
        worse_than_300_s: after_300_s.map_or(0, |early| {
            holds
                .iter()
                .zip(early)
                .filter(|(h, e)| h.ratio > WORSE_THAN_300_S * e.ratio)
                .count()
        }),
    }
}

/// The experiment: per seed one flight per learner, held at every
/// learning time up to `--seconds` (10,000 s unless given).
pub fn lifelong(ctx: &Context) -> anyhow::Result<Option<Outcome>> {
    let longest = ctx.seconds.unwrap_or(10_000.0);
    let mut times: Vec<f64> = LIFELONG_TIMES_S
        .iter()
        .copied()
        .filter(|t| *t < longest)
        .collect();
    times.push(longest);
    let paper = presets::PAPER.config()?;
    let configs: Vec<Config> = LEARNERS.iter().map(|l| l.config(ctx, &paper)).collect();
    let bar = ctx.bar(
        "lifelong",
        (longest * (LEARNERS.len() * ctx.flown()) as f64 + LEARNING_ON_S * longest / 10_000.0)
            as u64,
    );
    let on_seconds = LEARNING_ON_S * longest / 10_000.0;
    // The first seed's run also flies the learning-on flight, so that a
    // slice of the runs (`--shard`) carries it with that seed's record.
    let runs = ctx.each_run("lifelong", &bar, |seed| -> anyhow::Result<SeedRecord> {
        let (flights, on) = rayon::join(
            || -> anyhow::Result<Vec<LifelongFlight>> {
                configs
                    .par_iter()
                    .map(|config| one_flight(ctx, config, &times, seed, &bar))
                    .collect()
            },
            || {
                (seed == ctx.seed)
                    .then(|| learning_on(ctx, &configs[0], on_seconds, seed, &bar))
                    .transpose()
            },
        );
        Ok(SeedRecord {
            flights: flights?,
            limit: Some(limit_of(&configs[0], seed)?),
            learning_on: on?,
        })
    })?;
    bar.finish();
    let Some(records) = runs else {
        return Ok(None);
    };
    let on = records.iter().find_map(|r| r.learning_on.clone());
    let limits: Vec<LimitHold> = records.iter().filter_map(|r| r.limit).collect();
    let band = limit_band(&limits);
    if let Some(on) = on.as_ref().filter(|on| !on.minute_end_s.is_empty()) {
        draw_learning_on(ctx, on)?;
    }
    let runs: Vec<Vec<LifelongFlight>> = records.into_iter().map(|r| r.flights).collect();
    // holds[learner][time][run].
    let holds: Vec<Vec<Vec<LifelongHold>>> = (0..LEARNERS.len())
        .map(|l| {
            (0..times.len())
                .map(|t| runs.iter().map(|flights| flights[l].holds[t]).collect())
                .collect()
        })
        .collect();
    let at_300 = times.iter().position(|t| *t == 300.0);
    let rows: Vec<LifelongRow> = times
        .iter()
        .enumerate()
        .map(|(t, t_s)| {
            let of = |l: usize| {
                let early = at_300
                    .filter(|_| *t_s >= 1000.0)
                    .map(|i| holds[l][i].as_slice());
                cell(&holds[l][t], early)
            };
            LifelongRow {
                t_s: *t_s,
                learners: [of(0), of(1)],
            }
        })
        .collect();
    crate::beyond::draw_ratio_curves(
        ctx,
        "lifelong",
        "Learning for hours",
        runs.len(),
        &LEARNERS,
        &times,
        |l, t| {
            let c = rows[t].learners[l];
            [c.q25, c.median, c.q75]
        },
        band,
        true,
    )?;
    let describe = |l: usize| {
        let medians: Vec<String> = rows
            .iter()
            .map(|r| format!("{:.2} after {:.0} s", r.learners[l].median, r.t_s))
            .collect();
        let worst = rows
            .iter()
            .map(|r| r.learners[l].worst)
            .fold(f64::NEG_INFINITY, f64::max);
        let cycles: usize = rows.iter().map(|r| r.learners[l].limit_cycles).sum();
        let worse: usize = rows.iter().map(|r| r.learners[l].worse_than_300_s).sum();
        format!(
            "{}: median {}; worst {worst:.2}; {cycles} holds in a limit cycle; {worse} holds after >= 1,000 s worse than {WORSE_THAN_300_S}x the seed's own after 300 s",
            LEARNERS[l].label(),
            medians.join(", "),
        )
    };
    let collisions_learning: Vec<u32> = (0..LEARNERS.len())
        .map(|l| {
            runs.iter()
                .map(|flights| flights[l].collisions_learning)
                .sum()
        })
        .collect();
    let on_finding = on.as_ref().map_or(String::new(), |on| {
        format!(
            "; learning on for {:.1} h through a payload step and a lift drift: the rolling 60 s RMS within {LEARNING_ON_WITHIN}x of PD^2-T_2's in {} of {} minutes after {:.0} s, worst {:.2}x, {} collisions, {}",
            on.seconds / 3600.0,
            on.minutes_within_1_5x,
            on.ratio.len(),
            on.scored_from_s,
            on.worst_ratio,
            on.collisions,
            guard_said(&on.guard_events)
        )
    });
    let limit_finding = band.map_or(String::new(), |[lowest, middle, highest]| {
        let settled: Vec<f64> = limits.iter().map(|l| l.settled_rms_m).collect();
        let pd_settled: Vec<f64> = limits.iter().map(|l| l.pd2t2_settled_rms_m).collect();
        format!(
            "; the limit (model-predictive control on the true plant) holds median {middle:.3} (range {lowest:.3}-{highest:.3}) over {} seeds, settled median {:.4} m against PD^2-T_2's {:.4} m, {} collisions",
            limits.len(),
            median(&settled),
            median(&pd_settled),
            limits.iter().map(|l| l.collisions).sum::<u32>()
        )
    });
    let finding = format!(
        "{}; {}; collisions while learning {} / {}{limit_finding}{on_finding}",
        describe(0),
        describe(1),
        collisions_learning[0],
        collisions_learning[1]
    );
    let summary = LifelongSummary {
        runs: runs.len(),
        seeds: ctx.seeds(),
        learners: LEARNERS.iter().map(|l| l.label().to_string()).collect(),
        times_s: times,
        hold_seconds: HoldProtocol::PAPER.seconds,
        hold_start_m: HoldProtocol::PAPER.start_m,
        limit_cycle_amplitude_m: Oscillation::LIMIT_CYCLE_M,
        holds,
        collisions_learning,
        limit: limits,
        learning_on: on,
    };
    Ok(Some(Outcome {
        name: "lifelong",
        result: FigureResult::Lifelong(FigureData { rows, summary }),
        claim: "(not in the paper) Learning on does not make the policy worse: the hold after hours is as good as after 300 s.",
        finding,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn event(t_s: f64, code: &str) -> GuardEvent {
        GuardEvent {
            t_s,
            code: code.to_string(),
            what: String::new(),
        }
    }

    #[test]
    fn the_guards_events_are_counted_with_their_times() {
        assert_eq!(
            guard_said(&[]),
            "0 rollbacks by the champion guard, 0 resets"
        );
        let events = [
            event(2280.4, "rolled_back"),
            event(3180.0, "rolled_back"),
            event(3780.0, "guard_reset"),
        ];
        assert_eq!(
            guard_said(&events),
            "2 rollbacks by the champion guard (at 2280, 3180 s), 1 reset (at 3780 s)"
        );
    }
}
