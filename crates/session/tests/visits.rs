//! A learner looked at on the way through a learning flight is the learner
//! a flight of that length ends with: `experiment lifelong` holds frozen
//! copies of one flight at 120 s, 300 s, ... and calls them the holds after
//! that much learning. Here with a small budget, so that the store is full
//! and evicting before the first visit.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use blimp_learn::gp_q::FitMode;
use blimp_learn::mc::{MonteCarloLearner, QFunction};
use blimp_session::config::Config;
use blimp_session::{learn_online, learn_online_visited, Schedule, Visits};

fn schedule(seconds: f64) -> Schedule<'static> {
    Schedule {
        seconds,
        seed: 5,
        checkpoints: &[],
        keep_truth: false,
    }
}

/// The greedy policy on a grid of states, and the store's size.
fn policy_of<Q: QFunction>(learner: &MonteCarloLearner<Q>) -> (Vec<f64>, usize) {
    let mut actions = Vec::new();
    for i in 0..9 {
        for j in 0..5 {
            let (d, v) = (-1.0 + 0.25 * f64::from(i), -0.2 + 0.1 * f64::from(j));
            actions.push(learner.greedy(d, v));
        }
    }
    (actions, learner.q().samples())
}

#[test]
fn a_visited_learner_is_the_learner_of_a_flight_that_long() {
    let mut config = Config::default();
    config.gp.budget = 60;
    let times = [40.0, 90.0];
    let mut seen = Vec::new();
    let mut visit = |t_s: f64, learner: &MonteCarloLearner<_>| {
        seen.push((t_s, policy_of(learner)));
        Ok(())
    };
    let long = learn_online_visited(
        &config,
        config
            .learner(5, FitMode::Deterministic)
            .expect("a learner"),
        &[],
        schedule(120.0),
        &mut [],
        Arc::new(AtomicBool::new(false)),
        Some(Visits {
            times_s: &times,
            visit: &mut visit,
        }),
    )
    .expect("the long flight");
    assert_eq!(long.learner.q().samples(), 60, "the store is full");
    assert_eq!(seen.len(), 2);
    for (t_s, policy) in seen {
        let short = learn_online(
            &config,
            config
                .learner(5, FitMode::Deterministic)
                .expect("a learner"),
            &[],
            schedule(t_s),
            &mut [],
        )
        .expect("the short flight");
        assert_eq!(policy, policy_of(&short.learner), "after {t_s} s");
    }
}
