//! What `blimp bench` measures: can this computer run the learner at its
//! control rate (2 Hz by default)?
//!
//! For each model size N it builds a GP over synthetic Q-samples in the
//! learner's input space (d, v, a_prev, a), then times what one decision of the
//! learner costs (its GP Q-function with the default settings and a budget
//! of N: the completed return goes in, evicting one sample as at the full
//! budget (by the default rule: the best covered of the 32 least recently
//! updated), then the greedy search scores the
//! candidate actions and refines the best), what the learner's policy of
//! `(d, v)` alone costs per state (its fixed point `a = pi(d, v, a)`, up to 9
//! greedy searches: what policy maps, the policy error and the live view's
//! heatmap pay per cell) and what a warm hyperparameter refit costs.

use std::time::Instant;

use blimp_gp::{
    FitOptions, Gp, Hyperparameters, MeanTuning, SquaredExponentialArd, StoreOptions, Tuning,
};
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::Serialize;

use blimp_core::{COMMAND_MAX, COMMAND_MIN};
use blimp_learn::gp_q::{GpQ, GpQConfig};
use blimp_learn::mc::{EpsilonSchedule, LearnerState, MonteCarloLearner, QFunction};
use blimp_learn::returns::Return;
use blimp_learn::LearnConfig;

use blimp_session::order::percentile;

/// What one model size costs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SizeResult {
    /// Samples in the GP.
    pub n: usize,
    /// Median decision (take in a return, choose the greedy action), milliseconds.
    pub decision_p50_ms: f64,
    /// 99th percentile decision, milliseconds.
    pub decision_p99_ms: f64,
    /// Median cost of adding one sample, milliseconds.
    pub add_sample_ms: f64,
    /// Median of the greedy choice alone (what the flight's decision time
    /// measures: the return goes in after the command is out), milliseconds.
    pub choose_p50_ms: f64,
    /// 99th percentile of the greedy choice alone, milliseconds.
    pub choose_p99_ms: f64,
    /// Median greedy action of `(d, v)` alone (the fixed point over the
    /// previous command), milliseconds.
    pub policy_dv_p50_ms: f64,
    /// 99th percentile of that, milliseconds.
    pub policy_dv_p99_ms: f64,
    /// One warm hyperparameter refit, milliseconds.
    pub refit_ms: f64,
    /// Likelihood evaluations of that refit.
    pub refit_evaluations: u64,
}

/// A sample `(d, v, a_prev, a)` of the default learner's inputs and its return.
fn q_sample(rng: &mut Pcg64) -> ([f64; 4], f64) {
    let d: f64 = rng.gen_range(-2.0..2.3);
    let v: f64 = rng.gen_range(-0.4..0.4);
    let previous: f64 = rng.gen_range(-0.8..0.8);
    let a: f64 = rng.gen_range(-0.8..0.8);
    // A plausible return surface: worse far from the target and when the
    // action pushes further away; magnitudes like 10-step discounted -|d| sums.
    let q = -6.0 * d.abs() - 2.0 * (d + 2.0 * v) * (a + 0.3 * previous)
        + 0.1 * rng.gen_range(-1.0..1.0);
    ([d, v, previous, a], q)
}

fn model(n: usize, seed: u64) -> anyhow::Result<Gp<SquaredExponentialArd>> {
    let mut rng = Pcg64::seed_from_u64(seed);
    let hyper = Hyperparameters {
        kernel: SquaredExponentialArd::new(10.0, vec![0.5, 0.2, 0.5, 0.4]),
        noise_variance: 0.05,
        mean: -6.0,
        shared_noise: None,
    };
    let tuning = Tuning::all_fitted(&hyper.kernel, 1e-3, 1e3, 1e-4, MeanTuning::TargetMean);
    let store = StoreOptions {
        merge_distance: 0.0,
        ..StoreOptions::default()
    };
    let (mut inputs, mut targets) = (Vec::with_capacity(4 * n), Vec::with_capacity(n));
    for _ in 0..n {
        let (x, q) = q_sample(&mut rng);
        inputs.extend_from_slice(&x);
        targets.push(q);
    }
    Ok(Gp::with_samples(hyper, tuning, store, &inputs, &targets)?)
}

impl std::fmt::Display for SizeResult {
    /// The timings at one size, in one line.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "N = {:5}: greedy choice p50 {:6.3} ms, p99 {:6.3} ms; with the return in (evicting one) p50 {:6.3} ms, p99 {:6.3} ms; policy of (d, v) p50 {:6.3} ms, p99 {:6.3} ms; warm refit {:7.1} ms ({} evaluations)",
            self.n,
            self.choose_p50_ms,
            self.choose_p99_ms,
            self.decision_p50_ms,
            self.decision_p99_ms,
            self.policy_dv_p50_ms,
            self.policy_dv_p99_ms,
            self.refit_ms,
            self.refit_evaluations
        )
    }
}

/// The GP sizes of `sizes` (comma-separated sample counts, `--sizes`),
/// checked with `repeats` (`--repeats`) before anything is timed: sizes
/// from 2 to 10,000 (10,000 samples make an 800 MB covariance factor, a
/// third of a small machine's memory; the learner's budget is 2,000), and
/// 10 to 1,000,000 repeats (for a p99 to mean anything).
pub fn sizes_and_repeats(
    sizes: &str,
    repeats: usize,
) -> Result<Vec<usize>, blimp_session::SettingsError> {
    use blimp_session::SettingsError;
    const LARGEST: usize = 10_000;
    let sizes: Vec<usize> = sizes
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<usize>()
                .map_err(|_| SettingsError(format!("--sizes: `{s}` is not a whole number")))
        })
        .collect::<Result<_, _>>()?;
    if let Some(n) = sizes.iter().find(|n| !(2..=LARGEST).contains(*n)) {
        return Err(SettingsError(format!(
            "--sizes: {n} is not between 2 and {LARGEST} samples"
        )));
    }
    if !(10..=1_000_000).contains(&repeats) {
        return Err(SettingsError(format!(
            "--repeats {repeats} must be between 10 (for a p99 to mean anything) and 1000000"
        )));
    }
    Ok(sizes)
}

/// Time `repeats` decisions and one warm refit of a GP with `n` samples.
pub fn measure(n: usize, repeats: usize) -> anyhow::Result<SizeResult> {
    let mut rng = Pcg64::seed_from_u64(7 + n as u64);
    let mut gp = model(n, 1)?;
    // One fit first, so that the refit below is warm as it is in flight.
    gp.fit(&FitOptions::default())?;
    let mut decisions = Vec::with_capacity(repeats);
    let mut adds = Vec::with_capacity(repeats);
    let mut choices = Vec::with_capacity(repeats);
    // The learner's own Q-function over these samples, full at N: every
    // return in evicts one, as in a long flight.
    let learn = LearnConfig::default();
    let config = GpQConfig {
        budget: n,
        ..GpQConfig::default()
    };
    let mut learner_q = GpQ::from_state(gp.state(), config, &learn)?;
    for i in 0..repeats {
        // A learner's second: the return that just completed goes in, then
        // the greedy action of the new state is chosen.
        let (x, y) = q_sample(&mut rng);
        let (state, _) = q_sample(&mut rng);
        let ret = Return {
            state: [x[0], x[1]],
            action: x[3],
            previous_action: x[2],
            value: y,
            t_s: i as f64,
            bootstrap: None,
        };
        let now = LearnerState {
            d_m: state[0],
            v_mps: state[1],
            previous_action: state[2],
        };
        let start = Instant::now();
        learner_q.update(&ret);
        let add_end = Instant::now();
        std::hint::black_box(learner_q.greedy(&now, (COMMAND_MIN, COMMAND_MAX)));
        let end = Instant::now();
        decisions.push((end - start).as_secs_f64() * 1e3);
        adds.push((add_end - start).as_secs_f64() * 1e3);
        choices.push((end - add_end).as_secs_f64() * 1e3);
    }
    // The same Q-function as a frozen learner's policy of (d, v) alone.
    let mut learner = MonteCarloLearner::new(learner_q, learn, EpsilonSchedule::default(), 0)?;
    learner.freeze();
    let policy_dv: Vec<f64> = (0..repeats)
        .map(|_| {
            let (state, _) = q_sample(&mut rng);
            let start = Instant::now();
            std::hint::black_box(learner.greedy(state[0], state[1]));
            start.elapsed().as_secs_f64() * 1e3
        })
        .collect();
    // A warm refit after 2% new samples, as between two rounds of learning.
    for _ in 0..(n / 50).max(1) {
        let (x, y) = q_sample(&mut rng);
        gp.add(&x, y)?;
    }
    let snapshot = gp.snapshot();
    let start = Instant::now();
    let outcome = snapshot.fit(&FitOptions::default());
    let refit_ms = start.elapsed().as_secs_f64() * 1e3;
    Ok(SizeResult {
        n,
        decision_p50_ms: percentile(&decisions, 0.5),
        decision_p99_ms: percentile(&decisions, 0.99),
        add_sample_ms: percentile(&adds, 0.5),
        choose_p50_ms: percentile(&choices, 0.5),
        choose_p99_ms: percentile(&choices, 0.99),
        policy_dv_p50_ms: percentile(&policy_dv, 0.5),
        policy_dv_p99_ms: percentile(&policy_dv, 0.99),
        refit_ms,
        refit_evaluations: outcome.report.evaluations,
    })
}

/// The answer `blimp bench` gives: can this computer run the learner at
/// its control rate? A decision is taken within one sensor tick (the
/// flight loop's step: a decision slower than the tick delays the next
/// command, a deadline miss); hyperparameter refits run in the background
/// between decisions.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Verdict {
    /// The learner's sample budget (`[gp] budget`).
    pub budget: usize,
    /// The measured size the verdict is of: the budget if measured, else
    /// the largest size measured.
    pub at_samples: usize,
    /// Seconds between the learner's decisions while it learns.
    pub control_period_s: f64,
    /// The sensor tick a decision must fit in, seconds.
    pub tick_s: f64,
    /// 99th percentile decision at `at_samples`, milliseconds.
    pub decision_p99_ms: f64,
    /// That, as a share of the tick.
    pub share_of_tick: f64,
    /// A warm refit at `at_samples`, seconds.
    pub refit_s: f64,
    /// Whether decisions fit in the tick with room to spare (p99 under half of it).
    pub keeps_up: bool,
}

impl Verdict {
    /// The verdict on `results` for the learner and blimp of `config`.
    pub fn of(results: &[SizeResult], config: &blimp_session::Config) -> Option<Verdict> {
        let budget = config.gp.budget;
        let at = results
            .iter()
            .find(|r| r.n == budget)
            .or_else(|| results.iter().max_by_key(|r| r.n))?;
        let tick_s = 1.0 / config.sim.sensor.rate_hz;
        let share = at.decision_p99_ms / 1e3 / tick_s;
        Some(Verdict {
            budget,
            at_samples: at.n,
            control_period_s: config.learn.control_period_s,
            tick_s,
            decision_p99_ms: at.decision_p99_ms,
            share_of_tick: share,
            refit_s: at.refit_ms / 1e3,
            keeps_up: share < 0.5,
        })
    }
}

impl std::fmt::Display for Verdict {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let size = if self.at_samples == self.budget {
            format!("at the learner's budget of {} samples", self.budget)
        } else {
            format!(
                "at {} samples (the budget, {}, was not measured)",
                self.at_samples, self.budget
            )
        };
        write!(
            f,
            "{size} a decision takes p99 {:.2} ms, {:.1}% of the {:.0} ms sensor tick it must fit in, and a refit {:.2} s in the background: {}",
            self.decision_p99_ms,
            100.0 * self.share_of_tick,
            self.tick_s * 1e3,
            self.refit_s,
            if self.keeps_up {
                format!(
                    "this computer runs the learner at its control rate ({} Hz)",
                    1.0 / self.control_period_s
                )
            } else {
                "this computer is too slow for the learner at this budget: lower [gp] budget".to_string()
            }
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn at(n: usize, decision_p99_ms: f64) -> SizeResult {
        SizeResult {
            n,
            decision_p50_ms: decision_p99_ms / 2.0,
            decision_p99_ms,
            add_sample_ms: 0.1,
            choose_p50_ms: 0.1,
            choose_p99_ms: 0.2,
            policy_dv_p50_ms: 0.1,
            policy_dv_p99_ms: 0.2,
            refit_ms: 900.0,
            refit_evaluations: 40,
        }
    }

    #[test]
    fn the_verdict_is_of_the_budget_against_the_sensor_tick() {
        let config = blimp_session::Config::default();
        let budget = config.gp.budget;
        let fast =
            Verdict::of(&[at(budget / 2, 0.5), at(budget, 2.0)], &config).expect("a verdict");
        assert_eq!((fast.budget, fast.at_samples), (budget, budget));
        assert!(fast.keeps_up, "{fast}");
        assert!(
            (fast.share_of_tick - 0.02).abs() < 1e-12,
            "2 ms of a 100 ms tick"
        );
        assert!(
            fast.to_string()
                .contains("runs the learner at its control rate (2 Hz)"),
            "{fast}"
        );
        let slow = Verdict::of(&[at(budget / 2, 80.0)], &config).expect("a verdict");
        assert_eq!(slow.at_samples, budget / 2, "the largest measured");
        assert!(
            !slow.keeps_up && slow.to_string().contains("too slow"),
            "{slow}"
        );
        assert!(slow.to_string().contains("was not measured"), "{slow}");
        assert!(Verdict::of(&[], &config).is_none());
    }
}
