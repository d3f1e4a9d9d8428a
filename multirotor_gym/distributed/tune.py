"""Ray Tune sweeps over the SB3 recipes and env options; the best configuration as a recipe file.

Each trial trains the recipe of ``agents/hyperparams/<algo>.toml`` for the env id with
one set of sampled overrides, with Stable-Baselines3 on one native vector env (the
SB3 path's env and algorithm, `multirotor_gym.training.train.make_vec_env`), and
reports every ``report_every`` steps the periodic evaluation of
`multirotor_gym.training.evaluate` (success, crash, tracking error) on seeded episodes.
A trial reserves ``cpus_per_trial`` CPUs, and its numba and torch threads are set to
that share (`multirotor_gym.threads`), so concurrent trials do not oversubscribe
the cores. Samples come from Optuna's TPE sampler (Tune's ``OptunaSearch``) where
Optuna is installed, else at random; ASHA stops the trials that trail at each rung.

A search space is a list of ``KEY=DIST(ARGS)`` (`parse_space`), KEY a hyperparameter,
``env_kwargs.<name>`` or ``policy_kwargs.<name>``, ARGS TOML values::

    learning_rate=loguniform(1e-4, 1e-3)   gamma=uniform(0.98, 0.999)
    n_epochs=int(3, 10)                    batch_size=choice(512, 1024, 2048)
    env_kwargs.error_integral=uniform(0.5, 3.0)
    policy_kwargs.net_arch=choice([64, 64], [128, 128])

The sweep folder holds ``results.csv`` (one row per trial: its parameters, steps and
last metrics), ``<algo>.toml`` (the best trial's complete hyperparameters as a recipe
table, the format of ``agents/hyperparams/ppo.toml``, read by
`multirotor_gym.training.config.load_hyperparams` with ``directory=`` the folder),
``best_config.toml`` (a `TrainConfig` for ``multirotor-gym train --config``), Tune's
own records under ``tune/`` and, for each trial that ran its whole budget, its final
model (``config.toml``, ``model.zip``, ``vecnormalize.pkl``: ``multirotor-gym evaluate``
reads it).
"""

from __future__ import annotations

import copy
import csv
import json
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from multirotor_gym.training.config import ConfigError, TrainConfig, apply_overrides, atomic_write_text, tomllib

DISTRIBUTIONS = ("loguniform", "uniform", "int", "choice")
METRICS = {"success_rate": "max", "crash_rate": "min", "mean_error": "min"}
#: How trials are sampled: "auto" is Optuna's TPE where Optuna is installed, else random.
SEARCHES = ("auto", "optuna", "random")
#: The space swept when none is given (PPO): the keys the recipe's experiments moved most.
DEFAULT_SPACE = (
    "learning_rate=loguniform(1e-4, 1e-3)",
    "n_epochs=choice(3, 5, 10)",
    "batch_size=choice(512, 1024, 2048)",
    "env_kwargs.error_integral=uniform(0.5, 3.0)",
)
_ENTRY = re.compile(r"\s*([A-Za-z_][A-Za-z0-9_.]*)\s*=\s*([a-z]+)\((.*)\)\s*\Z", re.S)


@dataclass(frozen=True)
class Dimension:
    """One swept key: ``kind`` in `DISTRIBUTIONS` and its arguments."""

    key: str
    kind: str
    args: tuple

    def tune_domain(self):
        """The Ray Tune domain (``tune.loguniform``, ``tune.uniform``, ``tune.randint``, ``tune.choice``)."""
        from ray import tune

        if self.kind == "loguniform":
            return tune.loguniform(*self.args)
        if self.kind == "uniform":
            return tune.uniform(*self.args)
        if self.kind == "int":
            return tune.randint(self.args[0], self.args[1] + 1)  # randint's upper bound is exclusive
        # Optuna's categorical takes scalars only: lists (net_arch) are chosen by index.
        return tune.choice(list(range(len(self.args)))) if self._indexed else tune.choice(list(self.args))

    @property
    def _indexed(self) -> bool:
        return self.kind == "choice" and any(isinstance(a, (list, dict)) for a in self.args)

    def value(self, sample):
        """The hyperparameter value of a sample of `tune_domain`."""
        return copy.deepcopy(self.args[sample]) if self._indexed else sample

    def example(self):
        """A value inside the space (its low end, or its first choice), to check the key."""
        return copy.deepcopy(self.args[0]) if self.kind == "choice" else self.args[0]


def parse_dimension(text: str) -> Dimension:
    """``KEY=DIST(ARGS)`` (see the module docstring); a bad entry is a one-line `ConfigError`."""
    match = _ENTRY.match(text) if isinstance(text, str) else None
    if match is None:
        raise ConfigError(f"--param {text!r}: expected KEY=DIST(ARGS) with DIST one of {', '.join(DISTRIBUTIONS)}")
    key, kind, raw = match.groups()
    if kind not in DISTRIBUTIONS:
        raise ConfigError(f"--param {text!r}: unknown distribution {kind!r}; one of {', '.join(DISTRIBUTIONS)}")
    try:
        args = tuple(tomllib.loads(f"v = [{raw}]")["v"])
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"--param {text!r}: the arguments are not TOML values ({exc})") from None
    numbers = all(isinstance(a, (int, float)) and not isinstance(a, bool) and math.isfinite(a) for a in args)
    if kind == "int":
        if len(args) != 2 or not all(isinstance(a, int) and not isinstance(a, bool) for a in args) or args[0] > args[1]:
            raise ConfigError(f"--param {text!r}: int takes two integers LOW, HIGH with LOW <= HIGH")
    elif kind in ("loguniform", "uniform"):
        if len(args) != 2 or not numbers or not args[0] < args[1] or (kind == "loguniform" and args[0] <= 0):
            low = "0 < LOW < HIGH" if kind == "loguniform" else "LOW < HIGH"
            raise ConfigError(f"--param {text!r}: {kind} takes two numbers LOW, HIGH with {low}")
        args = tuple(float(a) for a in args)
    elif not args:
        raise ConfigError(f"--param {text!r}: choice needs at least one value")
    return Dimension(key, kind, args)


def parse_space(entries) -> list[Dimension]:
    """The `Dimension` of each entry; a key given twice is a `ConfigError`."""
    space = [parse_dimension(e) for e in entries]
    keys = [d.key for d in space]
    twice = sorted({k for k in keys if keys.count(k) > 1})
    if twice:
        raise ConfigError(f"--param: {twice} given more than once")
    if not space:
        raise ConfigError("the search space is empty: give at least one --param KEY=DIST(ARGS)")
    return space


def apply_sample(hyperparams: dict, values: dict[str, Any]) -> dict:
    """``hyperparams`` with the sampled ``values`` ({key: value}; ``policy_kwargs.<name>``
    merged into the table, ``env_kwargs.<name>`` as `apply_overrides` does)."""
    hp = copy.deepcopy(hyperparams)
    rest = []
    for key, value in values.items():
        if key.startswith("policy_kwargs."):
            hp.setdefault("policy_kwargs", {})[key.split(".", 1)[1]] = value
        else:
            rest.append((key, value))
    return apply_overrides(hp, rest)


def check_space(base: TrainConfig, space: list[Dimension]) -> None:
    """Build the `TrainConfig` of each dimension's low end, so that a misspelt key or a
    value outside the hyperparameter's range is an error before any trial starts."""
    for dim in space:
        try:
            TrainConfig(
                algo=base.algo,
                env_id=base.env_id,
                seed=base.seed,
                output=base.output,
                hyperparams=apply_sample(base.hyperparams, {dim.key: dim.example()}),
            )
        except ConfigError as exc:
            raise ConfigError(f"--param {dim.key}: {exc}") from None


# ---------------------------------------------------------------- the trial


def run_trial(trial: dict) -> None:
    """One Tune trial (Tune's function API): SB3 training of the sampled configuration,
    reporting the evaluation every ``report_every`` steps."""
    from ray import tune

    from multirotor_gym.threads import configure_threads

    threads = int(trial["threads"])
    configure_threads(numba_threads=threads, torch_threads=threads)  # before SB3 imports torch
    from stable_baselines3.common.vec_env import VecNormalize

    from multirotor_gym.training.config import algorithm_class
    from multirotor_gym.training.evaluate import evaluate_policy_fn
    from multirotor_gym.training.train import make_vec_env, policy_fn, policy_kwargs

    dims = [Dimension(d["key"], d["kind"], tuple(d["args"])) for d in trial["space"]]
    values = {d.key: d.value(trial["params"][d.key]) for d in dims}
    base = trial["base"]
    folder = Path(tune.get_context().get_trial_dir())
    config = TrainConfig(
        algo=base["algo"],
        env_id=base["env_id"],
        seed=base["seed"],
        output=str(folder),
        hyperparams=apply_sample(base["hyperparams"], values),
    )
    hp = config.hyperparams
    env = make_vec_env(config, config.seed)
    normalize = bool(hp.get("normalize", True))
    if normalize:
        env = VecNormalize(env, gamma=float(hp.get("gamma", 0.99)))
    kwargs = config.algorithm_kwargs()
    kwargs["policy_kwargs"] = policy_kwargs(hp)
    policy = kwargs.pop("policy", hp.get("policy", "MlpPolicy"))
    model = algorithm_class(config.algo)(policy, env, seed=config.seed, device=trial["device"], verbose=0, **kwargs)
    normalize_obs = env.normalize_obs if normalize else (lambda obs: obs)
    act = policy_fn(model, normalize_obs)
    every, total = int(trial["report_every"]), config.total_timesteps
    try:
        while model.num_timesteps < total:
            model.learn(total_timesteps=min(every, total - model.num_timesteps), reset_num_timesteps=False)
            summary = evaluate_policy_fn(
                config.env_id, act, episodes=int(trial["eval_episodes"]), seed=config.seed + 10_000, **config.env_kwargs
            )
            metrics = {k: summary[k] for k in ("success_rate", "crash_rate", "mean_error")}
            if model.num_timesteps >= total:  # the last report: leave an evaluable run folder
                config.save(folder / "config.toml")
                model.save(folder / "model.zip")
                if normalize:
                    env.save(str(folder / "vecnormalize.pkl"))
            tune.report({**metrics, "env_steps": int(model.num_timesteps)})
    finally:
        env.close()


# ---------------------------------------------------------------- the sweep


@dataclass(frozen=True)
class SweepOptions:
    """How a sweep runs: ``trials`` samples, each trained ``total_steps`` (None: the
    recipe's) and evaluated on ``eval_episodes`` every ``report_every`` steps, on
    ``cpus_per_trial`` CPUs (and threads) and ``gpus_per_trial`` GPUs; ASHA's first rung at
    ``grace_steps``; ``search`` one of `SEARCHES`; ``metric`` one of `METRICS`."""

    trials: int = 8
    total_steps: int | None = None
    report_every: int | None = None
    eval_episodes: int | None = None
    cpus_per_trial: int = 1
    gpus_per_trial: float = 0.0
    grace_steps: int | None = None
    search: str = "auto"
    scheduler: str = "asha"
    metric: str = "success_rate"

    def __post_init__(self) -> None:
        for name, low, high in (
            ("trials", 1, 100_000),
            ("total_steps", 1, 10**12),
            ("report_every", 1, 10**12),
            ("eval_episodes", 1, 100_000),
            ("cpus_per_trial", 1, 64),
            ("grace_steps", 1, 10**12),
        ):
            value = getattr(self, name)
            if value is None and name not in ("trials", "cpus_per_trial"):
                continue
            if isinstance(value, bool) or not isinstance(value, int) or not low <= value <= high:
                raise ConfigError(f"{name} must be an integer in [{low}, {high}], got {value!r}")
        gpus = self.gpus_per_trial
        if isinstance(gpus, bool) or not isinstance(gpus, (int, float)) or not 0 <= gpus <= 8:
            raise ConfigError(f"gpus_per_trial must be a number in [0, 8], got {gpus!r}")
        if self.search not in SEARCHES:
            raise ConfigError(f"search must be one of {', '.join(SEARCHES)}, got {self.search!r}")
        if self.scheduler not in ("asha", "none"):
            raise ConfigError(f"scheduler must be asha or none, got {self.scheduler!r}")
        if self.metric not in METRICS:
            raise ConfigError(f"metric must be one of {', '.join(METRICS)}, got {self.metric!r}")


def search_name(options: SweepOptions) -> str:
    """The search a sweep uses: "optuna" or "random" ("auto": optuna where it is installed)."""
    if options.search != "auto":
        return options.search
    import importlib.util

    return "optuna" if importlib.util.find_spec("optuna") is not None else "random"


def _searcher(options: SweepOptions, seed: int):
    if search_name(options) == "random":
        return None
    try:
        import optuna
        from ray.tune.search.optuna import OptunaSearch
    except ImportError:
        raise ConfigError(
            "search optuna needs optuna, which is not installed: pip install 'multirotor-gym[distributed]' "
            "(or --search random)"
        ) from None
    import optuna

    return OptunaSearch(sampler=optuna.samplers.TPESampler(seed=seed))  # metric and mode: the TuneConfig's


def _scheduler(options: SweepOptions, total: int, every: int):
    if options.scheduler == "none":
        return None
    from ray.tune.schedulers import ASHAScheduler

    grace = options.grace_steps or min(total, 2 * every)
    return ASHAScheduler(time_attr="env_steps", max_t=total, grace_period=grace, reduction_factor=3)


def recipe_text(config: TrainConfig, header: list[str]) -> str:
    """``config``'s hyperparameters as a recipe table (``["<env id>"]``, one ``key = value`` line
    each with inline tables, as in ``agents/hyperparams/<algo>.toml``) after ``# `` lines ``header``."""
    lines = [f"# {line}" for line in header] + ["", f"[{_toml(config.env_id)}]"]
    lines += [f"{_toml_key(k)} = {_toml(v)}" for k, v in config.hyperparams.items()]
    text = "\n".join(lines) + "\n"
    if tomllib.loads(text) != {config.env_id: config.hyperparams}:  # a value TOML cannot hold as given
        raise ConfigError(f"the best configuration cannot be written as a TOML recipe: {config.hyperparams!r}")
    return text


def _toml_key(key: str) -> str:
    return key if re.fullmatch(r"[A-Za-z0-9_-]+", key) else _toml(key)


def _toml(value) -> str:
    """One TOML value on one line (inline tables for tables)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, (int, float)):
        if isinstance(value, float) and not math.isfinite(value):
            return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value)  # a TOML basic string (JSON's escapes are TOML's)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_toml_key(k)} = {_toml(v)}" for k, v in value.items()) + " }" if value else "{}"
    raise ConfigError(f"the best configuration holds {value!r}, which TOML cannot hold")


def sweep(base: TrainConfig, space: list[Dimension], options: SweepOptions, output: str | Path, log=print) -> dict:
    """Run the sweep (Ray must be initialised: `multirotor_gym.distributed.options.ray_session`)
    and write the sweep folder (see the module docstring); returns {"best": the best
    trial's TrainConfig, "rows": one dict per trial, "recipe": the recipe file's path}."""
    from ray import tune

    out = Path(output).resolve()
    check_space(base, space)
    mode = METRICS[options.metric]
    total = options.total_steps or base.total_timesteps
    every = min(total, options.report_every or int(base.hyperparams.get("eval_freq", 200_000)))
    episodes = options.eval_episodes or int(base.hyperparams.get("eval_episodes", 16))
    hyperparams = apply_overrides(base.hyperparams, [("total_timesteps", total)])
    trial_space = {
        "base": {"algo": base.algo, "env_id": base.env_id, "seed": base.seed, "hyperparams": hyperparams},
        "space": [{"key": d.key, "kind": d.kind, "args": list(d.args)} for d in space],
        "params": {d.key: d.tune_domain() for d in space},
        "threads": options.cpus_per_trial,
        "device": "cuda" if options.gpus_per_trial > 0 else "cpu",
        "report_every": every,
        "eval_episodes": episodes,
    }
    trainable = tune.with_resources(run_trial, {"cpu": options.cpus_per_trial, "gpu": options.gpus_per_trial})
    tuner = tune.Tuner(
        trainable,
        param_space=trial_space,
        tune_config=tune.TuneConfig(
            metric=options.metric,
            mode=mode,
            num_samples=options.trials,
            search_alg=_searcher(options, base.seed),
            scheduler=_scheduler(options, total, every),
        ),
        run_config=tune.RunConfig(name="tune", storage_path=str(out), verbose=1),
    )
    log(
        f"sweep: {options.trials} trials of {base.algo} on {base.env_id}, {total:,} steps each, evaluated on "
        f"{episodes} episodes every {every:,} steps; {search_name(options)} search, scheduler {options.scheduler}, "
        f"{options.cpus_per_trial} CPU(s) per trial -> {out}"
    )
    grid = tuner.fit()
    rows = []
    for result in grid:
        if result.config is None:
            continue
        params = {d.key: d.value(result.config["params"][d.key]) for d in space}
        metrics = result.metrics or {}
        rows.append(
            {
                "trial": metrics.get("trial_id", ""),
                **{f"param {k}": v for k, v in params.items()},
                "env_steps": metrics.get("env_steps", 0),
                **{k: metrics.get(k, math.nan) for k in METRICS},
                "error": "" if result.error is None else " ".join(str(result.error).split())[:200],
                "_params": params,
            }
        )
    finished = [r for r in rows if not r["error"] and r["env_steps"]]
    if not finished:
        raise RuntimeError(f"no trial of the sweep finished; errors: {[r['error'] for r in rows][:3]}")
    sign = 1 if mode == "max" else -1
    best_row = max(finished, key=lambda r: (r["env_steps"] >= total, sign * r[options.metric]))
    best = TrainConfig(
        algo=base.algo,
        env_id=base.env_id,
        seed=base.seed,
        output=str(Path(base.output).with_name(Path(base.output).name + "_tuned")),
        hyperparams=apply_sample(hyperparams, best_row["_params"]),
    )
    out.mkdir(parents=True, exist_ok=True)
    _write_rows(out / "results.csv", rows)
    header = [
        f"{best.algo} recipe for {best.env_id} from a Ray Tune sweep ({options.trials} trials, {total:,} steps each,",
        f"{search_name(options)} search, scheduler {options.scheduler}; total_timesteps is a trial's budget); best "
        "trial "
        f"{best_row['trial']}: " + ", ".join(f"{k} {best_row[k]:.3f}" for k in METRICS),
        f"swept: {', '.join(f'{d.key}={d.kind}{d.args}' for d in space)}",
    ]
    recipe = atomic_write_text(out / f"{best.algo.lower()}.toml", recipe_text(best, header))
    best.save(out / "best_config.toml")
    for row in rows:
        row.pop("_params")
    return {"best": best, "rows": rows, "recipe": recipe}


def _write_rows(path: Path, rows: list[dict]) -> None:
    columns = [k for k in rows[0] if k != "_params"]
    with path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=columns, extrasaction="ignore")
        writer.writeheader()
        writer.writerows(rows)


def format_rows(rows: list[dict]) -> str:
    """The results as a plain-text table, one line per trial."""
    if not rows:
        return "(no trials)"
    columns = [k for k in rows[0] if k != "_params"]
    cells = [[_cell(r.get(c, "")) for c in columns] for r in rows]
    widths = [max(len(c), *(len(row[i]) for row in cells)) for i, c in enumerate(columns)]
    lines = ["  ".join(c.ljust(w) for c, w in zip(columns, widths))]
    lines.append("  ".join("-" * w for w in widths))
    lines += ["  ".join(v.ljust(w) for v, w in zip(row, widths)) for row in cells]
    return "\n".join(lines)


def _cell(value) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)
