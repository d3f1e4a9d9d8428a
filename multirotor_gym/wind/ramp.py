"""`WindRamp`: a model whose wind builds up smoothly over the first seconds after reset.

A vehicle released into a full mean wind plus gust at t = 0 meets a step of up to
12 m/s in airspeed in one control step; from WindHover's tilted start (up to 45 deg)
that flips it before any controller can act, which tests the start, not the
hover. The ramp (ours, not MIL-F-8785C) scales the whole wind by

    s(t) = (1 - cos(pi t / T)) / 2  for t < T,   s(t) = 1  for t >= T,

with t the time since the env's reset and T = ``seconds``: the same 1-cosine shape
as the discrete gust, continuous in value and slope. The inner model runs
unchanged underneath (its turbulence and gust clocks start at reset), so after T
the wind is exactly the inner model's.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from multirotor_gym.wind.base import FloatArray, WindModel, check_real


def ramp_factor(t: FloatArray, seconds: float) -> FloatArray:
    """s(t) of the module docstring for times ``t`` [s] since reset (any shape)."""
    t = np.asarray(t, dtype=np.float64)
    if seconds <= 0.0:
        return np.ones_like(t)
    return np.where(t < seconds, 0.5 * (1.0 - np.cos(np.pi * np.clip(t, 0.0, seconds) / seconds)), 1.0)


class WindRamp(WindModel):
    """``model`` scaled by the 1-cosine ramp s(t) over its first ``seconds`` after each reset."""

    def __init__(self, model: WindModel, seconds: float) -> None:
        if not isinstance(model, WindModel):
            raise TypeError(f"model must be a WindModel, got {type(model).__name__}")
        self.model = model
        self.seconds = check_real("wind ramp seconds", seconds, low=0.0, high=60.0, unit="s")
        self._t: FloatArray = np.empty(0)

    def _reset(self, num_envs: int, rng: np.random.Generator) -> None:
        self._t = np.zeros(num_envs)
        self.model.reset(num_envs, rng)

    def _reset_envs(self, indices: NDArray[np.intp], rng: np.random.Generator) -> None:
        self._t[indices] = 0.0
        self.model.reset_envs(indices, rng)

    def _step(self, dt: float, position: FloatArray, velocity: FloatArray) -> FloatArray:
        # The wind at the start of the interval (the package's timing convention), then advance.
        wind = self.model.step(dt, position, velocity)
        if self._t.min() < self.seconds:  # after the ramp (most of an episode) the factor is 1
            wind = wind * ramp_factor(self._t, self.seconds)[:, None]
        self._t += dt
        return wind

    def __repr__(self) -> str:
        return f"WindRamp({self.model!r}, seconds={self.seconds:g})"
