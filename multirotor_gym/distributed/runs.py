"""RLlib training into a run folder, restore and evaluation with the success metrics.

The run folder mirrors the SB3 path's (`multirotor_gym.training.train`) where it applies:

* ``config.toml``: the complete `TrainConfig` (recipe, env options, seed), the same
  file as on the SB3 path; ``rllib.toml``: the `RayOptions` and the device used;
* ``model/``: the final RLlib checkpoint (``Algorithm.save_to_path``); ``best/``: the
  checkpoint of the periodic evaluation with the highest success rate (ties: the
  lower mean tracking error); ``checkpoints/rllib_<steps>_steps/`` every
  ``checkpoint_freq`` steps. Each holds ``multirotor_gym.json`` (its step count and,
  for ``best/``, its evaluation);
* ``evaluations.json``: every periodic evaluation (``eval_episodes`` seeded episodes,
  seeds ``seed + 10000 + i``, the SB3 path's evaluation seeds) as
  `multirotor_gym.training.evaluate` summarises it (success, crash, errors, energy);
  ``evaluation.json``: the evaluation written by `evaluate_run`;
* ``train_time.txt`` and ``status.json``, in the SB3 path's formats (`read_status`).

Checkpoints are written to a temporary folder and renamed into place. SIGINT or SIGTERM
stops training after the current iteration and saves ``model/`` ("interrupted");
``resume=True`` continues from the checkpoint with the most steps. `load_policy`
restores a checkpoint's policy and observation statistics without Ray's actors (no
cluster is needed to evaluate a run); `restore_algorithm` restores the whole algorithm.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import pickle
import re
import shutil
import sys
import time
from pathlib import Path

import numpy as np

from multirotor_gym.distributed import envs
from multirotor_gym.distributed.options import RayOptions, ray_session, resolve_device
from multirotor_gym.training.config import ConfigError, TrainConfig, atomic_write_text
from multirotor_gym.training.run_folder import (
    STATUS_FILE,
    RunFolderError,
    RunStatus,
    move_aside,
    one_line,
    refuse_unless_free,
    stop_on_signals,
)
from multirotor_gym.training.train import check_same_config, check_steps_left, load_run_config, read_status

OPTIONS_FILE = "rllib.toml"
FINAL, BEST, CHECKPOINTS = "model", "best", "checkpoints"
INFO_FILE = "multirotor_gym.json"
EVALUATIONS, EVALUATION = "evaluations.json", "evaluation.json"
_CHECKPOINT = re.compile(r"rllib_(\d+)_steps\Z")
#: Where a checkpoint keeps the policy and the observation statistics (RLlib's layout).
MODULE_PATH = Path("learner_group", "learner", "rl_module", "default_policy")
FILTER_STATE = Path("env_runner", "env_to_module_connector", "MeanStdFilter", "state.pkl")


def resume_command(out: str | Path) -> str:
    """The command line that resumes the RLlib run in ``out``."""
    import shlex

    return f"multirotor-gym train --backend rllib --output {shlex.quote(str(out))} --resume"


def _steps_done(result: dict) -> int:
    return int(result.get("num_env_steps_sampled_lifetime", 0))


# ---------------------------------------------------------------- checkpoints


def save_checkpoint(algo, path: Path, steps: int, **info) -> Path:
    """``algo.save_to_path`` into ``path`` atomically (a temporary folder renamed into
    place; an older checkpoint there is replaced), with ``multirotor_gym.json``."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    old = path.with_name(f".{path.name}.{os.getpid()}.old")
    shutil.rmtree(tmp, ignore_errors=True)
    try:
        algo.save_to_path(str(tmp.resolve()))
        (tmp / INFO_FILE).write_text(json.dumps({"steps": int(steps), **info}, indent=2) + "\n")
        if path.exists():
            os.rename(path, old)
        os.rename(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
        shutil.rmtree(old, ignore_errors=True)
    return path


def checkpoint_steps(path: Path) -> int:
    """The step count a checkpoint was saved at (its ``multirotor_gym.json``)."""
    try:
        steps = json.loads((Path(path) / INFO_FILE).read_text())["steps"]
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise RunFolderError(f"{path}: not an RLlib checkpoint of this package ({one_line(exc)})") from None
    if not isinstance(steps, int) or steps < 0:
        raise RunFolderError(f"{path / INFO_FILE}: steps is {steps!r}, not a step count")
    return steps


def checkpoints(run: str | Path) -> list[tuple[int, Path]]:
    """(steps, folder) of a run's periodic checkpoints, by steps."""
    found = []
    for path in Path(run, CHECKPOINTS).glob("rllib_*_steps"):
        match = _CHECKPOINT.match(path.name)
        if match is None:
            raise RunFolderError(f"{path}: not a checkpoint name (rllib_<steps>_steps)")
        found.append((int(match.group(1)), path))
    return sorted(found)


def checkpoint_path(run: str | Path, which: str | int = "best") -> Path:
    """The checkpoint folder of ``which``: "best" (the final model when no evaluation
    ran), "final" or a periodic checkpoint's step count."""
    run = Path(run)
    if which in ("best", "final"):
        path = run / BEST if which == "best" and (run / BEST).is_dir() else run / FINAL
        if not path.is_dir():
            status = read_status(run)
            why = "" if status is None else f"; {STATUS_FILE}: {status['state']} at step {status['steps']:,}"
            raise RunFolderError(f"{run}: no {'best/ nor model/' if which == 'best' else 'model/'} checkpoint{why}")
        return path
    if isinstance(which, (int, np.integer)) or (isinstance(which, str) and which.isdigit()):
        found = dict(checkpoints(run))
        if int(which) not in found:
            raise RunFolderError(f"no checkpoint at {which} steps in {run}; there are {sorted(found)}")
        return found[int(which)]
    raise ConfigError(f"which must be 'best', 'final' or a checkpoint's step count, got {which!r}")


def latest_checkpoint(run: str | Path) -> tuple[int, Path]:
    """(steps, folder) of the saved checkpoint with the most steps (``model/`` on a tie)."""
    run = Path(run)
    candidates = [(steps, 0, path) for steps, path in checkpoints(run)]
    if (run / FINAL).is_dir():
        candidates.append((checkpoint_steps(run / FINAL), 1, run / FINAL))
    if not candidates:
        raise RunFolderError(f"{run}: nothing to resume (no model/ and no checkpoints/); use --overwrite to start over")
    steps, _, path = max(candidates, key=lambda c: c[:2])
    return steps, path


def load_options(run: str | Path) -> RayOptions:
    """The `RayOptions` a run was trained with (its ``rllib.toml``)."""
    from multirotor_gym.training.config import tomllib

    path = Path(run, OPTIONS_FILE)
    if not path.is_file():
        raise RunFolderError(f"{run}: not an RLlib run folder (no {OPTIONS_FILE})")
    try:
        with path.open("rb") as fh:
            data = tomllib.load(fh)
        return RayOptions(**data.get("options", {}))
    except (tomllib.TOMLDecodeError, TypeError, ConfigError) as exc:
        raise RunFolderError(f"{path}: {one_line(exc)}") from None


def _save_options(out: Path, options: RayOptions, device: str) -> None:
    import ray
    import tomli_w

    text = tomli_w.dumps({"options": options.to_dict(), "device": device, "ray": ray.__version__})
    atomic_write_text(out / OPTIONS_FILE, text)


# ---------------------------------------------------------------- policy and evaluation


class ObservationFilter:
    """RLlib's ``MeanStdFilter`` statistics applied without updating them: (obs - mean) /
    (std + 1e-8), clipped, as the runners' connector does."""

    def __init__(self, state: dict):
        from ray.rllib.utils.filter import MeanStdFilter, RunningStat

        agent = state[None] if None in state else next(iter(state.values()))
        self.filter = MeanStdFilter(
            agent["shape"], demean=agent["de_mean_to_zero"], destd=agent["de_std_to_one"], clip=agent["clip_by_value"]
        )
        self.filter.running_stats = RunningStat.from_state(agent["running_stats"][0])
        self.count = int(self.filter.running_stats.n)

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        return self.filter(np.asarray(obs, dtype=np.float32), update=False)


def policy_fn(module, obs_filter: ObservationFilter | None):
    """``act(obs, venv)`` for `multirotor_gym.training.evaluate`: the module's mean action
    on filtered observations."""
    from multirotor_gym.distributed.rllib import deterministic_actions

    def act(obs, venv):
        return deterministic_actions(module, obs_filter(obs) if obs_filter is not None else obs)

    return act


def _live_policy(algo, normalize: bool):
    """The algorithm's current policy: the local EnvRunner's module (its weights are the
    learner's, synced after each iteration) and its merged observation statistics."""
    obs_filter = None
    if normalize:
        state = algo.env_runner.get_state(components="env_to_module_connector")["env_to_module_connector"]
        obs_filter = ObservationFilter(state["MeanStdFilter"])
    return policy_fn(algo.get_module(), obs_filter)


def load_policy(run: str | Path, which: str | int = "best"):
    """(act, config, steps) of a checkpoint of ``run`` (`checkpoint_path`): the policy
    and observation statistics read from the checkpoint's files, without Ray's actors."""
    from ray.rllib.core.rl_module.rl_module import RLModule

    config = load_run_config(run)
    path = checkpoint_path(run, which)
    steps = checkpoint_steps(path)
    try:
        module = RLModule.from_checkpoint(str((path / MODULE_PATH).resolve()))
    except Exception as exc:
        raise RunFolderError(f"{path}: cannot restore its policy ({type(exc).__name__}: {one_line(exc)})") from None
    obs_filter = None
    if bool(config.hyperparams.get("normalize", True)):
        state_file = path / FILTER_STATE
        if not state_file.is_file():
            raise RunFolderError(f"{state_file}: missing; the run normalises observations (normalize = true)")
        with state_file.open("rb") as fh:
            obs_filter = ObservationFilter(pickle.load(fh))
    return policy_fn(module, obs_filter), config, steps


def evaluate(config: TrainConfig, act, episodes: int, seed: int) -> dict[str, float]:
    """`multirotor_gym.training.evaluate.evaluate_policy_fn` on the run's env and options."""
    from multirotor_gym.training.evaluate import evaluate_policy_fn

    return evaluate_policy_fn(config.env_id, act, episodes=episodes, seed=seed, **config.env_kwargs)


def evaluate_run(run: str | Path, episodes: int = 100, seed: int = 100_000, which: str | int = "best") -> dict:
    """Evaluate a checkpoint of ``run`` on ``episodes`` seeded episodes (seeds ``seed + i``)
    and write the result to ``run/evaluation.json``; returns what it wrote."""
    act, config, steps = load_policy(run, which)
    summary = evaluate(config, act, episodes, seed)
    record = {"which": str(which), "steps": steps, "seed": seed, **summary}
    atomic_write_text(Path(run, EVALUATION), json.dumps(record, indent=2) + "\n")
    return record


def stop_algorithm(algo) -> None:
    """``algo.stop()`` (its runners and learners end), then remove the empty log folder that
    RLlib's Trainable base makes for every Algorithm under ``~/ray_results`` (nothing is
    written there: the run folder holds the results)."""
    algo.stop()
    with contextlib.suppress(OSError, AttributeError, TypeError):
        os.rmdir(algo.logdir)  # only an empty folder is removed


def restore_algorithm(path: str | Path):
    """The whole RLlib ``Algorithm`` of a checkpoint folder (needs a Ray session: its
    EnvRunners and learners are started again)."""
    from ray.rllib.algorithms.algorithm import Algorithm

    envs.register()
    return Algorithm.from_checkpoint(str(Path(path).resolve()))


# ---------------------------------------------------------------- training


def _check_env(config: TrainConfig) -> None:
    try:
        envs.make_native_vector_env(config.env_id, 1, config.env_kwargs).close()
    except (ValueError, TypeError, OSError) as exc:
        raise ConfigError(f"invalid env_kwargs for {config.env_id}: {one_line(exc)}") from exc


class _Stop:
    signal: str | None = None


def train(
    config: TrainConfig,
    options: RayOptions,
    *,
    resume: bool = False,
    overwrite: bool = False,
    log=print,
) -> Path:
    """Train ``config``'s PPO recipe with RLlib, spread as ``options`` say; returns the run
    folder (see the module docstring). Everything is checked (recipe mapping, env
    options, device, the folder, the cluster's resources) before the folder is touched."""
    from multirotor_gym.distributed.rllib import ppo_config
    from multirotor_gym.threads import configure_threads

    if resume and overwrite:
        raise ConfigError("--resume and --overwrite exclude each other: continue the run or start it over")
    out = Path(config.output)
    device = resolve_device(options.device)
    ppo = ppo_config(config, options, device)
    _check_env(config)
    point = None
    if resume:
        check_same_config(out, config)
        point = latest_checkpoint(out)
        check_steps_left(out, config, point[0])
    else:
        refuse_unless_free(out, overwrite)
    hp = config.hyperparams
    normalize = bool(hp.get("normalize", True))
    eval_freq = int(hp.get("eval_freq", 200_000))
    eval_episodes = int(hp.get("eval_episodes", 16))
    checkpoint_freq = int(hp.get("checkpoint_freq", 1_000_000))
    total = config.total_timesteps

    log(configure_threads().line())  # the driver's threads: the local learner and the evaluations
    with ray_session(options, device):
        envs.register()
        try:
            algo = ppo.build_algo()
        except (ValueError, TypeError) as exc:
            raise ConfigError(f"RLlib rejects the configuration: {one_line(exc)}") from exc
        if point is not None:
            algo.restore_from_path(str(point[1].resolve()))
        stop = _Stop()
        try:
            with stop_on_signals(stop):
                return _train_loop(
                    algo, config, options, device, out, point, overwrite, stop, normalize,
                    (eval_freq, eval_episodes, checkpoint_freq, total), log,
                )  # fmt: skip
        finally:
            stop_algorithm(algo)


def _train_loop(algo, config, options, device, out, point, overwrite, stop, normalize, freqs, log) -> Path:
    eval_freq, eval_episodes, checkpoint_freq, total = freqs
    if overwrite:
        moved = move_aside(out)
        if moved is not None:
            log(f"moved the old run aside to {moved}")
    out.mkdir(parents=True, exist_ok=True)
    config.save(out / "config.toml")
    _save_options(out, options, device)
    evaluations = json.loads((out / EVALUATIONS).read_text()) if point and (out / EVALUATIONS).is_file() else []
    evaluations = [e for e in evaluations if point is None or e["steps"] <= point[0]]
    best = max(((e["success_rate"], -e["mean_error"]) for e in evaluations), default=(-np.inf, -np.inf))
    status = read_status(out) if point is not None else None
    seconds_before = float(status.get("train_seconds", 0.0)) if status else 0.0
    steps = point[0] if point is not None else 0
    per_runner = options.envs_for(config.n_envs)
    log(
        f"training PPO (RLlib) on {config.env_id}: {max(1, options.runners)} x {per_runner} envs "
        f"({options.runners} runners), learners {options.learners} on {device}, {total:,} steps, seed "
        f"{config.seed} -> {out}" + (f" (resuming at step {steps:,} from {point[1].relative_to(out)})" if point else "")
    )
    next_eval = (steps // eval_freq + 1) * eval_freq
    next_checkpoint = (steps // checkpoint_freq + 1) * checkpoint_freq
    run_status = RunStatus(out, resume_command(out), total_timesteps=total, backend="rllib")
    run_status.running(steps, seconds_before)
    start = last_log = time.perf_counter()
    start_steps = steps
    try:
        while steps < total and stop.signal is None:
            result = algo.train()
            steps = _steps_done(result)
            runners = result.get("env_runners", {})
            now = time.perf_counter()
            if steps >= next_checkpoint:
                save_checkpoint(algo, out / CHECKPOINTS / f"rllib_{steps}_steps", steps)
                next_checkpoint = (steps // checkpoint_freq + 1) * checkpoint_freq
            if steps >= next_eval or steps >= total:
                summary = evaluate(config, _live_policy(algo, normalize), eval_episodes, config.seed + 10_000)
                evaluations.append({"steps": steps, **summary})
                atomic_write_text(out / EVALUATIONS, json.dumps(evaluations, indent=1) + "\n")
                key = (summary["success_rate"], -summary["mean_error"])
                new_best = key > best
                if new_best:
                    best = key
                    save_checkpoint(algo, out / BEST, steps, evaluation=summary)
                log(
                    f"evaluation at {steps:,} steps: {100 * summary['success_rate']:.1f} % success, "
                    f"{100 * summary['crash_rate']:.1f} % crash, mean error {summary['mean_error']:.3f} m"
                    + (" (new best, saved to best/)" if new_best else "")
                )
                next_eval = (steps // eval_freq + 1) * eval_freq
            if now - last_log > 30 or steps >= total:
                rate = (steps - start_steps) / max(1e-9, now - start)
                train_success = runners.get("success_rate")
                log(
                    f"{steps:,} / {total:,} steps, {rate:,.0f} steps/s"
                    + (
                        f", training episodes {100 * train_success:.0f} % success"
                        if isinstance(train_success, float) and math.isfinite(train_success)
                        else ""
                    )
                )
                last_log = now
        seconds = seconds_before + time.perf_counter() - start
        save_checkpoint(algo, out / FINAL, steps)
        run_status.ended(steps, seconds, stop.signal)
    except BaseException as exc:
        run_status.failed(exc, steps, seconds_before + time.perf_counter() - start)
        raise
    if stop.signal is not None:
        print(
            f"{stop.signal}: interrupted at step {steps:,} of {total:,}; model/ saved in {out}\n"
            f"resume with: {resume_command(out)}",
            file=sys.stderr,
            flush=True,
        )
    return out
