//! The samples a GP stores: inputs, targets and the bookkeeping the online
//! edits need (merge counts, stable ids, last-update stamps, steps for the
//! shared noise), one entry per sample in every column, so that no edit can
//! leave them out of step.

/// The stored samples, column by column.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct Samples {
    /// Input coordinates per sample.
    pub(crate) dim: usize,
    /// Inputs, row-major, `dim` per sample.
    pub(crate) inputs: Vec<f64>,
    /// Targets (a merged sample holds the mean of what was merged).
    pub(crate) targets: Vec<f64>,
    /// How many samples each stored sample stands for.
    pub(crate) counts: Vec<u32>,
    /// Stable ids (survive edits and fits on snapshots).
    pub(crate) ids: Vec<u64>,
    /// Update clock at the last change of each sample (for eviction).
    pub(crate) stamps: Vec<u64>,
    /// Step of each sample for the noise it shares with its neighbours in
    /// time ([`crate::SharedNoise`]); negative for none.
    pub(crate) times: Vec<i64>,
}

impl Samples {
    /// No samples of `dim` coordinates.
    pub(crate) fn new(dim: usize) -> Samples {
        Samples {
            dim,
            ..Samples::default()
        }
    }

    /// Number of samples.
    pub(crate) fn len(&self) -> usize {
        self.targets.len()
    }

    /// Whether there are none.
    pub(crate) fn is_empty(&self) -> bool {
        self.targets.is_empty()
    }

    /// The input of sample `i`.
    pub(crate) fn input(&self, i: usize) -> &[f64] {
        &self.inputs[i * self.dim..(i + 1) * self.dim]
    }

    /// Append one sample.
    pub(crate) fn push(&mut self, x: &[f64], y: f64, count: u32, id: u64, stamp: u64, time: i64) {
        self.inputs.extend_from_slice(x);
        self.targets.push(y);
        self.counts.push(count);
        self.ids.push(id);
        self.stamps.push(stamp);
        self.times.push(time);
    }

    /// Keep the first `n` samples.
    pub(crate) fn truncate(&mut self, n: usize) {
        self.inputs.truncate(n * self.dim);
        self.targets.truncate(n);
        self.counts.truncate(n);
        self.ids.truncate(n);
        self.stamps.truncate(n);
        self.times.truncate(n);
    }

    /// Remove sample `index` (which must exist).
    pub(crate) fn remove(&mut self, index: usize) {
        let d = self.dim;
        self.inputs.drain(index * d..(index + 1) * d);
        self.targets.remove(index);
        self.counts.remove(index);
        self.ids.remove(index);
        self.stamps.remove(index);
        self.times.remove(index);
    }
}
