//! One online learning flight from switch-on on the simulator, shared by
//! `blimp learn`, the experiments and the Python package: the Monte Carlo
//! learner flies the simulator through the flight loop while observers record
//! its decisions, its policy error at checkpoints and (optionally) every tick.

use std::sync::atomic::AtomicBool;
use std::sync::Arc;

use blimp_core::{Env as _, GroundTruth};
use blimp_estimate::KalmanFilter;
use blimp_flight::interrupt::Interruptible;
use blimp_flight::{fly, Fanout, FlightObserver, FlightPlan};
use blimp_learn::mc::{Decision, MonteCarloLearner, QFunction};
use blimp_sim::SimEnv;

use crate::config::Config;
use crate::observers::{CurvePoint, DecisionLog, LearningCurve, TruthLog};
use crate::SessionError;

/// What one learning flight left behind.
pub struct OnlineRun<Q> {
    /// The learner, still learning (freeze it to fly the greedy policy).
    pub learner: MonteCarloLearner<Q>,
    /// Every decision.
    pub decisions: Vec<Decision>,
    /// Policy error at each checkpoint, the last at the end of the flight.
    pub curve: Vec<CurvePoint>,
    /// The greedy actions on [`blimp_baseline::policy_error_grid`] at each
    /// point of `curve` (weigh them with
    /// [`blimp_baseline::visits_on_grid`] of `decisions`' states).
    pub policies: Vec<Vec<f64>>,
    /// Every tick, if asked for.
    pub truth: Option<TruthLog>,
    /// Floor or ceiling contacts after lift-off.
    pub collisions: u32,
    /// Seconds learned: the schedule's, or fewer if it was stopped.
    pub learned_s: f64,
    /// Whether it was stopped before the schedule's end.
    pub interrupted: bool,
}

/// What one learning flight is asked to do.
#[derive(Debug, Clone, Copy)]
pub struct Schedule<'a> {
    /// Seconds of learning.
    pub seconds: f64,
    /// Seed of the simulator's disturbances.
    pub seed: u64,
    /// Times at which to record the policy error, seconds.
    pub checkpoints: &'a [f64],
    /// Keep every tick (for traces and altitude plots).
    pub keep_truth: bool,
}

/// Learn online for `schedule.seconds` from switch-on on the simulator.
/// The policy error against `reference` (see
/// [`blimp_baseline::dp_reference`]) is recorded at the first decision at or
/// after each checkpoint below `seconds`, and once more at the end, after
/// background work has settled. `watchers` (a progress bar, a live view)
/// observe the flight beside the recorders.
pub fn learn_online<Q: QFunction>(
    config: &Config,
    learner: MonteCarloLearner<Q>,
    reference: &[f64],
    schedule: Schedule,
    watchers: &mut [&mut dyn FlightObserver],
) -> Result<OnlineRun<Q>, SessionError> {
    let never = Arc::new(AtomicBool::new(false));
    learn_online_until(config, learner, reference, schedule, watchers, never)
}

/// [`learn_online`], ended early once `stop` is set (Ctrl-C): the run then
/// holds what was learned until then, its `seconds` the time learned.
pub fn learn_online_until<Q: QFunction>(
    config: &Config,
    learner: MonteCarloLearner<Q>,
    reference: &[f64],
    schedule: Schedule,
    watchers: &mut [&mut dyn FlightObserver],
    stop: Arc<AtomicBool>,
) -> Result<OnlineRun<Q>, SessionError> {
    learn_online_visited(config, learner, reference, schedule, watchers, stop, None)
}

/// What looks at the learner at given moments of a learning flight (a
/// frozen copy flown at each of them, say): `visit(t_s, learner)` runs
/// after the first decision at or after each of `times_s`, so it sees the
/// learner a learning flight of `t_s` seconds ends with (that flight's
/// last decision is at its end).
pub struct Visits<'a, Q> {
    /// When, seconds of learning, ascending.
    pub times_s: &'a [f64],
    /// What to do then; an error ends the flight with it.
    pub visit: &'a mut Visit<'a, Q>,
}

/// What a [`Visits`] does at each of its moments: `visit(t_s, learner)`.
pub type Visit<'a, Q> = dyn FnMut(f64, &MonteCarloLearner<Q>) -> Result<(), SessionError> + 'a;

/// The learner as the flight loop drives it, visited at the moments of a
/// [`Visits`] on the way.
struct Visited<'a, 'v, Q> {
    learner: &'a mut MonteCarloLearner<Q>,
    visits: Option<Visits<'v, Q>>,
    next: usize,
    failure: Option<SessionError>,
}

impl<Q: QFunction> blimp_core::Controller for Visited<'_, '_, Q> {
    fn name(&self) -> String {
        self.learner.name()
    }

    fn period_s(&self) -> f64 {
        self.learner.period_s()
    }

    fn decide(
        &mut self,
        estimate: &blimp_core::StateEstimate,
        target_m: f64,
    ) -> Result<f64, blimp_core::ControllerError> {
        let command = self.learner.decide(estimate, target_m)?;
        if let Some(visits) = self.visits.as_mut() {
            while visits
                .times_s
                .get(self.next)
                .is_some_and(|t| estimate.t_s >= *t)
            {
                let t_s = visits.times_s[self.next];
                self.next += 1;
                if let Err(e) = (visits.visit)(t_s, self.learner) {
                    self.failure = Some(e);
                    return Err(blimp_core::ControllerError::Failed {
                        name: self.learner.name(),
                        reason: format!("what looked at the learner after {t_s} s failed"),
                    });
                }
            }
        }
        Ok(command)
    }

    fn reset(&mut self) {
        self.learner.reset();
    }

    fn last_decision(&self) -> Option<Decision> {
        self.learner.last_decision()
    }

    fn greedy_action(&self, d_m: f64, v_mps: f64) -> Option<f64> {
        self.learner.greedy_action(d_m, v_mps)
    }

    fn fitted_numbers(&self) -> Vec<(&'static str, f64)> {
        self.learner.fitted_numbers()
    }

    fn events(&self) -> &[blimp_core::Event] {
        self.learner.events()
    }

    fn observe_env_health(&mut self, health: &blimp_core::EnvHealth) {
        self.learner.observe_env_health(health);
    }
}

/// [`learn_online_until`] with the learner looked at on the way by `visits`.
pub fn learn_online_visited<Q: QFunction>(
    config: &Config,
    mut learner: MonteCarloLearner<Q>,
    reference: &[f64],
    schedule: Schedule,
    watchers: &mut [&mut dyn FlightObserver],
    stop: Arc<AtomicBool>,
    visits: Option<Visits<'_, Q>>,
) -> Result<OnlineRun<Q>, SessionError> {
    let Schedule {
        seconds,
        seed,
        checkpoints,
        keep_truth,
    } = schedule;
    let marks: Vec<f64> = checkpoints
        .iter()
        .copied()
        .filter(|c| *c < seconds)
        .collect();
    let mut curve = LearningCurve::new(reference, &marks);
    let mut decisions = DecisionLog::default();
    let mut truth = TruthLog::default();
    let mut env = Interruptible::new(SimEnv::new(config.sim.clone())?, stop);
    let mut filter = KalmanFilter::new(config.filter.clone())?;
    let plan = FlightPlan {
        seconds,
        seed,
        target_m: config.flight.target_m,
    };
    let mut watchers = Fanout(watchers);
    let mut observers: Vec<&mut dyn FlightObserver> = vec![&mut decisions, &mut curve];
    if keep_truth {
        observers.push(&mut truth);
    }
    observers.push(&mut watchers);
    let mut visited = Visited {
        learner: &mut learner,
        visits,
        next: 0,
        failure: None,
    };
    let flown = fly(&mut env, &mut filter, &mut visited, &plan, &mut observers);
    if let Some(failure) = visited.failure {
        return Err(failure);
    }
    let flown = flown?;
    learner.q_mut().settle();
    let interrupted = env.stopped();
    // An interrupted run ends where it stopped.
    let learned_s = if interrupted {
        // Ticks over the rate: 10801 / 10 is 1080.1, where 10801 x 0.1 is not.
        flown.ticks as f64 / env.spec().tick_s.recip()
    } else {
        seconds
    };
    curve.record(learned_s, learner.q().samples(), |d, v| {
        learner.greedy(d, v)
    });
    Ok(OnlineRun {
        collisions: env.true_state().map_or(0, |t| t.collisions),
        learner,
        decisions: decisions.decisions,
        curve: curve.points,
        policies: curve.policies,
        truth: keep_truth.then_some(truth),
        learned_s,
        interrupted,
    })
}
