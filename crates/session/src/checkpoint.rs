//! `checkpoint.json`: everything a later flight needs to go on learning
//! where one stopped (samples, hyperparameters, the exploration schedule),
//! sealed with a digest, written atomically, and checked when read.

use std::path::{Path, PathBuf};

use blimp_core::{EnvHealth, StateEstimate};
use blimp_learn::files::write_atomically;
use blimp_learn::gp_q::{FitMode, GpQ, ModelFile};
use blimp_learn::mc::{EpsilonSchedule, MonteCarloLearner};
use serde::{Deserialize, Serialize};

/// Format name of `checkpoint.json`.
pub const CHECKPOINT_FORMAT: &str = "blimp-rl fly checkpoint";
/// Format version of `checkpoint.json`. The `link` field holds the link's
/// health as the flight loop reports it ([`EnvHealth`], its counts typed);
/// files written before hold other counters there (the link's own, or
/// named pairs), which read as an `EnvHealth` with its `up` flag (the field
/// is for inspection only).
/// Version 2 carries a SHA-256 of its content, which must match; version 1
/// files (before digests) are still resumed.
pub const CHECKPOINT_VERSION: u32 = 2;
/// The version before content digests, still resumed.
pub const CHECKPOINT_VERSION_UNCHECKED: u32 = 1;
/// The most learning a checkpoint may carry, seconds: 1e9 s is 30 years of
/// flight; anything beyond is a damaged or forged number (which would put
/// the exploration schedule past every floor).
pub const LEARNING_S_MOST: f64 = 1e9;

/// Why a checkpoint could not be read or used. A refused checkpoint is left
/// as it was.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum CheckpointError {
    /// The file could not be read.
    #[error("cannot read checkpoint {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// The file is not JSON, or misses fields.
    #[error("checkpoint {path} is damaged or incomplete; nothing was resumed")]
    Damaged {
        /// The file.
        path: PathBuf,
        /// What the parser said.
        #[source]
        source: serde_json::Error,
    },
    /// The file changed since it was written (its content digest fails).
    #[error("checkpoint {path} is damaged: its content does not match its SHA-256 (a changed byte, or a cut); nothing was resumed")]
    Tampered {
        /// The file.
        path: PathBuf,
    },
    /// The file is of another format or version.
    #[error("checkpoint {path} is `{format}` version {version}; this build resumes `{CHECKPOINT_FORMAT}` versions {CHECKPOINT_VERSION_UNCHECKED} and {CHECKPOINT_VERSION}")]
    Version {
        /// The file.
        path: PathBuf,
        /// Its format name.
        format: String,
        /// Its version.
        version: u64,
    },
    /// The learning settings in the file are invalid.
    #[error("checkpoint {path}: invalid learning settings")]
    Settings {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        #[source]
        source: blimp_learn::LearnConfigError,
    },
    /// The checkpoint could not be encoded.
    #[error("checkpoint {path} cannot be encoded")]
    Encode {
        /// The file.
        path: PathBuf,
        /// What the encoder said.
        #[source]
        source: serde_json::Error,
    },
    /// The checkpoint could not be written (the previous one, if any, is kept).
    #[error("checkpoint {path} not written")]
    Write {
        /// The file.
        path: PathBuf,
        /// What the file system said.
        #[source]
        source: std::io::Error,
    },
    /// The model in the file carries settings that cannot work.
    #[error("checkpoint {path}: its model")]
    ModelSettings {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        #[source]
        source: blimp_learn::gp_q::ModelError,
    },
    /// The GP in the file cannot be rebuilt.
    #[error("checkpoint {path}: the GP cannot be rebuilt")]
    Model {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        #[source]
        source: blimp_gp::GpError,
    },
}

/// Everything needed to continue learning where a flight stopped. The
/// Kalman filter's last estimate is kept for inspection only: a resumed
/// flight starts the filter from its first reading, because the blimp has
/// moved since. Likewise the return window (episodes cannot span a gap).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Checkpoint {
    /// [`CHECKPOINT_FORMAT`].
    pub format: String,
    /// [`CHECKPOINT_VERSION`].
    pub version: u32,
    /// The build that wrote it (empty in checkpoints from before it was recorded).
    #[serde(flatten)]
    pub made_by: blimp_core::provenance::MadeBy,
    /// Learning seconds over all flights so far.
    pub learning_s: f64,
    /// Returns handed to the GP so far.
    pub returns: u64,
    /// The exploration seed of the first flight.
    pub seed: u64,
    /// The GP and the settings it was learned with.
    pub model: ModelFile,
    /// The exploration schedule (continued from `learning_s`).
    pub epsilon: EpsilonSchedule,
    /// The filter's last estimate.
    pub filter: StateEstimate,
    /// The link's health at the time, as the flight loop reported it.
    pub link: Option<EnvHealth>,
    /// Unix time of writing, seconds.
    pub written_unix_s: u64,
}

impl Checkpoint {
    /// A starting point from a learned model (`model.json` of `blimp learn`,
    /// say on the simulator) that has learned for `learning_s` seconds: a
    /// flight resumed from it goes on learning from its samples and
    /// hyperparameters, exploring from that point of `epsilon`'s schedule.
    pub fn of_learned_model(
        model: ModelFile,
        learning_s: f64,
        seed: u64,
        epsilon: EpsilonSchedule,
    ) -> Checkpoint {
        Checkpoint {
            format: CHECKPOINT_FORMAT.into(),
            version: CHECKPOINT_VERSION,
            made_by: blimp_core::provenance::MadeBy::this_build(),
            learning_s: learning_s.max(0.0),
            returns: 0,
            seed,
            model,
            epsilon,
            filter: StateEstimate {
                t_s: 0.0,
                height_m: 0.0,
                velocity_mps: 0.0,
                initialised: false,
                reading_age_s: 0.0,
            },
            link: None,
            written_unix_s: unix_now_s(),
        }
    }

    /// The checkpoint in `dir/checkpoint.json`, checked: format, version and
    /// learning settings. Reading never changes the file.
    pub fn load(dir: &Path) -> Result<Checkpoint, CheckpointError> {
        let path = dir.join("checkpoint.json");
        let bytes = blimp_learn::files::read_capped(&path, blimp_learn::files::MAX_MODEL_BYTES)
            .map_err(|source| CheckpointError::Read {
                path: path.clone(),
                source,
            })?;
        Checkpoint::from_bytes(&bytes, &path)
    }

    /// Check the bytes of a checkpoint file (`path` names it in errors).
    /// Never panics, whatever the bytes.
    pub fn from_bytes(bytes: &[u8], path: &Path) -> Result<Checkpoint, CheckpointError> {
        let path = path.to_path_buf();
        let damaged = |source| CheckpointError::Damaged {
            path: path.clone(),
            source,
        };
        let (digest, covered) = blimp_learn::files::split_digest(bytes);
        let value: serde_json::Value = serde_json::from_slice(&covered).map_err(damaged)?;
        let format = value.get("format").and_then(|f| f.as_str()).unwrap_or("");
        let version = value.get("version").and_then(|v| v.as_u64()).unwrap_or(0);
        let known = [CHECKPOINT_VERSION, CHECKPOINT_VERSION_UNCHECKED].map(u64::from);
        if format != CHECKPOINT_FORMAT || !known.contains(&version) {
            return Err(CheckpointError::Version {
                path,
                format: format.to_owned(),
                version,
            });
        }
        use blimp_learn::files::DigestCheck;
        let unchecked = version == u64::from(CHECKPOINT_VERSION_UNCHECKED);
        match digest {
            DigestCheck::Valid if !unchecked => {}
            DigestCheck::Missing if unchecked => {}
            _ => return Err(CheckpointError::Tampered { path }),
        }
        let checkpoint: Checkpoint = serde_json::from_value(value).map_err(damaged)?;
        let settings = |source: blimp_core::FieldError| CheckpointError::Settings {
            path: path.clone(),
            source: source.into(),
        };
        checkpoint.epsilon.validate().map_err(settings)?;
        let fields = blimp_core::Fields::section("checkpoint");
        fields
            .require(
                "learning_s",
                checkpoint.learning_s,
                (0.0..=LEARNING_S_MOST).contains(&checkpoint.learning_s),
                "must be in [0, 1e9] seconds",
            )
            .map_err(settings)?;
        // At most one return a decision: the learning time over the
        // control period, and one more for the return in hand.
        let decisions = checkpoint.learning_s / checkpoint.model.learn.control_period_s;
        fields
            .require(
                "returns",
                checkpoint.returns as f64,
                checkpoint.returns as f64 <= decisions.ceil() + 1.0,
                "must be at most one a decision of the learning time (learning_s / control_period_s)",
            )
            .map_err(settings)?;
        let shown = path.display().to_string();
        checkpoint
            .model
            .check_header(&shown)
            .and_then(|()| checkpoint.model.check(&shown))
            .map_err(|source| CheckpointError::ModelSettings {
                path: path.clone(),
                source,
            })?;
        Ok(checkpoint)
    }

    /// Write the checkpoint to `path` atomically: a reader sees the previous
    /// checkpoint or this one, never a part of either.
    pub fn save(&self, path: &Path) -> Result<(), CheckpointError> {
        let value = serde_json::to_value(self).map_err(|source| CheckpointError::Encode {
            path: path.to_path_buf(),
            source,
        })?;
        let bytes = blimp_learn::files::with_digest(&value);
        write_atomically(path, &bytes).map_err(|source| CheckpointError::Write {
            path: path.to_path_buf(),
            source,
        })
    }

    /// The learner this checkpoint describes: its samples, hyperparameters
    /// and schedule, fitting in `fit_mode`, with a fresh exploration stream
    /// (the first flight's would repeat), continuing from `learning_s`.
    pub fn learner(
        &self,
        dir: &Path,
        fit_mode: FitMode,
    ) -> Result<MonteCarloLearner<GpQ>, CheckpointError> {
        let path = dir.join("checkpoint.json");
        let q = GpQ::resume(
            self.model.gp.clone(),
            self.model.gp_q.clone(),
            fit_mode,
            &self.model.learn,
            self.returns,
        )
        .map_err(|source| CheckpointError::Model {
            path: path.clone(),
            source,
        })?
        .with_trend(self.model.trend);
        let mut learner = MonteCarloLearner::new(
            q,
            self.model.learn.clone(),
            self.epsilon.clone(),
            // A fresh stream: the first flight's seed moved on by the
            // returns (wrapping, as seeds are any 64-bit number).
            self.seed.wrapping_add(self.returns),
        )
        .map_err(|source| CheckpointError::Settings { path, source })?;
        learner.continue_after(self.learning_s, self.returns);
        Ok(learner)
    }
}

pub(crate) fn unix_now_s() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs())
}
