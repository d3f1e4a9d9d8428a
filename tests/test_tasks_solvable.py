"""Each task is solvable: the cascaded baseline controller (agents/controllers)
completes every env id for every preset through the raw voltage interface,
judged by the evaluation's own success definition
(`multirotor_gym.training.evaluate`).

Tolerances: every episode of 4 seeded ones succeeds (Hover: within 0.1 m with
rates below 0.1 rad/s and heading within 5 deg for the last 2 s; Waypoint: all
waypoints reached, heading within 5 deg at the end; Trajectory: within 0.15 m of
the reference and heading within 5 deg for the last 2 s; ForwardFlight:
air-velocity error < 1 m/s, altitude error < 0.5 m, heading error < 10 deg for the
last 1 s; WindHover, "moderate" turbulence and gusts unknown to the controller:
within 0.5 m and heading within 5 deg for the last 2 s).
"""

from __future__ import annotations

import pytest

from multirotor_gym import get_vehicle
from multirotor_gym.agents.controllers import ControllerPolicy
from multirotor_gym.training.evaluate import episode_metrics, run_episodes, success_window

# closed-loop flights of every id and preset: the slow suite (`-m "not slow"` skips them)
pytestmark = pytest.mark.slow

VEHICLES = ["quad_x", "quad_plus", "hex"]
EPISODES = 4


def fly(env_id, vehicle, **kwargs):
    policy = ControllerPolicy(get_vehicle(vehicle))
    return run_episodes(env_id, policy, episodes=EPISODES, seed=123, vehicle=vehicle, **kwargs)


@pytest.mark.parametrize("vehicle", VEHICLES)
@pytest.mark.parametrize("task", ["Hover", "Waypoint", "Trajectory", "ForwardFlight", "WindHover"])
def test_controller_completes_task(task, vehicle):
    env_id = f"multirotor_gym/{task}-v0"
    records = fly(env_id, vehicle)
    metrics = [episode_metrics(r, success_window(env_id)) for r in records]
    assert len(metrics) == EPISODES
    assert all(m["crash"] == 0 for m in metrics)
    assert all(m["success"] == 1 for m in metrics), [round(m["mean_error"], 3) for m in metrics]
