"""Train an SB3 agent on a multirotor_gym task with the native vector env.

Writes into the output folder: ``config.toml`` (the exact configuration),
``model.zip`` (final), ``best/best_model.zip`` (the periodic evaluation with the
highest success rate, ties to the higher mean reward),
``vecnormalize.pkl`` (observation/reward statistics, when normalising),
``checkpoints/``, ``tb/`` (TensorBoard) and ``evaluations.npz``.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from multirotor_gym.training.config import TrainConfig, algorithm_class


def _SaveBest(folder: Path, normalize: bool):
    """Callback run by `EvalCallback` after each evaluation: keep the model with the
    highest success rate (ties: the higher mean reward) in ``folder`` with the
    observation statistics it was evaluated with. SB3's own choice, the highest
    mean reward, can prefer a policy that fails the task's success criterion."""
    from stable_baselines3.common.callbacks import BaseCallback

    class SaveBest(BaseCallback):
        best = (-np.inf, -np.inf)

        def _on_step(self) -> bool:
            evaluation = self.parent
            successes = evaluation.evaluations_successes
            rate = float(np.mean(successes[-1])) if len(successes) == len(evaluation.evaluations_timesteps) else 0.0
            if (rate, evaluation.last_mean_reward) > self.best:
                self.best = (rate, evaluation.last_mean_reward)
                folder.mkdir(parents=True, exist_ok=True)
                self.model.save(folder / "best_model")
                if normalize:
                    self.model.get_vec_normalize_env().save(str(folder / "vecnormalize.pkl"))
            return True

    return SaveBest()


def make_vec_env(config: TrainConfig, seed: int, n_envs: int | None = None):
    """SB3 VecEnv (monitored) for ``config``'s task, seeded env by env from ``seed``."""
    from stable_baselines3.common.vec_env import VecMonitor

    from multirotor_gym.sb3 import SB3VecEnv

    return VecMonitor(SB3VecEnv(config.env_id, num_envs=n_envs or config.n_envs, seed=seed, **config.env_kwargs))


def _policy_kwargs(hp: dict) -> dict:
    """TOML cannot hold classes: map an ``activation_fn`` name to torch's module."""
    kwargs = dict(hp.get("policy_kwargs", {}))
    if isinstance(kwargs.get("activation_fn"), str):
        import torch.nn as nn

        name = kwargs["activation_fn"]
        if not hasattr(nn, name):
            raise ValueError(f"policy_kwargs.activation_fn {name!r} is not a torch.nn module")
        kwargs["activation_fn"] = getattr(nn, name)
    return kwargs


def train(config: TrainConfig, progress_bar: bool = True, verbose: int = 0) -> Path:
    """Run ``config``; returns the output folder."""
    import torch
    from stable_baselines3.common.callbacks import CallbackList, CheckpointCallback, EvalCallback
    from stable_baselines3.common.vec_env import VecNormalize

    # On a 2-core machine the simulator and torch compete for cores; one torch
    # thread leaves the other core to the env and is faster for small networks.
    torch.set_num_threads(1)
    out = Path(config.output)
    out.mkdir(parents=True, exist_ok=True)
    config.save(out / "config.toml")
    hp = config.hyperparams
    normalize = bool(hp.get("normalize", True))

    env = make_vec_env(config, config.seed)
    eval_episodes = int(hp.get("eval_episodes", 16))
    # One episode per eval env (up to 64 envs): an evaluation is then one episode long.
    eval_env = make_vec_env(config, config.seed + 10_000, n_envs=min(64, eval_episodes))
    if normalize:
        gamma = float(hp.get("gamma", 0.99))
        env = VecNormalize(env, gamma=gamma)
        eval_env = VecNormalize(eval_env, gamma=gamma, training=False, norm_reward=False)

    cls = algorithm_class(config.algo)
    kwargs = config.algorithm_kwargs()
    kwargs["policy_kwargs"] = _policy_kwargs(hp)
    policy = kwargs.pop("policy", hp.get("policy", "MlpPolicy"))
    model = cls(policy, env, seed=config.seed, tensorboard_log=str(out / "tb"), verbose=verbose, **kwargs)

    n = config.n_envs
    eval_freq = max(1, int(hp.get("eval_freq", 200_000)) // n)
    checkpoint_freq = max(1, int(hp.get("checkpoint_freq", 1_000_000)) // n)
    callbacks = CallbackList([
        EvalCallback(eval_env, n_eval_episodes=eval_episodes, eval_freq=eval_freq, log_path=str(out),
                     deterministic=True, verbose=verbose, callback_after_eval=_SaveBest(out / "best", normalize)),
        CheckpointCallback(save_freq=checkpoint_freq, save_path=str(out / "checkpoints"),
                           save_vecnormalize=normalize, verbose=verbose),
    ])
    start = time.perf_counter()
    model.learn(total_timesteps=config.total_timesteps, callback=callbacks, progress_bar=progress_bar)
    wall = time.perf_counter() - start
    model.save(out / "model.zip")
    if normalize:
        env.save(str(out / "vecnormalize.pkl"))
    (out / "train_time.txt").write_text(f"{wall:.1f} s for {config.total_timesteps} steps\n")
    env.close()
    eval_env.close()
    return out


def load_policy(run: str | Path, which: str | int = "best"):
    """(model, normalize_obs, config) of a saved run; ``which`` is "best" (falls back
    to the final model when no evaluation ran), "final" or the step count of a
    checkpoint (see `checkpoints`). ``normalize_obs`` applies the observation
    statistics saved with that model."""
    run = Path(run)
    config = TrainConfig.load(run / "config.toml")
    if which in ("best", "final"):
        path = run / "best" / "best_model.zip" if which == "best" else run / "model.zip"
        if not path.is_file():
            path = run / "model.zip"
        stats = path.parent / "vecnormalize.pkl"
    else:
        found = {steps: (zip_, pkl) for steps, zip_, pkl in checkpoints(run)}
        if int(which) not in found:
            raise ValueError(f"no checkpoint at {which} steps in {run}; there are {sorted(found)}")
        path, stats = found[int(which)]
    model = algorithm_class(config.algo).load(path, device="cpu")
    return model, _observation_normalizer(config, stats), config


def checkpoints(run: str | Path) -> list[tuple[int, Path, Path]]:
    """(steps, model zip, observation statistics) of a run's checkpoints, by steps."""
    found = []
    for zip_ in Path(run, "checkpoints").glob("rl_model_*_steps.zip"):
        steps = int(zip_.stem.split("_")[-2])
        found.append((steps, zip_, zip_.with_name(f"rl_model_vecnormalize_{steps}_steps.pkl")))
    return sorted(found)


def _observation_normalizer(config: TrainConfig, stats: Path):
    """``normalize_obs(obs)`` with the statistics in ``stats`` (identity without the file)."""
    from stable_baselines3.common.vec_env import VecNormalize

    normalizer = None
    if stats.is_file():
        normalizer = VecNormalize.load(str(stats), make_vec_env(config, 0, n_envs=1))
        normalizer.training = False
        normalizer.norm_reward = False

    def normalize_obs(obs: np.ndarray) -> np.ndarray:
        return normalizer.normalize_obs(obs) if normalizer is not None else obs

    return normalize_obs


def policy_fn(model, normalize_obs):
    """``act(obs, venv)`` for `multirotor_gym.training.evaluate`: the model's
    deterministic action on normalised observations."""

    def act(obs, venv):
        return model.predict(normalize_obs(obs), deterministic=True)[0]

    return act
