//! `blimp baseline dp` and `blimp baseline tune-pd2t2`.

use std::io::Write;
use std::process::ExitCode;

use anyhow::Context;
use blimp_flight::config::Config;
use blimp_flight::controllers::dp_policy;
use blimp_flight::tuning::{tune_pd2t2, TUNING_SECONDS, TUNING_SEEDS, TUNING_STARTS_M};
use blimp_plot::{policy_heatmaps, Heatmap};

use crate::cli::{DpArgs, TuneArgs};

pub fn dp(args: &DpArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    let policy = dp_policy(&config, &args.cache)?;
    let (sweeps, change) = policy.convergence();
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    // The (d, v) policy on a fine grid over the whole hall.
    let (d_nodes, _) = policy.grid();
    let (d_lo, d_hi) = (d_nodes[0], d_nodes[d_nodes.len() - 1]);
    let d: Vec<f64> = (0..=((d_hi - d_lo) / 0.05).round() as usize)
        .map(|i| d_lo + 0.05 * i as f64)
        .collect();
    let v: Vec<f64> = (0..=40).map(|j| -0.4 + 0.02 * f64::from(j)).collect();
    let mut actions = Vec::with_capacity(d.len() * v.len());
    let csv_path = args.out.join("policy.csv");
    let mut csv = csv::Writer::from_path(&csv_path)
        .with_context(|| format!("cannot create {}", csv_path.display()))?;
    csv.write_record(["d_m", "v_mps", "action"])?;
    for di in &d {
        for vj in &v {
            let a = policy.action_dv(*di, *vj);
            actions.push(a);
            csv.write_record([format!("{di:.3}"), format!("{vj:.3}"), format!("{a}")])?;
        }
    }
    csv.flush()?;
    let png = args.out.join("policy.png");
    policy_heatmaps(
        &png,
        "DP policy (optimal for the noise-free simulator)",
        &[Heatmap {
            title: format!(
                "target {} m, gamma {}",
                config.flight.target_m, config.learn.gamma
            ),
            d_m: d,
            v_mps: v,
            actions,
        }],
    )?;
    println!(
        "DP policy: {sweeps} sweeps, last change {change:.1e}, Bellman residual {:.1e}; wrote {} and {}",
        policy.bellman_residual(),
        csv_path.display(),
        png.display()
    );
    Ok(ExitCode::SUCCESS)
}

pub fn tune(args: &TuneArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    eprintln!(
        "tuning PD^2-T_2: starts {TUNING_STARTS_M:?} m, seeds {TUNING_SEEDS:?}, {TUNING_SECONDS} s each, at most {} iterations",
        args.iterations
    );
    let result = tune_pd2t2(&config, config.pd2t2, args.iterations)?;
    let mut out = std::io::stdout().lock();
    writeln!(
        out,
        "# cost {:.4} (from {:.4}) after {} iterations",
        result.cost, result.initial_cost, result.iterations
    )?;
    writeln!(out, "[pd2t2]")?;
    let g = result.gains;
    writeln!(out, "kp_n_per_m = {}", g.kp_n_per_m)?;
    writeln!(out, "kd_n_s_per_m = {}", g.kd_n_s_per_m)?;
    writeln!(out, "kdd_n_s2_per_m = {}", g.kdd_n_s2_per_m)?;
    writeln!(out, "t1_s = {}", g.t1_s)?;
    writeln!(out, "t2_s = {}", g.t2_s)?;
    writeln!(out, "feedforward_n = {}", g.feedforward_n)?;
    Ok(ExitCode::SUCCESS)
}
