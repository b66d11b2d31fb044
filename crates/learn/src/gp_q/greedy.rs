//! The greedy action: the maximum of the GP mean (plus the trend under it,
//! if any) over the allowed actions at a state. A dense grid of candidates
//! (one separable grid prediction over `a`) finds the best region;
//! golden-section search refines it. Written by hand:
//! the grid prediction shares the kernel's `(d, v)` factor across all
//! candidates, which a generic optimiser would not.

use blimp_gp::{Gp, SquaredExponentialArd};

use super::Trend;

/// The Q-function up to the state-only baseline at one previous command:
/// the GP's mean plus the trend under it.
#[derive(Clone, Copy)]
pub(crate) struct Surface<'a> {
    pub(crate) gp: &'a Gp<SquaredExponentialArd>,
    pub(crate) trend: Option<&'a Trend>,
    /// The command in force, when the GP takes it as an input.
    pub(crate) previous: Option<f64>,
}

/// A GP input: `(d, v, a)`, or `(d, v, a_prev, a)`; the action is last.
#[derive(Clone, Copy)]
pub(crate) struct Input {
    x: [f64; 4],
    len: usize,
}

impl Input {
    pub(crate) fn as_slice(&self) -> &[f64] {
        &self.x[..self.len]
    }

    /// The index of the action, the axis of the candidate grid.
    fn action_axis(&self) -> usize {
        self.len - 1
    }
}

impl Surface<'_> {
    pub(crate) fn input(&self, d: f64, v: f64, a: f64) -> Input {
        match self.previous {
            Some(p) => Input {
                x: [d, v, p, a],
                len: 4,
            },
            None => Input {
                x: [d, v, a, 0.0],
                len: 3,
            },
        }
    }

    fn trend_at(&self, d: f64, v: f64, a: f64) -> f64 {
        super::trend::value_of(self.trend, &[d, v, a])
    }

    /// The mean at one state-action pair (`None` on a failed prediction).
    pub(crate) fn mean(&self, d: f64, v: f64, a: f64) -> Option<f64> {
        self.gp
            .predict_mean(self.input(d, v, a).as_slice())
            .ok()
            .map(|m| m + self.trend_at(d, v, a))
    }

    /// The mean at one action (minus infinity on a failed prediction).
    fn at(&self, d: f64, v: f64, a: f64) -> f64 {
        self.mean(d, v, a).unwrap_or(f64::NEG_INFINITY)
    }
}

/// The candidate grid over `[-0.8, 0.8]`: how many points (at least 3) and
/// their spacing.
fn grid(candidates: usize) -> (usize, f64) {
    let count = candidates.max(3);
    let step = (blimp_core::COMMAND_MAX - blimp_core::COMMAND_MIN) / (count - 1) as f64;
    (count, step)
}

/// The action in `allowed` with the highest GP mean at `(d, v)`, searched on
/// `candidates` grid points over `[-0.8, 0.8]` and refined; 0 (clamped into
/// `allowed`) for an empty GP or a failed prediction.
pub(crate) fn argmax(
    surface: &Surface<'_>,
    d: f64,
    v: f64,
    allowed: (f64, f64),
    candidates: usize,
) -> f64 {
    best(surface, d, v, allowed, candidates).0
}

/// The best action as [`argmax`] finds it, and the mean there (the prior
/// mean for an empty GP, minus infinity for a failed prediction).
pub(crate) fn best(
    surface: &Surface<'_>,
    d: f64,
    v: f64,
    allowed: (f64, f64),
    candidates: usize,
) -> (f64, f64) {
    let (lo, hi) = allowed;
    let gp = surface.gp;
    let fallback = (0.0f64.clamp(lo, hi), gp.hyperparameters().mean);
    if gp.is_empty() {
        return fallback;
    }
    let (count, step) = grid(candidates);
    let mut means = vec![0.0; count];
    let x = surface.input(d, v, 0.0);
    if gp
        .predict_mean_on_grid(
            x.as_slice(),
            x.action_axis(),
            blimp_core::COMMAND_MIN,
            step,
            &mut means,
        )
        .is_err()
    {
        return (fallback.0, f64::NEG_INFINITY);
    }
    let q = |a: f64| surface.at(d, v, a);
    // Best allowed grid point; the interval's ends are candidates too.
    let mut best = (q(lo), lo);
    let high = q(hi);
    if high > best.0 {
        best = (high, hi);
    }
    for (k, m) in means.iter().enumerate() {
        let a = blimp_core::COMMAND_MIN + k as f64 * step;
        let m = m + surface.trend_at(d, v, a);
        if a >= lo && a <= hi && m > best.0 {
            best = (m, a);
        }
    }
    // Golden-section search on the bracket around it.
    let (mut x0, mut x3) = ((best.1 - step).max(lo), (best.1 + step).min(hi));
    let ratio = (5f64.sqrt() - 1.0) / 2.0;
    let (mut x1, mut x2) = (x3 - ratio * (x3 - x0), x0 + ratio * (x3 - x0));
    let (mut f1, mut f2) = (q(x1), q(x2));
    for _ in 0..12 {
        if f1 > f2 {
            x3 = x2;
            x2 = x1;
            f2 = f1;
            x1 = x3 - ratio * (x3 - x0);
            f1 = q(x1);
        } else {
            x0 = x1;
            x1 = x2;
            f1 = f2;
            x2 = x0 + ratio * (x3 - x0);
            f2 = q(x2);
        }
    }
    let (refined, value) = if f1 > f2 { (x1, f1) } else { (x2, f2) };
    if value > best.0 {
        (refined, value)
    } else {
        (best.1, best.0)
    }
}

/// The grid action in `allowed` with the highest `mean + bonus * std`,
/// where `std` approximates the posterior standard deviation from how much
/// data lies near each candidate: `n` samples at one point leave a variance
/// of `sf2 sn2 / (sn2 + n sf2)`, and the kernel mass `sum_i k(x, x_i)`
/// stands for `n sf2`. Optimism in the face of uncertainty, for exploring;
/// the exact variance would cost O(N^2) per candidate.
pub(crate) fn optimistic(
    surface: &Surface<'_>,
    d: f64,
    v: f64,
    allowed: (f64, f64),
    candidates: usize,
    bonus: f64,
) -> f64 {
    let (lo, hi) = allowed;
    let gp = surface.gp;
    if gp.is_empty() {
        return 0.0f64.clamp(lo, hi);
    }
    let (count, step) = grid(candidates);
    let (mut means, mut mass) = (vec![0.0; count], vec![0.0; count]);
    let x = surface.input(d, v, 0.0);
    let (x, axis) = (x.as_slice(), x.action_axis());
    if gp
        .predict_mean_on_grid(x, axis, blimp_core::COMMAND_MIN, step, &mut means)
        .is_err()
        || gp
            .kernel_mass_on_grid(x, axis, blimp_core::COMMAND_MIN, step, &mut mass)
            .is_err()
    {
        return argmax(surface, d, v, allowed, candidates);
    }
    let h = gp.hyperparameters();
    let (sf2, sn2) = (h.kernel.signal_variance, h.noise_variance);
    let mut best: Option<(f64, f64)> = None;
    for k in 0..count {
        let a = blimp_core::COMMAND_MIN + k as f64 * step;
        if a < lo || a > hi {
            continue;
        }
        let std = (sf2 * sn2 / (sn2 + mass[k].max(0.0))).sqrt();
        let score = means[k] + surface.trend_at(d, v, a) + bonus * std;
        if best.is_none_or(|(s, _)| score > s) {
            best = Some((score, a));
        }
    }
    best.map_or_else(|| argmax(surface, d, v, allowed, candidates), |(_, a)| a)
}
