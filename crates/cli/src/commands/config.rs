//! `blimp config`: the documented configuration.

use std::process::ExitCode;

use blimp_session::config::Config;

use crate::cli::ConfigArgs;

pub fn run(args: &ConfigArgs) -> anyhow::Result<ExitCode> {
    if let Some(name) = &args.preset {
        let preset = blimp_session::presets::named(name)
            .ok_or_else(|| anyhow::anyhow!("no preset `{name}`"))?;
        super::write_stdout(preset.toml)?;
        return Ok(ExitCode::SUCCESS);
    }
    let config = Config::load_or_default(args.config.as_deref())?;
    let text = if args.markdown {
        config.markdown_reference()?
    } else {
        config.documented_toml()?
    };
    super::write_stdout(&text)?;
    Ok(ExitCode::SUCCESS)
}
