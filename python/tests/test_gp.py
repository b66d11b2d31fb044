"""blimp_rl.GaussianProcessRegressor against scikit-learn's on the same data."""

import numpy as np
import pytest
from sklearn.gaussian_process import GaussianProcessRegressor as SkGP
from sklearn.gaussian_process.kernels import RBF, ConstantKernel, WhiteKernel

from blimp_rl import GaussianProcessRegressor


def data(seed, n=60, d=3):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1.5, 1.5, size=(n, d))
    y = np.sin(2.0 * X[:, 0]) - 0.5 * X[:, 1] ** 2 + 0.3 * X[:, 2] + rng.normal(0, 0.1, n)
    X_test = rng.uniform(-2.0, 2.0, size=(40, d))
    return X, y, X_test


def sklearn_model(signal, scales, noise, optimizer):
    kernel = ConstantKernel(signal) * RBF(length_scale=scales) + WhiteKernel(noise)
    return SkGP(kernel=kernel, optimizer=optimizer, normalize_y=False)


def sklearn_hyperparameters(model):
    k = model.kernel_
    return k.k1.k1.constant_value, np.atleast_1d(k.k1.k2.length_scale), k.k2.noise_level


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_predictions_std_and_likelihood_match_sklearn_at_fixed_hyperparameters(seed):
    X, y, X_test = data(seed)
    signal, scales, noise = 1.7, [0.6, 0.9, 1.4], 0.02
    theirs = sklearn_model(signal, scales, noise, optimizer=None).fit(X, y)
    ours = GaussianProcessRegressor(
        length_scale=scales, signal_variance=signal, noise_variance=noise, optimizer=None
    ).fit(X, y)
    mean, std = ours.predict(X_test, return_std=True)
    their_mean, their_std = theirs.predict(X_test, return_std=True)
    np.testing.assert_allclose(mean, their_mean, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(std, their_std, rtol=1e-6)
    # sklearn adds alpha = 1e-10 to the covariance's diagonal: 1e-9 of the likelihood.
    assert ours.log_marginal_likelihood() == pytest.approx(
        theirs.log_marginal_likelihood_value_, rel=1e-8
    )


@pytest.mark.parametrize("seed", [4, 5, 6])
def test_a_fit_reaches_sklearns_likelihood_and_predicts_as_sklearn_at_its_optimum(seed):
    X, y, X_test = data(seed)
    start = dict(signal=1.0, scales=[1.0, 1.0, 1.0], noise=0.1)
    theirs = sklearn_model(start["signal"], start["scales"], start["noise"], "fmin_l_bfgs_b")
    theirs.fit(X, y)
    ours = GaussianProcessRegressor(
        length_scale=start["scales"],
        signal_variance=start["signal"],
        noise_variance=start["noise"],
    ).fit(X, y)
    # The same optimum, reached by another L-BFGS (ours stops at a relative
    # change of 1e-6 of the likelihood).
    assert ours.log_marginal_likelihood() == pytest.approx(
        theirs.log_marginal_likelihood_value_, rel=1e-4
    )
    signal, scales, noise = sklearn_hyperparameters(theirs)
    np.testing.assert_allclose(ours.length_scales_, scales, rtol=0.05)
    np.testing.assert_allclose(ours.noise_variance_, noise, rtol=0.05)
    # At sklearn's fitted hyperparameters the predictions agree to 1e-6.
    at_theirs = GaussianProcessRegressor(
        length_scale=scales, signal_variance=signal, noise_variance=noise, optimizer=None
    ).fit(X, y)
    mean, std = at_theirs.predict(X_test, return_std=True)
    their_mean, their_std = theirs.predict(X_test, return_std=True)
    np.testing.assert_allclose(mean, their_mean, rtol=1e-6, atol=1e-9)
    np.testing.assert_allclose(std, their_std, rtol=1e-6)


def test_online_add_and_remove_match_a_model_built_from_scratch():
    X, y, X_test = data(7, n=30)
    fixed = dict(length_scale=[0.7, 0.8, 1.1], signal_variance=1.2, noise_variance=0.05, optimizer=None)
    online = GaussianProcessRegressor(**fixed).fit(X[:20], y[:20])
    for row, target in zip(X[20:], y[20:]):
        online.add(row, target)
    full = GaussianProcessRegressor(**fixed).fit(X, y)
    np.testing.assert_allclose(online.predict(X_test), full.predict(X_test), rtol=1e-9, atol=1e-12)
    assert online.n_samples_ == 30
    online.remove(3)
    rest = GaussianProcessRegressor(**fixed).fit(np.delete(X, 3, axis=0), np.delete(y, 3))
    np.testing.assert_allclose(online.predict(X_test), rest.predict(X_test), rtol=1e-9, atol=1e-12)
    with pytest.raises(IndexError):
        online.remove(29)


def test_bad_input_is_refused_with_a_message():
    gp = GaussianProcessRegressor(optimizer=None)
    with pytest.raises(AttributeError, match="not fitted"):
        gp.predict([[0.0, 0.0, 0.0]])
    # scikit-learn's messages where it is installed (its checks run first),
    # the package's own without it.
    with pytest.raises(ValueError, match="2-D|2D"):
        gp.fit([1.0, 2.0], [1.0, 2.0])
    with pytest.raises(ValueError, match="not finite|NaN"):
        gp.fit([[np.nan, 0.0]], [1.0])
    with pytest.raises(ValueError, match="rows|inconsistent numbers of samples"):
        gp.fit([[0.0], [1.0]], [1.0])
    with pytest.raises(ValueError, match="mean"):
        GaussianProcessRegressor(mean="median").fit([[0.0], [1.0]], [0.0, 1.0])
    with pytest.raises(ValueError, match="length_scale_bounds"):
        GaussianProcessRegressor(length_scale_bounds=(1.0, 0.5)).fit([[0.0], [1.0]], [0.0, 1.0])
    gp.fit([[0.0, 0.0], [1.0, 1.0]], [0.0, 1.0])
    with pytest.raises(ValueError, match="3 features, but GaussianProcessRegressor is expecting 2"):
        gp.predict([[0.0, 0.0, 0.0]])
    with pytest.raises(ValueError, match="unknown parameter|Invalid parameter"):
        gp.set_params(kernel="rbf")


def test_the_regressor_is_a_scikit_learn_estimator_in_pipelines_and_searches():
    from sklearn.base import clone, is_regressor
    from sklearn.model_selection import GridSearchCV, cross_val_score
    from sklearn.pipeline import make_pipeline
    from sklearn.preprocessing import StandardScaler

    X, y, X_test = data(4)
    gp = GaussianProcessRegressor(length_scale=0.7, noise_variance=0.05)
    assert is_regressor(gp)
    assert clone(gp).get_params() == gp.get_params()
    scores = cross_val_score(gp, X, y, cv=3)
    assert scores.shape == (3,) and np.all(scores > 0.5), scores
    pipe = make_pipeline(StandardScaler(), GaussianProcessRegressor()).fit(X, y)
    assert pipe.score(X, y) > 0.9
    search = GridSearchCV(
        GaussianProcessRegressor(optimizer=None), {"length_scale": [0.1, 1.0]}, cv=3
    ).fit(X, y)
    assert search.best_params_ == {"length_scale": 1.0}
    truth = np.sin(2.0 * X_test[:, 0]) - 0.5 * X_test[:, 1] ** 2 + 0.3 * X_test[:, 2]
    assert 0.5 < gp.fit(X, y).score(X_test, truth) <= 1.0


def test_covariance_and_samples_agree_with_the_variances_and_scikit_learn():
    X, y, X_test = data(5, n=30)
    gp = GaussianProcessRegressor(optimizer=None, length_scale=[0.8, 1.1, 1.4], noise_variance=0.02).fit(X, y)
    mean, std = gp.predict(X_test, return_std=True)
    same_mean, cov = gp.predict(X_test, return_cov=True)
    np.testing.assert_allclose(same_mean, mean)
    np.testing.assert_allclose(np.sqrt(np.diag(cov)), std, rtol=1e-7)
    sk = sklearn_model(1.0, [0.8, 1.1, 1.4], 0.02, None).fit(X, y)
    _, sk_cov = sk.predict(X_test, return_cov=True)
    np.testing.assert_allclose(cov, sk_cov, atol=1e-8)
    draws = gp.sample_y(X_test, n_samples=4000, random_state=1)
    assert draws.shape == (40, 4000)
    np.testing.assert_allclose(draws.mean(axis=1), mean, atol=0.05)
    with pytest.raises(RuntimeError):
        gp.predict(X_test, return_std=True, return_cov=True)


def test_scikit_learns_estimator_checks_pass():
    from sklearn.utils.estimator_checks import check_estimator

    results = check_estimator(GaussianProcessRegressor(), on_fail=None)
    failed = [(r["check_name"], str(r["exception"])[:200]) for r in results if r["status"] == "failed"]
    assert failed == [], failed


def test_a_fitted_regressor_pickles_to_the_same_predictions():
    import pickle

    X, y, X_test = data(6)
    gp = GaussianProcessRegressor().fit(X, y)
    again = pickle.loads(pickle.dumps(gp))
    np.testing.assert_array_equal(again.predict(X_test), gp.predict(X_test))
    assert again.get_params() == gp.get_params()
