//! The champion guard: the learner's own flight scored over windows of
//! learning time (the mean `|d|` of its decisions), and the best Q-function
//! so far kept beside the one that learns. When learning makes the greedy
//! policy fly worse for a few windows in a row, the champion is flown and
//! learned on from there (a rollback); a policy on probation when learning
//! ends is replaced by the champion too.
//!
//! Model-free: it reads nothing but the offsets the learner itself decides
//! on. What it guards against was measured on development seeds 100-109:
//! when the store fills and evictions begin, 3 to 4 flights in 10 flew
//! 3-10x their earlier mean `|d|` for 10-30 minutes (docs/learning.md,
//! "How the defaults were chosen").
//!
//! A worse window is one above `worse_factor` times the median of the last
//! [`REFERENCE_WINDOWS`] good ones. After a rollback the champion's own
//! next window tells the cause apart: if the champion flies as badly, the
//! blimp or its air changed (a payload, a draught), not the learning, and
//! the reference starts again from that level instead of rolling back for
//! ever.

use blimp_core::{Event, EventKind};

use crate::LearnConfig;

/// Good windows whose median is the reference: five minutes at the
/// default 60 s, long enough that one gusty window does not move it.
pub const REFERENCE_WINDOWS: usize = 5;

/// Good windows needed before any window is judged against them.
const REFERENCE_AT_LEAST: usize = 3;

/// The guard's settings (`[learn] champion_*`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChampionSettings {
    /// Window length, seconds of learning.
    pub window_s: f64,
    /// A window's mean `|d|` above this times the reference is worse.
    pub worse_factor: f64,
    /// Worse windows in a row before a rollback.
    pub strikes: u32,
    /// Learning time the first window starts at, seconds.
    pub from_s: f64,
}

impl ChampionSettings {
    /// The guard `config` asks for, if any (`champion_window_s = 0`: none).
    pub fn of(config: &LearnConfig) -> Option<ChampionSettings> {
        (config.champion_window_s > 0.0).then_some(ChampionSettings {
            window_s: config.champion_window_s,
            worse_factor: config.champion_worse_factor,
            strikes: config.champion_strikes.max(1),
            from_s: config.champion_from_s,
        })
    }
}

/// The window being scored.
#[derive(Debug, Clone, Copy)]
struct Window {
    /// Its index: it covers `[from_s + k window_s, from_s + (k + 1) window_s)`.
    index: u64,
    sum_m: f64,
    count: u32,
}

/// The guard and the champion it keeps.
#[derive(Debug, Clone)]
pub struct Champion<Q> {
    settings: ChampionSettings,
    best: Option<(Q, f64)>,
    /// Mean `|d|` of the last good windows, oldest first (at most
    /// [`REFERENCE_WINDOWS`]).
    good_m: Vec<f64>,
    window: Option<Window>,
    strikes: u32,
    last_struck_m: Option<(f64, f64)>,
    after_rollback: bool,
    events: Vec<Event>,
}

impl<Q: Clone> Champion<Q> {
    /// A guard with nothing scored yet.
    pub fn new(settings: ChampionSettings) -> Champion<Q> {
        Champion {
            settings,
            best: None,
            good_m: Vec::with_capacity(REFERENCE_WINDOWS + 1),
            window: None,
            strikes: 0,
            last_struck_m: None,
            after_rollback: false,
            events: Vec::new(),
        }
    }

    /// What the guard noted so far, oldest first.
    pub fn events(&self) -> &[Event] {
        &self.events
    }

    /// The reference: the median mean `|d|` of the recent good windows.
    pub fn reference_m(&self) -> Option<f64> {
        (self.good_m.len() >= REFERENCE_AT_LEAST).then(|| blimp_core::order::median(&self.good_m))
    }

    /// One learning decision at `learning_s` seconds of learning (`t_s` of
    /// the flight, for events) with offset `d_m`: scored, and, when it
    /// closes a window that makes the last `strikes` worse ones, `q`
    /// replaced by the champion.
    pub fn observe(&mut self, learning_s: f64, t_s: f64, d_m: f64, q: &mut Q) {
        if !(learning_s >= self.settings.from_s && d_m.is_finite()) {
            return;
        }
        let index = ((learning_s - self.settings.from_s) / self.settings.window_s).floor() as u64;
        match self.window {
            Some(w) if w.index == index => {}
            previous => {
                if let Some(done) = previous.filter(|w| w.count > 0) {
                    self.judge(done.sum_m / f64::from(done.count), learning_s, t_s, q);
                }
                self.window = Some(Window {
                    index,
                    sum_m: 0.0,
                    count: 0,
                });
            }
        }
        if let Some(w) = self.window.as_mut() {
            w.sum_m += d_m.abs();
            w.count += 1;
        }
    }

    /// Learning ends: a policy whose last window was worse than the
    /// reference is replaced by the champion.
    pub fn at_freeze(&mut self, t_s: f64, q: &mut Q) {
        if self.strikes > 0 && self.roll_back(t_s, q, true) {
            self.strikes = 0;
        }
    }

    /// Replace `q` by the champion and note it, judged by the last worse
    /// window; whether there was a champion to roll back to.
    fn roll_back(&mut self, t_s: f64, q: &mut Q, at_freeze: bool) -> bool {
        let (Some((best, at_s)), Some((window_m, reference_m))) =
            (self.best.as_ref(), self.last_struck_m)
        else {
            return false;
        };
        *q = best.clone();
        self.events.push(Event {
            t_s,
            kind: EventKind::RolledBack {
                window_error_m: window_m,
                reference_error_m: reference_m,
                champion_at_s: *at_s,
                at_freeze,
            },
        });
        true
    }

    fn promote(&mut self, score_m: f64, learning_s: f64, q: &Q) {
        self.strikes = 0;
        self.good_m.push(score_m);
        if self.good_m.len() > REFERENCE_WINDOWS {
            self.good_m.remove(0);
        }
        self.best = Some((q.clone(), learning_s));
    }

    fn judge(&mut self, score_m: f64, learning_s: f64, t_s: f64, q: &mut Q) {
        let reference = self.reference_m();
        let worse = reference.is_some_and(|r| score_m > self.settings.worse_factor * r);
        if std::mem::take(&mut self.after_rollback) && worse {
            // The champion itself flew as badly: a new level, not a
            // learning that went wrong.
            self.good_m.clear();
            self.events.push(Event {
                t_s,
                kind: EventKind::GuardReset {
                    window_error_m: score_m,
                },
            });
            self.promote(score_m, learning_s, q);
            return;
        }
        let Some(reference_m) = reference.filter(|_| worse) else {
            self.promote(score_m, learning_s, q);
            return;
        };
        self.strikes += 1;
        self.last_struck_m = Some((score_m, reference_m));
        if self.strikes < self.settings.strikes {
            return;
        }
        self.after_rollback = self.roll_back(t_s, q, false);
        self.strikes = 0;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Q-function that is only a version number: what was restored shows.
    type Version = u32;

    fn settings() -> ChampionSettings {
        ChampionSettings {
            window_s: 60.0,
            worse_factor: 2.0,
            strikes: 2,
            from_s: 300.0,
        }
    }

    /// Fly `minutes` windows of one decision a second from `start_s` with
    /// `|d|` from `error_m(minute)`, the Q-function's version rising every
    /// window (learning).
    fn fly(
        guard: &mut Champion<Version>,
        q: &mut Version,
        start_s: f64,
        minutes: u32,
        error_m: impl Fn(u32) -> f64,
    ) {
        for minute in 0..minutes {
            for s in 0..60 {
                let t = start_s + f64::from(minute * 60 + s);
                let sign = if s % 2 == 0 { 1.0 } else { -1.0 };
                guard.observe(t, t, sign * error_m(minute), q);
            }
            *q += 1;
        }
    }

    #[test]
    fn a_steady_flight_never_rolls_back() {
        let mut guard = Champion::new(settings());
        let mut q: Version = 0;
        // Windows scattering by +-40% around 2 cm, as gusts make them.
        let scatter = [1.0, 1.4, 0.7, 1.2, 0.6, 1.3, 0.9, 1.4, 0.6, 1.1];
        fly(&mut guard, &mut q, 300.0, 120, |m| {
            0.02 * scatter[m as usize % scatter.len()]
        });
        assert!(guard.events().is_empty(), "{:?}", guard.events());
        assert_eq!(q, 120, "the learning Q-function was never replaced");
        guard.at_freeze(7500.0, &mut q);
        assert_eq!(q, 120);
    }

    #[test]
    fn a_return_drop_rolls_back_to_the_last_good_policy() {
        let mut guard = Champion::new(settings());
        let mut q: Version = 0;
        // Ten good minutes at 2 cm, then the policy falls into a 15 cm cycle.
        fly(&mut guard, &mut q, 300.0, 10, |_| 0.02);
        assert_eq!(q, 10);
        fly(&mut guard, &mut q, 900.0, 2, |_| 0.15);
        // The second bad window closes with the first decision after it.
        guard.observe(1020.0, 1020.0, 0.02, &mut q);
        let rolled: Vec<&Event> = guard
            .events()
            .iter()
            .filter(|e| matches!(e.kind, EventKind::RolledBack { .. }))
            .collect();
        assert_eq!(rolled.len(), 1, "{:?}", guard.events());
        let EventKind::RolledBack {
            window_error_m,
            reference_error_m,
            champion_at_s,
            at_freeze,
        } = rolled[0].kind
        else {
            unreachable!("filtered on RolledBack")
        };
        assert!((window_error_m - 0.15).abs() < 1e-9);
        assert!((reference_error_m - 0.02).abs() < 1e-9);
        assert!(!at_freeze);
        // The champion is the version of the last good window's end (the
        // Q-function after ten minutes), promoted when the window closed.
        assert_eq!(q, 10, "rolled back to the champion");
        assert!((champion_at_s - 900.0).abs() < 1e-9);
    }

    #[test]
    fn one_bad_window_is_a_strike_not_a_rollback_but_freezing_on_it_restores() {
        let mut guard = Champion::new(settings());
        let mut q: Version = 0;
        fly(&mut guard, &mut q, 300.0, 6, |_| 0.02);
        fly(&mut guard, &mut q, 660.0, 1, |_| 0.10);
        guard.observe(720.0, 720.0, 0.02, &mut q);
        assert!(guard.events().is_empty());
        assert_eq!(q, 7);
        guard.at_freeze(721.0, &mut q);
        assert_eq!(q, 6, "frozen on probation: the champion flies");
        assert!(matches!(
            guard.events()[0].kind,
            EventKind::RolledBack {
                at_freeze: true,
                ..
            }
        ));
    }

    #[test]
    fn a_changed_blimp_resets_the_guard_instead_of_rolling_back_for_ever() {
        let mut guard = Champion::new(settings());
        let mut q: Version = 0;
        fly(&mut guard, &mut q, 300.0, 6, |_| 0.02);
        // A payload: every policy, the champion's too, flies at 8 cm now.
        fly(&mut guard, &mut q, 660.0, 20, |_| 0.08);
        let codes: Vec<&str> = guard.events().iter().map(|e| e.kind.code()).collect();
        assert_eq!(
            codes,
            ["rolled_back", "guard_reset"],
            "{:?}",
            guard.events()
        );
        let reference = guard.reference_m().expect("a reference again");
        assert!((reference - 0.08).abs() < 1e-12, "{reference}");
    }

    #[test]
    fn nothing_is_judged_before_the_first_window_or_without_a_reference() {
        let mut guard = Champion::new(settings());
        let mut q: Version = 0;
        // Before 300 s nothing counts, however bad.
        fly(&mut guard, &mut q, 0.0, 5, |_| 1.0);
        assert_eq!(guard.reference_m(), None);
        // The first three windows build the reference whatever they are.
        fly(&mut guard, &mut q, 300.0, 3, |m| 0.02 * f64::from(m + 1));
        guard.observe(480.0, 480.0, 0.0, &mut q);
        let reference = guard.reference_m().expect("three windows make one");
        assert!((reference - 0.04).abs() < 1e-12, "{reference}");
        assert!(guard.events().is_empty());
    }
}
