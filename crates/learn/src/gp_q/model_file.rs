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
    /// The build that wrote it (empty in files from before it was recorded).
    #[serde(flatten)]
    pub made_by: blimp_core::provenance::MadeBy,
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

/// The largest height error a return or an input may speak of, metres: no
/// hall a blimp flies in is 100 m high (the paper's is 5 m).
const DISTANCE_MOST_M: f64 = 100.0;
/// The largest vertical speed an input may carry, m/s (an indoor blimp
/// moves at under 1 m/s).
const SPEED_MOST_MPS: f64 = 100.0;
/// The largest signal variance a fit may choose (its upper bound).
const SIGNAL_VARIANCE_MOST: f64 = 1e4;
/// The largest noise variance a fit may choose (its upper bound).
const NOISE_VARIANCE_MOST: f64 = 1e3;

/// `value` of a hyperparameter is positive and finite, and within its
/// fit's bounds when fitted (the bounds themselves positive, ordered and at
/// most `most`); otherwise what it must be.
fn within_tuning(
    value: f64,
    tuning: &blimp_gp::ParamTuning,
    most: f64,
) -> Result<(), &'static str> {
    if !(value > 0.0 && value <= most) {
        return Err("must be positive and at most the fit's largest bound");
    }
    if let blimp_gp::ParamTuning::Fitted { lower, upper } = *tuning {
        if !(lower > 0.0 && lower <= upper && upper <= most) {
            return Err("has fit bounds that are not 0 < lower <= upper <= the largest allowed");
        }
        // The fit works in log space: its optimum lands on a bound to
        // within rounding.
        let slack = 1e-9;
        if !(value >= lower * (1.0 - slack) && value <= upper * (1.0 + slack)) {
            return Err("must lie within its fit's bounds (gp.tuning)");
        }
    }
    Ok(())
}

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
    /// A value in it is out of what a learner could have written (checked
    /// whether or not the digest holds: anyone can recompute a digest).
    #[error("model file {path}: {field} = {value} {requirement}")]
    Value {
        /// The file.
        path: String,
        /// The field, by its path in the file.
        field: String,
        /// Its value, as text.
        value: String,
        /// What it must be.
        requirement: &'static str,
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
            made_by: blimp_core::provenance::MadeBy::this_build(),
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

    /// Check the file's format and version (a model nested in a
    /// checkpoint has them too), named `shown` in errors.
    pub fn check_header(&self, shown: &str) -> Result<(), ModelError> {
        let known = self.version == MODEL_VERSION || self.version == MODEL_VERSION_UNCHECKED;
        if self.format != MODEL_FORMAT || !known {
            return Err(ModelError::Version {
                path: shown.to_owned(),
                format: self.format.clone(),
                version: self.version,
            });
        }
        Ok(())
    }

    /// Check everything the file carries (named `shown` in errors), by the
    /// rules the configuration and the GP follow: the learning constants,
    /// the Q-function's settings, no more samples than its budget, and
    /// every value of the GP ([`ModelFile::check_values`]). The GP's
    /// shape (lengths, counts, ids below `next_id`) is checked when it is
    /// rebuilt. A valid digest only says the file is as it was written;
    /// these checks say a learner could have written it.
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
        self.check_values(shown)
    }

    /// Every value of the GP against what a learner with the file's own
    /// settings could have written: the store as its settings make it, each
    /// hyperparameter finite and within its fit's bounds, the mean and the
    /// targets within the largest return a hall could give, inputs within
    /// the commands' range and physical bounds, counts no more than the
    /// updates, ids unique.
    pub fn check_values(&self, shown: &str) -> Result<(), ModelError> {
        let bad = |field: &str, value: String, requirement: &'static str| ModelError::Value {
            path: shown.to_owned(),
            field: field.to_owned(),
            value,
            requirement,
        };
        let gp = &self.gp;
        let store = &gp.store;
        if store.budget != Some(self.gp_q.budget.max(1)) {
            return Err(bad(
                "gp.store.budget",
                format!("{:?}", store.budget),
                "must be gp_q.budget",
            ));
        }
        if store.merge_distance != self.gp_q.merge_distance {
            return Err(bad(
                "gp.store.merge_distance",
                store.merge_distance.to_string(),
                "must be gp_q.merge_distance",
            ));
        }
        if store.evict_among != self.gp_q.evict_among_oldest.max(1) {
            return Err(bad(
                "gp.store.evict_among",
                store.evict_among.to_string(),
                "must be gp_q.evict_among_oldest",
            ));
        }
        if let Some(s) = store
            .input_scale
            .iter()
            .find(|s| !(**s > 0.0 && **s <= 1e3))
        {
            return Err(bad(
                "gp.store.input_scale",
                s.to_string(),
                "must be in (0, 1000]",
            ));
        }
        let hyper = &gp.hyperparameters;
        let kernel = &hyper.kernel;
        let tuning = &gp.tuning;
        let values: Vec<(String, f64)> = std::iter::once((
            "gp.hyperparameters.kernel.signal_variance".to_string(),
            kernel.signal_variance,
        ))
        .chain(
            kernel
                .length_scales
                .iter()
                .enumerate()
                .map(|(k, l)| (format!("gp.hyperparameters.kernel.length_scales[{k}]"), *l)),
        )
        .collect();
        if tuning.kernel.len() != values.len() {
            return Err(bad(
                "gp.tuning.kernel",
                format!("{} entries", tuning.kernel.len()),
                "must have one entry per kernel hyperparameter",
            ));
        }
        let most = [SIGNAL_VARIANCE_MOST]
            .into_iter()
            .chain(std::iter::repeat(super::config::LENGTH_SCALE_MOST));
        for (((field, value), bounds), most) in values.iter().zip(&tuning.kernel).zip(most) {
            within_tuning(*value, bounds, most).map_err(|r| bad(field, value.to_string(), r))?;
        }
        within_tuning(hyper.noise_variance, &tuning.noise, NOISE_VARIANCE_MOST).map_err(|r| {
            bad(
                "gp.hyperparameters.noise_variance",
                hyper.noise_variance.to_string(),
                r,
            )
        })?;
        if let Some(shared) = &hyper.shared_noise {
            within_tuning(shared.variance, &tuning.shared_noise, NOISE_VARIANCE_MOST).map_err(
                |r| {
                    bad(
                        "gp.hyperparameters.shared_noise.variance",
                        shared.variance.to_string(),
                        r,
                    )
                },
            )?;
        }
        let largest_return = DISTANCE_MOST_M * super::discount_sum(&self.learn);
        if !(-largest_return..=largest_return).contains(&hyper.mean) {
            return Err(bad(
                "gp.hyperparameters.mean",
                hyper.mean.to_string(),
                "must be a return a hall could give (|mean| <= 100 m times the discount sum)",
            ));
        }
        if let Some(t) = gp
            .targets
            .iter()
            .find(|t| !(-2.0 * largest_return..=2.0 * largest_return).contains(*t))
        {
            return Err(bad(
                "gp.targets",
                t.to_string(),
                "must each be a return a hall could give, less the trend (|target| <= 200 m times the discount sum)",
            ));
        }
        let dim = kernel.length_scales.len().max(1);
        for (k, x) in gp.inputs.iter().enumerate() {
            let coordinate = k % dim;
            // d and v first; the command (and the previous command) last.
            let (ok, requirement) = match coordinate {
                0 => (
                    x.abs() <= DISTANCE_MOST_M,
                    "must be a height error within 100 m",
                ),
                1 => (x.abs() <= SPEED_MOST_MPS, "must be a speed within 100 m/s"),
                _ => (
                    (blimp_core::COMMAND_MIN..=blimp_core::COMMAND_MAX).contains(x),
                    "must be a command in [-0.8, 0.8]",
                ),
            };
            if !ok {
                return Err(bad(&format!("gp.inputs[{k}]"), x.to_string(), requirement));
            }
        }
        let represented: u64 = gp.counts.iter().map(|c| u64::from(*c)).sum();
        if represented > gp.clock.max(gp.targets.len() as u64) {
            return Err(bad(
                "gp.counts",
                format!("{represented} in all"),
                "must sum to no more than the updates the store saw (gp.clock)",
            ));
        }
        let mut ids = gp.ids.clone();
        ids.sort_unstable();
        if let Some(pair) = ids.windows(2).find(|w| w[0] == w[1]) {
            return Err(bad("gp.ids", pair[0].to_string(), "must each be unique"));
        }
        if let Some(s) = gp.stamps.iter().find(|s| **s > gp.clock) {
            return Err(bad(
                "gp.stamps",
                s.to_string(),
                "must each be no later than gp.clock",
            ));
        }
        if let Some(t) = self.trend {
            if let Some(w) = t
                .weights
                .iter()
                .find(|w| !(-largest_return..=largest_return).contains(*w))
            {
                return Err(bad(
                    "trend.weights",
                    w.to_string(),
                    "must each be at most the largest return",
                ));
            }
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
        file.check_header(&shown)?;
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
