//! The paper's Fig. 2 metric: how far a learned policy is from the DP's,
//! over a uniform grid of states (the paper's) or weighted by the states a
//! flight visited (what the learner had a chance to learn).

use rayon::prelude::*;

use crate::dp::DpPolicy;

/// Values of `d` on [`policy_error_grid`]: -1.5 m in steps of 0.1 m.
const GRID_D: (f64, f64, usize) = (-1.5, 0.1, 31);
/// Values of `v` on [`policy_error_grid`]: -0.3 m/s in steps of 0.05 m/s.
const GRID_V: (f64, f64, usize) = (-0.3, 0.05, 13);

/// The fixed grid of states on which learned policies are compared with the
/// DP policy (the paper's Fig. 2 metric): `d` from -1.5 to 1.5 m in steps of
/// 0.1 m (31 values), `v` from -0.3 to 0.3 m/s in steps of 0.05 m/s (13 values),
/// 403 states in all, row-major in `d`.
pub fn policy_error_grid() -> Vec<[f64; 2]> {
    let mut states = Vec::with_capacity(GRID_D.2 * GRID_V.2);
    for i in 0..GRID_D.2 {
        for j in 0..GRID_V.2 {
            states.push([
                GRID_D.0 + GRID_D.1 * i as f64,
                GRID_V.0 + GRID_V.1 * j as f64,
            ]);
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
pub fn policy_error_against(reference: &[f64], greedy: impl FnMut(f64, f64) -> f64) -> f64 {
    policy_error_of_actions(reference, &grid_actions(greedy))
}

/// `greedy`'s actions on [`policy_error_grid`], in its order.
pub fn grid_actions(mut greedy: impl FnMut(f64, f64) -> f64) -> Vec<f64> {
    policy_error_grid()
        .iter()
        .map(|[d, v]| greedy(*d, *v))
        .collect()
}

/// [`policy_error_against`] of actions already taken on the grid
/// ([`grid_actions`]).
pub fn policy_error_of_actions(reference: &[f64], actions: &[f64]) -> f64 {
    actions
        .iter()
        .zip(reference)
        .map(|(g, a)| (g - a).powi(2))
        .sum()
}

/// The grid state nearest to `(d, v)`, as an index into
/// [`policy_error_grid`]; `None` beyond half a step outside the grid.
pub fn nearest_grid_state(d_m: f64, v_mps: f64) -> Option<usize> {
    let index = |x: f64, (first, step, count): (f64, f64, usize)| {
        let k = ((x - first) / step).round();
        // NaN fails both comparisons.
        (k >= 0.0 && k < count as f64).then_some(k as usize)
    };
    Some(index(d_m, GRID_D)? * GRID_V.2 + index(v_mps, GRID_V)?)
}

/// How often a flight was at each state of [`policy_error_grid`]: every
/// `(d, v)` of `states` counts at its [`nearest_grid_state`]; states off
/// the grid are not counted.
pub fn visits_on_grid(states: impl IntoIterator<Item = [f64; 2]>) -> Vec<f64> {
    let mut counts = vec![0.0; GRID_D.2 * GRID_V.2];
    for [d, v] in states {
        if let Some(k) = nearest_grid_state(d, v) {
            counts[k] += 1.0;
        }
    }
    counts
}

/// The policy error with each grid state weighted, on the uniform
/// metric's scale: `n * sum(w_i e_i) / sum(w_i)` over the `n` grid states,
/// `e_i` the squared action difference at state `i`. Uniform weights give
/// [`policy_error_of_actions`] back; weights from [`visits_on_grid`] give
/// the error where the flight was, as often as it was there. `None` if no
/// weight is positive.
pub fn weighted_policy_error(reference: &[f64], actions: &[f64], weights: &[f64]) -> Option<f64> {
    let (weighted, total) = actions
        .iter()
        .zip(reference)
        .zip(weights)
        .filter(|(_, w)| **w > 0.0)
        .fold((0.0, 0.0), |(sum, total), ((g, a), w)| {
            (sum + w * (g - a).powi(2), total + w)
        });
    (total > 0.0).then(|| reference.len() as f64 * weighted / total)
}

/// The uniform metric restricted to the grid states with a positive
/// weight (the states a flight visited at all), on the same scale:
/// [`weighted_policy_error`] with every visited state weighted alike.
pub fn visited_policy_error(reference: &[f64], actions: &[f64], visits: &[f64]) -> Option<f64> {
    let visited: Vec<f64> = visits
        .iter()
        .map(|w| f64::from(u8::from(*w > 0.0)))
        .collect();
    weighted_policy_error(reference, actions, &visited)
}

/// The uniform metric restricted to the grid states a flight never visited
/// (zero weight in `visits`), on the same scale: what the paper's metric
/// adds to [`visited_policy_error`]. `None` if every state was visited.
pub fn unvisited_policy_error(reference: &[f64], actions: &[f64], visits: &[f64]) -> Option<f64> {
    let unvisited: Vec<f64> = visits
        .iter()
        .map(|w| f64::from(u8::from(*w <= 0.0)))
        .collect();
    weighted_policy_error(reference, actions, &unvisited)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn states_count_at_their_nearest_grid_state_and_off_the_grid_not_at_all() {
        let grid = policy_error_grid();
        for (k, [d, v]) in grid.iter().enumerate() {
            assert_eq!(nearest_grid_state(*d + 0.04, *v - 0.02), Some(k));
        }
        assert_eq!(nearest_grid_state(1.56, 0.0), None);
        assert_eq!(nearest_grid_state(0.0, -0.33), None);
        assert_eq!(nearest_grid_state(f64::NAN, 0.0), None);
        let counts = visits_on_grid([[0.0, 0.0], [0.01, 0.01], [2.0, 0.0], [-1.5, -0.3]]);
        assert_eq!(counts.iter().sum::<f64>(), 3.0);
        assert_eq!(counts[nearest_grid_state(0.0, 0.0).expect("on")], 2.0);
        assert_eq!(counts[0], 1.0);
    }

    #[test]
    fn weights_rescale_to_the_uniform_sum_and_pick_out_the_visited_states() {
        let n = policy_error_grid().len();
        let reference = vec![0.0; n];
        // Wrong by 0.5 on the first state, by 0.1 everywhere else.
        let mut actions = vec![0.1; n];
        actions[0] = 0.5;
        let uniform = policy_error_of_actions(&reference, &actions);
        let same = weighted_policy_error(&reference, &actions, &vec![2.0; n]).expect("weighted");
        assert!((same - uniform).abs() < 1e-12, "{same} vs {uniform}");
        let mut visits = vec![0.0; n];
        visits[0] = 1.0;
        visits[1] = 3.0;
        let weighted = weighted_policy_error(&reference, &actions, &visits).expect("visited");
        let expected = n as f64 * (0.25 + 3.0 * 0.01) / 4.0;
        assert!(
            (weighted - expected).abs() < 1e-12,
            "{weighted} vs {expected}"
        );
        let visited = visited_policy_error(&reference, &actions, &visits).expect("visited");
        let expected = n as f64 * (0.25 + 0.01) / 2.0;
        assert!(
            (visited - expected).abs() < 1e-12,
            "{visited} vs {expected}"
        );
        assert_eq!(
            weighted_policy_error(&reference, &actions, &vec![0.0; n]),
            None
        );
    }
}
