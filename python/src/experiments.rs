//! `blimp experiment` from Python: an experiment or one slice of it, and
//! the merge of slices, by the same library calls the CLI makes (the Ray
//! runner in `blimp_rl.sweep` fans the slices out as tasks).

use std::path::PathBuf;

use blimp_experiments::runner::{
    merge_folders, run, ExperimentRequest, MergeOutcome, MergeSettings,
};
use blimp_experiments::shard::Shard;
use blimp_plot::Resolution;
use blimp_session::ErrorClass;
use pyo3::exceptions::{PyRuntimeError, PyValueError};
use pyo3::prelude::*;

/// An error of the runner as a Python exception, by the class the CLI's exit
/// codes follow too: settings that cannot work, files that cannot work and
/// files that are not there are the caller's `ValueError`, the rest a
/// `RuntimeError`; both carry the whole chain of causes.
pub(crate) fn to_python(error: anyhow::Error) -> PyErr {
    let message = format!("{error:#}");
    let root: &(dyn std::error::Error + 'static) = error.as_ref();
    match blimp_experiments::classify(root) {
        Some(ErrorClass::Usage | ErrorClass::Data | ErrorClass::NoInput) => {
            PyValueError::new_err(message)
        }
        _ => PyRuntimeError::new_err(message),
    }
}

/// One experiment's result: its name, finding and wall time (seconds).
type Finding = (String, String, f64);

/// The experiments' names, as `blimp experiment` takes them: `all`, then
/// each one's.
#[pyfunction]
pub fn experiment_names() -> Vec<&'static str> {
    std::iter::once("all")
        .chain(blimp_experiments::experiment::ALL.iter().map(|e| e.name()))
        .collect()
}

/// Run experiment `name` (`all`, `fig2`, ..., `lifelong`) into `out` as
/// `blimp experiment NAME` does; with `shard=(k, n)` only the k-th of n
/// slices of its runs, written as NAME.shard.json. `config_as` and
/// `learner_as` are the names the report gives the two files (when they
/// are copies of the user's). Returns each finished experiment's (name,
/// finding, wall seconds); none for a slice.
#[pyfunction]
#[pyo3(signature = (name, out, *, runs=10, seed=0, seconds=None, shard=None, config=None, learner=None, fig2_refit_every=2000, cache=None, jobs=None, dpi=100, config_as=None, learner_as=None))]
#[allow(clippy::too_many_arguments)] // the command line's flags, one argument each
pub fn run_experiment(
    py: Python<'_>,
    name: &str,
    out: PathBuf,
    runs: usize,
    seed: u64,
    seconds: Option<f64>,
    shard: Option<(usize, usize)>,
    config: Option<PathBuf>,
    learner: Option<PathBuf>,
    fig2_refit_every: u64,
    cache: Option<PathBuf>,
    jobs: Option<usize>,
    dpi: u32,
    config_as: Option<String>,
    learner_as: Option<String>,
) -> PyResult<Vec<Finding>> {
    let shard = shard
        .map(|(k, n)| Shard::new(k, n))
        .transpose()
        .map_err(|e| PyValueError::new_err(e.to_string()))?;
    let resolution = Resolution::from_dpi(dpi).map_err(|e| PyValueError::new_err(e.to_string()))?;
    let request = ExperimentRequest {
        name: name.to_owned(),
        runs,
        seed,
        seconds,
        jobs,
        fig2_refit_every,
        resolution,
        cache: cache.unwrap_or_else(blimp_session::controllers::default_cache_dir),
        config_file: config,
        learner_file: learner,
        // The report names the user's files, not the copies run here.
        names_as: (config_as, learner_as),
        quiet: true,
        shard,
    };
    py.detach(move || {
        let (config, settings) = request.check(out.clone())?;
        std::fs::create_dir_all(&out)?;
        let done = run(&config, &settings)?;
        Ok(done
            .into_iter()
            .map(|d| (d.outcome.name.to_owned(), d.outcome.finding, d.wall_s))
            .collect())
    })
    .map_err(to_python)
}

/// Merge the slices in `shard_dirs` into `out` as `blimp experiment merge`
/// does. Returns each experiment's (name, finding, wall seconds), or for a
/// study over seeds one row ("seeds", a summary, 0.0).
#[pyfunction]
#[pyo3(signature = (shard_dirs, out, *, cache=None, jobs=None, dpi=100))]
pub fn merge_experiments(
    py: Python<'_>,
    shard_dirs: Vec<PathBuf>,
    out: PathBuf,
    cache: Option<PathBuf>,
    jobs: Option<usize>,
    dpi: u32,
) -> PyResult<Vec<Finding>> {
    let resolution = Resolution::from_dpi(dpi).map_err(|e| PyValueError::new_err(e.to_string()))?;
    py.detach(move || {
        std::fs::create_dir_all(&out)?;
        let merged = merge_folders(
            &shard_dirs,
            &MergeSettings {
                out,
                resolution,
                cache: cache.unwrap_or_else(blimp_session::controllers::default_cache_dir),
                jobs,
                quiet: true,
            },
        )?;
        Ok(match merged {
            MergeOutcome::Experiments(done) => done
                .into_iter()
                .map(|d| (d.outcome.name.to_owned(), d.outcome.finding, d.wall_s))
                .collect(),
            MergeOutcome::Study { study, shards } => vec![(
                "seeds".to_owned(),
                format!(
                    "{shards} slices, {} seeds: hold ratio to PD^2-T_2 median {:.2}",
                    study.seeds.len(),
                    study.median_hold_ratio_to_pd2t2
                ),
                0.0,
            )],
        })
    })
    .map_err(to_python)
}
