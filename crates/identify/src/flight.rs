//! A flight as the fit sees it: readings and the commands that were applied.

use serde::{Deserialize, Serialize};

/// One range reading.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Reading {
    /// When it was taken, seconds on the flight's clock.
    pub t_s: f64,
    /// The range, metres; `None` when no echo came back.
    pub range_m: Option<f64>,
    /// Whether the flight's own filter refused it (invalid, implausible or a
    /// stuck repeat): such a reading is not evidence of the height.
    pub refused: bool,
}

/// One command, held from its time until the next.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// When it was decided, seconds on the flight's clock.
    pub t_s: f64,
    /// The motor command, in `[-0.8, 0.8]`.
    pub command: f64,
}

/// A logged flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Flight {
    /// Where it came from (a run folder), for reports.
    pub name: String,
    /// Readings in time order.
    pub readings: Vec<Reading>,
    /// Commands in time order.
    pub commands: Vec<Command>,
}

/// The height above which the blimp counts as airborne for the fit, metres:
/// below it the hull may rest on the floor, where the readings clamp at the
/// sensor's shortest range and the dynamics are the floor's, not the air's.
pub const AIRBORNE_M: f64 = 0.3;

/// Echoes in a row that make a lift-off.
pub const LIFT_OFF_READINGS: usize = 5;

/// How far those echoes may spread, metres: 5 readings of a 0.4 m/s climb
/// span 0.2 m; a false echo lands anywhere in the sensor's 6 m.
pub const LIFT_OFF_SPREAD_M: f64 = 0.25;

impl Flight {
    /// The command in force at `t_s` (zero before the first): a command
    /// decided at `T` is applied from just after `T`.
    pub fn command_at(&self, t_s: f64) -> f64 {
        let i = self.commands.partition_point(|c| c.t_s < t_s);
        i.checked_sub(1).map_or(0.0, |k| self.commands[k].command)
    }

    /// The first time after `t_s` at which the command changes, if any.
    pub fn next_change_after(&self, t_s: f64) -> Option<f64> {
        let i = self.commands.partition_point(|c| c.t_s <= t_s);
        self.commands.get(i).map(|c| c.t_s)
    }

    /// Index of the first of [`LIFT_OFF_READINGS`] echoes in a row above
    /// [`AIRBORNE_M`] that agree within [`LIFT_OFF_SPREAD_M`]: where the fit
    /// starts. One echo is not enough: a false echo off the hull reads
    /// metres while the blimp still rests on the floor.
    pub fn lift_off(&self) -> Option<usize> {
        let echoes: Vec<(usize, f64)> = self
            .readings
            .iter()
            .enumerate()
            .filter(|(_, r)| !r.refused)
            .filter_map(|(i, r)| r.range_m.map(|h| (i, h)))
            .collect();
        echoes
            .windows(LIFT_OFF_READINGS)
            .find(|run| {
                let (lo, hi) = run
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (_, h)| {
                        (lo.min(*h), hi.max(*h))
                    });
                lo > AIRBORNE_M && hi - lo < LIFT_OFF_SPREAD_M
            })
            .map(|run| run[0].0)
    }

    /// The flight up to (and excluding) `t_s`.
    pub fn until(&self, t_s: f64) -> Flight {
        Flight {
            name: self.name.clone(),
            readings: self
                .readings
                .iter()
                .copied()
                .filter(|r| r.t_s < t_s)
                .collect(),
            commands: self
                .commands
                .iter()
                .copied()
                .filter(|c| c.t_s < t_s)
                .collect(),
        }
    }

    /// Seconds from lift-off to the last reading (0 if it never lifted off).
    pub fn airborne_s(&self) -> f64 {
        match (self.lift_off(), self.readings.last()) {
            (Some(i), Some(last)) => last.t_s - self.readings[i].t_s,
            _ => 0.0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_command_holds_from_just_after_its_time_until_the_next() {
        let flight = Flight {
            name: String::new(),
            readings: Vec::new(),
            commands: vec![
                Command {
                    t_s: 0.0,
                    command: 0.8,
                },
                Command {
                    t_s: 1.0,
                    command: -0.3,
                },
            ],
        };
        assert_eq!(flight.command_at(0.0), 0.0);
        assert_eq!(flight.command_at(0.05), 0.8);
        assert_eq!(flight.command_at(1.0), 0.8);
        assert_eq!(flight.command_at(1.01), -0.3);
        assert_eq!(flight.next_change_after(0.0), Some(1.0));
        assert_eq!(flight.next_change_after(1.0), None);
    }
}
