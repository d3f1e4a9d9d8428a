"""Shared input checking for the batched public physics functions."""

from __future__ import annotations

import numpy as np


def as_float_array(name: str, value, last: int | None) -> np.ndarray:
    """float64 array with a checked last axis and only finite entries."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise TypeError(f"{name} must be an array of real numbers") from None
    if last is not None and (arr.ndim == 0 or arr.shape[-1] != last):
        raise ValueError(f"{name} must have last axis of length {last}, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} contains NaN or inf")
    return arr


def flatten_batch(arrays: dict[str, np.ndarray]) -> tuple[tuple[int, ...], list[np.ndarray]]:
    """Broadcast the leading axes of named arrays; return (batch_shape, [(B, k) arrays])."""
    try:
        batch = np.broadcast_shapes(*(a.shape[:-1] for a in arrays.values()))
    except ValueError:
        shapes = {k: a.shape for k, a in arrays.items()}
        raise ValueError(f"leading (batch) axes do not broadcast: {shapes}") from None
    size = int(np.prod(batch)) if batch else 1
    flat = [
        np.ascontiguousarray(np.broadcast_to(a, batch + a.shape[-1:]).reshape(size, a.shape[-1]))
        for a in arrays.values()
    ]
    return batch, flat
