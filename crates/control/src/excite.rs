//! The excitation flight for system identification (`--controller excite`).
//!
//! A model fit needs a flight that moves the blimp through every regime
//! its parameters act in: climbs and descents at several thrusts (the
//! thrust gain, the reverse ratio and both drag terms set the speeds they
//! settle at), commands just outside and inside the dead zone (its width),
//! sudden reversals (the motor lag and the inertia) and coasting with the
//! motors off (the trim and the drag alone). A fixed input sequence cannot
//! do that safely on an unknown blimp (it drifts off with an unknown trim),
//! so this is a relay with a schedule: each segment holds one command
//! amplitude from a fixed pseudo-random list, in the direction of the
//! target band's far side, until the height *predicted* a look-ahead ahead
//! (`h + v T`) leaves the band or the segment's longest duration is up;
//! then the next segment turns back. The amplitudes and durations are a
//! multi-level pseudo-random binary sequence in the sense of system
//! identification texts (Ljung, *System Identification*, 2nd ed., 1999,
//! sec. 13.3): persistently exciting, bounded, and the same on every
//! flight, so two flights of one blimp are comparable.
//!
//! Safety: outside a guard band (wider than the target band, inside the
//! learner's 1.5 m safety distance) the command is full thrust back
//! towards the target, whatever the schedule says; a blimp the filter has
//! not yet located gets no thrust. The excitation never commands more than
//! [`EXCITE_MOST`], the paper's motor limit.

use blimp_core::{Controller, ControllerError, StateEstimate};

/// The largest command the excitation gives, the paper's motor limit (Sec. VI).
pub const EXCITE_MOST: f64 = 0.8;

/// Half the height band the segments turn in, metres: around the 2 m
/// target, 1.2 to 2.8 m, clear of the floor and of a 5 m ceiling by more
/// than the 0.5 m a full-thrust blimp needs to stop from its top speed.
pub const BAND_HALF_M: f64 = 0.8;

/// Half the band outside of which the guard takes over, metres (below the
/// learner's 1.5 m safety distance, so the excitation obeys that rule too).
pub const GUARD_HALF_M: f64 = 1.2;

/// How far ahead the relay predicts the height, seconds: 2.5 s at the
/// default blimp's 0.35 m/s top speed is 0.9 m, about its stopping
/// distance at full reverse thrust with the motor lag.
pub const LOOK_AHEAD_S: f64 = 2.5;

/// One segment of the schedule: a command amplitude (its sign is the relay's)
/// and the longest it is held, seconds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Segment {
    /// Command magnitude, in `[0, EXCITE_MOST]`; 0 coasts with the motors off.
    pub amplitude: f64,
    /// Longest hold, seconds.
    pub max_s: f64,
    /// Half-period of a reversal every so often, seconds (0: the command
    /// is held). A dither at full command around the relay's direction: its
    /// transients come every half-period, and its response fades with the
    /// motor lag at frequencies above one over the lag, where a delay
    /// would only shift it, which is what tells a lag from a delay.
    pub dither_half_s: f64,
}

impl Segment {
    /// One command of `amplitude` held for at most `max_s`.
    pub const fn hold(amplitude: f64, max_s: f64) -> Segment {
        Segment {
            amplitude,
            max_s,
            dither_half_s: 0.0,
        }
    }

    /// Full command reversed every `half_s`, for at most `max_s`.
    pub const fn dither(half_s: f64, max_s: f64) -> Segment {
        Segment {
            amplitude: EXCITE_MOST,
            max_s,
            dither_half_s: half_s,
        }
    }
}

/// The schedule, about 150 s on the default blimp (segments end early at
/// the band). The amplitudes cover full thrust, mid thrusts, the dead
/// zones of small and large motors (0.1 to 0.25 on the variant blimps;
/// 0.12 to 0.33 brackets them) and coasting; the durations are long enough
/// (>= 4 s, about ten motor lags of a sluggish motor) for speeds to settle.
/// Their order was drawn once by hand to mix large and small steps, as a
/// PRBS does. Three dithers at full command, with half-periods of 0.2 s,
/// 0.5 s and 1 s (above one over the lag of quick, default and sluggish
/// motors: 0.15, 0.3 and 0.6 s on the blimp presets), give the lag its
/// own evidence.
pub const SCHEDULE: [Segment; 21] = [
    Segment::hold(0.8, 10.0),
    Segment::hold(0.45, 8.0),
    Segment::hold(0.25, 6.0),
    Segment::hold(0.6, 9.0),
    Segment::dither(0.2, 6.0),
    Segment::hold(0.0, 6.0),
    Segment::hold(0.35, 8.0),
    Segment::hold(0.8, 7.0),
    Segment::hold(0.18, 6.0),
    Segment::hold(0.5, 9.0),
    Segment::hold(0.3, 7.0),
    Segment::dither(0.5, 6.0),
    Segment::hold(0.0, 8.0),
    Segment::hold(0.7, 8.0),
    Segment::hold(0.12, 5.0),
    Segment::hold(0.4, 10.0),
    Segment::hold(0.22, 6.0),
    Segment::dither(1.0, 6.0),
    Segment::hold(0.8, 6.0),
    Segment::hold(0.28, 7.0),
    Segment::hold(0.55, 8.0),
];

/// The excitation controller. See the module documentation.
#[derive(Debug, Clone)]
pub struct Excite {
    period_s: f64,
    /// The segment under way; `None` while climbing from the floor.
    turn: Option<Turn>,
}

/// The segment under way once the climb is over.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Turn {
    /// Index into the (cycled) schedule.
    index: usize,
    /// Up (+1) or down (-1).
    direction: f64,
    /// When it began, seconds.
    since_s: f64,
}

impl Excite {
    /// An excitation deciding every `period_s` seconds (the sensor period:
    /// the relay turns within one reading of the band's edge).
    pub fn new(period_s: f64) -> Excite {
        Excite {
            period_s,
            turn: None,
        }
    }

    /// The relay's command at `t_s`, `d_m` from the target and heading for
    /// `predicted_d_m`; `None` (no segment yet) is the climb from the floor.
    fn relay(&mut self, t_s: f64, d_m: f64, predicted_d_m: f64) -> f64 {
        let turn = match self.turn {
            None if d_m < -BAND_HALF_M * 0.5 => return EXCITE_MOST,
            None => Turn {
                index: 0,
                direction: -1.0,
                since_s: t_s,
            },
            Some(turn) => turn,
        };
        let segment = SCHEDULE[turn.index % SCHEDULE.len()];
        // A dither moves little either way: it ends at either side.
        let past_far_side = if segment.dither_half_s > 0.0 {
            predicted_d_m.abs() > BAND_HALF_M
        } else {
            predicted_d_m * turn.direction > BAND_HALF_M
        };
        let turn = if past_far_side || t_s - turn.since_s >= segment.max_s {
            // Turn towards the side of the band the blimp is not heading to.
            Turn {
                index: turn.index + 1,
                direction: if predicted_d_m > 0.0 { -1.0 } else { 1.0 },
                since_s: t_s,
            }
        } else {
            turn
        };
        self.turn = Some(turn);
        let segment = SCHEDULE[turn.index % SCHEDULE.len()];
        // Odd half-periods of a dither go the other way (the 1e-6 keeps a
        // decision on a boundary from flipping on floating-point noise).
        let reversed = segment.dither_half_s > 0.0
            && ((t_s - turn.since_s) / segment.dither_half_s + 1e-6).floor() as i64 % 2 == 1;
        let sign = if reversed { -1.0 } else { 1.0 };
        sign * turn.direction * segment.amplitude
    }
}

impl Controller for Excite {
    fn name(&self) -> String {
        "excite".to_string()
    }

    fn period_s(&self) -> f64 {
        self.period_s
    }

    fn decide(&mut self, estimate: &StateEstimate, target_m: f64) -> Result<f64, ControllerError> {
        if !estimate.initialised {
            return Ok(0.0);
        }
        let d_m = estimate.height_m - target_m;
        let predicted_d_m = d_m + estimate.velocity_mps * LOOK_AHEAD_S;
        let command = if d_m.abs() > GUARD_HALF_M && self.turn.is_some() {
            -d_m.signum() * EXCITE_MOST
        } else {
            self.relay(estimate.t_s, d_m, predicted_d_m)
        };
        Ok(command.clamp(-EXCITE_MOST, EXCITE_MOST))
    }

    fn reset(&mut self) {
        *self = Excite::new(self.period_s);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The command `excite` gives at `estimate` for the 2 m target.
    fn command(excite: &mut Excite, estimate: StateEstimate) -> f64 {
        excite
            .decide(&estimate, 2.0)
            .expect("the excitation always has a command")
    }

    fn at(t_s: f64, height_m: f64, velocity_mps: f64) -> StateEstimate {
        StateEstimate {
            t_s,
            height_m,
            velocity_mps,
            initialised: true,
            reading_age_s: 0.0,
        }
    }

    #[test]
    fn climbs_to_the_band_then_turns_at_its_far_side() {
        let mut excite = Excite::new(0.1);
        assert_eq!(command(&mut excite, at(0.0, 0.0, 0.0)), 0.8);
        // In the band and rising: the first segment goes down at 0.8.
        assert_eq!(command(&mut excite, at(5.0, 1.8, 0.3)), -0.8);
        // Predicted below the band: the next segment climbs at 0.45.
        assert_eq!(command(&mut excite, at(6.0, 1.5, -0.2)), 0.45);
        // Past its longest hold it turns even inside the band.
        assert_eq!(command(&mut excite, at(14.1, 2.0, 0.0)), 0.25);
    }

    #[test]
    fn outside_the_guard_band_it_pushes_back_at_full_thrust() {
        let mut excite = Excite::new(0.1);
        command(&mut excite, at(0.0, 1.9, 0.0));
        assert_eq!(command(&mut excite, at(1.0, 3.3, 0.0)), -0.8);
        assert_eq!(command(&mut excite, at(2.0, 0.7, 0.0)), 0.8);
        let mut blind = Excite::new(0.1);
        let unknown = StateEstimate {
            initialised: false,
            ..at(0.0, 0.0, 0.0)
        };
        assert_eq!(command(&mut blind, unknown), 0.0);
    }

    #[test]
    fn a_dither_reverses_every_half_period_and_ends_at_either_side_of_the_band() {
        let (index, dither) = SCHEDULE
            .iter()
            .enumerate()
            .find(|(_, s)| s.dither_half_s > 0.0)
            .expect("the schedule has a dither");
        let mut excite = Excite::new(0.1);
        excite.turn = Some(Turn {
            index,
            direction: 1.0,
            since_s: 100.0,
        });
        let half = dither.dither_half_s;
        let commands: Vec<f64> = (0..8)
            .map(|k| command(&mut excite, at(100.0 + (k as f64 + 0.5) * half, 2.0, 0.0)))
            .collect();
        for (k, u) in commands.iter().enumerate() {
            let sign = if k % 2 == 0 { 1.0 } else { -1.0 };
            assert_eq!(*u, sign * dither.amplitude, "half-period {k}: {commands:?}");
        }
        // Heading out of the band on the side it started from (up), it ends:
        // the next segment turns back down.
        let t = 100.0 + 8.5 * half;
        let next = command(&mut excite, at(t, 2.5, 0.2));
        let turn = excite.turn.expect("a segment is under way");
        assert_eq!((turn.index, turn.direction), (index + 1, -1.0));
        assert_eq!(next, -SCHEDULE[index + 1].amplitude);
    }

    #[test]
    fn every_command_is_within_the_motor_limit() {
        assert!(SCHEDULE
            .iter()
            .all(|s| (0.0..=EXCITE_MOST).contains(&s.amplitude)
                && s.max_s > 0.0
                && s.dither_half_s >= 0.0));
    }
}
