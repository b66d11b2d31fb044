//! Hyperparameters as data, kept apart from the fitted model: their values,
//! which of them a fit may change and within what bounds, and the options of
//! the sample store (merging, budget).

use serde::{Deserialize, Serialize};

use crate::{GpError, Kernel, SharedNoise};

/// The values that, with the samples, define the GP.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hyperparameters<K> {
    /// The covariance function with its own hyperparameters.
    pub kernel: K,
    /// Gaussian observation noise `sigma_n^2`, in the squared unit of the targets.
    pub noise_variance: f64,
    /// Constant prior mean, in the unit of the targets. Q-values are all
    /// negative, so a zero mean would pull predictions far from the data up
    /// towards 0, i.e. towards untried actions: the learner sets it from its data.
    pub mean: f64,
    /// Noise that samples close in time share (see [`SharedNoise`]); `None`
    /// for independent noise alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shared_noise: Option<SharedNoise>,
}

impl<K: Kernel> Hyperparameters<K> {
    /// Check every value.
    pub fn validate(&self) -> Result<(), GpError> {
        self.kernel.validate()?;
        if !(self.noise_variance.is_finite() && self.noise_variance > 0.0) {
            return Err(GpError::Hyperparameter {
                name: "noise_variance".into(),
                value: self.noise_variance,
                reason: "must be positive and finite",
            });
        }
        if !self.mean.is_finite() {
            return Err(GpError::Hyperparameter {
                name: "mean".into(),
                value: self.mean,
                reason: "must be finite",
            });
        }
        if let Some(shared) = &self.shared_noise {
            shared.validate()?;
        }
        Ok(())
    }
}

/// Whether a fit may change one hyperparameter, and within which bounds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub enum ParamTuning {
    /// Kept at its current value.
    #[default]
    Fixed,
    /// Fitted by maximum marginal likelihood within `[lower, upper]` (natural units, > 0).
    Fitted {
        /// Smallest value allowed.
        lower: f64,
        /// Largest value allowed.
        upper: f64,
    },
}

/// What a fit does with the constant prior mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum MeanTuning {
    /// Kept at its current value.
    Fixed,
    /// Set to the mean of the targets before fitting the rest.
    TargetMean,
    /// Fitted exactly with the others: for a constant mean the maximum of the
    /// marginal likelihood has the closed form `m = 1' K^-1 y / 1' K^-1 1`
    /// (generalised least squares), so it is profiled out at each evaluation.
    Fitted,
}

/// Which hyperparameters a fit changes.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Tuning {
    /// One entry per kernel hyperparameter, in the kernel's order.
    pub kernel: Vec<ParamTuning>,
    /// The noise variance. Its lower bound is the noise floor that keeps the
    /// covariance well conditioned.
    pub noise: ParamTuning,
    /// The variance of the shared noise, if the hyperparameters have one.
    #[serde(default)]
    pub shared_noise: ParamTuning,
    /// The prior mean.
    pub mean: MeanTuning,
}

impl Tuning {
    /// Fit every kernel hyperparameter in `[lower, upper]`, the noise in
    /// `[noise_floor, upper]`, and the mean as given.
    pub fn all_fitted<K: Kernel>(
        kernel: &K,
        lower: f64,
        upper: f64,
        noise_floor: f64,
        mean: MeanTuning,
    ) -> Tuning {
        Tuning {
            kernel: vec![ParamTuning::Fitted { lower, upper }; kernel.log_params().len()],
            noise: ParamTuning::Fitted {
                lower: noise_floor,
                upper,
            },
            shared_noise: ParamTuning::Fixed,
            mean,
        }
    }

    /// Nothing is fitted.
    pub fn all_fixed<K: Kernel>(kernel: &K) -> Tuning {
        Tuning {
            kernel: vec![ParamTuning::Fixed; kernel.log_params().len()],
            noise: ParamTuning::Fixed,
            shared_noise: ParamTuning::Fixed,
            mean: MeanTuning::Fixed,
        }
    }

    /// Check the tuning against a kernel.
    pub fn validate<K: Kernel>(&self, kernel: &K) -> Result<(), GpError> {
        let names = kernel.param_names();
        if self.kernel.len() != names.len() {
            return Err(GpError::Option {
                name: "tuning.kernel",
                value: self.kernel.len() as f64,
                reason: "needs one entry per kernel hyperparameter",
            });
        }
        for (t, name) in self
            .kernel
            .iter()
            .zip(names)
            .chain(std::iter::once((&self.noise, "noise_variance".to_owned())))
            .chain(std::iter::once((
                &self.shared_noise,
                "shared_noise.variance".to_owned(),
            )))
        {
            if let ParamTuning::Fitted { lower, upper } = *t {
                if !(lower > 0.0 && upper > lower && upper.is_finite()) {
                    return Err(GpError::Hyperparameter {
                        name,
                        value: lower,
                        reason: "bounds must satisfy 0 < lower < upper < inf",
                    });
                }
            }
        }
        Ok(())
    }
}

/// How the sample store behaves.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StoreOptions {
    /// A new sample closer than this to an existing one (Euclidean distance of
    /// inputs divided by `input_scale`) is merged into it: the targets are
    /// averaged, weighted by how many samples each stands for (paper, Sec.
    /// VI-A: threshold 0.01). 0 disables merging.
    pub merge_distance: f64,
    /// Per-coordinate divisor applied before measuring merge distances; empty
    /// means 1 for every coordinate, i.e. the paper's plain Euclidean distance
    /// in the inputs' own units.
    pub input_scale: Vec<f64>,
    /// Most samples kept. When full, a sample among the least recently
    /// updated (added or merged into longest ago; see `evict_among`) is
    /// evicted: under on-policy Monte Carlo their returns were earned by the
    /// oldest policies, so they say least about the current one. `None`
    /// keeps every sample.
    pub budget: Option<usize>,
    /// How many of the least recently updated samples an eviction chooses
    /// among. 1 evicts the least recently updated one. With k > 1 it evicts,
    /// of the k least recently updated, the one the kernel correlates most
    /// with some other sample: the one best covered by others, so that the
    /// only samples of a rarely visited state (a long flight's first climb)
    /// outlive the many near where the blimp usually is. Files written
    /// before this option load with 1.
    #[serde(default = "one")]
    pub evict_among: usize,
}

fn one() -> usize {
    1
}

impl Default for StoreOptions {
    fn default() -> Self {
        StoreOptions {
            merge_distance: 0.01,
            input_scale: Vec::new(),
            budget: None,
            evict_among: 1,
        }
    }
}

impl StoreOptions {
    /// Check the options for inputs of `dim` coordinates.
    pub fn validate(&self, dim: usize) -> Result<(), GpError> {
        if !(self.merge_distance.is_finite() && self.merge_distance >= 0.0) {
            return Err(GpError::Option {
                name: "merge_distance",
                value: self.merge_distance,
                reason: "must be >= 0 and finite",
            });
        }
        if !self.input_scale.is_empty() && self.input_scale.len() != dim {
            return Err(GpError::Option {
                name: "input_scale",
                value: self.input_scale.len() as f64,
                reason: "needs one scale per input coordinate, or none",
            });
        }
        if let Some(s) = self
            .input_scale
            .iter()
            .find(|s| !(s.is_finite() && **s > 0.0))
        {
            return Err(GpError::Option {
                name: "input_scale",
                value: *s,
                reason: "every scale must be positive and finite",
            });
        }
        if self.evict_among == 0 {
            return Err(GpError::Option {
                name: "evict_among",
                value: 0.0,
                reason: "must be at least 1 sample",
            });
        }
        if self.budget == Some(0) {
            return Err(GpError::Option {
                name: "budget",
                value: 0.0,
                reason: "must be at least 1 sample",
            });
        }
        Ok(())
    }
}
