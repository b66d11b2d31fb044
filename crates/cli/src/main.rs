//! `blimp`: the command line of blimp-rl. Thin: parsing, files and exit codes;
//! the work happens in the library crates.

use std::process::ExitCode;

use clap::Parser as _;

mod cli;
mod commands;
mod exit;

fn main() -> ExitCode {
    end_quietly_on_a_closed_pipe();
    match run() {
        Ok(code) => code,
        Err(error) => {
            commands::note(format_args!("error: {error:#}"));
            exit::exit_code_for(&error)
        }
    }
}

/// `blimp eval | head -3`: once the reader has gone, the next write ends the
/// program without a word, as Unix tools do. Rust starts programs with
/// SIGPIPE ignored, which turns that write into an error and `println!`
/// into a panic with a stack trace; the default disposition restores the
/// Unix behaviour (the shell sees 141, 128 + SIGPIPE). UDP and serial
/// links never raise SIGPIPE.
fn end_quietly_on_a_closed_pipe() {
    #[cfg(unix)]
    {
        use nix::sys::signal::{signal, SigHandler, Signal};
        // SAFETY: sets the default disposition of one signal, at the start
        // of main, before any other thread exists or any handler is installed.
        let _ = unsafe { signal(Signal::SIGPIPE, SigHandler::SigDfl) };
    }
}

fn run() -> anyhow::Result<ExitCode> {
    let args = match cli::Cli::try_parse() {
        Ok(args) => args,
        // --help and --version are answers, not errors.
        Err(e) if !e.use_stderr() => {
            e.print()?;
            return Ok(ExitCode::from(exit::OK));
        }
        Err(e) => {
            e.print()?;
            return Ok(ExitCode::from(exit::USAGE));
        }
    };
    match args.command {
        cli::Command::Learn(a) => commands::learn::run(&a),
        cli::Command::Sim(a) => commands::sim::run(&a),
        cli::Command::Config(a) => commands::config::run(&a),
        cli::Command::Bench(a) => commands::bench::run(&a),
        cli::Command::Eval(a) => commands::eval::run(&a),
        cli::Command::Baseline(cli::BaselineCommand::Dp(a)) => commands::baseline::dp(&a),
        cli::Command::Baseline(cli::BaselineCommand::TunePd2t2(a)) => commands::baseline::tune(&a),
        cli::Command::Experiment(a) => commands::experiment::run(&a),
        cli::Command::SimServer(a) => commands::sim_server::run(&a),
        cli::Command::Fly(a) => commands::fly::run(&a),
        cli::Command::Keygen(a) => commands::keys::keygen(&a),
        cli::Command::Completions(a) => commands::manual::completions(&a),
        cli::Command::Man => commands::manual::man(),
        cli::Command::Plot(a) => commands::plot::run(&a),
        cli::Command::Identify(a) => commands::identify::run(&a),
    }
}
