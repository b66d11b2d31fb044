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
}

/// The smallest command magnitude that counts as "pointing back" under the
/// paper's rule (`d * a < 0` is strict).
const STRICT: f64 = 1e-9;

/// The interval of allowed actions at offset `d_m = h - h*` and velocity `v_mps`.
pub fn allowed_actions(d_m: f64, v_mps: f64, rule: &SafetyRule) -> (f64, f64) {
    let predicted = d_m + v_mps * rule.lookahead_s;
    let hard = rule.min_command.clamp(STRICT, COMMAND_MAX);
    let above = d_m > rule.distance_m;
    let below = d_m < -rule.distance_m;
    // Heading out of the band: push back hard. The current offset wins if
    // the prediction points the other way (cannot happen at real speeds).
    if predicted > rule.distance_m && !below {
        (COMMAND_MIN, -hard)
    } else if predicted < -rule.distance_m && !above {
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
    let (lo, hi) = allowed_actions(d_m, v_mps, rule);
    action.clamp(lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    const PAPER: SafetyRule = SafetyRule {
        distance_m: 1.5,
        lookahead_s: 0.0,
        min_command: 0.0,
    };

    proptest! {
        #[test]
        fn enforced_actions_obey_the_papers_rule(
            d in -3.0f64..3.0,
            v in -0.5f64..0.5,
            a in -0.8f64..0.8,
            lookahead in 0.0f64..4.0,
            min_command in 0.0f64..0.8,
        ) {
            let rule = SafetyRule { distance_m: 1.5, lookahead_s: lookahead, min_command };
            let safe = enforce(d, v, a, &rule);
            prop_assert!(is_allowed(d, v, safe, &rule));
            if d.abs() > 1.5 {
                prop_assert!(d * safe < 0.0, "d {} a {}", d, safe);
            }
            let paper = enforce(d, v, a, &PAPER);
            if d.abs() <= 1.5 {
                prop_assert_eq!(paper, a);
            }
        }
    }
}
