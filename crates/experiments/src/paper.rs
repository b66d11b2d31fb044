//! `blimp experiment` as a library: the paper's figures 2-6 regenerated from
//! independent seeded runs, in parallel, each written as NAME.csv / .json /
//! .png / .svg, and for all five a report beside the paper's claims.
//!
//! Every run uses the deterministic fit mode (hyperparameters refitted in
//! place at fixed sample counts), so the same command gives the same
//! numbers; the background mode differs only in where the fit runs.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use blimp_baseline::{dp_reference, DpPolicy};
use blimp_flight::config::Config;
use blimp_flight::controllers::dp_policy;
use blimp_plot::Resolution;
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use serde_json::{Map, Value};

use crate::beyond;
use crate::figures::{self, Figure};
use crate::report;
use crate::results::FigureResult;

/// What one experiment produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Outcome {
    /// `fig2` ... `fig6`.
    pub name: &'static str,
    /// The figure's rows and summary, typed.
    pub result: FigureResult,
    /// The paper's claim, in its words.
    pub claim: &'static str,
    /// What we measured, in one or two sentences with the numbers.
    pub finding: String,
}

/// What every experiment needs.
pub struct Context<'a> {
    /// The configuration (defaults overridden by `--config`).
    pub config: &'a Config,
    /// The learner beyond the paper (its `[learn]`, `[gp]` and `[epsilon]`;
    /// the rest is ignored): what the parity, variant and adaptation
    /// experiments test and the report shows beside the paper's.
    pub learner: &'a Config,
    /// The DP policy the policy error is measured against.
    pub dp: &'a DpPolicy,
    /// The DP's actions on the policy-error grid.
    pub reference: &'a [f64],
    /// Independent runs.
    pub runs: usize,
    /// First seed; run k uses seed + k.
    pub seed: u64,
    /// Learning seconds, if given (else each experiment's default).
    pub seconds: Option<f64>,
    /// Hyperparameter refit interval of fig2's long runs, returns.
    pub fig2_refit_every: u64,
    /// Output folder.
    pub out: &'a Path,
    /// Resolution of the PNG figures.
    pub resolution: Resolution,
    /// Folder where solved DP policies are cached (for the variant blimps').
    pub cache: &'a Path,
    /// Progress bars.
    pub bars: &'a MultiProgress,
    /// Whether to draw bars.
    pub quiet: bool,
}

impl Context<'_> {
    /// A bar over `total` simulated seconds for one experiment.
    pub fn bar(&self, name: &str, total: u64) -> ProgressBar {
        if self.quiet {
            return ProgressBar::hidden();
        }
        let bar = self.bars.add(ProgressBar::new(total));
        bar.set_style(
            ProgressStyle::with_template(
                "{prefix:>5} {bar:30} {percent:>3}% {elapsed:>4} eta {eta}",
            )
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        bar.set_prefix(name.to_string());
        bar
    }

    /// The seeds of the runs.
    pub fn seeds(&self) -> Vec<u64> {
        (0..self.runs as u64).map(|k| self.seed + k).collect()
    }
}

fn field(v: f64) -> String {
    if v.is_finite() {
        v.to_string()
    } else {
        String::new()
    }
}

fn json_number(v: f64) -> Value {
    serde_json::Number::from_f64(v).map_or(Value::Null, Value::Number)
}

/// What NAME.json says it is, so that a reader can refuse a file it does not know.
pub const EXPERIMENT_FORMAT: &str = "blimp-rl experiment";
/// Raised when a field of NAME.json changes meaning or goes away.
pub const EXPERIMENT_VERSION: u32 = 1;

/// Write NAME.csv and NAME.json (the figures are drawn by each experiment).
fn write_outcome(out: &Path, outcome: &Outcome, wall_s: f64) -> anyhow::Result<()> {
    let (columns, rows) = outcome.result.table();
    let csv_path = out.join(format!("{}.csv", outcome.name));
    let mut csv = csv::Writer::from_path(&csv_path)
        .with_context(|| format!("cannot create {}", csv_path.display()))?;
    csv.write_record(&columns)?;
    for row in &rows {
        csv.write_record(row.iter().map(|v| field(*v)))?;
    }
    csv.flush()?;
    let mut json = Map::new();
    json.insert("format".into(), EXPERIMENT_FORMAT.into());
    json.insert("version".into(), EXPERIMENT_VERSION.into());
    json.insert("experiment".into(), outcome.name.into());
    json.insert("paper_claim".into(), outcome.claim.into());
    json.insert("finding".into(), outcome.finding.clone().into());
    if let Value::Object(summary) = outcome.result.summary_json()? {
        json.extend(summary);
    }
    json.insert("wall_seconds".into(), json_number(wall_s));
    json.insert("columns".into(), columns.into());
    json.insert(
        "rows".into(),
        Value::Array(
            rows.iter()
                .map(|r| Value::Array(r.iter().map(|v| json_number(*v)).collect()))
                .collect(),
        ),
    );
    let json_path = out.join(format!("{}.json", outcome.name));
    std::fs::write(
        &json_path,
        serde_json::to_string_pretty(&Value::Object(json))? + "\n",
    )
    .with_context(|| format!("cannot write {}", json_path.display()))?;
    Ok(())
}

/// What `blimp experiment` is asked to do (checked by [`run`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentSettings {
    /// Which figures, in order; all five also write `report.md`.
    pub figures: Vec<Figure>,
    /// Independent runs (seeds `seed`, `seed + 1`, ...).
    pub runs: usize,
    /// First seed.
    pub seed: u64,
    /// Learning seconds of every run (default: each figure's).
    pub seconds: Option<f64>,
    /// Runs in parallel (`None`: all cores).
    pub jobs: Option<usize>,
    /// Returns between hyperparameter fits in fig2's GP runs.
    pub fig2_refit_every: u64,
    /// Output folder.
    pub out: PathBuf,
    /// Resolution of the PNG figures.
    pub resolution: Resolution,
    /// Folder where solved DP policies are cached.
    pub cache: PathBuf,
    /// Where the configuration came from, for the report: a file given
    /// with `--config`, or the built-in paper preset.
    pub config_name: String,
    /// Whether the configuration came from `--config` (the report then
    /// repeats the flag).
    pub config_file: Option<PathBuf>,
    /// The learner beyond the paper: the defaults, or `--learner FILE`'s
    /// `[learn]`, `[gp]` and `[epsilon]`.
    pub learner: Config,
    /// Where that learner came from, for the report.
    pub learner_name: String,
    /// The `--learner` file, if one was given (the report repeats the flag).
    pub learner_file: Option<PathBuf>,
    /// No progress bars or findings on stderr.
    pub quiet: bool,
}

/// One figure done: what it found and how long it took.
pub struct Done {
    /// The figure's outcome.
    pub outcome: Outcome,
    /// Wall time, seconds.
    pub wall_s: f64,
}

/// Every figure in [`Figure`] order, for `all`.
pub const ALL: [Figure; 9] = [
    Figure::Fig2,
    Figure::Fig3,
    Figure::Fig4,
    Figure::Fig5,
    Figure::Fig6,
    Figure::Parity,
    Figure::Variants,
    Figure::Adapt,
    Figure::Faults,
];

/// The figures `experiment all` also shows for the default learner.
pub const SIDE_BY_SIDE: [Figure; 3] = [Figure::Fig2, Figure::Fig3, Figure::Fig6];

/// Subfolder of `experiment all`'s output with the default learner's figures.
pub const DEFAULT_LEARNER_DIR: &str = "default-learner";

/// Run `figures` with `config` into `out`, in order.
fn run_figures(
    config: &Config,
    settings: &ExperimentSettings,
    figures: &[Figure],
    out: &Path,
    bars: &MultiProgress,
) -> anyhow::Result<Vec<Done>> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let dp = dp_policy(config, &settings.cache)?;
    let reference = dp_reference(&dp);
    let context = Context {
        config,
        learner: &settings.learner,
        dp: &dp,
        reference: &reference,
        runs: settings.runs,
        seed: settings.seed,
        seconds: settings.seconds,
        fig2_refit_every: settings.fig2_refit_every,
        out,
        resolution: settings.resolution,
        cache: &settings.cache,
        bars,
        quiet: settings.quiet,
    };
    let mut done = Vec::new();
    // Figures 4 and 5 show the same run (as in the paper).
    let mut single = None;
    for name in figures {
        let wall = Instant::now();
        let outcome = match name {
            Figure::Fig2 => figures::fig2(&context)?,
            Figure::Fig3 => figures::fig3(&context)?,
            Figure::Fig4 | Figure::Fig5 => {
                let run = match single.take() {
                    Some(run) => run,
                    None => figures::single_run(&context)?,
                };
                let outcome = if *name == Figure::Fig4 {
                    figures::fig4(&context, &run)?
                } else {
                    figures::fig5(&context, &run)?
                };
                single = Some(run);
                outcome
            }
            Figure::Fig6 => figures::fig6(&context)?,
            Figure::Parity => beyond::parity(&context)?,
            Figure::Variants => beyond::variants(&context)?,
            Figure::Adapt => beyond::adapt(&context)?,
            Figure::Faults => crate::faults::faults(&context)?,
        };
        let wall_s = wall.elapsed().as_secs_f64();
        write_outcome(out, &outcome, wall_s)?;
        if !settings.quiet {
            bars.println(format!(
                "{}: {} ({:.0} s)",
                outcome.name, outcome.finding, wall_s
            ))?;
        }
        done.push(Done { outcome, wall_s });
    }
    Ok(done)
}

/// Settings that cannot work (`--runs 0`, a seed range past the largest
/// seed), named by the flag that sets them.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct SettingsError(pub String);

fn refuse(message: String) -> anyhow::Result<Vec<Done>> {
    Err(SettingsError(message).into())
}

/// Run the experiments of `settings` into `settings.out`.
pub fn run(config: &Config, settings: &ExperimentSettings) -> anyhow::Result<Vec<Done>> {
    if settings.runs == 0 {
        return refuse("--runs must be at least 1".into());
    }
    if settings
        .seed
        .checked_add(settings.runs as u64 - 1)
        .is_none()
    {
        return refuse(format!(
            "--seed {} with --runs {} runs past the largest seed, {}",
            settings.seed,
            settings.runs,
            u64::MAX
        ));
    }
    if let Some(s) = settings.seconds {
        if !(1.0..=blimp_flight::LONGEST_FLIGHT_S).contains(&s) {
            return refuse(format!(
                "--seconds must be a number in [1, {}], not {s}",
                blimp_flight::LONGEST_FLIGHT_S
            ));
        }
    }
    if settings.fig2_refit_every == 0 {
        return refuse("--fig2-refit-every must be at least 1".into());
    }
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(settings.jobs.unwrap_or(0))
        .build()
        .context("cannot start the worker threads")?;
    let started = Instant::now();
    let bars = MultiProgress::new();
    let done =
        pool.install(|| run_figures(config, settings, &settings.figures, &settings.out, &bars))?;
    if settings.figures == ALL {
        // The same blimp with the default learner, for the report's side by
        // side of what the paper's method gives and what the default does.
        let default_learner = blimp_flight::presets::with_learner_of(config, &settings.learner);
        let beside = pool.install(|| {
            run_figures(
                &default_learner,
                settings,
                &SIDE_BY_SIDE,
                &settings.out.join(DEFAULT_LEARNER_DIR),
                &bars,
            )
        })?;
        report::write(
            config,
            settings,
            &done,
            &beside,
            started.elapsed().as_secs_f64(),
        )?;
    }
    Ok(done)
}
