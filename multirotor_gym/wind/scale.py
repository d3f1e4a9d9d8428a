"""`WindScale`: a model whose wind is scaled by a factor drawn per env at each reset.

Training under one wind severity leaves a policy unprepared for the stronger
moments of that same wind (WindHover's crashes are in its 13-16 m/s peaks) and
gives it no easy episodes to learn from first. Scaling the whole wind of an
episode by a factor k ~ U[low, high] (ours) spreads the severity over episodes,
as ``obs_noise=(low, high)`` does for sensor noise: a policy sees every strength
up to the worst, still air included when low = 0. The inner model runs unchanged
underneath (its filters see the vehicle's own motion), only its output is
scaled; every part of the composite wind (mean, Dryden turbulence, gust) scales
together, as in `multirotor_gym.wind.wind_from_severity`, which is linear in its
level.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from multirotor_gym.wind.base import FloatArray, WindModel, check_real

#: Largest scale factor: three times "severe" is already far past any flyable wind.
MAX_WIND_SCALE = 3.0


class WindScale(WindModel):
    """``model``'s wind times k, drawn per env at every reset uniformly in [``low``, ``high``]."""

    def __init__(self, model: WindModel, low: float, high: float) -> None:
        if not isinstance(model, WindModel):
            raise TypeError(f"model must be a WindModel, got {type(model).__name__}")
        self.model = model
        self.low = check_real("wind scale low", low, low=0.0, high=MAX_WIND_SCALE, unit="")
        self.high = check_real("wind scale high", high, low=0.0, high=MAX_WIND_SCALE, unit="")
        if self.low > self.high:
            raise ValueError(f"wind scale must have low <= high, got ({low!r}, {high!r})")
        self.factor: FloatArray = np.empty(0)

    def _draw(self, n: int, rng: np.random.Generator) -> FloatArray:
        return rng.uniform(self.low, self.high, size=n)

    def _reset(self, num_envs: int, rng: np.random.Generator) -> None:
        self.model.reset(num_envs, rng)
        self.factor = self._draw(num_envs, rng)

    def _reset_envs(self, indices: NDArray[np.intp], rng: np.random.Generator) -> None:
        self.model.reset_envs(indices, rng)
        self.factor[indices] = self._draw(indices.size, rng)

    def _step(self, dt: float, position: FloatArray, velocity: FloatArray) -> FloatArray:
        return self.model.step(dt, position, velocity) * self.factor[:, None]

    def __repr__(self) -> str:
        return f"WindScale({self.model!r}, low={self.low:g}, high={self.high:g})"
