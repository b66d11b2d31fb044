//! `blimp eval`: score one controller over seeds, the same way for every controller.

use std::process::ExitCode;

use blimp_flight::metrics::EvalReport;
use blimp_session::config::Config;
use blimp_session::controllers::{BuildContext, ControllerSpec};
use blimp_session::settings::seed_range;
use blimp_session::tuning::score;

use crate::cli::EvalArgs;

pub fn run(args: &EvalArgs) -> anyhow::Result<ExitCode> {
    let mut config = Config::load_or_default(args.config.as_deref())?;
    if let Some(target) = args.target {
        config.flight.target_m = target;
    }
    config.sim.start_height_m = args.start;
    config
        .validate("the command line (--start/--target)")
        .map_err(|e| {
            blimp_session::SettingsError(format!(
                "invalid --start or --target: {:#}",
                anyhow::Error::from(e)
            ))
        })?;
    let seeds: Vec<u64> = seed_range(args.seed, args.seeds, "--seeds")?.collect();
    if !(args.seconds > 0.0 && args.seconds <= blimp_flight::LONGEST_FLIGHT_S) {
        return crate::exit::usage(format!(
            "--seconds must be a number in (0, {}], not {}",
            blimp_flight::LONGEST_FLIGHT_S,
            args.seconds
        ));
    }
    let spec: ControllerSpec = args.controller.parse()?;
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
    if args.json {
        println!("{}", serde_json::to_string_pretty(&report)?);
    } else {
        print!("{report}");
    }
    Ok(ExitCode::SUCCESS)
}
