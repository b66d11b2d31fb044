//! Monte Carlo returns from a sliding window (paper, Sec. V, eq. 7 and 8).
//!
//! A learner that is never reset has no episodes; the paper makes one per
//! step: for the pair `(s_t, a_t)` the episode is `t, ..., t + p`, and its
//! return is `R_t = sum_{i=0..p} gamma^i r_{t+i}` with reward `r = -|d|`
//! (eq. 8) and `p` the smallest integer with `gamma^p < theta`. The window
//! holds the last `p + 1` transitions and hands out each return as soon as
//! its `p` successors have been seen.
//!
//! Optionally each return also carries its first `n` rewards and the state
//! `s_{t+n}` they led to ([`Bootstrap`]), so a Q-function can estimate the
//! rest of the return from what it has learned instead of from the rewards
//! the exploring policy happened to collect (an n-step return).

use std::collections::VecDeque;

use serde::{Deserialize, Serialize};

use crate::LearnConfigError;

/// One step of experience.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Transition {
    /// The state `(d, v)` the action was chosen in (metres, m/s).
    pub state: [f64; 2],
    /// The action taken.
    pub action: f64,
    /// The command before it, still in force while the rotors spin up to
    /// the new one (0 in checkpoints written before it was recorded).
    #[serde(default)]
    pub previous_action: f64,
    /// `d = h - h*` of that state, metres (the reward is `-|d|`).
    pub offset_m: f64,
    /// When, seconds.
    pub t_s: f64,
    /// Whether the action was a random one (exploring), not the greedy
    /// choice (false in checkpoints written before it was recorded).
    #[serde(default)]
    pub random: bool,
}

/// The first rewards of a return and where they led: the return with its
/// tail estimated is `partial + discount * V(successor)`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Bootstrap {
    /// `sum_{i<n} gamma^i r_{t+i}`.
    pub partial: f64,
    /// `gamma^n`.
    pub discount: f64,
    /// The state `(d, v)` at `t + n` (metres, m/s).
    pub successor: [f64; 2],
    /// The command in force when the successor was seen (the one chosen at
    /// `t + n - 1`).
    #[serde(default)]
    pub successor_previous_action: f64,
}

/// A completed return.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Return {
    /// The state the return starts from.
    pub state: [f64; 2],
    /// The action taken there.
    pub action: f64,
    /// The command before it ([`Transition::previous_action`]).
    #[serde(default)]
    pub previous_action: f64,
    /// The discounted return.
    pub value: f64,
    /// When the state was visited, seconds.
    pub t_s: f64,
    /// Its first `n` rewards and the state they led to, when the window was
    /// asked for them ([`ReturnWindow::with_bootstrap`]).
    pub bootstrap: Option<Bootstrap>,
}

/// The reward of a state: `-|d|` (paper, eq. 8).
pub fn reward(offset_m: f64) -> f64 {
    -offset_m.abs()
}

/// The smallest `p` with `gamma^p < theta`.
pub fn horizon(gamma: f64, theta: f64) -> usize {
    let mut p = 0;
    let mut g = 1.0;
    while g >= theta {
        g *= gamma;
        p += 1;
    }
    p
}

/// The sliding window of the last `p + 1` transitions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ReturnWindow {
    gamma: f64,
    p: usize,
    /// Rewards before the bootstrap state, `1..=p`, if returns carry one.
    bootstrap_steps: Option<usize>,
    /// Whether a return is also cut at the first random action after its
    /// own (see [`ReturnWindow::cut_at_exploration`]).
    #[serde(default)]
    cut_at_exploration: bool,
    window: VecDeque<Transition>,
}

impl ReturnWindow {
    /// A window for discount `gamma` and threshold `theta`, both in (0, 1).
    pub fn new(gamma: f64, theta: f64) -> Result<ReturnWindow, LearnConfigError> {
        let bad = |field, value| -> LearnConfigError {
            blimp_core::Fields::section("learn")
                .invalid(field, value, "must be in (0, 1)")
                .into()
        };
        if !(gamma > 0.0 && gamma < 1.0) {
            return Err(bad("gamma", gamma));
        }
        if !(theta > 0.0 && theta < 1.0) {
            return Err(bad("theta", theta));
        }
        let p = horizon(gamma, theta);
        Ok(ReturnWindow {
            gamma,
            p,
            bootstrap_steps: None,
            cut_at_exploration: false,
            window: VecDeque::with_capacity(p + 1),
        })
    }

    /// Returns also carry their first `steps` rewards and the state after
    /// them (clamped to `1..=p`).
    pub fn with_bootstrap(mut self, steps: usize) -> ReturnWindow {
        self.bootstrap_steps = Some(steps.clamp(1, self.p.max(1)));
        self
    }

    /// Returns whose successors include a random action carry their rewards
    /// up to the first such step and the state there (earlier than the
    /// fixed bootstrap, if any); the others are complete Monte Carlo
    /// returns. From the state where an exploring action was taken on, the
    /// observed rewards are the exploring policy's, not the greedy one's.
    pub fn cut_at_exploration(mut self) -> ReturnWindow {
        self.cut_at_exploration = true;
        self
    }

    /// The episode length `p` (successors per return).
    pub fn horizon(&self) -> usize {
        self.p
    }

    /// Forget the window (after a gap in experience, e.g. a lost link).
    pub fn clear(&mut self) {
        self.window.clear();
    }

    /// Add the newest transition; returns the return of the oldest one once
    /// its `p` successors are in.
    pub fn push(&mut self, transition: Transition) -> Option<Return> {
        self.window.push_back(transition);
        if self.window.len() <= self.p {
            return None;
        }
        let mut value = 0.0;
        let mut discount = 1.0;
        let mut bootstrap = None;
        // The first successor chosen at random, if returns are cut there
        // (the window is scanned only then: this runs at every decision).
        let cut = if self.cut_at_exploration {
            self.window
                .iter()
                .skip(1)
                .position(|t| t.random)
                .map(|i| i + 1)
        } else {
            None
        };
        let tail_at = cut.into_iter().chain(self.bootstrap_steps).min();
        for (i, t) in self.window.iter().enumerate() {
            if Some(i) == tail_at {
                bootstrap = Some(Bootstrap {
                    partial: value,
                    discount,
                    successor: t.state,
                    successor_previous_action: t.previous_action,
                });
            }
            value += discount * reward(t.offset_m);
            discount *= self.gamma;
        }
        let first = self.window.pop_front()?;
        Some(Return {
            state: first.state,
            action: first.action,
            previous_action: first.previous_action,
            value,
            t_s: first.t_s,
            bootstrap,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn horizon_is_the_papers_p() {
        assert_eq!(horizon(0.8, 0.1), 11); // 0.8^10 = 0.107, 0.8^11 = 0.086
        assert_eq!(horizon(0.9, 0.1), 22);
        assert_eq!(horizon(0.5, 0.1), 4);
    }

    #[test]
    fn returns_match_a_hand_computed_window() {
        let mut w = ReturnWindow::new(0.8, 0.1).expect("valid");
        let offsets: Vec<f64> = (0..20).map(|i| f64::from(i) * 0.1 - 1.0).collect();
        let mut out = vec![];
        for (t, d) in offsets.iter().enumerate() {
            out.extend(w.push(Transition {
                state: [*d, 0.0],
                action: 0.0,
                previous_action: 0.0,
                offset_m: *d,
                t_s: t as f64,
                random: false,
            }));
        }
        assert_eq!(out.len(), 20 - 11);
        for (k, r) in out.iter().enumerate() {
            let expected: f64 = (0..=11)
                .map(|i| -0.8f64.powi(i as i32) * offsets[k + i].abs())
                .sum();
            assert!(
                (r.value - expected).abs() < 1e-12,
                "{k}: {} vs {expected}",
                r.value
            );
            assert_eq!(r.t_s, k as f64);
            assert_eq!(r.bootstrap, None);
        }
    }

    #[test]
    fn a_bootstrapped_return_splits_into_its_first_rewards_and_the_state_after_them() {
        let mut w = ReturnWindow::new(0.8, 0.1)
            .expect("valid")
            .with_bootstrap(3);
        let offsets: Vec<f64> = (0..15).map(|i| f64::from(i) * 0.1 - 0.7).collect();
        let mut out = vec![];
        for (t, d) in offsets.iter().enumerate() {
            out.extend(w.push(Transition {
                state: [*d, -f64::from(t as u32)],
                action: 0.1 * t as f64,
                previous_action: 0.1 * t.saturating_sub(1) as f64,
                offset_m: *d,
                t_s: t as f64,
                random: false,
            }));
        }
        for (k, r) in out.iter().enumerate() {
            let b = r.bootstrap.expect("asked for");
            let partial: f64 = (0..3)
                .map(|i| -0.8f64.powi(i) * offsets[k + i as usize].abs())
                .sum();
            assert!((b.partial - partial).abs() < 1e-12);
            assert!((b.discount - 0.512).abs() < 1e-12);
            assert_eq!(b.successor, [offsets[k + 3], -((k + 3) as f64)]);
            // The successor's previous command is the one chosen just before it.
            assert_eq!(b.successor_previous_action, 0.1 * (k + 2) as f64);
            assert_eq!(
                (r.action, r.previous_action),
                (0.1 * k as f64, 0.1 * k.saturating_sub(1) as f64)
            );
        }
        // Steps beyond the horizon are clamped to it.
        let w = ReturnWindow::new(0.8, 0.1)
            .expect("valid")
            .with_bootstrap(50);
        assert_eq!(w.bootstrap_steps, Some(11));
    }

    #[test]
    fn a_return_is_cut_at_the_first_random_action_after_its_own() {
        // gamma 0.5, theta 0.1: p = 4 successors per return.
        let mut w = ReturnWindow::new(0.5, 0.1)
            .expect("valid")
            .cut_at_exploration();
        let random = [
            true, false, false, true, false, false, false, false, false, false,
        ];
        let offsets: Vec<f64> = (0..random.len()).map(|i| 0.1 * i as f64 - 0.5).collect();
        let mut out = vec![];
        for (t, (d, r)) in offsets.iter().zip(random).enumerate() {
            out.extend(w.push(Transition {
                state: [*d, 0.01 * t as f64],
                action: 0.0,
                previous_action: 0.0,
                offset_m: *d,
                t_s: t as f64,
                random: r,
            }));
        }
        let reward = |i: usize| -offsets[i].abs();
        // Return 0 starts with a random action (its own is the one valued) and
        // is cut at step 3, the next random one.
        let b = out[0].bootstrap.expect("cut at step 3");
        let partial = reward(0) + 0.5 * reward(1) + 0.25 * reward(2);
        assert!((b.partial - partial).abs() < 1e-12, "{b:?}");
        assert!((b.discount - 0.125).abs() < 1e-12);
        assert_eq!(b.successor, [offsets[3], 0.03]);
        // Returns 1 and 2 are cut there too, at steps 2 and 1.
        assert!((out[1].bootstrap.expect("cut").discount - 0.25).abs() < 1e-12);
        assert!((out[2].bootstrap.expect("cut").discount - 0.5).abs() < 1e-12);
        // Return 3's own action is the random one, and nothing random follows
        // it: a whole Monte Carlo return, as are the later ones.
        for r in &out[3..] {
            assert_eq!(r.bootstrap, None, "{r:?}");
        }
        let whole: f64 = (0..=4)
            .map(|i| 0.5f64.powi(i) * reward(3 + i as usize))
            .sum();
        assert!((out[3].value - whole).abs() < 1e-12);
        // The value of a cut return is still its whole observed return.
        let seen: f64 = (0..=4).map(|i| 0.5f64.powi(i) * reward(i as usize)).sum();
        assert!((out[0].value - seen).abs() < 1e-12);

        // With a fixed bootstrap too, the earlier of the two steps wins.
        let mut w = ReturnWindow::new(0.5, 0.1)
            .expect("valid")
            .with_bootstrap(2)
            .cut_at_exploration();
        let mut out = vec![];
        for t in 0..6 {
            out.extend(w.push(Transition {
                state: [0.0, 0.0],
                action: 0.0,
                previous_action: 0.0,
                offset_m: 0.1,
                t_s: t as f64,
                random: t == 1,
            }));
        }
        assert!((out[0].bootstrap.expect("cut").discount - 0.5).abs() < 1e-12);
        assert!((out[1].bootstrap.expect("fixed").discount - 0.25).abs() < 1e-12);
    }
}
