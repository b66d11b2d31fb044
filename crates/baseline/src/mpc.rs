//! The limit (not in the paper): model-predictive control on the true
//! plant, the best hold this project knows how to fly on its simulator.
//!
//! Every sensor period the controller plans the commands of the next
//! [`MpcSettings::horizon_s`] so as to minimise the integral of `d^2` (the
//! hold's own squared error) on the simulator's plant (`blimp_sim::plant`:
//! the same hull, motors, drag, dead zone, floor and ceiling, the
//! configured net lift with its payload steps and drift), flies the plan's
//! first command and plans again (receding horizon).
//!
//! * **What it sees**: what every controller sees, the filter's estimate.
//!   Knowing the model, it estimates better than a model-free filter can.
//!   From two consecutive estimates and the filter's steady-state gain
//!   (`blimp_estimate::steady_state_gain`) it recovers the reading the
//!   filter fused; its own state `(h, v, F)` (height, velocity, gust force)
//!   is moved on each period through the plant under the command it gave,
//!   then corrected by that reading with a steady-state Kalman gain
//!   ([`steady_state_gain`]). The rotor speed it keeps itself, by running
//!   its own commands through the motor model. Planning from the filter's
//!   estimate instead, which lags the truth by about half a second, flies
//!   a limit cycle of 1-5 cm.
//! * **Gusts**: in the plan the gust estimated now decays as the
//!   simulator's Ornstein-Uhlenbeck gust does on average,
//!   `exp(-t / correlation_time)`.
//! * **Decision variables**: one per block of the horizon (the first
//!   [`MpcSettings::fine_blocks`] one period long, then blocks of
//!   [`MpcSettings::coarse_block_s`]), the steady thrust the block asks for
//!   as a fraction `p` in `[-1, 1]` of the most the command limit allows
//!   (`p = sign(w) (w / w_max)^2` for rotor speed `w`). In `p` the dead zone
//!   and the quadratic thrust curve are gone, so the cost is smooth where
//!   the hold spends its time, near hover.
//! * **Optimiser**: projected Levenberg-Marquardt on the residuals
//!   `sqrt(dt) d(t_i)`, the Jacobian by forward differences, each block's
//!   column simulated from the state at the block's start; variables at a
//!   bound whose gradient pushes outwards are held there. Written here
//!   because `argmin` 0.11 has no bounded least-squares solver, and a
//!   squashed parameterisation crawls at the bounds, where a climb's
//!   commands sit. Warm-started from the last plan shifted by one period.
//!
//! Nothing proves it optimal: its hold is an upper bound on the best one,
//! and the ratio of its hold to PD^2-T_2's says how far below 1.0 a hold
//! ratio can be shown to go.

use blimp_core::{Controller, ControllerError, StateEstimate, COMMAND_MAX};
use blimp_estimate::FilterConfig;
use blimp_sim::disturbance::net_lift_n;
use blimp_sim::plant::{ExternalForces, Plant, PlantState};
use blimp_sim::SimConfig;
use faer::linalg::solvers::Solve;
use faer::{Mat, Side};

/// How the controller plans.
#[derive(Debug, Clone, PartialEq)]
pub struct MpcSettings {
    /// Length of the plan, seconds. 10 s: the hold's longest manoeuvre, the
    /// climb of 1.5 m from 0.5 m at up to ~0.36 m/s and the braking after
    /// it, takes about 8 s; a 15 s horizon flies the same climb (see the
    /// module's tests).
    pub horizon_s: f64,
    /// Blocks of one period at the start of the plan: the commands of the
    /// next half second matter most, and are re-planned most often.
    pub fine_blocks: usize,
    /// Length of the later blocks, seconds: 0.5 s, under two rotor lags.
    pub coarse_block_s: f64,
    /// Levenberg-Marquardt iterations per decision at most (warm-started,
    /// the cost stops falling after 2-4).
    pub iterations: usize,
}

impl Default for MpcSettings {
    fn default() -> Self {
        MpcSettings {
            horizon_s: 10.0,
            fine_blocks: 5,
            coarse_block_s: 0.5,
            iterations: 6,
        }
    }
}

/// A stretch of the plan with one decision variable.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Block {
    /// Index of its first period in the plan.
    first_step: usize,
    /// Periods in it.
    steps: usize,
}

/// What the controller knew at its last decision, to check its prediction
/// against the next estimate.
#[derive(Debug, Clone, Copy, PartialEq)]
struct LastDecision {
    t_s: f64,
    /// The filter's height then, metres.
    estimate_m: f64,
    /// The filter's velocity then, m/s.
    estimate_mps: f64,
    /// Whether the filter trusted its estimate then.
    initialised: bool,
    command: f64,
}

/// Model-predictive control on the true plant (see the module's docs).
#[derive(Debug, Clone)]
pub struct MpcController {
    plant: Plant,
    sim: SimConfig,
    period_s: f64,
    settings: MpcSettings,
    blocks: Vec<Block>,
    /// Periods in the plan.
    steps: usize,
    /// Rotor speed the largest command gives, normalised.
    max_rotor_speed: f64,
    /// The last plan, `p` per block.
    plan: Vec<f64>,
    /// The model's estimate of the state now; its rotor speed is the
    /// controller's own bookkeeping of its commands.
    state: PlantState,
    /// The gust force inferred, newtons.
    gust_n: f64,
    /// Steady-state Kalman gain of height, velocity and gust on the height
    /// innovation.
    gain: [f64; 3],
    /// The filter's own steady-state gain on height, to recover its readings.
    filter_height_gain: f64,
    /// Seconds between readings.
    sensor_period_s: f64,
    last: Option<LastDecision>,
}

/// Finite-difference step in `p`; thrust is linear in `p`, so its size
/// matters only against the contacts and the dead zone's rounding.
const DIFFERENCE_STEP: f64 = 1e-4;

impl MpcController {
    /// A controller on the plant of `sim`, deciding every `period_s` seconds
    /// on the estimates of a filter configured by `filter`.
    pub fn new(
        sim: &SimConfig,
        filter: &FilterConfig,
        period_s: f64,
        settings: MpcSettings,
    ) -> MpcController {
        let steps_of = |seconds: f64| ((seconds / period_s).round() as usize).max(1);
        let mut blocks = Vec::new();
        let total = steps_of(settings.horizon_s);
        let mut first_step = 0;
        while first_step < total {
            let steps = if blocks.len() < settings.fine_blocks {
                1
            } else {
                steps_of(settings.coarse_block_s)
            }
            .min(total - first_step);
            blocks.push(Block { first_step, steps });
            first_step += steps;
        }
        let plant = Plant::from_config(sim);
        let max_rotor_speed = plant.motors().commanded_speed(COMMAND_MAX);
        let sensor_period_s = 1.0 / sim.sensor.rate_hz;
        // The filter's gain on height: its velocity gain is not needed to
        // recover the reading it fused.
        let [filter_height_gain, _] = blimp_estimate::steady_state_gain(filter, sensor_period_s);
        let mut controller = MpcController {
            plan: vec![0.0; blocks.len()],
            plant,
            sim: sim.clone(),
            period_s,
            settings,
            blocks,
            steps: total,
            max_rotor_speed,
            state: PlantState {
                height_m: 0.0,
                velocity_mps: 0.0,
                rotor_speed: 0.0,
            },
            gust_n: 0.0,
            gain: steady_state_gain(sim, period_s),
            filter_height_gain,
            sensor_period_s,
            last: None,
        };
        controller.reset();
        controller
    }

    /// The thrust fraction that balances the trim's net lift: the plan
    /// starts from it. (From `p = 0` a heavy blimp resting on the floor
    /// would not move for any small change of a command, and the
    /// optimiser would see no gradient.)
    fn hover_fraction(&self) -> f64 {
        let needed_n = -self.sim.hull.trim_net_lift_n;
        let most_n = self
            .plant
            .motors()
            .steady_thrust_n(COMMAND_MAX.copysign(needed_n))
            .abs();
        if most_n > 0.0 {
            (needed_n / most_n).clamp(-1.0, 1.0)
        } else {
            0.0
        }
    }

    /// The gust force the observer infers now, newtons.
    pub fn gust_estimate_n(&self) -> f64 {
        self.gust_n
    }

    /// The command that asks for thrust fraction `p`: the rotor speed
    /// `w = sign(p) sqrt(|p|) w_max`, through the inverse of the dead zone.
    fn command_of(&self, p: f64) -> f64 {
        let speed = p.signum() * p.abs().min(1.0).sqrt() * self.max_rotor_speed;
        if speed == 0.0 {
            return 0.0;
        }
        let dead_zone = self.sim.motors.dead_zone;
        (speed.signum() * (dead_zone + (1.0 - dead_zone) * speed.abs()))
            .clamp(-COMMAND_MAX, COMMAND_MAX)
    }

    fn forces(&self, t_s: f64, gust_n: f64) -> ExternalForces {
        ExternalForces {
            net_lift_n: net_lift_n(self.sim.hull.trim_net_lift_n, &self.sim.scenario, t_s),
            gust_n,
        }
    }

    /// Move `state` on by `seconds` under `command`, at the simulator's own
    /// integration step, the gust held.
    fn advance(&self, state: &mut PlantState, command: f64, t_s: f64, seconds: f64, gust_n: f64) {
        let substeps = ((seconds / self.sim.integration_step_s).ceil() as usize).max(1);
        let dt = seconds / substeps as f64;
        for k in 0..substeps {
            let forces = self.forces(t_s + k as f64 * dt, gust_n);
            self.plant.step(state, command, forces, dt);
        }
    }

    /// The reading the filter fused into `estimate`, recovered from it and
    /// the estimate before with the filter's steady-state gain; the
    /// filter's height if no reading can be recovered (the first estimate,
    /// or one more than a period after the last); `None` if the filter
    /// fused nothing (a dropout or a spike: it only predicted).
    fn fused_reading_m(&self, estimate: &StateEstimate) -> Option<f64> {
        if estimate.reading_age_s > 0.0 {
            return None;
        }
        let Some(last) = self.last else {
            return Some(estimate.height_m);
        };
        let elapsed_s = estimate.t_s - last.t_s;
        if (elapsed_s - self.sensor_period_s).abs() > 1e-6 * self.sensor_period_s {
            return Some(estimate.height_m);
        }
        let predicted_m = last.estimate_m + elapsed_s * last.estimate_mps;
        Some(predicted_m + (estimate.height_m - predicted_m) / self.filter_height_gain)
    }

    /// The model's own estimate of the state: the last one moved on through
    /// the plant under the last command, corrected by the fused reading with
    /// the steady-state Kalman gain.
    fn observe(&mut self, estimate: &StateEstimate) {
        let reading_m = self.fused_reading_m(estimate);
        let as_estimated = |rotor_speed: f64| PlantState {
            height_m: estimate.height_m.clamp(0.0, self.plant.max_height_m()),
            velocity_mps: estimate.velocity_mps,
            rotor_speed,
        };
        let Some(last) = self.last else {
            self.state = as_estimated(0.0);
            return;
        };
        let elapsed_s = estimate.t_s - last.t_s;
        if elapsed_s <= 0.0 {
            return;
        }
        let mut predicted = self.state;
        self.advance(
            &mut predicted,
            last.command,
            last.t_s,
            elapsed_s,
            self.gust_n,
        );
        if !last.initialised || !estimate.initialised {
            // The filter is starting (or starting over): nothing to check a
            // prediction against yet; take its estimate as it is.
            self.state = as_estimated(predicted.rotor_speed);
            self.gust_n = 0.0;
            return;
        }
        let decay = (-elapsed_s / self.sim.gust.correlation_time_s).exp();
        let innovation_m = reading_m.map_or(0.0, |z| z - predicted.height_m);
        let [k_height, k_velocity, k_gust] = self.gain;
        self.state = PlantState {
            height_m: (predicted.height_m + k_height * innovation_m)
                .clamp(0.0, self.plant.max_height_m()),
            velocity_mps: predicted.velocity_mps + k_velocity * innovation_m,
            rotor_speed: predicted.rotor_speed,
        };
        self.gust_n = self.gust_n * decay + k_gust * innovation_m;
    }

    /// Simulate the plan from block `from` on, starting at `state` (the
    /// state at that block's start), writing the residuals of its periods
    /// and, if asked, each later block's starting state.
    fn simulate(
        &self,
        plan: &[f64],
        from: usize,
        mut state: PlantState,
        context: &Horizon,
        residuals: &mut [f64],
        mut block_states: Option<&mut [PlantState]>,
    ) {
        let weight = self.period_s.sqrt();
        for (j, block) in self.blocks.iter().enumerate().skip(from) {
            if let Some(states) = block_states.as_deref_mut() {
                states[j] = state;
            }
            let command = self.command_of(plan[j]);
            let periods = block.first_step..block.first_step + block.steps;
            for (residual, forces) in residuals[periods.clone()]
                .iter_mut()
                .zip(&context.forces[periods])
            {
                self.plant.step(&mut state, command, *forces, self.period_s);
                *residual = weight * (state.height_m - context.target_m);
            }
        }
    }

    /// Optimise the plan from `start` (warm: the last plan shifted by one period).
    fn optimise(&mut self, start: PlantState, context: &Horizon) {
        let n = self.blocks.len();
        let m = self.steps;
        let mut plan = self.shifted_plan();
        let mut residuals = vec![0.0; m];
        let mut block_states = vec![start; n];
        self.simulate(
            &plan,
            0,
            start,
            context,
            &mut residuals,
            Some(&mut block_states),
        );
        let mut cost: f64 = residuals.iter().map(|r| r * r).sum();
        let mut damping = 1e-3;
        let mut jacobian = Mat::<f64>::zeros(m, n);
        let mut trial_residuals = vec![0.0; m];
        for _ in 0..self.settings.iterations {
            for j in 0..n {
                let step = if plan[j] + DIFFERENCE_STEP > 1.0 {
                    -DIFFERENCE_STEP
                } else {
                    DIFFERENCE_STEP
                };
                let kept = plan[j];
                plan[j] = kept + step;
                trial_residuals.copy_from_slice(&residuals);
                self.simulate(
                    &plan,
                    j,
                    block_states[j],
                    context,
                    &mut trial_residuals,
                    None,
                );
                plan[j] = kept;
                for i in 0..m {
                    jacobian[(i, j)] = (trial_residuals[i] - residuals[i]) / step;
                }
            }
            let gradient: Vec<f64> = (0..n)
                .map(|j| (0..m).map(|i| jacobian[(i, j)] * residuals[i]).sum())
                .collect();
            // Held at a bound: the variable sits there and descent pushes it out.
            let free: Vec<usize> = (0..n)
                .filter(|&j| !(plan[j] <= -1.0 && gradient[j] > 0.0))
                .filter(|&j| !(plan[j] >= 1.0 && gradient[j] < 0.0))
                .collect();
            if free.is_empty() {
                break;
            }
            let gram = Mat::<f64>::from_fn(free.len(), free.len(), |a, b| {
                (0..m)
                    .map(|i| jacobian[(i, free[a])] * jacobian[(i, free[b])])
                    .sum()
            });
            let mut improved = false;
            for _ in 0..8 {
                let damped = Mat::<f64>::from_fn(free.len(), free.len(), |a, b| {
                    if a == b {
                        gram[(a, a)] * (1.0 + damping) + 1e-12
                    } else {
                        gram[(a, b)]
                    }
                });
                let rhs = Mat::<f64>::from_fn(free.len(), 1, |a, _| -gradient[free[a]]);
                let Ok(llt) = damped.llt(Side::Lower) else {
                    damping *= 10.0;
                    continue;
                };
                let delta = llt.solve(&rhs);
                let mut trial = plan.clone();
                for (a, &j) in free.iter().enumerate() {
                    trial[j] = (plan[j] + delta[(a, 0)]).clamp(-1.0, 1.0);
                }
                let mut trial_states = vec![start; n];
                self.simulate(
                    &trial,
                    0,
                    start,
                    context,
                    &mut trial_residuals,
                    Some(&mut trial_states),
                );
                let trial_cost: f64 = trial_residuals.iter().map(|r| r * r).sum();
                if trial_cost < cost {
                    let gain = cost - trial_cost;
                    plan = trial;
                    residuals.copy_from_slice(&trial_residuals);
                    block_states = trial_states;
                    cost = trial_cost;
                    damping = (damping / 3.0).max(1e-9);
                    improved = gain > 1e-9 * cost.max(1e-12);
                    break;
                }
                damping *= 4.0;
            }
            if !improved {
                break;
            }
        }
        self.plan = plan;
    }

    /// The last plan moved on by one period, its last block repeated.
    fn shifted_plan(&self) -> Vec<f64> {
        let value_at = |step: usize| {
            self.blocks
                .iter()
                .position(|b| step < b.first_step + b.steps)
                .map_or(self.plan[self.plan.len() - 1], |j| self.plan[j])
        };
        self.blocks
            .iter()
            .map(|b| value_at(b.first_step + 1))
            .collect()
    }

    /// The planned cost, `integral of d^2` over the horizon, of `plan` from
    /// `state` at `t_s`, for tests of the optimiser.
    #[cfg(test)]
    fn planned_cost(&self, plan: &[f64], state: PlantState, t_s: f64, target_m: f64) -> f64 {
        let context = self.horizon(t_s, target_m);
        let mut residuals = vec![0.0; self.steps];
        self.simulate(plan, 0, state, &context, &mut residuals, None);
        residuals.iter().map(|r| r * r).sum()
    }

    fn horizon(&self, t_s: f64, target_m: f64) -> Horizon {
        let decay = (-self.period_s / self.sim.gust.correlation_time_s).exp();
        let mut gust_n = self.gust_n;
        let forces = (0..self.steps)
            .map(|step| {
                let forces = self.forces(t_s + step as f64 * self.period_s, gust_n);
                gust_n *= decay;
                forces
            })
            .collect();
        Horizon { forces, target_m }
    }
}

/// The steady-state Kalman gain of the state `(h, v, F)` on one height
/// measurement a period, for the plant linearised at hover: `v' = (F - c v)
/// / m` with `c` the linear damping (the quadratic drag vanishes there), `F`
/// the gust decaying over its correlation time. The gust's innovations are
/// the process noise; the measurement, the filter's height, is taken to be
/// as noisy as one reading (range noise and quantisation), which it is at
/// most.
fn steady_state_gain(sim: &SimConfig, period_s: f64) -> [f64; 3] {
    let hull = blimp_sim::hull::Hull::new(&sim.hull);
    let mass_kg = hull.effective_mass_kg();
    let damping = sim.hull.linear_damping_n_s_per_m;
    let dt = period_s;
    let decay = (-dt / sim.gust.correlation_time_s).exp();
    let a = [
        [1.0, dt, dt * dt / (2.0 * mass_kg)],
        [0.0, 1.0 - damping * dt / mass_kg, dt / mass_kg],
        [0.0, 0.0, decay],
    ];
    // A floor under the gust's innovations keeps the gain alive on a
    // configuration without gusts (the model then still corrects drift).
    let gust_variance = (sim.gust.force_std_n.powi(2) * (1.0 - decay * decay)).max(1e-12);
    let reading_variance =
        (sim.sensor.noise_std_m.powi(2) + sim.sensor.resolution_m.powi(2) / 12.0).max(1e-8);
    let mut covariance = [[0.0; 3]; 3];
    covariance[0][0] = reading_variance;
    covariance[2][2] = sim.gust.force_std_n.powi(2).max(1e-12);
    let mut gain = [0.0; 3];
    // The Riccati recursion converges geometrically; 10,000 periods is
    // over 300 gust correlation times.
    for _ in 0..10_000 {
        // Predict: P = A P A^T + Q.
        let mut predicted = [[0.0; 3]; 3];
        for i in 0..3 {
            for j in 0..3 {
                predicted[i][j] = (0..3)
                    .map(|k| {
                        (0..3)
                            .map(|l| a[i][k] * covariance[k][l] * a[j][l])
                            .sum::<f64>()
                    })
                    .sum();
            }
        }
        predicted[2][2] += gust_variance;
        // Update on the height: K = P H^T / (H P H^T + R).
        let innovation_variance = predicted[0][0] + reading_variance;
        let next_gain = [
            predicted[0][0] / innovation_variance,
            predicted[1][0] / innovation_variance,
            predicted[2][0] / innovation_variance,
        ];
        for i in 0..3 {
            for j in 0..3 {
                covariance[i][j] = predicted[i][j] - next_gain[i] * predicted[0][j];
            }
        }
        let settled = (0..3).all(|i| (next_gain[i] - gain[i]).abs() <= 1e-12 * next_gain[i].abs());
        gain = next_gain;
        if settled {
            break;
        }
    }
    gain
}

/// What a plan is flown against: the forces of each period, the target.
#[derive(Debug, Clone)]
struct Horizon {
    forces: Vec<ExternalForces>,
    target_m: f64,
}

impl Controller for MpcController {
    fn name(&self) -> String {
        "mpc".to_string()
    }

    fn period_s(&self) -> f64 {
        self.period_s
    }

    fn decide(&mut self, estimate: &StateEstimate, target_m: f64) -> Result<f64, ControllerError> {
        if !estimate.height_m.is_finite() || !estimate.velocity_mps.is_finite() {
            return Err(ControllerError::Failed {
                name: self.name(),
                reason: format!(
                    "the estimate is not a number (height {} m, velocity {} m/s)",
                    estimate.height_m, estimate.velocity_mps
                ),
            });
        }
        // An estimate the filter does not trust yet (no reading, at
        // switch-on) is flown on as it is, as every controller flies it: the
        // hold's first tenth of a second matters.
        self.observe(estimate);
        let context = self.horizon(estimate.t_s, target_m);
        self.optimise(self.state, &context);
        let command = self.command_of(self.plan[0]);
        self.last = Some(LastDecision {
            t_s: estimate.t_s,
            estimate_m: estimate.height_m,
            estimate_mps: estimate.velocity_mps,
            initialised: estimate.initialised,
            command,
        });
        Ok(command)
    }

    fn reset(&mut self) {
        let hover = self.hover_fraction();
        self.plan.iter_mut().for_each(|p| *p = hover);
        self.state.rotor_speed = 0.0;
        self.gust_n = 0.0;
        self.last = None;
    }

    fn fitted_numbers(&self) -> Vec<(&'static str, f64)> {
        vec![("gust_n", self.gust_n)]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Fly the true plant for `seconds` from `start_m` on the controller
    /// `prepared` makes of the one with `settings`, under the extra force
    /// `push_n(period)` the model does not know, deciding every 0.1 s on
    /// the estimates of the project's filter fed exact readings; the true
    /// height at every period.
    fn fly_with(
        settings: MpcSettings,
        prepared: impl FnOnce(&mut MpcController),
        sim: &SimConfig,
        start_m: f64,
        seconds: f64,
        mut push_n: impl FnMut(usize) -> f64,
    ) -> Vec<f64> {
        let period_s = 0.1;
        let filter_config = FilterConfig::default();
        let mut controller = MpcController::new(sim, &filter_config, period_s, settings);
        prepared(&mut controller);
        let mut filter = blimp_estimate::KalmanFilter::new(filter_config).expect("default filter");
        let plant = Plant::from_config(sim);
        let mut state = PlantState {
            height_m: start_m,
            velocity_mps: 0.0,
            rotor_speed: 0.0,
        };
        let mut heights = Vec::new();
        let periods = (seconds / period_s).round() as usize;
        for k in 0..periods {
            let t_s = k as f64 * period_s;
            filter.process(&blimp_core::RangeReading {
                t_s,
                range_m: Some(state.height_m),
            });
            let command = controller.decide(&filter.estimate(), 2.0).expect("decides");
            assert!(command.abs() <= COMMAND_MAX, "command {command}");
            let forces = ExternalForces {
                net_lift_n: sim.hull.trim_net_lift_n,
                gust_n: push_n(k),
            };
            for _ in 0..10 {
                plant.step(&mut state, command, forces, period_s / 10.0);
            }
            heights.push(state.height_m);
        }
        heights
    }

    /// The climb from 0.5 m in still air.
    fn fly(sim: &SimConfig, seconds: f64) -> Vec<f64> {
        fly_with(MpcSettings::default(), |_| {}, sim, 0.5, seconds, |_| 0.0)
    }

    #[test]
    fn the_climb_is_near_time_optimal_and_does_not_overshoot() {
        let sim = SimConfig::default();
        let heights = fly(&sim, 40.0);
        // Full thrust up from rest covers 1.5 m in about 6 s on this hull
        // (accelerating at ~0.09 m/s^2 to ~0.36 m/s); braking takes ~2 s more.
        let arrived = heights
            .iter()
            .position(|h| (h - 2.0).abs() < 0.02)
            .expect("reaches the target") as f64
            * 0.1;
        assert!(arrived < 10.0, "within 2 cm only after {arrived} s");
        // The least integral of d^2 overshoots a little (5.4 cm here): the
        // blimp arrives sooner than one braking to a creep.
        let highest = heights.iter().copied().fold(f64::NEG_INFINITY, f64::max);
        assert!(highest < 2.08, "overshoots to {highest} m");
        let settled = heights[300..]
            .iter()
            .map(|h| (h - 2.0).abs())
            .fold(0.0, f64::max);
        assert!(settled < 1e-3, "settled within {settled} m");
    }

    #[test]
    fn the_gust_estimate_lowers_the_error_gusts_leave() {
        let sim = SimConfig::default();
        // The simulator's own gusts (3 mN, 3 s), one draw for both flights.
        let gusts: Vec<f64> = {
            use rand::SeedableRng;
            let mut gust = blimp_sim::disturbance::Gust::new(
                &sim.gust,
                0.1,
                rand_pcg::Pcg64::seed_from_u64(11),
            );
            (0..1200)
                .map(|_| {
                    gust.advance();
                    gust.force_n()
                })
                .collect()
        };
        let settled_rms = |prepared: &dyn Fn(&mut MpcController)| {
            let heights = fly_with(MpcSettings::default(), prepared, &sim, 2.0, 120.0, |k| {
                gusts[k]
            });
            let late = &heights[200..];
            (late.iter().map(|h| (h - 2.0).powi(2)).sum::<f64>() / late.len() as f64).sqrt()
        };
        let estimated = settled_rms(&|_| {});
        // Without it the gust stays 0 in the model, and in every plan.
        let ignored = settled_rms(&|c| c.gain[2] = 0.0);
        // 3.6 mm against 4.7 mm on this draw.
        assert!(
            estimated < 0.85 * ignored,
            "settled RMS {estimated} m with the gust estimated, {ignored} m without"
        );
    }

    #[test]
    fn a_heavy_blimp_on_the_floor_climbs_from_the_first_decision() {
        // At switch-on the filter has no reading: height 0, not trusted.
        let mut controller = MpcController::new(
            &SimConfig::default(),
            &FilterConfig::default(),
            0.1,
            MpcSettings::default(),
        );
        let estimate = StateEstimate {
            t_s: 0.0,
            height_m: 0.0,
            velocity_mps: 0.0,
            initialised: false,
            reading_age_s: 0.0,
        };
        let command = controller.decide(&estimate, 2.0).expect("decides");
        assert_eq!(command, COMMAND_MAX);
    }

    #[test]
    fn the_optimised_plan_costs_no_more_than_any_constant_plan() {
        let sim = SimConfig::default();
        let mut controller =
            MpcController::new(&sim, &FilterConfig::default(), 0.1, MpcSettings::default());
        let start = PlantState {
            height_m: 0.7,
            velocity_mps: -0.1,
            rotor_speed: 0.0,
        };
        let estimate = StateEstimate {
            t_s: 0.0,
            height_m: start.height_m,
            velocity_mps: start.velocity_mps,
            initialised: true,
            reading_age_s: 0.0,
        };
        // One decision from the hover plan: the iterations of a single
        // decision, with no warm start to help, already beat every
        // constant command.
        controller.reset();
        controller.decide(&estimate, 2.0).expect("decides");
        let optimised = controller.planned_cost(&controller.plan.clone(), start, 0.0, 2.0);
        for i in 0..=20 {
            let p = -1.0 + 0.1 * f64::from(i);
            let constant = vec![p; controller.plan.len()];
            let cost = controller.planned_cost(&constant, start, 0.0, 2.0);
            assert!(
                optimised <= cost,
                "p = {p}: {cost} below the plan's {optimised}"
            );
        }
        // Full thrust first: the climb of 1.3 m cannot wait.
        assert!(
            controller.plan[0] > 0.99,
            "first block {}",
            controller.plan[0]
        );
    }

    #[test]
    fn a_longer_horizon_or_more_iterations_fly_the_same_climb() {
        let sim = SimConfig::default();
        let rms = |settings: MpcSettings| {
            let heights = fly_with(settings, |_| {}, &sim, 0.5, 30.0, |_| 0.0);
            let sum: f64 = heights.iter().map(|h| (h - 2.0).powi(2)).sum();
            (sum / heights.len() as f64).sqrt()
        };
        let ten = rms(MpcSettings::default());
        let fifteen = rms(MpcSettings {
            horizon_s: 15.0,
            ..MpcSettings::default()
        });
        assert!(
            (ten / fifteen - 1.0).abs() < 0.01,
            "10 s {ten}, 15 s {fifteen}"
        );
        let thorough = rms(MpcSettings {
            iterations: 30,
            ..MpcSettings::default()
        });
        assert!(
            (ten / thorough - 1.0).abs() < 1e-3,
            "6 iterations {ten}, 30: {thorough}"
        );
    }
}
