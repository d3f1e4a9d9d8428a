"""Run a model-based controller as a policy on a multirotor_gym environment.

The controller reads the full state and the task's reference (privileged
information a real vehicle would estimate) and outputs voltages, which go
through the env's raw action interface (`voltage_to_action`).

State-estimate noise (``state_noise=sigma``): instead of the true state the
controller then reads an estimate with Gaussian errors, the state-side
counterpart of the env's ``obs_noise=sigma`` (which adds N(0, sigma^2) to every
observation entry, see `multirotor_gym.envs.core`). Each observation block maps
to the state entry it is computed from, with the same std in its physical unit:

| observation block (obs_noise) | state estimate (state_noise), per entry |
|---|---|
| position error [m] | position + N(0, sigma^2) [m] |
| velocity, world [m/s] | body velocity + N(0, sigma^2) [m/s] (isotropic: the same in either frame) |
| rotation matrix (9 entries) | q <- q * exp(dtheta / 2), dtheta ~ N(0, s^2) per axis [rad], s = ``attitude_noise`` |
| body rates [rad/s] | rates + N(0, sigma^2) [rad/s] |
| rotor speeds, Omega/Omega_hover-1 | Omega + Omega_hover N(0, sigma^2) [rad/s], clipped at 0 (the obs. at -1) |

On the attitude: a rotation with std s per axis changes the matrix entry R_ij,
to first order, with std s sqrt(1 - R_ij^2) <= s. The observation's noise,
iid sigma on all 9 entries, carries attitude information only through its
projection on rotations, skew(R^T E): a rotation with std sigma / sqrt(2) per
axis (the other 6 directions leave the manifold and can be filtered out). So
``attitude_noise=sigma`` (the default, "the same std per entry") is the
stricter test for the controller; ``sigma / sqrt(2)`` matches the attitude
information of the noisy observation.

Omega_hover is the env's observation scale (``batch.sim.hover_speed``). The
draws come from the policy's own generator, ``numpy.random.default_rng(noise_seed)``,
re-seeded by `reset`, so the env's random streams (wind, randomization,
observation noise) are the same with and without state noise. With
``state_noise=0`` the true state is passed through untouched.
"""

from __future__ import annotations

import math

import numpy as np

from multirotor_gym.agents.controllers.cascaded import CascadedController
from multirotor_gym.physics.state import N_BODY, POSITION, QUATERNION, RATES, ROTOR_SPEED, VELOCITY, quat_multiply


def rotation_quaternion(rotvec: np.ndarray) -> np.ndarray:
    """exp(rotvec / 2): unit quaternions (B, 4) of rotation vectors (B, 3) [rad]."""
    angle = np.linalg.norm(rotvec, axis=-1, keepdims=True)
    half = 0.5 * angle
    # sin(half) / angle, with its limit 1/2 at angle 0
    scale = np.where(angle > 1e-12, np.sin(half) / np.where(angle > 1e-12, angle, 1.0), 0.5)
    return np.concatenate([np.cos(half), scale * rotvec], axis=-1)


class ControllerPolicy:
    """``policy(obs, env) -> actions`` for a native vector env (or a single env).

    Args:
        spec: the vehicle (``env.unwrapped.vehicle`` / ``env.unwrapped.batch.sim.spec``).
        control_hz: the env's control rate.
        controller: a controller instance; default `CascadedController(spec)` (with
            ``model`` when given).
        state_noise: std sigma of the state-estimate errors (module table); 0 reads
            the true state.
        attitude_noise: std [rad] per axis of the attitude error rotation (default:
            ``state_noise``; see the module doc).
        noise_seed: seed of the generator of those errors.
        model: physics model for the default controller's feed-forward terms
            (default: the controller's default).
    """

    def __init__(
        self,
        spec,
        control_hz: float = 100.0,
        controller=None,
        state_noise: float = 0.0,
        noise_seed: int | None = 0,
        model: str | None = None,
        attitude_noise: float | None = None,
    ) -> None:
        if controller is None:
            kwargs = {} if model is None else {"model": model}
            controller = CascadedController(spec, control_hz=control_hz, **kwargs)
        self.controller = controller
        if not (isinstance(state_noise, (int, float)) and math.isfinite(state_noise) and state_noise >= 0):
            raise ValueError(f"state_noise must be a number >= 0 (std of the estimate errors), got {state_noise!r}")
        self.state_noise = float(state_noise)
        attitude_noise = self.state_noise if attitude_noise is None else attitude_noise
        if not (isinstance(attitude_noise, (int, float)) and math.isfinite(attitude_noise) and attitude_noise >= 0):
            raise ValueError(f"attitude_noise must be a number >= 0 [rad], got {attitude_noise!r}")
        self.attitude_noise = float(attitude_noise)
        self.noise_seed = noise_seed
        self.rng = np.random.default_rng(noise_seed)

    def reset(self) -> None:
        """Clear the controller and restart the noise generator from its seed."""
        self.controller.reset()
        self.rng = np.random.default_rng(self.noise_seed)

    def perturb(self, states: np.ndarray, hover_speed: float) -> np.ndarray:
        """A noisy estimate (copy) of ``states`` (B, 13+N): the module table with
        std `state_noise`; ``hover_speed`` [rad/s] scales the rotor-speed errors."""
        x = np.array(states, dtype=np.float64, copy=True)
        sigma = self.state_noise
        if sigma == 0.0 and self.attitude_noise == 0.0:
            return x
        rng = self.rng
        b, n = x.shape[0], x.shape[1] - N_BODY
        x[:, POSITION.start : VELOCITY.stop] += sigma * rng.standard_normal((b, 6))  # position [m], body velocity [m/s]
        q = quat_multiply(x[:, QUATERNION], rotation_quaternion(self.attitude_noise * rng.standard_normal((b, 3))))
        x[:, QUATERNION] = q / np.linalg.norm(q, axis=-1, keepdims=True)
        x[:, RATES] += sigma * rng.standard_normal((b, 3))  # body rates [rad/s]
        x[:, ROTOR_SPEED] = np.maximum(x[:, ROTOR_SPEED] + sigma * hover_speed * rng.standard_normal((b, n)), 0.0)
        return x

    def _hover_speed(self, base) -> float:
        sim = getattr(getattr(base, "batch", None), "sim", None)
        if sim is not None:
            return float(sim.hover_speed)
        from multirotor_gym.physics.trim import hover_speed_estimate

        return hover_speed_estimate(self.controller.spec)

    def __call__(self, obs: np.ndarray, env) -> np.ndarray:
        base = env.unwrapped
        vector = hasattr(base, "states")
        if self.state_noise == 0.0 and self.attitude_noise == 0.0:  # the true state, untouched
            states = base.states if vector else base.state
        else:
            states = self.perturb(base.states if vector else base.state[None], self._hover_speed(base))
            if not vector:
                states = states[0]
        volts = self.controller(states, base.reference())
        return base.voltage_to_action(volts)
