"""The controller benchmark (``multirotor-gym benchmark``), and the older success table.

Usage:
  python scripts/benchmark.py [multirotor-gym benchmark options]     # the scenario suite
  python scripts/benchmark.py --episodes 100 [--vehicles quad_x hex] [--runs runs/hover_ppo_quad_x ...]

Without the table's options (--episodes, --vehicles, --runs) the script is
``multirotor-gym benchmark`` (`multirotor_gym.benchmark.cli_main`: the versioned
scenario suite, metrics, JSON results, report and --compare; see its --help).

The success table (what this script printed before the suite existed):

For each task x vehicle: the cascaded baseline controller (agents/controllers,
raw voltage interface); for each trained run given with --runs: its best model
on the task and vehicle it was trained on. Episodes are seeded (episode i uses
seed + i), success is the task's definition in `multirotor_gym.training.evaluate`.
"""

from __future__ import annotations

import argparse
import sys
import time

from multirotor_gym import get_vehicle
from multirotor_gym.agents.controllers import ControllerPolicy
from multirotor_gym.envs import ENV_IDS
from multirotor_gym.training.evaluate import evaluate_policy_fn, format_table
from multirotor_gym.training.train import load_policy, policy_fn

LEGACY_OPTIONS = ("--episodes", "--vehicles", "--runs")


def main() -> None:
    if not any(arg.split("=")[0] in LEGACY_OPTIONS for arg in sys.argv[1:]):
        from multirotor_gym.benchmark import cli_main

        sys.exit(cli_main(sys.argv[1:]))
    legacy_table()


def legacy_table() -> None:
    parser = argparse.ArgumentParser(description="Success table of every task for controllers and trained runs.")
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=100_000)
    parser.add_argument("--vehicles", nargs="+", default=["quad_x", "hex"])
    parser.add_argument("--runs", nargs="*", default=[], help="training output folders to include")
    args = parser.parse_args()

    rows = []
    for env_id in ENV_IDS:
        for vehicle in args.vehicles:
            start = time.perf_counter()
            policy = ControllerPolicy(get_vehicle(vehicle))
            summary = evaluate_policy_fn(env_id, policy, args.episodes, args.seed, vehicle=vehicle)
            name = f"{env_id.split('/')[1]} {vehicle} cascaded"
            rows.append((name, summary))
            print(
                f"{name}: {100 * summary['success_rate']:.0f}% success ({time.perf_counter() - start:.0f} s)",
                flush=True,
            )
    for run in args.runs:
        model, normalize_obs, config = load_policy(run)
        summary = evaluate_policy_fn(
            config.env_id, policy_fn(model, normalize_obs), args.episodes, args.seed, **config.env_kwargs
        )
        vehicle = config.env_kwargs.get("vehicle", "quad_x")
        rows.append((f"{config.env_id.split('/')[1]} {vehicle} {config.algo}", summary))
    print(f"\n{args.episodes} seeded episodes per row (seeds {args.seed}..)")
    print(format_table(rows))


if __name__ == "__main__":
    main()
