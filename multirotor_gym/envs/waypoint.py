"""Waypoint-v0: fly through a sequence of random waypoints.

Episode start: as Hover (within 1 m of the first point of the course, tilt up to
20 deg); ``num_waypoints`` (4) waypoints follow, each 3 to 5 m from the one
before at 5 to 15 m altitude. The current waypoint counts as reached within
``reach_radius`` (0.3 m); the target then moves to the next one (the last one
is held). Episode: 20 s.

Task block of the observation (3 * ``lookahead``, default 6): the ``lookahead``
waypoints after the current one, relative to the vehicle, world NED [m] (or the
heading frame, see `multirotor_gym.envs.core`; the last waypoint repeats at the
end of the course). The current one is the position-error block.
Reward (ours): the common shaped terms of `DEFAULT_REWARD_WEIGHTS` on the current
waypoint, with the position and precision bonuses on the course left (distance
to the current waypoint plus the legs after it) rather than on the distance to
the current waypoint alone, plus ``progress`` (+10 per metre by which the course
left shrank in the step; a step's loss is capped at 0.5 m, 50 m/s at 100 Hz),
``waypoint`` (+10 each time one is reached) and ``approach`` (a potential difference,
weight 20: Phi(s') - Phi(s) with Phi = waypoints reached + exp(-d / 0.5 m), d the
distance to the current waypoint; its pull grows near the waypoint, and it telescopes,
so hovering anywhere collects nothing; a step's loss is capped at 0.25, 5 of reward) and
``course`` (+1 per step times the fraction of the course flown, 1 - course left / course
left at the start, clipped to [0, 1]: a step spent short of the end costs, so finishing
sooner pays); the velocity weight is 0.02. ``final_heading`` ((1 + cos(yaw - yaw_ref)) / 2)
and ``final_heading_precision`` (exp(-|yaw - yaw_ref| / 0.1 rad)), bonuses paid only once
every waypoint is reached, are off by default (weight 0): they let a recipe leave off the
common heading terms, which charge the heading all along the course (tried on quad_x: with
the heading free along the course the policy spins about down and misses the heading at the
end, 0-1 %; docs/experiments.md, stop 23). ``guidance`` (off by default) charges
min(|v - v_g|, 5 m/s), v_g a velocity toward the current waypoint at ``guidance_speed``
(1.5 m/s) that slows in proportion within the last metre of the course: circling a
waypoint or parking beside it, which progress and approach leave free, then costs. The
position and precision bonuses are on the course left so that reaching a waypoint (the
target jumps 3-5 m away) never costs bonus.
Success: every waypoint reached, and at the final step within 0.3 m of the
last with the heading within 5 deg of the heading reference (north, the yaw of
`reference()` and of the reward's heading term).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

from multirotor_gym.envs.base import MultirotorEnv
from multirotor_gym.envs.core import (
    HEADING_PRECISION_SCALE,
    PENALTY_CAPS,
    Task,
    check_number,
    initial_state_near_hover,
)
from multirotor_gym.envs.options import EnvOptions
from multirotor_gym.envs.vector import MultirotorVectorEnv
from multirotor_gym.layout import Field


@dataclass(frozen=True, kw_only=True)
class WaypointOptions(EnvOptions):
    """Waypoint-v0's options: the common `EnvOptions` and

    Attributes:
        num_waypoints: waypoints in the course, an integer in [1, 50].
        lookahead: waypoints after the current one in the observation, an integer in [0, 10].
        reach_radius: a waypoint counts as reached within this distance [m], in [0.05, 5].
        guidance_speed: the speed [m/s] of the ``guidance`` reward term's velocity, in [0.1, 10]
            (the term is off by default; this option changes nothing else).
    """

    num_waypoints: int = 4
    lookahead: int = 2
    reach_radius: float = 0.3
    guidance_speed: float = 1.5


#: Largest course length [m] one step may lose in the progress term (penalty <= 10 * 0.5).
PROGRESS_LOSS_CAP = 0.5
#: Length scale [m] of the approach potential exp(-d / APPROACH_SCALE).
APPROACH_SCALE = 0.5
#: Largest fall of the approach potential one step may be charged (penalty <= 20 * 0.25): at
#: 100 Hz a flight away from the waypoint at 12 m/s or more, at 10 Hz one of 1.2 m/s.
APPROACH_LOSS_CAP = 0.25
#: Course left [m] within which the guidance velocity slows down in proportion.
GUIDANCE_SLOWDOWN = 1.0


class WaypointTask(Task):
    name = "Waypoint"
    default_episode_seconds = 20.0
    success_window = 0.0
    # Negative weights on counts and distances: bonuses. Progress pays 10 per metre
    # of the course flown; the velocity penalty is light because moving is the task.
    reward_weights = {
        "waypoint": -10.0,
        "progress": -10.0,
        "approach": -20.0,
        "course": -1.0,
        "final_heading": 0.0,
        "final_heading_precision": 0.0,
        "guidance": 0.0,
        "velocity": 0.02,
    }
    penalty_caps = {"guidance": PENALTY_CAPS["velocity"]}  # the common velocity term's cap
    observation_blocks = (
        Field(
            "waypoints_ahead",
            "3L",
            "m",
            "the L = ``lookahead`` waypoints after the current one, relative to the "
            "vehicle (world NED, or the heading frame); the last repeats at the end of the course",
        ),
    )
    task_reward_terms = (
        Field("progress", 1, "bonus", "-weight * metres by which the course left shrank (a loss capped at 0.5 m)"),
        Field("waypoint", 1, "bonus", "-weight each time a waypoint is reached"),
        Field(
            "approach",
            1,
            "bonus",
            "-weight * (Phi(s') - Phi(s)), Phi = waypoints reached + exp(-d / 0.5 m), d to the current waypoint "
            "(a fall capped at 0.25)",
        ),
        Field("course", 1, "bonus", "-weight per step * the fraction of the course flown, in [0, 1]"),
        Field(
            "final_heading",
            1,
            "bonus",
            "-weight * (1 + cos(yaw - yaw_ref)) / 2 once every waypoint is reached (0 before; off by default)",
        ),
        Field(
            "final_heading_precision",
            1,
            "bonus",
            "-weight * exp(-|yaw - yaw_ref| / 0.1 rad) once every waypoint is reached (0 before; off by default)",
        ),
        Field(
            "guidance",
            1,
            "penalty",
            "weight * min(|v - v_g|, 5 m/s), v_g toward the current waypoint at ``guidance_speed``, slowing "
            "in proportion within 1 m of the course's end (off by default)",
        ),
    )

    options_class = WaypointOptions

    def __init__(self, sim, options: WaypointOptions, episode_seconds: float) -> None:
        super().__init__(sim, options, episode_seconds)
        num_waypoints, lookahead, reach_radius = options.num_waypoints, options.lookahead, options.reach_radius
        if (
            isinstance(num_waypoints, bool)
            or not isinstance(num_waypoints, numbers.Integral)
            or not 1 <= num_waypoints <= 50
        ):
            raise ValueError(f"num_waypoints must be an integer in [1, 50], got {num_waypoints!r}")
        if isinstance(lookahead, bool) or not isinstance(lookahead, numbers.Integral) or not 0 <= lookahead <= 10:
            raise ValueError(f"lookahead must be an integer in [0, 10], got {lookahead!r}")
        self.reach_radius = check_number("reach_radius", reach_radius, 0.05, 5.0, "m")
        self.guidance_speed = check_number("guidance_speed", options.guidance_speed, 0.1, 10.0, "m/s")
        self.num_waypoints = int(num_waypoints)
        self.lookahead = int(lookahead)
        B = sim.num_envs
        self.waypoints = np.zeros((B, num_waypoints, 3))
        self.current = np.zeros(B, dtype=np.int64)
        self._reached = np.zeros(B)
        # rest[b, j]: course length from waypoint j to the last one (0 for the last).
        self._rest = np.zeros((B, num_waypoints + 1))
        #: Per env: distance still to fly [m], to the current waypoint and along the legs after it.
        self.course_left = np.zeros(B)
        self._course_length = np.ones(B)  # course left at the episode's start
        self._progress = np.zeros(B)
        self._potential = np.zeros(B)
        self._approach = np.zeros(B)
        self._error = np.zeros((B, 3))  # to the current waypoint, as of the last advance()
        self._distance = np.zeros(B)

    def block_sizes(self):
        return {"L": self.lookahead}

    def observation_bounds(self):
        return {"waypoints_ahead": (-2 * self.bound, 2 * self.bound)}

    def sample_episode(self, index, rng):
        k, K = len(index), self.num_waypoints
        start = np.tile([0.0, 0.0, -10.0], (k, 1))
        points = np.empty((k, K, 3))
        prev = start
        for j in range(K):
            direction = rng.standard_normal((k, 3))
            direction[:, 2] *= 0.4  # mostly horizontal legs
            direction /= np.linalg.norm(direction, axis=1, keepdims=True)
            nxt = prev + direction * rng.uniform(3.0, 5.0, (k, 1))
            nxt[:, 2] = np.clip(nxt[:, 2], -15.0, -5.0)
            points[:, j] = nxt
            prev = nxt
        self.waypoints[index] = points
        self.current[index] = 0
        self.target[index] = points[:, 0]
        self.yaw_ref[index] = 0.0
        legs = np.linalg.norm(np.diff(points, axis=1), axis=2)  # (k, K - 1)
        rest = np.zeros((k, K + 1))
        rest[:, : K - 1] = np.cumsum(legs[:, ::-1], axis=1)[:, ::-1]
        self._rest[index] = rest
        states = initial_state_near_hover(self.sim, rng, start, 1.0, np.deg2rad(20.0), 0.5, 0.5, 0.1)
        distance = np.linalg.norm(points[:, 0] - states[:, 0:3], axis=1)
        self.course_left[index] = distance + rest[:, 0]
        self._course_length[index] = self.course_left[index]
        # _progress and _approach need no reset: advance() sets them for every env before they are read.
        self._potential[index] = np.exp(-distance / APPROACH_SCALE)
        return states

    def advance(self):
        error = self.position_error()
        distance = np.linalg.norm(error, axis=1)
        moving = (distance < self.reach_radius) & (self.current < self.num_waypoints)
        self._reached = moving.astype(float)
        if moving.any():
            # Only the envs that reached their waypoint get a new target and error.
            rows = np.flatnonzero(moving)
            self.current[rows] += 1
            self.target[rows] = self.waypoints[rows, np.minimum(self.current[rows], self.num_waypoints - 1)]
            error = self.position_error()
            distance[rows] = np.linalg.norm(error[rows], axis=1)
        # Kept for reward_terms (the vehicle does not move in between).
        self._error, self._distance = error, distance
        # Course left: to the current waypoint, then along the legs. It does not jump
        # when a waypoint is reached (the target moves on by exactly one leg).
        left = distance + self.bonus_offset()
        self._progress = self.course_left - left
        self.course_left = left
        # Ours: potential-based shaping (Ng, Harada and Russell 1999, without the discount).
        # Counting the waypoints reached keeps Phi rising when the target moves on.
        potential = self.current + np.exp(-distance / APPROACH_SCALE)
        self._approach = potential - self._potential
        self._potential = potential

    def bonus_offset(self):
        return self._rest[np.arange(self.sim.num_envs), self.current]

    def extra_obs(self):
        rows = np.arange(self.sim.num_envs)[:, None]
        ahead = np.minimum(self.current[:, None] + 1 + np.arange(self.lookahead), self.num_waypoints - 1)
        offsets = self.waypoints[rows, ahead] - self.sim.position[:, None, :]
        return self.to_observation_frame(offsets).reshape(self.sim.num_envs, -1)

    def reward_terms(self):
        # A step's lost progress is capped at PROGRESS_LOSS_CAP (m): at 100 Hz that is 50 m/s
        # away from the course, so the cap only binds at low control rates or near divergence;
        # the approach term's cap the same way, so that no step survived scores below a crash.
        # The final heading bonuses: the common heading terms' shapes (heading, heading_precision),
        # paid only once the course is flown: the success rule checks the heading at the end
        # alone, and the common terms, paid all along, slowed the flight (docs/experiments.md).
        # Bonuses, not penalties, so that reaching the last waypoint never costs reward.
        done = (self.current >= self.num_waypoints).astype(float)
        cos_gap, sin_gap = self.heading_gap()
        # Guidance (ours): a velocity toward the current waypoint, full speed until the last
        # metre of the course, so that circling a waypoint or parking beside it costs what
        # flying at it does not (progress and approach pay only for the distance closed).
        speed = self.guidance_speed * np.minimum(1.0, self.course_left / GUIDANCE_SLOWDOWN)
        guide = self._error * (speed / np.maximum(self._distance, 1e-9))[:, None]
        guidance_gap = np.linalg.norm(self.sim.velocity_world - guide, axis=1)
        return {
            "waypoint": self._reached,
            "progress": np.maximum(self._progress, -PROGRESS_LOSS_CAP),
            "approach": np.maximum(self._approach, -APPROACH_LOSS_CAP),
            "course": np.clip(1.0 - self.course_left / self._course_length, 0.0, 1.0),
            "final_heading": done * 0.5 * (1.0 + cos_gap),
            "final_heading_precision": done * np.exp(-np.abs(np.arctan2(sin_gap, cos_gap)) / HEADING_PRECISION_SCALE),
            "guidance": np.minimum(guidance_gap, self.penalty_caps["guidance"]),
        }

    def success(self, error, rate):
        return (self.current >= self.num_waypoints) & (error < self.reach_radius) & self.heading_held()


class WaypointEnv(MultirotorEnv):
    __doc__ = __doc__
    task_class = WaypointTask


class WaypointVectorEnv(MultirotorVectorEnv):
    __doc__ = __doc__
    task_class = WaypointTask
