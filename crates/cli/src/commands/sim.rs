//! `blimp sim`: flags -> `blimp_session::simulate` -> the summary.

use std::process::ExitCode;

use blimp_session::config::Config;
use blimp_session::controllers::ControllerSpec;
use blimp_session::simulate::{prepare, simulate};

use crate::cli::SimArgs;

pub fn run(args: &SimArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    let spec: ControllerSpec = args.controller.parse()?;
    let prepared = prepare(&config, &spec, &args.cache)?;
    let out = super::output_folder("sim", &args.output)?;
    let summary = simulate(&config, prepared, args.seconds, args.seed, &out)?;
    super::print_result(args.json, &summary, |s| {
        format!("{s}; wrote {}", out.display())
    })?;
    Ok(ExitCode::SUCCESS)
}
