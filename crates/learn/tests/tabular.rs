//! Tabular Monte Carlo on a tiny problem whose answer is known exactly.
//!
//! The toy: `d` lives on a 0.25 m lattice; an action `a` moves it by
//! `0.25 * round(a / 0.4)` (so -0.8, -0.4, 0, 0.4, 0.8 move by -0.5 ... 0.5).
//! Exploring with epsilon = 1, the learner's table must converge to
//! `Q^pi(d, a)` of the uniform random policy (with the safety rule), which is
//! computed here exactly by propagating the state distribution for the p
//! steps of an episode.

use blimp_learn::mc::{EpsilonSchedule, MonteCarloLearner};
use blimp_learn::returns::horizon;
use blimp_learn::tabular::{TabularConfig, TabularQ};
use blimp_learn::LearnConfig;

const LIMIT: i32 = 8; // d in [-2, 2] as multiples of 0.25

fn step(k: i32, a: f64) -> i32 {
    (k + (a / 0.4).round() as i32).clamp(-LIMIT, LIMIT)
}

/// Distribution of the lattice move under a uniform random action at lattice point k.
fn random_moves(k: i32) -> Vec<(i32, f64)> {
    let d = f64::from(k) * 0.25;
    if d > 1.5 {
        vec![(0, 0.25), (-1, 0.5), (-2, 0.25)]
    } else if d < -1.5 {
        vec![(0, 0.25), (1, 0.5), (2, 0.25)]
    } else {
        vec![(-2, 0.125), (-1, 0.25), (0, 0.25), (1, 0.25), (2, 0.125)]
    }
}

fn exact_q(k: i32, a: f64, gamma: f64, p: usize) -> f64 {
    let mut distribution = vec![0.0; (2 * LIMIT + 1) as usize];
    distribution[(step(k, a) + LIMIT) as usize] = 1.0;
    let mut q = -(f64::from(k) * 0.25).abs();
    let mut discount = gamma;
    for _ in 1..=p {
        q += discount
            * distribution
                .iter()
                .enumerate()
                .map(|(i, w)| -w * (f64::from(i as i32 - LIMIT) * 0.25).abs())
                .sum::<f64>();
        let mut next = vec![0.0; distribution.len()];
        for (i, w) in distribution.iter().enumerate() {
            let here = i as i32 - LIMIT;
            for (m, pm) in random_moves(here) {
                next[((here + m).clamp(-LIMIT, LIMIT) + LIMIT) as usize] += w * pm;
            }
        }
        distribution = next;
        discount *= gamma;
    }
    q
}

#[test]
fn tabular_monte_carlo_converges_to_the_exact_q_of_its_policy() {
    // The paper's safety rule (no look-ahead, any inward command), which the
    // exact answer below assumes.
    let config = LearnConfig {
        safety_lookahead_s: 0.0,
        safety_min_command: 0.0,
        ..LearnConfig::default()
    };
    let table = TabularQ::new(TabularConfig {
        d_min_m: -2.125,
        d_max_m: 2.125,
        d_cells: 17,
        v_min_mps: -1.0,
        v_max_mps: 1.0,
        v_cells: 1,
        actions: 5,
    });
    let explore = EpsilonSchedule {
        start: 1.0,
        floor: 1.0,
        decay_s: 1.0,
        persistence: 0.0,
        ..EpsilonSchedule::default()
    };
    let mut learner = MonteCarloLearner::new(table, config.clone(), explore, 3).expect("valid");
    let mut k = 0;
    for t in 0..200_000 {
        let d = f64::from(k) * 0.25;
        let decision = learner.step(f64::from(t), d, 0.0);
        k = step(k, decision.action);
    }
    let p = horizon(config.gamma, config.theta);
    let mut checked = 0;
    for k in -6..=6 {
        for a in [-0.8, -0.4, 0.0, 0.4, 0.8] {
            let d = f64::from(k) * 0.25;
            if d.abs() > 1.5 {
                continue;
            }
            let learned = learner.q().value(d, 0.0, a).expect("visited");
            let exact = exact_q(k, a, config.gamma, p);
            assert!(
                (learned - exact).abs() < 0.1,
                "Q({d}, {a}): learned {learned:.3}, exact {exact:.3}"
            );
            checked += 1;
        }
    }
    assert_eq!(checked, 65);
    // And its greedy policy points home.
    learner.freeze();
    assert!(learner.step(0.0, 1.0, 0.0).action < 0.0);
    assert!(learner.step(0.0, -1.0, 0.0).action > 0.0);
}
