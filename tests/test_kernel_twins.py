"""The compiled twins of the numpy helpers agree with the one implementation.

numba kernels can call only numba-compiled functions, so `multirotor_gym.physics.kernels`
keeps scalar copies of a few helpers whose batched numpy form lives elsewhere:
`kernels.rotation` (of `physics.state.quat_to_rotation`), `kernels.motor_voltage` and
`kernels.motor_current` (of `physics.motor.motor_current`, Eq. 16a at steady state) and
`kernels.airframe` (of `physics.compact.airframe_wrench`, Assumption 5). Each pair is
checked here on random inputs, including voltages outside the limits and rotors braking.
"""

from __future__ import annotations

import numpy as np
import pytest

from multirotor_gym import get_vehicle
from multirotor_gym.physics import kernels
from multirotor_gym.physics.compact import airframe_wrench
from multirotor_gym.physics.motor import motor_current
from multirotor_gym.physics.params import params_of
from multirotor_gym.physics.state import quat_to_rotation

VEHICLES = ["quad_x", "hex", "quad_x_10in"]


def test_compiled_rotation_is_quat_to_rotation():
    rng = np.random.default_rng(0)
    q = rng.standard_normal((200, 4))
    q /= np.linalg.norm(q, axis=1, keepdims=True)
    compiled = np.array([kernels.rotation(*row) for row in q]).reshape(-1, 3, 3)
    reference = quat_to_rotation(q)
    np.testing.assert_allclose(compiled, reference, rtol=0, atol=1e-15)
    # and both are rotations: R R^T = I, det R = +1
    np.testing.assert_allclose(
        reference @ reference.transpose(0, 2, 1), np.broadcast_to(np.eye(3), (200, 3, 3)), atol=1e-14
    )
    np.testing.assert_allclose(np.linalg.det(reference), 1.0, atol=1e-14)


@pytest.mark.parametrize("name", VEHICLES)
def test_compiled_motor_current_is_motor_current(name):
    spec = get_vehicle(name)
    prm = params_of(spec)
    rng = np.random.default_rng(1)
    span = spec.voltage_max - spec.voltage_min
    voltage = rng.uniform(spec.voltage_min - 0.5 * span, spec.voltage_max + 0.5 * span, 500)  # a third clipped
    speed = rng.uniform(0.0, 1.2 * spec.max_rotor_speed, 500)  # back-EMF above the supply: regenerating
    compiled = np.array([kernels.motor_current(prm, w, v) for w, v in zip(speed, voltage)])
    np.testing.assert_array_equal(compiled[:, 0], [kernels.motor_voltage(prm, v) for v in voltage])
    np.testing.assert_array_equal(compiled[:, 0], np.clip(voltage, spec.voltage_min, spec.voltage_max))
    reference = motor_current(spec, speed, voltage)
    np.testing.assert_allclose(compiled[:, 1], reference, rtol=1e-13, atol=1e-12)
    assert (reference < 0).any() and (reference > 0).any()


@pytest.mark.parametrize("name", VEHICLES)
def test_compiled_airframe_is_airframe_wrench(name):
    spec = get_vehicle(name)
    prm = params_of(spec)
    rng = np.random.default_rng(2)
    v_air = rng.uniform(-20.0, 20.0, (300, 3))
    omega = rng.uniform(-10.0, 10.0, (300, 3))
    compiled = np.array([kernels.airframe(prm, *v, *w) for v, w in zip(v_air, omega)])
    force, moment = airframe_wrench(spec, v_air, omega)
    np.testing.assert_allclose(compiled, np.concatenate([force, moment], axis=1), rtol=1e-13, atol=1e-15)
    assert np.all(np.sum(force * v_air, axis=1) < 0)  # drag opposes the airspeed
