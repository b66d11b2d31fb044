"""A Gaussian process regressor with scikit-learn's interface, fitted in Rust.

The kernel is the learner's: ``s^2 * exp(-0.5 * sum_i ((x_i - x'_i) / l_i)^2)``
plus white noise, i.e. scikit-learn's ``ConstantKernel(s^2) *
RBF(length_scale=[l_1, ...]) + WhiteKernel(noise)``. Hyperparameters are
fitted by maximum log marginal likelihood (L-BFGS in log space, from the
given starting values, as scikit-learn's default optimiser without restarts).
"""

from __future__ import annotations

from typing import Any, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from blimp_rl import _native


class GaussianProcessRegressor:
    """SE-ARD Gaussian process regression with white noise.

    Parameters
    ----------
    length_scale:
        Starting length-scale(s): a float for every input, or one per input.
    signal_variance:
        Starting signal variance ``s^2`` (scikit-learn's ``ConstantKernel``).
    noise_variance:
        Starting noise variance (scikit-learn's ``WhiteKernel``).
    optimizer:
        ``"fmin_l_bfgs_b"`` (the default) fits the hyperparameters by
        maximum marginal likelihood; ``None`` keeps the starting values.
    length_scale_bounds, signal_variance_bounds, noise_variance_bounds:
        Bounds of the fit, natural units (scikit-learn's defaults).
    mean:
        The constant prior mean: ``"zero"`` (scikit-learn's
        ``normalize_y=False``), ``"data"`` (the targets' mean) or
        ``"fitted"`` (maximum likelihood, profiled out in closed form).
    max_iterations:
        Most L-BFGS iterations of a fit.
    """

    def __init__(
        self,
        length_scale: Union[float, Sequence[float]] = 1.0,
        signal_variance: float = 1.0,
        noise_variance: float = 1.0,
        optimizer: Optional[str] = "fmin_l_bfgs_b",
        length_scale_bounds: Tuple[float, float] = (1e-5, 1e5),
        signal_variance_bounds: Tuple[float, float] = (1e-5, 1e5),
        noise_variance_bounds: Tuple[float, float] = (1e-5, 1e5),
        mean: str = "zero",
        max_iterations: int = 100,
    ) -> None:
        self.length_scale = length_scale
        self.signal_variance = signal_variance
        self.noise_variance = noise_variance
        self.optimizer = optimizer
        self.length_scale_bounds = length_scale_bounds
        self.signal_variance_bounds = signal_variance_bounds
        self.noise_variance_bounds = noise_variance_bounds
        self.mean = mean
        self.max_iterations = max_iterations
        self._model: Optional[_native.GaussianProcess] = None

    # -- scikit-learn's estimator protocol -------------------------------
    def get_params(self, deep: bool = True) -> Dict[str, Any]:
        names = (
            "length_scale",
            "signal_variance",
            "noise_variance",
            "optimizer",
            "length_scale_bounds",
            "signal_variance_bounds",
            "noise_variance_bounds",
            "mean",
            "max_iterations",
        )
        return {name: getattr(self, name) for name in names}

    def set_params(self, **params: Any) -> "GaussianProcessRegressor":
        valid = self.get_params()
        for name, value in params.items():
            if name not in valid:
                raise ValueError(f"unknown parameter {name!r}; known: {sorted(valid)}")
            setattr(self, name, value)
        return self

    # -- fitting and prediction ------------------------------------------
    def fit(self, X: Any, y: Any) -> "GaussianProcessRegressor":
        """Fit to inputs ``X`` (n x d) and targets ``y`` (n)."""
        X = _matrix(X, "X")
        y = np.ascontiguousarray(np.asarray(y, dtype=np.float64).reshape(-1))
        if y.shape[0] != X.shape[0]:
            raise ValueError(f"X has {X.shape[0]} rows but y has {y.shape[0]} values")
        if self.optimizer not in (None, "fmin_l_bfgs_b"):
            raise ValueError(f"optimizer {self.optimizer!r}: must be 'fmin_l_bfgs_b' or None")
        scales = np.broadcast_to(
            np.asarray(self.length_scale, dtype=np.float64), (X.shape[1],)
        ).tolist()
        self._model = _native.GaussianProcess.fitted(
            X,
            y,
            float(self.signal_variance),
            scales,
            float(self.noise_variance),
            self.optimizer is not None,
            _bounds(self.signal_variance_bounds, "signal_variance_bounds"),
            _bounds(self.length_scale_bounds, "length_scale_bounds"),
            _bounds(self.noise_variance_bounds, "noise_variance_bounds"),
            self.mean,
            int(self.max_iterations),
        )
        return self

    def predict(
        self, X: Any, return_std: bool = False, include_noise: bool = True
    ) -> Union[np.ndarray, Tuple[np.ndarray, np.ndarray]]:
        """Predictive means at the rows of ``X``, and with ``return_std``
        their standard deviations: of a new observation (with the white
        noise, as scikit-learn's with a ``WhiteKernel``) or, with
        ``include_noise=False``, of the latent function."""
        model = self._fitted()
        mean, latent, noisy = model.predict(_matrix(X, "X"))
        if not return_std:
            return mean
        return mean, np.sqrt(noisy if include_noise else latent)

    def log_marginal_likelihood(self) -> float:
        """Log marginal likelihood of the training data at the fitted hyperparameters."""
        return self._fitted().log_marginal_likelihood()

    # -- online updates --------------------------------------------------
    def add(self, x: Any, y: float) -> int:
        """Add one sample without refitting the hyperparameters; its index."""
        values = np.asarray(x, dtype=np.float64).reshape(-1).tolist()
        return self._fitted().add(values, float(y))

    def remove(self, index: int) -> None:
        """Remove the sample at ``index`` (the samples after it move up one)."""
        self._fitted().remove(int(index))

    # -- fitted attributes -----------------------------------------------
    def _fitted(self) -> "_native.GaussianProcess":
        if self._model is None:
            raise AttributeError("this GaussianProcessRegressor is not fitted yet; call fit(X, y)")
        return self._model

    @property
    def length_scales_(self) -> np.ndarray:
        return np.asarray(self._fitted().length_scales)

    @property
    def signal_variance_(self) -> float:
        return self._fitted().signal_variance

    @property
    def noise_variance_(self) -> float:
        return self._fitted().noise_variance

    @property
    def prior_mean_(self) -> float:
        return self._fitted().prior_mean

    @property
    def n_samples_(self) -> int:
        return self._fitted().n_samples

    @property
    def X_train_(self) -> np.ndarray:
        model = self._fitted()
        return np.asarray(model.inputs).reshape(model.n_samples, model.dim)

    @property
    def y_train_(self) -> np.ndarray:
        return np.asarray(self._fitted().targets)

    @property
    def fit_report_(self) -> Optional[Tuple[str, int, float]]:
        """How the last fit ended, its iterations and wall seconds."""
        return self._fitted().last_fit


def _bounds(bounds: Any, name: str) -> Tuple[float, float]:
    low, high = (float(b) for b in bounds)
    if not 0.0 < low < high < float("inf"):
        raise ValueError(f"{name} = {bounds!r}: must satisfy 0 < low < high < inf")
    return low, high


def _matrix(X: Any, name: str) -> np.ndarray:
    X = np.asarray(X, dtype=np.float64)
    if X.ndim != 2:
        raise ValueError(f"{name} must be 2-D (n samples x d inputs), not {X.ndim}-D")
    if not np.all(np.isfinite(X)):
        raise ValueError(f"{name} holds a value that is not finite")
    return np.ascontiguousarray(X)
