//! The maximum-likelihood fit, its uncertainties, and the validation.
//!
//! The optimiser is argmin's Nelder-Mead (as PD^2-T_2's tuning uses) on the
//! parameters' unbounded coordinates ([`crate::params`]), restarted around
//! its best point until a restart no longer helps. The spikes are decided
//! once at the start and again at the optimum (the likelihood of a fixed
//! set of readings is smooth in the parameters; one that gates as it goes
//! is not). The delay is chosen from a grid of reading periods.
//!
//! Uncertainties are the Cramér-Rao bound: the inverse of the Hessian of
//! the negative log-likelihood at the optimum (central differences), carried
//! to each parameter through its map. Directions of the Hessian with no
//! curvature are what the flight could not tell apart.

use argmin::core::{CostFunction, Executor, State};
use argmin::solver::neldermead::NelderMead;
use blimp_sim::SimConfig;
use faer::Mat;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::filter::{FilterRun, Gate, Model, GATE_MIN_M};
use crate::flight::Flight;
use crate::params::{Params, FITTED};

/// Why a fit could not be made.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FitError {
    /// The optimiser failed.
    #[error("the optimiser failed: {0}")]
    Optimiser(String),
    /// No flight has a usable reading after lift-off.
    #[error("no flight has a reading after lift-off to fit")]
    NoData,
}

/// How hard the fit tries.
#[derive(Debug, Clone)]
pub struct FitOptions {
    /// Nelder-Mead iterations at most, over all restarts, per delay.
    pub max_iterations: u64,
    /// Delays to try, seconds.
    pub delays_s: Vec<f64>,
}

impl Default for FitOptions {
    fn default() -> Self {
        FitOptions {
            // Enough for 11 coordinates to converge from the default blimp
            // to any variant in presets/blimps (measured: 1,500-2,500).
            max_iterations: 4000,
            // 0 to 0.3 s in half reading periods: a link adds one or two
            // periods, and a delay trades against the motor lag, so the
            // grid is finer than the readings.
            delays_s: vec![0.0, 0.05, 0.1, 0.15, 0.2, 0.3],
        }
    }
}

/// One parameter's estimate.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Estimate {
    /// Its configuration key.
    pub key: String,
    /// Unit.
    pub unit: String,
    /// The estimate.
    pub value: f64,
    /// Its standard deviation (Cramér-Rao), `None` where the flight does not
    /// determine it (no curvature of the likelihood in its direction).
    pub std: Option<f64>,
    /// The other parameter it is most correlated with, and the correlation.
    pub most_correlated: Option<(String, f64)>,
}

impl Estimate {
    /// Standard deviation over the magnitude of the value.
    pub fn relative_std(&self) -> Option<f64> {
        self.std.map(|s| s / self.value.abs().max(1e-300))
    }
}

/// The fit's result.
#[derive(Debug, Clone)]
pub struct Identified {
    /// The parameters at the optimum.
    pub params: Params,
    /// Each fitted parameter with its uncertainty, in [`FITTED`]'s order.
    pub estimates: Vec<Estimate>,
    /// The negative log-likelihood at the optimum, per used reading.
    pub nll_per_reading: f64,
    /// Readings the likelihood is of.
    pub used: usize,
    /// Readings left out as spikes.
    pub gated: usize,
    /// Readings without an echo.
    pub missing: usize,
    /// Readings the flight's filter refused (stuck, invalid, implausible).
    pub refused: usize,
    /// Nelder-Mead iterations over every delay and restart.
    pub iterations: u64,
    /// The fit at each delay tried, the chosen one among them.
    pub by_delay: Vec<DelayFit>,
    /// Whether a lift drift passed the likelihood-ratio test and was fitted
    /// (else it is 0, and has no uncertainty).
    pub drift_fitted: bool,
    /// The share of the echoes the flights' filters let through taken for
    /// false ones: those the gate left out, and in proportion those inside it.
    pub spike_probability: f64,
}

/// The best fit at one delay of the grid: what separates a delay from a
/// motor lag. At 10 Hz readings a short lag and a delay with a shorter lag
/// predict alike, so several delays fit within the likelihood-ratio test
/// of each other, each with its own lag; their sum is what such flights
/// determine ([`Identified::response_time_s`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DelayFit {
    /// The delay, s.
    pub delay_s: f64,
    /// The negative log-likelihood per used reading.
    pub nll_per_reading: f64,
    /// The motor lag fitted with it, s.
    pub lag_s: f64,
    /// Whether its likelihood is within [`ADDED_PARAMETER_NLL`] of the
    /// chosen delay's: the flights cannot tell the two apart.
    pub consistent: bool,
}

impl Identified {
    /// The delay plus the motor lag, over the delays the flights cannot
    /// tell apart ([`DelayFit::consistent`]): (least, chosen, greatest), s.
    /// The mean time from a command to its thrust, which a flight pins
    /// down even where it cannot split it into a delay and a lag.
    pub fn response_time_s(&self) -> (f64, f64, f64) {
        let chosen = self.params.delay_s + self.params.lag_s;
        self.by_delay
            .iter()
            .filter(|d| d.consistent)
            .map(|d| d.delay_s + d.lag_s)
            .fold((chosen, chosen, chosen), |(lo, c, hi), t| {
                (lo.min(t), c, hi.max(t))
            })
    }
}

/// The fit's objective: the filters' negative log-likelihood over all
/// flights, as a function of the `free` coordinates (the others stay at
/// `start`'s).
struct Likelihood<'a> {
    flights: &'a [Flight],
    spikes: &'a Spikes,
    base: &'a SimConfig,
    start: Params,
    free: &'a [usize],
}

/// What the gate found over the flights: the readings it left out (per
/// flight, sorted) and the share of false echoes that makes, those inside
/// it counted ([`Model::with_spikes`]). Decided together, used together.
#[derive(Debug)]
struct Spikes {
    gated: Vec<Vec<usize>>,
    share: f64,
}

impl Likelihood<'_> {
    fn params(&self, y: &[f64]) -> Params {
        let mut x = self.start.to_x();
        for (&i, yi) in self.free.iter().zip(y) {
            x[i] = *yi;
        }
        self.start.with_x(&x)
    }

    fn free_x(&self, params: &Params) -> Vec<f64> {
        let x = params.to_x();
        self.free.iter().map(|&i| x[i]).collect()
    }

    fn run(&self, y: &[f64]) -> Vec<FilterRun> {
        let model = Model::new(&self.params(y), self.base).with_spikes(self.spikes.share);
        // One filter per flight, in parallel: they are independent, and a
        // fit runs thousands of them.
        self.flights
            .par_iter()
            .zip(&self.spikes.gated)
            .map(|(flight, gated)| model.filter(flight, Gate::Fixed(gated), false))
            .collect()
    }

    fn nll(&self, y: &[f64]) -> f64 {
        let total: f64 = self.run(y).iter().map(|r| r.nll).sum();
        // A diverging integration (a model far out) is a very bad point, not an error.
        if total.is_finite() {
            total
        } else {
            f64::MAX / 4.0
        }
    }
}

impl CostFunction for Likelihood<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, y: &Self::Param) -> Result<f64, argmin::core::Error> {
        Ok(self.nll(y))
    }
}

/// Nelder-Mead from `from`, restarted with smaller simplices until a round
/// no longer helps: the best parameters, their cost and the iterations used.
fn minimise(
    problem: &Likelihood<'_>,
    from: &Params,
    max_iterations: u64,
) -> Result<(Params, f64, u64), FitError> {
    let mut best = problem.free_x(from);
    let mut cost = problem.nll(&best);
    let mut used = 0;
    // A first simplex of 0.5 in every coordinate (65% in the log ones),
    // then smaller ones around the best point.
    for step in [0.5, 0.2, 0.1, 0.05] {
        let mut simplex = vec![best.clone()];
        for i in 0..best.len() {
            let mut v = best.clone();
            v[i] += step;
            simplex.push(v);
        }
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-7)
            .map_err(|e| FitError::Optimiser(e.to_string()))?;
        let round_problem = Likelihood { ..*problem };
        let result = Executor::new(round_problem, solver)
            .configure(|state| state.max_iters(max_iterations.saturating_sub(used).max(1)))
            .run()
            .map_err(|e| FitError::Optimiser(e.to_string()))?;
        let state = result.state();
        used += state.get_iter();
        let round = state.get_best_cost();
        let improved = round < cost - 1e-3;
        if round < cost {
            if let Some(p) = state.get_best_param() {
                best = p.clone();
                cost = round;
            }
        }
        if !improved && step < 0.5 || used >= max_iterations {
            break;
        }
    }
    Ok((problem.params(&best), cost, used))
}

/// How much a parameter beyond the basic model (a lift drift, a delay)
/// must lower the negative log-likelihood to be kept: the likelihood-ratio
/// test for one added parameter, at a 5% chance of a false find over the
/// whole family of tests a fit makes (the drift and five delays:
/// Bonferroni, 5% / 6 each), half the 99.17% point of chi-square with one
/// degree of freedom (6.96 / 2). Without it a fit "finds" a drift or a
/// delay in the noise, and the trim or the lag it trades against gets
/// worse; at 5% per test, one fit in four would.
pub const ADDED_PARAMETER_NLL: f64 = 3.48;

/// Index of the lift drift among the [`FITTED`] coordinates.
const DRIFT: usize = 1;

/// Fit the model to `flights`, starting from `start` (the base
/// configuration's parameters, usually), with the geometry of `base`.
///
/// The basic model has no lift drift and no delay; each is added (the
/// drift fitted, the delay from [`FitOptions::delays_s`]) only when it
/// passes the likelihood-ratio test of [`ADDED_PARAMETER_NLL`].
pub fn fit(
    flights: &[Flight],
    base: &SimConfig,
    start: Params,
    options: &FitOptions,
) -> Result<Identified, FitError> {
    // The readings the gate leaves out, and the share of false echoes that
    // makes: those it found, over the share of the sensor's span outside the
    // gate (a uniform false echo lands inside it too).
    let detect = |params: &Params, share: f64| -> Spikes {
        let model = Model::new(params, base).with_spikes(share);
        let runs: Vec<FilterRun> = flights
            .par_iter()
            .map(|f| model.filter(f, Gate::Detect, false))
            .collect();
        let gated: usize = runs.iter().map(|r| r.gated.len()).sum();
        let echoes = gated + runs.iter().map(|r| r.used).sum::<usize>();
        let outside = (1.0 - 2.0 * GATE_MIN_M / model.false_echo_span_m()).max(0.5);
        Spikes {
            gated: runs.into_iter().map(|r| r.gated).collect(),
            share: gated as f64 / echoes.max(1) as f64 / outside,
        }
    };
    let mut spikes = detect(&start, 0.0);
    let all: Vec<usize> = (0..FITTED.len()).collect();
    let without_drift: Vec<usize> = all.iter().copied().filter(|&i| i != DRIFT).collect();
    let mut iterations = 0;
    let mut solve =
        |spikes: &Spikes, from: Params, free: &[usize]| -> Result<(Params, f64), FitError> {
            let problem = Likelihood {
                flights,
                spikes,
                base,
                start: from,
                free,
            };
            let (params, cost, used) = minimise(&problem, &from, options.max_iterations)?;
            iterations += used;
            Ok((params, cost))
        };
    let basic = Params {
        lift_drift_n_per_s: 0.0,
        delay_s: 0.0,
        ..start
    };
    let (mut best, mut best_cost) = solve(&spikes, basic, &without_drift)?;
    // The spikes decided by the base model leave out good readings of a
    // blimp far from it (its fast transients, where the lag and the delay
    // show): decided again by the basic fit, before anything is chosen by
    // likelihood on them.
    let again = detect(&best, spikes.share);
    if again.gated != spikes.gated {
        spikes = again;
        (best, best_cost) = solve(&spikes, best, &without_drift)?;
    }
    if !best_cost.is_finite() || best_cost >= f64::MAX / 8.0 {
        return Err(FitError::NoData);
    }
    let (drifting, drift_cost) = solve(&spikes, best, &all)?;
    let free: &[usize] = if drift_cost < best_cost - ADDED_PARAMETER_NLL {
        (best, best_cost) = (drifting, drift_cost);
        &all
    } else {
        &without_drift
    };
    let mut by_delay = vec![(0.0, best_cost, best.lag_s)];
    let zero_delay_cost = best_cost;
    for &delay_s in options.delays_s.iter().filter(|d| **d != 0.0) {
        let (params, cost) = solve(&spikes, Params { delay_s, ..best }, free)?;
        by_delay.push((delay_s, cost, params.lag_s));
        if cost < best_cost && cost < zero_delay_cost - ADDED_PARAMETER_NLL {
            (best, best_cost) = (params, cost);
        }
    }
    // The chosen delay's (zero's when none passed the test).
    let chosen_cost = best_cost;
    // The spikes again, by the fitted model; refit once if they changed.
    let again = detect(&best, spikes.share);
    if again.gated != spikes.gated {
        spikes = again;
        (best, best_cost) = solve(&spikes, best, free)?;
    }
    let problem = Likelihood {
        flights,
        spikes: &spikes,
        base,
        start: best,
        free,
    };
    let y = problem.free_x(&best);
    let runs = problem.run(&y);
    let used: usize = runs.iter().map(|r| r.used).sum();
    let per_reading = |cost: f64| cost / used.max(1) as f64;
    let estimates = uncertainties(&problem, &y, &best);
    Ok(Identified {
        params: best,
        estimates,
        nll_per_reading: per_reading(best_cost),
        used,
        gated: runs.iter().map(|r| r.gated.len()).sum(),
        missing: runs.iter().map(|r| r.missing).sum(),
        refused: runs.iter().map(|r| r.refused).sum(),
        iterations,
        by_delay: by_delay
            .into_iter()
            .map(|(delay_s, cost, lag_s)| DelayFit {
                delay_s,
                nll_per_reading: per_reading(cost),
                lag_s,
                consistent: cost < chosen_cost + ADDED_PARAMETER_NLL,
            })
            .collect(),
        drift_fitted: free.len() == all.len(),
        spike_probability: spikes.share,
    })
}

/// Step of the central differences for the Hessian, in the coordinates
/// (0.1% in the log ones): the likelihood is smooth there (fixed spikes)
/// and its curvature is that of thousands of readings.
const HESSIAN_STEP: f64 = 1e-3;

/// An eigenvalue of the Hessian below this fraction of the largest is no
/// curvature: that direction is not determined by the flight.
const FLAT: f64 = 1e-9;

/// The Cramér-Rao bounds at the optimum `y` (free coordinates); a
/// coordinate not fitted has none.
fn uncertainties(problem: &Likelihood<'_>, y: &[f64], params: &Params) -> Vec<Estimate> {
    let n = y.len();
    let h = HESSIAN_STEP;
    let at = |moves: &[(usize, f64)]| {
        let mut z = y.to_vec();
        for &(i, d) in moves {
            z[i] += d;
        }
        problem.nll(&z)
    };
    let centre = at(&[]);
    // The entries in parallel: hundreds of likelihoods, each independent.
    let entries: Vec<(usize, usize)> = (0..n).flat_map(|i| (0..=i).map(move |j| (i, j))).collect();
    let values: Vec<f64> = entries
        .par_iter()
        .map(|&(i, j)| {
            if i == j {
                (at(&[(i, h)]) - 2.0 * centre + at(&[(i, -h)])) / (h * h)
            } else {
                (at(&[(i, h), (j, h)]) - at(&[(i, h), (j, -h)]) - at(&[(i, -h), (j, h)])
                    + at(&[(i, -h), (j, -h)]))
                    / (4.0 * h * h)
            }
        })
        .collect();
    let mut hessian = Mat::<f64>::zeros(n, n);
    for (&(i, j), &v) in entries.iter().zip(&values) {
        hessian[(i, j)] = v;
        hessian[(j, i)] = v;
    }
    let covariance = pseudo_inverse(&hessian);
    let slopes = Params::slopes(&params.to_x());
    FITTED
        .iter()
        .enumerate()
        .map(|(coordinate, f)| {
            let k = problem.free.iter().position(|&c| c == coordinate);
            let std = k.and_then(|k| {
                let (c, flat) = covariance.as_ref()?;
                let v = c[(k, k)];
                (v > 0.0 && !flat[k]).then(|| v.sqrt() * slopes[coordinate].abs())
            });
            let most_correlated = k.and_then(|k| {
                let (c, _) = covariance.as_ref()?;
                (0..n)
                    .filter(|&j| j != k)
                    .map(|j| {
                        let r = c[(k, j)] / (c[(k, k)] * c[(j, j)]).sqrt();
                        (FITTED[problem.free[j]].name().to_string(), r)
                    })
                    .filter(|(_, r)| r.is_finite())
                    .max_by(|a, b| a.1.abs().total_cmp(&b.1.abs()))
            });
            Estimate {
                key: f.key.to_string(),
                unit: f.unit.to_string(),
                value: f.value(params),
                std,
                most_correlated,
            }
        })
        .collect()
}

/// The inverse of a symmetric matrix over its curved directions, and for
/// each coordinate whether a flat direction loads on it; `None` if the
/// matrix has no curvature at all (or is not finite).
fn pseudo_inverse(a: &Mat<f64>) -> Option<(Mat<f64>, Vec<bool>)> {
    let n = a.nrows();
    if (0..n).any(|i| (0..n).any(|j| !a[(i, j)].is_finite())) {
        return None;
    }
    let evd = a.self_adjoint_eigen(faer::Side::Lower).ok()?;
    let values = evd.S().column_vector();
    let vectors = evd.U();
    let largest = (0..n).map(|k| values[k]).fold(0.0, f64::max);
    if largest <= 0.0 {
        return None;
    }
    let mut inverse = Mat::<f64>::zeros(n, n);
    let mut flat = vec![false; n];
    for k in 0..n {
        let lambda = values[k];
        if lambda <= FLAT * largest {
            for (i, f) in flat.iter_mut().enumerate() {
                // A coordinate is undetermined if a flat direction has weight on it.
                if vectors[(i, k)].abs() > 0.1 {
                    *f = true;
                }
            }
            continue;
        }
        for i in 0..n {
            for j in 0..n {
                inverse[(i, j)] += vectors[(i, k)] * vectors[(j, k)] / lambda;
            }
        }
    }
    Some((inverse, flat))
}

/// How well a model predicts a flight open loop.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// The window length, seconds.
    pub horizon_s: f64,
    /// Windows scored.
    pub windows: usize,
    /// RMS of reading minus prediction over every scored reading, metres.
    pub rms_m: f64,
}

/// Open-loop prediction of `flight` by `model` over back-to-back windows of
/// `horizon_s` that start after `from_s` (each from the filter's state at
/// its start, so that earlier windows' errors do not carry over), scored on
/// the readings the filter used.
pub fn predict(model: &Model, flight: &Flight, from_s: f64, horizon_s: f64) -> Prediction {
    let (windows, points) = windows(model, flight, from_s, horizon_s);
    let errors: Vec<f64> = points
        .iter()
        .filter_map(|&(index, h, scored)| {
            let z = flight.readings[index].range_m?;
            scored.then_some(z - h)
        })
        .collect();
    Prediction {
        horizon_s,
        windows,
        rms_m: if errors.is_empty() {
            f64::NAN
        } else {
            (errors.iter().map(|e| e * e).sum::<f64>() / errors.len() as f64).sqrt()
        },
    }
}

/// The predicted heights of [`predict`]'s windows, back to back: (reading
/// index, height), for figures.
pub fn predicted_points(
    model: &Model,
    flight: &Flight,
    from_s: f64,
    horizon_s: f64,
) -> Vec<(usize, f64)> {
    let (_, points) = windows(model, flight, from_s, horizon_s);
    points.into_iter().map(|(i, h, _)| (i, h)).collect()
}

/// The windows scored, and each predicted reading: (index, height, whether it is scored).
fn windows(
    model: &Model,
    flight: &Flight,
    from_s: f64,
    horizon_s: f64,
) -> (usize, Vec<(usize, f64, bool)>) {
    let run = model.filter(flight, Gate::Detect, true);
    let gated: std::collections::HashSet<usize> = run.gated.iter().copied().collect();
    let mut next_start = from_s;
    let mut windows = 0;
    let mut points = Vec::new();
    let last_t = flight.readings.last().map_or(0.0, |r| r.t_s);
    for state in &run.states {
        let t = flight.readings[state.index].t_s;
        if t < next_start || t + horizon_s > last_t + 1e-9 {
            continue;
        }
        for (index, h) in model.predict_open_loop(flight, state, horizon_s) {
            let reading = flight.readings[index];
            let scored = reading.range_m.is_some() && !reading.refused && !gated.contains(&index);
            points.push((index, h, scored));
        }
        windows += 1;
        next_start = t + horizon_s;
    }
    (windows, points)
}
