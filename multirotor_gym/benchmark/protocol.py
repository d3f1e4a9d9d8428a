"""The controller protocol of the benchmark and its adapters.

A benchmark controller is batched: one object flies all repeats of a scenario
(B envs) at once. The runner calls::

    controller.reset(context)                    # once per scenario, before the first step
    actions = controller.act(obs, state, reference)   # every control step

* ``context`` (`ControlContext`): the vehicle spec, the model the controller may
  be designed on (the scenario's ``design_model``; the plant may differ), the
  control rate, B, the env id whose observation layout ``obs`` has, and
  ``voltage_to_action`` (volts (B, N) -> actions).
* ``obs`` (B, D) float32: the env's observation; ``state`` (B, 13+N): the full
  physical state (`multirotor_gym.physics.state`); ``reference``: the task's
  reference, world NED ("position" (B, 3), NaN on untracked axes; "velocity",
  "acceleration" (B, 3); "yaw" (B,)).
* returns actions (B, N) in [-1, 1] (the env's raw per-rotor interface: voltage
  V_min + (a + 1) / 2 (V_max - V_min)). Any other shape is an error naming the
  controller.

A controller may also say which env options it needs (`Controller.env_kwargs`:
a policy's observation frame and error integral) and which scenario kinds it
can fly (`Controller.unsupported`: a policy trained on Hover-v0 flies the
hover scenarios only).

Adapters: `StateFeedback` (any ``f(state, reference) -> volts`` built per
scenario, e.g. the cascaded controller, `multirotor_gym.agents.controllers.lqr.LQRController`
and `multirotor_gym.agents.controllers.mppi.MPPIController`), `PolicyController` (an SB3
model with its observation normalisation; `PolicyController.from_run` loads a
training run folder), and `make_controller`, which builds one from a name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class ControlContext:
    """What a controller is told at the start of a scenario (see the module doc)."""

    spec: Any  # VehicleSpec
    model: str
    control_hz: float
    num_envs: int
    env_id: str
    voltage_to_action: Callable[[np.ndarray], np.ndarray]
    seed: int = 0


class Controller:
    """Base class of benchmark controllers (see the module doc)."""

    name = "controller"

    def env_kwargs(self) -> dict[str, Any]:
        """Env options the controller needs (merged under the scenario's own)."""
        return {}

    def unsupported(self, env_id: str) -> str | None:
        """None if the controller can fly scenarios on ``env_id``'s layout, else why not."""
        return None

    def reset(self, context: ControlContext) -> None:
        raise NotImplementedError

    def act(self, obs: np.ndarray, state: np.ndarray, reference: dict[str, np.ndarray]) -> np.ndarray:
        raise NotImplementedError


class StateFeedback(Controller):
    """A model-based controller on state + reference, driving voltages.

    ``factory(spec, model, control_hz, num_envs, seed)`` builds a fresh
    controller per scenario (so it is designed on the scenario's design model);
    the controller is called ``controller(state, reference) -> volts`` (B, N)."""

    def __init__(self, name: str, factory: Callable[..., Callable]) -> None:
        self.name = name
        self.factory = factory
        self.controller = None
        self._to_action = None

    def reset(self, context: ControlContext) -> None:
        self.controller = self.factory(context.spec, context.model, context.control_hz, context.num_envs, context.seed)
        if hasattr(self.controller, "reset"):
            self.controller.reset()
        self._to_action = context.voltage_to_action

    def act(self, obs, state, reference):
        return self._to_action(self.controller(state, reference))


class PolicyController(Controller):
    """A trained policy: ``model.predict(normalize_obs(obs), deterministic=True)``.

    Args:
        model: an SB3 model (anything with ``predict``).
        normalize_obs: the observation normalisation it was trained with (identity if None).
        env_id: the env it was trained on (it flies the scenarios of that env's kind).
        env_kwargs: the env options of its training that shape the observation and the action.
        vehicle: the vehicle it was trained on (None: any).
    """

    #: Training options that change what the policy observes or commands (the rest is the scenario's).
    OBSERVATION_OPTIONS = ("observation_frame", "error_integral", "error_integral_radius", "obs_noise", "action")

    def __init__(
        self,
        model,
        normalize_obs=None,
        env_id: str = "multirotor_gym/Hover-v0",
        env_kwargs=None,
        vehicle: str | None = None,
        name: str = "policy",
    ) -> None:
        self.model = model
        self.normalize_obs = normalize_obs or (lambda o: o)
        self.env_id = env_id
        self.vehicle = vehicle
        self.name = name
        kw = dict(env_kwargs or {})
        self._env_kwargs = {k: kw[k] for k in self.OBSERVATION_OPTIONS if k in kw and k != "obs_noise"}

    @classmethod
    def from_run(cls, run: str | Path, which: str | int = "best", name: str | None = None) -> PolicyController:
        """The policy of a `multirotor-gym train` run folder (its best model unless ``which``)."""
        from multirotor_gym.training.train import load_policy

        model, normalize_obs, config = load_policy(run, which)
        vehicle = config.env_kwargs.get("vehicle", "quad_x")
        vehicle = vehicle if isinstance(vehicle, str) else None
        return cls(
            model,
            normalize_obs,
            config.env_id,
            config.env_kwargs,
            vehicle,
            name or f"{config.algo.lower()}:{Path(run).name}",
        )

    def env_kwargs(self):
        return dict(self._env_kwargs)

    def unsupported(self, env_id):
        from multirotor_gym.benchmark.suite import ENV_KIND

        if ENV_KIND.get(self.env_id) != ENV_KIND.get(env_id):
            return f"policy trained on {self.env_id}; the scenario runs on {env_id}'s observation layout"
        return None

    def reset(self, context):
        if self.vehicle is not None and context.spec.name != self.vehicle:
            raise ValueError(
                f"controller {self.name!r} was trained on vehicle {self.vehicle!r}, not {context.spec.name!r}"
            )

    def act(self, obs, state, reference):
        return self.model.predict(self.normalize_obs(obs), deterministic=True)[0]


def _cascaded(spec, model, control_hz, num_envs, seed):
    from multirotor_gym.agents.controllers import CascadedController

    return CascadedController(spec, control_hz=control_hz, model=model)


def _lqr(spec, model, control_hz, num_envs, seed):
    from multirotor_gym.agents.controllers.lqr import LQRController

    return LQRController(spec, model=model, control_hz=control_hz)


def _mppi(spec, model, control_hz, num_envs, seed):
    from multirotor_gym.agents.controllers.mppi import MPPIController

    return MPPIController(spec, model=model, control_hz=control_hz, seed=seed)


#: Built-in controllers by name.
BUILTIN: dict[str, Callable[[], Controller]] = {
    "cascaded": lambda: StateFeedback("cascaded", _cascaded),
    "lqr": lambda: StateFeedback("lqr", _lqr),
    "mppi": lambda: StateFeedback("mppi", _mppi),
}


def make_controller(name: str) -> Controller:
    """A controller from a name: a built-in (`BUILTIN`) or a training run folder
    (a path holding config.toml; ``PATH@final`` or ``PATH@<steps>`` picks a model
    other than the best). ValueError naming the valid choices otherwise."""
    if name in BUILTIN:
        return BUILTIN[name]()
    path, _, which = name.partition("@")
    if Path(path, "config.toml").is_file():
        return PolicyController.from_run(path, which or "best")
    raise ValueError(
        f"unknown controller {name!r}: give one of {sorted(BUILTIN)} or a training run folder (with config.toml)"
    )


def check_actions(actions, name: str, num_envs: int, num_rotors: int) -> np.ndarray:
    """``actions`` as a (B, N) float array; ValueError naming the controller for a
    wrong shape, dtype or a NaN."""
    try:
        a = np.asarray(actions, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(
            f"controller {name!r} returned {type(actions).__name__}; expected a numeric array of shape "
            f"({num_envs}, {num_rotors}) (one action in [-1, 1] per env and rotor)"
        ) from None
    if a.shape != (num_envs, num_rotors):
        raise ValueError(
            f"controller {name!r} returned actions of shape {a.shape}; expected ({num_envs}, {num_rotors}) "
            "(one action in [-1, 1] per env and rotor)"
        )
    if not np.isfinite(a).all():
        raise ValueError(f"controller {name!r} returned NaN or inf actions")
    return a
