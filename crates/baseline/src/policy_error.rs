//! The paper's Fig. 2 metric: how far a learned policy is from the DP's.

use rayon::prelude::*;

use crate::dp::DpPolicy;

/// The fixed grid of states on which learned policies are compared with the
/// DP policy (the paper's Fig. 2 metric): `d` from -1.5 to 1.5 m in steps of
/// 0.1 m (31 values), `v` from -0.3 to 0.3 m/s in steps of 0.05 m/s (13 values),
/// 403 states in all, row-major in `d`.
pub fn policy_error_grid() -> Vec<[f64; 2]> {
    let mut states = Vec::with_capacity(31 * 13);
    for i in 0..31 {
        for j in 0..13 {
            states.push([-1.5 + 0.1 * i as f64, -0.3 + 0.05 * j as f64]);
        }
    }
    states
}

/// The paper's Fig. 2 metric: the sum over [`policy_error_grid`] of the
/// squared difference between `greedy(d, v)` and the DP's `(d, v)` policy.
pub fn policy_error(dp: &DpPolicy, greedy: impl FnMut(f64, f64) -> f64) -> f64 {
    policy_error_against(&dp_reference(dp), greedy)
}

/// The DP's `(d, v)` actions on [`policy_error_grid`], to compute once and
/// compare many times with [`policy_error_against`].
pub fn dp_reference(dp: &DpPolicy) -> Vec<f64> {
    policy_error_grid()
        .par_iter()
        .map(|[d, v]| dp.action_dv(*d, *v))
        .collect()
}

/// [`policy_error`] against precomputed DP actions.
pub fn policy_error_against(reference: &[f64], mut greedy: impl FnMut(f64, f64) -> f64) -> f64 {
    policy_error_grid()
        .iter()
        .zip(reference)
        .map(|([d, v], a)| (greedy(*d, *v) - a).powi(2))
        .sum()
}
