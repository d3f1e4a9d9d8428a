"""Command line: ``multirotor-gym [--version | --list-envs] COMMAND ...`` with the
commands ``train`` and ``evaluate`` (also scripts/train.py, scripts/evaluate.py) and
``benchmark`` and ``identify`` (`multirotor_gym.benchmark.cli_main`,
`multirotor_gym.identification.cli_main`, each with its own options);
``multirotor-gym --help`` and ``multirotor-gym COMMAND --help`` list the options
with their defaults.

A user error (a bad option or value, a malformed file or run folder, a missing
optional dependency) is one line on stderr, ``multirotor-gym COMMAND: error: ...``,
and exit status 2, with no traceback; every option is checked before anything is
created or loaded. A missing optional dependency names the extra that installs it
(`multirotor_gym.cli_common.EXTRAS`), e.g. ``pip install 'multirotor-gym[train]'``.
The parser, the error handling, the ``train`` options and the configuration they ask for
(`multirotor_gym.cli_common.train_config`), shared with `multirotor_gym.distributed.cli`,
are in `multirotor_gym.cli_common`.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from multirotor_gym.cli_common import (
    PROG,
    Formatter,
    Parser,
    UsageError,
    backend_of,
    check_int,
    check_train_options,
    is_number,
    require_extras,
    run_command,
    train_arguments,
    train_config,
)
from multirotor_gym.training.config import ConfigError

TRAIN_HELP = "train a Stable-Baselines3 agent on a multirotor_gym task (needs the train extra)"
TRAIN_DESCRIPTION = (
    "Train a Stable-Baselines3 agent on a multirotor_gym task with the versioned recipe "
    "(agents/hyperparams/<algo>.toml) for its env id, and --hp overrides; writes a run folder."
)
TRAIN_EPILOG = (
    "Run folders: --output must be absent or empty unless --resume (continue it from its latest saved "
    "model with its statistics and step count; only --total-steps may change) or --overwrite (the old "
    "folder is moved aside to <folder>.old-<date>-<time>). Ctrl-C or SIGTERM stops training, saves the "
    "model, statistics and status.json and prints the --resume command. User errors print one line and "
    "exit with 2; an interrupted run exits with 130 (SIGINT) or 143 (SIGTERM)."
)


def _train_parser() -> argparse.ArgumentParser:
    return train_arguments(
        Parser(prog=f"{PROG} train", description=TRAIN_DESCRIPTION, epilog=TRAIN_EPILOG, formatter_class=Formatter)
    )


def train_main(argv: list[str] | None = None) -> int:
    """``multirotor-gym train`` (``argv`` without the command; None: sys.argv[1:])."""
    if backend_of(sys.argv[1:] if argv is None else argv) == "rllib":
        from multirotor_gym.distributed.cli import train_main as train_rllib

        return train_rllib(argv)
    return run_command("train", lambda: _train_parser().parse_args(argv), _train)


def _train(args: argparse.Namespace) -> int:
    check_train_options(args)
    require_extras(f"{PROG} train", "stable_baselines3", "torch")
    from multirotor_gym.training.train import read_status, train

    config = train_config(args)
    try:
        out = train(config, progress_bar=not args.no_progress, resume=args.resume, overwrite=args.overwrite)
    except KeyboardInterrupt:  # before training started, or a second Ctrl-C while stopping
        from multirotor_gym.training.run_folder import STATUS_FILE
        from multirotor_gym.training.train import resume_command

        started = Path(config.output, STATUS_FILE).is_file()
        print(
            "multirotor-gym train: aborted"
            + (
                f" without saving; {config.output} keeps its checkpoints (resume with: {resume_command(config.output)})"
                if started
                else ""
            ),
            file=sys.stderr,
        )
        return 130
    status = read_status(out)
    if status["state"] == "interrupted":
        return 143 if status.get("signal") == "SIGTERM" else 130
    print(f"saved to {out}")
    if args.then_evaluate:
        return evaluate_main([str(out), "--episodes", str(args.then_evaluate)])
    return 0


EVALUATE_HELP = "evaluate a trained run on seeded episodes (needs the train extra)"
IDENTIFY_HELP = (
    "system identification (the paper's Sections IV-V): truth-model workflow or a flight log (see identify --help)"
)
BENCHMARK_HELP = "the controller benchmark: scenario suite, metrics, JSON results, report (see benchmark --help)"
EVALUATE_DESCRIPTION = (
    "Evaluate a run written by train on seeded episodes: success, crash, tracking error and energy, as trained "
    "and under other vehicles, winds and model variants (a vehicle the policy cannot fly is skipped with the "
    "reason); or every checkpoint (--checkpoints), or the robustness panel (--panel)."
)


def _evaluate_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``multirotor-gym evaluate`` on ``p``."""
    p.add_argument("run", help="run folder written by train")
    p.add_argument("--episodes", type=int, default=100, help="seeded episodes per setting")
    p.add_argument("--seed", type=int, default=100_000, help="first episode seed (episode i uses seed + i)")
    p.add_argument("--which", choices=["best", "final"], default="best", help="the best evaluated or the final model")
    p.add_argument("--vehicle", action="append", help="evaluate under other vehicles (repeatable)")
    p.add_argument("--wind", action="append", help="evaluate under wind (speed or severity; repeatable)")
    p.add_argument("--model", action="append", help="evaluate under other model variants (repeatable)")
    p.add_argument("--video", help="record one episode to this folder (needs the video extra)")
    p.add_argument("--plot", help="save a plot of one episode to this PNG file (needs the render extra)")
    p.add_argument(
        "--checkpoints",
        action="store_true",
        help="evaluate every checkpoint (as trained): success against training steps, steps to --target",
    )
    p.add_argument("--target", type=float, default=0.95, help="success rate that counts as solved (with --checkpoints)")
    p.add_argument("--curve", help="with --checkpoints: save success against steps to this PNG file")
    p.add_argument(
        "--panel",
        action="store_true",
        help="robustness panel: the run and the cascaded baseline over the fixed conditions of "
        "multirotor_gym.training.panel (randomization, noise, wind, models, vehicles, longer episodes)",
    )
    p.add_argument("--panel-json", metavar="PATH", help="with --panel: also write the rows as JSON to PATH")
    p.add_argument(
        "--panel-baseline",
        choices=["flown", "trained", "none"],
        default="flown",
        help="with --panel: build the baseline for each row's vehicle and model (flown, default), "
        "for the run's (trained), or leave it out (none)",
    )
    return p


def _evaluate_parser() -> argparse.ArgumentParser:
    return _evaluate_arguments(
        Parser(prog=f"{PROG} evaluate", description=EVALUATE_DESCRIPTION, formatter_class=Formatter)
    )


def evaluate_main(argv: list[str] | None = None) -> int:
    """``multirotor-gym evaluate`` (``argv`` without the command; None: sys.argv[1:])."""
    return run_command("evaluate", lambda: _evaluate_parser().parse_args(argv), _evaluate)


def _evaluate(args: argparse.Namespace) -> int:
    check_int("--episodes", args.episodes, 1)
    check_int("--seed", args.seed, 0, 2**31)
    if (Path(args.run) / "rllib.toml").is_file():  # a `train --backend rllib` run folder
        from multirotor_gym.distributed.cli import evaluate_main as evaluate_rllib

        defaults = _evaluate_parser().parse_args([args.run])
        extra = [
            k
            for k, v in vars(defaults).items()
            if k not in ("run", "episodes", "seed", "which") and getattr(args, k, v) != v
        ]
        if extra:
            raise ConfigError(f"an RLlib run is evaluated with --episodes, --seed and --which only, not {extra}")
        return evaluate_rllib(
            [args.run, "--episodes", str(args.episodes), "--seed", str(args.seed), "--which", args.which]
        )
    if not 0 < args.target <= 1:
        raise ConfigError(f"--target must be a success rate in (0, 1], got {args.target}")
    require_extras(f"{PROG} evaluate", "stable_baselines3", "torch")
    if args.video:
        require_extras("--video", "matplotlib", "moviepy")
    for flag in ("plot", "curve"):
        if getattr(args, flag):
            require_extras(f"--{flag}", "matplotlib")

    from multirotor_gym.training.evaluate import evaluate_policy_fn, format_table
    from multirotor_gym.training.panel import incompatibility
    from multirotor_gym.training.train import load_policy, policy_fn

    if args.checkpoints:
        return _evaluate_checkpoints(args)
    if args.panel or args.panel_json:
        return _evaluate_panel(args)

    model, normalize_obs, config = load_policy(args.run, args.which)

    act = policy_fn(model, normalize_obs)
    base = config.env_kwargs
    settings = [("as trained", dict(base))]
    skipped = []
    for v in args.vehicle or []:
        try:
            reason = incompatibility(base.get("vehicle", "quad_x"), v)
        except (ValueError, TypeError) as exc:  # an unknown preset or a bad vehicle file
            raise ConfigError(f"--vehicle {v}: {exc}") from None
        if reason:  # the policy's action i drives rotor i: another layout cannot be flown
            skipped.append(f"vehicle={v}: skipped: {reason}")
        else:
            settings.append((f"vehicle={v}", {**base, "vehicle": v}))
    for w in args.wind or []:
        settings.append((f"wind={w}", {**base, "wind": float(w) if is_number(w) else w}))
    for m in args.model or []:
        settings.append((f"model={m}", {**base, "model": m}))
    import gymnasium as gym

    for name, kwargs in settings[1:]:  # every setting builds before any evaluation runs
        try:
            gym.make(config.env_id, **kwargs).close()
        except (ValueError, TypeError) as exc:  # a bad --wind or --model value, as the env words it
            raise ConfigError(f"{name}: {exc}") from None
    rows = []
    for name, kwargs in settings:
        rows.append((name, evaluate_policy_fn(config.env_id, act, args.episodes, args.seed, **kwargs)))
    print(f"{config.algo} on {config.env_id}, {args.episodes} seeded episodes (seeds {args.seed}..)")
    print(format_table(rows))
    for line in skipped:
        print(line)
    if args.plot or args.video:
        _record(config, model, normalize_obs, args)
    return 0


def _evaluate_panel(args) -> int:
    """``evaluate RUN --panel``: `multirotor_gym.training.panel` on the run, one table."""
    from pathlib import Path

    from multirotor_gym.training.panel import evaluate_run_panel, format_panel, nominal_kwargs, panel_json

    baseline = None if args.panel_baseline == "none" else args.panel_baseline
    print(
        f"robustness panel of {args.run} ({args.which} model), {args.episodes} seeded episodes per row "
        f"(seeds {args.seed}..)",
        flush=True,
    )
    config, rows = evaluate_run_panel(
        args.run,
        args.which,
        episodes=args.episodes,
        seed=args.seed,
        baseline=baseline,
        progress=lambda line: print(line, flush=True),
    )
    print(
        f"\n{config.algo} on {config.env_id}; nominal env_kwargs (the run's without randomize, obs_noise, "
        f"wind): {nominal_kwargs(config.env_kwargs)}; {args.episodes} seeded episodes per row (seeds {args.seed}..)"
    )
    print(format_panel(rows))
    if args.panel_json:
        path = Path(args.panel_json)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(
            panel_json(
                rows,
                run=str(args.run),
                which=args.which,
                algo=config.algo,
                env_id=config.env_id,
                trained_env_kwargs=config.env_kwargs,
                episodes=args.episodes,
                seed=args.seed,
                baseline=baseline,
            )
        )
        print(f"rows written to {path}")
    return 1 if any(r.status == "failed" for r in rows) else 0


def _evaluate_checkpoints(args) -> int:
    """Success of every checkpoint of a run and the first that reaches ``args.target``."""
    from multirotor_gym.training.evaluate import evaluate_policy_fn, format_table
    from multirotor_gym.training.train import checkpoints, load_policy, load_run_config, policy_fn, read_train_time

    load_run_config(args.run)  # a clear error for a folder that is not a run
    timing = read_train_time(args.run)  # (seconds, steps) or None
    found = checkpoints(args.run)
    if not found:
        print(f"no checkpoints in {args.run}/checkpoints")
        return 1
    rows, curve = [], []
    for steps, _, _ in found:
        model, normalize_obs, config = load_policy(args.run, steps)
        summary = evaluate_policy_fn(
            config.env_id, policy_fn(model, normalize_obs), args.episodes, args.seed, **config.env_kwargs
        )
        rows.append((f"{steps:,} steps", summary))
        curve.append((steps, summary["success_rate"]))
        print(f"{steps:>12,} steps: {100 * summary['success_rate']:5.1f}% success", flush=True)
    print(f"{config.algo} on {config.env_id}, checkpoints, {args.episodes} seeded episodes each (seeds {args.seed}..)")
    print(format_table(rows))
    solved = next((steps for steps, rate in curve if rate >= args.target), None)
    if solved is None:
        print(f"steps to {100 * args.target:.0f} % success: not reached")
    else:
        text = f"steps to {100 * args.target:.0f} % success: {solved:,}"
        if timing is not None and timing[1] > 0:
            seconds, total = timing
            text += f" (about {seconds * solved / total:.0f} s of this run's training)"
        print(text)
    if args.curve:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        fig, ax = plt.subplots(figsize=(6, 3.5))
        ax.plot([c[0] / 1e6 for c in curve], [100 * c[1] for c in curve], "o-")
        ax.axhline(100 * args.target, color="grey", ls="--", lw=1)
        ax.set(
            xlabel="training steps [millions]",
            ylabel="success [%]",
            ylim=(-2, 102),
            title=f"{config.algo} {config.env_id.split('/')[-1]} {config.env_kwargs.get('vehicle', 'quad_x')}",
        )
        ax.grid(alpha=0.3)
        fig.tight_layout()
        fig.savefig(args.curve, dpi=120)
        print(f"curve saved to {args.curve}")
    return 0


def _record(config, model, normalize_obs, args) -> None:
    import gymnasium as gym
    import numpy as np

    from multirotor_gym.envs.options import episode_steps

    env = gym.make(
        config.env_id,
        render_mode="rgb_array" if args.video else None,
        max_episode_steps=episode_steps(config.env_id, **config.env_kwargs),
        **config.env_kwargs,
    )
    if args.video:
        from multirotor_gym.rendering import FrameSkipRecordVideo

        # Real time at 25 frames/s: every 4th control step at 100 Hz.
        env = FrameSkipRecordVideo(env, args.video, fps=25.0, episode_trigger=lambda i: i == 0, disable_logger=True)
    obs, _ = env.reset(seed=args.seed)
    times, states, actions, rewards, targets = [], [], [], [], []
    done = False
    while not done:
        action, _ = model.predict(normalize_obs(obs[None]), deterministic=True)
        obs, reward, term, trunc, info = env.step(action[0])
        u = env.unwrapped
        times.append(info["time"])
        states.append(u.state)
        actions.append(action[0])
        rewards.append(reward)
        targets.append(u.batch.task.target[0].copy())
        done = term or trunc
    env.close()
    if args.plot:
        from multirotor_gym.rendering import plot_episode

        plot_episode(
            np.array(times),
            np.array(states),
            np.array(actions),
            np.array(rewards),
            spec=env.unwrapped.vehicle,
            targets=np.array(targets),
            path=args.plot,
        )
        print(f"plot saved to {args.plot}")


def env_descriptions() -> dict[str, str]:
    """Registered multirotor_gym id -> the one-line summary of its env class."""
    import gymnasium as gym
    from gymnasium.envs.registration import load_env_creator

    from multirotor_gym.envs import ENV_IDS

    out = {}
    for env_id in ENV_IDS:
        doc = (load_env_creator(gym.spec(env_id).entry_point).__doc__ or "").strip()
        first = doc.splitlines()[0] if doc else ""
        out[env_id] = first.split(": ", 1)[1] if first.startswith(env_id.split("/")[-1] + ": ") else first
    return out


def _list_envs() -> int:
    rows = env_descriptions()
    width = max(map(len, rows))
    for env_id, text in rows.items():
        print(f"{env_id:<{width}}  {text}")
    return 0


def _main_parser() -> argparse.ArgumentParser:
    from multirotor_gym import __version__

    p = Parser(
        prog=PROG,
        description="Gymnasium environments for multirotor flight (blade-element/momentum rotors, DC motors): "
        "list them, train agents on them and evaluate the runs.",
        epilog=f"{PROG} COMMAND --help lists a command's options with their defaults. User errors print one "
        "line and exit with 2.",
        formatter_class=Formatter,
    )
    p.add_argument("--version", action="version", version=f"%(prog)s {__version__}")
    p.add_argument("--list-envs", action="store_true", help="list the registered env ids, one line each, and exit")
    commands = p.add_subparsers(dest="command", metavar="COMMAND", title="commands")
    train_arguments(
        commands.add_parser(
            "train",
            help=TRAIN_HELP,
            description=TRAIN_DESCRIPTION,
            epilog=TRAIN_EPILOG,
            formatter_class=Formatter,
        )
    )
    _evaluate_arguments(
        commands.add_parser("evaluate", help=EVALUATE_HELP, description=EVALUATE_DESCRIPTION, formatter_class=Formatter)
    )
    # Listed here for --help only: main() hands `benchmark ...` to its own parser (multirotor_gym.benchmark).
    commands.add_parser("benchmark", help=BENCHMARK_HELP, add_help=False)
    commands.add_parser("identify", help=IDENTIFY_HELP, add_help=False)
    commands.add_parser("tune", help="Ray Tune sweep of a recipe (distributed extra; see tune --help)", add_help=False)
    return p


def _dispatch(args: argparse.Namespace) -> int:
    if args.list_envs:
        if args.command is not None:
            raise UsageError(PROG, f"--list-envs takes no command, got {args.command} (see {PROG} --help)")
        return _list_envs()
    if args.command is None:
        raise UsageError(PROG, f"a command is needed: train, evaluate, benchmark or identify (see {PROG} --help)")
    return {"train": _train, "evaluate": _evaluate}[args.command](args)


def _benchmark(argv: list[str]) -> int:
    from multirotor_gym.benchmark import cli_main

    return cli_main(argv)


def _identify(argv: list[str]) -> int:
    from multirotor_gym.identification import cli_main

    return cli_main(argv)


def main(argv: list[str] | None = None) -> int:
    """``multirotor-gym`` (``argv`` without the program name; None: sys.argv[1:])."""
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv[:1] == ["benchmark"]:  # its options, help and errors are its own (multirotor_gym.benchmark.cli)
        return run_command("benchmark", lambda: argv[1:], _benchmark)
    if argv[:1] == ["identify"]:  # likewise (multirotor_gym.identification)
        return run_command("identify", lambda: argv[1:], _identify)
    if argv[:1] == ["tune"]:
        from multirotor_gym.distributed.cli import tune_main  # Ray's options, help and errors are its own

        return tune_main(argv[1:])
    if argv[:1] == ["train"] and backend_of(argv[1:]) == "rllib":
        return train_main(argv[1:])
    command = argv[0] if argv and argv[0] in ("train", "evaluate") else ""

    def parse() -> argparse.Namespace:
        args, unknown = _main_parser().parse_known_args(argv)
        if unknown:  # named after the command they were given to, as the command's own parser would
            prog = f"{PROG} {args.command}" if args.command else PROG
            raise UsageError(prog, f"unrecognized arguments: {' '.join(unknown)} (see {prog} --help)")
        return args

    return run_command(command, parse, _dispatch)


if __name__ == "__main__":
    sys.exit(main())
