"""Action wrappers: rotor-speed commands and collective thrust + body rates."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import multirotor_gym  # noqa: F401
from multirotor_gym.physics import hover_speed_estimate
from multirotor_gym.wrappers import CTBRAction, RotorSpeedAction, VectorCTBRAction, VectorRotorSpeedAction


@pytest.mark.parametrize("vehicle", ["quad_x", "hex"])
def test_rotor_speed_commands_are_tracked(vehicle):
    env = RotorSpeedAction(gym.make("multirotor_gym/Hover-v0", vehicle=vehicle))
    env.reset(seed=0)
    spec = env.unwrapped.vehicle
    target = 1.1 * hover_speed_estimate(spec)
    a = np.full(spec.num_rotors, 2 * target / env.max_speed - 1, dtype=np.float32)
    for _ in range(20):  # 0.2 s: several closed-loop time constants (~12 ms)
        env.step(a)
    np.testing.assert_allclose(env.unwrapped.state[13:], target, rtol=0.02)


def test_ctbr_holds_commanded_rates_and_thrust():
    env = CTBRAction(gym.make("multirotor_gym/Hover-v0", tilt_max_deg=0.0, rate_max=0.0, speed_max=0.0))
    env.reset(seed=0)
    spec = env.unwrapped.vehicle
    hover_cmd = 2 * spec.weight / env.thrust_max - 1
    rate_cmd = np.array([0.5, -0.3, 0.4])  # rad/s
    a = np.concatenate([[hover_cmd], rate_cmd / env.rate_max]).astype(np.float32)
    for _ in range(40):
        env.step(a)
    np.testing.assert_allclose(env.unwrapped.state[10:13], rate_cmd, atol=0.05)
    # Level hover command: rates zero and the vehicle neither climbs nor sinks much.
    env.reset(seed=1)
    z0 = env.unwrapped.state[2]
    level = np.array([hover_cmd, 0, 0, 0], dtype=np.float32)
    for _ in range(100):
        env.step(level)
    assert np.abs(env.unwrapped.state[10:13]).max() < 0.05
    assert abs(env.unwrapped.state[2] - z0) < 1.0


def test_vector_wrappers_match_single():
    venv = VectorCTBRAction(
        gym.make_vec("multirotor_gym/Hover-v0", num_envs=2, vectorization_mode="vector_entry_point")
    )
    singles = [CTBRAction(gym.make("multirotor_gym/Hover-v0")) for _ in range(2)]
    vobs, _ = venv.reset(seed=5)
    sobs = [e.reset(seed=5 + i)[0] for i, e in enumerate(singles)]
    np.testing.assert_array_equal(vobs, np.array(sobs))
    rng = np.random.default_rng(0)
    for _ in range(20):
        a = rng.uniform(-0.2, 0.2, (2, 4)).astype(np.float32)
        a[:, 0] = -0.4
        vobs, *_ = venv.step(a)
        for i, e in enumerate(singles):
            np.testing.assert_array_equal(vobs[i], e.step(a[i])[0])
    rs = VectorRotorSpeedAction(
        gym.make_vec("multirotor_gym/Hover-v0", num_envs=3, vectorization_mode="vector_entry_point")
    )
    rs.reset(seed=0)
    obs, *_ = rs.step(np.zeros((3, 4), dtype=np.float32))
    assert obs.shape == (3, rs.single_observation_space.shape[0])
    assert rs.action_space.shape == (3, 4)


def test_ctbr_readouts_are_read_only_copies_of_the_loop_state():
    """The wrapper's public read-outs: T_max above the weight, rate_max as configured,
    the rate integral zero at reset, growing with a held rate error, and a copy (writing
    to it, or assigning a read-out, changes nothing)."""
    still = dict(tilt_max_deg=0.0, rate_max=0.0, speed_max=0.0)  # start at rest
    env = CTBRAction(gym.make("multirotor_gym/Hover-v0", **still), rate_max=(2.0, 3.0, 1.0))
    env.reset(seed=0)
    spec = env.unwrapped.vehicle
    assert env.thrust_max > spec.weight and env.max_speed > hover_speed_estimate(spec)
    np.testing.assert_array_equal(env.rate_max, [2.0, 3.0, 1.0])
    np.testing.assert_array_equal(env.rate_integral, np.zeros(3))
    env.step(np.array([0.0, 0.0, 0.5, 0.0], dtype=np.float32))  # ask q = 1.5 rad/s from rest
    integral = env.rate_integral
    assert integral.shape == (3,) and integral[1] > 0.0
    integral[:] = 99.0
    env.rate_max[:] = 99.0
    assert env.rate_integral[1] < 99.0 and env.rate_max[1] == 3.0
    for name in ("thrust_max", "rate_max", "rate_integral", "max_speed"):
        with pytest.raises(AttributeError):
            setattr(env, name, 0.0)
    venv = VectorCTBRAction(
        gym.make_vec("multirotor_gym/Hover-v0", num_envs=3, vectorization_mode="vector_entry_point")
    )
    venv.reset(seed=0)
    assert venv.rate_integral.shape == (3, 3) and venv.thrust_max == env.thrust_max
