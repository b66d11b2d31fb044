//! One module per subcommand.

pub mod baseline;
pub mod bench;
pub mod config;
pub mod eval;
pub mod experiment;
pub mod fly;
pub mod keys;
pub mod learn;
pub mod signals;
pub mod sim;
pub mod sim_server;

use std::path::PathBuf;

/// The folder a command writes to, created (see
/// `blimp_session::outputs::output_folder`).
pub fn output_folder(prefix: &str, output: &crate::cli::OutputArgs) -> anyhow::Result<PathBuf> {
    blimp_session::outputs::output_folder(prefix, output.out.as_deref(), output.force)
}

/// Print `value` as pretty JSON with `--json`, else the sentence `text`
/// makes (one trailing newline either way).
pub fn print_result<T: serde::Serialize>(
    json: bool,
    value: &T,
    text: impl FnOnce(&T) -> String,
) -> anyhow::Result<()> {
    match json {
        true => println!("{}", serde_json::to_string_pretty(value)?),
        false => println!("{}", text(value).trim_end_matches('\n')),
    }
    Ok(())
}
