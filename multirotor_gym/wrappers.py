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

Rejected calls change nothing: each wrapper checks its own action first (dtype,
shape, NaN/inf; the error names the wrapper's action) and commits its state (the
CTBR rate integral) only after the env has accepted the step.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from gymnasium.vector import VectorActionWrapper

from multirotor_gym.control import ControlAllocator, RotorSpeedController
from multirotor_gym.envs.core import checked_action


def _engine(env):
    """The EpisodeBatch behind a (possibly wrapped) single or vector env."""
    base = env.unwrapped
    if not hasattr(base, "batch"):
        raise TypeError(f"expected a multirotor_gym env, got {type(base).__name__}")
    return base.batch


class _RotorSpeedMap:
    meaning = "normalised rotor-speed commands, one per rotor in [-1, 1]"

    def __init__(self, batch) -> None:
        sim = batch.sim
        self.batch = batch
        self.width = sim.num_rotors
        self.speed_loop = RotorSpeedController(sim.spec, control_hz=1.0 / sim.control_dt, model=sim.model)
        self.max_speed = ControlAllocator(sim.spec, model=sim.model).max_speed

    def speeds_to_action(self, speed_cmd: np.ndarray) -> np.ndarray:
        sim = self.batch.sim
        volts = self.speed_loop(speed_cmd, sim.rotor_speed, sim.air_velocity, sim.rates)
        return self.batch.voltage_to_action(volts).astype(np.float32)

    def check(self, action, batch: bool, name: str) -> np.ndarray:
        """The wrapper's action, validated (ValueError naming it) as (B, width) float64 in [-1, 1]."""
        B = self.batch.sim.num_envs
        shape = (B, self.width) if batch else (self.width,)
        return checked_action(action, shape, self.meaning, name).reshape(B, self.width)

    def prepare(self, action, batch: bool, name: str):
        """(env action (B, N), pending state): nothing is changed here; the wrapper
        commits the pending state only once the env has accepted the step."""
        a = self.check(action, batch, name)
        return self.speeds_to_action(0.5 * (a + 1.0) * self.max_speed), None

    def commit(self, pending) -> None:
        pass


class _CTBRMap(_RotorSpeedMap):
    meaning = "collective thrust c and body rates p, q, r, each in [-1, 1]"

    def __init__(self, batch, rate_max, rate_gain, rate_integral_gain) -> None:
        super().__init__(batch)
        sim = batch.sim
        self.width = 4
        self.allocator = ControlAllocator(sim.spec, model=sim.model)
        self.rate_max = _gains("rate_max", rate_max, 0.0, 100.0, "rad/s", open_low=True)
        self.rate_gain = _gains("rate_gain", rate_gain, 0.0, 1000.0, "rad/s")
        self.rate_integral_gain = _gains("rate_integral_gain", rate_integral_gain, 0.0, 1e5, "rad/s^2")
        self.integral = np.zeros((sim.num_envs, 3))
        self.thrust_max = self.allocator.max_thrust
        self.inertia = sim.spec.inertia

    def prepare(self, action, batch: bool, name: str):
        sim = self.batch.sim
        a = self.check(action, batch, name)
        thrust = 0.5 * (a[:, 0] + 1.0) * self.thrust_max
        omega = sim.rates
        omega_cmd = a[:, 1:] * self.rate_max
        error = omega_cmd - omega
        # A new episode (also after an autoreset) starts the integral from zero.
        integral = np.where((self.batch.steps == 0)[:, None], 0.0, self.integral)
        limit = 0.1 * np.maximum(self.rate_max, 1.0)
        integral = np.clip(integral + error * sim.control_dt, -limit, limit)
        h = omega @ self.inertia.T
        accel = self.rate_gain * error + self.rate_integral_gain * integral
        moment = accel @ self.inertia.T + np.cross(omega, h)
        result = self.allocator(
            thrust,
            moment,
            v_air=sim.air_velocity,
            rotor_speed=sim.rotor_speed,
            response_time=self.speed_loop.open_loop_time_constant,
        )
        return self.speeds_to_action(result.rotor_speed), integral

    def commit(self, pending) -> None:
        self.integral = pending


def _gains(name, value, low, high, unit, open_low=False) -> np.ndarray:
    """A per-axis (3,) float64 vector of finite values in [low, high] (or (low, high])."""
    try:
        arr = np.broadcast_to(np.asarray(value, dtype=np.float64), (3,)).copy()
    except (TypeError, ValueError):
        raise ValueError(
            f"{name} must be a number or 3 numbers (p, q, r) in {'(' if open_low else '['}"
            f"{low:g}, {high:g}] {unit}, got {value!r}"
        ) from None
    if isinstance(value, bool) or not (
        np.all(np.isfinite(arr)) and np.all(arr <= high) and np.all(arr > low if open_low else arr >= low)
    ):
        raise ValueError(
            f"{name} must be a number or 3 numbers (p, q, r) in {'(' if open_low else '['}"
            f"{low:g}, {high:g}] {unit}, got {value!r}"
        )
    return arr


class _Readouts:
    """Read-only views of a wrapper's map (the module doc's symbols)."""

    _map: _RotorSpeedMap
    _batched: bool  # a vector wrapper (leading env axis) or a single-env one

    @property
    def max_speed(self) -> float:
        """Omega_max [rad/s]: the commanded rotor speed at a = +1 (`ControlAllocator.max_speed`)."""
        return self._map.max_speed


class _CTBRReadouts(_Readouts):
    _map: _CTBRMap

    @property
    def thrust_max(self) -> float:
        """T_max [N]: the collective thrust commanded at c = +1 (`ControlAllocator.max_thrust`)."""
        return self._map.thrust_max

    @property
    def rate_max(self) -> np.ndarray:
        """(3,) body rates (p, q, r) commanded at +1 [rad/s] (a copy)."""
        return self._map.rate_max.copy()

    @property
    def rate_integral(self) -> np.ndarray:
        """The PI rate loop's integral of the rate error [rad] (a copy): (3,) for the single
        env, (B, 3) for the vector env; zero at the start of each episode."""
        return self._map.integral.copy() if self._batched else self._map.integral[0].copy()


class _MapActionWrapper(_Readouts, gym.ActionWrapper):
    """A single-env action wrapper whose map may hold state: `step` validates the
    action, lets the env step and only then commits the map's new state, so that a
    rejected call (by this wrapper or by the env) leaves everything as it was.
    `action` is the map without the commit."""

    _map: _RotorSpeedMap
    _batched = False

    def action(self, action):
        return self._map.prepare(action, False, f"{type(self).__name__} action")[0][0]

    def step(self, action):
        env_action, pending = self._map.prepare(action, False, f"{type(self).__name__} action")
        result = self.env.step(env_action[0])
        self._map.commit(pending)
        return result


class _VectorMapActionWrapper(_Readouts, VectorActionWrapper):
    """`_MapActionWrapper` for the native vector env."""

    _map: _RotorSpeedMap
    _batched = True

    def actions(self, actions):
        return self._map.prepare(actions, True, f"{type(self).__name__} actions")[0]

    def step(self, actions):
        env_actions, pending = self._map.prepare(actions, True, f"{type(self).__name__} actions")
        result = self.env.step(env_actions)
        self._map.commit(pending)
        return result


class RotorSpeedAction(_MapActionWrapper):
    """Normalised rotor-speed commands in [-1, 1] (see module doc)."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self._map = _RotorSpeedMap(_engine(env))
        self.action_space = spaces.Box(-1.0, 1.0, env.action_space.shape, dtype=np.float32)


class CTBRAction(_CTBRReadouts, _MapActionWrapper):
    """Collective thrust and body-rate commands in [-1, 1]^4 (see module doc).

    Args:
        rate_max: body rates at full command [rad/s] (p, q, r), in (0, 100].
        rate_gain: rate-loop bandwidth K_omega [rad/s] per axis, in [0, 1000].
        rate_integral_gain: K_i [rad/s^2] per axis, in [0, 1e5].
    """

    def __init__(
        self,
        env: gym.Env,
        rate_max=(6.0, 6.0, 3.0),
        rate_gain=(20.0, 20.0, 10.0),
        rate_integral_gain=(100.0, 100.0, 25.0),
    ) -> None:
        super().__init__(env)
        self._map = _CTBRMap(_engine(env), rate_max, rate_gain, rate_integral_gain)
        self.action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)


class VectorRotorSpeedAction(_VectorMapActionWrapper):
    """`RotorSpeedAction` for the native vector env."""

    def __init__(self, env) -> None:
        super().__init__(env)
        self._map = _RotorSpeedMap(_engine(env))
        self.single_action_space = spaces.Box(-1.0, 1.0, env.single_action_space.shape, dtype=np.float32)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, env.num_envs)


class VectorCTBRAction(_CTBRReadouts, _VectorMapActionWrapper):
    """`CTBRAction` for the native vector env."""

    def __init__(
        self, env, rate_max=(6.0, 6.0, 3.0), rate_gain=(20.0, 20.0, 10.0), rate_integral_gain=(100.0, 100.0, 25.0)
    ) -> None:
        super().__init__(env)
        self._map = _CTBRMap(_engine(env), rate_max, rate_gain, rate_integral_gain)
        self.single_action_space = spaces.Box(-1.0, 1.0, (4,), dtype=np.float32)
        self.action_space = gym.vector.utils.batch_space(self.single_action_space, env.num_envs)
