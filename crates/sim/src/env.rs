//! The simulated blimp behind the [`Env`] contract.

use blimp_core::{
    Env, EnvError, EnvSpec, GroundTruth, MotorCommand, Observation, RangeReading, Step, TrueState,
};
use rand_pcg::Pcg64;

use crate::config::{SensorFaultKind, SimConfig};
use crate::disturbance::{net_lift_n, Gust};
use crate::plant::{Collision, ExternalForces, Plant, PlantState, LIFT_OFF_HEIGHT_M};
use crate::sensor::Ultrasound;
use crate::SimConfigError;

/// Independent random streams, one per noise source, so that a change in one
/// source (say a higher spike rate) leaves the others' draws as they were.
const GUST_STREAM: u128 = 1;
const SENSOR_STREAM: u128 = 2;
const FAULT_STREAM: u128 = 3;

fn stream(seed: u64, id: u128) -> Pcg64 {
    // PCG streams differ by their increment; the state is the seed spread over 128 bits.
    let state = (u128::from(seed) << 64) ^ u128::from(seed.wrapping_mul(0x9E37_79B9_7F4A_7C15));
    Pcg64::new(state, id)
}

/// A simulated indoor blimp, vertical axis only.
///
/// * **Action**: a [`MotorCommand`] in `[-0.8, 0.8]`, held for one tick.
/// * **Observation**: the ultrasound readings of the tick (one per sensor
///   period; `None` for a missing echo). Never the true state.
/// * **Reward**: none here; the task (target altitude) defines it.
/// * **Start**: at rest at `start_height_m` (default: on the floor), motors off.
/// * **Termination**: only at a collision, and only if `terminate_on_collision`.
/// * **Truncation**: never; wrap the env with a time limit.
///
/// The true state is available through [`GroundTruth`], for scoring only.
#[derive(Debug, Clone)]
pub struct SimEnv {
    config: SimConfig,
    plant: Plant,
    substeps: u32,
    substep_s: f64,
    tick_s: f64,
    run: Option<Run>,
}

#[derive(Debug, Clone)]
struct Run {
    t_s: f64,
    ticks: u64,
    state: PlantState,
    gust: Gust,
    sensor: Ultrasound,
    lifted_off: bool,
    collisions: Vec<Collision>,
    last_command: f64,
    /// Draws of injected spike bursts (their own stream: a fault schedule
    /// leaves the sensor's own noise as it was).
    fault_rng: Pcg64,
    /// The last reading the sensor gave, for a stuck fault to repeat.
    last_range_m: Option<f64>,
}

impl SimEnv {
    /// A simulator for a configuration, which is validated here.
    pub fn new(config: SimConfig) -> Result<SimEnv, SimConfigError> {
        config.validate()?;
        let plant = Plant::from_config(&config);
        let tick_s = 1.0 / config.sensor.rate_hz;
        let substeps = (tick_s / config.integration_step_s).ceil().max(1.0) as u32;
        Ok(SimEnv {
            substep_s: tick_s / f64::from(substeps),
            substeps,
            tick_s,
            plant,
            config,
            run: None,
        })
    }

    /// The configuration this simulator runs.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }

    /// Every collision so far, oldest first.
    pub fn collisions(&self) -> &[Collision] {
        self.run.as_ref().map_or(&[], |run| &run.collisions)
    }

    /// The current gust force, newtons (for logging).
    pub fn gust_n(&self) -> Option<f64> {
        self.run.as_ref().map(|run| run.gust.force_n())
    }

    /// The current thrust of the motors, newtons (for logging).
    pub fn thrust_n(&self) -> Option<f64> {
        self.run
            .as_ref()
            .map(|run| self.plant.motors().thrust_n(run.state.rotor_speed))
    }

    /// The last command applied.
    pub fn last_command(&self) -> Option<f64> {
        self.run.as_ref().map(|run| run.last_command)
    }
}

impl Env for SimEnv {
    fn spec(&self) -> EnvSpec {
        EnvSpec {
            tick_s: self.tick_s,
            sensor_period_s: self.tick_s,
            floor_m: 0.0,
            max_height_m: self.plant.max_height_m(),
        }
    }

    fn reset(&mut self, seed: u64) -> Result<Observation, EnvError> {
        let mut sensor = Ultrasound::new(&self.config.sensor, stream(seed, SENSOR_STREAM));
        let height_m = self.config.start_height_m;
        let first = RangeReading {
            t_s: 0.0,
            range_m: sensor.measure(height_m),
        };
        let last_range_m = first.range_m;
        self.run = Some(Run {
            t_s: 0.0,
            ticks: 0,
            state: PlantState {
                height_m,
                velocity_mps: 0.0,
                rotor_speed: 0.0,
            },
            gust: Gust::new(&self.config.gust, self.substep_s, stream(seed, GUST_STREAM)),
            sensor,
            lifted_off: height_m > LIFT_OFF_HEIGHT_M,
            collisions: Vec::new(),
            last_command: 0.0,
            fault_rng: stream(seed, FAULT_STREAM),
            last_range_m,
        });
        Ok(Observation {
            readings: vec![first],
        })
    }

    fn step(&mut self, command: MotorCommand) -> Result<Step, EnvError> {
        let run = self.run.as_mut().ok_or(EnvError::NotReset)?;
        let u = command.value();
        run.last_command = u;
        let mut terminated = false;
        for _ in 0..self.substeps {
            let forces = ExternalForces {
                net_lift_n: net_lift_n(
                    self.config.hull.trim_net_lift_n,
                    &self.config.scenario,
                    run.t_s,
                ),
                gust_n: run.gust.force_n(),
            };
            let impact = self.plant.step(&mut run.state, u, forces, self.substep_s);
            run.gust.advance();
            run.t_s += self.substep_s;
            if run.state.height_m > LIFT_OFF_HEIGHT_M {
                run.lifted_off = true;
            }
            if let (Some((surface, impact_speed_mps)), true) = (impact, run.lifted_off) {
                run.collisions.push(Collision {
                    t_s: run.t_s,
                    surface,
                    impact_speed_mps,
                });
                terminated |= self.config.terminate_on_collision;
            }
        }
        let state = run.state;
        if !(state.height_m.is_finite()
            && state.velocity_mps.is_finite()
            && state.rotor_speed.is_finite())
        {
            // Stiff settings (huge drag or damping for the step) blow the
            // integration up; no NaN may leave the simulator.
            return Err(EnvError::Invalid(format!(
                "the simulated state is no longer finite at t = {:.3} s (height {}, velocity {}): these settings make the integration unstable; try a smaller sim.integration_step_s or milder hull, motor or gust values",
                run.t_s, state.height_m, state.velocity_mps
            )));
        }
        run.ticks += 1;
        // Re-derive time from the tick count so it does not drift by rounding.
        run.t_s = run.ticks as f64 * self.tick_s;
        let measured = run.sensor.measure(run.state.height_m);
        let fault = self
            .config
            .scenario
            .sensor_faults
            .iter()
            .find(|f| f.active_at(run.t_s))
            .map(|f| f.kind);
        let range_m = match fault {
            None => {
                run.last_range_m = measured;
                measured
            }
            Some(SensorFaultKind::Dropout) => None,
            Some(SensorFaultKind::Stuck) => run.last_range_m,
            Some(SensorFaultKind::Spikes) => {
                let s = &self.config.sensor;
                let at: f64 = rand::Rng::gen(&mut run.fault_rng);
                Some(s.min_range_m + at * (s.max_range_m - s.min_range_m))
            }
        };
        let reading = RangeReading {
            t_s: run.t_s,
            range_m,
        };
        Ok(Step {
            observation: Observation {
                readings: vec![reading],
            },
            terminated,
            truncated: false,
        })
    }
}

impl GroundTruth for SimEnv {
    fn true_state(&self) -> Option<TrueState> {
        self.run.as_ref().map(|run| TrueState {
            t_s: run.t_s,
            height_m: run.state.height_m,
            velocity_mps: run.state.velocity_mps,
            collisions: run.collisions.len() as u32,
        })
    }
}
