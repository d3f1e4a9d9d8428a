"""Action interfaces on top of the raw per-rotor voltage action.

Most policies deployed on real vehicles command rotor speeds (through the ESC's
speed loop) or collective thrust and body rates (through the autopilot's rate
loop). These wrappers provide both, for the single env (`gymnasium.ActionWrapper`)
and the native vector env (`gymnasium.vector.VectorActionWrapper`), with the
same batched inner loops from `multirotor_gym.control`:

* `RotorSpeedAction`: a_i in [-1, 1] -> commanded speed Omega*_i = (a_i + 1)/2 *
  Omega_max, Omega_max the largest speed the motor holds at V_max; then the rotor
  speed loop v_i = v_ss(Omega*_i) + K_p (Omega*_i - Omega_i) (steady-state
  voltage of Eq. 17 plus a proportional term for a ~12 ms closed loop,
  `RotorSpeedController`).
* `CTBRAction`: a = (c, p, q, r) in [-1, 1]^4 -> collective thrust
  T* = (c + 1)/2 * T_max and body rates omega* = rate_max * (p, q, r); the PI
  rate loop M = I [K_omega e + K_i int(e) dt] + omega x I omega, e = omega* - omega
  (K_omega = 20, 20, 10 rad/s and K_i = 100, 100, 25 rad/s^2 by default; the
  integral, clamped at +-rate_max * 0.1 s, removes the offset that rotor
  aerodynamic damping would leave and restarts with each episode) ->
  `ControlAllocator` (thrust and moments to rotor speeds, priority roll/pitch >
  thrust > yaw) -> the rotor speed loop above.

The observation is unchanged: its "previous action" block stays the raw
(voltage) action that the inner loops produced.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorActionWrapper

from multirotor_gym.control import ControlAllocator, RotorSpeedController


def _engine(env):
    """The EpisodeBatch behind a (possibly wrapped) single or vector env."""
    base = env.unwrapped
    if not hasattr(base, "batch"):
        raise TypeError(f"expected a multirotor_gym env, got {type(base).__name__}")
    return base.batch


class _RotorSpeedMap:
    def __init__(self, batch) -> None:
        sim = batch.sim
        self.batch = batch
        self.speed_loop = RotorSpeedController(sim.spec, control_hz=1.0 / sim.control_dt, model=sim.model)
        self.max_speed = ControlAllocator(sim.spec, model=sim.model).max_speed

    def speeds_to_action(self, speed_cmd: np.ndarray) -> np.ndarray:
        sim = self.batch.sim
        volts = self.speed_loop(speed_cmd, sim.rotor_speed, sim.air_velocity, sim.rates)
        return self.batch.voltage_to_action(volts).astype(np.float32)

    def __call__(self, action: np.ndarray) -> np.ndarray:
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0).reshape(self.batch.sim.num_envs, -1)
        return self.speeds_to_action(0.5 * (a + 1.0) * self.max_speed)


class _CTBRMap:
    def __init__(self, batch, rate_max, rate_gain, rate_integral_gain) -> None:
        sim = batch.sim
        self.batch = batch
        self.speeds = _RotorSpeedMap(batch)
        self.allocator = ControlAllocator(sim.spec, model=sim.model)
        self.rate_max = np.broadcast_to(np.asarray(rate_max, dtype=np.float64), (3,)).copy()
        self.rate_gain = np.broadcast_to(np.asarray(rate_gain, dtype=np.float64), (3,)).copy()
        self.rate_integral_gain = np.broadcast_to(np.asarray(rate_integral_gain, dtype=np.float64), (3,)).copy()
        self.integral = np.zeros((sim.num_envs, 3))
        a, b = self.allocator._a, self.allocator._b_hover
        om = self.allocator.max_speed
        self.thrust_max = sim.spec.num_rotors * (a * om * om - b * om)
        self.inertia = sim.spec.inertia

    def __call__(self, action: np.ndarray) -> np.ndarray:
        sim = self.batch.sim
        a = np.clip(np.asarray(action, dtype=np.float64), -1.0, 1.0).reshape(sim.num_envs, 4)
        thrust = 0.5 * (a[:, 0] + 1.0) * self.thrust_max
        omega = sim.rates
        omega_cmd = a[:, 1:] * self.rate_max
        error = omega_cmd - omega
        self.integral[self.batch.steps == 0] = 0.0  # a new episode (also after autoreset)
        limit = 0.1 * np.maximum(self.rate_max, 1.0)
        self.integral = np.clip(self.integral + error * sim.control_dt, -limit, limit)
        h = omega @ self.inertia.T
        accel = self.rate_gain * error + self.rate_integral_gain * self.integral
        moment = accel @ self.inertia.T + np.cross(omega, h)
        result = self.allocator(thrust, moment, v_air=sim.air_velocity, rotor_speed=sim.rotor_speed,
                                response_time=self.speeds.speed_loop.open_loop_time_constant)
        return self.speeds.speeds_to_action(result.rotor_speed)


class RotorSpeedAction(gym.ActionWrapper):
    """Normalised rotor-speed commands in [-1, 1] (see module doc)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._map = _RotorSpeedMap(_engine(env))
        self.action_space = spaces.Box(-1.0, 1.0, env.action_space.shape, dtype=np.float32)

    def action(self, action):
        return self._map(action)[0]


class CTBRAction(gym.ActionWrapper):
    """Collective thrust and body-rate commands in [-1, 1]^4 (see module doc).

    Args:
        rate_max: body rates at full command [rad/s] (p, q, r).
        rate_gain: rate-loop bandwidth K_omega [rad/s] per axis.
        rate_integral_gain: K_i [rad/s^2] per axis.
    """

    def __init__(self, env: gym.Env, rate_max=(6.0, 6.0, 3.0), rate_gain=(20.0, 20.0, 10.0),
                 rate_integral_gain=(100.0, 100.0, 25.0)) -> None:
        super().__init__(env)
        self._map = _CTBRMap(_engine(env), rate_max, rate_gain, rate_integral_gain)
        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)

    def action(self, action):
        return self._map(action)[0]


class VectorRotorSpeedAction(VectorActionWrapper):
    """`RotorSpeedAction` for the native vector env."""

    def __init__(self, env) -> None:
        super().__init__(env)
        self._map = _RotorSpeedMap(_engine(env))
        self.single_action_space = spaces.Box(-1.0, 1.0, env.single_action_space.shape, dtype=np.float32)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, env.num_envs)

    def actions(self, actions):
        return self._map(actions)


class VectorCTBRAction(VectorActionWrapper):
    """`CTBRAction` for the native vector env."""

    def __init__(self, env, rate_max=(6.0, 6.0, 3.0), rate_gain=(20.0, 20.0, 10.0),
                 rate_integral_gain=(100.0, 100.0, 25.0)) -> None:
        super().__init__(env)
        self._map = _CTBRMap(_engine(env), rate_max, rate_gain, rate_integral_gain)
        self.single_action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, env.num_envs)

    def actions(self, actions):
        return self._map(actions)
