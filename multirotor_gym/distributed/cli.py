"""Command line of the distributed backend: ``multirotor-gym train --backend rllib ...`` and
``multirotor-gym tune ...`` (also ``python -m multirotor_gym.distributed train|tune ...``).

``train --backend rllib`` takes the options of ``multirotor-gym train`` (the same recipe,
overrides, run folders, ``--config``, ``--resume``, ``--overwrite`` and
``--then-evaluate``) plus how the run is spread (`multirotor_gym.distributed.options.RayOptions`).
User errors are one line, ``multirotor-gym COMMAND: error: ...``, and exit status 2, as
on the SB3 path; the options are checked before Ray starts. The parser, the error
handling, the ``train`` options and the configuration they ask for (`train_config`) are
`multirotor_gym.cli_common`'s, shared with `multirotor_gym.cli`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from multirotor_gym.cli_common import (
    DEFAULT_ENV,
    HP_HELP,
    PROG,
    Formatter,
    Parser,
    backend_of,
    check_int,
    check_train_options,
    env_overrides,
    run_command,
    train_arguments,
    train_config,
)
from multirotor_gym.distributed import require
from multirotor_gym.distributed.options import DEVICES
from multirotor_gym.training.config import ConfigError

RAY_FLAGS = ("runners", "envs_per_runner", "cpus_per_runner", "learners", "device", "num_cpus", "address")
TRAIN_DESCRIPTION = (
    "Train a PPO recipe (agents/hyperparams/ppo.toml) with Ray RLlib: each EnvRunner holds one native vector env "
    "(Gymnasium's vector entry point); the learner runs on CUDA when torch sees a GPU. Writes a run folder like "
    "the SB3 path's (config.toml, model/, best/, checkpoints/, evaluations.json, status.json). Needs the "
    "distributed extra."
)
TUNE_HELP = "Ray Tune sweep over a recipe's hyperparameters and env options (needs the distributed extra)"
TUNE_DESCRIPTION = (
    "Sweep a recipe (agents/hyperparams/<algo>.toml) with Ray Tune: each trial trains SB3 on one native vector env "
    "with sampled overrides (Optuna's TPE, ASHA early stopping) and reports the success metrics; writes "
    "results.csv, the best configuration as a recipe file (<algo>.toml) and best_config.toml."
)
SPACE_HELP = (
    "a swept key: KEY=DIST(ARGS), DIST loguniform(LOW, HIGH), uniform(LOW, HIGH), int(LOW, HIGH) or choice(V1, V2, "
    "...) with TOML values; KEY a hyperparameter, env_kwargs.<name> or policy_kwargs.<name>. Repeatable; default: "
)


def _ray_arguments(p: argparse.ArgumentParser, tune: bool = False) -> None:
    group = p.add_argument_group("Ray")
    if not tune:
        add = group.add_argument
        add("--runners", type=int, help="EnvRunner processes, each with one native vector env (default 1; 0: here)")
        add("--envs-per-runner", type=int, help="envs in each runner's vector env (default: recipe's n_envs / runners)")
        add("--cpus-per-runner", type=int, help="CPUs per runner, also its numba and torch threads (default 1)")
        add("--learners", type=int, help="learner processes (default 0: one learner in this process)")
        add("--device", choices=DEVICES, help="learners' device (default auto: CUDA where torch sees a GPU); envs: CPU")
    group.add_argument("--num-cpus", type=int, help="CPUs of the local Ray instance (default: every core)")
    group.add_argument("--address", help="join a running Ray cluster: auto (after ray start here) or HOST:PORT")


def train_parser() -> argparse.ArgumentParser:
    p = Parser(prog=f"{PROG} train --backend rllib", description=TRAIN_DESCRIPTION, formatter_class=Formatter)
    train_arguments(p)
    _ray_arguments(p)
    return p


def train_main(argv: list[str] | None = None) -> int:
    """``multirotor-gym train --backend rllib ...`` (``argv`` without the command)."""
    return run_command("train", lambda: train_parser().parse_args(sys.argv[1:] if argv is None else argv), _train)


def _ray_options(args, saved=None):
    from multirotor_gym.distributed.options import RayOptions

    given = {k: getattr(args, k, None) for k in RAY_FLAGS if getattr(args, k, None) is not None}
    base = {} if saved is None else saved.to_dict()
    if args.address is not None or args.num_cpus is not None:  # where Ray runs is this call's, not the run's
        base.pop("address", None)
        base.pop("num_cpus", None)
    try:
        return RayOptions(**{**base, **given})
    except ConfigError as exc:
        raise _as_flag(exc) from None


def _as_flag(exc: ConfigError) -> ConfigError:
    """``exc`` with the option name it starts with written as its command-line flag."""
    name, _, rest = str(exc).partition(" ")
    return ConfigError(f"--{name.replace('_', '-')} {rest}" if name.isidentifier() else str(exc))


def _train(args: argparse.Namespace) -> int:
    if args.backend != "rllib":
        raise ConfigError(f"--backend {args.backend}: this entry point trains with --backend rllib")
    check_train_options(args)
    if args.algo is not None and args.algo.upper() != "PPO":
        raise ConfigError(f"--algo {args.algo}: the rllib backend trains PPO recipes only")
    options = _ray_options(args)  # checks the Ray options before anything is imported
    require(f"{PROG} train --backend rllib", "ray", "ray.rllib", "ray.tune", "torch", "stable_baselines3")
    from multirotor_gym.distributed import runs

    config = train_config(args)
    if args.resume:  # the run's own Ray options, with the ones given now
        options = _ray_options(args, runs.load_options(args.output))
    out = runs.train(config, options, resume=args.resume, overwrite=args.overwrite)
    status = runs.read_status(out)
    if status["state"] == "interrupted":
        return 143 if status.get("signal") == "SIGTERM" else 130
    print(f"saved to {out}")
    if args.then_evaluate:
        from multirotor_gym.training.evaluate import format_table

        record = runs.evaluate_run(out, episodes=args.then_evaluate)
        print(format_table([(f"{config.env_id.split('/')[-1]} best ({record['steps']:,} steps)", record)]))
        print(f"written to {out / runs.EVALUATION}")
    return 0


# ---------------------------------------------------------------- tune


def tune_parser() -> argparse.ArgumentParser:
    from multirotor_gym.distributed.tune import DEFAULT_SPACE, METRICS, SEARCHES

    p = Parser(prog=f"{PROG} tune", description=TUNE_DESCRIPTION, formatter_class=Formatter)
    p.add_argument("--algo", default="PPO", help="the recipe's algorithm (an SB3 name)")
    p.add_argument("--env", default=DEFAULT_ENV, help="registered env id")
    p.add_argument("--vehicle", help="preset name or TOML path (env_kwargs.vehicle)")
    p.add_argument("--model", help="model1 | model2 | model3 (env_kwargs.model)")
    p.add_argument("--wind", help="wind speed [m/s] or light | moderate | severe (env_kwargs.wind)")
    p.add_argument("--n-envs", type=int, help="envs of each trial's native vector env (default: the recipe's)")
    p.add_argument("--seed", type=int, default=0, help="seed of every trial and of the sampler")
    p.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE", help=HP_HELP + " (fixed in every trial)")
    space_help = SPACE_HELP + " ".join(DEFAULT_SPACE)
    p.add_argument("--param", action="append", default=[], metavar="KEY=DIST(ARGS)", help=space_help)
    p.add_argument("--trials", type=int, default=8, help="trials (samples)")
    p.add_argument("--total-steps", type=int, help="steps per trial (default: the recipe's total_timesteps)")
    p.add_argument("--report-every", type=int, help="steps between evaluations (default: the recipe's eval_freq)")
    p.add_argument("--eval-episodes", type=int, help="seeded episodes per evaluation (default: the recipe's)")
    p.add_argument("--cpus-per-trial", type=int, default=1, help="CPUs per trial, also its numba and torch threads")
    p.add_argument("--gpus-per-trial", type=float, default=0.0, help="GPUs per trial (> 0: the trial trains on CUDA)")
    p.add_argument("--grace-steps", type=int, help="ASHA's first rung (default: two evaluations)")
    p.add_argument(
        "--search", choices=SEARCHES, default="auto", help="how trials are sampled (auto: optuna where installed)"
    )
    p.add_argument("--scheduler", choices=("asha", "none"), default="asha", help="early stopping of trailing trials")
    p.add_argument("--metric", choices=list(METRICS), default="success_rate", help="what the best trial is chosen by")
    p.add_argument("--output", help="sweep folder (default sweeps/<task>_<algo>_<vehicle>); must be absent or empty")
    p.add_argument("--overwrite", action="store_true", help="move a --output that holds files aside first")
    _ray_arguments(p, tune=True)
    return p


def tune_main(argv: list[str] | None = None) -> int:
    """``multirotor-gym tune ...`` (``argv`` without the command)."""
    return run_command("tune", lambda: tune_parser().parse_args(sys.argv[1:] if argv is None else argv), _tune)


def _tune(args: argparse.Namespace) -> int:
    check_int("--n-envs", args.n_envs, 1)
    check_int("--seed", args.seed, 0, 2**31)
    from multirotor_gym.distributed.options import ray_session
    from multirotor_gym.distributed.tune import (
        DEFAULT_SPACE,
        SweepOptions,
        check_space,
        format_rows,
        parse_space,
        sweep,
    )
    from multirotor_gym.training.config import (
        TrainConfig,
        algorithm_class,
        apply_overrides,
        load_hyperparams,
        parse_override,
    )
    from multirotor_gym.training.run_folder import move_aside, refuse_unless_free

    try:
        options = SweepOptions(
            trials=args.trials,
            total_steps=args.total_steps,
            report_every=args.report_every,
            eval_episodes=args.eval_episodes,
            cpus_per_trial=args.cpus_per_trial,
            gpus_per_trial=args.gpus_per_trial,
            grace_steps=args.grace_steps,
            search=args.search,
            scheduler=args.scheduler,
            metric=args.metric,
        )
    except ConfigError as exc:
        raise _as_flag(exc) from None
    ray_options = _ray_options(args)
    algo = algorithm_class(args.algo).__name__
    space = parse_space(args.param or list(DEFAULT_SPACE))
    overrides = [parse_override(text) for text in args.hp] + env_overrides(args)
    if args.n_envs is not None:
        overrides.append(("n_envs", args.n_envs))
    task = args.env.split("/")[-1].split("-v")[0].lower()
    vehicle = Path(args.vehicle).stem if args.vehicle else "quad_x"
    output = Path(args.output or f"sweeps/{task}_{algo.lower()}_{vehicle}")
    base = TrainConfig(
        algo=algo,
        env_id=args.env,
        seed=args.seed,
        output=f"runs/{task}_{algo.lower()}_{vehicle}",
        hyperparams=apply_overrides(load_hyperparams(algo, args.env), overrides),
    )
    check_space(base, space)
    refuse_unless_free(output, args.overwrite)
    require(f"{PROG} tune", "ray", "ray.tune", "torch", "stable_baselines3")  # everything else checked first
    with ray_session(ray_options) as ray:
        cpus = float(ray.cluster_resources().get("CPU", 0))
        if options.cpus_per_trial > cpus:
            raise ConfigError(f"--cpus-per-trial {options.cpus_per_trial} exceeds the Ray cluster's {cpus:g} CPUs")
        if args.overwrite:
            moved = move_aside(output)
            if moved is not None:
                print(f"moved the old sweep aside to {moved}")
        result = sweep(base, space, options, output)
    print(format_rows(result["rows"]))
    print(f"best configuration: {result['recipe']} (recipe table) and {output / 'best_config.toml'}")
    print(f"train it: {PROG} train --config {output / 'best_config.toml'}")
    return 0


def evaluate_parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="python -m multirotor_gym.distributed evaluate",
        description="Evaluate a checkpoint of an RLlib run folder on seeded episodes (no Ray cluster needed); "
        "writes RUN/evaluation.json.",
        formatter_class=Formatter,
    )
    p.add_argument("run", help="run folder written by train --backend rllib")
    p.add_argument("--episodes", type=int, default=100, help="seeded episodes")
    p.add_argument("--seed", type=int, default=100_000, help="first episode seed (episode i uses seed + i)")
    p.add_argument("--which", default="best", help="best, final or a checkpoint's step count")
    return p


def evaluate_main(argv: list[str] | None = None) -> int:
    """``python -m multirotor_gym.distributed evaluate RUN ...``: success metrics of an RLlib run."""
    return run_command(
        "evaluate", lambda: evaluate_parser().parse_args(sys.argv[1:] if argv is None else argv), _evaluate
    )


def _evaluate(args: argparse.Namespace) -> int:
    check_int("--episodes", args.episodes, 1)
    check_int("--seed", args.seed, 0, 2**31)
    require(f"{PROG} evaluate", "ray", "ray.rllib", "torch")
    from multirotor_gym.distributed import runs
    from multirotor_gym.training.evaluate import format_table

    record = runs.evaluate_run(args.run, episodes=args.episodes, seed=args.seed, which=args.which)
    print(format_table([(f"{args.which} ({record['steps']:,} steps)", record)]))
    print(f"written to {Path(args.run) / runs.EVALUATION}")
    return 0


def main(argv: list[str] | None = None) -> int:
    """``python -m multirotor_gym.distributed train|tune|evaluate ...``."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["train"]:
        rest = argv[1:]
        return train_main(rest if backend_of(rest) == "rllib" else ["--backend", "rllib", *rest])
    if argv[:1] == ["tune"]:
        return tune_main(argv[1:])
    if argv[:1] == ["evaluate"]:
        return evaluate_main(argv[1:])
    usage = "usage: python -m multirotor_gym.distributed train|tune|evaluate [OPTIONS] (see COMMAND --help)"
    print(usage, file=sys.stderr)
    return 2
