"""Wind models: batched (B envs), seeded, pure numpy. World frame NED, SI units.

Every model follows `WindModel`::

    wind.reset(num_envs, rng)                   # B independent realisations
    w = wind.step(dt, position, velocity)       # (B, 3) NED wind [m/s], held over dt
    wind.reset_envs(indices, rng)               # re-draw only those envs (autoreset)

and the physics core takes ``w`` as its ``wind`` argument (it forms the
air-relative velocity itself). Models add: ``a + b`` is a `WindSum`.

* `NoWind`, `ConstantWind`: still air and steady wind.
* `DrydenTurbulence`: MIL-F-8785C low-altitude Dryden turbulence, exactly
  discretised (right variance and correlation at any dt).
* `OneCosineGust`: MIL-F-8785C discrete 1-cosine gust.
* `RandomHeading`: a model turned by a random per-env heading.
* `WindRamp`: a model that builds up smoothly over its first seconds after reset.
* `WindScale`: a model scaled by a factor drawn per env at each reset (severity spread).
* `make_wind`, `wind_from_severity`: ready-made winds.
"""

from __future__ import annotations

import numbers

from multirotor_gym.wind.base import FOOT, KNOT, MAX_WIND_SPEED, WindModel, WindNotResetError, WindSum, check_real
from multirotor_gym.wind.constant import ConstantWind, NoWind, wind_velocity
from multirotor_gym.wind.dryden import (
    DRYDEN_W20,
    DrydenTurbulence,
    dryden_intensities,
    dryden_scale_lengths,
)
from multirotor_gym.wind.gust import OneCosineGust, one_cosine
from multirotor_gym.wind.heading import RandomHeading
from multirotor_gym.wind.ramp import WindRamp, ramp_factor
from multirotor_gym.wind.scale import MAX_WIND_SCALE, WindScale

#: Severity names accepted by `make_wind` and their `wind_from_severity` level.
SEVERITY_LEVELS: dict[str, float] = {"light": 1.0 / 3.0, "moderate": 2.0 / 3.0, "severe": 1.0}

#: `wind_from_severity` at level 1 (it scales linearly with the level).
MAX_W20 = 45.0 * KNOT  # MIL-F-8785C "severe"
MAX_MEAN_WIND = 12.0  # m/s
MAX_GUST = 6.0  # m/s
GUST_LENGTH = 10.0  # m
GUST_WINDOW = 10.0  # s: gust start times are uniform in [0, GUST_WINDOW)


def wind_from_severity(severity: float) -> WindModel:
    """Composite wind (mean wind + Dryden turbulence + one gust) of a level in [0, 1].

    Every number scales linearly with ``severity``; 1/3, 2/3 and 1 are the
    named levels of `make_wind`:

    | quantity | 1/3 | 2/3 | 1 | unit |
    |---|---|---|---|---|
    | Dryden W20 (MIL-F-8785C) | 15 | 30 | 45 | kt |
    | mean wind speed | 4 | 8 | 12 | m/s |
    | 1-cosine gust magnitude | 2 | 4 | 6 | m/s |

    The Dryden W20 matches the specification's light / moderate / severe
    turbulence; the mean-wind and gust numbers are this package's choice,
    sized for small multirotors (a few kg). The mean wind is horizontal and
    blows from a random direction per env, the turbulence axes follow it, the
    gust (length 10 m, horizontal, its own random direction) starts at a
    random time in [0, 10) s after reset. Built as
    ``RandomHeading(DrydenTurbulence(..., mean_wind=(U, 0, 0)) + OneCosineGust(..., mean_wind=(U, 0, 0)))``
    so that one random heading turns the mean wind, the turbulence axes and
    the airspeeds together.
    """
    s = check_real("severity", severity, low=0.0, high=1.0)
    mean = (MAX_MEAN_WIND * s, 0.0, 0.0)
    turbulence = DrydenTurbulence(severity=MAX_W20 * s, mean_wind=mean)
    gust = OneCosineGust(
        amplitude=(MAX_GUST * s, 0.0, 0.0), length=GUST_LENGTH, start_time=GUST_WINDOW, randomize=True, mean_wind=mean
    )
    return RandomHeading(turbulence + gust)


def make_wind(arg: WindModel | str | float | None) -> WindModel:
    """A wind model from a short description.

    * None or "none": `NoWind`.
    * a `WindModel`: returned as is.
    * a real number in [0, `MAX_WIND_SPEED`]: `ConstantWind` of that speed [m/s] from a random
      direction per env (horizontal).
    * "light" | "moderate" | "severe": `wind_from_severity` at 1/3, 2/3, 1.
    """
    if arg is None:
        return NoWind()
    if isinstance(arg, WindModel):
        return arg
    valid = (
        "None, 'none', " + ", ".join(repr(k) for k in SEVERITY_LEVELS) + ", a wind speed >= 0 in m/s, or a WindModel"
    )
    if isinstance(arg, str):
        key = arg.strip().lower()
        if key == "none":
            return NoWind()
        if key in SEVERITY_LEVELS:
            return wind_from_severity(SEVERITY_LEVELS[key])
        raise ValueError(f"unknown wind {arg!r}; valid: {valid}")
    if isinstance(arg, numbers.Real) and not isinstance(arg, bool):
        return ConstantWind(
            speed=check_real("wind speed", arg, low=0.0, high=MAX_WIND_SPEED, unit="m/s"), random_direction=True
        )
    raise TypeError(f"wind must be {valid}; got {type(arg).__name__}")


__all__ = [
    "DRYDEN_W20",
    "FOOT",
    "KNOT",
    "MAX_WIND_SCALE",
    "MAX_WIND_SPEED",
    "SEVERITY_LEVELS",
    "ConstantWind",
    "DrydenTurbulence",
    "NoWind",
    "OneCosineGust",
    "RandomHeading",
    "WindModel",
    "WindNotResetError",
    "WindRamp",
    "WindScale",
    "WindSum",
    "dryden_intensities",
    "dryden_scale_lengths",
    "make_wind",
    "one_cosine",
    "ramp_factor",
    "wind_from_severity",
    "wind_velocity",
]
