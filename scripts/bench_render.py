"""Rendering speed: frames/s of the env's rgb_array frames and the wall time of a recorded episode video.

Usage:
  python scripts/bench_render.py [--frames 200] [--size 480] [--cameras chase fixed] [--fps 25] [--full-redraw]

1. frames/s: a Hover-v0 episode (quad_x) flown by the cascaded controller, ``env.render()`` after
   every control step for ``--frames`` steps; only the render calls are timed (wall and process
   CPU time). The first frame (figure construction) is timed apart.
2. video: one whole 10 s Hover episode recorded to mp4 (moviepy), from ``reset`` to the written
   file, at ``--fps`` frames per second of video (one frame every control_hz / fps steps) with
   `multirotor_gym.rendering.FrameSkipRecordVideo`; where that does not exist (older commits),
   Gymnasium's ``RecordVideo`` with a frame every control step.

``--full-redraw`` swaps the env's renderer for one that redraws the whole figure each frame
(``blit=False``), for comparison. The 1-minute load average is printed before and after: on a
shared machine, say whether the run was alone.
"""

from __future__ import annotations

import argparse
import os
import platform
import resource
import tempfile
import time

import gymnasium as gym

import multirotor_gym  # noqa: F401  (registers the ids)
from multirotor_gym.agents.controllers import ControllerPolicy

try:
    from multirotor_gym.rendering import FrameSkipRecordVideo
except ImportError:  # commits before frame skipping: one frame per control step
    FrameSkipRecordVideo = None

ENV_ID = "multirotor_gym/Hover-v0"


def _cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _make(camera: str, size: int, full_redraw: bool):
    env = gym.make(ENV_ID, render_mode="rgb_array", camera=camera, render_size=size)
    if full_redraw:
        from multirotor_gym.rendering import MultirotorRenderer

        base = env.unwrapped
        base._renderer = MultirotorRenderer(base.spec_vehicle, width=size, height=size, camera=camera, blit=False)
    return env


def bench_frames(camera: str, frames: int, size: int, full_redraw: bool, seed: int) -> dict:
    env = _make(camera, size, full_redraw)
    policy = ControllerPolicy(env.unwrapped.spec_vehicle)
    obs, _ = env.reset(seed=seed)
    t0 = time.perf_counter()
    first = env.render()
    first_s = time.perf_counter() - t0
    wall = cpu = 0.0
    done = False
    for _ in range(frames):
        if done:
            obs, _ = env.reset()
            policy.reset()
        obs, _, term, trunc, _ = env.step(policy(obs, env))
        done = term or trunc
        w0, c0 = time.perf_counter(), time.process_time()
        frame = env.render()
        wall += time.perf_counter() - w0
        cpu += time.process_time() - c0
    env.close()
    assert frame.shape == first.shape == (size, size, 3)
    return {"first_s": first_s, "fps_wall": frames / wall, "fps_cpu": frames / cpu}


def bench_video(camera: str, size: int, fps: float, full_redraw: bool, seed: int) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        folder = os.path.join(tmp, "videos")
        env = _make(camera, size, full_redraw)
        if FrameSkipRecordVideo is not None:
            env = FrameSkipRecordVideo(env, folder, fps=fps, episode_trigger=lambda i: i == 0)
            video_fps = env.frames_per_sec
        else:
            env = gym.wrappers.RecordVideo(env, folder, episode_trigger=lambda i: i == 0, disable_logger=True)
            video_fps = env.frames_per_sec
        policy = ControllerPolicy(env.unwrapped.spec_vehicle)
        w0, c0, k0 = time.perf_counter(), time.process_time(), _children_cpu()
        obs, _ = env.reset(seed=seed)
        steps, done = 0, False
        while not done:
            obs, _, term, trunc, info = env.step(policy(obs, env))
            steps += 1
            done = term or trunc
        env.close()  # writes the file
        wall, cpu, encoder = time.perf_counter() - w0, time.process_time() - c0, _children_cpu() - k0
        (path,) = [os.path.join(folder, f) for f in os.listdir(folder) if f.endswith(".mp4")]
        size_kb = os.path.getsize(path) / 1024
    return {
        "episode_s": info["time"],
        "steps": steps,
        "video_fps": float(video_fps),
        "wall_s": wall,
        "cpu_s": cpu,
        "encoder_cpu_s": encoder,
        "kb": size_kb,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200, help="frames per camera for the frames/s figure")
    parser.add_argument("--size", type=int, default=480, help="frame width and height [px]")
    parser.add_argument("--cameras", nargs="+", default=["chase", "fixed"], choices=["chase", "fixed"])
    parser.add_argument("--fps", type=float, default=25.0, help="video frame rate [frames/s of video]")
    parser.add_argument("--full-redraw", action="store_true", help="redraw the whole figure every frame")
    parser.add_argument("--no-video", action="store_true", help="skip the recorded-episode timing")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    print(f"{_cpu_name()}, {os.cpu_count()} cores; load average before: {os.getloadavg()[0]:.2f}")
    print(f"{ENV_ID}, quad_x, cascaded controller, {args.size} px, full redraw: {args.full_redraw}")
    for camera in args.cameras:
        r = bench_frames(camera, args.frames, args.size, args.full_redraw, args.seed)
        print(
            f"frames  {camera:5s}: {r['fps_wall']:6.1f} frames/s wall, {r['fps_cpu']:6.1f} frames/s CPU "
            f"({args.frames} frames; first frame {r['first_s']:.2f} s)",
            flush=True,
        )
    if not args.no_video:
        for camera in args.cameras:
            r = bench_video(camera, args.size, args.fps, args.full_redraw, args.seed)
            print(
                f"video   {camera:5s}: {r['episode_s']:.1f} s episode ({r['steps']} steps) at "
                f"{r['video_fps']:g} frames/s of video: {r['wall_s']:.1f} s wall, {r['cpu_s']:.1f} s CPU "
                f"+ {r['encoder_cpu_s']:.1f} s CPU in ffmpeg, {r['kb']:.0f} kB",
                flush=True,
            )
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
