//! One module per subcommand.

pub mod baseline;
pub mod bench;
pub mod config;
pub mod eval;
pub mod experiment;
pub mod fly;
pub mod identify;
pub mod keys;
pub mod learn;
pub mod manual;
pub mod plot;
pub mod signals;
pub mod sim;
pub mod sim_server;

use blimp_session::run_folder::RunFolder;
use std::io::Write as _;

use anyhow::Context as _;

/// Write `text` to standard output as it is. A write that fails (a full
/// disk behind `>`, `/dev/full`) is an error naming standard output, which
/// ends the program with 74 (EX_IOERR) instead of `println!`'s panic; a
/// closed pipe ends it quietly first (SIGPIPE, see `main`).
pub fn write_stdout(text: &str) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    out.write_all(text.as_bytes())
        .and_then(|()| out.flush())
        .context("cannot write to standard output")
}

/// [`write_stdout`] of `text` and a newline.
pub fn say(text: impl std::fmt::Display) -> anyhow::Result<()> {
    write_stdout(&format!("{text}\n"))
}

/// A line for people on standard error. If even that fails there is no one
/// left to tell, and the command's own outcome (its files, its exit code)
/// stands: the failure is ignored rather than turned into a panic.
pub fn note(text: impl std::fmt::Display) {
    let _ = writeln!(std::io::stderr().lock(), "{text}");
}

/// The folder a command writes to, created (see
/// `blimp_session::run_folder::RunFolder`) and described by the effective
/// `config` and this command line; taken back unless the command calls
/// `keep` on it.
pub fn run_folder(
    prefix: &str,
    output: &crate::cli::OutputArgs,
    config: Option<&blimp_session::Config>,
) -> anyhow::Result<RunFolder> {
    let folder = RunFolder::create(prefix, output.out.as_deref(), output.force)?;
    let command_line: Vec<String> = std::env::args().collect();
    folder.describe(config, &command_line)?;
    Ok(folder)
}

/// Print `value` as pretty JSON with `--json`, else the sentence `text`
/// makes (one trailing newline either way).
pub fn print_result<T: serde::Serialize>(
    json: bool,
    value: &T,
    text: impl FnOnce(&T) -> String,
) -> anyhow::Result<()> {
    match json {
        true => say(serde_json::to_string_pretty(value)?),
        false => say(text(value).trim_end_matches('\n')),
    }
}

/// `--controller NAME` parsed: a name that is not one is a usage error
/// (64), like any flag's value out of range.
pub fn controller_flag(name: &str) -> anyhow::Result<blimp_session::controllers::ControllerSpec> {
    name.parse()
        .map_err(|e: blimp_session::controllers::ControllerSpecError| {
            blimp_session::SettingsError::new(format!(
                "--controller {}",
                blimp_core::error_chain(&e)
            ))
            .into()
        })
}
