//! Bootstrapped targets: a sample remembers the rewards it observed and the
//! state they led to, and its target is re-estimated from the current
//! Q-function at every refit (fitted Q-iteration over the stored samples).
//!
//! The paper's Monte Carlo return sums what the exploring policy collected,
//! so it values an action by the random actions that followed it, and a
//! value once stored never improves. A bootstrapped target `partial +
//! gamma^n max_a Q(s_{t+n}, a)` values it by the greedy policy instead and
//! improves with Q; the sweeps propagate that improvement through every
//! stored sample. No model of the dynamics is involved: the successor is
//! the state that was observed.

use std::collections::HashMap;

use blimp_gp::{Gp, GpError, SquaredExponentialArd};

use crate::returns::Bootstrap;
use crate::safety::{allowed_actions, SafetyRule};

use super::{greedy, Trend};

/// Tails kept per sample: a sample merged from more returns keeps the
/// latest ones (merges are rare at the paper's 0.01 merge distance).
const MOST_TAILS_PER_SAMPLE: usize = 8;

/// What a bootstrapped target needs besides the samples themselves.
#[derive(Debug, Clone)]
pub(crate) struct Targets {
    pub(crate) safety: SafetyRule,
    pub(crate) candidates: usize,
    /// `b(d) = -|d| * baseline_per_m` is subtracted from every target (see `GpQ`).
    pub(crate) baseline_per_m: f64,
    tails: HashMap<u64, Vec<Bootstrap>>,
}

impl Targets {
    pub(crate) fn new(safety: SafetyRule, candidates: usize, baseline_per_m: f64) -> Targets {
        Targets {
            safety,
            candidates,
            baseline_per_m,
            tails: HashMap::new(),
        }
    }

    /// Samples with at least one tail.
    pub(crate) fn len(&self) -> usize {
        self.tails.len()
    }

    /// Remember a tail of sample `id`.
    pub(crate) fn record(&mut self, id: u64, tail: Bootstrap) {
        let tails = self.tails.entry(id).or_default();
        if tails.len() == MOST_TAILS_PER_SAMPLE {
            tails.remove(0);
        }
        tails.push(tail);
    }

    /// Forget an evicted sample.
    pub(crate) fn forget(&mut self, id: u64) {
        self.tails.remove(&id);
    }

    fn baseline(&self, d: f64) -> f64 {
        -d.abs() * self.baseline_per_m
    }

    /// The value of the greedy policy at `(d, v)` under the safety rule:
    /// `max_a Q(d, v, a)` over the allowed actions, baseline and trend included.
    pub(crate) fn state_value(
        &self,
        gp: &Gp<SquaredExponentialArd>,
        trend: Option<&Trend>,
        state: [f64; 2],
        previous: f64,
    ) -> f64 {
        let [d, v] = state;
        let allowed = allowed_actions(d, v, &self.safety);
        let mean = if gp.is_empty() {
            gp.hyperparameters().mean
        } else {
            // The previous command counts where the GP takes it as input.
            let previous = (gp.dim() == super::INPUTS_WITH_PREVIOUS).then_some(previous);
            greedy::best(
                &greedy::Surface {
                    gp,
                    trend,
                    previous,
                },
                d,
                v,
                allowed,
                self.candidates,
            )
            .1
        };
        mean + self.baseline(d)
    }

    /// The GP target (baseline and trend removed) of a return starting at
    /// `x = (d, v, a)` (or `(d, v, a_prev, a)`) with this tail.
    pub(crate) fn target(
        &self,
        gp: &Gp<SquaredExponentialArd>,
        trend: Option<&Trend>,
        x: &[f64],
        tail: &Bootstrap,
    ) -> f64 {
        tail.partial
            + tail.discount
                * self.state_value(gp, trend, tail.successor, tail.successor_previous_action)
            - self.baseline(x[0])
            - super::trend::value_of(trend, x)
    }

    /// Every sample's target re-estimated from `gp` (samples without a tail
    /// keep theirs), by id.
    pub(crate) fn retargeted(
        &self,
        gp: &Gp<SquaredExponentialArd>,
        trend: Option<&Trend>,
    ) -> Vec<(u64, f64)> {
        let dim = gp.dim();
        gp.ids()
            .iter()
            .enumerate()
            .map(|(i, id)| {
                let y = match self.tails.get(id) {
                    Some(tails) if !tails.is_empty() => {
                        let x = &gp.inputs()[i * dim..(i + 1) * dim];
                        tails
                            .iter()
                            .map(|t| self.target(gp, trend, x, t))
                            .sum::<f64>()
                            / tails.len() as f64
                    }
                    _ => gp.targets()[i],
                };
                (*id, y)
            })
            .collect()
    }

    /// `sweeps` rounds of re-estimating every target from the model the
    /// previous round left (each round contracts the error by `gamma^n`).
    pub(crate) fn sweep(
        &self,
        gp: &mut Gp<SquaredExponentialArd>,
        trend: Option<&Trend>,
        sweeps: usize,
    ) -> Result<(), GpError> {
        for _ in 0..sweeps {
            let targets = self.retargeted(gp, trend);
            apply(gp, &targets)?;
        }
        Ok(())
    }
}

/// Set the targets of the samples still in `gp` whose ids are in `targets`
/// (one O(N^2) pass).
pub(crate) fn apply(
    gp: &mut Gp<SquaredExponentialArd>,
    targets: &[(u64, f64)],
) -> Result<(), GpError> {
    if targets.is_empty() {
        return Ok(());
    }
    let by_id: HashMap<u64, f64> = targets.iter().copied().collect();
    let new: Vec<f64> = gp
        .ids()
        .iter()
        .zip(gp.targets())
        .map(|(id, y)| by_id.get(id).copied().unwrap_or(*y))
        .collect();
    gp.set_targets(&new)
}
