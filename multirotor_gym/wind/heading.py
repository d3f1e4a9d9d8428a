"""Rotations about the vertical, and `RandomHeading`: a model turned by a random per-env heading.

Headings are NED azimuths: psi = 0 is north, psi = pi/2 is east (clockwise
seen from above, i.e. a right-handed rotation about +z = down). A vector is
turned by psi with ``rotate_horizontal``: (1, 0, 0) -> (cos psi, sin psi, 0).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

from multirotor_gym.wind.base import FloatArray, WindModel


def rotate_horizontal(vectors: FloatArray, cos_psi: FloatArray, sin_psi: FloatArray) -> FloatArray:
    """Turn (B, 3) NED vectors by heading psi (B,) about the down axis; a new array."""
    out = np.empty_like(vectors)
    out[:, 0] = cos_psi * vectors[:, 0] - sin_psi * vectors[:, 1]
    out[:, 1] = sin_psi * vectors[:, 0] + cos_psi * vectors[:, 1]
    out[:, 2] = vectors[:, 2]
    return out


def random_headings(n: int, rng: np.random.Generator) -> FloatArray:
    """n headings uniform in [0, 2 pi) [rad]."""
    return rng.uniform(0.0, 2.0 * np.pi, size=n)


class RandomHeading(WindModel):
    """``model`` seen from a random per-env heading (horizontal isotropy).

    At `reset` (and for the re-drawn envs at `reset_envs`) each env gets a
    heading psi ~ U[0, 2 pi). The inner model runs in a "wind frame"; the
    vehicle position and velocity are turned into that frame (by -psi) and the
    inner model's wind is turned back (by +psi). Because both the inputs and
    the output are turned, everything the inner model does (its mean wind, the
    Dryden axes, the airspeed that drives its filters, a gust direction) stays
    consistent; this is how a composite whose parts must share one random wind
    direction is built (see `multirotor_gym.wind.wind_from_severity`).
    """

    def __init__(self, model: WindModel) -> None:
        if not isinstance(model, WindModel):
            raise TypeError(f"model must be a WindModel, got {type(model).__name__}")
        self.model = model
        self._cos: FloatArray = np.empty(0)
        self._sin: FloatArray = np.empty(0)

    def _reset(self, num_envs: int, rng: np.random.Generator) -> None:
        psi = random_headings(num_envs, rng)
        self._cos, self._sin = np.cos(psi), np.sin(psi)
        self.model.reset(num_envs, rng)

    def _reset_envs(self, indices: NDArray[np.intp], rng: np.random.Generator) -> None:
        psi = random_headings(indices.size, rng)
        self._cos[indices], self._sin[indices] = np.cos(psi), np.sin(psi)
        self.model.reset_envs(indices, rng)

    def _step(self, dt: float, position: FloatArray, velocity: FloatArray) -> FloatArray:
        # Inverse rotation = rotation by -psi: (cos, -sin).
        pos = rotate_horizontal(position, self._cos, -self._sin)
        vel = rotate_horizontal(velocity, self._cos, -self._sin)
        return rotate_horizontal(self.model.step(dt, pos, vel), self._cos, self._sin)

    def __repr__(self) -> str:
        return f"RandomHeading({self.model!r})"
