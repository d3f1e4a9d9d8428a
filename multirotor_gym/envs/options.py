"""The envs' keyword arguments, typed and documented: `EnvOptions` holds the ones
every env takes, and each task extends it with its own (`HoverOptions`, ...).

``gym.make(id, **kwargs)`` and the env classes build the task's options class from
their keyword arguments; the registered ids carry the defaults in
``gym.spec(id).kwargs``, and each env class's signature (``help``,
``inspect.signature``) lists every option. Values are checked when the env is
built (`multirotor_gym.envs.core.EpisodeBatch`, the vehicle, wind and task
constructors): one line naming the field and its allowed range.
"""

from __future__ import annotations

import dataclasses
import inspect
import os
from dataclasses import dataclass
from typing import Any

from multirotor_gym.envs.randomization import Randomization
from multirotor_gym.vehicles.spec import VehicleSpec
from multirotor_gym.wind.base import WindModel


@dataclass(frozen=True, kw_only=True)
class EnvOptions:
    """Options of every env.

    Attributes:
        vehicle: preset name ("quad_x", "quad_plus", "hex", ...), a `VehicleSpec` or a TOML path.
        model: "model1" (default), "model2" or "model3" (the paper's simplifications).
        wind: None, a `multirotor_gym.wind` model (the env steps its own copy), a constant
            speed [m/s] or a severity ("light", "moderate", "severe").
        wind_scale: a factor in [0, 3] on the whole wind (mean, turbulence and gust), or a pair
            (low, high): each episode draws its factor uniformly in [low, high]
            (`multirotor_gym.wind.WindScale`; ours: training that sees every wind strength up to
            the worst, still air included at low = 0). Needs a wind; 1: the wind as given.
        control_hz: control (action) rate [Hz], in [1, 1000].
        physics_hz: RK4 rate [Hz], in [50, 20000], an integer multiple of ``control_hz``.
        episode_seconds: episode length [s] (None: the task's default), one control step to 3600 s.
            Through ``gym.make`` a longer episode also needs ``max_episode_steps`` (Gymnasium's
            TimeLimit uses the registered default otherwise).
        randomize: domain randomization (`multirotor_gym.envs.randomization.Randomization`,
            a fraction for every group, a dict per group, True for the default, None off).
        obs_noise: std of Gaussian noise on every observation entry, in [0, 1] (not on the heading
            frame's attitude entry R_h[1, 0], which is 0 by the frame's definition, nor on a task's
            `structural_zeros`: ForwardFlight's north and east position error); or a pair
            (low, high): each episode draws its std uniformly in [low, high] (ours: training
            that sees every noise level up to the worst, the noise-free one included).
        observation_frame: "world" or "heading" (world vectors turned by the current yaw).
        reward_weights: overrides of the reward weights {term: weight}, each in [-1000, 1000].
        error_integral: None or 0 (off), or the time constant [s, <= 100] of a leaky integral of
            the position error appended to the observation.
        error_integral_radius: None (integrate always) or a radius [m] in (0, 100]: the
            integral takes in the error only while |e| is below it (conditional integration,
            the anti-windup of PID practice), so that start transients do not swamp it.
        rotor_effectiveness: actuator fault (ours): a factor in [0, 1] on each rotor's
            aerodynamic loads, one number for every rotor or N values (e.g. [0.7, 1, 1, 1]:
            rotor 1 gives 70 % of its forces, moments and drag torque); None: healthy.
            Applied at every reset, after domain randomization.
        action: what the action commands (ours): "voltage" (default), a_i in [-1, 1] ->
            the motor voltage V_min + (a_i + 1)/2 (V_max - V_min); or "rotor_speed", a_i ->
            the commanded speed Omega*_i = (a_i + 1)/2 Omega_max, held by the rotor speed
            loop of an ESC (`multirotor_gym.control.RotorSpeedController`, designed on the
            nominal vehicle: under randomization it is the ESC of the datasheet motor).
    """

    vehicle: str | VehicleSpec | os.PathLike = "quad_x"
    model: str = "model1"
    wind: WindModel | float | str | None = None
    wind_scale: float | tuple[float, float] = 1.0
    control_hz: float = 100.0
    physics_hz: float = 500.0
    episode_seconds: float | None = None
    randomize: Randomization | float | dict | bool | None = None
    obs_noise: float | tuple[float, float] = 0.0
    observation_frame: str = "world"
    reward_weights: dict[str, float] | None = None
    error_integral: float | None = None
    error_integral_radius: float | None = None
    rotor_effectiveness: float | tuple[float, ...] | list[float] | None = None
    action: str = "voltage"

    @classmethod
    def from_kwargs(cls, kwargs: dict[str, Any]) -> EnvOptions:
        """The options of ``kwargs``; TypeError naming every unknown keyword and the valid ones."""
        names = [f.name for f in dataclasses.fields(cls)]
        unknown = sorted(set(kwargs) - set(names))
        if unknown:
            raise TypeError(f"unknown option(s) {unknown} for {cls.__name__}; valid: {names}")
        return cls(**kwargs)

    @classmethod
    def defaults(cls) -> dict[str, Any]:
        """{name: default} of every option (what the registered ids carry)."""
        return {f.name: f.default for f in dataclasses.fields(cls)}

    @classmethod
    def parameters(cls) -> list[inspect.Parameter]:
        """The options as keyword-only parameters, for the env classes' signatures."""
        hints = {f.name: f.type for f in dataclasses.fields(cls)}
        return [
            inspect.Parameter(name, inspect.Parameter.KEYWORD_ONLY, default=value, annotation=hints[name])
            for name, value in cls.defaults().items()
        ]


def env_signature(options_class: type[EnvOptions], *leading: inspect.Parameter) -> inspect.Signature:
    """The signature of an env class over ``options_class``: ``leading`` parameters
    (num_envs, render_mode, ...) then every option, keyword-only."""
    return inspect.Signature([*leading, *options_class.parameters()])


def registered_steps(spec) -> int | None:
    """The ``max_episode_steps`` registered for ``spec``'s id (None if none or unregistered)."""
    import gymnasium as gym

    if spec is None or spec.id not in gym.registry:
        return None
    return gym.registry[spec.id].max_episode_steps


def episode_steps(env_id: str, **kwargs: Any) -> int:
    """Control steps in an episode of ``env_id`` made with ``kwargs`` (its
    ``episode_seconds`` or the task's default, at its ``control_hz``): the
    ``max_episode_steps`` to pass to ``gym.make``/``gym.make_vec`` with options that
    change the episode length (the registered one is the default length)."""
    from multirotor_gym.training.evaluate import task_class

    task = task_class(env_id)
    hz = kwargs.get("control_hz", task.options_class.control_hz)
    seconds = kwargs.get("episode_seconds")
    seconds = task.default_episode_seconds if seconds is None else seconds
    return max(1, int(round(float(seconds) * float(hz))))
