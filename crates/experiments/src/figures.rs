//! The five experiments of the paper's Section VI, one function each (the
//! ones beyond the paper are in [`crate::beyond`]).

use blimp_flight::metrics::HoldSummary;
use blimp_learn::gp_q::{FitMode, GpQ};
use blimp_learn::mc::{MonteCarloLearner, QFunction};
use blimp_learn::tabular::TabularQ;
use blimp_plot::{
    curves_with_bands, png_and_svg, policy_heatmaps, time_series_with_panel, Band, BandAxes,
    Heatmap, Panel, Resolution, Series,
};
use serde::{Deserialize, Serialize};

use blimp_session::{
    hold_against_pd2t2, learn_online, CurvePoint, HoldProtocol, OnlineRun, Schedule,
};

use crate::experiment::{Context, Outcome, SINGLE_RUN};
use crate::progress::SharedBar;
use crate::results::{
    Fig2Row, Fig2Summary, Fig3Row, Fig3Summary, Fig4Row, Fig4Summary, Fig5Row, Fig5Summary,
    Fig6Row, Fig6Summary, FigureData, FigureResult, ShownHold,
};
use crate::stats::{mean_ci, welch_less};
use blimp_baseline::{
    unvisited_policy_error, visited_policy_error, visits_on_grid, weighted_policy_error,
};
use blimp_session::order::median;
use blimp_session::outputs::{
    commands_beside_pd2t2, height_series, policy_grid, DrawnFlight, PD2T2_FIGURE_LABEL,
};

/// Confidence level of the bands and intervals.
const LEVEL: f64 = 0.95;
/// Significance level of the fig2 comparison (paper, Sec. VI-A).
const ALPHA: f64 = 0.05;
/// Default learning time of fig2 (paper: plotted to 50,000 s).
const FIG2_SECONDS: f64 = 50_000.0;
/// Default learning time of fig3 (paper: the first minutes online).
const FIG3_SECONDS: f64 = 600.0;
/// Learning time of figs 4-6 (paper: "this run, which lasted 300 seconds").
const SHORT_SECONDS: f64 = 300.0;
/// fig3's checkpoint spacing, seconds.
const FIG3_EVERY_S: f64 = 15.0;

fn gp_learner(
    ctx: &Context,
    seed: u64,
    refit_every: Option<u64>,
) -> anyhow::Result<MonteCarloLearner<GpQ>> {
    let Some(every) = refit_every else {
        return Ok(ctx.config.learner(seed, FitMode::Deterministic)?);
    };
    let mut config = ctx.config.clone();
    config.gp.refit_every_returns = every;
    Ok(config.learner(seed, FitMode::Deterministic)?)
}

/// One GP learning run with the configured learner, seeded by the schedule.
fn learn_gp(
    ctx: &Context,
    schedule: Schedule,
    bar: &crate::progress::Progress,
) -> anyhow::Result<OnlineRun<GpQ>> {
    let learner = gp_learner(ctx, schedule.seed, None)?;
    let mut progress = SharedBar::new(bar.clone());
    Ok(learn_online(
        ctx.config,
        learner,
        ctx.reference,
        schedule,
        &mut [&mut progress],
    )?)
}

fn tabular_learner(ctx: &Context, seed: u64) -> anyhow::Result<MonteCarloLearner<TabularQ>> {
    Ok(ctx.config.tabular_learner(seed)?)
}

/// 1-2-5 steps from 100 s, then every 10,000 s, up to and including `seconds`.
pub fn fig2_checkpoints(seconds: f64) -> Vec<f64> {
    let mut marks: Vec<f64> = [1.0, 2.0, 5.0]
        .iter()
        .flat_map(|m| (2..5).map(move |e| m * 10f64.powi(e)))
        .chain(
            (1..)
                .map(|k| 10_000.0 * f64::from(k))
                .take_while(|t| *t <= seconds),
        )
        .filter(|t| *t < seconds)
        .collect();
    marks.push(seconds);
    marks.sort_by(f64::total_cmp);
    marks.dedup();
    marks
}

fn errors(run_curve: &[CurvePoint]) -> Vec<f64> {
    run_curve.iter().map(|p| p.policy_error).collect()
}

/// The mean of the policy errors at each abscissa with its t-interval,
/// clipped at 0 below: a policy error is a sum of squares, and a symmetric
/// interval of a few skewed runs can reach below zero (the report says so).
fn band(label: &str, x: &[f64], per_run: &[Vec<f64>]) -> (Band, Vec<f64>) {
    let cis: Vec<_> = (0..x.len())
        .map(|i| {
            let column: Vec<f64> = per_run.iter().map(|r| r[i]).collect();
            mean_ci(&column, LEVEL)
        })
        .collect();
    (
        Band {
            label: label.into(),
            x: x.to_vec(),
            mean: cis.iter().map(|c| c.mean).collect(),
            lower: cis.iter().map(|c| c.lower.max(0.0)).collect(),
            upper: cis.iter().map(|c| c.upper).collect(),
        },
        cis.iter().map(|c| c.mean).collect(),
    )
}

/// NAME.png at the context's resolution and NAME.svg in its output folder.
pub(crate) fn both_formats(
    ctx: &Context,
    name: &str,
    draw: impl Fn(&std::path::Path, Resolution) -> Result<(), blimp_plot::PlotError>,
) -> anyhow::Result<()> {
    png_and_svg(&ctx.out.join(name), ctx.resolution, draw)?;
    Ok(())
}

/// One seed of Fig. 2: the policy error of each learner at the
/// checkpoints, uniform over the grid and weighted by the states either
/// learner visited on the seed.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Fig2Run {
    gp: Vec<f64>,
    tabular: Vec<f64>,
    gp_weighted: Vec<f64>,
    tabular_weighted: Vec<f64>,
}

/// One learner's flight of a Fig. 2 seed: its curve, the greedy actions
/// at each point, and its visits on the grid.
struct Fig2Flight {
    errors: Vec<f64>,
    policies: Vec<Vec<f64>>,
    visits: Vec<f64>,
}

impl Fig2Flight {
    /// Fly `learner` on the schedule and keep what Fig. 2 reads of it.
    fn flown<Q: QFunction>(
        ctx: &Context,
        learner: MonteCarloLearner<Q>,
        schedule: Schedule,
        watchers: &mut [&mut dyn blimp_flight::FlightObserver],
    ) -> anyhow::Result<Fig2Flight> {
        let run = learn_online(ctx.config, learner, ctx.reference, schedule, watchers)?;
        Ok(Fig2Flight {
            errors: errors(&run.curve),
            visits: visits_on_grid(run.decisions.iter().map(|d| d.state)),
            policies: run.policies,
        })
    }

    fn weighted(&self, reference: &[f64], visits: &[f64]) -> Vec<f64> {
        self.policies
            .iter()
            .map(|a| weighted_policy_error(reference, a, visits).unwrap_or(f64::NAN))
            .collect()
    }
}

/// Fig. 2: GP Monte Carlo vs tabular Monte Carlo over long runs (`None` in
/// a shard: its runs are written for the merge).
pub fn fig2(ctx: &Context) -> anyhow::Result<Option<Outcome>> {
    let seconds = ctx.seconds.unwrap_or(FIG2_SECONDS);
    let checkpoints = fig2_checkpoints(seconds);
    let seeds = ctx.seeds();
    let bar = ctx.bar("fig2", 2 * ctx.flown() as u64 * seconds as u64);
    let fly = |seed: u64, gp: bool| -> anyhow::Result<Fig2Flight> {
        let schedule = Schedule {
            seconds,
            seed,
            checkpoints: &checkpoints,
            keep_truth: false,
        };
        let mut progress = SharedBar::new(bar.clone());
        let watchers: &mut [&mut dyn blimp_flight::FlightObserver] = &mut [&mut progress];
        if gp {
            let learner = gp_learner(ctx, seed, Some(ctx.fig2_refit_every))?;
            Fig2Flight::flown(ctx, learner, schedule, watchers)
        } else {
            Fig2Flight::flown(ctx, tabular_learner(ctx, seed)?, schedule, watchers)
        }
    };
    let runs = ctx.each_run("fig2", &bar, |seed| {
        // The two learners of a seed are independent: fly them side by side.
        let (gp, tabular) = rayon::join(|| fly(seed, true), || fly(seed, false));
        let (gp, tabular) = (gp?, tabular?);
        // One weighting for both: the states either of them visited.
        let visits: Vec<f64> = gp
            .visits
            .iter()
            .zip(&tabular.visits)
            .map(|(a, b)| a + b)
            .collect();
        Ok(Fig2Run {
            gp_weighted: gp.weighted(ctx.reference, &visits),
            tabular_weighted: tabular.weighted(ctx.reference, &visits),
            gp: gp.errors,
            tabular: tabular.errors,
        })
    })?;
    bar.finish();
    let Some(runs) = runs else {
        return Ok(None);
    };
    let gp_weighted: Vec<Vec<f64>> = runs.iter().map(|r| r.gp_weighted.clone()).collect();
    let tab_weighted: Vec<Vec<f64>> = runs.iter().map(|r| r.tabular_weighted.clone()).collect();
    let (gp_runs, tab_runs): (Vec<Vec<f64>>, Vec<Vec<f64>>) =
        runs.into_iter().map(|r| (r.gp, r.tabular)).unzip();
    let column = |runs: &[Vec<f64>], i: usize| -> Vec<f64> { runs.iter().map(|r| r[i]).collect() };
    let mean_at = |runs: &[Vec<f64>], i: usize| mean_ci(&column(runs, i), LEVEL).mean;
    let p_weighted: Vec<Option<f64>> = (0..checkpoints.len())
        .map(|i| welch_less(&column(&gp_weighted, i), &column(&tab_weighted, i)))
        .collect();
    let gp_label = format!("GP Monte Carlo ({})", ctx.config_name);
    let (gp_band, gp_mean) = band(&gp_label, &checkpoints, &gp_runs);
    let (tab_band, tab_mean) = band("tabular Monte Carlo", &checkpoints, &tab_runs);
    let p_values: Vec<Option<f64>> = (0..checkpoints.len())
        .map(|i| {
            let g: Vec<f64> = gp_runs.iter().map(|r| r[i]).collect();
            let t: Vec<f64> = tab_runs.iter().map(|r| r[i]).collect();
            welch_less(&g, &t)
        })
        .collect();
    let better: Vec<bool> = p_values
        .iter()
        .map(|p| p.is_some_and(|p| p < ALPHA))
        .collect();
    let rows: Vec<Fig2Row> = (0..checkpoints.len())
        .map(|i| Fig2Row {
            t_s: checkpoints[i],
            gp_mean_error: gp_band.mean[i],
            gp_ci_low: gp_band.lower[i],
            gp_ci_high: gp_band.upper[i],
            tabular_mean_error: tab_band.mean[i],
            tabular_ci_low: tab_band.lower[i],
            tabular_ci_high: tab_band.upper[i],
            p_value: p_values[i],
            gp_significantly_better: better[i],
            gp_mean_error_visit_weighted: mean_at(&gp_weighted, i),
            tabular_mean_error_visit_weighted: mean_at(&tab_weighted, i),
            p_value_visit_weighted: p_weighted[i],
        })
        .collect();
    let title = format!(
        "Policy error vs DP, mean and 95% CI over {} runs (paper, Fig. 2)",
        seeds.len()
    );
    let curves_drawn = [gp_band.clone(), tab_band.clone()];
    let log_x = checkpoints.first().is_some_and(|c| *c > 0.0);
    both_formats(ctx, "fig2", |p, r| {
        curves_with_bands(
            p,
            r,
            &title,
            BandAxes {
                x_label: "learning time (s)",
                y_label: "sum of squared action differences",
                log_x,
                reference: None,
            },
            &curves_drawn,
        )
    })?;
    let below_everywhere = gp_mean.iter().zip(&tab_mean).all(|(g, t)| g < t);
    let listed = |pick: bool| -> String {
        let times: Vec<String> = checkpoints
            .iter()
            .zip(&better)
            .filter(|(_, b)| **b == pick)
            .map(|(t, _)| format!("{t:.0}"))
            .collect();
        if times.is_empty() {
            "none".into()
        } else {
            format!("{} s", times.join(", "))
        }
    };
    let weighted_below = rows
        .iter()
        .filter(|r| r.gp_mean_error_visit_weighted < r.tabular_mean_error_visit_weighted)
        .count();
    let weighted_better = p_weighted
        .iter()
        .filter(|p| p.is_some_and(|p| p < ALPHA))
        .count();
    let finding = format!(
        "GP-MC's mean error is {} tabular MC's at every checkpoint to {seconds:.0} s ({:.1} vs {:.1} at the end); significantly lower (one-sided Welch, alpha 0.05) at {} of {} checkpoints ({}), not at {}; weighted by the states either learner visited, below at {weighted_below} and significantly at {weighted_better} of {} ({:.1} vs {:.1} at the end)",
        if below_everywhere { "below" } else { "NOT below" },
        gp_mean.last().copied().unwrap_or(f64::NAN),
        tab_mean.last().copied().unwrap_or(f64::NAN),
        better.iter().filter(|b| **b).count(),
        checkpoints.len(),
        listed(true),
        listed(false),
        checkpoints.len(),
        rows.last().map_or(f64::NAN, |r| r.gp_mean_error_visit_weighted),
        rows.last().map_or(f64::NAN, |r| r.tabular_mean_error_visit_weighted),
    );
    let summary = Fig2Summary {
        runs: seeds.len(),
        seeds,
        seconds,
        gp_refit_every_returns: ctx.fig2_refit_every,
        checkpoints_s: checkpoints,
        gp_mean_error: gp_mean,
        tabular_mean_error: tab_mean,
        p_values,
        gp_significantly_better: better,
        gp_below_tabular_everywhere: below_everywhere,
        gp_errors_per_run: gp_runs,
        tabular_errors_per_run: tab_runs,
        gp_visit_weighted_errors_per_run: gp_weighted,
        tabular_visit_weighted_errors_per_run: tab_weighted,
    };
    Ok(Some(Outcome {
        name: "fig2",
        result: FigureResult::Fig2(FigureData { rows, summary }),
        claim: "GP-MC converges significantly (alpha = 0.05) faster and gives a significantly better policy up to 50,000 s; the tabular error never falls below GP's up to 1,000,000 s.",
        finding,
    }))
}

/// One run's learning curve under the three policy-error metrics.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub(crate) struct MetricCurves {
    /// The paper's: uniform over the grid.
    pub uniform: Vec<f64>,
    /// Weighted by how often the run was at each grid state.
    pub visit_weighted: Vec<f64>,
    /// Uniform over the grid states the run visited at all.
    pub visited: Vec<f64>,
    /// Uniform over the grid states it never visited.
    pub unvisited: Vec<f64>,
    /// The share of the grid's states the run visited.
    pub visited_share: f64,
}

impl MetricCurves {
    /// The three metrics at each of `run`'s curve points, the visits those
    /// of the whole run (every decision's state): one weighting per run,
    /// so its curve shows the policy improving, not the weights moving.
    pub(crate) fn of<Q>(run: &OnlineRun<Q>, reference: &[f64]) -> MetricCurves {
        let visits = visits_on_grid(run.decisions.iter().map(|d| d.state));
        let nan = |e: Option<f64>| e.unwrap_or(f64::NAN);
        MetricCurves {
            uniform: errors(&run.curve),
            visit_weighted: run
                .policies
                .iter()
                .map(|a| nan(weighted_policy_error(reference, a, &visits)))
                .collect(),
            visited: run
                .policies
                .iter()
                .map(|a| nan(visited_policy_error(reference, a, &visits)))
                .collect(),
            unvisited: run
                .policies
                .iter()
                .map(|a| nan(unvisited_policy_error(reference, a, &visits)))
                .collect(),
            visited_share: visits.iter().filter(|w| **w > 0.0).count() as f64 / visits.len() as f64,
        }
    }
}

/// Fig. 3: the online learning curve over the first minutes (`None` in a
/// shard), under the paper's uniform metric and, beside it, weighted by
/// the states the learner visited and on those states alone.
pub fn fig3(ctx: &Context) -> anyhow::Result<Option<Outcome>> {
    let seconds = ctx.seconds.unwrap_or(FIG3_SECONDS);
    let checkpoints: Vec<f64> = (0..)
        .map(|k| f64::from(k) * FIG3_EVERY_S)
        .take_while(|t| *t < seconds)
        .collect();
    let seeds = ctx.seeds();
    let bar = ctx.bar("fig3", ctx.flown() as u64 * seconds as u64);
    let runs = ctx.each_run("fig3", &bar, |seed| -> anyhow::Result<MetricCurves> {
        let run = learn_gp(
            ctx,
            Schedule {
                seconds,
                seed,
                checkpoints: &checkpoints,
                keep_truth: false,
            },
            &bar,
        )?;
        Ok(MetricCurves::of(&run, ctx.reference))
    })?;
    bar.finish();
    let Some(runs) = runs else {
        return Ok(None);
    };
    let mut times = checkpoints.clone();
    times.push(seconds);
    let uniform: Vec<Vec<f64>> = runs.iter().map(|r| r.uniform.clone()).collect();
    let weighted: Vec<Vec<f64>> = runs.iter().map(|r| r.visit_weighted.clone()).collect();
    let visited: Vec<Vec<f64>> = runs.iter().map(|r| r.visited.clone()).collect();
    let unvisited: Vec<Vec<f64>> = runs.iter().map(|r| r.unvisited.clone()).collect();
    let (curve, means) = band(
        &format!("uniform grid (paper), {}", ctx.config_name),
        &times,
        &uniform,
    );
    let (weighted_curve, weighted_means) = band("weighted by visits", &times, &weighted);
    let (visited_curve, visited_means) = band("visited states only", &times, &visited);
    let (_, unvisited_means) = band("states never visited", &times, &unvisited);
    let rows: Vec<Fig3Row> = (0..times.len())
        .map(|i| Fig3Row {
            t_s: times[i],
            mean_error: curve.mean[i],
            ci_low: curve.lower[i],
            ci_high: curve.upper[i],
            mean_error_visit_weighted: weighted_means[i],
            mean_error_visited: visited_means[i],
            mean_error_unvisited: unvisited_means[i],
        })
        .collect();
    let title = format!(
        "Online learning curve, mean and 95% CI over {} runs (paper, Fig. 3)",
        seeds.len()
    );
    let drawn = [curve.clone(), weighted_curve, visited_curve];
    both_formats(ctx, "fig3", |p, r| {
        curves_with_bands(
            p,
            r,
            &title,
            BandAxes {
                x_label: "time since switch-on (s)",
                y_label: "policy error vs DP",
                log_x: false,
                reference: None,
            },
            &drawn,
        )
    })?;
    let visited_share = runs.iter().map(|r| r.visited_share).sum::<f64>() / runs.len() as f64;
    let finding = format!(
        "mean policy error {}; weighted by the states visited {}; on the visited states alone {}; on the {:.0}% of the grid's states never visited {}",
        fig3_course(&times, &means, seconds),
        fig3_course(&times, &weighted_means, seconds),
        fig3_course(&times, &visited_means, seconds),
        100.0 * (1.0 - visited_share),
        fig3_course(&times, &unvisited_means, seconds),
    );
    let summary = Fig3Summary {
        runs: seeds.len(),
        seeds,
        seconds,
        errors_per_run: uniform,
        visit_weighted_errors_per_run: weighted,
        visited_errors_per_run: visited,
        unvisited_errors_per_run: unvisited,
        visited_share,
    };
    Ok(Some(Outcome {
        name: "fig3",
        result: FigureResult::Fig3(FigureData { rows, summary }),
        claim: "A good policy is learned after only a few states have been visited; unstable at first, the learning rate stabilises and converges quickly close to the base-line policy.",
        finding,
    }))
}

/// A metric's mean at switch-on, after 60 and 180 s (those the run reached)
/// and at the end, with the end as a share of the start.
fn fig3_course(times: &[f64], means: &[f64], seconds: f64) -> String {
    let at = |t: f64| {
        times
            .iter()
            .position(|x| *x >= t)
            .map_or(f64::NAN, |i| means[i])
    };
    let start = means.first().copied().unwrap_or(f64::NAN);
    let end = means.last().copied().unwrap_or(f64::NAN);
    let marks: String = [60.0, 180.0]
        .iter()
        .filter(|t| **t < seconds)
        .map(|t| format!("{:.1} after {t:.0} s, ", at(*t)))
        .collect();
    format!(
        "{start:.1} at switch-on, {marks}{end:.1} after {seconds:.0} s ({:.0}% of the start)",
        100.0 * end / start
    )
}

/// The one learning run figures 4 and 5 show, as they show it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SingleRun {
    seed: u64,
    seconds: f64,
    /// Fig. 4's rows: every decision with the true height at its time.
    decisions: Vec<Fig4Row>,
    /// The true height at every tick.
    flight: DrawnFlight,
    /// Contacts while learning.
    collisions: u32,
    /// The greedy action over [`policy_grid`] (d outer, v inner).
    greedy: Vec<f64>,
    /// Policy error vs DP at the end of learning.
    #[serde(with = "blimp_core::nan_as_null")]
    policy_error: f64,
}

/// Learn once (seed = the first seed) for figures 4 and 5 (`None` in a shard).
pub fn single_run(ctx: &Context) -> anyhow::Result<Option<SingleRun>> {
    let seconds = ctx.seconds.unwrap_or(SHORT_SECONDS);
    let bar = ctx.bar("fig4/5", ctx.flown_of(1) as u64 * seconds as u64);
    let runs = ctx.each_run_of(SINGLE_RUN, &[ctx.seed], &bar, |seed| {
        let run = learn_gp(
            ctx,
            Schedule {
                seconds,
                seed,
                checkpoints: &[],
                keep_truth: true,
            },
            &bar,
        )?;
        let truth = run
            .truth
            .as_ref()
            .ok_or_else(|| anyhow::anyhow!("the fig4 run kept no ticks"))?;
        let target = ctx.config.flight.target_m;
        let mut ticks = truth.ticks.iter().peekable();
        let mut decisions = Vec::with_capacity(run.decisions.len());
        for d in &run.decisions {
            let mut at = None;
            while let Some(t) = ticks.next_if(|t| t.t_s <= d.t_s + 1e-9) {
                at = Some(t);
            }
            let height = at.and_then(|t| t.truth).map_or(f64::NAN, |x| x.height_m);
            decisions.push(Fig4Row {
                t_s: d.t_s,
                true_height_m: height,
                est_height_m: d.state[0] + target,
                action: d.action,
                epsilon: d.epsilon,
                random: d.random,
            });
        }
        let (d, v) = policy_grid();
        Ok(SingleRun {
            seed,
            seconds,
            decisions,
            flight: DrawnFlight::of(truth),
            collisions: run.collisions,
            greedy: d
                .iter()
                .flat_map(|di| v.iter().map(|vj| run.learner.greedy(*di, *vj)))
                .collect(),
            policy_error: run.curve.last().map_or(f64::NAN, |p| p.policy_error),
        })
    })?;
    bar.finish();
    Ok(runs.and_then(|mut runs| runs.pop()))
}

/// Fig. 4: altitude of one learning run, epsilon beneath.
pub fn fig4(ctx: &Context, single: &SingleRun) -> anyhow::Result<Outcome> {
    let target = ctx.config.flight.target_m;
    let rows = single.decisions.clone();
    let series = [height_series(&single.flight, "height")];
    let epsilon = [Series::new(
        "epsilon",
        rows.iter().map(|r| r.t_s).collect(),
        rows.iter().map(|r| r.epsilon).collect(),
    )];
    both_formats(ctx, "fig4", |p, r| {
        time_series_with_panel(
            p,
            r,
            &format!(
                "Learning to hold {target} m from switch-on, seed {} (paper, Fig. 4)",
                single.seed
            ),
            Panel {
                y_label: "height (m)",
                series: &series,
                reference: Some((target, "target")),
            },
            Panel {
                y_label: "epsilon",
                series: &epsilon,
                reference: None,
            },
        )
    })?;
    let last_minute: Vec<f64> = rows
        .iter()
        .filter(|r| r.t_s >= single.seconds - 60.0 && r.true_height_m.is_finite())
        .map(|r| (r.true_height_m - target).powi(2))
        .collect();
    let rms_last_minute =
        (last_minute.iter().sum::<f64>() / last_minute.len().max(1) as f64).sqrt();
    let random_share = rows.iter().filter(|r| r.random).count() as f64 / rows.len().max(1) as f64;
    let finding = format!(
        "seed {}: {} collisions in {:.0} s; height RMS error over the last 60 s {rms_last_minute:.3} m; {:.0}% of actions random",
        single.seed,
        single.collisions,
        single.seconds,
        100.0 * random_share
    );
    let summary = Fig4Summary {
        seed: single.seed,
        seconds: single.seconds,
        collisions: single.collisions,
        rms_error_last_60s_m: rms_last_minute,
        random_action_share: random_share,
    };
    Ok(Outcome {
        name: "fig4",
        result: FigureResult::Fig4(FigureData { rows, summary }),
        claim: "At the beginning the blimp explores the states; with descending epsilon it gradually exploits the current policy and finally stabilises at the goal of 2 m.",
        finding,
    })
}

/// Fig. 5: the learned policy of the fig4 run beside the DP policy.
pub fn fig5(ctx: &Context, single: &SingleRun) -> anyhow::Result<Outcome> {
    let (d, v) = policy_grid();
    let mut greedy = single.greedy.iter();
    let mut rows = Vec::with_capacity(d.len() * v.len());
    for di in &d {
        for vj in &v {
            rows.push(Fig5Row {
                d_m: *di,
                v_mps: *vj,
                learned_action: greedy.next().copied().unwrap_or(f64::NAN),
                dp_action: ctx.dp.action_dv(*di, *vj),
            });
        }
    }
    let learned: Vec<f64> = rows.iter().map(|r| r.learned_action).collect();
    let optimal: Vec<f64> = rows.iter().map(|r| r.dp_action).collect();
    let panels = [
        Heatmap {
            title: format!("learned online in {:.0} s (GP Monte Carlo)", single.seconds),
            d_m: d.clone(),
            v_mps: v.clone(),
            actions: learned.clone(),
        },
        Heatmap {
            title: "DP (optimal, noise-free)".into(),
            d_m: d.clone(),
            v_mps: v.clone(),
            actions: optimal.clone(),
        },
    ];
    both_formats(ctx, "fig5", |p, r| {
        policy_heatmaps(
            p,
            r,
            "Greedy policy beside the DP policy (paper, Fig. 5)",
            &panels,
        )
    })?;
    let error = single.policy_error;
    // Agreement in direction where the DP commands clearly (|a| > 0.1).
    let decided: Vec<(f64, f64)> = learned
        .iter()
        .zip(&optimal)
        .filter(|(_, b)| b.abs() > 0.1)
        .map(|(a, b)| (*a, *b))
        .collect();
    let agree =
        decided.iter().filter(|(a, b)| a * b > 0.0).count() as f64 / decided.len().max(1) as f64;
    let finding = format!(
        "policy error vs DP {error:.1} after {:.0} s (seed {}); the learned action points the DP's way in {:.0}% of the grid states where the DP commands |a| > 0.1",
        single.seconds,
        single.seed,
        100.0 * agree
    );
    let summary = Fig5Summary {
        seed: single.seed,
        seconds: single.seconds,
        policy_error_vs_dp: error,
        direction_agreement: agree,
        d_m: d,
        v_mps: v,
    };
    Ok(Outcome {
        name: "fig5",
        result: FigureResult::Fig5(FigureData { rows, summary }),
        claim: "The policy learned online within a few minutes (Fig. 5) resembles the base-line policy.",
        finding,
    })
}

fn describe(label: &str, h: &HoldSummary) -> String {
    format!(
        "{label}: RMS {:.3} m, {}, overshoot {:.2} m",
        h.rms_error_m,
        h.settling_time_s
            .map_or("never settled".to_string(), |s| format!(
                "settled at {s:.0} s"
            )),
        h.overshoot_m
    )
}

/// One seed of Fig. 6: both holds' figures and what the plot draws of them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
struct Fig6Run {
    seed: u64,
    learned: HoldSummary,
    pd2t2: HoldSummary,
    learned_flight: DrawnFlight,
    pd2t2_flight: DrawnFlight,
    /// Contacts while learning.
    collisions: u32,
}

/// Fig. 6: the learned policy and PD^2-T_2 from the same start (`None` in
/// a shard).
pub fn fig6(ctx: &Context) -> anyhow::Result<Option<Outcome>> {
    let seconds = ctx.seconds.unwrap_or(SHORT_SECONDS);
    let seeds = ctx.seeds();
    let bar = ctx.bar("fig6", ctx.flown() as u64 * seconds as u64);
    let runs = ctx.each_run("fig6", &bar, |seed| -> anyhow::Result<Fig6Run> {
        let run = learn_gp(
            ctx,
            Schedule {
                seconds,
                seed,
                checkpoints: &[],
                keep_truth: false,
            },
            &bar,
        )?;
        let mut learner = run.learner;
        learner.freeze();
        let holds = hold_against_pd2t2(ctx.config, &mut learner, HoldProtocol::PAPER, seed)?;
        Ok(Fig6Run {
            seed,
            learned: holds.learned,
            pd2t2: holds.pd2t2,
            learned_flight: DrawnFlight::of(&holds.learned_log),
            pd2t2_flight: DrawnFlight::of(&holds.pd2t2_log),
            collisions: run.collisions,
        })
    })?;
    bar.finish();
    let Some(mut results) = runs else {
        return Ok(None);
    };
    let ratios: Vec<f64> = results
        .iter()
        .map(|r| r.learned.rms_error_m / r.pd2t2.rms_error_m)
        .collect();
    let median_ratio = median(&ratios);
    // Plot the run whose ratio is the (lower) median: typical, not the best.
    let mut order: Vec<usize> = (0..results.len()).collect();
    order.sort_by(|a, b| ratios[*a].total_cmp(&ratios[*b]));
    let shown = order[(order.len() - 1) / 2];
    let rows: Vec<Fig6Row> = results
        .iter()
        .zip(&ratios)
        .map(|(r, ratio)| Fig6Row {
            seed: r.seed,
            learned_rms_m: r.learned.rms_error_m,
            pd2t2_rms_m: r.pd2t2.rms_error_m,
            rms_ratio: *ratio,
            learned_settling_s: r.learned.settling_time_s,
            pd2t2_settling_s: r.pd2t2.settling_time_s,
            learned_overshoot_m: r.learned.overshoot_m,
            pd2t2_overshoot_m: r.pd2t2.overshoot_m,
            collisions: r.collisions + r.learned.collisions,
        })
        .collect();
    let shown = results.swap_remove(shown);
    let seed = shown.seed;
    let target = ctx.config.flight.target_m;
    let series = [
        height_series(&shown.learned_flight, &describe("learned", &shown.learned)),
        height_series(
            &shown.pd2t2_flight,
            &describe(PD2T2_FIGURE_LABEL, &shown.pd2t2),
        ),
    ];
    let panel = commands_beside_pd2t2(&shown.learned_flight, "learned", &shown.pd2t2_flight);
    both_formats(ctx, "fig6", |p, r| {
        time_series_with_panel(
            p,
            r,
            &format!(
                "Learned ({seconds:.0} s online) vs {PD2T2_FIGURE_LABEL} from {} m, seed {seed}, the median of {} runs (paper, Fig. 6)",
                HoldProtocol::PAPER.start_m,
                rows.len()
            ),
            Panel {
                y_label: "height (m)",
                series: &series,
                reference: Some((target, "target")),
            },
            Panel {
                y_label: "command",
                series: &panel,
                reference: None,
            },
        )
    })?;
    let collisions: u32 = rows.iter().map(|r| r.collisions).sum();
    let finding = format!(
        "median RMS ratio learned / PD^2-T_2 {median_ratio:.2} over {} runs (target <= 1.2; per run {}); {collisions} collisions while learning or holding",
        rows.len(),
        ratios.iter().map(|r| format!("{r:.2}")).collect::<Vec<_>>().join(", ")
    );
    let summary = Fig6Summary {
        runs: seeds.len(),
        seeds,
        learn_seconds: seconds,
        hold_seconds: HoldProtocol::PAPER.seconds,
        hold_start_m: HoldProtocol::PAPER.start_m,
        median_rms_ratio: median_ratio,
        shown_seed: seed,
        shown_learned: ShownHold::from(&shown.learned),
        shown_pd2t2: ShownHold::from(&shown.pd2t2),
    };
    Ok(Some(Outcome {
        name: "fig6",
        result: FigureResult::Fig6(FigureData { rows, summary }),
        claim: "The policy learned online stabilises the blimp as efficiently as the PD^2-T_2 controller, with a similar behaviour (it is not penalised for overshooting).",
        finding,
    }))
}
