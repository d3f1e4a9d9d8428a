"""`MultirotorVectorEnv`: N vehicles stepped by one call of the batched physics.

A native `gymnasium.vector.VectorEnv` (same-step autoreset: when an episode
ends, the returned observation is already the next episode's first one; the
last observation and info of the finished episode are in ``info["final_obs"]``
and ``info["final_info"]``, masked by ``info["_final_obs"]``). Seeds: env i of
``reset(seed=s)`` is seeded with ``s + i``, exactly like the single env reset
with ``seed=s + i``, so trajectories agree env by env.
"""

from __future__ import annotations

import inspect
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from multirotor_gym.envs.core import EpisodeBatch, Task
from multirotor_gym.envs.options import env_signature


def check_seed(seed, name: str) -> int:
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{name} must be an integer >= 0 (or None), got {seed!r}")
    return int(seed)


class MultirotorVectorEnv(VectorEnv):
    """Batched environment over a `Task`; keyword arguments as for `MultirotorEnv`."""

    metadata = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.SAME_STEP}
    task_class: type[Task] = Task

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.__signature__ = env_signature(
            cls.task_class.options_class,
            inspect.Parameter("num_envs", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=1, annotation="int"),
            inspect.Parameter("render_mode", inspect.Parameter.KEYWORD_ONLY, default=None, annotation="str | None"),
            inspect.Parameter(
                "max_episode_steps", inspect.Parameter.KEYWORD_ONLY, default=None, annotation="int | None"
            ),
        )

    def __init__(
        self, num_envs: int = 1, render_mode: str | None = None, max_episode_steps: int | None = None, **kwargs: Any
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array' for the vector env, got {render_mode!r}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r}")
        self.batch = EpisodeBatch(self.task_class, num_envs, **kwargs)
        if max_episode_steps is not None and max_episode_steps < self.batch.max_steps:
            # Gymnasium's time limit (make_vec passes the registered one): episodes end
            # there, as a TimeLimit would end the single env's.
            gym.logger.warn(
                f"episodes end at max_episode_steps={max_episode_steps}, before their own length of "
                f"{self.batch.max_steps} steps (episode_seconds, control_hz): pass "
                f"max_episode_steps={self.batch.max_steps} to run them whole"
            )
            self.batch.max_steps = int(max_episode_steps)
        self.num_envs = self.batch.sim.num_envs
        self.render_mode = render_mode
        n = self.batch.num_rotors
        self.single_action_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        self.single_observation_space = spaces.Box(
            self.batch.obs_low.astype(np.float32), self.batch.obs_high.astype(np.float32), dtype=np.float32
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._started = False
        self._renderer = None

    def reset(self, *, seed: int | list[int] | None = None, options: dict | None = None):
        if seed is not None:
            # Every seed is checked before any env is reseeded: a rejected call changes nothing.
            if isinstance(seed, (list, tuple, np.ndarray)):
                seeds = list(seed)
                if len(seeds) != self.num_envs:
                    raise ValueError(f"seed list must have {self.num_envs} entries (one per env), got {len(seeds)}")
                for i, s in enumerate(seeds):
                    if s is not None:
                        check_seed(s, f"seed[{i}]")
            else:
                seeds = [check_seed(seed, "seed") + i for i in range(self.num_envs)]
            for i, s in enumerate(seeds):
                self.batch.sim.random.seed(i, None if s is None else int(s))
        self.batch.reset(np.arange(self.num_envs))
        self._started = True
        return self.batch.observation(), self.batch.info()

    def step(self, actions):
        if not self._started:
            raise RuntimeError("call reset() before step()")
        a = self.batch.check_action(actions, batch=True)
        reward, terminated, truncated, reason = self.batch.step(a)
        obs = self.batch.observation()
        info = self.batch.info(reason)
        done = np.flatnonzero(terminated | truncated)
        if done.size:
            final_obs = np.empty(self.num_envs, dtype=object)
            final_obs[done] = list(obs[done])
            final_info = {k: v.copy() for k, v in info.items()}
            info["final_obs"] = final_obs
            info["_final_obs"] = terminated | truncated
            info["final_info"] = final_info
            info["_final_info"] = terminated | truncated
            self.batch.reset(done)
            # Only the reset envs are observed again: a fresh observation of every env
            # would draw observation noise from the streams of envs that did not reset.
            obs[done] = self.batch.observation(done)
            info_new = self.batch.info()
            for k, v in info_new.items():
                info[k][done] = v[done]
        return obs, reward.astype(np.float64), terminated, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        from multirotor_gym.rendering import MultirotorRenderer

        if self._renderer is None:
            self._renderer = MultirotorRenderer(self.batch.sim.spec, camera="chase")
        sim = self.batch.sim
        return self._renderer.render(np.nan_to_num(sim.state[0]), target=self.batch.task.target[0])

    def close_extras(self, **kwargs):
        if self._renderer is not None:
            self._renderer.close()

    @property
    def states(self) -> np.ndarray:
        """Full physical states (num_envs, 13+N)."""
        return self.batch.sim.state.copy()

    def reference(self) -> dict[str, np.ndarray]:
        """The tasks' current references (world NED) for model-based controllers."""
        return {k: v.copy() for k, v in self.batch.task.reference().items()}

    def voltage_to_action(self, voltage) -> np.ndarray:
        """Actions (num_envs, N) commanding ``voltage`` [V] (inverse of the action map)."""
        return self.batch.voltage_to_action(voltage).astype(np.float32)
