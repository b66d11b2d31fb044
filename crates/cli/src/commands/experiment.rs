//! `blimp experiment`: the paper's figures and the experiments beyond it;
//! the work is `blimp_experiments::runner`.

use std::process::ExitCode;
use std::time::Instant;

use blimp_experiments::runner::{
    merge_folders, run as run_experiments, unread_learner, ExperimentRequest, ExperimentSlice,
    MergeOutcome, MergeSettings,
};

use crate::cli::ExperimentArgs;

pub fn run(args: &ExperimentArgs) -> anyhow::Result<ExitCode> {
    if args.name == "merge" {
        return merge(args);
    }
    if !args.shard_dirs.is_empty() {
        return crate::exit::usage(format!(
            "only `blimp experiment merge` takes folders; `{}` is not an experiment",
            args.shard_dirs[0].display()
        ));
    }
    // Described once its configuration is checked, below.
    let mut folder = blimp_session::run_folder::RunFolder::create(
        "experiment",
        args.output.out.as_deref(),
        args.output.force,
    )?;
    let out = folder.path().to_path_buf();
    let (config, settings) = ExperimentRequest {
        name: args.name.clone(),
        runs: args.runs,
        seed: args.seed,
        seconds: args.seconds,
        jobs: args.jobs,
        fig2_refit_every: args.fig2_refit_every,
        resolution: args.figures.resolution()?,
        cache: args.cache.clone(),
        config_file: args.config.clone(),
        learner_file: args.learner.clone(),
        names_as: (None, None),
        quiet: args.quiet,
        shard: args.shard,
    }
    .check(out.clone())?;
    folder.describe(Some(&config), &std::env::args().collect::<Vec<_>>())?;
    if let Some(file) = &args.config {
        let (figures, learner) = (&settings.figures, &settings.learner);
        if let Some(warning) =
            unread_learner(figures, &config, learner, file, &settings.learner_name)
        {
            super::note(format_args!("warning: {warning}"));
        }
    }
    let flies = who_flies(&settings);
    if !args.quiet {
        super::note(format_args!("{flies}"));
    }
    let started = Instant::now();
    // The runs start: what they write is kept, whatever happens next.
    folder.keep();
    let done = run_experiments(&config, &settings)?;
    if let Some(shard) = args.shard {
        let slice = ExperimentSlice {
            experiments: settings.figures.iter().map(|f| f.name()).collect(),
            out,
            shard: shard.to_string(),
            wall_seconds: started.elapsed().as_secs_f64(),
        };
        super::print_result(args.json, &slice, |s| s.to_string())?;
        return Ok(ExitCode::SUCCESS);
    }
    print_done(args.json, &out, &done, started, &flies)
}

/// Which learner each experiment flies, in words: the paper's figures fly
/// `--config` (the paper preset by default), the others `--learner` (the
/// default learner by default).
fn who_flies(settings: &blimp_experiments::experiment::ExperimentSettings) -> String {
    use blimp_experiments::experiment::Experiment;
    let named = |pick: &dyn Fn(&Experiment) -> bool| {
        settings
            .figures
            .iter()
            .filter(|e| pick(e))
            .map(|e| e.name())
            .collect::<Vec<_>>()
            .join(", ")
    };
    let paper = named(&|e| e.flies_the_configured_learner());
    let ladder = named(&|e| *e == Experiment::Ladder);
    let beyond = named(&|e| !e.flies_the_configured_learner() && *e != Experiment::Ladder);
    let mut parts = Vec::new();
    if !paper.is_empty() {
        parts.push(format!(
            "{paper} with the learner of {}",
            settings.config_name
        ));
    }
    if !ladder.is_empty() {
        parts.push(format!(
            "{ladder} with the learners of presets/ladder/ on the blimp of {}",
            settings.config_name
        ));
    }
    if !beyond.is_empty() {
        parts.push(format!("{beyond} with {}", settings.learner_name));
    }
    parts.join("; ")
}

/// `blimp experiment merge DIR... --out DIR`: experiments' slices into their
/// figures, or a study's into seeds.json.
fn merge(args: &ExperimentArgs) -> anyhow::Result<ExitCode> {
    if args.shard_dirs.is_empty() {
        return crate::exit::usage(
            "`blimp experiment merge` wants the --out folders of the slices: experiment merge DIR... --out DIR",
        );
    }
    if let Some(shard) = args.shard {
        return crate::exit::usage(format!(
            "--shard {shard} runs a slice; a merge takes every slice"
        ));
    }
    let mut folder = super::run_folder("merge", &args.output, None)?;
    let out = folder.path().to_path_buf();
    let started = Instant::now();
    let merged = merge_folders(
        &args.shard_dirs,
        &MergeSettings {
            out: out.clone(),
            resolution: args.figures.resolution()?,
            cache: args.cache.clone(),
            jobs: args.jobs,
            quiet: args.quiet,
        },
    )?;
    folder.keep();
    let done = match merged {
        MergeOutcome::Experiments(done) => done,
        MergeOutcome::Study { study, shards } => {
            super::print_result(args.json, &study, |s| s.merged_line(shards, &out))?;
            return Ok(ExitCode::SUCCESS);
        }
    };
    print_done(args.json, &out, &done, started, "")
}

fn print_done(
    json: bool,
    out: &std::path::Path,
    done: &[blimp_experiments::experiment::Done],
    started: Instant,
    flies: &str,
) -> anyhow::Result<ExitCode> {
    if json {
        let report = blimp_experiments::runner::DoneReport::of(out, done);
        super::say(format_args!("{}", serde_json::to_string_pretty(&report)?))?;
    } else {
        let flies = if flies.is_empty() {
            String::new()
        } else {
            format!(" ({flies})")
        };
        super::say(format_args!(
            "wrote {} experiment(s) to {} in {:.0} s{flies}",
            done.len(),
            out.display(),
            started.elapsed().as_secs_f64()
        ))?;
    }
    Ok(ExitCode::SUCCESS)
}
