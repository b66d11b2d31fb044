//! Learning for hours (not in the paper): the hold ratio to PD^2-T_2 after
//! 120 s, 300 s, 1,000 s, 3,000 s and 10,000 s of learning (up to
//! `--seconds`), each hold flown by a frozen copy of one learning flight at
//! that moment, for the learner under test and the paper preset; whether
//! any hold is a limit cycle ([`Oscillation`]) and whether any seed's hold
//! got worse than after 300 s.

use blimp_learn::gp_q::FitMode;
use blimp_plot::{curves_with_bands, Band, BandAxes};
use blimp_session::config::Config;
use blimp_session::order::{median, percentile};
use blimp_session::outputs::PD2T2_FIGURE_LABEL;
use blimp_session::presets;
use blimp_session::{
    hold_against_pd2t2, learn_online_visited, HoldProtocol, Holds, Oscillation, Schedule, Visits,
};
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
        (longest * (LEARNERS.len() * ctx.flown()) as f64) as u64,
    );
    let runs = ctx.each_run(
        "lifelong",
        &bar,
        |seed| -> anyhow::Result<Vec<LifelongFlight>> {
            configs
                .par_iter()
                .map(|config| one_flight(ctx, config, &times, seed, &bar))
                .collect()
        },
    )?;
    bar.finish();
    let Some(runs) = runs else {
        return Ok(None);
    };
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
    let bands: Vec<Band> = LEARNERS
        .iter()
        .enumerate()
        .map(|(l, learner)| Band {
            label: format!("{} (median, 25-75%)", learner.label()),
            x: times.clone(),
            mean: rows.iter().map(|r| r.learners[l].median).collect(),
            lower: rows.iter().map(|r| r.learners[l].q25).collect(),
            upper: rows.iter().map(|r| r.learners[l].q75).collect(),
        })
        .collect();
    let title = format!(
        "Learning for hours: hold RMS / {PD2T2_FIGURE_LABEL}'s after learning, median and quartiles over {} runs",
        runs.len()
    );
    let y_label = format!("hold RMS ratio to {PD2T2_FIGURE_LABEL}");
    crate::figures::both_formats(ctx, "lifelong", |p, r| {
        curves_with_bands(
            p,
            r,
            &title,
            BandAxes {
                x_label: "learning time before the hold (s)",
                y_label: &y_label,
                log_x: true,
                reference: Some((1.0, "parity")),
            },
            &bands,
        )
    })?;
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
    let finding = format!(
        "{}; {}; collisions while learning {} / {}",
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
    };
    Ok(Some(Outcome {
        name: "lifelong",
        result: FigureResult::Lifelong(FigureData { rows, summary }),
        claim: "(not in the paper) Learning on does not make the policy worse: the hold after hours is as good as after 300 s.",
        finding,
    }))
}
