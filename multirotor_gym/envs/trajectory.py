"""Trajectory-v0: track a time-parameterised path.

Paths (``path=``): "circle" (radius 1.5-3 m, 0.3-0.8 rad/s), "lemniscate"
(Gerono figure eight, 2-3 m, 0.3-0.6 rad/s), "random" (a smooth random path:
per axis, a sum of three sinusoids with random amplitudes, 0.1-0.5 rad/s, and
phases; vertical amplitudes a third of the horizontal ones) or "mixed" (one of
the three per episode, the default). Every path is a per-axis sum of
sinusoids about a centre at 10 m altitude, so reference velocity and
acceleration are exact. The vehicle starts within 0.5 m of the path's start
with tilt up to 15 deg. Episode: 15 s.

Task block of the observation (12): reference position at t + 0.5, 1.0 and
1.5 s relative to the vehicle (3 x 3, world NED [m]) and the reference
velocity now (3) [m/s] (or all four in the heading frame, see
`multirotor_gym.envs.core`). The position-error block is the reference now.
Reward: the common shaped terms of `DEFAULT_REWARD_WEIGHTS`, velocity measured
against the reference velocity.
Success: within 0.15 m of the reference and heading within 5 deg of the
heading reference (north, the yaw of `reference()` and of the reward's heading
term) for the last 2 s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from multirotor_gym.envs.base import MultirotorEnv
from multirotor_gym.envs.core import Task, initial_state_near_hover
from multirotor_gym.envs.options import EnvOptions
from multirotor_gym.envs.vector import MultirotorVectorEnv
from multirotor_gym.layout import Field

PATHS = ("circle", "lemniscate", "random", "mixed")
PREVIEW = np.array([0.5, 1.0, 1.5])
TERMS = 3
CENTRE = np.array([0.0, 0.0, -10.0])


@dataclass(frozen=True, kw_only=True)
class TrajectoryOptions(EnvOptions):
    """Trajectory-v0's options: the common `EnvOptions` and

    Attributes:
        path: "circle", "lemniscate", "random" (sums of sines) or "mixed" (one of the three per episode).
    """

    path: str = "mixed"


class TrajectoryTask(Task):
    name = "Trajectory"
    default_episode_seconds = 15.0
    observation_blocks = (
        Field(
            "reference_preview",
            3 * len(PREVIEW),
            "m",
            "reference position at t + 0.5, 1.0, 1.5 s relative to the vehicle (world NED, or the heading frame)",
        ),
        Field("reference_velocity", 3, "m/s", "reference velocity now (world NED, or the heading frame)"),
    )

    options_class = TrajectoryOptions

    def __init__(self, sim, options: TrajectoryOptions, episode_seconds: float) -> None:
        super().__init__(sim, options, episode_seconds)
        path = options.path
        if path not in PATHS:
            raise ValueError(f"unknown path {path!r}; valid: {list(PATHS)}")
        self.path = path
        B = sim.num_envs
        self.amp = np.zeros((B, 3, TERMS))
        self.freq = np.zeros((B, 3, TERMS))
        self.phase = np.zeros((B, 3, TERMS))

    def observation_bounds(self):
        return {"reference_preview": (-2 * self.bound, 2 * self.bound), "reference_velocity": (-20.0, 20.0)}

    def _draw_path(self, rng, k):
        amp, freq, phase = np.zeros((k, 3, TERMS)), np.zeros((k, 3, TERMS)), np.zeros((k, 3, TERMS))
        kinds = rng.integers(0, 3, (k,)) if self.path == "mixed" else np.full(k, PATHS.index(self.path))
        r = rng.uniform(1.5, 3.0, (k,))
        w_circle = rng.uniform(0.3, 0.8, (k,))
        a = rng.uniform(2.0, 3.0, (k,))
        w_lem = rng.uniform(0.3, 0.6, (k,))
        rand_amp = rng.uniform(0.5, 1.5, (k, 3, TERMS)) * np.array([1.0, 1.0, 1 / 3])[None, :, None]
        rand_freq = rng.uniform(0.1, 0.5, (k, 3, TERMS))
        rand_phase = rng.uniform(0, 2 * np.pi, (k, 3, TERMS))
        for j in range(k):
            if kinds[j] == 0:  # x = r cos(wt), y = r sin(wt)
                amp[j, 0, 0], freq[j, 0, 0], phase[j, 0, 0] = r[j], w_circle[j], np.pi / 2
                amp[j, 1, 0], freq[j, 1, 0] = r[j], w_circle[j]
            elif kinds[j] == 1:  # Gerono: x = a sin(wt), y = a/2 sin(2wt)
                amp[j, 0, 0], freq[j, 0, 0] = a[j], w_lem[j]
                amp[j, 1, 0], freq[j, 1, 0] = a[j] / 2, 2 * w_lem[j]
            else:
                amp[j], freq[j], phase[j] = rand_amp[j], rand_freq[j], rand_phase[j]
        return amp, freq, phase

    def _evaluate(self, t, rows=slice(None)):
        """Reference position, velocity, acceleration at times t (k,) for envs ``rows``."""
        arg = self.freq[rows] * t[:, None, None] + self.phase[rows]
        a, w = self.amp[rows], self.freq[rows]
        pos = CENTRE + (a * np.sin(arg)).sum(-1)
        vel = (a * w * np.cos(arg)).sum(-1)
        acc = -(a * w * w * np.sin(arg)).sum(-1)
        return pos, vel, acc

    def sample_episode(self, index, rng):
        k = len(index)
        self.amp[index], self.freq[index], self.phase[index] = self._draw_path(rng, k)
        pos, vel, acc = self._evaluate(np.zeros(k), index)
        self.target[index], self.velocity_ref[index], self.acceleration_ref[index] = pos, vel, acc
        self.yaw_ref[index] = 0.0
        return initial_state_near_hover(self.sim, rng, pos, 0.5, np.deg2rad(15.0), 0.3, 0.3, 0.1)

    def advance(self):
        self.target[:], self.velocity_ref[:], self.acceleration_ref[:] = self._evaluate(self.sim.time)

    def extra_obs(self):
        t = self.sim.time
        previews = [self.to_observation_frame(self._evaluate(t + dt)[0] - self.sim.position) for dt in PREVIEW]
        return np.concatenate(previews + [self.to_observation_frame(self.velocity_ref)], axis=1)

    def reference_path(self, env: int, seconds: float = 3.0) -> np.ndarray:
        """Upcoming reference positions of env ``env`` (for rendering), (30, 3)."""
        t = self.sim.time[env] + np.linspace(0.0, seconds, 30)
        return self._evaluate(t, np.full(t.size, env))[0]

    def success(self, error, rate):
        return (error < 0.15) & self.heading_held()


class TrajectoryEnv(MultirotorEnv):
    __doc__ = __doc__
    task_class = TrajectoryTask


class TrajectoryVectorEnv(MultirotorVectorEnv):
    __doc__ = __doc__
    task_class = TrajectoryTask
