//! The GP Monte Carlo learner: reproducible, safe on every step, and a saved
//! model gives the same greedy actions.

use blimp_learn::gp_q::{FitMode, GpQ, GpQConfig, ModelFile};
use blimp_learn::mc::{EpsilonSchedule, LearnerState, MonteCarloLearner, QFunction};
use blimp_learn::returns::Return;
use blimp_learn::LearnConfig;
use proptest::prelude::*;

/// A made-up but plausible return surface: worse far from the target, better
/// when the action pushes towards it.
fn synthetic_return(d: f64, v: f64, a: f64) -> f64 {
    -6.0 * d.abs() - 2.0 * (d + 2.0 * v) * a
}

/// Uniform numbers in [0, 1) from a seed (a small LCG: the tests need no
/// statistical quality, only the same numbers every time).
/// The state `(d, v)` after a command of 0.
fn at(d_m: f64, v_mps: f64) -> LearnerState {
    LearnerState {
        d_m,
        v_mps,
        previous_action: 0.0,
    }
}

fn uniform_stream(seed: u64) -> impl FnMut() -> f64 {
    let mut state = seed
        .wrapping_mul(6364136223846793005)
        .wrapping_add(1442695040888963407);
    move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Hand `q` `returns` returns of the synthetic surface at uniformly drawn
/// states within `d_half_m` of the target and `v_half_mps` of rest, and
/// every action.
fn feed(q: &mut GpQ, seed: u64, returns: usize, d_half_m: f64, v_half_mps: f64) {
    feed_at(q, seed, returns, d_half_m, v_half_mps, |i| i as f64);
}

/// [`feed`] with the `i`-th return's state visited at `t_s(i)`.
fn feed_at(
    q: &mut GpQ,
    seed: u64,
    returns: usize,
    d_half_m: f64,
    v_half_mps: f64,
    t_s: impl Fn(usize) -> f64,
) {
    let mut uniform = uniform_stream(seed);
    for i in 0..returns {
        let (d, v, a) = (
            d_half_m * (2.0 * uniform() - 1.0),
            v_half_mps * (2.0 * uniform() - 1.0),
            1.6 * uniform() - 0.8,
        );
        q.update(&Return {
            state: [d, v],
            action: a,
            previous_action: 0.0,
            value: synthetic_return(d, v, a),
            t_s: t_s(i),
            bootstrap: None,
        });
    }
}

fn trained(seed: u64, returns: usize, mode: FitMode) -> GpQ {
    let mut q = GpQ::new(GpQConfig::default(), mode, &LearnConfig::default()).expect("valid");
    feed(&mut q, seed, returns, 2.0, 0.4);
    q.finish_fits();
    q
}

#[test]
fn the_greedy_action_follows_the_learned_surface() {
    let q = trained(1, 300, FitMode::Deterministic);
    assert!(!q.fits().is_empty(), "refits happened");
    // dQ/da = -2 (d + 2 v): push down when above or rising, up when below or sinking.
    assert!(q.greedy(&at(1.0, 0.0), (-0.8, 0.8)) < -0.5);
    assert!(q.greedy(&at(-1.0, 0.0), (-0.8, 0.8)) > 0.5);
    assert!(q.greedy(&at(0.0, -0.2), (-0.8, 0.8)) > 0.5);
    // Inside the allowed interval only.
    let a = q.greedy(&at(1.0, 0.0), (0.1, 0.8));
    assert!((0.1..=0.8).contains(&a));
}

#[test]
fn deterministic_mode_reproduces_and_background_mode_adopts_its_fits() {
    let a = trained(2, 240, FitMode::Deterministic);
    let b = trained(2, 240, FitMode::Deterministic);
    assert_eq!(a.gp().state(), b.gp().state());
    let background = trained(2, 240, FitMode::Background);
    assert!(!background.fits().is_empty());
    assert_eq!(background.gp().len(), a.gp().len());
}

#[test]
fn a_saved_model_reloads_and_gives_the_same_greedy_actions() {
    let q = trained(3, 200, FitMode::Deterministic);
    let dir = std::env::temp_dir().join(format!("blimp-model-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("model.json");
    ModelFile::of(&q, &LearnConfig::default())
        .save(&path)
        .expect("saves");
    let (_, loaded) = ModelFile::load(&path).expect("loads");
    let mut same = 0;
    let mut total = 0;
    for i in 0..31 {
        for j in 0..13 {
            let (d, v) = (-1.5 + 0.1 * f64::from(i), -0.3 + 0.05 * f64::from(j));
            let (x, y) = (
                q.greedy(&at(d, v), (-0.8, 0.8)),
                loaded.greedy(&at(d, v), (-0.8, 0.8)),
            );
            total += 1;
            // Predictions agree to ~1e-12, and so does the refined action
            // (the parabola's vertex moves with them continuously); a
            // greedy action may differ more only where two actions' values
            // tie to that precision.
            if (x - y).abs() < 1e-6 {
                same += 1;
            } else {
                let (qx, qy) = (
                    loaded.value(d, v, 0.0, x).expect("finite"),
                    loaded.value(d, v, 0.0, y).expect("finite"),
                );
                assert!((qx - qy).abs() < 1e-9, "({d}, {v}): {x} vs {y}");
            }
        }
    }
    assert!(same * 100 >= total * 99, "{same} of {total} identical");
    std::fs::write(&path, b"{\"format\": \"something else\"}").expect("write");
    assert!(ModelFile::load(&path).is_err());
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn shared_return_noise_numbers_returns_by_step_and_survives_a_reload() {
    let config = GpQConfig {
        shared_return_noise: true,
        ..GpQConfig::default()
    };
    // The discount and period this test counts windows for: 1 s, 0.7.
    let learn = LearnConfig {
        gamma: 0.7,
        control_period_s: 1.0,
        ..LearnConfig::default()
    };
    let mut q = GpQ::new(config, FitMode::Deterministic, &learn).expect("valid");
    // Two flights: 120 returns one period apart, then 80 more after a pause.
    feed_at(&mut q, 5, 200, 1.0, 0.2, |i| {
        if i < 120 {
            i as f64
        } else {
            500.0 + i as f64
        }
    });
    q.finish_fits();
    let state = q.gp().state();
    let shared = state
        .hyperparameters
        .shared_noise
        .expect("the model shares noise");
    // gamma 0.7, theta 0.1: 8 rewards per return.
    assert_eq!((shared.discount, shared.window), (learn.gamma, 8));
    assert!(shared.variance > 0.0 && shared.variance <= 1e3);
    let steps: Vec<i64> = state.times.clone();
    assert_eq!(steps.len(), q.gp().len());
    let jumps: Vec<i64> = steps.windows(2).map(|w| w[1] - w[0]).collect();
    // One step between returns of a flight (merges may skip one), and more
    // than a window at the pause, so the flights share no noise.
    assert_eq!(jumps.iter().filter(|&&j| j > 8).count(), 1, "{jumps:?}");
    assert!(jumps.iter().all(|&j| j >= 1), "{jumps:?}");
    let dir = std::env::temp_dir().join(format!("blimp-shared-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("dir");
    let path = dir.join("model.json");
    ModelFile::of(&q, &learn).save(&path).expect("saves");
    let (_, loaded) = ModelFile::load(&path).expect("loads");
    assert_eq!(loaded.gp().state().times, steps);
    // Rebuilt by one factorisation, grown row by row before: equal to rounding.
    let (reloaded, live) = (
        loaded.gp().log_marginal_likelihood(),
        q.gp().log_marginal_likelihood(),
    );
    assert!(
        (reloaded - live).abs() < 1e-9 * live.abs(),
        "{reloaded} vs {live}"
    );
    let _ = std::fs::remove_dir_all(&dir);
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(16))]

    /// Over a long run of random states, with random Q-functions, every
    /// chosen action (random or greedy) obeys the paper's safety rule.
    #[test]
    fn every_action_obeys_the_safety_rule(seed in 0u64..1000, steps in 100usize..400) {
        let mut learner = MonteCarloLearner::new(
            GpQ::new(GpQConfig { first_refit_returns: 40, ..GpQConfig::default() }, FitMode::Deterministic, &LearnConfig::default()).expect("valid"),
            LearnConfig::default(),
            EpsilonSchedule { start: 1.0, floor: 0.3, decay_s: 50.0, persistence: 0.0, ..EpsilonSchedule::default() },
            seed,
        ).expect("valid");
        let mut x = seed as f64 * 0.618;
        for t in 0..steps {
            x = (x * 9.73 + 0.31).fract();
            let d = 4.5 * x - 2.2;
            let v = 0.8 * (x * 7.1).fract() - 0.4;
            let decision = learner.step(t as f64, d, v);
            prop_assert!((-0.8..=0.8).contains(&decision.action));
            if d.abs() > 1.5 {
                prop_assert!(d * decision.action < 0.0, "d {} a {} (random: {})", d, decision.action, decision.random);
            }
        }
    }
}

/// Bootstrapped targets converge to the fixed point of `Q = r + gamma^n max Q'`,
/// which one observed reward alone (the target they start from) is far from.
#[test]
fn bootstrapped_targets_reach_the_fixed_point_of_the_observed_transitions() {
    use blimp_learn::returns::Bootstrap;
    // One decision a second, as the returns below are timed. The discount
    // sets the baseline `-|d| sum gamma^i` the GP models the rest under:
    // at 0.7 (-3.16 |d|) it is near this fixed point's -3.57 |d|; with the
    // baselines of 0.7746 and 0.8 (-4.15 and -4.66 |d|) the bootstrapped
    // fit lands 0.31 and 0.53 above the fixed point at d = -0.6 (an open
    // finding on the option, which is off by default; docs/learning.md).
    let learn = LearnConfig {
        bootstrap_s: 1.0,
        control_period_s: 1.0,
        gamma: 0.7,
        ..LearnConfig::default()
    };
    let config = GpQConfig {
        bootstrap_sweeps: 20,
        ..GpQConfig::default()
    };
    let mut q = GpQ::new(config, FitMode::Deterministic, &learn).expect("valid");
    // Whatever the action, the blimp closes 10% of its offset per step and
    // earns -|d|: Q(d) = -|d| / (1 - 0.8 * 0.9) = -3.571 |d|.
    let mut uniform = uniform_stream(7);
    for i in 0..400 {
        let (d, v, a) = (
            2.0 * uniform() - 1.0,
            0.2 * uniform() - 0.1,
            1.6 * uniform() - 0.8,
        );
        q.update(&Return {
            state: [d, v],
            action: a,
            previous_action: 0.0,
            value: -d.abs(),
            t_s: i as f64,
            bootstrap: Some(Bootstrap {
                partial: -d.abs(),
                discount: 0.8,
                successor: [0.9 * d, v],
                successor_previous_action: a,
            }),
        });
    }
    q.finish_fits();
    assert!(q.bootstrapped_samples() > 300);
    for d in [-0.6, 0.5] {
        let value = q.value(d, 0.0, 0.0, 0.0).expect("finite");
        let fixed_point = -3.571 * f64::abs(d);
        assert!(
            (value - fixed_point).abs() < 0.25,
            "Q({d}) = {value}, fixed point {fixed_point}"
        );
    }
}

/// Forgetting: new returns supersede old samples near them (the blimp's
/// behaviour there changed), and only near them: a region with no new
/// experience keeps what it learned.
#[test]
fn new_returns_supersede_old_samples_near_them_and_only_there() {
    let learn = LearnConfig::default();
    // The learner models returns relative to -|d| times this (see `GpQ`).
    let per_m = blimp_learn::gp_q::discount_sum(&learn);
    let fill = |forget_after_s: f64| {
        let config = GpQConfig {
            forget_after_s,
            // No fits: the length-scales the radius is measured in stay put.
            first_refit_returns: 100_000,
            refit_every_returns: 100_000,
            ..GpQConfig::default()
        };
        let mut q = GpQ::new(config, FitMode::Deterministic, &learn).expect("valid");
        let mut uniform = uniform_stream(11);
        let near_target = |t_s: f64, value: f64, q: &mut GpQ, u: &mut dyn FnMut() -> f64| {
            let (d, v, a) = (0.2 * u() - 0.1, 0.04 * u() - 0.02, 0.2 * u() - 0.1);
            q.update(&Return {
                state: [d, v],
                action: a,
                previous_action: 0.0,
                value: value - per_m * d.abs(),
                t_s,
                bootstrap: None,
            });
        };
        for i in 0..40 {
            let t = f64::from(i);
            near_target(t, -1.0, &mut q, &mut uniform);
            // Far away, never revisited.
            let (d, a) = (1.5 + 0.1 * uniform(), 0.2 * uniform() - 0.5);
            q.update(&Return {
                state: [d, 0.0],
                action: a,
                previous_action: 0.0,
                value: -5.0,
                t_s: t,
                bootstrap: None,
            });
        }
        for i in 0..40 {
            near_target(200.0 + f64::from(i), -3.0, &mut q, &mut uniform);
        }
        q
    };
    let baseline = |d: f64| -per_m * f64::abs(d);
    let remembering = fill(0.0);
    let forgetting = fill(100.0);
    assert_eq!(remembering.forgotten(), 0);
    assert!(
        (30..=40).contains(&forgetting.forgotten()),
        "forgot {} of the 40 old samples near the target",
        forgetting.forgotten()
    );
    let near = |q: &GpQ| q.value(0.0, 0.0, 0.0, 0.0).expect("finite") - baseline(0.0);
    assert!(
        (near(&forgetting) + 3.0).abs() < 0.3,
        "{}",
        near(&forgetting)
    );
    assert!(
        near(&remembering) > -2.6,
        "the average of old and new: {}",
        near(&remembering)
    );
    // The far region keeps its value either way.
    let d = 1.55;
    let far = forgetting.value(d, 0.0, 0.0, -0.4).expect("finite");
    let far_kept = remembering.value(d, 0.0, 0.0, -0.4).expect("finite");
    assert!((far - far_kept).abs() < 0.05, "{far} vs {far_kept}");
}

/// Optimism: with a large enough bonus the exploring action goes where the
/// GP has no data, however good the explored actions look; with none it is
/// the greedy action.
#[test]
fn an_optimistic_choice_goes_where_the_data_is_not() {
    let learn = LearnConfig::default();
    let config = GpQConfig {
        first_refit_returns: 100_000,
        refit_every_returns: 100_000,
        ..GpQConfig::default()
    };
    let mut q = GpQ::new(config, FitMode::Deterministic, &learn).expect("valid");
    // Only negative actions tried at this state, and they look good.
    for i in 0..30 {
        let a = -0.8 + 0.02 * f64::from(i);
        q.update(&Return {
            state: [0.0, 0.0],
            action: a,
            previous_action: 0.0,
            value: 2.0,
            t_s: f64::from(i),
            bootstrap: None,
        });
    }
    let allowed = (-0.8, 0.8);
    let greedy = q.greedy(&at(0.0, 0.0), allowed);
    assert!(greedy < 0.0, "greedy stays with the good actions: {greedy}");
    assert_eq!(
        q.optimistic(&at(0.0, 0.0), allowed, 0.0).signum(),
        greedy.signum()
    );
    let bold = q.optimistic(&at(0.0, 0.0), allowed, 10.0);
    assert!(bold > 0.5, "optimism tries the untried side: {bold}");
    // Within the allowed interval only.
    let a = q.optimistic(&at(0.0, 0.0), (-0.8, -0.4), 10.0);
    assert!((-0.8..=-0.4).contains(&a));
}

/// Returns from a band near the target only, as after a few minutes of
/// learning, handed to a Q-function with the given settings.
fn trained_near_the_target(config: GpQConfig, returns: usize) -> GpQ {
    let mut q = GpQ::new(config, FitMode::Deterministic, &LearnConfig::default()).expect("valid");
    feed(&mut q, 11, returns, 0.5, 0.2);
    q
}

#[test]
fn the_trend_changes_no_stored_return_and_carries_the_action_effect_beyond_the_samples() {
    let exact = |trend| GpQConfig {
        trend,
        merge_distance: 0.0,
        ..GpQConfig::default()
    };
    let with = trained_near_the_target(exact(true), 250);
    let without = trained_near_the_target(exact(false), 250);
    let trend = *with.trend().expect("a trend");
    assert!(trend.weights.iter().any(|w| *w != 0.0), "refitted");
    // Not fitted before `trend_after_returns` (100): the refits at 25 and 75
    // returns leave it at zero.
    let early = trained_near_the_target(exact(true), 150);
    assert_eq!(early.trend(), Some(&blimp_learn::gp_q::Trend::zero()));
    assert!(without.trend().is_none());
    // Every stored target is the same return, less the trend.
    let dim = with.gp().dim();
    for (i, (y_with, y_without)) in with
        .gp()
        .targets()
        .iter()
        .zip(without.gp().targets())
        .enumerate()
    {
        let x = &with.gp().inputs()[i * dim..(i + 1) * dim];
        assert!(
            (y_with + trend.value(x) - y_without).abs() < 1e-9,
            "sample {i}"
        );
    }
    // The surface pushes towards the target far from where the samples are
    // (they lie within 0.5 m of it).
    assert!(with.greedy(&at(-1.5, 0.0), (-0.8, 0.8)) > 0.5);
    assert!(with.greedy(&at(1.5, 0.0), (-0.8, 0.8)) < -0.5);
    // Q is the GP, the baseline and the trend together.
    let q_without_trend =
        with.value(-1.5, 0.0, 0.0, 0.8).expect("finite") - trend.value(&[-1.5, 0.0, 0.8]);
    // The default GP's inputs are (d, v, a_prev, a).
    let gp_mean = with
        .gp()
        .predict_mean(&[-1.5, 0.0, 0.0, 0.8])
        .expect("finite");
    assert!(
        (q_without_trend
            - gp_mean
            - (-1.5f64).abs() * -blimp_learn::gp_q::discount_sum(&LearnConfig::default()))
        .abs()
            < 1e-9
    );
}

/// With the previous command as an input, the greedy action follows it
/// where the returns do (here the best action undoes half of the previous
/// command); without it, one action serves every previous command.
#[test]
fn the_greedy_action_follows_the_previous_command_when_it_is_an_input() {
    let learn = LearnConfig::default();
    let train = |previous_action: bool| {
        let config = GpQConfig {
            previous_action,
            trend: false,
            ..GpQConfig::default()
        };
        let mut q = GpQ::new(config, FitMode::Deterministic, &learn).expect("valid");
        let mut uniform = uniform_stream(5);
        for i in 0..300 {
            let (d, v, p, a) = (
                0.4 * uniform() - 0.2,
                0.1 * uniform() - 0.05,
                1.6 * uniform() - 0.8,
                1.6 * uniform() - 0.8,
            );
            q.update(&Return {
                state: [d, v],
                action: a,
                previous_action: p,
                value: -4.0 * (a + 0.5 * p).powi(2),
                t_s: f64::from(i),
                bootstrap: None,
            });
        }
        q.finish_fits();
        q
    };
    let after = |q: &GpQ, p: f64| {
        q.greedy(
            &LearnerState {
                d_m: 0.0,
                v_mps: 0.0,
                previous_action: p,
            },
            (-0.8, 0.8),
        )
    };
    let with = train(true);
    assert!(with.sees_previous_action());
    assert_eq!(with.gp().dim(), 4);
    for p in [-0.6, 0.0, 0.6] {
        let a = after(&with, p);
        assert!((a + 0.5 * p).abs() < 0.1, "after {p}: {a}");
    }
    let without = train(false);
    assert!(!without.sees_previous_action());
    assert_eq!(after(&without, -0.6), after(&without, 0.6));
}

/// Cut at exploration: a learner that explores a tenth of the time completes the
/// returns followed by a random action from its Q-function (re-estimated at
/// every refit) and keeps the others as Monte Carlo returns; without the cut
/// every return is a Monte Carlo one.
#[test]
fn returns_are_cut_at_exploration_only_when_asked_and_only_where_it_happened() {
    let fly = |cut: bool| {
        let learn = LearnConfig {
            cut_returns_at_exploration: cut,
            ..LearnConfig::default()
        };
        let q = GpQ::new(GpQConfig::default(), FitMode::Deterministic, &learn).expect("valid");
        let schedule = EpsilonSchedule {
            start: 0.1,
            floor: 0.1,
            persistence: 0.0,
            ..EpsilonSchedule::default()
        };
        let mut learner = MonteCarloLearner::new(q, learn, schedule, 11).expect("valid");
        // A blimp that closes a tenth of its offset per step and moves with
        // the command: enough for returns, no simulator needed.
        let (mut d, mut v) = (-1.0_f64, 0.0_f64);
        for t in 0..200 {
            let a = learner.step(t as f64, d, v).action;
            v = 0.8 * v + 0.05 * a;
            d = 0.9 * d + v;
        }
        let q = learner.q();
        (q.bootstrapped_samples(), q.samples())
    };
    let (cut, samples) = fly(true);
    // With epsilon 0.1 and 7 successors per return, about half the returns
    // (1 - 0.9^7 = 0.52) have a random successor.
    assert!(
        cut > samples / 4 && cut < 3 * samples / 4,
        "{cut} of {samples}"
    );
    assert_eq!(fly(false).0, 0);
}

/// Refits on a surface that does not change: after the early doubling the
/// interval grows past `refit_every_returns` up to
/// `refit_longest_every_returns` (the refits find nothing new), and the
/// paper's schedule, with the two equal, refits every 100 returns.
#[test]
fn refits_space_out_while_they_find_nothing_new() {
    let config = GpQConfig {
        budget: 300,
        fit_most_samples: 100,
        ..GpQConfig::default()
    };
    let mut q = GpQ::new(
        config.clone(),
        FitMode::Deterministic,
        &LearnConfig::default(),
    )
    .expect("valid");
    feed(&mut q, 4, 4000, 2.0, 0.4);
    let at: Vec<u64> = q.fits().iter().map(|f| f.at_returns).collect();
    let gaps: Vec<u64> = at.windows(2).map(|w| w[1] - w[0]).collect();
    assert_eq!(&gaps[..2], &[50, 100], "{at:?}");
    assert!(gaps.iter().all(|g| *g <= 1600), "{gaps:?}");
    assert!(gaps.iter().any(|g| *g >= 800), "{gaps:?}");
    assert!(at.len() < 15, "{at:?}");
    let paper = GpQConfig {
        refit_longest_every_returns: 100,
        ..config
    };
    let mut q = GpQ::new(paper, FitMode::Deterministic, &LearnConfig::default()).expect("valid");
    feed(&mut q, 4, 1000, 2.0, 0.4);
    let at: Vec<u64> = q.fits().iter().map(|f| f.at_returns).collect();
    assert!(at.windows(2).skip(2).all(|w| w[1] - w[0] == 100), "{at:?}");
}
