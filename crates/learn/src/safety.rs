//! The paper's safety rule (Sec. V): far from the target, only actions that
//! point back towards it are allowed, so that a learner that is never reset
//! cannot explore its way into the floor or the ceiling.

use blimp_core::{COMMAND_MAX, COMMAND_MIN};

/// The interval of allowed actions at offset `d_m = h - h*`.
///
/// Within `safety_distance_m` every command is allowed; above it only
/// negative ones (`d * a < 0`), below it only positive ones. The open end at 0
/// is closed off by the smallest step a grid would take, `1e-9`.
pub fn allowed_actions(d_m: f64, safety_distance_m: f64) -> (f64, f64) {
    if d_m > safety_distance_m {
        (COMMAND_MIN, -1e-9)
    } else if d_m < -safety_distance_m {
        (1e-9, COMMAND_MAX)
    } else {
        (COMMAND_MIN, COMMAND_MAX)
    }
}

/// Whether `action` is allowed at offset `d_m`.
pub fn is_allowed(d_m: f64, action: f64, safety_distance_m: f64) -> bool {
    let (lo, hi) = allowed_actions(d_m, safety_distance_m);
    (lo..=hi).contains(&action)
}

/// `action` moved into the allowed interval (the nearest allowed action).
pub fn enforce(d_m: f64, action: f64, safety_distance_m: f64) -> f64 {
    let (lo, hi) = allowed_actions(d_m, safety_distance_m);
    action.clamp(lo, hi)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    proptest! {
        #[test]
        fn enforced_actions_obey_the_rule(d in -3.0f64..3.0, a in -0.8f64..0.8) {
            let safe = enforce(d, a, 1.5);
            prop_assert!(is_allowed(d, safe, 1.5));
            if d.abs() > 1.5 {
                prop_assert!(d * safe < 0.0);
            } else {
                prop_assert_eq!(safe, a);
            }
        }
    }
}
