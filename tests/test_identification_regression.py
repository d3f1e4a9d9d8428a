"""OLS statistics, metrics, FSOA, stepwise and MMR of `multirotor_gym.identification`."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy import stats

from multirotor_gym.identification import metrics
from multirotor_gym.identification.regression import fsoa, inverse_variance_average, mmr, ols, stepwise


def test_metrics_hand_worked():
    z = np.array([1.0, 2.0, 3.0, 4.0])
    y = np.array([1.0, 2.0, 3.0, 5.0])
    # SS_R = 1, SS_T = 5 (mean 2.5): R^2 = 0.8; RMS error = 1/2, range 3: NRMSE = 1/6.
    assert metrics.r_squared(z, y) == pytest.approx(0.8)
    assert metrics.nrmse(z, y) == pytest.approx(1 / 6)
    assert metrics.residual_variance(z, y, 1) == pytest.approx(1 / 3)
    # TIC = 0.5 / (sqrt(39/4) + sqrt(30/4)).
    assert metrics.tic(z, y) == pytest.approx(0.5 / (math.sqrt(9.75) + math.sqrt(7.5)))
    assert metrics.tic(z, z) == 0.0 and metrics.tic(z, -z) == pytest.approx(1.0)
    # Worse than the mean: negative R^2 (as in Tables 3-6).
    assert metrics.r_squared(z, np.zeros(4)) == pytest.approx(1 - 30 / 5)
    with pytest.raises(ValueError, match="equal length"):
        metrics.nrmse(z, y[:3])
    with pytest.raises(ValueError, match="finite"):
        metrics.tic(z, [1.0, np.nan, 3.0, 4.0])


def _problem(rng, n=200, p=4, noise=0.3):
    X = rng.normal(size=(n, p)) + 0.5
    theta = rng.normal(size=p) * 3
    z = X @ theta + rng.normal(scale=noise, size=n)
    return X, z, theta


def test_ols_statistics_against_an_independent_computation():
    rng = np.random.default_rng(0)
    X, z, _ = _problem(rng)
    fit = ols(X, z)
    # Normal equations with an explicit inverse (a different route from the QR of `ols`).
    xtx_inv = np.linalg.inv(X.T @ X)
    theta = xtx_inv @ X.T @ z
    res = z - X @ theta
    s2 = res @ res / (len(z) - X.shape[1])
    sd = np.sqrt(s2 * np.diag(xtx_inv))
    t = theta / sd
    np.testing.assert_allclose(fit.theta, theta, rtol=1e-10)
    np.testing.assert_allclose(fit.std, sd, rtol=1e-10)
    np.testing.assert_allclose(fit.t, t, rtol=1e-10)
    np.testing.assert_allclose(fit.p_values, 2 * (1 - stats.t.cdf(np.abs(t), len(z) - 4)), rtol=1e-6, atol=1e-12)
    assert fit.sigma2 == pytest.approx(s2)
    assert fit.r2 == pytest.approx(1 - res @ res / np.sum((z - z.mean()) ** 2))


@pytest.mark.slow  # importing statsmodels takes ~2 s
def test_ols_statistics_against_statsmodels():
    sm = pytest.importorskip("statsmodels.api")
    rng = np.random.default_rng(1)
    X, z, _ = _problem(rng, n=60, p=3, noise=1.0)
    fit = ols(X, z)
    ref = sm.OLS(z, X).fit()
    np.testing.assert_allclose(fit.theta, ref.params, rtol=1e-10)
    np.testing.assert_allclose(fit.std, ref.bse, rtol=1e-10)
    np.testing.assert_allclose(fit.t, ref.tvalues, rtol=1e-10)
    np.testing.assert_allclose(fit.p_values, ref.pvalues, rtol=1e-8)
    np.testing.assert_allclose(fit.confidence_interval(0.95), ref.conf_int(0.05), rtol=1e-10)
    assert fit.sigma2 == pytest.approx(ref.scale)


def test_ols_rejects_dependent_regressors():
    X = np.ones((10, 2))
    X[:, 1] = 2.0
    with pytest.raises(ValueError, match="linearly dependent"):
        ols(X, np.arange(10.0), ["a", "b"])


def test_fsoa_recovers_a_known_ordering():
    """Independent regressors of equal spread with weights 10, 4, 1.5, 0.5: each step adds
    the largest remaining contribution; first-row entries equal the one-regressor R^2."""
    rng = np.random.default_rng(2)
    n = 2000
    X = rng.normal(size=(n, 4))
    z = X @ np.array([0.5, 10.0, 1.5, 4.0]) + rng.normal(scale=0.2, size=n)
    res = fsoa(X, z, ["a", "b", "c", "d"])
    assert res.order == ["b", "d", "c", "a"]
    for j in range(4):
        x = X[:, j]
        theta = (x @ z) / (x @ x)
        assert res.table[0, j] == pytest.approx(metrics.r_squared(z, theta * x), rel=1e-10)
    # R^2 of the chosen entry rises each iteration; used columns are NaN afterwards.
    chosen = [res.table[k, res.names.index(name)] for k, name in enumerate(res.order)]
    assert np.all(np.diff(chosen) > 0)
    assert np.isnan(res.table[1, 1]) and np.isnan(res.table[3, 3])
    assert "**" in res.markdown()


@pytest.mark.parametrize("criterion", ["F", "pse"])
def test_stepwise_selects_the_true_regressors(criterion):
    rng = np.random.default_rng(3)
    n = 400
    X = rng.normal(size=(n, 6))
    z = 3.0 * X[:, 1] - 2.0 * X[:, 4] + rng.normal(scale=0.5, size=n)
    res = stepwise(X, z, [f"x{j}" for j in range(6)], criterion=criterion)
    assert res.selected == ["x1", "x4"]
    np.testing.assert_allclose(res.fit.theta, [3.0, -2.0], atol=0.1)


def test_inverse_variance_average_hand_worked():
    # beta = 1/1, 1/4: (1*1 + 0.25*3) / 1.25 = 1.4; sigma = 1/sqrt(1.25).
    theta, sigma = inverse_variance_average([1.0, 3.0], [1.0, 2.0])
    assert theta == pytest.approx(1.4) and sigma == pytest.approx(1 / math.sqrt(1.25))


def test_mmr_equals_the_stacked_kronecker_form():
    """Eq. 47-48 literally: Z = H theta + W, Cov(W) = R (x) I in point-major stacking, GLS."""
    rng = np.random.default_rng(4)
    n, m, k = 40, 3, 4
    H = rng.normal(size=(n, m, k))
    H[:, 0, 3] = 0.0  # axis 0 lacks one regressor
    theta = rng.normal(size=k)
    A = rng.normal(size=(m, m))
    R = A @ A.T + np.eye(m)
    W = rng.multivariate_normal(np.zeros(m), R, size=n)
    Z = H @ theta + W
    res = mmr(H, Z, R, list("abcd"))
    Hs = H.reshape(n * m, k)  # rows (point 1: axes 1..m), (point 2: ...)
    Rbig = np.kron(np.eye(n), R)
    Ri = np.linalg.inv(Rbig)
    cov = np.linalg.inv(Hs.T @ Ri @ Hs)
    est = cov @ Hs.T @ Ri @ Z.reshape(n * m)
    np.testing.assert_allclose(res.theta, est, rtol=1e-6)
    np.testing.assert_allclose(res.std, np.sqrt(np.diag(cov)), rtol=1e-6)
    np.testing.assert_allclose(res.t, est / np.sqrt(np.diag(cov)), rtol=1e-6)
