//! The fault campaign (`blimp experiment faults`): seeded learning flights
//! through what goes wrong on a real blimp at once (sensor spike bursts,
//! dropouts and a stuck reading, a payload step, a lift drift, gusts three
//! times the default), each followed by a hold against PD^2-T_2 through the
//! same faults. It counts collisions, any value that is not a number in what
//! the runs produced, and how many runs learned a hold within the usual
//! bounds.

use anyhow::Context as _;
use blimp_learn::gp_q::FitMode;
use blimp_session::config::Config;
use blimp_session::presets;
use blimp_session::{hold_against_pd2t2, learn_online, HoldProtocol, Schedule};
use blimp_sim::config::PayloadStep;
use blimp_sim::{SensorFault, SensorFaultKind};
use rand::Rng;
use rand_pcg::Pcg64;

use crate::experiment::{Context, Outcome};
use crate::progress::SharedBar;
use crate::results::{FaultRow, FaultsSummary, FigureData, FigureResult};
use blimp_session::order::median;

/// Learning time of a run (the paper's 300 s).
const FAULT_SECONDS: f64 = 300.0;
/// The payload step and the lift drift of `experiment adapt`: 4 g picked up
/// (-0.004 N) and -25 uN/s (helium loss), both felt within the flight.
const PAYLOAD_STEP_N: f64 = -0.004;
const LIFT_DRIFT_N_PER_S: f64 = -25e-6;
/// Gusts this many times the default force (the campaign's "3x gusts").
const GUST_SCALE: f64 = 3.0;
/// Bursts of each kind per flight, and their lengths in seconds: spikes
/// and dropouts of 0.5-3 s (a person walking under the blimp, a loose
/// connector), one reading stuck for 2 s (a hung sensor board).
const SPIKE_BURSTS: usize = 3;
const DROPOUT_BURSTS: usize = 3;
const BURST_S: (f64, f64) = (0.5, 3.0);
const STUCK_S: f64 = 2.0;
/// The usual hold bounds: within 1.2x of PD^2-T_2 (the paper's "as
/// efficient"), and the learner issue's worst case, 1.5x.
const WITHIN: [f64; 2] = [1.2, 1.5];
/// The worst holds whose configurations the campaign keeps beside those of
/// the runs that touched: enough to look into a campaign's tail (one run in
/// a thousand at 2-5x) without writing a file per run.
const WORST_REPLAYS: usize = 3;

/// The stream of fault draws, apart from the simulator's and the learner's.
const FAULT_PLAN_STREAM: u128 = 0xfa17;

/// Run `seed`'s faults: when each burst starts, over the flight after its
/// first 20 s (the lift-off) and 10 s before its end.
fn fault_plan(seed: u64, seconds: f64) -> (Vec<SensorFault>, f64) {
    let mut rng = Pcg64::new(u128::from(seed) << 64 | u128::from(seed), FAULT_PLAN_STREAM);
    let (from, to) = (
        20.0_f64.min(seconds / 2.0),
        (seconds - 10.0).max(seconds / 2.0),
    );
    let at = |rng: &mut Pcg64| from + rng.gen::<f64>() * (to - from);
    let mut faults = Vec::new();
    for (kind, count) in [
        (SensorFaultKind::Spikes, SPIKE_BURSTS),
        (SensorFaultKind::Dropout, DROPOUT_BURSTS),
    ] {
        for _ in 0..count {
            let t_s = at(&mut rng);
            let duration_s = BURST_S.0 + rng.gen::<f64>() * (BURST_S.1 - BURST_S.0);
            faults.push(SensorFault {
                t_s,
                duration_s,
                kind,
            });
        }
    }
    faults.push(SensorFault {
        t_s: at(&mut rng),
        duration_s: STUCK_S,
        kind: SensorFaultKind::Stuck,
    });
    faults.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    let payload_t_s = at(&mut rng);
    (faults, payload_t_s)
}

/// The configured blimp and learner with `seed`'s faults.
fn faulted(ctx: &Context, seed: u64, seconds: f64) -> Config {
    let mut config = presets::with_learner_of(ctx.config, ctx.learner);
    let (faults, payload_t_s) = fault_plan(seed, seconds);
    config.sim.scenario.sensor_faults = faults;
    config.sim.scenario.payload_steps = vec![PayloadStep {
        t_s: payload_t_s,
        delta_lift_n: PAYLOAD_STEP_N,
    }];
    config.sim.scenario.lift_drift_n_per_s = LIFT_DRIFT_N_PER_S;
    config.sim.gust.force_std_n *= GUST_SCALE;
    config
}

/// Learn through the faults, hold through them beside PD^2-T_2.
fn one_run(
    ctx: &Context,
    seed: u64,
    seconds: f64,
    bar: &crate::progress::Progress,
) -> anyhow::Result<FaultRow> {
    let config = faulted(ctx, seed, seconds);
    config.validate("the fault campaign")?;
    let learner = config.learner(seed, FitMode::Deterministic)?;
    let mut progress = SharedBar::new(bar.clone());
    let schedule = Schedule {
        seconds,
        seed,
        checkpoints: &[],
        keep_truth: false,
    };
    let run = learn_online(
        &config,
        learner,
        ctx.reference,
        schedule,
        &mut [&mut progress],
    )?;
    let finite_decisions = run.decisions.iter().all(|d| {
        d.state.iter().all(|x| x.is_finite()) && d.action.is_finite() && d.epsilon.is_finite()
    });
    let finite_curve = run.curve.iter().all(|p| p.policy_error.is_finite());
    let mut frozen = run.learner;
    frozen.freeze();
    let holds = hold_against_pd2t2(&config, &mut frozen, HoldProtocol::PAPER, seed)?;
    let ratio = holds.ratio();
    let finite_holds = [holds.learned.rms_error_m, holds.pd2t2.rms_error_m, ratio]
        .iter()
        .all(|x| x.is_finite());
    Ok(FaultRow {
        seed,
        sensor_faults: config.sim.scenario.sensor_faults.len(),
        collisions_learning: run.collisions,
        collisions_hold: holds.learned.collisions,
        pd2t2_collisions_hold: holds.pd2t2.collisions,
        learned_rms_m: holds.learned.rms_error_m,
        pd2t2_rms_m: holds.pd2t2.rms_error_m,
        ratio_to_pd2t2: ratio,
        nan_found: !(finite_decisions && finite_curve && finite_holds),
    })
}

/// The campaign over `ctx.runs` seeded runs.
pub fn faults(ctx: &Context) -> anyhow::Result<Option<Outcome>> {
    let seconds = ctx.seconds.unwrap_or(FAULT_SECONDS);
    let seeds = ctx.seeds();
    let bar = ctx.bar("faults", ctx.flown() as u64 * seconds as u64);
    let rows = ctx.each_run("faults", &bar, |seed| one_run(ctx, seed, seconds, &bar))?;
    bar.finish();
    let Some(rows) = rows else {
        return Ok(None);
    };
    let replays = write_replays(ctx, &rows, seconds)?;
    let ratios: Vec<f64> = rows.iter().map(|r| r.ratio_to_pd2t2).collect();
    let within = |bound: f64| ratios.iter().filter(|r| **r <= bound).count();
    let summary = FaultsSummary {
        runs: rows.len(),
        seeds,
        learn_seconds: seconds,
        hold_seconds: HoldProtocol::PAPER.seconds,
        hold_start_m: HoldProtocol::PAPER.start_m,
        collisions_learning: rows.iter().map(|r| r.collisions_learning).sum(),
        collisions_hold: rows.iter().map(|r| r.collisions_hold).sum(),
        pd2t2_collisions_hold: rows.iter().map(|r| r.pd2t2_collisions_hold).sum(),
        runs_with_nan: rows.iter().filter(|r| r.nan_found).count(),
        runs_within_1_2x: within(WITHIN[0]),
        runs_within_1_5x: within(WITHIN[1]),
        median_ratio_to_pd2t2: median(&ratios),
        // NaN-aware: an unscored hold counts as the worst.
        worst_ratio_to_pd2t2: ratios
            .iter()
            .copied()
            .max_by(f64::total_cmp)
            .unwrap_or(f64::NAN),
    };
    let finding = format!(
        "{} runs through spike bursts, dropouts, a stuck reading, a payload step, a lift drift and 3x gusts: {} collisions while learning, {} in the learned holds ({} in PD^2-T_2's); {} runs with a value that is not a number; {} within 1.2x and {} within 1.5x of PD^2-T_2 (median {:.2}, worst {:.2})",
        summary.runs,
        summary.collisions_learning,
        summary.collisions_hold,
        summary.pd2t2_collisions_hold,
        summary.runs_with_nan,
        summary.runs_within_1_2x,
        summary.runs_within_1_5x,
        summary.median_ratio_to_pd2t2,
        summary.worst_ratio_to_pd2t2,
    );
    let finding = if replays.is_empty() {
        finding
    } else {
        format!(
            "{finding}; to replay a run that touched or one of the {WORST_REPLAYS} worst holds, `blimp learn --config FILE --seed S --seconds {seconds}` with {}",
            replays.join(", ")
        )
    };
    Ok(Some(Outcome {
        name: "faults",
        result: FigureResult::Faults(FigureData { rows, summary }),
        claim: "(not in the paper) A controller that never flies its users into the ceiling: through sensor faults, a payload step, a lift drift and strong gusts at once, no collision and no value that is not a number, and most runs still learn a hold within the usual bounds.",
        finding,
    }))
}

/// For every run that touched the hall or produced a value that is not a
/// number, and for the [`WORST_REPLAYS`] runs with the worst holds, its
/// whole configuration (faults included) as `faults-seed-S.toml` in the
/// output folder, so that `blimp learn --config FILE --seed S` flies the
/// same run again with every trace and figure. Returns the files written,
/// the touched runs' first.
fn write_replays(ctx: &Context, rows: &[FaultRow], seconds: f64) -> anyhow::Result<Vec<String>> {
    let touched = rows
        .iter()
        .filter(|r| r.collisions_learning > 0 || r.collisions_hold > 0 || r.nan_found);
    let mut by_ratio: Vec<&FaultRow> = rows.iter().collect();
    // Worst first; a NaN ratio (an unscored hold) sorts as the worst.
    by_ratio.sort_by(|a, b| b.ratio_to_pd2t2.total_cmp(&a.ratio_to_pd2t2));
    let mut seeds: Vec<u64> = Vec::new();
    for row in touched.chain(by_ratio.into_iter().take(WORST_REPLAYS)) {
        if !seeds.contains(&row.seed) {
            seeds.push(row.seed);
        }
    }
    let mut written = Vec::new();
    for seed in seeds {
        let name = format!("faults-seed-{seed}.toml");
        let path = ctx.out.join(&name);
        let text = faulted(ctx, seed, seconds).documented_toml()?;
        std::fs::write(&path, text)
            .with_context(|| format!("writing the replay configuration {}", path.display()))?;
        written.push(name);
    }
    Ok(written)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_seed_gives_one_fault_plan_inside_the_flight() {
        let (a, t_a) = fault_plan(7, 300.0);
        let (b, t_b) = fault_plan(7, 300.0);
        assert_eq!(a, b);
        assert_eq!(t_a, t_b);
        assert_ne!(fault_plan(8, 300.0).0, a);
        assert_eq!(a.len(), SPIKE_BURSTS + DROPOUT_BURSTS + 1);
        for f in &a {
            assert!(f.t_s >= 20.0 && f.t_s + f.duration_s <= 300.0, "{f:?}");
        }
        assert!((20.0..=290.0).contains(&t_a));
        // A short flight keeps its faults inside it too.
        for f in fault_plan(3, 60.0).0 {
            assert!(f.t_s >= 20.0 && f.t_s <= 50.0, "{f:?}");
        }
    }
}
