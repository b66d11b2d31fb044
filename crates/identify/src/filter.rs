//! The likelihood of a flight under a model: an extended Kalman filter on
//! the simulator's own equations of motion.
//!
//! A pure output-error fit (simulate the whole flight open loop, compare
//! with the readings) cannot see the gusts: over minutes they move the
//! blimp by decimetres, so the simulated height walks away from the
//! readings whatever the parameters, and the gust strength cannot be
//! estimated at all. The filter-error method of flight-vehicle
//! identification (Jategaonkar, *Flight Vehicle System Identification*,
//! 2nd ed., 2015, ch. 5) keeps the output-error model and adds the process
//! noise: a Kalman filter tracks the state (height, speed and the gust
//! force, an Ornstein-Uhlenbeck state as in the simulator) and the negative
//! log-likelihood of its innovations is what the fit minimises. Without
//! gusts it is the output-error fit.
//!
//! The state is propagated by [`blimp_sim::plant::Plant`], the simulator's
//! own equations (RK4), so an identified model is exactly a configuration
//! the simulator flies. The rotor speed is part of the propagated state but
//! not of the covariance: it follows from the commands alone. The transition
//! Jacobian is taken by finite differences of that propagation.

use blimp_sim::plant::{ExternalForces, Plant, PlantState};
use blimp_sim::SimConfig;

use crate::flight::Flight;
use crate::params::Params;

/// Longest integration step inside one prediction, seconds: a quarter of a
/// 10 Hz reading period, a sixth of the quickest motor lag on the variant
/// blimps (0.15 s), where RK4's error is far below a millimetre.
const MAX_STEP_S: f64 = 0.025;

/// Longest stretch one prediction covers before its covariance is taken
/// again, seconds (through dropouts and link gaps).
const MAX_PREDICTION_S: f64 = 0.1;

/// A reading more than this many innovation standard deviations from the
/// prediction is taken for a spike (a false echo)...
pub const GATE_SIGMAS: f64 = 5.0;

/// ...and more than this far, metres: a model far from the truth (the first
/// evaluations of a fit) must not throw away good readings of a fast climb.
pub const GATE_MIN_M: f64 = 0.15;

/// Heights within this of floor or ceiling take the height's column of
/// the Jacobian by finite differences too (the contact depends on it), metres.
const CONTACT_MARGIN_M: f64 = 0.05;

/// Initial uncertainty of the vertical speed at lift-off, m/s.
const START_SPEED_STD_MPS: f64 = 0.3;

/// Process noise on the speed besides the gusts, (m/s)^2 per second: a
/// floor that keeps the covariance positive, far below the gusts' effect.
const SPEED_NOISE_FLOOR: f64 = 1e-8;

/// Which readings a run of the filter leaves out as spikes.
#[derive(Debug, Clone, Copy)]
pub enum Gate<'a> {
    /// Decide by the gate ([`GATE_SIGMAS`], [`GATE_MIN_M`]) as the filter goes.
    Detect,
    /// Leave out exactly these (indices into the flight's readings, sorted):
    /// a likelihood that the parameters move smoothly, for the optimiser.
    Fixed(&'a [usize]),
}

/// The filter's state after one reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Filtered {
    /// Index of the reading in the flight.
    pub index: usize,
    /// The plant state after the update.
    pub plant: PlantState,
    /// The gust force after the update, N.
    pub gust_n: f64,
}

/// What one run of the filter over a flight gives.
#[derive(Debug, Clone, Default)]
pub struct FilterRun {
    /// Negative log-likelihood of the used readings' innovations.
    pub nll: f64,
    /// Readings the likelihood is of.
    pub used: usize,
    /// Readings left out as spikes (indices), sorted.
    pub gated: Vec<usize>,
    /// Readings without an echo after lift-off.
    pub missing: usize,
    /// Readings the flight's own filter refused after lift-off.
    pub refused: usize,
    /// The state after every reading from lift-off on (when asked for).
    pub states: Vec<Filtered>,
}

/// A model ready to propagate: the plant of the parameters on a base configuration.
#[derive(Debug, Clone)]
pub struct Model {
    plant: Plant,
    params: Params,
    /// Where the false echoes that reach the fit land, metres ([`Model::false_echo_span_m`]).
    false_echo_span_m: f64,
    /// With a share of false echoes ([`Model::with_spikes`]), the mixture's
    /// two log weights: `ln(1 - p)` for a true echo and `ln(p / span)` for
    /// a false one, taken once here rather than at every reading.
    false_echoes: Option<(f64, f64)>,
}

impl Model {
    /// The model of `params` with the geometry and hall of `base`; every
    /// echo the gate passes is taken as true ([`Model::with_spikes`] otherwise).
    pub fn new(params: &Params, base: &SimConfig) -> Model {
        let plant = Plant::from_config(&params.apply(base));
        let top = base.sensor.max_range_m.min(plant.max_height_m());
        Model {
            plant,
            params: *params,
            false_echo_span_m: (top - base.sensor.min_range_m).max(1e-3),
            false_echoes: None,
        }
    }

    /// Where the false echoes that reach the fit land, metres: from the
    /// sensor's shortest range to the highest height in the hall (a flight's
    /// filter refuses anything beyond as implausible).
    pub fn false_echo_span_m(&self) -> f64 {
        self.false_echo_span_m
    }

    /// The same model with a share `probability` of the echoes false.
    ///
    /// The gate leaves out the false echoes far from the prediction; the
    /// ones that land inside it (a uniform false echo lands within 15 cm
    /// of the truth 5% of the time on a 6 m sensor) would widen the fitted
    /// reading noise. With a false-echo share, each reading's likelihood is
    /// the mixture `(1 - p) N(y; 0, s) + p / span`, and the update is the
    /// probabilistic data association filter's (Bar-Shalom and Tse, 1975):
    /// weighted by the chance that the echo is true.
    pub fn with_spikes(mut self, probability: f64) -> Model {
        let p = probability.clamp(0.0, 0.5);
        let density_per_m = 1.0 / self.false_echo_span_m;
        self.false_echoes = (p > 0.0).then(|| ((1.0 - p).ln(), (p * density_per_m).ln()));
        self
    }

    /// The parameters.
    pub fn params(&self) -> &Params {
        &self.params
    }

    /// The net static lift at `t_s`, N.
    fn net_lift_n(&self, t_s: f64) -> f64 {
        self.params.trim_net_lift_n + self.params.lift_drift_n_per_s * t_s
    }

    /// Advance `state` from `t0_s` to `t1_s` under the flight's commands
    /// (delayed by the model's delay) with the gust force held at `gust_n`.
    pub fn propagate(
        &self,
        flight: &Flight,
        state: &mut PlantState,
        gust_n: f64,
        t0_s: f64,
        t1_s: f64,
    ) {
        let delay = self.params.delay_s;
        let mut t = t0_s;
        while t < t1_s - 1e-9 {
            // The next change strictly beyond `t` (by more than rounding:
            // `c + delay` may land a hair below `t` and would stall the loop).
            let change = flight
                .next_change_after(t - delay + 1e-9)
                .map_or(f64::INFINITY, |c| c + delay);
            let end = t1_s.min(change).min(t + MAX_STEP_S);
            // The command in force just after `t` (commands apply from just after their time).
            let command = flight.command_at(t - delay + 1e-9);
            let forces = ExternalForces {
                net_lift_n: self.net_lift_n(t),
                gust_n,
            };
            self.plant.step(state, command, forces, end - t);
            t = end;
        }
    }

    /// The gust force's decay over `dt_s` and the variance it gains, N^2.
    fn gust_step(&self, dt_s: f64) -> (f64, f64) {
        let decay = (-dt_s / self.params.gust_correlation_time_s).exp();
        let std = self.params.gust_force_std_n;
        (decay, std * std * (1.0 - decay * decay))
    }

    /// Run the filter over `flight` from lift-off; `keep_states` records the
    /// state after every reading.
    pub fn filter(&self, flight: &Flight, gate: Gate<'_>, keep_states: bool) -> FilterRun {
        let mut run = FilterRun::default();
        let Some(start) = flight.lift_off() else {
            return run;
        };
        let first = flight.readings[start];
        // The rotor's speed at lift-off follows from the commands alone.
        let mut plant = PlantState {
            height_m: 0.0,
            velocity_mps: 0.0,
            rotor_speed: 0.0,
        };
        let t_begin = flight.commands.first().map_or(first.t_s, |c| c.t_s);
        self.propagate(flight, &mut plant, 0.0, t_begin.min(first.t_s), first.t_s);
        plant.height_m = first.range_m.unwrap_or(0.0);
        plant.velocity_mps = 0.0;
        let mut gust_n = 0.0;
        let r = self.params.reading_std_m.powi(2);
        let mut p = [[0.0; 3]; 3];
        p[0][0] = r;
        p[1][1] = START_SPEED_STD_MPS.powi(2);
        p[2][2] = self.params.gust_force_std_n.powi(2);
        let mut t = first.t_s;
        let mut fixed = match gate {
            Gate::Fixed(indices) => indices,
            Gate::Detect => &[],
        }
        .iter()
        .peekable();
        for (index, reading) in flight.readings.iter().enumerate().skip(start + 1) {
            while t < reading.t_s - 1e-9 {
                let next = reading.t_s.min(t + MAX_PREDICTION_S);
                self.predict(flight, &mut plant, &mut gust_n, &mut p, t, next);
                t = next;
            }
            let left_out = match gate {
                Gate::Fixed(_) => {
                    while fixed.peek().is_some_and(|&&i| i < index) {
                        fixed.next();
                    }
                    fixed.peek().is_some_and(|&&i| i == index)
                }
                Gate::Detect => false,
            };
            match reading.range_m {
                _ if reading.refused => run.refused += 1,
                None => run.missing += 1,
                Some(_) if left_out => run.gated.push(index),
                Some(z) => {
                    let s = p[0][0] + r;
                    let y = z - plant.height_m;
                    let spike = y.abs() > GATE_MIN_M && y * y > GATE_SIGMAS * GATE_SIGMAS * s;
                    if matches!(gate, Gate::Detect) && spike {
                        run.gated.push(index);
                    } else {
                        let (nll, weight) = self.reading_likelihood(y, s);
                        let k = [p[0][0] / s, p[1][0] / s, p[2][0] / s];
                        plant.height_m += weight * k[0] * y;
                        plant.velocity_mps += weight * k[1] * y;
                        gust_n += weight * k[2] * y;
                        // P <- P - w K S K' + w (1 - w) (K y)(K y)': the
                        // spread of the two hypotheses (PDAF).
                        let row = p[0];
                        let spread = weight * (1.0 - weight) * y * y;
                        for i in 0..3 {
                            for j in 0..3 {
                                p[i][j] += -weight * k[i] * row[j] + spread * k[i] * k[j];
                            }
                        }
                        run.nll += nll;
                        run.used += 1;
                    }
                }
            }
            if keep_states {
                run.states.push(Filtered {
                    index,
                    plant,
                    gust_n,
                });
            }
        }
        run
    }

    /// The negative log-likelihood of an innovation `y` of variance `s`,
    /// and the chance that its echo is true.
    fn reading_likelihood(&self, y: f64, s: f64) -> (f64, f64) {
        let gaussian_nll = 0.5 * ((2.0 * std::f64::consts::PI * s).ln() + y * y / s);
        let Some((true_prior_log, false_log)) = self.false_echoes else {
            return (gaussian_nll, 1.0);
        };
        // In logs: the Gaussian's density underflows for a far echo.
        let true_log = true_prior_log - gaussian_nll;
        let top = true_log.max(false_log);
        let total = top + ((true_log - top).exp() + (false_log - top).exp()).ln();
        (-total, (true_log - total).exp())
    }

    /// One prediction from `t0_s` to `t1_s`: the mean by the plant, the
    /// covariance by the finite-difference Jacobian in (height, speed, gust).
    fn predict(
        &self,
        flight: &Flight,
        plant: &mut PlantState,
        gust_n: &mut f64,
        p: &mut [[f64; 3]; 3],
        t0_s: f64,
        t1_s: f64,
    ) {
        let dt = t1_s - t0_s;
        let mut mean = *plant;
        self.propagate(flight, &mut mean, *gust_n, t0_s, t1_s);
        // Steps small against the state's spread, large against rounding.
        let steps = [1e-4, 1e-4, 1e-5];
        let mut f = [[0.0; 3]; 3];
        // Away from floor and ceiling nothing in the dynamics depends on
        // the height itself: its column is (1, 0) and needs no propagation
        // (a quarter of the filter's cost).
        let clear =
            |h: f64| h > CONTACT_MARGIN_M && h < self.plant.max_height_m() - CONTACT_MARGIN_M;
        let first_column = if clear(plant.height_m) && clear(mean.height_m) {
            f[0][0] = 1.0;
            1
        } else {
            0
        };
        for (j, step) in steps.iter().enumerate().skip(first_column) {
            let mut moved = *plant;
            let mut g = *gust_n;
            match j {
                0 => moved.height_m += step,
                1 => moved.velocity_mps += step,
                _ => g += step,
            }
            self.propagate(flight, &mut moved, g, t0_s, t1_s);
            f[0][j] = (moved.height_m - mean.height_m) / step;
            f[1][j] = (moved.velocity_mps - mean.velocity_mps) / step;
        }
        let (decay, gust_variance) = self.gust_step(dt);
        f[2][2] = decay;
        // P <- F P F' + Q.
        let mut fp = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                fp[i][j] = (0..3).map(|k| f[i][k] * p[k][j]).sum();
            }
        }
        for i in 0..3 {
            for j in 0..3 {
                p[i][j] = (0..3).map(|k| fp[i][k] * f[j][k]).sum();
            }
        }
        // The gust's noise enters all through the step, and what entered
        // early has moved the speed and the height by its end: the
        // continuous-discrete process noise of a white-noise force through
        // the double integrator (Maybeck, *Stochastic Models, Estimation and
        // Control*, vol. 1, 1979, sec. 4.9), with the step's own
        // sensitivities `dv/dg` and `dh/dg` (`t` and `t^2 / 2` over the
        // mass): one entering at the end only would reach the readings a
        // step late.
        let (dh, dv) = (f[0][2], f[1][2]);
        let q = [
            [dh * dh / 5.0, dh * dv / 4.0, dh / 3.0],
            [dh * dv / 4.0, dv * dv / 3.0, dv / 2.0],
            [dh / 3.0, dv / 2.0, 1.0],
        ];
        for i in 0..3 {
            for j in 0..3 {
                p[i][j] += gust_variance * q[i][j];
            }
        }
        p[1][1] += SPEED_NOISE_FLOOR * dt;
        *plant = mean;
        *gust_n *= decay;
    }

    /// Open-loop prediction of the heights at the readings after
    /// `from.index` up to `horizon_s` later, from the filtered state: the
    /// model flown on the logged commands with no reading taken, the gust
    /// decaying to its mean. Pairs of (reading index, predicted height).
    pub fn predict_open_loop(
        &self,
        flight: &Flight,
        from: &Filtered,
        horizon_s: f64,
    ) -> Vec<(usize, f64)> {
        let mut plant = from.plant;
        let mut gust_n = from.gust_n;
        let mut t = flight.readings[from.index].t_s;
        let end = t + horizon_s;
        let mut out = Vec::new();
        for (index, reading) in flight.readings.iter().enumerate().skip(from.index + 1) {
            if reading.t_s > end + 1e-9 {
                break;
            }
            self.propagate(flight, &mut plant, gust_n, t, reading.t_s);
            let (decay, _) = self.gust_step(reading.t_s - t);
            gust_n *= decay;
            t = reading.t_s;
            out.push((index, plant.height_m));
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model(spikes: f64) -> Model {
        let sim = SimConfig::default();
        Model::new(&Params::from_sim(&sim), &sim).with_spikes(spikes)
    }

    #[test]
    fn without_false_echoes_a_reading_is_gaussian_and_fully_trusted() {
        let (nll, weight) = model(0.0).reading_likelihood(0.02, 1e-4);
        let gaussian = 0.5 * ((2.0 * std::f64::consts::PI * 1e-4).ln() + 4.0);
        assert!((nll - gaussian).abs() < 1e-12);
        assert_eq!(weight, 1.0);
    }

    #[test]
    fn a_far_echo_is_taken_for_a_false_one_and_a_near_one_for_a_true_one() {
        let m = model(0.05);
        let s = 1e-4; // a 1 cm innovation standard deviation
        let (_, near) = m.reading_likelihood(0.005, s);
        let (_, far) = m.reading_likelihood(0.12, s);
        assert!(near > 0.99, "{near}");
        assert!(far < 1e-6, "{far}");
        // Far out, the likelihood is the false echo's density, not a
        // Gaussian's tail: it stops growing.
        let (at_12, _) = m.reading_likelihood(0.12, s);
        let (at_14, _) = m.reading_likelihood(0.14, s);
        assert!((at_14 - at_12).abs() < 1e-3, "{at_12} {at_14}");
        // And it is the mixture's density, above each of its weighted parts.
        let (mixed, _) = m.reading_likelihood(0.03, s);
        let (gaussian, _) = model(0.0).reading_likelihood(0.03, s);
        let true_part = gaussian - (1.0 - 0.05f64).ln();
        let false_part = -(0.05 * (1.0 / m.false_echo_span_m)).ln();
        assert!(
            mixed < true_part && mixed < false_part,
            "{mixed} {true_part} {false_part}"
        );
    }
}
