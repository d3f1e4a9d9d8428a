"""Trim: hover and steady, level forward flight (rotor-by-rotor model).

Unknowns: roll, pitch and the N rotor speeds, at a given airspeed V and heading
(yaw). Equations: zero body-axis force (aerodynamic + gravity) and zero moment
with omega = 0 and dOmega/dt = 0. For N = 4 that is six equations in six
unknowns; for N > 4 the rotor speeds are not unique and a small penalty on their
spread picks the most even solution. Voltages then follow from the motor model
at steady state (Eq. 17).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from multirotor_gym.physics.compact import airframe_wrench
from multirotor_gym.physics.models import DEFAULT_MODEL, check_model
from multirotor_gym.physics.motor import steady_voltage
from multirotor_gym.physics.rotor import rotor_torque, rotor_wrench
from multirotor_gym.physics.state import euler_to_quat, make_state, quat_to_rotation
from multirotor_gym.vehicles.spec import VehicleSpec

MAX_TRIM_AIRSPEED = 18.0  # m/s, the paper's Table 2 envelope (60 ft/s)


@dataclass(frozen=True)
class TrimResult:
    """A trimmed flight condition.

    Attributes: airspeed [m/s]; roll, pitch, yaw [rad]; quaternion (body->world);
    body_velocity (u, v, w) [m/s]; rotor_speed (N,) [rad/s]; rotor_torque (N,) Q_i
    [N m]; voltage (N,) [V]; thrust: total rotor thrust -sum Z_r,i [N];
    residual: max |force| / weight and |moment| / (weight * arm) left [-];
    success: the solver converged to residual < 1e-8; feasible: voltages within
    the spec's limits; state: a state row for `multirotor_gym.physics.dynamics`.
    """

    airspeed: float
    roll: float
    pitch: float
    yaw: float
    quaternion: np.ndarray
    body_velocity: np.ndarray
    rotor_speed: np.ndarray
    rotor_torque: np.ndarray
    voltage: np.ndarray
    thrust: float
    residual: float
    success: bool
    feasible: bool
    state: np.ndarray


def hover_speed_estimate(spec: VehicleSpec) -> float:
    """Equal rotor speed that balances weight with C_T0 and C_Tmu0 only (Eq. 15c at rest)."""
    c = spec.coefficients
    rho, R, n = spec.air_density, spec.rotor_radius, spec.num_rotors
    a = rho * math.pi * R**4 * c.CT0
    b = rho * math.pi * R**3 * spec.nu0 * c.CTmu0
    t = spec.weight / n
    return (b + math.sqrt(b * b + 4 * a * t)) / (2 * a)


def trim(
    spec: VehicleSpec,
    airspeed: float = 0.0,
    yaw: float = 0.0,
    model: str = DEFAULT_MODEL,
    position=(0.0, 0.0, 0.0),
) -> TrimResult:
    """Trim for steady level flight at ``airspeed`` [m/s] along heading ``yaw`` [rad]
    in still air (airspeed 0 is hover). Raises ValueError outside 0..18 m/s."""
    check_model(model)
    if not (math.isfinite(airspeed) and 0.0 <= airspeed <= MAX_TRIM_AIRSPEED):
        raise ValueError(f"airspeed must be in [0, {MAX_TRIM_AIRSPEED}] m/s, got {airspeed}")
    n = spec.num_rotors
    weight = spec.weight
    arm = float(np.max(np.hypot(spec.rotor_positions[:, 0], spec.rotor_positions[:, 1])))
    omega_h = hover_speed_estimate(spec)
    v_world = airspeed * np.array([math.cos(yaw), math.sin(yaw), 0.0])
    zeros_n = np.zeros(n)
    spread = 1e-4 if n > 4 else 0.0

    def unpack(z):
        quat = euler_to_quat(z[0], z[1], yaw)
        rot = quat_to_rotation(quat)
        return quat, rot, rot.T @ v_world, z[2:] * omega_h

    def residual(z):
        _quat, rot, v_body, omega_r = unpack(z)
        force, moment = rotor_wrench(spec, v_body, np.zeros(3), omega_r, zeros_n, model)
        force = force + spec.mass * rot.T @ np.array([0.0, 0.0, spec.gravity])
        res = [force / weight, moment / (weight * arm)]
        if spread:
            res.append(spread * (z[2:] - z[2:].mean()))
        return np.concatenate(res)

    z0 = np.concatenate([[0.0, -0.02 * airspeed], np.ones(n)])
    sol = least_squares(residual, z0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15, max_nfev=2000)
    quat, _rot, v_body, omega_r = unpack(sol.x)
    torque = rotor_torque(spec, v_body, np.zeros(3), omega_r, model)
    voltage = steady_voltage(spec, omega_r, torque)
    force, _ = rotor_wrench(spec, v_body, np.zeros(3), omega_r, zeros_n, model)
    f_air, _ = airframe_wrench(spec, v_body, np.zeros(3), model)
    resid = float(np.max(np.abs(residual(sol.x)[:6])))
    return TrimResult(
        airspeed=float(airspeed),
        roll=float(sol.x[0]),
        pitch=float(sol.x[1]),
        yaw=float(yaw),
        quaternion=quat,
        body_velocity=v_body,
        rotor_speed=omega_r,
        rotor_torque=torque,
        voltage=voltage,
        thrust=float(-(force[2] - f_air[2])),
        residual=resid,
        success=bool(resid < 1e-8 and np.all(omega_r > 0)),
        feasible=bool(np.all((voltage >= spec.voltage_min) & (voltage <= spec.voltage_max))),
        state=make_state(n, position=position, velocity=v_body, quaternion=quat, rotor_speed=omega_r),
    )
