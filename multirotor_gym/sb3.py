"""Stable-Baselines3 adapter: the native vector env as an SB3 `VecEnv`.

SB3's VecEnv protocol differs from Gymnasium's VectorEnv: `reset()` returns only
observations, `step` returns a list of per-env info dicts, and an episode's last
observation travels in ``info["terminal_observation"]`` (with
``info["TimeLimit.truncated"]`` telling truncation from termination). Both
match the native env's same-step autoreset, so no extra simulation is needed.
``info["is_success"]`` at episode end is the episode's success as
`multirotor_gym.training.evaluate` defines it (what SB3's `EvalCallback` and
`Monitor` report).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv
except ImportError as exc:  # pragma: no cover - depends on the optional extra
    raise ImportError("multirotor_gym.sb3 needs stable-baselines3: pip install 'multirotor-gym[train]'") from exc

from multirotor_gym.envs.vector import MultirotorVectorEnv, check_seed


class SB3VecEnv(VecEnv):
    """Wrap a `MultirotorVectorEnv` (or build one from an env id) for SB3."""

    def __init__(
        self, env: MultirotorVectorEnv | str, num_envs: int = 1, seed: int | None = None, **kwargs: Any
    ) -> None:
        if isinstance(env, str):
            env = gym.make_vec(env, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
        base = env.unwrapped if hasattr(env, "unwrapped") else env
        if not isinstance(base, MultirotorVectorEnv):
            raise TypeError(f"env must be a MultirotorVectorEnv or a multirotor_gym id, got {type(env).__name__}")
        self.venv = env
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self._seed = None if seed is None else check_seed(seed, "seed")
        self._actions: np.ndarray | None = None
        self.render_mode = None

    def reset(self) -> np.ndarray:
        obs, _ = self.venv.reset(seed=self._seed)
        self._seed = None  # later resets continue each env's stream
        self.reset_infos = [{} for _ in range(self.num_envs)]
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        # Floats go as float32 (what SB3's policies give); anything else goes as it is, so
        # that the env rejects it with its own message (a bool or string array is not cast).
        try:
            arr = np.asarray(actions)
        except (TypeError, ValueError):
            self._actions = actions
            return
        self._actions = arr.astype(np.float32, copy=False) if arr.dtype.kind == "f" else arr

    def step_wait(self):
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        infos: list[dict] = [{} for _ in range(self.num_envs)]
        done = terminated | truncated
        if done.any():
            final_obs = info["final_obs"]
            final_info = info["final_info"]
            for i in np.flatnonzero(done):
                infos[i] = {
                    "terminal_observation": final_obs[i],
                    "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                    "is_success": bool(final_info["is_success"][i]),
                    "termination": final_info["termination"][i],
                }
        return obs, reward.astype(np.float32), done, infos

    def close(self) -> None:
        self.venv.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        if seed is not None:
            seed = check_seed(seed, "seed")  # here, not at the next reset()
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def get_attr(self, attr_name: str, indices=None) -> list[Any]:
        value = getattr(self.venv.unwrapped, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices=None) -> None:
        setattr(self.venv.unwrapped, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices=None, **method_kwargs) -> list[Any]:
        result = getattr(self.venv.unwrapped, method_name)(*method_args, **method_kwargs)
        return [result for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class, indices=None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [None for _ in range(self.num_envs)]
