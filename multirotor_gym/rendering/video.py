"""Episode videos at a stated frame rate: a frame every k-th control step.

Gymnasium's `RecordVideo` takes one frame per env step and plays them at the
env's ``metadata["render_fps"]``; for the multirotor envs that is the control
rate (100 Hz by default): real time, but a frame drawn for every step. Most of
those frames are never needed: a video at 25 frames/s shows the same flight
with a quarter of the drawing. `FrameSkipRecordVideo` is `RecordVideo` that
renders every k-th control step only (counted from each reset, whose frame is
the first) and writes the file at ``control_hz / k`` frames/s, so the video
still plays in real time.

Why a subclass rather than a wrapper under `RecordVideo`: `RecordVideo` calls
``render()`` after every step and records whatever comes back; a wrapper that
declines to render on skipped steps would have to return something, and every
return value there either becomes a frame or stops or spams the recording.
"""

from __future__ import annotations

import math
import numbers
from typing import Any

from gymnasium.wrappers import RecordVideo

__all__ = ["FrameSkipRecordVideo", "frame_skip"]


def frame_skip(control_hz: float, fps: float) -> tuple[int, float]:
    """``(k, video_fps)``: render every k-th control step, k = round(control_hz / fps) (at least 1);
    the video plays at ``control_hz / k`` frames/s (``fps`` itself when it divides ``control_hz``)."""
    for name, value in (("control_hz", control_hz), ("fps", fps)):
        if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value) or value <= 0:
            raise ValueError(f"{name} must be a positive finite number [frames/s], got {value!r}")
    if fps > control_hz:
        raise ValueError(f"fps must be in (0, control_hz = {control_hz:g}] frames/s, got {fps!r}")
    every = max(1, round(control_hz / fps))
    return every, control_hz / every


def _control_hz(env) -> float:
    """The env's control (step) rate [Hz]: the simulation's control_dt, else ``metadata["render_fps"]``."""
    sim = getattr(getattr(env.unwrapped, "batch", None), "sim", None)
    dt = getattr(sim, "control_dt", None)
    if dt is not None:
        return 1.0 / float(dt)
    rate = env.metadata.get("render_fps")
    if rate is None:
        raise ValueError("the env states no control rate (no batch.sim.control_dt and no metadata['render_fps'])")
    return float(rate)


class FrameSkipRecordVideo(RecordVideo):
    """Gymnasium's `RecordVideo` rendering every k-th control step, the file at ``control_hz / k`` frames/s.

    Args:
        env: an env with ``render_mode="rgb_array"`` (e.g. ``gym.make(id, render_mode="rgb_array")``).
        video_folder: where the mp4 files go (needs moviepy: the ``video`` extra).
        fps: wanted video frame rate [frames/s], in (0, control_hz]; the rate used is
            ``control_hz / k`` with k = round(control_hz / fps) (see `frame_skip`), in
            `frames_per_sec` and ``metadata["render_fps"]``. Default 25 (k = 4 at 100 Hz).
        every: k itself (an integer >= 1) instead of ``fps``.
        **kwargs: `RecordVideo`'s own (``episode_trigger``, ``step_trigger``,
            ``video_length`` in recorded frames, ``name_prefix``, ``disable_logger``, ...);
            not ``fps``.

    The skipped steps call no ``render()`` at all. The count restarts at every reset,
    so every episode's video starts with its reset frame; a recording started by
    ``step_trigger`` mid-episode keeps the episode's step grid.
    """

    def __init__(
        self, env, video_folder: str, *, fps: float | None = None, every: int | None = None, **kwargs: Any
    ) -> None:
        if not callable(getattr(RecordVideo, "_capture_frame", None)):  # pragma: no cover - Gymnasium changed
            raise RuntimeError("this Gymnasium's RecordVideo has no _capture_frame; FrameSkipRecordVideo needs it")
        control_hz = _control_hz(env)
        if every is not None:
            if fps is not None:
                raise ValueError("give fps or every, not both")
            if isinstance(every, bool) or not isinstance(every, numbers.Integral) or every < 1:
                raise ValueError(f"every must be an integer >= 1 [control steps per frame], got {every!r}")
            every, video_fps = int(every), control_hz / int(every)
        else:
            every, video_fps = frame_skip(control_hz, 25.0 if fps is None else fps)
        kwargs.setdefault("disable_logger", True)
        super().__init__(env, video_folder, fps=video_fps, **kwargs)
        self.every = every
        self.control_hz = control_hz
        self.metadata = {**self.env.metadata, "render_fps": video_fps}
        self._episode_step = 0

    def reset(self, *, seed: int | None = None, options: dict | None = None):
        self._episode_step = 0
        return super().reset(seed=seed, options=options)

    def step(self, action):
        self._episode_step += 1
        return super().step(action)

    def _capture_frame(self) -> None:
        if self._episode_step % self.every == 0:
            super()._capture_frame()
