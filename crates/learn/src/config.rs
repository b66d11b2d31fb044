//! Settings shared by every learner and by the DP baseline.

use blimp_core::{FieldError, Fields};
use documented::DocumentedFields;
use serde::{Deserialize, Serialize};

use crate::target_trim::TrimConstants;

/// The task's reinforcement-learning constants.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct LearnConfig {
    /// Discount factor gamma per decision, shared by the Monte Carlo
    /// learners and the DP baseline (the paper: 0.8 at 1 s, kept in
    /// `presets/paper.toml`). Default 0.7746 at the 0.5 s period: 0.6 per
    /// second (0.7746^2), so with theta = 0.1 episodes of p = 10 steps, 5 s,
    /// still long enough to see the blimp arrive at the target from the
    /// 1.5 m safety band at its ~0.35 m/s top speed (~4.3 s). Chosen on
    /// development seeds 100-219 at 0.5 s (docs/learning.md, "How the defaults were chosen"): 0.7
    /// per second (0.8367, 6.5 s) left a few seeds per
    /// set whose climb from 0.5 m stalls (worst 4.06x), 0.5 per second
    /// (0.7071, 3.5 s, too short to see the arrival) held 1.18-1.22x, 0.6
    /// per second 120 of 120 within 1.2x, 0.65 per second (0.8062) as well
    /// on the default hull but one leaky-payload seed at 6.3x (0.6: every
    /// variant's worst under 2.0x). A period of 1 s wants 0.7 (7 s;
    /// at 1 s, 0.6 held 1.16x): change the two together.
    pub gamma: f64,
    /// An episode ends when gamma^p drops below this (paper, Sec. V: 0.1).
    pub theta: f64,
    /// Beyond this distance from the target, actions must point back towards
    /// it, `d * a < 0` (paper, Sec. V: 1.5 m), metres.
    pub safety_distance_m: f64,
    /// When `d + v * lookahead` is beyond the distance the blimp must push
    /// back with at least `safety_min_command`, seconds (0 = the paper's
    /// rule). 2.5 s: from 0.35 m/s this triggers ~0.9 m before the band
    /// edge, and the ~0.75 m stopping distance at full thrust then ends
    /// inside the hall (see `safety.rs`) on the heavier hulls too: at 2 s,
    /// with exploration falling off in 50 s, large-heavy's report seed 605
    /// climbed greedily at full thrust through the target, the rule took
    /// over at 3.3 m and the hull stopped at the ceiling (docs/learning.md,
    /// "How the defaults were chosen").
    pub safety_lookahead_s: f64,
    /// Smallest inward command when the look-ahead triggers (0 = the paper's
    /// rule). 0.8, full thrust: at 0.4 the blimp needs ~3 m to stop.
    pub safety_min_command: f64,
    /// While the estimate is a prediction (no reading fused for `age`
    /// seconds: a dropout, a stuck sensor, a spike burst), the blimp may have
    /// sped up by this much per second in either direction unseen, m/s^2;
    /// the look-ahead is then applied to the worst such state (offset `d -+
    /// a age^2 / 2`, velocity `v -+ a age`). 0.2: twice the blimp's
    /// accelerations under its own thrust (~0.085 m/s^2 at full, the
    /// filter's ~0.1 bound), for gusts and a payload change on top, chosen
    /// on the fault campaign's development seeds 40000-42999 (0.1 left 2
    /// contacts in 3,000 runs, 0.2 none, and learning on the default blimp
    /// as good). 0 = trust a stale estimate as a fresh one.
    pub safety_blind_accel_mps2: f64,
    /// Seconds between two decisions. Default 0.5 (the paper, Sec. VI:
    /// best at 1 s, kept in `presets/paper.toml`): at 1 s even the
    /// DP-optimal policy limit-cycles about +-0.1 m around the target (0.064
    /// m RMS settled) where at 0.5 s it settles at 0.021 m; with `gamma`
    /// at 0.6 per second the learner at 0.5 s holds better than at 1 s
    /// after 120 s and after 300 s on every development set (docs/learning.md).
    /// `gamma` and `[epsilon] persistence` are per decision: change them
    /// with the period. A whole number of sensor periods (`[sim.sensor]
    /// rate_hz`), as `hold_decision_period_s`: a flight decides when a
    /// reading comes.
    pub control_period_s: f64,
    /// Seconds between two decisions of the frozen greedy policy (the hold,
    /// and any flight of a saved model), at most the control period. It
    /// learned what holding a command one control period is worth; deciding
    /// again sooner re-plans with what the sensor has shown since, and the
    /// previous command it sees is the mean command over the last control
    /// period (`in_force.rs`). Default 0.1, the sensor's 10 Hz period
    /// (deciding faster sees no new reading): on development seeds 100-139
    /// the same learned models hold 0.024 m RMS settled against 0.039 m when
    /// re-deciding only every 0.5 s (docs/learning.md, "How the defaults were chosen"). A
    /// learning flight decides every `control_period_s` while
    /// it explores; once exploring has ended (`[epsilon] explore_until_s`)
    /// it decides every this many seconds too, learning one transition per
    /// control period from that period's mean command (`mc.rs`).
    /// `presets/paper.toml` sets both to the paper's 1 s. A whole number of
    /// sensor periods: 0.05 s at 10 Hz would decide every 0.1 s, so it is
    /// refused.
    pub hold_decision_period_s: f64,
    /// Seconds of observed rewards in each return before the rest is
    /// estimated from the learned Q-function (`R = sum_{i<n} gamma^i r +
    /// gamma^n max_a Q(s_{t+n}, a)`, n = this / the control period, at
    /// least 1 and at most the episode length), re-estimated at every refit.
    /// 0 = the paper's Monte Carlo returns. The GP learner uses it; tabular
    /// Monte Carlo keeps the paper's returns.
    pub bootstrap_s: f64,
    /// Cut each return at the first random action after its own (Watkins's
    /// Q(lambda), Sutton and Barto, "Reinforcement Learning", 2nd ed.,
    /// Sec. 12.10): the rewards up to that step are observed and the rest is
    /// estimated as `max_a Q` there, re-estimated at every refit. A Monte
    /// Carlo return values an action by the random actions that happened to
    /// follow it, so early in learning (epsilon near 1) it estimates the
    /// exploring policy's value instead of the greedy one's. Off: the
    /// paper's returns (docs/learning.md, "How the defaults were chosen").
    pub cut_returns_at_exploration: bool,
    /// Integral action around the greedy policy (`target_trim.rs`): while
    /// the policy decides greedily (the frozen hold, and learning on once
    /// exploring has ended), the offset it leaves inside
    /// `target_trim_band_m` of the target is integrated with this time
    /// constant, seconds, and the Q-function is asked about `d - trim`.
    /// 0 = off (the paper's policy). Default 5 s, the best of 2-10 s on
    /// development seeds; see `target_trim.rs` for why.
    pub target_trim_time_s: f64,
    /// The trim integrates only while the blimp is within this many metres
    /// of the target, so a climb from the floor winds nothing up.
    pub target_trim_band_m: f64,
    /// The trim stays within this many metres either way.
    pub target_trim_limit_m: f64,
    /// The champion guard (`champion.rs`): windows of this many seconds of
    /// learning are scored by the learner's own mean `|d|`, the best
    /// Q-function so far is kept, and when learning makes the policy fly
    /// worse for `champion_strikes` windows in a row, the champion is
    /// flown and learned on from there. 0 = off (the paper,
    /// `presets/paper.toml`). Default 60 s: long enough that a random
    /// action's excursion is a small part of a window, short enough that a
    /// bad policy flies two minutes before it is replaced.
    pub champion_window_s: f64,
    /// A window whose mean `|d|` is above this times the median of the
    /// last five good ones is worse. Default 2: on development seeds
    /// 100-109 (10,000 s each, budget 1,000) the windows of flights that
    /// kept their hold scattered up to 1.8x that median at the 99th
    /// percentile and 2.2x at most, where the flights that fell into a
    /// cycle flew 3-10x (docs/learning.md, "How the defaults were chosen").
    pub champion_worse_factor: f64,
    /// Worse windows in a row before a rollback: 2, so one gusty window
    /// alone is a strike, not a rollback.
    pub champion_strikes: u32,
    /// Learning time the first window starts at, seconds: 300, the paper's
    /// learning time; before it the policy improves by more than the
    /// factor from one minute to the next.
    pub champion_from_s: f64,
}

impl Default for LearnConfig {
    fn default() -> Self {
        LearnConfig {
            gamma: 0.7746,
            theta: 0.1,
            safety_distance_m: 1.5,
            safety_lookahead_s: 2.5,
            safety_min_command: 0.8,
            safety_blind_accel_mps2: 0.2,
            control_period_s: 0.5,
            hold_decision_period_s: 0.1,
            bootstrap_s: 0.0,
            cut_returns_at_exploration: false,
            // 5 s: docs/learning.md, "How the defaults were chosen".
            target_trim_time_s: 5.0,
            // 0.1 m each, not tuned: four times the 2.4 cm offset seen on
            // development seeds (docs/learning.md), so a payload's offset fits
            // inside, and small beside the hold's 1.5 m climb, which must
            // wind nothing up.
            target_trim_band_m: 0.1,
            target_trim_limit_m: 0.1,
            champion_window_s: 60.0,
            champion_worse_factor: 2.0,
            champion_strikes: 2,
            champion_from_s: 300.0,
        }
    }
}

/// A learning constant that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum LearnConfigError {
    /// A field is out of range.
    #[error(transparent)]
    Invalid(#[from] FieldError),
}

/// The longest episode (rewards per return) that `gamma` and `theta` may give.
const MAX_EPISODE_STEPS: f64 = 1000.0;

impl LearnConfig {
    /// The safety rule these settings describe.
    pub fn safety(&self) -> crate::safety::SafetyRule {
        crate::safety::SafetyRule {
            distance_m: self.safety_distance_m,
            lookahead_s: self.safety_lookahead_s,
            min_command: self.safety_min_command,
            blind_accel_mps2: self.safety_blind_accel_mps2,
        }
    }

    /// Rewards observed before a return is bootstrapped, if it is.
    pub fn bootstrap_steps(&self) -> Option<usize> {
        (self.bootstrap_s > 0.0).then(|| {
            let p = crate::returns::horizon(self.gamma, self.theta);
            ((self.bootstrap_s / self.control_period_s).round() as usize).clamp(1, p.max(1))
        })
    }

    /// Whether any return is completed from the Q-function (a fixed
    /// bootstrap, or the cut at exploration), so its target is re-estimated
    /// at every refit.
    pub fn bootstraps(&self) -> bool {
        self.bootstrap_steps().is_some() || self.cut_returns_at_exploration
    }

    /// Check every field.
    pub fn validate(&self) -> Result<(), LearnConfigError> {
        let fail = |field, value, requirement| {
            Err(Fields::section("learn")
                .invalid(field, value, requirement)
                .into())
        };
        if !(self.gamma > 0.0 && self.gamma < 1.0) {
            return fail("gamma", self.gamma, "must be in (0, 1) for episodes to end");
        }
        if !(self.theta > 0.0 && self.theta < 1.0) {
            return fail("theta", self.theta, "must be in (0, 1)");
        }
        // Every return sums this many rewards and the window holds as many
        // transitions: 1000 (about 17 minutes at 1 s) keeps both bounded;
        // the paper's gamma 0.8 and theta 0.1 give 11.
        if self.theta.ln() / self.gamma.ln() > MAX_EPISODE_STEPS {
            return fail(
                "gamma",
                self.gamma,
                "with theta gives episodes longer than 1000 steps (gamma^p < theta needs p <= 1000)",
            );
        }
        // Beyond 10 m the rule would be in force everywhere in any hall a
        // blimp flies in (the paper's is 5 m high).
        if !(self.safety_distance_m > 0.0 && self.safety_distance_m <= 10.0) {
            return fail(
                "safety_distance_m",
                self.safety_distance_m,
                "must be in (0, 10] metres",
            );
        }
        if !(0.0..=60.0).contains(&self.safety_lookahead_s) {
            return fail(
                "safety_lookahead_s",
                self.safety_lookahead_s,
                "must be in [0, 60] seconds",
            );
        }
        if !(0.0..=0.8).contains(&self.safety_min_command) {
            return fail(
                "safety_min_command",
                self.safety_min_command,
                "must be in [0, 0.8]",
            );
        }
        if !(self.safety_blind_accel_mps2.is_finite()
            && (0.0..=10.0).contains(&self.safety_blind_accel_mps2))
        {
            return fail(
                "safety_blind_accel_mps2",
                self.safety_blind_accel_mps2,
                "must be in [0, 10] m/s^2 (0 = trust a stale estimate)",
            );
        }
        if !(self.control_period_s > 0.0 && self.control_period_s <= 10.0) {
            return fail(
                "control_period_s",
                self.control_period_s,
                "must be in (0, 10] seconds (the paper's best is 1 s; at 10 s the blimp crosses the hall between two decisions)",
            );
        }
        if !(self.hold_decision_period_s > 0.0
            && self.hold_decision_period_s <= self.control_period_s)
        {
            return fail(
                "hold_decision_period_s",
                self.hold_decision_period_s,
                "must be in (0, control_period_s]: the frozen policy decides at least once per control period",
            );
        }
        if !(self.bootstrap_s.is_finite() && (0.0..=1e4).contains(&self.bootstrap_s)) {
            return fail(
                "bootstrap_s",
                self.bootstrap_s,
                "must be in [0, 10000] seconds (0 = Monte Carlo returns)",
            );
        }
        if !(self.target_trim_time_s.is_finite() && (0.0..=1e4).contains(&self.target_trim_time_s))
        {
            return fail(
                "target_trim_time_s",
                self.target_trim_time_s,
                "must be in [0, 10000] seconds (0 = no trim)",
            );
        }
        if !(self.target_trim_band_m > 0.0 && self.target_trim_band_m <= self.safety_distance_m) {
            return fail(
                "target_trim_band_m",
                self.target_trim_band_m,
                "must be in (0, safety_distance_m] metres",
            );
        }
        if !(self.target_trim_limit_m >= 0.0 && self.target_trim_limit_m <= 1.0) {
            return fail(
                "target_trim_limit_m",
                self.target_trim_limit_m,
                "must be in [0, 1] metres",
            );
        }
        if !(self.champion_window_s.is_finite() && (0.0..=1e4).contains(&self.champion_window_s)) {
            return fail(
                "champion_window_s",
                self.champion_window_s,
                "must be in [0, 10000] seconds (0 = no champion guard)",
            );
        }
        if !(self.champion_worse_factor.is_finite() && self.champion_worse_factor > 1.0) {
            return fail(
                "champion_worse_factor",
                self.champion_worse_factor,
                "must be a factor > 1 (a window this many times the good ones' error is worse)",
            );
        }
        if !(1..=1000).contains(&self.champion_strikes) {
            return fail(
                "champion_strikes",
                f64::from(self.champion_strikes),
                "must be in [1, 1000] windows",
            );
        }
        if !(self.champion_from_s.is_finite() && self.champion_from_s >= 0.0) {
            return fail(
                "champion_from_s",
                self.champion_from_s,
                "must be a number of seconds >= 0",
            );
        }
        Ok(())
    }

    /// The trim these settings describe, if any.
    pub fn target_trim(&self) -> Option<TrimConstants> {
        (self.target_trim_time_s > 0.0).then_some(TrimConstants {
            time_s: self.target_trim_time_s,
            band_m: self.target_trim_band_m,
            limit_m: self.target_trim_limit_m,
            max_step_s: self.control_period_s,
        })
    }
}

blimp_core::field_docs_from_doc_comments!(LearnConfig);

#[cfg(test)]
mod tests {
    use super::*;

    /// The frozen policy may re-decide more often than the learner, never
    /// less, and the error names the field.
    #[test]
    fn the_hold_decides_at_least_once_per_control_period() {
        assert!(LearnConfig::default().validate().is_ok());
        for bad in [0.0, -0.1, 0.6, f64::NAN, f64::INFINITY] {
            let config = LearnConfig {
                hold_decision_period_s: bad,
                ..LearnConfig::default()
            };
            let message = config.validate().expect_err("out of range").to_string();
            assert!(message.contains("hold_decision_period_s"), "{message}");
        }
        let same = LearnConfig {
            hold_decision_period_s: 0.5,
            ..LearnConfig::default()
        };
        assert!(same.validate().is_ok());
    }

    /// Each trim setting out of range is refused by name; 0 turns it off.
    #[test]
    fn the_trims_settings_are_checked_by_name() {
        let off = LearnConfig {
            target_trim_time_s: 0.0,
            ..LearnConfig::default()
        };
        assert_eq!(off.target_trim(), None);
        let on = LearnConfig::default().target_trim().expect("on by default");
        assert_eq!(on.max_step_s, LearnConfig::default().control_period_s);
        let cases = [
            LearnConfig {
                target_trim_time_s: -1.0,
                ..LearnConfig::default()
            },
            LearnConfig {
                target_trim_time_s: f64::NAN,
                ..LearnConfig::default()
            },
        ];
        for config in cases {
            let message = config.validate().expect_err("refused").to_string();
            assert!(message.contains("target_trim_time_s"), "{message}");
        }
        for band in [0.0, 2.0, f64::NAN] {
            let config = LearnConfig {
                target_trim_band_m: band,
                ..LearnConfig::default()
            };
            let message = config.validate().expect_err("refused").to_string();
            assert!(message.contains("target_trim_band_m"), "{message}");
        }
        for limit in [-0.1, 1.5, f64::NAN] {
            let config = LearnConfig {
                target_trim_limit_m: limit,
                ..LearnConfig::default()
            };
            let message = config.validate().expect_err("refused").to_string();
            assert!(message.contains("target_trim_limit_m"), "{message}");
        }
    }
}
