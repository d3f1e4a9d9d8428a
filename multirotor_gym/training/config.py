"""Training configuration: versioned hyperparameter files plus command-line overrides.

Hyperparameters live in ``agents/hyperparams/<algo>.toml``, one table per env id
(in the style of rl-zoo's files), for example::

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
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

HYPERPARAMS_DIR = Path(__file__).resolve().parents[2] / "agents" / "hyperparams"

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


def algorithm_class(name: str):
    """The SB3 (or sb3-contrib) class called ``name`` (case-insensitive)."""
    import stable_baselines3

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
    raise ValueError(f"unknown algorithm {name!r}; SB3 offers {list(ALGORITHMS)} (sb3-contrib adds more if installed)")


def algorithm_parameters(algo: str) -> set[str]:
    cls = algorithm_class(algo)
    return {p for p in inspect.signature(cls.__init__).parameters if p not in ("self", "env", "_init_setup_model")}


def parse_override(text: str) -> tuple[str, Any]:
    """``key=value`` with a TOML value (``lr=3e-4``, ``policy_kwargs={net_arch=[64,64]}``);
    a bare word is a string."""
    if "=" not in text:
        raise ValueError(f"override must look like key=value, got {text!r}")
    key, raw = (part.strip() for part in text.split("=", 1))
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def load_hyperparams(algo: str, env_id: str, directory: Path | None = None) -> dict[str, Any]:
    """The table for ``env_id`` in ``<directory>/<algo>.toml`` (empty if absent)."""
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
    if start is None or not start > 0:
        raise ValueError(f"hyperparameter {name} must be a positive number or 'lin_<positive number>', got {text!r}")
    return lambda progress_remaining: progress_remaining * start


def _check_positive(name: str, value: Any, kind=(int, float)) -> None:
    if isinstance(value, bool) or not isinstance(value, kind) or value <= 0:
        raise ValueError(f"hyperparameter {name} must be a positive number, got {value!r}")


@dataclass
class TrainConfig:
    """Everything that defines a training run."""

    algo: str = "PPO"
    env_id: str = "multirotor_gym/Hover-v0"
    seed: int = 0
    output: str = "runs/hover_ppo"
    hyperparams: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.algo = algorithm_class(self.algo).__name__
        import gymnasium as gym

        import multirotor_gym  # noqa: F401  (registers ids)

        if self.env_id not in gym.registry:
            ids = [k for k in gym.registry if k.startswith("multirotor_gym/")]
            raise ValueError(f"unknown env id {self.env_id!r}; multirotor_gym ids: {ids}")
        if not isinstance(self.seed, int) or isinstance(self.seed, bool):
            raise ValueError(f"seed must be an integer, got {self.seed!r}")
        valid = algorithm_parameters(self.algo) | set(TRAINING_KEYS)
        unknown = sorted(set(self.hyperparams) - valid)
        if unknown:
            raise ValueError(f"unknown hyperparameter(s) {unknown} for {self.algo}; valid: {sorted(valid)}")
        hp = self.hyperparams
        for key in ("n_envs", "total_timesteps", "eval_freq", "eval_episodes", "checkpoint_freq", "n_steps",
                    "batch_size", "n_epochs", "buffer_size"):
            if key in hp:
                _check_positive(key, hp[key], int)
        for key in ("gamma", "gae_lambda"):
            if key in hp and not (isinstance(hp[key], (int, float)) and 0 < hp[key] <= 1):
                raise ValueError(f"hyperparameter {key} must be in (0, 1], got {hp[key]!r}")
        for key in ("learning_rate", "clip_range"):
            if key in hp:
                value = hp[key]
                if isinstance(value, str):
                    linear_schedule(key, value)  # validates "lin_<float>"
                else:
                    _check_positive(key, value)
        if "env_kwargs" in hp and not isinstance(hp["env_kwargs"], dict):
            raise ValueError(f"hyperparameter env_kwargs must be a table, got {hp['env_kwargs']!r}")

    @classmethod
    def build(cls, algo: str, env_id: str, overrides: list[str] | None = None, **fields: Any) -> "TrainConfig":
        """Defaults from the versioned hyperparameter file, then ``key=value`` overrides."""
        hp = load_hyperparams(algo, env_id)
        for text in overrides or []:
            key, value = parse_override(text)
            if key.startswith("env_kwargs."):
                hp.setdefault("env_kwargs", {})[key.split(".", 1)[1]] = value
            else:
                hp[key] = value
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
        import tomli_w

        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(tomli_w.dumps(self.to_dict()))
        return path

    @classmethod
    def load(cls, path: str | Path) -> "TrainConfig":
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"config file not found: {path}")
        with path.open("rb") as fh:
            data = tomllib.load(fh)
        unknown = sorted(set(data) - {f.name for f in dataclasses.fields(cls)})
        if unknown:
            raise ValueError(f"unknown key(s) {unknown} in {path}")
        return cls(**data)
