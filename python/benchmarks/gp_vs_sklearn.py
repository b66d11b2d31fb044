"""Time blimp_rl.GaussianProcessRegressor against scikit-learn's on the same
data, from the same starting hyperparameters (not run in CI).

    pip install ./python scikit-learn
    python python/benchmarks/gp_vs_sklearn.py --sizes 250 500 1000 2000

Data: the learner's kind of samples, (d, v, a) in its ranges with a smooth
Q-like target and noise. Each size is fitted once per library (a cold fit
with L-BFGS from the same start, no restarts) and then predicts 2,000
points; the table gives wall seconds, the log marginal likelihood reached
and the largest difference of the predictive means at sklearn's optimum.
"""

import argparse
import time

import numpy as np
from sklearn.gaussian_process import GaussianProcessRegressor as SkGP
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from blimp_rl import GaussianProcessRegressor

START = dict(signal=10.0, scales=[0.5, 0.2, 0.4], noise=0.05)


def data(n, seed):
    rng = np.random.default_rng(seed)
    X = np.column_stack(
        [rng.uniform(-2.0, 2.0, n), rng.uniform(-0.4, 0.4, n), rng.uniform(-0.8, 0.8, n)]
    )
    y = -np.abs(X[:, 0] + 2.0 * X[:, 1]) * 5 - 0.5 * (X[:, 2] + 0.4 * X[:, 0]) ** 2
    return X, y + rng.normal(0, 0.1, n)


def timed(f):
    start = time.perf_counter()
    value = f()
    return value, time.perf_counter() - start


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[250, 500, 1000, 2000])
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    print("| N | sklearn fit (s) | blimp_rl fit (s) | speed-up | LML sklearn | LML blimp_rl | sklearn predict (s) | blimp_rl predict (s) | max mean diff at sklearn's optimum |")
    print("|---|---|---|---|---|---|---|---|---|")
    for n in args.sizes:
        X, y = data(n, args.seed + n)
        X_test, _ = data(2000, args.seed + 1)
        kernel = ConstantKernel(START["signal"]) * RBF(START["scales"]) + WhiteKernel(START["noise"])
        theirs, t_fit_sk = timed(lambda: SkGP(kernel=kernel, normalize_y=False).fit(X, y))
        ours, t_fit_us = timed(
            lambda: GaussianProcessRegressor(
                length_scale=START["scales"],
                signal_variance=START["signal"],
                noise_variance=START["noise"],
            ).fit(X, y)
        )
        _, t_pred_sk = timed(lambda: theirs.predict(X_test, return_std=True))
        _, t_pred_us = timed(lambda: ours.predict(X_test, return_std=True))
        k = theirs.kernel_
        at_theirs = GaussianProcessRegressor(
            length_scale=np.atleast_1d(k.k1.k2.length_scale),
            signal_variance=k.k1.k1.constant_value,
            noise_variance=k.k2.noise_level,
            optimizer=None,
        ).fit(X, y)
        diff = np.max(np.abs(at_theirs.predict(X_test) - theirs.predict(X_test)))
        print(
            f"| {n} | {t_fit_sk:.2f} | {t_fit_us:.2f} | {t_fit_sk / t_fit_us:.1f}x | "
            f"{theirs.log_marginal_likelihood_value_:.2f} | {ours.log_marginal_likelihood():.2f} | "
            f"{t_pred_sk:.3f} | {t_pred_us:.3f} | {diff:.1e} |"
        )


if __name__ == "__main__":
    main()
