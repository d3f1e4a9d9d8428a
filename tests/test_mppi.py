"""The MPPI baseline (multirotor_gym.agents.controllers.mppi): rollouts on the batched simulator."""

import numpy as np
import pytest

from multirotor_gym import get_vehicle, trim
from multirotor_gym.agents.controllers.mppi import MPPIController
from multirotor_gym.physics import step

TARGET = np.array([0.0, 0.0, -10.0])


def _start(spec, k, offset):
    x = np.tile(trim(spec).state, (k, 1))
    x[:, 0:3] = TARGET + offset
    return x


def _reference(k, yaw=0.0):
    return {
        "position": np.tile(TARGET, (k, 1)),
        "velocity": np.zeros((k, 3)),
        "acceleration": np.zeros((k, 3)),
        "yaw": np.full(k, yaw),
    }


def _fly(c, spec, x, seconds, reference):
    for _ in range(int(round(seconds * 100))):
        x = step(spec, x, c(x, reference), 0.002, substeps=5)
    return x


def test_shapes_limits_and_determinism_by_seed():
    spec = get_vehicle("quad_x")
    x = _start(spec, 3, np.array([0.0, -0.5, 0.0]))
    a, b = MPPIController(spec, seed=7), MPPIController(spec, seed=7)
    va, vb = a(x, _reference(3)), b(x, _reference(3))
    assert va.shape == (3, 4) and np.array_equal(va, vb)
    assert np.all((va >= spec.voltage_min) & (va <= spec.voltage_max))
    assert MPPIController(spec, seed=8)(x, _reference(3)).shape == (3, 4)
    a.reset()
    assert np.array_equal(a(x, _reference(3)), va)  # reset restarts the generator and the plan
    assert a(x[0], _reference(1)).shape == (4,)
    with pytest.raises(ValueError, match="multiple of the control period"):
        MPPIController(spec, plan_dt=0.015)
    with pytest.raises(ValueError, match="feedback"):
        MPPIController(spec, feedback="pid")


@pytest.mark.slow
@pytest.mark.parametrize("vehicle", ["quad_x", "hex"])
def test_mppi_holds_hover_and_tracks_a_1m_step(vehicle):
    spec = get_vehicle(vehicle)
    c = MPPIController(spec, seed=0)
    x = _fly(c, spec, _start(spec, 2, np.zeros(3)), 2.0, _reference(2))
    assert np.linalg.norm(x[:, 0:3] - TARGET, axis=1).max() < 0.02  # holds hover
    c.reset()
    x = _start(spec, 2, np.array([[0.0, -1.0, 0.0], [0.0, 0.0, 1.0]]))
    x = _fly(c, spec, x, 3.0, _reference(2))
    assert np.isfinite(x).all()
    assert np.linalg.norm(x[:, 0:3] - TARGET, axis=1).max() < 0.05  # 1 m lateral and 1 m vertical steps
