"""Hover-v0: reach and hold a target position from a random nearby start.

Episode start: the target sits at 10 m altitude; the vehicle starts within
``start_radius`` (2 m) of it with tilt up to ``tilt_max_deg`` (45 deg) about a
random horizontal axis, random heading, body rates up to ``rate_max`` (1 rad/s)
per axis, velocity up to ``speed_max`` (1 m/s) per axis and rotor speeds within
+-20 % of hover. Episode: 10 s at 100 Hz (1000 steps). Heading reference
(``yaw_target``): a world heading in rad (0, north, by default) or "start", the
episode's start heading (hold the heading rather than turn to one).

Reward per step (weights in `DEFAULT_REWARD_WEIGHTS`, override with
``reward_weights=``): 1 (alive) + exp(-|e| / 1 m) + 2 exp(-|e| / 0.1 m)
- 0.05 min(|v|, 5) - 0.1 (1 - cos tilt) - 0.3 (1 - cos(yaw - yaw_ref)) - 0.05 min(|omega|, 5)
- 0.1 mean(delta action^2) - 0.01 min(P / P_hover, 5) + 1 [success condition
below holds], with e the position error and P the electrical power from the
motor model; -10 once on a crash. The weights that differ from the common
defaults (precision 2, rate 0.05, heading 0.3) were chosen by the PPO experiments
of the documentation's experiment log (docs/experiments.md).
Task block of the observation: empty.
Success (evaluation): within 0.1 m of the target, body rates below 0.1 rad/s
and heading within 5 deg of the heading reference, at every step of the last
2 s. The heading bound matters: without it a policy that yaws steadily at just
under 0.1 rad/s (and never holds the commanded heading) passed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multirotor_gym.envs.base import MultirotorEnv
from multirotor_gym.envs.core import Task, initial_state_near_hover
from multirotor_gym.envs.options import EnvOptions
from multirotor_gym.envs.vector import MultirotorVectorEnv
from multirotor_gym.physics.state import quat_to_euler

HOVER_ALTITUDE = 10.0


@dataclass(frozen=True, kw_only=True)
class HoverOptions(EnvOptions):
    """Hover-v0's options: the common `EnvOptions` and

    Attributes:
        start_radius: the start lies within this distance of the target [m], in [0, 10].
        tilt_max_deg: largest initial tilt [deg], in [0, 90].
        rate_max: largest initial body rate per axis [rad/s], in [0, 10].
        speed_max: largest initial velocity per axis [m/s], in [0, 10].
        yaw_target: heading reference, a world heading in [-pi, pi] rad (0: north) or
            "start" (hold the episode's start heading).
    """

    start_radius: float = 2.0
    tilt_max_deg: float = 45.0
    rate_max: float = 1.0
    speed_max: float = 1.0
    yaw_target: float | str = 0.0


class HoverTask(Task):
    name = "Hover"
    default_episode_seconds = 10.0
    reward_weights = {"precision": 2.0, "rate": 0.05, "heading": 0.3}

    options_class = HoverOptions

    def __init__(self, sim, options: HoverOptions, episode_seconds: float) -> None:
        super().__init__(sim, options, episode_seconds)
        yaw_target, start_radius, tilt_max_deg = options.yaw_target, options.start_radius, options.tilt_max_deg
        rate_max, speed_max = options.rate_max, options.speed_max
        if not (yaw_target == "start" or (isinstance(yaw_target, (int, float)) and abs(yaw_target) <= np.pi)):
            raise ValueError(f"yaw_target must be 'start' or a heading in [-pi, pi] rad, got {yaw_target!r}")
        self.yaw_target = yaw_target
        for key, value, hi in (
            ("start_radius", start_radius, 10.0),
            ("tilt_max_deg", tilt_max_deg, 90.0),
            ("rate_max", rate_max, 10.0),
            ("speed_max", speed_max, 10.0),
        ):
            if not (isinstance(value, (int, float)) and 0.0 <= value <= hi):
                raise ValueError(f"{key} must be in [0, {hi}], got {value!r}")
        self.start_radius = float(start_radius)
        self.tilt_max = np.deg2rad(tilt_max_deg)
        self.rate_max = float(rate_max)
        self.speed_max = float(speed_max)

    def sample_episode(self, index, rng):
        self.target[index] = [0.0, 0.0, -HOVER_ALTITUDE]
        states = initial_state_near_hover(
            self.sim, rng, self.target[index], self.start_radius, self.tilt_max, self.rate_max, self.speed_max, 0.2
        )
        if self.yaw_target == "start":
            self.yaw_ref[index] = quat_to_euler(states[:, 6:10])[..., 2]
        else:
            self.yaw_ref[index] = self.yaw_target
        return states

    def success(self, error, rate):
        return (error < 0.1) & (rate < 0.1) & self.heading_held()


class HoverEnv(MultirotorEnv):
    __doc__ = __doc__
    task_class = HoverTask


class HoverVectorEnv(MultirotorVectorEnv):
    __doc__ = __doc__
    task_class = HoverTask
