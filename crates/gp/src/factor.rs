//! The Cholesky factor `L L' = K + S + (sigma_n^2 + jitter) I` and its O(N^2)
//! edits (`S` the noise samples share, [`crate::SharedNoise`], if any).
//!
//! Full factorisations and triangular solves are faer's. Growing the factor by
//! a row, and removing a row and column (Givens rotations of the trailing
//! block, shifted as they are written), are written here: they are the
//! online operations that keep every sample change O(N^2).
//!
//! The factor lives in the top-left `n x n` block of a larger matrix, whose
//! capacity doubles when full, so adding a sample does not reallocate.

use faer::dyn_stack::{MemBuffer, MemStack};
use faer::linalg::cholesky::llt::factor::{cholesky_in_place, cholesky_in_place_scratch};
use faer::linalg::triangular_solve::{
    solve_lower_triangular_in_place, solve_upper_triangular_in_place,
};
use faer::{Mat, MatMut, MatRef, Par};

use crate::shared_noise::Shared;
use crate::{GpError, Kernel};

/// Relative jitters tried, in order, when a factorisation fails: multiples of
/// the mean diagonal. The first is none at all; the last (1e-4) still changes
/// predictions far less than any noise level a fit allows.
const JITTER_LADDER: [f64; 6] = [0.0, 1e-12, 1e-10, 1e-8, 1e-6, 1e-4];

#[derive(Debug, Clone)]
pub(crate) struct Factor {
    storage: Mat<f64>,
    n: usize,
    /// Jitter added to the diagonal beyond the noise, absolute.
    pub(crate) jitter: f64,
}

/// Parallelism for a Cholesky factorisation. Measured on the 2-core target
/// (`examples/profile_fit.rs`): two threads were slower at N = 1000 (16.8 vs
/// 11.4 ms) and faster at N = 2000 (70 vs 80 ms).
pub(crate) fn factor_par(n: usize) -> Par {
    if n >= 1500 {
        Par::rayon(0)
    } else {
        Par::Seq
    }
}

/// Parallelism for a triangular inverse (twice the flops of a factorisation,
/// so threads pay off earlier).
pub(crate) fn inverse_par(n: usize) -> Par {
    if n >= 1000 {
        Par::rayon(0)
    } else {
        Par::Seq
    }
}

/// Below this many samples, the likelihood gradient's O(N^2) loop runs
/// faster on one thread than on rayon's.
pub(crate) const PARALLEL_LOOP_MIN: usize = 256;

fn fill_covariance<K: Kernel>(
    mut out: MatMut<'_, f64>,
    kernel: &K,
    inputs: &[f64],
    diagonal_add: f64,
    shared: Option<Shared<'_>>,
) {
    let d = kernel.input_dim();
    let n = out.nrows();
    let fill = |j: usize, mut col: faer::ColMut<'_, f64>| {
        let xj = &inputs[j * d..(j + 1) * d];
        let mut column = vec![0.0; n - j];
        kernel.cross(&inputs[j * d..n * d], xj, &mut column);
        for (i, v) in column.iter().enumerate() {
            col[j + i] = *v;
        }
        col[j] = kernel.diag(xj) + diagonal_add;
    };
    // Sequential on purpose: filling columns on rayon's pool while faer's
    // parallel factorisation wanted the same two cores made the whole
    // evaluation slower (measured with examples/profile_fit.rs).
    for (j, col) in out.as_mut().col_iter_mut().enumerate() {
        fill(j, col);
    }
    if let Some(shared) = shared {
        let variance = shared.noise.variance;
        for i in 0..n {
            out[(i, i)] += variance * shared.diagonal(i);
        }
        shared.for_each_correlated_pair(|i, j, rho| out[(i, j)] += variance * rho);
    }
}

impl Factor {
    pub(crate) fn empty() -> Factor {
        Factor {
            storage: Mat::zeros(0, 0),
            n: 0,
            jitter: 0.0,
        }
    }

    /// Factorise from scratch, escalating jitter until it succeeds.
    pub(crate) fn build<K: Kernel>(
        kernel: &K,
        noise_variance: f64,
        shared: Option<Shared<'_>>,
        inputs: &[f64],
        min_jitter: f64,
    ) -> Result<Factor, GpError> {
        let d = kernel.input_dim();
        let n = inputs.len() / d;
        let capacity = n.next_power_of_two().max(16);
        let mut storage = Mat::zeros(capacity, capacity);
        let scale = kernel.diag(inputs.get(..d).unwrap_or(&[])).abs() + noise_variance;
        let par = factor_par(n);
        let mut buffer =
            MemBuffer::new(cholesky_in_place_scratch::<f64>(n, par, Default::default()));
        let mut tried = 0.0;
        for relative in JITTER_LADDER {
            let jitter = (relative * scale).max(min_jitter);
            if jitter < tried {
                continue;
            }
            tried = jitter;
            let mut block = storage.as_mut().submatrix_mut(0, 0, n, n);
            fill_covariance(
                block.as_mut(),
                kernel,
                inputs,
                noise_variance + jitter,
                shared,
            );
            let ok = cholesky_in_place(
                block,
                Default::default(),
                par,
                MemStack::new(&mut buffer),
                Default::default(),
            )
            .is_ok();
            if ok {
                return Ok(Factor { storage, n, jitter });
            }
        }
        Err(GpError::NotPositiveDefinite {
            samples: n,
            jitter: tried,
        })
    }

    pub(crate) fn l(&self) -> MatRef<'_, f64> {
        self.storage.as_ref().submatrix(0, 0, self.n, self.n)
    }

    /// `x <- L^-1 x`.
    pub(crate) fn solve_lower(&self, x: &mut [f64]) {
        let n = self.n;
        solve_lower_triangular_in_place(
            self.l(),
            MatMut::from_column_major_slice_mut(x, n, 1),
            // Measured: a solve is memory-bound (~22 GB/s, 0.73 ms at N = 2000
            // on one core); two threads made it slower, not faster.
            Par::Seq,
        );
    }

    /// `X <- L^-1 X` for the `columns` column-major columns of `x` at once:
    /// a blocked solve that reads `L` once for all of them, where a solve
    /// per column reads it per column (predictions with variances at many
    /// points: 9x faster than column by column at N = 2000, BENCHMARKS.md).
    pub(crate) fn solve_lower_columns(&self, x: &mut [f64], columns: usize) {
        let n = self.n;
        solve_lower_triangular_in_place(
            self.l(),
            MatMut::from_column_major_slice_mut(x, n, columns),
            factor_par(n),
        );
    }

    /// `x <- L^-T x`.
    pub(crate) fn solve_upper(&self, x: &mut [f64]) {
        let n = self.n;
        solve_upper_triangular_in_place(
            self.l().transpose(),
            MatMut::from_column_major_slice_mut(x, n, 1),
            // Measured: a solve is memory-bound (~22 GB/s, 0.73 ms at N = 2000
            // on one core); two threads made it slower, not faster.
            Par::Seq,
        );
    }

    /// Solve with the trailing block `L[from.., from..]` only: `x <- L[from..,from..]^-1 x`.
    pub(crate) fn solve_lower_from(&self, from: usize, x: &mut [f64]) {
        let m = self.n - from;
        solve_lower_triangular_in_place(
            self.storage.as_ref().submatrix(from, from, m, m),
            MatMut::from_column_major_slice_mut(x, m, 1),
            Par::Seq,
        );
    }

    /// `sum_i ln L_ii`, half the log-determinant of the covariance.
    pub(crate) fn half_log_det(&self) -> f64 {
        (0..self.n).map(|i| self.storage[(i, i)].ln()).sum()
    }

    /// Append a row: `l` solves `L l = k` for the new point's covariances `k`,
    /// and `diagonal^2 = k(x, x) + noise + jitter - l'l` must be positive.
    pub(crate) fn push(&mut self, l: &[f64], diagonal: f64) {
        let n = self.n;
        if n + 1 > self.storage.nrows() {
            let capacity = (2 * self.storage.nrows()).max(16);
            let mut grown = Mat::zeros(capacity, capacity);
            for j in 0..n {
                grown.col_as_slice_mut(j)[j..n]
                    .copy_from_slice(&self.storage.col_as_slice(j)[j..n]);
            }
            self.storage = grown;
        }
        for (j, v) in l.iter().enumerate() {
            self.storage[(n, j)] = *v;
        }
        self.storage[(n, n)] = diagonal;
        self.n += 1;
    }

    /// Remove sample `i`: the factor of the covariance without row and
    /// column `i`, and `z = L^-1 r` brought along for the remaining rows
    /// (`z` loses its entry `i`).
    ///
    /// `[L11 0 0; l21 l22 0; L31 l32 L33]` becomes `[L11 0; L31 L33']` with
    /// `L33' L33'^T = L33 L33^T + l32 l32^T`: Givens rotations of each
    /// column of `L33` against `w = l32`, which zero `w` as they go. The
    /// same rotations turn `[z3; z2]` into `z3'` (`L33' z3' = L33 z3 + l32
    /// z2`, the rows below `i` of `L z = r` less the removed column), and each
    /// updated column is written one column left and one row up, where the
    /// factor without row and column `i` keeps it. One pass over the
    /// trailing block does the update, the shift and `z`; with faer's rank
    /// update, a shift and a fresh solve for `z` it was three, and this is
    /// the cost of every eviction at the full budget (hand-written for that
    /// reason: 2.1 ms of 3.3 ms per return at N = 2000, BENCHMARKS.md).
    pub(crate) fn remove_with(&mut self, i: usize, z: &mut Vec<f64>) -> Result<(), GpError> {
        self.remove_solving(i, z, None)
    }

    /// [`Factor::remove_with`], and in the same pass the forward solve of
    /// the factor without sample `i` against `k` (the covariances of a
    /// sample about to be appended, `i`'s entry already left out): `k`
    /// becomes `l` with `L' l = k`, what [`Factor::push`] takes. Each column
    /// of the new factor is used by the solve as soon as it is written,
    /// while it is still in cache, so an eviction and the insertion after
    /// it read the factor from memory once instead of twice: at the full
    /// budget of 2,000 samples the factor (16 MB) is twice the size of a
    /// typical L3 cache, and both are memory-bound.
    pub(crate) fn remove_and_solve(
        &mut self,
        i: usize,
        z: &mut Vec<f64>,
        k: &mut [f64],
    ) -> Result<(), GpError> {
        if k.len() + 1 != self.n {
            return Err(GpError::Dimension {
                expected: self.n.saturating_sub(1),
                got: k.len(),
            });
        }
        self.remove_solving(i, z, Some(k))
    }

    fn remove_solving(
        &mut self,
        i: usize,
        z: &mut Vec<f64>,
        mut k: Option<&mut [f64]>,
    ) -> Result<(), GpError> {
        let n = self.n;
        if i >= n || z.len() != n {
            return Err(GpError::Dimension {
                expected: n,
                got: z.len().max(i + 1),
            });
        }
        let not_definite = GpError::NotPositiveDefinite {
            samples: n - 1,
            jitter: self.jitter,
        };
        let mut w: Vec<f64> = self.storage.col_as_slice(i)[i + 1..n].to_vec();
        let mut zeta = z[i];
        // Columns before i: the rows below i move up by one; the solve
        // then takes the column as it is.
        for j in 0..i {
            let col = self.storage.col_as_slice_mut(j);
            col.copy_within(i + 1..n, i);
            if let Some(k) = k.as_deref_mut() {
                solve_step(j, &col[j..n - 1], k).ok_or_else(|| not_definite.clone())?;
            }
        }
        for (j, zj) in z.iter_mut().enumerate().skip(i + 1) {
            // Column j of L33 from its diagonal down, against w's same rows,
            // read from column j and written one column left and one row up.
            let k_index = j - i - 1;
            let (left, right) = self.storage.two_cols_mut(j - 1, j);
            // An owned matrix's columns are contiguous (faer's own
            // `col_as_slice` relies on it); were one not, the caller
            // refactorises, as after any failed edit.
            let (Some(left), Some(right)) = (left.try_as_col_major_mut(), right.try_as_col_major())
            else {
                return Err(not_definite);
            };
            let col = &right.as_slice()[j..n];
            let out = &mut left.as_slice_mut()[j - 1..n - 1];
            let tail = &mut w[k_index..];
            let (a, b) = (col[0], tail[0]);
            let r = a.hypot(b);
            if !(r.is_finite() && r > 0.0) {
                return Err(not_definite);
            }
            let (c, s) = (a / r, b / r);
            for ((o, x), y) in out.iter_mut().zip(col).zip(tail.iter_mut()) {
                let (x0, y0) = (*x, *y);
                *o = c * x0 + s * y0;
                *y = c * y0 - s * x0;
            }
            let z0 = *zj;
            *zj = c * z0 + s * zeta;
            zeta = c * zeta - s * z0;
            if let Some(k) = k.as_deref_mut() {
                solve_step(j - 1, out, k).ok_or_else(|| not_definite.clone())?;
            }
        }
        z.remove(i);
        self.n -= 1;
        Ok(())
    }
}

/// One column of a forward substitution `L l = k` done in place on `k`:
/// `column` is column `j` of `L` from its diagonal down. `None` if the
/// diagonal is not positive.
#[inline]
fn solve_step(j: usize, column: &[f64], k: &mut [f64]) -> Option<()> {
    let (&diagonal, below) = column.split_first()?;
    // Positive and not NaN.
    if diagonal.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let l_j = k[j] / diagonal;
    k[j] = l_j;
    for (kr, lr) in k[j + 1..].iter_mut().zip(below) {
        *kr -= lr * l_j;
    }
    Some(())
}
