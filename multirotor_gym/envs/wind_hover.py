"""WindHover-v0: hold position under steady wind, Dryden turbulence and gusts.

As Hover-v0 (same start, reward and success), with ``severity`` = "light",
"moderate" (default) or "severe" choosing the composite wind of
`multirotor_gym.wind.make_wind`: a steady mean wind from a random direction,
MIL-F-8785C Dryden turbulence and discrete 1-cosine gusts, all scaled with the
severity. A ``wind=`` argument replaces the composite. The policy does not
observe the wind; it enters the aerodynamics as air-relative velocity.
"""

from __future__ import annotations

from multirotor_gym.envs.base import MultirotorEnv
from multirotor_gym.envs.hover import HoverTask
from multirotor_gym.envs.vector import MultirotorVectorEnv

SEVERITIES = ("light", "moderate", "severe")


class WindHoverTask(HoverTask):
    name = "WindHover"

    @classmethod
    def prepare_options(cls, options):
        severity = options.pop("severity", "moderate")
        if severity not in SEVERITIES:
            raise ValueError(f"unknown severity {severity!r}; valid: {list(SEVERITIES)}")
        if options.get("wind") is None:
            options["wind"] = severity
        return options


class WindHoverEnv(MultirotorEnv):
    __doc__ = __doc__
    task_class = WindHoverTask


class WindHoverVectorEnv(MultirotorVectorEnv):
    __doc__ = __doc__
    task_class = WindHoverTask
