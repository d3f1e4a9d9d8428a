"""RLlib PPO on the native vector env against the SB3 path: env steps/s and success after the same steps.

Usage:  python scripts/bench_rllib.py [--runners 1,2] [--steps 49152] [--success-steps 1000000]
        [--success-runners 2] [--episodes 100] [--num-cpus 2] [--env multirotor_gym/Hover-v0]
        [--hp key=value ...] [--skip-success] [--json out.json]

Throughput: the PPO recipe of ``agents/hyperparams/ppo.toml`` for ``--env`` (the same
recipe for both paths), one warm-up iteration not counted, then whole iterations up to
``--steps`` env steps, with

* SB3: ``scripts/bench_train.py``'s measurement (its `run_one`, a fresh interpreter,
  `multirotor_gym.threads`' automatic thread settings), without evaluations;
* RLlib: `multirotor_gym.distributed` on a local Ray instance of ``--num-cpus`` CPUs with
  each runner count of ``--runners`` (the recipe's 256 envs shared out over the runners,
  so that an iteration has the recipe's 16384 steps), the learner in the driver. Where
  the time went: "sample" (the runners' ``sample()`` calls, in parallel, with the transfer
  of their episodes), "learn" (the learner's update: GAE and the epochs), "other" (weight
  and connector-state sync, metrics); per runner: its rate while sampling (its share of
  the steps over the sampling time), and the native env's step and the policy's forward
  pass per vector step (RLlib's own timers, exponential averages).

Success: both paths train ``--success-steps`` steps (SB3 with `multirotor_gym.training.train`,
RLlib with ``--success-runners`` runners) and the final models are evaluated on the same
``--episodes`` seeded episodes (seeds 100000 + i) by `multirotor_gym.training.evaluate`.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "scripts"))
sys.path.insert(0, str(ROOT))

import bench_train  # noqa: E402  (scripts/bench_train.py: the SB3 measurement, machine and versions)

import multirotor_gym  # noqa: E402, F401  (before Ray imports torch: its OpenMP threads then wait passively)


def rllib_throughput(runners: int, steps: int, env_id: str, overrides: list[str], num_cpus: int) -> dict:
    """RLlib PPO's env steps per second with ``runners`` EnvRunners (see the module docstring)."""
    import ray
    import ray.rllib.algorithms.ppo.ppo as ppo_module

    from multirotor_gym.distributed import envs
    from multirotor_gym.distributed.options import RayOptions
    from multirotor_gym.distributed.rllib import ppo_config
    from multirotor_gym.distributed.runs import stop_algorithm
    from multirotor_gym.training.config import TrainConfig

    config = TrainConfig.build("PPO", env_id, overrides, output="unused")
    options = RayOptions(runners=runners, num_cpus=num_cpus)
    times = {"sample": 0.0, "learn": 0.0}

    original_sample = ppo_module.synchronous_parallel_sample
    ray.init(num_cpus=num_cpus, include_dashboard=False, log_to_driver=False)
    try:
        envs.register()
        start = time.perf_counter()
        algo = ppo_config(config, options).build_algo()
        build = time.perf_counter() - start
        ppo_module.synchronous_parallel_sample = bench_train.timed(times, "sample", original_sample)
        algo.learner_group.update = bench_train.timed(times, "learn", algo.learner_group.update)
        result = algo.train()  # warm-up: not counted
        done0 = result["num_env_steps_sampled_lifetime"]
        times.update(sample=0.0, learn=0.0)
        start = time.perf_counter()
        while result["num_env_steps_sampled_lifetime"] - done0 < steps:
            result = algo.train()
        wall = time.perf_counter() - start
        measured = result["num_env_steps_sampled_lifetime"] - done0
        runner_metrics = result.get("env_runners", {})
        stop_algorithm(algo)
    finally:
        ppo_module.synchronous_parallel_sample = original_sample
        ray.shutdown()
    per_runner = options.envs_for(config.n_envs)
    return {
        "name": f"rllib {runners} runner{'s' * (runners != 1)}",
        "runners": runners,
        "envs_per_runner": per_runner,
        "steps": int(measured),
        "steps_per_s": measured / wall,
        "wall_s": wall,
        "sample_s": times["sample"],
        "learn_s": times["learn"],
        "other_s": wall - times["sample"] - times["learn"],
        "per_runner_steps_per_s": measured / max(1, runners) / max(1e-9, times["sample"]),
        "learner_samples_per_s": measured / max(1e-9, times["learn"]),
        "env_step_ms": 1000 * float(runner_metrics.get("env_step_timer", float("nan"))),
        "inference_ms": 1000 * float(runner_metrics.get("rlmodule_inference_timer", float("nan"))),
        "build_s": build,
    }


def sb3_throughput(steps: int, env_id: str, overrides: list[str]) -> dict:
    """bench_train's measurement of the SB3 path (automatic thread settings, nothing in the background)."""
    args = argparse.Namespace(
        steps=steps, env=env_id, hp=overrides, timeout=1800.0, wait_quiet=0.0, background_session="new"
    )
    result = bench_train.run_one({"name": "auto", "env": {}}, 0, args)
    result["name"] = "sb3"
    return result


def success_after(steps: int, runners: int, env_id: str, overrides: list[str], episodes: int, num_cpus: int) -> list:
    """Train both paths ``steps`` steps and evaluate their final models on the same seeded episodes."""
    from multirotor_gym.distributed import runs
    from multirotor_gym.distributed.options import RayOptions
    from multirotor_gym.training.config import TrainConfig
    from multirotor_gym.training.evaluate import evaluate_policy_fn
    from multirotor_gym.training.train import load_policy, policy_fn, read_train_time, train

    common = [*overrides, f"total_timesteps={steps}", f"eval_freq={steps}", f"checkpoint_freq={10 * steps}"]
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench_rllib_") as tmp:
        sb3 = TrainConfig.build("PPO", env_id, common, output=str(Path(tmp, "sb3")))
        out = train(sb3, progress_bar=False)
        model, normalize_obs, config = load_policy(out, "final")
        summary = evaluate_policy_fn(
            env_id, policy_fn(model, normalize_obs), episodes=episodes, seed=100_000, **config.env_kwargs
        )
        rows.append({"name": "sb3", "train_s": read_train_time(out)[0], "steps": read_train_time(out)[1], **summary})

        rl = TrainConfig.build("PPO", env_id, common, output=str(Path(tmp, "rllib")))
        out = runs.train(rl, RayOptions(runners=runners, num_cpus=num_cpus))
        record = runs.evaluate_run(out, episodes=episodes, seed=100_000, which="final")
        seconds, done = read_train_time(out)
        rows.append({"name": f"rllib {runners} runners", "train_s": seconds, "steps": done, **record})
    return rows


def throughput_table(rows: list[dict]) -> str:
    head = (
        f"{'path':<18} {'steps/s':>8} {'sample':>7} {'learn':>6} {'other':>6} {'per runner':>11} "
        f"{'learner':>9} {'env step':>9} {'infer':>7}"
    )
    lines = [head, "-" * len(head)]
    for r in rows:
        if r["name"] == "sb3":
            update = r["update_s"] / r["wall_s"]
            lines.append(
                f"{'sb3 (1 process)':<18} {r['steps_per_s']:>8,.0f} {1 - update:>7.0%} {update:>6.0%} "
                f"{'':>6} {'':>11} {r['steps'] / r['update_s']:>9,.0f} {'':>9} {'':>7}"
            )
            continue
        lines.append(
            f"{r['name']:<18} {r['steps_per_s']:>8,.0f} {r['sample_s'] / r['wall_s']:>7.0%} "
            f"{r['learn_s'] / r['wall_s']:>6.0%} {r['other_s'] / r['wall_s']:>6.0%} "
            f"{r['per_runner_steps_per_s']:>11,.0f} {r['learner_samples_per_s']:>9,.0f} "
            f"{r['env_step_ms']:>7.1f}ms {r['inference_ms']:>5.1f}ms"
        )
    return "\n".join(lines)


def success_table(rows: list[dict]) -> str:
    head = f"{'path':<18} {'steps':>10} {'train s':>8} {'success':>8} {'crash':>6} {'mean err [m]':>13}"
    lines = [head, "-" * len(head)]
    for r in rows:
        lines.append(
            f"{r['name']:<18} {r['steps']:>10,} {r['train_s']:>8.0f} {100 * r['success_rate']:>7.0f}% "
            f"{100 * r['crash_rate']:>5.0f}% {r['mean_error']:>13.3f}"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--env", default="multirotor_gym/Hover-v0")
    p.add_argument("--runners", default="1,2", help="runner counts to measure, comma-separated")
    p.add_argument("--steps", type=int, default=49152, help="measured env steps per throughput run (after warm-up)")
    p.add_argument("--num-cpus", type=int, default=2, help="CPUs of the local Ray instance")
    p.add_argument("--success-steps", type=int, default=1_000_000, help="training steps of the success comparison")
    p.add_argument("--success-runners", type=int, default=2, help="RLlib runners of the success comparison")
    p.add_argument("--episodes", type=int, default=100, help="evaluation episodes of the success comparison")
    p.add_argument("--skip-success", action="store_true", help="throughput only")
    p.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE", help="override the recipe (both paths)")
    p.add_argument("--json", help="write the results here")
    args = p.parse_args(argv)
    runner_counts = [int(s) for s in args.runners.split(",")]

    print(f"machine: {bench_train.machine()}")
    import ray

    print(f"software: {bench_train.versions()}, ray {ray.__version__}")
    print(f"command: {shlex.join([Path(sys.executable).name, *sys.argv])}")
    print(f"recipe: PPO {args.env} from agents/hyperparams/ppo.toml" + (f" with {args.hp}" if args.hp else ""))
    print(f"throughput: {args.steps:,} measured steps per run after one warm-up iteration", flush=True)
    results = {"machine": bench_train.machine(), "argv": sys.argv, "throughput": [], "success": []}
    start = time.perf_counter()
    results["throughput"].append(sb3_throughput(args.steps, args.env, args.hp))
    print(f"  sb3: {results['throughput'][-1]['steps_per_s']:,.0f} steps/s", flush=True)
    for runners in runner_counts:
        row = rllib_throughput(runners, args.steps, args.env, args.hp, args.num_cpus)
        results["throughput"].append(row)
        print(f"  {row['name']}: {row['steps_per_s']:,.0f} steps/s (built in {row['build_s']:.0f} s)", flush=True)
    print()
    print(throughput_table(results["throughput"]), flush=True)
    if not args.skip_success:
        print(f"\nsuccess after {args.success_steps:,} steps, final models, {args.episodes} episodes:", flush=True)
        results["success"] = success_after(
            args.success_steps, args.success_runners, args.env, args.hp, args.episodes, args.num_cpus
        )
        print(success_table(results["success"]))
    print(f"\ntotal {time.perf_counter() - start:.0f} s")
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=1, default=float))
    return 0


if __name__ == "__main__":
    sys.exit(main())
