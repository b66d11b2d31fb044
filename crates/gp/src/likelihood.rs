//! The log marginal likelihood and its analytic gradient.
//!
//! With `r = y - m`, `K_y = K + sigma_n^2 I = L L'` and `alpha = K_y^-1 r`
//! (Rasmussen and Williams, *Gaussian Processes for Machine Learning*, 2006,
//! eq. 2.30 and 5.9):
//!
//! ```text
//! ln p(y | X, theta) = -r' alpha / 2 - sum_i ln L_ii - n ln(2 pi) / 2
//! d/d theta_j        = tr((alpha alpha' - K_y^-1) dK_y/d theta_j) / 2
//! ```
//!
//! The gradient is taken with respect to the log-hyperparameters (kernel
//! first, then `ln sigma_n^2`, then `ln sigma_s^2` if the samples share
//! noise), where `dK_y / d ln sigma_n^2 = sigma_n^2 I` and, with the shared
//! noise `S = sigma_s^2 P` of [`crate::SharedNoise`], `dK_y / d ln sigma_s^2 = S`.
//! A profiled mean (`m = 1' K_y^-1 y / 1' K_y^-1 1`) maximises the likelihood
//! over `m` exactly, so by the envelope theorem the same formula is the
//! gradient of the profiled likelihood.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::inverse::{inverse, inverse_scratch};
use faer::Mat;

use crate::factor::{inverse_par, Factor, PARALLEL_LOOP_MIN};
use crate::shared_noise::Shared;
use crate::{GpError, Kernel};

/// The prior mean used in an evaluation.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MeanMode {
    /// This value.
    Given(f64),
    /// The value that maximises the likelihood for the other hyperparameters.
    Profiled,
}

/// A log marginal likelihood with its gradient.
#[derive(Debug, Clone, PartialEq)]
pub struct LmlGradient {
    /// `ln p(y | X, theta)`.
    pub value: f64,
    /// Gradient with respect to `[kernel log-params..., ln sigma_n^2]`, and
    /// `ln sigma_s^2` last where the samples share noise.
    pub gradient: Vec<f64>,
    /// The mean that was used.
    pub mean: f64,
}

fn dot(a: &[f64], b: &[f64]) -> f64 {
    a.iter().zip(b).map(|(x, y)| x * y).sum()
}

/// The profiled constant mean for a kernel and noise: one factorisation,
/// no inverse and no gradient (a fit needs only this once it has converged).
pub(crate) fn profiled_mean_for<K: Kernel>(
    kernel: &K,
    noise_variance: f64,
    shared: Option<Shared<'_>>,
    inputs: &[f64],
    targets: &[f64],
) -> Result<f64, GpError> {
    let factor = Factor::build(kernel, noise_variance, shared, inputs, 0.0)?;
    Ok(profiled_mean(&factor, targets))
}

/// The profiled (generalised least squares) constant mean for a factor.
pub(crate) fn profiled_mean(factor: &Factor, targets: &[f64]) -> f64 {
    let mut a = targets.to_vec();
    factor.solve_lower(&mut a);
    let mut b = vec![1.0; targets.len()];
    factor.solve_lower(&mut b);
    // 1' K^-1 y = (L^-1 1)'(L^-1 y).
    let denominator = dot(&b, &b);
    if denominator > 0.0 {
        dot(&b, &a) / denominator
    } else {
        0.0
    }
}

/// The log marginal likelihood of `targets` at `inputs` (row-major), without gradient.
pub fn log_marginal_likelihood<K: Kernel>(
    kernel: &K,
    noise_variance: f64,
    mean: MeanMode,
    inputs: &[f64],
    targets: &[f64],
) -> Result<f64, GpError> {
    let factor = Factor::build(kernel, noise_variance, None, inputs, 0.0)?;
    Ok(value_with(&factor, mean, targets).0)
}

fn value_with(factor: &Factor, mean: MeanMode, targets: &[f64]) -> (f64, f64, Vec<f64>) {
    let m = match mean {
        MeanMode::Given(m) => m,
        MeanMode::Profiled => profiled_mean(factor, targets),
    };
    let mut z: Vec<f64> = targets.iter().map(|y| y - m).collect();
    factor.solve_lower(&mut z);
    let n = targets.len() as f64;
    let value =
        -0.5 * dot(&z, &z) - factor.half_log_det() - 0.5 * n * (2.0 * std::f64::consts::PI).ln();
    factor.solve_upper(&mut z);
    (value, m, z)
}

/// The log marginal likelihood and its gradient with respect to the log-hyperparameters.
///
/// O(N^3) (one factorisation and one inverse) plus O(N^2 d) kernel gradients.
pub fn log_marginal_likelihood_with_gradient<K: Kernel>(
    kernel: &K,
    noise_variance: f64,
    mean: MeanMode,
    inputs: &[f64],
    targets: &[f64],
) -> Result<LmlGradient, GpError> {
    lml_with_gradient(kernel, noise_variance, None, mean, inputs, targets)
}

/// [`log_marginal_likelihood_with_gradient`] with the noise the samples share, if any.
pub(crate) fn lml_with_gradient<K: Kernel>(
    kernel: &K,
    noise_variance: f64,
    shared: Option<Shared<'_>>,
    mean: MeanMode,
    inputs: &[f64],
    targets: &[f64],
) -> Result<LmlGradient, GpError> {
    let d = kernel.input_dim();
    let n = targets.len();
    if inputs.len() != n * d {
        return Err(GpError::Dimension {
            expected: n * d,
            got: inputs.len(),
        });
    }
    let factor = Factor::build(kernel, noise_variance, shared, inputs, 0.0)?;
    let (value, m, alpha) = value_with(&factor, mean, targets);
    let par = inverse_par(n);
    let mut k_inv = Mat::<f64>::zeros(n, n);
    inverse(
        k_inv.as_mut(),
        factor.l(),
        par,
        MemStack::new(&mut MemBuffer::new(inverse_scratch::<f64>(n, par))),
    );
    let p = kernel.log_params().len();
    // Partial sums over fixed blocks of columns, added in block order: the
    // result does not depend on how rayon schedules the blocks.
    let block_sums = |columns: std::ops::Range<usize>| {
        let mut sums = vec![0.0; p + 1];
        let mut g = vec![0.0; p];
        for j in columns {
            let xj = &inputs[j * d..(j + 1) * d];
            let k_col = k_inv.col_as_slice(j);
            for i in j..n {
                let w = alpha[i] * alpha[j] - k_col[i];
                kernel.eval_with_grad(&inputs[i * d..(i + 1) * d], xj, &mut g);
                let weight = if i == j { 0.5 * w } else { w };
                for (acc, gi) in sums.iter_mut().zip(&g) {
                    *acc += weight * gi;
                }
                if i == j {
                    sums[p] += w;
                }
            }
        }
        sums
    };
    const BLOCK: usize = 64;
    let blocks: Vec<std::ops::Range<usize>> = (0..n)
        .step_by(BLOCK)
        .map(|s| s..(s + BLOCK).min(n))
        .collect();
    let partials: Vec<Vec<f64>> = if n >= PARALLEL_LOOP_MIN {
        use rayon::prelude::*;
        blocks.into_par_iter().map(block_sums).collect()
    } else {
        blocks.into_iter().map(block_sums).collect()
    };
    let mut gradient = vec![0.0; p + 1];
    for partial in partials {
        for (acc, v) in gradient.iter_mut().zip(partial) {
            *acc += v;
        }
    }
    gradient[p] *= 0.5 * noise_variance;
    if let Some(shared) = shared {
        // tr((alpha alpha' - K_y^-1) S) / 2 over S's band, both triangles.
        let w = |i: usize, j: usize| alpha[i] * alpha[j] - k_inv.col_as_slice(j)[i];
        let mut trace: f64 = (0..n).map(|i| 0.5 * w(i, i) * shared.diagonal(i)).sum();
        shared.for_each_correlated_pair(|i, j, rho| trace += w(i, j) * rho);
        gradient.push(trace * shared.noise.variance);
    }
    Ok(LmlGradient {
        value,
        gradient,
        mean: m,
    })
}
