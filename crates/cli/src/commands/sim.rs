//! `blimp sim`: fly the simulator with a fixed controller, write trace and summary.

use std::fs::File;
use std::io::BufWriter;
use std::process::ExitCode;

use anyhow::Context;
use blimp_core::GroundTruth;
use blimp_estimate::KalmanFilter;
use blimp_flight::stats::ErrorStats;
use blimp_flight::trace::CsvTrace;
use blimp_flight::{fly, FlightPlan};
use blimp_session::config::Config;
use blimp_session::controllers::ControllerSpec;
use blimp_sim::SimEnv;
use serde::Serialize;

use crate::cli::SimArgs;

#[derive(Serialize)]
struct Summary {
    controller: String,
    seconds: f64,
    seed: u64,
    target_m: f64,
    collisions: u32,
    reading_rmse_m: f64,
    est_height_rmse_m: f64,
    est_velocity_rmse_mps: f64,
    rejected_readings: u64,
    missing_readings: u64,
    clamped_commands: u64,
    decisions: u64,
    final_height_m: Option<f64>,
}

pub fn run(args: &SimArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    let spec: ControllerSpec = args.controller.parse()?;
    let mut controller = spec.build(blimp_session::controllers::BuildContext {
        config: &config,
        cache_dir: &args.cache,
    })?;
    let mut env = SimEnv::new(config.sim.clone())?;
    let mut filter = KalmanFilter::new(config.filter.clone())?;
    let out = super::output_folder("sim", &args.output)?;
    let trace_path = out.join("trace.csv");
    let file = File::create(&trace_path)
        .with_context(|| format!("cannot create {}", trace_path.display()))?;
    let mut trace = CsvTrace::new(BufWriter::new(file));
    let mut stats = ErrorStats::default();
    let plan = FlightPlan {
        seconds: args.seconds,
        seed: args.seed,
        target_m: config.flight.target_m,
    };
    let outcome = fly(
        &mut env,
        &mut filter,
        controller.as_mut(),
        &plan,
        &mut [&mut trace, &mut stats],
    )?;
    let errors = stats.summary();
    let summary = Summary {
        controller: controller.name(),
        seconds: outcome.ticks as f64 * blimp_core::Env::spec(&env).tick_s,
        seed: args.seed,
        target_m: plan.target_m,
        collisions: errors.collisions,
        reading_rmse_m: errors.reading_rmse_m,
        est_height_rmse_m: errors.est_height_rmse_m,
        est_velocity_rmse_mps: errors.est_velocity_rmse_mps,
        rejected_readings: errors.rejected_readings,
        missing_readings: errors.missing_readings,
        clamped_commands: outcome.clamped_commands,
        decisions: outcome.decisions,
        final_height_m: env.true_state().map(|t| t.height_m),
    };
    let summary_path = out.join("summary.json");
    let text = serde_json::to_string_pretty(&summary)?;
    std::fs::write(&summary_path, text.clone() + "\n")
        .with_context(|| format!("cannot write {}", summary_path.display()))?;
    if args.json {
        println!("{text}");
        return Ok(ExitCode::SUCCESS);
    }
    println!(
        "flew {} for {:.1} s (seed {}): {} collisions, height estimate RMS {:.3} m, velocity {:.3} m/s; wrote {}",
        summary.controller,
        summary.seconds,
        summary.seed,
        summary.collisions,
        summary.est_height_rmse_m,
        summary.est_velocity_rmse_mps,
        out.display()
    );
    Ok(ExitCode::SUCCESS)
}
