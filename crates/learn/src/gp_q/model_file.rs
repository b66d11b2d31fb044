//! `model.json`: a learned GP Q-function on disk, flown again by
//! `blimp eval --controller model:PATH`.

use blimp_gp::{GpError, GpState, SquaredExponentialArd};
use serde::{Deserialize, Serialize};

use super::{GpQ, GpQConfig};

/// Format version of [`ModelFile`].
pub const MODEL_VERSION: u32 = 1;

/// A learned policy on disk (`model.json`): the GP's samples and
/// hyperparameters and the settings needed to act like the learner did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ModelFile {
    /// Always "blimp-rl GP Q-function", to recognise the file.
    pub format: String,
    /// [`MODEL_VERSION`] when written.
    pub version: u32,
    /// Learning constants (the safety rule, the control period).
    pub learn: crate::LearnConfig,
    /// Q-function settings.
    pub gp_q: GpQConfig,
    /// The GP.
    pub gp: GpState<SquaredExponentialArd>,
}

const MODEL_FORMAT: &str = "blimp-rl GP Q-function";

/// Why a model file could not be used.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ModelError {
    /// Reading or writing failed.
    #[error("cannot read or write model file {path}")]
    Io {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// The file is not JSON of a model file (or the model cannot be encoded).
    #[error("model file {path} is not a blimp-rl model file")]
    Json {
        /// The file.
        path: String,
        /// What the parser said.
        source: serde_json::Error,
    },
    /// The file is a model file of another format or version.
    #[error("model file {path} is `{format}` version {version}; this build reads `{MODEL_FORMAT}` version {MODEL_VERSION}")]
    Version {
        /// The file.
        path: String,
        /// Its format name.
        format: String,
        /// Its version.
        version: u32,
    },
    /// The learning settings in it cannot work.
    #[error("model file {path}: invalid learning settings")]
    Settings {
        /// The file.
        path: String,
        /// What is wrong.
        source: crate::LearnConfigError,
    },
    /// The GP in it is invalid.
    #[error("model file {path}: the GP cannot be rebuilt")]
    Gp {
        /// The file.
        path: String,
        /// What is wrong.
        source: GpError,
    },
}

impl ModelFile {
    /// The file of a learned Q-function.
    pub fn of(q: &GpQ, learn: &crate::LearnConfig) -> ModelFile {
        ModelFile {
            format: MODEL_FORMAT.into(),
            version: MODEL_VERSION,
            learn: learn.clone(),
            gp_q: q.config.clone(),
            gp: q.gp.state(),
        }
    }

    /// Write atomically (temporary file, then rename).
    pub fn save(&self, path: &std::path::Path) -> Result<(), ModelError> {
        let io = |source| ModelError::Io {
            path: path.display().to_string(),
            source,
        };
        let text = serde_json::to_string(self).map_err(|source| ModelError::Json {
            path: path.display().to_string(),
            source,
        })?;
        crate::files::write_atomically(path, text.as_bytes()).map_err(io)
    }

    /// Read and check a model file, and rebuild its Q-function.
    pub fn load(path: &std::path::Path) -> Result<(ModelFile, GpQ), ModelError> {
        let shown = path.display().to_string();
        let bytes = std::fs::read(path).map_err(|source| ModelError::Io {
            path: shown.clone(),
            source,
        })?;
        let file: ModelFile =
            serde_json::from_slice(&bytes).map_err(|source| ModelError::Json {
                path: shown.clone(),
                source,
            })?;
        if file.format != MODEL_FORMAT || file.version != MODEL_VERSION {
            return Err(ModelError::Version {
                path: shown,
                format: file.format,
                version: file.version,
            });
        }
        file.learn
            .validate()
            .map_err(|source| ModelError::Settings {
                path: shown.clone(),
                source,
            })?;
        let q =
            GpQ::from_state(file.gp.clone(), file.gp_q.clone(), &file.learn).map_err(|source| {
                ModelError::Gp {
                    path: shown,
                    source,
                }
            })?;
        Ok((file, q))
    }
}
