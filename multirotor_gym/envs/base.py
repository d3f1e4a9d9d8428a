"""`MultirotorEnv`: the single Gymnasium environment, a batch of one `EpisodeBatch`.

Subclasses bind a `Task` (one env id per file: hover.py, waypoint.py, ...).
Keyword arguments: the task's options (`multirotor_gym.envs.options`: the common
`EnvOptions` and the task's own, listed in each env class's signature), plus
``render_mode`` (None, "rgb_array" or "human"), ``camera`` ("chase" or "fixed") and
``render_size`` (480, in [16, 4096] pixels).

Every argument is checked at construction (ValueError naming it and its range), and a
rejected `step` or `reset` call changes nothing (state, random streams, wrappers).
"""

from __future__ import annotations

import inspect
import numbers
from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from multirotor_gym.envs.core import EpisodeBatch, Task
from multirotor_gym.envs.options import env_signature, registered_steps

TRAIL_LENGTH = 300
CAMERAS = ("chase", "fixed")
_RENDER_PARAMETERS = (
    inspect.Parameter("render_mode", inspect.Parameter.KEYWORD_ONLY, default=None, annotation="str | None"),
    inspect.Parameter("camera", inspect.Parameter.KEYWORD_ONLY, default="chase", annotation="str"),
    inspect.Parameter("render_size", inspect.Parameter.KEYWORD_ONLY, default=480, annotation="int"),
)


def check_rendering(camera: str, render_size: int) -> None:
    """ValueError (one line naming the option and its range) for a bad ``camera`` or ``render_size``."""
    if camera not in CAMERAS:
        raise ValueError(f"camera must be one of {list(CAMERAS)}, got {camera!r}")
    if isinstance(render_size, bool) or not isinstance(render_size, numbers.Integral) or not 16 <= render_size <= 4096:
        raise ValueError(f"render_size must be an integer in [16, 4096] pixels, got {render_size!r}")


class MultirotorEnv(gym.Env):
    """Single multirotor environment with per-rotor voltage actions (see module doc)."""

    metadata = {"render_modes": ["human", "rgb_array"], "render_fps": 30}
    task_class: type[Task] = Task

    def __init_subclass__(cls, **kwargs: Any) -> None:
        # The options reach __init__ as **kwargs; the class's signature lists them (help, inspect).
        super().__init_subclass__(**kwargs)
        cls.__signature__ = env_signature(cls.task_class.options_class, *_RENDER_PARAMETERS)

    def __init__(
        self, render_mode: str | None = None, camera: str = "chase", render_size: int = 480, **kwargs: Any
    ) -> None:
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be one of {self.metadata['render_modes']} or None, got {render_mode!r}")
        check_rendering(camera, render_size)
        self.batch = EpisodeBatch(self.task_class, 1, **kwargs)
        self.spec_vehicle = self.batch.sim.spec
        self.render_mode = render_mode
        self.metadata = {**self.metadata, "render_fps": int(round(1.0 / self.batch.sim.control_dt))}
        n = self.batch.num_rotors
        self.action_space = spaces.Box(-1.0, 1.0, (n,), dtype=np.float32)
        self.observation_space = spaces.Box(
            self.batch.obs_low.astype(np.float32), self.batch.obs_high.astype(np.float32), dtype=np.float32
        )
        self._camera = camera
        self._render_size = render_size
        self._renderer = None
        self._window = None
        self._trail: deque = deque(maxlen=TRAIL_LENGTH)
        self._needs_reset = True

    # -- Gymnasium API -----------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        steps = int(self.batch.steps[0])
        if not self._needs_reset and steps < self.batch.max_steps and steps == registered_steps(self.spec):
            gym.logger.warn(
                f"the episode was cut at the registered max_episode_steps={steps}, before its own length of "
                f"{self.batch.max_steps} steps (episode_seconds): pass max_episode_steps={self.batch.max_steps} "
                "to gym.make as well"
            )
        super().reset(seed=seed)
        if seed is not None or self.batch.sim.random.generators[0] is not self.np_random:
            self.batch.sim.random.set_generator(0, self.np_random)
        self.batch.reset(np.array([0]))
        self._needs_reset = False
        self._trail.clear()
        if self._renderer is not None:  # the fixed camera's framing and the chase heading start afresh
            self._renderer.reset()
        self._trail.append(self.batch.sim.position[0].copy())
        info = self._info(None)
        if self.render_mode == "human":
            self.render()
        return self.batch.observation()[0], info

    def step(self, action):
        if self._needs_reset:
            raise RuntimeError("call reset() before step() (and after an episode ends)")
        a = self.batch.check_action(action, batch=False)
        reward, terminated, truncated, reason = self.batch.step(a)
        self._needs_reset = bool(terminated[0] or truncated[0])
        if self.render_mode is not None:
            self._trail.append(self.batch.sim.position[0].copy())
            if self.render_mode == "human":
                self.render()
        return (
            self.batch.observation()[0],
            float(reward[0]),
            bool(terminated[0]),
            bool(truncated[0]),
            self._info(reason),
        )

    def _info(self, reason):
        info = {k: v[0] for k, v in self.batch.info(reason).items()}
        info["time"] = float(self.batch.sim.time[0])
        return info

    def render(self):
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        from multirotor_gym.rendering import HumanWindow, MultirotorRenderer

        if self._renderer is None:
            self._renderer = MultirotorRenderer(
                self.spec_vehicle, width=self._render_size, height=self._render_size, camera=self._camera
            )
        sim = self.batch.sim
        state = np.nan_to_num(sim.state[0], nan=0.0, posinf=0.0, neginf=0.0)
        if not np.any(state[6:10]):
            state[6] = 1.0
        frame = self._renderer.render(
            state,
            target=self.batch.task.target[0],
            trail=np.array(self._trail),
            reference=self.batch.task.reference_path(0) if hasattr(self.batch.task, "reference_path") else None,
            text=f"t = {sim.time[0]:.2f} s  |e| = {np.linalg.norm(self.batch.task.position_error()[0]):.2f} m",
        )
        if self.render_mode == "rgb_array":
            return frame
        if self._window is None:
            self._window = HumanWindow(f"multirotor_gym: {self.task_class.name}")
        self._window.show(frame)
        return None

    def close(self):
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        if self._window is not None:
            self._window.close()
            self._window = None

    # -- conveniences for controllers and evaluation ------------------------------------
    @property
    def state(self) -> np.ndarray:
        """Full physical state (13+N,) of the vehicle (see `multirotor_gym.physics.state`)."""
        return self.batch.sim.state[0].copy()

    @property
    def vehicle(self):
        """The `VehicleSpec` being simulated (before domain randomization)."""
        return self.spec_vehicle

    def reference(self) -> dict[str, np.ndarray]:
        """The task's current reference (position, velocity, ...) for model-based controllers."""
        return {k: v[0].copy() for k, v in self.batch.task.reference().items()}

    def voltage_to_action(self, voltage) -> np.ndarray:
        """The action (N,) commanding ``voltage`` (N,) [V] (inverse of the action map)."""
        return self.batch.voltage_to_action(np.reshape(voltage, (1, -1)))[0].astype(np.float32)
