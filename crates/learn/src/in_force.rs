//! The command in force as a Q-function sees it: the mean command over the
//! last control period.
//!
//! A Q-function of `(d, v, a_prev, a)` is learned from decisions one control
//! period apart, each command held the whole period, so `a_prev` there is
//! the command the rotors answered over the period just past. The frozen
//! greedy policy may re-decide more often than that
//! (`[learn] hold_decision_period_s`); its `a_prev` is then the mean of the
//! commands of the last control period, weighted by how long each was in
//! force. That is the same quantity whenever commands are held a whole
//! period, and the nearest one a model-free learner can give otherwise: it
//! knows no rotor lag to weigh the history with.

use std::collections::VecDeque;

/// The commands of the last control period, with the time each began.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandInForce {
    period_s: f64,
    /// `(since_s, command)`, oldest first; the first entry began before the
    /// window and stands for everything earlier. Never empty.
    history: VecDeque<(f64, f64)>,
}

/// Two decision times this close (seconds) count as the same time (a
/// control period apart, say): flight times are sums of ticks, and rounding
/// must not let the command before the last one into the mean with a
/// weight of 1e-16.
pub const SAME_TIME_S: f64 = 1e-9;

impl CommandInForce {
    /// Motors off (command 0) since ever, averaged over `period_s` seconds.
    pub fn new(period_s: f64) -> CommandInForce {
        CommandInForce {
            period_s,
            history: VecDeque::from([(f64::NEG_INFINITY, 0.0)]),
        }
    }

    /// Back to motors off since ever (a new flight, a gap in experience).
    pub fn reset(&mut self) {
        *self = CommandInForce::new(self.period_s);
    }

    /// The last command given.
    pub fn last(&self) -> f64 {
        self.history.back().map_or(0.0, |&(_, a)| a)
    }

    /// `command` is in force from `t_s` on. Times go forward within a
    /// flight; one that does not (or is not finite) starts the history
    /// afresh at this command, so the mean never mixes two clocks.
    pub fn record(&mut self, t_s: f64, command: f64) {
        let newest_since = self.history.back().map_or(f64::NEG_INFINITY, |&(s, _)| s);
        if !t_s.is_finite() || t_s < newest_since {
            self.history.clear();
            self.history.push_back((f64::NEG_INFINITY, command));
            return;
        }
        self.history.push_back((t_s, command));
        // Entries that ended before the window can never count again
        // (times go forward), so at most one per decision in the last
        // period stays.
        let window_start = t_s - self.period_s;
        while self.history.len() > 1 && self.history[1].0 <= window_start + SAME_TIME_S {
            self.history.pop_front();
        }
    }

    /// The mean command over `[t_s - period, t_s]`, each command weighted by
    /// how long it was in force there. Exactly the last command when that
    /// has been in force a whole period.
    pub fn mean_at(&self, t_s: f64) -> f64 {
        let window_start = t_s - self.period_s;
        let Some(&(newest_since, newest)) = self.history.back() else {
            return 0.0;
        };
        let no_period = self.period_s.is_nan() || self.period_s <= 0.0;
        if no_period || newest_since <= window_start + SAME_TIME_S {
            return newest;
        }
        let mut weighted = 0.0;
        let mut end = t_s;
        for &(since, command) in self.history.iter().rev() {
            let start = since.max(window_start);
            weighted += command * (end - start).max(0.0);
            if since <= window_start {
                break;
            }
            end = since;
        }
        weighted / self.period_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    #[test]
    fn before_any_command_the_motors_were_off() {
        let commands = CommandInForce::new(0.5);
        assert_eq!(commands.mean_at(0.0), 0.0);
        assert_eq!(commands.last(), 0.0);
    }

    #[test]
    fn a_command_held_a_whole_period_is_the_mean_exactly() {
        let mut commands = CommandInForce::new(0.5);
        // Decision times as the flight loop makes them: ticks of 0.1 s.
        let times: Vec<f64> = (0..6).map(|k| (5 * k) as f64 * 0.1).collect();
        let actions = [0.8, -0.8, 0.3141, -0.2718, 0.7, 0.11];
        for (k, (&t, &a)) in times.iter().zip(&actions).enumerate() {
            if k > 0 {
                assert_eq!(commands.mean_at(t), actions[k - 1], "decision {k}");
            }
            commands.record(t, a);
        }
    }

    #[test]
    fn faster_decisions_are_averaged_over_the_period() {
        let mut commands = CommandInForce::new(0.5);
        commands.record(0.0, 0.8);
        commands.record(0.5, -0.8);
        // 0.1 s of -0.8 and 0.4 s of 0.8.
        assert!((commands.mean_at(0.6) - (0.4 * 0.8 - 0.1 * 0.8) / 0.5).abs() < 1e-12);
        commands.record(0.6, 0.0);
        commands.record(0.7, 0.5);
        // [0.3, 0.5) 0.8, [0.5, 0.6) -0.8, [0.6, 0.7) 0, [0.7, 0.8) 0.5.
        let expected = (0.2 * 0.8 - 0.1 * 0.8 + 0.1 * 0.5) / 0.5;
        assert!((commands.mean_at(0.8) - expected).abs() < 1e-12);
    }

    #[test]
    fn the_first_period_counts_the_motors_off_before_it() {
        let mut commands = CommandInForce::new(0.5);
        commands.record(0.0, 0.8);
        assert!((commands.mean_at(0.1) - 0.1 * 0.8 / 0.5).abs() < 1e-12);
    }

    #[test]
    fn time_going_back_starts_afresh_at_the_new_command() {
        let mut commands = CommandInForce::new(0.5);
        commands.record(10.0, 0.8);
        commands.record(10.1, -0.8);
        commands.record(1.0, 0.25);
        assert_eq!(commands.mean_at(1.1), 0.25);
        commands.record(f64::NAN, -0.5);
        assert_eq!(commands.mean_at(2.0), -0.5);
    }

    proptest! {
        /// The mean is a weighted mean of the commands given (and the 0
        /// before them), so it stays in their range, and the history keeps
        /// no more than one entry per decision of the last period.
        #[test]
        fn the_mean_stays_in_range_and_the_history_bounded(
            steps in prop::collection::vec((0.01f64..0.6, -0.8f64..=0.8), 1..400)
        ) {
            let mut commands = CommandInForce::new(0.5);
            let mut t = 0.0;
            for (gap, a) in steps {
                t += gap;
                let mean = commands.mean_at(t);
                prop_assert!((-0.8 - 1e-12..=0.8 + 1e-12).contains(&mean), "mean {mean}");
                commands.record(t, a);
                prop_assert!(commands.history.len() <= 52, "{} entries", commands.history.len());
            }
        }
    }
}
