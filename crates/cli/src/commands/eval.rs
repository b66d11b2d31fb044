//! `blimp eval`: score one controller over seeds, the same way for every controller.

use std::process::ExitCode;

use blimp_flight::metrics::EvalReport;
use blimp_session::config::Config;
use blimp_session::controllers::BuildContext;
use blimp_session::settings::{flight_seconds, seed_range};
use blimp_session::tuning::score;

use crate::cli::EvalArgs;

pub fn run(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let config =
        Config::load_or_default(args.config.as_deref())?.starting_at(args.start, args.target)?;
    let seeds: Vec<u64> = seed_range(args.seed, args.seeds, "--seeds")?.collect();
    flight_seconds("--seconds", args.seconds)?;
    let spec = super::controller_flag(&args.controller)?;
    let mut controller = spec.build(BuildContext {
        config: &config,
        cache_dir: &args.cache,
    })?;
    let flights = score(
        &config,
        controller.as_mut(),
        args.seconds,
        &seeds,
        &[args.start],
    )?;
    let report = EvalReport::new(
        args.controller.clone(),
        &flights,
        args.seconds,
        args.start,
        config.flight.target_m,
    );
    super::print_result(args.json, &report, |r| r.to_string())?;
    Ok(ExitCode::SUCCESS)
}
