"""Vehicle state layout and attitude helpers (batched: leading axes allowed).

A state is a float64 array whose last axis has 13 + N entries:

| slice | symbol | meaning |
|---|---|---|
| 0:3 | x, y, z | position of the CG in the world frame, NED [m] |
| 3:6 | u, v, w | CG velocity in body axes, FRD [m/s] |
| 6:10 | qw..qz | unit quaternion, body -> world (scalar first) |
| 10:13 | p, q, r | body angular rates [rad/s] |
| 13:13+N | Omega_i | rotor speeds [rad/s], >= 0 |
"""

from __future__ import annotations

import numpy as np

POSITION = slice(0, 3)
VELOCITY = slice(3, 6)
QUATERNION = slice(6, 10)
RATES = slice(10, 13)
ROTOR_SPEED = slice(13, None)
N_BODY = 13


def state_size(num_rotors: int) -> int:
    return N_BODY + num_rotors


def make_state(
    num_rotors: int,
    *,
    position=(0.0, 0.0, 0.0),
    velocity=(0.0, 0.0, 0.0),
    quaternion=(1.0, 0.0, 0.0, 0.0),
    rates=(0.0, 0.0, 0.0),
    rotor_speed=0.0,
) -> np.ndarray:
    """Assemble a state (broadcasting every part over common leading axes)."""
    parts = [np.asarray(a, dtype=np.float64) for a in (position, velocity, quaternion, rates)]
    omega_r = np.asarray(rotor_speed, dtype=np.float64)
    if omega_r.ndim == 0:
        omega_r = np.full(num_rotors, float(omega_r))
    parts.append(omega_r)
    sizes = (3, 3, 4, 3, num_rotors)
    names = ("position", "velocity", "quaternion", "rates", "rotor_speed")
    for name, part, size in zip(names, parts, sizes):
        if part.shape[-1:] != (size,):
            raise ValueError(f"{name} must have last axis {size}, got shape {part.shape}")
    batch = np.broadcast_shapes(*(p.shape[:-1] for p in parts))
    state = np.concatenate([np.broadcast_to(p, batch + p.shape[-1:]) for p in parts], axis=-1)
    q = state[..., QUATERNION]
    norm = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(norm == 0):
        raise ValueError("quaternion must be non-zero")
    state[..., QUATERNION] = q / norm
    return state


def quat_to_rotation(q: np.ndarray) -> np.ndarray:
    """Rotation matrix body -> world, shape (..., 3, 3), of unit quaternions (..., 4)."""
    q = np.asarray(q, dtype=np.float64)
    w, x, y, z = np.moveaxis(q, -1, 0)
    return np.stack(
        [
            np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)], axis=-1),
            np.stack([2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)], axis=-1),
            np.stack([2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)], axis=-1),
        ],
        axis=-2,
    )


def quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p * q of quaternions (..., 4), scalar first, leading axes
    broadcast: the rotation q followed by p (frames: body -> world composes as
    q_world_body = q_world_mid * q_mid_body). Standard rigid-body kinematics; the
    paper states no attitude parametrisation."""
    pw, px, py, pz = np.moveaxis(np.asarray(p, dtype=np.float64), -1, 0)
    qw, qx, qy, qz = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    return np.stack(
        [
            pw * qw - px * qx - py * qy - pz * qz,
            pw * qx + px * qw + py * qz - pz * qy,
            pw * qy - px * qz + py * qw + pz * qx,
            pw * qz + px * qy - py * qx + pz * qw,
        ],
        axis=-1,
    )


def euler_to_quat(roll, pitch, yaw) -> np.ndarray:
    """Quaternion of Z-Y-X (yaw, pitch, roll) Euler angles [rad], aerospace convention."""
    roll, pitch, yaw = (np.asarray(a, dtype=np.float64) for a in (roll, pitch, yaw))
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return np.stack(
        [
            cr * cp * cy + sr * sp * sy,
            sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
        ],
        axis=-1,
    )


def quat_to_euler(q: np.ndarray) -> np.ndarray:
    """(roll, pitch, yaw) [rad] of unit quaternions, shape (..., 3)."""
    w, x, y, z = np.moveaxis(np.asarray(q, dtype=np.float64), -1, 0)
    roll = np.arctan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = np.arcsin(np.clip(2 * (w * y - z * x), -1.0, 1.0))
    yaw = np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return np.stack([roll, pitch, yaw], axis=-1)
