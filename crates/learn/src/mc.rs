//! On-policy epsilon-greedy Monte Carlo control (paper, Table I, in its online
//! form of Sec. V), generic over how the Q-function is represented: a table
//! ([`crate::tabular::TabularQ`]) or a Gaussian process (the GP learner).

pub use blimp_core::Decision;
use blimp_core::{Controller, ControllerError, StateEstimate};
use documented::DocumentedFields;
use rand::{Rng, SeedableRng};
use rand_pcg::Pcg64;
use serde::{Deserialize, Serialize};

use crate::champion::{Champion, ChampionSettings};
use crate::in_force::{CommandInForce, SAME_TIME_S};
use crate::returns::{Return, ReturnWindow, Transition};
use crate::safety::{allowed_actions, allowed_actions_at_age, enforce, enforce_at_age};
use crate::target_trim::TargetTrim;
use crate::{LearnConfig, LearnConfigError};

/// What the learner knows when it chooses an action.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LearnerState {
    /// `d = h - h*`, metres.
    pub d_m: f64,
    /// Vertical velocity, m/s.
    pub v_mps: f64,
    /// The command still in force (the one chosen a period before): the
    /// rotors are still answering it.
    pub previous_action: f64,
}

/// A Q-function a Monte Carlo learner can train and act on. Cloned to keep
/// a champion ([`crate::champion`]) and to freeze a copy.
pub trait QFunction: Clone {
    /// Take in one completed return.
    fn update(&mut self, ret: &Return);

    /// The greedy action in state `s` within the `allowed` interval.
    fn greedy(&self, s: &LearnerState, allowed: (f64, f64)) -> f64;

    /// The action that maximises the value plus `bonus` times its
    /// uncertainty, for exploring; the greedy action for a representation
    /// that knows no uncertainty (the default).
    fn optimistic(&self, s: &LearnerState, allowed: (f64, f64), bonus: f64) -> f64 {
        let _ = bonus;
        self.greedy(s, allowed)
    }

    /// Whether the choice depends on the previous command (the tabular Q
    /// and the paper's GP: no).
    fn sees_previous_action(&self) -> bool {
        false
    }

    /// How much the function has learned (samples, or visited cells).
    fn samples(&self) -> usize;

    /// Finish any work still running in the background (a hyperparameter
    /// fit, say), so what is read next reflects everything learned.
    fn settle(&mut self) {}

    /// The representation's fitted numbers (hyperparameters), named, for
    /// live views; none by default.
    fn fitted_numbers(&self) -> Vec<(&'static str, f64)> {
        Vec::new()
    }
}

/// Exploration rate over time: `floor + (start - floor) exp(-t / decay_s)`.
/// Defaults: from 1 (pure exploration at switch-on) to a floor of 0.05 with a
/// 50 s time constant: epsilon is 0.18 after 100 s and 0.07 after 200 s.
/// The paper's Fig. 4 falls over its 300 s instead (100 s, kept in
/// `presets/paper.toml`). The time constant and the persistence were chosen
/// on development seeds: at 50 s, with the safety look-ahead at 2.5 s
/// (`LearnConfig::safety_lookahead_s`), the hold after 120 s of learning is
/// better on each of three sets of 40 (medians 1.156 / 1.144 / 1.128
/// against 1.147 / 1.217 / 1.181 at 100 s; 3 seeds of 120 over 1.5x against
/// 18), after 300 s 119 of 120 seeds are within 1.2x (against 118; medians
/// 1.052 / 1.057 / 1.049 against 1.033 / 1.048 / 1.045), and the fault
/// campaign's worst hold of 1000 is 1.85x against 2.72x; docs/learning.md,
/// "How the defaults were chosen".
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct EpsilonSchedule {
    /// Epsilon at t = 0.
    pub start: f64,
    /// Epsilon never falls below this.
    pub floor: f64,
    /// A second floor that holds from `late_floor_from_s` on: more
    /// exploration late in a long flight without more in its first minutes
    /// (a learner stopped before `late_floor_from_s` flies as without it).
    /// 0 = off.
    pub late_floor: f64,
    /// When `late_floor` starts to hold, seconds of learning.
    pub late_floor_from_s: f64,
    /// Time constant of the decay, seconds.
    pub decay_s: f64,
    /// Probability that a random action repeats the previous random action
    /// (when it is still allowed) instead of drawing a new one, per
    /// decision. Independent draws every decision average out before the
    /// slow blimp responds, so exploration stays near where the blimp is;
    /// repeated ones move it. Default 0.837 at the 0.5 s period, 0.7 per
    /// second (0.837^2), so a random action lasts ~3 s on average as with
    /// 0.7 at 1 s, which was chosen on development seeds (docs/learning.md); at
    /// 0.5 s, 0.7 per decision (a random action of ~1.7 s) held worse.
    pub persistence: f64,
    /// Exploration stops at this learning time, seconds (epsilon 0 from
    /// then on; learning goes on from the greedy policy's own experience,
    /// deciding every `[learn] hold_decision_period_s` as the frozen policy
    /// does); 0 = explore for ever at the floor.
    pub explore_until_s: f64,
    /// Optimism while learning: the non-random action maximises `Q +
    /// optimism * epsilon(t) * sigma`, with `sigma` the GP's (approximate)
    /// posterior standard deviation, so exploration goes where the learner
    /// knows least and fades with the schedule. 0 = plain epsilon-greedy
    /// (the paper).
    pub optimism: f64,
}

impl Default for EpsilonSchedule {
    fn default() -> Self {
        EpsilonSchedule {
            start: 1.0,
            floor: 0.05,
            late_floor: 0.0,
            late_floor_from_s: 120.0,
            decay_s: 50.0,
            persistence: 0.837,
            explore_until_s: 0.0,
            optimism: 0.0,
        }
    }
}

blimp_core::field_docs_from_doc_comments!(EpsilonSchedule);

impl EpsilonSchedule {
    /// Check every field (`epsilon.*`).
    pub fn validate(&self) -> Result<(), blimp_core::FieldError> {
        let fields = blimp_core::Fields::section("epsilon");
        let unit = |x: f64| (0.0..=1.0).contains(&x);
        fields.require("start", self.start, unit(self.start), "must be in [0, 1]")?;
        fields.require("floor", self.floor, unit(self.floor), "must be in [0, 1]")?;
        fields.require(
            "late_floor",
            self.late_floor,
            unit(self.late_floor),
            "must be in [0, 1] (0 = off)",
        )?;
        fields.require(
            "late_floor_from_s",
            self.late_floor_from_s,
            self.late_floor_from_s.is_finite() && self.late_floor_from_s >= 0.0,
            "must be a number of seconds >= 0",
        )?;
        fields.require(
            "persistence",
            self.persistence,
            unit(self.persistence),
            "must be in [0, 1]",
        )?;
        fields.require(
            "explore_until_s",
            self.explore_until_s,
            self.explore_until_s.is_finite() && self.explore_until_s >= 0.0,
            "must be a number of seconds >= 0 (0 = always explore)",
        )?;
        fields.require(
            "optimism",
            self.optimism,
            self.optimism.is_finite() && (0.0..=100.0).contains(&self.optimism),
            "must be in [0, 100] (0 = epsilon-greedy)",
        )?;
        fields.require("decay_s", self.decay_s, self.decay_s > 0.0, "must be > 0")
    }

    /// Epsilon at time `t_s`.
    pub fn at(&self, t_s: f64) -> f64 {
        if self.explore_until_s > 0.0 && t_s >= self.explore_until_s {
            return 0.0;
        }
        let decayed = self.floor + (self.start - self.floor) * (-t_s.max(0.0) / self.decay_s).exp();
        if t_s >= self.late_floor_from_s {
            decayed.max(self.late_floor)
        } else {
            decayed
        }
    }
}

/// Epsilon-greedy Monte Carlo control over a Q-function.
#[derive(Debug, Clone)]
pub struct MonteCarloLearner<Q> {
    q: Q,
    config: LearnConfig,
    schedule: EpsilonSchedule,
    window: ReturnWindow,
    rng: Pcg64,
    seed: u64,
    learning: bool,
    last: Option<Decision>,
    last_random: Option<f64>,
    /// The commands in force: the last one chosen while exploring, their
    /// mean over the last control period when frozen or re-deciding (0 at switch-on and after a
    /// gap in experience, when the pilot's failsafe turned the motors off).
    in_force: CommandInForce,
    /// Learning on without exploring any more (`explore_until_s` passed),
    /// it decides as its frozen policy does, every hold decision period,
    /// and learns from the control periods' mean commands.
    redeciding: bool,
    /// While re-deciding: the transition of the last control-period
    /// boundary, whose action (the mean command over the period after it)
    /// is known at the next one.
    pending: Option<Transition>,
    /// When the last control period began (its first decision), seconds.
    period_began_s: Option<f64>,
    /// Integral action around the greedy policy, if configured
    /// (`target_trim.rs`): it runs while the policy decides greedily at the
    /// hold's period (frozen, or learning on after exploring).
    trim: Option<TargetTrim>,
    returns: u64,
    /// Learning time before this flight (a resumed run), seconds: the
    /// exploration schedule continues from it.
    earlier_s: f64,
    /// The champion guard, if configured (`[learn] champion_window_s`).
    champion: Option<Champion<Q>>,
}

impl<Q: QFunction> MonteCarloLearner<Q> {
    /// A learner starting from `q`, exploring with its own random stream from `seed`.
    pub fn new(
        q: Q,
        config: LearnConfig,
        schedule: EpsilonSchedule,
        seed: u64,
    ) -> Result<Self, LearnConfigError> {
        config.validate()?;
        schedule.validate()?;
        let mut window = ReturnWindow::new(config.gamma, config.theta)?;
        if let Some(steps) = config.bootstrap_steps() {
            window = window.with_bootstrap(steps);
        }
        if config.cut_returns_at_exploration {
            window = window.cut_at_exploration();
        }
        let trim = config.target_trim().map(TargetTrim::new);
        let champion = ChampionSettings::of(&config).map(Champion::new);
        Ok(MonteCarloLearner {
            in_force: CommandInForce::new(config.control_period_s),
            window,
            q,
            config,
            schedule,
            rng: Pcg64::seed_from_u64(seed),
            seed,
            learning: true,
            last: None,
            last_random: None,
            redeciding: false,
            pending: None,
            period_began_s: None,
            trim,
            returns: 0,
            earlier_s: 0.0,
            champion,
        })
    }

    /// Continue a run that already learned for `earlier_s` seconds and handed
    /// `returns` returns to its Q-function (resuming from a checkpoint).
    pub fn continue_after(&mut self, earlier_s: f64, returns: u64) {
        self.earlier_s = earlier_s.max(0.0);
        self.returns = returns;
    }

    /// Learning time including earlier flights, at flight time `t_s`.
    pub fn learning_time_s(&self, t_s: f64) -> f64 {
        self.earlier_s + t_s
    }

    /// The flight was interrupted (the link went silent): transitions
    /// before the gap must not be joined to those after it into one return.
    pub fn interrupt(&mut self) {
        self.window.clear();
        self.last_random = None;
        self.in_force.reset();
        self.pending = None;
        self.period_began_s = None;
    }

    /// Whether the learner still explores and learns (not frozen).
    pub fn is_learning(&self) -> bool {
        self.learning
    }

    /// The Q-function.
    pub fn q(&self) -> &Q {
        &self.q
    }

    /// The Q-function, mutably (to finish background work, say).
    pub fn q_mut(&mut self) -> &mut Q {
        &mut self.q
    }

    /// The learning constants.
    pub fn config(&self) -> &LearnConfig {
        &self.config
    }

    /// The greedy action at `(d, v)` with `previous` the command in force,
    /// under the safety rule (no exploration, no learning).
    pub fn greedy_after(&self, d: f64, v: f64, previous: f64) -> f64 {
        let rule = self.config.safety();
        let s = LearnerState {
            d_m: d,
            v_mps: v,
            previous_action: previous,
        };
        enforce(d, v, self.q.greedy(&s, allowed_actions(d, v, &rule)), &rule)
    }

    /// The frozen policy as a function of `(d, v)` alone (policy maps, the
    /// policy error against the DP): for a Q-function that sees the
    /// previous command, the action it keeps choosing there, the fixed
    /// point of `a = pi(d, v, a)`, as for the DP's policy of `(d, v)`
    /// (iterated from 0 at most 8 times; a cycle ends at its last action).
    pub fn greedy(&self, d: f64, v: f64) -> f64 {
        let mut a = self.greedy_after(d, v, 0.0);
        if self.q.sees_previous_action() {
            for _ in 0..8 {
                let next = self.greedy_after(d, v, a);
                if next == a {
                    break;
                }
                a = next;
            }
        }
        a
    }

    /// Stop exploring and learning (epsilon 0, no updates): the frozen greedy policy.
    pub fn freeze(&mut self) {
        if let (Some(champion), true) = (self.champion.as_mut(), self.learning) {
            let t_s = self.last.map_or(0.0, |d| d.t_s);
            champion.at_freeze(t_s, &mut self.q);
        }
        self.learning = false;
        self.redeciding = false;
        self.pending = None;
        self.window.clear();
    }

    /// The last decision.
    pub fn last_decision(&self) -> Option<Decision> {
        self.last
    }

    /// Returns handed to the Q-function so far.
    pub fn returns(&self) -> u64 {
        self.returns
    }

    /// Choose the action at time `t_s` in state `(d, v)` from a fresh
    /// estimate, learning from the window first. The safety rule holds for
    /// random and greedy actions alike.
    pub fn step(&mut self, t_s: f64, d: f64, v: f64) -> Decision {
        self.step_at_age(t_s, d, v, 0.0)
    }

    /// [`step`](Self::step) from an estimate `reading_age_s` seconds after
    /// the last reading it fused: the safety rule then guards the worst
    /// state the blimp may be in unseen.
    pub fn step_at_age(&mut self, t_s: f64, d: f64, v: f64, reading_age_s: f64) -> Decision {
        let started = std::time::Instant::now();
        let rule = self.config.safety();
        let allowed = allowed_actions_at_age(d, v, reading_age_s, &rule);
        let epsilon = if self.learning {
            self.schedule.at(self.earlier_s + t_s)
        } else {
            0.0
        };
        let explored_out = self.schedule.explore_until_s > 0.0
            && self.earlier_s + t_s >= self.schedule.explore_until_s;
        self.redeciding = self.learning
            && explored_out
            && self.config.hold_decision_period_s < self.config.control_period_s;
        // A new control period begins (every decision while exploring).
        let period_begins = !self.redeciding
            || self
                .period_began_s
                .is_none_or(|began| t_s - began >= self.config.control_period_s - SAME_TIME_S);
        // Learning decides once per control period, so the last command is
        // the period's; frozen or re-deciding, the policy decides more often.
        let previous_action = if self.learning && !self.redeciding {
            self.in_force.last()
        } else {
            self.in_force.mean_at(t_s)
        };
        // Frozen or re-deciding, the greedy policy is asked about the
        // trimmed offset; the safety rule and the learning data keep the true one.
        let greedy_phase = !self.learning || self.redeciding;
        let asked_d = match self.trim.as_mut() {
            Some(trim) if greedy_phase => trim.update(t_s, d),
            _ => d,
        };
        let s = LearnerState {
            d_m: asked_d,
            v_mps: v,
            previous_action,
        };
        let random = self.learning && !self.redeciding && self.rng.gen::<f64>() < epsilon;
        let raw = if random {
            let draw: f64 = self.rng.gen();
            let fresh: f64 = self.rng.gen_range(allowed.0..=allowed.1);
            let a = match self.last_random {
                Some(previous)
                    if draw < self.schedule.persistence
                        && (allowed.0..=allowed.1).contains(&previous) =>
                {
                    previous
                }
                _ => fresh,
            };
            self.last_random = Some(a);
            a
        } else if self.learning && self.schedule.optimism > 0.0 {
            self.q
                .optimistic(&s, allowed, self.schedule.optimism * epsilon)
        } else {
            self.q.greedy(&s, allowed)
        };
        let action = enforce_at_age(d, v, reading_age_s, raw, &rule);
        let choose_s = started.elapsed().as_secs_f64();
        if self.learning && period_begins {
            let here = Transition {
                state: [d, v],
                action,
                previous_action,
                offset_m: d,
                t_s,
                random,
            };
            // Re-deciding, the action of the period that just ended is the
            // mean of its commands, the one of the period that begins is
            // not known yet.
            let completed = if self.redeciding {
                let ended = self.pending.take().map(|mut t| {
                    t.action = previous_action;
                    t
                });
                self.pending = Some(here);
                ended
            } else {
                self.pending = None;
                Some(here)
            };
            if let Some(ret) = completed.and_then(|t| self.window.push(t)) {
                self.q.update(&ret);
                self.returns += 1;
            }
            if let Some(champion) = self.champion.as_mut() {
                champion.observe(self.earlier_s + t_s, t_s, d, &mut self.q);
            }
            self.period_began_s = Some(t_s);
        }
        self.in_force.record(t_s, action);
        let decision = Decision {
            t_s,
            state: [d, v],
            action,
            epsilon,
            random,
            samples: self.q.samples(),
            choose_s,
        };
        self.last = Some(decision);
        decision
    }
}

impl<Q: QFunction> Controller for MonteCarloLearner<Q> {
    fn name(&self) -> String {
        "monte-carlo".into()
    }

    /// The control period while exploring; frozen, or learning on once
    /// exploring has ended, the hold's decision period.
    fn period_s(&self) -> f64 {
        if self.learning && !self.redeciding {
            self.config.control_period_s
        } else {
            self.config.hold_decision_period_s
        }
    }

    fn decide(&mut self, estimate: &StateEstimate, target_m: f64) -> Result<f64, ControllerError> {
        Ok(self
            .step_at_age(
                estimate.t_s,
                estimate.height_m - target_m,
                estimate.velocity_mps,
                estimate.reading_age_s,
            )
            .action)
    }

    fn reset(&mut self) {
        self.window.clear();
        self.rng = Pcg64::seed_from_u64(self.seed);
        self.last = None;
        self.in_force.reset();
        self.pending = None;
        self.period_began_s = None;
        self.redeciding = false;
        if let Some(trim) = self.trim.as_mut() {
            trim.reset();
        }
    }

    fn last_decision(&self) -> Option<Decision> {
        self.last
    }

    fn greedy_action(&self, d_m: f64, v_mps: f64) -> Option<f64> {
        Some(self.greedy(d_m, v_mps))
    }

    fn fitted_numbers(&self) -> Vec<(&'static str, f64)> {
        self.q.fitted_numbers()
    }

    fn events(&self) -> &[blimp_core::Event] {
        self.champion.as_ref().map_or(&[], |c| c.events())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A Q-function whose greedy action is `policy` of the state; it
    /// records the returns it is given.
    #[derive(Clone)]
    struct Scripted {
        policy: fn(&LearnerState) -> f64,
        returns: Vec<Return>,
    }

    impl Scripted {
        fn new(policy: fn(&LearnerState) -> f64) -> Scripted {
            Scripted {
                policy,
                returns: Vec::new(),
            }
        }
    }

    impl QFunction for Scripted {
        fn update(&mut self, ret: &Return) {
            self.returns.push(*ret);
        }
        fn greedy(&self, s: &LearnerState, allowed: (f64, f64)) -> f64 {
            (self.policy)(s).clamp(allowed.0, allowed.1)
        }
        fn samples(&self) -> usize {
            self.returns.len()
        }
        fn sees_previous_action(&self) -> bool {
            true
        }
    }

    /// 0.5 after a command above 0.25, 0.3 otherwise.
    fn after_previous(s: &LearnerState) -> f64 {
        if s.previous_action > 0.25 {
            0.5
        } else {
            0.3
        }
    }

    /// The late floor leaves the schedule as it was before its start time
    /// and holds epsilon at or above it from then on; where the decay is
    /// still above it, the decay decides.
    #[test]
    fn the_late_floor_holds_only_from_its_start() {
        let plain = EpsilonSchedule::default();
        let late = EpsilonSchedule {
            late_floor: 0.12,
            late_floor_from_s: 120.0,
            ..EpsilonSchedule::default()
        };
        for t_s in [0.0, 30.0, 90.0, 119.9] {
            assert_eq!(late.at(t_s), plain.at(t_s), "at {t_s} s");
        }
        // 0.05 + 0.95 exp(-100 / 50) = 0.1786: above the late floor.
        assert!((late.at(100.0) - 0.178_567).abs() < 1e-5);
        // exp(-120 / 50) leaves 0.136 at the start: the decay still decides.
        assert_eq!(late.at(120.0), plain.at(120.0));
        assert!(plain.at(200.0) < 0.12);
        assert_eq!(late.at(200.0), 0.12);
        assert_eq!(late.at(1e6), 0.12);
        assert!(EpsilonSchedule {
            late_floor: 1.5,
            ..late.clone()
        }
        .validate()
        .is_err());
        assert!(EpsilonSchedule {
            late_floor_from_s: -1.0,
            ..late
        }
        .validate()
        .is_err());
    }

    fn greedy_learner() -> MonteCarloLearner<Scripted> {
        let never_explore = EpsilonSchedule {
            start: 0.0,
            floor: 0.0,
            ..EpsilonSchedule::default()
        };
        MonteCarloLearner::new(
            Scripted::new(after_previous),
            LearnConfig::default(),
            never_explore,
            1,
        )
        .expect("valid")
    }

    #[test]
    fn every_return_carries_the_command_before_its_action() {
        let mut learner = greedy_learner();
        let actions: Vec<f64> = (0..40)
            .map(|t| learner.step(f64::from(t), 0.1, 0.0).action)
            .collect();
        // From switch-on (previous 0): 0.3, then 0.5 for ever.
        assert_eq!(&actions[..3], &[0.3, 0.5, 0.5]);
        let returns = &learner.q().returns;
        assert!(!returns.is_empty());
        for ret in returns {
            let k = ret.t_s as usize;
            assert_eq!(ret.action, actions[k]);
            let before = if k == 0 { 0.0 } else { actions[k - 1] };
            assert_eq!(ret.previous_action, before, "return at {k}");
        }
        // After a gap the motors were off: the next choice starts from 0.
        learner.interrupt();
        assert_eq!(learner.step(40.0, 0.1, 0.0).action, 0.3);
    }

    /// Frozen, the learner decides every hold decision period and sees the
    /// mean command of the last control period; learning, every control
    /// period, seeing the last command.
    #[test]
    fn the_frozen_policy_re_decides_on_the_mean_of_the_last_period() {
        let mut learner = greedy_learner();
        let config = LearnConfig::default();
        assert_eq!(learner.period_s(), config.control_period_s);
        learner.freeze();
        assert_eq!(learner.period_s(), config.hold_decision_period_s);
        assert!(config.hold_decision_period_s < config.control_period_s);
        // Decisions every 0.1 s (5 per 0.5 s period). From switch-on the
        // mean climbs from 0 as the 0.3s fill the period: it passes 0.25
        // only once all five are 0.3 (0.3 * 5/5 = 0.3; 4/5 gives 0.24).
        let actions: Vec<f64> = (0..8)
            .map(|k| learner.step(f64::from(k) * 0.1, 0.1, 0.0).action)
            .collect();
        assert_eq!(actions, [0.3, 0.3, 0.3, 0.3, 0.3, 0.5, 0.5, 0.5]);
        // The frozen learner learns nothing.
        assert!(learner.q().returns.is_empty());
        // A new flight starts from the motors off again.
        Controller::reset(&mut learner);
        assert_eq!(learner.step(0.0, 0.1, 0.0).action, 0.3);
    }

    /// Once exploring has ended for good, the learner learning on decides
    /// every hold decision period and learns one transition per control
    /// period, its action the mean command of that period and its previous
    /// command the mean of the one before.
    #[test]
    fn learning_on_after_exploring_re_decides_and_learns_per_period() {
        let config = LearnConfig::default();
        let (period, fast) = (config.control_period_s, config.hold_decision_period_s);
        let schedule = EpsilonSchedule {
            start: 0.0,
            floor: 0.0,
            explore_until_s: 1.0,
            ..EpsilonSchedule::default()
        };
        // Without the trim, so the asked-about offset is the true one.
        let untrimmed = LearnConfig {
            target_trim_time_s: 0.0,
            ..config
        };
        let mut learner = MonteCarloLearner::new(Scripted::new(|s| s.d_m), untrimmed, schedule, 1)
            .expect("valid");
        let offset = |k: u32| 0.3 * (f64::from(k) * 0.7).sin();
        // Exploring time (epsilon 0 here): a decision per control period.
        learner.step(0.0, offset(0), 0.0);
        assert_eq!(learner.period_s(), period);
        learner.step(0.5, offset(1), 0.0);
        assert_eq!(learner.period_s(), period);
        // From 1 s on: every 0.1 s, for 12 s.
        let per_period = (period / fast).round() as u32;
        let mut commands = vec![offset(0), offset(1)];
        for k in 0..120 {
            let t = 1.0 + f64::from(k) * fast;
            let decision = learner.step(t, offset(k + 2), 0.0);
            assert_eq!(decision.action, offset(k + 2));
            assert!(!decision.random);
            assert_eq!(learner.period_s(), fast);
            commands.push(decision.action);
        }
        let returns = &learner.q().returns;
        assert!(returns.len() > 10, "{} returns", returns.len());
        let mean = |from: usize| {
            commands[from..from + per_period as usize]
                .iter()
                .sum::<f64>()
                / f64::from(per_period)
        };
        for ret in returns.iter().filter(|r| r.t_s >= 1.0) {
            // Periods begin at 1.0, 1.5, ...: commands 2.., 7.., ...
            let index = ((ret.t_s - 1.0) / period).round() as usize;
            assert!((ret.t_s - (1.0 + index as f64 * period)).abs() < 1e-9);
            let first = 2 + index * per_period as usize;
            assert!((ret.action - mean(first)).abs() < 1e-12, "at {} s", ret.t_s);
            let before = if index == 0 {
                commands[1]
            } else {
                mean(first - per_period as usize)
            };
            assert!(
                (ret.previous_action - before).abs() < 1e-12,
                "at {} s",
                ret.t_s
            );
        }
        // The two exploring-time transitions were learned as they were.
        assert_eq!(returns[0].t_s, 0.0);
        assert_eq!(returns[0].action, offset(0));
        assert_eq!(returns[1].action, offset(1));
    }

    /// Frozen, the policy is asked about the offset less the trim it has
    /// integrated; learning while exploring, about the true offset; the
    /// safety rule always sees the true one.
    #[test]
    fn the_trim_moves_only_the_greedy_policys_target() {
        let config = LearnConfig {
            target_trim_time_s: 5.0,
            ..LearnConfig::default()
        };
        let fast = config.hold_decision_period_s;
        let schedule = EpsilonSchedule {
            start: 0.0,
            floor: 0.0,
            ..EpsilonSchedule::default()
        };
        let mut learner =
            MonteCarloLearner::new(Scripted::new(|s| s.d_m), config, schedule, 1).expect("valid");
        // Learning and still in the exploring schedule: no trim.
        for k in 0..20 {
            let t = f64::from(k) * 0.5;
            assert_eq!(learner.step(t, -0.02, 0.0).action, -0.02);
        }
        learner.freeze();
        Controller::reset(&mut learner);
        // 2 cm low for 5 s (one time constant): the trim rises by 2 cm, so
        // the policy is asked about 4 cm low.
        let mut last = 0.0;
        for k in 0..=50 {
            last = learner.step(f64::from(k) * fast, -0.02, 0.0).action;
        }
        assert!((last - (-0.04)).abs() < 1e-9, "{last}");
        // Far below, the safety rule acts on the true offset: up, whatever
        // the trimmed policy would say.
        assert!(learner.step(5.1, -2.0, 0.0).action > 0.0);
        // A new flight starts untrimmed.
        Controller::reset(&mut learner);
        assert_eq!(learner.step(0.0, -0.02, 0.0).action, -0.02);
    }

    #[test]
    fn the_policy_of_d_and_v_is_the_action_the_learner_keeps_choosing() {
        let learner = greedy_learner();
        assert_eq!(learner.greedy_after(0.1, 0.0, 0.0), 0.3);
        assert_eq!(learner.greedy_after(0.1, 0.0, 0.4), 0.5);
        // 0 -> 0.3 -> 0.5 -> 0.5.
        assert_eq!(learner.greedy(0.1, 0.0), 0.5);
        // The safety rule still applies: far below, up at least.
        assert!(learner.greedy(-2.0, 0.0) > 0.0);
    }
}
