"""Building blocks shared by the command lines of `multirotor_gym.cli` (``train``,
``evaluate``) and `multirotor_gym.distributed.cli` (``train --backend rllib``, ``tune``);
``benchmark`` and ``identify`` use its `Parser`.

* `Parser` and `Formatter`: argparse whose errors are one line (`UsageError`) and whose
  help shows the defaults;
* `run_command`: runs a command so that a user error is one line on stderr,
  ``multirotor-gym COMMAND: error: ...``, and exit status 2, with no traceback;
* `EXTRAS`, `missing_extra` and `require_extras`: a missing optional dependency named
  with the extra that installs it;
* `train_arguments`, `HP_HELP` and `DEFAULT_ENV`: the options of ``multirotor-gym train``,
  and `backend_of`: the ``--backend`` they name;
* `check_int`, `env_overrides` and `is_number`: checks and overrides from parsed options;
* `check_train_options` and `train_config`: the `TrainConfig` that ``train``'s options ask
  for, the same on both backends.

Nothing here imports an optional dependency.
"""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from multirotor_gym.training.config import ConfigError

#: The program name that starts every usage line and error message.
PROG = "multirotor-gym"
#: The env id ``train`` and ``tune`` use when ``--env`` is not given.
DEFAULT_ENV = "multirotor_gym/Hover-v0"

#: Optional top-level modules -> the extra of pyproject.toml that installs them.
EXTRAS = {
    "stable_baselines3": "train",
    "torch": "train",
    "tqdm": "train",
    "rich": "train",
    "tensorboard": "train",
    "matplotlib": "render",
    "moviepy": "video",
    "ray": "distributed",
}


class UsageError(Exception):
    """A command-line error found by argparse (an unknown option, a bad value):
    ``prog`` is the (sub)command whose parser found it."""

    def __init__(self, prog: str, message: str):
        super().__init__(message)
        self.prog = prog


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors are one line (`UsageError`) instead of usage
    plus a line and ``SystemExit``; ``--help`` and ``--version`` still exit 0."""

    def error(self, message: str):
        raise UsageError(self.prog, f"{message} (see {self.prog} --help)")


class Formatter(argparse.ArgumentDefaultsHelpFormatter):
    """Shows ``(default: X)`` after an option's help, except where there is none to
    show (None, False, an empty list) or the help text already says it."""

    def _get_help_string(self, action):
        text = action.help or ""
        default = action.default
        if default is None or default is False or default is argparse.SUPPRESS or default == [] or "default" in text:
            return text
        return super()._get_help_string(action)


def missing_extra(exc: ModuleNotFoundError, needed_by: str) -> str | None:
    """The one-line message for an optional module that is not installed, or None
    when ``exc`` is not about one of `EXTRAS`."""
    root = (exc.name or "").split(".")[0]
    extra = EXTRAS.get(root)
    if extra is None:
        return None
    return f"{needed_by} needs {root}, which is not installed: pip install '{PROG}[{extra}]'"


def require_extras(needed_by: str, *modules: str) -> None:
    """Import ``modules`` now, so that a missing extra is reported before any work
    (a `ConfigError` with `missing_extra`'s message)."""
    for name in modules:
        try:
            importlib.import_module(name)
        except ModuleNotFoundError as exc:
            message = missing_extra(exc, needed_by)
            if message is None:
                raise
            raise ConfigError(message) from None


def run_command(command: str, parse, body) -> int:
    """``body(parse())``; a user error (`UsageError`, `ConfigError`, FileNotFoundError,
    a missing extra) is one line on stderr, ``multirotor-gym COMMAND: error: ...``, and
    exit status 2."""
    prog = f"{PROG} {command}".strip()
    try:
        return body(parse())
    except UsageError as exc:
        prog, message = exc.prog, str(exc)
    except (ConfigError, FileNotFoundError) as exc:
        message = str(exc)
    except ModuleNotFoundError as exc:
        message = missing_extra(exc, prog)
        if message is None:
            raise
    print(f"{prog}: error: {' '.join(message.split())}", file=sys.stderr)
    return 2


def check_int(flag: str, value: int | None, low: int, high: int | None = None) -> None:
    """``value`` (None: not given) is >= ``low`` and, with ``high``, < ``high``; else a `ConfigError`."""
    if value is None or (value >= low and (high is None or value < high)):
        return
    if high is None:
        raise ConfigError(f"{flag} must be an integer >= {low}, got {value}")
    shown = "2**31" if high == 2**31 else str(high)
    raise ConfigError(f"{flag} must be an integer in [{low}, {shown}), got {value}")


def is_number(text: str) -> bool:
    """Whether ``text`` parses as a float (a wind given as a speed)."""
    try:
        float(text)
        return True
    except ValueError:
        return False


def env_overrides(args) -> list[tuple[str, object]]:
    """(key, value) overrides from --vehicle, --model and --wind (values taken as
    given, not parsed as TOML; a numeric --wind is a speed)."""
    out = []
    for key in ("vehicle", "model", "wind"):
        value = getattr(args, key, None)
        if value is not None:
            out.append((f"env_kwargs.{key}", float(value) if key == "wind" and is_number(value) else value))
    return out


def check_train_options(args: argparse.Namespace) -> None:
    """A `ConfigError` unless ``train``'s --then-evaluate, --n-envs, --total-steps and
    --seed (parsed into ``args``) are in range; imports nothing."""
    if args.then_evaluate < 0:
        raise ConfigError(f"--then-evaluate must be a number of episodes >= 0, got {args.then_evaluate}")
    check_int("--n-envs", args.n_envs, 1)
    check_int("--total-steps", args.total_steps, 1)
    check_int("--seed", args.seed, 0, 2**31)


def train_config(args: argparse.Namespace):
    """The `TrainConfig` that ``train``'s options (parsed into ``args``) ask for, with
    the overrides --hp, --vehicle, --model, --wind (`env_overrides`), --n-envs and
    --total-steps applied; a `ConfigError` for options that contradict each other or
    the run they name:

    * --resume: the run in --output, with its own config.toml (only --total-steps may
      be given, and with ``--backend rllib`` the Ray options);
    * --config: that run (config.toml or run folder) repeated with --seed and the
      overrides, into --output or a new folder next to its own (`new_run_folder`);
      --algo and --env, if given, must be its own;
    * otherwise: the recipe of --algo (default PPO) for --env into --output, by default
      ``runs/<task>_<algo>_<vehicle>`` (``..._<vehicle>_rllib`` with ``--backend
      rllib``), with ``_seed<N>`` for a seed other than 0.

    Loads the algorithm's module (Stable-Baselines3): call it once the extras are checked.
    """
    from multirotor_gym.training.config import (
        TrainConfig,
        algorithm_class,
        apply_overrides,
        load_hyperparams,
        parse_override,
    )
    from multirotor_gym.training.train import load_run_config, new_run_folder

    rllib = args.backend == "rllib"
    if args.resume and args.overwrite:
        raise ConfigError("--resume and --overwrite exclude each other: continue the run or start it over")
    overrides = [parse_override(text) for text in args.hp] + env_overrides(args)
    if args.n_envs is not None:
        overrides.append(("n_envs", args.n_envs))
    if args.total_steps is not None:
        overrides.append(("total_timesteps", args.total_steps))

    if args.resume:
        if not args.output:
            raise ConfigError("--resume needs --output RUN, the run folder to continue")
        given = [
            flag
            for flag, value in (
                ("--config", args.config),
                ("--algo", args.algo),
                ("--env", args.env),
                ("--seed", args.seed),
                ("--vehicle", args.vehicle),
                ("--model", args.model),
                ("--wind", args.wind),
                ("--n-envs", args.n_envs),
                ("--hp", args.hp or None),
            )
            if value is not None
        ]
        if given:
            also = ", and the Ray options" if rllib else ""
            raise ConfigError(
                f"--resume continues {args.output} with its own config.toml; {', '.join(given)} cannot "
                f"be given with it (only --total-steps, to train further{also})"
            )
        saved = load_run_config(args.output)
        return TrainConfig(
            algo=saved.algo,
            env_id=saved.env_id,
            seed=saved.seed,
            output=args.output,
            hyperparams=apply_overrides(saved.hyperparams, overrides),
        )
    if args.config:
        source = Path(args.config)
        base = TrainConfig.load(source / "config.toml" if source.is_dir() else source)
        if args.algo is not None and algorithm_class(args.algo).__name__ != base.algo:
            raise ConfigError(
                f"--algo {args.algo} differs from the algorithm of {args.config} ({base.algo}); "
                "leave --algo out to repeat the run, or train a new one without --config"
            )
        if args.env is not None and args.env != base.env_id:
            raise ConfigError(
                f"--env {args.env} differs from the env of {args.config} ({base.env_id}); "
                "leave --env out to repeat the run, or train a new one without --config"
            )
        return TrainConfig(
            algo=base.algo,
            env_id=base.env_id,
            seed=base.seed if args.seed is None else args.seed,
            output=args.output or new_run_folder(base.output),
            hyperparams=apply_overrides(base.hyperparams, overrides),
        )
    algo, env_id, seed = args.algo or "PPO", args.env or DEFAULT_ENV, args.seed or 0
    task = env_id.split("/")[-1].split("-v")[0].lower()
    vehicle = Path(args.vehicle).stem if args.vehicle else "quad_x"
    folder = f"runs/{task}_{algo.lower()}_{vehicle}" + ("_rllib" if rllib else "") + (f"_seed{seed}" if seed else "")
    return TrainConfig(
        algo=algo,
        env_id=env_id,
        seed=seed,
        output=args.output or folder,
        hyperparams=apply_overrides(load_hyperparams(algo, env_id), overrides),
    )


def backend_of(argv: list[str]) -> str:
    """The ``--backend`` value in ``argv`` (``train``'s options), "sb3" when absent."""
    for i, arg in enumerate(argv):
        if arg == "--":
            break
        if arg == "--backend" and i + 1 < len(argv):
            return argv[i + 1]
        if arg.startswith("--backend="):
            return arg.split("=", 1)[1]
    return "sb3"


HP_HELP = (
    "override a hyperparameter: KEY is a constructor argument of the algorithm, a training key or "
    'env_kwargs.<name>; VALUE is TOML (3e-4, true, [64, 64], {net_arch=[64, 64]}, "text"). A VALUE that is '
    "not TOML is a string only when it is one bare word (letters, digits and _ . + - / : ~, starting with a "
    "letter, _, ~, / or ./), e.g. MlpPolicy, lin_3e-4 or a file path; anything else that does not parse, and "
    "True/False/None, is an error. Repeatable, e.g. --hp learning_rate=1e-4"
)


def train_arguments(p: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """The options of ``multirotor-gym train`` on ``p`` (returned); ``train --backend
    rllib`` adds its Ray options to the same set."""
    p.add_argument(
        "--algo",
        help="PPO (default), SAC, TD3, A2C, DDPG or an sb3-contrib name; with --config it must "
        "be the config's algorithm",
    )
    p.add_argument("--env", help=f"registered env id (default {DEFAULT_ENV}); with --config it must be the config's")
    p.add_argument("--vehicle", help="preset name or TOML path (env_kwargs.vehicle)")
    p.add_argument("--model", help="model1 | model2 | model3 (env_kwargs.model)")
    p.add_argument("--wind", help="wind speed [m/s] or light | moderate | severe (env_kwargs.wind)")
    p.add_argument("--n-envs", type=int, help="number of envs in the native vector env (default: the recipe's n_envs)")
    p.add_argument("--seed", type=int, help="seed (default 0; with --config the config's seed)")
    p.add_argument("--total-steps", type=int, help="environment steps (default: the recipe's total_timesteps)")
    p.add_argument(
        "--output",
        help="output folder (default runs/<task>_<algo>_<vehicle>, with _seed<N> for a seed "
        "other than 0; with --config a new folder next to the config's: "
        "<its output>-repeat<k>)",
    )
    p.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE", help=HP_HELP)
    p.add_argument(
        "--config",
        help="repeat a run from its config.toml (or run folder): its algorithm, env, seed and "
        "hyperparameters, into a new folder; --seed, --hp, --vehicle, ... override it",
    )
    p.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --output from its latest saved model (model.zip or the last checkpoint) "
        "with its observation statistics and step count",
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="start over in a --output that holds a run: the old folder is moved aside whole first",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument(
        "--then-evaluate",
        type=int,
        default=0,
        metavar="EPISODES",
        help="after training, evaluate the best model on this many seeded episodes (0: none)",
    )
    p.add_argument(
        "--backend",
        choices=["sb3", "rllib"],
        default="sb3",
        help="sb3: Stable-Baselines3 in this process; rllib: Ray RLlib PPO, EnvRunners each holding one native "
        "vector env (the distributed extra; its Ray options: train --backend rllib --help)",
    )
    return p
