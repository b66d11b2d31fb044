//! What every experiment shares, apart from how each is run: the
//! experiments by name ([`Experiment`]), what one is asked to do
//! ([`ExperimentSettings`]), what it is handed ([`Context`]) and what it
//! gives back ([`Outcome`], [`Done`]). The runner ([`crate::runner`]) and
//! each experiment ([`crate::figures`], [`crate::beyond`],
//! [`crate::faults`]) and the report depend on this module, not on each
//! other.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

use blimp_baseline::DpPolicy;
use blimp_plot::Resolution;
use blimp_session::config::Config;
use indicatif::MultiProgress;
use rayon::prelude::*;
use serde::de::DeserializeOwned;
use serde::Serialize;
use serde_json::Value;

use crate::progress::Progress;
use crate::results::FigureResult;
use crate::shard::{self, Merged, Shard, ShardFile};

/// One concrete experiment.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Experiment {
    /// GP-MC vs tabular MC, long runs.
    Fig2,
    /// Online learning curve.
    Fig3,
    /// Altitude and epsilon of one run.
    Fig4,
    /// The policy of that run beside the DP's.
    Fig5,
    /// Learned policy vs PD^2-T_2 from the same start.
    Fig6,
    /// Hold ratio against learning time per learner (not in the paper).
    Parity,
    /// The default learner on variant blimps (not in the paper).
    Variants,
    /// Learning on through a change of payload or lift (not in the paper).
    Adapt,
    /// Learning and holding through sensor faults, a payload step, a lift
    /// drift and strong gusts (not in the paper).
    Faults,
    /// The hold after minutes to hours of learning (not in the paper).
    Lifelong,
    /// The ablation ladder from the paper's learner to the default (not in
    /// the paper).
    Ladder,
}

impl Experiment {
    /// The experiment's name, as in its files (`fig2.json`) and the command line.
    pub fn name(self) -> &'static str {
        match self {
            Experiment::Fig2 => "fig2",
            Experiment::Fig3 => "fig3",
            Experiment::Fig4 => "fig4",
            Experiment::Fig5 => "fig5",
            Experiment::Fig6 => "fig6",
            Experiment::Parity => "parity",
            Experiment::Variants => "variants",
            Experiment::Adapt => "adapt",
            Experiment::Faults => "faults",
            Experiment::Lifelong => "lifelong",
            Experiment::Ladder => "ladder",
        }
    }

    /// What it shows, in a line (the command line's help).
    pub fn about(self) -> &'static str {
        match self {
            Experiment::Fig2 => "GP Monte Carlo vs tabular Monte Carlo, policy error vs DP over long runs.",
            Experiment::Fig3 => "The online learning curve over the first minutes.",
            Experiment::Fig4 => "Altitude of one learning run and the epsilon schedule.",
            Experiment::Fig5 => "The learned policy after 300 s beside the DP policy.",
            Experiment::Fig6 => "The learned policy vs PD^2-T_2 from the same start.",
            Experiment::Parity => "Time to parity: hold ratio to PD^2-T_2 after 30-300 s of learning, per learner.",
            Experiment::Variants => "The default learner on the variant blimps of presets/blimps/.",
            Experiment::Adapt => "Learning on through a payload step and a lift drift after 300 s, vs PD^2-T_2.",
            Experiment::Faults => "The fault campaign: learning and holding through sensor faults, a payload step, a lift drift and 3x gusts (`--runs 1000` for the full one).",
            Experiment::Lifelong => "Learning for hours: hold ratio to PD^2-T_2 after 120 s to 10,000 s of learning (up to --seconds), limit cycles, holds worse than after 300 s.",
            Experiment::Ladder => "The ablation ladder from the paper's learner to the default, one change at a time (presets/ladder/): Fig. 3's error after 600 s, Fig. 2's after --seconds (5,000 s) beside tabular MC, Fig. 6's hold ratio, collisions.",
        }
    }

    /// Whether its learner is the configuration's own (`--config`'s
    /// `[learn]`, `[gp]` and `[epsilon]`): the paper's figures. The others
    /// fly the learner beyond the paper (`--learner`) on the configured blimp.
    pub fn flies_the_configured_learner(self) -> bool {
        matches!(
            self,
            Experiment::Fig2
                | Experiment::Fig3
                | Experiment::Fig4
                | Experiment::Fig5
                | Experiment::Fig6
        )
    }

    /// The name of its runs in a shard: figures 4 and 5 share one run.
    pub fn shard_name(self) -> &'static str {
        match self {
            Experiment::Fig4 | Experiment::Fig5 => SINGLE_RUN,
            other => other.name(),
        }
    }
}

/// The name of figures 4 and 5's shared run in a shard.
pub(crate) const SINGLE_RUN: &str = "fig4-fig5";

/// Every figure in [`Experiment`] order, for `all`.
pub const ALL: [Experiment; 11] = [
    Experiment::Fig2,
    Experiment::Fig3,
    Experiment::Fig4,
    Experiment::Fig5,
    Experiment::Fig6,
    Experiment::Parity,
    Experiment::Variants,
    Experiment::Adapt,
    Experiment::Faults,
    Experiment::Lifelong,
    Experiment::Ladder,
];

/// The experiments an experiment's name stands for: `all`, or one of [`ALL`]'s
/// names (`fig2`, ..., `faults`).
pub fn experiments_named(name: &str) -> Option<Vec<Experiment>> {
    if name == "all" {
        return Some(ALL.to_vec());
    }
    ALL.into_iter().find(|f| f.name() == name).map(|f| vec![f])
}

/// The figures `experiment all` also shows for the default learner.
pub const SIDE_BY_SIDE: [Experiment; 3] = [Experiment::Fig2, Experiment::Fig3, Experiment::Fig6];

/// Subfolder of `experiment all`'s output with the default learner's figures.
pub const DEFAULT_LEARNER_DIR: &str = "default-learner";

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
    /// Where `config` came from (the paper preset, or a `--config` file),
    /// for the figures' legends.
    pub config_name: &'a str,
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

/// What `blimp experiment` is asked to do (checked by [`run`]).
#[derive(Debug, Clone, PartialEq)]
pub struct ExperimentSettings {
    /// Which figures, in order; all five also write `report.md`.
    pub figures: Vec<Experiment>,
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
