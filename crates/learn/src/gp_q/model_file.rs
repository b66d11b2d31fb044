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
    /// The Q-function settings in it cannot work.
    #[error("model file {path}: invalid Q-function settings")]
    QSettings {
        /// The file.
        path: String,
        /// What is wrong.
        source: blimp_core::FieldError,
    },
    /// It holds more samples than its own budget allows.
    #[error("model file {path} holds {samples} samples, more than its budget of {budget}")]
    OverBudget {
        /// The file.
        path: String,
        /// Samples in it.
        samples: usize,
        /// Its `gp_q.budget`.
        budget: usize,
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

    /// Check the settings the file carries (named `shown` in errors): the
    /// learning constants, the Q-function's settings, and no more samples
    /// than its budget. The GP's own consistency is checked when it is rebuilt.
    pub fn check(&self, shown: &str) -> Result<(), ModelError> {
        self.learn
            .validate()
            .map_err(|source| ModelError::Settings {
                path: shown.to_owned(),
                source,
            })?;
        self.gp_q
            .validate()
            .map_err(|source| ModelError::QSettings {
                path: shown.to_owned(),
                source,
            })?;
        let samples = self.gp.targets.len();
        if samples > self.gp_q.budget {
            return Err(ModelError::OverBudget {
                path: shown.to_owned(),
                samples,
                budget: self.gp_q.budget,
            });
        }
        Ok(())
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
        file.check(&shown)?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gp_q::FitMode;
    use crate::LearnConfig;

    fn file() -> ModelFile {
        let learn = LearnConfig::default();
        let q = GpQ::new(GpQConfig::default(), FitMode::Deterministic, &learn).expect("q");
        ModelFile::of(&q, &learn)
    }

    #[test]
    fn settings_that_would_hang_or_overflow_are_refused() {
        assert!(file().check("m.json").is_ok());
        let mut f = file();
        f.gp_q.candidates = 1_000_000_000;
        assert!(matches!(
            f.check("m.json"),
            Err(ModelError::QSettings { .. })
        ));
        let mut f = file();
        f.learn.control_period_s = 1e308;
        assert!(matches!(
            f.check("m.json"),
            Err(ModelError::Settings { .. })
        ));
        let mut f = file();
        f.gp_q.budget = 2;
        f.gp.targets = vec![0.0; 3];
        let error = f.check("m.json").expect_err("over budget");
        assert!(matches!(
            error,
            ModelError::OverBudget {
                samples: 3,
                budget: 2,
                ..
            }
        ));
        assert!(error.to_string().contains("m.json"), "{error}");
    }
}
