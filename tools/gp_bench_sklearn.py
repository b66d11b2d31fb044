#!/usr/bin/env python3
"""Time scikit-learn's GP fit on the data blimp-gp's fit is timed on.

    pip install scikit-learn==1.9.1 numpy
    python3 tools/gp_bench_sklearn.py /tmp/gp-bench 500 1000 2000
    cargo run --release -p blimp-gp --example fit_csv -- /tmp/gp-bench 500 1000 2000

The first command writes DIR/N.csv (columns d, v, a, q: synthetic Q-samples
shaped like the learner's, the same formula as `blimp bench`) and prints
sklearn's fit time and log marginal likelihood; the second fits the same
files with blimp-gp from the same starting hyperparameters.
Kernel: ConstantKernel(10) * RBF([0.5, 0.2, 0.4]) + WhiteKernel(0.05), bounds
1e-3..1e3 (noise 1e-4..1e3), no restarts; targets centred on their mean (the
Rust side uses MeanTuning::TargetMean, which is the same thing).
"""
import pathlib
import sys
import time

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel


def data(n, seed):
    rng = np.random.default_rng(seed)
    d = rng.uniform(-2.0, 2.3, n)
    v = rng.uniform(-0.4, 0.4, n)
    a = rng.uniform(-0.8, 0.8, n)
    q = -6.0 * np.abs(d) - 2.0 * (d + 2.0 * v) * a + 0.1 * rng.uniform(-1.0, 1.0, n)
    return np.column_stack([d, v, a]), q


def main():
    out = pathlib.Path(sys.argv[1])
    out.mkdir(parents=True, exist_ok=True)
    for n in map(int, sys.argv[2:]):
        x, y = data(n, n)
        np.savetxt(out / f"{n}.csv", np.column_stack([x, y]), delimiter=",", header="d,v,a,q", comments="")
        kernel = ConstantKernel(10.0, (1e-3, 1e3)) * RBF([0.5, 0.2, 0.4], (1e-3, 1e3)) + WhiteKernel(0.05, (1e-4, 1e3))
        gp = GaussianProcessRegressor(kernel, alpha=0.0, n_restarts_optimizer=0)
        start = time.perf_counter()
        gp.fit(x, y - y.mean())
        seconds = time.perf_counter() - start
        print(f"sklearn N = {n}: fit {seconds * 1e3:.1f} ms, lml {gp.log_marginal_likelihood_value_:.4f}, kernel {gp.kernel_}")


if __name__ == "__main__":
    main()
