//! `GaussianProcess`: blimp-gp's SE-ARD regressor with white noise (the
//! learner's Q-function model), fitted by maximum marginal likelihood, with
//! online `add` / `remove`. The Python class `blimp_rl.GaussianProcessRegressor`
//! gives it scikit-learn's interface.

use blimp_gp::{
    FitOptions, Gp, GpError, Hyperparameters, MeanTuning, ParamTuning, SquaredExponentialArd,
    StoreOptions, Tuning,
};
use numpy::{PyArray1, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::{PyIndexError, PyValueError};
use pyo3::prelude::*;

use crate::config::chain;

fn value_error(error: GpError) -> PyErr {
    PyValueError::new_err(chain(&error))
}

/// A Gaussian process with the kernel `s^2 exp(-|x - x'|^2_l / 2)` plus white
/// noise, as scikit-learn's `ConstantKernel * RBF(length_scale=[...]) +
/// WhiteKernel`; samples are kept as given (no merging), unless a budget is set.
#[pyclass(module = "blimp_rl._native")]
pub(crate) struct GaussianProcess {
    gp: Gp<SquaredExponentialArd>,
    last_fit: Option<(String, u64, f64)>,
}

/// Means, latent variances and observation variances, as NumPy arrays.
type Predictions<'py> = (
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<f64>>,
);

/// The rows of `x` as one row-major vector, with their width.
fn rows(x: &PyReadonlyArray2<'_, f64>) -> (Vec<f64>, usize) {
    let view = x.as_array();
    let width = view.ncols();
    (view.iter().copied().collect(), width)
}

#[pymethods]
impl GaussianProcess {
    /// Fit to `x` (n x d) and `y` (n) from the given starting
    /// hyperparameters; `optimise` maximises the log marginal likelihood
    /// over the signal variance, the length-scales and the noise within the
    /// bounds (natural units), `mean` is `"zero"` (scikit-learn's default
    /// prior), `"data"` (the targets' mean) or `"fitted"` (maximum likelihood).
    #[staticmethod]
    #[pyo3(signature = (x, y, signal_variance, length_scales, noise_variance, optimise, signal_bounds, length_scale_bounds, noise_bounds, mean, max_iterations))]
    #[allow(clippy::too_many_arguments)]
    fn fitted(
        py: Python<'_>,
        x: PyReadonlyArray2<'_, f64>,
        y: PyReadonlyArray1<'_, f64>,
        signal_variance: f64,
        length_scales: Vec<f64>,
        noise_variance: f64,
        optimise: bool,
        signal_bounds: (f64, f64),
        length_scale_bounds: (f64, f64),
        noise_bounds: (f64, f64),
        mean: &str,
        max_iterations: u64,
    ) -> PyResult<GaussianProcess> {
        let (inputs, width) = rows(&x);
        let targets: Vec<f64> = y.as_array().iter().copied().collect();
        if width != length_scales.len() {
            return Err(PyValueError::new_err(format!(
                "X has {width} columns but {} length-scales were given",
                length_scales.len()
            )));
        }
        let mean_tuning = match mean {
            "zero" => MeanTuning::Fixed,
            "data" => MeanTuning::TargetMean,
            "fitted" => MeanTuning::Fitted,
            other => {
                return Err(PyValueError::new_err(format!(
                    "mean = {other:?}: must be \"zero\", \"data\" or \"fitted\""
                )))
            }
        };
        let kernel = SquaredExponentialArd::new(signal_variance, length_scales);
        let bounded = |(lower, upper): (f64, f64)| ParamTuning::Fitted { lower, upper };
        let tuning = if optimise {
            Tuning {
                // The kernel's order: the signal variance, then one length-scale per input.
                kernel: std::iter::once(bounded(signal_bounds))
                    .chain(std::iter::repeat_n(bounded(length_scale_bounds), width))
                    .collect(),
                noise: bounded(noise_bounds),
                mean: mean_tuning,
                shared_noise: blimp_gp::ParamTuning::Fixed,
            }
        } else {
            Tuning {
                mean: if mean_tuning == MeanTuning::TargetMean {
                    MeanTuning::TargetMean
                } else {
                    MeanTuning::Fixed
                },
                ..Tuning::all_fixed(&kernel)
            }
        };
        let target_mean = if targets.is_empty() {
            0.0
        } else {
            targets.iter().sum::<f64>() / targets.len() as f64
        };
        let hyper = Hyperparameters {
            kernel,
            noise_variance,
            mean: if mean_tuning == MeanTuning::Fixed {
                0.0
            } else {
                target_mean
            },
            shared_noise: None,
        };
        let store = StoreOptions {
            merge_distance: 0.0,
            ..StoreOptions::default()
        };
        // The factorisation and the fit run without the interpreter held.
        py.detach(move || {
            let mut gp =
                Gp::with_samples(hyper, tuning, store, &inputs, &targets).map_err(value_error)?;
            let last_fit = if optimise {
                let report = gp
                    .fit(&FitOptions {
                        max_iterations,
                        ..FitOptions::default()
                    })
                    .map_err(value_error)?;
                Some((
                    format!("{:?}", report.status),
                    report.iterations,
                    report.seconds,
                ))
            } else {
                None
            };
            Ok(GaussianProcess { gp, last_fit })
        })
    }

    /// Predictive means, latent variances and variances of a new
    /// observation (latent plus noise) at the rows of `x`.
    fn predict<'py>(
        &self,
        py: Python<'py>,
        x: PyReadonlyArray2<'py, f64>,
    ) -> PyResult<Predictions<'py>> {
        let (inputs, width) = rows(&x);
        if width != self.gp.dim() {
            return Err(PyValueError::new_err(format!(
                "X has {width} columns; the model was fitted on {}",
                self.gp.dim()
            )));
        }
        let predictions = py
            .detach(|| self.gp.predict_batch(&inputs))
            .map_err(value_error)?;
        let mean: Vec<f64> = predictions.iter().map(|p| p.mean).collect();
        let latent: Vec<f64> = predictions.iter().map(|p| p.variance).collect();
        let noisy: Vec<f64> = predictions.iter().map(|p| p.variance_with_noise).collect();
        Ok((
            PyArray1::from_vec(py, mean),
            PyArray1::from_vec(py, latent),
            PyArray1::from_vec(py, noisy),
        ))
    }

    /// Log marginal likelihood of the samples under the current hyperparameters.
    fn log_marginal_likelihood(&self) -> f64 {
        self.gp.log_marginal_likelihood()
    }

    /// Add one sample (a rank-one update of the factorisation); its index.
    fn add(&mut self, x: Vec<f64>, y: f64) -> PyResult<usize> {
        if x.len() != self.gp.dim() {
            return Err(PyValueError::new_err(format!(
                "x has {} values; the model takes {}",
                x.len(),
                self.gp.dim()
            )));
        }
        self.gp.add(&x, y).map_err(value_error)
    }

    /// Remove the sample at `index` (the samples after it move up one).
    fn remove(&mut self, index: usize) -> PyResult<()> {
        if index >= self.gp.len() {
            return Err(PyIndexError::new_err(format!(
                "sample {index} of {}",
                self.gp.len()
            )));
        }
        self.gp.remove(index).map_err(value_error)
    }

    /// Samples in the model.
    #[getter]
    fn n_samples(&self) -> usize {
        self.gp.len()
    }

    /// Input dimension.
    #[getter]
    fn dim(&self) -> usize {
        self.gp.dim()
    }

    /// The kernel's signal variance `s^2`.
    #[getter]
    fn signal_variance(&self) -> f64 {
        self.gp.hyperparameters().kernel.signal_variance
    }

    /// The kernel's length-scales, one per input.
    #[getter]
    fn length_scales(&self) -> Vec<f64> {
        self.gp.hyperparameters().kernel.length_scales.clone()
    }

    /// The white-noise variance.
    #[getter]
    fn noise_variance(&self) -> f64 {
        self.gp.hyperparameters().noise_variance
    }

    /// The constant prior mean.
    #[getter]
    fn prior_mean(&self) -> f64 {
        self.gp.hyperparameters().mean
    }

    /// The inputs, row-major (n x d values).
    #[getter]
    fn inputs(&self) -> Vec<f64> {
        self.gp.inputs().to_vec()
    }

    /// The targets.
    #[getter]
    fn targets(&self) -> Vec<f64> {
        self.gp.targets().to_vec()
    }

    /// How the last fit ended, its iterations and its wall seconds (`None`
    /// if the hyperparameters were not optimised).
    #[getter]
    fn last_fit(&self) -> Option<(String, u64, f64)> {
        self.last_fit.clone()
    }
}
