"""Rotor-by-rotor airframe wrench: the form the simulator integrates.

Eq. 15 evaluated at every rotor's own hub velocity (Eq. 27, Assumption 7) and
transmitted to the airframe by Eqs. 19-25, plus the airframe wrench of
Assumption 5 where the model has one. Exact for any layout, including a
hexarotor driven rotor by rotor (errata 11).
"""

from __future__ import annotations

import numpy as np

from multirotor_gym.physics import kernels
from multirotor_gym.physics._batch import as_float_array, flatten_batch
from multirotor_gym.physics.models import DEFAULT_MODEL, check_model
from multirotor_gym.physics.params import batch_params, params_of
from multirotor_gym.vehicles.spec import VehicleSpec


def _evaluate(spec, v_air, omega, rotor_speed, rotor_accel, model, params):
    check_model(model)
    n = spec.num_rotors
    arrays = {
        "v_air": as_float_array("v_air", v_air, 3),
        "omega": as_float_array("omega", omega, 3),
        "rotor_speed": as_float_array("rotor_speed", rotor_speed, n),
        "rotor_accel": as_float_array("rotor_accel", rotor_accel, n),
    }
    batch, (va, om, omr, omd) = flatten_batch(arrays)
    prm = batch_params(params_of(spec, model) if params is None else params, va.shape[0])
    out = np.empty((va.shape[0], 6))
    torque = np.empty((va.shape[0], n))
    kernels.wrench_batch(prm, va, om, omr, omd, out, torque)
    return batch, out, torque


def rotor_wrench(
    spec: VehicleSpec,
    v_air,
    omega,
    rotor_speed,
    rotor_accel,
    model: str = DEFAULT_MODEL,
    *,
    params: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Force and moment on the airframe, summed rotor by rotor (Eqs. 15, 19-27).

    Args:
        spec: the vehicle.
        v_air: (..., 3) body-axis air-relative velocity of the CG [m/s]
            (v - R^T v_wind).
        omega: (..., 3) body rates (p, q, r) [rad/s].
        rotor_speed: (..., N) rotor speeds Omega_i >= 0 [rad/s].
        rotor_accel: (..., N) dOmega_i/dt [rad/s^2] (spin-up term of Eq. 25).
        model: "model1" | "model2" | "model3" (see `multirotor_gym.physics.models`).
        params: optional packed parameter row(s) overriding ``spec``'s, shape
            (P,) or (B, P) with B the flattened batch size.

    Returns:
        (force, moment): (..., 3) each, body axes, about the CG [N], [N m]; the
        airframe wrench is included for models 1 and 2, gravity is not.
    """
    batch, out, _ = _evaluate(spec, v_air, omega, rotor_speed, rotor_accel, model, params)
    out = out.reshape(batch + (6,))
    return out[..., :3], out[..., 3:]


def rotor_torque(
    spec: VehicleSpec,
    v_air,
    omega,
    rotor_speed,
    model: str = DEFAULT_MODEL,
    *,
    params: np.ndarray | None = None,
) -> np.ndarray:
    """Aerodynamic torque Q_i on each rotor about its own spin direction [N m],
    shape (..., N): Q_i = -N_r,i of Eq. 15f at rotor i's hub velocity (Eq. 27).
    Negative in normal operation (it brakes the rotor); this is the load of the
    motor model, Eq. 17."""
    n = spec.num_rotors
    zeros = np.zeros(np.shape(rotor_speed)[:-1] + (n,)) if np.ndim(rotor_speed) else np.zeros(n)
    batch, _, torque = _evaluate(spec, v_air, omega, rotor_speed, zeros, model, params)
    return torque.reshape(batch + (n,))
