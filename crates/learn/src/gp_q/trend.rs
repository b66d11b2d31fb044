//! A trend under the GP: ridge least squares of the targets on a few
//! features of `(d, v, a)`, refitted before every hyperparameter fit; the GP
//! models what the trend leaves.
//!
//! Why: after a few minutes of learning nearly every sample lies within
//! half a metre of the target, but a hold starts 1.5 m below it. Far from
//! the samples a GP reverts to its prior mean, which the paper takes
//! constant, so there Q is flat in the action and the greedy action
//! arbitrary: the seeds that fail hold commands inside the motors' dead
//! zone there, or push the wrong way. A trend that is linear in the action
//! and in its products with `d` and `v` (plus `a^2`) carries the action's
//! effect the data show near the target (push towards it, and against the
//! velocity) out to where there are no data, as a linear switching rule;
//! near the data the GP still decides. Model-free: the features are the
//! learner's own inputs and the weights are fitted to its own returns
//! (Rasmussen and Williams, "Gaussian Processes for Machine Learning",
//! 2006, Sec. 2.7, explicit basis functions, here with the weights fixed at
//! their ridge estimate instead of integrated out).

use faer::linalg::solvers::Solve;
use faer::{Mat, Side};
use serde::{Deserialize, Serialize};

/// How many features [`features`] gives.
pub const TREND_FEATURES: usize = 8;

/// The features of a state-action pair `x = (d, v, a)` (or `(d, v, a_prev,
/// a)`: the action is last; the previous command is not a feature):
/// `[1, d, v, d v, a, a d, a v, a^2]`.
pub fn features(x: &[f64]) -> [f64; TREND_FEATURES] {
    let (d, v, a) = (x[0], x[1], x[x.len() - 1]);
    [1.0, d, v, d * v, a, a * d, a * v, a * a]
}

/// The trend's weights, one per feature of [`features`], in return units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Trend {
    /// Weights of `[1, d, v, d v, a, a d, a v, a^2]`.
    pub weights: [f64; TREND_FEATURES],
}

impl Trend {
    /// No trend (every weight 0): the paper's GP alone.
    pub fn zero() -> Trend {
        Trend {
            weights: [0.0; TREND_FEATURES],
        }
    }

    /// Whether every weight is a finite number.
    pub fn is_finite(&self) -> bool {
        self.weights.iter().all(|w| w.is_finite())
    }

    /// The trend at `x = (d, v, a)` (or `(d, v, a_prev, a)`).
    pub fn value(&self, x: &[f64]) -> f64 {
        features(x)
            .iter()
            .zip(&self.weights)
            .map(|(f, w)| f * w)
            .sum()
    }

    /// The weights minimising `sum_i (y_i - w . f(x_i))^2 + ridge |w|^2` over
    /// `inputs` (rows of `dim` numbers, `(d, v, a)` or `(d, v, a_prev, a)`)
    /// and `targets`; `None` if there are no samples, the rows are not of
    /// 3 or 4 numbers, the ridge is not positive, or the solve fails.
    pub fn fit(inputs: &[f64], dim: usize, targets: &[f64], ridge: f64) -> Option<Trend> {
        if targets.is_empty() || !(3..=4).contains(&dim) || !(ridge > 0.0 && ridge.is_finite()) {
            return None;
        }
        let n = TREND_FEATURES;
        // The normal equations, accumulated over the samples: N x 8 x 8 work.
        let mut gram = Mat::<f64>::zeros(n, n);
        let mut moment = Mat::<f64>::zeros(n, 1);
        for (x, y) in inputs.chunks_exact(dim).zip(targets) {
            let f = features(x);
            for i in 0..n {
                moment[(i, 0)] += f[i] * y;
                for j in 0..n {
                    gram[(i, j)] += f[i] * f[j];
                }
            }
        }
        for i in 0..n {
            gram[(i, i)] += ridge;
        }
        let weights = gram.llt(Side::Lower).ok()?.solve(&moment);
        let mut trend = Trend::zero();
        for (i, w) in trend.weights.iter_mut().enumerate() {
            *w = weights[(i, 0)];
        }
        trend.is_finite().then_some(trend)
    }
}

/// The trend at `x = (d, v, a)`, or 0 without one.
pub(crate) fn value_of(trend: Option<&Trend>, x: &[f64]) -> f64 {
    trend.map_or(0.0, |t| t.value(x))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn samples(truth: &Trend) -> (Vec<f64>, Vec<f64>) {
        let (mut inputs, mut targets) = (Vec::new(), Vec::new());
        for i in 0..200 {
            let x = [
                (i % 17) as f64 * 0.2 - 1.6,
                (i % 11) as f64 * 0.06 - 0.3,
                (i % 7) as f64 * 0.25 - 0.75,
            ];
            inputs.extend_from_slice(&x);
            targets.push(truth.value(&x));
        }
        (inputs, targets)
    }

    #[test]
    fn recovers_the_weights_of_a_trend_without_noise() {
        let truth = Trend {
            weights: [0.3, -1.0, 0.5, 0.2, 0.4, -2.0, -3.0, -0.7],
        };
        let (inputs, targets) = samples(&truth);
        let fitted = Trend::fit(&inputs, 3, &targets, 1e-9).expect("fits");
        for (w, t) in fitted.weights.iter().zip(&truth.weights) {
            assert!((w - t).abs() < 1e-6, "{:?}", fitted.weights);
        }
    }

    #[test]
    fn rows_with_the_previous_command_fit_the_same_trend() {
        let truth = Trend {
            weights: [0.3, -1.0, 0.5, 0.2, 0.4, -2.0, -3.0, -0.7],
        };
        let (inputs, targets) = samples(&truth);
        let with_previous: Vec<f64> = inputs
            .chunks_exact(3)
            .enumerate()
            .flat_map(|(i, x)| [x[0], x[1], (i % 5) as f64 * 0.3 - 0.6, x[2]])
            .collect();
        let three = Trend::fit(&inputs, 3, &targets, 1.0).expect("fits");
        let four = Trend::fit(&with_previous, 4, &targets, 1.0).expect("fits");
        assert_eq!(three, four);
        assert_eq!(
            four.value(&[0.1, 0.2, 0.7, -0.3]),
            three.value(&[0.1, 0.2, -0.3])
        );
    }

    #[test]
    fn a_ridge_shrinks_the_weights_and_leaves_the_residual_orthogonal() {
        let truth = Trend {
            weights: [0.3, -1.0, 0.5, 0.2, 0.4, -2.0, -3.0, -0.7],
        };
        let (inputs, targets) = samples(&truth);
        let norm = |t: &Trend| t.weights.iter().map(|w| w * w).sum::<f64>();
        let light = Trend::fit(&inputs, 3, &targets, 1.0).expect("fits");
        let heavy = Trend::fit(&inputs, 3, &targets, 100.0).expect("fits");
        assert!(norm(&heavy) < norm(&light) && norm(&light) < norm(&truth));
        // Normal equations: F^T (y - F w) = ridge w.
        for (k, w) in heavy.weights.iter().enumerate() {
            let s: f64 = inputs
                .chunks_exact(3)
                .zip(&targets)
                .map(|(x, y)| features(x)[k] * (y - heavy.value(x)))
                .sum();
            assert!(
                (s - 100.0 * w).abs() < 1e-8,
                "feature {k}: {s} vs {}",
                100.0 * w
            );
        }
    }

    #[test]
    fn refuses_no_samples_a_bad_ridge_and_bad_numbers() {
        assert_eq!(Trend::fit(&[], 3, &[], 1.0), None);
        assert_eq!(Trend::fit(&[0.0, 0.0, 0.0], 3, &[1.0], 0.0), None);
        assert_eq!(Trend::fit(&[0.0, 0.0, 0.0], 3, &[1.0], f64::NAN), None);
        assert_eq!(Trend::fit(&[0.0, 0.0, 0.0], 3, &[f64::NAN], 1.0), None);
        assert_eq!(Trend::fit(&[0.0, 0.0], 2, &[1.0], 1.0), None);
        assert!(Trend::zero().is_finite());
        assert_eq!(Trend::zero().value(&[1.0, 2.0, 3.0]), 0.0);
    }
}
