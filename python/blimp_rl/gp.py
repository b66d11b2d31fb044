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

try:  # scikit-learn is optional: with it the regressor is one of its estimators.
    from sklearn.base import BaseEstimator as _Estimator
    from sklearn.base import RegressorMixin as _Regressor
    from sklearn.utils.validation import validate_data as _validate_data
except ImportError:  # pragma: no cover - exercised where scikit-learn is absent
    _validate_data = None

    class _Estimator:  # type: ignore[no-redef]
        """get_params / set_params as scikit-learn's, from ``__init__``'s names."""

        def get_params(self, deep: bool = True) -> Dict[str, Any]:
            import inspect

            names = [
                p for p in inspect.signature(type(self).__init__).parameters if p != "self"
            ]
            return {name: getattr(self, name) for name in names}

        def set_params(self, **params: Any) -> Any:
            valid = self.get_params()
            for name, value in params.items():
                if name not in valid:
                    raise ValueError(f"unknown parameter {name!r}; known: {sorted(valid)}")
                setattr(self, name, value)
            return self

    class _Regressor:  # type: ignore[no-redef]
        """``score``: the coefficient of determination R^2, as scikit-learn's."""

        def score(self, X: Any, y: Any, sample_weight: Any = None) -> float:
            y = np.asarray(y, dtype=np.float64).reshape(-1)
            w = np.ones_like(y) if sample_weight is None else np.asarray(sample_weight, float)
            residual = np.sum(w * (y - self.predict(X)) ** 2)
            total = np.sum(w * (y - np.average(y, weights=w)) ** 2)
            return float(1.0 - residual / total) if total > 0 else 0.0


class GaussianProcessRegressor(_Regressor, _Estimator):
    """SE-ARD Gaussian process regression with white noise.

    A scikit-learn estimator (``BaseEstimator`` and ``RegressorMixin`` when
    scikit-learn is installed): ``get_params``/``set_params``, ``score``
    (R^2), cloning, pipelines, ``cross_val_score`` and ``GridSearchCV``.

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
        # scikit-learn's rule: __init__ only stores its parameters; the
        # fitted model (``model_``) exists after ``fit``.

    # -- fitting and prediction ------------------------------------------
    def fit(self, X: Any, y: Any) -> "GaussianProcessRegressor":
        """Fit to inputs ``X`` (n x d) and targets ``y`` (n)."""
        if _validate_data is not None:
            # scikit-learn's own checks and messages (sparse, complex and
            # empty input, a column vector y, NaN, n_features_in_).
            X, y = _validate_data(self, X, y, y_numeric=True, dtype=np.float64)
            X, y = np.ascontiguousarray(X), np.ascontiguousarray(y, dtype=np.float64)
        else:
            X = _matrix(X, "X")
            y = np.ascontiguousarray(np.asarray(y, dtype=np.float64).reshape(-1))
            if y.shape[0] != X.shape[0]:
                raise ValueError(f"X has {X.shape[0]} rows but y has {y.shape[0]} values")
            if not np.all(np.isfinite(y)):
                raise ValueError("y holds a value that is not finite (NaN or inf)")
        if self.optimizer not in (None, "fmin_l_bfgs_b"):
            raise ValueError(f"optimizer {self.optimizer!r}: must be 'fmin_l_bfgs_b' or None")
        scales = np.broadcast_to(
            np.asarray(self.length_scale, dtype=np.float64), (X.shape[1],)
        ).tolist()
        self.model_ = _native.GaussianProcess.fitted(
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
        self.n_features_in_ = X.shape[1]
        return self

    def predict(
        self,
        X: Any,
        return_std: bool = False,
        return_cov: bool = False,
        include_noise: bool = True,
    ) -> Union[np.ndarray, Tuple[np.ndarray, np.ndarray]]:
        """Predictive means at the rows of ``X``; with ``return_std`` their
        standard deviations, with ``return_cov`` their covariance matrix
        (one or the other, as scikit-learn's): of new observations (with
        the white noise, as scikit-learn's with a ``WhiteKernel``) or, with
        ``include_noise=False``, of the latent function."""
        if return_std and return_cov:
            raise RuntimeError("at most one of return_std and return_cov can be requested")
        model = self._fitted()
        if _validate_data is not None:
            X = np.ascontiguousarray(_validate_data(self, X, reset=False, dtype=np.float64))
        else:
            X = _matrix(X, "X")
            self._check_width(X)
        mean, latent, noisy = model.predict(X)
        if return_cov:
            return mean, self._covariance(X, include_noise)
        if not return_std:
            return mean
        return mean, np.sqrt(noisy if include_noise else latent)

    def sample_y(self, X: Any, n_samples: int = 1, random_state: Any = 0) -> np.ndarray:
        """Draws of the latent function at the rows of ``X`` from the
        posterior, ``n_samples`` columns (scikit-learn's shape for one
        target: n x n_samples); ``random_state`` an int, a numpy Generator
        or RandomState, or None."""
        mean, cov = self.predict(X, return_cov=True, include_noise=False)
        if isinstance(random_state, np.random.RandomState):
            draw = random_state.multivariate_normal
        else:
            draw = np.random.default_rng(random_state).multivariate_normal
        return draw(mean, cov, int(n_samples)).T

    def _covariance(self, X: np.ndarray, include_noise: bool) -> np.ndarray:
        """The posterior covariance at ``X``, from the fitted
        hyperparameters and training inputs (numpy; the Rust model gives
        means and variances, not whole matrices)."""
        train = self.X_train_
        scales = self.length_scales_
        sf2, sn2 = self.signal_variance_, self.noise_variance_

        def kernel(a: np.ndarray, b: np.ndarray) -> np.ndarray:
            diff = (a[:, None, :] - b[None, :, :]) / scales
            return sf2 * np.exp(-0.5 * np.sum(diff * diff, axis=-1))

        k_train = kernel(train, train) + sn2 * np.eye(len(train))
        k_cross = kernel(X, train)
        factor = np.linalg.cholesky(k_train)
        v = np.linalg.solve(factor, k_cross.T)
        cov = kernel(X, X) - v.T @ v
        if include_noise:
            cov = cov + sn2 * np.eye(len(X))
        return cov

    def _check_width(self, X: np.ndarray) -> None:
        width = getattr(self, "n_features_in_", X.shape[1])
        if X.shape[1] != width:
            raise ValueError(
                f"X has {X.shape[1]} features, but {type(self).__name__} is expecting "
                f"{width} features as input (columns of X)"
            )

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

    # -- pickling: the Rust model is rebuilt from its data and hyperparameters
    def __getstate__(self) -> Dict[str, Any]:
        state = self.__dict__.copy()
        model = state.pop("model_", None)
        if model is not None:
            state["_fitted_state"] = {
                "X": self.X_train_,
                "y": self.y_train_,
                "length_scales": self.length_scales_.tolist(),
                "signal_variance": self.signal_variance_,
                "noise_variance": self.noise_variance_,
            }
        return state

    def __setstate__(self, state: Dict[str, Any]) -> None:
        fitted = state.pop("_fitted_state", None)
        self.__dict__.update(state)
        if fitted is not None:
            # The fitted hyperparameters, not fitted again: the same model.
            self.model_ = _native.GaussianProcess.fitted(
                np.ascontiguousarray(fitted["X"]),
                np.ascontiguousarray(fitted["y"]),
                float(fitted["signal_variance"]),
                fitted["length_scales"],
                float(fitted["noise_variance"]),
                False,
                _bounds(self.signal_variance_bounds, "signal_variance_bounds"),
                _bounds(self.length_scale_bounds, "length_scale_bounds"),
                _bounds(self.noise_variance_bounds, "noise_variance_bounds"),
                self.mean,
                int(self.max_iterations),
            )

    # -- fitted attributes -----------------------------------------------
    def _fitted(self) -> "_native.GaussianProcess":
        model = getattr(self, "model_", None)
        if model is None:
            try:
                from sklearn.exceptions import NotFittedError as _NotFitted
            except ImportError:  # pragma: no cover
                _NotFitted = AttributeError  # type: ignore[misc,assignment]
            raise _NotFitted("this GaussianProcessRegressor is not fitted yet; call fit(X, y)")
        return model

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
        raise ValueError(
            f"{name} must be 2-D (n samples x d inputs), not {X.ndim}-D: "
            "Reshape your data (X.reshape(-1, 1) for one input)"
        )
    if not np.all(np.isfinite(X)):
        raise ValueError(f"{name} holds a value that is not finite (NaN or inf)")
    return np.ascontiguousarray(X)
