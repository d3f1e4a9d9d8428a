"""Evaluate a policy or controller on seeded episodes and summarise.

Episode success (task-specific, on the per-step ``info["success"]`` flag of the
task and ``terminated``): the episode must not crash, and the flag must hold at
every step of the final window of the task's `Task.success_window` seconds (the
env reports the same as ``info["is_success"]`` at an episode's end):

* Hover: within 0.1 m of the target, body rates below 0.1 rad/s and heading
  within 5 deg of the heading reference for the last 2 s;
* WindHover: within 0.5 m of the target and heading within 5 deg for the last 2 s;
* Waypoint: every waypoint reached, and within 0.3 m of the last one with the
  heading within 5 deg at the final step;
* Trajectory: within 0.15 m of the reference and heading within 5 deg for the
  last 2 s;
* ForwardFlight: air-velocity error below 1 m/s, altitude error below 0.5 m and
  heading error below 10 deg for the last 1 s.

Tracking error: per episode, the mean and the worst of ``info["position_error"]``
(the altitude error for ForwardFlight). Energy: the electrical energy drawn by
the motors, sum of power * dt [J].
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class EpisodeRecord:
    """Per-step arrays of one episode (T steps) and how it ended."""

    success: np.ndarray  # (T,) bool, the task's success flag after each step
    position_error: np.ndarray  # (T,) [m]
    power: np.ndarray  # (T,) [W]
    terminated: bool
    dt: float


def episode_metrics(record: EpisodeRecord, window_seconds: float) -> dict[str, float]:
    """Success, crash, mean/worst tracking error and energy of one episode."""
    steps = max(1, int(round(window_seconds / record.dt)))
    tail = record.success[-steps:]
    crashed = bool(record.terminated)
    ok = (not crashed) and len(record.success) >= steps and bool(np.all(tail))
    return {
        "success": float(ok),
        "crash": float(crashed),
        "mean_error": float(np.mean(record.position_error)),
        "worst_error": float(np.max(record.position_error)),
        "energy": float(np.sum(record.power) * record.dt),
    }


def summarise(metrics: list[dict[str, float]]) -> dict[str, float]:
    """Aggregate over episodes: rates in [0, 1], mean of means, worst of worsts."""
    if not metrics:
        raise ValueError("no episodes to summarise")
    return {
        "episodes": float(len(metrics)),
        "success_rate": float(np.mean([m["success"] for m in metrics])),
        "crash_rate": float(np.mean([m["crash"] for m in metrics])),
        "mean_error": float(np.mean([m["mean_error"] for m in metrics])),
        "worst_error": float(np.max([m["worst_error"] for m in metrics])),
        "energy": float(np.mean([m["energy"] for m in metrics])),
    }


def run_episodes(
    env_id: str, act: Callable[[np.ndarray, object], np.ndarray], episodes: int = 100, seed: int = 0, **env_kwargs
) -> list[EpisodeRecord]:
    """Run ``episodes`` seeded episodes in parallel in the native vector env (env i
    seeded ``seed + i``, one episode each). ``act(obs, venv)`` returns (episodes, N)
    actions; ``venv`` gives controllers access to states and references."""
    import gymnasium as gym

    import multirotor_gym  # noqa: F401
    from multirotor_gym.envs.options import episode_steps

    env_kwargs.setdefault("max_episode_steps", episode_steps(env_id, **env_kwargs))
    venv = gym.make_vec(env_id, num_envs=episodes, vectorization_mode="vector_entry_point", **env_kwargs)
    obs, _ = venv.reset(seed=seed)
    dt = venv.unwrapped.batch.sim.control_dt
    active = np.ones(episodes, dtype=bool)
    success, error, power = [[] for _ in range(episodes)], [[] for _ in range(episodes)], [[] for _ in range(episodes)]
    ended = np.zeros(episodes, dtype=bool)
    records: list[EpisodeRecord | None] = [None] * episodes
    while active.any():
        obs, _, terminated, truncated, info = venv.step(act(obs, venv))
        done = terminated | truncated
        src = info.get("final_info", info) if done.any() else info
        for i in np.flatnonzero(active):
            s = src if done[i] else info
            success[i].append(bool(s["success"][i]))
            error[i].append(float(s["position_error"][i]))
            power[i].append(float(s["power"][i]))
            if done[i]:
                records[i] = EpisodeRecord(
                    np.array(success[i]), np.array(error[i]), np.array(power[i]), bool(terminated[i]), dt
                )
                active[i] = False
                ended[i] = True
    venv.close()
    return [r for r in records if r is not None]


def task_class(env_id: str):
    """The `Task` class of a registered env id."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    import multirotor_gym  # noqa: F401  (registers the ids)

    return load_env_creator(gym.spec(env_id).entry_point).task_class


def success_window(env_id: str) -> float:
    """The success window [s] of a registered env id's task (`Task.success_window`)."""
    return task_class(env_id).success_window


def evaluate_policy_fn(env_id: str, act, episodes: int = 100, seed: int = 0, **env_kwargs) -> dict[str, float]:
    records = run_episodes(env_id, act, episodes, seed, **env_kwargs)
    window = success_window(env_id)
    return summarise([episode_metrics(r, window) for r in records])


def format_table(rows: list[tuple[str, dict[str, float]]]) -> str:
    """A plain-text table of summaries (one row per setting)."""
    head = f"{'setting':<34} {'success':>8} {'crash':>7} {'mean err [m]':>13} {'worst err [m]':>14} {'energy [J]':>11}"
    lines = [head, "-" * len(head)]
    for name, s in rows:
        lines.append(
            f"{name:<34} {100 * s['success_rate']:>7.1f}% {100 * s['crash_rate']:>6.1f}% "
            f"{s['mean_error']:>13.3f} {s['worst_error']:>14.3f} {s['energy']:>11.0f}"
        )
    return "\n".join(lines)
