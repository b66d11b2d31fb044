//! Sharding: an experiment's runs split by run index over processes or
//! machines (`--shard K/N`), each slice written as `NAME.shard.json`, and
//! the slices read back and checked for a merge.
//!
//! A run is fully determined by the settings and its seed, so the K-th of N
//! slices holds the runs with index `K-1, K-1+N, K-1+2N, ...` and flies
//! them exactly as the whole experiment does. A merge takes the slices only
//! if they belong together: the same format, commit and settings (the
//! configurations included), every slice of the N once, every run once. The
//! runs then go to the same aggregation code the unsharded run uses, so
//! tables, intervals, p-values, figures and reports come out the same.

use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

use serde::de::DeserializeOwned;
use serde::{Deserialize, Serialize};
use serde_json::Value;

/// What a shard file says it is, so that a merge can refuse a file it does not know.
pub const SHARD_FORMAT: &str = "blimp-rl shard";
/// Raised when a field of a shard file changes meaning or goes away.
pub const SHARD_VERSION: u32 = 1;
/// The commit the binary was built from (with a note if the tree was dirty).
pub use blimp_core::provenance::COMMIT;
/// The ending of a shard file's name: `fig2.shard.json`.
pub const SHARD_SUFFIX: &str = ".shard.json";
/// Largest shard file a merge reads. The largest records are the ones
/// whose flights a figure draws: about 0.2 MB per run for fig6's two holds,
/// 1 MB for adapt's four 540 s flights; a slice of a few hundred such runs
/// stays below, and a file past it (or `/dev/zero`) is refused unread.
const MAX_SHARD_BYTES: u64 = 1 << 30;

/// The K-th of N slices of the runs, K from 1.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Shard {
    /// K, in `1..=count`.
    pub index: usize,
    /// N, at least 1.
    pub count: usize,
}

/// `--shard` that is not `K/N` with `1 <= K <= N`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--shard wants K/N with 1 <= K <= N (for example 2/10), not `{0}`")]
pub struct ShardParseError(pub String);

impl FromStr for Shard {
    type Err = ShardParseError;

    fn from_str(text: &str) -> Result<Shard, ShardParseError> {
        let refuse = || ShardParseError(text.to_owned());
        let (k, n) = text.split_once('/').ok_or_else(refuse)?;
        let index: usize = k.trim().parse().map_err(|_| refuse())?;
        let count: usize = n.trim().parse().map_err(|_| refuse())?;
        Shard::new(index, count)
    }
}

impl fmt::Display for Shard {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}/{}", self.index, self.count)
    }
}

impl Shard {
    /// The `index`-th of `count` slices, if `1 <= index <= count`.
    pub fn new(index: usize, count: usize) -> Result<Shard, ShardParseError> {
        if index == 0 || index > count {
            return Err(ShardParseError(format!("{index}/{count}")));
        }
        Ok(Shard { index, count })
    }

    /// Whether run `run` (from 0) is in this slice.
    pub fn holds(&self, run: usize) -> bool {
        run % self.count == self.index - 1
    }

    /// How many of `runs` runs (indices `0..runs`) are in this slice.
    pub fn runs_in(&self, runs: usize) -> usize {
        (runs + self.count - self.index) / self.count
    }
}

/// One run of a shard: its index in the whole experiment, its seed, and
/// what it measured (the experiment's own record type, as JSON).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Index of the run in the unsharded experiment, from 0.
    pub index: usize,
    /// Its seed.
    pub seed: u64,
    /// What it measured.
    pub record: Value,
}

/// `NAME.shard.json`: one experiment's runs in one slice.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ShardFile {
    /// [`SHARD_FORMAT`].
    pub format: String,
    /// [`SHARD_VERSION`].
    pub version: u32,
    /// The experiment (`fig2`, ..., or `seeds` for a `blimp learn --seeds` study).
    pub experiment: String,
    /// Which slice.
    pub shard: Shard,
    /// The commit the runs were flown with.
    pub commit: String,
    /// The blimp-rl version they were flown with (empty in slices written
    /// before it was recorded).
    #[serde(default)]
    pub blimp_version: String,
    /// The seed of every run of the whole experiment, by run index.
    pub seeds: Vec<u64>,
    /// Everything besides the seed that decides a run: every shard of one
    /// experiment holds the same.
    pub settings: Value,
    /// For the reports only (where the configuration came from), not compared.
    pub labels: Value,
    /// Wall time of flying the slice's runs, seconds.
    pub wall_seconds: f64,
    /// Runs in index order.
    pub runs: Vec<RunRecord>,
}

impl ShardFile {
    /// A slice of `experiment` flown by this build (its format, version and commit).
    pub fn of_this_build(
        experiment: &str,
        shard: Shard,
        seeds: &[u64],
        settings: Value,
        labels: Value,
        wall_seconds: f64,
        runs: Vec<RunRecord>,
    ) -> ShardFile {
        ShardFile {
            format: SHARD_FORMAT.into(),
            version: SHARD_VERSION,
            experiment: experiment.into(),
            shard,
            commit: COMMIT.into(),
            blimp_version: blimp_core::provenance::BLIMP_VERSION.into(),
            seeds: seeds.to_vec(),
            settings,
            labels,
            wall_seconds,
            runs,
        }
    }
}

/// Why the shards cannot be merged, or a shard not written.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ShardError {
    /// A folder could not be listed or a file read.
    #[error("cannot read {}", path.display())]
    Read {
        /// The folder or file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A file could not be written.
    #[error("cannot write {}", path.display())]
    Write {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A shard file is not JSON of the expected shape.
    #[error("{} is not a shard file", path.display())]
    Parse {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: serde_json::Error,
    },
    /// A shard file of another format or version.
    #[error("{} is `{format}` version {version}; this blimp merges `{SHARD_FORMAT}` version {SHARD_VERSION}", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// Its format name.
        format: String,
        /// Its version.
        version: u32,
    },
    /// No shard file in the folders.
    #[error("no *{SHARD_SUFFIX} file in {0}: pass the --out folders of `--shard K/N` runs")]
    Empty(String),
    /// Two shards of one experiment disagree.
    #[error("{experiment}: {first} and {second} differ in {what}; shards of one experiment must have the same settings, configuration and commit")]
    Mismatch {
        /// The experiment.
        experiment: String,
        /// One shard file.
        first: String,
        /// The other.
        second: String,
        /// Where they differ, with both values.
        what: String,
    },
    /// Slices missing or given twice.
    #[error("{experiment}: {problem}")]
    Incomplete {
        /// The experiment.
        experiment: String,
        /// What is missing or duplicated, named.
        problem: String,
    },
    /// A record that does not decode as the experiment's, or one that does
    /// not survive JSON (a value that is not a number).
    #[error("{experiment}: run {index} (seed {seed}): {problem}")]
    Record {
        /// The experiment.
        experiment: String,
        /// The run's index.
        index: usize,
        /// Its seed.
        seed: u64,
        /// What is wrong.
        problem: String,
    },
}

/// Encode one run's record; refused if it would not decode to the same
/// value (JSON writes a value that is not a number as null, and a merge
/// must not read back something else than what was flown).
pub fn encode<R: Serialize + DeserializeOwned>(
    experiment: &str,
    index: usize,
    seed: u64,
    record: &R,
) -> Result<RunRecord, ShardError> {
    let problem = |problem: String| ShardError::Record {
        experiment: experiment.to_owned(),
        index,
        seed,
        problem,
    };
    let value = serde_json::to_value(record).map_err(|e| problem(e.to_string()))?;
    let back = R::deserialize(&value).map_err(|e| {
        problem(format!(
            "its record does not survive JSON ({e}): a value that is not a number cannot be sharded; run this experiment whole"
        ))
    })?;
    if serde_json::to_value(&back).ok().as_ref() != Some(&value) {
        return Err(problem("its record does not survive JSON".into()));
    }
    Ok(RunRecord {
        index,
        seed,
        record: value,
    })
}

/// Decode the records of a merged experiment, in run order.
pub fn decode<R: DeserializeOwned>(merged: &Merged) -> Result<Vec<R>, ShardError> {
    merged
        .runs
        .iter()
        .map(|run| {
            R::deserialize(&run.record).map_err(|e| ShardError::Record {
                experiment: merged.experiment.clone(),
                index: run.index,
                seed: run.seed,
                problem: format!("its record is not one of {}: {e}", merged.experiment),
            })
        })
        .collect()
}

/// Write `file` as `dir/EXPERIMENT.shard.json`.
pub fn write(dir: &Path, file: &ShardFile) -> Result<PathBuf, ShardError> {
    let path = dir.join(format!("{}{SHARD_SUFFIX}", file.experiment));
    let io = |source| ShardError::Write {
        path: path.clone(),
        source,
    };
    let text = serde_json::to_string(file).map_err(|e| io(std::io::Error::other(e)))?;
    blimp_learn::files::write_atomically(&path, text.as_bytes()).map_err(io)?;
    Ok(path)
}

/// One experiment's runs put back together from its shards.
#[derive(Debug, Clone, PartialEq)]
pub struct Merged {
    /// The experiment.
    pub experiment: String,
    /// How many slices it was cut into.
    pub shards: usize,
    /// The seed of every run, by run index.
    pub seeds: Vec<u64>,
    /// The settings every shard shares.
    pub settings: Value,
    /// The first slice's labels.
    pub labels: Value,
    /// Every run, in index order.
    pub runs: Vec<RunRecord>,
    /// The shard files, in slice order.
    pub files: Vec<PathBuf>,
    /// Wall time of all slices together, seconds (the work, not the span).
    pub wall_seconds: f64,
}

/// The shard files directly in `dir`, by name.
fn shard_files(dir: &Path) -> Result<Vec<PathBuf>, ShardError> {
    let entries = std::fs::read_dir(dir).map_err(|source| ShardError::Read {
        path: dir.to_path_buf(),
        source,
    })?;
    let mut files = Vec::new();
    for entry in entries {
        let entry = entry.map_err(|source| ShardError::Read {
            path: dir.to_path_buf(),
            source,
        })?;
        let name = entry.file_name().to_string_lossy().into_owned();
        if name.ends_with(SHARD_SUFFIX) {
            files.push(entry.path());
        }
    }
    files.sort();
    Ok(files)
}

fn read_one(path: &Path) -> Result<ShardFile, ShardError> {
    let bytes = blimp_learn::files::read_capped(path, MAX_SHARD_BYTES).map_err(|source| {
        ShardError::Read {
            path: path.to_path_buf(),
            source,
        }
    })?;
    // The format first, so that another file says what it is rather than
    // which field it lacks.
    let head: Value = serde_json::from_slice(&bytes).map_err(|source| ShardError::Parse {
        path: path.to_path_buf(),
        source,
    })?;
    let format = head.get("format").and_then(Value::as_str).unwrap_or("");
    let version = head.get("version").and_then(Value::as_u64).unwrap_or(0);
    if format != SHARD_FORMAT || version != u64::from(SHARD_VERSION) {
        return Err(ShardError::Format {
            path: path.to_path_buf(),
            format: format.to_owned(),
            version: u32::try_from(version).unwrap_or(u32::MAX),
        });
    }
    serde_json::from_value(head).map_err(|source| ShardError::Parse {
        path: path.to_path_buf(),
        source,
    })
}

/// Where two JSON values first differ, as `a.b[2]: X vs Y` (values cut short).
pub fn first_difference(path: &str, a: &Value, b: &Value) -> Option<String> {
    let shown = |v: &Value| {
        // Cut by characters: a configuration's text may hold any UTF-8.
        let text = v.to_string();
        if text.chars().count() > 60 {
            text.chars().take(57).chain("...".chars()).collect()
        } else {
            text
        }
    };
    match (a, b) {
        (Value::Object(x), Value::Object(y)) => {
            let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
            keys.into_iter().find_map(|k| {
                let inner = if path.is_empty() {
                    k.clone()
                } else {
                    format!("{path}.{k}")
                };
                first_difference(
                    &inner,
                    x.get(k).unwrap_or(&Value::Null),
                    y.get(k).unwrap_or(&Value::Null),
                )
            })
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => x
            .iter()
            .zip(y)
            .enumerate()
            .find_map(|(i, (p, q))| first_difference(&format!("{path}[{i}]"), p, q)),
        _ if a == b => None,
        _ => Some(format!("{path}: {} vs {}", shown(a), shown(b))),
    }
}

/// `7 seeds from 10`, or the seeds themselves when few or not consecutive.
fn seed_range(seeds: &[u64]) -> String {
    let consecutive = seeds.windows(2).all(|w| w[0].checked_add(1) == Some(w[1]));
    match seeds {
        [] => "no runs".into(),
        [first, ..] if consecutive && seeds.len() > 3 => {
            format!("{} seeds from {first}", seeds.len())
        }
        _ => format!("seeds {seeds:?}"),
    }
}

/// Runs listed compactly: `3, 5 (seeds 13, 15)`.
fn listed(runs: &[(usize, u64)]) -> String {
    const SHOWN: usize = 10;
    let index: Vec<String> = runs.iter().take(SHOWN).map(|r| r.0.to_string()).collect();
    let seeds: Vec<String> = runs.iter().take(SHOWN).map(|r| r.1.to_string()).collect();
    let more = runs.len().saturating_sub(SHOWN);
    let tail = if more > 0 {
        format!(" and {more} more")
    } else {
        String::new()
    };
    format!(
        "{}{tail} (seeds {}{tail})",
        index.join(", "),
        seeds.join(", ")
    )
}

/// Read every shard file directly in `dirs`, group them by experiment and
/// check that each group is one whole experiment.
pub fn merge(dirs: &[PathBuf]) -> Result<BTreeMap<String, Merged>, ShardError> {
    let mut by_experiment: BTreeMap<String, Vec<(PathBuf, ShardFile)>> = BTreeMap::new();
    for dir in dirs {
        for path in shard_files(dir)? {
            let file = read_one(&path)?;
            by_experiment
                .entry(file.experiment.clone())
                .or_default()
                .push((path, file));
        }
    }
    if by_experiment.is_empty() {
        let names: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
        return Err(ShardError::Empty(names.join(", ")));
    }
    let mut merged = BTreeMap::new();
    for (experiment, mut files) in by_experiment {
        files.sort_by_key(|(_, f)| f.shard.index);
        let (first_path, first) = &files[0];
        let name = |p: &Path| p.display().to_string();
        for (path, file) in &files[1..] {
            let mismatch = |what: String| ShardError::Mismatch {
                experiment: experiment.clone(),
                first: name(first_path),
                second: name(path),
                what,
            };
            if file.commit != first.commit {
                return Err(mismatch(format!(
                    "commit: `{}` vs `{}`",
                    first.commit, file.commit
                )));
            }
            if file.shard.count != first.shard.count {
                return Err(mismatch(format!(
                    "the number of shards: {} vs {}",
                    first.shard.count, file.shard.count
                )));
            }
            if file.seeds != first.seeds {
                return Err(mismatch(format!(
                    "the runs' seeds: {} vs {}",
                    seed_range(&first.seeds),
                    seed_range(&file.seeds)
                )));
            }
            if let Some(what) = first_difference("settings", &first.settings, &file.settings) {
                return Err(mismatch(what));
            }
        }
        let count = first.shard.count;
        let incomplete = |problem: String| ShardError::Incomplete {
            experiment: experiment.clone(),
            problem,
        };
        let mut seen: BTreeMap<usize, &PathBuf> = BTreeMap::new();
        for (path, file) in &files {
            if let Some(earlier) = seen.insert(file.shard.index, path) {
                return Err(incomplete(format!(
                    "shard {} is given twice ({} and {})",
                    file.shard,
                    name(earlier),
                    name(path)
                )));
            }
        }
        let missing: Vec<String> = (1..=count)
            .filter(|k| !seen.contains_key(k))
            .map(|k| format!("{k}/{count}"))
            .collect();
        if !missing.is_empty() {
            return Err(incomplete(format!(
                "shard(s) {} missing; {} of {count} given",
                missing.join(", "),
                seen.len()
            )));
        }
        let seeds = first.seeds.clone();
        let mut runs: BTreeMap<usize, RunRecord> = BTreeMap::new();
        let mut duplicated = Vec::new();
        let mut stray = Vec::new();
        // The records move into the merge (a slice of drawn flights is megabytes).
        for (_, file) in &mut files {
            let shard = file.shard;
            for run in std::mem::take(&mut file.runs) {
                let (index, seed) = (run.index, run.seed);
                let belongs = seeds.get(index) == Some(&seed) && shard.holds(index);
                if !belongs {
                    stray.push((index, seed));
                } else if runs.insert(index, run).is_some() {
                    duplicated.push((index, seed));
                }
            }
        }
        if !stray.is_empty() {
            return Err(incomplete(format!(
                "run(s) {} do not belong to the slices that hold them",
                listed(&stray)
            )));
        }
        if !duplicated.is_empty() {
            return Err(incomplete(format!(
                "run(s) {} are given twice",
                listed(&duplicated)
            )));
        }
        let absent: Vec<(usize, u64)> = seeds
            .iter()
            .enumerate()
            .filter(|(i, _)| !runs.contains_key(i))
            .map(|(i, s)| (i, *s))
            .collect();
        if !absent.is_empty() {
            return Err(incomplete(format!(
                "run(s) {} of {} missing",
                listed(&absent),
                seeds.len()
            )));
        }
        merged.insert(
            experiment.clone(),
            Merged {
                experiment,
                shards: count,
                seeds,
                settings: std::mem::take(&mut files[0].1.settings),
                labels: std::mem::take(&mut files[0].1.labels),
                runs: runs.into_values().collect(),
                files: files.iter().map(|(p, _)| p.clone()).collect(),
                wall_seconds: files.iter().map(|(_, f)| f.wall_seconds).sum(),
            },
        );
    }
    Ok(merged)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shard_parses_from_k_of_n_and_nothing_else() {
        assert_eq!(
            "2/10".parse::<Shard>(),
            Ok(Shard {
                index: 2,
                count: 10
            })
        );
        for bad in ["0/3", "4/3", "3", "a/b", "1/0", "", "1/3/5", "-1/3"] {
            assert!(bad.parse::<Shard>().is_err(), "{bad}");
        }
    }

    #[test]
    fn the_slices_of_n_hold_every_run_once() {
        let count = 4;
        for run in 0..23 {
            let holders = (1..=count)
                .filter(|k| Shard { index: *k, count }.holds(run))
                .count();
            assert_eq!(holders, 1, "run {run}");
        }
        for runs in 0..23 {
            for index in 1..=count {
                let shard = Shard { index, count };
                let held = (0..runs).filter(|i| shard.holds(*i)).count();
                assert_eq!(shard.runs_in(runs), held, "{shard} of {runs}");
            }
        }
    }

    #[test]
    fn a_record_that_would_not_survive_json_is_refused() {
        assert!(encode("fig3", 0, 7, &vec![1.0, 2.5]).is_ok());
        let err = encode("fig3", 1, 8, &vec![1.0, f64::NAN]).expect_err("NaN");
        assert!(err.to_string().contains("seed 8"), "{err}");
    }

    #[test]
    fn the_first_difference_names_the_field_and_both_values() {
        let a = serde_json::json!({"config": {"sim": {"mass_kg": 0.1}}, "runs": 3});
        let b = serde_json::json!({"config": {"sim": {"mass_kg": 0.2}}, "runs": 3});
        assert_eq!(
            first_difference("settings", &a, &b).as_deref(),
            Some("settings.config.sim.mass_kg: 0.1 vs 0.2")
        );
        assert_eq!(first_difference("settings", &a, &a), None);
        // A long value of multi-byte characters is cut between characters.
        let long = |c: &str| serde_json::json!({ "name": c.repeat(80) });
        let what = first_difference("labels", &long("²"), &long("₂")).expect("differs");
        assert!(what.ends_with("..."), "{what}");
    }
}
