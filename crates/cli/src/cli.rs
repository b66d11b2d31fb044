//! The command-line grammar.

use std::path::PathBuf;

use clap::{Args, Parser, Subcommand};

/// Learn blimp altitude control online with Gaussian-process Monte Carlo RL.
#[derive(Debug, Parser)]
#[command(name = "blimp", version, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Fly the simulated blimp with a fixed controller and write a trace.
    Sim(SimArgs),
    /// Print the full default configuration as commented TOML.
    Config(ConfigArgs),
    /// Time the GP learner's decision step and refit on this computer.
    Bench(BenchArgs),
}

/// `blimp sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Controller: `constant:U` with U in [-0.8, 0.8].
    #[arg(long, default_value = "constant:0.3")]
    pub controller: String,
    /// Simulated seconds to fly.
    #[arg(long, default_value_t = 120.0)]
    pub seconds: f64,
    /// Seed of every random stream (gusts, sensor noise).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Folder for trace.csv and summary.json (created if missing).
    #[arg(long, default_value = "runs/sim")]
    pub out: PathBuf,
    /// TOML file whose settings override the defaults (see `blimp config`).
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// `blimp config`.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// Show this file's settings merged over the defaults instead of the defaults.
    #[arg(long)]
    pub config: Option<PathBuf>,
}

/// `blimp bench`.
#[derive(Debug, Args)]
pub struct BenchArgs {
    /// Model sizes (samples in the GP), comma-separated.
    #[arg(long, default_value = "500,1000,2000")]
    pub sizes: String,
    /// Decision steps timed per size.
    #[arg(long, default_value_t = 300)]
    pub repeats: usize,
    /// Print one JSON object instead of a table.
    #[arg(long)]
    pub json: bool,
}
