//! `blimp sim`: flags -> `blimp_session::simulate` -> the summary.

use std::process::ExitCode;

use blimp_session::config::Config;
use blimp_session::settings::flight_seconds;
use blimp_session::simulate::{prepare, simulate};

use crate::cli::SimArgs;

pub fn run(args: &SimArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    flight_seconds("--seconds", args.seconds)?;
    let spec = super::controller_flag(&args.controller)?;
    let prepared = prepare(&config, &spec, &args.cache)?;
    let mut folder = super::run_folder("sim", &args.output, Some(&config))?;
    let out = folder.path().to_path_buf();
    let summary = simulate(&config, prepared, args.seconds, args.seed, &out)?;
    folder.keep();
    super::print_result(args.json, &summary, |s| {
        format!("{s}; wrote {}", out.display())
    })?;
    Ok(ExitCode::SUCCESS)
}
