//! The greedy action: the maximum of the GP mean (plus the trend under it,
//! if any) over the allowed actions at a state. A dense grid of candidates
//! (one separable grid prediction over `a`) finds the best region; the
//! vertex of the parabola through the best candidate and its neighbours
//! refines it. Written by hand:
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
    let action = |k: usize| blimp_core::COMMAND_MIN + k as f64 * step;
    let values: Vec<f64> = means
        .iter()
        .enumerate()
        .map(|(k, m)| m + surface.trend_at(d, v, action(k)))
        .collect();
    let allowed_at = |k: usize| (lo..=hi).contains(&action(k));
    // Best allowed grid point; the interval's ends are candidates too (one
    // prediction each, unless they are grid points).
    let mut best = (f64::NEG_INFINITY, lo, None);
    for (k, value) in values.iter().enumerate() {
        if allowed_at(k) && *value > best.0 {
            best = (*value, action(k), Some(k));
        }
    }
    for end in [lo, hi] {
        let k = ((end - blimp_core::COMMAND_MIN) / step).round();
        let on_grid = (0.0..count as f64).contains(&k) && (action(k as usize) - end).abs() < 1e-12;
        if !on_grid {
            let value = q(end);
            if value > best.0 {
                best = (value, end, None);
            }
        }
    }
    // Refined at the vertex of the parabola through the best grid point and
    // its neighbours, checked by one prediction. The mean is smooth on the
    // grid's scale (its spacing, 0.025 at 65 candidates, is an eighth of the
    // smallest action length-scale), so the vertex is as good as a
    // golden-section search's end at a twelfth of the predictions.
    if let Some(k) = best.2 {
        if k > 0 && k + 1 < count && allowed_at(k - 1) && allowed_at(k + 1) {
            let (below, at, above) = (values[k - 1], values[k], values[k + 1]);
            let curvature = below - 2.0 * at + above;
            if curvature < 0.0 {
                let shift = (0.5 * (below - above) / curvature).clamp(-0.5, 0.5);
                let vertex = (action(k) + shift * step).clamp(lo, hi);
                let value = q(vertex);
                if value > best.0 {
                    return (vertex, value);
                }
            }
        }
    }
    (best.1, best.0)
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
