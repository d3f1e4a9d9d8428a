"""Train an SB3 agent on a multirotor_gym task with the native vector env.

Writes into the output folder: ``config.toml`` (the exact configuration),
``model.zip`` (final), ``best/best_model.zip`` (the periodic evaluation with the
highest success rate, ties to the higher mean reward),
``vecnormalize.pkl`` (observation/reward statistics, when normalising),
``checkpoints/``, ``tb/`` (TensorBoard), ``evaluations.npz``, ``train_time.txt``
(``<seconds> s for <steps> steps``) and ``status.json`` (`read_status`:
``{"state": "running" | "completed" | "interrupted" | "failed", "steps": N, ...}``).
Every file except TensorBoard's is written atomically (a temporary file in the
same folder, then renamed over the old one).

Run folders: a new run needs an output folder that is absent or empty; `train`
refuses a folder that holds anything unless ``resume=True`` (continue from the
latest saved model with its statistics and step count, `resume_point`) or
``overwrite=True`` (the old folder is moved aside whole, to
``<folder>.old-<date>-<time>``; `multirotor_gym.training.run_folder`). The
environments and the algorithm are built before anything is created on disk, so
a configuration that fails leaves no folder behind. SIGINT or SIGTERM (Ctrl-C, ``kill``) stops training at the next
environment step and saves ``model.zip``, ``vecnormalize.pkl``, the replay
buffer of an off-policy algorithm (``replay_buffer_<steps>_steps.pkl``),
``train_time.txt`` and ``status.json`` ("interrupted"), and prints the command
that resumes it; a second signal aborts without saving.
"""

from __future__ import annotations

import json
import os
import re
import shlex
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from multirotor_gym.threads import configure_threads
from multirotor_gym.training.config import ConfigError, TrainConfig, algorithm_class, atomic_path
from multirotor_gym.training.run_folder import (
    STATUS_FILE,
    TRAIN_TIME_FILE,
    RunFolderError,
    RunStatus,
    move_aside,
    one_line,
    refuse_unless_free,
    stop_on_signals,
)

STATES = ("running", "completed", "interrupted", "failed")
_CHECKPOINT = re.compile(r"rl_model_(\d+)_steps\.zip\Z")
_TRAIN_TIME = re.compile(r"\s*(\d+(?:\.\d*)?) s for (\d+) steps\s*\Z")


def _save_model(model, path: Path) -> None:
    with atomic_path(path) as tmp:
        model.save(tmp)


def _save_statistics(vec_normalize, path: Path) -> None:
    with atomic_path(path) as tmp:
        vec_normalize.save(str(tmp))


def SaveBest(folder: Path, normalize: bool, evaluations: Path | None = None):
    """Callback run by `EvalCallback` after each evaluation: keep the model with the
    highest success rate (ties: the higher mean reward) in ``folder`` with the
    observation statistics it was evaluated with. SB3's own choice, the highest
    mean reward, can prefer a policy that fails the task's success criterion.
    With ``evaluations``, first move the evaluation history that `EvalCallback`
    has just written to its temporary ``log_path`` over ``evaluations``."""
    from stable_baselines3.common.callbacks import BaseCallback

    class SaveBest(BaseCallback):
        best = (-np.inf, -np.inf)

        def _on_step(self) -> bool:
            evaluation = self.parent
            if evaluations is not None and Path(evaluation.log_path).is_file():
                os.replace(evaluation.log_path, evaluations)
            successes = evaluation.evaluations_successes
            rate = float(np.mean(successes[-1])) if len(successes) == len(evaluation.evaluations_timesteps) else 0.0
            new_best = (rate, evaluation.last_mean_reward) > self.best
            if new_best:
                self.best = (rate, evaluation.last_mean_reward)
                folder.mkdir(parents=True, exist_ok=True)
                if normalize:
                    _save_statistics(self.model.get_vec_normalize_env(), folder / "vecnormalize.pkl")
                _save_model(self.model, folder / "best_model.zip")
            print(
                f"evaluation at {self.num_timesteps:,} steps: {100 * rate:.1f} % success, mean reward "
                f"{evaluation.last_mean_reward:.2f}" + (" (new best, saved to best/)" if new_best else ""),
                flush=True,
            )
            return True

    return SaveBest()


def _Checkpoints(**kwargs):
    """SB3's `CheckpointCallback` with atomic writes (statistics first, then the
    model, so that a checkpoint's zip never lacks its statistics)."""
    from stable_baselines3.common.callbacks import CheckpointCallback

    class Checkpoints(CheckpointCallback):
        def _on_step(self) -> bool:
            if self.n_calls % self.save_freq == 0:
                vec_normalize = self.model.get_vec_normalize_env()
                if self.save_vecnormalize and vec_normalize is not None:
                    _save_statistics(vec_normalize, Path(self._checkpoint_path("vecnormalize_", extension="pkl")))
                _save_model(self.model, Path(self._checkpoint_path(extension="zip")))
            return True

    return Checkpoints(**kwargs)


def _Stop():
    """Callback that ends `learn` at the next step once ``signal`` is set, and
    remembers the step count at the end of the last complete rollout."""
    from stable_baselines3.common.callbacks import BaseCallback

    class Stop(BaseCallback):
        signal: str | None = None
        rollout_end = 0

        def _on_training_start(self) -> None:
            self.rollout_end = self.model.num_timesteps

        def _on_rollout_end(self) -> None:
            self.rollout_end = self.model.num_timesteps

        def _on_step(self) -> bool:
            return self.signal is None

    return Stop()


def make_vec_env(config: TrainConfig, seed: int, n_envs: int | None = None):
    """SB3 VecEnv (monitored) for ``config``'s task, seeded env by env from ``seed``."""
    from stable_baselines3.common.vec_env import VecMonitor

    from multirotor_gym.envs.options import episode_steps
    from multirotor_gym.sb3 import SB3VecEnv

    kwargs = {"max_episode_steps": episode_steps(config.env_id, **config.env_kwargs), **config.env_kwargs}
    return VecMonitor(SB3VecEnv(config.env_id, num_envs=n_envs or config.n_envs, seed=seed, **kwargs))


def _checked_vec_env(config: TrainConfig, seed: int, n_envs: int | None = None, where: str | None = None):
    """`make_vec_env`; an env that rejects its keyword arguments is a `ConfigError`
    (prefixed with ``where``, e.g. the config file, when given)."""
    try:
        return make_vec_env(config, seed, n_envs)
    except (ValueError, TypeError, OSError) as exc:
        prefix = f"{where}: " if where else ""
        raise ConfigError(f"{prefix}invalid env_kwargs for {config.env_id}: {one_line(exc)}") from exc


def policy_kwargs(hp: dict) -> dict:
    """The recipe's policy_kwargs for the algorithm (TOML cannot hold classes: an
    ``activation_fn`` name becomes torch's module)."""
    kwargs = dict(hp.get("policy_kwargs", {}))
    if isinstance(kwargs.get("activation_fn"), str):
        import torch.nn as nn

        name = kwargs["activation_fn"]
        if not hasattr(nn, name):
            raise ConfigError(f"policy_kwargs.activation_fn {name!r} is not a torch.nn module")
        kwargs["activation_fn"] = getattr(nn, name)
    return kwargs


# ---------------------------------------------------------------- run folders


def resume_command(out: str | Path) -> str:
    """The command line that resumes the run in ``out``."""
    return f"multirotor-gym train --output {shlex.quote(str(out))} --resume"


def read_status(run: str | Path) -> dict | None:
    """The run's ``status.json`` (None when it has none): ``state`` (running,
    completed, interrupted or failed), ``steps`` (environment steps done),
    ``total_timesteps``, ``train_seconds``, ``saved`` (whether model.zip holds
    ``steps``), ``signal`` or ``error`` where they apply, and ``resume``."""
    path = Path(run, STATUS_FILE)
    if not path.is_file():
        return None
    try:
        status = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunFolderError(f"{path}: not a JSON status file ({one_line(exc)})") from None
    if not isinstance(status, dict) or status.get("state") not in STATES or not isinstance(status.get("steps"), int):
        raise RunFolderError(
            f'{path}: expected {{"state": {" | ".join(STATES)}, "steps": <int>, ...}}, got {json.dumps(status)[:80]}'
        )
    return status


def read_train_time(run: str | Path) -> tuple[float, int] | None:
    """(seconds, steps) from the run's ``train_time.txt`` (None when it has none)."""
    path = Path(run, TRAIN_TIME_FILE)
    if not path.is_file():
        return None
    try:
        text = path.read_text()
    except UnicodeDecodeError:
        text = "<not text>"
    match = _TRAIN_TIME.match(text)
    if not match:
        raise RunFolderError(f"{path}: expected '<seconds> s for <steps> steps', got {text.strip()[:60]!r}")
    return float(match.group(1)), int(match.group(2))


def load_run_config(run: str | Path) -> TrainConfig:
    """The `TrainConfig` in ``run/config.toml``; a `RunFolderError` (or the
    `ConfigError` of the file) when the folder or file is missing or bad."""
    run = Path(run)
    if not run.is_dir():
        raise RunFolderError(f"{run}: no such run folder")
    path = run / "config.toml"
    if not path.is_file():
        raise RunFolderError(f"{run}: not a run folder (no config.toml)")
    return TrainConfig.load(path)


def model_steps(path: str | Path) -> int:
    """The step count (``num_timesteps``) stored in an SB3 model zip."""
    try:
        with zipfile.ZipFile(path) as archive:
            steps = json.loads(archive.read("data"))["num_timesteps"]
    except (OSError, zipfile.BadZipFile, KeyError, ValueError) as exc:
        raise RunFolderError(f"{path}: not a Stable-Baselines3 model file ({one_line(exc)})") from None
    if not isinstance(steps, int) or steps < 0:
        raise RunFolderError(f"{path}: its num_timesteps is {steps!r}, not a step count")
    return steps


def new_run_folder(output: str | Path) -> str:
    """``output`` if it does not hold a run yet (absent or empty), otherwise the
    first free ``<output>-repeat<k>`` (k = 1, 2, ...; a ``-repeat<k>`` ending of
    ``output`` is replaced, not extended)."""
    path = Path(output)
    if not path.exists() or (path.is_dir() and not any(path.iterdir())):
        return str(output)
    stem = re.sub(r"-repeat\d+\Z", "", path.name)
    k = 1
    while True:
        candidate = path.with_name(f"{stem}-repeat{k}")
        if not candidate.exists() or (candidate.is_dir() and not any(candidate.iterdir())):
            return str(candidate)
        k += 1


@dataclass(frozen=True)
class ResumePoint:
    """The latest saved state of a run: ``model`` (a zip) at ``steps`` with its
    observation statistics ``statistics`` and, for an off-policy run interrupted
    there, its ``replay_buffer`` (None otherwise)."""

    steps: int
    model: Path
    statistics: Path
    replay_buffer: Path | None


def resume_point(run: str | Path) -> ResumePoint:
    """Where `train(..., resume=True)` continues: ``model.zip`` when the run
    stopped there (``status.json`` completed or interrupted with the model saved
    at its step count; a checkpoint with more steps then comes from the unfinished
    PPO rollout that the stop discarded), otherwise the saved model with the most
    steps among ``model.zip`` and the checkpoints, ``model.zip`` on a tie (for PPO
    a checkpoint is taken before the update of its rollout, ``model.zip`` after)."""
    run = Path(run)
    candidates = [(steps, 0, zip_, stats) for steps, zip_, stats in checkpoints(run)]
    final = run / "model.zip"
    if final.is_file():
        final_steps = model_steps(final)
        status = read_status(run)
        if (
            status is not None
            and status["state"] in ("completed", "interrupted")
            and status.get("saved")
            and status["steps"] == final_steps
        ):
            candidates = []
        candidates.append((final_steps, 1, final, run / "vecnormalize.pkl"))
    if not candidates:
        raise RunFolderError(
            f"{run}: nothing to resume (no model.zip and no checkpoints/rl_model_<steps>_steps.zip); "
            "use --overwrite to start it over"
        )
    steps, is_final, model, stats = max(candidates, key=lambda c: c[:2])
    buffer = run / f"replay_buffer_{steps}_steps.pkl"
    return ResumePoint(steps, model, stats, buffer if is_final and buffer.is_file() else None)


def _resume_seed(seed: int, steps: int) -> int:
    """Seed of the training envs and the algorithm's generators when resuming at
    ``steps``: fixed by (seed, steps), so a resumed run is reproducible, and not
    ``seed`` itself, so it does not replay the first run's episodes."""
    return int(np.random.SeedSequence([seed, steps]).generate_state(1)[0]) % 2**31


def _restore_evaluations(evaluation, save_best, path: Path, steps: int) -> None:
    """Give a resumed run's `EvalCallback` (and the best-model rule) the history
    of evaluations up to ``steps`` from ``evaluations.npz``."""
    if not path.is_file():
        return
    try:
        with np.load(path) as data:
            history = {key: data[key] for key in data.files}
        keep = history["timesteps"] <= steps
        results, lengths = history["results"][keep], history["ep_lengths"][keep]
    except Exception as exc:
        raise RunFolderError(f"{path}: not an evaluation history ({one_line(exc)})") from None
    evaluation.evaluations_timesteps = [int(t) for t in history["timesteps"][keep]]
    evaluation.evaluations_results = [list(r) for r in results]
    evaluation.evaluations_length = [list(n) for n in lengths]
    successes = history.get("successes")
    evaluation.evaluations_successes = [] if successes is None else [list(s) for s in successes[keep]]
    if len(results):
        means = results.mean(axis=1)
        evaluation.best_mean_reward = float(means.max())
        evaluation.last_mean_reward = float(means[-1])
        rates = (
            successes[keep].mean(axis=1)
            if successes is not None and len(successes) == len(keep)
            else np.zeros(len(means))
        )
        save_best.best = max(zip(rates.tolist(), means.tolist()))


# ---------------------------------------------------------------- training


def train(
    config: TrainConfig, progress_bar: bool = True, verbose: int = 0, *, resume: bool = False, overwrite: bool = False
) -> Path:
    """Run ``config``; returns the output folder (see the module's docstring for
    what it holds and how ``resume`` and ``overwrite`` treat an existing folder).
    After SIGINT/SIGTERM it returns normally with ``status.json`` "interrupted"."""
    from stable_baselines3.common.callbacks import CallbackList, EvalCallback
    from stable_baselines3.common.on_policy_algorithm import OnPolicyAlgorithm
    from stable_baselines3.common.vec_env import VecNormalize

    # numba's and torch's threads from the cores this process may use (multirotor_gym.threads).
    print(configure_threads().line(), flush=True)
    if resume and overwrite:
        raise ConfigError("--resume and --overwrite exclude each other: continue the run or start it over")
    out = Path(config.output)
    hp = config.hyperparams
    normalize = bool(hp.get("normalize", True))
    total = config.total_timesteps
    cls = algorithm_class(config.algo)

    # 1. Check the folder and build everything; nothing is created on disk yet.
    point, seconds_before = None, 0.0
    if resume:
        point = _check_resume(out, config, normalize)
        seconds = (read_status(out) or {}).get("train_seconds", 0.0)
        seconds_before = float(seconds) if isinstance(seconds, (int, float)) else 0.0
    else:
        refuse_unless_free(out, overwrite)
    seed = config.seed if point is None else _resume_seed(config.seed, point.steps)
    eval_episodes = int(hp.get("eval_episodes", 16))
    env = eval_env = None
    try:
        env = _checked_vec_env(config, seed)
        # One episode per eval env (up to 64 envs): an evaluation is then one episode long.
        eval_env = _checked_vec_env(config, config.seed + 10_000, n_envs=min(64, eval_episodes))
        if normalize:
            gamma = float(hp.get("gamma", 0.99))
            env = VecNormalize(env, gamma=gamma) if point is None else _load_statistics(point.statistics, env)
            eval_env = VecNormalize(eval_env, gamma=gamma, training=False, norm_reward=False)
        if point is None:
            kwargs = config.algorithm_kwargs()
            kwargs["policy_kwargs"] = policy_kwargs(hp)
            policy = kwargs.pop("policy", hp.get("policy", "MlpPolicy"))
            try:
                model = cls(policy, env, seed=config.seed, tensorboard_log=str(out / "tb"), verbose=verbose, **kwargs)
            except (ValueError, TypeError, AssertionError) as exc:
                raise ConfigError(f"{config.algo} rejects the configuration: {one_line(exc)}") from exc
        else:
            model = _load_model(cls, point.model, env=env, tensorboard_log=str(out / "tb"), verbose=verbose)
            model.set_random_seed(seed)
            if point.replay_buffer is not None:
                try:
                    model.load_replay_buffer(point.replay_buffer)
                except Exception as exc:
                    raise RunFolderError(f"{point.replay_buffer}: not a replay buffer ({one_line(exc)})") from None
    except BaseException:
        for venv in (env, eval_env):
            if venv is not None:
                venv.close()
        raise

    # 2. Only now: the folder.
    stop = _Stop()
    with stop_on_signals(stop):
        if overwrite:
            moved = move_aside(out)
            if moved is not None:
                print(f"moved the old run aside to {moved}", flush=True)
        out.mkdir(parents=True, exist_ok=True)
        if point is None or _saved_config(out) != config:
            config.save(out / "config.toml")
        if point is None:
            print(
                f"training {config.algo} on {config.env_id} ({config.n_envs} envs, {total:,} steps, seed "
                f"{config.seed}) -> {out}",
                flush=True,
            )
        else:
            print(
                f"resuming {out} at step {point.steps:,} of {total:,} from {point.model.relative_to(out)}"
                + (" with its replay buffer" if point.replay_buffer else ""),
                flush=True,
            )

        n = config.n_envs
        eval_freq = max(1, int(hp.get("eval_freq", 200_000)) // n)
        checkpoint_freq = max(1, int(hp.get("checkpoint_freq", 1_000_000)) // n)
        save_best = SaveBest(out / "best", normalize, evaluations=out / "evaluations.npz")
        evaluation = EvalCallback(
            eval_env,
            n_eval_episodes=eval_episodes,
            eval_freq=eval_freq,
            log_path=str(out),
            deterministic=True,
            verbose=verbose,
            callback_after_eval=save_best,
        )
        evaluation.log_path = str(out / ".evaluations.tmp.npz")  # written there, then moved by save_best
        checkpointing = _Checkpoints(
            save_freq=checkpoint_freq, save_path=str(out / "checkpoints"), save_vecnormalize=normalize, verbose=verbose
        )
        done_before = 0 if point is None else point.steps
        if point is not None:
            _restore_evaluations(evaluation, save_best, out / "evaluations.npz", point.steps)
            for callback in (evaluation, checkpointing):
                callback.n_calls = point.steps // n  # evaluations and checkpoints at the same step counts as before
        run_status = RunStatus(out, resume_command(out), total_timesteps=total)
        run_status.running(done_before, seconds_before)
        start = time.perf_counter()
        try:
            model.learn(
                total_timesteps=total - done_before,
                callback=CallbackList([evaluation, checkpointing, stop]),
                progress_bar=progress_bar,
                reset_num_timesteps=point is None,
            )
            if stop.signal is not None and isinstance(model, OnPolicyAlgorithm):
                # The unfinished rollout is discarded: the model has learned from the steps up to its last update.
                model.num_timesteps = stop.rollout_end
            steps = int(model.num_timesteps)
            seconds = seconds_before + time.perf_counter() - start
            if normalize:
                _save_statistics(env, out / "vecnormalize.pkl")
            buffer = None
            if stop.signal is not None and getattr(model, "replay_buffer", None) is not None:
                buffer = out / f"replay_buffer_{steps}_steps.pkl"
                with atomic_path(buffer) as tmp:
                    model.save_replay_buffer(tmp)
            _save_model(model, out / "model.zip")
            for stale in out.glob("replay_buffer_*_steps.pkl"):
                if stale != buffer:
                    stale.unlink()
            run_status.ended(steps, seconds, stop.signal)
        except BaseException as exc:
            run_status.failed(exc, int(model.num_timesteps), seconds_before + time.perf_counter() - start)
            raise
        finally:
            env.close()
            eval_env.close()
    if stop.signal is not None:
        saved = ["model.zip"] + ["vecnormalize.pkl"] * normalize + ([buffer.name] if buffer is not None else [])
        print(
            f"{stop.signal}: interrupted at step {steps:,} of {total:,}; {', '.join(saved)}, {TRAIN_TIME_FILE} and "
            f"{STATUS_FILE} saved in {out}\n"
            f"resume with: {resume_command(out)}",
            flush=True,
        )
    return out


def _saved_config(out: Path) -> TrainConfig | None:
    try:
        return TrainConfig.load(out / "config.toml")
    except (OSError, ValueError):
        return None


def check_same_config(out: Path, config: TrainConfig) -> None:
    """A `RunFolderError` (or `load_run_config`'s) unless the run in ``out`` was trained
    with ``config``, its total_timesteps aside (both backends' resume)."""
    saved = load_run_config(out)
    same = lambda c: (c.algo, c.env_id, c.seed, {k: v for k, v in c.hyperparams.items() if k != "total_timesteps"})  # noqa: E731
    if same(saved) != same(config):
        raise RunFolderError(
            f"{out}/config.toml: the run was trained with another configuration than the one given; "
            "resume continues the run's own configuration (only total_timesteps may change)"
        )


def check_steps_left(out: Path, config: TrainConfig, steps: int) -> None:
    """A `RunFolderError` when the run in ``out``, saved at ``steps``, has already trained
    ``config``'s total_timesteps (both backends' resume)."""
    if steps >= config.total_timesteps:
        raise RunFolderError(
            f"{out}: already trained {steps:,} of its {config.total_timesteps:,} steps; "
            "give a larger --total-steps to train it further"
        )


def _check_resume(out: Path, config: TrainConfig, normalize: bool) -> ResumePoint:
    """The `ResumePoint` of ``out`` after checking that it can continue ``config``."""
    check_same_config(out, config)
    point = resume_point(out)
    check_steps_left(out, config, point.steps)
    if normalize and not point.statistics.is_file():
        raise RunFolderError(
            f"{point.statistics}: missing; the run normalises observations and cannot resume "
            f"{point.model.name} without the statistics saved with it"
        )
    return point


def _load_model(cls, path: Path, **kwargs):
    """``cls.load(path)``; a missing or unreadable file is a `RunFolderError`."""
    if not path.is_file():
        raise RunFolderError(f"{path}: missing")
    try:
        return cls.load(path, **kwargs)
    except Exception as exc:
        raise RunFolderError(
            f"{path}: cannot be loaded as a {cls.__name__} model ({type(exc).__name__}: {one_line(exc)})"
        ) from None


def _load_statistics(path: Path, venv):
    """`VecNormalize.load`; a missing or unreadable file is a `RunFolderError`."""
    from stable_baselines3.common.vec_env import VecNormalize

    if not path.is_file():
        raise RunFolderError(f"{path}: missing")
    try:
        return VecNormalize.load(str(path), venv)
    except Exception as exc:
        raise RunFolderError(
            f"{path}: cannot be read as VecNormalize statistics for this env ({type(exc).__name__}: {one_line(exc)})"
        ) from None


def load_policy(run: str | Path, which: str | int = "best"):
    """(model, normalize_obs, config) of a saved run; ``which`` is "best" (falls back
    to the final model when no evaluation ran), "final" or the step count of a
    checkpoint (see `checkpoints`). ``normalize_obs`` applies the observation
    statistics saved with that model. A broken run folder is a `RunFolderError`
    naming the file and what is wrong."""
    run = Path(run)
    config = load_run_config(run)
    if which in ("best", "final"):
        final, best = run / "model.zip", run / "best" / "best_model.zip"
        path = best if which == "best" and best.is_file() else final
        if not path.is_file():
            status = read_status(run)
            why = "" if status is None else f"; {STATUS_FILE}: {status['state']} at step {status['steps']:,}"
            if status is not None and status.get("error"):
                why += f" ({status['error']})"
            names = "best/best_model.zip nor model.zip" if which == "best" else "model.zip"
            raise RunFolderError(f"{run}: no {names}{why}" if which == "best" else f"{final}: missing{why}")
        stats = path.parent / "vecnormalize.pkl"
    elif isinstance(which, (int, np.integer)) or (isinstance(which, str) and which.isdigit()):
        found = {steps: (zip_, pkl) for steps, zip_, pkl in checkpoints(run)}
        if int(which) not in found:
            raise RunFolderError(f"no checkpoint at {which} steps in {run}; there are {sorted(found)}")
        path, stats = found[int(which)]
    else:
        raise ConfigError(f"which must be 'best', 'final' or a checkpoint's step count, got {which!r}")
    model = _load_model(algorithm_class(config.algo), path, device="cpu")
    venv = _checked_vec_env(config, 0, n_envs=1, where=str(run / "config.toml"))
    if (
        model.observation_space.shape != venv.observation_space.shape
        or model.action_space.shape != venv.action_space.shape
    ):
        venv.close()
        raise RunFolderError(
            f"{path}: the model takes observations {model.observation_space.shape} and gives actions "
            f"{model.action_space.shape}, but the env of {run / 'config.toml'} has "
            f"{venv.observation_space.shape} and {venv.action_space.shape}"
        )
    return model, _observation_normalizer(config, stats, venv), config


def checkpoints(run: str | Path) -> list[tuple[int, Path, Path]]:
    """(steps, model zip, observation statistics) of a run's checkpoints, by steps."""
    found = []
    for zip_ in Path(run, "checkpoints").glob("rl_model_*_steps.zip"):
        match = _CHECKPOINT.match(zip_.name)
        if match is None:
            raise RunFolderError(f"{zip_}: not a checkpoint name (rl_model_<steps>_steps.zip)")
        steps = int(match.group(1))
        found.append((steps, zip_, zip_.with_name(f"rl_model_vecnormalize_{steps}_steps.pkl")))
    return sorted(found)


def _observation_normalizer(config: TrainConfig, stats: Path, venv=None):
    """``normalize_obs(obs)`` with the statistics in ``stats``: the identity for a
    run that does not normalise, a `RunFolderError` when a run that does lacks
    the file."""
    normalizer = None
    if bool(config.hyperparams.get("normalize", True)):
        if not stats.is_file():
            raise RunFolderError(
                f"{stats}: missing; the run normalises observations (normalize = true) and its "
                "models cannot be evaluated without the statistics saved with them"
            )
        normalizer = _load_statistics(stats, venv if venv is not None else make_vec_env(config, 0, n_envs=1))
        normalizer.training = False
        normalizer.norm_reward = False
    elif venv is not None:
        venv.close()

    def normalize_obs(obs: np.ndarray) -> np.ndarray:
        return normalizer.normalize_obs(obs) if normalizer is not None else obs

    return normalize_obs


def policy_fn(model, normalize_obs):
    """``act(obs, venv)`` for `multirotor_gym.training.evaluate`: the model's
    deterministic action on normalised observations."""

    def act(obs, venv):
        return model.predict(normalize_obs(obs), deterministic=True)[0]

    return act
