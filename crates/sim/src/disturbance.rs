//! Disturbances: a coloured-noise gust force and the slow drift of static lift.
//!
//! The gust force is an Ornstein-Uhlenbeck process with stationary standard
//! deviation `sigma` and correlation time `tau`, advanced with its exact
//! discretisation over a step `dt`:
//! `g' = g exp(-dt/tau) + sigma sqrt(1 - exp(-2 dt/tau)) xi`, `xi ~ N(0, 1)`.
//! It is drawn from its own random stream, so the same seed gives the same
//! gusts whatever the controller does.

use rand::Rng;
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;

use crate::config::{GustConfig, ScenarioConfig};

/// The Ornstein-Uhlenbeck gust force.
#[derive(Debug, Clone)]
pub struct Gust {
    decay: f64,
    innovation_std_n: f64,
    force_n: f64,
    rng: Pcg64,
}

impl Gust {
    /// A gust process for steps of `dt_s` seconds, started from its stationary distribution.
    pub fn new(config: &GustConfig, dt_s: f64, mut rng: Pcg64) -> Gust {
        let decay = (-dt_s / config.correlation_time_s).exp();
        let innovation_std_n = config.force_std_n * (1.0 - decay * decay).sqrt();
        let xi: f64 = rng.sample(StandardNormal);
        Gust {
            decay,
            innovation_std_n,
            force_n: config.force_std_n * xi,
            rng,
        }
    }

    /// The current gust force, newtons (positive = up).
    pub fn force_n(&self) -> f64 {
        self.force_n
    }

    /// Advance one step.
    pub fn advance(&mut self) {
        let xi: f64 = self.rng.sample(StandardNormal);
        self.force_n = self.force_n * self.decay + self.innovation_std_n * xi;
    }
}

/// Net static lift over time: trim plus drift plus payload steps, newtons.
pub fn net_lift_n(trim_n: f64, scenario: &ScenarioConfig, t_s: f64) -> f64 {
    let payload: f64 = scenario
        .payload_steps
        .iter()
        .filter(|step| t_s >= step.t_s)
        .map(|step| step.delta_lift_n)
        .sum();
    let drifting_s = (t_s - scenario.lift_drift_from_s).max(0.0);
    trim_n + scenario.lift_drift_n_per_s * drifting_s + payload
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn gust_has_the_configured_stationary_std_and_correlation() {
        let config = GustConfig {
            force_std_n: 0.003,
            correlation_time_s: 3.0,
        };
        let dt = 0.1;
        let mut gust = Gust::new(&config, dt, Pcg64::seed_from_u64(7));
        let n = 400_000;
        let lag = 30; // 3 s = one correlation time
        let mut xs = Vec::with_capacity(n);
        for _ in 0..n {
            gust.advance();
            xs.push(gust.force_n());
        }
        let mean = xs.iter().sum::<f64>() / n as f64;
        let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n as f64;
        let cov = (0..n - lag)
            .map(|i| (xs[i] - mean) * (xs[i + lag] - mean))
            .sum::<f64>()
            / (n - lag) as f64;
        assert!(
            (var.sqrt() / 0.003 - 1.0).abs() < 0.05,
            "std {}",
            var.sqrt()
        );
        // Autocorrelation at one correlation time is exp(-1).
        assert!(
            (cov / var - (-1.0f64).exp()).abs() < 0.05,
            "rho {}",
            cov / var
        );
    }

    #[test]
    fn payload_steps_and_drift_add_up() {
        let scenario = ScenarioConfig {
            lift_drift_n_per_s: -1e-5,
            payload_steps: vec![crate::config::PayloadStep {
                t_s: 10.0,
                delta_lift_n: -0.002,
            }],
            sensor_faults: Vec::new(),
            lift_drift_from_s: 0.0,
        };
        assert_eq!(net_lift_n(0.001, &scenario, 0.0), 0.001);
        assert!((net_lift_n(0.001, &scenario, 20.0) - (0.001 - 2e-4 - 0.002)).abs() < 1e-15);
        // A drift from 15 s on has drifted for 5 s at 20 s, and not at 10 s.
        let late = ScenarioConfig {
            lift_drift_from_s: 15.0,
            ..scenario
        };
        assert_eq!(net_lift_n(0.001, &late, 9.0), 0.001);
        assert!((net_lift_n(0.001, &late, 20.0) - (0.001 - 5e-5 - 0.002)).abs() < 1e-15);
    }
}
