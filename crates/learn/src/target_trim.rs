//! Integral action around the greedy policy: the target it is asked to
//! hold moves up while the blimp stays below the real target, and down
//! while it stays above.
//!
//! Why: a policy read off a Q-function of `(d, v, a_prev, a)` has no
//! memory of how long it has been off, so whatever makes its switching
//! surface sit a little off `d = 0` (length-scales of tenths of a metre, the
//! motors' asymmetry, a payload it has not learned yet) shows as a steady
//! offset. On development seeds the learner's settled hold was mostly that:
//! about 2.4 cm below the target with 0.9 cm of scatter around it
//! (docs/learning.md, "How the defaults were chosen"). The trim
//! integrates the offset the greedy policy leaves, `trim' = -d / tau`, the
//! reference shaping of a classic integral loop (Astrom and Murray,
//! "Feedback Systems", 2008, Sec. 10.3), and hands the Q-function `d -
//! trim` instead of `d`. It needs no model: the loop's gain from trim to
//! offset is 1 whatever the blimp, since moving the asked-for target moves
//! where the policy settles by as much.
//!
//! It integrates only inside `band_m` of the target, so a climb from the
//! floor winds nothing up, and stays within `limit_m`. The safety rule
//! still sees the true offset.

/// The trim's constants (`[learn] target_trim_*`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrimConstants {
    /// Integration time constant, seconds: an offset of `x` held for this
    /// long moves the trim by `x`.
    pub time_s: f64,
    /// Integrates only while `|d|` is below this, metres.
    pub band_m: f64,
    /// The trim stays within `+-limit_m`, metres.
    pub limit_m: f64,
    /// The longest time one decision integrates over, seconds (a gap in
    /// experience must not count as time spent off the target).
    pub max_step_s: f64,
}

/// The trim's state over one flight.
#[derive(Debug, Clone, PartialEq)]
pub struct TargetTrim {
    constants: TrimConstants,
    trim_m: f64,
    last_t_s: Option<f64>,
}

impl TargetTrim {
    /// No trim yet.
    pub fn new(constants: TrimConstants) -> TargetTrim {
        TargetTrim {
            constants,
            trim_m: 0.0,
            last_t_s: None,
        }
    }

    /// Start over for a new flight. A pause within a flight needs no reset:
    /// the gap counts at most `max_step_s`.
    pub fn reset(&mut self) {
        *self = TargetTrim::new(self.constants);
    }

    /// The current trim, metres (positive: the policy is asked to hold higher).
    pub fn trim_m(&self) -> f64 {
        self.trim_m
    }

    /// Integrate the offset `d_m` seen at `t_s` and give the offset the
    /// policy should see, `d_m - trim`.
    pub fn update(&mut self, t_s: f64, d_m: f64) -> f64 {
        let c = self.constants;
        let dt = self
            .last_t_s
            .map_or(0.0, |last| (t_s - last).clamp(0.0, c.max_step_s));
        self.last_t_s = Some(t_s);
        if d_m.is_finite() && d_m.abs() < c.band_m {
            self.trim_m = (self.trim_m - d_m * dt / c.time_s).clamp(-c.limit_m, c.limit_m);
        }
        d_m - self.trim_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn constants() -> TrimConstants {
        TrimConstants {
            time_s: 10.0,
            band_m: 0.1,
            limit_m: 0.05,
            max_step_s: 0.5,
        }
    }

    /// Held 2 cm low for one time constant, the trim rises by 2 cm: the
    /// integral of the offset over the time constant.
    #[test]
    fn a_steady_offset_is_integrated_over_the_time_constant() {
        let mut trim = TargetTrim::new(constants());
        let mut seen = 0.0;
        for k in 0..=100 {
            seen = trim.update(f64::from(k) * 0.1, -0.02);
        }
        assert!((trim.trim_m() - 0.02).abs() < 1e-12, "{}", trim.trim_m());
        assert!((seen - (-0.04)).abs() < 1e-12);
    }

    /// Far from the target nothing winds up; the trim never leaves its
    /// limit; a gap counts at most `max_step_s`.
    #[test]
    fn the_band_the_limit_and_gaps_bound_it() {
        let mut trim = TargetTrim::new(constants());
        for k in 0..1000 {
            trim.update(f64::from(k) * 0.1, -1.5);
        }
        assert_eq!(trim.trim_m(), 0.0);
        for k in 1000..100_000 {
            trim.update(f64::from(k) * 0.1, -0.09);
        }
        assert_eq!(trim.trim_m(), 0.05);
        let mut gap = TargetTrim::new(constants());
        gap.update(0.0, 0.08);
        gap.update(1000.0, 0.08);
        assert!((gap.trim_m() - (-0.08 * 0.5 / 10.0)).abs() < 1e-15);
        gap.reset();
        assert_eq!(gap.trim_m(), 0.0);
        assert!(gap.update(1.0, f64::NAN).is_nan());
    }
}
