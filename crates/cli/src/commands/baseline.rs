//! `blimp baseline dp` and `blimp baseline tune-pd2t2`.

use std::io::Write;
use std::process::ExitCode;

use blimp_session::config::Config;
use blimp_session::controllers::dp_policy;
use blimp_session::outputs::DpReport;
use blimp_session::tuning::{tune_pd2t2, TUNING_SECONDS, TUNING_SEEDS, TUNING_STARTS_M};

use crate::cli::{DpArgs, TuneArgs};

pub fn dp(args: &DpArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    let policy = dp_policy(&config, &args.cache)?;
    let mut folder = super::run_folder("dp", &args.output, Some(&config))?;
    let report = DpReport::write(folder.path(), args.figures.resolution()?, &policy, &config)?;
    folder.keep();
    super::print_result(args.json, &report, |r| r.to_string())?;
    Ok(ExitCode::SUCCESS)
}

pub fn tune(args: &TuneArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    super::note(format_args!(
        "tuning PD^2-T_2: starts {TUNING_STARTS_M:?} m, seeds {TUNING_SEEDS:?}, {TUNING_SECONDS} s each, at most {} iterations",
        args.iterations
    ));
    let result = tune_pd2t2(&config, config.pd2t2, args.iterations)?;
    std::io::stdout()
        .lock()
        .write_all(result.pd2t2_section().as_bytes())?;
    Ok(ExitCode::SUCCESS)
}
