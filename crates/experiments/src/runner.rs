//! The experiment runner, `blimp experiment` as a library: the paper's
//! figures 2-6 and the experiments beyond it regenerated from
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
use blimp_baseline::dp_reference;
use blimp_plot::Resolution;
use blimp_session::config::Config;
use blimp_session::controllers::dp_policy;
use indicatif::MultiProgress;
use serde_json::{Map, Value};

use crate::beyond;
use crate::experiment::{
    experiments_named, Context, Done, Experiment, ExperimentSettings, Outcome, Plan, ALL,
    DEFAULT_LEARNER_DIR, SIDE_BY_SIDE,
};
use crate::figures;
use crate::progress::say;
use crate::report;
use crate::shard::{self, Merged, Shard};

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
    json.insert(
        "blimp_version".into(),
        blimp_core::provenance::BLIMP_VERSION.into(),
    );
    json.insert("commit".into(), blimp_core::provenance::COMMIT.into());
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

/// What a slice of experiments (`--shard K/N`) did. Serialised in
/// alphabetical order, as the first releases printed it.
#[derive(Debug, Clone, serde::Serialize)]
pub struct ExperimentSlice {
    /// The experiments of the slice, by name.
    pub experiments: Vec<&'static str>,
    /// The slice's folder.
    pub out: PathBuf,
    /// Which slice (`K/N`).
    pub shard: String,
    /// Wall time, seconds.
    pub wall_seconds: f64,
}

impl std::fmt::Display for ExperimentSlice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "wrote slice {} of {} to {} in {:.0} s; put the slices together with `blimp experiment merge DIR... --out DIR`",
            self.shard,
            self.experiments.join(", "),
            self.out.display(),
            self.wall_seconds
        )
    }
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
    figures: &[Experiment],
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
    let flown = if figures.iter().all(|f| *f == Experiment::Ladder) {
        "the learners of presets/ladder/ on the blimp of --config".to_string()
    } else {
        format!("the learner of --learner ({learner_name}) on the blimp of --config; pass the file with --learner to fly its learner")
    };
    Some(format!(
        "{} of {} {} not read: this experiment flies {flown}",
        sections.join(", "),
        file.display(),
        if dropped.len() == 1 { "is" } else { "are" },
    ))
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

/// What `blimp experiment NAME` (or Python's `run_experiment`) is asked,
/// as given; [`ExperimentRequest::check`] reads its files and names its
/// experiments into the configuration and the [`ExperimentSettings`].
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentRequest {
    /// `all`, or one experiment's name.
    pub name: String,
    /// Independent runs.
    pub runs: usize,
    /// First seed.
    pub seed: u64,
    /// Learning seconds of every run (default: each experiment's).
    pub seconds: Option<f64>,
    /// Runs in parallel (`None`: all cores).
    pub jobs: Option<usize>,
    /// Returns between hyperparameter fits in fig2's GP runs.
    pub fig2_refit_every: u64,
    /// Resolution of the PNG figures.
    pub resolution: Resolution,
    /// Folder where solved DP policies are cached.
    pub cache: PathBuf,
    /// `--config`: the blimp and the paper's learner (default: the paper preset).
    pub config_file: Option<PathBuf>,
    /// `--learner`: the learner beyond the paper (default: the default learner).
    pub learner_file: Option<PathBuf>,
    /// What the report calls `config_file` and `learner_file`, when they are
    /// copies of the user's files (a worker's); by default their paths.
    pub names_as: (Option<String>, Option<String>),
    /// No progress bars or findings on stderr.
    pub quiet: bool,
    /// Fly only this slice of the runs.
    pub shard: Option<Shard>,
}

impl ExperimentRequest {
    /// The configuration to run with and the settings, writing into `out`;
    /// refused if the name names no experiment, a file does not load, or a
    /// count or duration cannot work.
    pub fn check(self, out: PathBuf) -> anyhow::Result<(Config, ExperimentSettings)> {
        let Some(figures) = experiments_named(&self.name) else {
            let names: Vec<&str> = ALL.iter().map(|e| e.name()).collect();
            return Err(SettingsError(format!(
                "`{}` names no experiment: all, {}",
                self.name,
                names.join(", ")
            ))
            .into());
        };
        let ((config, config_name), (learner, learner_name)) =
            configurations(self.config_file.as_deref(), self.learner_file.as_deref())?;
        let (config_as, learner_as) = self.names_as;
        let settings = ExperimentSettings {
            figures,
            runs: self.runs,
            seed: self.seed,
            seconds: self.seconds,
            jobs: self.jobs,
            fig2_refit_every: self.fig2_refit_every,
            out,
            resolution: self.resolution,
            cache: self.cache,
            config_name: config_as.clone().unwrap_or(config_name),
            config_file: config_as.map(PathBuf::from).or(self.config_file),
            learner,
            learner_name: learner_as.clone().unwrap_or(learner_name),
            learner_file: learner_as.map(PathBuf::from).or(self.learner_file),
            quiet: self.quiet,
            shard: self.shard,
        };
        check_settings(&settings)?;
        Ok((config, settings))
    }
}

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
    figures: &[Experiment],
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
        config_name: &settings.config_name,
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
            Experiment::Fig2 => figures::fig2(&context)?,
            Experiment::Fig3 => figures::fig3(&context)?,
            Experiment::Fig4 | Experiment::Fig5 => {
                if single.is_none() {
                    // Flown (or merged) once for both; None in a shard.
                    single = Some(figures::single_run(&context)?);
                }
                match single.as_ref().and_then(Option::as_ref) {
                    Some(run) if *name == Experiment::Fig4 => Some(figures::fig4(&context, run)?),
                    Some(run) => Some(figures::fig5(&context, run)?),
                    None => None,
                }
            }
            Experiment::Fig6 => figures::fig6(&context)?,
            Experiment::Parity => beyond::parity(&context)?,
            Experiment::Variants => beyond::variants(&context)?,
            Experiment::Adapt => beyond::adapt(&context)?,
            Experiment::Faults => crate::faults::faults(&context)?,
            Experiment::Lifelong => crate::lifelong::lifelong(&context)?,
            Experiment::Ladder => crate::ladder::ladder(&context)?,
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

/// `Ok` if the counts and durations of `settings` can work; checked by
/// [`ExperimentRequest::check`] before a command makes its folder, and
/// again by [`run`] for callers that build settings themselves.
fn check_settings(settings: &ExperimentSettings) -> Result<(), SettingsError> {
    blimp_session::settings::seed_range(settings.seed, settings.runs as u64, "--runs")?;
    if let Some(s) = settings.seconds {
        blimp_session::settings::in_range("--seconds", s, 1.0, blimp_flight::LONGEST_FLIGHT_S)?;
    }
    if settings.fig2_refit_every == 0 {
        return Err(SettingsError(
            "--fig2-refit-every must be at least 1".into(),
        ));
    }
    Ok(())
}

/// Run the experiments of `settings` into `settings.out`.
pub fn run(config: &Config, settings: &ExperimentSettings) -> anyhow::Result<Vec<Done>> {
    check_settings(settings)?;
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
        study: Box<crate::study::SeedStudy>,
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
            study: Box::new(crate::study::merge_study(study, &merge.out)?),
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
    let figures: Vec<Experiment> = ALL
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
