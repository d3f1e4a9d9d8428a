"""Identified coefficients -> VehicleSpec TOML -> every env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import multirotor_gym  # noqa: F401  (registers the ids)
from multirotor_gym.envs import ENV_IDS
from multirotor_gym.identification.export import identified_spec, write_vehicle_toml
from multirotor_gym.identification.truth import model_truth
from multirotor_gym.identification.workflow import identify, regressors
from multirotor_gym.vehicles import VehicleSpec, presets


@pytest.fixture(scope="module")
def fitted_toml(tmp_path_factory):
    spec = presets.quad_x()
    rng = np.random.default_rng(8)
    n = 200
    pts = (
        rng.uniform([-18, -18, -18], [18, 18, 2.6], (n, 3)),
        rng.uniform(-6, 6, (n, 3)),
        rng.uniform(193, 711, (n, 4)),
    )
    H, names = regressors(spec, *pts, model="model3")
    Z = model_truth(spec, "model3")(*pts)
    coeffs = identify(H, Z, names, order=False, nonnegative=("CQ0",)).coefficients()
    path = write_vehicle_toml(tmp_path_factory.mktemp("vehicle") / "fitted.toml", spec, coeffs, fill="zero")
    return path, coeffs


def test_toml_round_trip(fitted_toml):
    path, coeffs = fitted_toml
    spec = VehicleSpec.from_toml(path)
    for name, value in coeffs.items():
        assert getattr(spec.coefficients, name) == pytest.approx(value, rel=1e-12)
    assert spec.coefficients.CTmux == 0.0  # fill="zero": Model 3 has no CTmux


@pytest.mark.parametrize("env_id", sorted(ENV_IDS))
def test_fitted_vehicle_flies_in_every_env(fitted_toml, env_id):
    path, _ = fitted_toml
    env = gym.make(env_id, vehicle=str(path))
    obs, _ = env.reset(seed=0)
    for _ in range(3):
        obs, reward, *_ = env.step(env.action_space.sample())
        assert np.all(np.isfinite(obs)) and np.isfinite(reward)
    env.close()


def test_bad_coefficients_are_named():
    spec = presets.quad_x()
    with pytest.raises(ValueError, match="unknown coefficient"):
        identified_spec(spec, {"CT_0": 1.0})
    with pytest.raises(ValueError, match="CQ0"):
        identified_spec(spec, {"CQ0": -1e-4})
