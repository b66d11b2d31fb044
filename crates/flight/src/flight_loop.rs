//! The flight loop and the observer contract.

use blimp_core::{
    Controller, ControllerError, Decision, Env, EnvError, EnvHealth, EnvSpec, GroundTruth,
    MotorCommand, RangeReading, StateEstimate, TrueState,
};
use blimp_estimate::{KalmanFilter, ReadingOutcome};

/// The longest flight the loop flies, seconds: 1e7 s (116 days), ten times
/// the paper's longest run (1,000,000 steps of 1 s, Sec. VI-A). It keeps a
/// mistyped duration from running for ever and every tick count finite.
pub const LONGEST_FLIGHT_S: f64 = 1e7;

/// What to fly: for how long, with which seed, to which altitude.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightPlan {
    /// Flight duration, seconds (the time limit: the flight is truncated there).
    pub seconds: f64,
    /// Seed of every random stream of the environment.
    pub seed: u64,
    /// Target altitude `h*`, metres above the floor.
    pub target_m: f64,
}

/// Everything that happened in one tick, handed to every observer.
#[derive(Debug, Clone, PartialEq)]
pub struct TickRecord {
    /// Index of the tick, from 1.
    pub tick: u64,
    /// Time at the end of the tick, seconds since reset.
    pub t_s: f64,
    /// The true state at the end of the tick, if the environment knows it.
    pub truth: Option<TrueState>,
    /// Every reading of the tick, oldest first, with what the filter did
    /// with it (a link may deliver several in one tick, or none).
    pub readings: Vec<(RangeReading, ReadingOutcome)>,
    /// The filter's estimate after the tick's readings.
    pub estimate: StateEstimate,
    /// The command that was applied during the tick.
    pub command: f64,
    /// Target altitude, metres.
    pub target_m: f64,
    /// The environment's health at the end of the tick, if it reports one.
    pub health: Option<EnvHealth>,
}

impl TickRecord {
    /// The last reading that arrived in the tick, if any did.
    pub fn reading(&self) -> Option<RangeReading> {
        self.readings.last().map(|(r, _)| *r)
    }

    /// What the filter did with that reading.
    pub fn reading_outcome(&self) -> Option<ReadingOutcome> {
        self.readings.last().map(|(_, o)| *o)
    }
}

/// One decision of the controller, handed to every observer right after it
/// was taken: what the controller reported, and a read-only view of the
/// controller itself (its greedy policy, its fitted numbers, its events), so
/// learning curves and live views observe the loop instead of wrapping the
/// controller.
pub struct DecisionEvent<'a> {
    /// Ticks flown before the decision (0 for the decision at reset).
    pub tick: u64,
    /// The estimate the decision was taken on.
    pub estimate: &'a StateEstimate,
    /// Target altitude, metres.
    pub target_m: f64,
    /// The command that will be held, after clamping.
    pub command: f64,
    /// Whether the controller's wish was outside `[-0.8, 0.8]` and clamped.
    pub clamped: bool,
    /// What the controller reported about the decision, if anything.
    pub decision: Option<Decision>,
    /// The environment's health, if it reports one.
    pub health: Option<&'a EnvHealth>,
    /// The controller, read-only.
    pub controller: &'a dyn Controller,
}

/// An observer that failed (for example a trace file that cannot be written).
#[derive(Debug, thiserror::Error)]
#[error("observer {observer} failed")]
pub struct ObserverError {
    /// Which observer.
    pub observer: &'static str,
    /// What went wrong.
    #[source]
    pub source: Box<dyn std::error::Error + Send + Sync>,
}

impl ObserverError {
    /// `observer` failed because of `source` (any error, or a message).
    pub fn new(
        observer: &'static str,
        source: impl Into<Box<dyn std::error::Error + Send + Sync>>,
    ) -> ObserverError {
        ObserverError {
            observer,
            source: source.into(),
        }
    }
}

/// Something that watches the flight: a trace writer, statistics, a progress bar.
pub trait FlightObserver {
    /// Called after every tick.
    fn observe(&mut self, record: &TickRecord) -> Result<(), ObserverError>;

    /// Called after every decision (including the first, at reset), before
    /// the next tick. Observers of ticks only need not override it.
    fn decided(&mut self, _event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        Ok(())
    }

    /// Called once when the flight ends.
    fn finish(&mut self) -> Result<(), ObserverError> {
        Ok(())
    }
}

/// A caller's observers as one observer, in order: how a function that
/// records a flight itself adds its caller's observers to its own list.
pub struct Fanout<'a, 'b>(pub &'a mut [&'b mut dyn FlightObserver]);

impl FlightObserver for Fanout<'_, '_> {
    fn observe(&mut self, record: &TickRecord) -> Result<(), ObserverError> {
        self.0.iter_mut().try_for_each(|o| o.observe(record))
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        self.0.iter_mut().try_for_each(|o| o.decided(event))
    }

    fn finish(&mut self) -> Result<(), ObserverError> {
        self.0.iter_mut().try_for_each(|o| o.finish())
    }
}

/// Why a flight stopped before its time limit with an error.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum FlightError {
    /// The environment failed.
    #[error(transparent)]
    Env(#[from] EnvError),
    /// The controller failed.
    #[error(transparent)]
    Controller(#[from] ControllerError),
    /// An observer failed.
    #[error(transparent)]
    Observer(#[from] ObserverError),
    /// The plan cannot be flown.
    #[error("invalid flight plan: {0}")]
    Plan(String),
}

/// How a flight ended.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FlightOutcome {
    /// Ticks flown.
    pub ticks: u64,
    /// Decisions the controller made.
    pub decisions: u64,
    /// Commands that were outside `[-0.8, 0.8]` and were clamped.
    pub clamped_commands: u64,
    /// The environment reported a terminal state.
    pub terminated: bool,
}

/// A period in whole ticks of `tick_s`, rounded, at least one; `None` for a
/// period that is not a finite number of seconds above 0. How the flight
/// loop spaces a controller's decisions, and any stepper that must match it.
pub fn ticks_in(period_s: f64, tick_s: f64) -> Option<u64> {
    (period_s.is_finite() && period_s > 0.0).then(|| ((period_s / tick_s).round() as u64).max(1))
}

/// Whether `period_s` is exactly a whole number of ticks (to a millionth of
/// the count: decimal periods are not exact in binary, 0.3 / 0.1 is
/// 2.9999999999999996), so that [`ticks_in`] does not round it: the
/// configuration's check of the learner's periods and Python's stepper
/// refuse the rest.
pub fn is_whole_ticks(period_s: f64, tick_s: f64) -> bool {
    ticks_in(period_s, tick_s).is_some_and(|n| {
        let ticks = period_s / tick_s;
        (ticks - n as f64).abs() <= 1e-6 * ticks
    })
}

/// Fly `controller` on `env` for `plan.seconds`, filtering readings with `filter`.
///
/// The controller decides at reset and then every `controller.period_s()`
/// (rounded to whole ticks, at least one; read again after every decision,
/// so a learner may decide more often once it stops exploring); its command
/// is clamped into range (and counted) and held until the next decision.
pub fn fly<E: Env + GroundTruth>(
    env: &mut E,
    filter: &mut KalmanFilter,
    controller: &mut dyn Controller,
    plan: &FlightPlan,
    observers: &mut [&mut dyn FlightObserver],
) -> Result<FlightOutcome, FlightError> {
    let spec = env.spec();
    if !(0.0..=LONGEST_FLIGHT_S).contains(&plan.seconds) {
        return Err(FlightError::Plan(format!(
            "seconds = {} must be in [0, {LONGEST_FLIGHT_S}]",
            plan.seconds
        )));
    }
    let ticks_per_decision = |controller: &dyn Controller| {
        let period_s = controller.period_s();
        ticks_in(period_s, spec.tick_s).ok_or_else(|| {
            FlightError::Plan(format!(
                "controller {} has period {period_s} s; it must be > 0",
                controller.name()
            ))
        })
    };
    ticks_per_decision(controller)?;
    let total_ticks = (plan.seconds / spec.tick_s).round() as u64;

    controller.reset();
    let (mut ticker, first) = Ticker::start(env, filter, plan.seed)?;
    let mut outcome = FlightOutcome {
        ticks: 0,
        decisions: 0,
        clamped_commands: 0,
        terminated: false,
    };
    let mut command = decide(
        controller,
        &first,
        env.health().as_ref(),
        0,
        plan,
        &mut outcome,
        observers,
    )?;
    let mut next_decision = ticks_per_decision(controller)?;
    for tick in 1..=total_ticks {
        let step = ticker.tick(env, filter, command, plan.target_m)?;
        let record = &step.record;
        for observer in observers.iter_mut() {
            observer.observe(record)?;
        }
        outcome.ticks = tick;
        if step.terminated || step.truncated {
            outcome.terminated = step.terminated;
            break;
        }
        if tick >= next_decision {
            command = decide(
                controller,
                &record.estimate,
                record.health.as_ref(),
                tick,
                plan,
                &mut outcome,
                observers,
            )?;
            next_decision = tick + ticks_per_decision(controller)?;
        }
    }
    for observer in observers.iter_mut() {
        observer.finish()?;
    }
    Ok(outcome)
}

/// One tick flown by a [`Ticker`].
#[derive(Debug, Clone, PartialEq)]
pub struct TickStep {
    /// What happened in it.
    pub record: TickRecord,
    /// The environment reached a terminal state.
    pub terminated: bool,
    /// The environment cut the flight off.
    pub truncated: bool,
}

/// The loop's work of one tick apart from any controller: the command to
/// the environment, its readings through the filter, the estimate moved on
/// to the tick's end. [`fly`] drives it with a controller; a caller that
/// decides elsewhere (the Python package's Gymnasium environment) drives it
/// tick by tick, and flies exactly what `fly` would for the same commands.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Ticker {
    spec: EnvSpec,
    tick: u64,
}

impl Ticker {
    /// Reset `env` on `seed` and `filter` with it (bounded to the hall),
    /// fuse the first readings; the estimate to take the first decision on.
    pub fn start<E: Env + ?Sized>(
        env: &mut E,
        filter: &mut KalmanFilter,
        seed: u64,
    ) -> Result<(Ticker, StateEstimate), FlightError> {
        let spec = env.spec();
        filter.reset();
        // Readings no sensor in this hall can give never reach the estimate.
        filter.set_plausible_range(spec.floor_m, spec.max_height_m);
        let first = env.reset(seed)?;
        for reading in &first.readings {
            filter.process(reading);
        }
        Ok((Ticker { spec, tick: 0 }, filter.estimate()))
    }

    /// Hold `command` for one tick.
    pub fn tick<E: Env + GroundTruth + ?Sized>(
        &mut self,
        env: &mut E,
        filter: &mut KalmanFilter,
        command: MotorCommand,
        target_m: f64,
    ) -> Result<TickStep, FlightError> {
        let step = env.step(command)?;
        let readings: Vec<(RangeReading, ReadingOutcome)> = step
            .observation
            .readings
            .iter()
            .map(|reading| (*reading, filter.process(reading)))
            .collect();
        self.tick += 1;
        let t_s = self.tick as f64 * self.spec.tick_s;
        // A tick in which nothing arrived (a lossy link) still moves the estimate on.
        filter.predict_to(t_s);
        Ok(TickStep {
            record: TickRecord {
                tick: self.tick,
                t_s,
                truth: env.true_state(),
                readings,
                estimate: filter.estimate(),
                command: command.value(),
                target_m,
                health: env.health(),
            },
            terminated: step.terminated,
            truncated: step.truncated,
        })
    }

    /// Ticks flown since the start.
    pub fn ticks(&self) -> u64 {
        self.tick
    }

    /// The environment's static facts.
    pub fn spec(&self) -> EnvSpec {
        self.spec
    }
}

/// One decision: the env's health (as read for the tick just flown) to the
/// controller, its wish clamped and counted, then the decision to every
/// observer.
fn decide(
    controller: &mut dyn Controller,
    estimate: &StateEstimate,
    health: Option<&EnvHealth>,
    tick: u64,
    plan: &FlightPlan,
    outcome: &mut FlightOutcome,
    observers: &mut [&mut dyn FlightObserver],
) -> Result<MotorCommand, FlightError> {
    if let Some(h) = health {
        controller.observe_env_health(h);
    }
    let wish = controller.decide(estimate, plan.target_m)?;
    let (command, clamped) = MotorCommand::clamped(wish);
    outcome.decisions += 1;
    outcome.clamped_commands += u64::from(clamped);
    let event = DecisionEvent {
        tick,
        estimate,
        target_m: plan.target_m,
        command: command.value(),
        clamped,
        decision: controller.last_decision(),
        health,
        controller: &*controller,
    };
    for observer in observers.iter_mut() {
        observer.decided(&event)?;
    }
    Ok(command)
}

#[cfg(test)]
mod tests {
    use super::{is_whole_ticks, ticks_in};

    /// Periods round to whole ticks, never fewer than one; a period that is
    /// not a positive number of seconds has none.
    #[test]
    fn a_period_is_a_whole_number_of_ticks() {
        assert_eq!(ticks_in(0.5, 0.1), Some(5));
        assert_eq!(ticks_in(0.1, 0.1), Some(1));
        assert_eq!(ticks_in(0.26, 0.1), Some(3));
        assert_eq!(ticks_in(0.01, 0.1), Some(1));
        for bad in [0.0, -0.5, f64::NAN, f64::INFINITY] {
            assert_eq!(ticks_in(bad, 0.1), None, "{bad}");
        }
    }

    /// Only periods the rounding leaves as they are count as whole, decimal
    /// ones included (0.3 / 0.1 is not 3 in binary).
    #[test]
    fn whole_ticks_are_the_periods_ticks_in_does_not_round() {
        for whole in [0.1, 0.3, 0.5, 0.7, 1.0, 2.9, 1e3] {
            assert!(is_whole_ticks(whole, 0.1), "{whole}");
        }
        assert!(is_whole_ticks(0.05, 0.05) && is_whole_ticks(0.25, 0.05));
        for rounded in [0.05, 0.25, 0.26, 0.1001, 0.0, -0.5, f64::NAN] {
            assert!(!is_whole_ticks(rounded, 0.1), "{rounded}");
        }
    }
}
