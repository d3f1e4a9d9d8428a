"""Success rules check everything a task commands, heading included (issue 9).

The cases are hand-made states (position, rates and yaw set directly, the
expected verdict written from the task's stated rule) and hand-made episodes
(a slow spin just under Hover's rate bound must fail)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import multirotor_gym  # noqa: F401
from multirotor_gym.physics.state import euler_to_quat
from multirotor_gym.training.evaluate import EpisodeRecord, episode_metrics, success_window


def _venv(task: str, num_envs: int):
    venv = gym.make_vec(f"multirotor_gym/{task}-v0", num_envs=num_envs, vectorization_mode="vector_entry_point")
    venv.reset(seed=3)
    return venv


def _place(batch, yaw_offset_deg, rates, position_offset=None):
    """Put every env at its target (plus ``position_offset``), level, at the given yaw
    relative to its heading reference and body rates; returns info['success']."""
    sim, task = batch.sim, batch.task
    B = sim.num_envs
    state = sim.state.copy()
    state[:, 0:3] = task.target + (0.0 if position_offset is None else position_offset)
    state[:, 3:6] = task.velocity_ref
    yaw = task.yaw_ref + np.deg2rad(yaw_offset_deg)
    state[:, 6:10] = euler_to_quat(np.zeros(B), np.zeros(B), yaw)
    state[:, 10:13] = rates
    sim.state[:] = state
    sim.update_derived()
    return batch.info()["success"]


# yaw offset [deg], yaw rate [rad/s], expected verdict (Hover's rule: 0.1 m, 0.1 rad/s, 5 deg).
HOVER_CASES = [
    (0.0, 0.0, True),
    (4.0, 0.0, True),
    (-4.0, 0.05, True),
    (6.0, 0.0, False),
    (-6.0, 0.0, False),
    (88.0, 0.085, False),
    (180.0, 0.0, False),
    (0.0, 0.15, False),
]


@pytest.mark.parametrize("task", ["Hover", "WindHover"])
def test_hover_rules_need_heading(task):
    venv = _venv(task, len(HOVER_CASES))
    offsets = np.array([c[0] for c in HOVER_CASES])
    rates = np.zeros((len(HOVER_CASES), 3))
    rates[:, 2] = [c[1] for c in HOVER_CASES]
    expected = np.array([c[2] for c in HOVER_CASES])
    if task == "WindHover":  # no rate bound there: only the heading decides these cases
        expected = np.abs(offsets) < 5.0
    got = _place(venv.unwrapped.batch, offsets, rates)
    np.testing.assert_array_equal(got, expected)
    # Position still counts: 0.2 m off fails Hover (0.1 m), passes WindHover (0.5 m).
    got = _place(
        venv.unwrapped.batch,
        np.zeros(len(HOVER_CASES)),
        np.zeros((len(HOVER_CASES), 3)),
        position_offset=np.array([0.2, 0.0, 0.0]),
    )
    assert got.all() == (task == "WindHover")


def test_trajectory_and_waypoint_rules_need_heading():
    offsets = np.array([0.0, 4.0, 6.0, 45.0])
    expected = np.abs(offsets) < 5.0
    venv = _venv("Trajectory", len(offsets))
    np.testing.assert_array_equal(_place(venv.unwrapped.batch, offsets, np.zeros((4, 3))), expected)
    venv = _venv("Waypoint", len(offsets))
    task = venv.unwrapped.batch.task
    task.current[:] = task.num_waypoints  # course finished, holding at the last waypoint
    task.target[:] = task.waypoints[:, -1]
    np.testing.assert_array_equal(_place(venv.unwrapped.batch, offsets, np.zeros((4, 3))), expected)
    task.current[:] = task.num_waypoints - 1  # one waypoint short: never a success
    assert not _place(venv.unwrapped.batch, offsets, np.zeros((4, 3))).any()


def _episode(batch, yaw_deg_of_time, yaw_rate, seconds=10.0):
    """Per-step success flags of a hand-made Hover episode: at the target, level,
    yaw(t) as given (deg, relative to the heading reference), rate about z."""
    dt = batch.sim.control_dt
    flags = []
    for k in range(int(round(seconds / dt))):
        flags.append(bool(_place(batch, np.array([yaw_deg_of_time(k * dt)]), np.array([[0.0, 0.0, yaw_rate]]))[0]))
    n = len(flags)
    return EpisodeRecord(np.array(flags), np.zeros(n), np.zeros(n), False, dt)


def test_slow_spin_episode_fails_and_held_heading_succeeds():
    """The gamed Hover policy of issue 9: at the target, spinning at 0.085 rad/s
    (under the 0.1 rad/s bound) about 88 deg off the heading reference."""
    batch = _venv("Hover", 1).unwrapped.batch
    window = success_window("multirotor_gym/Hover-v0")
    spin = _episode(batch, lambda t: 88.0 - np.rad2deg(0.085) * (t - 10.0), 0.085)
    assert spin.success.sum() == 0
    assert episode_metrics(spin, window)["success"] == 0.0
    # The same episode turning onto the reference and holding it for the last 3 s succeeds.
    settle = _episode(batch, lambda t: max(0.0, 30.0 - 5.0 * t), 0.0)
    assert episode_metrics(settle, window)["success"] == 1.0
    # ... and fails when the heading is 6 deg off during the last 2 s.
    late = _episode(batch, lambda t: 6.0 if t > 8.5 else 0.0, 0.0)
    assert episode_metrics(late, window)["success"] == 0.0
