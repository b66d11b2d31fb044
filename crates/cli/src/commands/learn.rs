//! `blimp learn`: the main job. Switch the simulated blimp on, learn altitude
//! control online with GP Monte Carlo for a while, freeze the policy, fly a
//! hold with it and with PD^2-T_2 on the same disturbances, and report.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use blimp_control::Pd2T2;
use blimp_core::Controller;
use blimp_flight::config::Config;
use blimp_flight::controllers::{dp_policy, thrust_model};
use blimp_flight::metrics::HoldSummary;
use blimp_flight::tuning::fly_scored;
use blimp_baseline::{dp_reference, DpPolicy};
use blimp_learn::gp_q::{FitMode, GpQ, ModelFile};
use blimp_learn::mc::{Decision, MonteCarloLearner, QFunction};
use blimp_plot::{policy_heatmaps, time_series_with_panel, Heatmap, Series};
use indicatif::{ProgressBar, ProgressStyle};
use serde::Serialize;

use super::figures::{median, percentile};
use super::online::{learn_online, OnlineRun, Progress, Schedule, TruthLog};
use crate::cli::LearnArgs;

/// How often the learning curve (policy error vs DP) is recorded, seconds.
const CURVE_EVERY_S: f64 = 30.0;

/// Decision-time percentiles over the decisions taken with a sample count
/// in `[samples_from, samples_to)`.
#[derive(Serialize)]
struct LatencyBand {
    samples_from: usize,
    samples_to: usize,
    decisions: usize,
    p50_ms: f64,
    p99_ms: f64,
    max_ms: f64,
}

/// Bands 500 samples wide, only those with decisions in them.
fn latency_by_samples(decisions: &[Decision]) -> Vec<LatencyBand> {
    const WIDTH: usize = 500;
    let top = decisions.iter().map(|d| d.samples).max().unwrap_or(0);
    (0..=top / WIDTH)
        .filter_map(|band| {
            let (from, to) = (band * WIDTH, (band + 1) * WIDTH);
            let ms: Vec<f64> = decisions
                .iter()
                .filter(|d| (from..to).contains(&d.samples))
                .map(|d| d.choose_s * 1e3)
                .collect();
            (!ms.is_empty()).then(|| LatencyBand {
                samples_from: from,
                samples_to: to,
                decisions: ms.len(),
                p50_ms: percentile(&ms, 0.5),
                p99_ms: percentile(&ms, 0.99),
                max_ms: ms.iter().copied().fold(0.0, f64::max),
            })
        })
        .collect()
}

#[derive(Serialize)]
struct Summary {
    seconds: f64,
    seed: u64,
    samples: usize,
    returns: u64,
    collisions: u32,
    hold_seconds: f64,
    hold_start_m: f64,
    hold_rms_error_m: f64,
    hold_collisions: u32,
    pd2t2_hold_rms_error_m: f64,
    hold_ratio_to_pd2t2: f64,
    hold: HoldSummary,
    pd2t2_hold: HoldSummary,
    policy_error_vs_dp: f64,
    decision_p50_ms: f64,
    decision_p99_ms: f64,
    /// Decision times by how many samples the GP held, so the cost at the
    /// budget is visible apart from the cheap early decisions.
    decision_ms_by_samples: Vec<LatencyBand>,
    hyperparameters: serde_json::Value,
    fits: serde_json::Value,
    wall_seconds: f64,
}

/// The frozen policy's hold and PD^2-T_2's, from the same start on the same seed.
pub(crate) struct Holds {
    pub learned: HoldSummary,
    pub learned_log: TruthLog,
    pub pd2t2: HoldSummary,
    pub pd2t2_log: TruthLog,
}

/// Fly `learner` (frozen) and PD^2-T_2 for `seconds` from `start_m` on `seed`.
pub(crate) fn hold_against_pd2t2(
    config: &Config,
    learner: &mut dyn Controller,
    start_m: f64,
    seconds: f64,
    seed: u64,
) -> anyhow::Result<Holds> {
    let mut hold_config = config.clone();
    hold_config.sim.start_height_m = start_m;
    hold_config.validate("--hold-start")?;
    let (learned, learned_log) = hold(&hold_config, learner, seconds, seed)?;
    let mut pd = Pd2T2::new(
        config.pd2t2,
        thrust_model(config),
        1.0 / config.sim.sensor.rate_hz,
    );
    let (pd2t2, pd2t2_log) = hold(&hold_config, &mut pd, seconds, seed)?;
    Ok(Holds {
        learned,
        learned_log,
        pd2t2,
        pd2t2_log,
    })
}

fn hold(
    config: &Config,
    controller: &mut dyn Controller,
    seconds: f64,
    seed: u64,
) -> anyhow::Result<(HoldSummary, TruthLog)> {
    let mut log = TruthLog::default();
    let summary = fly_scored(config, controller, seconds, seed, &mut [&mut log])?;
    Ok((summary, log))
}

fn write_trace(path: &Path, decisions: &[Decision], truth: &TruthLog) -> anyhow::Result<()> {
    let file = File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    let mut csv = csv::Writer::from_writer(BufWriter::new(file));
    csv.write_record([
        "t_s",
        "true_height_m",
        "true_velocity_mps",
        "est_height_m",
        "est_velocity_mps",
        "d_m",
        "action",
        "epsilon",
        "random",
        "samples",
    ])?;
    let mut ticks = truth.ticks.iter().peekable();
    for d in decisions {
        // The tick that ended when the decision was taken.
        let mut at = None;
        while let Some(t) = ticks.peek() {
            if t.t_s <= d.t_s + 1e-9 {
                at = ticks.next();
            } else {
                break;
            }
        }
        let (h, v) = at
            .and_then(|t| t.truth)
            .map_or((String::new(), String::new()), |t| {
                (t.height_m.to_string(), t.velocity_mps.to_string())
            });
        let (eh, ev) = at.map_or((String::new(), String::new()), |t| {
            (
                t.estimate.height_m.to_string(),
                t.estimate.velocity_mps.to_string(),
            )
        });
        csv.write_record([
            d.t_s.to_string(),
            h,
            v,
            eh,
            ev,
            d.state[0].to_string(),
            d.action.to_string(),
            d.epsilon.to_string(),
            u8::from(d.random).to_string(),
            d.samples.to_string(),
        ])?;
    }
    csv.flush()?;
    Ok(())
}

pub(crate) fn policy_grid() -> (Vec<f64>, Vec<f64>) {
    let d: Vec<f64> = (0..=80).map(|i| -2.0 + 0.05 * f64::from(i)).collect();
    let v: Vec<f64> = (0..=40).map(|j| -0.4 + 0.02 * f64::from(j)).collect();
    (d, v)
}

pub(crate) fn write_policy(
    out: &Path,
    learner: &MonteCarloLearner<GpQ>,
    dp: &DpPolicy,
    target_m: f64,
) -> anyhow::Result<()> {
    let (d, v) = policy_grid();
    let path = out.join("policy.csv");
    let mut csv = csv::Writer::from_path(&path)
        .with_context(|| format!("cannot create {}", path.display()))?;
    csv.write_record(["d_m", "v_mps", "action", "dp_action"])?;
    let mut learned = Vec::with_capacity(d.len() * v.len());
    let mut optimal = Vec::with_capacity(d.len() * v.len());
    for di in &d {
        for vj in &v {
            let a = learner.greedy(*di, *vj);
            let b = dp.action_dv(*di, *vj);
            learned.push(a);
            optimal.push(b);
            csv.write_record([
                format!("{di:.3}"),
                format!("{vj:.3}"),
                a.to_string(),
                b.to_string(),
            ])?;
        }
    }
    csv.flush()?;
    policy_heatmaps(
        &out.join("policy.png"),
        &format!("Greedy policy after learning (target {target_m} m) beside the DP policy"),
        &[
            Heatmap {
                title: "learned (GP Monte Carlo)".into(),
                d_m: d.clone(),
                v_mps: v.clone(),
                actions: learned,
            },
            Heatmap {
                title: "DP (optimal, noise-free)".into(),
                d_m: d,
                v_mps: v,
                actions: optimal,
            },
        ],
    )?;
    Ok(())
}

/// One learning run and its hold; writes every output into `out`.
fn run_one(
    config: &Config,
    dp: &DpPolicy,
    reference: &[f64],
    args: &LearnArgs,
    seed: u64,
    out: &Path,
    show_progress: bool,
) -> anyhow::Result<Summary> {
    let wall = Instant::now();
    let q = GpQ::new(config.gp.clone(), FitMode::Deterministic, &config.learn)?;
    let learner = MonteCarloLearner::new(q, config.learn.clone(), config.epsilon.clone(), seed)?;
    let progress = if show_progress && args.tui {
        Progress::Live(Box::new(std::sync::Mutex::new(
            crate::live::LiveView::start(
                format!("blimp learn, seed {seed}"),
                config.flight.target_m,
            )?,
        )))
    } else if show_progress {
        let bar = ProgressBar::new(args.seconds as u64);
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos:>5}/{len} s  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        Progress::Detailed(bar)
    } else {
        Progress::Silent
    };
    let checkpoints: Vec<f64> = (0..)
        .map(|k| f64::from(k) * CURVE_EVERY_S)
        .take_while(|t| *t < args.seconds)
        .collect();
    let run = learn_online(
        config,
        learner,
        reference,
        Schedule {
            seconds: args.seconds,
            seed,
            checkpoints: &checkpoints,
            keep_truth: true,
        },
        &progress,
    )?;
    match progress {
        Progress::Detailed(bar) => bar.finish(),
        // Leave the live view before the summary is printed.
        other => drop(other),
    }
    let OnlineRun {
        mut learner,
        decisions,
        curve: curve_points,
        truth,
        collisions,
    } = run;
    let truth = truth.unwrap_or_default();
    let final_error = curve_points.last().map_or(f64::NAN, |p| p.policy_error);
    let decision_ms: Vec<f64> = decisions.iter().map(|d| d.choose_s * 1e3).collect();
    learner.freeze();

    let holds = hold_against_pd2t2(
        config,
        &mut learner,
        args.hold_start,
        args.hold_seconds,
        seed,
    )?;
    let Holds {
        learned: hold_summary,
        learned_log: hold_log,
        pd2t2: pd_summary,
        pd2t2_log: pd_log,
    } = holds;

    write_trace(&out.join("trace.csv"), &decisions, &truth)?;
    let curve_path = out.join("learning_curve.csv");
    let mut curve = csv::Writer::from_path(&curve_path)
        .with_context(|| format!("cannot create {}", curve_path.display()))?;
    curve.write_record(["t_s", "policy_error_vs_dp", "samples"])?;
    for p in &curve_points {
        curve.write_record([
            p.t_s.to_string(),
            p.policy_error.to_string(),
            p.samples.to_string(),
        ])?;
    }
    curve.flush()?;
    ModelFile::of(learner.q(), learner.config()).save(&out.join("model.json"))?;
    write_policy(out, &learner, dp, config.flight.target_m)?;
    let heights = truth.height_series("height, learning");
    let epsilon = Series {
        label: "epsilon".into(),
        t_s: decisions.iter().map(|d| d.t_s).collect(),
        values: decisions.iter().map(|d| d.epsilon).collect(),
    };
    time_series_with_panel(
        &out.join("altitude.png"),
        "Learning online from switch-on (paper, Fig. 4)",
        ("height (m)", &[heights], Some(config.flight.target_m)),
        ("epsilon", &[epsilon]),
    )?;
    time_series_with_panel(
        &out.join("hold.png"),
        "Hold: frozen learned policy vs PD^2-T_2, same disturbances (paper, Fig. 6)",
        (
            "height (m)",
            &[
                hold_log.height_series("learned"),
                pd_log.height_series("PD^2-T_2"),
            ],
            Some(config.flight.target_m),
        ),
        (
            "command",
            &[
                hold_log.command_series("learned"),
                pd_log.command_series("PD^2-T_2"),
            ],
        ),
    )?;

    let hyper = learner.q().gp().hyperparameters();
    let summary = Summary {
        seconds: args.seconds,
        seed,
        samples: learner.q().samples(),
        returns: learner.returns(),
        collisions,
        hold_seconds: args.hold_seconds,
        hold_start_m: args.hold_start,
        hold_rms_error_m: hold_summary.rms_error_m,
        hold_collisions: hold_summary.collisions,
        pd2t2_hold_rms_error_m: pd_summary.rms_error_m,
        hold_ratio_to_pd2t2: hold_summary.rms_error_m / pd_summary.rms_error_m,
        hold: hold_summary,
        pd2t2_hold: pd_summary,
        policy_error_vs_dp: final_error,
        decision_p50_ms: percentile(&decision_ms, 0.5),
        decision_p99_ms: percentile(&decision_ms, 0.99),
        decision_ms_by_samples: latency_by_samples(&decisions),
        hyperparameters: serde_json::json!({
            "signal_variance": hyper.kernel.signal_variance,
            "length_scales": hyper.kernel.length_scales,
            "noise_variance": hyper.noise_variance,
            "mean": hyper.mean,
        }),
        fits: serde_json::to_value(learner.q().fits())?,
        wall_seconds: wall.elapsed().as_secs_f64(),
    };
    std::fs::write(
        out.join("summary.json"),
        serde_json::to_string_pretty(&summary)? + "\n",
    )
    .with_context(|| format!("cannot write {}", out.join("summary.json").display()))?;
    Ok(summary)
}

pub fn run(args: &LearnArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        anyhow::bail!("--seconds must be a positive number, not {}", args.seconds);
    }
    if args.seeds == 0 {
        anyhow::bail!("--seeds must be at least 1");
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| super::timestamped_out("learn"));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    if !args.quiet {
        eprintln!(
            "DP baseline (the learning curve's yardstick; solved once, then cached in {})",
            args.cache.display()
        );
    }
    let dp = dp_policy(&config, &args.cache)?;
    let reference = dp_reference(&dp);
    if args.seeds == 1 {
        let summary = run_one(&config, &dp, &reference, args, args.seed, &out, !args.quiet)?;
        print_summary(&summary, &out);
        return Ok(ExitCode::SUCCESS);
    }
    // Several seeds: independent runs in parallel, each in its own folder,
    // then the per-seed figures and their medians.
    use rayon::prelude::*;
    let seeds: Vec<u64> = (args.seed..args.seed + args.seeds).collect();
    let summaries: Vec<(u64, Summary)> = seeds
        .par_iter()
        .map(|&seed| {
            let dir = out.join(format!("seed-{seed}"));
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            run_one(&config, &dp, &reference, args, seed, &dir, false).map(|s| (seed, s))
        })
        .collect::<anyhow::Result<_>>()?;
    let per_seed: Vec<serde_json::Value> = summaries
        .iter()
        .map(|(seed, s)| {
            serde_json::json!({
                "seed": seed,
                "hold_rms_error_m": s.hold_rms_error_m,
                "pd2t2_hold_rms_error_m": s.pd2t2_hold_rms_error_m,
                "hold_ratio_to_pd2t2": s.hold_ratio_to_pd2t2,
                "collisions": s.collisions,
                "hold_collisions": s.hold_collisions,
                "policy_error_vs_dp": s.policy_error_vs_dp,
                "decision_p99_ms": s.decision_p99_ms,
                "samples": s.samples,
            })
        })
        .collect();
    let field =
        |f: fn(&Summary) -> f64| median(&summaries.iter().map(|(_, s)| f(s)).collect::<Vec<_>>());
    let report = serde_json::json!({
        "seconds": args.seconds,
        "seeds": seeds,
        "median_hold_rms_error_m": field(|s| s.hold_rms_error_m),
        "median_pd2t2_hold_rms_error_m": field(|s| s.pd2t2_hold_rms_error_m),
        "median_hold_ratio_to_pd2t2": field(|s| s.hold_ratio_to_pd2t2),
        "collisions_learning": summaries.iter().map(|(_, s)| s.collisions).sum::<u32>(),
        "collisions_hold": summaries.iter().map(|(_, s)| s.hold_collisions).sum::<u32>(),
        "per_seed": per_seed,
    });
    let path = out.join("seeds.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    println!("{}", serde_json::to_string_pretty(&report)?);
    Ok(ExitCode::SUCCESS)
}

fn print_summary(summary: &Summary, out: &Path) {
    println!(
        "learned {:.0} s (seed {}): {} samples, {} collisions, policy error vs DP {:.1}; hold RMS {:.3} m vs PD^2-T_2 {:.3} m ({:.2}x), {} hold collisions; decision p99 {:.2} ms; wrote {}",
        summary.seconds,
        summary.seed,
        summary.samples,
        summary.collisions,
        summary.policy_error_vs_dp,
        summary.hold_rms_error_m,
        summary.pd2t2_hold_rms_error_m,
        summary.hold_ratio_to_pd2t2,
        summary.hold_collisions,
        summary.decision_p99_ms,
        out.display()
    );
}
