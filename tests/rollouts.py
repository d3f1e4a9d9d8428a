"""Reference rollouts that pin the envs' numbers across structural refactors.

`record()` steps every registered id under a handful of configurations that
exercise every observation block (task block, error integral, heading frame),
every reward term, observation noise, randomization and wind, with seeded random
actions, and returns the arrays that a user sees: observations, rewards,
terminated/truncated and the numeric info entries. `tests/data/rollouts.npz` holds
what `record()` gave at commit 5c06782 (before the declared-layout refactor;
WindHover-v0's rows re-recorded when its wind ramp, wind_ramp_s = 1 s, became the default;
the info key reward_heading_precision, 0 at its default weight, added with every other
array unchanged to the bit; ForwardFlight-v0's reward and reward_alive re-recorded when its
alive bonus became 7.2, and its noise_random_wind observations when the noise left its
structurally zero entries alone, every other array unchanged; Waypoint-v0's reward and its
new reward_approach and reward_course when those terms were added, every other array kept as recorded),
written by ``python -m tests.rollouts --record``; `test_rollouts.py` checks that today's
code gives the same to 1e-6 (another CPU's vectorised libm may differ in the last
bit: 2.7e-13 seen), and ``python -m tests.rollouts --check`` checks it bit for bit. On
another CPU, check a refactor bit for bit against a recording of the code before it
(``--record --file before.npz``, then ``--check --file before.npz``). Re-record the
reference only for a change that is meant to alter numbers, and say so in the commit.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

import multirotor_gym  # noqa: F401  (registers the ids)
from multirotor_gym.envs import ENV_IDS

DATA = Path(__file__).parent / "data" / "rollouts.npz"
STEPS = 60
CONFIGS = {
    "default": {},
    "hex_heading_integral": {"vehicle": "hex", "observation_frame": "heading", "error_integral": 1.0},
    "noise_random_wind": {"obs_noise": 0.01, "randomize": 0.2, "wind": "moderate", "model": "model2"},
}


def _rollout(env_id: str, kwargs: dict, seed: int) -> dict[str, np.ndarray]:
    env = gym.make(env_id, **kwargs)
    actions = np.random.default_rng(seed).uniform(-0.3, 0.3, (STEPS, env.action_space.shape[0]))
    obs, info = env.reset(seed=seed)
    rows: dict[str, list] = {"obs": [obs]}
    for t in range(STEPS):
        # Near-hover actions keep most episodes alive; resets cover the termination paths.
        obs, reward, terminated, truncated, info = env.step(actions[t])
        rows["obs"].append(obs)
        rows.setdefault("reward", []).append(reward)
        rows.setdefault("done", []).append([terminated, truncated])
        for key in sorted(info):
            value = np.asarray(info[key])
            if value.dtype.kind in "fiub" and value.size <= 64:
                rows.setdefault(f"info.{key}", []).append(value.astype(np.float64).ravel())
        if terminated or truncated:
            obs, info = env.reset()
            rows["obs"].append(obs)
    env.close()
    return {key: np.array(value, dtype=np.float64) for key, value in rows.items()}


def _vector_rollout(env_id: str, seed: int) -> dict[str, np.ndarray]:
    env = gym.make_vec(env_id, num_envs=3, vectorization_mode="vector_entry_point", episode_seconds=0.2)
    actions = np.random.default_rng(seed).uniform(-0.3, 0.3, (STEPS, 3, env.single_action_space.shape[0]))
    obs, _ = env.reset(seed=seed)
    out = {"obs": [obs], "reward": [], "done": []}
    for t in range(STEPS):
        obs, reward, terminated, truncated, _ = env.step(actions[t])
        out["obs"].append(obs)
        out["reward"].append(reward)
        out["done"].append(np.stack([terminated, truncated]))
    env.close()
    return {key: np.array(value, dtype=np.float64) for key, value in out.items()}


def record() -> dict[str, np.ndarray]:
    arrays = {}
    for k, env_id in enumerate(ENV_IDS):
        name = env_id.split("/")[1]
        for c, (config, kwargs) in enumerate(CONFIGS.items()):
            for key, value in _rollout(env_id, kwargs, seed=100 * k + c).items():
                arrays[f"{name}/{config}/{key}"] = value
        for key, value in _vector_rollout(env_id, seed=1000 + k).items():
            arrays[f"{name}/vector/{key}"] = value
    return arrays


def compare(arrays: dict[str, np.ndarray], tolerance: float, path: Path = DATA) -> list[str]:
    """What differs between ``arrays`` and the rollouts recorded in ``path`` (empty: the
    same). ``tolerance`` 0 asks for the same bits."""
    with np.load(path) as data:
        recorded = dict(data)
    problems = []
    if set(arrays) != set(recorded):
        problems.append(
            f"keys differ: new {sorted(set(arrays) - set(recorded))}, missing {sorted(set(recorded) - set(arrays))}"
        )
    for key in sorted(set(arrays) & set(recorded)):
        new, old = arrays[key], recorded[key]
        if new.shape != old.shape:
            problems.append(f"{key}: shape {new.shape} != recorded {old.shape}")
        elif tolerance == 0 and not np.array_equal(new, old, equal_nan=True):
            problems.append(f"{key}: not bit-identical (max |diff| {np.nanmax(np.abs(new - old)):.3g})")
        elif not np.allclose(new, old, rtol=tolerance, atol=tolerance, equal_nan=True):
            problems.append(f"{key}: max |diff| {np.nanmax(np.abs(new - old)):.3g} > {tolerance:g}")
    return problems


def main(argv: list[str] | None = None) -> int:
    """``--check`` compares today's rollouts with a recording, ``--record`` writes one;
    anything else is a usage error, so that a mistyped flag never overwrites the reference."""
    import argparse

    parser = argparse.ArgumentParser(prog="python -m tests.rollouts", description=__doc__.split("\n\n")[0])
    mode = parser.add_mutually_exclusive_group(required=True)
    mode.add_argument("--check", action="store_true", help="compare today's rollouts with FILE, bit for bit")
    mode.add_argument("--record", action="store_true", help="write today's rollouts to FILE")
    parser.add_argument(
        "--file",
        type=Path,
        default=DATA,
        help="the recording (default: the reference, tests/data/rollouts.npz). Bit-level checks hold only on "
        "the CPU that recorded: to check a refactor elsewhere, --record --file before.npz first",
    )
    args = parser.parse_args(argv)
    if args.check:
        problems = compare(record(), tolerance=0.0, path=args.file)
        print("\n".join(problems) or f"identical to the bit ({args.file})")
        return 1 if problems else 0
    args.file.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.file, **record())
    print(f"wrote {args.file}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
