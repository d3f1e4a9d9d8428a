"""ForwardFlight-v0: track a commanded airspeed and heading at constant altitude.

Commands: airspeed V_cmd in [``min_airspeed``, ``max_airspeed``] (0 to 18 m/s,
the paper's envelope) and heading psi_cmd, redrawn every ``command_period``
(5 s); the altitude to hold is 10 m. Episode start: the level-flight trim
(`multirotor_gym.physics.trim`) at the first command, interpolated from a table
of trims at 1 m/s spacing. Episode: 20 s. Wide-envelope effects of Model 1 (rotor
H-force, inflow change and thrust loss with speed) matter here.

The position-error block holds only the altitude error (north and east zero).
Task block of the observation (7): commanded air velocity in the world's
horizontal plane V_cmd (cos psi_cmd, sin psi_cmd) (2) [m/s], air-velocity error
(v - v_wind) - V_cmd (cos, sin, 0) in the world frame (3) [m/s] (both turned into
the heading frame with ``observation_frame="heading"``), and the heading
error as (sin, cos)(psi - psi_cmd) (2).
Reward: the common terms (position = altitude error; velocity weight 0), plus
``airspeed`` 0.5 * min(|air-velocity error|, 10 m/s) and ``heading`` 0.5 * (1 - cos heading
error), with an alive bonus of 7.2 instead of 1 (ours): the penalties of a step survived
sum to at most 7.15 (0.5 * 10 + the common terms' 2.15), so no step survived scores below
0 and ending the episode never pays. The bonus is derived from the weights
(`Task.alive_outweighs_penalties`), so it follows a user's ``reward_weights`` unless they
set "alive" themselves. With alive 1 a new command cost a flown transient
-120 to -320 in discounted return (gamma 0.99, the cascaded baseline's flights) against
-10 for a crash, and PPO learnt to crash 1.4 s after the first command change.
Success: air-velocity error below 1 m/s, altitude error below 0.5 m and heading
error below 10 deg.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass

import numpy as np

from multirotor_gym.envs.base import MultirotorEnv
from multirotor_gym.envs.core import Task, check_number
from multirotor_gym.envs.options import EnvOptions
from multirotor_gym.envs.vector import MultirotorVectorEnv
from multirotor_gym.layout import Field
from multirotor_gym.physics.state import euler_to_quat
from multirotor_gym.physics.trim import MAX_TRIM_AIRSPEED, trim

ALTITUDE = 10.0
#: ForwardFlight holds its commanded heading within 10 deg (the hover tasks: 5 deg).
HEADING_TOLERANCE = math.radians(10.0)
#: The airspeed penalty's cap [m/s]: with it the penalties of a step survived are bounded
#: (at the default weights 0.5 * 10 + 2.15, the common terms' worst), and the alive bonus
#: outweighs them (`Task.alive_outweighs_penalties`).
AIRSPEED_ERROR_CAP = 10.0


@dataclass(frozen=True, kw_only=True)
class ForwardFlightOptions(EnvOptions):
    """ForwardFlight-v0's options: the common `EnvOptions` and

    Attributes:
        min_airspeed: lowest commanded airspeed [m/s], in [0, 18].
        max_airspeed: highest commanded airspeed [m/s], in [min_airspeed, 18].
        command_period: a new (airspeed, heading) command every this many seconds, in (0, 3600].
    """

    min_airspeed: float = 0.0
    max_airspeed: float = MAX_TRIM_AIRSPEED
    command_period: float = 5.0


_TRIM_TABLES: dict[str, tuple[np.ndarray, ...]] = {}


def trim_table(spec, model):
    """Trims at 0, 1, ..., 18 m/s (cached per vehicle and model): airspeeds,
    (roll, pitch), body velocities and rotor speeds."""
    key = json.dumps([spec.to_dict(), model], sort_keys=True)
    if key not in _TRIM_TABLES:
        speeds = np.arange(0.0, MAX_TRIM_AIRSPEED + 0.5, 1.0)
        results = [trim(spec, v, model=model) for v in speeds]
        _TRIM_TABLES[key] = (
            speeds,
            np.array([[r.roll, r.pitch] for r in results]),
            np.array([r.body_velocity for r in results]),
            np.array([r.rotor_speed for r in results]),
        )
    return _TRIM_TABLES[key]


class ForwardFlightTask(Task):
    name = "ForwardFlight"
    default_episode_seconds = 20.0
    success_window = 1.0
    observation_blocks = (
        Field(
            "air_velocity_command", 2, "m/s", "V_cmd (cos psi_cmd, sin psi_cmd), world horizontal (or heading frame)"
        ),
        Field("air_velocity_error", 3, "m/s", "(v - v_wind) - V_cmd (cos, sin, 0), world (or heading frame)"),
        Field("heading_command_error", 2, "-", "sin, cos of (psi - psi_cmd)"),
    )
    task_reward_terms = (Field("airspeed", 1, "penalty", "weight * min(|air-velocity error|, 10 m/s)"),)
    reward_weights = {"velocity": 0.0, "airspeed": 0.5, "heading": 0.5}  # heading: common
    alive_outweighs_penalties = True  # 7.2 at these weights
    penalty_caps = {"airspeed": AIRSPEED_ERROR_CAP}
    # North and east of the position error (altitude only) and of its integral.
    structural_zeros = (("position_error", 0), ("position_error", 1), ("error_integral", 0), ("error_integral", 1))

    options_class = ForwardFlightOptions

    def __init__(self, sim, options: ForwardFlightOptions, episode_seconds: float) -> None:
        super().__init__(sim, options, episode_seconds)
        min_airspeed, max_airspeed, command_period = options.min_airspeed, options.max_airspeed, options.command_period
        lo = check_number("min_airspeed", min_airspeed, 0.0, MAX_TRIM_AIRSPEED, "m/s")
        hi = check_number("max_airspeed", max_airspeed, 0.0, MAX_TRIM_AIRSPEED, "m/s")
        if lo > hi:
            raise ValueError(f"min_airspeed ({lo:g} m/s) must not exceed max_airspeed ({hi:g} m/s)")
        self.min_airspeed, self.max_airspeed = lo, hi
        self.command_period = check_number("command_period", command_period, 0.0, 3600.0, "s", low_open=True)
        B = sim.num_envs
        self.airspeed_cmd = np.zeros(B)
        self.next_command = np.zeros(B)
        self.table = trim_table(sim.spec, sim.model)

    def observation_bounds(self):
        return {
            "air_velocity_command": (-20.0, 20.0),
            "air_velocity_error": (-40.0, 40.0),
            "heading_command_error": (-1.0, 1.0),
        }

    def _command(self, index, rng):
        k = len(index)
        self.airspeed_cmd[index] = rng.uniform(self.min_airspeed, self.max_airspeed, (k,))
        self.yaw_ref[index] = rng.uniform(-np.pi, np.pi, (k,))
        self.next_command[index] = self.sim.time[index] + self.command_period
        psi = self.yaw_ref[index]
        self.velocity_ref[index] = self.airspeed_cmd[index, None] * np.stack([np.cos(psi), np.sin(psi), 0 * psi], 1)

    def sample_episode(self, index, rng):
        k = len(index)
        self.sim.time[index] = 0.0
        self._command(index, rng)
        speeds, attitude, v_body, rotor = self.table
        V = self.airspeed_cmd[index]

        def interp(table):
            return np.stack([np.interp(V, speeds, col) for col in table.T], axis=1)

        roll_pitch = interp(attitude)
        state = np.zeros((k, self.sim.state.shape[1]))
        state[:, 2] = -ALTITUDE
        state[:, 3:6] = interp(v_body)
        state[:, 6:10] = euler_to_quat(roll_pitch[:, 0], roll_pitch[:, 1], self.yaw_ref[index])
        state[:, 13:] = interp(rotor)
        self.target[index] = [0.0, 0.0, -ALTITUDE]
        return state

    def advance(self):
        # No new command at the very end: the last one is what the episode is judged on.
        t = self.sim.time
        due = np.flatnonzero((t >= self.next_command - 1e-9) & (t < self.episode_seconds - 1e-9))
        if due.size:
            self._command(due, self.sim.random.view(due))

    def position_error(self):
        err = np.zeros((self.sim.num_envs, 3))
        err[:, 2] = -ALTITUDE - self.sim.position[:, 2]
        return err

    def reference(self):
        ref = super().reference()
        ref["position"] = np.where(np.arange(3) == 2, -ALTITUDE, np.nan) * np.ones((self.sim.num_envs, 1))
        return ref

    def air_velocity_error(self) -> np.ndarray:
        """Per env: air velocity minus the commanded one, world NED (B, 3) [m/s]."""
        return self.sim.velocity_world - self.sim.wind_world - self.velocity_ref

    def _heading_error(self):
        r = self.sim.rotation
        psi = np.arctan2(r[:, 1, 0], r[:, 0, 0])
        return psi - self.yaw_ref

    def extra_obs(self):
        d = self._heading_error()
        return np.concatenate(
            [
                self.to_observation_frame(self.velocity_ref)[:, :2],
                self.to_observation_frame(self.air_velocity_error()),
                np.sin(d)[:, None],
                np.cos(d)[:, None],
            ],
            1,
        )

    def reward_terms(self):
        # Capped like the common terms: the alive bonus outweighs the penalties of a step survived.
        return {"airspeed": np.minimum(np.linalg.norm(self.air_velocity_error(), axis=1), AIRSPEED_ERROR_CAP)}

    def success(self, error, rate):
        return (
            (np.linalg.norm(self.air_velocity_error(), axis=1) < 1.0)
            & (error < 0.5)
            & self.heading_held(HEADING_TOLERANCE)
        )


class ForwardFlightEnv(MultirotorEnv):
    __doc__ = __doc__
    task_class = ForwardFlightTask


class ForwardFlightVectorEnv(MultirotorVectorEnv):
    __doc__ = __doc__
    task_class = ForwardFlightTask
