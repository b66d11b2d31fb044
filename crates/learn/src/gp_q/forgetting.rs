//! Forgetting by supersession: when a new return arrives, samples near it
//! that are older than `forget_after_s` are removed, so that where the blimp
//! has fresh experience the old experience (from before a payload change, a
//! helium loss) stops pulling the Q-function back. Samples where nothing new
//! has been seen stay: what has not been contradicted still holds as far as
//! the learner knows. "Near" is a distance of `forget_radius` in units of the
//! GP's current length-scales, the distance over which one sample informs
//! another.

use std::collections::HashMap;

use blimp_gp::{Gp, SquaredExponentialArd};

/// Most old samples one new return supersedes: each removal is an O(N^2)
/// update of the factor (~1 ms at 2000 samples), done after the decision.
const MOST_SUPERSEDED_PER_RETURN: usize = 4;

/// When each sample was last updated, and which old samples a new one supersedes.
#[derive(Debug, Clone)]
pub(crate) struct Forgetting {
    after_s: f64,
    radius: f64,
    updated_s: HashMap<u64, f64>,
}

impl Forgetting {
    /// Forget samples older than `after_s` within `radius` length-scales of
    /// a new one.
    pub(crate) fn new(after_s: f64, radius: f64) -> Forgetting {
        Forgetting {
            after_s,
            radius,
            updated_s: HashMap::new(),
        }
    }

    /// Sample `id` was added or merged into at `t_s`.
    pub(crate) fn touched(&mut self, id: u64, t_s: f64) {
        self.updated_s.insert(id, t_s);
    }

    /// Sample `id` is gone.
    pub(crate) fn forget(&mut self, id: u64) {
        self.updated_s.remove(&id);
    }

    /// Indices of the samples a return at `x` arriving at `now_s`
    /// supersedes, oldest first, at most [`MOST_SUPERSEDED_PER_RETURN`].
    /// A sample with no recorded time (restored from a saved model) counts
    /// as updated at the start of this flight.
    pub(crate) fn superseded(
        &self,
        gp: &Gp<SquaredExponentialArd>,
        x: &[f64],
        now_s: f64,
    ) -> Vec<usize> {
        let scales = &gp.hyperparameters().kernel.length_scales;
        let dim = gp.dim();
        let mut stale: Vec<(f64, usize)> = gp
            .inputs()
            .chunks_exact(dim)
            .zip(gp.ids())
            .enumerate()
            .filter_map(|(i, (input, id))| {
                let updated = self.updated_s.get(id).copied().unwrap_or(0.0);
                if now_s - updated <= self.after_s {
                    return None;
                }
                let scaled: f64 = input
                    .iter()
                    .zip(x)
                    .zip(scales)
                    .map(|((a, b), l)| ((a - b) / l).powi(2))
                    .sum();
                (scaled < self.radius * self.radius).then_some((updated, i))
            })
            .collect();
        stale.sort_by(|a, b| a.0.total_cmp(&b.0));
        stale.truncate(MOST_SUPERSEDED_PER_RETURN);
        stale.into_iter().map(|(_, i)| i).collect()
    }
}
