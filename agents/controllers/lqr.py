"""`LQRController`: discrete LQR about trim on the full model, gain-scheduled in airspeed.

Design (once, at construction): for each airspeed of ``airspeeds`` (0, 3, ...,
18 m/s), the level-flight trim of `multirotor_gym.physics.trim` on the design
model, the error-state linearisation of `multirotor_gym.control.linearize`
(12 + N states: position, body velocity, attitude error vector, body rates,
rotor speeds; N voltages), the zero-order-hold discretisation at the control
rate, three integrator states of the position error, and the gain of
``scipy.linalg.solve_discrete_are`` with Bryson-rule weights (`LQRWeights`).

Control (every call, batched): the heading psi is the reference yaw; the
scheduling airspeed is the reference velocity along the heading, clipped to the
design range; the trim (attitude, body velocity, rotor speeds, voltages) and
the gain are interpolated linearly in it. The reference attitude is the trim's
roll and pitch at heading psi, the error state is formed against it (position
and its integral in the heading frame, so one design serves every heading: the
dynamics in still air do not depend on yaw) and u = u_trim - K [dx; integral].
Position axes the reference leaves NaN are not tracked (error and integral 0:
forward flight holds altitude and velocity). The position error is limited to
``max_position_error``, the velocity error to ``max_velocity_error`` and the
heading error to ``max_yaw_error`` (a reference
governor: the linear law is asked for no more than it was designed for); the
integral stops while a voltage saturates (anti-windup).

Call ``controller(state, reference) -> voltages`` exactly like
`multirotor_gym.agents.controllers.CascadedController` (state (B, 13+N), reference dict world NED).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np

from multirotor_gym.control.linearize import attitude_error, discretize, dlqr, error_size, linearize
from multirotor_gym.physics.models import DEFAULT_MODEL
from multirotor_gym.physics.state import N_BODY, euler_to_quat, quat_to_rotation
from multirotor_gym.physics.trim import MAX_TRIM_AIRSPEED, hover_speed_estimate, trim
from multirotor_gym.vehicles import get_vehicle

__all__ = ["LQRController", "LQRWeights"]


@dataclass(frozen=True)
class LQRWeights:
    """Bryson's rule: each weight is 1 / (acceptable deviation)^2.

    Attributes are the acceptable deviations: position [m], velocity [m/s], tilt and
    heading [rad], body rates [rad/s], rotor speed (fraction of hover speed), position
    integral [m s] and voltage (fraction of the voltage range)."""

    position: float = 0.15
    velocity: float = 0.5
    tilt: float = 0.15
    heading: float = 0.3
    rates: float = 1.0
    rotor_speed: float = 0.5
    integral: float = 0.5
    voltage: float = 0.15

    def matrices(self, spec) -> tuple[np.ndarray, np.ndarray]:
        n = spec.num_rotors
        dev = np.concatenate(
            [
                np.full(3, self.position),
                np.full(3, self.velocity),
                [self.tilt, self.tilt, self.heading],
                np.full(3, self.rates),
                np.full(n, self.rotor_speed * hover_speed_estimate(spec)),
                np.full(3, self.integral),
            ]
        )
        Q = np.diag(1.0 / dev**2)
        R = np.eye(n) / (self.voltage * (spec.voltage_max - spec.voltage_min)) ** 2
        return Q, R


def _yaw_rotation(psi: np.ndarray) -> np.ndarray:
    """R_z(psi) (B, 3, 3): heading frame -> world."""
    c, s = np.cos(psi), np.sin(psi)
    z, o = np.zeros_like(psi), np.ones_like(psi)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


class LQRController:
    """Gain-scheduled discrete LQR on per-rotor voltages (see the module doc).

    Args:
        spec: vehicle (a `VehicleSpec` or a preset name).
        model: the design model (trims and linearisations).
        control_hz: the rate of the calls [Hz] (the discretisation step).
        airspeeds: the scheduling grid [m/s] (0 alone: a hover design).
        weights: `LQRWeights` (or a dict of its fields).
        integral: add the position-error integrators.
        max_position_error [m], max_velocity_error [m/s], max_yaw_error [rad]: the reference governor.
        max_integral: bound of each integrator [m s].
        integral_zone: an axis integrates only while its position error is below this [m].
    """

    def __init__(
        self,
        spec,
        model: str = DEFAULT_MODEL,
        control_hz: float = 100.0,
        airspeeds=(0.0, 3.0, 6.0, 9.0, 12.0, 15.0, MAX_TRIM_AIRSPEED),
        weights: LQRWeights | Mapping | None = None,
        integral: bool = True,
        max_position_error: float = 1.0,
        max_velocity_error: float = 1.5,
        max_yaw_error: float = 0.5,
        max_integral: float = 2.0,
        integral_zone: float = 0.2,
    ) -> None:
        self.spec = get_vehicle(spec)
        self.model = model
        self.dt = 1.0 / float(control_hz)
        self.weights = weights if isinstance(weights, LQRWeights) else LQRWeights(**dict(weights or {}))
        self.integral_on = bool(integral)
        self.max_position_error = float(max_position_error)
        self.max_velocity_error = float(max_velocity_error)
        self.max_yaw_error = float(max_yaw_error)
        self.max_integral = float(max_integral)
        self.integral_zone = float(integral_zone)
        spec = self.spec
        n = spec.num_rotors
        m = error_size(n)
        self.airspeeds = np.asarray(sorted(float(v) for v in airspeeds))
        Q, R = self.weights.matrices(spec)
        if not self.integral_on:
            Q = Q[:m, :m]
        gains, roll_pitch, rotor, volt, poles = [], [], [], [], []
        for V in self.airspeeds:
            t = trim(spec, V, model=model)
            if not (t.success and t.feasible):
                raise ValueError(f"{spec.name}: no feasible trim at {V:g} m/s on {model}; drop it from airspeeds")
            A, B = linearize(spec, t.state, t.voltage, model)
            Ad, Bd = discretize(A, B, self.dt)
            if self.integral_on:  # z_{k+1} = z_k + dt * (position error)
                Ad = np.block([[Ad, np.zeros((m, 3))], [self.dt * np.eye(3, m), np.eye(3)]])
                Bd = np.vstack([Bd, np.zeros((3, n))])
            K, _ = dlqr(Ad, Bd, Q, R)
            gains.append(K)
            poles.append(np.abs(np.linalg.eigvals(Ad - Bd @ K)).max())
            roll_pitch.append([t.roll, t.pitch])
            rotor.append(t.rotor_speed)
            volt.append(t.voltage)
        self.gains = np.array(gains)  # (S, N, m [+3])
        #: Largest closed-loop pole magnitude of each design (< 1: stable linear loop).
        self.spectral_radius = np.array(poles)
        self._roll_pitch = np.array(roll_pitch)
        self._rotor = np.array(rotor)
        self._volt = np.array(volt)
        self._integral: np.ndarray | None = None
        self._yaw_hold: np.ndarray | None = None

    def reset(self) -> None:
        """Clear the integrators and the latched heading."""
        self._integral = None
        self._yaw_hold = None

    def _schedule(self, speed: np.ndarray):
        grid = self.airspeeds
        v = np.clip(speed, grid[0], grid[-1])
        if grid.size == 1:
            i, w = np.zeros(v.shape, dtype=int), np.zeros_like(v)
        else:
            i = np.clip(np.searchsorted(grid, v, side="right") - 1, 0, grid.size - 2)
            w = (v - grid[i]) / (grid[i + 1] - grid[i])
        j = np.minimum(i + 1, grid.size - 1)

        def lerp(table):
            wb = w.reshape((-1,) + (1,) * (table.ndim - 1))
            return (1 - wb) * table[i] + wb * table[j]

        return lerp(self.gains), lerp(self._roll_pitch), lerp(self._rotor), lerp(self._volt)

    def frozen(self, reference: Mapping, batch: int):
        """The law with its schedule frozen at ``reference`` (heading, airspeed, trim,
        gain and reference attitude per env, no integrator or governor): a function
        ``f(x, position, velocity, repeat) -> volts`` for states x (batch * repeat, 13+N)
        and world position and velocity references of the same rows. For rollouts
        (multirotor_gym.agents.controllers.mppi), where it runs every planning step on many rows."""
        n = self.spec.num_rotors

        def rows(key, width, default):
            v = np.asarray(reference.get(key, default), dtype=np.float64)
            return np.broadcast_to(v, (batch, width) if width else (batch,)).copy()

        vel = np.nan_to_num(rows("velocity", 3, 0.0))
        acc = np.nan_to_num(rows("acceleration", 3, 0.0))
        psi = np.nan_to_num(rows("yaw", None, 0.0))
        heading = np.stack([np.cos(psi), np.sin(psi), np.zeros(batch)], -1)
        K, rp, rotor_trim, volt_trim = self._schedule(np.einsum("bi,bi->b", vel, heading))
        K = K[:, :, : error_size(n)]
        Rz = _yaw_rotation(psi)
        g = self.spec.gravity
        a_h = np.einsum("bji,bj->bi", Rz, acc)
        lift = np.maximum(g - a_h[:, 2], 0.2 * g)
        q_ref = euler_to_quat(rp[:, 0] + np.arctan(a_h[:, 1] / lift), rp[:, 1] - np.arctan(a_h[:, 0] / lift), psi)
        R_ref = quat_to_rotation(q_ref)
        q_conj = q_ref * np.array([1.0, -1.0, -1.0, -1.0])
        lo, hi = self.spec.voltage_min, self.spec.voltage_max

        def law(x, position, velocity, repeat):
            r = lambda a: np.repeat(a, repeat, axis=0)  # noqa: E731
            e_pos = np.einsum("bji,bj->bi", r(Rz), np.nan_to_num(x[:, 0:3] - position))
            e_vel = x[:, 3:6] - np.einsum("bji,bj->bi", r(R_ref), velocity)
            qc, q = r(q_conj), x[:, 6:10]
            # vec(q_ref^-1 q) * 2 (small-angle attitude error, sign of the shorter rotation)
            w = qc[:, 0] * q[:, 0] - np.sum(qc[:, 1:] * q[:, 1:], 1)
            v = qc[:, :1] * q[:, 1:] + q[:, :1] * qc[:, 1:] + np.cross(qc[:, 1:], q[:, 1:])
            e_att = 2.0 * np.sign(w + 1e-12)[:, None] * v
            e_att[:, 2] = np.clip(e_att[:, 2], -self.max_yaw_error, self.max_yaw_error)
            dx = np.concatenate([e_pos, e_vel, e_att, x[:, 10:13], x[:, N_BODY:] - r(rotor_trim)], axis=1)
            u = r(volt_trim) - np.einsum("bij,bj->bi", r(K), dx)
            return np.clip(np.nan_to_num(u, nan=lo), lo, hi)

        return law

    def __call__(self, state, reference: Mapping) -> np.ndarray:
        spec = self.spec
        n = spec.num_rotors
        x = np.asarray(state, dtype=np.float64)
        single = x.ndim == 1
        x = x.reshape(-1, N_BODY + n)
        b = x.shape[0]
        R = quat_to_rotation(x[:, 6:10])

        def rows(key, width, default):
            v = np.asarray(reference.get(key, default), dtype=np.float64)
            return np.broadcast_to(v, (b, width) if width else (b,)).copy()

        ref_pos = rows("position", 3, np.nan)
        ref_vel = np.nan_to_num(rows("velocity", 3, 0.0))
        ref_acc = np.nan_to_num(rows("acceleration", 3, 0.0))
        yaw = rows("yaw", None, np.nan)
        current = np.arctan2(R[:, 1, 0], R[:, 0, 0])
        if self._yaw_hold is None or self._yaw_hold.shape != (b,):
            self._yaw_hold = np.full(b, np.nan)
        free = ~np.isfinite(yaw)
        self._yaw_hold = np.where(free, np.where(np.isfinite(self._yaw_hold), self._yaw_hold, current), np.nan)
        psi = np.where(free, self._yaw_hold, yaw)

        heading = np.stack([np.cos(psi), np.sin(psi), np.zeros(b)], -1)
        K, rp, rotor_trim, volt_trim = self._schedule(np.einsum("bi,bi->b", ref_vel, heading))
        Rz = _yaw_rotation(psi)
        # Feed-forward of the reference acceleration: the tilt that points the thrust
        # along it (heading frame; NED: north needs nose down, east a right roll).
        g = spec.gravity
        a_h = np.einsum("bji,bj->bi", Rz, ref_acc)
        lift = np.maximum(g - a_h[:, 2], 0.2 * g)
        q_ref = euler_to_quat(rp[:, 0] + np.arctan(a_h[:, 1] / lift), rp[:, 1] - np.arctan(a_h[:, 0] / lift), psi)
        R_ref = quat_to_rotation(q_ref)

        tracked = np.isfinite(ref_pos)
        e_world = np.where(tracked, x[:, 0:3] - np.nan_to_num(ref_pos), 0.0)
        e_pos = np.einsum("bji,bj->bi", Rz, e_world)  # heading frame
        norm = np.linalg.norm(e_pos, axis=1, keepdims=True)
        e_pos = e_pos * np.minimum(1.0, self.max_position_error / np.maximum(norm, 1e-12))
        # Body velocity against the reference velocity seen from the reference attitude
        # (the trim body velocity when the reference is the trim's own flight).
        e_vel = x[:, 3:6] - np.einsum("bji,bj->bi", R_ref, ref_vel)
        norm = np.linalg.norm(e_vel, axis=1, keepdims=True)
        e_vel = e_vel * np.minimum(1.0, self.max_velocity_error / np.maximum(norm, 1e-12))
        e_att = attitude_error(q_ref, x[:, 6:10])
        e_att[:, 2] = np.clip(e_att[:, 2], -self.max_yaw_error, self.max_yaw_error)
        dx = [e_pos, e_vel, e_att, x[:, 10:13], x[:, N_BODY:] - rotor_trim]
        if self.integral_on:
            if self._integral is None or self._integral.shape != (b, 3):
                self._integral = np.zeros((b, 3))
            # Tracked axes in the heading frame: altitude, and the horizontal pair (both or neither).
            horizontal = tracked[:, 0:1] & tracked[:, 1:2]
            self._mask = np.concatenate([horizontal, horizontal, tracked[:, 2:3]], axis=1)
            dx.append(np.where(self._mask, self._integral, 0.0))
        dx = np.concatenate(dx, axis=1)
        volt = volt_trim - np.einsum("bij,bj->bi", K, dx)
        lo, hi = spec.voltage_min, spec.voltage_max
        saturated = ((volt <= lo) | (volt >= hi)).any(axis=1, keepdims=True)
        volt = np.clip(np.nan_to_num(volt, nan=lo), lo, hi)
        if self.integral_on:
            hold = saturated | ~self._mask | (np.abs(e_pos) > self.integral_zone)
            step = np.where(hold, 0.0, self.dt * e_pos)
            self._integral = np.clip(self._integral + step, -self.max_integral, self.max_integral)
        return volt[0] if single else volt
