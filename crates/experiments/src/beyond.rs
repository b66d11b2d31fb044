//! Experiments the paper does not have: how soon each learner reaches
//! PD^2-T_2's hold (time to parity), and the default learner on variant
//! blimps no default was tuned for, against PD^2-T_2 at its default gains
//! and re-tuned for each blimp.

use std::sync::Arc;

use blimp_flight::config::Config;
use blimp_flight::controllers::dp_policy;
use blimp_flight::presets::{self, Preset};
use blimp_flight::tuning::{tune_pd2t2, TUNING_ITERATIONS};
use blimp_learn::gp_q::{FitMode, GpQ};
use blimp_learn::mc::{MonteCarloLearner, QFunction};
use blimp_learn::tabular::TabularQ;
use blimp_online::{dp_hold, hold_against_pd2t2, learn_online, pd2t2_hold, Holds, Schedule};
use blimp_plot::{curves_with_bands, Band};
use rayon::prelude::*;

use crate::order::{median, percentile};
use crate::paper::{Context, Outcome};
use crate::progress::SharedBar;
use crate::results::{
    FigureData, FigureResult, ParityCell, ParityRow, ParitySummary, VariantFigures, VariantRow,
    VariantsSummary,
};

/// Learning times of the parity experiment, seconds (the grid: the
/// first two minutes closely, then the paper's 300 s).
const PARITY_TIMES_S: [f64; 6] = [30.0, 60.0, 90.0, 120.0, 180.0, 300.0];
/// Learning time of the variant runs (the paper's 300 s).
const VARIANT_SECONDS: f64 = 300.0;
/// The hold of `blimp learn` and Fig. 6: 180 s from 0.5 m.
const HOLD_SECONDS: f64 = 180.0;
const HOLD_START_M: f64 = 0.5;
/// "Within" means a hold ratio of at most this (the paper's "as efficient").
const WITHIN: f64 = 1.2;

/// Which learner a parity run flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Learner {
    /// GP Monte Carlo with the default learner settings.
    GpDefault,
    /// GP Monte Carlo with the paper's (presets/paper.toml).
    GpPaper,
    /// Tabular Monte Carlo with the paper's learning constants.
    Tabular,
}

const LEARNERS: [Learner; 3] = [Learner::GpDefault, Learner::GpPaper, Learner::Tabular];

impl Learner {
    fn label(self) -> &'static str {
        match self {
            Learner::GpDefault => "GP Monte Carlo, default learner",
            Learner::GpPaper => "GP Monte Carlo, paper preset",
            Learner::Tabular => "tabular Monte Carlo, paper preset",
        }
    }

    /// The blimp and task of `base` with this learner's settings.
    fn config(self, base: &Config, paper: &Config) -> Config {
        match self {
            Learner::GpDefault => presets::with_default_learner(base),
            Learner::GpPaper | Learner::Tabular => Config {
                learn: paper.learn.clone(),
                gp: paper.gp.clone(),
                epsilon: paper.epsilon.clone(),
                ..base.clone()
            },
        }
    }
}

/// Learn for `seconds` with `learner` on `config`, freeze, and hold against
/// PD^2-T_2: the hold ratio and the collisions of both flights.
fn learn_and_hold(
    ctx: &Context,
    config: &Config,
    learner: Learner,
    seconds: f64,
    seed: u64,
    bar: &indicatif::ProgressBar,
) -> anyhow::Result<(f64, u32)> {
    let schedule = Schedule {
        seconds,
        seed,
        checkpoints: &[],
        keep_truth: false,
    };
    let (holds, collisions) = match learner {
        Learner::GpDefault | Learner::GpPaper => {
            let q = GpQ::new(config.gp.clone(), FitMode::Deterministic, &config.learn)?;
            learn_then_hold(ctx, config, q, schedule, bar)?
        }
        Learner::Tabular => {
            let q = TabularQ::new(config.tabular.clone());
            learn_then_hold(ctx, config, q, schedule, bar)?
        }
    };
    Ok((holds.ratio(), collisions + holds.learned.collisions))
}

/// One learning flight with `q`, then the frozen policy's hold against PD^2-T_2.
fn learn_then_hold<Q: QFunction>(
    ctx: &Context,
    config: &Config,
    q: Q,
    schedule: Schedule,
    bar: &indicatif::ProgressBar,
) -> anyhow::Result<(Holds, u32)> {
    let seed = schedule.seed;
    let mc = MonteCarloLearner::new(q, config.learn.clone(), config.epsilon.clone(), seed)?;
    let mut progress = SharedBar(bar.clone());
    let run = learn_online(config, mc, ctx.reference, schedule, &mut [&mut progress])?;
    let mut frozen = run.learner;
    frozen.freeze();
    let holds = hold_against_pd2t2(config, &mut frozen, HOLD_START_M, HOLD_SECONDS, seed)?;
    Ok((holds, run.collisions))
}

fn cell(ratios: &[f64]) -> ParityCell {
    ParityCell {
        median: median(ratios),
        q25: percentile(ratios, 0.25),
        q75: percentile(ratios, 0.75),
        within_1_2x: ratios.iter().filter(|r| **r <= WITHIN).count(),
    }
}

/// Time to parity: the hold ratio to PD^2-T_2 after 30, 60, 90, 120, 180 and
/// 300 s of learning (or up to `--seconds`), median and interquartile band
/// over runs, for GP-MC with the default learner, GP-MC with the paper's and
/// tabular MC. A run of T seconds is the first T seconds of the same seeded
/// flight (the fits run in place at fixed points), so each point is that
/// flight frozen at T.
pub fn parity(ctx: &Context) -> anyhow::Result<Outcome> {
    let longest = ctx.seconds.unwrap_or(300.0);
    let mut times: Vec<f64> = PARITY_TIMES_S
        .iter()
        .copied()
        .filter(|t| *t < longest)
        .collect();
    times.push(longest);
    let paper = presets::PAPER.config()?;
    let configs: Vec<Config> = LEARNERS
        .iter()
        .map(|l| l.config(ctx.config, &paper))
        .collect();
    let seeds = ctx.seeds();
    let jobs: Vec<(usize, usize, u64)> = (0..LEARNERS.len())
        .flat_map(|l| {
            let seeds = &seeds;
            (0..times.len()).flat_map(move |t| seeds.iter().map(move |s| (l, t, *s)))
        })
        .collect();
    let total: f64 = times.iter().sum::<f64>() * (LEARNERS.len() * seeds.len()) as f64;
    let bar = ctx.bar("parity", total as u64);
    let outcomes: Vec<(f64, u32)> = jobs
        .par_iter()
        .map(|&(l, t, seed)| learn_and_hold(ctx, &configs[l], LEARNERS[l], times[t], seed, &bar))
        .collect::<anyhow::Result<_>>()?;
    bar.finish();
    // ratios[learner][time][run], in the jobs' order.
    let mut ratios = vec![vec![Vec::with_capacity(seeds.len()); times.len()]; LEARNERS.len()];
    let mut collisions = vec![0u32; LEARNERS.len()];
    for (&(l, t, _), (ratio, c)) in jobs.iter().zip(&outcomes) {
        ratios[l][t].push(*ratio);
        collisions[l] += c;
    }
    let rows: Vec<ParityRow> = times
        .iter()
        .enumerate()
        .map(|(t, t_s)| ParityRow {
            t_s: *t_s,
            learners: [
                cell(&ratios[0][t]),
                cell(&ratios[1][t]),
                cell(&ratios[2][t]),
            ],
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
        "Time to parity: hold RMS / PD^2-T_2's after learning, {} runs",
        seeds.len()
    );
    crate::figures::both_formats(ctx, "parity", |p| {
        curves_with_bands(
            p,
            &title,
            (
                "learning time before the hold (s)",
                "hold RMS ratio to PD^2-T_2",
            ),
            &bands,
            false,
        )
    })?;
    let describe = |l: usize| {
        let first = rows
            .iter()
            .find(|r| r.learners[l].median <= 1.0)
            .map_or("not within the runs".to_string(), |r| {
                format!("{:.0} s", r.t_s)
            });
        let at = |t: f64| {
            rows.iter()
                .find(|r| r.t_s == t)
                .map_or(f64::NAN, |r| r.learners[l].median)
        };
        let early = if longest > 120.0 {
            format!("median {:.2} after 120 s, ", at(120.0))
        } else {
            String::new()
        };
        format!(
            "{}: {early}median {:.2} after {longest:.0} s, parity (median <= 1.0) {first}",
            LEARNERS[l].label(),
            at(longest),
        )
    };
    let finding = format!(
        "{}; {}; {}; collisions {} / {} / {}",
        describe(0),
        describe(1),
        describe(2),
        collisions[0],
        collisions[1],
        collisions[2]
    );
    let summary = ParitySummary {
        runs: seeds.len(),
        seeds,
        learners: LEARNERS.iter().map(|l| l.label().to_string()).collect(),
        hold_seconds: HOLD_SECONDS,
        hold_start_m: HOLD_START_M,
        ratios,
        collisions,
    };
    Ok(Outcome {
        name: "parity",
        result: FigureResult::Parity(FigureData { rows, summary }),
        claim: "(not in the paper) After 300 s the learned policy is as efficient as PD^2-T_2 (Sec. VI-C); how soon each learner gets there.",
        finding,
    })
}

/// The variant blimps: the `[sim]` of each preset in `presets/blimps/` on
/// the configured task, learned with the default learner for 300 s (or `--seconds`), held against
/// PD^2-T_2 at its default gains and re-tuned for that blimp (the same
/// tuning as `blimp baseline tune-pd2t2 --config FILE`), and against the DP
/// solved for that blimp.
pub fn variants(ctx: &Context) -> anyhow::Result<Outcome> {
    let seconds = ctx.seconds.unwrap_or(VARIANT_SECONDS);
    let seeds = ctx.seeds();
    let bar = ctx.bar(
        "variants",
        (presets::BLIMPS.len() * seeds.len()) as u64 * seconds as u64,
    );
    let mut rows = Vec::new();
    let mut figures = Vec::new();
    for (index, preset) in presets::BLIMPS.iter().enumerate() {
        let (variant_rows, variant) = one_variant(ctx, index, preset, seconds, &seeds, &bar)?;
        rows.extend(variant_rows);
        figures.push(variant);
    }
    bar.finish();
    let finding = figures
        .iter()
        .map(|v| {
            format!(
                "{}: median {:.2} (worst {:.2}) of PD^2-T_2 at default gains, {:.2} (worst {:.2}) of PD^2-T_2 re-tuned, {:.2} of the DP, settled {:.3} m, {} collisions",
                v.preset.trim_start_matches("presets/blimps/"),
                v.median_ratio_to_default_pd2t2,
                v.worst_ratio_to_default_pd2t2,
                v.median_ratio_to_tuned_pd2t2,
                v.worst_ratio_to_tuned_pd2t2,
                v.median_ratio_to_dp,
                v.median_settled_rms_m,
                v.collisions
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let summary = VariantsSummary {
        runs: seeds.len(),
        seeds,
        learn_seconds: seconds,
        hold_seconds: HOLD_SECONDS,
        hold_start_m: HOLD_START_M,
        variants: figures,
    };
    Ok(Outcome {
        name: "variants",
        result: FigureResult::Variants(FigureData { rows, summary }),
        claim: "(not in the paper) Model-free is the paper's whole claim: the learner is not tuned to one hull, so it learns on blimps no default was tuned for (target: median <= 1.2, worst <= 2.0 after 300 s, against PD^2-T_2 at default and re-tuned gains).",
        finding,
    })
}

fn one_variant(
    ctx: &Context,
    index: usize,
    preset: &Preset,
    seconds: f64,
    seeds: &[u64],
    bar: &indicatif::ProgressBar,
) -> anyhow::Result<(Vec<VariantRow>, VariantFigures)> {
    // The variant's blimp; everything else (the DP grid, PD^2-T_2's default
    // gains, the task) as configured, and the default learner.
    let variant = preset.config()?;
    let config = presets::with_default_learner(&Config {
        sim: variant.sim,
        ..ctx.config.clone()
    });
    config.validate(preset.name)?;
    let tuned = tune_pd2t2(&config, config.pd2t2, TUNING_ITERATIONS)?.gains;
    let dp = Arc::new(dp_policy(&config, ctx.cache)?);
    let rows: Vec<VariantRow> = seeds
        .par_iter()
        .map(|&seed| -> anyhow::Result<VariantRow> {
            let q = GpQ::new(config.gp.clone(), FitMode::Deterministic, &config.learn)?;
            let schedule = Schedule {
                seconds,
                seed,
                checkpoints: &[],
                keep_truth: false,
            };
            let (holds, collisions) = learn_then_hold(ctx, &config, q, schedule, bar)?;
            let tuned_hold = pd2t2_hold(&config, tuned, HOLD_START_M, HOLD_SECONDS, seed)?;
            let dp_summary = dp_hold(&config, &dp, HOLD_START_M, HOLD_SECONDS, seed)?;
            let learned = holds.learned.rms_error_m;
            Ok(VariantRow {
                variant: index,
                seed,
                learned_rms_m: learned,
                pd2t2_default_rms_m: holds.pd2t2.rms_error_m,
                pd2t2_tuned_rms_m: tuned_hold.rms_error_m,
                dp_rms_m: dp_summary.rms_error_m,
                ratio_to_default_pd2t2: learned / holds.pd2t2.rms_error_m,
                ratio_to_tuned_pd2t2: learned / tuned_hold.rms_error_m,
                ratio_to_dp: learned / dp_summary.rms_error_m,
                learned_settled_rms_m: holds.learned.rms_error_settled_m,
                collisions: collisions + holds.learned.collisions,
            })
        })
        .collect::<anyhow::Result<_>>()?;
    let column = |f: fn(&VariantRow) -> f64| rows.iter().map(f).collect::<Vec<_>>();
    // NaN-aware: an unscored hold counts as the worst.
    let worst = |f: fn(&VariantRow) -> f64| {
        column(f)
            .into_iter()
            .max_by(f64::total_cmp)
            .unwrap_or(f64::NAN)
    };
    let figures = VariantFigures {
        preset: preset.name.to_string(),
        tuned_gains: tuned,
        median_ratio_to_default_pd2t2: median(&column(|r| r.ratio_to_default_pd2t2)),
        worst_ratio_to_default_pd2t2: worst(|r| r.ratio_to_default_pd2t2),
        median_ratio_to_tuned_pd2t2: median(&column(|r| r.ratio_to_tuned_pd2t2)),
        worst_ratio_to_tuned_pd2t2: worst(|r| r.ratio_to_tuned_pd2t2),
        median_ratio_to_dp: median(&column(|r| r.ratio_to_dp)),
        median_settled_rms_m: median(&column(|r| r.learned_settled_rms_m)),
        collisions: rows.iter().map(|r| r.collisions).sum(),
    };
    Ok((rows, figures))
}
