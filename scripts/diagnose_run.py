"""Why a trained run's episodes fail: per episode, the worst position error, body
rate and heading error over the task's final success window, and which part of
the success rule each failing episode missed.

    python scripts/diagnose_run.py runs/hover_ppo_quad_x [--episodes 100] [--seed 100000]
        [--which best] [--stochastic] [--set randomize=0.2 --set obs_noise=0.01]

Seeds default to 100000.. (not used by training's evaluations). ``--set`` overrides
an env option (TOML value) on top of the run's own ``env_kwargs``.
"""

from __future__ import annotations

import argparse
import math

import gymnasium as gym
import numpy as np
import tomllib

import multirotor_gym  # noqa: F401
from multirotor_gym.envs.options import episode_steps
from multirotor_gym.training.evaluate import success_window, task_class
from multirotor_gym.training.train import load_policy


def _option(text: str) -> tuple[str, object]:
    name, _, value = text.partition("=")
    if not name or not value:
        raise argparse.ArgumentTypeError(f"--set wants NAME=VALUE, got {text!r}")
    try:
        return name, tomllib.loads(f"v = {value}")["v"]
    except tomllib.TOMLDecodeError:
        return name, value


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("run")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=100_000)
    parser.add_argument("--which", default="best", help="best, final or a checkpoint's step count")
    parser.add_argument("--stochastic", action="store_true", help="sample actions as in training (default: the mean)")
    parser.add_argument("--set", type=_option, action="append", default=[], metavar="NAME=VALUE")
    args = parser.parse_args()
    model, normalize_obs, config = load_policy(args.run, args.which)
    kwargs = {**config.env_kwargs, **dict(args.set)}
    env_id = config.env_id
    venv = gym.make_vec(
        env_id,
        num_envs=args.episodes,
        vectorization_mode="vector_entry_point",
        max_episode_steps=episode_steps(env_id, **kwargs),
        **kwargs,
    )
    batch = venv.unwrapped.batch
    window = max(1, int(round(success_window(env_id) / batch.sim.control_dt)))
    obs, _ = venv.reset(seed=args.seed)
    rows = {"error": [], "rate": [], "heading": []}
    offsets = []  # (T, episodes, 3): the position error vector, world NED
    crashed = np.zeros(args.episodes, dtype=bool)
    success = np.zeros(args.episodes, dtype=bool)
    done = np.zeros(args.episodes, dtype=bool)
    reasons: dict[int, tuple[str, float]] = {}
    first = True
    while not done.all():
        if not first:
            # Rates and heading of the state the last step reached, read before this step
            # (a step that ends an episode resets it at once): the window's last step is
            # missing from these two, the position error comes from the env's own info.
            task, sim = batch.task, batch.sim
            psi = np.arctan2(sim.heading[:, 1], sim.heading[:, 0])
            rows["rate"].append(np.linalg.norm(sim.rates, axis=1))
            rows["heading"].append(np.abs((psi - task.yaw_ref + np.pi) % (2 * np.pi) - np.pi))
            offsets.append(task.position_error().copy())
        first = False
        obs, _, terminated, truncated, info = venv.step(
            model.predict(normalize_obs(obs), deterministic=not args.stochastic)[0]
        )
        src = info.get("final_info", info)
        rows["error"].append(np.asarray(src["position_error"], dtype=float))
        for i in np.flatnonzero(terminated & ~done):
            reasons[i] = (str(src["termination"][i]), len(rows["error"]) * batch.sim.control_dt)
        crashed |= terminated & ~done
        success |= (terminated | truncated) & ~done & np.asarray(src["is_success"], dtype=bool)
        done |= terminated | truncated
    venv.close()
    # Episodes all last the same number of steps unless they crash: the final window is
    # the last `window` steps of each non-crashed episode.
    arrays = {k: np.array(v) for k, v in rows.items()}  # (T, episodes)
    tail = {k: v[-window:].max(axis=0) for k, v in arrays.items() if len(v)}
    rule = task_class(env_id)
    print(f"{args.run} ({args.which}) on {env_id} with {kwargs}, {args.episodes} episodes from seed {args.seed}")
    print(
        f"success {100 * success.mean():.0f} %, crashes {100 * crashed.mean():.0f} %; "
        f"final {window * batch.sim.control_dt:g} s window ({rule.__name__}), over the episodes that did not crash:"
    )
    alive = ~crashed
    for name, unit, scale in (("error", "m", 1.0), ("rate", "rad/s", 1.0), ("heading", "deg", 180 / math.pi)):
        v = tail[name][alive] * scale
        if v.size:
            q = np.percentile(v, [50, 90, 100])
            print(f"  worst {name:<8} median {q[0]:8.3f}  90th {q[1]:8.3f}  max {q[2]:8.3f} {unit}")
    if offsets and alive.any():
        # A steady offset (trim error) shows as a mean error vector far from zero.
        mean_offset = np.array(offsets)[-window:].mean(axis=0)[alive]
        q = np.percentile(mean_offset, [10, 50, 90], axis=0)
        print(
            "  mean error vector over the window (target - position, NED) [m], 10th / 50th / 90th percentile: "
            + ", ".join(f"{axis} {q[0, k]:+.3f} / {q[1, k]:+.3f} / {q[2, k]:+.3f}" for k, axis in enumerate("NED"))
        )
    if reasons:
        kinds = sorted({r for r, _ in reasons.values()})
        print(
            "crashes: "
            + ", ".join(f"{k} {sum(r == k for r, _ in reasons.values())}" for k in kinds)
            + "; at t = "
            + ", ".join(f"{t:.1f}" for _, t in sorted(reasons.values(), key=lambda r: r[1])[:15])
            + " s"
        )
    failed = alive & ~success
    if failed.any():
        print(f"{failed.sum()} failing episodes that did not crash; their worst values in the window:")
        for i in np.flatnonzero(failed)[:10]:
            print(
                f"  episode {i} (seed {args.seed + i}): |e| {tail['error'][i]:.3f} m, |omega| "
                f"{tail['rate'][i]:.3f} rad/s, heading {math.degrees(tail['heading'][i]):.1f} deg"
            )


if __name__ == "__main__":
    main()
