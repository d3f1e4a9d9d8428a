"""Stable-Baselines3 adapter: the native vector env as an SB3 `VecEnv`.

SB3's VecEnv protocol differs from Gymnasium's VectorEnv: `reset()` returns only
observations, `step` returns a list of per-env info dicts, and an episode's last
observation travels in ``info["terminal_observation"]`` (with
``info["TimeLimit.truncated"]`` telling truncation from termination). Both
match the native env's same-step autoreset (``AutoresetMode.SAME_STEP``, its
default and the only mode the adapter takes), so no extra simulation is needed.
``info["is_success"]`` at episode end is the episode's success as
`multirotor_gym.training.evaluate` defines it (what SB3's `EvalCallback` and
`Monitor` report).

The wrapped env stands for ``num_envs`` SB3 sub-envs. `SB3VecEnv.get_attr`,
`SB3VecEnv.set_attr` and `SB3VecEnv.env_method` give each index its own share:
an array whose first axis is ``num_envs`` (and a dict of such arrays, or a tuple of
one frame per env) is per env, and index i gets row i; any other value is the
whole vector env's and every index gets it; ``observation_space`` and
``action_space`` are a sub-env's (the single spaces). Attributes are looked up
through a chain of Gymnasium vector wrappers, outermost first.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode, VectorWrapper

try:
    from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn
except ImportError as exc:  # pragma: no cover - depends on the optional extra
    raise ImportError("multirotor_gym.sb3 needs stable-baselines3: pip install 'multirotor-gym[train]'") from exc

from multirotor_gym.envs.vector import MultirotorVectorEnv, check_seed

#: Attributes whose per-env value is another attribute of the vector env.
_PER_ENV_NAMES = {"observation_space": "single_observation_space", "action_space": "single_action_space"}


class SB3VecEnv(VecEnv):
    """Wrap a `MultirotorVectorEnv` (or build one from an env id) for SB3.

    Args:
        env: a `MultirotorVectorEnv` with same-step autoreset, possibly inside
            Gymnasium vector wrappers that keep it (e.g. ``TransformObservation``), or a
            registered multirotor_gym id.
        num_envs: number of envs when ``env`` is an id.
        seed: seed of the first `reset` (env i gets ``seed + i``); None: random.
        **kwargs: env options when ``env`` is an id (``render_mode`` included).
    """

    def __init__(
        self, env: MultirotorVectorEnv | VectorWrapper | str, num_envs: int = 1, seed: int | None = None, **kwargs: Any
    ) -> None:
        if isinstance(env, str):
            env = gym.make_vec(env, num_envs=num_envs, vectorization_mode="vector_entry_point", **kwargs)
        base = env.unwrapped if hasattr(env, "unwrapped") else env
        if not isinstance(base, MultirotorVectorEnv):
            raise TypeError(f"env must be a MultirotorVectorEnv or a multirotor_gym id, got {type(env).__name__}")
        mode = env.metadata.get("autoreset_mode")
        if mode is not AutoresetMode.SAME_STEP:
            raise ValueError(
                f"autoreset_mode must be AutoresetMode.SAME_STEP for SB3 (its VecEnv resets in the step that "
                f"ends an episode), got {mode}"
            )
        self.venv = env
        self._seed = None if seed is None else check_seed(seed, "seed")
        self._actions: np.ndarray | None = None
        # SB3's constructor reads render_mode through get_attr and builds its metadata from it.
        super().__init__(env.num_envs, env.single_observation_space, env.single_action_space)
        self.metadata = {**self.metadata, "render_fps": env.metadata["render_fps"]}

    def reset(self) -> np.ndarray:
        """Reset every env (seeded by ``seed`` the first time or after `seed`); the
        reset info of env i goes to ``reset_infos[i]``."""
        obs, info = self.venv.reset(seed=self._seed)
        self._seed = None  # later resets continue each env's stream
        self.reset_infos = self._per_env_infos(info)
        return obs

    def _per_env_infos(self, info: dict[str, Any]) -> list[dict[str, Any]]:
        return [
            {k: v[i] for k, v in info.items() if isinstance(v, np.ndarray) and not k.startswith("_")}
            for i in range(self.num_envs)
        ]

    def step_async(self, actions: np.ndarray) -> None:
        """Keep ``actions`` (num_envs, N) for `step_wait`."""
        # Floats go as float32 (what SB3's policies give); anything else goes as it is, so
        # that the env rejects it with its own message (a bool or string array is not cast).
        try:
            arr = np.asarray(actions)
        except (TypeError, ValueError):
            self._actions = actions
            return
        self._actions = arr.astype(np.float32, copy=False) if arr.dtype.kind == "f" else arr

    def step_wait(self) -> VecEnvStepReturn:
        """Step every env; an ended episode's last observation is in its info's ``terminal_observation``."""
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
        """Close the wrapped env."""
        self.venv.close()

    def seed(self, seed: int | None = None) -> Sequence[int | None]:
        """Seed the next `reset`: env i with ``seed + i`` (None: a random start)."""
        if seed is not None:
            seed = check_seed(seed, "seed")  # here, not at the next reset()
        self._seed = seed
        return [None if seed is None else seed + i for i in range(self.num_envs)]

    def get_images(self) -> Sequence[np.ndarray | None]:
        """One RGB frame per env (render_mode ``"rgb_array"``), else None per env."""
        if self.render_mode != "rgb_array":
            return [None for _ in range(self.num_envs)]
        return list(self.venv.render())

    # -- per-env access ------------------------------------------------------------------
    def _chain(self) -> Iterable[Any]:
        """The wrapped env and the vector wrappers under it, outermost first."""
        env = self.venv
        while isinstance(env, VectorWrapper):
            yield env
            env = env.env
        yield env

    def _owner(self, attr_name: str) -> Any | None:
        """The outermost env of the chain that has ``attr_name`` (None if none has it)."""
        for env in self._chain():
            if hasattr(env, attr_name):
                return env
        return None

    def _indices(self, indices: VecEnvIndices) -> list[int]:
        idx = list(self._get_indices(indices))
        for i in idx:
            if isinstance(i, bool) or not isinstance(i, (int, np.integer)) or not 0 <= i < self.num_envs:
                raise ValueError(f"indices must be None, an int or ints in [0, {self.num_envs - 1}], got {indices!r}")
        return [int(i) for i in idx]

    def _per_env(self, value: Any) -> bool:
        n = self.num_envs
        if isinstance(value, np.ndarray):
            return value.ndim >= 1 and value.shape[0] == n
        if isinstance(value, dict):
            return bool(value) and all(self._per_env(v) for v in value.values())
        if isinstance(value, tuple):  # one frame per env (render)
            return len(value) == n and all(isinstance(v, np.ndarray) for v in value)
        return False

    def _share(self, value: Any, i: int) -> Any:
        """Env i's share of ``value`` (see the module doc)."""
        if not self._per_env(value):
            return value
        if isinstance(value, dict):
            return {k: self._share(v, i) for k, v in value.items()}
        return value[i].copy()

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        """Attribute ``attr_name`` of each env of ``indices``: env i's row of a per-env array,
        else the vector env's value (AttributeError if no env of the chain has it)."""
        idx = self._indices(indices)
        name = _PER_ENV_NAMES.get(attr_name, attr_name)
        owner = self._owner(name)
        if owner is None:
            raise AttributeError(f"{type(self.venv.unwrapped).__name__} has no attribute {attr_name!r}")
        value = getattr(owner, name)
        return [self._share(value, i) for i in idx]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        """Set ``attr_name`` to ``value`` in each env of ``indices``: the rows of a per-env
        array attribute (in place); a vector-wide attribute only for all envs at once."""
        idx = self._indices(indices)
        owner = self._owner(attr_name)
        current = getattr(owner, attr_name) if owner is not None else None
        if owner is not None and self._per_env(current) and isinstance(current, np.ndarray):
            if attr_name not in vars(owner):
                raise AttributeError(f"{attr_name!r} is computed (read-only): it cannot be set per env")
            current[idx] = value
            return
        if sorted(set(idx)) != list(range(self.num_envs)):
            raise ValueError(
                f"{attr_name!r} is one value for the whole vector env: set it for every env (indices=None), "
                f"not for {indices!r}"
            )
        setattr(self.venv if owner is None else owner, attr_name, value)

    def env_method(self, method_name: str, *method_args, indices: VecEnvIndices = None, **method_kwargs) -> list[Any]:
        """Call ``method_name`` once on the vector env (its effects reach every env) and
        give each env of ``indices`` its share of the result."""
        idx = self._indices(indices)
        owner = self._owner(method_name)
        if owner is None:
            raise AttributeError(f"{type(self.venv.unwrapped).__name__} has no method {method_name!r}")
        result = getattr(owner, method_name)(*method_args, **method_kwargs)
        return [self._share(result, i) for i in idx]

    def env_is_wrapped(self, wrapper_class: type, indices: VecEnvIndices = None) -> list[bool]:
        """Whether a wrapper of ``wrapper_class`` is in the chain of vector wrappers (one
        answer per env of ``indices``). The envs are not single `gym.Env` objects, so a
        single-env wrapper (``Monitor``) never wraps them."""
        idx = self._indices(indices)
        wrapped = any(isinstance(env, wrapper_class) for env in self._chain())
        return [wrapped for _ in idx]
