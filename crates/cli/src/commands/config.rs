//! `blimp config`: the documented configuration.

use std::process::ExitCode;

use blimp_session::config::Config;

use crate::cli::ConfigArgs;

pub fn run(args: &ConfigArgs) -> anyhow::Result<ExitCode> {
    let config = Config::load_or_default(args.config.as_deref())?;
    super::write_stdout(&config.documented_toml()?)?;
    Ok(ExitCode::SUCCESS)
}
