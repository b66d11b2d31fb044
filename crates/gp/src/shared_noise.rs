//! Noise that overlapping returns share.
//!
//! A truncated Monte Carlo return `R_t = sum_{k<W} gamma^k r_{t+k}` misses
//! its expected value by the discounted sum of the surprises at steps
//! `t..t+W`; the return a step later, `R_{t+1}`, shares all but one of them.
//! With independent surprises of equal variance the two errors are
//! correlated by
//!
//! ```text
//! rho(m) = gamma^m (1 - gamma^(2 (W - m))) / (1 - gamma^(2 W))   for m < W, else 0
//! ```
//!
//! at a lag of `m` steps: the autocorrelation of a moving average, so every
//! set of sample times gives a positive semi-definite matrix. Modelling the
//! observation noise as `sigma_n^2 I + sigma_s^2 rho(|t_i - t_j|)` is Engel,
//! Mannor and Meir's Monte Carlo GPTD ("Reinforcement learning with Gaussian
//! processes", ICML 2005), there for untruncated returns: a GP with white
//! noise alone reads runs of nearly equal returns as many independent
//! observations, and its likelihood pays for them with short length-scales.
//! Samples without a time (negative) share nothing.

use serde::{Deserialize, Serialize};

use crate::GpError;

/// The shared part of the observation noise of returns over a sliding window.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SharedNoise {
    /// `sigma_s^2`, in the squared unit of the targets.
    pub variance: f64,
    /// The returns' discount per step, in (0, 1).
    pub discount: f64,
    /// Rewards per return (the window), at least 1.
    pub window: u32,
}

impl SharedNoise {
    /// Check every value.
    pub fn validate(&self) -> Result<(), GpError> {
        let bad = |name: &str, value: f64, reason| GpError::Hyperparameter {
            name: format!("shared_noise.{name}"),
            value,
            reason,
        };
        if !(self.variance.is_finite() && self.variance > 0.0) {
            return Err(bad(
                "variance",
                self.variance,
                "must be positive and finite",
            ));
        }
        if !(self.discount > 0.0 && self.discount < 1.0) {
            return Err(bad("discount", self.discount, "must be in (0, 1)"));
        }
        if !(1..=10_000).contains(&self.window) {
            return Err(bad(
                "window",
                f64::from(self.window),
                "must be between 1 and 10000 steps",
            ));
        }
        Ok(())
    }

    /// The correlation of two returns' errors `lag` steps apart.
    pub fn correlation(&self, lag: u64) -> f64 {
        let w = u64::from(self.window);
        if lag >= w {
            return 0.0;
        }
        let g = self.discount;
        let remaining = (w - lag) as i32;
        g.powi(lag as i32) * (1.0 - g.powi(2 * remaining)) / (1.0 - g.powi(2 * self.window as i32))
    }

    /// The shared covariance of samples at steps `a` and `b` (0 if either has no time).
    pub fn covariance(&self, a: i64, b: i64) -> f64 {
        if a < 0 || b < 0 {
            return 0.0;
        }
        self.variance * self.correlation(a.abs_diff(b))
    }
}

/// The shared noise of a set of samples: the model and each sample's step.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Shared<'a> {
    pub(crate) noise: &'a SharedNoise,
    pub(crate) times: &'a [i64],
}

impl Shared<'_> {
    /// Call `visit(i, j, rho)` for every pair `i > j` whose errors are
    /// correlated, with their correlation: O(N log N + pairs), the samples
    /// taken in time order, nothing stored per pair (a file whose samples
    /// all share one step has N^2 of them).
    pub(crate) fn for_each_correlated_pair(&self, mut visit: impl FnMut(usize, usize, f64)) {
        let mut order: Vec<usize> = (0..self.times.len())
            .filter(|&i| self.times[i] >= 0)
            .collect();
        order.sort_unstable_by_key(|&i| (self.times[i], i));
        let window = self.noise.window.into();
        for (k, &i) in order.iter().enumerate() {
            for &j in &order[k + 1..] {
                let lag = self.times[j].abs_diff(self.times[i]);
                if lag >= window {
                    break;
                }
                visit(i.max(j), i.min(j), self.noise.correlation(lag));
            }
        }
    }

    /// How much of its variance each sample's error shares (1 with a time, else 0).
    pub(crate) fn diagonal(&self, i: usize) -> f64 {
        if self.times[i] >= 0 {
            1.0
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn noise() -> SharedNoise {
        SharedNoise {
            variance: 0.5,
            discount: 0.7,
            window: 7,
        }
    }

    /// The correlation is that of `e_t = sum_{k<W} g^k u_{t+k}` with independent unit `u`.
    #[test]
    fn the_correlation_is_that_of_overlapping_discounted_sums() {
        let n = noise();
        let (g, w) = (n.discount, n.window as usize);
        let var: f64 = (0..w).map(|k| g.powi(2 * k as i32)).sum();
        for lag in 0..10usize {
            let cov: f64 = (lag..w)
                .map(|k| g.powi(k as i32) * g.powi((k - lag) as i32))
                .sum();
            let expected = cov / var;
            assert!(
                (n.correlation(lag as u64) - expected).abs() < 1e-14,
                "lag {lag}: {} vs {expected}",
                n.correlation(lag as u64)
            );
        }
        assert_eq!(n.correlation(0), 1.0);
        assert_eq!(n.correlation(7), 0.0);
    }

    #[test]
    fn samples_without_a_time_share_nothing() {
        let n = noise();
        assert_eq!(n.covariance(-1, 3), 0.0);
        assert_eq!(n.covariance(3, -1), 0.0);
        assert!((n.covariance(3, 4) - 0.5 * n.correlation(1)).abs() < 1e-15);
        let times = [5, -1, 4, 30, 6];
        let shared = Shared {
            noise: &n,
            times: &times,
        };
        let mut lags = Vec::new();
        shared.for_each_correlated_pair(|i, j, _| lags.push((i, j)));
        lags.sort();
        assert_eq!(lags, vec![(2, 0), (4, 0), (4, 2)]);
        assert_eq!(shared.diagonal(1), 0.0);
        assert_eq!(shared.diagonal(3), 1.0);
    }

    /// The likelihood's gradient, the shared variance's entry included,
    /// against central differences in the log-hyperparameters.
    #[test]
    fn the_likelihood_gradient_matches_finite_differences() {
        use crate::likelihood::{lml_with_gradient, MeanMode};
        use crate::{Kernel, SquaredExponentialArd};
        let n = 40;
        let inputs: Vec<f64> = (0..2 * n)
            .map(|i| ((i * 37 % 23) as f64 / 11.0) - 1.0)
            .collect();
        let targets: Vec<f64> = (0..n).map(|i| (i as f64 * 0.3).sin() - 0.5).collect();
        let times: Vec<i64> = (0..n as i64)
            .map(|i| if i % 9 == 4 { -1 } else { i + i / 10 * 5 })
            .collect();
        let at = |p: &[f64]| {
            let kernel = SquaredExponentialArd::new(1.0, vec![1.0, 1.0]).with_log_params(&p[..3]);
            let noise = SharedNoise {
                variance: p[4].exp(),
                ..noise()
            };
            let shared = Shared {
                noise: &noise,
                times: &times,
            };
            lml_with_gradient(
                &kernel,
                p[3].exp(),
                Some(shared),
                MeanMode::Profiled,
                &inputs,
                &targets,
            )
            .expect("evaluates")
        };
        let p = [
            0.2f64.ln(),
            0.7f64.ln(),
            0.4f64.ln(),
            0.05f64.ln(),
            0.3f64.ln(),
        ];
        let analytic = at(&p);
        assert_eq!(analytic.gradient.len(), 5);
        let h = 1e-5;
        for k in 0..5 {
            let (mut up, mut down) = (p, p);
            up[k] += h;
            down[k] -= h;
            let numeric = (at(&up).value - at(&down).value) / (2.0 * h);
            assert!(
                (analytic.gradient[k] - numeric).abs() < 1e-6 * numeric.abs().max(1.0),
                "parameter {k}: {} vs {numeric}",
                analytic.gradient[k]
            );
        }
    }

    #[test]
    fn refuses_bad_values() {
        for bad in [
            SharedNoise {
                variance: 0.0,
                ..noise()
            },
            SharedNoise {
                discount: 1.0,
                ..noise()
            },
            SharedNoise {
                window: 0,
                ..noise()
            },
        ] {
            assert!(bad.validate().is_err(), "{bad:?}");
        }
        assert!(noise().validate().is_ok());
    }
}
