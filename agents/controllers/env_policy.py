"""Run a model-based controller as a policy on a multirotor_gym environment.

The controller reads the full state and the task's reference (privileged
information a real vehicle would estimate) and outputs voltages, which go
through the env's raw action interface (`voltage_to_action`).
"""

from __future__ import annotations

import numpy as np

from agents.controllers.cascaded import CascadedController


class ControllerPolicy:
    """``policy(obs, env) -> actions`` for a native vector env (or a single env).

    Args:
        spec: the vehicle (``env.unwrapped.vehicle`` / ``env.unwrapped.batch.sim.spec``).
        control_hz: the env's control rate.
        controller: a controller instance; default `CascadedController(spec)`.
    """

    def __init__(self, spec, control_hz: float = 100.0, controller=None) -> None:
        self.controller = controller or CascadedController(spec, control_hz=control_hz)

    def reset(self) -> None:
        self.controller.reset()

    def __call__(self, obs: np.ndarray, env) -> np.ndarray:
        base = env.unwrapped
        if hasattr(base, "states"):  # vector env
            volts = self.controller(base.states, base.reference())
            return base.voltage_to_action(volts)
        volts = self.controller(base.state, base.reference())
        return base.voltage_to_action(volts)
