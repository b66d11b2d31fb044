//! `blimp experiment` as a library: the paper's figures 2-6 regenerated from
//! independent seeded runs, in parallel, each written as NAME.csv / .json /
//! .png / .svg, and for all five a report beside the paper's claims.
//!
//! Every run uses the deterministic fit mode (hyperparameters refitted in
//! place at fixed sample counts), so the same command gives the same
//! numbers; the background mode differs only in where the fit runs.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::Context as _;
use blimp_baseline::{dp_reference, DpPolicy};
use blimp_plot::Resolution;
use blimp_session::config::Config;
use blimp_session::controllers::dp_policy;
use indicatif::MultiProgress;
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::{Map, Value};

use crate::beyond;
use crate::figures::{self, Figure};
use crate::progress::{say, Progress};
use crate::report;
use crate::results::FigureResult;
use crate::shard::{self, Merged, Shard, ShardFile};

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
    /// All runs, a slice of them, or the runs of merged slices.
    pub plan: &'a Plan<'a>,
    /// When the present experiment started (a slice's wall time counts its
    /// setup too: a PD^2-T_2 tuning, a DP solved).
    pub experiment_started: std::sync::Mutex<Instant>,
}

/// Where an experiment's runs come from.
pub enum Plan<'a> {
    /// Fly every run.
    Whole,
    /// Fly one slice and write its records to `NAME.shard.json`.
    Shard {
        /// Which slice.
        shard: Shard,
        /// What every slice of the experiment shares (see [`ShardFile`]).
        settings: Value,
        /// Where the configuration came from, for the report.
        labels: Value,
    },
    /// Take every run from slices flown before, by experiment.
    Merge(&'a BTreeMap<String, Merged>),
}

impl Context<'_> {
    /// Progress over `total` simulated seconds for one experiment.
    pub fn bar(&self, name: &str, total: u64) -> Progress {
        if self.quiet || matches!(self.plan, Plan::Merge(_)) {
            return Progress::hidden();
        }
        Progress::new(self.bars, name, total)
    }

    /// The seeds of the runs.
    pub fn seeds(&self) -> Vec<u64> {
        (0..self.runs as u64).map(|k| self.seed + k).collect()
    }

    /// How many of the experiment's runs this process flies (for the bars):
    /// all, a slice's, or none when merging.
    pub fn flown(&self) -> usize {
        self.flown_of(self.runs)
    }

    /// How many of `runs` runs this process flies.
    pub(crate) fn flown_of(&self, runs: usize) -> usize {
        match self.plan {
            Plan::Whole => runs,
            Plan::Shard { shard, .. } => shard.runs_in(runs),
            Plan::Merge(_) => 0,
        }
    }

    /// Every run's record in seed order: flown here by `fly` (in parallel)
    /// or taken from merged slices. In a shard the slice's runs are flown,
    /// written to `NAME.shard.json`, and `None` is returned: the experiment's
    /// tables and figures wait for the merge.
    pub fn each_run<R>(
        &self,
        experiment: &str,
        progress: &Progress,
        fly: impl Fn(u64) -> anyhow::Result<R> + Sync,
    ) -> anyhow::Result<Option<Vec<R>>>
    where
        R: Serialize + DeserializeOwned + Send,
    {
        self.each_run_of(experiment, &self.seeds(), progress, fly)
    }

    /// [`Context::each_run`] over the runs of `seeds` (one for figures 4
    /// and 5, which show one run).
    pub fn each_run_of<R>(
        &self,
        experiment: &str,
        seeds: &[u64],
        progress: &Progress,
        fly: impl Fn(u64) -> anyhow::Result<R> + Sync,
    ) -> anyhow::Result<Option<Vec<R>>>
    where
        R: Serialize + DeserializeOwned + Send,
    {
        progress.expect_runs(self.flown_of(seeds.len()));
        let fly = |seed| {
            let record = fly(seed);
            progress.run_done();
            record
        };
        match self.plan {
            Plan::Whole => Ok(Some(
                seeds
                    .par_iter()
                    .map(|seed| fly(*seed))
                    .collect::<anyhow::Result<_>>()?,
            )),
            Plan::Shard {
                shard,
                settings,
                labels,
            } => {
                let mine: Vec<(usize, u64)> = seeds
                    .iter()
                    .copied()
                    .enumerate()
                    .filter(|(i, _)| shard.holds(*i))
                    .collect();
                let runs = mine
                    .par_iter()
                    .map(|&(index, seed)| -> anyhow::Result<shard::RunRecord> {
                        Ok(shard::encode(experiment, index, seed, &fly(seed)?)?)
                    })
                    .collect::<anyhow::Result<_>>()?;
                let wall_seconds = self
                    .experiment_started
                    .lock()
                    .map_or(0.0, |t| t.elapsed().as_secs_f64());
                shard::write(
                    self.out,
                    &ShardFile::of_this_build(
                        experiment,
                        *shard,
                        seeds,
                        settings.clone(),
                        labels.clone(),
                        wall_seconds,
                        runs,
                    ),
                )?;
                Ok(None)
            }
            Plan::Merge(merged) => {
                let runs = merged.get(experiment).ok_or_else(|| {
                    anyhow::anyhow!("the shards hold no runs of {experiment}: pass the shards' folders of every experiment to merge")
                })?;
                if runs.seeds != seeds {
                    anyhow::bail!(
                        "the shards of {experiment} hold the runs of seeds {:?}, its settings ask for {seeds:?}",
                        runs.seeds
                    );
                }
                Ok(Some(shard::decode(runs)?))
            }
        }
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
    /// Fly only this slice of the runs and write `NAME.shard.json`
    /// (merged by [`merge`]).
    pub shard: Option<Shard>,
}

/// One figure done: what it found and how long it took.
pub struct Done {
    /// The figure's outcome.
    pub outcome: Outcome,
    /// Wall time, seconds.
    pub wall_s: f64,
}

/// What `blimp experiment --json` prints: each finished experiment with its
/// finding, JSON file and wall time, and the folder (fields in alphabetical
/// order, as the first releases printed them).
#[derive(Debug, Clone, serde::Serialize)]
pub struct DoneReport {
    /// The finished experiments.
    pub experiments: Vec<DoneEntry>,
    /// The output folder.
    pub out: PathBuf,
}

/// One finished experiment in a [`DoneReport`].
#[derive(Debug, Clone, serde::Serialize)]
pub struct DoneEntry {
    /// Its name.
    pub experiment: String,
    /// What it found, in a line.
    pub finding: String,
    /// Its JSON file.
    pub json: PathBuf,
    /// Wall time, seconds.
    pub wall_seconds: f64,
}

impl DoneReport {
    /// The report of `done`, written into `out`.
    pub fn of(out: &Path, done: &[Done]) -> DoneReport {
        DoneReport {
            out: out.to_path_buf(),
            experiments: done
                .iter()
                .map(|d| DoneEntry {
                    experiment: d.outcome.name.to_string(),
                    finding: d.outcome.finding.clone(),
                    wall_seconds: d.wall_s,
                    json: out.join(format!("{}.json", d.outcome.name)),
                })
                .collect(),
        }
    }
}

/// The warning to give when `--config` (`file`) sets a learner that none
/// of `figures` flies: those beyond the paper fly `--learner`'s on the
/// configured blimp, and a lever passed through `--config` to them was
/// silently dropped (a whole fault campaign came back as the default's,
/// run for run). `None`: nothing to warn of.
pub fn unread_learner(
    figures: &[Figure],
    config: &Config,
    learner: &Config,
    file: &Path,
    learner_name: &str,
) -> Option<String> {
    if figures.iter().any(|f| f.flies_the_configured_learner()) {
        return None;
    }
    // The file loaded a moment ago; unreadable now, it sets nothing to warn of.
    let text = std::fs::read_to_string(file).unwrap_or_default();
    let dropped = blimp_session::presets::learner_sections_dropped(&text, config, learner);
    if dropped.is_empty() {
        return None;
    }
    let sections: Vec<String> = dropped.iter().map(|s| format!("[{s}]")).collect();
    Some(format!(
        "{} of {} {} not read: this experiment flies the learner of --learner ({learner_name}) on the blimp of --config; pass the file with --learner to fly its learner",
        sections.join(", "),
        file.display(),
        if dropped.len() == 1 { "is" } else { "are" },
    ))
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

/// The figures an experiment's name stands for: `all`, or one of [`ALL`]'s
/// names (`fig2`, ..., `faults`).
pub fn figures_named(name: &str) -> Option<Vec<Figure>> {
    if name == "all" {
        return Some(ALL.to_vec());
    }
    ALL.into_iter().find(|f| f.name() == name).map(|f| vec![f])
}

/// A configuration and the name the report gives it.
pub type Named = (Config, String);

/// What the paper's experiments run with: the configuration (`config`, or
/// the paper preset: they reproduce the paper's learner unless told
/// otherwise) and the learner beside the paper's (`learner`'s `[learn]`,
/// `[gp]` and `[epsilon]`, or the default learner).
pub fn configurations(
    config: Option<&Path>,
    learner: Option<&Path>,
) -> anyhow::Result<(Named, Named)> {
    let config = match config {
        Some(path) => (Config::load(path)?, path.display().to_string()),
        None => (
            blimp_session::presets::PAPER.config()?,
            format!("{} (built in)", blimp_session::presets::PAPER.name),
        ),
    };
    let learner = match learner {
        Some(path) => (Config::load(path)?, path.display().to_string()),
        None => (Config::default(), "the default learner".to_string()),
    };
    Ok((config, learner))
}

/// The figures `experiment all` also shows for the default learner.
pub const SIDE_BY_SIDE: [Figure; 3] = [Figure::Fig2, Figure::Fig3, Figure::Fig6];

/// Subfolder of `experiment all`'s output with the default learner's figures.
pub const DEFAULT_LEARNER_DIR: &str = "default-learner";

/// What every slice of an experiment run with `config` shares: the
/// settings besides the seed that decide its runs.
fn shared_settings(config: &Config, settings: &ExperimentSettings) -> anyhow::Result<Value> {
    Ok(serde_json::json!({
        "runs": settings.runs,
        "seed": settings.seed,
        "seconds": settings.seconds,
        "fig2_refit_every": settings.fig2_refit_every,
        "config": serde_json::to_value(config)?,
        "learner": serde_json::to_value(&settings.learner)?,
    }))
}

/// Where the configuration came from, for the report of a merge.
fn labels(settings: &ExperimentSettings) -> Value {
    serde_json::json!({
        "config_name": settings.config_name,
        "config_file": settings.config_file,
        "learner_name": settings.learner_name,
        "learner_file": settings.learner_file,
    })
}

/// Run `figures` with `config` into `out`, in order: all their runs, the
/// slice of `shard`, or the runs of `merged`.
fn run_figures(
    config: &Config,
    settings: &ExperimentSettings,
    figures: &[Figure],
    out: &Path,
    bars: &MultiProgress,
    merged: Option<&BTreeMap<String, Merged>>,
) -> anyhow::Result<Vec<Done>> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let dp = dp_policy(config, &settings.cache)?;
    let reference = dp_reference(&dp);
    let plan = match (merged, settings.shard) {
        (Some(merged), _) => Plan::Merge(merged),
        (None, Some(shard)) => Plan::Shard {
            shard,
            settings: shared_settings(config, settings)?,
            labels: labels(settings),
        },
        (None, None) => Plan::Whole,
    };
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
        plan: &plan,
        experiment_started: std::sync::Mutex::new(Instant::now()),
    };
    let mut done = Vec::new();
    // Figures 4 and 5 show the same run (as in the paper).
    let mut single = None;
    for name in figures {
        let wall = Instant::now();
        if let Ok(mut started) = context.experiment_started.lock() {
            *started = wall;
        }
        let outcome = match name {
            Figure::Fig2 => figures::fig2(&context)?,
            Figure::Fig3 => figures::fig3(&context)?,
            Figure::Fig4 | Figure::Fig5 => {
                if single.is_none() {
                    // Flown (or merged) once for both; None in a shard.
                    single = Some(figures::single_run(&context)?);
                }
                match single.as_ref().and_then(Option::as_ref) {
                    Some(run) if *name == Figure::Fig4 => Some(figures::fig4(&context, run)?),
                    Some(run) => Some(figures::fig5(&context, run)?),
                    None => None,
                }
            }
            Figure::Fig6 => figures::fig6(&context)?,
            Figure::Parity => beyond::parity(&context)?,
            Figure::Variants => beyond::variants(&context)?,
            Figure::Adapt => beyond::adapt(&context)?,
            Figure::Faults => crate::faults::faults(&context)?,
        };
        // A merge's figure took the slices' time, not the merge's.
        let wall_s = match merged.and_then(|m| m.get(name.shard_name())) {
            Some(runs) => runs.wall_seconds,
            None => wall.elapsed().as_secs_f64(),
        };
        let Some(outcome) = outcome else {
            if !settings.quiet {
                say(
                    bars,
                    format!(
                        "{}: shard {} of its runs written to {} ({wall_s:.0} s)",
                        name.name(),
                        settings.shard.map_or_else(String::new, |s| s.to_string()),
                        out.display()
                    ),
                );
            }
            continue;
        };
        write_outcome(out, &outcome, wall_s)?;
        if !settings.quiet {
            say(
                bars,
                format!("{}: {} ({:.0} s)", outcome.name, outcome.finding, wall_s),
            );
        }
        done.push(Done { outcome, wall_s });
    }
    Ok(done)
}

pub use blimp_session::SettingsError;

fn refuse(message: String) -> anyhow::Result<Vec<Done>> {
    Err(SettingsError(message).into())
}

/// Run the experiments of `settings` into `settings.out`.
pub fn run(config: &Config, settings: &ExperimentSettings) -> anyhow::Result<Vec<Done>> {
    blimp_session::settings::seed_range(settings.seed, settings.runs as u64, "--runs")?;
    if let Some(s) = settings.seconds {
        blimp_session::settings::in_range("--seconds", s, 1.0, blimp_flight::LONGEST_FLIGHT_S)?;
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
    let done = pool.install(|| {
        run_figures(
            config,
            settings,
            &settings.figures,
            &settings.out,
            &bars,
            None,
        )
    })?;
    if settings.figures == ALL {
        // The same blimp with the default learner, for the report's side by
        // side of what the paper's method gives and what the default does.
        let default_learner = blimp_session::presets::with_learner_of(config, &settings.learner);
        let beside = pool.install(|| {
            run_figures(
                &default_learner,
                settings,
                &SIDE_BY_SIDE,
                &settings.out.join(DEFAULT_LEARNER_DIR),
                &bars,
                None,
            )
        })?;
        // A slice has no figures to report on: the merge writes the report.
        if settings.shard.is_none() {
            report::write(
                config,
                settings,
                &done,
                &beside,
                started.elapsed().as_secs_f64(),
            )?;
        }
    }
    Ok(done)
}

/// How `blimp experiment merge` writes what it merges.
#[derive(Debug, Clone)]
pub struct MergeSettings {
    /// Output folder.
    pub out: PathBuf,
    /// Resolution of the PNG figures.
    pub resolution: Resolution,
    /// Folder where solved DP policies are cached.
    pub cache: PathBuf,
    /// Threads.
    pub jobs: Option<usize>,
    /// No findings on stderr.
    pub quiet: bool,
}

/// What a merge put together.
pub enum MergeOutcome {
    /// The slices of a `blimp learn --seeds` study: its `seeds.json`.
    Study {
        /// The study.
        study: crate::study::SeedStudy,
        /// How many slices it came in.
        shards: usize,
    },
    /// The slices of experiments: their figures.
    Experiments(Vec<Done>),
}

/// `blimp experiment merge DIR... --out DIR`: the slices in `dirs`, of
/// experiments or of a study over seeds, into the outputs the unsharded
/// command writes.
pub fn merge_folders(dirs: &[PathBuf], merge: &MergeSettings) -> anyhow::Result<MergeOutcome> {
    let merged = shard::merge(dirs)?;
    if let Some(study) = merged.get(crate::study::STUDY_SHARD) {
        if merged.len() > 1 {
            return Err(SettingsError(
                "the folders hold the slices of a `blimp learn --seeds` study and of experiments: merge them separately".into(),
            )
            .into());
        }
        return Ok(MergeOutcome::Study {
            study: crate::study::merge_study(study, &merge.out)?,
            shards: study.shards,
        });
    }
    Ok(MergeOutcome::Experiments(self::merge(
        &merged, dirs, merge,
    )?))
}

/// Write the outputs the unsharded experiments write from the runs of
/// their merged slices ([`shard::merge`]): every figure found, in [`ALL`]'s order.
/// With every experiment of `all` merged, the default learner's figures
/// are merged from the slices' `default-learner` folders and `report.md`
/// is written, as `blimp experiment all` does.
pub fn merge(
    merged: &BTreeMap<String, Merged>,
    dirs: &[PathBuf],
    merge: &MergeSettings,
) -> anyhow::Result<Vec<Done>> {
    let figures: Vec<Figure> = ALL
        .into_iter()
        .filter(|f| merged.contains_key(f.shard_name()))
        .collect();
    if let Some(stray) = merged
        .keys()
        .find(|name| !figures.iter().any(|f| f.shard_name() == name.as_str()))
    {
        anyhow::bail!(
            "the shards hold runs of `{stray}`, which is not an experiment this blimp knows"
        );
    }
    // Every experiment of one merge must come from one command: the same
    // settings (the per-experiment check already compared the slices).
    let first = &merged[figures[0].shard_name()];
    for f in &figures[1..] {
        let other = &merged[f.shard_name()];
        if let Some(what) = shard::first_difference("settings", &first.settings, &other.settings) {
            anyhow::bail!(
                "{} and {} were run with different settings ({what}): merge them separately",
                figures[0].name(),
                f.name()
            );
        }
    }
    let decode = |key: &str| -> anyhow::Result<Config> {
        let config: Config = serde_json::from_value(first.settings[key].clone())
            .with_context(|| format!("the shards' {key} configuration does not read"))?;
        config.validate(&format!("the shards' {key} configuration"))?;
        Ok(config)
    };
    let label = |key: &str| first.labels[key].as_str().unwrap_or_default().to_owned();
    let file = |key: &str| first.labels[key].as_str().map(PathBuf::from);
    let config = decode("config")?;
    let number = |key: &str| {
        first.settings[key]
            .as_u64()
            .ok_or_else(|| anyhow::anyhow!("the shards' settings lack `{key}`"))
    };
    let settings = ExperimentSettings {
        figures: figures.clone(),
        runs: usize::try_from(number("runs")?)?,
        seed: number("seed")?,
        seconds: first.settings["seconds"].as_f64(),
        jobs: merge.jobs,
        fig2_refit_every: number("fig2_refit_every")?,
        out: merge.out.clone(),
        resolution: merge.resolution,
        cache: merge.cache.clone(),
        config_name: label("config_name"),
        config_file: file("config_file"),
        learner: decode("learner")?,
        learner_name: label("learner_name"),
        learner_file: file("learner_file"),
        quiet: merge.quiet,
        shard: None,
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(merge.jobs.unwrap_or(0))
        .build()
        .context("cannot start the worker threads")?;
    let bars = MultiProgress::new();
    let done = pool.install(|| {
        run_figures(
            &config,
            &settings,
            &figures,
            &merge.out,
            &bars,
            Some(merged),
        )
    })?;
    if figures == ALL {
        let beside_dirs: Vec<PathBuf> = dirs.iter().map(|d| d.join(DEFAULT_LEARNER_DIR)).collect();
        let beside_runs = shard::merge(&beside_dirs)
            .context("the slices of `experiment all` hold the default learner's runs in their default-learner folders")?;
        let default_learner = blimp_session::presets::with_learner_of(&config, &settings.learner);
        let beside = pool.install(|| {
            run_figures(
                &default_learner,
                &settings,
                &SIDE_BY_SIDE,
                &merge.out.join(DEFAULT_LEARNER_DIR),
                &bars,
                Some(&beside_runs),
            )
        })?;
        let wall_s = done.iter().chain(&beside).map(|d| d.wall_s).sum();
        report::write(&config, &settings, &done, &beside, wall_s)?;
    }
    Ok(done)
}
