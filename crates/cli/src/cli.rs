//! The command-line grammar.

use std::path::PathBuf;

use blimp_plot::Resolution;
use blimp_session::controllers::default_cache_dir;
use blimp_session::HoldProtocol;
use clap::{Args, Parser, Subcommand};

/// Learn blimp altitude control online with Gaussian-process Monte Carlo RL.
#[derive(Debug, Parser)]
#[command(name = "blimp", version = blimp_core::provenance::VERSION_LINE, about)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Learn altitude control online on the simulator, then hold with the frozen policy.
    Learn(LearnArgs),
    /// Fly the simulated blimp with a fixed controller and write a trace.
    Sim(SimArgs),
    /// Print the full default configuration as commented TOML.
    Config(ConfigArgs),
    /// Time the GP learner's decision step and refit on this computer.
    Bench(BenchArgs),
    /// Score a controller on the simulator over several seeds (JSON with --json).
    Eval(EvalArgs),
    /// The paper's baselines: the DP policy, PD^2-T_2 tuning.
    #[command(subcommand)]
    Baseline(BaselineCommand),
    /// Regenerate the paper's figures 2-6 from seeded runs (CSV, JSON, PNG, SVG, report).
    Experiment(ExperimentArgs),
    /// Serve the simulated blimp as a gondola on UDP (docs/protocol.md), on its own clock.
    SimServer(SimServerArgs),
    /// Learn online on a real (or served) gondola over a link, in real time.
    Fly(FlyArgs),
    /// Write a new link key for `fly` and the gondola (protocol version 2).
    Keygen(KeygenArgs),
    /// Print a shell completion script: `blimp completions bash > ~/.local/share/bash-completion/completions/blimp`.
    Completions(CompletionsArgs),
    /// Print the manual page (roff): `blimp man > blimp.1; man ./blimp.1`.
    Man,
    /// Draw a run's figures again from its folder alone (its CSV files and config.toml).
    Plot(PlotArgs),
    /// Fit the simulator's vertical model to excitation flights and write it as a config.
    Identify(IdentifyArgs),
}

/// `blimp identify`.
#[derive(Debug, Args)]
pub struct IdentifyArgs {
    /// Run folders of the flights to fit (`blimp fly` or `blimp sim` with
    /// the `excite` controller); their readings.csv and trace.csv.
    #[arg(required = true)]
    pub runs: Vec<PathBuf>,
    /// The configuration file to write (only its `[sim]` section): the
    /// identified blimp, for `--config` of any command.
    #[arg(long)]
    pub out: PathBuf,
    /// Overwrite the output file and its report folder (`FILE` without `.toml`, plus `.identify`).
    #[arg(long)]
    pub force: bool,
    /// A held-out flight to validate on (default: the last 30% of the last run, not fitted).
    #[arg(long)]
    pub validate: Option<PathBuf>,
    /// The configuration whose hull geometry and hall are known and whose
    /// values the fit starts from (default: the first run's config.toml).
    #[arg(short, long)]
    pub config: Option<PathBuf>,
    /// A configuration known to be the blimp's (say, the one `sim-server`
    /// serves), to report each identified quantity's error against.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Figure resolution.
    #[command(flatten)]
    pub figures: FigureArgs,
}

/// `blimp plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// The folder of a `blimp learn`, `fly` or `sim` run.
    pub dir: PathBuf,
    /// Figure resolution.
    #[command(flatten)]
    pub figures: FigureArgs,
}

/// `blimp completions`.
#[derive(Debug, Args)]
pub struct CompletionsArgs {
    /// The shell.
    #[arg(value_enum)]
    pub shell: clap_complete::Shell,
}

/// `--key-file FILE | --insecure`, shared by both ends of a link.
#[derive(Debug, Args)]
pub struct KeyArgs {
    /// The link key shared with the other end (64 hex digits, readable by
    /// its owner alone; `blimp keygen` writes one). Without it the key is
    /// read from $BLIMP_LINK_KEY.
    #[arg(long, conflicts_with = "insecure")]
    pub key_file: Option<PathBuf>,
    /// Speak the unauthenticated protocol version 1: anyone who can send to
    /// the gondola can steer the blimp. For old gondolas only.
    #[arg(long)]
    pub insecure: bool,
}

/// `blimp keygen`.
#[derive(Debug, Args)]
pub struct KeygenArgs {
    /// The new key file (never overwritten; created readable by you alone).
    #[arg(long)]
    pub out: PathBuf,
    /// Print the result as one JSON document instead of a sentence.
    #[arg(long)]
    pub json: bool,
}

/// The protocol `blimp sim-server` speaks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ServedProtocol {
    /// The gondola's line protocol.
    Text,
    /// MAVLink 2, as a flight controller.
    Mavlink,
}

/// `blimp sim-server`.
#[derive(Debug, Args)]
pub struct SimServerArgs {
    /// Print the results as one JSON document instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Address to listen on, such as 127.0.0.1:9000.
    #[arg(long)]
    pub listen: String,
    /// What the served blimp speaks: `text`, the gondola's line protocol
    /// (docs/protocol.md), or `mavlink`, as an ArduPilot Blimp in MANUAL
    /// mode would (docs/mavlink.md; fly it with a mavlink+udp:// link).
    #[arg(long, value_enum, default_value_t = ServedProtocol::Text)]
    pub protocol: ServedProtocol,
    /// Times real time.
    #[arg(long, default_value_t = 1.0, value_parser = finite_number, allow_negative_numbers = true)]
    pub speed: f64,
    /// Seed of the disturbances and sensor noise.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// TOML file whose settings override the defaults (the `[sim]` section is used).
    #[arg(short, long)]
    pub config: Option<PathBuf>,
    /// CSV file for the true state and the gust force at every tick
    /// (default: truth.csv in a new runs/sim-server-<unix time>; columns in
    /// docs/files.md); an existing file is refused without --force.
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// Write over an existing --truth file.
    #[arg(long)]
    pub force: bool,
    /// Stop after this many simulated seconds (default: until Ctrl-C).
    #[arg(long, value_parser = finite_number, allow_negative_numbers = true)]
    pub seconds: Option<f64>,
    /// Failsafe after this many simulated seconds without a command or heartbeat.
    #[arg(long, default_value_t = 2.0, value_parser = finite_number, allow_negative_numbers = true)]
    pub failsafe_timeout: f64,
    /// The failsafe motor command (0: motors off).
    #[arg(long, default_value_t = 0.0, value_parser = finite_number, allow_negative_numbers = true)]
    pub failsafe_command: f64,
    /// Who may fly the served blimp.
    #[command(flatten)]
    pub key: KeyArgs,
}

/// `blimp fly`.
#[derive(Debug, Args)]
pub struct FlyArgs {
    /// The blimp: a gondola at udp://HOST:PORT or serial:///dev/ttyUSB0?baud=115200,
    /// or a MAVLink flight controller at mavlink+udp://HOST:PORT,
    /// mavlink+udpin://HOST:PORT or mavlink+serial://PATH?baud=N (docs/mavlink.md).
    #[arg(long)]
    pub link: String,
    /// What flies: `learner` (the GP learner, learning online), or a fixed
    /// controller: `pd2t2`, `dp`, `dp-dv`, `mpc` (model-predictive control
    /// on the configured `[sim]` plant, say an identified one),
    /// `constant:U`, `excite` (the identification flight of `blimp
    /// identify`), `model:PATH` (a model.json learned by `blimp learn`,
    /// flown without learning).
    #[arg(long, default_value = "learner")]
    pub controller: String,
    /// The link's key.
    #[command(flatten)]
    pub key: KeyArgs,
    /// Print summary.json instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Seconds of online learning in this flight.
    #[arg(long, default_value_t = 300.0, value_parser = finite_number, allow_negative_numbers = true)]
    pub seconds: f64,
    /// Seconds of flying the frozen greedy policy after learning.
    #[arg(long, default_value_t = 0.0, value_parser = finite_number, allow_negative_numbers = true)]
    pub hold_seconds: f64,
    /// Continue from the checkpoint in this folder (its samples, hyperparameters, schedule), or from the model.json of a `blimp learn` folder (learned on the simulator, say).
    #[arg(long)]
    pub resume: Option<PathBuf>,
    /// Where the outputs go.
    #[command(flatten)]
    pub output: OutputArgs,
    /// Figure resolution.
    #[command(flatten)]
    pub figures: FigureArgs,
    /// Times real time (against a sim-server running at the same speed).
    #[arg(long, default_value_t = 1.0, value_parser = finite_number, allow_negative_numbers = true)]
    pub speed: f64,
    /// Flight seconds between checkpoints.
    #[arg(long, default_value_t = 30.0, value_parser = finite_number, allow_negative_numbers = true)]
    pub checkpoint_every: f64,
    /// Seconds without a reading before the controller goes to failsafe.
    #[arg(long, default_value_t = 1.0, value_parser = finite_number, allow_negative_numbers = true)]
    pub link_timeout: f64,
    /// Seed of the learner's exploration.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// TOML file whose settings override the defaults, or preset:NAME (a
    /// built-in preset, as `blimp config` prints them).
    #[arg(short, long)]
    pub config: Option<PathBuf>,
    /// Folder where solved DP policies are cached (the policy-error yardstick;
    /// default: $BLIMP_CACHE, else blimp-rl's folder in your cache).
    #[arg(long, default_value_os_t = default_cache_dir())]
    pub cache: PathBuf,
    /// Live terminal view instead of log lines.
    #[arg(long, conflicts_with = "quiet")]
    pub tui: bool,
    /// No progress lines.
    #[arg(short, long)]
    pub quiet: bool,
}

/// The experiments by name (`fig2` ... `faults`), `all` and `merge`, each
/// with what it shows, for the help and for checking the name.
fn experiment_names() -> Vec<clap::builder::PossibleValue> {
    use clap::builder::PossibleValue;
    let each =
        blimp_experiments::experiment::ALL.map(|e| PossibleValue::new(e.name()).help(e.about()));
    each.into_iter()
        .chain([
            PossibleValue::new("all").help("All of them, and report.md."),
            PossibleValue::new("merge").help("Put the slices of experiments (or of a `blimp learn` study over seeds) run with `--shard K/N` back together: `experiment merge DIR... --out DIR`."),
        ])
        .collect()
}

/// `blimp experiment`.
#[derive(Debug, Args)]
pub struct ExperimentArgs {
    /// Print the results as one JSON document instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// The experiment.
    #[arg(value_parser = clap::builder::PossibleValuesParser::new(experiment_names()))]
    pub name: String,
    /// For `merge`: the --out folders of the slices.
    #[arg(value_name = "SHARD_DIR")]
    pub shard_dirs: Vec<PathBuf>,
    /// Run only the K-th of N slices of the runs (K from 1; run i is in
    /// slice i mod N + 1), writing NAME.shard.json for `experiment merge`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<blimp_experiments::shard::Shard>,
    /// Independent runs (seeds seed, seed+1, ...).
    #[arg(long, default_value_t = 10)]
    pub runs: usize,
    /// Learning seconds of every run (default: fig2 50000, fig3 600, fig4-fig6 300).
    #[arg(long, value_parser = finite_number, allow_negative_numbers = true)]
    pub seconds: Option<f64>,
    /// Runs in parallel (default: all cores).
    #[arg(short, long)]
    pub jobs: Option<usize>,
    /// Where the outputs go.
    #[command(flatten)]
    pub output: OutputArgs,
    /// Figure resolution.
    #[command(flatten)]
    pub figures: FigureArgs,
    /// TOML file whose settings override the defaults, or preset:NAME (a
    /// built-in preset, as `blimp config` prints them).
    #[arg(short, long)]
    pub config: Option<PathBuf>,
    /// TOML file whose [learn], [gp] and [epsilon] are the learner beyond the
    /// paper (parity, variants, adaptation and the report's side by side);
    /// default: the default learner of `blimp learn`.
    #[arg(long)]
    pub learner: Option<PathBuf>,
    /// First seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Returns between hyperparameter fits in fig2's GP runs once the interval
    /// has grown (the paper's 100 would put ~500 fits of seconds in 50,000 s).
    #[arg(long, default_value_t = 2000)]
    pub fig2_refit_every: u64,
    /// Folder where solved DP policies are cached (default: $BLIMP_CACHE,
    /// else blimp-rl's folder in your cache).
    #[arg(long, default_value_os_t = default_cache_dir())]
    pub cache: PathBuf,
    /// No progress bars.
    #[arg(short, long)]
    pub quiet: bool,
}

/// `blimp eval`.
#[derive(Debug, Args)]
pub struct EvalArgs {
    /// `pd2t2`, `dp`, `dp-dv` (the DP policy of `(d, v)` alone: the DP's
    /// state without the previous command, as the paper's learner sees
    /// it), `mpc` (model-predictive control on the true plant: the limit),
    /// `constant:U`, `excite` or `model:PATH` (a model.json of `blimp learn`).
    /// Given more than once, each is flown on the same seeds and they are
    /// reported side by side.
    #[arg(long, required = true)]
    pub controller: Vec<String>,
    /// Fly the controllers (built from --config) on the simulator of this
    /// file's `[sim]` section instead: a controller tuned on an identified
    /// model, flown on the true blimp.
    #[arg(long)]
    pub plant: Option<PathBuf>,
    /// Seconds per flight (the hold's).
    #[arg(long, default_value_t = HoldProtocol::PAPER.seconds, value_parser = finite_number, allow_negative_numbers = true)]
    pub seconds: f64,
    /// Flights with seeds S, S+1, ..., S+K-1 (the same disturbances for every controller).
    #[arg(long, default_value_t = 10)]
    pub seeds: u64,
    /// First seed: flights with seeds S, S+1, ..., S+K-1.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Start height of the sensor above the floor, metres (the hold's).
    #[arg(long, default_value_t = HoldProtocol::PAPER.start_m, value_parser = finite_number, allow_negative_numbers = true)]
    pub start: f64,
    /// Target altitude, metres (default: the configuration's).
    #[arg(long, value_parser = finite_number, allow_negative_numbers = true)]
    pub target: Option<f64>,
    /// TOML file whose settings override the defaults, or preset:NAME (a
    /// built-in preset, as `blimp config` prints them).
    #[arg(short, long)]
    pub config: Option<PathBuf>,
    /// Folder where solved DP policies are cached (default: $BLIMP_CACHE,
    /// else blimp-rl's folder in your cache).
    #[arg(long, default_value_os_t = default_cache_dir())]
    pub cache: PathBuf,
}

/// `blimp baseline ...`.
#[derive(Debug, Subcommand)]
pub enum BaselineCommand {
    /// Solve (or load) the DP policy; write policy.csv and policy.png.
    Dp(DpArgs),
    /// Tune PD^2-T_2's gains by Nelder-Mead on the simulator and print them.
    TunePd2t2(TuneArgs),
}

/// `--out DIR [--force]`, shared by every command that writes a folder.
#[derive(Debug, Args)]
pub struct OutputArgs {
    /// Output folder (default: a new runs/<command>-<unix time>, with -2,
    /// -3, ... for runs started in the same second).
    #[arg(short, long)]
    pub out: Option<PathBuf>,
    /// Write into an --out folder that already holds files (they may be overwritten).
    #[arg(long)]
    pub force: bool,
}

/// `--dpi N`, shared by every command that draws figures.
#[derive(Debug, Args)]
pub struct FigureArgs {
    /// Resolution of the PNG figures, dots per inch: 100 gives 900 x 560
    /// pixels for a 9 x 5.6 in time series, 300 is print quality (each
    /// figure is written as SVG too).
    #[arg(
        long,
        default_value_t = Resolution::SCREEN.dpi(),
        value_parser = clap::value_parser!(u32)
            .range(i64::from(Resolution::MIN_DPI)..=i64::from(Resolution::MAX_DPI))
    )]
    pub dpi: u32,
}

impl FigureArgs {
    /// The checked resolution.
    pub fn resolution(&self) -> anyhow::Result<Resolution> {
        Ok(Resolution::from_dpi(self.dpi)?)
    }
}

/// `blimp baseline dp`.
#[derive(Debug, Args)]
pub struct DpArgs {
    /// Print the results as one JSON document instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Where the outputs go.
    #[command(flatten)]
    pub output: OutputArgs,
    /// Figure resolution.
    #[command(flatten)]
    pub figures: FigureArgs,
    /// TOML file whose settings override the defaults, or preset:NAME (a
    /// built-in preset, as `blimp config` prints them).
    #[arg(short, long)]
    pub config: Option<PathBuf>,
    /// Folder where solved DP policies are cached (default: $BLIMP_CACHE,
    /// else blimp-rl's folder in your cache).
    #[arg(long, default_value_os_t = default_cache_dir())]
    pub cache: PathBuf,
}

/// `blimp baseline tune-pd2t2`.
#[derive(Debug, Args)]
pub struct TuneArgs {
    /// Most Nelder-Mead iterations.
    #[arg(long, default_value_t = blimp_session::tuning::TUNING_ITERATIONS)]
    pub iterations: u64,
    /// TOML file whose settings override the defaults (its [pd2t2] is the start).
    #[arg(short, long)]
    pub config: Option<PathBuf>,
}

/// `blimp sim`.
#[derive(Debug, Args)]
pub struct SimArgs {
    /// Print the results as one JSON document instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Controller: `constant:U` with U in [-0.8, 0.8], `pd2t2`, `dp`,
    /// `dp-dv`, `mpc` (model-predictive control on the true plant), `excite`
    /// (the identification flight of `blimp identify`) or `model:PATH` (a
    /// model.json of `blimp learn`).
    #[arg(long, default_value = "constant:0.3")]
    pub controller: String,
    /// Folder where solved DP policies are cached (default: $BLIMP_CACHE,
    /// else blimp-rl's folder in your cache).
    #[arg(long, default_value_os_t = default_cache_dir())]
    pub cache: PathBuf,
    /// Simulated seconds to fly.
    #[arg(long, default_value_t = 120.0, value_parser = finite_number, allow_negative_numbers = true)]
    pub seconds: f64,
    /// Seed of every random stream (gusts, sensor noise).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Where the outputs go.
    #[command(flatten)]
    pub output: OutputArgs,
    /// TOML file whose settings override the defaults (see `blimp config`).
    #[arg(short, long)]
    pub config: Option<PathBuf>,
}

/// `blimp config`.
#[derive(Debug, Args)]
pub struct ConfigArgs {
    /// Show this file's settings merged over the defaults instead of the defaults.
    #[arg(short, long, conflicts_with = "preset")]
    pub config: Option<PathBuf>,
    /// Print a built-in preset file as it is (paper, large-heavy,
    /// small-light, leaky-payload); any command takes it as
    /// `--config preset:NAME`.
    #[arg(long, value_parser = clap::builder::PossibleValuesParser::new(blimp_session::presets::names()))]
    pub preset: Option<String>,
    /// Print the configuration as a Markdown reference (a table per
    /// section: field, value, meaning), as docs/configuration.md is.
    #[arg(long, conflicts_with = "preset")]
    pub markdown: bool,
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

/// `blimp learn`.
#[derive(Debug, Args)]
pub struct LearnArgs {
    /// Simulated seconds of online learning.
    #[arg(long, default_value_t = 300.0, value_parser = finite_number, allow_negative_numbers = true)]
    pub seconds: f64,
    /// Seed of the disturbances and of the learner's exploration.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Learn with seeds seed, seed+1, ..., seed+K-1 (in parallel, each in
    /// DIR/seed-N) and report per-seed figures and medians in DIR/seeds.json.
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// With --seeds: learn only the K-th of N slices of the seeds (K from
    /// 1; the i-th seed is in slice i mod N + 1), writing seeds.shard.json
    /// for `blimp experiment merge`.
    #[arg(long, value_name = "K/N")]
    pub shard: Option<blimp_experiments::shard::Shard>,
    /// Print summary.json (or, with --seeds, seeds.json) on stdout instead of a summary.
    #[arg(long)]
    pub json: bool,
    /// Where the outputs go.
    #[command(flatten)]
    pub output: OutputArgs,
    /// Figure resolution.
    #[command(flatten)]
    pub figures: FigureArgs,
    /// TOML file whose settings override the defaults, or preset:NAME (a
    /// built-in preset, as `blimp config` prints them).
    #[arg(short, long)]
    pub config: Option<PathBuf>,
    /// Folder where solved DP policies are cached (default: $BLIMP_CACHE,
    /// else blimp-rl's folder in your cache).
    #[arg(long, default_value_os_t = default_cache_dir())]
    pub cache: PathBuf,
    /// Seconds of the evaluation hold after learning.
    #[arg(long, default_value_t = HoldProtocol::PAPER.seconds, value_parser = finite_number, allow_negative_numbers = true)]
    pub hold_seconds: f64,
    /// Start height of the hold (and of its PD^2-T_2 comparison), metres.
    #[arg(long, default_value_t = HoldProtocol::PAPER.start_m, value_parser = finite_number, allow_negative_numbers = true)]
    pub hold_start: f64,
    /// No progress bar.
    #[arg(short, long)]
    pub quiet: bool,
    /// Live terminal view instead of the progress bar (a single run only).
    #[arg(long, conflicts_with = "quiet")]
    pub tui: bool,
}

/// A flag's number: any finite decimal, negative ones included (so that
/// `--seconds -5` reaches the range check that names the flag, instead of
/// being taken for an unknown flag). `nan` and `inf` are refused here:
/// nothing a flag sets means anything at either.
fn finite_number(text: &str) -> Result<f64, String> {
    match text.trim().parse::<f64>() {
        Ok(v) if v.is_finite() => Ok(v),
        Ok(_) => Err(format!("`{text}` is not a finite number")),
        Err(_) => Err(format!("`{text}` is not a number")),
    }
}
