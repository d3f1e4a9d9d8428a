"""The wind-model interface, the sum of models, and the argument checks they share.

Every model is batched: `WindModel.reset` starts ``B`` independent realisations
and `WindModel.step` advances all of them at once and returns the wind as a
``(B, 3)`` float64 world-frame NED velocity [m/s] (x north, y east, z down), the
input the physics core takes (it forms the air-relative velocity itself).

Timing convention (all models): ``step(dt, position, velocity)`` returns the
wind at the *start* of the interval, to be held over ``[t, t + dt)`` (zero-order
hold, the way the physics core uses it), and then advances the model's state
to ``t + dt``. The first call after ``reset`` therefore returns the wind at
``t = 0``.
"""

from __future__ import annotations

import abc
import math
import numbers
from collections.abc import Iterable

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]

#: Metres per foot (exact); the MIL-F-8785C formulas are written in feet.
FOOT = 0.3048
#: Metres per second per knot (exact: 1852 m / 3600 s).
KNOT = 1852.0 / 3600.0
#: Largest wind speed [m/s] any model accepts (mean wind, gust, W20, |velocity|): a
#: storm (78 kt), far beyond what a small multirotor flies in; larger is taken as a mistake.
MAX_WIND_SPEED = 40.0


class WindNotResetError(RuntimeError, ValueError):
    """`step` / `reset_envs` called before `reset`.

    It is both a RuntimeError (the usual type for "wrong call order") and a
    ValueError (so code that catches the argument errors of this package also
    catches it).
    """


# --------------------------------------------------------------------------- checks


def check_real(
    name: str,
    value: object,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    unit: str = "",
) -> float:
    """A finite real scalar in [low, high] (or (low, high] with ``low_open``)."""
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a real number{_unit(unit)}, got {type(value).__name__}")
    x = float(value)
    lo = "-inf" if low is None else f"{low:g}"
    hi = "inf" if high is None else f"{high:g}"
    interval = f"{'(' if low_open or low is None else '['}{lo}, {hi}{']' if high is not None else ')'}"
    bad = (
        not math.isfinite(x)
        or (low is not None and (x <= low if low_open else x < low))
        or (high is not None and x > high)
    )
    if bad:
        raise ValueError(f"{name} must be finite and in {interval}{_unit(unit)}, got {value!r}")
    return x


def check_vector3(name: str, value: ArrayLike, unit: str = "m/s", max_norm: float | None = None) -> FloatArray:
    """A finite float64 vector of shape (3,) (a new array), of norm <= ``max_norm`` if given."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be a sequence of 3 real numbers [{unit}]") from None
    if arr.shape != (3,):
        raise ValueError(f"{name} must have shape (3,) (north, east, down) [{unit}], got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    if max_norm is not None and float(np.linalg.norm(arr)) > max_norm:
        raise ValueError(
            f"{name} must have a magnitude in [0, {max_norm:g}] [{unit}], got {arr.tolist()} "
            f"(magnitude {float(np.linalg.norm(arr)):.4g})"
        )
    return arr


def check_rng(rng: object) -> np.random.Generator:
    """A `numpy.random.Generator`, or per-env streams (`is_env_streams`)."""
    if isinstance(rng, np.random.Generator) or is_env_streams(rng):
        return rng  # type: ignore[return-value]
    raise TypeError(
        f"rng must be a numpy.random.Generator (e.g. numpy.random.default_rng(seed)) or per-env "
        f"streams such as multirotor_gym.envs.rng.BatchRandom, got {type(rng).__name__}"
    )


def is_env_streams(rng: object) -> bool:
    """Per-env streams: Generator-style methods whose first ``size`` axis is the env,
    row k drawn from env k's own generator (`multirotor_gym.envs.rng.BatchRandom`).
    Models then draw their step noise from them directly, so that every env's wind
    depends only on that env's seed (a vector env reproduces the single env)."""
    return (
        not isinstance(rng, np.random.Generator)
        and callable(getattr(rng, "standard_normal", None))
        and callable(getattr(rng, "uniform", None))
    )


def check_num_envs(num_envs: object) -> int:
    if isinstance(num_envs, bool) or not isinstance(num_envs, numbers.Integral):
        raise TypeError(f"num_envs must be an int >= 1, got {type(num_envs).__name__}")
    if num_envs < 1:
        raise ValueError(f"num_envs must be an int >= 1, got {num_envs}")
    return int(num_envs)


def check_batch(name: str, value: ArrayLike, num_envs: int) -> FloatArray:
    """A finite float64 array of shape (num_envs, 3) (no copy if already one)."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of real numbers, shape (B, 3)") from None
    if arr.shape != (num_envs, 3):
        raise ValueError(f"{name} must have shape (B, 3) = ({num_envs}, 3) (NED), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def child_rng(rng: np.random.Generator) -> np.random.Generator:
    """An independent generator seeded from ``rng`` (deterministic given rng's state).

    A model draws its per-step noise from its own child stream, so that what is
    done with ``rng`` afterwards (another model's draws, a ``reset_envs`` with
    the same generator) cannot change the noise the other envs see. SFC64 is
    used because it is the fastest of numpy's bit generators for normals.
    """
    seed = np.random.SeedSequence(rng.integers(0, np.iinfo(np.int64).max, size=4).tolist())
    return np.random.Generator(np.random.SFC64(seed))


def airspeed(
    velocity: FloatArray, mean_wind: FloatArray, min_airspeed: float, scratch: FloatArray | None = None
) -> FloatArray:
    """max(|mean_wind - velocity|, min_airspeed) per row of velocity (B, 3) -> (B,) (a new array).

    ``scratch`` (B, 3), if given, is overwritten instead of allocating one.
    """
    sq = np.subtract(velocity, mean_wind, out=scratch)
    np.multiply(sq, sq, out=sq)
    out = sq[:, 0] + sq[:, 1]  # column sums: faster than a reduction over an axis of 3
    out += sq[:, 2]
    np.sqrt(out, out=out)
    np.maximum(out, min_airspeed, out=out)
    return out


def _unit(unit: str) -> str:
    return f" [{unit}]" if unit else ""


# --------------------------------------------------------------------------- interface


class WindModel(abc.ABC):
    """A batched wind model: B independent realisations stepped together.

    Subclasses implement `_reset`, `_reset_envs` and `_step`; the public methods
    check the arguments first (so every model rejects bad input the same way).
    """

    _num_envs: int | None = None

    @property
    def num_envs(self) -> int | None:
        """B of the last `reset`, or None before the first one."""
        return self._num_envs

    def reset(self, num_envs: int, rng: np.random.Generator) -> None:
        """Start ``num_envs`` independent realisations, drawn from ``rng``."""
        b = check_num_envs(num_envs)
        check_rng(rng)
        self._num_envs = b
        self._reset(b, rng)

    def reset_envs(self, indices: ArrayLike, rng: np.random.Generator) -> None:
        """Re-draw the realisations of the envs ``indices`` only (vector-env autoreset).

        ``indices`` is an integer array of env indices in [0, B) or a boolean
        mask of shape (B,). The other envs keep their state and their future
        noise: models draw per-step noise from a private stream seeded at
        `reset`, and only the selected envs' state is drawn from ``rng``.
        """
        b = self._require_reset("reset_envs")
        check_rng(rng)
        idx = self._check_indices(indices, b)
        if idx.size:
            self._reset_envs(idx, rng)

    def step(self, dt: float, position: ArrayLike, velocity: ArrayLike) -> FloatArray:
        """Advance every env by ``dt`` [s] and return the wind (B, 3), NED [m/s].

        Args:
            dt: time step [s], finite and > 0.
            position: (B, 3) vehicle positions, world NED [m] (altitude = -z).
            velocity: (B, 3) vehicle ground velocities, world NED [m/s].

        Returns:
            A new (B, 3) float64 array: the wind at the start of the step, to be
            held over it (see the module docstring).
        """
        b = self._require_reset("step")
        dt_ = check_real("dt", dt, low=0.0, low_open=True, unit="s")
        pos = check_batch("position", position, b)
        vel = check_batch("velocity", velocity, b)
        return self._step(dt_, pos, vel)

    @abc.abstractmethod
    def _reset(self, num_envs: int, rng: np.random.Generator) -> None: ...

    @abc.abstractmethod
    def _reset_envs(self, indices: NDArray[np.intp], rng: np.random.Generator) -> None: ...

    @abc.abstractmethod
    def _step(self, dt: float, position: FloatArray, velocity: FloatArray) -> FloatArray: ...

    def __add__(self, other: object) -> WindSum:
        if not isinstance(other, WindModel):
            return NotImplemented
        return WindSum([self, other])

    def __radd__(self, other: object) -> WindModel:
        # Lets the builtin sum() start from 0: sum([a, b, c]) -> WindSum.
        if isinstance(other, numbers.Number) and other == 0:
            return self
        return NotImplemented

    def _require_reset(self, method: str) -> int:
        if self._num_envs is None:
            raise WindNotResetError(f"{type(self).__name__}.{method}() called before reset(num_envs, rng)")
        return self._num_envs

    @staticmethod
    def _check_indices(indices: ArrayLike, num_envs: int) -> NDArray[np.intp]:
        arr = np.asarray(indices)
        if arr.dtype == np.bool_:
            if arr.shape != (num_envs,):
                raise ValueError(f"indices as a boolean mask must have shape ({num_envs},), got {arr.shape}")
            return np.flatnonzero(arr)
        if arr.size == 0:
            return np.empty(0, dtype=np.intp)
        if not np.issubdtype(arr.dtype, np.integer):
            raise TypeError(f"indices must be integers in [0, {num_envs}) or a boolean mask, got dtype {arr.dtype}")
        arr = arr.reshape(-1)
        if arr.min() < 0 or arr.max() >= num_envs:
            raise ValueError(f"indices must be in [0, {num_envs}), got min {arr.min()} max {arr.max()}")
        return np.unique(arr.astype(np.intp))


class WindSum(WindModel):
    """Sum of wind models: the output is the sum of the components' outputs.

    ``a + b`` builds one; sums are flattened (``(a + b) + c`` has three
    components). The components are reset, re-drawn and stepped in order with
    the same ``rng``, so a sum is as reproducible as its parts. A model may
    appear only once (it holds per-env state; stepping it twice per step would
    advance it twice).
    """

    def __init__(self, models: Iterable[WindModel]) -> None:
        flat: list[WindModel] = []
        for m in models:
            if not isinstance(m, WindModel):
                raise TypeError(f"models must contain only WindModel instances, got {type(m).__name__}")
            flat.extend(m.models if isinstance(m, WindSum) else [m])
        if not flat:
            raise ValueError("models must contain at least one WindModel")
        if len({id(m) for m in flat}) != len(flat):
            raise ValueError("models must not contain the same WindModel instance twice")
        self._models: tuple[WindModel, ...] = tuple(flat)

    @property
    def models(self) -> tuple[WindModel, ...]:
        return self._models

    def _reset(self, num_envs: int, rng: np.random.Generator) -> None:
        for m in self._models:
            m.reset(num_envs, rng)

    def _reset_envs(self, indices: NDArray[np.intp], rng: np.random.Generator) -> None:
        for m in self._models:
            m.reset_envs(indices, rng)

    def _step(self, dt: float, position: FloatArray, velocity: FloatArray) -> FloatArray:
        total = self._models[0].step(dt, position, velocity)
        for m in self._models[1:]:
            total += m.step(dt, position, velocity)
        return total

    def __repr__(self) -> str:
        return " + ".join(repr(m) for m in self._models)
