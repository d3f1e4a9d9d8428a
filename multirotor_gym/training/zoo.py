"""rl-zoo (``rl_zoo3``) support: the versioned recipes in rl-zoo's YAML format, and the
native vector env as an rl-zoo ``vec_env_wrapper``.

The TOML recipes (``agents/hyperparams/<algo>.toml``, read by
`multirotor_gym.training.config.load_hyperparams`) stay the one source of truth:
`zoo_hyperparams` converts one table into rl-zoo's hyperparameter dict and
`zoo_yaml_text` writes every table of a file as rl-zoo YAML. The shipped files
``agents/hyperparams/zoo/<algo>.yml`` are that text (``python -m
multirotor_gym.training.zoo`` rewrites them, ``--check`` compares)::

    python -m rl_zoo3.train --algo ppo --env multirotor_gym/Hover-v0 --gym-packages multirotor_gym \\
        --conf-file "$(python -m multirotor_gym.training.zoo --path ppo)" --seed 0 \\
        --eval-freq 1000000 --eval-episodes 64 --n-eval-envs 64 --save-freq 1000000

How a TOML key becomes rl-zoo's: ``total_timesteps`` is ``n_timesteps``; ``policy``
defaults to ``MlpPolicy``; ``policy_kwargs`` is the Python expression rl-zoo
evaluates (``dict(net_arch=[128, 128], log_std_init=-2.5)``, an ``activation_fn``
name becomes ``nn.<name>``); ``eval_freq``, ``eval_episodes`` and ``checkpoint_freq``
are options of ``rl_zoo3.train``, not YAML keys (`zoo_train_options`, also written as
a comment above each table); every other key (``n_envs``, ``normalize``,
``env_kwargs``, ``learning_rate`` and ``clip_range`` as a number or "lin_<x>", the
algorithm's arguments) is the same in both.

Each table also names `native_vec_env` as its ``vec_env_wrapper``, with the recipe's
``env_kwargs``. rl-zoo builds a ``DummyVecEnv`` of single envs; the wrapper replaces it
by the native vector env (`multirotor_gym.sb3.SB3VecEnv`) with as many envs, the
same id and the same seeds, for the training env and the evaluation env alike.
rl-zoo 2.9 gives the YAML ``env_kwargs`` to its training env only (its evaluation
env gets the command line's ``--env-kwargs`` or ``--eval-env-kwargs``, else nothing,
and then rejects the model's observations), so the wrapper builds every env with the
recipe's ``env_kwargs`` updated by the keyword arguments rl-zoo gave that env.
"""

from __future__ import annotations

import argparse
import keyword
import math
import sys
from pathlib import Path
from typing import Any

from multirotor_gym.training.config import (
    HYPERPARAMS_DIR,
    TRAINING_KEYS,
    ConfigError,
    TrainConfig,
    apply_overrides,
    atomic_write_text,
    load_hyperparams,
    tomllib,
)

#: Algorithms whose TOML recipes are shipped in rl-zoo's format too.
ZOO_ALGOS = ("ppo", "sac", "td3")
#: The shipped YAML files, package data next to the TOML recipes.
ZOO_DIR = HYPERPARAMS_DIR.joinpath("zoo")
#: ``vec_env_wrapper`` entry of every generated table: this module's `native_vec_env`.
NATIVE_WRAPPER = "multirotor_gym.training.zoo.native_vec_env"
#: TOML training keys that are options of ``rl_zoo3.train`` rather than YAML keys.
COMMAND_LINE_KEYS = ("eval_freq", "eval_episodes", "checkpoint_freq")
#: TOML training keys that rl-zoo reads under the same name (``total_timesteps`` is renamed).
SAME_NAME_KEYS = ("n_envs", "normalize", "env_kwargs")
#: The one evaluation env per episode, up to this many envs (as `multirotor_gym.training.train` does).
MAX_EVAL_ENVS = 64


def recipe_tables(algo: str) -> list[str]:
    """The env ids that ``agents/hyperparams/<algo>.toml`` has a table for, in file order."""
    path = HYPERPARAMS_DIR / f"{algo.lower()}.toml"
    if not path.is_file():
        raise ConfigError(f"algo {algo!r} has no recipe file; recipes exist for {list(ZOO_ALGOS)}")
    with path.open("rb") as fh:
        return list(tomllib.load(fh))


def python_literal(value: Any, name: str) -> str:
    """``value`` (a TOML value) as the Python expression rl-zoo evaluates; a table
    becomes ``dict(key=value, ...)`` and ``activation_fn`` a torch module, ``nn.<name>``."""
    if isinstance(value, dict):
        parts = []
        for key, item in value.items():
            if not (isinstance(key, str) and key.isidentifier() and not keyword.iskeyword(key)):
                raise ConfigError(f"{name}: key {key!r} is not a Python name, which rl-zoo's dict(...) needs")
            convert = _activation if key == "activation_fn" else python_literal
            parts.append(f"{key}={convert(item, f'{name}.{key}')}")
        return f"dict({', '.join(parts)})"
    if isinstance(value, list):
        return "[" + ", ".join(python_literal(v, f"{name}[{i}]") for i, v in enumerate(value)) + "]"
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{name} must be a finite number, got {value!r}")
    if isinstance(value, (bool, int, float, str)):
        return repr(value)
    raise ConfigError(f"{name}: {type(value).__name__} values cannot be written for rl-zoo, got {value!r}")


def _activation(value: Any, name: str) -> str:
    import torch.nn as nn

    if not (isinstance(value, str) and value.isidentifier() and isinstance(getattr(nn, value, None), type)):
        raise ConfigError(f"{name} must be the name of a torch.nn module such as 'ReLU' or 'Tanh', got {value!r}")
    return f"nn.{value}"


def zoo_hyperparams(algo: str, env_id: str, hyperparams: dict[str, Any] | None = None) -> dict[str, Any]:
    """rl-zoo's hyperparameters for ``env_id``: the table of ``agents/hyperparams/<algo>.toml``
    (or ``hyperparams``), checked as `TrainConfig` checks it, converted as the module
    docstring says, with `native_vec_env` as ``vec_env_wrapper``."""
    hp = load_hyperparams(algo, env_id) if hyperparams is None else dict(hyperparams)
    if not hp:
        raise ConfigError(f"no {algo.lower()} recipe for {env_id!r}; {algo.lower()}.toml has {recipe_tables(algo)}")
    config = TrainConfig(algo=algo, env_id=env_id, hyperparams=hp)  # one-line ConfigError on a bad table
    # rl-zoo hands every key it does not know to the algorithm: a training key must be mapped.
    unmapped = sorted(set(hp) & set(TRAINING_KEYS) - {"total_timesteps", "policy", *SAME_NAME_KEYS, *COMMAND_LINE_KEYS})
    if unmapped:
        raise ConfigError(f"training key(s) {unmapped} of {algo.lower()}.toml [{env_id!r}] have no rl-zoo equivalent")
    # Where a table leaves these out, multirotor_gym.training.train's defaults, not rl-zoo's
    # (1 env, no normalisation, n_timesteps required), so that both train the same.
    out: dict[str, Any] = {
        "n_timesteps": config.total_timesteps,
        "policy": hp.get("policy", "MlpPolicy"),
        "n_envs": config.n_envs,
        "normalize": hp.get("normalize", True),
    }
    for key, value in hp.items():
        if key in ("total_timesteps", "policy", "n_envs", "normalize", *COMMAND_LINE_KEYS):
            continue
        if key == "policy_kwargs":
            out[key] = python_literal(value, key)
        elif key == "env_kwargs":
            out[key] = dict(value)
        else:
            out[key] = value
    out["vec_env_wrapper"] = [{NATIVE_WRAPPER: {"env_kwargs": dict(hp.get("env_kwargs", {}))}}]
    return out


def zoo_train_options(hyperparams: dict[str, Any]) -> list[str]:
    """The ``rl_zoo3.train`` options for a TOML table's evaluation and checkpoint keys
    (those it sets): ``--eval-freq``, ``--eval-episodes`` with one evaluation env per
    episode (``--n-eval-envs``, at most `MAX_EVAL_ENVS`) and ``--save-freq``."""
    options = []
    if "eval_freq" in hyperparams:
        options += ["--eval-freq", str(hyperparams["eval_freq"])]
    if "eval_episodes" in hyperparams:
        episodes = hyperparams["eval_episodes"]
        options += ["--eval-episodes", str(episodes), "--n-eval-envs", str(min(MAX_EVAL_ENVS, episodes))]
    if "checkpoint_freq" in hyperparams:
        options += ["--save-freq", str(hyperparams["checkpoint_freq"])]
    return options


def zoo_yaml_text(algo: str, tables: dict[str, dict[str, Any]] | None = None) -> str:
    """The rl-zoo YAML file for ``algo``: every table of its TOML recipes (or ``tables``,
    env id -> TOML table), each under a comment with its `zoo_train_options`."""
    try:
        import yaml
    except ImportError:  # pragma: no cover - depends on the optional extra
        raise ImportError("the rl-zoo recipes are YAML: pip install 'multirotor-gym[zoo]' (or PyYAML)") from None

    algo = algo.lower()
    if tables is None:
        tables = {env_id: load_hyperparams(algo, env_id) for env_id in recipe_tables(algo)}
    lines = [
        f"# rl-zoo hyperparameters, generated from agents/hyperparams/{algo}.toml by multirotor_gym.training.zoo:",
        "# do not edit; edit the TOML and run `python -m multirotor_gym.training.zoo`. Use with",
        f"# python -m rl_zoo3.train --algo {algo} --env ID --gym-packages multirotor_gym --conf-file THIS_FILE",
        "# and the options above the table (docs/rl-zoo.md).",
    ]
    for env_id, hp in tables.items():
        options = zoo_train_options(hp)
        # No anchors/aliases: the train and eval env_kwargs share one dict, and a reader
        # of the file should see both written out.
        dumper = type("NoAliasDumper", (yaml.SafeDumper,), {"ignore_aliases": lambda self, data: True})
        text = yaml.dump({env_id: zoo_hyperparams(algo, env_id, hp)}, Dumper=dumper, sort_keys=False, width=120)
        lines += ["", f"# {env_id}: " + (" ".join(options) if options else "no evaluation or checkpoint options")]
        lines += text.rstrip("\n").splitlines()
    return "\n".join(lines) + "\n"


def recipe_path(algo: str) -> Path:
    """The shipped ``agents/hyperparams/zoo/<algo>.yml`` as a file path (for ``--conf-file``)."""
    if algo.lower() not in ZOO_ALGOS:
        raise ConfigError(f"algo must be one of {list(ZOO_ALGOS)}, got {algo!r}")
    path = Path(str(ZOO_DIR.joinpath(f"{algo.lower()}.yml")))
    if not path.is_file():
        raise ConfigError(f"{path}: missing; the rl-zoo recipes are not installed as files")
    return path


# ---------------------------------------------------------------- the native vector env for rl-zoo


def _same(a: Any, b: Any) -> bool:
    try:
        return bool(a == b)
    except (TypeError, ValueError):  # e.g. arrays, whose == is elementwise
        return a is b


def native_vec_env(venv, env_kwargs: dict[str, Any] | None = None):
    """rl-zoo ``vec_env_wrapper``: the native vector env in place of ``venv``, the vector of
    single envs that rl-zoo built (closed here).

    It has ``venv.num_envs`` envs of the same id, seeded as rl-zoo seeded them, made with
    ``env_kwargs`` (the recipe's) updated by every keyword argument that rl-zoo gave
    ``venv``'s envs with a value other than the registered default, and the time limit of
    those options; it is monitored (``VecMonitor``, into ``native.monitor.csv`` beside
    rl-zoo's monitor files when it keeps them). It must come first among the
    ``vec_env_wrapper`` entries and the envs must not carry an ``env_wrapper``:
    both would be lost."""
    import gymnasium as gym
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import VecEnv, VecEnvWrapper, VecMonitor

    from multirotor_gym.envs import ENV_IDS
    from multirotor_gym.envs.options import episode_steps
    from multirotor_gym.sb3 import SB3VecEnv

    if not isinstance(venv, VecEnv) or isinstance(venv, VecEnvWrapper):
        raise ConfigError(
            f"vec_env_wrapper {NATIVE_WRAPPER} must come first, on rl-zoo's vector of single envs, "
            f"got {type(venv).__name__}"
        )
    if env_kwargs is not None and not isinstance(env_kwargs, dict):
        raise ConfigError(f"vec_env_wrapper {NATIVE_WRAPPER}: env_kwargs must be a mapping, got {env_kwargs!r}")
    spec = venv.get_attr("spec", indices=[0])[0]
    if spec is None or spec.id not in ENV_IDS:
        raise ConfigError(
            f"vec_env_wrapper {NATIVE_WRAPPER} builds multirotor_gym ids {list(ENV_IDS)}, "
            f"got {getattr(spec, 'id', None)!r}"
        )
    wrappers = [w.name for w in spec.additional_wrappers if w.name != "Monitor"]
    if wrappers:
        raise ConfigError(
            f"vec_env_wrapper {NATIVE_WRAPPER} replaces rl-zoo's single envs, so their env_wrapper {wrappers} "
            "would be lost: drop env_wrapper or the native vector env"
        )
    registered = gym.spec(spec.id).kwargs
    given = {k: v for k, v in spec.kwargs.items() if k not in registered or not _same(v, registered[k])}
    kwargs = {**(env_kwargs or {}), **given}
    if kwargs.get("render_mode") == "human":  # what rl_zoo3.enjoy asks for unless --no-render
        raise ConfigError(
            f"vec_env_wrapper {NATIVE_WRAPPER}: the native vector env draws frames (render_mode 'rgb_array'), "
            "not a window: run rl_zoo3.enjoy with --no-render"
        )
    seeds = getattr(venv, "_seeds", None)  # set by make_vec_env's venv.seed(seed); VecEnv has no public getter
    seed = seeds[0] if seeds and isinstance(seeds[0], int) else None
    # rl-zoo's training env logs episodes into per-env monitor files; the native env logs into one beside them.
    writer = venv.get_attr("results_writer", indices=[0])[0] if venv.env_is_wrapped(Monitor, indices=[0])[0] else None
    folder = Path(writer.file_handler.name).parent if writer is not None else None
    n = venv.num_envs
    venv.close()
    try:
        native = SB3VecEnv(spec.id, num_envs=n, seed=seed, max_episode_steps=episode_steps(spec.id, **kwargs), **kwargs)
    except (TypeError, ValueError, OSError) as exc:
        why = " ".join(str(exc).split())
        raise ConfigError(f"vec_env_wrapper {NATIVE_WRAPPER}: invalid env_kwargs for {spec.id}: {why}") from exc
    print(f"multirotor_gym native vector env: {n} x {spec.id}, seed {seed}, env_kwargs {kwargs}", flush=True)
    return VecMonitor(native, filename=None if folder is None else str(folder / "native"))


# ---------------------------------------------------------------- command line


def main(argv: list[str] | None = None) -> int:
    """``python -m multirotor_gym.training.zoo``: write (or ``--check``) the shipped YAML
    files, print one's ``--path``, or write one algorithm's recipes with ``--hp``
    overrides to ``--output``."""
    parser = argparse.ArgumentParser(prog="python -m multirotor_gym.training.zoo", description=main.__doc__)
    parser.add_argument("--algo", action="append", choices=ZOO_ALGOS, help="algorithm (repeatable; default: all)")
    parser.add_argument("--check", action="store_true", help="exit 1 if a shipped file differs from its TOML")
    parser.add_argument("--path", choices=ZOO_ALGOS, help="print the shipped YAML file of this algorithm")
    parser.add_argument("--hp", action="append", default=[], metavar="KEY=VALUE", help="override (as train --hp)")
    parser.add_argument("--env", help="with --hp: only this env id's table")
    parser.add_argument("-o", "--output", help="file to write (one --algo) instead of the shipped files")
    args = parser.parse_args(argv)
    try:
        if args.path:
            print(recipe_path(args.path))
            return 0
        algos = args.algo or list(ZOO_ALGOS)
        if (args.hp or args.env or args.output) and (len(algos) != 1 or not args.output):
            raise ConfigError("--hp, --env and --output need one --algo and an --output file")
        if args.output:
            ids = [args.env] if args.env else recipe_tables(algos[0])
            tables = {env_id: apply_overrides(load_hyperparams(algos[0], env_id), args.hp) for env_id in ids}
            atomic_write_text(args.output, zoo_yaml_text(algos[0], tables))
            print(f"wrote {args.output}")
            return 0
        stale = []
        for algo in algos:
            path = Path(str(ZOO_DIR.joinpath(f"{algo}.yml")))
            text = zoo_yaml_text(algo)
            if args.check:
                if not path.is_file() or path.read_text() != text:
                    stale.append(str(path))
            elif not path.is_file() or path.read_text() != text:
                atomic_write_text(path, text)
                print(f"wrote {path}")
        if stale:
            print(
                f"out of date with the TOML recipes: {', '.join(stale)}; run python -m multirotor_gym.training.zoo",
                file=sys.stderr,
            )
            return 1
        return 0
    except ConfigError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
