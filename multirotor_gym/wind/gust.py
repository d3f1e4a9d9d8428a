"""Discrete "1-cosine" gust (MIL-F-8785C discrete gust model).

Gust shape along the distance x travelled through the gust front::

    v(x) = 0                                  x < 0   (before start_time)
    v(x) = V_m / 2 (1 - cos(pi x / d_m))      0 <= x <= d_m
    v(x) = V_m                                x > d_m

applied per NED component (``amplitude`` = V_m as a vector): the gust ramps
up smoothly over the gust length d_m and then holds V_m.

Distance: the vehicle penetrates the gust front at its airspeed, so
x = integral over t > start_time of max(|mean_wind - vehicle ground velocity|,
min_airspeed) dt, per env. ``mean_wind`` is the wind the gust is embedded in
(None: still air, the airspeed is then the ground speed); the floor keeps a
hovering vehicle in still air from never reaching the gust's peak. Within a
step the airspeed is held at its value at the start of the step, and a
start_time inside a step counts only the part of the step after it.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike, NDArray

from multirotor_gym.wind.base import MAX_WIND_SPEED, FloatArray, WindModel, airspeed, check_real, check_vector3
from multirotor_gym.wind.heading import random_headings, rotate_horizontal

#: Longest gust build-up [m] and latest start [s] accepted.
MAX_GUST_LENGTH = 10000.0
MAX_START_TIME = 86400.0


def one_cosine(x: ArrayLike, length: float) -> FloatArray:
    """Gust profile v(x) / V_m of the 1-cosine gust of length ``length`` [m] at distances x [m]."""
    x = np.asarray(x, dtype=np.float64)
    xi = np.clip(x / length, 0.0, 1.0)
    return np.where(x < 0.0, 0.0, 0.5 * (1.0 - np.cos(np.pi * xi)))


class OneCosineGust(WindModel):
    """One 1-cosine gust per env (MIL-F-8785C discrete gust; see the module docstring).

    Args:
        amplitude: (3,) gust magnitude V_m, world NED [m/s] (the wind added
            once the gust is fully developed).
        length: gust length d_m [m, > 0], the distance over which it builds up.
        start_time: time after reset [s, >= 0] at which the vehicle meets the
            gust front. With ``randomize`` it is the upper end of a uniform draw.
        randomize: if True, each env draws at `reset` / `reset_envs` its own
            start time ~ U[0, start_time) and its own direction: the horizontal
            part of ``amplitude`` turned by a heading ~ U[0, 360) deg (the
            vertical part is kept).
        mean_wind: (3,) NED wind the gust is embedded in [m/s] (only used for
            the airspeed that sets the penetration rate), or None = still air.
        min_airspeed: floor of that airspeed [m/s, > 0].
    """

    def __init__(
        self,
        amplitude: ArrayLike,
        length: float,
        start_time: float = 0.0,
        randomize: bool = False,
        mean_wind: ArrayLike | None = None,
        min_airspeed: float = 1.0,
    ) -> None:
        self.amplitude: FloatArray = check_vector3("amplitude", amplitude, max_norm=MAX_WIND_SPEED)
        self.length: float = check_real("length", length, low=0.0, low_open=True, high=MAX_GUST_LENGTH, unit="m")
        self.start_time: float = check_real("start_time", start_time, low=0.0, high=MAX_START_TIME, unit="s")
        if not isinstance(randomize, (bool, np.bool_)):
            raise TypeError(f"randomize must be a bool, got {type(randomize).__name__}")
        self.randomize = bool(randomize)
        self.mean_wind: FloatArray = (
            np.zeros(3) if mean_wind is None else check_vector3("mean_wind", mean_wind, max_norm=MAX_WIND_SPEED)
        )
        self.min_airspeed: float = check_real(
            "min_airspeed", min_airspeed, low=0.0, low_open=True, high=MAX_WIND_SPEED, unit="m/s"
        )
        self._t: FloatArray = np.empty(0)
        self._x: FloatArray = np.empty(0)
        self._t0: FloatArray = np.empty(0)
        self._amp: FloatArray = np.empty((0, 3))

    @property
    def time(self) -> FloatArray:
        """Per-env time since reset (B,) [s] (a copy)."""
        self._require_reset("time")
        return self._t.copy()

    @property
    def distance(self) -> FloatArray:
        """Per-env distance travelled through the gust front x (B,) [m]; 0 before the start (a copy)."""
        self._require_reset("distance")
        return self._x.copy()

    @property
    def start_times(self) -> FloatArray:
        """Per-env start times (B,) [s] (a copy)."""
        self._require_reset("start_times")
        return self._t0.copy()

    @property
    def amplitudes(self) -> FloatArray:
        """Per-env gust magnitudes (B, 3), NED [m/s] (a copy)."""
        self._require_reset("amplitudes")
        return self._amp.copy()

    def _draw(self, n: int, rng: np.random.Generator) -> tuple[FloatArray, FloatArray]:
        amp = np.tile(self.amplitude, (n, 1))
        if not self.randomize:
            return np.full(n, self.start_time), amp
        t0 = rng.uniform(0.0, self.start_time, size=n)
        psi = random_headings(n, rng)
        return t0, rotate_horizontal(amp, np.cos(psi), np.sin(psi))

    def _reset(self, num_envs: int, rng: np.random.Generator) -> None:
        self._t0, self._amp = self._draw(num_envs, rng)
        self._t = np.zeros(num_envs)
        self._x = np.zeros(num_envs)

    def _reset_envs(self, indices: NDArray[np.intp], rng: np.random.Generator) -> None:
        self._t0[indices], self._amp[indices] = self._draw(indices.size, rng)
        # An autoreset env starts a new episode: its gust clock restarts too.
        self._t[indices] = 0.0
        self._x[indices] = 0.0

    def _step(self, dt: float, position: FloatArray, velocity: FloatArray) -> FloatArray:
        # v / V_m = (1 - cos(pi min(x / d_m, 1))) / 2. x stays 0 until the start
        # time and v(0) = 0, so no separate "started" test is needed.
        frac = self._x * (1.0 / self.length)
        np.minimum(frac, 1.0, out=frac)
        frac *= np.pi
        np.cos(frac, out=frac)
        np.subtract(1.0, frac, out=frac)
        frac *= 0.5
        out = frac[:, None] * self._amp

        # Only the part of [t, t + dt) after the start counts.
        inside = np.maximum(self._t, self._t0)
        np.subtract(self._t + dt, inside, out=inside)
        np.clip(inside, 0.0, dt, out=inside)
        inside *= airspeed(velocity, self.mean_wind, self.min_airspeed)
        self._x += inside
        self._t += dt
        return out

    def __repr__(self) -> str:
        extra = ", randomize=True" if self.randomize else ""
        if np.any(self.mean_wind):
            extra += f", mean_wind={self.mean_wind.tolist()}"
        return (
            f"OneCosineGust(amplitude={self.amplitude.tolist()}, length={self.length:g}, "
            f"start_time={self.start_time:g}{extra})"
        )
