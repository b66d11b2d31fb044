//! Covariance functions behind a small trait, and the squared-exponential ARD kernel.
//!
//! Inference only talks to [`Kernel`], so a second kernel (Matern, say) is a
//! new type implementing it, with no change to the model or the fit.

use serde::{Deserialize, Serialize};

/// A stationary covariance function with hyperparameters handled in log space.
pub trait Kernel: Clone + std::fmt::Debug + Send + Sync + 'static {
    /// Number of input coordinates.
    fn input_dim(&self) -> usize;

    /// Names of the hyperparameters, in the order of [`Kernel::log_params`].
    fn param_names(&self) -> Vec<String>;

    /// The natural logarithms of the hyperparameters.
    fn log_params(&self) -> Vec<f64>;

    /// The same kernel with other log-hyperparameters (same order and length).
    fn with_log_params(&self, log_params: &[f64]) -> Self;

    /// Check that every hyperparameter is usable (positive and finite).
    fn validate(&self) -> Result<(), crate::GpError>;

    /// `k(a, b)`.
    fn eval(&self, a: &[f64], b: &[f64]) -> f64;

    /// `k(a, b)` and its gradient with respect to the log-hyperparameters, written to `grad`.
    fn eval_with_grad(&self, a: &[f64], b: &[f64], grad: &mut [f64]) -> f64;

    /// `k(x, x)`.
    fn diag(&self, x: &[f64]) -> f64 {
        self.eval(x, x)
    }

    /// `k(x, t_i)` for every row `t_i` of `train` (row-major, `input_dim` columns), into `out`.
    fn cross(&self, train: &[f64], x: &[f64], out: &mut [f64]) {
        let d = self.input_dim();
        for (o, t) in out.iter_mut().zip(train.chunks_exact(d)) {
            *o = self.eval(t, x);
        }
    }

    /// For every row `t_j` of `train`, a key of how correlated `x` is with
    /// it, into `out`: smaller is more correlated, and
    /// [`Kernel::correlation_of_key`] turns the smallest into the
    /// correlation. It must be symmetric (the key of `x` to `t` that of `t`
    /// to `x`, to the bit): the eviction's cache (`nearest.rs`) keeps each
    /// pair's key once for both samples. Default: minus `k(t, x) / sqrt(k(t, t) k(x, x))`.
    fn redundancy_keys(&self, train: &[f64], x: &[f64], out: &mut [f64]) {
        let d = self.input_dim();
        let own = self.diag(x).sqrt();
        for (o, t) in out.iter_mut().zip(train.chunks_exact(d)) {
            *o = -(self.eval(t, x) / (own * self.diag(t).sqrt()));
        }
    }

    /// The correlation a [`Kernel::redundancy_keys`] key stands for (minus
    /// infinity for the key of no row, plus infinity).
    fn correlation_of_key(&self, key: f64) -> f64 {
        -key
    }

    /// The largest correlation `k(x_i, x_j) / sqrt(k(x_i, x_i) k(x_j,
    /// x_j))` of row `i` of `train` with any other row (minus infinity if
    /// there is none): how redundant sample `i` is, for eviction. Computed
    /// from [`Kernel::redundancy_keys`], as the eviction's cache computes it.
    fn strongest_correlation(&self, train: &[f64], i: usize) -> f64 {
        let d = self.input_dim();
        let n = train.len() / d;
        let Some(x) = train.get(i * d..(i + 1) * d) else {
            return f64::NEG_INFINITY;
        };
        let mut keys = vec![0.0; n];
        self.redundancy_keys(train, x, &mut keys);
        let nearest = keys
            .iter()
            .enumerate()
            .filter(|(j, _)| *j != i)
            .map(|(_, k)| *k)
            .fold(f64::INFINITY, f64::min);
        self.correlation_of_key(nearest)
    }

    /// `sum_i w_i k(x, t_i)`: the predictive mean's inner product, without a buffer.
    fn weighted_sum(&self, train: &[f64], x: &[f64], weights: &[f64]) -> f64 {
        let d = self.input_dim();
        train
            .chunks_exact(d)
            .zip(weights)
            .map(|(t, w)| w * self.eval(t, x))
            .sum()
    }

    /// Adds `sum_i w_i k(x_c, t_i)` to `out[c]`, where `x_c` is `x` with
    /// coordinate `axis` set to `start + c * step`.
    #[allow(clippy::too_many_arguments)]
    fn weighted_sum_on_grid(
        &self,
        train: &[f64],
        x: &[f64],
        axis: usize,
        start: f64,
        step: f64,
        weights: &[f64],
        out: &mut [f64],
    ) {
        grid_point_by_point(self, train, x, axis, start, step, weights, out);
    }
}

/// The grid sum evaluated point by point: the default, and the fallback of
/// kernels with a faster path for degenerate grids.
#[allow(clippy::too_many_arguments)]
fn grid_point_by_point<K: Kernel>(
    kernel: &K,
    train: &[f64],
    x: &[f64],
    axis: usize,
    start: f64,
    step: f64,
    weights: &[f64],
    out: &mut [f64],
) {
    let mut point = x.to_vec();
    for (c, o) in out.iter_mut().enumerate() {
        point[axis] = start + c as f64 * step;
        *o += kernel.weighted_sum(train, &point, weights);
    }
}

/// Squared exponential with automatic relevance determination (paper, eq. 5):
/// `k(x, y) = sigma_f^2 exp(-sum_j (x_j - y_j)^2 / (2 l_j^2))`.
///
/// Log-hyperparameters: `[ln sigma_f^2, ln l_1, ..., ln l_d]` (the same
/// parametrisation as scikit-learn's `ConstantKernel * RBF`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SquaredExponentialArd {
    /// Signal variance `sigma_f^2`, in the squared unit of the targets.
    pub signal_variance: f64,
    /// One length-scale per input coordinate, in that coordinate's unit.
    pub length_scales: Vec<f64>,
}

impl SquaredExponentialArd {
    /// A kernel with the given signal variance and length-scales.
    pub fn new(signal_variance: f64, length_scales: Vec<f64>) -> Self {
        SquaredExponentialArd {
            signal_variance,
            length_scales,
        }
    }

    fn inverse_length_scales<const D: usize>(&self) -> [f64; D] {
        let mut inv = [0.0; D];
        for (i, l) in inv.iter_mut().zip(&self.length_scales) {
            *i = 1.0 / l;
        }
        inv
    }

    /// [`Kernel::cross`] for `D` inputs known at compile time.
    fn cross_unrolled<const D: usize>(&self, train: &[f64], x: &[f64], out: &mut [f64]) {
        let inv = self.inverse_length_scales::<D>();
        for (o, t) in out.iter_mut().zip(train.chunks_exact(D)) {
            *o = self.signal_variance * (-0.5 * scaled_sq(t, x, &inv)).exp();
        }
    }

    /// [`Kernel::weighted_sum`] for `D` inputs known at compile time.
    fn weighted_sum_unrolled<const D: usize>(
        &self,
        train: &[f64],
        x: &[f64],
        weights: &[f64],
    ) -> f64 {
        let inv = self.inverse_length_scales::<D>();
        let s: f64 = train
            .chunks_exact(D)
            .zip(weights)
            .map(|(t, w)| w * (-0.5 * scaled_sq(t, x, &inv)).exp())
            .sum();
        self.signal_variance * s
    }
}

/// Below this a term of the grid recurrence is dropped: well above the
/// subnormal range, whose arithmetic is slow on most CPUs, and a term of
/// 1e-250 of the signal variance changes no mean.
const NEGLIGIBLE: f64 = 1e-250;

/// How far, in length-scales, a sample's grid coordinate and the grid's
/// half-width may reach together for the power sum of
/// [`SquaredExponentialArd::weighted_sum_on_grid`]: its terms' exponents
/// lie within `+-(|tau| + h)^2 / 2`, and at 36 that is 648, inside a
/// double's range (`exp(709)`). The default action length-scales (at least
/// 0.2 over a grid 1.6 wide) reach at most 8.
const POWER_SUM_REACH: f64 = 36.0;

/// Lanes of the power sum's accumulators: two 256-bit vectors, so that
/// consecutive adds do not wait on each other.
const LANES: usize = 8;

/// `sum_i terms_i`, then `terms_i *= ratios_i`: one grid point of the power sum.
#[inline]
fn advance_and_sum(terms: &mut [f64], ratios: &[f64]) -> f64 {
    let mut acc = [0.0; LANES];
    let mut chunks = terms.chunks_exact_mut(LANES);
    let mut ratio_chunks = ratios.chunks_exact(LANES);
    for (t, r) in (&mut chunks).zip(&mut ratio_chunks) {
        for l in 0..LANES {
            acc[l] += t[l];
            t[l] *= r[l];
        }
    }
    let mut sum: f64 = acc.iter().sum();
    for (t, r) in chunks
        .into_remainder()
        .iter_mut()
        .zip(ratio_chunks.remainder())
    {
        sum += *t;
        *t *= r;
    }
    sum
}

/// Adds `amplitude exp(-(c delta - offset)^2 / 2)` to `out[c]` for one
/// sample at `offset` length-scales from the grid's first point: the
/// two-term recurrence `g_{c+1} = g_c r_c`, `r_{c+1} = r_c exp(-delta^2)`,
/// run outwards from the grid point nearest the sample, where `g`
/// decreases monotonically, so once `g` is negligible that direction ends.
/// For samples out of the power sum's reach.
fn add_grid_recurrence(amplitude: f64, offset: f64, delta: f64, out: &mut [f64]) {
    let count = out.len();
    let q = (-delta * delta).exp();
    let peak = (offset / delta).round().clamp(0.0, (count - 1) as f64) as usize;
    let off = peak as f64 * delta - offset;
    let g_peak = (-0.5 * off * off).exp();
    // Upwards from the peak.
    let (mut g, mut r) = (g_peak, (-0.5 * delta * delta - delta * off).exp());
    for o in &mut out[peak..] {
        *o += amplitude * g;
        g *= r;
        r *= q;
        if g < NEGLIGIBLE {
            break;
        }
    }
    // Downwards from just below the peak.
    let (mut g, mut r) = (g_peak, (-0.5 * delta * delta + delta * off).exp());
    for o in out[..peak].iter_mut().rev() {
        g *= r;
        r *= q;
        *o += amplitude * g;
        if g < NEGLIGIBLE {
            break;
        }
    }
}

/// Scaled squared distance, fixed-size so the compiler unrolls it.
#[inline(always)]
fn scaled_sq<const D: usize>(a: &[f64], b: &[f64], inv: &[f64; D]) -> f64 {
    let mut s = 0.0;
    for j in 0..D {
        let t = (a[j] - b[j]) * inv[j];
        s += t * t;
    }
    s
}

impl Kernel for SquaredExponentialArd {
    fn input_dim(&self) -> usize {
        self.length_scales.len()
    }

    fn param_names(&self) -> Vec<String> {
        std::iter::once("signal_variance".to_owned())
            .chain((0..self.length_scales.len()).map(|j| format!("length_scale[{j}]")))
            .collect()
    }

    fn log_params(&self) -> Vec<f64> {
        std::iter::once(self.signal_variance.ln())
            .chain(self.length_scales.iter().map(|l| l.ln()))
            .collect()
    }

    fn with_log_params(&self, log_params: &[f64]) -> Self {
        SquaredExponentialArd {
            signal_variance: log_params[0].exp(),
            length_scales: log_params[1..].iter().map(|p| p.exp()).collect(),
        }
    }

    fn validate(&self) -> Result<(), crate::GpError> {
        let bad = |name: String, value: f64| crate::GpError::Hyperparameter {
            name,
            value,
            reason: "must be positive and finite",
        };
        if !(self.signal_variance.is_finite() && self.signal_variance > 0.0) {
            return Err(bad("signal_variance".into(), self.signal_variance));
        }
        if self.length_scales.is_empty() {
            return Err(crate::GpError::Hyperparameter {
                name: "length_scales".into(),
                value: 0.0,
                reason: "needs one length-scale per input coordinate",
            });
        }
        for (j, l) in self.length_scales.iter().enumerate() {
            if !(l.is_finite() && *l > 0.0) {
                return Err(bad(format!("length_scale[{j}]"), *l));
            }
        }
        Ok(())
    }

    fn eval(&self, a: &[f64], b: &[f64]) -> f64 {
        let s: f64 = a
            .iter()
            .zip(b)
            .zip(&self.length_scales)
            .map(|((x, y), l)| ((x - y) / l).powi(2))
            .sum();
        self.signal_variance * (-0.5 * s).exp()
    }

    fn eval_with_grad(&self, a: &[f64], b: &[f64], grad: &mut [f64]) -> f64 {
        let mut s = 0.0;
        for (j, ((x, y), l)) in a.iter().zip(b).zip(&self.length_scales).enumerate() {
            let t = ((x - y) / l).powi(2);
            grad[j + 1] = t;
            s += t;
        }
        let k = self.signal_variance * (-0.5 * s).exp();
        grad[0] = k;
        // d k / d ln l_j = k (x_j - y_j)^2 / l_j^2.
        for g in &mut grad[1..] {
            *g *= k;
        }
        k
    }

    fn diag(&self, _: &[f64]) -> f64 {
        self.signal_variance
    }

    // The hot loops of prediction: written out for the learner's three or
    // four inputs ((d, v, a), (d, v, a_prev, a)) so the distance unrolls;
    // measured in `benches/gp.rs`.
    fn cross(&self, train: &[f64], x: &[f64], out: &mut [f64]) {
        if self.length_scales.len() == 3 {
            self.cross_unrolled::<3>(train, x, out);
        } else if self.length_scales.len() == 4 {
            self.cross_unrolled::<4>(train, x, out);
        } else {
            let d = self.input_dim();
            for (o, t) in out.iter_mut().zip(train.chunks_exact(d)) {
                *o = self.eval(t, x);
            }
        }
    }

    /// The key is the scaled squared distance `s`, and the correlation is
    /// `exp(-s / 2)`: the strongest is that of the nearest row in the
    /// scaled metric, with no exponential but one, where the default pays
    /// one per row.
    fn redundancy_keys(&self, train: &[f64], x: &[f64], out: &mut [f64]) {
        let d = self.input_dim();
        let inv: Vec<f64> = self.length_scales.iter().map(|l| 1.0 / l).collect();
        for (o, t) in out.iter_mut().zip(train.chunks_exact(d)) {
            // `(t - x) * l` is exactly minus `(x - t) * l`: the key is
            // symmetric to the bit, as the eviction's cache needs.
            *o = t
                .iter()
                .zip(x)
                .zip(&inv)
                .map(|((a, b), l)| ((a - b) * l).powi(2))
                .sum::<f64>();
        }
    }

    fn correlation_of_key(&self, key: f64) -> f64 {
        if key.is_finite() {
            (-0.5 * key).exp()
        } else {
            f64::NEG_INFINITY
        }
    }

    /// Separable along the grid axis: `k = sf2 exp(-s_i / 2) g(u_c - tau_i)`
    /// with `s_i` the other coordinates' scaled distance and `u_c`, `tau_i`
    /// the grid point's and the sample's coordinate over the length-scale.
    /// On a uniform grid centred at 0 (`u_c = -h + c delta`),
    /// `g(u_c - tau) = exp(-u_c^2 / 2) w(tau) rho(tau)^c` with `w = exp(-tau^2
    /// / 2 - h tau)` and `rho = exp(delta tau)`: every grid point's sum is
    /// then `exp(-u_c^2 / 2) sum_i A_i w_i rho_i^c`, one multiply and one add
    /// per sample and point, independent across samples, so the loop runs on
    /// the CPU's vector lanes. Each sample costs three exponentials. The
    /// terms stay within the floating-point range while `|tau| + h` is at
    /// most [`POWER_SUM_REACH`]; a sample beyond it (a length-scale far
    /// below the grid's width) is summed by [`add_grid_recurrence`] instead.
    /// Hand-written: this is the learner's per-decision hot loop (the
    /// per-sample recurrence, a serial chain along the grid, cost four
    /// times as much at 2,000 samples and 65 points).
    fn weighted_sum_on_grid(
        &self,
        train: &[f64],
        x: &[f64],
        axis: usize,
        start: f64,
        step: f64,
        weights: &[f64],
        out: &mut [f64],
    ) {
        let d = self.input_dim();
        let count = out.len();
        if count == 0 {
            return;
        }
        let inv: Vec<f64> = self.length_scales.iter().map(|l| 1.0 / l).collect();
        let delta = step * inv[axis];
        if !(delta.is_finite() && delta > 0.0) {
            // Degenerate grid: fall back to the direct sum.
            grid_point_by_point(self, train, x, axis, start, step, weights, out);
            return;
        }
        let half = 0.5 * (count - 1) as f64 * delta;
        let centre = start * inv[axis] + half;
        // Per sample in reach: A_i w_i (advanced along the grid) and rho_i.
        let mut terms: Vec<f64> = Vec::with_capacity(weights.len());
        let mut ratios: Vec<f64> = Vec::with_capacity(weights.len());
        for (t, w) in train.chunks_exact(d).zip(weights) {
            let mut s = 0.0;
            for j in 0..d {
                if j != axis {
                    let e = (t[j] - x[j]) * inv[j];
                    s += e * e;
                }
            }
            let amplitude = w * self.signal_variance * (-0.5 * s).exp();
            if amplitude == 0.0 {
                continue;
            }
            let tau = t[axis] * inv[axis] - centre;
            if tau.abs() + half <= POWER_SUM_REACH {
                terms.push(amplitude * (-0.5 * tau * tau - half * tau).exp());
                ratios.push((delta * tau).exp());
            } else {
                add_grid_recurrence(amplitude, tau + half, delta, out);
            }
        }
        if terms.is_empty() {
            return;
        }
        for (c, o) in out.iter_mut().enumerate() {
            let u = -half + c as f64 * delta;
            *o += (-0.5 * u * u).exp() * advance_and_sum(&mut terms, &ratios);
        }
    }

    fn weighted_sum(&self, train: &[f64], x: &[f64], weights: &[f64]) -> f64 {
        if self.length_scales.len() == 3 {
            self.weighted_sum_unrolled::<3>(train, x, weights)
        } else if self.length_scales.len() == 4 {
            self.weighted_sum_unrolled::<4>(train, x, weights)
        } else {
            let d = self.input_dim();
            train
                .chunks_exact(d)
                .zip(weights)
                .map(|(t, w)| w * self.eval(t, x))
                .sum()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The unrolled loops for three and four inputs give what the kernel
    /// gives point by point, as the generic loop does for other sizes.
    #[test]
    fn cross_and_weighted_sums_match_the_kernel_point_by_point() {
        for dim in 2..=5usize {
            let scales: Vec<f64> = (0..dim).map(|j| 0.3 + 0.2 * j as f64).collect();
            let kernel = SquaredExponentialArd::new(2.5, scales);
            let train: Vec<f64> = (0..7 * dim)
                .map(|i| ((i * 37) % 11) as f64 * 0.1 - 0.5)
                .collect();
            let weights: Vec<f64> = (0..7).map(|i| f64::from(i) - 3.0).collect();
            let x: Vec<f64> = (0..dim).map(|j| 0.1 * j as f64 - 0.2).collect();
            let mut out = vec![0.0; 7];
            kernel.cross(&train, &x, &mut out);
            let mut sum = 0.0;
            for (i, t) in train.chunks_exact(dim).enumerate() {
                let k = kernel.eval(t, &x);
                assert!((out[i] - k).abs() < 1e-14, "dim {dim}: {} vs {k}", out[i]);
                sum += weights[i] * k;
            }
            let fast = kernel.weighted_sum(&train, &x, &weights);
            assert!((fast - sum).abs() < 1e-12, "dim {dim}: {fast} vs {sum}");
        }
    }
}
