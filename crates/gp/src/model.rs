//! The fitted model: samples, factor and weights, kept current by O(N^2) edits.

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

use crate::factor::Factor;
use crate::likelihood::profiled_mean;
use crate::nearest::NearestKeys;
use crate::samples::Samples;
use crate::shared_noise::Shared;
use crate::{GpError, Hyperparameters, Kernel, MeanTuning, StoreOptions, Tuning};

/// A prediction at one point.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Prediction {
    /// Predictive mean.
    pub mean: f64,
    /// Variance of the latent function at the point.
    pub variance: f64,
    /// Variance of a new observation there (latent variance plus noise).
    pub variance_with_noise: f64,
}

/// What [`Gp::insert`] did with a sample.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Insertion {
    /// Added as a new sample at this index.
    Added {
        /// Index of the new sample.
        index: usize,
    },
    /// Added after evicting a sample (the budget was full; see `StoreOptions::evict_among`).
    AddedEvicting {
        /// Index of the new sample.
        index: usize,
        /// Id of the evicted sample.
        evicted_id: u64,
    },
    /// Merged into the existing sample at this index, which now stands for `count` samples.
    Merged {
        /// Index of the sample merged into.
        index: usize,
        /// How many samples it now stands for.
        count: u32,
    },
}

/// Counters of numerical events, for reports.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Diagnostics {
    /// Full factorisations (initial builds, hyperparameter changes, recoveries).
    pub factorisations: u64,
    /// Times an online edit lost positive definiteness and the factor was
    /// rebuilt with more jitter.
    pub jitter_escalations: u64,
    /// Jitter currently on the diagonal, absolute.
    pub jitter: f64,
    /// Samples merged into existing ones.
    pub merges: u64,
    /// Samples evicted by the budget.
    pub evictions: u64,
}

/// An exact Gaussian process with a constant prior mean.
///
/// ```
/// use blimp_gp::{Gp, Hyperparameters, SquaredExponentialArd, StoreOptions, Tuning};
///
/// let kernel = SquaredExponentialArd::new(1.0, vec![0.5]);
/// let hyper = Hyperparameters { kernel, noise_variance: 1e-4, mean: 0.0, shared_noise: None };
/// let tuning = Tuning::all_fixed(&hyper.kernel);
/// let mut gp = Gp::new(hyper, tuning, StoreOptions::default())?;
/// for i in 0..20 {
///     let x = i as f64 / 10.0;
///     gp.insert(&[x], x.sin())?;
/// }
/// assert!((gp.predict_mean(&[0.55])? - 0.55f64.sin()).abs() < 1e-3);
/// # Ok::<(), blimp_gp::GpError>(())
/// ```
#[derive(Debug, Clone)]
pub struct Gp<K: Kernel> {
    pub(crate) hyper: Hyperparameters<K>,
    pub(crate) tuning: Tuning,
    pub(crate) store: StoreOptions,
    pub(crate) samples: Samples,
    pub(crate) next_id: u64,
    pub(crate) clock: u64,
    factor: Factor,
    /// `L^-1 (y - m)`, kept current by every edit.
    z: Vec<f64>,
    /// `(K + sigma_n^2 I)^-1 (y - m) = L^-T z`, computed on first use after an
    /// edit. Each solve reads the whole factor and is memory-bound (~0.7 ms at
    /// N = 2000 here), so an edit does one pass (for `z`) and the backward pass
    /// for `alpha` is paid once per prediction round, however many edits came
    /// between two rounds.
    alpha: OnceLock<Vec<f64>>,
    /// Each sample's nearest other under the kernel, for evictions among
    /// more than one: built by the first such eviction, kept by every edit,
    /// dropped when the kernel changes (`nearest.rs`).
    nearest_keys: Option<NearestKeys>,
    diagnostics: Diagnostics,
}

/// What the store keeps beside a sample's input and target.
struct Tags {
    /// Returns merged into it.
    count: u32,
    /// Its id, unique over the model's life.
    id: u64,
    /// When it was last updated, in store edits.
    stamp: u64,
    /// Its step for the shared noise (negative = none).
    time: i64,
}

/// Position of every sample id.
fn index_by_id(ids: &[u64]) -> std::collections::HashMap<u64, usize> {
    ids.iter().enumerate().map(|(i, id)| (*id, i)).collect()
}

fn check_finite(what: &'static str, values: &[f64]) -> Result<(), GpError> {
    match values.iter().find(|v| !v.is_finite()) {
        Some(v) => Err(GpError::NotFinite { what, value: *v }),
        None => Ok(()),
    }
}

impl<K: Kernel> Gp<K> {
    /// An empty model.
    pub fn new(
        hyper: Hyperparameters<K>,
        tuning: Tuning,
        store: StoreOptions,
    ) -> Result<Self, GpError> {
        hyper.validate()?;
        tuning.validate(&hyper.kernel)?;
        let dim = hyper.kernel.input_dim();
        store.validate(dim)?;
        Ok(Gp {
            hyper,
            tuning,
            store,
            samples: Samples::new(dim),
            next_id: 0,
            clock: 0,
            factor: Factor::empty(),
            z: Vec::new(),
            alpha: OnceLock::new(),
            nearest_keys: None,
            diagnostics: Diagnostics::default(),
        })
    }

    /// A model of the given samples (row-major inputs), factorised once; no merging.
    pub fn with_samples(
        hyper: Hyperparameters<K>,
        tuning: Tuning,
        store: StoreOptions,
        inputs: &[f64],
        targets: &[f64],
    ) -> Result<Self, GpError> {
        let untimed = vec![-1; targets.len()];
        Gp::with_timed_samples(hyper, tuning, store, inputs, targets, &untimed)
    }

    /// [`Gp::with_samples`] with each sample's step for the noise that
    /// samples close in time share ([`crate::SharedNoise`]; negative = none).
    pub fn with_timed_samples(
        hyper: Hyperparameters<K>,
        tuning: Tuning,
        store: StoreOptions,
        inputs: &[f64],
        targets: &[f64],
        times: &[i64],
    ) -> Result<Self, GpError> {
        let mut gp = Gp::new(hyper, tuning, store)?;
        if times.len() != targets.len() {
            return Err(GpError::Dimension {
                expected: targets.len(),
                got: times.len(),
            });
        }
        if inputs.len() != targets.len() * gp.samples.dim {
            return Err(GpError::Dimension {
                expected: targets.len() * gp.samples.dim,
                got: inputs.len(),
            });
        }
        check_finite("input", inputs)?;
        check_finite("target", targets)?;
        let ids: Vec<u64> = (0..targets.len() as u64).collect();
        gp.samples = Samples {
            dim: gp.samples.dim,
            inputs: inputs.to_vec(),
            targets: targets.to_vec(),
            counts: vec![1; targets.len()],
            stamps: ids.clone(),
            ids,
            times: times.to_vec(),
        };
        gp.next_id = targets.len() as u64;
        gp.clock = gp.next_id;
        gp.refactorise(0.0)?;
        Ok(gp)
    }

    /// Number of samples.
    pub fn len(&self) -> usize {
        self.samples.len()
    }

    /// Whether there are no samples.
    pub fn is_empty(&self) -> bool {
        self.samples.is_empty()
    }

    /// Number of input coordinates.
    pub fn dim(&self) -> usize {
        self.samples.dim
    }

    /// The current hyperparameters.
    pub fn hyperparameters(&self) -> &Hyperparameters<K> {
        &self.hyper
    }

    /// Which hyperparameters a fit changes.
    pub fn tuning(&self) -> &Tuning {
        &self.tuning
    }

    /// The sample-store options.
    pub fn store_options(&self) -> &StoreOptions {
        &self.store
    }

    /// Inputs, row-major, `dim` per sample.
    pub fn inputs(&self) -> &[f64] {
        &self.samples.inputs
    }

    /// Targets (merged samples hold the mean of what was merged).
    pub fn targets(&self) -> &[f64] {
        &self.samples.targets
    }

    /// How many samples each stored sample stands for.
    pub fn counts(&self) -> &[u32] {
        &self.samples.counts
    }

    /// Stable ids of the samples.
    pub fn ids(&self) -> &[u64] {
        &self.samples.ids
    }

    /// The weights `alpha = (K + sigma_n^2 I)^-1 (y - m)`, current with every edit.
    pub fn alpha(&self) -> &[f64] {
        self.alpha.get_or_init(|| {
            let mut alpha = self.z.clone();
            self.factor.solve_upper(&mut alpha);
            alpha
        })
    }

    /// Numerical counters.
    pub fn diagnostics(&self) -> Diagnostics {
        Diagnostics {
            jitter: self.factor.jitter,
            ..self.diagnostics
        }
    }

    fn check_point(&self, x: &[f64]) -> Result<(), GpError> {
        if x.len() != self.samples.dim {
            return Err(GpError::Dimension {
                expected: self.samples.dim,
                got: x.len(),
            });
        }
        check_finite("input", x)
    }

    fn input(&self, i: usize) -> &[f64] {
        self.samples.input(i)
    }

    /// Replace the hyperparameters and refactorise (O(N^3)).
    pub fn set_hyperparameters(&mut self, hyper: Hyperparameters<K>) -> Result<(), GpError> {
        hyper.validate()?;
        if hyper.kernel.input_dim() != self.samples.dim {
            return Err(GpError::Dimension {
                expected: self.samples.dim,
                got: hyper.kernel.input_dim(),
            });
        }
        let previous = std::mem::replace(&mut self.hyper, hyper);
        self.nearest_keys = None;
        if let Err(e) = self.refactorise(0.0) {
            self.hyper = previous;
            self.refactorise(0.0)?;
            return Err(e);
        }
        Ok(())
    }

    pub(crate) fn refactorise(&mut self, min_jitter: f64) -> Result<(), GpError> {
        self.factor = Factor::build(
            &self.hyper.kernel,
            self.hyper.noise_variance,
            self.shared(),
            &self.samples.inputs,
            min_jitter,
        )?;
        self.diagnostics.factorisations += 1;
        self.recompute_weights();
        Ok(())
    }

    /// The shared noise of the stored samples, if the model has one.
    fn shared(&self) -> Option<Shared<'_>> {
        self.hyper.shared_noise.as_ref().map(|noise| Shared {
            noise,
            times: &self.samples.times,
        })
    }

    /// The variance of a new observation's noise (independent and shared).
    fn observation_noise(&self) -> f64 {
        self.hyper.noise_variance + self.hyper.shared_noise.map_or(0.0, |s| s.variance)
    }

    fn recompute_weights(&mut self) {
        let m = self.hyper.mean;
        self.z = self.samples.targets.iter().map(|y| y - m).collect();
        self.factor.solve_lower(&mut self.z);
        self.alpha = OnceLock::new();
    }

    fn refresh_alpha(&mut self) {
        self.alpha = OnceLock::new();
    }

    /// Add a sample as a new row of the factor (O(N^2)), with no merging and no budget.
    pub fn add(&mut self, x: &[f64], y: f64) -> Result<usize, GpError> {
        self.add_at(x, y, -1)
    }

    /// [`Gp::add`] of a sample observed at step `time` (negative = no time):
    /// its noise is correlated with that of samples a few steps from it.
    pub fn add_at(&mut self, x: &[f64], y: f64, time: i64) -> Result<usize, GpError> {
        self.check_point(x)?;
        check_finite("target", &[y])?;
        let id = self.next_id;
        self.next_id += 1;
        self.clock += 1;
        self.push_sample(x, y, 1, id, self.clock, time)
    }

    /// The covariances of a new sample at `x` (observed at step `time`) with
    /// every stored one, and its own variance: the kernel's, the noise
    /// (shared too, if it has a time) and the factor's jitter.
    fn covariances(&self, x: &[f64], time: i64) -> (Vec<f64>, f64) {
        let mut k = vec![0.0; self.len()];
        self.hyper.kernel.cross(&self.samples.inputs, x, &mut k);
        let mut own = self.hyper.kernel.diag(x) + self.hyper.noise_variance + self.factor.jitter;
        if let Some(shared) = self.hyper.shared_noise.as_ref().filter(|_| time >= 0) {
            own += shared.variance;
            for (ki, &ti) in k.iter_mut().zip(&self.samples.times) {
                *ki += shared.covariance(ti, time);
            }
        }
        (k, own)
    }

    fn push_sample(
        &mut self,
        x: &[f64],
        y: f64,
        count: u32,
        id: u64,
        stamp: u64,
        time: i64,
    ) -> Result<usize, GpError> {
        let (mut l, diag) = self.covariances(x, time);
        self.factor.solve_lower(&mut l);
        self.push_solved(
            x,
            y,
            Tags {
                count,
                id,
                stamp,
                time,
            },
            &l,
            diag,
        )
    }

    /// Append a sample whose row of the factor solves `L l = k`, with `diag`
    /// its variance from [`Gp::covariances`].
    fn push_solved(
        &mut self,
        x: &[f64],
        y: f64,
        tags: Tags,
        l: &[f64],
        diag: f64,
    ) -> Result<usize, GpError> {
        let n = self.len();
        self.samples
            .push(x, y, tags.count, tags.id, tags.stamp, tags.time);
        if let Some(keys) = self.nearest_keys.as_mut() {
            keys.pushed(&self.hyper.kernel, &self.samples);
        }
        let schur = diag - l.iter().map(|v| v * v).sum::<f64>();
        // A Schur complement this small means the new point is numerically a
        // duplicate: growing the factor would lose definiteness, so rebuild it
        // with more jitter instead.
        if schur > 1e-12 * diag {
            let l_nn = schur.sqrt();
            let z_n =
                (y - self.hyper.mean - l.iter().zip(&self.z).map(|(a, b)| a * b).sum::<f64>())
                    / l_nn;
            self.factor.push(l, l_nn);
            self.z.push(z_n);
            self.refresh_alpha();
        } else {
            self.diagnostics.jitter_escalations += 1;
            let min_jitter = (self.factor.jitter * 100.0).max(1e-10 * diag);
            if let Err(e) = self.refactorise(min_jitter) {
                self.drop_last_sample();
                self.refactorise(self.factor.jitter)?;
                return Err(e);
            }
        }
        Ok(n)
    }

    /// Remove sample `victim` and add one at `x` in its stead (at the end),
    /// reading the factor once for both (see `Factor::remove_and_solve`):
    /// what an insertion into a full store does.
    fn replace_sample(
        &mut self,
        victim: usize,
        x: &[f64],
        y: f64,
        time: i64,
    ) -> Result<usize, GpError> {
        self.check_index(victim)?;
        let (mut l, mut diag) = self.covariances(x, time);
        l.remove(victim);
        self.remove_sample_row(victim);
        if self
            .factor
            .remove_and_solve(victim, &mut self.z, &mut l)
            .is_err()
        {
            // Rebuilt with what the samples now are; the jitter may have grown.
            self.diagnostics.jitter_escalations += 1;
            self.refactorise(self.factor.jitter)?;
            (l, diag) = self.covariances(x, time);
            self.factor.solve_lower(&mut l);
        }
        let id = self.next_id;
        self.next_id += 1;
        self.clock += 1;
        let tags = Tags {
            count: 1,
            id,
            stamp: self.clock,
            time,
        };
        self.push_solved(x, y, tags, &l, diag)
    }

    fn drop_last_sample(&mut self) {
        let n = self.len() - 1;
        self.samples.truncate(n);
        // Rare (a failed insertion): built again when an eviction asks.
        self.nearest_keys = None;
    }

    /// Take sample `index` out of the samples (and the nearest keys), not
    /// the factor.
    fn remove_sample_row(&mut self, index: usize) {
        let id = self.samples.ids[index];
        self.samples.remove(index);
        if let Some(keys) = self.nearest_keys.as_mut() {
            keys.removed(&self.hyper.kernel, &self.samples, index, id);
        }
    }

    /// Change the target of sample `index` (O(N^2)).
    pub fn set_target(&mut self, index: usize, y: f64) -> Result<(), GpError> {
        self.check_index(index)?;
        check_finite("target", &[y])?;
        let delta = y - self.samples.targets[index];
        self.samples.targets[index] = y;
        // z = L^-1 r changes by delta * L^-1 e_index, which is zero above index.
        let n = self.len();
        let mut e = vec![0.0; n - index];
        e[0] = delta;
        self.factor.solve_lower_from(index, &mut e);
        for (z, de) in self.z[index..].iter_mut().zip(&e) {
            *z += de;
        }
        self.refresh_alpha();
        Ok(())
    }

    /// Replace every target at once (O(N^2): one pass over the factor, which
    /// stays as it is since the inputs do not change).
    pub fn set_targets(&mut self, targets: &[f64]) -> Result<(), GpError> {
        if targets.len() != self.len() {
            return Err(GpError::Dimension {
                expected: self.len(),
                got: targets.len(),
            });
        }
        check_finite("target", targets)?;
        self.samples.targets.copy_from_slice(targets);
        self.recompute_weights();
        Ok(())
    }

    fn check_index(&self, index: usize) -> Result<(), GpError> {
        if index >= self.len() {
            return Err(GpError::NoSuchSample {
                index,
                samples: self.len(),
            });
        }
        Ok(())
    }

    /// Remove sample `index` (O(N^2): a rank-one update of the factor's trailing block).
    pub fn remove(&mut self, index: usize) -> Result<(), GpError> {
        self.check_index(index)?;
        self.remove_sample_row(index);
        if self.factor.remove_with(index, &mut self.z).is_err() {
            self.diagnostics.jitter_escalations += 1;
            self.refactorise(self.factor.jitter)?;
        } else {
            self.refresh_alpha();
        }
        Ok(())
    }

    /// Index of the sample nearest to `x` in the scaled merge metric, and its distance.
    pub fn nearest(&self, x: &[f64]) -> Option<(usize, f64)> {
        let scale = &self.store.input_scale;
        let mut best: Option<(usize, f64)> = None;
        for (i, t) in self
            .samples
            .inputs
            .chunks_exact(self.samples.dim)
            .enumerate()
        {
            let sq: f64 = t
                .iter()
                .zip(x)
                .enumerate()
                .map(|(j, (a, b))| {
                    let s = scale.get(j).copied().unwrap_or(1.0);
                    ((a - b) / s).powi(2)
                })
                .sum();
            if best.is_none_or(|(_, b)| sq < b) {
                best = Some((i, sq));
            }
        }
        best.map(|(i, sq)| (i, sq.sqrt()))
    }

    /// Add a sample the way the learner does: merged into a near neighbour
    /// (count-weighted mean of targets), or added, evicting the least recently
    /// updated sample when the budget is full.
    pub fn insert(&mut self, x: &[f64], y: f64) -> Result<Insertion, GpError> {
        self.insert_at(x, y, -1)
    }

    /// [`Gp::insert`] of a sample observed at step `time` (see [`Gp::add_at`]);
    /// a merged sample keeps the step it had.
    pub fn insert_at(&mut self, x: &[f64], y: f64, time: i64) -> Result<Insertion, GpError> {
        self.check_point(x)?;
        check_finite("target", &[y])?;
        if let Some((index, distance)) = self.nearest(x) {
            if distance < self.store.merge_distance {
                let count = self.samples.counts[index];
                let merged =
                    (f64::from(count) * self.samples.targets[index] + y) / f64::from(count + 1);
                self.set_target(index, merged)?;
                self.samples.counts[index] = count + 1;
                self.clock += 1;
                self.samples.stamps[index] = self.clock;
                self.diagnostics.merges += 1;
                return Ok(Insertion::Merged {
                    index,
                    count: count + 1,
                });
            }
        }
        match self.store.budget {
            Some(budget) if self.len() >= budget => {
                let victim = self.eviction_victim();
                let evicted_id = self.samples.ids[victim];
                self.diagnostics.evictions += 1;
                let index = self.replace_sample(victim, x, y, time)?;
                Ok(Insertion::AddedEvicting { index, evicted_id })
            }
            _ => Ok(Insertion::Added {
                index: self.add_at(x, y, time)?,
            }),
        }
    }

    /// The sample an eviction removes (see [`StoreOptions::evict_among`]):
    /// O(N) to find the k least recently updated, then for each the
    /// kernel's [`Kernel::strongest_correlation`] with any other sample,
    /// read from the nearest keys the edits keep (`nearest.rs`). Ties go to
    /// the less recently updated. The store must not be empty.
    fn eviction_victim(&mut self) -> usize {
        let n = self.len();
        let stamps = &self.samples.stamps;
        let by_age = |&i: &usize| (stamps[i], i);
        let k = self.store.evict_among.clamp(1, n);
        if k == 1 || n < 2 {
            // The sliding store: no scan beyond the stamps.
            return (0..n).min_by_key(by_age).unwrap_or(0);
        }
        let mut oldest: Vec<usize> = (0..n).collect();
        if k < n {
            oldest.select_nth_unstable_by_key(k - 1, by_age);
            oldest.truncate(k);
        }
        oldest.sort_unstable_by_key(by_age);
        let kernel = &self.hyper.kernel;
        let samples = &self.samples;
        let keys = self
            .nearest_keys
            .get_or_insert_with(|| NearestKeys::build(kernel, samples));
        let mut best = (oldest[0], f64::NEG_INFINITY);
        // Compared as correlations, not keys: two keys that round to one
        // correlation are a tie, and a tie goes to the less recently updated.
        for &i in &oldest {
            let correlation = kernel.correlation_of_key(keys.key(i));
            if correlation > best.1 {
                best = (i, correlation);
            }
        }
        best.0
    }

    /// Predictive mean at `x` (O(N)).
    pub fn predict_mean(&self, x: &[f64]) -> Result<f64, GpError> {
        self.check_point(x)?;
        Ok(self.hyper.mean
            + self
                .hyper
                .kernel
                .weighted_sum(&self.samples.inputs, x, self.alpha()))
    }

    /// Predictive means at the rows of `xs` (row-major), into `out` (O(N M)).
    pub fn predict_mean_batch(&self, xs: &[f64], out: &mut [f64]) -> Result<(), GpError> {
        if xs.len() != out.len() * self.samples.dim {
            return Err(GpError::Dimension {
                expected: out.len() * self.samples.dim,
                got: xs.len(),
            });
        }
        check_finite("input", xs)?;
        let alpha = self.alpha();
        for (o, x) in out.iter_mut().zip(xs.chunks_exact(self.samples.dim)) {
            *o = self.hyper.mean
                + self
                    .hyper
                    .kernel
                    .weighted_sum(&self.samples.inputs, x, alpha);
        }
        Ok(())
    }

    /// Predictive means at `count` points that share every coordinate of `x`
    /// but `axis`, which runs `start, start + step, ...`: the learner's
    /// candidate actions in one state. Kernels may exploit the structure
    /// ([`SquaredExponentialArd`](crate::SquaredExponentialArd) needs O(N)
    /// exponentials instead of O(N count)).
    pub fn predict_mean_on_grid(
        &self,
        x: &[f64],
        axis: usize,
        start: f64,
        step: f64,
        out: &mut [f64],
    ) -> Result<(), GpError> {
        self.grid_sum(x, axis, start, step, self.alpha(), out)?;
        for o in out.iter_mut() {
            *o += self.hyper.mean;
        }
        Ok(())
    }

    /// `sum_i k(x_c, x_i)` over the samples at the grid points of
    /// [`Gp::predict_mean_on_grid`]: how much data lies near each point, in
    /// O(N) like the mean (an exact variance costs O(N^2) per point).
    pub fn kernel_mass_on_grid(
        &self,
        x: &[f64],
        axis: usize,
        start: f64,
        step: f64,
        out: &mut [f64],
    ) -> Result<(), GpError> {
        self.grid_sum(x, axis, start, step, &vec![1.0; self.len()], out)
    }

    /// `out[c] = sum_i weights_i k(x_c, x_i)` on the grid, checked.
    fn grid_sum(
        &self,
        x: &[f64],
        axis: usize,
        start: f64,
        step: f64,
        weights: &[f64],
        out: &mut [f64],
    ) -> Result<(), GpError> {
        self.check_point(x)?;
        check_finite("grid start", &[start, step])?;
        if axis >= self.samples.dim {
            return Err(GpError::Dimension {
                expected: self.samples.dim,
                got: axis + 1,
            });
        }
        out.fill(0.0);
        self.hyper.kernel.weighted_sum_on_grid(
            &self.samples.inputs,
            x,
            axis,
            start,
            step,
            weights,
            out,
        );
        Ok(())
    }

    /// Predictive mean and variances at `x` (O(N^2): one triangular solve).
    pub fn predict(&self, x: &[f64]) -> Result<Prediction, GpError> {
        self.check_point(x)?;
        let mut k = vec![0.0; self.len()];
        self.hyper.kernel.cross(&self.samples.inputs, x, &mut k);
        let mean = self.hyper.mean + k.iter().zip(self.alpha()).map(|(a, b)| a * b).sum::<f64>();
        self.factor.solve_lower(&mut k);
        let variance = (self.hyper.kernel.diag(x) - k.iter().map(|v| v * v).sum::<f64>()).max(0.0);
        Ok(Prediction {
            mean,
            variance,
            variance_with_noise: variance + self.observation_noise(),
        })
    }

    /// [`Gp::predict`] at every row of `xs` (row-major, `dim` values per
    /// point), the triangular solves done for a block of points at a time.
    pub fn predict_batch(&self, xs: &[f64]) -> Result<Vec<Prediction>, GpError> {
        let dim = self.samples.dim;
        if !xs.len().is_multiple_of(dim) {
            return Err(GpError::Dimension {
                expected: dim,
                got: xs.len() % dim,
            });
        }
        for x in xs.chunks(dim) {
            self.check_point(x)?;
        }
        let n = self.len();
        let mut predictions = Vec::with_capacity(xs.len() / dim);
        // Points per block: the block of cross-covariances is n x BLOCK
        // (4 MB at n = 2000), enough for the blocked solve to pay off.
        const BLOCK: usize = 256;
        let mut k = Vec::new();
        for block in xs.chunks(dim * BLOCK) {
            let points = block.len() / dim;
            k.clear();
            k.resize(n * points, 0.0);
            if n > 0 {
                for (x, column) in block.chunks(dim).zip(k.chunks_mut(n)) {
                    self.hyper.kernel.cross(&self.samples.inputs, x, column);
                }
            }
            let means: Vec<f64> = if n == 0 {
                vec![self.hyper.mean; points]
            } else {
                let weights = self.alpha();
                k.chunks(n)
                    .map(|column| {
                        self.hyper.mean
                            + column.iter().zip(weights).map(|(a, b)| a * b).sum::<f64>()
                    })
                    .collect()
            };
            if n > 0 {
                self.factor.solve_lower_columns(&mut k, points);
            }
            for (p, x) in block.chunks(dim).enumerate() {
                let explained = if n > 0 {
                    k[p * n..(p + 1) * n].iter().map(|v| v * v).sum::<f64>()
                } else {
                    0.0
                };
                let variance = (self.hyper.kernel.diag(x) - explained).max(0.0);
                predictions.push(Prediction {
                    mean: means[p],
                    variance,
                    variance_with_noise: variance + self.observation_noise(),
                });
            }
        }
        Ok(predictions)
    }

    /// The log marginal likelihood of the samples under the current hyperparameters.
    pub fn log_marginal_likelihood(&self) -> f64 {
        let n = self.len() as f64;
        -0.5 * self.z.iter().map(|v| v * v).sum::<f64>()
            - self.factor.half_log_det()
            - 0.5 * n * (2.0 * std::f64::consts::PI).ln()
    }

    /// The prior mean a fit would choose under the current kernel and noise.
    pub fn fitted_mean(&self) -> f64 {
        match self.tuning.mean {
            MeanTuning::Fixed => self.hyper.mean,
            MeanTuning::TargetMean => {
                crate::fit::target_mean(&self.samples.targets, self.hyper.mean)
            }
            MeanTuning::Fitted => profiled_mean(&self.factor, &self.samples.targets),
        }
    }

    /// Build a model sharing this one's samples and ids with other hyperparameters.
    pub(crate) fn rebuilt_with(&self, hyper: Hyperparameters<K>) -> Result<Self, GpError> {
        let mut gp = Gp {
            hyper,
            factor: Factor::empty(),
            z: Vec::new(),
            alpha: OnceLock::new(),
            nearest_keys: None,
            ..self.clone_data()
        };
        gp.refactorise(0.0)?;
        Ok(gp)
    }

    /// The samples and settings without the factor (cheap to send to a fitting thread).
    pub(crate) fn clone_data(&self) -> Gp<K> {
        Gp {
            hyper: self.hyper.clone(),
            tuning: self.tuning.clone(),
            store: self.store.clone(),
            samples: self.samples.clone(),
            next_id: self.next_id,
            clock: self.clock,
            factor: Factor::empty(),
            z: Vec::new(),
            alpha: OnceLock::new(),
            nearest_keys: None,
            diagnostics: self.diagnostics,
        }
    }

    /// Bring `self`'s samples into `fitted` (a model of an older snapshot of
    /// them, with new hyperparameters) by O(N^2) edits, and take it over.
    pub(crate) fn take_over(&mut self, mut fitted: Gp<K>) -> Result<(), GpError> {
        let live = index_by_id(&self.samples.ids);
        let changes = fitted
            .samples
            .ids
            .iter()
            .filter(|id| !live.contains_key(id))
            .count()
            + self.len().saturating_sub(fitted.len());
        if changes > self.len() / 4 + 8 {
            // Too much has changed: one factorisation is cheaper than the edits.
            *self = self.rebuilt_with(fitted.hyper.clone())?;
            return Ok(());
        }
        for i in (0..fitted.len()).rev() {
            if !live.contains_key(&fitted.samples.ids[i]) {
                fitted.remove(i)?;
            }
        }
        let old = index_by_id(&fitted.samples.ids);
        for i in 0..self.len() {
            let (id, y) = (self.samples.ids[i], self.samples.targets[i]);
            match old.get(&id) {
                Some(&j) => {
                    if fitted.samples.targets[j] != y {
                        fitted.set_target(j, y)?;
                    }
                    fitted.samples.counts[j] = self.samples.counts[i];
                    fitted.samples.stamps[j] = self.samples.stamps[i];
                }
                None => {
                    let x = self.input(i).to_vec();
                    fitted.push_sample(
                        &x,
                        y,
                        self.samples.counts[i],
                        id,
                        self.samples.stamps[i],
                        self.samples.times[i],
                    )?;
                }
            }
        }
        fitted.next_id = self.next_id;
        fitted.clock = self.clock;
        fitted.store = self.store.clone();
        fitted.tuning = self.tuning.clone();
        let factorisations = self.diagnostics.factorisations + 1;
        fitted.diagnostics = Diagnostics {
            factorisations,
            ..self.diagnostics
        };
        *self = fitted;
        Ok(())
    }
}
