//! Progress bars as observers of the flight loop: they read the decisions
//! the loop carries and never touch the learner.

use std::collections::VecDeque;

use blimp_flight::{DecisionEvent, FlightObserver, ObserverError, TickRecord};
use indicatif::{ProgressBar, ProgressStyle};

/// Advances a bar shared by many runs by the simulated seconds of every decision.
pub struct SharedBar(pub ProgressBar);

impl FlightObserver for SharedBar {
    fn observe(&mut self, _record: &TickRecord) -> Result<(), ObserverError> {
        Ok(())
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        if event.decision.is_some() {
            self.0
                .inc(event.controller.period_s().round().max(1.0) as u64);
        }
        Ok(())
    }
}

/// One run's own bar: simulated time, epsilon, samples, |d| and the RMS of
/// `d` over the last 60 decisions.
pub struct DetailedBar {
    bar: ProgressBar,
    recent_sq: VecDeque<f64>,
}

impl DetailedBar {
    /// A bar over `seconds` of simulated time.
    pub fn new(seconds: f64) -> DetailedBar {
        let bar = ProgressBar::new(seconds as u64);
        bar.set_style(
            ProgressStyle::with_template("{bar:30} {pos:>5}/{len} s  {msg}")
                .unwrap_or_else(|_| ProgressStyle::default_bar()),
        );
        DetailedBar {
            bar,
            recent_sq: VecDeque::new(),
        }
    }

    /// Leave the bar at its last state.
    pub fn finish(&self) {
        self.bar.finish();
    }
}

impl FlightObserver for DetailedBar {
    fn observe(&mut self, _record: &TickRecord) -> Result<(), ObserverError> {
        Ok(())
    }

    fn decided(&mut self, event: &DecisionEvent<'_>) -> Result<(), ObserverError> {
        let Some(d) = event.decision else {
            return Ok(());
        };
        let offset = d.state[0];
        self.recent_sq.push_back(offset * offset);
        if self.recent_sq.len() > 60 {
            self.recent_sq.pop_front();
        }
        let rms = (self.recent_sq.iter().sum::<f64>() / self.recent_sq.len() as f64).sqrt();
        self.bar.set_position(d.t_s as u64);
        self.bar.set_message(format!(
            "eps {:.2}  samples {:4}  |d| {:.2} m  rms(60 s) {:.2} m",
            d.epsilon,
            d.samples,
            offset.abs(),
            rms
        ));
        Ok(())
    }
}
