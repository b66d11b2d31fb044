//! The thrust motors: dead zone, first-order rotor lag, quadratic thrust curve.
//!
//! * Below the dead zone (`|u| <= u_dz`) the motor's static friction is not
//!   overcome and the rotor does not turn. Above it the steady rotor speed is
//!   proportional to the excess command, normalised to 1 at `|u| = 1`:
//!   `w_cmd(u) = sign(u) (|u| - u_dz) / (1 - u_dz)`.
//! * The rotor speed follows with a first-order lag, `dw/dt = (w_cmd - w) / tau`.
//! * Thrust grows with the square of rotor speed (momentum theory:
//!   `T ~ rho n^2 D^4 C_T`), `T = N T_max w |w|`, scaled by the reverse ratio
//!   when the rotor turns backwards.
//!
//! The commanded-to-steady thrust map is therefore zero across the dead zone
//! and non-linear outside it, which is why the paper's PD^2-T_2 needs a
//! virtual PWM to produce small average thrusts.

use crate::config::MotorConfig;

/// The motor pair's static model; the rotor speed is state kept by the plant.
#[derive(Debug, Clone, PartialEq)]
pub struct Motors {
    config: MotorConfig,
}

impl Motors {
    /// Motors with the given (validated) configuration.
    pub fn new(config: &MotorConfig) -> Motors {
        Motors {
            config: config.clone(),
        }
    }

    /// The steady normalised rotor speed a command asks for, in `[-1, 1]`.
    pub fn commanded_speed(&self, command: f64) -> f64 {
        let dz = self.config.dead_zone;
        let magnitude = command.abs();
        if magnitude <= dz {
            0.0
        } else {
            command.signum() * ((magnitude - dz) / (1.0 - dz)).min(1.0)
        }
    }

    /// Rate of change of the normalised rotor speed, 1/s.
    pub fn speed_rate(&self, speed: f64, command: f64) -> f64 {
        (self.commanded_speed(command) - speed) / self.config.lag_s
    }

    /// Total thrust of all motors at a normalised rotor speed, newtons (positive = up).
    pub fn thrust_n(&self, speed: f64) -> f64 {
        let per_motor = self.config.max_thrust_per_motor_n * speed * speed.abs();
        let direction = if speed < 0.0 {
            self.config.reverse_thrust_ratio
        } else {
            1.0
        };
        f64::from(self.config.count) * per_motor * direction
    }

    /// Thrust once the rotor has settled at a constant command, newtons.
    pub fn steady_thrust_n(&self, command: f64) -> f64 {
        self.thrust_n(self.commanded_speed(command))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use approx::assert_relative_eq;

    #[test]
    fn dead_zone_gives_no_thrust_and_curve_is_monotone() {
        let motors = Motors::new(&MotorConfig::default());
        assert_eq!(motors.steady_thrust_n(0.15), 0.0);
        assert_eq!(motors.steady_thrust_n(-0.1), 0.0);
        let mut last = f64::NEG_INFINITY;
        for i in 0..=160 {
            let u = -0.8 + 0.01 * f64::from(i);
            let t = motors.steady_thrust_n(u);
            assert!(t >= last, "thrust not monotone at u = {u}");
            last = t;
        }
        // Full forward: 2 motors * 60 mN * ((0.8 - 0.15) / 0.85)^2.
        let expected = 2.0 * 0.06 * (0.65f64 / 0.85).powi(2);
        assert_relative_eq!(motors.steady_thrust_n(0.8), expected, epsilon = 1e-12);
        assert_relative_eq!(
            motors.steady_thrust_n(-0.8),
            -0.75 * expected,
            epsilon = 1e-12
        );
    }
}
