"""Reference builders for `CascadedController` (world NED; batched over B)."""

from __future__ import annotations

import numpy as np

__all__ = ["airspeed_reference", "circle_reference", "forward_flight_reference", "hover_reference"]


def hover_reference(position, yaw=0.0) -> dict[str, np.ndarray]:
    """Hold ``position`` (B, 3) or (3,) [m] NED at heading ``yaw`` [rad]."""
    pos = np.asarray(position, dtype=np.float64)
    return {"position": pos, "velocity": np.zeros_like(pos), "yaw": np.asarray(yaw, dtype=np.float64)}


def forward_flight_reference(speed, course, altitude, yaw=None) -> dict[str, np.ndarray]:
    """Level flight at ground ``speed`` [m/s] along ``course`` [rad from north, towards
    east] holding down-position ``altitude`` [m NED, i.e. z; negative is up].

    North and east positions are NaN (velocity mode), the down axis holds ``altitude``.
    ``yaw`` [rad] is the heading to hold (default: the course, i.e. nose first); a yaw
    other than the course flies sideways or backwards. All arguments broadcast to (B,)."""
    speed, course, altitude = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (speed, course, altitude)))
    nan = np.full(speed.shape, np.nan)
    vel = np.stack([speed * np.cos(course), speed * np.sin(course), np.zeros_like(speed)], axis=-1)
    return {
        "position": np.stack([nan, nan, altitude], axis=-1),
        "velocity": vel,
        "yaw": np.broadcast_to(course if yaw is None else np.asarray(yaw, dtype=np.float64), speed.shape).copy(),
    }


def airspeed_reference(airspeed, course, altitude, wind, yaw=None) -> dict[str, np.ndarray]:
    """As `forward_flight_reference`, but ``airspeed`` [m/s] along ``course`` relative to the
    air: the ground-velocity set-point is air velocity + horizontal ``wind`` (B, 3) NED."""
    ref = forward_flight_reference(airspeed, course, altitude, yaw)
    wind = np.asarray(wind, dtype=np.float64)
    ref["velocity"] = ref["velocity"] + np.concatenate(
        [np.broadcast_to(wind[..., :2], ref["velocity"][..., :2].shape), np.zeros(ref["velocity"].shape[:-1] + (1,))],
        axis=-1,
    )
    return ref


def circle_reference(t, center, radius: float, rate: float, yaw=0.0) -> dict[str, np.ndarray]:
    """Point on a horizontal circle at time ``t`` [s]: centre ``center`` (B, 3) NED [m],
    ``radius`` [m], angular ``rate`` [rad/s]; with velocity and acceleration feed-forward."""
    c = np.asarray(center, dtype=np.float64)
    ang = rate * np.asarray(t, dtype=np.float64)
    ca, sa = np.cos(ang), np.sin(ang)
    off = np.stack([radius * ca, radius * sa, 0.0 * ca], axis=-1)
    vel = np.stack([-radius * rate * sa, radius * rate * ca, 0.0 * ca], axis=-1)
    acc = np.stack([-radius * rate**2 * ca, -radius * rate**2 * sa, 0.0 * ca], axis=-1)
    shape = np.broadcast_shapes(c.shape, off.shape)
    return {
        "position": np.broadcast_to(c + off, shape).copy(),
        "velocity": np.broadcast_to(vel, shape).copy(),
        "acceleration": np.broadcast_to(acc, shape).copy(),
        "yaw": np.asarray(yaw, dtype=np.float64),
    }
