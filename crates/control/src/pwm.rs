//! The virtual PWM (paper, Sec. VI-C): small thrusts from a motor with a dead zone.
//!
//! A command inside the dead zone gives no thrust at all, so a linear
//! controller asking for a little thrust would get none. The virtual PWM takes
//! the thrust the controller wants and, where the motor cannot produce it
//! continuously, emits pulses of the smallest reliable command whose average
//! steady thrust equals the request. The pulses come from a first-order
//! sigma-delta modulator at the controller's rate, so the long-run average is
//! exact and no pulse pattern has to be stored.

use serde::{Deserialize, Serialize};

/// The controller designer's model of the motors (identified on a test
/// stand, paper Sec. VI: "the produced forces of the motors depending on the
/// control signals were determined on a measuring system").
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThrustModel {
    /// Commands with |u| at or below this give no thrust.
    pub dead_zone: f64,
    /// Total forward thrust at command 1.0, newtons.
    pub full_thrust_n: f64,
    /// Reverse thrust divided by forward thrust at the same |u|.
    pub reverse_ratio: f64,
}

impl ThrustModel {
    /// Steady thrust of a command, newtons: quadratic in the excess over the dead zone.
    pub fn thrust_n(&self, u: f64) -> f64 {
        let excess = ((u.abs() - self.dead_zone) / (1.0 - self.dead_zone)).max(0.0);
        let magnitude = self.full_thrust_n * excess * excess;
        if u >= 0.0 {
            magnitude
        } else {
            -magnitude * self.reverse_ratio
        }
    }

    /// The command with steady thrust `thrust_n` (clamped to what |u| <= 0.8 gives).
    pub fn command_for(&self, thrust_n: f64) -> f64 {
        let forward = thrust_n >= 0.0;
        let scale = if forward {
            self.full_thrust_n
        } else {
            self.full_thrust_n * self.reverse_ratio
        };
        if scale <= 0.0 || thrust_n == 0.0 {
            return 0.0;
        }
        let excess = (thrust_n.abs() / scale).sqrt();
        let u = (self.dead_zone + (1.0 - self.dead_zone) * excess).min(blimp_core::COMMAND_MAX);
        if forward {
            u
        } else {
            -u
        }
    }
}

/// Thrust request in, command out, with pulses below the smallest reliable thrust.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct VirtualPwm {
    model: ThrustModel,
    /// Smallest command used continuously, and the pulse command (|u|).
    pulse_command: f64,
    accumulator: f64,
}

impl VirtualPwm {
    /// A PWM for `model` that pulses with |u| = dead zone + `pulse_margin`.
    /// A margin of 0.05 keeps the pulse clear of the dead zone's edge, where
    /// a real motor stalls unpredictably.
    pub fn new(model: ThrustModel, pulse_margin: f64) -> VirtualPwm {
        VirtualPwm {
            pulse_command: (model.dead_zone + pulse_margin).min(blimp_core::COMMAND_MAX),
            model,
            accumulator: 0.0,
        }
    }

    /// Forget the modulator's state.
    pub fn reset(&mut self) {
        self.accumulator = 0.0;
    }

    /// The command for this tick given the wanted thrust, newtons.
    pub fn command(&mut self, thrust_n: f64) -> f64 {
        let pulse_forward = self.model.thrust_n(self.pulse_command);
        let pulse_reverse = -self.model.thrust_n(-self.pulse_command);
        if thrust_n >= pulse_forward || thrust_n <= -pulse_reverse {
            self.accumulator = 0.0;
            return self.model.command_for(thrust_n);
        }
        // Sigma-delta: the fraction of ticks pulsing equals the thrust ratio.
        let fraction = if thrust_n >= 0.0 {
            thrust_n / pulse_forward
        } else {
            thrust_n / pulse_reverse
        };
        self.accumulator += fraction;
        if self.accumulator >= 0.5 {
            self.accumulator -= 1.0;
            self.pulse_command
        } else if self.accumulator <= -0.5 {
            self.accumulator += 1.0;
            -self.pulse_command
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn model() -> ThrustModel {
        ThrustModel {
            dead_zone: 0.15,
            full_thrust_n: 0.12,
            reverse_ratio: 0.75,
        }
    }

    #[test]
    fn command_for_inverts_the_thrust_curve() {
        let m = model();
        for u in [0.2, 0.35, 0.5, 0.8, -0.3, -0.8] {
            let back = m.command_for(m.thrust_n(u));
            assert!((back - u).abs() < 1e-12, "{u} -> {back}");
        }
    }

    #[test]
    fn pwm_average_thrust_matches_the_request() {
        let m = model();
        let pulse = m.thrust_n(0.2);
        for wanted in [
            0.0,
            0.1 * pulse,
            0.37 * pulse,
            0.9 * pulse,
            -0.5 * pulse,
            2.0 * pulse,
        ] {
            let mut pwm = VirtualPwm::new(m, 0.05);
            let ticks = 10_000;
            let total: f64 = (0..ticks).map(|_| m.thrust_n(pwm.command(wanted))).sum();
            let average = total / f64::from(ticks);
            assert!(
                (average - wanted).abs() <= 1e-3 * pulse,
                "wanted {wanted:e} N, got {average:e} N"
            );
        }
    }
}
