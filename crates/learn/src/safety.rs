//! The safety rule (paper, Sec. V, extended): far from the target, only
//! actions that point back towards it are allowed, so that a learner that is
//! never reset cannot explore its way into the floor or the ceiling.
//!
//! The paper's rule is `d * a < 0` whenever `|d| > 1.5 m`. Alone it lets two
//! things through that hit the hall on this blimp: an "inward" command inside
//! the motor dead zone (no thrust at all), and arriving at the band edge at
//! full speed: 0.35 m/s needs ~0.7-0.8 m to stop even at full thrust (the
//! blimp decelerates at only ~0.08-0.09 m/s^2), more than the 0.5-0.75 m
//! left to floor or ceiling. So here, when the offset predicted
//! `lookahead_s` ahead at the current velocity is beyond the band, the
//! action must push inwards with at least `min_command` (default: full
//! thrust); when only the current offset is beyond it (the blimp is already
//! coming back), the paper's rule applies as it is. With `lookahead_s = 0`
//! and `min_command = 0` the rule is exactly the paper's. Either way
//! `d * a < 0` holds whenever `|d| > safety distance`.
//!
//! A third gap is blindness: through a dropout or a stuck sensor the
//! filter only predicts, at the velocity it last saw, while the blimp keeps
//! accelerating (a 3 s dropout at full downward thrust ended on the floor
//! with the estimate 0.2 m and 0.12 m/s off). So the look-ahead is applied
//! to the worst state the blimp can have reached unseen: with the estimate
//! `age` seconds old, the offset `d -+ a age^2 / 2` and the velocity
//! `v -+ a age` for the blind acceleration bound `a`. With a fresh estimate
//! (age 0) the rule is the one above.

use blimp_core::{COMMAND_MAX, COMMAND_MIN};
use serde::{Deserialize, Serialize};

/// The parameters of the rule.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafetyRule {
    /// Band half-width around the target, metres (paper: 1.5 m).
    pub distance_m: f64,
    /// Also apply when `d + v * lookahead_s` is outside the band, seconds.
    pub lookahead_s: f64,
    /// Smallest inward command allowed when the rule applies.
    pub min_command: f64,
    /// The blimp's largest unseen acceleration while the estimate is stale, m/s^2.
    pub blind_accel_mps2: f64,
}

/// The smallest command magnitude that counts as "pointing back" under the
/// paper's rule (`d * a < 0` is strict).
const STRICT: f64 = 1e-9;

/// The interval of allowed actions at offset `d_m = h - h*` and velocity
/// `v_mps` from a fresh estimate.
pub fn allowed_actions(d_m: f64, v_mps: f64, rule: &SafetyRule) -> (f64, f64) {
    allowed_actions_at_age(d_m, v_mps, 0.0, rule)
}

/// The interval of allowed actions at `(d_m, v_mps)` from an estimate
/// `age_s` seconds after the last reading it fused.
pub fn allowed_actions_at_age(d_m: f64, v_mps: f64, age_s: f64, rule: &SafetyRule) -> (f64, f64) {
    // `max` also maps a NaN age to a fresh estimate.
    let age_s = age_s.max(0.0);
    let unseen_v = rule.blind_accel_mps2 * age_s;
    let unseen_d = 0.5 * unseen_v * age_s;
    // The offsets predicted from the highest and the lowest state the blimp
    // may be in (the same one when the estimate is fresh).
    let predicted_high = d_m + unseen_d + (v_mps + unseen_v) * rule.lookahead_s;
    let predicted_low = d_m - unseen_d + (v_mps - unseen_v) * rule.lookahead_s;
    let hard = rule.min_command.clamp(STRICT, COMMAND_MAX);
    let above = d_m > rule.distance_m;
    let below = d_m < -rule.distance_m;
    let heading_up = predicted_high > rule.distance_m && !below;
    let heading_down = predicted_low < -rule.distance_m && !above;
    // Heading out of the band: push back hard. The current offset wins if
    // the prediction points the other way (cannot happen at real speeds).
    // An estimate so stale that both sides are in reach says nothing about
    // which way to push: the motors stop, as in a link outage (a push
    // towards one side may be towards the hall's end the blimp nears).
    if heading_up && heading_down {
        (0.0, 0.0)
    } else if heading_up {
        (COMMAND_MIN, -hard)
    } else if heading_down {
        (hard, COMMAND_MAX)
    } else if above {
        (COMMAND_MIN, -STRICT)
    } else if below {
        (STRICT, COMMAND_MAX)
    } else {
        (COMMAND_MIN, COMMAND_MAX)
    }
}

/// Whether `action` is allowed.
pub fn is_allowed(d_m: f64, v_mps: f64, action: f64, rule: &SafetyRule) -> bool {
    let (lo, hi) = allowed_actions(d_m, v_mps, rule);
    (lo..=hi).contains(&action)
}

/// `action` moved into the allowed interval (the nearest allowed action).
pub fn enforce(d_m: f64, v_mps: f64, action: f64, rule: &SafetyRule) -> f64 {
    enforce_at_age(d_m, v_mps, 0.0, action, rule)
}

/// [`enforce`] from an estimate `age_s` seconds old.
pub fn enforce_at_age(d_m: f64, v_mps: f64, age_s: f64, action: f64, rule: &SafetyRule) -> f64 {
    let (lo, hi) = allowed_actions_at_age(d_m, v_mps, age_s, rule);
    action.clamp(lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::LearnConfig;
    use proptest::prelude::*;

    const PAPER: SafetyRule = SafetyRule {
        distance_m: 1.5,
        lookahead_s: 0.0,
        min_command: 0.0,
        blind_accel_mps2: 0.0,
    };

    proptest! {
        #[test]
        fn enforced_actions_obey_the_papers_rule(
            d in -3.0f64..3.0,
            v in -0.5f64..0.5,
            a in -0.8f64..0.8,
            lookahead in 0.0f64..4.0,
            min_command in 0.0f64..0.8,
            blind_accel in 0.0f64..0.5,
            age in 0.0f64..10.0,
        ) {
            let rule = SafetyRule {
                distance_m: 1.5,
                lookahead_s: lookahead,
                min_command,
                blind_accel_mps2: blind_accel,
            };
            let safe = enforce(d, v, a, &rule);
            prop_assert!(is_allowed(d, v, safe, &rule));
            let stale = enforce_at_age(d, v, age, a, &rule);
            let (lo, hi) = allowed_actions_at_age(d, v, age, &rule);
            prop_assert!(lo <= hi && (lo..=hi).contains(&stale));
            prop_assert!((COMMAND_MIN..=COMMAND_MAX).contains(&stale));
            if d.abs() > 1.5 {
                prop_assert!(d * safe < 0.0, "d {} a {}", d, safe);
                prop_assert!(d * stale < 0.0, "d {} a {} at age {}", d, stale, age);
            }
            let paper = enforce(d, v, a, &PAPER);
            if d.abs() <= 1.5 {
                prop_assert_eq!(paper, a);
            }
        }
    }

    /// A fault campaign's floor contact: a 3 s dropout began at d = -0.7 m
    /// falling at 0.17 m/s under full downward thrust; 1.5 s into it the
    /// stale estimate (-0.88 m, -0.17 m/s) looked safe while the blimp was
    /// at -1.0 m and -0.26 m/s, and reached the floor.
    #[test]
    fn a_stale_estimate_is_steered_by_the_worst_state_it_hides() {
        let rule = LearnConfig::default().safety();
        let (d, v) = (-0.88, -0.168);
        assert_eq!(allowed_actions(d, v, &rule), (COMMAND_MIN, COMMAND_MAX));
        assert_eq!(
            allowed_actions_at_age(d, v, 0.1, &rule),
            (COMMAND_MIN, COMMAND_MAX)
        );
        assert_eq!(allowed_actions_at_age(d, v, 1.5, &rule), (0.8, COMMAND_MAX));
        // The same on the ceiling's side.
        assert_eq!(
            allowed_actions_at_age(-d, -v, 1.5, &rule),
            (COMMAND_MIN, -0.8)
        );
        // At the target and at rest, a short dropout leaves every action.
        assert_eq!(
            allowed_actions_at_age(0.0, 0.0, 2.0, &rule),
            (COMMAND_MIN, COMMAND_MAX)
        );
        // Blind for so long that either side is in reach: motors off,
        // unless the blimp is beyond the band already (the paper's rule).
        assert_eq!(allowed_actions_at_age(0.0, -0.05, 8.0, &rule), (0.0, 0.0));
        assert_eq!(
            allowed_actions_at_age(-1.6, 0.0, 8.0, &rule),
            (0.8, COMMAND_MAX)
        );
        assert_eq!(
            allowed_actions_at_age(1.6, 0.0, 8.0, &rule),
            (COMMAND_MIN, -0.8)
        );
        // A NaN age is a fresh estimate; no blind bound is the fresh rule.
        assert_eq!(
            allowed_actions_at_age(d, v, f64::NAN, &rule),
            allowed_actions(d, v, &rule)
        );
        let trusting = SafetyRule {
            blind_accel_mps2: 0.0,
            ..rule
        };
        assert_eq!(
            allowed_actions_at_age(d, v, 1.5, &trusting),
            allowed_actions(d, v, &rule)
        );
    }
}
