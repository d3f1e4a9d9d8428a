"""Compact virtual-actuator form of Models 1-3: the regressor form.

An implementation independent of `multirotor_gym.physics.rotor`: instead of
summing rotors, it uses the mixer of Eq. 29, the virtual actuators of Eqs. 28
and 30, and the closed forms of Eq. 31 (Model 1) with the errata applied:

* errata 3/4: ``+CHmux2 v_x`` in the forces; ``CQmuz2`` on Delta_nu_N^2 in M_z;
* errata 10: quadrotor Delta_nu terms for either spin pattern,
  c = sigma_i cos(2 theta_i), s = sigma_i sin(2 theta_i);
* errata 11: exact Delta_nu terms for N >= 6 with any rotor speeds.

Models 2 and 3 are the same expressions with the coefficients and airframe
terms switched off by `multirotor_gym.physics.models`.

It applies to vehicles satisfying Assumption 4 (even N >= 4, alternating spins,
equal arms at equal angles, common hub height h = -z_i); `check_assumption4`
raises otherwise. `compact_regressors` returns the matrix H with
wrench = H @ coefficients + (J_z terms) + (airframe), the linear-in-parameters
structure that identification from flight data uses (Eq. 44).
"""

from __future__ import annotations

import math

import numpy as np

from multirotor_gym.physics._batch import as_float_array
from multirotor_gym.physics.models import DEFAULT_MODEL, airframe_active, check_model, coefficient_mask
from multirotor_gym.vehicles.coefficients import COEFFICIENT_NAMES
from multirotor_gym.vehicles.spec import VehicleSpec

_COL = {name: i for i, name in enumerate(COEFFICIENT_NAMES)}


def mixer(spec: VehicleSpec) -> np.ndarray:
    """Mixer M_ix of Eq. 29, shape (4, N): rows [1/N; -y_i; x_i; -sigma_i]."""
    n = spec.num_rotors
    p = spec.rotor_positions
    return np.stack([np.full(n, 1.0 / n), -p[:, 1], p[:, 0], -spec.spin_directions])


def virtual_actuators(spec: VehicleSpec, rotor_speed) -> tuple[np.ndarray, np.ndarray]:
    """(delta, delta2) of Eqs. 30 and 28: M_ix Omega and M_ix Omega^2, shape (..., 4)
    ordered (t, a, e, r)."""
    omega_r = np.asarray(rotor_speed, dtype=np.float64)
    m = mixer(spec)
    return omega_r @ m.T, (omega_r**2) @ m.T


def check_assumption4(spec: VehicleSpec, tol: float = 1e-9) -> tuple[float, float]:
    """Check Assumption 4 for ``spec``; return (arm length l, rotor height h)."""
    n = spec.num_rotors
    pos = spec.rotor_positions
    sigma = spec.spin_directions
    if n < 4 or n % 2:
        raise ValueError(f"compact form needs an even number of rotors >= 4 (Assumption 4a), got {n}")
    arms = np.hypot(pos[:, 0], pos[:, 1])
    l = float(arms.mean())
    if np.ptp(arms) > tol * max(l, 1.0):
        raise ValueError(f"compact form needs equal arm lengths (Assumption 4d), got {arms.tolist()}")
    if np.ptp(pos[:, 2]) > tol:
        raise ValueError(
            f"compact form needs coplanar rotors at one height (Assumption 4e), got z={pos[:, 2].tolist()}"
        )
    theta = np.arctan2(pos[:, 1], pos[:, 0])
    order = np.argsort(theta)
    gaps = np.diff(np.concatenate([theta[order], theta[order][:1] + 2 * math.pi]))
    if np.max(np.abs(gaps - 2 * math.pi / n)) > 1e-7:
        raise ValueError("compact form needs arms at equal angles 2 pi / N (Assumption 4d)")
    if np.any(sigma[order] == np.roll(sigma[order], 1)):
        raise ValueError("compact form needs alternating spin directions (Assumption 4b)")
    return l, float(-pos[0, 2])


def _delta_nu(spec: VehicleSpec, l: float, omega_r, delta, omega):
    """Delta_nu_Z, _L, _M, _N, _N^2 (errata 10 for N = 4, errata 11 for N >= 6)."""
    n = spec.num_rotors
    p, q = omega[..., 0], omega[..., 1]
    dt, da, de, dr = (delta[..., k] for k in range(4))
    dZ = p * da + q * de
    pos, sigma = spec.rotor_positions, spec.spin_directions
    theta = np.arctan2(pos[:, 1], pos[:, 0])
    if n == 4:
        c = float(sigma[0] * np.cos(2 * theta[0]))
        s = float(sigma[0] * np.sin(2 * theta[0]))
        dL = 0.5 * l**2 * (n * p * dt + (c * p + s * q) * dr)
        dM = 0.5 * l**2 * (n * q * dt + (s * p - c * q) * dr)
        dN = (c * p + s * q) * da + (s * p - c * q) * de
        dN2 = n * l**2 * (0.5 * c * (p**2 - q**2) + s * p * q)
    else:
        d_c2 = omega_r @ np.cos(2 * theta)
        d_s2 = omega_r @ np.sin(2 * theta)
        d_sx = omega_r @ (sigma * pos[:, 0])
        d_sy = omega_r @ (sigma * pos[:, 1])
        dL = 0.5 * l**2 * (p * (n * dt - d_c2) - q * d_s2)
        dM = 0.5 * l**2 * (q * (n * dt + d_c2) - p * d_s2)
        dN = p * d_sy - q * d_sx
        dN2 = np.zeros_like(p)
    return dZ, dL, dM, dN, dN2


def compact_regressors(spec: VehicleSpec, v_air, omega, rotor_speed) -> np.ndarray:
    """Regressor matrix H, shape (..., 6, 23), of the rotor-derived wrench of Model 1.

    Row order (F_x, F_y, F_z, M_x, M_y, M_z); column order `COEFFICIENT_NAMES`;
    dimensional (the rho pi R^2 factor included), so that the rotor aerodynamic
    part of Eq. 31 is H @ coefficients. Columns of coefficients that cancel under
    Assumption 4 (CRmu0mux, CRmux2, CRmuxmuz and the second-order torque terms
    other than CQmuz2) are zero: they act only on rotor speeds (Eq. 34).
    """
    l, h = check_assumption4(spec)
    n = spec.num_rotors
    R = spec.rotor_radius
    nu0 = spec.nu0
    v_air = as_float_array("v_air", v_air, 3)
    omega = as_float_array("omega", omega, 3)
    omega_r = as_float_array("rotor_speed", rotor_speed, n)
    delta, delta2 = virtual_actuators(spec, omega_r)
    dZ, dL, dM, dN, dN2 = _delta_nu(spec, l, omega_r, delta, omega)
    u, v, w = (v_air[..., k] for k in range(3))
    p, q = omega[..., 0], omega[..., 1]
    dt, da, de, dr = (delta[..., k] for k in range(4))
    d2t, d2a, d2e, d2r = (delta2[..., k] for k in range(4))
    vx = np.hypot(u, v)
    batch = np.broadcast_shapes(u.shape, p.shape, dt.shape)
    H = np.zeros(batch + (6, len(COEFFICIENT_NAMES)))
    FX, FY, FZ, MX, MY, MZ = range(6)

    def put(name, row, value):
        H[..., row, _COL[name]] = value

    # Eq. 31a, 31b and the h-arm parts of 31d, 31e (rotor H-forces).
    for name, per_speed in (
        ("CHmux", -R * dt),
        ("CHmu0mux", -nu0),
        ("CHmux2", vx),
        ("CHmuxmuz", -w),
    ):
        put(name, FX, n * u * per_speed)
        put(name, FY, n * v * per_speed)
        put(name, MX, n * h * v * per_speed)
        put(name, MY, -n * h * u * per_speed)
    put("CHmux", MZ, -R * (u * da + v * de))
    put("CHmuxmuz", MZ, 0.5 * n * l**2 * (u * p + v * q))
    # Eq. 31c and the thrust parts of 31d, 31e.
    put("CT0", FZ, -(R**2) * n * d2t)
    put("CT0", MX, R**2 * d2a)
    put("CT0", MY, R**2 * d2e)
    put("CTmu0", FZ, R * n * nu0 * dt)
    put("CTmu0", MX, -R * nu0 * da)
    put("CTmu0", MY, -R * nu0 * de)
    put("CTmux", FZ, -R * n * vx * dt)
    put("CTmux", MX, R * vx * da)
    put("CTmux", MY, R * vx * de)
    put("CTmux2", FZ, -n * vx**2)
    put("CTmuz", FZ, R * (n * w * dt - dZ))
    put("CTmuz", MX, -R * (w * da - dL))
    put("CTmuz", MY, -R * (w * de - dM))
    # Rotor rolling moments (31d, 31e) and torques (31f).
    put("CRmux", MX, -(R**2) * u * dr)
    put("CRmux", MY, -(R**2) * v * dr)
    put("CQ0", MZ, R**3 * d2r)
    put("CQmu0", MZ, R**2 * nu0 * dr)
    put("CQmux", MZ, -(R**2) * vx * dr)
    put("CQmuz", MZ, R**2 * (w * dr - dN))
    put("CQmuz2", MZ, -R * dN2)
    return spec.air_density * math.pi * R**2 * H


def airframe_wrench(spec: VehicleSpec, v_air, omega, model: str = DEFAULT_MODEL):
    """Airframe force and moment (Assumption 5, our model; zero in Model 3):
    F_a = -1/2 rho |v_a| (C_D A) * v_a, M_a = -rate_damping * omega, body axes."""
    v_air = np.asarray(v_air, dtype=np.float64)
    omega = np.asarray(omega, dtype=np.float64)
    on = 1.0 if airframe_active(model) else 0.0
    speed = np.linalg.norm(v_air, axis=-1, keepdims=True)
    force = -0.5 * on * spec.air_density * speed * spec.drag_area * v_air
    moment = -on * spec.rate_damping * omega
    return force, moment


def compact_wrench(
    spec: VehicleSpec,
    v_air,
    omega,
    rotor_speed,
    rotor_accel,
    model: str = DEFAULT_MODEL,
) -> tuple[np.ndarray, np.ndarray]:
    """Force and moment on the airframe from the virtual-actuator form (Eq. 31 / 37).

    Same signature and meaning as `multirotor_gym.physics.rotor.rotor_wrench`:
    includes the gyroscopic and spin-up terms J_z q delta_r, -J_z p delta_r,
    J_z d(delta_r)/dt (Eqs. 31d-f) and the airframe wrench (models 1 and 2).
    """
    check_model(model)
    H = compact_regressors(spec, v_air, omega, rotor_speed)
    coeffs = spec.coefficients.to_array() * coefficient_mask(model)
    wrench = H @ coeffs
    omega = np.asarray(omega, dtype=np.float64)
    delta, _ = virtual_actuators(spec, rotor_speed)
    delta_r = delta[..., 3]
    delta_r_dot = (as_float_array("rotor_accel", rotor_accel, spec.num_rotors) @ mixer(spec).T)[..., 3]
    jz = spec.spin_inertia
    f_a, m_a = airframe_wrench(spec, v_air, omega, model)
    force = wrench[..., :3] + f_a
    moment = wrench[..., 3:] + m_a
    gyro = np.broadcast_arrays(jz * omega[..., 1] * delta_r, -jz * omega[..., 0] * delta_r, jz * delta_r_dot)
    moment = moment + np.stack(gyro, axis=-1)
    return force, moment
