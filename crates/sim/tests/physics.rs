//! The plant against closed-form solutions, and invariants over random flights.

use approx::assert_relative_eq;
use blimp_core::{Env, GroundTruth, MotorCommand};
use blimp_sim::config::{HullConfig, MotorConfig};
use blimp_sim::plant::{ExternalForces, Plant, PlantState};
use blimp_sim::{SimConfig, SimEnv};
use proptest::prelude::*;

fn plant(drag_coefficient: f64, linear_damping: f64) -> Plant {
    let mut config = SimConfig {
        hull: HullConfig {
            drag_coefficient,
            linear_damping_n_s_per_m: linear_damping,
            ..HullConfig::default()
        },
        motors: MotorConfig::default(),
        ..SimConfig::default()
    };
    // A tall hall, so that no closed-form flight meets the ceiling.
    config.hall.ceiling_m = 50.0;
    Plant::from_config(&config)
}

fn fly(plant: &Plant, state: &mut PlantState, command: f64, net_lift_n: f64, seconds: f64) {
    let dt = 0.01;
    let forces = ExternalForces {
        net_lift_n,
        gust_n: 0.0,
    };
    for _ in 0..(seconds / dt).round() as usize {
        plant.step(state, command, forces, dt);
    }
}

#[test]
fn constant_force_without_drag_is_uniform_acceleration() {
    let plant = plant(0.0, 0.0);
    let lift = 0.004;
    let mut s = PlantState {
        height_m: 1.0,
        velocity_mps: 0.0,
        rotor_speed: 0.0,
    };
    fly(&plant, &mut s, 0.0, lift, 10.0);
    let a = lift / plant.hull().effective_mass_kg();
    assert_relative_eq!(s.height_m, 1.0 + 0.5 * a * 100.0, epsilon = 1e-9);
    assert_relative_eq!(s.velocity_mps, a * 10.0, epsilon = 1e-9);
}

#[test]
fn linear_damping_relaxes_exponentially_to_terminal_velocity() {
    let c = 0.05;
    let plant = plant(0.0, c);
    let lift = 0.002;
    let m = plant.hull().effective_mass_kg();
    let mut s = PlantState {
        height_m: 1.0,
        velocity_mps: -0.1,
        rotor_speed: 0.0,
    };
    fly(&plant, &mut s, 0.0, lift, 8.0);
    let v_inf = lift / c;
    let expected = v_inf + (-0.1 - v_inf) * (-c * 8.0 / m).exp();
    assert_relative_eq!(s.velocity_mps, expected, epsilon = 1e-8);
}

#[test]
fn quadratic_drag_fall_follows_tanh() {
    let plant = plant(0.8, 0.0);
    let weight = 0.01; // net lift -10 mN: heavy
    let k = plant.hull().quadratic_drag_n_s2_per_m2;
    let m = plant.hull().effective_mass_kg();
    let mut s = PlantState {
        height_m: 40.0,
        velocity_mps: 0.0,
        rotor_speed: 0.0,
    };
    fly(&plant, &mut s, 0.0, -weight, 5.0);
    let v_t = (weight / k).sqrt();
    let expected = -v_t * (5.0 * (weight * k).sqrt() / m).tanh();
    assert_relative_eq!(s.velocity_mps, expected, epsilon = 1e-8);
}

#[test]
fn rotor_speed_follows_a_first_order_lag() {
    let plant = plant(0.8, 0.048);
    let mut s = PlantState {
        height_m: 10.0,
        velocity_mps: 0.0,
        rotor_speed: 0.0,
    };
    fly(&plant, &mut s, 0.6, 0.0, 0.3);
    let target = plant.motors().commanded_speed(0.6);
    assert_relative_eq!(
        s.rotor_speed,
        target * (1.0 - (-1.0f64).exp()),
        epsilon = 1e-8
    );
}

#[test]
fn full_thrust_climbs_at_a_few_tens_of_cm_per_second() {
    let mut env = SimEnv::new(SimConfig {
        gust: blimp_sim::config::GustConfig {
            force_std_n: 0.0,
            ..Default::default()
        },
        ..SimConfig::default()
    })
    .expect("default config is valid");
    env.reset(0).expect("reset");
    let up = MotorCommand::new(0.8).expect("in range");
    for _ in 0..80 {
        env.step(up).expect("step");
    }
    let v = env.true_state().expect("reset").velocity_mps;
    assert!((0.2..0.5).contains(&v), "climb rate {v} m/s");
}

#[test]
fn resting_on_the_floor_is_not_a_collision_but_landing_is() {
    // Without gusts: a 3 mN updraught would lift a 3 mN-heavy blimp off the floor.
    let mut env = SimEnv::new(SimConfig {
        gust: blimp_sim::config::GustConfig {
            force_std_n: 0.0,
            ..Default::default()
        },
        ..SimConfig::default()
    })
    .expect("valid");
    env.reset(3).expect("reset");
    for _ in 0..100 {
        env.step(MotorCommand::ZERO).expect("step");
    }
    let truth = env.true_state().expect("reset");
    assert_eq!(truth.height_m, 0.0, "a heavy blimp stays on the floor");
    assert_eq!(truth.collisions, 0);
    for _ in 0..60 {
        env.step(MotorCommand::new(0.8).expect("in range"))
            .expect("step");
    }
    for _ in 0..600 {
        env.step(MotorCommand::new(-0.8).expect("in range"))
            .expect("step");
    }
    let truth = env.true_state().expect("reset");
    assert_eq!(truth.height_m, 0.0);
    assert_eq!(truth.collisions, 1, "one landing after lift-off");
}

#[test]
fn same_seed_same_flight_different_seed_different_flight() {
    let run = |seed| {
        let mut env = SimEnv::new(SimConfig::default()).expect("valid");
        let mut readings = vec![];
        env.reset(seed).expect("reset");
        for i in 0..300 {
            let u = if i < 100 { 0.6 } else { 0.2 };
            let step = env
                .step(MotorCommand::new(u).expect("in range"))
                .expect("step");
            readings.extend(step.observation.readings.iter().map(|r| r.range_m));
        }
        (readings, env.true_state().expect("reset").height_m)
    };
    assert_eq!(run(11), run(11));
    assert_ne!(run(11), run(12));
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(24))]
    #[test]
    fn any_command_sequence_keeps_the_blimp_in_the_hall(
        commands in proptest::collection::vec(-0.8f64..=0.8, 20..60),
        seed in 0u64..1000,
    ) {
        let mut env = SimEnv::new(SimConfig::default()).expect("valid");
        let max = env.spec().max_height_m;
        env.reset(seed).expect("reset");
        for u in commands {
            for _ in 0..20 {
                env.step(MotorCommand::new(u).expect("in range")).expect("step");
                let t = env.true_state().expect("reset");
                prop_assert!(t.height_m.is_finite() && t.velocity_mps.is_finite());
                prop_assert!(t.height_m >= 0.0 && t.height_m <= max);
            }
        }
    }
}
