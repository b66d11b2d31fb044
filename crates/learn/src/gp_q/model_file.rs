//! `model.json`: a learned GP Q-function on disk, flown again by
//! `blimp eval --controller model:PATH`.

use blimp_gp::{GpError, GpState, SquaredExponentialArd};
use serde::{Deserialize, Serialize};

use super::{GpQ, GpQConfig};

/// Format version of [`ModelFile`] written: 2 carries a SHA-256 of its
/// content ([`crate::files::DIGEST_FIELD`]), which must match.
pub const MODEL_VERSION: u32 = 2;
/// The version before content digests, still read.
pub const MODEL_VERSION_UNCHECKED: u32 = 1;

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
    /// The trend under the GP (its targets are residuals of it); absent in
    /// files written without one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trend: Option<super::Trend>,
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
    /// The file changed since it was written (its content digest fails).
    #[error("model file {path} is damaged: its content does not match its SHA-256 (a changed byte, or a cut)")]
    Damaged {
        /// The file.
        path: String,
    },
    /// The file is a model file of another format or version.
    #[error("model file {path} is `{format}` version {version}; this build reads `{MODEL_FORMAT}` versions {MODEL_VERSION_UNCHECKED} and {MODEL_VERSION}")]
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
    /// Its trend has a weight that is not a finite number.
    #[error("model file {path}: a trend weight is not a finite number")]
    Trend {
        /// The file.
        path: String,
    },
    /// The GP's inputs are neither `(d, v, a)` nor `(d, v, a_prev, a)`.
    #[error("model file {path}: the GP has {inputs} inputs; a learner's has 3 (d, v, a) or 4 (d, v, a_prev, a)")]
    Inputs {
        /// The file.
        path: String,
        /// How many length-scales its kernel has.
        inputs: usize,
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
            trend: q.trend,
        }
    }

    /// Write atomically (temporary file, then rename).
    pub fn save(&self, path: &std::path::Path) -> Result<(), ModelError> {
        let io = |source| ModelError::Io {
            path: path.display().to_string(),
            source,
        };
        let value = serde_json::to_value(self).map_err(|source| ModelError::Json {
            path: path.display().to_string(),
            source,
        })?;
        crate::files::write_atomically(path, &crate::files::with_digest(&value)).map_err(io)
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
        if self.trend.is_some_and(|t| !t.is_finite()) {
            return Err(ModelError::Trend {
                path: shown.to_owned(),
            });
        }
        let inputs = self.gp.hyperparameters.kernel.length_scales.len();
        if !(3..=4).contains(&inputs) {
            return Err(ModelError::Inputs {
                path: shown.to_owned(),
                inputs,
            });
        }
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
        let bytes =
            crate::files::read_capped(path, crate::files::MAX_MODEL_BYTES).map_err(|source| {
                ModelError::Io {
                    path: shown.clone(),
                    source,
                }
            })?;
        ModelFile::from_bytes(&bytes, &shown)
    }

    /// Check the bytes of a model file (named `shown` in errors) and
    /// rebuild its Q-function. Never panics, whatever the bytes.
    pub fn from_bytes(bytes: &[u8], shown: &str) -> Result<(ModelFile, GpQ), ModelError> {
        let shown = shown.to_owned();
        let json = |source| ModelError::Json {
            path: shown.clone(),
            source,
        };
        let (digest, covered) = crate::files::split_digest(bytes);
        let file: ModelFile = serde_json::from_slice(&covered).map_err(json)?;
        let known = file.version == MODEL_VERSION || file.version == MODEL_VERSION_UNCHECKED;
        if file.format != MODEL_FORMAT || !known {
            return Err(ModelError::Version {
                path: shown,
                format: file.format,
                version: file.version,
            });
        }
        use crate::files::DigestCheck;
        match (digest, file.version) {
            (DigestCheck::Valid, MODEL_VERSION)
            | (DigestCheck::Missing, MODEL_VERSION_UNCHECKED) => {}
            _ => return Err(ModelError::Damaged { path: shown }),
        }
        file.check(&shown)?;
        let q =
            GpQ::from_state(file.gp.clone(), file.gp_q.clone(), &file.learn).map_err(|source| {
                ModelError::Gp {
                    path: shown,
                    source,
                }
            })?;
        let q = q.with_trend(file.trend);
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

    /// A file of a learner without the previous command as input (every
    /// file written before it was one) loads as such under the default
    /// settings; a GP of any other size is refused with a message.
    #[test]
    fn a_three_input_model_loads_as_one_and_other_sizes_are_refused() {
        let learn = LearnConfig::default();
        let config = GpQConfig {
            previous_action: false,
            ..GpQConfig::default()
        };
        let q = GpQ::new(config, FitMode::Deterministic, &learn).expect("q");
        let mut value = serde_json::to_value(ModelFile::of(&q, &learn)).expect("json");
        // As an older file has it: no such setting, so the default (on) applies.
        value["gp_q"]
            .as_object_mut()
            .expect("object")
            .remove("previous_action");
        let bytes = crate::files::with_digest(&value);
        let (_, loaded) = ModelFile::from_bytes(&bytes, "m.json").expect("loads");
        assert!(!loaded.sees_previous_action());
        assert!(!loaded.config().previous_action);
        assert!(file().gp.hyperparameters.kernel.length_scales.len() == 4);
        let mut two = file();
        two.gp.hyperparameters.kernel.length_scales.truncate(2);
        let bytes = crate::files::with_digest(&serde_json::to_value(&two).expect("json"));
        let error = ModelFile::from_bytes(&bytes, "m.json").expect_err("refused");
        assert!(
            matches!(error, ModelError::Inputs { inputs: 2, .. }),
            "{error}"
        );
        assert!(error.to_string().contains("2 inputs"), "{error}");
    }

    #[test]
    fn a_file_without_a_trend_loads_with_a_zero_one_and_a_bad_trend_is_refused() {
        let mut value = serde_json::to_value(file()).expect("json");
        assert!(
            value.get("trend").is_some(),
            "the default learner has a trend"
        );
        value.as_object_mut().expect("object").remove("trend");
        let bytes = crate::files::with_digest(&value);
        let (loaded, q) = ModelFile::from_bytes(&bytes, "m.json").expect("loads");
        assert_eq!(loaded.trend, None);
        assert_eq!(q.trend(), Some(&super::super::Trend::zero()));
        let mut f = file();
        f.trend = Some(super::super::Trend {
            weights: [0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
        });
        assert!(matches!(f.check("m.json"), Err(ModelError::Trend { .. })));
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

    /// A model with a few samples, as written by `save`.
    fn saved_bytes() -> Vec<u8> {
        use crate::mc::QFunction as _;
        let learn = LearnConfig::default();
        let mut q = GpQ::new(GpQConfig::default(), FitMode::Deterministic, &learn).expect("q");
        for k in 0..6 {
            let x = f64::from(k);
            q.update(&crate::returns::Return {
                state: [0.3 * x - 0.8, 0.05 * x - 0.1],
                action: 0.2 * x - 0.5,
                previous_action: 0.0,
                value: -0.4 * x,
                t_s: x,
                bootstrap: None,
            });
        }
        let dir = tempfile::tempdir().expect("a temporary folder");
        let path = dir.path().join("model.json");
        ModelFile::of(&q, &learn).save(&path).expect("saved");
        std::fs::read(&path).expect("read")
    }

    #[test]
    fn every_flipped_bit_of_a_model_file_is_refused() {
        let bytes = saved_bytes();
        let (file, _) = ModelFile::from_bytes(&bytes, "m.json").expect("the file as written loads");
        assert_eq!(file.gp.targets.len(), 6);
        let mut refused = 0;
        for i in 0..bytes.len() {
            for bit in 0..8 {
                let mut flipped = bytes.clone();
                flipped[i] ^= 1 << bit;
                assert!(
                    ModelFile::from_bytes(&flipped, "m.json").is_err(),
                    "bit {bit} of byte {i} ({:?} in `{}`) flipped and still loaded",
                    bytes[i] as char,
                    String::from_utf8_lossy(
                        &bytes[i.saturating_sub(30)..(i + 10).min(bytes.len())]
                    )
                );
                refused += 1;
            }
        }
        assert_eq!(refused, 8 * bytes.len());
        // A cut file, too.
        assert!(ModelFile::from_bytes(&bytes[..bytes.len() - 1], "m.json").is_err());
    }

    #[test]
    fn a_damaged_model_says_so_and_names_the_file() {
        let mut bytes = saved_bytes();
        // A digit of a sample's target changed, the JSON still valid.
        let text = String::from_utf8(bytes.clone()).expect("text");
        let at = text.find("\"targets\":[").expect("targets") + 11;
        let digit = text[at..]
            .find(|c: char| c.is_ascii_digit() && c != '0')
            .expect("a digit")
            + at;
        bytes[digit] = if bytes[digit] == b'9' {
            b'8'
        } else {
            bytes[digit] + 1
        };
        let e = ModelFile::from_bytes(&bytes, "runs/x/model.json").expect_err("damaged");
        assert!(matches!(e, ModelError::Damaged { .. }), "{e}");
        assert!(e.to_string().contains("runs/x/model.json"), "{e}");
    }

    #[test]
    fn a_model_from_before_digests_still_loads() {
        let bytes = saved_bytes();
        let mut value: serde_json::Value = serde_json::from_slice(&bytes).expect("json");
        let object = value.as_object_mut().expect("object");
        object.remove(crate::files::DIGEST_FIELD);
        object.insert("version".into(), MODEL_VERSION_UNCHECKED.into());
        let old = serde_json::to_vec(&value).expect("json");
        assert!(ModelFile::from_bytes(&old, "old.json").is_ok());
        // But a current file without its digest is refused.
        object_without_digest_at_version(&bytes, MODEL_VERSION);
    }

    fn object_without_digest_at_version(bytes: &[u8], version: u32) {
        let mut value: serde_json::Value = serde_json::from_slice(bytes).expect("json");
        let object = value.as_object_mut().expect("object");
        object.remove(crate::files::DIGEST_FIELD);
        object.insert("version".into(), version.into());
        let stripped = serde_json::to_vec(&value).expect("json");
        assert!(matches!(
            ModelFile::from_bytes(&stripped, "new.json"),
            Err(ModelError::Damaged { .. })
        ));
    }
}
