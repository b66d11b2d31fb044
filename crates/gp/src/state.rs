//! The serialisable form of a model: samples and hyperparameters, no factor.

use serde::{Deserialize, Serialize};

use crate::{Gp, GpError, Hyperparameters, Kernel, StoreOptions, Tuning};

/// Format version of [`GpState`]; bumped when the layout changes.
pub const STATE_VERSION: u32 = 1;

/// Everything needed to rebuild a [`Gp`] exactly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GpState<K> {
    /// Format version, [`STATE_VERSION`] when written.
    pub version: u32,
    /// Hyperparameters.
    pub hyperparameters: Hyperparameters<K>,
    /// Tuning.
    pub tuning: Tuning,
    /// Store options.
    pub store: StoreOptions,
    /// Inputs, row-major.
    pub inputs: Vec<f64>,
    /// Targets.
    pub targets: Vec<f64>,
    /// Samples each stored sample stands for.
    pub counts: Vec<u32>,
    /// Stable ids.
    pub ids: Vec<u64>,
    /// Update stamps (for the budget's eviction order).
    pub stamps: Vec<u64>,
    /// Each sample's step for the noise samples close in time share
    /// (negative = none); absent (files written before it) = none for all.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub times: Vec<i64>,
    /// Next id to assign.
    pub next_id: u64,
    /// Update clock.
    pub clock: u64,
}

impl<K: Kernel> Gp<K> {
    /// The model's serialisable state.
    pub fn state(&self) -> GpState<K> {
        GpState {
            version: STATE_VERSION,
            hyperparameters: self.hyper.clone(),
            tuning: self.tuning.clone(),
            store: self.store.clone(),
            inputs: self.samples.inputs.clone(),
            targets: self.samples.targets.clone(),
            counts: self.samples.counts.clone(),
            ids: self.samples.ids.clone(),
            stamps: self.samples.stamps.clone(),
            times: if self.samples.times.iter().all(|t| *t < 0) {
                Vec::new()
            } else {
                self.samples.times.clone()
            },
            next_id: self.next_id,
            clock: self.clock,
        }
    }

    /// Rebuild a model from a state (validated; the factor is recomputed).
    pub fn from_state(state: GpState<K>) -> Result<Gp<K>, GpError> {
        if state.version != STATE_VERSION {
            return Err(GpError::InvalidState(format!(
                "format version {} is not the supported {STATE_VERSION}",
                state.version
            )));
        }
        let n = state.targets.len();
        let dim = state.hyperparameters.kernel.input_dim();
        if state.inputs.len() != n * dim
            || state.counts.len() != n
            || state.ids.len() != n
            || state.stamps.len() != n
            || !(state.times.is_empty() || state.times.len() == n)
        {
            return Err(GpError::InvalidState(format!(
                "{n} targets but {} input values ({dim} per sample), {} counts, {} ids, {} stamps, {} times",
                state.inputs.len(),
                state.counts.len(),
                state.ids.len(),
                state.stamps.len(),
                state.times.len()
            )));
        }
        if state.counts.contains(&0) {
            return Err(GpError::InvalidState("a sample has count 0".into()));
        }
        if state.ids.iter().any(|id| *id >= state.next_id) {
            return Err(GpError::InvalidState("an id is not below next_id".into()));
        }
        let times = if state.times.is_empty() {
            vec![-1; n]
        } else {
            state.times
        };
        let mut gp = Gp::with_timed_samples(
            state.hyperparameters,
            state.tuning,
            state.store,
            &state.inputs,
            &state.targets,
            &times,
        )?;
        gp.samples.counts = state.counts;
        gp.samples.ids = state.ids;
        gp.samples.stamps = state.stamps;
        gp.next_id = state.next_id;
        gp.clock = state.clock;
        Ok(gp)
    }
}
