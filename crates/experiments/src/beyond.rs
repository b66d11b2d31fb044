//! Experiments the paper does not have: how soon each learner reaches
//! PD^2-T_2's hold (time to parity); the learner under test on variant
//! blimps no default was tuned for, against PD^2-T_2 at its default gains
//! and re-tuned for each blimp; and learning on through a change of payload
//! or lift (adaptation).

use std::sync::Arc;

use blimp_baseline::DpPolicy;
use blimp_control::{Pd2T2, Pd2T2Gains};
use blimp_learn::gp_q::FitMode;
use blimp_learn::mc::{MonteCarloLearner, QFunction};
use blimp_plot::{curves_with_bands, time_series_with_panel, Band, BandAxes, Panel, Series};
use blimp_session::config::Config;
use blimp_session::controllers::dp_policy;
use blimp_session::controllers::thrust_model;
use blimp_session::presets::{self, Preset};
use blimp_session::tuning::{fly_scored, tune_pd2t2, TUNING_ITERATIONS};
use blimp_session::{
    dp_hold, hold_against_pd2t2, learn_online, pd2t2_hold, HoldProtocol, Holds, Schedule, TruthLog,
};
use rayon::prelude::*;

use crate::experiment::{Context, Outcome};
use crate::progress::SharedBar;
use crate::results::{
    AdaptCase, AdaptRow, AdaptSummary, FigureData, FigureResult, ParityCell, ParityRow,
    ParitySummary, VariantFigures, VariantRow, VariantsSummary,
};
use blimp_session::order::{median, percentile};
use blimp_session::outputs::{
    commands_beside_pd2t2, height_series, DrawnFlight, PD2T2_FIGURE_LABEL,
};

/// Learning times of the parity experiment, seconds (the grid: the
/// first two minutes closely, then the paper's 300 s).
const PARITY_TIMES_S: [f64; 6] = [30.0, 60.0, 90.0, 120.0, 180.0, 300.0];
/// Learning time of the variant runs (the paper's 300 s).
const VARIANT_SECONDS: f64 = 300.0;
/// "Within" means a hold ratio of at most this (the paper's "as efficient").
const WITHIN: f64 = 1.2;

/// Which learner a parity run flies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Learner {
    /// GP Monte Carlo with the default learner settings.
    GpDefault,
    /// GP Monte Carlo with the paper's (presets/paper.toml).
    GpPaper,
    /// Tabular Monte Carlo with the paper's learning constants.
    Tabular,
}

const LEARNERS: [Learner; 3] = [Learner::GpDefault, Learner::GpPaper, Learner::Tabular];

impl Learner {
    pub(crate) fn label(self) -> &'static str {
        match self {
            Learner::GpDefault => "GP Monte Carlo, learner under test",
            Learner::GpPaper => "GP Monte Carlo, paper preset",
            Learner::Tabular => "tabular Monte Carlo, paper preset",
        }
    }

    /// The blimp and task of `base` with this learner's settings.
    pub(crate) fn config(self, ctx: &Context, paper: &Config) -> Config {
        match self {
            Learner::GpDefault => presets::with_learner_of(ctx.config, ctx.learner),
            Learner::GpPaper | Learner::Tabular => presets::with_learner_of(ctx.config, paper),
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
    bar: &crate::progress::Progress,
) -> anyhow::Result<(f64, u32)> {
    let schedule = Schedule {
        seconds,
        seed,
        checkpoints: &[],
        keep_truth: false,
    };
    let (holds, collisions) = match learner {
        Learner::GpDefault | Learner::GpPaper => {
            let learner = config.learner(seed, FitMode::Deterministic)?;
            learn_then_hold(ctx, config, learner, schedule, bar)?
        }
        Learner::Tabular => {
            let learner = config.tabular_learner(seed)?;
            learn_then_hold(ctx, config, learner, schedule, bar)?
        }
    };
    Ok((holds.ratio(), collisions + holds.learned.collisions))
}

/// One learning flight of `mc`, then the frozen policy's hold against PD^2-T_2.
fn learn_then_hold<Q: QFunction>(
    ctx: &Context,
    config: &Config,
    mc: MonteCarloLearner<Q>,
    schedule: Schedule,
    bar: &crate::progress::Progress,
) -> anyhow::Result<(Holds, u32)> {
    let seed = schedule.seed;
    let mut progress = SharedBar::new(bar.clone());
    let run = learn_online(config, mc, ctx.reference, schedule, &mut [&mut progress])?;
    let mut frozen = run.learner;
    frozen.freeze();
    let holds = hold_against_pd2t2(config, &mut frozen, HoldProtocol::PAPER, seed)?;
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

/// The hold ratio to PD^2-T_2 against learning time, one band per
/// learner over `runs` runs: `quartile(learner, time)` is its 25th
/// percentile, median and 75th percentile at `times[time]`; and, if given,
/// the limit's ratio (lowest, median, highest over the runs) as a flat
/// band, since no learning time changes it. Drawn as `NAME.png` and
/// `NAME.svg`, titled `heading: ...`.
#[allow(clippy::too_many_arguments)] // one figure's parts, each named
pub(crate) fn draw_ratio_curves(
    ctx: &Context,
    name: &str,
    heading: &str,
    runs: usize,
    learners: &[Learner],
    times: &[f64],
    quartile: impl Fn(usize, usize) -> [f64; 3],
    limit: Option<[f64; 3]>,
    log_x: bool,
) -> anyhow::Result<()> {
    let mut bands: Vec<Band> = learners
        .iter()
        .enumerate()
        .map(|(l, learner)| {
            let q: Vec<[f64; 3]> = (0..times.len()).map(|t| quartile(l, t)).collect();
            Band {
                label: format!("{} (median, 25-75%)", learner.label()),
                x: times.to_vec(),
                mean: q.iter().map(|c| c[1]).collect(),
                lower: q.iter().map(|c| c[0]).collect(),
                upper: q.iter().map(|c| c[2]).collect(),
            }
        })
        .collect();
    if let Some([lowest, median, highest]) = limit {
        let flat = |value: f64| vec![value; times.len()];
        bands.push(Band {
            label: "the limit: model-predictive control on the true plant (median, range)"
                .to_string(),
            x: times.to_vec(),
            mean: flat(median),
            lower: flat(lowest),
            upper: flat(highest),
        });
    }
    let title = format!(
        "{heading}: hold RMS / {PD2T2_FIGURE_LABEL}'s after learning, median and quartiles over {runs} runs"
    );
    let y_label = format!("hold RMS ratio to {PD2T2_FIGURE_LABEL}");
    crate::figures::both_formats(ctx, name, |p, r| {
        curves_with_bands(
            p,
            r,
            &title,
            BandAxes {
                x_label: "learning time before the hold (s)",
                y_label: &y_label,
                log_x,
                reference: Some((1.0, "parity")),
            },
            &bands,
        )
    })?;
    Ok(())
}

/// Time to parity: the hold ratio to PD^2-T_2 after 30, 60, 90, 120, 180 and
/// 300 s of learning (or up to `--seconds`), median and interquartile band
/// over runs, for GP-MC with the default learner, GP-MC with the paper's and
/// tabular MC. A run of T seconds is the first T seconds of the same seeded
/// flight (the fits run in place at fixed points), so each point is that
/// flight frozen at T.
pub fn parity(ctx: &Context) -> anyhow::Result<Option<Outcome>> {
    let longest = ctx.seconds.unwrap_or(300.0);
    let mut times: Vec<f64> = PARITY_TIMES_S
        .iter()
        .copied()
        .filter(|t| *t < longest)
        .collect();
    times.push(longest);
    let paper = presets::PAPER.config()?;
    let configs: Vec<Config> = LEARNERS.iter().map(|l| l.config(ctx, &paper)).collect();
    let seeds = ctx.seeds();
    // A seed's flights: every learner after every learning time.
    let cells: Vec<(usize, usize)> = (0..LEARNERS.len())
        .flat_map(|l| (0..times.len()).map(move |t| (l, t)))
        .collect();
    let total: f64 = times.iter().sum::<f64>() * (LEARNERS.len() * ctx.flown()) as f64;
    let bar = ctx.bar("parity", total as u64);
    let runs = ctx.each_run("parity", &bar, |seed| -> anyhow::Result<Vec<(f64, u32)>> {
        cells
            .par_iter()
            .map(|&(l, t)| learn_and_hold(ctx, &configs[l], LEARNERS[l], times[t], seed, &bar))
            .collect()
    })?;
    bar.finish();
    let Some(runs) = runs else {
        return Ok(None);
    };
    // ratios[learner][time][run], in seed order.
    let mut ratios = vec![vec![Vec::with_capacity(seeds.len()); times.len()]; LEARNERS.len()];
    let mut collisions = vec![0u32; LEARNERS.len()];
    for outcomes in &runs {
        for (&(l, t), (ratio, c)) in cells.iter().zip(outcomes) {
            ratios[l][t].push(*ratio);
            collisions[l] += c;
        }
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
    draw_ratio_curves(
        ctx,
        "parity",
        "Time to parity",
        seeds.len(),
        &LEARNERS,
        &times,
        |l, t| {
            let c = rows[t].learners[l];
            [c.q25, c.median, c.q75]
        },
        None,
        false,
    )?;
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
        hold_seconds: HoldProtocol::PAPER.seconds,
        hold_start_m: HoldProtocol::PAPER.start_m,
        ratios,
        collisions,
    };
    Ok(Some(Outcome {
        name: "parity",
        result: FigureResult::Parity(FigureData { rows, summary }),
        claim: "(not in the paper) After 300 s the learned policy is as efficient as PD^2-T_2 (Sec. VI-C); how soon each learner gets there.",
        finding,
    }))
}

/// The variant blimps: the `[sim]` of each preset in `presets/blimps/` on
/// the configured task, learned by the learner under test for 300 s (or
/// `--seconds`), held against
/// PD^2-T_2 at its default gains and re-tuned for that blimp (the same
/// tuning as `blimp baseline tune-pd2t2 --config FILE`), and against the DP
/// solved for that blimp.
pub fn variants(ctx: &Context) -> anyhow::Result<Option<Outcome>> {
    let seconds = ctx.seconds.unwrap_or(VARIANT_SECONDS);
    let seeds = ctx.seeds();
    let bar = ctx.bar(
        "variants",
        (presets::BLIMPS.len() * ctx.flown()) as u64 * seconds as u64,
    );
    // Set up only where runs are flown: a merge reads the tuned gains from them.
    let setups: Vec<VariantSetup> = if ctx.flown() > 0 {
        presets::BLIMPS
            .iter()
            .map(|preset| VariantSetup::new(ctx, preset))
            .collect::<anyhow::Result<_>>()?
    } else {
        Vec::new()
    };
    let runs = ctx.each_run("variants", &bar, |seed| {
        setups
            .iter()
            .enumerate()
            .map(|(index, setup)| setup.fly(ctx, index, seconds, seed, &bar))
            .collect::<anyhow::Result<Vec<(VariantRow, Pd2T2Gains)>>>()
    })?;
    bar.finish();
    let Some(runs) = runs else {
        return Ok(None);
    };
    let mut rows = Vec::new();
    let mut figures = Vec::new();
    for (index, preset) in presets::BLIMPS.iter().enumerate() {
        let variant_rows: Vec<VariantRow> = runs.iter().map(|r| r[index].0).collect();
        let tuned = runs
            .first()
            .map(|r| r[index].1)
            .ok_or_else(|| anyhow::anyhow!("the variants experiment has no runs"))?;
        figures.push(variant_figures(preset, tuned, &variant_rows));
        rows.extend(variant_rows);
    }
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
        hold_seconds: HoldProtocol::PAPER.seconds,
        hold_start_m: HoldProtocol::PAPER.start_m,
        variants: figures,
    };
    Ok(Some(Outcome {
        name: "variants",
        result: FigureResult::Variants(FigureData { rows, summary }),
        claim: "(not in the paper) Model-free is the paper's whole claim: the learner is not tuned to one hull, so it learns on blimps no default was tuned for (target: median <= 1.2, worst <= 2.0 after 300 s, against PD^2-T_2 at default and re-tuned gains).",
        finding,
    }))
}

/// A variant blimp ready to fly: its configuration, PD^2-T_2 re-tuned for
/// it and the DP solved for it.
struct VariantSetup {
    config: Config,
    tuned: Pd2T2Gains,
    dp: Arc<DpPolicy>,
}

impl VariantSetup {
    fn new(ctx: &Context, preset: &Preset) -> anyhow::Result<VariantSetup> {
        // The variant's blimp; everything else (the DP grid, PD^2-T_2's
        // default gains, the task) as configured, and the default learner.
        let variant = preset.config()?;
        let config = presets::with_learner_of(
            &Config {
                sim: variant.sim,
                ..ctx.config.clone()
            },
            ctx.learner,
        );
        config.validate(preset.name)?;
        let tuned = tune_pd2t2(&config, config.pd2t2, TUNING_ITERATIONS)?.gains;
        let dp = Arc::new(dp_policy(&config, ctx.cache)?);
        Ok(VariantSetup { config, tuned, dp })
    }

    /// Learn on this blimp with `seed`, hold against PD^2-T_2 at both
    /// gains and the DP: the run's row, and the tuned gains it was held against.
    fn fly(
        &self,
        ctx: &Context,
        index: usize,
        seconds: f64,
        seed: u64,
        bar: &crate::progress::Progress,
    ) -> anyhow::Result<(VariantRow, Pd2T2Gains)> {
        let config = &self.config;
        let learner = config.learner(seed, FitMode::Deterministic)?;
        let schedule = Schedule {
            seconds,
            seed,
            checkpoints: &[],
            keep_truth: false,
        };
        let (holds, collisions) = learn_then_hold(ctx, config, learner, schedule, bar)?;
        let tuned_hold = pd2t2_hold(config, self.tuned, HoldProtocol::PAPER, seed)?;
        let dp_summary = dp_hold(config, &self.dp, HoldProtocol::PAPER, seed)?;
        let learned = holds.learned.rms_error_m;
        let row = VariantRow {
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
        };
        Ok((row, self.tuned))
    }
}

/// One variant's medians and worst cases over its runs.
fn variant_figures(preset: &Preset, tuned: Pd2T2Gains, rows: &[VariantRow]) -> VariantFigures {
    let column = |f: fn(&VariantRow) -> f64| rows.iter().map(f).collect::<Vec<_>>();
    // NaN-aware: an unscored hold counts as the worst.
    let worst = |f: fn(&VariantRow) -> f64| {
        column(f)
            .into_iter()
            .max_by(f64::total_cmp)
            .unwrap_or(f64::NAN)
    };
    VariantFigures {
        preset: preset.name.to_string(),
        tuned_gains: tuned,
        median_ratio_to_default_pd2t2: median(&column(|r| r.ratio_to_default_pd2t2)),
        worst_ratio_to_default_pd2t2: worst(|r| r.ratio_to_default_pd2t2),
        median_ratio_to_tuned_pd2t2: median(&column(|r| r.ratio_to_tuned_pd2t2)),
        worst_ratio_to_tuned_pd2t2: worst(|r| r.ratio_to_tuned_pd2t2),
        median_ratio_to_dp: median(&column(|r| r.ratio_to_dp)),
        median_settled_rms_m: median(&column(|r| r.learned_settled_rms_m)),
        collisions: rows.iter().map(|r| r.collisions).sum(),
    }
}

/// Exploring time of the adaptation experiment (the paper's 300 s of
/// learning), after which the greedy policy learns on.
const EXPLORE_UNTIL_S: f64 = 300.0;
/// Learning on greedily before the change, seconds: the error before it
/// (the recovery's yardstick) is the settled greedy policy's, not the
/// exploring one's, and it fills the 30 s window twice.
const SETTLE_S: f64 = 60.0;
/// When the blimp changes, seconds after switch-on.
const CHANGE_AT_S: f64 = EXPLORE_UNTIL_S + SETTLE_S;
/// The scored window after the change, seconds.
const SCORED_AFTER_S: f64 = 120.0;
/// Flown after the change, seconds: room to find the recovery.
const FLOWN_AFTER_S: f64 = 240.0;
/// The rolling window of the recovery time, seconds.
const RECOVERY_WINDOW_S: f64 = 30.0;
/// Recovered: the rolling RMS error within this factor of the one before.
const RECOVERED_WITHIN: f64 = 1.2;
/// The payload picked up, newtons (0.4 g: more than the default trim).
const PAYLOAD_STEP_N: f64 = -0.004;
/// The lift drift, newtons per second: -3 mN over the scored 120 s.
const LIFT_DRIFT_N_PER_S: f64 = -25e-6;

/// The changes of the adaptation experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Change {
    Payload,
    Drift,
}

impl Change {
    fn describe(self) -> String {
        match self {
            Change::Payload => {
                format!("a payload step of {PAYLOAD_STEP_N} N at {CHANGE_AT_S:.0} s")
            }
            Change::Drift => format!(
                "a lift drift of {:.0} uN/s from {CHANGE_AT_S:.0} s (in 1 s steps)",
                LIFT_DRIFT_N_PER_S * 1e6
            ),
        }
    }

    /// `config` with this change added to its scenario.
    fn applied(self, config: &Config) -> Config {
        let mut changed = config.clone();
        let steps = &mut changed.sim.scenario.payload_steps;
        match self {
            Change::Payload => steps.push(blimp_sim::config::PayloadStep {
                t_s: CHANGE_AT_S,
                delta_lift_n: PAYLOAD_STEP_N,
            }),
            Change::Drift => {
                steps.extend(
                    (0..FLOWN_AFTER_S as u32).map(|k| blimp_sim::config::PayloadStep {
                        t_s: CHANGE_AT_S + f64::from(k),
                        delta_lift_n: LIFT_DRIFT_N_PER_S,
                    }),
                )
            }
        }
        changed
    }
}

/// Height errors over time of a flight's log.
fn errors(log: &TruthLog, target_m: f64) -> (Vec<f64>, Vec<f64>) {
    let (t, h) = log.heights();
    (t, h.iter().map(|h| h - target_m).collect())
}

/// RMS of the errors with `from <= t < to` (NaN if none).
fn rms_between(t: &[f64], e: &[f64], from: f64, to: f64) -> f64 {
    let window: Vec<f64> = t
        .iter()
        .zip(e)
        .filter(|(t, _)| **t >= from && **t < to)
        .map(|(_, e)| e * e)
        .collect();
    if window.is_empty() {
        return f64::NAN;
    }
    (window.iter().sum::<f64>() / window.len() as f64).sqrt()
}

/// Seconds from the change until the first rolling window wholly after it
/// whose RMS error is within [`RECOVERED_WITHIN`] of `before_rms`.
fn recovery_s(t: &[f64], e: &[f64], before_rms: f64) -> Option<f64> {
    // Prefix sums of e^2 make every window O(1).
    let mut prefix = Vec::with_capacity(e.len() + 1);
    prefix.push(0.0);
    for x in e {
        prefix.push(prefix.last().copied().unwrap_or(0.0) + x * x);
    }
    let start = t.iter().position(|t| *t >= CHANGE_AT_S)?;
    let mut first = start;
    for last in start..t.len() {
        while t[last] - t[first] >= RECOVERY_WINDOW_S {
            first += 1;
        }
        let full = t[last] - CHANGE_AT_S >= RECOVERY_WINDOW_S;
        let n = (last + 1 - first) as f64;
        let rms = ((prefix[last + 1] - prefix[first]) / n).sqrt();
        if full && rms <= RECOVERED_WITHIN * before_rms {
            return Some(t[last] - CHANGE_AT_S);
        }
    }
    None
}

/// Adaptation: the learner under test learns for 300 s, learns on greedily
/// for a minute, then the blimp picks up a payload of 0.004 N (or,
/// separately, starts losing lift at 25 uN/s) and it learns on through the
/// change; PD^2-T_2 flies the same flight on the same disturbances. Scored
/// over the 120 s after the change, with the recovery time of each.
pub fn adapt(ctx: &Context) -> anyhow::Result<Option<Outcome>> {
    let seeds = ctx.seeds();
    let changes = [Change::Payload, Change::Drift];
    let seconds = CHANGE_AT_S + FLOWN_AFTER_S;
    let bar = ctx.bar(
        "adapt",
        (changes.len() * ctx.flown()) as u64 * seconds as u64,
    );
    let base = presets::with_learner_of(ctx.config, ctx.learner);
    let target = base.flight.target_m;
    let fly_case =
        |case: usize, seed: u64| -> anyhow::Result<(AdaptRow, DrawnFlight, DrawnFlight)> {
            // Exploring stops a minute before the change: what is scored
            // before and after it is the greedy policy, learning on from its
            // own experience.
            let mut config = changes[case].applied(&base);
            config.epsilon.explore_until_s = EXPLORE_UNTIL_S;
            let mc = config.learner(seed, FitMode::Deterministic)?;
            let mut progress = SharedBar::new(bar.clone());
            let schedule = Schedule {
                seconds,
                seed,
                checkpoints: &[],
                keep_truth: true,
            };
            let run = learn_online(&config, mc, ctx.reference, schedule, &mut [&mut progress])?;
            let learned_log = run.truth.unwrap_or_default();
            let mut pd = Pd2T2::new(
                config.pd2t2,
                thrust_model(&config),
                1.0 / config.sim.sensor.rate_hz,
            );
            let mut pd_log = TruthLog::default();
            fly_scored(&config, &mut pd, seconds, seed, &mut [&mut pd_log])?;
            let (t, e) = errors(&learned_log, target);
            let (pt, pe) = errors(&pd_log, target);
            let before = rms_between(&t, &e, CHANGE_AT_S - RECOVERY_WINDOW_S, CHANGE_AT_S);
            let pd_before = rms_between(&pt, &pe, CHANGE_AT_S - RECOVERY_WINDOW_S, CHANGE_AT_S);
            let after = rms_between(&t, &e, CHANGE_AT_S, CHANGE_AT_S + SCORED_AFTER_S);
            let pd_after = rms_between(&pt, &pe, CHANGE_AT_S, CHANGE_AT_S + SCORED_AFTER_S);
            let row = AdaptRow {
                case,
                seed,
                learned_before_rms_m: before,
                pd2t2_before_rms_m: pd_before,
                ratio_before: before / pd_before,
                learned_after_rms_m: after,
                pd2t2_after_rms_m: pd_after,
                ratio_after: after / pd_after,
                learned_recovery_s: recovery_s(&t, &e, before),
                pd2t2_recovery_s: recovery_s(&pt, &pe, pd_before),
                collisions: run.collisions,
            };
            Ok((row, DrawnFlight::of(&learned_log), DrawnFlight::of(&pd_log)))
        };
    let runs = ctx.each_run("adapt", &bar, |seed| {
        (0..changes.len())
            .into_par_iter()
            .map(|case| fly_case(case, seed))
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    bar.finish();
    let Some(runs) = runs else {
        return Ok(None);
    };
    // Case by case, each over the seeds (the flights move, not copied).
    let mut by_case: Vec<Vec<(AdaptRow, DrawnFlight, DrawnFlight)>> = changes
        .iter()
        .map(|_| Vec::with_capacity(runs.len()))
        .collect();
    for run in runs {
        for (case, flight) in run.into_iter().enumerate() {
            by_case[case].push(flight);
        }
    }
    let flown: Vec<(AdaptRow, DrawnFlight, DrawnFlight)> = by_case.into_iter().flatten().collect();
    let rows: Vec<AdaptRow> = flown.iter().map(|(r, _, _)| *r).collect();
    let cases: Vec<AdaptCase> = changes
        .iter()
        .enumerate()
        .map(|(c, change)| {
            let of: Vec<&AdaptRow> = rows.iter().filter(|r| r.case == c).collect();
            let ratios: Vec<f64> = of.iter().map(|r| r.ratio_after).collect();
            let before: Vec<f64> = of.iter().map(|r| r.ratio_before).collect();
            let recoveries: Vec<f64> = of.iter().filter_map(|r| r.learned_recovery_s).collect();
            AdaptCase {
                change: change.describe(),
                median_ratio_before: median(&before),
                median_ratio_after: median(&ratios),
                worst_ratio_after: ratios
                    .iter()
                    .copied()
                    .max_by(f64::total_cmp)
                    .unwrap_or(f64::NAN),
                recovered: recoveries.len(),
                median_recovery_s: (!recoveries.is_empty()).then(|| median(&recoveries)),
                collisions: of.iter().map(|r| r.collisions).sum(),
            }
        })
        .collect();
    // Draw the payload case's median run around the change.
    let payload: Vec<usize> = (0..flown.len()).filter(|i| flown[*i].0.case == 0).collect();
    let mut by_ratio = payload.clone();
    by_ratio.sort_by(|a, b| flown[*a].0.ratio_after.total_cmp(&flown[*b].0.ratio_after));
    if let Some(&shown) = by_ratio.get(by_ratio.len().saturating_sub(1) / 2) {
        let (row, learned, pd) = &flown[shown];
        let from = CHANGE_AT_S - 60.0;
        let window = |s: Series| {
            let (t_s, values) = s
                .t_s
                .iter()
                .zip(&s.values)
                .filter(|(t, _)| **t >= from)
                .map(|(t, v)| (*t, *v))
                .unzip();
            Series { t_s, values, ..s }
        };
        let heights = [
            window(height_series(learned, "learning on")),
            window(height_series(pd, PD2T2_FIGURE_LABEL)),
        ];
        let commands: Vec<Series> = commands_beside_pd2t2(learned, "learning on", pd)
            .into_iter()
            .map(window)
            .collect();
        let title = format!(
            "{} (seed {}, the median of {} runs): learning on vs {PD2T2_FIGURE_LABEL}",
            changes[0].describe(),
            row.seed,
            payload.len()
        );
        crate::figures::both_formats(ctx, "adapt", |p, r| {
            time_series_with_panel(
                p,
                r,
                &title,
                Panel {
                    y_label: "height (m)",
                    series: &heights,
                    reference: Some((target, "target")),
                },
                Panel {
                    y_label: "command",
                    series: &commands,
                    reference: None,
                },
            )
        })?;
    }
    let finding = cases
        .iter()
        .map(|c| {
            format!(
                "{}: median ratio to PD^2-T_2 over the next {SCORED_AFTER_S:.0} s {:.2} (worst {:.2}; target <= 1.3; over the {RECOVERY_WINDOW_S:.0} s before the change {:.2}), recovered in {}/{} runs{}, {} collisions",
                c.change,
                c.median_ratio_after,
                c.worst_ratio_after,
                c.median_ratio_before,
                c.recovered,
                seeds.len(),
                c.median_recovery_s
                    .map_or(String::new(), |s| format!(" (median {s:.0} s)")),
                c.collisions
            )
        })
        .collect::<Vec<_>>()
        .join("; ");
    let summary = AdaptSummary {
        runs: seeds.len(),
        seeds,
        explored_until_s: Some(EXPLORE_UNTIL_S),
        change_at_s: CHANGE_AT_S,
        flown_after_s: FLOWN_AFTER_S,
        cases,
    };
    Ok(Some(Outcome {
        name: "adapt",
        result: FigureResult::Adapt(FigureData { rows, summary }),
        claim: "(Sec. I) The blimp adapts its behaviour to the current properties of the environment and its own dynamics, such as the amount of helium in the envelope; the paper relearns from scratch, here the learner learns on through the change.",
        finding,
    }))
}
