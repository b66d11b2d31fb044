#!/usr/bin/env python3
"""Reference values for blimp-gp from scikit-learn's GaussianProcessRegressor.

Writes crates/gp/tests/fixtures/sklearn.json, which the Rust tests read (so
they need no Python). Rerun after changing the data sets:

    pip install scikit-learn==1.9.1 numpy
    python3 tools/gp_fixtures.py

Each case is a random 3-D data set (the learner's inputs are (d, v, a)) with
targets from a smooth function plus noise. For fixed hyperparameters it records
predictions, predictive standard deviations (which, with a WhiteKernel,
include the noise) and the log marginal likelihood; then it fits the same
kernel with sklearn's own optimiser (L-BFGS-B in log space, bounds 1e-5..1e5,
restarts as listed) and records the fitted hyperparameters and their LML.
Prior mean: zero (normalize_y=False), so the Rust side uses a fixed mean of 0.
"""
import json
import pathlib
import time

import numpy as np
import sklearn
from sklearn.gaussian_process import GaussianProcessRegressor
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

OUT = pathlib.Path(__file__).resolve().parent.parent / "crates/gp/tests/fixtures/sklearn.json"


def kernel(signal_variance, length_scales, noise_variance, fixed):
    bounds = "fixed" if fixed else (1e-5, 1e5)
    return ConstantKernel(signal_variance, constant_value_bounds=bounds) * RBF(
        length_scale=length_scales, length_scale_bounds=bounds
    ) + WhiteKernel(noise_variance, noise_level_bounds=bounds)


def case(seed, n, n_test, signal_variance, length_scales, noise_variance, restarts):
    rng = np.random.default_rng(seed)
    x = rng.uniform(-1.5, 1.5, size=(n, 3))
    y = (
        -np.abs(x[:, 0])
        + 0.5 * np.sin(2.0 * x[:, 1])
        - 0.3 * x[:, 0] * x[:, 2]
        + 0.05 * rng.standard_normal(n)
    )
    x_test = rng.uniform(-1.8, 1.8, size=(n_test, 3))
    fixed = GaussianProcessRegressor(
        kernel(signal_variance, length_scales, noise_variance, True), alpha=0.0, optimizer=None
    ).fit(x, y)
    mean, std = fixed.predict(x_test, return_std=True)
    start = time.perf_counter()
    fitted = GaussianProcessRegressor(
        kernel(signal_variance, length_scales, noise_variance, False),
        alpha=0.0,
        n_restarts_optimizer=restarts,
        random_state=seed,
    ).fit(x, y)
    fit_seconds = time.perf_counter() - start
    k = fitted.kernel_
    return {
        "seed": seed,
        "x": x.tolist(),
        "y": y.tolist(),
        "x_test": x_test.tolist(),
        "signal_variance": signal_variance,
        "length_scales": list(length_scales),
        "noise_variance": noise_variance,
        "mean": mean.tolist(),
        "std": std.tolist(),
        "log_marginal_likelihood": float(fixed.log_marginal_likelihood_value_),
        "fitted": {
            "restarts": restarts,
            "signal_variance": float(k.k1.k1.constant_value),
            "length_scales": np.atleast_1d(k.k1.k2.length_scale).tolist(),
            "noise_variance": float(k.k2.noise_level),
            "log_marginal_likelihood": float(fitted.log_marginal_likelihood_value_),
            "seconds": fit_seconds,
        },
    }


def main():
    cases = [
        case(1, 30, 15, 1.0, [1.0, 1.0, 1.0], 0.01, 0),
        case(2, 80, 20, 0.5, [0.7, 1.5, 2.0], 0.05, 0),
        case(3, 150, 25, 2.0, [0.4, 0.9, 3.0], 0.001, 2),
    ]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text(
        json.dumps({"sklearn_version": sklearn.__version__, "cases": cases}, indent=1) + "\n"
    )
    print(f"wrote {OUT} (scikit-learn {sklearn.__version__})")


if __name__ == "__main__":
    main()
