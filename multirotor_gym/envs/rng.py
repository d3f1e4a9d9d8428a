"""Per-environment random streams that are cheap to draw from as a batch.

Every sub-environment owns a `numpy.random.Generator`, so what happens in
environment i depends only on its own seed: a vector environment reproduces,
env by env, the single environment seeded alike. Drawing from thousands of
generators one by one every step would be slow, so each stream pre-draws a
buffer of standard normals; a batch of normal draws is then one vectorised
gather, and a stream refills (alone) when its buffer runs out.

`BatchRandom` (and its `view` on a subset of envs) offers the Generator-style
methods `standard_normal`, `normal`, `uniform`, `random` and `integers`, with
the rule that the first axis of ``size`` is the env axis: row k of the result
comes from env k's own stream. Components written against a Generator (wind
models, tasks) therefore stay reproducible env by env.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

BUFFER = 512


def _shape(size, count: int) -> tuple[int, ...]:
    shape = (size,) if isinstance(size, (int, np.integer)) else tuple(size)
    if not shape or shape[0] != count:
        raise ValueError(f"size must start with the number of envs ({count}), got {size!r}")
    return shape


class _Streams:
    """Generator-like draws over the envs ``index`` of a `BatchRandom`."""

    def __init__(self, owner: BatchRandom, index: np.ndarray) -> None:
        self._owner = owner
        self._index = np.asarray(index, dtype=np.int64)

    def __len__(self) -> int:
        return len(self._index)

    def generator(self, k: int) -> np.random.Generator:
        """The Generator of the k-th env of this view."""
        return self._owner.generators[self._index[k]]

    def standard_normal(self, size) -> np.ndarray:
        shape = _shape(size, len(self._index))
        per_env = int(np.prod(shape[1:], dtype=np.int64))
        return self._owner._normals(self._index, per_env).reshape(shape)

    def normal(self, loc=0.0, scale=1.0, size=None) -> np.ndarray:
        return loc + scale * self.standard_normal(size)

    def _per_env(self, size, draw) -> np.ndarray:
        shape = _shape(size, len(self._index))
        rest = shape[1:]
        return np.stack([draw(self.generator(k), rest) for k in range(len(self._index))]).reshape(shape)

    def uniform(self, low=0.0, high=1.0, size=None) -> np.ndarray:
        u = self._per_env(size, lambda g, rest: g.random(rest))
        return low + (np.asarray(high) - np.asarray(low)) * u

    def random(self, size=None) -> np.ndarray:
        return self._per_env(size, lambda g, rest: g.random(rest))

    def integers(self, low, high=None, size=None) -> np.ndarray:
        return self._per_env(size, lambda g, rest: g.integers(low, high, rest))


class BatchRandom(_Streams):
    """``num_envs`` independent generators with buffered standard-normal draws."""

    def __init__(self, num_envs: int, buffer: int = BUFFER) -> None:
        self.num_envs = int(num_envs)
        self.generators = [np.random.default_rng() for _ in range(self.num_envs)]
        self._buffer = np.empty((self.num_envs, buffer))
        self._pos = np.full(self.num_envs, buffer)
        super().__init__(self, np.arange(self.num_envs))

    def set_generator(self, index: int, generator: np.random.Generator) -> None:
        """Use ``generator`` for env ``index`` (and drop its buffered draws)."""
        self.generators[index] = generator
        self._pos[index] = self._buffer.shape[1]

    def seed(self, index: int, seed: int | None) -> None:
        self.set_generator(index, np.random.default_rng(seed))

    def snapshot(self, index: Sequence[int] | np.ndarray) -> list[tuple]:
        """The state of the streams of envs ``index`` (generator state, buffered
        normals, position), for `restore`: draws made in between are then undone."""
        return [(self.generators[i].bit_generator.state, self._buffer[i].copy(), int(self._pos[i])) for i in index]

    def restore(self, index: Sequence[int] | np.ndarray, snapshot: list[tuple]) -> None:
        """Put the streams of envs ``index`` back to a `snapshot` of the same envs."""
        for i, (state, buffer, pos) in zip(index, snapshot, strict=True):
            self.generators[i].bit_generator.state = state
            self._buffer[i] = buffer
            self._pos[i] = pos

    def view(self, index: Sequence[int] | np.ndarray) -> _Streams:
        """Draws restricted to the envs ``index`` (in that order)."""
        return _Streams(self, np.asarray(index, dtype=np.int64))

    def _normals(self, index: np.ndarray, dims: int) -> np.ndarray:
        size = self._buffer.shape[1]
        if dims > size:  # rare, large request: draw directly
            return np.stack([self.generators[i].standard_normal(dims) for i in index])
        empty = index[self._pos[index] + dims > size]
        for i in empty:
            self._buffer[i] = self.generators[i].standard_normal(size)
        self._pos[empty] = 0
        pos = self._pos[index]
        out = self._buffer[index[:, None], pos[:, None] + np.arange(dims)]
        self._pos[index] = pos + dims
        return out
