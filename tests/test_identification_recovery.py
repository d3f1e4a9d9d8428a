"""End-to-end recovery of known coefficients (Models 1 and 3 as truth)."""

from __future__ import annotations

import numpy as np
import pytest

from multirotor_gym.identification.truth import model_truth
from multirotor_gym.identification.workflow import identifiable, identify, regressors
from multirotor_gym.physics.models import coefficient_mask
from multirotor_gym.vehicles import presets
from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES


def _points(rng, n, n_rotors=4):
    v_air = rng.uniform([-18.3, -18.3, -18.3], [18.3, 18.3, 2.65], (n, 3))
    omega = rng.uniform(-2 * np.pi, 2 * np.pi, (n, 3))
    speeds = rng.uniform(193.0, 711.0, (n, n_rotors))
    return v_air, omega, speeds


def _random_coefficients(rng, spec):
    """Independent values (a swapped coefficient cannot hide), none zero, CT0 and CQ0 > 0."""
    base = spec.coefficients.to_array()
    typical = np.where(base != 0, base, 5e-3)
    return typical * rng.uniform(0.5, 1.5, base.size)


def test_identifiable_sets_match_table9():
    spec = presets.quad_x()
    assert identifiable(spec, "model3") == [
        "CHmux", "CHmu0mux", "CHmuxmuz", "CT0", "CTmu0", "CTmux2", "CTmuz", "CRmux", "CQ0", "CQmu0", "CQmuz", "CQmuz2",
    ]  # fmt: skip
    assert set(identifiable(spec, "model1")) - set(identifiable(spec, "model3")) == {"CHmux2", "CTmux", "CQmux"}


@pytest.mark.parametrize("preset", ["quad_x", "quad_plus"])
def test_model1_noise_free_recovery(preset):
    spec = presets.get_vehicle(preset)
    rng = np.random.default_rng(5)
    from multirotor_gym.vehicles.coefficients import RotorCoefficients

    true = RotorCoefficients.from_array(_random_coefficients(rng, spec))
    truth = model_truth(spec, "model1", true)
    pts = _points(rng, 300)
    H, names = regressors(spec, *pts, model="model1")
    res = identify(H, truth(*pts), names, order=False)
    expected = true.to_array()[[COEFFICIENT_NAMES.index(c) for c in names]]
    np.testing.assert_allclose(res.mmr.theta, expected, rtol=1e-6)
    for fit, axis_names in zip(res.per_axis, res.axis_names):
        np.testing.assert_allclose(
            fit.theta, true.to_array()[[COEFFICIENT_NAMES.index(c) for c in axis_names]], rtol=1e-6
        )


def _coverage(repeats, seed=6, n=300):
    spec = presets.quad_x()
    rng = np.random.default_rng(seed)
    truth = model_truth(spec, "model3")
    names = identifiable(spec, "model3")
    true = (spec.coefficients.to_array() * coefficient_mask("model3"))[[COEFFICIENT_NAMES.index(c) for c in names]]
    pts = _points(rng, n)
    H, _ = regressors(spec, *pts, model="model3")
    clean = truth(*pts)
    # Noise per axis a few percent of each axis' spread, correlated between axes (rho = 0.3).
    scale = 0.03 * clean.std(axis=0)
    cov = (0.7 * np.eye(6) + 0.3) * np.outer(scale, scale)
    hits = 0
    total = 0
    for _ in range(repeats):
        Z = clean + rng.multivariate_normal(np.zeros(6), cov, size=n)
        res = identify(H, Z, names, order=False)
        lo, hi = res.mmr.confidence_interval(0.95).T
        hits += int(np.sum((lo <= true) & (true <= hi)))
        total += true.size
    return hits / total


@pytest.mark.slow
def test_confidence_intervals_cover_the_truth():
    """95 % MMR intervals (Eq. 48 covariance, R from the per-axis residuals, Eq. 46b) cover
    the true Model 3 coefficients in 93-97 % of 200 noisy repeats (pooled over coefficients)."""
    coverage = _coverage(200)
    assert 0.93 <= coverage <= 0.97, coverage
