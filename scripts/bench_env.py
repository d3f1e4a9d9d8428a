"""Environment benchmark: env steps per second and simulated seconds per wall second.

Usage:  python scripts/bench_env.py [--env multirotor_gym/Hover-v0] [--seconds 2]

Single env through `gymnasium.make` (its default wrappers included) with random
actions and resets counted; native vector env through `gymnasium.make_vec(...,
vectorization_mode="vector_entry_point")` at N = 1, 64, 1024, 4096 (autoreset
included); the SB3 `VecEnv` adapter at the largest N; and, with the env options
of the PPO recipe for the task (`agents/hyperparams/ppo.toml`: heading-frame
observation, error integral), the single env and the adapter at its 256 envs.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import multirotor_gym  # noqa: F401  (registers the ids)
from multirotor_gym.training.config import load_hyperparams

SIZES = (1, 64, 1024, 4096)


def bench_single(env_id: str, seconds: float, **kwargs) -> tuple[float, float]:
    env = gym.make(env_id, **kwargs)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    actions = rng.uniform(-0.1, 0.1, (1000, env.action_space.shape[0])).astype(np.float32)
    for a in actions[:200]:  # warm-up (compilation cache, branch predictors)
        _, _, term, trunc, _ = env.step(a)
        if term or trunc:
            env.reset()
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for a in actions:
            _, _, term, trunc, _ = env.step(a)
            if term or trunc:
                env.reset()
        steps += len(actions)
    elapsed = time.perf_counter() - start
    dt = env.unwrapped.batch.sim.control_dt
    return steps / elapsed, steps * dt / elapsed


def bench_vector(env_id: str, n: int, seconds: float, sb3: bool = False, **kwargs) -> tuple[float, float]:
    if sb3:
        from multirotor_gym.sb3 import SB3VecEnv

        env = SB3VecEnv(env_id, num_envs=n, seed=0, **kwargs)
        env.reset()
        dt = env.venv.unwrapped.batch.sim.control_dt

        def step(a):
            env.step_async(a)
            env.step_wait()
    else:
        env = gym.make_vec(env_id, num_envs=n, vectorization_mode="vector_entry_point", **kwargs)
        env.reset(seed=0)
        dt = env.unwrapped.batch.sim.control_dt
        step = env.step
    rng = np.random.default_rng(0)
    a = rng.uniform(-0.1, 0.1, (n, env.action_space.shape[-1])).astype(np.float32)
    for _ in range(5):
        step(a)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        step(a)
        steps += 1
    elapsed = time.perf_counter() - start
    return steps * n / elapsed, steps * n * dt / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--env", default="multirotor_gym/Hover-v0")
    parser.add_argument("--vehicle", default="quad_x")
    parser.add_argument("--seconds", type=float, default=2.0)
    args = parser.parse_args()
    kw = dict(vehicle=args.vehicle)
    print(f"{args.env}, vehicle {args.vehicle}, 100 Hz control, 500 Hz RK4 physics")
    print(f"{'setting':<28} {'env steps/s':>14} {'sim s / wall s':>15}")
    sps, rt = bench_single(args.env, args.seconds, **kw)
    print(f"{'single env (gym.make)':<28} {sps:>14,.0f} {rt:>15,.0f}")
    for n in SIZES:
        sps, rt = bench_vector(args.env, n, args.seconds, **kw)
        print(f"{f'vector env N={n}':<28} {sps:>14,.0f} {rt:>15,.0f}")
    sps, rt = bench_vector(args.env, SIZES[-1], args.seconds, sb3=True, **kw)
    print(f"{f'SB3 VecEnv adapter N={SIZES[-1]}':<28} {sps:>14,.0f} {rt:>15,.0f}")
    recipe = load_hyperparams("PPO", args.env)
    options = dict(kw, **recipe.get("env_kwargs", {}))
    print(f"PPO recipe env options: {recipe.get('env_kwargs', {})}")
    sps, rt = bench_single(args.env, args.seconds, **options)
    print(f"{'single env, recipe options':<28} {sps:>14,.0f} {rt:>15,.0f}")
    n = int(recipe.get("n_envs", 256))
    sps, rt = bench_vector(args.env, n, args.seconds, sb3=True, **options)
    print(f"{f'SB3 adapter N={n}, recipe':<28} {sps:>14,.0f} {rt:>15,.0f}")


if __name__ == "__main__":
    main()
