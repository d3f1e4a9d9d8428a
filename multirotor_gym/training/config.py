"""Training configuration: versioned hyperparameter files plus command-line overrides.

Hyperparameters live in ``agents/hyperparams/<algo>.toml``, one table per env id
(in the style of rl-zoo's files), installed as package data and read with
`importlib.resources` (`HYPERPARAMS_DIR`), for example::

    ["multirotor_gym/Hover-v0"]
    n_envs = 128
    total_timesteps = 5_000_000
    normalize = true
    learning_rate = 3e-4
    policy_kwargs = { net_arch = [64, 64] }

Keys are the algorithm's constructor arguments plus the training keys of
`TRAINING_KEYS`. `TrainConfig` is the exact, complete record of a run: it is
written next to the model as ``config.toml`` and `TrainConfig.load` reads it back,
so `multirotor-gym train --config run/config.toml` repeats a run.

Errors a user can make (a bad value, an unknown key, a malformed file or run
folder) raise `ConfigError`, a `ValueError` whose message is one line naming the
key or file and what is wrong; the command line prints it and exits with 2.
Files are written atomically (`atomic_path`: a temporary file in the same folder,
then `os.replace`), so an interrupted write leaves the old file or the new one.
"""

from __future__ import annotations

import contextlib
import copy
import dataclasses
import importlib
import inspect
import math
import os
import re
import sys
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    from importlib.resources.abc import Traversable

    import tomllib
else:  # pragma: no cover
    from importlib.abc import Traversable

    import tomli as tomllib

#: The versioned recipes, package data of the ``agents`` package (a folder of the source
#: tree or of an installed wheel; a `Traversable`, which `load_hyperparams` reads).
HYPERPARAMS_DIR: Traversable = resources.files("multirotor_gym.agents").joinpath("hyperparams")

#: Keys of a hyperparameter table that configure training rather than the algorithm.
TRAINING_KEYS = {
    "n_envs": "number of environments in the native vector env",
    "total_timesteps": "environment steps to train for",
    "normalize": "wrap in VecNormalize (observation and reward normalisation)",
    "policy": "policy class name, e.g. MlpPolicy",
    "env_kwargs": "keyword arguments of the environment (vehicle, model, wind, ...)",
    "eval_freq": "environment steps between evaluations",
    "eval_episodes": "episodes per evaluation",
    "checkpoint_freq": "environment steps between checkpoints",
}
ALGORITHMS = ("PPO", "SAC", "TD3", "A2C", "DDPG")  # SB3; sb3-contrib names are looked up on demand


class ConfigError(ValueError):
    """A user error: a bad option, hyperparameter, configuration file or run folder.
    The message is one line that names the key or file and what is wrong."""


@contextlib.contextmanager
def atomic_path(path: str | Path):
    """Write ``path`` atomically: yields a temporary path in the same folder (its
    name ends in ``.tmp``, so savers that add a suffix to a bare name leave it
    alone); once the block has written it, it is flushed to disk and renamed over
    ``path`` (`os.replace`). On an exception the temporary file is removed and
    ``path`` is untouched."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        yield tmp
        with open(tmp, "rb") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """``Path(path).write_text(text)``, atomically (see `atomic_path`)."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def algorithm_class(name: str):
    """The SB3 (or sb3-contrib) class called ``name`` (case-insensitive)."""
    import stable_baselines3

    if not isinstance(name, str):
        raise ConfigError(f"algo must be a name such as 'PPO', got {name!r}")
    upper = name.upper()
    for module in (stable_baselines3, "sb3_contrib"):
        if isinstance(module, str):
            try:
                module = importlib.import_module(module)
            except ImportError:
                continue
        for attr in dir(module):
            if attr.upper() == upper and inspect.isclass(getattr(module, attr)):
                return getattr(module, attr)
    raise ConfigError(f"unknown algorithm {name!r}; SB3 offers {list(ALGORITHMS)} (sb3-contrib adds more if installed)")


def algorithm_parameters(algo: str) -> set[str]:
    cls = algorithm_class(algo)
    return {p for p in inspect.signature(cls.__init__).parameters if p not in ("self", "env", "_init_setup_model")}


#: A value that is not TOML is read as a string only when it is one bare word:
#: letters, digits and ``_ . + - / : ~``, starting with a letter, ``_``, ``~``,
#: ``/``, ``./`` or ``../`` (``MlpPolicy``, ``lin_3e-4``, ``vehicles/mine.toml``).
BARE_WORD = re.compile(r"(?:[A-Za-z_~/]|\.\.?/)[A-Za-z0-9_.+\-/:~]*\Z")
_NOT_TOML = {"True": "true", "False": "false", "None": None, "null": None}  # "none" stays a word (wind="none")


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` with a TOML value (``lr=3e-4``, ``policy_kwargs={net_arch=[64,64]}``,
    ``policy="MlpPolicy"``). A value that is not valid TOML is a string only when it
    is a bare word (`BARE_WORD`: ``policy=MlpPolicy``, ``learning_rate=lin_3e-4``);
    anything else that does not parse (``{net_arch=[64,64]``, ``3e-4x``, two words)
    is a `ConfigError`, as are Python's ``True``/``False``/``None`` (TOML writes
    ``true``/``false`` and has no null)."""
    if not isinstance(text, str) or "=" not in text:
        raise ConfigError(f"override must look like key=value, got {text!r}")
    key, raw = (part.strip() for part in text.split("=", 1))
    if not key or any(c.isspace() for c in key):
        raise ConfigError(f"override {text!r}: the key before '=' must be one name such as learning_rate")
    if not raw:
        raise ConfigError(f"override {text!r}: no value after '='")
    try:
        parsed = tomllib.loads(f"v = {raw}")
    except tomllib.TOMLDecodeError as exc:
        if raw in _NOT_TOML:
            hint = (
                f"write {_NOT_TOML[raw]}" if _NOT_TOML[raw] else "TOML has no null: leave the key out for the default"
            )
            raise ConfigError(f"override {text!r}: {raw} is not a TOML value ({hint})") from None
        if BARE_WORD.match(raw):
            return key, raw
        raise ConfigError(
            f"override {text!r}: the value is not valid TOML ({exc}); quote a string that is more "
            f"than one bare word, e.g. {key}='\"...\"'"
        ) from None
    if list(parsed) != ["v"]:
        raise ConfigError(f"override {text!r}: the value must be one TOML value, not several assignments")
    return key, parsed["v"]


def apply_overrides(hyperparams: dict[str, Any], overrides) -> dict[str, Any]:
    """A copy of ``hyperparams`` with ``overrides`` applied: ``key=value`` strings
    (`parse_override`) or (key, value) pairs; ``env_kwargs.<name>`` sets one env
    keyword argument, merged into the table."""
    hp = copy.deepcopy(dict(hyperparams))
    for item in overrides or []:
        key, value = parse_override(item) if isinstance(item, str) else item
        if key.startswith("env_kwargs."):
            env_kwargs = hp.setdefault("env_kwargs", {})
            if not isinstance(env_kwargs, dict):
                raise ConfigError(f"hyperparameter env_kwargs must be a table, got {env_kwargs!r}")
            env_kwargs[key.split(".", 1)[1]] = value
        else:
            hp[key] = value
    return hp


def load_hyperparams(algo: str, env_id: str, directory: Path | Traversable | None = None) -> dict[str, Any]:
    """The table for ``env_id`` in ``<directory>/<algo>.toml`` (empty if absent);
    ``directory`` defaults to the shipped recipes, `HYPERPARAMS_DIR`."""
    path = (directory or HYPERPARAMS_DIR) / f"{algo.lower()}.toml"
    if not path.is_file():
        return {}
    with path.open("rb") as fh:
        tables = tomllib.load(fh)
    return dict(tables.get(env_id, {}))


def linear_schedule(name: str, text: str):
    """rl-zoo's "lin_<x>": x at the start of training, falling linearly to 0."""
    try:
        start = float(text.removeprefix("lin_")) if text.startswith("lin_") else None
    except ValueError:
        start = None
    if start is None or not (math.isfinite(start) and start > 0):
        raise ConfigError(f"hyperparameter {name} must be a positive number or 'lin_<positive number>', got {text!r}")
    return lambda progress_remaining: progress_remaining * start


def _check_positive(name: str, value: Any, kind=(int, float)) -> None:
    if isinstance(value, bool) or not isinstance(value, kind) or not math.isfinite(value) or value <= 0:
        raise ConfigError(f"hyperparameter {name} must be a positive number, got {value!r}")


@dataclass
class TrainConfig:
    """Everything that defines a training run."""

    algo: str = "PPO"
    env_id: str = "multirotor_gym/Hover-v0"
    seed: int = 0
    output: str = "runs/hover_ppo"
    hyperparams: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        for name in ("env_id", "output"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value.strip():
                raise ConfigError(f"{name} must be a non-empty string, got {value!r}")
        if not isinstance(self.hyperparams, dict):
            raise ConfigError(f"hyperparams must be a table, got {self.hyperparams!r}")
        self.algo = algorithm_class(self.algo).__name__
        import gymnasium as gym

        import multirotor_gym  # noqa: F401  (registers ids)

        if self.env_id not in gym.registry:
            ids = [k for k in gym.registry if k.startswith("multirotor_gym/")]
            raise ConfigError(f"unknown env id {self.env_id!r}; multirotor_gym ids: {ids}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool) or not 0 <= self.seed < 2**31:
            raise ConfigError(f"seed must be an integer in [0, 2**31), got {self.seed!r}")
        valid = algorithm_parameters(self.algo) | set(TRAINING_KEYS)
        unknown = sorted(set(self.hyperparams) - valid)
        if unknown:
            raise ConfigError(f"unknown hyperparameter(s) {unknown} for {self.algo}; valid: {sorted(valid)}")
        hp = self.hyperparams
        for key in (
            "n_envs",
            "total_timesteps",
            "eval_freq",
            "eval_episodes",
            "checkpoint_freq",
            "n_steps",
            "batch_size",
            "n_epochs",
            "buffer_size",
        ):
            if key in hp:
                _check_positive(key, hp[key], int)
        for key in ("gamma", "gae_lambda"):
            if key in hp and not (
                isinstance(hp[key], (int, float)) and not isinstance(hp[key], bool) and 0 < hp[key] <= 1
            ):
                raise ConfigError(f"hyperparameter {key} must be in (0, 1], got {hp[key]!r}")
        for key in ("learning_rate", "clip_range"):
            if key in hp:
                value = hp[key]
                if isinstance(value, str):
                    linear_schedule(key, value)  # validates "lin_<float>"
                else:
                    _check_positive(key, value)
        if "normalize" in hp and not isinstance(hp["normalize"], bool):
            raise ConfigError(f"hyperparameter normalize must be true or false, got {hp['normalize']!r}")
        if "policy" in hp and not isinstance(hp["policy"], str):
            raise ConfigError(
                f"hyperparameter policy must be a policy class name such as MlpPolicy, got {hp['policy']!r}"
            )
        for key in ("env_kwargs", "policy_kwargs"):
            if key in hp and not isinstance(hp[key], dict):
                raise ConfigError(f"hyperparameter {key} must be a table, got {hp[key]!r}")

    @classmethod
    def build(cls, algo: str, env_id: str, overrides: list[str] | None = None, **fields: Any) -> TrainConfig:
        """Defaults from the versioned hyperparameter file, then ``key=value`` overrides
        (`apply_overrides`)."""
        hp = apply_overrides(load_hyperparams(algo, env_id), overrides)
        return cls(algo=algo, env_id=env_id, hyperparams=hp, **fields)

    @property
    def n_envs(self) -> int:
        return int(self.hyperparams.get("n_envs", 64))

    @property
    def total_timesteps(self) -> int:
        return int(self.hyperparams.get("total_timesteps", 1_000_000))

    @property
    def env_kwargs(self) -> dict[str, Any]:
        return dict(self.hyperparams.get("env_kwargs", {}))

    def algorithm_kwargs(self) -> dict[str, Any]:
        """Constructor arguments; "lin_<x>" strings become linear schedules from x to 0."""
        out = {k: v for k, v in self.hyperparams.items() if k not in TRAINING_KEYS}
        for key in ("learning_rate", "clip_range"):
            if isinstance(out.get(key), str):
                out[key] = linear_schedule(key, out[key])
        return out

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def save(self, path: str | Path) -> Path:
        """Write the configuration as TOML, atomically (`atomic_path`)."""
        import tomli_w

        return atomic_write_text(path, tomli_w.dumps(self.to_dict()))

    @classmethod
    def load(cls, path: str | Path) -> TrainConfig:
        """Read a configuration written by `save` (or by hand); any problem is one
        line naming the file (`ConfigError`; `FileNotFoundError` when it is missing)."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"config file not found: {path}")
        try:
            with path.open("rb") as fh:
                data = tomllib.load(fh)
        except UnicodeDecodeError as exc:
            raise ConfigError(f"{path}: not a UTF-8 text file ({exc.reason} at byte {exc.start})") from None
        except tomllib.TOMLDecodeError as exc:
            raise ConfigError(f"{path}: not valid TOML ({exc})") from None
        unknown = sorted(set(data) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ConfigError(f"unknown key(s) {unknown} in {path}")
        try:
            return cls(**data)
        except ConfigError as exc:
            raise ConfigError(f"{path}: {exc}") from None
