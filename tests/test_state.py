"""State layout and attitude helpers of `multirotor_gym.physics.state`."""

from __future__ import annotations

import numpy as np

from multirotor_gym.physics.state import (
    N_BODY,
    POSITION,
    QUATERNION,
    RATES,
    ROTOR_SPEED,
    VELOCITY,
    euler_to_quat,
    quat_multiply,
    quat_to_rotation,
    state_size,
)


def _unit_quaternions(rng, shape):
    q = rng.standard_normal(shape + (4,))
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def test_slices_tile_the_state_row():
    n = 6
    index = np.arange(state_size(n))
    parts = [index[s] for s in (POSITION, VELOCITY, QUATERNION, RATES, ROTOR_SPEED)]
    assert [len(p) for p in parts] == [3, 3, 4, 3, n]
    np.testing.assert_array_equal(np.concatenate(parts), index)
    assert ROTOR_SPEED.start == N_BODY


def test_quat_multiply_composes_rotations():
    """R(p * q) = R(p) R(q) (Hamilton product, scalar first), with broadcasting of the
    leading axes; the identity is neutral and |p * q| = |p| |q|."""
    rng = np.random.default_rng(3)
    p, q = _unit_quaternions(rng, (50,)), _unit_quaternions(rng, (50,))
    np.testing.assert_allclose(
        quat_to_rotation(quat_multiply(p, q)), quat_to_rotation(p) @ quat_to_rotation(q), atol=1e-14
    )
    np.testing.assert_array_equal(quat_multiply(np.array([1.0, 0, 0, 0]), q), q)
    scaled = quat_multiply(2.0 * p, 3.0 * q)
    np.testing.assert_allclose(np.linalg.norm(scaled, axis=-1), 6.0, rtol=1e-14)
    grid = quat_multiply(p[:, None], q[None, :5])
    assert grid.shape == (50, 5, 4)
    np.testing.assert_array_equal(grid[7, 3], quat_multiply(p[7], q[3]))


def test_yaw_then_roll_is_the_euler_quaternion():
    """Z-Y-X Euler angles compose as yaw * pitch * roll (aerospace convention)."""
    rng = np.random.default_rng(4)
    roll, pitch, yaw = rng.uniform(-1.0, 1.0, (3, 20))
    zero = np.zeros(20)
    composed = quat_multiply(
        quat_multiply(euler_to_quat(zero, zero, yaw), euler_to_quat(zero, pitch, zero)), euler_to_quat(roll, zero, zero)
    )
    np.testing.assert_allclose(composed, euler_to_quat(roll, pitch, yaw), atol=1e-15)
