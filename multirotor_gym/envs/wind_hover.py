"""WindHover-v0: hold position under steady wind, Dryden turbulence and gusts.

As Hover-v0 (same start and reward), with ``severity`` = "light",
"moderate" (default) or "severe" choosing the composite wind of
`multirotor_gym.wind.make_wind`: a steady mean wind from a random direction,
MIL-F-8785C Dryden turbulence and discrete 1-cosine gusts, all scaled with the
severity. A ``wind=`` argument replaces the composite. The policy does not
observe the wind; it enters the aerodynamics as air-relative velocity.

The wind builds up over the first ``wind_ramp_s`` (1 s) of each episode
(`multirotor_gym.wind.WindRamp`, a 1-cosine ramp; ours): released at up to
45 deg tilt into the full moderate wind and gust at t = 0 (up to 12 m/s in one
step), a vehicle flips before any controller can act, which tests the start
rather than the hover (docs/experiments.md: every crash of the 78 % PPO policy
was that). ``wind_ramp_s=0`` gives the wind from the first step.

Success (evaluation, ours): within 0.5 m of the target and heading within
5 deg of the heading reference for the last 2 s. Hover's 0.1 m and 0.1 rad/s
box is not a fair test under turbulence: the cascaded baseline, which holds
0.1 m in still air, is shaken out of it by moderate turbulence.
"""

from __future__ import annotations

from dataclasses import dataclass

from multirotor_gym.envs.base import MultirotorEnv
from multirotor_gym.envs.hover import HoverOptions, HoverTask
from multirotor_gym.envs.simulation import check_number
from multirotor_gym.envs.vector import MultirotorVectorEnv

SEVERITIES = ("light", "moderate", "severe")
MAX_WIND_RAMP = 10.0  # s: the whole default episode


@dataclass(frozen=True, kw_only=True)
class WindHoverOptions(HoverOptions):
    """WindHover-v0's options: Hover-v0's and

    Attributes:
        severity: "light", "moderate" (default) or "severe": the composite wind used
            when ``wind`` is None.
        wind_ramp_s: the wind (composite or ``wind``) builds up over this many seconds
            after each reset [s], in [0, 10]; 0: full wind from the first step.
    """

    severity: str = "moderate"
    wind_ramp_s: float = 1.0


class WindHoverTask(HoverTask):
    name = "WindHover"

    options_class = WindHoverOptions

    @classmethod
    def wind_of(cls, options):
        if options.severity not in SEVERITIES:
            raise ValueError(f"unknown severity {options.severity!r}; valid: {list(SEVERITIES)}")
        return options.severity if options.wind is None else options.wind

    @classmethod
    def wind_ramp_of(cls, options):
        return check_number("wind_ramp_s", options.wind_ramp_s, 0.0, MAX_WIND_RAMP, "s")

    def success(self, error, rate):
        return (error < 0.5) & self.heading_held()


class WindHoverEnv(MultirotorEnv):
    __doc__ = __doc__
    task_class = WindHoverTask


class WindHoverVectorEnv(MultirotorVectorEnv):
    __doc__ = __doc__
    task_class = WindHoverTask
