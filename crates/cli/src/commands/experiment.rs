//! `blimp experiment`: the paper's figures; the work is
//! `blimp_experiments::paper`.

use std::process::ExitCode;
use std::time::Instant;

use blimp_experiments::figures::Figure;
use blimp_experiments::paper::{run as run_experiments, ExperimentSettings, ALL};
use blimp_flight::config::Config;
use blimp_flight::presets;

use crate::cli::{ExperimentArgs, ExperimentName};

pub fn run(args: &ExperimentArgs) -> anyhow::Result<ExitCode> {
    // The paper's experiments reproduce the paper's learner unless told otherwise.
    let (config, config_name) = match &args.config {
        Some(path) => (Config::load(path)?, path.display().to_string()),
        None => (
            presets::PAPER.config()?,
            format!("{} (built in)", presets::PAPER.name),
        ),
    };
    let (learner, learner_name) = match &args.learner {
        Some(path) => (Config::load(path)?, path.display().to_string()),
        None => (Config::default(), "the default learner".to_string()),
    };
    let figures = match args.name {
        ExperimentName::All => ALL.to_vec(),
        ExperimentName::Fig2 => vec![Figure::Fig2],
        ExperimentName::Fig3 => vec![Figure::Fig3],
        ExperimentName::Fig4 => vec![Figure::Fig4],
        ExperimentName::Fig5 => vec![Figure::Fig5],
        ExperimentName::Fig6 => vec![Figure::Fig6],
        ExperimentName::Parity => vec![Figure::Parity],
        ExperimentName::Variants => vec![Figure::Variants],
        ExperimentName::Adapt => vec![Figure::Adapt],
        ExperimentName::Faults => vec![Figure::Faults],
    };
    let out = super::output_folder("experiment", &args.output)?;
    let settings = ExperimentSettings {
        figures,
        runs: args.runs,
        seed: args.seed,
        seconds: args.seconds,
        jobs: args.jobs,
        fig2_refit_every: args.fig2_refit_every,
        out: out.clone(),
        resolution: args.figures.resolution()?,
        cache: args.cache.clone(),
        config_name,
        config_file: args.config.clone(),
        learner,
        learner_name,
        learner_file: args.learner.clone(),
        quiet: args.quiet,
    };
    let started = Instant::now();
    let done = run_experiments(&config, &settings)?;
    if args.json {
        let experiments: Vec<serde_json::Value> = done
            .iter()
            .map(|d| {
                serde_json::json!({
                    "experiment": d.outcome.name,
                    "finding": d.outcome.finding,
                    "wall_seconds": d.wall_s,
                    "json": out.join(format!("{}.json", d.outcome.name)),
                })
            })
            .collect();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "out": out,
                "experiments": experiments,
            }))?
        );
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "wrote {} experiment(s) to {} in {:.0} s",
        done.len(),
        out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(ExitCode::SUCCESS)
}
