//! Scoring a controller over seeds, and tuning PD^2-T_2's gains by Nelder-Mead.
//!
//! The paper's PD^2-T_2 was "optimized in simulation" (Sec. VI-C); here the
//! optimiser is argmin's Nelder-Mead over the six gains, minimising the mean
//! RMS height error of step responses from several start heights with the
//! default gusts, plus one metre per collision.

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use blimp_control::{Pd2T2, Pd2T2Gains};
use blimp_core::Controller;
use blimp_estimate::KalmanFilter;
use blimp_sim::SimEnv;
use serde::{Deserialize, Serialize};

use blimp_flight::metrics::{HoldMetrics, HoldSummary, ScoredFlight};
use blimp_flight::{fly, Fanout, FlightObserver, FlightPlan};

use crate::config::Config;
use crate::controllers::thrust_model;
use crate::SessionError;

/// Fly `controller` once on the configured simulator (from its configured
/// start height) for `seconds` with `seed`, scoring it; `observers` watch too.
pub fn fly_scored(
    config: &Config,
    controller: &mut dyn Controller,
    seconds: f64,
    seed: u64,
    observers: &mut [&mut dyn FlightObserver],
) -> Result<HoldSummary, SessionError> {
    let mut env = SimEnv::new(config.sim.clone())?;
    let mut filter = KalmanFilter::new(config.filter.clone())?;
    let mut metrics = HoldMetrics::default();
    let plan = FlightPlan {
        seconds,
        seed,
        target_m: config.flight.target_m,
    };
    fly(
        &mut env,
        &mut filter,
        controller,
        &plan,
        &mut [&mut metrics, &mut Fanout(observers)],
    )?;
    Ok(metrics.summary())
}

/// Fly `controller` once per (seed, start) for `seconds` and score each flight.
pub fn score(
    config: &Config,
    controller: &mut dyn Controller,
    seconds: f64,
    seeds: &[u64],
    starts_m: &[f64],
) -> Result<Vec<ScoredFlight>, SessionError> {
    let mut flights = Vec::with_capacity(seeds.len() * starts_m.len());
    for &start_m in starts_m {
        let mut at_start = config.clone();
        at_start.sim.start_height_m = start_m;
        for &seed in seeds {
            let summary = fly_scored(&at_start, controller, seconds, seed, &mut [])?;
            flights.push(ScoredFlight {
                seed,
                start_m,
                summary,
            });
        }
    }
    Ok(flights)
}

/// What a tuning run found.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TuningResult {
    /// The best gains.
    pub gains: Pd2T2Gains,
    /// Their cost (mean RMS error in metres plus 1 per collision).
    pub cost: f64,
    /// The cost of the starting gains.
    pub initial_cost: f64,
    /// Nelder-Mead iterations.
    pub iterations: u64,
}

impl TuningResult {
    /// The result as the `[pd2t2]` section of a config file, under a comment
    /// with its cost.
    pub fn pd2t2_section(&self) -> String {
        let g = &self.gains;
        format!(
            "# cost {:.4} (from {:.4}) after {} iterations\n[pd2t2]\nkp_n_per_m = {}\nkd_n_s_per_m = {}\nkdd_n_s2_per_m = {}\nt1_s = {}\nt2_s = {}\nfeedforward_n = {}\n",
            self.cost,
            self.initial_cost,
            self.iterations,
            g.kp_n_per_m,
            g.kd_n_s_per_m,
            g.kdd_n_s2_per_m,
            g.t1_s,
            g.t2_s,
            g.feedforward_n
        )
    }
}

/// The tuning scenario: start heights and seeds (kept apart from `blimp eval`'s seeds 0..).
pub const TUNING_STARTS_M: [f64; 3] = [0.5, 1.2, 3.2];
/// Seeds of the tuning flights.
pub const TUNING_SEEDS: [u64; 4] = [1000, 1001, 1002, 1003];
/// Length of each tuning flight, seconds.
pub const TUNING_SECONDS: f64 = 120.0;
/// Most Nelder-Mead iterations of a tuning, `blimp baseline tune-pd2t2`'s
/// default (the restarts stop earlier once a restart no longer helps); the
/// variant-blimp experiment re-tunes with it.
pub const TUNING_ITERATIONS: u64 = 150;

/// Shortest delay the tuning allows, seconds: the sensor period, below which
/// a delay element at the sensor rate does nothing (and the law would stop
/// being a PD^2-T_2).
const MIN_DELAY_S: f64 = 0.1;

/// Gains from the optimiser's vector. The optimiser is unconstrained; the
/// physical constraints are applied here: the gains of the error and its
/// derivatives act in the stabilising direction (>= 0), the delays are at
/// least [`MIN_DELAY_S`].
fn gains_from(p: &[f64]) -> Pd2T2Gains {
    Pd2T2Gains {
        kp_n_per_m: p[0].abs(),
        kd_n_s_per_m: p[1].abs(),
        kdd_n_s2_per_m: p[2].abs(),
        t1_s: MIN_DELAY_S + p[3].abs(),
        t2_s: MIN_DELAY_S + p[4].abs(),
        feedforward_n: p[5],
    }
}

fn vector_from(g: &Pd2T2Gains) -> Vec<f64> {
    vec![
        g.kp_n_per_m,
        g.kd_n_s_per_m,
        g.kdd_n_s2_per_m,
        (g.t1_s - MIN_DELAY_S).max(0.0),
        (g.t2_s - MIN_DELAY_S).max(0.0),
        g.feedforward_n,
    ]
}

struct Problem<'a> {
    config: &'a Config,
}

/// The tuning cost of a set of gains.
pub fn tuning_cost(config: &Config, gains: Pd2T2Gains) -> Result<f64, SessionError> {
    let mut controller = Pd2T2::new(gains, thrust_model(config), 1.0 / config.sim.sensor.rate_hz);
    let flights = score(
        config,
        &mut controller,
        TUNING_SECONDS,
        &TUNING_SEEDS,
        &TUNING_STARTS_M,
    )?;
    let n = flights.len() as f64;
    Ok(flights
        .iter()
        .map(|f| f.summary.rms_error_m + f64::from(f.summary.collisions))
        .sum::<f64>()
        / n)
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, p: &Self::Param) -> Result<f64, argmin::core::Error> {
        tuning_cost(self.config, gains_from(p)).map_err(argmin::core::Error::new)
    }
}

/// Tune the gains by Nelder-Mead from `initial`, for at most `max_iterations` in all.
pub fn tune_pd2t2(
    config: &Config,
    initial: Pd2T2Gains,
    max_iterations: u64,
) -> Result<TuningResult, SessionError> {
    let x0 = vector_from(&initial);
    let initial_cost = tuning_cost(config, gains_from(&x0))?;
    // Nelder-Mead from a simplex around the start (each gain 40% larger, or
    // +0.05 where it is zero), restarted around its best point until a restart
    // no longer helps (at most 4 rounds): a collapsed simplex is the usual way
    // Nelder-Mead stalls.
    let mut best = x0;
    let mut cost = initial_cost;
    let mut iterations = 0;
    for _ in 0..4 {
        let mut simplex = vec![best.clone()];
        for i in 0..best.len() {
            let mut v = best.clone();
            v[i] = if v[i] == 0.0 { 0.05 } else { v[i] * 1.4 };
            simplex.push(v);
        }
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-6)
            .map_err(|e| SessionError::Tuning(e.into()))?;
        let result = Executor::new(Problem { config }, solver)
            .configure(|state| state.max_iters(iterations_per_round(max_iterations, iterations)))
            .run()
            .map_err(|e| SessionError::Tuning(e.into()))?;
        let state = result.state();
        iterations += state.get_iter();
        let round_cost = state.get_best_cost();
        let improved = round_cost < cost - 1e-6;
        if round_cost < cost {
            if let Some(p) = state.get_best_param() {
                best = p.clone();
                cost = round_cost;
            }
        }
        if !improved || iterations >= max_iterations {
            break;
        }
    }
    Ok(TuningResult {
        gains: gains_from(&best),
        cost,
        initial_cost,
        iterations,
    })
}

fn iterations_per_round(max_iterations: u64, used: u64) -> u64 {
    max_iterations.saturating_sub(used).max(1)
}
