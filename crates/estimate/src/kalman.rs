//! The constant-velocity Kalman filter with gating.

use blimp_core::{FieldError, Fields, RangeReading, StateEstimate};
use documented::DocumentedFields;
use serde::{Deserialize, Serialize};

/// Tuning of the filter. None of it describes the blimp but a bound on how
/// hard it can brake (`repeat_braking_mps2`), for the stuck-sensor test.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct FilterConfig {
    /// Power spectral density of the white-noise acceleration, m^2/s^3. The
    /// blimp's accelerations are below ~0.1 m/s^2 and change over ~1 s; 6e-4
    /// minimises the velocity error on the default simulator (see the crate's
    /// `tuning` test, which sweeps it).
    pub accel_noise_psd_m2_s3: f64,
    /// Standard deviation of the range noise, metres (sensor datasheet: ~1 cm).
    pub range_noise_std_m: f64,
    /// Quantisation step of the readings, metres (paper: 1 cm).
    pub range_resolution_m: f64,
    /// Innovations beyond this many standard deviations are rejected as spikes.
    /// 4 sigma rejects 6e-5 of good readings under Gaussian noise.
    pub gate_sigma: f64,
    /// After this many consecutive rejections the filter re-initialises at
    /// the reading, if the run holds at least two different readings: a
    /// sensor stuck at one value (a hung board repeating its last range)
    /// gives a run of identical ones, a real jump of the floor gives noisy
    /// ones (1 cm noise at 1 cm resolution repeats a value five times in a
    /// row about once in 100 runs, and the run then waits for a sixth), and a filter restarted at a stuck value
    /// believes the blimp stands still while it falls.
    pub reinit_after_rejections: u32,
    /// Rejected readings count towards a restart only while each is within
    /// this speed (times the time since the one before, plus 4 standard
    /// deviations of the range noise) of the one before, m/s: a real jump
    /// of the floor (a table under the blimp) gives such a run, a burst of
    /// spikes (readings anywhere in the sensor's range) does not, and the
    /// filter must not restart at a spike. 1.5 m/s is several times the
    /// blimp's fastest vertical speed.
    pub reinit_max_speed_mps: f64,
    /// Velocity uncertainty at initialisation, m/s (the blimp may be drifting).
    pub initial_velocity_std_mps: f64,
    /// A reading equal to every one since the run of that value began is a
    /// stuck sensor's (rejected, not fused) once the estimated velocity
    /// would have moved the blimp this far over the run, metres; 0 = never.
    /// A hung board repeats its last range, and fusing the repeats tells the
    /// filter the blimp stopped while it falls. The motion is the larger of
    /// the current velocity's over the run and the least a blimp moving at
    /// the velocity when the run began covers braking at
    /// [`repeat_braking_mps2`](Self::repeat_braking_mps2): the repeats fused
    /// before the test trips pull the current velocity towards 0, and judged
    /// by it alone the test never tripped at 0.09 m/s (fault campaign run
    /// 70386 climbed blind into the ceiling while the filter said it had
    /// stopped). 0.04 m, four 1 cm steps: a
    /// blimp that moved that far reads the same range twice under 1 cm noise
    /// about 3% of the time, and a reading rejected so costs little; one at
    /// rest never trips it.
    pub repeat_motion_m: f64,
    /// The hardest a blimp can brake, m/s^2, for the stuck-sensor test
    /// ([`repeat_motion_m`](Self::repeat_motion_m)): a blimp that was moving
    /// when a run of one reading began has gone on at least as far as
    /// braking this hard takes it, so only readings that stop it faster are
    /// a stuck sensor's. 0.08: the default blimp at full thrust stops from
    /// 0.35 m/s in about 0.75 m (`LearnConfig::safety_lookahead_s`). Without
    /// the bound, a blimp that slowed to rest and read one value on and on
    /// was judged stuck for good, blind while it hovered.
    pub repeat_braking_mps2: f64,
}

impl Default for FilterConfig {
    fn default() -> Self {
        FilterConfig {
            accel_noise_psd_m2_s3: 6e-4,
            range_noise_std_m: 0.01,
            range_resolution_m: 0.01,
            gate_sigma: 4.0,
            reinit_after_rejections: 5,
            reinit_max_speed_mps: 1.5,
            initial_velocity_std_mps: 0.3,
            repeat_motion_m: 0.04,
            repeat_braking_mps2: 0.08,
        }
    }
}

/// A filter setting that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum FilterConfigError {
    /// A field is out of its valid range.
    #[error(transparent)]
    Invalid(#[from] FieldError),
}

/// The largest range noise or resolution, metres: a sensor that noisy sees
/// nothing in a 5 m hall, and squares of larger values overflow the
/// filter's variances to infinity (NaN estimates).
const RANGE_NOISE_MOST_M: f64 = 1.0;
/// The largest acceleration noise density, m^2/s^3: 10^5 times the
/// default; beyond it the filter follows every reading raw.
const ACCEL_PSD_MOST: f64 = 100.0;
/// The widest innovation gate, standard deviations: any wider gates nothing.
const GATE_SIGMA_MOST: f64 = 1000.0;
/// The largest speed a filter setting speaks of, m/s: an indoor blimp
/// moves at under 1 m/s.
const SPEED_MOST_MPS: f64 = 100.0;

impl FilterConfig {
    /// Check every field.
    pub fn validate(&self) -> Result<(), FilterConfigError> {
        let checks: [(&'static str, f64, bool, &'static str); 9] = [
            (
                "accel_noise_psd_m2_s3",
                self.accel_noise_psd_m2_s3,
                self.accel_noise_psd_m2_s3 > 0.0 && self.accel_noise_psd_m2_s3 <= ACCEL_PSD_MOST,
                "must be in (0, 100] m^2/s^3",
            ),
            (
                "range_noise_std_m",
                self.range_noise_std_m,
                (0.0..=RANGE_NOISE_MOST_M).contains(&self.range_noise_std_m),
                "must be in [0, 1] metres",
            ),
            (
                "range_resolution_m",
                self.range_resolution_m,
                (0.0..=RANGE_NOISE_MOST_M).contains(&self.range_resolution_m),
                "must be in [0, 1] metres",
            ),
            (
                "gate_sigma",
                self.gate_sigma,
                self.gate_sigma > 0.0 && self.gate_sigma <= GATE_SIGMA_MOST,
                "must be in (0, 1000] standard deviations",
            ),
            (
                "reinit_after_rejections",
                f64::from(self.reinit_after_rejections),
                self.reinit_after_rejections >= 1,
                "must be at least 1",
            ),
            (
                "initial_velocity_std_mps",
                self.initial_velocity_std_mps,
                self.initial_velocity_std_mps > 0.0
                    && self.initial_velocity_std_mps <= SPEED_MOST_MPS,
                "must be in (0, 100] m/s",
            ),
            (
                "reinit_max_speed_mps",
                self.reinit_max_speed_mps,
                self.reinit_max_speed_mps > 0.0 && self.reinit_max_speed_mps <= SPEED_MOST_MPS,
                "must be in (0, 100] m/s",
            ),
            (
                "repeat_motion_m",
                self.repeat_motion_m,
                (0.0..=10.0).contains(&self.repeat_motion_m),
                "must be in [0, 10] metres (0 = never reject a repeated reading)",
            ),
            (
                "repeat_braking_mps2",
                self.repeat_braking_mps2,
                self.repeat_braking_mps2 > 0.0 && self.repeat_braking_mps2 <= 1e3,
                "must be in (0, 1000] m/s^2",
            ),
        ];
        let fields = Fields::section("filter");
        for (field, value, ok, requirement) in checks {
            fields.require(field, value, ok, requirement)?;
        }
        if self.range_noise_std_m == 0.0 && self.range_resolution_m == 0.0 {
            return Err(fields
                .invalid(
                    "range_noise_std_m",
                    0.0,
                    "noise and resolution cannot both be 0 (the filter would trust readings exactly)",
                )
                .into());
        }
        Ok(())
    }

    fn measurement_variance_m2(&self) -> f64 {
        self.range_noise_std_m.powi(2) + self.range_resolution_m.powi(2) / 12.0
    }
}

/// What the filter did with one reading.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum ReadingOutcome {
    /// Fused into the estimate.
    Accepted,
    /// Rejected as a spike by the innovation gate.
    Gated,
    /// Rejected: NaN, infinite or negative.
    Invalid,
    /// Rejected: a range no sensor in this hall can read (beyond the
    /// ceiling, or below the floor), whatever the filter expects.
    Implausible,
    /// No echo: predict-only.
    Missing,
    /// Rejected: the same range as every reading since its value first came
    /// while the estimate says the blimp moved (a stuck sensor).
    Repeated,
    /// Accepted as a fresh start, after too many rejections (or as the first reading).
    Initialised,
}

impl ReadingOutcome {
    /// The outcome as trace files and readings.csv write it.
    pub fn name(self) -> &'static str {
        match self {
            ReadingOutcome::Accepted => "accepted",
            ReadingOutcome::Gated => "gated",
            ReadingOutcome::Invalid => "invalid",
            ReadingOutcome::Implausible => "implausible",
            ReadingOutcome::Missing => "missing",
            ReadingOutcome::Repeated => "repeated",
            ReadingOutcome::Initialised => "initialised",
        }
    }
}

/// Counts of what happened to the readings.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct FilterStats {
    /// Readings fused.
    pub accepted: u64,
    /// Readings rejected by the gate.
    pub gated: u64,
    /// Readings rejected as NaN, infinite or negative.
    pub invalid: u64,
    /// Missing echoes.
    pub missing: u64,
    /// Times the filter (re-)initialised at a reading.
    pub initialisations: u64,
    /// Readings outside the plausible range (the hall), rejected.
    #[serde(default)]
    pub implausible: u64,
    /// Times the estimate drifted out of the hall between readings and
    /// the filter started over.
    #[serde(default)]
    pub left_the_hall: u64,
    /// Readings rejected as a stuck sensor's repeats.
    #[serde(default)]
    pub repeated: u64,
}

impl FilterStats {
    /// Readings rejected for any reason (gated, invalid, implausible or repeated).
    pub fn rejected(&self) -> u64 {
        self.gated
            .saturating_add(self.invalid)
            .saturating_add(self.implausible)
            .saturating_add(self.repeated)
    }
}

/// How far outside the plausible range an estimate may drift between
/// readings before the filter starts over, metres: a tenth of the paper's
/// 5 m hall, while a prediction through a few missing echoes near the floor
/// or ceiling moves by centimetres (velocity x a few tenths of a second), so
/// only a diverged filter is thrown away.
pub const ESTIMATE_MARGIN_M: f64 = 0.5;

/// The estimate before the first repeat of a run of one reading was fused:
/// what the filter goes back to once the run is judged a stuck sensor's.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
struct BeforeRepeats {
    x: [f64; 2],
    p: [[f64; 2]; 2],
    t_s: f64,
}

/// The filter's state between readings.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct KalmanFilter {
    config: FilterConfig,
    /// `[height_m, velocity_mps]`.
    x: [f64; 2],
    /// Covariance of `x`.
    p: [[f64; 2]; 2],
    t_s: f64,
    initialised: bool,
    consecutive_rejections: u32,
    /// The last rejected reading of the run `consecutive_rejections` counts
    /// (time, range), to tell a consistent jump from scattered spikes.
    #[serde(default)]
    last_rejected: Option<(f64, f64)>,
    /// Whether that run holds two different readings (a stuck sensor's does not).
    #[serde(default)]
    run_has_distinct: bool,
    /// When the current value of the readings first came, and the value
    /// (however each reading of it was judged).
    #[serde(default)]
    repeat_run: Option<(f64, f64)>,
    /// The velocity estimate when that run began, m/s.
    #[serde(default)]
    repeat_run_velocity_mps: f64,
    /// Whether a repeat of the run has come (and been judged).
    #[serde(default)]
    repeat_run_repeated: bool,
    /// The estimate before the run's first repeat, until the run is judged
    /// stuck (and the estimate goes back to it) or ends.
    #[serde(default)]
    before_repeats: Option<BeforeRepeats>,
    /// Time of the last reading fused (or initialised at), seconds.
    #[serde(default)]
    last_fused_t_s: Option<f64>,
    stats: FilterStats,
    /// Readings outside `[lo, hi]` metres are implausible (`None`: no bounds).
    #[serde(default)]
    plausible_m: Option<(f64, f64)>,
}

impl KalmanFilter {
    /// A filter waiting for its first reading.
    pub fn new(config: FilterConfig) -> Result<KalmanFilter, FilterConfigError> {
        config.validate()?;
        Ok(KalmanFilter {
            config,
            x: [0.0; 2],
            p: [[0.0; 2]; 2],
            t_s: 0.0,
            initialised: false,
            consecutive_rejections: 0,
            last_rejected: None,
            run_has_distinct: false,
            repeat_run: None,
            repeat_run_velocity_mps: 0.0,
            repeat_run_repeated: false,
            before_repeats: None,
            last_fused_t_s: None,
            stats: FilterStats::default(),
            plausible_m: None,
        })
    }

    /// Bound the readings to what a sensor can read in a hall from
    /// `floor_m` to `ceiling_m`: a reading outside is rejected without
    /// touching the state (not even towards a restart after many gated
    /// ones), and an estimate drifting more than [`ESTIMATE_MARGIN_M`]
    /// outside starts the filter over. Kept across [`reset`](Self::reset).
    /// Bounds that are not finite and ordered are ignored.
    pub fn set_plausible_range(&mut self, floor_m: f64, ceiling_m: f64) {
        self.plausible_m = (floor_m.is_finite() && ceiling_m.is_finite() && floor_m < ceiling_m)
            .then_some((floor_m, ceiling_m));
    }

    /// Forget everything, as at switch-on.
    pub fn reset(&mut self) {
        self.x = [0.0; 2];
        self.p = [[0.0; 2]; 2];
        self.t_s = 0.0;
        self.initialised = false;
        self.consecutive_rejections = 0;
        self.last_rejected = None;
        self.run_has_distinct = false;
        self.repeat_run = None;
        self.repeat_run_velocity_mps = 0.0;
        self.repeat_run_repeated = false;
        self.before_repeats = None;
        self.last_fused_t_s = None;
        self.stats = FilterStats::default();
    }

    /// What happened to the readings so far.
    pub fn stats(&self) -> FilterStats {
        self.stats
    }

    /// The current estimate, at the time of the last reading processed.
    pub fn estimate(&self) -> StateEstimate {
        StateEstimate {
            t_s: self.t_s,
            height_m: self.x[0],
            velocity_mps: self.x[1],
            initialised: self.initialised,
            reading_age_s: self.last_fused_t_s.map_or(0.0, |t| (self.t_s - t).max(0.0)),
        }
    }

    /// Standard deviations of height (m) and velocity (m/s).
    pub fn std_dev(&self) -> (f64, f64) {
        (self.p[0][0].sqrt(), self.p[1][1].sqrt())
    }

    /// Propagate the estimate to `t_s` (no-op for times not after the current one).
    pub fn predict_to(&mut self, t_s: f64) {
        let dt = t_s - self.t_s;
        if dt.is_nan() || dt <= 0.0 || dt.is_infinite() {
            return;
        }
        self.t_s = t_s;
        if !self.initialised {
            return;
        }
        let [h, v] = self.x;
        self.x = [h + dt * v, v];
        self.p = predicted_covariance(self.p, self.config.accel_noise_psd_m2_s3, dt);
        if let Some((lo, hi)) = self.plausible_m {
            if !(lo - ESTIMATE_MARGIN_M..=hi + ESTIMATE_MARGIN_M).contains(&self.x[0]) {
                // Diverged: nothing may act on it; the next reading restarts.
                self.initialised = false;
                self.stats.left_the_hall = self.stats.left_the_hall.saturating_add(1);
            }
        }
    }

    fn initialise(&mut self, z: f64) {
        self.x = [z, 0.0];
        self.p = [
            [self.config.measurement_variance_m2(), 0.0],
            [0.0, self.config.initial_velocity_std_mps.powi(2)],
        ];
        self.initialised = true;
        self.consecutive_rejections = 0;
        self.last_rejected = None;
        self.run_has_distinct = false;
        self.last_fused_t_s = Some(self.t_s);
        self.stats.initialisations += 1;
    }

    /// Whether `z` at `t_s` repeats the run of one value while the estimate
    /// moved [`FilterConfig::repeat_motion_m`] or more over it; a new value
    /// starts a new run. The first time a run is so judged, the repeats
    /// fused before are undone: the estimate goes back to before the first
    /// of them and is predicted on to `t_s`, so the velocity they pulled
    /// towards 0 is the one from before the sensor stuck.
    fn is_stuck_repeat(&mut self, t_s: f64, z: f64) -> bool {
        let Some((since_s, _)) = self.repeat_run.filter(|&(_, value)| value == z) else {
            self.start_repeat_run(t_s, z);
            return false;
        };
        if !self.repeat_run_repeated {
            self.repeat_run_repeated = true;
            self.before_repeats = Some(BeforeRepeats {
                x: self.x,
                p: self.p,
                t_s: self.t_s,
            });
        }
        let run_s = t_s - since_s;
        let moved_m = (self.x[1].abs() * run_s).max(least_braking_distance_m(
            self.repeat_run_velocity_mps.abs(),
            self.config.repeat_braking_mps2,
            run_s,
        ));
        let stuck = self.config.repeat_motion_m > 0.0 && moved_m >= self.config.repeat_motion_m;
        if stuck {
            if let Some(before) = self.before_repeats.take() {
                self.x = before.x;
                self.p = before.p;
                self.t_s = before.t_s;
                // The run's first reading, fused before any repeat, is the
                // last one the sensor gave.
                self.last_fused_t_s = Some(since_s);
                self.predict_to(t_s);
            }
        }
        stuck
    }

    fn start_repeat_run(&mut self, t_s: f64, z: f64) {
        self.repeat_run = Some((t_s, z));
        self.repeat_run_velocity_mps = self.x[1];
        self.repeat_run_repeated = false;
        self.before_repeats = None;
    }

    /// Predict to the reading's time and fuse it.
    pub fn process(&mut self, reading: &RangeReading) -> ReadingOutcome {
        self.predict_to(reading.t_s);
        let Some(z) = reading.range_m else {
            self.stats.missing += 1;
            return ReadingOutcome::Missing;
        };
        if !z.is_finite() || z < 0.0 {
            self.stats.invalid += 1;
            return ReadingOutcome::Invalid;
        }
        if let Some((lo, hi)) = self.plausible_m {
            if !(lo..=hi).contains(&z) {
                self.stats.implausible = self.stats.implausible.saturating_add(1);
                return ReadingOutcome::Implausible;
            }
        }
        if !self.initialised {
            self.initialise(z);
            self.start_repeat_run(reading.t_s, z);
            return ReadingOutcome::Initialised;
        }
        if self.is_stuck_repeat(reading.t_s, z) {
            self.stats.repeated = self.stats.repeated.saturating_add(1);
            return ReadingOutcome::Repeated;
        }
        let r = self.config.measurement_variance_m2();
        let innovation = z - self.x[0];
        let s = self.p[0][0] + r;
        if innovation * innovation > self.config.gate_sigma.powi(2) * s {
            // A run of rejections restarts the filter only if its readings
            // agree with each other, as a real jump's do; a reading that
            // does not continue the run starts a new one.
            let continues = self.last_rejected.is_some_and(|(t, z0)| {
                let allowed =
                    self.config.reinit_max_speed_mps * (reading.t_s - t).abs() + 4.0 * r.sqrt();
                (z - z0).abs() <= allowed
            });
            if continues {
                self.consecutive_rejections = self.consecutive_rejections.saturating_add(1);
                self.run_has_distinct |= self.last_rejected.is_some_and(|(_, z0)| z0 != z);
            } else {
                self.consecutive_rejections = 1;
                self.run_has_distinct = false;
            }
            self.last_rejected = Some((reading.t_s, z));
            if self.consecutive_rejections >= self.config.reinit_after_rejections
                && self.run_has_distinct
            {
                self.initialise(z);
                // A run of repeats goes on from here, judged (and undone) from
                // the new estimate, not one from before the restart.
                self.start_repeat_run(reading.t_s, z);
                return ReadingOutcome::Initialised;
            }
            self.stats.gated += 1;
            return ReadingOutcome::Gated;
        }
        self.consecutive_rejections = 0;
        self.last_rejected = None;
        self.run_has_distinct = false;
        self.last_fused_t_s = Some(self.t_s);
        let k = [self.p[0][0] / s, self.p[1][0] / s];
        self.x = [self.x[0] + k[0] * innovation, self.x[1] + k[1] * innovation];
        self.p = updated_covariance(self.p, k, r);
        self.stats.accepted += 1;
        ReadingOutcome::Accepted
    }
}

/// `P' = F P F^T + Q` over `dt_s` for `F = [[1, dt], [0, 1]]` and white
/// acceleration noise of spectral density `psd`.
fn predicted_covariance(p: [[f64; 2]; 2], psd: f64, dt_s: f64) -> [[f64; 2]; 2] {
    let dt = dt_s;
    let p00 = p[0][0] + dt * (p[0][1] + p[1][0]) + dt * dt * p[1][1] + psd * dt.powi(3) / 3.0;
    let p01 = p[0][1] + dt * p[1][1] + psd * dt * dt / 2.0;
    let p11 = p[1][1] + psd * dt;
    [[p00, p01], [p01, p11]]
}

/// The covariance after fusing a reading of variance `r` with gain `k`, in
/// Joseph form, which keeps it symmetric positive definite under rounding.
fn updated_covariance(p: [[f64; 2]; 2], k: [f64; 2], r: f64) -> [[f64; 2]; 2] {
    let a = [[1.0 - k[0], 0.0], [-k[1], 1.0]];
    let apa = |i: usize, j: usize| {
        (0..2)
            .map(|m| (0..2).map(|n| a[i][m] * p[m][n] * a[j][n]).sum::<f64>())
            .sum::<f64>()
    };
    let p01 = apa(0, 1) + k[0] * k[1] * r;
    [
        [apa(0, 0) + k[0] * k[0] * r, p01],
        [p01, apa(1, 1) + k[1] * k[1] * r],
    ]
}

/// The gain `[height, velocity]` the filter settles to when it fuses a
/// reading every `period_s` seconds: its covariance recursion run until the
/// gain stops changing (it does not depend on the readings). A controller
/// that knows it can tell from two consecutive estimates `(h0, v0)` and
/// `(h1, v1)` which reading was fused: `h0 + dt v0 + (h1 - h0 - dt v0) / k_h`.
pub fn steady_state_gain(config: &FilterConfig, period_s: f64) -> [f64; 2] {
    let r = config.measurement_variance_m2();
    let mut p = [[r, 0.0], [0.0, config.initial_velocity_std_mps.powi(2)]];
    let mut gain = [0.0; 2];
    // Geometric convergence; 100,000 periods is far beyond any filter's
    // settling (seconds to minutes).
    for _ in 0..100_000 {
        let predicted = predicted_covariance(p, config.accel_noise_psd_m2_s3, period_s);
        let s = predicted[0][0] + r;
        let next = [predicted[0][0] / s, predicted[1][0] / s];
        p = updated_covariance(predicted, next, r);
        let settled = (0..2).all(|i| (next[i] - gain[i]).abs() <= 1e-13 * next[i].abs());
        gain = next;
        if settled {
            break;
        }
    }
    gain
}

/// The least distance, metres, that a body moving at `speed_mps` covers in
/// `t_s` seconds braking at no more than `braking_mps2`: it brakes at that
/// rate until it stops.
fn least_braking_distance_m(speed_mps: f64, braking_mps2: f64, t_s: f64) -> f64 {
    let stop_s = speed_mps / braking_mps2;
    let t = t_s.clamp(0.0, stop_s);
    speed_mps * t - 0.5 * braking_mps2 * t * t
}

blimp_core::field_docs_from_doc_comments!(FilterConfig);
