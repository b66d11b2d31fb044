//! What both links do in real time, written once: the flight's clock of
//! ticks against the wall (paced by the speed-up, with late ticks counted),
//! readings stamped on the flight's clock by the vehicle's, and the outage
//! accounting of every tick.

use std::time::{Duration, Instant};

use blimp_core::EnvError;

use crate::state::LinkHealth;

/// The flight's clock: tick `k` ends at flight time `k * tick_s`, which is
/// `k * tick_s / speed` seconds of wall time after the flight started.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TickClock {
    started: Option<Instant>,
    tick: u64,
    tick_s: f64,
    speed: f64,
}

/// One tick of the flight's clock.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tick {
    /// Flight time at its end, seconds.
    pub(crate) now_s: f64,
    /// When it ends on the wall clock: whatever arrives before is its.
    pub(crate) deadline: Instant,
    /// It started after its deadline (the loop was late).
    pub(crate) late: bool,
}

impl TickClock {
    /// A clock of ticks of `tick_s` flight seconds at `speed` times real
    /// time, not started.
    pub(crate) fn new(tick_s: f64, speed: f64) -> TickClock {
        TickClock {
            started: None,
            tick: 0,
            tick_s,
            speed,
        }
    }

    /// Start (or start again) at flight time 0, now, with ticks of
    /// `tick_s` (one sensor period of the vehicle that answered).
    pub(crate) fn start(&mut self, tick_s: f64) {
        self.started = Some(Instant::now());
        self.tick = 0;
        self.tick_s = tick_s;
    }

    /// Ticks flown since the start.
    pub(crate) fn ticks(&self) -> u64 {
        self.tick
    }

    /// The next tick; an error before [`TickClock::start`].
    pub(crate) fn next(&mut self) -> Result<Tick, EnvError> {
        let started = self.started.ok_or(EnvError::NotReset)?;
        self.tick += 1;
        let now_s = self.tick as f64 * self.tick_s;
        let deadline = started + Duration::from_secs_f64(now_s / self.speed);
        Ok(Tick {
            now_s,
            deadline,
            late: Instant::now() > deadline,
        })
    }
}

/// Readings stamped on the flight's clock by the vehicle's: the offset
/// between the two is the least latency seen since (re)connection (the
/// reading that came soonest after it was taken), and stamps are kept in
/// order and never in the future (the filter needs both).
///
/// Not the first reading's latency: a reading is seen at the flight's tick,
/// so its latency is the link's plus up to a tick of waiting. Taken from the
/// first, an offset a tick too large pushes every later reading that comes
/// in sooner onto `now`, and the even spacing of the vehicle's stamps is
/// lost (two readings on one tick, none on the next): identification reads
/// that as sensor noise, +13% on a quick blimp.
#[derive(Debug, Clone, Copy, Default)]
pub(crate) struct Stamper {
    offset_s: Option<f64>,
    last_t_s: f64,
}

impl Stamper {
    /// The flight time of a reading the vehicle took at `vehicle_s` on its
    /// clock, received at flight time `now_s`.
    pub(crate) fn stamp(&mut self, vehicle_s: f64, now_s: f64) -> f64 {
        let latency = now_s - vehicle_s;
        let offset = self.offset_s.map_or(latency, |o| o.min(latency));
        self.offset_s = Some(offset);
        let t_s = (vehicle_s + offset).clamp(self.last_t_s, now_s);
        self.last_t_s = t_s;
        t_s
    }

    /// A reading with no clock of its own, received at `now_s`: in order.
    pub(crate) fn stamp_now(&mut self, now_s: f64) -> f64 {
        let t_s = now_s.max(self.last_t_s);
        self.last_t_s = t_s;
        t_s
    }

    /// The vehicle's clock may have started anew (a restart, a long
    /// silence): the next reading takes the offset again.
    pub(crate) fn clock_restarted(&mut self) {
        self.offset_s = None;
    }

    /// A new flight: no offset, no reading yet.
    pub(crate) fn reset(&mut self) {
        *self = Stamper::default();
    }
}

impl LinkHealth {
    /// Account one tick of `tick_s`: whether the link is `up` at its end,
    /// the readings it brought, and whether it started late. An outage
    /// counts when the link goes down; its seconds while it stays down.
    pub(crate) fn account_tick(&mut self, up: bool, tick_s: f64, readings: usize, late: bool) {
        if self.up && !up {
            self.outages = self.outages.saturating_add(1);
        }
        if !up {
            self.seconds_lost += tick_s;
        }
        self.up = up;
        self.readings = self.readings.saturating_add(readings as u64);
        self.deadline_misses = self.deadline_misses.saturating_add(u64::from(late));
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stamps_follow_the_vehicles_clock_in_order_and_never_ahead() {
        let mut s = Stamper::default();
        // First reading: the offset is taken, the stamp is now.
        assert_eq!(s.stamp(100.0, 5.0), 5.0);
        assert!((s.stamp(100.1, 5.2) - 5.1).abs() < 1e-12);
        // Out of order on the vehicle's clock: held at the last stamp.
        assert!((s.stamp(99.0, 5.3) - 5.1).abs() < 1e-12);
        // Ahead of now: held at now.
        assert_eq!(s.stamp(200.0, 5.4), 5.4);
        s.clock_restarted();
        assert_eq!(s.stamp(0.5, 6.0), 6.0);
        assert_eq!(s.stamp_now(5.9), 6.0);
    }

    #[test]
    fn readings_seen_up_to_a_tick_late_keep_the_vehicles_spacing() {
        // Taken every 0.1 s; seen at the flight's 0.1 s ticks, some on the
        // tick they were taken in, some on the next.
        let mut s = Stamper::default();
        let seen = [0.5, 0.5, 0.7, 0.7, 0.9, 1.0, 1.1, 1.3, 1.3];
        let stamps: Vec<f64> = seen
            .iter()
            .enumerate()
            .map(|(k, &now)| s.stamp(0.4 + 0.1 * k as f64, now))
            .collect();
        // The first is a tick late; once a reading comes in at once, every
        // stamp is the vehicle's, evenly spaced.
        for (k, t) in stamps.iter().enumerate().skip(1) {
            assert!((t - (0.4 + 0.1 * k as f64)).abs() < 1e-9, "{stamps:?}");
        }
    }

    #[test]
    fn an_outage_counts_once_and_its_seconds_while_it_lasts() {
        let mut h = LinkHealth {
            up: true,
            ..LinkHealth::default()
        };
        h.account_tick(false, 0.1, 0, false);
        h.account_tick(false, 0.1, 0, true);
        h.account_tick(true, 0.1, 1, false);
        assert_eq!(h.outages, 1);
        assert!((h.seconds_lost - 0.2).abs() < 1e-12);
        assert_eq!((h.readings, h.deadline_misses), (1, 1));
        assert!(h.up);
    }

    #[test]
    fn ticks_are_paced_from_the_start_and_refused_before_it() {
        let mut clock = TickClock::new(0.5, 10.0);
        assert!(clock.next().is_err());
        clock.start(0.1);
        let first = clock.next().expect("started");
        let second = clock.next().expect("started");
        assert_eq!(clock.ticks(), 2);
        assert!((first.now_s - 0.1).abs() < 1e-12);
        assert!((second.now_s - 0.2).abs() < 1e-12);
        let gap = second.deadline - first.deadline;
        assert!((gap.as_secs_f64() - 0.01).abs() < 1e-6, "{gap:?}");
    }
}
