//! Every physical parameter of the simulated blimp, with its unit, default and source.
//!
//! The defaults describe the paper's vehicle (Sec. III): a commercial 1.8 m
//! envelope carrying a ~200 g gondola with two thrust motors, flying in a
//! factory hall with a 5 m ceiling (Sec. V). Where the paper gives no number,
//! the reason for the value is written beside the field.

use blimp_core::{FieldDocs, FieldError, Fields};
use documented::DocumentedFields;
use serde::{Deserialize, Serialize};

/// Standard gravity, m/s^2 (ISO 80000-3).
pub const GRAVITY_MPS2: f64 = 9.80665;

/// The complete simulator configuration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct SimConfig {
    /// The envelope, its air and its mass.
    pub hull: HullConfig,
    /// The two thrust motors.
    pub motors: MotorConfig,
    /// Vertical air currents in the hall.
    pub gust: GustConfig,
    /// Slow changes of the static lift: helium loss, temperature, payload.
    pub scenario: ScenarioConfig,
    /// The flight space.
    pub hall: HallConfig,
    /// The downward ultrasound range sensor.
    pub sensor: SensorConfig,
    /// Integration step of the dynamics, seconds.
    pub integration_step_s: f64,
    /// Height of the sensor above the floor at reset, metres (0 = resting on the floor).
    pub start_height_m: f64,
    /// End the episode (`terminated`) at a collision instead of flying on.
    pub terminate_on_collision: bool,
}

impl Default for SimConfig {
    fn default() -> Self {
        SimConfig {
            hull: HullConfig::default(),
            motors: MotorConfig::default(),
            gust: GustConfig::default(),
            scenario: ScenarioConfig::default(),
            hall: HallConfig::default(),
            sensor: SensorConfig::default(),
            // 10 ms: 10 RK4 steps per 100 ms sensor period; the fastest time
            // constant (motor lag, 0.3 s) is 30 steps long, so RK4 is far inside
            // its stability region and its error is below 1e-8 m per second.
            integration_step_s: 0.01,
            // Online learning starts from switch-on, with the blimp on the floor.
            start_height_m: 0.0,
            // The paper's online learning never restarts the blimp (Sec. V).
            terminate_on_collision: false,
        }
    }
}

/// The envelope: a prolate ellipsoid of helium, with the gondola below it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct HullConfig {
    /// Envelope length, metres (paper, Sec. III: a commercial 1.8 m envelope).
    pub length_m: f64,
    /// Largest envelope diameter, metres. 0.6 m gives fineness ratio 3, typical
    /// of small indoor envelopes, and ~0.34 m^3 of helium: enough gross lift
    /// (~0.35 kg) for the paper's 200 g gondola plus envelope and ballast.
    pub diameter_m: f64,
    /// Drop from the envelope's underside to the range sensor at the gondola's
    /// bottom, metres (the gondola hangs under the envelope).
    pub gondola_drop_m: f64,
    /// Air density, kg/m^3: ISA at 20 degC and 1013.25 hPa.
    pub air_density_kg_m3: f64,
    /// Density of the lifting gas, kg/m^3: helium at 20 degC and 1013.25 hPa.
    pub helium_density_kg_m3: f64,
    /// Net static lift at trim (buoyancy minus weight), newtons; negative = heavy.
    /// Indoor blimps are trimmed slightly heavy so that they sink when the
    /// motors stop; -3 mN is 0.3 g, about 1% of the gondola's weight.
    pub trim_net_lift_n: f64,
    /// Drag coefficient for vertical motion, based on the area seen from above.
    /// A circular cylinder in subcritical cross-flow has C_d ~ 1.2; end effects of
    /// a fineness-3 body reduce it to ~0.6-0.8 (Hoerner, Fluid-Dynamic Drag,
    /// 1965, ch. 3): 0.8. At 0.3 m/s the Reynolds number is ~1.2e4 (subcritical).
    pub drag_coefficient: f64,
    /// Linear (viscous and skin-friction) damping, N s/m. GT-MAB's identified
    /// vertical damping is 0.048 N s/m (Cho et al., ICRA 2017); a larger hull has
    /// more, so that value is a lower bound taken as it is.
    pub linear_damping_n_s_per_m: f64,
}

impl HullConfig {
    /// Envelope volume, a prolate ellipsoid, cubic metres.
    pub fn volume_m3(&self) -> f64 {
        std::f64::consts::PI / 6.0 * self.length_m * self.diameter_m * self.diameter_m
    }

    /// Buoyancy of the helium minus its weight, newtons.
    pub fn gross_lift_n(&self) -> f64 {
        (self.air_density_kg_m3 - self.helium_density_kg_m3) * self.volume_m3() * GRAVITY_MPS2
    }

    /// Mass of envelope, gondola and ballast (everything but the helium)
    /// that leaves `trim_net_lift_n` of net lift, kg.
    pub fn structural_mass_kg(&self) -> f64 {
        (self.gross_lift_n() - self.trim_net_lift_n) / GRAVITY_MPS2
    }
}

impl Default for HullConfig {
    fn default() -> Self {
        HullConfig {
            length_m: 1.8,
            diameter_m: 0.6,
            gondola_drop_m: 0.15,
            air_density_kg_m3: 1.204,
            helium_density_kg_m3: 0.166,
            trim_net_lift_n: -0.003,
            drag_coefficient: 0.8,
            linear_damping_n_s_per_m: 0.048,
        }
    }
}

/// The two gondola motors, oriented vertically (paper, Sec. VI).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct MotorConfig {
    /// Number of thrust motors (paper: two, one each side of the gondola).
    pub count: u32,
    /// Thrust of one motor at command 1.0 spinning forward, newtons. 60 mN (6 g)
    /// per small brushed motor on a 3.7 V cell; with two at the 0.8 limit the
    /// blimp climbs at ~0.35 m/s, "a few tens of cm/s".
    pub max_thrust_per_motor_n: f64,
    /// Commands with |u| at or below this produce no thrust: the motor's static
    /// friction is not overcome (the dead zone behind the paper's virtual PWM).
    pub dead_zone: f64,
    /// Thrust spinning backwards divided by thrust forwards at the same speed;
    /// propellers are pitched for one direction, 0.6-0.8 reversed is typical.
    pub reverse_thrust_ratio: f64,
    /// First-order time constant of the rotor speed, seconds; ~0.3 s for a small
    /// coreless motor with a 10 cm propeller.
    pub lag_s: f64,
}

impl Default for MotorConfig {
    fn default() -> Self {
        MotorConfig {
            count: 2,
            max_thrust_per_motor_n: 0.06,
            dead_zone: 0.15,
            reverse_thrust_ratio: 0.75,
            lag_s: 0.3,
        }
    }
}

/// Vertical air currents, modelled as an Ornstein-Uhlenbeck force.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct GustConfig {
    /// Stationary standard deviation of the gust force, newtons. 3 mN is the
    /// drag of a ~5 cm/s vertical draught on this hull, typical of a heated hall.
    pub force_std_n: f64,
    /// Correlation time of the gust force, seconds (draughts last seconds).
    pub correlation_time_s: f64,
}

impl Default for GustConfig {
    fn default() -> Self {
        GustConfig {
            force_std_n: 0.003,
            correlation_time_s: 3.0,
        }
    }
}

/// A change of payload at a given time.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PayloadStep {
    /// When the payload changes, seconds since reset.
    pub t_s: f64,
    /// Change of net lift, newtons (negative = extra weight picked up).
    pub delta_lift_n: f64,
}

/// What goes wrong with the range sensor during a [`SensorFault`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SensorFaultKind {
    /// Every reading is a spike anywhere in the sensor's range (a burst of
    /// multipath echoes off a moving object).
    Spikes,
    /// No echo at all (the sensor blinded, or its cable loose).
    Dropout,
    /// The last reading before the fault, repeated (a hung sensor board).
    Stuck,
}

/// A sensor fault over a stretch of a flight (the fault campaign's).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SensorFault {
    /// When it starts, seconds since reset.
    pub t_s: f64,
    /// How long it lasts, seconds.
    pub duration_s: f64,
    /// What happens.
    pub kind: SensorFaultKind,
}

impl SensorFault {
    /// Whether it is under way at `t_s`.
    pub fn active_at(&self, t_s: f64) -> bool {
        t_s >= self.t_s && t_s < self.t_s + self.duration_s
    }
}

/// Slow changes of the static lift over a flight, and injected faults.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct ScenarioConfig {
    /// Linear drift of the net lift, newtons per second (helium loss through the
    /// envelope, warming or cooling of the gas). Off by default.
    pub lift_drift_n_per_s: f64,
    /// When the drift starts, seconds after switch-on (0: from switch-on).
    pub lift_drift_from_s: f64,
    /// Step changes of payload. None by default.
    pub payload_steps: Vec<PayloadStep>,
    /// Sensor faults (spike bursts, dropouts, a stuck reading) by time. None
    /// by default; `blimp experiment faults` injects them.
    pub sensor_faults: Vec<SensorFault>,
}

/// The flight space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct HallConfig {
    /// Ceiling height above the floor, metres (paper, Sec. V: a 5 m factory hall).
    pub ceiling_m: f64,
}

impl Default for HallConfig {
    fn default() -> Self {
        HallConfig { ceiling_m: 5.0 }
    }
}

/// The downward ultrasound range sensor.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct SensorConfig {
    /// Readings per second, Hz (SRF08 and MaxBotix-class sensors: ~10 Hz).
    pub rate_hz: f64,
    /// Standard deviation of the range noise before quantisation, metres.
    pub noise_std_m: f64,
    /// Quantisation step, metres (paper, Sec. VI: 1 cm resolution).
    pub resolution_m: f64,
    /// Shortest range reported, metres; closer objects read as this (SRF08: 3 cm).
    pub min_range_m: f64,
    /// Longest range; beyond it no echo returns, metres (SRF08: ~6 m).
    pub max_range_m: f64,
    /// Probability that a reading is a spurious echo, uniform over the range
    /// (multipath off walls and machinery; ~1% in an open hall).
    pub spike_probability: f64,
    /// Probability that a reading is missing (no echo: soft floor, steep angle).
    pub dropout_probability: f64,
}

impl Default for SensorConfig {
    fn default() -> Self {
        SensorConfig {
            rate_hz: 10.0,
            noise_std_m: 0.01,
            resolution_m: 0.01,
            min_range_m: 0.03,
            max_range_m: 6.0,
            spike_probability: 0.01,
            dropout_probability: 0.02,
        }
    }
}

/// A configuration value that cannot describe a physical blimp.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum SimConfigError {
    /// A field has a value outside what is physically possible.
    #[error(transparent)]
    Invalid(#[from] FieldError),
}

/// `sim.FIELD` must be finite and `ok`.
fn check(
    field: &'static str,
    value: f64,
    ok: bool,
    requirement: &'static str,
) -> Result<(), SimConfigError> {
    Ok(Fields::section("sim").require(field, value, ok, requirement)?)
}

/// The largest blimp modelled, metres of envelope length (a small airship;
/// the paper's is 1.8 m): beyond it the added-mass and drag models of a
/// small prolate envelope indoors are not what this simulates.
pub const MAX_HULL_LENGTH_M: f64 = 50.0;
/// The smallest envelope diameter, metres: below a decimetre the envelope
/// lifts less than any gondola weighs.
pub const MIN_HULL_DIAMETER_M: f64 = 0.1;
/// The highest hall, metres (an airship hangar; the paper's hall: 5 m). The
/// DP and tabular grids span the hall, so this also bounds their memory.
pub const MAX_CEILING_M: f64 = 100.0;
/// The most motors modelled (the paper's gondola: 2).
pub const MAX_MOTORS: u32 = 16;
/// Sensor rates accepted, readings a second: at least one per second (the
/// paper's control period) and at most 1000 (a 1 ms tick, below what a
/// link's round trip allows).
pub const SENSOR_RATE_HZ: (f64, f64) = (1.0, 1000.0);
/// The shortest integration step, seconds: 100 us is 1000 steps per reading
/// at 10 Hz; a shorter step only makes a flight slower (at 1e-9 s a 300 s
/// flight never ends).
pub const MIN_INTEGRATION_STEP_S: f64 = 1e-4;

impl SimConfig {
    /// Check every field for physical sense; the first bad field is reported.
    pub fn validate(&self) -> Result<(), SimConfigError> {
        let h = &self.hull;
        check(
            "hull.length_m",
            h.length_m,
            h.length_m > 0.0 && h.length_m <= MAX_HULL_LENGTH_M,
            "must be in (0, 50] m",
        )?;
        check(
            "hull.diameter_m",
            h.diameter_m,
            h.diameter_m >= MIN_HULL_DIAMETER_M && h.diameter_m <= h.length_m,
            "must be at least 0.1 m and at most hull.length_m (a prolate envelope)",
        )?;
        check(
            "hull.gondola_drop_m",
            h.gondola_drop_m,
            h.gondola_drop_m >= 0.0,
            "must be >= 0",
        )?;
        check(
            "hull.air_density_kg_m3",
            h.air_density_kg_m3,
            h.air_density_kg_m3 > 0.0 && h.air_density_kg_m3 <= 10.0,
            "must be in (0, 10] kg/m^3 (air at sea level is 1.2)",
        )?;
        check(
            "hull.helium_density_kg_m3",
            h.helium_density_kg_m3,
            h.helium_density_kg_m3 >= 0.0 && h.helium_density_kg_m3 < h.air_density_kg_m3,
            "must be >= 0 and below the air density, or nothing lifts",
        )?;
        check(
            "hull.trim_net_lift_n",
            h.trim_net_lift_n,
            h.structural_mass_kg() > 0.0,
            "leaves no mass for envelope and gondola (net lift exceeds gross lift)",
        )?;
        check(
            "hull.drag_coefficient",
            h.drag_coefficient,
            (0.0..=10.0).contains(&h.drag_coefficient),
            "must be in [0, 10] (a flat plate is about 1.2)",
        )?;
        check(
            "hull.linear_damping_n_s_per_m",
            h.linear_damping_n_s_per_m,
            (0.0..=1e3).contains(&h.linear_damping_n_s_per_m),
            "must be in [0, 1000] N s/m",
        )?;
        let m = &self.motors;
        check(
            "motors.count",
            f64::from(m.count),
            (1..=MAX_MOTORS).contains(&m.count),
            "must be in [1, 16]",
        )?;
        check(
            "motors.max_thrust_per_motor_n",
            m.max_thrust_per_motor_n,
            (0.0..=1e3).contains(&m.max_thrust_per_motor_n),
            "must be in [0, 1000] N (a small blimp's motors give about 0.1 N)",
        )?;
        check(
            "motors.dead_zone",
            m.dead_zone,
            (0.0..blimp_core::COMMAND_MAX).contains(&m.dead_zone),
            "must be in [0, 0.8), or no command produces thrust",
        )?;
        check(
            "motors.reverse_thrust_ratio",
            m.reverse_thrust_ratio,
            (0.0..=1.0).contains(&m.reverse_thrust_ratio),
            "must be in [0, 1]",
        )?;
        check(
            "motors.lag_s",
            m.lag_s,
            m.lag_s > 0.0 && m.lag_s <= 60.0,
            "must be in (0, 60] s",
        )?;
        let g = &self.gust;
        check(
            "gust.force_std_n",
            g.force_std_n,
            (0.0..=1e3).contains(&g.force_std_n),
            "must be in [0, 1000] N",
        )?;
        check(
            "gust.correlation_time_s",
            g.correlation_time_s,
            g.correlation_time_s > 0.0 && g.correlation_time_s <= 1e6,
            "must be in (0, 1e6] s",
        )?;
        check(
            "scenario.lift_drift_n_per_s",
            self.scenario.lift_drift_n_per_s,
            self.scenario.lift_drift_n_per_s.abs() <= 1.0,
            "must be in [-1, 1] N/s (-1e-5 is a leak of helium)",
        )?;
        check(
            "scenario.lift_drift_from_s",
            self.scenario.lift_drift_from_s,
            self.scenario.lift_drift_from_s >= 0.0,
            "must be a time >= 0 s",
        )?;
        for step in &self.scenario.payload_steps {
            check(
                "scenario.payload_steps.t_s",
                step.t_s,
                step.t_s >= 0.0,
                "must be >= 0",
            )?;
            check(
                "scenario.payload_steps.delta_lift_n",
                step.delta_lift_n,
                true,
                "must be finite",
            )?;
        }
        for fault in &self.scenario.sensor_faults {
            check(
                "scenario.sensor_faults.t_s",
                fault.t_s,
                fault.t_s >= 0.0,
                "must be >= 0",
            )?;
            check(
                "scenario.sensor_faults.duration_s",
                fault.duration_s,
                fault.duration_s > 0.0 && fault.duration_s <= 600.0,
                "must be in (0, 600] s",
            )?;
        }
        let hull_height = h.diameter_m + h.gondola_drop_m;
        check(
            "hall.ceiling_m",
            self.hall.ceiling_m,
            self.hall.ceiling_m > hull_height && self.hall.ceiling_m <= MAX_CEILING_M,
            "must be above the floor by more than the blimp is tall (hull.diameter_m + hull.gondola_drop_m), and at most 100 m",
        )?;
        let s = &self.sensor;
        check(
            "sensor.rate_hz",
            s.rate_hz,
            (SENSOR_RATE_HZ.0..=SENSOR_RATE_HZ.1).contains(&s.rate_hz),
            "must be in [1, 1000] readings a second",
        )?;
        check(
            "sensor.noise_std_m",
            s.noise_std_m,
            (0.0..=1.0).contains(&s.noise_std_m),
            "must be in [0, 1] m",
        )?;
        check(
            "sensor.resolution_m",
            s.resolution_m,
            (0.0..=1.0).contains(&s.resolution_m),
            "must be in [0, 1] m (0 = no quantisation)",
        )?;
        check(
            "sensor.min_range_m",
            s.min_range_m,
            s.min_range_m >= 0.0,
            "must be >= 0",
        )?;
        check(
            "sensor.max_range_m",
            s.max_range_m,
            s.max_range_m > s.min_range_m && s.max_range_m <= 1e3,
            "must exceed sensor.min_range_m and be at most 1000 m",
        )?;
        check(
            "sensor.spike_probability",
            s.spike_probability,
            (0.0..=1.0).contains(&s.spike_probability),
            "must be a probability in [0, 1]",
        )?;
        check(
            "sensor.dropout_probability",
            s.dropout_probability,
            (0.0..=1.0).contains(&s.dropout_probability)
                && s.dropout_probability + s.spike_probability <= 1.0,
            "must be a probability in [0, 1], and with sensor.spike_probability at most 1",
        )?;
        let period = 1.0 / s.rate_hz;
        check(
            "integration_step_s",
            self.integration_step_s,
            self.integration_step_s >= MIN_INTEGRATION_STEP_S && self.integration_step_s <= period,
            "must be at least 1e-4 s and at most one sensor period (1 / sensor.rate_hz)",
        )?;
        check(
            "motors.lag_s",
            self.motors.lag_s,
            self.motors.lag_s >= self.integration_step_s,
            "must be at least one integration step (integration_step_s), or the rotor integration is unstable",
        )?;
        check(
            "start_height_m",
            self.start_height_m,
            self.start_height_m >= 0.0 && self.start_height_m + hull_height <= self.hall.ceiling_m,
            "must put the whole blimp between floor and ceiling",
        )?;
        Ok(())
    }
}

impl FieldDocs for SimConfig {
    fn field_doc(path: &str) -> Option<&'static str> {
        match path.split_once('.') {
            Some(("hull", rest)) => HullConfig::field_doc(rest),
            Some(("motors", rest)) => MotorConfig::field_doc(rest),
            Some(("gust", rest)) => GustConfig::field_doc(rest),
            Some(("scenario", rest)) => ScenarioConfig::field_doc(rest),
            Some(("hall", rest)) => HallConfig::field_doc(rest),
            Some(("sensor", rest)) => SensorConfig::field_doc(rest),
            Some(_) => None,
            None => Self::get_field_docs(path).ok(),
        }
    }
}

blimp_core::field_docs_from_doc_comments!(
    HullConfig,
    MotorConfig,
    GustConfig,
    ScenarioConfig,
    HallConfig,
    SensorConfig
);
