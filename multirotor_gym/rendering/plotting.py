"""Multi-panel time-history plot of one episode (matplotlib Agg, headless).

Frames: positions and targets are world NED; the position panel shows north,
east and altitude (= -z, so "up" is up). Velocities are the body-axis FRD
components u, v, w held in the state. Attitude is shown as aerospace Z-Y-X
Euler angles (roll, pitch, yaw) in degrees from `quat_to_euler`; body rates
p, q, r in deg/s; rotor speeds Omega_i in rad/s.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from multirotor_gym.physics.state import N_BODY, QUATERNION, RATES, VELOCITY, quat_to_euler
from multirotor_gym.rendering.renderer import CCW_COLOR, CW_COLOR

__all__ = ["plot_episode"]

_XYZ_COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c")


def _array(name: str, value: Any, ndim: int) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an array of real numbers") from None
    if arr.ndim != ndim:
        raise ValueError(f"{name} must be {ndim}-D, got shape {arr.shape}")
    return arr


def _aligned_times(name: str, arr: np.ndarray, times: np.ndarray) -> np.ndarray:
    """Times to plot a per-step series against: length T (per sample) or T-1 (per step)."""
    T = times.shape[0]
    if arr.shape[0] == T:
        return times
    if arr.shape[0] == T - 1:  # one value per step, plotted at the step's start
        return times[:-1]
    raise ValueError(f"{name} must have T={T} or T-1={T - 1} rows to match times, got {arr.shape[0]}")


def plot_episode(
    times,
    states,
    actions=None,
    rewards=None,
    spec=None,
    targets=None,
    path: str | Path | None = None,
) -> Figure:
    """Plot an episode's time histories; save a PNG to ``path`` if given.

    Panels, top to bottom, sharing the time axis (always the first five, then
    one per optional series given):

    1. position: north, east, altitude [m] (solid) and ``targets`` (dashed);
    2. body velocity u, v, w [m/s];
    3. attitude roll, pitch, yaw [deg] (yaw unwrapped, so it may leave +-180);
    4. body rates p, q, r [deg/s];
    5. rotor speeds Omega_i [rad/s] (with ``spec``: solid CW, dashed CCW rotors,
       in the renderer's spin colours);
    6. ``actions`` (one line per column, units of the action space), if given;
    7. ``rewards`` and, in the legend, the episode return, if given.

    Args:
        times: (T,) sample times [s].
        states: (T, 13 + N) state rows.
        actions: (T, A) or (T-1, A) actions (per step: plotted as steps from
            each step's start time).
        rewards: (T,) or (T-1,) rewards.
        spec: optional `VehicleSpec`; checks N and labels rotor spins.
        targets: (T, 3) target positions, NED [m].
        path: PNG file to write (parent folders are created).

    Returns:
        The `matplotlib.figure.Figure` (on an Agg canvas; no pyplot involved).
    """
    times = _array("times", times, 1)
    T = times.shape[0]
    if T < 1:
        raise ValueError("times must hold at least one sample")
    states = _array("states", states, 2)
    if states.shape[0] != T:
        raise ValueError(f"states must have T={T} rows to match times, got shape {states.shape}")
    n = states.shape[1] - N_BODY
    if spec is not None and n != spec.num_rotors:
        raise ValueError(
            f"states must have 13 + {spec.num_rotors} = {N_BODY + spec.num_rotors} columns for vehicle "
            f"{spec.name!r}, got {states.shape[1]}"
        )
    if n < 1:
        raise ValueError(f"states must have 13 + N columns with N >= 1 rotors, got {states.shape[1]}")
    if targets is not None:
        targets = _array("targets", targets, 2)
        if targets.shape != (T, 3):
            raise ValueError(f"targets must have shape ({T}, 3) (NED, m), got {targets.shape}")
    if actions is not None:
        actions = _array("actions", actions, 2) if np.ndim(actions) == 2 else _array("actions", actions, 1)[:, None]
        t_act = _aligned_times("actions", actions, times)
    if rewards is not None:
        rewards = _array("rewards", rewards, 1)
        t_rew = _aligned_times("rewards", rewards, times)

    n_panels = 5 + (actions is not None) + (rewards is not None)
    fig = Figure(figsize=(10.0, 2.0 * n_panels + 0.6), dpi=100)
    FigureCanvasAgg(fig)
    axes = fig.subplots(n_panels, 1, sharex=True, squeeze=False)[:, 0]
    title = "episode" if spec is None else f"episode: {spec.name}"
    fig.suptitle(f"{title} ({T} samples, {times[-1] - times[0]:.2f} s)")

    ax = axes[0]
    alt = -states[:, 2]
    for k, (label, series) in enumerate((("north", states[:, 0]), ("east", states[:, 1]), ("altitude", alt))):
        ax.plot(times, series, color=_XYZ_COLORS[k], label=label)
        if targets is not None:
            tgt = targets[:, k] if k < 2 else -targets[:, 2]
            ax.plot(times, tgt, color=_XYZ_COLORS[k], ls="--", lw=1.0, label=f"{label} target")
    ax.set_ylabel("position [m]")

    ax = axes[1]
    for k, label in enumerate(("u (fwd)", "v (right)", "w (down)")):
        ax.plot(times, states[:, VELOCITY][:, k], color=_XYZ_COLORS[k], label=label)
    ax.set_ylabel("body vel. [m/s]")

    ax = axes[2]
    euler = np.degrees(quat_to_euler(states[:, QUATERNION]))
    # Unwrap yaw so a turn through +-180 deg is a smooth line, not a jump.
    euler[:, 2] = np.degrees(np.unwrap(np.radians(euler[:, 2])))
    for k, label in enumerate(("roll", "pitch", "yaw")):
        ax.plot(times, euler[:, k], color=_XYZ_COLORS[k], label=label)
    ax.set_ylabel("attitude [deg]")

    ax = axes[3]
    rates = np.degrees(states[:, RATES])
    for k, label in enumerate(("p (roll)", "q (pitch)", "r (yaw)")):
        ax.plot(times, rates[:, k], color=_XYZ_COLORS[k], label=label)
    ax.set_ylabel("body rates [deg/s]")

    ax = axes[4]
    omega = states[:, N_BODY:]
    for i in range(n):
        if spec is not None:
            cw = spec.spin_directions[i] > 0
            # Vary lightness per rotor so same-spin rotors stay distinguishable.
            ax.plot(
                times,
                omega[:, i],
                color=CW_COLOR if cw else CCW_COLOR,
                ls="-" if cw else "--",
                alpha=1.0 - 0.5 * i / max(n - 1, 1),
                label=f"rotor {i} ({'CW' if cw else 'CCW'})",
            )
        else:
            ax.plot(times, omega[:, i], label=f"rotor {i}")
    ax.set_ylabel("rotor speed [rad/s]")

    k = 5
    if actions is not None:
        ax = axes[k]
        for j in range(actions.shape[1]):
            ax.step(t_act, actions[:, j], where="post", label=f"a[{j}]")
        ax.set_ylabel("action")
        k += 1
    if rewards is not None:
        ax = axes[k]
        ax.plot(t_rew, rewards, color="#444444", label=f"reward (return {np.nansum(rewards):.3g})")
        ax.set_ylabel("reward")

    for ax in axes:
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=7, frameon=False)
    axes[-1].set_xlabel("time [s]")
    fig.tight_layout(rect=(0.0, 0.0, 1.0, 0.98))

    if path is not None:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(path, format="png")
    return fig
