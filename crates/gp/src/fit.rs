//! Hyperparameter fitting by maximum marginal likelihood, on a snapshot.
//!
//! The free hyperparameters are optimised by argmin's L-BFGS (More-Thuente
//! line search) in an unconstrained space: each log-hyperparameter with
//! bounds `[ln lo, ln hi]` is `ln lo + (ln hi - ln lo) * sigmoid(u)`, so the
//! bounds hold by construction and the noise never falls below its floor.
//! The fit starts from the current values (warm start). A fit that fails, or
//! ends with a NaN or a lower likelihood than it started from, keeps the
//! previous hyperparameters and says why.
//!
//! [`Snapshot`] carries the samples to another thread; [`Snapshot::fit`] runs
//! there while the live model keeps predicting and taking samples;
//! [`Gp::adopt`] then swaps the result in, replaying what changed since the
//! snapshot by O(N^2) edits rather than refactorising on the live thread.

use std::sync::Mutex;
use std::time::Instant;

use argmin::core::{CostFunction, Executor, Gradient, State};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use serde::{Deserialize, Serialize};

use crate::likelihood::{lml_with_gradient, profiled_mean_for, MeanMode};
use crate::samples::Samples;
use crate::shared_noise::Shared;
use crate::{Gp, GpError, Hyperparameters, Kernel, MeanTuning, ParamTuning, SharedNoise};

/// Settings of one fit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FitOptions {
    /// Most L-BFGS iterations.
    pub max_iterations: u64,
    /// Stop when the norm of the gradient of the per-sample log likelihood
    /// (in the unconstrained space) falls below this.
    pub gradient_tolerance_per_sample: f64,
    /// Stop when an iteration changes the log likelihood by less than this
    /// fraction of its magnitude (as scipy's L-BFGS-B `ftol`, which
    /// scikit-learn uses, but a little looser: 1e-8 of the likelihood is far
    /// below what changes a prediction).
    pub relative_cost_tolerance: f64,
    /// Most samples the likelihood is evaluated on (`None`: all). Above it
    /// the fit sees evenly spaced samples in the order they were stored (see
    /// [`Snapshot::fit`]) and the model is then factorised on all of them
    /// with what it chose: a subset-of-data fit, O(M^3) per evaluation
    /// instead of O(N^3).
    #[serde(default)]
    pub most_samples: Option<usize>,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            max_iterations: 100,
            gradient_tolerance_per_sample: 1e-4,
            relative_cost_tolerance: 1e-6,
            most_samples: None,
        }
    }
}

/// How a fit ended.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum FitStatus {
    /// New hyperparameters, at least as likely as the old.
    Improved,
    /// Nothing to fit (no free hyperparameters, or fewer than two samples).
    NothingToFit,
    /// The previous hyperparameters were kept, for this reason.
    KeptPrevious(String),
}

/// What a fit did.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FitReport<K> {
    /// How it ended.
    pub status: FitStatus,
    /// The hyperparameters to use from now on.
    pub hyperparameters: Hyperparameters<K>,
    /// Log marginal likelihood at the start.
    pub lml_before: f64,
    /// Log marginal likelihood at the end.
    pub lml_after: f64,
    /// Likelihood evaluations (each O(N^3)).
    pub evaluations: u64,
    /// L-BFGS iterations.
    pub iterations: u64,
    /// Samples the likelihood was evaluated on (all of the snapshot's, or
    /// the subset of [`FitOptions::most_samples`]).
    pub samples: usize,
    /// Wall time of the fit, seconds.
    pub seconds: f64,
}

/// A fit's result, ready to be adopted by the live model.
#[derive(Debug, Clone)]
pub struct FitOutcome<K: Kernel> {
    /// What happened.
    pub report: FitReport<K>,
    model: Option<Gp<K>>,
}

/// The samples and settings of a model at one moment, without its factor.
#[derive(Debug, Clone)]
pub struct Snapshot<K: Kernel> {
    data: Gp<K>,
}

/// Mean of the targets, or `fallback` when there are none.
pub(crate) fn target_mean(targets: &[f64], fallback: f64) -> f64 {
    if targets.is_empty() {
        fallback
    } else {
        targets.iter().sum::<f64>() / targets.len() as f64
    }
}

#[derive(Debug, Clone, Copy)]
struct Free {
    index: usize,
    log_lower: f64,
    log_upper: f64,
}

fn sigmoid(u: f64) -> f64 {
    1.0 / (1.0 + (-u).exp())
}

struct Objective<'a, K: Kernel> {
    base: &'a Hyperparameters<K>,
    mean: MeanMode,
    inputs: &'a [f64],
    targets: &'a [f64],
    /// Each sample's step, for the shared noise.
    times: &'a [i64],
    free: Vec<Free>,
    log_params: Vec<f64>,
    /// Evaluations so far and the best point seen (kept in case argmin fails later).
    record: Mutex<Record>,
}

#[derive(Default)]
struct Record {
    evaluations: u64,
    /// Evaluations that failed, and the last failure's message.
    failures: u64,
    last_failure: Option<String>,
    last: Option<(Vec<f64>, f64, Vec<f64>)>,
    best: Option<(Vec<f64>, f64)>,
}

impl<K: Kernel> Objective<'_, K> {
    fn hyper_at(&self, u: &[f64]) -> (K, f64, Option<SharedNoise>) {
        let mut p = self.log_params.clone();
        for (f, ui) in self.free.iter().zip(u) {
            p[f.index] = f.log_lower + (f.log_upper - f.log_lower) * sigmoid(*ui);
        }
        let k = self.base.kernel.log_params().len();
        let shared = self.base.shared_noise.map(|s| SharedNoise {
            variance: p[k + 1].exp(),
            ..s
        });
        (
            self.base.kernel.with_log_params(&p[..k]),
            p[k].exp(),
            shared,
        )
    }

    fn shared<'s>(&'s self, noise: &'s Option<SharedNoise>) -> Option<Shared<'s>> {
        noise.as_ref().map(|noise| Shared {
            noise,
            times: self.times,
        })
    }

    fn evaluate(&self, u: &[f64]) -> Result<(f64, Vec<f64>), argmin::core::Error> {
        let mut record = self
            .record
            .lock()
            .map_err(|_| argmin::core::Error::msg("poisoned"))?;
        if let Some((last_u, cost, grad)) = &record.last {
            if last_u.as_slice() == u {
                return Ok((*cost, grad.clone()));
            }
        }
        record.evaluations += 1;
        let (kernel, noise, shared) = self.hyper_at(u);
        let lml = lml_with_gradient(
            &kernel,
            noise,
            self.shared(&shared),
            self.mean,
            self.inputs,
            self.targets,
        )
        .map_err(argmin::core::Error::new)?;
        if !lml.value.is_finite() || lml.gradient.iter().any(|g| !g.is_finite()) {
            return Err(argmin::core::Error::msg(format!(
                "likelihood not finite at {kernel:?}, noise {noise:e}"
            )));
        }
        // Per-sample scale: the likelihood grows with N, and an O(N) gradient
        // makes L-BFGS's first unit step (identity Hessian guess) overshoot
        // into the saturated ends of the sigmoids.
        let n = self.targets.len() as f64;
        let cost = -lml.value / n;
        let grad: Vec<f64> = self
            .free
            .iter()
            .zip(u)
            .map(|(f, ui)| {
                let s = sigmoid(*ui);
                -lml.gradient[f.index] * (f.log_upper - f.log_lower) * s * (1.0 - s) / n
            })
            .collect();
        if record.best.as_ref().is_none_or(|(_, c)| cost < *c) {
            record.best = Some((u.to_vec(), cost));
        }
        record.last = Some((u.to_vec(), cost, grad.clone()));
        Ok((cost, grad))
    }
}

/// argmin owns its problem; lending it a reference keeps the record readable afterwards.
struct Borrowed<'o, 'a, K: Kernel>(&'o Objective<'a, K>);

impl<K: Kernel> CostFunction for Borrowed<'_, '_, K> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, u: &Self::Param) -> Result<Self::Output, argmin::core::Error> {
        self.0.evaluate(u).map(|(c, _)| c)
    }
}

impl<K: Kernel> Gradient for Borrowed<'_, '_, K> {
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;

    fn gradient(&self, u: &Self::Param) -> Result<Self::Gradient, argmin::core::Error> {
        self.0.evaluate(u).map(|(_, g)| g)
    }
}

/// Fit the free hyperparameters of `base` to the samples.
pub fn fit_hyperparameters<K: Kernel>(
    base: &Hyperparameters<K>,
    tuning: &crate::Tuning,
    inputs: &[f64],
    targets: &[f64],
    options: &FitOptions,
) -> FitReport<K> {
    let untimed = vec![-1; targets.len()];
    fit_timed(base, tuning, inputs, targets, &untimed, options)
}

/// [`fit_hyperparameters`] with each sample's step for the shared noise.
fn fit_timed<K: Kernel>(
    base: &Hyperparameters<K>,
    tuning: &crate::Tuning,
    inputs: &[f64],
    targets: &[f64],
    times: &[i64],
    options: &FitOptions,
) -> FitReport<K> {
    let start = Instant::now();
    let previous = base.clone();
    let mut base = base.clone();
    let mean = match tuning.mean {
        MeanTuning::Fixed => MeanMode::Given(base.mean),
        MeanTuning::TargetMean => {
            base.mean = target_mean(targets, base.mean);
            MeanMode::Given(base.mean)
        }
        MeanTuning::Fitted => MeanMode::Profiled,
    };
    let mut log_params = base.kernel.log_params();
    log_params.push(base.noise_variance.ln());
    let shared_tuning = match &base.shared_noise {
        Some(shared) => {
            log_params.push(shared.variance.ln());
            Some(&tuning.shared_noise)
        }
        None => None,
    };
    let free: Vec<Free> = tuning
        .kernel
        .iter()
        .chain(std::iter::once(&tuning.noise))
        .chain(shared_tuning)
        .enumerate()
        .filter_map(|(index, t)| match *t {
            ParamTuning::Fixed => None,
            ParamTuning::Fitted { lower, upper } => Some(Free {
                index,
                log_lower: lower.ln(),
                log_upper: upper.ln(),
            }),
        })
        .collect();
    let report = |status, hyperparameters, before, after, evaluations, iterations| FitReport {
        status,
        hyperparameters,
        lml_before: before,
        lml_after: after,
        evaluations,
        iterations,
        samples: targets.len(),
        seconds: start.elapsed().as_secs_f64(),
    };
    let objective = Objective {
        base: &base,
        mean,
        inputs,
        targets,
        times,
        free: free.clone(),
        log_params: log_params.clone(),
        record: Mutex::new(Record::default()),
    };
    // Start inside the bounds: a value outside them is moved to the nearest bound
    // (almost: at the bound itself the sigmoid's slope vanishes).
    let u0: Vec<f64> = free
        .iter()
        .map(|f| {
            let fraction = ((log_params[f.index] - f.log_lower) / (f.log_upper - f.log_lower))
                .clamp(1e-4, 1.0 - 1e-4);
            (fraction / (1.0 - fraction)).ln()
        })
        .collect();
    let n = targets.len() as f64;
    let before = match objective.evaluate(&u0) {
        Ok((cost, _)) => -cost * n,
        Err(e) => {
            return report(
                FitStatus::KeptPrevious(format!(
                    "likelihood cannot be evaluated at the start: {e}"
                )),
                base.clone(),
                f64::NAN,
                f64::NAN,
                1,
                0,
            )
        }
    };
    if free.is_empty() || targets.len() < 2 {
        let mut kept = base.clone();
        if let MeanMode::Profiled = mean {
            let shared = objective.shared(&base.shared_noise);
            if let Ok(m) =
                profiled_mean_for(&base.kernel, base.noise_variance, shared, inputs, targets)
            {
                kept.mean = m;
            }
        }
        return report(FitStatus::NothingToFit, kept, before, before, 1, 0);
    }
    let solver = LBFGS::new(MoreThuenteLineSearch::new(), 7)
        .with_tolerance_grad(options.gradient_tolerance_per_sample)
        .and_then(|s| {
            s.with_tolerance_cost(options.relative_cost_tolerance * (before / n).abs().max(1e-3))
        });
    let run = solver.and_then(|solver| {
        Executor::new(Borrowed(&objective), solver)
            .configure(|state| state.param(u0.clone()).max_iters(options.max_iterations))
            .run()
    });
    let (iterations, mut failure) = match &run {
        Ok(result) => (
            result.state().get_iter(),
            format!("{:?}", result.state().get_termination_status()),
        ),
        Err(e) => (0, e.to_string()),
    };
    let (evaluations, best) = match objective.record.lock() {
        Ok(r) => {
            if let Some(last) = &r.last_failure {
                failure = format!("{failure}; {} evaluations failed, last: {last}", r.failures);
            }
            (r.evaluations, r.best.clone())
        }
        Err(_) => (0, None),
    };
    let Some((u_best, cost_best)) = best else {
        return report(
            FitStatus::KeptPrevious(format!("no evaluation succeeded ({failure})")),
            previous.clone(),
            before,
            before,
            evaluations,
            iterations,
        );
    };
    let after = -cost_best * n;
    if after.is_nan() || after <= before {
        return report(
            FitStatus::KeptPrevious(format!(
                "no improvement on the starting likelihood {before} (optimiser: {failure})"
            )),
            previous.clone(),
            before,
            before,
            evaluations,
            iterations,
        );
    }
    let (kernel, noise_variance, shared_noise) = objective.hyper_at(&u_best);
    let fitted_mean = match mean {
        MeanMode::Given(m) => m,
        MeanMode::Profiled => {
            let shared = objective.shared(&shared_noise);
            profiled_mean_for(&kernel, noise_variance, shared, inputs, targets).unwrap_or(base.mean)
        }
    };
    report(
        FitStatus::Improved,
        Hyperparameters {
            kernel,
            noise_variance,
            mean: fitted_mean,
            shared_noise,
        },
        before,
        after,
        evaluations,
        iterations,
    )
}

/// The samples a subset-of-data fit sees (`None`: all of them, there are
/// at most `most`): evenly spaced runs of consecutive samples by id.
fn subset_of(samples: &Samples, most: usize, shared: Option<&SharedNoise>) -> Option<Samples> {
    let n = samples.len();
    if n <= most || most < 2 {
        return None;
    }
    let mut by_id: Vec<usize> = (0..n).collect();
    by_id.sort_unstable_by_key(|&i| samples.ids[i]);
    let run = shared.map_or(1, |s| (s.window as usize).clamp(1, most));
    let runs = (most / run).max(1);
    let mut subset = Samples::new(samples.dim);
    for r in 0..runs {
        // The run's first position in id order, spread over [0, n - run].
        let start = r * (n - run) / runs.saturating_sub(1).max(1);
        for &i in &by_id[start..(start + run).min(n)] {
            subset.push(
                samples.input(i),
                samples.targets[i],
                samples.counts[i],
                samples.ids[i],
                samples.stamps[i],
                samples.times[i],
            );
        }
    }
    Some(subset)
}

impl<K: Kernel> Snapshot<K> {
    /// Samples in the snapshot.
    pub fn len(&self) -> usize {
        self.data.len()
    }

    /// Whether the snapshot has no samples.
    pub fn is_empty(&self) -> bool {
        self.data.is_empty()
    }

    /// Fit the hyperparameters and factorise the snapshot's samples with them.
    /// Runs anywhere (it owns its data); the live model is not touched.
    ///
    /// With more samples than [`FitOptions::most_samples`], the likelihood
    /// is that of a subset: runs of consecutive samples (in the order they
    /// were stored, one sample long without shared noise, a shared-noise
    /// window long with it, so that the noise they share stays visible),
    /// evenly spaced over the store. Successive returns share all but one
    /// reward, so evenly spaced ones lose less than their number suggests.
    /// A prior mean set to the target mean is that of all the targets.
    pub fn fit(&self, options: &FitOptions) -> FitOutcome<K> {
        let samples = &self.data.samples;
        let subset = options
            .most_samples
            .and_then(|most| subset_of(samples, most, self.data.hyper.shared_noise.as_ref()));
        let mut report = match &subset {
            None => fit_timed(
                &self.data.hyper,
                &self.data.tuning,
                &samples.inputs,
                &samples.targets,
                &samples.times,
                options,
            ),
            Some(subset) => {
                let mut base = self.data.hyper.clone();
                let mut tuning = self.data.tuning.clone();
                if tuning.mean == MeanTuning::TargetMean {
                    base.mean = target_mean(&samples.targets, base.mean);
                    tuning.mean = MeanTuning::Fixed;
                }
                fit_timed(
                    &base,
                    &tuning,
                    &subset.inputs,
                    &subset.targets,
                    &subset.times,
                    options,
                )
            }
        };
        let model = match self.data.rebuilt_with(report.hyperparameters.clone()) {
            Ok(m) => Some(m),
            Err(e) => {
                report.status = FitStatus::KeptPrevious(format!(
                    "fitted hyperparameters do not factorise: {e}"
                ));
                report.hyperparameters = self.data.hyper.clone();
                None
            }
        };
        report.seconds = report.seconds.max(0.0);
        FitOutcome { report, model }
    }
}

impl<K: Kernel> Gp<K> {
    /// A copy of the samples and settings, for fitting on another thread.
    pub fn snapshot(&self) -> Snapshot<K> {
        Snapshot {
            data: self.clone_data(),
        }
    }

    /// Swap in a fit's hyperparameters. Samples added, merged or evicted since
    /// the snapshot are replayed onto the fit's factor (O(N^2) each), so the
    /// live thread does not refactorise. A fit that kept the previous
    /// hyperparameters changes nothing.
    pub fn adopt(&mut self, outcome: FitOutcome<K>) -> Result<(), GpError> {
        match (outcome.report.status, outcome.model) {
            (FitStatus::Improved, Some(model)) => self.take_over(model),
            _ => Ok(()),
        }
    }

    /// Fit the hyperparameters now, on this thread, and adopt them.
    pub fn fit(&mut self, options: &FitOptions) -> Result<FitReport<K>, GpError> {
        let outcome = self.snapshot().fit(options);
        let report = outcome.report.clone();
        self.adopt(outcome)?;
        Ok(report)
    }
}
