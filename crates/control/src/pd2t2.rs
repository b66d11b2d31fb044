//! The PD^2-T_2 controller (paper, Sec. VI-C): "a PD controller with two D
//! terms and two delay elements", with a virtual PWM for the motor dead zone.
//!
//! Transfer function from the height error `e = h* - h` to the wanted thrust:
//! `F(s) = F_0 + (K_p + K_d s + K_dd s^2) / ((1 + T_1 s)(1 + T_2 s)) e(s)`.
//! The first derivative is the Kalman filter's velocity (`de/dt = -v`), the
//! second a finite difference of it; the two first-order delays make the
//! double derivative realisable and smooth the noise. `F_0` is the static
//! thrust that balances the trim (the designer knows the blimp is heavy; a
//! PD law has no integral term to find it). It runs at the sensor rate.

use blimp_core::{Controller, ControllerError, StateEstimate};
use serde::{Deserialize, Serialize};

use crate::pwm::{ThrustModel, VirtualPwm};
use documented::DocumentedFields;

/// Gains of the PD^2-T_2 law, in thrust units.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct Pd2T2Gains {
    /// Proportional gain, N/m.
    pub kp_n_per_m: f64,
    /// Derivative gain, N s/m.
    pub kd_n_s_per_m: f64,
    /// Second-derivative gain, N s^2/m.
    pub kdd_n_s2_per_m: f64,
    /// First delay, seconds.
    pub t1_s: f64,
    /// Second delay, seconds.
    pub t2_s: f64,
    /// Static thrust, newtons.
    pub feedforward_n: f64,
}

/// The largest gain (or static thrust) in its own unit.
const GAIN_MOST: f64 = 1000.0;

impl Pd2T2Gains {
    /// Check every gain (`pd2t2.*`): delays in [0, 60] s and gains within
    /// +-1000 of their units (the tuned gains are below 1: a gain of 1000 N
    /// per metre already saturates the motors at a millimetre).
    pub fn validate(&self) -> Result<(), blimp_core::FieldError> {
        let fields = blimp_core::Fields::section("pd2t2");
        for (field, value) in [("t1_s", self.t1_s), ("t2_s", self.t2_s)] {
            fields.require(
                field,
                value,
                (0.0..=60.0).contains(&value),
                "must be in [0, 60] s",
            )?;
        }
        for (field, value) in [
            ("kp_n_per_m", self.kp_n_per_m),
            ("kd_n_s_per_m", self.kd_n_s_per_m),
            ("kdd_n_s2_per_m", self.kdd_n_s2_per_m),
            ("feedforward_n", self.feedforward_n),
        ] {
            fields.require(
                field,
                value,
                (-GAIN_MOST..=GAIN_MOST).contains(&value),
                "must be in [-1000, 1000]",
            )?;
        }
        Ok(())
    }
}

impl Default for Pd2T2Gains {
    /// Tuned by `blimp baseline tune-pd2t2 --iterations 1000` on the default
    /// simulator from kp 0.1, kd 0.3, kdd 0.02, T1 0.3, T2 0.2, F0 0.003:
    /// cost (mean RMS error of 12 step responses, see
    /// `crates/flight/src/tuning.rs`) 0.2076 -> 0.2000 m after 181 iterations.
    /// The cost is flat near the optimum (the approach at full thrust
    /// dominates it), so these are rounded to 4 digits.
    fn default() -> Self {
        Pd2T2Gains {
            kp_n_per_m: 0.3513,
            kd_n_s_per_m: 0.6280,
            kdd_n_s2_per_m: 0.005585,
            t1_s: 0.1015,
            t2_s: 0.1020,
            feedforward_n: 0.002960,
        }
    }
}

/// The controller.
#[derive(Debug, Clone)]
pub struct Pd2T2 {
    gains: Pd2T2Gains,
    period_s: f64,
    pwm: VirtualPwm,
    previous_rate: Option<f64>,
    delay1: f64,
    delay2: f64,
}

impl Pd2T2 {
    /// A controller running every `period_s` (the sensor period).
    pub fn new(gains: Pd2T2Gains, model: ThrustModel, period_s: f64) -> Pd2T2 {
        Pd2T2 {
            gains,
            period_s,
            pwm: VirtualPwm::new(model, 0.05),
            previous_rate: None,
            delay1: 0.0,
            delay2: 0.0,
        }
    }

    /// The gains.
    pub fn gains(&self) -> Pd2T2Gains {
        self.gains
    }

    fn lag(state: f64, input: f64, t_s: f64, dt: f64) -> f64 {
        if t_s <= 0.0 {
            input
        } else {
            state + (input - state) * (1.0 - (-dt / t_s).exp())
        }
    }
}

impl Controller for Pd2T2 {
    fn name(&self) -> String {
        "pd2t2".into()
    }

    fn period_s(&self) -> f64 {
        self.period_s
    }

    fn decide(&mut self, estimate: &StateEstimate, target_m: f64) -> Result<f64, ControllerError> {
        let g = &self.gains;
        let error = target_m - estimate.height_m;
        let rate = -estimate.velocity_mps;
        let acceleration = self
            .previous_rate
            .map_or(0.0, |previous| (rate - previous) / self.period_s);
        self.previous_rate = Some(rate);
        let raw = g.kp_n_per_m * error + g.kd_n_s_per_m * rate + g.kdd_n_s2_per_m * acceleration;
        self.delay1 = Self::lag(self.delay1, raw, g.t1_s, self.period_s);
        self.delay2 = Self::lag(self.delay2, self.delay1, g.t2_s, self.period_s);
        Ok(self.pwm.command(g.feedforward_n + self.delay2))
    }

    fn reset(&mut self) {
        self.previous_rate = None;
        self.delay1 = 0.0;
        self.delay2 = 0.0;
        self.pwm.reset();
    }
}

blimp_core::field_docs_from_doc_comments!(Pd2T2Gains);
