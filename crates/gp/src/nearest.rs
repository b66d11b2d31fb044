//! Each stored sample's nearest other sample by the kernel's redundancy key
//! ([`Kernel::redundancy_keys`]), kept across the store's edits, so that an
//! eviction among the `k` least recently updated reads `k` keys instead of
//! scanning `k` rows against all `N` (at the default 256 of 1,000 that scan
//! was a quarter of a learning second at the full store). It gives the keys
//! the scan gives, to the bit: the minimum of the same symmetric keys.
//!
//! Built the first time an eviction asks, then kept: a new sample costs one
//! row of keys (`O(N)`), a removed one a rescan of the samples it was nearest
//! to. The model drops it whenever the kernel changes.

use crate::kernel::Kernel;
use crate::samples::Samples;

/// A sample's nearest other sample: its key, and the partner's id.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Entry {
    /// Smallest key to any other sample (plus infinity for none).
    key: f64,
    /// The id of the sample at that key (`None` with no other sample).
    partner: Option<u64>,
}

/// The nearest-sample keys, one entry per stored sample, in the store's order.
#[derive(Debug, Clone, Default, PartialEq)]
pub(crate) struct NearestKeys {
    entries: Vec<Entry>,
}

impl NearestKeys {
    /// The keys of `samples` under `kernel`, from scratch (`O(N^2)`).
    pub(crate) fn build<K: Kernel>(kernel: &K, samples: &Samples) -> NearestKeys {
        let n = samples.len();
        let mut keys = vec![0.0; n];
        let entries = (0..n)
            .map(|i| {
                kernel.redundancy_keys(&samples.inputs, samples.input(i), &mut keys);
                nearest_of(i, &keys, &samples.ids)
            })
            .collect();
        NearestKeys { entries }
    }

    /// The smallest key of sample `i` to any other.
    pub(crate) fn key(&self, i: usize) -> f64 {
        self.entries.get(i).map_or(f64::INFINITY, |e| e.key)
    }

    /// Number of entries (the store's samples when current).
    #[cfg(test)]
    pub(crate) fn len(&self) -> usize {
        self.entries.len()
    }

    /// The last of `samples` was just appended: its keys to every other
    /// sample may make it their nearest.
    pub(crate) fn pushed<K: Kernel>(&mut self, kernel: &K, samples: &Samples) {
        let Some(last) = samples.len().checked_sub(1) else {
            return;
        };
        let mut keys = vec![0.0; samples.len()];
        kernel.redundancy_keys(&samples.inputs, samples.input(last), &mut keys);
        let id = samples.ids[last];
        for (entry, key) in self.entries.iter_mut().zip(&keys) {
            if *key < entry.key {
                *entry = Entry {
                    key: *key,
                    partner: Some(id),
                };
            }
        }
        self.entries.push(nearest_of(last, &keys, &samples.ids));
    }

    /// Sample `index`, whose id was `removed_id`, was just removed from
    /// `samples`: the samples it was nearest to look again.
    pub(crate) fn removed<K: Kernel>(
        &mut self,
        kernel: &K,
        samples: &Samples,
        index: usize,
        removed_id: u64,
    ) {
        if index < self.entries.len() {
            self.entries.remove(index);
        }
        // Most evictions leave no sample without its nearest: no buffer then.
        let mut keys = Vec::new();
        for i in 0..self.entries.len() {
            if self.entries[i].partner == Some(removed_id) {
                keys.resize(samples.len(), 0.0);
                kernel.redundancy_keys(&samples.inputs, samples.input(i), &mut keys);
                self.entries[i] = nearest_of(i, &keys, &samples.ids);
            }
        }
    }
}

/// Sample `i`'s entry from its keys to every sample (its own left out).
fn nearest_of(i: usize, keys: &[f64], ids: &[u64]) -> Entry {
    let mut best = Entry {
        key: f64::INFINITY,
        partner: None,
    };
    for (j, (key, id)) in keys.iter().zip(ids).enumerate() {
        // `f64::min` of the scan, as `Kernel::strongest_correlation` folds
        // it: the same keys give the same minimum whatever their order.
        if j != i && *key < best.key {
            best = Entry {
                key: *key,
                partner: Some(*id),
            };
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::SquaredExponentialArd;
    use proptest::prelude::*;

    /// One edit of the store.
    #[derive(Debug, Clone)]
    enum Edit {
        /// Append a sample at these grid coordinates (a coarse grid, so
        /// duplicates and ties happen).
        Push([u8; 3]),
        /// Remove the sample at this index, modulo the length.
        Remove(usize),
    }

    fn edit() -> impl Strategy<Value = Edit> {
        prop_oneof![
            3 => prop::array::uniform3(0u8..6).prop_map(Edit::Push),
            1 => (0usize..1000).prop_map(Edit::Remove),
        ]
    }

    proptest! {
        /// Kept across pushes and removals, every sample's key is the one a
        /// scan from scratch finds, to the bit, and its partner is a stored
        /// sample at that key.
        #[test]
        fn the_kept_keys_are_those_of_a_scan(edits in prop::collection::vec(edit(), 1..80)) {
            let kernel = SquaredExponentialArd::new(2.0, vec![0.5, 0.2, 1.5]);
            let mut samples = Samples::new(3);
            let mut nearest = NearestKeys::default();
            let mut next_id = 0;
            for e in edits {
                match e {
                    Edit::Push(cell) => {
                        let x: Vec<f64> = cell.iter().map(|c| f64::from(*c) * 0.3 - 0.7).collect();
                        samples.push(&x, 0.0, 1, next_id, next_id, -1);
                        next_id += 1;
                        nearest.pushed(&kernel, &samples);
                    }
                    Edit::Remove(i) if !samples.is_empty() => {
                        let i = i % samples.len();
                        let id = samples.ids[i];
                        samples.remove(i);
                        nearest.removed(&kernel, &samples, i, id);
                    }
                    Edit::Remove(_) => {}
                }
                let scan = NearestKeys::build(&kernel, &samples);
                prop_assert_eq!(nearest.len(), samples.len());
                for i in 0..samples.len() {
                    prop_assert_eq!(nearest.key(i).to_bits(), scan.key(i).to_bits());
                    prop_assert_eq!(
                        kernel.correlation_of_key(nearest.key(i)).to_bits(),
                        kernel.strongest_correlation(&samples.inputs, i).to_bits()
                    );
                    if let Some(partner) = nearest.entries[i].partner {
                        let j = samples.ids.iter().position(|id| *id == partner);
                        prop_assert!(j.is_some_and(|j| j != i));
                        let mut keys = vec![0.0; samples.len()];
                        kernel.redundancy_keys(&samples.inputs, samples.input(i), &mut keys);
                        prop_assert_eq!(keys[j.unwrap_or(0)].to_bits(), nearest.key(i).to_bits());
                    } else {
                        prop_assert_eq!(samples.len(), 1);
                    }
                }
            }
        }
    }
}
