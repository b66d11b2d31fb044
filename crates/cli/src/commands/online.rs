//! One online learning flight from switch-on, shared by `blimp learn` and
//! `blimp experiment`: the Monte Carlo learner flies the simulator through
//! the flight loop while this records its decisions, its policy error
//! against the DP at checkpoints, and (optionally) every tick's true state.

use blimp_core::{Controller, ControllerError, GroundTruth, StateEstimate};
use blimp_estimate::KalmanFilter;
use blimp_flight::config::Config;
use blimp_flight::{fly, FlightObserver, FlightPlan, ObserverError, TickRecord};
use blimp_baseline::policy_error_against;
use blimp_learn::mc::{Decision, MonteCarloLearner, QFunction};
use blimp_sim::SimEnv;
use indicatif::ProgressBar;

/// How a run reports progress.
pub enum Progress {
    /// None.
    Silent,
    /// Its own bar: simulated time, epsilon, samples, |d|, rolling RMS.
    Detailed(ProgressBar),
    /// A bar shared by many runs, advanced by simulated seconds.
    Shared(ProgressBar),
    /// The live terminal view (`--tui`).
    Live(Box<std::sync::Mutex<crate::live::LiveView>>),
}

/// One point of a learning curve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CurvePoint {
    /// Time, seconds.
    pub t_s: f64,
    /// Policy error vs DP (sum of squared action differences over the grid).
    pub policy_error: f64,
    /// Samples (or visited cells) in the Q-function.
    pub samples: usize,
}

/// Keeps the true state of every tick (for traces and altitude plots).
#[derive(Default)]
pub struct TruthLog {
    /// Every tick of the flight.
    pub ticks: Vec<TickRecord>,
}

impl TruthLog {
    /// True height over time (NaN where the environment does not know it).
    pub fn height_series(&self, label: &str) -> blimp_plot::Series {
        blimp_plot::Series {
            label: label.into(),
            t_s: self.ticks.iter().map(|t| t.t_s).collect(),
            values: self
                .ticks
                .iter()
                .map(|t| t.truth.map_or(f64::NAN, |x| x.height_m))
                .collect(),
        }
    }

    /// The command applied over time.
    pub fn command_series(&self, label: &str) -> blimp_plot::Series {
        blimp_plot::Series {
            label: label.into(),
            t_s: self.ticks.iter().map(|t| t.t_s).collect(),
            values: self.ticks.iter().map(|t| t.command).collect(),
        }
    }
}

impl FlightObserver for TruthLog {
    fn observe(&mut self, record: &TickRecord) -> Result<(), ObserverError> {
        self.ticks.push(record.clone());
        Ok(())
    }
}

/// What one learning flight left behind.
pub struct OnlineRun<Q> {
    /// The learner, still learning (freeze it to fly the greedy policy).
    pub learner: MonteCarloLearner<Q>,
    /// Every decision.
    pub decisions: Vec<Decision>,
    /// Policy error at each checkpoint, the last at the end of the flight.
    pub curve: Vec<CurvePoint>,
    /// Every tick, if asked for.
    pub truth: Option<TruthLog>,
    /// Floor or ceiling contacts after lift-off.
    pub collisions: u32,
}

/// The learner as the flight loop sees it, plus what is measured around it.
struct Instrumented<'a, Q> {
    learner: MonteCarloLearner<Q>,
    reference: &'a [f64],
    decisions: Vec<Decision>,
    curve: Vec<CurvePoint>,
    checkpoints: std::iter::Peekable<std::vec::IntoIter<f64>>,
    progress: &'a Progress,
    recent_sq: std::collections::VecDeque<f64>,
}

impl<Q: QFunction> Instrumented<'_, Q> {
    fn point(&self, t_s: f64) -> CurvePoint {
        CurvePoint {
            t_s,
            policy_error: policy_error_against(self.reference, |d, v| self.learner.greedy(d, v)),
            samples: self.learner.q().samples(),
        }
    }

    fn show(&mut self, d: &Decision, height_m: f64) {
        let offset = d.state[0];
        self.recent_sq.push_back(offset * offset);
        if self.recent_sq.len() > 60 {
            self.recent_sq.pop_front();
        }
        match self.progress {
            Progress::Silent => {}
            Progress::Live(view) => {
                let mut view = view.lock().unwrap_or_else(|p| p.into_inner());
                let learner = &self.learner;
                // A terminal that cannot be drawn on must not stop the flight.
                let _ = view.update(d, height_m, learner.q().fitted_numbers(), None, |d, v| {
                    learner.greedy(d, v)
                });
            }
            Progress::Shared(bar) => bar.inc(self.learner.period_s().round().max(1.0) as u64),
            Progress::Detailed(bar) => {
                let rms = (self.recent_sq.iter().sum::<f64>() / self.recent_sq.len() as f64).sqrt();
                bar.set_position(d.t_s as u64);
                bar.set_message(format!(
                    "eps {:.2}  samples {:4}  |d| {:.2} m  rms(60 s) {:.2} m",
                    d.epsilon,
                    d.samples,
                    offset.abs(),
                    rms
                ));
            }
        }
    }
}

impl<Q: QFunction> Controller for Instrumented<'_, Q> {
    fn name(&self) -> String {
        "monte-carlo".into()
    }

    fn period_s(&self) -> f64 {
        self.learner.period_s()
    }

    fn decide(&mut self, estimate: &StateEstimate, target_m: f64) -> Result<f64, ControllerError> {
        let action = self.learner.decide(estimate, target_m)?;
        if let Some(d) = self.learner.last_decision() {
            self.decisions.push(d);
            self.show(&d, estimate.height_m);
        }
        while self
            .checkpoints
            .next_if(|c| estimate.t_s + 1e-9 >= *c)
            .is_some()
        {
            let point = self.point(estimate.t_s);
            self.curve.push(point);
        }
        Ok(action)
    }

    fn reset(&mut self) {
        self.learner.reset();
    }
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
/// The policy error against `reference` (see `dp_reference`) is recorded at
/// the first decision at or after each checkpoint below `seconds`, and once
/// more at the end, after background work has settled.
pub fn learn_online<Q: QFunction>(
    config: &Config,
    learner: MonteCarloLearner<Q>,
    reference: &[f64],
    schedule: Schedule,
    progress: &Progress,
) -> anyhow::Result<OnlineRun<Q>> {
    let Schedule {
        seconds,
        seed,
        checkpoints,
        keep_truth,
    } = schedule;
    let mut marks: Vec<f64> = checkpoints
        .iter()
        .copied()
        .filter(|c| *c < seconds)
        .collect();
    marks.sort_by(f64::total_cmp);
    let mut instrumented = Instrumented {
        learner,
        reference,
        decisions: Vec::new(),
        curve: Vec::new(),
        checkpoints: marks.into_iter().peekable(),
        progress,
        recent_sq: Default::default(),
    };
    let mut env = SimEnv::new(config.sim.clone())?;
    let mut filter = KalmanFilter::new(config.filter.clone())?;
    let mut truth = TruthLog::default();
    let plan = FlightPlan {
        seconds,
        seed,
        target_m: config.flight.target_m,
    };
    if keep_truth {
        fly(
            &mut env,
            &mut filter,
            &mut instrumented,
            &plan,
            &mut [&mut truth],
        )?;
    } else {
        fly(&mut env, &mut filter, &mut instrumented, &plan, &mut [])?;
    }
    instrumented.learner.q_mut().settle();
    let last = instrumented.point(seconds);
    instrumented.curve.push(last);
    Ok(OnlineRun {
        collisions: env.true_state().map_or(0, |t| t.collisions),
        learner: instrumented.learner,
        decisions: instrumented.decisions,
        curve: instrumented.curve,
        truth: keep_truth.then_some(truth),
    })
}
