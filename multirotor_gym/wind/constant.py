"""Still air and constant (steady, uniform) wind."""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import ArrayLike, NDArray

from multirotor_gym.wind.base import MAX_WIND_SPEED, FloatArray, WindModel, check_real, check_vector3
from multirotor_gym.wind.heading import random_headings, rotate_horizontal


class NoWind(WindModel):
    """Still air: the wind is zero everywhere."""

    def _reset(self, num_envs: int, rng: np.random.Generator) -> None:
        pass

    def _reset_envs(self, indices: NDArray[np.intp], rng: np.random.Generator) -> None:
        pass

    def _step(self, dt: float, position: FloatArray, velocity: FloatArray) -> FloatArray:
        return np.zeros((position.shape[0], 3))

    def __repr__(self) -> str:
        return "NoWind()"


def wind_velocity(speed: float, direction_deg: float) -> FloatArray:
    """NED wind velocity [m/s] of a horizontal wind of ``speed`` [m/s] blowing FROM ``direction_deg``.

    Meteorological convention: ``direction_deg`` is the azimuth the wind comes
    from, degrees clockwise from north (0 = a north wind, blowing towards the
    south: velocity (-speed, 0, 0); 90 = an east wind: (0, -speed, 0)).
    """
    a = math.radians(direction_deg)
    # + 0.0 turns -0.0 into 0.0 (tidier reprs; the value is the same)
    return np.array([-speed * math.cos(a), -speed * math.sin(a), 0.0]) + 0.0


class ConstantWind(WindModel):
    """Constant wind, the same at every place and time (per env).

    Give either ``velocity`` or ``speed``:

    * ``velocity=(vn, ve, vd)``: the wind velocity, world NED [m/s] (the
      direction the air moves TO; vd > 0 is a downdraft).
    * ``speed=`` [m/s, >= 0] with ``direction_deg=`` [deg]: a horizontal wind
      blowing FROM ``direction_deg`` (meteorological convention, clockwise from
      north; see `wind_velocity`). ``direction_deg`` defaults to 0 (from north).

    With ``random_direction=True`` each env's wind has its horizontal part
    turned by its own heading, uniform in [0, 360) deg and drawn at `reset` /
    `reset_envs` (the vertical part and the horizontal speed are kept);
    ``direction_deg`` must then be left out.
    """

    def __init__(
        self,
        velocity: ArrayLike | None = None,
        *,
        speed: float | None = None,
        direction_deg: float | None = None,
        random_direction: bool = False,
    ) -> None:
        if not isinstance(random_direction, (bool, np.bool_)):
            raise TypeError(f"random_direction must be a bool, got {type(random_direction).__name__}")
        if (velocity is None) == (speed is None):
            raise ValueError("ConstantWind needs exactly one of velocity=(vn, ve, vd) [m/s] or speed= [m/s]")
        if velocity is not None:
            if direction_deg is not None:
                raise ValueError("direction_deg goes with speed=, not with velocity=")
            base = check_vector3("velocity", velocity, max_norm=MAX_WIND_SPEED)
        else:
            s = check_real("speed", speed, low=0.0, high=MAX_WIND_SPEED, unit="m/s")
            if random_direction and direction_deg is not None:
                raise ValueError("direction_deg must be left out when random_direction=True")
            d = 0.0 if direction_deg is None else check_real("direction_deg", direction_deg, unit="deg")
            base = wind_velocity(s, d)
        self._base: FloatArray = base
        self.random_direction = bool(random_direction)
        self._velocity: FloatArray = np.empty((0, 3))

    @property
    def mean_velocity(self) -> FloatArray:
        """The wind velocity given at construction (3,), NED [m/s] (before any random turn)."""
        return self._base.copy()

    @property
    def velocities(self) -> FloatArray:
        """The per-env wind (B, 3), NED [m/s] of the last reset (a copy)."""
        self._require_reset("velocities")
        return self._velocity.copy()

    def _draw(self, n: int, rng: np.random.Generator) -> FloatArray:
        v = np.broadcast_to(self._base, (n, 3))
        if not self.random_direction:
            return v.copy()
        psi = random_headings(n, rng)
        return rotate_horizontal(np.ascontiguousarray(v), np.cos(psi), np.sin(psi))

    def _reset(self, num_envs: int, rng: np.random.Generator) -> None:
        self._velocity = self._draw(num_envs, rng)

    def _reset_envs(self, indices: NDArray[np.intp], rng: np.random.Generator) -> None:
        self._velocity[indices] = self._draw(indices.size, rng)

    def _step(self, dt: float, position: FloatArray, velocity: FloatArray) -> FloatArray:
        return self._velocity.copy()

    def __repr__(self) -> str:
        extra = ", random_direction=True" if self.random_direction else ""
        return f"ConstantWind(velocity={self._base.tolist()}{extra})"
