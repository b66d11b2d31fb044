//! The downward ultrasound range sensor.
//!
//! Each reading is, in this order: missing with probability
//! `dropout_probability` (no echo); a spurious echo uniform over
//! `[min_range, max_range]` with probability `spike_probability` (multipath);
//! otherwise the true range plus Gaussian noise. Ranges below the minimum read
//! as the minimum (the echo arrives while the transducer still rings), ranges
//! beyond the maximum give no echo, and every value is quantised to the
//! resolution (paper, Sec. VI: 1 cm).

use rand::Rng;
use rand_distr::StandardNormal;
use rand_pcg::Pcg64;

use crate::config::SensorConfig;

/// The sensor with its own random stream.
#[derive(Debug, Clone)]
pub struct Ultrasound {
    config: SensorConfig,
    rng: Pcg64,
}

impl Ultrasound {
    /// A sensor with the given (validated) configuration.
    pub fn new(config: &SensorConfig, rng: Pcg64) -> Ultrasound {
        Ultrasound {
            config: config.clone(),
            rng,
        }
    }

    /// Seconds between two readings.
    pub fn period_s(&self) -> f64 {
        1.0 / self.config.rate_hz
    }

    /// One reading of a true range, metres, or `None` if no echo came back.
    pub fn measure(&mut self, true_range_m: f64) -> Option<f64> {
        let c = &self.config;
        // Always draw the same number of variates so that a dropout does not
        // shift the noise of every later reading.
        let event: f64 = self.rng.gen();
        let spike_at: f64 = self.rng.gen();
        let noise: f64 = self.rng.sample(StandardNormal);
        if event < c.dropout_probability {
            return None;
        }
        let raw = if event < c.dropout_probability + c.spike_probability {
            c.min_range_m + spike_at * (c.max_range_m - c.min_range_m)
        } else {
            true_range_m + c.noise_std_m * noise
        };
        if raw > c.max_range_m {
            return None;
        }
        let ranged = raw.max(c.min_range_m);
        Some(if c.resolution_m > 0.0 {
            (ranged / c.resolution_m).round() * c.resolution_m
        } else {
            ranged
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn readings_are_quantised_ranged_and_have_the_configured_noise() {
        let config = SensorConfig {
            spike_probability: 0.0,
            dropout_probability: 0.0,
            ..SensorConfig::default()
        };
        let mut sensor = Ultrasound::new(&config, Pcg64::seed_from_u64(1));
        let n = 100_000;
        let mut sum_sq = 0.0;
        for _ in 0..n {
            let r = sensor.measure(1.234).expect("no dropouts configured");
            let steps = r / 0.01;
            assert!((steps - steps.round()).abs() < 1e-9, "not quantised: {r}");
            sum_sq += (r - 1.234).powi(2);
        }
        // Noise 1 cm plus quantisation: variance 1e-4 + 1e-4/12 (Sheppard).
        let expected = (1e-4f64 + 1e-4 / 12.0).sqrt();
        let rms = (sum_sq / n as f64).sqrt();
        assert!((rms / expected - 1.0).abs() < 0.03, "rms {rms}");
        assert_eq!(sensor.measure(0.0), Some(0.03));
        assert_eq!(sensor.measure(7.0), None);
    }

    #[test]
    fn spikes_and_dropouts_happen_at_their_rates() {
        let config = SensorConfig {
            spike_probability: 0.05,
            dropout_probability: 0.1,
            ..SensorConfig::default()
        };
        let mut sensor = Ultrasound::new(&config, Pcg64::seed_from_u64(2));
        let n = 100_000;
        let (mut missing, mut far) = (0, 0);
        for _ in 0..n {
            match sensor.measure(2.0) {
                None => missing += 1,
                Some(r) if (r - 2.0).abs() > 0.1 => far += 1,
                Some(_) => {}
            }
        }
        let missing_rate = f64::from(missing) / n as f64;
        // A uniform spike lands within 10 cm of the truth 3.4% of the time.
        let spike_rate = f64::from(far) / n as f64 / (1.0 - 0.2 / 5.97);
        assert!((missing_rate - 0.1).abs() < 0.005, "{missing_rate}");
        assert!((spike_rate - 0.05).abs() < 0.004, "{spike_rate}");
    }
}
