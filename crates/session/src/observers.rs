//! What a learning flight records, as observers of the flight loop, and
//! what it tells a MAVLink ground station.

use blimp_baseline::{grid_actions, policy_error_of_actions};
use blimp_core::Decision;
use blimp_flight::{DecisionEvent, FlightObserver, ObserverError, TickRecord};
use blimp_link::mav::{GroundStation, Severity};

/// One point of a learning curve.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CurvePoint {
    /// Time, seconds.
    pub t_s: f64,
    /// Policy error vs DP (sum of squared action differences over the grid).
    pub policy_error: f64,
    /// Samples (or visited cells) in the Q-function.
    pub samples: usize,
}

/// Keeps every decision a controller reports.
#[derive(Debug, Clone, Default)]
pub struct DecisionLog {
    /// The decisions, oldest first.
    pub decisions: Vec<Decision>,
}

impl FlightObserver for DecisionLog {
    fn observe(&mut self, _record: &TickRecord) -> Result<(), ObserverError> {
        Ok(())
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        self.decisions.extend(event.decision);
        Ok(())
    }
}

/// Keeps the record of every tick (for traces and altitude plots).
#[derive(Debug, Clone, Default)]
pub struct TruthLog {
    /// Every tick of the flight.
    pub ticks: Vec<TickRecord>,
}

impl TruthLog {
    /// True height over time (NaN where the environment does not know it).
    pub fn heights(&self) -> (Vec<f64>, Vec<f64>) {
        let t = self.ticks.iter().map(|t| t.t_s).collect();
        let h = self
            .ticks
            .iter()
            .map(|t| t.truth.map_or(f64::NAN, |x| x.height_m))
            .collect();
        (t, h)
    }

    /// RMS of the estimated height's error from `target_m` over the ticks
    /// after `after_s` with an initialised estimate, metres; `None` if no
    /// tick is (hardware has no true height: this is what a flight over a
    /// link is scored by).
    pub fn estimated_rms_after(&self, after_s: f64, target_m: f64) -> Option<f64> {
        let squares: Vec<f64> = self
            .ticks
            .iter()
            .filter(|t| t.t_s > after_s && t.estimate.initialised)
            .map(|t| (t.estimate.height_m - target_m).powi(2))
            .collect();
        (!squares.is_empty()).then(|| (squares.iter().sum::<f64>() / squares.len() as f64).sqrt())
    }

    /// The command applied over time.
    pub fn commands(&self) -> (Vec<f64>, Vec<f64>) {
        let t = self.ticks.iter().map(|t| t.t_s).collect();
        let c = self.ticks.iter().map(|t| t.command).collect();
        (t, c)
    }
}

impl FlightObserver for TruthLog {
    fn observe(&mut self, record: &TickRecord) -> Result<(), ObserverError> {
        self.ticks.push(record.clone());
        Ok(())
    }
}

/// The policy error of the controller's greedy policy against the DP's
/// actions on the policy-error grid, at the first decision at or after each
/// checkpoint, and the greedy actions it was measured on (to weigh by the
/// states the flight visits, once it is over).
#[derive(Debug, Clone)]
pub struct LearningCurve<'a> {
    reference: &'a [f64],
    checkpoints: std::iter::Peekable<std::vec::IntoIter<f64>>,
    /// The points so far.
    pub points: Vec<CurvePoint>,
    /// The greedy actions on [`blimp_baseline::policy_error_grid`] at each
    /// of `points`.
    pub policies: Vec<Vec<f64>>,
}

impl<'a> LearningCurve<'a> {
    /// A curve against `reference` (see [`blimp_baseline::dp_reference`]) at
    /// `checkpoints` (seconds, any order).
    pub fn new(reference: &'a [f64], checkpoints: &[f64]) -> LearningCurve<'a> {
        let mut marks = checkpoints.to_vec();
        marks.sort_by(f64::total_cmp);
        LearningCurve {
            reference,
            checkpoints: marks.into_iter().peekable(),
            points: Vec::new(),
            policies: Vec::new(),
        }
    }

    /// Record the point of `greedy` at `t_s` with `samples` samples.
    pub fn record(&mut self, t_s: f64, samples: usize, greedy: impl FnMut(f64, f64) -> f64) {
        let actions = grid_actions(greedy);
        self.points.push(CurvePoint {
            t_s,
            policy_error: policy_error_of_actions(self.reference, &actions),
            samples,
        });
        self.policies.push(actions);
    }
}

impl FlightObserver for LearningCurve<'_> {
    fn observe(&mut self, _record: &TickRecord) -> Result<(), ObserverError> {
        Ok(())
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        let t_s = event.estimate.t_s;
        while self.checkpoints.next_if(|c| t_s + 1e-9 >= *c).is_some() {
            let controller = event.controller;
            let samples = event.decision.map_or(0, |d| d.samples);
            self.record(t_s, samples, |d, v| {
                controller.greedy_action(d, v).unwrap_or(f64::NAN)
            });
        }
        Ok(())
    }
}

/// What the learner is doing, for a MAVLink ground station (MAVProxy shows
/// NAMED_VALUE_FLOAT and STATUSTEXT): at every decision the exploration
/// rate, samples, distance to the target and action; each of the
/// controller's events (link lost and back, checkpoints, learning done) as a
/// text, a warning when it says the link is lost or a failsafe is on.
#[derive(Debug, Clone)]
pub struct GroundStationReports {
    ground: GroundStation,
    sent_events: usize,
}

impl GroundStationReports {
    /// Reports queued on `ground` (the link sends them at its next tick).
    pub fn new(ground: GroundStation) -> GroundStationReports {
        GroundStationReports {
            ground,
            sent_events: 0,
        }
    }

    /// A text of this flight's own (a resume, say).
    pub fn text(&self, severity: Severity, text: impl Into<String>) {
        self.ground.text(severity, text);
    }
}

impl FlightObserver for GroundStationReports {
    fn observe(&mut self, _record: &TickRecord) -> Result<(), ObserverError> {
        Ok(())
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        if let Some(decision) = &event.decision {
            self.ground.value("epsilon", decision.epsilon);
            self.ground.value("samples", decision.samples as f64);
            self.ground.value("d", decision.state[0]);
            self.ground.value("action", decision.action);
        }
        let events = event.controller.events();
        for e in events.get(self.sent_events..).unwrap_or_default() {
            let severity = match e.severity() {
                blimp_core::Severity::Warning => Severity::Warning,
                blimp_core::Severity::Notice => Severity::Notice,
            };
            self.ground.text(severity, format!("blimp-rl: {}", e.kind));
        }
        self.sent_events = events.len();
        Ok(())
    }
}
