//! Whether a flight can identify the model: long enough, and exciting every
//! parameter. A fit to a flight that never descended fast, say, returns a
//! reverse thrust ratio that is only its starting guess; better to say what
//! is missing before fitting.

use crate::flight::Flight;

/// Seconds in the air a fit needs at least (the excitation flies ~150 s).
pub const MIN_AIRBORNE_S: f64 = 60.0;

/// Seconds each kind of command must be held in all (about ten motor lags
/// of a sluggish motor, so the speed it gives settles).
pub const MIN_HELD_S: f64 = 5.0;

/// Command reversals a fit needs at least (the lag and the inertia show at them).
pub const MIN_REVERSALS: usize = 4;

/// Span of heights the readings must cover, metres.
pub const MIN_SPAN_M: f64 = 0.5;

/// What one flight (or several together) holds of each kind of excitation.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Excitation {
    /// Seconds in the air after lift-off.
    pub airborne_s: f64,
    /// Seconds at a command of 0.5 or more (climbs: thrust gain and drag).
    pub climb_s: f64,
    /// Seconds at a command of -0.5 or less (descents: the reverse ratio).
    pub descent_s: f64,
    /// Seconds at small commands, `0 < |u| < 0.35` (the dead zone's edge).
    pub near_dead_zone_s: f64,
    /// Sign changes between commands of magnitude 0.3 or more.
    pub reversals: usize,
    /// Highest minus lowest reading in the air, metres.
    pub span_m: f64,
}

impl Excitation {
    /// Measure `flights` together.
    pub fn of(flights: &[Flight]) -> Excitation {
        let mut e = Excitation {
            airborne_s: 0.0,
            climb_s: 0.0,
            descent_s: 0.0,
            near_dead_zone_s: 0.0,
            reversals: 0,
            span_m: 0.0,
        };
        for flight in flights {
            e.airborne_s += flight.airborne_s();
            let Some(start) = flight.lift_off() else {
                continue;
            };
            let t0 = flight.readings[start].t_s;
            let t_end = flight.readings.last().map_or(t0, |r| r.t_s);
            let mut last_sign = 0.0;
            for (k, c) in flight.commands.iter().enumerate() {
                let until = flight
                    .commands
                    .get(k + 1)
                    .map_or(t_end, |n| n.t_s)
                    .min(t_end);
                let held = (until - c.t_s.max(t0)).max(0.0);
                let u = c.command;
                if u >= 0.5 {
                    e.climb_s += held;
                } else if u <= -0.5 {
                    e.descent_s += held;
                } else if u != 0.0 && u.abs() < 0.35 {
                    e.near_dead_zone_s += held;
                }
                if u.abs() >= 0.3 && c.t_s >= t0 {
                    let sign = u.signum();
                    if last_sign != 0.0 && sign != last_sign {
                        e.reversals += 1;
                    }
                    last_sign = sign;
                }
            }
            let heights = flight.readings[start..]
                .iter()
                .filter(|r| !r.refused)
                .filter_map(|r| r.range_m);
            let (lo, hi) = heights.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), h| {
                (lo.min(h), hi.max(h))
            });
            if hi > lo {
                e.span_m = e.span_m.max(hi - lo);
            }
        }
        e
    }

    /// What is missing for a fit, each with the parameter it would identify;
    /// empty if nothing is.
    pub fn missing(&self) -> Vec<String> {
        let mut out = Vec::new();
        if self.airborne_s < MIN_AIRBORNE_S {
            out.push(format!(
                "the flight is too short: {:.0} s in the air after lift-off, at least {MIN_AIRBORNE_S:.0} s needed (the excitation flies about 150 s)",
                self.airborne_s
            ));
        }
        let held = [
            (
                self.climb_s,
                "climbing at a command of 0.5 or more (the thrust gain and the drag)",
            ),
            (
                self.descent_s,
                "descending at a command of -0.5 or less (the reverse thrust ratio)",
            ),
            (
                self.near_dead_zone_s,
                "small commands, 0 < |u| < 0.35 (the dead zone's width)",
            ),
        ];
        for (seconds, what) in held {
            if seconds < MIN_HELD_S {
                out.push(format!(
                    "{seconds:.1} s {what}, at least {MIN_HELD_S:.0} s needed"
                ));
            }
        }
        if self.reversals < MIN_REVERSALS {
            out.push(format!(
                "{} reversals of a command of 0.3 or more (the motor lag and the inertia), at least {MIN_REVERSALS} needed",
                self.reversals
            ));
        }
        if self.span_m < MIN_SPAN_M {
            out.push(format!(
                "the heights span {:.2} m, at least {MIN_SPAN_M} m needed",
                self.span_m
            ));
        }
        out
    }
}
