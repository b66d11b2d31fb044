//! `blimp`: the command line of blimp-rl. Thin: parsing, files and exit codes;
//! the work happens in the library crates.

use std::process::ExitCode;

use clap::Parser;

mod cli;
mod commands;

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(error) => {
            eprintln!("error: {error:#}");
            ExitCode::from(2)
        }
    }
}

fn run() -> anyhow::Result<ExitCode> {
    let args = cli::Cli::parse();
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
    }
}
