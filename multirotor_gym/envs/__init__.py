"""Gymnasium environments and their registration under the ``multirotor_gym/`` namespace."""

from __future__ import annotations

import gymnasium as gym

from multirotor_gym.envs.base import MultirotorEnv
from multirotor_gym.envs.core import DEFAULT_REWARD_WEIGHTS, EpisodeBatch, Task
from multirotor_gym.envs.forward_flight import ForwardFlightEnv, ForwardFlightVectorEnv
from multirotor_gym.envs.hover import HoverEnv, HoverVectorEnv
from multirotor_gym.envs.options import EnvOptions
from multirotor_gym.envs.randomization import DEFAULT_RANDOMIZATION, Randomization
from multirotor_gym.envs.trajectory import TrajectoryEnv, TrajectoryVectorEnv
from multirotor_gym.envs.vector import MultirotorVectorEnv
from multirotor_gym.envs.waypoint import WaypointEnv, WaypointVectorEnv
from multirotor_gym.envs.wind_hover import WindHoverEnv, WindHoverVectorEnv

#: Registered ids -> (module, single env class, vector env class).
ENV_IDS = {
    "multirotor_gym/Hover-v0": ("hover", "HoverEnv", "HoverVectorEnv"),
    "multirotor_gym/Waypoint-v0": ("waypoint", "WaypointEnv", "WaypointVectorEnv"),
    "multirotor_gym/Trajectory-v0": ("trajectory", "TrajectoryEnv", "TrajectoryVectorEnv"),
    "multirotor_gym/ForwardFlight-v0": ("forward_flight", "ForwardFlightEnv", "ForwardFlightVectorEnv"),
    "multirotor_gym/WindHover-v0": ("wind_hover", "WindHoverEnv", "WindHoverVectorEnv"),
}


def register_envs() -> None:
    """Register every id (idempotent) with its options' defaults as ``kwargs`` and the
    default episode length as ``max_episode_steps`` (the envs also truncate by themselves
    at ``episode_seconds``, which is what their vector envs use)."""
    import importlib

    for env_id, (module, single, vector) in ENV_IDS.items():
        if env_id in gym.registry:
            continue
        task = getattr(importlib.import_module(f"multirotor_gym.envs.{module}"), single).task_class
        options = task.options_class
        gym.register(
            id=env_id,
            entry_point=f"multirotor_gym.envs.{module}:{single}",
            vector_entry_point=f"multirotor_gym.envs.{module}:{vector}",
            max_episode_steps=round(task.default_episode_seconds * options.defaults()["control_hz"]),
            kwargs=options.defaults(),
        )


__all__ = [
    "DEFAULT_RANDOMIZATION",
    "DEFAULT_REWARD_WEIGHTS",
    "ENV_IDS",
    "EnvOptions",
    "EpisodeBatch",
    "ForwardFlightEnv",
    "ForwardFlightVectorEnv",
    "HoverEnv",
    "HoverVectorEnv",
    "MultirotorEnv",
    "MultirotorVectorEnv",
    "Randomization",
    "Task",
    "TrajectoryEnv",
    "TrajectoryVectorEnv",
    "WaypointEnv",
    "WaypointVectorEnv",
    "WindHoverEnv",
    "WindHoverVectorEnv",
    "register_envs",
]
