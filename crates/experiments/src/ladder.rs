//! The ablation ladder (not in the paper): from the paper's learner
//! (`presets/paper.toml`) to the default, one change at a time
//! (`presets/ladder/`, [`presets::LADDER`]). Every step flies one learning
//! flight per seed on the configured blimp, against the DP solved for that
//! step's own period, discount and safety rule; from it Fig. 3's policy
//! error after 600 s (uniform over the paper's grid, weighted by the states
//! visited, and on the visited states alone), Fig. 2's at the end
//! (`--seconds`, 5,000 s unless given) beside tabular Monte Carlo's with
//! the same settings, and Fig. 6's hold ratio to PD^2-T_2 of a frozen copy
//! after 300 s, with the collisions.

use blimp_baseline::{dp_reference, visited_policy_error, visits_on_grid, weighted_policy_error};
use blimp_learn::gp_q::FitMode;
use blimp_learn::mc::MonteCarloLearner;
use blimp_plot::{curves_with_bands, Band, BandAxes};
use blimp_session::config::Config;
use blimp_session::controllers::dp_policy;
use blimp_session::order::{median, percentile};
use blimp_session::outputs::PD2T2_FIGURE_LABEL;
use blimp_session::presets::{self, with_learner_of};
use blimp_session::{
    hold_against_pd2t2, learn_online, learn_online_visited, HoldProtocol, OnlineRun, Schedule,
    Visits,
};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::experiment::{Context, Outcome};
use crate::progress::SharedBar;
use crate::results::{
    FigureData, FigureResult, LadderErrors, LadderRow, LadderStepInfo, LadderSummary,
};
use crate::stats::{mean_ci, welch_less};

/// Learning time of every step's flight unless `--seconds` is given: Fig.
/// 2's error is read at its end (the 5,000 s; the paper plots to
/// 50,000 s, `experiment fig2`).
pub const LADDER_SECONDS: f64 = 5000.0;

/// Fig. 3's error is read after this much learning (the span of `experiment
/// fig3`, the paper's "first minutes"), seconds.
const FIG3_AT_S: f64 = 600.0;

/// Fig. 6's hold is flown after this much learning (paper: "this run,
/// which lasted 300 seconds"), seconds.
const HOLD_AFTER_S: f64 = 300.0;

/// Significance level of the GP-below-tabular test (paper, Sec. VI-A).
const ALPHA: f64 = 0.05;

/// Confidence level of the bands.
const LEVEL: f64 = 0.95;

/// One step's configuration: the paper preset, or a ladder file, on the
/// context's blimp.
struct Step {
    info: LadderStepInfo,
    config: Config,
    /// The DP's actions on the policy-error grid, for this step's period,
    /// discount and safety rule (once per step, not per seed).
    reference: Vec<f64>,
}

/// The steps: the paper's learner, then every step of [`presets::LADDER`].
fn steps(ctx: &Context) -> anyhow::Result<Vec<Step>> {
    let paper = std::iter::once(LadderStepInfo {
        name: "paper".into(),
        file: presets::PAPER.name.into(),
        changes: Vec::new(),
    })
    .zip(std::iter::once(presets::PAPER));
    let ladder = presets::LADDER.iter().map(|s| {
        (
            LadderStepInfo {
                name: s.short_name().into(),
                file: s.preset.name.into(),
                changes: s.changes.iter().map(|c| (*c).to_string()).collect(),
            },
            s.preset,
        )
    });
    paper
        .chain(ladder)
        .map(|(info, preset)| -> anyhow::Result<Step> {
            let config = with_learner_of(ctx.config, &preset.config()?);
            let reference = dp_reference(&dp_policy(&config, ctx.cache)?);
            Ok(Step {
                info,
                config,
                reference,
            })
        })
        .collect()
}

/// The three policy errors of the greedy actions `actions` on the grid,
/// weighed by `visits` (see [`visits_on_grid`]).
fn errors_of(reference: &[f64], actions: &[f64], visits: &[f64]) -> LadderErrors {
    let uniform = blimp_baseline::policy_error_of_actions(reference, actions);
    LadderErrors {
        uniform,
        visit_weighted: weighted_policy_error(reference, actions, visits).unwrap_or(f64::NAN),
        visited: visited_policy_error(reference, actions, visits).unwrap_or(f64::NAN),
    }
}

/// The visits of `run`'s decisions before `until_s` (all, past its end).
fn visits_before<Q>(run: &OnlineRun<Q>, until_s: f64) -> Vec<f64> {
    visits_on_grid(
        run.decisions
            .iter()
            .filter(|d| d.t_s < until_s)
            .map(|d| d.state),
    )
}

/// The greedy actions of `run`'s curve point at or after `t_s` (its last
/// past the end).
fn actions_at<Q>(run: &OnlineRun<Q>, t_s: f64) -> &[f64] {
    let i = run
        .curve
        .iter()
        .position(|p| p.t_s + 1e-9 >= t_s)
        .unwrap_or(run.curve.len().saturating_sub(1));
    run.policies.get(i).map_or(&[], Vec::as_slice)
}

/// One step's flights on one seed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct StepFlight {
    /// Fig. 3 at switch-on, weighed by the visits before its read-out.
    pub switch_on: LadderErrors,
    /// Fig. 3 after 600 s (or the flight's end), the same weights.
    pub fig3: LadderErrors,
    /// Fig. 2 at the end, weighed by the whole flight's visits.
    pub fig2: LadderErrors,
    /// Tabular Monte Carlo at the end, weighed by its own flight's visits.
    pub tabular: LadderErrors,
    /// The frozen policy's hold RMS after 300 s of learning over
    /// PD^2-T_2's.
    #[serde(with = "blimp_core::nan_as_null")]
    pub hold_ratio: f64,
    /// Contacts while the GP learner learned.
    pub collisions_learning: u32,
    /// Contacts in its hold.
    pub collisions_hold: u32,
}

/// Fly `step` on `seed` for `seconds`: the GP learner with a frozen copy
/// holding after `hold_after_s`, and tabular Monte Carlo.
fn fly_step(
    step: &Step,
    seconds: f64,
    seed: u64,
    bar: &crate::progress::Progress,
) -> anyhow::Result<StepFlight> {
    let config = &step.config;
    let reference = &step.reference;
    let fig3_at = FIG3_AT_S.min(seconds);
    let hold_after = HOLD_AFTER_S.min(seconds);
    let mut hold = None;
    let mut visit = |_t: f64, learner: &MonteCarloLearner<_>| {
        let mut frozen = learner.clone();
        frozen.freeze();
        hold = Some(hold_against_pd2t2(
            config,
            &mut frozen,
            HoldProtocol::PAPER,
            seed,
        )?);
        Ok(())
    };
    let checkpoints = [0.0, fig3_at];
    let schedule = Schedule {
        seconds,
        seed,
        checkpoints: &checkpoints,
        keep_truth: false,
    };
    let (gp, tabular) = rayon::join(
        || -> anyhow::Result<_> {
            let mut progress = SharedBar::new(bar.clone());
            let hold_at = [hold_after];
            let run = learn_online_visited(
                config,
                config.learner(seed, FitMode::Deterministic)?,
                reference,
                schedule,
                &mut [&mut progress],
                std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false)),
                (hold_after < seconds).then_some(Visits {
                    times_s: &hold_at,
                    visit: &mut visit,
                }),
            )?;
            Ok(run)
        },
        || -> anyhow::Result<_> {
            let mut progress = SharedBar::new(bar.clone());
            Ok(learn_online(
                config,
                config.tabular_learner(seed)?,
                reference,
                Schedule {
                    checkpoints: &[],
                    ..schedule
                },
                &mut [&mut progress],
            )?)
        },
    );
    let (gp, tabular) = (gp?, tabular?);
    let hold = match hold {
        Some(h) => h,
        // A flight no longer than the hold's learning time holds at its end.
        None => {
            let mut frozen = gp.learner.clone();
            frozen.freeze();
            hold_against_pd2t2(config, &mut frozen, HoldProtocol::PAPER, seed)?
        }
    };
    let early = visits_before(&gp, fig3_at);
    let all = visits_before(&gp, f64::INFINITY);
    Ok(StepFlight {
        switch_on: errors_of(reference, actions_at(&gp, 0.0), &early),
        fig3: errors_of(reference, actions_at(&gp, fig3_at), &early),
        fig2: errors_of(reference, actions_at(&gp, seconds), &all),
        tabular: errors_of(
            reference,
            actions_at(&tabular, seconds),
            &visits_before(&tabular, f64::INFINITY),
        ),
        hold_ratio: hold.ratio(),
        collisions_learning: gp.collisions,
        collisions_hold: hold.learned.collisions,
    })
}

/// The mean of `values`, NaN for none.
fn mean(values: &[f64]) -> f64 {
    mean_ci(values, LEVEL).mean
}

/// One step's row over the runs.
fn row(index: usize, flights: &[StepFlight]) -> LadderRow {
    let column = |f: fn(&StepFlight) -> f64| -> Vec<f64> { flights.iter().map(f).collect() };
    let ratios = column(|f| f.hold_ratio);
    let gp_end = column(|f| f.fig2.uniform);
    let tabular_end = column(|f| f.tabular.uniform);
    LadderRow {
        step: index as f64,
        fig3_uniform_start: mean(&column(|f| f.switch_on.uniform)),
        fig3_uniform: mean(&column(|f| f.fig3.uniform)),
        fig3_weighted_start: mean(&column(|f| f.switch_on.visit_weighted)),
        fig3_weighted: mean(&column(|f| f.fig3.visit_weighted)),
        fig3_visited_start: mean(&column(|f| f.switch_on.visited)),
        fig3_visited: mean(&column(|f| f.fig3.visited)),
        fig2_gp: mean(&gp_end),
        fig2_gp_weighted: mean(&column(|f| f.fig2.visit_weighted)),
        fig2_tabular: mean(&tabular_end),
        fig2_tabular_weighted: mean(&column(|f| f.tabular.visit_weighted)),
        fig2_p_value: welch_less(&gp_end, &tabular_end).unwrap_or(f64::NAN),
        hold_median: median(&ratios),
        hold_q25: percentile(&ratios, 0.25),
        hold_q75: percentile(&ratios, 0.75),
        hold_worst: ratios.iter().copied().fold(f64::NEG_INFINITY, f64::max),
        collisions_learning: flights.iter().map(|f| f.collisions_learning).sum::<u32>() as f64,
        collisions_hold: flights.iter().map(|f| f.collisions_hold).sum::<u32>() as f64,
    }
}

/// A band over the steps of one of the flights' numbers: the mean and its
/// 95% interval, clipped at 0.
fn error_band(label: &str, per_step: &[Vec<StepFlight>], f: fn(&StepFlight) -> f64) -> Band {
    let cis: Vec<_> = per_step
        .iter()
        .map(|flights| mean_ci(&flights.iter().map(f).collect::<Vec<_>>(), LEVEL))
        .collect();
    Band {
        label: label.into(),
        x: (0..per_step.len()).map(|i| i as f64).collect(),
        mean: cis.iter().map(|c| c.mean).collect(),
        lower: cis.iter().map(|c| c.lower.max(0.0)).collect(),
        upper: cis.iter().map(|c| c.upper).collect(),
    }
}

/// `ladder.png`: the policy errors per step; `ladder-hold.png`: the hold
/// ratio per step.
fn draw(
    ctx: &Context,
    per_step: &[Vec<StepFlight>],
    rows: &[LadderRow],
    seconds: f64,
) -> anyhow::Result<()> {
    let runs = per_step.first().map_or(0, Vec::len);
    let x_label = format!(
        "ladder step (0 = the paper's learner, {} = the default; report.md names each)",
        per_step.len().saturating_sub(1)
    );
    let errors = [
        error_band(
            &format!("Fig. 3 after {:.0} s, uniform grid", FIG3_AT_S.min(seconds)),
            per_step,
            |f| f.fig3.uniform,
        ),
        error_band("Fig. 3, weighted by visits", per_step, |f| {
            f.fig3.visit_weighted
        }),
        error_band(
            &format!("Fig. 2 after {seconds:.0} s, uniform grid"),
            per_step,
            |f| f.fig2.uniform,
        ),
        error_band("tabular MC, same time, uniform grid", per_step, |f| {
            f.tabular.uniform
        }),
    ];
    let title = format!("Ablation ladder: policy error vs DP, mean and 95% CI over {runs} runs");
    crate::figures::both_formats(ctx, "ladder", |p, r| {
        curves_with_bands(
            p,
            r,
            &title,
            BandAxes {
                x_label: &x_label,
                y_label: "policy error vs DP",
                log_x: false,
                reference: None,
            },
            &errors,
        )
    })?;
    let hold = [Band {
        label: format!(
            "hold after {:.0} s (median, 25-75%)",
            HOLD_AFTER_S.min(seconds)
        ),
        x: rows.iter().map(|r| r.step).collect(),
        mean: rows.iter().map(|r| r.hold_median).collect(),
        lower: rows.iter().map(|r| r.hold_q25).collect(),
        upper: rows.iter().map(|r| r.hold_q75).collect(),
    }];
    let title = format!(
        "Ablation ladder: hold RMS / {PD2T2_FIGURE_LABEL}'s (Fig. 6), median and quartiles over {runs} runs"
    );
    let y_label = format!("hold RMS ratio to {PD2T2_FIGURE_LABEL}");
    crate::figures::both_formats(ctx, "ladder-hold", |p, r| {
        curves_with_bands(
            p,
            r,
            &title,
            BandAxes {
                x_label: &x_label,
                y_label: &y_label,
                log_x: false,
                reference: Some((1.0, "parity")),
            },
            &hold,
        )
    })?;
    Ok(())
}

/// The experiment: every step on every seed.
pub fn ladder(ctx: &Context) -> anyhow::Result<Option<Outcome>> {
    let seconds = ctx.seconds.unwrap_or(LADDER_SECONDS);
    let steps = steps(ctx)?;
    let bar = ctx.bar(
        "ladder",
        (2.0 * seconds * (steps.len() * ctx.flown()) as f64) as u64,
    );
    let runs = ctx.each_run("ladder", &bar, |seed| -> anyhow::Result<Vec<StepFlight>> {
        steps
            .par_iter()
            .map(|step| fly_step(step, seconds, seed, &bar))
            .collect()
    })?;
    bar.finish();
    let Some(runs) = runs else {
        return Ok(None);
    };
    // per_step[step][run].
    let per_step: Vec<Vec<StepFlight>> = (0..steps.len())
        .map(|s| runs.iter().map(|flights| flights[s]).collect())
        .collect();
    let rows: Vec<LadderRow> = per_step
        .iter()
        .enumerate()
        .map(|(i, flights)| row(i, flights))
        .collect();
    draw(ctx, &per_step, &rows, seconds)?;
    let describe = |i: usize| {
        let r = &rows[i];
        format!(
            "{}: Fig. 3 {:.0}% (uniform) / {:.0}% (weighted) of switch-on, Fig. 2 {:.1} vs tabular {:.1}, hold {:.2}",
            steps[i].info.name,
            100.0 * r.fig3_uniform / r.fig3_uniform_start,
            100.0 * r.fig3_weighted / r.fig3_weighted_start,
            r.fig2_gp,
            r.fig2_tabular,
            r.hold_median,
        )
    };
    let below = rows.iter().filter(|r| r.fig2_p_value < ALPHA).count();
    let finding = format!(
        "{}; {}; GP-MC significantly below tabular MC after {seconds:.0} s at {below} of {} steps",
        describe(0),
        describe(rows.len() - 1),
        rows.len()
    );
    let summary = LadderSummary {
        runs: ctx.runs,
        seeds: ctx.seeds(),
        seconds,
        fig3_at_s: FIG3_AT_S.min(seconds),
        hold_after_s: HOLD_AFTER_S.min(seconds),
        steps: steps.into_iter().map(|s| s.info).collect(),
        flights: per_step,
    };
    Ok(Some(Outcome {
        name: "ladder",
        result: FigureResult::Ladder(FigureData { rows, summary }),
        claim: "(not in the paper) What the paper's method gives here, and which change from it to the default learner buys what.",
        finding,
    }))
}
