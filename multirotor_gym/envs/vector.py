"""`MultirotorVectorEnv`: N vehicles stepped by one call of the batched physics.

A native `gymnasium.vector.VectorEnv`. Seeds: env i of ``reset(seed=s)`` is
seeded with ``s + i``, exactly like the single env reset with ``seed=s + i``, so
trajectories agree env by env under every autoreset mode.

Autoreset (``autoreset_mode``, declared in the instance's
``metadata["autoreset_mode"]``; see https://farama.org/Vector-Autoreset-Mode):

* ``SAME_STEP`` (the default): when an episode ends, the returned observation is
  already the next episode's first one; the last observation and info of the
  finished episode are in ``info["final_obs"]`` and ``info["final_info"]``, masked
  by ``info["_final_obs"]`` and ``info["_final_info"]``.
* ``NEXT_STEP`` (Gymnasium's default): the step that ends an episode returns its
  last observation; the next step ignores that env's action and returns the new
  episode's first observation and its reset info, with reward 0 and terminated and
  truncated False. Every Gymnasium vector wrapper accepts this mode.
* ``DISABLED``: no autoreset; an env whose episode ended must be reset with
  ``reset(options={"reset_mask": mask})`` before the next step.

``reset(options={"reset_mask": mask})`` (a bool array, one entry per env) resets the
envs of the mask alone, in every mode; with ``seed=s`` env i of the mask is seeded
``s + i``.
"""

from __future__ import annotations

import inspect
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from multirotor_gym.envs.base import TRAIL_LENGTH, check_rendering
from multirotor_gym.envs.core import EpisodeBatch, Task
from multirotor_gym.envs.options import env_signature

AUTORESET_MODES = (AutoresetMode.SAME_STEP, AutoresetMode.NEXT_STEP, AutoresetMode.DISABLED)


def check_seed(seed, name: str) -> int:
    """``seed`` as an int if it is an integer >= 0 (not a bool); else ValueError naming ``name``."""
    if isinstance(seed, (bool, np.bool_)) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"{name} must be an integer >= 0 (or None), got {seed!r}")
    return int(seed)


def check_autoreset_mode(mode) -> AutoresetMode:
    """``mode`` as an `AutoresetMode` (an instance or its value, e.g. ``"NextStep"``); else ValueError."""
    if isinstance(mode, AutoresetMode):
        return mode
    values = [m.value for m in AUTORESET_MODES]
    if isinstance(mode, str) and mode in values:
        return AutoresetMode(mode)
    raise ValueError(
        f"autoreset_mode must be a gymnasium.vector.AutoresetMode (SAME_STEP, NEXT_STEP or DISABLED) "
        f"or one of {values}, got {mode!r}"
    )


def _parameter(name: str, default: Any, annotation: str) -> inspect.Parameter:
    return inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=default, annotation=annotation)


class MultirotorVectorEnv(VectorEnv):
    """Batched environment over a `Task`: ``num_envs`` vehicles stepped by one call.

    Args:
        num_envs: number of envs (vehicles) in the batch.
        render_mode: None or ``"rgb_array"`` (`render` returns one frame per env).
        camera: ``"chase"`` or ``"fixed"``, as for the single env.
        render_size: width and height of each frame [px], in [16, 4096].
        max_episode_steps: Gymnasium's time limit (``gym.make_vec`` passes the
            registered one); episodes end there if it comes before their own length.
        autoreset_mode: ``AutoresetMode.SAME_STEP`` (default), ``NEXT_STEP`` or
            ``DISABLED`` (or their values ``"SameStep"``, ``"NextStep"``, ``"Disabled"``).
        **kwargs: the env options, as for `MultirotorEnv`.
    """

    metadata: dict[str, Any] = {"render_modes": ["rgb_array"], "autoreset_mode": AutoresetMode.SAME_STEP}
    task_class: type[Task] = Task

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        cls.__signature__ = env_signature(
            cls.task_class.options_class,
            inspect.Parameter("num_envs", inspect.Parameter.POSITIONAL_OR_KEYWORD, default=1, annotation="int"),
            _parameter("render_mode", None, "str | None"),
            _parameter("camera", "chase", "str"),
            _parameter("render_size", 480, "int"),
            _parameter("max_episode_steps", None, "int | None"),
            _parameter("autoreset_mode", AutoresetMode.SAME_STEP, "AutoresetMode | str"),
        )

    def __init__(
        self,
        num_envs: int = 1,
        render_mode: str | None = None,
        max_episode_steps: int | None = None,
        *,
        camera: str = "chase",
        render_size: int = 480,
        autoreset_mode: AutoresetMode | str = AutoresetMode.SAME_STEP,
        **kwargs: Any,
    ) -> None:
        if render_mode not in (None, "rgb_array"):
            raise ValueError(f"render_mode must be None or 'rgb_array' for the vector env, got {render_mode!r}")
        check_rendering(camera, render_size)
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, (int, np.integer))
            or max_episode_steps < 1
        ):
            raise ValueError(f"max_episode_steps must be None or an integer >= 1, got {max_episode_steps!r}")
        self.autoreset_mode = check_autoreset_mode(autoreset_mode)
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
        self.metadata = {
            **type(self).metadata,
            "render_fps": int(round(1.0 / self.batch.sim.control_dt)),
            "autoreset_mode": self.autoreset_mode,
        }
        n = self.batch.num_rotors
        self.single_action_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        self.single_observation_space = spaces.Box(
            self.batch.obs_low.astype(np.float32), self.batch.obs_high.astype(np.float32), dtype=np.float32
        )
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self._started = False
        # NEXT_STEP and DISABLED: the envs whose episode ended on the last step.
        self._ended = np.zeros(self.num_envs, dtype=bool)
        self._obs: np.ndarray | None = None  # the last observations returned (for partial resets)
        # NEXT_STEP: the reward components of each env's last step (its reset info repeats
        # them, as the single env's reset info does).
        self._last_terms: dict[str, np.ndarray] = {}
        self._camera = camera
        self._render_size = int(render_size)
        self._renderers: list = []
        self._trails: list[deque] = []

    # -- Gymnasium API -----------------------------------------------------------
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, np.ndarray]]:
        """Reset every env, or with ``options={"reset_mask": mask}`` the envs of ``mask``.

        Args:
            seed: None (each env's stream goes on), an int ``s`` (env i is seeded
                ``s + i``) or a list of one seed (or None) per env.
            options: ``{"reset_mask": mask}``, a bool array of shape (num_envs,) with at
                least one True; other keys are ignored, as the single env ignores them.

        Returns:
            The observations (num_envs, D) (those of the envs not reset are their last
            ones) and the info, one array per key.
        """
        mask = self._reset_mask(options)
        if mask is not None and not self._started:
            raise RuntimeError("call reset() without a reset_mask first: every env needs a first episode")
        rows = np.arange(self.num_envs) if mask is None else np.flatnonzero(mask)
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
            for i in rows:
                self.batch.sim.random.seed(int(i), None if seeds[i] is None else int(seeds[i]))
        self.batch.reset(rows)
        self._ended[rows] = False
        if mask is None:
            obs = self.batch.observation()
        else:
            # Only the reset envs are observed: observing the others would draw their noise.
            obs = self._obs.copy()
            obs[rows] = self.batch.observation(rows)
        self._started = True
        self._obs = obs.copy()
        self._restart_trails(rows)
        return obs, self.batch.info()

    def step(self, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        """Step every env with ``actions`` (num_envs, N) in [-1, 1] (see the module doc for autoreset).

        Returns:
            observations (num_envs, D) float32, rewards (num_envs,) float64, terminated,
            truncated (num_envs,) bool and the info, one array per key.
        """
        if not self._started:
            raise RuntimeError("call reset() before step()")
        pending = np.flatnonzero(self._ended)
        if pending.size and self.autoreset_mode is AutoresetMode.DISABLED:
            raise RuntimeError(
                f"the episodes of envs {pending.tolist()} ended (autoreset_mode DISABLED): reset them with "
                "reset(options={'reset_mask': mask}) before step()"
            )
        a = self.batch.check_action(actions, batch=True)
        if pending.size:
            return self._step_next(a, pending)
        reward, terminated, truncated, reason = self.batch.step(a)
        obs = self.batch.observation()
        info = self.batch.info(reason)
        done = np.flatnonzero(terminated | truncated)
        if self.autoreset_mode is not AutoresetMode.SAME_STEP:
            self._ended[done] = True
            self._keep_terms(info, done)
        elif done.size:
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
        self._after_step(obs, done if self.autoreset_mode is AutoresetMode.SAME_STEP else done[:0])
        return obs, reward.astype(np.float64), terminated, truncated, info

    def _step_next(self, a: np.ndarray, pending: np.ndarray):
        """NEXT_STEP, with the envs ``pending`` to reset instead of stepping.

        The batch steps every env at once, so the pending envs take one step too; their
        random streams are put back as they were before it and they are then reset, so
        their new episode is the one a single env reset after its last step starts
        (the reset sets every per-env quantity the step changed)."""
        a[pending] = 0.0  # ignored (the env is reset below)
        saved = self.batch.sim.random.snapshot(pending)
        reward, terminated, truncated, reason = self.batch.step(a)
        self.batch.sim.random.restore(pending, saved)
        self.batch.reset(pending)
        reward[pending] = 0.0
        terminated[pending] = False
        truncated[pending] = False
        reason[pending] = 0
        obs = self.batch.observation()
        info = self.batch.info(reason)
        for key, value in self._last_terms.items():
            info[key][pending] = value[pending]
        self._ended[pending] = False
        done = np.flatnonzero(terminated | truncated)
        self._ended[done] = True
        self._keep_terms(info, done)
        self._after_step(obs, pending)
        return obs, reward.astype(np.float64), terminated, truncated, info

    def _keep_terms(self, info: dict[str, np.ndarray], done: np.ndarray) -> None:
        if not done.size or self.autoreset_mode is not AutoresetMode.NEXT_STEP:
            return
        for key, value in info.items():
            if key.startswith("reward_"):
                self._last_terms.setdefault(key, np.zeros_like(value))[done] = value[done]

    def _reset_mask(self, options: dict[str, Any] | None) -> np.ndarray | None:
        if options is None:
            return None
        if not isinstance(options, dict):
            raise ValueError(f"options must be None or a dict, got {type(options).__name__}")
        mask = options.get("reset_mask")
        if mask is None:
            return None
        shape = (self.num_envs,)
        if not isinstance(mask, np.ndarray) or mask.dtype != np.bool_ or mask.shape != shape:
            got = f"{mask.dtype} array of shape {mask.shape}" if isinstance(mask, np.ndarray) else type(mask).__name__
            raise ValueError(f"options['reset_mask'] must be a bool numpy array of shape {shape}, got {got}")
        if not mask.any():
            raise ValueError("options['reset_mask'] must select at least one env (a True entry), got all False")
        return mask

    def _after_step(self, obs: np.ndarray, reset: np.ndarray) -> None:
        """Keep the observations; extend the trails (restarted for the envs ``reset``)."""
        self._obs = obs.copy()
        if self.render_mode is None:
            return
        position = self.batch.sim.position
        for i, trail in enumerate(self._trails):
            trail.append(position[i].copy())
        self._restart_trails(reset)

    def _restart_trails(self, rows: np.ndarray) -> None:
        if self.render_mode is None:
            return
        if not self._trails:
            self._trails = [deque(maxlen=TRAIL_LENGTH) for _ in range(self.num_envs)]
        position = self.batch.sim.position
        for i in rows:
            self._trails[i].clear()
            self._trails[i].append(position[i].copy())

    def render(self) -> tuple[np.ndarray, ...] | None:
        """One (render_size, render_size, 3) uint8 frame per env (a tuple, env order),
        drawn as the single env draws its own; None without ``render_mode="rgb_array"``."""
        if self.render_mode != "rgb_array":
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array'")
            return None
        if not self._started:
            raise RuntimeError("call reset() before render()")
        from multirotor_gym.rendering import MultirotorRenderer

        if not self._renderers:
            # One renderer per env: each camera keeps its own state (the fixed camera's centre).
            size = self._render_size
            spec = self.batch.sim.spec
            self._renderers = [
                MultirotorRenderer(spec, width=size, height=size, camera=self._camera) for _ in range(self.num_envs)
            ]
        sim, task = self.batch.sim, self.batch.task
        error = np.linalg.norm(task.position_error(), axis=1)
        frames = []
        for i, renderer in enumerate(self._renderers):
            state = np.nan_to_num(sim.state[i], nan=0.0, posinf=0.0, neginf=0.0)
            if not np.any(state[6:10]):
                state[6] = 1.0
            frames.append(
                renderer.render(
                    state,
                    target=task.target[i],
                    trail=np.array(self._trails[i]),
                    reference=task.reference_path(i) if hasattr(task, "reference_path") else None,
                    text=f"t = {sim.time[i]:.2f} s  |e| = {error[i]:.2f} m",
                )
            )
        return tuple(frames)

    def close_extras(self, **kwargs: Any) -> None:
        """Release the renderers."""
        for renderer in self._renderers:
            renderer.close()
        self._renderers = []

    # -- conveniences for controllers and evaluation ------------------------------------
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
