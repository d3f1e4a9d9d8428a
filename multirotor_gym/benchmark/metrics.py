"""Benchmark metrics: pure functions of recorded arrays (no env, no controller).

Step-response metrics take a scalar signal ``y`` sampled at times ``t`` that
should move from ``y0`` to ``y_final`` (the reference after the step), with the
step at ``t[0]`` unless ``t_step`` says otherwise:

* `rise_time`: from the first crossing of 10 % of the step to the first crossing
  of 90 % (the fractions are arguments) [s];
* `settling_time`: time after the step from which |y - y_final| stays within
  ``band`` (2 %) of the step size [s] (NaN if it never settles in the record);
* `overshoot`: largest excursion beyond y_final, as a fraction of the step (>= 0);
* `steady_state_error`: mean |y - y_final| over the record's last ``window`` seconds.

Known answers (tests/test_benchmark_metrics.py): a first-order lag
y = 1 - exp(-t / tau) settles into a 2 % band at tau ln(1 / 0.02) and rises from
10 % to 90 % in tau ln 9; an underdamped second-order system overshoots by
exp(-zeta pi / sqrt(1 - zeta^2)).

`episode_metrics` computes every metric of `METRICS` from one episode's
`EpisodeArrays`; `aggregate` summarises them over repeats.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Every metric an episode gets: name -> (unit, meaning). NaN where it does not apply.
METRICS: dict[str, tuple[str, str]] = {
    "success": ("-", "the scenario's success rule held (1) or not (0)"),
    "crash": ("-", "the episode ended early (ground contact, out of bounds, diverged)"),
    "position_rmse": ("m", "RMS of |position error| over the tracked axes"),
    "position_max": ("m", "largest |position error| over the tracked axes"),
    "rise_time": ("s", "10-90 % rise time of the scenario's step signal"),
    "settling_time": ("s", "2 % settling time of the step signal"),
    "overshoot": ("%", "overshoot of the step signal beyond its final value"),
    "steady_state_error": ("-", "mean |error| of the step signal (or |position error|) over the last 2 s"),
    "velocity_rmse": ("m/s", "RMS of |velocity - reference velocity| (air velocity in forward flight)"),
    "tilt_rms": ("deg", "RMS of the tilt angle (angle between body z and down)"),
    "rate_rms": ("rad/s", "RMS of |body rates|"),
    "yaw_error_rms": ("deg", "RMS of the heading error"),
    "energy": ("J", "electrical energy drawn by the motors"),
    "peak_current": ("A", "largest motor current (any rotor, any time)"),
    "saturation": ("%", "share of (step, rotor) commands at or beyond a voltage limit in force"),
    "smoothness": ("-", "RMS of the per-step action change (actions in [-1, 1])"),
}


def _as_1d(name: str, x) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.ndim != 1:
        raise ValueError(f"{name} must be one-dimensional, got shape {a.shape}")
    return a


def _step_signal(t, y, y0, y_final, t_step):
    t, y = _as_1d("t", t), _as_1d("y", y)
    if t.shape != y.shape:
        raise ValueError(f"t and y must have the same length, got {t.shape} and {y.shape}")
    step = float(y_final) - float(y0)
    if step == 0.0 or not math.isfinite(step):
        raise ValueError(f"the step y_final - y0 must be finite and non-zero, got {step!r}")
    start = float(t[0]) if t_step is None else float(t_step)
    keep = t >= start - 1e-12
    # progress: 0 at y0, 1 at y_final, whatever the step's sign.
    return t[keep] - start, (y[keep] - float(y0)) / step


def _first_crossing(t: np.ndarray, s: np.ndarray, level: float) -> float:
    """First time s reaches ``level`` (linear interpolation between samples); NaN if never."""
    above = np.flatnonzero(s >= level)
    if above.size == 0:
        return math.nan
    k = int(above[0])
    if k == 0:
        return float(t[0])
    s0, s1 = s[k - 1], s[k]
    return float(t[k - 1] + (level - s0) / (s1 - s0) * (t[k] - t[k - 1]))


def rise_time(t, y, y0: float, y_final: float, low: float = 0.1, high: float = 0.9, t_step=None) -> float:
    """Time from the first crossing of ``low`` to the first of ``high`` (fractions of the step) [s]."""
    tt, s = _step_signal(t, y, y0, y_final, t_step)
    return _first_crossing(tt, s, high) - _first_crossing(tt, s, low)


def settling_time(t, y, y0: float, y_final: float, band: float = 0.02, t_step=None) -> float:
    """Time after the step from which |y - y_final| <= band |y_final - y0| holds to the
    record's end [s]: the instant (interpolated) of the last exit from the band; 0 if the
    signal never leaves it, NaN if it ends outside."""
    tt, s = _step_signal(t, y, y0, y_final, t_step)
    err = np.abs(s - 1.0)
    outside = np.flatnonzero(err > band)
    if outside.size == 0:
        return 0.0
    k = int(outside[-1])
    if k == len(s) - 1:
        return math.nan
    e0, e1 = err[k], err[k + 1]
    return float(tt[k] + (e0 - band) / (e0 - e1) * (tt[k + 1] - tt[k]))


def overshoot(t, y, y0: float, y_final: float, t_step=None) -> float:
    """max(progress) - 1 over the record, floored at 0 (a fraction; 0.1 is 10 %)."""
    _, s = _step_signal(t, y, y0, y_final, t_step)
    return float(max(0.0, np.max(s) - 1.0)) if s.size else math.nan


def steady_state_error(t, error, window: float) -> float:
    """Mean |error| over the last ``window`` seconds of the record (all of it if shorter)."""
    t, e = _as_1d("t", t), np.abs(_as_1d("error", error))
    if t.size == 0:
        return math.nan
    return float(np.mean(e[t >= t[-1] - window + 1e-12]))


def rms(x, axis=None) -> float:
    """Root mean square of ``x`` (NaN entries ignored); NaN for an empty array."""
    a = np.asarray(x, dtype=np.float64)
    if a.size == 0 or not np.isfinite(a).any():
        return math.nan
    return float(np.sqrt(np.nanmean(a * a, axis=axis)))


def tilt_angle(rotation) -> np.ndarray:
    """Angle between body z and world down [rad] of rotation matrices (..., 3, 3) (body -> world)."""
    r = np.asarray(rotation, dtype=np.float64)
    return np.arccos(np.clip(r[..., 2, 2], -1.0, 1.0))


def wrap_angle(a) -> np.ndarray:
    """Angles wrapped to (-pi, pi]."""
    a = np.asarray(a, dtype=np.float64)
    return np.pi - np.mod(np.pi - a, 2 * np.pi)


def saturation_fraction(actions, tolerance: float = 1e-3) -> float:
    """Share of entries of ``actions`` (in [-1, 1]) within ``tolerance`` of a limit."""
    a = np.asarray(actions, dtype=np.float64)
    if a.size == 0:
        return math.nan
    return float(np.mean(np.abs(a) >= 1.0 - tolerance))


def action_smoothness(actions) -> float:
    """RMS over steps and rotors of a_t - a_(t-1) (T, N); NaN for fewer than two steps."""
    a = np.asarray(actions, dtype=np.float64)
    if a.ndim != 2:
        raise ValueError(f"actions must be (T, N), got shape {a.shape}")
    if a.shape[0] < 2:
        return math.nan
    return rms(np.diff(a, axis=0))


@dataclass
class EpisodeArrays:
    """One episode's record (T control steps, N rotors), everything after each step.

    ``reference_position`` has NaN on the axes the scenario does not track;
    ``step_signal`` (optional) is the scalar the scenario's step acts on with its
    ``step`` = (t_step, y0, y_final); ``velocity_error`` is velocity - reference velocity
    (world, or air velocity - command in forward flight)."""

    t: np.ndarray  # (T,) s
    position: np.ndarray  # (T, 3) m, world NED
    reference_position: np.ndarray  # (T, 3) m (NaN: axis not tracked)
    velocity_error: np.ndarray  # (T, 3) m/s
    rotation: np.ndarray  # (T, 3, 3) body -> world
    rates: np.ndarray  # (T, 3) rad/s
    yaw_error: np.ndarray  # (T,) rad
    actions: np.ndarray  # (T, N) in [-1, 1]
    current: np.ndarray  # (T, N) A
    power: np.ndarray  # (T,) W
    dt: float
    crashed: bool
    success: bool
    step_signal: np.ndarray | None = None
    step: tuple[float, float, float] | None = None
    saturated: np.ndarray | None = None  # (T, N) bool: the command at a voltage limit in force (else from actions)


def position_error_norm(position, reference) -> np.ndarray:
    """|position error| over the tracked (non-NaN) axes of ``reference``, per step."""
    e = np.asarray(reference, dtype=np.float64) - np.asarray(position, dtype=np.float64)
    return np.sqrt(np.nansum(e * e, axis=-1))


def episode_metrics(ep: EpisodeArrays, window: float = 2.0) -> dict[str, float]:
    """Every metric of `METRICS` for one episode (NaN where one does not apply;
    the step metrics need ``step_signal`` and ``step``; a crashed episode gets NaN
    step metrics: a response cut short has no settling time)."""
    err = position_error_norm(ep.position, ep.reference_position)
    tracked = np.isfinite(ep.reference_position).any()
    out = {name: math.nan for name in METRICS}
    out["success"] = float(bool(ep.success) and not ep.crashed)
    out["crash"] = float(bool(ep.crashed))
    if tracked and err.size:
        out["position_rmse"] = rms(err)
        out["position_max"] = float(np.max(err))
    if ep.step is not None and ep.step_signal is not None and not ep.crashed and len(ep.t):
        t_step, y0, yf = ep.step
        t, y = ep.t, np.asarray(ep.step_signal, dtype=np.float64)
        if t_step <= t[0] - ep.dt + 1e-12:
            # The record starts one step after the start: prepend the initial value.
            t, y, t_step = np.concatenate([[t[0] - ep.dt], t]), np.concatenate([[y0], y]), t[0] - ep.dt
        out["rise_time"] = rise_time(t, y, y0, yf, t_step=t_step)
        out["settling_time"] = settling_time(t, y, y0, yf, t_step=t_step)
        out["overshoot"] = 100.0 * overshoot(t, y, y0, yf, t_step=t_step)
        out["steady_state_error"] = steady_state_error(t, y - yf, window)
    elif tracked and err.size:
        out["steady_state_error"] = steady_state_error(ep.t, err, window)
    if len(ep.t):
        out["velocity_rmse"] = rms(np.linalg.norm(ep.velocity_error, axis=-1))
        out["tilt_rms"] = math.degrees(rms(tilt_angle(ep.rotation)))
        out["rate_rms"] = rms(np.linalg.norm(ep.rates, axis=-1))
        out["yaw_error_rms"] = math.degrees(rms(wrap_angle(ep.yaw_error)))
        out["energy"] = float(np.sum(ep.power) * ep.dt)
        out["peak_current"] = float(np.max(ep.current))
        sat = ep.saturated
        out["saturation"] = 100.0 * (float(np.mean(sat)) if sat is not None else saturation_fraction(ep.actions))
        out["smoothness"] = action_smoothness(ep.actions)
    return out


def aggregate(episodes: list[dict[str, float]]) -> dict[str, dict[str, float]]:
    """Per metric over repeats: mean, std, min, max (of the finite values) and the
    count of finite values ``n``; rates (success, crash) are means in [0, 1]."""
    if not episodes:
        raise ValueError("no episodes to aggregate")
    out = {}
    for name in METRICS:
        v = np.array([e.get(name, math.nan) for e in episodes], dtype=np.float64)
        f = v[np.isfinite(v)]
        if f.size == 0:
            out[name] = {"mean": math.nan, "std": math.nan, "min": math.nan, "max": math.nan, "n": 0}
        else:
            out[name] = {
                "mean": float(f.mean()),
                "std": float(f.std()),
                "min": float(f.min()),
                "max": float(f.max()),
                "n": int(f.size),
            }
    return out
