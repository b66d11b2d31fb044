//! The parameters the fit estimates, how the optimiser sees them, and how
//! they become a simulator configuration.
//!
//! With a height sensor alone, the forces are seen only through the
//! accelerations they give: scaling every force and the mass by one factor
//! leaves every height trajectory unchanged. So the forces (net lift,
//! thrust, drag, gust) are identified relative to the effective mass of the
//! hull the base configuration describes (its geometry is taken as given;
//! the default envelope when none is), and [`per_mass`] gives the
//! comparable ratios. The dead zone, the motor lag, the reverse thrust
//! ratio, the gust correlation time, the reading noise and the delay are
//! identified on their own.

use blimp_sim::hull::Hull;
use blimp_sim::SimConfig;
use serde::{Deserialize, Serialize};

/// The identified model's parameters, in the simulator's units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Params {
    /// Net static lift at the start of the flight, N (`sim.hull.trim_net_lift_n`).
    pub trim_net_lift_n: f64,
    /// Drift of the net lift, N/s (`sim.scenario.lift_drift_n_per_s`).
    pub lift_drift_n_per_s: f64,
    /// Thrust of one motor at full forward speed, N (`sim.motors.max_thrust_per_motor_n`).
    pub max_thrust_per_motor_n: f64,
    /// Reverse over forward thrust (`sim.motors.reverse_thrust_ratio`).
    pub reverse_thrust_ratio: f64,
    /// Commands at or below it give no thrust (`sim.motors.dead_zone`).
    pub dead_zone: f64,
    /// Rotor time constant, s (`sim.motors.lag_s`).
    pub lag_s: f64,
    /// Vertical drag coefficient on the planform area (`sim.hull.drag_coefficient`).
    pub drag_coefficient: f64,
    /// Linear damping, N s/m (`sim.hull.linear_damping_n_s_per_m`).
    pub linear_damping_n_s_per_m: f64,
    /// Stationary standard deviation of the gust force, N (`sim.gust.force_std_n`).
    pub gust_force_std_n: f64,
    /// Correlation time of the gusts, s (`sim.gust.correlation_time_s`).
    pub gust_correlation_time_s: f64,
    /// Standard deviation of a reading about the truth, quantisation
    /// included, m (`sim.sensor.noise_std_m` is this without the quantisation).
    pub reading_std_m: f64,
    /// Time from a command to its first effect on the readings, s (the link's
    /// latency and the sensor's; the simulator has none).
    pub delay_s: f64,
}

/// How one parameter is mapped onto the optimiser's unbounded coordinate.
#[derive(Debug, Clone, Copy)]
enum Map {
    /// `p = scale * x` (signed quantities).
    Linear { scale: f64 },
    /// `p = exp(x)` (positive quantities; a step in `x` is a relative change).
    Log,
    /// `p = lo + (hi - lo) / (1 + exp(-x))` (bounded ratios).
    Logistic { lo: f64, hi: f64 },
}

impl Map {
    fn to_param(self, x: f64) -> f64 {
        match self {
            Map::Linear { scale } => scale * x,
            Map::Log => x.exp(),
            Map::Logistic { lo, hi } => lo + (hi - lo) / (1.0 + (-x).exp()),
        }
    }

    fn to_x(self, p: f64) -> f64 {
        match self {
            Map::Linear { scale } => p / scale,
            Map::Log => p.max(1e-12).ln(),
            Map::Logistic { lo, hi } => {
                let f = ((p - lo) / (hi - lo)).clamp(1e-6, 1.0 - 1e-6);
                (f / (1.0 - f)).ln()
            }
        }
    }

    /// `dp/dx` at `x`.
    fn slope(self, x: f64) -> f64 {
        match self {
            Map::Linear { scale } => scale,
            Map::Log => x.exp(),
            Map::Logistic { lo, hi } => {
                let s = 1.0 / (1.0 + (-x).exp());
                (hi - lo) * s * (1.0 - s)
            }
        }
    }
}

/// One fitted parameter: its configuration key, unit and map.
#[derive(Debug, Clone, Copy)]
pub struct Fitted {
    /// The key in a configuration file, e.g. `sim.motors.lag_s`.
    pub key: &'static str,
    /// Unit, as written beside it.
    pub unit: &'static str,
    map: Map,
    get: fn(&Params) -> f64,
    set: fn(&mut Params, f64),
}

/// The parameters the optimiser moves, in its coordinate order. The delay
/// is not among them: it is chosen from a grid (a likelihood in a delay is
/// a staircase at the reading period).
pub const FITTED: [Fitted; 11] = [
    Fitted {
        key: "sim.hull.trim_net_lift_n",
        unit: "N",
        // 5 mN per unit: the trims of small blimps are a few mN.
        map: Map::Linear { scale: 0.005 },
        get: |p| p.trim_net_lift_n,
        set: |p, v| p.trim_net_lift_n = v,
    },
    Fitted {
        key: "sim.scenario.lift_drift_n_per_s",
        unit: "N/s",
        // 10 uN/s per unit: a leaky envelope's helium loss.
        map: Map::Linear { scale: 1e-5 },
        get: |p| p.lift_drift_n_per_s,
        set: |p, v| p.lift_drift_n_per_s = v,
    },
    Fitted {
        key: "sim.motors.max_thrust_per_motor_n",
        unit: "N",
        map: Map::Log,
        get: |p| p.max_thrust_per_motor_n,
        set: |p, v| p.max_thrust_per_motor_n = v,
    },
    Fitted {
        key: "sim.motors.reverse_thrust_ratio",
        unit: "",
        // Propellers reversed give 0.6-0.8 of their forward thrust; the
        // configuration allows [0, 1].
        map: Map::Logistic { lo: 0.05, hi: 1.0 },
        get: |p| p.reverse_thrust_ratio,
        set: |p, v| p.reverse_thrust_ratio = v,
    },
    Fitted {
        key: "sim.motors.dead_zone",
        unit: "",
        // A dead zone over 0.7 would leave no thrust below the 0.8 limit.
        map: Map::Logistic { lo: 0.0, hi: 0.7 },
        get: |p| p.dead_zone,
        set: |p, v| p.dead_zone = v,
    },
    Fitted {
        key: "sim.motors.lag_s",
        unit: "s",
        // At least twice the filter's 25 ms integration step: RK4 is
        // unstable for lags under 9 ms and inaccurate near it, and a lag that
        // short is a delay, which the delay grid models. Small coreless
        // motors take ~0.1 s.
        map: Map::Logistic { lo: 0.05, hi: 10.0 },
        get: |p| p.lag_s,
        set: |p, v| p.lag_s = v,
    },
    Fitted {
        key: "sim.hull.drag_coefficient",
        unit: "",
        // The configuration's range, (0, 10].
        map: Map::Logistic { lo: 0.01, hi: 10.0 },
        get: |p| p.drag_coefficient,
        set: |p, v| p.drag_coefficient = v,
    },
    Fitted {
        key: "sim.hull.linear_damping_n_s_per_m",
        unit: "N s/m",
        map: Map::Log,
        get: |p| p.linear_damping_n_s_per_m,
        set: |p, v| p.linear_damping_n_s_per_m = v,
    },
    Fitted {
        key: "sim.gust.force_std_n",
        unit: "N",
        map: Map::Log,
        get: |p| p.gust_force_std_n,
        set: |p, v| p.gust_force_std_n = v,
    },
    Fitted {
        key: "sim.gust.correlation_time_s",
        unit: "s",
        map: Map::Log,
        get: |p| p.gust_correlation_time_s,
        set: |p, v| p.gust_correlation_time_s = v,
    },
    Fitted {
        key: "sim.sensor.noise_std_m",
        unit: "m",
        map: Map::Log,
        get: |p| p.reading_std_m,
        set: |p, v| p.reading_std_m = v,
    },
];

impl Fitted {
    /// The parameter's value in `params`.
    pub fn value(&self, params: &Params) -> f64 {
        (self.get)(params)
    }

    /// The short name: the last part of the key.
    pub fn name(&self) -> &'static str {
        self.key.rsplit('.').next().unwrap_or(self.key)
    }
}

/// Standard deviation of a reading quantised to `resolution_m` with
/// Gaussian noise `noise_std_m` before it (Sheppard's correction).
pub fn reading_std_m(noise_std_m: f64, resolution_m: f64) -> f64 {
    (noise_std_m * noise_std_m + resolution_m * resolution_m / 12.0).sqrt()
}

impl Params {
    /// The parameters a simulator configuration flies with (delay 0).
    pub fn from_sim(sim: &SimConfig) -> Params {
        Params {
            trim_net_lift_n: sim.hull.trim_net_lift_n,
            lift_drift_n_per_s: sim.scenario.lift_drift_n_per_s,
            max_thrust_per_motor_n: sim.motors.max_thrust_per_motor_n,
            reverse_thrust_ratio: sim.motors.reverse_thrust_ratio,
            dead_zone: sim.motors.dead_zone,
            lag_s: sim.motors.lag_s,
            drag_coefficient: sim.hull.drag_coefficient,
            linear_damping_n_s_per_m: sim.hull.linear_damping_n_s_per_m,
            gust_force_std_n: sim.gust.force_std_n,
            gust_correlation_time_s: sim.gust.correlation_time_s,
            reading_std_m: reading_std_m(sim.sensor.noise_std_m, sim.sensor.resolution_m),
            delay_s: 0.0,
        }
    }

    /// `base` with these parameters in it: its geometry, hall, sensor rate,
    /// resolution and range, payload steps and faults kept.
    pub fn apply(&self, base: &SimConfig) -> SimConfig {
        let mut sim = base.clone();
        sim.hull.trim_net_lift_n = self.trim_net_lift_n;
        sim.scenario.lift_drift_n_per_s = self.lift_drift_n_per_s;
        sim.motors.max_thrust_per_motor_n = self.max_thrust_per_motor_n;
        sim.motors.reverse_thrust_ratio = self.reverse_thrust_ratio;
        sim.motors.dead_zone = self.dead_zone;
        sim.motors.lag_s = self.lag_s;
        sim.hull.drag_coefficient = self.drag_coefficient;
        sim.hull.linear_damping_n_s_per_m = self.linear_damping_n_s_per_m;
        sim.gust.force_std_n = self.gust_force_std_n;
        sim.gust.correlation_time_s = self.gust_correlation_time_s;
        let quantisation = base.sensor.resolution_m * base.sensor.resolution_m / 12.0;
        sim.sensor.noise_std_m = (self.reading_std_m.powi(2) - quantisation).max(0.0).sqrt();
        sim
    }

    /// The optimiser's coordinates of these parameters.
    pub fn to_x(&self) -> Vec<f64> {
        FITTED.iter().map(|f| f.map.to_x((f.get)(self))).collect()
    }

    /// The parameters at coordinates `x` (the delay taken from `self`).
    pub fn with_x(&self, x: &[f64]) -> Params {
        let mut p = *self;
        for (f, xi) in FITTED.iter().zip(x) {
            (f.set)(&mut p, f.map.to_param(*xi));
        }
        p
    }

    /// `dp_i/dx_i` at coordinates `x`, for carrying uncertainties over.
    pub fn slopes(x: &[f64]) -> Vec<f64> {
        FITTED
            .iter()
            .zip(x)
            .map(|(f, xi)| f.map.slope(*xi))
            .collect()
    }
}

/// The quantities a height sensor sees of a configuration, each with its
/// name and unit: the forces per effective mass (m/s^2, or 1/m and 1/s for
/// the drags) and the parameters seen on their own. Two blimps with the
/// same values fly the same height trajectories.
pub fn per_mass(sim: &SimConfig) -> Vec<(&'static str, &'static str, f64)> {
    let hull = Hull::new(&sim.hull);
    let mass = hull.effective_mass_kg();
    let full_thrust = f64::from(sim.motors.count) * sim.motors.max_thrust_per_motor_n;
    let drag =
        |v: f64| hull.quadratic_drag_n_s2_per_m2 * v * v + sim.hull.linear_damping_n_s_per_m * v;
    vec![
        ("trim / mass", "m/s^2", sim.hull.trim_net_lift_n / mass),
        (
            "lift drift / mass",
            "m/s^3",
            sim.scenario.lift_drift_n_per_s / mass,
        ),
        ("full thrust / mass", "m/s^2", full_thrust / mass),
        ("reverse thrust ratio", "", sim.motors.reverse_thrust_ratio),
        ("dead zone", "", sim.motors.dead_zone),
        ("motor lag", "s", sim.motors.lag_s),
        (
            "quadratic drag / mass",
            "1/m",
            hull.quadratic_drag_n_s2_per_m2 / mass,
        ),
        (
            "linear damping / mass",
            "1/s",
            sim.hull.linear_damping_n_s_per_m / mass,
        ),
        // The two drag terms trade against each other over the speeds a
        // hall allows (a few tenths of a m/s); the drag force they give
        // together at a slow and a fast speed is what a flight pins down.
        ("drag at 0.1 m/s / mass", "m/s^2", drag(0.1) / mass),
        ("drag at 0.3 m/s / mass", "m/s^2", drag(0.3) / mass),
        ("gust force / mass", "m/s^2", sim.gust.force_std_n / mass),
        ("gust correlation time", "s", sim.gust.correlation_time_s),
        (
            "reading noise",
            "m",
            reading_std_m(sim.sensor.noise_std_m, sim.sensor.resolution_m),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coordinates_round_trip_and_apply_keeps_the_geometry() {
        let sim = SimConfig::default();
        let p = Params::from_sim(&sim);
        let back = p.with_x(&p.to_x());
        for f in FITTED {
            let (a, b) = (f.value(&p), f.value(&back));
            assert!(
                (a - b).abs() <= 1e-9 * a.abs().max(1e-9),
                "{}: {a} vs {b}",
                f.key
            );
        }
        let applied = p.apply(&sim);
        assert_eq!(applied.hull.length_m, sim.hull.length_m);
        assert!((applied.sensor.noise_std_m - sim.sensor.noise_std_m).abs() < 1e-12);
        assert_eq!(Params::from_sim(&applied), p);
    }

    #[test]
    fn the_bounded_parameters_stay_inside_the_configuration_at_any_coordinate() {
        let sim = SimConfig::default();
        let p = Params::from_sim(&sim);
        for far in [-40.0, 40.0] {
            let mut x = p.to_x();
            for key in [
                "sim.motors.reverse_thrust_ratio",
                "sim.motors.dead_zone",
                "sim.motors.lag_s",
                "sim.hull.drag_coefficient",
            ] {
                let i = FITTED.iter().position(|f| f.key == key).expect("fitted");
                x[i] = far;
            }
            let applied = p.with_x(&x).apply(&sim);
            assert!(applied.validate().is_ok(), "{far}: {applied:?}");
        }
    }

    #[test]
    fn per_mass_gives_a_finite_ratio_for_every_fitted_parameter() {
        let ratios = per_mass(&SimConfig::default());
        assert_eq!(ratios.len(), FITTED.len() + 2);
        assert!(ratios.iter().all(|(_, _, v)| v.is_finite()));
    }
}
