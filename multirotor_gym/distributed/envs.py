"""The env of each RLlib EnvRunner: one native vector env through Gymnasium's vector entry point.

`register` puts `make_runner_env` into Ray's registry under `ENV_NAME`; RLlib's
``SingleAgentEnvRunner`` then registers it with Gymnasium as a vector entry point and,
with ``gym_env_vectorize_mode="vector_entry_point"``, calls it once per runner with
``num_envs_per_env_runner``: each runner steps all its envs in one batched call.

`make_runner_env` builds ``gym.make_vec(env_id, num_envs, vectorization_mode=
"vector_entry_point", autoreset_mode=NEXT_STEP, ...)``: RLlib's runner starts a new
episode from the observation of the step after the one that ended an episode, which is
Gymnasium's NEXT_STEP autoreset (the native env's default, SAME_STEP, would hand RLlib
the next episode's first observation as the last one of the episode that ended). With
``normalize_reward`` the rewards are scaled by a running estimate of the discounted
return's std and clipped to [-10, 10], as SB3's ``VecNormalize`` does on the SB3 path
(observations are normalised by RLlib's ``MeanStdFilter`` connector, whose statistics
are merged across runners and saved in checkpoints). Each runner sets its numba and
torch threads to its CPU share (`multirotor_gym.threads`).
"""

from __future__ import annotations

from typing import Any

#: The name under which `register` puts `make_runner_env` into Ray's registry.
ENV_NAME = "multirotor_gym_native_vector_env"
#: Keys of the env config that are not env options.
RUNNER_KEYS = ("env_id", "env_kwargs", "normalize_reward", "gamma", "threads")


def runner_env_config(
    env_id: str, env_kwargs: dict, normalize_reward: bool, gamma: float, threads: int
) -> dict[str, Any]:
    """The ``env_config`` RLlib hands to `make_runner_env` (it adds ``num_envs``)."""
    return {
        "env_id": env_id,
        "env_kwargs": dict(env_kwargs),
        "normalize_reward": bool(normalize_reward),
        "gamma": float(gamma),
        "threads": int(threads),
    }


def make_native_vector_env(env_id: str, num_envs: int, env_kwargs: dict, **extra: Any):
    """``gym.make_vec`` of ``env_id`` through its vector entry point, with the episode
    length of ``env_kwargs`` (what the SB3 path builds, `multirotor_gym.training.train.make_vec_env`)."""
    import gymnasium as gym

    import multirotor_gym  # noqa: F401  (registers the ids in this process)
    from multirotor_gym.envs.options import episode_steps

    kwargs = {"max_episode_steps": episode_steps(env_id, **env_kwargs), **env_kwargs, **extra}
    return gym.make_vec(env_id, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)


def make_runner_env(env_config: dict):
    """One runner's vector env for ``env_config`` (`runner_env_config` plus RLlib's ``num_envs``)."""
    from gymnasium.vector import AutoresetMode
    from gymnasium.wrappers.vector import ClipReward, NormalizeReward

    from multirotor_gym.threads import configure_threads

    threads = int(env_config.get("threads", 1))
    configure_threads(numba_threads=threads, torch_threads=threads)
    env = make_native_vector_env(
        env_config["env_id"],
        int(env_config.get("num_envs", 1)),
        dict(env_config.get("env_kwargs", {})),
        autoreset_mode=AutoresetMode.NEXT_STEP,
    )
    if env_config.get("normalize_reward", False):
        env = ClipReward(NormalizeReward(env, gamma=float(env_config["gamma"]), epsilon=1e-8), -10.0, 10.0)
    return env


def register() -> str:
    """Put `make_runner_env` into Ray's registry (every runner of this Ray session sees it); returns `ENV_NAME`."""
    from ray.tune.registry import register_env

    register_env(ENV_NAME, make_runner_env)
    return ENV_NAME
