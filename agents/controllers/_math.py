"""Small batched linear-algebra helpers shared by the controllers (leading batch axis B)."""

from __future__ import annotations

import numpy as np

from multirotor_gym.physics.state import N_BODY, QUATERNION, quat_to_rotation


def as_batch_state(state, num_rotors: int) -> tuple[np.ndarray, tuple[int, ...]]:
    """(B, 13+N) float64 view of ``state`` and its leading shape (``()`` for one row).

    Any number of leading axes is accepted and flattened, so an unbatched row and a
    (B, 13+N) batch go through the same vectorised code."""
    x = np.asarray(state, dtype=np.float64)
    size = N_BODY + num_rotors
    if x.ndim == 0 or x.shape[-1] != size:
        raise ValueError(f"state must have last axis {size} for {num_rotors} rotors, got shape {np.shape(state)}")
    batch = x.shape[:-1]
    return x.reshape(-1, size), batch


def broadcast_rows(value, batch: int, width: int | None, name: str) -> np.ndarray:
    """``value`` broadcast to (B, width) (or (B,) when width is None) as float64."""
    arr = np.asarray(value, dtype=np.float64)
    shape = (batch,) if width is None else (batch, width)
    try:
        if width is None:
            return np.broadcast_to(arr.reshape(-1) if arr.ndim > 1 else arr, shape).astype(np.float64)
        return np.broadcast_to(arr.reshape(-1, width) if arr.ndim > 2 else arr, shape).astype(np.float64)
    except ValueError:
        raise ValueError(f"{name} of shape {arr.shape} does not broadcast to {shape}") from None


def rotation(x: np.ndarray) -> np.ndarray:
    """Body -> world rotation matrices (B, 3, 3) of state rows (B, 13+N)."""
    return quat_to_rotation(x[:, QUATERNION])


def matvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Batched m @ v: (B, 3, 3) x (B, 3) -> (B, 3)."""
    return np.einsum("bij,bj->bi", m, v)


def rmatvec(m: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Batched m.T @ v: (B, 3, 3) x (B, 3) -> (B, 3)."""
    return np.einsum("bji,bj->bi", m, v)


def vee(m: np.ndarray) -> np.ndarray:
    """Vector of skew-symmetric matrices (B, 3, 3) -> (B, 3)."""
    return np.stack([m[:, 2, 1], m[:, 0, 2], m[:, 1, 0]], axis=-1)


def normalize(v: np.ndarray, eps: float = 1e-12) -> np.ndarray:
    """Rows of ``v`` scaled to unit length (rows shorter than eps are left near zero)."""
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), eps)
